"""numba kernels of tangentkit's own charting (see _charts.py): region growing, boundary smoothing, LSCM.

Every kernel is a module-level function with one signature, so numba's disk cache serves every process.
"""

from __future__ import annotations

import heapq
import math

import numpy as np
from numba import njit


@njit(cache=True)
def grow_charts(normals, centroids, adjacency, order, cos_limit, compactness, max_distance, chart):
    """Grow charts from seeds in ``order``: a face joins while its normal is within the cone of the chart's mean.

    normals (m, 3) unit face normals (zero rows for faces without one), centroids (m, 3), adjacency (m, 3)
    face across each edge (-1: none), order (m,) seed order, cos_limit: cosine of the cone's half-angle,
    compactness: weight of the distance to the seed (in the centroids' units) in a face's priority;
    max_distance: no face farther than this from the seed joins (long charts pack badly).
    ``chart`` (m,) int64 is filled; returns the number of charts. A face whose normal leaves the cone of
    its chart's final mean is taken out again and seeds or joins a later chart (seeds always stay), so
    every face ends within ``cos_limit`` of its chart's mean normal or is a seed.
    """
    m = normals.shape[0]
    for f in range(m):
        chart[f] = -1
    count = 0
    members = np.empty(m, dtype=np.int64)
    heap = [(0.0, np.int64(0))]
    heap.pop()
    remaining = m
    while remaining > 0:
        for seed in order:
            if chart[seed] >= 0:
                continue
            label = count
            count += 1
            chart[seed] = label
            members[0] = seed
            size = 1
            sx, sy, sz = normals[seed, 0], normals[seed, 1], normals[seed, 2]
            cx, cy, cz = centroids[seed, 0], centroids[seed, 1], centroids[seed, 2]
            for k in range(3):
                g = adjacency[seed, k]
                if g >= 0 and chart[g] < 0:
                    heapq.heappush(heap, (0.0, g))
            while len(heap) > 0:
                _, f = heapq.heappop(heap)
                if chart[f] >= 0:
                    continue
                length = math.sqrt(sx * sx + sy * sy + sz * sz)
                if length == 0.0:
                    length = 1.0
                ax, ay, az = sx / length, sy / length, sz / length
                d = normals[f, 0] * ax + normals[f, 1] * ay + normals[f, 2] * az
                if d < cos_limit:
                    continue
                dx, dy, dz = centroids[f, 0] - cx, centroids[f, 1] - cy, centroids[f, 2] - cz
                if dx * dx + dy * dy + dz * dz > max_distance * max_distance:
                    continue
                chart[f] = label
                members[size] = f
                size += 1
                sx += normals[f, 0]
                sy += normals[f, 1]
                sz += normals[f, 2]
                for k in range(3):
                    g = adjacency[f, k]
                    if g >= 0 and chart[g] < 0:
                        e = normals[g, 0] * ax + normals[g, 1] * ay + normals[g, 2] * az
                        dx, dy, dz = centroids[g, 0] - cx, centroids[g, 1] - cy, centroids[g, 2] - cz
                        heapq.heappush(heap, ((1.0 - e) + compactness * math.sqrt(dx * dx + dy * dy + dz * dz), g))
            # the final cone: members that drifted out of it leave (the seed stays)
            length = math.sqrt(sx * sx + sy * sy + sz * sz)
            if length == 0.0:
                length = 1.0
            ax, ay, az = sx / length, sy / length, sz / length
            kept = 0
            for i in range(size):
                f = members[i]
                if f != seed and normals[f, 0] * ax + normals[f, 1] * ay + normals[f, 2] * az < cos_limit:
                    chart[f] = -1
                else:
                    kept += 1
            remaining -= kept
    return count


@njit(cache=True)
def chart_axes(normals, areas, chart, count):
    """Unit area-weighted mean normal of every chart (count, 3); +z where the normals cancel."""
    sums = np.zeros((count, 3))
    for f in range(normals.shape[0]):
        c = chart[f]
        for k in range(3):
            sums[c, k] += areas[f] * normals[f, k]
    for c in range(count):
        length = math.sqrt(sums[c, 0] ** 2 + sums[c, 1] ** 2 + sums[c, 2] ** 2)
        if length > 0.0:
            for k in range(3):
                sums[c, k] /= length
        else:
            sums[c, 2] = 1.0
    return sums


@njit(cache=True)
def smooth_boundaries(normals, adjacency, chart, axes, cos_limit, passes):
    """Move a face to the chart that holds at least two of its three neighbours, if it fits that chart's cone.

    Straightens the staircase boundaries that region growing leaves on fine meshes (shorter seams).
    Returns the number of moves. ``axes`` are not updated within a pass.
    """
    moves = 0
    for _ in range(passes):
        moved = 0
        for f in range(normals.shape[0]):
            a, b, c = adjacency[f, 0], adjacency[f, 1], adjacency[f, 2]
            ca = chart[a] if a >= 0 else -1
            cb = chart[b] if b >= 0 else -2
            cc = chart[c] if c >= 0 else -3
            other = -1
            if ca == cb or ca == cc:
                other = ca
            elif cb == cc:
                other = cb
            if other < 0 or other == chart[f]:
                continue
            d = normals[f, 0] * axes[other, 0] + normals[f, 1] * axes[other, 1] + normals[f, 2] * axes[other, 2]
            if d >= cos_limit:
                chart[f] = other
                moved += 1
        moves += moved
        if moved == 0:
            break
    return moves


@njit(cache=True)
def _normal_product(gx, gy, faces, pinned, x, out):
    """out = A^T A x for the LSCM residual operator A (see lscm), zero at pinned vertices."""
    out[:] = 0.0
    for f in range(faces.shape[0]):
        # residuals of grad v - rot90 grad u, rot90 (a, b) = (-b, a): r1 = gx.v + gy.u, r2 = gy.v - gx.u
        r1 = 0.0
        r2 = 0.0
        for j in range(3):
            i = faces[f, j]
            r1 += gx[f, j] * x[i, 1] + gy[f, j] * x[i, 0]
            r2 += gy[f, j] * x[i, 1] - gx[f, j] * x[i, 0]
        for j in range(3):
            i = faces[f, j]
            out[i, 0] += gy[f, j] * r1 - gx[f, j] * r2
            out[i, 1] += gx[f, j] * r1 + gy[f, j] * r2
    for i in range(x.shape[0]):
        if pinned[i]:
            out[i, 0] = 0.0
            out[i, 1] = 0.0


@njit(cache=True)
def lscm(positions, faces, uvs, pinned, iterations, tolerance):
    """Relax ``uvs`` (n, 2) towards the least-squares conformal map of the triangles, in place.

    positions (n, 3), faces (m, 3) into them, pinned (n,) bool: vertices kept where they are (two per
    connected piece make the solution unique). Conjugate gradients on the normal equations of the
    per-face residual ``sqrt(A) (grad v - rot90 grad u)``, Jacobi-preconditioned, from the given UVs,
    for at most ``iterations`` steps or until the residual drops by ``tolerance``. Returns the steps taken.
    """
    n = positions.shape[0]
    m = faces.shape[0]
    # per face, the gradient operator in the face's own frame: grad f = sum_j f_j * (gx[j], gy[j]), times sqrt(area)
    gx = np.zeros((m, 3))
    gy = np.zeros((m, 3))
    for f in range(m):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        e1 = positions[b] - positions[a]
        e2 = positions[c] - positions[a]
        l1 = math.sqrt(e1[0] ** 2 + e1[1] ** 2 + e1[2] ** 2)
        if l1 == 0.0:
            continue
        x1 = l1
        ux, uy, uz = e1[0] / l1, e1[1] / l1, e1[2] / l1
        x2 = e2[0] * ux + e2[1] * uy + e2[2] * uz
        wx, wy, wz = e2[0] - x2 * ux, e2[1] - x2 * uy, e2[2] - x2 * uz
        y2 = math.sqrt(wx * wx + wy * wy + wz * wz)
        area2 = x1 * y2
        if area2 <= 0.0:
            continue
        # local corners (0, 0), (x1, 0), (x2, y2); gradient of the linear function with values f0, f1, f2
        s = math.sqrt(0.5 * area2) / area2  # sqrt(area) / (2 area)
        gx[f, 0] = -y2 * s
        gx[f, 1] = y2 * s
        gx[f, 2] = 0.0
        gy[f, 0] = (x2 - x1) * s
        gy[f, 1] = -x2 * s
        gy[f, 2] = x1 * s
    # Jacobi preconditioner: the diagonal of A^T A (same for u and v)
    diagonal = np.zeros(n)
    for f in range(m):
        for j in range(3):
            diagonal[faces[f, j]] += gx[f, j] ** 2 + gy[f, j] ** 2
    for i in range(n):
        if diagonal[i] <= 0.0 or pinned[i]:
            diagonal[i] = 1.0

    residual = np.empty((n, 2))
    _normal_product(gx, gy, faces, pinned, uvs, residual)
    for i in range(n):
        residual[i, 0] = -residual[i, 0]
        residual[i, 1] = -residual[i, 1]
    z = np.empty((n, 2))
    for i in range(n):
        z[i, 0] = residual[i, 0] / diagonal[i]
        z[i, 1] = residual[i, 1] / diagonal[i]
    p = z.copy()
    q = np.empty((n, 2))
    rz = np.sum(residual * z)
    # a typical squared gradient: a chart that is already conformal (a flat one) stops at once
    reference = 0.0
    for i in range(n):
        reference += diagonal[i] * (uvs[i, 0] ** 2 + uvs[i, 1] ** 2)
    floor = 1e-20 * reference
    start = rz
    steps = 0
    while steps < iterations and rz > tolerance * tolerance * start and rz > floor:
        _normal_product(gx, gy, faces, pinned, p, q)
        pq = np.sum(p * q)
        if pq <= 0.0:
            break
        alpha = rz / pq
        for i in range(n):
            uvs[i, 0] += alpha * p[i, 0]
            uvs[i, 1] += alpha * p[i, 1]
            residual[i, 0] -= alpha * q[i, 0]
            residual[i, 1] -= alpha * q[i, 1]
            z[i, 0] = residual[i, 0] / diagonal[i]
            z[i, 1] = residual[i, 1] / diagonal[i]
        rz_next = np.sum(residual * z)
        beta = rz_next / rz
        rz = rz_next
        for i in range(n):
            p[i, 0] = z[i, 0] + beta * p[i, 0]
            p[i, 1] = z[i, 1] + beta * p[i, 1]
        steps += 1
    return steps


@njit(cache=True)
def merge_small(normals, adjacency, chart, count, axes, min_faces, cos_min):
    """Merge every chart of fewer than ``min_faces`` faces into the neighbour it shares most edges with.

    Only when each of its faces has a normal within ``cos_min`` of that neighbour's axis (so the
    neighbour's planar map keeps them unfolded). Charts merged into are not merged further in this call.
    Returns the number of charts merged away; labels are not compacted.
    """
    m = normals.shape[0]
    size = np.zeros(count, dtype=np.int64)
    for f in range(m):
        size[chart[f]] += 1
    start = np.zeros(count + 1, dtype=np.int64)
    for c in range(count):
        start[c + 1] = start[c] + size[c]
    fill = start[:-1].copy()
    members = np.empty(m, dtype=np.int64)
    for f in range(m):
        members[fill[chart[f]]] = f
        fill[chart[f]] += 1
    target = np.arange(count)
    grown = np.zeros(count, dtype=np.bool_)
    shared = np.zeros(count, dtype=np.int64)
    merged = 0
    for c in range(count):
        if size[c] >= min_faces or size[c] == 0 or grown[c]:
            continue
        best = -1
        touched = []
        for i in range(start[c], start[c + 1]):
            f = members[i]
            for k in range(3):
                g = adjacency[f, k]
                if g < 0:
                    continue
                other = target[chart[g]]
                if other == c:
                    continue
                if shared[other] == 0:
                    touched.append(other)
                shared[other] += 1
                if best < 0 or shared[other] > shared[best]:
                    best = other
        for other in touched:
            shared[other] = 0
        if best < 0:
            continue
        fits = True
        for i in range(start[c], start[c + 1]):
            f = members[i]
            d = normals[f, 0] * axes[best, 0] + normals[f, 1] * axes[best, 1] + normals[f, 2] * axes[best, 2]
            if d <= cos_min:
                fits = False
                break
        if fits:
            target[c] = best
            grown[best] = True
            merged += 1
    for f in range(m):
        chart[f] = target[chart[f]]
    return merged
