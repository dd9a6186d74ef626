"""Ray casting with Embree (through embreex): the one module that imports it.

Embree works in float32. The scene is shifted to its bounding-box centre and scaled by the inverse of
its largest extent before it is built, so a 1e-6-sized mesh or one 1e6 away from the origin keeps the
relative precision of a unit mesh. Rays are converted the same way, cast in batches on several threads
(embreex releases the GIL while it traces), and distances come back in the caller's units.

The scene's buffers: the float32 unit-box vertices and uint32 faces are handed to Embree as shared
buffers (``rtcSetSharedGeometryBuffer`` of the Embree library that embreex loaded, through ctypes, on the
scene embreex made), the same data embreex's ``TriangleMesh`` would copy into Embree's buffers one
Python-indexed element at a time (1.3 s with the GIL held for 1.3M triangles, against 0.03 s), and the
scene is committed (Embree builds its BVH) through the same library, which releases the GIL, so a thread
rasterizing the UV layout meanwhile is not stalled. The scene handle is read from embreex's scene object
after checking its layout (:func:`_scene_handles`); an embreex whose layout does not check out gets its
geometry from ``TriangleMesh`` and is committed by its first query, the same scene, slower.

A caster pickles without its Embree scene (which cannot leave its process): the copy keeps the mesh's
positions and faces and builds the scene again, once, at its first query, in the process that unpickled
it (a Dask worker, say). Its threads are an executor's (:mod:`tangentkit._executor`): ``threads`` of this
process by default; a caster sent to a Dask worker casts with that worker's threads.
"""

from __future__ import annotations

import ctypes
import functools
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
        state.pop("_shared", None)  # (and its buffers)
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
        from embreex import rtcore, rtcore_scene

        device = rtcore.EmbreeDevice()
        scene = rtcore_scene.EmbreeScene(device)  # robust traversal, as embreex's default scene
        vertices = np.zeros((self._positions.shape[0], 4), dtype=np.float32)  # Embree's 16-byte vertex stride
        vertices[:, :3] = self._to_embree(self._positions)  # float32 rounding happens here
        faces = np.ascontiguousarray(self._faces, dtype=np.uint32)
        handles = _scene_handles(scene, device)
        if handles is None:
            _copied_geometry(scene, vertices, faces)
            # embreex's first query commits the scene (holding the GIL); do it now, so later queries may run in parallel
            scene.run(np.zeros((1, 3), np.float32), np.ones((1, 3), np.float32))
        else:
            lib, device_handle, scene_handle = handles
            _shared_geometry(lib, device_handle, scene_handle, vertices, faces)
            self._shared = (vertices, faces)  # Embree reads them for as long as the scene lives
            lib.rtcCommitScene(scene_handle)  # the BVH build, without the GIL (a ctypes call releases it)
            scene.is_committed = 1  # so embreex's first query does not commit it again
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


# Embree's constants (embree4/rtcore_common.h, rtcore_buffer.h, rtcore_geometry.h, rtcore_scene.h)
_TRIANGLE, _INDEX, _VERTEX, _UINT3, _FLOAT3, _ROBUST = 0, 0, 1, 0x5003, 0x9003, 1 << 2


@functools.cache
def _embree_library():
    """The Embree library embreex's extension modules are linked with (already loaded), or None; found and
    declared once per process (a bake with groups builds a scene per group)."""
    import glob
    import os

    import embreex

    root = os.path.dirname(os.path.dirname(os.path.abspath(embreex.__file__)))
    found = sorted(glob.glob(os.path.join(root, "embreex.libs", "libembree4*.so*")))
    if not found:
        return None
    lib = ctypes.CDLL(found[0])
    pointer, size = ctypes.c_void_p, ctypes.c_size_t
    for name, result, arguments in (
        ("rtcNewGeometry", pointer, [pointer, ctypes.c_int]),
        ("rtcSetSharedGeometryBuffer", None, [pointer, ctypes.c_int, ctypes.c_uint, ctypes.c_int, pointer, size, size, size]),
        ("rtcCommitGeometry", None, [pointer]),
        ("rtcAttachGeometry", ctypes.c_uint, [pointer, pointer]),
        ("rtcReleaseGeometry", None, [pointer]),
        ("rtcCommitScene", None, [pointer]),
        ("rtcGetSceneDevice", pointer, [pointer]),
        ("rtcReleaseDevice", None, [pointer]),
        ("rtcGetSceneFlags", ctypes.c_int, [pointer]),
        ("rtcGetDeviceError", ctypes.c_int, [pointer]),
    ):
        function = getattr(lib, name)
        function.restype, function.argtypes = result, arguments
    return lib


def _scene_handles(scene, device):
    """(library, RTCDevice, RTCScene) of an embreex scene made on ``device``, or None where embreex's objects
    are not laid out as its declarations say (``EmbreeScene``: the scene handle, the public ``is_committed``,
    the device object; ``EmbreeDevice``: the device handle, each after the object header). Every field
    around the handles is checked before a handle is used, and the scene's own device and flags after."""
    import sys

    if sys.implementation.name != "cpython":  # id() is an object's address only in CPython
        return None
    header, word = object.__basicsize__, ctypes.sizeof(ctypes.c_void_p)
    if type(scene).__basicsize__ != header + 3 * word or type(device).__basicsize__ != header + word:
        return None
    base = id(scene)
    if scene.is_committed != 0 or ctypes.c_void_p.from_address(base + header + 2 * word).value != id(device):
        return None
    scene.is_committed = 0x2B2B2B2B
    try:
        if ctypes.c_int.from_address(base + header + word).value != 0x2B2B2B2B:
            return None
    finally:
        scene.is_committed = 0
    lib = _embree_library()
    scene_handle = ctypes.c_void_p.from_address(base + header).value
    device_handle = ctypes.c_void_p.from_address(id(device) + header).value
    if lib is None or not scene_handle or not device_handle:
        return None
    owner = lib.rtcGetSceneDevice(scene_handle)
    if owner:
        lib.rtcReleaseDevice(owner)
    if owner != device_handle or lib.rtcGetSceneFlags(scene_handle) != _ROBUST:
        return None
    return lib, device_handle, scene_handle


def _shared_geometry(lib, device, scene, vertices: np.ndarray, faces: np.ndarray) -> None:
    """Attach a triangle geometry over ``vertices`` (n, 4) float32 and ``faces`` (m, 3) uint32 to the scene,
    without copying them (the caller keeps them alive)."""
    geometry = lib.rtcNewGeometry(device, _TRIANGLE)
    lib.rtcSetSharedGeometryBuffer(geometry, _VERTEX, 0, _FLOAT3, vertices.ctypes.data, 0, 16, vertices.shape[0])
    lib.rtcSetSharedGeometryBuffer(geometry, _INDEX, 0, _UINT3, faces.ctypes.data, 0, 12, faces.shape[0])
    lib.rtcCommitGeometry(geometry)
    lib.rtcAttachGeometry(scene, geometry)
    lib.rtcReleaseGeometry(geometry)
    error = lib.rtcGetDeviceError(device)
    if error:
        raise MeshError(f"Embree refused the mesh's geometry (error code {error}, {vertices.shape[0]} vertices, {faces.shape[0]} faces)")


def _copied_geometry(scene, vertices: np.ndarray, faces: np.ndarray) -> None:
    """The same geometry through embreex's ``TriangleMesh``, which copies element by element through Python
    indexing with the GIL held: a float64 array (its scalars are Python floats) and an object array of lists
    (a pointer per row instead of a new row view) are its cheapest inputs."""
    from embreex import mesh_construction

    collecting = gc.isenabled()
    gc.disable()  # millions of short lists would trigger the cyclic collector over and over
    try:
        rows = np.fromiter(faces.tolist(), dtype=object, count=faces.shape[0])
        mesh_construction.TriangleMesh(scene, vertices[:, :3].astype(np.float64), rows)
        del rows
    finally:
        if collecting:
            gc.enable()
