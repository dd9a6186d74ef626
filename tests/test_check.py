import json

import numpy as np
import pytest
from shading_meshes import orthonormal_tangents, uv_sphere

import tangentkit as tk
from tangentkit.bump import bumped_normals
from tangentkit.cli.main import main

DEPTH, WIDTH, MAP = 0.3, 8.0, 128


@pytest.fixture(scope="module")
def scene():
    """A coarse sphere (the low mesh), and the bumped surface: a fine sphere whose normals are the
    procedural bump's N + a sin(b p), i.e. the analytic truth the map should reproduce."""
    low, tangents = uv_sphere(48, 24)
    high, _ = uv_sphere(192, 96)
    high = high.replace(normals=bumped_normals(high.positions, high.normals, depth=DEPTH, width=WIDTH), tangents=None)
    good = tk.procedural_bump(low, size=MAP, depth=DEPTH, width=WIDTH, tangents=tangents)
    return high, low, tangents, good


def check(scene, image, **options):
    high, low, tangents, _ = scene
    options.setdefault("size", 80)
    return tk.check_normal_map(high, low, image, tangents=tangents, **options)


def test_procedural_bump_of_a_sphere_passes_against_the_bumped_surface(scene):
    result = check(scene, scene[3])
    assert result.passed, result.summary()
    assert result.view_mean_angle < 1.0 and result.view_p95_angle < 3.0
    assert result.texel_mean_angle < 0.5 and result.texel_p95_angle < 1.5
    assert result.texel_coverage > 0.99 and result.texel_hits > 0.99
    # the bare low mesh is far off: the map is what makes it right
    assert result.plain_mean_angle > 8.0 and result.error_ratio < 0.1
    assert f"ratio {result.error_ratio:.2f})" in result.summary()
    assert result.compared_pixels > 4 * 0.4 * 80 * 80
    assert result.image_difference < 0.01


def broken_maps(scene):
    high, low, tangents, good = scene
    shifted, shifted_tangents = uv_sphere(48, 24, u_offset=0.13)
    return {
        "flipped green": good * [1, -1, 1] + [0, 1, 0],
        "rotated 90 degrees": np.rot90(good).copy(),
        "mirrored in u": good[:, ::-1].copy(),
        "another UV set": tk.procedural_bump(shifted, size=MAP, depth=DEPTH, width=WIDTH, tangents=shifted_tangents),
        "another tangent basis": tk.procedural_bump(low, size=MAP, depth=DEPTH, width=WIDTH, tangents=orthonormal_tangents(low)),
    }


@pytest.mark.parametrize("case", ["flipped green", "rotated 90 degrees", "mirrored in u", "another UV set", "another tangent basis"])
def test_broken_maps_fail(scene, case):
    result = check(scene, broken_maps(scene)[case])
    assert not result.passed
    # every measurement sees it, not just one
    assert result.view_mean_angle > 10 and result.texel_mean_angle > 10
    assert result.error_ratio > 1.0  # worse than no map at all
    assert any("view mean angle" in reason for reason in result.reasons)
    assert any("texel p95 angle" in reason for reason in result.reasons)
    assert result.summary().startswith("FAIL: view angle mean")


def test_the_green_convention_is_the_one_the_map_claims(scene):
    good = scene[3]
    directx = good * [1, -1, 1] + [0, 1, 0]
    assert check(scene, directx, y="-").passed
    assert not check(scene, good, y="-").passed


def test_thresholds_are_the_users(scene):
    strict = check(scene, scene[3], max_mean_angle=0.05, max_p95_angle=100, max_image_difference=1e-5)
    assert not strict.passed
    assert any(reason.startswith("view mean angle") and "> 0.05 deg" in reason for reason in strict.reasons)
    assert any(reason.startswith("image difference") for reason in strict.reasons)
    lenient = check(scene, broken_maps(scene)["flipped green"], max_mean_angle=90, max_p95_angle=90, max_error_ratio=10)
    assert lenient.passed
    assert lenient.thresholds == {"max_mean_angle": 90.0, "max_p95_angle": 90.0, "max_error_ratio": 10.0, "max_image_difference": None}


def test_views_as_cameras_and_panels(scene):
    high = scene[0]
    cameras = [tk.Camera.framing(high, direction=(1, 0, 0.2)), tk.Camera.framing(high, direction=(-1, 0.3, -0.2))]
    result = check(scene, scene[3], views=cameras, size=(40, 56))
    assert result.cameras == tuple(cameras)
    assert result.high.shape == result.mapped.shape == result.plain.shape == (2, 40, 56, 3)
    assert result.angles.shape == (2, 40, 56) and np.isnan(result.angles[:, 0, 0]).all()
    panels = result.panels()
    assert len(panels) == 2 and panels[0].shape[0] == 40 and panels[0].shape[1] > 4 * 56
    assert np.array_equal(panels[0][:, :56], result.high[0])


def write_scene(tmp_path, scene, image):
    high, low, _, _ = scene
    tk.save(high, tmp_path / "high.ply")
    tk.save(low, tmp_path / "low.glb")  # keeps the tangents (TANGENT), which the check then decodes with
    tk.write_image(tmp_path / "map.png", image, bits=16)
    return [str(tmp_path / name) for name in ("high.ply", "low.glb", "map.png")]


def test_cli_passes_writes_the_report_and_summarizes_last(tmp_path, scene, capsys):
    files = write_scene(tmp_path, scene, scene[3])
    report = tmp_path / "report"
    code = main(["check", *files, "--report", str(report), "--size", "64", "--views", "3"])
    lines = capsys.readouterr().out.strip().splitlines()
    assert code == 0, lines[-1]
    assert lines[-1].startswith("check PASS: view angle mean") and "texel angle mean" in lines[-1]
    for index in range(3):
        panel = tk.read_image(report / f"view_{index}.png")
        assert panel.shape[0] == 64 and panel.shape[1] > 4 * 64 and panel.shape[2] == 3
        # the first quarter is the high render: the sphere is lit in the middle, black in the corners
        assert panel[32, 32].mean() > 0.1 and np.allclose(panel[0, 0], 0)
    figures = json.loads((report / "report.json").read_text())
    assert figures["passed"] is True and figures["views"] == 3 and figures["view_mean_angle"] < 1.0
    assert tk.read_image(report / "texels.png").shape[0] == MAP


def test_cli_fails_with_exit_code_1(tmp_path, scene, capsys):
    files = write_scene(tmp_path, scene, scene[3] * [1, -1, 1] + [0, 1, 0])
    code = main(["check", *files, "--size", "48", "--views", "2"])
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert code == 1 and last.startswith("check FAIL:") and "view mean angle" in last


def test_cli_bad_input_exits_2(tmp_path, scene, capsys):
    files = write_scene(tmp_path, scene, scene[3])
    with pytest.raises(SystemExit) as exit_:  # inputs are checked by argparse, before any work
        main(["check", files[0], files[1], str(tmp_path / "missing.png")])
    assert exit_.value.code == 2
    assert "argument MAP: " in (err := capsys.readouterr().err) and "missing.png: no such file" in err
    tk.save(scene[1].replace(uvs=None, tangents=None), tmp_path / "nouv.ply")
    assert main(["check", files[0], str(tmp_path / "nouv.ply"), files[2]]) == 2
    assert "has no UVs" in capsys.readouterr().err
    (tmp_path / "file").write_text("x")
    assert main(["check", *files, "--report", str(tmp_path / "file")]) == 2
    assert "exists and is not a folder" in capsys.readouterr().err


@pytest.mark.parametrize(
    "options, message",
    [
        (dict(views=0), "views must be a positive integer or a sequence of Cameras, got 0"),
        (dict(views=["front"]), r"views must be a positive integer or a sequence of Cameras, got \['front'\]"),
        (dict(max_p95_angle=-1), "max_p95_angle must be a non-negative number, got -1"),
        (dict(max_image_difference="x"), "max_image_difference must be a non-negative number, got 'x'"),
        (dict(front=0, rear=0), r"front \+ rear must be positive"),
        (dict(y="DX"), r"y must be '\+' .* got 'DX'"),
        (dict(samples=0), "samples must be a positive integer"),
        (dict(material="shiny"), "material must be a tangentkit.Material, got str"),
        (dict(light="sun"), "light must be a tangentkit.Light, got str"),
    ],
)
def test_check_rejects_bad_options(scene, options, message):
    high, low, tangents, good = scene
    with pytest.raises(tk.OptionError, match=message):
        tk.check_normal_map(high, low, good, tangents=tangents, **options)


def test_check_rejects_bad_meshes_and_maps(scene):
    high, low, tangents, good = scene
    with pytest.raises(tk.MeshError, match="high must be a tangentkit.Mesh, got list"):
        tk.check_normal_map([], low, good)
    with pytest.raises(tk.MeshError, match="the low mesh has no UVs; a normal map needs them"):
        tk.check_normal_map(high, low.replace(uvs=None), good)
    with pytest.raises(tk.OptionError, match=r"image must be a numeric image of shape \(h, w, 3 or 4\), got float64 \(4, 4\)"):
        tk.check_normal_map(high, low, np.zeros((4, 4)), tangents=tangents)


def test_default_mikktspace_tangents_on_a_torus():
    # no tangents anywhere: the bump is encoded and the check decodes with MikkTSpace frames of the low mesh
    low = tk.torus(segments=32, rings=16)
    high = tk.torus(segments=128, rings=64)
    high = high.replace(normals=bumped_normals(high.positions, high.normals, depth=DEPTH, width=WIDTH))
    good = tk.procedural_bump(low, size=64, depth=DEPTH, width=WIDTH)
    assert tk.check_normal_map(high, low, good, size=64).passed
    other = tk.procedural_bump(low, size=64, depth=DEPTH, width=WIDTH, tangents=orthonormal_tangents(low))
    assert not tk.check_normal_map(high, low, other, size=64).passed


@pytest.mark.parametrize("mirror", [False, True])
def test_a_baked_map_passes_end_to_end(mirror):
    # the baker's map of the bumped torus (geometric bumps, UV charts, mirrored charts with w = -1)
    from tangentkit import scenes

    scene = scenes.bumped_torus(high_resolution=(240, 120), mirror=mirror)
    baked = tk.bake_normal_map(scene.high, scene.low, size=128).image
    result = tk.check_normal_map(scene.high, scene.low, baked, size=80)
    assert result.passed, result.summary()
    assert result.view_p95_angle < 3.0 and result.texel_p95_angle < 0.5
    flipped = tk.check_normal_map(scene.high, scene.low, baked * [1, -1, 1] + [0, 1, 0], size=80)
    assert not flipped.passed and flipped.view_mean_angle > 10


def test_an_object_space_bake_checks_in_object_space():
    # `bake --space object` then `check` read the map as tangent space: FAIL at 89.9 degrees on a sound map
    from tangentkit import scenes

    scene = scenes.bumped_torus(high_resolution=(240, 120), mirror=True)
    tangent = tk.check_normal_map(scene.high, scene.low, tk.bake_normal_map(scene.high, scene.low, size=128).image, size=80)
    mapped = tk.bake_normal_map(scene.high, scene.low, size=128, space="object").image
    result = tk.check_normal_map(scene.high, scene.low, mapped, size=80, space="object")
    assert result.passed, result.summary()
    assert result.texel_p95_angle < 0.5 and abs(result.view_mean_angle - tangent.view_mean_angle) < 0.2
    assert not tk.check_normal_map(scene.high, scene.low, mapped, size=80).passed  # as tangent space it is wrong
    with pytest.raises(tk.OptionError, match="space must be 'tangent' or 'object', got 'OBJECT'"):
        tk.check_normal_map(scene.high, scene.low, mapped, size=80, space="OBJECT")


def test_the_scale_bar_writes_the_value_of_each_tick_beside_it():
    from tangentkit._glyphs import text_mask

    from tangentkit.check import scale_bar

    bar = scale_bar(256, 30.0, marker=15.0)
    ink = (bar < 0.05).all(axis=2)
    strip = max(8, 256 // 16)
    tick = max(3, strip // 2)
    left = strip + tick + 2
    for value in (0, 10, 20, 30):  # labels drawn where they fit: each found at its tick's row
        mask = text_mask(f"{value}°")
        row = int(np.clip(round((1.0 - value / 30.0) * 255), 0, 255))
        top = int(np.clip(row - 3, 0, 256 - 7))
        assert np.array_equal(ink[top : top + 7, left : left + mask.shape[1]], mask), value
    # every glyph of the numbers differs from every other: the numbers can be read
    digits = [text_mask(str(d)) for d in range(10)]
    assert all(not np.array_equal(a, b) for i, a in enumerate(digits) for b in digits[i + 1 :])



@pytest.mark.parametrize("side", [1, 2, 6])
def test_cli_report_of_a_map_a_few_texels_high(tmp_path, scene, capsys, side):
    # a map lower than one glyph of the scale bar's numbers (7 rows) made the texel picture raise IndexError
    flat = np.broadcast_to(np.float32([0.5, 0.5, 1.0]), (side, side, 3)).copy()
    files = write_scene(tmp_path, scene, flat)
    report = tmp_path / "report"
    code = main(["check", *files, "--report", str(report), "--size", "16", "--views", "1"])
    out = capsys.readouterr().out
    assert code in (0, 1), out
    texels = tk.read_image(report / "texels.png")
    assert texels.shape[0] == side and texels.shape[1] > side
    assert (report / "report.json").is_file() and "view_0.png" in out


def test_cli_report_json_is_strict_json_when_figures_have_no_value(tmp_path, capsys):
    # a flat quad checked against itself: the bare low mesh has no error (ratio 0 / 0), and a 1x1 map whose
    # texel centre no chart covers has no texel angles: report.json wrote both as NaN, which is not JSON
    positions = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    quad = tk.Mesh(positions=positions, faces=np.array([[0, 1, 2], [0, 2, 3]]), normals=np.tile([0.0, 0.0, 1.0], (4, 1)), uvs=positions[:, :2] * 0.3)
    tk.save(quad, tmp_path / "quad.obj")
    tk.write_image(tmp_path / "map.png", np.float32([[[0.5, 0.5, 1.0]]]))
    report = tmp_path / "report"
    code = main(["check", str(tmp_path / "quad.obj"), str(tmp_path / "quad.obj"), str(tmp_path / "map.png"), "--report", str(report), "--size", "16", "--views", "4"])
    out = capsys.readouterr().out
    assert code in (0, 1)
    # no ratio to a bare low mesh that has no error: said in words, not printed as nan
    assert "(no map: mean 0.00 deg, below 1 deg: no ratio)" in out and "nan" not in out

    def refuse(constant):
        raise ValueError(f"report.json holds {constant}, which is not JSON")

    figures = json.loads((report / "report.json").read_text(), parse_constant=refuse)
    assert figures["texel_coverage"] == 0.0 and figures["texel_mean_angle"] is None and figures["texel_p95_angle"] is None
    assert figures["plain_mean_angle"] == 0.0 and figures["error_ratio"] is None
    assert isinstance(figures["passed"], bool) and isinstance(figures["compared_pixels"], int) and figures["compared_pixels"] > 0
