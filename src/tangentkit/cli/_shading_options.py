"""Helpers shared by the shading subcommands (render, check, bump): view and tangent options."""

from __future__ import annotations

import numpy as np

from .._errors import MeshError

TANGENT_METHODS = ("mikktspace", "lengyel")


def add_tangent_option(parser, *, say_default: bool = False) -> None:
    """``--tangents``; ``say_default`` for a parser whose help does not append defaults itself."""
    parser.add_argument(
        "--tangents",
        choices=("auto",) + TANGENT_METHODS,
        default="auto",
        help="tangent basis the map is decoded/encoded with: auto = the mesh's stored tangents (glTF TANGENT, which a "
        "renderer reading them decodes with) if it has them, else MikkTSpace" + (" (default: auto)" if say_default else ""),
    )


def corner_tangents_for(mesh, choice: str, space: str = "tangent"):
    """Per-corner tangents for a CLI ``--tangents`` choice (None = let the library choose; an object-space
    map has no use for them)."""
    if choice == "auto" or space != "tangent":
        return None
    if mesh.uvs is None:
        raise MeshError(f"{mesh.name or 'mesh'} has no UVs; a normal map needs them")
    from ..tangents import corner_tangents

    normals = mesh.normals if mesh.normals is not None else mesh.vertex_normals()
    return corner_tangents(mesh.positions, normals, mesh.uvs, mesh.faces, method=choice)


def view_direction(azimuth: float, elevation: float, up: str) -> np.ndarray:
    """Unit direction from the centre toward the eye; azimuth about the up axis, from +x, in degrees."""
    a, e = np.radians(azimuth), np.radians(elevation)
    horizontal = np.cos(e) * np.array([np.cos(a), np.sin(a)])
    if up == "z":
        return np.array([horizontal[0], horizontal[1], np.sin(e)])
    return np.array([horizontal[1], np.sin(e), horizontal[0]])  # y up: azimuth 0 looks from +z


def up_vector(up: str, direction: np.ndarray) -> tuple[float, float, float]:
    axis = (0.0, 0.0, 1.0) if up == "z" else (0.0, 1.0, 0.0)
    if abs(float(np.dot(axis, direction))) > 0.999:  # looking straight down the axis
        return (0.0, 1.0, 0.0) if up == "z" else (0.0, 0.0, -1.0)
    return axis
