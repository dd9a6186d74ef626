"""UV-space rasterization: which triangle covers each texel (sample), and where.

Texel ``(row, col)`` of an ``(h, w)`` image has its centre at ``u = (col + 0.5) / w``,
``v = 1 - (row + 0.5) / h`` (row 0 is the top of the image, v = 1). A texel is covered by a triangle when
one of its sample points lies inside the triangle in UV space. Texels that no sample of which lies in any
triangle but that a triangle still touches (chart borders, triangles smaller than a texel) get one
*conservative* entry at the point of the nearest such triangle closest to the texel centre, so the baker
writes real data there instead of leaving a gap for bilinear filtering to read.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._errors import OptionError
from ._validate import count, float_array, index_array

__all__ = ["rasterize_uv", "UVRaster"]


@dataclass(frozen=True)
class UVRaster:
    """Coverage of a UV layout on an ``(height, width)`` texel grid, one row per covered sample.

    Attributes
    ----------
    height, width : int
    samples : int
        Stratified samples per axis and texel (``samples ** 2`` per texel); with per-texel counts, the largest.
    texels : (k,) int64
        Flat texel index ``row * width + col`` of each entry.
    triangles : (k,) int64
        Face covering the entry.
    barycentrics : (k, 3) float64
        Weights of the face's corners at the sample point (at the closest point for conservative entries).
    conservative : (k,) bool
        Entries for texels touched by a triangle but with no sample inside any triangle.
    counts : (h * w,) int32
        Entries per texel (0 where uncovered).
    overlaps : int
        Samples that lay inside more than one triangle (overlapping UVs); the first face in order wins.
    texel_samples : (h * w,) int32 or None
        Samples per axis of each texel when they were given per texel (None: ``samples`` everywhere).
    """

    height: int
    width: int
    samples: int
    texels: np.ndarray
    triangles: np.ndarray
    barycentrics: np.ndarray
    conservative: np.ndarray
    counts: np.ndarray
    overlaps: int
    texel_samples: np.ndarray | None = None

    @property
    def mask(self) -> np.ndarray:
        """(h, w) bool: texels that have at least one entry."""
        return (self.counts > 0).reshape(self.height, self.width)


def rasterize_uv(uvs, faces, height: int, width: int, *, samples: int = 1, threads: int | None = None, window=None) -> UVRaster:
    """Rasterize the UV triangles of a mesh onto a texel grid.

    Parameters
    ----------
    uvs : (n, 2) float
        Texture coordinates (v up). Coordinates outside [0, 1] are clipped away (no wrapping).
    faces : (m, 3) int
    height, width : int
        Texel grid size.
    samples : int or (height, width) int
        Stratified sample points per axis inside each texel (1 = the texel centre only), one count for
        every texel or one per texel (row 0 = top): a texel with ``s`` gets the ``s x s`` grid of points
        ``((col + (a + 0.5) / s), (row + (b + 0.5) / s))`` in texel units, so counts of 1 are texel centres.
    threads : int, optional
        Threads to rasterize bands of rows on (default: the executor's, ``os.cpu_count()``); the result
        is the same for any number.
    window : (row0, row1, col0, col1), optional
        Rasterize only the texels of rows ``row0:row1`` and columns ``col0:col1`` of the ``height x width``
        map (a tile of a bake): the result describes that window as a grid of its own (``height``,
        ``width``, flat ``texels`` and ``counts`` within it; per-texel ``samples`` of its shape), and each of
        its texels has the entries, in the same order and to the bit, that it has in the whole map's raster.

    Returns
    -------
    UVRaster

    Notes
    -----
    A sample exactly on an edge shared by two triangles belongs to exactly one of them (a half-open
    edge rule), so no sample is counted twice inside one chart. Entries are ordered by texel (raster
    order, row 0 first), which keeps rays cast from them coherent.

    Examples
    --------
    >>> raster = rasterize_uv([[0, 0], [1, 0], [0, 1]], [[0, 1, 2]], 4, 4)
    >>> int(raster.mask.sum())  # the texel centres on or under the diagonal
    10
    """
    uvs = float_array("uvs", uvs, 2)
    faces = index_array("faces", faces, 3, uvs.shape[0])
    height, width = count("height", height), count("width", width)
    row0, col0 = 0, 0
    size = (height, width)  # the map's: texel coordinates are the map's even in a window
    if window is not None:
        try:
            row0, row1, col0, col1 = (int(b) for b in window)
        except (TypeError, ValueError):
            row0 = row1 = col0 = col1 = -1
        if not (0 <= row0 < row1 <= height and 0 <= col0 < col1 <= width):
            raise OptionError(f"window must be (row0, row1, col0, col1) of texels inside the {height}x{width} map, got {window!r}")
        height, width = row1 - row0, col1 - col0
    top, left = row0, col0  # the window's first texel in the map
    per_texel = None
    if np.ndim(samples) == 0:
        samples = count("samples", samples)
    else:
        per_texel = texel_samples(samples, height, width)
        samples = int(per_texel.max())
    if height * width * samples * samples > 2**31 - 1:
        raise OptionError(f"{height}x{width} texels with {samples}x{samples} samples is too many (over 2^31)")
    from ._executor import Threads, local
    from ._raster_kernels import compact, rasterize

    # texel-space coordinates: x right, y down, texel (r, c) spans [c, c+1] x [r, r+1]
    points = np.column_stack([uvs[:, 0] * size[1], (1.0 - uvs[:, 1]) * size[0]])
    tri = np.ascontiguousarray(points[faces])  # (m, 3, 2)
    owner = np.full(height * width * samples * samples, -1, dtype=np.int32 if faces.shape[0] < 2**31 else np.int64)
    extra_owner = np.full(height * width, -1, dtype=owner.dtype)
    extra_distance = np.empty(height * width)  # written before it is read (see conservative_pass)
    per_axis = np.full(height * width, samples, dtype=np.int32) if per_texel is None else per_texel
    counts = np.empty(height * width, dtype=np.int32)
    pool = local() if threads is None else Threads(count("threads", threads))
    # bands of rows, one per thread, each rasterized and compacted on its own (at least 64 rows a band)
    edges = np.linspace(0, height, max(1, min(pool.threads, height // 64)) + 1).round().astype(int)
    bands = list(zip(edges[:-1].tolist(), edges[1:].tolist()))
    passes = list(pool.map(lambda band: rasterize(tri, height, width, samples, per_axis, owner, extra_owner, extra_distance, counts, top, left, *band), bands))
    starts = np.cumsum([0] + [entries for _, entries in passes]).tolist()
    total = starts[-1]
    texels, triangles = np.empty(total, dtype=np.int64), np.empty(total, dtype=np.int64)
    barycentrics, conservative = np.empty((total, 3), dtype=np.float64), np.empty(total, dtype=np.bool_)

    def fill(i):
        row0, row1 = bands[i]
        compact(tri, owner, samples, per_axis, width, extra_owner, counts, top, left, row0 * width, row1 * width, starts[i], texels, triangles, barycentrics, conservative)

    list(pool.map(fill, range(len(bands))))
    overlaps = sum(o for o, _ in passes)
    return UVRaster(
        height=height,
        width=width,
        samples=samples,
        texels=texels,
        triangles=triangles,
        barycentrics=barycentrics,
        conservative=conservative,
        counts=counts,
        overlaps=int(overlaps),
        texel_samples=per_texel,
    )


def texel_samples(samples, height: int, width: int) -> np.ndarray:
    """Per-texel sample counts ``(height, width)`` as a flat ``(h * w,)`` int32 array, or raise OptionError.

    Each count must be an integer >= 1 (samples per axis of that texel).
    """
    array = np.asarray(samples)
    if array.shape != (height, width):
        raise OptionError(f"per-texel samples must have shape ({height}, {width}), got {array.shape}")
    if array.dtype.kind not in "iu":
        raise OptionError(f"per-texel samples must be integers, got dtype {array.dtype}")
    bad = np.flatnonzero(array.reshape(-1) < 1)
    if bad.size:
        raise OptionError(f"per-texel samples must be >= 1, got {int(array.reshape(-1)[bad[0]])} at texel {int(bad[0])}")
    return np.ascontiguousarray(array.reshape(-1), dtype=np.int32)
