"""A flight against its plan: flown and planned tracks, and passing times per waypoint.

Built with ``matplotlib.figure.Figure`` (no pyplot state), like the plan figures.
``flown.csv`` has one row per vehicle and route point (:class:`swarmplan.fly.flown.Comparison`).
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from swarmplan.files import atomic_path, write_text_atomic

from .style import PNG_DPI

FLOWN_FILES = ("flown.png", "flown.csv")
_COLUMNS = ("id", "k", "planned_s", "model_s", "flown_s", "late_s", "vs_model_s")


def flown_figure(result, crafts, tracks) -> Figure:
    """Left: planned routes (dashed) and flown tracks, local metres. Right: lateness at each
    waypoint against the plan (solid) and against the timing model (dotted)."""
    fig = Figure(figsize=(13, 6))
    ax, at = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.3, 1]})
    for n, c in enumerate(crafts):
        color = f"C{n % 10}"
        ax.plot(*c.route.xy.T, "--", color=color, lw=1, alpha=0.7)
        tr = tracks.get(c.id)
        if tr is not None and len(tr.xy):
            ax.plot(*tr.xy.T, "-", color=color, lw=1.5, label=c.id)
        rows = [r for r in result.waypoints if r["id"] == c.id]
        k = [r["k"] for r in rows]
        at.plot(k, [r["late_s"] for r in rows], "o-", color=color, label=f"{c.id} vs plan")
        at.plot(k, [r["vs_model_s"] for r in rows], "x:", color=color)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("planned (dashed) and flown tracks")
    ax.legend(fontsize=8)
    at.axhline(0, color="k", lw=0.5)
    at.set_xlabel("route point (0 = departure)")
    at.set_ylabel("flown - planned (s); dotted: flown - timing model")
    at.set_title("passing times")
    at.legend(fontsize=8)
    fig.tight_layout()
    return fig


def flown_csv(result) -> str:
    """``flown.csv``: one row per vehicle and route point (seconds to 0.01)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(_COLUMNS)
    for r in result.waypoints:
        w.writerow([r["id"], r["k"], *("" if np.isnan(r[c]) else f"{r[c]:.2f}" for c in _COLUMNS[2:])])
    return buf.getvalue()


def write_flown(result, crafts, tracks, folder: Path) -> list[Path]:
    """Write :data:`FLOWN_FILES` into ``folder``."""
    folder = Path(folder)
    fig = flown_figure(result, crafts, tracks)
    with atomic_path(folder / FLOWN_FILES[0]) as tmp:
        fig.savefig(tmp, dpi=PNG_DPI, format="png")
    return [folder / FLOWN_FILES[0], write_text_atomic(folder / FLOWN_FILES[1], flown_csv(result))]
