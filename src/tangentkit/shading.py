"""A small CPU renderer, only as large as checking a normal map needs.

One perspective camera, one light (directional or point), the Blinn-Phong model with the terms of the
classic fixed-function fragment shader, visibility by Embree ray casting (one ray per pixel sample), and
shading normals decoded from a tangent-space normal map exactly as a MikkTSpace renderer does:

* bilinear sample of the map at the interpolated UV (texel centres at ``(i + 0.5) / w``, wrap repeat),
  trilinear between mip levels when a texel covers less than a pixel;
* ``c = 2 * rgb - 1`` and :func:`tangentkit.tangentspace.decode_normals` with the frame interpolated
  from the per-corner tangents and normals (not renormalized, bitangent rebuilt per pixel).

The colour of a visible point is (all colours are RGB triples, products per channel)::

    global_ambient * Ma + La * Ma
      + Ld * Md * base * max(N.L, 0)
      + Ls * Ms * max(N.H, 0) ** shininess        (only where N.L > 0)

with ``H = normalize(L + V)``; the result is clipped to [0, 1] like a framebuffer.

References
----------
Blinn, J. F. (1977). Models of light reflection for computer synthesized pictures. SIGGRAPH '77.
Segal, M., Akeley, K. The OpenGL Graphics System, version 2.1, section 2.14.1 (Lighting).
Williams, L. (1983). Pyramidal parametrics. SIGGRAPH '83 (mip-mapping).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from ._errors import MeshError, OptionError
from ._progress import progress as _progress
from ._validate import image_size, map_space
from .mesh import Mesh

__all__ = ["Camera", "Light", "Material", "Rendering", "render"]

_CHUNK = 1 << 19  # ray samples shaded at a time (bounds the memory of the per-sample arrays)


def _vector(name: str, value, *, unit: bool = False) -> np.ndarray:
    array = np.asarray(value, dtype=np.float64)
    if array.shape != (3,) or not np.isfinite(array).all():
        raise OptionError(f"{name} must be 3 finite numbers, got {value!r}")
    if unit:
        length = np.linalg.norm(array)
        if length == 0:
            raise OptionError(f"{name} must not be the zero vector")
        array = array / length
    array.setflags(write=False)
    return array


def _colour(name: str, value) -> np.ndarray:
    array = np.asarray(value, dtype=np.float64)
    if array.ndim == 0:
        array = np.repeat(array, 3)
    if array.shape != (3,) or not np.isfinite(array).all() or (array < 0).any():
        raise OptionError(f"{name} must be a non-negative number or RGB triple, got {value!r}")
    array.setflags(write=False)
    return array


def _lerp(weights: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Barycentric interpolation: (k, 3) weights of (k, 3, c) corner values -> (k, c)."""
    return np.matmul(weights[:, None, :], corners)[:, 0]


def _length(vectors: np.ndarray) -> np.ndarray:
    """Row lengths of (k, 3) vectors as (k, 1) (faster than np.linalg.norm on many short rows)."""
    return np.sqrt(np.einsum("kj,kj->k", vectors, vectors))[:, None]


# ----------------------------------------------------------------------------------------------------
# scene description


@dataclass(frozen=True, eq=False)
class Camera:
    """A pinhole perspective camera.

    Parameters
    ----------
    position, target : (3,) float
        Eye point and the point it looks at, in the mesh's units.
    up : (3,) float
        Approximate up direction of the picture (must not be parallel to the view direction).
    fov : float
        Vertical field of view in degrees, in (0, 180).

    Examples
    --------
    >>> import tangentkit as tk
    >>> camera = tk.Camera(position=(0, 0, 5), target=(0, 0, 0), up=(0, 1, 0), fov=40)
    >>> camera.forward.tolist()
    [0.0, 0.0, -1.0]
    """

    position: np.ndarray
    target: np.ndarray = (0.0, 0.0, 0.0)
    up: np.ndarray = (0.0, 0.0, 1.0)
    fov: float = 30.0

    def __post_init__(self) -> None:
        position = _vector("camera position", self.position)
        target = _vector("camera target", self.target)
        up = _vector("camera up", self.up, unit=True)
        fov = float(self.fov)
        if not 0.0 < fov < 180.0:
            raise OptionError(f"fov must be in (0, 180) degrees, got {self.fov!r}")
        forward = target - position
        if np.linalg.norm(forward) == 0:
            raise OptionError("camera position and target must differ")
        forward = forward / np.linalg.norm(forward)
        right = np.cross(forward, up)
        if np.linalg.norm(right) < 1e-9:
            raise OptionError(f"camera up {up.tolist()} is parallel to the view direction {forward.tolist()}")
        for name, value in (("position", position), ("target", target), ("up", up), ("fov", fov)):
            object.__setattr__(self, name, value)

    @property
    def forward(self) -> np.ndarray:
        direction = self.target - self.position
        return direction / np.linalg.norm(direction)

    def basis(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Unit right, up and forward vectors of the picture."""
        forward = self.forward
        right = np.cross(forward, self.up)
        right /= np.linalg.norm(right)
        return right, np.cross(right, forward), forward

    @classmethod
    def framing(cls, positions, *, direction, fov: float = 30.0, up=None, margin: float = 1.05) -> "Camera":
        """A camera looking at the bounding sphere of ``positions`` from ``direction``, filling the picture.

        Parameters
        ----------
        positions : (n, 3) float or Mesh
        direction : (3,) float
            From the centre toward the eye.
        fov : float
            Vertical field of view in degrees.
        up : (3,) float, optional
            Default: the world axis z, or y when the view is within 30 degrees of z.
        margin : float
            The sphere's radius times ``margin`` fits the vertical field of view.
        """
        if isinstance(positions, Mesh):
            used = np.zeros(positions.n_vertices, dtype=bool)
            used[positions.faces.reshape(-1)] = True
            positions = positions.positions[used]
        positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
        low, high = positions.min(axis=0), positions.max(axis=0)
        centre = (low + high) / 2.0
        radius = float(np.max(np.linalg.norm(positions - centre, axis=1))) or 1.0
        direction = _vector("direction", direction, unit=True)
        if up is None:
            up = (0.0, 1.0, 0.0) if abs(direction[2]) > np.cos(np.radians(30.0)) else (0.0, 0.0, 1.0)
        distance = radius * float(margin) / np.sin(np.radians(float(fov)) / 2.0)
        return cls(position=centre + distance * direction, target=centre, up=up, fov=fov)

    def rays(self, height: int, width: int, samples: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
        """Directions of every pixel sample, ``(height, width, samples ** 2, 3)``, not normalized.

        Returns
        -------
        directions : (h, w, samples ** 2, 3) float64
            ``forward + x * right + y * up`` through the sample's position on the image plane at
            distance 1; samples lie on a regular ``samples x samples`` grid inside each pixel.
        step_x, step_y : (3,) float64
            Change of the direction from one sample to the next along a row / down a column.
        samples : int
            Samples per pixel and axis.
        """
        n = int(samples)
        right, up, forward = self.basis()
        half = np.tan(np.radians(self.fov) / 2.0)
        aspect = width / height
        offsets = (np.arange(n) + 0.5) / n
        cols = (np.arange(width)[:, None] + offsets[None, :]).reshape(-1)  # (w * n,)
        rows = (np.arange(height)[:, None] + offsets[None, :]).reshape(-1)  # (h * n,)
        x = (2.0 * cols / width - 1.0) * half * aspect
        y = (1.0 - 2.0 * rows / height) * half
        directions = forward + x[None, :, None] * right + y[:, None, None] * up  # (h n, w n, 3)
        directions = directions.reshape(height, n, width, n, 3).transpose(0, 2, 1, 3, 4).reshape(height, width, n * n, 3)
        step_x = (2.0 * half * aspect / (width * n)) * right
        step_y = -(2.0 * half / (height * n)) * up
        return directions, step_x, step_y, n


@dataclass(frozen=True, eq=False)
class Light:
    """One light source with ambient, diffuse and specular colours.

    Parameters
    ----------
    kind : {'directional', 'point'}
    direction : (3,) float
        Directional light: the direction from the surface toward the light (like OpenGL's position
        with w = 0).
    position : (3,) float, optional
        Point light: its position (no attenuation).
    ambient, diffuse, specular : float or (3,) float
        The light's colours ``La``, ``Ld``, ``Ls`` (OpenGL's defaults for light 0: 0, 1, 1).
    """

    kind: Literal["directional", "point"] = "directional"
    direction: np.ndarray = (0.0, 0.0, 1.0)
    position: np.ndarray | None = None
    ambient: np.ndarray = 0.0
    diffuse: np.ndarray = 1.0
    specular: np.ndarray = 1.0

    def __post_init__(self) -> None:
        if self.kind not in ("directional", "point"):
            raise OptionError(f"light kind must be 'directional' or 'point', got {self.kind!r}")
        if self.kind == "point":
            if self.position is None:
                raise OptionError("a point light needs a position")
            object.__setattr__(self, "position", _vector("light position", self.position))
        object.__setattr__(self, "direction", _vector("light direction", self.direction, unit=True))
        for name in ("ambient", "diffuse", "specular"):
            object.__setattr__(self, name, _colour(f"light {name}", getattr(self, name)))

    def toward(self, points: np.ndarray) -> np.ndarray:
        """Unit vectors from each point toward the light, ``(k, 3)``."""
        if self.kind == "directional":
            return np.broadcast_to(self.direction, points.shape)
        vector = self.position - points
        return vector / np.linalg.norm(vector, axis=1, keepdims=True).clip(1e-300)


@dataclass(frozen=True, eq=False)
class Material:
    """Blinn-Phong material colours and exponent.

    Parameters
    ----------
    ambient, diffuse, specular : float or (3,) float
        ``Ma``, ``Md``, ``Ms``. Defaults: OpenGL's ambient 0.2 and diffuse 0.8, and a specular of 0.3
        (OpenGL's is 0) so that highlights show normal errors.
    shininess : float
        Blinn-Phong exponent (>= 0).
    """

    ambient: np.ndarray = 0.2
    diffuse: np.ndarray = 0.8
    specular: np.ndarray = 0.3
    shininess: float = 32.0

    def __post_init__(self) -> None:
        for name in ("ambient", "diffuse", "specular"):
            object.__setattr__(self, name, _colour(f"material {name}", getattr(self, name)))
        shininess = float(self.shininess)
        if not (np.isfinite(shininess) and shininess >= 0):
            raise OptionError(f"shininess must be a non-negative number, got {self.shininess!r}")
        object.__setattr__(self, "shininess", shininess)


@dataclass(frozen=True, eq=False)
class Rendering:
    """A rendered picture and what the check needs from it.

    Attributes
    ----------
    image : (h, w, 3) float32
        Shaded colours in [0, 1] (linear), background where no sample hit; average of the samples.
    normals : (h, w, 3) float64
        Mean of the samples' unit shading normals, renormalized (zeros where nothing was hit).
    coverage : (h, w) float64
        Fraction of the pixel's samples that hit the mesh.
    depth : (h, w) float64
        Mean distance from the eye of the samples that hit (inf where none did).
    """

    image: np.ndarray
    normals: np.ndarray
    coverage: np.ndarray
    depth: np.ndarray
    camera: Camera = field(repr=False, default=None)


# ----------------------------------------------------------------------------------------------------
# texture sampling


def _bilinear(texture: np.ndarray, uvs: np.ndarray) -> np.ndarray:
    """Bilinear, wrap-repeat sample of ``texture`` (h, w, c) at ``uvs`` (k, 2); texel centres at (i + .5)/w."""
    height, width, channels = texture.shape
    x = uvs[:, 0] * width - 0.5
    y = (1.0 - uvs[:, 1]) * height - 0.5
    x0 = np.floor(x)
    y0 = np.floor(y)
    fx = (x - x0)[:, None]
    fy = (y - y0)[:, None]
    x0 = x0.astype(np.int64) % width
    y0 = y0.astype(np.int64) % height
    x1 = (x0 + 1) % width
    y1 = (y0 + 1) % height
    flat = texture.reshape(-1, channels)
    top = flat[y0 * width + x0] * (1.0 - fx) + flat[y0 * width + x1] * fx
    bottom = flat[y1 * width + x0] * (1.0 - fx) + flat[y1 * width + x1] * fx
    return top * (1.0 - fy) + bottom * fy


def _trilinear(levels, uvs: np.ndarray, lod: np.ndarray | None) -> np.ndarray:
    """Sample a mip chain: bilinear in the two levels around ``lod`` (level 0 only when ``lod`` is None)."""
    if lod is None or len(levels) == 1:
        return _bilinear(levels[0], uvs)
    lod = np.clip(lod, 0.0, len(levels) - 1)
    below = np.floor(lod).astype(np.int64)
    fraction = (lod - below)[:, None]
    out = np.zeros((uvs.shape[0], levels[0].shape[2]), dtype=np.float64)
    for level in range(len(levels)):
        lower = below == level
        upper = (below + 1 == level) & (fraction[:, 0] > 0)
        rows = np.flatnonzero(lower | upper)
        if rows.size == 0:
            continue
        weight = np.where(lower[rows, None], 1.0 - fraction[rows], fraction[rows])
        out[rows] += weight * _bilinear(levels[level], uvs[rows])
    return out


def _texture_lod(duv_x: np.ndarray, duv_y: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Mip level from the UV change across one pixel sample: log2 of the longer footprint in texels."""
    scale = np.array([shape[1], shape[0]], dtype=np.float64)
    footprint = np.maximum(np.linalg.norm(duv_x * scale, axis=1), np.linalg.norm(duv_y * scale, axis=1))
    with np.errstate(divide="ignore", invalid="ignore"):
        lod = np.log2(footprint)
    return np.nan_to_num(lod, nan=0.0, posinf=64.0, neginf=0.0)


# ----------------------------------------------------------------------------------------------------
# the renderer


def _samples(samples) -> int:
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 1:
        raise OptionError(f"samples must be a positive integer (per pixel and axis), got {samples!r}")
    return int(samples)


def _texture(name: str, image, channels: tuple[int, ...]) -> np.ndarray:
    from .bump import _image

    return _image(name, image, channels=channels)


def _corner_tangents(mesh: Mesh, tangents) -> np.ndarray:
    """Per-corner tangents: given, the mesh's own (per vertex, as a glTF renderer uses them), or MikkTSpace."""
    m = mesh.n_faces
    if tangents is not None:
        array = np.asarray(tangents, dtype=np.float64)
        if array.shape != (3 * m, 4) or not np.isfinite(array).all():
            raise MeshError(f"tangents must be per-corner, shape ({3 * m}, 4), got {array.shape}")
        return array
    if mesh.tangents is not None:
        return mesh.corners("tangents")
    from .tangents import corner_tangents

    return corner_tangents(mesh.positions, _vertex_normals(mesh), mesh.uvs, mesh.faces, method="mikktspace")


def _vertex_normals(mesh: Mesh) -> np.ndarray:
    return mesh.normals if mesh.normals is not None else mesh.vertex_normals()


class _Surface:
    """What shading needs of a mesh, gathered per corner once (reused by the check for several views)."""

    def __init__(self, mesh: Mesh, *, tangents=None, need_uvs: bool, need_tangents: bool, caster=None) -> None:
        from .raycast import RayCaster

        if need_uvs and mesh.uvs is None:
            raise MeshError(f"mesh {mesh.name + ' ' if mesh.name else ''}has no UVs; textures need them")
        if caster is not None and (not isinstance(caster, RayCaster) or caster.n_faces != mesh.n_faces):
            what = f"one of {caster.n_faces} faces" if isinstance(caster, RayCaster) else type(caster).__name__
            raise OptionError(f"caster must be a RayCaster built for this mesh ({mesh.n_faces} faces), got {what}")
        self.mesh = mesh
        self.caster = caster if caster is not None else RayCaster(mesh)
        self.corner_positions = mesh.positions[mesh.faces]  # (m, 3, 3)
        normals = _vertex_normals(mesh)
        length = np.linalg.norm(normals, axis=1, keepdims=True)
        unit = np.divide(normals, length, out=np.zeros_like(normals), where=length > 0)
        self.corner_normals = unit[mesh.faces].reshape(-1, 3)
        self.face_normals = np.cross(
            self.corner_positions[:, 1] - self.corner_positions[:, 0], self.corner_positions[:, 2] - self.corner_positions[:, 0]
        )
        self.corner_uvs = mesh.uvs[mesh.faces] if mesh.uvs is not None else None
        self.uv_gradients = _uv_gradients(self.corner_positions, self.corner_uvs) if need_uvs else None
        self.corner_tangents = _corner_tangents(mesh, tangents) if need_tangents else None


def _uv_gradients(corner_positions: np.ndarray, corner_uvs: np.ndarray) -> np.ndarray:
    """Per face, the (2, 3) matrix taking a position offset in the face's plane to the UV offset."""
    e1, e2 = corner_positions[:, 1] - corner_positions[:, 0], corner_positions[:, 2] - corner_positions[:, 0]
    d1, d2 = corner_uvs[:, 1] - corner_uvs[:, 0], corner_uvs[:, 2] - corner_uvs[:, 0]
    g11, g12, g22 = (e1 * e1).sum(1), (e1 * e2).sum(1), (e2 * e2).sum(1)
    det = g11 * g22 - g12 * g12
    uv_edges = np.stack([d1, d2], axis=2)  # (m, 2 uv, 2 edges)
    edges = np.stack([e1, e2], axis=1)  # (m, 2 edges, 3)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        inverse = np.stack([np.stack([g22, -g12], -1), np.stack([-g12, g11], -1)], -2) / det[:, None, None]  # (m, 2, 2)
        gradients = uv_edges @ inverse @ edges
    gradients[~np.isfinite(gradients).all(axis=(1, 2))] = 1e6  # zero-area face: the coarsest mip level
    return gradients


def _uv_differentials(surface: "_Surface", triangles, points, directions, step_x, step_y, origin) -> tuple[np.ndarray, np.ndarray]:
    """UV change from this sample to the next one along x and y: neighbour rays meet the hit triangle's plane."""
    plane = surface.face_normals[triangles]
    gradients = surface.uv_gradients[triangles]
    depth = ((points - origin) * plane).sum(1)
    out = []
    for step in (step_x, step_y):
        neighbour = directions + step
        with np.errstate(divide="ignore", invalid="ignore"):
            t = depth / (neighbour * plane).sum(1)
            delta = origin + t[:, None] * neighbour - points
            duv = np.einsum("kij,kj->ki", gradients, delta)
        duv[~np.isfinite(duv).all(axis=1) | (t <= 0)] = 1e6  # grazing: the coarsest level
        out.append(duv)
    return out[0], out[1]


def _decoded(surface, coefficients, triangles, weights, y: str, space: str) -> np.ndarray:
    """The normals a map's ``coefficients`` (``2 rgb - 1``, (k, 3)) stand for at the hits (triangle, barycentric
    weights): decoded in the surface's interpolated tangent frames, or, in object space, the coefficients
    themselves (not made unit)."""
    if space == "object":
        return coefficients
    from .tangentspace import decode_normals, interpolate_frames

    frames = interpolate_frames(surface.corner_tangents, surface.corner_normals, triangles, weights)
    return decode_normals(coefficients, frames, y=y)


def _shade_samples(
    surface: _Surface,
    camera: Camera,
    light: Light,
    material: Material,
    global_ambient: np.ndarray,
    directions: np.ndarray,
    step_x: np.ndarray,
    step_y: np.ndarray,
    normal_chain,
    color_chain,
    y: str,
    toksvig: bool,
    space: str = "tangent",
):
    """Cast and shade one chunk of samples: colours (k, 3), normals (k, 3), hit (k,), distances (k,)."""
    k = directions.shape[0]
    origin = camera.position
    hits = surface.caster.first_hit(np.broadcast_to(origin, (k, 3)), directions)
    hit = hits.triangles >= 0
    colours = np.zeros((k, 3))
    normals = np.zeros((k, 3))
    rows = np.flatnonzero(hit)
    if rows.size == 0:
        return colours, normals, hit, hits.distances
    triangles = hits.triangles[rows]
    weights = hits.barycentrics[rows]
    unit_directions = directions[rows] / _length(directions[rows])
    points = _lerp(weights, surface.corner_positions[triangles])
    corners = 3 * triangles[:, None] + np.arange(3)
    shading = _lerp(weights, surface.corner_normals[corners])
    spec_exponent = np.full(rows.size, material.shininess)
    spec_scale = np.ones(rows.size)
    base = np.ones((rows.size, 3))
    if normal_chain is not None or color_chain is not None:
        uvs = _lerp(weights, surface.corner_uvs[triangles])
        need_lod = (normal_chain is not None and len(normal_chain.levels) > 1) or (color_chain is not None and len(color_chain) > 1)
        if need_lod:
            duv_x, duv_y = _uv_differentials(surface, triangles, points, directions[rows], step_x, step_y, origin)
        if normal_chain is not None:
            lod = _texture_lod(duv_x, duv_y, normal_chain.levels[0].shape[:2]) if len(normal_chain.levels) > 1 else None
            shading = _decoded(surface, 2.0 * _trilinear(normal_chain.levels, uvs, lod) - 1.0, triangles, weights, y, space)
            if toksvig and lod is not None:
                lengths = _trilinear([level[:, :, None] for level in normal_chain.lengths], uvs, lod)[:, 0]
                from .bump import toksvig_shininess

                spec_exponent, spec_scale = toksvig_shininess(lengths, material.shininess)
        if isinstance(color_chain, _Pages):  # each face its own page; a face without one stays white
            page = color_chain.faces[triangles]
            for p in np.unique(page[page >= 0]).tolist():
                chosen, levels = np.flatnonzero(page == p), color_chain.chains[p]
                lod = _texture_lod(duv_x[chosen], duv_y[chosen], levels[0].shape[:2]) if len(levels) > 1 else None
                base[chosen] = _trilinear(levels, uvs[chosen], lod)[:, :3]
        elif color_chain is not None:
            lod = _texture_lod(duv_x, duv_y, color_chain[0].shape[:2]) if len(color_chain) > 1 else None
            base = _trilinear(color_chain, uvs, lod)[:, :3]
    length = _length(shading)
    shading = np.divide(shading, length, out=np.zeros_like(shading), where=length > 0)
    to_light = light.toward(points)
    to_eye = -unit_directions
    half = to_light + to_eye
    half /= _length(half).clip(1e-300)
    n_dot_l = np.einsum("kj,kj->k", shading, to_light)
    n_dot_h = np.clip(np.einsum("kj,kj->k", shading, half), 0.0, None)
    lit = n_dot_l > 0
    diffuse = np.clip(n_dot_l, 0.0, None)[:, None] * (light.diffuse * material.diffuse) * base
    with np.errstate(divide="ignore", invalid="ignore"):
        highlight = np.where(lit, spec_scale * np.power(n_dot_h, spec_exponent), 0.0)
    specular = highlight[:, None] * (light.specular * material.specular)
    ambient = (global_ambient + light.ambient) * material.ambient
    colours[rows] = np.clip(ambient + diffuse + specular, 0.0, 1.0)
    normals[rows] = shading
    return colours, normals, hit, hits.distances


def render(
    mesh: Mesh,
    *,
    camera: Camera,
    light: Light | None = None,
    material: Material | None = None,
    normal_map=None,
    base_color=None,
    tangents=None,
    size=256,
    samples: int = 1,
    y: Literal["+", "-"] = "+",
    space: Literal["tangent", "object"] = "tangent",
    global_ambient=0.2,
    background=0.0,
    mipmaps: bool = True,
    toksvig: bool = False,
    caster=None,
    progress: bool = False,
) -> Rendering:
    """Render ``mesh`` with Blinn-Phong shading, optionally through a normal map.

    Parameters
    ----------
    mesh : Mesh
        Its normals are the vertex normals (the angle-weighted smooth normals when it has none); UVs
        are needed with a normal map or base colour.
    camera : Camera
    light : Light, optional
        Default: a white directional light from over the camera's right shoulder.
    material : Material, optional
        Default: ``Material()``.
    normal_map : (h, w, 3 or 4) float array or MipChain, optional
        Normal map, ``rgb = (c + 1) / 2`` in [0, 1] (tangent-space coefficients ``c``, or with
        ``space="object"`` the normal itself in the mesh's axes), or its :func:`normal_mipmaps` chain
        (built once, reused for several views).
    base_color : (h, w, 1, 3 or 4) float array, or a sequence of them, optional
        Multiplies the diffuse term (alpha is ignored). A sequence holds one image per texture of a mesh
        of several pages (``mesh.textures``), each face showing its own (``mesh.face_textures``; a face
        with -1 stays white).
    tangents : (3m, 4) float, optional
        Per-corner tangents the map was made for. Default: the mesh's own ``tangents`` (per vertex,
        as a glTF renderer uses TANGENT), else MikkTSpace tangents of the mesh.
    size : int or (height, width)
        Picture size in pixels.
    samples : int
        Samples per pixel and axis (``samples ** 2`` rays per pixel, on a regular grid), averaged;
        the same meaning as the baker's ``samples``.
    y : {'+', '-'}
        Green convention of a tangent-space normal map.
    space : {'tangent', 'object'}
        What the normal map holds: MikkTSpace coefficients (decoded with the tangent frames) or
        object-space normals (used as they are, after ``2 rgb - 1`` and normalization; ``y`` and the
        tangents play no part), as ``bake(..., space=)`` writes them.
    global_ambient, background : float or (3,) float
        Scene ambient colour (OpenGL's default 0.2) and colour where no sample hits.
    mipmaps : bool
        Sample mip chains (trilinear) when a texel covers less than a pixel sample; without, level 0 only.
    toksvig : bool
        Lower the specular exponent where mip levels average diverging normals (Toksvig 2005).
    caster : RayCaster, optional
        A caster already built for ``mesh`` (saves building it again for several views).
    progress : bool
        Show a progress bar.

    Returns
    -------
    Rendering

    Notes
    -----
    Visibility: one Embree ray per sample from the eye; both sides of a triangle are visible and are
    shaded with the same (front) normal. Mip level: ``log2`` of the longer of the two UV footprints of a
    sample (neighbour sample rays intersected with the hit triangle's plane), in texels.

    Examples
    --------
    >>> import numpy as np, tangentkit as tk
    >>> quad = tk.Mesh([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], [[0, 1, 2], [0, 2, 3]])
    >>> camera = tk.Camera(position=(0, 0, 3), up=(0, 1, 0), fov=20)
    >>> picture = tk.render(quad, camera=camera, light=tk.Light(direction=(0, 0, 1)), size=8)
    >>> picture.image.shape, bool(picture.coverage.all())
    ((8, 8, 3), True)
    """
    if not isinstance(mesh, Mesh):
        raise MeshError(f"render needs a tangentkit.Mesh, got {type(mesh).__name__}")
    if not isinstance(camera, Camera):
        raise OptionError(f"camera must be a tangentkit.Camera, got {type(camera).__name__}")
    light = default_light(camera) if light is None else light
    if not isinstance(light, Light):
        raise OptionError(f"light must be a tangentkit.Light, got {type(light).__name__}")
    material = Material() if material is None else material
    if not isinstance(material, Material):
        raise OptionError(f"material must be a tangentkit.Material, got {type(material).__name__}")
    height, width = image_size(size)
    samples = _samples(samples)
    map_space(space)
    if y not in ("+", "-"):
        raise OptionError(f"y must be '+' (OpenGL, glTF, Blender) or '-' (DirectX), got {y!r}")
    global_ambient = _colour("global_ambient", global_ambient)
    background = _colour("background", background)
    normal_chain = color_chain = None
    if normal_map is not None:
        from .bump import MipChain, normal_mipmaps

        if isinstance(normal_map, MipChain):
            normal_chain = normal_map if mipmaps else MipChain(normal_map.levels[:1], normal_map.lengths[:1])
        else:
            image = _texture("normal_map", normal_map, (3, 4))[:, :, :3]
            normal_chain = normal_mipmaps(image) if mipmaps else MipChain((image,), (np.ones(image.shape[:2], np.float32),))
    if base_color is not None:
        from .bump import color_mipmaps

        def chain(name, value):
            image = _texture(name, value, (1, 3, 4))
            image = np.repeat(image, 3, axis=2) if image.shape[2] == 1 else image[:, :, :3]
            return color_mipmaps(image) if mipmaps else [image]

        if isinstance(base_color, (list, tuple)):  # one image per texture page of the mesh
            if mesh.face_textures is None or len(base_color) != len(mesh.textures):
                raise OptionError(
                    f"base_color as a sequence needs one image per texture of the mesh (Mesh.textures, {len(mesh.textures)}), got {len(base_color)}"
                )
            color_chain = _Pages([chain(f"base_color[{i}]", image) for i, image in enumerate(base_color)], mesh.face_textures)
        else:
            color_chain = chain("base_color", base_color)
    tangent_space = normal_map is not None and space == "tangent"
    surface = _Surface(mesh, tangents=tangents, need_uvs=normal_map is not None or base_color is not None, need_tangents=tangent_space, caster=caster)
    return _render_surface(
        surface, camera, light, material, global_ambient, background, (height, width), samples, normal_chain, color_chain, y, toksvig, progress,
        space=space,
    )


class _Pages:
    """Base-colour mip chains, one per texture page, and each face's page (-1: none)."""

    def __init__(self, chains: list, faces: np.ndarray) -> None:
        self.chains, self.faces = chains, faces

    def __len__(self) -> int:  # levels, as a chain's length tells whether a footprint (LOD) is needed
        return max(len(chain) for chain in self.chains)


def _render_surface(
    surface, camera, light, material, global_ambient, background, shape, samples, normal_chain, color_chain, y, toksvig, progress, *, space="tangent"
) -> Rendering:
    height, width = shape
    directions, step_x, step_y, _ = camera.rays(height, width, samples)
    samples = samples * samples  # rays per pixel from here on
    image = np.empty((height, width, 3))
    normals = np.empty((height, width, 3))
    coverage = np.empty((height, width))
    depth = np.empty((height, width))
    rows_per_chunk = max(1, _CHUNK // (width * samples))
    with _progress(height, "render", enabled=progress, unit="row") as bar:
        for start in range(0, height, rows_per_chunk):
            stop = min(height, start + rows_per_chunk)
            chunk = directions[start:stop].reshape(-1, 3)
            colours, sample_normals, hit, distances = _shade_samples(
                surface, camera, light, material, global_ambient, chunk, step_x, step_y, normal_chain, color_chain, y, toksvig, space
            )
            shape3 = (stop - start, width, samples)
            colours = np.where(hit[:, None], colours, background).reshape(shape3 + (3,))
            hit = hit.reshape(shape3)
            count = hit.sum(axis=2)
            image[start:stop] = colours.mean(axis=2)
            mean_normal = sample_normals.reshape(shape3 + (3,)).sum(axis=2)
            length = np.linalg.norm(mean_normal, axis=2, keepdims=True)
            normals[start:stop] = np.divide(mean_normal, length, out=np.zeros_like(mean_normal), where=length > 0)
            coverage[start:stop] = count / samples
            hit_distance = np.where(hit, distances.reshape(shape3), 0.0).sum(axis=2)
            with np.errstate(invalid="ignore", divide="ignore"):
                depth[start:stop] = np.where(count > 0, hit_distance / count, np.inf)
            bar.update(stop - start)
    return Rendering(image.astype(np.float32), normals, coverage, depth, camera)


def default_light(camera: Camera) -> Light:
    """A white directional light from above and to the right of the camera (shows relief and highlights)."""
    right, up, forward = camera.basis()
    return Light(direction=-forward + 0.5 * right + 0.6 * up)
