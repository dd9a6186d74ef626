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

``--scene sphere`` (the normal map's tail, issue 11): a sphere bumped by a sum of plane waves with a
closed-form normal, 1.3M triangles (a cube sphere, its vertex normals the closed form, so its own
interpolated normals are within 0.003 degrees of it on average), baked onto Blender's UV sphere (32
segments, 16 rings, made and exported as OBJ by Blender in the same run; without Blender,
``tangentkit.uv_sphere`` stands in). Both bakers get the same ray extents (``--extent``, both ways: the
default would cut off the highest bumps). The accuracy table adds the high mesh's own interpolated
normals against the closed form at the same points (the floor a baker cannot go below), and "seam p99"
is taken within one texel of the UV charts' borders (found from the low mesh's UVs).

Usage::

    PYTHONPATH=src python benchmarks/bake.py [--sizes 1024 2048 4096] [--high 1140 570] [--samples 1]
    PYTHONPATH=src python benchmarks/bake.py --scene sphere --sizes 2048 [--cube 330]
    PYTHONPATH=src python benchmarks/bake.py --fixed-cost 10 [--compare-src /path/to/base/src]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

import tangentkit as tk
from tangentkit.bench.peers import CYCLES_TARGET, embree_raw_seconds
from tangentkit.bake import DEFAULT_PADDING
from tangentkit.scenes import bumped_torus, decode_errors

BLENDER_SCRIPT = CYCLES_TARGET + r"""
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
image = bake_target(low, [high], config["size"], config["samples"])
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


BLENDER_UV_SPHERE = r"""
import sys
import bpy
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.mesh.primitive_uv_sphere_add(segments=32, ring_count=16, radius=1.0)
bpy.ops.object.shade_smooth()
bpy.ops.wm.obj_export(filepath=sys.argv[-1], export_selected_objects=True, export_uv=True, export_normals=True,
                      export_materials=False, export_triangulated_mesh=True)
"""


class BumpedSphere:
    """r(u) = 1 + A sum_i sin(k_i . u + c_i) over unit directions u (8 waves of |k| 8.4-14, A = 0.012),
    with its closed-form normal: for p = r(u) u, n ~ u - grad_S r / r."""

    def __init__(self, seed: int = 5, waves: int = 8, frequency: float = 14.0, amplitude: float = 0.012):
        rng = np.random.default_rng(seed)
        k = rng.standard_normal((waves, 3))
        self.waves = k * (frequency * rng.uniform(0.6, 1.0, (waves, 1))) / np.linalg.norm(k, axis=1, keepdims=True)
        self.phases = rng.uniform(0, 2 * np.pi, waves)
        self.amplitude = amplitude

    def radius(self, u):
        return 1.0 + self.amplitude * np.sin(u @ self.waves.T + self.phases).sum(axis=1)

    def true_normals(self, points):
        u = points / np.linalg.norm(points, axis=1, keepdims=True)
        gradient = self.amplitude * np.cos(u @ self.waves.T + self.phases) @ self.waves
        tangential = gradient - np.einsum("kj,kj->k", gradient, u)[:, None] * u
        n = u - tangential / self.radius(u)[:, None]
        return n / np.linalg.norm(n, axis=1, keepdims=True)

    def mesh(self, n: int) -> tk.Mesh:
        from _organic import _cube_sphere

        directions, faces = _cube_sphere(n)
        points = directions * self.radius(directions)[:, None]
        return tk.Mesh(points, faces, normals=self.true_normals(points))


def chart_border_distance(low, uv, size):
    """Texel distance from each UV point to the nearest UV edge used by one face only (a chart border)."""
    edges = np.concatenate([low.faces[:, [0, 1]], low.faces[:, [1, 2]], low.faces[:, [2, 0]]])
    ends = low.uvs[edges]  # (e, 2, 2)
    # an edge is interior when the same pair of UV points (in either order) belongs to two faces
    forward = np.round(ends.reshape(-1, 4), 9)
    backward = np.round(ends[:, ::-1].reshape(-1, 4), 9)
    pairs = np.concatenate([forward, backward])
    _, inverse, counts = np.unique(pairs, axis=0, return_inverse=True, return_counts=True)
    border = counts[inverse.reshape(-1)[: len(edges)]] == 1
    a, b = ends[border, 0] * size, ends[border, 1] * size
    points = uv * size
    best = np.full(len(points), np.inf)
    for start, stop in zip(a, b):
        along = stop - start
        t = np.clip((points - start) @ along / max(float(along @ along), 1e-300), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(points - (start + t[:, None] * along), axis=1))
    return best


def sphere_errors(bumps, high, low, caster, image, tangents, size, count, seed=0):
    """mean, p99, seam p99 of the decoded map against the closed form, and mean, p99 of the high mesh's own
    interpolated normals at the same points (degrees), as in :func:`tangentkit.scenes.decode_errors`."""
    from tangentkit.scenes import sample_bilinear
    from tangentkit.tangentspace import decode_normals, from_rgb, interpolate_frames

    rng = np.random.default_rng(seed)
    corners = low.positions[low.faces]
    area = np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1)
    triangles = rng.choice(low.n_faces, size=count, p=area / area.sum())
    root, r2 = np.sqrt(rng.random(count)), rng.random(count)
    weights = np.column_stack([1 - root, root * (1 - r2), root * r2])
    faces = low.faces[triangles]
    points = np.einsum("kc,kcj->kj", weights, low.positions[faces])
    uv = np.einsum("kc,kcj->kj", weights, low.uvs[faces])
    normal = np.einsum("kc,kcj->kj", weights, low.normals[faces])
    hits = caster.nearest_hit(points, normal / np.linalg.norm(normal, axis=1, keepdims=True))
    found = hits.hit
    on_high = np.einsum("kc,kcj->kj", hits.barycentrics[found], high.positions[high.faces[hits.triangles[found]]])
    truth = bumps.true_normals(on_high)
    own = np.einsum("kc,kcj->kj", hits.barycentrics[found], high.normals[high.faces[hits.triangles[found]]])
    frames = interpolate_frames(tangents, low.corners("normals"), triangles[found], weights[found])
    decoded = decode_normals(from_rgb(sample_bilinear(np.asarray(image)[..., :3], uv[found])), frames)

    def degrees(a, b):
        a = a / np.linalg.norm(a, axis=1, keepdims=True)
        return np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), np.einsum("kj,kj->k", a, b)))

    error, floor = degrees(decoded, truth), degrees(own, truth)
    seam = chart_border_distance(low, uv[found], size) < 1.0
    return (error.mean(), np.percentile(error, 99), np.percentile(error[seam], 99)), (floor.mean(), np.percentile(floor, 99))


def blender_python() -> str | None:
    path = os.environ.get("TANGENTKIT_BLENDER_PYTHON", "/tmp/bpyvenv/bin/python")
    return path if path and Path(path).exists() else None


def raw_embree_rate(caster, low, front, rear, size, samples, threads):
    """Rays/s of embreex alone on the bake's rays (sample points of the raster, smooth directions)."""
    raster = tk.rasterize_uv(low.uvs, low.faces, size, size, samples=samples)
    return raster.triangles.shape[0] / embree_raw_seconds(caster, low, raster, front, rear, threads)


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
    parser.add_argument("--scene", choices=("torus", "sphere"), default="torus", help="the bumped torus, or the closed-form bumped sphere onto Blender's UV sphere")
    parser.add_argument("--cube", type=int, default=330, help="sphere scene: cube-sphere quads per side (12 n^2 triangles)")
    parser.add_argument("--extent", type=float, default=0.12, help="sphere scene: front and rear ray extent of both bakers")
    args = parser.parse_args()
    if args.fixed_cost:
        fixed_cost(args.fixed_cost, args.compare_src)
        return
    threads = os.cpu_count() or 1
    blender = blender_python()

    folder = Path(tempfile.mkdtemp(prefix="tangentkit-bench-"))
    high_path, low_path = folder / "high.ply", folder / "low.obj"
    extents = {}
    if args.scene == "sphere":
        bumps = BumpedSphere()
        high_mesh = bumps.mesh(args.cube)
        if blender:
            made = subprocess.run([blender, "-c", BLENDER_UV_SPHERE, str(low_path)], capture_output=True, text=True)
            if made.returncode:
                raise SystemExit(f"Blender could not make the UV sphere: {made.stderr.strip()[-500:]}")
            low_mesh, low_source = tk.load(low_path), "Blender's primitive_uv_sphere_add(32, 16), its OBJ export"
        else:
            low_mesh, low_source = tk.uv_sphere(1.0, segments=32, rings=16), "tangentkit.uv_sphere(32, 16) (no Blender)"
            tk.save(low_mesh, low_path)
        low_mesh = tk.load(low_path)
        tangents = tk.corner_tangents(low_mesh.positions, low_mesh.normals, low_mesh.uvs, low_mesh.faces)
        extents = {"front": args.extent, "rear": args.extent}
        print(f"# scene: closed-form bumped sphere (cube sphere n={args.cube}, exact vertex normals) onto {low_source}; extents {args.extent} both ways")
        sphere_caster = tk.RayCaster(high_mesh)
    else:
        scene = bumped_torus(high_resolution=tuple(args.high))
        high_mesh, low_mesh = scene.high, scene.low
        tangents = tk.corner_tangents(scene.low.positions, scene.low.normals, scene.low.uvs, scene.low.faces)
        tk.save(scene.low, low_path)
    tk.save(high_mesh, high_path)
    print(f"# bake benchmark {time.strftime('%Y-%m-%d %H:%M')}, {threads} threads, high {high_mesh.n_faces} triangles (PLY), "
          f"low {low_mesh.n_faces} triangles (OBJ), samples {args.samples}, padding {DEFAULT_PADDING}")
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
        result = tk.bake_normal_map(high, low, size=size, samples=args.samples, **extents)  # builds the scene, overlapped with the raster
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
        def accuracy(image, frames):
            if args.scene == "sphere":
                errors, row["floor"] = sphere_errors(bumps, high_mesh, low_mesh, sphere_caster, image, frames, size, args.points)
                return errors
            errors = decode_errors(scene, image, tangents=frames, count=args.points)
            return errors.mean, errors.p99, errors.border_p99

        row["ours_err"] = accuracy(result.image, result.tangents)
        if other:
            best = min(other, key=lambda r: r["blender_end"])
            row.update(best, blender_runs=len(other))
            row["blender_err"] = accuracy(tk.read_image(best["output"])[..., :3], tangents)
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
    border = "seam p99" if args.scene == "sphere" else "border p99"
    floor = " high mesh's own mean deg | high mesh's own p99 deg |" if args.scene == "sphere" else ""
    print(f"| size | ours mean deg | ours p99 deg | ours {border} deg | Blender mean deg | Blender p99 deg | Blender {border} deg | ours/Blender p99 | ours/Blender {border} |{floor}")
    print("|---|---|---|---|---|---|---|---|---|" + ("---|---|" if floor else ""))
    for r in rows:
        ours = " | ".join(f"{v:.4f}" for v in r["ours_err"])
        theirs = " | ".join(f"{v:.4f}" for v in r["blender_err"]) if "blender_err" in r else "- | - | -"
        ratios = " | ".join(f"{a / b:.2f}" for a, b in zip(r["ours_err"][1:], r["blender_err"][1:])) if "blender_err" in r else "- | -"
        extra = " " + " | ".join(f"{v:.4f}" for v in r["floor"]) + " |" if floor else ""
        print(f"| {r['size']} | {ours} | {theirs} | {ratios} |{extra}")


if __name__ == "__main__":
    main()
