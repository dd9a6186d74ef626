import numpy as np
import pytest

from tangentkit import tangentspace as ts


def random_frames(rng, k):
    """Skewed, non-orthonormal bases like interpolated MikkTSpace frames, both handednesses."""
    n = rng.normal(size=(k, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    t = rng.normal(size=(k, 3))
    t -= 0.7 * n * np.einsum("kj,kj->k", t, n)[:, None]  # not perpendicular to n
    t *= rng.uniform(0.8, 1.0, size=(k, 1))  # not unit (interpolation shortens)
    w = np.where(rng.random(k) < 0.5, -1.0, 1.0)
    b = w[:, None] * np.cross(n, t)
    return np.stack([t, b, n], axis=2)


@pytest.mark.parametrize("y", ["+", "-"])
def test_decode_inverts_encode_on_skewed_frames(rng, y):
    frames = random_frames(rng, 5000)
    target = frames[:, :, 2] + 0.6 * rng.normal(size=(5000, 3))
    target /= np.linalg.norm(target, axis=1, keepdims=True)
    c, singular = ts.encode_normals(target, frames, y=y)
    assert not singular.any()
    assert np.allclose(np.linalg.norm(c, axis=1), 1.0)
    assert np.allclose(ts.decode_normals(c, frames, y=y), target, atol=1e-12)


def test_transpose_is_not_the_inverse_on_skewed_frames(rng):
    frames = random_frames(rng, 1000)
    target = frames[:, :, 2] + 0.5 * rng.normal(size=(1000, 3))
    target /= np.linalg.norm(target, axis=1, keepdims=True)
    transpose = np.einsum("kji,kj->ki", frames, target)
    error = np.linalg.norm(ts.decode_normals(transpose, frames) - target, axis=1)
    assert error.max() > 1e-2  # the shortcut would be wrong: the test above is not vacuous


def test_flat_normal_encodes_to_flat_blue():
    frames = np.stack([np.eye(3)] * 2)
    c, _ = ts.encode_normals(np.array([[0, 0, 1.0], [0, 0, 2.0]]), frames)
    assert np.allclose(ts.to_rgb(c), [[0.5, 0.5, 1.0]] * 2)


def test_green_flip_is_the_only_difference_between_conventions(rng):
    frames = random_frames(rng, 100)
    target = frames[:, :, 2] + 0.3 * rng.normal(size=(100, 3))
    plus, _ = ts.encode_normals(target, frames, y="+")
    minus, _ = ts.encode_normals(target, frames, y="-")
    assert np.allclose(plus[:, [0, 2]], minus[:, [0, 2]]) and np.allclose(plus[:, 1], -minus[:, 1])


def test_interpolated_frame_is_not_renormalized():
    # two corners with perpendicular tangents: the midpoint tangent is shorter than 1
    tangents = np.array([[1, 0, 0, 1], [0, 1, 0, 1], [0, 1, 0, 1]], dtype=np.float64)
    normals = np.array([[0, 0, 1]] * 3, dtype=np.float64)
    frames = ts.interpolate_frames(tangents, normals, np.array([0]), np.array([[0.5, 0.5, 0.0]]))
    assert np.allclose(frames[0, :, 0], [0.5, 0.5, 0.0])
    assert np.allclose(frames[0, :, 1], np.cross([0, 0, 1], [0.5, 0.5, 0.0]))


def test_singular_frames_fall_back_and_are_flagged():
    frames = np.zeros((1, 3, 3))
    frames[0, :, 2] = (0, 0, 1)  # zero tangent
    c, singular = ts.encode_normals(np.array([[0.0, 0.6, 0.8]]), frames)
    assert singular.tolist() == [True] and np.isfinite(c).all()
    assert np.allclose(np.linalg.norm(c), 1.0) and c[0, 2] == pytest.approx(0.8)


def test_unknown_y_convention():
    with pytest.raises(ValueError, match=r"y must be '\+' \(OpenGL, glTF, Blender\) or '-' \(DirectX\), got 'up'"):
        ts.encode_normals(np.zeros((1, 3)), np.stack([np.eye(3)]), y="up")
