"""Organic test meshes for the unwrap benchmark: smooth bumpy blobs and a bumpy torus of a chosen size."""

from __future__ import annotations

import numpy as np


def _cube_sphere(n: int) -> tuple[np.ndarray, np.ndarray]:
    """A unit sphere from a cube with ``n`` x ``n`` quads per side: 12 n^2 triangles (welded vertices)."""
    grid = np.linspace(-1.0, 1.0, n + 1)
    u, v = np.meshgrid(grid, grid, indexing="ij")
    one = np.ones_like(u)
    sides = []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            coords = [None, None, None]
            coords[axis] = sign * one
            others = [a for a in range(3) if a != axis]
            # orient every side so that (u, v) x normal is counter-clockwise seen from outside
            first, second = (u, v) if sign > 0 else (v, u)
            if axis == 1:
                first, second = second, first
            coords[others[0]], coords[others[1]] = first, second
            sides.append(np.stack(coords, axis=-1).reshape(-1, 3))
    positions = np.concatenate(sides)
    index = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = index[:-1, :-1], index[1:, :-1], index[1:, 1:], index[:-1, 1:]
    quad = np.stack([np.stack([a, b, c], -1), np.stack([a, c, d], -1)], 2).reshape(-1, 3)
    faces = np.concatenate([quad + k * (n + 1) ** 2 for k in range(6)])
    # weld the shared cube edges
    key = np.round(positions * (4 * n), 0).astype(np.int64)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    positions = positions[first]
    faces = inverse.reshape(-1)[faces]
    positions /= np.linalg.norm(positions, axis=1, keepdims=True)
    # make every face face outward
    p = positions[faces]
    outward = np.einsum("ij,ij->i", np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), p.sum(axis=1)) < 0
    faces[outward] = faces[outward][:, ::-1]
    return positions, faces


def _bumps(directions: np.ndarray, seed: int, count: int = 12, frequency: float = 3.0) -> np.ndarray:
    """A smooth random field on the unit sphere: sum of ``count`` plane waves, values about in [-1, 1]."""
    rng = np.random.default_rng(seed)
    waves = rng.standard_normal((count, 3))
    waves *= frequency * rng.uniform(0.5, 1.0, (count, 1)) / np.linalg.norm(waves, axis=1, keepdims=True)
    phases = rng.uniform(0, 2 * np.pi, count)
    return np.sin(directions @ waves.T + phases).sum(axis=1) / np.sqrt(count)


def blob(triangles: int, *, seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """A deformed sphere (low-frequency bumps plus fine ridges) with about ``triangles`` triangles."""
    n = max(2, int(round(np.sqrt(triangles / 12))))
    directions, faces = _cube_sphere(n)
    radius = 1.0 + 0.25 * _bumps(directions, seed) + 0.03 * _bumps(directions, seed + 1, 24, 12.0)
    stretch = np.array([1.3, 1.0, 0.8])
    return directions * radius[:, None] * stretch, faces


def bumpy_torus(triangles: int, *, seed: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """A torus (radii 1 and 0.35) with smooth bumps, about ``triangles`` triangles."""
    minor = max(3, int(round(np.sqrt(triangles / 2 / 2.5))))
    major = max(3, int(round(triangles / 2 / minor)))
    phi, theta = np.meshgrid(np.arange(major) * 2 * np.pi / major, np.arange(minor) * 2 * np.pi / minor, indexing="ij")
    tube = 0.35 * (1.0 + 0.3 * _bumps(np.stack([np.cos(phi), np.sin(phi), np.cos(theta)], -1).reshape(-1, 3), seed).reshape(phi.shape))
    positions = np.stack([(1 + tube * np.cos(theta)) * np.cos(phi), (1 + tube * np.cos(theta)) * np.sin(phi), tube * np.sin(theta)], -1).reshape(-1, 3)
    index = np.arange(major * minor).reshape(major, minor)
    a = index
    b = np.roll(index, -1, axis=0)
    c = np.roll(b, -1, axis=1)
    d = np.roll(index, -1, axis=1)
    faces = np.stack([np.stack([a, b, c], -1), np.stack([a, c, d], -1)], 2).reshape(-1, 3)
    return positions, faces
