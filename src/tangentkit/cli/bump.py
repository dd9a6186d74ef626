"""``tangentkit bump MESH -o OUT.png --size N --depth A --width B``: a procedural bump baked to a normal map."""

from __future__ import annotations

import argparse

from ._shading_options import add_tangent_option, corner_tangents_for


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "bump",
        help="bake the procedural bump N + a*sin(b*p) into a tangent-space normal map of the mesh's UVs",
        description="Perturb MESH's normals by N + depth * sin(width * p) per component (p = object-space position) "
        "and bake the result into a tangent-space normal map of its UVs.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("mesh", metavar="MESH", help="mesh file with UVs (OBJ, PLY, glTF, GLB)")
    parser.add_argument("-o", "--output", required=True, metavar="OUT", help="output normal map image")
    parser.add_argument("--size", type=int, default=1024, help="map width and height, texels")
    parser.add_argument("--depth", type=float, default=0.2, help="amplitude a added to the unit normal (dimensionless)")
    parser.add_argument("--width", type=float, default=10.0, help="angular frequency b, radians per mesh unit (period 2*pi/b)")
    parser.add_argument("--samples", type=int, default=2, help="samples per texel and axis")
    parser.add_argument("--padding", type=int, default=4, help="texels to grow each UV chart by")
    parser.add_argument("--y", choices=("+", "-"), default="+", help="green convention of OUT: + OpenGL/glTF/Blender, - DirectX")
    parser.add_argument("--bits", type=int, choices=(8, 16), default=16, help="bit depth of PNG/TIFF output")
    add_tangent_option(parser)
    parser.set_defaults(run=run)


def run(args) -> int:
    import time

    from .. import io
    from ..bump import procedural_bump

    started = time.perf_counter()
    mesh = io.load(args.mesh)
    image = procedural_bump(
        mesh,
        size=args.size,
        depth=args.depth,
        width=args.width,
        tangents=corner_tangents_for(mesh, args.tangents),
        y=args.y,
        samples=args.samples,
        padding=args.padding,
    )
    io.write_image(args.output, image, bits=None if args.output.lower().endswith(".exr") else args.bits)
    print(
        f"bump: wrote {args.output} ({args.size}x{args.size}, depth {args.depth:g}, width {args.width:g} rad/unit, "
        f"{mesh.n_faces} triangles) in {time.perf_counter() - started:.2f} s"
    )
    return 0
