"""The baker's public functions: :func:`bake` (any set of maps) and :func:`bake_normal_map`."""

from __future__ import annotations

import functools
import importlib
import os
import time
import warnings
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from .._errors import MeshError, OptionError
from .._validate import count as _count
from .._validate import image_size, map_space, warn_degenerate
from .._axes import suggest, turn
from ..mesh import Mesh
from .padding import DEFAULT_PADDING

__all__ = ["bake", "BakedMaps", "MAPS", "bake_normal_map", "BakeResult", "BakeWarning", "corner_mesh"]

# map name -> "module.Class" in this package; adding a map is one module and one line here
MAPS = {
    "normal": "normal.NormalMap",
    "height": "height.HeightMap",
    "position": "position.PositionMap",
    "ao": "ao.AOMap",
    "bent": "bent.BentMap",
    "thickness": "thickness.ThicknessMap",
    "curvature": "curvature.CurvatureMap",
    "id": "id.IdMap",
    "color": "color.ColorMap",
}




class BakeWarning(UserWarning):
    """A bake went ahead with a problem in its input: overlapping UVs, most rays missing."""


class EmptyMapWarning(BakeWarning):
    """No texel of the map lies in the mesh's UV charts: the map holds its background only.

    ``where`` says where the UVs lie instead (their span against the square 0 to 1).
    """

    def __init__(self, message: str, where: str = "") -> None:
        super().__init__(message)
        self.where = where or message


class AxesWarning(BakeWarning):
    """Many rays missed, and the high mesh lines up with the low only after a 90-degree turn (up axes).

    ``fix`` is the turn's name, the ``high_axes`` value that lines them up.
    """

    def __init__(self, message: str, fix: str = ""):
        super().__init__(message)
        self.fix = fix


MISSED_AXES = 0.02
"""The missed fraction from which a bake checks whether the two meshes' up axes disagree."""


def _map_classes(maps) -> list:
    if isinstance(maps, str):
        maps = (maps,)
    try:
        names = list(maps)
    except TypeError:
        raise OptionError(f"maps must be a sequence of map names ({', '.join(MAPS)}), got {maps!r}") from None
    unknown = [n for n in names if n not in MAPS]
    if unknown or not names:
        raise OptionError(f"unknown map {unknown[0]!r}; known maps: {', '.join(MAPS)}" if unknown else f"maps must name at least one map ({', '.join(MAPS)})")
    if len(set(names)) != len(names):
        raise OptionError(f"maps must not repeat a name, got {names}")
    classes = []
    for n in names:
        module, cls = MAPS[n].rsplit(".", 1)
        classes.append(getattr(importlib.import_module(f".{module}", __package__), cls))
    return classes


class _Coverage:
    """The counts both bake results read off their ``mask`` and ``miss_mask``."""

    @property
    def texels(self) -> int:
        """Covered texels."""
        return int(np.count_nonzero(self.mask))  # a bool sum converts to integers first: 7x slower at 2048

    @property
    def misses(self) -> int:
        """Covered texels without a hit."""
        return int(np.count_nonzero(self.miss_mask))

    @property
    def miss_ratio(self) -> float:
        return self.misses / self.texels if self.texels else 0.0


@dataclass(frozen=True, eq=False)
class BakedMaps(_Coverage):
    """What :func:`bake` produces: one float32 image per map and the masks they share.

    Attributes
    ----------
    maps : dict of str to (h, w, c) float32
        Each requested map, row 0 = top = v 1, in its convention (the README's conventions table):
        normal-like maps as ``rgb = (v + 1) / 2``, the others in mesh units (or 1/units) as they are.
    mask : (h, w) bool
        Texels covered by the low mesh's UV charts (before padding).
    miss_mask : (h, w) bool
        Covered texels none of whose rays hit the high mesh; every map holds its miss value there.
    padded : (h, w) bool
        Texels that hold data after padding (the same for every map).
    distances : (h, w) float32
        Signed distance from the low surface to the hit along the ray (positive outward), the mean of
        the texel's hits; NaN where there is none.
    tangents : (3m, 4) float64 or None
        The low mesh's per-corner tangents the normal-like maps were encoded with.
    front, rear : float
        The ray extents used, in the meshes' units (with bake groups: the largest of the groups').
    space, y : str
    singular : int
        Samples whose tangent frame was singular.
    fallbacks : int
        Rays or hits that used a face normal instead of a zero-length vertex normal.
    rays : int
        Low samples cast (further rays of AO-like maps not included).
    scales : dict of str to dict
        Per map with one, the scale its 8/16-bit file uses (see :meth:`file_image`), e.g.
        ``{"height": {"H": 0.05}}``.
    color_spaces : dict of str to str
        Per map, ``"linear"`` or ``"sRGB"`` (the ``color`` map of an sRGB source); what its file says.
    groups : dict of str to (float, float)
        With bake groups, each group's ray extents (front, rear); ``"*"`` the low faces in no group.
        Empty without groups.
    timings : dict of str to float
        Wall-clock seconds of each stage.
    """

    maps: dict
    mask: np.ndarray
    miss_mask: np.ndarray
    padded: np.ndarray
    distances: np.ndarray
    tangents: np.ndarray | None
    front: float
    rear: float
    space: str
    y: str
    singular: int
    fallbacks: int
    rays: int
    scales: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)
    color_spaces: dict = field(default_factory=dict)
    groups: dict = field(default_factory=dict)

    def summary(self) -> str:
        """One line: size, maps, covered texels, misses, scales, groups, time."""
        h, w = self.mask.shape
        scales = "".join(f", {name} {key} {_number(value)}" for name, scale in self.scales.items() for key, value in scale.items())
        names = [f"{self.space}-space {name}" if name in ("normal", "bent") else name for name in self.maps]
        names = [f"{name} ({self.color_spaces[name]})" if self.color_spaces.get(name) == "sRGB" else name for name in names]
        grouped = [name for name in self.groups if name != "*"]
        groups = f", {len(grouped)} bake group{'s' * (len(grouped) != 1)} ({', '.join(grouped[:6])}{', ...' * (len(grouped) > 6)})" if grouped else ""
        line = (
            f"baked {w}x{h} {', '.join(names)}: {self.texels} texels, {self.misses} missed "
            f"({100 * self.miss_ratio:.3g}%), {self.rays} rays{scales}{groups}, {self.timings.get('total', 0.0):.2f} s"
        )
        if self.miss_ratio > 0.5:
            line += f"; most texels missed ({100 * self.miss_ratio:.1f}%): meshes do not overlap in space?"
        return line

    def file_image(self, name: str) -> np.ndarray:
        """Map ``name`` as an 8/16-bit file stores it, in [0, 1]: ``value * a + b`` with the map's
        convention (README table); maps without a scale are returned as they are."""
        image = self.maps[name]
        cls = _map_classes((name,))[0]
        to_file = getattr(cls, "to_file", None)
        return image if to_file is None else to_file(image, self.scales[name]).astype(np.float32)


def _number(value) -> str:
    if isinstance(value, (list, tuple)):
        return "(" + ", ".join(f"{v:.4g}" for v in value) + ")"
    return f"{value:.4g}"


def bake(
    high: Mesh,
    low: Mesh,
    *,
    maps=("normal",),
    size,
    samples: int = 1,
    front: float | None = None,
    rear: float | None = None,
    cage: Mesh | None = None,
    space: Literal["tangent", "object"] = "tangent",
    y: Literal["+", "-"] = "+",
    padding: int = DEFAULT_PADDING,
    tangents=None,
    rays: int = 64,
    max_distance: float | None = None,
    cone: float = 90.0,
    groups: Literal["auto", "on", "off"] = "auto",
    high_axes: str = "as-is",
    caster=None,
    threads: int | None = None,
    progress: bool = False,
    tiles=1,
    executor=None,
) -> BakedMaps:
    """Bake maps of the high mesh into the low mesh's UV layout, from one pass of rays.

    Parameters
    ----------
    high, low, size, samples, front, rear, cage, space, y, padding, tangents, caster, threads, progress
        As in :func:`bake_normal_map` (the ray model, the layout, the encoding of normal-like maps).
    maps : sequence of str
        Map names, any of :data:`MAPS` (``"normal"``, ``"height"``, ...); see the README's conventions table.
    rays : int
        Further rays per sample of the AO-like maps (``ao``, ``bent``, ``thickness``).
    max_distance : float, optional
        Longest occluder distance of ``ao`` and ``bent``, in mesh units (default: unlimited).
    cone : float
        Half-angle in degrees of the cone about ``-n`` that ``thickness`` casts into (90: the hemisphere).
    groups : {'auto', 'on', 'off'}
        Bake groups (:func:`tangentkit.bake.rays.match_groups`): low parts named ``X_low`` bake only
        against high parts named ``X_high`` (also ``X_high_1``, ...), each group with its own Embree scene
        and its own ray extents, the other low faces against the whole high mesh. ``'auto'`` (default):
        groups wherever such names pair, none when no name pairs. ``'on'``: the same, but no pair at all
        is an error naming the parts seen. ``'off'``: every low face against the whole high mesh. Meshes
        without such names bake the same every way. The further rays of ``ao``, ``bent`` and
        ``thickness`` meet the same high part as the sample's ray, so a group's occlusion comes from its
        own high part only. The whole mesh's scene is built only when some low face is in no group
        (``benchmarks/maps.py --only groups`` compares this with one scene and re-cast rays).
    high_axes : {'as-is', 'y-up-to-z-up', 'z-up-to-y-up'}
        Turn the high mesh 90 degrees about x before baking, for a high and a low exported with
        different up axes (:mod:`tangentkit._axes`); the low mesh and the maps keep the low's axes.
        Default ``'as-is'``. When 2% or more of the texels miss and the surfaces line up after such a
        turn, the bake's warning names it.

    tiles : int or (int, int)
        Cut the map into ``tiles x tiles`` (or ``(rows, columns)``) rectangles of texels, each one task of
        ``executor`` that rasterizes, casts and pads its own texels (and, to pad them exactly, a halo of
        ``padding - 2`` texels around them, when positive: the rings of plain dilation); the result is the untiled bake's,
        texel for texel (1 to 64 per axis, at most the map's side; default 1).
    executor : optional
        Where tiles run (:func:`tangentkit._executor.executor`): ``"threads"`` (default: one after the
        other on ``threads`` threads of this process) or a ``dask.distributed.Client`` (one task per tile;
        each worker builds its own Embree scenes of ``high`` and casts with its own threads).

    Returns
    -------
    BakedMaps

    Notes
    -----
    The ray model is :mod:`tangentkit.bake.rays`; every map reads the same hits, so every map has the
    same coverage, misses and padding. Chart borders: texels that a triangle touches but whose centre
    lies outside every triangle (the rasterizer's conservative entries), and two more rings of texels
    around each chart (fewer when ``padding`` is smaller), are baked at their texel centre extended into the plane of the nearest triangle
    (barycentrics down to -1; the closest point of the triangle where that ray misses), so each map
    continues linearly past the border and bilinear lookups inside the chart read consistent data;
    plain dilation (:func:`tangentkit.bake.dilate`) fills the rest of the ``padding`` rings.

    Examples
    --------
    >>> import tangentkit as tk
    >>> square = tk.Mesh([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], [[0, 1, 2], [0, 2, 3]],
    ...                  uvs=[[0, 0], [1, 0], [1, 1], [0, 1]])
    >>> high = square.replace(positions=square.positions + [0, 0, 0.01])  # 0.01 above the low
    >>> result = tk.bake(high, square, maps=("normal", "height"), size=8)
    >>> result.maps["normal"][4, 4].round(4).tolist(), round(float(result.maps["height"][4, 4, 0]), 4)
    ([0.5, 0.5, 1.0], 0.01)
    """
    from .driver import MapImages, finish, layout, run
    from .rays import GroupedRays, HighSurface, RayModel, cast_samples, frozen, match_groups
    from ..raycast import RayCaster
    from ..tangentspace import _sign_y
    from ._context import Context

    start = time.perf_counter()
    timings: dict[str, float] = {}
    classes = _map_classes(maps)
    if not isinstance(high, Mesh) or not isinstance(low, Mesh):
        raise MeshError(f"high and low must be tangentkit.Mesh, got {type(high).__name__} and {type(low).__name__}")
    high = turn(high, high_axes)
    height, width = image_size(size)
    if np.ndim(samples) == 0:
        samples = _count("samples", samples)
    else:  # one count per texel, checked by tangentkit.raster.texel_samples
        from ..raster import texel_samples

        samples = texel_samples(samples, height, width).reshape(height, width)
    rays = _count("rays", rays)
    from .rays import _distance

    front, rear = _distance("front", front), _distance("rear", rear)
    limit = _distance("max_distance", max_distance)
    try:
        cone = float(cone)
    except (TypeError, ValueError):
        raise OptionError(f"cone must be an angle in degrees in [0, 90], got {cone!r}") from None
    if not 0.0 <= cone <= 90.0:
        raise OptionError(f"cone must be an angle in degrees in [0, 90], got {cone!r}")
    padding = _count("padding", padding, minimum=0)
    map_space(space)
    if groups not in ("auto", "on", "off"):
        raise OptionError(f"groups must be 'auto', 'on' or 'off', got {groups!r}")
    _sign_y(y)
    for cls in classes:
        if hasattr(cls, "check"):
            cls.check(high)
    if low.uvs is None:
        raise MeshError(f"the low mesh {low.name!r} has no UVs; unwrap it first (tangentkit unwrap)".replace(" '' ", " "))
    if cage is not None:
        if not isinstance(cage, Mesh):
            raise MeshError(f"cage must be a tangentkit.Mesh, got {type(cage).__name__}")
        if cage.n_vertices != low.n_vertices or cage.faces.shape != low.faces.shape or not np.array_equal(cage.faces, low.faces):
            raise MeshError(
                f"the cage must have the low mesh's topology ({low.n_vertices} vertices, {low.n_faces} faces, same face list), "
                f"got {cage.n_vertices} vertices, {cage.n_faces} faces"
                + ("" if cage.faces.shape != low.faces.shape else " with a different face list")
            )
    if caster is not None and not isinstance(caster, RayCaster):
        raise OptionError(f"caster must be a tangentkit.RayCaster, got {type(caster).__name__}")
    threads = int(threads or (caster.threads if caster is not None else None) or os.cpu_count() or 1)
    from .._executor import executor as _executor

    pool = _executor(executor, threads=threads)
    grid = _tiles(tiles, height, width)

    surface = HighSurface.of(high)
    tiled = grid != (1, 1) or pool.kind != "threads"
    # made on a thread of their own while the low mesh's frames, the Embree scene and the UV layout are made:
    # what a map derives from the high mesh alone (curvature's vertex values), then the maps' images (every
    # texel's background written, the first touch of their pages: 0.05 s for five maps at 2048 here; tiles
    # make their own)
    preparing = [c for c in classes if hasattr(c, "prepare")]
    storing = not tiled and threads > 1
    prepared = store = None
    if preparing or storing:
        beside = ThreadPoolExecutor(1)
        if preparing:
            prepared = beside.submit(lambda: {c.name: c.prepare(surface) for c in preparing})
        if storing:
            store = beside.submit(MapImages, classes, height * width)
        beside.shutdown(wait=False)  # its tasks still run; a bake that fails before asking leaves them to end
    low_normals = low.normals if low.normals is not None else low.vertex_normals()
    unit_low_normals = np.asarray(low_normals, dtype=np.float64)
    length = np.linalg.norm(unit_low_normals, axis=1, keepdims=True)
    unit_low_normals = frozen(unit_low_normals / np.where(length > 0, length, 1.0))
    if any(getattr(c, "needs_tangents", False) for c in classes) and space == "tangent" or tangents is not None:
        from .._validate import float_array

        if tangents is None and low.tangents is not None:  # the file's own (glTF TANGENT): what a renderer reading it decodes with
            tangents = low.corners("tangents")
        elif tangents is None:
            from ..tangents import corner_tangents

            tangents = corner_tangents(low.positions, low_normals, low.uvs, low.faces)
        tangents = float_array("tangents", tangents, 4, rows=3 * low.n_faces)
    matched = match_groups(high, low, required=groups == "on") if groups != "off" else None
    timings["prepare"] = time.perf_counter() - start

    # the whole high mesh's scene: for the low faces in no group (their rays, and the further rays of AO-like maps)
    whole_needed = matched is None or bool((matched.low < 0).any())

    def group_rays(whole):
        if matched is None:
            return None
        return GroupedRays(low, low_normals, high, surface, matched, caster=whole, front=front, rear=rear, cage=cage, threads=threads)

    builder = None
    if caster is None:  # build the Embree scenes on another thread while the UV layout is rasterized
        def build():
            begin = time.perf_counter()
            built = RayCaster(high, threads=threads) if whole_needed else None
            return built, group_rays(built), time.perf_counter() - begin

        builder = ThreadPoolExecutor(1)
        building = builder.submit(build)
    mark = time.perf_counter()
    lay = None if tiled else layout(low.uvs, low.faces, height, width, samples=samples, padding=padding)  # tiles: each its own
    timings["raster"] = time.perf_counter() - mark
    mark = time.perf_counter()
    if builder is not None:
        try:
            caster, grouped, timings["build"] = building.result()
        finally:
            builder.shutdown()
        timings["build_wait"] = time.perf_counter() - mark
    else:
        grouped = group_rays(caster)
        timings["build"] = 0.0

    ctx = Context(
        low.positions, low.faces, unit_low_normals, frozen(unit_low_normals[low.faces.reshape(-1)]), tangents, caster, surface,
        space=space, y=y, options={"rays": rays, "max_distance": limit, "cone": cone}, groups=grouped,
        precomputed={} if prepared is None else prepared.result(),
    )
    instances = [c(ctx) for c in classes]

    mark = time.perf_counter()
    if grouped is None:
        model = RayModel.of(low, low_normals, caster=caster, front=front, rear=rear, cage=cage)
        extents, group_extents = (model.front, model.rear), {}

        source = functools.partial(cast_samples, model, caster, surface)  # picklable: a tile's task gets a copy
    else:  # each group's scene and extents were made with the scenes
        source, group_extents = grouped, grouped.extents
        extents = tuple(max(pair[i] for pair in group_extents.values()) for i in (0, 1))
    timings["extents"] = time.perf_counter() - mark

    mark = time.perf_counter()
    if not tiled:
        acc = run(lay, source, instances, threads=threads, progress=progress, store=None if store is None else store.result())
        timings["rays_wall"] = time.perf_counter() - mark
        mark = time.perf_counter()
        done = finish(lay, acc, instances, padding=padding)
        timings["dilate"] = time.perf_counter() - mark
    else:  # each tile rasterized, cast and padded where it runs; only the bake's shared parts and the tiles' bounds travel
        from .driver import TileWork, run_tiled

        per_texel = np.ndim(samples) != 0
        work = TileWork(
            source, ctx, classes, uvs=low.uvs, faces=low.faces, size=(height, width), samples=None if per_texel else samples,
            padding=padding, threads=threads if pool.kind == "threads" else None, instances=instances,
        )
        done, lay = run_tiled(work, grid, pool, samples=samples if per_texel else None, progress=progress)
        acc = lay  # its counts and seconds, summed over the tiles
        timings["rays_wall"], timings["dilate"] = time.perf_counter() - mark, lay.dilate
    timings["cast"], timings["encode"] = acc.cast, acc.maps
    timings["total"] = time.perf_counter() - start

    from .._executor import Threads

    scaled = [m for m in instances if hasattr(m, "file_scale")]  # each map's on a thread (curvature's percentile is the costly one)
    scales = dict(zip([m.name for m in scaled], Threads(threads).map(lambda m: m.file_scale(done.images[m.name], done.padded), scaled)))
    result = BakedMaps(
        maps=done.images, mask=done.mask, miss_mask=done.miss_mask, padded=done.padded, distances=done.distances,
        tangents=tangents, front=extents[0], rear=extents[1], space=space, y=y, singular=acc.singular,
        fallbacks=acc.fallbacks, rays=lay.samples, scales=scales, timings=timings,
        color_spaces={m.name: getattr(m, "color_space", "linear") for m in instances}, groups=group_extents,
    )
    _warn(lay, result, high, low, high_axes)
    return result


def _tiles(tiles, height: int, width: int) -> tuple[int, int]:
    """``tiles`` as (rows, columns): an int n is n x n; 1 to 64 per axis and at most the map's side."""
    pair = (tiles, tiles) if isinstance(tiles, (int, np.integer)) and not isinstance(tiles, bool) else tiles
    try:
        rows, cols = (int(t) for t in pair)
        ok = all(isinstance(t, (int, np.integer)) and not isinstance(t, bool) for t in pair)
    except (TypeError, ValueError):
        ok = False
    if not ok or not (1 <= rows <= min(64, height) and 1 <= cols <= min(64, width)):
        raise OptionError(f"tiles must be an integer or (rows, columns) from 1 to 64 and at most the map's {height}x{width} texels, got {tiles!r}")
    return rows, cols


def outside_charts(mesh, shape, who: str) -> str:
    """The words for a map of ``shape`` (h, w) none of whose texels lies in ``mesh``'s UV charts: where its UVs are."""
    return f"no texel of the {shape[1]}x{shape[0]} map lies in {who}'s UV charts (its UVs span {_uv_span(mesh)}; the map is the square 0 to 1)"


def _uv_span(mesh) -> str:
    """Where the UVs of ``mesh``'s faces lie: ``u A to B, v C to D``."""
    corners = mesh.uvs[mesh.faces].reshape(-1, 2)
    low_uv, high_uv = corners.min(axis=0), corners.max(axis=0)
    return f"u {low_uv[0]:.4g} to {high_uv[0]:.4g}, v {low_uv[1]:.4g} to {high_uv[1]:.4g}"


def outside_square(mesh, shape) -> str | None:
    """The words for faces whose UVs leave the 0-1 square (the map's, of ``shape`` (h, w) texels) by more than
    half a texel, where a texel centre could lie, or None when none does."""
    corners = mesh.uvs[mesh.faces]
    low_uv, high_uv = corners.min(axis=1), corners.max(axis=1)
    slack = 0.5 / np.array([shape[1], shape[0]], dtype=np.float64)  # (u, v): texel centres lie this far inside
    wholly = ((high_uv < 0.0) | (low_uv > 1.0)).any(axis=1)
    partly = ((low_uv < -slack) | (high_uv > 1.0 + slack)).any(axis=1) & ~wholly
    counts = {"wholly": int(np.count_nonzero(wholly)), "partly": int(np.count_nonzero(partly))}
    if not any(counts.values()):
        return None
    where = " and ".join(f"{n} {word}" for word, n in counts.items() if n)
    return (
        f"{sum(counts.values())} of the low mesh's {mesh.n_faces} faces lie outside the 0-1 UV square ({where}; its UVs span "
        f"{_uv_span(mesh)}): the map is that square, and what lies outside it is not baked (tiling UVs and UDIM tiles "
        "other than 1001 need a layout inside the square)"
    )


def _warn(lay, result, high, low, high_axes) -> None:
    """The bake's warnings: no texel in the UV charts, faces outside the UV square, overlapping UVs, misses
    (and up axes that disagree), degenerate geometry (one warning)."""
    if result.texels == 0 and low.n_faces:
        where = outside_charts(low, result.mask.shape, "the low mesh")
        warnings.warn(EmptyMapWarning(f"{where}: the maps hold their background only", where), stacklevel=3)
    elif low.n_faces and (outside := outside_square(low, result.mask.shape)) is not None:
        warnings.warn(outside, BakeWarning, stacklevel=3)
    if lay.overlaps:
        warnings.warn(
            f"the low mesh's UVs overlap: {lay.overlaps} samples lie in more than one triangle (the first face wins)", BakeWarning, stacklevel=3
        )
    fix = suggest(high, low) if result.miss_ratio >= MISSED_AXES and high_axes == "as-is" else None
    if fix is not None:
        message = (
            f"{100 * result.miss_ratio:.1f}% of the texels missed the high mesh, which lines up with the low mesh only after "
            f"turning it {fix} (were the two exported with different up axes?): bake with high_axes={fix!r} "
            f"(tangentkit bake --high-axes {fix}) or export both with the same up axis"
        )
        warnings.warn(AxesWarning(message, fix), stacklevel=3)
    elif result.miss_ratio > 0.5:
        warnings.warn(f"{100 * result.miss_ratio:.1f}% of the texels missed the high mesh: do the meshes overlap in space?", BakeWarning, stacklevel=3)
    parts = []
    if result.singular:
        parts.append(f"{result.singular} with a singular tangent frame (encoded around the normal alone)")
    if result.fallbacks:
        parts.append(f"{result.fallbacks} with a zero-length or cancelling normal (the face's geometric normal used)")
    if parts:
        warn_degenerate(result.singular + result.fallbacks, "samples were degenerate", "; ".join(parts), stacklevel=4)


@dataclass(frozen=True, eq=False)
class BakeResult(_Coverage):
    """What :func:`bake_normal_map` produces.

    Attributes
    ----------
    image : (h, w, 3) float32
        The map as rgb in [0, 1], row 0 = top = v 1. Tangent space: ``rgb = (c + 1) / 2`` of the unit
        tangent-space coefficients; object space: ``rgb = (n + 1) / 2`` of the object-space normal.
        Missed texels hold the low mesh's own normal (flat ``(0.5, 0.5, 1)`` in tangent space) and are
        flagged in ``miss_mask``; texels outside the charts and the padding hold ``(0.5, 0.5, 1)``.
    mask : (h, w) bool
        Texels covered by the low mesh's UV charts (before padding).
    miss_mask : (h, w) bool
        Covered texels none of whose rays hit the high mesh.
    distances : (h, w) float32
        Signed distance from the low surface to the high-poly hit along the ray direction (positive
        outward, towards ``front``), averaged over the texel's hits; NaN where there is no hit.
    padded : (h, w) bool
        Texels that hold data after padding: those within ``padding`` rings of a covered texel.
    tangents : (3m, 4) float64
        The low mesh's per-corner tangents the map was encoded with.
    front, rear : float
        The ray extents used, in the meshes' units.
    space, y : str
        The encoding.
    singular : int
        Samples whose tangent frame was singular (encoded in an orthonormal frame around N).
    rays : int
        Rays cast.
    timings : dict of str to float
        Wall-clock seconds of each stage (prepare, raster, build, build_wait, extents, cast, encode,
        rays_wall, dilate, total). The Embree scene is built on a thread of its own while the UV layout
        is rasterized (``build``: its duration, ``build_wait``: how long the bake waited for it; both
        absent when a caster was given); ``cast`` and ``encode`` are summed over threads.
    fallbacks : int
        Rays or hits that used a face normal instead of a zero-length vertex normal.
    """

    image: np.ndarray
    mask: np.ndarray
    miss_mask: np.ndarray
    distances: np.ndarray
    padded: np.ndarray
    tangents: np.ndarray
    front: float
    rear: float
    space: str
    y: str
    singular: int
    rays: int
    timings: dict = field(default_factory=dict)
    fallbacks: int = 0

    def summary(self) -> str:
        """One line: size, covered texels, misses, time."""
        h, w = self.mask.shape
        line = (
            f"baked {w}x{h} {self.space}-space map: {self.texels} texels, {self.misses} missed "
            f"({100 * self.miss_ratio:.3g}%), {self.rays} rays, {self.timings.get('total', 0.0):.2f} s"
        )
        if self.miss_ratio > 0.5:
            line += f"; most texels missed ({100 * self.miss_ratio:.1f}%): meshes do not overlap in space?"
        return line


def bake_normal_map(
    high: Mesh,
    low: Mesh,
    *,
    size,
    samples: int = 1,
    front: float | None = None,
    rear: float | None = None,
    cage: Mesh | None = None,
    space: Literal["tangent", "object"] = "tangent",
    y: Literal["+", "-"] = "+",
    padding: int = DEFAULT_PADDING,
    tangents=None,
    caster=None,
    threads: int | None = None,
    progress: bool = False,
) -> BakeResult:
    """Bake the high mesh's normals into a normal map of the low mesh's UV layout.

    ``bake(high, low, maps=("normal",), ...)`` (:func:`bake`), returned as a :class:`BakeResult`.

    Parameters
    ----------
    high : Mesh
        The detailed surface. Its vertex normals are interpolated at each hit (smooth angle-weighted
        normals are computed when it has none).
    low : Mesh
        The target mesh, with UVs (v up). Its normals (smooth ones are computed when absent) are the
        shading normals N of the tangent frames.
    size : int or (int, int)
        Map size in texels: ``N`` for N x N, or ``(height, width)``.
    samples : int or (h, w) int
        Stratified samples per texel and axis (``samples ** 2`` rays per texel), or one count per texel
        (row 0 = top; see :func:`tangentkit.rasterize_uv`). The unit tangent-space
        coefficients of a texel's samples are averaged and renormalized (see Notes).
    front, rear : float, optional
        Ray extent outside and inside the low surface, in the meshes' units. Default
        (:func:`tangentkit.bake.default_ray_extents`): 1.5 times the 99th percentile of the outward
        (inward) distance from the low surface to the high surface along the ray directions, probed at
        the corners, edge midpoints and centroids of (up to 20000) low faces within 10% of the low's
        bounding-box diagonal, and at least 0.5% of that diagonal.
    cage : Mesh, optional
        A mesh with the low mesh's topology (same vertex count and faces): rays start at the cage point
        and run through the low point, for at most their distance plus ``rear``; ``front`` is then
        only used where cage and low coincide.
    space : {'tangent', 'object'}
        Tangent-space map (decoded with the low's tangent frames, ``tangents``) or object-space map
        (``rgb = (n + 1) / 2`` of the normal itself).
    y : {'+', '-'}
        Green channel: '+' is +Y (OpenGL, glTF, Blender), '-' is -Y (DirectX). Tangent space only.
    padding : int
        Texels to grow each chart outward by (:func:`dilate`); default 16, enough for mip level 3.
    tangents : (3m, 4) float, optional
        The low mesh's per-corner tangents. Default: the low mesh's own ``tangents`` when it has them (a
        glTF's TANGENT, which a renderer that reads it decodes with; as :func:`check_normal_map` and
        :func:`render` default), else MikkTSpace tangents of its positions, normals and UVs
        (:func:`tangentkit.corner_tangents`), i.e. what a MikkTSpace renderer computes.
    caster : RayCaster, optional
        A :class:`tangentkit.RayCaster` already built from ``high`` (it is built here otherwise).
    threads : int, optional
        Threads to cast and encode with; default ``os.cpu_count()``.
    progress : bool
        Show a progress bar on stderr.

    Returns
    -------
    BakeResult

    Raises
    ------
    MeshError
        The low mesh has no UVs, the cage does not match the low mesh's topology, tangents do not fit.
    OptionError
        An option out of range (a size that is not a positive integer, say).

    Warns
    -----
    BakeWarning
        Overlapping UVs (the first face wins), or most texels missed.
    DegenerateGeometryWarning
        Samples with a singular tangent frame, rays or hits with a zero-length (or cancelling) normal
        where the face's geometric normal was used (counted, one warning).

    Notes
    -----
    Ray model (:mod:`tangentkit.bake.rays`): origin ``p + front * d``, direction ``-d``, at most
    ``front + rear``, first hit. ``d`` is the interpolated *smooth* direction: at each vertex the mean
    of the low's distinct normals at that position, so rays do not leave gaps along hard edges; it
    differs from the shading normal only there.

    Supersampling averages the unit tangent-space coefficients of a texel's samples (each encoded in its
    own sample's frame) and renormalizes. The alternative, averaging the object-space normals and
    encoding the mean in the frame at the texel centre, decodes the same on the bumped torus of
    :mod:`tangentkit.scenes` (mean and p99 within 0.001 degree of each other at 256 and 512 texels, 2x2
    samples), but needs a frame at the texel centre, which a border texel's centre or a texel straddling
    a mirrored seam does not have; coefficient averaging is defined for every texel. On a smooth field
    a box filter one texel wide adds about a third to the bilinear reconstruction error, so supersampling
    pays off only for detail finer than a texel. Object-space maps average normals.

    Chart borders and padding: see :func:`bake`, Notes.

    Misses are never hidden: a texel with no hit holds the low's own normal and is set in ``miss_mask``;
    when more than half the texels miss, a BakeWarning says so with the ratio.

    References
    ----------
    Mikkelsen, M. S. (2008). Simulation of wrinkled surfaces revisited. MSc thesis, University of Copenhagen.

    Wald, I. et al. (2014). Embree: a kernel framework for efficient CPU ray tracing. ACM TOG 33(4).

    Examples
    --------
    >>> import tangentkit as tk
    >>> square = tk.Mesh([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], [[0, 1, 2], [0, 2, 3]],
    ...                  normals=[[0, 0, 1]] * 4, uvs=[[0, 0], [1, 0], [1, 1], [0, 1]])
    >>> result = tk.bake_normal_map(square, square, size=8)  # flat high == low: flat blue
    >>> result.texels, result.misses, result.image[4, 4].round(4).tolist()
    (64, 0, [0.5, 0.5, 1.0])
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        baked = bake(
            high, low, maps=("normal",), size=size, samples=samples, front=front, rear=rear, cage=cage, space=space, y=y,
            padding=padding, tangents=tangents, caster=caster, threads=threads, progress=progress,
        )
    for warning in caught:  # re-issued here, so they point at the caller
        warnings.warn(warning.message, warning.category, stacklevel=2)
    return BakeResult(
        image=baked.maps["normal"], mask=baked.mask, miss_mask=baked.miss_mask, distances=baked.distances, padded=baked.padded,
        tangents=baked.tangents, front=baked.front, rear=baked.rear, space=space, y=y, singular=baked.singular, rays=baked.rays,
        timings=baked.timings, fallbacks=baked.fallbacks,
    )


def corner_mesh(low: Mesh, tangents: np.ndarray) -> Mesh:
    """The low mesh carrying the per-corner tangents a map was baked with, ready for glTF export.

    Corners are unwelded and then welded again only where position, normal, UV and tangent are all
    bit-identical (:func:`tangentkit.weld`), so no tangent is averaged away: a renderer reading the
    file's TANGENT attribute reproduces the bake's frames exactly.

    Parameters
    ----------
    low : Mesh
        The low mesh, with UVs (and normals; smooth ones are computed when absent).
    tangents : (3m, 4) float
        Per-corner tangents, e.g. :attr:`BakeResult.tangents`.
    """
    from ..tangents import weld

    normals = low.normals if low.normals is not None else low.vertex_normals()
    corners = low.faces.reshape(-1)
    unwelded = Mesh(
        low.positions[corners],
        np.arange(corners.size).reshape(-1, 3),
        normals=normals[corners],
        uvs=None if low.uvs is None else low.uvs[corners],
        tangents=np.asarray(tangents, dtype=np.float64),
        name=low.name,
        parts=low.parts,
        part_names=low.part_names,
    )
    return weld(unwelded)
