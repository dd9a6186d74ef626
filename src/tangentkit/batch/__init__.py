"""Batch baking on Dask: many jobs (a manifest, or a folder of high/low pairs) across a cluster's workers.

* :mod:`~tangentkit.batch.jobs`: jobs from a TOML/JSON manifest or a folder, their fingerprints and records;
* :mod:`~tangentkit.batch.work`: one job on a worker, as ``tangentkit bake`` runs it;
* :mod:`~tangentkit.batch.runner`: skip what is up to date, run the rest on a ``LocalCluster`` or a
  scheduler's cluster, retry, report.

The command is ``tangentkit batch``; ``dask.distributed`` is imported only when jobs run.
"""

from __future__ import annotations

from .jobs import Job, pair_folder, read_manifest, up_to_date
from .runner import run_jobs
from .work import Outcome

__all__ = ["Job", "Outcome", "read_manifest", "pair_folder", "up_to_date", "run_jobs"]
