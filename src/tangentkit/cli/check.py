"""``tangentkit check HIGH LOW MAP --report DIR``: does LOW + MAP shade like HIGH? Exit 0 pass, 1 fail, 2 bad input."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from ._shading_options import add_tangent_option, corner_tangents_for


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "check",
        help="check a tangent-space normal map against the high mesh it was baked from (exit 0 pass, 1 fail)",
        description="Render HIGH and LOW + MAP from several views and compare the shading normals per pixel and per "
        "texel. Exit code 0 when the map passes, 1 when it fails, 2 on bad input. The last line printed is the summary.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("high", metavar="HIGH", help="high-poly mesh file (its normals are the truth)")
    parser.add_argument("low", metavar="LOW", help="low-poly mesh file with the UVs the map belongs to")
    parser.add_argument("map", metavar="MAP", help="tangent-space normal map image")
    parser.add_argument("--report", metavar="DIR", help="folder for the pictures (created if missing): view_N.png = high | low+map | low | error heat map")
    parser.add_argument("--views", type=int, default=4, help="views spread around the bounding sphere")
    parser.add_argument("--size", type=int, default=256, help="render width and height per view, pixels")
    parser.add_argument("--samples", type=int, default=1, help="samples per pixel and axis of the renders (samples^2 rays per pixel)")
    parser.add_argument("--y", choices=("+", "-"), default="+", help="green convention of MAP: + OpenGL/glTF/Blender, - DirectX")
    parser.add_argument("--max-mean-angle", type=float, default=5.0, help="largest mean normal error allowed, degrees")
    parser.add_argument("--max-p95-angle", type=float, default=15.0, help="largest 95th-percentile normal error allowed, degrees")
    parser.add_argument("--max-error-ratio", type=float, default=0.5, help="largest fraction of the bare low mesh's error the map may leave (ratio)")
    parser.add_argument("--max-image-difference", type=float, default=None, help="largest mean colour difference allowed, in [0, 1] (default: not checked)")
    parser.add_argument("--front", type=float, default=None, help="texel rays start this far above LOW, mesh units (default: measured from how far HIGH lies outside LOW)")
    parser.add_argument("--rear", type=float, default=None, help="texel rays reach this far below LOW, mesh units (default: measured from how far HIGH lies inside LOW)")
    add_tangent_option(parser)
    parser.set_defaults(run=run)


def run(args) -> int:
    import numpy as np

    from .. import io
    from .._errors import FileFormatError
    from ..check import check_normal_map, heat_map, scale_bar

    started = time.perf_counter()
    high = io.load(args.high)
    low = io.load(args.low)
    image = io.read_image(args.map)
    if image.shape[2] < 3:
        raise FileFormatError(f"{args.map}: a normal map needs 3 channels, the file has {image.shape[2]}")
    report = Path(args.report) if args.report else None
    if report is not None:
        if report.exists() and not report.is_dir():
            raise FileFormatError(f"--report {report}: exists and is not a folder")
        report.mkdir(parents=True, exist_ok=True)
    result = check_normal_map(
        high,
        low,
        image,
        views=args.views,
        size=args.size,
        samples=args.samples,
        y=args.y,
        tangents=corner_tangents_for(low, args.tangents),
        max_mean_angle=args.max_mean_angle,
        max_p95_angle=args.max_p95_angle,
        max_error_ratio=args.max_error_ratio,
        max_image_difference=args.max_image_difference,
        front=args.front,
        rear=args.rear,
    )
    if report is not None:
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
        with io.atomic_path(report / "report.json") as temporary:
            temporary.write_text(json.dumps(figures, indent=2, default=float) + "\n")
        for index in range(len(result.cameras)):
            print(f"check: wrote {report / f'view_{index}.png'}")
    print(f"check {result.summary()} ({time.perf_counter() - started:.1f} s)")
    return 0 if result.passed else 1
