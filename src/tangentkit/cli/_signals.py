"""SIGINT and SIGTERM for the command line: exit 130 / 143, one line on stderr, nothing of the run left behind.

How: before any work starts, the main thread blocks both signals, so every thread started later
(thread pools, numba's and Embree's workers) inherits the block and no signal ever lands inside a compiled
kernel or raises ``KeyboardInterrupt`` in the middle of Python code (trimesh, for one, catches
``BaseException`` around its optional imports, which is how a Ctrl-C early in a run used to be swallowed).
One watcher thread waits for the signals with ``sigwait``. Threads that exist before the block (OpenBLAS
starts its workers when numpy is imported, which ``import tangentkit`` does) may still take a signal; the
Python-level handler that then runs in the main thread only forwards it to the watcher. When one comes it takes the lock of
``tangentkit._atomic`` (so no temporary is created or renamed after), removes every temporary, every
output the run created and every folder it made, writes one line and ends the process with ``os._exit``
(no interpreter teardown while worker threads are inside numba or Embree). The command's commit (the
renames over existing files) happens in one step under that same lock, so an interrupt leaves either every
output of the command or none, and an old file it would have replaced stays as it was.

The watcher runs Python code, so it needs the GIL: a compiled kernel that holds the GIL delays the exit
until the kernel returns (the kernel is never cut short).
"""

from __future__ import annotations

import os
import signal
import threading

from .. import _atomic

_SIGNALS = (signal.SIGINT, signal.SIGTERM)
_NAMES = {signal.SIGINT: "SIGINT", signal.SIGTERM: "SIGTERM"}


def install(command: str) -> bool:
    """Block SIGINT/SIGTERM in this (main) thread and start the watcher; False where that is impossible."""
    if not hasattr(signal, "pthread_sigmask") or not hasattr(signal, "sigwait"):
        return False
    if threading.current_thread() is not threading.main_thread():
        return False
    pending: list[int] = []
    watcher: list[threading.Thread] = []

    def forward(number, frame):  # a signal taken by a thread that existed before the block: hand it on
        if watcher:
            signal.pthread_kill(watcher[0].ident, number)
        else:
            pending.append(number)

    for number in _SIGNALS:  # first, so that no moment is left where Python's own handler could run
        signal.signal(number, forward)
    signal.pthread_sigmask(signal.SIG_BLOCK, _SIGNALS)
    stderr = os.dup(2)  # kept apart, so a redirection of fd 2 around a library call cannot swallow the line
    thread = threading.Thread(target=_watch, args=(command, stderr), name="tangentkit-signals", daemon=True)
    thread.start()
    watcher.append(thread)
    for number in pending:
        signal.pthread_kill(thread.ident, number)
    return True


_ON_INTERRUPT: list = []  # callables run after abort_all, before the process ends (tangentkit batch's clean-up)


def on_interrupt(callback) -> None:
    """Run ``callback()`` when a signal ends the process, after this process's own temporaries are gone.

    ``tangentkit batch`` ends its workers there and removes what they were writing: a worker's own signal
    handler cannot, since a writer thread of that worker may create its temporary's file again after the
    handler removed it."""
    _ON_INTERRUPT.append(callback)


def _watch(command: str, stderr: int) -> None:
    number = signal.sigwait(_SIGNALS)
    committed = _atomic.abort_all()  # holds the lock from here on: nothing is created or renamed after
    for callback in _ON_INTERRUPT:
        try:
            callback()
        except Exception:  # noqa: BLE001 - the process ends anyway; one line is all it prints
            pass
    if committed:
        what = "every output had already been written"
    else:
        what = "nothing written"
    line = f"tangentkit {command}: interrupted by {_NAMES.get(number, str(number))}; {what}\n"
    try:
        os.write(stderr, line.encode())
    finally:
        os._exit(128 + int(number))
