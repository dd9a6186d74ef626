"""``tangentkit bench [HIGH LOW] [--quick] [--out DIR]``: the speed/accuracy trade of each stage, measured here."""

from __future__ import annotations

from pathlib import Path

from ._types import MAX_IMAGE_SIZE, count, input_file


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "bench",
        help="measure the speed/accuracy trade of each stage on this machine (or of baking your asset)",
        description=(
            "Run each stage over its settings and measure time and error: without meshes on generated scenes with "
            "closed-form answers (tangents, unwrap, bake sizes and samples, --auto, AO), with Blender, xatlas's defaults "
            "and embreex's raw ray rate as peers where installed (Blender: $TANGENTKIT_BLENDER_PYTHON or an importable "
            "bpy); with HIGH and LOW the bake's settings on that asset against a converged bake of it. Writes "
            "DIR/results.csv, DIR/error_vs_time.png, DIR/time_vs_work.png and DIR/summary.txt."
        ),
    )
    parser.add_argument("meshes", nargs="*", type=input_file, metavar="HIGH LOW", help="high-poly mesh and low-poly mesh with UVs (default: generated scenes)")
    parser.add_argument("--quick", action="store_true", help="small settings: under two minutes on 2 cores (default: the full run, several minutes)")
    parser.add_argument("--out", type=Path, default=Path("bench"), metavar="DIR", help="folder to write the results into, made when missing (default: bench)")
    parser.add_argument(
        "--size", type=count(8, MAX_IMAGE_SIZE), default=None,
        help=f"with HIGH and LOW: map size of the converged reference and the largest bake, texels (8 to {MAX_IMAGE_SIZE}; default: 256 with --quick, else 1024)",
    )
    parser.add_argument("--no-peers", action="store_true", help="skip Blender (xatlas and embreex still run: they are tangentkit's own dependencies)")
    parser.set_defaults(run=run)


def run(args) -> int:
    from .._errors import FileFormatError, OptionError
    from .. import _progress

    if len(args.meshes) not in (0, 2):
        raise OptionError(f"give both HIGH and LOW or neither, got {len(args.meshes)} mesh(es)")
    if args.size is not None and not args.meshes:
        raise OptionError("--size applies to a bench of HIGH and LOW; the generated scenes have their own sizes")
    if args.out.exists() and not args.out.is_dir():
        raise FileFormatError(f"cannot write into {args.out}: it is a file, not a folder")
    high = low = None
    if args.meshes:
        from ..io import load

        high, low = load(args.meshes[0]), load(args.meshes[1])
        if low.uvs is None:
            raise FileFormatError(f"{args.meshes[1]}: the low mesh has no UVs; unwrap it first (tangentkit unwrap {args.meshes[1]} -o LOW_UV.glb)")
    from .. import bench

    result = bench.run(high, low, quick=args.quick, out=args.out, size=args.size, peers=not args.no_peers, progress=_progress.wanted())
    chosen = ", ".join(f"{name} {setting}" for name, (setting, _, _) in result.presets.items())
    slopes = ", ".join(f"{name} {value[0]:.2f}" for name, value in result.fits.items())
    print(f"bench: {len(result.rows)} runs in {result.seconds:.1f} s; slopes: {slopes}; presets: {chosen} -> {args.out}/results.csv")
    return 0
