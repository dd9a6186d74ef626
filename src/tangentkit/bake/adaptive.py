"""Adaptive supersampling: spend samples only on the texels where the high mesh has detail finer than a texel.

Two passes over one Embree scene:

1. the normal map at one sample per texel (the texel centres);
2. :func:`detail_texels` flags the covered texels whose neighbours disagree the way aliased detail
   does (the normal bends away from its neighbours' mean by more than a degree and by more than half
   the slope around it), grown by one texel; then every requested map is baked with
   ``samples x samples`` on those texels and one sample elsewhere (per-texel counts of
   :func:`tangentkit.rasterize_uv`).

The texel-centre rays of the first pass are cast again in the second (a texel's one sample is the same
ray in both), so the saving over uniform supersampling is ``1 - (2 + f (s^2 - 1)) / s^2`` of the rays
for a flagged fraction ``f``: about half at ``s = 4`` and ``f = 0.4``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .._errors import OptionError
from .._validate import count as _count

__all__ = ["AdaptiveBake", "bake_adaptive", "detail_texels", "DETAIL_DEGREES", "DETAIL_RATIO"]

# a texel is supersampled where its normal bends away from the mean of its neighbours by more than
# DETAIL_DEGREES and by more than DETAIL_RATIO of the slope around it (see detail_texels)
DETAIL_DEGREES = 1.0
DETAIL_RATIO = 0.5


def detail_texels(image: np.ndarray, mask: np.ndarray, *, degrees: float = DETAIL_DEGREES, ratio: float = DETAIL_RATIO) -> np.ndarray:
    """(h, w) bool: covered texels of a normal map with detail finer than a texel, grown by one texel.

    Parameters
    ----------
    image : (h, w, 3) float
        A normal map as rgb ``(n + 1) / 2`` (tangent or object space), one sample per texel.
    mask : (h, w) bool
        Covered texels; only covered neighbours are compared.
    degrees : float
        Angle between a texel's normal and the normalized mean of its two neighbours along a row or a
        column (where both are covered), the *bend*, above which the texel can count as detail.
    ratio : float
        ... and the bend must exceed this fraction of the largest *slope* (half the angle between the two
        neighbours on an axis) in the texel's 3 x 3 neighbourhood.

    Notes
    -----
    A field the texel grid resolves bends little between neighbours compared with how much it turns: a
    wave of period ``P`` texels bends ``2 tan(pi / P)`` times its slope at most, under a half from about
    12 texels on, and bilinear filtering of centre samples reproduces it better than texel means would.
    Detail finer than a texel, sampled once per texel, aliases: neighbours disagree about as much as
    they differ, and the bend is as large as the slope. The second test tells the two apart; the first
    ignores bends too small to matter.
    """
    normals = 2.0 * np.asarray(image, dtype=np.float64)[..., :3] - 1.0
    length = np.linalg.norm(normals, axis=2, keepdims=True)
    normals = normals / np.where(length > 0, length, 1.0)
    mask = np.asarray(mask, dtype=bool)
    h, w = mask.shape
    padded = np.pad(normals, ((1, 1), (1, 1), (0, 0)))
    covered = np.pad(mask, 1)
    bend = np.zeros((h, w))  # second difference: the normal against the mean of its two neighbours on an axis
    slope = np.zeros((h, w))  # first difference: half the angle between those two neighbours
    for (r1, c1), (r2, c2) in (((-1, 0), (1, 0)), ((0, -1), (0, 1))):  # each axis: both neighbours covered, or no measure
        before = padded[1 + r1 : 1 + r1 + h, 1 + c1 : 1 + c1 + w]
        after = padded[1 + r2 : 1 + r2 + h, 1 + c2 : 1 + c2 + w]
        pair = mask & covered[1 + r1 : 1 + r1 + h, 1 + c1 : 1 + c1 + w] & covered[1 + r2 : 1 + r2 + h, 1 + c2 : 1 + c2 + w]
        mean = before + after
        mean = mean / np.maximum(np.linalg.norm(mean, axis=2, keepdims=True), 1e-300)
        bend = np.maximum(bend, np.where(pair, _degrees(mean, normals), 0.0))
        slope = np.maximum(slope, np.where(pair, _degrees(before, after) / 2.0, 0.0))
    detail = (bend > degrees) & (bend > ratio * _grow(slope, np.maximum))
    return _grow(detail, np.logical_or) & mask


def _degrees(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle in degrees between unit vectors (h, w, 3)."""
    return np.degrees(np.arccos(np.clip(np.einsum("ijk,ijk->ij", a, b), -1.0, 1.0)))


def _grow(values: np.ndarray, combine) -> np.ndarray:
    """``combine`` (max, or) of each texel's 3 x 3 neighbourhood."""
    h, w = values.shape
    ring = np.pad(values, 1)
    out = values.copy()
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            out = combine(out, ring[1 + dr : 1 + dr + h, 1 + dc : 1 + dc + w])
    return out


@dataclass(frozen=True, eq=False)
class AdaptiveBake:
    """What :func:`bake_adaptive` produces.

    Attributes
    ----------
    result : BakedMaps
        The maps of the second pass; its ``timings`` cover both passes (``total``), with
        ``first_pass`` and ``build`` (the Embree scene, built once) among them, and ``rays`` counts both passes.
    texel_samples : (h, w) int32
        Samples per axis each texel got in the second pass.
    samples : int
        The count of the detail texels.
    """

    result: object
    texel_samples: np.ndarray
    samples: int

    @property
    def detail_fraction(self) -> float:
        """Fraction of the covered texels that were supersampled."""
        covered = self.result.mask
        return float((self.texel_samples[covered] > 1).mean()) if covered.any() else 0.0

    def summary(self) -> str:
        return f"{self.result.summary()}; --auto: {100 * self.detail_fraction:.1f}% of texels at {self.samples}x{self.samples} samples"


def bake_adaptive(high, low, *, maps=("normal",), size, samples: int = 4, degrees: float = DETAIL_DEGREES, caster=None,
                  threads: int | None = None, progress: bool = False, **options) -> AdaptiveBake:
    """Bake with ``samples x samples`` per texel only where the first, one-sample pass shows sub-texel detail.

    Parameters
    ----------
    high, low, maps, size, caster, threads, progress, options
        As in :func:`tangentkit.bake` (``options``: front, rear, cage, space, y, padding, tangents, rays, ...).
    samples : int
        Samples per axis of the detail texels (2 or more to make a difference).
    degrees : float
        Threshold of :func:`detail_texels`.

    Returns
    -------
    AdaptiveBake

    Examples
    --------
    >>> import tangentkit as tk
    >>> square = tk.plane(segments=1, rings=1)
    >>> baked = bake_adaptive(square, square, size=8, samples=4)  # flat: no detail, nothing supersampled
    >>> baked.detail_fraction, baked.result.rays > 0
    (0.0, True)
    """
    from dataclasses import replace

    from ..raycast import RayCaster
    from .api import bake

    samples = _count("samples", samples)
    try:
        degrees = float(degrees)
    except (TypeError, ValueError):
        raise OptionError(f"degrees must be a number >= 0, got {degrees!r}") from None
    if not degrees >= 0.0:
        raise OptionError(f"degrees must be a number >= 0, got {degrees!r}")
    start = time.perf_counter()
    build = 0.0
    if caster is None:
        caster = RayCaster(high, threads=threads)
        build = time.perf_counter() - start
    first_options = {k: v for k, v in options.items() if k in ("front", "rear", "cage", "space", "y", "padding", "tangents")}
    first_options["padding"] = 0  # the detail measure reads covered texels only
    first = bake(high, low, maps=("normal",), size=size, samples=1, caster=caster, threads=threads, progress=progress, **first_options)
    detail = detail_texels(first.maps["normal"], first.mask, degrees=degrees)
    per_texel = np.where(detail, samples, 1).astype(np.int32)
    options = {**options, "front": first.front, "rear": first.rear}
    if first.tangents is not None and options.get("tangents") is None:
        options["tangents"] = first.tangents
    second = bake(high, low, maps=maps, size=size, samples=per_texel, caster=caster, threads=threads, progress=progress, **options)
    timings = dict(second.timings)
    timings.update(first_pass=first.timings["total"], build=build, total=time.perf_counter() - start)
    return AdaptiveBake(replace(second, timings=timings, rays=first.rays + second.rays), per_texel, samples)
