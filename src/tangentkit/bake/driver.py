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

import threading
import time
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
    from .._executor import Threads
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
        for done in Threads(threads).map(work, lay.items):  # the executor's thread policy (tangentkit._executor)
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


# Tiles: one map cut into rectangles of texels, each a task of its own (a Dask task, say) that rasterizes its
# own texels, casts them and returns only their values; the driver stitches the tiles into the whole map.
# A tile's texels have the entries they have in the whole map's raster (the rasterizer's window keeps the
# map's coordinates), and its chart extension rings are grown in its window widened by EXTEND_RINGS texels
# (what a ring texel's label reads is at most that far away), so each texel's samples, rays and means are
# the untiled bake's; the masks and the dilation are made once, by :func:`finish` on the stitched map.


def tile_bounds(height: int, width: int, tiles: tuple[int, int]) -> list[tuple[int, int, int, int]]:
    """(row0, row1, col0, col1) of a ``tiles`` = (rows, columns) grid over an (h, w) image, in raster order."""
    rows = np.linspace(0, height, tiles[0] + 1).round().astype(int)
    cols = np.linspace(0, width, tiles[1] + 1).round().astype(int)
    return [(int(rows[i]), int(rows[i + 1]), int(cols[j]), int(cols[j + 1])) for i in range(tiles[0]) for j in range(tiles[1])]


@dataclass(frozen=True, eq=False)
class Stitched:
    """What :func:`finish` and the bake's warnings read of a tiled bake's layout (the tiles' own layouts stay
    in the tasks that made them): coverage, overlapping samples and samples cast, summed over the tiles."""

    height: int
    width: int
    covered: np.ndarray  # (h * w,) bool
    overlaps: int
    samples: int


class TileWork:
    """What every tile of one bake shares, picklable and sent to each worker once: the low mesh's UVs and faces
    and the map's raster options (``size`` (h, w), ``samples`` per axis (None: per texel, given with each tile)
    and ``rings`` of chart extension), the ``source`` of hits (the ray model, caster and high surface, or the
    bake groups' rays; a caster's copy on a worker builds its Embree scene once, at its first ray), the maps'
    context and their classes. Pickled arrays keep their read-only flag, so a worker's kernels see the types
    the caller's saw.

    ``threads``: threads per tile; None takes the threads of the process the tile runs in."""

    def __init__(self, source, ctx, classes, *, uvs, faces, size, samples, rings, threads=None, instances=None):
        self.source, self.ctx, self.classes, self.threads = source, ctx, classes, threads
        self.uvs, self.faces, self.size, self.samples, self.rings = uvs, faces, size, samples, rings
        self._instances = instances  # the maps made from ctx (made again, once, in the process of a copy)
        self._lock = threading.Lock()

    def instances(self) -> list:
        with self._lock:
            if self._instances is None:
                self._instances = [c(self.ctx) for c in self.classes]
            return self._instances

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        del state["_instances"], state["_lock"]
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._instances, self._lock = None, threading.Lock()


def _window(bounds, halo: int, size) -> tuple[int, int, int, int]:
    r0, r1, c0, c1 = bounds
    return max(r0 - halo, 0), min(r1 + halo, size[0]), max(c0 - halo, 0), min(c1 + halo, size[1])


def tile_layout(bounds, work: TileWork, samples=None) -> Layout:
    """The :class:`Layout` of one tile's texels, flat within the tile: :func:`layout`'s entries of those texels,
    in its order, from a raster of the tile widened by ``work.rings`` texels. ``samples``: per-texel counts
    of that widened window when ``work.samples`` is None."""
    from ..raster import rasterize_uv
    from ._kernels import grow_labels
    from .padding import _unclamped_barycentrics

    (height, width), rings = work.size, work.rings
    r0, r1, c0, c1 = bounds
    wr0, wr1, wc0, wc1 = window = _window(bounds, rings, work.size)
    ww = wc1 - wc0
    raster = rasterize_uv(work.uvs, work.faces, height, width, samples=work.samples if samples is None else samples, window=window)
    texels = np.asarray(raster.texels, dtype=np.int64)
    triangles = np.asarray(raster.triangles, dtype=np.int64)
    rows, cols = texels // ww + wr0, texels % ww + wc0

    def mine(r, c):
        return (r >= r0) & (r < r1) & (c >= c0) & (c < c1)

    def local(r, c):
        return (r - r0) * (c1 - c0) + (c - c0)

    keep = np.flatnonzero(mine(rows, cols))  # ascending: the tile's texels in raster order
    # border entries re-aimed at their texel centre, as padding.extend does, in the map's texel coordinates
    border = np.flatnonzero(raster.conservative[keep])
    weights, good = _unclamped_barycentrics(work.uvs, work.faces, triangles[keep[border]], (rows * width + cols)[keep[border]], height, width)
    extra_texels = np.zeros(0, dtype=np.int64)
    extra_triangles, extra_barycentrics = extra_texels, np.zeros((0, 3))
    if rings:
        labels = np.full((wr1 - wr0) * ww, -1, dtype=np.int32)
        labels[texels] = triangles  # any entry's triangle will do (the same one padding.extend takes)
        extra = np.sort(grow_labels(labels.reshape(wr1 - wr0, ww), int(rings))).astype(np.int64)
        extra_rows, extra_cols = extra // ww + wr0, extra % ww + wc0
        inside = mine(extra_rows, extra_cols)
        extra, extra_rows, extra_cols = extra[inside], extra_rows[inside], extra_cols[inside]
        extra_triangles = labels[extra].astype(np.int64)
        extension, ok = _unclamped_barycentrics(work.uvs, work.faces, extra_triangles, extra_rows * width + extra_cols, height, width)
        extra_texels, extra_triangles = local(extra_rows[ok], extra_cols[ok]), extra_triangles[ok]
        extra_barycentrics = np.ascontiguousarray(extension[ok])
    texels = local(rows[keep], cols[keep])
    items = [(False, a, b) for a, b in _chunks(texels, CHUNK)]
    items += [(True, a, min(a + CHUNK, extra_texels.size)) for a in range(0, extra_texels.size, CHUNK)]
    counts = np.asarray(raster.counts).reshape(wr1 - wr0, ww)[r0 - wr0:r1 - wr0, c0 - wc0:c1 - wc0]
    return Layout(
        r1 - r0, c1 - c0, texels, triangles[keep], np.ascontiguousarray(raster.barycentrics[keep], dtype=np.float64),
        border[good], weights[good], extra_texels, extra_triangles, extra_barycentrics, counts.reshape(-1) > 0,
        _tile_overlaps(raster.overlaps, bounds, window, work, samples), items,
    )


def _tile_overlaps(overlaps: int, bounds, window, work: TileWork, samples) -> int:
    """The overlapping samples of the tile alone: those of its widened window less those of the strips around it
    (rasterized again only when the window has any)."""
    from ..raster import rasterize_uv

    if overlaps == 0 or bounds == window:
        return int(overlaps)
    (r0, r1, c0, c1), (wr0, wr1, wc0, wc1) = bounds, window
    for strip in ((wr0, r0, wc0, wc1), (r1, wr1, wc0, wc1), (r0, r1, wc0, c0), (r0, r1, c1, wc1)):
        if strip[0] < strip[1] and strip[2] < strip[3]:
            per_texel = None if samples is None else samples[strip[0] - wr0:strip[1] - wr0, strip[2] - wc0:strip[3] - wc0]
            overlaps -= rasterize_uv(work.uvs, work.faces, *work.size, samples=work.samples if per_texel is None else per_texel, window=strip).overlaps
    return int(overlaps)


def bake_tile(tile, *, work: TileWork):
    """One tile, from its raster to its values: ``tile`` is (bounds, per-texel samples of its widened window or
    None); returns (bounds, Accumulated, covered, overlaps, samples) of the tile's texels alone."""
    from .._executor import local, task_slot

    bounds, samples = tile
    with task_slot():  # one tile at a time uses this process's threads
        lay = tile_layout(bounds, work, samples)
        threads = work.threads or local().threads
        acc = run(lay, work.source, work.instances(), threads=threads, progress=False)
    return bounds, acc, lay.covered, lay.overlaps, lay.samples


def run_tiled(work: TileWork, tiles: tuple[int, int], pool, *, samples=None, progress: bool, label: str = "baking") -> tuple[Accumulated, Stitched]:
    """Steps 1 and 2 by tiles: each tile of the ``tiles`` grid rasterized and cast by :func:`bake_tile` through the
    executor ``pool``, the partial results stitched into the Accumulated of the whole map. ``samples``: the
    (h, w) per-texel counts when ``work.samples`` is None (each tile is sent its own window of them)."""
    from .._progress import progress as progress_bar

    height, width = work.size
    maps = work.instances()
    images = {}
    for m in maps:
        image = np.empty((height, width, m.channels), dtype=np.float32)
        image[:] = m.background
        images[m.name] = image
    hits = np.zeros((height, width), dtype=np.int32)
    distances = np.full((height, width), np.nan, dtype=np.float32)
    covered = np.zeros((height, width), dtype=bool)
    bounds = tile_bounds(height, width, tiles)
    parts = []
    for b in bounds:
        r0, r1, c0, c1 = _window(b, work.rings, work.size)
        parts.append((b, None if samples is None else np.ascontiguousarray(samples[r0:r1, c0:c1])))
    totals = [0, 0, 0.0, 0.0, 0, 0]
    if pool.kind == "threads":  # tiles one after the other, each on all of the pool's threads
        from .._executor import Threads

        pool = Threads(1)
        work.threads = work.threads or 1
    with progress_bar(height * width, label, enabled=progress, unit="texel") as bar:
        for (r0, r1, c0, c1), acc, mask, overlaps, count in pool.map(bake_tile, parts, work=work):
            for m in maps:
                images[m.name][r0:r1, c0:c1] = acc.images[m.name].reshape(r1 - r0, c1 - c0, m.channels)
            hits[r0:r1, c0:c1] = acc.hits.reshape(r1 - r0, c1 - c0)
            distances[r0:r1, c0:c1] = acc.distances.reshape(r1 - r0, c1 - c0)
            covered[r0:r1, c0:c1] = mask.reshape(r1 - r0, c1 - c0)
            for i, value in enumerate((acc.fallbacks, acc.singular, acc.cast, acc.maps, overlaps, count)):
                totals[i] += value
            bar.update((r1 - r0) * (c1 - c0))
    acc = Accumulated(
        {name: image.reshape(height * width, -1) for name, image in images.items()}, hits.reshape(-1), distances.reshape(-1),
        int(totals[0]), int(totals[1]), float(totals[2]), float(totals[3]),
    )
    return acc, Stitched(height, width, covered.reshape(-1), int(totals[4]), int(totals[5]))
