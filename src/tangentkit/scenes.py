"""Generated scenes with a closed-form answer, for testing and demonstrating the baker.

The main scene is a torus whose tube carries sine-wave bumps. Its parametrization, in units of the
``major`` radius before ``scale`` and ``offset`` are applied::

    theta, phi in [0, 2 pi)                                  (around the main axis z, around the tube)
    ring(theta)       = major * (cos theta, sin theta, 0)
    out(theta, phi)   = (cos phi cos theta, cos phi sin theta, sin phi)       (unit, outward from the tube)
    height(theta,phi) = amplitude * sin(waves[0] * theta) * sin(waves[1] * phi)
    bumped(theta,phi) = ring(theta) + (minor + height(theta, phi)) * out(theta, phi)
    plain(theta, phi) = ring(theta) + minor * out(theta, phi)

The true normal of the bumped surface is ``normalize(d bumped/d theta x d bumped/d phi)`` (outward),
evaluated exactly. A point ``p`` is mapped back to its parameters exactly by ``theta = atan2(p.y, p.x)``
and ``phi = atan2(d.z, d . (cos theta, sin theta, 0))`` with ``d = p - ring(theta)`` (the bumps move
points along ``out``, which keeps theta and phi).

The high mesh samples ``bumped`` on a fine periodic grid (welded, no seams) with the true normals as
vertex normals. The low mesh samples ``plain`` on a coarse grid with the torus's analytic (smooth)
normals and UVs laid out in rectangular charts with gutters between them, so chart borders, seams and
(on request) mirrored charts are all present.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._errors import OptionError
from .mesh import Mesh

__all__ = ["BumpedTorus", "bumped_torus", "DecodeErrors", "decode_errors"]

_TAU = 2.0 * np.pi


@dataclass(frozen=True, eq=False)
class BumpedTorus:
    """A bumped torus scene: high and low meshes and the analytic truth.

    Attributes
    ----------
    high : Mesh
        Fine tessellation of the bumped surface; vertex normals are the true normals.
    low : Mesh
        Coarse tessellation of the plain torus with smooth analytic normals and chart UVs.
    charts : (c, 4) float64
        UV rectangles ``(u0, v0, u1, v1)`` of the low mesh's charts.
    face_charts : (m_low,) int64
        Chart of each low face.
    major, minor, amplitude : float
        Radii and bump height (before ``scale``).
    waves : (int, int)
        Bump frequencies around the main axis and around the tube.
    scale : float
        Uniform scale applied to both meshes.
    offset : (3,) float64
        Translation applied after scaling.
    """

    high: Mesh
    low: Mesh
    charts: np.ndarray
    face_charts: np.ndarray
    major: float
    minor: float
    amplitude: float
    waves: tuple
    scale: float
    offset: np.ndarray

    def positions(self, theta, phi, *, bumped: bool = True) -> np.ndarray:
        """Points ``(k, 3)`` of the bumped (or plain) surface at parameters ``theta, phi`` (k,), scaled."""
        return _surface(theta, phi, self.major, self.minor, self.amplitude if bumped else 0.0, self.waves) * self.scale + self.offset

    def normals(self, theta, phi) -> np.ndarray:
        """True unit normals ``(k, 3)`` of the bumped surface at ``theta, phi``."""
        return _normals(theta, phi, self.major, self.minor, self.amplitude, self.waves)

    def parameters(self, points) -> tuple[np.ndarray, np.ndarray]:
        """``theta, phi`` (k,) of points ``(k, 3)`` (exact for points of the bumped or plain surface)."""
        p = (np.asarray(points, dtype=np.float64) - self.offset) / self.scale
        theta = np.arctan2(p[:, 1], p[:, 0])
        radial = p[:, 0] * np.cos(theta) + p[:, 1] * np.sin(theta) - self.major
        phi = np.arctan2(p[:, 2], radial)
        return np.mod(theta, _TAU), np.mod(phi, _TAU)

    def true_normals(self, points) -> np.ndarray:
        """True normals ``(k, 3)`` of the bumped surface at the parameters of ``points``."""
        return self.normals(*self.parameters(points))


def _surface(theta, phi, major, minor, amplitude, waves):
    theta = np.asarray(theta, dtype=np.float64)
    phi = np.asarray(phi, dtype=np.float64)
    radius = minor + amplitude * np.sin(waves[0] * theta) * np.sin(waves[1] * phi)
    ring = major + radius * np.cos(phi)
    return np.column_stack([ring * np.cos(theta), ring * np.sin(theta), radius * np.sin(phi)])


def _normals(theta, phi, major, minor, amplitude, waves):
    theta = np.asarray(theta, dtype=np.float64)
    phi = np.asarray(phi, dtype=np.float64)
    m, n = waves
    ct, st, cp, sp = np.cos(theta), np.sin(theta), np.cos(phi), np.sin(phi)
    height = amplitude * np.sin(m * theta) * np.sin(n * phi)
    dh_theta = amplitude * m * np.cos(m * theta) * np.sin(n * phi)
    dh_phi = amplitude * n * np.sin(m * theta) * np.cos(n * phi)
    radius = minor + height
    out = np.column_stack([cp * ct, cp * st, sp])
    along = np.column_stack([-st, ct, np.zeros_like(st)])  # d ring / d theta / major, and d out / d theta / cos phi
    around = np.column_stack([-sp * ct, -sp * st, cp])  # d out / d phi
    d_theta = (major + radius * cp)[:, None] * along + dh_theta[:, None] * out
    d_phi = radius[:, None] * around + dh_phi[:, None] * out
    normal = np.cross(d_theta, d_phi)
    return normal / np.linalg.norm(normal, axis=1, keepdims=True)


def _grid_faces(rows: int, columns: int, *, wrap: bool) -> np.ndarray:
    """Two counter-clockwise triangles per cell of a (rows x columns) vertex grid (u along columns)."""
    i, j = np.meshgrid(np.arange(rows - (0 if wrap else 1)), np.arange(columns - (0 if wrap else 1)), indexing="ij")
    i, j = i.ravel(), j.ravel()
    i1 = (i + 1) % rows if wrap else i + 1
    j1 = (j + 1) % columns if wrap else j + 1
    a, b, c, d = i * columns + j, i * columns + j1, i1 * columns + j1, i1 * columns + j
    return np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])


def bumped_torus(
    *,
    major: float = 1.0,
    minor: float = 0.4,
    amplitude: float = 0.03,
    waves: tuple[int, int] = (12, 6),
    high_resolution: tuple[int, int] = (720, 360),
    low_resolution: tuple[int, int] = (48, 24),
    charts: tuple[int, int] = (4, 2),
    gutter: float = 0.02,
    mirror: bool = False,
    scale: float = 1.0,
    offset=(0.0, 0.0, 0.0),
) -> BumpedTorus:
    """A high/low pair of a sine-bumped torus with the analytic normal of the bumped surface.

    Parameters
    ----------
    major, minor : float
        Radius of the ring and of the tube.
    amplitude : float
        Height of the bumps (along the tube's outward direction).
    waves : (int, int)
        Whole number of bump periods around the ring and around the tube.
    high_resolution : (int, int)
        Grid of the high mesh (around the ring, around the tube); ``2 * a * b`` triangles.
    low_resolution : (int, int)
        Grid of the low mesh; each count must be a multiple of the matching ``charts`` count.
    charts : (int, int)
        The low mesh's surface is cut into ``charts[0] x charts[1]`` rectangles in (theta, phi), each
        its own UV chart in a cell of a ``charts[0] x charts[1]`` atlas grid.
    gutter : float
        Empty UV margin on each side of each chart, in UV units.
    mirror : bool
        Mirror the U direction of every other chart (those get bitangent sign w = -1).
    scale : float
        Uniform scale of both meshes (the truth's normals do not change).
    offset : (3,) float
        Translation after scaling.

    Returns
    -------
    BumpedTorus

    Examples
    --------
    >>> scene = bumped_torus(high_resolution=(64, 32), low_resolution=(16, 8))
    >>> scene.high.n_faces, scene.low.n_faces, scene.charts.shape
    (4096, 256, (8, 4))
    """
    waves = (int(waves[0]), int(waves[1]))
    (ha, hb), (la, lb), (ca, cb) = high_resolution, low_resolution, charts
    if la % ca or lb % cb:
        raise OptionError(f"low_resolution {tuple(low_resolution)} must be multiples of charts {tuple(charts)}")
    if not 0 <= gutter < 0.5 / max(ca, cb):
        raise OptionError(f"gutter must be in [0, {0.5 / max(ca, cb)}), got {gutter}")
    offset = np.asarray(offset, dtype=np.float64)

    # high: periodic grid, welded
    theta, phi = np.meshgrid(np.arange(ha) * _TAU / ha, np.arange(hb) * _TAU / hb, indexing="xy")
    theta, phi = theta.ravel(), phi.ravel()  # row-major over (phi rows, theta columns)
    high_positions = _surface(theta, phi, major, minor, amplitude, waves) * scale + offset
    high = Mesh(high_positions, _grid_faces(hb, ha, wrap=True), normals=_normals(theta, phi, major, minor, amplitude, waves), name="bumped_torus")

    # low: one open grid per chart
    positions, normals, uvs, faces, face_charts, rects = [], [], [], [], [], []
    per_a, per_b = la // ca, lb // cb
    count = 0
    for j in range(cb):
        for i in range(ca):
            s, t = np.meshgrid(np.arange(per_a + 1) / per_a, np.arange(per_b + 1) / per_b, indexing="xy")
            s, t = s.ravel(), t.ravel()
            th = (i + s) * _TAU / ca
            ph = (j + t) * _TAU / cb
            u0, u1 = i / ca + gutter, (i + 1) / ca - gutter
            v0, v1 = j / cb + gutter, (j + 1) / cb - gutter
            flip = mirror and i % 2 == 1
            u = u1 - s * (u1 - u0) if flip else u0 + s * (u1 - u0)
            v = v0 + t * (v1 - v0)
            positions.append(_surface(th, ph, major, minor, 0.0, waves) * scale + offset)
            normals.append(np.column_stack([np.cos(ph) * np.cos(th), np.cos(ph) * np.sin(th), np.sin(ph)]))
            uvs.append(np.column_stack([u, v]))
            chart_faces = _grid_faces(per_b + 1, per_a + 1, wrap=False)
            faces.append(chart_faces + count)
            face_charts.append(np.full(len(chart_faces), len(rects)))
            rects.append((u0, v0, u1, v1))
            count += s.size
    low = Mesh(np.concatenate(positions), np.concatenate(faces), normals=np.concatenate(normals), uvs=np.concatenate(uvs), name="torus_low")
    return BumpedTorus(
        high, low, np.array(rects, dtype=np.float64), np.concatenate(face_charts), float(major), float(minor), float(amplitude), waves, float(scale), offset
    )


@dataclass(frozen=True)
class DecodeErrors:
    """Angles between decoded and true normals at random points of the low surface.

    Attributes
    ----------
    angles : (k,) float64
        Degrees.
    border : (k,) bool
        Points within ``border_texels`` texels (in UV distance) of their chart's border.
    decoded, truth : (k, 3) float64
        The decoded unit normals and the true ones.
    """

    angles: np.ndarray
    border: np.ndarray
    decoded: np.ndarray
    truth: np.ndarray

    @property
    def mean(self) -> float:
        return float(np.mean(self.angles))

    @property
    def p99(self) -> float:
        return float(np.percentile(self.angles, 99))

    @property
    def border_p99(self) -> float:
        return float(np.percentile(self.angles[self.border], 99)) if self.border.any() else float("nan")

    def __str__(self) -> str:
        return f"mean {self.mean:.4f} deg, p99 {self.p99:.4f} deg, border p99 {self.border_p99:.4f} deg"


def sample_bilinear(image: np.ndarray, uvs: np.ndarray) -> np.ndarray:
    """Bilinear lookup of ``image`` (h, w, c) at ``uvs`` (k, 2), clamped to the edge (texel centres at (i+0.5)/w)."""
    image = np.asarray(image, dtype=np.float64)
    h, w = image.shape[:2]
    x = np.asarray(uvs[:, 0]) * w - 0.5
    y = (1.0 - np.asarray(uvs[:, 1])) * h - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    x0, y0 = x0.astype(np.int64), y0.astype(np.int64)
    x1, y1 = np.clip(x0 + 1, 0, w - 1), np.clip(y0 + 1, 0, h - 1)
    x0, y0 = np.clip(x0, 0, w - 1), np.clip(y0, 0, h - 1)
    top = image[y0, x0] * (1 - fx) + image[y0, x1] * fx
    bottom = image[y1, x0] * (1 - fx) + image[y1, x1] * fx
    return top * (1 - fy) + bottom * fy


def decode_errors(
    scene: BumpedTorus,
    image: np.ndarray,
    *,
    tangents: np.ndarray | None = None,
    space: str = "tangent",
    y: str = "+",
    count: int = 200_000,
    border_texels: float = 1.0,
    seed: int = 0,
) -> DecodeErrors:
    """Decode ``image`` on the low surface as a MikkTSpace renderer would and compare with the truth.

    Random points (uniform by area) of the low mesh read the map bilinearly at their UV; the coefficients
    are decoded with the interpolated frame (:func:`tangentkit.tangentspace.decode_normals`) for tangent
    space, or taken as the normal for object space. The truth is the bumped surface's analytic normal
    where the point's ray (along the low's smooth normal, both ways) meets the high mesh.

    Parameters
    ----------
    scene : BumpedTorus
    image : (h, w, 3) float
        The map as rgb in [0, 1].
    tangents : (3m, 4) float, optional
        The low mesh's per-corner tangents (required for ``space="tangent"``).
    """
    from .raycast import RayCaster
    from .tangentspace import decode_normals, from_rgb, interpolate_frames

    low = scene.low
    rng = np.random.default_rng(seed)
    p = low.positions[low.faces]
    area = np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    triangles = rng.choice(low.n_faces, size=count, p=area / area.sum())
    r1, r2 = rng.random(count), rng.random(count)
    root = np.sqrt(r1)
    barycentrics = np.column_stack([1 - root, root * (1 - r2), root * r2])
    corners = low.faces[triangles]
    points = np.einsum("kc,kcj->kj", barycentrics, low.positions[corners])
    uv = np.einsum("kc,kcj->kj", barycentrics, low.uvs[corners])
    normal = np.einsum("kc,kcj->kj", barycentrics, low.normals[corners])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    c = from_rgb(sample_bilinear(np.asarray(image)[..., :3], uv))
    if space == "tangent":
        frames = interpolate_frames(tangents, low.corners("normals"), triangles, barycentrics)
        decoded = decode_normals(c, frames, y=y)
    else:
        decoded = c / np.linalg.norm(c, axis=1, keepdims=True)
    hits = RayCaster(scene.high).nearest_hit(points, normal)
    if not hits.hit.all():
        raise OptionError(f"{int((~hits.hit).sum())} evaluation rays missed the high mesh")
    hit_points = np.einsum("kc,kcj->kj", hits.barycentrics, scene.high.positions[scene.high.faces[hits.triangles]])
    truth = scene.true_normals(hit_points)
    angles = np.degrees(np.arctan2(np.linalg.norm(np.cross(decoded, truth), axis=1), np.einsum("kj,kj->k", decoded, truth)))
    rect = scene.charts[scene.face_charts[triangles]]
    h, w = np.asarray(image).shape[:2]
    distance = np.minimum.reduce([(uv[:, 0] - rect[:, 0]) * w, (rect[:, 2] - uv[:, 0]) * w, (uv[:, 1] - rect[:, 1]) * h, (rect[:, 3] - uv[:, 1]) * h])
    return DecodeErrors(angles, distance < border_texels, decoded, truth)
