"""How a plan holds up when the vehicles do not fly exactly as planned.

:func:`robustness` (also ``swarmplan.robustness(...)``) flies a plan many times with
execution errors drawn at random and checks every rollout exactly, and computes each
vehicle's exact tolerances; ``docs/robustness.md`` describes the method.  The parts:

- :mod:`.model`: the error model (speed errors, delays) and the flows (current, wind);
- :mod:`.rollouts`: the plan's mission as the kernels see it (:class:`Mission`,
  :func:`mission`), re-timed (:func:`passing_times`) and checked (:func:`simulate`), in
  chunks of rollouts (:func:`run_chunk`, one Dask task each);
- :mod:`.certified`: the certified first-failure search (:func:`first_failure`) and the
  tolerances (:func:`tolerances_of`, :func:`tolerances`);
- :mod:`.summary`: the result (:class:`RobustnessResult`) and its files; the figure is
  :func:`swarmplan.report.robustness.robustness_figure`.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from typing import Callable

import numpy as np

from .._callable import make_callable
from ..cluster import Finished, check_options, connect, describe, run_tasks
from ..errors import ScenarioError, one_line_error
from .certified import (MAX_STEPS, SPEED_FACTOR_CAP, TOL_M, Bracket, first_failure, tolerances,
                        tolerances_of)
from .model import FLOW_CONVENTION, ErrorModel, Flow, parse_flow
from .rollouts import CHUNK_SIZE, Mission, Outcome, mission, passing_times, run_chunk, simulate
from .summary import OUTPUT_FILES, QUANTILES, RobustnessResult, summarise

__all__ = ["robustness", "RobustnessResult", "ErrorModel", "Flow", "parse_flow", "Mission", "mission", "Outcome",
           "passing_times", "simulate", "run_chunk", "Bracket", "first_failure", "tolerances_of", "tolerances",
           "summarise", "FLOW_CONVENTION", "CHUNK_SIZE", "TOL_M", "SPEED_FACTOR_CAP", "MAX_STEPS", "QUANTILES",
           "OUTPUT_FILES"]


def robustness(plan, scenario=None, *, rollouts: int = 1000, speed_sd: float = 0.03, delay_max: float = 10.0,
               current=None, wind=None, seed: int = 1, scheduler: str | None = None,
               local_workers: int | None = None, client=None, in_process: bool = False,
               chunk_size: int = CHUNK_SIZE, progress: Callable[[int, int], None] | None = None) -> RobustnessResult:
    """Monte-Carlo rollouts of a plan under execution errors, and exact tolerances.

    Parameters
    ----------
    plan : plan file, dict or :class:`~swarmplan.plan.Plan`
    scenario : scenario (file, dict, Scenario) or None for the plan's own
    rollouts : number of rollouts (>= 1)
    speed_sd : standard deviation of each vehicle's relative speed error
    delay_max : s, departure delays are uniform in ``[0, delay_max]``
    current, wind : ``"SPEED,DIRECTION"``, a pair or a :class:`Flow` (see
        :data:`FLOW_CONVENTION`); None: the flow the plan was made in (its scenario's
        domains' ``flow``), still water or air if it has none
    seed : each rollout's errors depend on it and the rollout's index alone
        (:func:`~swarmplan.robustness.rollouts.draws`), not on ``chunk_size``, the workers
        or the order chunks run in; more rollouts keep the first ones
    scheduler, local_workers : where the chunks run (:func:`swarmplan.cluster.connect`)
    client : a ``distributed.Client`` to use instead (not closed here)
    in_process : run the chunks here, one after another (no Dask; same results)
    chunk_size : rollouts per task
    progress : called with (rollouts done, rollouts) after each chunk

    Returns
    -------
    RobustnessResult
    """
    errors = ErrorModel(speed_sd=speed_sd, delay_max_s=delay_max, current=parse_flow(current, "--current"),
                        wind=parse_flow(wind, "--wind"))
    for name, value, low in (("--rollouts", rollouts, 1), ("chunk_size", chunk_size, 1), ("--seed", seed, 0)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
            raise ScenarioError(f"{name}: must be a whole number >= {low}, got {value!r}")
    if not in_process and client is None:
        check_options(scheduler, local_workers)  # before the tolerances take their time
    m = mission(plan, scenario)
    errors = as_planned(errors, m, current is None, wind is None)
    t0 = time.perf_counter()
    tol = tolerances_of(m)  # also compiles the timed kernel here, before any worker needs it
    tol_wall = time.perf_counter() - t0
    tasks = [(int(seed), k, min(chunk_size, rollouts - k)) for k in range(0, rollouts, chunk_size)]
    if in_process:
        chunks, wall, where = *_run(None, m, errors, tasks, progress), "in-process"
    elif client is not None:
        chunks, wall, where = *_run(client, m, errors, tasks, progress), describe(client)
    else:
        with connect(scheduler, local_workers) as c:
            chunks, wall, where = *_run(c, m, errors, tasks, progress), describe(c)
    sizes = [t[2] for t in tasks]
    return summarise(m, errors, chunks, tol, dict(seed=seed, rollouts=rollouts, chunk_size=chunk_size,
                                                  chunks=len(sizes), wall_s=wall, tolerance_wall_s=tol_wall,
                                                  rollouts_per_s=rollouts / wall if wall > 0 else None,
                                                  ran_on=where))


def as_planned(errors: ErrorModel, m: Mission, current: bool, wind: bool) -> ErrorModel:
    """The error model with the plan's own current (``current``) and wind (``wind``) for
    the flows the caller did not give.

    Raises
    ------
    ScenarioError
        The plan's domains of one kind have different flows, or a gridded one (one
        steady ``--current`` or ``--wind`` cannot stand for them; give it).
    """
    if m.flow is None:
        return errors
    for use, surface, name in ((current, True, "current"), (wind, False, "wind")):
        if use and np.any(m.tables.field_of[m.surface == surface] >= 0):
            raise ScenarioError(f"--{name}: the plan was made in a gridded {name}; the rollouts fly steady flows "
                                f"only: give one with --{name}")
        rows = m.flow[m.surface == surface]
        if not use or len(rows) == 0 or not np.any(rows != 0.0):
            continue
        if np.any(rows != rows[0]):
            raise ScenarioError(f"--{name}: the plan's domains have different {name}s; give one with --{name}")
        e, n = (float(v) for v in rows[0])
        errors = replace(errors, **{name: Flow(math.hypot(e, n), math.degrees(math.atan2(e, n)) % 360.0)})
    return errors


def _run(client, m: Mission, errors: ErrorModel, tasks: list[tuple[int, int, int]],
         progress: Callable[[int, int], None] | None) -> tuple[list[dict], float]:
    """The chunks (``tasks``: (seed, first rollout, rollouts) each; on ``client``, or here
    when None), in chunk order whichever worker ran them; and their wall time (on a
    cluster from the mission's scatter to the last result), s."""
    sizes = [t[2] for t in tasks]
    chunks: list = [None] * len(sizes)
    done = [0]

    def collect(f: Finished) -> None:
        if f.error is not None:
            if client is None:
                raise f.error
            # on a cluster: a worker that died (KilledWorker), one without swarmplan, ...
            raise ScenarioError(f"rollout chunk {f.index + 1} of {len(sizes)} failed on the cluster: "
                                f"{one_line_error(f.error)}") from None
        chunks[f.index] = f.result
        done[0] += sizes[f.index]
        if progress:
            progress(done[0], sum(sizes))

    t0 = time.perf_counter()
    run_tasks(client, run_chunk, tasks, collect, shared=(m, errors))
    return chunks, time.perf_counter() - t0



make_callable(__name__, robustness)  # swarmplan.robustness(...) runs it
