"""``tangentkit unwrap IN -o OUT``: a new UV atlas with xatlas, written in any format ``save`` writes."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def register(subparsers) -> None:
    from ..unwrapping import PRESETS

    parser = subparsers.add_parser(
        "unwrap",
        help="unwrap a mesh into one UV atlas (xatlas)",
        description="Unwrap a mesh into one square UV atlas in which no texel is touched by two charts "
        "at the given padding. Faces keep their order; vertices are split only at the new seams.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("input", metavar="IN", help="mesh to unwrap (.obj, .ply, .glb, .gltf)")
    parser.add_argument("-o", "--output", metavar="OUT", required=True, help="mesh to write (.obj, .ply, .glb, .gltf)")
    parser.add_argument("--resolution", type=int, default=1024, help="atlas width and height, in texels")
    parser.add_argument("--padding", type=int, default=4, help="empty texels around each chart, in texels")
    parser.add_argument("--preset", choices=tuple(PRESETS), default="balanced", help="speed/quality trade: quality = xatlas's default chart options on the whole mesh; balanced = options by mesh size, at most half of xatlas's time at about its utilization; fast = smaller charts, lower utilization; balanced and fast chart large meshes in pieces, whose cuts are seams")
    parser.add_argument("--texels-per-unit", type=float, default=None, help="texel density in texels per mesh unit (default: the largest that fits)")
    parser.add_argument("--max-chart-area", type=float, default=None, help="largest chart as a fraction of the surface area (default: no limit)")
    parser.add_argument("--max-boundary-length", type=float, default=None, help="longest chart boundary in units of sqrt(surface area) (default: no limit)")
    parser.add_argument("--no-rotate", action="store_true", help="do not rotate charts while packing")
    parser.add_argument("--keep-uvs", action="store_true", help="keep the mesh's UV charts and only pack them anew")
    parser.set_defaults(run=run)


def run(args) -> int:
    from .. import io
    from .._errors import FileFormatError
    from ..unwrapping import unwrap

    output = Path(args.output)
    if output.suffix.lower() not in io.MESH_FORMATS:
        raise FileFormatError(f"{output}: unsupported mesh format {output.suffix.lower() or '(no extension)'!r}; use one of {', '.join(io.MESH_FORMATS)}")
    mesh = io.load(args.input)
    result = unwrap(
        mesh,
        resolution=args.resolution,
        padding=args.padding,
        texels_per_unit=args.texels_per_unit,
        max_chart_area=args.max_chart_area,
        max_boundary_length=args.max_boundary_length,
        rotate=not args.no_rotate,
        keep_uvs=args.keep_uvs,
        preset=args.preset,
        progress=sys.stderr.isatty(),
    )
    io.save(result.mesh, output)
    print(f"unwrap: {result.summary()} -> {output}")
    return 0
