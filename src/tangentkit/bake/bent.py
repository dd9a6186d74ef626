"""The ``bent`` map: the mean open direction at each hit, encoded like the normal map.

The unit mean of the unoccluded directions of the AO rays (:mod:`tangentkit.bake.ao`, the same rays
when both maps are baked); the high normal where every ray is blocked, the low normal where the ray
missed. Tangent or object space, ``rgb = (v + 1) / 2``, as :mod:`tangentkit.bake.normal`.
"""

from __future__ import annotations

import numpy as np

from .hemisphere import occlusion
from .normal import encode_directions


class BentMap:
    """See the module notes."""

    name = "bent"
    channels = 3
    unit = True
    background = (0.5, 0.5, 1.0)
    needs_tangents = True

    def __init__(self, ctx) -> None:
        self.ctx = ctx

    def values(self, chunk, out: np.ndarray) -> int:
        rows, _, bent = occlusion(self.ctx, chunk)
        directions = np.array(chunk.hits.normals)
        length = np.linalg.norm(bent, axis=1)
        open_rows = length > 0
        directions[rows[open_rows]] = bent[open_rows] / length[open_rows, None]
        encoded, _ = encode_directions(self.ctx, chunk, directions, chunk.hits.found)
        out[:] = encoded.T
        return 0  # the normal map counts singular frames once
