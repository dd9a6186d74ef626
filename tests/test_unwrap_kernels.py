"""unwrap's fast preset by size, and the kernels that replaced numpy passes: each checked against a plain reference."""

from __future__ import annotations

import numpy as np
import pytest
from test_unwrap import chart_coverage, icosphere, messy, shared_texels

from tangentkit import unwrap, unwrapping
from tangentkit import _chart_kernels, _charts, _pack, _pack_kernels


@pytest.fixture(scope="module")
def messy_mesh():
    return messy()


# ----------------------------------------------------------------------------------------------------
# the fast preset's tiers


def test_fast_tiers_are_ordered_by_size_and_the_last_covers_any():
    bounds = [most for most, _ in unwrapping.PRESETS["fast"]]
    assert bounds[-1] is None and bounds[:-1] == sorted(bounds[:-1])
    for most, settings in unwrapping.PRESETS["fast"][:-1]:
        assert unwrapping._tier("fast", most) is settings
        assert unwrapping._tier("fast", most + 1) is not settings


@pytest.mark.parametrize("index", range(len(unwrapping.PRESETS["fast"])))
def test_every_fast_tier_keeps_the_padding_and_the_attributes(messy_mesh, monkeypatch, index):
    # each tier forced on a small mesh: the guarantees of issue 3 hold whichever of them runs
    tier = unwrapping.PRESETS["fast"][index][1]
    monkeypatch.setitem(unwrapping.PRESETS, "fast", ((None, tier),))
    result = unwrap(messy_mesh, resolution=512, padding=3, preset="fast")
    out = result.mesh
    assert out.uvs.min() >= 0.0 and out.uvs.max() <= 1.0
    masks = chart_coverage(out, result.face_charts, 512)
    assert len(masks) == result.charts and shared_texels(masks, 3) == 0
    np.testing.assert_array_equal(out.positions[out.faces], messy_mesh.positions[messy_mesh.faces])
    np.testing.assert_array_equal(out.normals[out.faces], messy_mesh.normals[messy_mesh.faces])
    # tangentkit's charts are never mirrored, relaxed or not
    t = out.uvs[out.faces[result.face_charts >= 0]]
    d1, d2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    assert (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0] > 0).all()
    assert result.utilization > 0.1


# ----------------------------------------------------------------------------------------------------
# chart kernels against numpy references


def reference_adjacency(welded_faces):
    """The face across each edge by brute force: exactly two half-edges on the edge, wound oppositely."""
    halves = {}
    for f, face in enumerate(welded_faces.tolist()):
        for k in range(3):
            a, b = face[k], face[(k + 1) % 3]
            halves.setdefault((min(a, b), max(a, b)), []).append((f, k, a, b))
    out = np.full(welded_faces.shape, -1)
    for group in halves.values():
        if len(group) == 2:
            (f, k, a, b), (g, j, c, d) = group
            if a == d and b == c:
                out[f, k], out[g, j] = g, f
    return out


def test_face_adjacency_matches_the_brute_force_on_awkward_meshes():
    positions, faces = icosphere(2)
    rng = np.random.default_rng(3)
    # a fan of 50 faces around one vertex (buckets past the insertion sort), a third face on one edge
    # (non-manifold), a face wound the same way as its neighbour, and a face on repeated ids
    fan = np.stack([np.full(50, 0), 1000 + np.arange(50), 1000 + (np.arange(50) + 1) % 50], axis=1)
    extra = np.array([faces[0][[0, 1]].tolist() + [2000], faces[5].tolist(), [7, 7, 8]])
    welded = np.concatenate([faces, fan, extra])[rng.permutation(len(faces) + 53)]
    got = _chart_kernels.face_adjacency(np.ascontiguousarray(welded), int(welded.max()) + 1)
    np.testing.assert_array_equal(got, reference_adjacency(welded))
    np.testing.assert_array_equal(_charts._adjacency(welded), got)


def test_weld_ids_number_equal_rows_in_lexicographic_order():
    rng = np.random.default_rng(4)
    rows = rng.integers(-2, 3, (500, 3)).astype(np.float64)
    rows[rng.random(500) < 0.2, 1] = -0.0  # -0.0 and 0.0 are one position
    _, expected = np.unique(rows, axis=0, return_inverse=True)
    np.testing.assert_array_equal(_chart_kernels.weld_ids(rows), expected.reshape(-1))
    np.testing.assert_array_equal(_charts._weld(rows), expected.reshape(-1))
    assert _charts._weld(np.zeros((0, 3))).shape == (0,)


def test_compact_labels_are_numpy_uniques_inverse():
    labels = np.random.default_rng(6).choice([3, 9, 10, 42, 0], 300)
    values, inverse = np.unique(labels, return_inverse=True)
    chart, count = _charts._compact(labels)
    np.testing.assert_array_equal(chart, inverse.reshape(-1))
    assert count == len(values)


def test_bounds_median_and_unique_are_numpys():
    rng = np.random.default_rng(7)
    points = rng.normal(size=(200, 3))
    low, high = _chart_kernels.bounds(points)
    np.testing.assert_array_equal(low, points.min(axis=0))
    np.testing.assert_array_equal(high, points.max(axis=0))
    for n in (1, 2, 7, 10):
        values = rng.normal(size=n)
        assert unwrapping._median(values) == float(np.median(values))
    values = rng.integers(0, 50, (40, 3))
    used, inverse = _chart_kernels.unique_inverse(values, 60)
    expected, expected_inverse = np.unique(values, return_inverse=True)
    np.testing.assert_array_equal(used, expected)
    np.testing.assert_array_equal(inverse, expected_inverse.reshape(-1))


def test_seam_sum_from_indexed_uvs_is_the_per_corner_sum():
    # a sphere on which a third of the faces get UVs of their own
    positions, faces = icosphere(2)
    rng = np.random.default_rng(8)
    corner_uvs = positions[faces][:, :, :2].copy()
    cut = rng.random(len(faces)) < 0.3
    corner_uvs[cut] += 0.5  # these faces' corners have other UVs than their neighbours'
    weld = _charts._weld(positions)
    points = np.empty_like(positions)
    points[weld] = positions  # the kernel takes one point per welded id
    flat = corner_uvs.reshape(-1, 2)
    by_corner = _chart_kernels.seam_sum(points, weld[faces], flat, np.arange(3 * len(faces)).reshape(-1, 3))
    # the same corners as a shared UV table: every distinct corner UV once
    table, index = np.unique(flat, axis=0, return_inverse=True)
    by_index = _chart_kernels.seam_sum(points, weld[faces], table, index.reshape(-1, 3))
    assert by_index == by_corner
    # the reference: edges of two faces that disagree about either end's UV
    lengths = 0.0
    adjacency = reference_adjacency(weld[faces])
    for f in range(len(faces)):
        for k in range(3):
            g = adjacency[f, k]
            if g > f:
                a, b = faces[f, k], faces[f, (k + 1) % 3]
                mine = {a: corner_uvs[f, k], b: corner_uvs[f, (k + 1) % 3]}
                theirs = {v: corner_uvs[g, list(faces[g]).index(v)] for v in (a, b)}
                if any((mine[v] != theirs[v]).any() for v in (a, b)):
                    lengths += np.linalg.norm(positions[a] - positions[b])
    assert by_corner == pytest.approx(lengths, rel=1e-12)


# ----------------------------------------------------------------------------------------------------
# packer kernels and the search's shortcuts


def charts_of(mesh):
    _, _, unit = unwrapping._unit_positions(mesh.positions, mesh.faces)
    layout = _charts.chart_mesh(unit, mesh.faces, cone_degrees=60.0, conformal=False)
    return layout, _pack._Charts(layout.uvs, layout.faces, layout.face_charts, layout.charts, True, layout.outline)


def test_outline_rim_sorts_each_charts_outline_vertices_by_u_then_v(messy_mesh):
    layout, charts = charts_of(messy_mesh)
    signed = _pack_kernels.signed_areas(np.ascontiguousarray(layout.uvs), layout.faces)
    _, _, vertex_chart, order, bounds = _pack_kernels.outline_rim(layout.uvs, layout.faces, layout.face_charts, layout.charts,
                                                                 layout.outline, signed, 1e-12 * np.abs(signed).sum())
    flat = ~(signed > 1e-12 * np.abs(signed).sum())
    expected = np.unique(layout.faces[layout.outline | flat[:, None]])
    expected = expected[np.lexsort((layout.uvs[expected, 1], layout.uvs[expected, 0], vertex_chart[expected]))]
    np.testing.assert_array_equal(layout.uvs[order], layout.uvs[expected])  # equal points may come in either order
    np.testing.assert_array_equal(bounds, np.searchsorted(vertex_chart[expected], np.arange(layout.charts + 1)))
    # each chart's box holds all of its (turned) vertices, and is reached by them
    for c in range(layout.charts):
        mine = charts.uvs[charts.vertex_chart == c]
        np.testing.assert_array_equal(mine.min(axis=0), charts.low[c])
        np.testing.assert_array_equal(mine.max(axis=0), charts.high[c])


def test_a_pack_stopped_at_the_first_chart_that_overflows_fails_exactly_when_the_whole_pack_does(messy_mesh):
    layout, charts = charts_of(messy_mesh)
    fit = np.sqrt(0.6 * 256 * 256 / charts.area)
    seen = set()
    for scale in np.linspace(0.6, 1.6, 21):
        for order in (0, 1, 2, 3):
            whole, placed = charts.pack(fit * scale, 256, 2, order, 1, False, True)
            early, early_placed = charts.pack(fit * scale, 256, 2, order, 1, False, False)
            assert (whole <= 1.0) == (early <= 1.0)
            seen.add(whole <= 1.0)
            if whole <= 1.0:
                np.testing.assert_array_equal(placed[4], early_placed[4])
            else:
                assert early > 1.0
    assert seen == {True, False}  # the densities tried both fit and overflow


# ----------------------------------------------------------------------------------------------------
# flat patches split between charts


def box_and_cylinder(triangles):
    """benchmarks/unwrap.py's part with sharp features: a box of grid sides and a capped cylinder beside it."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    import unwrap as bench

    return bench.sharp(triangles)


def odd_cylinder_seams(positions, faces, face_charts):
    """Seam edges on the cylinder's side (x > 1.5) that are neither vertical nor along a ring."""
    adjacency = _charts._adjacency(_charts._weld(positions)[faces])
    odd = 0
    for f in range(len(faces)):
        for k in range(3):
            g = adjacency[f, k]
            if g > f and face_charts[g] != face_charts[f]:
                a, b = positions[faces[f, k]], positions[faces[f, (k + 1) % 3]]
                d = np.abs(a - b)
                odd += bool(a[0] > 1.5 and d[2] > 1e-9 and (d[0] > 1e-9 or d[1] > 1e-9))
    return odd


@pytest.mark.parametrize("triangles", [1000, 10000, 30000])
@pytest.mark.parametrize("preset", ["balanced", "fast"])
def test_cuts_along_a_cylinder_run_straight_up_its_side(preset, triangles):
    # the cylinder's side is a ring of flat columns: a cut between two of its charts follows a column's
    # edge from cap to cap, never steps across a quad's diagonal to the next column
    from tangentkit import Mesh

    positions, faces = box_and_cylinder(triangles)
    result = unwrap(Mesh(positions, faces), resolution=512, padding=2, preset=preset)
    assert odd_cylinder_seams(positions, faces, result.face_charts) == 0
    assert result.charts == 12  # the box's six sides, the side of the cylinder in four, its two caps


def test_a_flat_patch_split_between_charts_goes_whole_to_the_larger_side():
    # four quads in a column (one plane) and one tilted quad beside them; the column's top quad in chart 1
    positions = np.array([[x, 0.0, z] for z in range(5) for x in (0.0, 1.0)] + [[2.0, 1.0, 0.0], [2.0, 1.0, 4.0]])
    quads = [(2 * z, 2 * z + 1, 2 * z + 3, 2 * z + 2) for z in range(4)]
    faces = np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))] + [(1, 10, 11), (1, 11, 9)])
    normals, areas, _ = _chart_kernels.face_frames(positions.astype(np.float64), faces)
    adjacency = _charts._adjacency(faces)
    chart = np.array([0] * 6 + [1, 1] + [1, 1])
    axes = np.array([[0.0, -1.0, 0.0], normals[8] / np.linalg.norm(normals[8])])
    # the tilted quad (45 degrees) is not flat with the column and keeps its chart
    moved = _chart_kernels.unify_flat_patches(positions.astype(np.float64), faces, normals, areas, adjacency, chart, axes, np.cos(np.radians(60.0)), 1.0 - 1e-8, 4)
    assert moved == 2
    np.testing.assert_array_equal(chart, [0] * 8 + [1, 1])
    # a receiving chart whose cone does not take the patch leaves it split
    chart = np.array([0] * 6 + [1, 1] + [1, 1])
    narrow = _chart_kernels.unify_flat_patches(positions.astype(np.float64), faces, normals, areas, adjacency, chart, np.array([[0.0, 0.0, 1.0], axes[1]]),
                                               np.cos(np.radians(60.0)), 1.0 - 1e-8, 4)
    assert narrow == 0
    np.testing.assert_array_equal(chart, [0] * 6 + [1, 1] + [1, 1])
