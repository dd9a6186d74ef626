"""Files: meshes (OBJ and PLY through trimesh, glTF/GLB), images through OpenImageIO, atomic writes.

This is the only module that imports trimesh and OpenImageIO. Every write goes to a temporary name in
the destination folder and is renamed into place, so a failure never leaves a partial file behind.
"""

from __future__ import annotations

import base64
import json
import struct
import tempfile
from pathlib import Path

import numpy as np

from ._atomic import atomic_path
from ._errors import FileFormatError, MeshError
from .mesh import Mesh

__all__ = ["load", "save", "read_image", "write_image", "atomic_path", "MESH_FORMATS", "IMAGE_FORMATS"]

MESH_FORMATS = (".obj", ".ply", ".glb", ".gltf")
IMAGE_FORMATS = (".png", ".tif", ".tiff", ".exr")


def _suffix(path, allowed, what) -> str:
    suffix = Path(path).suffix.lower()
    if suffix not in allowed:
        raise FileFormatError(f"{path}: unsupported {what} format {suffix or '(no extension)'!r}; use one of {', '.join(allowed)}")
    return suffix


def _existing(path) -> Path:
    path = Path(path)
    if not path.is_file():
        raise FileFormatError(f"{path}: no such file")
    return path


# ----------------------------------------------------------------------------------------------------
# meshes


def load(path) -> Mesh:
    """Read a triangle mesh from OBJ, PLY, glTF or GLB, keeping every vertex as stored.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    Mesh
        Positions, faces and, when the file has them, normals, UVs (v up) and, for glTF, TANGENT.

    Notes
    -----
    No vertex is merged: OBJ corners with different ``v/vt/vn`` triplets become different vertices.
    glTF UVs are stored v-down and are flipped to the library's v-up on read; node transforms are applied.
    Several objects in one file are concatenated into one mesh.
    """
    path = _existing(path)
    suffix = _suffix(path, MESH_FORMATS, "mesh")
    try:
        if suffix in (".glb", ".gltf"):
            mesh = _load_gltf(path)
        else:
            mesh = _load_trimesh(path, suffix)
    except (FileFormatError, MeshError) as exc:
        raise FileFormatError(f"{path}: {exc}") from None
    except Exception as exc:  # parsers raise anything on truncated or corrupt files
        raise FileFormatError(f"{path}: cannot read {suffix[1:].upper()} file ({type(exc).__name__}: {exc})") from None
    if mesh.n_faces == 0:
        raise FileFormatError(f"{path}: the file has no triangles")
    return mesh


def _load_trimesh(path: Path, suffix: str) -> Mesh:
    from trimesh.exchange import obj, ply

    with open(path, "rb") as file:
        if suffix == ".obj":
            loaded = obj.load_obj(file)
            parts = list(loaded["geometry"].values()) if "geometry" in loaded else [loaded]
        else:
            parts = [ply.load_ply(file)]
    parts = [part for part in parts if len(part.get("faces", ())) > 0]
    if not parts:
        raise FileFormatError("the file has no triangles")
    positions, faces, normals, uvs = [], [], [], []
    offset = 0
    for part in parts:
        vertices = np.asarray(part["vertices"], dtype=np.float64)
        part_faces = np.asarray(part["faces"], dtype=np.int64)
        if part_faces.ndim != 2 or part_faces.shape[1] != 3:
            raise FileFormatError(f"faces of shape {part_faces.shape} are not triangles")
        positions.append(vertices)
        faces.append(part_faces + offset)
        offset += len(vertices)
        normals.append(part.get("vertex_normals"))
        visual = part.get("visual")
        uvs.append(getattr(visual, "uv", None) if visual is not None else None)

    def joined(items):
        if any(item is None or len(item) == 0 for item in items):
            return None
        return np.concatenate([np.asarray(item, dtype=np.float64) for item in items])

    return Mesh(np.concatenate(positions), np.concatenate(faces), normals=joined(normals), uvs=joined(uvs), name=path.stem)


def save(mesh: Mesh, path, *, normal_map=None, base_color=None) -> None:
    """Write ``mesh`` to OBJ, PLY, glTF or GLB, atomically.

    Parameters
    ----------
    mesh : Mesh
    path : str or Path
        The format follows the extension.
    normal_map : (h, w, 3) float array or str or Path, optional
        glTF only: a +Y tangent-space normal map (values in [0, 1]) or a PNG file, embedded as the
        material's ``normalTexture``.
    base_color : (h, w, 3 or 4) float array or str or Path, optional
        glTF only: the material's base colour texture.

    Notes
    -----
    glTF gets POSITION, NORMAL (normalized), TEXCOORD_0 (flipped to v down) and TANGENT when the mesh
    has them, and uint32 indices. Vertices are written as they are: nothing is merged or reordered.
    """
    if not isinstance(mesh, Mesh):
        raise MeshError(f"save needs a tangentkit.Mesh, got {type(mesh).__name__}")
    suffix = _suffix(path, MESH_FORMATS, "mesh")
    if (normal_map is not None or base_color is not None) and suffix not in (".glb", ".gltf"):
        raise FileFormatError(f"{path}: textures can only be embedded in glTF/GLB files")
    with atomic_path(path) as temporary:
        if suffix in (".glb", ".gltf"):
            _save_gltf(mesh, temporary, binary=suffix == ".glb", normal_map=normal_map, base_color=base_color)
        else:
            _save_trimesh(mesh, temporary, suffix)


def _save_trimesh(mesh: Mesh, path: Path, suffix: str) -> None:
    if suffix == ".obj":
        lines = ["# tangentkit"]
        lines += [f"v {x!r} {y!r} {z!r}" for x, y, z in mesh.positions.tolist()]
        if mesh.uvs is not None:
            lines += [f"vt {u!r} {v!r}" for u, v in mesh.uvs.tolist()]
        if mesh.normals is not None:
            lines += [f"vn {x!r} {y!r} {z!r}" for x, y, z in mesh.normals.tolist()]
        one = mesh.faces + 1
        if mesh.uvs is not None and mesh.normals is not None:
            lines += [f"f {a}/{a}/{a} {b}/{b}/{b} {c}/{c}/{c}" for a, b, c in one.tolist()]
        elif mesh.uvs is not None:
            lines += [f"f {a}/{a} {b}/{b} {c}/{c}" for a, b, c in one.tolist()]
        elif mesh.normals is not None:
            lines += [f"f {a}//{a} {b}//{b} {c}//{c}" for a, b, c in one.tolist()]
        else:
            lines += [f"f {a} {b} {c}" for a, b, c in one.tolist()]
        path.write_text("\n".join(lines) + "\n")
        return
    # PLY: binary little endian, float64 so nothing is rounded
    n = mesh.n_vertices
    fields = [("x", mesh.positions[:, 0]), ("y", mesh.positions[:, 1]), ("z", mesh.positions[:, 2])]
    if mesh.normals is not None:
        fields += [(name, mesh.normals[:, i]) for i, name in enumerate(("nx", "ny", "nz"))]
    if mesh.uvs is not None:
        fields += [("s", mesh.uvs[:, 0]), ("t", mesh.uvs[:, 1])]
    vertex = np.empty(n, dtype=[(name, "<f8") for name, _ in fields])
    for name, column in fields:
        vertex[name] = column
    face = np.empty(mesh.n_faces, dtype=[("count", "u1"), ("indices", "<i4", (3,))])
    face["count"] = 3
    face["indices"] = mesh.faces
    header = ["ply", "format binary_little_endian 1.0", "comment tangentkit", f"element vertex {n}"]
    header += [f"property double {name}" for name, _ in fields]
    header += [f"element face {mesh.n_faces}", "property list uchar int vertex_indices", "end_header"]
    with open(path, "wb") as file:
        file.write(("\n".join(header) + "\n").encode("ascii"))
        file.write(vertex.tobytes())
        file.write(face.tobytes())


# glTF ------------------------------------------------------------------------------------------------

_COMPONENT = {5120: "i1", 5121: "u1", 5122: "<i2", 5123: "<u2", 5125: "<u4", 5126: "<f4"}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}


def _load_gltf(path: Path) -> Mesh:
    data = path.read_bytes()
    if path.suffix.lower() == ".glb":
        if len(data) < 20 or data[:4] != b"glTF":
            raise FileFormatError("not a GLB file (bad magic)")
        _, _, total = struct.unpack_from("<4sII", data, 0)
        if total > len(data):
            raise FileFormatError(f"truncated GLB: header says {total} bytes, file has {len(data)}")
        length, kind = struct.unpack_from("<II", data, 12)
        if kind != 0x4E4F534A:
            raise FileFormatError("GLB's first chunk is not JSON")
        document = json.loads(data[20 : 20 + length])
        binary = b""
        at = 20 + length
        if at + 8 <= len(data):
            blength, _ = struct.unpack_from("<II", data, at)
            binary = data[at + 8 : at + 8 + blength]
    else:
        document = json.loads(data)
        binary = b""

    def buffer_bytes(index):
        buffer = document["buffers"][index]
        uri = buffer.get("uri")
        if uri is None:
            return binary
        if uri.startswith("data:"):
            return base64.b64decode(uri.split(",", 1)[1])
        return (path.parent / uri).read_bytes()

    buffers = {}

    def accessor(index):
        spec = document["accessors"][index]
        if "sparse" in spec:
            raise FileFormatError("sparse glTF accessors are not supported")
        width = _WIDTH[spec["type"]]
        dtype = np.dtype(_COMPONENT[spec["componentType"]])
        count = spec["count"]
        view = document["bufferViews"][spec["bufferView"]]
        if view["buffer"] not in buffers:
            buffers[view["buffer"]] = buffer_bytes(view["buffer"])
        raw = buffers[view["buffer"]]
        start = view.get("byteOffset", 0) + spec.get("byteOffset", 0)
        stride = view.get("byteStride", width * dtype.itemsize)
        end = start + stride * (count - 1) + width * dtype.itemsize
        if count and end > len(raw):
            raise FileFormatError(f"accessor {index} reads past the end of its buffer (truncated file?)")
        values = np.ndarray((count, width), dtype=dtype, buffer=raw, offset=start, strides=(stride, dtype.itemsize))
        values = values.astype(np.float64 if dtype.kind == "f" or spec.get("normalized") else np.int64)
        if spec.get("normalized") and dtype.kind in "iu":
            values = values / np.iinfo(dtype).max
        return values

    matrices = _gltf_world_matrices(document)
    positions, faces, normals, uvs, tangents = [], [], [], [], []
    offset = 0
    for node_index, matrix in matrices:
        mesh_spec = document["meshes"][document["nodes"][node_index]["mesh"]]
        for primitive in mesh_spec["primitives"]:
            if primitive.get("mode", 4) != 4:
                continue
            attributes = primitive["attributes"]
            p = accessor(attributes["POSITION"])
            if "indices" in primitive:
                f = accessor(primitive["indices"]).reshape(-1, 3)
            else:
                f = np.arange(len(p)).reshape(-1, 3)
            linear = matrix[:3, :3]
            positions.append(p @ linear.T + matrix[:3, 3])
            faces.append(f + offset)
            offset += len(p)
            normal_matrix = np.linalg.inv(linear).T
            flip = np.linalg.det(linear) < 0
            if flip:
                faces[-1] = faces[-1][:, ::-1]
            normals.append(accessor(attributes["NORMAL"]) @ normal_matrix.T if "NORMAL" in attributes else None)
            if "TEXCOORD_0" in attributes:
                uv = accessor(attributes["TEXCOORD_0"])
                uvs.append(np.column_stack([uv[:, 0], 1.0 - uv[:, 1]]))
            else:
                uvs.append(None)
            if "TANGENT" in attributes:
                t = accessor(attributes["TANGENT"])
                t[:, :3] = t[:, :3] @ linear.T
                tangents.append(t)
            else:
                tangents.append(None)
    if not positions:
        raise FileFormatError("the file has no triangle primitives")

    def joined(items):
        return None if any(item is None for item in items) else np.concatenate(items)

    return Mesh(
        np.concatenate(positions),
        np.concatenate(faces),
        normals=joined(normals),
        uvs=joined(uvs),
        tangents=joined(tangents),
        name=path.stem,
    )


def _gltf_world_matrices(document) -> list:
    """(node index, 4x4 world matrix) for every node with a mesh in the default scene."""

    def local(node):
        if "matrix" in node:
            return np.array(node["matrix"], dtype=np.float64).reshape(4, 4).T
        t = np.array(node.get("translation", (0, 0, 0)), dtype=np.float64)
        x, y, z, w = node.get("rotation", (0, 0, 0, 1))
        r = np.array(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
            ]
        )
        s = np.array(node.get("scale", (1, 1, 1)), dtype=np.float64)
        matrix = np.eye(4)
        matrix[:3, :3] = r * s
        matrix[:3, 3] = t
        return matrix

    nodes = document.get("nodes", [])
    scenes = document.get("scenes")
    if scenes:
        roots = scenes[document.get("scene", 0)].get("nodes", [])
    else:
        children = {c for node in nodes for c in node.get("children", [])}
        roots = [i for i in range(len(nodes)) if i not in children]
    found = []
    stack = [(i, np.eye(4)) for i in reversed(roots)]
    while stack:
        index, parent = stack.pop()
        node = nodes[index]
        world = parent @ local(node)
        if "mesh" in node:
            found.append((index, world))
        stack.extend((c, world) for c in reversed(node.get("children", [])))
    return found


def _png_bytes(image) -> bytes:
    """A texture for glTF: PNG bytes from a file or from a float image in [0, 1] (8-bit)."""
    if isinstance(image, (str, Path)):
        image = read_image(image)
    with tempfile.TemporaryDirectory() as folder:
        target = Path(folder) / "texture.png"
        write_image(target, np.asarray(image), bits=8)
        return target.read_bytes()


def _save_gltf(mesh: Mesh, path: Path, *, binary: bool, normal_map=None, base_color=None) -> None:
    chunks: list[bytes] = []
    views: list[dict] = []
    accessors: list[dict] = []
    length = 0

    def add_view(payload: bytes, target=None) -> int:
        nonlocal length
        pad = (-length) % 4
        if pad:
            chunks.append(b"\0" * pad)
            length += pad
        view = {"buffer": 0, "byteOffset": length, "byteLength": len(payload)}
        if target is not None:
            view["target"] = target
        views.append(view)
        chunks.append(payload)
        length += len(payload)
        return len(views) - 1

    def add_accessor(values: np.ndarray, kind: str, component: int, target: int, bounds=False) -> int:
        view = add_view(values.tobytes(), target)
        spec = {"bufferView": view, "componentType": component, "count": int(values.shape[0]), "type": kind}
        if bounds:
            spec["min"] = values.min(axis=0).tolist()
            spec["max"] = values.max(axis=0).tolist()
        accessors.append(spec)
        return len(accessors) - 1

    attributes = {"POSITION": add_accessor(mesh.positions.astype("<f4"), "VEC3", 5126, 34962, bounds=True)}
    if mesh.normals is not None:
        normals = mesh.normals / np.linalg.norm(mesh.normals, axis=1, keepdims=True).clip(1e-300)
        attributes["NORMAL"] = add_accessor(normals.astype("<f4"), "VEC3", 5126, 34962)
    if mesh.uvs is not None:
        uv = np.column_stack([mesh.uvs[:, 0], 1.0 - mesh.uvs[:, 1]])
        attributes["TEXCOORD_0"] = add_accessor(uv.astype("<f4"), "VEC2", 5126, 34962)
    if mesh.tangents is not None:
        attributes["TANGENT"] = add_accessor(mesh.tangents.astype("<f4"), "VEC4", 5126, 34962)
    indices = add_accessor(mesh.faces.reshape(-1, 1).astype("<u4"), "SCALAR", 5125, 34963)
    primitive = {"attributes": attributes, "indices": indices, "mode": 4}
    document: dict = {
        "asset": {"version": "2.0", "generator": "tangentkit"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "name": mesh.name or "mesh"}],
        "meshes": [{"primitives": [primitive], "name": mesh.name or "mesh"}],
    }
    textures = {}
    for key, image in (("normalTexture", normal_map), ("baseColorTexture", base_color)):
        if image is not None:
            textures[key] = add_view(_png_bytes(image))
    if textures:
        document["images"] = [{"bufferView": view, "mimeType": "image/png"} for view in textures.values()]
        document["samplers"] = [{"magFilter": 9729, "minFilter": 9987, "wrapS": 10497, "wrapT": 10497}]
        document["textures"] = [{"source": i, "sampler": 0} for i in range(len(textures))]
        material: dict = {"pbrMetallicRoughness": {"metallicFactor": 0.0, "roughnessFactor": 0.5}, "name": "baked"}
        for i, key in enumerate(textures):
            if key == "normalTexture":
                material["normalTexture"] = {"index": i}
            else:
                material["pbrMetallicRoughness"]["baseColorTexture"] = {"index": i}
        document["materials"] = [material]
        primitive["material"] = 0
    payload = b"".join(chunks)
    payload += b"\0" * ((-len(payload)) % 4)
    document["buffers"] = [{"byteLength": len(payload)}]
    document["bufferViews"] = views
    document["accessors"] = accessors
    if not binary:
        document["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(payload).decode()
        path.write_text(json.dumps(document))
        return
    text = json.dumps(document, separators=(",", ":")).encode()
    text += b" " * ((-len(text)) % 4)
    total = 12 + 8 + len(text) + 8 + len(payload)
    with open(path, "wb") as file:
        file.write(struct.pack("<4sII", b"glTF", 2, total))
        file.write(struct.pack("<II", len(text), 0x4E4F534A))
        file.write(text)
        file.write(struct.pack("<II", len(payload), 0x004E4942))
        file.write(payload)


# ----------------------------------------------------------------------------------------------------
# images


def read_image(path) -> np.ndarray:
    """Read an image as float32 ``(h, w, c)``, row 0 = top, values as stored (linear, never sRGB-decoded).

    8- and 16-bit integer files are scaled to [0, 1].
    """
    import OpenImageIO as oiio

    path = _existing(path)
    source = oiio.ImageInput.open(str(path))
    if source is None:
        raise FileFormatError(f"{path}: cannot read image ({oiio.geterror() or 'unknown format'})")
    try:
        pixels = source.read_image(format=oiio.FLOAT)
        error = source.geterror()
    finally:
        source.close()
    if pixels is None or error:
        raise FileFormatError(f"{path}: cannot read image ({error or 'no pixels'})")
    pixels = np.asarray(pixels, dtype=np.float32)
    if pixels.ndim == 2:
        pixels = pixels[:, :, None]
    return pixels


def write_image(path, image, *, bits: int | None = None) -> None:
    """Write a float image ``(h, w, c)`` (or ``(h, w)``) atomically through OpenImageIO.

    Parameters
    ----------
    path : str or Path
        ``.png`` (8 or 16 bit, default 16), ``.tif``/``.tiff`` (8 or 16 bit, default 16), ``.exr`` (float32).
    image : array
        Row 0 is the top of the picture. Integer formats clip to [0, 1] and round to nearest.
    bits : {8, 16}, optional
        Bit depth of PNG and TIFF files.
    """
    import OpenImageIO as oiio

    suffix = _suffix(path, IMAGE_FORMATS, "image")
    image = np.asarray(image, dtype=np.float32)
    if image.ndim == 2:
        image = image[:, :, None]
    if image.ndim != 3 or image.shape[2] not in (1, 2, 3, 4) or image.shape[0] == 0 or image.shape[1] == 0:
        raise FileFormatError(f"image must have shape (h, w, c) with 1 to 4 channels, got {image.shape}")
    if suffix == ".exr":
        if bits is not None:
            raise FileFormatError(f"EXR files are float; bits={bits} applies to PNG and TIFF only")
        fmt, pixels = oiio.FLOAT, np.ascontiguousarray(image)
    else:
        bits = 16 if bits is None else bits
        if bits not in (8, 16):
            raise FileFormatError(f"bits must be 8 or 16, got {bits}")
        top = 255 if bits == 8 else 65535
        pixels = np.rint(np.clip(np.nan_to_num(image), 0.0, 1.0) * top).astype(np.uint8 if bits == 8 else np.uint16)
        fmt = oiio.UINT8 if bits == 8 else oiio.UINT16
    height, width, channels = image.shape
    with atomic_path(path) as temporary:
        output = oiio.ImageOutput.create(str(temporary))
        if output is None:
            raise FileFormatError(f"{path}: OpenImageIO cannot write this format ({oiio.geterror()})")
        spec = oiio.ImageSpec(width, height, channels, fmt)
        spec.attribute("oiio:ColorSpace", "Linear" if suffix == ".exr" else "linear")
        if suffix == ".exr":
            spec.attribute("compression", "zip")
        ok = output.open(str(temporary), spec) and output.write_image(pixels)
        error = output.geterror()
        output.close()
        if not ok:
            raise FileFormatError(f"{path}: cannot write image ({error})")
