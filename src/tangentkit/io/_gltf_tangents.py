"""A glTF or GLB given TANGENT frames in place: everything else in the file stays as it was.

``tangentkit tangents`` on a glTF input writes this way (:func:`add_tangents`), and so does ``tangentkit bake
--glb`` onto a glTF low, with the frames the map was baked with (``baked``) and the maps in the materials
(``textures``). Each mesh's triangle
primitives get per-vertex tangents in the mesh's own space (what an engine computes when the file has
none), for the UV set their material's ``normalTexture`` reads (``TEXCOORD_0`` without one). A vertex whose
corners get different frames (a UV seam, a mirrored island) is split; every attribute of the primitive
(joints, weights, colours, other UV sets, morph targets) goes with its vertex, and vertices are never
merged. A primitive without ``NORMAL`` gets the smooth normals tangentkit computes everywhere (over
vertices that share a position) and keeps them. Nodes, transforms, materials, textures, skins,
animations, cameras, extras and extensions are copied as they are; the old vertex data of the changed
primitives is dropped (unless the file uses an extension this module does not know, which might refer to
it: then it stays, unused). The output is one self-contained file: every buffer, and every image that was
a file beside the asset, goes into its one buffer.

Primitives that cannot take tangents are left as they were and counted: points, lines, strips and fans,
and triangles without the UV set.
"""

from __future__ import annotations

import copy
import urllib.parse
from pathlib import Path

import numpy as np

from .._errors import FileFormatError, MeshError
from ._gltf import (SAMPLER, _COMPONENT, _WIDTH, _Buffers, _accessor, _buffer_view, _document, _integer, _item, _raw_accessor, _refuse_compressed,
                    baked_material, data_uri, float32, put_textures, rows_of, triangles_of, unit_rows, write_container)

# extensions known not to refer to accessors or buffer views (or whose references are followed here): with
# only these, accessors and views nothing uses any more are dropped
_KNOWN_EXTENSIONS = ("KHR_materials_", "KHR_texture_transform", "KHR_lights_punctual", "KHR_mesh_quantization", "KHR_texture_basisu",
                     "EXT_texture_webp", "EXT_texture_avif", "KHR_xmp_json_ld", "KHR_animation_pointer", "EXT_mesh_gpu_instancing")
_MIME = {".png": "image/png", ".jpg": "image/jpeg", ".jpeg": "image/jpeg", ".webp": "image/webp", ".ktx2": "image/ktx2", ".avif": "image/avif"}
_TYPES = {1: "SCALAR", 2: "VEC2", 3: "VEC3", 4: "VEC4"}


def add_tangents(source: Path, target: Path, *, method: str = "mikktspace", binary: bool, progress: bool = False, baked=None,
                 textures=()) -> dict:
    """Write ``source`` (glTF or GLB) to ``target`` with TANGENT on every triangle primitive that has the UV
    set its normal texture uses. Returns counts for the summary: ``primitives`` (given tangents),
    ``meshes``, ``vertices_in``, ``vertices`` (after the splits), ``triangles``, ``normals`` (primitives that
    got computed normals), ``without_uvs``, ``other_modes`` and, with ``baked``, ``unplaced`` (primitives left as
    they were: no UV set, not triangles, no node of the scene showing them).
    ``progress``: a bar over the primitives on stderr.

    ``baked``: ``(mesh, tangents)``, the mesh as :func:`tangentkit.load` read ``source`` and the per-corner
    frames a map was baked with (``BakedMaps.tangents``). Those frames are written instead of computed, so
    that a renderer reading TANGENT decodes the map exactly as it was encoded. Each primitive gets the
    frames of its first instance in the loaded mesh, turned back into its mesh's own space; its UV set is
    TEXCOORD_0, the one the bake read; a primitive without NORMAL gets the normals the bake used.
    ``textures``: ``[(key, PNG bytes)]`` with key ``normalTexture``, ``occlusionTexture`` or
    ``baseColorTexture``, put into the material of every primitive given tangents (a new one where it has
    none), on TEXCOORD_0."""
    from .. import _progress
    from . import reading
    from ._files import read_bytes

    with reading(source, source.suffix.lower()):
        document, glb_binary = _document(source, read_bytes(source))
        _refuse_compressed(document)
        rewrite = _Rewrite(document, _Buffers(source, document, glb_binary), method, baked)
        meshes = document.get("meshes") or []
        if not isinstance(meshes, list) or not all(isinstance(m, dict) and isinstance(m.get("primitives"), list) for m in meshes):
            raise FileFormatError("glTF 'meshes' must be a list of meshes, each with a list of primitives")
        with _progress.progress(sum(len(m["primitives"]) for m in meshes), "tangents", enabled=progress, unit="primitive") as bar:
            for mesh_index, mesh in enumerate(meshes):
                changed = False
                for number, primitive in enumerate(mesh["primitives"]):
                    changed = rewrite.primitive(mesh_index, number, primitive) or changed
                    bar.update(1)
                rewrite.counts["meshes"] += changed
        if rewrite.counts["primitives"] == 0:
            raise MeshError(
                f"no triangle primitive has UVs (TEXCOORD_0, or the set its normal texture reads): tangents need them; "
                f"make them with `tangentkit unwrap {source} -o WITH_UVS.glb`"
            )
        rewrite.add_textures(textures)
        payload = _assemble(source, document, rewrite.buffers, rewrite.out, rewrite.new_arrays, rewrite.new_images)
    write_container(target, rewrite.out, payload, binary=binary)
    return rewrite.counts


class _Rewrite:
    """The output document (a copy of the input's) and the accessors its changed primitives get."""

    def __init__(self, document: dict, buffers, method: str, baked=None) -> None:
        self.document, self.buffers, self.method = document, buffers, method
        self.out = copy.deepcopy(document)
        self.new_arrays: list = []  # (accessor spec, rows as stored): numbered after the kept accessors
        self.new_images: list = []  # PNG bytes of the images added (bufferView -1, -2, ... until assembled)
        self.touched: set = set()  # the primitives given tangents, (mesh index, number)
        self.baked = None if baked is None else (baked[0], np.asarray(baked[1], dtype=np.float64), _instances(document, baked[0]))
        self.materials = document.get("materials") if isinstance(document.get("materials"), list) else []
        self.counts = dict(primitives=0, meshes=0, vertices_in=0, vertices=0, triangles=0, normals=0, without_uvs=0, other_modes=0, unplaced=0)

    def new_accessor(self, like: dict | None, values: np.ndarray, *, bounds: bool, indices: bool = False) -> int:
        """A new accessor of ``values`` (count, width), with the component type and normalization of ``like``
        (an input accessor) or of its dtype; its (negative, provisional) number."""
        spec = {} if like is None else {key: like[key] for key in ("componentType", "normalized", "name") if key in like}
        if like is None:
            spec["componentType"] = {"f": 5126, "u": {2: 5123, 4: 5125}.get(values.dtype.itemsize)}[values.dtype.kind]
        spec.update(count=int(values.shape[0]), type=_TYPES[values.shape[1]])
        if bounds and len(values):
            spec["min"], spec["max"] = values.min(axis=0).tolist(), values.max(axis=0).tolist()
        if indices:
            spec["indices"] = True  # its view's target, and no stride (dropped when written)
        self.new_arrays.append((spec, np.ascontiguousarray(values)))
        return -len(self.new_arrays)

    def primitive(self, mesh_index: int, number: int, primitive) -> bool:
        """Give one primitive its tangents (in ``out``); False when it is left as it was."""
        from ..mesh import Mesh
        from ..tangents import split_by_frames

        document, buffers, counts = self.document, self.buffers, self.counts
        if not isinstance(primitive, dict) or primitive.get("mode", 4) != 4:
            counts["other_modes"] += 1
            return False
        attributes = primitive.get("attributes")
        if not isinstance(attributes, dict) or "POSITION" not in attributes:
            raise FileFormatError("a triangle primitive has no POSITION attribute")
        uv_name = "TEXCOORD_0" if self.baked else f"TEXCOORD_{_uv_set(self.materials, primitive)}"
        if uv_name not in attributes:
            counts["without_uvs"] += 1
            return False
        instance = None if self.baked is None else self.baked[2].get((mesh_index, number))
        if self.baked is not None and instance is None:
            counts["unplaced"] += 1  # no node of the scene shows it: the bake has no frames for it
            return False
        positions, faces = triangles_of(document, buffers, primitive)
        n = len(positions)
        uv = rows_of(_accessor(document, buffers, attributes[uv_name], uv_name, ("VEC2",)), uv_name, n)
        normals = rows_of(_accessor(document, buffers, attributes["NORMAL"], "NORMAL", ("VEC3",)), "NORMAL", n) if "NORMAL" in attributes else None
        mesh = Mesh(positions, faces, normals=None if normals is None else unit_rows(normals)[0], uvs=np.column_stack([uv[:, 0], 1.0 - uv[:, 1]]))
        frames = None
        if instance is not None:  # the bake's frames (and normals), back in the mesh's own space
            frames, used_normals = self._baked_frames(instance, n, len(faces))
            if normals is None:
                mesh = Mesh(positions, faces, normals=used_normals, uvs=mesh.uvs)
        if mesh.normals is None:
            mesh = mesh.with_normals()
        counts["normals"] += normals is None and instance is None  # a bake's normals are not computed here
        where, new_faces, tangents = split_by_frames(mesh, method=self.method, keep_vertices=True, frames=frames)

        def gathered(index, name):  # an attribute's rows, as stored, for the output's vertices
            spec, raw = _raw_accessor(document, buffers, index, name)
            return self.new_accessor(spec, rows_of(raw, name, n)[where], bounds="min" in spec or name == "POSITION")

        rewritten = {name: gathered(index, name) for name, index in attributes.items() if name != "TANGENT"}  # TANGENT: replaced
        if normals is None:
            rewritten["NORMAL"] = self.new_accessor(None, mesh.normals[where].astype("<f4"), bounds=False)
        xyz = unit_rows(tangents[:, :3])[0]
        rewritten["TANGENT"] = self.new_accessor(None, float32("tangents", np.column_stack([xyz, tangents[:, 3]])), bounds=False)
        target = self.out["meshes"][mesh_index]["primitives"][number]
        target["attributes"] = rewritten
        if isinstance(primitive.get("targets"), list):  # morph targets: their rows go with their vertices
            target["targets"] = [{name: gathered(index, name) for name, index in morph.items()} for morph in primitive["targets"]]
        kind = "<u2" if len(where) < 65535 else "<u4"
        target["indices"] = self.new_accessor(None, new_faces.reshape(-1, 1).astype(kind), bounds=False, indices=True)
        self.touched.add((mesh_index, number))
        counts["primitives"] += 1
        counts["vertices_in"] += n
        counts["vertices"] += len(where)
        counts["triangles"] += len(faces)
        return True

    def _baked_frames(self, instance, n: int, m: int):
        """The bake's per-corner frames (3m, 4) and vertex normals (n, 3) of one primitive, in its mesh's space."""
        mesh, tangents, _ = self.baked
        vertices, first_face, matrix = instance
        linear = matrix[:3, :3]
        determinant = float(np.linalg.det(linear))
        world = tangents[3 * first_face : 3 * (first_face + m)].reshape(m, 3, 4)
        if determinant < 0:
            world = world[:, ::-1]  # the reader turned a mirrored node's faces around
        # a tangent turns with the mesh (T_world = L t), a normal with the inverse transpose (n ~ L^T N_world);
        # under a mirror the reader flips w (B = w cross(N, T) follows the mirror), so it is flipped back
        inverse = np.linalg.pinv(linear)
        frames = np.empty((3 * m, 4))
        frames[:, :3] = unit_rows(world[..., :3].reshape(-1, 3) @ inverse.T)[0]
        frames[:, 3] = world[..., 3].reshape(-1) * (-1.0 if determinant < 0 else 1.0)
        normals = unit_rows(mesh.normals[vertices : vertices + n] @ linear)[0] if mesh.normals is not None else None
        return frames, normals

    def add_textures(self, textures) -> None:
        """Put each (key, PNG) into the materials of the primitives given tangents, on TEXCOORD_0."""
        textures = list(textures)
        if not textures or not self.touched:
            return
        out = self.out
        images, textures_out = out.setdefault("images", []), out.setdefault("textures", [])
        samplers = out.setdefault("samplers", [])
        samplers.append(dict(SAMPLER))
        indices = {}
        for key, png in textures:
            self.new_images.append(png)
            images.append({"bufferView": -len(self.new_images), "mimeType": "image/png"})
            textures_out.append({"source": len(images) - 1, "sampler": len(samplers) - 1})
            indices[key] = len(textures_out) - 1
        materials = out.setdefault("materials", [])
        created = None
        for mesh_index, number in sorted(self.touched):
            primitive = out["meshes"][mesh_index]["primitives"][number]
            if not (isinstance(primitive.get("material"), int) and 0 <= primitive["material"] < len(materials)):
                if created is None:
                    materials.append(baked_material())
                    created = len(materials) - 1
                primitive["material"] = created
        for index in sorted({out["meshes"][mi]["primitives"][k]["material"] for mi, k in self.touched}):
            put_textures(materials[index], indices)


def _instances(document, mesh) -> dict:
    """Per (mesh index, primitive number), where its first instance lies in ``mesh`` as tangentkit.load read
    the file: (first vertex, first face, world matrix)."""
    from ._gltf import triangle_primitives

    first, vertices, faces = {}, 0, 0
    for _, matrix, mesh_index, number, primitive in triangle_primitives(document):
        count = _item(document.get("accessors"), primitive["attributes"]["POSITION"], "accessor").get("count", 0)
        triangles = (_item(document.get("accessors"), primitive["indices"], "accessor").get("count", 0) if "indices" in primitive else count) // 3
        first.setdefault((mesh_index, number), (vertices, faces, matrix))
        vertices, faces = vertices + count, faces + triangles
    if (vertices, faces) != (mesh.n_vertices, mesh.n_faces):
        raise FileFormatError(f"the mesh read from the file ({mesh.n_vertices} vertices, {mesh.n_faces} faces) is not the file's ({vertices}, {faces})")
    return first


def _uv_set(materials, primitive) -> int:
    """The TEXCOORD set the primitive's normal texture reads: its ``texCoord`` (KHR_texture_transform's
    overrides it), 0 without a material or normal texture."""
    index = primitive.get("material")
    if isinstance(index, int) and 0 <= index < len(materials) and isinstance(materials[index], dict):
        texture = materials[index].get("normalTexture")
        if isinstance(texture, dict):
            transform = (texture.get("extensions") or {}).get("KHR_texture_transform")
            for chosen in (transform.get("texCoord") if isinstance(transform, dict) else None, texture.get("texCoord")):
                if isinstance(chosen, int) and not isinstance(chosen, bool) and chosen >= 0:
                    return chosen
    return 0


def _references(document):
    """Every place that names an accessor, as (container, key) pairs: primitives' attributes, indices and
    morph targets, skins' inverse bind matrices, animation samplers, and EXT_mesh_gpu_instancing."""
    places = []
    for mesh in document.get("meshes") or ():
        for primitive in (mesh.get("primitives") or ()) if isinstance(mesh, dict) else ():
            if not isinstance(primitive, dict):
                continue
            places += [(primitive["attributes"], key) for key in primitive.get("attributes") or {}]
            if "indices" in primitive:
                places.append((primitive, "indices"))
            places += [(morph, key) for morph in primitive.get("targets") or () for key in morph]
    for skin in document.get("skins") or ():
        if isinstance(skin, dict) and "inverseBindMatrices" in skin:
            places.append((skin, "inverseBindMatrices"))
    for animation in document.get("animations") or ():
        for sampler in (animation.get("samplers") or ()) if isinstance(animation, dict) else ():
            places += [(sampler, key) for key in ("input", "output") if isinstance(sampler, dict) and key in sampler]
    for node in document.get("nodes") or ():
        instancing = (node.get("extensions") or {}).get("EXT_mesh_gpu_instancing") if isinstance(node, dict) else None
        if isinstance(instancing, dict) and isinstance(instancing.get("attributes"), dict):
            places += [(instancing["attributes"], key) for key in instancing["attributes"]]
    return places


def _assemble(source: Path, document, buffers, out, new_arrays, new_images=()) -> bytes:
    """Renumber ``out``'s accessors and buffer views (the new accessors after the kept ones), gather every
    byte it uses into one buffer (returned) and embed images that were files beside the asset."""
    used = [name for name in document.get("extensionsUsed") or () if isinstance(name, str)]
    tidy = all(any(name.startswith(known) for known in _KNOWN_EXTENSIONS) for name in used)
    old_accessors = out.get("accessors") or []
    places = _references(out)
    if tidy:  # only the accessors something still names
        kept = sorted({container[key] for container, key in places if isinstance(container[key], int) and container[key] >= 0})
    else:
        kept = list(range(len(old_accessors)))
    number = {old: new for new, old in enumerate(kept)}
    for container, key in places:
        value = container[key]
        container[key] = len(kept) - 1 - value if isinstance(value, int) and value < 0 else number.get(value, value)
    accessors = [old_accessors[i] for i in kept]

    chunks, length = [], 0

    def add(payload: bytes, phase: int = 0) -> int:
        nonlocal length
        pad = (phase - length) % 4
        chunks.append(b"\0" * pad + payload)
        length += pad + len(payload)
        return length - len(payload)

    views = []
    view_number: dict = {}

    def old_view(index: int) -> int:
        if index not in view_number:
            view, raw, start, size = _buffer_view(document, buffers, index)
            copied = {key: value for key, value in view.items() if key not in ("buffer", "byteOffset")}
            copied.update(buffer=0, byteOffset=add(raw[start : start + size], start % 4))  # the same alignment
            view_number[index] = len(views)
            views.append(copied)
        return view_number[index]

    for spec in accessors:
        if "bufferView" in spec:
            spec["bufferView"] = old_view(spec["bufferView"])
        sparse = spec.get("sparse")
        if isinstance(sparse, dict):
            for part in ("indices", "values"):
                if isinstance(sparse.get(part), dict) and "bufferView" in sparse[part]:
                    sparse[part]["bufferView"] = old_view(sparse[part]["bufferView"])
    for spec, values in new_arrays:
        view = {"buffer": 0, "target": 34963 if spec.get("indices") else 34962}
        payload = values.tobytes()
        element = values.shape[1] * values.dtype.itemsize
        if not spec.get("indices") and element % 4:  # a vertex attribute's elements start on 4-byte boundaries
            stride = element + (-element) % 4
            padded = np.zeros((len(values), stride), dtype=np.uint8)
            padded[:, :element] = np.frombuffer(payload, dtype=np.uint8).reshape(-1, element)
            payload, view["byteStride"] = padded.tobytes(), stride
        view.update(byteOffset=add(payload), byteLength=len(payload))
        views.append(view)
        accessors.append(dict({key: value for key, value in spec.items() if key != "indices"}, bufferView=len(views) - 1))
    for index, image in enumerate(out.get("images") or ()):
        if not isinstance(image, dict):
            continue
        if isinstance(image.get("bufferView"), int) and image["bufferView"] < 0:  # added: new_images[-1 - view]
            payload = new_images[-1 - image["bufferView"]]
            views.append({"buffer": 0, "byteOffset": add(payload), "byteLength": len(payload)})
            image["bufferView"] = len(views) - 1
        elif "bufferView" in image:
            image["bufferView"] = old_view(image["bufferView"])
        elif isinstance(image.get("uri"), str):
            embedded = _data_image(image["uri"], index) if image["uri"].startswith("data:") else _embedded(source, image["uri"], index)
            if embedded is not None:
                payload, mime = embedded
                views.append({"buffer": 0, "byteOffset": add(payload), "byteLength": len(payload)})
                del image["uri"]
                image.update(bufferView=len(views) - 1, mimeType=mime)
    out["accessors"] = accessors
    out["bufferViews"] = views
    out.pop("buffers", None)  # write_container writes the one buffer
    return b"".join(chunks)


def _data_image(uri: str, index: int):
    """(bytes, MIME type) of an image given as a data URI: into the buffer like a file's (a GLB keeps no data URIs)."""
    data, mime = data_uri(uri, f"image {index}")
    return data, mime or "image/png"


def _embedded(source: Path, uri: str, index: int):
    """(bytes, MIME type) of an image file beside the asset, or None when its type is unknown (its uri stays)."""
    name = urllib.parse.unquote(urllib.parse.urlsplit(uri).path)
    mime = _MIME.get(Path(name).suffix.lower())
    if mime is None:
        return None
    folder = source.parent.resolve()
    path = (folder / name).resolve()
    if Path(name).is_absolute() or not path.is_relative_to(folder) or not path.is_file():
        raise FileFormatError(f"image {index} uri {uri!r:.80}: no such file beside the asset ({path})")
    return path.read_bytes(), mime

