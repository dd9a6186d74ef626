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
            "an error (make UVs with `tangentkit unwrap`). The base-colour texture (glTF baseColorTexture, OBJ map_Kd) of a mesh "
            "of one part is kept as the output's baseColorTexture; other materials are not carried over."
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
