"""The mesh: a frozen dataclass of NumPy arrays, validated at construction."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ._errors import MeshError
from ._validate import float_array, index_array

__all__ = ["Mesh"]


@dataclass(frozen=True, eq=False)
class Mesh:
    """A triangle mesh with optional per-vertex attributes.

    Parameters
    ----------
    positions : (n, 3) float64
        Vertex positions. Any real dtype is accepted and converted.
    faces : (m, 3) int64
        Vertex indices, counter-clockwise = front.
    normals : (n, 3) float64, optional
        Vertex normals (not required to be unit; they are normalized where used).
    uvs : (n, 2) float64, optional
        Texture coordinates, origin bottom-left, v up (see the README's conventions).
    tangents : (n, 4) float64, optional
        Vertex tangents: xyz and the bitangent sign w = +-1.

    Notes
    -----
    Vertices are never merged: a vertex on a UV seam or a mirror split is two vertices, and stays two.
    Arrays are stored read-only; use :meth:`replace` to derive a new mesh.

    Examples
    --------
    >>> import numpy as np
    >>> mesh = Mesh(np.eye(3), [[0, 1, 2]])
    >>> mesh.n_vertices, mesh.n_faces
    (3, 1)
    """

    positions: np.ndarray
    faces: np.ndarray
    normals: np.ndarray | None = None
    uvs: np.ndarray | None = None
    tangents: np.ndarray | None = None
    name: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        positions = float_array("positions", self.positions, 3)
        n = positions.shape[0]
        faces = index_array("faces", self.faces, 3, n)
        values = {"positions": positions, "faces": faces}
        for attribute, columns in (("normals", 3), ("uvs", 2), ("tangents", 4)):
            value = getattr(self, attribute)
            if value is not None:
                values[attribute] = float_array(attribute, value, columns, rows=n)
        if "tangents" in values:
            w = values["tangents"][:, 3]
            if not np.all(np.abs(w) == 1.0):
                bad = np.flatnonzero(np.abs(w) != 1.0)[:8].tolist()
                raise MeshError(f"tangents w must be +1 or -1, got other values at rows {bad}")
        for attribute, value in values.items():
            value.setflags(write=False)
            object.__setattr__(self, attribute, value)

    def __repr__(self) -> str:
        present = [name for name in ("normals", "uvs", "tangents") if getattr(self, name) is not None]
        name = f"{self.name!r}, " if self.name else ""
        return f"Mesh({name}{self.n_vertices} vertices, {self.n_faces} faces, {', '.join(present) or 'no normals, uvs or tangents'})"

    @property
    def n_vertices(self) -> int:
        return int(self.positions.shape[0])

    @property
    def n_faces(self) -> int:
        return int(self.faces.shape[0])

    def replace(self, **changes) -> "Mesh":
        """Return a copy with some fields changed (validated again)."""
        return replace(self, **changes)

    def corners(self, attribute: str) -> np.ndarray:
        """Return a per-vertex attribute gathered per corner, ``(3m, c)``; corner k is face k // 3."""
        value = getattr(self, attribute)
        if value is None:
            raise MeshError(f"mesh {self.name or ''} has no {attribute}".replace("  ", " "))
        return value[self.faces.reshape(-1)]

    def face_normals(self) -> np.ndarray:
        """Unit geometric face normals ``(m, 3)``; zero rows for zero-area faces."""
        p = self.positions[self.faces]
        cross = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        length = np.linalg.norm(cross, axis=1, keepdims=True)
        return np.divide(cross, length, out=np.zeros_like(cross), where=length > 0)

    def vertex_normals(self) -> np.ndarray:
        """Smooth area-weighted unit normals ``(n, 3)``, welded by position (never by UV).

        Vertices with bit-identical positions share one normal, so a UV seam or a mirror split is
        smooth across; this is the one meaning of "missing normals" everywhere in tangentkit (the
        README's conventions). Isolated vertices, and positions whose faces cancel, get +z.
        """
        from . import _mesh_kernels
        from .tangents import _weld_first

        normals = np.empty((self.n_vertices, 3))
        first = _weld_first(self.positions) if self.n_vertices else np.zeros(0, np.int64)
        _mesh_kernels.area_weighted_normals(self.positions, self.faces, first, normals)
        return normals

    def with_normals(self) -> "Mesh":
        """This mesh if it has normals, else a copy with :meth:`vertex_normals` (the one meaning of missing normals)."""
        return self if self.normals is not None else self.replace(normals=self.vertex_normals())
