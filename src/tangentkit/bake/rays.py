"""The baker's ray model, in one place: ray directions, extents, cage, and the cast of low samples.

For a low surface sample ``p`` (a triangle and barycentrics) with interpolated smooth direction ``d``
the ray starts at ``p + front * d`` and runs back along ``-d`` for at most ``front + rear``; the first
high-poly hit (the one nearest the cage) is taken. With a cage, the ray starts at the cage point and
runs through ``p`` for at most their distance plus ``rear``. The baker (:func:`tangentkit.bake.bake`),
the checker's texel and view comparisons and nothing else cast these rays, all through
:func:`cast_samples`.

Degenerate geometry (the README's rule): where the smooth directions cancel or are zero, the ray
follows the low face's geometric normal; where a high hit's interpolated normal is zero, the high
face's geometric normal is taken. Both are counted (:attr:`SampleHits.fallbacks`).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from .._errors import OptionError
from ..mesh import Mesh

__all__ = ["ray_directions", "default_ray_extents", "RayModel", "HighSurface", "SampleHits", "cast_samples", "Groups", "match_groups", "GroupedRays"]


def _unit(vectors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows made unit (zero rows stay zero), and which rows had a length."""
    length = np.sqrt(np.einsum("kj,kj->k", vectors, vectors))
    good = length > 0
    return vectors / np.where(good, length, 1.0)[:, None], good


def frozen(array) -> np.ndarray:
    """A C-contiguous read-only float64 copy (or the array itself when it is one): the kernels read every
    value array read-only, as a Mesh's arrays are, so each kernel has one signature."""
    array = np.ascontiguousarray(array, dtype=np.float64)
    if array.flags.writeable:
        array = array.copy() if array.base is not None else array
        array.setflags(write=False)
    return array


def _distance(name: str, value) -> float | None:
    """A ray extent option: None (measured) or a finite distance >= 0."""
    if value is None:
        return None
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise OptionError(f"{name} must be a distance >= 0, got {value!r}") from None
    if not np.isfinite(number) or number < 0:
        raise OptionError(f"{name} must be a finite distance >= 0, got {value!r}")
    return number


def ray_directions(mesh: Mesh, normals: np.ndarray) -> np.ndarray:
    """Per-vertex ray directions: the mean of the distinct unit normals of all vertices at one position.

    Zero-length normals take no part in the mean; a position whose normals cancel (or are all zero)
    gets a zero direction, for which the rays follow the face normal (see the module notes).

    Parameters
    ----------
    mesh : Mesh
        The low mesh (its positions group the vertices).
    normals : (n, 3) float
        Its vertex normals.

    Returns
    -------
    (n, 3) float64
        Unit directions, or zero rows.

    Examples
    --------
    >>> import numpy as np, tangentkit as tk
    >>> from tangentkit.bake import ray_directions
    >>> hinge = tk.Mesh([[0, 0, 0], [0, 0, 0], [1, 0, 0]], [[0, 1, 2]])
    >>> ray_directions(hinge, np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]])).round(4).tolist()
    [[0.7071, 0.7071, 0.0], [0.7071, 0.7071, 0.0], [0.0, 0.0, 1.0]]
    """
    unit, _ = _unit(np.asarray(normals, dtype=np.float64))
    _, group = np.unique(mesh.positions, axis=0, return_inverse=True)
    group = group.reshape(-1)
    # count each distinct (position, normal) once, so a seam vertex duplicated with the same normal
    # does not outweigh the other side of a hard edge
    _, first = np.unique(np.column_stack([group, unit]), axis=0, return_index=True)
    total = np.zeros((group.max() + 1, 3))
    np.add.at(total, group[first], unit[first])
    directions, _ = _unit(total[group])
    return frozen(directions)


def default_ray_extents(caster, low: Mesh, directions: np.ndarray) -> tuple[float, float]:
    """front, rear from the distances between low and high along the ray directions.

    1.5 times the 99th percentile of the outward (inward) distance from the low surface to the high
    surface along the ray directions, probed at the corners, edge midpoints and centroids of (up to
    20000) low faces within 10% of the low's bounding-box diagonal, and at least 0.5% of that diagonal.
    ``caster`` is a RayCaster of the high mesh; ``directions`` come from :func:`ray_directions`.
    """
    diagonal = float(np.linalg.norm(np.ptp(low.positions[np.unique(low.faces)], axis=0)))
    stride = max(1, low.n_faces // 20000)
    faces = low.faces[::stride]
    # face centroids, edge midpoints and corners: where the low surface is farthest in and out
    weights = np.array([[1, 1, 1], [1, 1, 0], [0, 1, 1], [1, 0, 1], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=np.float64)
    weights /= weights.sum(axis=1, keepdims=True)
    points = np.einsum("sc,kcj->ksj", weights, low.positions[faces]).reshape(-1, 3)
    probe, good = _unit(np.einsum("sc,kcj->ksj", weights, directions[faces]).reshape(-1, 3))
    points, probe = points[good], probe[good]
    floor = 0.005 * diagonal
    if len(points) == 0:
        return floor, floor
    hits = caster.nearest_hit(points, probe, max_distance=0.1 * diagonal)
    distance = hits.distances[hits.hit]
    outward, inward = distance[distance > 0], -distance[distance < 0]
    front = max(1.5 * float(np.percentile(outward, 99)) if outward.size else 0.0, floor)
    rear = max(1.5 * float(np.percentile(inward, 99)) if inward.size else 0.0, floor)
    return front, rear


@dataclass(frozen=True, eq=False)
class HighSurface:
    """What a hit reads of the high mesh, in the kernels' array types (made once per bake).

    Attributes
    ----------
    positions : (n, 3) float64
    faces : (m, 3) int64
    normals : (n, 3) float64
        Unit vertex normals (zero rows where the mesh's normal has zero length).
    mesh : Mesh or None
        The high mesh itself, for maps that read more of it (parts, colours, UVs, texture).
    """

    positions: np.ndarray
    faces: np.ndarray
    normals: np.ndarray
    mesh: Mesh | None = None

    @classmethod
    def of(cls, high: Mesh) -> "HighSurface":
        """The high mesh's surface; normals: its own, else :meth:`Mesh.vertex_normals`."""
        normals = high.normals if high.normals is not None else high.vertex_normals()
        # a Mesh's arrays are read-only float64 / int64: passed as they are (one kernel signature)
        return cls(high.positions, high.faces, frozen(_unit(np.asarray(normals, dtype=np.float64))[0]), high)


@dataclass(frozen=True, eq=False)
class RayModel:
    """The rays of one low mesh: where they start, where they go, how far (see the module notes).

    Build it with :meth:`of`; ``front`` and ``rear`` are resolved distances.
    """

    positions: np.ndarray
    faces: np.ndarray
    directions: np.ndarray
    cage: np.ndarray | None
    front: float
    rear: float

    @classmethod
    def of(cls, low: Mesh, normals: np.ndarray, *, caster, front=None, rear=None, cage: Mesh | None = None) -> "RayModel":
        """The ray model of ``low`` with vertex ``normals``; extents measured with ``caster`` where None."""
        front, rear = _distance("front", front), _distance("rear", rear)
        directions = ray_directions(low, normals)
        if front is None or rear is None:
            default_front, default_rear = default_ray_extents(caster, low, directions)
            front = default_front if front is None else front
            rear = default_rear if rear is None else rear
        return cls(low.positions, low.faces, directions, None if cage is None else cage.positions, float(front), float(rear))


@dataclass(frozen=True, eq=False)
class SampleHits:
    """The first high hit of each low sample's ray.

    Attributes
    ----------
    found : (k,) bool
        Whether the ray hit the high mesh.
    triangles : (k,) int64
        High face hit, -1 for a miss.
    barycentrics : (k, 3) float64
        Weights of its vertices at the hit (zeros for a miss).
    normals : (k, 3) float64
        Unit interpolated high normal at the hit (zeros for a miss).
    offsets : (k,) float64
        Signed distance from the low surface to the hit along the ray direction, positive outward
        (towards ``front``); NaN for a miss.
    directions : (k, 3) float64
        Unit direction each ray travelled (``-d``, or from the cage to the low point).
    fallbacks : int
        Rays that followed the low face normal and hits that took the high face normal (degenerate
        normals, see the module notes).
    """

    found: np.ndarray
    triangles: np.ndarray
    barycentrics: np.ndarray
    normals: np.ndarray
    offsets: np.ndarray
    directions: np.ndarray
    fallbacks: int


def cast_samples(model: RayModel, caster, high: HighSurface, triangles: np.ndarray, weights: np.ndarray) -> SampleHits:
    """Cast the rays of low samples (low ``triangles`` (k,) int64 and barycentric ``weights`` (k, 3)) at the
    high mesh (``caster`` a :class:`tangentkit.RayCaster` of it), in the calling thread.

    Examples
    --------
    >>> import numpy as np, tangentkit as tk
    >>> from tangentkit.bake.rays import RayModel, HighSurface, cast_samples
    >>> square = tk.Mesh([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], [[0, 1, 2], [0, 2, 3]])
    >>> high = square.replace(positions=square.positions - [0, 0, 0.25])  # 0.25 below
    >>> caster = tk.RayCaster(high)
    >>> model = RayModel.of(square, square.vertex_normals(), caster=caster, front=0.5, rear=0.5)
    >>> hits = cast_samples(model, caster, HighSurface.of(high), np.array([0]), np.full((1, 3), 1 / 3))
    >>> bool(hits.found[0]), round(float(hits.offsets[0]), 6)
    (True, -0.25)
    """
    from . import _kernels

    triangles = np.ascontiguousarray(triangles, dtype=np.int64)
    weights = np.ascontiguousarray(weights, dtype=np.float64)
    n = triangles.shape[0]
    centre, scale = caster.unit_box
    origins, rays = np.empty((n, 3), np.float32), np.empty((n, 3), np.float32)
    limits, lead = np.empty(n, np.float32), np.empty(n)
    cage = model.cage if model.cage is not None else model.positions
    fallbacks = _kernels.ray_setup(
        model.positions, model.faces, model.directions, cage, model.cage is not None,
        triangles, weights, model.front, model.rear, centre, float(scale), origins, rays, limits, lead,
    )
    result = caster.cast_unit_box(origins, rays, limits)
    hit_triangles, barycentrics = np.empty(n, np.int64), np.empty((n, 3))
    normals, found, offsets = np.empty((n, 3)), np.empty(n, np.bool_), np.empty(n)
    fallbacks += _kernels.ray_finish(
        np.ascontiguousarray(result["primID"], dtype=np.int32), result["u"], result["v"], result["tfar"],
        high.positions, high.normals, high.faces, lead, float(scale), hit_triangles, barycentrics, normals, found, offsets,
    )
    return SampleHits(found, hit_triangles, barycentrics, normals, offsets, rays.astype(np.float64), int(fallbacks))


# bake groups ------------------------------------------------------------------------------------------

_GROUP_NAME = re.compile(r"^(?P<group>.+)_(?P<side>high|low)(?:_\d+)?$")


@dataclass(frozen=True, eq=False)
class Groups:
    """Which low faces bake against which high faces (see :func:`match_groups`).

    Attributes
    ----------
    names : tuple of str
        The groups ``X`` that have both ``X_high`` and ``X_low`` parts.
    low : (m_low,) int64
        Per low face its group's index in ``names``, -1 for faces that bake against everything.
    high : (m_high,) int64
        Per high face its group's index, -1 for faces outside every matched group.
    """

    names: tuple
    low: np.ndarray
    high: np.ndarray


def _side_groups(mesh: Mesh, side: str) -> tuple[np.ndarray, dict]:
    """Per face the group name of its part when the part is named ``X_<side>`` (or ``X_<side>_N``)."""
    parts, names = mesh.face_parts()
    keys = {}
    for index, name in enumerate(names):
        found = _GROUP_NAME.match(name.rsplit("/", 1)[0])  # an OBJ/glTF "object/material" part: the object
        if found and found["side"] == side:
            keys[index] = found["group"]
    return parts, keys


def match_groups(high: Mesh, low: Mesh, *, required: bool = False) -> Groups | None:
    """The bake groups of a high and a low mesh, from their part names.

    A high part named ``X_high`` (or ``X_high_1``, ...) and a low part named ``X_low`` (``X_low_1``, ...)
    form group ``X``: the low faces of group ``X`` bake against the high faces of group ``X`` only. Low
    faces in no group bake against the whole high mesh. For an OBJ or glTF part named ``object/material``
    the object's name is matched.

    Returns
    -------
    Groups or None
        None unless some ``X_high`` part has an ``X_low`` part: then everything bakes against everything.
        (A file without ``o``/``g`` lines or nodes is one part named after the file, so ``bolt_high.ply``
        and ``nut_low.obj`` carry such names without meaning groups.)

    Raises
    ------
    OptionError
        With ``required``, when no group has both sides; and whenever some group pairs but a low
        group has no high part (a misspelt name). The message lists the part names seen.

    Examples
    --------
    >>> import numpy as np, tangentkit as tk
    >>> from tangentkit.bake.rays import match_groups
    >>> tri = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]
    >>> high = tk.Mesh(tri, [[0, 1, 2], [0, 2, 3]], parts=[0, 1], part_names=("bolt_high", "nut_high_1"))
    >>> low = tk.Mesh(tri, [[0, 1, 2], [0, 2, 3]], parts=[0, 1], part_names=("bolt_low", "plate"))
    >>> groups = match_groups(high, low)
    >>> groups.names, groups.low.tolist(), groups.high.tolist()
    (('bolt',), [0, -1], [0, -1])
    """
    high_parts, high_keys = _side_groups(high, "high")
    low_parts, low_keys = _side_groups(low, "low")
    seen = f"high parts {list(high.face_parts()[1])[:12]}, low parts {list(low.face_parts()[1])[:12]}"
    names = tuple(sorted(set(high_keys.values()) & set(low_keys.values())))
    if not names and not required:
        return None
    if not names:
        raise OptionError(f"bake groups match nothing: no X_high part has an X_low part ({seen}); name them so, or turn groups off")
    lonely = sorted(set(low_keys.values()) - set(names))
    if lonely:
        raise OptionError(f"bake group {lonely[0]!r} has a low part but no {lonely[0]}_high part to bake from ({seen})")
    index = {name: i for i, name in enumerate(names)}

    def per_face(parts, keys):
        table = np.full(int(parts.max()) + 1 if parts.size else 0, -1, dtype=np.int64)
        for part, key in keys.items():
            table[part] = index.get(key, -1)
        return table[parts] if table.size else np.zeros(0, np.int64)

    return Groups(names, per_face(low_parts, low_keys), per_face(high_parts, high_keys))


def _submesh(mesh_positions: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(used vertex indices, their positions, the faces renumbered onto them)."""
    used, local = np.unique(faces, return_inverse=True)
    return used, mesh_positions[used], local.reshape(-1, 3)


class GroupedRays:
    """The rays of a bake with groups: each low group's samples cast at its own high group's Embree scene.

    Each group (and the low faces in no group, against the whole high mesh) has its own
    :class:`RayModel` made from its faces alone, extents measured against its own high faces, so a part
    bakes as if the file held that part alone. Hits come back with the high mesh's own face indices.
    """

    def __init__(self, low: Mesh, low_normals, high: Mesh, surface: HighSurface, groups: Groups, *, caster, front, rear, cage, threads):
        from ..raycast import RayCaster

        self.group_of_face = groups.low
        self.local_face = np.empty(low.n_faces, np.int64)
        self.members = []  # per low group: (model, caster, surface, high face map or None)
        self.extents = {}  # group name ("*": the faces in no group) -> (front, rear)
        low_normals = np.asarray(low_normals, dtype=np.float64)
        for g, name in [(g, n) for g, n in enumerate(groups.names)] + [(-1, None)]:
            rows = np.flatnonzero(groups.low == g)
            if rows.size == 0:
                self.members.append(None)
                continue
            self.local_face[rows] = np.arange(rows.size)
            used, positions, faces = _submesh(low.positions, low.faces[rows])
            part = Mesh(positions, faces)
            part_cage = None if cage is None else Mesh(cage.positions[used], faces)
            if name is None:
                part_caster, part_surface, face_map = caster, surface, None
            else:
                face_map = np.flatnonzero(groups.high == g)
                kept, high_positions, high_faces = _submesh(high.positions, high.faces[face_map])
                high_part = Mesh(high_positions, high_faces)  # read-only arrays: the kernels' one signature
                part_caster = RayCaster(high_part, threads=threads)
                part_surface = HighSurface(high_part.positions, high_part.faces, frozen(surface.normals[kept]), surface.mesh)
            model = RayModel.of(part, low_normals[used], caster=part_caster, front=front, rear=rear, cage=part_cage)
            self.extents["*" if name is None else name] = (model.front, model.rear)
            self.members.append((model, part_caster, part_surface, face_map))

    def __call__(self, triangles: np.ndarray, weights: np.ndarray) -> SampleHits:
        k = triangles.shape[0]
        found, hit_triangles = np.zeros(k, np.bool_), np.full(k, -1, np.int64)
        barycentrics, normals = np.zeros((k, 3)), np.zeros((k, 3))
        offsets, directions = np.full(k, np.nan), np.zeros((k, 3))
        fallbacks = 0
        group = self.group_of_face[triangles]
        for g in np.unique(group).tolist():
            model, caster, surface, face_map = self.members[g]  # g = -1: the last member
            rows = np.flatnonzero(group == g)
            hits = cast_samples(model, caster, surface, self.local_face[triangles[rows]], weights[rows])
            found[rows], barycentrics[rows], normals[rows] = hits.found, hits.barycentrics, hits.normals
            offsets[rows], directions[rows] = hits.offsets, hits.directions
            hit_triangles[rows] = hits.triangles if face_map is None else np.where(hits.found, face_map[np.maximum(hits.triangles, 0)], -1)
            fallbacks += hits.fallbacks
        return SampleHits(found, hit_triangles, barycentrics, normals, offsets, directions, fallbacks)
