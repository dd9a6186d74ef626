"""numba kernels that find charts whose map overlaps itself, and split such a chart in two.

A chart's map is flip-free (the planar map by construction, the conformal one is reverted where it folds
a triangle), but a flip-free map of a curved patch can still cover some of the plane twice: a patch that
rises and comes back over itself (an ear, an overhang), or a conformal map that swings its boundary
round onto itself. Such a map overlaps itself where its outline crosses itself, found by testing the
outline's segments pairwise (a sweep along u), or where the corners about one vertex span more than a
full turn (a fan at the outline wrapping past itself, where no segments cross), each chart on its own.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def _side(ax, ay, bx, by, cx, cy):
    """Twice the signed area of (a, b, c): > 0 when c lies left of a -> b."""
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


@njit(cache=True)
def crossing_charts(uvs, ends, edge_chart, low, count, edge_face, seeds):
    """(count,) bool: the charts two of whose outline edges cross (share an inner point) in the map ``uvs``.

    ``ends`` (e, 2): each outline edge's two chart vertices, sorted by chart and then by ``low``, the lower
    u of its ends; ``edge_chart`` (e,) its chart. Edges that share a chart vertex only touch there and do
    not count; nor does a crossing closer to an endpoint than rounding can tell (1e-12 of the edges' extent).
    ``edge_face`` (e,): the face of each edge; ``seeds`` (count, 2) gets, for a crossing chart, the faces of
    its first two crossing edges (a split between them separates what lies over what)."""
    n_edges = ends.shape[0]
    bad = np.zeros(count, np.bool_)
    i = 0
    while i < n_edges:
        c = edge_chart[i]
        j = i
        while j < n_edges and edge_chart[j] == c:
            j += 1
        for p in range(i, j):
            if bad[c]:
                break
            a, b = ends[p, 0], ends[p, 1]
            ax, ay, bx, by = uvs[a, 0], uvs[a, 1], uvs[b, 0], uvs[b, 1]
            high = max(ax, bx)
            for q in range(p + 1, j):
                if low[q] > high:
                    break  # this and every later edge of the chart lies right of edge p
                c0, d0 = ends[q, 0], ends[q, 1]
                if c0 == a or c0 == b or d0 == a or d0 == b:
                    continue
                cx, cy, dx, dy = uvs[c0, 0], uvs[c0, 1], uvs[d0, 0], uvs[d0, 1]
                if max(cy, dy) < min(ay, by) or max(ay, by) < min(cy, dy):
                    continue
                scale = max(abs(bx - ax), abs(by - ay), abs(dx - cx), abs(dy - cy))
                tiny = 1e-12 * scale * scale
                s1 = _side(ax, ay, bx, by, cx, cy)
                s2 = _side(ax, ay, bx, by, dx, dy)
                s3 = _side(cx, cy, dx, dy, ax, ay)
                s4 = _side(cx, cy, dx, dy, bx, by)
                if ((s1 > tiny and s2 < -tiny) or (s1 < -tiny and s2 > tiny)) and ((s3 > tiny and s4 < -tiny) or (s3 < -tiny and s4 > tiny)):
                    bad[c] = True
                    seeds[c, 0], seeds[c, 1] = edge_face[p], edge_face[q]  # the faces of the two crossing edges
                    break
        i = j
    return bad


@njit(cache=True)
def split_in_two(chart, adjacency, centroids, splitting, count, seeds):
    """Split each chart flagged in ``splitting`` into two connected halves, in place in ``chart``: the faces
    nearer (in steps across shared edges) to one of two seeds than to the other. The seeds are ``seeds[c]``
    (count, 2) where both are faces of chart c, else two far-apart faces (:func:`_far_seeds` from the chart's
    first face). The second halves get the labels count, count + 1, ...; returns the new count."""
    m = chart.shape[0]
    distance = np.full(m, -1, np.int64)
    owner = np.full(m, -1, np.int64)
    queue = np.empty(m, np.int64)
    first = np.full(count, -1, np.int64)
    for f in range(m):
        if splitting[chart[f]] and first[chart[f]] < 0:
            first[chart[f]] = f
    labels = count
    for c in range(count):
        if not splitting[c] or first[c] < 0:
            continue
        if seeds[c, 0] >= 0 and seeds[c, 1] >= 0 and seeds[c, 0] != seeds[c, 1] and chart[seeds[c, 0]] == c and chart[seeds[c, 1]] == c:
            seed_a, seed_b = seeds[c, 0], seeds[c, 1]
        else:
            seed_a, seed_b = _far_seeds(chart, centroids, first[c], c)
        if seed_b == seed_a:
            continue
        # two-source breadth-first search within the chart; ties keep the first seed
        head, tail = 0, 0
        for seed, side in ((seed_a, 0), (seed_b, 1)):
            distance[seed], owner[seed] = 0, side
            queue[tail] = seed
            tail += 1
        while head < tail:
            f = queue[head]
            head += 1
            for k in range(3):
                g = adjacency[f, k]
                if g >= 0 and chart[g] == c and distance[g] < 0:
                    distance[g], owner[g] = distance[f] + 1, owner[f]
                    queue[tail] = g
                    tail += 1
        for q in range(tail):
            f = queue[q]
            if owner[f] == 1:
                chart[f] = labels
            distance[f], owner[f] = -1, -1
        labels += 1
    return labels


@njit(cache=True)
def crowded_charts(uvs, faces, face_chart, count, vertex, over):
    """(count,) bool: the charts in whose map the corners around some vertex span more than a full turn,
    so that triangles meeting only at that vertex overlap near it (a vertex where the chart's outline
    passes twice, or a fan at the outline that wraps a little past itself: no outline edge crosses another
    there). ``faces``: the chart vertices; ``vertex`` (count,) gets such a vertex of each (-1 elsewhere),
    ``over`` (n,) marks every such vertex."""
    total = np.zeros(uvs.shape[0])
    for f in range(faces.shape[0]):
        for k in range(3):
            a, b, c = faces[f, k], faces[f, (k + 1) % 3], faces[f, (k + 2) % 3]
            ux, uy = uvs[b, 0] - uvs[a, 0], uvs[b, 1] - uvs[a, 1]
            vx, vy = uvs[c, 0] - uvs[a, 0], uvs[c, 1] - uvs[a, 1]
            total[a] += np.arctan2(abs(ux * vy - uy * vx), ux * vx + uy * vy)
    bad = np.zeros(count, np.bool_)
    full = 2.0 * np.pi * (1.0 + 1e-9)
    for f in range(faces.shape[0]):
        for k in range(3):
            if total[faces[f, k]] > full:
                over[faces[f, k]] = True
                bad[face_chart[f]] = True
                if vertex[face_chart[f]] < 0:
                    vertex[face_chart[f]] = faces[f, k]
    return bad


@njit(cache=True)
def _far_seeds(chart, centroids, start, c):
    """Two far-apart faces of chart ``c``: the farthest in space from ``start``, then the farthest from that."""
    seed_a = _farthest(chart, centroids, start, c)
    return seed_a, _farthest(chart, centroids, seed_a, c)


@njit(cache=True)
def _farthest(chart, centroids, origin, c):
    """The face of chart ``c`` whose centroid lies farthest from face ``origin``'s (the first such)."""
    found, best = origin, -1.0
    for f in range(chart.shape[0]):
        if chart[f] == c:
            dx = centroids[f, 0] - centroids[origin, 0]
            dy = centroids[f, 1] - centroids[origin, 1]
            dz = centroids[f, 2] - centroids[origin, 2]
            d = dx * dx + dy * dy + dz * dz
            if d > best:
                best, found = d, f
    return found


@njit(cache=True)
def connected_pieces(chart, adjacency, count):
    """Relabel, in place, every piece of a chart that is not connected (across shared edges) to the rest of its
    chart as a chart of its own (a face that left a chart, too tilted for its plane, can cut it in two: one
    map for both pieces could lay one over the other). Returns the new count."""
    m = chart.shape[0]
    seen = np.zeros(m, np.bool_)
    taken = np.zeros(count, np.bool_)
    queue = np.empty(m, np.int64)
    labels = count
    for start in range(m):
        if seen[start]:
            continue
        c = chart[start]
        label = c
        if taken[c]:  # a second piece of chart c
            label = labels
            labels += 1
        taken[c] = True
        head, tail = 0, 1
        queue[0] = start
        seen[start] = True
        while head < tail:
            f = queue[head]
            head += 1
            chart[f] = label
            for k in range(3):
                g = adjacency[f, k]
                if g >= 0 and not seen[g] and chart[g] == c:
                    seen[g] = True
                    queue[tail] = g
                    tail += 1
    return labels
