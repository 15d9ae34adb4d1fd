"""The worker side of a study: one planning run, which never raises."""

from __future__ import annotations

import math
import time

from .. import planner
from ..errors import one_line_error
from ..options import PlanOptions


def plan_run(scenario: dict, options: dict) -> dict:
    """One run, on a worker: plan, and report what the row needs (never raises).

    Parameters
    ----------
    scenario : the scenario in the validated contract form (self-contained)
    options : every :class:`PlanOptions` field

    Returns
    -------
    dict with ``status`` ("ok" or "failed"), ``error`` (one line or None),
    ``feasible``, ``att_s``, ``bound_s``, ``gap_pct``, ``evaluations``, ``wall_s``
    (seconds of the whole call), ``cpu_s`` (CPU seconds of the worker process meanwhile:
    below ``wall_s`` when other processes share the core), ``worker`` (address) and
    ``plan`` (the plan file's JSON text, or None).
    """
    t0, c0 = time.perf_counter(), time.process_time()
    out = {"status": "ok", "error": None, "feasible": None, "att_s": None, "bound_s": None, "gap_pct": None,
           "evaluations": None, "plan": None, "worker": _worker_address()}
    try:
        p = planner.plan(scenario, PlanOptions.model_validate(options))
        bound = p.bound or {}
        out.update(feasible=bool(p.feasible), att_s=_finite(p.att_s), bound_s=_finite(bound.get("att_lower_bound_s")),
                   gap_pct=_finite(bound.get("gap_pct")), evaluations=int(p.solver.get("evaluations", 0)),
                   plan=p.to_json() + "\n")
    except Exception as exc:  # a run that raises is a result of the study, not its end
        out.update(status="failed", error=one_line_error(exc))
    out["wall_s"], out["cpu_s"] = time.perf_counter() - t0, time.process_time() - c0
    return out


def _worker_address() -> str | None:
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):  # called outside a Dask worker
        return None


def _finite(v) -> float | None:
    return float(v) if v is not None and math.isfinite(v) else None
