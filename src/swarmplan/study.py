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
:func:`expand`, :func:`summarize`.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from . import planner
from .errors import ScenarioError
from .files import atomic_path, check_output, check_output_dir, read_mapping, write_text_atomic
from .io.loader import load_scenario
from .options import PlanOptions
from .validation import FieldError, one_line

#: Scenario entry meaning the built-in example (the paper lake).
BUILTIN = "builtin"
#: Folders and files of a study's output directory.
RUNS, PLANS = "runs", "plans"
SUMMARY_MD, FIGURE_PNG, RESULTS_PARQUET = "summary.md", "study.png", "results.parquet"
#: Options a study may set: every planning option but the seed (``seeds`` gives those),
#: plus ``flyable`` (true = ``constraint_mode: flyable``) and ``paper`` (the paper's
#: method exactly, as ``swarmplan plan --paper``).
STUDY_OPTIONS = tuple(f for f in PlanOptions.model_fields if f != "seed") + ("flyable", "paper")
#: Options that do not change a plan, left out of the run key.
NOT_IN_KEY = ("workers",)
#: Hex digits of a run key (64 bits: no collision in any study that fits on disk).
KEY_DIGITS = 16


class StudySpec(BaseModel):
    """A study file, validated (see ``docs/study.md``).

    Attributes
    ----------
    name : title of the summary and the figure
    scenarios : scenario files, relative to the study file, or ``"builtin"``
    seeds : the seeds of every cell; an integer ``n`` means seeds ``1 .. n``
    options : planning options of every run (:data:`STUDY_OPTIONS`)
    grid : option -> list of values; every combination is a cell
    """

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)

    name: str = "study"
    scenarios: list[str] = Field(min_length=1)
    seeds: Any
    options: dict[str, Any] = Field(default_factory=dict)
    grid: dict[str, list[Any]] = Field(default_factory=dict)

    @field_validator("scenarios")
    @classmethod
    def _scenarios(cls, v: list[str]) -> list[str]:
        for i, s in enumerate(v):
            if not s.strip():
                raise FieldError(f"scenarios[{i}]", "must not be empty")
            if s in v[:i]:
                raise FieldError(f"scenarios[{i}]", f"{s!r} is listed twice")
        return v

    @field_validator("seeds", mode="before")
    @classmethod
    def _seeds(cls, v: Any) -> list[int]:
        if isinstance(v, int) and not isinstance(v, bool):
            if v < 1:
                raise FieldError("seeds", f"a count of seeds must be >= 1, got {v}")
            return list(range(1, v + 1))
        if not isinstance(v, list) or not v:
            raise FieldError("seeds", "must be a non-empty list of seeds or a count (got "
                              f"{'an empty list' if isinstance(v, list) else type(v).__name__})")
        for i, s in enumerate(v):
            if not isinstance(s, int) or isinstance(s, bool) or s < 0:
                raise FieldError(f"seeds[{i}]", f"must be a whole number >= 0 (got {s!r})")
            if s in v[:i]:
                raise FieldError(f"seeds[{i}]", f"seed {s} is listed twice")
        return v

    @field_validator("options", "grid")
    @classmethod
    def _known(cls, v: dict, info) -> dict:
        for name in v:
            if name == "seed":
                raise FieldError(f"{info.field_name}.seed", "give the seeds in 'seeds', not as an option")
            if name not in STUDY_OPTIONS:
                raise FieldError(f"{info.field_name}.{name}",
                                  f"is not a planning option (options: {', '.join(STUDY_OPTIONS)})")
        return v

    @field_validator("grid")
    @classmethod
    def _grid_lists(cls, v: dict[str, list]) -> dict[str, list]:
        for name, values in v.items():
            if not values:
                raise FieldError(f"grid.{name}", "needs at least one value")
            seen = [_canonical(x) for x in values]
            for i, x in enumerate(seen):
                if x in seen[:i]:
                    raise FieldError(f"grid.{name}[{i}]", f"{values[i]!r} is listed twice")
        return v

    @model_validator(mode="after")
    def _disjoint(self) -> "StudySpec":
        both = sorted(set(self.options) & set(self.grid))
        if both:
            raise FieldError(f"grid.{both[0]}", "also given in 'options'; give it in one place")
        given = set(self.options) | set(self.grid)
        if {"flyable", "constraint_mode"} <= given:
            raise FieldError("flyable", "the same choice as constraint_mode; give one of them")
        return self


def load_study(source: str | Path | dict | StudySpec) -> tuple[StudySpec, Path]:
    """Read and validate a study.

    Parameters
    ----------
    source : path of a YAML/JSON study file, a dict in the same form, or a StudySpec
        (relative scenario paths of a dict or StudySpec start from the current folder)

    Returns
    -------
    (StudySpec, Path), the study and the folder its scenario paths start from.

    Raises
    ------
    ScenarioError
        One line naming the field and the problem.
    """
    if isinstance(source, StudySpec):
        return source, Path.cwd()
    if isinstance(source, dict):
        raw, base = source, Path.cwd()
    else:
        raw, base = read_mapping(source, what="study"), Path(source).parent
    try:
        return StudySpec.model_validate(raw), base
    except ValidationError as err:
        raise ScenarioError(one_line(err, model=StudySpec)) from None


@dataclass(frozen=True)
class StudyScenario:
    """One scenario of a study: as written, its label, content and content hash."""

    entry: str  # as written in the study ("builtin" or a path)
    label: str  # the scenario's name (with the entry when two share a name)
    content: dict  # validated contract form (self-contained: what workers receive)
    digest: str  # sha256 of the canonical JSON of ``content``


@dataclass(frozen=True)
class Run:
    """One planning run of a study."""

    key: str
    scenario: int  # index into the study's scenarios
    cell: dict  # grid option -> value
    seed: int
    options: dict  # every PlanOptions field (JSON form), as the worker rebuilds them


@dataclass
class Expanded:
    """A study made concrete: its scenarios, cells and runs (in study order)."""

    spec: StudySpec
    scenarios: list[StudyScenario]
    cells: list[dict]
    runs: list[Run] = field(default_factory=list)


def _canonical(obj) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


def _run_options(given: dict, seed: int) -> PlanOptions:
    """PlanOptions of one run from study options (``flyable`` and ``paper`` translated)."""
    given = dict(given)
    if "flyable" in given:
        flyable = given.pop("flyable")
        if not isinstance(flyable, bool):
            raise ScenarioError(f"flyable: must be true or false, got {flyable!r}")
        given["constraint_mode"] = "flyable" if flyable else "polyline"
    paper = given.pop("paper", False)
    if not isinstance(paper, bool):
        raise ScenarioError(f"paper: must be true or false, got {paper!r}")
    return PlanOptions.of(paper=paper, seed=seed, **given)


def _reword(exc: ScenarioError, where: str, name: str) -> ScenarioError:
    """``<where>: <problem>``, without saying the option's name twice."""
    return ScenarioError(f"{where}: {str(exc).removeprefix(name + ': ')}")


def _study_scenarios(spec: StudySpec, base: Path) -> list[StudyScenario]:
    """Load and hash every scenario; refuse one listed twice under two names."""
    scenarios = []
    for i, entry in enumerate(spec.scenarios):
        try:
            sc = load_scenario(None if entry == BUILTIN else base / entry)
        except ScenarioError as exc:
            raise ScenarioError(f"scenarios[{i}]: {exc}") from None
        content = sc.to_dict()
        digest = hashlib.sha256(_canonical(content).encode()).hexdigest()
        for k, other in enumerate(scenarios):
            if other.digest == digest:
                raise ScenarioError(f"scenarios[{i}]: {entry!r} has the same content as scenarios[{k}] "
                                    f"({other.entry!r}); list it once")
        scenarios.append(StudyScenario(entry, sc.name, content, digest))
    names = [s.label for s in scenarios]
    return [s if names.count(s.label) == 1 else StudyScenario(s.entry, f"{s.label} ({s.entry})", s.content, s.digest)
            for s in scenarios]


def expand(source: str | Path | dict | StudySpec) -> Expanded:
    """Load the study's scenarios and list its runs; every refusal happens here.

    Each grid value is checked alone (on top of ``options``) against every scenario,
    then every cell, so a bad value is named where it is written.

    Raises
    ------
    ScenarioError
        A bad study file, scenario or option combination (one line).
    """
    spec, base = load_study(source)
    scenarios = _study_scenarios(spec, base)
    loaded = [load_scenario(s.content) for s in scenarios]
    seed = spec.seeds[0]
    for sc in loaded:
        try:
            _run_options(spec.options, seed).resolve(sc)
        except ScenarioError as exc:
            raise ScenarioError(f"options.{exc}") from None
    for name, values in spec.grid.items():
        for i, value in enumerate(values):
            for sc in loaded:
                try:
                    _run_options({**spec.options, name: value}, seed).resolve(sc)
                except ScenarioError as exc:
                    raise _reword(exc, f"grid.{name}[{i}]", name) from None
    names = list(spec.grid)
    cells = [dict(zip(names, combo)) for combo in itertools.product(*spec.grid.values())]
    out = Expanded(spec, scenarios, cells)
    seen: dict[str, Run] = {}
    for s, (entry, sc) in enumerate(zip(scenarios, loaded)):
        for cell in cells:
            try:
                _run_options({**spec.options, **cell}, seed).resolve(sc)
            except ScenarioError as exc:
                raise ScenarioError(f"grid cell {_cell_label(cell)} on scenarios[{s}]: {exc}") from None
            for seed_ in spec.seeds:
                opts = _run_options({**spec.options, **cell}, seed_).model_dump(mode="json")
                keyed = {k: v for k, v in opts.items() if k not in NOT_IN_KEY}
                key = hashlib.sha256(_canonical({"scenario": entry.digest, "options": keyed}).encode()
                                     ).hexdigest()[:KEY_DIGITS]
                if key in seen:  # two cells that mean the same run (e.g. paper: true and its values)
                    first = seen[key]
                    raise ScenarioError(f"grid: cells {_cell_label(first.cell)} and {_cell_label(cell)} give the "
                                        f"same runs; list one of them")
                seen[key] = run = Run(key, s, cell, seed_, opts)
                out.runs.append(run)
    return out


def _cell_label(cell: dict) -> str:
    """``algorithm=lshade, max_evaluations=4000``; a one-option grid shows the value alone."""
    if not cell:
        return "all runs"
    if len(cell) == 1:
        return _show(next(iter(cell.values())))
    return ", ".join(f"{k}={_show(v)}" for k, v in cell.items())


def _show(v) -> str:
    return _canonical(v) if isinstance(v, (dict, list)) or v is None else str(v)


# --------------------------------------------------------------------- the worker side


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
        out.update(status="failed", error=_one_line_error(exc))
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


def _one_line_error(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    text = text if len(text) <= 300 else text[:297] + "..."
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


# --------------------------------------------------------------------- rows and files


#: Measured columns of a row, in order, with their Arrow types (see :func:`plan_run`).
MEASURED = (("status", "string"), ("error", "string"), ("feasible", "bool"), ("att_s", "float64"),
            ("bound_s", "float64"), ("gap_pct", "float64"), ("evaluations", "int64"), ("wall_s", "float64"),
            ("cpu_s", "float64"), ("worker", "string"), ("plan_file", "string"))


def _grid_type(values: list) -> str:
    """Arrow type of a grid column: one plain type, else JSON text."""
    given = [v for v in values if v is not None]
    if given and all(isinstance(v, bool) for v in given):
        return "bool"
    if given and all(isinstance(v, int) and not isinstance(v, bool) for v in given):
        return "int64"
    if given and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in given):
        return "float64"
    if all(isinstance(v, str) for v in given):
        return "string"
    return "json"


def _schema(ex: Expanded):
    import pyarrow as pa

    types = {"string": pa.string(), "bool": pa.bool_(), "int64": pa.int64(), "float64": pa.float64(),
             "json": pa.string()}
    cols = [("key", "string"), ("scenario", "string"), ("scenario_file", "string"), ("seed", "int64"),
            *((name, _grid_type(values)) for name, values in ex.spec.grid.items()), ("options", "string"),
            *MEASURED]
    return pa.schema([(n, types[t]) for n, t in cols]), {n: t for n, t in cols}


def _static(ex: Expanded, run: Run, kinds: dict) -> dict:
    """The columns a row takes from the study (known before the run)."""
    row = {"key": run.key, "scenario": ex.scenarios[run.scenario].label,
           "scenario_file": ex.scenarios[run.scenario].entry, "seed": run.seed}
    for name, value in run.cell.items():
        row[name] = _canonical(value) if kinds[name] == "json" else value
    row["options"] = _canonical({**ex.spec.options, **run.cell})
    return row


def _write_run(out_dir: Path, row: dict, plan_text: str | None, schema) -> None:
    """The run's plan, then its row (a row on disk means its plan is there too)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    if plan_text is not None:
        write_text_atomic(out_dir / PLANS / f"{row['key']}.json", plan_text)
    with atomic_path(out_dir / RUNS / f"{row['key']}.parquet") as tmp:
        pq.write_table(pa.Table.from_pylist([row], schema=schema), tmp)


def _read_rows(out_dir: Path, runs: list[Run]) -> dict[str, dict]:
    """Measured columns of the runs that have a row file: key -> columns."""
    import pyarrow.parquet as pq

    got = {}
    for run in runs:
        path = out_dir / RUNS / f"{run.key}.parquet"
        if not path.exists():
            continue
        try:
            rows = pq.read_table(path).to_pylist()
        except Exception as exc:  # pyarrow raises several kinds for a damaged file
            raise ScenarioError(f"{path}: not a readable row file ({_one_line_error(exc)}); delete it to run "
                                f"that run again") from None
        if len(rows) != 1 or rows[0].get("key") != run.key:
            raise ScenarioError(f"{path}: expected one row with key {run.key}; delete it to run that run again")
        got[run.key] = {name: rows[0].get(name) for name, _ in MEASURED}
    return got


def _check_outputs(out_dir: Path) -> None:
    """Refuse an output folder, or files in it, that are not ours to write (before any run)."""
    check_output_dir(out_dir)
    for name in (RUNS, PLANS):
        check_output_dir(out_dir / name)
    if out_dir.is_dir():
        for name in (SUMMARY_MD, FIGURE_PNG, RESULTS_PARQUET):
            if (out_dir / name).exists() or (out_dir / name).is_symlink():
                check_output(out_dir / name)


# --------------------------------------------------------------------------- the study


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
    progress : True for a live bar on stderr, or a function called after each run with
        a dict (``done``, ``total``, ``failed``, ``resumed``, ``row``)

    Returns
    -------
    pandas.DataFrame, one row per run in study order (scenario, cell, seed). Its
    ``attrs`` hold ``ran`` (runs executed by this call), ``resumed`` (rows found on
    disk), ``grid`` (the grid's option names) and ``name``; :func:`summarize` gives the
    summary table.

    Raises
    ------
    ScenarioError
        Bad study, scenario, options or output folder (before any run), or a cluster
        that cannot be reached.
    """
    from .cluster import check_options, connect

    check_options(scheduler, local_workers)  # even when every run is already done
    out_dir = Path(out_dir)
    ex = expand(source)
    _check_outputs(out_dir)
    schema, kinds = _schema(ex)
    done = _read_rows(out_dir, ex.runs)
    todo = [r for r in ex.runs if r.key not in done]
    state = {"done": 0, "total": len(todo), "failed": 0, "resumed": len(done)}
    if todo:
        with connect(scheduler, local_workers) as client:
            report = _progress_bar(len(todo), len(done)) if progress is True else None  # once connected
            try:
                _run_all(client, ex, todo, out_dir, schema, kinds, done, state,
                         report.update if report is not None else progress or None)
            finally:
                if report is not None:
                    report.stop()
    elif callable(progress):
        progress({**state, "row": None})
    frame = _frame(ex, done, kinds)
    frame.attrs.update(ran=state["done"], resumed=state["resumed"], grid=list(ex.spec.grid), name=ex.spec.name)
    _write_results(out_dir, ex, frame, summarize(frame))
    return frame


def _run_all(client, ex: Expanded, todo: list[Run], out_dir: Path, schema, kinds: dict, done: dict, state: dict,
             notify) -> None:
    """Submit every run; write each one's files as it finishes, in whatever order."""
    from distributed import as_completed

    # A worker that dies mid-run has its task rescheduled by the scheduler (up to
    # distributed.scheduler.allowed-failures deaths, then KilledWorker, recorded as failed);
    # the client writes a key's row once, when its one result arrives.
    futures = {}
    for run in todo:
        fut = client.submit(plan_run, ex.scenarios[run.scenario].content, run.options,
                            key=f"swarmplan-run-{run.key}", pure=False)
        futures[fut] = run
    for fut in as_completed(futures):
        run = futures.pop(fut)
        try:
            res = fut.result()
        except Exception as exc:  # KilledWorker, or the task never started
            res = {"status": "failed", "error": _one_line_error(exc), "plan": None}
        fut.release()
        plan_text = res.pop("plan", None)
        row = {**_static(ex, run, kinds), **{name: res.get(name) for name, _ in MEASURED}}
        row["plan_file"] = f"{PLANS}/{run.key}.json" if plan_text is not None else None
        _write_run(out_dir, row, plan_text, schema)
        done[run.key] = {name: row[name] for name, _ in MEASURED}
        state["done"] += 1
        state["failed"] += row["status"] != "ok"
        if notify is not None:
            notify({**state, "row": row})


def _frame(ex: Expanded, done: dict, kinds: dict):
    """The study's rows in study order; study columns from the study, measured from disk."""
    import pandas as pd

    rows = [{**_static(ex, run, kinds), **done[run.key]} for run in ex.runs if run.key in done]
    frame = pd.DataFrame(rows, columns=[*_schema(ex)[0].names])
    for name, kind in (("feasible", "boolean"), ("evaluations", "Int64")):
        frame[name] = frame[name].astype(kind)
    return frame


def _write_results(out_dir: Path, ex: Expanded, frame, summary) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    from .report.study import study_figure
    from .report.style import PNG_DPI

    with atomic_path(out_dir / RESULTS_PARQUET) as tmp:
        pq.write_table(pa.Table.from_pandas(frame, schema=_schema(ex)[0], preserve_index=False), tmp)
    write_text_atomic(out_dir / SUMMARY_MD, summary_markdown(frame, summary))
    cells = {run.key: " · ".join(_show(v) for v in run.cell.values()) or "all runs" for run in ex.runs}
    fig = study_figure(frame, [cells[k] for k in frame["key"]])
    with atomic_path(out_dir / FIGURE_PNG) as tmp:
        fig.savefig(tmp, dpi=PNG_DPI // 2, format="png")


# ----------------------------------------------------------------------------- summary


#: Columns of :func:`summarize` after the group's scenario and grid options.
SUMMARY_COLUMNS = ("runs", "failed", "feasible_pct", "att_median_s", "att_iqr_s", "gap_median_pct", "wall_median_s")


def summarize(frame):
    """One line per cell group (scenario and grid options): how the runs went.

    ``feasible_pct`` is the share of all runs whose plan is feasible; ``att_*`` and
    ``gap_median_pct`` are over the feasible plans only (an infeasible plan's ATT breaks
    a constraint, so it is no result); ``wall_median_s`` over the runs that did not fail.
    The interquartile range is numpy's linear ``q75 - q25``.

    Returns
    -------
    pandas.DataFrame
    """
    import pandas as pd

    by = ["scenario", *frame.attrs.get("grid", [])]
    lines = []
    for keys, g in frame.groupby(by, sort=False, dropna=False):
        keys = keys if isinstance(keys, tuple) else (keys,)
        ok = g[g["status"] == "ok"]
        feas = ok[ok["feasible"].fillna(False).astype(bool)]
        att = feas["att_s"].dropna().to_numpy(dtype=float)
        gap = feas["gap_pct"].dropna().to_numpy(dtype=float)
        wall = ok["wall_s"].dropna().to_numpy(dtype=float)
        q25, q75 = np.percentile(att, [25, 75]) if att.size else (math.nan, math.nan)
        lines.append({**dict(zip(by, keys)), "runs": len(g), "failed": int((g["status"] != "ok").sum()),
                      "feasible_pct": 100.0 * len(feas) / len(g),
                      "att_median_s": float(np.median(att)) if att.size else math.nan, "att_iqr_s": q75 - q25,
                      "gap_median_pct": float(np.median(gap)) if gap.size else math.nan,
                      "wall_median_s": float(np.median(wall)) if wall.size else math.nan})
    return pd.DataFrame(lines, columns=[*by, *SUMMARY_COLUMNS])


#: Headings of the summary's columns (two lines in the terminal, one in Markdown).
_HEADINGS = {"runs": "runs", "failed": "failed", "feasible_pct": "feasible\n%", "att_median_s": "ATT s\nmedian",
             "att_iqr_s": "ATT s\nIQR", "gap_median_pct": "gap %\nmedian", "wall_median_s": "wall s\nmedian"}


def summary_rows(summary) -> tuple[list[str], list[list[str]]]:
    """Headings and formatted cells of a summary table (for Markdown and the terminal)."""
    head = [_HEADINGS.get(c, c) for c in summary.columns]
    body = []
    for rec in summary.to_dict("records"):
        line = []
        for c, v in rec.items():
            if c in ("runs", "failed"):
                line.append(str(int(v)))
            elif c in SUMMARY_COLUMNS:
                missing = v is None or (isinstance(v, float) and math.isnan(v))
                line.append("-" if missing else f"{v:.0f}" if c == "feasible_pct" else f"{v:.2f}")
            else:
                line.append(_show(v))
        body.append(line)
    return head, body


def summary_markdown(frame, summary) -> str:
    """``summary.md``: what ran, then the summary table."""
    head, body = summary_rows(summary)
    head = [h.replace("\n", " ") for h in head]
    failed = int((frame["status"] != "ok").sum())
    lines = [f"# {frame.attrs.get('name', 'study')}", "",
             f"{len(frame)} runs, {failed} failed. ATT and gap: medians over the feasible plans; "
             f"IQR = q75 - q25; wall: seconds per run on its worker.", "",
             "| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    lines += ["| " + " | ".join(cells) + " |" for cells in body]
    errors = frame.loc[frame["status"] != "ok", ["key", "error"]]
    if len(errors):
        lines += ["", "## Failed runs", ""] + [f"- `{k}`: {e}" for k, e in errors.itertuples(index=False)]
    return "\n".join(lines) + "\n"


def summary_table(frame, summary):
    """The summary as a ``rich`` table (what ``swarmplan study`` prints)."""
    from rich.table import Table

    head, body = summary_rows(summary)
    table = Table(title=f"{frame.attrs.get('name', 'study')}: {len(frame)} runs")
    for h in head:
        label = h not in _HEADINGS.values()  # scenario and grid values may fold; numbers never
        table.add_column(h, justify="left" if label else "right", no_wrap=not label, overflow="fold")
    for cells in body:
        table.add_row(*cells)
    return table


class _progress_bar:
    """Live bar on stderr: runs done of those to run, failures, time left."""

    def __init__(self, total: int, resumed: int):
        from rich.console import Console
        from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn,
                                   TimeRemainingColumn)

        self.bar = Progress(TextColumn("runs"), MofNCompleteColumn(), BarColumn(), TextColumn("{task.fields[info]}"),
                            TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(),
                            console=Console(stderr=True))
        self.resumed = resumed
        self.task = self.bar.add_task("study", total=total, info=self._info(0))
        self.bar.start()

    def _info(self, failed: int) -> str:
        said = [f"{failed} failed"]
        if self.resumed:
            said.append(f"{self.resumed} resumed")
        return ", ".join(said)

    def update(self, s: dict) -> None:
        self.bar.update(self.task, completed=s["done"], info=self._info(s["failed"]))

    def stop(self) -> None:
        self.bar.stop()


# ``swarmplan.study(...)`` runs a study; ``swarmplan.study.summarize`` etc. stay reachable.
from ._callable import make_callable  # noqa: E402

make_callable(__name__, "swarmplan.study:study")
