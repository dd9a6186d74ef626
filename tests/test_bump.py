import numpy as np
import pytest
from shading_meshes import flat_quad, quad_tangents

import tangentkit as tk
from tangentkit.bump import bumped_normals, color_mipmaps, toksvig_shininess
from tangentkit.cli.main import main


def decode(image):
    return 2.0 * np.asarray(image, dtype=np.float64) - 1.0


def expected_normals(dz_dcol, dz_drow):
    """n = normalize(-dz/du, -dz/dv, 1) with u along columns and v up (v = -row)."""
    n = np.stack([-dz_dcol, dz_drow, np.ones_like(dz_dcol)], axis=2)
    return n / np.linalg.norm(n, axis=2, keepdims=True)


def test_central_differences_of_a_sine_match_the_closed_form():
    # h = sin(wx col) sin(wy row): the central difference of sin(w x) is cos(w x) sin(w), exactly
    h, w, s = 32, 48, 3.0
    wx, wy = 2 * np.pi / 48 * 3, 2 * np.pi / 32 * 2  # whole periods: wrap is seamless
    rows, cols = np.indices((h, w))
    height = np.sin(wx * cols) * np.sin(wy * rows)
    image = tk.height_to_normal(height, strength=s, method="central")
    dz_dcol = s * np.cos(wx * cols) * np.sin(wx) * np.sin(wy * rows)
    dz_drow = s * np.sin(wx * cols) * np.cos(wy * rows) * np.sin(wy)
    assert np.abs(decode(image) - expected_normals(dz_dcol, dz_drow)).max() < 1e-6


def test_sobel_smooths_across_by_cos_squared_half_frequency():
    h, w, s = 32, 48, 2.0
    wx, wy = 2 * np.pi / 48 * 3, 2 * np.pi / 32 * 2
    rows, cols = np.indices((h, w))
    height = np.sin(wx * cols) * np.sin(wy * rows)
    image = tk.height_to_normal(height, strength=s, method="sobel")
    # [1, 2, 1] / 4 across a sine of frequency w multiplies it by (2 + 2 cos w) / 4 = cos^2(w / 2)
    dz_dcol = s * np.cos(wx * cols) * np.sin(wx) * np.sin(wy * rows) * np.cos(wy / 2) ** 2
    dz_drow = s * np.sin(wx * cols) * np.cos(wy * rows) * np.sin(wy) * np.cos(wx / 2) ** 2
    assert np.abs(decode(image) - expected_normals(dz_dcol, dz_drow)).max() < 1e-6


def test_height_map_normals_approach_the_analytic_surface():
    # z = s * A sin(2 pi col / P): analytic slope s A (2 pi / P) cos(...); the stencils err by O(w^2)
    period, amplitude, s = 64, 0.5, 4.0
    cols = np.arange(256)
    height = np.tile(amplitude * np.sin(2 * np.pi * cols / period), (8, 1))
    slope = s * amplitude * 2 * np.pi / period * np.cos(2 * np.pi * cols / period)
    truth = expected_normals(np.tile(slope, (8, 1)), np.zeros((8, 256)))
    for method in ("central", "sobel"):
        n = decode(tk.height_to_normal(height, strength=s, method=method))
        angle = np.degrees(np.arccos(np.clip(np.sum(n * truth, axis=2), -1, 1)))
        # relative slope error 1 - sin(w)/w ~ w^2/6 = 1.6e-3 of a slope of at most 0.2: under 0.03 deg
        assert angle.max() < 0.03


def test_borders_wrap_or_clamp():
    ramp = np.tile(np.arange(8.0), (3, 1))
    clamp = decode(tk.height_to_normal(ramp, boundary="clamp", method="central"))
    wrap = decode(tk.height_to_normal(ramp, boundary="wrap", method="central"))
    slope = lambda n: -n[..., 0] / n[..., 2]  # noqa: E731
    assert np.allclose(slope(clamp)[:, 1:-1], 1.0) and np.allclose(slope(clamp)[:, [0, -1]], 0.5)
    assert np.allclose(slope(wrap)[:, 0], (1 - 7) / 2) and np.allclose(slope(wrap)[:, -1], (0 - 6) / 2)


def test_green_convention_strength_and_photo_luminance():
    rng = np.random.default_rng(5)
    grey = rng.random((16, 16)).astype(np.float32)
    plus = tk.height_to_normal(grey, strength=2.0)
    minus = tk.height_to_normal(grey, strength=2.0, y="-")
    assert np.allclose(plus[..., [0, 2]], minus[..., [0, 2]]) and np.allclose(plus[..., 1], 1 - minus[..., 1], atol=1e-6)
    photo = np.repeat(grey[:, :, None], 3, axis=2)  # luminance of a grey photo is the grey level
    assert np.allclose(tk.height_to_normal(photo, strength=2.0), plus, atol=1e-6)
    # doubling strength doubles the slope
    n1, n2 = decode(plus), decode(tk.height_to_normal(grey * 2, strength=1.0))
    assert np.allclose(n1, n2, atol=1e-6)


@pytest.mark.parametrize(
    "options, message",
    [
        (dict(strength=np.nan), "strength must be finite, got nan"),
        (dict(strength="a"), "strength must be a number, got 'a'"),
        (dict(boundary="mirror"), "boundary must be 'wrap' or 'clamp', got 'mirror'"),
        (dict(method="prewitt"), "method must be 'sobel' or 'central', got 'prewitt'"),
        (dict(y="up"), r"y must be '\+' .* got 'up'"),
    ],
)
def test_height_to_normal_rejects_bad_options(options, message):
    with pytest.raises(tk.OptionError, match=message):
        tk.height_to_normal(np.zeros((4, 4)), **options)


def test_height_to_normal_rejects_bad_images():
    with pytest.raises(tk.OptionError, match=r"height must be a numeric image of shape \(h, w, 1 or 2 or 3 or 4\), got float64 \(4, 4, 5\)"):
        tk.height_to_normal(np.zeros((4, 4, 5)))
    with pytest.raises(tk.OptionError, match="height contains NaN or Inf"):
        tk.height_to_normal(np.full((4, 4), np.inf))


def test_mip_chain_sizes_renormalizes_and_keeps_lost_length():
    angle = np.radians(30)
    rows, cols = np.indices((12, 20))
    sign = np.where((rows + cols) % 2 == 0, 1.0, -1.0)
    c = np.stack([sign * np.sin(angle), np.zeros_like(sign), np.full_like(sign, np.cos(angle))], axis=2)
    chain = tk.normal_mipmaps((c + 1) / 2)
    assert [level.shape[:2] for level in chain.levels] == [(12, 20), (6, 10), (3, 5), (1, 2), (1, 1)]
    for level, length in zip(chain.levels[1:], chain.lengths[1:]):
        assert np.allclose(np.linalg.norm(decode(level), axis=2), 1.0, atol=1e-6)
    # 2x2 blocks hold two of each tilt: the average is cos(angle) long and points along +z
    assert np.allclose(chain.lengths[1], np.cos(angle), atol=1e-6)
    assert np.allclose(decode(chain.levels[1]), [0, 0, 1], atol=1e-6)
    assert np.array_equal(chain.levels[0], ((c + 1) / 2).astype(np.float32))
    assert len(tk.normal_mipmaps((c + 1) / 2, levels=2)) == 2
    gloss = chain.gloss(16.0)
    f = np.cos(angle) / (np.cos(angle) + 16.0 * (1 - np.cos(angle)))
    assert np.allclose(gloss[0], 1.0) and np.allclose(gloss[1], f, atol=1e-6) and gloss[1].shape == (6, 10)
    with pytest.raises(tk.OptionError, match="shininess must be a non-negative number, got -1.0"):
        chain.gloss(-1)


def test_box_filter_keeps_the_mean_on_odd_sizes():
    image = np.random.default_rng(3).random((7, 5, 3)).astype(np.float32)
    for level in color_mipmaps(image)[1:]:
        assert np.allclose(level.mean(axis=(0, 1)), image.mean(axis=(0, 1)), atol=1e-5)


def test_toksvig_factor_by_hand():
    exponent, scale = toksvig_shininess(np.array([1.0, 0.9]), 30.0)
    f = 0.9 / (0.9 + 30 * 0.1)
    assert np.allclose(exponent, [30.0, f * 30]) and np.allclose(scale, [1.0, (1 + f * 30) / 31])


def test_procedural_bump_of_a_quad_decodes_to_the_perturbed_normal():
    depth, width, size = 0.3, 5.0, 16
    image = tk.procedural_bump(flat_quad(), size=size, depth=depth, width=width, tangents=quad_tangents(), samples=1)
    rows, cols = np.indices((size, size))
    u, v = (cols + 0.5) / size, 1 - (rows + 0.5) / size
    points = np.stack([2 * u - 1, 2 * v - 1, np.zeros_like(u)], axis=2)  # the quad spans [-1, 1]^2
    target = np.array([0.0, 0.0, 1.0]) + depth * np.sin(width * points)
    target /= np.linalg.norm(target, axis=2, keepdims=True)
    # frame T = +x, B = +y, N = +z: the coefficients are the normal itself
    assert np.abs(decode(image) - target).max() < 1e-6
    minus = tk.procedural_bump(flat_quad(), size=size, depth=depth, width=width, tangents=quad_tangents(), samples=1, y="-")
    assert np.allclose(decode(minus)[..., 1], -target[..., 1], atol=1e-6)


def test_procedural_bump_pads_charts_and_leaves_the_rest_flat():
    # one triangle covering the lower-left half of UV space
    mesh = tk.Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]], normals=[[0, 0, 1]] * 3, uvs=[[0, 0], [1, 0], [0, 1]])
    image = tk.procedural_bump(mesh, size=32, depth=0.5, width=3.0, tangents=np.tile([1.0, 0, 0, 1], (3, 1)), padding=2, samples=1)
    rows, cols = np.indices((32, 32))
    distance = (cols + 0.5) + (31 - rows + 0.5) - 32  # texels beyond the diagonal u + v = 1
    flat = np.all(np.abs(image - [0.5, 0.5, 1.0]) < 1e-6, axis=2)
    assert not flat[distance < -1].any()  # inside: bumped
    assert flat[distance > 4].all()  # far outside: untouched
    assert (~flat[(distance > 0) & (distance < 2)]).all()  # just outside: padded


def test_procedural_bump_rejects_bad_input():
    quad = flat_quad()
    with pytest.raises(tk.MeshError, match="has no UVs; a normal map needs them"):
        tk.procedural_bump(quad.replace(uvs=None), tangents=quad_tangents())
    with pytest.raises(tk.OptionError, match=r"size must be a positive integer or \(height, width\), got -3"):
        tk.procedural_bump(quad, size=-3, tangents=quad_tangents())
    with pytest.raises(tk.OptionError, match="samples must be a positive integer, got 0"):
        tk.procedural_bump(quad, samples=0, tangents=quad_tangents())
    with pytest.raises(tk.OptionError, match="padding must be a non-negative integer, got -1"):
        tk.procedural_bump(quad, padding=-1, tangents=quad_tangents())
    with pytest.raises(tk.OptionError, match="depth must be finite"):
        tk.procedural_bump(quad, depth=np.inf, tangents=quad_tangents())
    with pytest.raises(tk.MeshError, match="procedural_bump needs a tangentkit.Mesh, got str"):
        tk.procedural_bump("mesh.obj")


def test_height2normal_cli_writes_the_map(tmp_path, capsys):
    rows, cols = np.indices((16, 24))
    height = (0.5 + 0.4 * np.sin(2 * np.pi * cols / 24) * np.cos(2 * np.pi * rows / 16)).astype(np.float32)
    tk.write_image(tmp_path / "height.png", height, bits=16)
    out = tmp_path / "normal.png"
    assert main(["height2normal", str(tmp_path / "height.png"), "-o", str(out), "--strength", "3", "--clamp", "--y", "-"]) == 0
    written = tk.read_image(out)
    expected = tk.height_to_normal(tk.read_image(tmp_path / "height.png"), strength=3, boundary="clamp", y="-")
    assert written.shape == (16, 24, 3) and np.abs(written - expected).max() <= 0.6 / 65535 + 1e-7
    assert capsys.readouterr().out.strip().splitlines()[-1].startswith(f"height2normal: wrote {out}")
    with pytest.raises(SystemExit) as exit_:  # an argparse error: the input is checked before any work
        main(["height2normal", str(tmp_path / "missing.png"), "-o", str(out)])
    assert exit_.value.code == 2


def test_bump_cli_writes_the_map(tmp_path):
    tk.save(flat_quad(), tmp_path / "quad.obj")
    out = tmp_path / "bump.png"
    code = main(["bump", str(tmp_path / "quad.obj"), "-o", str(out), "--size", "16", "--depth", "0.3", "--width", "5", "--tangents", "lengyel", "--samples", "1"])
    assert code == 0
    expected = tk.procedural_bump(flat_quad(), size=16, depth=0.3, width=5.0, tangents=quad_tangents(), samples=1)
    assert np.abs(tk.read_image(out) - expected).max() <= 0.6 / 65535 + 1e-7


@pytest.mark.parametrize("strength", [1e308, -1e308, 1e200])
def test_height_to_normal_of_a_huge_strength_is_finite_and_the_limit_of_steep_slopes(strength):
    """As strength grows, n -> (-sign(s) d_col, sign(s) d_row, 0) / |d|: every slope becomes a wall."""
    rows, cols = np.indices((8, 8))
    ramp = (0.1 * cols).astype(np.float64)  # d_col = 0.1 everywhere inside, d_row = 0
    image = tk.height_to_normal(ramp, strength=strength, boundary="clamp", method="central")
    assert np.isfinite(image).all()
    n = 2.0 * image[2:-2, 2:-2].astype(np.float64) - 1.0
    assert np.allclose(n, [-np.sign(strength), 0.0, 0.0], atol=1e-6)


def test_height_to_normal_scaling_changes_nothing_for_moderate_strengths():
    rng = np.random.default_rng(7)
    height = rng.random((12, 10))
    strength = 30.0  # steep (|s| d > 1) at many texels: the scaled path, against the plain formula
    d_col = (np.pad(height, 1, mode="wrap")[1:-1, 2:] - np.pad(height, 1, mode="wrap")[1:-1, :-2]) / 2.0
    d_row = (np.pad(height, 1, mode="wrap")[2:, 1:-1] - np.pad(height, 1, mode="wrap")[:-2, 1:-1]) / 2.0
    plain = np.stack([-strength * d_col, strength * d_row, np.ones_like(d_col)], axis=2)
    plain /= np.linalg.norm(plain, axis=2, keepdims=True)
    got = 2.0 * tk.height_to_normal(height, strength=strength, method="central").astype(np.float64) - 1.0
    assert np.abs(got - plain).max() < 1e-6


def test_procedural_bump_of_a_huge_depth_is_finite_and_tends_to_the_sine_direction():
    quad = flat_quad()
    image = tk.procedural_bump(quad, size=8, depth=1e308, width=5.0, tangents=quad_tangents(), samples=1, padding=0)
    assert np.isfinite(image).all()
    n = bumped_normals([[0.3, 0.6, 0.0]], [[0.0, 0.0, 1.0]], depth=1e308, width=5.0)
    expected = np.array([np.sin(1.5), np.sin(3.0), 0.0])
    assert np.allclose(n[0], expected / np.linalg.norm(expected), atol=1e-12)


def test_bump_and_height2normal_cli_refuse_out_of_range_options_by_name(tmp_path, capsys):
    tk.save(flat_quad(), tmp_path / "quad.obj")
    cases = [
        (["bump", str(tmp_path / "quad.obj"), "-o", str(tmp_path / "b.png"), "--size", "0"], "argument --size: must be an integer from 1 to 16384, got '0'"),
        (["bump", str(tmp_path / "quad.obj"), "-o", str(tmp_path / "b.png"), "--depth", "1e309"], "argument --depth: must be a number in [0, 1e+06], got '1e309'"),
        (["bump", str(tmp_path / "quad.obj"), "-o", str(tmp_path / "b.png"), "--width", "0"], "argument --width: must be a number in (0, 1e+06], got '0'"),
        (["bump", str(tmp_path), "-o", str(tmp_path / "b.png")], f"argument MESH: {tmp_path}: is a folder, not a file"),
        (["height2normal", str(tmp_path / "quad.obj"), "-o", str(tmp_path / "n.png"), "--strength", "nan"], "argument --strength: must be a number in [-1e+06, 1e+06], got 'nan'"),
    ]
    for argv, message in cases:
        with pytest.raises(SystemExit) as exit_:
            main(argv)
        assert exit_.value.code == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and message in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["quad.obj"]
