from pathlib import Path

import numpy as np
import pytest

import tangentkit as tk
from tangentkit.raster import rasterize_uv


def grid(n, jitter=0.0, rng=None):
    u, v = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n))
    uvs = np.column_stack([u.ravel(), v.ravel()])
    if jitter:
        inner = (uvs > 0) & (uvs < 1)
        uvs = uvs + np.where(inner, rng.uniform(-jitter, jitter, uvs.shape), 0.0)
    index = np.arange(n * n).reshape(n, n)
    a, b, c, d = index[:-1, :-1].ravel(), index[:-1, 1:].ravel(), index[1:, 1:].ravel(), index[1:, :-1].ravel()
    return uvs, np.vstack([np.column_stack([a, b, c]), np.column_stack([a, c, d])])


@pytest.mark.parametrize("samples", [1, 3])
def test_a_tiling_covers_every_sample_exactly_once(rng, samples):
    # a jittered grid whose texel centres fall on shared edges and vertices: the tie rule must give
    # each sample to exactly one triangle, with no overlaps and no holes
    uvs, faces = grid(9, jitter=0.02, rng=rng)
    raster = rasterize_uv(uvs, faces, 32, 32, samples=samples)
    assert raster.overlaps == 0
    assert np.all(raster.counts == samples * samples)
    assert not raster.conservative.any()


def test_edge_and_vertex_samples_are_not_double_counted():
    uvs, faces = grid(5)
    # scaled and shifted so that every grid line, diagonal and vertex passes through texel centres
    raster = rasterize_uv(uvs * 0.5 + 0.5 / 8, faces, 8, 8)
    assert raster.overlaps == 0
    assert raster.counts.max() == 1


def test_barycentrics_rebuild_the_texel_centre(rng):
    uvs = rng.random((30, 2))
    faces = np.array([[0, 1, 2]])
    raster = rasterize_uv(uvs, faces, 64, 48, samples=1)
    inside = ~raster.conservative
    rows, cols = np.divmod(raster.texels[inside], 48)
    centres = np.column_stack([(cols + 0.5) / 48, 1 - (rows + 0.5) / 64])
    rebuilt = np.einsum("kc,kcj->kj", raster.barycentrics[inside], uvs[faces[raster.triangles[inside]]])
    assert np.allclose(rebuilt, centres, atol=1e-12)
    assert np.all(raster.barycentrics >= -1e-12) and np.allclose(raster.barycentrics.sum(axis=1), 1.0)


def test_row_zero_is_the_top_of_the_image():
    # a triangle in the top strip of UV space (v near 1) covers only the first rows
    raster = rasterize_uv([[0, 0.9], [1, 0.9], [0.5, 1.0]], [[0, 1, 2]], 10, 10)
    rows = raster.texels // 10
    assert set(rows[~raster.conservative].tolist()) == {0}
    assert set(rows[raster.conservative].tolist()) <= {0, 1}  # row 1 touches the edge at v = 0.9


def test_sub_texel_triangle_still_gets_its_texel():
    # a triangle a tenth of a texel across, between texel centres
    uvs = np.array([[0.30, 0.30], [0.31, 0.30], [0.30, 0.31]])
    raster = rasterize_uv(uvs, [[0, 1, 2]], 4, 4)
    assert raster.conservative.tolist() == [True]
    assert raster.texels.tolist() == [2 * 4 + 1]  # u 0.3 -> column 1, v 0.3 -> row 2
    assert np.all(raster.barycentrics >= 0) and np.isclose(raster.barycentrics.sum(), 1.0)


def test_overlapping_triangles_are_counted():
    uvs = [[0, 0], [1, 0], [0, 1]]
    raster = rasterize_uv(uvs, [[0, 1, 2], [0, 1, 2]], 8, 8)
    assert raster.overlaps == int((raster.counts > 0).sum() - raster.conservative.sum())
    assert set(raster.triangles.tolist()) == {0}


def test_zero_uv_area_triangles_cover_nothing():
    raster = rasterize_uv([[0.1, 0.1], [0.5, 0.5], [0.9, 0.9]], [[0, 1, 2]], 16, 16)
    assert raster.texels.size == 0


@pytest.mark.parametrize("name, value", [("height", 0), ("width", -3), ("samples", 1.5)])
def test_sizes_must_be_positive_integers(name, value):
    args = {"height": 4, "width": 4, "samples": 1, name: value}
    with pytest.raises(tk.OptionError, match=f"{name} must be a positive integer, got {value!r}"):
        rasterize_uv([[0, 0], [1, 0], [0, 1]], [[0, 1, 2]], args["height"], args["width"], samples=args["samples"])


@pytest.mark.parametrize("samples", [1, "per texel"])
def test_bands_of_rows_give_the_one_band_result(rng, samples):
    """Rows rasterized in bands on several threads: every entry, weight and count exactly as in one band,
    for overlapping, sub-texel, zero-area and border triangles spread over band boundaries."""
    centres = rng.uniform(-0.05, 1.05, (300, 1, 2))
    uvs = (centres + rng.normal(0.0, 0.04, (300, 3, 2))).reshape(-1, 2)
    uvs[:9] = [[0.1, 0.1], [0.9, 0.12], [0.5, 0.9], [0.2, 0.2], [0.2, 0.2], [0.2, 0.2], [0.0, 0.5], [1.0, 0.5], [0.5, 0.5]]
    faces = np.arange(uvs.shape[0]).reshape(-1, 3)
    per = 1 if samples == 1 else rng.integers(1, 4, (257, 190))
    one = rasterize_uv(uvs, faces, 257, 190, samples=per, threads=1)
    assert one.overlaps > 0 and one.conservative.any() and one.texels.size > 10000
    for threads in (2, 3, 4):
        banded = rasterize_uv(uvs, faces, 257, 190, samples=per, threads=threads)
        assert banded.overlaps == one.overlaps
        for name in ("texels", "triangles", "barycentrics", "conservative", "counts"):
            assert np.array_equal(getattr(banded, name), getattr(one, name)), name


def test_threads_must_be_a_positive_integer():
    with pytest.raises(tk.TangentkitError, match="threads"):
        rasterize_uv([[0, 0], [1, 0], [0, 1]], [[0, 1, 2]], 4, 4, threads=0)


def _passes(tri, size, samples, exhaustive, window=(0, 0)):
    """The sample and conservative passes of a (size x size) grid, each row scanned over its span or exhaustively."""
    from tangentkit._raster_kernels import conservative_pass, sample_pass

    n = size * size
    owner = np.full(n * samples * samples, -1, dtype=np.int32)
    extra, distance = np.full(n, -1, dtype=np.int32), np.full(n, np.nan)
    top, left = window
    overlaps = sample_pass(tri, size, size, samples, np.full(n, samples, np.int32), owner, top, left, 0, size, exhaustive)
    conservative_pass(tri, size, size, samples * samples, owner, extra, distance, top, left, 0, size, exhaustive)
    return owner, extra, distance, overlaps


def _hard_triangles(rng, size):
    """Triangles in texel units that put the span scan's margins to the test: vertices on texel corners and
    centres (ties on every row), exactly and nearly horizontal edges, slivers, huge and far coordinates, and a
    tiling whose shared edges run through texel centres."""
    kinds = [
        rng.random((150, 3, 2)) * size,
        np.round(rng.random((150, 3, 2)) * size),  # on texel corners
        np.round(rng.random((150, 3, 2)) * size * 2) / 2,  # on corners and centres
        (rng.random((100, 3, 2)) - 0.5) * size * rng.choice([1.0, 10.0, 1e6], (100, 1, 1)) + size / 2,
    ]
    flat = rng.random((150, 3, 2)) * size
    flat[:, 1, 1] = flat[:, 0, 1] + rng.choice([0.0, 1e-12, 1e-300, -1e-9], 150)  # (nearly) horizontal edges
    flat[:50, 2] = flat[:50, 0] + rng.normal(0.0, 1e-6, (50, 2))  # slivers
    kinds.append(flat)
    step = size / 6
    corners = [(i * step, j * step) for j in range(7) for i in range(7)]
    tiling = [[corners[j * 7 + i], corners[j * 7 + i + 1], corners[(j + 1) * 7 + i + 1]] for j in range(6) for i in range(6)]
    tiling += [[corners[j * 7 + i], corners[(j + 1) * 7 + i + 1], corners[(j + 1) * 7 + i]] for j in range(6) for i in range(6)]
    kinds.append(np.array(tiling) + 0.5)  # every shared edge through texel centres
    return [np.ascontiguousarray(k, dtype=np.float64) for k in kinds]


@pytest.mark.parametrize("samples", [1, 2])
def test_the_span_scan_gives_the_exhaustive_scan_to_the_bit(rng, samples):
    """Each row of a triangle is scanned only near its edges (the rest taken or skipped by margins on its
    crossings): every owner, conservative owner, distance and overlap count is the exhaustive scan's."""
    for size in (37, 96):
        for tri in _hard_triangles(rng, size):
            for window in ((0, 0), (5, 11)):
                fast, full = _passes(tri, size, samples, False, window), _passes(tri, size, samples, True, window)
                assert fast[3] == full[3]
                assert np.array_equal(fast[0], full[0]) and np.array_equal(fast[1], full[1])
                assert np.array_equal(fast[2], full[2], equal_nan=True)
    # and a real layout: Blender's Suzanne as its exporter wrote it (its own UVs)
    mesh = tk.load(Path(__file__).parent / "data" / "corpus" / "suzanne_split_normals.obj")
    tri = np.ascontiguousarray(np.stack([mesh.uvs[:, 0] * 256, (1 - mesh.uvs[:, 1]) * 256], axis=1)[mesh.faces])
    fast, full = _passes(tri, 256, samples, False), _passes(tri, 256, samples, True)
    assert (full[0] >= 0).sum() > 10000 and (full[1] >= 0).any()  # coverage, and conservative entries
    assert all(np.array_equal(a, b, equal_nan=True) for a, b in zip(fast[:3], full[:3])) and fast[3] == full[3]


def test_compacting_whole_rows_of_centres_gives_the_general_compaction_to_the_bit(rng):
    """One sample per texel over whole rows takes a row-by-row compaction; texel ranges that start or end
    inside a row take the general one: the same entries, weights and flags."""
    from tangentkit._raster_kernels import compact, count_entries

    size = 96
    kinds = set()
    for tri in _hard_triangles(rng, size):
        owner, extra, _, _ = _passes(tri, size, 1, True)
        counts = np.empty(size * size, dtype=np.int32)
        total = count_entries(owner, 1, extra, counts, 0, size * size)
        assert total > 0
        outputs = []
        for cuts in ((0, size * size), (0, 37, 4000, size * size)):  # whole rows; then ranges cut inside rows
            out = (np.empty(total, np.int64), np.empty(total, np.int64), np.empty((total, 3)), np.empty(total, np.bool_))
            start = 0
            for a, b in zip(cuts[:-1], cuts[1:]):
                compact(tri, owner, 1, np.ones(size * size, np.int32), size, extra, counts, 0, 0, a, b, start, *out)
                start += int(counts[a:b].sum())
            outputs.append(out)
        assert all(np.array_equal(x, y) for x, y in zip(*outputs))
        kinds |= set(outputs[0][3].tolist())
    assert kinds == {False, True}  # sample entries and conservative ones
