"""The mesh: a frozen dataclass of NumPy arrays, validated at construction."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ._errors import MeshError
from ._validate import float_array, index_array

__all__ = ["Mesh", "Texture"]

COLOR_SPACES = ("sRGB", "linear")


@dataclass(frozen=True, eq=False)
class Texture:
    """A reference to a base-colour image, read through OpenImageIO when a map needs it.

    Parameters
    ----------
    path : str
        The image file (for an image embedded in a GLB: the GLB, with ``data`` holding the bytes).
    color_space : {'sRGB', 'linear'} or None
        How the stored values are encoded; a bake's ``color`` map keeps them in this space. None: what
        the image file says when it is read (sRGB unless it says linear; OBJ's ``map_Kd``). glTF's
        ``baseColorTexture`` is sRGB (the glTF rule).
    data : bytes, optional
        The encoded image (PNG, JPEG) when it is embedded in the mesh file.
    mime_type : str
        For embedded images: ``image/png`` or ``image/jpeg``.
    refused : str
        Why the file will not be read (a reference that leaves the asset's folder): a mesh loads with
        it, and the map that would read it raises this message.

    Notes
    -----
    Only the reference is kept: nothing is decoded until :func:`tangentkit.io.read_texture` (the ``color``
    map) asks, so a mesh with a texture is as cheap to load as one without.
    """

    path: str
    color_space: str | None = None
    data: bytes | None = field(default=None, repr=False)
    mime_type: str = ""
    refused: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.path, str) or not self.path:
            raise MeshError(f"a texture's path must be a non-empty str, got {self.path!r:.80}")
        if self.color_space is not None and self.color_space not in COLOR_SPACES:
            raise MeshError(f"a texture's color_space must be one of {', '.join(COLOR_SPACES)}, got {self.color_space!r}")
        if self.data is not None and not isinstance(self.data, bytes):
            raise MeshError(f"a texture's data must be bytes, got {type(self.data).__name__}")

    def __repr__(self) -> str:
        where = f"embedded in {self.path}" if self.data is not None else self.path
        return f"Texture({where!r}, {self.color_space or 'color space of the file'})"


@dataclass(frozen=True, eq=False)
class Mesh:
    """A triangle mesh with optional per-vertex attributes.

    Parameters
    ----------
    positions : (n, 3) float64
        Vertex positions. Any real dtype is accepted and converted.
    faces : (m, 3) int64
        Vertex indices, counter-clockwise = front.
    normals : (n, 3) float64, optional
        Vertex normals (not required to be unit; they are normalized where used).
    uvs : (n, 2) float64, optional
        Texture coordinates, origin bottom-left, v up (see the README's conventions).
    tangents : (n, 4) float64, optional
        Vertex tangents: xyz and the bitangent sign w = +-1.
    colors : (n, 4) float64, optional
        Vertex colours, RGBA in [0, 1] as stored (encoded in ``color_space``); RGB input gets alpha 1.
    color_space : {'sRGB', 'linear'}
        The encoding of ``colors`` (PLY and OBJ colours are sRGB, glTF's COLOR_0 linear).
    parts : (m,) int64, optional
        Per face, the index of its part in ``part_names`` (OBJ ``o``/``g``/``usemtl``, glTF node and
        primitive). None: the whole mesh is one part, named ``name``.
    part_names : tuple of str
        One name per part; required (and only allowed) with ``parts``, distinct.
    texture : Texture, optional
        The base-colour texture, sampled through ``uvs`` (OBJ ``map_Kd``, glTF ``baseColorTexture``); for
        a mesh of several textured materials, the one the most faces use.
    textures : tuple of Texture
        With ``face_textures``: every base-colour texture of a mesh whose materials have different ones
        (a scan's texture pages), one per index.
    face_textures : (m,) int64, optional
        Per face, the index of its texture in ``textures``, -1 for a face whose material has none.
        Required (and only allowed) with ``textures``. The ``color`` map reads each face's own texture.

    Notes
    -----
    Vertices are never merged: a vertex on a UV seam or a mirror split is two vertices, and stays two.
    Arrays are stored read-only; use :meth:`replace` to derive a new mesh.

    Examples
    --------
    >>> import numpy as np
    >>> mesh = Mesh(np.eye(3), [[0, 1, 2]])
    >>> mesh.n_vertices, mesh.n_faces
    (3, 1)
    """

    positions: np.ndarray
    faces: np.ndarray
    normals: np.ndarray | None = None
    uvs: np.ndarray | None = None
    tangents: np.ndarray | None = None
    name: str = field(default="", compare=False)
    colors: np.ndarray | None = None
    color_space: str = "sRGB"
    parts: np.ndarray | None = None
    part_names: tuple = ()
    texture: Texture | None = None
    textures: tuple = ()
    face_textures: np.ndarray | None = None

    def __post_init__(self) -> None:
        positions = float_array("positions", self.positions, 3)
        n = positions.shape[0]
        faces = index_array("faces", self.faces, 3, n)
        values = {"positions": positions, "faces": faces}
        for attribute, columns in (("normals", 3), ("uvs", 2), ("tangents", 4)):
            value = getattr(self, attribute)
            if value is not None:
                values[attribute] = float_array(attribute, value, columns, rows=n)
        if "tangents" in values:
            w = values["tangents"][:, 3]
            if not np.all(np.abs(w) == 1.0):
                bad = np.flatnonzero(np.abs(w) != 1.0)[:8].tolist()
                raise MeshError(f"tangents w must be +1 or -1, got other values at rows {bad}")
        if self.colors is not None:
            values["colors"] = _colors(self.colors, n)
        if self.color_space not in COLOR_SPACES:
            raise MeshError(f"color_space must be one of {', '.join(COLOR_SPACES)}, got {self.color_space!r}")
        if self.parts is not None:
            values["parts"] = _parts(self.parts, self.part_names, faces.shape[0])
            object.__setattr__(self, "part_names", tuple(self.part_names))
        elif len(self.part_names):
            raise MeshError(f"part_names need parts (one part index per face), got {len(self.part_names)} names and no parts")
        if self.texture is not None and not isinstance(self.texture, Texture):
            raise MeshError(f"texture must be a tangentkit.mesh.Texture, got {type(self.texture).__name__}")
        if self.face_textures is not None:
            values["face_textures"] = _face_textures(self.face_textures, self.textures, faces.shape[0])
            object.__setattr__(self, "textures", tuple(self.textures))
        elif len(self.textures):
            raise MeshError(f"textures need face_textures (one texture index per face, -1 for none), got {len(self.textures)} textures and no face_textures")
        for attribute, value in values.items():
            value.setflags(write=False)
            object.__setattr__(self, attribute, value)

    def __repr__(self) -> str:
        present = [name for name in ("normals", "uvs", "tangents", "colors") if getattr(self, name) is not None]
        if self.parts is not None:
            present.append(f"{len(self.part_names)} parts")
        if len(self.textures):
            present.append(f"{len(self.textures)} textures")
        elif self.texture is not None:
            present.append("texture")
        name = f"{self.name!r}, " if self.name else ""
        return f"Mesh({name}{self.n_vertices} vertices, {self.n_faces} faces, {', '.join(present) or 'no normals, uvs or tangents'})"

    def face_parts(self) -> tuple[np.ndarray, tuple]:
        """Per face its part index ``(m,)`` int64 and the part names; one part named ``name`` when the mesh has no parts."""
        if self.parts is not None:
            return self.parts, self.part_names
        return np.zeros(self.n_faces, dtype=np.int64), (self.name,)

    @property
    def n_vertices(self) -> int:
        return int(self.positions.shape[0])

    @property
    def n_faces(self) -> int:
        return int(self.faces.shape[0])

    def replace(self, **changes) -> "Mesh":
        """Return a copy with some fields changed (validated again)."""
        return replace(self, **changes)

    def corners(self, attribute: str) -> np.ndarray:
        """Return a per-vertex attribute gathered per corner, ``(3m, c)``; corner k is face k // 3."""
        value = getattr(self, attribute)
        if value is None:
            raise MeshError(f"mesh {self.name or ''} has no {attribute}".replace("  ", " "))
        return value[self.faces.reshape(-1)]

    def face_normals(self) -> np.ndarray:
        """Unit geometric face normals ``(m, 3)``; zero rows for zero-area faces."""
        p = self.positions[self.faces]
        cross = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        length = np.linalg.norm(cross, axis=1, keepdims=True)
        return np.divide(cross, length, out=np.zeros_like(cross), where=length > 0)

    def vertex_normals(self) -> np.ndarray:
        """Smooth unit normals ``(n, 3)``: face normals weighted by their corner angles (as Blender
        computes them for a file without normals), welded by position (never by UV).

        Vertices with bit-identical positions share one normal, so a UV seam or a mirror split is
        smooth across; this is the one meaning of "missing normals" everywhere in tangentkit (the
        README's conventions). Isolated vertices, and positions whose faces cancel, get +z.
        """
        from . import _mesh_kernels
        from .tangents import _weld_first

        normals = np.empty((self.n_vertices, 3))
        first = _weld_first(self.positions) if self.n_vertices else np.zeros(0, np.int64)
        _mesh_kernels.angle_weighted_normals(self.positions, self.faces, first, normals)
        return normals

    def with_normals(self) -> "Mesh":
        """This mesh if it has normals, else a copy with :meth:`vertex_normals` (the one meaning of missing normals)."""
        return self if self.normals is not None else self.replace(normals=self.vertex_normals())


def _colors(value, n: int) -> np.ndarray:
    """Vertex colours as (n, 4) float64 in [0, 1]; RGB gets alpha 1."""
    array = np.asarray(value)
    if array.ndim != 2 or array.shape[1] not in (3, 4):
        raise MeshError(f"colors must have shape (n, 3) or (n, 4), got {array.shape}")
    array = float_array("colors", array, array.shape[1], rows=n)
    if array.size and (array.min() < 0.0 or array.max() > 1.0):
        bad = np.flatnonzero(((array < 0.0) | (array > 1.0)).any(axis=1))[:8].tolist()
        raise MeshError(f"colors must lie in [0, 1], got values outside at rows {bad}")
    if array.shape[1] == 3:
        array = np.column_stack([array, np.ones(n)])
    return array


def _face_textures(value, textures, m: int) -> np.ndarray:
    """Per-face texture indices (m,) int64 into ``textures`` (Texture objects), -1 for none."""
    if isinstance(textures, (str, Texture)) or not all(isinstance(t, Texture) for t in textures) or not len(textures):
        raise MeshError(f"textures must be a non-empty sequence of tangentkit.mesh.Texture, got {textures!r:.80}")
    array = np.asarray(value)
    if array.shape != (m,) or not (np.issubdtype(array.dtype, np.integer) or array.size == 0):
        raise MeshError(f"face_textures must be {m} integers (one per face), got {array.dtype} {array.shape}")
    array = array.astype(np.int64)
    if array.size and (array.min() < -1 or array.max() >= len(textures)):
        bad = np.flatnonzero((array < -1) | (array >= len(textures)))[:8].tolist()
        raise MeshError(f"face_textures must lie in -1 .. {len(textures) - 1}, got other values at faces {bad}")
    return array


def _parts(value, names, m: int) -> np.ndarray:
    """Per-face part indices (m,) int64 into ``names`` (distinct strings)."""
    if isinstance(names, str) or not all(isinstance(name, str) for name in names):
        raise MeshError(f"part_names must be a sequence of str, got {names!r:.80}")
    if len(set(names)) != len(names):
        repeated = sorted({name for name in names if list(names).count(name) > 1})
        raise MeshError(f"part_names must be distinct, got {repeated[0]!r} more than once")
    array = np.asarray(value)
    if array.shape != (m,):
        raise MeshError(f"parts must have shape ({m},) (one per face), got {array.shape}")
    if m and array.dtype.kind not in "iu":
        raise MeshError(f"parts must be integer part indices, got {array.dtype}")
    parts = np.ascontiguousarray(array, dtype=np.int64)
    if m and (parts.min() < 0 or parts.max() >= len(names)):
        bad = int(parts.min()) if parts.min() < 0 else int(parts.max())
        raise MeshError(f"parts refer to part {bad} but there are {len(names)} part names")
    return parts
