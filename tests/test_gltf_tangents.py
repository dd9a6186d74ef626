"""tangentkit tangents on glTF input: TANGENT added to the file's own document, everything else kept."""

from __future__ import annotations

import json
import struct
import warnings
from pathlib import Path

import numpy as np
import pytest

import tangentkit as tk
from tangentkit.cli.main import main
from tangentkit.io import _gltf

CORPUS = Path(__file__).parent / "data" / "corpus"


def glb(document: dict, arrays: list) -> bytes:
    """A GLB of ``document`` whose buffer views 0, 1, ... hold ``arrays`` (each 4-byte aligned)."""
    chunks, views, length = [], [], 0
    for array in arrays:
        data = np.ascontiguousarray(array).tobytes()
        pad = (-length) % 4
        chunks.append(b"\0" * pad + data)
        views.append({"buffer": 0, "byteOffset": length + pad, "byteLength": len(data)})
        length += pad + len(data)
    binary = b"".join(chunks) + b"\0" * ((-length) % 4)
    document = dict(document, bufferViews=views, buffers=[{"byteLength": len(binary)}])
    text = json.dumps(document).encode()
    text += b" " * ((-len(text)) % 4)
    body = struct.pack("<II", len(text), 0x4E4F534A) + text + struct.pack("<II", len(binary), 0x004E4942) + binary
    return struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body


def accessor(view: int, values: np.ndarray, kind: str, component: int, **extra) -> dict:
    return {"bufferView": view, "componentType": component, "count": len(values), "type": kind, **extra}


def rich_scene():
    """A skinned, animated, morphing grid whose UVs mirror one half (MikkTSpace splits its middle column),
    with two UV sets, a normalized colour, joints and weights, a 1-byte custom attribute (on 1-byte strides,
    which glTF does not allow for vertex attributes) and a second primitive without UVs; a material, bones
    under a turned node, an animation, extras."""
    xs, ys = np.meshgrid(np.arange(3.0), np.arange(3.0))
    positions = np.column_stack([xs.ravel(), ys.ravel(), 0.1 * (xs * ys).ravel()]).astype("<f4")
    normals = np.tile([0.0, 0.0, 1.0], (9, 1)).astype("<f4")
    u = np.abs(xs.ravel() - 1.0)  # mirrored about the middle column
    uv0 = np.column_stack([u, ys.ravel() / 2]).astype("<f4")
    uv1 = np.column_stack([xs.ravel() / 2, 1 - ys.ravel() / 2]).astype("<f4")
    colors = (np.arange(36).reshape(9, 4) * 7 % 256).astype("u1")
    joints = np.tile([0, 1, 0, 0], (9, 1)).astype("u1")
    weights = np.column_stack([0.75 - xs.ravel() / 8, 0.25 + xs.ravel() / 8, np.zeros(9), np.zeros(9)]).astype("<f4")
    ids = np.arange(9, dtype="u1")
    morph = np.column_stack([np.zeros(9), np.zeros(9), ys.ravel()]).astype("<f4")
    quads = [(0, 1, 4, 3), (1, 2, 5, 4), (3, 4, 7, 6), (4, 5, 8, 7)]
    faces = np.array([[a, b, c] for a, b, c, d in quads] + [[a, c, d] for a, b, c, d in quads], dtype="<u2")
    lone = np.array([[0, 0, 1], [1, 0, 1], [0, 1, 1]], dtype="<f4")
    inverse = np.tile(np.eye(4, dtype="<f4").reshape(1, 16), (2, 1))
    times = np.array([0.0, 1.0], dtype="<f4")
    moves = np.array([[0, 0, 0], [0, 0, 1]], dtype="<f4")
    still = np.zeros((3, 3), dtype="<f4")
    arrays = [positions, normals, uv0, uv1, colors, joints, weights, ids, morph, faces.reshape(-1), lone, inverse, times, moves, still]
    a = [
        accessor(0, positions, "VEC3", 5126, min=positions.min(0).tolist(), max=positions.max(0).tolist()),
        accessor(1, normals, "VEC3", 5126), accessor(2, uv0, "VEC2", 5126), accessor(3, uv1, "VEC2", 5126),
        accessor(4, colors, "VEC4", 5121, normalized=True), accessor(5, joints, "VEC4", 5121), accessor(6, weights, "VEC4", 5126),
        accessor(7, ids, "SCALAR", 5121), accessor(8, morph, "VEC3", 5126, min=morph.min(0).tolist(), max=morph.max(0).tolist()),
        accessor(9, faces.reshape(-1), "SCALAR", 5123), accessor(10, lone, "VEC3", 5126, min=lone.min(0).tolist(), max=lone.max(0).tolist()),
        accessor(11, inverse, "MAT4", 5126), accessor(12, times, "SCALAR", 5126, min=[0.0], max=[1.0]), accessor(13, moves, "VEC3", 5126),
        accessor(14, still, "VEC3", 5126, min=[0.0] * 3, max=[0.0] * 3),
    ]
    document = {
        "asset": {"version": "2.0", "generator": "a test"},
        "extras": {"kept": True},
        "scene": 0,
        "scenes": [{"nodes": [0, 1]}],
        "nodes": [
            {"name": "root", "children": [2, 3], "rotation": [0.0, 0.0, 0.7071068, 0.7071068]},
            {"name": "grid", "mesh": 0, "skin": 0},
            {"name": "bone0"}, {"name": "bone1", "translation": [2.0, 0.0, 0.0]},
        ],
        "skins": [{"joints": [2, 3], "inverseBindMatrices": 11}],
        "animations": [{"channels": [{"sampler": 0, "target": {"node": 3, "path": "translation"}}],
                        "samplers": [{"input": 12, "output": 13}]}],
        "materials": [{"name": "Chrome", "pbrMetallicRoughness": {"metallicFactor": 1.0, "roughnessFactor": 0.2, "baseColorFactor": [0.8, 0.1, 0.1, 1.0]}}],
        "meshes": [{"name": "Grid", "weights": [0.0], "primitives": [
            {"attributes": {"POSITION": 0, "NORMAL": 1, "TEXCOORD_0": 2, "TEXCOORD_1": 3, "COLOR_0": 4, "JOINTS_0": 5, "WEIGHTS_0": 6, "_ID": 7},
             "indices": 9, "material": 0, "targets": [{"POSITION": 8}]},
            {"attributes": {"POSITION": 10}, "targets": [{"POSITION": 14}]},
        ]}],
        "accessors": a,
    }
    return document, arrays, faces.astype(np.int64)


def read(path: Path):
    document, binary = _gltf._document(path, path.read_bytes())
    buffers = _gltf._Buffers(path, document, binary)
    return document, lambda index: _gltf._raw_accessor(document, buffers, index, "test")[1]


def test_a_glb_keeps_its_nodes_materials_skins_and_animations_and_every_attribute_goes_with_its_vertex(tmp_path, capsys):
    document, arrays, faces = rich_scene()
    source = tmp_path / "scene.glb"
    source.write_bytes(glb(document, arrays))
    assert main(["tangents", str(source), "-o", str(tmp_path / "out.glb")]) == 0
    line = capsys.readouterr().out
    assert "1 primitive of 1 mesh with mikktspace tangents" in line and "1 primitive left as they were (1 without the UV set" in line
    out, rows = read(tmp_path / "out.glb")
    for key in ("asset", "extras", "scene", "scenes", "nodes", "materials"):
        assert out[key] == document[key], key
    # skins and animations as they were, their accessors renumbered (their data is compared below)
    assert out["skins"][0]["joints"] == [2, 3] and out["animations"][0]["channels"] == document["animations"][0]["channels"]
    grid, lone = out["meshes"][0]["primitives"]
    assert out["meshes"][0]["weights"] == [0.0] and grid["material"] == 0
    assert set(grid["attributes"]) == set(document["meshes"][0]["primitives"][0]["attributes"]) | {"TANGENT"}
    new_faces = rows(grid["indices"]).reshape(-1, 3).astype(np.int64)
    assert len(new_faces) == len(faces)
    # every corner's every attribute (and morph target) is the input corner's, bit for bit
    names = {0: "POSITION", 1: "NORMAL", 2: "TEXCOORD_0", 3: "TEXCOORD_1", 4: "COLOR_0", 5: "JOINTS_0", 6: "WEIGHTS_0", 7: "_ID"}
    for view, name in names.items():
        written = rows(grid["attributes"][name])
        assert written.dtype == arrays[view].dtype
        assert np.array_equal(written[new_faces], arrays[view].reshape(len(arrays[view]), -1)[faces]), name
    assert np.array_equal(rows(grid["targets"][0]["POSITION"])[new_faces], arrays[8][faces])
    # the frames are MikkTSpace's of the primitive in its own space, UVs as tangentkit reads them (v up)
    uv = arrays[2].astype(np.float64)
    expected = tk.corner_tangents(arrays[0].astype(np.float64), arrays[1].astype(np.float64), np.column_stack([uv[:, 0], 1 - uv[:, 1]]), faces)
    tangents = rows(grid["attributes"]["TANGENT"]).astype(np.float64)
    assert np.allclose(tangents[new_faces].reshape(-1, 4), expected, atol=1e-6)
    assert set(np.unique(expected[:, 3])) == {-1.0, 1.0}  # the mirror is there: the middle column is split
    assert len(rows(grid["attributes"]["POSITION"])) == len({(v, tuple(t)) for v, t in zip(faces.reshape(-1), expected.round(6))}) == 12
    # the primitive without UVs, the skin's matrices and the animation's keys are the input's bytes
    assert set(lone["attributes"]) == {"POSITION"} and np.array_equal(rows(lone["attributes"]["POSITION"]), arrays[10])
    skin_matrices = out["accessors"][out["skins"][0]["inverseBindMatrices"]]
    view = out["bufferViews"][skin_matrices["bufferView"]]
    assert skin_matrices["type"] == "MAT4" and view["byteLength"] == arrays[11].nbytes
    assert np.array_equal(rows(out["animations"][0]["samplers"][0]["output"]), arrays[13])
    # the 1-byte custom attribute is laid out on 4-byte strides, as glTF wants vertex attributes
    assert out["bufferViews"][out["accessors"][grid["attributes"]["_ID"]]["bufferView"]]["byteStride"] == 4
    # what nothing names any more is gone: the grid's old attributes, indices and morph target
    assert len(out["accessors"]) == len(document["accessors"]) - 10 + 11
    with pytest.warns(tk.DegenerateGeometryWarning, match="1 have no TEXCOORD_0"):  # the lone triangle
        assert tk.load(tmp_path / "out.glb").n_faces == 9  # and it reads back


def test_the_uv_set_of_the_normal_texture_gives_the_frames(tmp_path):
    document, arrays, faces = rich_scene()
    document["materials"][0]["normalTexture"] = {"index": 0, "texCoord": 1}
    document.update(images=[{"uri": "data:image/png;base64,"}], textures=[{"source": 0}])
    del document["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"]  # only set 1: still given tangents
    (tmp_path / "scene.glb").write_bytes(glb(document, arrays))
    assert main(["tangents", str(tmp_path / "scene.glb"), "-o", str(tmp_path / "out.glb")]) == 0
    out, rows = read(tmp_path / "out.glb")
    grid = out["meshes"][0]["primitives"][0]
    uv = arrays[3].astype(np.float64)
    expected = tk.corner_tangents(arrays[0].astype(np.float64), arrays[1].astype(np.float64), np.column_stack([uv[:, 0], 1 - uv[:, 1]]), faces)
    new_faces = rows(grid["indices"]).reshape(-1, 3)
    assert np.allclose(rows(grid["attributes"]["TANGENT"]).astype(np.float64)[new_faces].reshape(-1, 4), expected, atol=1e-6)
    assert np.all(expected[:, 3] == 1.0)  # set 1 is not mirrored: no vertex split
    assert len(rows(grid["attributes"]["POSITION"])) == 9


def test_blenders_files_get_the_frames_of_each_mesh_in_its_own_space(tmp_path):
    """Blender's exports (nodes turned, scaled unevenly and mirrored; a .gltf with its .bin; a texture): each
    primitive's TANGENT is MikkTSpace's of that primitive as stored, in its mesh's own space, as an engine
    computes it (a world-space frame under the uneven scale would differ), and the nodes and materials stay."""
    for name in ("blender_nodes.glb", "blender_nodes.gltf", "blender_texture.glb"):
        out = tmp_path / f"{name}.glb"
        assert main(["tangents", str(CORPUS / name), "-o", str(out)]) == 0
        after, rows = read(out)
        checked = 0
        for mesh in after["meshes"]:
            for primitive in mesh["primitives"]:
                a = primitive["attributes"]
                faces = rows(primitive["indices"]).reshape(-1, 3).astype(np.int64)
                uv = rows(a["TEXCOORD_0"]).astype(np.float64)
                expected = tk.corner_tangents(rows(a["POSITION"]).astype(np.float64), rows(a["NORMAL"]).astype(np.float64),
                                              np.column_stack([uv[:, 0], 1 - uv[:, 1]]), faces)
                corners = rows(a["TANGENT"]).astype(np.float64)[faces.reshape(-1)]
                assert np.allclose(corners[:, :3], expected[:, :3], atol=1e-6) and np.array_equal(corners[:, 3], expected[:, 3]), name
                checked += 1
        before, _ = _gltf._document(CORPUS / name, (CORPUS / name).read_bytes())
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", ".*node 'parent' and 1 more scales its mesh unevenly")  # Blender's node file (test_io)
            assert checked == sum(len(m["primitives"]) for m in before["meshes"]) and tk.load(out).n_faces == tk.load(CORPUS / name).n_faces
        assert after["nodes"] == before["nodes"] and after.get("materials") == before.get("materials"), name
        assert "uri" not in after["buffers"][0]  # one GLB, whatever buffers or files the input had


def test_an_image_beside_a_gltf_goes_into_the_output(tmp_path):
    document, arrays, _ = rich_scene()
    png = (CORPUS / "blender_texture.png").read_bytes()
    (tmp_path / "skin.png").write_bytes(png)
    document.update(images=[{"uri": "skin.png"}], textures=[{"source": 0}])
    document["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"] = {"index": 0}
    glb_data = glb(document, arrays)
    (tmp_path / "scene.glb").write_bytes(glb_data)
    (tmp_path / "elsewhere").mkdir()
    assert main(["tangents", str(tmp_path / "scene.glb"), "-o", str(tmp_path / "elsewhere" / "out.gltf")]) == 0
    out, _ = _gltf._document(tmp_path / "elsewhere" / "out.gltf", (tmp_path / "elsewhere" / "out.gltf").read_bytes())
    image = out["images"][0]
    assert "uri" not in image and image["mimeType"] == "image/png"
    buffers = _gltf._Buffers(tmp_path / "elsewhere" / "out.gltf", out, b"")
    view, raw, start, length = _gltf._buffer_view(out, buffers, image["bufferView"])
    assert raw[start : start + length] == png


def test_an_image_given_as_a_data_uri_goes_into_the_glb_buffer(tmp_path):
    # Khronos's glTF-Embedded samples carry their images as data URIs; a GLB keeps none (the validator
    # warns DATA_URI_GLB): the bytes go into the binary chunk with the URI's media type
    import base64

    document, arrays, _ = rich_scene()
    png = (CORPUS / "blender_texture.png").read_bytes()
    document.update(images=[{"uri": "data:image/png;base64," + base64.b64encode(png).decode()}], textures=[{"source": 0}])
    document["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"] = {"index": 0}
    (tmp_path / "scene.glb").write_bytes(glb(document, arrays))
    assert main(["tangents", str(tmp_path / "scene.glb"), "-o", str(tmp_path / "out.glb")]) == 0
    out, binary = _gltf._document(tmp_path / "out.glb", (tmp_path / "out.glb").read_bytes())
    image = out["images"][0]
    assert "uri" not in image and image["mimeType"] == "image/png"
    view = out["bufferViews"][image["bufferView"]]
    assert binary[view["byteOffset"] : view["byteOffset"] + view["byteLength"]] == png
    # a data URI that is not base64 is one line naming the image, and no file
    document["images"][0]["uri"] = "data:image/png,rawbytes"
    (tmp_path / "bad.glb").write_bytes(glb(document, arrays))
    assert main(["tangents", str(tmp_path / "bad.glb"), "-o", str(tmp_path / "bad_out.glb")]) == 2
    assert not (tmp_path / "bad_out.glb").exists()


def test_an_unknown_extension_keeps_every_old_accessor(tmp_path):
    document, arrays, _ = rich_scene()
    document["extensionsUsed"] = ["VENDOR_something"]
    (tmp_path / "scene.glb").write_bytes(glb(document, arrays))
    assert main(["tangents", str(tmp_path / "scene.glb"), "-o", str(tmp_path / "out.glb")]) == 0
    out, _ = read(tmp_path / "out.glb")
    assert len(out["accessors"]) == len(document["accessors"]) + 11  # it might name any of them
    assert out["accessors"][: len(document["accessors"])][11]["type"] == "MAT4"


def test_a_glb_without_uvs_is_one_line_and_no_file(tmp_path, capsys):
    document, arrays, _ = rich_scene()
    del document["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"]
    (tmp_path / "scene.glb").write_bytes(glb(document, arrays))
    assert main(["tangents", str(tmp_path / "scene.glb"), "-o", str(tmp_path / "out.glb")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "scene.glb: no triangle primitive has UVs" in err and "tangentkit unwrap" in err
    assert not (tmp_path / "out.glb").exists()


@pytest.mark.parametrize("method", ["mikktspace", "lengyel"])
def test_a_primitive_without_normals_gets_tangentkits_smooth_normals(tmp_path, method):
    document, arrays, faces = rich_scene()
    del document["meshes"][0]["primitives"][0]["attributes"]["NORMAL"]
    (tmp_path / "scene.glb").write_bytes(glb(document, arrays))
    assert main(["tangents", str(tmp_path / "scene.glb"), "-o", str(tmp_path / "out.glb"), "--method", method]) == 0
    out, rows = read(tmp_path / "out.glb")
    grid = out["meshes"][0]["primitives"][0]
    new_faces = rows(grid["indices"]).reshape(-1, 3)
    smooth = tk.Mesh(arrays[0].astype(np.float64), faces).vertex_normals()
    assert np.allclose(rows(grid["attributes"]["NORMAL"])[new_faces].reshape(-1, 3), smooth[faces].reshape(-1, 3), atol=1e-6)


def test_a_sparse_morph_target_as_blender_writes_shape_keys_goes_with_its_vertices(tmp_path):
    document, arrays, faces = rich_scene()
    rows_changed = np.array([6, 7, 8], dtype="<u1")  # the top row lifts; the rest of the target is zeros
    lift = np.tile([0.0, 0.0, 2.0], (3, 1)).astype("<f4")
    arrays += [rows_changed, lift]
    dense = np.zeros((9, 3), dtype="<f4")
    dense[rows_changed] = lift
    document["accessors"][8] = {
        "componentType": 5126, "count": 9, "type": "VEC3", "min": [0.0, 0.0, 0.0], "max": [0.0, 0.0, 2.0],
        "sparse": {"count": 3, "indices": {"bufferView": 15, "componentType": 5121}, "values": {"bufferView": 16}},
    }
    (tmp_path / "scene.glb").write_bytes(glb(document, arrays))
    assert main(["tangents", str(tmp_path / "scene.glb"), "-o", str(tmp_path / "out.glb")]) == 0
    out, rows = read(tmp_path / "out.glb")
    grid = out["meshes"][0]["primitives"][0]
    new_faces = rows(grid["indices"]).reshape(-1, 3)
    target = out["accessors"][grid["targets"][0]["POSITION"]]
    assert "sparse" not in target and target["max"] == [0.0, 0.0, 2.0]
    assert np.array_equal(rows(grid["targets"][0]["POSITION"])[new_faces], dense[faces])


def test_a_texture_transforms_uv_set_overrides_the_normal_textures():
    from tangentkit.io._gltf_tangents import _uv_set

    materials = [{"normalTexture": {"index": 0, "texCoord": 1}},
                 {"normalTexture": {"index": 0, "texCoord": 1, "extensions": {"KHR_texture_transform": {"texCoord": 2}}}}, {}]
    assert [_uv_set(materials, {"material": i}) for i in (0, 1, 2)] == [1, 2, 0] and _uv_set(materials, {}) == 0


def test_bake_glb_of_a_gltf_low_is_that_file_with_the_bakes_frames_and_maps(tmp_path, capsys):
    """bake --glb onto Blender's node file (a turned, unevenly scaled parent and a mirrored node): the output is
    the low's own document, and read back through its nodes its TANGENT is the bake's frames, corner for corner
    (so a renderer decodes the map as it was encoded, whatever the nodes do)."""
    low_path = CORPUS / "blender_nodes.glb"
    argv = ["bake", str(low_path), str(low_path), "-o", str(tmp_path / "m.png"), "--size", "64", "--maps", "normal,ao", "--rays", "4",
            "--glb", str(tmp_path / "baked.glb")]
    assert main(argv) == 0
    assert "scales its mesh unevenly" not in capsys.readouterr().err  # the file's TANGENT is what the bake encoded with
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        low, written = tk.load(low_path), tk.load(tmp_path / "baked.glb")
        baked = tk.bake(low, low, maps=("normal",), size=64)
    corners = written.tangents[written.faces.reshape(-1)]
    assert written.n_faces == low.n_faces and np.allclose(corners[:, :3], baked.tangents[:, :3], atol=1e-6)
    assert np.array_equal(corners[:, 3], baked.tangents[:, 3]) and set(np.unique(corners[:, 3])) == {-1.0, 1.0}
    assert np.allclose(corners[:, :3], low.corners("tangents")[:, :3], atol=1e-6)  # the file's own TANGENT, baked with and kept
    out, _ = read(tmp_path / "baked.glb")
    before, _ = _gltf._document(low_path, low_path.read_bytes())
    assert out["nodes"] == before["nodes"] and len(out["meshes"]) == len(before["meshes"])
    material = out["materials"][0]  # the file had none: one for every primitive, with both maps
    assert {p["material"] for m in out["meshes"] for p in m["primitives"]} == {0}
    assert material["normalTexture"]["texCoord"] == 0 and "occlusionTexture" in material
    image = out["images"][out["textures"][material["normalTexture"]["index"]]["source"]]
    assert image["mimeType"] == "image/png"


def test_bake_glb_of_a_gltf_low_keeps_its_materials_skin_and_attributes(tmp_path):
    document, arrays, faces = rich_scene()
    del document["meshes"][0]["primitives"][1]  # the triangle without UVs: a bake needs every face's UVs
    document["meshes"][0]["primitives"][0].pop("targets")
    document["meshes"][0].pop("weights")
    (tmp_path / "low.glb").write_bytes(glb(document, arrays))
    assert main(["bake", str(tmp_path / "low.glb"), str(tmp_path / "low.glb"), "-o", str(tmp_path / "m.png"), "--size", "32",
                 "--glb", str(tmp_path / "baked.glb")]) == 0
    out, rows = read(tmp_path / "baked.glb")
    chrome = out["materials"][0]
    assert chrome["name"] == "Chrome" and chrome["pbrMetallicRoughness"] == document["materials"][0]["pbrMetallicRoughness"]
    assert chrome["normalTexture"] == {"index": 0, "texCoord": 0} and out["skins"][0]["joints"] == [2, 3]
    grid = out["meshes"][0]["primitives"][0]
    new_faces = rows(grid["indices"]).reshape(-1, 3)
    for view, name in ((5, "JOINTS_0"), (6, "WEIGHTS_0"), (3, "TEXCOORD_1")):
        assert np.array_equal(rows(grid["attributes"][name])[new_faces], arrays[view][faces]), name
