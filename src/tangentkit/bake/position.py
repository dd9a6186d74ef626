"""The ``position`` map: the object-space position of the high hit.

Mesh units, the mean over a texel's hits; where the rays missed, the low surface point (flagged in
the miss mask). An 8/16-bit file stores ``(p - lo) / (hi - lo)`` per axis, ``[lo, hi]`` the high
mesh's bounding box (:attr:`BakedMaps.scales`).
"""

from __future__ import annotations

import numpy as np

from .driver import Chunk


class PositionMap:
    """See the module notes."""

    name = "position"
    channels = 3
    unit = False
    background = (0.0, 0.0, 0.0)

    def __init__(self, ctx) -> None:
        self.ctx = ctx

    def values(self, chunk: Chunk, out: np.ndarray) -> int:
        from ._kernels import hit_points

        ctx, hits = self.ctx, chunk.hits
        hit_points(ctx.high.positions, ctx.high.faces, hits.triangles, hits.barycentrics, ctx.low_positions, ctx.low_faces, chunk.triangles, chunk.weights, out)
        return 0

    def file_scale(self, image: np.ndarray, padded: np.ndarray) -> dict:
        used = np.zeros(self.ctx.high.positions.shape[0], dtype=bool)
        used[self.ctx.high.faces.reshape(-1)] = True
        points = self.ctx.high.positions if used.all() else self.ctx.high.positions[used]
        # per column: a reduction along axis 0 of an (n, 3) array runs several times slower
        return {"lo": [float(points[:, j].min()) for j in range(3)], "hi": [float(points[:, j].max()) for j in range(3)]}

    @staticmethod
    def to_file(image: np.ndarray, scale: dict) -> np.ndarray:
        lo, hi = np.asarray(scale["lo"]), np.asarray(scale["hi"])
        extent = np.where(hi > lo, hi - lo, 1.0)
        return np.clip((image - lo) / extent, 0.0, 1.0)
