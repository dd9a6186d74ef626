import json
import struct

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
    ],
)
def test_bad_obj_files(tmp_path, content, message):
    (tmp_path / "bad.obj").write_bytes(content)
    with pytest.raises(tk.FileFormatError, match=message):
        tk.load(tmp_path / "bad.obj")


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
