"""Make ``blender_suzanne_fin.npz``: Blender's own Suzanne with two zero-normal corners, and Blender's tangents.

Run with Blender's Python (bpy 4.5, never a dependency of tangentkit or its tests):
``/path/to/bpy-venv/bin/python tests/data/make_blender_suzanne.py``. The tests read the committed file.

Blender's Suzanne (``primitive_monkey_add(calc_uvs=True)``, triangulated by the Triangulate modifier) gets
a fin: a new vertex beside its first edge and two triangles on that edge facing opposite ways, which is
how a zero normal happens in real files (faces that coincide back to back, left by an extrusion or a
bad merge). Suzanne's coordinates are binary fractions and so is the fin's offset, so the two face
normals cancel exactly: Blender's smooth corner normals at the fin's vertex are exactly zero (two
corners). ``Mesh.calc_tangents()`` (Blender's MikkTSpace) computes tangents for every corner, and this
script saves per corner, unindexed (face k is rows 3k .. 3k+2), float32 ``positions``, ``normals``
(Blender's ``corner_normals``), ``uvs`` and ``tangents`` (xyz and ``bitangent_sign``), the format of the
other reference files.
"""

from pathlib import Path

import bpy
import numpy as np

OUT = Path(__file__).parent / "blender_suzanne_fin.npz"

bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.mesh.primitive_monkey_add(calc_uvs=True)
suzanne = bpy.context.active_object
suzanne.modifiers.new("triangulate", "TRIANGULATE")
triangulated = bpy.data.meshes.new_from_object(suzanne.evaluated_get(bpy.context.evaluated_depsgraph_get()))
positions = np.empty(3 * len(triangulated.vertices))
triangulated.vertices.foreach_get("co", positions)
positions = positions.reshape(-1, 3)
faces = np.empty(len(triangulated.loops), np.int64)
triangulated.loops.foreach_get("vertex_index", faces)
faces = faces.reshape(-1, 3)
uvs = np.empty(2 * len(triangulated.loops))
triangulated.uv_layers.active.data.foreach_get("uv", uvs)
uvs = uvs.reshape(-1, 2)

# the fin: vertex x beside the edge (a, b) of the first triangle, triangles (a, b, x) and (b, a, x)
a, b = faces[0, 0], faces[0, 1]
x = (positions[a] + positions[b]) / 2 + np.array([0.0, -0.125, 0.0625])
fin = len(positions)
positions = np.vstack([positions, x])
faces = np.vstack([faces, [[a, b, fin], [b, a, fin]]])
uvs = np.vstack([uvs, [[0.1, 0.1], [0.2, 0.1], [0.15, 0.2], [0.2, 0.1], [0.1, 0.1], [0.15, 0.2]]])

mesh = bpy.data.meshes.new("suzanne_fin")
mesh.from_pydata(positions.tolist(), [], faces.tolist())
mesh.uv_layers.new().data.foreach_set("uv", uvs.ravel())
mesh.polygons.foreach_set("use_smooth", np.ones(len(mesh.polygons), bool))
mesh.update()
loops = len(mesh.loops)
vertex = np.empty(loops, np.int64)
mesh.loops.foreach_get("vertex_index", vertex)
corner_positions = np.empty(3 * len(mesh.vertices), np.float32)
mesh.vertices.foreach_get("co", corner_positions)
normals = np.empty(3 * loops, np.float32)
mesh.corner_normals.foreach_get("vector", normals)
normals = normals.reshape(-1, 3)
corner_uvs = np.empty(2 * loops, np.float32)
mesh.uv_layers.active.data.foreach_get("uv", corner_uvs)
mesh.calc_tangents()
tangents = np.empty(3 * loops, np.float32)
mesh.loops.foreach_get("tangent", tangents)
sign = np.empty(loops, np.float32)
mesh.loops.foreach_get("bitangent_sign", sign)
zero = int((~normals.any(axis=1)).sum())
assert zero == 2, f"expected two zero-normal corners, got {zero}"
np.savez_compressed(
    OUT,
    positions=corner_positions.reshape(-1, 3)[vertex],
    normals=normals,
    uvs=corner_uvs.reshape(-1, 2),
    tangents=np.column_stack([tangents.reshape(-1, 3), sign]),
)
print(f"{OUT.name}: {loops // 3} triangles, {zero} zero-normal corners, Blender {bpy.app.version_string}")
