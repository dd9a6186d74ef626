"""Blender side of benchmarks/tangents.py (run with Blender's Python: bpy 4.5).

Usage: python _blender_suzanne.py LEVEL OUT.npz REPEATS
Makes Suzanne with UVs, subdivides it LEVEL times (Catmull-Clark), triangulates, shades smooth, then
times ``Mesh.calc_tangents()`` alone (best of REPEATS) and writes per-corner float32 positions,
normals, uvs, tangents (xyz, w = bitangent_sign) and the time.
"""

import sys
import time

import bpy
import numpy as np

level, out, repeats = int(sys.argv[1]), sys.argv[2], int(sys.argv[3])
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.mesh.primitive_monkey_add(calc_uvs=True)
obj = bpy.context.active_object
if level:
    subdivision = obj.modifiers.new("subdivision", "SUBSURF")
    subdivision.levels = subdivision.render_levels = level
obj.modifiers.new("triangulate", "TRIANGULATE")
bpy.ops.object.shade_smooth()
depsgraph = bpy.context.evaluated_depsgraph_get()
mesh = bpy.data.meshes.new_from_object(obj.evaluated_get(depsgraph))
loops = len(mesh.loops)
assert loops == 3 * len(mesh.polygons)
vertex = np.empty(loops, np.int32)
mesh.loops.foreach_get("vertex_index", vertex)
positions = np.empty(3 * len(mesh.vertices), np.float32)
mesh.vertices.foreach_get("co", positions)
normals = np.empty(3 * loops, np.float32)
mesh.corner_normals.foreach_get("vector", normals)
uvs = np.empty(2 * loops, np.float32)
mesh.uv_layers.active.data.foreach_get("uv", uvs)
best = float("inf")
for _ in range(repeats):
    start = time.perf_counter()
    mesh.calc_tangents()
    best = min(best, time.perf_counter() - start)
tangents = np.empty(3 * loops, np.float32)
mesh.loops.foreach_get("tangent", tangents)
sign = np.empty(loops, np.float32)
mesh.loops.foreach_get("bitangent_sign", sign)
np.savez(
    out,
    positions=positions.reshape(-1, 3)[vertex],
    normals=normals.reshape(-1, 3),
    uvs=uvs.reshape(-1, 2),
    tangents=np.column_stack([tangents.reshape(-1, 3), sign]),
    seconds=best,
)
