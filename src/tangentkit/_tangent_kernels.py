"""numba kernels of :mod:`tangentkit.tangents` (compiled on first use, cached on disk).

Kept apart so that ``import tangentkit.tangents`` does not import numba, and so that numba can cache
them. Each compiles for one signature: ``tangents`` passes read-only float64 / int64 / uint64 arrays.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

# Relative tolerances of the float64 steps (positions are first brought near the unit box by a
# power-of-two scale, and the tests compare with edge lengths, so nothing depends on the mesh's size).
_PARALLEL = 1e-10  # lengyel: |det| <= this * |e1| |e2| in UV counts as zero UV area
_TINY = 1e-12  # a projected unit vector shorter than this counts as zero (it was parallel to the normal)
# The reference computes cosines in float32 and compares them with cos(180 deg) = -1 exactly, so two
# tangents closer than about 2^-25 in cosine to antiparallel fall into different subgroups there.
_ANTIPARALLEL = -1.0 + 2.0**-25
_TINY2 = _TINY * _TINY


@njit(inline="always")
def _word(value):
    """A float64's bits with -0.0 read as +0.0 (the reference compares floats, and -0.0 == 0.0)."""
    return np.uint64(0) if value == np.uint64(0x8000000000000000) else value


@njit(inline="always")
def _mix(h, columns, row, prime):
    for j in range(columns.shape[1]):
        h = (h ^ _word(columns[row, j])) * prime
        h = h ^ (h >> np.uint64(29))
    return h


@njit(inline="always")
def _same(columns, row, other):
    for j in range(columns.shape[1]):
        if _word(columns[row, j]) != _word(columns[other, j]):
            return False
    return True


@njit(cache=True, parallel=True)
def weld_rows(a, b, c, d):
    """Index of the first row bit-identical to each row of the columns ``a | b | c | d``.

    Each is a (k, ci) uint64 view of float64 columns (ci may be 0).

    Rows are hashed (in parallel), bucketed by the hash's top bits into partitions small enough for
    their hash table to stay in cache, and each partition is welded by its own open-addressing table
    (partitions in parallel, rows of a partition in order, so "first" is the lowest row index).
    """
    k = a.shape[0]
    hashes = np.empty(k, np.uint64)
    prime = np.uint64(0x100000001B3)
    for row in prange(k):
        h = np.uint64(0xCBF29CE484222325)
        h = _mix(h, a, row, prime)
        h = _mix(h, b, row, prime)
        h = _mix(h, c, row, prime)
        h = _mix(h, d, row, prime)
        h = (h ^ (h >> np.uint64(32))) * np.uint64(0x9E3779B97F4A7C15)
        hashes[row] = h ^ (h >> np.uint64(31))
    bits_of_partition = 0
    while (1 << bits_of_partition) * 4096 < k and bits_of_partition < 12:
        bits_of_partition += 1
    partitions = 1 << bits_of_partition
    start = np.zeros(partitions + 1, np.int64)
    part = np.empty(k, np.int64)
    for row in range(k):
        p = np.int64(hashes[row] >> np.uint64(64 - bits_of_partition)) if bits_of_partition else 0
        part[row] = p
        start[p + 1] += 1
    for p in range(partitions):
        start[p + 1] += start[p]
    fill = start[:-1].copy()
    order = np.empty(k, np.int64)
    for row in range(k):
        order[fill[part[row]]] = row
        fill[part[row]] += 1
    first = np.empty(k, np.int64)
    for p in prange(partitions):
        lo, hi = start[p], start[p + 1]
        size = 16
        while size < 2 * (hi - lo):
            size *= 2
        mask = np.uint64(size - 1)
        table = np.full(size, -1, np.int64)
        for q in range(lo, hi):
            row = order[q]
            h = hashes[row]
            slot = np.int64(h & mask)
            while True:
                other = table[slot]
                if other < 0:
                    table[slot] = row
                    first[row] = row
                    break
                if hashes[other] == h:
                    if _same(a, row, other) and _same(b, row, other) and _same(c, row, other) and _same(d, row, other):
                        first[row] = other
                        break
                slot = (slot + 1) & (size - 1)
    return first


@njit(cache=True, parallel=True)
def weld_corners(vertex_class, classes, frames):
    """Index of the first corner with the same vertex class and bit-identical frame, for each corner.

    ``vertex_class``: (k,) int64 class of each corner's vertex, in ``0 .. classes - 1``; ``frames``: a
    (k, 4) uint64 view of the float64 frames. Corners are bucketed by class (a counting sort, so each
    bucket lists its corners in order) and each bucket compares its few distinct frames, in parallel.
    """
    k = vertex_class.shape[0]
    start = np.zeros(classes + 1, np.int64)
    for c in range(k):
        start[vertex_class[c] + 1] += 1
    for v in range(classes):
        start[v + 1] += start[v]
    fill = start[:-1].copy()
    order = np.empty(k, np.int64)
    for c in range(k):
        order[fill[vertex_class[c]]] = c
        fill[vertex_class[c]] += 1
    first = np.empty(k, np.int64)
    for v in prange(classes):
        lo, hi = start[v], start[v + 1]
        for q in range(lo, hi):
            c = order[q]
            first[c] = c
            for q2 in range(lo, q):
                other = order[q2]
                if first[other] == other and _same(frames, c, other):
                    first[c] = other
                    break
    return first


@njit(inline="always")
def normalize_or_zero(x, y, z, tiny_squared):
    """The unit vector along (x, y, z), or zero (and False) when its squared length is <= ``tiny_squared``."""
    squared = x * x + y * y + z * z
    if squared > tiny_squared:
        inverse = 1.0 / math.sqrt(squared)
        return x * inverse, y * inverse, z * inverse, True
    return 0.0, 0.0, 0.0, False


@njit(inline="always")
def antiparallel(dot, squared_a, squared_b):
    """Whether two vectors (``dot``, squared lengths) are within float32 resolution of antiparallel.

    The reference normalizes both and compares the cosine with -1; a vector shorter than _TINY is zero
    there (cosine 0), never antiparallel.
    """
    if dot >= 0.0 or squared_a <= _TINY2 or squared_b <= _TINY2:
        return False
    return dot * dot >= _ANTIPARALLEL * _ANTIPARALLEL * squared_a * squared_b

@njit(inline="always")
def fallback_axis(nx, ny, nz):
    """A unit vector perpendicular to the unit normal: the least aligned axis, Gram-Schmidt."""
    ax, ay, az = abs(nx), abs(ny), abs(nz)
    if ax <= ay and ax <= az:
        ex, ey, ez = 1.0, 0.0, 0.0
    elif ay <= az:
        ex, ey, ez = 0.0, 1.0, 0.0
    else:
        ex, ey, ez = 0.0, 0.0, 1.0
    d = ex * nx + ey * ny + ez * nz
    x, y, z = ex - d * nx, ey - d * ny, ez - d * nz
    length = math.sqrt(x * x + y * y + z * z)
    return x / length, y / length, z / length

@njit(inline="always")
def _push_neighbours(k, out_nb, in_nb, stack, top):
    """Push fan slot k's outgoing then incoming edge neighbour (where there is one); return the new top."""
    if out_nb[k] >= 0:
        stack[top] = out_nb[k]
        top += 1
    if in_nb[k] >= 0:
        stack[top] = in_nb[k]
        top += 1
    return top


@njit(inline="always")
def flood(seed, lab, slot_corner, slot_of, out_nb, in_nb, slot_label, orient, with_any, stack, base):
    """Grow group ``lab`` from fan slot ``seed`` through edge neighbours (the reference's AssignRecur).

    A neighbour joins when its slot is free and its UV orientation agrees; a "group with any"
    triangle none of whose corners is in a group yet first takes the group's orientation.
    ``stack[base:]`` is scratch room for 2 entries per slot of the fan, plus 2.
    """
    group_orient = orient[slot_corner[seed] // 3]
    slot_label[seed] = lab
    top = _push_neighbours(seed, out_nb, in_nb, stack, base)
    while top > base:
        top -= 1
        k = stack[top]
        if slot_label[k] >= 0:
            continue
        t = slot_corner[k] // 3
        if with_any[t] and slot_label[slot_of[3 * t]] < 0 and slot_label[slot_of[3 * t + 1]] < 0 and slot_label[slot_of[3 * t + 2]] < 0:
            orient[t] = group_orient
        if orient[t] != group_orient:
            continue
        slot_label[k] = lab
        top = _push_neighbours(k, out_nb, in_nb, stack, top)


@njit(inline="always")
def unit_or_zero(x, y, z):
    """(x, y, z) / its length, computed after an exact power-of-two scaling (so 1e-300 and 1e300 long
    vectors normalize as well as unit ones, and bit for bit alike); the zero vector stays zero."""
    largest = max(abs(x), abs(y), abs(z))
    if largest == 0.0:
        return 0.0, 0.0, 0.0
    scale = math.ldexp(1.0, -math.frexp(largest)[1])
    x, y, z = x * scale, y * scale, z * scale
    length = math.sqrt(x * x + y * y + z * z)
    return x / length, y / length, z / length


@njit(parallel=True)
def _prepare(raw, raw_normals, uvs, centre, extent, uv_centre, uv_extent):
    """Positions and UVs near the unit box (float32), unit normals (zero normals stay zero)."""
    n = raw.shape[0]
    p32 = np.empty((n, 3), np.float32)
    normals = np.empty((n, 3))
    uv32 = np.empty((n, 2), np.float32)
    for v in prange(n):
        for c in range(3):
            p32[v, c] = np.float32((raw[v, c] - centre[c]) / extent)
        normals[v, 0], normals[v, 1], normals[v, 2] = unit_or_zero(raw_normals[v, 0], raw_normals[v, 1], raw_normals[v, 2])
        for c in range(2):
            uv32[v, c] = np.float32((uvs[v, c] - uv_centre[c]) / uv_extent)
    return p32, normals, uv32


@njit(inline="always")
def _corner_terms(t, v, prev, nxt, tan_s, tan_t, normals, p32, out, j):
    """Fill ``out[j]`` for the corner of good triangle ``t`` at vertex ``v`` (its previous and next
    vertices ``prev``, ``nxt``): dP/du projected into the plane of the normal and normalized (0:3),
    dP/dv projected (3:6) and its squared length (6), the corner angle measured in that plane (7).

    A zero normal projects nothing (the reference subtracts ``dot(n, t) n``, zero for n = 0).
    """
    nx, ny, nz = normals[v, 0], normals[v, 1], normals[v, 2]
    sx, sy, sz = np.float64(tan_s[t, 0]), np.float64(tan_s[t, 1]), np.float64(tan_s[t, 2])
    d = nx * sx + ny * sy + nz * sz
    out[j, 0], out[j, 1], out[j, 2], _ = normalize_or_zero(sx - d * nx, sy - d * ny, sz - d * nz, _TINY2)
    sx, sy, sz = np.float64(tan_t[t, 0]), np.float64(tan_t[t, 1]), np.float64(tan_t[t, 2])
    d = nx * sx + ny * sy + nz * sz
    # dP/dv only takes part in the antiparallel test: kept unnormalized, with its squared length
    x, y, z = sx - d * nx, sy - d * ny, sz - d * nz
    out[j, 3], out[j, 4], out[j, 5], out[j, 6] = x, y, z, x * x + y * y + z * z
    # the edges to the previous and the next corner, in float32 as the reference
    ax = np.float64(p32[prev, 0] - p32[v, 0])
    ay = np.float64(p32[prev, 1] - p32[v, 1])
    az = np.float64(p32[prev, 2] - p32[v, 2])
    bx = np.float64(p32[nxt, 0] - p32[v, 0])
    by = np.float64(p32[nxt, 1] - p32[v, 1])
    bz = np.float64(p32[nxt, 2] - p32[v, 2])
    la = ax * ax + ay * ay + az * az
    lb = bx * bx + by * by + bz * bz
    d = nx * ax + ny * ay + nz * az
    ax, ay, az, _ = normalize_or_zero(ax - d * nx, ay - d * ny, az - d * nz, _TINY2 * la)
    d = nx * bx + ny * by + nz * bz
    bx, by, bz, _ = normalize_or_zero(bx - d * nx, by - d * ny, bz - d * nz, _TINY2 * lb)
    out[j, 7] = math.acos(min(1.0, max(-1.0, ax * bx + ay * by + az * bz)))


@njit(inline="always")
def _antiparallel_pair(terms, j, j2):
    """Whether two corners of a fan (rows of ``terms``) have antiparallel dP/du or dP/dv (the split test)."""
    cs = terms[j, 0] * terms[j2, 0] + terms[j, 1] * terms[j2, 1] + terms[j, 2] * terms[j2, 2]
    ct = terms[j, 3] * terms[j2, 3] + terms[j, 4] * terms[j2, 4] + terms[j, 5] * terms[j2, 5]
    return not cs > _ANTIPARALLEL or antiparallel(ct, terms[j, 6], terms[j2, 6])


@njit(inline="always")
def _chunk(index, chunks, total):
    """The rows ``[lo, hi)`` of chunk ``index`` of ``chunks`` near-equal chunks of ``total`` rows."""
    return index * total // chunks, (index + 1) * total // chunks


@njit(cache=True, parallel=True)
def mikktspace(raw, raw_normals, uvs, faces, weld_id, centre, extent, uv_centre, uv_extent, out):
    """MikkTSpace on welded vertices. Fills ``out`` (3m, 4); returns (degenerate, fallback) counts.

    ``raw``: the caller's positions (the bit-exact "repeated corner" test uses them); ``centre`` and
    ``extent`` map them into the unit box, ``uv_centre`` and ``uv_extent`` the UVs; normals are
    normalized (zero normals stay zero: nothing is projected, as in the reference);
    ``weld_id``: per vertex, the first vertex bit-identical in position, normal and UV.

    Per-corner terms (projected derivatives, corner angles) are computed fan by fan into a small
    scratch per chunk of vertices instead of arrays over all corners: the same arithmetic, a fraction
    of the memory (each call used to touch some 300 MB of fresh pages on 1M triangles).
    """
    m = faces.shape[0]
    n = raw.shape[0]
    p32, normals, uv32 = _prepare(raw, raw_normals, uvs, centre, extent, uv_centre, uv_extent)
    zero32, one32, tiny32 = np.float32(0.0), np.float32(1.0), np.float32(1.1754944e-38)  # FLT_MIN
    # 1. triangles with two bit-identical corner positions are degenerate: set aside, fixed at the end
    good = np.empty(m, np.bool_)
    for f in prange(m):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        ab = raw[a, 0] == raw[b, 0] and raw[a, 1] == raw[b, 1] and raw[a, 2] == raw[b, 2]
        ac = raw[a, 0] == raw[c, 0] and raw[a, 1] == raw[c, 1] and raw[a, 2] == raw[c, 2]
        bc = raw[b, 0] == raw[c, 0] and raw[b, 1] == raw[c, 1] and raw[b, 2] == raw[c, 2]
        good[f] = not (ab or ac or bc)
    order = np.flatnonzero(good)  # good triangles keep their order
    g = order.size
    verts = np.empty((g, 3), np.int32)
    # 2. per triangle: first-order derivatives (normalized), UV orientation, "group with any" flag.
    #    float32 arithmetic on unit-box coordinates, as the reference: a sliver whose corners differ
    #    below float32 resolution is classified (good or "group with any") exactly as there
    tan_s = np.zeros((g, 3), np.float32)
    tan_t = np.zeros((g, 3), np.float32)
    orient = np.zeros(g, np.bool_)
    with_any = np.ones(g, np.bool_)
    for t in prange(g):
        f = order[t]
        i0, i1, i2 = weld_id[faces[f, 0]], weld_id[faces[f, 1]], weld_id[faces[f, 2]]
        verts[t, 0], verts[t, 1], verts[t, 2] = i0, i1, i2
        t21x, t21y = uv32[i1, 0] - uv32[i0, 0], uv32[i1, 1] - uv32[i0, 1]
        t31x, t31y = uv32[i2, 0] - uv32[i0, 0], uv32[i2, 1] - uv32[i0, 1]
        d1x, d1y, d1z = p32[i1, 0] - p32[i0, 0], p32[i1, 1] - p32[i0, 1], p32[i1, 2] - p32[i0, 2]
        d2x, d2y, d2z = p32[i2, 0] - p32[i0, 0], p32[i2, 1] - p32[i0, 1], p32[i2, 2] - p32[i0, 2]
        area = t21x * t31y - t21y * t31x
        orient[t] = area > zero32
        if abs(area) > tiny32:
            sign = one32 if area > zero32 else -one32
            sx, sy, sz = t31y * d1x - t21y * d2x, t31y * d1y - t21y * d2y, t31y * d1z - t21y * d2z
            ux, uy, uz = t21x * d2x - t31x * d1x, t21x * d2y - t31x * d1y, t21x * d2z - t31x * d1z
            ls = np.float32(math.sqrt(sx * sx + sy * sy + sz * sz))
            lt = np.float32(math.sqrt(ux * ux + uy * uy + uz * uz))
            if ls > tiny32:
                scale = sign / ls
                tan_s[t, 0], tan_s[t, 1], tan_s[t, 2] = scale * sx, scale * sy, scale * sz
            if lt > tiny32:
                scale = sign / lt
                tan_t[t, 0], tan_t[t, 1], tan_t[t, 2] = scale * ux, scale * uy, scale * uz
            with_any[t] = not (ls / abs(area) > tiny32 and lt / abs(area) > tiny32)
    # 3. the fan of every welded vertex: its corners ("slots"), in triangle order (a counting sort),
    #    each with the triangle's next and previous vertex
    start = np.zeros(n + 1, np.int64)
    for t in range(g):
        for i in range(3):
            start[verts[t, i] + 1] += 1
    widest = 0
    for v in range(n):
        widest = max(widest, start[v + 1])
        start[v + 1] += start[v]
    fill = start[:-1].copy()
    slot_corner = np.empty(3 * g, np.int32)  # 3 t + i
    slot_next = np.empty(3 * g, np.int32)
    slot_prev = np.empty(3 * g, np.int32)
    slot_of = np.empty(3 * g, np.int32)
    for t in range(g):
        for i in range(3):
            v = verts[t, i]
            slot_corner[fill[v]] = 3 * t + i
            fill[v] += 1
    for k in prange(3 * g):
        corner = slot_corner[k]
        t, i = corner // 3, corner % 3
        slot_next[k] = verts[t, (i + 1) % 3]
        slot_prev[k] = verts[t, (i + 2) % 3]
        slot_of[corner] = k
    # 4. neighbours across the two edges of each slot, as fan slots: ``out_nb`` across the edge leaving
    #    the vertex (v -> next), ``in_nb`` across the edge arriving (prev -> v). An edge shared by
    #    exactly two triangles in opposite directions pairs them (per fan, in parallel); any other
    #    shared edge pairs with the first later triangle that has it reversed and still free (the
    #    reference's rule), in triangle order
    out_nb = np.full(3 * g, -1, np.int32)
    in_nb = np.full(3 * g, -1, np.int32)
    tangled = np.zeros(g, np.bool_)
    for v in prange(n):
        lo, hi = start[v], start[v + 1]
        for k in range(lo, hi):
            b = slot_next[k]
            sharing, partner = 0, -1
            for k2 in range(lo, hi):
                if k2 == k:
                    continue
                if slot_prev[k2] == b:
                    sharing += 1
                    partner = k2
                elif slot_next[k2] == b:
                    sharing += 2  # the same direction: never a neighbour, and the edge is not simple
            if sharing == 1:
                out_nb[k] = partner
                in_nb[partner] = k
            elif sharing > 1:
                tangled[slot_corner[k] // 3] = True
    for t in range(g):
        if not tangled[t]:
            continue
        for e in range(3):
            ka = slot_of[3 * t + e]
            if out_nb[ka] >= 0:
                continue
            a, b = verts[t, e], slot_next[ka]
            for k2 in range(start[a], start[a + 1]):
                t2 = slot_corner[k2] // 3
                if t2 <= t or slot_prev[k2] != b or in_nb[k2] >= 0:
                    continue
                out_nb[ka] = k2
                in_nb[k2] = ka
                kb = slot_of[3 * t + (e + 1) % 3]  # the same pair seen from the fan of b
                kb2 = slot_of[3 * t2 + (slot_corner[k2] % 3 + 2) % 3]
                in_nb[kb] = kb2
                out_nb[kb2] = kb
                break
    # 5. the 4-rule groups: around each vertex, flood the fan through edge neighbours whose UV
    #    orientation agrees. Fans without "group with any" triangles are independent of each other
    #    (in parallel, by chunks of vertices, each with its own stack); in the others, where the first
    #    group to reach such a triangle fixes its orientation, groups grow in the reference's order
    #    (triangle, then corner)
    slot_label = np.full(3 * g, -1, np.int32)
    labels = np.zeros(n, np.int32)
    mixed = np.zeros(n, np.bool_)
    for t in range(g):
        if with_any[t]:
            mixed[verts[t, 0]] = True
            mixed[verts[t, 1]] = True
            mixed[verts[t, 2]] = True
    # chunks of vertices, each with its own scratch (fewer when some fan is wide: the scratch grows with it)
    chunks = max(1, min(n, 256 if widest <= 4096 else 16))
    for chunk in prange(chunks):
        stack = np.empty(2 * widest + 2, np.int32)
        lo_v, hi_v = _chunk(chunk, chunks, n)
        for v in range(lo_v, hi_v):
            if mixed[v]:
                continue
            for k in range(start[v], start[v + 1]):
                if slot_label[k] < 0:
                    flood(k, labels[v], slot_corner, slot_of, out_nb, in_nb, slot_label, orient, with_any, stack, 0)
                    labels[v] += 1
    stack = np.empty(2 * widest + 2, np.int32)
    for t in range(g):
        if with_any[t]:
            continue
        for i in range(3):
            v = verts[t, i]
            k = slot_of[3 * t + i]
            if mixed[v] and slot_label[k] < 0:
                flood(k, labels[v], slot_corner, slot_of, out_nb, in_nb, slot_label, orient, with_any, stack, 0)
                labels[v] += 1
    # 6. one tangent per group (or per member when some tangents in the fan are antiparallel): the
    #    members' projected tangents weighted by their corner angles; corners of no group get the
    #    reference's default (1, 0, 0, -1). The fan's per-corner terms go to a scratch per chunk
    fallback = np.zeros(n, np.int64)
    for chunk in prange(chunks):
        terms = np.empty((max(widest, 1), 8))
        lo_v, hi_v = _chunk(chunk, chunks, n)
        for v in range(lo_v, hi_v):
            lo, hi = start[v], start[v + 1]
            if lo == hi:
                continue
            for k in range(lo, hi):
                corner = slot_corner[k]
                t = corner // 3
                if with_any[t]:
                    terms[k - lo, 7] = -1.0  # contributes nothing
                else:
                    _corner_terms(t, v, slot_prev[k], slot_next[k], tan_s, tan_t, normals, p32, terms, k - lo)
                if slot_label[k] < 0:
                    row = 3 * order[t] + corner % 3
                    out[row, 0], out[row, 1], out[row, 2], out[row, 3] = 1.0, 0.0, 0.0, -1.0
            for lab in range(labels[v]):
                split = False
                for k in range(lo, hi):
                    if slot_label[k] != lab or terms[k - lo, 7] < 0.0:
                        continue
                    for k2 in range(k + 1, hi):
                        if slot_label[k2] != lab or terms[k2 - lo, 7] < 0.0:
                            continue
                        if _antiparallel_pair(terms, k - lo, k2 - lo):
                            split = True
                for k in range(lo, hi):
                    if slot_label[k] != lab:
                        continue
                    c = slot_corner[k]
                    own = terms[k - lo, 7] < 0.0
                    sx, sy, sz = 0.0, 0.0, 0.0
                    for k2 in range(lo, hi):
                        weight = terms[k2 - lo, 7]
                        if slot_label[k2] != lab or weight < 0.0:
                            continue
                        if split and not own and k2 != k and _antiparallel_pair(terms, k - lo, k2 - lo):
                            continue
                        sx += weight * terms[k2 - lo, 0]
                        sy += weight * terms[k2 - lo, 1]
                        sz += weight * terms[k2 - lo, 2]
                    sx, sy, sz, ok = normalize_or_zero(sx, sy, sz, 0.0)
                    if not ok:
                        sx, sy, sz = fallback_axis(normals[v, 0], normals[v, 1], normals[v, 2])
                    w = 1.0 if orient[c // 3] else -1.0
                    # without a split every member of the group has this frame: write them all, once
                    for k2 in range(k, hi if not split else k + 1):
                        if slot_label[k2] != lab:
                            continue
                        corner = slot_corner[k2]
                        row = 3 * order[corner // 3] + corner % 3
                        out[row, 0], out[row, 1], out[row, 2], out[row, 3] = sx, sy, sz, w
                        if not ok:
                            fallback[v] += 1
                    if not split:
                        break
    # 7. degenerate triangles copy, per corner, the first good corner at the same welded vertex
    for f in prange(m):
        if good[f]:
            continue
        for i in range(3):
            row = 3 * f + i
            v = weld_id[faces[f, i]]
            if start[v] < start[v + 1]:
                corner = slot_corner[start[v]]
                source = 3 * order[corner // 3] + corner % 3
                for c in range(4):
                    out[row, c] = out[source, c]
            else:
                out[row, 0], out[row, 1], out[row, 2], out[row, 3] = 1.0, 0.0, 0.0, -1.0
    return m - g + with_any.sum(), fallback.sum()


@njit(cache=True, parallel=True)
def lengyel(raw, raw_normals, uvs, faces, weld_id, centre, extent, uv_centre, uv_extent, out):
    """Lengyel's per-vertex sums. Fills ``out`` (3m, 4); returns (zero UV area, fallback) counts.

    Edges are scaled by ``extent`` and UV differences by ``uv_extent`` (powers of two; ``centre`` and
    ``uv_centre`` are unused: differences do not depend on them); normals are normalized (a zero
    normal projects nothing, as in MikkTSpace). Each triangle adds ``|det| dP/du`` (its dP/du weighted by its UV area) to an accumulator per welded vertex and UV orientation; a corner's
    tangent is its accumulator made perpendicular to the normal; ``w`` is the triangle's UV orientation.
    A zero-UV-area triangle adds nothing, counts as ``w = +1`` and reads the other orientation's
    accumulator when its own is empty.
    """
    m = faces.shape[0]
    n = raw.shape[0]
    weighted = np.empty((m, 3))
    negative = np.zeros(m, np.bool_)
    flat = np.zeros(m, np.bool_)
    for f in prange(m):
        i0, i1, i2 = weld_id[faces[f, 0]], weld_id[faces[f, 1]], weld_id[faces[f, 2]]
        d1u, d1v = (uvs[i1, 0] - uvs[i0, 0]) / uv_extent, (uvs[i1, 1] - uvs[i0, 1]) / uv_extent
        d2u, d2v = (uvs[i2, 0] - uvs[i0, 0]) / uv_extent, (uvs[i2, 1] - uvs[i0, 1]) / uv_extent
        det = d1u * d2v - d2u * d1v
        if abs(det) <= _PARALLEL * math.hypot(d1u, d1v) * math.hypot(d2u, d2v):
            flat[f] = True
            weighted[f, 0], weighted[f, 1], weighted[f, 2] = 0.0, 0.0, 0.0
            continue
        sign = 1.0 if det > 0.0 else -1.0
        negative[f] = det < 0.0
        for c in range(3):
            e1 = (raw[i1, c] - raw[i0, c]) / extent
            e2 = (raw[i2, c] - raw[i0, c]) / extent
            weighted[f, c] = sign * (e1 * d2v - e2 * d1v)
    sums = np.zeros((2 * n, 3))
    for f in range(m):
        side = 1 if negative[f] else 0
        for i in range(3):
            slot = 2 * weld_id[faces[f, i]] + side
            sums[slot, 0] += weighted[f, 0]
            sums[slot, 1] += weighted[f, 1]
            sums[slot, 2] += weighted[f, 2]
    missing = np.zeros(m, np.int64)
    for f in prange(m):
        side = 1 if negative[f] else 0
        w = -1.0 if negative[f] else 1.0
        for i in range(3):
            v = weld_id[faces[f, i]]
            nx, ny, nz = unit_or_zero(raw_normals[v, 0], raw_normals[v, 1], raw_normals[v, 2])
            ok = False
            for attempt in range(2 if flat[f] else 1):
                slot = 2 * v + (side if attempt == 0 else 1 - side)
                x, y, z = sums[slot, 0], sums[slot, 1], sums[slot, 2]
                length = math.sqrt(x * x + y * y + z * z)
                d = nx * x + ny * y + nz * z
                x, y, z, ok = normalize_or_zero(x - d * nx, y - d * ny, z - d * nz, _TINY2 * length * length)
                if ok:
                    break
            if not ok:
                missing[f] += 1
                x, y, z = fallback_axis(nx, ny, nz)
            row = 3 * f + i
            out[row, 0], out[row, 1], out[row, 2], out[row, 3] = x, y, z, w
    return flat.sum(), missing.sum()
