import json
import warnings
import re
import struct
from pathlib import Path

import numpy as np
import pytest

import tangentkit as tk
from tangentkit.io import atomic_path


def seam_mesh():
    """Two triangles sharing an edge in space but not in UV: the seam must survive every format."""
    positions = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=np.float64)
    positions += 1e-9 * np.arange(18).reshape(6, 3)  # digits that a float32 or short-decimal writer would lose
    uvs = np.array([[0, 0], [0.5, 0], [0.5, 0.5], [0.75, 0.75], [1.0, 1.0], [0.75, 1.0]])
    normals = np.tile([0.0, 0.0, 1.0], (6, 1))
    tangents = np.array([[1, 0, 0, 1]] * 3 + [[0, 1, 0, -1]] * 3, dtype=np.float64)
    return tk.Mesh(positions, [[0, 1, 2], [3, 4, 5]], normals=normals, uvs=uvs, tangents=tangents)


@pytest.mark.parametrize("suffix", [".obj", ".ply"])
def test_obj_and_ply_round_trip_exactly(tmp_path, suffix):
    mesh = seam_mesh()
    tk.save(mesh, tmp_path / f"m{suffix}")
    back = tk.load(tmp_path / f"m{suffix}")
    assert back.n_vertices == 6  # nothing merged
    assert np.array_equal(back.faces, mesh.faces)
    assert np.array_equal(back.positions, mesh.positions)
    assert np.array_equal(back.uvs, mesh.uvs)
    assert np.array_equal(back.normals, mesh.normals)


@pytest.mark.parametrize("suffix", [".glb", ".gltf"])
def test_gltf_keeps_tangents_and_flips_v_once(tmp_path, suffix):
    mesh = seam_mesh()
    tk.save(mesh, tmp_path / f"m{suffix}")
    back = tk.load(tmp_path / f"m{suffix}")
    assert back.n_vertices == 6 and np.array_equal(back.faces, mesh.faces)
    assert np.allclose(back.positions, mesh.positions, atol=1e-6)  # glTF stores float32
    assert np.allclose(back.uvs, mesh.uvs, atol=1e-7)  # float32, flipped on write and back on read
    assert np.array_equal(back.tangents, mesh.tangents)


def test_glb_stores_v_down(tmp_path):
    tk.save(seam_mesh(), tmp_path / "m.glb")
    data = (tmp_path / "m.glb").read_bytes()
    length = struct.unpack_from("<I", data, 12)[0]
    document = json.loads(data[20 : 20 + length])
    binary = data[20 + length + 8 :]
    accessor = document["accessors"][document["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"]]
    view = document["bufferViews"][accessor["bufferView"]]
    stored = np.frombuffer(binary, dtype="<f4", count=12, offset=view["byteOffset"]).reshape(6, 2)
    assert np.allclose(stored[:, 1], 1.0 - seam_mesh().uvs[:, 1])


def test_glb_node_transform_is_applied(tmp_path):
    tk.save(seam_mesh(), tmp_path / "m.gltf")
    document = json.loads((tmp_path / "m.gltf").read_text())
    document["nodes"][0]["translation"] = [10.0, 0.0, 0.0]
    document["nodes"][0]["scale"] = [2.0, 2.0, 2.0]
    (tmp_path / "moved.gltf").write_text(json.dumps(document))
    back = tk.load(tmp_path / "moved.gltf")
    assert np.allclose(back.positions, seam_mesh().positions * 2 + [10, 0, 0], atol=1e-5)


def test_obj_corners_with_different_uvs_become_different_vertices(tmp_path):
    (tmp_path / "seam.obj").write_text(
        "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvt 0.5 0.5\n"
        "f 1/1 2/2 3/3\nf 1/5 3/3 4/4\n"
    )
    mesh = tk.load(tmp_path / "seam.obj")
    corners = mesh.corners("uvs")
    assert np.array_equal(corners[[0, 3]], [[0, 0], [0.5, 0.5]])  # vertex 1 split by its two UVs
    assert mesh.normals is None



@pytest.mark.parametrize("newline", ["\n", "\r\n"])
def test_obj_and_its_material_library_with_a_utf8_byte_order_mark(tmp_path, newline):
    # Notepad and other Windows editors save UTF-8 with a BOM: the first 'v' line was not read, so the
    # file "had 3 'v' lines" and a face referring to v 4 was an error; a BOM-prefixed .mtl lost its first material
    bom = b"\xef\xbb\xbf"
    body = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nusemtl m\nf 1/1 2/2 3/3 4/4\n"
    (tmp_path / "a.mtl").write_bytes(bom + "newmtl m\nmap_Kd skin.png\n".replace("\n", newline).encode())
    for text in (body, "o part\n" + body, "mtllib a.mtl\no part\n" + body):  # the BOM before a v, o or mtllib line
        data = text.replace("\n", newline).encode()
        (tmp_path / "plain.obj").write_bytes(data)
        (tmp_path / "bom.obj").write_bytes(bom + data)
        mesh, plain = tk.load(tmp_path / "bom.obj"), tk.load(tmp_path / "plain.obj")
        assert mesh.n_faces == 2 and np.array_equal(mesh.positions, plain.positions) and np.array_equal(mesh.faces, plain.faces)
        assert np.array_equal(mesh.uvs, plain.uvs) and np.array_equal(mesh.parts, plain.parts)
        assert mesh.part_names == (("part",) if "o part" in text else ("bom",))  # no object: the part is named after the file
        if "mtllib" in text:
            assert mesh.texture is not None and mesh.texture.path == str(tmp_path / "skin.png")



@pytest.mark.parametrize("newline", ["\n", "\r\n"])
def test_obj_lines_continued_by_a_backslash(tmp_path, newline):
    # the OBJ format (and Blender's importer) joins a line ending in a backslash with the next; tangentkit
    # refused it: "line 5: a face corner is not of the form v, v/vt, v//vn or v/vt/vn: 'f 1/1 2/2 \\'"
    plain = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nf 1/1 2/2 3/3 4/4\n"
    continued = plain.replace("v 1 1 0", "v 1 \\\n 1 0").replace("f 1/1 2/2 ", "f 1/1 2/2 \\\n")
    (tmp_path / "plain.obj").write_bytes(plain.replace("\n", newline).encode())
    (tmp_path / "continued.obj").write_bytes(continued.replace("\n", newline).encode())
    mesh, reference = tk.load(tmp_path / "continued.obj"), tk.load(tmp_path / "plain.obj")
    assert mesh.n_faces == 2 and np.array_equal(mesh.positions, reference.positions) and np.array_equal(mesh.faces, reference.faces)
    assert np.array_equal(mesh.uvs, reference.uvs)
    # errors still name the file's own line numbers
    (tmp_path / "bad.obj").write_bytes((continued + "f 1/1 x 3/3\n").replace("\n", newline).encode())
    with pytest.raises(tk.FileFormatError, match="line 12: a face corner is not of the form"):
        tk.load(tmp_path / "bad.obj")


def test_images_round_trip_in_every_format(tmp_path, rng):
    image = rng.random((5, 7, 3)).astype(np.float32)
    tk.write_image(tmp_path / "a.exr", image)
    assert np.array_equal(tk.read_image(tmp_path / "a.exr"), image)
    for suffix, bits, step in ((".png", 16, 65535), (".png", 8, 255), (".tif", 16, 65535)):
        tk.write_image(tmp_path / f"a{suffix}", image, bits=bits)
        back = tk.read_image(tmp_path / f"a{suffix}")
        assert back.shape == (5, 7, 3)
        assert np.abs(back - image).max() <= 0.5 / step + 1e-7


def test_image_row_zero_is_the_top(tmp_path):
    image = np.zeros((4, 2, 1), np.float32)
    image[0] = 1.0
    tk.write_image(tmp_path / "top.png", image, bits=8)
    import OpenImageIO as oiio

    pixels = oiio.ImageInput.open(str(tmp_path / "top.png")).read_scanline(0, 0, oiio.FLOAT)
    assert np.all(np.asarray(pixels) == 1.0)


@pytest.mark.parametrize(
    "content, message",
    [
        (b"", "0 'v' lines and 0 'f' lines"),
        (b"v 0 0 0\nv 1 0 0\n", "2 'v' lines and 0 'f' lines"),
        (b"v 0 0 0\nv 1 0 0\nf 1 2\nf 2\n", "each of its 2 'f' lines has fewer than 3 corners"),
    ],
)
def test_bad_obj_files(tmp_path, content, message):
    (tmp_path / "bad.obj").write_bytes(content)
    with pytest.raises(tk.FileFormatError, match=message):
        tk.load(tmp_path / "bad.obj")


def test_ply_faces_of_one_or_two_corners_are_not_faces_and_their_texcoords_go_with_them(tmp_path):
    header = ("ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
              "element face 3\nproperty list uchar int vertex_indices\nproperty list uchar float texcoord\nend_header\n")
    body = "0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 1 2 6 0 0 1 0 1 1\n2 0 3 4 9 9 9 9\n3 0 2 3 6 0 0 1 1 0 1\n"
    (tmp_path / "wire.ply").write_text(header + body)
    with pytest.warns(tk.DegenerateGeometryWarning, match="1 of 3 PLY faces have fewer than 3 corners"):
        mesh = tk.load(tmp_path / "wire.ply")
    assert mesh.n_faces == 2
    # every corner's UV is its own texcoord pair (the edge's 9s are gone with it)
    np.testing.assert_array_equal(mesh.uvs[mesh.faces], [[[0, 0], [1, 0], [1, 1]], [[0, 0], [1, 1], [0, 1]]])
    (tmp_path / "points.ply").write_text(header.replace("element face 3", "element face 1") + "0 0 0\n1 0 0\n1 1 0\n0 1 0\n2 0 1 4 0 0 1 0\n")
    with pytest.raises(tk.FileFormatError, match="each of its 1 faces has fewer than 3 corners"):
        tk.load(tmp_path / "points.ply")


def test_obj_f_lines_of_one_or_two_corners_are_not_faces_and_keep_the_parts_in_step(tmp_path):
    # an exporter may write an edge or a point as an f line (Blender imports them as such, no face): they are
    # left out, counted in one warning, and the faces after them keep their objects
    (tmp_path / "edges.obj").write_text(
        "o wire\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2\no quad\nf 1 2 3 4\no point\nf 3\nf\no tri\nf 1 3 4\n"
    )
    with pytest.warns(tk.DegenerateGeometryWarning, match="2 of 4 'f' lines have fewer than 3 corners"):
        mesh = tk.load(tmp_path / "edges.obj")
    assert mesh.n_faces == 3 and mesh.part_names == ("quad", "tri")
    np.testing.assert_array_equal(mesh.parts, [0, 0, 1])
    np.testing.assert_array_equal(np.sort(mesh.positions[mesh.faces[2]], axis=0), [[0, 0, 0], [0, 1, 0], [1, 1, 0]])


def test_truncated_glb_is_a_clear_error(tmp_path):
    tk.save(seam_mesh(), tmp_path / "m.glb")
    data = (tmp_path / "m.glb").read_bytes()
    (tmp_path / "cut.glb").write_bytes(data[: len(data) // 2])
    with pytest.raises(tk.FileFormatError, match="truncated GLB"):
        tk.load(tmp_path / "cut.glb")
    (tmp_path / "junk.glb").write_bytes(b"not a glb at all, really not")
    with pytest.raises(tk.FileFormatError, match="bad magic"):
        tk.load(tmp_path / "junk.glb")


def test_missing_and_unsupported_files(tmp_path):
    with pytest.raises(tk.FileFormatError, match="no such file"):
        tk.load(tmp_path / "nothing.obj")
    (tmp_path / "m.off").write_text("OFF")
    with pytest.raises(tk.FileFormatError, match=r"unsupported mesh format '.off'"):
        tk.load(tmp_path / "m.off")
    with pytest.raises(tk.FileFormatError, match="cannot read image"):
        (tmp_path / "broken.png").write_bytes(b"\x89PNG\r\n\x1a\n broken")
        tk.read_image(tmp_path / "broken.png")


def test_failed_write_leaves_nothing_behind(tmp_path):
    with pytest.raises(tk.FileFormatError, match="bits must be 8 or 16"):
        tk.write_image(tmp_path / "a.png", np.zeros((2, 2, 3)), bits=12)
    with pytest.raises(tk.FileFormatError):
        tk.write_image(tmp_path / "b.png", np.zeros((2, 2, 7)))
    (tmp_path / "keep.png").write_bytes(b"old")
    with pytest.raises(RuntimeError):
        with atomic_path(tmp_path / "keep.png") as temporary:
            temporary.write_bytes(b"half")
            raise RuntimeError("interrupted")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.png"]
    assert (tmp_path / "keep.png").read_bytes() == b"old"


def test_written_files_get_the_usual_permissions(tmp_path):
    import os

    umask = os.umask(0o022)
    try:
        tk.write_image(tmp_path / "a.png", np.zeros((2, 2, 3)))
    finally:
        os.umask(umask)
    assert (tmp_path / "a.png").stat().st_mode & 0o777 == 0o644


# ----------------------------------------------------------------------------------------------------
# the corpus: files written by Blender's exporters and trimesh (tests/data/make_corpus.py), each
# compared with what the writing tool itself held, per corner

CORPUS = Path(__file__).parent / "data" / "corpus"
CORPUS_FILES = sorted(p.name for p in CORPUS.iterdir() if p.suffix in tk.io.MESH_FORMATS)
# (positions, uvs, normals): how many digits each writer keeps (Blender's OBJ: "%f" positions and UVs,
# "%.4f" normals; float32 elsewhere, our float64 node transforms against Blender's float32 world
# matrix); the normals Blender's glTF exporter writes differ from its corner_normals by up to 3.5e-5
TOLERANCE = {".obj": (1e-6, 1e-6, 1e-4), ".ply": (1e-5, 1e-6, 1e-6), ".stl": (1e-6, 0, 0), ".glb": (2e-6, 1e-6, 1e-4), ".gltf": (2e-6, 1e-6, 1e-4)}


def corpus_reference(name):
    with np.load(CORPUS / f"{name}.npz") as data:
        return {key: data[key].astype(np.float64 if data[key].dtype.kind == "f" else np.int64) for key in data.files if data[key].dtype.kind in "fiub"}


def expected_triangles(reference):
    """Blender's triangles for triangles and quads; a fan for larger polygons (tangentkit's rule)."""
    sizes, triangles = reference["sizes"], reference["triangles"]
    if reference["triangulated_by_exporter"]:
        return triangles, None
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    polygon_of_loop = np.repeat(np.arange(len(sizes)), sizes)
    polygon_of_triangle = polygon_of_loop[triangles[:, 0]]
    out = [triangles[polygon_of_triangle == p] if sizes[p] <= 4 else
           np.array([[starts[p], starts[p] + i, starts[p] + i + 1] for i in range(1, sizes[p] - 1)]) for p in range(len(sizes))]
    return np.concatenate(out), polygon_of_triangle


def match_triangles(mesh, reference, loops):
    """For each expected triangle (rows of loop indices), the loaded triangle with the same corners,
    rotated so corner i of both is the same loop; asserts a one-to-one match with the same winding."""
    p = mesh.positions[mesh.faces]
    q = reference["positions"][loops]

    def key(t):  # centroid, plus a little of the unit normal so back-to-back twins differ
        n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
        return t.mean(axis=1) + 0.01 * n / np.linalg.norm(n, axis=1, keepdims=True).clip(1e-300)

    distance = np.linalg.norm(key(q)[:, None, :] - key(p)[None, :, :], axis=2)
    mine = distance.argmin(axis=1)
    assert np.array_equal(np.sort(mine), np.arange(len(p))), "triangles do not match one to one"
    rotated = np.empty_like(mesh.faces)
    for row, (t, loop) in enumerate(zip(mine, loops)):
        offsets = [np.abs(p[t][(np.arange(3) + r) % 3] - q[row]).max() for r in range(3)]
        r = int(np.argmin(offsets))
        assert offsets[r] < 1e-4, f"triangle {row}: corners differ by {offsets[r]:.2e} in every rotation"
        rotated[row] = mesh.faces[t][(np.arange(3) + r) % 3]
    return mine, rotated


def load_corpus(name):
    """tk.load of a corpus file. Blender's node file scales a node unevenly (1, 2, 0.5) but carries TANGENT,
    which bake, check and render use as an engine does, so its reading does not warn of the scale."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        mesh = tk.load(CORPUS / name)
    assert not [w for w in caught if "unevenly" in str(w.message)], name
    return mesh


@pytest.mark.parametrize("name", CORPUS_FILES)
def test_corpus_file_loads_to_the_mesh_the_tool_meant(name):
    mesh = load_corpus(name)
    reference = corpus_reference(name)
    expected, _ = expected_triangles(reference)
    assert mesh.n_faces == len(expected)
    mine, rotated = match_triangles(mesh, reference, expected)
    position_tol, uv_tol, normal_tol = TOLERANCE[Path(name).suffix]
    np.testing.assert_allclose(mesh.positions[rotated], reference["positions"][expected], rtol=0, atol=position_tol)
    for attribute, tolerance in (("uvs", uv_tol), ("normals", normal_tol)):
        if attribute in reference:
            assert getattr(mesh, attribute) is not None, f"{name} has {attribute} but they were not loaded"
            np.testing.assert_allclose(getattr(mesh, attribute)[rotated], reference[attribute][expected], rtol=0, atol=tolerance)
        else:
            assert getattr(mesh, attribute) is None


@pytest.mark.parametrize("name", [n for n in CORPUS_FILES if (corpus_reference(n)["sizes"] == 3).all() and not n.startswith("blender_nodes")])
def test_corpus_triangle_files_keep_corner_order(name):
    # triangles are taken as stored: the same triangles in the same order, each starting at the same corner
    mesh = tk.load(CORPUS / name)
    reference = corpus_reference(name)
    np.testing.assert_allclose(mesh.corners("positions"), reference["positions"][reference["triangles"].reshape(-1)], rtol=0, atol=1e-5)


def test_corpus_quads_are_split_like_blenders_exporter_and_ngons_cover_the_polygon():
    mesh = tk.load(CORPUS / "blender_objects.obj")
    reference = corpus_reference("blender_objects.obj")
    sizes = reference["sizes"]
    assert (sizes == 4).sum() > 0 and (sizes > 4).sum() > 0  # the file has quads and n-gons
    _, polygon = expected_triangles(reference)
    # the bent grid quad: its diagonals differ, and Blender's exporter (bmesh, shortest edge) picked one
    blender = reference["triangles"]
    area = lambda t: 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)
    ours = mesh.positions[mesh.faces]
    fan_polygon = np.repeat(np.arange(len(sizes)), sizes - 2)
    for p in np.flatnonzero(sizes > 4):
        # the fan covers the same area as Blender's beauty fill of the same (convex) polygon
        assert np.isclose(area(ours[fan_polygon == p]).sum(), area(reference["positions"][blender[polygon == p]]).sum(), rtol=1e-5)


def test_corpus_zero_normals_load_as_stored():
    mesh = tk.load(CORPUS / "blender_zero_normals.obj")
    length = np.linalg.norm(mesh.normals, axis=1)
    # the fold's two outer vertices, as Blender holds them; every other normal is unit
    assert np.array_equal(np.unique(mesh.positions[length == 0], axis=0), [[2, 0, 0], [2, 1, 0]])
    assert np.allclose(length[length > 0], 1.0, atol=1e-4)


def test_corpus_gltf_nodes_primitives_tangents_and_mirror():
    for suffix in (".glb", ".gltf"):
        mesh = load_corpus(f"blender_nodes{suffix}")
        document = json.loads((CORPUS / "blender_nodes.gltf").read_text())
        parent = next(node for node in document["nodes"] if node.get("children"))
        assert len(document["nodes"]) == 3 and len(document["meshes"][parent["mesh"]]["primitives"]) == 2
        assert any(np.prod(node.get("scale", [1, 1, 1])) < 0 for node in document["nodes"])  # a mirror
        assert mesh.tangents is not None and np.all(np.abs(mesh.tangents[:, 3]) == 1)
        # the tangent stays perpendicular to the normal after the node transforms (and the mirror)
        t, n = mesh.tangents[:, :3], mesh.normals
        cos = np.abs((t * n).sum(axis=1)) / np.linalg.norm(t, axis=1) / np.linalg.norm(n, axis=1)
        assert cos.max() < 1e-3


def test_a_gltf_node_that_scales_unevenly_warns_once_and_an_even_one_does_not(tmp_path):
    """Frames computed on the placed mesh turn with it under a turn, a mirror and an even scale; under an
    uneven scale they differ from an engine's (computed in the mesh's own space), which the warning says,
    unless the file carries TANGENT: bake, check and render then use those, as an engine reading them does."""
    positions = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], dtype="<f4")
    tangent = np.tile(np.float32([1, 0, 0, 1]), (3, 1))
    for transform, warns in (({"scale": [2, 2, 2], "rotation": [0, 0.6, 0, 0.8]}, False), ({"scale": [-1, -1, -1]}, False),
                             ({"scale": [1, 2, 1]}, True), ({"matrix": [1, 0, 0, 0, 0.5, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]}, True)):
        for with_tangents in (False, True):
            document = triangle_document()
            document["nodes"] = [{"mesh": 0, "name": "a", **transform}, {"mesh": 0, "name": "b", **transform}]
            document["scenes"] = [{"nodes": [0, 1]}]
            binary = positions.tobytes()
            if with_tangents:
                document["meshes"][0]["primitives"][0]["attributes"]["TANGENT"] = 1
                document["accessors"].append({"bufferView": 1, "componentType": 5126, "count": 3, "type": "VEC4"})
                document["bufferViews"] = [{"buffer": 0, "byteLength": 36}, {"buffer": 0, "byteOffset": 36, "byteLength": 48}]
                document["buffers"] = [{"byteLength": 84}]
                binary += tangent.tobytes()
            (tmp_path / "t.glb").write_bytes(glb_bytes(document, binary))
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                mesh = tk.load(tmp_path / "t.glb")
            assert (mesh.tangents is not None) == with_tangents
            said = [str(w.message) for w in caught if "unevenly" in str(w.message)]
            head = "t.glb: node 'a' and 1 more scales its mesh unevenly (or shears it) and the file has no TANGENT: "
            assert said == ([head + said[0][len(head):]] if warns and not with_tangents else []), (transform, with_tangents)
            if said:
                assert "Apply > Scale" in said[0] and "bake --glb writes the bake's frames" in said[0]


@pytest.mark.parametrize("name", ["blender_colors.obj", "blender_colors.ply", "blender_colors.glb"])
def test_corpus_keeps_blenders_parts_and_vertex_colours(name):
    mesh = tk.load(CORPUS / name)
    reference = corpus_reference(name)
    with np.load(CORPUS / f"{name}.npz") as data:
        part_names = tuple(data["part_names"].tolist())
    expected, _ = expected_triangles(reference)
    _, rotated = match_triangles(mesh, reference, expected)
    srgb = reference["colors_srgb"][expected]
    if name.endswith(".glb"):  # glTF's COLOR_0 is linear: Blender's exporter decoded the sRGB bytes
        assert mesh.color_space == "linear"
        wanted = np.where(srgb <= 0.04045, srgb / 12.92, ((srgb + 0.055) / 1.055) ** 2.4)
    else:
        assert mesh.color_space == "sRGB"
        wanted = srgb
    # one 8-bit step: Blender's exporters re-encode its byte colours through float (the PLY one rounds some down)
    np.testing.assert_allclose(mesh.colors[rotated], wanted, rtol=0, atol=1 / 255 + 1e-4)
    polygon_of_loop = np.repeat(np.arange(len(reference["sizes"])), reference["sizes"])
    part_of_triangle = reference["part"][polygon_of_loop[expected[:, 0]]]
    if name.endswith(".ply"):  # PLY has no objects: one part
        assert mesh.parts is None and mesh.face_parts()[1] == ("blender_colors",)
    else:
        assert mesh.part_names == part_names == ("bolt_high", "nut_high_1")
        # the triangle matched to each of Blender's has that polygon's object
        mine, _ = match_triangles(mesh, reference, expected)
        assert np.array_equal(mesh.parts[mine], part_of_triangle)


@pytest.mark.parametrize("name", ["blender_texture.obj", "blender_texture.glb"])
def test_corpus_keeps_blenders_base_colour_texture(name):
    mesh = tk.load(CORPUS / name)
    assert mesh.texture is not None and mesh.part_names == ("scan_high",)
    assert (mesh.texture.data is not None) == name.endswith(".glb")  # the GLB embeds it, the OBJ's map_Kd names the file
    pixels, space = tk.io.read_texture(mesh.texture)
    with np.load(CORPUS / "blender_texture.png.npz") as data:
        blender = data["pixels"]
    assert space == "sRGB" and pixels.shape[:2] == (4, 4)
    np.testing.assert_allclose(pixels[..., :3], blender[..., :3], atol=1e-6)


def test_obj_texture_references_stay_in_the_assets_folder(tmp_path):
    (tmp_path / "a.obj").write_text("mtllib a.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nusemtl m\nf 1/1 2/2 3/3\n")
    (tmp_path / "a.mtl").write_text("newmtl m\nmap_Kd ../secret.png\n")
    refused = tk.load(tmp_path / "a.obj").texture  # the mesh loads; the texture is never opened
    with pytest.raises(tk.FileFormatError, match=r"a.mtl: material 'm''s map_Kd '../secret.png' points outside the asset's folder"):
        tk.io.read_texture(refused)
    (tmp_path / "a.mtl").write_text("newmtl m\nmap_Kd -o 0.5 0.5 -bm 1 sub dir/skin tex.png\n")
    mesh = tk.load(tmp_path / "a.obj")
    assert mesh.texture.path == str(tmp_path / "sub dir" / "skin tex.png") and mesh.texture.color_space is None
    (tmp_path / "a.mtl").unlink()  # a missing library: the mesh without its texture
    assert tk.load(tmp_path / "a.obj").texture is None


def test_obj_parts_follow_objects_and_split_by_material():
    text = (
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\n"
        "f 1 2 3\no bolt_high\nusemtl steel\nf 1 2 4\nusemtl paint\nf 2 4 3\n"
        "o nut_high\nusemtl steel\nf 1 2 3 4\n"
    )
    from tangentkit.io import _obj

    positions, faces, _, _, extras = _obj.read(text.encode())
    names = extras["part_names"]
    assert names == ("", "bolt_high/steel", "bolt_high/paint", "nut_high")
    assert [names[p] for p in extras["parts"]] == ["", "bolt_high/steel", "bolt_high/paint", "nut_high", "nut_high"]
    # materials alone (no o or g lines): a part per material
    _, _, _, _, extras = _obj.read(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl red\nf 1 2 3\nusemtl blue\nf 1 3 2\n")
    assert extras["part_names"] == ("red", "blue") and extras["parts"].tolist() == [0, 1]


def test_vertex_colours_of_obj_and_ply_and_their_range():
    from tangentkit.io import _obj, _ply

    _, _, _, _, extras = _obj.read(b"v 0 0 0 1 0 0\nv 1 0 0 0 1 0\nv 0 1 0 0 0 1\nf 1 2 3\n")
    assert extras["colors"].tolist() == [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
    _, _, _, _, extras = _obj.read(b"v 0 0 0 1 0 0\nv 1 0 0\nv 0 1 0 0 0 1\nf 1 2 3\n")
    assert "colors" not in extras  # not on every v line: none
    with pytest.raises(tk.FileFormatError, match=r"vertex colours must lie in \[0, 1\]"):
        _obj.read(b"v 0 0 0 255 0 0\nv 1 0 0 0 1 0\nv 0 1 0 0 0 1\nf 1 2 3\n")
    header = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
    _, _, _, _, extras = _ply.read((header + "0 0 0 255 0 51\n1 0 0 0 255 0\n0 1 0 0 0 255\n3 0 1 2\n").encode())
    np.testing.assert_allclose(extras["colors"], [[1, 0, 0.2], [0, 1, 0], [0, 0, 1]])
    mesh = tk.Mesh(np.eye(3), [[0, 1, 2]], colors=extras["colors"])
    assert mesh.colors.shape == (3, 4) and np.all(mesh.colors[:, 3] == 1)


def test_ply_keeps_vertex_colours_exact_as_uchar_or_double_and_linear_ones_as_srgb(tmp_path):
    base = tk.Mesh(np.eye(3), [[0, 1, 2]])
    levels = base.replace(colors=np.array([[255, 0, 51, 255], [0, 128, 0, 64], [1, 2, 3, 0]]) / 255.0)
    tk.save(levels, tmp_path / "levels.ply")
    header = (tmp_path / "levels.ply").read_bytes().split(b"end_header")[0].decode()
    assert "property uchar red" in header and "property uchar alpha" in header  # as Blender writes them
    assert np.array_equal(tk.load(tmp_path / "levels.ply").colors, levels.colors)
    fine = base.replace(colors=[[0.1, 0.2, 0.3, 1.0], [0.5, 0.25, 0.125, 0.5], [1.0, 0.0, 1 / 3, 1.0]])
    tk.save(fine, tmp_path / "fine.ply")
    assert "property double red" in (tmp_path / "fine.ply").read_bytes().split(b"end_header")[0].decode()
    assert np.array_equal(tk.load(tmp_path / "fine.ply").colors, fine.colors)
    # linear (glTF COLOR_0) colours: PLY's are sRGB, so they are encoded; 0.5 linear is 0.7354 sRGB
    linear = base.replace(colors=[[0.5, 0.0, 1.0, 1.0], [0.0031308, 0.2, 0.8, 1.0], [1.0, 1.0, 1.0, 0.25]], color_space="linear")
    tk.save(linear, tmp_path / "linear.ply")
    back = tk.load(tmp_path / "linear.ply")
    assert back.color_space == "sRGB"
    np.testing.assert_allclose(back.colors[0, :3], [1.055 * 0.5 ** (1 / 2.4) - 0.055, 0.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(back.colors[1, 0], 0.0031308 * 12.92, atol=1e-12)
    assert np.array_equal(back.colors[:, 3], linear.colors[:, 3])  # alpha is never encoded


def test_obj_and_gltf_materials_with_their_own_textures_give_each_face_its_own(tmp_path):
    # Metashape and RealityCapture write a scan as one OBJ with several texture pages, one material each
    from tangentkit.mesh import Texture

    for name, colour in (("red.png", (1, 0, 0)), ("blue.png", (0, 0, 1))):
        tk.write_image(tmp_path / name, np.ones((4, 4, 3), np.float32) * np.float32(colour), bits=8)
    (tmp_path / "pages.mtl").write_text("newmtl A\nmap_Kd red.png\nnewmtl B\nmap_Kd blue.png\nnewmtl C\nKd 1 1 1\nnewmtl D\nmap_Kd red.png\n")
    lines, v = ["mtllib pages.mtl"], 1
    for i, material in enumerate("AABCD"):
        lines += [f"v {i} 0 0", f"v {i + 1} 0 0", f"v {i + 1} 1 0", f"v {i} 1 0"] + [f"vt {i / 5} 0", f"vt {(i + 1) / 5} 0", f"vt {(i + 1) / 5} 1", f"vt {i / 5} 1"]
        lines += [f"usemtl {material}", f"f {v}/{v} {v + 1}/{v + 1} {v + 2}/{v + 2} {v + 3}/{v + 3}"]
        v += 4
    (tmp_path / "pages.obj").write_text("\n".join(lines) + "\n")
    mesh = tk.load(tmp_path / "pages.obj")
    assert [Path(t.path).name for t in mesh.textures] == ["red.png", "blue.png"]  # D's map_Kd is A's image: one texture
    assert mesh.face_textures.tolist() == [0, 0, 0, 0, 1, 1, -1, -1, 0, 0] and Path(mesh.texture.path).name == "red.png"
    assert "2 textures" in repr(mesh)
    (tmp_path / "one.mtl").write_text("newmtl A\nmap_Kd red.png\n")
    (tmp_path / "one.obj").write_text("\n".join(["mtllib one.mtl", *lines[1:]]).replace("usemtl B", "usemtl A").replace("usemtl D", "usemtl A") + "\n")
    single = tk.load(tmp_path / "one.obj")
    assert single.face_textures is None and single.textures == () and single.texture is not None
    # glTF: two materials with their own baseColorTexture, a third with none
    images = [(tmp_path / n).read_bytes() for n in ("red.png", "blue.png")]
    positions = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], dtype="<f4").tobytes()
    binary = positions + images[0] + images[1] + b"\0" * (-(len(images[0]) + len(images[1])) % 4)
    document = triangle_document(
        meshes=[{"primitives": [{"attributes": {"POSITION": 0}, "material": m} for m in (0, 1, 2, 1)]}],
        materials=[{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}, {"pbrMetallicRoughness": {"baseColorTexture": {"index": 1}}}, {}],
        textures=[{"source": 0}, {"source": 1}],
        images=[{"bufferView": 1, "mimeType": "image/png"}, {"bufferView": 2, "mimeType": "image/png"}],
        bufferViews=[{"buffer": 0, "byteLength": 36}, {"buffer": 0, "byteOffset": 36, "byteLength": len(images[0])},
                     {"buffer": 0, "byteOffset": 36 + len(images[0]), "byteLength": len(images[1])}],
        buffers=[{"byteLength": len(binary)}],
    )
    (tmp_path / "pages.glb").write_bytes(glb_bytes(document, binary))
    scene = tk.load(tmp_path / "pages.glb")
    assert scene.face_textures.tolist() == [0, 1, -1, 1] and [t.data for t in scene.textures] == images
    assert scene.texture.data == images[1]  # the most used
    with pytest.raises(tk.MeshError, match=r"face_textures must lie in -1 .. 1, got other values at faces \[0\]"):
        tk.Mesh(np.eye(3), [[0, 1, 2]], textures=(Texture("a.png"), Texture("b.png")), face_textures=[2])
    with pytest.raises(tk.MeshError, match=r"textures need face_textures"):
        tk.Mesh(np.eye(3), [[0, 1, 2]], textures=(Texture("a.png"),))
    with pytest.raises(tk.MeshError, match=r"face_textures must be 1 integers \(one per face\), got float64 \(1,\)"):
        tk.Mesh(np.eye(3), [[0, 1, 2]], textures=(Texture("a.png"),), face_textures=[0.5])


def test_mesh_validates_parts_colours_and_texture():
    with pytest.raises(tk.MeshError, match=r"parts must have shape \(1,\) \(one per face\), got \(2,\)"):
        tk.Mesh(np.eye(3), [[0, 1, 2]], parts=[0, 0], part_names=("a",))
    with pytest.raises(tk.MeshError, match=r"parts refer to part 1 but there are 1 part names"):
        tk.Mesh(np.eye(3), [[0, 1, 2]], parts=[1], part_names=("a",))
    with pytest.raises(tk.MeshError, match=r"part_names must be distinct, got 'a' more than once"):
        tk.Mesh(np.eye(3), [[0, 1, 2]], parts=[0], part_names=("a", "a"))
    with pytest.raises(tk.MeshError, match=r"part_names need parts"):
        tk.Mesh(np.eye(3), [[0, 1, 2]], part_names=("a",))
    with pytest.raises(tk.MeshError, match=r"colors must lie in \[0, 1\], got values outside at rows \[1\]"):
        tk.Mesh(np.eye(3), [[0, 1, 2]], colors=[[0, 0, 0], [0, 2, 0], [0, 0, 0]])
    with pytest.raises(tk.MeshError, match=r"color_space must be one of sRGB, linear, got 'srgb'"):
        tk.Mesh(np.eye(3), [[0, 1, 2]], color_space="srgb")
    with pytest.raises(tk.MeshError, match=r"texture must be a tangentkit.mesh.Texture, got str"):
        tk.Mesh(np.eye(3), [[0, 1, 2]], texture="skin.png")
    mesh = tk.Mesh(np.eye(3), [[0, 1, 2]], parts=[0], part_names=["a"])
    assert mesh.part_names == ("a",) and not mesh.parts.flags.writeable


# ----------------------------------------------------------------------------------------------------
# hostile inputs (issue 15): every case generates its file


def glb_bytes(document: dict, binary: bytes = b"") -> bytes:
    text = json.dumps(document).encode()
    text += b" " * ((-len(text)) % 4)
    binary += b"\0" * ((-len(binary)) % 4)
    chunks = struct.pack("<II", len(text), 0x4E4F534A) + text
    if binary:
        chunks += struct.pack("<II", len(binary), 0x004E4942) + binary
    return struct.pack("<4sII", b"glTF", 2, 12 + len(chunks)) + chunks


def triangle_document(**changes):
    """A one-triangle glTF document whose buffer is the GLB chunk (36 bytes of float32 positions)."""
    document = {
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3"}],
        "bufferViews": [{"buffer": 0, "byteLength": 36}],
        "buffers": [{"byteLength": 36}],
    }
    for key, value in changes.items():
        document[key] = value
    return document


TRIANGLE = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], "<f4").tobytes()


def test_glb_node_that_is_its_own_child_is_an_error_not_a_hang(tmp_path):
    (tmp_path / "cycle.glb").write_bytes(glb_bytes(triangle_document(nodes=[{"mesh": 0, "children": [0]}]), TRIANGLE))
    with pytest.raises(tk.FileFormatError, match="node 0 is reached twice"):
        tk.load(tmp_path / "cycle.glb")


@pytest.mark.parametrize(
    "accessor, view, message",
    [
        ({"count": 100_000_000}, {"byteStride": 0}, "byteStride 0 is invalid"),
        ({"count": 100_000_000}, {}, "asks for 100000000 elements, more than its bufferView's 36 bytes hold"),
        ({"count": 1e8}, {}, "count must be an integer >= 0, got 100000000.0"),
        ({"byteOffset": 2**62}, {}, "asks for 3 elements"),
        ({}, {"byteLength": 2**40}, "reads bytes 0..1099511627776 of a 36-byte buffer"),
        ({"count": -3}, {}, "count must be an integer >= 0, got -3"),
    ],
)
def test_glb_headers_that_ask_for_more_than_the_file_holds(tmp_path, accessor, view, message):
    document = triangle_document()
    document["accessors"][0].update(accessor)
    document["bufferViews"][0].update(view)
    (tmp_path / "lie.glb").write_bytes(glb_bytes(document, TRIANGLE))
    with pytest.raises(tk.FileFormatError, match=message):
        tk.load(tmp_path / "lie.glb")



def test_a_sparse_position_accessor_reads_as_its_rows_with_the_substitutions(tmp_path):
    # as Khronos's SimpleSparseAccessor stores its mesh: base positions in a buffer view, and a sparse part
    # that moves some of them (indices and values in two more views); without a base view the rows are zeros
    base = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], "<f4")
    moved = np.array([[1, 1, 2], [0, 1, 3]], "<f4")
    indices = np.array([3, 2], "<u2")
    faces = np.array([0, 1, 2, 2, 1, 3], "<u2")
    binary = base.tobytes() + moved.tobytes() + indices.tobytes() + faces.tobytes()
    views = [{"buffer": 0, "byteOffset": 0, "byteLength": 48}, {"buffer": 0, "byteOffset": 48, "byteLength": 24},
             {"buffer": 0, "byteOffset": 72, "byteLength": 4}, {"buffer": 0, "byteOffset": 76, "byteLength": 12}]
    sparse = {"count": 2, "indices": {"bufferView": 2, "componentType": 5123}, "values": {"bufferView": 1}}
    accessors = [{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "sparse": sparse},
                 {"bufferView": 3, "componentType": 5123, "count": 6, "type": "SCALAR"}]
    primitives = [{"attributes": {"POSITION": 0}, "indices": 1}]
    document = triangle_document(accessors=accessors, bufferViews=views, buffers=[{"byteLength": len(binary)}],
                                 meshes=[{"primitives": primitives}])
    (tmp_path / "sparse.glb").write_bytes(glb_bytes(document, binary))
    mesh = tk.load(tmp_path / "sparse.glb")
    expected = base.astype(np.float64)
    expected[[3, 2]] = moved
    np.testing.assert_array_equal(np.sort(mesh.positions[mesh.faces].reshape(-1, 3), axis=0),
                                  np.sort(expected[faces.reshape(-1).astype(int)], axis=0))
    # no base view: the rows are zeros but for the substitutions
    del accessors[0]["bufferView"]
    (tmp_path / "zeros.glb").write_bytes(glb_bytes(document, binary))
    zeros = tk.load(tmp_path / "zeros.glb")
    expected = np.zeros((4, 3))
    expected[[3, 2]] = moved
    np.testing.assert_array_equal(np.sort(zeros.positions[zeros.faces].reshape(-1, 3), axis=0),
                                  np.sort(expected[faces.reshape(-1).astype(int)], axis=0))
    # a sparse index past the rows is one error naming it
    sparse["count"], views[2]["byteLength"] = 2, 4
    binary_bad = base.tobytes() + moved.tobytes() + np.array([3, 9], "<u2").tobytes() + faces.tobytes()
    (tmp_path / "bad.glb").write_bytes(glb_bytes(document, binary_bad))
    with pytest.raises(tk.FileFormatError, match="a sparse index lies outside its 4 rows"):
        tk.load(tmp_path / "bad.glb")


@pytest.mark.parametrize("extension", ["KHR_draco_mesh_compression", "EXT_meshopt_compression"])
def test_a_gltf_whose_geometry_is_compressed_is_refused_by_the_extensions_name(tmp_path, extension):
    # Blender's glTF export with Draco compression on writes accessors without a bufferView, the data in the
    # primitive's extension: the reader said "accessor 0 (POSITION) has no bufferView (all zeros); not supported"
    document = triangle_document(extensionsUsed=[extension], extensionsRequired=[extension])
    document["accessors"][0].pop("bufferView")
    document["meshes"][0]["primitives"][0]["extensions"] = {extension: {"bufferView": 0, "attributes": {"POSITION": 0}}}
    (tmp_path / "packed.glb").write_bytes(glb_bytes(document, TRIANGLE))
    with pytest.raises(tk.FileFormatError, match=f"packed.glb: its geometry is compressed .*{extension}.*export it without compression"):
        tk.load(tmp_path / "packed.glb")
    # an extension that is only used (the file keeps uncompressed data too) leaves the file readable
    document = triangle_document(extensionsUsed=[extension])
    (tmp_path / "fallback.glb").write_bytes(glb_bytes(document, TRIANGLE))
    assert np.array_equal(tk.load(tmp_path / "fallback.glb").positions, np.frombuffer(TRIANGLE, "<f4").reshape(3, 3))



def test_a_gltf_that_loads_nothing_says_why(tmp_path):
    # a file whose mesh no node places, and one of triangle strips, were both "the file has no triangle primitives"
    document = triangle_document()
    document.pop("nodes")
    document.pop("scenes")
    (tmp_path / "unplaced.glb").write_bytes(glb_bytes(document, TRIANGLE))
    with pytest.raises(tk.FileFormatError, match=r"unplaced.glb: no node of the scene places any of its 1 meshes"):
        tk.load(tmp_path / "unplaced.glb")
    document = triangle_document()
    document["meshes"][0]["primitives"][0]["mode"] = 5
    (tmp_path / "strip.glb").write_bytes(glb_bytes(document, TRIANGLE))
    with pytest.raises(tk.FileFormatError, match=r"strip.glb: the file has no triangle primitives \(its primitives have mode 5: points, lines, strips or fans"):
        tk.load(tmp_path / "strip.glb")


@pytest.mark.parametrize("uri", ["../../../../../../etc/passwd", "/etc/passwd", "..%2F..%2Fsecret.bin", "file:///etc/passwd"])
def test_gltf_buffer_uri_outside_the_asset_folder_is_refused_and_named(tmp_path, uri):
    (tmp_path / "secret.bin").write_bytes(TRIANGLE)
    (tmp_path / "asset").mkdir()
    document = triangle_document(buffers=[{"byteLength": 36, "uri": uri}])
    (tmp_path / "asset" / "m.gltf").write_text(json.dumps(document))
    with pytest.raises(tk.FileFormatError, match=re.escape(f"uri {uri!r}") + ".*(outside the asset's folder|only files beside the asset)"):
        tk.load(tmp_path / "asset" / "m.gltf")


def test_gltf_buffer_uris_are_percent_decoded(tmp_path):
    (tmp_path / "my buf.bin").write_bytes(TRIANGLE)
    (tmp_path / "m.gltf").write_text(json.dumps(triangle_document(buffers=[{"byteLength": 36, "uri": "my%20buf.bin"}])))
    assert np.array_equal(tk.load(tmp_path / "m.gltf").positions, np.frombuffer(TRIANGLE, "<f4").reshape(3, 3))


def test_gltf_node_with_an_all_zero_matrix_is_geometry(tmp_path):
    normals = np.array([[0, 0, 1]] * 3, "<f4").tobytes()
    document = triangle_document(nodes=[{"mesh": 0, "matrix": [0.0] * 16}])
    document["meshes"][0]["primitives"][0]["attributes"]["NORMAL"] = 1
    document["accessors"].append({"bufferView": 1, "componentType": 5126, "count": 3, "type": "VEC3"})
    document["bufferViews"].append({"buffer": 0, "byteOffset": 36, "byteLength": 36})
    document["buffers"][0]["byteLength"] = 72
    (tmp_path / "hidden.glb").write_bytes(glb_bytes(document, TRIANGLE + normals))
    mesh = tk.load(tmp_path / "hidden.glb")
    assert np.array_equal(mesh.positions, np.zeros((3, 3))) and np.array_equal(mesh.normals, np.zeros((3, 3)))


def test_gltf_mirror_node_flips_winding_and_tangent_sign(tmp_path):
    mesh = seam_mesh()
    tk.save(mesh, tmp_path / "m.gltf")
    document = json.loads((tmp_path / "m.gltf").read_text())
    document["nodes"][0]["scale"] = [-1.0, 1.0, 1.0]
    (tmp_path / "mirror.gltf").write_text(json.dumps(document))
    back = tk.load(tmp_path / "mirror.gltf")
    assert np.array_equal(back.faces, mesh.faces[:, ::-1])
    assert np.array_equal(back.tangents[:, 3], -mesh.tangents[:, 3])
    # the frame stays consistent: B = w cross(N, T) is the mirrored bitangent
    b_before = mesh.tangents[:, 3:] * np.cross(mesh.normals, mesh.tangents[:, :3])
    b_after = back.tangents[:, 3:] * np.cross(back.normals, back.tangents[:, :3])
    assert np.allclose(b_after, b_before * [-1, 1, 1], atol=1e-6)


@pytest.mark.parametrize("content", [bytes(range(256)) * 4, b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR" + bytes(64)])
def test_binary_data_named_obj_is_a_clear_message(tmp_path, content):
    (tmp_path / "image.obj").write_bytes(content)
    with pytest.raises(tk.FileFormatError, match="not a text OBJ file"):
        tk.load(tmp_path / "image.obj")


def test_directory_fifo_and_device_are_named_for_what_they_are(tmp_path):
    import os

    (tmp_path / "folder.obj").mkdir()
    with pytest.raises(tk.FileFormatError, match="is a directory"):
        tk.load(tmp_path / "folder.obj")
    os.mkfifo(tmp_path / "pipe.obj")
    with pytest.raises(tk.FileFormatError, match=r"not a regular file \(a FIFO\)"):
        tk.load(tmp_path / "pipe.obj")
    with pytest.raises(tk.FileFormatError, match="not a regular file"):
        tk.read_image("/dev/null")
    with pytest.raises(tk.FileFormatError, match="unsupported mesh format|not a regular file"):
        tk.load("/dev/stdin")


@pytest.mark.parametrize("path", [None, 3, 2.5, ["m.obj"]])
def test_load_of_something_that_is_not_a_path(path):
    with pytest.raises(tk.TangentkitError, match="a file path must be a str or os.PathLike"):
        tk.load(path)


def test_uint64_faces_report_the_real_index():
    faces = np.array([[0, 1, 2**64 - 1]], dtype=np.uint64)
    with pytest.raises(tk.MeshError, match="faces refer to vertex 18446744073709551615 but there are 3 positions"):
        tk.Mesh(np.eye(3), faces)


def test_truncated_png_message_carries_libpngs_words_and_stderr_stays_clean(tmp_path, capfd):
    tk.write_image(tmp_path / "full.png", np.linspace(0, 1, 64 * 64 * 3).reshape(64, 64, 3))
    data = (tmp_path / "full.png").read_bytes()
    (tmp_path / "cut.png").write_bytes(data[: len(data) // 2])
    capfd.readouterr()
    with pytest.raises(tk.FileFormatError, match="cut.png: cannot read image") as error:
        tk.read_image(tmp_path / "cut.png")
    assert "\n" not in str(error.value)
    assert capfd.readouterr().err == ""


@pytest.mark.parametrize(
    "image, message",
    [
        (np.full((2, 2, 3), np.nan), r"image contains NaN \(4 pixels, first at row 0, column 0\)"),
        (np.array([[[0.0], [np.inf]]]), r"image contains Inf \(1 pixels, first at row 0, column 1\)"),
        (np.array([[["a"]]], dtype=object), "image must be a numeric array, got dtype object"),
        (np.array([[["a"]]]), "image must be a numeric array, got dtype <U1"),
        (np.full((2, 2, 1), 1e300), "exceed float32's range"),
    ],
)
@pytest.mark.parametrize("suffix", [".exr", ".png"])
def test_write_image_refuses_what_no_file_stores(tmp_path, image, message, suffix):
    with pytest.raises(tk.FileFormatError, match=message):
        tk.write_image(tmp_path / f"bad{suffix}", image)
    assert list(tmp_path.iterdir()) == []


def test_tga_and_jpeg_are_8_bit_and_jpeg_is_lossy(tmp_path, rng):
    image = np.repeat(np.linspace(0, 1, 32)[None, :, None], 16, axis=0) * [1.0, 0.5, 0.25]
    tk.write_image(tmp_path / "a.tga", image)
    assert np.abs(tk.read_image(tmp_path / "a.tga") - image).max() <= 0.5 / 255 + 1e-7  # exact 8-bit
    tk.write_image(tmp_path / "a.jpg", image)
    back = tk.read_image(tmp_path / "a.jpg")
    assert back.shape == (16, 32, 3) and 0 < np.abs(back - image).max() < 0.05  # close, not exact
    with pytest.raises(tk.FileFormatError, match="TGA files are 8 bit here, got bits=16"):
        tk.write_image(tmp_path / "b.tga", image, bits=16)
    with pytest.raises(tk.FileFormatError, match="JPEG stores 1 or 3 channels, got 4"):
        tk.write_image(tmp_path / "b.jpg", np.zeros((2, 2, 4)))


def test_gltf_write_refuses_positions_beyond_float32(tmp_path):
    mesh = tk.Mesh(np.eye(3) * 1e300, [[0, 1, 2]])
    with pytest.raises(tk.FileFormatError, match=r"positions reach 1e\+300 at row 0, beyond float32's range"):
        tk.save(mesh, tmp_path / "huge.glb")
    assert list(tmp_path.iterdir()) == []


def test_gltf_write_renormalizes_tiny_and_huge_normals_and_replaces_zero_ones(tmp_path):
    normals = np.array([[0, 0, 1e-200], [0, 1e200, 1e200], [0, 0, 0.0]])
    mesh = tk.Mesh(np.eye(3), [[0, 1, 2]], normals=normals)
    with pytest.warns(tk.DegenerateGeometryWarning, match="1 normals have zero length"):
        tk.save(mesh, tmp_path / "n.glb")
    back = tk.load(tmp_path / "n.glb")
    np.testing.assert_allclose(back.normals, [[0, 0, 1], [0, 2**-0.5, 2**-0.5], [3**-0.5] * 3], atol=1e-7)


def test_lying_ply_and_stl_counts(tmp_path):
    tk.save(seam_mesh(), tmp_path / "m.ply")
    data = (tmp_path / "m.ply").read_bytes().replace(b"element face 2", b"element face 2000000000")
    (tmp_path / "lie.ply").write_bytes(data)
    with pytest.raises(tk.FileFormatError, match="element 'face' needs at least 2000000000 x 1 bytes but 26 remain"):
        tk.load(tmp_path / "lie.ply")
    tk.save(seam_mesh(), tmp_path / "m.stl")
    data = bytearray((tmp_path / "m.stl").read_bytes())
    data[80:84] = struct.pack("<I", 2**32 - 1)
    (tmp_path / "lie.stl").write_bytes(bytes(data))
    with pytest.raises(tk.FileFormatError, match="header says 4294967295 triangles but the file holds 2"):
        tk.load(tmp_path / "lie.stl")



def test_ascii_stl_keywords_in_upper_case_and_several_solids(tmp_path):
    # CAD tools that write "SOLID", "FACET NORMAL", "VERTEX": the file was refused ("has no 'vertex' lines")
    facet = " facet normal 0 0 1\n  outer loop\n   vertex {}\n   vertex {}\n   vertex {}\n  endloop\n endfacet\n"
    text = "solid a\n" + facet.format("0 0 0", "1 0 0", "1 1 0") + "endsolid a\nsolid b\n" + facet.format("0 0 2", "1.5E+00 0 2", "1 1 2") + "endsolid b\n"
    expected = [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 0, 2], [1.5, 0, 2], [1, 1, 2]]
    for name, content in (("lower.stl", text), ("upper.stl", text.upper())):
        (tmp_path / name).write_text(content)
        mesh = tk.load(tmp_path / name)
        assert mesh.positions.tolist() == expected and mesh.faces.tolist() == [[0, 1, 2], [3, 4, 5]], name


def test_stl_round_trip_keeps_corners_without_normals(tmp_path):
    tk.save(seam_mesh(), tmp_path / "m.stl")
    back = tk.load(tmp_path / "m.stl")
    assert back.normals is None and back.uvs is None
    np.testing.assert_allclose(back.corners("positions"), seam_mesh().corners("positions"), atol=1e-7)


def test_stl_corners_at_one_position_are_one_vertex(tmp_path):
    # an STL is a soup: unwrap and tangents wrote three vertices per triangle of it (Blender's and trimesh's
    # importers weld them); -0.0 is the position 0.0, and triangles keep their corners' order
    cube = tk.Mesh(np.array([[x, y, z] for x in (0.0, 1.0) for y in (0.0, 1.0) for z in (0.0, 1.0)]),
                   [[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1], [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    tk.save(cube, tmp_path / "cube.stl")
    data = bytearray((tmp_path / "cube.stl").read_bytes())
    data[84 + 12 : 84 + 16] = np.float32(-0.0).tobytes()  # the first corner's x: vertex 0 written as -0.0
    (tmp_path / "cube.stl").write_bytes(bytes(data))
    back = tk.load(tmp_path / "cube.stl")
    assert back.n_vertices == 8 and np.array_equal(back.corners("positions"), cube.corners("positions"))  # -0.0 compares equal
    _, first = np.unique(back.faces.reshape(-1), return_index=True)
    assert np.all(np.diff(first) > 0)  # vertices numbered in the order their first corners come


def test_corpus_stl_welds_to_blenders_vertices():
    # Blender's Suzanne written as STL by Blender: one vertex per distinct position of Blender's own mesh
    mesh = tk.load(CORPUS / "suzanne_binary.stl")
    reference = corpus_reference("suzanne_binary.stl")
    assert mesh.n_vertices == len(np.unique(reference["positions"].astype(np.float32), axis=0)) < 3 * mesh.n_faces


def test_mesh_repr_is_short():
    assert repr(seam_mesh().replace(name="seam")) == "Mesh('seam', 6 vertices, 2 faces, normals, uvs, tangents)"
    assert repr(tk.Mesh(np.eye(3), [[0, 1, 2]])) == "Mesh(3 vertices, 1 faces, no normals, uvs or tangents)"


def test_obj_numbers_parse_exactly_as_pythons_float(tmp_path, rng):
    # the compiled fast path (digits / 10**k) and the fallback (exponents, long decimals) both match strtod
    values = np.concatenate([rng.normal(0, 10.0, 300), rng.normal(0, 1e-5, 60), rng.normal(0, 1e12, 60), [0.1, -0.0, 1e-310, 5e-324, 1.7976931348623157e308]])
    values = values[: len(values) // 3 * 3]
    formats = ["{:.6f}", "{!r}", "{:.3e}", "{:.17g}", "{:.0f}", "{:+.9f}"]
    texts = [formats[i % len(formats)].format(v) for i, v in enumerate(values.tolist())]
    rows = [texts[i : i + 3] for i in range(0, len(texts), 3)]
    lines = [f"v {' '.join(row)}" for row in rows] + [f"f {i + 1} {i + 1} {i + 1}" for i in range(len(rows))]
    (tmp_path / "numbers.obj").write_text("\n".join(lines) + "\n")
    mesh = tk.load(tmp_path / "numbers.obj")
    expected = np.array([[float(t) for t in row] for row in rows])
    assert np.array_equal(mesh.positions.view(np.uint64), expected.view(np.uint64))  # bit for bit


def test_big_endian_ply_with_double_vertices_and_uint_lists(tmp_path):
    positions = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 0.5, 0]], ">f8")
    header = (
        "ply\nformat binary_big_endian 1.0\nelement vertex 5\nproperty double x\nproperty double y\nproperty double z\n"
        "element face 2\nproperty list ushort uint vertex_indices\nproperty uchar flags\nend_header\n"
    )
    quad = np.array([4], ">u2").tobytes() + np.array([0, 1, 2, 3], ">u4").tobytes() + b"\x07"
    triangle = np.array([3], ">u2").tobytes() + np.array([1, 4, 2], ">u4").tobytes() + b"\x01"
    (tmp_path / "big.ply").write_bytes(header.encode() + positions.tobytes() + quad + triangle)
    mesh = tk.load(tmp_path / "big.ply")
    assert np.array_equal(mesh.positions, positions.astype(np.float64))
    # the square's diagonals tie: split along 1-3 like Blender's exporter; then the triangle as stored
    assert mesh.faces.tolist() == [[0, 1, 3], [1, 2, 3], [1, 4, 2]]



@pytest.mark.parametrize("fmt", ["ascii", "binary_little_endian", "binary_big_endian"])
def test_ply_per_corner_texcoord_lists_are_the_uvs(tmp_path, fmt):
    # MeshLab writes UVs per face corner, as the face list 'texcoord': an ascii file with a fractional one was
    # refused ("face has list items that are not integers"), and every such file loaded without UVs
    positions = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    faces = [[0, 1, 2], [0, 2, 3]]
    # vertex 0 and 2 are on a UV seam: their corners in the second face have other UVs
    corner_uvs = [[[0.0, 0.0], [0.5, 0.0], [0.5, 0.5]], [[0.6, 0.1], [0.9, 0.6], [0.25, 0.75]]]
    header = (
        f"ply\nformat {fmt} 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
        "property uchar red\nproperty uchar green\nproperty uchar blue\n"
        "element face 2\nproperty list uchar int vertex_indices\nproperty list uchar float texcoord\nproperty int texnumber\nend_header\n"
    )
    colors = [[255, 0, 0], [0, 255, 0], [0, 0, 255], [255, 255, 255]]
    if fmt == "ascii":
        body = "".join(f"{x:g} {y:g} {z:g} {r} {g} {b}\n" for (x, y, z), (r, g, b) in zip(positions, colors))
        body += "".join(f"3 {' '.join(map(str, f))} 6 {' '.join(f'{v:g}' for uv in uvs for v in uv)} 0\n" for f, uvs in zip(faces, corner_uvs))
        data = header.encode() + body.encode()
    else:
        e = "<" if fmt == "binary_little_endian" else ">"
        vertex = np.empty(4, dtype=[("p", e + "f4", 3), ("c", "u1", 3)])
        vertex["p"], vertex["c"] = positions, colors
        rows = [np.array([3], "u1").tobytes() + np.array(f, e + "i4").tobytes() + np.array([6], "u1").tobytes()
                + np.array(uvs, e + "f4").tobytes() + np.array([0], e + "i4").tobytes() for f, uvs in zip(faces, corner_uvs)]
        data = header.encode() + vertex.tobytes() + b"".join(rows)
    (tmp_path / "wedge.ply").write_bytes(data)
    mesh = tk.load(tmp_path / "wedge.ply")
    # each distinct (vertex, uv) is a vertex, ordered by vertex then u: 0@(0,0) 0@(.6,.1) 1 2@(.5,.5) 2@(.9,.6) 3
    assert mesh.positions.tolist() == positions[[0, 0, 1, 2, 2, 3]].tolist()
    np.testing.assert_allclose(mesh.uvs, [[0, 0], [0.6, 0.1], [0.5, 0], [0.5, 0.5], [0.9, 0.6], [0.25, 0.75]], atol=1e-7)
    assert mesh.faces.tolist() == [[0, 2, 3], [1, 4, 5]]  # each face's corners in file order
    np.testing.assert_allclose(mesh.corners("uvs").reshape(2, 3, 2), corner_uvs, atol=1e-7)
    np.testing.assert_array_equal(mesh.colors[:, :3] * 255, np.array(colors)[[0, 0, 1, 2, 2, 3]])
    # a texcoord list that does not hold two values per corner is refused by face
    bad = data.replace(b"6 0.6 0.1 0.9 0.6 0.25 0.75", b"4 0.6 0.1 0.9 0.6") if fmt == "ascii" else None
    if bad is not None:
        (tmp_path / "bad.ply").write_bytes(bad)
        with pytest.raises(tk.FileFormatError, match="PLY face 1 has 3 corners but 4 texcoord values"):
            tk.load(tmp_path / "bad.ply")


def test_obj_writes_parts_and_srgb_colours_back(tmp_path):
    mesh = tk.Mesh(
        [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], [[0, 1, 2], [1, 3, 2], [0, 2, 3]],
        colors=[[0.1, 0.2, 0.3], [1, 0, 0], [0, 1, 0], [0, 0, 1]], parts=[1, 0, 1], part_names=("nut_low", "bolt_low"),
    )
    tk.save(mesh, tmp_path / "m.obj")
    back = tk.load(tmp_path / "m.obj")
    assert [back.part_names[p] for p in back.parts] == ["bolt_low", "nut_low", "bolt_low"]  # faces in their order
    np.testing.assert_array_equal(back.colors, mesh.colors)
    assert back.color_space == "sRGB"


def test_gltf_image_outside_the_folder_loads_the_mesh_and_refuses_the_texture(tmp_path):
    document = triangle_document(
        materials=[{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}],
        textures=[{"source": 0}],
        images=[{"uri": "../secret.png"}],
    )
    document["meshes"][0]["primitives"][0]["material"] = 0
    path = tmp_path / "t.glb"
    path.write_bytes(glb_bytes(document, np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], "<f4").tobytes()))
    mesh = tk.load(path)
    assert mesh.n_faces == 1 and mesh.texture.color_space == "sRGB"
    with pytest.raises(tk.FileFormatError, match=r"image uri '../secret.png' points outside the asset's folder"):
        tk.io.read_texture(mesh.texture)


def test_gltf_writes_vertex_colours_as_linear_color_0(tmp_path):
    srgb = np.array([[0.0, 0.5, 1.0], [0.04045, 0.2, 0.8], [1.0, 1.0, 0.0]])
    mesh = tk.Mesh(np.eye(3), [[0, 1, 2]], colors=srgb)
    tk.save(mesh, tmp_path / "m.glb")
    back = tk.load(tmp_path / "m.glb")
    assert back.color_space == "linear"
    linear = np.where(srgb <= 0.04045, srgb / 12.92, ((srgb + 0.055) / 1.055) ** 2.4)  # the sRGB curve, by its definition
    np.testing.assert_allclose(back.colors[:, :3], linear, atol=1e-7)
    assert np.allclose(linear[0], [0.0, 0.21404114, 1.0], atol=1e-7)


@pytest.mark.parametrize("suffix", [".glb", ".gltf"])
def test_gltf_writes_one_node_per_part_and_reads_the_parts_back(tmp_path, suffix):
    """A mesh with parts (an unwrapped `scene_low.obj`, say) keeps them through glTF: one node per part,
    named after it, with its own vertices; parts in order with their vertices in order read back exactly."""
    rng = np.random.default_rng(5)
    positions = np.vstack([rng.random((4, 3)), rng.random((3, 3)) + 2.0])
    faces = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6]])
    tangents = np.column_stack([np.tile([1.0, 0.0, 0.0], (7, 1)), [1, 1, -1, 1, -1, -1, 1]])
    mesh = tk.Mesh(positions, faces, uvs=rng.random((7, 2)), tangents=tangents, parts=[0, 0, 1], part_names=("bolt_low", "nut_low"))
    tk.save(mesh, tmp_path / f"parts{suffix}")
    back = tk.load(tmp_path / f"parts{suffix}")
    assert back.part_names == ("bolt_low", "nut_low") and back.parts.tolist() == [0, 0, 1]
    assert back.faces.tolist() == faces.tolist()
    np.testing.assert_allclose(back.positions, positions, atol=1e-6)  # float32 in the file
    np.testing.assert_allclose(back.uvs, mesh.uvs, atol=1e-6)
    assert back.tangents[:, 3].tolist() == tangents[:, 3].tolist()
    # a part with no faces gets no node; a mesh without parts stays one node named after the mesh
    empty = mesh.replace(parts=[0, 0, 2], part_names=("bolt_low", "unused", "nut_low"))
    tk.save(empty, tmp_path / f"empty{suffix}")
    assert tk.load(tmp_path / f"empty{suffix}").part_names == ("bolt_low", "nut_low")
    tk.save(tk.Mesh(positions, faces, name="scene"), tmp_path / f"one{suffix}")
    assert tk.load(tmp_path / f"one{suffix}").part_names == ("scene",)


def test_tangents_and_the_bakes_glb_mesh_keep_the_parts(tmp_path):
    """``vertex_tangents`` (tangentkit tangents) and ``corner_mesh`` (bake --glb) re-weld vertices; the
    faces keep their order, so each keeps its part (and vertex_tangents, whose vertices each come from one
    input vertex, its colour)."""
    from tangentkit.bake import corner_mesh

    positions = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [3, 0, 0], [4, 0, 0], [4, 1, 0]], float)
    faces = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6]])
    uvs = positions[:, :2] / 4.0
    colors = np.column_stack([np.linspace(0, 1, 7), np.zeros(7), np.ones(7), np.ones(7)])
    mesh = tk.Mesh(positions, faces, normals=np.tile([0.0, 0.0, 1.0], (7, 1)), uvs=uvs, colors=colors, parts=[0, 0, 1], part_names=("A_low", "B_low"))
    with_tangents = tk.vertex_tangents(mesh)
    assert with_tangents.part_names == ("A_low", "B_low") and with_tangents.parts.tolist() == [0, 0, 1]
    corners = with_tangents.faces.reshape(-1)
    np.testing.assert_array_equal(with_tangents.colors[corners], colors[faces.reshape(-1)])
    glb = corner_mesh(mesh, tk.corner_tangents(mesh.positions, mesh.normals, mesh.uvs, mesh.faces))
    assert glb.part_names == ("A_low", "B_low") and glb.parts.tolist() == [0, 0, 1]
    tk.save(glb, tmp_path / "low.glb")
    assert tk.load(tmp_path / "low.glb").part_names == ("A_low", "B_low")


# ----------------------------------------------------------------------------------------------------
# attributes that some faces (primitives) have and others not: kept, the rest filled, one warning


def test_obj_with_uvs_and_normals_on_some_faces_keeps_them_and_fills_the_rest(tmp_path):
    # a square of two triangles beside a third whose corners have neither vt nor vn (an object without a UV map)
    text = (
        "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nv 2 1 0\n"
        "vt 0.1 0.2\nvt 0.9 0.2\nvt 0.9 0.8\nvt 0.1 0.8\nvn 0 0 1\n"
        "o mapped\nf 1/1/1 2/2/1 3/3/1\nf 1/1/1 3/3/1 4/4/1\no bare\nf 2 5 6\n"
    )
    (tmp_path / "partial.obj").write_text(text)
    with pytest.warns(tk.DegenerateGeometryWarning) as caught:
        mesh = tk.load(tmp_path / "partial.obj")
    messages = sorted(str(w.message) for w in caught)
    assert messages == [
        "partial.obj: 1 of 3 faces have corners without a UV (vt) while other faces have one: those corners get UV (0, 0) (as in Blender's importer), so those faces cover no texel of a map",
        "partial.obj: 1 of 3 faces have corners without a normal (vn) while other faces have one: those corners get the smooth normal of their position (the one meaning of a missing normal)",
    ]
    corners = mesh.faces
    bare = mesh.parts == mesh.part_names.index("bare")
    assert np.array_equal(mesh.positions[corners[bare][0]], [[1, 0, 0], [2, 0, 0], [2, 1, 0]])
    assert np.array_equal(mesh.uvs[corners[bare][0]], np.zeros((3, 2)))  # Blender's importer gives (0, 0)
    expected_uv = {(0, 0): (0.1, 0.2), (1, 0): (0.9, 0.2), (1, 1): (0.9, 0.8), (0, 1): (0.1, 0.8)}
    for face in corners[~bare]:
        for vertex in face:
            assert tuple(mesh.uvs[vertex]) == expected_uv[tuple(mesh.positions[vertex][:2].astype(int))]
    assert np.array_equal(mesh.normals, np.tile([0.0, 0.0, 1.0], (mesh.n_vertices, 1)))  # all in z = 0: the smooth normal is +z
    # (1, 0, 0) is a vertex of both objects: once with its vt/vn, once without
    assert int(np.count_nonzero((mesh.positions == [1, 0, 0]).all(axis=1))) == 2


def test_obj_with_normals_and_no_uvs_keeps_its_normals(tmp_path):
    (tmp_path / "n.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0.6 0 0.8\nf 1//1 2//1 3//1\n")
    mesh = tk.load(tmp_path / "n.obj")
    assert mesh.uvs is None and np.array_equal(mesh.normals, np.tile([0.6, 0.0, 0.8], (3, 1)))


def test_obj_bake_of_a_low_mesh_with_an_unmapped_object_bakes_the_mapped_one(tmp_path):
    text = (
        "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 3 0 0\nv 4 0 0\nv 4 1 0\n"
        "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
        "f 1/1 2/2 3/3\nf 1/1 3/3 4/4\nf 5 6 7\n"
    )
    (tmp_path / "low.obj").write_text(text)
    with pytest.warns(tk.DegenerateGeometryWarning):
        low = tk.load(tmp_path / "low.obj")
    with pytest.warns(tk.DegenerateGeometryWarning):  # the unmapped triangle's zero UV area: its tangent fallback
        result = tk.bake(low, low, size=16, padding=0)
    assert result.mask.all() and not result.miss_mask.any()  # the unit square's two triangles cover the map
    image = result.maps["normal"]  # the square baked onto itself: flat, (0.5, 0.5, 1)
    assert np.allclose(image[..., :2], 0.5, atol=1e-6) and np.allclose(image[..., 2], 1.0, atol=1e-6)


def test_gltf_primitives_with_and_without_normals_uvs_and_colours_join_with_fills(tmp_path):
    quad = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [5, 0, 0], [6, 0, 0], [5, 1, 0]], "<f4")
    normals = np.array([[0, 0, 1]] * 3, "<f4")
    uvs = np.array([[0.25, 0.5], [0.75, 0.5], [0.25, 0.0]], "<f4")
    binary = quad.tobytes() + normals.tobytes() + uvs.tobytes()
    document = triangle_document(
        meshes=[{"primitives": [
            {"attributes": {"POSITION": 0, "NORMAL": 2, "TEXCOORD_0": 3}},
            {"attributes": {"POSITION": 1}},
            {"attributes": {"POSITION": 1}, "mode": 1},  # lines: not read
        ]}],
        accessors=[
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3"},
            {"bufferView": 1, "componentType": 5126, "count": 3, "type": "VEC3"},
            {"bufferView": 2, "componentType": 5126, "count": 3, "type": "VEC3"},
            {"bufferView": 3, "componentType": 5126, "count": 3, "type": "VEC2"},
        ],
        bufferViews=[
            {"buffer": 0, "byteLength": 36}, {"buffer": 0, "byteOffset": 36, "byteLength": 36},
            {"buffer": 0, "byteOffset": 72, "byteLength": 36}, {"buffer": 0, "byteOffset": 108, "byteLength": 24},
        ],
        buffers=[{"byteLength": len(binary)}],
    )
    (tmp_path / "mixed.glb").write_bytes(glb_bytes(document, binary))
    with pytest.warns(tk.DegenerateGeometryWarning) as caught:
        mesh = tk.load(tmp_path / "mixed.glb")
    messages = sorted(str(w.message) for w in caught)
    assert messages == [
        "mixed.glb: of the file's 2 triangles, 1 have no NORMAL (they get the smooth normal of their position); "
        "1 have no TEXCOORD_0 (they get UV (0, 0), as in Blender's importer, and cover no texel of a map)",
        "mixed.glb: primitives of mode 1 (points, lines, strips or fans) are not read; only the triangle primitives are",
    ]
    assert mesh.n_faces == 2 and np.array_equal(mesh.positions, quad)
    assert np.allclose(mesh.uvs[:3], np.column_stack([uvs[:, 0], 1.0 - uvs[:, 1]])) and np.array_equal(mesh.uvs[3:], np.zeros((3, 2)))
    assert np.array_equal(mesh.normals, np.tile([0.0, 0.0, 1.0], (6, 1)))
