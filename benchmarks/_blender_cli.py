"""Blender side of benchmarks/cli.py (run with Blender's Python: bpy 4.5). Each job is one process.

Usage::

    python _blender_cli.py scenes DIR             # writes the Blender-made benchmark files into DIR
    python _blender_cli.py bake HIGH LOW OUT.png SIZE EXTRUSION [OUT.glb]
    python _blender_cli.py tangents IN.ply OUT.glb
    python _blender_cli.py unwrap IN OUT.obj

``bake`` is what a Blender user runs: import both meshes, Cycles bake type NORMAL (tangent space),
selected to active, one sample per texel, cage extrusion EXTRUSION and ray distance 2 x EXTRUSION,
margin 16, save a 16-bit PNG; with OUT.glb also export the low mesh with its tangents and the map as its
normal texture. ``tangents``: import the PLY, ``calc_tangents``, export glTF with tangents.
``unwrap``: import, Smart UV Project, export OBJ. ``scenes`` makes the inputs (see benchmarks/cli.py).
"""

import math
import sys
from pathlib import Path

import bpy
import numpy as np


def reset():
    bpy.ops.wm.read_factory_settings(use_empty=True)


def import_mesh(path):
    before = set(bpy.data.objects)
    if path.lower().endswith(".ply"):
        bpy.ops.wm.ply_import(filepath=path)
    elif path.lower().endswith(".obj"):
        bpy.ops.wm.obj_import(filepath=path, forward_axis="Y", up_axis="Z")  # as written by export_obj
    else:
        bpy.ops.import_scene.gltf(filepath=path)
    (obj,) = set(bpy.data.objects) - before
    return obj


def select_only(*objects, active=None):
    bpy.ops.object.select_all(action="DESELECT")
    for obj in objects:
        obj.select_set(True)
    bpy.context.view_layer.objects.active = active or objects[0]


def export_obj(obj, path, uv=True):
    select_only(obj)
    # Blender's own axes (z up), as its PLY exporter writes them: tangentkit reads coordinates as they are
    # in the file, so a Y-up OBJ (the exporter's default) would lie turned 90 degrees against a PLY of the
    # same scene, and a bake of the two would miss most of the high surface
    bpy.ops.wm.obj_export(filepath=path, export_selected_objects=True, export_uv=uv, export_normals=True,
                          export_materials=False, export_triangulated_mesh=True, forward_axis="Y", up_axis="Z")


def export_ply(obj, path, uv=False):
    select_only(obj)
    bpy.ops.wm.ply_export(filepath=path, export_selected_objects=True, export_uv=uv, export_normals=True,
                          export_triangulated_mesh=True, ascii_format=False)


def smart_uv(obj):
    select_only(obj)
    bpy.ops.object.mode_set(mode="EDIT")
    bpy.ops.mesh.select_all(action="SELECT")
    bpy.ops.uv.smart_project(island_margin=0.004)
    bpy.ops.object.mode_set(mode="OBJECT")


def displace(obj, function):
    """Move every vertex along its normal by function(positions)."""
    mesh = obj.data
    co = np.empty(3 * len(mesh.vertices))
    mesh.vertices.foreach_get("co", co)
    normal = np.empty(3 * len(mesh.vertices))
    mesh.vertices.foreach_get("normal", normal)
    co, normal = co.reshape(-1, 3), normal.reshape(-1, 3)
    mesh.vertices.foreach_set("co", (co + normal * function(co)[:, None]).ravel())
    mesh.update()


def apply_modifiers(obj):
    select_only(obj)
    for modifier in list(obj.modifiers):
        bpy.ops.object.modifier_apply(modifier=modifier.name)


def lat_long_sphere(segments, rings):
    """A unit UV sphere (quads, triangle fans at the poles) built from arrays, as a new selected object."""
    theta = np.pi * np.arange(1, rings) / rings
    phi = 2 * np.pi * np.arange(segments) / segments
    ring = np.column_stack([np.outer(np.sin(theta), np.cos(phi)).ravel(), np.outer(np.sin(theta), np.sin(phi)).ravel(),
                            np.repeat(np.cos(theta), segments)])
    positions = np.vstack([[0, 0, 1], ring, [0, 0, -1]])
    index = 1 + np.arange((rings - 1) * segments).reshape(rings - 1, segments)
    right = np.roll(index, -1, axis=1)
    quads = np.column_stack([index[:-1].ravel(), index[1:].ravel(), right[1:].ravel(), right[:-1].ravel()])
    top = np.column_stack([np.zeros(segments, np.int64), index[0], right[0]])
    bottom = np.column_stack([np.full(segments, len(positions) - 1), right[-1], index[-1]])
    loops = np.concatenate([top.ravel(), quads.ravel(), bottom.ravel()])
    sizes = np.concatenate([np.full(segments, 3), np.full(len(quads), 4), np.full(segments, 3)])
    mesh = bpy.data.meshes.new("sphere")
    mesh.vertices.add(len(positions))
    mesh.vertices.foreach_set("co", positions.ravel())
    mesh.loops.add(len(loops))
    mesh.loops.foreach_set("vertex_index", loops)
    mesh.polygons.add(len(sizes))
    mesh.polygons.foreach_set("loop_start", np.concatenate([[0], np.cumsum(sizes)[:-1]]))
    mesh.update()
    obj = bpy.data.objects.new("sphere", mesh)
    bpy.context.collection.objects.link(obj)
    select_only(obj)
    return obj


def scenes(folder):
    folder = Path(folder)
    # 1. a bumped UV sphere of 1.3M triangles onto a 960-triangle UV sphere
    reset()
    high = lat_long_sphere(1024, 640)  # primitive_uv_sphere_add takes minutes at this size
    displace(high, lambda p: 0.02 * np.sin(24 * np.arctan2(p[:, 1], p[:, 0])) * np.sin(18 * np.arccos(np.clip(p[:, 2], -1, 1))))
    export_ply(high, str(folder / "sphere_high.ply"))
    bpy.ops.mesh.primitive_uv_sphere_add(segments=32, ring_count=16, radius=1.0)
    low = bpy.context.active_object
    bpy.ops.object.shade_smooth()
    export_obj(low, str(folder / "sphere_low.obj"))
    # 2. Suzanne subdivided 4 times and displaced (248k triangles) onto Suzanne with smart-UV charts
    reset()
    bpy.ops.mesh.primitive_monkey_add()
    high = bpy.context.active_object
    subdivision = high.modifiers.new("subdivision", "SUBSURF")
    subdivision.levels = subdivision.render_levels = 4
    apply_modifiers(high)
    displace(high, lambda p: 0.01 * np.sin(40 * p[:, 0]) * np.sin(40 * p[:, 1]) * np.sin(40 * p[:, 2]))
    bpy.ops.object.shade_smooth()
    export_ply(high, str(folder / "suzanne_high.ply"))
    bpy.ops.mesh.primitive_monkey_add()
    low = bpy.context.active_object
    bpy.ops.object.shade_smooth()
    smart_uv(low)
    export_obj(low, str(folder / "suzanne_low.obj"))
    # 3. the scan (written by trimesh) decimated to 550 triangles, smart-UV charts
    reset()
    scan = import_mesh(str(folder / "scan_high.ply"))
    triangles = sum(len(p.vertices) - 2 for p in scan.data.polygons)
    decimate = scan.modifiers.new("decimate", "DECIMATE")
    decimate.ratio = 550 / triangles
    apply_modifiers(scan)
    bpy.ops.object.shade_smooth()
    smart_uv(scan)
    export_obj(scan, str(folder / "scan_low.obj"))
    # 4. the fixed cost: a 2-triangle pair (one quad, triangulated on export)
    reset()
    bpy.ops.mesh.primitive_plane_add(size=2.0)
    export_obj(bpy.context.active_object, str(folder / "pair.obj"))
    # 5. tangents: Suzanne subdivided 5 times (1M triangles) with UVs, binary PLY
    reset()
    bpy.ops.mesh.primitive_monkey_add(calc_uvs=True)
    big = bpy.context.active_object
    subdivision = big.modifiers.new("subdivision", "SUBSURF")
    subdivision.levels = subdivision.render_levels = 5
    apply_modifiers(big)
    bpy.ops.object.shade_smooth()
    export_ply(big, str(folder / "suzanne_1m.ply"), uv=True)


def bake(high_path, low_path, out, size, extrusion, glb=None):
    reset()
    high = import_mesh(high_path)
    low = import_mesh(low_path)
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = 1
    image = bpy.data.images.new("normal_map", size, size, float_buffer=True)
    material = bpy.data.materials.new("low")
    material.use_nodes = True
    nodes = material.node_tree.nodes
    texture = nodes.new("ShaderNodeTexImage")
    texture.image = image
    texture.image.colorspace_settings.name = "Non-Color"
    nodes.active = texture
    low.data.materials.clear()
    low.data.materials.append(material)
    select_only(high, low, active=low)
    bpy.ops.object.bake(type="NORMAL", normal_space="TANGENT", use_selected_to_active=True, cage_extrusion=extrusion,
                        max_ray_distance=2 * extrusion, margin=16, use_clear=True)
    scene.render.image_settings.file_format = "PNG"
    scene.render.image_settings.color_depth = "16"
    scene.render.image_settings.color_management = "OVERRIDE"
    scene.view_settings.view_transform = "Standard"
    image.save_render(out, scene=scene)
    if glb:
        saved = bpy.data.images.load(out)
        saved.colorspace_settings.name = "Non-Color"
        texture.image = saved
        normal_map = nodes.new("ShaderNodeNormalMap")
        links = material.node_tree.links
        links.new(texture.outputs["Color"], normal_map.inputs["Color"])
        links.new(normal_map.outputs["Normal"], nodes["Principled BSDF"].inputs["Normal"])
        select_only(low)
        bpy.ops.export_scene.gltf(filepath=glb, export_format="GLB", use_selection=True, export_tangents=True)


def tangents(source, out):
    reset()
    obj = import_mesh(source)
    obj.data.calc_tangents()
    select_only(obj)
    bpy.ops.export_scene.gltf(filepath=out, export_format="GLB", use_selection=True, export_tangents=True, export_materials="NONE")


def unwrap(source, out):
    reset()
    obj = import_mesh(source)
    smart_uv(obj)
    export_obj(obj, out)


if __name__ == "__main__":
    job, *rest = sys.argv[1:]
    if job == "scenes":
        scenes(rest[0])
    elif job == "bake":
        bake(rest[0], rest[1], rest[2], int(rest[3]), float(rest[4]), rest[5] if len(rest) > 5 else None)
    elif job == "tangents":
        tangents(rest[0], rest[1])
    elif job == "unwrap":
        unwrap(rest[0], rest[1])
    else:
        sys.exit(f"unknown job {job!r}")
