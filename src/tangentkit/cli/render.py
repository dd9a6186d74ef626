"""``tangentkit render MESH [--map MAP] [--texture TEX] -o OUT.png``: one Blinn-Phong picture."""

from __future__ import annotations

import argparse
import time

from ._shading_options import add_tangent_option, corner_tangents_for, up_vector, view_direction


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "render",
        help="render a mesh (optionally with a normal map and a base colour texture) to a PNG",
        description="Render MESH with the CPU Blinn-Phong renderer the check uses: Embree visibility, "
        "normal maps decoded as a MikkTSpace renderer does, mip-mapped textures.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("mesh", metavar="MESH", help="mesh file (OBJ, PLY, glTF, GLB)")
    parser.add_argument("--map", dest="normal_map", metavar="MAP", help="tangent-space normal map image")
    parser.add_argument("--texture", metavar="TEX", help="base colour texture image (multiplies the diffuse term)")
    parser.add_argument("-o", "--output", required=True, metavar="OUT", help="output picture (.png, .tif, .exr)")
    parser.add_argument("--size", type=int, default=512, help="picture width and height, pixels")
    parser.add_argument("--samples", type=int, default=2, help="samples per pixel and axis (samples^2 rays per pixel)")
    parser.add_argument("--azimuth", type=float, default=35.0, help="camera azimuth about the up axis, degrees")
    parser.add_argument("--elevation", type=float, default=20.0, help="camera elevation above the horizon, degrees")
    parser.add_argument("--fov", type=float, default=30.0, help="vertical field of view, degrees")
    parser.add_argument("--up", choices=("z", "y"), default="z", help="the mesh's up axis")
    parser.add_argument("--y", choices=("+", "-"), default="+", help="green convention of MAP: + OpenGL/glTF/Blender, - DirectX")
    parser.add_argument("--no-mipmaps", action="store_true", help="sample level 0 of the textures only")
    parser.add_argument("--toksvig", action="store_true", help="roughen the highlight where mip levels average diverging normals")
    add_tangent_option(parser)
    parser.set_defaults(run=run)


def run(args) -> int:
    import numpy as np

    from .. import io
    from ..shading import Camera, render

    started = time.perf_counter()
    mesh = io.load(args.mesh)
    normal_map = io.read_image(args.normal_map) if args.normal_map else None
    texture = io.read_image(args.texture) if args.texture else None
    direction = view_direction(args.azimuth, args.elevation, args.up)
    camera = Camera.framing(mesh, direction=direction, fov=args.fov, up=up_vector(args.up, direction))
    tangents = corner_tangents_for(mesh, args.tangents) if normal_map is not None else None
    picture = render(
        mesh,
        camera=camera,
        normal_map=normal_map,
        base_color=texture,
        tangents=tangents,
        size=args.size,
        samples=args.samples,
        y=args.y,
        mipmaps=not args.no_mipmaps,
        toksvig=args.toksvig,
    )
    io.write_image(args.output, picture.image)
    covered = float(np.mean(picture.coverage)) * 100.0
    extras = "".join(f", {name} {value}" for name, value in (("map", args.normal_map), ("texture", args.texture)) if value)
    print(
        f"render: wrote {args.output} ({args.size}x{args.size}, {args.samples ** 2} samples/pixel, {mesh.n_faces} triangles"
        f"{extras}, {covered:.0f}% of pixels covered) in {time.perf_counter() - started:.2f} s"
    )
    return 0
