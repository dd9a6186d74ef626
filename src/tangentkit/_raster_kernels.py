"""numba kernels of the UV rasterizer (see raster.py for the conventions)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def _edge(ax, ay, bx, by, px, py):
    """Signed edge function of (a -> b) at p, computed from a canonical endpoint order.

    Evaluating the shared edge of two triangles from either side gives exactly opposite values, which
    the half-open tie rule below relies on.
    """
    if ax < bx or (ax == bx and ay < by):
        return (bx - ax) * (py - ay) - (by - ay) * (px - ax)
    return -((ax - bx) * (py - by) - (ay - by) * (px - bx))


@njit(cache=True, inline="always")
def _owns_edge(dx, dy):
    """Half-open rule: of an edge and its reverse, exactly one is owned."""
    return dy > 0.0 or (dy == 0.0 and dx > 0.0)


@njit(cache=True, inline="always")
def _inside(x0, y0, x1, y1, x2, y2, sign, px, py, out):
    """Barycentrics of p in a triangle of signed-area sign; True when p is inside under the tie rule."""
    w0 = sign * _edge(x1, y1, x2, y2, px, py)
    w1 = sign * _edge(x2, y2, x0, y0, px, py)
    w2 = sign * _edge(x0, y0, x1, y1, px, py)
    if w0 < 0.0 or w1 < 0.0 or w2 < 0.0:
        return False
    # edges traversed in the positive orientation: (1->2), (2->0), (0->1), reversed when sign < 0
    if w0 == 0.0 and not _owns_edge(sign * (x2 - x1), sign * (y2 - y1)):
        return False
    if w1 == 0.0 and not _owns_edge(sign * (x0 - x2), sign * (y0 - y2)):
        return False
    if w2 == 0.0 and not _owns_edge(sign * (x1 - x0), sign * (y1 - y0)):
        return False
    total = w0 + w1 + w2
    out[0] = w0 / total
    out[1] = w1 / total
    out[2] = w2 / total
    return True


@njit(cache=True, inline="always")
def _sample_weights(tri, f, px, py, out):
    """Barycentrics of p in triangle f with the arithmetic of sample_pass; True when p is inside."""
    x0, y0 = tri[f, 0, 0], tri[f, 0, 1]
    x1, y1 = tri[f, 1, 0], tri[f, 1, 1]
    x2, y2 = tri[f, 2, 0], tri[f, 2, 1]
    area = (x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0)
    if area == 0.0:
        return False  # zero UV area: no sample can be inside
    sign = 1.0 if area > 0.0 else -1.0
    return _inside(x0, y0, x1, y1, x2, y2, sign, px, py, out)


_EPS = 2.220446049250313e-16


@njit(cache=True, inline="always")
def _row_bounds(x0, y0, x1, y1, x2, y2, sign, py, reach, bounds):
    """Where the row ``py`` crosses a triangle of signed area ``sign``, for scans that test only near its edges.

    Fills ``bounds`` with ``(outside_below, inside_above, inside_below, outside_above)`` in x: a point of the
    row left of the first or right of the last is farther than ``reach`` from the triangle (``reach`` 0: not
    inside it, under :func:`_inside`'s tie rule); one strictly between the middle two is inside it, with all
    three edge functions positive, by :func:`_inside`'s own arithmetic. Points between are left to the exact
    tests. Each crossing's margin bounds the rounding of both evaluations (the edge function of coordinates of
    magnitude ``m`` is off by less than ``64 eps m^2``). Returns False when no point of the row can qualify.
    """
    m = max(abs(x0), abs(y0), abs(x1), abs(y1), abs(x2), abs(y2), abs(py)) + 2.0
    error = 64.0 * _EPS * m * m
    far = reach * (1.0 + 1e-9) + 1e-9 + error / m if reach > 0.0 else 0.0  # and a distance's own rounding
    lo_out, lo_in, hi_in, hi_out = -math.inf, -math.inf, math.inf, math.inf
    for e in range(3):
        if e == 0:
            ax, ay, bx, by = x1, y1, x2, y2
        elif e == 1:
            ax, ay, bx, by = x2, y2, x0, y0
        else:
            ax, ay, bx, by = x0, y0, x1, y1
        dx, dy = bx - ax, by - ay
        if dy == 0.0:  # constant along the row, and exactly so: decided once, with the tie rule
            s = sign * _edge(ax, ay, bx, by, ax, py)
            if s < 0.0 or (s == 0.0 and not _owns_edge(sign * dx, sign * dy)):
                if reach == 0.0 or -s > far * abs(dx) + error:
                    return False
                lo_in = math.inf  # outside, but within reach: nothing here is surely inside
            continue
        q = dx * (py - ay) / dy
        crossing = ax + q
        margin = 2.0 * error / abs(dy) + 16.0 * _EPS * (abs(ax) + abs(q) + abs(crossing)) + 1e-12
        widen = far * math.sqrt(dx * dx + dy * dy) / abs(dy)
        if not (math.isfinite(crossing) and math.isfinite(margin) and math.isfinite(widen)):
            lo_in = math.inf  # no usable crossing: this edge bounds nothing, so every point is tested
            continue
        if sign * dy < 0.0:  # the edge function grows with x: the inside is right of the crossing
            lo_out = max(lo_out, crossing - margin - widen)
            lo_in = max(lo_in, crossing + margin)
        else:
            hi_out = min(hi_out, crossing + margin + widen)
            hi_in = min(hi_in, crossing - margin)
    bounds[0], bounds[1], bounds[2], bounds[3] = lo_out, lo_in, hi_in, hi_out
    return lo_out <= hi_out


@njit(cache=True, inline="always")
def _column_range(bounds, c0, c1):
    """The columns ``c0 <= c <= c1`` whose centre ``c + 0.5`` is not left of ``bounds[0]`` nor right of ``bounds[3]``."""
    first, last = c0, c1
    if bounds[0] - 0.5 > c0:
        first = int(math.floor(bounds[0] - 0.5)) if bounds[0] - 0.5 < c1 else c1 + 1
    if bounds[3] - 0.5 < c1:
        last = int(math.ceil(bounds[3] - 0.5)) if bounds[3] - 0.5 > c0 else c0 - 1
    return first, last


@njit(cache=True, nogil=True)
def sample_pass(tri, height, width, samples, texel_samples, owner, top, left, row0, row1, exhaustive=False):
    """Assign every sample point of rows ``row0 <= r < row1`` inside a triangle to the first such triangle;
    return the overlap count.

    The grid is the ``height x width`` window of texels whose first is (``top``, ``left``) of the map
    (0, 0: the whole map), and ``row0``, ``row1`` count from ``top``; coordinates stay the map's, so each
    texel's entries are the whole map's.

    Texel ``t`` has ``texel_samples[t] <= samples`` stratified samples per axis; its slots in ``owner``
    are the first ``texel_samples[t] ** 2`` of its ``samples ** 2``, the rest stay -1.
    Only the owner is stored: full-size weight arrays cost more in page faults than recomputing the
    weights of the covered samples (compact does, with the same arithmetic).

    With one sample per texel each row of a triangle is scanned over its span only (:func:`_row_bounds`):
    the texel centres surely inside are taken without a test, and only those near an edge are tested.
    ``exhaustive`` tests every centre of the bounding box instead (the same result: the tests' reference).
    """
    sub = samples * samples
    overlaps = 0
    scratch = np.empty(3)
    bounds = np.empty(4)
    for f in range(tri.shape[0]):
        x0, y0 = tri[f, 0, 0], tri[f, 0, 1]
        x1, y1 = tri[f, 1, 0], tri[f, 1, 1]
        x2, y2 = tri[f, 2, 0], tri[f, 2, 1]
        area = (x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0)
        if area == 0.0:
            continue  # zero UV area: no sample can be inside
        sign = 1.0 if area > 0.0 else -1.0
        c0 = max(int(math.floor(min(x0, x1, x2))), left)
        c1 = min(int(math.floor(max(x0, x1, x2))), left + width - 1)
        r0 = max(int(math.floor(min(y0, y1, y2))), top + row0)
        r1 = min(int(math.floor(max(y0, y1, y2))), top + row1 - 1)
        if samples == 1 and not exhaustive:  # texel centres: each row's span, exact tests only near the edges
            for r in range(r0, r1 + 1):
                py = r + 0.5
                if not _row_bounds(x0, y0, x1, y1, x2, y2, sign, py, 0.0, bounds):
                    continue
                first, last = _column_range(bounds, c0, c1)
                for c in range(first, last + 1):
                    px = c + 0.5
                    if px < bounds[0] or px > bounds[3]:
                        continue
                    if (bounds[1] < px < bounds[2]) or _inside(x0, y0, x1, y1, x2, y2, sign, px, py, scratch):
                        index = (r - top) * width + c - left
                        if owner[index] >= 0:
                            overlaps += 1
                        else:
                            owner[index] = f
            continue
        for r in range(r0, r1 + 1):
            for c in range(c0, c1 + 1):
                base = ((r - top) * width + c - left) * sub
                n = texel_samples[(r - top) * width + c - left]
                for b in range(n):
                    py = r + (b + 0.5) / n
                    for a in range(n):
                        px = c + (a + 0.5) / n
                        if _inside(x0, y0, x1, y1, x2, y2, sign, px, py, scratch):
                            index = base + b * n + a
                            if owner[index] >= 0:
                                overlaps += 1
                            else:
                                owner[index] = f
    return overlaps


@njit(cache=True, nogil=True)
def _closest(tri, f, px, py, out):
    """Closest point of triangle f to p (Ericson, Real-Time Collision Detection 5.1.5): barycentrics, distance."""
    ax, ay = tri[f, 0, 0], tri[f, 0, 1]
    bx, by = tri[f, 1, 0], tri[f, 1, 1]
    cx, cy = tri[f, 2, 0], tri[f, 2, 1]
    abx, aby, acx, acy = bx - ax, by - ay, cx - ax, cy - ay
    apx, apy = px - ax, py - ay
    d1 = abx * apx + aby * apy
    d2 = acx * apx + acy * apy
    if d1 <= 0.0 and d2 <= 0.0:
        out[0], out[1], out[2] = 1.0, 0.0, 0.0
    else:
        bpx, bpy = px - bx, py - by
        d3 = abx * bpx + aby * bpy
        d4 = acx * bpx + acy * bpy
        cpx, cpy = px - cx, py - cy
        d5 = abx * cpx + aby * cpy
        d6 = acx * cpx + acy * cpy
        vc = d1 * d4 - d3 * d2
        vb = d5 * d2 - d1 * d6
        va = d3 * d6 - d5 * d4
        if d3 >= 0.0 and d4 <= d3:
            out[0], out[1], out[2] = 0.0, 1.0, 0.0
        elif d6 >= 0.0 and d5 <= d6:
            out[0], out[1], out[2] = 0.0, 0.0, 1.0
        elif vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
            t = d1 / (d1 - d3)
            out[0], out[1], out[2] = 1.0 - t, t, 0.0
        elif vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
            t = d2 / (d2 - d6)
            out[0], out[1], out[2] = 1.0 - t, 0.0, t
        elif va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
            t = (d4 - d3) / ((d4 - d3) + (d5 - d6))
            out[0], out[1], out[2] = 0.0, 1.0 - t, t
        else:
            total = va + vb + vc
            out[0], out[1], out[2] = va / total, vb / total, vc / total
    qx = out[0] * ax + out[1] * bx + out[2] * cx
    qy = out[0] * ay + out[1] * by + out[2] * cy
    return math.sqrt((qx - px) ** 2 + (qy - py) ** 2)


@njit(cache=True, inline="always")
def _covered(owner, texel, sub):
    for s in range(texel * sub, (texel + 1) * sub):
        if owner[s] >= 0:
            return True
    return False


@njit(cache=True, nogil=True)
def conservative_pass(tri, height, width, sub, owner, extra_owner, distance, top, left, row0, row1, exhaustive=False):
    """Give each uncovered texel of rows ``row0 <= r < row1`` that a triangle touches the nearest such
    triangle (extra_owner, distance); the window and rows as in :func:`sample_pass`.

    ``distance`` may be uninitialized: it is read only where ``extra_owner`` is set. Each row is scanned only
    where a texel centre may be within reach and (one sample per texel) not surely inside the triangle
    (:func:`_row_bounds`); ``exhaustive`` scans the whole box (the same result: the tests' reference).
    """
    reach = math.sqrt(0.5)  # a triangle within this of the centre touches the texel's circumcircle
    scratch = np.empty(3)
    bounds = np.empty(4)
    for f in range(tri.shape[0]):
        x0, y0 = tri[f, 0, 0], tri[f, 0, 1]
        area = (tri[f, 1, 0] - x0) * (tri[f, 2, 1] - y0) - (tri[f, 1, 1] - y0) * (tri[f, 2, 0] - x0)
        if area == 0.0:
            continue  # no UV footprint: nothing of the texture belongs to it
        xmin = min(tri[f, 0, 0], tri[f, 1, 0], tri[f, 2, 0])
        xmax = max(tri[f, 0, 0], tri[f, 1, 0], tri[f, 2, 0])
        ymin = min(tri[f, 0, 1], tri[f, 1, 1], tri[f, 2, 1])
        ymax = max(tri[f, 0, 1], tri[f, 1, 1], tri[f, 2, 1])
        c0 = max(int(math.floor(xmin - reach)), left)
        c1 = min(int(math.floor(xmax + reach)), left + width - 1)
        r0 = max(int(math.floor(ymin - reach)), top + row0)
        r1 = min(int(math.floor(ymax + reach)), top + row1 - 1)
        sign = 1.0 if area > 0.0 else -1.0
        for r in range(r0, r1 + 1):
            first, last = c0, c1
            if not exhaustive:  # only the columns near the triangle's edges: farther out none is in reach,
                # and (one sample per texel) farther in every one is covered
                if not _row_bounds(x0, y0, tri[f, 1, 0], tri[f, 1, 1], tri[f, 2, 0], tri[f, 2, 1], sign, r + 0.5, reach, bounds):
                    continue
                first, last = _column_range(bounds, c0, c1)
            for c in range(first, last + 1):
                if not exhaustive:
                    px = c + 0.5
                    if px < bounds[0] or px > bounds[3] or (sub == 1 and bounds[1] < px < bounds[2]):
                        continue
                texel = (r - top) * width + c - left
                if _covered(owner, texel, sub):
                    continue
                d = _closest(tri, f, c + 0.5, r + 0.5, scratch)
                if d < reach and (extra_owner[texel] < 0 or d < distance[texel]):
                    distance[texel] = d
                    extra_owner[texel] = f


@njit(cache=True, nogil=True)
def count_entries(owner, sub, extra_owner, counts, texel0, texel1):
    """Entries of texels ``texel0 <= t < texel1`` into ``counts``: covered samples, or 1 for a conservative
    entry; returns their sum."""
    total = 0
    for t in range(texel0, texel1):
        n = 0
        for s in range(t * sub, (t + 1) * sub):
            if owner[s] >= 0:
                n += 1
        if n == 0 and extra_owner[t] >= 0:
            n = 1
        counts[t] = n
        total += n
    return total


@njit(cache=True, nogil=True)
def compact(tri, owner, samples, texel_samples, width, extra_owner, counts, top, left, texel0, texel1, start, texels, triangles, barycentrics, conservative):
    """The entries of texels ``texel0 <= t < texel1`` (counted by :func:`count_entries`; flat in the window
    of :func:`sample_pass`) written in texel order from row ``start`` of the flat output arrays.

    Weights are computed here, for the entries only, with the arithmetic of the passes that chose them.
    """
    sub = samples * samples
    scratch = np.empty(3)
    k = start
    if sub == 1 and texel0 % width == 0 and texel1 % width == 0:  # whole rows of texel centres
        _compact_centres(tri, owner, width, extra_owner, counts, top, left, texel0 // width, texel1 // width, k, texels, triangles, barycentrics, conservative)
        return
    for t in range(texel0, texel1):
        if counts[t] == 0:
            continue
        r, c = top + t // width, left + t % width
        n = texel_samples[t]
        found = False
        for s in range(t * sub, t * sub + n * n):
            f = owner[s]
            if f >= 0:
                b, a = (s - t * sub) // n, (s - t * sub) % n
                _sample_weights(tri, f, c + (a + 0.5) / n, r + (b + 0.5) / n, scratch)
                texels[k] = t
                triangles[k] = f
                barycentrics[k, :] = scratch
                conservative[k] = False
                k += 1
                found = True
        if not found:
            _closest(tri, extra_owner[t], c + 0.5, r + 0.5, scratch)
            texels[k] = t
            triangles[k] = extra_owner[t]
            barycentrics[k, :] = scratch
            conservative[k] = True
            k += 1


@njit(cache=True, nogil=True)
def _compact_centres(tri, owner, width, extra_owner, counts, top, left, row0, row1, k, texels, triangles, barycentrics, conservative):
    """:func:`compact` of whole rows with one sample (the centre) per texel, row by row: the same entries and
    weights, with each triangle's corners and orientation read once per run of texels it owns."""
    scratch = np.empty(3)
    last = -1
    x0 = y0 = x1 = y1 = x2 = y2 = sign = 0.0
    for row in range(row0, row1):
        py = top + row + 0.5
        for col in range(width):
            t = row * width + col
            if counts[t] == 0:
                continue
            f = owner[t]
            px = left + col + 0.5
            if f >= 0:
                if f != last:
                    x0, y0 = tri[f, 0, 0], tri[f, 0, 1]
                    x1, y1 = tri[f, 1, 0], tri[f, 1, 1]
                    x2, y2 = tri[f, 2, 0], tri[f, 2, 1]
                    area = (x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0)
                    sign = 1.0 if area > 0.0 else -1.0  # never 0: the sample pass skips zero-area triangles
                    last = f
                _inside(x0, y0, x1, y1, x2, y2, sign, px, py, scratch)
                conservative[k] = False
            else:
                f = extra_owner[t]
                _closest(tri, f, px, py, scratch)
                conservative[k] = True
            texels[k] = t
            triangles[k] = f
            barycentrics[k, 0], barycentrics[k, 1], barycentrics[k, 2] = scratch[0], scratch[1], scratch[2]
            k += 1


@njit(cache=True, nogil=True)
def rasterize(tri, height, width, samples, texel_samples, owner, extra_owner, distance, counts, top, left, row0, row1):
    """The passes of rows ``row0 <= r < row1`` (of the window at ``top``, ``left``) in one call: samples,
    conservative entries and the entry counts, so one band of rows runs on its own thread (no GIL between
    passes: a concurrent thread holding it would stall their hand-offs). Each texel sees the triangles in
    face order whatever the bands, so the result does not depend on them. Returns (overlaps, entries)."""
    overlaps = sample_pass(tri, height, width, samples, texel_samples, owner, top, left, row0, row1)
    conservative_pass(tri, height, width, samples * samples, owner, extra_owner, distance, top, left, row0, row1)
    return overlaps, count_entries(owner, samples * samples, extra_owner, counts, row0 * width, row1 * width)
