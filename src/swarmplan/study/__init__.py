"""Studies: many planning runs (scenarios x option grid x seeds) on a Dask cluster.

A study file (YAML or JSON, ``docs/study.md``) names scenarios, seeds, options shared by
every run and a grid of options whose cartesian product gives the *cells*.  Each
(scenario, cell, seed) is one run: one :func:`swarmplan.planner.plan` call on a Dask
worker (:func:`swarmplan.cluster.connect`: a running scheduler or a local cluster).

Every run is keyed by a hash of the scenario's content (the validated contract form,
so chart files count by what they resolve to) and the run's options, seed included.
The key names the run's files: ``DIR/runs/<key>.parquet`` (its row) and
``DIR/plans/<key>.json`` (its plan).  The client writes both, atomically, as each run
finishes, so an interrupted study keeps what it has, a study run again runs only the
keys without a row, and a run retried after its worker died can land only once.

Entry points: :func:`study` (also ``swarmplan.study(...)``), :func:`load_study`,
:func:`expand`, :func:`summarize`.  The parts: :mod:`.spec` (the study file, validated),
:mod:`.expansion` (scenarios, cells, runs and their keys), :mod:`.worker` (one run on a
worker), :mod:`.rows` (the Parquet rows, plans and results), :mod:`.summary`,
:mod:`.progress` (the bars); the figure is :func:`swarmplan.report.study.study_figure`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

from .._callable import make_callable
from ..cluster import Finished, check_options, connect, run_tasks
from .expansion import KEY_DIGITS, NOT_IN_KEY, Expanded, Run, StudyScenario, expand
from .progress import PrepareBar, RunsBar
from .rows import (FIGURE_PNG, MEASURED, PLANS, RESULTS_PARQUET, RUNS, SUMMARY_MD, check_outputs, frame_of, read_rows,
                   row_schema, static_columns, write_results, write_run)
from .spec import BUILTIN, RUNS_MAX, STUDY_OPTIONS, StudySpec, load_study
from .summary import SUMMARY_COLUMNS, summarize, summary_markdown, summary_rows, summary_table
from .worker import one_line_error, plan_run

__all__ = ["study", "StudySpec", "load_study", "expand", "Expanded", "Run", "StudyScenario", "plan_run", "summarize",
           "summary_rows", "summary_markdown", "summary_table", "BUILTIN", "RUNS_MAX", "STUDY_OPTIONS", "NOT_IN_KEY",
           "KEY_DIGITS", "MEASURED", "SUMMARY_COLUMNS", "RUNS", "PLANS", "SUMMARY_MD", "FIGURE_PNG",
           "RESULTS_PARQUET"]


def study(source: str | Path | dict | StudySpec, out_dir: str | Path, scheduler: str | None = None,
          local_workers: int | None = None, *, progress: bool | Callable[[dict], None] = False):
    """Run a study on a Dask cluster; return one row per run.

    Parameters
    ----------
    source : study file (YAML/JSON), dict or :class:`StudySpec`
    out_dir : folder of the results (made if missing): ``runs/<key>.parquet`` (one row
        per run, the Parquet dataset), ``plans/<key>.json``, ``results.parquet`` (this
        study's rows in one file), ``summary.md`` and ``study.png``
    scheduler : address of a running Dask scheduler (``tcp://host:8786``); None starts a
        local cluster of ``local_workers`` processes (default one per core)
    progress : True for live bars on stderr (listing the runs, reading the rows of a
        study run before, then the runs), or a function called after each run with a
        dict (``done``, ``total``, ``failed``, ``resumed``, ``row``)

    Returns
    -------
    pandas.DataFrame, one row per run in study order (scenario, cell, seed). Its
    ``attrs`` hold ``ran`` (runs executed by this call), ``resumed`` (rows found on
    disk), ``grid`` (the grid's option names) and ``name``; :func:`summarize` gives the
    summary table.

    Raises
    ------
    ScenarioError
        Bad study (more than :data:`RUNS_MAX` runs among others), scenario, options or
        output folder (before any run), or a cluster that cannot be reached.
    """
    check_options(scheduler, local_workers)  # even when every run is already done
    out_dir = Path(out_dir)
    with PrepareBar(progress is True) as prepare:
        ex = expand(source, progress=prepare.step("listing runs"))
        check_outputs(out_dir)
        schema, kinds = row_schema(ex)
        done = read_rows(out_dir, ex.runs, progress=prepare.step("reading rows"))
    todo = [r for r in ex.runs if r.key not in done]
    state = {"done": 0, "total": len(todo), "failed": 0, "resumed": len(done)}
    if todo:
        with connect(scheduler, local_workers) as client:
            report = RunsBar(len(todo), len(done)) if progress is True else None  # once connected
            try:
                _run_all(client, ex, todo, out_dir, schema, kinds, done, state,
                         report.update if report is not None else progress or None)
            finally:
                if report is not None:
                    report.stop()
    elif callable(progress):
        progress({**state, "row": None})
    frame = frame_of(ex, done, kinds)
    frame.attrs.update(ran=state["done"], resumed=state["resumed"], grid=list(ex.spec.grid), name=ex.spec.name)
    write_results(out_dir, ex, frame, summarize(frame))
    return frame


def _run_all(client, ex: Expanded, todo: list[Run], out_dir: Path, schema, kinds: dict, done: dict, state: dict,
             notify) -> None:
    """Run every run; write each one's files as it finishes, in whatever order."""

    # A worker that dies mid-run has its task rescheduled by the scheduler (up to
    # distributed.scheduler.allowed-failures deaths, then KilledWorker, recorded as failed);
    # the client writes a key's row once, when its one result arrives.
    def write(f: Finished) -> None:
        run = todo[f.index]
        res = f.result if f.error is None else {"status": "failed", "error": one_line_error(f.error), "plan": None}
        plan_text = res.pop("plan", None)
        row = {**static_columns(ex, run, kinds), **{name: res.get(name) for name, _ in MEASURED}}
        row["plan_file"] = f"{PLANS}/{run.key}.json" if plan_text is not None else None
        write_run(out_dir, row, plan_text, schema)
        done[run.key] = {name: row[name] for name, _ in MEASURED}
        state["done"] += 1
        state["failed"] += row["status"] != "ok"
        if notify is not None:
            notify({**state, "row": row})

    # each scenario goes to the cluster once, not with every run of it
    run_tasks(client, plan_run, [(ex.scenarios[run.scenario].content, run.options) for run in todo], write,
              keys=[f"swarmplan-run-{run.key}" for run in todo], once=(0,))


# ``swarmplan.study(...)`` runs a study; ``swarmplan.study.summarize`` etc. stay reachable.
make_callable(__name__, study)
