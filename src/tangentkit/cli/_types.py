"""argparse types shared by the subcommands: every option's range is checked before work starts.

Each type is a callable ``str -> value`` raising ``argparse.ArgumentTypeError``, so argparse words the
message as ``tangentkit bake: error: argument --size: must be an integer from 1 to 16384, got '0'``.
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path

# largest image side any command makes: 16384^2 texels of float32 RGB are 3 GiB before supersampling
MAX_IMAGE_SIZE = 16384


def count(minimum: int = 1, maximum: int | None = None):
    """An integer in ``[minimum, maximum]`` (no upper bound when ``maximum`` is None)."""
    if maximum is None:
        wanted = "a positive integer" if minimum == 1 else f"an integer >= {minimum}"
    else:
        wanted = f"an integer from {minimum} to {maximum}"

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = None
        if value is None or value < minimum or (maximum is not None and value > maximum):
            raise argparse.ArgumentTypeError(f"must be {wanted}, got {text!r}")
        return value

    parse.__name__ = "count"  # argparse names the type in "invalid <name> value" messages
    return parse


def number(low: float = -math.inf, high: float = math.inf, *, low_open: bool = False, high_open: bool = False):
    """A finite float in the range from ``low`` to ``high`` (each end closed unless ``*_open``)."""
    if math.isinf(low) and math.isinf(high):
        wanted = "a finite number"
    elif math.isinf(high):
        wanted = f"a finite number {'>' if low_open else '>='} {low:g}"
    elif math.isinf(low):
        wanted = f"a number {'<' if high_open else '<='} {high:g}"
    else:
        wanted = f"a number in {'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        ok = math.isfinite(value) and (value > low if low_open else value >= low) and (value < high if high_open else value <= high)
        if not ok:
            raise argparse.ArgumentTypeError(f"must be {wanted}, got {text!r}")
        return value

    parse.__name__ = "number"
    return parse


def distance(text: str) -> float:
    """A finite distance >= 0, in mesh units."""
    return number(0.0)(text)


def input_file(text: str) -> Path:
    """A path that exists and is a regular file (a folder, a FIFO or a device is refused by name)."""
    path = Path(text)
    if not path.exists():
        raise argparse.ArgumentTypeError(f"{text}: no such file")
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: is a folder, not a file")
    if not path.is_file():
        raise argparse.ArgumentTypeError(f"{text}: not a regular file (a FIFO, socket or device cannot be read as a mesh or image)")
    if not os.access(path, os.R_OK):
        raise argparse.ArgumentTypeError(f"{text}: permission denied")
    return path


def distinct_outputs(**outputs) -> None:
    """Refuse two outputs of one command that name the same file: ``distinct_outputs(output=a, miss_map=b)``.

    Keyword names are the options' destinations (``miss_map`` is reported as ``--miss-map``); None is skipped.
    Raises ``OptionError`` naming both options and the path.
    """
    from .._errors import OptionError

    seen: dict[str, str] = {}
    for name, path in outputs.items():
        if path is None:
            continue
        option = "-o" if name == "output" else "--" + name.replace("_", "-")
        key = os.path.realpath(path)
        if key in seen:
            raise OptionError(f"{seen[key]} and {option} name the same file {path}; give each output its own path")
        seen[key] = option
