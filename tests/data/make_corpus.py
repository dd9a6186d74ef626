"""Make tests/data/corpus: small mesh files written by Blender's exporters and by trimesh.

Run from the repository root, first with Blender's Python (bpy 4.5), then with a Python that has
trimesh (the trimesh files are made from the Suzanne of the first step):

    /path/to/python-with-bpy tests/data/make_corpus.py
    python tests/data/make_corpus.py --trimesh

``--colors`` (with bpy) makes only the files of parts, vertex colours and textures (``blender_colors.*`` and
``blender_texture.*``), leaving the others as they are.

For every file it also writes ``NAME.npz`` with what the writing tool itself holds, per corner
(Blender: per loop, in world space): ``positions``, ``normals`` and ``uvs`` (when written),
``sizes`` (corners per polygon, in file order) and ``triangles`` (corner indices of Blender's
triangulation of each polygon, as its exporter triangulates: bmesh, shortest-diagonal quads and
beauty-filled n-gons; for glTF, the loop triangles the glTF exporter writes). tests/test_io.py loads
each file with tangentkit and compares.

Axes: OBJ, PLY and STL are exported with forward Y, up Z (Blender's own frame), glTF with +Y up
off, so the files hold Blender's coordinates.
"""

import sys
from pathlib import Path

import numpy as np

if "--trimesh" not in sys.argv:
    import bpy  # first: it makes Blender's bmesh module importable
    import bmesh

OUT = Path(__file__).resolve().parent / "corpus"


def reset():
    bpy.ops.wm.read_factory_settings(use_empty=True)


def add(kind, name, location=(0, 0, 0), rotation=(0, 0, 0), scale=(1, 1, 1), **options):
    getattr(bpy.ops.mesh, f"primitive_{kind}_add")(location=location, rotation=rotation, **options)
    obj = bpy.context.active_object
    obj.name = obj.data.name = name
    obj.scale = scale
    return obj


def material(obj, name):
    mat = bpy.data.materials.get(name) or bpy.data.materials.new(name)
    obj.data.materials.append(mat)
    return mat


def select(objects):
    bpy.ops.object.select_all(action="DESELECT")
    for obj in objects:
        obj.select_set(True)
    bpy.context.view_layer.objects.active = objects[0]


def loops_of(objects, *, uvs=True, normals="corner", triangulation="bmesh"):
    """Per-corner world-space data of ``objects`` in export order, with Blender's triangulation.

    ``normals``: "corner" (split normals, what the OBJ and glTF exporters write), "vertex" (what the
    PLY exporter writes) or None. A mirrored object's triangles are listed with their winding
    reversed: in world space, that is the side Blender draws as the front (and glTF's rule).
    """
    depsgraph = bpy.context.evaluated_depsgraph_get()
    out = {"positions": [], "normals": [], "uvs": [], "sizes": [], "triangles": []}
    base = 0
    for obj in objects:
        mesh = obj.evaluated_get(depsgraph).to_mesh()
        world = np.array(obj.matrix_world, dtype=np.float64)
        normal_matrix = np.linalg.inv(world[:3, :3]).T
        n = len(mesh.loops)
        vertex = np.empty(n, np.int64)
        mesh.loops.foreach_get("vertex_index", vertex)
        co = np.empty(3 * len(mesh.vertices), np.float32)
        mesh.vertices.foreach_get("co", co)
        p = co.reshape(-1, 3).astype(np.float64)[vertex]
        out["positions"].append(p @ world[:3, :3].T + world[:3, 3])
        if normals == "vertex":
            per_vertex = np.empty(3 * len(mesh.vertices), np.float32)
            mesh.vertex_normals.foreach_get("vector", per_vertex)
            corner = per_vertex.reshape(-1, 3)[vertex]
        else:
            corner = np.empty(3 * n, np.float32)
            mesh.corner_normals.foreach_get("vector", corner)
        nn = corner.reshape(-1, 3).astype(np.float64) @ normal_matrix.T
        length = np.linalg.norm(nn, axis=1, keepdims=True)
        out["normals"].append(np.divide(nn, length, out=np.zeros_like(nn), where=length > 0))
        if uvs and mesh.uv_layers.active is not None:
            uv = np.empty(2 * n, np.float32)
            mesh.uv_layers.active.data.foreach_get("uv", uv)
            out["uvs"].append(uv.reshape(-1, 2).astype(np.float64))
        sizes = np.empty(len(mesh.polygons), np.int64)
        mesh.polygons.foreach_get("loop_total", sizes)
        out["sizes"].append(sizes)
        if triangulation == "loop_triangles":
            mesh.calc_loop_triangles()
            tris = np.empty(3 * len(mesh.loop_triangles), np.int64)
            mesh.loop_triangles.foreach_get("loops", tris)
            tris = tris.reshape(-1, 3)
        else:
            tris = _exporter_triangles(mesh)
        if np.linalg.det(world[:3, :3]) < 0:
            tris = tris[:, ::-1]
        out["triangles"].append(tris + base)
        base += n
        obj.evaluated_get(depsgraph).to_mesh_clear()
    result = {key: np.concatenate(value) for key, value in out.items() if value}
    if normals is None:
        result.pop("normals")
    return result


def _exporter_triangles(mesh):
    """Loop indices of each polygon's triangles as Blender's OBJ exporter triangulates (bmesh)."""
    bm = bmesh.new()
    bm.from_mesh(mesh)
    # remember each bmesh loop's original loop index through a layer
    layer = bm.loops.layers.int.new("loop")
    index = 0
    bm.faces.ensure_lookup_table()
    for face in sorted(bm.faces, key=lambda f: f.index):
        for loop in face.loops:
            loop[layer] = index
            index += 1
    bmesh.ops.triangulate(bm, faces=bm.faces[:], quad_method="SHORT_EDGE", ngon_method="BEAUTY")
    triangles = [[loop[layer] for loop in face.loops] for face in bm.faces]
    bm.free()
    return np.array(sorted(triangles, key=lambda t: min(t)), dtype=np.int64).reshape(-1, 3)


def save_reference(name, data, *, triangulated_by_exporter=False):
    data = dict(data, triangulated_by_exporter=np.array(triangulated_by_exporter))
    np.savez_compressed(OUT / f"{name}.npz", **{k: v.astype(np.float32) if v.dtype == np.float64 else v.astype(np.int32) for k, v in data.items()})


def obj_export(name, objects, **options):
    select(objects)
    settings = dict(
        export_selected_objects=True, forward_axis="Y", up_axis="Z", export_materials=False, export_triangulated_mesh=False
    )
    settings.update(options)
    bpy.ops.wm.obj_export(filepath=str(OUT / name), **settings)
    mtl = OUT / (Path(name).stem + ".mtl")
    if mtl.exists():
        mtl.unlink()  # usemtl lines stay; the library file is not needed by any reader here


def scene_quads_ngons():
    """A cube (quads, UV seams, hard edges), a cylinder (8-gon caps), a grid: three objects, materials."""
    reset()
    cube = add("cube", "cube", location=(0, 0, 0), rotation=(0.3, 0.2, 0.1), size=2.0)
    material(cube, "red")
    cylinder = add("cylinder", "cylinder", location=(4, 0, 0), vertices=8, depth=2.0, end_fill_type="NGON")
    material(cylinder, "blue")
    bpy.ops.object.shade_smooth()
    grid = add("grid", "grid", location=(0, 4, 0), x_subdivisions=3, y_subdivisions=3, size=2.0, scale=(1.0, 0.5, 1.0))
    material(grid, "red")
    # a non-planar quad with unequal diagonals, so the split diagonal matters
    grid.data.vertices[5].co.z += 0.4
    grid.data.vertices[0].co.x -= 0.3
    return [cube, cylinder, grid]


def suzanne(triangulate=True):
    reset()
    obj = add("monkey", "Suzanne", calc_uvs=True)
    bpy.ops.object.shade_smooth()
    if triangulate:
        modifier = obj.modifiers.new("triangulate", "TRIANGULATE")
        modifier.keep_custom_normals = True
        bpy.ops.object.modifier_apply(modifier="triangulate")
    return obj


def main():
    OUT.mkdir(exist_ok=True)
    for old in OUT.iterdir():
        if not old.name.startswith("trimesh_"):
            old.unlink()

    # 1. Blender OBJ: quads, n-gons, three objects, o/g/s/usemtl lines, split normals, UVs
    objects = scene_quads_ngons()
    obj_export("blender_objects.obj", objects, export_object_groups=True, export_material_groups=True, export_smooth_groups=True, export_materials=True)
    save_reference("blender_objects.obj", loops_of(objects))

    # 1b. the same OBJ rewritten with negative (relative) indices, as some tools write
    _negative_indices(OUT / "blender_objects.obj", OUT / "negative_indices.obj")
    save_reference("negative_indices.obj", loops_of(objects))

    # 1c. the same scene as ascii STL
    select(objects)
    bpy.ops.wm.stl_export(filepath=str(OUT / "blender_ascii.stl"), export_selected_objects=True, ascii_format=True, forward_axis="Y", up_axis="Z")
    save_reference("blender_ascii.stl", loops_of(objects, uvs=False, normals=None, triangulation="loop_triangles"), triangulated_by_exporter=True)

    # 2. the same scene without normals and without UVs
    obj_export("blender_plain.obj", objects, export_normals=False, export_uv=False)
    save_reference("blender_plain.obj", loops_of(objects, uvs=False, normals=None))

    # 3. Blender PLY, binary, quads and n-gons, normals and UVs (mixed list lengths)
    select(objects)
    bpy.ops.wm.ply_export(filepath=str(OUT / "blender_objects.ply"), export_selected_objects=True, forward_axis="Y", up_axis="Z",
                          export_uv=True, export_normals=True, export_colors="NONE", export_triangulated_mesh=False, ascii_format=False)
    save_reference("blender_objects.ply", loops_of(objects, normals="vertex"))

    # 4. Blender PLY, ascii, triangulated by the exporter
    bpy.ops.wm.ply_export(filepath=str(OUT / "blender_ascii.ply"), export_selected_objects=True, forward_axis="Y", up_axis="Z",
                          export_uv=True, export_normals=False, export_colors="NONE", export_triangulated_mesh=True, ascii_format=True)
    save_reference("blender_ascii.ply", loops_of(objects, normals=None), triangulated_by_exporter=True)

    # 5. glTF: several nodes (a parent with a child), a mesh with two primitives (two materials), TANGENT
    reset()
    parent = add("cube", "parent", location=(1, 2, 3), rotation=(0.5, 0.1, -0.3), scale=(1.0, 2.0, 0.5), size=1.0)
    material(parent, "one")
    material(parent, "two")
    for i, polygon in enumerate(parent.data.polygons):
        polygon.material_index = i % 2
    child = add("cylinder", "child", location=(2, 0, 0), vertices=6, depth=1.0, end_fill_type="NGON")
    bpy.ops.object.shade_smooth()
    child.parent = parent
    mirrored = add("cone", "mirrored", location=(-3, 0, 0), vertices=5, scale=(-1.0, 1.0, 1.0))
    for obj in (child, mirrored):  # Blender exports TANGENT only for triangles and quads
        select([obj])
        obj.modifiers.new("triangulate", "TRIANGULATE")
        bpy.ops.object.modifier_apply(modifier="triangulate")
    bpy.context.view_layer.update()
    gltf_objects = [parent, child, mirrored]
    select(gltf_objects)
    for suffix, fmt in ((".glb", "GLB"), (".gltf", "GLTF_SEPARATE")):
        bpy.ops.export_scene.gltf(filepath=str(OUT / f"blender_nodes{suffix}"), export_format=fmt, use_selection=True,
                                  export_yup=False, export_tangents=True, export_materials="PLACEHOLDER", export_apply=True)
    save_reference("blender_nodes.glb", loops_of(gltf_objects, triangulation="loop_triangles"), triangulated_by_exporter=True)
    save_reference("blender_nodes.gltf", loops_of(gltf_objects, triangulation="loop_triangles"), triangulated_by_exporter=True)

    # 6. Suzanne triangulated, smooth, with UVs and its normals
    obj = suzanne()
    obj_export("suzanne_split_normals.obj", [obj])
    save_reference("suzanne_split_normals.obj", loops_of([obj]))

    # 7. binary STL (Blender's exporter triangulates; no UVs; facet normals are not read)
    select([obj])
    bpy.ops.wm.stl_export(filepath=str(OUT / "suzanne_binary.stl"), export_selected_objects=True, ascii_format=False, forward_axis="Y", up_axis="Z")
    save_reference("suzanne_binary.stl", loops_of([obj], uvs=False, normals=None, triangulation="loop_triangles"), triangulated_by_exporter=True)

    # 8. a sheet with a flap folded back onto itself, smooth: Blender's corner normals of the fold's
    #    outer vertices are exactly zero (the two faces there cancel); the OBJ stores them as written
    reset()
    mesh = bpy.data.meshes.new("fold")
    mesh.from_pydata([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (2, 0, 0), (2, 1, 0)], [], [(0, 1, 2, 3), (1, 4, 5, 2), (2, 5, 4, 1)])
    for polygon in mesh.polygons:
        polygon.use_smooth = True
    mesh.uv_layers.new(name="UVMap")
    fold = bpy.data.objects.new("fold", mesh)
    bpy.context.scene.collection.objects.link(fold)
    reference = loops_of([fold])
    assert (np.linalg.norm(reference["normals"], axis=1) == 0).sum() == 4
    obj_export("blender_zero_normals.obj", [fold])
    save_reference("blender_zero_normals.obj", reference)

    # 9. parts, vertex colours and textures
    colors_and_textures()



def colors_and_textures():
    """Parts named for bake groups, vertex colours and a base-colour texture, as Blender writes them.

    ``blender_colors.{obj,ply,glb}``: two objects (``bolt_high``, ``nut_high_1``) with a colour attribute
    (byte colours, sRGB as Blender stores them); the OBJ and PLY exporters write them as sRGB, the glTF
    exporter as linear COLOR_0. ``blender_texture.{obj,glb}``: a plane with a 4x4 image as its material's
    base colour (``map_Kd`` beside the OBJ; embedded in the GLB). Each ``NAME.npz`` holds, besides the
    geometry, ``part`` per polygon (the object's index), ``part_names`` and ``colors_srgb`` per corner;
    ``blender_texture.png.npz`` the image's pixels as Blender holds them.
    """
    reset()
    bolt = add("cube", "bolt_high", location=(0, 0, 0), size=1.0)
    nut = add("ico_sphere", "nut_high_1", location=(3, 0, 0), subdivisions=1, radius=0.8)
    objects = [bolt, nut]
    corner_colors = []
    for i, obj in enumerate(objects):
        attribute = obj.data.color_attributes.new("Col", "BYTE_COLOR", "CORNER")
        for loop in obj.data.loops:
            co = obj.data.vertices[loop.vertex_index].co
            attribute.data[loop.index].color_srgb = (0.5 + 0.4 * co.x / 3.0, 0.5 + 0.4 * co.y, 0.2 + 0.3 * i, 1.0)
        obj.data.color_attributes.active_color = attribute
        values = np.empty(4 * len(obj.data.loops), np.float32)
        attribute.data.foreach_get("color_srgb", values)
        corner_colors.append(values.reshape(-1, 4))
    # OBJ colours are per vertex: every corner of a vertex got the same value above
    select(objects)
    obj_export("blender_colors.obj", objects, export_colors=True, export_uv=False, export_normals=False)
    bpy.ops.wm.ply_export(filepath=str(OUT / "blender_colors.ply"), export_selected_objects=True, forward_axis="Y", up_axis="Z",
                          export_uv=False, export_normals=False, export_colors="SRGB", export_triangulated_mesh=True, ascii_format=False)
    bpy.ops.export_scene.gltf(filepath=str(OUT / "blender_colors.glb"), export_format="GLB", use_selection=True, export_yup=False,
                              export_vertex_color="ACTIVE", export_all_vertex_colors=False, export_materials="NONE", export_apply=True)
    for name, kwargs in (("blender_colors.obj", dict(uvs=False, normals=None)), ("blender_colors.ply", dict(uvs=False, normals=None)),
                         ("blender_colors.glb", dict(triangulation="loop_triangles"))):
        reference = loops_of(objects, **kwargs)
        reference["colors_srgb"] = np.concatenate(corner_colors).astype(np.float64)
        reference["part"] = np.concatenate([np.full(len(obj.data.polygons), i) for i, obj in enumerate(objects)])
        save_reference(name, reference, triangulated_by_exporter=name != "blender_colors.obj")
        with np.load(OUT / f"{name}.npz") as data:
            np.savez_compressed(OUT / f"{name}.npz", **dict(data), part_names=np.array([obj.name for obj in objects]))

    reset()
    plane = add("plane", "scan_high", size=2.0)
    image = bpy.data.images.new("blender_texture", 4, 4, alpha=False)
    pixels = np.random.default_rng(11).integers(0, 256, size=(4, 4, 4)).astype(np.float32) / 255.0
    pixels[..., 3] = 1.0
    image.pixels.foreach_set(pixels.reshape(-1))  # Blender's rows run bottom to top
    image.filepath_raw = str(OUT / "blender_texture.png")
    image.file_format = "PNG"
    image.save()
    mat = material(plane, "scan")
    mat.use_nodes = True
    node = mat.node_tree.nodes.new("ShaderNodeTexImage")
    node.image = image
    bsdf = mat.node_tree.nodes["Principled BSDF"]
    mat.node_tree.links.new(node.outputs["Color"], bsdf.inputs["Base Color"])
    select([plane])
    bpy.ops.wm.obj_export(filepath=str(OUT / "blender_texture.obj"), export_selected_objects=True, forward_axis="Y", up_axis="Z",
                          export_materials=True, path_mode="STRIP", export_triangulated_mesh=False)
    bpy.ops.export_scene.gltf(filepath=str(OUT / "blender_texture.glb"), export_format="GLB", use_selection=True, export_yup=False,
                              export_image_format="AUTO", export_materials="EXPORT", export_apply=True)
    save_reference("blender_texture.obj", loops_of([plane]))
    save_reference("blender_texture.glb", loops_of([plane], triangulation="loop_triangles"), triangulated_by_exporter=True)
    np.savez_compressed(OUT / "blender_texture.png.npz", pixels=pixels[::-1].astype(np.float32))  # row 0 = top


def _negative_indices(source: Path, target: Path) -> None:
    counts = [0, 0, 0]
    lines = []
    for line in source.read_text().splitlines():
        words = line.split()
        if words and words[0] in ("v", "vt", "vn"):
            counts[("v", "vt", "vn").index(words[0])] += 1
        if words and words[0] == "f":
            corners = []
            for corner in words[1:]:
                parts = corner.split("/")
                corners.append("/".join(str(int(x) - counts[i] - 1) if x else "" for i, x in enumerate(parts)))
            line = "f " + " ".join(corners)
        lines.append(line)
    target.write_text("\n".join(lines) + "\n")


def _trimesh_files() -> None:
    """trimesh's PLY writer (float32 vertices, uchar/int lists), binary with normals and ascii without,
    on the triangles of the objects scene as Blender triangulates them (one vertex per corner)."""
    import trimesh

    for old in OUT.glob("trimesh_*"):
        old.unlink()
    with np.load(OUT / "blender_objects.obj.npz") as data:
        corners = data["triangles"].reshape(-1)
        positions = data["positions"].astype(np.float64)[corners]
        normals = data["normals"].astype(np.float64)[corners]
    faces = np.arange(len(positions)).reshape(-1, 3)
    soup = trimesh.Trimesh(positions, faces, vertex_normals=normals, process=False)
    plain = trimesh.Trimesh(positions, faces, process=False)
    for name, mesh, encoding, with_normals in (("trimesh_normals.ply", soup, "binary", True), ("trimesh_ascii.ply", plain, "ascii", False)):
        data = trimesh.exchange.ply.export_ply(mesh, encoding=encoding, vertex_normal=with_normals, include_attributes=False)
        (OUT / name).write_bytes(data)
        header = data[: data.find(b"end_header")].decode()
        print(name, [line for line in header.splitlines() if line.startswith(("property", "format"))])
        reference = {"positions": np.asarray(mesh.vertices, np.float64), "sizes": np.full(len(faces), 3), "triangles": faces}
        if with_normals:
            reference["normals"] = np.asarray(mesh.vertex_normals, np.float64)
        save_reference(name, reference, triangulated_by_exporter=True)


if __name__ == "__main__":
    if "--colors" in sys.argv:
        sys.exit(colors_and_textures())
    sys.exit(_trimesh_files() if "--trimesh" in sys.argv else main())
