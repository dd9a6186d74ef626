"""Polygons to triangles, one rule for every reader (OBJ and PLY)."""

from __future__ import annotations

import numpy as np

__all__ = ["triangulate"]


def triangulate(vertex: np.ndarray, sizes: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """Triangles of polygons given as ``vertex`` (corner -> vertex) and ``sizes`` (corners per polygon)."""
    if (sizes == 3).all():
        return vertex.reshape(-1, 3)
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    per_face = sizes - 2
    face_of = np.repeat(np.arange(len(sizes)), per_face)
    step = np.arange(len(face_of)) - np.repeat(np.cumsum(per_face) - per_face, per_face)
    base = starts[face_of]
    triangles = np.column_stack([base, base + step + 1, base + step + 2])
    quads = np.flatnonzero(sizes == 4)
    if quads.size:
        # Blender's OBJ and PLY exporters (bmesh, "shortest edge") split a quad along 0-2 only when
        # that diagonal is strictly shorter, else along 1-3. A file stores rounded coordinates, so
        # diagonals within a relative 1e-5 count as equal (Blender saw them equal, or nearly).
        q = starts[quads][:, None] + np.arange(4)
        p = positions[vertex[q]]
        d02 = ((p[:, 2] - p[:, 0]) ** 2).sum(axis=1)
        d13 = ((p[:, 3] - p[:, 1]) ** 2).sum(axis=1)
        other = ~(d02 < d13 * (1.0 - 1e-5))
        rows = np.searchsorted(face_of, quads[other])  # first triangle of each of those quads
        corners_of = q[other]
        triangles[rows] = corners_of[:, [0, 1, 3]]
        triangles[rows + 1] = corners_of[:, [1, 2, 3]]
    return vertex[triangles]
