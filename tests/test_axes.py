"""Up axes: a high and a low exported with different up axes are told apart from a real bake and fixed on request."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import tangentkit as tk
from tangentkit._axes import AXES, suggest, turn
from tangentkit.cli.main import main
from tangentkit.scenes import bumped_torus


@pytest.fixture(scope="module")
def scene():
    # off-centre along y, so the turns about x move the surface as well as its covariance
    return bumped_torus(high_resolution=(96, 48), low_resolution=(16, 8), offset=(0.0, 0.8, 0.0))


def test_turns_are_the_exporters_axis_swaps():
    # a y-up file's up (+y) is z-up's up (+z), and its -z (Blender's OBJ forward) is z-up's +y
    y_up, z_up = AXES["y-up-to-z-up"], AXES["z-up-to-y-up"]
    assert np.array_equal(y_up @ [0, 1, 0], [0, 0, 1])
    assert np.array_equal(y_up @ [0, 0, -1], [0, 1, 0])
    assert np.array_equal(z_up @ y_up, np.eye(3))
    assert np.isclose(np.linalg.det(y_up), 1.0)  # a rotation: windings stay front-facing


def test_turn_moves_positions_normals_and_tangents_together(scene):
    low = scene.low
    turned = turn(scene.high, "y-up-to-z-up")
    p, n = scene.high.positions, scene.high.normals
    assert np.array_equal(turned.positions, np.column_stack([p[:, 0], -p[:, 2], p[:, 1]]))
    assert np.array_equal(turned.normals, np.column_stack([n[:, 0], -n[:, 2], n[:, 1]]))
    back = turn(turned, "z-up-to-y-up")
    assert np.array_equal(back.positions, p) and np.array_equal(back.normals, n)
    assert turn(low, "as-is") is low
    with pytest.raises(tk.OptionError, match="high_axes must be one of as-is, y-up-to-z-up, z-up-to-y-up, got 'x-up'"):
        turn(low, "x-up")


def test_suggest_names_the_turn_back_and_nothing_for_aligned_meshes(scene):
    assert suggest(scene.high, scene.low) is None  # the bumps do not move the moments
    assert suggest(turn(scene.high, "y-up-to-z-up"), scene.low) == "z-up-to-y-up"
    assert suggest(turn(scene.high, "z-up-to-y-up"), scene.low) == "y-up-to-z-up"
    sphere_like = bumped_torus(high_resolution=(96, 48), low_resolution=(16, 8), major=0.0, minor=1.0)  # no preferred axis
    assert suggest(turn(sphere_like.high, "y-up-to-z-up"), sphere_like.low) is None


def _bake(high, low, **options):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = tk.bake(high, low, size=64, **options)
    return result, [w for w in caught if issubclass(w.category, tk.AxesWarning)]


def test_a_turned_high_warns_with_the_fix_and_the_fix_restores_the_bake(scene):
    aligned, none = _bake(scene.high, scene.low)
    assert not none and aligned.miss_ratio < 0.01
    wrong = turn(scene.high, "y-up-to-z-up")
    missed, found = _bake(wrong, scene.low)
    assert missed.miss_ratio >= 0.02
    assert len(found) == 1 and found[0].message.fix == "z-up-to-y-up"
    assert "--high-axes z-up-to-y-up" in str(found[0].message)
    fixed, again = _bake(wrong, scene.low, high_axes="z-up-to-y-up")
    assert not again
    assert np.array_equal(fixed.mask, aligned.mask) and np.array_equal(fixed.miss_mask, aligned.miss_mask)
    assert np.array_equal(fixed.maps["normal"], aligned.maps["normal"])  # the turns multiply by 0 and +-1: exact


def test_cli_names_the_option_and_refuses_a_bake_that_mostly_misses(scene, tmp_path, capsys):
    # a fat torus turned about x still meets its low on 56% of the texels: a warning, and the map is written
    fat = bumped_torus(high_resolution=(96, 48), low_resolution=(16, 8), major=0.5, minor=0.45, offset=(0.0, 0.1, 0.0))
    tk.save(fat.low, tmp_path / "low.obj")
    tk.save(turn(fat.high, "y-up-to-z-up"), tmp_path / "high.ply")
    bake = ["bake", str(tmp_path / "high.ply"), str(tmp_path / "low.obj"), "--size", "64"]
    assert main([*bake, "-o", str(tmp_path / "map.png")]) == 0
    err = capsys.readouterr().err
    assert "missed high.ply, which lines up with low.obj only when turned z-up-to-y-up" in err and "try --high-axes z-up-to-y-up" in err
    assert main([*bake, "-o", str(tmp_path / "fixed.png"), "--high-axes", "z-up-to-y-up"]) == 0
    assert "--high-axes" not in capsys.readouterr().err
    tk.save(fat.high, tmp_path / "aligned.ply")
    assert main(["bake", str(tmp_path / "aligned.ply"), str(tmp_path / "low.obj"), "--size", "64", "-o", str(tmp_path / "aligned.png")]) == 0
    assert np.array_equal(tk.read_image(tmp_path / "fixed.png"), tk.read_image(tmp_path / "aligned.png"))  # turns by 0 and +-1: exact
    check = ["check", str(tmp_path / "high.ply"), str(tmp_path / "low.obj"), str(tmp_path / "fixed.png"), "--views", "2", "--size", "32"]
    assert main([*check, "--high-axes", "z-up-to-y-up"]) == 0  # the check sees the high where the bake did
    assert main(check) == 1
    capsys.readouterr()
    # the module's torus, off-centre, turned: two thirds of the texels miss, so nothing is written
    tk.save(scene.low, tmp_path / "low2.obj")
    tk.save(turn(scene.high, "y-up-to-z-up"), tmp_path / "high2.ply")
    refused = tmp_path / "refused.png"
    code = main(["bake", str(tmp_path / "high2.ply"), str(tmp_path / "low2.obj"), "-o", str(refused), "--size", "64"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and not refused.exists()
    assert len(err) == 1 and "high2.ply: it lines up with low2.obj only when turned z-up-to-y-up" in err[0]
    assert err[0].endswith("try --high-axes z-up-to-y-up; nothing written")
