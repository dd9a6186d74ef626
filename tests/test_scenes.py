import numpy as np
import pytest

import tangentkit as tk
from tangentkit.scenes import bumped_torus, sample_bilinear


@pytest.fixture(scope="module")
def scene():
    return bumped_torus(high_resolution=(96, 48), low_resolution=(16, 8), mirror=True)


def test_parameters_invert_the_surface(scene):
    rng = np.random.default_rng(1)
    theta, phi = rng.random(1000) * 2 * np.pi, rng.random(1000) * 2 * np.pi
    for bumped in (True, False):
        back = scene.parameters(scene.positions(theta, phi, bumped=bumped))
        assert np.allclose(back[0], theta, atol=1e-12) and np.allclose(back[1], phi, atol=1e-12)


def test_true_normals_are_perpendicular_to_the_surface(scene):
    # finite differences of the parametrization are tangent to the surface
    rng = np.random.default_rng(2)
    theta, phi = rng.random(500) * 6.2, rng.random(500) * 6.2
    step = 1e-6
    normals = scene.normals(theta, phi)
    d_theta = (scene.positions(theta + step, phi) - scene.positions(theta - step, phi)) / (2 * step)
    d_phi = (scene.positions(theta, phi + step) - scene.positions(theta, phi - step)) / (2 * step)
    assert np.allclose(np.linalg.norm(normals, axis=1), 1.0)
    assert np.abs(np.einsum("kj,kj->k", normals, d_theta)).max() < 1e-7
    assert np.abs(np.einsum("kj,kj->k", normals, d_phi)).max() < 1e-7
    # outward: away from the ring
    ring = np.column_stack([np.cos(theta), np.sin(theta), np.zeros_like(theta)])
    assert (np.einsum("kj,kj->k", normals, scene.positions(theta, phi) - ring) > 0).all()


def test_plain_torus_normals_without_bumps():
    flat = bumped_torus(amplitude=0.0, high_resolution=(8, 4), low_resolution=(8, 4))
    theta, phi = np.array([0.0, np.pi / 2]), np.array([0.0, np.pi / 2])
    assert np.allclose(flat.normals(theta, phi), [[1, 0, 0], [0, 0, 1]])


def test_meshes_have_what_the_baker_needs(scene):
    high, low = scene.high, scene.low
    assert high.n_faces == 2 * 96 * 48 and high.n_vertices == 96 * 48  # periodic grid, welded
    assert np.allclose(high.normals, scene.true_normals(high.positions))
    # low: plain torus points, analytic normals, UVs inside their charts
    theta, phi = scene.parameters(low.positions)
    assert np.allclose(low.positions, scene.positions(theta, phi, bumped=False))
    rect = scene.charts[scene.face_charts]
    uv = low.uvs[low.faces]
    assert (uv[..., 0] >= rect[:, None, 0] - 1e-12).all() and (uv[..., 0] <= rect[:, None, 2] + 1e-12).all()
    # high and low faces both face outward (counter-clockwise around the outward normal)
    for mesh in (high, low):
        face_normals = mesh.face_normals()
        centres = mesh.positions[mesh.faces].mean(axis=1)
        assert (np.einsum("kj,kj->k", face_normals, mesh.corners("normals").reshape(-1, 3, 3).mean(axis=1)) > 0).all()
        assert np.isfinite(centres).all()


def test_mirrored_charts_reverse_uv_orientation(scene):
    uv = scene.low.uvs[scene.low.faces]
    e1, e2 = uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]
    signed = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    mirrored = scene.face_charts % 4 % 2 == 1
    assert (signed[mirrored] < 0).all() and (signed[~mirrored] > 0).all()


def test_scale_and_offset_move_points_not_normals():
    base = bumped_torus(high_resolution=(16, 8), low_resolution=(8, 4))
    moved = bumped_torus(high_resolution=(16, 8), low_resolution=(8, 4), scale=1e-6, offset=(5.0, 0.0, 0.0))
    assert np.allclose(moved.high.positions, base.high.positions * 1e-6 + [5.0, 0.0, 0.0], rtol=0, atol=1e-15)
    assert np.allclose(moved.true_normals(moved.high.positions), base.high.normals, atol=1e-6)


def test_bad_resolution_is_refused():
    with pytest.raises(tk.OptionError, match="multiples of charts"):
        bumped_torus(low_resolution=(10, 8), charts=(4, 2))


def test_bilinear_sampling_is_exact_for_linear_images():
    h, w = 8, 16
    rows, cols = np.mgrid[0:h, 0:w]
    u, v = (cols + 0.5) / w, 1 - (rows + 0.5) / h
    image = np.stack([u, v, 2 * u - v], axis=2)
    rng = np.random.default_rng(3)
    points = rng.uniform([0.5 / w, 0.5 / h], [1 - 0.5 / w, 1 - 0.5 / h], size=(200, 2))
    got = sample_bilinear(image, points)
    assert np.allclose(got, np.column_stack([points[:, 0], points[:, 1], 2 * points[:, 0] - points[:, 1]]))
