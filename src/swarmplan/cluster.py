"""Where distributed work runs: a Dask cluster given by address, or a local one.

Studies (:mod:`swarmplan.study`) and robustness rollouts (:mod:`swarmplan.robustness`) both
hand their tasks to a ``distributed.Client`` obtained here, so the choice between a running
scheduler and an embedded :class:`distributed.LocalCluster` is made in one place.
"""

from __future__ import annotations

import logging
import os
from contextlib import contextmanager
from typing import Iterator, Optional

from .errors import ScenarioError


def default_workers() -> int:
    """Worker processes of the local default: one per usable core."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def check_options(scheduler: Optional[str], local_workers: Optional[int]) -> None:
    """Refuse a bad combination before any work (one line naming the option)."""
    if scheduler is not None and local_workers is not None:
        raise ScenarioError("--local-workers: not used with --scheduler (the cluster has its own workers)")
    if local_workers is not None and local_workers < 1:
        raise ScenarioError(f"--local-workers: must be at least 1, got {local_workers}")


@contextmanager
def connect(scheduler: Optional[str] = None, local_workers: Optional[int] = None) -> Iterator["object"]:
    """Yield a ``distributed.Client``; close what was opened here on exit.

    Parameters
    ----------
    scheduler
        Address of a running Dask scheduler (``tcp://host:8786``). None starts a
        ``LocalCluster`` of worker *processes* (the kernels hold the GIL in places, and a
        process that dies must not take the others with it).
    local_workers
        Worker processes of the local cluster (default: one per core). Refused together
        with ``scheduler``: a running cluster already has its workers.

    Raises
    ------
    ScenarioError
        Bad options, or a scheduler that cannot be reached (one line, the address named).
    """
    from distributed import Client, LocalCluster

    check_options(scheduler, local_workers)
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise ScenarioError(f"--scheduler: cannot reach {scheduler}: {exc}") from None
        try:
            yield client
        finally:
            client.close()
        return
    n = local_workers or default_workers()
    # No dashboard; the scheduler's HTTP server (health checks) takes a free port, so a
    # port 8787 in use (another cluster) is no warning.
    # Each worker process runs dask_setup below first (a Dask "preload").
    try:
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                               scheduler_kwargs={"dashboard_address": ":0"}, silence_logs=logging.ERROR,
                               preload=[__name__])
    except RuntimeError as exc:  # most often: a script without a __main__ guard (spawned workers re-run it)
        raise RuntimeError(f"{exc} The worker processes re-import the main module: in a script, start the "
                           f"study or cluster under `if __name__ == \"__main__\":`.") from exc
    client = Client(cluster)
    try:
        yield client
    finally:
        client.close()
        cluster.close()


def dask_setup(worker) -> None:
    """In each local worker process: leave Ctrl-C to the client.

    A terminal's Ctrl-C reaches every process of the group; the client then closes the
    cluster, and worker processes that stopped on it themselves would print tracebacks.
    """
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
