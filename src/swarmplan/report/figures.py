"""The paper's Figures 5-9 for one plan, as matplotlib ``Figure`` objects.

Figures are built with ``matplotlib.figure.Figure`` directly (no pyplot), so
building them touches no global state and tests can inspect the artists.
Artists that tests and callers may look for carry a ``gid``:

- map: ``path:<id>``, ``flown:<id>``, ``start:<id>``, ``finish:<id>``,
  ``keep_in:<domain>``, ``keep_out:<domain>:<k>``;
- convergence: ``best_fitness``, ``best_att``, ``first_feasible``;
- time sequence: ``row:<id>``;
- distances: ``min_distance:<domain>``, ``safety:<domain>``,
  ``max_distance:<a>-<b>``, ``range:<a>-<b>``.
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib import patheffects
from matplotlib.axes import Axes
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Polygon

from . import style
from .data import ReportData

#: White halo behind text drawn over paths, so labels stay readable.
HALO = [patheffects.withStroke(linewidth=2.5, foreground="white")]


# --------------------------------------------------------------------------- map


def fence_patch(fence: dict, **kw) -> Polygon | Circle | None:
    """A matplotlib patch for one fence of the scenario contract (metres).

    Parameters
    ----------
    fence : dict
        ``{"type": "polygon", "points": [[x, y], ...]}`` or
        ``{"type": "circle", "center": [x, y], "radius": r}``.
    """
    if fence.get("type") == "circle":
        return Circle(tuple(fence["center"]), float(fence["radius"]), **kw)
    if "points" in fence:
        return Polygon(np.asarray(fence["points"], dtype=float), closed=True, **kw)
    return None


def outline_fence(fence: dict) -> dict | None:
    """The fence as written, before its margin (:mod:`swarmplan.io.margins`); None if it has none."""
    if fence.get("outline_radius") is not None:
        return {**fence, "radius": fence["outline_radius"]}
    if fence.get("outline") is not None:
        return {**fence, "points": fence["outline"]}
    return None


def draw_fences(ax: Axes, data: ReportData, *, labels: bool = True) -> None:
    """Draw every domain's keep-in and keep-out fences on ``ax``.

    Keep-in fences are unfilled black lines (dotted for air, dash-dot for sea),
    keep-out fences are solid lines with a light fill in the domain colour
    (red air, blue sea), following the paper's Fig. 5. A fence with a margin is
    drawn as checked (with the margin); the fence as written is a faint grey line.
    """
    said = False
    for dom in data.domains:
        spec = data.scenario.get("domains", {}).get(dom) or {}
        for fence in [spec.get("keep_in") or {}] + list(spec.get("keep_out", []) or []):
            outline = outline_fence(fence)
            patch = None if outline is None else fence_patch(
                outline, fill=False, edgecolor="0.55", linewidth=0.7, linestyle="-", zorder=0.9,
                label="fence as written (checked with its margin)" if labels and not said else None)
            if patch is not None:
                patch.set_gid(f"outline:{dom}")
                ax.add_patch(patch)
                said = True
    for dom in data.domains:
        spec = data.scenario.get("domains", {}).get(dom)
        if not spec:
            continue
        name = style.domain_label(data.kind(dom))
        colour = style.fence_color(data.kind(dom))
        if spec.get("keep_in"):
            patch = fence_patch(spec["keep_in"], fill=False, edgecolor="k", linewidth=1.4,
                                linestyle=style.keep_in_style(data.kind(dom)), zorder=1,
                                label=f"{dom} keep-in ({name})" if labels else None)
            if patch is not None:
                patch.set_gid(f"keep_in:{dom}")
                ax.add_patch(patch)
        for k, fence in enumerate(spec.get("keep_out", []) or []):
            patch = fence_patch(fence, facecolor=to_rgba(colour, 0.12), edgecolor=colour,
                                linewidth=1.6, zorder=1,
                                label=f"{dom} keep-out ({name})" if labels and k == 0 else None)
            if patch is not None:
                patch.set_gid(f"keep_out:{dom}:{k}")
                ax.add_patch(patch)


def draw_paths(ax: Axes, data: ReportData, colours: dict[str, str], *,
               labels: bool = True, alpha: float = 1.0) -> list[Line2D]:
    """Draw every platform's path, waypoints, start and finish on ``ax``.

    Returns
    -------
    list of Line2D, one per platform (the planned paths, gid ``path:<id>``).
    """
    lines = []
    for p in data.platforms:
        c = colours[p.id]
        interior = list(range(1, len(p.path) - 1))
        kind = style.domain_label(p.kind)
        (line,) = ax.plot(p.path[:, 0], p.path[:, 1], color=c, linestyle=style.path_style(p.kind),
                          linewidth=1.8, marker=style.waypoint_marker(p.kind), markevery=interior,
                          markersize=6, markerfacecolor="white", markeredgewidth=1.4,
                          alpha=alpha, zorder=3, label=f"{p.id} ({kind})" if labels else None,
                          gid=f"path:{p.id}")
        lines.append(line)
        if p.flown_path is not None:
            ax.plot(p.flown_path[:, 0], p.flown_path[:, 1], color=c, linewidth=0.7,
                    alpha=0.9 * alpha, zorder=2, gid=f"flown:{p.id}")
        ax.plot(*p.path[0], marker="o", color=c, markersize=7, markeredgecolor="k",
                linestyle="none", zorder=4, alpha=alpha, gid=f"start:{p.id}")
        ax.plot(*p.path[-1], marker="s", color=c, markersize=7, markeredgecolor="k",
                linestyle="none", zorder=4, alpha=alpha, gid=f"finish:{p.id}")
        if labels:
            ax.annotate(p.id, p.path[0], xytext=(-6, 0), textcoords="offset points", ha="right",
                        va="center", fontsize=9, fontweight="bold", color=c, path_effects=HALO,
                        zorder=5)
            ax.annotate(p.id, p.path[-1], xytext=(6, 0), textcoords="offset points", ha="left",
                        va="center", fontsize=7.5, color=c, path_effects=HALO, zorder=5)
    return lines


def setup_map_axes(ax: Axes, data: ReportData, margin_m: float = 600.0) -> None:
    """Equal scale, km ticks and limits that hold every fence and path."""
    pts = [p.path for p in data.platforms]
    for spec in data.scenario.get("domains", {}).values():
        for fence in [spec.get("keep_in")] + list(spec.get("keep_out", []) or []):
            if fence and "points" in fence:
                pts.append(np.asarray(fence["points"], dtype=float))
            elif fence and fence.get("type") == "circle":
                cx, cy = fence["center"]
                r = float(fence["radius"])
                pts.append(np.array([[cx - r, cy - r], [cx + r, cy + r]]))
    allp = np.concatenate(pts)
    lo, hi = allp.min(axis=0) - margin_m, allp.max(axis=0) + margin_m
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal", adjustable="box")
    ax.xaxis.set_major_formatter(style.km_formatter())
    ax.yaxis.set_major_formatter(style.km_formatter())
    ax.set_xlabel("x east (km)")
    ax.set_ylabel("y north (km)")
    ax.grid(True, color="0.9", linewidth=0.6)
    ax.set_axisbelow(True)


def _marker_legend_handles() -> list[Line2D]:
    """Legend entries for start / waypoint / finish markers (colour-neutral)."""
    kw = dict(linestyle="none", markeredgecolor="k", color="0.75", markersize=7)
    return [Line2D([], [], marker="o", label="start", **kw),
            Line2D([], [], marker="^", markerfacecolor="white", label="UAV waypoint", **kw),
            Line2D([], [], marker="o", markerfacecolor="white", label="USV waypoint", **kw),
            Line2D([], [], marker="s", label="finish", **kw)]


def plan_summary(data: ReportData) -> str:
    """One-line summary of the plan: feasibility and ATT."""
    plan = data.plan
    att = plan.get("att_s")
    feas = plan.get("feasible")
    parts = [str(plan.get("scenario", data.scenario.get("name", "")))]
    if feas is not None:
        parts.append("feasible" if feas else "NOT feasible")
    if att is not None:
        parts.append(f"ATT {att:.1f} s")
    return ", ".join(p for p in parts if p)


def map_figure(data: ReportData) -> Figure:
    """Paper Fig. 5: fences of both domains and every planned path.

    Returns
    -------
    Figure with one map axes (equal aspect, km ticks) and a legend listing
    the fences, every platform id and the start/waypoint/finish markers.
    """
    fig = Figure(figsize=(9.5, 7.2), layout="constrained")
    ax = fig.add_subplot()
    colours = style.platform_colors(data.ids, [p.kind for p in data.platforms])
    draw_fences(ax, data)
    draw_paths(ax, data, colours)
    setup_map_axes(ax, data)
    handles, _ = ax.get_legend_handles_labels()
    handles += [h for h in _marker_legend_handles()
                if "waypoint" not in h.get_label()
                or h.get_label().split()[0] in {style.domain_label(p.kind) for p in data.platforms}]
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8.5,
              frameon=False, borderaxespad=0.0)
    ax.set_title(f"Planned paths of the USV/UAV swarm ({plan_summary(data)})", fontsize=11)
    return fig


# ------------------------------------------------------------------- convergence


def first_feasible_generation(history: dict) -> int | None:
    """Generation (index into the history lists) where a feasible plan first appeared."""
    g = history.get("first_feasible_generation")
    if g is not None:
        return int(g)
    for key in ("best_att", "feasible_fraction"):
        for k, v in enumerate(history.get(key) or []):
            if v is not None and v > 0:
                return k
    return None


def _finite(values: list) -> np.ndarray:
    """History list as floats, None -> NaN."""
    return np.array([np.nan if v is None else float(v) for v in values], dtype=float)


def convergence_figure(data: ReportData) -> Figure:
    """Paper Fig. 6: best fitness per generation (log scale) and best feasible ATT.

    The top axes show the best fitness (the paper's eq. 18) and the ATT of the best
    feasible candidate against the generation, with a marker where the first
    feasible plan appeared; the bottom axes show the feasible fraction of the
    population when the history has it.
    """
    hist = data.plan.get("history") or {}
    best = _finite(hist.get("best_fitness") or [])
    att = _finite(hist.get("best_att") or [])
    frac = _finite(hist.get("feasible_fraction") or [])
    fig = Figure(figsize=(8.0, 5.6), layout="constrained")
    if frac.size:
        ax, axf = fig.subplots(2, 1, sharex=True, height_ratios=[3, 1])
    else:
        ax, axf = fig.add_subplot(), None
    # The x axis counts evaluations, as the progress bar and the plan's budget do
    # (generations differ in size between solvers); plans without them fall back.
    nfev = _finite(hist.get("nfev") or [])
    by_evals = nfev.size == best.size and best.size > 0
    gens = nfev if by_evals else np.arange(best.size)
    penalty = data.plan.get("penalty", "feasibility")
    compared = "eq. 18 penalty" if penalty == "paper" else "graded violations, feasibility rules"
    ax.plot(gens, best, color="#263238", linewidth=1.8, label=f"best fitness (eq. 18); search compared {compared}",
            gid="best_fitness")
    if att.size and np.isfinite(att).any():
        # Once feasible, fitness equals ATT: a wide dashed line keeps both visible.
        ax.plot(gens[:att.size], att, color="#43a047", linewidth=2.6, linestyle=(0, (4, 3)),
                label="ATT of best feasible plan (s)", gid="best_att", zorder=3)
    ax.set_yscale("log")
    ax.set_ylabel("fitness / ATT (s)")
    ax.grid(True, which="both", color="0.9", linewidth=0.6)
    g0 = first_feasible_generation(hist)
    if g0 is not None and g0 < best.size:
        ax.axvline(gens[g0], color="#ef6c00", linestyle=":", linewidth=1.2)
        where = f"{int(gens[g0]):,} evaluations" if by_evals else f"generation {g0}"
        ax.plot([gens[g0]], [best[g0]], marker="*", markersize=14, color="#ef6c00", markeredgecolor="k",
                linestyle="none", label=f"first feasible plan ({where})", gid="first_feasible")
    if best.size and np.isfinite(best[-1]):
        text = f"final fitness {best[-1]:.1f}"
        if att.size and np.isfinite(att[-1]):
            text += f"\nATT {att[-1]:.1f} s"
        ax.annotate(text, (gens[-1], best[-1]), xytext=(-8, 28), textcoords="offset points",
                    ha="right", fontsize=9, arrowprops=dict(arrowstyle="-", color="0.5"))
    ax.legend(loc="upper right", fontsize=9)
    ax.set_title(f"Optimization process ({plan_summary(data)})", fontsize=11)
    last = axf if axf is not None else ax
    if axf is not None:
        axf.fill_between(gens[:frac.size], 0, frac, color="#90a4ae", step="mid", gid="feasible_fraction")
        axf.set_ylim(0, 1.02)
        axf.set_ylabel("feasible\nfraction")
        axf.grid(True, color="0.9", linewidth=0.6)
    last.set_xlabel("evaluations" if by_evals else "generation")
    last.set_xlim(0, max(gens[-1] if best.size else 1, 1))
    return fig


# ------------------------------------------------------------------ time sequence


def time_sequence_figure(data: ReportData) -> Figure:
    """Paper Fig. 7: departure (circle) and arrival (square) of every platform.

    One row per platform, the first platform at the top, on a shared time axis;
    the waiting time before departure is a thin dotted line.
    """
    n = len(data.platforms)
    fig = Figure(figsize=(8.0, 1.2 + 0.5 * n), layout="constrained")
    ax = fig.add_subplot()
    colours = style.platform_colors(data.ids, [p.kind for p in data.platforms])
    for row, p in enumerate(data.platforms):
        c = colours[p.id]
        ax.plot([0, p.departure_s], [row, row], color="0.6", linestyle=":", linewidth=1.0)
        ax.plot([p.departure_s, p.arrival_s], [row, row], color=c, linewidth=3.0,
                linestyle=style.path_style(p.kind), solid_capstyle="butt", gid=f"row:{p.id}")
        ax.plot(p.departure_s, row, marker="o", markersize=8, color=c, markeredgecolor="k", linestyle="none")
        ax.plot(p.arrival_s, row, marker="s", markersize=8, color=c, markeredgecolor="k", linestyle="none")
        ax.annotate(f"{p.departure_s:.1f} s", (p.departure_s, row), xytext=(0, 7),
                    textcoords="offset points", ha="center", fontsize=8, path_effects=HALO)
    ax.set_yticks(range(n), [f"{p.id} ({style.domain_label(p.kind)})" for p in data.platforms])
    arrival = max(p.arrival_s for p in data.platforms)
    ax.axvline(arrival, color="0.4", linewidth=0.8, linestyle="--")
    ax.annotate(f"common arrival {arrival:.1f} s", (arrival, n - 0.4), xytext=(-4, 4),
                textcoords="offset points", ha="right", va="bottom", fontsize=8, color="0.3")
    ax.set_ylim(n - 0.4, -1.5)  # inverted: first platform on top, room for the legend
    ax.set_xlim(0, data.mission_time_s * 1.04)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("platform")
    ax.grid(True, axis="x", color="0.9", linewidth=0.6)
    ax.legend(handles=[Line2D([], [], marker="o", color="0.7", markeredgecolor="k", linestyle="none",
                              label="departure"),
                       Line2D([], [], marker="s", color="0.7", markeredgecolor="k", linestyle="none",
                              label="arrival")],
              loc="upper right", fontsize=9, ncols=2)
    ax.set_title(f"Time sequence of the swarm ({plan_summary(data)})", fontsize=11)
    return fig


# ---------------------------------------------------------------------- distances


def _reference_line(ax: Axes, y: float, colour: str, label: str, gid: str) -> None:
    """Horizontal limit line (safety distance or link range)."""
    ax.axhline(y, color=colour, linestyle=(0, (2, 2)), linewidth=1.3, label=label, gid=gid)


def _mark_extreme(ax: Axes, t: np.ndarray, curve: np.ndarray, which: str, fmt) -> None:
    """Mark and label the curve's minimum or maximum."""
    k = int(np.argmin(curve) if which == "min" else np.argmax(curve))
    ax.plot(t[k], curve[k], marker="v" if which == "min" else "^", color="k", markersize=6,
            linestyle="none")
    ax.annotate(f"{which} {fmt(curve[k])} at t={t[k]:.0f} s", (t[k], curve[k]),
                xytext=(6, 6 if which == "max" else -12), textcoords="offset points", fontsize=8,
                path_effects=HALO)


def min_distance_figure(data: ReportData) -> Figure:
    """Paper Fig. 8: minimum distance between same-domain platforms over time.

    One axes per domain with two or more platforms: the smallest distance over
    that domain's pairs (solid) and the safety distance (dashed), in metres.
    """
    doms = [d for d in data.domains if data.min_distance(d) is not None]
    fig = Figure(figsize=(8.0, 1.0 + 2.6 * max(len(doms), 1)), layout="constrained")
    axes = fig.subplots(max(len(doms), 1), 1, sharex=True, squeeze=False)[:, 0]
    for ax, dom in zip(axes, doms):
        curve, safe = data.min_distance(dom)
        name = style.domain_label(data.kind(dom))
        colour = style.category_color(data.kind_pair((dom, dom)))
        ax.plot(data.times, curve, color=colour, linewidth=1.6, label=f"min {name}-{name} distance",
                gid=f"min_distance:{dom}")
        for k, s in enumerate(safe):
            _reference_line(ax, s, "k", f"safety distance {s:.0f} m",
                            f"safety:{dom}" if k == 0 else f"safety:{dom}:{k}")
        _mark_extreme(ax, data.times, curve, "min", lambda v: f"{v:.0f} m")
        ax.set_ylim(0, max(curve.max(), max(safe, default=0)) * 1.1)
        ax.set_ylabel(f"{name}-{name} (m)")
        ax.grid(True, color="0.9", linewidth=0.6)
        ax.legend(loc="upper right", fontsize=8.5)
    axes[-1].set_xlabel("time (s)")
    axes[-1].set_xlim(0, data.mission_time_s)
    axes[0].set_title("Minimum distance between same-domain platforms", fontsize=11)
    return fig


def max_distance_figure(data: ReportData) -> Figure:
    """Paper Fig. 9: maximum distance over time per pair category, with link ranges.

    Solid lines: largest distance over the pairs of a category that need a
    link (UAV-UAV, USV-USV, UAV-USV); dotted lines in the same colour: the link
    ranges.  Distances are in metres, shown in km.
    """
    fig = Figure(figsize=(8.0, 4.6), layout="constrained")
    ax = fig.add_subplot()
    cats = data.categories()
    top = 0.0
    for cat in cats:
        res = data.max_distance(cat)
        if res is None:
            continue
        curve, ranges = res
        colour = style.category_color(data.kind_pair(cat))
        name = style.pair_category_label(data.kind_pair(cat))
        key = "-".join(cat)
        ax.plot(data.times, curve, color=colour, linewidth=1.7, label=f"max {name} distance",
                gid=f"max_distance:{key}")
        for k, r in enumerate(ranges):
            _reference_line(ax, r, colour, f"{name} link range {r / 1000:g} km",
                            f"range:{key}" if k == 0 else f"range:{key}:{k}")
        top = max(top, curve.max(), max(ranges))
    ax.set_ylim(0, math.ceil(top * 1.12 / 1000.0) * 1000.0 if top else 1.0)
    ax.yaxis.set_major_formatter(style.km_formatter())
    ax.set_ylabel("distance (km)")
    ax.set_xlabel("time (s)")
    ax.set_xlim(0, data.mission_time_s)
    ax.grid(True, color="0.9", linewidth=0.6)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8.5, frameon=False)
    ax.set_title("Maximum distance between linked platforms", fontsize=11)
    return fig
