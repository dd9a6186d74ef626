"""Padding: charts continued past their borders, then grown by dilation (every map alike)."""

from __future__ import annotations

import numpy as np

from .._errors import OptionError
from .._validate import count as _count

__all__ = ["dilate", "DEFAULT_PADDING"]

# 16 texels: at mip level 3 one texel spans 8 base texels, and bilinear filtering there reads the
# level-3 texel next to the one that holds the chart border, which reaches up to 2 * 8 texels out.
DEFAULT_PADDING = 16

EXTEND_RINGS = 2  # texels outside each chart baked from its triangles' planes, before plain dilation
_EXTRAPOLATE = 1.0  # ... where no barycentric falls below -1 (the texel is not far from the triangle)


def dilate(image, mask, *, padding: int = DEFAULT_PADDING) -> tuple[np.ndarray, np.ndarray]:
    """Grow the texels under ``mask`` outward by ``padding`` rings of texels.

    Each ring fills the empty texels touching the filled ones (8-neighbourhood) with the weighted mean of
    their filled neighbours (orthogonal weight 1, diagonal 1/2), so every chart is extended by about
    ``padding`` texels and bilinear or mip-mapped lookups near its border read baked data. Where two
    charts grow into each other, each texel takes its value from whichever is closer (in rings).

    Parameters
    ----------
    image : (h, w, c) float
    mask : (h, w) bool
        Texels holding data.
    padding : int
        Rings to grow, in texels (>= 0).

    Returns
    -------
    image : (h, w, c) float32
        A new image; texels outside the grown region keep their input values.
    filled : (h, w) bool
        Texels holding data after dilation.

    Examples
    --------
    >>> import numpy as np
    >>> from tangentkit.bake import dilate
    >>> image = np.zeros((1, 5, 1), np.float32); image[0, 2] = 1.0
    >>> mask = np.zeros((1, 5), bool); mask[0, 2] = True
    >>> grown, filled = dilate(image, mask, padding=1)
    >>> grown[0, :, 0].tolist(), filled[0].tolist()
    ([0.0, 1.0, 1.0, 1.0, 0.0], [False, True, True, True, False])
    """
    image = np.array(image, dtype=np.float32)
    if image.ndim == 2:
        image = image[:, :, None]
    mask = np.asarray(mask, dtype=bool)
    if image.ndim != 3 or mask.shape != image.shape[:2]:
        raise OptionError(f"image (h, w, c) and mask (h, w) must match, got {image.shape} and {mask.shape}")
    padding = _count("padding", padding, minimum=0)
    return image, dilate_in_place(image, mask, padding)


def dilate_in_place(image: np.ndarray, mask: np.ndarray, padding: int) -> np.ndarray:
    """:func:`dilate` on a C-contiguous (h, w, c) float32 image, in place; returns the filled texels."""
    rings = Rings.of(mask, padding)
    rings.apply(image)
    return rings.filled


class Rings:
    """The rings of one dilation, found once and applied to any number of images (the bake's maps share
    their masks, so they share the rings)."""

    def __init__(self, filled: np.ndarray, level=None, order=None) -> None:
        self.filled, self._level, self._order = filled, level, order

    @classmethod
    def of(cls, mask: np.ndarray, padding: int) -> "Rings":
        if padding == 0 or not mask.any():
            return cls(mask.copy())
        from ._kernels import ring_levels

        level, order = ring_levels(np.ascontiguousarray(mask), int(padding))
        return cls(level >= 0, level, order)

    def apply(self, image: np.ndarray) -> None:
        """Dilate a C-contiguous (h, w, c) float32 image in place."""
        if not image.flags.c_contiguous:  # reshape would copy, and the dilation be lost
            raise ValueError("Rings.apply needs a C-contiguous image")
        self.apply_flat(image.reshape(-1), np.array([[0, image.shape[2]]], dtype=np.int64))

    def apply_flat(self, images: np.ndarray, spans: np.ndarray, *, units=(), threads: int = 1) -> None:
        """Dilate, in place, the (h * w, c) float32 images held in the flat array ``images``, ``spans`` (M, 2)
        int64 the offset and channels of each, in one sweep over the rings (:func:`ring_levels`' order); then
        make the grown texels of the unit maps (``units``: offsets of 3-channel ``(v + 1) / 2`` images) unit
        again. With ``threads``, the images are shared out between them (each image's dilation is independent
        of the others'; one image is one thread's), each thread taking about as many channels."""
        if self._level is None or not self._order.size or not spans.shape[0]:
            return
        from ._kernels import dilate_texels, unit_texels

        spans = np.asarray(spans, dtype=np.int64).reshape(-1, 2)
        units = set(int(u) for u in np.asarray(units, dtype=np.int64).reshape(-1))
        pieces = max(1, min(int(threads), spans.shape[0], self._order.size // _TEXELS_PER_THREAD))
        groups = [[] for _ in range(pieces)]
        for m in sorted(range(spans.shape[0]), key=lambda m: -int(spans[m, 1])):  # the most channels first, to the least loaded
            min(groups, key=lambda g: sum(int(spans[k, 1]) for k in g)).append(m)

        def fill(group):
            own = np.ascontiguousarray(spans[sorted(group)])
            dilate_texels(images, own, self._level, self._order)
            mine = np.array([u for u in own[:, 0].tolist() if u in units], dtype=np.int64)
            if mine.size:  # after the last ring: a unit map's texels read their unnormalized neighbours
                unit_texels(images, self._order, mine)

        if pieces == 1:
            fill(groups[0])
            return
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(pieces - 1) as pool:  # the caller takes the first group
            others = [pool.submit(fill, group) for group in groups[1:]]
            fill(groups[0])
            for other in others:
                other.result()


_TEXELS_PER_THREAD = 16384  # padding texels below which one thread pads them all (a hand-over costs more)


def _unclamped_barycentrics(uvs, faces, triangles, texels, height, width):
    """Barycentrics (not clamped to the triangle) of texel centres in their triangles' UV planes, and validity."""
    from .._validate import read_only
    from ._kernels import plane_weights

    weights = np.empty((len(texels), 3))
    good = np.empty(len(texels), dtype=bool)
    plane_weights(
        read_only(uvs, np.float64), read_only(faces, np.int64), read_only(triangles, np.int64), read_only(texels, np.int64),
        height, width, _EXTRAPOLATE, weights, good,
    )
    return weights, good


def extend(raster, uvs, faces, rings):
    """Entries that continue each chart linearly past its border (see :func:`tangentkit.bake.bake`, Notes).

    Returns ``replaced`` (sorted indices of conservative raster entries) with ``replacement`` weights:
    their barycentrics unclamped at the texel centre where that is a moderate extrapolation; and extra
    ``(texels, triangles, barycentrics)`` for ``rings`` rings of texels outside the coverage, each in the
    plane of the triangle of a nearest covered texel.
    """
    from ._kernels import grow_labels

    height, width = raster.height, raster.width
    texels = np.asarray(raster.texels, dtype=np.int64)
    triangles = np.asarray(raster.triangles, dtype=np.int64)
    border = np.flatnonzero(raster.conservative)
    weights, good = _unclamped_barycentrics(uvs, faces, triangles[border], texels[border], height, width)
    replaced, replacement = border[good], weights[good]
    if rings == 0:
        empty = np.zeros(0, dtype=np.int64)
        return replaced, replacement, empty, empty, np.zeros((0, 3))
    labels = np.full(height * width, -1, dtype=np.int32)
    labels[texels] = triangles  # any entry's triangle will do
    extra = np.sort(grow_labels(labels.reshape(height, width), int(rings))).astype(np.int64)
    extra_triangles = labels[extra].astype(np.int64)
    weights, good = _unclamped_barycentrics(uvs, faces, extra_triangles, extra, height, width)
    return replaced, replacement, extra[good], extra_triangles[good], np.ascontiguousarray(weights[good])
