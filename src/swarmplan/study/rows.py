"""A study's files: one Parquet row and one plan per run, and the study's results.

The key names a run's files: ``DIR/runs/<key>.parquet`` (its row) and
``DIR/plans/<key>.json`` (its plan).  The client writes both, atomically, as each run
finishes (the plan first: a row on disk means its plan is there too).
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

from ..errors import ScenarioError
from ..files import atomic_path, check_output, check_output_dir, write_text_atomic
from .expansion import Expanded, Run, show
from .progress import REPORT_EVERY
from .spec import canonical
from .summary import summary_markdown
from .worker import one_line_error

#: Folders and files of a study's output directory.
RUNS, PLANS = "runs", "plans"
SUMMARY_MD, FIGURE_PNG, RESULTS_PARQUET = "summary.md", "study.png", "results.parquet"


#: Measured columns of a row, in order, with their Arrow types (see :func:`plan_run`).
MEASURED = (("status", "string"), ("error", "string"), ("feasible", "bool"), ("att_s", "float64"),
            ("bound_s", "float64"), ("gap_pct", "float64"), ("evaluations", "int64"), ("wall_s", "float64"),
            ("cpu_s", "float64"), ("worker", "string"), ("plan_file", "string"))


def grid_type(values: list) -> str:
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


def row_schema(ex: Expanded):
    """The Arrow schema of a row, and the kind of each column (name -> type name)."""
    import pyarrow as pa

    types = {"string": pa.string(), "bool": pa.bool_(), "int64": pa.int64(), "float64": pa.float64(),
             "json": pa.string()}
    cols = [("key", "string"), ("scenario", "string"), ("scenario_file", "string"), ("seed", "int64"),
            *((name, grid_type(values)) for name, values in ex.spec.grid.items()), ("options", "string"),
            *MEASURED]
    return pa.schema([(n, types[t]) for n, t in cols]), {n: t for n, t in cols}


def static_columns(ex: Expanded, run: Run, kinds: dict) -> dict:
    """The columns a row takes from the study (known before the run)."""
    row = {"key": run.key, "scenario": ex.scenarios[run.scenario].label,
           "scenario_file": ex.scenarios[run.scenario].entry, "seed": run.seed}
    for name, value in run.cell.items():
        row[name] = canonical(value) if kinds[name] == "json" else value
    row["options"] = canonical({**ex.spec.options, **run.cell})
    return row


def write_run(out_dir: Path, row: dict, plan_text: str | None, schema) -> None:
    """The run's plan, then its row (a row on disk means its plan is there too)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    if plan_text is not None:
        write_text_atomic(out_dir / PLANS / f"{row['key']}.json", plan_text)
    with atomic_path(out_dir / RUNS / f"{row['key']}.parquet") as tmp:
        pq.write_table(pa.Table.from_pylist([row], schema=schema), tmp)


def read_rows(out_dir: Path, runs: list[Run], progress: Callable[[int, int], None] | None = None) -> dict[str, dict]:
    """Measured columns of the runs that have a row file: key -> columns.  ``progress``
    is called with (runs looked up, runs) as :func:`~swarmplan.study.expansion.expand`
    calls it."""
    import pyarrow.parquet as pq

    got = {}
    for k, run in enumerate(runs):
        if progress is not None and k and k % REPORT_EVERY == 0:
            progress(k, len(runs))
        path = out_dir / RUNS / f"{run.key}.parquet"
        if not path.exists():
            continue
        try:
            rows = pq.read_table(path).to_pylist()
        except Exception as exc:  # pyarrow raises several kinds for a damaged file
            raise ScenarioError(f"{path}: not a readable row file ({one_line_error(exc)}); delete it to run "
                                f"that run again") from None
        if len(rows) != 1 or rows[0].get("key") != run.key:
            raise ScenarioError(f"{path}: expected one row with key {run.key}; delete it to run that run again")
        got[run.key] = {name: rows[0].get(name) for name, _ in MEASURED}
    if progress is not None:
        progress(len(runs), len(runs))
    return got


def check_outputs(out_dir: Path) -> None:
    """Refuse an output folder, or files in it, that are not ours to write (before any run)."""
    check_output_dir(out_dir)
    for name in (RUNS, PLANS):
        check_output_dir(out_dir / name)
    if out_dir.is_dir():
        for name in (SUMMARY_MD, FIGURE_PNG, RESULTS_PARQUET):
            if (out_dir / name).exists() or (out_dir / name).is_symlink():
                check_output(out_dir / name)


def frame_of(ex: Expanded, done: dict, kinds: dict):
    """The study's rows in study order; study columns from the study, measured from disk."""
    import pandas as pd

    rows = [{**static_columns(ex, run, kinds), **done[run.key]} for run in ex.runs if run.key in done]
    frame = pd.DataFrame(rows, columns=[*row_schema(ex)[0].names])
    for name, kind in (("feasible", "boolean"), ("evaluations", "Int64")):
        frame[name] = frame[name].astype(kind)
    return frame


def write_results(out_dir: Path, ex: Expanded, frame, summary) -> None:
    """``results.parquet``, ``summary.md`` and ``study.png``, each atomically."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from ..report.study import study_figure
    from ..report.style import PNG_DPI

    with atomic_path(out_dir / RESULTS_PARQUET) as tmp:
        pq.write_table(pa.Table.from_pandas(frame, schema=row_schema(ex)[0], preserve_index=False), tmp)
    write_text_atomic(out_dir / SUMMARY_MD, summary_markdown(frame, summary))
    cells = {run.key: " · ".join(show(v) for v in run.cell.values()) or "all runs" for run in ex.runs}
    fig = study_figure(frame, [cells[k] for k in frame["key"]])
    with atomic_path(out_dir / FIGURE_PNG) as tmp:
        fig.savefig(tmp, dpi=PNG_DPI // 2, format="png")
