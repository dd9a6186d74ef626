"""The README's commands, read out of README.md and run on generated files, so that they cannot drift.

The opening command's ``tangentkit`` part and every line of the "## Commands" block are parsed: the
placeholders (HIGH, LOW, OUT.png, ...) become generated files, brackets around optional options are dropped
(the options inside are run, with the values the README shows) and ``--size`` is lowered to keep the test
fast. Each command must exit as the README says (0; ``check``: 0 or 1) and write what the README names.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

import tangentkit as tk
from readme_commands import README, SMALL, commands_block, opening_commands
from tangentkit.cli.main import build_parser, main
from tangentkit.scenes import bumped_torus

@pytest.fixture(scope="module")
def files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("readme")
    scene = bumped_torus(high_resolution=(60, 30), low_resolution=(16, 8))
    tk.save(scene.high, folder / "high.ply")
    tk.save(scene.low, folder / "low.obj")
    tk.save(tk.Mesh(scene.low.positions, scene.low.faces), folder / "bare.obj")  # no UVs: for unwrap
    (folder / "pairs").mkdir()  # for batch: one NAME_high / NAME_low pair
    tk.save(scene.high, folder / "pairs" / "torus_high.ply")
    tk.save(scene.low, folder / "pairs" / "torus_low.obj")
    result = tk.bake_normal_map(scene.high, scene.low, size=64)
    tk.write_image(folder / "map.png", result.image)
    tk.write_image(folder / "texture.png", np.full((8, 8, 3), 0.7, np.float32), bits=8)
    rows, cols = np.indices((32, 32))
    tk.write_image(folder / "height.png", (0.5 + 0.3 * np.sin(cols / 3.0) * np.cos(rows / 4.0)).astype(np.float32))
    return folder


def _substitute(argv: list[str], files: Path, out: Path) -> list[str]:
    command = argv[0]
    names = {
        "HIGH": files / "high.ply",
        "LOW": files / "low.obj",
        "MAP": files / "map.png",
        "MESH": files / "low.obj",
        "TEX": files / "texture.png",
        "HEIGHT.png": files / "height.png",
        "IN": files / ("bare.obj" if command == "unwrap" else "low.obj"),
        "OUT": out / ("batch" if command == "batch" else "unwrapped.obj"),
        "PAIRS": files / "pairs",
        "DIR": out / ("report" if command == "check" else "demo"),
    }
    result = []
    for i, word in enumerate(argv):
        if word in names:
            word = str(names[word])
        elif re.fullmatch(r"[A-Z]+\.(png|glb)", word):  # OUT.png, OUT.glb, MISS.png, NORMAL.png
            word = str(out / word.lower())
        elif i and argv[i - 1] == "--size":
            word = SMALL
        result.append(word)
    return result


def test_the_readme_shows_the_commands_this_test_runs():
    commands = [argv[0] for argv in commands_block()]
    assert commands == ["demo", "unwrap", "tangents", "bake", "check", "render", "height2normal", "bump", "bench", "batch"]
    assert opening_commands() == [["demo", "-o", "tangentkit-demo"]]


@pytest.mark.parametrize("index", range(1, 10))
def test_each_readme_command_runs_on_generated_files(files, tmp_path, index, monkeypatch):
    argv = _substitute(commands_block()[index], files, tmp_path)
    monkeypatch.delenv("TANGENTKIT_BLENDER_PYTHON", raising=False)  # bench: no Blender peer in the tests
    code = main(argv)
    assert code in ((0, 1) if argv[0] == "check" else (0,)), argv
    for word in argv:  # every output the command line names exists
        if word.startswith(str(tmp_path)) and argv[argv.index(word) - 1] in ("-o", "--glb", "--miss-map", "--report", "--out"):
            assert Path(word).exists(), (argv, word)
    if argv[0] == "batch":  # the folder's pair, baked into NAME_{map}.png
        assert (tmp_path / "batch" / "torus_normal.png").is_file()
    if argv[0] == "bench":
        assert (tmp_path / "demo" / "results.csv").is_file()


def test_the_opening_demo_command_writes_the_files_the_readme_names(demo_run):
    """The opening's ``tangentkit demo -o tangentkit-demo`` and the Commands block's demo line are one command
    (the block only spells out the default size); it is run once, small, in a scratch folder (``demo_run``)."""
    opening = opening_commands()[0]
    block = commands_block()[0]
    parser = build_parser()
    assert vars(parser.parse_args(opening)) == vars(parser.parse_args([w if w != "DIR" else "tangentkit-demo" for w in block]))
    assert demo_run.argv[: len(opening)] == opening and demo_run.code == 0
    folder = demo_run.folder
    assert folder.name == "tangentkit-demo"
    opening_text = README[README.index("The first generates") : README.index("![demo preview")]
    named = set(re.findall(r"`([a-z_]+\.(?:png|glb))`", opening_text))
    assert named == {"normal_map.png", "torus.glb", "preview.png"}
    assert sorted(p.name for p in folder.iterdir()) == sorted(named)
