"""The parametric surfaces: points on the surface, exact normals and frames, the generated meshes."""

from __future__ import annotations

import numpy as np
import pytest

import tangentkit as tk

SURFACES = {
    "plane": (tk.Plane(2.0, 3.0), lambda: tk.plane(2.0, 3.0, segments=4, rings=3)),
    "uv_sphere": (tk.UVSphere(1.5), lambda: tk.uv_sphere(1.5, segments=12, rings=6)),
    "cylinder": (tk.Cylinder(0.5, 2.0), lambda: tk.cylinder(0.5, 2.0, segments=12, rings=2)),
    "torus": (tk.Torus(1.0, 0.35), lambda: tk.torus(1.0, 0.35, segments=16, rings=8)),
}


def implicit(name, p):
    """Distance-like residual of each surface's implicit equation (0 on the surface)."""
    x, y, z = p.T
    if name == "plane":
        return np.maximum(np.abs(z), np.maximum(np.abs(x) - 1.0, 0) + np.maximum(np.abs(y) - 1.5, 0))
    if name == "uv_sphere":
        return np.linalg.norm(p, axis=1) - 1.5
    if name == "cylinder":
        return np.hypot(x, y) - 0.5 + np.maximum(np.abs(z) - 1.0, 0)
    return np.hypot(np.hypot(x, y) - 1.0, z) - 0.35


GRID = np.column_stack([np.random.default_rng(3).random(200), np.random.default_rng(4).random(200) * 0.98 + 0.01])


@pytest.mark.parametrize("name", SURFACES)
def test_points_lie_on_the_surface(name):
    surface, _ = SURFACES[name]
    assert np.abs(implicit(name, surface.positions(GRID))).max() < 1e-12


@pytest.mark.parametrize("name", SURFACES)
def test_normals_and_frames_match_finite_differences(name):
    surface, _ = SURFACES[name]
    h = 1e-6
    du = (surface.positions(GRID + [h, 0]) - surface.positions(GRID - [h, 0])) / (2 * h)
    dv = (surface.positions(GRID + [0, h]) - surface.positions(GRID - [0, h])) / (2 * h)
    normal = np.cross(du, dv)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    assert np.abs(surface.normals(GRID) - normal).max() < 1e-6  # outward, unit, and dP/du x dP/dv
    frames = surface.tangents(GRID)
    assert np.abs(frames[:, :3] - du / np.linalg.norm(du, axis=1, keepdims=True)).max() < 1e-6
    assert (frames[:, 3] == 1.0).all()


@pytest.mark.parametrize("name", SURFACES)
def test_generated_mesh_samples_the_surface_with_outward_faces(name):
    surface, make = SURFACES[name]
    mesh = make()
    assert np.array_equal(mesh.positions, surface.positions(mesh.uvs))
    assert np.array_equal(mesh.normals, surface.normals(mesh.uvs))
    assert (mesh.uvs >= 0).all() and (mesh.uvs <= 1).all()
    normals = mesh.normals[mesh.faces].mean(axis=1)
    assert (np.einsum("ij,ij->i", mesh.face_normals(), normals) > 0.5).all()  # counter-clockwise from outside
    assert (np.linalg.norm(mesh.face_normals(), axis=1) > 0).all()  # no zero-area triangle, poles included


@pytest.mark.parametrize("name, seam_vertices", [("uv_sphere", 5 + 2), ("cylinder", 3), ("torus", 7 + 15 + 1)])
def test_uv_seams_are_split_into_bit_identical_pairs(name, seam_vertices):
    _, make = SURFACES[name]
    mesh = make()
    _, inverse, counts = np.unique(mesh.positions, axis=0, return_inverse=True, return_counts=True)
    shared = counts[counts > 1]
    assert shared.size == seam_vertices
    for index in np.flatnonzero(counts > 1):
        rows = np.flatnonzero(inverse.reshape(-1) == index)
        assert np.array_equal(mesh.normals[rows[0]], mesh.normals[rows[-1]])
        assert len(np.unique(mesh.uvs[rows], axis=0)) == len(rows)  # same point, different UVs


def test_mesh_sizes():
    assert tk.plane(segments=4, rings=3).n_faces == 24
    sphere = tk.uv_sphere(segments=12, rings=6)
    assert (sphere.n_vertices, sphere.n_faces) == (12 * 2 + 13 * 5, 12 * 2 + 2 * 12 * 4)
    torus = tk.torus()
    assert (torus.n_vertices, torus.n_faces) == (65 * 33, 2 * 64 * 32)


def test_sphere_poles_are_exact():
    sphere = tk.uv_sphere(segments=8, rings=4)
    poles = sphere.positions[np.isin(sphere.uvs[:, 1], (0.0, 1.0))]
    assert np.array_equal(np.abs(poles), np.tile([0.0, 0.0, 1.0], (16, 1)))


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda: tk.torus(1.0, 1.0), "minor_radius must be smaller than major_radius, got 1.0 >= 1.0"),
        (lambda: tk.torus(-1.0), "major_radius must be a positive number, got -1.0"),
        (lambda: tk.uv_sphere(0), "radius must be a positive number, got 0"),
        (lambda: tk.cylinder(height=float("nan")), "height must be a positive number, got nan"),
        (lambda: tk.plane(width="2"), "width must be a positive number, got '2'"),
        (lambda: tk.uv_sphere(segments=2), "segments must be an integer >= 3, got 2"),
        (lambda: tk.torus(rings=2.5), "rings must be an integer >= 3, got 2.5"),
        (lambda: tk.Torus().tangents([[0, 0, 0]]), r"uvs must be a numeric array of shape \(n, 2\)"),
    ],
)
def test_bad_parameters_name_the_problem(call, message):
    with pytest.raises(tk.OptionError if "uvs" not in message else tk.MeshError, match=message):
        call()
