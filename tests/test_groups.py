"""Bake groups: parts named X_high / X_low bake only against each other (tangentkit.bake, groups=...)."""

import numpy as np
import pytest

import tangentkit as tk
from tangentkit.bake.rays import match_groups
from cli_run import run_cli as _cli


def grid(origin, edge_u, edge_v, uv_origin, uv_size, cells, lift=None):
    """A grid over origin + s edge_u + t edge_v, uvs uv_origin + uv_size (s, t); ``lift(s, t)`` moves it along its normal."""
    s, t = np.meshgrid(np.linspace(0, 1, cells + 1), np.linspace(0, 1, cells + 1))
    s, t = s.ravel(), t.ravel()
    edge_u, edge_v = np.asarray(edge_u, float), np.asarray(edge_v, float)
    normal = np.cross(edge_u, edge_v)
    normal /= np.linalg.norm(normal)
    positions = np.asarray(origin, float) + s[:, None] * edge_u + t[:, None] * edge_v
    if lift is not None:
        positions = positions + lift(s, t)[:, None] * normal
    i, j = np.meshgrid(np.arange(cells), np.arange(cells), indexing="ij")
    a = (i * (cells + 1) + j).ravel()
    faces = np.concatenate([np.column_stack([a, a + 1, a + cells + 2]), np.column_stack([a, a + cells + 2, a + cells + 1])])
    uvs = np.asarray(uv_origin, float) + uv_size * np.column_stack([s, t])
    return tk.Mesh(positions, faces, normals=None if lift is not None else np.tile(normal, (len(s), 1)), uvs=uvs)


def joined(meshes, names):
    offsets = np.cumsum([0] + [m.n_vertices for m in meshes[:-1]])
    faces = np.concatenate([m.faces + o for m, o in zip(meshes, offsets)])
    parts = np.concatenate([np.full(m.n_faces, i) for i, m in enumerate(meshes)])
    normals = None if any(m.normals is None for m in meshes) else np.concatenate([m.normals for m in meshes])
    return tk.Mesh(np.concatenate([m.positions for m in meshes]), faces, normals=normals, uvs=np.concatenate([m.uvs for m in meshes]), parts=parts, part_names=tuple(names))


def bump(s, t):
    return 0.02 + 0.01 * np.sin(6 * s) * np.cos(5 * t)


@pytest.fixture(scope="module")
def pair():
    # A: the unit square at z = 0; B: a square tilted 45 degrees through A's middle (they interpenetrate)
    low_a = grid([0, 0, 0], [1, 0, 0], [0, 1, 0], [0.04, 0.04], 0.4, 4)
    low_b = grid([0.2, 0, -0.3], [0.6, 0, 0.6], [0, 1, 0], [0.56, 0.04], 0.4, 5)  # no vertex on A (5 cells)
    # the high parts: the same squares grown by a tenth on every side, bumped
    high_a = grid([-0.1, -0.1, 0], [1.2, 0, 0], [0, 1.2, 0], [0, 0], 1.0, 48, lift=bump)
    high_b = grid([0.14, -0.1, -0.36], [0.72, 0, 0.72], [0, 1.2, 0], [0, 0], 1.0, 48, lift=bump)
    return low_a, low_b, high_a, high_b


MAPS = ("normal", "height", "position", "id")


def test_two_interpenetrating_parts_bake_as_if_each_were_alone(pair):
    low_a, low_b, high_a, high_b = pair
    high = joined([high_a, high_b], ["A_high", "B_high_1"])
    low = joined([low_a, low_b], ["A_low", "B_low"])
    grouped = tk.bake(high, low, maps=MAPS, size=64, padding=2)
    assert set(grouped.groups) == {"A", "B"}
    for part, low_alone, high_alone, name in ((0, low_a, high_a, "A_high"), (1, low_b, high_b, "B_high_1")):
        # alone: the same part, its own high part (named as in the joined file, so its id colour is the same)
        alone = tk.bake(high_alone.replace(parts=np.zeros(high_alone.n_faces, np.int64), part_names=(name,)), low_alone, maps=MAPS, size=64, padding=2)
        assert grouped.groups["AB"[part]] == pytest.approx((alone.front, alone.rear), rel=1e-12)
        where = alone.padded
        for key in MAPS:
            np.testing.assert_allclose(grouped.maps[key][where], alone.maps[key][where], rtol=0, atol=1e-6, err_msg=f"{key} of part {part}")
        assert np.array_equal(grouped.miss_mask[where], alone.miss_mask[where]) and not grouped.miss_mask[where].any()
    # without groups, A's rays near B meet B's high surface first: the maps differ there
    ungrouped = tk.bake(high, low, maps=MAPS, size=64, padding=2, groups="off")
    assert ungrouped.groups == {}
    differs = np.abs(ungrouped.maps["height"] - grouped.maps["height"])[..., 0] > 1e-3
    assert differs[grouped.mask].mean() > 0.02


def test_parts_outside_every_group_bake_against_everything(pair):
    low_a, low_b, high_a, high_b = pair
    high = joined([high_a, high_b], ["A_high", "B_high"])
    low = joined([low_a, low_b], ["A_low", "plate"])  # B's low part is in no group
    # the same extents for both (measured ones differ: each group measures its own)
    grouped = tk.bake(high, low, maps=("height",), size=64, padding=2, front=0.05, rear=0.02)
    free = tk.bake(high, low, maps=("height",), size=64, padding=2, groups="off", front=0.05, rear=0.02)
    right = np.zeros((64, 64), bool)
    right[:, 32:] = True
    where = grouped.mask & right
    assert where.any() and set(grouped.groups) == {"A", "*"}
    np.testing.assert_allclose(grouped.maps["height"][where], free.maps["height"][where], rtol=0, atol=1e-6)
    # and B's rays do meet A's high part there (it is in the way of some)
    alone = tk.bake(high_b, low_b, maps=("height",), size=64, padding=2, front=0.05, rear=0.02)
    assert (np.abs(alone.maps["height"] - grouped.maps["height"])[where] > 1e-3).any()


def test_names_match_with_numbered_suffixes_and_object_material_parts():
    tri = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]
    faces = [[0, 1, 2], [0, 2, 3], [1, 2, 3]]
    high = tk.Mesh(tri, faces, parts=[0, 1, 2], part_names=("bolt_high_1", "bolt_high_2/steel", "nut_high"))
    low = tk.Mesh(tri, faces, parts=[0, 1, 2], part_names=("bolt_low/steel", "nut_low_3", "plate"))
    groups = match_groups(high, low)
    assert groups.names == ("bolt", "nut")
    assert groups.high.tolist() == [0, 0, 1] and groups.low.tolist() == [0, 1, -1]
    assert match_groups(tk.Mesh(tri, faces), tk.Mesh(tri, faces)) is None  # no suffixes: no groups


def test_the_further_rays_of_ao_and_thickness_meet_only_their_own_groups_high_part(pair):
    low_a, low_b, high_a, high_b = pair
    high = joined([high_a, high_b], ["A_high", "B_high_1"])
    low = joined([low_a, low_b], ["A_low", "B_low"])
    maps, options = ("ao", "thickness"), dict(size=48, padding=2, rays=128)
    grouped = tk.bake(high, low, maps=maps, **options)
    ungrouped = tk.bake(high, low, maps=maps, groups="off", **options)
    for part, low_alone, high_alone in ((0, low_a, high_a), (1, low_b, high_b)):
        alone = tk.bake(high_alone, low_alone, maps=maps, **options)
        where = alone.padded
        ao = grouped.maps["ao"][where]
        if part == 0:  # A comes first in the joined mesh: the same samples, the same seeds, the same rays
            np.testing.assert_allclose(ao, alone.maps["ao"][where], rtol=0, atol=1e-6)
            np.testing.assert_allclose(grouped.maps["thickness"][where], alone.maps["thickness"][where], rtol=0, atol=1e-6)
        else:  # B's samples have other seeds (other low triangle numbers): equal up to the noise of 128 rays
            assert np.sqrt(np.mean((ao - alone.maps["ao"][where]) ** 2)) < 0.03
        # without groups, the other part (crossing at 45 degrees) shades each one: far beyond that noise
        assert np.abs(ungrouped.maps["ao"][where] - alone.maps["ao"][where]).max() > 0.2


def test_groups_that_match_nothing_say_which_names_were_seen():
    tri = [[0, 0, 0], [1, 0, 0], [0, 1, 0]]
    high = tk.Mesh(tri, [[0, 1, 2]], parts=[0], part_names=("bolt_high",))
    low = tk.Mesh(tri, [[0, 1, 2]], uvs=[[0, 0], [1, 0], [0, 1]], parts=[0], part_names=("nut_low",))
    with pytest.raises(tk.OptionError, match=r"bake groups match nothing.*high parts \['bolt_high'\], low parts \['nut_low'\]"):
        tk.bake(high, low, size=8, groups="on")  # asked for: no pair is an error
    # by default names that pair nowhere mean no groups (files named bolt_high.ply and nut_low.obj,
    # each one part named after its file): the same bake as with groups off
    alone = tk.bake(high, low, size=8, front=0.1, rear=0.1)
    off = tk.bake(high, low, size=8, groups="off", front=0.1, rear=0.1)
    assert alone.groups == {} and np.array_equal(alone.maps["normal"], off.maps["normal"])
    two = tk.Mesh(tri + [[0, 0, 1]], [[0, 1, 2], [0, 2, 3]], uvs=[[0, 0], [1, 0], [0, 1], [1, 1]], parts=[0, 1], part_names=("bolt_low", "nut_low"))
    with pytest.raises(tk.OptionError, match=r"bake group 'nut' has a low part but no nut_high part"):
        tk.bake(high, two, size=8)
    with pytest.raises(tk.OptionError, match=r"groups must be 'auto', 'on' or 'off', got 'yes'"):
        tk.bake(high, low, size=8, groups="yes")


# ----------------------------------------------------------------------------------------------------
# the command line: bad input is one line, exit 2, no file of any map; --glb carries the colour map


def _write_pair(folder, *, high_names=("A_high",), low_names=("A_low",)):
    """A textured high square 0.01 above a low one, written as OBJ files with their part names."""
    low = grid([0, 0, 0], [1, 0, 0], [0, 1, 0], [0.05, 0.05], 0.9, 2)
    high = grid([-0.1, -0.1, 0.01], [1.2, 0, 0], [0, 1.2, 0], [0, 0], 1.0, 4)
    lines = []
    for mesh, path, names in ((high, folder / "high.obj", high_names), (low, folder / "low.obj", low_names)):
        with open(path, "w") as file:
            if mesh is high:
                file.write("mtllib high.mtl\n")
            for x, y, z in mesh.positions.tolist():
                file.write(f"v {x!r} {y!r} {z!r}\n")
            for u, v in mesh.uvs.tolist():
                file.write(f"vt {u!r} {v!r}\n")
            half = mesh.n_faces // len(names)
            for index, face in enumerate((mesh.faces + 1).tolist()):
                if index % half == 0 and index // half < len(names):
                    file.write(f"o {names[index // half]}\n" + ("usemtl skin\n" if mesh is high else ""))
                file.write("f " + " ".join(f"{i}/{i}" for i in face) + "\n")
    (folder / "high.mtl").write_text("newmtl skin\nmap_Kd -s 1 1 1 skin.png\n")
    rows, columns = np.indices((16, 16))
    tk.write_image(folder / "skin.png", np.stack([columns / 15, rows / 15, np.full((16, 16), 0.5)], axis=-1), bits=8, color_space="sRGB")
    return folder / "high.obj", folder / "low.obj"


def test_cli_bakes_color_and_id_with_groups_and_puts_the_colour_in_the_glb(tmp_path, capsys):
    import json

    import OpenImageIO as oiio

    high, low = _write_pair(tmp_path)
    code, out = _cli(capsys, ["bake", str(high), str(low), "-o", str(tmp_path / "m_{map}.png"), "--size", "32", "--maps", "normal,color,id,ao", "--rays", "4", "--glb", str(tmp_path / "m.glb")])
    assert code == 0, out.err
    assert "1 bake group (A)" in out.out and "color (sRGB)" in out.out
    source = oiio.ImageInput.open(str(tmp_path / "m_color.png"))
    assert "srgb" in source.spec().get_string_attribute("oiio:ColorSpace").lower()  # sRGB stays sRGB, and says so
    source.close()
    assert "lin" in tk.io.read_texture(tk.Texture(str(tmp_path / "m_id.png")))[1]
    colour = tk.read_image(tmp_path / "m_color.png")
    assert 0.2 < colour[16, 16, 0] < 0.8 and abs(colour[16, 16, 2] - 0.5) < 0.01  # the texture's ramp, through its UVs
    glb = tk.load(tmp_path / "m.glb")
    assert glb.texture is not None and glb.texture.color_space == "sRGB" and glb.texture.data is not None
    pixels, space = tk.io.read_texture(glb.texture)
    assert space == "sRGB" and np.allclose(pixels[8:24, 8:24, :3], colour[8:24, 8:24], atol=1 / 255 + 1e-6)


@pytest.mark.parametrize(
    "case, message",
    [
        ("no colours", "has neither vertex colours nor a base-colour texture"),
        ("bad texture", "skin.png: cannot read image"),
        ("unknown map", "unknown map 'gloss'; known maps: normal, height, position, ao, bent, thickness, curvature, id, color"),
        ("groups", "bake groups match nothing: no X_high part has an X_low part (high parts ['A_high'], low parts ['B_low'])"),
    ],
)
def test_cli_bad_input_is_one_line_exit_2_and_no_file(tmp_path, capsys, case, message):
    high, low = _write_pair(tmp_path, low_names=("B_low",) if case == "groups" else ("A_low",))
    maps = "normal,gloss" if case == "unknown map" else "normal,id" if case == "groups" else "normal,color"
    if case == "no colours":
        (tmp_path / "high.mtl").write_text("newmtl skin\n")
    if case == "bad texture":
        (tmp_path / "skin.png").write_bytes(b"\x89PNG\r\n\x1a\nbroken")
    before = set(tmp_path.iterdir())
    groups = ["--groups", "on"] if case == "groups" else []
    code, out = _cli(capsys, ["bake", str(high), str(low), "-o", str(tmp_path / "m.png"), "--size", "16", "--maps", maps, "--glb", str(tmp_path / "m.glb"), *groups])
    assert code == 2 and out.err.count("\n") == 1 and message in out.err, out.err
    assert set(tmp_path.iterdir()) == before  # no map, no glb, no temporary
