"""numba kernel of Mesh.vertex_normals (see mesh.py for the meaning)."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def angle_weighted_normals(positions, faces, first, out):
    """Unit sums of face normals, each weighted by the face's angle at the corner, at each welded vertex
    (the weighting Blender uses for the smooth normals of a mesh without custom normals).

    ``first[i]`` is the welded representative of vertex i; ``out`` (n, 3) receives every vertex's
    normal, +z where the sum is zero (isolated vertices, faces that cancel). Each face's edges are
    divided by their largest component before the cross product, so tiny and huge meshes neither
    under- nor overflow; faces without area add nothing.
    """
    out[:] = 0.0
    e = np.empty((3, 3))
    for f in range(faces.shape[0]):
        scale = 0.0
        for k in range(3):
            a, b = faces[f, k], faces[f, (k + 1) % 3]
            for c in range(3):
                e[k, c] = positions[b, c] - positions[a, c]  # edge k runs from corner k to corner k + 1
                scale = max(scale, abs(e[k, c]))
        if not scale > 0.0:
            continue
        for k in range(3):
            for c in range(3):
                e[k, c] /= scale
        nx = e[0, 1] * e[2, 2] - e[0, 2] * e[2, 1]
        ny = e[0, 2] * e[2, 0] - e[0, 0] * e[2, 2]
        nz = e[0, 0] * e[2, 1] - e[0, 1] * e[2, 0]
        nx, ny, nz = -nx, -ny, -nz  # e0 x (-e2): corner 0's two edges, counter-clockwise
        length = np.sqrt(nx * nx + ny * ny + nz * nz)
        if not length > 0.0:
            continue
        nx, ny, nz = nx / length, ny / length, nz / length
        for k in range(3):
            # the angle at corner k, between edge k (out of k) and the previous edge reversed (into k, backwards)
            j = (k + 2) % 3
            ux, uy, uz = e[k, 0], e[k, 1], e[k, 2]
            vx, vy, vz = -e[j, 0], -e[j, 1], -e[j, 2]
            cx, cy, cz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
            angle = np.arctan2(np.sqrt(cx * cx + cy * cy + cz * cz), ux * vx + uy * vy + uz * vz)
            w = first[faces[f, k]]
            out[w, 0] += nx * angle
            out[w, 1] += ny * angle
            out[w, 2] += nz * angle
    for i in range(out.shape[0]):
        w = first[i]
        if i != w:
            out[i, 0], out[i, 1], out[i, 2] = out[w, 0], out[w, 1], out[w, 2]
    for i in range(out.shape[0]):
        length = np.sqrt(out[i, 0] ** 2 + out[i, 1] ** 2 + out[i, 2] ** 2)
        if length > 0.0:
            for k in range(3):
                out[i, k] /= length
        else:
            out[i, 0], out[i, 1], out[i, 2] = 0.0, 0.0, 1.0
