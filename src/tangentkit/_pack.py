"""tangentkit's chart packer: charts turned to their smallest box, placed on a skyline, texel-exact padding.

Used by ``unwrap``'s ``balanced`` and ``fast`` presets on tangentkit's own charts (xatlas still packs
``quality`` and ``keep_uvs``). Every chart is turned so that its convex hull's minimum-area box lies on
the axes; at a given density, every texel column of the chart gets the range of rows its triangles touch
(and every row the range of columns), grown by the padding in the 8 directions; charts, tallest first,
go on a skyline as wide as the atlas (plus the padding on each side, which may hang over the border), each
where its top ends lowest, in whichever of the four quarter turns is best. A grown column is a solid
range, so two charts' grown texels never meet: the padding holds texel by texel, on the atlas's own
texels. The density search packs again at other densities (each pack costs about a millisecond on a few
dozen charts) and keeps the densest that fits exactly ``resolution`` x ``resolution``. A gap-filling
placement (``gaps``) describes every chart per column by the runs of rows its triangles touch (its holes
and notches are gaps) and the atlas by the runs of rows already taken, so a chart may go into another's
hole or under its overhang; it costs ~10x a skyline pack. Kernels are in ``_pack_kernels``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import _pack_kernels as kernels


@dataclass(frozen=True)
class Packed:
    """Charts placed in the atlas.

    Attributes
    ----------
    texels : (n, 2) float64
        Every chart vertex in atlas texels: x from the left, y from the bottom (v up), in [0, resolution].
    density : float
        Texels per unit of the input UVs.
    fits : bool
        Whether the charts fit at ``density``.
    largest : float
        The longest side of the largest chart's box at ``density`` (its shorter one when charts may turn), texels.
    pages : int
        How many atlases the skyline's height would fill (1 when the charts fit).
    """

    texels: np.ndarray
    density: float
    fits: bool
    largest: float
    pages: int


class _Charts:
    """The charts of a layout, turned to their smallest boxes, ready to be packed at any density."""

    def __init__(self, uvs, faces, face_charts, count, rotate, outline=None):
        self.faces = np.ascontiguousarray(faces, dtype=np.int64)
        self.face_charts = np.ascontiguousarray(face_charts, dtype=np.int64)
        self.count = int(count)
        self.rotate = bool(rotate)
        uvs = np.ascontiguousarray(uvs, dtype=np.float64)
        signed = kernels.signed_areas(uvs, self.faces)
        self.area = float(np.abs(signed).sum())
        self.chart_area = np.bincount(self.face_charts, np.abs(signed), minlength=self.count)
        # a chart's extent in any texel column, and its convex hull, are reached on its outline: the edges
        # with no face of the chart across (``outline``, else the edges of one face only), and every edge of
        # a face that is flat or turned over in UV (where neighbours need not cover both sides)
        if outline is None:
            edges = np.stack([self.faces, np.roll(self.faces, -1, axis=1)], axis=2).reshape(-1, 2)
            keys = np.sort(edges, axis=1)
            _, inverse, counts = np.unique(keys[:, 0] * len(uvs) + keys[:, 1], return_inverse=True, return_counts=True)
            outline = (counts[inverse.reshape(-1)] != 2).reshape(-1, 3)
        # the outline's vertices, per chart by (u, v): the hull's and the box's candidates
        self.edges, self.edge_charts, self.vertex_chart, order, bounds = kernels.outline_rim(
            uvs, self.faces, self.face_charts, self.count, np.ascontiguousarray(outline, dtype=np.bool_), signed,
            1e-12 * max(self.area, 1e-300))
        angles = kernels.box_angles(uvs, order, bounds) if rotate else np.zeros(self.count)
        self.uvs, self.low, self.high = kernels.turn_charts(uvs, self.vertex_chart, np.cos(angles), np.sin(angles), order, bounds, self.rotate)
        self._profiled = None  # (density, factor, gaps) of the last pack and its profiles

    def pack(self, density, resolution, padding, order=0, factor=1, gaps=False, whole=True):
        """(skyline height over the room, placement) at ``density`` texels per unit, on cells of ``factor`` texels.

        The charts fit when the ratio is at most 1. On cells, a chart takes every cell that holds a texel it
        touches and is padded by ``ceil(padding / factor)`` cells, so the padding still holds texel by texel;
        the atlas's last ``resolution % factor`` texels stay empty. ``gaps``: place the charts by their runs
        of touched rows per column on the atlas's taken runs (kernels.gap_skyline) instead of the skyline.
        ``whole``: place every chart even when they no longer fit (the ratio then says by how much); without
        it a pack stops at the first chart that does not fit and its ratio is only known to be above 1.
        """
        cells = resolution // factor
        cell_padding = -(-padding // factor)
        key = (float(density), int(factor), bool(gaps))
        if self._profiled is None or self._profiled[0] != key:
            # the charts' profiles depend on the density and cells only, not on the order: the orders
            # tried at one density share them (a gap-filling profile rasterizes every triangle, ~10 ms
            # per 100k faces, four times over when the first gap-filling step fails in every order)
            self._profiled = (key, self._profile(density / factor, gaps))
        texels, origin, widths, heights, col_start, row_start, profile = self._profiled[1]
        longer, shorter = np.maximum(widths, heights), np.minimum(widths, heights)
        if order == 0:  # the longer side first (any chart may be turned), then the shorter
            sequence = np.lexsort((-shorter, -longer))
        elif order == 1:  # the larger box first
            sequence = np.argsort(-(widths * heights), kind="stable")
        elif order == 2:  # the shorter side first, then the longer
            sequence = np.lexsort((-longer, -shorter))
        else:  # the larger chart (its own area) first
            sequence = np.argsort(-self.chart_area, kind="stable")
        placed = np.zeros((self.count, 3), dtype=np.int64)
        span = cells + 2 * cell_padding
        place = kernels.gap_skyline if gaps else kernels.skyline
        height = place(sequence.astype(np.int64), widths, heights, col_start, row_start, *profile, int(cell_padding), int(span),
                       4 if self.rotate else 1, (1 << 62) if whole else int(span), placed)
        return height / span, (texels, origin, widths, heights, placed, factor)

    def _profile(self, value, gaps):
        """Texel coordinates, boxes and column/row profiles of every chart at ``value`` cells per unit."""
        texels, origin, widths, heights, col_start, row_start = kernels.chart_boxes(self.uvs, self.low, self.high, float(value))
        if gaps:
            profile = kernels.interval_profiles(texels, self.faces, self.face_charts, origin, widths, heights, col_start, row_start)
        else:
            profile = kernels.range_profiles(texels, self.edges, self.edge_charts, origin, col_start, row_start)
        return texels, origin, widths, heights, col_start, row_start, profile

    def place(self, placement):
        """Atlas texel coordinates of every vertex for a pack's placement."""
        texels, origin, widths, heights, placed, factor = placement
        return kernels.place_charts(texels, self.vertex_chart, origin, widths, heights, placed, float(factor))


def pack(uvs, faces, face_charts, count, resolution, padding, *, rotate=True, density=None, fill=0.6, search=8,
         factor=1, refine=(), orders=(0, 2), polish=(), outline=None, gaps=(), gap_orders=()) -> Packed:
    """Pack charts (UVs in any units, each chart on its own) into one ``resolution`` x ``resolution`` atlas.

    ``density``: texels per UV unit to pack at, on texels (``fits`` says whether they fit). Without it, the
    densest found on cells of ``factor`` texels by up to ``search`` packs after the first fit (the first at
    ``fill`` of the whole atlas, then scaled by the skyline's height and bisected), then by ``gaps`` and
    ``refine``. At each density the charts are placed in each of ``orders`` (see _Charts.pack) until one
    fits: a fit is not monotone in the density, so more orders find denser fits. The orders at one density
    share one profile of the charts (computed once, the costly part of a gap-filling pack). ``polish``: after the
    search, factors of the found density tried once more (in each of ``orders``), since a denser fit can
    follow a failed one. ``gaps``: factors of the found density, rising, each packed by the gap-filling
    placement (_Charts.pack's ``gaps``) in each of ``gap_orders`` (default: ``orders``) until one fits in
    none; when given, a user density is packed that way too. ``refine``: passes of (factor, steps), each packing on cells of that
    many texels at the densest found so far times each step (by the gap-filling placement, in its order,
    if that found it), keeping the densest that fits.
    ``outline`` (m, 3) bool: the edges on a chart's outline, when the caller knows them (see ChartLayout).
    """
    charts = _Charts(uvs, faces, face_charts, count, rotate, outline)
    filling = bool(gaps)

    fitted = {}  # per kind of pack (cells, gap-filling), the order that fit last: tried first next time

    def attempt(value, on, sequence=orders, gap=False, whole=False):
        # only the shrinking packs (and a user density's) need a failed pack's ratio: the others stop early.
        # Whether a density fits does not depend on the order the orders are tried in, only which fitting
        # placement is kept: the one that fit last is tried first (it usually fits again)
        lowest = None
        last = fitted.get((on, gap))
        if last in sequence:
            sequence = (last,) + tuple(order for order in sequence if order != last)
        for order in sequence:
            ratio, placement = charts.pack(value, resolution, padding, order, on, gap, whole)
            if lowest is None or ratio < lowest[0]:
                lowest = (ratio, placement, order)
            if ratio <= 1.0:
                fitted[(on, gap)] = order
                break
        return lowest

    def largest(value):
        # the longest chart side at this density, in texels (its best side when charts may turn)
        size = np.floor(charts.high * value + kernels._EPS) - np.floor(charts.low * value - kernels._EPS) + 1
        return float((size.min(axis=1) if rotate else size.max(axis=1)).max()) if len(size) else 0.0

    if density is not None:
        if largest(float(density)) > resolution:  # a chart larger than the atlas never fits: no profiles to make
            return Packed(np.zeros_like(charts.uvs), float(density), False, largest(float(density)), 0)
        ratio, placement, _ = attempt(float(density), 1, gap=filling, whole=True)
        fits = ratio <= 1.0
        pages = int(math.ceil(ratio)) if ratio < (1 << 30) else 0
        return Packed(charts.place(placement) if fits else np.zeros_like(charts.uvs), float(density), fits,
                      largest(float(density)), pages)
    value = math.sqrt(fill * resolution * resolution / charts.area) if charts.area > 0 else 1.0
    best = None
    too_large = None
    for _ in range(80):  # shrink until one fits
        ratio, placement, _ = attempt(value, factor, whole=True)
        if ratio <= 1.0:
            best = (value, placement, ratio)
            break
        too_large = value
        value *= max(min(math.sqrt(1.0 / ratio), 0.97), 0.5) if ratio < (1 << 30) else 0.7
    if best is None:
        return Packed(np.zeros_like(charts.uvs), value, False, largest(value), 0)
    for _ in range(search):
        if too_large is None:
            value = best[0] * max(min(math.sqrt(1.0 / max(best[2], 1e-9)), 1.5), 1.01)
        else:
            if too_large / best[0] < 1.002:
                break
            value = 0.5 * (best[0] + too_large)
        ratio, placement, _ = attempt(value, factor)
        if ratio <= 1.0:
            best = (value, placement, ratio)
        else:
            too_large = value if too_large is None else min(too_large, value)
    for step in polish:
        value = best[0] * step
        if too_large is not None and value >= too_large * 1.04:
            break
        ratio, placement, _ = attempt(value, factor)
        if ratio <= 1.0:
            best = (value, placement, ratio)
    found, final = best[0], best[1]
    chosen = found
    filled = None  # the order of the densest gap-filling fit
    for step in gaps:
        ratio, placement, order = attempt(found * step, factor, gap_orders or orders, True)
        if ratio > 1.0:
            break
        if found * step > chosen:
            chosen, final, filled = found * step, placement, order
    # the refinement packs on finer cells the way that found the densest fit so far (a gap-filling pack
    # on texels costs ~100x a skyline pack on 4-texel cells: only in that fit's order)
    start = chosen
    sequence = orders if filled is None else (filled,)
    for on, steps in refine:
        if on >= factor:
            continue
        for step in steps:
            if start * step <= chosen:
                continue  # a denser pack already fits
            ratio, placement, _ = attempt(start * step, on, sequence, filled is not None)
            if ratio <= 1.0:
                chosen, final = start * step, placement
    return Packed(charts.place(final), chosen, True, largest(chosen), 1)
