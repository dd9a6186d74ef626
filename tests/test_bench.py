"""tangentkit bench on tiny settings, --preset and --auto of tangentkit bake, and the adaptive baker.

The bench's own numbers (the full and --quick runs) are in the README and benchmarks/results/bench.txt;
here it runs on settings small enough for seconds, and only what closed forms guarantee is asserted.
"""

from __future__ import annotations

import csv
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import tangentkit as tk
from tangentkit.bake.adaptive import bake_adaptive, detail_texels
from tangentkit.bench import COLUMNS, Settings
from tangentkit.bench.scenes import detail_plane, texel_angles
from tangentkit.cli.main import main

TINY = Settings(
    tangent_grids=((24, 12), (48, 24), (96, 48)), torus_high=(120, 60), bake_sizes=(16, 32, 64), detail_size=32, detail_waves=24,
    detail_resolution=160, sample_counts=(1, 2, 4), auto_counts=(4,), reference_samples=8, ao_size=8, ao_rays=(16, 64),
    unwrap_grid=(16, 8), points=5000, repeat=1, blender_size=16, asset_size=16, asset_reference=4,
)


@pytest.fixture(scope="module")
def tiny_bench(tmp_path_factory):
    from tangentkit import bench

    out = tmp_path_factory.mktemp("bench")
    return bench.run(out=out, settings=TINY, peers=False), out


def _rows(out: Path, task: str, setting: str | None = None) -> list:
    with open(out / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    return [r for r in rows if r["task"] == task and (setting is None or r["setting"] == setting)]


def test_the_bench_writes_the_columns_plots_and_a_summary(tiny_bench):
    result, out = tiny_bench
    with open(out / "results.csv", newline="") as f:
        header = next(csv.reader(f))
    assert tuple(header) == COLUMNS
    assert {"task", "setting", "size", "seconds", "error_deg", "error_p99", "rays", "peak_mb", "ao_rms"} <= set(header)
    for name in ("error_vs_time.png", "time_vs_work.png"):
        image = tk.read_image(out / name)  # a real PNG, read back through OpenImageIO
        assert image.shape[0] > 100 and image.shape[1] > 100 and image.std() > 0.05
    text = (out / "summary.txt").read_text()
    assert "fitted slopes" in text and "presets" in text
    assert all(float(r["seconds"]) > 0 for r in _rows(out, "bake_size"))


def test_error_falls_with_triangles_and_with_map_size_against_the_closed_forms(tiny_bench):
    _, out = tiny_bench
    for method in ("mikktspace", "lengyel"):  # angle to the exact dP/du of the torus
        rows = _rows(out, "tangents", method)
        errors = [float(r["error_deg"]) for r in sorted(rows, key=lambda r: int(r["size"]))]
        assert len(errors) == 3 and errors[0] > errors[1] > errors[2] > 0
    rows = sorted(_rows(out, "bake_size", "1x1"), key=lambda r: int(r["size"]))  # decoded map vs the analytic normal
    errors = [float(r["error_deg"]) for r in rows]
    assert len(errors) == 3 and errors[0] > errors[1] > errors[2]
    # nested sample grids (1, 2, 4 per axis) against the converged bake
    errors = [float(_rows(out, "bake_samples", f"{n}x{n}")[0]["error_deg"]) for n in (1, 2, 4)]
    assert errors[0] > errors[1] > errors[2]
    ao = [float(r["ao_rms"]) for r in _rows(out, "ao")]
    assert max(ao) < 0.05  # the wedge's closed form is 1/2


def test_the_bench_reports_embree_the_fits_and_the_presets(tiny_bench):
    result, out = tiny_bench
    fractions = [float(r["outside_embree"]) for r in _rows(out, "bake_size", "1x1")]
    assert all(0.0 < f < 1.0 for f in fractions)
    assert _rows(out, "rays", "embreex raw") and _rows(out, "unwrap", "xatlas defaults")
    assert set(result.fits) >= {"tangents mikktspace", "bake, texels (1x1)", "bake, texels x samples (uniform)"}
    errors = {r["setting"]: float(r["error_deg"]) for r in result.rows if r["task"] == "bake_samples" and r["error_deg"] is not None}
    best = min(errors.values())
    for name, ratio in (("preview", 2.0), ("production", 1.2), ("hero", 1.0)):
        setting, _, error = result.presets[name]
        assert errors[setting] == error <= ratio * best * (1 + 1e-12)


def test_detail_texels_flags_a_checkerboard_but_not_a_linear_or_flat_field():
    mask = np.ones((16, 16), dtype=bool)
    flat = np.broadcast_to(np.array([0.5, 0.5, 1.0], np.float32), (16, 16, 3))
    assert not detail_texels(flat, mask).any()
    x = np.linspace(-0.3, 0.3, 16)
    normals = np.stack(np.broadcast_arrays(x[None, :], x[:, None] * 0.5, np.ones((16, 16))), axis=-1)
    normals /= np.linalg.norm(normals, axis=2, keepdims=True)
    assert not detail_texels((normals + 1) / 2, mask).any()  # a slope changing linearly: bilinear filtering reproduces it
    checker = normals.copy()
    checker[(np.add.outer(np.arange(16), np.arange(16)) % 2) == 1] = [0.2, 0.0, 0.98]
    assert detail_texels((checker + 1) / 2, mask).all()


@pytest.fixture(scope="module")
def half_detail():
    scene = detail_plane(waves=24, resolution=200)  # 0.75 periods per texel at 32 texels, in the left half only
    caster = tk.RayCaster(scene.high)
    options = {"front": scene.reach, "rear": scene.reach, "padding": 0, "caster": caster}
    reference = tk.bake(scene.high, scene.low, size=32, samples=16, **options)
    return scene, options, reference


def test_auto_reaches_uniform_supersampling_with_fewer_rays_where_half_the_map_has_detail(half_detail):
    scene, options, reference = half_detail
    mask = reference.mask
    uniform = tk.bake(scene.high, scene.low, size=32, samples=4, **options)
    adaptive = bake_adaptive(scene.high, scene.low, size=32, samples=4, **options)
    uniform_error = texel_angles(uniform.maps["normal"], reference.maps["normal"], mask).mean()
    auto_error = texel_angles(adaptive.result.maps["normal"], reference.maps["normal"], mask).mean()
    one = texel_angles(tk.bake(scene.high, scene.low, size=32, samples=1, **options).maps["normal"], reference.maps["normal"], mask).mean()
    assert one > 5 * uniform_error  # the detail is finer than a texel: one sample aliases
    assert auto_error <= 1.05 * uniform_error + 0.01
    assert adaptive.result.rays < 0.7 * uniform.rays  # both passes counted
    supersampled = adaptive.texel_samples > 1
    assert supersampled[:, :16].mean() > 0.9  # the detailed half (u < 1/2) ...
    assert not supersampled[:, 18:].any()  # ... and only the one-texel ring past its border


def test_per_texel_samples_give_each_texel_its_own_grid():
    square = tk.plane(segments=1, rings=1)
    per = np.ones((8, 8), dtype=np.int64)
    per[2, 3], per[5, 5] = 3, 2
    raster = tk.rasterize_uv(square.uvs, square.faces, 8, 8, samples=per)
    assert raster.samples == 3
    np.testing.assert_array_equal(raster.counts.reshape(8, 8), per**2)
    rows, cols = np.divmod(raster.texels, 8)
    points = np.einsum("kc,kcj->kj", raster.barycentrics, square.uvs[square.faces[raster.triangles]])
    inside = (rows == 2) & (cols == 3)
    expected = sorted((3 + (a + 0.5) / 3) / 8 for a in range(3))
    assert np.allclose(sorted(set(np.round(points[inside, 0], 12))), expected)
    uniform = tk.rasterize_uv(square.uvs, square.faces, 8, 8, samples=2)
    again = tk.rasterize_uv(square.uvs, square.faces, 8, 8, samples=np.full((8, 8), 2))
    np.testing.assert_array_equal(uniform.barycentrics, again.barycentrics)


@pytest.mark.parametrize(
    "samples, message",
    [(np.ones((4, 5), int), r"shape \(8, 8\), got \(4, 5\)"), (np.zeros((8, 8), int), ">= 1, got 0 at texel 0"),
     (np.ones((8, 8)), "must be integers, got dtype float64")],
)
def test_per_texel_samples_are_checked(samples, message):
    with pytest.raises(tk.OptionError, match=message):
        tk.rasterize_uv([[0, 0], [1, 0], [0, 1]], [[0, 1, 2]], 8, 8, samples=samples)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("bench_files")
    scene = detail_plane(waves=24, resolution=200)
    tk.save(scene.high, folder / "high.ply")
    tk.save(scene.low, folder / "low.obj")
    return folder, scene


def test_preset_sets_the_documented_samples_and_auto(files):
    from tangentkit.cli.bake import PRESETS, sampling
    from tangentkit.cli.main import build_parser

    folder, _ = files
    base = ["bake", str(folder / "high.ply"), str(folder / "low.obj"), "-o", "x.png", "--size", "8"]
    readme = (Path(__file__).parents[1] / "README.md").read_text()
    for name, preset in PRESETS.items():
        args = build_parser().parse_args(base + ["--preset", name])
        assert sampling(args) == (preset["samples"], preset["auto"])
        expected = f"--samples {preset['samples']}" + (" --auto" if preset["auto"] else "")
        assert re.search(rf"\| `--preset {name}` \| `{expected}` \|", readme), f"README's preset table does not say {name} = {expected}"
    assert sampling(build_parser().parse_args(base + ["--auto"])) == (4, True)
    assert sampling(build_parser().parse_args(base)) == (1, False)


def test_preset_with_samples_is_one_error_line(files, tmp_path, capsys):
    folder, _ = files
    code = main(["bake", str(folder / "high.ply"), str(folder / "low.obj"), "-o", str(tmp_path / "n.png"), "--size", "8",
                 "--preset", "hero", "--samples", "2"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "--preset hero sets the samples and --auto itself; drop --samples" in err
    assert not (tmp_path / "n.png").exists()


def test_bake_auto_on_the_command_line_supersamples_the_detailed_half(files, tmp_path, capsys):
    folder, scene = files
    code = main(["bake", str(folder / "high.ply"), str(folder / "low.obj"), "-o", str(tmp_path / "n.exr"), "--size", "32", "--auto",
                 "--samples", "4", "--front", str(scene.reach), "--rear", str(scene.reach)])
    out = capsys.readouterr().out
    assert code == 0, out
    fraction = float(re.search(r"--auto: ([0-9.]+)% of texels at 4x4 samples", out).group(1))
    assert 45.0 < fraction < 60.0  # the left half and a one-texel ring
    assert tk.read_image(tmp_path / "n.exr").shape == (32, 32, 3)


@pytest.mark.parametrize(
    "argv, message",
    [(["bench", "ONE"], "give both HIGH and LOW or neither, got 1 mesh(es)"),
     (["bench", "--size", "64"], "--size applies to a bench of HIGH and LOW")],
)
def test_bench_refuses_bad_arguments_in_one_line(files, tmp_path, capsys, argv, message):
    folder, _ = files
    argv = [str(folder / "low.obj") if a == "ONE" else a for a in argv] + ["--out", str(tmp_path / "b")]
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and message in err, err
    assert not (tmp_path / "b").exists()


def test_other_commands_do_not_import_the_bench():
    code = "import sys; from tangentkit.cli.main import build_parser; build_parser(); print('tangentkit.bench' in sys.modules)"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "False"


def test_the_adaptive_bakers_docstring_example_runs():
    import doctest

    import tangentkit.bake.adaptive as adaptive

    result = doctest.testmod(adaptive, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0 and result.failed == 0


def test_the_bench_of_an_asset_measures_its_own_samples_and_sizes(files, tmp_path):
    from tangentkit import bench

    folder, scene = files
    result = bench.run(tk.load(folder / "high.ply"), tk.load(folder / "low.obj"), out=tmp_path, size=32, settings=TINY)
    rows = {(r["task"], r["setting"], r["size"]): r for r in result.rows}
    one, two = rows[("bake_samples", "1x1", 32)], rows[("bake_samples", "2x2", 32)]
    assert one["error_deg"] > 2 * two["error_deg"] > 0  # against the asset's own converged (4x4) bake
    assert {("bake_size", "1x1", 8), ("bake_size", "1x1", 16), ("bake_size", "1x1", 32)} <= set(rows)
    assert (tmp_path / "results.csv").exists() and (tmp_path / "summary.txt").exists()


def test_bake_auto_says_each_warning_once_though_both_passes_raise_it(tmp_path, capsys):
    from shading_meshes import flat_quad

    quad = flat_quad()
    twice = tk.Mesh(np.vstack([quad.positions, quad.positions + [0, 0, 0.01]]), np.vstack([quad.faces, quad.faces + 4]),
                    normals=np.vstack([quad.normals, quad.normals]), uvs=np.vstack([quad.uvs, quad.uvs]))  # every UV twice
    tk.save(quad, tmp_path / "high.obj")
    tk.save(twice, tmp_path / "low.obj")
    code = main(["bake", str(tmp_path / "high.obj"), str(tmp_path / "low.obj"), "-o", str(tmp_path / "n.png"), "--size", "16",
                 "--auto", "--samples", "2", "--front", "0.1", "--rear", "0.1"])
    err = capsys.readouterr().err
    assert code == 0, err
    overlap = [line for line in err.splitlines() if "overlap" in line]
    assert len(overlap) == 1, err
