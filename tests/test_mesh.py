from pathlib import Path

import numpy as np
import pytest

import tangentkit as tk

DATA = Path(__file__).parent / "data"


def triangle(**extra):
    return tk.Mesh(np.eye(3), [[0, 1, 2]], **extra)


def test_mesh_converts_and_freezes():
    mesh = tk.Mesh(np.eye(3, dtype=np.float32), np.array([[0, 1, 2]], dtype=np.int32))
    assert mesh.positions.dtype == np.float64 and mesh.faces.dtype == np.int64
    with pytest.raises(ValueError):
        mesh.positions[0, 0] = 5.0


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"positions": np.zeros((3, 2))}, r"positions must be a numeric array of shape \(n, 3\), got float64 \(3, 2\)"),
        ({"faces": [[0, 1, 2, 0]]}, r"faces must have shape \(m, 3\), got \(1, 4\)"),
        ({"faces": [[0, 1, 3]]}, "faces refer to vertex 3 but there are 3 positions"),
        ({"faces": [[0, -1, 2]]}, "faces contain negative index -1"),
        ({"positions": [[0, 0, 0], [np.nan, 0, 0], [0, 1, 0]]}, r"positions contain NaN at rows \[1\]"),
        ({"positions": [[0, 0, 0], [1, 0, 0], [0, np.inf, 0]]}, r"positions contain Inf at rows \[2\]"),
        ({"uvs": np.zeros((2, 2))}, "uvs must have 3 rows"),
        ({"tangents": [[1, 0, 0, 0.5]] * 3}, "tangents w must be"),
    ],
)
def test_mesh_validation_names_the_problem(kwargs, message):
    args = {"positions": np.eye(3), "faces": [[0, 1, 2]], **kwargs}
    with pytest.raises(tk.MeshError, match=message):
        tk.Mesh(**args)


def test_errors_are_value_errors():
    assert issubclass(tk.MeshError, ValueError) and issubclass(tk.FileFormatError, tk.TangentkitError)


def test_vertex_normals_of_a_flat_triangle_point_up():
    assert np.allclose(triangle().vertex_normals(), [[1 / np.sqrt(3)] * 3] * 3)


def test_vertex_normals_are_welded_by_position_across_a_uv_seam():
    # a unit cube's top face split into two triangles whose shared edge is duplicated (a UV seam): each
    # vertex on the shared edge weights the two face normals (+z and +x) by its corner angles there
    positions = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [1, 0, 0], [1, 1, 0], [1, 1, 1.0]])
    faces = np.array([[0, 1, 2], [3, 4, 5]])  # second face stands up along x = 1, normal +x
    normals = tk.Mesh(positions, faces).vertex_normals()
    # at (1, 0, 0): 90 degrees in the +z face, 45 in the +x face; at (1, 1, 0) the other way round
    for vertex in (1, 3):
        np.testing.assert_allclose(normals[vertex], np.array([1.0, 0.0, 2.0]) / np.sqrt(5.0), atol=1e-12)
    for vertex in (2, 4):
        np.testing.assert_allclose(normals[vertex], np.array([2.0, 0.0, 1.0]) / np.sqrt(5.0), atol=1e-12)
    np.testing.assert_allclose(normals[0], (0, 0, 1), atol=1e-12)
    np.testing.assert_allclose(normals[5], (1, 0, 0), atol=1e-12)


def test_vertex_normals_are_blenders_for_a_file_without_normals():
    # tests/data/normals/make_blender_vertex_normals.py: Blender imported the OBJ and computed these (float32)
    reference = np.load(DATA / "normals" / "blender_vertex_normals.npz")
    mesh = tk.load(DATA / "normals" / "blender_vertex_normals.obj")
    assert np.array_equal(mesh.faces, reference["faces"])
    normals = mesh.vertex_normals()
    cosine = np.clip((normals * reference["normals"]).sum(axis=1) / np.linalg.norm(reference["normals"], axis=1), -1.0, 1.0)
    degrees = np.degrees(np.arccos(cosine))
    assert degrees.mean() < 0.01 and degrees.max() < 0.2, (degrees.mean(), degrees.max())  # float32 in Blender


def test_vertex_normals_of_tiny_and_huge_meshes_are_the_unit_ones():
    positions = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0.5], [0, 1, 0.2]])
    faces = [[0, 1, 2], [0, 2, 3]]
    unit = tk.Mesh(positions, faces).vertex_normals()
    for scale in (1e-300, 1e-150, 1e150, 1e300):
        np.testing.assert_allclose(tk.Mesh(positions * scale, faces).vertex_normals(), unit, atol=1e-12)


def test_with_normals_keeps_given_normals_and_fills_missing_ones():
    mesh = tk.Mesh(np.eye(3), [[0, 1, 2]])
    filled = mesh.with_normals()
    np.testing.assert_allclose(filled.normals, np.tile(np.ones(3) / np.sqrt(3.0), (3, 1)), atol=1e-12)
    assert filled.with_normals() is filled
