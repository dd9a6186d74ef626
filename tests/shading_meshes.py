"""Small parametric meshes with exact normals and tangents for the shading, bump and check tests.

Written here (not taken from tangentkit.surfaces) so that these tests pin down the renderer and the
check with frames known in closed form, independent of the tangent code under test elsewhere.
"""

from __future__ import annotations

import numpy as np

import tangentkit as tk


def uv_sphere(segments: int, rings: int, *, radius: float = 1.0, u_offset: float = 0.0) -> tuple[tk.Mesh, np.ndarray]:
    """A z-up UV sphere with a seam at u = 0 and its analytic per-corner tangents ``(3m, 4)``.

    The mesh also carries them per vertex (``mesh.tangents``), as a glTF file with TANGENT would.

    u = azimuth / (2 pi) (+ ``u_offset``), v = 1 - polar angle / pi; normals radial; tangent dP/du
    (east), w = +1 (cross(N, east) = north = dP/dv).
    """
    u = np.linspace(0.0, 1.0, segments + 1)
    v = np.linspace(0.0, 1.0, rings + 1)
    uu, vv = np.meshgrid(u, v)  # (rings + 1, segments + 1)
    phi = 2 * np.pi * uu
    theta = np.pi * (1.0 - vv)
    normals = np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], axis=-1).reshape(-1, 3)
    positions = radius * normals
    uvs = np.column_stack([uu.reshape(-1) + u_offset, vv.reshape(-1)])
    index = np.arange((rings + 1) * (segments + 1)).reshape(rings + 1, segments + 1)
    a, b = index[:-1, :-1], index[:-1, 1:]
    c, d = index[1:, 1:], index[1:, :-1]
    # v grows with the row index, u with the column: (a, b, c) is counter-clockwise seen from outside
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    east = np.stack([-np.sin(phi), np.cos(phi), np.zeros_like(phi)], axis=-1).reshape(-1, 3)
    vertex_tangents = np.column_stack([east, np.ones(len(east))])
    mesh = tk.Mesh(positions, faces, normals=normals, uvs=uvs, tangents=vertex_tangents)
    return mesh, vertex_tangents[faces.reshape(-1)]


def flat_quad(size: float = 1.0) -> tk.Mesh:
    """A square in the z = 0 plane facing +z, UVs covering [0, 1]^2 (u along x, v along y)."""
    positions = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], dtype=np.float64) * size
    uvs = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=np.float64)
    return tk.Mesh(positions, [[0, 1, 2], [0, 2, 3]], normals=np.tile([0.0, 0.0, 1.0], (4, 1)), uvs=uvs)


def quad_tangents() -> np.ndarray:
    """The flat quad's exact per-corner tangents: +x, w = +1."""
    return np.tile([1.0, 0.0, 0.0, 1.0], (6, 1))


def orthonormal_tangents(mesh: tk.Mesh, helper=(0.3, 0.5, 0.81)) -> np.ndarray:
    """A different tangent basis: a fixed helper vector projected on each corner's normal plane.

    Some tools build frames like this (from the normal alone); a map encoded with it does not decode
    with the UV-aligned frames.
    """
    normals = mesh.corners("normals")
    normals = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    helper = np.asarray(helper, dtype=np.float64)
    t = helper - normals * (normals @ helper)[:, None]
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    return np.column_stack([t, np.ones(len(t))])


def quad(corner, edge_u, edge_v, normal, cells=1):
    """A grid over corner + s edge_u + t edge_v (s, t in [0, 1]), uvs (s, t), the given normal everywhere."""
    s, t = np.meshgrid(np.linspace(0, 1, cells + 1), np.linspace(0, 1, cells + 1))
    st = np.column_stack([s.ravel(), t.ravel()])
    positions = np.asarray(corner, float) + st[:, :1] * np.asarray(edge_u, float) + st[:, 1:] * np.asarray(edge_v, float)
    i, j = np.meshgrid(np.arange(cells), np.arange(cells), indexing="ij")
    a = (i * (cells + 1) + j).ravel()
    faces = np.concatenate([np.column_stack([a, a + 1, a + cells + 2]), np.column_stack([a, a + cells + 2, a + cells + 1])])
    return tk.Mesh(positions, faces, normals=np.tile(np.asarray(normal, float), (len(st), 1)), uvs=st)


def merged(*meshes):
    """One mesh of several (positions, faces and normals concatenated)."""
    offsets = np.cumsum([0] + [m.n_vertices for m in meshes[:-1]])
    return tk.Mesh(
        np.concatenate([m.positions for m in meshes]),
        np.concatenate([m.faces + o for m, o in zip(meshes, offsets)]),
        normals=np.concatenate([m.normals for m in meshes]),
    )
