"""The synced tangent space: the one place that encodes and decodes tangent-space normals.

A renderer using MikkTSpace decodes a tangent-space normal map per pixel like this::

    T, N, w  = barycentric interpolation of the corner tangents and normals, NOT renormalized
    B        = sign(w) * cross(N, T)
    n_world  = normalize(c.x * T + c.y * B + c.z * N),   c = 2 * rgb - 1

:func:`decode_normals` is exactly that, and :func:`encode_normals` its exact inverse: it solves with the
inverse of the (generally not orthonormal) matrix ``[T B N]``, never its transpose. The baker and the
checker both go through this module, so what one writes the other reads back unchanged.

References
----------
Mikkelsen, M. S. (2008). Simulation of wrinkled surfaces revisited. MSc thesis, University of Copenhagen.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from ._errors import OptionError
from ._validate import read_only

__all__ = ["interpolate_frames", "encode_normals", "encode_at", "decode_normals", "to_rgb", "from_rgb"]

# a basis whose determinant is below this (relative to |T| |B| |N|) cannot be inverted meaningfully
_SINGULAR = 1e-8


def interpolate_frames(tangents: np.ndarray, normals: np.ndarray, triangles: np.ndarray, barycentrics: np.ndarray) -> np.ndarray:
    """The renderer's per-pixel basis ``[T B N]`` at points on the mesh.

    Parameters
    ----------
    tangents : (3m, 4) float
        Per-corner tangents (xyz, w = +-1), as returned by :func:`tangentkit.corner_tangents`.
    normals : (3m, 3) float
        Per-corner normals; each is normalized (as a renderer's vertex normals are) before interpolation.
    triangles : (k,) int
        The face each point lies on.
    barycentrics : (k, 3) float
        The point's weights of the face's corners 0, 1, 2.

    Returns
    -------
    (k, 3, 3) float64
        Columns T, B, N: the interpolated tangent and normal (not renormalized) and
        ``B = sign(w) * cross(N, T)``.
    """
    tangents = np.asarray(tangents, dtype=np.float64)
    normals = np.asarray(normals, dtype=np.float64)
    triangles = np.asarray(triangles, dtype=np.int64)
    weights = np.asarray(barycentrics, dtype=np.float64)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    unit = np.divide(normals, length, out=np.zeros_like(normals), where=length > 0)
    corners = 3 * triangles[:, None] + np.arange(3)
    t = np.einsum("kc,kcj->kj", weights, tangents[corners, :3])
    n = np.einsum("kc,kcj->kj", weights, unit[corners])
    w = np.einsum("kc,kc->k", weights, tangents[corners, 3])
    b = np.where(w < 0, -1.0, 1.0)[:, None] * np.cross(n, t)
    return np.stack([t, b, n], axis=2)


def _sign_y(y: str) -> float:
    if y not in ("+", "-"):
        raise OptionError(f"y must be '+' (OpenGL, glTF, Blender) or '-' (DirectX), got {y!r}")
    return 1.0 if y == "+" else -1.0


def encode_normals(normals: np.ndarray, frames: np.ndarray, *, y: Literal["+", "-"] = "+") -> tuple[np.ndarray, np.ndarray]:
    """Tangent-space coefficients that :func:`decode_normals` turns back into ``normals``.

    Parameters
    ----------
    normals : (k, 3) float
        Target shading normals in object space (any length; only the direction is encoded).
    frames : (k, 3, 3) float
        Bases from :func:`interpolate_frames`.
    y : {'+', '-'}
        Green channel convention: '+' is +Y up (OpenGL, glTF, Blender), '-' flips it (DirectX).

    Returns
    -------
    coefficients : (k, 3) float64
        Unit vectors ``c`` with ``normalize(M @ c)`` equal to the target direction (``M = [T B N]``).
    singular : (k,) bool
        Rows whose basis was singular (zero tangent, tangent parallel to the normal): they are encoded
        in an orthonormal frame built from N alone, and the caller should count them.

    Notes
    -----
    Positive scaling of ``c`` does not change the decoded direction, so ``c`` is normalized to unit length
    and fits the ``rgb = (c + 1) / 2`` encoding. A target that points away from N gets a negative
    ``c.z``; it is kept (a renderer decodes it faithfully), not clamped.
    """
    normals = np.asarray(normals, dtype=np.float64)
    frames = np.asarray(frames, dtype=np.float64)
    t, b, n = frames[:, :, 0], frames[:, :, 1], frames[:, :, 2]
    # rows of the inverse of the matrix with columns t, b, n, by cross products (adjugate / det)
    bn, nt, tb = np.cross(b, n), np.cross(n, t), np.cross(t, b)
    det = np.einsum("kj,kj->k", t, bn)
    size = np.linalg.norm(t, axis=1) * np.linalg.norm(b, axis=1) * np.linalg.norm(n, axis=1)
    singular = ~(np.abs(det) > _SINGULAR * size)
    coefficients = np.stack([np.einsum("kj,kj->k", r, normals) for r in (bn, nt, tb)], axis=1)
    coefficients *= np.where(det < 0, -1.0, 1.0)[:, None]  # divide by det up to a positive factor
    if singular.any():
        coefficients[singular] = _encode_orthonormal(normals[singular], n[singular])
    length = np.linalg.norm(coefficients, axis=1, keepdims=True)
    coefficients = np.divide(coefficients, length, out=np.tile([0.0, 0.0, 1.0], (len(length), 1)), where=length > 0)
    coefficients[:, 1] *= _sign_y(y)
    return coefficients, singular


def _encode_orthonormal(targets: np.ndarray, normals: np.ndarray) -> np.ndarray:
    frame = _orthonormal_frames(normals)
    return np.einsum("kji,kj->ki", frame, targets)


def _orthonormal_frames(normals: np.ndarray) -> np.ndarray:
    """(k, 3, 3) columns T, B, N of a right-handed orthonormal frame around each normal."""
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    n = np.divide(normals, length, out=np.tile([0.0, 0.0, 1.0], (len(length), 1)), where=length > 0)
    helper = np.where(np.abs(n[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    t = helper - n * np.einsum("kj,kj->k", helper, n)[:, None]
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    return np.stack([t, np.cross(n, t), n], axis=2)


def decode_normals(coefficients: np.ndarray, frames: np.ndarray, *, y: Literal["+", "-"] = "+") -> np.ndarray:
    """Object-space unit normals from tangent-space coefficients, as a MikkTSpace renderer computes them.

    Parameters
    ----------
    coefficients : (k, 3) float
        ``c = 2 * rgb - 1`` read from the map.
    frames : (k, 3, 3) float
        Bases from :func:`interpolate_frames`.
    y : {'+', '-'}
        Green channel convention of the map.

    Returns
    -------
    (k, 3) float64
        ``normalize(c.x T + c.y B + c.z N)``; where that vector is zero, the interpolated normal.
    """
    c = np.array(coefficients, dtype=np.float64)
    c[:, 1] *= _sign_y(y)
    frames = np.asarray(frames, dtype=np.float64)
    world = np.einsum("kij,kj->ki", frames, c)
    length = np.linalg.norm(world, axis=1, keepdims=True)
    fallback = frames[:, :, 2]
    fallback = fallback / np.linalg.norm(fallback, axis=1, keepdims=True).clip(1e-300)
    return np.where(length > 0, world / np.where(length > 0, length, 1.0), fallback)


def to_rgb(coefficients: np.ndarray) -> np.ndarray:
    """``(c + 1) / 2``: coefficients in [-1, 1] to colours in [0, 1]."""
    return (np.asarray(coefficients) + 1.0) / 2.0


def from_rgb(rgb: np.ndarray) -> np.ndarray:
    """``2 * rgb - 1``: colours in [0, 1] to coefficients in [-1, 1]."""
    return 2.0 * np.asarray(rgb, dtype=np.float64) - 1.0


def encode_at(
    normals, tangents, corner_normals, triangles, barycentrics, *, y: Literal["+", "-"] = "+", unit_normals: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """``encode_normals(normals, interpolate_frames(tangents, corner_normals, triangles, barycentrics), y=y)``, fused.

    The same arithmetic, one point at a time in a compiled loop (no (k, 3, 3) temporaries), for the
    baker's millions of samples. Results agree with the two-step form to rounding.

    Parameters
    ----------
    normals : (k, 3) float
        Target directions in object space.
    tangents : (3m, 4) float
        Per-corner tangents.
    corner_normals : (3m, 3) float
        Per-corner normals (normalized before interpolation, as in :func:`interpolate_frames`).
    triangles : (k,) int
    barycentrics : (k, 3) float
    y : {'+', '-'}
    unit_normals : bool
        True when every corner normal is already unit or zero (the baker's, made unit once per bake): they
        are then interpolated as they are, not made unit again on each call.

    Returns
    -------
    coefficients : (k, 3) float64
    singular : (k,) bool
    """
    from ._tangentspace_kernels import encode, unit_rows

    sign_y = _sign_y(y)
    # read-only C-contiguous views (no copy where the dtype and layout fit): one kernel signature,
    # whether the caller's arrays are writable or frozen Mesh arrays
    corner_normals = read_only(corner_normals, np.float64)
    if not unit_normals:
        corner_normals = read_only(unit_rows(corner_normals), np.float64)  # once per call, not per sample and corner
    return encode(
        read_only(normals, np.float64),
        read_only(tangents, np.float64),
        corner_normals,
        read_only(triangles, np.int64),
        read_only(barycentrics, np.float64),
        float(sign_y),
        float(_SINGULAR),
    )
