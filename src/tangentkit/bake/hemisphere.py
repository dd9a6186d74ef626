"""Further rays from the high hits, shared by the AO-like maps (``ao``, ``bent``, ``thickness``).

From each hit, ``rays`` directions cosine-weighted about the high shading normal (or about its
opposite, into the mesh, for thickness), within a cone; stratified (Hammersley points rotated per
sample by a hash of the sample, so bakes are reproducible). Self-intersection: a ray starts a small
offset (2e-5 of the high mesh's largest extent) off the hit on the side of the face's own plane it is
cast to, and a direction that the shading normal tilts below that plane is mirrored above it, so no
ray can hit its own face and a convex surface is fully open (AO exactly 1), with no bias at all on
flat or convex surfaces and a bias of the order of the offset in concave corners.
"""

from __future__ import annotations

import numpy as np

OFFSET = 2e-5  # in Embree's unit box: about 300 float32 steps at the box's scale
_BATCH = 1 << 16  # further rays per embreex call


def seeds(chunk) -> np.ndarray:
    """(k,) uint64 per sample, from its low triangle and barycentrics (the same sample, the same rays)."""
    bits = np.ascontiguousarray(chunk.weights[:, 1:]).view(np.uint64)
    return (chunk.triangles.astype(np.uint64) * np.uint64(0x9E3779B97F4A7C15)) ^ bits[:, 0] ^ (bits[:, 1] * np.uint64(0xBF58476D1CE4E5B9))


def occlusion(ctx, chunk) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Open fraction (k,) and summed open directions (k, 3) of every found sample, memoized on the chunk
    (``ao`` and ``bent`` share one set of rays); also the indices of the found samples."""
    cached = chunk.cache.get("occlusion")
    if cached is not None:
        return cached
    from . import _kernels

    count = ctx.options["rays"]
    limit = ctx.options["max_distance"]
    rows = np.flatnonzero(chunk.hits.found)
    fraction, bent = np.ones(rows.size), np.zeros((rows.size, 3))
    per_batch = max(1, _BATCH // count)
    sample_seeds = seeds(chunk)
    for caster, members in ctx.casters(chunk.triangles[rows]):  # with bake groups: each group's own high part
        centre, scale = caster.unit_box
        reach = np.float32(1e30 if limit is None else max(limit * scale - OFFSET, 0.0))
        for start in range(0, members.size, per_batch):
            at = members[start : start + per_batch]
            origins, directions, _ = _rays(ctx, chunk, rows[at], sample_seeds, count, False, 0.0, centre, scale)
            blocked = caster.occluded_unit_box(origins, directions, np.full(len(origins), reach, np.float32))
            part_fraction, part_bent = np.empty(at.size), np.empty((at.size, 3))
            _kernels.open_fraction(np.ascontiguousarray(blocked, dtype=np.int32), directions, count, part_fraction, part_bent)
            fraction[at], bent[at] = part_fraction, part_bent
    chunk.cache["occlusion"] = (rows, fraction, bent)
    return rows, fraction, bent


def thickness(ctx, chunk) -> tuple[np.ndarray, np.ndarray]:
    """Mean inward distance (k,) of every found sample (0 where no ray met the mesh again), and their indices."""
    from . import _kernels

    count = ctx.options["rays"]
    cos_max = float(np.cos(np.radians(ctx.options["cone"])))
    rows = np.flatnonzero(chunk.hits.found)
    out = np.zeros(rows.size)
    per_batch = max(1, _BATCH // count)
    sample_seeds = seeds(chunk)
    for caster, members in ctx.casters(chunk.triangles[rows]):  # with bake groups: each group's own high part
        centre, scale = caster.unit_box
        for start in range(0, members.size, per_batch):
            at = members[start : start + per_batch]
            origins, directions, lift = _rays(ctx, chunk, rows[at], sample_seeds, count, True, cos_max, centre, scale)
            hits = caster.cast_unit_box(origins, directions, np.full(len(origins), 1e30, np.float32))
            part = np.empty(at.size)
            _kernels.mean_distance(np.ascontiguousarray(hits["primID"], dtype=np.int32), hits["tfar"], lift, count, OFFSET, float(scale), part)
            out[at] = part
    return rows, out


def _rays(ctx, chunk, part, sample_seeds, count, inward, cos_max, centre, scale):
    from . import _kernels

    hits = chunk.hits
    k = part.size * count
    origins, directions, lift = np.empty((k, 3), np.float32), np.empty((k, 3), np.float32), np.empty(k)
    _kernels.hemisphere_rays(
        ctx.high.positions, ctx.high.faces, np.ascontiguousarray(hits.triangles[part]), np.ascontiguousarray(hits.barycentrics[part]),
        np.ascontiguousarray(hits.normals[part]), np.ascontiguousarray(sample_seeds[part]), count, inward, cos_max, OFFSET,
        centre, float(scale), origins, directions, lift,
    )
    return origins, directions, lift
