"""The command line as a new user meets it: ranges named in one line, warnings in one line, bars on a terminal.

Everything runs ``tangentkit.cli.main.main`` in-process except the progress bar test, which starts the
installed command under a pseudo-terminal.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from shading_meshes import flat_quad

import tangentkit as tk
from tangentkit.cli.main import main
from tangentkit.scenes import bumped_torus

COMMAND = shutil.which("tangentkit") or str(Path(sys.executable).with_name("tangentkit"))


@pytest.fixture(scope="module")
def torus(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cli_meshes")
    scene = bumped_torus(high_resolution=(60, 30), low_resolution=(16, 8))
    tk.save(scene.low, folder / "low.obj")
    tk.save(scene.high, folder / "high.ply")
    return folder


def _one_error(capsys, argv, message):
    """An error: exit code 2 (argparse's SystemExit for options and inputs, main's return value for the rest)."""
    try:
        code = main(argv)
    except SystemExit as exit_:
        code = exit_.code
    captured = capsys.readouterr()
    assert code == 2, captured
    # the documented first-run notice (numba's cache still empty for a kernel the command runs) is not the error
    err = "".join(line for line in captured.err.splitlines(keepends=True) if "first run: compiling the numba kernels" not in line)
    assert err.count("\n") == 1, captured.err
    assert message in err, captured.err
    return err


@pytest.mark.parametrize(
    "options, message",
    [
        (["--fov", "0"], "argument --fov: must be a number in (0, 180), got '0'"),
        (["--fov", "nan"], "argument --fov: must be a number in (0, 180), got 'nan'"),
        (["--elevation", "inf"], "argument --elevation: must be a number in [-90, 90], got 'inf'"),
        (["--size", "0"], "argument --size: must be an integer from 1 to 16384, got '0'"),
        (["--samples", "1.5"], "argument --samples: must be an integer from 1 to 16, got '1.5'"),
    ],
)
def test_render_refuses_an_out_of_range_option_by_name_before_any_work(torus, tmp_path, capsys, options, message):
    _one_error(capsys, ["render", str(torus / "low.obj"), "-o", str(tmp_path / "r.png"), *options], message)
    assert list(tmp_path.iterdir()) == []


def test_a_folder_given_as_input_is_called_a_folder(tmp_path, capsys):
    _one_error(capsys, ["render", str(tmp_path), "-o", str(tmp_path / "r.png")], f"argument MESH: {tmp_path}: is a folder, not a file")
    _one_error(capsys, ["tangents", str(tmp_path / "missing.obj"), "-o", str(tmp_path / "t.glb")], "missing.obj: no such file")


def test_check_refuses_out_of_range_thresholds(torus, tmp_path, capsys):
    tk.write_image(tmp_path / "map.png", np.full((8, 8, 3), 0.5, np.float32))
    base = ["check", str(torus / "high.ply"), str(torus / "low.obj"), str(tmp_path / "map.png")]
    _one_error(capsys, base + ["--views", "0"], "argument --views: must be an integer from 1 to 64, got '0'")
    _one_error(capsys, base + ["--max-p95-angle", "-1"], "argument --max-p95-angle: must be a number in (0, 180], got '-1'")
    _one_error(capsys, base + ["--front", "-0.1"], "argument --front: must be a finite number >= 0, got '-0.1'")


def test_two_outputs_of_bake_at_one_path_are_refused_and_nothing_is_written(torus, tmp_path, capsys):
    out = tmp_path / "same.png"
    _one_error(capsys, ["bake", str(torus / "high.ply"), str(torus / "low.obj"), "-o", str(out), "--size", "16", "--miss-map", str(out)], f"the normal map and --miss-map would both write {out}")
    assert list(tmp_path.iterdir()) == []



def test_tga_and_jpeg_outputs_are_8_bit_without_bits_and_16_is_refused_before_any_work(torus, tmp_path, capsys):
    # --bits defaulted to 16, so `-o map.jpg` without --bits baked the whole map and then failed to write it
    import OpenImageIO as oiio

    high, low = str(torus / "high.ply"), str(torus / "low.obj")
    tk.write_image(tmp_path / "height.png", np.linspace(0, 1, 64, dtype=np.float32).reshape(8, 8, 1))
    runs = {
        "map.jpg": ["bake", high, low, "-o", str(tmp_path / "map.jpg"), "--size", "16"],
        "map.tga": ["bake", high, low, "-o", str(tmp_path / "map.tga"), "--size", "16", "--maps", "normal,height"],
        "bump.jpg": ["bump", low, "-o", str(tmp_path / "bump.jpg"), "--size", "16"],
        "normal.tga": ["height2normal", str(tmp_path / "height.png"), "-o", str(tmp_path / "normal.tga")],
    }
    for name, argv in runs.items():
        assert main(argv) == 0, capsys.readouterr()
        capsys.readouterr()
        spec = oiio.ImageInput.open(str(tmp_path / name))
        assert spec.spec().format == oiio.UINT8 and spec.spec().width == (16 if name != "normal.tga" else 8), name
        spec.close()
    assert (tmp_path / "map_height.tga").is_file()
    before = sorted(p.name for p in tmp_path.iterdir())
    for argv in (
        ["bake", high, low, "-o", str(tmp_path / "other.jpg"), "--size", "16", "--bits", "16"],
        ["bump", low, "-o", str(tmp_path / "other.tga"), "--size", "16", "--bits", "16"],
        ["height2normal", str(tmp_path / "height.png"), "-o", str(tmp_path / "other.jpg"), "--bits", "16"],
    ):
        _one_error(capsys, argv, "files are 8 bit here, got bits=16")
    assert sorted(p.name for p in tmp_path.iterdir()) == before
    # PNG keeps its 16-bit default
    assert main(["height2normal", str(tmp_path / "height.png"), "-o", str(tmp_path / "normal.png")]) == 0
    spec = oiio.ImageInput.open(str(tmp_path / "normal.png"))
    assert spec.spec().format == oiio.UINT16
    spec.close()



def _unwritable_folder(tmp_path):
    """A folder in which no file can be made: read-only for a user; /proc (no new files) for root, whom
    permissions do not stop."""
    if os.geteuid() != 0:
        folder = tmp_path / "read-only"
        folder.mkdir()
        folder.chmod(0o500)
        return folder
    assert Path("/proc").is_dir()
    return Path("/proc")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the unwritable folder is Linux's /proc for root")
def test_an_output_in_an_unwritable_folder_is_named_not_its_temporary(torus, tmp_path, capsys):
    # the message named the hidden temporary ("No such file or directory: /proc/.map.0y1bq8pt.png"); a glTF
    # output's named its path twice
    folder = _unwritable_folder(tmp_path)
    tk.write_image(tmp_path / "height.png", np.zeros((4, 4, 1), np.float32))
    runs = [
        ["bake", str(torus / "high.ply"), str(torus / "low.obj"), "-o", str(folder / "map.png"), "--size", "8"],
        ["tangents", str(torus / "low.obj"), "-o", str(folder / "low.glb")],
        ["unwrap", str(torus / "low.obj"), "-o", str(folder / "low.obj")],
        ["height2normal", str(tmp_path / "height.png"), "-o", str(folder / "normal.png")],
    ]
    try:
        for argv in runs:
            output = argv[argv.index("-o") + 1]
            err = _one_error(capsys, argv, f"error: cannot write {output}: ")
            assert f"{output}: cannot write" not in err and f"{folder}/." not in err, err
            assert not Path(output).exists()
    finally:
        if folder != Path("/proc"):
            folder.chmod(0o700)



def test_a_bake_or_bump_whose_uvs_miss_the_map_is_refused_and_the_library_warns(tmp_path, capsys):
    # a low mesh whose UVs lie in the next tile (u, v in 1..2: a UDIM tile, or charts moved by one) baked
    # 0 texels and wrote a map of background alone, exit 0, without a word
    positions = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    quad = tk.Mesh(positions=positions, faces=np.array([[0, 1, 2], [0, 2, 3]]), uvs=positions[:, :2] + 1.0)
    tk.save(quad, tmp_path / "tile.obj")
    _one_error(
        capsys, ["bake", str(tmp_path / "tile.obj"), str(tmp_path / "tile.obj"), "-o", str(tmp_path / "map.png"), "--size", "16", "--glb", str(tmp_path / "m.glb")],
        "tile.obj: no texel of the 16x16 map lies in the low mesh's UV charts (its UVs span u 1 to 2, v 1 to 2; the map is the square 0 to 1); nothing written",
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tile.obj"]
    with pytest.warns(tk.EmptyMapWarning, match="no texel of the 8x8 map lies in the low mesh's UV charts .*: the maps hold their background only"):
        result = tk.bake_normal_map(quad, quad, size=8)
    assert result.texels == 0
    # the procedural bump of such a mesh: the same refusal, and the library's warning
    _one_error(
        capsys, ["bump", str(tmp_path / "tile.obj"), "-o", str(tmp_path / "bump.png"), "--size", "16"],
        "tile.obj: no texel of the 16x16 map lies in the mesh's UV charts (its UVs span u 1 to 2, v 1 to 2; the map is the square 0 to 1); nothing written",
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tile.obj"]
    with pytest.warns(tk.EmptyMapWarning, match="no texel of the 8x8 map lies in the mesh's UV charts .*: the map is flat"):
        image = tk.procedural_bump(quad.replace(normals=np.tile([0.0, 0.0, 1.0], (4, 1))), size=8)
    assert np.allclose(image, [0.5, 0.5, 1.0])



def test_unwrap_refuses_an_stl_output_which_would_keep_none_of_its_uvs(torus, tmp_path, capsys):
    # `unwrap IN -o OUT.stl` unwrapped, wrote a triangle soup without UVs and exited 0
    _one_error(capsys, ["unwrap", str(torus / "low.obj"), "-o", str(tmp_path / "low.stl")], f"{tmp_path / 'low.stl'}: STL stores no UVs; use one of .obj, .ply, .glb, .gltf")
    assert list(tmp_path.iterdir()) == []



def test_an_output_path_that_is_a_folder_is_refused_and_the_exit_code_is_2(torus, tmp_path, capsys):
    # `-o out.png` where out.png is a folder: the command printed its summary, then an error naming its
    # temporary ("Is a directory: .../.out.x1y2.png") when the end-of-command rename failed, and exited 0
    (tmp_path / "out.png").mkdir()
    (tmp_path / "out.glb").mkdir()
    tk.write_image(tmp_path / "height.png", np.zeros((4, 4, 1), np.float32))
    low = str(torus / "low.obj")
    for argv in (
        ["bake", str(torus / "high.ply"), low, "-o", str(tmp_path / "out.png"), "--size", "8"],
        ["bake", str(torus / "high.ply"), low, "-o", str(tmp_path / "map.png"), "--size", "8", "--glb", str(tmp_path / "out.glb")],
        ["render", low, "-o", str(tmp_path / "out.png"), "--size", "8"],
        ["height2normal", str(tmp_path / "height.png"), "-o", str(tmp_path / "out.png")],
        ["unwrap", low, "-o", str(tmp_path / "low.obj"), "--layout", str(tmp_path / "out.png")],
    ):
        folder = next(part for part in argv if part.endswith(("out.png", "out.glb")))
        _one_error(capsys, argv, f"cannot write {folder}: it is a folder")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["height.png", "out.glb", "out.png"]


def test_a_rename_that_fails_after_the_command_returned_makes_the_exit_code_2(tmp_path, capsys, monkeypatch):
    # the outputs that replace files are renamed when the command has returned 0; a failure there printed an
    # error line but the exit code stayed 0
    tk.write_image(tmp_path / "height.png", np.zeros((4, 4, 1), np.float32))
    (tmp_path / "normal.png").write_bytes(b"old")
    replace = os.replace

    def refused(source, target, *args, **kwargs):
        if os.path.basename(target) == "normal.png":
            raise PermissionError(13, "Permission denied", str(source), None, str(target))  # as os.replace names them
        return replace(source, target, *args, **kwargs)

    monkeypatch.setattr(os, "replace", refused)
    assert main(["height2normal", str(tmp_path / "height.png"), "-o", str(tmp_path / "normal.png")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"error: cannot write {tmp_path / 'normal.png'}: Permission denied" in err, err
    assert (tmp_path / "normal.png").read_bytes() == b"old" and sorted(p.name for p in tmp_path.iterdir()) == ["height.png", "normal.png"]


def test_degenerate_geometry_warnings_are_one_clean_line_in_unwrap_and_bump(tmp_path, capsys):
    quad = flat_quad()
    degenerate = tk.Mesh(
        np.vstack([quad.positions, [[2.0, 0.0, 0.0]]]),
        np.vstack([quad.faces, [[1, 4, 4]]]),  # a repeated vertex: zero area
        normals=np.vstack([quad.normals, [[0.0, 0.0, 1.0]]]),
        uvs=np.vstack([quad.uvs, [[1.0, 0.0]]]),
    )
    tk.save(degenerate, tmp_path / "degenerate.obj")
    assert main(["unwrap", str(tmp_path / "degenerate.obj"), "-o", str(tmp_path / "unwrapped.obj"), "--resolution", "64"]) == 0
    err = [line for line in capsys.readouterr().err.splitlines() if "first run: compiling" not in line]
    assert len(err) == 1 and err[0].startswith("tangentkit unwrap: warning: 1 degenerate faces"), err
    assert ".py:" not in err[0] and "DegenerateGeometryWarning" not in err[0]
    assert main(["bump", str(tmp_path / "unwrapped.obj"), "-o", str(tmp_path / "bump.png"), "--size", "16", "--samples", "1"]) == 0
    err = [line for line in capsys.readouterr().err.splitlines() if "first run: compiling" not in line]
    assert all(line.startswith("tangentkit bump: warning: ") for line in err), err


def test_numpy_floating_point_warnings_never_reach_stderr(tmp_path, capsys):
    height = np.random.default_rng(3).random((8, 8)).astype(np.float32)
    tk.write_image(tmp_path / "h.png", height)
    assert main(["height2normal", str(tmp_path / "h.png"), "-o", str(tmp_path / "n.png"), "--strength", "1e6"]) == 0
    assert capsys.readouterr().err == ""
    assert np.isfinite(tk.read_image(tmp_path / "n.png")).all()


def test_render_uses_the_normal_texture_inside_a_glb_and_views_it_y_up(tmp_path, capsys):
    scene = bumped_torus(high_resolution=(60, 30), low_resolution=(16, 8))
    rng = np.random.default_rng(5)
    texture = np.clip(0.5 + 0.2 * rng.standard_normal((32, 32, 3)), 0, 1).astype(np.float32)
    texture[..., 2] = 1.0
    tk.save(scene.low, tmp_path / "low.glb", normal_map=texture)
    tk.write_image(tmp_path / "texture.png", texture, bits=8)  # what the GLB stores: 8-bit PNG
    common = ["--size", "48", "--samples", "1"]
    assert main(["render", str(tmp_path / "low.glb"), "-o", str(tmp_path / "auto.png"), *common]) == 0
    summary = capsys.readouterr().out
    assert "y up" in summary and "the normal texture in low.glb" in summary
    assert main(["render", str(tmp_path / "low.glb"), "-o", str(tmp_path / "given.png"), "--map", str(tmp_path / "texture.png"), "--up", "y", *common]) == 0
    assert main(["render", str(tmp_path / "low.glb"), "-o", str(tmp_path / "plain.png"), "--no-map", "--up", "y", *common]) == 0
    auto, given, plain = (tk.read_image(tmp_path / f"{name}.png") for name in ("auto", "given", "plain"))
    assert np.array_equal(auto, given)
    assert np.abs(auto - plain).max() > 0.05


def test_render_up_auto_is_z_for_ply(torus, tmp_path, capsys):
    assert main(["render", str(torus / "high.ply"), "-o", str(tmp_path / "r.png"), "--size", "16", "--samples", "1"]) == 0
    assert ", z up," in capsys.readouterr().out


def test_check_says_every_file_it_wrote(torus, tmp_path, capsys):
    scene = bumped_torus(high_resolution=(60, 30), low_resolution=(16, 8))
    result = tk.bake_normal_map(scene.high, scene.low, size=64)
    tk.write_image(tmp_path / "map.png", result.image)
    report = tmp_path / "report"
    code = main(["check", str(torus / "high.ply"), str(torus / "low.obj"), str(tmp_path / "map.png"), "--report", str(report), "--views", "2", "--size", "32"])
    out = capsys.readouterr().out
    assert code in (0, 1)
    assert f"check: wrote view_0.png, view_1.png, texels.png and report.json in {report}" in out
    assert sorted(p.name for p in report.iterdir()) == ["report.json", "texels.png", "view_0.png", "view_1.png"]


def test_every_option_of_every_command_has_help_with_its_default(capsys):
    from tangentkit.cli.main import COMMANDS, build_parser

    parser = build_parser()
    subparsers = next(action for action in parser._actions if action.__class__.__name__ == "_SubParsersAction")
    for name in [c for c in COMMANDS if c not in ("bake", "unwrap")]:  # bake's and unwrap's help: their owners
        sub = subparsers.choices[name]
        for action in sub._actions:
            if action.dest == "help":
                continue
            assert action.help, f"{name} {action.option_strings or action.dest} has no help"
            text = sub.formatter_class("x")._get_help_string(action).replace("%(default)s", str(action.default))
            assert text.count("(default") <= 1, f"{name} {action.option_strings}: {text}"
            if action.option_strings and not action.required and action.default is not None and action.nargs != 0:
                assert "(default" in text, f"{name} {action.option_strings} does not say its default: {text}"
            if action.default is None and action.option_strings and action.nargs != 0 and not action.required:
                assert "default" in text.lower(), f"{name} {action.option_strings} does not say what happens without it: {text}"


def _on_a_terminal(argv) -> tuple[int, str]:
    """The installed command run on a pseudo-terminal of 0 x 0 (pty.fork, as ``script -qc`` gives): exit code, output."""
    import pty

    pid, fd = pty.fork()
    if pid == 0:  # the child: the installed command on the pty
        os.execv(COMMAND, [COMMAND, *argv])
    output = b""
    while True:
        try:
            chunk = os.read(fd, 4096)
        except OSError:  # EIO: the child closed the terminal
            break
        if not chunk:
            break
        output += chunk
    _, status = os.waitpid(pid, 0)
    return os.waitstatus_to_exitcode(status), output.decode(errors="replace")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="pty")
def test_a_progress_bar_appears_on_a_pseudo_terminal_without_a_window_size(torus, tmp_path):
    """pty.fork gives a terminal of 0 x 0 (as ``script -qc`` does): tqdm used to hide every bar there."""
    code, text = _on_a_terminal(["render", str(torus / "high.ply"), "-o", str(tmp_path / "r.png"), "--size", "256", "--samples", "2"])
    assert code == 0, text
    assert "render:" in text and "%|" in text and "row/s" in text, text  # tqdm's bar: "render:  40%|####  | 102/256 [...row/s]"
    assert text.rstrip().splitlines()[-1].lstrip("\r ").startswith("render: wrote"), text


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="pty")
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="pty")
def test_tangents_of_a_glb_shows_its_primitives_under_a_terminal(tmp_path):
    """tangentkit tangents of a glTF draws a bar over the file's primitives on a terminal."""
    corpus = Path(__file__).parent / "data" / "corpus"
    code, text = _on_a_terminal(["tangents", str(corpus / "blender_nodes.glb"), "-o", str(tmp_path / "t.glb")])
    assert code == 0, text
    assert "tangents:" in text and "/4 [" in text and "primitive" in text and "4 primitives of 3 meshes" in text, text


def test_tangents_shows_its_steps_under_a_terminal(torus, tmp_path):
    """tangentkit tangents draws a bar over its steps (read, normals, tangents, write) on a terminal."""
    code, text = _on_a_terminal(["tangents", str(torus / "low.obj"), "-o", str(tmp_path / "t.glb")])
    assert code == 0, text
    assert "tangents:" in text and "/4 [" in text and "step" in text, text
    assert text.rstrip().splitlines()[-1].lstrip("\r ").startswith("wrote"), text


def test_no_progress_bar_when_stderr_is_not_a_terminal(torus, tmp_path):
    run = subprocess.run([COMMAND, "render", str(torus / "high.ply"), "-o", str(tmp_path / "r.png"), "--size", "32"], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert [line for line in run.stderr.splitlines() if "first run: compiling" not in line] == []


def test_object_space_maps_check_and_render_with_space_object(torus, tmp_path, capsys):
    # check read every map as tangent space: an object-space bake failed its own check (89.9 degrees)
    high, low = str(torus / "high.ply"), str(torus / "low.obj")
    assert main(["bake", high, low, "-o", str(tmp_path / "o.exr"), "--size", "64", "--space", "object"]) == 0
    assert main(["check", high, low, str(tmp_path / "o.exr"), "--space", "object", "--size", "48"]) == 0
    assert "check PASS" in capsys.readouterr().out
    assert main(["check", high, low, str(tmp_path / "o.exr"), "--size", "48"]) == 1
    assert main(["render", low, "--map", str(tmp_path / "o.exr"), "--space", "object", "-o", str(tmp_path / "r.png"), "--size", "16"]) == 0
    assert "map " + str(tmp_path / "o.exr") + " (object space)" in capsys.readouterr().out
    assert main(["bake", high, low, "-o", str(tmp_path / "t.png"), "--size", "64", "--glb", str(tmp_path / "t.glb")]) == 0
    _one_error(capsys, ["render", str(tmp_path / "t.glb"), "--space", "object", "-o", str(tmp_path / "x.png")],
               "--space object: the normal texture in t.glb is tangent space (glTF's rule)")
    assert not (tmp_path / "x.png").exists()


def test_bake_and_check_use_a_glb_lows_own_tangents_unless_told(torus, tmp_path, capsys):
    # bake computed MikkTSpace while check and render decoded with the file's TANGENT: a GLB low whose tangents
    # are not MikkTSpace's got a map that failed its own check (and decoded wrong in a renderer reading TANGENT)
    from shading_meshes import orthonormal_tangents

    low = tk.load(torus / "low.obj")
    per_vertex = np.zeros((low.n_vertices, 4))
    per_vertex[low.faces.reshape(-1)] = orthonormal_tangents(low)
    tk.save(low.replace(tangents=per_vertex), tmp_path / "own.glb")
    high, own = str(torus / "high.ply"), str(tmp_path / "own.glb")
    check = ["check", high, own, "--size", "48"]
    assert main(["bake", high, own, "-o", str(tmp_path / "a.png"), "--size", "64"]) == 0
    assert main([*check[:3], str(tmp_path / "a.png"), *check[3:]]) == 0
    assert main(["bake", high, own, "-o", str(tmp_path / "b.png"), "--size", "64", "--tangents", "mikktspace"]) == 0
    assert main([*check[:3], str(tmp_path / "b.png"), *check[3:]]) == 1
    assert main([*check[:3], str(tmp_path / "b.png"), *check[3:], "--tangents", "mikktspace"]) == 0
    capsys.readouterr()


def test_render_shows_each_face_with_its_own_texture_page(tmp_path, capsys):
    # render showed every face of a multi-page mesh with the most used page's image
    for name, colour in (("red.png", (1, 0, 0)), ("blue.png", (0, 0, 1))):
        tk.write_image(tmp_path / name, np.ones((4, 4, 3), np.float32) * np.float32(colour), bits=8)
    (tmp_path / "pages.mtl").write_text("newmtl A\nmap_Kd red.png\nnewmtl B\nmap_Kd blue.png\n")
    lines = ["mtllib pages.mtl", "v -1 -1 0", "v 0 -1 0", "v 0 1 0", "v -1 1 0", "v 1 -1 0", "v 1 1 0", "vt 0 0", "vt 1 0", "vt 1 1", "vt 0 1"]
    lines += ["usemtl A", "f 1/1 2/2 3/3", "f 1/1 3/3 4/4", "usemtl A", "f 2/1 5/2 6/3", "usemtl B", "f 2/1 6/3 3/4"]
    (tmp_path / "pages.obj").write_text("\n".join(lines) + "\n")
    out = tmp_path / "r.png"
    assert main(["render", str(tmp_path / "pages.obj"), "-o", str(out), "--size", "32", "--up", "z", "--elevation", "90", "--samples", "1"]) == 0
    assert "texture the 2 base-colour textures of pages.obj" in capsys.readouterr().out
    picture = tk.read_image(out)
    covered = picture.sum(axis=2) > 0.05
    red, blue = covered & (picture[..., 0] > 2 * picture[..., 2]), covered & (picture[..., 2] > 2 * picture[..., 0])
    assert red.sum() > 2 * blue.sum() > 0  # three red triangles, one blue


def test_a_command_process_ends_without_teardown_but_with_its_output_and_exit_code(torus, tmp_path):
    """A standalone process ends by os._exit once its outputs are written (no teardown, no final collection):
    the summary piped to stdout, the exit code and the file must all survive, and nothing extra reach stderr."""
    out = tmp_path / "map.png"
    run = subprocess.run([COMMAND, "bake", str(torus / "high.ply"), str(torus / "low.obj"), "-o", str(out), "--size", "32"], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert run.stdout.startswith("baked 32x32 tangent-space normal:") and run.stdout.endswith(f"-> {out}\n"), run.stdout
    assert [line for line in run.stderr.splitlines() if "first run: compiling" not in line] == []
    assert tk.read_image(out).shape == (32, 32, 3)
    failed = subprocess.run([COMMAND, "bake", str(torus / "high.ply"), str(tmp_path / "none.obj"), "-o", str(out), "--size", "32"], capture_output=True, text=True, timeout=120)
    assert failed.returncode == 2 and failed.stdout == "" and len(failed.stderr.splitlines()) == 1, failed.stderr


def test_a_command_process_imports_without_collections_then_collects_what_the_command_makes(torus, tmp_path):
    """entry() keeps the garbage collector off while numpy, numba and the kernels are imported (their objects
    are not garbage; collecting over them was 35-60 ms of a small bake's process), then freezes them and
    collects again for the command itself: a reference cycle the command drops is freed."""
    probe = (
        "import gc, json, sys\n"
        "import tangentkit.cli.bake as command\n"
        "import os\n"
        "def run(args):\n"
        "    seen = {'enabled': gc.isenabled(), 'frozen': gc.get_freeze_count(), 'full': gc.get_stats()[2]['collections']}\n"
        "    seen.update(blas=os.environ.get('OPENBLAS_NUM_THREADS'))\n"
        "    cycle = {}\n"
        "    cycle['self'] = cycle\n"
        "    del cycle\n"
        "    seen['freed'] = gc.collect()\n"
        "    print(json.dumps(seen))\n"
        "    return 0\n"
        "command.run = run\n"
        f"sys.argv = ['tangentkit', 'bake', {str(torus / 'high.ply')!r}, {str(torus / 'low.obj')!r}, '-o', {str(tmp_path / 'm.png')!r}, '--size', '8']\n"
        "from tangentkit.cli.main import entry\n"
        "entry()\n"
    )
    import json
    import os

    environment = {key: value for key, value in os.environ.items() if key != "OPENBLAS_NUM_THREADS"}
    run = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120, env=environment)
    assert run.returncode == 0, run.stderr
    seen = json.loads(run.stdout.splitlines()[-1])
    assert seen["enabled"] and seen["full"] == 0 and seen["frozen"] > 50_000, seen  # numba's import alone makes more
    assert seen["freed"] >= 1, seen
    # OpenBLAS on one thread (its idle workers spin): set by entry(), before numpy is imported (the installed
    # command imports only tangentkit.cli.main first, which does not import numpy), since numpy reads it
    # once; a user's own choice stays
    assert seen["blas"] == "1", seen
    script = "import sys\nfrom tangentkit.cli.main import entry\nprint('numpy' in sys.modules)\n"
    assert subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120).stdout.strip() == "False"
    chosen = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120, env={**environment, "OPENBLAS_NUM_THREADS": "2"})
    assert json.loads(chosen.stdout.splitlines()[-1])["blas"] == "2", chosen.stderr


def test_a_profiled_command_process_still_ends_normally_so_the_profiler_reports(torus, tmp_path):
    out = tmp_path / "map.png"
    run = subprocess.run(
        [sys.executable, "-m", "cProfile", "-s", "tottime", "-m", "tangentkit", "bake", str(torus / "high.ply"), str(torus / "low.obj"), "-o", str(out), "--size", "16"],
        capture_output=True, text=True, timeout=120,
    )
    assert run.returncode == 0, run.stderr
    assert "function calls" in run.stdout and "Ordered by: internal time" in run.stdout, run.stdout[-500:]


def test_a_libraries_own_message_on_stderr_is_not_a_second_line(tmp_path):
    """libpng writes 'libpng error: ...' straight to file descriptor 2 before OpenImageIO reports the error."""
    tk.write_image(tmp_path / "h.png", np.random.default_rng(0).random((64, 64)).astype(np.float32))
    data = (tmp_path / "h.png").read_bytes()
    (tmp_path / "cut.png").write_bytes(data[: len(data) // 2])
    run = subprocess.run([COMMAND, "height2normal", str(tmp_path / "cut.png"), "-o", str(tmp_path / "n.png")], capture_output=True, text=True, timeout=120)
    lines = [line for line in run.stderr.splitlines() if "first run: compiling" not in line]
    assert run.returncode == 2
    assert len(lines) == 1 and lines[0].startswith("tangentkit height2normal: error: ") and "cut.png" in lines[0], lines
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cut.png", "h.png"]


def test_a_command_process_skips_numbas_blas_probe_and_leaves_scipy_importable(tmp_path):
    """numba's first kernel call imports ``scipy.linalg`` (0.4 s) whenever SciPy is installed; a tangentkit
    process must not, and a later ``import scipy.linalg.cython_blas`` must still work. A stand-in SciPy
    package (first on the path) records each import of its linalg modules."""
    fake = tmp_path / "site" / "scipy"
    (fake / "linalg").mkdir(parents=True)
    (fake / "__init__.py").write_text('__version__ = "1.17.0"\n')
    record = 'import os\nwith open(os.environ["PROBE_LOG"], "a") as log:\n    log.write(__name__ + "\\n")\n'
    (fake / "linalg" / "__init__.py").write_text(record)
    (fake / "linalg" / "cython_blas.py").write_text(record)
    pair = flat_quad()
    tk.save(pair, tmp_path / "pair.obj")
    log = tmp_path / "probe.log"
    env = {**os.environ, "PYTHONPATH": str(tmp_path / "site"), "PROBE_LOG": str(log)}
    after = "import sys; sys.argv = ['tangentkit', *sys.argv[1:]]\nfrom tangentkit.cli.main import main\ncode = main()  # the command's own process, as entry() runs it, without entry's os._exit\nassert code == 0, code\nimport os\nwith open(os.environ['PROBE_LOG'], 'a') as log:\n    log.write('baked\\n')\nimport scipy.linalg.cython_blas"
    args = ["bake", str(tmp_path / "pair.obj"), str(tmp_path / "pair.obj"), "-o", str(tmp_path / "map.png"), "--size", "8"]
    done = subprocess.run([sys.executable, "-c", after, *args], env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "map.png").is_file()
    # the bake imported neither; the import after it did, both modules, once
    assert log.read_text().split() == ["baked", "scipy.linalg", "scipy.linalg.cython_blas"]


def test_a_command_process_loads_cached_kernels_without_numbas_registry_refresh(tmp_path):
    """A bake whose kernels all load from numba's cache never imports the registries numba's refresh
    installs (``numba.np.random.generator_methods`` is one of them), and its map equals the library's.
    In the same process a kernel that is not cached yet still compiles (the refresh runs then) and
    computes the right value, as does one without a cache. The command process also runs without numba's
    event callbacks around LLVM calls, which a library process keeps, and loads cached kernels without their
    bitcode, which it parses only when a new kernel links a cached one, and without importing numba's array
    implementations (``numba.np.arrayobj``, ``numba.np.arraymath``) for the environments of cached kernels:
    a cached kernel that uses them computes its value without them, and a compilation imports them."""
    pair = flat_quad()
    tk.save(pair, tmp_path / "pair.obj")
    tk.bake_normal_map(tk.load(tmp_path / "pair.obj"), tk.load(tmp_path / "pair.obj"), size=8)  # every kernel cached
    (tmp_path / "fresh_kernel.py").write_text(
        "from numba import njit\n\n"
        f"# {os.urandom(8).hex()}: a kernel no cache holds\n"
        "@njit(cache=True)\ndef cached(x):\n    return (x * 3.0).sum()\n\n"
        "@njit\ndef uncached(x):\n    return (x + 1.0).max()\n\n"
        "@njit(cache=True)\ndef base(x):\n    return (x * 2.0).sum()\n\n"
        "@njit\ndef linked(x):  # compiled in the command process, linking base's cached code\n    return base(x) + 1.0\n"
    )
    cache_base = f"import sys; sys.path.insert(0, {str(tmp_path)!r})\nimport numpy as np, fresh_kernel\nfresh_kernel.base(np.arange(4.0))\n"
    subprocess.run([sys.executable, "-c", cache_base], check=True, timeout=300)  # base is in numba's cache now
    after = (
        "import sys; sys.argv = ['tangentkit', *sys.argv[1:]]\n"
        "from tangentkit.cli.main import main\ncode = main()  # the command's own process, as entry() runs it, without entry's os._exit\nassert code == 0, code\n"
        "print('refreshed' if 'numba.np.random.generator_methods' in sys.modules else 'not refreshed')\n"
        "print('arrays imported' if 'numba.np.arrayobj' in sys.modules or 'numba.np.arraymath' in sys.modules else 'arrays not imported')\n"
        "from llvmlite.binding import ffi\n"
        "print(sum(getattr(a, '__module__', '') == 'numba.core.base' for a, _ in ffi.lib._lock._cblist), 'event callbacks')\n"
        f"sys.path.insert(0, {str(tmp_path)!r})\n"
        "import numpy as np, fresh_kernel\n"
        "print(fresh_kernel.base(np.arange(4.0) + 1.0))  # loaded before any compilation: numba's array modules still not imported\n"
        "print('arrays imported' if 'numba.np.arrayobj' in sys.modules or 'numba.np.arraymath' in sys.modules else 'arrays not imported')\n"
        "print(fresh_kernel.cached(np.arange(4.0)), fresh_kernel.uncached(np.arange(4.0)))\n"
        "print(fresh_kernel.base(np.arange(4.0)), fresh_kernel.linked(np.arange(4.0)), len(fresh_kernel.base.stats.cache_hits))\n"
        "print('refreshed' if 'numba.np.random.generator_methods' in sys.modules else 'not refreshed')\n"
    )
    args = ["bake", str(tmp_path / "pair.obj"), str(tmp_path / "pair.obj"), "-o", str(tmp_path / "map.png"), "--size", "8", "--padding", "0"]
    done = subprocess.run([sys.executable, "-c", after, *args], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    # base loaded from the cache without its bitcode, then linked into a new kernel (the bitcode parsed then)
    assert done.stdout.splitlines()[1:] == [
        "not refreshed", "arrays not imported", "0 event callbacks", "20.0", "arrays not imported", "18.0 4.0", "12.0 13.0 1", "refreshed",
    ], done.stdout
    library = "import numba\nfrom llvmlite.binding import ffi\nprint(sum(getattr(a, '__module__', '') == 'numba.core.base' for a, _ in ffi.lib._lock._cblist))"
    assert subprocess.run([sys.executable, "-c", library], capture_output=True, text=True, timeout=120).stdout.split() == ["1"]
    library = tk.bake_normal_map(tk.load(tmp_path / "pair.obj"), tk.load(tmp_path / "pair.obj"), size=8, padding=0)
    expected = np.round(np.clip(library.image, 0, 1) * 65535) / 65535
    assert np.array_equal(tk.read_image(tmp_path / "map.png"), expected.astype(np.float32))


def test_a_command_process_loads_numbas_runtime_from_the_cache(tmp_path):
    """numba's runtime helpers (NRT) are compiled by the first command process and written beside the
    kernels' cache; a later process loads them from there, bakes the same map, and still compiles and runs a
    new kernel that allocates (which links the runtime). A damaged file is compiled again and rewritten."""
    from tangentkit.cli.main import _runtime_cache_file

    pair = flat_quad()
    tk.save(pair, tmp_path / "pair.obj")
    path = Path(_runtime_cache_file()[0])
    (tmp_path / "fresh_alloc.py").write_text(
        "from numba import njit\nimport numpy as np\n\n"
        f"# {os.urandom(8).hex()}: a kernel no cache holds\n"
        "@njit\ndef grown(n):\n    a = np.arange(n) * 2.0\n    b = a.copy()\n    return b.sum()\n"
    )
    probe = (
        "import sys; sys.argv = ['tangentkit', *sys.argv[1:]]\n"
        "from tangentkit.cli.main import main\ncode = main()\nassert code == 0, code\n"
        "from numba.core.runtime import rtsys\n"
        "print('cached' if getattr(rtsys.library, '_tangentkit_cached', False) else 'compiled')\n"
        f"sys.path.insert(0, {str(tmp_path)!r})\n"
        "import fresh_alloc\nprint(fresh_alloc.grown(5))\n"
    )

    def bake(name):
        args = ["bake", str(tmp_path / "pair.obj"), str(tmp_path / "pair.obj"), "-o", str(tmp_path / name), "--size", "8"]
        done = subprocess.run([sys.executable, "-c", probe, *args], capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, done.stderr
        return done.stdout.split()[-2:]

    path.write_bytes(b"not a cached runtime")  # damaged: compiled as numba does, and written again
    assert bake("first.png") == ["compiled", "20.0"]
    assert path.read_bytes() != b"not a cached runtime"
    assert bake("second.png") == ["cached", "20.0"]
    assert tk.read_image(tmp_path / "first.png").tobytes() == tk.read_image(tmp_path / "second.png").tobytes()


def test_version_is_printed_on_stdout_and_looked_up_only_when_asked(capsys):
    from importlib.metadata import version

    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0
    assert capsys.readouterr().out == f"tangentkit {version('tangentkit')}\n"
    probe = "import sys; from tangentkit.cli import main; main.build_parser('bake'); print('importlib.metadata' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120).stdout.split() == ["False"]


@pytest.mark.parametrize("config", [False, True])
def test_a_command_process_imports_yaml_only_for_a_numba_config_file(tmp_path, config):
    """numba imports PyYAML only to read ``.numba_config.yaml`` from the working directory: a command
    process without that file never imports yaml (and can import it afterwards); with the file, numba
    still reads it (here: 1 thread). SciPy, which numba imports only to check its version, is never imported."""
    pair = flat_quad()
    tk.save(pair, tmp_path / "pair.obj")
    if config:
        (tmp_path / ".numba_config.yaml").write_text("num_threads: 1\n")
    after = (
        "import sys; sys.argv = ['tangentkit', *sys.argv[1:]]\n"
        "from tangentkit.cli.main import main\ncode = main()  # the command's own process, as entry() runs it, without entry's os._exit\nassert code == 0, code\n"
        "print('yaml' in sys.modules, 'scipy' in sys.modules)\n"
        "import importlib.util, numba, yaml\n"
        "if importlib.util.find_spec('scipy') is not None:\n    import scipy  # installed (numba checks its version): still importable\n"
        "print(numba.config.NUMBA_NUM_THREADS, numba.config.NUMBA_DEFAULT_NUM_THREADS)\n"
    )
    args = ["bake", "pair.obj", "pair.obj", "-o", "map.png", "--size", "8"]
    env = {key: value for key, value in os.environ.items() if key != "NUMBA_NUM_THREADS"}
    done = subprocess.run([sys.executable, "-c", after, *args], capture_output=True, text=True, timeout=300, cwd=tmp_path, env=env)
    assert done.returncode == 0, done.stderr
    imported, threads = done.stdout.splitlines()[1:]
    assert imported == f"{config} False"  # yaml only for the config file; scipy never (it stays importable)
    threads, default = (int(word) for word in threads.split())
    assert threads == (1 if config else default)


@pytest.mark.parametrize("suffix", [".obj", ".ply"])
def test_the_first_run_notice_counts_the_obj_readers_kernel_for_obj_inputs(monkeypatch, capsys, suffix):
    """With every other kernel of bake cached, an OBJ input whose reader kernel is not cached yet makes
    the first-run notice appear (the reader compiles for about 20 s); a PLY input does not need it."""
    import argparse

    from tangentkit.cli import main as cli
    from tangentkit.io import _obj_kernels

    tk.bake_normal_map(flat_quad(), flat_quad(), size=8)  # bake's own kernels cached
    monkeypatch.setattr(_obj_kernels.read._cache._cache_file, "_load_index", lambda: {})
    args = argparse.Namespace(high=Path("high.ply"), low=Path("low" + suffix), cage=None, tangents=None)
    cli._first_run_notice("bake", args)
    err = capsys.readouterr().err
    assert ("first run: compiling" in err) == (suffix == ".obj"), err


def test_the_elf_symbols_of_a_kernels_object_code_are_the_ones_its_bitcode_defines():
    """What a command process reads instead of parsing a cached kernel's bitcode names the same symbols:
    the object code of a kernel compiled here (an array allocated, a loop, a call of another kernel)."""
    import llvmlite.binding as ll
    import numpy as np
    from numba import njit

    from tangentkit.cli.main import _elf_defined_symbols

    @njit
    def inner(x):
        return np.sqrt(x) + 1.0

    @njit
    def outer(n):
        out = np.empty(n)
        for i in range(n):
            out[i] = inner(float(i))
        return out

    assert outer(4)[3] == np.sqrt(3.0) + 1.0
    library = outer.overloads[outer.signatures[0]].library
    object_code = library._codegen._tm.emit_object(library._final_module)  # what numba's cache stores beside the bitcode
    module = ll.parse_bitcode(library._get_module_for_linking().as_bitcode())
    defined = {g.name for group in (module.functions, module.global_variables) for g in group if not g.is_declaration}
    assert len(defined) > 3
    assert _elf_defined_symbols(object_code) == defined
    with pytest.raises(ValueError, match="ELF"):
        _elf_defined_symbols(b"MZ not an ELF file")


def test_running_out_of_memory_is_one_line_and_exit_2(tmp_path, monkeypatch, capsys):
    """A command that cannot get the memory its options ask for says so in one line, exit 2, no traceback."""
    import tangentkit.cli.bake as bake_command

    def run(args):
        raise MemoryError()

    monkeypatch.setattr(bake_command, "run", run)
    tk.save(flat_quad(), tmp_path / "pair.obj")
    code = main(["bake", str(tmp_path / "pair.obj"), str(tmp_path / "pair.obj"), "-o", str(tmp_path / "map.png"), "--size", "8"])
    err = "".join(line for line in capsys.readouterr().err.splitlines(keepends=True) if "first run: compiling" not in line)
    assert code == 2 and err.count("\n") == 1 and err.startswith("tangentkit bake: error: out of memory") and "--size" in err
    assert not (tmp_path / "map.png").exists()


def test_tangents_keeps_the_base_colour_texture_of_a_one_part_mesh(tmp_path, capsys):
    from tangentkit.cli.main import main

    corpus = Path(__file__).parent / "data" / "corpus"
    source = tk.read_image(corpus / "blender_texture.png")  # the image Blender embedded in the GLB and the OBJ's map_Kd names
    for name in ("blender_texture.glb", "blender_texture.obj"):
        out = tmp_path / f"{name}.glb"
        assert main(["tangents", str(corpus / name), "-o", str(out)]) == 0
        # a GLB keeps its whole material; an OBJ's map_Kd becomes the output's baseColorTexture
        assert ("materials and textures kept" if name.endswith(".glb") else "its base-colour texture kept") in capsys.readouterr().out
        written = tk.load(out)
        pixels, space = tk.io.read_texture(written.texture)
        assert space == "sRGB" and np.array_equal(pixels[..., :3], source[..., :3])  # 8-bit sRGB both: the same values


def test_tangents_of_a_several_part_mesh_says_its_texture_is_not_carried_over(tmp_path, capsys):
    from tangentkit.cli.main import main

    corpus = Path(__file__).parent / "data" / "corpus"
    mesh = tk.load(corpus / "blender_texture.glb")
    two = tk.Mesh(
        np.concatenate([mesh.positions, mesh.positions + [3.0, 0.0, 0.0]]), np.concatenate([mesh.faces, mesh.faces + mesh.n_vertices]),
        uvs=np.concatenate([mesh.uvs, mesh.uvs]), parts=np.repeat([0, 1], mesh.n_faces), part_names=["skin", "cloth"], texture=mesh.texture,
    )
    tk.save(two, tmp_path / "two.obj")
    (tmp_path / "two.mtl").write_text("newmtl skin\nmap_Kd skin.png\n")
    shutil.copy(corpus / "blender_texture.png", tmp_path / "skin.png")
    text = (tmp_path / "two.obj").read_text().replace("# tangentkit\n", "# tangentkit\nmtllib two.mtl\n").replace("o skin\n", "o skin\nusemtl skin\n")
    (tmp_path / "two.obj").write_text(text)
    assert tk.load(tmp_path / "two.obj").texture is not None
    assert main(["tangents", str(tmp_path / "two.obj"), "-o", str(tmp_path / "two.glb")]) == 0
    captured = capsys.readouterr()
    assert "tangentkit tangents: warning: the base-colour texture is not written to the output: two.obj has 2 parts" in captured.err
    assert "texture kept" not in captured.out and tk.load(tmp_path / "two.glb").texture is None


def test_render_uses_the_meshs_own_base_colour_texture_unless_told_not_to(tmp_path, capsys):
    from tangentkit.cli.main import main

    corpus = Path(__file__).parent / "data" / "corpus"
    common = ["--size", "48", "--samples", "1"]
    for name, extra in (("own", []), ("given", ["--texture", str(corpus / "blender_texture.png")]), ("none", ["--no-texture"])):
        assert main(["render", str(corpus / "blender_texture.glb"), "-o", str(tmp_path / f"{name}.png"), *common, *extra]) == 0
    out = capsys.readouterr().out
    assert "texture the base-colour texture of blender_texture.glb" in out
    own, given, none = (tk.read_image(tmp_path / f"{name}.png") for name in ("own", "given", "none"))
    assert np.array_equal(own, given)  # the GLB embeds that very image
    assert not np.array_equal(own, none)


def _without_tangents(glb: Path, out: Path) -> Path:
    """``glb`` with no TANGENT attribute (the accessors stay, unreferenced)."""
    import json
    import struct

    data = glb.read_bytes()
    (length,) = struct.unpack_from("<I", data, 12)
    document = json.loads(data[20 : 20 + length])
    for mesh in document["meshes"]:
        for primitive in mesh["primitives"]:
            primitive["attributes"].pop("TANGENT", None)
    text = json.dumps(document).encode()
    text += b" " * (-len(text) % 4)
    rest = data[20 + length :]
    out.write_bytes(b"glTF" + struct.pack("<II", 2, 20 + len(text) + len(rest)) + struct.pack("<I", len(text)) + b"JSON" + text + rest)
    return out


def test_a_warning_of_the_same_text_is_one_line(tmp_path, capsys):
    """The same file as high and low reads twice; what its reading warns is said once (Blender's node file,
    without its TANGENT, warns of its uneven scale)."""
    corpus = Path(__file__).parent / "data" / "corpus"
    nodes = _without_tangents(corpus / "blender_nodes.glb", tmp_path / "nodes.glb")
    assert main(["bake", str(nodes), str(nodes), "-o", str(tmp_path / "m.png"), "--size", "16"]) == 0
    err = capsys.readouterr().err
    assert err.count("scales its mesh unevenly") == 1 and err.count("\n") == len(set(err.splitlines())), err
