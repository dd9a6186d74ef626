"""Blender side of benchmarks/io.py (run with Blender's Python: bpy 4.5).

Usage: python _blender_export.py LEVEL FOLDER
Makes Suzanne with UVs, subdivides it LEVEL times (Catmull-Clark), shades it smooth, and writes it
with Blender's own exporters, triangulated: FOLDER/suzanne.obj (UVs, normals) and FOLDER/suzanne.ply
(binary, UVs, normals).
"""

import sys

import bpy

level, folder = int(sys.argv[1]), sys.argv[2]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.mesh.primitive_monkey_add(calc_uvs=True)
obj = bpy.context.active_object
subdivision = obj.modifiers.new("subdivision", "SUBSURF")
subdivision.levels = subdivision.render_levels = level
bpy.ops.object.shade_smooth()
bpy.ops.wm.obj_export(filepath=f"{folder}/suzanne.obj", export_triangulated_mesh=True, export_materials=False)
bpy.ops.wm.ply_export(filepath=f"{folder}/suzanne.ply", export_triangulated_mesh=True, ascii_format=False)
