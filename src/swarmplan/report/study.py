"""The picture of a study (``study.png``): ATT per method and scenario.

Built with ``matplotlib.figure.Figure`` (no pyplot state), like the plan figures.
Artists carry a ``gid``: ``att:<scenario>:<cell>`` (the feasible runs' points),
``infeasible:<scenario>:<cell>``, ``bound:<scenario>``.
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

#: Marker colours: feasible runs, infeasible runs, the ATT lower bound.
FEASIBLE_COLOR, INFEASIBLE_COLOR, BOUND_COLOR = "#1565c0", "#c62828", "0.35"


def _cell_labels(frame, grid: list[str]) -> list[str]:
    """One label per row: its grid values (the value alone for a one-option grid)."""
    if not grid:
        return ["all runs"] * len(frame)
    if len(grid) == 1:
        return [str(v) for v in frame[grid[0]]]
    return [", ".join(f"{k}={v}" for k, v in zip(grid, vals)) for vals in frame[grid].itertuples(index=False)]


def study_figure(frame) -> Figure:
    """ATT of every run, one panel per scenario, one column per cell.

    Feasible plans: a box (quartiles, whiskers to 1.5 IQR) and their points;
    infeasible plans: red crosses (their ATT breaks a constraint); failed runs have
    no ATT and are counted under the axis.  The dashed line is the scenario's ATT
    lower bound.

    Parameters
    ----------
    frame : pandas.DataFrame of :func:`swarmplan.study.study` (``attrs["grid"]`` names
        the grid's options)
    """
    grid = list(frame.attrs.get("grid", []))
    labels = np.array(_cell_labels(frame, grid), dtype=object)
    cells = list(dict.fromkeys(labels))
    scenarios = list(dict.fromkeys(frame["scenario"]))
    width = max(4.0, 1.1 + 0.9 * len(cells))
    fig = Figure(figsize=(min(width * len(scenarios), 16.0), 4.6), layout="constrained")
    axes = fig.subplots(1, len(scenarios), squeeze=False)[0]
    rng = np.random.default_rng(0)  # jitter only: the points' horizontal spread
    status = frame["status"].to_numpy()
    feasible = frame["feasible"].fillna(False).to_numpy(dtype=bool)
    att = frame["att_s"].to_numpy(dtype=float, na_value=math.nan)
    for ax, name in zip(axes, scenarios):
        in_sc = (frame["scenario"] == name).to_numpy()
        ticks = []
        for x, cell in enumerate(cells):
            sel = in_sc & (labels == cell)
            ok = sel & (status == "ok")
            good = att[ok & feasible]
            bad = att[ok & ~feasible & np.isfinite(att)]
            if good.size:
                ax.boxplot(good, positions=[x], widths=0.5, showfliers=False, medianprops={"color": "k"},
                           boxprops={"color": FEASIBLE_COLOR}, whiskerprops={"color": FEASIBLE_COLOR},
                           capprops={"color": FEASIBLE_COLOR})
                ax.plot(x + rng.uniform(-0.12, 0.12, good.size), good, "o", color=FEASIBLE_COLOR, alpha=0.7,
                        markersize=5, gid=f"att:{name}:{cell}")
            if bad.size:
                ax.plot(x + rng.uniform(-0.12, 0.12, bad.size), bad, "x", color=INFEASIBLE_COLOR, markersize=6,
                        gid=f"infeasible:{name}:{cell}")
            n_failed = int((sel & (status != "ok")).sum())
            counts = f"{int((ok & feasible).sum())}/{int(sel.sum())} feasible"
            ticks.append(f"{cell}\n{counts}" + (f"\n{n_failed} failed" if n_failed else ""))
        bounds = frame.loc[in_sc, "bound_s"].dropna()
        if len(bounds):
            ax.axhline(float(bounds.iloc[0]), color=BOUND_COLOR, linestyle="--", linewidth=1.0, gid=f"bound:{name}")
        ax.set_xticks(range(len(cells)), ticks, fontsize=8, rotation=0 if len(cells) <= 4 else 30,
                      ha="center" if len(cells) <= 4 else "right")
        ax.set_xlim(-0.6, len(cells) - 0.4)
        ax.set_title(name, fontsize=10)
        ax.set_ylabel("ATT (s)")
        ax.grid(True, axis="y", color="0.9", linewidth=0.6)
    handles = [Line2D([], [], marker="o", color=FEASIBLE_COLOR, linestyle="none", label="feasible plan"),
               Line2D([], [], marker="x", color=INFEASIBLE_COLOR, linestyle="none", label="infeasible plan"),
               Line2D([], [], color=BOUND_COLOR, linestyle="--", label="ATT lower bound")]
    fig.legend(handles=handles, loc="outside lower center", ncols=3, fontsize=8, frameon=False)
    title = frame.attrs.get("name", "study")
    fig.suptitle(f"{title}: ATT per {' / '.join(grid) or 'run'} and scenario ({len(frame)} runs)", fontsize=11)
    return fig
