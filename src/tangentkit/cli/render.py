"""``tangentkit render MESH [--map MAP] [--texture TEX] -o OUT.png``: one Blinn-Phong picture."""

from __future__ import annotations

import argparse
import json
import struct
import time
from pathlib import Path

from ._shading_options import add_tangent_option, corner_tangents_for, up_vector, view_direction
from ._types import MAX_IMAGE_SIZE, count, distinct_outputs, input_file, number

# the up axis --up auto assumes for a file format: glTF says +Y up; Blender's, Maya's and ZBrush's OBJ
# exporters write Y up by default; PLY has no convention (scanners and Blender's PLY exporter write Z up)
AUTO_UP = {".glb": "y", ".gltf": "y", ".obj": "y", ".ply": "z"}


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "render",
        help="render a mesh (optionally with a normal map and a base colour texture) to a PNG",
        description="Render MESH with the CPU Blinn-Phong renderer the check uses: Embree visibility, "
        "normal maps decoded as a MikkTSpace renderer does, mip-mapped textures. A GLB/glTF whose material "
        "has a normal texture is rendered with it unless --map or --no-map is given, and a mesh with a base-colour "
        "texture (glTF baseColorTexture, OBJ map_Kd) with it unless --texture or --no-texture is given. The camera looks at the "
        "mesh's bounding sphere from AZIMUTH/ELEVATION about the up axis and frames it.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("mesh", metavar="MESH", type=input_file, help="mesh file (OBJ, PLY, glTF, GLB)")
    parser.add_argument("--map", dest="normal_map", metavar="MAP", type=input_file, help="normal map image, tangent space unless --space object (default: the GLB's own normal texture, if any)")
    parser.add_argument("--no-map", action="store_true", help="ignore the normal texture embedded in a GLB/glTF")
    parser.add_argument("--texture", metavar="TEX", type=input_file, help="base colour texture image, multiplies the diffuse term (default: the mesh's own base-colour texture, glTF baseColorTexture or OBJ map_Kd, if any)")
    parser.add_argument("--no-texture", action="store_true", help="ignore the mesh's own base-colour texture")
    parser.add_argument("-o", "--output", required=True, type=Path, metavar="OUT", help="output picture (.png, .tif, .exr)")
    parser.add_argument("--size", type=count(1, MAX_IMAGE_SIZE), default=512, help=f"picture width and height, pixels (1 to {MAX_IMAGE_SIZE})")
    parser.add_argument("--samples", type=count(1, 16), default=2, help="samples per pixel and axis, samples^2 rays per pixel (1 to 16)")
    parser.add_argument("--azimuth", type=number(-360.0, 360.0), default=35.0, help="camera azimuth about the up axis, degrees from +x (z up) or +z (y up), -360 to 360")
    parser.add_argument("--elevation", type=number(-90.0, 90.0), default=20.0, help="camera elevation above the horizon, degrees, -90 to 90")
    parser.add_argument("--fov", type=number(0.0, 180.0, low_open=True, high_open=True), default=30.0, help="vertical field of view, degrees, between 0 and 180 (exclusive)")
    parser.add_argument(
        "--up",
        choices=("auto", "z", "y"),
        default="auto",
        help="the mesh's up axis; auto: y for glTF/GLB (the glTF rule) and OBJ (what Blender, Maya and ZBrush export), z for PLY and STL",
    )
    parser.add_argument("--y", choices=("+", "-"), default="+", help="green convention of a tangent-space MAP: + OpenGL/glTF/Blender, - DirectX")
    parser.add_argument("--space", choices=("tangent", "object"), default="tangent", help="what MAP holds, as tangentkit bake --space wrote it: MikkTSpace coefficients or object-space normals (a glTF normal texture is tangent space)")
    parser.add_argument("--no-mipmaps", action="store_true", help="sample level 0 of the textures only (default: trilinear mip-mapping)")
    parser.add_argument("--toksvig", action="store_true", help="roughen the highlight where mip levels average diverging normals (default: off)")
    add_tangent_option(parser)
    parser.set_defaults(run=run)


def embedded_normal_map(path: Path):
    """The normal texture of a GLB/glTF's first material that has one, as a float image; None if none.

    Only PNG and JPEG images stored in the file (GLB buffer or data URI) or beside it are read.
    """
    import base64
    import os
    import tempfile

    from .. import io
    from .._errors import FileFormatError

    if path.suffix.lower() not in (".glb", ".gltf"):
        return None
    data = path.read_bytes()
    binary = b""
    try:
        if path.suffix.lower() == ".glb":
            (length,) = struct.unpack_from("<I", data, 12)
            document = json.loads(data[20 : 20 + length])
            at = 20 + length
            if at + 8 <= len(data):
                (blength,) = struct.unpack_from("<I", data, at)
                binary = data[at + 8 : at + 8 + blength]
        else:
            document = json.loads(data)
        materials = [m for m in document.get("materials", []) if "normalTexture" in m]
        if not materials:
            return None
        texture = document["textures"][materials[0]["normalTexture"]["index"]]
        image = document["images"][texture["source"]]
        if "bufferView" in image:
            view = document["bufferViews"][image["bufferView"]]
            buffer = document["buffers"][view["buffer"]]
            if "uri" in buffer:
                raise FileFormatError("a normal texture in an external buffer is not read; give it with --map")
            start = view.get("byteOffset", 0)
            payload = binary[start : start + view["byteLength"]]
        elif image.get("uri", "").startswith("data:"):
            payload = base64.b64decode(image["uri"].split(",", 1)[1])
        else:
            return io.read_image(path.parent / image["uri"])
    except (KeyError, IndexError, TypeError, ValueError, struct.error) as exc:
        if isinstance(exc, FileFormatError):
            raise FileFormatError(f"{path}: {exc}") from None
        raise FileFormatError(f"{path}: cannot read its normal texture ({type(exc).__name__}: {exc}); give the map with --map or use --no-map") from None
    suffix = ".png" if payload[:8] == b"\x89PNG\r\n\x1a\n" else ".jpg"
    handle, name = tempfile.mkstemp(suffix=suffix)
    try:
        with os.fdopen(handle, "wb") as file:
            file.write(payload)
        return io.read_image(name)
    except FileFormatError:
        raise FileFormatError(f"{path}: its normal texture is not a readable image; give the map with --map or use --no-map") from None
    finally:
        os.unlink(name)


def run(args) -> int:
    import numpy as np

    from .. import io
    from .._progress import wanted
    from ..shading import Camera, render

    started = time.perf_counter()
    io._suffix(args.output, io.IMAGE_FORMATS, "image")
    distinct_outputs(output=args.output)
    mesh = io.load(args.mesh)
    normal_map, source = None, None
    if args.normal_map:
        normal_map, source = io.read_image(args.normal_map), str(args.normal_map)
    elif not args.no_map:
        normal_map = embedded_normal_map(args.mesh)
        source = f"the normal texture in {args.mesh.name}" if normal_map is not None else None
        if normal_map is not None and args.space == "object":
            from .._errors import OptionError

            raise OptionError(f"--space object: {source} is tangent space (glTF's rule); give an object-space map with --map, or use --no-map")
    if args.space == "object" and source is not None:
        source += " (object space)"
    if normal_map is not None and mesh.uvs is None:
        from .._errors import MeshError

        raise MeshError(f"{args.mesh} has no UVs, so the normal map {source} cannot be applied (use --no-map)")
    texture, texture_source = (io.read_image(args.texture), str(args.texture)) if args.texture else (None, None)
    if texture is None and not args.no_texture and mesh.texture is not None and mesh.uvs is not None:
        from .._errors import FileFormatError

        try:
            if len(mesh.textures) > 1:  # texture pages: each face its own material's
                texture = [io.read_texture(page)[0] for page in mesh.textures]
            else:
                texture = io.read_texture(mesh.texture)[0]  # its stored values, as --texture takes a file's
        except FileFormatError as exc:
            raise FileFormatError(f"{args.mesh.name}: its base-colour texture cannot be read ({exc}); give one with --texture or use --no-texture") from None
        texture_source = f"the base-colour texture of {args.mesh.name}" if len(mesh.textures) < 2 else f"the {len(mesh.textures)} base-colour textures of {args.mesh.name}"
    up = AUTO_UP.get(args.mesh.suffix.lower(), "z") if args.up == "auto" else args.up
    direction = view_direction(args.azimuth, args.elevation, up)
    camera = Camera.framing(mesh, direction=direction, fov=args.fov, up=up_vector(up, direction))
    tangents = corner_tangents_for(mesh, args.tangents, args.space) if normal_map is not None else None
    picture = render(
        mesh,
        camera=camera,
        normal_map=normal_map,
        base_color=texture,
        tangents=tangents,
        size=args.size,
        samples=args.samples,
        y=args.y,
        space=args.space,
        mipmaps=not args.no_mipmaps,
        toksvig=args.toksvig,
        progress=wanted(),
    )
    io.write_image(args.output, picture.image)
    covered = float(np.mean(picture.coverage)) * 100.0
    extras = "".join(f", {name} {value}" for name, value in (("map", source), ("texture", texture_source)) if value)
    print(
        f"render: wrote {args.output} ({args.size}x{args.size}, {args.samples ** 2} samples/pixel, {mesh.n_faces} triangles, {up} up"
        f"{extras}, {covered:.0f}% of pixels covered) in {time.perf_counter() - started:.2f} s"
    )
    return 0
