import numpy as np
import pytest

import tangentkit as tk


def square(z=0.0, scale=1.0, offset=(0.0, 0.0, 0.0)):
    positions = (np.array([[0, 0, z], [1, 0, z], [1, 1, z], [0, 1, z]], dtype=np.float64) * scale) + offset
    return tk.Mesh(positions, [[0, 1, 2], [0, 2, 3]])


def test_first_hit_distance_triangle_and_barycentrics():
    caster = tk.RayCaster(square())
    hits = caster.first_hit([[0.75, 0.25, 2.0], [0.25, 0.75, -3.0]], [[0, 0, -1], [0, 0, 2]])
    assert hits.triangles.tolist() == [0, 1]
    assert np.allclose(hits.distances, [2.0, 3.0])
    # hit points rebuilt from the barycentrics land where the rays cross z = 0
    positions = square().positions[square().faces[hits.triangles]]
    points = np.einsum("kc,kcj->kj", hits.barycentrics, positions)
    assert np.allclose(points, [[0.75, 0.25, 0.0], [0.25, 0.75, 0.0]], atol=1e-6)


def test_miss_and_max_distance():
    caster = tk.RayCaster(square())
    hits = caster.first_hit([[0.5, 0.5, 1.0], [0.5, 0.5, 1.0], [5, 5, 1.0]], [[0, 0, -1]] * 3, max_distance=[0.5, 1.5, 9.0])
    assert hits.hit.tolist() == [False, True, False]
    assert np.isinf(hits.distances[[0, 2]]).all()


@pytest.mark.parametrize("scale, offset", [(1e-6, 0.0), (1e6, 0.0), (1.0, 1e6), (2.0**-30, 3.0)])
def test_tiny_huge_and_far_scenes_hit_the_same(scale, offset):
    mesh = square(scale=scale, offset=(offset, offset, offset))
    caster = tk.RayCaster(mesh)
    origin = np.array([[0.3, 0.6, 1.0]]) * scale + offset
    hits = caster.first_hit(origin, [[0, 0, -1]])
    assert hits.triangles.tolist() == [1]
    assert hits.distances[0] == pytest.approx(scale, rel=1e-5)


def test_unit_box_casts_are_the_scaled_first_hits():
    # a square 1e6 away and 1e3 wide: in the unit box it spans [-0.5, 0.5]^2 at z = 0
    mesh = square(scale=1e3, offset=(1e6, 1e6, 1e6))
    caster = tk.RayCaster(mesh)
    centre, scale = caster.unit_box
    assert np.allclose(centre, [1e6 + 500, 1e6 + 500, 1e6]) and scale == pytest.approx(1e-3)
    origins = np.array([[1e6 + 750, 1e6 + 250, 1e6 + 2e3], [1e6 + 250, 1e6 + 750, 1e6 + 10.0], [1e6 + 250, 1e6 + 750, 1e6 + 10.0]])
    limits = np.array([np.inf, 20.0, 5.0])
    expected = caster.first_hit(origins, [[0, 0, -1]] * 3, max_distance=limits)
    raw = caster.cast_unit_box(
        ((origins - centre) * scale).astype(np.float32),
        np.tile(np.float32([0, 0, -1]), (3, 1)),
        np.float32([1e30, 20.0 * scale, 5.0 * scale]),
    )
    assert raw["primID"].tolist() == [0, 1, -1] == expected.triangles.tolist()
    assert np.allclose(raw["tfar"][:2] / scale, [2e3, 10.0], rtol=1e-5)
    assert np.allclose(raw["tfar"][:2] / scale, expected.distances[:2])


def test_nearest_hit_looks_both_ways():
    caster = tk.RayCaster(tk.Mesh(np.vstack([square(0.0).positions, square(1.0).positions]), [[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]]))
    hits = caster.nearest_hit([[0.5, 0.2, 0.4], [0.5, 0.2, 0.7]], [[0, 0, 1], [0, 0, -1]])
    assert np.allclose(hits.distances, [-0.4, -0.3])
    assert hits.triangles.tolist() == [0, 2]


def test_threaded_batches_agree_with_one_thread(rng):
    mesh = square()
    origins = np.column_stack([rng.random(200_000), rng.random(200_000), np.ones(200_000)])
    one = tk.RayCaster(mesh, threads=1).first_hit(origins, [[0, 0, -1]] * len(origins))
    two = tk.RayCaster(mesh, threads=2).first_hit(origins, [[0, 0, -1]] * len(origins))
    assert np.array_equal(one.triangles, two.triangles) and one.hit.all()
    assert np.array_equal(one.distances, two.distances)


def test_bad_input():
    with pytest.raises(tk.MeshError, match="at least one face"):
        tk.RayCaster(tk.Mesh(np.eye(3), np.zeros((0, 3), dtype=np.int64)))
    with pytest.raises(tk.OptionError, match=r"zero vectors at rows \[0\]"):
        tk.RayCaster(square()).first_hit([[0, 0, 1]], [[0, 0, 0]])
    with pytest.raises(tk.MeshError, match="directions must have 1 rows"):
        tk.RayCaster(square()).first_hit([[0, 0, 1]], [[0, 0, 1], [0, 0, 1]])


def _bumpy_sphere(rng, n=40):
    """A closed triangle mesh with irregular vertices: many rays, many edges and corners to hit."""
    theta, phi = np.meshgrid(np.linspace(0, np.pi, n), np.linspace(0, 2 * np.pi, 2 * n, endpoint=False), indexing="ij")
    radius = 1 + 0.05 * rng.standard_normal(theta.shape)
    positions = np.stack([radius * np.sin(theta) * np.cos(phi), radius * np.sin(theta) * np.sin(phi), radius * np.cos(theta)], -1).reshape(-1, 3)
    rows, cols = theta.shape
    faces = []
    for i in range(rows - 1):
        for j in range(cols):
            a, b, c, d = i * cols + j, i * cols + (j + 1) % cols, (i + 1) * cols + j, (i + 1) * cols + (j + 1) % cols
            faces += [[a, c, b], [b, c, d]]
    return tk.Mesh(positions + [3.0, -2.0, 7.0], faces)


def test_shared_buffers_give_embreex_copys_hits(rng, monkeypatch):
    """The scene over shared buffers (the default with this embreex) and the one embreex's TriangleMesh copies
    answer every ray bit for bit alike: the same float32 data, the same scene."""
    from tangentkit import raycast

    mesh = _bumpy_sphere(rng)
    shared = tk.RayCaster(mesh, threads=1)
    assert hasattr(shared, "_shared")  # the layout check passed on the installed embreex
    monkeypatch.setattr(raycast, "_scene_handles", lambda scene, device: None)
    copied = tk.RayCaster(mesh, threads=1)
    assert not hasattr(copied, "_shared")
    origins = rng.uniform(-1.5, 1.5, (20000, 3)) + [3.0, -2.0, 7.0]
    directions = rng.standard_normal((20000, 3))
    a, b = shared.first_hit(origins, directions), copied.first_hit(origins, directions)
    assert 0.2 < a.hit.mean() < 1.0
    assert np.array_equal(a.triangles, b.triangles)
    assert np.array_equal(a.barycentrics, b.barycentrics)
    assert np.array_equal(a.distances, b.distances)


def test_scene_handles_check_the_objects_they_read():
    from embreex import rtcore, rtcore_scene

    from tangentkit.raycast import _scene_handles

    device, other = rtcore.EmbreeDevice(), rtcore.EmbreeDevice()
    scene = rtcore_scene.EmbreeScene(device)
    assert _scene_handles(scene, device) is not None
    assert _scene_handles(scene, other) is None  # not the device this scene holds
    assert scene.is_committed == 0  # the probe of its layout leaves it as it was
    scene.is_committed = 1
    assert _scene_handles(scene, device) is None  # a committed scene takes no geometry


def test_pickled_caster_rebuilds_its_shared_scene(rng):
    import pickle

    mesh = _bumpy_sphere(rng, 12)
    caster = tk.RayCaster(mesh, threads=1)
    copy = pickle.loads(pickle.dumps(caster))
    origins, directions = rng.uniform(-1, 1, (500, 3)) + [3.0, -2.0, 7.0], rng.standard_normal((500, 3))
    a, b = caster.first_hit(origins, directions), copy.first_hit(origins, directions)
    assert a.hit.any() and np.array_equal(a.triangles, b.triangles) and np.array_equal(a.distances, b.distances)
