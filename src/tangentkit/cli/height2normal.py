"""``tangentkit height2normal IN -o OUT``: a tangent-space normal map from a height map or a photo."""

from __future__ import annotations

import argparse


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "height2normal",
        help="make a tangent-space normal map from a height map or photo (finite differences / Sobel)",
        description="Turn a height map (or a photo, through its luminance) into a tangent-space normal map. "
        "The surface is z = strength * height with x, y in texels: STRENGTH is height units per texel.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("input", metavar="IN", help="height map or photo (PNG, TIFF, EXR); colour images use Rec. 709 luminance")
    parser.add_argument("-o", "--output", required=True, metavar="OUT", help="output normal map image")
    parser.add_argument("--strength", type=float, default=4.0, help="height units per texel: slope of a height step of 1.0 between neighbours")
    border = parser.add_mutually_exclusive_group()
    border.add_argument("--wrap", dest="boundary", action="store_const", const="wrap", help="tiling texture: borders wrap around (default)")
    border.add_argument("--clamp", dest="boundary", action="store_const", const="clamp", help="borders repeat the edge texel")
    parser.set_defaults(boundary="wrap")
    parser.add_argument("--method", choices=("sobel", "central"), default="sobel", help="difference stencil")
    parser.add_argument("--y", choices=("+", "-"), default="+", help="green convention of OUT: + OpenGL/glTF/Blender, - DirectX")
    parser.add_argument("--bits", type=int, choices=(8, 16), default=16, help="bit depth of PNG/TIFF output")
    parser.set_defaults(run=run)


def run(args) -> int:
    import time

    from .. import io
    from ..bump import height_to_normal

    started = time.perf_counter()
    height = io.read_image(args.input)
    image = height_to_normal(height, strength=args.strength, boundary=args.boundary, method=args.method, y=args.y)
    io.write_image(args.output, image, bits=None if args.output.lower().endswith(".exr") else args.bits)
    print(
        f"height2normal: wrote {args.output} ({image.shape[1]}x{image.shape[0]}, {args.method}, strength {args.strength:g} per texel, "
        f"{args.boundary}, {args.y}Y) in {time.perf_counter() - started:.2f} s"
    )
    return 0
