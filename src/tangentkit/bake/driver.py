"""The bake driver: rasterize once, cast once, hand every requested map its hits, pad every map at once.

Steps, each a function of what it needs:

1. :func:`layout`: the low mesh's texel samples (:func:`tangentkit.rasterize_uv`), the chart border
   entries re-aimed at their texel centres and two extension rings outside each chart
   (:func:`tangentkit.bake.padding.extend`), cut into work items that never split a texel.
2. :func:`run`: on several threads, each item's samples are cast (a *source*: the ray model of
   :mod:`tangentkit.bake.rays`, or a procedural surface), and every map turns the hits into per-sample
   values which :func:`tangentkit.bake._kernels.scatter` averages per texel, for all maps in one pass
   (:class:`MapImages`: every map's image in one flat array).
3. :func:`finish`: masks (coverage, misses, padding) shared by every map, and every map's image grown
   by the same dilation, in one pass.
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


class MapImages:
    """Every map's flat (h * w, c) float32 image, and the distances, held one after the other in one flat
    array, so that one pass of :func:`tangentkit.bake._kernels.scatter` writes a chunk's texels into every
    map and one pass of :func:`tangentkit.bake._kernels.dilate_levels` pads every map (one per thread, each
    over a share of the maps, with several threads). Each image is a C-contiguous view of ``flat``
    (:meth:`image`; the bake's result holds these views); a pickled copy carries ``flat`` once."""

    def __init__(self, maps: list, n_texels: int) -> None:
        self.names = [m.name for m in maps]
        channels = [m.channels for m in maps] + [1]  # the distances last
        first = np.concatenate([[0], np.cumsum(channels)])
        self.rows = int(first[-1])  # rows of a chunk's planar values
        self.n_texels = n_texels
        modes = [1 if m.unit else 0 for m in maps] + [2]  # 2: the distances, the mean of the hits only
        # per image: first row of its values, channels, offset in flat, mode (see scatter)
        self.spans = np.array([[first[i], channels[i], first[i] * n_texels, modes[i]] for i in range(len(channels))], dtype=np.int64).reshape(-1, 4)
        # every texel written here, in order: a first write by the scatter's strided pattern into fresh pages
        # costs several times this fill (np.zeros leaves them untouched: 0.6-0.7 s against 0.35 s for the
        # scatter of 12 rows at 2048, the fill 0.05 s)
        self.flat = np.empty(self.rows * n_texels, dtype=np.float32)
        for m in maps:
            self.image(m.name)[:] = m.background
        self.distances[:] = np.nan

    def image(self, name: str) -> np.ndarray:
        """The (h * w, c) view of map ``name``."""
        i = self.names.index(name)
        return self._view(i)

    @property
    def distances(self) -> np.ndarray:
        """The (h * w,) view of the distances."""
        return self._view(len(self.names)).reshape(-1)

    def _view(self, i: int) -> np.ndarray:
        _, channels, offset, _ = self.spans[i].tolist()
        return self.flat[offset : offset + channels * self.n_texels].reshape(self.n_texels, channels)

    def scatter(self, texels: np.ndarray, chunk: "Chunk", maps: list, extension: bool, hits_per_texel: np.ndarray) -> int:
        """Every map's values of one chunk, stacked planar, written in one pass; returns the singular count.
        Extension chunks leave the distances alone (their texels are outside the coverage)."""
        from ._kernels import scatter

        rows = self.rows - 1 if extension else self.rows
        values = np.empty((rows, texels.shape[0]))
        singular = 0
        for m, (first, channels) in zip(maps, self.spans[:, :2].tolist()):
            value, bad = m.values(chunk)
            values[first : first + channels] = value.T  # planar: one contiguous row per channel
            singular += bad
        if not extension:
            values[rows - 1] = chunk.hits.offsets  # NaN at a miss, never read there (mode 2)
        scatter(texels, values, chunk.hits.found, extension, self.spans[: len(maps)] if extension else self.spans, self.flat, hits_per_texel)
        return singular


@dataclass
class Accumulated:
    """What :func:`run` gathered: every map's flat (h * w, c) float32 image and the distances (in
    ``store``), hits per texel."""

    store: MapImages
    hits: np.ndarray
    fallbacks: int
    singular: int
    cast: float
    maps: float
    threads: int = 1  # the bake's threads (the maps' padding is split over them)

    @property
    def images(self) -> dict:
        return {name: self.store.image(name) for name in self.store.names}

    @property
    def distances(self) -> np.ndarray:
        return self.store.distances


def run(lay: Layout, source, maps: list, *, threads: int, progress: bool, label: str = "baking") -> Accumulated:
    """Step 2: cast every work item and scatter every map's values, on ``threads`` threads.

    ``source(triangles, weights) -> SampleHits``; each map has ``name``, ``channels``, ``unit``,
    ``background`` and ``values(chunk) -> ((k, channels) float, singular count)``.
    """
    from .._executor import Threads
    from .._progress import progress as progress_bar

    store = MapImages(maps, lay.height * lay.width)
    hits_per_texel = np.zeros(lay.height * lay.width, dtype=np.int32)
    stats = []  # (fallbacks, singular, cast seconds, map seconds) per item; list.append is atomic

    def work(item) -> int:
        extension, begin, end = item
        t0 = time.perf_counter()
        texels, chunk = _cast_item(item, lay, source)
        t1 = time.perf_counter()
        singular = store.scatter(texels, chunk, maps, extension, hits_per_texel)
        stats.append((chunk.hits.fallbacks, singular, t1 - t0, time.perf_counter() - t1))
        return end - begin

    with progress_bar(lay.samples, label, enabled=progress, unit="ray") as bar:
        for done in Threads(threads).map(work, lay.items):  # the executor's thread policy (tangentkit._executor)
            bar.update(done)
    return Accumulated(
        store, hits_per_texel,
        int(sum(s[0] for s in stats)), int(sum(s[1] for s in stats)), float(sum(s[2] for s in stats)), float(sum(s[3] for s in stats)),
        threads,
    )


@dataclass(frozen=True, eq=False)
class Finished:
    images: dict  # name -> (h, w, c) float32, padded
    mask: np.ndarray
    miss_mask: np.ndarray
    padded: np.ndarray
    distances: np.ndarray


def _pad(rings: Rings, store: MapImages, threads: int) -> None:
    """Dilate every map of ``store`` along ``rings``: one pass over the rings for all of them, or with several
    maps and threads, one pass per thread over a share of the maps (channels are independent; the shares
    balanced by channels)."""
    from .._executor import Threads

    spans = store.spans[: len(store.names)][:, [2, 1]]  # every map's offset and channels, not the distances
    shares = [[] for _ in range(max(1, min(threads, spans.shape[0])))]
    load = [0] * len(shares)
    for i in sorted(range(spans.shape[0]), key=lambda i: -spans[i, 1]):
        least = load.index(min(load))
        shares[least].append(i)
        load[least] += int(spans[i, 1])
    list(Threads(len(shares)).map(lambda share: rings.apply_flat(store.flat, spans[sorted(share)]), shares))


def finish(lay: Layout, acc: Accumulated, maps: list, *, padding: int) -> Finished:
    """Step 3: the shared masks, and every map grown by the same dilation (one pass over all of them)."""
    h, w = lay.height, lay.width
    covered = lay.covered
    missed = covered & (acc.hits == 0)
    baked = (covered | (acc.hits > 0)).reshape(h, w)
    # every texel within `padding` rings of a covered one gets data: the extension rings, then dilation
    # (the rings found once, every map grown along them at once)
    rings = Rings.of(baked, padding - min(EXTEND_RINGS, padding))
    padded = rings.filled
    grown = padded & ~baked
    _pad(rings, acc.store, acc.threads)
    store = acc.store
    images = {}
    for m in maps:
        image = store.image(m.name).reshape(h, w, m.channels)
        if m.unit and grown.any():  # means of unit vectors are shorter than 1: make the padding unit again
            vectors = 2.0 * image[grown].astype(np.float64) - 1.0
            length = np.linalg.norm(vectors, axis=1, keepdims=True)
            image[grown] = (vectors / np.where(length > 0, length, 1.0) + 1.0) / 2.0
        images[m.name] = image
    distances = np.where(covered & (acc.hits > 0), acc.distances, np.nan).astype(np.float32)
    return Finished(images, covered.reshape(h, w), missed.reshape(h, w), padded, distances.reshape(h, w))


# Tiles: one map cut into rectangles of texels, each cast on its own (a Dask task, say) and stitched back.
# A tile holds every raster and extension entry of its texels, in the untiled order, so each texel's
# samples, rays and means are those of the untiled bake; the masks and the padding are made once, by
# :func:`finish` on the stitched image, so nothing changes at a tile border either.


def tile_bounds(height: int, width: int, tiles: tuple[int, int]) -> list[tuple[int, int, int, int]]:
    """(row0, row1, col0, col1) of a ``tiles`` = (rows, columns) grid over an (h, w) image, in raster order."""
    rows = np.linspace(0, height, tiles[0] + 1).round().astype(int)
    cols = np.linspace(0, width, tiles[1] + 1).round().astype(int)
    return [(int(rows[i]), int(rows[i + 1]), int(cols[j]), int(cols[j + 1])) for i in range(tiles[0]) for j in range(tiles[1])]


def _tile_entries(texels: np.ndarray, width: int, bounds: list) -> list[np.ndarray]:
    """Indices of each tile's entries in sorted flat ``texels``, ascending: a row band is one contiguous run
    of entries (raster order), cut by columns within it."""
    result = []
    band = None
    for r0, r1, c0, c1 in bounds:
        if band is None or band[0] != (r0, r1):
            a, b = np.searchsorted(texels, [r0 * width, r1 * width])
            band = ((r0, r1), int(a), texels[a:b] % width)
        _, a, columns = band
        result.append(a + np.flatnonzero((columns >= c0) & (columns < c1)))
    return result


def split(lay: Layout, tiles: tuple[int, int]) -> list[tuple[tuple[int, int, int, int], Layout]]:
    """The layout of each tile: its entries (in their untiled order) with texel indices local to the tile."""
    bounds = tile_bounds(lay.height, lay.width, tiles)
    entries = _tile_entries(lay.texels, lay.width, bounds)
    extras = _tile_entries(lay.extra_texels, lay.width, bounds)
    replaced = np.zeros(lay.texels.size, dtype=bool)
    replaced[lay.replaced] = True
    slot = np.full(lay.texels.size, -1, dtype=np.int64)
    slot[lay.replaced] = np.arange(lay.replaced.size)
    covered = lay.covered.reshape(lay.height, lay.width)
    result = []
    for (r0, r1, c0, c1), rows_of, extra in zip(bounds, entries, extras):
        h, w = r1 - r0, c1 - c0

        def local(flat):
            return (flat // lay.width - r0) * w + (flat % lay.width - c0)

        texels = local(lay.texels[rows_of])
        mine = np.flatnonzero(replaced[rows_of])
        extra_texels = local(lay.extra_texels[extra])
        items = [(False, a, b) for a, b in _chunks(texels, CHUNK)]
        items += [(True, a, min(a + CHUNK, extra_texels.size)) for a in range(0, extra_texels.size, CHUNK)]
        result.append(((r0, r1, c0, c1), Layout(
            h, w, texels, lay.triangles[rows_of], lay.barycentrics[rows_of], mine, lay.replacement[slot[rows_of[mine]]],
            extra_texels, lay.extra_triangles[extra], lay.extra_barycentrics[extra],
            np.ascontiguousarray(covered[r0:r1, c0:c1]).reshape(-1), 0, items,
        )))
    return result


class TileWork:
    """What every tile of one bake shares, picklable: the ``source`` of hits (the ray model, caster and high
    surface, or the bake groups' rays; a caster's copy on a worker builds its Embree scene once, at its first
    ray), the maps' context and their classes. Pickled arrays keep their read-only flag, so a worker's
    kernels see the types the caller's saw.

    ``threads``: threads per tile; None takes the threads of the process the tile runs in."""

    def __init__(self, source, ctx, classes, threads=None, instances=None):
        self.source, self.ctx, self.classes, self.threads = source, ctx, classes, threads
        self._instances = instances  # the maps made from ctx (made again, once, in the process of a copy)
        self._lock = threading.Lock()

    def instances(self) -> list:
        with self._lock:
            if self._instances is None:
                self._instances = [c(self.ctx) for c in self.classes]
            return self._instances

    def __getstate__(self) -> dict:
        return {"source": self.source, "ctx": self.ctx, "classes": self.classes, "threads": self.threads}

    def __setstate__(self, state: dict) -> None:
        self.__init__(state["source"], state["ctx"], state["classes"], state["threads"])


def bake_tile(tile, *, work: TileWork):
    """One tile's partial result: ``tile`` is (bounds, Layout) of :func:`split`; returns (bounds, Accumulated)."""
    from .._executor import local, task_slot

    bounds, lay = tile
    with task_slot():  # one tile at a time uses this process's threads
        threads = work.threads or local().threads
        return bounds, run(lay, work.source, work.instances(), threads=threads, progress=False)


def run_tiled(lay: Layout, work: TileWork, tiles: tuple[int, int], pool, *, progress: bool, label: str = "baking") -> Accumulated:
    """Step 2 by tiles: each tile of :func:`split` cast by :func:`bake_tile` through the executor ``pool``,
    and the partial results stitched into the Accumulated of the whole map."""
    from .._progress import progress as progress_bar

    maps = work.instances()
    store = MapImages(maps, lay.height * lay.width)
    hits = np.zeros((lay.height, lay.width), dtype=np.int32)
    parts = split(lay, tiles)
    totals = [0, 0, 0.0, 0.0]
    if pool.kind == "threads":  # tiles one after the other, each on all of the pool's threads
        from .._executor import Threads

        pool = Threads(1)
        work.threads = work.threads or 1
    with progress_bar(lay.samples, label, enabled=progress, unit="ray") as bar:
        for (_, part), ((r0, r1, c0, c1), acc) in zip(parts, pool.map(bake_tile, parts, work=work)):
            for m in maps:
                store.image(m.name).reshape(lay.height, lay.width, m.channels)[r0:r1, c0:c1] = acc.store.image(m.name).reshape(r1 - r0, c1 - c0, m.channels)
            hits[r0:r1, c0:c1] = acc.hits.reshape(r1 - r0, c1 - c0)
            store.distances.reshape(lay.height, lay.width)[r0:r1, c0:c1] = acc.distances.reshape(r1 - r0, c1 - c0)
            for i, value in enumerate((acc.fallbacks, acc.singular, acc.cast, acc.maps)):
                totals[i] += value
            bar.update(part.samples)
    from .._executor import local

    return Accumulated(store, hits.reshape(-1), int(totals[0]), int(totals[1]), float(totals[2]), float(totals[3]), work.threads or local().threads)
