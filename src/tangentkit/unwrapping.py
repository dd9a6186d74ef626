"""UV unwrapping with xatlas (``tangentkit.unwrap``): one atlas of the requested size, every texel owned by at most one chart.

This is the only module that imports xatlas. It is not called ``unwrap.py``: a submodule of that name would
replace the function ``tangentkit.unwrap`` as the package's attribute once imported. The charts come from tangentkit's own charting
(``_charts``: normal-cone region growing, a planar or conformal map per chart) or from xatlas (segmentation
and a conformal parametrization of each chart); xatlas packs them. This module decides the presets,
fits the packed charts into exactly one ``resolution`` x ``resolution`` atlas, converts xatlas's texel
coordinates (y down) to the library's UVs (v up, in [0, 1]) and carries positions, normals and colours
through the vertex map (and the parts with the faces).
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from ._errors import MeshError, OptionError
from ._progress import progress as _progress_bar
from ._validate import warn_degenerate
from .mesh import Mesh

__all__ = ["unwrap", "UnwrapResult", "PRESETS", "seam_length", "check_atlas_size", "LARGEST_RESOLUTION", "LARGEST_PADDING"]

# Per preset, tiers by face count (the first tier whose bound covers the mesh; None: any): how the charts are
# made ("charts": tangentkit's own region growing, see _charts.chart_mesh, with its options, packed by
# _pack; "xatlas": xatlas's ChartOptions fields, packed by xatlas), the first density as a fraction of the
# density at which the surface would fill the whole atlas, how many extra packs search for a larger density,
# and for _pack: the cell size of the search ("cells", texels), the chart orders tried at each density,
# the densities tried after the search ("polish", factors of the found one) and optionally a refinement on
# finer cells. Chosen by measurement (benchmarks/unwrap.py, issue 13): normal cones of 55-60 degrees give
# fewer and shorter seams than xatlas's default charts on every benchmark mesh for a small part of its time;
# with a conformal relaxation per chart (balanced) the stretch is close to xatlas's, planar (fast) is a
# projection. balanced's 55 degrees: at 60 the 1k torus's eight charts (two rings, six strips) packed to
# 52.9%, 0.93x xatlas's 56.6%; at 55 (ten charts) 55.8%, and every benchmark mesh's utilization rises but
# the 10k blob's (62.3% -> 60.5%) and the 63k Suzanne's (64.3% -> 62.5%), the seams 0-16% longer, all still
# shorter than xatlas's (45 and 50 degrees cut the box's cylinder into more charts; 65 and 70 pack worse)
_BALANCED_CHARTS = {"cone_degrees": 55.0, "conformal": True, "lscm_iterations": 400}
# gap-filling packs at these factors of the skyline's density, rising, until one fails: measured on the
# 1k benchmark meshes, utilization 0.519 -> 0.606 on the scan, 0.598 -> 0.647 on Suzanne (none lower)
_GAPS = (1.02, 1.04, 1.06, 1.08, 1.1, 1.12, 1.14, 1.16, 1.18, 1.2, 1.22, 1.25, 1.3)
# no polish: its skyline packs just above the found density (12 per unwrap) never fit where the
# gap-filling packs did not fit denser, on any of the 15 benchmark meshes (1k to 100k)
# the gap-filling packs in three of the four orders: the fourth (the larger chart's own area first) never
# fit where the other three did not, on any of the 15 benchmark meshes (one pack fewer per unwrap)
_BALANCED_PACK = {"fill": 0.6, "search": 6, "cells": 4, "orders": (0, 2, 1, 3), "gaps": _GAPS, "gap_orders": (0, 2, 1)}
_FAST_CHARTS = {"cone_degrees": 60.0, "conformal": False}
_FAST_PACK = {"fill": 0.6, "search": 4, "cells": 4, "orders": (0, 2)}
PRESETS = {
    "quality": ((None, {"xatlas": {}, "fill": 0.72, "search": 8}),),
    "balanced": (
        (30_000, {"charts": _BALANCED_CHARTS, **_BALANCED_PACK}),
        (None, {"charts": _BALANCED_CHARTS, **_BALANCED_PACK, "refine": ((2, (1.0, 1.02, 1.04)), (1, (1.02, 1.04)))}),
    ),
    "fast": (
        # up to 3k faces the time is Smart UV Project's ~1 ms times 3: no polish (its two densities never fit
        # where the search did not, on the five 1k benchmark meshes: the same layouts, 4 skyline packs fewer)
        (3_000, {"charts": _FAST_CHARTS, **_FAST_PACK}),
        # up to 30k a short conformal relaxation (15 steps from the projection): planar charts of the 10k torus
        # packed to 50.4%, below Smart UV Project's 50.7%; relaxed, 51.4-55.8% (5 steps 51.2%, 30 steps 53.2%
        # in 6 ms more), the other 10k meshes 55-78%; ~3 ms more than planar. 10 steps left the 16k Suzanne
        # at 51.7% (Smart UV Project 52.3%); 15 steps: 53.9%, the 10k meshes 52.2-77.9%, in the same time
        # (benchmarks/results/unwrap.txt, 2026-12-18 02:35)
        (30_000, {"charts": {**_FAST_CHARTS, "conformal": True, "lscm_iterations": 15}, **_FAST_PACK, "polish": (1.02, 1.04)}),
        # above, the relaxation needs more steps than the time allows, but the gap-filling packs pay: measured on
        # the 100k torus 49.7% -> 53.8%, the 63k Suzanne 50.8% -> 57.1% (Smart UV Project 52.0%, 56.5%), ~10% more time
        (None, {"charts": _FAST_CHARTS, **_FAST_PACK, "polish": (1.02, 1.04), "gaps": _GAPS, "gap_orders": (0, 2, 1)}),
    ),
}

# the largest atlas side: xatlas packs on bitmaps of the whole atlas and of every chart at its size, and a
# pack on 1-texel cells (a user density, the refinement) of 16384^2 texels already takes ~1 GB and tens of
# seconds (measured in benchmarks/results/unwrap.txt's notes); 1,000,000 crashed xatlas at 6.7 GB
LARGEST_RESOLUTION = 16384
LARGEST_PADDING = 256
_UNASSIGNED = 0xFFFFFFFF  # xatlas's "no atlas / no chart" marker in get_mesh_vertex_assignment
_MAX_SHRINKS = 40  # packs at a 10% smaller density before giving up on fitting the charts
_STEP = 1.03  # smallest density step of the search while every pack has fit
_MIN_CELLS = 256  # coarsest grid the density search packs on, in cells per side


@dataclass(frozen=True, eq=False)
class UnwrapResult:
    """The unwrapped mesh, its vertex map back to the input, and figures of the atlas's quality.

    Attributes
    ----------
    mesh : Mesh
        The new mesh: same faces in the same order, with the input's ``parts`` and ``part_names``;
        positions, normals and colours copied from the input through ``vertex_map``; UVs in [0, 1]
        (origin bottom-left, v up); no tangents and no texture (both belong to the old UVs).
    vertex_map : (n_new,) int64
        Input vertex of every output vertex: ``mesh.positions == input.positions[vertex_map]``.
    charts : int
        Number of charts in the atlas.
    seam_length : float
        3D length of the edges whose faces have different UVs (see :func:`seam_length`), in units of the
        square root of the surface area; lower is better (every seam is a line where filtering, mip levels
        and compression can show).
    utilization : float
        Fraction of the atlas covered by chart triangles (total UV area; padding not counted).
    texels_per_unit : float
        Average texel density: ``resolution * sqrt(total UV area / total surface area)``, texels per
        mesh unit of length.
    area_stretch : float
        Surface-area-weighted mean of ``max(r, 1 / r)``, where ``r`` is a face's UV area over its surface
        area divided by the same ratio of the whole mesh. 1 means every face gets the same texel density.
    angle_stretch : float
        Surface-area-weighted mean of ``s1 / s2``, the ratio of the singular values of each face's
        map from the surface to UV space. 1 means conformal (no shear, no anisotropic scale).
    face_charts : (m,) int64
        Chart of every face, 0 .. charts - 1; -1 for the degenerate faces.
    degenerate_faces : int
        Faces not parametrized (zero area or a repeated vertex); see Notes of :func:`unwrap`.
    resolution, padding : int
        The atlas size and chart padding, in texels, that the atlas was packed for.
    seconds : float
        Wall time of the call (the layout; ``seam_length``, ``area_stretch`` and ``angle_stretch`` are
        measured when first read, 1.8 ms of a 10k-face mesh here, and cached).
    """

    mesh: Mesh
    vertex_map: np.ndarray
    charts: int
    utilization: float
    texels_per_unit: float
    face_charts: np.ndarray
    degenerate_faces: int
    resolution: int
    padding: int
    seconds: float
    _figures: "_Figures" = field(repr=False)

    @property
    def seam_length(self) -> float:
        return self._figures.value("seam_length")

    @property
    def area_stretch(self) -> float:
        return self._figures.value("area_stretch")

    @property
    def angle_stretch(self) -> float:
        return self._figures.value("angle_stretch")

    def summary(self) -> str:
        """The quality figures on one line."""
        return (
            f"{self.mesh.n_faces} faces, {self.mesh.n_vertices} vertices, {self.charts} charts, "
            f"seam length {self.seam_length:.2f} sqrt(area), "
            f"utilization {100 * self.utilization:.1f}% of {self.resolution}x{self.resolution} (padding {self.padding}), "
            f"{self.texels_per_unit:.4g} texels/unit, area stretch {self.area_stretch:.3f}, "
            f"angle stretch {self.angle_stretch:.3f}, {self.seconds:.2f} s"
        )


def unwrap(
    mesh: Mesh,
    *,
    resolution: int = 1024,
    padding: int = 4,
    texels_per_unit: float | None = None,
    max_chart_area: float | None = None,
    max_boundary_length: float | None = None,
    rotate: bool = True,
    keep_uvs: bool = False,
    preset: str = "balanced",
    progress: bool = False,
) -> UnwrapResult:
    """Unwrap ``mesh`` into one square atlas in which every texel belongs to at most one chart.

    Parameters
    ----------
    mesh : Mesh
        Any triangle mesh: several components, holes, non-manifold edges and degenerate faces are fine.
    resolution : int
        Width and height of the atlas, in texels.
    padding : int
        Empty texels kept around every chart, in texels. Each chart's texels (every texel its triangles
        touch), grown by ``padding`` texels in the 8 directions, share no texel with any other chart's
        grown texels: a baker may dilate every chart by ``padding`` without one chart bleeding into another.
    texels_per_unit : float, optional
        Texel density in texels per mesh unit of length. Default: the largest density (within a few
        percent) at which all charts fit into the atlas. A density that does not fit is an error.
        The result's average density can differ by a few percent (xatlas rounds charts to texels; tangentkit's
        packer keeps it exactly).
    max_chart_area : float, optional
        Largest chart, as a fraction of the mesh's surface area (0, 1]. Default: the preset's (no limit).
    max_boundary_length : float, optional
        Longest chart boundary, in units of the square root of the mesh's surface area. Default: the
        preset's (no limit).
    rotate : bool
        Let the packer turn charts: tangentkit's to their smallest box and by quarter turns, xatlas's to
        their convex hull's axis and for a tighter pack.
    keep_uvs : bool
        Use the mesh's UVs as the charts (each UV-connected piece is one chart, kept in shape) and only
        pack them anew: overlapping or mirrored UVs become unique.
    preset : {"balanced", "quality", "fast"}
        How the charts are made and packed (see ``PRESETS``). ``"balanced"``: tangentkit's own charts (see
        Notes), normal cones of 55 degrees, each curved chart relaxed to a conformal map, packed by
        tangentkit's packer (see Notes) with a search of 10-25 skyline packs and 3-9 gap-filling ones.
        ``"fast"``: cones of 60 degrees (fewer charts), each chart projected onto its plane (from 3k faces
        relaxed for 15 conformal steps, from 30k packed into the gaps as well), a search of 6-18 skyline
        packs. ``"quality"``: xatlas's default chart
        options on the whole mesh, packed by xatlas with up to 8 extra packs.
        Measured in benchmarks/unwrap.py: balanced and fast have shorter seams than xatlas's defaults on
        every benchmark mesh, in a fraction of their time.
    progress : bool
        Show a phase bar on stderr.

    Returns
    -------
    UnwrapResult

    Raises
    ------
    MeshError
        ``mesh`` is not a :class:`Mesh`, has no faces, or ``keep_uvs`` is set and it has no UVs.
    OptionError
        An option is out of range, or the charts cannot fit into the atlas at this padding.

    Notes
    -----
    UVs follow the README's conventions: origin bottom-left, v up, so that row 0 of an image (v = 1) is
    xatlas's atlas row 0. Texel ``(i, j)`` (column, row from the top) covers ``u`` in
    ``[i, i + 1] / resolution`` and ``v`` in ``[1 - (j + 1) / resolution, 1 - j / resolution]``.

    Given a resolution but no density, xatlas estimates a density and lets its atlas grow past the
    resolution (padding then shrinks when it is scaled down). ``unwrap`` always packs into exactly
    ``resolution`` x ``resolution``: it packs the charts once at a density estimated from the surface area
    (the preset's ``fill * resolution / sqrt(area)``), packs them again (charts kept) smaller until they fit
    and, per the preset, larger while they still fit. Utilization is therefore about the square of the
    final fill and is limited by the longest chart, which must fit across the atlas.

    tangentkit's packer (``"balanced"``, ``"fast"``): every chart is scaled so that its UV area is its
    surface area (one density for all), turned so that its convex hull's smallest box lies on the axes,
    and described per texel column by the range of rows its triangles touch (and per row by the range of
    columns), grown by ``padding`` in the 8 directions. Charts, longest first, go on a skyline as wide as the
    atlas (the padding may hang over its border), each in the quarter turn and place where its top ends
    lowest. A grown column is one solid range, so no two charts' grown texels meet: the padding holds texel
    by texel. Without ``texels_per_unit`` the search packs on cells of 4 texels (every cell holding a
    touched texel is taken; ``ceil(padding / 4)`` cells of padding), which costs ~16x less; above 30k
    faces ``balanced`` then tries slightly denser packs on 2- and 1-texel cells. On the skyline a chart's
    holes and the room under another chart's overhang stay empty; ``balanced`` then tries denser packs
    that fill them: each chart described per column by the runs of rows its triangles touch, the atlas by
    the runs already taken, a chart going where its top ends lowest with none of its runs meeting a taken
    one (into another chart's hole or notch where it fits; the padding holds as on the skyline). ``fast``
    keeps the skyline (a gap-filling pack costs ~10x more). xatlas packs ``quality`` and ``keep_uvs``: without a density, its
    packs run on cells of 4 (or 2) texels when that leaves at least 256 cells per side; packs leave out
    xatlas's bilinear ring: its chart raster already holds every texel a triangle touches.

    tangentkit's charts (``"balanced"``, ``"fast"``; xatlas's are used with ``keep_uvs``,
    ``max_chart_area`` or ``max_boundary_length``, which are xatlas's options): charts grow from the
    flattest faces, a face joining while its normal stays within the cone of the chart's mean normal
    (normals averaged with their neighbours across edges under 45 degrees, so scan noise does not cut
    slivers and sharp features keep their edges), round rather than long; their staircase boundaries are
    straightened, charts of fewer than 8 faces join a neighbour whose plane takes them, and every seam
    therefore runs where the surface turns: along sharp edges and high curvature, never across a flat or
    smoothly curved region for any other reason. Each chart is projected onto the plane of its mean
    normal (flip-free: every face's normal has a positive component along it; a face that would not
    becomes a chart of its own) and, for ``"balanced"``, unless flat (every normal within 0.8 degrees of its
    axis), relaxed towards its least-squares conformal map with two vertices pinned (a developable chart of
    64 faces or more, such as a cylinder's side, starts from its unfolding, which already is that map); a
    chart whose relaxed map would fold keeps its projection.

    Vertices are split only where a new seam runs: output vertices are (input vertex, chart) pairs.
    Without ``keep_uvs``, input vertices with the same position, normal and colour are one input vertex
    first (the first of them): what kept them apart were the old UVs, so a file split at its old seams or
    at every corner (ZBrush's OBJ) does not come out as triangles that share no vertex.
    Normals and colours go with their vertex; the parts (``parts``, ``part_names``: OBJ objects, glTF
    nodes, the ``X_low`` names of bake groups) stay, per face. Tangents and the texture are dropped
    (they depend on the old UVs); vertices not used by any face are dropped.
    xatlas does not orient charts consistently: some of its charts are mirrored (MikkTSpace gives w = -1
    there); tangentkit's charts are never mirrored.

    Degenerate faces (a repeated vertex, or zero area relative to the mesh's size) are not parametrized:
    each of their corners becomes its own vertex and all three sit on one UV point, the UV of a chart
    vertex of the same input vertex when there is one (so the face lies in a neighbouring chart), else
    (0, 0). They cover no texel. They are counted in ``degenerate_faces`` and reported by one
    :class:`~tangentkit.DegenerateGeometryWarning`.

    The stretch figures follow the singular-value view of a parametrization's Jacobian of Sander et al.
    (2001) and skip degenerate faces.

    References
    ----------
    .. [1] J. Young, "xatlas", https://github.com/jpcy/xatlas (chart segmentation after Sander et al.
       2002, LSCM parametrization after Lévy et al. 2002, and packing).
    .. [3] B. Lévy, S. Petitjean, N. Ray, J. Maillot, "Least squares conformal maps for automatic texture
       atlas generation", SIGGRAPH 2002.
    .. [2] P. V. Sander, J. Snyder, S. J. Gortler, H. Hoppe, "Texture mapping progressive meshes",
       SIGGRAPH 2001.

    Examples
    --------
    >>> import numpy as np, tangentkit
    >>> square = tangentkit.Mesh([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], [[0, 1, 2], [0, 2, 3]])
    >>> result = tangentkit.unwrap(square, resolution=64, padding=2)
    >>> result.charts, bool((result.mesh.uvs >= 0).all() and (result.mesh.uvs <= 1).all())
    (1, True)
    """
    started = time.perf_counter()
    options = _check_options(mesh, resolution, padding, texels_per_unit, max_chart_area, max_boundary_length, preset, keep_uvs)

    with _progress_bar(3, "unwrap", enabled=progress, unit="phase") as bar:
        boxed = _boxed(mesh.positions)
        degenerate = _degenerate_faces(mesh.positions, mesh.faces, boxed[2])
        # every figure below is computed in these units (centred, median edge 1), so that a mesh sized
        # 1e300 or 1e-300 unwraps like one sized 1; only texels_per_unit is converted back
        center, scale, unit = _unit_positions(mesh.positions, mesh.faces[~degenerate], boxed)
        positions32 = unit.astype(np.float32)
        good = np.flatnonzero(~degenerate)
        surface = _areas(unit, mesh.faces[good]).sum() if good.size else 0.0
        from ._charts import _weld

        geometry = _Units(unit, scale, _weld(unit))  # one id per position: charts and seams
        if not keep_uvs:
            mesh = _merged(mesh, geometry.weld)
        if good.size == 0 or surface <= 0.0:
            bar.update(3)
            return _finish(mesh, geometry, np.empty(0, np.int64), np.zeros((0, 2)), np.zeros((0, 3), np.int64), good, degenerate, 0, options, started)

        tier = _tier(preset, good.size)
        # the user's charts (keep_uvs) and xatlas's chart limits need xatlas's charting
        own = tier.get("charts") if not keep_uvs and max_chart_area is None and max_boundary_length is None else None
        bar.set_postfix_str("charts")
        faces = mesh.faces[good]
        user_density = None if texels_per_unit is None else float(texels_per_unit) * scale
        if own:
            from . import _charts

            # on float32-rounded positions, as xatlas gets them: the last bits of unwrap's units differ between
            # a mesh and the same mesh scaled by 1e300, and the conformal relaxation's stopping test (and so the
            # packer's discrete choices) would amplify them
            positions64 = positions32.astype(np.float64)
            layout = _charts.chart_mesh(positions64, faces, weld=geometry.weld, **own)
            bar.update(1)
            bar.set_postfix_str("pack")
            texels = _pack_own(layout, positions64, faces, resolution, padding, rotate, user_density, tier, texels_per_unit)
            bar.update(1)
            bar.set_postfix_str("attributes")
            uv = texels / resolution
            vertex_chart = np.zeros(len(layout.vertex_map), dtype=np.int64)
            vertex_chart[layout.faces.reshape(-1)] = np.repeat(layout.face_charts, 3)
            if texels_per_unit is not None:
                _check_density(geometry, mesh.faces, layout.vertex_map, uv, layout.faces, good, vertex_chart, resolution, texels_per_unit)
            result = _finish(mesh, geometry, layout.vertex_map, uv, layout.faces, good, degenerate, layout.charts, options, started, vertex_chart)
            bar.update(1)
            return result

        import xatlas

        chart_options = xatlas.ChartOptions()
        for name, value in tier.get("xatlas", {}).items():
            setattr(chart_options, name, value)
        if max_chart_area is not None:
            chart_options.max_chart_area = float(max_chart_area * surface)
        if max_boundary_length is not None:
            chart_options.max_boundary_length = float(max_boundary_length * math.sqrt(surface))
        chart_options.use_input_mesh_uvs = bool(keep_uvs)
        atlas = xatlas.Atlas()
        vertices, piece_faces = np.unique(faces, return_inverse=True)
        piece_faces = piece_faces.reshape(-1, 3)
        extra = {"uvs": np.ascontiguousarray(mesh.uvs[vertices], dtype=np.float32)} if keep_uvs else {}
        if mesh.normals is not None:
            extra["normals"] = np.ascontiguousarray(mesh.normals[vertices], dtype=np.float32)
        atlas.add_mesh(np.ascontiguousarray(positions32[vertices]), np.ascontiguousarray(piece_faces, dtype=np.uint32), **extra)
        pieces = [(vertices, None, np.arange(good.size))]

        # without a density of the user's, the packs that search for one run on the coarse grid
        grid = _Grid(resolution, padding, 1 if user_density is not None else _coarse_factor(resolution))
        fill = tier["fill"]
        density = user_density if user_density is not None else fill * resolution / math.sqrt(surface)
        atlas.generate(chart_options, _pack_options(xatlas, grid, density, rotate))
        bar.update(1)

        bar.set_postfix_str("pack")
        charted = _gather(atlas, pieces)
        atlas, charted, grid = _fit(xatlas, atlas, charted, positions32, grid, density, rotate, user_density, tier["search"], texels_per_unit, tier.get("refine"))
        bar.update(1)

        bar.set_postfix_str("attributes")
        corner_vertex, indices, uvs, vertex_chart = charted
        # xatlas's texels are grid cells of ``grid.factor`` atlas texels each
        texels = uvs.astype(np.float64) * (atlas.width, atlas.height) * grid.factor
        uv = np.empty_like(texels)
        uv[:, 0] = texels[:, 0] / resolution
        uv[:, 1] = 1.0 - texels[:, 1] / resolution
        if texels_per_unit is not None:
            _check_density(geometry, mesh.faces, corner_vertex, uv, indices, good, vertex_chart, resolution, texels_per_unit)
        result = _finish(mesh, geometry, corner_vertex, uv, indices.astype(np.int64), good, degenerate, int(atlas.chart_count), options, started, vertex_chart)
        bar.update(1)
    return result


# ----------------------------------------------------------------------------------------------------
# validation


def _check_options(mesh, resolution, padding, texels_per_unit, max_chart_area, max_boundary_length, preset, keep_uvs) -> dict:
    if not isinstance(mesh, Mesh):
        raise MeshError(f"mesh must be a tangentkit.Mesh, got {type(mesh).__name__}")
    if mesh.n_faces == 0:
        raise MeshError("cannot unwrap a mesh with no faces")
    if keep_uvs and mesh.uvs is None:
        raise MeshError("keep_uvs=True needs a mesh with uvs, and this mesh has none")
    check_atlas_size(resolution, padding)
    if texels_per_unit is not None and not (_real(texels_per_unit) and 0 < texels_per_unit < math.inf):
        raise OptionError(f"texels_per_unit must be a positive number, got {texels_per_unit!r}")
    if max_chart_area is not None and not (_real(max_chart_area) and 0 < max_chart_area <= 1):
        raise OptionError(f"max_chart_area must be a fraction of the surface area in (0, 1], got {max_chart_area!r}")
    if max_boundary_length is not None and not (_real(max_boundary_length) and 0 < max_boundary_length < math.inf):
        raise OptionError(f"max_boundary_length must be a positive number, got {max_boundary_length!r}")
    if preset not in PRESETS:
        raise OptionError(f"preset must be one of {', '.join(map(repr, PRESETS))}, got {preset!r}")
    return {"resolution": int(resolution), "padding": int(padding)}


def check_atlas_size(resolution, padding, *, what=("resolution", "padding")) -> None:
    """Raise OptionError unless 1 <= resolution <= LARGEST_RESOLUTION and 0 <= padding <= LARGEST_PADDING,
    with 2 * padding + 1 <= resolution. ``what``: the names the message gives them (the CLI's options)."""
    for name, value, low, high in ((what[0], resolution, 1, LARGEST_RESOLUTION), (what[1], padding, 0, LARGEST_PADDING)):
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or value < low:
            kind = "a positive integer" if low else "a non-negative integer"
            raise OptionError(f"{name} must be {kind}, got {value!r}")
        if value > high:
            why = "the packer's bitmaps of a larger atlas need gigabytes" if name == what[0] else "wider gutters are no longer padding"
            raise OptionError(f"{name} must be at most {high} ({why}), got {value!r}")
    if 2 * padding + 1 > resolution:
        raise OptionError(f"padding {padding} leaves no texel for charts in a {resolution}-texel atlas: need 2 * padding + 1 <= resolution")


def _tier(preset: str, faces: int) -> dict:
    """The preset's settings for a mesh of ``faces`` faces: its first tier that covers them."""
    for most, settings in PRESETS[preset]:
        if most is None or faces <= most:
            return settings
    raise AssertionError(f"preset {preset!r} has no tier for {faces} faces")  # the last tier is open


def _real(value) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool) and math.isfinite(value)


# ----------------------------------------------------------------------------------------------------
# xatlas


def _unit_positions(positions: np.ndarray, faces: np.ndarray, boxed=None):
    """(center, scale, positions in units of ``scale`` about ``center``), float64; xatlas takes them as float32.

    Centred, so float32 stays exact far from the origin; in units of the median edge length, because
    xatlas's tolerances are absolute (measured on subdivided Suzanne, a unit bounding box gives twice the
    charts in more time than the native size) and the median edge makes the result the same at any size
    and triangle count. The bounding box is taken out first, so that edge lengths of a mesh sized 1e300
    (whose squares overflow) or 1e-300 (which underflow) are computed at size 1. ``boxed``: _boxed's
    (center, extent, positions), when the caller has them.
    """
    center, extent, boxed = _boxed(positions) if boxed is None else boxed
    from . import _chart_kernels

    lengths = _chart_kernels.edge_lengths(boxed, np.ascontiguousarray(faces, dtype=np.int64))
    lengths = lengths[lengths > 0]
    median = _median(lengths) if lengths.size else 1.0
    return center, extent * median, boxed / median


def _median(values: np.ndarray) -> float:
    """np.median of a non-empty 1-d array (the mean of the two middle values of an even count), by one partition."""
    half = len(values) // 2
    if len(values) % 2:
        return float(np.partition(values, half)[half])
    parted = np.partition(values, (half - 1, half))
    return float((parted[half - 1] + parted[half]) / 2)


def _xatlas_positions(positions: np.ndarray, faces: np.ndarray):
    """(center, scale, float32 positions) as unwrap hands them to xatlas (see _unit_positions)."""
    center, scale, unit = _unit_positions(positions, faces)
    return center, scale, np.ascontiguousarray(unit, dtype=np.float32)


@dataclass(frozen=True)
class _Units:
    """The mesh's positions in unwrap's units (``_unit_positions``), the length of one unit, and one id per position."""

    positions: np.ndarray
    scale: float
    weld: np.ndarray


@dataclass(frozen=True)
class _Grid:
    """The grid xatlas packs on: cells of ``factor`` x ``factor`` atlas texels.

    A chart that touches an atlas texel touches the cell that holds it, so charts packed on cells with
    ``ceil(padding / factor)`` cells of padding keep at least ``padding`` texels apart in the atlas. A pack
    costs about the number of cells, so a factor of 4 makes it ~10x cheaper; the price is that charts sit
    on, and are padded in, whole cells (a few texels per chart side).
    """

    resolution: int
    padding: int
    factor: int

    @property
    def cells(self) -> int:
        return self.resolution // self.factor

    @property
    def cell_padding(self) -> int:
        return -(-self.padding // self.factor)


def _coarse_factor(resolution: int) -> int:
    """Cell size for the density search: the largest of 4, 2, 1 that leaves at least _MIN_CELLS cells."""
    for factor in (4, 2):
        if resolution // factor >= _MIN_CELLS:
            return factor
    return 1


def _pack_options(xatlas, grid, density, rotate):
    """PackOptions for ``density`` in atlas texels per unit, on the grid's cells."""
    options = xatlas.PackOptions()
    options.resolution = int(grid.cells)
    options.padding = int(grid.cell_padding)
    options.texels_per_unit = float(density / grid.factor)
    # xatlas rasterizes charts conservatively (every texel a triangle touches), which is all the padding
    # guarantee needs; its bilinear ring (bilinear=True) adds a texel per chart side, a whole cell per side on
    # the coarse grid. Measured without it (4-texel cells, padding 4): utilization 0.562 -> 0.597 on Suzanne
    # 1k (99 charts), 0.519 -> 0.569 on Suzanne 16k (289 charts), packs 10-30% cheaper
    options.bilinear = False
    options.blockAlign = False
    options.bruteForce = False
    options.rotate_charts = bool(rotate)
    options.rotate_charts_to_axis = bool(rotate)
    return options


def _gather(atlas, pieces):
    """The charted mesh of all of ``atlas``'s meshes as one: (input vertex of every output vertex, faces in
    input order, UVs as the binding gives them (fractions of the atlas), chart of every vertex, -1 if none).

    ``pieces``: per mesh of the atlas, (input vertex of each of its vertices, -, its faces' rows in the input).
    """
    vertex_map, indices, uvs, charts = [], [], [], []
    rows = []
    offset = 0
    for index, (vertices, _, face_rows) in enumerate(pieces):
        xref, faces, uv = atlas.get_mesh(index)
        chart = atlas.get_mesh_vertex_assignment(index)[1].astype(np.int64)
        chart[chart == _UNASSIGNED] = -1
        vertex_map.append(vertices[xref.astype(np.int64)])
        indices.append(faces.astype(np.int64) + offset)
        uvs.append(uv)
        charts.append(chart)
        rows.append(face_rows)
        offset += len(xref)
    order = np.empty(sum(len(r) for r in rows), dtype=np.int64)
    order[np.concatenate(rows)] = np.arange(len(order))
    return (np.concatenate(vertex_map).astype(np.int64), np.concatenate(indices)[order],
            np.concatenate(uvs), np.concatenate(charts))


def _fit(xatlas, atlas, charted, positions32, grid, density, rotate, user_density, search, user_value, refine=None):
    """Return the atlas (one page of exactly ``grid.cells`` squared), its charted mesh (see _gather), and its grid.

    The charts of ``atlas`` are packed again (kept as they are) at smaller densities until they fit one
    page, then, without a user density, up to ``search`` more times to find a larger density that fits:
    first scaled by the room left free, then by bisection. ``refine`` (the tier's, optional): passes of
    (factor, steps), each packing on cells of ``factor`` texels at the found density times each of
    ``steps``; the densest pack that fits is kept (a fit is not monotone in the density, so every step
    that would be denser than the best so far is tried).
    """
    resolution, padding = grid.resolution, grid.padding
    if user_density is not None and atlas.atlas_count > 1:
        raise OptionError(
            f"texels_per_unit={user_value!r} does not fit: the charts need {atlas.atlas_count} atlases of "
            f"{resolution}x{resolution}; lower texels_per_unit or raise resolution"
        )
    if user_density is not None or (atlas.atlas_count == 1 and search == 0):
        return atlas, charted, grid

    first_map, first_indices, first_uvs, _ = charted
    chart_positions = positions32[first_map]
    chart_faces = np.ascontiguousarray(first_indices, dtype=np.uint32)
    chart_uvs = np.ascontiguousarray(first_uvs, dtype=np.float32)
    chart_options = xatlas.ChartOptions()
    chart_options.use_input_mesh_uvs = True

    def pack(value, on=grid):
        packed = xatlas.Atlas()
        packed.add_mesh(chart_positions, chart_faces, uvs=chart_uvs)
        packed.generate(chart_options, _pack_options(xatlas, on, value, rotate))
        return packed

    # a repack is one mesh, the chart mesh: its vertices are first_map's, its faces all rows in order
    as_input = [(first_map, None, np.arange(len(chart_faces)))]

    def result(packed):
        return _gather(packed, as_input)

    best = (atlas, density, charted) if atlas.atlas_count == 1 else None
    too_large = None if best else density
    value = density
    shrinks = 0
    while best is None:
        shrinks += 1
        if shrinks > _MAX_SHRINKS:
            raise OptionError(
                f"the {atlas.chart_count} charts do not fit into a {resolution}x{resolution} atlas with padding {padding}; "
                f"raise resolution or lower padding"
            )
        value *= 0.9
        packed = pack(value)
        if packed.atlas_count == 1:
            best = (packed, value, result(packed))
        else:
            too_large = value
    for _ in range(search):
        if too_large is None:
            # grow by the room the packed charts left free (xatlas fills the atlas from one corner), and at
            # least by _STEP: a full page at one density says little about the next, xatlas places charts anew
            uvs = best[2][2]
            used = max(float(uvs[:, 0].max()) * best[0].width, float(uvs[:, 1].max()) * best[0].height) + grid.cell_padding
            value = best[1] * max(0.98 * grid.cells / used, _STEP)
        else:
            if too_large / best[1] < 1.01:
                break
            value = (best[1] + too_large) / 2
        packed = pack(value)
        if packed.atlas_count == 1:
            best = (packed, value, result(packed))
        else:
            too_large = value
    final, found, final_charted = best
    chosen, grid_found = found, grid
    for factor, steps in refine or ():
        if factor >= grid.factor:
            continue
        finer = _Grid(resolution, padding, factor)
        for step in steps:
            if found * step < chosen:
                continue  # a denser pack already fits
            packed = pack(found * step, finer)
            if packed.atlas_count == 1:
                final, final_charted, chosen, grid_found = packed, result(packed), found * step, finer
    return final, final_charted, grid_found


def _pack_own(layout, positions, faces, resolution, padding, rotate, user_density, tier, user_value):
    """Atlas texels (x right, y up) of tangentkit's charts packed by ``_pack`` into exactly resolution^2.

    Each chart is first scaled so that its UV area is its surface area (``positions[faces]``: the faces'
    corners in unwrap's units), so one density in texels per unit holds for every chart.
    """
    from . import _pack

    uv_area = np.bincount(layout.face_charts, _areas(layout.uvs, layout.faces), minlength=layout.charts)
    surface = np.bincount(layout.face_charts, _areas(positions, faces), minlength=layout.charts)
    factor = np.sqrt(np.divide(surface, uv_area, out=np.ones_like(surface), where=uv_area > 0))
    vertex_chart = np.zeros(len(layout.uvs), dtype=np.int64)
    vertex_chart[layout.faces.reshape(-1)] = np.repeat(layout.face_charts, 3)
    # rounded to float32: the packer's choices are discrete (which texels a chart touches), and the last
    # bits of unwrap's units differ between a mesh and the same mesh scaled by 1e300; float32 hides them
    uvs = (layout.uvs * factor[vertex_chart, None]).astype(np.float32).astype(np.float64)
    packed = _pack.pack(uvs, layout.faces, layout.face_charts, layout.charts, resolution, padding, rotate=rotate,
                        density=user_density, fill=tier["fill"], search=tier["search"],
                        factor=min(tier.get("cells", 1), _coarse_factor(resolution)), refine=tier.get("refine", ()),
                        orders=tier.get("orders", (0, 2)), polish=tier.get("polish", ()), outline=layout.outline,
                        gaps=tier.get("gaps", ()), gap_orders=tier.get("gap_orders", ()))
    if packed.fits:
        return packed.texels
    if user_density is None:
        raise OptionError(
            f"the {layout.charts} charts do not fit into a {resolution}x{resolution} atlas with padding {padding}; "
            f"raise resolution or lower padding"
        )
    if packed.largest > resolution:
        raise OptionError(
            f"texels_per_unit={user_value!r} does not fit: a chart would be larger than the {resolution}x{resolution} "
            f"atlas (it fits at {user_value * resolution / packed.largest:.4g}); lower texels_per_unit or raise resolution"
        )
    raise OptionError(
        f"texels_per_unit={user_value!r} does not fit: the charts need {packed.pages} atlases of "
        f"{resolution}x{resolution}; lower texels_per_unit or raise resolution"
    )


def _merged(mesh: Mesh, weld: np.ndarray) -> Mesh:
    """``mesh`` with each corner on the first vertex of its position, normal and colour (those present).

    An unwrap replaces the UVs (and drops the tangents) that kept such vertices apart: a file split at its
    old UV seams, or at every corner (ZBrush's OBJ), would otherwise come out as triangles that share no
    vertex. Vertices that differ in normal or colour stay apart. ``weld``: unwrap's ids per position (a
    mesh with no position twice is returned as it is, without comparing).
    """
    if weld.size == 0 or int(weld.max()) + 1 == mesh.n_vertices:
        return mesh
    from .tangents import _weld_first

    first = _weld_first(*[c for c in (mesh.positions, mesh.normals, mesh.colors) if c is not None])
    if (first == np.arange(mesh.n_vertices)).all():
        return mesh
    return mesh.replace(faces=first[mesh.faces])


def _check_density(geometry, input_faces, corner_vertex, uv, indices, good, vertex_chart, resolution, texels_per_unit) -> None:
    """Raise if xatlas scaled a chart down to fit the atlas (it does so silently for a given density)."""
    chart = vertex_chart[indices[:, 0]]
    keep = chart >= 0
    surface = np.bincount(chart[keep], _areas(geometry.positions, input_faces[good[keep]]))
    uv_area = np.bincount(chart[keep], _areas(uv, indices[keep]), minlength=len(surface))
    measured = resolution * np.sqrt(uv_area[surface > 0] / surface[surface > 0]) / geometry.scale
    if measured.size and measured.min() < 0.95 * texels_per_unit:
        raise OptionError(
            f"texels_per_unit={texels_per_unit!r} does not fit: a chart would be larger than the "
            f"{resolution}x{resolution} atlas (it fits at {measured.min():.4g}); lower texels_per_unit or raise resolution"
        )


# ----------------------------------------------------------------------------------------------------
# geometry


def _face_areas(corners: np.ndarray) -> np.ndarray:
    """Areas of triangles ``(m, 3, 3)`` or ``(m, 3, 2)``."""
    corners = np.asarray(corners, dtype=np.float64)
    return _areas(corners.reshape(-1, corners.shape[2]), np.arange(3 * len(corners)).reshape(-1, 3))


def _areas(points: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Areas of the triangles ``faces`` (m, 3) on ``points`` (n, 2) or (n, 3), in one kernel (no corner copies)."""
    from . import _chart_kernels

    return _chart_kernels.triangle_areas(np.ascontiguousarray(points, dtype=np.float64), np.ascontiguousarray(faces, dtype=np.int64))


def _boxed(positions: np.ndarray):
    """(center, extent, positions about the bounding box's centre in units of its largest side), float64.

    Halves first, so that a box whose corners are near the largest float does not overflow; a box of no
    size (or not finite) has extent 1.
    """
    from . import _chart_kernels

    positions = np.ascontiguousarray(positions, dtype=np.float64)
    low, high = _chart_kernels.bounds(positions) if len(positions) else (np.zeros(3), np.zeros(3))
    center = low / 2 + high / 2
    extent = float((high / 2 - low / 2).max()) * 2
    if not (extent > 0 and math.isfinite(extent)):
        extent = 1.0
    return center, extent, (positions - center) / extent


def _degenerate_faces(positions, faces, boxed=None) -> np.ndarray:
    """Faces with a repeated vertex or an area below 1e-12 of the bounding box's largest side squared.

    ``boxed``: the positions as _boxed gives them, when the caller has them.
    """
    repeated = (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (faces[:, 2] == faces[:, 0])
    area = _areas(_boxed(positions)[2] if boxed is None else boxed, faces)
    return repeated | ~(area > 1e-12)


def _stretch(positions, faces, uvs) -> tuple[float, float]:
    """Area and angle stretch (see UnwrapResult) of the faces with positive surface and UV area."""
    from . import _chart_kernels

    area, angle, counted = _chart_kernels.stretch(np.ascontiguousarray(positions, dtype=np.float64), np.ascontiguousarray(faces, dtype=np.int64),
                                                  np.ascontiguousarray(uvs, dtype=np.float64))
    return (float(area), float(angle)) if counted else (1.0, 1.0)


def seam_length(positions, faces, corner_uvs, *, weld=None) -> float:
    """Seam length of a UV layout: the 3D length of the edges whose faces have different UVs, over sqrt(area).

    Parameters
    ----------
    positions : (n, 3) float64
        Vertex positions; vertices with bit-identical positions are one vertex here, so a seam already
        split in the input counts when its two sides get different UVs.
    faces : (m, 3) int64
    corner_uvs : (m, 3, 2) float
        UV of every corner (corner ``j`` of face ``i`` is ``corner_uvs[i, j]``).
    weld : (n,) int64, optional
        The same id for vertices with one position (the caller may have it); computed when not given.

    Returns
    -------
    float
        Sum over the edges shared by two or more faces, of the edge's length where not all of those
        faces give both of its ends the same UVs; divided by the square root of the surface area, so it
        does not depend on the mesh's units. Border edges are not seams.
    """
    positions = np.asarray(positions, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    corner_uvs = np.asarray(corner_uvs, dtype=np.float64)
    if len(faces) == 0:
        return 0.0
    # scale first: lengths and areas of a mesh sized 1e300 or 1e-300 stay finite
    low, high = positions.min(axis=0), positions.max(axis=0)
    extent = float((high - low).max()) or 1.0
    p = (positions - (low + high) / 2) / extent
    if weld is None:
        from ._charts import _weld

        weld = _weld(p)
    weld = np.asarray(weld, dtype=np.int64).reshape(-1)
    flat = np.ascontiguousarray(corner_uvs.reshape(-1, 2))
    return _seams(p, weld, faces, flat, np.arange(3 * len(faces)).reshape(-1, 3), _areas(p, faces).sum())


def _seams(positions, weld, faces, uvs, uv_faces, area) -> float:
    """seam_length's sum over sqrt(area), given the positions' weld ids, the faces' UVs (uvs[uv_faces]) and their area."""
    if not area > 0:
        return 0.0
    from . import _chart_kernels

    # one point per welded id, and the edges' UVs compared as the faces see them
    points = np.empty((int(weld.max()) + 1, 3))
    points[weld] = positions
    length = _chart_kernels.seam_sum(points, np.ascontiguousarray(weld[faces]), np.ascontiguousarray(uvs, dtype=np.float64),
                                     np.ascontiguousarray(uv_faces, dtype=np.int64))
    return float(length / math.sqrt(area))


def _finish(mesh, geometry, corner_vertex, uv, indices, good, degenerate, charts, options, started, vertex_chart=None) -> UnwrapResult:
    """Assemble the output mesh: charted faces from xatlas, degenerate ones collapsed onto one UV point."""
    m = mesh.n_faces
    faces = np.empty((m, 3), dtype=np.int64)
    faces[good] = indices
    if vertex_chart is None:
        vertex_chart = np.full(len(corner_vertex), -1, dtype=np.int64)
    charted = vertex_chart >= 0
    face_charts = np.full(m, -1, dtype=np.int64)
    face_charts[good] = vertex_chart[indices[:, 0]] if good.size else -1
    # faces xatlas left out (it has its own, float32, idea of degenerate) join ours
    dropped = good[~charted[indices].all(axis=1)] if good.size else good
    collapsed = degenerate.copy()
    collapsed[dropped] = True
    face_charts[collapsed] = -1
    vertex_map = [corner_vertex]
    uvs = [uv]
    lost = np.flatnonzero(collapsed)
    if lost.size:
        # anchor: a charted output vertex of the face's first corner that has one
        anchor_of_input = np.full(mesh.n_vertices, -1, dtype=np.int64)
        charted_vertices = np.flatnonzero(charted)
        used = np.zeros(len(corner_vertex), dtype=bool)
        keep = ~collapsed
        used[faces[keep].reshape(-1)] = True
        charted_vertices = charted_vertices[used[charted_vertices]]
        anchor_of_input[corner_vertex[charted_vertices[::-1]]] = charted_vertices[::-1]
        corners = mesh.faces[lost]
        anchors = anchor_of_input[corners]
        point = np.zeros((lost.size, 2))
        has = anchors >= 0
        first = np.argmax(has, axis=1)
        found = has.any(axis=1)
        point[found] = uv[anchors[found, first[found]]]
        start = len(corner_vertex)
        faces[lost] = start + np.arange(3 * lost.size).reshape(-1, 3)
        vertex_map.append(corners.reshape(-1))
        uvs.append(np.repeat(point, 3, axis=0))
    vertex_map = np.concatenate(vertex_map)
    uvs = np.concatenate(uvs)
    # drop vertices no face uses (xatlas's vertices of faces it left out), keeping the others' order
    used = np.zeros(len(vertex_map), dtype=bool)
    used[faces.reshape(-1)] = True
    if not used.all():
        faces = (np.cumsum(used) - 1)[faces]
        vertex_map, uvs = vertex_map[used], uvs[used]
    vertex_map = vertex_map.astype(np.int64)
    uvs = np.clip(uvs, 0.0, 1.0)
    # per-vertex attributes go with their vertex (a vertex split at a seam keeps its normal and colour);
    # faces keep their order, so the parts (bake groups, OBJ objects) stay as they were
    normals = None if mesh.normals is None else mesh.normals[vertex_map]
    colors = None if mesh.colors is None else mesh.colors[vertex_map]
    out = Mesh(
        mesh.positions[vertex_map], faces, normals=normals, uvs=uvs, name=mesh.name, colors=colors,
        color_space=mesh.color_space, parts=mesh.parts, part_names=mesh.part_names,
    )
    resolution = options["resolution"]
    kept = ~collapsed
    surface = _areas(geometry.positions, mesh.faces[kept]).sum() if kept.any() else 0.0
    uv_area = _areas(uvs, faces[kept]).sum() if kept.any() else 0.0
    figures = _Figures(geometry, vertex_map, mesh.faces[kept], faces[kept], uvs, surface)
    count = int(collapsed.sum())
    warn_degenerate(count, "degenerate faces (zero area or a repeated vertex)", "not parametrized, collapsed onto one UV point", stacklevel=4)
    vertex_map.setflags(write=False)
    face_charts.setflags(write=False)
    return UnwrapResult(
        mesh=out,
        vertex_map=vertex_map,
        charts=charts,
        utilization=float(uv_area),
        texels_per_unit=float(resolution * math.sqrt(uv_area / surface) / geometry.scale) if surface > 0 else 0.0,
        face_charts=face_charts,
        degenerate_faces=count,
        resolution=resolution,
        padding=options["padding"],
        seconds=time.perf_counter() - started,
        _figures=figures,
    )


class _Figures:
    """An unwrap's seam length and stretch (:class:`UnwrapResult`), measured on first read, once.

    Holds what they are measured on: unwrap's geometry (its positions in unwrap's units and their weld ids),
    the output's vertex map, the charted faces on the input's and the output's vertices, the UVs and the
    surface area. In unwrap's units (seam_length's own, scaled to the bounding box, differ in the last bits only)."""

    def __init__(self, geometry, vertex_map, input_faces, faces, uvs, surface) -> None:
        self._inputs = (geometry, vertex_map, input_faces, faces, uvs, surface)
        self._values = None
        self._lock = threading.Lock()

    def value(self, name: str) -> float:
        with self._lock:
            if self._values is None:
                geometry, vertex_map, input_faces, faces, uvs, surface = self._inputs
                if len(faces):
                    area, angle = _stretch(geometry.positions[vertex_map], faces, uvs)
                    seams = _seams(geometry.positions, geometry.weld, input_faces, uvs, faces, surface)
                else:
                    area, angle, seams = 1.0, 1.0, 0.0
                self._values = {"seam_length": seams, "area_stretch": area, "angle_stretch": angle}
                self._inputs = None
            return self._values[name]

    def __getstate__(self) -> dict:  # a result sent to another process carries its figures, measured
        self.value("seam_length")
        return {"values": self._values}

    def __setstate__(self, state: dict) -> None:
        self._inputs, self._values, self._lock = None, state["values"], threading.Lock()
