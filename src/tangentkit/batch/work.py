"""What runs on a worker: one job, as ``tangentkit bake`` runs it, its record written last.

A worker process imports tangentkit and loads its compiled kernels at its first job and keeps them for
every later one. Each output is written under a temporary name and renamed into place
(:mod:`tangentkit._atomic`); the job's record (:mod:`tangentkit.batch.jobs`) is written after its last
output, so a job cut short anywhere (its worker killed, the run interrupted) has no record that matches and
is baked again by the next run. Temporaries that a killed worker could not remove are removed by the next
attempt at the same job. :func:`worker_setup` makes each worker process remove its own temporaries and end
when it receives SIGINT or SIGTERM, and receive SIGTERM when the process that started it ends.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import re
import signal
import time
from dataclasses import dataclass

__all__ = ["Outcome", "bake_job", "worker_setup"]


@dataclass(frozen=True)
class Outcome:
    """How a job ended: ``status`` is "done", "skipped" or "failed"; ``detail`` the bake's summary line or
    the error; ``texels`` covered texels baked (0 unless done)."""

    name: str
    status: str
    seconds: float
    detail: str = ""
    texels: int = 0
    warnings: tuple[str, ...] = ()


def _remove_stale_temporaries(paths) -> int:
    """Temporaries of these outputs (``.<stem>.XXXXXXXX<ext>``, :func:`tangentkit._atomic.atomic_path`'s names)
    left by an attempt whose process was killed."""
    removed = 0
    for path in paths:
        pattern = re.compile(re.escape(f".{path.stem}.") + r"[a-z0-9_]{8}" + re.escape(path.suffix) + "$")
        with contextlib.suppress(OSError):
            for entry in os.scandir(path.parent):
                if pattern.match(entry.name):
                    with contextlib.suppress(FileNotFoundError):
                        os.unlink(entry.path)
                        removed += 1
    return removed


def bake_job(job) -> Outcome:
    """Bake one :class:`tangentkit.batch.Job` here (a Dask task): raises on failure, so Dask retries it."""
    from .. import _atomic
    from .._executor import Dask, local, task_slot
    from ..cli import bake
    from .jobs import output_record, outputs_of, record_path

    start = time.perf_counter()
    args = job.args()
    outputs = outputs_of(args)
    record = record_path(job)
    _remove_stale_temporaries([*outputs, record])
    for folder in {path.parent for path in (*outputs, record)}:  # an output pattern may name folders ("hero/{map}.exr")
        folder.mkdir(parents=True, exist_ok=True)
    with contextlib.suppress(FileNotFoundError):
        record.unlink()  # from here until the new record exists, the job is not up to date
    captured, said = io.StringIO(), io.StringIO()  # its summary line, its warning lines (and no progress bar)
    with contextlib.redirect_stdout(captured), contextlib.redirect_stderr(said):
        if job.tiles > 1:  # the tiles go to the cluster as tasks of their own; this task waits outside the pool
            from distributed import worker_client

            args.tiles = job.tiles
            with worker_client() as client:
                args.executor = Dask(client)
                bake.run(args)
        else:
            with task_slot():  # one job at a time uses this worker's threads
                args.threads = local().threads
                bake.run(args)
    with _atomic.atomic_path(record) as temporary:
        temporary.write_text(json.dumps(output_record(job), indent=2) + "\n")
    summary = captured.getvalue().strip().splitlines()
    texels = re.search(r": (\d+) texels", summary[-1]) if summary else None
    return Outcome(
        job.name, "done", time.perf_counter() - start, summary[-1] if summary else "", int(texels.group(1)) if texels else 0,
        tuple(line.split("warning: ", 1)[-1] for line in said.getvalue().splitlines() if "warning: " in line),
    )


def _end_here(number, frame) -> None:  # a worker's SIGINT / SIGTERM: no temporary of this process stays
    from .. import _atomic

    _atomic.abort_all()
    os._exit(128 + int(number))


def _die_with_parent() -> None:
    """Linux: SIGTERM to this process when the one that started it ends (and so no orphan keeps writing)."""
    import ctypes
    import sys

    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGTERM))  # PR_SET_PDEATHSIG


def worker_setup(worker) -> None:
    """What each worker process does once (:mod:`tangentkit.batch._plugin`): the signal handling of the module
    notes, and the command line's skip of numba's BLAS probe, of its registry refresh on cache loads and of its
    event callbacks around LLVM calls (the worker runs only tangentkit's kernels)."""
    import threading

    from ..cli.main import numba_as_a_command

    numba_as_a_command()  # as a command process
    if threading.current_thread() is threading.main_thread():
        for number in (signal.SIGINT, signal.SIGTERM):
            signal.signal(number, _end_here)
    _die_with_parent()
