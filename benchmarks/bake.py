"""Benchmark: end-to-end normal-map baking against Blender 4.5 (Cycles, selected to active), same meshes, same run.

Scene: the bumped torus of ``tangentkit.scenes`` with a ~1.3M-triangle high mesh (PLY) and a 2304-triangle
low mesh with 8 UV charts (OBJ), written to a temporary folder and loaded from there by both bakers.

For each map size it prints:

* tangentkit end to end: load both meshes, bake (which builds the Embree scene on a thread of its own
  while it rasterizes the UVs), write a float EXR; the bake call alone (build included) and the build
  on its own; rays/s of the bake call without the wait for the build and of its ray stage, beside
  embreex's raw rate on the same rays (cast straight through the embreex scene, no tangentkit code around
  it) measured in the same run;
* Blender: ``bpy.ops.object.bake(type="NORMAL")`` alone and end to end (import both files, bake, save EXR,
  measured inside the Blender process) and the process wall time including Python/bpy start-up;
* each baker runs ``--repeat`` times per size, alternating which goes first, and its fastest run is kept;
* accuracy of both maps decoded the same way (bilinear lookup, MikkTSpace frames of the low mesh from
  ``tangentkit.corner_tangents``, angle to the analytic normal): mean, p99 and p99 within one texel of a
  chart border, in degrees.

Blender runs as a subprocess of ``$TANGENTKIT_BLENDER_PYTHON`` (default ``/tmp/bpyvenv/bin/python`` when it
exists); without it the Blender columns are skipped with a note.

The fixed cost (``--fixed-cost N``): N fresh ``tangentkit bake`` processes on a 2-triangle pair at
64x64 (files written by ``tangentkit.save``), numba cache warm, process wall time; with
``--compare-src OLD/src`` they alternate with processes running another source tree (each process
gets ``PYTHONPATH`` set to one tree), so a change's fixed cost is measured against its base in one run.

Usage::

    PYTHONPATH=src python benchmarks/bake.py [--sizes 1024 2048 4096] [--high 1140 570] [--samples 1]
    PYTHONPATH=src python benchmarks/bake.py --fixed-cost 10 [--compare-src /path/to/base/src]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

import tangentkit as tk
from tangentkit.bake import DEFAULT_PADDING
from tangentkit.scenes import bumped_torus, decode_errors

BLENDER_SCRIPT = r"""
import json, sys, time
started = time.perf_counter()
import bpy
config = json.loads(sys.argv[-1])
bpy.ops.wm.read_factory_settings(use_empty=True)
t0 = time.perf_counter()
bpy.ops.wm.ply_import(filepath=config["high"], forward_axis="Y", up_axis="Z")
high = bpy.context.selected_objects[0]
bpy.ops.wm.obj_import(filepath=config["low"], forward_axis="Y", up_axis="Z")
low = bpy.context.selected_objects[0]
for obj in (high, low):
    obj.data.shade_smooth()
imported = time.perf_counter() - t0
scene = bpy.context.scene
scene.render.engine = "CYCLES"
scene.cycles.device = "CPU"
scene.cycles.samples = config["samples"]
image = bpy.data.images.new("bake", width=config["size"], height=config["size"], float_buffer=True, alpha=False)
image.colorspace_settings.name = "Non-Color"
material = bpy.data.materials.new("bake")
material.use_nodes = True
node = material.node_tree.nodes.new("ShaderNodeTexImage")
node.image = image
material.node_tree.nodes.active = node
low.data.materials.clear()
low.data.materials.append(material)
bpy.ops.object.select_all(action="DESELECT")
high.select_set(True)
low.select_set(True)
bpy.context.view_layer.objects.active = low
t1 = time.perf_counter()
bpy.ops.object.bake(
    type="NORMAL", use_selected_to_active=True, cage_extrusion=config["front"],
    max_ray_distance=config["front"] + config["rear"], margin=config["margin"], margin_type="EXTEND",
    normal_space="TANGENT", normal_r="POS_X", normal_g="POS_Y", normal_b="POS_Z",
)
baked = time.perf_counter() - t1
image.filepath_raw = config["output"]
image.file_format = "OPEN_EXR"
image.save()
print("RESULT " + json.dumps({"import": imported, "bake": baked, "end_to_end": time.perf_counter() - t0, "in_process": time.perf_counter() - started}))
"""


def blender_python() -> str | None:
    path = os.environ.get("TANGENTKIT_BLENDER_PYTHON", "/tmp/bpyvenv/bin/python")
    return path if path and Path(path).exists() else None


def raw_embree_rate(caster, low, front, rear, size, samples, threads):
    """Rays/s of embreex alone on the bake's rays (sample points of the raster, smooth directions)."""
    from tangentkit.bake import ray_directions
    from tangentkit.bake._kernels import lerp

    raster = tk.rasterize_uv(low.uvs, low.faces, size, size, samples=samples)
    triangles, barycentrics = np.asarray(raster.triangles, np.int64), np.asarray(raster.barycentrics, np.float64)
    points = lerp(low.positions, low.faces, triangles, barycentrics)
    directions = lerp(ray_directions(low, low.normals), low.faces, triangles, barycentrics)
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    centre, scale = caster.unit_box
    origins32 = np.ascontiguousarray((points + front * directions - centre) * scale, dtype=np.float32)
    directions32 = np.ascontiguousarray(-directions, dtype=np.float32)
    limit32 = np.full(len(points), (front + rear) * scale, dtype=np.float32)
    batch = 1 << 16

    def run(start):
        # cast_unit_box is the bare embreex call (no checks, no conversions)
        caster.cast_unit_box(origins32[start : start + batch], directions32[start : start + batch], limit32[start : start + batch].copy())

    run(0)  # warm
    begin = time.perf_counter()
    with ThreadPoolExecutor(threads) as pool:
        list(pool.map(run, range(0, len(points), batch)))
    return len(points) / (time.perf_counter() - begin)


def fixed_cost(count: int, compare: str | None) -> None:
    """Wall time of fresh ``tangentkit bake`` processes on a 2-triangle pair at 64x64 (see the module notes)."""
    import statistics
    import sys

    folder = Path(tempfile.mkdtemp(prefix="tangentkit-fixed-"))
    square = tk.Mesh([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], [[0, 1, 2], [0, 2, 3]], normals=[[0, 0, 1]] * 4, uvs=[[0, 0], [1, 0], [1, 1], [0, 1]])
    tk.save(square, folder / "low.obj")
    tk.save(square, folder / "high.obj")
    trees = {"this": str(Path(tk.__file__).resolve().parents[1])}
    if compare:
        trees["compare"] = str(Path(compare).resolve())
    times = {name: [] for name in trees}
    for i in range(count + 1):  # the first round warms the numba caches and the file cache; not kept
        for name, tree in trees.items():
            env = dict(os.environ, PYTHONPATH=tree)
            begin = time.perf_counter()
            done = subprocess.run([sys.executable, "-m", "tangentkit", "bake", str(folder / "high.obj"), str(folder / "low.obj"),
                                   "-o", str(folder / f"{name}.png"), "--size", "64"], env=env, capture_output=True, text=True)
            wall = time.perf_counter() - begin
            if done.returncode:
                raise SystemExit(f"{name} failed: {done.stderr.strip()[-300:]}")
            if i:
                times[name].append(wall)
    print(f"# fixed cost {time.strftime('%Y-%m-%d %H:%M')}: {count} fresh `tangentkit bake` processes per tree, 2 triangles at 64x64, interleaved")
    print("| source | min s | median s | max s |")
    print("|---|---|---|---|")
    for name, tree in trees.items():
        values = times[name]
        print(f"| {name} ({tree}) | {min(values):.2f} | {statistics.median(values):.2f} | {max(values):.2f} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[1024, 2048, 4096])
    parser.add_argument("--high", type=int, nargs=2, default=[1140, 570], help="high grid (2*a*b triangles)")
    parser.add_argument("--samples", type=int, default=1)
    parser.add_argument("--points", type=int, default=200_000, help="evaluation points for the accuracy columns")
    parser.add_argument("--repeat", type=int, default=2, help="runs of each baker per size (alternating order); fastest kept")
    parser.add_argument("--warm-memory", type=float, default=4.0, help="GB of memory to touch before timing")
    parser.add_argument("--fixed-cost", type=int, default=0, help="time this many fresh 2-triangle bake processes instead")
    parser.add_argument("--compare-src", default=None, help="with --fixed-cost: another source tree to alternate with")
    args = parser.parse_args()
    if args.fixed_cost:
        fixed_cost(args.fixed_cost, args.compare_src)
        return
    threads = os.cpu_count() or 1
    blender = blender_python()

    scene = bumped_torus(high_resolution=tuple(args.high))
    tangents = tk.corner_tangents(scene.low.positions, scene.low.normals, scene.low.uvs, scene.low.faces)
    folder = Path(tempfile.mkdtemp(prefix="tangentkit-bench-"))
    high_path, low_path = folder / "high.ply", folder / "low.obj"
    tk.save(scene.high, high_path)
    tk.save(scene.low, low_path)
    print(f"# bake benchmark {time.strftime('%Y-%m-%d %H:%M')}, {threads} threads, high {scene.high.n_faces} triangles (PLY), "
          f"low {scene.low.n_faces} triangles (OBJ), samples {args.samples}, padding {DEFAULT_PADDING}")
    print(f"# Blender: {blender or 'not available (set TANGENTKIT_BLENDER_PYTHON)'}")

    # a fresh VM backs guest memory on first touch, which costs ~2 ms/MB here: touch it once, for both
    # bakers, before anything is timed (otherwise whichever runs first at a new size pays for it)
    warm = [np.ones(1 << 26) for _ in range(int(args.warm_memory * 2))]  # 512 MB each
    del warm
    small = bumped_torus(high_resolution=(64, 32), low_resolution=(16, 8))
    tk.bake_normal_map(small.high, small.low, size=64)  # compile (or load cached) numba kernels before timing

    def ours(size):
        t0 = time.perf_counter()
        high = tk.load(high_path)
        low = tk.load(low_path)
        t1 = time.perf_counter()
        result = tk.bake_normal_map(high, low, size=size, samples=args.samples)  # builds the scene, overlapped with the raster
        t2 = time.perf_counter()
        tk.write_image(folder / f"ours_{size}.exr", result.image)
        t3 = time.perf_counter()
        run = dict(load=t1 - t0, build=result.timings["build"], bake=t2 - t1, write=t3 - t2, ours=t3 - t0, rays=result.rays)
        run["rate"] = result.rays / (t2 - t1 - result.timings["build_wait"])
        run["ray_stage_rate"] = result.rays / result.timings["rays_wall"]
        run["raw"] = raw_embree_rate(tk.RayCaster(high), low, result.front, result.rear, size, args.samples, threads)
        return run, result

    def theirs(size, front, rear):
        config = {
            "high": str(high_path), "low": str(low_path), "size": size, "samples": args.samples,
            "front": front, "rear": rear, "margin": DEFAULT_PADDING, "output": str(folder / f"blender_{size}.exr"),
        }
        begin = time.perf_counter()
        done = subprocess.run([blender, "-c", BLENDER_SCRIPT, json.dumps(config)], capture_output=True, text=True)
        wall = time.perf_counter() - begin
        lines = [line for line in done.stdout.splitlines() if line.startswith("RESULT ")]
        if done.returncode or not lines:
            print(f"# Blender failed at {size}: {done.stderr.strip()[-500:]}")
            return None
        measured = json.loads(lines[-1][7:])
        return dict(blender_bake=measured["bake"], blender_end=measured["end_to_end"], blender_wall=wall, output=config["output"])

    rows = []
    for size in args.sizes:
        # alternate which baker goes first and keep each one's fastest run (the machine is shared and noisy)
        mine, other, result = [], [], None
        for repeat in range(args.repeat):
            order = ("ours", "theirs") if repeat % 2 == 0 else ("theirs", "ours")
            for who in order:
                if who == "ours":
                    run, result = ours(size)
                    mine.append(run)
                elif blender and result is not None:
                    got = theirs(size, result.front, result.rear)
                    if got:
                        other.append(got)
                elif blender:
                    run, result = ours(size)  # Blender needs our front/rear: bake once first
                    mine.append(run)
                    got = theirs(size, result.front, result.rear)
                    if got:
                        other.append(got)
        row = {"size": size, **min(mine, key=lambda r: r["ours"]), "runs": len(mine)}
        errors = decode_errors(scene, result.image, tangents=result.tangents, count=args.points)
        row["ours_err"] = (errors.mean, errors.p99, errors.border_p99)
        if other:
            best = min(other, key=lambda r: r["blender_end"])
            row.update(best, blender_runs=len(other))
            errors = decode_errors(scene, tk.read_image(best["output"])[..., :3], tangents=tangents, count=args.points)
            row["blender_err"] = (errors.mean, errors.p99, errors.border_p99)
        rows.append(row)
        spread = ", ".join(f"{r['ours']:.2f}" for r in mine) + " | Blender " + ", ".join(f"{r['blender_end']:.2f}" for r in other)
        print(f"# {size}: ours stages (last run) " + ", ".join(f"{k} {v:.2f}" for k, v in result.timings.items()) + f"; end-to-end runs: ours {spread}", flush=True)

    print()
    print("| size | ours end-to-end s | ours bake s (incl. build) | load s | build s (overlapped) | write s | Blender bake s | Blender end-to-end s | Blender process s | ours/Blender (end-to-end) | Mrays/s bake call | Mrays/s ray stage | Mrays/s embreex raw |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        b = lambda key: f"{r[key]:.2f}" if key in r else "-"  # noqa: E731
        ratio = f"{r['ours'] / r['blender_end']:.3f} (1/{r['blender_end'] / r['ours']:.1f})" if "blender_end" in r else "-"
        print(f"| {r['size']} | {r['ours']:.2f} | {r['bake']:.2f} | {r['load']:.2f} | {r['build']:.2f} | {r['write']:.2f} | {b('blender_bake')} | {b('blender_end')} | {b('blender_wall')} | {ratio} | "
              f"{r['rate'] / 1e6:.2f} | {r['ray_stage_rate'] / 1e6:.2f} | {r['raw'] / 1e6:.2f} |")
    print()
    print("| size | ours mean deg | ours p99 deg | ours border p99 deg | Blender mean deg | Blender p99 deg | Blender border p99 deg |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        ours = " | ".join(f"{v:.4f}" for v in r["ours_err"])
        theirs = " | ".join(f"{v:.4f}" for v in r["blender_err"]) if "blender_err" in r else "- | - | -"
        print(f"| {r['size']} | {ours} | {theirs} |")


if __name__ == "__main__":
    main()
