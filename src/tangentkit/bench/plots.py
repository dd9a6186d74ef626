"""Scatter plots on log axes drawn with numpy and the project's bitmap font (:mod:`tangentkit._glyphs`).

Only what the bench's two figures need: panels with a title, log-scaled axes with decade ticks,
series of points (optionally joined by a line), a fitted line, and a legend. The image is an
``(h, w, 3)`` float32 array, written through OpenImageIO like every other image of tangentkit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .._glyphs import HEIGHT, draw_text, text_mask

PALETTE = [(0.12, 0.47, 0.71), (0.84, 0.15, 0.16), (0.17, 0.63, 0.17), (1.0, 0.5, 0.05), (0.58, 0.4, 0.74), (0.55, 0.34, 0.29), (0.0, 0.0, 0.0)]


@dataclass
class Series:
    label: str
    x: np.ndarray
    y: np.ndarray
    colour: tuple = (0.0, 0.0, 0.0)
    line: bool = False  # join the points in the order given
    marker: bool = True


@dataclass
class Panel:
    title: str
    xlabel: str
    ylabel: str
    series: list = field(default_factory=list)


def _log_range(values: np.ndarray) -> tuple[float, float]:
    values = values[np.isfinite(values) & (values > 0)]
    if values.size == 0:
        return 0.0, 1.0
    low, high = math.log10(values.min()), math.log10(values.max())
    if high - low < 1e-9:
        low, high = low - 0.5, high + 0.5
    pad = 0.06 * (high - low)
    return low - pad, high + pad


def _ticks(low: float, high: float) -> list[float]:
    """Tick values between 10**low and 10**high: the decades, and 2 and 5 times them when fewer than three decades show."""
    decades = range(math.floor(low), math.ceil(high) + 1)
    steps = (1.0,) if math.ceil(high) - math.floor(low) > 3 else (1.0, 2.0, 5.0)
    return [m * 10.0**e for e in decades for m in steps if low <= math.log10(m * 10.0**e) <= high]


def _tick_text(value: float) -> str:
    if 1e-3 <= value < 1e5:
        return f"{value:g}"
    return f"{value:.0e}".replace("e-0", "e-").replace("e+0", "e").replace("e+", "e")


def _segment(image, r0, c0, r1, c1, colour, thickness=2):
    n = int(max(abs(r1 - r0), abs(c1 - c0))) + 1
    rows = np.linspace(r0, r1, n).round().astype(int)
    cols = np.linspace(c0, c1, n).round().astype(int)
    h, w = image.shape[:2]
    for dr in range(thickness):
        for dc in range(thickness):
            r, c = rows + dr, cols + dc
            keep = (r >= 0) & (r < h) & (c >= 0) & (c < w)
            image[r[keep], c[keep]] = colour


def _marker(image, r, c, colour, size=3):
    h, w = image.shape[:2]
    image[max(r - size, 0) : min(r + size + 1, h), max(c - size, 0) : min(c + size + 1, w)] = colour


def draw_panel(panel: Panel, width: int = 560, height: int = 420, scale: int = 2) -> np.ndarray:
    """One panel as an (height, width, 3) float32 image: both axes log10."""
    image = np.ones((height, width, 3), dtype=np.float32)
    glyph = HEIGHT * scale
    left, right, top, bottom = 16 * 3 * scale + 8, 12, glyph + 14, 2 * glyph + 22
    xs = np.concatenate([np.asarray(s.x, float) for s in panel.series]) if panel.series else np.array([1.0])
    ys = np.concatenate([np.asarray(s.y, float) for s in panel.series]) if panel.series else np.array([1.0])
    x0, x1 = _log_range(xs)
    y0, y1 = _log_range(ys)

    def to_pixel(x, y):
        column = left + (math.log10(x) - x0) / (x1 - x0) * (width - left - right)
        row = height - bottom - (math.log10(y) - y0) / (y1 - y0) * (height - top - bottom)
        return int(round(row)), int(round(column))

    grey, ink = (0.85, 0.85, 0.85), (0.0, 0.0, 0.0)
    for value in _ticks(x0, x1):  # vertical grid lines and x tick labels
        _, c = to_pixel(value, 10.0**y0)
        image[top : height - bottom, c] = grey
        label = _tick_text(value)
        draw_text(image, label, height - bottom + 4, c - text_mask(label, scale=scale).shape[1] // 2, colour=ink, scale=scale)
    for value in _ticks(y0, y1):
        r, _ = to_pixel(10.0**x0, value)
        image[r, left : width - right] = grey
        label = _tick_text(value)
        draw_text(image, label, r - glyph // 2, left - 4 - text_mask(label, scale=scale).shape[1], colour=ink, scale=scale)
    image[top : height - bottom + 1, left] = ink
    image[height - bottom, left : width - right] = ink
    draw_text(image, panel.title, 4, left, colour=ink, scale=scale)
    draw_text(image, panel.xlabel, height - glyph - 4, left, colour=ink, scale=scale)
    draw_text(image, panel.ylabel, top + 2, left + 6, colour=(0.3, 0.3, 0.3), scale=scale)
    legend_row = top + glyph + 8
    for s in panel.series:
        x, y = np.asarray(s.x, float), np.asarray(s.y, float)
        keep = np.isfinite(x) & np.isfinite(y) & (x > 0) & (y > 0)
        pixels = [to_pixel(a, b) for a, b in zip(x[keep], y[keep])]
        if s.line:
            for (r0, c0), (r1, c1) in zip(pixels[:-1], pixels[1:]):
                _segment(image, r0, c0, r1, c1, s.colour)
        if s.marker:
            for r, c in pixels:
                _marker(image, r, c, s.colour)
        if s.label:
            mask = text_mask(s.label, scale=scale)
            c = width - right - mask.shape[1] - 4
            draw_text(image, s.label, legend_row, c, colour=s.colour, scale=scale)
            _marker(image, legend_row + glyph // 2, c - 10, s.colour)
            legend_row += glyph + 4
    return image


def figure(panels: list, columns: int = 2, width: int = 560, height: int = 420) -> np.ndarray:
    """Panels in a grid, ``columns`` wide."""
    rows = max(1, math.ceil(len(panels) / columns))
    image = np.ones((rows * height, columns * width, 3), dtype=np.float32)
    for i, panel in enumerate(panels):
        r, c = divmod(i, columns)
        image[r * height : (r + 1) * height, c * width : (c + 1) * width] = draw_panel(panel, width, height)
    return image


def pareto(seconds, errors) -> np.ndarray:
    """Indices of the Pareto front (no other point is both faster and more accurate), fastest first."""
    seconds, errors = np.asarray(seconds, float), np.asarray(errors, float)
    order = np.lexsort((errors, seconds))
    front, best = [], math.inf
    for i in order:
        if np.isfinite(errors[i]) and errors[i] < best:
            front.append(i)
            best = errors[i]
    return np.array(front, dtype=np.int64)


def fit_slope(work, seconds) -> tuple[float, float]:
    """Least-squares slope and intercept of log10(seconds) against log10(work)."""
    work, seconds = np.asarray(work, float), np.asarray(seconds, float)
    keep = (work > 0) & (seconds > 0)
    if keep.sum() < 2:
        return math.nan, math.nan
    slope, intercept = np.polyfit(np.log10(work[keep]), np.log10(seconds[keep]), 1)
    return float(slope), float(intercept)


def fit_cost(work, seconds) -> tuple[float, float, float]:
    """The cost model ``seconds = fixed + b * work ** slope``: (slope, fixed, raw log-log slope).

    ``fixed`` is the intercept of the straight-line fit ``seconds = fixed + b * work`` (each point weighted by
    1 / seconds, so the small runs count as much as the large ones), kept in ``[0, 0.9 min(seconds)]``;
    ``slope`` is the log-log slope of ``seconds - fixed`` against ``work``: 1 when the cost above the fixed
    part grows linearly with the work.
    """
    work, seconds = np.asarray(work, float), np.asarray(seconds, float)
    weights = 1.0 / seconds
    design = np.column_stack([np.ones_like(work), work]) * weights[:, None]
    (fixed, _), *_ = np.linalg.lstsq(design, seconds * weights, rcond=None)
    fixed = float(min(max(fixed, 0.0), 0.9 * seconds.min()))
    slope, _ = fit_slope(work, seconds - fixed)
    return slope, fixed, fit_slope(work, seconds)[0]
