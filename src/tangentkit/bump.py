"""The classic bump-mapping tools: procedural bumps, normal maps from height maps, normal-map mip chains.

* :func:`procedural_bump` perturbs a mesh's normals by ``N + a * sin(b * p)`` (per component, ``p`` the
  object-space position) and bakes the result into a tangent-space normal map of the mesh's UVs.
* :func:`height_to_normal` turns a height map (or a photo, through its luminance) into a normal map by
  finite differences (central or Sobel).
* :func:`normal_mipmaps` builds a mip chain whose levels are box filtered and renormalized, and keeps
  the length lost by averaging (Toksvig's measure of how rough the level has become).

Images follow the library's conventions: ``(h, w, c)`` float, row 0 = top = v 1, texel centre of
column ``i`` at ``u = (i + 0.5) / w``; a normal map stores ``rgb = (c + 1) / 2`` with +Y green by default.

References
----------
Blinn, J. F. (1978). Simulation of wrinkled surfaces. SIGGRAPH '78, 286-292.
Toksvig, M. (2005). Mipmapping normal maps. Journal of Graphics Tools 10(3), 65-71.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from ._errors import MeshError, OptionError
from ._validate import count as _positive_int
from ._validate import image_size, warn_degenerate
from .mesh import Mesh

__all__ = ["procedural_bump", "bumped_normals", "height_to_normal", "normal_mipmaps", "MipChain", "toksvig_shininess"]

# Rec. 709 luminance weights: a photo becomes a height map through its brightness
_LUMINANCE = np.array([0.2126, 0.7152, 0.0722])


# ----------------------------------------------------------------------------------------------------
# validation shared by the image functions


def _image(name: str, image, *, channels: tuple[int, ...]) -> np.ndarray:
    """``image`` as float32 (h, w, c) with c in ``channels``; a 2-D array gets one channel."""
    try:
        array = np.asarray(image)
    except Exception as exc:
        raise OptionError(f"{name} must be an image array of shape (h, w, c): {exc}") from None
    given = array.shape
    if array.ndim == 2 and 1 in channels:
        array = array[:, :, None]
    if array.dtype.kind not in "fiu" or array.ndim != 3 or array.shape[2] not in channels or 0 in array.shape:
        wanted = " or ".join(str(c) for c in channels)
        raise OptionError(f"{name} must be a numeric image of shape (h, w, {wanted}), got {array.dtype} {given}")
    array = array.astype(np.float32, copy=False)
    if not np.isfinite(array).all():
        raise OptionError(f"{name} contains NaN or Inf")
    return array



def _finite_float(name: str, value) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise OptionError(f"{name} must be a number, got {value!r}") from None
    if not np.isfinite(number):
        raise OptionError(f"{name} must be finite, got {value!r}")
    return number


def _sign_y(y) -> float:
    if y not in ("+", "-"):
        raise OptionError(f"y must be '+' (OpenGL, glTF, Blender) or '-' (DirectX), got {y!r}")
    return 1.0 if y == "+" else -1.0


# ----------------------------------------------------------------------------------------------------
# mip chains


def _downsample_axis(image: np.ndarray, axis: int) -> np.ndarray:
    """Box filter ``image`` to half its size (floor, at least 1) along ``axis``, exact area weights.

    Each output sample averages the input interval it covers; for even sizes that is two inputs with
    weight 1/2, for odd sizes the interval straddles three or four inputs with fractional weights.
    """
    size = image.shape[axis]
    if size == 1:
        return image
    new = size // 2
    if size % 2 == 0:  # the common case: pairs, equal weights
        moved = np.moveaxis(image, axis, 0)
        pairs = moved.reshape((new, 2) + moved.shape[1:])
        return np.moveaxis((pairs[:, 0].astype(np.float64) + pairs[:, 1]) / 2.0, 0, axis)
    ratio = size / new
    start = np.arange(new) * ratio
    end = start + ratio
    moved = np.moveaxis(image, axis, 0)
    out = np.zeros((new,) + moved.shape[1:], dtype=np.float64)
    first = np.floor(start).astype(np.int64)
    for tap in range(4):
        index = first + tap
        overlap = np.clip(np.minimum(index + 1, end) - np.maximum(index, start), 0.0, None) / ratio
        valid = (index < size) & (overlap > 0)
        if not valid.any():
            break
        shape = (-1,) + (1,) * (moved.ndim - 1)
        out[valid] += overlap[valid].reshape(shape) * moved[index[valid]]
    return np.moveaxis(out, 0, axis)


def _box_half(image: np.ndarray) -> np.ndarray:
    """One mip step: half size in both directions (each at least 1), area-weighted box filter."""
    return _downsample_axis(_downsample_axis(image, 0), 1)


def _mip_count(height: int, width: int) -> int:
    return int(np.floor(np.log2(max(height, width)))) + 1


def color_mipmaps(image: np.ndarray) -> list[np.ndarray]:
    """Box-filtered mip chain of a colour texture (level 0 = the image itself), float32."""
    levels = [np.asarray(image, dtype=np.float32)]
    for _ in range(_mip_count(*levels[0].shape[:2]) - 1):
        levels.append(_box_half(levels[-1]).astype(np.float32))
    return levels


@dataclass(frozen=True, eq=False)
class MipChain:
    """A normal map's mip chain.

    Attributes
    ----------
    levels : tuple of (h_l, w_l, 3) float32
        Level 0 is the map as given; level ``l`` has size ``max(1, h // 2**l)`` by ``max(1, w // 2**l)``.
        Every level after 0 stores renormalized directions, encoded ``rgb = (c + 1) / 2``.
    lengths : tuple of (h_l, w_l) float32
        Length of the average of the unit level-0 vectors each texel covers (1 = all agree, smaller =
        the footprint held diverging normals). Level 0 is all ones.
    """

    levels: tuple
    lengths: tuple

    def __len__(self) -> int:
        return len(self.levels)

    def gloss(self, shininess: float) -> tuple:
        """Toksvig gloss maps, one per level: the factor ``f`` in (0, 1] that scales the exponent.

        ``f = |Na| / (|Na| + s (1 - |Na|))`` for a Blinn-Phong exponent ``s``: 1 where the level's
        normals agree, smaller where the texel averaged diverging normals (a rougher surface).
        """
        shininess = _finite_float("shininess", shininess)
        if shininess < 0:
            raise OptionError(f"shininess must be a non-negative number, got {shininess!r}")
        factors = []
        for lengths in self.lengths:
            exponent, _ = toksvig_shininess(lengths, shininess)
            factors.append((exponent / shininess if shininess > 0 else np.ones_like(exponent)).astype(np.float32))
        return tuple(factors)


def normal_mipmaps(image, *, levels: int | None = None) -> MipChain:
    """Mip chain of a tangent-space normal map: box filtered, renormalized, with Toksvig lengths.

    Parameters
    ----------
    image : (h, w, 3 or 4) float array
        The normal map, ``rgb = (c + 1) / 2`` (a fourth channel is ignored).
    levels : int, optional
        How many levels to build (default: down to 1x1).

    Returns
    -------
    MipChain

    Notes
    -----
    Each level averages the *unnormalized* averages of the level above, so its length is exactly the
    length of the mean of the unit level-0 vectors it covers, which is what Toksvig's factor needs; the
    stored direction is that mean, renormalized. The green convention does not matter here (averaging
    commutes with flipping a component).

    Examples
    --------
    >>> import numpy as np, tangentkit as tk
    >>> flat = np.tile(np.float32([0.5, 0.5, 1.0]), (8, 8, 1))
    >>> chain = tk.normal_mipmaps(flat)
    >>> len(chain), chain.levels[-1].shape, float(chain.lengths[-1][0, 0])
    (4, (1, 1, 3), 1.0)
    """
    image = _image("normal map", image, channels=(3, 4))[:, :, :3]
    count = _mip_count(*image.shape[:2])
    if levels is not None:
        count = min(_positive_int("levels", levels), count)
    vectors = 2.0 * image.astype(np.float64) - 1.0
    length = np.linalg.norm(vectors, axis=2, keepdims=True)
    vectors = np.divide(vectors, length, out=np.zeros_like(vectors), where=length > 0)
    vectors[length[:, :, 0] == 0] = (0.0, 0.0, 1.0)
    out_levels = [image]
    out_lengths = [np.ones(image.shape[:2], dtype=np.float32)]
    for _ in range(count - 1):
        vectors = _box_half(vectors)
        length = np.linalg.norm(vectors, axis=2, keepdims=True)
        unit = np.divide(vectors, length, out=np.tile([0.0, 0.0, 1.0], vectors.shape[:2] + (1,)), where=length > 0)
        out_levels.append(((unit + 1.0) / 2.0).astype(np.float32))
        out_lengths.append(length[:, :, 0].astype(np.float32))
    return MipChain(tuple(out_levels), tuple(out_lengths))


def toksvig_shininess(lengths, shininess: float) -> tuple[np.ndarray, np.ndarray]:
    """Toksvig's effective Blinn-Phong exponent and specular scale from averaged-normal lengths.

    Parameters
    ----------
    lengths : array of float in (0, 1]
        Length of the averaged unit normals (:attr:`MipChain.lengths`, sampled).
    shininess : float
        The material's exponent ``s``.

    Returns
    -------
    exponent, scale : arrays like ``lengths``
        ``f = |Na| / (|Na| + s (1 - |Na|))``, exponent ``f s`` and the energy-keeping specular scale
        ``(1 + f s) / (1 + s)``.
    """
    lengths = np.clip(np.asarray(lengths, dtype=np.float64), 1e-6, 1.0)
    factor = lengths / (lengths + shininess * (1.0 - lengths))
    exponent = factor * shininess
    return exponent, (1.0 + exponent) / (1.0 + shininess)


# ----------------------------------------------------------------------------------------------------
# height maps


def height_to_normal(
    height,
    *,
    strength: float = 1.0,
    boundary: Literal["wrap", "clamp"] = "wrap",
    method: Literal["sobel", "central"] = "sobel",
    y: Literal["+", "-"] = "+",
) -> np.ndarray:
    """A tangent-space normal map from a height map (or a photo) by finite differences.

    Parameters
    ----------
    height : (h, w) or (h, w, c) float array
        Heights, usually in [0, 1]. A colour image (3 or 4 channels) is turned into heights by its
        Rec. 709 luminance; two channels (grey + alpha) use the first.
    strength : float
        Height units per texel: a height step of 1.0 between two neighbouring texels is a slope of
        ``strength`` (the surface is ``z = strength * height`` with x and y measured in texels).
        Negative values invert the relief.
    boundary : {'wrap', 'clamp'}
        Neighbours beyond the border: the opposite border (tiling textures) or the border texel repeated.
    method : {'sobel', 'central'}
        ``central``: ``(h[i+1] - h[i-1]) / 2``; ``sobel``: the same difference smoothed across by
        ``[1, 2, 1] / 4`` (less noise on photos).
    y : {'+', '-'}
        Green convention of the result: '+' (OpenGL, glTF, Blender) or '-' (DirectX).

    Returns
    -------
    (h, w, 3) float32
        ``rgb = (n + 1) / 2`` with ``n = normalize(-dz/du, -dz/dv, 1)`` in texel units; u runs along
        columns (right), v up the image (row 0 is the top, so v decreases with the row index).

    Examples
    --------
    >>> import numpy as np, tangentkit as tk
    >>> ramp = np.tile(np.arange(4.0), (4, 1))       # rises by 1 per column
    >>> n = 2.0 * tk.height_to_normal(ramp, boundary="clamp", method="central")[1, 1].astype(float) - 1
    >>> [round(float(x), 4) for x in n]               # slope 1: normal (-1, 0, 1) / sqrt(2)
    [-0.7071, 0.0, 0.7071]
    """
    image = _image("height", height, channels=(1, 2, 3, 4)).astype(np.float64)
    if image.shape[2] >= 3:
        field = image[:, :, :3] @ _LUMINANCE
    else:
        field = image[:, :, 0]
    strength = _finite_float("strength", strength)
    if boundary not in ("wrap", "clamp"):
        raise OptionError(f"boundary must be 'wrap' or 'clamp', got {boundary!r}")
    if method not in ("sobel", "central"):
        raise OptionError(f"method must be 'sobel' or 'central', got {method!r}")
    sign = _sign_y(y)
    padded = np.pad(field, 1, mode="wrap" if boundary == "wrap" else "edge")
    # differences along columns (u) and rows (down the image), at every texel
    d_col = (padded[:, 2:] - padded[:, :-2]) / 2.0  # (h + 2, w)
    d_row = (padded[2:, :] - padded[:-2, :]) / 2.0  # (h, w + 2)
    if method == "sobel":
        d_col = (d_col[:-2] + 2.0 * d_col[1:-1] + d_col[2:]) / 4.0
        d_row = (d_row[:, :-2] + 2.0 * d_row[:, 1:-1] + d_row[:, 2:]) / 4.0
    else:
        d_col = d_col[1:-1]
        d_row = d_row[:, 1:-1]
    # n ~ (-s d_col, s d_row, 1) (v points up, rows down), scaled by 1 / max(|s| max(|d_col|, |d_row|), 1)
    # before it is normalized, so that no strength up to the float range overflows
    steepest = np.maximum(np.abs(d_col), np.abs(d_row))
    with np.errstate(over="ignore"):
        reach = abs(strength) * steepest
    steep = reach > 1.0
    sign_s = 1.0 if strength >= 0 else -1.0
    across = np.where(steep, 1.0 / np.where(steep, steepest, 1.0), abs(strength))
    normals = np.stack([-sign_s * d_col * across, sign_s * d_row * across, np.where(steep, 1.0 / np.where(steep, reach, 1.0), 1.0)], axis=2)
    normals /= np.linalg.norm(normals, axis=2, keepdims=True)
    normals[:, :, 1] *= sign
    return ((normals + 1.0) / 2.0).astype(np.float32)


# ----------------------------------------------------------------------------------------------------
# procedural bumps


def procedural_bump(
    mesh: Mesh,
    *,
    size=512,
    depth: float = 0.2,
    width: float = 10.0,
    tangents=None,
    y: Literal["+", "-"] = "+",
    samples: int = 2,
    padding: int = 4,
    progress: bool = False,
) -> np.ndarray:
    """Bake the procedural bump ``N + depth * sin(width * p)`` into a tangent-space normal map.

    Parameters
    ----------
    mesh : Mesh
        Needs UVs; its normals (or the smooth vertex normals when it has none) are the unbumped N.
    size : int or (height, width)
        Map size in texels.
    depth : float
        Amplitude ``a`` of the perturbation added to the unit normal (0.2 tilts normals by up to ~11 deg
        per component).
    width : float
        Angular frequency ``b`` in radians per mesh unit: each component of the perturbation repeats
        every ``2 pi / b`` along its axis.
    tangents : (3m, 4) float, optional
        Per-corner tangents of the renderer that will decode the map. Default: the mesh's own
        ``tangents``, else MikkTSpace tangents.
    y : {'+', '-'}
        Green convention of the map.
    samples : int
        Samples per texel and axis (``samples ** 2`` per texel), averaged.
    padding : int
        Texels to grow each chart by, with the baker's :func:`tangentkit.dilate` (so bilinear and mip
        filtering at borders read real data);
        texels farther out stay flat ``(0.5, 0.5, 1)``.
    progress : bool
        Show a progress bar.

    Returns
    -------
    (h, w, 3) float32
        ``rgb = (c + 1) / 2``, encoded with :func:`tangentkit.encode_normals` in the interpolated frame of
        each sample, so a MikkTSpace renderer decodes exactly the perturbed normal there.

    Notes
    -----
    The perturbed normal at an object-space point ``p`` with unit normal ``N`` is
    ``normalize(N + a * (sin(b p_x), sin(b p_y), sin(b p_z)))`` (Blinn's perturbation, with a procedural
    displacement derivative). Samples with a singular frame (zero tangent) are encoded in an orthonormal
    frame around N and counted in one DegenerateGeometryWarning.

    Examples
    --------
    >>> import numpy as np, tangentkit as tk
    >>> quad = tk.Mesh([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], [[0, 1, 2], [0, 2, 3]],
    ...                normals=[[0, 0, 1]] * 4, uvs=[[0, 0], [1, 0], [1, 1], [0, 1]])
    >>> image = tk.procedural_bump(quad, size=8, depth=0.0, tangents=np.tile([1.0, 0, 0, 1], (6, 1)))
    >>> np.allclose(image, [0.5, 0.5, 1.0])
    True
    """
    from .bake.procedural import surface_normal_map
    from .shading import _corner_tangents

    if not isinstance(mesh, Mesh):
        raise MeshError(f"procedural_bump needs a tangentkit.Mesh, got {type(mesh).__name__}")
    if mesh.uvs is None:
        raise MeshError(f"mesh {mesh.name + ' ' if mesh.name else ''}has no UVs; a normal map needs them")
    height, width_texels = image_size(size)
    depth = _finite_float("depth", depth)
    frequency = _finite_float("width", width)
    samples = _positive_int("samples", samples)
    if isinstance(padding, bool) or not isinstance(padding, (int, np.integer)) or padding < 0:
        raise OptionError(f"padding must be a non-negative integer, got {padding!r}")
    _sign_y(y)
    corner_tangents = np.ascontiguousarray(_corner_tangents(mesh, tangents), dtype=np.float64)

    shrink = max(abs(depth), 1.0)  # N + a sin(b p) divided by max(a, 1): no depth up to the float range overflows

    def bumped(points, normals):
        return normals / shrink + (depth / shrink) * np.sin(frequency * points)

    # the baker's driver: its layout, supersampling, chart-border extension and padding
    image, mask, singular = surface_normal_map(
        mesh, bumped, size=(height, width_texels), samples=samples, padding=int(padding), tangents=corner_tangents, y=y, progress=progress
    )
    if not mask.any() and mesh.n_faces:
        import warnings

        from .bake.api import EmptyMapWarning, outside_charts

        where = outside_charts(mesh, mask.shape, "the mesh")
        warnings.warn(EmptyMapWarning(f"{where}: the map is flat (0.5, 0.5, 1) only", where), stacklevel=2)
    warn_degenerate(singular, "samples had a singular tangent frame", "encoded in an orthonormal frame around the normal")
    return image


def bumped_normals(points, normals, *, depth: float, width: float) -> np.ndarray:
    """The procedural bump's perturbed unit normals ``normalize(N + depth * sin(width * p))`` at points."""
    normals = np.asarray(normals, dtype=np.float64)
    normals = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    shrink = max(abs(float(depth)), 1.0)  # as in the bake: no overflow for any finite depth
    target = normals / shrink + (float(depth) / shrink) * np.sin(float(width) * np.asarray(points, dtype=np.float64))
    return target / np.linalg.norm(target, axis=1, keepdims=True)
