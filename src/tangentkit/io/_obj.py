"""Wavefront OBJ: a compiled two-pass reader, and a writer of exact (round-tripping) decimals.

Reading rules
-------------
- ``v`` (first three numbers; a ``w`` or vertex colours after them are ignored), ``vt`` (u, v; a
  missing v is 0), ``vn`` and ``f`` lines are read; ``o``, ``g``, ``s``, ``usemtl``, ``mtllib``, ``l``,
  ``p`` and comments are skipped. Several objects become one mesh (their indices are global in OBJ).
- Each distinct ``v/vt/vn`` triplet used by a face corner is one vertex; vertices are ordered by
  position index, then UV index, then normal index. A file written by tangentkit (``a/a/a``) loads
  with the same vertex order.
- Negative indices count back from the elements read so far.
- Polygons: as :mod:`._polygons` fills them (quads split as Blender's exporters split them, larger
  polygons inside their outline).
- UVs (normals) are kept only when every corner has one; otherwise the mesh has none.
"""

from __future__ import annotations

import numpy as np

from .._errors import FileFormatError
from ._polygons import triangulate as _triangulate

_MESSAGES = {
    1: "a face has fewer than 3 corners",
    2: "a face uses index 0 (OBJ indices start at 1)",
    3: "a face corner is not of the form v, v/vt, v//vn or v/vt/vn",
    4: "a negative face index points before the first element",
    5: "a v or vn line has fewer than 3 numbers (or a vt line none)",
}


def read(data: bytes):
    """Parse OBJ bytes into (positions, faces, normals or None, uvs or None)."""
    from . import _obj_kernels as kernels  # numba: loaded only when an OBJ is read

    if b"\0" in data[:65536]:
        raise FileFormatError("not a text OBJ file (it holds binary data)")
    buf = np.frombuffer(data, dtype=np.uint8)
    nv, nvt, nvn, nf, nk = (int(x) for x in kernels.count_lines(buf))
    if nv == 0 or nf == 0:
        raise FileFormatError(f"not an OBJ mesh: {nv} 'v' lines and {nf} 'f' lines (a mesh needs both)")
    v = np.zeros((nv, 3))
    vt = np.zeros((nvt, 2))
    vn = np.zeros((nvn, 3))
    corners = np.empty((nk, 3), np.int64)
    sizes = np.empty(nf, np.int64)
    room = 64
    while True:
        slow = np.empty((room, 4), np.int64)
        status, at, n_slow, n_corners, n_faces = kernels.parse(buf, v, vt, vn, corners, sizes, slow)
        if status != kernels.MORE_ROOM:
            break
        room = 3 * nv + 2 * nvt + 3 * nvn + 1
    if status:
        line = data.count(b"\n", 0, at) + 1
        text = data[at : data.find(b"\n", at) if data.find(b"\n", at) >= 0 else len(data)][:60]
        raise FileFormatError(f"line {line}: {_MESSAGES[status]}: {text.decode('utf-8', 'replace').strip()!r}")
    _convert_slow(data, slow[:n_slow], (v, vt, vn))
    corners, sizes = corners[:n_corners], sizes[:n_faces]
    return _assemble(v, vt, vn, corners, sizes)


def _convert_slow(data: bytes, slow: np.ndarray, arrays) -> None:
    """Python's float for the tokens the compiled fast path left (long decimals, exponents, nan, typos)."""
    for kind, row, column, start in slow.tolist():
        end = start
        while end < len(data) and data[end] not in b" \t\r\n":
            end += 1
        token = data[start:end]
        try:
            arrays[kind][row, column] = float(token)
        except ValueError:
            line = data.count(b"\n", 0, start) + 1
            raise FileFormatError(f"line {line}: {token.decode('utf-8', 'replace')[:40]!r} is not a number") from None


def _assemble(v, vt, vn, corners, sizes):
    for slot, (name, table) in enumerate((("v", v), ("vt", vt), ("vn", vn))):
        high = int(corners[:, slot].max())
        if high >= len(table):
            raise FileFormatError(f"a face refers to {name} {high + 1} but the file has {len(table)} '{name}' lines")
    has_uv = len(vt) > 0 and bool((corners[:, 1] >= 0).all())
    has_normal = len(vn) > 0 and bool((corners[:, 2] >= 0).all())
    slots = [0] + [1] * has_uv + [2] * has_normal
    if all(np.array_equal(corners[:, s], corners[:, 0]) for s in slots[1:]) and np.bincount(corners[:, 0], minlength=len(v)).all():
        vertex = corners[:, 0]  # a/a/a with every v used: the file's own vertex order
        owner = np.empty(len(v), np.int64)
        owner[vertex] = np.arange(len(vertex))
        rows = corners[owner]
    else:
        sizes_of = [len(v), len(vt), len(vn)]
        if np.prod([float(sizes_of[s]) for s in slots]) < 2.0**62:
            key = corners[:, 0].copy()
            for s in slots[1:]:
                key = key * sizes_of[s] + corners[:, s]
        else:  # a combined key would overflow int64
            key = corners[:, slots]
        _, first_corner, vertex = np.unique(key, return_index=True, return_inverse=True, axis=None if key.ndim == 1 else 0)
        vertex = vertex.reshape(-1)
        rows = corners[first_corner]
    positions = v[rows[:, 0]]
    uvs = vt[rows[:, 1]] if has_uv else None
    normals = vn[rows[:, 2]] if has_normal else None
    return positions, _triangulate(vertex, sizes, positions), normals, uvs


def write(path, mesh) -> None:
    """Write ``mesh`` with 17 significant digits, so every float64 reads back bit-identical."""
    with open(path, "w") as file:
        file.write("# tangentkit\n")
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
        file.writelines(pattern.format(a, b, c) for a, b, c in one.tolist())


def _lines(file, keyword: str, values: np.ndarray) -> None:
    pattern = keyword + " " + " ".join(["{!r}"] * values.shape[1]) + "\n"
    file.writelines(pattern.format(*row) for row in values.tolist())
