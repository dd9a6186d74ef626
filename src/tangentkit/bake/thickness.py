"""The ``thickness`` map: mean distance through the high mesh from each hit inward, mesh units.

``rays`` rays per sample, cosine-weighted about the opposite of the high normal within a cone of
half-angle ``cone`` degrees (default 90, the hemisphere); the mean length to the first surface they
meet (rays that leave an open mesh do not count; 0 where none met it, and where the ray missed:
flagged in the miss mask). A sphere of radius ``r`` gives ``2 r`` along ``-n`` and
``2 r * 2 (1 - cos^3 a) / (3 sin^2 a)`` over a cone of half-angle ``a``; a slab of width ``w``,
``2 w / (1 + cos a)``. An 8/16-bit file stores ``thickness / T``, ``T`` the map's largest value.
"""

from __future__ import annotations

import numpy as np

from .hemisphere import thickness


class ThicknessMap:
    """See the module notes."""

    name = "thickness"
    channels = 1
    unit = False
    background = (0.0,)

    def __init__(self, ctx) -> None:
        self.ctx = ctx

    def values(self, chunk, out: np.ndarray) -> int:
        rows, distance = thickness(self.ctx, chunk)
        out[0] = 0.0
        out[0, rows] = distance
        return 0

    @staticmethod
    def file_scale(image: np.ndarray, padded: np.ndarray) -> dict:
        largest = float(np.max(image[..., 0], where=padded, initial=0.0))  # no gather of the texels
        return {"T": largest if largest > 0 else 1.0}

    @staticmethod
    def to_file(image: np.ndarray, scale: dict) -> np.ndarray:
        return np.clip(image / scale["T"], 0.0, 1.0)
