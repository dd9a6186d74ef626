"""numba kernels of :func:`tangentkit.tangentspace.encode_at` (see there for the meaning)."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def unit_rows(vectors):
    """(n, 3) rows of ``vectors`` made unit; zero rows stay zero."""
    out = np.zeros(vectors.shape)
    for i in range(vectors.shape[0]):
        x, y, z = vectors[i, 0], vectors[i, 1], vectors[i, 2]
        length = np.sqrt(x * x + y * y + z * z)
        if length > 0:
            out[i, 0], out[i, 1], out[i, 2] = x / length, y / length, z / length
    return out


@njit(cache=True, nogil=True)
def encode(targets, tangents, unit_normals, triangles, barycentrics, sign_y, threshold):
    """Tangent-space coefficients of ``targets`` in the frames interpolated at (triangle, barycentrics).

    ``unit_normals``: the per-corner normals, unit or zero (:func:`unit_rows`), interpolated as they are.
    Called with read-only C-contiguous float64 arrays (triangles int64) and two floats: one signature.
    Returns (k, 3) unit coefficients (green times ``sign_y``) and a (k,) bool mask of singular frames,
    encoded in a frame made from the interpolated normal alone.
    """
    k = triangles.shape[0]
    out = np.empty((k, 3))
    singular = np.zeros(k, dtype=np.bool_)
    for i in range(k):
        f = triangles[i]
        tx = ty = tz = nx = ny = nz = w = 0.0
        for c in range(3):
            corner = 3 * f + c
            weight = barycentrics[i, c]
            tx += weight * tangents[corner, 0]
            ty += weight * tangents[corner, 1]
            tz += weight * tangents[corner, 2]
            w += weight * tangents[corner, 3]
            nx += weight * unit_normals[corner, 0]
            ny += weight * unit_normals[corner, 1]
            nz += weight * unit_normals[corner, 2]
        s = -1.0 if w < 0 else 1.0
        bx, by, bz = s * (ny * tz - nz * ty), s * (nz * tx - nx * tz), s * (nx * ty - ny * tx)
        # rows of the adjugate of [t b n]
        r0x, r0y, r0z = by * nz - bz * ny, bz * nx - bx * nz, bx * ny - by * nx
        r1x, r1y, r1z = ny * tz - nz * ty, nz * tx - nx * tz, nx * ty - ny * tx
        r2x, r2y, r2z = ty * bz - tz * by, tz * bx - tx * bz, tx * by - ty * bx
        det = tx * r0x + ty * r0y + tz * r0z
        size = np.sqrt(tx * tx + ty * ty + tz * tz) * np.sqrt(bx * bx + by * by + bz * bz) * np.sqrt(nx * nx + ny * ny + nz * nz)
        px, py, pz = targets[i, 0], targets[i, 1], targets[i, 2]
        if abs(det) > threshold * size:
            d = -1.0 if det < 0 else 1.0
            cx = d * (r0x * px + r0y * py + r0z * pz)
            cy = d * (r1x * px + r1y * py + r1z * pz)
            cz = d * (r2x * px + r2y * py + r2z * pz)
        else:
            singular[i] = True
            length = np.sqrt(nx * nx + ny * ny + nz * nz)
            if length > 0:
                ux, uy, uz = nx / length, ny / length, nz / length
            else:
                ux, uy, uz = 0.0, 0.0, 1.0
            if abs(ux) < 0.9:
                hx, hy, hz = 1.0, 0.0, 0.0
            else:
                hx, hy, hz = 0.0, 1.0, 0.0
            dot = hx * ux + hy * uy + hz * uz
            ex, ey, ez = hx - ux * dot, hy - uy * dot, hz - uz * dot
            length = np.sqrt(ex * ex + ey * ey + ez * ez)
            ex, ey, ez = ex / length, ey / length, ez / length
            fx, fy, fz = uy * ez - uz * ey, uz * ex - ux * ez, ux * ey - uy * ex
            cx = ex * px + ey * py + ez * pz
            cy = fx * px + fy * py + fz * pz
            cz = ux * px + uy * py + uz * pz
        length = np.sqrt(cx * cx + cy * cy + cz * cz)
        if length > 0:
            out[i, 0], out[i, 1], out[i, 2] = cx / length, sign_y * cy / length, cz / length
        else:
            out[i, 0], out[i, 1], out[i, 2] = 0.0, 0.0, 1.0
    return out, singular
