"""The batch driver: skip what is up to date, send the rest to a Dask cluster, collect every outcome.

The cluster is a ``LocalCluster`` of worker processes on this machine (one thread each: a job's threads are
its worker's, :mod:`tangentkit._executor`) unless a scheduler address is given. A job whose task raised is
run again up to ``retries`` times (Dask's ``retries``); a job whose worker died is rescheduled by Dask up to
``retries`` times too (``distributed.scheduler.allowed-failures``, set for the LocalCluster; a cluster of
your own has its scheduler's setting). A job that still fails is reported with its error; the others go on.
"""

from __future__ import annotations

import contextlib
import logging
import time
import uuid

from .jobs import Job, up_to_date
from .work import Outcome, bake_job

__all__ = ["run_jobs"]


def _failure(job: Job, exc: BaseException, retries: int, seconds: float) -> Outcome:
    from .._errors import TangentkitError

    if type(exc).__name__ == "KilledWorker":
        detail = f"its worker died {retries + 1} times (killed, or out of memory)"
    elif isinstance(exc, TangentkitError):
        detail = " ".join(str(exc).split())
    elif isinstance(exc, OSError):
        detail = f"{exc.strerror or exc}: {exc.filename or ''}".rstrip(": ")
    else:
        detail = f"{type(exc).__name__}: {' '.join(str(exc).split())}"
    attempts = f" ({retries + 1} attempts)" if retries and type(exc).__name__ != "KilledWorker" else ""
    return Outcome(job.name, "failed", seconds, detail + attempts)


def run_jobs(jobs: list[Job], *, scheduler: str | None = None, workers: int | None = None, retries: int = 2, on_outcome=None, client=None):
    """Run every job; returns (outcomes in job order, a description of the cluster used).

    ``on_outcome(outcome)`` is called as each job ends (skipped jobs first). ``client``: a
    ``dask.distributed.Client`` to use as it is (then ``scheduler`` and ``workers`` are ignored).
    """
    start = time.perf_counter()
    outcomes: dict[str, Outcome] = {}

    def settle(outcome: Outcome) -> None:
        outcomes[outcome.name] = outcome
        if on_outcome is not None:
            on_outcome(outcome)

    pending = []
    for job in jobs:
        if job.error:
            settle(Outcome(job.name, "failed", 0.0, job.error))
        elif up_to_date(job):
            settle(Outcome(job.name, "skipped", 0.0, "outputs up to date"))
        else:
            pending.append(job)
    where = "nothing to bake: no cluster started"
    if pending:
        import dask
        from distributed import Client, LocalCluster, as_completed

        from ._plugin import WorkerSetup

        with dask.config.set({"distributed.scheduler.allowed-failures": retries}):
            cluster = None
            own_client = client is None
            if client is None:
                if scheduler is None:
                    cluster = LocalCluster(
                        # CRITICAL: a failed job is reported once, by the batch; the workers' own "Compute Failed" log
                        # (an ERROR with the task's traceback) would be eight more lines on the command's stderr
                        n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0", silence_logs=logging.CRITICAL,
                    )
                    client = Client(cluster)
                    _clean_up_on_interrupt(pending)
                else:
                    try:
                        client = Client(scheduler, timeout="20s")
                    except (OSError, ValueError, TypeError) as exc:
                        from .._errors import OptionError

                        raise OptionError(f"cannot reach the Dask scheduler at {scheduler!r}: {' '.join(str(exc).split())}") from None
            try:
                if cluster is not None:  # our own workers: they end with the run (a cluster of yours is left as it is)
                    client.register_plugin(WorkerSetup())
                nthreads = client.nthreads()
                where = (
                    f"{'LocalCluster' if cluster is not None else client.scheduler.address} with {len(nthreads)} workers, "
                    f"{sum(nthreads.values())} threads"
                )
                token = uuid.uuid4().hex[:8]
                began = {}
                futures = {}
                for job in pending:
                    future = client.submit(bake_job, job, key=f"tangentkit-bake-{job.name}-{token}", retries=retries, pure=False)
                    futures[future] = job
                    began[job.name] = time.perf_counter()
                for future in as_completed(list(futures)):
                    job = futures[future]
                    try:
                        settle(future.result())
                    except BaseException as exc:  # noqa: BLE001 - the job's own error, reported beside the others
                        if isinstance(exc, (KeyboardInterrupt, SystemExit)):
                            raise
                        settle(_failure(job, exc, retries, time.perf_counter() - began[job.name]))
            finally:
                if own_client:
                    client.close()
                    if cluster is not None:
                        cluster.close()
    return [outcomes[job.name] for job in jobs], where, time.perf_counter() - start


def _clean_up_on_interrupt(jobs) -> None:
    """On SIGINT / SIGTERM of the batch command: end our LocalCluster's processes (its workers take the signal
    too, but a worker's writer thread can recreate a temporary that the worker's handler removed), then
    remove the temporaries of every job's outputs, which nothing writes any more."""
    from ..cli import _signals
    from .jobs import outputs_of, record_path
    from .work import _remove_stale_temporaries

    def clean_up() -> None:
        import psutil

        children = psutil.Process().children(recursive=True)
        for child in children:
            with contextlib.suppress(psutil.Error):
                child.terminate()
        _, alive = psutil.wait_procs(children, timeout=5)
        for child in alive:
            with contextlib.suppress(psutil.Error):
                child.kill()
        psutil.wait_procs(alive, timeout=2)
        paths = []
        for job in jobs:  # found only now: a run that is not interrupted never needs them
            with contextlib.suppress(Exception):
                paths += [*outputs_of(job.args()), record_path(job)]
        _remove_stale_temporaries(paths)

    _signals.on_interrupt(clean_up)
