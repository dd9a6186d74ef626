"""The bake driver: rasterize once, cast once, hand every requested map its hits, pad once per map.

Steps, each a function of what it needs:

1. :func:`layout`: the low mesh's texel samples (:func:`tangentkit.rasterize_uv`), the chart border
   entries re-aimed at their texel centres and two extension rings outside each chart
   (:func:`tangentkit.bake.padding.extend`), cut into work items that never split a texel.
2. :func:`run`: on several threads, each item's samples are cast (a *source*: the ray model of
   :mod:`tangentkit.bake.rays`, or a procedural surface), and every map turns the hits into per-sample
   values which :func:`tangentkit.bake._kernels.scatter` averages per texel.
3. :func:`finish`: masks (coverage, misses, padding) shared by every map, and each map's image grown
   by the same dilation.
"""

from __future__ import annotations

import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from .padding import EXTEND_RINGS, Rings, extend
from .rays import SampleHits

CHUNK = 1 << 16  # samples per work item: one embreex call, and small enough arrays to stay in cache


@dataclass(frozen=True, eq=False)
class Layout:
    """The texel samples of a low mesh's UV layout, and the work items over them."""

    height: int
    width: int
    texels: np.ndarray  # (k,) int64 flat texel of each raster sample, sorted
    triangles: np.ndarray  # (k,) int64
    barycentrics: np.ndarray  # (k, 3) float64, the rasterizer's (clamped into the triangle)
    replaced: np.ndarray  # sorted indices of the border entries re-aimed at their texel centre
    replacement: np.ndarray  # (r, 3) float64, their barycentrics there
    extra_texels: np.ndarray  # extension rings outside the charts
    extra_triangles: np.ndarray
    extra_barycentrics: np.ndarray
    covered: np.ndarray  # (h * w,) bool
    overlaps: int
    items: list  # (extension, begin, end)

    @property
    def samples(self) -> int:
        return int(self.texels.size + self.extra_texels.size)


def _chunks(texels: np.ndarray, size: int) -> list[tuple[int, int]]:
    """(begin, end) ranges of about ``size`` entries that never split one texel's entries (texels sorted)."""
    k = texels.shape[0]
    if k == 0:
        return []
    starts = np.searchsorted(texels, texels[np.arange(0, k, size)], side="left")
    bounds = np.unique(np.append(starts, k))
    return [(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:])]


def layout(uvs: np.ndarray, faces: np.ndarray, height: int, width: int, *, samples: int, padding: int) -> Layout:
    """Step 1: rasterize the UV layout and add the chart extension entries (none when ``padding`` is 0)."""
    from ..raster import rasterize_uv

    raster = rasterize_uv(uvs, faces, height, width, samples=samples)
    replaced, replacement, extra_texels, extra_triangles, extra_barycentrics = extend(raster, uvs, faces, min(EXTEND_RINGS, padding))
    texels = np.ascontiguousarray(raster.texels, dtype=np.int64)
    barycentrics = np.ascontiguousarray(raster.barycentrics, dtype=np.float64)
    items = [(False, a, b) for a, b in _chunks(texels, CHUNK)]
    items += [(True, a, min(a + CHUNK, extra_texels.size)) for a in range(0, extra_texels.size, CHUNK)]
    return Layout(
        height, width, texels, np.ascontiguousarray(raster.triangles, dtype=np.int64), barycentrics, replaced, replacement,
        extra_texels, extra_triangles, extra_barycentrics, np.asarray(raster.counts) > 0, int(raster.overlaps), items,
    )


@dataclass(frozen=True, eq=False)
class Chunk:
    """One work item's samples and their hits, as every map sees them.

    ``triangles`` and ``weights`` locate each sample on the low surface (the weights the ray started
    from); ``hits`` is the ray model's answer.
    """

    triangles: np.ndarray
    weights: np.ndarray
    hits: SampleHits
    cache: dict = field(default_factory=dict)  # what two maps share (the AO rays of ao and bent)


def _merge(first: SampleHits, again: SampleHits, rows: np.ndarray) -> SampleHits:
    """``first`` with the rows ``rows`` replaced by ``again``'s."""
    fields = {}
    for name in ("found", "triangles", "barycentrics", "normals", "offsets", "directions"):
        value = getattr(first, name).copy()
        value[rows] = getattr(again, name)
        fields[name] = value
    return SampleHits(**fields, fallbacks=first.fallbacks + again.fallbacks)


def _cast_item(item, lay: Layout, source):
    """The texels and Chunk of one work item; border entries whose re-aimed ray missed are cast again
    from the rasterizer's closest point in the triangle."""
    extension, begin, end = item
    if extension:
        triangles, weights = lay.extra_triangles[begin:end], lay.extra_barycentrics[begin:end]
        return lay.extra_texels[begin:end], Chunk(triangles, weights, source(triangles, weights))
    triangles, weights = lay.triangles[begin:end], lay.barycentrics[begin:end]
    first, last = np.searchsorted(lay.replaced, [begin, end])
    local = lay.replaced[first:last] - begin
    if local.size:  # a copy only for the chunks that have border entries
        weights = weights.copy()
        weights[local] = lay.replacement[first:last]
    hits = source(triangles, weights)
    retry = local[~hits.found[local]]
    if retry.size:
        closest = lay.barycentrics[begin:end][retry]
        hits = _merge(hits, source(np.ascontiguousarray(triangles[retry]), np.ascontiguousarray(closest)), retry)
        weights[retry] = closest  # (a copy already: retried entries are border entries)
    return lay.texels[begin:end], Chunk(triangles, weights, hits)


@dataclass
class Accumulated:
    """What :func:`run` gathered: per map a flat (h * w, c) float32 image, hits per texel, distances."""

    images: dict
    hits: np.ndarray
    distances: np.ndarray
    fallbacks: int
    singular: int
    cast: float
    maps: float


def run(lay: Layout, source, maps: list, *, threads: int, progress: bool, label: str = "baking") -> Accumulated:
    """Step 2: cast every work item and scatter each map's values, on ``threads`` threads.

    ``source(triangles, weights) -> SampleHits``; each map has ``name``, ``channels``, ``unit``,
    ``background`` and ``values(chunk) -> ((k, channels) float64, singular count)``.
    """
    from .._progress import progress as progress_bar
    from ._kernels import scatter

    n_texels = lay.height * lay.width
    images = {}
    for m in maps:
        image = np.empty((n_texels, m.channels), dtype=np.float32)
        image[:] = m.background
        images[m.name] = image
    hits_per_texel = np.zeros(n_texels, dtype=np.int32)
    distances = np.full((n_texels, 1), np.nan, dtype=np.float32)
    stats = []  # (fallbacks, singular, cast seconds, map seconds) per item; list.append is atomic

    def work(item) -> int:
        extension, begin, end = item
        t0 = time.perf_counter()
        texels, chunk = _cast_item(item, lay, source)
        t1 = time.perf_counter()
        singular = 0
        hit = chunk.hits.found
        for m in maps:
            values, bad = m.values(chunk)
            singular += bad
            scatter(texels, np.ascontiguousarray(values, dtype=np.float64), hit, extension, m.unit, images[m.name], hits_per_texel)
        if not extension:
            scatter(texels, np.where(hit, chunk.hits.offsets, np.nan)[:, None], hit, True, False, distances, hits_per_texel)
        stats.append((chunk.hits.fallbacks, singular, t1 - t0, time.perf_counter() - t1))
        return end - begin

    with progress_bar(lay.samples, label, enabled=progress, unit="ray") as bar:
        if threads == 1 or len(lay.items) <= 1:
            for item in lay.items:
                bar.update(work(item))
        else:
            with ThreadPoolExecutor(threads) as pool:
                for done in pool.map(work, lay.items):
                    bar.update(done)
    return Accumulated(
        images, hits_per_texel, distances.reshape(-1),
        int(sum(s[0] for s in stats)), int(sum(s[1] for s in stats)), float(sum(s[2] for s in stats)), float(sum(s[3] for s in stats)),
    )


@dataclass(frozen=True, eq=False)
class Finished:
    images: dict  # name -> (h, w, c) float32, padded
    mask: np.ndarray
    miss_mask: np.ndarray
    padded: np.ndarray
    distances: np.ndarray


def finish(lay: Layout, acc: Accumulated, maps: list, *, padding: int) -> Finished:
    """Step 3: the shared masks, and every map grown by the same dilation."""
    h, w = lay.height, lay.width
    covered = lay.covered
    missed = covered & (acc.hits == 0)
    baked = (covered | (acc.hits > 0)).reshape(h, w)
    images = {}
    # every texel within `padding` rings of a covered one gets data: the extension rings, then dilation
    # (the rings found once, every map grown along them)
    rings = Rings.of(baked, padding - min(EXTEND_RINGS, padding))
    padded = rings.filled
    grown = padded & ~baked
    for m in maps:
        image = acc.images[m.name].reshape(h, w, m.channels)
        rings.apply(image)
        if m.unit and grown.any():  # means of unit vectors are shorter than 1: make the padding unit again
            vectors = 2.0 * image[grown].astype(np.float64) - 1.0
            length = np.linalg.norm(vectors, axis=1, keepdims=True)
            image[grown] = (vectors / np.where(length > 0, length, 1.0) + 1.0) / 2.0
        images[m.name] = image
    distances = np.where(covered & (acc.hits > 0), acc.distances, np.nan).astype(np.float32)
    return Finished(images, covered.reshape(h, w), missed.reshape(h, w), padded, distances.reshape(h, w))
