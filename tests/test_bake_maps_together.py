"""Maps baked together are the maps baked alone, texel for texel (the driver scatters and pads every map
in one pass over one array of all of them; nothing of one map may leak into another)."""

import numpy as np
import pytest

import tangentkit as tk
from tangentkit.bake import dilate
from tangentkit.scenes import bumped_torus

FIVE = ("normal", "height", "position", "curvature", "id")


def bits(image: np.ndarray) -> np.ndarray:
    """The float32 image's bit patterns: equal bits, not merely equal values (-0.0 and NaN count)."""
    return np.ascontiguousarray(image, dtype=np.float32).view(np.uint32)


@pytest.fixture(scope="module")
def torus():
    scene = bumped_torus(high_resolution=(96, 48), low_resolution=(24, 12))
    high = scene.high
    # four parts (quarters of the ring), so the id map has borders where its samples mix colours
    angle = np.arctan2(*high.positions[high.faces].mean(axis=1)[:, 1::-1].T) % (2 * np.pi)
    high = high.replace(parts=(angle // (np.pi / 2)).astype(np.int64), part_names=("a", "b", "c", "d"))
    # a hole in the high mesh: some rays miss, so every map's miss value is in play as well
    keep = ~((angle > 1.0) & (angle < 1.15))
    high = high.replace(faces=high.faces[keep], parts=high.parts[keep])
    return high, scene.low


@pytest.mark.parametrize("options", [{"samples": 1}, {"samples": 2, "space": "object"}, {"samples": 1, "tiles": (2, 3)}])
def test_five_maps_together_equal_each_alone(torus, options):
    high, low = torus
    common = dict(size=64, padding=5, front=0.05, rear=0.05, threads=2)
    together = tk.bake(high, low, maps=FIVE, **common, **options)
    assert together.misses > 0 and together.texels > together.misses  # hits and misses both
    for name in FIVE:
        alone = tk.bake(high, low, maps=(name,), **common, **options)
        image = together.maps[name]
        assert image.shape == alone.maps[name].shape and image.dtype == np.float32
        assert image.flags.c_contiguous
        assert np.ptp(image[together.padded], axis=0).min() > 0, name  # not a constant map: the comparison can fail
        np.testing.assert_array_equal(bits(image), bits(alone.maps[name]), err_msg=name)
        np.testing.assert_array_equal(bits(together.distances), bits(alone.distances))
        assert np.array_equal(together.padded, alone.padded) and np.array_equal(together.miss_mask, alone.miss_mask)
        assert together.scales.get(name) == alone.scales.get(name)
    # the padding reached past the charts' extension rings, where only the dilation writes
    assert (together.padded & ~tk.bake(high, low, maps=("height",), **{**common, "padding": 2}, **options).padded).any()


def test_ao_bent_thickness_and_color_together_equal_each_alone(torus):
    high, low = torus
    colors = np.column_stack([high.positions[:, 0] * 0.3 + 0.5, high.positions[:, 1] * 0.3 + 0.5, np.full(high.n_vertices, 0.25)])
    high = high.replace(colors=colors, color_space="linear")
    maps = ("bent", "ao", "color", "thickness", "normal")
    common = dict(size=32, padding=3, front=0.05, rear=0.05, rays=8)
    together = tk.bake(high, low, maps=maps, **common)
    for name in maps:
        alone = tk.bake(high, low, maps=(name,), **common)
        np.testing.assert_array_equal(bits(together.maps[name]), bits(alone.maps[name]), err_msg=name)


def test_dilating_channels_together_equals_each_channel_alone(rng):
    image = rng.random((40, 56, 7)).astype(np.float32)
    mask = rng.random((40, 56)) < 0.03
    grown, filled = dilate(image, mask, padding=5)
    assert (filled & ~mask).sum() > 100
    for c in range(7):
        alone, alone_filled = dilate(image[:, :, c : c + 1], mask, padding=5)
        np.testing.assert_array_equal(bits(grown[:, :, c : c + 1]), bits(alone))
        assert np.array_equal(filled, alone_filled)
    assert np.array_equal(grown[~filled], image[~filled])  # beyond the padding nothing changes


def test_padding_split_between_threads_equals_one_thread(rng):
    """The maps are shared out between threads (each map's dilation is independent of the others'): the same
    bits as one thread, and as each map dilated alone in the order of ring after ring (each ring reads only
    the rings before it), and the unit map's grown texels are unit again (|2 rgb - 1| = 1) after the last ring."""
    from tangentkit.bake.padding import _TEXELS_PER_THREAD, Rings

    h, w = 300, 320
    mask = rng.random((h, w)) < 0.002  # scattered texels: many padding texels per ring
    rings = Rings.of(mask, 12)
    grown = rings.filled & ~mask
    assert grown.sum() > 4 * _TEXELS_PER_THREAD  # enough texels for the maps to be shared out
    assert np.array_equal(np.sort(rings._order), np.flatnonzero(grown))
    vectors = rng.normal(size=(h * w, 3))
    unit = ((vectors / np.linalg.norm(vectors, axis=1, keepdims=True) + 1.0) / 2.0).astype(np.float32)
    flat = np.concatenate([unit.reshape(-1), rng.random(h * w * 2).astype(np.float32)])  # a unit map, then a 2-channel map
    spans = np.array([[0, 3], [3 * h * w, 2]], dtype=np.int64)
    # the reference: ring after ring, each ring's texels the mean of their lower-ring neighbours, in float64 sums
    level = np.pad(rings._level, 1, constant_values=-1)  # beyond the map's edges: no neighbour
    reference = []
    for image in (unit.copy(), flat[3 * h * w:].reshape(h * w, 2).copy()):
        grid = np.pad(image.reshape(h, w, -1), ((1, 1), (1, 1), (0, 0)))
        for r in range(1, 13):
            ring = level[1:-1, 1:-1] == r
            total, weight = np.zeros((h, w, grid.shape[2])), np.zeros((h, w, 1))
            for di in (-1, 0, 1):  # the neighbours in the kernel's order, summed in float64
                for dj in (-1, 0, 1):
                    near = level[1 + di : h + 1 + di, 1 + dj : w + 1 + dj]
                    use = ((near >= 0) & (near < r))[:, :, None]
                    s = 1.0 if (di == 0 or dj == 0) else 0.5
                    total += np.where(use, s * grid[1 + di : h + 1 + di, 1 + dj : w + 1 + dj].astype(np.float64), 0.0)
                    weight += np.where(use, s, 0.0)
            inner = grid[1:-1, 1:-1]
            inner[ring] = (total / np.where(weight > 0, weight, 1.0))[ring]
        reference.append(grid[1:-1, 1:-1].reshape(h * w, -1))
    v = 2.0 * reference[0].astype(np.float64) - 1.0  # the unit map made unit again where it grew
    grew = grown.reshape(-1)
    reference[0][grew] = ((v / np.linalg.norm(v, axis=1, keepdims=True) + 1.0) / 2.0)[grew]
    results = []
    for threads in (1, 2, 3):
        images = flat.copy()
        rings.apply_flat(images, spans, units=[0], threads=threads)
        results.append(images)
    for other in results[1:]:
        np.testing.assert_array_equal(bits(other), bits(results[0]))
    np.testing.assert_array_equal(bits(results[0]), bits(np.concatenate([reference[0].reshape(-1), reference[1].reshape(-1)])))
    padded = results[0][: 3 * h * w].reshape(h * w, 3)[grown.reshape(-1)].astype(np.float64)
    np.testing.assert_allclose(np.linalg.norm(2.0 * padded - 1.0, axis=1), 1.0, atol=1e-6)
    # the 2-channel map is not unit, and is not made unit; outside the padding nothing changed
    assert np.abs(np.linalg.norm(2.0 * results[0][3 * h * w:].reshape(h * w, 2)[grown.reshape(-1)] - 1.0, axis=1) - 1.0).max() > 0.1
    np.testing.assert_array_equal(results[0][: 3 * h * w].reshape(h * w, 3)[~grown.reshape(-1)], unit[~grown.reshape(-1)])
