"""Whole processes, as a user starts them: ``tangentkit bake / tangents / unwrap`` against Blender's process.

Usage: ``python benchmarks/cli.py [--runs 3] [--cache DIR] [--only sphere,suzanne,...] [--breakdown]``

The inputs are files written by other tools, generated once into ``--cache`` (outside the repository,
default ``~/.cache/tangentkit-benchmarks``): Blender (bpy 4.5, ``$TANGENTKIT_BLENDER_PYTHON``) writes the
bumped sphere (1.3M triangles, PLY) and its 960-triangle UV sphere (OBJ), Suzanne subdivided 4 times and
displaced (248k triangles, PLY) and Suzanne with Smart UV Project charts (OBJ), the 550-triangle
decimation of the scan with Smart UV charts (OBJ), the 2-triangle pair (OBJ) and Suzanne subdivided 5
times (1M triangles, binary PLY with UVs); trimesh writes the scan-like mesh (3.7k irregular triangles,
PLY without normals: a convex-hull triangulation of scattered points, displaced).

Each row runs the two processes in turn (tangentkit, Blender, tangentkit, ...) ``--runs`` times and
prints the medians of their wall-clock times and the ratio tangentkit / Blender. The Blender process
(``benchmarks/_blender_cli.py``) is what a Blender user runs on the same files: import, Cycles bake type
NORMAL selected-to-active at one sample per texel, save a 16-bit PNG (and with ``--glb``, export the low
mesh with tangents and the map); for ``tangents``: import, ``calc_tangents``, glTF export with tangents;
for ``unwrap``: import, Smart UV Project, OBJ export. numba's cache is warmed first (one untimed run of
each tangentkit command), so the table shows what every run after the first costs.

``--breakdown`` times fresh ``python -c`` processes that stop at successive steps of a ``tangentkit
bake`` of the 2-triangle pair at 64 x 64: the difference between two rows is what that step adds to
every process (medians of ``--runs`` processes each, wall-clock and CPU time: on a shared machine the
CPU time is the steadier of the two). tangentkit's bytecode is compiled first, as pip installs it.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).parent
BLENDER = os.environ.get("TANGENTKIT_BLENDER_PYTHON", "/tmp/bpyvenv/bin/python")
TANGENTKIT = str(Path(sys.executable).parent / "tangentkit")


def scan_mesh(path: Path) -> None:
    """A scan-like mesh written by trimesh: an open, bumpy blob of irregular triangles (an icosphere with
    its vertices jittered along the surface, bumps and noise, the bottom cut off as a turntable scan has it)."""
    import trimesh

    rng = np.random.default_rng(3)
    sphere = trimesh.creation.icosphere(subdivisions=4)
    p = np.asarray(sphere.vertices) + 0.012 * rng.standard_normal(sphere.vertices.shape)
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    radius = 1.0 + 0.08 * np.sin(5 * p[:, 0]) * np.cos(4 * p[:, 1]) + 0.05 * np.sin(7 * p[:, 2]) + 0.003 * rng.standard_normal(len(p))
    faces = np.asarray(sphere.faces)
    faces = faces[p[faces, 2].min(axis=1) > -0.45]
    used, faces = np.unique(faces, return_inverse=True)
    scan = trimesh.Trimesh((p * radius[:, None])[used], faces.reshape(-1, 3), process=False)
    path.write_bytes(trimesh.exchange.ply.export_ply(scan, encoding="binary", vertex_normal=False))


def make_inputs(cache: Path) -> None:
    cache.mkdir(parents=True, exist_ok=True)
    if (cache / "done").exists():
        return
    scan_mesh(cache / "scan_high.ply")
    subprocess.run([BLENDER, str(HERE / "_blender_cli.py"), "scenes", str(cache)], check=True, capture_output=True)
    (cache / "done").write_text("inputs of benchmarks/cli.py\n")


def triangles(path: Path) -> int:
    import tangentkit as tk

    return tk.load(path).n_faces


def run(command: list[str]) -> float:
    start = time.perf_counter()
    result = subprocess.run(command, capture_output=True, text=True)
    seconds = time.perf_counter() - start
    if result.returncode != 0:
        raise SystemExit(f"failed ({result.returncode}): {' '.join(command)}\n{result.stderr[-2000:]}")
    return seconds


def rows(cache: Path, out: Path):
    """(name, description, tangentkit command, Blender command)."""
    c = {name: str(cache / name) for name in ("sphere_high.ply", "sphere_low.obj", "suzanne_high.ply", "suzanne_low.obj", "scan_high.ply", "scan_low.obj", "pair.obj", "suzanne_1m.ply")}
    blender = [BLENDER, str(HERE / "_blender_cli.py")]
    return [
        ("sphere", "bake: bumped sphere onto UV sphere, 2048, --glb", "sphere_high.ply", "sphere_low.obj",
         [TANGENTKIT, "bake", c["sphere_high.ply"], c["sphere_low.obj"], "-o", str(out / "tk_sphere.png"), "--size", "2048", "--glb", str(out / "tk_sphere.glb")],
         [*blender, "bake", c["sphere_high.ply"], c["sphere_low.obj"], str(out / "b_sphere.png"), "2048", "0.05", str(out / "b_sphere.glb")]),
        ("suzanne", "bake: displaced Suzanne onto smart-UV Suzanne, 2048, --glb", "suzanne_high.ply", "suzanne_low.obj",
         [TANGENTKIT, "bake", c["suzanne_high.ply"], c["suzanne_low.obj"], "-o", str(out / "tk_suzanne.png"), "--size", "2048", "--glb", str(out / "tk_suzanne.glb")],
         [*blender, "bake", c["suzanne_high.ply"], c["suzanne_low.obj"], str(out / "b_suzanne.png"), "2048", "0.1", str(out / "b_suzanne.glb")]),
        ("scan", "bake: scan onto its decimation, 1024, --glb", "scan_high.ply", "scan_low.obj",
         [TANGENTKIT, "bake", c["scan_high.ply"], c["scan_low.obj"], "-o", str(out / "tk_scan.png"), "--size", "1024", "--glb", str(out / "tk_scan.glb")],
         [*blender, "bake", c["scan_high.ply"], c["scan_low.obj"], str(out / "b_scan.png"), "1024", "0.1", str(out / "b_scan.glb")]),
        ("pair", "bake: 2-triangle pair onto itself, 64 (the fixed cost)", "pair.obj", "pair.obj",
         [TANGENTKIT, "bake", c["pair.obj"], c["pair.obj"], "-o", str(out / "tk_pair.png"), "--size", "64"],
         [*blender, "bake", c["pair.obj"], c["pair.obj"], str(out / "b_pair.png"), "64", "0.01"]),
        ("tangents", "tangents: binary PLY to GLB", "suzanne_1m.ply", None,
         [TANGENTKIT, "tangents", c["suzanne_1m.ply"], "-o", str(out / "tk_1m.glb")],
         [*blender, "tangents", c["suzanne_1m.ply"], str(out / "b_1m.glb")]),
        ("unwrap", "unwrap: the scan (tangentkit balanced; Blender Smart UV)", "scan_high.ply", None,
         [TANGENTKIT, "unwrap", c["scan_high.ply"], "-o", str(out / "tk_scan_uv.obj")],
         [*blender, "unwrap", c["scan_high.ply"], str(out / "b_scan_uv.obj")]),
    ]


# successive steps of a `tangentkit bake` of the pair at 64 x 64, each a fresh process
BREAKDOWN = [
    ("python -c pass", ""),
    ("+ import numpy", "import numpy"),
    ("+ import tangentkit", "import tangentkit"),
    ("+ CLI parser (bake's subcommand module only)", "from tangentkit.cli import main; main.build_parser('bake')"),
    ("+ import numba (without PyYAML and SciPy, as the CLI)", "main._import_numba_without_yaml_or_scipy()"),
    ("+ numba set up as the CLI's (cache loads, environments)", "main.numba_as_a_command()"),
    ("+ numba's first dispatch: rasterize_uv (cache load)", "import tangentkit as tk; tk.rasterize_uv([[0,0],[1,0],[1,1],[0,1]], [[0,1,2],[0,2,3]], 64, 64)"),
    ("+ corner_tangents (weld_rows, mikktspace cache loads)", "tk.corner_tangents([[0,0,0],[1,0,0],[1,1,0],[0,1,0]], [[0,0,1]]*4, [[0,0],[1,0],[1,1],[0,1]], [[0,1,2],[0,2,3]])"),
    ("+ tk.load(pair.obj) (its OBJ reader: one kernel)", "mesh = tk.load(PAIR)"),
    ("+ RayCaster(mesh) (embreex)", "tk.RayCaster(mesh)"),
    ("+ write_image 64x64 16-bit PNG (OpenImageIO)", "import numpy as np; tk.write_image(OUT, np.zeros((64, 64, 3), np.float32))"),
    ("+ bake_normal_map (bake's own kernels)", "tk.bake_normal_map(mesh, mesh, size=64)"),
]


def timed(command: list[str]) -> tuple[float, float]:
    """(wall-clock seconds, CPU seconds: user + system) of one process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    seconds = run(command)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return seconds, after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime


def breakdown(cache: Path, out: Path, runs: int) -> list[str]:
    lines = ["fixed cost of a process, step by step (fresh processes, median of %d each; cpu = user + system)" % runs, ""]
    lines.append(f"{'step':58} {'process':>9} {'adds':>8} {'cpu':>7} {'adds':>8}")
    lines.append("-" * 94)
    code, previous = [], None
    whole = [TANGENTKIT, "bake", str(cache / "pair.obj"), str(cache / "pair.obj"), "-o", str(out / "tk_pair.png"), "--size", "64"]
    run(whole)  # warm numba's cache
    for label, step in BREAKDOWN:
        if step:
            code.append(step.replace("PAIR", repr(str(cache / "pair.obj"))).replace("OUT", repr(str(out / "step.png"))))
        command = [sys.executable, "-c", "; ".join(code) or "pass"]
        times = [timed(command) for _ in range(runs)]
        median = (statistics.median(t[0] for t in times), statistics.median(t[1] for t in times))
        adds = ("", "") if previous is None else (f"{median[0] - previous[0]:+.3f}", f"{median[1] - previous[1]:+.3f}")
        lines.append(f"{label:58} {median[0]:9.3f} {adds[0]:>8} {median[1]:7.3f} {adds[1]:>8}")
        previous = median
    times = [timed(whole) for _ in range(runs)]
    lines.append(f"{'tangentkit bake pair.obj pair.obj --size 64 (the command)':58} {statistics.median(t[0] for t in times):9.3f} {'':>8} {statistics.median(t[1] for t in times):7.3f}")
    return lines


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    parser.add_argument("--runs", type=int, default=3, help="runs of each process; medians are reported")
    parser.add_argument("--cache", type=Path, default=Path.home() / ".cache" / "tangentkit-benchmarks", help="folder for the generated inputs and outputs")
    parser.add_argument("--only", default="", help="comma-separated rows (sphere, suzanne, scan, pair, tangents, unwrap)")
    parser.add_argument("--breakdown", action="store_true", help="also time the fixed cost step by step")
    args = parser.parse_args(argv)
    if not Path(BLENDER).exists():
        sys.exit(f"Blender's Python not found at {BLENDER} (set TANGENTKIT_BLENDER_PYTHON): it writes the inputs and is the peer")
    make_inputs(args.cache)
    # the package's bytecode compiled, as pip installs it: a checkout's stale .pyc files (or
    # PYTHONDONTWRITEBYTECODE) would otherwise add a compile of every changed module to each process
    subprocess.run([sys.executable, "-m", "compileall", "-q", str(Path(__import__("tangentkit").__file__).parent)], check=True, capture_output=True)
    out = args.cache / "out"
    out.mkdir(exist_ok=True)
    import tangentkit as tk

    blender_version = subprocess.run([BLENDER, "-c", "import bpy; print(bpy.app.version_string)"], capture_output=True, text=True).stdout.strip().splitlines()[-1]
    lines = [
        f"tangentkit {tk.__version__}, Blender {blender_version}, {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"{time.strftime('%Y-%m-%d %H:%M')}, medians of {args.runs} alternating runs",
        "",
        "| scene | high / low triangles | Blender process | tangentkit process | tangentkit / Blender |",
        "| --- | ---: | ---: | ---: | ---: |",
    ]
    for line in lines:
        print(line, flush=True)
    only = {name for name in args.only.split(",") if name}
    for name, description, high, low, ours, theirs in rows(args.cache, out):
        if only and name not in only:
            continue
        run(ours)  # numba's cache (and the file cache) warm for every timed run
        times = {"ours": [], "theirs": []}
        for _ in range(args.runs):
            times["ours"].append(run(ours))
            times["theirs"].append(run(theirs))
        a, b = statistics.median(times["ours"]), statistics.median(times["theirs"])
        sizes = f"{triangles(args.cache / high):,}" + (f" / {triangles(args.cache / low):,}" if low else "")
        line = f"| {description} | {sizes} | {b:.2f} s | {a:.2f} s | {a / b:.2f} |"
        lines.append(line)
        print(line, flush=True)
    if args.breakdown:
        steps = breakdown(args.cache, out, args.runs)
        lines += [""] + steps
        print("\n" + "\n".join(steps))
    return lines


if __name__ == "__main__":
    main()
