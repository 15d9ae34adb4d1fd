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


def study_figure(frame, cells: list[str]) -> Figure:
    """ATT of every run: one panel per scenario, one row per cell.

    Feasible plans: a box (quartiles, whiskers to 1.5 IQR) and their points;
    infeasible plans: red crosses (their ATT breaks a constraint); failed runs have
    no ATT and are counted at the right.  The dashed line is the scenario's ATT
    lower bound.  Cells run top to bottom, so long labels stay horizontal.

    Parameters
    ----------
    frame : pandas.DataFrame of :func:`swarmplan.study.study` (``attrs["grid"]`` names
        the grid's options)
    cells : the cell of each row, as labelled on the axis (e.g. ``"lshade · 2000"``)
    """
    grid = list(frame.attrs.get("grid", []))
    labels = np.array(cells, dtype=object)
    cells = list(dict.fromkeys(cells))
    scenarios = list(dict.fromkeys(frame["scenario"]))
    heights = [0.9 + 0.42 * len(cells)] * len(scenarios)
    fig = Figure(figsize=(8.5, 1.0 + sum(heights)), layout="constrained")
    axes = fig.subplots(len(scenarios), 1, squeeze=False, height_ratios=heights)[:, 0]
    rng = np.random.default_rng(0)  # jitter only: the points' vertical spread
    status = frame["status"].to_numpy()
    feasible = frame["feasible"].fillna(False).to_numpy(dtype=bool)
    att = frame["att_s"].to_numpy(dtype=float, na_value=math.nan)
    for ax, name in zip(axes, scenarios):
        in_sc = (frame["scenario"] == name).to_numpy()
        for y, cell in enumerate(cells):
            sel = in_sc & (labels == cell)
            ok = sel & (status == "ok")
            good = att[ok & feasible]
            bad = att[ok & ~feasible & np.isfinite(att)]
            if good.size:
                ax.boxplot(good, positions=[y], widths=0.5, orientation="horizontal", showfliers=False,
                           medianprops={"color": "k"}, boxprops={"color": FEASIBLE_COLOR},
                           whiskerprops={"color": FEASIBLE_COLOR}, capprops={"color": FEASIBLE_COLOR})
                ax.plot(good, y + rng.uniform(-0.15, 0.15, good.size), "o", color=FEASIBLE_COLOR, alpha=0.7,
                        markersize=5, gid=f"att:{name}:{cell}")
            if bad.size:
                ax.plot(bad, y + rng.uniform(-0.15, 0.15, bad.size), "x", color=INFEASIBLE_COLOR, markersize=6,
                        gid=f"infeasible:{name}:{cell}")
            n_failed = int((sel & (status != "ok")).sum())
            counts = f"{int((ok & feasible).sum())}/{int(sel.sum())} feasible" + (
                f", {n_failed} failed" if n_failed else "")
            ax.text(1.01, y, counts, transform=ax.get_yaxis_transform(), va="center", fontsize=8)
        bounds = frame.loc[in_sc, "bound_s"].dropna()
        if len(bounds):
            ax.axvline(float(bounds.iloc[0]), color=BOUND_COLOR, linestyle="--", linewidth=1.0, gid=f"bound:{name}")
        ax.set_yticks(range(len(cells)), cells, fontsize=8)
        ax.set_ylim(len(cells) - 0.5, -0.5)  # the first cell on top
        ax.set_title(name, fontsize=10, loc="left")
        ax.set_xlabel("ATT (s)", fontsize=9)
        ax.grid(True, axis="x", color="0.9", linewidth=0.6)
    handles = [Line2D([], [], marker="o", color=FEASIBLE_COLOR, linestyle="none", label="feasible plan"),
               Line2D([], [], marker="x", color=INFEASIBLE_COLOR, linestyle="none", label="infeasible plan"),
               Line2D([], [], color=BOUND_COLOR, linestyle="--", label="ATT lower bound")]
    fig.legend(handles=handles, loc="outside lower center", ncols=3, fontsize=8, frameon=False)
    title = frame.attrs.get("name", "study")
    per = " · ".join(grid) or "run"
    fig.suptitle(f"{title}\nATT per {per} and scenario ({len(frame)} runs)", fontsize=11)
    return fig
