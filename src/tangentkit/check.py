"""Checking a tangent-space normal map: does the low mesh + map shade like the high mesh?

Two independent measurements, both through the renderer's decode (:mod:`tangentkit.tangentspace`):

* **views**: render the high mesh (its own normals), the low mesh with the map and the low mesh without
  it from several views around the bounding sphere. Per pixel, the angle between the low + map shading
  normal and the high normal belonging to the low surface point the pixel shows (found by the baker's
  ray, below), so parallax between the two surfaces is not counted as a map error; the same for the
  bare low mesh, which a right map must improve on by far; and the difference of the shaded pictures
  of high and low + map where both show a surface.
* **texels**: for every texel whose centre a low triangle covers, decode the texel with the low frame
  there and compare it with the high normal found the way a baker finds it (a ray from ``p + front * n``
  back along the smooth normal ``n`` for at most ``front + rear``, first high hit).

A map with a flipped green channel, made for another UV set (or rotated, mirrored), or encoded with a
different tangent basis decodes to normals that disagree with the high mesh: the verdict fails.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from ._errors import MeshError, OptionError
from ._validate import image_size, map_space, warn_degenerate
from .mesh import Mesh

__all__ = ["check_normal_map", "CheckResult"]

_CHUNK = 1 << 20
# degrees: a bare low mesh whose mean error is below this already matches the high mesh, and the
# map's error as a fraction of it (``max_error_ratio``) is neither tested nor printed
RATIO_FLOOR = 1.0


@dataclass(frozen=True, eq=False)
class CheckResult:
    """What :func:`check_normal_map` measured, and the verdict.

    Attributes
    ----------
    passed : bool
    reasons : tuple of str
        One line per failed criterion (empty when passed).
    view_mean_angle, view_p95_angle : float
        Degrees between the low + map shading normal of each compared pixel and the high normal of the
        low surface point it shows, over all views.
    plain_mean_angle : float
        The same mean for the low mesh without the map (what the map has to correct).
    error_ratio : float
        ``view_mean_angle / plain_mean_angle``: below 1 when the map improves on the bare low mesh.
    image_difference : float
        Mean absolute difference of the shaded pictures (high vs low + map), in [0, 1] colour units.
    texel_mean_angle, texel_p95_angle : float
        Degrees between the decoded map and the high normal over the texels whose ray hit the high mesh.
    texel_coverage : float
        Fraction of the map's texels whose centre a low triangle covers.
    texel_hits : float
        Fraction of those texels whose ray found the high mesh.
    compared_pixels : int
        Pixels compared over all views.
    cameras : tuple of Camera
    high, mapped, plain : (v, h, w, 3) float32
        Renders of each view: high mesh, low mesh with the map, low mesh without it.
    angles : (v, h, w) float64
        Per-pixel angle (degrees) of the view statistics, NaN where not compared.
    texel_angles : (H, W) float64
        Per-texel angle (degrees), NaN where not covered or the ray missed.
    thresholds : dict
        The thresholds the verdict used.
    """

    passed: bool
    reasons: tuple
    view_mean_angle: float
    view_p95_angle: float
    plain_mean_angle: float
    error_ratio: float
    image_difference: float
    texel_mean_angle: float
    texel_p95_angle: float
    texel_coverage: float
    texel_hits: float
    compared_pixels: int
    cameras: tuple = field(repr=False)
    high: np.ndarray = field(repr=False)
    mapped: np.ndarray = field(repr=False)
    plain: np.ndarray = field(repr=False)
    angles: np.ndarray = field(repr=False)
    texel_angles: np.ndarray = field(repr=False)
    thresholds: dict = field(repr=False)

    def summary(self) -> str:
        """One line with the verdict and the figures."""
        verdict = "PASS" if self.passed else "FAIL"
        # below RATIO_FLOOR the bare low mesh already matches the high one: a ratio to it means nothing
        ratio = f"ratio {self.error_ratio:.2f}" if self.plain_mean_angle >= RATIO_FLOOR else f"below {RATIO_FLOOR:g} deg: no ratio"
        view = (
            f"view angle mean {self.view_mean_angle:.2f} deg, p95 {self.view_p95_angle:.2f} deg (no map: mean {self.plain_mean_angle:.2f} deg, {ratio})"
            if np.isfinite(self.view_mean_angle) else "no view pixel compared"
        )
        texel = (
            f"texel angle mean {self.texel_mean_angle:.2f} deg, p95 {self.texel_p95_angle:.2f} deg"
            if np.isfinite(self.texel_mean_angle) else "no texel compared"
        )
        text = (
            f"{verdict}: {view}; {texel} "
            f"({100 * self.texel_coverage:.0f}% of texels covered, {100 * self.texel_hits:.0f}% hit); "
            f"image difference {self.image_difference:.4f}; {len(self.cameras)} views"
        )
        if self.reasons:
            text += " -- " + "; ".join(self.reasons)
        return text

    def panels(self, *, max_angle: float | None = None) -> list[np.ndarray]:
        """Per view, one picture: high | low + map | low without map | error heat map with a scale bar.

        Parameters
        ----------
        max_angle : float, optional
            Angle (degrees) at the top of the colour scale; default twice the p95 threshold.

        Returns
        -------
        list of (h, 4 w + bar, 3) float32
            The scale bar runs from 0 (bottom) to ``max_angle`` (top), with a tick every 5 degrees (10
            above 40), each numbered in degrees, and a long tick at the p95 threshold. Grey pixels were
            not compared.
        """
        top = float(max_angle) if max_angle is not None else 2.0 * float(self.thresholds["max_p95_angle"])
        out = []
        for view in range(len(self.cameras)):
            heat = heat_map(self.angles[view], top)
            bar = scale_bar(self.angles.shape[1], top, marker=float(self.thresholds["max_p95_angle"]))
            gap = np.full((self.angles.shape[1], 2, 3), 1.0, dtype=np.float32)
            out.append(np.concatenate([self.high[view], gap, self.mapped[view], gap, self.plain[view], gap, heat, bar], axis=1))
        return out


# colour scale of the heat maps: dark blue (0) - cyan - green - yellow - red (max)
_STOPS = np.array([[0.05, 0.05, 0.45], [0.0, 0.6, 1.0], [0.3, 0.9, 0.3], [1.0, 0.9, 0.0], [0.85, 0.0, 0.0]])
_UNCOMPARED = 0.15


def _colour_scale(fraction: np.ndarray) -> np.ndarray:
    position = np.clip(fraction, 0.0, 1.0) * (len(_STOPS) - 1)
    low = np.minimum(np.floor(position).astype(np.int64), len(_STOPS) - 2)
    t = (position - low)[..., None]
    return _STOPS[low] * (1.0 - t) + _STOPS[low + 1] * t


def heat_map(angles: np.ndarray, max_angle: float) -> np.ndarray:
    """(h, w, 3) float32 colours of ``angles`` (degrees) on the 0..``max_angle`` scale; grey where NaN."""
    angles = np.asarray(angles, dtype=np.float64)
    colours = _colour_scale(np.nan_to_num(angles, nan=0.0) / max_angle)
    colours[np.isnan(angles)] = _UNCOMPARED
    return colours.astype(np.float32)


def scale_bar(height: int, max_angle: float, *, marker: float | None = None, width: int | None = None) -> np.ndarray:
    """A vertical colour scale (0 at the bottom, ``max_angle`` at the top), with ticks and their numbers.

    Returns (h, w, 3) float32 on white: the colour strip, a tick every 5 degrees (10 above 40, 30 above 120)
    with its value in degrees written beside it, and a longer, thicker tick at ``marker`` (the check's p95
    threshold). ``width`` is the colour strip's width (default ``max(8, height // 16)``); the numbers add
    their own columns.
    """
    from ._glyphs import HEIGHT, text_mask

    strip_width = width or max(8, height // 16)
    scale = 2 if height >= 480 else 1
    step = 5.0 if max_angle <= 40 else 10.0 if max_angle <= 120 else 30.0
    ticks = np.arange(0.0, max_angle + 1e-9, step)
    labels = [f"{value:g}°" for value in ticks]
    label_width = max(text_mask(label, scale=scale).shape[1] for label in labels) if labels else 0
    tick = max(3, strip_width // 2)
    image = np.ones((height, strip_width + tick + 2 + label_width + 2, 3))
    fraction = 1.0 - (np.arange(height) + 0.5) / height
    image[:, :strip_width] = _colour_scale(fraction)[:, None, :]

    def row_of(value: float) -> int:
        return int(np.clip(round((1.0 - value / max_angle) * (height - 1)), 0, height - 1))

    # a label is drawn only where it does not overlap the one below it (short bars drop some numbers; a bar
    # lower than one glyph, as beside the texel picture of a map a few texels high, has none)
    room = HEIGHT * scale + 1
    last = height + room
    for value, label in zip(ticks, labels):
        row = row_of(value)
        image[row, strip_width : strip_width + tick] = 0.0
        top = int(np.clip(row - (HEIGHT * scale) // 2, 0, height - HEIGHT * scale))
        if height >= HEIGHT * scale and last - top >= room:
            mask = text_mask(label, scale=scale)
            left = strip_width + tick + 2
            image[top : top + mask.shape[0], left : left + mask.shape[1]][mask] = 0.0
            last = top
    if marker is not None and 0 <= marker <= max_angle:
        row = row_of(marker)
        image[max(0, row - 1) : row + 1, : strip_width + tick] = 0.0
    return image.astype(np.float32)


# ----------------------------------------------------------------------------------------------------


def view_directions(count: int) -> np.ndarray:
    """``count`` unit directions spread evenly over the sphere (a Fibonacci lattice), (count, 3)."""
    i = np.arange(count) + 0.5
    z = 1.0 - 2.0 * i / count
    phi = np.pi * (3.0 - np.sqrt(5.0)) * i
    r = np.sqrt(np.clip(1.0 - z * z, 0.0, None))
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


def _angles(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Degrees between unit vectors (robust near 0 and 180: atan2 of |cross| and dot)."""
    cross = np.cross(a, b)
    cross = np.sqrt(np.einsum("kj,kj->k", cross, cross))
    dot = np.einsum("kj,kj->k", a, b)
    return np.degrees(np.arctan2(cross, dot))


def _erode(mask: np.ndarray) -> np.ndarray:
    padded = np.pad(mask, 1)
    return mask & padded[:-2, 1:-1] & padded[2:, 1:-1] & padded[1:-1, :-2] & padded[1:-1, 2:]


def _threshold(name: str, value, *, optional: bool = False):
    if value is None and optional:
        return None
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise OptionError(f"{name} must be a non-negative number, got {value!r}") from None
    if not (np.isfinite(number) and number >= 0):
        raise OptionError(f"{name} must be a non-negative number, got {value!r}")
    return number


def check_normal_map(
    high: Mesh,
    low: Mesh,
    image,
    *,
    views=4,
    size=256,
    samples: int = 1,
    y: Literal["+", "-"] = "+",
    space: Literal["tangent", "object"] = "tangent",
    tangents=None,
    max_mean_angle: float = 5.0,
    max_p95_angle: float = 15.0,
    max_error_ratio: float = 0.5,
    max_image_difference: float | None = None,
    front: float | None = None,
    rear: float | None = None,
    light=None,
    material=None,
    progress: bool = False,
) -> CheckResult:
    """Compare the shading of ``high`` with that of ``low`` + the normal map ``image`` (tangent or object space).

    Parameters
    ----------
    high : Mesh
        The detailed mesh; its vertex normals (smooth normals when it has none) are the truth.
    low : Mesh
        The mesh the map belongs to; needs UVs.
    image : (H, W, 3 or 4) float array
        The map, ``rgb = (c + 1) / 2`` in [0, 1]: tangent-space coefficients, or with ``space="object"``
        the normal in the low mesh's axes.
    views : int or sequence of Camera
        Number of views spread evenly around the bounding sphere of ``high``, or the cameras themselves.
    size : int or (height, width)
        Size of each view's render, pixels.
    samples : int
        Samples per pixel and axis of the renders (``samples ** 2`` rays per pixel).
    y : {'+', '-'}
        Green convention the map claims (the renderer decodes with it); tangent space only.
    space : {'tangent', 'object'}
        What the map holds, as ``bake(..., space=)`` writes it: object-space texels are compared as they
        are (no tangent frames, ``y`` and ``tangents`` unused).
    tangents : (3m, 4) float, optional
        The low mesh's per-corner tangents as the target renderer computes them. Default: the low
        mesh's own ``tangents``, else MikkTSpace tangents.
    max_mean_angle, max_p95_angle : float
        Degrees; both the view and the texel statistics must stay at or below them.
    max_error_ratio : float
        The map must bring the view mean angle down to at most this fraction of the bare low mesh's
        (only applied when the bare low mesh is off by at least 1 degree on average).
    max_image_difference : float, optional
        Mean absolute colour difference allowed (not part of the verdict unless given).
    front, rear : float, optional
        Texel rays start ``front`` above the low surface and reach ``rear`` below it (mesh units).
        Default: measured, as a baker does: 1.5 times the 99th percentile of how far the high mesh lies
        outside (inside) the low one along the smooth normals, at least 0.5% of the low mesh's diagonal.
    light, material : Light, Material, optional
        Default: the renderer's light from over each camera's shoulder, ``Material()``.
    progress : bool
        Show progress bars.

    Returns
    -------
    CheckResult

    Notes
    -----
    The map is sampled bilinearly at level 0 (no mip-mapping), as the high mesh's normals are sampled
    once per ray; with ``samples > 1`` the low + map normal is the mean of the pixel's samples. A pixel's
    angle compares it with the high normal that the baker's ray from the low surface point at the pixel
    centre finds; pixels are compared where the low render is fully covered (also in the 4 neighbours,
    which drops silhouettes) and that ray hit. The image difference is taken where both renders are
    fully covered and their hits lie within ``3 (front + rear)`` of each other along the view ray.
    """
    from .bake.rays import HighSurface, RayModel
    from .raster import rasterize_uv
    from .raycast import RayCaster
    from .shading import Camera, Light, Material, _colour, _render_surface, _samples, _Surface, _texture, _vertex_normals, default_light
    from .bump import MipChain
    from ._progress import progress as _progress

    for name, mesh in (("high", high), ("low", low)):
        if not isinstance(mesh, Mesh):
            raise MeshError(f"{name} must be a tangentkit.Mesh, got {type(mesh).__name__}")
    if low.uvs is None:
        raise MeshError(f"the low mesh {low.name + ' ' if low.name else ''}has no UVs; a normal map needs them")
    map_image = _texture("image", image, (3, 4))[:, :, :3]
    height, width = image_size(size)
    samples = _samples(samples)
    if y not in ("+", "-"):
        raise OptionError(f"y must be '+' (OpenGL, glTF, Blender) or '-' (DirectX), got {y!r}")
    map_space(space)
    thresholds = {
        "max_mean_angle": _threshold("max_mean_angle", max_mean_angle),
        "max_p95_angle": _threshold("max_p95_angle", max_p95_angle),
        "max_error_ratio": _threshold("max_error_ratio", max_error_ratio),
        "max_image_difference": _threshold("max_image_difference", max_image_difference, optional=True),
    }
    if isinstance(views, (int, np.integer)) and not isinstance(views, bool):
        if views < 1:
            raise OptionError(f"views must be a positive integer or a sequence of Cameras, got {views!r}")
        used = np.zeros(high.n_vertices, dtype=bool)
        used[high.faces.reshape(-1)] = True
        points = high.positions[used]
        cameras = tuple(Camera.framing(points, direction=d) for d in view_directions(int(views)))
    else:
        try:
            cameras = tuple(views)
        except TypeError:
            raise OptionError(f"views must be a positive integer or a sequence of Cameras, got {views!r}") from None
        if not cameras or not all(isinstance(c, Camera) for c in cameras):
            raise OptionError(f"views must be a positive integer or a sequence of Cameras, got {views!r}")
    material = Material() if material is None else material
    if not isinstance(material, Material):
        raise OptionError(f"material must be a tangentkit.Material, got {type(material).__name__}")
    if light is not None and not isinstance(light, Light):
        raise OptionError(f"light must be a tangentkit.Light, got {type(light).__name__}")
    front = None if front is None else _threshold("front", front)
    rear = None if rear is None else _threshold("rear", rear)
    if front is not None and rear is not None and front + rear == 0:
        raise OptionError("front + rear must be positive (the texel rays need a length)")

    high_surface = _Surface(high, need_uvs=False, need_tangents=False, caster=RayCaster(high))
    # the texel and view rays are the baker's (its directions, its default extents, its cast)
    rays = RayModel.of(low, _vertex_normals(low), caster=high_surface.caster, front=front, rear=rear)
    front, rear = rays.front, rays.rear
    high_rays = (rays, high_surface.caster, HighSurface.of(high), [])  # the last item collects fallback counts
    low_surface = _Surface(low, tangents=tangents, need_uvs=True, need_tangents=space == "tangent", caster=RayCaster(low))
    # level 0 only: the high mesh is point-sampled per ray too, so fine detail is compared as it is,
    # not blurred on one side (with samples > 1 both sides average their sample normals alike)
    chain = MipChain((map_image,), (np.ones(map_image.shape[:2], dtype=np.float32),))
    ambient = _colour("global_ambient", 0.2)
    background = _colour("background", 0.0)

    renders = {"high": [], "mapped": [], "plain": []}
    angles = np.full((len(cameras), height, width), np.nan)
    plain_angles = []
    differences = []
    with _progress(len(cameras), "check views", enabled=progress, unit="view") as bar:
        for index, camera in enumerate(cameras):
            view_light = light if light is not None else default_light(camera)
            args = (camera, view_light, material, ambient, background, (height, width), samples)
            a = _render_surface(high_surface, *args, None, None, y, False, False)
            b = _render_surface(low_surface, *args, chain, None, y, False, False, space=space)
            c = _render_surface(low_surface, *args, None, None, y, False, False)
            # the image difference: where both renders show a surface at about the same depth
            both = _erode(a.coverage == 1) & _erode(b.coverage == 1)
            gap = np.zeros((height, width))
            gap[both] = np.abs(a.depth[both] - b.depth[both])
            both &= gap <= 3.0 * (front + rear)  # slack for rays at grazing angles
            differences.append(np.abs(a.image[both] - b.image[both]).mean(axis=1))
            # the normal angle: at the low surface point each pixel shows, against the high normal a
            # baker's ray finds for that point (so parallax between the two surfaces is not counted)
            compared = _erode(b.coverage == 1)
            centres = camera.rays(height, width, 1)[0][:, :, 0][compared]
            hits = low_surface.caster.first_hit(np.broadcast_to(camera.position, centres.shape), centres)
            truth, found = _high_normals(high_rays, hits.triangles, hits.barycentrics)
            rows = np.flatnonzero(compared)[found]
            compared[:] = False
            compared.flat[rows] = True
            angles[index][compared] = _angles(b.normals[compared], truth)
            plain_angles.append(_angles(c.normals[compared], truth))
            for key, value in (("high", a), ("mapped", b), ("plain", c)):
                renders[key].append(value.image)
            bar.update(1)
    view_values = angles[~np.isnan(angles)]
    plain_values = np.concatenate(plain_angles)
    difference_values = np.concatenate(differences)

    texel_angles, covered = _texel_angles(high_rays, low, low_surface, map_image, y, rasterize_uv, progress, _progress, space=space)
    warn_degenerate(sum(high_rays[3]), "rays or hits had a zero-length or cancelling normal", "the face's geometric normal used")
    texel_values = texel_angles[~np.isnan(texel_angles)]
    texel_coverage = float(covered.mean())
    texel_hits = float(texel_values.size / covered.sum()) if covered.any() else 0.0

    def stat(values, how):
        return float(how(values)) if values.size else float("nan")

    view_mean = stat(view_values, np.mean)
    view_p95 = stat(view_values, lambda v: np.percentile(v, 95))
    plain_mean = stat(plain_values, np.mean)
    texel_mean = stat(texel_values, np.mean)
    texel_p95 = stat(texel_values, lambda v: np.percentile(v, 95))
    image_difference = stat(difference_values, np.mean)
    ratio = view_mean / plain_mean if plain_mean > 0 else float("nan")

    def angle_reasons(label, mean, p95):
        found = []
        if mean > thresholds["max_mean_angle"]:
            found.append(f"{label} mean angle {mean:.2f} > {thresholds['max_mean_angle']:g} deg")
        if p95 > thresholds["max_p95_angle"]:
            found.append(f"{label} p95 angle {p95:.2f} > {thresholds['max_p95_angle']:g} deg")
        return found

    reasons = []
    if not view_values.size:
        reasons.append("no pixel shows both meshes in any view")
    else:
        reasons += angle_reasons("view", view_mean, view_p95)
        if plain_mean >= RATIO_FLOOR and ratio > thresholds["max_error_ratio"]:
            reasons.append(f"the map leaves {ratio:.2f} of the bare low mesh's error (> {thresholds['max_error_ratio']:g})")
    if not texel_values.size:
        reasons.append("no covered texel found the high mesh")
    else:
        reasons += angle_reasons("texel", texel_mean, texel_p95)
    limit = thresholds["max_image_difference"]
    if limit is not None and image_difference > limit:
        reasons.append(f"image difference {image_difference:.4f} > {limit:g}")

    return CheckResult(
        passed=not reasons,
        reasons=tuple(reasons),
        view_mean_angle=view_mean,
        view_p95_angle=view_p95,
        plain_mean_angle=plain_mean,
        error_ratio=ratio,
        image_difference=image_difference,
        texel_mean_angle=texel_mean,
        texel_p95_angle=texel_p95,
        texel_coverage=texel_coverage,
        texel_hits=texel_hits,
        compared_pixels=int(view_values.size),
        cameras=cameras,
        high=np.stack(renders["high"]),
        mapped=np.stack(renders["mapped"]),
        plain=np.stack(renders["plain"]),
        angles=angles,
        texel_angles=texel_angles,
        thresholds=thresholds,
    )


def _high_normals(high_rays, triangles, barycentrics):
    """The high normal a baker's ray finds for low surface points, and which rays found one.

    ``high_rays`` is (RayModel, RayCaster, HighSurface, list): the baker's ray model and cast
    (:func:`tangentkit.bake.rays.cast_samples`), with its fallbacks for degenerate normals (their
    counts are appended to the list). Points with
    ``triangles == -1`` (nothing there) find nothing.
    """
    from .bake.rays import cast_samples

    model, caster, surface, fallbacks = high_rays
    triangles = np.asarray(triangles)
    valid = np.flatnonzero(triangles >= 0)
    hits = cast_samples(model, caster, surface, triangles[valid], np.asarray(barycentrics)[valid])
    fallbacks.append(hits.fallbacks)
    found = np.zeros(triangles.shape[0], dtype=bool)
    found[valid] = hits.found
    return hits.normals[hits.found], found


def _texel_angles(high_rays, low, low_surface, map_image, y, rasterize_uv, progress, progress_bar, *, space="tangent"):
    """Per texel: angle between the decoded map and the high normal a baker's ray finds there (NaN where
    not covered or missed), and the (h, w) mask of texels whose centre a low triangle covers."""
    from .shading import _decoded

    h, w = map_image.shape[:2]
    raster = rasterize_uv(low.uvs, low.faces, h, w, samples=1)
    keep = ~raster.conservative  # the texel centre lies in the triangle: that is where the map is exact
    texels = raster.texels[keep]
    triangles = raster.triangles[keep]
    weights = raster.barycentrics[keep]
    flat_map = 2.0 * map_image.reshape(-1, 3).astype(np.float64) - 1.0
    out = np.full(h * w, np.nan)
    with progress_bar(texels.size, "check texels", enabled=progress, unit="texel") as bar:
        for start in range(0, texels.size, _CHUNK):
            part = slice(start, start + _CHUNK)
            tri, bary = triangles[part], weights[part]
            truth, hit = _high_normals(high_rays, tri, bary)
            rows = np.flatnonzero(hit)
            decoded = _decoded(low_surface, flat_map[texels[part][rows]], tri[rows], bary[rows], y, space)
            out[texels[part][rows]] = _angles(decoded, truth)
            bar.update(min(_CHUNK, texels.size - start))
    covered = np.zeros(h * w, dtype=bool)
    covered[texels] = True
    return out.reshape(h, w), covered.reshape(h, w)
