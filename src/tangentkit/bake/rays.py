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

from dataclasses import dataclass

import numpy as np

from .._errors import OptionError
from ..mesh import Mesh

__all__ = ["ray_directions", "default_ray_extents", "RayModel", "HighSurface", "SampleHits", "cast_samples"]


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
    """

    positions: np.ndarray
    faces: np.ndarray
    normals: np.ndarray

    @classmethod
    def of(cls, high: Mesh) -> "HighSurface":
        """The high mesh's surface; normals: its own, else :meth:`Mesh.vertex_normals`."""
        normals = high.normals if high.normals is not None else high.vertex_normals()
        # a Mesh's arrays are read-only float64 / int64: passed as they are (one kernel signature)
        return cls(high.positions, high.faces, frozen(_unit(np.asarray(normals, dtype=np.float64))[0]))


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
