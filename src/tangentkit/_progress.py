"""Progress bars (tqdm on stderr) for long library calls; off unless the caller asks."""

from __future__ import annotations

import contextlib


class _Silent:
    def update(self, n: int = 1) -> None:
        pass

    def set_postfix_str(self, text: str) -> None:
        pass


@contextlib.contextmanager
def progress(total: int, description: str, *, enabled: bool, unit: str = "it"):
    """Yield an object with ``update(n)``; a tqdm bar on stderr when ``enabled`` (and stderr is a TTY)."""
    if not enabled:
        yield _Silent()
        return
    from tqdm import tqdm

    with tqdm(total=total, desc=description, unit=unit, unit_scale=True, leave=False, disable=None, dynamic_ncols=True) as bar:
        yield bar
