"""``tangentkit bump MESH -o OUT.png --size N --depth A --width B``: a procedural bump baked to a normal map."""

from __future__ import annotations

import argparse

from pathlib import Path

from ._shading_options import add_tangent_option, corner_tangents_for
from ._types import MAX_IMAGE_SIZE, count, input_file, number


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "bump",
        help="bake the procedural bump N + a*sin(b*p) into a tangent-space normal map of the mesh's UVs",
        description="Perturb MESH's normals to normalize(N + depth * sin(width * p)), per component, with p the "
        "object-space position, and bake the result into a tangent-space normal map of its UVs. WIDTH is an angular "
        "frequency: the bumps repeat every 2*pi/WIDTH mesh units along each axis (--width 10 on a mesh 1 unit across: "
        "about 1.6 bumps per axis).",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("mesh", metavar="MESH", type=input_file, help="mesh file with UVs (OBJ, PLY, glTF, GLB)")
    parser.add_argument("-o", "--output", required=True, type=Path, metavar="OUT", help="output normal map image (.png, .tif, .tga, .jpg, .exr)")
    parser.add_argument("--size", type=count(1, MAX_IMAGE_SIZE), default=1024, help=f"map width and height, texels (1 to {MAX_IMAGE_SIZE})")
    parser.add_argument("--depth", type=number(0.0, 1e6), default=0.2, help="amplitude added to the unit normal, dimensionless, 0 to 1e6 (0.2 tilts by up to about 11 degrees per axis)")
    parser.add_argument("--width", type=number(0.0, 1e6, low_open=True), default=10.0, help="angular frequency of the bumps, radians per mesh unit (period 2*pi/WIDTH mesh units), above 0 up to 1e6")
    parser.add_argument("--samples", type=count(1, 16), default=2, help="samples per texel and axis, samples^2 per texel (1 to 16)")
    parser.add_argument("--padding", type=count(0, 1024), default=4, help="texels to grow each UV chart by (0 to 1024)")
    parser.add_argument("--y", choices=("+", "-"), default="+", help="green convention of OUT: + OpenGL/glTF/Blender, - DirectX")
    parser.add_argument("--bits", type=int, choices=(8, 16), default=None, help="bit depth of PNG and TIFF output, bits per channel (default: 16; TGA and JPEG are 8 bit, EXR is float)")
    add_tangent_option(parser)
    parser.set_defaults(run=run)


def run(args) -> int:
    import time
    import warnings

    from .. import io
    from .._errors import MeshError, OptionError
    from .._progress import wanted
    from ..bump import procedural_bump
    from ..bake.api import EmptyMapWarning

    started = time.perf_counter()
    bits = io.image_bits(args.output, None if args.output.suffix.lower() == ".exr" else args.bits)  # before any work
    mesh = io.load(args.mesh)
    if mesh.uvs is None:
        raise MeshError(f"{args.mesh} has no UVs; a normal map needs them (make them with `tangentkit unwrap {args.mesh} -o WITH_UVS.glb`)")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        image = procedural_bump(
            mesh,
            size=args.size,
            depth=args.depth,
            width=args.width,
            tangents=corner_tangents_for(mesh, args.tangents),
            y=args.y,
            samples=args.samples,
            padding=args.padding,
            progress=wanted(),
        )
    for warning in caught:
        if isinstance(warning.message, EmptyMapWarning):  # a flat map and nothing else: refused, as tangentkit bake refuses one
            raise OptionError(f"{args.mesh.name}: {warning.message.where}; nothing written")
        warnings.warn_explicit(warning.message, warning.category, warning.filename, warning.lineno)
    io.write_image(args.output, image, bits=bits)
    print(
        f"bump: wrote {args.output} ({args.size}x{args.size}, depth {args.depth:g}, width {args.width:g} rad/unit, "
        f"{mesh.n_faces} triangles) in {time.perf_counter() - started:.2f} s"
    )
    return 0
