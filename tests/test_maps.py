"""Maps other than the normal map, against closed forms (tangentkit.bake with maps=...)."""

import json

import numpy as np
import pytest

import tangentkit as tk
import tangentkit.bake
from shading_meshes import merged, quad
from tangentkit.bake import MAPS


def bumped_sphere(amplitude=0.03, segments=256, rings=128):
    """A unit sphere displaced radially by ``amplitude * x * z`` (of the unit direction); exact radius function."""
    sphere = tk.uv_sphere(1.0, segments=segments, rings=rings)
    unit = sphere.positions / np.linalg.norm(sphere.positions, axis=1, keepdims=True)
    radius = lambda d: 1.0 + amplitude * d[:, 0] * d[:, 2]  # noqa: E731
    return sphere.replace(positions=unit * radius(unit)[:, None], normals=None), radius


def centre_samples(low, size):
    """Texels whose centre a low triangle covers, with the low surface point there (one sample per texel)."""
    raster = tk.rasterize_uv(low.uvs, low.faces, size, size, samples=1)
    keep = ~raster.conservative
    corners = low.positions[low.faces[raster.triangles[keep]]]
    points = np.einsum("kc,kcj->kj", raster.barycentrics[keep], corners)
    return raster.texels[keep], points


def at(image, texels):
    return image.reshape(-1, image.shape[-1])[texels].astype(np.float64)


@pytest.fixture(scope="module")
def sphere_bake():
    high, radius = bumped_sphere()
    low = tk.uv_sphere(1.0, segments=24, rings=12)
    result = tk.bake(high, low, maps=("normal", "height", "position"), size=128, padding=4)
    return high, low, radius, result


def test_height_on_a_bumped_sphere_is_the_displacement_along_the_ray(sphere_bake):
    _, low, radius, result = sphere_bake
    texels, points = centre_samples(low, 128)
    # the low sphere's normals are radial, so its interpolated ray direction is p / |p|: the high surface
    # is at radius(p / |p|) along it, |p| below
    direction = points / np.linalg.norm(points, axis=1, keepdims=True)
    expected = radius(direction) - np.linalg.norm(points, axis=1)
    assert np.ptp(expected) > 0.02  # the bump and the facets matter
    # the high mesh's own facets sag by about (pi / 128)^2 / 8 = 8e-5
    np.testing.assert_allclose(at(result.maps["height"], texels)[:, 0], expected, atol=2e-4)
    assert result.maps["height"].dtype == np.float32 and result.maps["height"].shape == (128, 128, 1)


def test_position_is_the_hit_point(sphere_bake):
    _, low, radius, result = sphere_bake
    texels, points = centre_samples(low, 128)
    direction = points / np.linalg.norm(points, axis=1, keepdims=True)
    np.testing.assert_allclose(at(result.maps["position"], texels), direction * radius(direction)[:, None], atol=2e-4)


def test_every_map_shares_the_masks_and_the_padding():
    # one triangle over the lower-left half of UV space, 0.02 above a larger plane
    low = tk.Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]], uvs=[[0, 0], [1, 0], [0, 1]])
    high = tk.plane(4.0, 4.0, segments=2, rings=2)
    result = tk.bake(high.replace(positions=high.positions - [0, 0, 0.02]), low, maps=("normal", "height", "position"), size=32, padding=3)
    assert result.misses == 0 and result.texels > 0
    outside = ~result.padded
    assert outside.any()
    assert np.all(result.maps["height"][outside] == 0.0)
    assert np.all(result.maps["position"][outside] == 0.0)
    assert np.allclose(result.maps["normal"][outside], [0.5, 0.5, 1.0])
    grown = result.padded & ~result.mask
    assert np.all(np.abs(result.maps["height"][grown]) > 0)  # padding holds data in every map


def test_misses_keep_the_low_point_and_are_flagged():
    low = tk.plane(2.0, 2.0, segments=4, rings=4)
    high = tk.plane(1.0, 1.0, segments=4, rings=4)  # covers the middle quarter of the low plane
    with pytest.warns(tk.BakeWarning, match="75.0% of the texels missed"):
        result = tk.bake(high.replace(positions=high.positions - [0, 0, 0.01]), low, maps=("height", "position"), size=32, front=0.05, rear=0.05)
    texels, points = centre_samples(low, 32)
    missed = result.miss_mask.reshape(-1)[texels]
    np.testing.assert_allclose(at(result.maps["position"], texels[missed]), points[missed], atol=1e-12)
    np.testing.assert_allclose(at(result.maps["height"], texels[~missed])[:, 0], -0.01, atol=1e-6)
    assert np.all(at(result.maps["height"], texels[missed]) == 0.0)
    assert np.all(np.isnan(result.distances[result.miss_mask]))


def test_height_file_scale_maps_the_largest_height_to_the_range(sphere_bake):
    _, _, _, result = sphere_bake
    largest = float(np.abs(result.maps["height"][result.padded]).max())
    assert result.scales["height"]["H"] == pytest.approx(largest)
    stored = result.file_image("height")
    assert stored.min() >= 0.0 and stored.max() <= 1.0
    assert min(stored.min(), 1.0 - stored.max()) < 1e-6  # one end of the range is reached
    assert f"height H {largest:.4g}" in result.summary()


def test_unknown_map_names_list_the_known_ones():
    low = tk.plane(segments=1, rings=1)
    with pytest.raises(tk.OptionError, match=r"unknown map 'shiny'; known maps: normal, height"):
        tk.bake(low, low, maps=("normal", "shiny"), size=8)
    with pytest.raises(tk.OptionError, match=r"must not repeat"):
        tk.bake(low, low, maps=("height", "height"), size=8)
    assert set(MAPS) >= {"normal", "height", "position"}


# ----------------------------------------------------------------------------------------------------
# ambient occlusion, bent normals, thickness


def test_ao_of_a_plane_is_one():
    low = quad([0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1])
    high = quad([-5, -5, 0], [10, 0, 0], [0, 10, 0], [0, 0, 1], cells=4)
    result = tk.bake(high, low, maps=("ao",), size=16, rays=64, front=0.01, rear=0.01)
    assert np.all(result.maps["ao"][result.mask] == 1.0)


@pytest.mark.parametrize("degrees", [60.0, 90.0, 135.0])
def test_ao_on_a_face_of_a_wedge_is_one_minus_cos_over_two(degrees):
    a = np.radians(degrees)
    length = 400.0
    # the edge is the z axis; face A is y = 0, x > 0 (normal +y), face B opens at angle a from it
    face_a = quad([0, 0, -length], [length, 0, 0], [0, 0, 2 * length], [0, 1, 0])
    face_b = quad([0, 0, -length], [length * np.cos(a), length * np.sin(a), 0], [0, 0, 2 * length], [np.sin(a), -np.cos(a), 0])
    low = quad([0.5, 0, -0.5], [1, 0, 0], [0, 0, 1], [0, 1, 0])  # on face A, 0.5 to 1.5 from the edge
    result = tk.bake(merged(face_a, face_b), low, maps=("ao",), size=16, rays=256, front=0.01, rear=0.01, padding=0)
    values = result.maps["ao"][result.mask, 0]
    expected = (1 - np.cos(a)) / 2
    assert result.misses == 0
    assert abs(values.mean() - expected) < 0.01, (values.mean(), expected)
    assert np.abs(values - expected).max() < 0.06


def test_ao_in_a_closed_box_is_zero_and_max_distance_opens_it():
    faces = []
    for axis in range(3):
        for side in (-1.0, 1.0):
            normal = np.zeros(3)
            normal[axis] = -side  # facing into the box
            u, v = np.eye(3)[(axis + 1) % 3] * 2, np.eye(3)[(axis + 2) % 3] * 2
            corner = -np.ones(3)
            corner[axis] = side
            faces.append(quad(corner, u, v, normal))
    box = merged(*faces)
    low = quad([-0.5, -0.5, -1], [1, 0, 0], [0, 1, 0], [0, 0, 1])  # on the floor, facing up into the box
    closed = tk.bake(box, low, maps=("ao",), size=8, rays=64, front=0.01, rear=0.01, padding=0)
    assert np.all(closed.maps["ao"][closed.mask] == 0.0)
    # occluders farther than 0.05 do not count: the walls are at least 0.5 away
    near = tk.bake(box, low, maps=("ao",), size=8, rays=64, front=0.01, rear=0.01, padding=0, max_distance=0.05)
    assert np.all(near.maps["ao"][near.mask] == 1.0)


def test_ao_of_a_convex_sphere_is_exactly_one_despite_its_smooth_normals():
    high = tk.uv_sphere(1.0, segments=32, rings=16)  # coarse: smooth normals lean far past the faces
    low = tk.uv_sphere(1.0, segments=12, rings=6)
    result = tk.bake(high, low, maps=("ao", "bent"), size=32, rays=64, space="object")
    assert result.misses == 0
    assert np.all(result.maps["ao"][result.mask] == 1.0)


def test_bent_normal_of_an_open_plane_is_the_normal_and_leans_away_from_a_wall():
    low = quad([0.5, 0, -0.5], [1, 0, 0], [0, 0, 1], [0, 1, 0])
    floor = quad([0, 0, -400], [400, 0, 0], [0, 0, 800], [0, 1, 0])
    open_result = tk.bake(floor, low, maps=("bent",), size=8, rays=256, front=0.01, rear=0.01, padding=0, space="object")
    bent = 2.0 * open_result.maps["bent"][open_result.mask].astype(np.float64) - 1.0
    assert np.abs(bent - [0, 1, 0]).max() < 0.02
    wall = quad([0, 0, -400], [0, 400, 0], [0, 0, 800], [1, 0, 0])  # the plane x = 0, facing +x (a 90-degree wedge)
    result = tk.bake(merged(floor, wall), low, maps=("bent",), size=8, rays=256, front=0.01, rear=0.01, padding=0, space="object")
    bent = 2.0 * result.maps["bent"][result.mask].astype(np.float64) - 1.0
    # the open directions are the half of the hemisphere with x > 0; their cosine-weighted (about +y) mean:
    # x : y = (int cos(phi) dphi * int sin^2 cos dtheta) : (int dphi * int cos^2 sin dtheta) = 2 : pi
    np.testing.assert_allclose(bent.mean(axis=0), np.array([2.0, np.pi, 0.0]) / np.hypot(2.0, np.pi), atol=0.01)


@pytest.mark.parametrize("cone", [0.0, 60.0])
def test_thickness_of_a_sphere_is_its_chord(cone):
    high = tk.uv_sphere(1.0, segments=256, rings=128)
    low = tk.uv_sphere(1.0, segments=24, rings=12)
    result = tk.bake(high, low, maps=("thickness",), size=32, rays=64, cone=cone, padding=0)
    a = np.radians(cone)
    expected = 2.0 if cone == 0 else 2.0 * 2 * (1 - np.cos(a) ** 3) / (3 * np.sin(a) ** 2)
    values = result.maps["thickness"][result.mask, 0]
    assert result.misses == 0
    assert abs(values.mean() - expected) < 0.005 * expected, (values.mean(), expected)
    assert np.abs(values - expected).max() < (0.001 if cone == 0 else 0.03) * expected + 2e-4


def test_thickness_of_a_slab_is_its_width():
    width = 0.3
    top = quad([-50, -50, 0], [100, 0, 0], [0, 100, 0], [0, 0, 1])
    bottom = quad([-50, -50, -width], [100, 0, 0], [0, 100, 0], [0, 0, -1])
    low = quad([0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1])
    straight = tk.bake(merged(top, bottom), low, maps=("thickness",), size=8, rays=16, cone=0.0, front=0.01, rear=0.01, padding=0)
    np.testing.assert_allclose(straight.maps["thickness"][straight.mask], width, rtol=1e-5)
    cone = tk.bake(merged(top, bottom), low, maps=("thickness",), size=8, rays=256, cone=60.0, front=0.01, rear=0.01, padding=0)
    assert abs(cone.maps["thickness"][cone.mask].mean() - 2 * width / (1 + np.cos(np.radians(60)))) < 0.003


def test_ao_rays_are_reproducible():
    high = tk.uv_sphere(1.0, segments=32, rings=16)
    low = tk.uv_sphere(0.95, segments=12, rings=6)
    box = merged(high, quad([-2, -2, -0.9], [4, 0, 0], [0, 4, 0], [0, 0, 1]))  # a floor through the sphere
    a = tk.bake(box, low, maps=("ao",), size=16, rays=16, threads=1)
    b = tk.bake(box, low, maps=("ao",), size=16, rays=16, threads=2)
    assert np.array_equal(a.maps["ao"], b.maps["ao"])
    assert 0.0 < a.maps["ao"][a.mask].min() < 1.0  # the floor occludes part of the sphere


# ----------------------------------------------------------------------------------------------------
# curvature


def torus_mean_curvature(points, major, minor):
    """Mean curvature of the ring torus at points on it: (R + 2 r cos v) / (2 r (R + r cos v)), convex positive."""
    cos_v = (np.hypot(points[:, 0], points[:, 1]) - major) / minor
    return (major + 2 * minor * cos_v) / (2 * minor * (major + minor * cos_v))


@pytest.mark.parametrize(
    "surface, expected, tolerance",
    [
        ("sphere", lambda p: np.full(len(p), 0.5), 4e-4),  # radius 2; 128 x 64 facets
        ("cylinder", lambda p: np.full(len(p), 0.5), 1e-6),  # radius 1: 1 / (2 r)
        ("torus", lambda p: torus_mean_curvature(p, 1.0, 0.35), 3e-3),
    ],
)
def test_curvature_matches_the_closed_form(surface, expected, tolerance):
    high, low = {
        "sphere": (tk.uv_sphere(2.0, segments=128, rings=64), tk.uv_sphere(2.0, segments=16, rings=8)),
        "cylinder": (tk.cylinder(1.0, 2.0, segments=128, rings=16), tk.cylinder(1.0, 2.0, segments=16, rings=2)),
        "torus": (tk.torus(1.0, 0.35, segments=256, rings=128), tk.torus(1.0, 0.35, segments=32, rings=16)),
    }[surface]
    result = tk.bake(high, low, maps=("curvature", "position"), size=64, padding=0)
    assert result.misses == 0
    keep = result.mask.copy()
    if surface == "cylinder":  # the open ends have no full vertex rings
        keep &= np.abs(result.maps["position"][..., 2]) < 0.8
    values = result.maps["curvature"][keep, 0].astype(np.float64)
    truth = expected(result.maps["position"][keep].astype(np.float64))
    assert np.ptp(truth) > 0 or surface != "torus"
    assert np.abs(values - truth).max() < tolerance * np.abs(truth).max(), np.abs(values - truth).max()


def test_curvature_file_scale_is_the_99th_percentile_of_its_magnitude():
    # a torus: |H| varies over it (its closed form), and every texel of the map is padded
    high, low = tk.torus(1.0, 0.35, segments=128, rings=64), tk.torus(1.0, 0.35, segments=32, rings=16)
    result = tk.bake(high, low, maps=("curvature",), size=64)
    magnitudes = np.abs(result.maps["curvature"][result.padded, 0])
    assert result.scales["curvature"]["C"] == float(np.percentile(magnitudes, 99))  # as numpy interpolates, to the bit
    assert magnitudes.size > 0.9 * 64 * 64 and np.ptp(magnitudes) > 1.0
    stored = result.file_image("curvature")
    assert np.allclose(stored[result.padded, 0], np.clip(0.5 + result.maps["curvature"][result.padded, 0] / (2 * result.scales["curvature"]["C"]), 0, 1))


def test_absolute_percentile_kernel_agrees_with_numpy_on_awkward_inputs():
    from tangentkit._validate import read_only
    from tangentkit.bake._kernels import absolute_percentile

    rng = np.random.default_rng(7)
    cases = [np.zeros(0, np.float32), np.float32([3.0]), np.float32([-2.0, 1.0]), np.zeros(5, np.float32),
             np.float32([1.0] * 50 + [-1.0] * 50), (rng.standard_normal(20001) * 10.0 ** rng.integers(-6, 6, 20001)).astype(np.float32)]
    for values in cases:
        where = rng.random(values.size) < 0.8 if values.size > 100 else np.ones(values.size, bool)
        expected = float(np.percentile(np.abs(values[where]), 99)) if where.any() else 0.0
        for q, want in ((99.0, expected),) + (((0.0, float(np.abs(values[where]).min())), (100.0, float(np.abs(values[where]).max()))) if where.any() else ()):
            # read-only, as the bake passes them (one signature: tests/test_bake.py)
            assert absolute_percentile(read_only(values, np.float32), read_only(where, np.bool_), q) == want, (values[:5], q)


def test_curvature_sign_follows_the_normals():
    from tangentkit.bake.curvature import mean_curvature

    sphere = tk.uv_sphere(1.0, segments=32, rings=16)
    inside_out = sphere.replace(normals=-sphere.normals)
    assert np.all(mean_curvature(sphere) > 0.99) and np.all(mean_curvature(inside_out) < -0.99)


# ----------------------------------------------------------------------------------------------------
# id and color


def square_grid(cells, uvs_of):
    """The unit square at z = 0 as a grid; uvs from ``uvs_of(x, y)``."""
    x, y = np.meshgrid(np.linspace(0, 1, cells + 1), np.linspace(0, 1, cells + 1))
    x, y = x.ravel(), y.ravel()
    i, j = np.meshgrid(np.arange(cells), np.arange(cells), indexing="ij")
    a = (i * (cells + 1) + j).ravel()
    faces = np.concatenate([np.column_stack([a, a + 1, a + cells + 2]), np.column_stack([a, a + cells + 2, a + cells + 1])])
    return tk.Mesh(np.column_stack([x, y, np.zeros_like(x)]), faces, normals=np.tile([0.0, 0, 1], (len(x), 1)), uvs=uvs_of(x, y))


# high: the square's UVs rotated a quarter turn and shrunk into [0.1, 0.9]; low: a plain layout
HIGH_UV = lambda x, y: np.column_stack([0.1 + 0.8 * y, 0.1 + 0.8 * (1 - x)])  # noqa: E731
LOW_UV = lambda x, y: np.column_stack([0.05 + 0.9 * x, 0.05 + 0.9 * y])  # noqa: E731


def textured(tmp_path, image, cells=6):
    path = tmp_path / "texture.png"
    tk.write_image(path, image, bits=16, color_space="sRGB")
    return square_grid(cells, HIGH_UV).replace(texture=tk.Texture(str(path)))


def test_checkerboard_moves_between_two_uv_layouts_within_bilinear_error(tmp_path):
    squares, texels = 8, 64  # 8 x 8 squares of 8 x 8 texels
    rows, columns = np.indices((texels, texels)) // (texels // squares)
    board = ((rows + columns) % 2).astype(np.float32)[..., None] * np.array([1.0, 0.5, 0.25], np.float32)
    high = textured(tmp_path, board)
    low = square_grid(3, LOW_UV)
    result = tk.bake(high, low, maps=("color",), size=96, padding=2, front=0.01, rear=0.01)
    assert result.color_spaces["color"] == "sRGB" and "color (sRGB)" in result.summary()
    ids, points = centre_samples(low, 96)
    uv = HIGH_UV(points[:, 0], points[:, 1])
    # the board's value at each texel's surface point, and how far (in board texels) the point is from a square's edge
    x, y = uv[:, 0] * texels, (1 - uv[:, 1]) * texels
    expected = ((np.floor(x / 8) + np.floor(y / 8)) % 2)[:, None] * [1.0, 0.5, 0.25]
    edge = np.minimum(np.abs(x / 8 - np.round(x / 8)), np.abs(y / 8 - np.round(y / 8))) * 8
    got = at(result.maps["color"], ids)
    far = edge > 0.5 + 1e-9  # bilinear reads only texels of one square there
    assert far.mean() > 0.7
    np.testing.assert_allclose(got[far], expected[far], atol=1e-4)  # 16-bit texture: steps of 1.5e-5
    # near an edge: between the two squares' values, off by at most the bilinear ramp's reach (one board texel)
    assert np.all((got[~far] >= -1e-6) & (got[~far] <= np.array([1.0, 0.5, 0.25]) + 1e-6))


def test_a_linear_texture_moves_exactly(tmp_path):
    # bilinear filtering reproduces a linear function of the texel grid exactly (away from the wrap-around)
    rows, columns = np.indices((64, 64))
    ramp = np.stack([columns / 63.0, rows / 63.0, np.full((64, 64), 0.25)], axis=-1).astype(np.float32)
    high = textured(tmp_path, ramp)
    low = square_grid(3, LOW_UV)
    result = tk.bake(high, low, maps=("color",), size=64, padding=2, front=0.01, rear=0.01)
    ids, points = centre_samples(low, 64)
    uv = HIGH_UV(points[:, 0], points[:, 1])
    column, row = uv[:, 0] * 64 - 0.5, (1 - uv[:, 1]) * 64 - 0.5
    expected = np.column_stack([column / 63.0, row / 63.0, np.full(len(uv), 0.25)])
    np.testing.assert_allclose(at(result.maps["color"], ids), expected, atol=2e-5)


def test_each_face_reads_its_own_materials_texture(tmp_path):
    # a scan's texture pages: two materials with textures of their own and one without; the color map read
    # the most used material's texture on every face
    ramp = np.indices((16, 16))[1][..., None] / 15.0 * np.array([1.0, 0.5, 0.0])  # red-orange ramp in u
    flat = np.ones((16, 16, 1)) * np.array([0.2, 0.4, 0.8])
    paths = []
    for name, image, space in (("ramp.png", ramp, "sRGB"), ("flat.exr", flat, "linear")):  # the second page linear
        tk.write_image(tmp_path / name, image.astype(np.float32), color_space=space)
        paths.append(tk.Texture(str(tmp_path / name)))
    high = square_grid(6, HIGH_UV)
    centre_x = high.positions[high.faces].mean(axis=1)[:, 0]
    page = np.where(centre_x < 0.5, 0, np.where(centre_x < 5 / 6, 1, -1))  # left: ramp, middle: flat, right strip: none
    colours = np.tile([0.0, 1.0, 0.0], (high.n_vertices, 1))  # vertex colours, sRGB: what the untextured strip shows
    high = high.replace(texture=paths[0], textures=tuple(paths), face_textures=page, colors=colours)
    low = square_grid(3, LOW_UV)
    result = tk.bake(high, low, maps=("color",), size=64, padding=2, front=0.01, rear=0.01)
    ids, points = centre_samples(low, 64)
    got = at(result.maps["color"], ids)
    texel = 1.0 / (0.9 * 64)
    x = points[:, 0]
    left, middle, right = x < 0.5 - texel, (x > 0.5 + texel) & (x < 5 / 6 - texel), x > 5 / 6 + texel
    assert left.sum() > 100 and middle.sum() > 100 and right.sum() > 20
    u = HIGH_UV(points[:, 0], points[:, 1])[:, 0]
    expected = np.clip((u * 16 - 0.5) / 15.0, 0.0, 1.0)[:, None] * [1.0, 0.5, 0.0]  # the ramp, bilinear, clamped at its ends
    inside = left & (u * 16 > 1.0) & (u * 16 < 15.0)
    np.testing.assert_allclose(got[inside], expected[inside], atol=1e-4)
    from tangentkit import _srgb

    encoded = _srgb.encode(np.array([0.2, 0.4, 0.8]))  # the linear page, in the main (sRGB) page's space
    np.testing.assert_allclose(got[middle], np.broadcast_to(encoded, got[middle].shape), atol=1e-4)
    np.testing.assert_allclose(got[right], np.broadcast_to([0.0, 1.0, 0.0], got[right].shape), atol=1e-6)
    assert result.color_spaces["color"] == "sRGB"


def test_vertex_colours_are_interpolated_at_the_hit():
    low = square_grid(3, LOW_UV)
    high = square_grid(5, LOW_UV)
    linear = lambda p: np.column_stack([p[:, 0], p[:, 1], 1 - 0.5 * p[:, 0]])  # noqa: E731
    high = high.replace(colors=linear(high.positions), color_space="linear")
    result = tk.bake(high, low, maps=("color",), size=32, padding=2, front=0.01, rear=0.01)
    assert result.color_spaces["color"] == "linear"
    ids, points = centre_samples(low, 32)
    np.testing.assert_allclose(at(result.maps["color"], ids), linear(points), atol=1e-6)


def test_id_map_is_the_part_colour_away_from_part_borders():
    from tangentkit.bake.id import part_color

    high = square_grid(8, LOW_UV)
    centroid_x = high.positions[high.faces].mean(axis=1)[:, 0]
    high = high.replace(parts=(centroid_x > 0.5).astype(np.int64), part_names=("left", "right"))
    low = square_grid(2, LOW_UV)
    result = tk.bake(high, low, maps=("id",), size=48, padding=2, front=0.01, rear=0.01)
    ids, points = centre_samples(low, 48)
    got = at(result.maps["id"], ids)
    texel = 1.0 / (0.9 * 48)
    for name, side in (("left", points[:, 0] < 0.5 - texel), ("right", points[:, 0] > 0.5 + texel)):
        assert side.sum() > 100
        assert np.all(got[side] == np.array(part_color(name), dtype=np.float32))
    # the same name has the same colour whatever the part's index or the mesh
    swapped = high.replace(parts=1 - high.parts, part_names=("right", "left"))
    again = tk.bake(swapped, low, maps=("id",), size=48, padding=2, front=0.01, rear=0.01)
    assert np.array_equal(again.maps["id"], result.maps["id"])
    assert part_color("left") != part_color("right")
    assert all(round(c * 255) == c * 255 for c in part_color("left"))  # 8-bit files store it exactly


def test_color_without_colours_or_texture_is_refused_before_any_work(tmp_path):
    low = square_grid(1, LOW_UV)
    with pytest.raises(tk.MeshError, match=r"has neither vertex colours nor a base-colour texture"):
        tk.bake(low, low, maps=("normal", "color"), size=8)
    broken = tmp_path / "broken.png"
    broken.write_bytes(b"\x89PNG\r\n\x1a\n not really")
    with pytest.raises(tk.FileFormatError, match=r"broken.png: cannot read image"):
        tk.bake(low.replace(texture=tk.Texture(str(broken))), low, maps=("color",), size=8)
    with pytest.raises(tk.FileFormatError, match=r"texture .*missing.png: no such file"):
        tk.bake(low.replace(texture=tk.Texture(str(tmp_path / "missing.png"))), low, maps=("color",), size=8)
