"""The ``curvature`` map: signed mean curvature of the high surface at each hit, 1 / mesh units.

Per high vertex (welded by position, so UV seams do not cut the surface), the discrete mean
curvature normal of Meyer et al.: ``K = (1 / 2A) sum_j (cot a_ij + cot b_ij) (x_i - x_j)`` over the
mixed Voronoi area ``A``, and ``H = K . n / 2`` with ``n`` the high vertex normal, so a convex
surface (a sphere of radius ``r``: ``1 / r``; a cylinder: ``1 / (2 r)``) is positive; interpolated at
the hit. Vertices on an open boundary have no full ring: their value is not meaningful. Missed samples
hold 0 (flagged in the miss mask). An 8/16-bit file stores ``0.5 + H / (2 C)`` (0.5 = flat), ``C``
the 99th percentile of ``|H|`` over the map, clipped to [0, 1].

References
----------
Meyer, M., Desbrun, M., Schröder, P., Barr, A. H. (2003). Discrete differential-geometry operators for
triangulated 2-manifolds. Visualization and Mathematics III, 35-57.
"""

from __future__ import annotations

import numpy as np

from ..mesh import Mesh


def mean_curvature(mesh: Mesh, normals: np.ndarray | None = None) -> np.ndarray:
    """Signed mean curvature (n,) float64 at each vertex of ``mesh`` (see the module notes).

    Examples
    --------
    >>> import numpy as np, tangentkit as tk
    >>> from tangentkit.bake.curvature import mean_curvature
    >>> sphere = tk.uv_sphere(2.0, segments=64, rings=32)
    >>> round(float(np.median(mean_curvature(sphere))), 3)
    0.5
    """
    if normals is None:
        normals = mesh.normals if mesh.normals is not None else mesh.vertex_normals()
    return _vertex_curvature(mesh.positions, mesh.faces, normals)


def _vertex_curvature(positions, faces, normals) -> np.ndarray:
    """:func:`mean_curvature` of the triangles ``faces`` over ``positions`` with vertex ``normals``."""
    from .._validate import read_only
    from ..tangents import _weld_first
    from ._kernels import curvature_of_sums, curvature_sums

    positions = read_only(positions, np.float64)
    n = positions.shape[0]
    first = _weld_first(positions) if n else np.zeros(0, np.int64)
    laplacian = np.zeros((n, 3))
    area = np.zeros(n)
    curvature_sums(positions, np.ascontiguousarray(first[faces], dtype=np.int64), laplacian, area)
    curvature = np.empty(n)
    curvature_of_sums(laplacian, area, read_only(normals, np.float64), first, curvature)
    return curvature


class CurvatureMap:
    """See the module notes."""

    name = "curvature"
    channels = 1
    unit = False
    background = (0.0,)

    def __init__(self, ctx) -> None:
        self.ctx = ctx
        prepared = ctx.precomputed.get(self.name)
        self.vertex_curvature = self.prepare(ctx.high) if prepared is None else prepared

    @staticmethod
    def prepare(high) -> np.ndarray:
        """The high surface's vertex curvature (read-only): what the bake makes ahead, on a thread of its own,
        beside the rasterizer and the Embree build; so its weld runs on that one thread (numba's parallel
        weld there would take both cores from them: the 2048 raster of benchmarks/maps.py 0.21 -> 0.16 s)."""
        from ..tangents import _threads
        from .rays import frozen

        with _threads(0):  # numba's thread count is the calling thread's own
            return frozen(_vertex_curvature(high.positions, high.faces, high.normals))

    def values(self, chunk, out: np.ndarray) -> int:
        from ._kernels import lerp_found

        hits = chunk.hits
        lerp_found(self.vertex_curvature, self.ctx.high.faces, hits.triangles, hits.barycentrics, hits.found, out[0])
        return 0

    @staticmethod
    def file_scale(image: np.ndarray, padded: np.ndarray) -> dict:
        from .._validate import read_only
        from ._kernels import absolute_percentile

        # the texels' own values, no gathered copy: two passes of a compiled loop (np.percentile of |H|)
        largest = float(absolute_percentile(read_only(image[..., 0].reshape(-1), np.float32), read_only(padded.reshape(-1), np.bool_), 99.0))
        return {"C": largest if largest > 0 else 1.0}

    @staticmethod
    def to_file(image: np.ndarray, scale: dict) -> np.ndarray:
        return np.clip(0.5 + image / (2.0 * scale["C"]), 0.0, 1.0)
