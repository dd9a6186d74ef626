"""What every map of one bake may read: the low mesh's frames, the high surface, the caster, options."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(eq=False)
class Context:
    """Built once per bake by :func:`tangentkit.bake.bake` (and by ``procedural_bump``).

    Attributes
    ----------
    low_positions, low_faces : the low mesh's arrays (read-only float64 / int64).
    unit_low_normals : (n, 3) float64
        The low mesh's unit vertex normals (the shading normals N).
    corner_normals : (3m, 3) float64
        The same per corner (the frames' N): unit or zero, as :func:`tangentkit.tangentspace.encode_at` takes them with ``unit_normals=True``.
    tangents : (3m, 4) float64 or None
        The low mesh's per-corner tangents (None when no map needs them).
    caster : RayCaster or None
        Embree scene of the high mesh (None for a procedural source, and with bake groups when every low
        face is in a group).
    groups : GroupedRays or None
        With bake groups: each low face's group and each group's scene (:func:`casters`).
    high : HighSurface or None
    space, y : str
        Normal-like maps' encoding.
    options : dict
        Per-map options (``rays``, ``max_distance``, ``cone``).
    precomputed : dict
        Per map name, what its class's ``prepare(high)`` made ahead (the bake runs it beside the UV layout).
    """

    low_positions: np.ndarray
    low_faces: np.ndarray
    unit_low_normals: np.ndarray
    corner_normals: np.ndarray
    tangents: np.ndarray | None
    caster: object
    high: object
    space: str = "tangent"
    y: str = "+"
    options: dict = field(default_factory=dict)
    precomputed: dict = field(default_factory=dict)
    groups: object = None

    def casters(self, low_triangles: np.ndarray):
        """``(caster, rows)`` pairs: the Embree scene that further rays from the samples of these low
        triangles meet (the high part of their bake group, else the whole high mesh) and which of them."""
        if self.groups is None:
            return [(self.caster, np.arange(low_triangles.shape[0]))]
        group = self.groups.group_of_face[low_triangles]
        return [(self.groups.members[g][1], np.flatnonzero(group == g)) for g in np.unique(group).tolist()]
