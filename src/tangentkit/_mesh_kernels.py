"""numba kernel of Mesh.vertex_normals (see mesh.py for the meaning)."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def area_weighted_normals(positions, faces, first, out):
    """Unit sums of face cross products (twice the area times the normal) at each welded vertex.

    ``first[i]`` is the welded representative of vertex i; ``out`` (n, 3) receives every vertex's
    normal, +z where the sum is zero (isolated vertices, faces that cancel). Cross products are
    scaled by the largest component of any of them, so tiny and huge meshes neither under- nor overflow.
    """
    m = faces.shape[0]
    cross = np.empty((m, 3))
    scale = 0.0
    for f in range(m):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        ux = positions[b, 0] - positions[a, 0]
        uy = positions[b, 1] - positions[a, 1]
        uz = positions[b, 2] - positions[a, 2]
        vx = positions[c, 0] - positions[a, 0]
        vy = positions[c, 1] - positions[a, 1]
        vz = positions[c, 2] - positions[a, 2]
        cross[f, 0] = uy * vz - uz * vy
        cross[f, 1] = uz * vx - ux * vz
        cross[f, 2] = ux * vy - uy * vx
        for k in range(3):
            scale = max(scale, abs(cross[f, k]))
    if scale == 0.0:
        scale = 1.0
    out[:] = 0.0
    for f in range(m):
        for corner in range(3):
            w = first[faces[f, corner]]
            for k in range(3):
                out[w, k] += cross[f, k] / scale
    for i in range(out.shape[0]):
        w = first[i]
        x, y, z = out[w, 0], out[w, 1], out[w, 2]
        if i != w:
            out[i, 0], out[i, 1], out[i, 2] = x, y, z
    for i in range(out.shape[0]):
        length = np.sqrt(out[i, 0] ** 2 + out[i, 1] ** 2 + out[i, 2] ** 2)
        if length > 0.0:
            for k in range(3):
                out[i, k] /= length
        else:
            out[i, 0], out[i, 1], out[i, 2] = 0.0, 0.0, 1.0
