"""Batch baking: jobs per minute of ``tangentkit batch`` against one process per job, and tiles of one big map.

Usage: ``python benchmarks/batch.py [--pairs 20 --size 512 --runs 1 --tile-size 8192 --skip-tiles --skip-blender]``

Jobs: ``--pairs`` small pairs of generated files (a bumped torus, 14,400 triangles, PLY, onto a 1,024-triangle
torus with UVs, OBJ; each pair its own bump height and count), each baked into a ``--size`` normal map, 16-bit
PNG. Whole processes, wall clock, from start to the last file written, each run into a fresh folder (so
nothing is skipped):

* ``tangentkit batch DIR --workers N`` for N = 1 and 2 (a LocalCluster of N worker processes; its start,
  every worker's import of tangentkit and the cluster's shutdown included);
* one ``tangentkit bake`` process per job, one after the other;
* one Blender process per job, one after the other (``benchmarks/_blender_cli.py bake``: import both
  meshes, Cycles bake type NORMAL selected to active, one sample, margin 16, 16-bit PNG; Blender's Python
  from ``$TANGENTKIT_BLENDER_PYTHON``), cage extrusion 0.08 (the bumps reach 0.035 past the low surface).

Then a rerun of the 2-worker batch on its own outputs (every job skipped). The batch's maps are compared
byte for byte (decoded) with the single ``tangentkit bake`` runs'.

Tiles: one ``--tile-size`` normal map of a 518,400-triangle bumped torus onto the 1,024-triangle torus,
``tangentkit.bake(..., tiles=T, executor=client)`` on a LocalCluster of 1 and 2 worker processes, one thread
each, T = 1, 2 (2 x 2 tiles) and 4 (4 x 4); kernels warm, and every bake includes what a cluster bake
costs: each worker unpickles the bake's context (sent once per bake, not per tile) and builds its own
Embree scene of the high mesh at its first tile, and each tile rasterizes, casts and pads its own texels
(with a halo for the padding) and sends back only their finished values; the in-process threaded bake of
the same map (scene built beforehand) beside them; every tiled map checked equal to the untiled one. Both
clusters run side by side and the modes alternate within each run; beside each row, the machine's 1-minute
load average at the end of each of its runs (2 cores: above 2, other work shared them).
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from cli import run  # noqa: E402  (one process timer for both whole-process benchmarks)

HERE = Path(__file__).parent
BLENDER = os.environ.get("TANGENTKIT_BLENDER_PYTHON", "/work/bpy-venv/bin/python")
TANGENTKIT = str(Path(sys.executable).with_name("tangentkit"))
EXTRUSION = "0.08"


def make_pairs(folder: Path, count: int) -> list[str]:
    import tangentkit as tk
    from tangentkit.scenes import bumped_torus

    names = []
    for i in range(count):
        scene = bumped_torus(high_resolution=(120, 60), low_resolution=(32, 16), amplitude=0.015 + 0.001 * i, waves=(8 + 2 * (i % 4), 4 + 2 * (i % 3)))
        tk.save(scene.low, folder / f"asset{i:02d}_low.obj")
        tk.save(scene.high, folder / f"asset{i:02d}_high.ply")
        names.append(f"asset{i:02d}")
    return names




def jobs_rows(pairs: Path, names: list[str], size: int, runs: int, skip_blender: bool, scratch: Path) -> list[str]:
    import tangentkit as tk

    times: dict[str, list[float]] = {}

    def fresh(label: str) -> Path:
        out = scratch / label
        shutil.rmtree(out, ignore_errors=True)
        out.mkdir(parents=True)
        return out

    for _ in range(runs):  # alternate the modes, so the machine's load falls on all of them alike
        for workers in (1, 2):
            out = fresh(f"batch{workers}")
            times.setdefault(f"tangentkit batch --workers {workers}", []).append(
                run([TANGENTKIT, "batch", str(pairs), "--out", str(out), "--size", str(size), "--workers", str(workers)])
            )
        times.setdefault("tangentkit batch --workers 2, rerun (all skipped)", []).append(
            run([TANGENTKIT, "batch", str(pairs), "--out", str(scratch / "batch2"), "--size", str(size), "--workers", "2"])
        )
        out = fresh("single")
        start = time.perf_counter()
        for name in names:
            run([TANGENTKIT, "bake", str(pairs / f"{name}_high.ply"), str(pairs / f"{name}_low.obj"), "-o", str(out / f"{name}_normal.png"), "--size", str(size)])
        times.setdefault("one tangentkit bake process per job", []).append(time.perf_counter() - start)
        if not skip_blender:
            out = fresh("blender")
            start = time.perf_counter()
            for name in names:
                run([BLENDER, str(HERE / "_blender_cli.py"), "bake", str(pairs / f"{name}_high.ply"), str(pairs / f"{name}_low.obj"),
                     str(out / f"{name}_normal.png"), str(size), EXTRUSION])
            times.setdefault("one Blender process per job", []).append(time.perf_counter() - start)

    same = all(
        np.array_equal(tk.read_image(scratch / "batch2" / f"{n}_normal.png"), tk.read_image(scratch / "single" / f"{n}_normal.png"))
        and np.array_equal(tk.read_image(scratch / "batch1" / f"{n}_normal.png"), tk.read_image(scratch / "single" / f"{n}_normal.png"))
        for n in names
    )
    blender = statistics.median(times["one Blender process per job"]) if "one Blender process per job" in times else None
    lines = [
        f"## {len(names)} jobs: {size}x{size} normal maps, 14,400-triangle PLY onto 1,024-triangle OBJ, 16-bit PNG; medians of {runs} run(s)",
        f"{'mode':<52} {'wall s':>8} {'jobs/min':>9} {'x Blender':>10}",
    ]
    for mode, values in times.items():
        seconds = statistics.median(values)
        ratio = f"{blender / seconds:10.2f}" if blender else f"{'-':>10}"
        lines.append(f"{mode:<52} {seconds:8.2f} {60 * len(names) / seconds:9.1f} {ratio}")
    lines.append(f"batch maps identical to the single tangentkit bake runs' (decoded, every texel): {'yes' if same else 'NO'}")
    if blender:
        best = max(60 * len(names) / statistics.median(times[f"tangentkit batch --workers {w}"]) for w in (1, 2))
        target = 3 * 60 * len(names) / blender
        lines.append(f"target (issue 14): >= 3x Blender's jobs per minute ({target:.1f}): {'met' if best >= target else 'not met'} ({best / (target / 3):.2f}x)")
    return lines


def tile_rows(size: int, runs: int):
    """Yields the table's lines as they are measured."""
    import tangentkit as tk
    from distributed import Client, LocalCluster
    from tangentkit.scenes import bumped_torus

    scene = bumped_torus(high_resolution=(720, 360), low_resolution=(32, 16), amplitude=0.02)
    yield from [
        f"## one {size}x{size} normal map, {scene.high.n_faces:,}-triangle bumped torus onto {scene.low.n_faces:,} triangles; medians of {runs} run(s)",
        f"{'executor':<34} {'tiles':>6} {'bake s':>8} {'Mrays/s':>8} {'speed-up':>9}  {'load 1 min':>10}  equal to untiled",
    ]
    caster = tk.RayCaster(scene.high)
    tk.bake(scene.high, scene.low, size=64, caster=caster)  # kernels loaded
    # both clusters up at once and the modes alternated within each run, so the shared machine's load falls
    # on all of them alike
    with contextlib.ExitStack() as stack:
        clients = {}
        for workers in (1, 2):
            cluster = stack.enter_context(LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0", silence_logs=logging.ERROR))
            clients[workers] = stack.enter_context(Client(cluster))
            tk.bake(scene.high, scene.low, size=256, tiles=2 * workers, executor=clients[workers], caster=caster)  # workers' kernels loaded
        seconds, loads, equal, image, rays = {}, {}, {}, None, 0
        for _ in range(runs):
            start = time.perf_counter()
            reference = tk.bake(scene.high, scene.low, size=size, caster=caster)
            seconds.setdefault("threads", []).append(time.perf_counter() - start)
            loads.setdefault("threads", []).append(os.getloadavg()[0])
            image, rays = reference.maps["normal"], reference.rays
            del reference
            for workers in (1, 2):
                for tiles in (1, 2, 4):
                    start = time.perf_counter()
                    result = tk.bake(scene.high, scene.low, size=size, tiles=tiles, executor=clients[workers], caster=caster)
                    seconds.setdefault((workers, tiles), []).append(time.perf_counter() - start)
                    loads.setdefault((workers, tiles), []).append(os.getloadavg()[0])
                    equal[(workers, tiles)] = equal.get((workers, tiles), True) and np.array_equal(result.maps["normal"], image)
                    del result
                    print(f"# run {_ + 1}: {workers} worker(s), {tiles * tiles} tiles: {seconds[(workers, tiles)][-1]:.2f} s", file=sys.stderr, flush=True)
    base = statistics.median(seconds["threads"])

    def load(key) -> str:
        return "/".join(f"{value:.1f}" for value in loads[key])

    yield (f"{'threads (this process, 2 threads)':<34} {1:>6} {base:8.2f} {rays / base / 1e6:8.2f} {1.0:9.2f}  {load('threads'):>10}  (the reference)")
    for workers in (1, 2):
        for tiles in (1, 2, 4):
            median = statistics.median(seconds[(workers, tiles)])
            yield (
                f"{f'Dask LocalCluster, {workers} worker(s)':<34} {tiles * tiles:>6} {median:8.2f} {rays / median / 1e6:8.2f} {base / median:9.2f}  "
                f"{load((workers, tiles)):>10}  {'yes' if equal[(workers, tiles)] else 'NO'}"
            )


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--pairs", type=int, default=20)
    parser.add_argument("--size", type=int, default=512)
    parser.add_argument("--runs", type=int, default=1)
    parser.add_argument("--tile-size", type=int, default=8192)
    parser.add_argument("--skip-tiles", action="store_true")
    parser.add_argument("--skip-jobs", action="store_true")
    parser.add_argument("--skip-blender", action="store_true")
    args = parser.parse_args(argv)
    if not args.skip_blender and not Path(BLENDER).exists():
        sys.exit(f"Blender's Python not found at {BLENDER} (set TANGENTKIT_BLENDER_PYTHON, or --skip-blender)")
    import distributed

    print(f"# benchmarks/batch.py {' '.join(argv if argv is not None else sys.argv[1:])}")
    print(f"# {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {platform.machine()}, {os.cpu_count()} cores, "
          f"Python {platform.python_version()}, dask.distributed {distributed.__version__}; the machine is shared: timings are noisy")
    with tempfile.TemporaryDirectory(prefix="tangentkit-batch-bench-") as scratch:
        scratch = Path(scratch)
        if not args.skip_jobs:
            pairs = scratch / "pairs"
            pairs.mkdir()
            names = make_pairs(pairs, args.pairs)
            run([TANGENTKIT, "bake", str(pairs / f"{names[0]}_high.ply"), str(pairs / f"{names[0]}_low.obj"), "-o", str(scratch / "warm.png"), "--size", "64"])
            for line in jobs_rows(pairs, names, args.size, args.runs, args.skip_blender, scratch):
                print(line, flush=True)
            print()
        if not args.skip_tiles:
            for line in tile_rows(args.tile_size, args.runs):
                print(line, flush=True)


if __name__ == "__main__":
    main()
