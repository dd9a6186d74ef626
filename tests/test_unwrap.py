"""tangentkit.unwrap: a valid atlas (rasterized check), attributes kept, vertex map, bad input, the CLI."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import tangentkit
from tangentkit import DegenerateGeometryWarning, Mesh, MeshError, OptionError, unwrap

SRC = Path(__file__).resolve().parents[1] / "src"


# ----------------------------------------------------------------------------------------------------
# meshes


def icosphere(subdivisions: int) -> tuple[np.ndarray, np.ndarray]:
    """Unit icosphere, counter-clockwise seen from outside, 20 * 4**subdivisions faces."""
    t = (1 + 5**0.5) / 2
    positions = np.array(
        [[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t], [0, -1, -t], [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]],
        dtype=float,
    )
    faces = np.array(
        [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8],
         [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]]
    )
    positions /= np.linalg.norm(positions, axis=1, keepdims=True)
    for _ in range(subdivisions):
        edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
        unique, inverse = np.unique(edges, axis=0, return_inverse=True)
        middle = positions[unique[:, 0]] + positions[unique[:, 1]]
        middle /= np.linalg.norm(middle, axis=1, keepdims=True)
        m = len(faces)
        a, b, c = (inverse.reshape(-1)[k * m:(k + 1) * m] + len(positions) for k in range(3))
        faces = np.concatenate([np.stack([faces[:, 0], a, c], 1), np.stack([faces[:, 1], b, a], 1), np.stack([faces[:, 2], c, b], 1), np.stack([a, b, c], 1)])
        positions = np.concatenate([positions, middle])
    return positions, faces


def blob(subdivisions: int = 3) -> Mesh:
    """A smooth organic blob: an icosphere with low-frequency bumps (fixed), with smooth normals."""
    positions, faces = icosphere(subdivisions)
    x, y, z = positions.T
    radius = 1 + 0.2 * np.sin(3 * x + 1) * np.cos(2 * y) + 0.1 * np.sin(5 * z + 2 * x)
    mesh = Mesh(positions * radius[:, None] * [1.3, 1.0, 0.8], faces)
    return mesh.replace(normals=mesh.vertex_normals())


def grid(n: int, *, hole: bool = False, offset=(0.0, 0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """An n x n quad grid on the unit square (z = 0), optionally without its middle quads (a hole)."""
    u, v = np.meshgrid(np.linspace(0, 1, n + 1), np.linspace(0, 1, n + 1), indexing="ij")
    positions = np.stack([u.ravel(), v.ravel(), np.zeros(u.size)], 1) + offset
    index = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    quads = []
    for i in range(n):
        for j in range(n):
            if hole and n // 3 <= i < n - n // 3 and n // 3 <= j < n - n // 3:
                continue
            a, b, c, d = index[i, j], index[i + 1, j], index[i + 1, j + 1], index[i, j + 1]
            quads += [[a, b, c], [a, c, d]]
    return positions, np.array(quads)


def messy() -> Mesh:
    """Several components: a closed blob, a grid with a hole, and a non-manifold fin (3 faces on one edge)."""
    parts = []
    sphere = blob(3)
    parts.append((sphere.positions, sphere.faces))
    parts.append(grid(9, hole=True, offset=(3.0, 0.0, 0.0)))
    fin = np.array([[0, 0, 3], [0, 0, 4], [1, 0, 3.5], [0.5, 1, 3.5], [0.5, -1, 3.5]], dtype=float)
    parts.append((fin, np.array([[0, 1, 2], [0, 1, 3], [1, 0, 4]])))
    positions, faces, offset = [], [], 0
    for p, f in parts:
        positions.append(p)
        faces.append(f + offset)
        offset += len(p)
    mesh = Mesh(np.concatenate(positions), np.concatenate(faces))
    return mesh.replace(normals=mesh.vertex_normals())


@pytest.fixture(scope="module")
def blob_mesh() -> Mesh:
    return blob(3)


@pytest.fixture(scope="module")
def messy_mesh() -> Mesh:
    return messy()


# ----------------------------------------------------------------------------------------------------
# an exact rasterizer for the atlas check


def touched_texels(triangle: np.ndarray, resolution: int) -> tuple[np.ndarray, np.ndarray]:
    """Rows and columns of the texels whose open square meets the open UV triangle (3, 2).

    Texel (row j, column i) is the square u in [i, i + 1] / r, v in [1 - (j + 1) / r, 1 - j / r].
    Exact separating-axis test: the box axes and the three edge normals.
    """
    x = triangle[:, 0] * resolution
    y = (1.0 - triangle[:, 1]) * resolution
    area2 = (x[1] - x[0]) * (y[2] - y[0]) - (y[1] - y[0]) * (x[2] - x[0])
    if area2 == 0:
        return np.empty(0, int), np.empty(0, int)
    columns = np.arange(max(int(np.floor(x.min())), 0), min(int(np.ceil(x.max())), resolution))
    rows = np.arange(max(int(np.floor(y.min())), 0), min(int(np.ceil(y.max())), resolution))
    columns, rows = (a.ravel() for a in np.meshgrid(columns, rows))
    keep = (columns < x.max()) & (columns + 1 > x.min()) & (rows < y.max()) & (rows + 1 > y.min())
    for k in range(3):
        a = np.array([x[k], y[k]])
        b = np.array([x[(k + 1) % 3], y[(k + 1) % 3]])
        c = np.array([x[(k + 2) % 3], y[(k + 2) % 3]])
        normal = np.array([b[1] - a[1], a[0] - b[0]])
        if normal @ (c - a) > 0:
            normal = -normal  # outward: the triangle is normal . p <= normal . a
        lowest = np.minimum(normal[0] * columns, normal[0] * (columns + 1)) + np.minimum(normal[1] * rows, normal[1] * (rows + 1))
        keep &= lowest < normal @ a
    return rows[keep], columns[keep]


def chart_coverage(mesh: Mesh, face_charts: np.ndarray, resolution: int) -> dict[int, np.ndarray]:
    """Per chart, the (resolution, resolution) mask of the texels its triangles touch."""
    masks: dict[int, np.ndarray] = {}
    for face, chart in zip(mesh.faces, face_charts):
        if chart < 0:
            continue
        rows, columns = touched_texels(mesh.uvs[face], resolution)
        mask = masks.setdefault(int(chart), np.zeros((resolution, resolution), dtype=bool))
        mask[rows, columns] = True
    return masks


def dilate(mask: np.ndarray, radius: int) -> np.ndarray:
    """Grow a mask by ``radius`` texels in the 8 directions (a (2r+1)^2 square)."""
    out = mask
    for axis in (0, 1):
        grown = out.copy()
        for shift in range(1, radius + 1):
            grown |= np.roll(out, shift, axis) & (np.arange(out.shape[axis]) >= shift).reshape((-1, 1) if axis == 0 else (1, -1))
            grown |= np.roll(out, -shift, axis) & (np.arange(out.shape[axis]) < out.shape[axis] - shift).reshape((-1, 1) if axis == 0 else (1, -1))
        out = grown
    return out


def shared_texels(masks: dict[int, np.ndarray], padding: int) -> int:
    """Number of texels that two charts' coverages, each grown by ``padding``, both contain."""
    count = sum(dilate(mask, padding).astype(np.int32) for mask in masks.values())
    return int((count > 1).sum())


def test_unwrap_stays_the_function_after_its_module_and_command_load():
    import tangentkit.cli.main
    import tangentkit.unwrapping

    tangentkit.cli.main.build_parser()
    assert tangentkit.unwrap is tangentkit.unwrapping.unwrap
    assert tangentkit.UnwrapResult is tangentkit.unwrapping.UnwrapResult


def test_rasterizer_helpers_on_hand_worked_cases():
    # a triangle covering the lower-left half of texel (row 3, column 0) of a 4-texel atlas, exactly
    rows, columns = touched_texels(np.array([[0.0, 0.0], [0.25, 0.0], [0.0, 0.25]]), 4)
    assert sorted(zip(rows.tolist(), columns.tolist())) == [(3, 0)]
    # its hypotenuse only touches the corner of texel (2, 1): a shared point is not an overlap
    rows, columns = touched_texels(np.array([[0.0, 0.0], [0.5, 0.0], [0.0, 0.5]]), 4)
    assert sorted(zip(rows.tolist(), columns.tolist())) == [(2, 0), (3, 0), (3, 1)]
    mask = np.zeros((7, 7), dtype=bool)
    mask[3, 3] = True
    assert dilate(mask, 2).sum() == 25 and dilate(mask, 2)[1:6, 1:6].all()
    left, right = np.zeros((1, 9), dtype=bool), np.zeros((1, 9), dtype=bool)
    left[0, 0], right[0, 5] = True, True  # 4 empty texels between them
    assert shared_texels({0: left, 1: right}, 2) == 0
    assert shared_texels({0: left, 1: right}, 3) == 2


# ----------------------------------------------------------------------------------------------------
# the atlas


@pytest.mark.parametrize("preset", ["balanced", "quality", "fast"])
# 256 and 128 pack on texels; 1024, 1030 and 600 on cells of 4, 4 and 2 texels (1030 leaves 2 texels
# unused), with cell padding ceil(padding / cell)
@pytest.mark.parametrize(("resolution", "padding"), [(256, 2), (128, 4), (1024, 4), (1030, 1), (600, 3)])
def test_no_texel_is_touched_by_two_charts(messy_mesh, preset, resolution, padding):
    result = unwrap(messy_mesh, resolution=resolution, padding=padding, preset=preset)
    assert result.mesh.uvs.min() >= 0.0 and result.mesh.uvs.max() <= 1.0
    masks = chart_coverage(result.mesh, result.face_charts, resolution)
    assert len(masks) == result.charts
    assert shared_texels(masks, padding) == 0
    # and the fit did not shrink the charts to nothing to get there
    assert result.utilization > 0.1


@pytest.mark.parametrize(("resolution", "padding"), [(1024, 4), (1030, 3)])
@pytest.mark.parametrize("factor", [2, 1])
def test_refined_pack_on_finer_cells_keeps_the_padding(messy_mesh, monkeypatch, resolution, padding, factor):
    # the large-mesh tier's refinement (2- and 1-texel cells after the 4-texel search), forced on a small mesh
    from tangentkit import unwrapping

    tier = {"chart": {}, "fill": 0.72, "search": 2, "refine": ((factor, (1.0, 1.02)),)}
    monkeypatch.setitem(unwrapping.PRESETS, "balanced", ((None, tier),))
    result = unwrap(messy_mesh, resolution=resolution, padding=padding)
    assert result.mesh.uvs.min() >= 0.0 and result.mesh.uvs.max() <= 1.0
    masks = chart_coverage(result.mesh, result.face_charts, resolution)
    assert len(masks) == result.charts and shared_texels(masks, padding) == 0
    assert result.utilization > 0.1


def test_uvs_are_finite_and_inside_the_unit_square(messy_mesh):
    uvs = unwrap(messy_mesh, resolution=256, padding=2).mesh.uvs
    assert np.isfinite(uvs).all()
    assert uvs.min() >= 0.0 and uvs.max() <= 1.0


def test_faces_keep_order_positions_and_normals(messy_mesh):
    result = unwrap(messy_mesh, resolution=256, padding=2)
    out = result.mesh
    assert out.n_faces == messy_mesh.n_faces
    np.testing.assert_array_equal(out.positions[out.faces], messy_mesh.positions[messy_mesh.faces])
    np.testing.assert_array_equal(out.normals[out.faces], messy_mesh.normals[messy_mesh.faces])
    assert out.tangents is None  # they belonged to the old UVs


def test_vertex_map_points_at_each_corners_input_vertex(messy_mesh):
    result = unwrap(messy_mesh, resolution=256, padding=2)
    assert result.vertex_map.dtype == np.int64 and result.vertex_map.shape == (result.mesh.n_vertices,)
    np.testing.assert_array_equal(result.vertex_map[result.mesh.faces], messy_mesh.faces)
    np.testing.assert_array_equal(result.mesh.positions, messy_mesh.positions[result.vertex_map])


def test_vertices_split_only_at_chart_seams(blob_mesh):
    result = unwrap(blob_mesh, resolution=256, padding=2)
    faces, charts = result.mesh.faces, result.face_charts
    # each output vertex lies in one chart, and one input vertex has one output vertex per chart
    vertex_chart = np.full(result.mesh.n_vertices, -1)
    vertex_chart[faces.reshape(-1)] = np.repeat(charts, 3)
    assert (vertex_chart[faces] == charts[:, None]).all()
    pairs = np.unique(np.stack([result.vertex_map, vertex_chart], 1), axis=0)
    assert len(pairs) == result.mesh.n_vertices
    # a closed mesh in several charts needs seams, so some input vertices are split
    assert result.charts > 1 and result.mesh.n_vertices > blob_mesh.n_vertices


def test_charts_are_connected_pieces_of_the_uv_mesh(blob_mesh):
    result = unwrap(blob_mesh, resolution=256, padding=2)
    faces = result.mesh.faces
    # union-find over faces sharing an output vertex
    parent = np.arange(result.mesh.n_vertices)

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for a, b, c in faces:
        ra, rb, rc = find(a), find(b), find(c)
        parent[rb] = ra
        parent[find(rc)] = ra
    component = np.array([find(f[0]) for f in faces])
    labels = {(int(c), int(k)) for c, k in zip(component, result.face_charts)}
    assert len({c for c, _ in labels}) == len(labels) == result.charts


def test_figures_agree_with_the_uvs(blob_mesh):
    result = unwrap(blob_mesh, resolution=512, padding=2)
    p, t = blob_mesh.positions[blob_mesh.faces], result.mesh.uvs[result.mesh.faces]
    surface = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1).sum()
    d1, d2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    uv_area = 0.5 * np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]).sum()
    assert result.utilization == pytest.approx(uv_area, rel=1e-9)
    assert result.texels_per_unit == pytest.approx(512 * np.sqrt(uv_area / surface), rel=1e-9)
    # xatlas's charts are close to isometric on this smooth blob
    assert 1.0 <= result.area_stretch < 1.3
    assert 1.0 <= result.angle_stretch < 1.2
    assert result.resolution == 512 and result.padding == 2 and result.seconds > 0
    assert f"{result.charts} charts" in result.summary()


def test_stretch_of_a_plane_is_one():
    positions, faces = grid(4)
    result = unwrap(Mesh(positions, faces), resolution=64, padding=1)
    assert result.charts == 1
    assert result.area_stretch == pytest.approx(1.0, abs=1e-5)
    assert result.angle_stretch == pytest.approx(1.0, abs=1e-5)


def test_texels_per_unit_requested_is_met(blob_mesh):
    result = unwrap(blob_mesh, resolution=512, padding=2, texels_per_unit=60.0)
    # xatlas scales each chart to its surface area: the average density is the requested one
    assert result.texels_per_unit == pytest.approx(60.0, rel=0.02)
    # a unit square at 30 texels per unit is a 30 x 30 texel chart
    flat = unwrap(square(), resolution=64, padding=1, texels_per_unit=30.0)
    assert flat.texels_per_unit == pytest.approx(30.0, rel=1e-6)
    assert flat.utilization == pytest.approx(30.0**2 / 64**2, rel=1e-6)
    # the density is per mesh unit: the same mesh 1024 times larger at 1/1024 the density is the same atlas
    large = unwrap(blob_mesh.replace(positions=blob_mesh.positions * 1024.0), resolution=512, padding=2, texels_per_unit=60.0 / 1024)
    np.testing.assert_array_equal(large.mesh.uvs, result.mesh.uvs)


def test_uniform_scale_changes_only_the_density(blob_mesh):
    small = unwrap(blob_mesh, resolution=256, padding=2)
    large = unwrap(blob_mesh.replace(positions=blob_mesh.positions * 1024.0), resolution=256, padding=2)
    np.testing.assert_array_equal(small.mesh.uvs, large.mesh.uvs)
    assert large.texels_per_unit == pytest.approx(small.texels_per_unit / 1024.0, rel=1e-9)


def test_a_mesh_far_from_the_origin_unwraps_like_the_original(blob_mesh):
    # float32 positions 1e7 away from the origin could not tell these vertices apart; centring first can
    near = unwrap(blob_mesh, resolution=256, padding=2)
    far = unwrap(blob_mesh.replace(positions=blob_mesh.positions + 1e7), resolution=256, padding=2)
    assert far.degenerate_faces == 0
    assert far.charts == near.charts
    assert far.texels_per_unit == pytest.approx(near.texels_per_unit, rel=0.02)
    assert shared_texels(chart_coverage(far.mesh, far.face_charts, 256), 2) == 0


def test_keep_uvs_makes_overlapping_uvs_unique():
    # two separate unit squares whose UVs both fill [0, 1]^2: they overlap completely
    first, faces = grid(3)
    second = first + (2.0, 0.0, 0.0)
    uvs = np.concatenate([first[:, :2], first[:, :2]])
    mesh = Mesh(np.concatenate([first, second]), np.concatenate([faces, faces + len(first)]), uvs=uvs)
    result = unwrap(mesh, resolution=128, padding=2, keep_uvs=True)
    assert result.charts == 2
    # the user's charts stay whole with every preset (fast would otherwise chart each square by itself)
    assert unwrap(mesh, resolution=128, padding=2, keep_uvs=True, preset="fast").charts == 2
    assert shared_texels(chart_coverage(result.mesh, result.face_charts, 128), 2) == 0
    # each chart keeps its shape: the new UVs are a similarity of the old ones, at the same scale
    scales = []
    for chart in range(2):
        vertices = np.unique(result.mesh.faces[result.face_charts == chart])
        old, new = mesh.uvs[result.vertex_map[vertices]], result.mesh.uvs[vertices]
        old_c, new_c = old - old.mean(0), new - new.mean(0)
        # fit new = s R old (R a rotation or reflection) and check the residual
        u, s, vt = np.linalg.svd(old_c.T @ new_c)
        rotation = u @ vt
        scale = s.sum() / (old_c**2).sum()
        np.testing.assert_allclose(scale * old_c @ rotation, new_c, atol=1e-5)
        scales.append(scale)
    assert scales[0] == pytest.approx(scales[1], rel=1e-3)


def test_frames_after_unwrap_are_finite(messy_mesh):
    out = unwrap(messy_mesh, resolution=256, padding=2).mesh
    tangents = tangentkit.corner_tangents(out.positions, out.normals, out.uvs, out.faces, method="lengyel")
    assert tangents.shape == (3 * out.n_faces, 4)
    assert np.isfinite(tangents).all()
    np.testing.assert_allclose(np.linalg.norm(tangents[:, :3], axis=1), 1.0, atol=1e-9)
    assert set(np.unique(tangents[:, 3])) <= {-1.0, 1.0}


# ----------------------------------------------------------------------------------------------------
# degenerate faces


@pytest.mark.parametrize("preset", ["balanced", "quality"])  # tangentkit's charts, xatlas's charts
def test_degenerate_faces_are_collapsed_counted_and_warned_once(blob_mesh, preset):
    positions = np.concatenate([blob_mesh.positions, [[5.0, 5.0, 5.0], [6.0, 5.0, 5.0], [7.0, 5.0, 5.0]]])
    n = blob_mesh.n_vertices
    extra = np.array([[0, 0, 1], [n, n + 1, n + 2], [5, 6, 5]])  # repeated vertex, collinear, repeated
    faces = np.concatenate([blob_mesh.faces, extra])
    mesh = Mesh(positions, faces)
    with pytest.warns(DegenerateGeometryWarning, match="^3 degenerate faces") as caught:
        result = unwrap(mesh, resolution=256, padding=2, preset=preset)
    assert len(caught) == 1
    assert result.degenerate_faces == 3
    np.testing.assert_array_equal(result.face_charts[-3:], -1)
    assert (result.face_charts[:-3] >= 0).all()
    np.testing.assert_array_equal(result.vertex_map[result.mesh.faces], faces)
    corners = result.mesh.uvs[result.mesh.faces[-3:]]
    assert np.ptp(corners, axis=1).max() == 0.0  # one UV point per degenerate face
    # the first one sits on its vertex 0's UV in a chart; the far collinear one at the origin
    chart_corner = np.flatnonzero(blob_mesh.faces.reshape(-1) == 0)
    assert any((result.mesh.uvs[result.mesh.faces.reshape(-1)[chart_corner]] == corners[0, 0]).all(axis=1))
    np.testing.assert_array_equal(corners[1], 0.0)
    masks = chart_coverage(result.mesh, result.face_charts, 256)
    assert shared_texels(masks, 2) == 0


def test_a_mesh_of_only_degenerate_faces_gives_no_charts():
    mesh = Mesh([[0, 0, 0], [1, 0, 0], [2, 0, 0]], [[0, 1, 2], [0, 0, 1]])
    with pytest.warns(DegenerateGeometryWarning, match="^2 degenerate faces"):
        result = unwrap(mesh, resolution=64, padding=1)
    assert result.charts == 0 and result.utilization == 0.0
    np.testing.assert_array_equal(result.mesh.uvs, 0.0)
    np.testing.assert_array_equal(result.vertex_map[result.mesh.faces], mesh.faces)


# ----------------------------------------------------------------------------------------------------
# bad input


def square() -> Mesh:
    return Mesh([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], [[0, 1, 2], [0, 2, 3]])


def test_raw_arrays_are_not_a_mesh():
    with pytest.raises(MeshError, match="mesh must be a tangentkit.Mesh, got ndarray"):
        unwrap(np.zeros((3, 3)))


def test_empty_mesh_is_refused():
    with pytest.raises(MeshError, match="cannot unwrap a mesh with no faces"):
        unwrap(Mesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)))


def test_nan_positions_and_faces_out_of_range_never_reach_unwrap():
    with pytest.raises(MeshError, match="positions contain NaN at rows \\[1\\]"):
        Mesh([[0, 0, 0], [np.nan, 0, 0], [0, 1, 0]], [[0, 1, 2]])
    with pytest.raises(MeshError, match="faces refer to vertex 3 but there are 3 positions"):
        Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 3]])


def test_keep_uvs_needs_uvs():
    with pytest.raises(MeshError, match="keep_uvs=True needs a mesh with uvs"):
        unwrap(square(), keep_uvs=True)


@pytest.mark.parametrize("value", [0, -3, 1.5, True, "64"])
def test_resolution_must_be_a_positive_integer(value):
    with pytest.raises(OptionError, match=f"resolution must be a positive integer, got {value!r}"):
        unwrap(square(), resolution=value)


def test_padding_must_be_a_non_negative_integer():
    with pytest.raises(OptionError, match="padding must be a non-negative integer, got -1"):
        unwrap(square(), padding=-1)


@pytest.mark.parametrize(("resolution", "padding"), [(8, 4), (1, 1)])
def test_padding_that_leaves_no_room_is_refused(resolution, padding):
    with pytest.raises(OptionError, match=f"padding {padding} leaves no texel for charts in a {resolution}-texel atlas"):
        unwrap(square(), resolution=resolution, padding=padding)


def test_charts_that_cannot_fit_are_refused(blob_mesh):
    with pytest.raises(OptionError, match=r"the \d+ charts do not fit into a 16x16 atlas with padding 7"):
        unwrap(blob_mesh, resolution=16, padding=7)


@pytest.mark.parametrize("value", [0.0, -1.0, float("nan"), float("inf")])
def test_texels_per_unit_must_be_positive(value):
    with pytest.raises(OptionError, match="texels_per_unit must be a positive number"):
        unwrap(square(), texels_per_unit=value)


def test_texels_per_unit_of_a_chart_larger_than_the_atlas_is_refused():
    with pytest.raises(OptionError, match=r"texels_per_unit=1000.0 does not fit: a chart would be larger than the 64x64 atlas"):
        unwrap(square(), resolution=64, padding=1, texels_per_unit=1000.0)


@pytest.mark.parametrize("preset", ["balanced", "fast"])
def test_a_huge_texels_per_unit_is_refused_before_the_packer_allocates_for_it(blob_mesh, preset):
    # `unwrap --texels-per-unit 1e9` ended in MemoryError: the packer rasterized the charts' profiles (columns
    # of a chart 1e9 texels across) before it found that no chart fits the atlas
    with pytest.raises(OptionError, match=r"texels_per_unit=1000000000000.0 does not fit: a chart would be larger than the 256x256 atlas \(it fits at \d"):
        unwrap(blob_mesh, resolution=256, padding=2, texels_per_unit=1e12, preset=preset)


@pytest.mark.parametrize("preset", ["balanced", "quality"])
def test_texels_per_unit_of_charts_that_need_two_atlases_is_refused(preset):
    # 16 separate unit squares of 40 x 40 texels each: every one fits alone, together they need
    # 16 * 42^2 texels (with padding 1) of a 128^2 atlas's 16384
    pieces = [grid(1, offset=(2.0 * (k % 4), 2.0 * (k // 4), 0.0)) for k in range(16)]
    positions = np.concatenate([p for p, _ in pieces])
    faces = np.concatenate([f + 4 * k for k, (_, f) in enumerate(pieces)])
    with pytest.raises(OptionError, match=r"texels_per_unit=40.0 does not fit: the charts need \d+ atlases of 128x128"):
        unwrap(Mesh(positions, faces), resolution=128, padding=1, texels_per_unit=40.0, preset=preset)


@pytest.mark.parametrize("value", [0.0, 1.5])
def test_max_chart_area_is_a_fraction(value):
    with pytest.raises(OptionError, match=f"max_chart_area must be a fraction of the surface area in \\(0, 1\\], got {value}"):
        unwrap(square(), max_chart_area=value)


def test_max_boundary_length_must_be_positive():
    with pytest.raises(OptionError, match="max_boundary_length must be a positive number, got -1"):
        unwrap(square(), max_boundary_length=-1)


def test_unknown_preset_is_refused():
    with pytest.raises(OptionError, match="preset must be one of 'quality', 'balanced', 'fast', got 'best'"):
        unwrap(square(), preset="best")


def test_chart_limits_make_more_charts(blob_mesh):
    free = unwrap(blob_mesh, resolution=256, padding=2)
    limited = unwrap(blob_mesh, resolution=256, padding=2, max_chart_area=0.02)
    assert limited.charts > free.charts
    assert limited.charts >= 50  # no chart holds more than 2% of the surface
    bounded = unwrap(blob_mesh, resolution=256, padding=2, max_boundary_length=0.3)
    assert bounded.charts > free.charts


# ----------------------------------------------------------------------------------------------------
# the command line


def messages(stderr):
    """stderr's lines less the documented first-run notice (printed once, while numba's cache is empty)."""
    return [line for line in stderr.splitlines() if "first run: compiling" not in line]


def run_cli(*args, cwd):
    return subprocess.run(
        [sys.executable, "-m", "tangentkit", "unwrap", *map(str, args)],
        cwd=cwd, capture_output=True, text=True, env={"PYTHONPATH": str(SRC), "PATH": "/usr/bin:/bin"},
    )


def test_cli_writes_an_unwrapped_mesh_and_a_summary(tmp_path, messy_mesh):
    source = tmp_path / "in.ply"
    tangentkit.save(messy_mesh, source)
    done = run_cli(source, "-o", tmp_path / "out.glb", "--resolution", 128, "--padding", 2, "--preset", "fast", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert done.stdout.count("\n") == 1 and "charts" in done.stdout and "utilization" in done.stdout
    out = tangentkit.load(tmp_path / "out.glb")
    assert out.n_faces == messy_mesh.n_faces and out.uvs is not None
    assert out.uvs.min() >= 0 and out.uvs.max() <= 1
    np.testing.assert_allclose(out.positions[out.faces], messy_mesh.positions[messy_mesh.faces], atol=1e-6)


def test_cli_nan_file_is_a_clear_error_and_writes_nothing(tmp_path):
    (tmp_path / "bad.obj").write_text("v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n")
    done = run_cli(tmp_path / "bad.obj", "-o", tmp_path / "out.obj", cwd=tmp_path)
    assert done.returncode == 2
    assert "NaN" in done.stderr and len(messages(done.stderr)) == 1
    assert list(tmp_path.iterdir()) == [tmp_path / "bad.obj"]


def test_cli_padding_that_cannot_fit_writes_nothing(tmp_path):
    tangentkit.save(square(), tmp_path / "in.obj")
    done = run_cli(tmp_path / "in.obj", "-o", tmp_path / "out.obj", "--resolution", 8, "--padding", 4, cwd=tmp_path)
    assert done.returncode == 2
    assert "padding 4 leaves no texel for charts in a 8-texel atlas" in done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.obj"]


def test_cli_refuses_an_unknown_output_format_before_working(tmp_path):
    tangentkit.save(square(), tmp_path / "in.obj")
    done = run_cli(tmp_path / "in.obj", "-o", tmp_path / "out.fbx", cwd=tmp_path)
    assert done.returncode == 2 and "unsupported mesh format '.fbx'" in done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.obj"]


# ----------------------------------------------------------------------------------------------------
# seams and tangentkit's own charts


def naive_seam_length(positions: np.ndarray, faces: np.ndarray, corner_uvs: np.ndarray) -> float:
    """Seam length by a dictionary of edges (vertices welded by exact position), for comparison."""
    ids: dict[tuple, int] = {}
    weld = np.array([ids.setdefault(tuple(p), len(ids)) for p in positions.tolist()])
    sides: dict[tuple, list] = {}
    for face, uv in zip(faces, corner_uvs):
        for k in range(3):
            a, b = weld[face[k]], weld[face[(k + 1) % 3]]
            ua, ub = tuple(uv[k]), tuple(uv[(k + 1) % 3])
            key, value = ((a, b), (ua, ub)) if a < b else ((b, a), (ub, ua))
            sides.setdefault(key, []).append((value, face[k], face[(k + 1) % 3]))
    total = 0.0
    for values in sides.values():
        if len(values) >= 2 and len({v[0] for v in values}) > 1:
            total += float(np.linalg.norm(positions[values[0][1]] - positions[values[0][2]]))
    p = positions[faces]
    area = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1).sum()
    return total / np.sqrt(area)


def box(n: int, size=(1.0, 1.0, 1.0)) -> Mesh:
    """A closed box, an n x n grid of quads on each side, vertices shared along its edges."""
    sides = []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            u, v = np.meshgrid(np.linspace(-1, 1, n + 1), np.linspace(-1, 1, n + 1), indexing="ij")
            coords = [None, None, None]
            coords[axis] = np.full(u.shape, sign)
            others = [a for a in range(3) if a != axis]
            coords[others[0]], coords[others[1]] = u, v
            points = np.stack(coords, -1).reshape(-1, 3)
            index = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
            a, b, c, d = index[:-1, :-1], index[1:, :-1], index[1:, 1:], index[:-1, 1:]
            quads = np.stack([np.stack([a, b, c], -1), np.stack([a, c, d], -1)], 2).reshape(-1, 3)
            sides.append((points, quads))
    positions = np.concatenate([p for p, _ in sides])
    faces = np.concatenate([q + k * (n + 1) ** 2 for k, (_, q) in enumerate(sides)])
    _, first, inverse = np.unique(np.round(positions * n).astype(np.int64), axis=0, return_index=True, return_inverse=True)
    positions, faces = positions[first], inverse.reshape(-1)[faces]
    p = positions[faces]
    inward = np.einsum("ij,ij->i", np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), p.sum(axis=1)) < 0
    faces[inward] = faces[inward][:, ::-1]
    return Mesh(positions * 0.5 * np.asarray(size), faces)


def test_seam_length_of_hand_worked_layouts():
    from tangentkit.unwrapping import seam_length

    positions = np.array([[0, 0, 0], [2, 0, 0], [2, 2, 0], [0, 2, 0]], dtype=float)
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    together = positions[faces][..., :2] / 2
    assert seam_length(positions, faces, together) == 0.0  # border edges are never seams
    apart = together.copy()
    apart[1] += 5.0  # the second triangle elsewhere: the diagonal (length 2 sqrt 2) is a seam; area 4
    assert seam_length(positions, faces, apart) == pytest.approx(np.sqrt(2.0))
    # split vertices at one position are one vertex: the same layout on an unindexed mesh
    flat = positions[faces].reshape(-1, 3)
    assert seam_length(flat, np.arange(6).reshape(2, 3), apart) == pytest.approx(np.sqrt(2.0))
    assert seam_length(flat, np.arange(6).reshape(2, 3), together) == 0.0
    # in units of sqrt(area): any scale gives the same, also where squares over- or underflow
    for scale in (1e-300, 1e300):
        assert seam_length(positions * scale, faces, apart) == pytest.approx(np.sqrt(2.0))


@pytest.mark.parametrize("preset", ["balanced", "fast", "quality"])
def test_seam_length_of_the_result_is_that_of_its_uvs(messy_mesh, preset):
    result = unwrap(messy_mesh, resolution=256, padding=2, preset=preset)
    corner_uvs = result.mesh.uvs[result.mesh.faces]
    assert result.seam_length == pytest.approx(naive_seam_length(messy_mesh.positions, messy_mesh.faces, corner_uvs), rel=1e-9)
    assert f"seam length {result.seam_length:.2f}" in result.summary() and f"{result.charts} charts" in result.summary()


def test_figures_measured_on_first_read_survive_a_pickle(messy_mesh):
    # seam length and stretch are measured when first read: a result pickled before that carries them measured
    import pickle

    fresh, read = (unwrap(messy_mesh, resolution=256, padding=2, preset="fast") for _ in range(2))
    expected = (read.seam_length, read.area_stretch, read.angle_stretch)
    copy = pickle.loads(pickle.dumps(fresh))
    assert (copy.seam_length, copy.area_stretch, copy.angle_stretch) == expected
    assert expected[0] > 0 and expected[1] >= 1.0 and expected[2] >= 1.0


@pytest.mark.parametrize("preset", ["balanced", "fast"])
def test_a_box_is_cut_along_its_twelve_sharp_edges_only(preset):
    # six flat sides meeting at 90 degrees: one chart per side, and the seams are exactly the box's edges
    mesh = box(6, size=(1.0, 2.0, 3.0))
    result = unwrap(mesh, resolution=256, padding=2, preset=preset)
    assert result.charts == 6
    edges, area = 4 * (1.0 + 2.0 + 3.0), 2 * (1 * 2 + 2 * 3 + 1 * 3)
    assert result.seam_length == pytest.approx(edges / np.sqrt(area), rel=1e-9)
    # a flat side is mapped without stretch, but for xatlas's packer, which scales each chart along each
    # axis to a whole number of cells (here 46 -> 47 cells: 2%)
    assert result.angle_stretch == pytest.approx(1.0, abs=0.03)
    assert result.area_stretch == pytest.approx(1.0, abs=0.01)


@pytest.mark.parametrize("preset", ["balanced", "fast"])
def test_own_charts_fold_no_triangle(messy_mesh, preset):
    result = unwrap(messy_mesh, resolution=512, padding=2, preset=preset)
    t = result.mesh.uvs[result.mesh.faces]
    d1, d2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    sign = np.sign(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0])
    for chart in range(result.charts):
        signs = set(sign[result.face_charts == chart].tolist()) - {0.0}
        assert len(signs) == 1, f"chart {chart} has triangles of both orientations"


def test_conformal_relaxation_removes_most_of_a_projections_shear():
    from tangentkit import _chart_kernels, _charts, unwrapping

    # a spherical cap up to 55 degrees from its pole: projected flat, its rim is sheared
    positions, faces = icosphere(3)
    keep = (positions[faces][:, :, 2] > np.cos(np.radians(55))).all(axis=1)
    faces = faces[keep]
    planar = _charts._planar(positions, np.array([[0.0, 0.0, 1.0]]), np.zeros(len(positions), dtype=np.int64))
    relaxed = planar.copy()
    pinned = np.zeros(len(positions), dtype=bool)
    used = np.unique(faces)
    pinned[used[np.argmin(planar[used, 0])]] = pinned[used[np.argmax(planar[used, 0])]] = True
    steps = _chart_kernels.lscm(positions, faces, relaxed, pinned, 500, 1e-6)
    assert 0 < steps <= 500
    before = unwrapping._stretch(positions, faces, planar)[1]
    after = unwrapping._stretch(positions, faces, relaxed)[1]
    assert before > 1.1 and after - 1.0 < 0.25 * (before - 1.0)
    np.testing.assert_array_equal(relaxed[pinned], planar[pinned])


def test_each_chart_is_relaxed_on_its_own_whatever_shares_the_call():
    # two spherical caps as two charts on vertices of their own: relaxing both in one call, or each alone,
    # or either in a group with the other, gives each the map lscm gives it as a mesh by itself, to the bit
    from tangentkit import _chart_kernels, _charts

    positions, faces = icosphere(3)
    cap = faces[(positions[faces][:, :, 2] > np.cos(np.radians(55))).all(axis=1)]
    used, local = np.unique(cap, return_inverse=True)
    one = positions[used]
    tilted = one @ np.array([[1.0, 0.0, 0.0], [0.0, 0.8, 0.6], [0.0, -0.6, 0.8]])
    both = np.concatenate([one, tilted + [3.0, 0.0, 0.0]])
    k = len(used)
    faces2 = np.concatenate([local.reshape(-1, 3), local.reshape(-1, 3) + k])
    vertex_chart = np.repeat([0, 1], k)
    face_chart = np.repeat([0, 1], len(cap))
    planar = _charts._planar(both, np.array([[0.0, 0.0, 1.0], [0.0, -0.6, 0.8]]), vertex_chart)
    pinned = np.zeros(2 * k, dtype=bool)
    for c in (0, 1):
        ids = np.flatnonzero(vertex_chart == c)
        pinned[ids[np.argmin(planar[ids, 0])]] = pinned[ids[np.argmax(planar[ids, 0])]] = True
    alone = []
    for c in (0, 1):
        ids = np.flatnonzero(vertex_chart == c)
        uvs = planar[ids].copy()
        _chart_kernels.lscm(both[ids], local.reshape(-1, 3), uvs, pinned[ids], 30, 1e-4)
        alone.append(uvs)
    expected = np.concatenate(alone)
    assert np.abs(expected - planar).max() > 1e-3  # the caps' projections are sheared: the relaxation moved them
    for groups in ([[0, 1]], [[0], [1]], [[1], [0]]):
        uvs = planar.copy()
        for group in groups:
            _chart_kernels.lscm_charts(both, faces2, uvs, pinned, 30, 1e-4, face_chart, vertex_chart, 2, np.array(group, dtype=np.int64))
        np.testing.assert_array_equal(uvs, expected)
    # the threaded driver: the same, whether the charts share a thread or not
    for per_thread in (10**9, 1):
        uvs = planar.copy()
        original = _charts._FACES_PER_THREAD
        _charts._FACES_PER_THREAD = per_thread
        try:
            _charts._relax(both, faces2, uvs, pinned, 30, face_chart, vertex_chart, 2)
        finally:
            _charts._FACES_PER_THREAD = original
        np.testing.assert_array_equal(uvs, expected)


def test_split_vertices_numbers_vertex_chart_pairs_as_sorted_unique_keys():
    # the reference: np.unique of vertex * count + chart (sorted by vertex, then chart)
    from tangentkit import _chart_kernels

    rng = np.random.default_rng(5)
    vertex = rng.integers(0, 40, 600)
    chart = rng.integers(0, 4, 600)
    corner_out, pair_vertex, pair_chart = _chart_kernels.split_vertices(vertex, chart, 45)
    keys, inverse = np.unique(vertex * 4 + chart, return_inverse=True)
    np.testing.assert_array_equal(corner_out, inverse.reshape(-1))
    np.testing.assert_array_equal(pair_vertex, keys // 4)
    np.testing.assert_array_equal(pair_chart, keys % 4)


def test_triangle_areas_of_right_triangles_in_2d_and_3d():
    from tangentkit import _chart_kernels

    faces = np.array([[0, 1, 2], [0, 2, 1], [0, 1, 1]])
    flat = np.array([[0.0, 0.0], [3.0, 0.0], [0.0, 4.0]])
    np.testing.assert_allclose(_chart_kernels.triangle_areas(flat, faces), [6.0, 6.0, 0.0])
    # the same triangle standing in the plane x + y = 0 (legs of lengths 3 and 4)
    tilted = np.array([[0.0, 0.0, 0.0], [3.0 / np.sqrt(2), -3.0 / np.sqrt(2), 0.0], [0.0, 0.0, 4.0]])
    np.testing.assert_allclose(_chart_kernels.triangle_areas(tilted, faces), [6.0, 6.0, 0.0])


def _cylinder_patch(around=12, rings=8, degrees=120.0):
    """A 120-degree strip of a unit cylinder's side (12 x 8 quads, 192 faces), counter-clockwise seen from outside."""
    angle = np.radians(np.linspace(0.0, degrees, around + 1))
    z = np.linspace(0.0, 1.0, rings + 1)
    positions = np.stack(np.broadcast_arrays(np.cos(angle)[None], np.sin(angle)[None], z[:, None]), -1).reshape(-1, 3)
    index = np.arange((rings + 1) * (around + 1)).reshape(rings + 1, around + 1)
    a, b, c, d = index[:-1, :-1], index[:-1, 1:], index[1:, 1:], index[1:, :-1]
    return positions, np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])


def test_a_developable_chart_starts_from_its_unfolding_and_is_not_relaxed_further():
    # a cylinder's side unrolls without stretch: its conformal map keeps every edge's length up to one scale
    from tangentkit import _charts

    positions, faces = _cylinder_patch()
    layout = _charts.chart_mesh(positions, faces, cone_degrees=80.0, conformal=True, lscm_iterations=0)
    assert layout.charts == 1
    flat = layout.uvs[layout.faces]
    corners = positions[layout.vertex_map][layout.faces]
    ratio = np.linalg.norm(flat - np.roll(flat, 1, axis=1), axis=2) / np.linalg.norm(corners - np.roll(corners, 1, axis=1), axis=2)
    # with no relaxation step at all, only the unfolding can have made the projection's ratios equal
    assert ratio.max() / ratio.min() - 1.0 < 1e-9


def test_a_curved_chart_is_not_unfolded():
    from tangentkit import _chart_kernels

    # a spherical cap has no flat unfolding: the kernel leaves its UVs alone
    positions, faces = icosphere(3)
    faces = faces[(positions[faces][:, :, 2] > 0.3).all(axis=1)]
    used, local = np.unique(faces, return_inverse=True)
    positions, faces = positions[used], local.reshape(-1, 3)
    from tangentkit._charts import _adjacency

    neighbours = _adjacency(faces)
    uvs = positions[:, :2].copy()
    before = uvs.copy()
    low, high = np.argmin(uvs[:, 0]), np.argmax(uvs[:, 0])
    unfolded = _chart_kernels.unfold_developable(positions, faces, neighbours, np.zeros(len(faces), dtype=np.int64), np.zeros(len(positions), dtype=np.int64),
                                                 np.array([low]), np.array([high]), uvs, 1e-6, 64)
    assert unfolded == 0
    np.testing.assert_array_equal(uvs, before)


def test_chart_kernels_are_cached_module_level_functions():
    # closures made in a factory compile again in every process; module-level cached kernels load
    from tangentkit import _chart_kernels, _layout_kernels

    for module in (_chart_kernels, _layout_kernels):
        kernels = [value for value in vars(module).values() if hasattr(value, "py_func")]
        assert kernels
        for kernel in kernels:
            assert kernel.py_func.__module__ == module.__name__ and "<locals>" not in kernel.py_func.__qualname__
            assert kernel._cache.__class__.__name__ != "NullCache", kernel.py_func.__name__


# ----------------------------------------------------------------------------------------------------
# extreme scales and atlas sizes


@pytest.mark.parametrize("scale", [1e300, 1e-300])
@pytest.mark.parametrize("preset", ["balanced", "quality"])
def test_huge_and_tiny_meshes_unwrap_like_unit_ones(blob_mesh, scale, preset):
    unit = unwrap(blob_mesh, resolution=256, padding=2, preset=preset)
    scaled = unwrap(blob_mesh.replace(positions=blob_mesh.positions * scale), resolution=256, padding=2, preset=preset)
    assert scaled.degenerate_faces == 0 and scaled.charts == unit.charts
    assert np.isfinite(scaled.mesh.uvs).all()
    assert scaled.seam_length == pytest.approx(unit.seam_length, rel=1e-6)
    assert scaled.utilization == pytest.approx(unit.utilization, rel=1e-6)
    assert scaled.texels_per_unit == pytest.approx(unit.texels_per_unit / scale, rel=1e-6)
    assert np.isfinite([scaled.area_stretch, scaled.angle_stretch]).all()


def test_resolution_and_padding_have_an_upper_bound():
    from tangentkit.unwrapping import LARGEST_PADDING, LARGEST_RESOLUTION

    with pytest.raises(OptionError, match=f"resolution must be at most {LARGEST_RESOLUTION} .*got 1000000"):
        unwrap(square(), resolution=1_000_000)
    with pytest.raises(OptionError, match=f"padding must be at most {LARGEST_PADDING} .*got 300"):
        unwrap(square(), resolution=4096, padding=300)


def test_cli_resolution_out_of_range_is_refused_before_reading(tmp_path):
    # the input does not even exist: the option is checked first, and nothing is written
    done = run_cli(tmp_path / "missing.obj", "-o", tmp_path / "out.obj", "--resolution", 1_000_000, cwd=tmp_path)
    assert done.returncode == 2 and len(messages(done.stderr)) == 1
    assert "--resolution must be at most 16384" in done.stderr and "got 1000000" in done.stderr
    done = run_cli(tmp_path / "missing.obj", "-o", tmp_path / "out.obj", "--padding", -1, cwd=tmp_path)
    assert done.returncode == 2 and "--padding must be a non-negative integer, got -1" in done.stderr
    assert list(tmp_path.iterdir()) == []


def test_cli_huge_mesh_unwraps(tmp_path):
    positions, faces = icosphere(2)
    tangentkit.save(Mesh(positions * 1e300, faces), tmp_path / "huge.ply")
    done = run_cli(tmp_path / "huge.ply", "-o", tmp_path / "out.ply", "--resolution", 128, "--padding", 2, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    out = tangentkit.load(tmp_path / "out.ply")
    assert np.isfinite(out.uvs).all() and out.n_faces == len(faces)


# ----------------------------------------------------------------------------------------------------
# the command line: normals and the layout picture


def test_cli_writes_smooth_position_welded_normals_for_a_mesh_without(tmp_path):
    # an OBJ without vn lines, whose vertices are split along a line (as a UV seam splits them)
    positions, faces = grid(6)
    split = np.concatenate([positions, positions[:7]])
    faces = faces.copy()
    upper = faces < 7
    faces[upper & (np.arange(len(faces))[:, None] % 2 == 0)] += len(positions)  # some faces use the copies
    bumped = split.copy()
    bumped[:, 2] = 0.3 * np.sin(3 * bumped[:, 0]) * np.cos(2 * bumped[:, 1])
    source = Mesh(bumped, faces)
    tangentkit.save(source, tmp_path / "in.obj")
    assert tangentkit.load(tmp_path / "in.obj").normals is None
    done = run_cli(tmp_path / "in.obj", "-o", tmp_path / "out.ply", "--resolution", 128, "--padding", 2, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "smooth normals computed" in done.stdout
    out = tangentkit.load(tmp_path / "out.ply")
    assert out.normals is not None
    # per corner, the input's position-welded smooth normals (the same on both sides of the split)
    expected = source.vertex_normals()[source.faces]
    np.testing.assert_allclose(out.normals[out.faces], expected, atol=1e-6)
    twins = source.vertex_normals()
    np.testing.assert_array_equal(twins[:7], twins[len(positions):])


def test_cli_layout_picture_shows_each_chart_in_its_colour(tmp_path, messy_mesh):
    import colorsys

    tangentkit.save(messy_mesh, tmp_path / "in.ply")
    done = run_cli(tmp_path / "in.ply", "-o", tmp_path / "out.ply", "--resolution", 512, "--padding", 2,
                   "--layout", tmp_path / "layout.png", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    picture = tangentkit.read_image(tmp_path / "layout.png")
    assert picture.shape == (512, 512, 3)
    out = tangentkit.load(tmp_path / "out.ply")
    result = unwrap(messy_mesh, resolution=512, padding=2)  # the same call the command made
    np.testing.assert_allclose(out.uvs[out.faces], result.mesh.uvs[result.mesh.faces], atol=1e-6)
    # the pixel at the centroid of every large triangle holds its chart's colour (golden-ratio hues)
    t = result.mesh.uvs[result.mesh.faces] * 512
    d1, d2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    large = np.flatnonzero(0.5 * np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) > 40)
    assert large.size > 50
    checked = set()
    for face in large:
        u, v = t[face].mean(axis=0)
        pixel = picture[int(512 - v), int(u)]
        if (pixel == 0).all():
            continue  # on the wire of a neighbouring edge
        chart = int(result.face_charts[face])
        expected = colorsys.hsv_to_rgb((chart * 0.6180339887498949) % 1.0, 0.55, 0.9)
        np.testing.assert_allclose(pixel, expected, atol=1 / 255)
        checked.add(chart)
    assert len(checked) >= result.charts // 2
    # no texel outside every chart is coloured: the background is most of an atlas this sparse
    background = np.isclose(picture, 0.08, atol=1 / 255).all(axis=2).mean()
    assert background == pytest.approx(1.0 - result.utilization, abs=0.1)


def test_cli_layout_must_have_a_path_and_format_of_its_own(tmp_path):
    tangentkit.save(square(), tmp_path / "in.obj")
    done = run_cli(tmp_path / "in.obj", "-o", tmp_path / "out.obj", "--layout", tmp_path / "layout.bmp", cwd=tmp_path)
    assert done.returncode == 2 and "unsupported image format '.bmp'" in done.stderr
    done = run_cli(tmp_path / "in.obj", "-o", tmp_path / "same.png", "--layout", tmp_path / "same.png", cwd=tmp_path)
    assert done.returncode == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.obj"]


def test_cli_help_gives_every_option_its_unit_or_default():
    done = subprocess.run([sys.executable, "-m", "tangentkit", "unwrap", "--help"], capture_output=True, text=True,
                          env={"PYTHONPATH": str(SRC), "PATH": "/usr/bin:/bin", "COLUMNS": "200"})
    assert done.returncode == 0
    text = " ".join(done.stdout.split())
    for phrase in ("in texels, 1 to 16384", "(default: 1024)", "(default: 4)", "(default: balanced)", "texels per mesh unit",
                   "LAYOUT.png", "(default: no picture)", "up to 4096 pixels", "(default: rotate them)", "(default: no limit)"):
        assert phrase in text, phrase


def test_cli_degenerate_faces_are_one_clean_warning_line(tmp_path):
    positions = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 0, 0], [3, 0, 0]], dtype=float)
    faces = np.array([[0, 1, 2], [0, 2, 3], [1, 4, 5]])  # the last one is collinear
    tangentkit.save(Mesh(positions, faces), tmp_path / "in.obj")
    done = run_cli(tmp_path / "in.obj", "-o", tmp_path / "out.obj", "--resolution", 64, "--padding", 1, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert done.stderr == "tangentkit unwrap: warning: 1 degenerate faces (zero area or a repeated vertex): not parametrized, collapsed onto one UV point\n"


# ----------------------------------------------------------------------------------------------------
# tangentkit's packer (balanced and fast)


def _own_layout(mesh, conformal=False):
    from tangentkit import _charts, unwrapping

    _, _, unit = unwrapping._unit_positions(mesh.positions, mesh.faces)
    return _charts.chart_mesh(unit, mesh.faces, cone_degrees=60.0, conformal=conformal)


@pytest.mark.parametrize(("resolution", "padding", "factor", "rotate"), [(256, 2, 1, True), (301, 3, 1, False), (1030, 4, 4, True), (600, 3, 2, True), (128, 0, 1, True)])
def test_packer_keeps_the_padding_texel_by_texel_on_cells_too(messy_mesh, resolution, padding, factor, rotate):
    from tangentkit import _pack

    layout = _own_layout(messy_mesh)
    packed = _pack.pack(layout.uvs, layout.faces, layout.face_charts, layout.charts, resolution, padding, rotate=rotate,
                        factor=factor, search=3, outline=layout.outline)
    assert packed.fits
    uvs = packed.texels / resolution
    packed_mesh = Mesh(messy_mesh.positions[layout.vertex_map], layout.faces, uvs=uvs)
    assert packed_mesh.uvs.min() >= 0.0 and packed_mesh.uvs.max() <= 1.0
    masks = chart_coverage(packed_mesh, layout.face_charts, resolution)
    assert len(masks) == layout.charts
    # the charts' grown texels never meet, and the pack is tight enough that one more texel would
    assert shared_texels(masks, padding) == 0
    assert shared_texels(masks, padding + 1 + factor) > 0


def test_packer_moves_charts_rigidly_at_one_density(blob_mesh):
    from tangentkit import _pack

    layout = _own_layout(blob_mesh, conformal=True)
    packed = _pack.pack(layout.uvs, layout.faces, layout.face_charts, layout.charts, 512, 2, search=3, outline=layout.outline)
    # every edge keeps its length times the density (turns and quarter turns are isometries), and no
    # triangle is mirrored (the signed UV areas keep their sign)
    edges = np.stack([layout.faces, np.roll(layout.faces, -1, axis=1)], axis=2).reshape(-1, 2)
    before = np.linalg.norm(layout.uvs[edges[:, 0]] - layout.uvs[edges[:, 1]], axis=1)
    after = np.linalg.norm(packed.texels[edges[:, 0]] - packed.texels[edges[:, 1]], axis=1)
    np.testing.assert_allclose(after, before * packed.density, rtol=1e-9, atol=1e-9)

    def signed(uv):
        t = uv[layout.faces]
        d1, d2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
        return d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]

    assert (np.sign(signed(layout.uvs)) == np.sign(signed(packed.texels))).all()


def test_packer_turns_a_chart_to_its_smallest_box_and_puts_four_squares_in_two_rows():
    from tangentkit import _pack

    # four unit squares, each tilted by its own angle in UV: turned back to the axes, they tile 2 x 2
    faces, uvs, charts = [], [], []
    for k, angle in enumerate((0.0, 0.3, 0.7, 1.2)):
        c, s = np.cos(angle), np.sin(angle)
        corners = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]) @ np.array([[c, s], [-s, c]]) + 5.0 * k
        uvs.append(corners)
        faces += [[4 * k, 4 * k + 1, 4 * k + 2], [4 * k, 4 * k + 2, 4 * k + 3]]
        charts += [k, k]
    uvs, faces, charts = np.concatenate(uvs), np.array(faces), np.array(charts)
    packed = _pack.pack(uvs, faces, charts, 4, 256, 2, search=12)
    t = packed.texels[faces] / 256
    d1, d2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    utilization = 0.5 * np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]).sum()
    # in two rows of two each square can be nearly half the atlas wide: (256 - 2 * 2 - a few) / 2 / 256 each side
    assert utilization > 0.9
    # and every square's sides lie on the axes
    sides = packed.texels[faces[::2, 1]] - packed.texels[faces[::2, 0]]
    assert np.all(np.min(np.abs(sides), axis=1) < 1e-9 * np.max(np.abs(sides), axis=1) + 1e-9)


@pytest.mark.parametrize(("resolution", "padding", "factor", "rotate"), [(256, 2, 1, True), (301, 3, 1, False), (1030, 4, 4, True), (600, 3, 2, True), (128, 0, 1, True)])
def test_gap_filling_packer_keeps_the_padding_texel_by_texel(messy_mesh, resolution, padding, factor, rotate):
    from tangentkit import _pack

    layout = _own_layout(messy_mesh)
    packed = _pack.pack(layout.uvs, layout.faces, layout.face_charts, layout.charts, resolution, padding, rotate=rotate,
                        factor=factor, search=3, outline=layout.outline, gaps=(1.02, 1.05, 1.1, 1.2, 1.3, 1.5))
    assert packed.fits
    packed_mesh = Mesh(messy_mesh.positions[layout.vertex_map], layout.faces, uvs=packed.texels / resolution)
    assert packed_mesh.uvs.min() >= 0.0 and packed_mesh.uvs.max() <= 1.0
    masks = chart_coverage(packed_mesh, layout.face_charts, resolution)
    assert len(masks) == layout.charts and shared_texels(masks, padding) == 0


def test_interval_profiles_span_the_outline_ranges_and_leave_a_rings_hole_free():
    from tangentkit import _pack, _pack_kernels

    # a square ring (outer side 10, hole side 6, centred) as one chart: 8 quads around the hole
    outer = np.array([[0, 0], [5, 0], [10, 0], [10, 5], [10, 10], [5, 10], [0, 10], [0, 5]], dtype=float)
    inner = 5.0 + 0.6 * (outer - 5.0)
    uvs = np.concatenate([outer, inner])
    faces = []
    for k in range(8):
        a, b, c, d = k, (k + 1) % 8, 8 + (k + 1) % 8, 8 + k
        faces += [[a, b, c], [a, c, d]]
    faces = np.array(faces)
    charts = _pack._Charts(uvs, faces, np.zeros(len(faces), dtype=np.int64), 1, rotate=False)
    texels = charts.uvs * 2.0  # 20 x 20 texels; the hole spans 4 .. 16, so texels 5 .. 14 stay untouched
    origin = np.floor(charts.low * 2.0 - _pack_kernels._EPS).astype(np.int64)
    size = (np.floor(charts.high * 2.0 + _pack_kernels._EPS).astype(np.int64) - origin + 1)
    widths, heights = size[:, 0].copy(), size[:, 1].copy()
    col_start, row_start = np.array([0, widths[0]]), np.array([0, heights[0]])
    col_ptr, col_iv, row_ptr, row_iv = _pack_kernels.interval_profiles(texels, charts.faces, charts.face_charts, origin, widths, heights,
                                                                      col_start, row_start)
    lo, hi = np.full(widths[0], 1 << 40), np.full(widths[0], -1)
    rlo, rhi = np.full(heights[0], 1 << 40), np.full(heights[0], -1)
    _pack_kernels.profiles(texels, charts.edges, charts.edge_charts, origin, col_start, row_start, lo, hi, rlo, rhi)
    for i in range(widths[0]):
        runs = col_iv[col_ptr[i]:col_ptr[i + 1]]
        assert runs[0, 0] == lo[i] and runs[-1, 1] == hi[i]
        # the columns through the hole have two runs, with the hole's untouched texels between them
        # (in atlas texels: the ring covers [0, 20]^2 but its hole (4, 16)^2; a texel touching an edge counts)
        expected = [(-1, 4), (15, 20)] if 5 <= i + origin[0, 0] <= 14 else [(-1, 20)]
        assert [tuple(int(v) for v in r + origin[0, 1]) for r in runs] == expected
    for j in range(heights[0]):
        runs = row_iv[row_ptr[j]:row_ptr[j + 1]]
        assert runs[0, 0] == rlo[j] and runs[-1, 1] == rhi[j]


def test_gap_filling_packer_puts_a_small_chart_into_a_rings_hole():
    from tangentkit import _pack

    # a square ring (outer 10, hole 6) and a 2 x 2 square: side by side they need 12 + padding across, so in
    # an atlas 10.5 units wide the square fits only in the hole
    outer = np.array([[0, 0], [5, 0], [10, 0], [10, 5], [10, 10], [5, 10], [0, 10], [0, 5]], dtype=float)
    inner = 5.0 + 0.6 * (outer - 5.0)
    square = np.array([[0, 0], [2, 0], [2, 2], [0, 2]], dtype=float) + 20.0
    uvs = np.concatenate([outer, inner, square])
    faces = []
    for k in range(8):
        a, b, c, d = k, (k + 1) % 8, 8 + (k + 1) % 8, 8 + k
        faces += [[a, b, c], [a, c, d]]
    faces += [[16, 17, 18], [16, 18, 19]]
    faces = np.array(faces)
    face_charts = np.array([0] * 16 + [1, 1])
    resolution, padding, density = 105, 2, 10.0
    plain = _pack.pack(uvs, faces, face_charts, 2, resolution, padding, rotate=False, density=density)
    filled = _pack.pack(uvs, faces, face_charts, 2, resolution, padding, rotate=False, density=density, gaps=(1.0,))
    assert not plain.fits and filled.fits
    ring, small = filled.texels[:16], filled.texels[16:]
    hole_low, hole_high = ring[8:].min(axis=0), ring[8:].max(axis=0)
    assert (small.min(axis=0) >= hole_low + padding).all() and (small.max(axis=0) <= hole_high - padding).all()
    mesh = Mesh(np.zeros((len(uvs), 3)) + np.c_[uvs, np.zeros(len(uvs))], faces, uvs=filled.texels / resolution)
    masks = chart_coverage(mesh, face_charts, resolution)
    assert shared_texels(masks, padding) == 0


def strictly_overlapping_samples(mesh: Mesh, resolution: int) -> int:
    """Texel centres strictly inside two or more UV triangles (brute force, each triangle on its own): 0
    for a layout in which no two triangles overlap (shared edges and vertices are not inside)."""
    counts = np.zeros((resolution, resolution), dtype=np.int64)
    corners = mesh.uvs[mesh.faces] * resolution
    for a, b, c in corners:
        lo = np.clip(np.floor(np.minimum(np.minimum(a, b), c)).astype(int), 0, resolution)
        hi = np.clip(np.ceil(np.maximum(np.maximum(a, b), c)).astype(int), 0, resolution)
        x, y = np.meshgrid(np.arange(lo[0], hi[0]) + 0.5, np.arange(lo[1], hi[1]) + 0.5)
        edges = [(p[0] - q[0]) * (y - q[1]) - (p[1] - q[1]) * (x - q[0]) for q, p in ((a, b), (b, c), (c, a))]
        area = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
        margin = 1e-9 * abs(area)
        inside = np.all([e * np.sign(area) > margin for e in edges], axis=0)
        counts[lo[1] : hi[1], lo[0] : hi[0]] += inside
    return int(np.count_nonzero(counts > 1))


def signed_uv_areas(mesh: Mesh) -> np.ndarray:
    """Twice the signed UV area of every triangle: positive where the map keeps the face's orientation."""
    a, b, c = (mesh.uvs[mesh.faces[:, k]] for k in range(3))
    return (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])


def spiral_ramp(turns: float = 1.6, rings: int = 6, steps: int = 120, pitch: float = 0.05) -> Mesh:
    """An annular ramp winding ``turns`` times about z, rising ``pitch`` per radian: every face normal lies
    within 10 degrees of +z, so one chart takes it all, and its projection onto the plane covers the part
    of the annulus where the turns lie over each other twice."""
    theta = np.linspace(0.0, 2.0 * np.pi * turns, steps + 1)
    radius = np.linspace(1.0, 2.0, rings + 1)
    t, r = np.meshgrid(theta, radius, indexing="ij")
    positions = np.stack([r * np.cos(t), r * np.sin(t), pitch * t], axis=-1).reshape(-1, 3)
    index = np.arange(positions.shape[0]).reshape(steps + 1, rings + 1)
    a, b, c, d = index[:-1, :-1], index[1:, :-1], index[1:, 1:], index[:-1, 1:]
    faces = np.concatenate([np.stack([a, d, b], -1).reshape(-1, 3), np.stack([b, d, c], -1).reshape(-1, 3)])
    return Mesh(positions, faces)


@pytest.mark.parametrize("preset", ["balanced", "fast"])
def test_a_chart_whose_map_would_overlap_itself_is_split(preset):
    ramp = spiral_ramp()
    normals = np.cross(*(ramp.positions[ramp.faces[:, k]] - ramp.positions[ramp.faces[:, 0]] for k in (1, 2)))
    assert (normals[:, 2] / np.linalg.norm(normals, axis=1)).min() > np.cos(np.radians(10))  # one normal cone
    result = unwrap(ramp, resolution=256, padding=2, preset=preset)
    assert result.charts >= 2  # one chart's projection would lie over itself where the turns overlap
    assert strictly_overlapping_samples(result.mesh, 256) == 0
    assert tangentkit.rasterize_uv(result.mesh.uvs, result.mesh.faces, 256, 256).overlaps == 0
    assert (signed_uv_areas(result.mesh) > 0).all()  # and no triangle folded over in the halves' maps


@pytest.mark.parametrize("preset", ["balanced", "fast"])
def test_blenders_suzanne_unwraps_without_overlapping_uvs(preset):
    # Blender's own Suzanne (tests/data/corpus): charts about the ears mapped over themselves before
    suzanne = tangentkit.load(Path(__file__).parent / "data" / "corpus" / "suzanne_split_normals.obj")
    result = unwrap(Mesh(suzanne.positions, suzanne.faces), resolution=512, padding=2, preset=preset)
    assert strictly_overlapping_samples(result.mesh, 512) == 0
    assert (signed_uv_areas(result.mesh) > 0).all()
    masks = chart_coverage(result.mesh, result.face_charts, 512)
    assert shared_texels(masks, 2) == 0


@pytest.mark.parametrize(("halving", "peeling"), [(0, 0), (0, 64)])
def test_a_chart_still_overlapping_after_every_round_is_cut_up_without_overlaps(monkeypatch, halving, peeling):
    from tangentkit import _charts

    # no halving: the ramp's chart is cut at its overlaps (peeling), or, with no rounds at all, into single faces
    monkeypatch.setattr(_charts, "_SPLIT_ROUNDS", halving)
    monkeypatch.setattr(_charts, "_PEEL_ROUNDS", peeling)
    ramp = spiral_ramp(steps=40, rings=2)
    result = unwrap(ramp, resolution=256, padding=1, preset="fast")
    assert result.charts == ramp.n_faces if peeling == 0 else 2 <= result.charts < ramp.n_faces
    assert strictly_overlapping_samples(result.mesh, 256) == 0 and (signed_uv_areas(result.mesh) > 0).all()


def test_connected_pieces_gives_each_disconnected_piece_of_a_chart_its_own_label():
    from tangentkit._overlap_kernels import connected_pieces

    # a strip of five faces, each joined to the next; chart 0 is faces 0, 1 and 4 (face 4 cut off by 2 and 3)
    adjacency = np.array([[1, -1, -1], [0, 2, -1], [1, 3, -1], [2, 4, -1], [3, -1, -1]], dtype=np.int64)
    chart = np.array([0, 0, 1, 1, 0], dtype=np.int64)
    count = connected_pieces(chart, adjacency, 2)
    assert count == 3 and chart.tolist() == [0, 0, 1, 1, 2]
    whole = np.array([0, 0, 0, 1, 1], dtype=np.int64)
    assert connected_pieces(whole, adjacency, 2) == 2 and whole.tolist() == [0, 0, 0, 1, 1]


@pytest.mark.parametrize("preset", ["fast", "quality"])
def test_vertices_apart_only_for_old_uvs_are_one_vertex_after_an_unwrap(preset):
    # a sphere as ZBrush writes it: every corner its own vertex (its own vt); the unwrap drops those UVs,
    # so it unwraps to the indexed sphere's layout, not to 1280 triangles that share no vertex
    positions, faces = icosphere(3)
    indexed = Mesh(positions, faces)
    soup = Mesh(positions[faces.reshape(-1)], np.arange(faces.size).reshape(-1, 3), uvs=np.random.default_rng(1).random((faces.size, 2)))
    a, b = (unwrap(m, resolution=256, padding=2, preset=preset) for m in (indexed, soup))
    assert b.mesh.n_vertices == a.mesh.n_vertices < faces.size
    # corner by corner (the vertices are numbered by their first corners, the indexed sphere's by its own order)
    np.testing.assert_array_equal(b.mesh.positions[b.mesh.faces], a.mesh.positions[a.mesh.faces])
    np.testing.assert_array_equal(b.mesh.uvs[b.mesh.faces], a.mesh.uvs[a.mesh.faces])
    np.testing.assert_array_equal(b.mesh.positions, soup.positions[b.vertex_map])
    # a corner whose normal (or colour) differs keeps its vertex: a hard edge stays hard
    normals = np.repeat(Mesh(positions, faces).face_normals(), 3, axis=0)  # flat shading: every corner its face's normal
    flat = unwrap(soup.replace(normals=normals), resolution=256, padding=2, preset=preset)
    assert flat.mesh.n_vertices == faces.size
    np.testing.assert_array_equal(flat.mesh.normals, normals[flat.vertex_map])
    colors = np.ones((faces.size, 4))
    colors[::3, 0] = 0.5  # one corner of every face another colour
    painted = unwrap(soup.replace(colors=colors), resolution=256, padding=2, preset=preset)
    assert a.mesh.n_vertices < painted.mesh.n_vertices
    np.testing.assert_array_equal(painted.mesh.colors, colors[painted.vertex_map])
    # keep_uvs keeps the vertices the UVs split
    kept = unwrap(soup, resolution=256, padding=2, keep_uvs=True)
    assert kept.mesh.n_vertices == faces.size
