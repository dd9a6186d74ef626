"""Per-corner tangent frames: MikkTSpace (exactly), Lengyel, analytic.

PLACEHOLDER from the skeleton commit: only ``lengyel`` is implemented so that other stages can be
built against the signature. The tangents work replaces this module.
"""

from __future__ import annotations

import numpy as np

from ._errors import OptionError
from ._validate import float_array, index_array

__all__ = ["corner_tangents"]


def corner_tangents(positions, normals, uvs, faces=None, *, method="mikktspace") -> np.ndarray:
    """Per-corner tangents ``(3m, 4)``: unit xyz, w = +-1; corner k is face k // 3, vertex k % 3."""
    positions = float_array("positions", positions, 3)
    normals = float_array("normals", normals, 3, rows=positions.shape[0])
    uvs = float_array("uvs", uvs, 2, rows=positions.shape[0])
    if faces is None:
        faces = np.arange(positions.shape[0]).reshape(-1, 3)
    faces = index_array("faces", faces, 3, positions.shape[0])
    if method != "lengyel":
        raise OptionError(f"method {method!r} is not implemented yet in the skeleton")
    p, t = positions[faces], uvs[faces]
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    d1, d2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    det = d1[:, 0] * d2[:, 1] - d2[:, 0] * d1[:, 1]
    sdir = e1 * d2[:, 1:2] - e2 * d1[:, 1:2]
    tdir = e2 * d1[:, 0:1] - e1 * d2[:, 0:1]
    sign = np.where(det < 0, -1.0, 1.0)[:, None]
    acc_t = np.zeros_like(positions)
    acc_b = np.zeros_like(positions)
    for c in range(3):
        np.add.at(acc_t, faces[:, c], sdir * sign)
        np.add.at(acc_b, faces[:, c], tdir * sign)
    n = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    tt = acc_t - n * np.sum(acc_t * n, axis=1, keepdims=True)
    tt /= np.linalg.norm(tt, axis=1, keepdims=True)
    w = np.where(np.sum(np.cross(n, tt) * acc_b, axis=1) < 0, -1.0, 1.0)
    out = np.empty((faces.size, 4))
    out[:, :3] = tt[faces.reshape(-1)]
    out[:, 3] = w[faces.reshape(-1)]
    return out
