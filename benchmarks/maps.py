"""Benchmark: the maps other than the normal map, against Blender 4.5's Cycles AO bake, same files, same run.

Scene: the bumped torus of ``tangentkit.scenes`` (high mesh as PLY, low mesh with 8 UV charts as OBJ,
written to a temporary folder and read from there by both bakers); the torus shades itself on its inner
side, so AO is not trivially 1.

It prints:

* **maps from one pass**: a warm in-process ``tangentkit.bake`` of ``normal`` alone and of ``normal,
  height, position, curvature`` together at ``--size``, alternating, best of ``--repeat`` (the issue's bar: at most
  1.2x the normal map alone);
* **AO**: ``tangentkit bake --maps ao --rays R`` as a fresh process (load, bake, write EXR) and
  Blender's process (``bpy.ops.object.bake(type="AO")``, selected to active, ``R`` samples, the world's
  AO distance set beyond the scene), process wall times at ``--size``; the AO rays' rate in our bake
  against embreex's raw occlusion rate on the same rays;
* **where the AO ray stage's time goes**: the same in-process AO bake with the embreex occlusion calls,
  the AO ray generation kernel and the open-fraction kernel timed (thread-seconds, summed over the
  bake's threads), beside the primary rays' cast and the stage's wall time times its threads;
* **noise**: at ``--noise-size``, each baker's RMS difference against its own converged bake (1024 rays
  or samples) at 16, 64 and 256, over the covered texels.

Usage::

    PYTHONPATH=src python benchmarks/maps.py [--size 2048] [--high 570 285] [--rays 64] [--noise-size 256] [--skip-ao]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

import tangentkit as tk
from tangentkit.scenes import bumped_torus

BLENDER_SCRIPT = r"""
import json, sys, time
started = time.perf_counter()
import bpy
config = json.loads(sys.argv[-1])
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.wm.ply_import(filepath=config["high"], forward_axis="Y", up_axis="Z")
high = bpy.context.selected_objects[0]
bpy.ops.wm.obj_import(filepath=config["low"], forward_axis="Y", up_axis="Z")
low = bpy.context.selected_objects[0]
for obj in (high, low):
    obj.data.shade_smooth()
scene = bpy.context.scene
world = bpy.data.worlds.new("world")
scene.world = world
world.light_settings.distance = 1e6  # unlimited occluder distance, as tangentkit's default
scene.render.engine = "CYCLES"
scene.cycles.device = "CPU"
scene.cycles.samples = config["samples"]
scene.cycles.use_denoising = False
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
bpy.ops.object.bake(type="AO", use_selected_to_active=True, cage_extrusion=config["front"],
                    max_ray_distance=config["front"] + config["rear"], margin=config["margin"], margin_type="EXTEND")
baked = time.perf_counter() - t1
image.filepath_raw = config["output"]
image.file_format = "OPEN_EXR"
image.save()
print("RESULT " + json.dumps({"bake": baked, "in_process": time.perf_counter() - started}))
"""


def blender_python() -> str | None:
    path = os.environ.get("TANGENTKIT_BLENDER_PYTHON", "/work/bpy-venv/bin/python")
    return path if path and Path(path).exists() else None


def blender_ao(blender, high, low, size, samples, front, rear, output):
    config = {"high": str(high), "low": str(low), "size": size, "samples": samples, "front": front, "rear": rear, "margin": 16, "output": str(output)}
    begin = time.perf_counter()
    done = subprocess.run([blender, "-c", BLENDER_SCRIPT, json.dumps(config)], capture_output=True, text=True)
    wall = time.perf_counter() - begin
    lines = [line for line in done.stdout.splitlines() if line.startswith("RESULT ")]
    if done.returncode or not lines:
        raise SystemExit(f"Blender failed: {done.stderr.strip()[-800:]}")
    return wall, json.loads(lines[-1][7:]), tk.read_image(output)[..., 0]


def ours_process(high, low, size, rays, output):
    begin = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "tangentkit", "bake", str(high), str(low), "-o", str(output), "--size", str(size),
                           "--maps", "ao", "--rays", str(rays)], capture_output=True, text=True)
    wall = time.perf_counter() - begin
    if done.returncode:
        raise SystemExit(f"tangentkit bake failed: {done.stderr.strip()[-500:]}")
    return wall, tk.read_image(output)[..., 0]


def raw_occlusion_rate(high, low, size, rays, threads):
    """Occlusion rays/s of embreex alone on about 1M AO rays of a bake (made by the baker's own kernels)."""
    from tangentkit.bake import _kernels
    from tangentkit.bake.hemisphere import OFFSET
    from tangentkit.bake.rays import HighSurface, RayModel, cast_samples

    caster = tk.RayCaster(high, threads=threads)
    raster = tk.rasterize_uv(low.uvs, low.faces, size, size, samples=1)
    model = RayModel.of(low, low.normals, caster=caster)
    surface = HighSurface.of(high)
    # samples spread over the whole layout (every s-th), so the rays see every part of the mesh as the bake's do
    stride = max(1, raster.triangles.shape[0] // ((1 << 20) // rays))
    triangles = np.ascontiguousarray(raster.triangles[::stride], dtype=np.int64)
    hits = cast_samples(model, caster, surface, triangles, np.ascontiguousarray(raster.barycentrics[::stride], dtype=np.float64))
    rows = np.flatnonzero(hits.found)
    centre, scale = caster.unit_box
    k = rows.size * rays
    origins, directions, lift = np.empty((k, 3), np.float32), np.empty((k, 3), np.float32), np.empty(k)
    _kernels.hemisphere_rays(surface.positions, surface.faces, np.ascontiguousarray(hits.triangles[rows]), np.ascontiguousarray(hits.barycentrics[rows]),
                             np.ascontiguousarray(hits.normals[rows]), rows.astype(np.uint64), rays, False, 0.0, OFFSET, centre, float(scale), origins, directions, lift)
    batch = 1 << 16
    limits = np.full(k, 1e30, np.float32)

    def run(start):
        caster.occluded_unit_box(origins[start : start + batch], directions[start : start + batch], limits[start : start + batch])

    run(0)
    begin = time.perf_counter()
    with ThreadPoolExecutor(threads) as pool:
        list(pool.map(run, range(0, k, batch)))
    return k / (time.perf_counter() - begin)


def ao_breakdown(high, low, size, rays, caster):
    """Thread-seconds of an in-process AO bake's parts (see the module notes), and the bake's timings."""
    import threading

    from tangentkit.bake import _kernels

    spent = {"occlusion (embreex)": 0.0, "ray generation": 0.0, "open fraction": 0.0}
    lock = threading.Lock()
    originals = []

    def timed(owner, name, key):
        original = getattr(owner, name)
        originals.append((owner, name, original))

        def call(*args, **kwargs):
            begin = time.perf_counter()
            out = original(*args, **kwargs)
            with lock:
                spent[key] += time.perf_counter() - begin
            return out

        setattr(owner, name, call)

    timed(caster, "occluded_unit_box", "occlusion (embreex)")
    timed(_kernels, "hemisphere_rays", "ray generation")
    timed(_kernels, "open_fraction", "open fraction")
    try:
        result = tk.bake(high, low, maps=("ao",), size=size, rays=rays, caster=caster)
    finally:
        for owner, name, original in originals:
            if owner is caster:
                delattr(caster, name)
            else:
                setattr(owner, name, original)
    return spent, result


def rms(a, b, mask):
    return float(np.sqrt(np.mean((a[mask].astype(np.float64) - b[mask]) ** 2)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--size", type=int, default=2048)
    parser.add_argument("--high", type=int, nargs=2, default=[570, 285], help="high grid (2*a*b triangles)")
    parser.add_argument("--rays", type=int, default=64)
    parser.add_argument("--noise-size", type=int, default=256)
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--skip-ao", action="store_true", help="print only the maps-from-one-pass table")
    args = parser.parse_args()
    threads = os.cpu_count() or 1
    blender = blender_python()
    scene = bumped_torus(high_resolution=tuple(args.high))
    folder = Path(tempfile.mkdtemp(prefix="tangentkit-maps-"))
    high_path, low_path = folder / "high.ply", folder / "low.obj"
    tk.save(scene.high, high_path)
    tk.save(scene.low, low_path)
    high, low = tk.load(high_path), tk.load(low_path)
    print(f"# maps benchmark {time.strftime('%Y-%m-%d %H:%M')}, {threads} threads, high {high.n_faces} triangles (PLY), low {low.n_faces} (OBJ)")
    print(f"# Blender: {blender or 'not available (set TANGENTKIT_BLENDER_PYTHON)'}")
    caster = tk.RayCaster(high)
    tk.bake(high, low, maps=("normal", "height", "position", "curvature", "ao"), size=64, rays=4, caster=caster)  # load kernels

    # maps from one pass
    costs = {}
    for _ in range(args.repeat):  # alternating, so both see the same (shared, noisy) machine
        for label, maps in (("normal", ("normal",)), ("normal+height+position+curvature", ("normal", "height", "position", "curvature"))):
            begin = time.perf_counter()
            tk.bake(high, low, maps=maps, size=args.size, caster=caster)
            costs[label] = min(costs.get(label, np.inf), time.perf_counter() - begin)
    print()
    print(f"| maps at {args.size} (warm, scene built, best of {args.repeat}) | s | x normal alone |")
    print("|---|---|---|")
    for label, value in costs.items():
        print(f"| {label} | {value:.2f} | {value / costs['normal']:.2f} |")
    if args.skip_ao:
        return

    # AO, process against process
    result = tk.bake(high, low, maps=("ao",), size=args.size, rays=args.rays, caster=caster)
    hits = int((~result.miss_mask & result.mask).sum())
    ao_rays = result.rays * args.rays  # further rays (misses cast none)
    rate = ao_rays / result.timings["rays_wall"]
    raw = raw_occlusion_rate(high, low, args.size, args.rays, threads)
    ours_wall, _ = ours_process(high_path, low_path, args.size, args.rays, folder / "ours_ao.exr")
    row = {"ours": ours_wall}
    if blender:
        row["blender"], measured, _ = blender_ao(blender, high_path, low_path, args.size, args.rays, result.front, result.rear, folder / "blender_ao.exr")
        row["blender_bake"] = measured["bake"]
    print()
    print(f"| AO at {args.size}, {args.rays} rays | ours process s | Blender process s | Blender bake s | ours/Blender | ours AO Mrays/s (ray stage) | embreex raw occlusion Mrays/s |")
    print("|---|---|---|---|---|---|---|")
    b = lambda key: f"{row[key]:.2f}" if key in row else "-"  # noqa: E731
    ratio = f"{row['ours'] / row['blender']:.3f} (1/{row['blender'] / row['ours']:.1f})" if "blender" in row else "-"
    print(f"| {hits} texels hit | {row['ours']:.2f} | {b('blender')} | {b('blender_bake')} | {ratio} | {rate / 1e6:.2f} | {raw / 1e6:.2f} |")

    # where the AO ray stage's time goes
    spent, timed_result = ao_breakdown(high, low, args.size, args.rays, caster)
    wall = timed_result.timings["rays_wall"]
    budget = wall * threads
    ao_rays = timed_result.rays * args.rays
    print()
    print(f"| AO ray stage at {args.size}, {args.rays} rays, {threads} threads (in process) | thread-s | share of wall x threads |")
    print("|---|---|---|")
    print(f"| wall x threads | {budget:.2f} | 1.00 |")
    print(f"| primary rays (cast, incl. their embreex calls) | {timed_result.timings['cast']:.2f} | {timed_result.timings['cast'] / budget:.2f} |")
    for key, value in spent.items():
        print(f"| {key} | {value:.2f} | {value / budget:.2f} |")
    rest = budget - timed_result.timings["cast"] - sum(spent.values())
    print(f"| rest (Python per chunk, scatter, waiting) | {rest:.2f} | {rest / budget:.2f} |")
    print(f"\n# AO rays {ao_rays / 1e6:.1f} M: {ao_rays / wall / 1e6:.2f} Mrays/s over the stage's wall time; "
          f"{ao_rays / spent['occlusion (embreex)'] * threads / 1e6:.2f} Mrays/s inside the embreex calls (x {threads} threads); raw {raw / 1e6:.2f}")

    # noise against each baker's own converged bake
    size = args.noise_size
    reference = tk.bake(high, low, maps=("ao",), size=size, rays=1024, caster=caster)
    mask = reference.mask & ~reference.miss_mask
    lines = []
    blender_reference = None
    if blender:
        _, _, blender_reference = blender_ao(blender, high_path, low_path, size, 1024, reference.front, reference.rear, folder / "blender_ref.exr")
    for count in (16, 64, 256):
        ours = tk.bake(high, low, maps=("ao",), size=size, rays=count, caster=caster).maps["ao"][..., 0]
        line = f"| {count} | {rms(ours, reference.maps['ao'][..., 0], mask):.4f} |"
        if blender_reference is not None:
            _, _, theirs = blender_ao(blender, high_path, low_path, size, count, reference.front, reference.rear, folder / f"blender_{count}.exr")
            line += f" {rms(theirs, blender_reference, mask):.4f} |"
        else:
            line += " - |"
        lines.append(line)
    between = f"{rms(blender_reference, reference.maps['ao'][..., 0], mask):.4f}" if blender_reference is not None else "-"
    print()
    print(f"| rays (samples) at {size} | ours RMS vs ours at 1024 | Blender RMS vs Blender at 1024 |")
    print("|---|---|---|")
    print("\n".join(lines))
    print(f"\n# converged ours vs converged Blender (1024 each), RMS over the same texels: {between}")


if __name__ == "__main__":
    main()
