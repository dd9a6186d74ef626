"""Wavefront OBJ: a compiled two-pass reader, and a writer of exact (round-tripping) decimals.

Reading rules
-------------
- ``v`` (first three numbers; a ``w`` after them is ignored), ``vt`` (u, v; a missing v is 0), ``vn``
  and ``f`` lines are read; ``s``, ``l``, ``p`` and comments are skipped. Several objects become one
  mesh (their indices are global in OBJ). A UTF-8 byte-order mark before the first line (and the first
  line of a ``mtllib`` file) is skipped; a backslash at the end of a line continues it on the next.
- Vertex colours: ``v x y z r g b`` (the common extension, written by Blender, ZBrush, MeshLab) on
  every ``v`` line, read as sRGB in [0, 1]; a file where some ``v`` lines have them and others not
  has no colours.
- Parts: each face belongs to the last ``o`` line's object (the last ``g`` line's group in a file
  without ``o`` lines); an object whose faces use several ``usemtl`` materials is one part per
  material, named ``object/material`` (``material`` for faces before any ``o``/``g`` line). Faces
  before any ``o``/``g`` line are otherwise the part ``""`` (the loader names it after the file). A file without ``o``, ``g`` or ``usemtl`` lines has no parts.
- Texture: ``mtllib`` files (beside the OBJ, inside its folder) are read for ``map_Kd``; the base-colour
  texture is the ``map_Kd`` of the material that the most faces use among those that have one, its
  colour space what the image file says (sRGB unless it says linear). Where the faces' materials have
  different images (a scan's texture pages), every one is kept with each face's (``textures``,
  ``face_textures``: -1 for a material without ``map_Kd``). A
  library or image outside the OBJ's folder is not read: the mesh loads, and the ``color`` map that
  would need it says so.
- Each distinct ``v/vt/vn`` triplet used by a face corner is one vertex; vertices are ordered by
  position index, then UV index, then normal index. A file written by tangentkit (``a/a/a``) loads
  with the same vertex order.
- Negative indices count back from the elements read so far.
- Polygons: as :mod:`._polygons` fills them (quads split as Blender's exporters split them, larger
  polygons inside their outline). An ``f`` line of one or two corners is a point or an edge (Blender
  imports it as one): it is not a face, and one ``DegenerateGeometryWarning`` counts such lines.
- A file where some face corners have a ``vt`` (``vn``) and others not keeps its UVs (normals): the
  corners without one get UV (0, 0), as Blender's importer gives them (so their faces cover no texel of
  a map), and the smooth normal of their position (:meth:`tangentkit.Mesh.vertex_normals`); one
  ``DegenerateGeometryWarning`` counts the faces.
"""

from __future__ import annotations

import numpy as np

from .._errors import FileFormatError
from ._polygons import polygon_corners as _polygon_corners
from ._polygons import triangulate as _triangulate

_MESSAGES = {
    2: "a face uses index 0 (OBJ indices start at 1)",
    3: "a face corner is not of the form v, v/vt, v//vn or v/vt/vn",
    4: "a negative face index points before the first element",
    5: "a v or vn line has fewer than 3 numbers (or a vt line none)",
}


def read(data: bytes, path=None):
    """Parse OBJ bytes into (positions, faces, normals or None, uvs or None, extras); ``extras`` holds
    ``colors``, ``parts``, ``part_names`` and ``texture`` when the file has them (``path``: where the
    file lies, for its ``mtllib`` files)."""
    from . import _obj_kernels as kernels  # numba: loaded only when an OBJ is read

    if b"\0" in data[:65536]:
        raise FileFormatError("not a text OBJ file (it holds binary data)")
    data = data.removeprefix(b"\xef\xbb\xbf")  # a UTF-8 byte-order mark (Windows editors write one)
    original = data  # what error messages count lines in
    if b"\\\n" in data or b"\\\r\n" in data:  # a backslash ending a line continues it on the next: both become spaces (offsets kept)
        data = data.replace(b"\\\r\n", b"   ").replace(b"\\\n", b"  ")
    buf = np.frombuffer(data, dtype=np.uint8)
    labels = _labels(data)
    offsets = np.array([at for at, _, _ in labels], dtype=np.int64)
    counts, parsed, v, vt, vn, corners, sizes, slow, before = kernels.read(buf, offsets)  # count, parse, part offsets
    nv, nvt, nvn, nf, nk = (int(x) for x in counts)
    if nv == 0 or nf == 0:
        raise FileFormatError(f"not an OBJ mesh: {nv} 'v' lines and {nf} 'f' lines (a mesh needs both)")
    status, at, n_slow, n_corners, n_faces, colored = (int(x) for x in parsed)
    if status:
        line = original.count(b"\n", 0, at) + 1
        text = data[at : data.find(b"\n", at) if data.find(b"\n", at) >= 0 else len(data)][:60]
        raise FileFormatError(f"line {line}: {_MESSAGES[status]}: {text.decode('utf-8', 'replace').strip()!r}")
    _convert_slow(data, slow[:n_slow], (v, vt, vn), original)
    corners, sizes = corners[:n_corners], sizes[:n_faces]
    line_sizes = sizes  # per face line, for the parts (their label lines count face lines)
    kept = _polygon_corners(sizes, "an OBJ mesh", "'f' lines")  # an f line of one or two corners: a point or an edge
    if kept is not None:
        corners, sizes = corners[kept], sizes[sizes >= 3]
    positions, faces, normals, uvs, rows = _assemble(v, vt, vn, corners, sizes)
    extras = {}
    if colored == nv:
        colors = v[rows, 3:6]
        if colors.min() < 0.0 or colors.max() > 1.0:
            raise FileFormatError(f"vertex colours must lie in [0, 1], got values from {colors.min():g} to {colors.max():g}")
        extras["colors"] = colors
    if labels:
        extras.update(_parts(labels, before, line_sizes, path))
    return positions, faces, normals, uvs, extras


_KEYWORDS = (b"o", b"g", b"usemtl", b"mtllib")


def _labels(data: bytes) -> list:
    """(byte offset, keyword, rest of the line) of every ``o``, ``g``, ``usemtl`` and ``mtllib`` line, in
    file order (found with bytes.find, which is memchr-fast: a file without them costs four scans)."""
    found = []
    for keyword in _KEYWORDS:
        for separator in (b" ", b"\t"):
            token = keyword + separator
            if data.startswith(token):
                found.append(0)
            at = data.find(b"\n" + token)
            while at >= 0:
                found.append(at + 1)
                at = data.find(b"\n" + token, at + 1)
    out = []
    for at in sorted(found):
        end = data.find(b"\n", at)
        line = data[at : end if end >= 0 else len(data)].decode("utf-8", "replace").strip()
        keyword, _, rest = line.partition(" ") if " " in line.split("\t")[0] else line.partition("\t")
        out.append((at, keyword, rest.strip()))
    return out


def _parts(labels, before, sizes, path) -> dict:
    """Per-triangle parts, their names and the texture (see the module notes); ``before``: the face
    lines before each label line."""
    has_object = any(keyword == "o" for _, keyword, _ in labels)
    libraries = [rest for _, keyword, rest in labels if keyword == "mtllib"]
    # a run of face lines between two label lines shares one (object, material)
    object_name, material = "", ""
    runs = []  # (first face line, object, material)
    for (_, keyword, rest), first in zip(labels, before.tolist()):
        if keyword == "o" or (keyword == "g" and not has_object):
            object_name = rest
        elif keyword == "usemtl":
            material = rest
        else:
            continue
        runs.append((first, object_name, material))
    if not runs:
        return {"texture": _textures(libraries, {}, path)[0]} if libraries else {}
    starts = np.array([0] + [first for first, _, _ in runs], dtype=np.int64)
    keys = [("", "")] + [(name, mat) for _, name, mat in runs]
    lengths = np.diff(np.append(starts, sizes.size))
    run_of_face = np.repeat(np.arange(len(keys)), lengths)  # per face line
    used = np.unique(run_of_face[sizes >= 3])  # runs with faces (an f line of fewer corners makes none)
    materials_of = {}
    for r in used.tolist():
        materials_of.setdefault(keys[r][0], set()).add(keys[r][1])
    names, index, run_part = [], {}, np.zeros(len(keys), np.int64)
    material_faces = {}
    for r in used.tolist():
        name, mat = keys[r]
        label = (f"{name}/{mat}" if name else mat) if len(materials_of[name]) > 1 and mat else name
        if label not in index:
            index[label] = len(names)
            names.append(label)
        run_part[r] = index[label]
        material_faces[mat] = material_faces.get(mat, 0) + int(lengths[r])
    triangles = np.maximum(sizes - 2, 0)  # per face line: an f line of fewer than 3 corners makes none
    per_triangle = np.repeat(run_part[run_of_face], triangles)
    out = {"parts": per_triangle, "part_names": tuple(names)}
    if libraries:
        texture, textures = _textures(libraries, material_faces, path)
        if texture is not None:
            out["texture"] = texture
        pages = {}  # image path -> its Texture, for the materials that faces use
        for material, page in textures.items():
            if material_faces.get(material, 0):
                pages.setdefault(page.path, page)
        if len(pages) > 1:  # materials with textures of their own: each face reads its material's
            number = {path: i for i, path in enumerate(pages)}
            run_texture = np.array([number.get(textures[mat].path, -1) if mat in textures else -1 for _, mat in keys], dtype=np.int64)
            out["face_textures"] = np.repeat(run_texture[run_of_face], triangles)
            out["textures"] = tuple(pages.values())
    return out


# map_Kd options and how many values each takes (at most; -o, -s, -t take 1 to 3)
_MAP_OPTIONS = {"-blendu": 1, "-blendv": 1, "-cc": 1, "-clamp": 1, "-mm": 2, "-o": 3, "-s": 3, "-t": 3, "-texres": 1, "-bm": 1, "-imfchan": 1, "-type": 1, "-boost": 1}


def _map_file(rest: str) -> str:
    """The file name of a ``map_Kd`` line's value, its options skipped."""
    words = rest.split()
    i = 0
    while i < len(words) - 1 and words[i] in _MAP_OPTIONS:
        option = words[i]
        i += 1
        if option in ("-o", "-s", "-t"):  # one to three numbers
            for _ in range(3):
                if i < len(words) - 1 and _is_number(words[i]):
                    i += 1
        else:
            i = min(i + _MAP_OPTIONS[option], len(words) - 1)
    return " ".join(words[i:])


def _is_number(word: str) -> bool:
    try:
        float(word)
    except ValueError:
        return False
    return True


def _textures(libraries, material_faces, path):
    """The base-colour texture, ``map_Kd`` of the most used material that has one (None without), and
    every material's that has one, {material: Texture}."""
    from pathlib import Path

    from ..mesh import Texture
    from ._files import inside_folder

    if path is None:
        return None, {}
    maps = {}
    for library in libraries:
        mtl = inside_folder(Path(path), library)
        if mtl is None:  # the mesh loads; a color map that needs the texture says why it has none
            return Texture(library, refused=f"{path}: mtllib {library!r:.80} points outside the asset's folder {Path(path).parent}; refused"), {}
        if not mtl.is_file():
            continue  # a missing material library is not a broken mesh (Blender imports without it)
        material = None
        for line in mtl.read_bytes().decode("utf-8-sig", "replace").splitlines():
            words = line.strip().split(None, 1)
            if not words:
                continue
            if words[0] == "newmtl":
                material = words[1].strip() if len(words) > 1 else ""
            elif words[0] == "map_Kd" and material is not None and len(words) > 1 and material not in maps:
                maps[material] = (mtl, _map_file(words[1]))
    if not maps:
        return None, {}

    def texture(material):
        mtl, name = maps[material]
        image = inside_folder(mtl, name.replace("\\", "/"))
        if image is None:
            return Texture(name, refused=f"{mtl}: material {material!r}'s map_Kd {name!r:.80} points outside the asset's folder {mtl.parent}; refused")
        return Texture(str(image), color_space=None)

    textures = {material: texture(material) for material in maps}
    best = max(maps, key=lambda name: (material_faces.get(name, 0), -list(maps).index(name)))
    return textures[best], textures


def _convert_slow(data: bytes, slow: np.ndarray, arrays, original: bytes) -> None:
    """Python's float for the tokens the compiled fast path left (long decimals, exponents, nan, typos)."""
    for kind, row, column, start in slow.tolist():
        end = start
        while end < len(data) and data[end] not in b" \t\r\n":
            end += 1
        token = data[start:end]
        try:
            arrays[kind][row, column] = float(token)
        except ValueError:
            line = original.count(b"\n", 0, start) + 1
            raise FileFormatError(f"line {line}: {token.decode('utf-8', 'replace')[:40]!r} is not a number") from None


def _assemble(v, vt, vn, corners, sizes):
    for slot, (name, table) in enumerate((("v", v), ("vt", vt), ("vn", vn))):
        high = int(corners[:, slot].max())
        if high >= len(table):
            raise FileFormatError(f"a face refers to {name} {high + 1} but the file has {len(table)} '{name}' lines")
    given = [len(table) > 0 and bool((corners[:, s] >= 0).any()) for s, table in ((1, vt), (2, vn))]
    whole = [g and bool((corners[:, s] >= 0).all()) for g, s in zip(given, (1, 2))]
    has_uv, has_normal = given
    slots = [0] + [1] * has_uv + [2] * has_normal
    if all(whole[s - 1] for s in slots[1:]) and all(np.array_equal(corners[:, s], corners[:, 0]) for s in slots[1:]) and np.bincount(corners[:, 0], minlength=len(v)).all():
        vertex = corners[:, 0]  # a/a/a with every v used: the file's own vertex order
        owner = np.empty(len(v), np.int64)
        owner[vertex] = np.arange(len(vertex))
        rows = corners[owner]
    else:
        # a corner without vt (vn) in a file where others have one is its own index -1: shifted to 0
        shift = [0, int(has_uv and not whole[0]), int(has_normal and not whole[1])]
        sizes_of = [len(v), len(vt) + shift[1], len(vn) + shift[2]]
        if np.prod([float(sizes_of[s]) for s in slots]) < 2.0**62:
            key = corners[:, 0].copy()
            for s in slots[1:]:
                key = key * sizes_of[s] + (corners[:, s] + shift[s])
        else:  # a combined key would overflow int64
            key = corners[:, slots] + np.array([shift[s] for s in slots])
        _, first_corner, vertex = np.unique(key, return_index=True, return_inverse=True, axis=None if key.ndim == 1 else 0)
        vertex = vertex.reshape(-1)
        rows = corners[first_corner]
    positions = v[rows[:, 0], :3]
    uvs = vt[rows[:, 1]] if has_uv else None
    normals = vn[rows[:, 2]] if has_normal else None
    faces = _triangulate(vertex, sizes, positions)
    if has_uv and not whole[0]:
        uvs[rows[:, 1] < 0] = 0.0
        _warn_partial(corners[:, 1], sizes, "a UV (vt)", "get UV (0, 0) (as in Blender's importer), so those faces cover no texel of a map")
    if has_normal and not whole[1]:
        from ..mesh import Mesh

        missing = rows[:, 2] < 0
        normals[missing] = Mesh(positions, faces).vertex_normals()[missing]
        _warn_partial(corners[:, 2], sizes, "a normal (vn)", "get the smooth normal of their position (the one meaning of a missing normal)")
    return positions, faces, normals, uvs, rows[:, 0]


def _warn_partial(column, sizes, what: str, fallback: str) -> None:
    """One warning: how many faces have corners without ``what`` in a file where other corners have one."""
    import warnings

    from .._errors import DegenerateGeometryWarning

    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
    faces = int(np.count_nonzero(np.minimum.reduceat(column, starts) < 0)) if len(sizes) else 0
    warnings.warn(
        f"{faces} of {len(sizes)} faces have corners without {what} while other faces have one: those corners {fallback}",
        DegenerateGeometryWarning,
        stacklevel=5,
    )


def write(path, mesh) -> None:
    """Write ``mesh`` with 17 significant digits, so every float64 reads back bit-identical; vertex
    colours as ``v x y z r g b`` (RGB of sRGB colours: OBJ's colours are read as sRGB), parts as ``o``
    lines wherever the part changes along the faces (faces keep their order)."""
    with open(path, "w") as file:
        file.write("# tangentkit\n")
        if mesh.colors is not None and mesh.color_space == "sRGB":
            _lines(file, "v", np.column_stack([mesh.positions, mesh.colors[:, :3]]))
        else:
            _lines(file, "v", mesh.positions)
        if mesh.uvs is not None:
            _lines(file, "vt", mesh.uvs)
        if mesh.normals is not None:
            _lines(file, "vn", mesh.normals)
        one = mesh.faces + 1
        if mesh.uvs is not None and mesh.normals is not None:
            pattern = "f {0}/{0}/{0} {1}/{1}/{1} {2}/{2}/{2}\n"
        elif mesh.uvs is not None:
            pattern = "f {0}/{0} {1}/{1} {2}/{2}\n"
        elif mesh.normals is not None:
            pattern = "f {0}//{0} {1}//{1} {2}//{2}\n"
        else:
            pattern = "f {0} {1} {2}\n"
        if mesh.parts is None:
            file.writelines(pattern.format(a, b, c) for a, b, c in one.tolist())
            return
        changes = np.flatnonzero(np.diff(mesh.parts)) + 1
        for begin, end in zip(np.concatenate([[0], changes]).tolist(), np.concatenate([changes, [mesh.n_faces]]).tolist()):
            file.write(f"o {mesh.part_names[mesh.parts[begin]]}\n")
            file.writelines(pattern.format(a, b, c) for a, b, c in one[begin:end].tolist())


def _lines(file, keyword: str, values: np.ndarray) -> None:
    pattern = keyword + " " + " ".join(["{!r}"] * values.shape[1]) + "\n"
    file.writelines(pattern.format(*row) for row in values.tolist())
