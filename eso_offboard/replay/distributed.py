"""Replay on a Dask cluster: one task per log, the reading and every output on the workers.

``run_on_cluster(tasks, "tcp://host:port")`` connects a ``dask.distributed`` client to a running
scheduler, submits :func:`~eso_offboard.replay.batch.run_task` once per log (not ``pure``: a task
writes files) and gathers the summaries in input order. The workers open the logs and write the
CSV, PNG and dataset partition themselves, so the paths must name the same files on every worker
(a shared file system); they are made absolute before they are sent. The summary is gathered and
written here.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from typing import Any

log = logging.getLogger(__name__)


def run_on_cluster(tasks: Sequence[Any], address: Any, show_progress: bool = False) -> list[dict[str, Any]]:
    """Run ``tasks`` on the cluster at ``address`` (a scheduler address, or a ``LocalCluster``)."""
    from distributed import Client, as_completed

    from eso_offboard.replay.batch import run_task

    with Client(address, set_as_default=False) as client:
        futures = client.map(
            run_task, list(tasks), pure=False, key=[f"replay-{i}-{t.stem}" for i, t in enumerate(tasks)]
        )
        if show_progress:
            import sys

            from eso_offboard.replay.batch import progress_bar

            with progress_bar()(total=len(futures), desc="logs", unit="log", file=sys.stderr) as bar:
                for _ in as_completed(futures):
                    bar.update(1)
        return list(client.gather(futures))
