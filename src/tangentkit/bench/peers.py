"""The bench's peers, each run where it is installed: Blender (bpy) for tangents and bakes, xatlas's
defaults for unwrapping, embreex's raw ray rate as the ceiling of the bake's ray stage."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

# Blender's side of a Cycles selected-to-active bake, prepended to every Blender script that bakes (the
# bench's peer, benchmarks/bake.py and benchmarks/maps.py): one definition of the target set-up.
CYCLES_TARGET = r'''
import bpy


def bake_target(low, highs, size, samples, *, float_buffer=True, color_space="Non-Color"):
    """Cycles on the CPU at ``samples`` (no denoising); a new ``size`` x ``size`` image as the active image
    node of ``low``'s only material; ``highs`` selected and ``low`` active (selected to active). The image."""
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = samples
    scene.cycles.use_denoising = False
    image = bpy.data.images.new("bake", width=size, height=size, float_buffer=float_buffer, alpha=False)
    image.colorspace_settings.name = color_space
    material = bpy.data.materials.new("bake")
    material.use_nodes = True
    node = material.node_tree.nodes.new("ShaderNodeTexImage")
    node.image = image
    material.node_tree.nodes.active = node
    low.data.materials.clear()
    low.data.materials.append(material)
    bpy.ops.object.select_all(action="DESELECT")
    for obj in highs:
        obj.select_set(True)
    low.select_set(True)
    bpy.context.view_layer.objects.active = low
    return image
'''

# run by Blender's Python: {"tangents": OBJ, "tangents_out": NPZ} and/or {"bake": {...}}; prints RESULT <json>
BLENDER_SCRIPT = CYCLES_TARGET + r"""
import json, sys, time
import bpy
import numpy as np

config = json.loads(sys.argv[-1])
out = {}


def load(path):
    before = set(bpy.data.objects)
    if path.endswith(".ply"):
        bpy.ops.wm.ply_import(filepath=path, forward_axis="Y", up_axis="Z")
    else:
        bpy.ops.wm.obj_import(filepath=path, forward_axis="Y", up_axis="Z")
    (obj,) = set(bpy.data.objects) - before
    return obj


if "tangents" in config:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    mesh = load(config["tangents"]).data
    start = time.perf_counter()
    mesh.calc_tangents()
    out["tangents_seconds"] = time.perf_counter() - start
    n = len(mesh.loops)
    tangents, signs, uvs = np.empty(3 * n), np.empty(n), np.empty(2 * n)
    mesh.loops.foreach_get("tangent", tangents)
    mesh.loops.foreach_get("bitangent_sign", signs)
    mesh.uv_layers.active.data.foreach_get("uv", uvs)
    np.savez(config["tangents_out"], tangents=tangents.reshape(-1, 3), signs=signs, uvs=uvs.reshape(-1, 2))

if "bake" in config:
    job = config["bake"]
    bpy.ops.wm.read_factory_settings(use_empty=True)
    high, low = load(job["high"]), load(job["low"])
    for obj in (high, low):
        obj.data.shade_smooth()
    image = bake_target(low, [high], job["size"], job["samples"])
    start = time.perf_counter()
    bpy.ops.object.bake(
        type="NORMAL", use_selected_to_active=True, cage_extrusion=job["front"], max_ray_distance=job["front"] + job["rear"],
        margin=16, margin_type="EXTEND", normal_space="TANGENT", normal_r="POS_X", normal_g="POS_Y", normal_b="POS_Z",
    )
    out["bake_seconds"] = time.perf_counter() - start
    image.filepath_raw = job["output"]
    image.file_format = "OPEN_EXR"
    image.save()
print("RESULT " + json.dumps(out))
"""


def blender_python() -> str | None:
    """A Python that imports bpy: ``$TANGENTKIT_BLENDER_PYTHON``, else this one when bpy is importable, else None."""
    path = os.environ.get("TANGENTKIT_BLENDER_PYTHON")
    if path and Path(path).exists():
        return path
    import importlib.util

    return sys.executable if importlib.util.find_spec("bpy") is not None else None


def run_blender(python: str, config: dict, folder: Path, *, timeout: float = 900.0) -> dict:
    """Run :data:`BLENDER_SCRIPT` with ``config`` in a fresh process; its RESULT, plus the process's wall time."""
    script = folder / "blender_job.py"
    script.write_text(BLENDER_SCRIPT)
    start = time.perf_counter()
    done = subprocess.run([python, str(script), json.dumps(config)], capture_output=True, text=True, timeout=timeout)
    wall = time.perf_counter() - start
    lines = [line for line in done.stdout.splitlines() if line.startswith("RESULT ")]
    if done.returncode or not lines:
        raise RuntimeError(f"Blender exited {done.returncode}: {(done.stderr or done.stdout).strip()[-400:]}")
    return {**json.loads(lines[-1][len("RESULT "):]), "process_seconds": wall}


def xatlas_pack(mesh, resolution: int, padding: int, positions=None) -> tuple:
    """xatlas with its default chart and pack options (only resolution and padding set), on ``positions``
    (float32, default the mesh's own): ``(seconds, atlas, vertex_map, faces, corner_texels, utilization)``,
    the faces as int64 and the corner texels ``(m, 3, 2)`` in the atlas's pixels, utilization the UV area
    over every atlas's texels. Also the baseline of ``benchmarks/unwrap.py``."""
    import xatlas

    atlas = xatlas.Atlas()
    atlas.add_mesh(mesh.positions.astype(np.float32) if positions is None else positions, mesh.faces.astype(np.uint32))
    pack = xatlas.PackOptions()
    pack.resolution = resolution
    pack.padding = padding
    start = time.perf_counter()
    atlas.generate(xatlas.ChartOptions(), pack)
    seconds = time.perf_counter() - start
    vertex_map, faces, uvs = atlas.get_mesh(0)
    faces = faces.astype(np.int64)
    t = (uvs.astype(np.float64) * (atlas.width, atlas.height))[faces]  # the binding divides by width and height
    d1, d2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    utilization = 0.5 * np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]).sum() / (atlas.width * atlas.height * atlas.atlas_count)
    return seconds, atlas, vertex_map.astype(np.int64), faces, t, float(utilization)


def xatlas_defaults(mesh, resolution: int, padding: int) -> dict:
    """:func:`xatlas_pack` of the mesh: time, charts, seam length (in units of sqrt(area), as
    :func:`tangentkit.unwrap` reports it) and utilization."""
    from ..unwrapping import seam_length

    seconds, atlas, vertex_map, faces, t, utilization = xatlas_pack(mesh, resolution, padding)
    return {"seconds": seconds, "charts": int(atlas.chart_count), "seam": float(seam_length(mesh.positions[vertex_map], faces, t)),
            "utilization": utilization}


def embree_raw_seconds(caster, low, raster, front: float, rear: float, threads: int) -> float:
    """Seconds embreex alone takes for a bake's rays (the raster's samples, smooth directions, the bake's
    extents), cast straight through its scene in batches on ``threads`` threads: no tangentkit code around it."""
    from ..bake import ray_directions
    from ..bake._kernels import lerp

    triangles = np.asarray(raster.triangles, np.int64)
    barycentrics = np.asarray(raster.barycentrics, np.float64)
    normals = low.normals if low.normals is not None else low.vertex_normals()
    points = lerp(low.positions, low.faces, triangles, barycentrics)
    directions = lerp(ray_directions(low, normals), low.faces, triangles, barycentrics)
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    centre, scale = caster.unit_box
    origins32 = np.ascontiguousarray((points + front * directions - centre) * scale, dtype=np.float32)
    directions32 = np.ascontiguousarray(-directions, dtype=np.float32)
    limits32 = np.full(len(points), (front + rear) * scale, dtype=np.float32)
    batch = 1 << 16

    def cast(start):
        stop = start + batch
        caster.cast_unit_box(origins32[start:stop], directions32[start:stop], limits32[start:stop].copy())

    cast(0)  # warm: a caster's first query (where a pickled one builds its scene) stays out of the time
    begin = time.perf_counter()
    with ThreadPoolExecutor(threads) as pool:
        list(pool.map(cast, range(0, len(points), batch)))
    return time.perf_counter() - begin
