"""The library's exceptions: one base class, all of them ``ValueError`` subclasses."""

from __future__ import annotations

__all__ = ["TangentkitError", "MeshError", "FileFormatError", "OptionError", "DegenerateGeometryWarning"]


class TangentkitError(ValueError):
    """Base class of every error tangentkit raises for bad input."""


class MeshError(TangentkitError):
    """A mesh array has the wrong shape, dtype, range or contains NaN/Inf."""


class FileFormatError(TangentkitError):
    """A file is missing, unreadable, truncated or of an unsupported format."""


class OptionError(TangentkitError):
    """An option has a value outside what it accepts (a size that is not positive, say)."""


class DegenerateGeometryWarning(UserWarning):
    """Degenerate geometry met a documented fallback; issued once per call with the count."""
