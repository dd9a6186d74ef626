"""tangentkit: tangent frames (MikkTSpace, exactly) and normal-map baking with Embree.

Conventions (coordinate systems, UV origin, tangent sign, image rows) are in the README's table.
Heavy dependencies (embreex, xatlas, OpenImageIO, numba, trimesh) load when a function needs them, and
``__version__`` (importlib.metadata) when it is asked for, so ``import tangentkit`` stays fast.
"""

from __future__ import annotations

import importlib

# nothing here imports numpy: the command line installs its signal handling before the first heavy import
from ._errors import DegenerateGeometryWarning, FileFormatError, MeshError, OptionError, TangentkitError


def _version() -> str:
    # importlib.metadata costs 0.1-0.2 s to import: only when someone asks for the version
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("tangentkit")
    except PackageNotFoundError:  # running from a source tree
        return "0.0.0"

# public name -> implementation module (loaded on first use)
_LAZY = {
    "Mesh": "mesh",
    "Texture": "mesh",
    "load": "io",
    "save": "io",
    "read_image": "io",
    "write_image": "io",
    "corner_tangents": "tangents",
    "vertex_tangents": "tangents",
    "weld": "tangents",
    "plane": "surfaces",
    "uv_sphere": "surfaces",
    "cylinder": "surfaces",
    "torus": "surfaces",
    "Surface": "surfaces",
    "Plane": "surfaces",
    "UVSphere": "surfaces",
    "Cylinder": "surfaces",
    "Torus": "surfaces",
    "unwrap": "unwrapping",
    "UnwrapResult": "unwrapping",
    "RayCaster": "raycast",
    "Hits": "raycast",
    "encode_normals": "tangentspace",
    "decode_normals": "tangentspace",
    "interpolate_frames": "tangentspace",
    "rasterize_uv": "raster",
    "UVRaster": "raster",
    "bake": "bake",
    "BakedMaps": "bake",
    "bake_normal_map": "bake",
    "BakeResult": "bake",
    "dilate": "bake",
    "BakeWarning": "bake",
    "AxesWarning": "bake",
    "EmptyMapWarning": "bake",
    "render": "shading",
    "Camera": "shading",
    "Light": "shading",
    "Material": "shading",
    "Rendering": "shading",
    "check_normal_map": "check",
    "CheckResult": "check",
    "height_to_normal": "bump",
    "procedural_bump": "bump",
    "normal_mipmaps": "bump",
    "MipChain": "bump",
}

__all__ = [
    "__version__",
    "TangentkitError",
    "MeshError",
    "FileFormatError",
    "OptionError",
    "DegenerateGeometryWarning",
    *_LAZY,
]


def __getattr__(name: str):
    if name == "__version__":
        globals()[name] = value = _version()
        return value
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'tangentkit' has no attribute {name!r}")
    value = importlib.import_module(f".{module}", __name__)
    if name != module:  # tangentkit.bake is the package, which calls bake() when called
        value = getattr(value, name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(__all__)
