"""Make ``blender_vertex_normals.npz``: the vertex normals Blender computes for a mesh file without normals.

Run with Blender's Python (bpy 4.5, never a dependency of tangentkit or its tests):
``/path/to/bpy-venv/bin/python tests/data/normals/make_blender_vertex_normals.py``. The tests read the committed file.

Blender's Suzanne, subdivided once (simple, so the triangles are of many shapes and sizes), its vertices
displaced by a fixed pseudo-random offset (so no two corner angles or areas are alike) and triangulated,
is written as an OBJ without normals and UVs (``blender_vertex_normals.obj``); Blender then imports that
file as a user would and its smooth vertex normals (``Mesh.vertex_normals``, float32, in the file's
vertex order) are saved with the positions it read.
"""

from pathlib import Path

import bpy
import numpy as np

HERE = Path(__file__).parent
OBJ = HERE / "blender_vertex_normals.obj"

bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.mesh.primitive_monkey_add()
suzanne = bpy.context.active_object
suzanne.modifiers.new("subdivide", "SUBSURF").subdivision_type = "SIMPLE"
suzanne.modifiers["subdivide"].levels = 1
suzanne.modifiers.new("triangulate", "TRIANGULATE")
bpy.ops.object.convert(target="MESH")
mesh = suzanne.data
rng = np.random.default_rng(11)
co = np.empty(3 * len(mesh.vertices))
mesh.vertices.foreach_get("co", co)
co = co.reshape(-1, 3) + rng.uniform(-0.02, 0.02, (len(mesh.vertices), 3))
mesh.vertices.foreach_set("co", co.ravel())
mesh.update()
bpy.ops.wm.obj_export(filepath=str(OBJ), export_normals=False, export_uv=False, export_materials=False, export_selected_objects=False)

bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.wm.obj_import(filepath=str(OBJ))
imported = bpy.context.selected_objects[0].data
positions = np.empty(3 * len(imported.vertices), np.float32)
imported.vertices.foreach_get("co", positions)
normals = np.empty(3 * len(imported.vertices), np.float32)
imported.vertex_normals.foreach_get("vector", normals)
faces = np.empty(3 * len(imported.polygons), np.int64)
imported.polygons.foreach_get("vertices", faces)
np.savez_compressed(HERE / "blender_vertex_normals.npz", positions=positions.reshape(-1, 3), normals=normals.reshape(-1, 3), faces=faces.reshape(-1, 3))
print(f"{OBJ.name}: {len(imported.vertices)} vertices, {len(imported.polygons)} triangles")
