"""STL, binary and ascii: a triangle soup (three corners per triangle, none shared), welded on reading.

Corners at bit-identical positions (-0.0 as 0.0) become one vertex, numbered in the order of their first
corner, as Blender's and trimesh's STL importers weld them: an STL has nothing else per corner, so nothing
is lost, and what tangentkit writes from it (unwrap's OBJ, tangents' GLB) has shared vertices instead of
three per triangle. Triangles and their corner order are kept as stored.

ASCII keywords are read in any case (``VERTEX`` as ``vertex``). STL's facet normals are not read:
exporters often write zeros or stale values, and they are per face. An STL mesh has no normals, which means smooth position-welded normals (the README's conventions).
"""

from __future__ import annotations

import numpy as np

from .._errors import FileFormatError

_RECORD = np.dtype([("normal", "<f4", (3,)), ("corners", "<f4", (3, 3)), ("attribute", "<u2")])


def read(data: bytes):
    """Parse STL bytes into (positions (3m, 3), faces (m, 3), None, None)."""
    if len(data) >= 84:
        count = int(np.frombuffer(data, dtype="<u4", count=1, offset=80)[0])
        if len(data) == 84 + count * _RECORD.itemsize or not data.lstrip()[:5].lower() == b"solid":
            return _binary(data, count)
    return _ascii(data)


def _binary(data: bytes, count: int):
    have = (len(data) - 84) // _RECORD.itemsize
    if count > have:
        raise FileFormatError(f"binary STL header says {count} triangles but the file holds {have} (truncated file?)")
    if count == 0:
        raise FileFormatError("the STL file has no triangles")
    records = np.frombuffer(data, dtype=_RECORD, count=count, offset=84)
    return _welded(records["corners"].reshape(-1, 3))


def _ascii(data: bytes):
    if not data.lstrip()[:5].lower() == b"solid":
        raise FileFormatError("not an STL file (too short for binary, and no 'solid' line)")
    if b"\0" in data:
        raise FileFormatError("not an ascii STL file (it holds binary data)")
    tokens = data.lower().split()  # keywords in any case: some CAD tools write FACET NORMAL, VERTEX, ...
    words = np.array(tokens, dtype=object)
    at = np.flatnonzero(words == b"vertex")
    if at.size == 0:
        raise FileFormatError("the STL file has no 'vertex' lines")
    if at.size % 3:
        raise FileFormatError(f"the STL file has {at.size} 'vertex' lines, not a multiple of 3")
    if at[-1] + 3 >= len(tokens):
        raise FileFormatError("the STL file ends inside a 'vertex' line (truncated file?)")
    try:
        positions = np.array(words[at[:, None] + np.arange(1, 4)].reshape(-1).tolist(), dtype=np.float64).reshape(-1, 3)
    except ValueError:
        raise FileFormatError("an STL 'vertex' line holds a value that is not a number") from None
    return _welded(positions)


def _welded(corners: np.ndarray):
    """(positions, faces, None, None) of corners ``(3m, 3)``: one vertex per distinct position (its bits,
    with -0.0 as 0.0), in the order of its first corner (:func:`tangentkit.tangents.weld`)."""
    from ..mesh import Mesh
    from ..tangents import weld

    welded = weld(Mesh(corners, np.arange(len(corners), dtype=np.int64).reshape(-1, 3)))
    return welded.positions, welded.faces, None, None


def write(path, mesh, positions32: np.ndarray) -> None:
    """Binary STL: float32 corners (``positions32``, already checked to fit) and unit facet normals."""
    records = np.zeros(mesh.n_faces, dtype=_RECORD)
    records["corners"] = positions32[mesh.faces]
    records["normal"] = mesh.face_normals().astype("<f4")
    header = b"tangentkit binary STL".ljust(80, b" ")
    with open(path, "wb") as file:
        file.write(header)
        file.write(np.uint32(mesh.n_faces).astype("<u4").tobytes())
        file.write(records.tobytes())
