"""``tangentkit tangents IN -o OUT.glb``: per-vertex tangent frames written as glTF TANGENT."""

from __future__ import annotations

import argparse
from pathlib import Path

from ._types import input_file


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "tangents",
        help="compute tangent frames and write a glTF/GLB with TANGENT",
        description=(
            "Compute per-corner tangent frames, re-weld them into vertices (a vertex is shared only where "
            "position, normal, UV, tangent and w agree) and write glTF with TANGENT. A mesh without normals "
            "gets smooth angle-weighted normals (as Blender computes them) over vertices that share a position; a mesh without UVs is "
            "an error (make UVs with `tangentkit unwrap`). A glTF or GLB input keeps everything else it holds: each triangle "
            "primitive gets TANGENT in its mesh's own space for the UV set its normal texture uses, vertices are split only "
            "where frames differ (every attribute, morph target included, goes with its vertex), and nodes, materials, "
            "textures, skins and animations are copied as they are, into one self-contained file. From OBJ or PLY the "
            "base-colour texture (OBJ map_Kd) of a mesh of one part is kept as the output's baseColorTexture; other "
            "materials are not carried over."
        ),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("input", type=input_file, help="mesh file: OBJ, PLY, glTF or GLB (UVs required)")
    parser.add_argument("-o", "--output", required=True, type=Path, help="output mesh file, .glb or .gltf")
    parser.add_argument(
        "--method",
        choices=("mikktspace", "lengyel"),
        default="mikktspace",
        help="tangent method: mikktspace (the reference algorithm, what engines compute) or lengyel (per-vertex sums of dP/du)",
    )
    parser.set_defaults(run=run)


def run(args) -> int:
    from .. import _progress
    from .._errors import FileFormatError, MeshError
    from ..io import load, save
    from ..tangents import vertex_tangents

    output = Path(args.output)
    if output.suffix.lower() not in (".glb", ".gltf"):
        raise FileFormatError(f"{output}: only glTF stores tangents; use a .glb or .gltf output")
    if Path(args.input).suffix.lower() in (".glb", ".gltf"):
        return _in_place(args, output)
    # a bar over the command's four steps (a million triangles take a second or two, ten million ten or more)
    with _progress.progress(4, "tangents", enabled=_progress.wanted(), unit="step") as bar:
        bar.set_postfix_str("reading")
        mesh = load(args.input)
        if mesh.uvs is None:
            raise MeshError(f"{args.input} has no UVs: tangents need them; make them with `tangentkit unwrap {args.input} -o WITH_UVS.glb`")
        bar.update(1)
        note = ""
        if mesh.normals is None:
            bar.set_postfix_str("normals")
            mesh = mesh.with_normals()
            note = ", smooth normals computed"
        bar.update(1)
        bar.set_postfix_str(args.method)
        result = vertex_tangents(mesh, method=args.method)  # warnings: one line each, by tangentkit.cli.main
        bar.update(1)
        bar.set_postfix_str("writing")
        base_color = _base_color(mesh, args.input)
        save(result, output, base_color=base_color)
        bar.update(1)
    texture = ", its base-colour texture kept" if base_color is not None else ""
    print(f"wrote {output}: {result.n_vertices} vertices (input {mesh.n_vertices}), {result.n_faces} triangles, {args.method} tangents{note}{texture}")
    return 0


def _in_place(args, output: Path) -> int:
    """A glTF input: TANGENT added to its own document (tangentkit.io._gltf_tangents), the rest kept."""
    from .. import _progress
    from .._atomic import atomic_path
    from ..io._gltf_tangents import add_tangents

    with atomic_path(output) as temporary:
        counts = add_tangents(Path(args.input), temporary, method=args.method, binary=output.suffix.lower() == ".glb", progress=_progress.wanted())

    def many(count, word):  # "1 mesh", "2 meshes"
        return f"{count} {word}" + ("" if count == 1 else "es" if word.endswith("sh") else "s")

    notes = []
    if counts["normals"]:
        notes.append(f"smooth normals computed for {many(counts['normals'], 'primitive')}")
    left = counts["without_uvs"] + counts["other_modes"]
    if left:
        notes.append(f"{many(left, 'primitive')} left as they were ({counts['without_uvs']} without the UV set, {counts['other_modes']} not triangles)")
    print(
        f"wrote {output}: {many(counts['primitives'], 'primitive')} of {many(counts['meshes'], 'mesh')} with {args.method} tangents, "
        f"{counts['vertices']} vertices (input {counts['vertices_in']}), {counts['triangles']} triangles"
        + "".join(f"; {note}" for note in notes) + "; nodes, materials and textures kept"
    )
    return 0


def _base_color(mesh, source):
    """The mesh's base-colour texture as glTF's baseColorTexture wants it (sRGB values in [0, 1]), when it is
    every face's: a mesh of one part (one object and material). With several parts the texture the reader
    kept is one material's only, so none is written, and a warning says so; one that cannot be read too."""
    import warnings

    from .. import _srgb
    from .._errors import TangentkitError
    from ..io import read_texture

    texture = mesh.texture
    if texture is None:
        return None
    if texture.refused or len(mesh.part_names or ()) > 1:
        why = texture.refused or f"{source.name} has {len(mesh.part_names)} parts (objects or materials), and the texture is one material's"
        warnings.warn(f"the base-colour texture is not written to the output: {why}", UserWarning, stacklevel=2)
        return None
    try:
        pixels, space = read_texture(texture)
    except TangentkitError as exc:
        warnings.warn(f"the base-colour texture is not written to the output: {exc}", UserWarning, stacklevel=2)
        return None
    return _srgb.base_color(pixels, space)
