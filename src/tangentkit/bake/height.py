"""The ``height`` map: signed distance from the low surface to the high surface along the ray.

Positive outward (towards ``front``), in mesh units, the mean over a texel's hits; 0 where the rays
missed (flagged in the miss mask). EXR keeps the units; an 8/16-bit file stores
``(height / H + 1) / 2`` with ``H`` the largest ``|height|`` of the map (:attr:`BakedMaps.scales`).
"""

from __future__ import annotations

import numpy as np

from .driver import Chunk


class HeightMap:
    """See the module notes."""

    name = "height"
    channels = 1
    unit = False
    background = (0.0,)

    def __init__(self, ctx) -> None:
        self.ctx = ctx

    def values(self, chunk: Chunk, out: np.ndarray) -> int:
        hits = chunk.hits
        np.copyto(out[0], hits.offsets)
        out[0, ~hits.found] = 0.0
        return 0

    @staticmethod
    def file_scale(image: np.ndarray, padded: np.ndarray) -> dict:
        largest = float(np.max(np.abs(image[..., 0]), where=padded, initial=0.0))  # no gather of the texels
        return {"H": largest if largest > 0 else 1.0}

    @staticmethod
    def to_file(image: np.ndarray, scale: dict) -> np.ndarray:
        return np.clip((image / scale["H"] + 1.0) / 2.0, 0.0, 1.0)
