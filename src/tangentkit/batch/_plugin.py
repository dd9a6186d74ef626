"""The Dask worker plugin of the batch command (this module imports ``distributed``; only the driver loads it)."""

from __future__ import annotations

from distributed import WorkerPlugin

from .work import worker_setup


class WorkerSetup(WorkerPlugin):
    """Registered with ``Client.register_plugin``: :func:`tangentkit.batch.work.worker_setup` on every worker."""

    name = "tangentkit-batch"
    idempotent = True

    def setup(self, worker) -> None:
        worker_setup(worker)
