"""Validation at the public boundary: one place that turns user arrays into library arrays.

Every public function calls these once; the messages say what was received.
"""

from __future__ import annotations

import warnings

import numpy as np

from ._errors import DegenerateGeometryWarning, MeshError, OptionError

__all__ = ["float_array", "index_array", "count", "image_size", "DegenerateGeometryWarning", "warn_degenerate"]


def read_only(values, dtype) -> np.ndarray:
    """``values`` as a read-only C-contiguous array of ``dtype`` (a view when it already is one): what the
    kernels are called with, so each compiles for one signature whether the caller's arrays are writable
    or a Mesh's read-only ones."""
    view = np.ascontiguousarray(values, dtype=dtype).view()
    view.setflags(write=False)
    return view


def _rows(mask: np.ndarray, limit: int = 8) -> str:
    rows = np.flatnonzero(mask)
    shown = ", ".join(str(int(r)) for r in rows[:limit])
    more = f", ... ({rows.size} rows)" if rows.size > limit else ""
    return f"[{shown}{more}]"


def float_array(name: str, value, columns: int, *, rows: int | None = None) -> np.ndarray:
    """Return ``value`` as a C-contiguous float64 ``(rows, columns)`` array, or raise MeshError."""
    try:
        array = np.asarray(value)
    except Exception as exc:  # ragged lists and the like
        raise MeshError(f"{name} must be a numeric array of shape (n, {columns}): {exc}") from None
    if array.dtype.kind not in "fiu" or array.ndim != 2 or array.shape[1] != columns:
        shape = f"({'n' if rows is None else rows}, {columns})"
        raise MeshError(f"{name} must be a numeric array of shape {shape}, got {array.dtype} {array.shape}")
    if rows is not None and array.shape[0] != rows:
        raise MeshError(f"{name} must have {rows} rows (one per {'vertex' if rows else 'row'}), got {array.shape[0]}")
    array = np.ascontiguousarray(array, dtype=np.float64)
    with np.errstate(over="ignore", invalid="ignore"):
        total = array.sum()  # finite exactly when every entry is, unless the sum overflows
    if not np.isfinite(total) and not np.isfinite(array).all():
        bad = ~np.isfinite(array).all(axis=1)
        kind = "NaN" if np.isnan(array[bad]).any() else "Inf"
        raise MeshError(f"{name} contain {kind} at rows {_rows(bad)}")
    return array


def index_array(name: str, value, columns: int, count: int) -> np.ndarray:
    """Return ``value`` as int64 ``(m, columns)`` indices into ``count`` items, or raise MeshError."""
    array = np.asarray(value)
    if array.ndim != 2 or array.shape[1] != columns:
        raise MeshError(f"{name} must have shape (m, {columns}), got {array.shape}")
    if array.size and array.dtype.kind not in "iu":
        if array.dtype.kind == "f" and np.isfinite(array).all() and (array == np.round(array)).all():
            array = array.astype(np.int64)
        else:
            raise MeshError(f"{name} must be integer indices, got {array.dtype}")
    if array.size and array.dtype.kind == "u" and int(array.max()) >= count:
        # before the int64 cast, which would wrap 2**64 - 1 to -1
        raise MeshError(f"{name} refer to vertex {int(array.max())} but there are {count} positions")
    array = np.ascontiguousarray(array, dtype=np.int64)
    if array.size:
        low, high = int(array.min()), int(array.max())
        if low < 0:
            raise MeshError(f"{name} contain negative index {low}")
        if high >= count:
            raise MeshError(f"{name} refer to vertex {high} but there are {count} positions")
    return array


def warn_degenerate(count: int, what: str, fallback: str, *, stacklevel: int = 3) -> None:
    """Warn once for ``count`` degenerate items (nothing when ``count`` is 0)."""
    if count:
        warnings.warn(f"{count} {what}: {fallback}", DegenerateGeometryWarning, stacklevel=stacklevel)


def map_space(space) -> str:
    """A normal map's space, ``"tangent"`` (MikkTSpace coefficients) or ``"object"`` (the mesh's own axes), checked."""
    if space not in ("tangent", "object"):
        raise OptionError(f"space must be 'tangent' or 'object', got {space!r}")
    return space


def count(name: str, value, *, minimum: int = 1) -> int:
    """``value`` as an int ``>= minimum`` (bools and floats refused), or raise OptionError."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or value < minimum:
        kind = "a positive integer" if minimum == 1 else f"an integer >= {minimum}"
        raise OptionError(f"{name} must be {kind}, got {value!r}")
    return int(value)


def image_size(size, name: str = "size") -> tuple[int, int]:
    """``N`` (for N x N) or ``(height, width)`` as a pair of positive ints, or raise OptionError."""
    pair = (size, size) if isinstance(size, (int, np.integer)) and not isinstance(size, (bool, np.bool_)) else size
    try:
        ok = len(pair) == 2 and all(
            isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_)) and v > 0 for v in pair
        )
    except TypeError:
        ok = False
    if not ok:
        raise OptionError(f"{name} must be a positive integer or (height, width), got {size!r}")
    return int(pair[0]), int(pair[1])
