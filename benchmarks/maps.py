"""Benchmark: the maps other than the normal map, against Blender 4.5's Cycles AO bake, same files, same run.

Scene (``--scene``): the bumped torus of ``tangentkit.scenes`` (the default; the torus shades itself on
its inner side, so AO is not trivially 1), or one of ``benchmarks/unwrap.py``'s meshes as the high mesh
(``--triangles`` of them) over a coarse version of the same shape, unwrapped by ``tangentkit.unwrap``:
``scan`` (a bumpy blob with every vertex jittered and eight holes, over the 2k-triangle blob without
jitter or holes) or ``sharp`` (a box and a capped cylinder with 90-degree edges and small bumps over the
1k-triangle part). High mesh as PLY, low mesh as OBJ, written to a temporary folder and read from there
by both bakers.

It prints:

* **maps from one pass**: a warm in-process ``tangentkit.bake`` of ``normal`` alone and of ``normal,
  height, position, curvature, id`` together at ``--size``, ``--repeat`` alternating runs, best and median,
  and the ratio of the best runs and the median of each pair's ratio (the issue's bar: at most 1.2x the
  normal map alone), and the process CPU seconds of each bake (all threads; steadier on a shared machine);
* **AO**: ``tangentkit bake --maps ao --rays R`` as a fresh process (load, bake, write EXR) and
  Blender's process (``bpy.ops.object.bake(type="AO")``, selected to active, ``R`` samples, the world's
  AO distance set beyond the scene), process wall times at ``--size``; the AO rays' rate in our bake
  against embreex's raw occlusion rate on the same rays;
* **where the AO ray stage's time goes**: the same in-process AO bake with the embreex occlusion calls,
  the AO ray generation kernel and the open-fraction kernel timed (thread-seconds, summed over the
  bake's threads), beside the primary rays' cast and the stage's wall time times its threads;
* **noise**: at ``--noise-size``, each baker's RMS difference against its own converged bake (1024 rays
  or samples) at 16, 64 and 256, over the covered texels;
* **id and color** (``--only id``): ``tangentkit bake --maps id`` / ``--maps color`` as fresh processes
  against Blender's processes baking the same OBJ (Cycles ``EMIT`` of per-part emission materials for
  ``id``; ``DIFFUSE`` with only the colour pass for the base-colour texture; ``EMIT`` of the colour
  attribute for vertex colours), at ``--size``, one sample per texel, 8-bit sRGB PNGs (id: non-colour).
  The high mesh is the bumped torus cut open along its seams, with UVs ``(theta, phi) / 2 pi``, six parts
  (sectors of the ring), a smooth procedural texture and vertex colours of the same function. Error
  against the closed form at each covered texel's low point: id, the share of texels more than 0.02 rad
  from a sector border whose colour is not exactly their sector's; colour, the RMS in 8-bit levels;
* **groups** (``--only groups``): the Embree question of bake groups: one scene per group (what
  ``tangentkit.bake`` does) against one scene of every part where a ray whose hit belongs to another
  group is cast again from just past that hit (embreex has no geometry masks or filter callbacks),
  build plus cast, on interpenetrating copies of the torus.

Usage::

    PYTHONPATH=src python benchmarks/maps.py [--size 2048] [--scene torus|scan|sharp] [--high 570 285] [--triangles 100000]
        [--rays 64] [--noise-size 256] [--only ao,id,groups] [--skip-ao]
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
from tangentkit.bench.peers import CYCLES_TARGET
from tangentkit.scenes import bumped_torus

BLENDER_SCRIPT = CYCLES_TARGET + r"""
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
image = bake_target(low, [high], config["size"], config["samples"])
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


ID_COLOR_SCRIPT = CYCLES_TARGET + r"""
import json, sys, time
started = time.perf_counter()
import bpy
config = json.loads(sys.argv[-1])
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.wm.obj_import(filepath=config["high"], forward_axis="Y", up_axis="Z", use_split_objects=True)
highs = list(bpy.context.selected_objects)
bpy.ops.wm.obj_import(filepath=config["low"], forward_axis="Y", up_axis="Z")
low = bpy.context.selected_objects[0]
for obj in highs + [low]:
    obj.data.shade_smooth()
mode = config["mode"]
for obj in highs:
    if mode == "texture":
        continue  # the importer's material: map_Kd -> Image Texture -> Base Color
    material = bpy.data.materials.new(obj.name)
    material.use_nodes = True
    nodes, links = material.node_tree.nodes, material.node_tree.links
    nodes.clear()
    emission = nodes.new("ShaderNodeEmission")
    output = nodes.new("ShaderNodeOutputMaterial")
    links.new(emission.outputs["Emission"], output.inputs["Surface"])
    if mode == "id":
        emission.inputs["Color"].default_value = (*config["colors"][obj.name], 1.0)
    else:
        attribute = nodes.new("ShaderNodeVertexColor")
        links.new(attribute.outputs["Color"], emission.inputs["Color"])
    obj.data.materials.clear()
    obj.data.materials.append(material)
image = bake_target(low, highs, config["size"], 1, float_buffer=False, color_space="Non-Color" if mode == "id" else "sRGB")
scene = bpy.context.scene
scene.render.bake.use_pass_direct = False
scene.render.bake.use_pass_indirect = False
scene.render.bake.use_pass_color = True
t1 = time.perf_counter()
bpy.ops.object.bake(type="DIFFUSE" if mode == "texture" else "EMIT", use_selected_to_active=True, cage_extrusion=config["front"],
                    max_ray_distance=config["front"] + config["rear"], margin=16, margin_type="EXTEND")
baked = time.perf_counter() - t1
image.filepath_raw = config["output"]
image.file_format = "PNG"
image.save()
print("RESULT " + json.dumps({"bake": baked, "in_process": time.perf_counter() - started}))
"""

SECTORS = 6


def texture_function(u, v):
    """The procedural base colour (sRGB values in [0, 1]) of the id/color scene, of the high UVs."""
    tau = 2 * np.pi
    return np.stack([0.5 + 0.4 * np.sin(tau * 3 * u) * np.cos(tau * v), 0.5 + 0.4 * np.cos(tau * 2 * u + 1.0), 0.3 + 0.25 * np.sin(tau * 2 * v) + 0.2 * u], axis=-1)


def write_textured_torus(folder: Path, resolution, texture_size=1024):
    """The bumped torus of ``bumped_torus`` as an OBJ cut along its seams (so UVs do not wrap), with
    ``o`` parts (ring sectors), vertex colours and a ``map_Kd`` texture, all of ``texture_function``."""
    from tangentkit import scenes

    a, b = resolution
    scene = bumped_torus(high_resolution=(8, 4))
    s, t = np.meshgrid(np.arange(a + 1) / a, np.arange(b + 1) / b, indexing="xy")
    s, t = s.ravel(), t.ravel()
    positions = scenes._surface(s * 2 * np.pi, t * 2 * np.pi, scene.major, scene.minor, scene.amplitude, scene.waves)
    colors = np.clip(texture_function(s, t), 0, 1)
    i, j = np.meshgrid(np.arange(a), np.arange(b), indexing="xy")
    corner = (j * (a + 1) + i).ravel()
    quads = np.column_stack([corner, corner + 1, corner + a + 2, corner + a + 1])
    sector = (i.ravel() * SECTORS) // a
    lines = ["mtllib high.mtl"]
    lines += [f"v {x:.7f} {y:.7f} {z:.7f} {r:.5f} {g:.5f} {bb:.5f}" for (x, y, z), (r, g, bb) in zip(positions.tolist(), colors.tolist())]
    lines += [f"vt {u:.7f} {v:.7f}" for u, v in zip(s.tolist(), t.tolist())]
    for part in range(SECTORS):
        lines += [f"o part{part}", "usemtl skin"]
        lines += ["f " + " ".join(f"{k + 1}/{k + 1}" for k in quad) for quad in quads[sector == part].tolist()]
    (folder / "high.obj").write_text("\n".join(lines) + "\n")
    (folder / "high.mtl").write_text("newmtl skin\nKd 0.8 0.8 0.8\nmap_Kd skin.png\n")
    column, row = np.meshgrid(np.arange(texture_size), np.arange(texture_size))
    image = texture_function((column + 0.5) / texture_size, 1 - (row + 0.5) / texture_size)
    tk.write_image(folder / "skin.png", image, bits=8, color_space="sRGB")
    tk.save(scene.low, folder / "low.obj")
    return folder / "high.obj", folder / "low.obj", scene


def torus_angles(points, major):
    theta = np.arctan2(points[:, 1], points[:, 0]) % (2 * np.pi)
    phi = np.arctan2(points[:, 2], np.hypot(points[:, 0], points[:, 1]) - major) % (2 * np.pi)
    return theta, phi


def id_and_color(args, blender, folder):
    from tangentkit.bake.id import part_color

    high_path, low_path, scene = write_textured_torus(folder, tuple(args.high))
    high, low = tk.load(high_path), tk.load(low_path)
    print()
    print(f"# id and color: high {high.n_faces} triangles in {len(high.part_names)} parts with vertex colours and a 1024^2 texture (OBJ), low {low.n_faces}, at {args.size}")
    raster = tk.rasterize_uv(low.uvs, low.faces, args.size, args.size, samples=1)
    keep = ~raster.conservative
    points = np.einsum("kc,kcj->kj", raster.barycentrics[keep], low.positions[low.faces[raster.triangles[keep]]])
    texels = raster.texels[keep]
    theta, phi = torus_angles(points, scene.major)
    truth_color = texture_function(theta / (2 * np.pi), phi / (2 * np.pi))
    sector = np.minimum((theta / (2 * np.pi) * SECTORS).astype(int), SECTORS - 1)
    truth_id = np.array([part_color(f"part{k}") for k in range(SECTORS)])[sector]
    edge = np.abs(theta / (2 * np.pi) * SECTORS - np.round(theta / (2 * np.pi) * SECTORS)) * 2 * np.pi / SECTORS
    inner = edge > 0.02
    extents = tk.bake(high, low, maps=("id",), size=16)  # the ray extents Blender is given too
    rows = []
    for label, mode, maps, extra in (("id", "id", "id", []), ("color (texture)", "texture", "color", []), ("color (vertex colours)", "vertex", "color", [])):
        ours_high = high_path
        if mode == "vertex":  # the same OBJ without its material library: the colour map falls back to the vertex colours
            ours_high = folder / "high_vertex.obj"
            ours_high.write_text(high_path.read_text().replace("mtllib high.mtl\n", "", 1))
        times, blender_times, blender_bakes = [], [], []
        for _ in range(args.repeat):  # alternating
            out = folder / f"ours_{mode}.png"
            begin = time.perf_counter()
            done = subprocess.run([sys.executable, "-m", "tangentkit", "bake", str(ours_high), str(low_path), "-o", str(out), "--size", str(args.size),
                                   "--maps", maps, "--bits", "8", "--front", repr(extents.front), "--rear", repr(extents.rear)], capture_output=True, text=True)
            times.append(time.perf_counter() - begin)
            if done.returncode:
                raise SystemExit(f"tangentkit bake failed: {done.stderr.strip()[-500:]}")
            if blender:
                config = {"high": str(ours_high), "low": str(low_path), "size": args.size, "mode": mode, "front": extents.front, "rear": extents.rear,
                          "output": str(folder / f"blender_{mode}.png"), "colors": {f"part{k}": part_color(f"part{k}") for k in range(SECTORS)}}
                begin = time.perf_counter()
                run = subprocess.run([blender, "-c", ID_COLOR_SCRIPT, json.dumps(config)], capture_output=True, text=True)
                blender_times.append(time.perf_counter() - begin)
                if run.returncode or "RESULT " not in run.stdout:
                    raise SystemExit(f"Blender failed: {run.stderr.strip()[-800:]}")
                blender_bakes.append(json.loads(run.stdout.split("RESULT ")[-1].splitlines()[0])["bake"])
        images = {"ours": tk.read_image(folder / f"ours_{mode}.png")}
        if blender:
            images["Blender"] = tk.read_image(folder / f"blender_{mode}.png")
        errors = {}
        for who, image in images.items():
            values = image.reshape(-1, image.shape[-1])[texels, :3].astype(np.float64)
            if mode == "id":
                wrong = np.any(np.abs(values[inner] - truth_id[inner]) > 0.5 / 255, axis=1)
                errors[who] = f"{100 * wrong.mean():.3f}% wrong"
            else:
                errors[who] = f"RMS {255 * np.sqrt(np.mean((values - truth_color) ** 2)):.2f} levels"
        between = f"{255 * np.sqrt(np.mean((images['ours'] - images['Blender'])[..., :3].reshape(-1, 3)[texels] ** 2)):.2f}" if blender else "-"
        rows.append((label, float(np.median(times)), float(np.median(blender_times)) if blender_times else None,
                     float(np.median(blender_bakes)) if blender_bakes else None, errors, between))
    print(f"| map at {args.size} | ours process s | Blender process s | Blender bake call s | ours/Blender | ours error | Blender error | ours vs Blender RMS (8-bit levels) |")
    print("|---|---|---|---|---|---|---|---|")
    for label, ours, theirs, bake_call, errors, between in rows:
        print(f"| {label} | {ours:.2f} | {theirs:.2f} | {bake_call:.2f} | {ours / theirs:.2f} | {errors['ours']} | {errors.get('Blender', '-')} | {between} |" if theirs else
              f"| {label} | {ours:.2f} | - | - | - | {errors['ours']} | - | - |")


def groups_embree(args):
    """One Embree scene per bake group against one scene with rays re-cast past other groups' hits."""
    from tangentkit.bake.rays import GroupedRays, HighSurface, RayModel, cast_samples, match_groups

    count = 4
    scene = bumped_torus(high_resolution=tuple(args.high))
    # copies of the torus turned about the x axis: each one passes through the others
    highs, lows = [], []
    for k in range(count):
        angle = np.pi * k / count
        rotation = np.array([[1, 0, 0], [0, np.cos(angle), -np.sin(angle)], [0, np.sin(angle), np.cos(angle)]])
        highs.append(scene.high.replace(positions=scene.high.positions @ rotation.T, normals=scene.high.normals @ rotation.T))
        # each low copy in its own quarter of UV space
        uv = scene.low.uvs * 0.5 + [0.5 * (k % 2), 0.5 * (k // 2)]
        lows.append(scene.low.replace(positions=scene.low.positions @ rotation.T, normals=scene.low.normals @ rotation.T, uvs=uv))

    def joined(meshes, side):
        offsets = np.cumsum([0] + [m.n_vertices for m in meshes[:-1]])
        return tk.Mesh(np.concatenate([m.positions for m in meshes]), np.concatenate([m.faces + o for m, o in zip(meshes, offsets)]),
                       normals=np.concatenate([m.normals for m in meshes]), uvs=None if side == "high" else np.concatenate([m.uvs for m in meshes]),
                       parts=np.concatenate([np.full(m.n_faces, i) for i, m in enumerate(meshes)]), part_names=tuple(f"t{i}_{side}" for i in range(count)))

    high, low = joined(highs, "high"), joined(lows, "low")
    groups = match_groups(high, low)
    raster = tk.rasterize_uv(low.uvs, low.faces, args.size, args.size, samples=1)
    triangles, weights = np.ascontiguousarray(raster.triangles, dtype=np.int64), np.ascontiguousarray(raster.barycentrics, dtype=np.float64)
    surface = HighSurface.of(high)
    front, rear = 0.06, 0.06
    chunk = 1 << 16
    per_group, with_whole = "one scene per group (their scenes only)", "one scene per group, and the whole scene besides"
    results = {per_group: [], with_whole: [], "one scene, re-cast past other groups": []}
    for _ in range(args.repeat):
        for label in (per_group, with_whole):
            begin = time.perf_counter()
            caster = tk.RayCaster(high) if label == with_whole else None  # every low face is grouped: the whole scene is not cast at
            grouped = GroupedRays(low, low.normals, high, surface, groups, caster=caster, front=front, rear=rear, cage=None, threads=None)
            with ThreadPoolExecutor(os.cpu_count()) as pool:
                first = list(pool.map(lambda a: grouped(triangles[a : a + chunk], weights[a : a + chunk]), range(0, len(triangles), chunk)))
            results[label].append(time.perf_counter() - begin)

        begin = time.perf_counter()
        caster = tk.RayCaster(high)
        model = RayModel.of(low, low.normals, caster=caster, front=front, rear=rear)

        def filtered(a):
            t, w = triangles[a : a + chunk], weights[a : a + chunk]
            hits = cast_samples(model, caster, surface, t, w)
            want = groups.low[t]
            found, tri, offsets = hits.found.copy(), hits.triangles.copy(), hits.offsets.copy()
            wrong = found & (groups.high[np.maximum(tri, 0)] != want)
            gone = np.zeros(len(t))  # distance already travelled past other groups' hits
            while wrong.any():  # cast again from just past the foreign hit, for what is left of the ray
                rows = np.flatnonzero(wrong)
                start = front - offsets[rows] + 1e-6
                origin = (np.einsum("kc,kcj->kj", w[rows], low.positions[low.faces[t[rows]]]) + front * np.einsum("kc,kcj->kj", w[rows], model.directions[low.faces[t[rows]]])) + hits.directions[rows] * start[:, None]
                again = caster.first_hit(origin, hits.directions[rows], max_distance=np.maximum(front + rear - start, 1e-9))
                gone[rows] = start
                tri[rows] = again.triangles
                found[rows] = again.triangles >= 0
                offsets[rows] = np.where(found[rows], front - (start + again.distances), np.nan)
                wrong = found & (groups.high[np.maximum(tri, 0)] != want)
            return found

        with ThreadPoolExecutor(os.cpu_count()) as pool:
            second = list(pool.map(filtered, range(0, len(triangles), chunk)))
        results["one scene, re-cast past other groups"].append(time.perf_counter() - begin)
    agree = float(np.mean(np.concatenate([h.found for h in first]) == np.concatenate(second)))
    print()
    print(f"# bake groups: {count} interpenetrating tori, high {high.n_faces} triangles, low {low.n_faces}, {len(triangles)} rays at {args.size}, build + cast, median of {args.repeat}")
    print("| Embree layout | s |")
    print("|---|---|")
    for label, times in results.items():
        print(f"| {label} | {np.median(times):.2f} |")
    print(f"# the two agree on hit / miss for {100 * agree:.2f}% of the rays (extents: fixed front = rear = {front})")


def scene_meshes(name: str, grid, triangles: int) -> tuple[tk.Mesh, tk.Mesh]:
    """The benchmark's (high, low) pair: the bumped torus, or unwrap.py's scan or sharp part over a coarse
    version of its shape (its UVs from tangentkit.unwrap)."""
    if name == "torus":
        scene = bumped_torus(high_resolution=tuple(grid))
        return scene.high, scene.low
    sys.path.insert(0, str(Path(__file__).parent))
    import _organic
    from unwrap import scan, sharp

    if name == "scan":
        high = tk.Mesh(*scan(triangles))
        low = tk.Mesh(*_organic.blob(2000, seed=3))  # scan()'s blob (seed 3), without its jitter and holes
    else:
        positions, faces = sharp(triangles)
        bumps = 0.004 * _organic._bumps(positions / np.linalg.norm(positions - positions.mean(axis=0), axis=1, keepdims=True), 5, 24, 40.0)
        high = tk.Mesh(positions, faces)
        high = high.replace(positions=positions + bumps[:, None] * high.vertex_normals())
        low = tk.Mesh(*sharp(1000))
    return high, tk.unwrap(low.with_normals()).mesh


def rms(a, b, mask):
    return float(np.sqrt(np.mean((a[mask].astype(np.float64) - b[mask]) ** 2)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--size", type=int, default=2048, help="map width and height, texels (default: %(default)s)")
    parser.add_argument("--scene", choices=("torus", "scan", "sharp"), default="torus", help="the high/low pair (default: %(default)s)")
    parser.add_argument("--high", type=int, nargs=2, default=[570, 285], help="the torus's high grid, 2*a*b triangles (default: 570 285)")
    parser.add_argument("--triangles", type=int, default=100_000, help="the scan's or sharp part's high triangles, about (default: %(default)s)")
    parser.add_argument("--rays", type=int, default=64, help="AO rays per texel (default: %(default)s)")
    parser.add_argument("--noise-size", type=int, default=256, help="map size of the noise table (default: %(default)s)")
    parser.add_argument("--repeat", type=int, default=2, help="alternating runs of the maps-from-one-pass table (default: %(default)s)")
    parser.add_argument("--only", default="ao", help="comma-separated sections: ao (one pass, AO, noise), id (id and color), groups")
    parser.add_argument("--skip-ao", action="store_true", help="in the ao section, print only the maps-from-one-pass table")
    args = parser.parse_args()
    threads = os.cpu_count() or 1
    blender = blender_python()
    sections = set(args.only.split(","))
    if "id" in sections or "groups" in sections:
        print(f"# maps benchmark {time.strftime('%Y-%m-%d %H:%M')}, {threads} threads")
        print(f"# Blender: {blender or 'not available (set TANGENTKIT_BLENDER_PYTHON)'}")
        if "id" in sections:
            id_and_color(args, blender, Path(tempfile.mkdtemp(prefix="tangentkit-maps-")))
        if "groups" in sections:
            groups_embree(args)
        if "ao" not in sections:
            return
    scene_high, scene_low = scene_meshes(args.scene, args.high, args.triangles)
    folder = Path(tempfile.mkdtemp(prefix="tangentkit-maps-"))
    high_path, low_path = folder / "high.ply", folder / "low.obj"
    tk.save(scene_high, high_path)
    tk.save(scene_low, low_path)
    high, low = tk.load(high_path), tk.load(low_path)
    print(f"# maps benchmark {time.strftime('%Y-%m-%d %H:%M')}, {threads} threads, scene {args.scene}, high {high.n_faces} triangles (PLY), low {low.n_faces} (OBJ)")
    print(f"# Blender: {blender or 'not available (set TANGENTKIT_BLENDER_PYTHON)'}")
    caster = tk.RayCaster(high)
    tk.bake(high, low, maps=("normal", "height", "position", "curvature", "id", "ao"), size=64, rays=4, caster=caster)  # load kernels

    # maps from one pass
    costs, cpu = {}, {}
    for _ in range(args.repeat):  # alternating, so both see the same (shared, noisy) machine
        for label, maps in (("normal", ("normal",)), ("normal+height+position+curvature+id", ("normal", "height", "position", "curvature", "id"))):
            begin, begin_cpu = time.perf_counter(), time.process_time()
            tk.bake(high, low, maps=maps, size=args.size, caster=caster)
            costs.setdefault(label, []).append(time.perf_counter() - begin)
            cpu.setdefault(label, []).append(time.process_time() - begin_cpu)  # every thread of the process
    alone, alone_cpu = costs["normal"], cpu["normal"]
    print()
    print(f"| maps at {args.size} (warm, scene built, {args.repeat} alternating runs) | best s | median s | x normal alone (best) | x normal alone (median of pairs) "
          "| process CPU s (median) | CPU x normal alone (median of pairs) |")
    print("|---|---|---|---|---|---|---|")
    for label, values in costs.items():
        pairs = np.median(np.array(values) / np.array(alone))
        cpu_pairs = np.median(np.array(cpu[label]) / np.array(alone_cpu))
        print(f"| {label} | {min(values):.2f} | {np.median(values):.2f} | {min(values) / min(alone):.2f} | {pairs:.2f} | {np.median(cpu[label]):.2f} | {cpu_pairs:.2f} |")
    print(f"# load average at the end: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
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
