"""The ``normal`` map: the high normal at each hit, in the low mesh's tangent frames or in object space.

Tangent space: ``rgb = (c + 1) / 2`` of the unit coefficients ``c`` of the high normal in the low
mesh's MikkTSpace frame at the sample (:func:`tangentkit.tangentspace.encode_at`, the exact inverse
of the renderer's decode); object space: ``rgb = (n + 1) / 2``. A texel's samples are averaged as unit
coefficients and renormalized. A missed sample holds the low mesh's own normal (flat
``(0.5, 0.5, 1)`` in tangent space).
"""

from __future__ import annotations

import numpy as np

from ._context import Context
from .driver import Chunk

FLAT = np.array([0.0, 0.0, 1.0])


def encode_directions(ctx: Context, chunk: Chunk, directions: np.ndarray, found: np.ndarray) -> tuple[np.ndarray, int]:
    """Object-space unit ``directions`` at the chunk's samples as the map stores them (before ``(v + 1) / 2``):
    tangent-space coefficients or the directions themselves; rows not ``found`` get the low normal.
    Returns the values and the number of found samples with a singular frame."""
    from . import _kernels

    if ctx.space == "tangent":
        from ..tangentspace import encode_at

        encoded, bad = encode_at(directions, ctx.tangents, ctx.corner_normals, chunk.triangles, chunk.weights, y=ctx.y, unit_normals=True)
        encoded[~found] = FLAT
        return encoded, int(np.count_nonzero(bad & found))
    encoded = np.array(directions, dtype=np.float64)
    if not found.all():
        missed = ~found
        low = _kernels.lerp(ctx.unit_low_normals, ctx.low_faces, np.ascontiguousarray(chunk.triangles[missed]), np.ascontiguousarray(chunk.weights[missed]))
        length = np.linalg.norm(low, axis=1, keepdims=True)
        encoded[missed] = np.where(length > 0, low / np.where(length > 0, length, 1.0), FLAT)
    return encoded, 0


class NormalMap:
    """See the module notes."""

    name = "normal"
    channels = 3
    unit = True
    background = (0.5, 0.5, 1.0)
    needs_tangents = True

    def __init__(self, ctx: Context) -> None:
        self.ctx = ctx

    def values(self, chunk: Chunk, out: np.ndarray) -> int:
        encoded, singular = encode_directions(self.ctx, chunk, chunk.hits.normals, chunk.hits.found)
        out[:] = encoded.T
        return singular
