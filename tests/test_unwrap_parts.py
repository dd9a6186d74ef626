"""unwrap keeps a mesh's parts (OBJ objects, glTF nodes, the X_low names of bake groups) and its vertex colours."""

from __future__ import annotations

import re

import numpy as np
import pytest
from test_groups import grid, joined
from test_unwrap import box, messages, run_cli

import tangentkit as tk
from cli_run import run_cli as _cli


def write_two_objects(path, names, *, colours=True):
    """Two boxes side by side as an OBJ with one ``o`` line each (and ``v x y z r g b`` colours)."""
    left, right = box(3), box(2, size=(0.5, 1.0, 2.0))
    positions = np.concatenate([left.positions - (1.5, 0, 0), right.positions + (1.5, 0, 0)])
    faces = [left.faces, right.faces + left.n_vertices]
    # a colour per vertex that no two vertices share: the position, mapped into [0, 1]
    rgb = (positions - positions.min(axis=0)) / np.ptp(positions, axis=0)
    with open(path, "w") as file:
        for p, c in zip(positions.tolist(), rgb.tolist()):
            file.write("v " + " ".join(repr(x) for x in p + (c if colours else [])) + "\n")
        for name, part in zip(names, faces):
            file.write(f"o {name}\n")
            for face in (part + 1).tolist():
                file.write("f " + " ".join(map(str, face)) + "\n")
    parts = np.repeat([0, 1], [len(f) for f in faces])
    return positions, np.concatenate(faces), rgb, parts


@pytest.mark.parametrize("names", [("left", "right"), ("bolt_low", "nut_low")])
def test_cli_unwrap_to_obj_keeps_the_objects_and_colours(tmp_path, names):
    positions, faces, rgb, parts = write_two_objects(tmp_path / "in.obj", names)
    done = run_cli(tmp_path / "in.obj", "-o", tmp_path / "out.obj", "--resolution", 128, "--padding", 2, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert messages(done.stderr) == []
    text = (tmp_path / "out.obj").read_text()
    assert re.findall(r"^o (.*)$", text, flags=re.M) == list(names)  # one line per object, in order
    out = tk.load(tmp_path / "out.obj")
    assert out.part_names == names
    np.testing.assert_array_equal(out.parts, parts)  # per face, same faces, same order
    np.testing.assert_array_equal(out.positions[out.faces], positions[faces])
    # every corner keeps its input vertex's colour, on both sides of every new seam (OBJ stores colours
    # with 17 digits; the reader rounds sRGB colours through nothing)
    np.testing.assert_allclose(out.colors[out.faces][..., :3], rgb[faces], rtol=0, atol=1e-12)
    assert out.uvs is not None and out.normals is not None
    # the summary line counts the mesh that was written
    summary = done.stdout.strip()
    assert done.stdout.count("\n") == 1 and summary.startswith("unwrap: ") and summary.endswith(f"-> {tmp_path / 'out.obj'}")
    counts = re.match(r"unwrap: (\d+) faces, (\d+) vertices, (\d+) charts", summary)
    assert counts is not None, summary
    assert (int(counts[1]), int(counts[2])) == (out.n_faces, out.n_vertices) == (len(faces), len(np.unique(out.faces)))
    assert int(counts[3]) == 12  # two boxes, six sides each


def test_library_unwrap_keeps_parts_colours_and_colour_space():
    left, right = box(2), box(3)
    n = left.n_vertices
    positions = np.concatenate([left.positions, right.positions + 3.0])
    colors = np.column_stack([np.linspace(0, 1, len(positions)), np.zeros(len(positions)), np.ones(len(positions)), np.linspace(1, 0, len(positions))])
    parts = np.repeat([1, 0], [left.n_faces, right.n_faces])  # part indices need not follow the face order
    mesh = tk.Mesh(positions, np.concatenate([left.faces, right.faces + n]), colors=colors, color_space="linear", parts=parts, part_names=("b", "a"))
    result = tk.unwrap(mesh, resolution=128, padding=2)
    out = result.mesh
    assert out.part_names == ("b", "a") and out.color_space == "linear"
    np.testing.assert_array_equal(out.parts, parts)
    np.testing.assert_array_equal(out.colors, colors[result.vertex_map])  # RGBA, with alpha, per output vertex
    assert result.charts == 12 and out.n_vertices > mesh.n_vertices  # split at the seams, colours along
    # a mesh without parts stays one, named as before
    plain = tk.unwrap(tk.Mesh(positions, mesh.faces, name="scene"), resolution=128, padding=2).mesh
    assert plain.parts is None and plain.part_names == () and plain.name == "scene" and plain.colors is None



def bump(s, t):
    return 0.02 + 0.01 * np.sin(6 * s) * np.cos(5 * t)


def test_bake_groups_still_pair_after_cli_unwrap(tmp_path, capsys):
    # A: the unit square; B: a square tilted through A's middle (they interpenetrate): without groups,
    # A's rays near B meet B's high surface
    low_a = grid([0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0], 1.0, 4)
    low_b = grid([0.2, 0, -0.3], [0.6, 0, 0.6], [0, 1, 0], [0, 0], 1.0, 5)
    high_a = grid([-0.1, -0.1, 0], [1.2, 0, 0], [0, 1.2, 0], [0, 0], 1.0, 48, lift=bump)
    high_b = grid([0.14, -0.1, -0.36], [0.72, 0, 0.72], [0, 1.2, 0], [0, 0], 1.0, 48, lift=bump)
    tk.save(joined([high_a, high_b], ["A_high", "B_high"]), tmp_path / "scene_high.obj")
    tk.save(joined([low_a, low_b], ["A_low", "B_low"]), tmp_path / "scene_low.obj")
    code, out = _cli(capsys, ["unwrap", str(tmp_path / "scene_low.obj"), "-o", str(tmp_path / "scene_low_uv.obj"), "--resolution", "64", "--padding", "2"])
    assert code == 0, out.err
    code, out = _cli(capsys, ["bake", str(tmp_path / "scene_high.obj"), str(tmp_path / "scene_low_uv.obj"), "-o", str(tmp_path / "m_{map}.png"),
                              "--size", "64", "--padding", "2", "--maps", "height", "--groups", "on"])
    assert code == 0, out.err
    assert "2 bake groups (A, B)" in out.out

    # each group bakes as if its part were alone: the unwrapped low part against its own high part
    high, low = tk.load(tmp_path / "scene_high.obj"), tk.load(tmp_path / "scene_low_uv.obj")
    assert low.part_names == ("A_low", "B_low")
    grouped = tk.bake(high, low, maps=("height",), size=64, padding=2)
    assert set(grouped.groups) == {"A", "B"}
    for part, high_alone, name in ((0, high_a, "A_high"), (1, high_b, "B_high")):
        used, faces = np.unique(low.faces[low.parts == part], return_inverse=True)
        low_alone = tk.Mesh(low.positions[used], faces.reshape(-1, 3), normals=low.normals[used], uvs=low.uvs[used])
        alone = tk.bake(high_alone.replace(parts=np.zeros(high_alone.n_faces, np.int64), part_names=(name,)), low_alone, maps=("height",), size=64, padding=2)
        where = alone.mask  # the texels the part covers (border rings may lie nearer another part's chart)
        assert where.sum() > 100
        np.testing.assert_allclose(grouped.maps["height"][where], alone.maps["height"][where], rtol=0, atol=1e-6, err_msg=f"part {part}")
    ungrouped = tk.bake(high, low, maps=("height",), size=64, padding=2, groups="off")
    differs = np.abs(ungrouped.maps["height"] - grouped.maps["height"])[..., 0] > 1e-3
    assert differs[grouped.mask].mean() > 0.01  # where B passes through A
