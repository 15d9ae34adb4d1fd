"""The summary of a study: one line per cell group, as Markdown and as a terminal table."""

from __future__ import annotations

import math

import numpy as np

from .expansion import show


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
                line.append(show(v))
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
