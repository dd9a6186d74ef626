"""Atomic writes: every output goes to a temporary name beside it and is renamed into place.

One place owns this so that the command line can find (and remove) the temporaries of an interrupted run.
Every temporary that exists is in a registry (``live_temporaries``) from the moment it is created until it
is renamed or removed; creating, renaming and removing happen under one lock, which the command line's
signal handler takes before it removes what is left and ends the process.

Inside ``transaction()`` (the command line runs each command in one) an output that replaces an existing
file is not renamed when its ``atomic_path`` block ends: the transaction renames every such temporary in one
step under the lock at its end, so an interrupted run leaves the old file as it was. An output at a new path
is renamed at once (so that a file written and read back inside the command, like a GLB's texture, is
there) and recorded: if the transaction fails or is interrupted, those files are removed again. Either way
an interrupt leaves every output of the command or none. Two outputs of one transaction may not share a
path. Folders made with ``make_folders`` inside a transaction are removed again (when empty) if it fails.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import threading
from pathlib import Path

from ._errors import FileFormatError, OptionError

__all__ = ["atomic_path"]

_LOCK = threading.RLock()
_LIVE: set[str] = set()  # temporaries that exist now (absolute paths)


class _Transaction:
    def __init__(self):
        self.pending: dict[str, str] = {}  # final path (resolved) -> finished temporary, replacing a file
        self.created: list[str] = []  # outputs at new paths, already renamed into place
        self.folders: list[Path] = []  # folders this transaction created, outermost first

    def outputs(self) -> set[str]:
        return set(self.pending) | set(self.created)


_ACTIVE: list[_Transaction] = []  # at most one: the command line's
_COMMITTED: list[str] = []  # the outputs the last transaction renamed into place


def _key(path: Path) -> str:
    return os.path.realpath(path)


@contextlib.contextmanager
def atomic_path(path):
    """Yield a temporary path beside ``path`` (same extension); rename it to ``path`` on success.

    On any exception the temporary file is removed and ``path`` is left as it was. Inside a
    ``transaction()`` the rename waits for the end of the transaction.
    """
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise FileFormatError(f"cannot write {path}: folder {folder} does not exist")
    if path.is_dir():  # a rename onto it would fail only at the end, and name the temporary
        raise FileFormatError(f"cannot write {path}: it is a folder")
    with _LOCK:
        transaction = _ACTIVE[-1] if _ACTIVE else None
        if _key(path) in _LIVE:  # writing onto another atomic_path's temporary: that one is the output
            transaction = None
        if transaction is not None and _key(path) in transaction.outputs():
            raise OptionError(f"two outputs of this command would be written to {path}; give each output its own path")
        try:
            handle, temporary = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix, dir=folder)
        except OSError as exc:  # a read-only folder or file system: name the output, not the temporary
            raise FileFormatError(f"cannot write {path}: {exc.strerror or exc} (in folder {folder})") from None
        temporary = os.path.realpath(temporary)
        _LIVE.add(temporary)
    os.close(handle)
    umask = os.umask(0)
    os.umask(umask)
    try:
        os.chmod(temporary, 0o666 & ~umask)  # mkstemp makes 0600; a finished file gets the usual mode
        yield Path(temporary)
        with _LOCK:
            if transaction is not None and transaction in _ACTIVE:
                key = _key(path)
                if key in transaction.outputs():
                    raise OptionError(f"two outputs of this command would be written to {path}; give each output its own path")
                if os.path.lexists(key):
                    transaction.pending[key] = temporary
                else:
                    os.replace(temporary, key)
                    _LIVE.discard(temporary)
                    transaction.created.append(key)
            else:
                os.replace(temporary, path)
                _LIVE.discard(temporary)
    except BaseException:
        _remove(temporary)
        raise


def _remove(temporary: str) -> None:
    with _LOCK:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(temporary)
        _LIVE.discard(temporary)


def live_temporaries() -> list[str]:
    """The temporaries that exist now (written, or being written, and not yet renamed)."""
    with _LOCK:
        return sorted(_LIVE)


def make_folders(path) -> Path:
    """``mkdir -p path``; inside a transaction the folders made are removed again (if empty) when it fails."""
    path = Path(path)
    missing = []
    probe = path
    while not probe.exists() and probe != probe.parent:
        missing.append(probe)
        probe = probe.parent
    path.mkdir(parents=True, exist_ok=True)
    with _LOCK:
        if _ACTIVE:
            _ACTIVE[-1].folders.extend(reversed(missing))
    return path


def _abort(transaction: _Transaction | None, *, everything: bool = False) -> None:
    """Remove the transaction's finished temporaries (or, with ``everything``, every live one) and the folders
    it made (called with the lock held; never raises)."""
    doomed = list(_LIVE) if everything else list(transaction.pending.values()) if transaction is not None else []
    for temporary in doomed:
        with contextlib.suppress(OSError):
            os.unlink(temporary)
        _LIVE.discard(temporary)
    if transaction is not None:
        transaction.pending.clear()
        for final in transaction.created:
            with contextlib.suppress(OSError):
                os.unlink(final)
        transaction.created.clear()
        for folder in reversed(transaction.folders):
            with contextlib.suppress(OSError):
                folder.rmdir()  # only if empty
        transaction.folders.clear()


def abort_all() -> int:
    """For the signal handler: take the lock (so no rename or new temporary happens after) and remove
    everything of this run that is not yet committed. The lock stays held: the caller ends the process.

    Returns the number of outputs the last transaction had already renamed into place (0: none).
    """
    _LOCK.acquire()
    _abort(_ACTIVE[-1] if _ACTIVE else None, everything=True)
    return len(_COMMITTED)


@contextlib.contextmanager
def transaction():
    """Defer the renames of every ``atomic_path`` inside, and do them all at the end in one step.

    On an exception nothing is renamed: every temporary is removed, and so are the (empty) folders made with
    ``make_folders``.
    """
    with _LOCK:
        if _ACTIVE:
            raise RuntimeError("transactions do not nest")
        current = _Transaction()
        _ACTIVE.append(current)
    try:
        yield current
    except BaseException:
        with _LOCK:
            _ACTIVE.remove(current)
            _abort(current)
        raise
    with _LOCK:  # the commit: the signal handler waits for this lock, so it sees all renamed or none
        _ACTIVE.remove(current)
        try:
            for final, temporary in current.pending.items():
                try:
                    os.replace(temporary, final)
                except OSError as exc:  # named by the output, not by its temporary (os.replace's first name)
                    raise FileFormatError(f"cannot write {final}: {exc.strerror or exc}") from None
                _LIVE.discard(temporary)
        except BaseException:
            _abort(current)
            raise
        _COMMITTED[:] = current.created + list(current.pending)
        current.created.clear()
        current.pending.clear()
