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


def _items(texels: np.ndarray, extras: int) -> list:
    """A layout's work items: (extension, begin, end) chunks of its raster entries (sorted ``texels``), then
    of its ``extras`` extension entries."""
    items = [(False, a, b) for a, b in _chunks(texels, CHUNK)]
    return items + [(True, a, min(a + CHUNK, extras)) for a in range(0, extras, CHUNK)]


def layout(uvs: np.ndarray, faces: np.ndarray, height: int, width: int, *, samples: int, padding: int) -> Layout:
    """Step 1: rasterize the UV layout and add the chart extension entries (none when ``padding`` is 0)."""
    from ..raster import rasterize_uv

    raster = rasterize_uv(uvs, faces, height, width, samples=samples)
    replaced, replacement, extra_texels, extra_triangles, extra_barycentrics = extend(raster, uvs, faces, min(EXTEND_RINGS, padding))
    texels = np.ascontiguousarray(raster.texels, dtype=np.int64)
    barycentrics = np.ascontiguousarray(raster.barycentrics, dtype=np.float64)
    return Layout(
        height, width, texels, np.ascontiguousarray(raster.triangles, dtype=np.int64), barycentrics, replaced, replacement,
        extra_texels, extra_triangles, extra_barycentrics, np.asarray(raster.counts) > 0, int(raster.overlaps),
        _items(texels, extra_texels.size),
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
    map and one sweep of :func:`tangentkit.bake._kernels.dilate_texels` over the rings pads every map (the maps
    shared out between the bake's threads). Each image is a C-contiguous view of ``flat``
    (:meth:`image`; the bake's result holds these views); a pickled copy carries ``flat`` once."""

    def __init__(self, maps: list, n_texels: int, *, threads: int = 1) -> None:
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
        backgrounds = [tuple(float(v) for v in m.background) for m in maps] + [(np.nan,)]
        size = self.flat.size
        if threads > 1 and size >= 1 << 20:
            from .._executor import Threads

            cuts = [size * i // threads for i in range(threads + 1)]
            list(Threads(threads).map(lambda i: self._fill(backgrounds, cuts[i], cuts[i + 1]), range(threads)))
        else:
            self._fill(backgrounds, 0, size)

    def _fill(self, backgrounds: list, lo: int, hi: int) -> None:
        """Every map's background (and NaN distances) written into ``flat[lo:hi]``: a contiguous fill per
        image, then a strided one per channel that differs from its first (a broadcast of the (c,) background
        over the (h * w, c) view costs four times that: 0.16 s against 0.04 s for 12 rows at 2048)."""
        for (_, channels, offset, _), background in zip(self.spans.tolist(), backgrounds):
            a, b = max(lo, offset), min(hi, offset + channels * self.n_texels)
            if a >= b:
                continue
            part = self.flat[a:b]
            part.fill(background[0])
            for c in range(1, channels):
                if background[c] != background[0]:
                    part[(c - (a - offset)) % channels :: channels] = background[c]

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
            singular += m.values(chunk, values[first : first + channels])  # planar: one contiguous row per channel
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


def run(lay: Layout, source, maps: list, *, threads: int, progress: bool, label: str = "baking", store: MapImages | None = None) -> Accumulated:
    """Step 2: cast every work item and scatter every map's values, on ``threads`` threads.

    ``source(triangles, weights) -> SampleHits``; each map has ``name``, ``channels``, ``unit``,
    ``background`` and ``values(chunk, out) -> singular count``, which writes the chunk's k values into ``out``,
    a (channels, k) float64 view (planar: one row per channel, the layout the scatter reads). ``store``: the
    maps' images, made beforehand (:class:`MapImages` of these maps at the layout's size), or None.
    """
    from .._executor import Threads
    from .._progress import progress as progress_bar

    if store is None:
        store = MapImages(maps, lay.height * lay.width, threads=threads)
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


def _pad(rings: Rings, store: MapImages, maps: list, threads: int) -> None:
    """Dilate every map of ``store`` along ``rings`` (one pass over each ring for all of them, its texels split
    between ``threads``), then make the grown texels of the unit maps unit again."""
    spans = store.spans[: len(store.names)][:, [2, 1]]  # every map's offset and channels, not the distances
    units = [int(spans[i, 0]) for i, m in enumerate(maps) if m.unit]
    rings.apply_flat(store.flat, np.ascontiguousarray(spans), units=units, threads=threads)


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
    _pad(rings, acc.store, maps, acc.threads)  # means of unit vectors are shorter than 1: their padding made unit again
    store = acc.store
    images = {m.name: store.image(m.name).reshape(h, w, m.channels) for m in maps}
    distances = acc.distances  # in place, in the store: NaN but where a covered texel has a hit
    np.copyto(distances, np.float32(np.nan), where=~(covered & (acc.hits > 0)))
    return Finished(images, covered.reshape(h, w), missed.reshape(h, w), padded, distances.reshape(h, w))


# Tiles: one map cut into rectangles of texels, each a task of its own (a Dask task, say) that rasterizes, casts
# and pads its own texels and returns only their finished values; the driver stitches them into the map.
# What a texel of the untiled bake holds reaches only so far: its raster entries are its own (the rasterizer's
# window keeps the map's coordinates), its extension ring entries read the raster up to EXTEND_RINGS texels
# away, and its dilated value the baked texels up to the dilation's rings away. So a tile casts its texels
# widened by the dilation's rings (a halo), from a raster widened by EXTEND_RINGS more, finishes that window
# as :func:`finish` finishes the map, and keeps its own texels: each is the untiled bake's, bit for bit.


def tile_bounds(height: int, width: int, tiles: tuple[int, int]) -> list[tuple[int, int, int, int]]:
    """(row0, row1, col0, col1) of a ``tiles`` = (rows, columns) grid over an (h, w) image, in raster order."""
    rows = np.linspace(0, height, tiles[0] + 1).round().astype(int)
    cols = np.linspace(0, width, tiles[1] + 1).round().astype(int)
    return [(int(rows[i]), int(rows[i + 1]), int(cols[j]), int(cols[j + 1])) for i in range(tiles[0]) for j in range(tiles[1])]


@dataclass(frozen=True, eq=False)
class Stitched:
    """What a tiled bake's caller reads besides the finished maps (the tiles' layouts stay in the tasks that
    made them), summed over the tiles: coverage, overlapping samples, samples cast, degenerate samples and
    seconds (of the tiles' own texels; a halo's rays are counted only in the seconds)."""

    height: int
    width: int
    covered: np.ndarray  # (h * w,) bool
    overlaps: int
    samples: int
    fallbacks: int
    singular: int
    cast: float
    maps: float
    dilate: float


class TileWork:
    """What every tile of one bake shares, picklable and sent to each worker once: the low mesh's UVs and faces
    and the map's options (``size`` (h, w), ``samples`` per axis (None: per texel, given with each tile),
    ``padding``), the ``source`` of hits (the ray model, caster and high surface, or the bake groups' rays; a
    caster's copy on a worker builds its Embree scene once, at its first ray), the maps' context and their
    classes. Pickled arrays keep their read-only flag, so a worker's kernels see the types the caller's saw.

    ``threads``: threads per tile; None takes the threads of the process the tile runs in."""

    def __init__(self, source, ctx, classes, *, uvs, faces, size, samples, padding, threads=None, instances=None):
        self.source, self.ctx, self.classes, self.threads = source, ctx, classes, threads
        self.uvs, self.faces, self.size, self.samples, self.padding = uvs, faces, size, samples, padding
        self._instances = instances  # the maps made from ctx (made again, once, in the process of a copy)
        self._lock = threading.Lock()

    @property
    def halos(self) -> tuple[int, int]:
        """Texels a tile casts beyond its own (the dilation's rings), and rasterizes beyond those (the extension's)."""
        rings = min(EXTEND_RINGS, self.padding)
        return self.padding - rings, rings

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


def _widened(bounds, halo: int, size) -> tuple[int, int, int, int]:
    r0, r1, c0, c1 = bounds
    return max(r0 - halo, 0), min(r1 + halo, size[0]), max(c0 - halo, 0), min(c1 + halo, size[1])


def tile_layouts(bounds, work: TileWork, samples=None):
    """The cast window of a tile (``bounds`` widened by the dilation's rings) and two :class:`Layout` of it, flat
    within it: the entries of the tile's own texels and those of the halo around them, each :func:`layout`'s
    entries of those texels in its order, from a raster of the window widened by the extension's rings;
    also the overlapping samples of the tile's texels. ``samples``: per-texel counts of that raster window
    when ``work.samples`` is None."""
    from ..raster import rasterize_uv
    from ._kernels import grow_labels
    from .padding import _unclamped_barycentrics

    (height, width), (halo, rings) = work.size, work.halos
    window = _widened(bounds, halo, work.size)
    raster_window = _widened(window, rings, work.size)
    (r0, r1, c0, c1), (wr0, wr1, wc0, wc1), (rr0, rr1, rc0, rc1) = bounds, window, raster_window
    ww, rw = wc1 - wc0, rc1 - rc0
    raster = rasterize_uv(work.uvs, work.faces, height, width, samples=work.samples if samples is None else samples, window=raster_window)
    texels = np.asarray(raster.texels, dtype=np.int64)
    triangles = np.asarray(raster.triangles, dtype=np.int64)
    counts = np.asarray(raster.counts).reshape(rr1 - rr0, rw)[wr0 - rr0:wr1 - rr0, wc0 - rc0:wc1 - rc0]
    covered = counts.reshape(-1) > 0
    extension = None
    if rings:
        labels = np.full((rr1 - rr0) * rw, -1, dtype=np.int32)
        labels[texels] = triangles  # any entry's triangle will do (the same one padding.extend takes)
        extra = np.sort(grow_labels(labels.reshape(rr1 - rr0, rw), int(rings))).astype(np.int64)
        extension = (extra // rw + rr0, extra % rw + rc0, labels[extra].astype(np.int64))

    def to_map(flat):  # window-flat texels to the map's flat texels
        return (flat // ww + wr0) * width + flat % ww + wc0

    def part(spans, chosen) -> Layout:
        """The entries of the texels of ``spans`` (row, col0, col1), in raster order (one run of entries each),
        and the extension entries ``chosen``."""
        rows, first, last = (np.asarray(v, dtype=np.int64) for v in spans)
        starts = np.searchsorted(texels, (rows - rr0) * rw + first - rc0)
        lengths = np.searchsorted(texels, (rows - rr0) * rw + last - rc0) - starts
        total = int(lengths.sum())
        if total and total == starts[-1] + lengths[-1] - starts[0]:  # one run: views, not copies
            keep = slice(int(starts[0]), int(starts[0]) + total)
        else:
            keep = np.arange(total) + np.repeat(starts - (np.cumsum(lengths) - lengths), lengths)
        # window-flat texel = raster-window-flat texel + a constant per row (one constant without side halos)
        shift = (rows - wr0) * ww - (rows - rr0) * rw + rc0 - wc0
        flat = texels[keep] + (shift[0] if shift.size and (shift == shift[0]).all() else np.repeat(shift, lengths))
        own_triangles = triangles[keep]
        # border entries re-aimed at their texel centre, as padding.extend does, in the map's texel coordinates
        border = np.flatnonzero(raster.conservative[keep])
        weights, good = _unclamped_barycentrics(work.uvs, work.faces, own_triangles[border], to_map(flat[border]), height, width)
        extra_texels, extra_triangles, extra_barycentrics = np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros((0, 3))
        if extension is not None:
            er, ec, et = extension
            pick = np.flatnonzero(chosen)
            extended, ok = _unclamped_barycentrics(work.uvs, work.faces, et[pick], er[pick] * width + ec[pick], height, width)
            pick = pick[ok]
            extra_texels, extra_triangles = (er[pick] - wr0) * ww + ec[pick] - wc0, et[pick]
            extra_barycentrics = np.ascontiguousarray(extended[ok])
        return Layout(
            wr1 - wr0, ww, flat, own_triangles, np.ascontiguousarray(raster.barycentrics[keep], dtype=np.float64),
            border[good], weights[good], extra_texels, extra_triangles, extra_barycentrics, covered, 0,
            _items(flat, extra_texels.size),
        )

    def inside(box):
        er, ec, _ = extension
        return (er >= box[0]) & (er < box[1]) & (ec >= box[2]) & (ec < box[3])

    own = [np.arange(r0, r1), np.full(r1 - r0, c0), np.full(r1 - r0, c1)]
    around = [[], [], []]  # the halo: whole rows of the window above and below the tile, two spans beside it
    for r in range(wr0, wr1):
        for a, b in ([(wc0, c0), (c1, wc1)] if r0 <= r < r1 else [(wc0, wc1)]):
            if a < b:
                for column, value in zip(around, (r, a, b)):
                    column.append(value)
    mine = None if extension is None else inside(bounds)
    theirs = None if extension is None else inside(window) & ~mine
    return window, part(own, mine), part(around, theirs), _tile_overlaps(raster.overlaps, bounds, raster_window, work, samples)


def _tile_overlaps(overlaps: int, bounds, window, work: TileWork, samples) -> int:
    """The overlapping samples of the tile alone: those of its raster window less those of the strips around
    it (rasterized again only when the window has any)."""
    from ..raster import rasterize_uv

    if overlaps == 0 or tuple(bounds) == tuple(window):
        return int(overlaps)
    (r0, r1, c0, c1), (wr0, wr1, wc0, wc1) = bounds, window
    for strip in ((wr0, r0, wc0, wc1), (r1, wr1, wc0, wc1), (r0, r1, wc0, c0), (r0, r1, c1, wc1)):
        if strip[0] < strip[1] and strip[2] < strip[3]:
            per_texel = None if samples is None else samples[strip[0] - wr0:strip[1] - wr0, strip[2] - wc0:strip[3] - wc0]
            overlaps -= rasterize_uv(work.uvs, work.faces, *work.size, samples=work.samples if per_texel is None else per_texel, window=strip).overlaps
    return int(overlaps)


def bake_tile(tile, *, work: TileWork):
    """One tile, from its raster to its padded values: ``tile`` is (bounds, per-texel samples of its raster
    window or None). Returns what the driver stitches, plain arrays of the tile's texels alone: (bounds,
    {map: (h, w, c) float32}, mask, miss_mask, padded, distances, (overlaps, samples, fallbacks,
    singular, cast, maps, dilate seconds))."""
    from .._executor import local, task_slot

    bounds, samples = tile
    maps = work.instances()
    with task_slot():  # one tile at a time uses this process's threads
        threads = work.threads or local().threads
        window, own, halo, overlaps = tile_layouts(bounds, work, samples)
        acc = run(own, work.source, maps, threads=threads, progress=False)
        cast, encode = acc.cast, acc.maps
        if halo.samples:  # the halo's values go into the tile's images, its counts nowhere
            around = run(halo, work.source, maps, threads=threads, progress=False)
            texels = np.unique(np.concatenate([halo.texels, halo.extra_texels]))
            for m in maps:
                acc.images[m.name][texels] = around.images[m.name][texels]
            acc.hits[texels], acc.distances[texels] = around.hits[texels], around.distances[texels]
            cast, encode = cast + around.cast, encode + around.maps
        mark = time.perf_counter()
        done = finish(own, acc, maps, padding=work.padding)
        dilate = time.perf_counter() - mark
    r0, r1, c0, c1 = bounds
    rows, cols = slice(r0 - window[0], r1 - window[0]), slice(c0 - window[2], c1 - window[2])

    def crop(image):
        return np.ascontiguousarray(image[rows, cols])

    return (
        bounds, {name: crop(image) for name, image in done.images.items()}, crop(done.mask), crop(done.miss_mask),
        crop(done.padded), crop(done.distances),
        (overlaps, own.samples, acc.fallbacks, acc.singular, cast, encode, dilate),
    )


def run_tiled(work: TileWork, tiles: tuple[int, int], pool, *, samples=None, progress: bool, label: str = "baking") -> tuple[Finished, Stitched]:
    """All three steps by tiles: each tile of the ``tiles`` grid rasterized, cast and padded by :func:`bake_tile`
    through the executor ``pool``, and stitched into the map. ``samples``: the (h, w) per-texel counts when
    ``work.samples`` is None (each tile is sent its own window of them)."""
    from .._progress import progress as progress_bar

    height, width = work.size
    images = {}
    for m in work.instances():
        image = np.empty((height, width, m.channels), dtype=np.float32)
        image[:] = m.background
        images[m.name] = image
    masks = np.zeros((3, height, width), dtype=bool)  # mask (the covered texels), miss_mask, padded
    distances = np.full((height, width), np.nan, dtype=np.float32)
    parts = []
    for bounds in tile_bounds(height, width, tiles):
        r0, r1, c0, c1 = _widened(_widened(bounds, work.halos[0], work.size), work.halos[1], work.size)
        parts.append((bounds, None if samples is None else np.ascontiguousarray(samples[r0:r1, c0:c1])))
    totals = [0, 0, 0, 0, 0.0, 0.0, 0.0]
    if pool.kind == "threads":  # tiles one after the other, each on all of the pool's threads
        from .._executor import Threads

        pool = Threads(1)
        work.threads = work.threads or 1
    with progress_bar(height * width, label, enabled=progress, unit="texel") as bar:
        for (r0, r1, c0, c1), tile_images, mask, missed, padded, tile_distances, stats in pool.map(bake_tile, parts, work=work):
            for name, image in tile_images.items():
                images[name][r0:r1, c0:c1] = image
            for i, value in enumerate((mask, missed, padded)):
                masks[i, r0:r1, c0:c1] = value
            distances[r0:r1, c0:c1] = tile_distances
            for i, value in enumerate(stats):
                totals[i] += value
            bar.update((r1 - r0) * (c1 - c0))
    return Finished(images, masks[0], masks[1], masks[2], distances), Stitched(height, width, masks[0].reshape(-1), *totals)
