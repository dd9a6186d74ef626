"""Parametric surfaces with exact tangent frames, and generators of their UV-mapped meshes.

Each surface maps ``(u, v)`` in ``[0, 1]^2`` (origin bottom-left, v up, the library's UV convention) to a
point, and knows its exact outward normal and tangent frame there. The generators (:func:`plane`,
:func:`uv_sphere`, :func:`cylinder`, :func:`torus`) sample the same parametrization on a regular grid and
return a :class:`tangentkit.Mesh` with those normals and UVs: the UV seam is split (the vertices at
``u = 0`` and ``u = 1`` are distinct), so the mesh's UVs are the parameters themselves. Seam vertices are bit-identical in position and normal
to their partners (periodic parameters are evaluated modulo 1).

Axes are z-up for the sphere, cylinder and torus (the axis of revolution is z, ``u`` runs
counter-clockwise about +z starting on +x); the plane lies in z = 0 facing +z. Every surface is
right-handed: ``w = +1`` and ``cross(normal, tangent)`` points along dP/dv.

Examples
--------
>>> mesh = torus(segments=16, rings=8)
>>> mesh.n_faces
256
>>> Torus().tangents([[0.0, 0.0]])
array([[0., 1., 0., 1.]])
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._errors import OptionError
from ._validate import count, float_array
from .mesh import Mesh

__all__ = ["Surface", "Plane", "UVSphere", "Cylinder", "Torus", "plane", "uv_sphere", "cylinder", "torus"]

TAU = 2.0 * math.pi


def _positive(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) or not math.isfinite(value) or value <= 0:
        raise OptionError(f"{name} must be a positive number, got {value!r}")
    return float(value)



class Surface:
    """A parametric surface ``P(u, v)``, ``(u, v)`` in ``[0, 1]^2``.

    Subclasses implement ``_evaluate(u, v) -> (positions, normals, dP/du direction, dP/dv direction)``.
    """

    def _evaluate(self, u, v):  # pragma: no cover - abstract
        raise NotImplementedError

    def _uv(self, uvs):
        uvs = float_array("uvs", uvs, 2)
        return uvs[:, 0], uvs[:, 1]

    def positions(self, uvs) -> np.ndarray:
        """Points ``(k, 3)`` at the parameters ``uvs`` ``(k, 2)``."""
        return self._evaluate(*self._uv(uvs))[0]

    def normals(self, uvs) -> np.ndarray:
        """Unit outward normals ``(k, 3)`` at ``uvs``."""
        return self._evaluate(*self._uv(uvs))[1]

    def tangents(self, uvs) -> np.ndarray:
        """Exact tangent frames ``(k, 4)`` at ``uvs``: unit dP/du (its limit direction at a pole) and w.

        ``w`` is the sign of ``dot(cross(normal, tangent), dP/dv)``: +1 everywhere on these surfaces.
        """
        _, normal, du, dv = self._evaluate(*self._uv(uvs))
        out = np.empty((du.shape[0], 4))
        out[:, :3] = du / np.linalg.norm(du, axis=1, keepdims=True) + 0.0  # no -0.0
        out[:, 3] = np.where(np.einsum("ij,ij->i", np.cross(normal, out[:, :3]), dv) < 0, -1.0, 1.0)
        return out

    def mesh(self, segments: int, rings: int) -> Mesh:
        """The surface sampled on a ``segments`` (along u) by ``rings`` (along v) grid, seam split."""
        segments = count("segments", segments, minimum=self._least[0])
        rings = count("rings", rings, minimum=self._least[1])
        u, v = np.meshgrid(np.arange(segments + 1) / segments, np.arange(rings + 1) / rings)
        uvs = np.column_stack([u.ravel(), v.ravel()])
        index = np.arange((rings + 1) * (segments + 1)).reshape(rings + 1, segments + 1)
        a, b = index[:-1, :-1].ravel(), index[:-1, 1:].ravel()
        c, d = index[1:, 1:].ravel(), index[1:, :-1].ravel()
        faces = np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
        positions, normals, _, _ = self._evaluate(uvs[:, 0], uvs[:, 1])
        return Mesh(positions, faces, normals=normals, uvs=uvs, name=type(self).__name__.lower())

    _least = (1, 1)


@dataclass(frozen=True)
class Plane(Surface):
    """The rectangle ``x = width (u - 1/2)``, ``y = height (v - 1/2)``, ``z = 0``, facing +z."""

    width: float = 1.0
    height: float = 1.0

    def __post_init__(self):
        _positive("width", self.width)
        _positive("height", self.height)

    def _evaluate(self, u, v):
        zero, one = np.zeros_like(u), np.ones_like(u)
        positions = np.column_stack([self.width * (u - 0.5), self.height * (v - 0.5), zero])
        return positions, np.column_stack([zero, zero, one]), np.column_stack([one, zero, zero]), np.column_stack([zero, one, zero])


@dataclass(frozen=True)
class UVSphere(Surface):
    """The lat-long sphere: longitude ``2 pi u`` about +z from +x, latitude from the south pole (v = 0) to the north (v = 1).

    ``P = radius (sin(pi v) cos(2 pi u), sin(pi v) sin(2 pi u), -cos(pi v))``. At the poles dP/du
    vanishes; its limit direction ``(-sin 2 pi u, cos 2 pi u, 0)`` is the tangent there.
    """

    radius: float = 1.0

    def __post_init__(self):
        _positive("radius", self.radius)

    def _evaluate(self, u, v):
        phi, theta = TAU * np.mod(u, 1.0), math.pi * v  # u = 1 is bit-identical to u = 0
        s, c = np.sin(theta), -np.cos(theta)
        # exact poles: sin(pi) is 1.2e-16 in floating point, which would make slivers of the pole fans
        s = np.where((v == 0.0) | (v == 1.0), 0.0, s)
        normal = np.column_stack([s * np.cos(phi), s * np.sin(phi), c])
        du = np.column_stack([-np.sin(phi), np.cos(phi), np.zeros_like(u)])
        dv = np.column_stack([-c * np.cos(phi), -c * np.sin(phi), s])
        return self.radius * normal, normal, du, dv

    def mesh(self, segments: int, rings: int) -> Mesh:
        """Lat-long grid; each pole is a fan of ``segments`` triangles, one pole vertex each at ``u = (i + 1/2) / segments``."""
        segments = count("segments", segments, minimum=3)
        rings = count("rings", rings, minimum=2)
        u = np.arange(segments + 1) / segments
        rows = [np.column_stack([(np.arange(segments) + 0.5) / segments, np.zeros(segments)])]
        rows += [np.column_stack([u, np.full(segments + 1, j / rings)]) for j in range(1, rings)]
        rows += [np.column_stack([(np.arange(segments) + 0.5) / segments, np.ones(segments)])]
        uvs = np.concatenate(rows)

        def ring(j):  # first vertex of latitude row j (1 .. rings - 1)
            return segments + (j - 1) * (segments + 1)

        i = np.arange(segments)
        faces = [np.column_stack([i, ring(1) + i + 1, ring(1) + i])]  # south fan
        for j in range(1, rings - 1):
            a, b = ring(j) + i, ring(j) + i + 1
            c, d = ring(j + 1) + i + 1, ring(j + 1) + i
            faces += [np.column_stack([a, b, c]), np.column_stack([a, c, d])]
        north = ring(rings - 1) + (segments + 1)
        faces.append(np.column_stack([ring(rings - 1) + i, ring(rings - 1) + i + 1, north + i]))
        positions, normals, _, _ = self._evaluate(uvs[:, 0], uvs[:, 1])
        return Mesh(positions, np.concatenate(faces), normals=normals, uvs=uvs, name="uv_sphere")


@dataclass(frozen=True)
class Cylinder(Surface):
    """The open cylinder ``(r cos 2 pi u, r sin 2 pi u, height (v - 1/2))`` about z, no caps."""

    radius: float = 1.0
    height: float = 2.0

    def __post_init__(self):
        _positive("radius", self.radius)
        _positive("height", self.height)

    _least = (3, 1)

    def _evaluate(self, u, v):
        phi = TAU * np.mod(u, 1.0)  # u = 1 is bit-identical to u = 0
        zero = np.zeros_like(u)
        normal = np.column_stack([np.cos(phi), np.sin(phi), zero])
        positions = np.column_stack([self.radius * normal[:, 0], self.radius * normal[:, 1], self.height * (v - 0.5)])
        du = np.column_stack([-np.sin(phi), np.cos(phi), zero])
        return positions, normal, du, np.column_stack([zero, zero, np.ones_like(u)])


@dataclass(frozen=True)
class Torus(Surface):
    """The ring torus about z: ``u`` around the axis from +x, ``v`` around the tube from its outer equator, upward.

    ``P = ((R + r cos 2 pi v) cos 2 pi u, (R + r cos 2 pi v) sin 2 pi u, r sin 2 pi v)`` with
    ``R = major_radius > r = minor_radius > 0``.
    """

    major_radius: float = 1.0
    minor_radius: float = 0.35

    def __post_init__(self):
        _positive("major_radius", self.major_radius)
        _positive("minor_radius", self.minor_radius)
        if self.minor_radius >= self.major_radius:
            raise OptionError(f"minor_radius must be smaller than major_radius, got {self.minor_radius!r} >= {self.major_radius!r}")

    _least = (3, 3)

    def _evaluate(self, u, v):
        phi, theta = TAU * np.mod(u, 1.0), TAU * np.mod(v, 1.0)  # both seams bit-identical
        cp, sp, ct, st = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta)
        normal = np.column_stack([ct * cp, ct * sp, st])
        ring = self.major_radius + self.minor_radius * ct
        positions = np.column_stack([ring * cp, ring * sp, self.minor_radius * st])
        du = np.column_stack([-sp, cp, np.zeros_like(u)])
        dv = np.column_stack([-st * cp, -st * sp, ct])
        return positions, normal, du, dv


def plane(width: float = 1.0, height: float = 1.0, *, segments: int = 1, rings: int = 1) -> Mesh:
    """A ``width`` x ``height`` rectangle in z = 0 facing +z, ``segments`` x ``rings`` quads (two triangles each); see :class:`Plane`."""
    return Plane(width, height).mesh(segments, rings)


def uv_sphere(radius: float = 1.0, *, segments: int = 32, rings: int = 16) -> Mesh:
    """A lat-long sphere, z up, seam at u = 0 split, pole fans with exact pole positions; see :class:`UVSphere`."""
    return UVSphere(radius).mesh(segments, rings)


def cylinder(radius: float = 1.0, height: float = 2.0, *, segments: int = 32, rings: int = 1) -> Mesh:
    """An open cylinder about z centred at the origin, seam at u = 0 split; see :class:`Cylinder`."""
    return Cylinder(radius, height).mesh(segments, rings)


def torus(major_radius: float = 1.0, minor_radius: float = 0.35, *, segments: int = 64, rings: int = 32) -> Mesh:
    """A ring torus about z, ``segments`` around the axis and ``rings`` around the tube, both seams split; see :class:`Torus`."""
    return Torus(major_radius, minor_radius).mesh(segments, rings)
