"""A picture of a UV layout: every chart filled in its own flat colour, with the wire of the triangles."""

from __future__ import annotations

import numpy as np

from . import _layout_kernels as kernels

__all__ = ["layout_image", "LARGEST_LAYOUT"]

LARGEST_LAYOUT = 4096  # pixels per side at most (a float picture of 4096^2 is 200 MB)
_BACKGROUND = (0.08, 0.08, 0.08)
_WIRE = (0.0, 0.0, 0.0)


def layout_image(uvs, faces, face_charts, size: int) -> np.ndarray:
    """The layout as a ``(size, size, 3)`` float32 picture, row 0 = v 1 (the README's image convention).

    Parameters
    ----------
    uvs : (n, 2) float64
    faces : (m, 3) int64
    face_charts : (m,) int64
        Chart of every face; faces of chart -1 (degenerate) are not drawn.
    size : int
        Pixels per side.

    Notes
    -----
    Chart ``c`` gets the hue ``c * 0.618...`` (the golden ratio's fraction: neighbouring numbers far apart
    on the colour wheel) at fixed saturation and value, so the same layout always gives the same picture.
    """
    image = np.empty((size, size, 3), dtype=np.float32)
    image[:] = _BACKGROUND
    keep = np.asarray(face_charts) >= 0
    faces = np.ascontiguousarray(np.asarray(faces, dtype=np.int64)[keep])
    uvs = np.ascontiguousarray(uvs, dtype=np.float64)
    colours = np.ascontiguousarray(_colours(np.asarray(face_charts)[keep]))
    kernels.fill_triangles(uvs, faces, colours, image)
    kernels.draw_edges(uvs, faces, np.array(_WIRE, dtype=np.float32), image)
    return image


def _colours(charts) -> np.ndarray:
    """RGB (k, 3) float32 of every chart number: golden-ratio hues, saturation 0.55, value 0.9."""
    hue = np.mod(charts * 0.6180339887498949, 1.0)
    saturation, value = 0.55, 0.9
    sector = np.floor(hue * 6.0)
    fraction = hue * 6.0 - sector
    p = value * (1 - saturation)
    q = value * (1 - saturation * fraction)
    t = value * (1 - saturation * (1 - fraction))
    v = np.full_like(hue, value)
    table = np.stack([np.stack(c, 1) for c in ((v, t, p + 0 * v), (q, v, p + 0 * v), (p + 0 * v, v, t), (p + 0 * v, q, v), (t, p + 0 * v, v), (v, p + 0 * v, q))], 0)
    return table[sector.astype(np.int64) % 6, np.arange(len(hue))].astype(np.float32)
