"""Where distributed work runs: a Dask cluster given by address, or a local one.

Studies (:mod:`swarmplan.study`) and robustness rollouts (:mod:`swarmplan.robustness`) both
hand their tasks to a ``distributed.Client`` obtained here (:func:`connect`), so the choice
between a running scheduler and an embedded :class:`distributed.LocalCluster` is made in
one place, and both submit and collect them with :func:`run_tasks`.
"""

from __future__ import annotations

import logging
import os
import signal
import warnings
from concurrent.futures import CancelledError
from contextlib import contextmanager
from typing import Any, Callable, Iterator, NamedTuple, Optional, Sequence

from .errors import ScenarioError, ScenarioWarning, one_line_error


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
        except Exception as exc:  # OSError, TimeoutError, a port out of range (OverflowError), ...
            raise ScenarioError(f"--scheduler: cannot reach {scheduler}: {one_line_error(exc)}") from None
        with _closing(client):
            _has_workers(client, scheduler)
            yield client
        return
    n = local_workers or default_workers()
    # No dashboard; the scheduler's HTTP server (health checks) takes a free port, so a
    # port 8787 in use (another cluster) is no warning.
    # Each worker process runs dask_setup below first (a Dask "preload").
    # A terminal's Ctrl-C goes to every process of its group, the worker processes too,
    # and one still starting (before dask_setup) dies with a traceback.  So SIGINT stays
    # blocked while the cluster starts: the worker processes and the cluster's threads
    # inherit the mask and never see it; this thread gets a Ctrl-C of that time once the
    # cluster is up (and then closes it).
    held = _block_sigint()
    try:
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                               scheduler_kwargs={"dashboard_address": ":0"}, silence_logs=logging.ERROR,
                               preload=[__name__])
    except RuntimeError as exc:  # most often: a script without a __main__ guard (spawned workers re-run it)
        _restore_sigmask(held)
        raise RuntimeError(f"{exc} The worker processes re-import the main module: in a script, start the "
                           f"study or cluster under `if __name__ == \"__main__\":`.") from exc
    except BaseException:
        _restore_sigmask(held)
        raise
    try:
        _restore_sigmask(held)  # a Ctrl-C held back arrives here
        client = Client(cluster)
        with _closing(client):
            yield client
    except BaseException:
        with _quiet():
            cluster.close()
        raise
    else:
        cluster.close()


#: Seconds a scheduler without workers is given to get one before the user is told
#: (Dask queues the tasks for ever: its no-workers-timeout is none by default).
WORKERS_WAIT_S = 10.0


def _has_workers(client, scheduler: str) -> None:
    """Say so when a scheduler has no worker after :data:`WORKERS_WAIT_S` of waiting for
    one: the run waits for one to join (an adaptive cluster adds them once tasks queue)."""
    try:
        client.wait_for_workers(1, timeout=WORKERS_WAIT_S)
    except Exception:  # TimeoutError, or the connection went meanwhile
        warnings.warn(f"--scheduler: {scheduler} has no workers (none joined within {WORKERS_WAIT_S:g} s); the "
                      f"tasks wait for one: start some with `dask worker {scheduler}`, or Ctrl-C", ScenarioWarning,
                      stacklevel=3)


class ClusterLost(ScenarioError):
    """The cluster cancelled tasks of a run (its scheduler restarted, the connection
    dropped): not a result of the tasks, so nothing is recorded for them."""


@contextmanager
def _closing(client) -> Iterator[None]:
    """Close ``client`` on exit; quietly after an error or Ctrl-C (Dask then logs the
    connections it loses, which is no news to the user)."""
    try:
        yield
    except BaseException:
        with _quiet():
            client.close()
        raise
    client.close()


@contextmanager
def _quiet() -> Iterator[None]:
    """No Dask log records meanwhile."""
    log = logging.getLogger("distributed")
    level = log.level
    log.setLevel(logging.CRITICAL + 1)
    try:
        yield
    finally:
        log.setLevel(level)


def _block_sigint():
    """Block SIGINT in this thread; return the mask to restore (None: no signal masks here)."""
    if not hasattr(signal, "pthread_sigmask"):  # not POSIX
        return None
    # multiprocessing's resource tracker, started on first need, unblocks SIGINT in the
    # thread that starts it (the cluster's): start it here first.
    from multiprocessing import resource_tracker

    resource_tracker.ensure_running()
    return signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})


def _restore_sigmask(mask) -> None:
    if mask is not None:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)


def describe(client) -> str:
    """``dask: 2 workers at tcp://...``: where tasks ran, for a summary."""
    try:
        workers = client.scheduler_info().get("workers", {})
        return f"dask: {len(workers)} workers at {client.scheduler.address}"
    except Exception:  # the description is informative only
        return "dask"


def dask_setup(worker) -> None:
    """In each local worker process: leave Ctrl-C to the client.

    A terminal's Ctrl-C reaches every process of the group; the client then closes the
    cluster, and worker processes that stopped on it themselves would print tracebacks.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class Finished(NamedTuple):
    """One task of :func:`run_tasks`, done."""

    index: int  # its place in the tasks given
    result: Any  # what it returned (None when it raised)
    error: Optional[BaseException]  # what it raised (KilledWorker: its workers died), or None


def run_tasks(client, fn: Callable, tasks: Sequence[tuple], on_done: Callable[[Finished], None], *,
              shared: tuple = (), keys: Optional[Sequence[str]] = None, once: Sequence[int] = ()) -> None:
    """Run ``fn(*shared, *tasks[k])`` for every ``k``; call ``on_done`` as each finishes.

    Parameters
    ----------
    client : a ``distributed.Client``, or None to run the tasks here, in order
    fn : the task (importable by the workers: a module-level function)
    tasks : the arguments of each task
    on_done : called here with a :class:`Finished` for each task, in the order they
        finish (any order on a cluster); a task that raised comes with its error, and
        the caller decides what it means
    shared : arguments of every task, sent to every worker once (scattered), not per task
    keys : Dask keys of the tasks (unique; default: random ones)
    once : positions of task arguments whose values many tasks share (the same object:
        a study's scenario): each distinct one is sent to every worker once (scattered,
        as ``shared``), and its tasks get it there, not a copy each

    Each result is released on the cluster once handed over.  When this returns or
    raises (``on_done`` raised, Ctrl-C) no task of it is left on the cluster.
    """
    if client is None:
        for k, args in enumerate(tasks):
            try:
                result, error = fn(*shared, *args), None
            except Exception as exc:
                result, error = None, exc
            on_done(Finished(k, result, error))
        return
    from distributed import as_completed

    scattered = [client.scatter(obj, broadcast=True, hash=False) for obj in shared]
    futures, pending = [], {}
    try:
        columns = [list(c) for c in zip(*tasks)]
        distinct = {id(obj): obj for pos in once for obj in (columns[pos] if tasks else ())}
        if distinct:
            # on every worker, as ``shared``: scattered data that only one worker held is
            # lost with it, and the tasks that need it are cancelled (not retried)
            sent = dict(zip(distinct, client.scatter(list(distinct.values()), broadcast=True, hash=False)))
            scattered += list(sent.values())
            for pos in once:
                columns[pos] = [sent[id(obj)] for obj in columns[pos]]
        if tasks:  # one message for all tasks (a study may have 100,000)
            columns = [[s] * len(tasks) for s in scattered[:len(shared)]] + columns
            futures = client.map(fn, *columns, key=list(keys) if keys is not None else None, pure=False)
        pending = {f.key: k for k, f in enumerate(futures)}
        for fut in as_completed(futures):
            k = pending.pop(fut.key)
            try:
                result, error = fut.result(), None
            except CancelledError as exc:
                if fut.status != "cancelled":  # the task itself raised it: its result
                    result, error = None, exc
                    fut.release()
                    on_done(Finished(k, result, error))
                    continue
                pending[fut.key] = k  # the cluster's doing, not the task's: nothing to record
                raise ClusterLost(f"the Dask cluster cancelled the tasks ({one_line_error(exc)}); "
                                  f"{len(pending)} of {len(futures)} not done") from None
            except Exception as exc:  # KilledWorker, or the task raised
                result, error = None, exc
            fut.release()
            on_done(Finished(k, result, error))
    finally:
        left = [f for f in futures if f.key in pending]
        if left or scattered:
            try:
                client.cancel(left + scattered)
            except Exception:  # a lost connection: the error that got us here is the one to report
                pass
