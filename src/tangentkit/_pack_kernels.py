"""numba kernels of tangentkit's chart packer (see _pack.py): hulls, texel profiles, skyline placement.

Every kernel is a module-level function with one signature, so numba's disk cache serves every process.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# texels closer than this to a chart's triangle count as touched (UVs are rebuilt as texel / resolution
# and multiplied back by whoever checks them: a few ulps either way must not uncover a texel)
_EPS = 1e-4


@njit(cache=True)
def _cross(ox, oy, ax, ay, bx, by):
    return (ax - ox) * (by - oy) - (ay - oy) * (bx - ox)


@njit(cache=True)
def box_angles(uv, order, starts):
    """Per chart, the rotation (radians) that turns its convex hull's minimum-area bounding box to the axes.

    uv (n, 2); order (n,) vertices sorted by (chart, u, v); starts (count + 1,) each chart's slice of ``order``.
    Monotone-chain hull, then every hull edge's direction is tried (the minimum-area box has a side on one).
    """
    count = starts.shape[0] - 1
    angles = np.zeros(count)
    hull = np.empty((order.shape[0] + 2, 2))
    for c in range(count):
        lo, hi = starts[c], starts[c + 1]
        if hi - lo < 3:
            continue
        k = 0
        for i in range(lo, hi):  # lower hull
            x, y = uv[order[i], 0], uv[order[i], 1]
            while k >= 2 and _cross(hull[k - 2, 0], hull[k - 2, 1], hull[k - 1, 0], hull[k - 1, 1], x, y) <= 0.0:
                k -= 1
            hull[k, 0], hull[k, 1] = x, y
            k += 1
        lower = k + 1
        for i in range(hi - 2, lo - 1, -1):  # upper hull
            x, y = uv[order[i], 0], uv[order[i], 1]
            while k >= lower and _cross(hull[k - 2, 0], hull[k - 2, 1], hull[k - 1, 0], hull[k - 1, 1], x, y) <= 0.0:
                k -= 1
            hull[k, 0], hull[k, 1] = x, y
            k += 1
        k -= 1  # the last point repeats the first
        best = math.inf
        best_angle = 0.0
        for e in range(k):
            dx = hull[e + 1, 0] - hull[e, 0]
            dy = hull[e + 1, 1] - hull[e, 1]
            length = math.sqrt(dx * dx + dy * dy)
            if length == 0.0:
                continue
            cx, cy = dx / length, dy / length
            u0, u1, v0, v1 = math.inf, -math.inf, math.inf, -math.inf
            for i in range(k):
                pu = hull[i, 0] * cx + hull[i, 1] * cy
                pv = -hull[i, 0] * cy + hull[i, 1] * cx
                u0, u1, v0, v1 = min(u0, pu), max(u1, pu), min(v0, pv), max(v1, pv)
            area = (u1 - u0) * (v1 - v0)
            if area < best:
                best = area
                # rotating by -atan2(dy, dx) lays this edge along +u; keep the box's longer side along u
                best_angle = -math.atan2(dy, dx)
                if v1 - v0 > u1 - u0:
                    best_angle += 0.5 * math.pi
        angles[c] = best_angle
    return angles


@njit(cache=True)
def signed_areas(uvs, faces):
    """Signed UV area of every face (m,): half the cross product of its edges from corner 0."""
    m = faces.shape[0]
    out = np.empty(m)
    for f in range(m):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        d1u, d1v = uvs[b, 0] - uvs[a, 0], uvs[b, 1] - uvs[a, 1]
        d2u, d2v = uvs[c, 0] - uvs[a, 0], uvs[c, 1] - uvs[a, 1]
        out[f] = 0.5 * (d1u * d2v - d1v * d2u)
    return out


@njit(cache=True)
def outline_rim(uvs, faces, face_charts, count, outline, signed, flat):
    """The edges that bound each chart in UV, and their vertices sorted per chart by (u, v).

    Edge k of face f (corner k to k + 1) is kept where ``outline[f, k]`` or the face's signed area is at
    most ``flat`` (a flat or turned-over face, whose neighbours need not cover both sides). Returns (edges
    (e, 2), edge_charts (e,), vertex_chart (n,), order: the kept edges' start vertices, each once, sorted by
    (chart, u, v), bounds (count + 1,): each chart's slice of ``order``).
    """
    m = faces.shape[0]
    n = uvs.shape[0]
    vertex_chart = np.zeros(n, dtype=np.int64)
    for f in range(m):
        for k in range(3):
            vertex_chart[faces[f, k]] = face_charts[f]
    kept = 0
    for f in range(m):
        low = not (signed[f] > flat)
        for k in range(3):
            if outline[f, k] or low:
                kept += 1
    edges = np.empty((kept, 2), dtype=np.int64)
    edge_charts = np.empty(kept, dtype=np.int64)
    rim = np.zeros(n, dtype=np.bool_)
    e = 0
    for f in range(m):
        low = not (signed[f] > flat)
        for k in range(3):
            if outline[f, k] or low:
                a = faces[f, k]
                edges[e, 0] = a
                edges[e, 1] = faces[f, k + 1 if k < 2 else 0]
                edge_charts[e] = face_charts[f]
                rim[a] = True
                e += 1
    bounds = np.zeros(count + 1, dtype=np.int64)
    for v in range(n):
        if rim[v]:
            bounds[vertex_chart[v] + 1] += 1
    for c in range(count):
        bounds[c + 1] += bounds[c]
    order = np.empty(bounds[count], dtype=np.int64)
    fill = bounds[:-1].copy()
    for v in range(n):
        if rim[v]:
            c = vertex_chart[v]
            order[fill[c]] = v
            fill[c] += 1
    # within a chart by (u, v): stable sorts by v, then by u (vertices with equal u and v are equal points)
    for c in range(count):
        lo, hi = bounds[c], bounds[c + 1]
        if hi - lo < 2:
            continue
        group = order[lo:hi].copy()
        by_v = np.argsort(uvs[group, 1], kind="mergesort")
        group = group[by_v]
        by_u = np.argsort(uvs[group, 0], kind="mergesort")
        order[lo:hi] = group[by_u]
    return edges, edge_charts, vertex_chart, order, bounds


@njit(cache=True)
def turn_charts(uvs, vertex_chart, cos, sin, order, bounds, rotate):
    """(uvs turned by each chart's (cos, sin) when ``rotate``, each chart's lowest and highest (u, v) over ``order``)."""
    n = uvs.shape[0]
    out = np.empty((n, 2))
    for i in range(n):
        if rotate:
            c, s = cos[vertex_chart[i]], sin[vertex_chart[i]]
            out[i, 0] = c * uvs[i, 0] - s * uvs[i, 1]
            out[i, 1] = s * uvs[i, 0] + c * uvs[i, 1]
        else:
            out[i, 0] = uvs[i, 0]
            out[i, 1] = uvs[i, 1]
    count = bounds.shape[0] - 1
    low = np.empty((count, 2))
    high = np.empty((count, 2))
    for c in range(count):
        for k in range(2):
            low[c, k] = math.inf
            high[c, k] = -math.inf
        for r in range(bounds[c], bounds[c + 1]):
            v = order[r]
            for k in range(2):
                low[c, k] = min(low[c, k], out[v, k])
                high[c, k] = max(high[c, k], out[v, k])
    return out, low, high


@njit(cache=True)
def place_charts(texels, vertex_chart, origin, widths, heights, placed, factor):
    """Atlas coordinates of every vertex: its chart's local texel coordinates turned and moved as ``placed`` says, times ``factor``."""
    n = texels.shape[0]
    out = np.empty((n, 2))
    for i in range(n):
        c = vertex_chart[i]
        x = texels[i, 0] - origin[c, 0]
        y = texels[i, 1] - origin[c, 1]
        w, h = float(widths[c]), float(heights[c])
        turn = placed[c, 2]
        if turn == 0:
            u, v = x, y
        elif turn == 1:
            u, v = h - y, x
        elif turn == 2:
            u, v = w - x, h - y
        else:
            u, v = y, w - x
        out[i, 0] = (u + placed[c, 0]) * factor
        out[i, 1] = (v + placed[c, 1]) * factor
    return out


@njit(cache=True, inline="always")
def _rows_in_column(px, py, qx, qy, i):
    """Rows (j0, j1) that the edge from p to q (px <= qx) touches in column ``i``, each grown by _EPS."""
    run = qx - px
    if run > 0.0:
        a = max(i - _EPS, px)
        b = min(i + 1.0 + _EPS, qx)
        ya = py + (a - px) / run * (qy - py)
        yb = py + (b - px) / run * (qy - py)
    else:
        ya, yb = py, qy
    return int(math.floor(min(ya, yb) - _EPS)), int(math.floor(max(ya, yb) + _EPS))


@njit(cache=True)
def _edge_profile(px, py, qx, qy, base, size, lo_out, hi_out):
    """Narrow the ranges of the columns an edge crosses (x across columns, y along them) to include it."""
    if qx < px:
        px, py, qx, qy = qx, qy, px, py
    first = max(int(math.floor(px - _EPS)), 0)
    last = min(int(math.floor(qx + _EPS)), size - 1)
    for i in range(first, last + 1):
        j0, j1 = _rows_in_column(px, py, qx, qy, i)
        s = base + i
        if j0 < lo_out[s]:
            lo_out[s] = j0
        if j1 > hi_out[s]:
            hi_out[s] = j1


@njit(cache=True)
def profiles(texels, edges, edge_chart, origin, col_start, row_start, col_lo, col_hi, row_lo, row_hi):
    """Per chart, the rows each texel column touches and the columns each row touches (inclusive ranges).

    texels (n, 2): chart vertices in texel units; edges (k, 2): the charts' outlines (a chart's extent in a
    column is reached on them), each in chart ``edge_chart``; ``origin`` (count, 2) int64: each chart's
    lowest column and row (local index 0); col_start / row_start (count + 1,): each chart's slice of the
    flat profile arrays, which come filled with (large, -1) and are narrowed here. A texel counts as
    touched when a triangle, grown by _EPS, meets its closed square: every texel an exact test (open
    square against open triangle) finds, and a few more.
    """
    for i in range(edges.shape[0]):
        c = edge_chart[i]
        ox, oy = origin[c, 0], origin[c, 1]
        a, b = edges[i, 0], edges[i, 1]
        ax, ay = texels[a, 0] - ox, texels[a, 1] - oy
        bx, by = texels[b, 0] - ox, texels[b, 1] - oy
        _edge_profile(ax, ay, bx, by, col_start[c], col_start[c + 1] - col_start[c], col_lo, col_hi)
        _edge_profile(ay, ax, by, bx, row_start[c], row_start[c + 1] - row_start[c], row_lo, row_hi)


@njit(cache=True)
def chart_boxes(uvs, low, high, value):
    """(texels (n, 2), origin (count, 2), widths, heights, col_start, row_start) of the charts at ``value`` cells per unit.

    texels = uvs * value; each chart's box runs from the cell of its lowest corner to that of its highest
    (each grown by _EPS), at least one cell; col_start / row_start (count + 1,) slice the flat profiles.
    """
    n = uvs.shape[0]
    count = low.shape[0]
    texels = np.empty((n, 2))
    for i in range(n):
        texels[i, 0] = uvs[i, 0] * value
        texels[i, 1] = uvs[i, 1] * value
    origin = np.empty((count, 2), dtype=np.int64)
    widths = np.empty(count, dtype=np.int64)
    heights = np.empty(count, dtype=np.int64)
    col_start = np.zeros(count + 1, dtype=np.int64)
    row_start = np.zeros(count + 1, dtype=np.int64)
    for c in range(count):
        for k in range(2):
            origin[c, k] = int(math.floor(low[c, k] * value - _EPS))
        widths[c] = max(int(math.floor(high[c, 0] * value + _EPS)) - origin[c, 0] + 1, 1)
        heights[c] = max(int(math.floor(high[c, 1] * value + _EPS)) - origin[c, 1] + 1, 1)
        col_start[c + 1] = col_start[c] + widths[c]
        row_start[c + 1] = row_start[c] + heights[c]
    return texels, origin, widths, heights, col_start, row_start


@njit(cache=True)
def range_profiles(texels, edges, edge_chart, origin, col_start, row_start):
    """``profiles`` into new arrays: (col_lo, col_hi, row_lo, row_hi)."""
    large = np.int64(1) << 40
    columns, rows = col_start[col_start.shape[0] - 1], row_start[row_start.shape[0] - 1]
    col_lo = np.full(columns, large)
    col_hi = np.full(columns, -1)
    row_lo = np.full(rows, large)
    row_hi = np.full(rows, -1)
    profiles(texels, edges, edge_chart, origin, col_start, row_start, col_lo, col_hi, row_lo, row_hi)
    return col_lo, col_hi, row_lo, row_hi


@njit(cache=True)
def _oriented(lo, hi, start, size, other, reverse, flip, padding, bottom, top):
    """The profile of one orientation, grown by ``padding`` in the 8 directions, into bottom / top.

    lo, hi: the raw profile (columns or rows, per ``start``, ``size`` entries); ``other``: the extent
    across (rows for a column profile); ``reverse``: walk the entries backwards; ``flip``: mirror the
    extent across (other - 1 - value). Entry e of the result covers raw entries e - 2p .. e (the grown
    chart is 2p wider); its range is raised by p so that it starts at 0.
    """
    width = size + 2 * padding
    for e in range(width):
        b = 1 << 30
        t = -(1 << 30)
        for r in range(max(e - 2 * padding, 0), min(e, size - 1) + 1):
            i = start + (size - 1 - r if reverse else r)
            if hi[i] < lo[i]:
                continue
            if flip:
                vb, vt = other - 1 - hi[i], other - 1 - lo[i]
            else:
                vb, vt = lo[i], hi[i]
            b = min(b, vb)
            t = max(t, vt)
        bottom[e] = b
        top[e] = t + 2 * padding


@njit(cache=True)
def _window_max(values, width, out, ahead, behind):
    """out[x] = max(values[x : x + width]) for every x with a whole window (van Herk / Gil-Werman).

    ``ahead`` and ``behind`` are scratch arrays as long as ``values``: the running maxima from the start of
    each block of ``width`` and back from its end; a window covers the end of one block and the start of
    the next, so its maximum is one of each.
    """
    n = values.shape[0]
    for start in range(0, n, width):
        end = min(start + width, n)
        ahead[start] = values[start]
        for i in range(start + 1, end):
            ahead[i] = max(ahead[i - 1], values[i])
        behind[end - 1] = values[end - 1]
        for i in range(end - 2, start - 1, -1):
            behind[i] = max(behind[i + 1], values[i])
    for x in range(n - width + 1):
        out[x] = max(behind[x], ahead[x + width - 1])


@njit(cache=True)
def skyline(sequence, widths, heights, col_start, row_start, col_lo, col_hi, row_lo, row_hi, padding, span,
            orientations, limit, placed):
    """Place the charts in ``sequence`` order on a skyline ``span`` texels wide (the atlas plus padding each side).

    widths, heights (count,): each chart's columns and rows; the profiles as ``profiles`` made them.
    ``orientations``: 1 (as it is) or 4 (also turned by 90, 180, 270 degrees). Each chart, grown by
    ``padding``, goes where its top ends lowest (ties: leftmost), resting on the skyline column by column.
    ``placed`` (count, 3) int64 gets (x, y, orientation) of the chart's raw local origin in the atlas
    (texel (0, 0) of the atlas is skyline (padding, padding)). Returns the skyline's height, or as soon as
    it exceeds ``limit`` a height above ``limit`` (the charts no longer fit; the rest is not placed).
    """
    sky = np.zeros(span, dtype=np.int64)
    windows = np.empty((2, span), dtype=np.int64)  # the window maxima for the chart's two widths (turns 0, 2 and 1, 3)
    ahead = np.empty(span, dtype=np.int64)
    behind = np.empty(span, dtype=np.int64)
    most = 0
    for s in range(sequence.shape[0]):
        c = sequence[s]
        longest = max(widths[c], heights[c]) + 2 * padding
        bottom = np.empty(longest, dtype=np.int64)
        top = np.empty(longest, dtype=np.int64)
        best_peak = 1 << 62
        best_x, best_y, best_o = 0, 0, 0
        for o in range(orientations):
            window = windows[o % 2]
            # 0: columns as they are; 1: turned 90 degrees counterclockwise, (x, y) -> (h - y, x);
            # 2: 180 degrees, (x, y) -> (w - x, h - y); 3: 270 degrees, (x, y) -> (y, w - x)
            if o == 0:
                size = widths[c]
                _oriented(col_lo, col_hi, col_start[c], size, heights[c], False, False, padding, bottom, top)
            elif o == 1:
                size = heights[c]
                _oriented(row_lo, row_hi, row_start[c], size, widths[c], True, False, padding, bottom, top)
            elif o == 2:
                size = widths[c]
                _oriented(col_lo, col_hi, col_start[c], size, heights[c], True, True, padding, bottom, top)
            else:
                size = heights[c]
                _oriented(row_lo, row_hi, row_start[c], size, widths[c], False, True, padding, bottom, top)
            width = size + 2 * padding
            if width > span:
                continue
            peak_top = 0
            low_bottom = 1 << 30
            for e in range(width):
                peak_top = max(peak_top, top[e])
                low_bottom = min(low_bottom, bottom[e])
            # the chart cannot rest lower than the window's highest sky minus its deepest bottom: places
            # whose bound already ends higher than the best so far are skipped
            positions = span - width + 1
            if o < 2:
                _window_max(sky, width, window, ahead, behind)
            deepest = 0
            for e in range(width):
                deepest = max(deepest, bottom[e])
            binding = -1  # the atlas column that set the last position's height
            for x in range(positions):
                if max(window[x] - deepest, 0) + peak_top >= best_peak:
                    continue
                # y = max over e of sky[x + e] - bottom[e], given up as soon as it cannot beat the best; the
                # columns are visited in an order that meets a high one early (the last binding column, then
                # every 8th), which only changes how soon a hopeless position is given up
                y = 0
                if x <= binding < x + width:
                    y = max(sky[binding] - bottom[binding - x], 0)
                stop = y + peak_top >= best_peak
                for phase in range(8):
                    if stop:
                        break
                    for e in range(phase, width, 8):
                        need = sky[x + e] - bottom[e]
                        if need > y:
                            y = need
                            binding = x + e
                            if y + peak_top >= best_peak:
                                stop = True
                                break
                if stop:
                    continue
                best_peak = y + peak_top
                best_x, best_y, best_o = x, y, o
        if best_peak == 1 << 62:
            return 1 << 62  # wider than the atlas in every orientation
        if best_o == 0:
            _oriented(col_lo, col_hi, col_start[c], widths[c], heights[c], False, False, padding, bottom, top)
            size = widths[c]
        elif best_o == 1:
            _oriented(row_lo, row_hi, row_start[c], heights[c], widths[c], True, False, padding, bottom, top)
            size = heights[c]
        elif best_o == 2:
            _oriented(col_lo, col_hi, col_start[c], widths[c], heights[c], True, True, padding, bottom, top)
            size = widths[c]
        else:
            _oriented(row_lo, row_hi, row_start[c], heights[c], widths[c], False, True, padding, bottom, top)
            size = heights[c]
        for e in range(size + 2 * padding):
            sky[best_x + e] = best_y + top[e] + 1
        most = max(most, best_peak + 1)
        if most > limit:
            return most
        placed[c, 0] = best_x
        placed[c, 1] = best_y
        placed[c, 2] = best_o
    return most


# ----------------------------------------------------------------------------------------------------
# gap-filling placement: a chart's texels per column as intervals (its holes and notches stay free), the
# atlas's taken texels per column as intervals, so a chart may go under another's overhang or into a hole

_MOST_TAKEN = 24  # taken intervals kept per atlas column; beyond, the narrowest gap is given up (taken)


@njit(cache=True)
def _column_range(px, py, qx, qy, i):
    """Rows (j0, j1) an edge touches in column ``i`` (the same test as _edge_profile), or (1, 0) if none."""
    if qx < px:
        px, py, qx, qy = qx, qy, px, py
    if i < int(math.floor(px - _EPS)) or i > int(math.floor(qx + _EPS)):
        return 1, 0
    return _rows_in_column(px, py, qx, qy, i)


@njit(cache=True)
def interval_profiles(texels, faces, face_chart, origin, widths, heights, col_start, row_start):
    """Per chart, the texels its triangles touch as intervals: per column (rows) and per row (columns).

    Every triangle marks, in each column it crosses, the rows from the lowest to the highest its edges
    touch there (a triangle's part in a column strip is convex, so those rows are all touched) on a
    bitmap of its chart's box; the bitmap's runs are the intervals. Returns (col_ptr, col_iv, row_ptr,
    row_iv): column ``col_start[c] + i`` of chart c holds intervals ``col_iv[col_ptr[k]:col_ptr[k + 1]]``
    (inclusive (first, last) rows in the chart's box), and the same for rows.
    """
    count = widths.shape[0]
    box = np.zeros(count + 1, dtype=np.int64)
    for c in range(count):
        box[c + 1] = box[c] + widths[c] * heights[c]
    bitmap = np.zeros(box[count], dtype=np.uint8)
    for f in range(faces.shape[0]):
        c = face_chart[f]
        w, h = widths[c], heights[c]
        ox, oy = origin[c, 0], origin[c, 1]
        x0, y0 = texels[faces[f, 0], 0] - ox, texels[faces[f, 0], 1] - oy
        x1, y1 = texels[faces[f, 1], 0] - ox, texels[faces[f, 1], 1] - oy
        x2, y2 = texels[faces[f, 2], 0] - ox, texels[faces[f, 2], 1] - oy
        first = max(int(math.floor(min(x0, x1, x2) - _EPS)), 0)
        last = min(int(math.floor(max(x0, x1, x2) + _EPS)), w - 1)
        for i in range(first, last + 1):
            lo, hi = 1 << 40, -1
            for k in range(3):
                if k == 0:
                    j0, j1 = _column_range(x0, y0, x1, y1, i)
                elif k == 1:
                    j0, j1 = _column_range(x1, y1, x2, y2, i)
                else:
                    j0, j1 = _column_range(x2, y2, x0, y0, i)
                if j1 >= j0:
                    lo, hi = min(lo, j0), max(hi, j1)
            lo, hi = max(lo, 0), min(hi, h - 1)
            base = box[c] + i * h
            for j in range(lo, hi + 1):
                bitmap[base + j] = 1
    # runs of the bitmap: counted, then stored, both in one walk down the columns (the bitmap's order);
    # a row's runs come in the order of their first columns
    columns, rows = col_start[count], row_start[count]
    col_ptr = np.zeros(columns + 1, dtype=np.int64)
    row_ptr = np.zeros(rows + 1, dtype=np.int64)
    for c in range(count):
        w, h = widths[c], heights[c]
        for i in range(w):
            base = box[c] + i * h
            runs = 0
            for j in range(h):
                if bitmap[base + j]:
                    if j == 0 or not bitmap[base + j - 1]:
                        runs += 1
                    if i == 0 or not bitmap[base - h + j]:
                        row_ptr[row_start[c] + j + 1] += 1
            col_ptr[col_start[c] + i + 1] = runs
    for k in range(columns):
        col_ptr[k + 1] += col_ptr[k]
    for k in range(rows):
        row_ptr[k + 1] += row_ptr[k]
    col_iv = np.empty((col_ptr[columns], 2), dtype=np.int64)
    row_iv = np.empty((row_ptr[rows], 2), dtype=np.int64)
    row_fill = row_ptr[:-1].copy()
    for c in range(count):
        w, h = widths[c], heights[c]
        for i in range(w):
            base = box[c] + i * h
            q = col_ptr[col_start[c] + i]
            for j in range(h):
                if bitmap[base + j]:
                    if j == 0 or not bitmap[base + j - 1]:
                        col_iv[q, 0] = j
                    if j == h - 1 or not bitmap[base + j + 1]:
                        col_iv[q, 1] = j
                        q += 1
                    r = row_start[c] + j
                    if i == 0 or not bitmap[base - h + j]:
                        row_iv[row_fill[r], 0] = i
                    if i == w - 1 or not bitmap[base + h + j]:
                        row_iv[row_fill[r], 1] = i
                        row_fill[r] += 1
    return col_ptr, col_iv, row_ptr, row_iv


@njit(cache=True)
def _grown(ptr, iv, start, size, other, reverse, flip, padding, out_ptr, out_iv, scratch):
    """The intervals of one orientation, grown by ``padding`` in the 8 directions (as _oriented grows a range).

    Entry e of the result (0 .. size + 2p - 1) covers raw entries e - 2p .. e, each interval raised by p
    and 2p taller; overlapping or touching intervals are merged. Returns the top of the highest interval.
    """
    width = size + 2 * padding
    n = 0
    peak = 0
    for e in range(width):
        out_ptr[e] = n
        k = 0
        for r in range(max(e - 2 * padding, 0), min(e, size - 1) + 1):
            i = start + (size - 1 - r if reverse else r)
            for q in range(ptr[i], ptr[i + 1]):
                if flip:
                    lo, hi = other - 1 - iv[q, 1], other - 1 - iv[q, 0]
                else:
                    lo, hi = iv[q, 0], iv[q, 1]
                # insertion by the first row
                z = k
                while z > 0 and scratch[z - 1, 0] > lo:
                    scratch[z, 0], scratch[z, 1] = scratch[z - 1, 0], scratch[z - 1, 1]
                    z -= 1
                scratch[z, 0], scratch[z, 1] = lo, hi + 2 * padding
                k += 1
        z = 0
        while z < k:
            lo, hi = scratch[z, 0], scratch[z, 1]
            z += 1
            while z < k and scratch[z, 0] <= hi + 1:
                hi = max(hi, scratch[z, 1])
                z += 1
            out_iv[n, 0], out_iv[n, 1] = lo, hi
            n += 1
            peak = max(peak, hi)
    out_ptr[width] = n
    return peak


@njit(cache=True)
def _orient(o, c, widths, heights, col_start, row_start, col_ptr, col_iv, row_ptr, row_iv, padding, out_ptr, out_iv, scratch):
    """(size, peak) of chart c grown in orientation o (as skyline turns it) into out_ptr / out_iv."""
    if o == 0:
        return widths[c], _grown(col_ptr, col_iv, col_start[c], widths[c], heights[c], False, False, padding, out_ptr, out_iv, scratch)
    if o == 1:
        return heights[c], _grown(row_ptr, row_iv, row_start[c], heights[c], widths[c], True, False, padding, out_ptr, out_iv, scratch)
    if o == 2:
        return widths[c], _grown(col_ptr, col_iv, col_start[c], widths[c], heights[c], True, True, padding, out_ptr, out_iv, scratch)
    return heights[c], _grown(row_ptr, row_iv, row_start[c], heights[c], widths[c], False, True, padding, out_ptr, out_iv, scratch)


@njit(cache=True)
def gap_skyline(sequence, widths, heights, col_start, row_start, col_ptr, col_iv, row_ptr, row_iv, padding, span,
                orientations, limit, placed):
    """Place the charts like ``skyline``, but on the atlas's taken texels rather than its skyline.

    A chart's grown texels are intervals per column (``interval_profiles``, grown by ``padding``); each
    chart goes where its top ends lowest (ties: leftmost) with none of its intervals meeting a taken one:
    into holes, notches and under overhangs of the charts placed before it where it fits. Same arguments
    and result as ``skyline``, with the interval profiles in place of the ranges.
    """
    count = widths.shape[0]
    taken_lo = np.empty((span, _MOST_TAKEN), dtype=np.int64)
    taken_hi = np.empty((span, _MOST_TAKEN), dtype=np.int64)
    taken_n = np.zeros(span, dtype=np.int64)
    longest = 1
    most_runs = 1
    for c in range(count):
        longest = max(longest, widths[c] + 2 * padding, heights[c] + 2 * padding)
        for k in range(col_start[c], col_start[c + 1]):
            most_runs = max(most_runs, col_ptr[k + 1] - col_ptr[k])
        for k in range(row_start[c], row_start[c + 1]):
            most_runs = max(most_runs, row_ptr[k + 1] - row_ptr[k])
    out_ptr = np.empty(longest + 1, dtype=np.int64)
    out_iv = np.empty((longest * (2 * padding + 1) * most_runs, 2), dtype=np.int64)
    scratch = np.empty(((2 * padding + 1) * most_runs, 2), dtype=np.int64)
    most = 0
    for s in range(sequence.shape[0]):
        c = sequence[s]
        best_peak = 1 << 62
        best_x, best_y, best_o = 0, 0, 0
        for o in range(orientations):
            size, peak_top = _orient(o, c, widths, heights, col_start, row_start, col_ptr, col_iv, row_ptr, row_iv, padding, out_ptr,
                                     out_iv, scratch)
            width = size + 2 * padding
            if width > span or peak_top >= best_peak:
                continue
            binding = -1  # the atlas column whose taken interval raised y last
            for x in range(span - width + 1):
                if peak_top >= best_peak:
                    break  # not even y = 0 beats the best (ties go to the leftmost)
                # the lowest y at which none of the chart's intervals meets a taken one: every conflict
                # raises y to the least value that clears it (no lower y clears it), so the columns may be
                # checked in any order; they are walked round, from the column that raised y last, until
                # all of them in a row raise nothing (or y can no longer beat the best)
                y = 0
                failed = False
                e = binding - x if x <= binding < x + width else 0
                clean = 0
                while clean < width:
                    column = x + e
                    moved = False
                    for q in range(out_ptr[e], out_ptr[e + 1]):
                        b, t = out_iv[q, 0], out_iv[q, 1]
                        for z in range(taken_n[column]):
                            if taken_hi[column, z] < y + b:
                                continue
                            if taken_lo[column, z] > y + t:
                                break
                            y = taken_hi[column, z] - b + 1
                            moved = True
                    if moved:
                        clean = 0
                        binding = column
                        if y + peak_top >= best_peak:
                            failed = True
                            break
                    else:
                        clean += 1
                    e = e + 1 if e + 1 < width else 0
                if failed:
                    continue
                best_peak = y + peak_top
                best_x, best_y, best_o = x, y, o
        if best_peak == 1 << 62:
            return 1 << 62  # wider than the atlas in every orientation
        size, _ = _orient(best_o, c, widths, heights, col_start, row_start, col_ptr, col_iv, row_ptr, row_iv, padding, out_ptr, out_iv,
                          scratch)
        for e in range(size + 2 * padding):
            column = best_x + e
            for q in range(out_ptr[e], out_ptr[e + 1]):
                _take(taken_lo, taken_hi, taken_n, column, best_y + out_iv[q, 0], best_y + out_iv[q, 1])
        most = max(most, best_peak + 1)
        if most > limit:
            return most
        placed[c, 0] = best_x
        placed[c, 1] = best_y
        placed[c, 2] = best_o
    return most


@njit(cache=True)
def _take(taken_lo, taken_hi, taken_n, column, lo, hi):
    """Add rows lo .. hi to a column's sorted taken intervals (merging; the narrowest gap closes when full)."""
    n = taken_n[column]
    z = 0
    while z < n and taken_hi[column, z] < lo - 1:
        z += 1
    # intervals z .. end - 1 meet or touch [lo, hi]: merge them into one
    end = z
    while end < n and taken_lo[column, end] <= hi + 1:
        lo = min(lo, taken_lo[column, end])
        hi = max(hi, taken_hi[column, end])
        end += 1
    shift = 1 - (end - z)
    if shift > 0:
        for k in range(n - 1, end - 1, -1):
            taken_lo[column, k + 1], taken_hi[column, k + 1] = taken_lo[column, k], taken_hi[column, k]
    elif shift < 0:
        for k in range(end, n):
            taken_lo[column, k + shift], taken_hi[column, k + shift] = taken_lo[column, k], taken_hi[column, k]
    taken_lo[column, z], taken_hi[column, z] = lo, hi
    n += shift
    if n == taken_lo.shape[1]:
        # full: close the narrowest gap (its rows count as taken from now on)
        narrowest, at = 1 << 62, 0
        for k in range(n - 1):
            gap = taken_lo[column, k + 1] - taken_hi[column, k]
            if gap < narrowest:
                narrowest, at = gap, k
        taken_hi[column, at] = taken_hi[column, at + 1]
        for k in range(at + 1, n - 1):
            taken_lo[column, k], taken_hi[column, k] = taken_lo[column, k + 1], taken_hi[column, k + 1]
        n -= 1
    taken_n[column] = n
