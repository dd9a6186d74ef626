"""Maps other than the normal map, against closed forms (tangentkit.bake with maps=...)."""

import json

import numpy as np
import pytest

import tangentkit as tk
import tangentkit.bake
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
