"""Up axes: turning a mesh written y-up into z-up (or back), and telling when two meshes disagree.

Exporters disagree on the up axis: Blender writes OBJ y-up by default (its forward -Z, up Y) and PLY
z-up; glTF is y-up by its specification. tangentkit reads coordinates as the file has them, so a high
mesh and a low mesh exported with different up axes lie 90 degrees apart about x, and their bake misses.
:func:`suggest` finds that case from the surfaces' moments; :func:`turn` applies the fix the user asks for.
"""

from __future__ import annotations

import numpy as np

from ._errors import OptionError

__all__ = ["AXES", "suggest", "turn"]

# (x, y, z) of a y-up file -> the same point z-up: (x, -z, y), a turn of +90 degrees about x.
_Y_TO_Z = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])

AXES = {
    "as-is": np.eye(3),
    "y-up-to-z-up": _Y_TO_Z,
    "z-up-to-y-up": _Y_TO_Z.T,
}
"""The turns ``high_axes`` names, as matrices acting on column vectors."""

# suggest(): the turned high must match the low this much better than as-is, and as-is must be this bad.
_BETTER = 0.25
_BAD = 0.1


def turn(mesh, axes: str):
    """``mesh`` turned by the rotation named ``axes`` (a key of :data:`AXES`); the same mesh for ``'as-is'``.

    Positions, normals and tangents turn together (a rotation: windings and bitangent signs are kept).
    """
    if axes not in AXES:
        raise OptionError(f"high_axes must be one of {', '.join(AXES)}, got {axes!r}")
    if axes == "as-is":
        return mesh
    rotation = AXES[axes]
    changes = {"positions": mesh.positions @ rotation.T}
    if mesh.normals is not None:
        changes["normals"] = mesh.normals @ rotation.T
    if mesh.tangents is not None:
        changes["tangents"] = np.column_stack([mesh.tangents[:, :3] @ rotation.T, mesh.tangents[:, 3]])
    return mesh.replace(**changes)


def _moments(mesh) -> tuple[np.ndarray, np.ndarray]:
    """The surface's area-weighted centroid and covariance (of its triangles' centroids)."""
    corners = mesh.positions[mesh.faces]
    centres = corners.mean(axis=1)
    areas = 0.5 * np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1)
    total = areas.sum()
    if not total > 0.0:
        return centres.mean(axis=0), np.zeros((3, 3))
    mean = areas @ centres / total
    offsets = centres - mean
    return mean, (offsets * areas[:, None]).T @ offsets / total


def _mismatch(high, low, rotation) -> float:
    """How far the turned high's moments are from the low's, relative to the low's size (0: equal)."""
    (high_mean, high_cov), (low_mean, low_cov) = high, low
    size_squared = float(np.trace(low_cov))
    if not size_squared > 0.0:
        return 0.0
    size = np.sqrt(size_squared)
    turned_cov = rotation @ high_cov @ rotation.T
    return float(np.linalg.norm(rotation @ high_mean - low_mean) / size + np.linalg.norm(turned_cov - low_cov) / size_squared)


def suggest(high, low) -> str | None:
    """The name of the turn of ``high`` that lines it up with ``low``, when one does and as-is does not.

    The test compares the two surfaces' area-weighted centroids and covariances: a y-up / z-up mix-up
    leaves them 90 degrees apart, while a high mesh that adds detail to the low keeps them nearly equal.
    None when as-is is close (mismatch below 0.1 of the low's size) or no turn is four times closer.

    Examples
    --------
    >>> import tangentkit as tk
    >>> low = tk.Mesh([[0, 0, 2], [1, 0, 2], [0, 2, 2], [0, 0, 6]], [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    >>> suggest(turn(low, "y-up-to-z-up"), low), suggest(low, low)
    ('z-up-to-y-up', None)
    """
    moments_high, moments_low = _moments(high), _moments(low)
    as_is = _mismatch(moments_high, moments_low, AXES["as-is"])
    if as_is < _BAD:
        return None
    name, best = min(((name, _mismatch(moments_high, moments_low, rotation)) for name, rotation in AXES.items() if name != "as-is"), key=lambda item: item[1])
    return name if best < _BETTER * as_is else None
