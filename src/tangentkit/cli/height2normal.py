"""``tangentkit height2normal IN -o OUT``: a tangent-space normal map from a height map or a photo."""

from __future__ import annotations

import argparse
from pathlib import Path

from ._types import input_file, number


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "height2normal",
        help="make a tangent-space normal map from a height map or photo (finite differences / Sobel)",
        description="Turn a height map (or a photo, through its luminance) into a tangent-space normal map. "
        "The surface is z = strength * height with x, y in texels: STRENGTH is height units per texel.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("input", metavar="IN", type=input_file, help="height map or photo (PNG, TIFF, EXR); colour images use Rec. 709 luminance")
    parser.add_argument("-o", "--output", required=True, type=Path, metavar="OUT", help="output normal map image (.png, .tif, .tga, .jpg, .exr)")
    parser.add_argument("--strength", type=number(-1e6, 1e6), default=4.0, help="height units per texel: the slope of a height step of 1.0 between neighbours, -1e6 to 1e6 (negative inverts the relief)")
    border = parser.add_mutually_exclusive_group()
    # store_const options show no "(default: ...)": the help says which one is the default
    border.add_argument("--wrap", dest="boundary", action="store_const", const="wrap", default=None, help="tiling texture: borders wrap around (the default)")
    border.add_argument("--clamp", dest="boundary", action="store_const", const="clamp", default=None, help="borders repeat the edge texel (default: --wrap)")
    parser.add_argument("--method", choices=("sobel", "central"), default="sobel", help="difference stencil")
    parser.add_argument("--y", choices=("+", "-"), default="+", help="green convention of OUT: + OpenGL/glTF/Blender, - DirectX")
    parser.add_argument("--bits", type=int, choices=(8, 16), default=None, help="bit depth of PNG and TIFF output, bits per channel (default: 16; TGA and JPEG are 8 bit, EXR is float)")
    parser.set_defaults(run=run)


def run(args) -> int:
    import time

    from .. import io
    from ..bump import height_to_normal

    started = time.perf_counter()
    bits = io.image_bits(args.output, None if args.output.suffix.lower() == ".exr" else args.bits)  # before any work
    args.boundary = args.boundary or "wrap"
    height = io.read_image(args.input)
    image = height_to_normal(height, strength=args.strength, boundary=args.boundary, method=args.method, y=args.y)
    io.write_image(args.output, image, bits=bits)
    print(
        f"height2normal: wrote {args.output} ({image.shape[1]}x{image.shape[0]}, {args.method}, strength {args.strength:g} per texel, "
        f"{args.boundary}, {args.y}Y) in {time.perf_counter() - started:.2f} s"
    )
    return 0
