"""numba kernels of :mod:`tangentkit.tangents` (compiled on first use, cached on disk).

Kept apart so that ``import tangentkit.tangents`` does not import numba, and so that numba can cache
them (one signature each: float64, float32 and int64 arrays only).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

# Relative tolerances of the float64 computation. Positions are first moved to the unit box around
# their centre, so these do not depend on the mesh's size or position.
_PARALLEL = 1e-10  # |a x b| <= this * |a| |b|: the two vectors count as parallel (zero area)
_TINY = 1e-12  # a projected unit vector shorter than this counts as zero (it was parallel to the normal)
# The reference computes cosines in float32 and compares them with cos(180 deg) = -1 exactly, so two
# tangents closer than about 2^-25 in cosine to antiparallel fall into different subgroups there.
_ANTIPARALLEL = -1.0 + 2.0**-25


@njit(cache=True)
def weld_rows(bits):
    """Index of the first row bit-identical to each row of ``bits`` (k, c) uint64 (a hash table)."""
    k, c = bits.shape
    size = 16
    while size < 2 * k:
        size *= 2
    mask = np.uint64(size - 1)
    table = np.full(size, -1, np.int64)
    first = np.empty(k, np.int64)
    prime = np.uint64(0x100000001B3)
    for row in range(k):
        h = np.uint64(0xCBF29CE484222325)
        for j in range(c):
            h = (h ^ bits[row, j]) * prime
            h = h ^ (h >> np.uint64(29))
        h = h ^ (h >> np.uint64(32))
        slot = np.int64(h & mask)
        while True:
            other = table[slot]
            if other < 0:
                table[slot] = row
                first[row] = row
                break
            same = True
            for j in range(c):
                if bits[other, j] != bits[row, j]:
                    same = False
                    break
            if same:
                first[row] = other
                break
            slot = (slot + 1) & (size - 1)
    return first

@njit(inline="always")
def normalize_or_zero(x, y, z, tiny):
    length = math.sqrt(x * x + y * y + z * z)
    if length > tiny:
        return x / length, y / length, z / length, True
    return 0.0, 0.0, 0.0, False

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

@njit(cache=True, parallel=True)
def mikktspace(raw, positions, p32, normals, uv32, faces, weld_id, out):
    """MikkTSpace on welded vertices. Fills ``out`` (3m, 4); returns (degenerate, fallback) counts."""
    m = faces.shape[0]
    n = positions.shape[0]
    zero32, one32, tiny32 = np.float32(0.0), np.float32(1.0), np.float32(1.1754944e-38)  # FLT_MIN
    # 1. triangles with two bit-identical corner positions are degenerate: set aside, fixed at the end
    good = np.ones(m, np.bool_)
    for f in prange(m):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        ab = raw[a, 0] == raw[b, 0] and raw[a, 1] == raw[b, 1] and raw[a, 2] == raw[b, 2]
        ac = raw[a, 0] == raw[c, 0] and raw[a, 1] == raw[c, 1] and raw[a, 2] == raw[c, 2]
        bc = raw[b, 0] == raw[c, 0] and raw[b, 1] == raw[c, 1] and raw[b, 2] == raw[c, 2]
        good[f] = not (ab or ac or bc)
    order = np.flatnonzero(good)  # good triangles keep their order
    g = order.size
    verts = np.empty((g, 3), np.int64)
    # 2. per triangle: first-order derivatives (normalized), UV orientation, "group with any" flag
    tan_s = np.zeros((g, 3))
    tan_t = np.zeros((g, 3))
    orient = np.zeros(g, np.bool_)
    with_any = np.ones(g, np.bool_)
    for t in prange(g):
        f = order[t]
        i0, i1, i2 = weld_id[faces[f, 0]], weld_id[faces[f, 1]], weld_id[faces[f, 2]]
        verts[t, 0], verts[t, 1], verts[t, 2] = i0, i1, i2
        # float32 arithmetic on unit-box coordinates, as the reference: a sliver whose corners differ
        # below float32 resolution is classified (good or "group with any") exactly as there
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
            mag_s = ls / abs(area)
            mag_t = lt / abs(area)
            with_any[t] = not (mag_s > tiny32 and mag_t > tiny32)
    # 3. corners of good triangles per welded vertex, in triangle order (counting sort)
    start = np.zeros(n + 1, np.int64)
    for t in range(g):
        for i in range(3):
            start[verts[t, i] + 1] += 1
    for v in range(n):
        start[v + 1] += start[v]
    fill = start[:-1].copy()
    corner_of = np.empty(3 * g, np.int64)
    for t in range(g):
        for i in range(3):
            v = verts[t, i]
            corner_of[fill[v]] = 3 * t + i
            fill[v] += 1
    # 4. neighbours across edges (edge i runs from corner i to i + 1); an edge pairs with the first
    #    later triangle that has it reversed and still free (the reference's rule for shared edges)
    neighbour = np.full((g, 3), -1, np.int64)
    for t in range(g):
        for e in range(3):
            if neighbour[t, e] >= 0:
                continue
            a, b = verts[t, e], verts[t, (e + 1) % 3]
            for k in range(start[a], start[a + 1]):
                corner = corner_of[k]
                t2 = corner // 3
                if t2 <= t:
                    continue
                e2 = (corner % 3 + 2) % 3  # edge of t2 that ends at a
                if verts[t2, e2] == b and neighbour[t2, e2] < 0:
                    neighbour[t, e] = t2
                    neighbour[t2, e2] = t
                    break
    # 5. the 4-rule groups: around each vertex, flood the fan through edge neighbours whose UV
    #    orientation agrees; a "group with any" triangle takes the orientation of the first group
    group = np.full(3 * g, -1, np.int64)
    group_vertex = np.empty(3 * g, np.int64)
    group_orient = np.empty(3 * g, np.bool_)
    groups = 0
    stack = np.empty(3 * g + 2, np.int64)
    for f in range(g):
        for i in range(3):
            if with_any[f] or group[3 * f + i] >= 0:
                continue
            gid = groups
            groups += 1
            rep = verts[f, i]
            group_vertex[gid] = rep
            group_orient[gid] = orient[f]
            group[3 * f + i] = gid
            top = 0
            for nb in (neighbour[f, i], neighbour[f, (i + 2) % 3]):
                if nb >= 0:
                    stack[top] = nb
                    top += 1
            while top > 0:
                top -= 1
                t = stack[top]
                j = 0 if verts[t, 0] == rep else (1 if verts[t, 1] == rep else 2)
                if group[3 * t + j] >= 0:
                    continue
                if with_any[t] and group[3 * t] < 0 and group[3 * t + 1] < 0 and group[3 * t + 2] < 0:
                    orient[t] = group_orient[gid]
                if orient[t] != group_orient[gid]:
                    continue
                group[3 * t + j] = gid
                for nb in (neighbour[t, j], neighbour[t, (j + 2) % 3]):
                    if nb >= 0:
                        stack[top] = nb
                        top += 1
    # members of each group, in triangle order
    member_start = np.zeros(groups + 1, np.int64)
    for k in range(3 * g):
        if group[k] >= 0:
            member_start[group[k] + 1] += 1
    for k in range(groups):
        member_start[k + 1] += member_start[k]
    fill = member_start[:-1].copy()
    members = np.empty(member_start[groups], np.int64)
    for k in range(3 * g):
        gid = group[k]
        if gid >= 0:
            members[fill[gid]] = k
            fill[gid] += 1
    # 6. one tangent per group (or per member when some tangents in the fan are antiparallel):
    #    projected tangents weighted by the corner angle
    frame = np.zeros((3 * g, 3))
    fallback = np.zeros(groups, np.int64)
    proj_s = np.empty((members.size, 3))
    proj_t = np.empty((members.size, 3))
    angle = np.zeros(members.size)
    for gid in prange(groups):
        lo, hi = member_start[gid], member_start[gid + 1]
        count = hi - lo
        rep = group_vertex[gid]
        nx, ny, nz = normals[rep, 0], normals[rep, 1], normals[rep, 2]
        ps = proj_s[lo:hi]
        pt = proj_t[lo:hi]
        weight = angle[lo:hi]
        for k in range(count):
            corner = members[lo + k]
            t, j = corner // 3, corner % 3
            d = nx * tan_s[t, 0] + ny * tan_s[t, 1] + nz * tan_s[t, 2]
            ps[k, 0], ps[k, 1], ps[k, 2], _ = normalize_or_zero(tan_s[t, 0] - d * nx, tan_s[t, 1] - d * ny, tan_s[t, 2] - d * nz, _TINY)
            d = nx * tan_t[t, 0] + ny * tan_t[t, 1] + nz * tan_t[t, 2]
            pt[k, 0], pt[k, 1], pt[k, 2], _ = normalize_or_zero(tan_t[t, 0] - d * nx, tan_t[t, 1] - d * ny, tan_t[t, 2] - d * nz, _TINY)
            if not with_any[t]:
                prev, nxt = verts[t, (j + 2) % 3], verts[t, (j + 1) % 3]
                ax, ay, az = positions[prev, 0] - positions[rep, 0], positions[prev, 1] - positions[rep, 1], positions[prev, 2] - positions[rep, 2]
                bx, by, bz = positions[nxt, 0] - positions[rep, 0], positions[nxt, 1] - positions[rep, 1], positions[nxt, 2] - positions[rep, 2]
                la = math.sqrt(ax * ax + ay * ay + az * az)
                lb = math.sqrt(bx * bx + by * by + bz * bz)
                d = nx * ax + ny * ay + nz * az
                ax, ay, az, _ = normalize_or_zero(ax - d * nx, ay - d * ny, az - d * nz, _TINY * la)
                d = nx * bx + ny * by + nz * bz
                bx, by, bz, _ = normalize_or_zero(bx - d * nx, by - d * ny, bz - d * nz, _TINY * lb)
                cosine = min(1.0, max(-1.0, ax * bx + ay * by + az * bz))
                weight[k] = math.acos(cosine)
        split = False
        for k in range(count):
            if with_any[members[lo + k] // 3]:
                continue
            for k2 in range(k + 1, count):
                if with_any[members[lo + k2] // 3]:
                    continue
                cs = ps[k, 0] * ps[k2, 0] + ps[k, 1] * ps[k2, 1] + ps[k, 2] * ps[k2, 2]
                ct = pt[k, 0] * pt[k2, 0] + pt[k, 1] * pt[k2, 1] + pt[k, 2] * pt[k2, 2]
                if not (cs > _ANTIPARALLEL and ct > _ANTIPARALLEL):
                    split = True
        for k in range(count if split else 1):
            sx, sy, sz = 0.0, 0.0, 0.0
            any_k = with_any[members[lo + k] // 3]
            for k2 in range(count):
                if not split or any_k or k2 == k or with_any[members[lo + k2] // 3]:
                    take = True
                else:
                    cs = ps[k, 0] * ps[k2, 0] + ps[k, 1] * ps[k2, 1] + ps[k, 2] * ps[k2, 2]
                    ct = pt[k, 0] * pt[k2, 0] + pt[k, 1] * pt[k2, 1] + pt[k, 2] * pt[k2, 2]
                    take = cs > _ANTIPARALLEL and ct > _ANTIPARALLEL
                if take:
                    sx += weight[k2] * ps[k2, 0]
                    sy += weight[k2] * ps[k2, 1]
                    sz += weight[k2] * ps[k2, 2]
            sx, sy, sz, ok = normalize_or_zero(sx, sy, sz, 0.0)
            if not ok:
                fallback[gid] += count if not split else 1
                sx, sy, sz = fallback_axis(nx, ny, nz)
            first, last = (0, count) if not split else (k, k + 1)
            for k2 in range(first, last):
                corner = members[lo + k2]
                frame[corner, 0], frame[corner, 1], frame[corner, 2] = sx, sy, sz
    # 7. results: good corners from their group, corners of no group get the reference's default
    #    frame (1, 0, 0, -1); degenerate triangles copy the first good corner at the same welded vertex
    for t in prange(g):
        f = order[t]
        for i in range(3):
            row = 3 * f + i
            gid = group[3 * t + i]
            if gid >= 0:
                out[row, 0], out[row, 1], out[row, 2] = frame[3 * t + i, 0], frame[3 * t + i, 1], frame[3 * t + i, 2]
                out[row, 3] = 1.0 if group_orient[gid] else -1.0
            else:
                out[row, 0], out[row, 1], out[row, 2], out[row, 3] = 1.0, 0.0, 0.0, -1.0
    for f in prange(m):
        if good[f]:
            continue
        for i in range(3):
            row = 3 * f + i
            v = weld_id[faces[f, i]]
            if start[v] < start[v + 1]:
                corner = corner_of[start[v]]
                source = 3 * order[corner // 3] + corner % 3
                for c in range(4):
                    out[row, c] = out[source, c]
            else:
                out[row, 0], out[row, 1], out[row, 2], out[row, 3] = 1.0, 0.0, 0.0, -1.0
    return m - g + with_any.sum(), fallback.sum()

