"""``tangentkit batch MANIFEST|DIR [--workers N | --scheduler ADDRESS] [--out DIR]``: many bakes on Dask."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from ._types import MAX_IMAGE_SIZE, count

MAX_WORKERS = 256
MAX_RETRIES = 10


def register(subparsers) -> None:
    from .bake import MAX_PADDING, MAX_SAMPLES, map_names

    parser = subparsers.add_parser(
        "batch",
        help="bake many high/low pairs (a manifest or a folder) on a Dask cluster, skipping what is up to date",
        description=(
            "Run many bakes on Dask. SOURCE is a manifest (.toml or .json: [defaults] and [[jobs]] with high, low, "
            "output and any option of tangentkit bake, plus tiles) or a folder, in which every NAME_high.* is baked "
            "onto the NAME_low.* beside it into NAME_{map}.png. Each job writes what tangentkit bake with the same "
            "options writes; a job whose outputs are complete and made from the same inputs and options is skipped; "
            "a job that fails is retried, then reported, while the others go on. Exit 0 when every job is done or "
            "skipped, 1 when some failed, 2 for a bad manifest."
        ),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("source", metavar="MANIFEST|DIR", type=Path, help="manifest (.toml, .json) or folder of NAME_high.* / NAME_low.* meshes")
    where = parser.add_mutually_exclusive_group()
    where.add_argument(
        "--workers", type=count(1, MAX_WORKERS), default=None,
        help=f"worker processes of the LocalCluster started on this machine, one thread each (1 to {MAX_WORKERS}; default: one per core, {os.cpu_count()} here)",
    )
    where.add_argument("--scheduler", metavar="ADDRESS", default=None, help="run on the Dask cluster of this scheduler, e.g. tcp://host:8786 (default: a LocalCluster)")
    parser.add_argument("--out", type=Path, default=None, help="folder for the outputs, made if missing (default: beside the pairs, or the manifest's folder)")
    parser.add_argument(
        "--retries", type=count(0, MAX_RETRIES), default=2,
        help=f"times a failed job (an error, or its worker died) is run again before it is reported (0 to {MAX_RETRIES})",
    )
    defaults = parser.add_argument_group("job defaults", "under a manifest's own [defaults]; every job of a folder uses them")
    defaults.add_argument("--size", type=count(1, MAX_IMAGE_SIZE), default=None, help=f"map width and height, texels (1 to {MAX_IMAGE_SIZE}; default: 1024 for a folder)")
    defaults.add_argument("--maps", type=map_names, default=None, help="comma-separated maps to bake (default: normal)")
    defaults.add_argument("--samples", type=count(1, MAX_SAMPLES), default=None, help=f"samples per texel and axis (1 to {MAX_SAMPLES}; default: 1)")
    defaults.add_argument("--padding", type=count(0, MAX_PADDING), default=None, help=f"texels to grow each UV chart by (0 to {MAX_PADDING}; default: 16)")
    defaults.add_argument("--bits", type=int, choices=(8, 16), default=None, help="bit depth of PNG and TIFF maps, bits per channel (default: 16)")
    defaults.add_argument("--tiles", type=count(1, 64), default=None, help="cut each map into TILES x TILES tasks, for maps too big for one worker (1 to 64; default: 1)")
    parser.set_defaults(run=run)


def _table(outcomes) -> str:
    rows = [("job", "status", "time s", "detail")] + [(o.name, o.status, f"{o.seconds:.2f}", o.detail) for o in outcomes]
    widths = [max(len(r[i]) for r in rows) for i in range(3)]
    return "\n".join(f"{r[0]:<{widths[0]}}  {r[1]:<{widths[1]}}  {r[2]:>{widths[2]}}  {r[3]}".rstrip() for r in rows)


def run(args) -> int:
    from .. import _atomic, _progress
    from .._errors import FileFormatError
    from ..batch import pair_folder, read_manifest, run_jobs

    defaults = {key: getattr(args, key) for key in ("size", "maps", "samples", "padding", "bits", "tiles") if getattr(args, key) is not None}
    if "maps" in defaults:
        defaults["maps"] = list(defaults["maps"])
    if not args.source.exists():
        raise FileFormatError(f"{args.source}: no such file or folder")
    if args.out is not None:
        if args.out.exists() and not args.out.is_dir():
            raise FileFormatError(f"--out {args.out}: is a file, not a folder")
        _atomic.make_folders(args.out)
    if args.source.is_dir():
        jobs = pair_folder(args.source, out=args.out, defaults={"size": 1024, **defaults})
    else:
        jobs = read_manifest(args.source, out=args.out, defaults=defaults)

    texels = [0]
    with _progress.progress(len(jobs), "batch", enabled=_progress.wanted(), unit="job") as bar:

        def report(outcome) -> None:
            texels[0] += outcome.texels
            bar.update(1)
            bar.set_postfix_str(f"{texels[0] / 1e6:.1f} Mtexels")

        outcomes, where, seconds = run_jobs(jobs, scheduler=args.scheduler, workers=args.workers, retries=args.retries, on_outcome=report)
    print(_table(outcomes))
    for outcome in outcomes:
        for warning in outcome.warnings:
            sys.stderr.write(f"tangentkit batch: warning: job {outcome.name!r}: {warning}\n")
        if outcome.status == "failed":
            sys.stderr.write(f"tangentkit batch: error: job {outcome.name!r}: {outcome.detail}\n")
    counts = {status: sum(o.status == status for o in outcomes) for status in ("done", "skipped", "failed")}
    print(
        f"batch of {len(jobs)} jobs: {counts['done']} done, {counts['skipped']} skipped, {counts['failed']} failed, "
        f"{texels[0]} texels, {seconds:.2f} s ({where})"
    )
    return 1 if counts["failed"] else 0
