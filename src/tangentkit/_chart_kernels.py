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
def unify_flat_patches(positions, faces, normals, areas, adjacency, chart, axes, cos_limit, same_cosine, min_faces):
    """Give every flat patch split between charts to the one that holds most of its area, where it fits that cone.

    A flat patch: faces joined across edges whose normals agree to ``same_cosine`` (a planar quad's two
    triangles, a cylinder's column of quads, a box's side). Region growing can split one between two charts
    (a cut that jogs a column over along a cylinder); moving it whole to one side leaves the cut straight and
    shorter. The patch moves only when that shortens the cut (the moved faces' edges on a chart boundary,
    before and after) and its normal is within ``cos_limit`` of the receiving chart's axis. Returns the
    number of faces moved (``axes`` are not updated). Only patches of ``min_faces`` or more count: on a
    curved surface two triangles can meet flat by chance, and moving one of them is no straighter a cut.
    """
    m = normals.shape[0]
    patch = np.full(m, -1, dtype=np.int64)
    stack = np.empty(m, dtype=np.int64)
    patches = 0
    for seed in range(m):
        if patch[seed] >= 0:
            continue
        patch[seed] = patches
        stack[0] = seed
        depth = 1
        while depth > 0:
            depth -= 1
            f = stack[depth]
            for k in range(3):
                g = adjacency[f, k]
                if g < 0 or patch[g] >= 0:
                    continue
                if normals[f, 0] * normals[g, 0] + normals[f, 1] * normals[g, 1] + normals[f, 2] * normals[g, 2] >= same_cosine:
                    patch[g] = patches
                    stack[depth] = g
                    depth += 1
        patches += 1
    # the faces of every patch together (a counting sort by patch), then per patch its charts' areas
    start, members = _grouped(patch, patches)
    moved = 0
    labels = np.empty(8, dtype=np.int64)
    totals = np.empty(8)
    for p in range(patches):
        lo, hi = start[p], start[p + 1]
        if hi - lo < max(min_faces, 2):
            continue
        distinct = 0
        for r in range(lo, hi):
            c = chart[members[r]]
            z = 0
            while z < distinct and labels[z] != c:
                z += 1
            if z == distinct:
                if distinct == labels.shape[0]:
                    break  # a patch over more than 8 charts stays as it is
                labels[z] = c
                totals[z] = 0.0
                distinct += 1
            totals[z] += areas[members[r]]
        if distinct < 2 or z == labels.shape[0]:
            continue
        best = 0
        for z in range(1, distinct):
            if totals[z] > totals[best]:
                best = z
        target = labels[best]
        f0 = members[lo]
        if normals[f0, 0] * axes[target, 0] + normals[f0, 1] * axes[target, 1] + normals[f0, 2] * axes[target, 2] < cos_limit:
            continue
        # every face of the patch, not only the first, within the cone (the patch may bend by same_cosine per edge)
        fits = True
        for r in range(lo, hi):
            f = members[r]
            if normals[f, 0] * axes[target, 0] + normals[f, 1] * axes[target, 1] + normals[f, 2] * axes[target, 2] < cos_limit:
                fits = False
                break
        if not fits:
            continue
        # the cut's length along the faces that would move, before and after (an edge between two of them
        # counts twice both times)
        before = 0.0
        after = 0.0
        for r in range(lo, hi):
            f = members[r]
            if chart[f] == target:
                continue
            for k in range(3):
                g = adjacency[f, k]
                if g < 0:
                    continue
                a, b = faces[f, k], faces[f, k + 1 if k < 2 else 0]
                length = math.sqrt((positions[a, 0] - positions[b, 0]) ** 2 + (positions[a, 1] - positions[b, 1]) ** 2
                                   + (positions[a, 2] - positions[b, 2]) ** 2)
                if chart[g] != chart[f]:
                    before += length
                if chart[g] != target and patch[g] != p:
                    after += length
        if not after < before * (1.0 - 1e-9):
            continue
        for r in range(lo, hi):
            f = members[r]
            if chart[f] != target:
                chart[f] = target
                moved += 1
    return moved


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
def unfold_developable(positions, faces, neighbours, face_chart, vertex_chart, pin_low, pin_high, uvs, tolerance, min_faces):
    """Replace the UVs of every chart of ``min_faces`` or more that unfolds flat without stretch by that unfolding; returns how many.

    positions (n, 3), faces (m, 3) into them, neighbours (m, 3): the face of the same chart across each edge
    (-1: none), face_chart (m,), vertex_chart (n,), pin_low / pin_high (count,): the chart's two pinned
    vertices (-1: no chart), uvs (n, 2) in and out. Each chart's faces are laid flat one by one from a seed
    across its edges (every face keeps its edge lengths); where every face of the unfolding keeps its
    3D edge lengths to ``tolerance`` (relative) with a positive orientation, the chart is developable (a
    cylinder, a cone, a folded sheet) and the unfolding is conformal: moved by the similarity that puts
    the two pinned vertices where ``uvs`` has them, it is the least-squares conformal map with those pins,
    which ``lscm`` then need not iterate towards.
    """
    m = faces.shape[0]
    n = positions.shape[0]
    count = pin_low.shape[0]
    flat = np.zeros((n, 2))
    placed = np.zeros(n, dtype=np.bool_)
    seen = np.zeros(m, dtype=np.bool_)
    seeded = np.zeros(count, dtype=np.bool_)
    queue = np.empty(m, dtype=np.int64)
    size = np.zeros(count, dtype=np.int64)
    for f in range(m):
        size[face_chart[f]] += 1
    for seed in range(m):
        chart = face_chart[seed]
        if seeded[chart] or size[chart] < min_faces:
            continue
        seeded[chart] = True
        a, b, c = faces[seed, 0], faces[seed, 1], faces[seed, 2]
        e1 = positions[b] - positions[a]
        e2 = positions[c] - positions[a]
        l1 = math.sqrt(e1[0] ** 2 + e1[1] ** 2 + e1[2] ** 2)
        if l1 == 0.0:
            continue
        x2 = (e2[0] * e1[0] + e2[1] * e1[1] + e2[2] * e1[2]) / l1
        y2 = math.sqrt(max(e2[0] ** 2 + e2[1] ** 2 + e2[2] ** 2 - x2 * x2, 0.0))
        flat[a, 0], flat[a, 1] = 0.0, 0.0
        flat[b, 0], flat[b, 1] = l1, 0.0
        flat[c, 0], flat[c, 1] = x2, y2
        placed[a] = placed[b] = placed[c] = True
        seen[seed] = True
        head, tail = 0, 1
        queue[0] = seed
        while head < tail:
            f = queue[head]
            head += 1
            for k in range(3):
                g = neighbours[f, k]
                if g < 0 or seen[g]:
                    continue
                seen[g] = True
                queue[tail] = g
                tail += 1
                p, q = faces[f, k], faces[f, (k + 1) % 3]
                j = 0
                while faces[g, j] == p or faces[g, j] == q:
                    j += 1
                r, s1, s2 = faces[g, j], faces[g, (j + 1) % 3], faces[g, (j + 2) % 3]
                if placed[r] or not (placed[s1] and placed[s2]):
                    continue
                # r goes to the left of s1 -> s2 (g is counter-clockwise in UV, as (r, s1, s2)), at its 3D
                # distance along and across that edge
                dx, dy, dz = positions[s2, 0] - positions[s1, 0], positions[s2, 1] - positions[s1, 1], positions[s2, 2] - positions[s1, 2]
                length = math.sqrt(dx * dx + dy * dy + dz * dz)
                if length == 0.0:
                    continue
                rx, ry, rz = positions[r, 0] - positions[s1, 0], positions[r, 1] - positions[s1, 1], positions[r, 2] - positions[s1, 2]
                along = (rx * dx + ry * dy + rz * dz) / length
                across = math.sqrt(max(rx * rx + ry * ry + rz * rz - along * along, 0.0))
                u, v = flat[s2, 0] - flat[s1, 0], flat[s2, 1] - flat[s1, 1]
                flat_length = math.sqrt(u * u + v * v)
                if flat_length == 0.0:
                    continue
                u, v = u / flat_length, v / flat_length
                flat[r, 0] = flat[s1, 0] + along * u - across * v
                flat[r, 1] = flat[s1, 1] + along * v + across * u
                placed[r] = True
    # developable: every face of the chart reached, all of its edges at their 3D lengths, turned counter-clockwise
    good = seeded.copy()
    for f in range(m):
        chart = face_chart[f]
        if not good[chart]:
            continue
        if not seen[f]:
            good[chart] = False
            continue
        signed = 0.0
        for k in range(3):
            a, b = faces[f, k], faces[f, (k + 1) % 3]
            if not (placed[a] and placed[b]):
                good[chart] = False
                break
            dx, dy, dz = positions[b, 0] - positions[a, 0], positions[b, 1] - positions[a, 1], positions[b, 2] - positions[a, 2]
            true_length = math.sqrt(dx * dx + dy * dy + dz * dz)
            u, v = flat[b, 0] - flat[a, 0], flat[b, 1] - flat[a, 1]
            if abs(math.sqrt(u * u + v * v) - true_length) > tolerance * true_length:
                good[chart] = False
                break
            signed += flat[a, 0] * flat[b, 1] - flat[b, 0] * flat[a, 1]
        if good[chart] and not signed > 0.0:
            good[chart] = False
    # the similarity w -> alpha w + beta (complex numbers) that takes the pins of the unfolding to their UVs
    alpha_re = np.zeros(count)
    alpha_im = np.zeros(count)
    beta_re = np.zeros(count)
    beta_im = np.zeros(count)
    unfolded = 0
    for chart in range(count):
        low, high = pin_low[chart], pin_high[chart]
        if not good[chart] or low < 0 or high < 0 or low == high:
            good[chart] = False
            continue
        wr, wi = flat[high, 0] - flat[low, 0], flat[high, 1] - flat[low, 1]
        zr, zi = uvs[high, 0] - uvs[low, 0], uvs[high, 1] - uvs[low, 1]
        norm = wr * wr + wi * wi
        if norm == 0.0:
            good[chart] = False
            continue
        ar, ai = (zr * wr + zi * wi) / norm, (zi * wr - zr * wi) / norm
        alpha_re[chart], alpha_im[chart] = ar, ai
        beta_re[chart] = uvs[low, 0] - (ar * flat[low, 0] - ai * flat[low, 1])
        beta_im[chart] = uvs[low, 1] - (ar * flat[low, 1] + ai * flat[low, 0])
        unfolded += 1
    for i in range(n):
        chart = vertex_chart[i]
        if good[chart] and placed[i] and i != pin_low[chart] and i != pin_high[chart]:  # the pins stay exactly
            ar, ai = alpha_re[chart], alpha_im[chart]
            x, y = flat[i, 0], flat[i, 1]
            uvs[i, 0] = ar * x - ai * y + beta_re[chart]
            uvs[i, 1] = ar * y + ai * x + beta_im[chart]
    return unfolded


@njit(cache=True)
def chart_pins(u, vertex_chart, count):
    """Per chart its vertex of least ``u`` (the first such vertex) and of greatest ``u`` (the last such),
    -1 for a chart without vertices, and the (n,) mask of those pins: what sorting the vertices by
    (chart, u) stably and taking each chart's first and last gives, in one pass."""
    low = np.full(count, -1, np.int64)
    high = np.full(count, -1, np.int64)
    for i in range(u.shape[0]):
        c = vertex_chart[i]
        if low[c] < 0 or u[i] < u[low[c]]:
            low[c] = i
        if high[c] < 0 or u[i] >= u[high[c]]:
            high[c] = i
    pinned = np.zeros(u.shape[0], np.bool_)
    for c in range(count):
        if low[c] >= 0:
            pinned[low[c]] = True
            pinned[high[c]] = True
    return low, high, pinned


@njit(cache=True)
def among(adjacency, subset):
    """The adjacency (m, 3) of the faces ``subset`` only (k,), numbered among them: -1 across to a face outside."""
    local = np.full(adjacency.shape[0], -1, np.int64)
    for i in range(subset.shape[0]):
        local[subset[i]] = i
    out = np.empty((subset.shape[0], 3), np.int64)
    for i in range(subset.shape[0]):
        for e in range(3):
            g = adjacency[subset[i], e]
            out[i, e] = local[g] if g >= 0 else -1
    return out


@njit(cache=True, inline="always")
def _dot(a, b):
    """Sum of a * b over (n, 2) arrays, in row order (the order numba's np.sum(a * b) adds in, without the temporary)."""
    total = 0.0
    for i in range(a.shape[0]):
        total += a[i, 0] * b[i, 0]
        total += a[i, 1] * b[i, 1]
    return total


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
    rz = _dot(residual, z)
    # a typical squared gradient: a chart that is already conformal (a flat one) stops at once
    reference = 0.0
    for i in range(n):
        reference += diagonal[i] * (uvs[i, 0] ** 2 + uvs[i, 1] ** 2)
    floor = 1e-20 * reference
    start = rz
    steps = 0
    while steps < iterations and rz > tolerance * tolerance * start and rz > floor:
        _normal_product(gx, gy, faces, pinned, p, q)
        pq = _dot(p, q)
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
        rz_next = _dot(residual, z)
        beta = rz_next / rz
        rz = rz_next
        for i in range(n):
            p[i, 0] = z[i, 0] + beta * p[i, 0]
            p[i, 1] = z[i, 1] + beta * p[i, 1]
        steps += 1
    return steps


@njit(cache=True, nogil=True)
def lscm_charts(positions, faces, uvs, pinned, iterations, tolerance, face_chart, vertex_chart, count, charts):
    """:func:`lscm` of each of ``charts`` (k,) on its own, in place: every chart its own conjugate gradients
    (its own steps, its own stop), so a chart's result does not depend on which charts share the call.

    positions (n, 3), faces (m, 3), uvs (n, 2), pinned (n,) as in lscm; face_chart (m,) and vertex_chart
    (n,): the chart, 0 .. count - 1, of every face and vertex (a chart's faces use only its own vertices).
    Returns the steps taken, summed over the charts.
    """
    n = positions.shape[0]
    m = faces.shape[0]
    wanted = np.zeros(count, np.bool_)
    for i in range(charts.shape[0]):
        wanted[charts[i]] = True
    # the chosen charts' faces and vertices, grouped by chart (in index order within each), and every
    # vertex's index within its chart
    face_start = np.zeros(count + 1, np.int64)
    vertex_start = np.zeros(count + 1, np.int64)
    for f in range(m):
        if wanted[face_chart[f]]:
            face_start[face_chart[f] + 1] += 1
    for v in range(n):
        if wanted[vertex_chart[v]]:
            vertex_start[vertex_chart[v] + 1] += 1
    for c in range(count):
        face_start[c + 1] += face_start[c]
        vertex_start[c + 1] += vertex_start[c]
    face_members = np.empty(face_start[count], np.int64)
    vertex_members = np.empty(vertex_start[count], np.int64)
    local = np.full(n, -1, np.int64)
    fill = face_start[:-1].copy()
    for f in range(m):
        c = face_chart[f]
        if wanted[c]:
            face_members[fill[c]] = f
            fill[c] += 1
    fill = vertex_start[:-1].copy()
    for v in range(n):
        c = vertex_chart[v]
        if wanted[c]:
            local[v] = fill[c] - vertex_start[c]
            vertex_members[fill[c]] = v
            fill[c] += 1
    steps = 0
    for i in range(charts.shape[0]):
        c = charts[i]
        f0, f1 = face_start[c], face_start[c + 1]
        v0, v1 = vertex_start[c], vertex_start[c + 1]
        if f1 == f0:
            continue
        k = v1 - v0
        chart_positions = np.empty((k, 3))
        chart_uvs = np.empty((k, 2))
        chart_pinned = np.empty(k, np.bool_)
        for j in range(k):
            v = vertex_members[v0 + j]
            for a in range(3):
                chart_positions[j, a] = positions[v, a]
            chart_uvs[j, 0] = uvs[v, 0]
            chart_uvs[j, 1] = uvs[v, 1]
            chart_pinned[j] = pinned[v]
        chart_faces = np.empty((f1 - f0, 3), np.int64)
        for j in range(f1 - f0):
            f = face_members[f0 + j]
            for a in range(3):
                chart_faces[j, a] = local[faces[f, a]]
        steps += lscm(chart_positions, chart_faces, chart_uvs, chart_pinned, iterations, tolerance)
        for j in range(k):
            v = vertex_members[v0 + j]
            uvs[v, 0] = chart_uvs[j, 0]
            uvs[v, 1] = chart_uvs[j, 1]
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


@njit(cache=True)
def smoothed_normals(normals, areas, adjacency, passes, crease):
    """Face normals averaged (area-weighted) with the neighbours across edges whose normals' cosine is above ``crease``."""
    m = normals.shape[0]
    smooth = normals.copy()
    total = np.empty((m, 3))
    for _ in range(passes):
        for f in range(m):
            tx, ty, tz = smooth[f, 0] * areas[f], smooth[f, 1] * areas[f], smooth[f, 2] * areas[f]
            for k in range(3):
                g = adjacency[f, k]
                if g < 0:
                    continue
                if normals[g, 0] * normals[f, 0] + normals[g, 1] * normals[f, 1] + normals[g, 2] * normals[f, 2] > crease:
                    tx += smooth[g, 0] * areas[g]
                    ty += smooth[g, 1] * areas[g]
                    tz += smooth[g, 2] * areas[g]
            total[f, 0], total[f, 1], total[f, 2] = tx, ty, tz
        for f in range(m):
            length = math.sqrt(total[f, 0] ** 2 + total[f, 1] ** 2 + total[f, 2] ** 2)
            for k in range(3):
                smooth[f, k] = total[f, k] / length if length > 0.0 else normals[f, k]
    return smooth


@njit(cache=True)
def face_frames(positions, faces):
    """(unit normals (m, 3), areas (m,), centroids (m, 3)) of the faces; a zero-area face gets a zero normal."""
    m = faces.shape[0]
    normals = np.zeros((m, 3))
    areas = np.empty(m)
    centroids = np.empty((m, 3))
    for f in range(m):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        e1x, e1y, e1z = positions[b, 0] - positions[a, 0], positions[b, 1] - positions[a, 1], positions[b, 2] - positions[a, 2]
        e2x, e2y, e2z = positions[c, 0] - positions[a, 0], positions[c, 1] - positions[a, 1], positions[c, 2] - positions[a, 2]
        nx = e1y * e2z - e1z * e2y
        ny = e1z * e2x - e1x * e2z
        nz = e1x * e2y - e1y * e2x
        doubled = math.sqrt(nx * nx + ny * ny + nz * nz)
        if doubled > 0.0:
            normals[f, 0], normals[f, 1], normals[f, 2] = nx / doubled, ny / doubled, nz / doubled
        areas[f] = 0.5 * doubled
        for k in range(3):
            centroids[f, k] = (positions[a, k] + positions[b, k] + positions[c, k]) / 3.0
    return normals, areas, centroids


@njit(cache=True)
def split_vertices(corner_vertex, corner_chart, vertices):
    """Number the distinct (vertex, chart) pairs of the corners in sorted order, as np.unique of vertex * count + chart would.

    corner_vertex, corner_chart (k,) int64, vertices: how many vertex ids there are. Returns (the pair's
    number of every corner (k,), the vertex of every pair, the chart of every pair).
    """
    k = corner_vertex.shape[0]
    start, members = _grouped(corner_vertex, vertices)
    corner_out = np.empty(k, dtype=np.int64)
    pair_vertex = np.empty(k, dtype=np.int64)
    pair_chart = np.empty(k, dtype=np.int64)
    charts = np.empty(k, dtype=np.int64)
    pairs = 0
    for v in range(vertices):
        lo, hi = start[v], start[v + 1]
        distinct = 0
        for r in range(lo, hi):  # the vertex's charts, sorted, each once (a vertex is in few charts)
            c = corner_chart[members[r]]
            z = distinct
            while z > 0 and charts[z - 1] > c:
                z -= 1
            if z > 0 and charts[z - 1] == c:
                continue
            for y in range(distinct, z, -1):
                charts[y] = charts[y - 1]
            charts[z] = c
            distinct += 1
        for z in range(distinct):
            pair_vertex[pairs + z] = v
            pair_chart[pairs + z] = charts[z]
        for r in range(lo, hi):
            i = members[r]
            c = corner_chart[i]
            z = 0
            while charts[z] != c:
                z += 1
            corner_out[i] = pairs + z
        pairs += distinct
    return corner_out, pair_vertex[:pairs].copy(), pair_chart[:pairs].copy()


@njit(cache=True)
def face_adjacency(welded_faces, vertices):
    """Face across each edge (m, 3), edge k from corner k to k + 1; -1 at borders, at edges of three or more
    half-edges and at edges whose two faces run the same way. ``vertices``: how many welded ids there are.

    The half-edges are bucketed by their lower end (a counting sort) and each bucket sorted by the upper
    end, so an edge's half-edges are a run of its bucket.
    """
    m = welded_faces.shape[0]
    start = np.zeros(vertices + 1, dtype=np.int64)
    for f in range(m):
        for k in range(3):
            a, b = welded_faces[f, k], welded_faces[f, k + 1 if k < 2 else 0]
            start[min(a, b) + 1] += 1
    for v in range(vertices):
        start[v + 1] += start[v]
    fill = start[:-1].copy()
    bucket = np.empty(3 * m, dtype=np.int64)
    for f in range(m):
        for k in range(3):
            a, b = welded_faces[f, k], welded_faces[f, k + 1 if k < 2 else 0]
            low = min(a, b)
            bucket[fill[low]] = 3 * f + k
            fill[low] += 1
    adjacency = np.full((m, 3), -1, dtype=np.int64)
    tops = np.empty(3 * m, dtype=np.int64)
    for r in range(3 * m):
        h = bucket[r]
        f, k = h // 3, h % 3
        tops[r] = max(welded_faces[f, k], welded_faces[f, k + 1 if k < 2 else 0])
    for v in range(vertices):
        lo, hi = start[v], start[v + 1]
        if hi - lo < 2:
            continue
        _sort_by_top(tops, bucket, lo, hi)  # the bucket sorted by the upper end, then its runs
        r = lo
        while r < hi:
            q = r + 1
            while q < hi and tops[q] == tops[r]:
                q += 1
            if q - r == 2:
                h, g = bucket[r], bucket[r + 1]
                f, k = h // 3, h % 3
                e, j = g // 3, g % 3
                # opposite: the first's start is the second's end
                if welded_faces[f, k] == welded_faces[e, j + 1 if j < 2 else 0]:
                    adjacency[f, k] = e
                    adjacency[e, j] = f
            r = q
    return adjacency


@njit(cache=True)
def compact_labels(labels):
    """(labels renumbered 0 .. count - 1 in their sorted order, count), as np.unique's inverse numbers them."""
    m = labels.shape[0]
    most = -1
    for i in range(m):
        most = max(most, labels[i])
    rank = np.zeros(most + 2, dtype=np.int64)
    for i in range(m):
        rank[labels[i] + 1] = 1
    for c in range(most + 1):
        rank[c + 1] += rank[c]
    out = np.empty(m, dtype=np.int64)
    for i in range(m):
        out[i] = rank[labels[i]]
    return out, rank[most + 1]


@njit(cache=True)
def neighbour_normals(normals, adjacency):
    """(m, 3, 3): the normal of the face across each edge, the face's own where there is none."""
    m = normals.shape[0]
    out = np.empty((m, 3, 3))
    for f in range(m):
        for k in range(3):
            g = adjacency[f, k]
            if g < 0:
                g = f
            for j in range(3):
                out[f, k, j] = normals[g, j]
    return out


@njit(cache=True)
def bounds(points):
    """(lowest, highest) value of every column of ``points`` (n, d); what min and max along axis 0 give."""
    n, d = points.shape
    low = np.empty(d)
    high = np.empty(d)
    for k in range(d):
        low[k] = points[0, k]
        high[k] = points[0, k]
    for i in range(1, n):
        for k in range(d):
            v = points[i, k]
            if v < low[k]:
                low[k] = v
            if v > high[k]:
                high[k] = v
    return low, high


@njit(cache=True, inline="always")
def _before(points, a, b):
    """Row a sorts before row b (lexicographically by column 0, 1, ...; equal rows keep their order)."""
    for k in range(points.shape[1]):
        if points[a, k] < points[b, k]:
            return True
        if points[a, k] > points[b, k]:
            return False
    return False


@njit(cache=True)
def weld_ids(points):
    """The same id for equal rows of ``points`` (n, d), ids numbered in the rows' lexicographic order.

    A stable merge sort of the rows by (column 0, 1, ...), then one id per run of equal rows: what
    np.lexsort of the columns (last key first) and a run count give.
    """
    n = points.shape[0]
    order = np.arange(n)
    scratch = np.empty(n, dtype=np.int64)
    width = 1
    while width < n:
        for lo in range(0, n, 2 * width):
            mid = min(lo + width, n)
            hi = min(lo + 2 * width, n)
            i, j, k = lo, mid, lo
            while i < mid and j < hi:
                if _before(points, order[j], order[i]):
                    scratch[k] = order[j]
                    j += 1
                else:
                    scratch[k] = order[i]
                    i += 1
                k += 1
            while i < mid:
                scratch[k] = order[i]
                i += 1
                k += 1
            while j < hi:
                scratch[k] = order[j]
                j += 1
                k += 1
        order, scratch = scratch, order
        width *= 2
    ids = np.zeros(n, dtype=np.int64)
    current = 0
    for r in range(1, n):
        a, b = order[r - 1], order[r]
        for k in range(points.shape[1]):
            if points[a, k] != points[b, k]:
                current += 1
                break
        ids[b] = current
    return ids


@njit(cache=True)
def unique_inverse(values, upper):
    """(the distinct values, ascending; every value's index among them) of non-negative ints below ``upper``:
    np.unique(values, return_inverse=True) by a presence table instead of a sort."""
    rank = np.zeros(upper + 1, dtype=np.int64)
    flat = values.reshape(-1)
    for i in range(flat.shape[0]):
        rank[flat[i] + 1] = 1
    for v in range(upper):
        rank[v + 1] += rank[v]
    used = np.empty(rank[upper], dtype=np.int64)
    inverse = np.empty(flat.shape[0], dtype=np.int64)
    for v in range(upper):
        if rank[v + 1] > rank[v]:
            used[rank[v]] = v
    for i in range(flat.shape[0]):
        inverse[i] = rank[flat[i]]
    return used, inverse


@njit(cache=True)
def axis_cosines(normals, axes, chart):
    """Cosine between every face's normal and its chart's axis (m,)."""
    m = normals.shape[0]
    out = np.empty(m)
    for f in range(m):
        c = chart[f]
        out[f] = normals[f, 0] * axes[c, 0] + normals[f, 1] * axes[c, 1] + normals[f, 2] * axes[c, 2]
    return out


@njit(cache=True)
def triangle_areas(points, faces):
    """Area of every triangle of ``faces`` (m, 3) on ``points`` (n, 2) or (n, 3), without the (m, 3, d) copies."""
    m = faces.shape[0]
    out = np.empty(m)
    planar = points.shape[1] == 2
    for f in range(m):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        if planar:
            d1u, d1v = points[b, 0] - points[a, 0], points[b, 1] - points[a, 1]
            d2u, d2v = points[c, 0] - points[a, 0], points[c, 1] - points[a, 1]
            out[f] = 0.5 * abs(d1u * d2v - d1v * d2u)
        else:
            e1x, e1y, e1z = points[b, 0] - points[a, 0], points[b, 1] - points[a, 1], points[b, 2] - points[a, 2]
            e2x, e2y, e2z = points[c, 0] - points[a, 0], points[c, 1] - points[a, 1], points[c, 2] - points[a, 2]
            nx = e1y * e2z - e1z * e2y
            ny = e1z * e2x - e1x * e2z
            nz = e1x * e2y - e1y * e2x
            out[f] = 0.5 * math.sqrt(nx * nx + ny * ny + nz * nz)
    return out


@njit(cache=True)
def edge_lengths(points, faces):
    """Length of every face's every edge (3m,): corner k - 1 to k of face f at 3 f + k."""
    m = faces.shape[0]
    out = np.empty(3 * m)
    for f in range(m):
        for k in range(3):
            a, b = faces[f, k], faces[f, k - 1 if k else 2]
            dx, dy, dz = points[a, 0] - points[b, 0], points[a, 1] - points[b, 1], points[a, 2] - points[b, 2]
            out[3 * f + k] = math.sqrt(dx * dx + dy * dy + dz * dz)
    return out


@njit(cache=True)
def seam_sum(points, welded, uvs, uv_faces):
    """Sum of the lengths of the edges (shared by two or more faces) whose faces do not all give both ends the same UVs.

    points (n, 3) by welded id, welded (m, 3) welded ids of the corners; corner k of face f has the UV
    ``uvs[uv_faces[f, k]]`` (uvs (u, 2), uv_faces (m, 3): per-corner UVs are uv_faces = arange(3 m)). The
    half-edges are bucketed by their lower end and each bucket sorted by the upper one, so the edges are
    visited (and their lengths summed) in the order of (lower end, upper end).
    """
    m = welded.shape[0]
    vertices = points.shape[0]
    start = np.zeros(vertices + 1, dtype=np.int64)
    for f in range(m):
        for k in range(3):
            a, b = welded[f, k], welded[f, (k + 1) % 3]
            start[min(a, b) + 1] += 1
    for v in range(vertices):
        start[v + 1] += start[v]
    fill = start[:-1].copy()
    order = np.empty(3 * m, dtype=np.int64)
    tops = np.empty(3 * m, dtype=np.int64)
    for f in range(m):
        for k in range(3):
            a, b = welded[f, k], welded[f, (k + 1) % 3]
            low = min(a, b)
            order[fill[low]] = 3 * f + k
            tops[fill[low]] = max(a, b)
            fill[low] += 1
    for v in range(vertices):
        lo, hi = start[v], start[v + 1]
        _sort_by_top(tops, order, lo, hi)
    total = 0.0
    i = 0
    while i < 3 * m:
        j = i + 1
        h = order[i]
        low = min(welded[h // 3, h % 3], welded[h // 3, (h % 3 + 1) % 3])
        while j < 3 * m and tops[j] == tops[i] and min(welded[order[j] // 3, order[j] % 3], welded[order[j] // 3, (order[j] % 3 + 1) % 3]) == low:
            j += 1
        if j - i >= 2:
            # the UVs at the lower and at the higher end, as the first half-edge's face gives them
            f, k = h // 3, h % 3
            swap = welded[f, k] > welded[f, (k + 1) % 3]
            lo_u, lo_v = uvs[uv_faces[f, (k + 1) % 3 if swap else k], 0], uvs[uv_faces[f, (k + 1) % 3 if swap else k], 1]
            hi_u, hi_v = uvs[uv_faces[f, k if swap else (k + 1) % 3], 0], uvs[uv_faces[f, k if swap else (k + 1) % 3], 1]
            differs = False
            for r in range(i + 1, j):
                h = order[r]
                f, k = h // 3, h % 3
                swap = welded[f, k] > welded[f, (k + 1) % 3]
                a = (k + 1) % 3 if swap else k
                b = k if swap else (k + 1) % 3
                ua, ub = uv_faces[f, a], uv_faces[f, b]
                if uvs[ua, 0] != lo_u or uvs[ua, 1] != lo_v or uvs[ub, 0] != hi_u or uvs[ub, 1] != hi_v:
                    differs = True
                    break
            if differs:
                a, b = low, tops[i]
                total += math.sqrt((points[a, 0] - points[b, 0]) ** 2 + (points[a, 1] - points[b, 1]) ** 2 + (points[a, 2] - points[b, 2]) ** 2)
        i = j
    return total


@njit(cache=True)
def stretch(positions, faces, uvs):
    """(area stretch, angle stretch, faces counted) as unwrapping._stretch defines them (see UnwrapResult)."""
    m = faces.shape[0]
    area3 = np.zeros(m)
    uv_area = np.zeros(m)
    angle = np.zeros(m)
    ok = np.zeros(m, dtype=np.bool_)
    total3 = 0.0
    total_uv = 0.0
    for f in range(m):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        e10, e11, e12 = positions[b, 0] - positions[a, 0], positions[b, 1] - positions[a, 1], positions[b, 2] - positions[a, 2]
        e20, e21, e22 = positions[c, 0] - positions[a, 0], positions[c, 1] - positions[a, 1], positions[c, 2] - positions[a, 2]
        length = math.sqrt(e10 ** 2 + e11 ** 2 + e12 ** 2)
        nx = e11 * e22 - e12 * e21
        ny = e12 * e20 - e10 * e22
        nz = e10 * e21 - e11 * e20
        n = math.sqrt(nx * nx + ny * ny + nz * nz)
        d1u, d1v = uvs[b, 0] - uvs[a, 0], uvs[b, 1] - uvs[a, 1]
        d2u, d2v = uvs[c, 0] - uvs[a, 0], uvs[c, 1] - uvs[a, 1]
        det = d1u * d2v - d1v * d2u
        if not (n > 0.0 and det != 0.0 and length > 0.0):
            continue
        xx, xy, xz = e10 / length, e11 / length, e12 / length
        yx, yy, yz = ny * xz - nz * xy, nz * xx - nx * xz, nx * xy - ny * xx
        yl = math.sqrt(yx * yx + yy * yy + yz * yz)
        yx, yy, yz = yx / yl, yy / yl, yz / yl
        q2x = e20 * xx + e21 * xy + e22 * xz
        q2y = e20 * yx + e21 * yy + e22 * yz
        ja = d1u / length
        jc = d1v / length
        jb = (d2u - ja * q2x) / q2y
        jd = (d2v - jc * q2x) / q2y
        frobenius = ja * ja + jb * jb + jc * jc + jd * jd
        jdet = abs(ja * jd - jb * jc)
        root = math.sqrt(max(frobenius * frobenius - 4.0 * jdet * jdet, 0.0))
        s1 = math.sqrt((frobenius + root) / 2.0)
        s2 = math.sqrt(max((frobenius - root) / 2.0, 0.0))
        ok[f] = True
        area3[f] = 0.5 * n
        uv_area[f] = 0.5 * abs(det)
        angle[f] = s1 / s2 if s2 > 0.0 else math.inf
        total3 += area3[f]
        total_uv += uv_area[f]
    if total3 == 0.0:
        return 1.0, 1.0, 0
    area_sum = 0.0
    angle_sum = 0.0
    angle_weight = 0.0
    counted = 0
    for f in range(m):
        if not ok[f]:
            continue
        counted += 1
        weight = area3[f] / total3
        ratio = (uv_area[f] / area3[f]) / (total_uv / total3)
        area_sum += weight * max(ratio, 1.0 / ratio)
        if math.isfinite(angle[f]):
            angle_sum += weight * angle[f]
            angle_weight += weight
    return area_sum, (angle_sum / angle_weight if angle_weight > 0.0 else 1.0), counted


@njit(cache=True, inline="always")
def _sort_by_top(tops, items, lo, hi):
    """``tops[lo:hi]`` sorted ascending in place, ``items[lo:hi]`` along: by insertion for the few edges of a
    usual vertex (stable), by argsort for more."""
    if hi - lo <= 32:
        for r in range(lo + 1, hi):
            t, h = tops[r], items[r]
            q = r
            while q > lo and tops[q - 1] > t:
                tops[q], items[q] = tops[q - 1], items[q - 1]
                q -= 1
            tops[q], items[q] = t, h
    else:
        by_top = np.argsort(tops[lo:hi]) + lo
        items[lo:hi] = items[by_top]
        tops[lo:hi] = tops[by_top]


@njit(cache=True, inline="always")
def _grouped(keys, n_keys):
    """A counting sort of the indices of ``keys`` (ints below ``n_keys``): ``members[start[v]:start[v + 1]]``
    are the indices with key v, ascending."""
    start = np.zeros(n_keys + 1, dtype=np.int64)
    for i in range(keys.shape[0]):
        start[keys[i] + 1] += 1
    for v in range(n_keys):
        start[v + 1] += start[v]
    fill = start[:-1].copy()
    members = np.empty(keys.shape[0], dtype=np.int64)
    for i in range(keys.shape[0]):
        members[fill[keys[i]]] = i
        fill[keys[i]] += 1
    return start, members
