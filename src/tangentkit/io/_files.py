"""What every reader shares: the input path checked once, third-party stderr captured."""

from __future__ import annotations

import contextlib
import os
import stat
import sys
import tempfile
from pathlib import Path

from .._errors import FileFormatError

__all__ = ["existing_file", "suffix_of", "captured_stderr", "inside_folder", "FileFormatError"]


def suffix_of(path, allowed, what) -> str:
    """The lower-case extension of ``path`` if it is one of ``allowed``, else FileFormatError."""
    suffix = Path(as_path(path)).suffix.lower()
    if suffix not in allowed:
        raise FileFormatError(f"{path}: unsupported {what} format {suffix or '(no extension)'!r}; use one of {', '.join(allowed)}")
    return suffix


def as_path(path) -> Path:
    """``path`` as a Path; anything that is not a str or os.PathLike is a FileFormatError."""
    if isinstance(path, bytes):
        path = os.fsdecode(path)
    if not isinstance(path, (str, os.PathLike)):
        raise FileFormatError(f"a file path must be a str or os.PathLike, got {type(path).__name__} {path!r:.60}")
    if not str(path):
        raise FileFormatError("a file path must not be empty")
    return Path(path)


def existing_file(path) -> Path:
    """``path`` if it names a regular file; otherwise a message that says what it is instead.

    A directory is "is a directory"; a FIFO, socket or device (``/dev/stdin``) is "not a regular file":
    readers need the size up front to bound what a header may ask for.
    """
    path = as_path(path)
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        raise FileFormatError(f"{path}: no such file") from None
    except NotADirectoryError:
        raise FileFormatError(f"{path}: no such file (a parent is not a directory)") from None
    except OSError as exc:
        raise FileFormatError(f"{path}: cannot read ({exc.strerror or exc})") from None
    if stat.S_ISDIR(mode):
        raise FileFormatError(f"{path}: is a directory, not a file")
    if not stat.S_ISREG(mode):
        kind = "a FIFO" if stat.S_ISFIFO(mode) else "a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode) else "a socket"
        raise FileFormatError(f"{path}: not a regular file ({kind}); give a file on disk")
    if not os.access(path, os.R_OK):
        raise FileFormatError(f"{path}: permission denied")
    return path


def inside_folder(beside: Path, name: str) -> Path | None:
    """The file ``name`` (relative, percent-decoded by the caller where the format says so) resolved beside
    the file ``beside``; None when it would leave that file's folder (absolute, ``..``, a scheme)."""
    import urllib.parse

    folder = beside.parent.resolve()
    parsed = urllib.parse.urlsplit(name)
    if not name or parsed.scheme or parsed.netloc:  # a URL, or a Windows drive ("C:/...")
        return None
    target = (folder / name).resolve()
    if Path(name).is_absolute() or not target.is_relative_to(folder):
        return None
    return target


def read_bytes(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except OSError as exc:
        raise FileFormatError(f"{path}: cannot read ({exc.strerror or exc})") from None


@contextlib.contextmanager
def captured_stderr():
    """Collect what C libraries (libpng, libjpeg) print to file descriptor 2 while the block runs.

    Yields a list that holds the captured text, one line per item, after the block. Python's own
    ``sys.stderr`` is flushed first, so nothing of the caller's is swallowed; other threads that write
    to fd 2 during the block are captured too (the block is one image read or write).
    """
    lines: list[str] = []
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError, AttributeError):  # no usable fd 2 (embedded interpreters)
        yield lines
        return
    with tempfile.TemporaryFile() as sink:
        os.dup2(sink.fileno(), 2)
        try:
            yield lines
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            text = sink.read(64 * 1024).decode("utf-8", "replace")
            lines.extend(line.strip() for line in text.splitlines() if line.strip())
