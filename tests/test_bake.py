import warnings

import numpy as np
import pytest

import tangentkit as tk
from tangentkit.bake import BakeWarning, corner_mesh, dilate
from tangentkit.scenes import bumped_torus, decode_errors
from tangentkit.tangents import corner_tangents


def mikktspace(mesh):
    """The low mesh's MikkTSpace corner tangents (what bake_normal_map computes for a low without tangents)."""
    return corner_tangents(mesh.positions, mesh.normals, mesh.uvs, mesh.faces)


def plane(cells=8, z=0.0, normal=None, uv_scale=1.0, drop=None):
    """A unit square grid at height z, uvs = xy; ``normal(xy)`` gives vertex normals (default +z)."""
    x, y = np.meshgrid(np.linspace(0, 1, cells + 1), np.linspace(0, 1, cells + 1))
    xy = np.column_stack([x.ravel(), y.ravel()])
    positions = np.column_stack([xy, np.full(len(xy), z)])
    i, j = np.meshgrid(np.arange(cells), np.arange(cells), indexing="ij")
    a = (i * (cells + 1) + j).ravel()
    faces = np.concatenate([np.column_stack([a, a + 1, a + cells + 2]), np.column_stack([a, a + cells + 2, a + cells + 1])])
    if drop is not None:
        centres = positions[faces].mean(axis=1)
        faces = faces[~drop(centres[:, 0], centres[:, 1])]
    normals = np.tile([0.0, 0.0, 1.0], (len(xy), 1)) if normal is None else normal(xy)
    return tk.Mesh(positions, faces, normals=normals, uvs=xy * uv_scale)


def tilted(xy):
    """Vertex normals (x - 0.5, 0, 1): linear in x, so interpolation is exact before normalizing."""
    return np.column_stack([xy[:, 0] - 0.5, np.zeros(len(xy)), np.ones(len(xy))])


def expected_tilted(x, cells=16):
    """Unit vertex normals of ``tilted`` interpolated linearly between grid lines of a ``cells`` grid."""
    grid = np.clip(np.floor(x * cells), 0, cells - 1)
    t = (x * cells - grid)[..., None]
    unit = lambda a: a / np.linalg.norm(a, axis=-1, keepdims=True)  # noqa: E731
    at = lambda g: unit(np.stack([g / cells - 0.5, np.zeros_like(g), np.ones_like(g)], axis=-1))  # noqa: E731
    return unit((1 - t) * at(grid) + t * at(grid + 1))


def texel_centres(size):
    rows, cols = np.mgrid[0:size, 0:size]
    return (cols + 0.5) / size, 1 - (rows + 0.5) / size


# ----------------------------------------------------------------------------------------------------
# closed-form ray model on planes


def test_plane_bake_reads_the_high_normal_straight_below():
    low = plane(4)
    high = plane(16, z=-0.05, normal=tilted)
    result = tk.bake_normal_map(high, low, size=32, tangents=mikktspace(low), padding=0)
    u, _ = texel_centres(32)
    expected = expected_tilted(u)
    assert result.mask.all() and not result.miss_mask.any()
    # the low plane's frame is (x, y, z), so the coefficients are the normal itself
    assert np.abs(2 * result.image - 1 - expected).max() < 1e-5
    assert np.allclose(result.distances, -0.05, atol=1e-6)


def test_cage_sets_the_ray_direction():
    low = plane(4)
    cage = low.replace(positions=low.positions + [0.2, 0.0, 1.0])
    high = plane(16, z=-0.1, normal=tilted)
    result = tk.bake_normal_map(high, low, size=32, cage=cage, rear=0.5, tangents=mikktspace(low), padding=0)
    # the ray from (x + 0.2, y, 1) through (x, y, 0) meets z = -0.1 at x - 0.02
    u, _ = texel_centres(32)
    inside = u - 0.02 > 0.0
    expected = expected_tilted(u - 0.02)
    assert np.abs(2 * result.image - 1 - expected)[inside].max() < 1e-5
    assert result.miss_mask[~inside].all()  # those rays pass the high plane's edge at x = 0


def test_front_and_rear_bound_the_rays():
    low = plane(2)
    above, below = plane(2, z=0.05), plane(2, z=-0.05)
    for high, keyword in ((above, "front"), (below, "rear")):
        with pytest.warns(BakeWarning, match="missed"):
            short = tk.bake_normal_map(high, low, size=8, tangents=mikktspace(low), front=0.01, rear=0.01, padding=0)
        assert short.miss_mask.all()
        long = tk.bake_normal_map(high, low, size=8, tangents=mikktspace(low), **{"front": 0.01, "rear": 0.01, keyword: 0.1}, padding=0)
        assert not long.miss_mask.any()
        # defaults reach the high surface on either side
        default = tk.bake_normal_map(high, low, size=8, tangents=mikktspace(low), padding=0)
        assert not default.miss_mask.any()
        assert getattr(default, keyword) >= 0.05


def test_first_hit_is_the_one_nearest_the_cage():
    low = plane(2)
    up = plane(2, z=0.02, normal=lambda xy: np.tile([1.0, 0.0, 1.0], (len(xy), 1)))
    down = plane(2, z=-0.02, normal=lambda xy: np.tile([-1.0, 0.0, 1.0], (len(xy), 1)))
    both = tk.Mesh(np.vstack([up.positions, down.positions]), np.vstack([up.faces, down.faces + up.n_vertices]), normals=np.vstack([up.normals, down.normals]))
    result = tk.bake_normal_map(both, low, size=8, tangents=mikktspace(low), front=0.1, rear=0.1, padding=0)
    assert np.allclose(2 * result.image - 1, [np.sqrt(0.5), 0.0, np.sqrt(0.5)], atol=1e-6)


def test_misses_are_flagged_not_hidden():
    low = plane(8)
    hole = lambda x, y: (np.abs(x - 0.5) < 0.25) & (np.abs(y - 0.5) < 0.25)  # noqa: E731
    high = plane(8, z=-0.01, normal=tilted, drop=hole)
    result = tk.bake_normal_map(high, low, size=32, tangents=mikktspace(low), front=0.05, rear=0.05, padding=0)
    u, v = texel_centres(32)
    inside = hole(u, v)
    assert result.miss_mask[inside].all() and not result.miss_mask[~inside].any()
    # missed texels hold the low's own normal (flat), and the mask says so
    assert np.allclose(result.image[inside], [0.5, 0.5, 1.0])
    assert np.isnan(result.distances[inside]).all()
    assert result.misses == inside.sum()


def test_meshes_apart_in_space_warn_with_the_ratio():
    low = plane(4)
    far = plane(4, z=10.0)
    with pytest.warns(BakeWarning, match=r"100\.0% of the texels missed.*overlap in space"):
        result = tk.bake_normal_map(far, low, size=16, tangents=mikktspace(low))
    assert result.miss_ratio == 1.0
    assert "meshes do not overlap in space?" in result.summary()


def test_green_channel_convention():
    low = plane(4)
    high = plane(8, z=-0.01, normal=lambda xy: np.column_stack([xy[:, 0] - 0.5, xy[:, 1] - 0.5, np.ones(len(xy))]))
    plus = tk.bake_normal_map(high, low, size=16, tangents=mikktspace(low), padding=0)
    minus = tk.bake_normal_map(high, low, size=16, tangents=mikktspace(low), padding=0, y="-")
    assert np.allclose(minus.image[..., 1], 1 - plus.image[..., 1], atol=1e-6)
    assert np.allclose(minus.image[..., [0, 2]], plus.image[..., [0, 2]])
    # +Y: green grows with v (up the image), i.e. falls with the row index
    assert plus.image[0, 8, 1] > 0.5 > plus.image[-1, 8, 1]


# ----------------------------------------------------------------------------------------------------
# padding


def test_dilate_grows_one_texel_into_a_square():
    image = np.zeros((9, 9, 3), np.float32)
    mask = np.zeros((9, 9), bool)
    image[4, 4], mask[4, 4] = (0.2, 0.4, 0.6), True
    grown, filled = dilate(image, mask, padding=2)
    assert filled[2:7, 2:7].all() and filled.sum() == 25
    assert np.allclose(grown[filled], (0.2, 0.4, 0.6))
    assert not grown[~filled].any()


def test_dilate_takes_the_nearer_chart():
    image = np.zeros((1, 10, 1), np.float32)
    mask = np.zeros((1, 10), bool)
    image[0, 0], image[0, 9] = 1.0, 3.0
    mask[0, [0, 9]] = True
    grown, filled = dilate(image, mask, padding=8)
    assert filled.all()
    assert grown[0, :5, 0].tolist() == [1.0] * 5 and grown[0, 5:, 0].tolist() == [3.0] * 5


@pytest.mark.parametrize("shape, share, rings", [((41, 57), 0.01, 6), ((23, 9), 0.3, 3), ((30, 30), 0.001, 40), ((7, 64), 0.9, 2)])
def test_the_rings_are_the_chessboard_distance_in_raster_order(rng, shape, share, rings):
    """ring_levels against the closed form: each texel's ring is its Chebyshev distance to the nearest filled
    texel (brute force over every pair), -1 beyond ``rings``; the ring texels listed by ``2 ring + row``, then in
    raster order, so that every texel comes after each neighbour of a lower ring (what the dilation reads)."""
    from tangentkit.bake._kernels import ring_levels

    filled = rng.random(shape) < share
    filled[0, -1] = True  # one at a corner: rings clipped by the map's edges
    level, order = ring_levels(filled, rings)
    rows, cols = np.indices(shape)
    seeds = np.argwhere(filled)
    distance = np.max(np.abs(np.stack([rows, cols], -1)[:, :, None, :] - seeds[None, None]), axis=-1).min(axis=-1)
    assert np.array_equal(level, np.where(distance <= rings, distance, -1))
    flat = level.reshape(-1)
    ringed = np.flatnonzero(flat > 0)
    expected = ringed[np.lexsort((ringed, 2 * flat[ringed] + ringed // shape[1]))]
    assert np.array_equal(order, expected)
    place = np.full(flat.size, -1)
    place[order] = np.arange(order.size)
    for p in order:  # brute force: each lower-ring neighbour is placed earlier
        i, j = divmod(int(p), shape[1])
        for a in range(max(i - 1, 0), min(i + 2, shape[0])):
            for b in range(max(j - 1, 0), min(j + 2, shape[1])):
                if 0 < level[a, b] < level[i, j]:
                    assert place[a * shape[1] + b] < place[p]


def test_the_extension_weights_rebuild_the_texel_centres(rng):
    """The unclamped barycentrics of texel centres in their triangles' UV planes give back the centres, and
    are flagged usable exactly where the triangle has UV area and no weight is below -1."""
    from tangentkit.bake.padding import _unclamped_barycentrics

    uvs = rng.random((60, 2))
    faces = rng.integers(0, 60, (40, 3))
    faces[0] = [5, 5, 7]  # no UV area
    height, width = 48, 64
    triangles = rng.integers(0, 40, 500)
    triangles[:3] = 0
    texels = rng.integers(0, height * width, 500)
    weights, good = _unclamped_barycentrics(uvs, faces, triangles, texels, height, width)
    centres = np.column_stack([(texels % width + 0.5) / width, 1.0 - (texels // width + 0.5) / height])
    corners = uvs[faces[triangles]]
    e1, e2 = corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]
    area = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0] != 0
    rebuilt = np.einsum("kc,kcj->kj", weights, corners)
    assert np.allclose(rebuilt[area], centres[area], atol=1e-9) and np.allclose(weights[area].sum(axis=1), 1.0)
    assert np.array_equal(good, area & (weights.min(axis=1) >= -1.0)) and not good[:3].any() and good.any() and not good[area].all()


@pytest.mark.parametrize("rings, share", [(1, 0.5), (2, 0.02), (2, 0.7), (5, 0.02)])
def test_grown_labels_reach_the_chessboard_rings_from_a_neighbour_one_ring_in(rng, rings, share):
    """grow_labels labels exactly the empty texels within ``rings`` (Chebyshev distance) of a labelled one,
    each with the label of an 8-neighbour one ring nearer, and lists them ring by ring."""
    from tangentkit.bake._kernels import grow_labels

    labels = np.where(rng.random((37, 45)) < share, rng.integers(0, 9, (37, 45)), -1).astype(np.int32)
    labels[-1, 0] = 3  # at a corner
    before = labels.copy()
    added = grow_labels(labels, rings)
    rows, cols = np.indices(labels.shape)
    seeds = np.argwhere(before >= 0)
    distance = np.max(np.abs(np.stack([rows, cols], -1)[:, :, None, :] - seeds[None, None]), axis=-1).min(axis=-1)
    expected = (distance >= 1) & (distance <= rings)
    assert sorted(added.tolist()) == np.flatnonzero(expected).tolist()
    assert np.all(np.diff(distance.reshape(-1)[added]) >= 0)  # ring by ring
    assert np.array_equal(labels[before >= 0], before[before >= 0]) and (labels[~expected & (before < 0)] == -1).all()
    padded_labels, padded_distance = np.pad(labels, 1, constant_values=-1), np.pad(distance, 1, constant_values=10**6)
    for t in added:
        i, j = divmod(int(t), labels.shape[1])
        window = (slice(i, i + 3), slice(j, j + 3))
        nearer = padded_distance[window] == distance[i, j] - 1
        assert labels[i, j] in padded_labels[window][nearer]


def test_bake_pads_every_chart():
    scene = bumped_torus(high_resolution=(96, 48), low_resolution=(16, 8))
    result = tk.bake_normal_map(scene.high, scene.low, size=128, tangents=mikktspace(scene.low), padding=3)

    def near(rings):  # texels within `rings` (Chebyshev distance) of a covered texel
        out = np.zeros_like(result.mask)
        padded = np.pad(result.mask, rings)
        for di in range(2 * rings + 1):
            for dj in range(2 * rings + 1):
                out |= padded[di : di + 128, dj : dj + 128]
        return out

    # every texel within 3 rings holds data (2 rings baked past the border, 1 of dilation), no texel beyond
    assert result.padded[near(3)].all() and not result.padded[~near(3)].any()
    assert np.allclose(result.image[~result.padded], [0.5, 0.5, 1.0])
    assert np.allclose(np.linalg.norm(2 * result.image[result.padded] - 1, axis=1), 1.0, atol=1e-5)


# ----------------------------------------------------------------------------------------------------
# accuracy against the analytic bumped torus


@pytest.fixture(scope="module")
def torus():
    scene = bumped_torus()
    return scene, tk.RayCaster(scene.high), mikktspace(scene.low)


def test_accuracy_against_the_analytic_normals(torus):
    scene, caster, tangents = torus
    result = tk.bake_normal_map(scene.high, scene.low, size=512, caster=caster)  # default: MikkTSpace tangents
    assert np.array_equal(result.tangents, tangents)
    assert result.misses == 0 and result.singular == 0
    errors = decode_errors(scene, result.image, tangents=tangents)
    # Cycles reaches mean 0.05, p99 0.1, border p99 0.4 degrees at 2048; the bilinear part of the error
    # shrinks with the texel size squared, and this high mesh alone is 0.03 degrees off the truth, so at
    # 512 texels these bounds are tighter than that target scaled down
    assert errors.mean < 0.09, str(errors)
    assert errors.p99 < 0.2, str(errors)
    assert errors.border_p99 < 0.2, str(errors)
    # and the error shrinks with the map's resolution
    coarse = decode_errors(scene, tk.bake_normal_map(scene.high, scene.low, size=128, tangents=tangents, caster=caster).image, tangents=tangents)
    assert coarse.mean > 4 * errors.mean


def test_mirrored_uvs_decode_correctly(torus):
    _, caster, _ = torus
    scene = bumped_torus(mirror=True)
    tangents = mikktspace(scene.low)
    mirrored = np.repeat(scene.face_charts % 2 == 1, 3)
    assert (tangents[mirrored, 3] == -1).all() and (tangents[~mirrored, 3] == 1).all()
    result = tk.bake_normal_map(scene.high, scene.low, size=512, tangents=tangents, caster=caster)
    errors = decode_errors(scene, result.image, tangents=tangents)
    assert errors.mean < 0.09 and errors.p99 < 0.2 and errors.border_p99 < 0.2, str(errors)


def test_object_and_tangent_space_maps_decode_to_the_same_normals(torus):
    scene, caster, tangents = torus
    common = dict(size=256, tangents=tangents, caster=caster)
    tangent = decode_errors(scene, tk.bake_normal_map(scene.high, scene.low, **common).image, tangents=tangents, count=50_000)
    world = decode_errors(scene, tk.bake_normal_map(scene.high, scene.low, space="object", **common).image, space="object", count=50_000)
    between = np.degrees(np.arccos(np.clip(np.einsum("kj,kj->k", tangent.decoded, world.decoded), -1, 1)))
    assert np.percentile(between, 99) < 0.25 and between.mean() < 0.05


def test_flat_high_equal_to_low_is_flat_blue(torus):
    scene = torus[0]
    low = scene.low
    result = tk.bake_normal_map(low, low, size=128, tangents=mikktspace(low))
    assert result.misses == 0
    raster = tk.rasterize_uv(low.uvs, low.faces, 128, 128)
    border = np.zeros(128 * 128, bool)
    border[raster.texels[raster.conservative]] = True
    border = border.reshape(128, 128)
    deviation = np.abs(result.image - [0.5, 0.5, 1.0]).max(axis=2)
    assert deviation[result.mask & ~border].max() < 2e-5
    # texels whose centre lies just outside the chart extend its plane a little: still flat to 8 bits
    assert deviation[border].max() < 1e-3


def test_supersampling_averages_in_the_frames(torus):
    scene, caster, tangents = torus
    one = tk.bake_normal_map(scene.high, scene.low, size=256, tangents=tangents, caster=caster)
    four = tk.bake_normal_map(scene.high, scene.low, size=256, samples=2, tangents=tangents, caster=caster)
    assert four.rays > 3.5 * one.rays
    assert np.allclose(np.linalg.norm(2 * four.image - 1, axis=2), 1.0, atol=1e-5)
    e1 = decode_errors(scene, one.image, tangents=tangents, count=50_000)
    e4 = decode_errors(scene, four.image, tangents=tangents, count=50_000)
    # on a smooth field, a box filter one texel wide adds h^2/24 f'' to the h^2/8 f'' of bilinear
    # reconstruction: the supersampled map's error is about 4/3 of the point-sampled one
    assert 1.15 < e4.mean / e1.mean < 1.5, (str(e1), str(e4))


@pytest.mark.parametrize("scale", [1e-6, 1e6])
def test_tiny_and_huge_scenes_give_the_same_map(scale):
    options = dict(high_resolution=(96, 48), low_resolution=(16, 8))
    base = bumped_torus(**options)
    scaled = bumped_torus(**options, scale=scale, offset=(3 * scale, 0.0, -scale))
    a = tk.bake_normal_map(base.high, base.low, size=64, tangents=mikktspace(base.low))
    b = tk.bake_normal_map(scaled.high, scaled.low, size=64, tangents=mikktspace(scaled.low))
    assert np.array_equal(a.mask, b.mask) and np.array_equal(a.padded, b.padded)
    assert np.abs(a.image - b.image).max() < 1e-5
    assert b.front == pytest.approx(a.front * scale, rel=1e-6)
    assert np.allclose(b.distances[a.mask], a.distances[a.mask] * scale, rtol=1e-4, atol=1e-5 * scale, equal_nan=True)


def test_glb_mesh_carries_the_baking_tangents(tmp_path, torus):
    scene, _, tangents = torus
    mesh = corner_mesh(scene.low, tangents)
    # welded again where everything agrees: the torus's charts keep their seams, nothing more
    assert mesh.n_vertices == scene.low.n_vertices and mesh.n_faces == scene.low.n_faces
    tk.save(mesh, tmp_path / "low.glb", normal_map=np.full((4, 4, 3), 0.5, np.float32))
    back = tk.load(tmp_path / "low.glb")
    assert np.allclose(back.corners("tangents"), tangents, atol=1e-6)
    assert np.allclose(back.corners("uvs"), scene.low.corners("uvs"), atol=1e-6)


# ----------------------------------------------------------------------------------------------------
# bad input


def test_low_without_uvs_points_at_unwrap():
    low = plane(2)
    with pytest.raises(tk.MeshError, match=r"has no UVs.*tangentkit unwrap"):
        tk.bake_normal_map(low, low.replace(uvs=None), size=8)


@pytest.mark.parametrize(
    "options, message",
    [
        ({"size": -3}, r"size must be a positive integer or \(height, width\), got -3"),
        ({"size": 2.5}, r"size must be a positive integer or \(height, width\), got 2.5"),
        ({"size": 8, "samples": 0}, "samples must be a positive integer, got 0"),
        ({"size": 8, "padding": -1}, "padding must be an integer >= 0, got -1"),
        ({"size": 8, "front": -1.0}, r"front must be a finite distance >= 0, got -1\.0"),
        ({"size": 8, "rear": "far"}, "rear must be a distance >= 0, got 'far'"),
        ({"size": 8, "space": "world"}, "space must be 'tangent' or 'object', got 'world'"),
        ({"size": 8, "y": "up"}, r"y must be '\+'"),
        ({"size": 8, "caster": "embree"}, "caster must be a tangentkit.RayCaster, got str"),
    ],
)
def test_options_are_validated(options, message):
    low = plane(2)
    with pytest.raises(tk.OptionError, match=message):
        tk.bake_normal_map(low, low, **options)


def test_cage_must_match_the_low_topology():
    low = plane(2)
    with pytest.raises(tk.MeshError, match=r"cage must have the low mesh's topology.*got 16 vertices"):
        tk.bake_normal_map(low, low, size=8, cage=plane(3))


def test_tangents_must_be_per_corner():
    low = plane(2)
    with pytest.raises(tk.MeshError, match=r"tangents must have 24 rows"):
        tk.bake_normal_map(low, low, size=8, tangents=np.tile([1.0, 0, 0, 1], (9, 1)))


def test_overlapping_uvs_warn_and_bake_anyway():
    low = plane(2)
    doubled = tk.Mesh(
        np.vstack([low.positions, low.positions + [0, 0, 0.0]]),
        np.vstack([low.faces, low.faces + low.n_vertices]),
        normals=np.vstack([low.normals] * 2),
        uvs=np.vstack([low.uvs] * 2),
    )
    with pytest.warns(BakeWarning, match="UVs overlap"):
        result = tk.bake_normal_map(low, doubled, size=8, tangents=mikktspace(doubled))
    assert result.mask.all() and result.misses == 0


def test_faces_outside_the_uv_square_warn_with_their_counts():
    # tiling UVs (0 to 2) baked silently into the part of the layout that lies in the map's square.
    # plane(3) with UVs doubled: cells of 2/3; the 4 cells with an index 2 on some axis lie wholly outside
    # (5 cells, 10 faces), the 3 others but cell (0, 0) cross u or v = 1 (6 faces), 2 faces lie inside
    low = plane(3)
    tiled = low.replace(uvs=low.uvs * 2.0)
    with pytest.warns(BakeWarning, match=r"16 of the low mesh's 18 faces lie outside the 0-1 UV square \(10 wholly and 6 partly; its UVs span u 0 to 2, v 0 to 2\)"):
        result = tk.bake_normal_map(plane(8, z=-0.01), tiled, size=16, tangents=mikktspace(tiled))
    assert result.texels == 16 * 16  # the square is still baked
    # UVs a rounding error past the square's edge (less than half a texel: no texel centre there) do not warn
    edge = low.replace(uvs=np.clip(low.uvs, 0, 1) * (1 + 1e-7) - 5e-8)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        tk.bake_normal_map(plane(8, z=-0.01), edge, size=16, tangents=mikktspace(edge))


def test_the_low_meshs_own_tangents_are_the_default_frames():
    # a glTF low's TANGENT is what a renderer reading it decodes with (and check and render's default): the bake
    # computed MikkTSpace's regardless, so a file whose tangents differ baked a map that decoded wrong there
    from shading_meshes import orthonormal_tangents

    scene = bumped_torus(high_resolution=(120, 60), low_resolution=(24, 12))
    low = scene.low.replace(tangents=None)
    stored = orthonormal_tangents(low)  # per corner; every corner of a vertex alike (a per-vertex attribute)
    per_vertex = np.zeros((low.n_vertices, 4))
    per_vertex[low.faces.reshape(-1)] = stored
    own = low.replace(tangents=per_vertex)
    result = tk.bake_normal_map(scene.high, own, size=64)
    assert np.array_equal(result.tangents, own.corners("tangents"))
    assert tk.check_normal_map(scene.high, own, result.image, size=48).passed  # decoded with the same frames
    computed = tk.bake_normal_map(scene.high, own, size=64, tangents=mikktspace(low))
    assert np.array_equal(computed.tangents, mikktspace(low)) and not np.allclose(computed.image, result.image, atol=0.05)
    assert np.array_equal(tk.bake_normal_map(scene.high, low, size=64).tangents, mikktspace(low))  # none stored: MikkTSpace


def test_no_warning_for_a_clean_bake():
    low = plane(4)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        tk.bake_normal_map(plane(8, z=-0.01), low, size=16, tangents=mikktspace(low))


def test_fused_encoding_equals_the_two_step_reference(rng):
    from tangentkit.tangentspace import encode_at, encode_normals, interpolate_frames

    m, k = 50, 5000
    tangents = np.column_stack([rng.normal(size=(3 * m, 3)), np.where(rng.random(3 * m) < 0.5, -1.0, 1.0)])
    corner_normals = rng.normal(size=(3 * m, 3)) * rng.uniform(0.5, 2.0, size=(3 * m, 1))
    corner_normals[:6] = [0.0, 0.0, 3.0]
    tangents[:6, :3] = [0.0, 0.0, 2.0]  # two faces with tangent parallel to the normal: singular frames
    corner_normals[6:9] = 0.0  # a face with zero normals
    triangles = rng.integers(0, m, size=k)
    triangles[:10] = [0, 1, 2] * 3 + [0]
    barycentrics = rng.dirichlet([1.0, 1.0, 1.0], size=k)
    targets = rng.normal(size=(k, 3))
    for y in ("+", "-"):
        expected, expected_singular = encode_normals(targets, interpolate_frames(tangents, corner_normals, triangles, barycentrics), y=y)
        got, singular = encode_at(targets, tangents, corner_normals, triangles, barycentrics, y=y)
        assert expected_singular[:9].all() and np.array_equal(singular, expected_singular)
        assert np.abs(got - expected).max() < 1e-9
    # writable, read-only and int32 / non-contiguous inputs all reach the one compiled signature
    from tangentkit._tangentspace_kernels import encode

    frozen = [a.copy() for a in (targets, tangents, corner_normals)]
    for a in frozen:
        a.flags.writeable = False
    got, _ = encode_at(*frozen, triangles.astype(np.int32), np.asfortranarray(barycentrics))
    assert np.abs(got - encode_at(targets, tangents, corner_normals, triangles, barycentrics)[0]).max() == 0
    # the baker's corner normals, made unit once (zero rows kept): taken as they are, the same encoding
    length = np.linalg.norm(corner_normals, axis=1, keepdims=True)
    unit = np.divide(corner_normals, length, out=np.zeros_like(corner_normals), where=length > 0)
    got, singular = encode_at(targets, tangents, unit, triangles, barycentrics, unit_normals=True)
    expected, expected_singular = encode_normals(targets, interpolate_frames(tangents, corner_normals, triangles, barycentrics))
    assert np.array_equal(singular, expected_singular) and np.abs(got - expected).max() < 1e-9
    assert len(encode.signatures) == 1, encode.signatures


# ----------------------------------------------------------------------------------------------------
# command line


@pytest.fixture(scope="module")
def scene_files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("bake_cli")
    scene = bumped_torus(high_resolution=(96, 48), low_resolution=(16, 8))
    tk.save(scene.high, folder / "high.ply")
    tk.save(scene.low, folder / "low.obj")
    tk.save(scene.low.replace(uvs=None), folder / "bare.obj")
    tk.save(scene.high.replace(positions=scene.high.positions + [0.0, 0.0, 50.0]), folder / "far.ply")
    return folder


def cli(*argv):
    from tangentkit.cli.main import main

    return main([str(a) for a in argv])


def png_bit_depth(path):
    return path.read_bytes()[24]  # IHDR: 8-byte signature, length, type, width, height, then bit depth


def test_cli_bake_writes_map_glb_and_miss_map(scene_files, tmp_path, capsys):
    out, glb, miss = tmp_path / "map.png", tmp_path / "low.glb", tmp_path / "miss.png"
    code = cli("bake", scene_files / "high.ply", scene_files / "low.obj", "-o", out, "--size", 64, "--glb", glb, "--miss-map", miss)
    assert code == 0
    line = capsys.readouterr().out.strip()
    assert "64x64" in line and "texels" in line and "missed" in line and line.count("\n") == 0
    assert png_bit_depth(out) == 16 and png_bit_depth(miss) == 8
    image = tk.read_image(out)
    assert image.shape == (64, 64, 3)
    back = tk.load(glb)
    assert back.tangents is not None and back.n_faces == 2 * 16 * 8


def _glb_document_and_images(path, folder):
    """The GLB's JSON and each of its embedded images, decoded (written out as PNG files to read them)."""
    import json
    import struct

    data = path.read_bytes()
    json_length = struct.unpack_from("<I", data, 12)[0]
    document = json.loads(data[20 : 20 + json_length])
    binary = data[20 + json_length + 8 :]
    images = []
    for i, image in enumerate(document["images"]):
        view = document["bufferViews"][image["bufferView"]]
        start = view.get("byteOffset", 0)
        png = folder / f"embedded_{i}.png"
        png.write_bytes(binary[start : start + view["byteLength"]])
        images.append(tk.read_image(png))
    return document, images


def test_cli_bake_glb_carries_ao_as_occlusion_texture(scene_files, tmp_path):
    out, glb = tmp_path / "map.png", tmp_path / "low.glb"
    assert cli("bake", scene_files / "high.ply", scene_files / "low.obj", "-o", out, "--size", 32, "--maps", "normal,ao", "--rays", 8, "--glb", glb) == 0
    normal, ao = tk.read_image(out), tk.read_image(tmp_path / "map_ao.png")  # 16-bit files
    document, images = _glb_document_and_images(glb, tmp_path)
    (material,) = document["materials"]
    image_of = lambda texture: images[document["textures"][texture["index"]]["source"]]  # noqa: E731
    occlusion, normal_texture = image_of(material["occlusionTexture"]), image_of(material["normalTexture"])
    assert material["occlusionTexture"]["index"] != material["normalTexture"]["index"]
    # glTF reads occlusion from R; the embedded PNG is 8-bit, the map file 16-bit
    assert ao.shape == (32, 32, 1) and occlusion.shape[:2] == (32, 32)
    assert ao.min() < 0.9  # the bumps occlude: not a constant image
    assert np.abs(occlusion[..., 0] - ao[..., 0]).max() <= 0.5 / 255 + 0.5 / 65535 + 1e-6
    assert np.abs(normal_texture - normal).max() <= 0.5 / 255 + 0.5 / 65535 + 1e-6


def test_cli_bake_several_maps_by_suffix_and_by_pattern(scene_files, tmp_path, capsys):
    import json

    out = tmp_path / "low.png"
    code = cli("bake", scene_files / "high.ply", scene_files / "low.obj", "-o", out, "--size", 32, "--maps", "normal,ao,height", "--rays", 8)
    assert code == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["low.png", "low_ao.png", "low_height.json", "low_height.png"]
    line = capsys.readouterr().out
    scale = json.loads((tmp_path / "low_height.json").read_text())
    assert scale["map"] == "height" and scale["image"] == "low_height.png" and f"height H {scale['scale']['H']:.4g}" in line
    assert tk.read_image(tmp_path / "low_ao.png").shape == (32, 32, 1)
    # the height file holds (height / H + 1) / 2: read back, it is the EXR's height to 16-bit rounding
    exr = tmp_path / "exr"
    exr.mkdir()
    assert cli("bake", scene_files / "high.ply", scene_files / "low.obj", "-o", exr / "{map}.exr", "--size", 32, "--maps", "height,normal") == 0
    assert sorted(p.name for p in exr.iterdir()) == ["height.exr", "normal.exr"]
    height = tk.read_image(exr / "height.exr")
    stored = tk.read_image(tmp_path / "low_height.png")
    np.testing.assert_allclose((2 * stored - 1) * scale["scale"]["H"], height, atol=scale["scale"]["H"] / 65535 + 1e-7)


def test_cli_bake_exr_and_8_bit(scene_files, tmp_path):
    assert cli("bake", scene_files / "high.ply", scene_files / "low.obj", "-o", tmp_path / "map.exr", "--size", 32) == 0
    assert cli("bake", scene_files / "high.ply", scene_files / "low.obj", "-o", tmp_path / "map.png", "--size", 32, "--bits", 8) == 0
    assert png_bit_depth(tmp_path / "map.png") == 8
    exr, png = tk.read_image(tmp_path / "map.exr"), tk.read_image(tmp_path / "map.png")
    assert np.abs(exr - png).max() <= 0.5 / 255 + 1e-6


@pytest.mark.parametrize(
    "arguments, message",
    [
        (("bare.obj",), r"has no UVs; unwrap it first \(tangentkit unwrap"),
        (("far.ply", "low.obj"), r"100\.0% of the .* texels missed far\.ply: do the meshes overlap in space\?"),
        (("missing.ply", "low.obj"), r"argument high: .*missing\.ply: no such file"),
        (("low.obj", "low.obj", "--size", "0"), r"argument --size: must be an integer from 1 to 16384, got '0'"),
        (("low.obj", "low.obj", "--size", "abc"), r"argument --size: must be an integer from 1 to 16384, got 'abc'"),
        (("low.obj", "low.obj", "--space", "object", "--glb", "x.glb"), r"--glb needs a tangent-space map"),
        (("low.obj", "low.obj", "--maps", "normal,shiny"), r"argument --maps: unknown map 'shiny'; known maps: normal, height, position, ao"),
        (("low.obj", "low.obj", "--maps", "ao", "--glb", "x.glb"), r"--glb needs the normal map among --maps, got ao"),
        (("low.obj", "low.obj", "--maps", "normal,ao", "--miss-map", "map_ao.png"), r"the ao map and --miss-map would both write .*map_ao\.png"),
    ],
)
def test_cli_bake_bad_input_exits_2_without_output(scene_files, tmp_path, capsys, arguments, message):
    import re

    if arguments == ("bare.obj",):
        arguments = ("high.ply", "bare.obj")
    files = [scene_files / a if a.endswith((".obj", ".ply")) else a for a in arguments]
    if "--size" not in arguments:
        files += ["--size", "16"]
    files = [tmp_path / a if isinstance(a, str) and a.endswith(".png") else a for a in files]
    with pytest.raises(SystemExit) if message.startswith("argument ") else _no_raise() as caught:
        code = cli("bake", *files, "-o", tmp_path / "map.png")
    code = caught.value.code if caught is not None and hasattr(caught, "value") else code
    assert code == 2
    error = capsys.readouterr().err.strip()
    assert error.count("\n") == 0 and re.search(message, error), error
    assert list(tmp_path.iterdir()) == []


class _no_raise:
    def __enter__(self):
        return None

    def __exit__(self, *exc):
        return False


def test_cli_demo_writes_map_glb_and_picture(demo_run):
    assert demo_run.argv[0] == "demo" and demo_run.code == 0
    assert sorted(p.name for p in demo_run.folder.iterdir()) == ["normal_map.png", "preview.png", "torus.glb"]
    assert "decoded error" in demo_run.stdout


def test_smooth_ray_directions_average_hard_edges():
    from tangentkit.bake import ray_directions

    # a cube with hard edges: 24 vertices (4 per face), each with its face's normal
    positions, normals, faces = [], [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            normal = np.zeros(3)
            normal[axis] = sign
            u, v = np.eye(3)[(axis + 1) % 3], np.eye(3)[(axis + 2) % 3]
            base = len(positions)
            for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                positions.append(normal + a * u + b * v)
                normals.append(normal)
            faces += [[base, base + 1, base + 2], [base, base + 2, base + 3]]
    cube = tk.Mesh(positions, faces, normals=normals)
    directions = ray_directions(cube, cube.normals)
    # every corner's rays point along the corner's diagonal, whichever face the vertex belongs to
    assert np.allclose(directions, cube.positions / np.sqrt(3.0))
    # a vertex duplicated with the same normal (a UV seam) does not pull the average towards its face
    seam = tk.Mesh(np.vstack([cube.positions, cube.positions[:1]]), np.vstack([cube.faces, [[24, 1, 2]]]), normals=np.vstack([cube.normals, cube.normals[:1]]))
    assert np.allclose(ray_directions(seam, seam.normals)[[0, 24]], cube.positions[0] / np.sqrt(3.0))


def test_cli_bake_warns_about_overlapping_uvs_and_bakes(tmp_path, capsys):
    low = plane(2)
    doubled = tk.Mesh(
        np.vstack([low.positions, low.positions]),
        np.vstack([low.faces, low.faces + low.n_vertices]),
        normals=np.vstack([low.normals] * 2),
        uvs=np.vstack([low.uvs] * 2),
    )
    tk.save(doubled, tmp_path / "doubled.obj")
    tk.save(plane(4, z=-0.01), tmp_path / "high.obj")
    assert cli("bake", tmp_path / "high.obj", tmp_path / "doubled.obj", "-o", tmp_path / "map.png", "--size", 8) == 0
    captured = capsys.readouterr()
    assert "warning: the low mesh's UVs overlap" in captured.err and "8x8" in captured.out
    assert (tmp_path / "map.png").is_file()


# ----------------------------------------------------------------------------------------------------
# degenerate normals, kernels


def test_zero_length_high_normals_use_the_face_normal_counted_once():
    low = plane(4)
    high = plane(8, z=-0.05)
    normals = np.array(high.normals)
    normals[:] = 0.0  # every high normal zero: each hit takes its face's geometric normal, +z
    high = high.replace(normals=normals)
    with pytest.warns(tk.DegenerateGeometryWarning, match=r"zero-length or cancelling normal") as caught:
        result = tk.bake_normal_map(high, low, size=16, tangents=mikktspace(low), padding=0)
    assert len(caught) == 1
    assert result.misses == 0
    assert result.fallbacks >= result.texels
    np.testing.assert_allclose(result.image[result.mask], np.broadcast_to([0.5, 0.5, 1.0], (result.texels, 3)), atol=1e-6)


def test_zero_length_low_normals_cast_along_the_face_normal():
    low = plane(4)
    normals = np.array(low.normals)
    normals[:] = 0.0  # no ray direction anywhere: the rays follow the low faces' normals (+z)
    low = low.replace(normals=normals)
    high = plane(8, z=-0.05, normal=tilted)
    tangents = np.tile([1.0, 0.0, 0.0, 1.0], (3 * low.n_faces, 1))
    with pytest.warns(tk.DegenerateGeometryWarning, match=r"samples were degenerate"):
        result = tk.bake_normal_map(high, low, size=16, tangents=tangents, padding=0, front=0.1, rear=0.1, space="object")
    assert result.misses == 0
    # straight down along -z: the hit's x equals the texel's u, and the map holds the tilted high normal there
    u, _ = texel_centres(16)
    expected = expected_tilted(u, cells=8)
    np.testing.assert_allclose(2 * result.image - 1, expected, atol=2e-6)


def test_every_baker_kernel_has_one_signature(torus):
    import tangentkit.bake._kernels as kernels

    scene, caster, _ = torus
    tk.bake_normal_map(scene.high, scene.low, size=32, samples=2, caster=caster)
    tk.bake_normal_map(scene.high, scene.low, size=32, space="object", cage=scene.low, caster=caster)
    tk.bake_normal_map(plane(4), plane(4), size=8, padding=0)
    every_map = tuple(tk.bake.MAPS)
    coloured = scene.high.replace(colors=np.full((scene.high.n_vertices, 3), 0.5))  # the color map needs colours
    tk.bake(coloured, scene.low, maps=every_map, size=16, rays=4, caster=caster)
    tk.bake(coloured, scene.low, maps=every_map, size=16, rays=4, space="object", cage=scene.low, caster=caster, padding=0)
    tk.procedural_bump(scene.low, size=16)
    dispatchers = [getattr(kernels, name) for name in dir(kernels) if hasattr(getattr(kernels, name), "signatures")]
    assert len(dispatchers) >= 10
    for dispatcher in dispatchers:
        assert len(dispatcher.signatures) <= 1, (dispatcher.__name__, dispatcher.signatures)


def test_the_bake_package_is_callable_as_the_bake_function():
    import tangentkit.bake

    low = plane(2)
    result = tangentkit.bake(low, low, maps=("normal",), size=8)
    np.testing.assert_allclose(result.maps["normal"][result.mask], np.broadcast_to([0.5, 0.5, 1.0], (result.texels, 3)), atol=1e-6)


def test_check_uses_the_face_normal_for_zero_high_normals_and_warns_once():
    low = plane(4)
    high = plane(8, z=-0.05)
    high = high.replace(normals=np.zeros_like(high.normals))  # every high normal zero: the faces' +z
    image = np.full((16, 16, 3), [0.5, 0.5, 1.0], np.float32)
    with pytest.warns(tk.DegenerateGeometryWarning, match="zero-length or cancelling normal") as caught:
        result = tk.check_normal_map(high, low, image, views=1, size=32, tangents=mikktspace(low))
    assert len([w for w in caught if issubclass(w.category, tk.DegenerateGeometryWarning)]) == 1
    assert result.texel_hits == 1.0 and result.texel_mean_angle < 1e-4
