"""numba kernels of the baker, at module level (so numba's on-disk cache finds them in every process).

Each kernel is called with one set of argument types: C-contiguous, writable float64 / int64 arrays
(float32 where Embree reads or writes them). The callers in this package make their arrays so.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def _blend(values, a, b, c, wa, wb, wc):
    """The 3-vector of rows a, b, c of ``values`` at weights wa, wb, wc (one row of :func:`lerp`)."""
    return (
        wa * values[a, 0] + wb * values[b, 0] + wc * values[c, 0],
        wa * values[a, 1] + wb * values[b, 1] + wc * values[c, 1],
        wa * values[a, 2] + wb * values[b, 2] + wc * values[c, 2],
    )


@njit(cache=True, inline="always")
def _face_normal(positions, faces, t):
    """Unit geometric normal of face ``t`` (zeros for a zero-area face)."""
    a, b, c = faces[t, 0], faces[t, 1], faces[t, 2]
    ux, uy, uz = positions[b, 0] - positions[a, 0], positions[b, 1] - positions[a, 1], positions[b, 2] - positions[a, 2]
    vx, vy, vz = positions[c, 0] - positions[a, 0], positions[c, 1] - positions[a, 1], positions[c, 2] - positions[a, 2]
    x, y, z = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
    length = np.sqrt(x * x + y * y + z * z)
    if length > 0:
        return x / length, y / length, z / length
    return 0.0, 0.0, 0.0


@njit(cache=True, nogil=True)
def lerp(values, faces, triangles, barycentrics):
    """(k, 3) barycentric interpolation of the rows of ``values`` (n, 3); zeros where the triangle is -1."""
    k = triangles.shape[0]
    out = np.zeros((k, 3))
    for i in range(k):
        t = triangles[i]
        if t < 0:
            continue
        x, y, z = _blend(values, faces[t, 0], faces[t, 1], faces[t, 2], barycentrics[i, 0], barycentrics[i, 1], barycentrics[i, 2])
        out[i, 0], out[i, 1], out[i, 2] = x, y, z
    return out


@njit(cache=True, nogil=True)
def hit_points(positions, faces, triangles, barycentrics, low_positions, low_faces, low_triangles, low_weights, out):
    """Into ``out`` (3, k), planar: each hit's point on the high surface (``triangles``, ``barycentrics``), and
    where the ray missed (triangle -1) the sample's point on the low surface (``low_triangles``, ``low_weights``)."""
    for i in range(triangles.shape[0]):
        t = triangles[i]
        if t >= 0:
            x, y, z = _blend(positions, faces[t, 0], faces[t, 1], faces[t, 2], barycentrics[i, 0], barycentrics[i, 1], barycentrics[i, 2])
        else:
            t = low_triangles[i]
            x, y, z = _blend(low_positions, low_faces[t, 0], low_faces[t, 1], low_faces[t, 2], low_weights[i, 0], low_weights[i, 1], low_weights[i, 2])
        out[0, i], out[1, i], out[2, i] = x, y, z


@njit(cache=True, nogil=True)
def part_colors(colors, face_rows, triangles, out):
    """Into ``out`` (3, k), planar: the colour row ``colors[face_rows[t]]`` of each hit's triangle ``t``; the
    last row (black) where ``t`` is -1, a miss."""
    miss = colors.shape[0] - 1
    for i in range(triangles.shape[0]):
        t = triangles[i]
        row = face_rows[t] if t >= 0 else miss
        out[0, i], out[1, i], out[2, i] = colors[row, 0], colors[row, 1], colors[row, 2]


@njit(cache=True, nogil=True)
def lerp_found(values, faces, triangles, barycentrics, found, out):
    """Into ``out`` (k,): the barycentric interpolation of the per-vertex scalars ``values`` (n,) at each
    found hit; 0 elsewhere."""
    for i in range(triangles.shape[0]):
        if found[i]:
            t = triangles[i]
            out[i] = barycentrics[i, 0] * values[faces[t, 0]] + barycentrics[i, 1] * values[faces[t, 1]] + barycentrics[i, 2] * values[faces[t, 2]]
        else:
            out[i] = 0.0


@njit(cache=True, nogil=True)
def ray_setup(positions, faces, directions, cage, use_cage, triangles, weights, front, rear, centre, scale, origins, rays, limits, lead):
    """The ray of each low sample (see :mod:`tangentkit.bake.rays`), written straight into embreex's float32
    unit-box arrays; ``lead`` gets the distance from the ray's origin to the low surface. Where the smooth
    directions cancel (or are zero), the low face's geometric normal is the direction; a sample with no
    direction at all gets an inactive ray (limit -1), which Embree reports as a miss. Returns how many
    samples needed the face-normal fallback or had no direction."""
    tiny = 1e-9 * max(front, rear, 1e-300)  # a cage point this close to the low one gives no direction
    fallbacks = 0
    for i in range(triangles.shape[0]):
        t = triangles[i]
        a, b, c = faces[t, 0], faces[t, 1], faces[t, 2]
        wa, wb, wc = weights[i, 0], weights[i, 1], weights[i, 2]
        px, py, pz = _blend(positions, a, b, c, wa, wb, wc)
        dx, dy, dz = _blend(directions, a, b, c, wa, wb, wc)
        length = np.sqrt(dx * dx + dy * dy + dz * dz)
        if not length > 0:  # opposite (or zero) directions: the low face's own normal instead
            dx, dy, dz = _face_normal(positions, faces, t)
            length = np.sqrt(dx * dx + dy * dy + dz * dz)
            fallbacks += 1
        usable = length > 0
        if usable:
            dx, dy, dz = dx / length, dy / length, dz / length
        reach = front
        ox, oy, oz = px + front * dx, py + front * dy, pz + front * dz
        if use_cage:
            qx, qy, qz = _blend(cage, a, b, c, wa, wb, wc)
            tx, ty, tz = px - qx, py - qy, pz - qz
            span = np.sqrt(tx * tx + ty * ty + tz * tz)
            if span > 0 and span > tiny:
                dx, dy, dz = -tx / span, -ty / span, -tz / span
                reach = span
                ox, oy, oz = px - tx, py - ty, pz - tz
                usable = True
        lead[i] = reach
        origins[i, 0] = (ox - centre[0]) * scale
        origins[i, 1] = (oy - centre[1]) * scale
        origins[i, 2] = (oz - centre[2]) * scale
        rays[i, 0], rays[i, 1], rays[i, 2] = -dx, -dy, -dz
        limits[i] = (reach + rear) * scale if usable else -1.0
    return fallbacks


@njit(cache=True, nogil=True)
def ray_finish(primitives, u, v, tfar, positions, normals, faces, lead, scale, triangles, barycentrics, out, found, offsets):
    """Per hit: the high triangle and barycentrics, the unit interpolated high normal (the face's geometric
    normal where the interpolated one has zero length), whether it counts, and the hit's offset from the
    low surface along the ray (positive outward). Returns how many hits needed the face-normal fallback."""
    fallbacks = 0
    for i in range(primitives.shape[0]):
        t = primitives[i]
        found[i] = False
        offsets[i] = np.nan
        triangles[i] = -1
        out[i, 0] = out[i, 1] = out[i, 2] = 0.0
        barycentrics[i, 0] = barycentrics[i, 1] = barycentrics[i, 2] = 0.0
        if t < 0:
            continue
        wb, wc = np.float64(u[i]), np.float64(v[i])
        wa = 1.0 - wb - wc
        x, y, z = _blend(normals, faces[t, 0], faces[t, 1], faces[t, 2], wa, wb, wc)
        length = np.sqrt(x * x + y * y + z * z)
        if not length > 0:
            fallbacks += 1
            x, y, z = _face_normal(positions, faces, t)
            length = np.sqrt(x * x + y * y + z * z)
            if not length > 0:
                continue
        out[i, 0], out[i, 1], out[i, 2] = x / length, y / length, z / length
        triangles[i] = t
        barycentrics[i, 0], barycentrics[i, 1], barycentrics[i, 2] = wa, wb, wc
        found[i] = True
        offsets[i] = lead[i] - np.float64(tfar[i]) / scale
    return fallbacks


@njit(cache=True, nogil=True)
def scatter(texels, values, hit, extension, spans, images, hits):
    """Write each texel of one chunk (its entries contiguous) into every map at once, in one pass over the entries.

    ``values`` (C, k') float64, k' >= k: every map's per-sample values, one row per channel (planar).
    ``images``: one flat float32 array holding each map's (h * w, c) image; ``spans`` (M, 4) int64, per map:
    its first row in ``values``, its channels c, the offset of its image in ``images``, and its mode: 0, the
    mean of the texel's hit samples' values, or of all its samples' (miss) values where none hit; 1, the same
    of a 3-vector, made unit and stored as ``(v + 1) / 2``; 2, the mean of the hit samples' values, left
    alone where none hit. In an ``extension`` chunk texels without a hit are left alone in every map.
    ``hits`` (h * w,) gets the number of hit samples per texel."""
    k = texels.shape[0]
    rows = values.shape[0]
    # per row of values: where its channel of texel t goes (offset + t * stride) and its mode; the unit maps
    offset, stride, mode = np.empty(rows, np.int64), np.empty(rows, np.int64), np.empty(rows, np.int64)
    units = np.empty(spans.shape[0], np.int64)
    n_units = 0
    for m in range(spans.shape[0]):
        for c in range(spans[m, 1]):
            r = spans[m, 0] + c
            offset[r], stride[r], mode[r] = spans[m, 2] + c, spans[m, 1], spans[m, 3]
        if spans[m, 3] == 1:
            units[n_units] = m
            n_units += 1
    total = np.zeros(rows)
    i = 0
    while i < k:
        t = texels[i]
        j = i
        n = 0
        while j < k and texels[j] == t:
            if hit[j]:
                n += 1
            j += 1
        hits[t] = n
        if n == 0 and extension:
            i = j
            continue
        if j - i == 1:  # one entry (one sample a texel): its values are the mean, exactly, with no division
            for r in range(rows):
                total[r] = values[r, i]
                if mode[r] == 0 or (mode[r] == 2 and n > 0):
                    images[offset[r] + t * stride[r]] = total[r]
        else:
            for r in range(rows):
                total[r] = 0.0
            for e in range(i, j):
                if n == 0 or hit[e]:
                    for r in range(rows):
                        total[r] += values[r, e]
            count = n if n > 0 else j - i
            for r in range(rows):
                if mode[r] == 0 or (mode[r] == 2 and n > 0):
                    images[offset[r] + t * stride[r]] = total[r] / count
        for u in range(n_units):
            first, base = spans[units[u], 0], spans[units[u], 2] + t * 3
            x, y, z = total[first], total[first + 1], total[first + 2]
            length = np.sqrt(x * x + y * y + z * z)
            if length > 0:
                images[base] = 0.5 * (x / length + 1.0)
                images[base + 1] = 0.5 * (y / length + 1.0)
                images[base + 2] = 0.5 * (z / length + 1.0)
        i = j


@njit(cache=True, nogil=True)
def ring_levels(filled, rings):
    """The rings of a dilation (see :func:`tangentkit.bake.dilate`) of the texels under ``filled`` (h, w),
    computed once for any number of images: ``level`` (h, w) int32, 0 under ``filled``, r for the texels
    ring r reaches (8-neighbourhood), -1 beyond; ``order`` the flat texels of the rings in the order a
    dilation fills them: by ``2 r + row``, then in raster order.

    The ring of a texel is its chessboard distance to the filled texels, which the two raster passes of a
    3 x 3 chamfer mask of unit weights give exactly (Rosenfeld and Pfaltz 1966), capped at ``rings + 1``;
    every pass runs through memory in order, where growing the rings one by one visits each ring's texels
    scattered over the map. A texel of ring r reads its neighbours of lower rings, whose rows are at most
    one away: their keys ``2 r' + row'`` are smaller, so ``order`` lists every texel after what it reads.
    Unlike ring after ring, that order sweeps down the map once with the rings a few rows apart, so the
    rows a texel reads are still in the cache (a third of the time of ring by ring, for 5 maps at 2048)."""
    h, w = filled.shape
    cap = rings + 1
    level = np.empty((h, w), np.int32)
    for i in range(h):  # forward: the neighbours above and to the left
        for j in range(w):
            if filled[i, j]:
                level[i, j] = 0
                continue
            d = cap
            if j > 0:
                d = min(d, level[i, j - 1] + 1)
            if i > 0:
                d = min(d, level[i - 1, j] + 1)
                if j > 0:
                    d = min(d, level[i - 1, j - 1] + 1)
                if j < w - 1:
                    d = min(d, level[i - 1, j + 1] + 1)
            level[i, j] = d
    keys = np.zeros(2 * cap + h + 1, np.int64)  # texels per key 2 r + row (then their first place in order)
    for i in range(h - 1, -1, -1):  # backward: below and to the right
        for j in range(w - 1, -1, -1):
            d = level[i, j]
            if d > 0:
                if j < w - 1:
                    d = min(d, level[i, j + 1] + 1)
                if i < h - 1:
                    d = min(d, level[i + 1, j] + 1)
                    if j < w - 1:
                        d = min(d, level[i + 1, j + 1] + 1)
                    if j > 0:
                        d = min(d, level[i + 1, j - 1] + 1)
                level[i, j] = d
            if 0 < d < cap:  # final here: 0, a ring, or cap (beyond them)
                keys[2 * d + i + 1] += 1
    for k in range(1, keys.shape[0]):
        keys[k] += keys[k - 1]
    order = np.empty(keys[-1], np.int32)
    for i in range(h):
        for j in range(w):
            r = level[i, j]
            if r == cap:
                level[i, j] = -1
            elif r > 0:
                order[keys[2 * r + i]] = i * w + j
                keys[2 * r + i] += 1
    return level, order


@njit(cache=True, nogil=True)
def dilate_texels(images, spans, level, order):
    """Fill the texels ``order`` (:func:`ring_levels`'s order: each after every texel it reads) in every
    image, each with the weighted mean of its neighbours of a lower ring (orthogonal weight 1, diagonal 1/2).
    ``images``: one flat float32 array holding (h * w, c) images, ``spans`` (M, 2) int64 the offset and
    channels c of each (the images are independent: several threads may fill different ones)."""
    h, w = level.shape
    rows = 0
    for m in range(spans.shape[0]):
        rows += spans[m, 1]
    offset, stride = np.empty(rows, np.int64), np.empty(rows, np.int64)  # channel q of texel p: offset[q] + p * stride[q]
    q = 0
    for m in range(spans.shape[0]):
        for c in range(spans[m, 1]):
            offset[q], stride[q] = spans[m, 0] + c, spans[m, 1]
            q += 1
    near, share = np.empty(8, np.int64), np.empty(8)
    for f in range(order.shape[0]):
        p = np.int64(order[f])
        i, j = p // w, p % w
        r = level[i, j]
        count = 0
        weight = 0.0
        for di in range(-1, 2):
            for dj in range(-1, 2):
                a, b = i + di, j + dj
                if 0 <= a < h and 0 <= b < w and 0 <= level[a, b] < r:
                    s = 1.0 if (di == 0 or dj == 0) else 0.5
                    near[count], share[count] = a * w + b, s
                    count += 1
                    weight += s
        for q in range(rows):
            total = 0.0
            for u in range(count):
                total += share[u] * images[offset[q] + near[u] * stride[q]]
            images[offset[q] + p * stride[q]] = total / weight


@njit(cache=True, nogil=True)
def unit_texels(images, order, units):
    """The texels ``order`` of every unit map (``units``, offsets of 3-channel images holding ``(v + 1) / 2``)
    made unit again (a mean of unit vectors is shorter), in float64: ``v = 2 x - 1``, ``(v / |v| + 1) / 2``
    (a zero vector kept as it is)."""
    for u in range(units.shape[0]):
        base = units[u]
        for f in range(order.shape[0]):
            o = base + np.int64(order[f]) * 3
            x = 2.0 * np.float64(images[o]) - 1.0
            y = 2.0 * np.float64(images[o + 1]) - 1.0
            z = 2.0 * np.float64(images[o + 2]) - 1.0
            length = np.sqrt(x * x + y * y + z * z)
            if length > 0:
                images[o] = (x / length + 1.0) / 2.0
                images[o + 1] = (y / length + 1.0) / 2.0
                images[o + 2] = (z / length + 1.0) / 2.0


@njit(cache=True, nogil=True)
def plane_weights(uvs, faces, triangles, texels, height, width, extrapolate, weights, good):
    """Barycentrics of the centres of ``texels`` (flat, of a ``height x width`` map) in the UV planes of
    ``triangles``, unclamped, into ``weights`` (k, 3); ``good`` where the triangle has UV area and no weight is
    below ``-extrapolate``. Texel space: x = u * width, y = (1 - v) * height."""
    for k in range(texels.shape[0]):
        f = triangles[k]
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        x0, y0 = uvs[a, 0] * width, (1.0 - uvs[a, 1]) * height
        x1, y1 = uvs[b, 0] * width, (1.0 - uvs[b, 1]) * height
        x2, y2 = uvs[c, 0] * width, (1.0 - uvs[c, 1]) * height
        px, py = (texels[k] % width) + 0.5, (texels[k] // width) + 0.5
        ex1, ey1, ex2, ey2 = x1 - x0, y1 - y0, x2 - x0, y2 - y0
        qx, qy = px - x0, py - y0
        area = ex1 * ey2 - ey1 * ex2
        ok = area != 0.0
        if not ok:
            area = 1.0
        b1 = (qx * ey2 - qy * ex2) / area
        b2 = (ex1 * qy - ey1 * qx) / area
        w0 = 1.0 - b1 - b2
        weights[k, 0], weights[k, 1], weights[k, 2] = w0, b1, b2
        good[k] = ok and min(w0, b1, b2) >= -extrapolate


@njit(cache=True, nogil=True)
def grow_labels(labels, rings):
    """Label empty texels (-1) up to ``rings`` rings out with a nearest labelled neighbour's label, in place
    (orthogonal neighbours first); return the newly labelled texels (flat indices, ring by ring)."""
    h, w = labels.shape
    frontier = np.empty(h * w, np.int32)
    count = 0
    # the labelled texels with an empty 8-neighbour, in raster order: per row, whether each column of the
    # three rows around it has an empty texel, then whether one of the three columns around a texel has
    empty = np.empty(w + 2, np.bool_)
    empty[0] = empty[w + 1] = False  # outside the map counts as labelled
    for i in range(h):
        for j in range(w):
            e = labels[i, j] < 0
            if i > 0:
                e = e or labels[i - 1, j] < 0
            if i < h - 1:
                e = e or labels[i + 1, j] < 0
            empty[j + 1] = e
        for j in range(w):
            if labels[i, j] >= 0 and (empty[j] or empty[j + 1] or empty[j + 2]):
                frontier[count] = i * w + j
                count += 1
    added = np.empty(h * w, np.int32)
    total = 0
    for _ in range(rings):
        start = total
        for diagonal in range(2):
            for f in range(count):
                i, j = frontier[f] // w, frontier[f] % w
                for di in range(-1, 2):
                    for dj in range(-1, 2):
                        if (di == 0 and dj == 0) or ((di != 0 and dj != 0) != (diagonal == 1)):
                            continue
                        a, b = i + di, j + dj
                        if 0 <= a < h and 0 <= b < w and labels[a, b] < 0:
                            labels[a, b] = labels[i, j]
                            added[total] = a * w + b
                            total += 1
        if total == start:
            break
        frontier[: total - start] = added[start:total]
        count = total - start
    return added[:total].copy()


@njit(cache=True, inline="always")
def _mix(x):
    """splitmix64's finalizer: a well-spread 64-bit hash of ``x``."""
    x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return x ^ (x >> np.uint64(31))


@njit(cache=True, inline="always")
def _radical_inverse(j):
    """Van der Corput radical inverse of ``j`` in base 2, in [0, 1)."""
    bits = np.uint32(j)
    bits = (bits << np.uint32(16)) | (bits >> np.uint32(16))
    bits = ((bits & np.uint32(0x55555555)) << np.uint32(1)) | ((bits & np.uint32(0xAAAAAAAA)) >> np.uint32(1))
    bits = ((bits & np.uint32(0x33333333)) << np.uint32(2)) | ((bits & np.uint32(0xCCCCCCCC)) >> np.uint32(2))
    bits = ((bits & np.uint32(0x0F0F0F0F)) << np.uint32(4)) | ((bits & np.uint32(0xF0F0F0F0)) >> np.uint32(4))
    bits = ((bits & np.uint32(0x00FF00FF)) << np.uint32(8)) | ((bits & np.uint32(0xFF00FF00)) >> np.uint32(8))
    return np.float64(bits) * 2.3283064365386963e-10


@njit(cache=True, nogil=True)
def hemisphere_rays(positions, faces, hits, barycentrics, normals, seeds, count, inward, cos_max, offset, centre, scale, origins, directions, lift):
    """``count`` rays per hit ``i`` (rows ``i * count ...``) into embreex's float32 unit-box arrays.

    Directions are cosine-weighted about the hit's shading normal (``inward``: about its opposite)
    within a cone of ``cos_max`` = cos(half-angle): Hammersley points rotated per hit by a hash of
    ``seeds[i]``, so a bake is reproducible. Each ray starts ``offset`` (unit-box units) off the hit,
    on the side it is cast to of the face's own plane, and a direction below that plane is mirrored
    above it (the shading normal may lean past the face): the ray cannot hit its own face. ``lift``
    gets each ray's cosine to the face normal (to measure distances from the hit, not the origin).
    """
    # the stratum of ray j before the per-hit rotation: its azimuth's cosine and sine (the rotation by
    # 2 pi r2 is then one complex product, so no ray needs trigonometry of its own)
    strata_cos, strata_sin = np.empty(count), np.empty(count)
    for j in range(count):
        phi = 2.0 * np.pi * _radical_inverse(j)
        strata_cos[j], strata_sin[j] = np.cos(phi), np.sin(phi)
    spread = 1.0 - cos_max * cos_max
    for i in range(hits.shape[0]):
        t = hits[i]
        a, b, c = faces[t, 0], faces[t, 1], faces[t, 2]
        px, py, pz = _blend(positions, a, b, c, barycentrics[i, 0], barycentrics[i, 1], barycentrics[i, 2])
        gx, gy, gz = _face_normal(positions, faces, t)
        nx, ny, nz = normals[i, 0], normals[i, 1], normals[i, 2]
        if gx * nx + gy * ny + gz * nz < 0:
            gx, gy, gz = -gx, -gy, -gz
        if inward:
            nx, ny, nz, gx, gy, gz = -nx, -ny, -nz, -gx, -gy, -gz
        # an orthonormal basis (e, f, n) about the axis (Duff et al. 2017)
        sign = 1.0 if nz >= 0 else -1.0
        k = -1.0 / (sign + nz)
        m = nx * ny * k
        ex, ey, ez = 1.0 + sign * nx * nx * k, sign * m, -sign * nx
        fx, fy, fz = m, sign + ny * ny * k, -ny
        h = _mix(np.uint64(seeds[i]) + np.uint64(0x9E3779B97F4A7C15))
        r1 = np.float64(h >> np.uint64(11)) * 1.1102230246251565e-16
        r2 = np.float64(_mix(h) >> np.uint64(11)) * 1.1102230246251565e-16
        turn_cos, turn_sin = np.cos(2.0 * np.pi * r2), np.sin(2.0 * np.pi * r2)
        ox = (px + offset / scale * gx - centre[0]) * scale
        oy = (py + offset / scale * gy - centre[1]) * scale
        oz = (pz + offset / scale * gz - centre[2]) * scale
        for j in range(count):
            u1 = (j + 0.5) / count + r1
            u1 -= np.floor(u1)
            cos2 = 1.0 - u1 * spread  # cos^2 uniform: cosine-weighted in the cone
            cos_t = np.sqrt(cos2)
            sin_t = np.sqrt(max(0.0, 1.0 - cos2))
            # azimuth 2 pi (radical_inverse(j) + r2)
            lx = sin_t * (strata_cos[j] * turn_cos - strata_sin[j] * turn_sin)
            ly = sin_t * (strata_sin[j] * turn_cos + strata_cos[j] * turn_sin)
            dx = lx * ex + ly * fx + cos_t * nx
            dy = lx * ey + ly * fy + cos_t * ny
            dz = lx * ez + ly * fz + cos_t * nz
            below = dx * gx + dy * gy + dz * gz
            if below < 0:
                dx, dy, dz = dx - 2.0 * below * gx, dy - 2.0 * below * gy, dz - 2.0 * below * gz
            r = i * count + j
            lift[r] = max(below, -below)
            origins[r, 0], origins[r, 1], origins[r, 2] = ox, oy, oz
            directions[r, 0], directions[r, 1], directions[r, 2] = dx, dy, dz


@njit(cache=True, nogil=True)
def open_fraction(blocked, directions, count, out, bent):
    """Per hit: the fraction of its ``count`` rays not ``blocked`` (>= 0 means blocked), and the sum of
    their open directions (zero when all are blocked)."""
    for i in range(out.shape[0]):
        n = 0
        x = y = z = 0.0
        for j in range(i * count, (i + 1) * count):
            if blocked[j] < 0:
                n += 1
                x += directions[j, 0]
                y += directions[j, 1]
                z += directions[j, 2]
        out[i] = n / count
        bent[i, 0], bent[i, 1], bent[i, 2] = x, y, z


@njit(cache=True, nogil=True)
def mean_distance(primitives, tfar, lift, count, offset, scale, out):
    """Per hit: the mean distance (caller's units) from the hit, not the ray's origin ``offset`` off it, to
    where its ``count`` rays met the mesh (those that did); 0 if none did."""
    e = offset / scale
    for i in range(out.shape[0]):
        n = 0
        total = 0.0
        for j in range(i * count, (i + 1) * count):
            if primitives[j] >= 0:
                n += 1
                t = np.float64(tfar[j]) / scale
                total += np.sqrt(t * t + 2.0 * t * e * lift[j] + e * e)
        out[i] = total / n if n > 0 else 0.0


@njit(cache=True, nogil=True)
def absolute_percentile(values, where, q):
    """The ``q``-th percentile (0 to 100) of ``|values[where]|``, interpolated linearly between the two
    nearest ranks as ``np.percentile`` does; 0 where nothing is selected. Exact, in two passes over the
    values instead of a partition of a gathered copy: a histogram of 4096 bins over [0, max] finds the
    bins of the two ranks, and only the values in them are sorted."""
    n = 0
    largest = 0.0
    for i in range(values.shape[0]):
        if where[i]:
            v = abs(np.float64(values[i]))
            n += 1
            if v > largest:
                largest = v
    if n == 0:
        return 0.0
    position = q / 100.0 * (n - 1)
    low = int(np.floor(position))
    high = min(low + 1, n - 1)
    if not largest > 0:
        return 0.0
    bins = 4096
    scale = bins / largest
    counts = np.zeros(bins + 1, np.int64)
    for i in range(values.shape[0]):
        if where[i]:
            counts[min(int(abs(np.float64(values[i])) * scale), bins - 1)] += 1
    # the bins holding ranks low and high (0-based, ascending)
    seen, first_bin, below = 0, -1, 0
    last_bin = -1
    for b in range(bins):
        if first_bin < 0 and seen + counts[b] > low:
            first_bin, below = b, seen
        if seen + counts[b] > high:
            last_bin = b
            break
        seen += counts[b]
    kept = np.empty(seen + counts[last_bin] - below, np.float64)
    k = 0
    for i in range(values.shape[0]):
        if where[i]:
            v = abs(np.float64(values[i]))
            b = min(int(v * scale), bins - 1)
            if first_bin <= b <= last_bin:
                kept[k] = v
                k += 1
    kept = np.sort(kept[:k])
    # in the values' own precision, as np.percentile interpolates (the same number for float32 maps)
    a, c = values.dtype.type(kept[low - below]), values.dtype.type(kept[high - below])
    t = values.dtype.type(position - low)
    one = values.dtype.type(1.0)
    return np.float64(a + (c - a) * t if t < 0.5 else c - (c - a) * (one - t))


@njit(cache=True, nogil=True)
def curvature_of_sums(laplacian, area, normals, first, out):
    """Each vertex's signed mean curvature from :func:`curvature_sums`' welded sums into ``out`` (n,):
    ``H = L . (n / |n|) / (4 A)`` at the vertex's welded representative ``first[i]``, 0 where the normal
    or the area is zero."""
    for i in range(out.shape[0]):
        w = first[i]
        nx, ny, nz = normals[w, 0], normals[w, 1], normals[w, 2]
        length = max(np.sqrt(nx * nx + ny * ny + nz * nz), 1e-300)
        if area[w] > 0:
            out[i] = (laplacian[w, 0] * (nx / length) + laplacian[w, 1] * (ny / length) + laplacian[w, 2] * (nz / length)) / (4.0 * area[w])
        else:
            out[i] = 0.0


@njit(cache=True, nogil=True)
def curvature_sums(positions, faces, laplacian, area):
    """Per vertex, add each face's cotangent-weighted edges ``sum (cot a + cot b) (x_i - x_j)`` into
    ``laplacian`` (n, 3) and its mixed Voronoi area into ``area`` (n,) (Meyer et al. 2003); zero-area
    faces are skipped. ``faces`` index the welded vertices."""
    for f in range(faces.shape[0]):
        i0, i1, i2 = faces[f, 0], faces[f, 1], faces[f, 2]
        ax, ay, az = positions[i1, 0] - positions[i0, 0], positions[i1, 1] - positions[i0, 1], positions[i1, 2] - positions[i0, 2]
        bx, by, bz = positions[i2, 0] - positions[i0, 0], positions[i2, 1] - positions[i0, 1], positions[i2, 2] - positions[i0, 2]
        cx, cy, cz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
        twice = np.sqrt(cx * cx + cy * cy + cz * cz)
        if not twice > 0:
            continue
        corner = (i0, i1, i2)
        cots = (0.0, 0.0, 0.0)  # a tuple, not an array: no allocation per face
        for k in range(3):
            p, q, r = corner[k], corner[(k + 1) % 3], corner[(k + 2) % 3]
            ux, uy, uz = positions[q, 0] - positions[p, 0], positions[q, 1] - positions[p, 1], positions[q, 2] - positions[p, 2]
            vx, vy, vz = positions[r, 0] - positions[p, 0], positions[r, 1] - positions[p, 1], positions[r, 2] - positions[p, 2]
            cot = (ux * vx + uy * vy + uz * vz) / twice
            cots = (cot, cots[1], cots[2]) if k == 0 else ((cots[0], cot, cots[2]) if k == 1 else (cots[0], cots[1], cot))
        obtuse = cots[0] < 0 or cots[1] < 0 or cots[2] < 0
        for k in range(3):
            p, q, r = corner[k], corner[(k + 1) % 3], corner[(k + 2) % 3]
            # the edge q - r is opposite corner k
            ex, ey, ez = positions[q, 0] - positions[r, 0], positions[q, 1] - positions[r, 1], positions[q, 2] - positions[r, 2]
            w = cots[k]
            laplacian[q, 0] += w * ex
            laplacian[q, 1] += w * ey
            laplacian[q, 2] += w * ez
            laplacian[r, 0] -= w * ex
            laplacian[r, 1] -= w * ey
            laplacian[r, 2] -= w * ez
            if obtuse:
                area[p] += twice / 4.0 if cots[k] < 0 else twice / 8.0
            else:
                tqx, tqy, tqz = positions[q, 0] - positions[p, 0], positions[q, 1] - positions[p, 1], positions[q, 2] - positions[p, 2]
                trx, try_, trz = positions[r, 0] - positions[p, 0], positions[r, 1] - positions[p, 1], positions[r, 2] - positions[p, 2]
                area[p] += ((trx * trx + try_ * try_ + trz * trz) * cots[(k + 1) % 3] + (tqx * tqx + tqy * tqy + tqz * tqz) * cots[(k + 2) % 3]) / 8.0
