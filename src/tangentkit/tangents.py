"""Per-corner tangent frames: MikkTSpace (the reference algorithm, exactly), Lengyel, analytic.

Every method returns one frame per triangle corner, ``(3m, 4)``: unit xyz and the bitangent sign
``w = +-1`` (bitangent = ``w * cross(normal, tangent)``); corner ``k`` is face ``k // 3``, vertex ``k % 3``.
Nothing is ever written back through the caller's index: a vertex shared by two corners can get two
different frames (a mirrored UV seam, say). :func:`vertex_tangents` re-welds afterwards, sharing a vertex
only where position, normal, UV, tangent and w all agree.

The numba kernels live in ``_tangent_kernels`` (compiled on first use, cached on disk).
"""

from __future__ import annotations

import contextlib
import math

import numpy as np

from ._errors import MeshError, OptionError
from ._validate import float_array, index_array, warn_degenerate
from .mesh import Mesh

__all__ = ["corner_tangents", "vertex_tangents", "weld", "METHODS"]

METHODS = ("mikktspace", "lengyel", "analytic")

# A projected unit vector shorter than this counts as zero (it was parallel to the normal); the numba
# kernels in _tangent_kernels use the same value and relative tests (positions first brought near the
# unit box, see _box), so nothing depends on the mesh's size or position.
_TINY = 1e-12
_PARALLEL_FROM = 20_000  # triangles (or weld rows): below this the kernels run on one thread


def _kernels():
    from . import _tangent_kernels  # imports numba: only when a kernel is needed

    return _tangent_kernels


# ----------------------------------------------------------------------------------------------------
# helpers


def _box(positions: np.ndarray):
    """An anchor and a power-of-two scale that bring ``positions`` near the unit box: ``(positions - anchor) / scale``.

    The scale is the bounding box's size rounded up to a power of two and the anchor is its centre
    rounded to a multiple of 4 scales, so a mesh near the origin keeps its own coordinates (only scaled
    by a power of two, which float arithmetic does exactly). The float32 steps that copy the reference
    then round exactly as the reference does on the caller's coordinates, for any power-of-two scaling,
    and a mesh far from the origin is brought back near it.
    """
    low, high = positions.min(axis=0), positions.max(axis=0)
    extent = float((high - low).max())
    scale = 2.0 ** math.ceil(math.log2(extent)) if extent > 0.0 else 1.0
    grid = 4.0 * scale
    anchor = np.round(0.5 * (low + high) / grid) * grid
    return anchor, scale


def _frozen(array: np.ndarray) -> np.ndarray:
    """A read-only view: the kernels always see read-only inputs, so each compiles for one signature.

    (numba types read-only and writable arrays differently, and a Mesh's arrays are read-only.)
    """
    view = array.view()
    view.setflags(write=False)
    return view


@contextlib.contextmanager
def _threads(work: int):
    """Run the kernels on one thread for small inputs, where starting threads costs more than it saves."""
    if work >= _PARALLEL_FROM:
        yield
        return
    import numba

    previous = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        yield
    finally:
        numba.set_num_threads(previous)


def _uv_box(uvs: np.ndarray):
    """The UV anchor (always zero) and a power-of-two scale for the float32 steps: 1 for UVs within
    ``2**-30 .. 2**30`` of magnitude (the reference's own arithmetic, bit for bit), else the power of
    two that brings the largest magnitude near 1, so tiny and huge UVs keep their float32 resolution."""
    largest = float(np.abs(uvs).max()) if uvs.size else 0.0
    scale = 1.0
    if largest > 0.0 and not 2.0**-30 <= largest <= 2.0**30:
        scale = 2.0 ** math.ceil(math.log2(largest))
    return np.zeros(2), scale


def _unit(vectors: np.ndarray) -> np.ndarray:
    """Rows divided by their length after an exact power-of-two scaling per row (so 1e-300 and 1e300
    long rows normalize like unit ones); zero rows stay zero."""
    largest = np.abs(vectors).max(axis=1, keepdims=True)
    scaled = np.ldexp(vectors, -np.frexp(largest)[1])
    length = np.linalg.norm(scaled, axis=1, keepdims=True)
    return np.divide(scaled, length, out=np.zeros_like(vectors), where=length > 0)


def _weld_first(*columns: np.ndarray) -> np.ndarray:
    """For each row, the index of the first row whose columns are all bit-identical (-0.0 == 0.0).

    ``columns``: up to four float arrays with the same number of rows.
    """
    views = [np.ascontiguousarray(c, dtype=np.float64).reshape(len(c), -1).view(np.uint64) for c in columns]
    rows = views[0].shape[0]
    views += [np.empty((rows, 0), np.uint64)] * (4 - len(views))
    views = [_frozen(view) for view in views]
    with _threads(rows):
        return _kernels().weld_rows(*views)


def _inputs(positions, normals, uvs, faces):
    positions = float_array("positions", positions, 3)
    n = positions.shape[0]
    if normals is None:
        raise MeshError("normals are missing: corner_tangents needs one normal per vertex (Mesh.vertex_normals() makes smooth ones)")
    if uvs is None:
        raise MeshError("uvs are missing: corner_tangents needs one UV per vertex (tangentkit.unwrap makes them)")
    normals = float_array("normals", normals, 3, rows=n)
    uvs = float_array("uvs", uvs, 2, rows=n)
    if faces is None:
        if n % 3:
            raise MeshError(f"without faces, positions must hold 3 rows per triangle, got {n} rows")
        faces = np.arange(n, dtype=np.int64).reshape(-1, 3)
    else:
        faces = index_array("faces", faces, 3, n)
    zero = ~(normals.any(axis=1))
    zero_corners = int(np.count_nonzero(zero[faces.reshape(-1)])) if zero.any() else 0
    return positions, normals, uvs, faces, zero_corners


# ----------------------------------------------------------------------------------------------------
# methods


def _mikktspace(positions, normals, uvs, faces):
    weld_id = _weld_first(positions, normals, uvs)
    out = np.empty((faces.size, 4))
    frozen = [_frozen(a) for a in (positions, normals, uvs, faces)]
    degenerate, fallback = _kernels().mikktspace(*frozen, weld_id, *_box(positions), *_uv_box(uvs), out)
    return out, int(degenerate), int(fallback), weld_id


def _lengyel(positions, normals, uvs, faces):
    """Per-vertex sums of UV-area-weighted dP/du, split by UV orientation, Gram-Schmidt against n."""
    weld_id = _weld_first(positions, normals, uvs)
    out = np.empty((faces.size, 4))
    frozen = [_frozen(a) for a in (positions, normals, uvs, faces)]
    flat, missing = _kernels().lengyel(*frozen, weld_id, *_box(positions), *_uv_box(uvs), out)
    return out, int(flat), int(missing), weld_id


def _project(vectors, normals):
    return vectors - normals * np.einsum("ij,ij->i", vectors, normals)[:, None]


def _fallback_axes(normals):
    """Unit vectors perpendicular to unit ``normals``: the least aligned axis, Gram-Schmidt."""
    axes = np.eye(3)[np.argmin(np.abs(normals), axis=1)]
    return _unit(_project(axes, normals))


def _analytic(positions, normals, uvs, faces, surface):
    from .surfaces import Surface

    if not isinstance(surface, Surface):
        raise OptionError(f"method 'analytic' needs surface=<a tangentkit.surfaces.Surface>, got {type(surface).__name__}")
    corner_uvs = uvs[faces.reshape(-1)]
    frames = surface.tangents(corner_uvs)
    n = _unit(normals[faces.reshape(-1)])
    tangent = _project(frames[:, :3], n)
    missing = ~(np.linalg.norm(tangent, axis=1) > _TINY)
    tangent[missing] = _fallback_axes(n[missing])
    out = np.empty((faces.size, 4))
    out[:, :3] = _unit(tangent)
    # w from the surface's own orientation: constant over a triangle (the first corner decides)
    out[:, 3] = np.repeat(frames[0::3, 3], 3)
    return out, 0, int(missing.sum())


# ----------------------------------------------------------------------------------------------------
# public API


def _warn(degenerate: int, fallback: int, zero_normals: int) -> None:
    """One DegenerateGeometryWarning for everything a call met (nothing when it met nothing)."""
    parts = []
    if degenerate:
        extra = f" and {fallback} corners with no tangent of their own" if fallback else ""
        parts.append((degenerate, f"triangles with zero area, zero UV area or repeated corners{extra}", "they take their neighbours' frames (see corner_tangents Notes)"))
    elif fallback:
        parts.append((fallback, "corners with no tangent of their own (tangents parallel to the normal)", "they get the axis least aligned with the normal, made perpendicular to it"))
    if zero_normals:
        parts.append((zero_normals, "corners with a zero normal", "nothing is projected out of their tangents, as in the MikkTSpace reference"))
    if parts:
        count, what, first = parts[0]
        rest = "".join(f"; {c} {w}: {f}" for c, w, f in parts[1:])
        warn_degenerate(count, what, first + rest, stacklevel=5)


def corner_tangents(positions, normals, uvs, faces=None, *, method="mikktspace", surface=None) -> np.ndarray:
    """Tangent frames per triangle corner.

    Parameters
    ----------
    positions : (n, 3) float array
        Vertex positions (any real dtype; computed in float64).
    normals : (n, 3) float array
        Vertex normals, need not be unit (they are normalized, after an exact power-of-two scaling, so
        any finite length works). A zero normal is degenerate geometry, not an error: see Notes.
    uvs : (n, 2) float array
        Texture coordinates, origin bottom-left, v up.
    faces : (m, 3) int array, optional
        Triangles, counter-clockwise = front. Without it the rows are unindexed corners: rows
        ``3k .. 3k+2`` are triangle ``k`` (and ``n`` must be a multiple of 3).
    method : {"mikktspace", "lengyel", "analytic"}
        ``"mikktspace"``: the reference algorithm (Mikkelsen 2008, ``mikktspace.c``), what Blender, Unity,
        Unreal and glTF viewers compute. ``"lengyel"``: per-vertex sums of each triangle's dP/du
        (weighted by its UV area, kept apart per UV orientation), Gram-Schmidt against the normal.
        ``"analytic"``: the exact dP/du of ``surface`` at each corner's UV.
    surface : tangentkit.surfaces.Surface, optional
        The parametric surface for ``method="analytic"`` (``Plane``, ``UVSphere``, ``Cylinder``, ``Torus``).

    Returns
    -------
    (3m, 4) float64
        Corner ``k`` is face ``k // 3``, vertex ``k % 3``: unit tangent xyz and ``w = +-1``, the
        bitangent being ``w * cross(normal, tangent)``.

    Raises
    ------
    MeshError
        Wrong shapes, indices out of range, NaN or Inf, missing normals or UVs.
    OptionError
        Unknown method, or ``analytic`` without a surface.

    Warns
    -----
    DegenerateGeometryWarning
        Once per call, with the count of triangles that contribute nothing (zero area, zero UV area,
        repeated corners), of corners given a fallback frame and of corners whose normal is zero.

    Notes
    -----
    ``mikktspace`` follows the reference step by step: corners with bit-identical position, normal and
    UV are welded; a triangle with two identical corner positions is set aside and copies, per corner,
    the frame of the first good corner at the same welded vertex; a triangle with zero UV area (or
    whose dP/du or dP/dv vanishes) contributes nothing and takes the orientation of the first fan it
    joins; around every welded vertex, corners are grouped by edge connectivity and UV orientation (so
    mirrored UVs split a vertex); each group's frame is the sum of its triangles' tangents projected
    into the normal's plane, weighted by the corner angle, normalized. Corners that join no group get
    the reference's default ``(1, 0, 0, -1)`` (and, as in the reference, ``w`` of a degenerate or
    zero-UV-area triangle may differ between its corners; it is constant over every other triangle).
    Where the reference would return a zero vector (every tangent of a group parallel to the normal or
    cancelling out), this returns the coordinate axis least aligned with the normal, Gram-Schmidt'ed.
    Only triangles are accepted (split quads before).

    A corner whose normal is exactly zero (Blender writes such normals where two faces coincide back
    to back) is treated as the reference treats it: the reference removes ``dot(n, t) n`` from each
    tangent and edge, which is nothing for ``n = 0``, so the corner's tangent is its triangles'
    unprojected dP/du, angle-weighted over the unprojected edges (every method: ``lengyel`` and
    ``analytic`` skip their Gram-Schmidt step there). Such corners are counted in the warning.

    Magnitudes: normals are scaled by a power of two before they are normalized, positions are
    brought near the unit box and UVs whose magnitude is outside ``2**-30 .. 2**30`` are scaled by a
    power of two, so tiny (1e-300) and huge (1e300) coordinates give the frames of unit ones.

    Precision: positions are first scaled by a power of two near the mesh's size and moved by a
    coarse anchor near its centre (a mesh near the origin is not moved), and all tolerances are
    relative, so the frames do not depend on the mesh's size or its distance from the origin. The
    per-triangle derivatives are computed in float32 exactly as the reference computes them (which
    decides, for slivers thinner than float32 resolution, whether they count and where they point,
    as in every MikkTSpace implementation); everything else is float64. Power-of-two scalings give
    bit-identical frames; other scalings and translations change only the float32 rounding of such
    slivers.

    ``lengyel`` and ``analytic`` give ``w = +1`` where the UVs (or the surface) are right-handed about
    the normal, ``-1`` where mirrored, constant per triangle.

    References
    ----------
    .. [1] M. S. Mikkelsen, "Simulation of wrinkled surfaces revisited", MSc thesis, University of
       Copenhagen, 2008.
    .. [2] E. Lengyel, "Computing tangent space basis vectors for an arbitrary mesh", Terathon, 2001.

    Examples
    --------
    >>> import numpy as np
    >>> positions = [[0, 0, 0], [2, 0, 0], [0, 1, 0]]
    >>> corner_tangents(positions, [[0, 0, 1]] * 3, [[0, 0], [1, 0], [0, 1]])[0]
    array([1., 0., 0., 1.])
    """
    return _corner_tangents(positions, normals, uvs, faces, method=method, surface=surface)[0]


def _corner_tangents(positions, normals, uvs, faces, *, method, surface):
    """corner_tangents, and the weld class of each vertex where the method computed one (else None)."""
    if method not in METHODS:
        raise OptionError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if surface is not None and method != "analytic":
        raise OptionError(f"surface is only used by method 'analytic', got method {method!r}")
    positions, normals, uvs, faces, zero_normals = _inputs(positions, normals, uvs, faces)
    if faces.shape[0] == 0:
        return np.empty((0, 4)), None
    weld_id = None
    if method == "mikktspace":
        with _threads(faces.shape[0]):
            out, degenerate, fallback, weld_id = _mikktspace(positions, normals, uvs, faces)
    elif method == "lengyel":
        with _threads(faces.shape[0]):
            out, degenerate, fallback, weld_id = _lengyel(positions, normals, uvs, faces)
    else:
        out, degenerate, fallback = _analytic(positions, normals, uvs, faces, surface)
    _warn(degenerate, fallback, zero_normals)
    return out, weld_id


def weld(mesh: Mesh) -> Mesh:
    """Merge the vertices of ``mesh`` whose position, normal, UV and tangent (those present) are bit-identical.

    Parameters
    ----------
    mesh : Mesh

    Returns
    -------
    Mesh
        The same triangles on the first vertex of each bit-identical class, in order of first
        appearance, with their parts; vertices that no face uses are dropped. ``-0.0`` and ``0.0`` count
        as equal. Vertex colours are not compared, and not kept.
    """
    if not isinstance(mesh, Mesh):
        raise MeshError(f"weld needs a tangentkit.Mesh, got {type(mesh).__name__}")
    columns = [c for c in (mesh.positions, mesh.normals, mesh.uvs, mesh.tangents) if c is not None]
    first = _weld_first(*columns)
    representative = first[mesh.faces.reshape(-1)]
    keep = np.zeros(mesh.n_vertices, bool)
    keep[representative] = True
    new_index = np.cumsum(keep) - 1
    kept = np.flatnonzero(keep)
    faces = new_index[representative].reshape(-1, 3)
    pick = {name: (None if getattr(mesh, name) is None else getattr(mesh, name)[kept]) for name in ("normals", "uvs", "tangents")}
    return Mesh(mesh.positions[kept], faces, name=mesh.name, parts=mesh.parts, part_names=mesh.part_names, **pick)


def vertex_tangents(mesh: Mesh, *, method="mikktspace", surface=None) -> Mesh:
    """A copy of ``mesh`` with per-vertex tangents, split and re-welded as the corner frames require.

    Parameters
    ----------
    mesh : Mesh
        Must have normals and UVs.
    method, surface
        As in :func:`corner_tangents`.

    Returns
    -------
    Mesh
        ``tangents`` ``(n', 4)`` set; a vertex is shared only where position, normal, UV, tangent and
        w all agree (bit for bit), so corners of one input vertex with different frames become
        different vertices and nothing else is merged or split.
    """
    if not isinstance(mesh, Mesh):
        raise MeshError(f"vertex_tangents needs a tangentkit.Mesh, got {type(mesh).__name__}")
    for attribute in ("normals", "uvs"):
        if getattr(mesh, attribute) is None:
            raise MeshError(f"mesh {mesh.name!r} has no {attribute}" if mesh.name else f"mesh has no {attribute}")
    source, faces, tangents = split_by_frames(mesh, method=method, surface=surface)
    return Mesh(
        mesh.positions[source],
        faces,
        normals=mesh.normals[source],
        uvs=mesh.uvs[source],
        tangents=tangents,
        name=mesh.name,
        colors=None if mesh.colors is None else mesh.colors[source],  # each new vertex is one input vertex's
        color_space=mesh.color_space,
        parts=mesh.parts,
        part_names=mesh.part_names,
    )


def split_by_frames(mesh: Mesh, *, method="mikktspace", surface=None, keep_vertices=False, frames=None):
    """The vertices :func:`vertex_tangents` makes, as ``(source (n',) int64, faces (m, 3), tangents (n', 4))``:
    output vertex ``i`` is input vertex ``source[i]`` with frame ``tangents[i]``.

    Two corners share an output vertex when their input vertices are bit-identical (the weld class of
    position, normal and UV) and their frames are: the same classes as welding the unwelded corners on
    position, normal, UV and tangent, without gathering and hashing 12 columns for every corner.
    ``keep_vertices``: two input vertices are never merged, even when bit-identical (they may differ in
    what the mesh does not hold: a glTF primitive's joints, weights or second UV set), only split.
    ``frames`` (3m, 4): the corners' frames, given (a bake's) instead of computed; needs ``keep_vertices``."""
    if frames is None:
        tangents, weld_id = _corner_tangents(mesh.positions, mesh.normals, mesh.uvs, mesh.faces, method=method, surface=surface)
    elif not keep_vertices:
        raise OptionError("frames given to split_by_frames need keep_vertices=True (no weld of the vertices is computed)")
    else:
        tangents, weld_id = np.ascontiguousarray(frames, dtype=np.float64), None
    corners = mesh.faces.reshape(-1)
    if keep_vertices:
        weld_id = np.arange(mesh.n_vertices, dtype=np.int64)
    elif weld_id is None:  # analytic: no weld of its own
        weld_id = _weld_first(mesh.positions, mesh.normals, mesh.uvs)
    bits = _frozen(np.ascontiguousarray(tangents).view(np.uint64))
    with _threads(corners.size):
        first = _kernels().weld_corners(_frozen(weld_id[corners]), mesh.n_vertices, bits)
    keep = first == np.arange(first.size)
    kept = np.flatnonzero(keep)  # the first corner of each class, in order of first appearance
    new_index = np.cumsum(keep) - 1
    return corners[kept], new_index[first].reshape(-1, 3), tangents[kept]
