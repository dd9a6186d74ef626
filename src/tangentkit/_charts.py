"""tangentkit's own charting: normal-cone region growing, then a planar or conformal (LSCM) map per chart.

Used by ``unwrap``'s ``balanced`` and ``fast`` presets; xatlas then only packs the charts. Kernels are in
``_chart_kernels``. Positions come in already centred and scaled (``unwrapping._xatlas_positions``'s
units), so every tolerance here is relative to the mesh.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import _chart_kernels as kernels
from . import _overlap_kernels, _pack_kernels

# cosine below which a face, although within its chart's cone, is too tilted for a planar map to keep it
# far from folding over (it becomes a chart of its own)
_MIN_PLANAR_COSINE = 0.05
# a chart whose every face normal is this close to its axis (0.8 degrees) is flat: its projection is its
# conformal map, and the relaxation leaves it out
_FLAT_COSINE = 0.9999
# faces across an edge whose normals agree this well (0.008 degrees) lie in one plane: one flat patch
_SAME_PLANE = 1.0 - 1e-8
# flat patches of this many faces or more are kept whole (two triangles can meet flat by chance on a
# curved surface: measured on the 10k torus, moving one made the seams 0.1% longer)
_FLAT_PATCH = 4
# charts of fewer faces are merged into a neighbour when its plane takes them
_SMALL_CHART = 8
# relative error of an edge's length up to which a chart's unfolding counts as keeping it (developable)
_DEVELOPABLE = 1e-6
# only charts of this many faces are unfolded: a smaller one relaxes in a few steps anyway, and a strip of
# faces with no inner vertex always unfolds (nothing to gain, and its relaxed map would change by rounding)
_DEVELOPABLE_FACES = 64
# faces of conformal relaxation that pay for a thread of their own (a thread costs ~0.1 ms; a 15-step relaxation
# of 2000 faces ~1 ms)
_FACES_PER_THREAD = 2000


@dataclass(frozen=True)
class ChartLayout:
    """Charts of a mesh as a split mesh with UVs in the positions' units.

    Attributes
    ----------
    vertex_map : (n_out,) int64
        Input vertex of every chart vertex; chart vertices are (input vertex, chart) pairs.
    faces : (m, 3) int64
        The input faces, in order, on the chart vertices.
    uvs : (n_out, 2) float64
        Planar or conformal coordinates, in units of the positions (each chart on its own; charts overlap).
    face_charts : (m,) int64
        Chart of every face.
    charts : int
    outline : (m, 3) bool
        Edge k of each face (corner k to k + 1) lies on its chart's outline: no face of the same chart
        across it (a border, a seam, a non-manifold or misoriented edge).
    """

    vertex_map: np.ndarray
    faces: np.ndarray
    uvs: np.ndarray
    face_charts: np.ndarray
    charts: int
    outline: np.ndarray


def chart_mesh(positions, faces, *, cone_degrees: float, conformal: bool, compactness: float = 0.002,
               max_radius: float | None = None, smooth_passes: int = 4, lscm_iterations: int = 200,
               weld=None) -> ChartLayout:
    """Cut ``faces`` into charts whose face normals stay within ``cone_degrees`` of the chart's mean normal.

    Steps: weld vertices by position and find each face's neighbour across each manifold edge (an edge
    with exactly two faces, wound oppositely); grow charts from the flattest faces first, a face joining
    the chart whose cone it fits, nearest-to-axis first with a penalty on the distance to the seed
    (round charts); straighten the staircase boundaries; map every chart by projection onto the plane of
    its mean normal (flip-free: every face's normal has a positive component along it), then, with
    ``conformal``, relax each chart towards its least-squares conformal map (Lévy et al. 2002) with two
    vertices pinned (a developable chart starts from its unfolding, already that map); a chart whose relaxed map folds a triangle keeps its planar map.

    Parameters
    ----------
    positions : (n, 3) float64
        Centred and scaled so that a typical edge is about 1 (``compactness`` is per unit).
    faces : (m, 3) int64
        Non-degenerate faces.
    cone_degrees : float
        Half-angle of the normal cone of a chart.
    conformal : bool
        Relax the planar maps towards conformal ones.
    compactness : float
        Weight, per unit of distance to the seed, of the penalty that keeps charts round.
    max_radius : float, optional
        Largest distance of a face from its chart's seed, in units of sqrt(surface area).
    smooth_passes : int
        Passes of boundary straightening.
    lscm_iterations : int
        Most conjugate-gradient steps of the conformal relaxation.
    weld : (n,) int64, optional
        One id per position (the caller may have it).
    """
    positions = np.ascontiguousarray(positions, dtype=np.float64)
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    m = len(faces)
    weld = _weld(positions) if weld is None else np.asarray(weld, dtype=np.int64)
    normals, areas, centroids = kernels.face_frames(positions, faces)
    adjacency = _adjacency(weld[faces])

    growth = _smoothed_normals(normals, areas, adjacency)
    # seeds: flattest faces first (largest mean cosine to their neighbours)
    flatness = np.einsum("mkj,mj->m", kernels.neighbour_normals(normals, adjacency), normals)
    order = np.argsort(-flatness, kind="stable").astype(np.int64)

    cos_limit = math.cos(math.radians(cone_degrees))
    chart = np.empty(m, dtype=np.int64)
    # max_radius: in units of the square root of the surface area
    reach = math.inf if max_radius is None else float(max_radius) * math.sqrt(float(areas.sum()))
    count = kernels.grow_charts(growth, centroids, adjacency, order, cos_limit, float(compactness), reach, chart)
    axes = kernels.chart_axes(normals, areas, chart, count)
    if smooth_passes:
        kernels.smooth_boundaries(growth, adjacency, chart, kernels.chart_axes(growth, areas, chart, count), cos_limit, int(smooth_passes))
        chart, count = _compact(chart)
        axes = kernels.chart_axes(normals, areas, chart, count)
    # a flat patch (a cylinder's column of quads) split between two charts goes whole to the larger side
    # where that shortens the cut: it no longer jogs a column over
    if kernels.unify_flat_patches(positions, faces, normals, areas, adjacency, chart, axes, cos_limit, _SAME_PLANE, _FLAT_PATCH):
        chart, count = _compact(chart)
        axes = kernels.chart_axes(normals, areas, chart, count)
    # slivers that noise (a scan) or thin features leave join a neighbour whose plane takes them unfolded
    for _ in range(2):
        if not kernels.merge_small(normals, adjacency, chart, count, axes, _SMALL_CHART, _MIN_PLANAR_COSINE):
            break
        chart, count = _compact(chart)
        axes = kernels.chart_axes(normals, areas, chart, count)
    chart, count, axes = _untilted(normals, areas, chart, count, axes)

    # a chart whose map covers some of the plane twice (its outline crosses itself) is split in two, and only
    # the halves are mapped again, until none does (Blender's Suzanne, about the ears; a turn of a ramp)
    corner_uvs = None  # every face's corners in its chart's map (each chart in its own units), (m, 3, 2)
    todo = np.arange(m)  # the faces whose charts are (re)mapped this round: all of them, then the split ones
    for attempt in range(_SPLIT_ROUNDS + _PEEL_ROUNDS + 2):
        labels, sub_chart = kernels.unique_inverse(np.ascontiguousarray(chart[todo]), count)
        sub_adjacency = _among(adjacency, todo)
        mapped = _parametrize(positions, faces[todo], weld, sub_chart, len(labels), axes[labels], normals[todo], sub_adjacency, conformal, lscm_iterations)
        if attempt == 0:
            corner_uvs = mapped[1][mapped[0]]  # every face (todo is all of them): no scatter
        else:
            corner_uvs[todo] = mapped[1][mapped[0]]
        if attempt > _SPLIT_ROUNDS + _PEEL_ROUNDS:
            break  # the last charts left overlapping were cut into single faces, which cannot
        crossing, sub_seeds, peel = _crossing_charts(mapped, sub_chart, len(labels), sub_adjacency)
        if not crossing.any():
            break
        bad = np.zeros(count, dtype=bool)
        bad[labels[crossing]] = True
        changed = bad[chart]
        if attempt < _SPLIT_ROUNDS:
            # split between the two crossing edges' faces (a wrapping fan's two ends where the overlap is at a vertex)
            seeds = np.full((count, 2), -1, dtype=np.int64)
            found = sub_seeds[:, 0] >= 0
            seeds[labels[found]] = todo[sub_seeds[found]]
            count = int(_overlap_kernels.split_in_two(chart, adjacency, centroids, bad, count, seeds))
        else:
            chart = chart.copy()
            if attempt < _SPLIT_ROUNDS + _PEEL_ROUNDS:
                # halving leaves it overlapping (fans wrapping past themselves along a fold): the faces at the
                # overlaps (those fans, or the two crossing edges' faces) become charts of their own
                cut = todo[peel & crossing[sub_chart]]
                chart[cut] = count + np.arange(cut.size)
            else:  # still overlapping after every round: each of its faces becomes a chart of its own
                chart[changed] = count + np.arange(int(changed.sum()))
            chart, count = _compact(chart)
        chart, count, _ = _untilted(normals, areas, chart, count, kernels.chart_axes(normals, areas, chart, count))
        # a half that a tilted face's leaving cut in two is two charts: one map for both pieces could lay one
        # over the other where no outline edge crosses (a conformal map pins two vertices of one piece only)
        count = int(_overlap_kernels.connected_pieces(chart, adjacency, count))
        axes = kernels.chart_axes(normals, areas, chart, count)
        todo = np.flatnonzero(changed)
    corner_out, out_vertex, _ = kernels.split_vertices(faces.reshape(-1), np.repeat(chart, 3), len(positions))
    uvs = np.empty((len(out_vertex), 2))
    uvs[corner_out] = corner_uvs.reshape(-1, 2)  # the corners of one output vertex share its chart's map vertex
    return ChartLayout(
        vertex_map=out_vertex,
        faces=corner_out.reshape(m, 3).astype(np.int64),
        uvs=uvs,
        face_charts=chart,
        charts=int(count),
        outline=_outline(adjacency, chart),
    )


def _untilted(normals, areas, chart, count, axes):
    """(chart, count, axes) with every face too tilted for its chart's plane (after smoothing or a split moved
    the axes) made a chart of its own: the planar map of the others stays flip-free."""
    tilted = np.flatnonzero(kernels.axis_cosines(normals, axes, chart) <= _MIN_PLANAR_COSINE)
    if tilted.size:
        chart = chart.copy()
        chart[tilted] = count + np.arange(tilted.size)
        chart, count = _compact(chart)
        axes = kernels.chart_axes(normals, areas, chart, count)
    return chart, count, axes


_SPLIT_ROUNDS = 8  # at most this many rounds of splitting charts whose map overlaps itself (each halves them)
_PEEL_ROUNDS = 64  # then at most this many rounds of cutting off the faces at the overlaps (a round re-maps only those charts)


def _among(adjacency, subset):
    """The adjacency (m, 3) of the faces ``subset`` only, numbered among them: -1 across to a face outside."""
    return kernels.among(np.ascontiguousarray(adjacency, dtype=np.int64), np.ascontiguousarray(subset, dtype=np.int64))


def _outline(adjacency, chart):
    """(m, 3) bool: edge k of each face lies on its chart's outline (no face of the same chart across it)."""
    return (adjacency < 0) | (chart[np.maximum(adjacency, 0)] != chart[:, None])


def _crossing_charts(mapped, chart, count, adjacency):
    """The charts whose map covers some of the plane twice, (count,) bool: its outline crosses itself, or the
    corners around a vertex span more than a full turn (:mod:`tangentkit._overlap_kernels`); per chart two
    faces to split between, (count, 2), -1 where none (the crossing edges' faces, or a wrapping fan's ends);
    and the faces at the overlaps, (m,) bool."""
    map_faces, uvs = mapped[0], mapped[1]
    outline = _outline(adjacency, chart)
    face, corner = np.nonzero(outline)
    ends = np.stack([map_faces[face, corner], map_faces[face, (corner + 1) % 3]], axis=1)
    edge_chart = chart[face]
    low = np.minimum(uvs[ends[:, 0], 0], uvs[ends[:, 1], 0])
    order = np.lexsort((low, edge_chart))
    seeds = np.full((int(count), 2), -1, dtype=np.int64)
    crossing = _overlap_kernels.crossing_charts(uvs, np.ascontiguousarray(ends[order]), np.ascontiguousarray(edge_chart[order]), np.ascontiguousarray(low[order]), int(count),
                                                np.ascontiguousarray(face[order]), seeds)
    vertex = np.full(int(count), -1, dtype=np.int64)
    over = np.zeros(len(uvs), dtype=bool)
    crowded = _overlap_kernels.crowded_charts(uvs, np.ascontiguousarray(map_faces), chart, int(count), vertex, over)
    # a fan that wraps past itself at the outline: split between its two end faces (those with an outline
    # edge at the vertex), which are the two that overlap
    for c in np.flatnonzero(crowded & (seeds[:, 0] < 0)).tolist():
        ends_faces = np.unique(face[(ends[:, 0] == vertex[c]) | (ends[:, 1] == vertex[c])])
        if ends_faces.size >= 2:
            seeds[c] = ends_faces[0], ends_faces[-1]
    # the faces at the overlaps: the fans about the crowded vertices, and the faces of the crossing edges
    peel = over[map_faces].any(axis=1)
    peel[seeds[crossing & ~crowded].reshape(-1)] = True  # a crossing chart's seeds are its crossing edges' faces
    return crossing | crowded, seeds, peel


def _parametrize(positions, faces, weld, chart, count, axes, normals, adjacency, conformal, lscm_iterations):
    """Every chart's map: (map faces (m, 3), map vertex uvs). Map vertices are (welded vertex, chart) pairs,
    so that vertices the input split at one position get one UV within a chart."""
    m = len(faces)
    corner_chart = np.repeat(chart, 3)
    corner_map, map_welded, map_chart = kernels.split_vertices(weld[faces.reshape(-1)], corner_chart, int(weld.max()) + 1)
    map_vertex = _representatives(weld, map_welded)
    map_positions = positions[map_vertex]
    map_faces = corner_map.reshape(m, 3)
    uvs = _planar(map_positions, axes, map_chart)
    if conformal:
        # a flat chart's projection is already conformal: relax only the charts with a face off their plane
        curved = np.zeros(count, dtype=bool)
        curved[chart[kernels.axis_cosines(normals, axes, chart) < _FLAT_COSINE]] = True
        if curved.any():
            faces_in = np.flatnonzero(curved[chart])
            used, local = kernels.unique_inverse(np.ascontiguousarray(map_faces[faces_in]), len(map_positions))
            # the neighbour of every relaxed face across each edge within its chart, numbered among them
            neighbours = _among(adjacency, faces_in)
            relaxed_chart = chart[faces_in]
            neighbours[(neighbours >= 0) & (relaxed_chart[np.maximum(neighbours, 0)] != relaxed_chart[:, None])] = -1
            relaxed = _conformal(map_positions[used], local.reshape(-1, 3), uvs[used], map_chart[used], chart[faces_in], count,
                                 int(lscm_iterations), neighbours)
            uvs[used] = relaxed
    return map_faces, uvs


def _smoothed_normals(normals, areas, adjacency, *, passes: int = 2, crease_degrees: float = 45.0):
    """Face normals averaged with the neighbours across edges sharper than ``crease_degrees`` left out.

    Charts grow on these: the noise of a scan no longer cuts them into slivers, and sharp features
    (creases above the angle) keep their edges. The planar maps still use the true normals.
    """
    crease = math.cos(math.radians(crease_degrees))
    return kernels.smoothed_normals(np.ascontiguousarray(normals), np.ascontiguousarray(areas), adjacency, int(passes), crease)


def _representatives(weld, welded_ids):
    """An input vertex of every welded id (the first with that position)."""
    first = np.empty(int(weld.max()) + 1, dtype=np.int64)
    first[weld[::-1]] = np.arange(len(weld) - 1, -1, -1)
    return first[welded_ids]


def _weld(positions) -> np.ndarray:
    """Welded id of every vertex: vertices with the same position share one."""
    # rows sorted lexicographically and numbered by run (a merge sort in a kernel): what np.unique(axis=0) gives
    positions = np.ascontiguousarray(positions, dtype=np.float64)
    weld = kernels.weld_ids(positions) if len(positions) else np.zeros(0, dtype=np.int64)
    return weld


def _adjacency(welded_faces) -> np.ndarray:
    """Face across each edge (m, 3); edge k runs from corner k to k + 1. -1 at borders, non-manifold
    edges (three or more faces) and edges whose two faces are wound the same way."""
    welded_faces = np.ascontiguousarray(welded_faces, dtype=np.int64)
    if len(welded_faces) == 0:
        return np.full((0, 3), -1, dtype=np.int64)
    return kernels.face_adjacency(welded_faces, int(welded_faces.max()) + 1)


def _compact(chart):
    """Chart labels renumbered 0 .. count - 1 (some charts may have lost every face)."""
    chart, count = kernels.compact_labels(np.ascontiguousarray(chart, dtype=np.int64))
    return chart, int(count)


def _planar(positions, axes, vertex_chart) -> np.ndarray:
    """Every vertex projected onto the plane through the origin normal to its chart's axis (n, 2)."""
    # the cross products written out (np.cross's seven calls cost more than these on a few charts)
    x, y, z = axes[:, 0], axes[:, 1], axes[:, 2]
    along_x = np.abs(x) < 0.9  # helper (1, 0, 0), else (0, 1, 0)
    zero = np.zeros_like(x)
    first = np.stack([np.where(along_x, zero, -z), np.where(along_x, z, zero), np.where(along_x, -y, x)], axis=1)
    first /= np.linalg.norm(first, axis=1, keepdims=True)
    a, b, c = first[:, 0], first[:, 1], first[:, 2]
    second = np.stack([y * c - z * b, z * a - x * c, x * b - y * a], axis=1)
    first, second = first[vertex_chart], second[vertex_chart]
    return np.stack([np.einsum("ij,ij->i", positions, first), np.einsum("ij,ij->i", positions, second)], axis=1)


def _relax(positions, faces, uvs, pinned, iterations, face_chart, vertex_chart, count) -> None:
    """kernels.lscm_charts of every chart, in place: each chart relaxed on its own, the charts shared among the
    threads (balanced by faces) once there are enough faces to pay for a thread; the same result on any number."""
    from ._executor import local

    pool = local()
    sizes = np.bincount(face_chart, minlength=count)
    charts = np.flatnonzero(sizes)
    threads = min(pool.threads, charts.size, max(1, len(faces) // _FACES_PER_THREAD))
    groups = [[] for _ in range(threads)]
    loads = [0] * threads
    for c in charts[np.argsort(-sizes[charts], kind="stable")].tolist():  # largest first, onto the lightest group
        g = loads.index(min(loads))
        groups[g].append(c)
        loads[g] += int(sizes[c])
    args = (np.ascontiguousarray(positions), np.ascontiguousarray(faces, dtype=np.int64), uvs, pinned, int(iterations), 1e-4,
            np.ascontiguousarray(face_chart, dtype=np.int64), np.ascontiguousarray(vertex_chart, dtype=np.int64), int(count))
    list(pool.map(lambda group: kernels.lscm_charts(*args, np.array(sorted(group), dtype=np.int64)), groups))


def _conformal(positions, faces, planar, vertex_chart, face_chart, count, iterations, neighbours) -> np.ndarray:
    """LSCM relaxation of every chart, each on its own (pinned: each chart's vertices of least and greatest u).

    A developable chart (one that unfolds flat keeping every edge length: a cylinder's side, a cone) starts
    from its unfolding, moved onto the pins: that is already its conformal map, so the relaxation spends
    its steps on the other charts (a 7k-face box and cylinder: 400 steps before, none now).
    ``neighbours`` (m, 3): the face across each edge within the same chart, -1 where none.
    """
    vertex_chart = np.ascontiguousarray(vertex_chart, dtype=np.int64)
    pin_low, pin_high, pinned = kernels.chart_pins(np.ascontiguousarray(planar[:, 0]), vertex_chart, count)
    uvs = planar.copy()
    kernels.unfold_developable(positions, faces, np.ascontiguousarray(neighbours), face_chart, vertex_chart, pin_low, pin_high, uvs, _DEVELOPABLE, _DEVELOPABLE_FACES)
    _relax(positions, faces, uvs, pinned, iterations, face_chart, vertex_chart, count)
    # keep the planar map of every chart in which the relaxed map folds a triangle
    folded = _pack_kernels.signed_areas(uvs, np.ascontiguousarray(faces, dtype=np.int64)) <= 0
    if folded.any():
        bad = np.zeros(count, dtype=bool)
        bad[face_chart[folded]] = True
        revert = bad[vertex_chart]
        uvs[revert] = planar[revert]
    return uvs
