"""A procedural source for the driver: normals given as a function of the low surface point, no rays.

:func:`tangentkit.procedural_bump` bakes its perturbed normals through the same driver, map module and
padding as a ray bake (:func:`surface_normal_map`), so both have the same layout, supersampling,
chart-border extension and dilation.
"""

from __future__ import annotations

import os

import numpy as np

from ..mesh import Mesh
from .rays import SampleHits


def surface_normal_map(mesh: Mesh, target, *, size: tuple[int, int], samples: int, padding: int, tangents: np.ndarray, y: str,
                       threads: int | None = None, progress: bool = False, label: str = "bump") -> tuple[np.ndarray, np.ndarray, int]:
    """Tangent-space normal map of ``target(points, normals) -> (k, 3)`` object-space directions, evaluated
    at every sample's surface point and unit interpolated normal of ``mesh``.

    Returns the (h, w, 3) float32 map, the (h, w) coverage mask and the number of samples with a
    singular tangent frame.

    Examples
    --------
    >>> import numpy as np, tangentkit as tk
    >>> from tangentkit.bake.procedural import surface_normal_map
    >>> quad = tk.Mesh([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], [[0, 1, 2], [0, 2, 3]],
    ...                normals=[[0, 0, 1]] * 4, uvs=[[0, 0], [1, 0], [1, 1], [0, 1]])
    >>> tilt = lambda points, normals: normals + [0.0, 1.0, 0.0]  # 45 degrees towards +v
    >>> image, mask, _ = surface_normal_map(quad, tilt, size=(4, 4), samples=1, padding=0,
    ...                                     tangents=np.tile([1.0, 0, 0, 1], (6, 1)), y="+")
    >>> image[1, 1].astype(float).round(4).tolist()
    [0.5, 0.8536, 0.8536]
    """
    from . import _kernels
    from ._context import Context
    from .driver import finish, layout, run
    from .normal import NormalMap
    from .rays import frozen

    normals = mesh.normals if mesh.normals is not None else mesh.vertex_normals()
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    unit = frozen(np.divide(normals, length, out=np.zeros_like(normals), where=length > 0))
    ctx = Context(mesh.positions, mesh.faces, unit, frozen(unit[mesh.faces.reshape(-1)]), tangents, None, None, space="tangent", y=y)
    height, width = size

    def source(triangles, weights):
        k = triangles.shape[0]
        points = _kernels.lerp(mesh.positions, mesh.faces, triangles, weights)
        at = _kernels.lerp(unit, mesh.faces, triangles, weights)
        at /= np.linalg.norm(at, axis=1, keepdims=True).clip(1e-300)
        directions = np.asarray(target(points, at), dtype=np.float64)
        directions = directions / np.linalg.norm(directions, axis=1, keepdims=True).clip(1e-300)
        return SampleHits(np.ones(k, bool), np.full(k, -1, np.int64), np.zeros((k, 3)), directions, np.zeros(k), at, 0)

    lay = layout(mesh.uvs, mesh.faces, height, width, samples=samples, padding=padding)
    maps = [NormalMap(ctx)]
    acc = run(lay, source, maps, threads=int(threads or os.cpu_count() or 1), progress=progress, label=label)
    done = finish(lay, acc, maps, padding=padding)
    return done.images["normal"], done.mask, acc.singular
