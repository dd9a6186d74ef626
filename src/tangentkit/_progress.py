"""Progress bars (tqdm on stderr) for long library calls; off unless the caller asks.

A bar is drawn only when stderr is a terminal (tqdm's ``disable=None``), and it is erased when its stage
ends (``leave=False``: the command's summary line is what stays). A pseudo-terminal that reports a window of 0 x 0
(``script -qc`` or ``pty.fork`` without a window size, ``docker exec -t``, CI runners, some IDE consoles)
used to make tqdm draw nothing at all: it takes the rows as 0 - 1 = -1 and hides every bar at a position
>= -1, that is, all of them. Such a terminal gets a fixed 80 x 24.
"""

from __future__ import annotations

import contextlib
import os
import sys

_FALLBACK = (80, 24)  # columns, rows


class _Silent:
    def update(self, n: int = 1) -> None:
        pass

    def set_postfix_str(self, text: str) -> None:
        pass


def wanted() -> bool:
    """What the command line passes as ``progress=``: True when stderr is a terminal."""
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):
        return False


def _window() -> tuple[int, int]:
    """(columns, rows) of the terminal on stderr; (0, 0) when it reports none."""
    try:
        size = os.get_terminal_size(sys.stderr.fileno())
    except (AttributeError, ValueError, OSError):
        return 0, 0
    return size.columns, size.lines


@contextlib.contextmanager
def progress(total: int, description: str, *, enabled: bool, unit: str = "it"):
    """Yield an object with ``update(n)``; a tqdm bar on stderr when ``enabled`` (and stderr is a TTY)."""
    if not enabled:
        yield _Silent()
        return
    from tqdm import tqdm

    sized = min(_window()) > 0  # a terminal that knows its size: follow it as it is resized
    with tqdm(
        total=total,
        desc=description,
        unit=unit,
        unit_scale=total >= 10_000,
        leave=False,
        disable=None,
        dynamic_ncols=sized,
        ncols=None if sized else _FALLBACK[0],
        nrows=None if sized else _FALLBACK[1],
    ) as bar:
        yield bar
