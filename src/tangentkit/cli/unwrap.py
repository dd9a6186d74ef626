"""``tangentkit unwrap IN -o OUT``: a new UV atlas, written in any format ``save`` writes."""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path


def register(subparsers) -> None:
    from ..unwrapping import LARGEST_PADDING, LARGEST_RESOLUTION, PRESETS

    parser = subparsers.add_parser(
        "unwrap",
        help="unwrap a mesh into one UV atlas",
        description="Unwrap a mesh into one square UV atlas in which no texel is touched by two charts "
        "at the given padding. Faces keep their order and their parts (OBJ objects, glTF nodes: bake groups' X_low "
        "names; a glTF/GLB output has one node per part); vertices are split only at the new seams, keeping their normals "
        "and colours. A mesh "
        "without normals gets smooth normals welded by position (the ones every other command computes), "
        "written with the output so the next command sees them.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("input", metavar="IN", help="mesh to unwrap (.obj, .ply, .stl, .glb, .gltf)")
    parser.add_argument("-o", "--output", metavar="OUT", required=True, help="mesh to write with its UVs (.obj, .ply, .glb, .gltf; STL stores no UVs)")
    parser.add_argument(
        "--resolution", type=int, default=1024,
        help=f"atlas width and height, in texels, 1 to {LARGEST_RESOLUTION} (the packer's bitmaps of a larger atlas need gigabytes)",
    )
    parser.add_argument(
        "--padding", type=int, default=4,
        help=f"empty texels kept around each chart, in texels, 0 to {LARGEST_PADDING} and at most (resolution - 1) / 2",
    )
    parser.add_argument(
        "--preset", choices=tuple(PRESETS), default="balanced",
        help="how charts are made and packed: balanced = tangentkit's normal-cone charts (55 degrees) with a conformal "
        "map each, packed by tangentkit's skyline packer and then into the gaps it leaves, fewer seams than xatlas in a "
        "fraction of its time; fast = cones of 60 degrees projected flat, a shorter search; quality = xatlas's own charts, packed by xatlas with its "
        "longest search",
    )
    parser.add_argument(
        "--texels-per-unit", type=float, default=None,
        help="texel density, in texels per mesh unit of length (default: the largest at which the charts fit)",
    )
    parser.add_argument(
        "--max-chart-area", type=float, default=None,
        help="largest chart, as a fraction (0, 1] of the surface area; charts are then xatlas's (default: no limit)",
    )
    parser.add_argument(
        "--max-boundary-length", type=float, default=None,
        help="longest chart boundary, in units of sqrt(surface area); charts are then xatlas's (default: no limit)",
    )
    parser.add_argument("--no-rotate", action="store_true", help="do not rotate charts while packing (default: rotate them)")
    parser.add_argument("--keep-uvs", action="store_true", help="keep the mesh's UV charts and only pack them anew (default: new charts)")
    parser.add_argument(
        "--layout", metavar="LAYOUT.png", default=None,
        help="also write a picture of the UV layout (.png, .tif, .exr): charts in flat colours, triangles' wire, "
        "at the atlas resolution up to 4096 pixels (default: no picture)",
    )
    parser.set_defaults(run=run)


def run(args) -> int:
    from .. import io
    from .._errors import FileFormatError, OptionError
    from .._validate import DegenerateGeometryWarning
    from ..unwrapping import check_atlas_size, unwrap

    # every option and output path is checked before the mesh is read
    output = Path(args.output)
    with_uvs = [suffix for suffix in io.MESH_FORMATS if suffix != ".stl"]  # an STL would keep nothing of the unwrap
    if output.suffix.lower() not in with_uvs:
        kind = "STL stores no UVs" if output.suffix.lower() == ".stl" else f"unsupported mesh format {output.suffix.lower() or '(no extension)'!r}"
        raise FileFormatError(f"{output}: {kind}; use one of {', '.join(with_uvs)}")
    check_atlas_size(args.resolution, args.padding, what=("--resolution", "--padding"))
    layout = None if args.layout is None else Path(args.layout)
    if layout is not None:
        if layout.suffix.lower() not in io.IMAGE_FORMATS:
            raise FileFormatError(f"--layout {layout}: unsupported image format {layout.suffix.lower() or '(no extension)'!r}; use one of {', '.join(io.IMAGE_FORMATS)}")
        if layout.resolve() == output.resolve():
            raise OptionError(f"--layout {layout} is the output mesh's path too; give it a path of its own")
    mesh = io.load(args.input)
    note = ""
    if mesh.normals is None:
        mesh = mesh.with_normals()
        note = ", smooth normals computed"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", DegenerateGeometryWarning)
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
    for warning in caught:
        sys.stderr.write(f"tangentkit unwrap: warning: {warning.message}\n")
    picture = None
    if layout is not None:
        from .._layout import LARGEST_LAYOUT, layout_image

        picture = layout_image(result.mesh.uvs, result.mesh.faces, result.face_charts, min(args.resolution, LARGEST_LAYOUT))
    io.save(result.mesh, output)
    if picture is not None:
        try:
            io.write_image(layout, picture, bits=None if layout.suffix.lower() == ".exr" else 8)
        except BaseException:
            output.unlink(missing_ok=True)  # no partial output: the mesh goes with the picture that failed
            raise
    print(f"unwrap: {result.summary()}{note} -> {output}" + (f", layout {layout}" if layout is not None else ""))
    return 0
