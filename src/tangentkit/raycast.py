"""Ray casting with Embree (through embreex): the one module that imports it.

Embree works in float32. The scene is shifted to its bounding-box centre and scaled by the inverse of
its largest extent before it is built, so a 1e-6-sized mesh or one 1e6 away from the origin keeps the
relative precision of a unit mesh. Rays are converted the same way, cast in batches on several threads
(embreex releases the GIL while it traces), and distances come back in the caller's units.

A caster pickles without its Embree scene (which cannot leave its process): the copy keeps the mesh's
positions and faces and builds the scene again, once, at its first query, in the process that unpickled
it (a Dask worker, say). Its threads are an executor's (:mod:`tangentkit._executor`): ``threads`` of this
process by default; a caster sent to a Dask worker casts with that worker's threads.
"""

from __future__ import annotations

import gc
import threading
from dataclasses import dataclass

import numpy as np

from ._errors import MeshError, OptionError
from ._validate import float_array
from .mesh import Mesh

__all__ = ["RayCaster", "Hits"]

_BATCH = 1 << 16  # rays per embreex call: large enough to amortize the call, small enough to balance threads


@dataclass(frozen=True)
class Hits:
    """Result of a ray query, one row per ray.

    Attributes
    ----------
    triangles : (k,) int64
        Index of the face hit, -1 for a miss.
    barycentrics : (k, 3) float64
        Weights of the face's three vertices at the hit (zeros for a miss).
    distances : (k,) float64
        Distance from the origin along the unit direction, in the caller's units (inf for a miss);
        negative for :meth:`RayCaster.nearest_hit` hits behind the origin.
    """

    triangles: np.ndarray
    barycentrics: np.ndarray
    distances: np.ndarray

    @property
    def hit(self) -> np.ndarray:
        """(k,) bool: whether each ray hit."""
        return self.triangles >= 0


class RayCaster:
    """An Embree scene of one triangle mesh, built once and queried many times.

    Parameters
    ----------
    mesh : Mesh
        The triangles to intersect (only positions and faces are used).
    threads : int, optional
        Threads to cast with; default ``os.cpu_count()``.
    executor : optional
        Where the threads come from instead (:func:`tangentkit._executor.executor`): ``"threads"``, or a
        ``dask.distributed.Client``, whose workers cast a pickled copy with their own threads.

    Examples
    --------
    >>> import numpy as np, tangentkit as tk
    >>> caster = tk.RayCaster(tk.Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]]))
    >>> hits = caster.first_hit([[0.25, 0.25, 1.0]], [[0.0, 0.0, -1.0]])
    >>> int(hits.triangles[0]), round(float(hits.distances[0]), 6)  # Embree works in float32
    (0, 1.0)
    """

    def __init__(self, mesh: Mesh, *, threads: int | None = None, executor=None) -> None:
        from ._executor import executor as _executor

        if not isinstance(mesh, Mesh):
            raise MeshError(f"RayCaster needs a tangentkit.Mesh, got {type(mesh).__name__}")
        if mesh.n_faces == 0:
            raise MeshError("RayCaster needs a mesh with at least one face, got 0 faces")
        if threads is not None and (isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 1):
            raise OptionError(f"threads must be a positive integer, got {threads}")
        self._explicit = threads is not None
        self._executor = _executor(executor, threads=None if threads is None else int(threads))
        referenced = np.zeros(mesh.n_vertices, dtype=bool)
        referenced[mesh.faces.reshape(-1)] = True  # (a sort-free np.unique: 0.5 s less for 1M faces)
        used = mesh.positions[referenced]
        low, high = used.min(axis=0), used.max(axis=0)
        self._centre = (low + high) / 2.0
        extent = float(np.max(high - low))
        self._scale = 1.0 / extent if extent > 0 else 1.0
        self._positions, self._faces = mesh.positions, mesh.faces  # what a pickled copy rebuilds the scene from
        self.n_faces = mesh.n_faces
        self._lock = threading.Lock()
        self._embree = self._build()

    @property
    def threads(self) -> int:
        """Threads each query casts on (a copy on a Dask worker: that worker's)."""
        return self._pool().threads

    def _pool(self):
        from ._executor import local

        return local() if self._executor is None else self._executor.local()

    @property
    def _scene(self):
        """The Embree scene, built at the first query of a copy that was pickled without it."""
        scene = self._embree
        if scene is None:
            with self._lock:
                if self._embree is None:
                    self._embree = self._build()
                scene = self._embree
        return scene

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state["_embree"] = None  # an Embree scene lives in its process: the copy builds its own
        del state["_lock"]
        if not (state["_explicit"] and state["_executor"].kind == "threads"):
            state["_executor"] = None  # the copy casts with the threads of the process it lands in
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._lock = threading.Lock()

    def _to_embree(self, points: np.ndarray) -> np.ndarray:
        """The one place where arrays become Embree's float32 unit-box coordinates."""
        return np.ascontiguousarray((points - self._centre) * self._scale, dtype=np.float32)

    def _build(self):
        from embreex import mesh_construction, rtcore_scene

        scene = rtcore_scene.EmbreeScene()
        # embreex copies the arrays into Embree's buffers one element at a time through Python indexing,
        # holding the GIL: vertices[i, j] of a float64 array (its scalars are Python floats) and faces[i][j]
        # of an object array of lists (a pointer per row instead of a new row view) are its cheapest inputs,
        # for 1.3M faces 0.55 s with making and freeing the lists, against 0.7 s. float32 rounding happens here.
        vertices = self._to_embree(self._positions).astype(np.float64)
        collecting = gc.isenabled()
        gc.disable()  # millions of short lists would trigger the cyclic collector over and over
        try:
            rows = np.fromiter(self._faces.tolist(), dtype=object, count=self.n_faces)
            mesh_construction.TriangleMesh(scene, vertices, rows)
            del rows
        finally:
            if collecting:
                gc.enable()
        # the first query commits the scene; do it now, on one thread, so later queries may run in parallel
        scene.run(np.zeros((1, 3), np.float32), np.ones((1, 3), np.float32))
        return scene

    def first_hit(self, origins, directions, *, max_distance=np.inf) -> Hits:
        """First intersection along each ray (origin + t * direction, 0 <= t <= max_distance).

        Parameters
        ----------
        origins, directions : (k, 3) float
            Directions need not be unit; distances are measured along the normalized direction.
        max_distance : float or (k,) float
            Longest distance to accept, in the caller's units.
        """
        origins = float_array("origins", origins, 3)
        directions = float_array("directions", directions, 3, rows=origins.shape[0])
        length = np.linalg.norm(directions, axis=1)
        if np.any(length == 0):
            raise OptionError(f"directions contain zero vectors at rows {np.flatnonzero(length == 0)[:8].tolist()}")
        limit = np.broadcast_to(np.asarray(max_distance, dtype=np.float64), length.shape)
        return self._cast(origins, directions / length[:, None], limit)

    def nearest_hit(self, origins, directions, *, max_distance=np.inf) -> Hits:
        """Nearest intersection along the line through each origin, forward or backward.

        Backward hits get negative distances; ties go forward.
        """
        forward = self.first_hit(origins, directions, max_distance=max_distance)
        backward = self.first_hit(origins, -np.asarray(directions, dtype=np.float64), max_distance=max_distance)
        take_back = backward.distances < forward.distances
        return Hits(
            np.where(take_back, backward.triangles, forward.triangles),
            np.where(take_back[:, None], backward.barycentrics, forward.barycentrics),
            np.where(take_back, -backward.distances, forward.distances),
        )

    @property
    def unit_box(self) -> tuple[np.ndarray, float]:
        """(centre, scale): Embree sees the mesh as ``(positions - centre) * scale`` (see the module notes)."""
        return self._centre.copy(), self._scale

    def cast_unit_box(self, origins: np.ndarray, directions: np.ndarray, limits: np.ndarray) -> dict:
        """One embreex call on rays already in :attr:`unit_box` coordinates, for callers that prepare rays in
        compiled code (the baker): C-contiguous float32 (k, 3) origins and unit directions, (k,) limits,
        which receive the hit distances. Returns embreex's arrays (``primID`` -1 for a miss, ``u``, ``v``,
        ``tfar``), in Embree's units; no checks, no copies.
        """
        return self._scene.run(origins, directions, dists=limits, output=1)

    def occluded_unit_box(self, origins: np.ndarray, directions: np.ndarray, limits: np.ndarray) -> np.ndarray:
        """Embree's occlusion query (any hit, early exit) on rays in :attr:`unit_box` coordinates, arrays as
        for :meth:`cast_unit_box`; returns (k,) int32, >= 0 where something lies within the limit, -1 where not."""
        return self._scene.run(origins, directions, dists=limits, query="OCCLUDED")

    def _cast(self, origins: np.ndarray, directions: np.ndarray, limit: np.ndarray) -> Hits:
        k = origins.shape[0]
        triangles = np.full(k, -1, dtype=np.int64)
        barycentrics = np.zeros((k, 3), dtype=np.float64)
        distances = np.full(k, np.inf, dtype=np.float64)
        origin32 = self._to_embree(origins)
        direction32 = np.ascontiguousarray(directions, dtype=np.float32)
        finite = np.isfinite(limit)
        limit32 = np.where(finite, limit * self._scale, 1e37).astype(np.float32)

        def run(start: int) -> None:
            stop = min(start + _BATCH, k)
            # embreex writes the distances into the array it is given: hand it a private copy
            result = self.cast_unit_box(origin32[start:stop], direction32[start:stop], limit32[start:stop].copy())
            primitive = result["primID"].astype(np.int64)
            hit = primitive >= 0
            u = result["u"].astype(np.float64)
            v = result["v"].astype(np.float64)
            triangles[start:stop] = primitive
            barycentrics[start:stop] = np.where(hit[:, None], np.column_stack([1.0 - u - v, u, v]), 0.0)
            distances[start:stop] = np.where(hit, result["tfar"].astype(np.float64) / self._scale, np.inf)

        list(self._pool().map(run, range(0, k, _BATCH)))
        return Hits(triangles, barycentrics, distances)
