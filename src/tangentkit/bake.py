"""Normal-map baking: high-poly detail into a tangent-space (or object-space) map of the low mesh.

For every texel sample of the low mesh's UV layout (:func:`tangentkit.rasterize_uv`) a ray starts at
``p + front * d`` (``p`` the low surface point, ``d`` the smooth ray direction there) and runs back
along ``-d`` for at most ``front + rear``; the first high-poly hit (the one nearest the cage) gives the
high mesh's interpolated vertex normal, which is encoded in the low mesh's own MikkTSpace frame at the
same barycentric point with the exact inverse of the renderer's decode
(:func:`tangentkit.tangentspace.encode_normals`, in its fused form ``encode_at``). The Embree scene
of the high mesh is built once and rays are cast in coherent batches (raster order) on several
threads; the per-sample work around the rays (interpolation, encoding, writing texels) runs in the
same threads on the same batches.
"""

from __future__ import annotations

import os
import time
import warnings
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from ._errors import MeshError, OptionError
from ._validate import count as _count
from ._validate import float_array, image_size, warn_degenerate
from .mesh import Mesh

__all__ = ["bake_normal_map", "BakeResult", "BakeWarning", "dilate", "DEFAULT_PADDING"]

# 16 texels: at mip level 3 one texel spans 8 base texels, and bilinear filtering there reads the
# level-3 texel next to the one that holds the chart border, which reaches up to 2 * 8 texels out.
DEFAULT_PADDING = 16

_CHUNK = 1 << 16  # samples per work item: one embreex call, and small enough arrays to stay in cache
_FLAT = np.array([0.0, 0.0, 1.0])
_EXTEND_RINGS = 2  # texels outside each chart baked from its triangles' planes, before plain dilation
_EXTRAPOLATE = 1.0  # ... where no barycentric falls below -1 (the texel is not far from the triangle)


class BakeWarning(UserWarning):
    """A bake went ahead with a problem in its input: overlapping UVs, most rays missing."""


@dataclass(frozen=True, eq=False)
class BakeResult:
    """What :func:`bake_normal_map` produces.

    Attributes
    ----------
    image : (h, w, 3) float32
        The map as rgb in [0, 1], row 0 = top = v 1. Tangent space: ``rgb = (c + 1) / 2`` of the unit
        tangent-space coefficients; object space: ``rgb = (n + 1) / 2`` of the object-space normal.
        Missed texels hold the low mesh's own normal (flat ``(0.5, 0.5, 1)`` in tangent space) and are
        flagged in ``miss_mask``; texels outside the charts and the padding hold ``(0.5, 0.5, 1)``.
    mask : (h, w) bool
        Texels covered by the low mesh's UV charts (before padding).
    miss_mask : (h, w) bool
        Covered texels none of whose rays hit the high mesh.
    distances : (h, w) float32
        Signed distance from the low surface to the high-poly hit along the ray direction (positive
        outward, towards ``front``), averaged over the texel's hits; NaN where there is no hit.
    padded : (h, w) bool
        Texels that hold data after padding: all within ``padding`` rings of a covered texel (and
        at most 2 rings more, where the charts were baked past their borders).
    tangents : (3m, 4) float64
        The low mesh's per-corner tangents the map was encoded with.
    front, rear : float
        The ray extents used, in the meshes' units.
    space, y : str
        The encoding.
    singular : int
        Samples whose tangent frame was singular (encoded in an orthonormal frame around N).
    rays : int
        Rays cast.
    timings : dict of str to float
        Wall-clock seconds of each stage (prepare, raster, build, build_wait, extents, cast, encode,
        rays_wall, dilate, total). The Embree scene is built on a thread of its own while the UV layout
        is rasterized (``build``: its duration, ``build_wait``: how long the bake waited for it; both
        absent when a caster was given); ``cast`` and ``encode`` are summed over threads.
    """

    image: np.ndarray
    mask: np.ndarray
    miss_mask: np.ndarray
    distances: np.ndarray
    padded: np.ndarray
    tangents: np.ndarray
    front: float
    rear: float
    space: str
    y: str
    singular: int
    rays: int
    timings: dict = field(default_factory=dict)

    @property
    def texels(self) -> int:
        """Covered texels."""
        return int(self.mask.sum())

    @property
    def misses(self) -> int:
        """Covered texels without a hit."""
        return int(self.miss_mask.sum())

    @property
    def miss_ratio(self) -> float:
        return self.misses / self.texels if self.texels else 0.0

    def summary(self) -> str:
        """One line: size, covered texels, misses, time."""
        h, w = self.mask.shape
        line = (
            f"baked {w}x{h} {self.space}-space map: {self.texels} texels, {self.misses} missed "
            f"({100 * self.miss_ratio:.3g}%), {self.rays} rays, {self.timings.get('total', 0.0):.2f} s"
        )
        if self.miss_ratio > 0.5:
            line += f"; most texels missed ({100 * self.miss_ratio:.1f}%): meshes do not overlap in space?"
        return line


# ----------------------------------------------------------------------------------------------------
# numba kernels (compiled on first use, cached on disk)


def _kernels():
    import numba

    @numba.njit(nogil=True, cache=True)
    def lerp(values, faces, triangles, barycentrics):
        k, c = triangles.shape[0], values.shape[1]
        out = np.empty((k, c))
        for i in range(k):
            t = triangles[i]
            if t < 0:
                out[i, :] = 0.0
                continue
            a, b, d = faces[t, 0], faces[t, 1], faces[t, 2]
            wa, wb, wd = barycentrics[i, 0], barycentrics[i, 1], barycentrics[i, 2]
            for j in range(c):
                out[i, j] = wa * values[a, j] + wb * values[b, j] + wd * values[d, j]
        return out

    @numba.njit(nogil=True, cache=True)
    def dilate_rings(image, filled, rings):
        h, w, channels = image.shape
        state = np.zeros((h, w), np.uint8)  # 0 empty, 1 filled, 2 filled in this ring
        frontier = np.empty(h * w, np.int32)
        count = 0
        for i in range(h):
            for j in range(w):
                if filled[i, j]:
                    state[i, j] = 1
        for i in range(h):
            for j in range(w):
                if state[i, j] == 1:
                    edge = False
                    for di in range(-1, 2):
                        for dj in range(-1, 2):
                            a, b = i + di, j + dj
                            if 0 <= a < h and 0 <= b < w and state[a, b] == 0:
                                edge = True
                    if edge:
                        frontier[count] = i * w + j
                        count += 1
        following = np.empty(h * w, np.int32)
        total = np.zeros(channels)
        for _ in range(rings):
            new = 0
            for f in range(count):
                i, j = frontier[f] // w, frontier[f] % w
                for di in range(-1, 2):
                    for dj in range(-1, 2):
                        a, b = i + di, j + dj
                        if 0 <= a < h and 0 <= b < w and state[a, b] == 0:
                            state[a, b] = 2
                            following[new] = a * w + b
                            new += 1
            if new == 0:
                break
            for f in range(new):
                i, j = following[f] // w, following[f] % w
                total[:] = 0.0
                weight = 0.0
                for di in range(-1, 2):
                    for dj in range(-1, 2):
                        a, b = i + di, j + dj
                        if 0 <= a < h and 0 <= b < w and state[a, b] == 1:
                            # orthogonal neighbours count twice as much as diagonal ones
                            s = 1.0 if (di == 0 or dj == 0) else 0.5
                            for c in range(channels):
                                total[c] += s * image[a, b, c]
                            weight += s
                for c in range(channels):
                    image[i, j, c] = total[c] / weight
            for f in range(new):
                state[following[f] // w, following[f] % w] = 1
            frontier, following = following, frontier
            count = new
        return state == 1

    @numba.njit(nogil=True, cache=True)
    def grow_labels(labels, rings):
        """Label empty texels (-1) up to ``rings`` rings out with a nearest labelled neighbour's label, in place
        (orthogonal neighbours first); return the newly labelled texels (flat indices, ring by ring)."""
        h, w = labels.shape
        frontier = np.empty(h * w, np.int32)
        count = 0
        for i in range(h):
            for j in range(w):
                if labels[i, j] >= 0:
                    edge = False
                    for di in range(-1, 2):
                        for dj in range(-1, 2):
                            a, b = i + di, j + dj
                            if 0 <= a < h and 0 <= b < w and labels[a, b] < 0:
                                edge = True
                    if edge:
                        frontier[count] = i * w + j
                        count += 1
        added = np.empty(h * w, np.int32)
        total = 0
        for _ in range(rings):
            start = total
            for diagonal in range(2):
                for f in range(count):
                    i, j = frontier[f] // w, frontier[f] % w
                    for di in range(-1, 2):
                        for dj in range(-1, 2):
                            if (di == 0 and dj == 0) or ((di != 0 and dj != 0) != (diagonal == 1)):
                                continue
                            a, b = i + di, j + dj
                            if 0 <= a < h and 0 <= b < w and labels[a, b] < 0:
                                labels[a, b] = labels[i, j]
                                added[total] = a * w + b
                                total += 1
            if total == start:
                break
            frontier[: total - start] = added[start:total]
            count = total - start
        return added[:total].copy()

    @numba.njit(nogil=True, cache=True)
    def scatter(texels, coefficients, hit, offsets, extension, image, hits, distances):
        """Write each texel of one chunk (its entries contiguous) into the image: rgb of the unit mean of the
        hit samples' coefficients, or of all samples where none hit (flat stays for extension texels)."""
        k = texels.shape[0]
        i = 0
        while i < k:
            t = texels[i]
            j = i
            while j < k and texels[j] == t:
                j += 1
            x = y = z = offset = 0.0
            n = 0
            for e in range(i, j):
                if hit[e]:
                    x += coefficients[e, 0]
                    y += coefficients[e, 1]
                    z += coefficients[e, 2]
                    offset += offsets[e]
                    n += 1
            if n == 0 and not extension:
                for e in range(i, j):
                    x += coefficients[e, 0]
                    y += coefficients[e, 1]
                    z += coefficients[e, 2]
            length = np.sqrt(x * x + y * y + z * z)
            if (n > 0 or not extension) and length > 0:
                image[t, 0] = 0.5 * (x / length + 1.0)
                image[t, 1] = 0.5 * (y / length + 1.0)
                image[t, 2] = 0.5 * (z / length + 1.0)
            hits[t] = n
            if n > 0 and not extension:
                distances[t] = offset / n
            i = j

    @numba.njit(inline="always", cache=True)
    def blend(values, a, b, c, wa, wb, wc):
        """The 3-vector of rows a, b, c of ``values`` at weights wa, wb, wc (one row of ``lerp``)."""
        return (
            wa * values[a, 0] + wb * values[b, 0] + wc * values[c, 0],
            wa * values[a, 1] + wb * values[b, 1] + wc * values[c, 1],
            wa * values[a, 2] + wb * values[b, 2] + wc * values[c, 2],
        )

    @numba.njit(nogil=True, cache=True)
    def ray_setup(positions, faces, directions, fallback, cage, use_cage, triangles, weights, front, rear, centre, scale, origins, rays, limits, lead):
        """The ray of each sample (see bake_normal_map), written straight into embreex's float32 unit-box arrays;
        ``lead`` gets the distance from the ray's origin to the low surface. A sample with no direction at all
        gets an inactive ray (limit -1), which Embree reports as a miss."""
        tiny = 1e-9 * max(front, rear, 1e-300)  # a cage point this close to the low one gives no direction
        for i in range(triangles.shape[0]):
            t = triangles[i]
            a, b, c = faces[t, 0], faces[t, 1], faces[t, 2]
            wa, wb, wc = weights[i, 0], weights[i, 1], weights[i, 2]
            px, py, pz = blend(positions, a, b, c, wa, wb, wc)
            dx, dy, dz = blend(directions, a, b, c, wa, wb, wc)
            length = np.sqrt(dx * dx + dy * dy + dz * dz)
            if not length > 0:  # opposite directions cancelled: the interpolated face normal instead
                dx, dy, dz = blend(fallback, a, b, c, wa, wb, wc)
                length = np.sqrt(dx * dx + dy * dy + dz * dz)
            usable = length > 0
            if usable:
                dx, dy, dz = dx / length, dy / length, dz / length
            reach = front
            ox, oy, oz = px + front * dx, py + front * dy, pz + front * dz
            if use_cage:
                qx, qy, qz = blend(cage, a, b, c, wa, wb, wc)
                tx, ty, tz = px - qx, py - qy, pz - qz
                span = np.sqrt(tx * tx + ty * ty + tz * tz)
                if span > 0 and span > tiny:
                    dx, dy, dz = -tx / span, -ty / span, -tz / span
                    reach = span
                    ox, oy, oz = px - tx, py - ty, pz - tz
                    usable = True
            lead[i] = reach
            origins[i, 0] = (ox - centre[0]) * scale
            origins[i, 1] = (oy - centre[1]) * scale
            origins[i, 2] = (oz - centre[2]) * scale
            rays[i, 0], rays[i, 1], rays[i, 2] = -dx, -dy, -dz
            limits[i] = (reach + rear) * scale if usable else -1.0

    @numba.njit(nogil=True, cache=True)
    def ray_finish(primitives, u, v, tfar, normals, faces, lead, scale, out, found, offsets):
        """Unit interpolated high-poly normal at each hit, whether it counts, and the hit's offset from the low
        surface along the ray (positive outward); returns how many hits had a zero normal."""
        zero = 0
        for i in range(primitives.shape[0]):
            t = primitives[i]
            found[i] = False
            offsets[i] = np.nan
            out[i, 0] = out[i, 1] = out[i, 2] = 0.0
            if t < 0:
                continue
            wb, wc = np.float64(u[i]), np.float64(v[i])
            wa = 1.0 - wb - wc
            a, b, c = faces[t, 0], faces[t, 1], faces[t, 2]
            x, y, z = blend(normals, a, b, c, wa, wb, wc)
            length = np.sqrt(x * x + y * y + z * z)
            if not length > 0:
                zero += 1
                continue
            out[i, 0], out[i, 1], out[i, 2] = x / length, y / length, z / length
            found[i] = True
            offsets[i] = lead[i] - np.float64(tfar[i]) / scale
        return zero

    return lerp, dilate_rings, grow_labels, scatter, ray_setup, ray_finish


_KERNELS = None


def _kernel(name: str):
    global _KERNELS
    if _KERNELS is None:
        names = ("lerp", "dilate", "grow", "scatter", "ray_setup", "ray_finish")
        _KERNELS = dict(zip(names, _kernels()))
    return _KERNELS[name]


def _lerp(values: np.ndarray, faces: np.ndarray, triangles: np.ndarray, barycentrics: np.ndarray) -> np.ndarray:
    return _kernel("lerp")(values, faces, triangles, barycentrics)


def _unit(vectors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    length = np.sqrt(np.einsum("kj,kj->k", vectors, vectors))
    good = length > 0
    return vectors / np.where(good, length, 1.0)[:, None], good


# ----------------------------------------------------------------------------------------------------
# padding


def dilate(image, mask, *, padding: int = DEFAULT_PADDING) -> tuple[np.ndarray, np.ndarray]:
    """Grow the texels under ``mask`` outward by ``padding`` rings of texels.

    Each ring fills the empty texels touching the filled ones (8-neighbourhood) with the weighted mean of
    their filled neighbours (orthogonal weight 1, diagonal 1/2), so every chart is extended by about
    ``padding`` texels and bilinear or mip-mapped lookups near its border read baked data. Where two
    charts grow into each other, each texel takes its value from whichever is closer (in rings).

    Parameters
    ----------
    image : (h, w, c) float
    mask : (h, w) bool
        Texels holding data.
    padding : int
        Rings to grow, in texels (>= 0).

    Returns
    -------
    image : (h, w, c) float32
        A new image; texels outside the grown region keep their input values.
    filled : (h, w) bool
        Texels holding data after dilation.

    Examples
    --------
    >>> import numpy as np
    >>> image = np.zeros((1, 5, 1), np.float32); image[0, 2] = 1.0
    >>> mask = np.zeros((1, 5), bool); mask[0, 2] = True
    >>> grown, filled = dilate(image, mask, padding=1)
    >>> grown[0, :, 0].tolist(), filled[0].tolist()
    ([0.0, 1.0, 1.0, 1.0, 0.0], [False, True, True, True, False])
    """
    image = np.array(image, dtype=np.float32)
    if image.ndim == 2:
        image = image[:, :, None]
    mask = np.asarray(mask, dtype=bool)
    if image.ndim != 3 or mask.shape != image.shape[:2]:
        raise OptionError(f"image (h, w, c) and mask (h, w) must match, got {image.shape} and {mask.shape}")
    padding = _count("padding", padding, minimum=0)
    return image, _dilate_in_place(image, mask, padding)


def _dilate_in_place(image: np.ndarray, mask: np.ndarray, padding: int) -> np.ndarray:
    if padding == 0 or not mask.any():
        return mask.copy()
    return _kernel("dilate")(image, np.ascontiguousarray(mask), padding)


# ----------------------------------------------------------------------------------------------------
# the bake


def _distance(name: str, value) -> float | None:
    if value is None:
        return None
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise OptionError(f"{name} must be a distance >= 0, got {value!r}") from None
    if not np.isfinite(number) or number < 0:
        raise OptionError(f"{name} must be a finite distance >= 0, got {value!r}")
    return number


def ray_directions(mesh: Mesh, normals: np.ndarray) -> np.ndarray:
    """Per-vertex ray directions: the mean of the distinct unit normals of all vertices at one position.

    The baker's ray model; the checker casts its texel rays with the same directions and extents.
    """
    unit, _ = _unit(normals)
    _, group = np.unique(mesh.positions, axis=0, return_inverse=True)
    group = group.reshape(-1)
    # count each distinct (position, normal) once, so a seam vertex duplicated with the same normal
    # does not outweigh the other side of a hard edge
    _, first = np.unique(np.column_stack([group, unit]), axis=0, return_index=True)
    total = np.zeros((group.max() + 1, 3))
    np.add.at(total, group[first], unit[first])
    directions, good = _unit(total[group])
    return np.where(good[:, None], directions, unit)


def _unclamped_barycentrics(uvs, faces, triangles, texels, height, width):
    """Barycentrics (not clamped to the triangle) of texel centres in their triangles' UV planes, and validity."""
    corners = uvs[faces[triangles]]  # (k, 3, 2)
    x = corners[:, :, 0] * width
    y = (1.0 - corners[:, :, 1]) * height
    px = (texels % width) + 0.5
    py = (texels // width) + 0.5
    ex1, ey1, ex2, ey2 = x[:, 1] - x[:, 0], y[:, 1] - y[:, 0], x[:, 2] - x[:, 0], y[:, 2] - y[:, 0]
    qx, qy = px - x[:, 0], py - y[:, 0]
    area = ex1 * ey2 - ey1 * ex2
    good = area != 0
    area = np.where(good, area, 1.0)
    b1 = (qx * ey2 - qy * ex2) / area
    b2 = (ex1 * qy - ey1 * qx) / area
    weights = np.column_stack([1.0 - b1 - b2, b1, b2])
    return weights, good & (weights.min(axis=1) >= -_EXTRAPOLATE)


def _extend(raster, uvs, faces, rings):
    """Entries that continue each chart linearly past its border (see bake_normal_map, Notes).

    Returns ``replaced`` (sorted indices of conservative raster entries) with ``replacement`` weights:
    their barycentrics unclamped at the texel centre where that is a moderate extrapolation; and extra
    ``(texels, triangles, barycentrics)`` for ``rings`` rings of texels outside the coverage, each in the
    plane of the triangle of a nearest covered texel.
    """
    height, width = raster.height, raster.width
    texels = np.asarray(raster.texels, dtype=np.int64)
    triangles = np.asarray(raster.triangles, dtype=np.int64)
    border = np.flatnonzero(raster.conservative)
    weights, good = _unclamped_barycentrics(uvs, faces, triangles[border], texels[border], height, width)
    replaced, replacement = border[good], weights[good]
    if rings == 0:
        empty = np.zeros(0, dtype=np.int64)
        return replaced, replacement, empty, empty, np.zeros((0, 3))
    labels = np.full(height * width, -1, dtype=np.int32)
    labels[texels] = triangles  # any entry's triangle will do
    extra = np.sort(_kernel("grow")(labels.reshape(height, width), rings)).astype(np.int64)
    extra_triangles = labels[extra].astype(np.int64)
    weights, good = _unclamped_barycentrics(uvs, faces, extra_triangles, extra, height, width)
    return replaced, replacement, extra[good], extra_triangles[good], weights[good]


def _chunks(texels: np.ndarray, size: int) -> list[tuple[int, int]]:
    """(begin, end) ranges of about ``size`` entries that never split one texel's entries (texels sorted)."""
    k = texels.shape[0]
    if k == 0:
        return []
    starts = np.searchsorted(texels, texels[np.arange(0, k, size)], side="left")
    bounds = np.unique(np.append(starts, k))
    return [(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:])]


def default_ray_extents(caster, low: Mesh, directions: np.ndarray) -> tuple[float, float]:
    """front, rear from the distances between low and high along the ray directions (see bake_normal_map).

    ``caster`` is a RayCaster of the high mesh; ``directions`` come from :func:`ray_directions`.
    """
    diagonal = float(np.linalg.norm(np.ptp(low.positions[np.unique(low.faces)], axis=0)))
    stride = max(1, low.n_faces // 20000)
    faces = low.faces[::stride]
    # face centroids, edge midpoints and corners: where the low surface is farthest in and out
    weights = np.array([[1, 1, 1], [1, 1, 0], [0, 1, 1], [1, 0, 1], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=np.float64)
    weights /= weights.sum(axis=1, keepdims=True)
    points = np.einsum("sc,kcj->ksj", weights, low.positions[faces]).reshape(-1, 3)
    probe, good = _unit(np.einsum("sc,kcj->ksj", weights, directions[faces]).reshape(-1, 3))
    points, probe = points[good], probe[good]
    floor = 0.005 * diagonal
    if len(points) == 0:
        return floor, floor
    hits = caster.nearest_hit(points, probe, max_distance=0.1 * diagonal)
    distance = hits.distances[hits.hit]
    outward, inward = distance[distance > 0], -distance[distance < 0]
    front = max(1.5 * float(np.percentile(outward, 99)) if outward.size else 0.0, floor)
    rear = max(1.5 * float(np.percentile(inward, 99)) if inward.size else 0.0, floor)
    return front, rear


def bake_normal_map(
    high: Mesh,
    low: Mesh,
    *,
    size,
    samples: int = 1,
    front: float | None = None,
    rear: float | None = None,
    cage: Mesh | None = None,
    space: Literal["tangent", "object"] = "tangent",
    y: Literal["+", "-"] = "+",
    padding: int = DEFAULT_PADDING,
    tangents=None,
    caster=None,
    threads: int | None = None,
    progress: bool = False,
) -> BakeResult:
    """Bake the high mesh's normals into a normal map of the low mesh's UV layout.

    Parameters
    ----------
    high : Mesh
        The detailed surface. Its vertex normals are interpolated at each hit (smooth area-weighted
        normals are computed when it has none).
    low : Mesh
        The target mesh, with UVs (v up). Its normals (smooth ones are computed when absent) are the
        shading normals N of the tangent frames.
    size : int or (int, int)
        Map size in texels: ``N`` for N x N, or ``(height, width)``.
    samples : int
        Stratified samples per texel and axis (``samples ** 2`` rays per texel). The unit tangent-space
        coefficients of a texel's samples are averaged and renormalized (see Notes).
    front, rear : float, optional
        Ray extent outside and inside the low surface, in the meshes' units. Default: 1.5 times the
        99th percentile of the outward (inward) distance from the low surface to the high surface along
        the ray directions, probed at the corners, edge midpoints and centroids of (up to 20000) low faces
        within 10% of the low's bounding-box diagonal, and at least 0.5% of that diagonal.
    cage : Mesh, optional
        A mesh with the low mesh's topology (same vertex count and faces): rays start at the cage point
        and run through the low point, for at most their distance plus ``rear``; ``front`` is then
        only used where cage and low coincide.
    space : {'tangent', 'object'}
        Tangent-space map (decoded with the low's MikkTSpace frames) or object-space map
        (``rgb = (n + 1) / 2`` of the normal itself).
    y : {'+', '-'}
        Green channel: '+' is +Y (OpenGL, glTF, Blender), '-' is -Y (DirectX). Tangent space only.
    padding : int
        Texels to grow each chart outward by (:func:`dilate`); default 16, enough for mip level 3.
    tangents : (3m, 4) float, optional
        The low mesh's per-corner tangents; default: MikkTSpace tangents of its positions, normals and
        UVs (:func:`tangentkit.corner_tangents`), i.e. what a MikkTSpace renderer computes.
    caster : RayCaster, optional
        A :class:`tangentkit.RayCaster` already built from ``high`` (it is built here otherwise).
    threads : int, optional
        Threads to cast and encode with; default ``os.cpu_count()``.
    progress : bool
        Show a progress bar on stderr.

    Returns
    -------
    BakeResult

    Raises
    ------
    MeshError
        The low mesh has no UVs, the cage does not match the low mesh's topology, tangents do not fit.
    OptionError
        An option out of range (a size that is not a positive integer, say).

    Warns
    -----
    BakeWarning
        Overlapping UVs (the overlapping samples are averaged), or most texels missed.
    DegenerateGeometryWarning
        Samples with a singular tangent frame or a zero-length high normal (counted).

    Notes
    -----
    Ray model: origin ``p + front * d``, direction ``-d``, at most ``front + rear``, first hit. ``d`` is
    the interpolated *smooth* direction: at each vertex the mean of the low's distinct normals at that
    position, so rays do not leave gaps along hard edges; it differs from the shading normal only there.

    Supersampling averages the unit tangent-space coefficients of a texel's samples (each encoded in its
    own sample's frame) and renormalizes. The alternative, averaging the object-space normals and
    encoding the mean in the frame at the texel centre, decodes the same on the bumped torus of
    :mod:`tangentkit.scenes` (mean and p99 within 0.001 degree of each other at 256 and 512 texels, 2x2
    samples), but needs a frame at the texel centre, which a border texel's centre or a texel straddling
    a mirrored seam does not have; coefficient averaging is defined for every texel. On a smooth field
    a box filter one texel wide adds about a third to the bilinear reconstruction error, so supersampling
    pays off only for detail finer than a texel. Object-space maps average normals.

    Chart borders: texels that a triangle touches but whose centre lies outside every triangle (the
    rasterizer's conservative entries), and two more rings of texels around each chart, are baked at
    their texel centre extended into the plane of the nearest triangle (barycentrics down to -1; the
    closest point of the triangle where that ray misses), so the stored coefficient field continues
    linearly past the border and bilinear lookups inside the chart read consistent data. Plain
    dilation (:func:`dilate`) fills the rest of the padding.

    Misses are never hidden: a texel with no hit holds the low's own normal and is set in ``miss_mask``;
    when more than half the texels miss, a BakeWarning says so with the ratio.

    References
    ----------
    Mikkelsen, M. S. (2008). Simulation of wrinkled surfaces revisited. MSc thesis, University of Copenhagen.

    Wald, I. et al. (2014). Embree: a kernel framework for efficient CPU ray tracing. ACM TOG 33(4).

    Examples
    --------
    >>> import tangentkit as tk
    >>> square = tk.Mesh([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], [[0, 1, 2], [0, 2, 3]],
    ...                  normals=[[0, 0, 1]] * 4, uvs=[[0, 0], [1, 0], [1, 1], [0, 1]])
    >>> result = tk.bake_normal_map(square, square, size=8)  # flat high == low: flat blue
    >>> result.texels, result.misses, result.image[4, 4].round(4).tolist()
    (64, 0, [0.5, 0.5, 1.0])
    """
    from ._progress import progress as progress_bar
    from .raster import rasterize_uv
    from .raycast import RayCaster
    from .tangentspace import _sign_y, encode_at

    start = time.perf_counter()
    timings: dict[str, float] = {}
    if not isinstance(high, Mesh) or not isinstance(low, Mesh):
        raise MeshError(f"high and low must be tangentkit.Mesh, got {type(high).__name__} and {type(low).__name__}")
    height, width = image_size(size)
    samples = _count("samples", samples)
    front, rear = _distance("front", front), _distance("rear", rear)
    padding = _count("padding", padding, minimum=0)
    if space not in ("tangent", "object"):
        raise OptionError(f"space must be 'tangent' or 'object', got {space!r}")
    _sign_y(y)
    if low.uvs is None:
        raise MeshError(f"the low mesh {low.name!r} has no UVs; unwrap it first (tangentkit unwrap)".replace(" '' ", " "))
    if cage is not None:
        if not isinstance(cage, Mesh):
            raise MeshError(f"cage must be a tangentkit.Mesh, got {type(cage).__name__}")
        if cage.n_vertices != low.n_vertices or cage.faces.shape != low.faces.shape or not np.array_equal(cage.faces, low.faces):
            raise MeshError(
                f"the cage must have the low mesh's topology ({low.n_vertices} vertices, {low.n_faces} faces, same face list), "
                f"got {cage.n_vertices} vertices, {cage.n_faces} faces"
                + ("" if cage.faces.shape != low.faces.shape else " with a different face list")
            )
    if caster is not None and not isinstance(caster, RayCaster):
        raise OptionError(f"caster must be a tangentkit.RayCaster, got {type(caster).__name__}")
    threads = int(threads or (caster.threads if caster is not None else None) or os.cpu_count() or 1)

    low_normals = low.normals if low.normals is not None else low.vertex_normals()
    corner_normals = low_normals[low.faces.reshape(-1)]
    if tangents is None:
        from .tangents import corner_tangents

        tangents = corner_tangents(low.positions, low_normals, low.uvs, low.faces)
    tangents = float_array("tangents", tangents, 4, rows=3 * low.n_faces)
    high_normals = high.normals if high.normals is not None else high.vertex_normals()
    high_normals, _ = _unit(high_normals)
    directions = ray_directions(low, low_normals)
    unit_low_normals, _ = _unit(low_normals)
    timings["prepare"] = time.perf_counter() - start

    builder = None
    if caster is None:  # build the Embree scene on another thread while the UV layout is rasterized
        def build():
            begin = time.perf_counter()
            built = RayCaster(high, threads=threads)
            return built, time.perf_counter() - begin

        builder = ThreadPoolExecutor(1)
        building = builder.submit(build)
    mark = time.perf_counter()
    raster = rasterize_uv(low.uvs, low.faces, height, width, samples=samples)
    replaced, replacement, extra_texels, extra_triangles, extra_barycentrics = _extend(raster, low.uvs, low.faces, _EXTEND_RINGS if padding else 0)
    raster_texels = np.asarray(raster.texels, dtype=np.int64)
    raster_triangles = np.asarray(raster.triangles, dtype=np.int64)
    raster_barycentrics = np.asarray(raster.barycentrics, dtype=np.float64)
    items = [(False, a, b) for a, b in _chunks(raster_texels, _CHUNK)]
    items += [(True, a, min(a + _CHUNK, extra_texels.size)) for a in range(0, extra_texels.size, _CHUNK)]
    k = raster_texels.size + extra_texels.size
    timings["raster"] = time.perf_counter() - mark
    mark = time.perf_counter()
    if builder is not None:
        try:
            caster, timings["build"] = building.result()
        finally:
            builder.shutdown()
        timings["build_wait"] = time.perf_counter() - mark
    else:
        timings["build"] = 0.0

    mark = time.perf_counter()
    if front is None or rear is None:
        default_front, default_rear = default_ray_extents(caster, low, directions)
        front = default_front if front is None else front
        rear = default_rear if rear is None else rear
    timings["extents"] = time.perf_counter() - mark

    mark = time.perf_counter()
    n_texels = height * width
    image = np.empty((n_texels, 3), dtype=np.float32)
    image[:] = (0.5, 0.5, 1.0)
    hits_per_texel = np.zeros(n_texels, dtype=np.int32)
    distances = np.full(n_texels, np.nan, dtype=np.float32)
    low_positions = low.positions
    low_faces = low.faces
    cage_positions = cage.positions if cage is not None else None
    stats = []  # (cast seconds, other seconds, singular) per item; list.append is atomic

    centre, scale = caster.unit_box
    cage_array = cage_positions if cage_positions is not None else low_positions  # (unused without a cage)
    high_faces = high.faces
    setup, finish = _kernel("ray_setup"), _kernel("ray_finish")

    def shade(triangles: np.ndarray, weights: np.ndarray):
        """Cast and encode the samples at (triangles, weights); returns coefficients, hit, offset, counts, seconds."""
        t0 = time.perf_counter()
        n = len(triangles)
        origins, rays = np.empty((n, 3), np.float32), np.empty((n, 3), np.float32)
        limits, lead = np.empty(n, np.float32), np.empty(n)
        setup(low_positions, low_faces, directions, unit_low_normals, cage_array, cage_positions is not None,
              triangles, weights, front, rear, centre, scale, origins, rays, limits, lead)
        t1 = time.perf_counter()
        hits = caster.cast_unit_box(origins, rays, limits)
        t2 = time.perf_counter()
        normals, found, offset = np.empty((n, 3)), np.empty(n, np.bool_), np.empty(n)
        singular = int(finish(hits["primID"], hits["u"], hits["v"], hits["tfar"], high_normals, high_faces, lead, scale, normals, found, offset))
        if space == "tangent":
            encoded, bad = encode_at(normals, tangents, corner_normals, triangles, weights, y=y)
            singular += int(np.count_nonzero(bad & found))
            encoded[~found] = _FLAT
        else:
            encoded = normals
            if not found.all():
                encoded[~found] = _unit(_lerp(unit_low_normals, low_faces, triangles[~found], weights[~found]))[0]
        t3 = time.perf_counter()
        return encoded, found, offset, singular, t2 - t1, (t1 - t0) + (t3 - t2)

    def work(item) -> int:
        extension, begin, end = item
        if extension:
            texels = extra_texels[begin:end]
            result = shade(extra_triangles[begin:end], extra_barycentrics[begin:end])
        else:
            texels, triangles, weights = raster_texels[begin:end], raster_triangles[begin:end], raster_barycentrics[begin:end]
            first, last = np.searchsorted(replaced, [begin, end])
            local = replaced[first:last] - begin
            if local.size:
                weights = weights.copy()
                weights[local] = replacement[first:last]
            result = shade(triangles, weights)
            retry = local[~result[1][local]] if local.size else local
            if retry.size:  # border texels whose extrapolated ray missed: again from the closest point
                again = shade(triangles[retry], raster_barycentrics[begin:end][retry])
                for array, values in zip(result[:3], again[:3]):
                    array[retry] = values
                result = result[:3] + (result[3] + again[3], result[4] + again[4], result[5] + again[5])
        encoded, found, offset, singular, cast, other = result
        t0 = time.perf_counter()
        _kernel("scatter")(texels, encoded, found, offset, extension, image, hits_per_texel, distances)
        stats.append((cast, other + time.perf_counter() - t0, singular))
        return end - begin

    with progress_bar(k, "baking", enabled=progress, unit="ray") as bar:
        if threads == 1 or len(items) <= 1:
            for item in items:
                bar.update(work(item))
        else:
            with ThreadPoolExecutor(threads) as pool:
                for done in pool.map(work, items):
                    bar.update(done)
    timings["cast"] = float(sum(item[0] for item in stats))
    timings["encode"] = float(sum(item[1] for item in stats))
    timings["rays_wall"] = time.perf_counter() - mark

    mark = time.perf_counter()
    covered = np.asarray(raster.counts) > 0
    missed = covered & (hits_per_texel == 0)
    baked = (covered | (hits_per_texel > 0)).reshape(height, width)
    image = image.reshape(height, width, 3)
    mask = covered.reshape(height, width)
    # every texel within `padding` rings of a covered one gets data (up to _EXTEND_RINGS more may)
    padded = _dilate_in_place(image, baked, padding)
    grown = padded & ~baked
    if grown.any():  # means of unit vectors are shorter than 1: make the padding unit again
        image[grown] = (_unit(2.0 * image[grown].astype(np.float64) - 1.0)[0] + 1.0) / 2.0
    timings["dilate"] = time.perf_counter() - mark
    timings["total"] = time.perf_counter() - start

    result = BakeResult(
        image=image,
        mask=mask,
        miss_mask=missed.reshape(height, width),
        distances=distances.reshape(height, width),
        padded=padded,
        tangents=tangents,
        front=float(front),
        rear=float(rear),
        space=space,
        y=y,
        singular=int(sum(item[2] for item in stats)),
        rays=k,
        timings=timings,
    )
    if raster.overlaps:
        warnings.warn(
            f"the low mesh's UVs overlap: {raster.overlaps} samples lie in more than one triangle (the first face wins)", BakeWarning, stacklevel=2
        )
    if result.miss_ratio > 0.5:
        warnings.warn(f"{100 * result.miss_ratio:.1f}% of the texels missed the high mesh: do the meshes overlap in space?", BakeWarning, stacklevel=2)
    warn_degenerate(result.singular, "samples had a singular tangent frame or a zero high-poly normal", "encoded around the normal alone")
    return result


def corner_mesh(low: Mesh, tangents: np.ndarray) -> Mesh:
    """The low mesh carrying the per-corner tangents a map was baked with, ready for glTF export.

    Corners are unwelded and then welded again only where position, normal, UV and tangent are all
    bit-identical (:func:`tangentkit.weld`), so no tangent is averaged away: a renderer reading the
    file's TANGENT attribute reproduces the bake's frames exactly.

    Parameters
    ----------
    low : Mesh
        The low mesh, with UVs (and normals; smooth ones are computed when absent).
    tangents : (3m, 4) float
        Per-corner tangents, e.g. :attr:`BakeResult.tangents`.
    """
    from .tangents import weld

    normals = low.normals if low.normals is not None else low.vertex_normals()
    corners = low.faces.reshape(-1)
    unwelded = Mesh(
        low.positions[corners],
        np.arange(corners.size).reshape(-1, 3),
        normals=normals[corners],
        uvs=None if low.uvs is None else low.uvs[corners],
        tangents=np.asarray(tangents, dtype=np.float64),
        name=low.name,
    )
    return weld(unwelded)
