"""Polygons to triangles, one rule for every reader (OBJ and PLY).

Triangles stay as they are; quads are split as Blender's exporters split them; a larger polygon that is
convex (in the plane of its Newell normal) is filled as a fan from its first corner, which covers the
polygon exactly. A concave one is filled by ear clipping in that plane, each step cutting off the ear
with the largest smallest angle, so no triangle leaves the polygon (a fan of an L-shaped hexagon from the
wrong corner covers its notch with a reversed triangle). A polygon whose turning angles do not add
up to one turn (it crosses itself, or collapsed to a line) has no such filling: it is filled as a fan,
counted, with one ``DegenerateGeometryWarning`` per file. A "polygon" of one or two corners (a point or
an edge, as OBJ ``f`` lines and PLY faces may hold) is no face: :func:`polygon_corners` leaves it out.
"""

from __future__ import annotations

import warnings

import numpy as np

from .._errors import DegenerateGeometryWarning, FileFormatError

BEST_EAR_LIMIT = 64  # corners up to which each step looks for the best-shaped ear (quadratic); beyond, the first ear

__all__ = ["triangulate", "polygon_corners"]


def polygon_corners(sizes: np.ndarray, mesh: str, what: str, each: str | None = None) -> np.ndarray | None:
    """Which corners belong to polygons of 3 or more (a (sum(sizes),) mask), or None when all do.

    The others are points and edges (Blender imports them as such), not faces: one
    ``DegenerateGeometryWarning`` counts them ("N of M ``what`` have fewer than 3 corners"), and a file
    with nothing else is a FileFormatError ("not ``mesh``: each of its M ``each`` (default ``what``) has ...")."""
    short = sizes < 3
    if not short.any():
        return None
    if short.all():
        raise FileFormatError(f"not {mesh}: each of its {sizes.size} {each or what} has fewer than 3 corners (points or edges, no face)")
    warnings.warn(f"{int(short.sum())} of {sizes.size} {what} have fewer than 3 corners (points or edges): not read as faces",
                  DegenerateGeometryWarning, stacklevel=5)
    return np.repeat(~short, sizes)


def triangulate(vertex: np.ndarray, sizes: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """Triangles of polygons given as ``vertex`` (corner -> vertex) and ``sizes`` (corners per polygon)."""
    if (sizes == 3).all():
        return vertex.reshape(-1, 3)
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    per_face = sizes - 2
    face_of = np.repeat(np.arange(len(sizes)), per_face)
    step = np.arange(len(face_of)) - np.repeat(np.cumsum(per_face) - per_face, per_face)
    base = starts[face_of]
    triangles = np.column_stack([base, base + step + 1, base + step + 2])
    quads = np.flatnonzero(sizes == 4)
    if quads.size:
        # Blender's OBJ and PLY exporters (bmesh, "shortest edge") split a quad along 0-2 only when
        # that diagonal is strictly shorter, else along 1-3. A file stores rounded coordinates, so
        # diagonals within a relative 1e-5 count as equal (Blender saw them equal, or nearly).
        q = starts[quads][:, None] + np.arange(4)
        p = positions[vertex[q]]
        d02 = ((p[:, 2] - p[:, 0]) ** 2).sum(axis=1)
        d13 = ((p[:, 3] - p[:, 1]) ** 2).sum(axis=1)
        other = ~(d02 < d13 * (1.0 - 1e-5))
        rows = np.searchsorted(face_of, quads[other])  # first triangle of each of those quads
        corners_of = q[other]
        triangles[rows] = corners_of[:, [0, 1, 3]]
        triangles[rows + 1] = corners_of[:, [1, 2, 3]]
    large = np.flatnonzero(sizes > 4)
    if large.size:
        concave, crossing = _shapes(starts[large], sizes[large], positions[vertex])
        failed = int(crossing.sum())
        for polygon in large[concave]:
            begin, size = int(starts[polygon]), int(sizes[polygon])
            ears = _ear_clip(positions[vertex[begin : begin + size]])
            if ears is None:
                failed += 1
                continue  # keep the fan
            first = int(np.searchsorted(face_of, polygon))
            triangles[first : first + size - 2] = begin + ears
        if failed:
            warnings.warn(
                f"{failed} polygon(s) of more than 4 corners cross themselves or have no area: "
                "each is filled as a fan from its first corner",
                DegenerateGeometryWarning,
                stacklevel=4,
            )
    return vertex[triangles]


def _newell(points: np.ndarray) -> np.ndarray:
    """Newell's normal of polygons ``(..., k, 3)``: twice the vector area, for planar or not."""
    nxt = np.roll(points, -1, axis=-2)
    return np.cross(points, nxt).sum(axis=-2)


def _shapes(starts: np.ndarray, sizes: np.ndarray, corner_positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per polygon, seen along its Newell normal: whether it turns backwards at some corner (concave), and
    whether its turning angles do not add up to one full turn (it crosses itself, or has no area).
    Vectorized over the polygons of each size."""
    concave = np.zeros(len(sizes), bool)
    crossing = np.zeros(len(sizes), bool)
    for size in np.unique(sizes):
        rows = np.flatnonzero(sizes == size)
        p = corner_positions[starts[rows][:, None] + np.arange(size)]  # (r, k, 3)
        normal = _newell(p)
        length = np.linalg.norm(normal, axis=1)
        unit = normal / np.where(length > 0, length, 1.0)[:, None]
        edges = np.roll(p, -1, axis=1) - p
        following = np.roll(edges, -1, axis=1)
        sine = np.einsum("rkc,rc->rk", np.cross(edges, following), unit)
        cosine = np.einsum("rkc,rkc->rk", edges, following)
        turns = np.arctan2(sine, cosine)
        scale = np.linalg.norm(edges, axis=2) * np.linalg.norm(following, axis=2)
        concave[rows] = (sine < -1e-9 * scale).any(axis=1)
        crossing[rows] = ~(length > 0) | ~(np.abs(turns.sum(axis=1) - 2 * np.pi) < 1e-6)
    return concave & ~crossing, crossing


def _ear_clip(points: np.ndarray) -> np.ndarray | None:
    """Triangles ``(k - 2, 3)`` of local corner indices filling the polygon ``points (k, 3)``, or None."""
    normal = _newell(points)
    length = np.linalg.norm(normal)
    if not length > 0:
        return None
    normal = normal / length
    u = points[1] - points[0] if np.linalg.norm(points[1] - points[0]) > 0 else np.eye(3)[np.argmin(np.abs(normal))]
    u = u - normal * (u @ normal)
    u /= np.linalg.norm(u)
    v = np.cross(normal, u)  # (u, v, normal) right-handed: the polygon runs counter-clockwise in (u, v)
    xy = [(float(a), float(b)) for a, b in (points - points[0]) @ np.column_stack([u, v])]
    scale = max(max(abs(a), abs(b)) for a, b in xy) or 1.0
    eps = 1e-12 * scale * scale
    remaining = list(range(len(xy)))
    out = []

    def cross(o, a, b):
        return (xy[a][0] - xy[o][0]) * (xy[b][1] - xy[o][1]) - (xy[a][1] - xy[o][1]) * (xy[b][0] - xy[o][0])

    def is_ear(i, flat=False):
        n = len(remaining)
        a, b, c = remaining[i - 1], remaining[i], remaining[(i + 1) % n]
        turn = cross(a, b, c)
        if turn <= eps and not (flat and turn >= -eps):
            return False  # reflex corner (or flat, unless those are allowed)
        for q in remaining:
            if q in (a, b, c):
                continue
            if cross(a, b, q) >= -eps and cross(b, c, q) >= -eps and cross(c, a, q) >= -eps:
                return False  # another corner inside (or on) the triangle
        return True

    def smallest_angle(i):
        n = len(remaining)
        ids = remaining[i - 1], remaining[i], remaining[(i + 1) % n]
        worst = np.pi
        for k in range(3):
            o, a, b = ids[k], ids[(k + 1) % 3], ids[(k + 2) % 3]
            ax, ay = xy[a][0] - xy[o][0], xy[a][1] - xy[o][1]
            bx, by = xy[b][0] - xy[o][0], xy[b][1] - xy[o][1]
            worst = min(worst, abs(np.arctan2(ax * by - ay * bx, ax * bx + ay * by)))
        return worst

    while len(remaining) > 3:
        n = len(remaining)
        ears = [i for i in range(n) if is_ear(i)] if n <= BEST_EAR_LIMIT else next(([i] for i in range(n) if is_ear(i)), [])
        if not ears:  # only flat corners left to cut (corners on a straight edge): a zero-area triangle each
            ears = next(([i] for i in range(n) if is_ear(i, flat=True)), [])
        if not ears:
            return None
        i = max(ears, key=smallest_angle)
        out.append((remaining[i - 1], remaining[i], remaining[(i + 1) % n]))
        del remaining[i]
    out.append(tuple(remaining))
    return np.array(out, dtype=np.int64)
