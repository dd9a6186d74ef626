"""glTF 2.0 and GLB, read and written by tangentkit itself (TANGENT and the v flip exact).

Reading bounds everything a header may ask for by the bytes present before allocating: every
accessor must lie inside its buffer view and every view inside its buffer; a sparse accessor (or one
without a view: zeros) is read dense, its substitutions applied. The node graph is walked with a visited
set; buffer URIs are percent-decoded and must stay inside the asset's folder.

Beyond the geometry the reader keeps: a part per node (named after the node; a mesh of several
primitives is one part per primitive, ``node/material``, nodes of one name merge), ``COLOR_0`` (linear,
the glTF rule; RGB gets alpha 1), and the base-colour texture of the material that the most triangles
use among those with a ``baseColorTexture`` (sRGB, the glTF rule; an image in the GLB's buffer or a data
URI is kept as bytes, a file beside the asset as its path), and, where the faces' materials have
different ones, every one with each face's (``textures``, ``face_textures``). Only ``TEXCOORD_0`` is read: a texture
that names another set is not taken. A file that requires a geometry compression extension (Draco,
meshoptimizer) is refused by its name.

Primitives that differ in what they carry: where some triangle primitives have ``NORMAL``
(``TEXCOORD_0``) and others not, the others get the smooth normal of their position (UV (0, 0), as
Blender's importer gives them); ``TANGENT`` is read only when every primitive has it (else every corner
gets MikkTSpace's); a primitive without ``COLOR_0`` is white. One ``DegenerateGeometryWarning`` says what
was filled, and another that points, lines, strips or fans were not read.
"""

from __future__ import annotations

import base64
import binascii
import json
import struct
import urllib.parse
from pathlib import Path

import numpy as np

from .. import _srgb
from .._errors import FileFormatError

_COMPONENT = {5120: "i1", 5121: "u1", 5122: "<i2", 5123: "<u2", 5125: "<u4", 5126: "<f4"}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}
_JSON, _BIN = 0x4E4F534A, 0x004E4942


def _integer(value, what, minimum=0) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise FileFormatError(f"{what} must be an integer >= {minimum}, got {value!r:.40}")
    return value


def _item(items, index, what):
    index = _integer(index, f"{what} index")
    if not isinstance(items, list) or index >= len(items) or not isinstance(items[index], dict):
        raise FileFormatError(f"{what} {index} does not exist (the file has {len(items) if isinstance(items, list) else 0})")
    return items[index]


def _document(path: Path, data: bytes):
    """The JSON document and the GLB binary chunk (b"" for .gltf)."""
    binary = b""
    if path.suffix.lower() == ".glb":
        if len(data) < 20 or data[:4] != b"glTF":
            raise FileFormatError("not a GLB file (bad magic)")
        _, version, total = struct.unpack_from("<4sII", data, 0)
        if version != 2:
            raise FileFormatError(f"GLB version {version} is not supported (only glTF 2.0)")
        if total > len(data):
            raise FileFormatError(f"truncated GLB: header says {total} bytes, file has {len(data)}")
        length, kind = struct.unpack_from("<II", data, 12)
        if kind != _JSON:
            raise FileFormatError("GLB's first chunk is not JSON")
        if 20 + length > len(data):
            raise FileFormatError(f"truncated GLB: JSON chunk of {length} bytes, file has {len(data) - 20} after the header")
        text = data[20 : 20 + length]
        at = 20 + length + (-length) % 4
        if at + 8 <= len(data):
            blength, bkind = struct.unpack_from("<II", data, at)
            if bkind == _BIN:
                if at + 8 + blength > len(data):
                    raise FileFormatError(f"truncated GLB: BIN chunk of {blength} bytes, {len(data) - at - 8} present")
                binary = data[at + 8 : at + 8 + blength]
    else:
        text = data
    try:
        document = json.loads(text)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise FileFormatError(f"not a glTF file (its JSON does not parse: {exc})") from None
    except RecursionError:
        raise FileFormatError("not a glTF file (its JSON nests too deeply)") from None
    if not isinstance(document, dict):
        raise FileFormatError("not a glTF file (its JSON is not an object)")
    return document, binary


class _Buffers:
    """Buffer bytes on demand, each read once; external files only inside the asset's folder."""

    def __init__(self, path: Path, document: dict, binary: bytes):
        self.path, self.document, self.binary, self.cache = path, document, binary, {}

    def __call__(self, index: int) -> bytes:
        if index not in self.cache:
            self.cache[index] = self._read(index)
        return self.cache[index]

    def _read(self, index: int) -> bytes:
        spec = _item(self.document.get("buffers"), index, "buffer")
        declared = _integer(spec.get("byteLength"), f"buffer {index} byteLength", 0)
        uri = spec.get("uri")
        if uri is None:
            data = self.binary
        elif not isinstance(uri, str):
            raise FileFormatError(f"buffer {index} uri must be a string, got {uri!r:.40}")
        elif uri.startswith("data:"):
            if len(uri.partition(",")[2]) > 4 * (declared + 2) // 3 + 4 + 64:
                raise FileFormatError(f"buffer {index}: data URI is longer than its byteLength {declared} needs")
            data, _ = data_uri(uri, f"buffer {index}")
        else:
            data = self._external(index, uri)
        if len(data) < declared:
            raise FileFormatError(f"buffer {index} has {len(data)} bytes but its byteLength says {declared} (truncated file?)")
        return data

    def _external(self, index: int, uri: str) -> bytes:
        parsed = urllib.parse.urlsplit(uri)
        if parsed.scheme or parsed.netloc:
            raise FileFormatError(f"buffer {index} uri {uri!r:.80}: only files beside the asset are read")
        name = urllib.parse.unquote(parsed.path)
        folder = self.path.parent.resolve()
        target = (folder / name).resolve()
        if Path(name).is_absolute() or not target.is_relative_to(folder):
            raise FileFormatError(f"buffer {index} uri {uri!r:.80} points outside the asset's folder {folder}; refused")
        if not target.is_file():
            raise FileFormatError(f"buffer {index} uri {uri!r:.80}: no such file {target}")
        return target.read_bytes()


def read(path: Path, data: bytes):
    """Parse glTF/GLB bytes into (positions, faces, normals, uvs, tangents, extras); None for what is
    absent; ``extras`` holds ``colors``, ``color_space``, ``parts``, ``part_names`` and ``texture``.
    Node transforms that overflow (a matrix of 1e308) give Inf, which the mesh check then refuses by
    name, without numpy's overflow warnings on the way."""
    with np.errstate(over="ignore", invalid="ignore"):
        return _read(path, data)


def _read(path: Path, data: bytes):
    document, binary = _document(path, data)
    _refuse_compressed(document)
    buffers = _Buffers(path, document, binary)
    parts = {key: [] for key in ("positions", "faces", "normals", "uvs", "tangents", "colors")}
    labels, names, material_triangles, face_materials = [], {}, {}, []
    offset = 0
    meshes = document.get("meshes")
    uneven = []  # names of the mesh nodes whose transform is not a turn, mirror and even scale
    for node_index, matrix, mesh_index, number, primitive in triangle_primitives(document):
        node = document["nodes"][node_index]
        triangles = [p for p in meshes[mesh_index]["primitives"] if isinstance(p, dict) and p.get("mode", 4) == 4]
        node_name = node.get("name") if isinstance(node.get("name"), str) and node.get("name") else f"node{node_index}"
        label = node_name if len(triangles) == 1 else f"{node_name}/{_material_name(document, primitive, number)}"
        attributes = primitive.get("attributes")
        p, f = triangles_of(document, buffers, primitive)
        linear = matrix[:3, :3]
        determinant = np.linalg.det(linear)
        if not _even(linear) and node_name not in uneven:
            uneven.append(node_name)
        parts["positions"].append(p @ linear.T + matrix[:3, 3])
        parts["faces"].append((f[:, ::-1] if determinant < 0 else f) + offset)
        offset += len(p)
        labels.append(np.full(len(f), names.setdefault(label, len(names)), dtype=np.int64))
        if isinstance(primitive.get("material"), int):
            material_triangles[primitive["material"]] = material_triangles.get(primitive["material"], 0) + len(f)
        face_materials.append(np.full(len(f), primitive["material"] if isinstance(primitive.get("material"), int) else -1, dtype=np.int64))

        def optional(name, types):
            return None if name not in attributes else rows_of(_accessor(document, buffers, attributes[name], name, types), name, len(p))

        n = optional("NORMAL", ("VEC3",))
        # the cofactor matrix is the inverse transpose times the determinant, and exists for singular
        # matrices too (an all-zero matrix hides a node: its normals become zero, degenerate geometry)
        # unit again after the transform, as a renderer normalizes them (zero normals stay zero)
        parts["normals"].append(None if n is None else unit_rows(n @ _normal_matrix(linear, determinant).T)[0])
        uv = optional("TEXCOORD_0", ("VEC2",))
        parts["uvs"].append(None if uv is None else np.column_stack([uv[:, 0], 1.0 - uv[:, 1]]))
        t = optional("TANGENT", ("VEC4",))
        if t is not None:
            t[:, :3] = unit_rows(t[:, :3] @ linear.T)[0]
            if determinant < 0:
                t[:, 3] = -t[:, 3]  # a mirror flips handedness: B = w cross(N, T) must follow the mirror
        parts["tangents"].append(t)
        c = optional("COLOR_0", ("VEC3", "VEC4"))
        if c is not None and c.shape[1] == 3:
            c = np.column_stack([c, np.ones(len(c))])
        parts["colors"].append(c)
    if not parts["positions"]:
        if meshes and not any(True for _ in _world_matrices(document)):  # meshes that no node of the scene shows
            raise FileFormatError(f"no node of the scene places any of its {len(meshes) if isinstance(meshes, list) else 0} meshes (nothing to load)")
        modes = _other_modes(meshes)
        raise FileFormatError("the file has no triangle primitives" + (f" (its primitives have mode {', '.join(map(str, modes))}: points, lines, strips or fans, which tangentkit does not read)" if modes else ""))

    sizes = [len(p) for p in parts["positions"]]
    without = {key: sum(len(f) for f, item in zip(parts["faces"], parts[key]) if item is None) for key in ("normals", "uvs", "tangents")}

    def joined(key, fill=None):
        """The primitives' rows of ``key`` joined; a primitive without them gets ``fill`` (rows of it), or
        the whole attribute is None (no primitive has it, or no fill)."""
        items = parts[key]
        if all(item is None for item in items) or (fill is None and any(item is None for item in items)):
            return None
        width = next(item.shape[1] for item in items if item is not None)
        return np.concatenate([np.broadcast_to(np.asarray(fill, float), (n, width)) if item is None else item for item, n in zip(items, sizes)])

    positions, faces = np.concatenate(parts["positions"]), np.concatenate(parts["faces"])
    normals = joined("normals", np.nan)  # NaN: filled below with the smooth normals of those positions
    if normals is not None and np.isnan(normals[:, 0]).any():
        from ..mesh import Mesh

        missing = np.isnan(normals[:, 0])
        normals[missing] = Mesh(positions, faces).vertex_normals()[missing]
    uvs = joined("uvs", 0.0)  # as Blender's importer: (0, 0), so those triangles cover no texel of a map
    tangents = joined("tangents")  # partial: none read, every corner gets MikkTSpace's (what engines compute)
    _warn_partial(without, len(faces), normals is not None, uvs is not None, any(t is not None for t in parts["tangents"]))
    if uneven and tangents is None:  # with the file's TANGENT, bake, check and render use the frames an engine reads
        import warnings

        warnings.warn(
            f"{path.name}: node {uneven[0]!r}" + (f" and {len(uneven) - 1} more" if len(uneven) > 1 else "") + " scales its mesh unevenly (or shears it) "
            "and the file has no TANGENT: tangentkit computes tangent frames on the mesh as the scene places it, an engine that "
            "computes its own in the mesh's own space (turning them with the node), and under an uneven scale the two differ: a map "
            "baked here decodes right where the renderer reads TANGENT (bake --glb writes the bake's frames), else apply the scale "
            "before exporting (Blender: Object > Apply > Scale) or export with tangents",
            UserWarning,
            stacklevel=4,
        )
    skipped = _other_modes(meshes)
    if skipped:
        import warnings

        from .._errors import DegenerateGeometryWarning

        warnings.warn(
            f"primitives of mode {', '.join(map(str, skipped))} (points, lines, strips or fans) are not read; only the triangle primitives are",
            DegenerateGeometryWarning,
            stacklevel=4,
        )
    geometry = (positions, faces, normals, uvs, tangents)
    extras = {"parts": np.concatenate(labels), "part_names": tuple(names)}
    colors = joined("colors", 1.0)  # glTF: a primitive without COLOR_0 is white (its colour multiplies by 1)
    if colors is not None:
        if colors.min() < 0.0 or colors.max() > 1.0:
            raise FileFormatError(f"COLOR_0 must lie in [0, 1], got values from {colors.min():g} to {colors.max():g}")
        extras.update(colors=colors, color_space="linear")
    texture = _base_color(path, document, buffers, material_triangles)
    if texture is not None:
        extras["texture"] = texture
        extras.update(_face_textures(path, document, buffers, material_triangles, np.concatenate(face_materials)))
    return (*geometry, extras)


def _face_textures(path: Path, document, buffers, material_triangles, face_materials) -> dict:
    """``textures`` and ``face_textures`` when the faces' materials have different base-colour textures
    (each face then reads its own material's), else nothing."""
    sources, infos = {}, {}  # material -> its baseColorTexture's texture index; texture index -> the reference
    for index in material_triangles:
        info = _base_color_info(document, index)
        if info is not None:
            sources[index] = info.get("index")
            infos.setdefault(info.get("index"), info)
    distinct = list(infos)
    if len(distinct) < 2:
        return {}
    textures = tuple(_texture_of(path, document, buffers, infos[source]) for source in distinct)
    lookup = np.full(max(material_triangles) + 2, -1, dtype=np.int64)  # material + 1 -> texture (-1: none)
    for material, source in sources.items():
        lookup[material + 1] = distinct.index(source)
    return {"textures": textures, "face_textures": lookup[face_materials + 1]}


def _base_color_info(document, index):
    """Material ``index``'s ``baseColorTexture`` (read through TEXCOORD_0), or None."""
    material = _item(document.get("materials"), index, "material")
    pbr = material.get("pbrMetallicRoughness")
    info = pbr.get("baseColorTexture") if isinstance(pbr, dict) else None
    return info if isinstance(info, dict) and info.get("texCoord", 0) == 0 else None


def triangles_of(document, buffers, primitive) -> tuple[np.ndarray, np.ndarray]:
    """A triangle primitive's POSITION (n, 3) float64 and faces (m, 3) int64, its indices checked (or 0, 1, 2, ...
    without any)."""
    attributes = primitive.get("attributes")
    if not isinstance(attributes, dict) or "POSITION" not in attributes:
        raise FileFormatError("a triangle primitive has no POSITION attribute")
    p = _accessor(document, buffers, attributes["POSITION"], "POSITION", ("VEC3",))
    if "indices" in primitive:
        f = _accessor(document, buffers, primitive["indices"], "indices", ("SCALAR",), integer=True)
        if len(f) % 3:
            raise FileFormatError(f"a triangle primitive has {len(f)} indices, not a multiple of 3")
        f = f.reshape(-1, 3)
        if f.size and f.max() >= len(p):
            raise FileFormatError(f"a primitive's indices refer to vertex {int(f.max())} but it has {len(p)}")
    else:
        if len(p) % 3:
            raise FileFormatError(f"a non-indexed triangle primitive has {len(p)} vertices, not a multiple of 3")
        f = np.arange(len(p)).reshape(-1, 3)
    return p, f


def rows_of(values: np.ndarray, name: str, n: int) -> np.ndarray:
    """``values``, an attribute of a primitive with ``n`` positions, refused unless it has one row per position."""
    if len(values) != n:
        raise FileFormatError(f"{name} has {len(values)} rows but POSITION has {n}")
    return values


def _even(linear: np.ndarray) -> bool:
    """Whether a node's 3x3 part is a turn, a mirror and one scale for every axis (the columns orthogonal and
    of one length, to 1e-5), under which tangent frames turn with the mesh; an all-zero one (a hidden node,
    degenerate geometry) counts as even."""
    gram = linear.T @ linear
    scale = np.trace(gram) / 3
    return bool(not scale > 0 or np.abs(gram - scale * np.eye(3)).max() <= 1e-5 * scale)  # all zero: hidden, not scaled


def _warn_partial(without: dict, triangles: int, normals: bool, uvs: bool, tangents: bool) -> None:
    """One warning for the attributes that some triangle primitives have and others not (``without``: the
    triangles of the primitives lacking each)."""
    import warnings

    from .._errors import DegenerateGeometryWarning

    said = []
    if normals and without["normals"]:
        said.append(f"{without['normals']} have no NORMAL (they get the smooth normal of their position)")
    if uvs and without["uvs"]:
        said.append(f"{without['uvs']} have no TEXCOORD_0 (they get UV (0, 0), as in Blender's importer, and cover no texel of a map)")
    if tangents and without["tangents"]:
        said.append(f"{without['tangents']} have no TANGENT (so no tangents are read: every corner gets MikkTSpace's)")
    if said:
        warnings.warn(f"of the file's {triangles} triangles, " + "; ".join(said), DegenerateGeometryWarning, stacklevel=4)


# extensions that store the geometry compressed: a file that requires one has accessors without data
_COMPRESSIONS = {"KHR_draco_mesh_compression": "Draco", "EXT_meshopt_compression": "meshoptimizer", "KHR_meshopt_compression": "meshoptimizer"}


def _refuse_compressed(document) -> None:
    """A file whose ``extensionsRequired`` names a geometry compression is refused by the extension's name
    (its accessors hold no data of their own: reading them would fail on the first one, unexplained)."""
    required = document.get("extensionsRequired")
    names = [name for name in required if name in _COMPRESSIONS] if isinstance(required, list) else []
    if names:
        raise FileFormatError(
            f"its geometry is compressed ({_COMPRESSIONS[names[0]]}, the required glTF extension {names[0]}), which tangentkit "
            "does not read; export it without compression (Blender: glTF export, Data > Compression off)"
        )


def _other_modes(meshes) -> list:
    """The primitive modes other than triangles (4) that the file's meshes use, for the message of a file without triangles."""
    primitives = [p for m in (meshes if isinstance(meshes, list) else []) if isinstance(m, dict)
                  for p in (m.get("primitives") if isinstance(m.get("primitives"), list) else []) if isinstance(p, dict)]
    return sorted({p.get("mode", 4) for p in primitives if isinstance(p.get("mode", 4), int)} - {4})


def _material_name(document, primitive, number) -> str:
    """A primitive's part suffix: its material's name, else ``material<i>``, else ``primitive<i>``."""
    index = primitive.get("material")
    materials = document.get("materials")
    if isinstance(index, int) and isinstance(materials, list) and 0 <= index < len(materials) and isinstance(materials[index], dict):
        name = materials[index].get("name")
        return name if isinstance(name, str) and name else f"material{index}"
    return f"primitive{number}"


def _base_color(path: Path, document, buffers, material_triangles):
    """The Texture of the most used material's ``baseColorTexture`` (see the module notes), or None."""
    candidates = []
    for index, count in material_triangles.items():
        info = _base_color_info(document, index)
        if info is not None:
            candidates.append((count, -index, info))
    if not candidates:
        return None
    return _texture_of(path, document, buffers, max(candidates, key=lambda c: c[:2])[2])


def _texture_of(path: Path, document, buffers, info):
    """The Texture that a material's texture reference ``info`` (``{"index": ...}``) names."""
    from ..mesh import Texture
    from ._files import inside_folder

    texture = _item(document.get("textures"), info.get("index"), "texture")
    image = _item(document.get("images"), texture.get("source"), "image")
    mime = image.get("mimeType", "")
    if "bufferView" in image:
        _, raw, start, length = _buffer_view(document, buffers, image["bufferView"])
        return Texture(str(path), color_space="sRGB", data=bytes(raw[start : start + length]), mime_type=mime)
    uri = image.get("uri")
    if not isinstance(uri, str):
        raise FileFormatError(f"image {texture.get('source')} has neither a bufferView nor a uri")
    if uri.startswith("data:"):
        data, mime = data_uri(uri, f"image {texture.get('source')}")
        return Texture(str(path), color_space="sRGB", data=data, mime_type=mime)
    target = inside_folder(path, urllib.parse.unquote(uri))
    if target is None:  # the mesh loads; a color map that needs the texture says why it has none
        return Texture(uri, color_space="sRGB", refused=f"{path}: image uri {uri!r:.80} points outside the asset's folder {path.parent.resolve()}; refused")
    return Texture(str(target), color_space="sRGB")


def data_uri(uri: str, what: str) -> tuple[bytes, str]:
    """(bytes, media type) of a base64 ``data:`` URI, or FileFormatError naming ``what`` (a buffer, an image)."""
    head, _, payload = uri.partition(",")
    if not head.endswith(";base64"):
        raise FileFormatError(f"{what}: only base64 data URIs are supported")
    try:
        return base64.b64decode(payload, validate=True), head[5:].split(";")[0]
    except (binascii.Error, ValueError):
        raise FileFormatError(f"{what}: data URI is not valid base64") from None


def _normal_matrix(linear: np.ndarray, determinant: float) -> np.ndarray:
    """The inverse transpose of ``linear`` up to a positive factor, defined for singular matrices too.

    The cofactor matrix is the inverse transpose times the determinant; it exists when the determinant
    is 0 (an all-zero matrix hides a node: its normals become zero, which is degenerate geometry, not
    an error). Its sign is fixed so mirrored nodes keep outward normals, and it is scaled to at most 1.
    """
    a = linear
    cofactor = np.array([np.cross(a[1], a[2]), np.cross(a[2], a[0]), np.cross(a[0], a[1])])
    if determinant < 0:
        cofactor = -cofactor
    top = np.abs(cofactor).max()
    return cofactor / top if top > 0 else cofactor


def _buffer_view(document, buffers, view_index):
    """``(view, buffer bytes, byteOffset, byteLength)`` of bufferView ``view_index``, its bytes checked to be
    in its buffer."""
    view = _item(document.get("bufferViews"), view_index, "bufferView")
    raw = buffers(_integer(view.get("buffer"), f"bufferView {view_index} buffer"))
    start = _integer(view.get("byteOffset", 0), f"bufferView {view_index} byteOffset")
    length = _integer(view.get("byteLength"), f"bufferView {view_index} byteLength", 1)
    if start + length > len(raw):
        raise FileFormatError(f"bufferView {view_index} reads bytes {start}..{start + length} of a {len(raw)}-byte buffer")
    return view, raw, start, length


def _raw_accessor(document, buffers, index, name, types=tuple(_WIDTH)):
    """``(spec, values)`` of accessor ``index``: its (count, width) elements as stored (a view of the
    buffer in the accessor's component type), checked to lie inside its buffer view. A sparse accessor, or
    one without a buffer view (zeros), comes dense (a new array) with its spec as the values are: no
    ``sparse``."""
    spec = _item(document.get("accessors"), index, "accessor")
    kind = spec.get("type")
    if kind not in types:
        raise FileFormatError(f"accessor {index} ({name}) has type {kind!r:.20}, expected {' or '.join(types)}")
    component = spec.get("componentType")
    if component not in _COMPONENT:
        raise FileFormatError(f"accessor {index} ({name}) has componentType {component!r:.20}, not supported here")
    if "sparse" in spec or "bufferView" not in spec:
        return _dense(document, buffers, index, name, spec)
    width, dtype = _WIDTH[kind], np.dtype(_COMPONENT[component])
    count = _integer(spec.get("count"), f"accessor {index} count", 0)
    view_index = spec["bufferView"]
    view, raw, view_start, view_length = _buffer_view(document, buffers, view_index)
    element = width * dtype.itemsize
    stride = view.get("byteStride", element)
    if _integer(stride, f"bufferView {view_index} byteStride", 0) < element or stride > 252 or stride % dtype.itemsize:
        raise FileFormatError(f"bufferView {view_index} byteStride {stride} is invalid for {kind} of {dtype.name} (needs {element}..252)")
    start = _integer(spec.get("byteOffset", 0), f"accessor {index} byteOffset")
    if count and start + stride * (count - 1) + element > view_length:
        raise FileFormatError(
            f"accessor {index} ({name}) asks for {count} elements, more than its bufferView's {view_length} bytes hold (truncated file?)"
        )
    if (view_start + start) % dtype.itemsize:
        raise FileFormatError(f"accessor {index} ({name}) is not aligned to its component size")
    return spec, np.ndarray((count, width), dtype=dtype, buffer=raw, offset=view_start + start, strides=(stride, dtype.itemsize))


def _dense(document, buffers, index, name, spec):
    """_raw_accessor of a sparse accessor or one without a buffer view: its rows (zeros without one) with
    the sparse substitutions applied (Blender writes shape keys sparse, Khronos's SimpleSparseAccessor its
    positions)."""
    sparse = spec.get("sparse")
    plain = {key: value for key, value in spec.items() if key != "sparse"}
    kind, component = plain["type"], plain["componentType"]
    count = _integer(plain.get("count"), f"accessor {index} count", 0)
    if "bufferView" in plain:
        rows = _raw_accessor({**document, "accessors": [plain]}, buffers, 0, name)[1].copy()
    else:
        rows = np.zeros((count, _WIDTH[kind]), dtype=np.dtype(_COMPONENT[component]))
    if sparse is not None:
        if not isinstance(sparse, dict) or not isinstance(sparse.get("indices"), dict) or not isinstance(sparse.get("values"), dict):
            raise FileFormatError(f"accessor {index} ({name}): its sparse part needs indices and values")
        changed = _integer(sparse.get("count"), f"accessor {index} sparse count", 1)
        lookup = {"accessors": [
            {"bufferView": sparse["indices"].get("bufferView"), "byteOffset": sparse["indices"].get("byteOffset", 0),
             "componentType": sparse["indices"].get("componentType"), "count": changed, "type": "SCALAR"},
            {"bufferView": sparse["values"].get("bufferView"), "byteOffset": sparse["values"].get("byteOffset", 0),
             "componentType": component, "count": changed, "type": kind},
        ], "bufferViews": document.get("bufferViews")}
        for part in (0, 1):
            if lookup["accessors"][part].get("bufferView") is None:
                raise FileFormatError(f"accessor {index} ({name}): its sparse {('indices', 'values')[part]} need a bufferView")
        at = _accessor(lookup, buffers, 0, f"{name} sparse indices", ("SCALAR",), integer=True)
        if at.size and (at.min() < 0 or at.max() >= count):
            raise FileFormatError(f"accessor {index} ({name}): a sparse index lies outside its {count} rows")
        rows[at] = _raw_accessor(lookup, buffers, 1, f"{name} sparse values")[1]
    return plain, rows


def _accessor(document, buffers, index, name, types, *, integer=False):
    spec, values = _raw_accessor(document, buffers, index, name, types)
    if integer and spec["componentType"] in (5126, 5120, 5122):
        raise FileFormatError(f"accessor {index} ({name}) has componentType {spec['componentType']!r:.20}, not supported here")
    if integer:
        return values.reshape(-1).astype(np.int64)
    dtype = values.dtype
    values = values.astype(np.float64)
    if spec.get("normalized") and dtype.kind in "iu":
        values = np.maximum(values / np.iinfo(dtype).max, -1.0)
    return values


def _local(node, index) -> np.ndarray:
    try:
        if "matrix" in node:
            matrix = np.array(node["matrix"], dtype=np.float64)
            if matrix.shape != (16,):
                raise ValueError
            matrix = matrix.reshape(4, 4).T
            if not np.isfinite(matrix).all():
                raise FileFormatError(f"node {index} has a matrix with NaN or Inf")
            return matrix
        t = np.array(node.get("translation", (0, 0, 0)), dtype=np.float64).reshape(3)
        x, y, z, w = np.array(node.get("rotation", (0, 0, 0, 1)), dtype=np.float64).reshape(4)
        s = np.array(node.get("scale", (1, 1, 1)), dtype=np.float64).reshape(3)
    except (ValueError, TypeError):
        raise FileFormatError(f"node {index} has a matrix, translation, rotation or scale of the wrong shape") from None
    r = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
    matrix = np.eye(4)
    matrix[:3, :3] = r * s
    matrix[:3, 3] = t
    if not np.isfinite(matrix).all():
        raise FileFormatError(f"node {index} has a transform with NaN or Inf")
    return matrix


def triangle_primitives(document):
    """(node index, world matrix, mesh index, primitive number, primitive) of every triangle primitive that a
    node of the default scene shows, in the order the reader joins them into one mesh (a mesh that two nodes
    show comes twice)."""
    meshes = document.get("meshes")
    for node_index, matrix in _world_matrices(document):
        mesh_index = document["nodes"][node_index]["mesh"]
        primitives = _item(meshes, mesh_index, "mesh").get("primitives")
        if not isinstance(primitives, list):
            raise FileFormatError(f"mesh {mesh_index} has no primitives list")
        for number, primitive in enumerate(primitives):
            if isinstance(primitive, dict) and primitive.get("mode", 4) == 4:
                yield node_index, matrix, mesh_index, number, primitive


def _world_matrices(document) -> list:
    """(node index, 4x4 world matrix) for every node with a mesh in the default scene, in order.

    A node reached a second time (a cycle, or a child of two parents) is an error: glTF's node
    hierarchy is a set of disjoint trees.
    """
    nodes = document.get("nodes", [])
    if not isinstance(nodes, list):
        raise FileFormatError("glTF 'nodes' is not a list")
    scenes = document.get("scenes")
    if scenes:
        scene = _item(scenes, document.get("scene", 0), "scene")
        roots = scene.get("nodes", [])
    else:
        children = {c for node in nodes if isinstance(node, dict) for c in node.get("children", []) if isinstance(c, int)}
        roots = [i for i in range(len(nodes)) if i not in children]
    if not isinstance(roots, list):
        raise FileFormatError("a scene's 'nodes' is not a list")
    found, visited = [], set()
    stack = [(i, np.eye(4)) for i in reversed(roots)]
    while stack:
        index, parent = stack.pop()
        node = _item(nodes, index, "node")
        if index in visited:
            raise FileFormatError(f"node {index} is reached twice in the scene (a cycle or a shared child)")
        visited.add(index)
        world = parent @ _local(node, index)
        if "mesh" in node:
            found.append((index, world))
        children = node.get("children", [])
        if not isinstance(children, list):
            raise FileFormatError(f"node {index} children is not a list")
        stack.extend((c, world) for c in reversed(children))
    return found


# writing -----------------------------------------------------------------------------------------------

_FLOAT32_MAX = float(np.finfo(np.float32).max)


def float32(name: str, values: np.ndarray) -> np.ndarray:
    """``values`` as little-endian float32, refused when a value lies beyond float32's range."""
    top = float(np.abs(values).max()) if values.size else 0.0
    if top > _FLOAT32_MAX:
        row = int(np.argmax(np.abs(values).max(axis=1) > _FLOAT32_MAX))
        raise FileFormatError(f"{name} reach {top:.3g} at row {row}, beyond float32's range (3.4e38) that the format stores")
    return values.astype("<f4")


def unit_rows(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows scaled to unit length (computed after dividing by the largest component, so 1e-200 and 1e200
    long rows are fine); the mask of rows of zero length, which stay zero."""
    top = np.abs(values).max(axis=1, keepdims=True)
    zero = top[:, 0] == 0
    scaled = values / np.where(zero[:, None], 1.0, top)
    length = np.linalg.norm(scaled, axis=1, keepdims=True)
    return scaled / np.where(zero[:, None], 1.0, length), zero


def write(mesh, path: Path, *, binary: bool, normals=None, textures=()) -> None:
    """Write ``mesh`` (normals: the unit normals to store, or None); textures: [(key, PNG bytes)]."""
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
            spec["min"] = values.min(axis=0).astype(np.float64).tolist()
            spec["max"] = values.max(axis=0).astype(np.float64).tolist()
        accessors.append(spec)
        return len(accessors) - 1

    if mesh.n_vertices > 2**32 - 1:
        raise FileFormatError(f"glTF indices are uint32; the mesh has {mesh.n_vertices} vertices")
    xyz = None if mesh.tangents is None else unit_rows(mesh.tangents[:, :3])[0]
    colors = None
    if mesh.colors is not None:  # glTF's COLOR_0 is linear: sRGB colours are decoded (IEC 61966-2-1)
        colors = mesh.colors.copy()
        if mesh.color_space == "sRGB":
            colors[:, :3] = _srgb.decode(colors[:, :3])

    def primitive_of(used, faces) -> dict:
        """A primitive of the vertices ``used`` (None: all of them) and ``faces`` (indices into them)."""
        def rows(values):
            return values if used is None else values[used]

        attributes = {"POSITION": add_accessor(float32("positions", rows(mesh.positions)), "VEC3", 5126, 34962, bounds=True)}
        if normals is not None:
            attributes["NORMAL"] = add_accessor(rows(normals).astype("<f4"), "VEC3", 5126, 34962)
        if mesh.uvs is not None:
            uv = rows(mesh.uvs)
            attributes["TEXCOORD_0"] = add_accessor(float32("uvs", np.column_stack([uv[:, 0], 1.0 - uv[:, 1]])), "VEC2", 5126, 34962)
        if xyz is not None:
            attributes["TANGENT"] = add_accessor(np.column_stack([rows(xyz), rows(mesh.tangents[:, 3])]).astype("<f4"), "VEC4", 5126, 34962)
        if colors is not None:
            attributes["COLOR_0"] = add_accessor(rows(colors).astype("<f4"), "VEC4", 5126, 34962)
        indices = add_accessor(faces.reshape(-1, 1).astype("<u4"), "SCALAR", 5125, 34963)
        return {"attributes": attributes, "indices": indices, "mode": 4}

    # one node per part (named after it, with its own vertices, so the file reads back with its parts), or
    # one node for a mesh without parts
    named = []
    if mesh.parts is None:
        named.append((mesh.name or "mesh", primitive_of(None, mesh.faces)))
    else:
        for index, name in enumerate(mesh.part_names):
            faces = mesh.faces[mesh.parts == index]
            if len(faces):
                used = np.unique(faces)
                named.append((name, primitive_of(used, np.searchsorted(used, faces))))
    primitives = [primitive for _, primitive in named]
    document: dict = {
        "asset": {"version": "2.0", "generator": "tangentkit"},
        "scene": 0,
        "scenes": [{"nodes": list(range(len(named)))}],
        "nodes": [{"mesh": i, "name": name} for i, (name, _) in enumerate(named)],
        "meshes": [{"primitives": [primitive], "name": name} for name, primitive in named],
    }
    textures = list(textures)
    if textures:
        image_views = [add_view(png) for _, png in textures]
        document["images"] = [{"bufferView": view, "mimeType": "image/png"} for view in image_views]
        document["samplers"] = [dict(SAMPLER)]
        document["textures"] = [{"source": i, "sampler": 0} for i in range(len(textures))]
        material = baked_material()
        put_textures(material, {key: i for i, (key, _) in enumerate(textures)})
        document["materials"] = [material]
        for primitive in primitives:
            primitive["material"] = 0
    document["bufferViews"] = views
    document["accessors"] = accessors
    write_container(path, document, b"".join(chunks), binary=binary)


SAMPLER = {"magFilter": 9729, "minFilter": 9987, "wrapS": 10497, "wrapT": 10497}  # the baked maps': linear, mipmapped, repeating


def baked_material() -> dict:
    """The material tangentkit gives what it writes without one: not metallic, half rough."""
    return {"name": "baked", "pbrMetallicRoughness": {"metallicFactor": 0.0, "roughnessFactor": 0.5}}


def put_textures(material: dict, textures: dict) -> None:
    """Texture indices by material key into ``material``, on TEXCOORD_0: ``normalTexture`` and
    ``occlusionTexture`` (read from R) at its top, ``baseColorTexture`` in its pbrMetallicRoughness."""
    for key, index in textures.items():
        place = material.setdefault("pbrMetallicRoughness", {}) if key == "baseColorTexture" else material
        place[key] = {"index": index, "texCoord": 0}


def write_container(path: Path, document: dict, payload: bytes, *, binary: bool) -> None:
    """Write ``document`` with ``payload`` as its one buffer: a GLB's BIN chunk, or a .gltf's base64 data URI."""
    payload += b"\0" * ((-len(payload)) % 4)
    document["buffers"] = [{"byteLength": len(payload)}]
    if not binary:
        document["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(payload).decode()
        path.write_text(json.dumps(document, allow_nan=False))
        return
    text = json.dumps(document, separators=(",", ":"), allow_nan=False).encode()
    text += b" " * ((-len(text)) % 4)
    total = 12 + 8 + len(text) + 8 + len(payload)
    with open(path, "wb") as file:
        file.write(struct.pack("<4sII", b"glTF", 2, total))
        file.write(struct.pack("<II", len(text), _JSON))
        file.write(text)
        file.write(struct.pack("<II", len(payload), _BIN))
        file.write(payload)
