"""``tangentkit check HIGH LOW MAP --report DIR``: does LOW + MAP shade like HIGH? Exit 0 pass, 1 fail, 2 bad input."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from ._shading_options import add_tangent_option, corner_tangents_for
from ._types import count, distance, input_file, number


def register(subparsers) -> None:
    from .._axes import AXES

    parser = subparsers.add_parser(
        "check",
        help="check a normal map against the high mesh it was baked from (exit 0 pass, 1 fail)",
        description="Render HIGH and LOW + MAP from several views and compare the shading normals per pixel and per "
        "texel. Exit code 0 when the map passes, 1 when it fails, 2 on bad input. The last line printed is the summary.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("high", metavar="HIGH", type=input_file, help="high-poly mesh file (its normals are the truth)")
    parser.add_argument("low", metavar="LOW", type=input_file, help="low-poly mesh file with the UVs the map belongs to")
    parser.add_argument("map", metavar="MAP", type=input_file, help="normal map image (tangent space unless --space object)")
    parser.add_argument(
        "--report",
        metavar="DIR",
        type=Path,
        help="folder for the pictures and figures (created if missing): view_N.png (high | low+map | low | error heat map "
        "with its scale in degrees), texels.png (the error of every texel, same scale) and report.json (default: no report)",
    )
    parser.add_argument("--views", type=count(1, 64), default=4, help="views spread around the bounding sphere (1 to 64)")
    parser.add_argument("--size", type=count(8, 4096), default=256, help="render width and height per view, pixels (8 to 4096)")
    parser.add_argument("--samples", type=count(1, 8), default=1, help="samples per pixel and axis of the renders, samples^2 rays per pixel (1 to 8)")
    parser.add_argument("--y", choices=("+", "-"), default="+", help="green convention of a tangent-space MAP: + OpenGL/glTF/Blender, - DirectX")
    parser.add_argument("--space", choices=("tangent", "object"), default="tangent", help="what MAP holds, as tangentkit bake --space wrote it: MikkTSpace coefficients or object-space normals")
    parser.add_argument("--max-mean-angle", type=number(0.0, 180.0), default=5.0, help="largest mean normal error allowed, degrees (0 to 180)")
    parser.add_argument("--max-p95-angle", type=number(0.0, 180.0, low_open=True), default=15.0, help="largest 95th-percentile normal error allowed, degrees (above 0, up to 180); the heat maps' scale runs to twice this")
    parser.add_argument("--max-error-ratio", type=number(0.0), default=0.5, help="largest fraction of the bare low mesh's error the map may leave, a ratio >= 0")
    parser.add_argument("--max-image-difference", type=number(0.0, 1.0), default=None, help="largest mean colour difference allowed, in [0, 1] (default: not checked)")
    parser.add_argument("--front", type=distance, default=None, help="texel rays start this far above LOW, mesh units >= 0 (default: measured from how far HIGH lies outside LOW)")
    parser.add_argument("--rear", type=distance, default=None, help="texel rays reach this far below LOW, mesh units >= 0 (default: measured from how far HIGH lies inside LOW)")
    parser.add_argument(
        "--high-axes", choices=tuple(AXES), default="as-is",
        help="turn HIGH 90 degrees about x first, as tangentkit bake --high-axes does",
    )
    add_tangent_option(parser)
    parser.set_defaults(run=run)


def run(args) -> int:
    import numpy as np

    from .. import _atomic, io
    from .._errors import FileFormatError
    from .._progress import wanted
    from ..check import check_normal_map, heat_map, scale_bar

    started = time.perf_counter()
    report = args.report
    if report is not None and report.exists() and not report.is_dir():
        raise FileFormatError(f"--report {report}: exists and is not a folder")
    from .._axes import turn

    high = turn(io.load(args.high), args.high_axes)
    low = io.load(args.low)
    image = io.read_image(args.map)
    if image.shape[2] < 3:
        raise FileFormatError(f"{args.map}: a normal map needs 3 channels, the file has {image.shape[2]}")
    result = check_normal_map(
        high,
        low,
        image,
        views=args.views,
        size=args.size,
        samples=args.samples,
        y=args.y,
        space=args.space,
        tangents=corner_tangents_for(low, args.tangents, args.space),
        max_mean_angle=args.max_mean_angle,
        max_p95_angle=args.max_p95_angle,
        max_error_ratio=args.max_error_ratio,
        max_image_difference=args.max_image_difference,
        front=args.front,
        rear=args.rear,
        progress=wanted(),
    )
    if report is not None:
        _atomic.make_folders(report)
        for index, panel in enumerate(result.panels()):
            io.write_image(report / f"view_{index}.png", panel, bits=8)
        top = 2.0 * args.max_p95_angle
        texels = np.concatenate([heat_map(result.texel_angles, top), scale_bar(result.texel_angles.shape[0], top, marker=args.max_p95_angle)], axis=1)
        io.write_image(report / "texels.png", texels, bits=8)
        figures = {
            key: getattr(result, key)
            for key in ("passed", "view_mean_angle", "view_p95_angle", "plain_mean_angle", "error_ratio", "image_difference",
                        "texel_mean_angle", "texel_p95_angle", "texel_coverage", "texel_hits", "compared_pixels")
        }
        figures["reasons"] = list(result.reasons)
        figures["thresholds"] = result.thresholds
        figures["views"] = len(result.cameras)
        figures["scale_max_angle"] = top
        with io.atomic_path(report / "report.json") as temporary:  # strict JSON: a figure with no value is null
            temporary.write_text(json.dumps(_finite(figures), indent=2, allow_nan=False) + "\n")
        views = ", ".join(f"view_{index}.png" for index in range(len(result.cameras)))
        print(f"check: wrote {views}, texels.png and report.json in {report}")
    print(f"check {result.summary()} ({time.perf_counter() - started:.1f} s)")
    return 0 if result.passed else 1


def _finite(value):
    """``value`` for strict JSON: numbers as floats, NaN and Inf (a mean over no texels, the ratio to a bare low
    mesh without error) as None, in dicts and lists too."""
    import math
    import numbers

    if isinstance(value, dict):
        return {key: _finite(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(item) for item in value]
    if isinstance(value, bool) or getattr(getattr(value, "dtype", None), "kind", "") == "b":
        return bool(value)
    if isinstance(value, numbers.Integral):  # numpy's integers too
        return int(value)
    if isinstance(value, numbers.Real):
        return float(value) if math.isfinite(value) else None
    return value
