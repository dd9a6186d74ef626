"""Where work runs: threads in this process, or tasks on a Dask cluster. The one owner of thread policy.

An executor has ``map(function, items)`` (results in the order of ``items``) and ``local()``: the thread
policy of code that runs inside one process (a ray query, one tile of a bake). :class:`Threads` is the
default everywhere (``threads`` threads of this process, ``os.cpu_count()`` unless given). :class:`Dask`
sends each item to a ``dask.distributed`` cluster as one task; inside a task, :func:`local` gives the
worker's own thread count, and :func:`task_slot` lets one task at a time use those threads, so a worker
started with ``--nthreads 4`` bakes one job or tile on 4 threads rather than four on 16.

``dask.distributed`` is imported only by :class:`Dask` and the batch command, never by ``import tangentkit``.
"""

from __future__ import annotations

import os
import threading
from concurrent.futures import ThreadPoolExecutor

from ._errors import OptionError

__all__ = ["Threads", "Dask", "executor", "local", "task_slot"]

_SLOT = threading.Lock()  # one task of this process at a time uses its threads (see task_slot)


class Threads:
    """``threads`` threads of this process (default ``os.cpu_count()``)."""

    kind = "threads"

    def __init__(self, threads: int | None = None) -> None:
        if threads is None:
            threads = os.cpu_count() or 1
        if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
            raise OptionError(f"threads must be a positive integer, got {threads!r}")
        self.threads = threads

    def local(self) -> "Threads":
        return self

    def map(self, function, items, **shared):
        """``function(item, **shared)`` for each item, on up to ``threads`` threads; results in order."""
        items = list(items)
        if self.threads == 1 or len(items) <= 1:
            for item in items:
                yield function(item, **shared)
            return
        with ThreadPoolExecutor(min(self.threads, len(items))) as pool:
            yield from pool.map(lambda item: function(item, **shared), items)

    def __repr__(self) -> str:
        return f"Threads({self.threads})"


class Dask:
    """Tasks on the cluster of a ``dask.distributed.Client``; ``retries`` reruns of a task that raised.

    Data goes straight between this process and the workers (``direct``), not through the scheduler, which
    on loopback moved a tile's results several times slower when tried here; a client made
    with ``direct_to_workers=False`` (workers it cannot reach) keeps the scheduler in between."""

    kind = "dask"

    def __init__(self, client, *, retries: int = 0) -> None:
        self.client = client
        self.retries = int(retries)
        self.direct = client.direct_to_workers is not False

    @property
    def threads(self) -> int:
        """Thread slots of the whole cluster."""
        return max(1, sum(self.client.nthreads().values()))

    def local(self) -> Threads:
        return local()

    def map(self, function, items, **shared):
        """``function(item, **shared)`` for each item as a task; each ``shared`` value is sent to every worker
        once (``Client.scatter``), not once per task. Results in order."""
        shared = {name: self.client.scatter(value, broadcast=True, hash=False, direct=self.direct) for name, value in shared.items()}
        inputs = self.client.scatter(list(items), hash=False, direct=self.direct)  # data, not part of the task graph
        futures = self.client.map(function, inputs, pure=False, retries=self.retries, **shared)
        try:
            for future in futures:
                yield self.client.gather(future, direct=self.direct)
        finally:
            self.client.cancel(futures + inputs)

    def __repr__(self) -> str:
        return f"Dask({self.client.scheduler.address})"


def executor(spec=None, *, threads: int | None = None):
    """The executor ``spec`` names: None or ``"threads"`` (:class:`Threads` of ``threads``), an executor
    itself, or a ``dask.distributed.Client`` (:class:`Dask`)."""
    if spec is None or spec == "threads":
        return Threads(threads)
    if isinstance(spec, (Threads, Dask)):
        return spec
    if type(spec).__name__ == "Client" and type(spec).__module__.startswith("distributed"):
        return Dask(spec)
    raise OptionError(f"executor must be 'threads', a tangentkit executor or a dask.distributed.Client, got {spec!r}")


def local() -> Threads:
    """The thread policy of code running here: inside a Dask worker its thread count, else every core."""
    import sys

    if "distributed" in sys.modules:
        from distributed import get_worker

        try:
            worker = get_worker()
        except ValueError:  # not inside a task
            worker = None
        if worker is not None:
            return Threads(max(1, int(worker.state.nthreads)))
    return Threads()


def task_slot():
    """A lock held by the task that uses this process's threads (:func:`local`); others wait for it."""
    return _SLOT
