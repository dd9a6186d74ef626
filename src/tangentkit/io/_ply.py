"""Stanford PLY, ascii and binary (either endianness), read with NumPy; written binary float64.

Reading rules
-------------
- ``vertex``: ``x y z`` (any numeric type), normals ``nx ny nz``, UVs as ``s t``, ``u v``,
  ``texture_u texture_v`` or ``texture_s texture_t``; vertex colours ``red green blue`` (and ``alpha``),
  integers scaled by their type's largest value (uchar: 255), floats as stored, read as sRGB (Blender's
  PLY exporter's default); other properties are skipped. A PLY mesh is one part.
- ``face``: the list ``vertex_indices`` (or ``vertex_index``); quads and larger polygons are split as in
  :mod:`._polygons`. Per-corner UVs, the float list ``texcoord`` (u, v of each corner: MeshLab's wedge
  texture coordinates), are the mesh's UVs when the vertices have none: each distinct (vertex, u, v) of a
  corner is one vertex, ordered by vertex, then u, then v. A face of one or two corners (a point, an
  edge) is not read, and one ``DegenerateGeometryWarning`` counts such faces. Other elements are skipped.
- Every count is checked against the bytes that are present before anything is allocated.
"""

from __future__ import annotations

import numpy as np

from .. import _srgb
from .._errors import FileFormatError
from ._polygons import polygon_corners, triangulate

_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}  # fmt: skip
_UV_NAMES = (("s", "t"), ("u", "v"), ("texture_u", "texture_v"), ("texture_s", "texture_t"))
_INDEX_NAMES = ("vertex_indices", "vertex_index")
_MAX_HEADER = 1 << 20


def _header(data: bytes):
    if not data.startswith(b"ply"):
        raise FileFormatError("not a PLY file (it does not start with 'ply')")
    end = data.find(b"end_header", 0, _MAX_HEADER)
    if end < 0:
        raise FileFormatError("PLY header has no end_header line (truncated or not a PLY file)")
    body = data.find(b"\n", end)
    if body < 0:
        raise FileFormatError("PLY file ends right after end_header")
    try:
        lines = data[:end].decode("ascii").splitlines()
    except UnicodeDecodeError:
        raise FileFormatError("PLY header is not ascii text") from None
    fmt = None
    elements: list = []  # (name, count, [(name, dtype) or (name, count dtype, item dtype)])
    for number, line in enumerate(lines[1:], start=2):
        words = line.split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        try:
            if words[0] == "format":
                fmt = {"ascii": "ascii", "binary_little_endian": "<", "binary_big_endian": ">"}[words[1]]
            elif words[0] == "element":
                count = int(words[2])
                if count < 0:
                    raise ValueError
                elements.append((words[1], count, []))
            elif words[0] == "property":
                if not elements:
                    raise ValueError
                if words[1] == "list":
                    elements[-1][2].append((words[4], _TYPES[words[2]], _TYPES[words[3]]))
                else:
                    elements[-1][2].append((words[2], _TYPES[words[1]]))
            else:
                raise ValueError
        except (ValueError, KeyError, IndexError):
            raise FileFormatError(f"PLY header line {number} is not understood: {line.strip()[:60]!r}") from None
    if fmt is None:
        raise FileFormatError("PLY header has no format line")
    return fmt, elements, body + 1


def read(data: bytes):
    """Parse PLY bytes into (positions, faces, normals or None, uvs or None, extras: ``colors`` if present)."""
    fmt, elements, at = _header(data)
    values = {}
    if fmt == "ascii":
        tokens = data[at:].split()
        position = 0
        for name, count, props in elements:
            values[name], position = _ascii_element(tokens, position, name, count, props)
    else:
        buf = np.frombuffer(data, dtype=np.uint8)
        for name, count, props in elements:
            values[name], at = _binary_element(buf, at, fmt, name, count, props)
    declared = {name: {prop[0]: np.dtype(prop[1]) for prop in props if len(prop) == 2} for name, _, props in elements}
    return _mesh(values, declared.get("vertex", {}))


def _mesh(values, types):
    vertex, face = values.get("vertex"), values.get("face")
    if vertex is None or not all(k in vertex for k in "xyz"):
        raise FileFormatError("PLY file has no vertex element with x, y, z")
    if face is None or not (set(_INDEX_NAMES) & face.keys()):
        raise FileFormatError("PLY file has no face element with vertex_indices (a point cloud?)")

    def columns(names):
        out = np.empty((len(vertex[names[0]]), len(names)))
        for j, k in enumerate(names):
            out[:, j] = vertex[k]
        return out

    positions = columns("xyz")
    normals = columns(("nx", "ny", "nz")) if all(k in vertex for k in ("nx", "ny", "nz")) else None
    uvs = next((columns(pair) for pair in _UV_NAMES if all(k in vertex for k in pair)), None)
    extras = {}
    channels = [k for k in ("red", "green", "blue", "alpha") if k in vertex]
    if channels[:3] == ["red", "green", "blue"]:
        colors = np.empty((len(positions), len(channels)))
        for j, k in enumerate(channels):
            kind = types[k]  # the declared type (an ascii file's values are read as floats)
            colors[:, j] = vertex[k] / float(np.iinfo(kind).max) if kind.kind in "iu" else vertex[k]
        if colors.size and (colors.min() < 0.0 or colors.max() > 1.0):
            raise FileFormatError(f"PLY vertex colours must lie in [0, 1] (or 0 to the integer type's largest), got {colors.min():g} to {colors.max():g}")
        extras["colors"] = colors
    items, sizes = face.get("vertex_indices", face.get("vertex_index"))
    indices = np.asarray(items)
    if indices.dtype.kind == "f":
        raise FileFormatError("PLY face indices are floats; they must be integers")
    indices = indices.astype(np.int64).reshape(-1)  # one copy; Mesh checks the range and names the index
    corner_uvs = face.get("texcoord") if uvs is None else None
    kept = polygon_corners(sizes, "a PLY mesh", "PLY faces", "faces")  # a face of one or two corners: a point or an edge
    if kept is not None:
        faces_kept = sizes >= 3
        indices, sizes = indices[kept], sizes[faces_kept]
        if corner_uvs is not None:  # its texcoord values go with it (one list per face, as vertex_indices)
            uv_items, uv_lengths = np.asarray(corner_uvs[0]).reshape(-1), np.asarray(corner_uvs[1])
            corner_uvs = (uv_items[np.repeat(faces_kept, uv_lengths)], uv_lengths[faces_kept])
    if (sizes.size and not (sizes == 3).all()) or corner_uvs is not None:
        high = int(indices.max()) if indices.size else 0
        if indices.size and (indices.min() < 0 or high >= len(positions)):
            raise FileFormatError(f"PLY faces refer to vertex {int(indices.min()) if indices.min() < 0 else high} but there are {len(positions)} vertices")
    if corner_uvs is not None:
        positions, indices, normals, uvs, extras = _split_by_corner_uvs(positions, indices, sizes, normals, extras, corner_uvs)
    return positions, triangulate(indices, sizes, positions), normals, uvs, extras


def _split_by_corner_uvs(positions, indices, sizes, normals, extras, corner_uvs):
    """Per-corner UVs (the face list ``texcoord``: u, v for each corner, as MeshLab writes them) as vertex
    UVs: each distinct (vertex, u, v) of a corner is one vertex, ordered by vertex, then u, then v (as OBJ's
    v/vt pairs), so a UV seam becomes two vertices and nothing else is split."""
    items, lengths = corner_uvs
    if not np.array_equal(np.asarray(lengths), 2 * sizes):
        bad = int(np.argmax(np.asarray(lengths) != 2 * sizes))
        raise FileFormatError(f"PLY face {bad} has {int(sizes[bad])} corners but {int(lengths[bad])} texcoord values (two per corner needed)")
    uv = np.asarray(items, dtype=np.float64).reshape(-1, 2)
    keys = np.column_stack([indices.astype(np.float64), uv])
    _, first, vertex = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    rows = indices[first]
    if "colors" in extras:
        extras = {**extras, "colors": extras["colors"][rows]}
    return positions[rows], vertex.reshape(-1).astype(np.int64), None if normals is None else normals[rows], uv[first], extras


# binary ------------------------------------------------------------------------------------------------


def _binary_element(buf, at, endian, name, count, props):
    left = buf.size - at
    if not any(len(p) == 3 for p in props):
        dtype = np.dtype([(p[0], endian + p[1]) for p in props])
        if count * dtype.itemsize > left:
            raise FileFormatError(f"PLY element {name!r} needs {count} x {dtype.itemsize} bytes but {left} remain (truncated file?)")
        if len({p[1] for p in props}) == 1 and len({p[0] for p in props}) == len(props):
            # one type for every property (the usual case): a plain 2-D view, columns strided
            table = np.frombuffer(buf, dtype=endian + props[0][1], count=count * len(props), offset=at).reshape(count, len(props))
            return {p[0]: table[:, j] for j, p in enumerate(props)}, at + count * dtype.itemsize
        table = np.frombuffer(buf, dtype=dtype, count=count, offset=at)
        return {p[0]: table[p[0]] for p in props}, at + count * dtype.itemsize
    smallest = sum(np.dtype(p[1]).itemsize for p in props)  # every list may be empty
    if count * smallest > left:
        raise FileFormatError(f"PLY element {name!r} needs at least {count} x {smallest} bytes but {left} remain (truncated file?)")
    fixed = _uniform_rows(buf, at, endian, count, props)
    if fixed is not None:
        return fixed
    return _varying_rows(buf, at, endian, name, count, props)


def _uniform_rows(buf, at, endian, count, props):
    """Rows whose lists all have the length of the first row's (all triangles): one frombuffer, checked."""
    if count == 0:
        return {p[0]: (np.zeros(0, p[2]), np.zeros(0, np.int64)) if len(p) == 3 else np.zeros(0, p[1]) for p in props}, at
    fields, offset, lengths = [], at, {}
    for p in props:
        if len(p) == 2:
            fields.append((p[0], endian + p[1]))
            offset += np.dtype(p[1]).itemsize
            continue
        size = np.dtype(p[1]).itemsize
        if offset + size > buf.size:
            return None
        length = int(np.frombuffer(buf, dtype=endian + p[1], count=1, offset=offset)[0])
        if length < 0 or length > 65536:
            return None
        lengths[p[0]] = length
        fields.append(("#" + p[0], endian + p[1]))
        fields.append((p[0], endian + p[2], (length,)))
        offset += size + length * np.dtype(p[2]).itemsize
    dtype = np.dtype(fields)
    if at + count * dtype.itemsize > buf.size:
        return None
    table = np.frombuffer(buf, dtype=dtype, count=count, offset=at)
    out = {}
    for p in props:
        if len(p) == 2:
            out[p[0]] = table[p[0]]
        else:
            if not (table["#" + p[0]] == lengths[p[0]]).all():
                return None
            out[p[0]] = (table[p[0]], np.full(count, lengths[p[0]], np.int64))  # (count, length), strided
    return out, at + count * dtype.itemsize


def _varying_rows(buf, at, endian, name, count, props):
    """Rows with lists of different lengths (triangles and quads): walk the rows once, compiled."""
    from . import _ply_kernels

    layout = np.array(
        [(0, np.dtype(p[1]).itemsize, 0) if len(p) == 2 else (1, np.dtype(p[1]).itemsize, np.dtype(p[2]).itemsize) for p in props],
        dtype=np.int64,
    )
    signed = np.array([np.dtype(p[1]).kind == "i" for p in props], dtype=np.bool_)
    offsets = np.empty((count, len(props)), np.int64)
    lengths = np.zeros((count, len(props)), np.int64)
    end = _ply_kernels.walk_rows(buf, at, layout, signed, endian == ">", offsets, lengths)
    if end < 0:
        raise FileFormatError(f"PLY element {name!r} runs past the end of the file or has a negative list length (truncated file?)")
    out = {}
    for j, p in enumerate(props):
        if len(p) == 2:
            out[p[0]] = _gather(buf, offsets[:, j], np.ones(count, np.int64), endian + p[1])
        else:
            out[p[0]] = (_gather(buf, offsets[:, j] + layout[j, 1], lengths[:, j], endian + p[2]), lengths[:, j].copy())
    return out, int(end)


def _gather(buf, starts, lengths, dtype):
    """Items of ``dtype`` at byte ``starts`` (``lengths`` items each) gathered into one array."""
    dtype = np.dtype(dtype)
    total = int(lengths.sum())
    first = np.repeat(np.cumsum(lengths) - lengths, lengths)
    item_starts = np.repeat(starts, lengths) + (np.arange(total) - first) * dtype.itemsize
    raw = buf[item_starts[:, None] + np.arange(dtype.itemsize)]
    return np.ascontiguousarray(raw).view(dtype).reshape(-1)


# ascii -------------------------------------------------------------------------------------------------


def _ascii_element(tokens, position, name, count, props):
    def numbers(chunk, what):
        try:
            return np.array(chunk, dtype=np.float64)
        except ValueError:
            raise FileFormatError(f"PLY element {name!r}: {what} holds a value that is not a number") from None

    left = len(tokens) - position
    minimum = count * len(props)
    if minimum > left:
        raise FileFormatError(f"PLY element {name!r} needs at least {minimum} values but {left} remain (truncated file?)")
    if not any(len(p) == 3 for p in props):
        table = numbers(tokens[position : position + minimum], "a row").reshape(count, len(props))
        return {p[0]: table[:, j] for j, p in enumerate(props)}, position + minimum
    # rows whose lists all have the first row's length: one conversion, checked
    if count and all(len(p) == 2 for p in props[:-1]) and len(props[-1]) == 3:
        scalars = len(props) - 1
        length = numbers(tokens[position + scalars : position + scalars + 1], "a list length")
        width = scalars + 1 + int(length[0]) if length.size and length[0] >= 0 else 0
        if width and count * width <= left:
            table = numbers(tokens[position : position + count * width], "a row").reshape(count, width)
            if (table[:, scalars] == length[0]).all():
                out = {p[0]: table[:, j] for j, p in enumerate(props[:-1])}
                out[props[-1][0]] = (_list_items(table[:, scalars + 1 :].reshape(-1), name, props[-1]), np.full(count, width - scalars - 1, np.int64))
                return out, position + count * width
    rows = {p[0]: [] for p in props}
    sizes = {p[0]: [] for p in props if len(p) == 3}
    for _ in range(count):
        for p in props:
            if position >= len(tokens):
                raise FileFormatError(f"PLY element {name!r} ends early (truncated file?)")
            if len(p) == 2:
                rows[p[0]].append(tokens[position])
                position += 1
            else:
                length = numbers(tokens[position : position + 1], "a list length")[0]
                if length < 0 or length != int(length) or position + 1 + length > len(tokens):
                    raise FileFormatError(f"PLY element {name!r} has a list of length {length:g} (truncated file?)")
                sizes[p[0]].append(int(length))
                rows[p[0]].extend(tokens[position + 1 : position + 1 + int(length)])
                position += 1 + int(length)
    out = {}
    for p in props:
        values = numbers(rows[p[0]], p[0])
        out[p[0]] = values if len(p) == 2 else (_list_items(values, name, p), np.array(sizes[p[0]], np.int64))
    return out, position


def _list_items(values, name, prop):
    """An ascii list's items: integers for the face's index list and for lists of an integer type, floats
    (as read) for a list of a float type (MeshLab's per-corner ``texcoord``)."""
    if prop[0] in _INDEX_NAMES or np.dtype(prop[2]).kind in "iu":
        return _integral(values, name)
    return values


def _integral(values, name):
    if not np.isfinite(values).all() or (values != np.round(values)).any():
        raise FileFormatError(f"PLY element {name!r} has list items that are not integers")
    if values.size and np.abs(values).max() >= 2.0**62:
        raise FileFormatError(f"PLY element {name!r} has an index of {np.abs(values).max():g}, out of range")
    return values.astype(np.int64)


# writing -----------------------------------------------------------------------------------------------


def write(path, mesh) -> None:
    """Binary little endian, float64 so nothing is rounded; int32 indices. Vertex colours as ``red green
    blue alpha``, sRGB (PLY colours are read as sRGB; linear ones are encoded first): uchar when every value
    is a multiple of 1/255 (what Blender writes and reads), otherwise double, so they read back unchanged."""
    n = mesh.n_vertices
    fields = [("x", mesh.positions[:, 0]), ("y", mesh.positions[:, 1]), ("z", mesh.positions[:, 2])]
    if mesh.normals is not None:
        fields += [(name, mesh.normals[:, i]) for i, name in enumerate(("nx", "ny", "nz"))]
    if mesh.uvs is not None:
        fields += [("s", mesh.uvs[:, 0]), ("t", mesh.uvs[:, 1])]
    kinds = ["<f8"] * len(fields)
    if mesh.colors is not None:
        colors = mesh.colors.copy()
        if mesh.color_space == "linear":
            colors[:, :3] = _srgb.encode(colors[:, :3]).clip(0.0, 1.0)
        levels = colors * 255.0
        exact = bool(np.array_equal(levels, np.round(levels)))
        fields += [(name, levels[:, i] if exact else colors[:, i]) for i, name in enumerate(("red", "green", "blue", "alpha"))]
        kinds += ["u1" if exact else "<f8"] * 4
    vertex = np.empty(n, dtype=[(name, kind) for (name, _), kind in zip(fields, kinds)])
    for name, column in fields:
        vertex[name] = column
    index = "<i4" if n < 2**31 else "<u4"
    face = np.empty(mesh.n_faces, dtype=[("count", "u1"), ("indices", index, (3,))])
    face["count"] = 3
    face["indices"] = mesh.faces
    header = ["ply", "format binary_little_endian 1.0", "comment tangentkit", f"element vertex {n}"]
    header += [f"property {'uchar' if kind == 'u1' else 'double'} {name}" for (name, _), kind in zip(fields, kinds)]
    header += [f"element face {mesh.n_faces}", f"property list uchar {'int' if index == '<i4' else 'uint'} vertex_indices", "end_header"]
    with open(path, "wb") as file:
        file.write(("\n".join(header) + "\n").encode("ascii"))
        file.write(vertex.tobytes())
        file.write(face.tobytes())
