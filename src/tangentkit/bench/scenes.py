"""The bench's own generated scene: a plane whose high mesh has detail finer than a texel in one half.

Low: the unit square ``x, y in [-1/2, 1/2]``, ``z = 0``, facing +z, UVs ``u = x + 1/2``, ``v = y + 1/2``
(tangent +x, bitangent +y, so tangent-space coefficients are the object-space normal). High: the height
field ``z = h(x, y)`` sampled on a regular grid, with its exact normals ``normalize(-h_x, -h_y, 1)``::

    h = broad * sin(2 pi x) sin(2 pi y)  +  [x < 0] fine * sin(2 pi waves x) sin(2 pi waves y)

``waves`` periods across the square are finer than a texel of a map smaller than ``waves`` texels; the
right half (``u > 1/2``) carries only the broad wave, which every map size resolves. Rays run straight
down onto the height field (the low normal is +z everywhere), so a sample at ``(u, v)`` reads the high
mesh at ``(x, y) = (u - 1/2, v - 1/2)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..mesh import Mesh

_TAU = 2.0 * np.pi


@dataclass(frozen=True, eq=False)
class DetailPlane:
    high: Mesh
    low: Mesh
    broad: float
    fine: float
    waves: int

    @property
    def reach(self) -> float:
        """A ray extent (front and rear) that covers the whole height field."""
        return 1.5 * (self.broad + self.fine) + 1e-3

    def normals(self, x, y) -> np.ndarray:
        """Exact unit normals ``(k, 3)`` of the height field at ``x, y`` (k,)."""
        x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
        k = _TAU * self.waves
        hx = self.broad * _TAU * np.cos(_TAU * x) * np.sin(_TAU * y)
        hy = self.broad * _TAU * np.sin(_TAU * x) * np.cos(_TAU * y)
        left = x < 0
        hx = hx + np.where(left, self.fine * k * np.cos(k * x) * np.sin(k * y), 0.0)
        hy = hy + np.where(left, self.fine * k * np.sin(k * x) * np.cos(k * y), 0.0)
        n = np.column_stack([-hx, -hy, np.ones_like(hx)])
        return n / np.linalg.norm(n, axis=1, keepdims=True)


def detail_plane(*, waves: int = 48, fine: float = 0.004, broad: float = 0.02, resolution: int = 512) -> DetailPlane:
    """The scene; ``resolution`` vertices per side of the high grid (``2 (resolution - 1)^2`` triangles).

    ``waves`` must be even, so the fine term vanishes on ``x = 0`` and the surface is continuous there.
    """
    from ..surfaces import plane

    x = np.linspace(-0.5, 0.5, resolution)
    gx, gy = np.meshgrid(x, x)
    gx, gy = gx.ravel(), gy.ravel()
    k = _TAU * waves
    z = broad * np.sin(_TAU * gx) * np.sin(_TAU * gy) + np.where(gx < 0, fine * np.sin(k * gx) * np.sin(k * gy), 0.0)
    index = np.arange(resolution * resolution).reshape(resolution, resolution)
    a, b, c, d = index[:-1, :-1].ravel(), index[:-1, 1:].ravel(), index[1:, 1:].ravel(), index[1:, :-1].ravel()
    faces = np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    scene = DetailPlane(None, None, float(broad), float(fine), int(waves))
    high = Mesh(np.column_stack([gx, gy, z]), faces, normals=scene.normals(gx, gy), name="detail_plane")
    low = plane(1.0, 1.0, segments=1, rings=1)
    return DetailPlane(high, low, float(broad), float(fine), int(waves))


def texel_angles(image: np.ndarray, reference: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Degrees between two normal maps' texels (rgb ``(n + 1) / 2``) on the covered texels ``mask``."""
    a = 2.0 * np.asarray(image, dtype=np.float64)[mask][:, :3] - 1.0
    b = 2.0 * np.asarray(reference, dtype=np.float64)[mask][:, :3] - 1.0
    cross = np.linalg.norm(np.cross(a, b), axis=1)
    return np.degrees(np.arctan2(cross, np.einsum("kj,kj->k", a, b)))
