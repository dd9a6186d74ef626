"""Files: meshes (OBJ, PLY, STL, glTF/GLB, all parsed by tangentkit), images through OpenImageIO.

This is the only package that imports OpenImageIO. Every write goes to a temporary name in the
destination folder and is renamed into place, so a failure never leaves a partial file behind.
Every reader checks what a header asks for against the bytes present before allocating, and every
failure is a :class:`~tangentkit.FileFormatError` with a one-line message naming the file.
"""

from __future__ import annotations

import contextlib

from pathlib import Path

import numpy as np

from .._atomic import atomic_path
from .._errors import DegenerateGeometryWarning, FileFormatError, MeshError, TangentkitError
from .._validate import warn_degenerate
from ..mesh import Mesh
from ._files import as_path, existing_file, read_bytes
from ._files import suffix_of as _suffix
from ._images import IMAGE_FORMATS, image_bits, png_bytes, read_image, read_texture, write_image

__all__ = ["load", "save", "read_image", "read_texture", "write_image", "atomic_path", "MESH_FORMATS", "IMAGE_FORMATS"]

MESH_FORMATS = (".obj", ".ply", ".stl", ".glb", ".gltf")


def load(path) -> Mesh:
    """Read a triangle mesh from OBJ, PLY, STL, glTF or GLB, keeping every vertex as stored.

    Parameters
    ----------
    path : str or Path
        A regular file; the format follows the extension.

    Returns
    -------
    Mesh
        Positions, faces and, when the file has them, normals, UVs (v up), for glTF TANGENT, vertex
        colours, parts (OBJ objects/groups/materials, glTF nodes/primitives) and the base-colour
        texture reference (OBJ ``map_Kd``, glTF ``baseColorTexture``; decoded only when used); where
        the faces' materials have different textures, all of them and each face's (``textures``,
        ``face_textures``).

    Raises
    ------
    FileFormatError
        The path is not a readable regular file, or the file is not a valid mesh of its format;
        the message names the file and the problem.

    Notes
    -----
    No vertex is merged: OBJ corners with different ``v/vt/vn`` triplets become different vertices.
    Quads are split as Blender's OBJ and PLY exporters split them (along corners 0-2 when that
    diagonal is strictly shorter, else along 1-3); larger convex polygons as a fan from their first
    corner, concave ones by ear clipping in their plane, so that no triangle leaves the polygon
    (:mod:`tangentkit.io._polygons`; Blender's exporters fill n-gons by "beauty", a different set of
    triangles over the same polygon).
    glTF UVs are stored v-down and are flipped to the library's v-up on read; node transforms are
    applied (a singular one too; normals are unit again afterwards, and a mirror flips the winding and
    TANGENT's w). Several objects in one file become one mesh, each object a part (the reading rules
    of each format are in the docstrings of ``tangentkit.io._obj``, ``_ply`` and ``_gltf``); a part
    without a name (OBJ faces before any ``o``/``g`` line) is named after the file.
    STL files have no normals (their facet normals are not read) and no shared vertices.
    Buffer files of a glTF must lie in the asset's folder.
    """
    import warnings

    path = existing_file(path)
    with warnings.catch_warnings(record=True) as said:  # the readers' warnings, said again with the file's name
        warnings.simplefilter("always", DegenerateGeometryWarning)
        mesh = _load(path)
    for warning in said:
        if issubclass(warning.category, DegenerateGeometryWarning):
            warnings.warn(f"{path.name}: {warning.message}", warning.category, stacklevel=2)
        else:
            warnings.warn_explicit(warning.message, warning.category, warning.filename, warning.lineno)
    return mesh


def _load(path: Path) -> Mesh:
    suffix = _suffix(path, MESH_FORMATS, "mesh")
    with reading(path, suffix):
        data = read_bytes(path)
        tangents, extras = None, {}
        if suffix in (".glb", ".gltf"):
            from . import _gltf

            positions, faces, normals, uvs, tangents, extras = _gltf.read(path, data)
        elif suffix == ".obj":
            from . import _obj

            positions, faces, normals, uvs, extras = _obj.read(data, path)
        elif suffix == ".ply":
            from . import _ply

            positions, faces, normals, uvs, extras = _ply.read(data)
        else:
            from . import _stl

            positions, faces, normals, uvs = _stl.read(data)
        if len(faces) == 0:
            raise FileFormatError("the file has no triangles")
        if "part_names" in extras:
            extras["part_names"] = _named(extras["part_names"], path.stem)
        mesh = Mesh(positions, faces, normals=normals, uvs=uvs, tangents=tangents, name=path.stem, **extras)
    return mesh


@contextlib.contextmanager
def reading(path: Path, suffix: str):
    """Errors while reading mesh file ``path`` as one line each, naming the file (a FileFormatError)."""
    try:
        yield
    except TangentkitError as exc:
        message = str(exc)
        raise FileFormatError(message if message.startswith(str(path)) else f"{path}: {message}") from None
    except MemoryError:
        raise FileFormatError(f"{path}: not enough memory to read this {suffix[1:].upper()} file") from None
    except Exception as exc:  # a malformed document can fail anywhere; say so in one line
        detail = " ".join(str(exc).split())[:200]
        raise FileFormatError(f"{path}: cannot read {suffix[1:].upper()} file ({type(exc).__name__}: {detail})") from None


def _named(names: tuple, stem: str) -> tuple:
    """Part names with the unnamed part ("") named after the file (``stem``, or ``stem.1``, ... if taken)."""
    if "" not in names:
        return tuple(names)
    name, number = stem, 0
    while name in names:
        number += 1
        name = f"{stem}.{number}"
    return tuple(name if n == "" else n for n in names)


def save(mesh: Mesh, path, *, normal_map=None, base_color=None, occlusion=None) -> None:
    """Write ``mesh`` to OBJ, PLY, STL, glTF or GLB, atomically.

    Parameters
    ----------
    mesh : Mesh
    path : str or Path
        The format follows the extension.
    normal_map : (h, w, 3) float array or str or Path, optional
        glTF only: a +Y tangent-space normal map (values in [0, 1]) or a PNG file, embedded as the
        material's ``normalTexture``.
    base_color : (h, w, 3 or 4) float array or str or Path, optional
        glTF only: the material's base colour texture, sRGB-encoded values in [0, 1] (the glTF rule; the
        ``color`` map of a bake from an sRGB source is that), tagged sRGB in its PNG.
    occlusion : (h, w), (h, w, 1) or (h, w, 3) float array or str or Path, optional
        glTF only: ambient occlusion in [0, 1] (1 = open, as ``bake``'s ``ao`` map), embedded as the
        material's ``occlusionTexture``. glTF reads occlusion from the R channel: a one-channel map is
        written as grey RGB (R = G = B = the value); an RGB image or a file is written as it is.

    Raises
    ------
    FileFormatError
        A value cannot be stored in the format's type: glTF and STL store float32, and positions or
        UVs beyond float32's range (3.4e38) are refused rather than written as Inf.

    Warns
    -----
    DegenerateGeometryWarning
        glTF: normals of zero length, which glTF cannot store, are written as the mesh's smooth
        vertex normals there (the README's meaning of missing normals); the warning counts them.

    Notes
    -----
    OBJ is written with 17 significant digits and PLY as float64, so both read back bit-identical.
    glTF gets POSITION, NORMAL, TEXCOORD_0 (flipped to v down), TANGENT and COLOR_0 (linear: sRGB
    colours are decoded) when the mesh has them, and uint32 indices; OBJ keeps sRGB vertex colours and
    parts (``o`` lines); PLY keeps vertex colours (sRGB: uchar when exact, else double; linear ones encoded
    to sRGB); glTF gets one node per part (named after it, each with the vertices its faces use), PLY no
    parts, and no format gets the texture
    reference. NORMAL and TANGENT's xyz are renormalized in float64 before the float32 cast
    (after dividing by their largest component, so normals of length 1e-200 or 1e200 stay finite).
    Vertices are written as they are: nothing is merged or reordered.
    """
    if not isinstance(mesh, Mesh):
        raise MeshError(f"save needs a tangentkit.Mesh, got {type(mesh).__name__}")
    suffix = _suffix(path, MESH_FORMATS, "mesh")
    path = as_path(path)
    if (normal_map is not None or base_color is not None or occlusion is not None) and suffix not in (".glb", ".gltf"):
        raise FileFormatError(f"{path}: textures can only be embedded in glTF/GLB files")
    if path.is_dir():
        raise FileFormatError(f"{path}: is a directory")
    if suffix in (".glb", ".gltf"):
        from . import _gltf

        normals = None
        if mesh.normals is not None:
            normals, zero = _gltf.unit_rows(mesh.normals)
            if zero.any():
                normals[zero] = mesh.vertex_normals()[zero]
                warn_degenerate(int(zero.sum()), "normals have zero length", "written as smooth vertex normals (glTF needs unit normals)", stacklevel=2)
        textures = gltf_textures(normal_map, base_color, occlusion)
        with atomic_path(path) as temporary:  # its own errors name the path already
            try:
                _gltf.write(mesh, temporary, binary=suffix == ".glb", normals=normals, textures=textures)
            except FileFormatError as exc:
                raise FileFormatError(f"{path}: {exc}") from None
        return
    if suffix == ".stl":
        from . import _gltf, _stl

        try:
            positions = _gltf.float32("positions", mesh.positions)
        except FileFormatError as exc:
            raise FileFormatError(f"{path}: {exc}") from None
        with atomic_path(path) as temporary:
            _stl.write(temporary, mesh, positions)
        return
    from . import _obj, _ply

    with atomic_path(path) as temporary:
        (_obj.write if suffix == ".obj" else _ply.write)(temporary, mesh)


def gltf_textures(normal_map=None, base_color=None, occlusion=None) -> list:
    """``[(material key, PNG bytes)]`` of the maps :func:`save` embeds in a glTF (see its parameters)."""
    if occlusion is not None and not isinstance(occlusion, (str, Path)):
        occlusion = _grey_rgb(occlusion)
    return [
        (key, png_bytes(image, "sRGB" if key == "baseColorTexture" else "linear"))  # glTF: base colour is sRGB
        for key, image in (("normalTexture", normal_map), ("baseColorTexture", base_color), ("occlusionTexture", occlusion))
        if image is not None
    ]


def _grey_rgb(image) -> np.ndarray:
    """An (h, w) or (h, w, 1) map as (h, w, 3) with R = G = B; (h, w, 3) as it is."""
    array = np.asarray(image)
    if array.ndim == 2:
        array = array[..., None]
    if array.ndim != 3 or array.shape[2] not in (1, 3):
        raise FileFormatError(f"occlusion must be an (h, w), (h, w, 1) or (h, w, 3) image, got shape {array.shape}")
    return np.repeat(array, 3, axis=2) if array.shape[2] == 1 else array
