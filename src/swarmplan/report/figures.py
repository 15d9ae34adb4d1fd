"""The paper's Figures 5-9 for one plan, as matplotlib ``Figure`` objects.

Figures are built with ``matplotlib.figure.Figure`` directly (no pyplot), so
building them touches no global state and tests can inspect the artists.
Artists that tests and callers may look for carry a ``gid``:

- map: ``path:<id>``, ``flown:<id>``, ``start:<id>``, ``finish:<id>``,
  ``start_label:<id>``, ``finish_label:<id>``, ``keep_in:<domain>``,
  ``keep_out:<domain>:<k>``, ``water:<domain>`` (a chart's water);
- convergence: ``best_fitness``, ``best_att``, ``first_feasible``, ``final``;
- time sequence: ``row:<id>``, ``departure_label:<id>``;
- distances: ``min_distance:<domain>``, ``safety:<domain>``, ``min_label:<domain>``,
  ``max_distance:<a>-<b>``, ``range:<a>-<b>``, ``band:<domain>`` and ``band:<a>-<b>``
  (the execution envelope's band of distances, when the plan has an envelope);
- every figure: ``violation:<k>``, where the plan's failure ``k`` happens.

Maps are drawn in map coordinates (:class:`~swarmplan.report.data.MapFrame`): km of
the local plane, or the scenario's own CRS (longitude/latitude) when it is geographic.
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib import patheffects
from matplotlib.axes import Axes
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Polygon, Rectangle
from matplotlib.ticker import MaxNLocator

from swarmplan.io.margins import written_fence
from swarmplan.plan import format_against

from . import style
from .data import MapFrame, ReportData, fence_outline, is_chart_fence

#: White halo behind text drawn over paths, so labels stay readable.
HALO = [patheffects.withStroke(linewidth=2.5, foreground="white")]


# --------------------------------------------------------------------------- map


def fence_patch(fence: dict, frame: MapFrame, **kw) -> Polygon | None:
    """A matplotlib patch for one fence of the scenario contract, in map coordinates.

    Parameters
    ----------
    fence : dict
        ``{"type": "polygon", "points": [[x, y], ...]}`` or
        ``{"type": "circle", "center": [x, y], "radius": r}``, metres.
    frame : MapFrame
        Local metres to map coordinates (a circle becomes a fine polygon, so it
        stays round in lon/lat too).
    """
    xy = fence_outline(fence)
    return None if xy is None else Polygon(frame.to_map(xy), closed=True, **kw)


def _chart_keep_in(data: ReportData) -> bool:
    return any(is_chart_fence((data.scenario.get("domains", {}).get(d) or {}).get("keep_in"))
               for d in data.domains)


def draw_fences(ax: Axes, data: ReportData, *, labels: bool = True) -> list:
    """Draw every domain's keep-in and keep-out fences on ``ax``.

    Keep-in fences are unfilled black lines (dotted for air, dash-dot for sea),
    keep-out fences are solid lines with a light fill in the domain colour
    (red air, blue sea), following the paper's Fig. 5.  Fences read from a chart
    are drawn as a map: land filled in :data:`style.LAND_COLOR` with a coast line,
    the chart's navigable water in :data:`style.WATER_COLOR`.  A fence with a margin
    is drawn as checked (with the margin); the fence as written is a faint grey line.

    Returns
    -------
    list of legend handles not drawn on the axes (the land, which is the axes background).
    """
    frame = data.frame
    extra = []
    if _chart_keep_in(data):
        ax.set_facecolor(style.LAND_COLOR)  # outside a chart's water is land (or off the chart)
    land_labelled = False
    said = False
    for dom in data.domains:
        spec = data.scenario.get("domains", {}).get(dom)
        if not spec:
            continue
        name = style.domain_label(data.kind(dom))
        colour = style.fence_color(data.kind(dom))
        for fence in [spec.get("keep_in") or {}] + list(spec.get("keep_out", []) or []):
            written = written_fence(fence) if fence else {}
            outline = written if written.get("as_written") else None
            patch = None if outline is None else fence_patch(
                outline, frame, fill=False, edgecolor="0.55", linewidth=0.7, linestyle="-", zorder=0.9,
                label="fence as written (checked with its margin)" if labels and not said else None)
            if patch is not None:
                patch.set_gid(f"outline:{dom}")
                ax.add_patch(patch)
                said = True
        keep_in = spec.get("keep_in")
        if keep_in:
            if is_chart_fence(keep_in):
                water = fence_patch(keep_in, frame, facecolor=style.WATER_COLOR, edgecolor=style.COAST_COLOR,
                                    linewidth=0.6, zorder=0.5, gid=f"water:{dom}",
                                    label=f"{dom} water (chart)" if labels else None)
                ax.add_patch(water)
                if labels and not land_labelled:  # the axes background stands for the land
                    extra.append(Rectangle((0, 0), 1, 1, facecolor=style.LAND_COLOR, edgecolor=style.COAST_COLOR,
                                           linewidth=0.6, label="land (chart)"))
                    land_labelled = True
            patch = fence_patch(keep_in, frame, fill=False, edgecolor="k", linewidth=1.4,
                                linestyle=style.keep_in_style(data.kind(dom)), zorder=1,
                                label=f"{dom} keep-in ({name})" if labels else None)
            if patch is not None:
                patch.set_gid(f"keep_in:{dom}")
                ax.add_patch(patch)
        plain = 0
        for k, fence in enumerate(spec.get("keep_out", []) or []):
            if is_chart_fence(fence):
                patch = fence_patch(fence, frame, facecolor=style.LAND_COLOR, edgecolor=style.COAST_COLOR,
                                    linewidth=0.8, zorder=1,
                                    label="land (chart)" if labels and not land_labelled else None)
                land_labelled = True
            else:
                patch = fence_patch(fence, frame, facecolor=to_rgba(colour, 0.12), edgecolor=colour,
                                    linewidth=1.6, zorder=1,
                                    label=f"{dom} keep-out ({name})" if labels and plain == 0 else None)
                plain += 1
            if patch is not None:
                patch.set_gid(f"keep_out:{dom}:{k}")
                ax.add_patch(patch)
    return extra


#: Gap kept between two labels, and how far a label may move from its point without
#: a leader line, points.
LABEL_GAP_PT = 1.5
LEADER_MIN_PT = 3.0


def place_labels(ax: Axes, xy: np.ndarray, texts: list[str], colours: list[str], *, side: str,
                 fontsize: float, bold: bool = False, gid_prefix: str) -> list:
    """Label points beside them (left or right); :func:`spread_labels` then moves
    labels that overlap apart, once the figure's layout is known.

    Parameters
    ----------
    xy : array (n, 2), map coordinates
    side : "left" or "right", where labels go

    Returns
    -------
    list of the Annotation artists (gid ``<gid_prefix><text>``).
    """
    sign = -1.0 if side == "left" else 1.0
    return [ax.annotate(text, point, xytext=(6 * sign, 0), textcoords="offset points",
                        ha="right" if side == "left" else "left", va="center", fontsize=fontsize,
                        fontweight="bold" if bold else "normal", color=colour, path_effects=HALO, zorder=5,
                        gid=gid_prefix + text)
            for point, text, colour in zip(np.asarray(xy, dtype=float), texts, colours)]


#: Above this many labels the map is too crowded to untangle them one by one.
SPREAD_MAX_LABELS = 120


def _stacked(members: list[int], target: np.ndarray, height: np.ndarray, gap: float) -> dict[int, float]:
    """Centres of labels stacked in a column, in the order of their targets, the column
    centred on the targets' mean (pixels)."""
    members = sorted(members, key=lambda k: target[k])
    total = float(height[members].sum()) + gap * (len(members) - 1)
    pos = float(target[members].mean()) - 0.5 * total
    out = {}
    for k in members:
        out[k] = pos + 0.5 * height[k]
        pos += height[k] + gap
    return out


def spread_labels(fig: Figure, labels: list) -> None:
    """Stack overlapping labels in a column, in the order of their points, and join each
    moved label to its point with a leader line (start labels of vehicles that start
    close together).

    Works on the laid-out figure: call it after the last change of size or limits.
    """
    if not 2 <= len(labels) <= SPREAD_MAX_LABELS:
        return
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.text import Text

    canvas = fig.canvas if hasattr(fig.canvas, "get_renderer") else FigureCanvasAgg(fig)
    fig.draw_without_rendering()
    renderer = canvas.get_renderer()
    boxes = [Text.get_window_extent(t, renderer) for t in labels]
    x0 = np.array([b.x0 for b in boxes])
    x1 = np.array([b.x1 for b in boxes])
    height = np.array([b.height for b in boxes])
    start = np.array([0.5 * (b.y0 + b.y1) for b in boxes])
    gap = LABEL_GAP_PT * fig.dpi / 72.0
    y = start.copy()
    groups = [[k] for k in range(len(labels))]

    def clash(a, b):
        return any(x0[i] < x1[j] and x0[j] < x1[i] and abs(y[i] - y[j]) < 0.5 * (height[i] + height[j]) + gap
                   for i in a for j in b)

    merged = True
    while merged:  # merge clashing groups into one column until none clash
        merged = False
        for m in range(len(groups)):
            for n in range(m + 1, len(groups)):
                if clash(groups[m], groups[n]):
                    groups[m] += groups.pop(n)
                    for k, v in _stacked(groups[m], start, height, gap).items():
                        y[k] = v
                    merged = True
                    break
            if merged:
                break
    to_pt = 72.0 / fig.dpi
    for t, dy in zip(labels, (y - start) * to_pt):
        if abs(dy) < LEADER_MIN_PT:
            continue
        # Redrawn a little further out with a leader line from the label to its point.
        ax, (ox, oy) = t.axes, t.xyann
        t.remove()
        ax.annotate(t.get_text(), t.xy, xytext=(ox + np.sign(ox) * 10.0, oy + dy), textcoords="offset points",
                    ha=t.get_ha(), va="center", fontsize=t.get_fontsize(), fontweight=t.get_fontweight(),
                    color=t.get_color(), path_effects=HALO, zorder=5, gid=t.get_gid(),
                    arrowprops=dict(arrowstyle="-", color=t.get_color(), linewidth=0.8, shrinkA=1, shrinkB=3))


def draw_paths(ax: Axes, data: ReportData, colours: dict[str, str], *,
               labels: bool = True, alpha: float = 1.0) -> list[Line2D]:
    """Draw every platform's path, waypoints, start and finish on ``ax`` (map coordinates).

    Returns
    -------
    list of Line2D, one per platform (the planned paths, gid ``path:<id>``).
    """
    frame = data.frame
    lines = []
    starts, finishes = [], []
    for p in data.platforms:
        c = colours[p.id]
        interior = list(range(1, len(p.path) - 1))
        kind = style.domain_label(p.kind)
        path = frame.to_map(p.path)
        (line,) = ax.plot(path[:, 0], path[:, 1], color=c, linestyle=style.path_style(p.kind),
                          linewidth=1.8, marker=style.waypoint_marker(p.kind), markevery=interior,
                          markersize=6, markerfacecolor="white", markeredgewidth=1.4,
                          alpha=alpha, zorder=3, label=p.label(kind) if labels else None,
                          gid=f"path:{p.id}")
        lines.append(line)
        if p.flown_path is not None:
            flown = frame.to_map(p.flown_path)
            ax.plot(flown[:, 0], flown[:, 1], color=c, linewidth=0.7,
                    alpha=0.9 * alpha, zorder=2, gid=f"flown:{p.id}")
        ax.plot(*path[0], marker="o", color=c, markersize=7, markeredgecolor="k",
                linestyle="none", zorder=4, alpha=alpha, gid=f"start:{p.id}")
        ax.plot(*path[-1], marker="s", color=c, markersize=7, markeredgecolor="k",
                linestyle="none", zorder=4, alpha=alpha, gid=f"finish:{p.id}")
        starts.append(path[0])
        finishes.append(path[-1])
    if labels and data.platforms:
        ids = data.ids
        cols = [colours[i] for i in ids]
        place_labels(ax, np.array(starts), ids, cols, side="left", fontsize=9, bold=True,
                     gid_prefix="start_label:")
        place_labels(ax, np.array(finishes), ids, cols, side="right", fontsize=7.5,
                     gid_prefix="finish_label:")
    return lines


#: Marker and colour of a failed check on the map and the time plots.
VIOLATION_STYLE = {"geofence": ("X", "#d50000"), "turning": ("P", "#ff6d00"),
                   "collision": ("X", "#d50000"), "communication": ("D", "#aa00ff")}


def violation_style(constraint: str) -> tuple[str, str]:
    """(marker, colour) of a failed check."""
    return VIOLATION_STYLE.get(constraint, ("X", "#d50000"))


def draw_violations(ax: Axes, data: ReportData, *, labels: bool = True, links: bool = True) -> list[Line2D]:
    """Mark where each failed check happens (gid ``violation:<k>``, k = failure index).

    A pair failure is marked at both platforms' positions at its moment, joined by
    a thin line (``links``).

    Returns
    -------
    list of the marker artists, one per violation.
    """
    out = []
    seen = set()
    for v in data.violations:
        k = v.index
        marker, colour = violation_style(v.constraint)
        xy = data.frame.to_map(v.points_m)
        label = None
        if labels and v.constraint not in seen:
            n = sum(w.constraint == v.constraint for w in data.violations)
            label = f"{v.constraint} failure ({n})"
            seen.add(v.constraint)
        if links and len(xy) > 1:
            ax.plot(xy[:, 0], xy[:, 1], color=colour, linewidth=1.0, linestyle=(0, (2, 1)), zorder=6)
        (m,) = ax.plot(xy[:, 0], xy[:, 1], marker=marker, markersize=11, color=colour, markeredgecolor="white",
                       markeredgewidth=1.2, linestyle="none", zorder=7, label=label, gid=f"violation:{k}")
        out.append(m)
    return out


def map_bounds(data: ReportData, margin_m: float = 600.0) -> tuple[np.ndarray, np.ndarray]:
    """Lower-left and upper-right map corners that hold every fence and path.

    Returns
    -------
    (lo, hi) : arrays (2,), map coordinates
    """
    pts = [p.path for p in data.platforms]
    for spec in data.scenario.get("domains", {}).values():
        for fence in [spec.get("keep_in")] + list(spec.get("keep_out", []) or []):
            xy = None if not fence else fence_outline(fence, n_circle=16)
            if xy is not None:
                pts.append(xy)
    allp = np.concatenate(pts)
    lo, hi = allp.min(axis=0) - margin_m, allp.max(axis=0) + margin_m
    # The box's outline in map coordinates (a local rectangle is curved in lon/lat).
    s = np.linspace(0.0, 1.0, 9)
    edge = np.concatenate([np.stack([lo[0] + s * (hi[0] - lo[0]), np.full_like(s, y)], axis=-1) for y in (lo[1], hi[1])]
                          + [np.stack([np.full_like(s, x), lo[1] + s * (hi[1] - lo[1])], axis=-1) for x in (lo[0], hi[0])])
    m = data.frame.to_map(edge)
    return m.min(axis=0), m.max(axis=0)


def map_ratio(data: ReportData) -> float:
    """Height over width of the map on screen at equal scale."""
    lo, hi = map_bounds(data)
    return float((hi[1] - lo[1]) * data.frame.aspect(0.5 * (lo[1] + hi[1])) / max(hi[0] - lo[0], 1e-12))


def fit_map_height(fig: Figure, ax: Axes, data: ReportData, *, min_in: float = 3.5, max_in: float = 11.0) -> None:
    """Resize the figure's height so the map axes' layout box has the map's shape.

    With ``adjustable="datalim"`` the view grows to fill the box; a box of the right
    shape keeps the view at the map's bounds, without wide empty bands.
    """
    fig.draw_without_rendering()  # one layout pass to learn the axes box
    w, h = fig.get_size_inches()
    box = ax.get_position()
    need = box.width * w * map_ratio(data)
    fig.set_size_inches(w, float(np.clip(h + need - box.height * h, min_in, max_in)))
    ax.autoscale_view()  # back to the bounds: the layout pass widened the view for the old box


def setup_map_axes(ax: Axes, data: ReportData, margin_m: float = 600.0) -> None:
    """Equal scale, ticks labelled at their true values (km or lon/lat), limits that
    hold every fence and path."""
    lo, hi = map_bounds(data, margin_m)
    # The view holds the bounds; "datalim" lets it grow in one direction to keep the
    # aspect, so the axes fill their layout box and the layout never squeezes tick
    # labels or the legend out of the figure (autoscaling stays on, which "datalim" needs).
    ax.update_datalim(np.array([lo, hi]))
    ax.margins(0)
    ax.autoscale(True)
    ax.set_aspect(data.frame.aspect(0.5 * (lo[1] + hi[1])), adjustable="datalim")
    fx, fy = data.frame.formatters()
    if data.frame.kind == "lonlat":  # degree labels are long: fewer, rounder steps
        ax.xaxis.set_major_locator(MaxNLocator(nbins=6, steps=[1, 2, 5, 10]))
        ax.yaxis.set_major_locator(MaxNLocator(nbins=8, steps=[1, 2, 5, 10]))
    ax.xaxis.set_major_formatter(fx)
    ax.yaxis.set_major_formatter(fy)
    xlabel, ylabel = data.frame.labels()
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, color="0.9" if not _chart_keep_in(data) else "0.75", linewidth=0.6)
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
    parts = [data.name, "feasible" if data.feasible else "NOT feasible"]
    if np.isfinite(data.mission.att_s):
        parts.append(f"ATT {data.mission.att_s:.1f} s")
    return ", ".join(p for p in parts if p)


def draw_flows(ax: Axes, data: ReportData, per_side: int = 4) -> list:
    """Arrows of each domain's flow (current, wind) on a grid over its keep-in, in the
    domain's fence colour, one legend entry per flow: a steady flow as equal arrows, a
    gridded one as it is at the mission's start (t = 0), arrows scaled to its peak there.
    Returns the arrows drawn."""
    out = []
    sc = data.mission.scenario
    for k, (name, dom) in enumerate(sc.domains.items()):
        if dom.flow is None:
            continue
        x0, y0, x1, y1 = dom.bounds()
        # the two domains' grids are offset so that their arrows do not sit on each other
        f = (np.arange(per_side) + 0.5 + 0.25 * (k % 2)) / per_side
        gx, gy = np.meshgrid(x0 + f * (x1 - x0), y0 + f * (y1 - y0))
        base = np.column_stack([gx.ravel(), gy.ravel()])
        what = "current" if dom.kind == "surface" else "wind"
        if hasattr(dom.flow, "grid"):
            g = dom.flow.grid
            a = g.arrays()[int(np.clip(round(-g.t0_s / g.dt_s), 0, g.nt - 1))]  # (ny, nx, 2) near t = 0
            i = np.clip(np.rint((base[:, 0] - g.x0) / g.dx), 0, g.nx - 1).astype(int)
            j = np.clip(np.rint((base[:, 1] - g.y0) / g.dy), 0, g.ny - 1).astype(int)
            w = a[j, i]
            peak = float(np.hypot(w[:, 0], w[:, 1]).max())
            label = f"{what} ({name}) gridded, up to {peak:.2g} m/s at t = 0"
        else:
            w = np.tile(dom.flow.vector(), (len(base), 1))
            peak = dom.flow.speed_mps
            label = f"{what} ({name}) {peak:g} m/s toward {dom.flow.toward_deg % 360:g}\N{DEGREE SIGN}"
        if peak <= 0.0:
            continue
        tip = base + 0.35 * min(x1 - x0, y1 - y0) / per_side * w / peak
        a, b = data.frame.to_map(base), data.frame.to_map(tip)
        out.append(ax.quiver(a[:, 0], a[:, 1], b[:, 0] - a[:, 0], b[:, 1] - a[:, 1], angles="xy",
                             scale_units="xy", scale=1.0, color=style.fence_color(dom.kind), alpha=0.55,
                             width=0.004, zorder=1, label=label, gid=f"flow:{name}"))
    return out


def map_figure(data: ReportData) -> Figure:
    """Paper Fig. 5: fences of both domains and every planned path.

    Returns
    -------
    Figure with one map axes (equal aspect, km ticks) and a legend listing
    the fences, every platform id and the start/waypoint/finish markers.
    """
    fig = Figure(figsize=(9.5, 7.0), layout="constrained")
    ax = fig.add_subplot()
    colours = style.platform_colors(data.ids, [p.kind for p in data.platforms])
    land = draw_fences(ax, data)
    draw_flows(ax, data)
    draw_paths(ax, data, colours)
    draw_violations(ax, data)
    setup_map_axes(ax, data)
    handles, _ = ax.get_legend_handles_labels()
    at = next((k + 1 for k, h in enumerate(handles) if "water (chart)" in h.get_label()), 0)
    handles[at:at] = land  # the land entry next to the water's
    handles += [h for h in _marker_legend_handles()
                if "waypoint" not in h.get_label()
                or h.get_label().split()[0] in {style.domain_label(p.kind) for p in data.platforms}]
    # A figure legend "outside" is part of the constrained layout: never clipped, however long.
    fig.legend(handles=handles, loc="outside right upper", fontsize=8.5, frameon=False)
    # Figure-wide title: a narrow map's axes title would run past the figure's edges.
    fig.suptitle(f"Planned paths of the USV/UAV swarm\n{plan_summary(data)}", fontsize=11)
    fit_map_height(fig, ax, data)
    spread_labels(fig, [t for t in ax.texts if (t.get_gid() or "").endswith(tuple(f"_label:{i}" for i in data.ids))])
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


#: What each search penalty means, for the convergence figure (``plan["penalty"]``).
PENALTY_TEXT = {
    "paper": "eq. 18 penalty (ATT + M per failed constraint, as the paper)",
    "feasibility": "feasibility rules (graded violations in metres, then ATT)",
}


#: The fitness curve's legend under each search penalty: the curve is always the best
#: candidate's ATT + M per failed constraint, but what made it the best differs.
FITNESS_LABEL = {
    "paper": "best candidate by the eq. 18 penalty: its ATT + M per failure",
    "feasibility": "best candidate by feasibility rules (least violation, then ATT): its ATT + M per failure",
}


def fitness_label(plan: dict) -> str:
    """The legend of the fitness curve: names the penalty the plan was searched with."""
    name = str(plan.get("penalty") or "feasibility")
    return FITNESS_LABEL.get(name, f"best candidate by penalty '{name}': its ATT + M per failure")


def penalty_text(plan: dict) -> str:
    """The search penalty a plan was made with, in words."""
    name = str(plan.get("penalty") or "feasibility")
    return f"penalty '{name}': {PENALTY_TEXT.get(name, name)}"


def readable_log_axis(axis, lo: float, hi: float) -> None:
    """Tick a log axis with plain numbers at their true values.

    Matplotlib labels a log axis only at powers of ten, so a narrow range (580 to
    620 s) gets no label at all or labels such as ``6x10^2``.  Below a ratio of 10
    the ticks are evenly spaced round numbers; up to 10^4 they are 1, 2, 5 times
    the powers of ten; beyond, the powers of ten.

    Parameters
    ----------
    axis : matplotlib Axis (``ax.yaxis``) of a log-scaled axes
    lo, hi : float > 0, the range shown
    """
    from matplotlib.ticker import LogLocator, NullFormatter, NullLocator

    ratio = hi / lo if lo > 0 else math.inf
    if ratio < 10:
        axis.set_major_locator(MaxNLocator(nbins=8, steps=[1, 2, 2.5, 5, 10]))
        axis.set_minor_locator(NullLocator())
    elif ratio <= 1e4:
        axis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
        axis.set_minor_locator(LogLocator(base=10, subs=np.arange(2, 10) * 1.0))
    else:
        return  # powers of ten, matplotlib's own labels
    axis.set_major_formatter(style.TrueValueFormatter(thousands=True))
    axis.set_minor_formatter(NullFormatter())


def convergence_figure(data: ReportData) -> Figure:
    """Paper Fig. 6: best fitness (log scale) and best feasible ATT against evaluations.

    The top axes show the best fitness (ATT + M per failure, the paper's eq. 18, of the
    candidate the search penalty ranks best; the legend names the penalty) and the ATT of the best
    feasible candidate against the evaluations used (the progress bar's count; the
    generation for plans without it), with a marker where the first feasible plan
    appeared; the bottom axes show the feasible fraction of the population when the
    history has it.  The title names the scenario and the search penalty used.
    """
    hist = data.plan.get("history") or {}
    best = _finite(hist.get("best_fitness") or [])
    att = _finite(hist.get("best_att") or [])
    frac = _finite(hist.get("feasible_fraction") or [])
    fig = Figure(figsize=(8.0, 5.8), layout="constrained")
    if frac.size:
        ax, axf = fig.subplots(2, 1, sharex=True, height_ratios=[3, 1])
    else:
        ax, axf = fig.add_subplot(), None
    # The x axis counts evaluations, as the progress bar and the plan's budget do
    # (generations differ in size between solvers); plans without them fall back.
    nfev = _finite(hist.get("nfev") or [])
    by_evals = nfev.size == best.size and best.size > 0
    gens = nfev if by_evals else np.arange(best.size)
    ax.plot(gens, best, color="#263238", linewidth=1.8, label=fitness_label(data.plan), gid="best_fitness")
    if att.size and np.isfinite(att).any():
        # Once feasible, fitness equals ATT: a wide dashed line keeps both visible.
        ax.plot(gens[:att.size], att, color="#43a047", linewidth=2.6, linestyle=(0, (4, 3)),
                label="ATT of best feasible plan (s)", gid="best_att", zorder=3)
    shown = np.concatenate([best[np.isfinite(best) & (best > 0)], att[np.isfinite(att) & (att > 0)]])
    if shown.size:  # a swarm that stays where it is has fitness 0 throughout: a linear axis
        ax.set_yscale("log")
        lo, hi = np.log10(shown.min()), np.log10(shown.max())
        span = max(hi - lo, 1e-3 * max(abs(hi), 1.0))
        # The upper third is kept free of curves for the legend.
        ymin, ymax = 10 ** (lo - 0.05 * span), 10 ** (hi + 0.55 * span)
        ax.set_ylim(ymin, ymax)
        readable_log_axis(ax.yaxis, ymin, ymax)
    ax.set_ylabel("fitness / ATT (s)")
    ax.grid(True, which="both", color="0.9", linewidth=0.6)
    g0 = first_feasible_generation(hist)
    if g0 is not None and g0 < best.size:
        ax.axvline(gens[g0], color="#ef6c00", linestyle=":", linewidth=1.2)
        where = f"{int(gens[g0]):,} evaluations" if by_evals else f"generation {g0}"
        ax.plot([gens[g0]], [best[g0]], marker="*", markersize=14, color="#ef6c00", markeredgecolor="k",
                linestyle="none", label=f"first feasible plan ({where})", gid="first_feasible")
    if best.size and np.isfinite(best[-1]):
        # The final values go into the legend: a label on the curve would cover it.
        text = f"final fitness {best[-1]:,.1f}"
        if att.size and np.isfinite(att[-1]):
            text += f", ATT {att[-1]:,.1f} s"
        ax.plot([gens[-1]], [best[-1]], marker="o", markersize=5, color="#263238", linestyle="none", clip_on=False,
                label=text, gid="final")
    ax.legend(loc="upper right", fontsize=8.5, framealpha=0.9)
    ax.set_title(f"Optimization process: {plan_summary(data)}\nsearch {penalty_text(data.plan)}", fontsize=10.5)
    last = axf if axf is not None else ax
    if axf is not None:
        axf.fill_between(gens[:frac.size], 0, frac, color="#90a4ae", step="mid", gid="feasible_fraction")
        axf.set_ylim(0, 1.02)
        axf.set_ylabel("feasible\nfraction")
        axf.grid(True, color="0.9", linewidth=0.6)
    last.set_xlabel("evaluations" if by_evals else "generation")
    last.set_xlim(0, max(gens[-1] if best.size else 1, 1))
    if by_evals:
        last.xaxis.set_major_formatter(style.TrueValueFormatter(thousands=True))
    return fig


# ------------------------------------------------------------------ time sequence


def _pair_violations(data: ReportData, constraint: str) -> list[tuple[int, object]]:
    """(index, violation) of the failures of one pair constraint that have a time."""
    return [(v.index, v) for v in data.violations if v.constraint == constraint and v.time_s is not None]


def time_sequence_figure(data: ReportData) -> Figure:
    """Paper Fig. 7: departure (circle) and arrival (square) of every platform.

    One row per platform, the first platform at the top, on a shared time axis;
    the waiting time before departure is a thin dotted line.  Pair failures
    (collision, link) are marked on both platforms' rows at their moment
    (gid ``violation:<k>``).
    """
    n = len(data.platforms)
    fig = Figure(figsize=(8.0, 1.6 + 0.5 * n), layout="constrained")
    ax = fig.add_subplot()
    colours = style.platform_colors(data.ids, [p.kind for p in data.platforms])
    span = max(data.mission_time_s, 1e-9)
    for row, p in enumerate(data.platforms):
        c = colours[p.id]
        ax.plot([0, p.departure_s], [row, row], color="0.6", linestyle=":", linewidth=1.0)
        ax.plot([p.departure_s, p.arrival_s], [row, row], color=c, linewidth=3.0,
                linestyle=style.path_style(p.kind), solid_capstyle="butt", gid=f"row:{p.id}")
        ax.plot(p.departure_s, row, marker="o", markersize=8, color=c, markeredgecolor="k", linestyle="none")
        ax.plot(p.arrival_s, row, marker="s", markersize=8, color=c, markeredgecolor="k", linestyle="none")
        # A label at t = 0 would stick out of the axes when centred: left-align it there.
        near_zero = p.departure_s < 0.04 * span
        ax.annotate(f"{p.departure_s:.1f} s", (p.departure_s, row), xytext=(2 if near_zero else 0, 7),
                    textcoords="offset points", ha="left" if near_zero else "center", fontsize=8,
                    path_effects=HALO, gid=f"departure_label:{p.id}")
    row_of = {p.id: r for r, p in enumerate(data.platforms)}
    seen = set()
    for k, v in _pair_violations(data, "collision") + _pair_violations(data, "communication"):
        marker, colour = violation_style(v.constraint)
        rows = [row_of[i] for i in v.platforms if i in row_of]
        label = None if v.constraint in seen else f"{v.constraint} failure"
        seen.add(v.constraint)
        ax.plot([v.time_s] * len(rows), rows, marker=marker, markersize=10, color=colour, markeredgecolor="white",
                linestyle=(0, (1, 1)), linewidth=1.0, zorder=6, label=label, gid=f"violation:{k}")
    ax.set_yticks(range(n), [f"{p.id} ({style.domain_label(p.kind)})" for p in data.platforms])
    arrival = max(p.arrival_s for p in data.platforms)
    ax.axvline(arrival, color="0.4", linewidth=0.8, linestyle="--")
    spread = max(p.arrival_s for p in data.platforms) - min(p.arrival_s for p in data.platforms) > 1e-6
    ax.annotate(f"{'last' if spread else 'common'} arrival {arrival:.1f} s", (arrival, n - 0.4), xytext=(-4, 4),
                textcoords="offset points", ha="right", va="bottom", fontsize=8, color="0.3")
    ax.set_ylim(n - 0.4, -1.5)  # inverted: first platform on top, room for the legend
    ax.set_xlim(0, data.mission_time_s * 1.04)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("platform")
    ax.grid(True, axis="x", color="0.9", linewidth=0.6)
    handles = [Line2D([], [], marker="o", color="0.7", markeredgecolor="k", linestyle="none", label="departure"),
               Line2D([], [], marker="s", color="0.7", markeredgecolor="k", linestyle="none", label="arrival")]
    handles += [h for h in ax.get_lines() if (h.get_label() or "").endswith("failure")]
    ax.legend(handles=handles, loc="upper right", fontsize=9, ncols=len(handles))
    ax.set_title(f"Time sequence of the swarm\n{plan_summary(data)}", fontsize=11)
    return fig


# ---------------------------------------------------------------------- distances


def _draw_band(ax: Axes, data: ReportData, band, colour: str, gid: str, labelled: bool = True) -> None:
    """Shade where the curve can be over every timing of the execution envelope."""
    if band is None:
        return
    delay, pct = data.envelope
    ax.fill_between(data.times, band[0], band[1], color=colour, alpha=0.18, linewidth=0, gid=gid,
                    label=f"shaded: any timing within\nthe envelope ({delay:g} s late, +-{pct:g} %)" if labelled else None)


def _reference_line(ax: Axes, y: float, colour: str, label: str, gid: str) -> None:
    """Horizontal limit line (safety distance or link range)."""
    ax.axhline(y, color=colour, linestyle=(0, (2, 2)), linewidth=1.3, label=label, gid=gid)


def _mark_extreme(ax: Axes, t: np.ndarray, curve: np.ndarray, which: str, fmt, gid: str) -> None:
    """Mark the curve's minimum or maximum; its value goes into the legend, so no
    label sits on the curve or runs out of the axes."""
    k = int(np.argmin(curve) if which == "min" else np.argmax(curve))
    ax.plot(t[k], curve[k], marker="v" if which == "min" else "^", color="k", markersize=7,
            linestyle="none", zorder=8, gid=gid, label=f"{which} {fmt(curve[k])} at t = {t[k]:.0f} s")


def _mark_pair_failures(ax: Axes, data: ReportData, constraint: str, keep, scale: float = 1.0) -> int:
    """Mark pair failures (time, distance) that ``keep(violation)`` selects; returns how many."""
    marker, colour = violation_style(constraint)
    n = 0
    for k, v in _pair_violations(data, constraint):
        if v.value_m is None or not keep(v):
            continue
        ax.plot([v.time_s], [v.value_m * scale], marker=marker, markersize=10, color=colour,
                markeredgecolor="white", linestyle="none", zorder=7, gid=f"violation:{k}",
                label=f"{constraint} failure" if n == 0 else None)
        n += 1
    return n


def min_distance_figure(data: ReportData) -> Figure:
    """Paper Fig. 8: minimum distance between same-domain platforms over time.

    One axes per domain with two or more platforms: the smallest distance over
    that domain's pairs (solid) and the safety distance (dashed), in metres;
    collisions of the plan marked at their moment (gid ``violation:<k>``).
    """
    doms = [d for d in data.domains if data.min_distance(d) is not None]
    fig = Figure(figsize=(8.0, 1.2 + 2.6 * max(len(doms), 1)), layout="constrained")
    axes = fig.subplots(max(len(doms), 1), 1, sharex=True, squeeze=False)[:, 0]
    domain_of = {p.id: p.domain for p in data.platforms}
    for ax, dom in zip(axes, doms):
        curve, safe = data.min_distance(dom)
        name = style.domain_label(data.kind(dom))
        tag = data.domain_tag(dom)  # two domains of one kind: each panel says which
        colour = style.category_color(data.kind_pair((dom, dom)))
        ax.plot(data.times, curve, color=colour, linewidth=1.6, label=f"min {name}-{name} distance{tag}",
                gid=f"min_distance:{dom}")
        band = data.min_band(dom)
        _draw_band(ax, data, band, colour, f"band:{dom}")
        for k, s in enumerate(safe):
            _reference_line(ax, s, "k", f"safety distance {s:.0f} m",
                            f"safety:{dom}" if k == 0 else f"safety:{dom}:{k}")
        _mark_pair_failures(ax, data, "collision", lambda v: domain_of.get(v.platforms[0]) == dom)
        # As many digits as it takes to tell the minimum from the safety distance.
        fmt = (lambda v: f"{format_against(v, safe[0])[0]} m") if safe else (lambda v: f"{v:.0f} m")
        _mark_extreme(ax, data.times, curve, "min", fmt, gid=f"min_label:{dom}")
        # Headroom above the curve for the legend and the label of the minimum.
        ax.set_ylim(0, max(curve.max(), max(safe, default=0), 0 if band is None else band[1].max()) * 1.3)
        ax.set_ylabel(f"{name}-{name}{tag} (m)")
        ax.grid(True, color="0.9", linewidth=0.6)
        ax.legend(loc="upper right", fontsize=8.5, framealpha=0.9)
    axes[-1].set_xlabel("time (s)")
    axes[-1].set_xlim(0, data.mission_time_s)
    axes[0].set_title(f"Minimum distance between same-domain platforms\n{plan_summary(data)}", fontsize=11)
    return fig


def max_distance_figure(data: ReportData) -> Figure:
    """Paper Fig. 9: maximum distance over time per pair category, with link ranges.

    Solid lines: largest distance over the pairs of a category that need a
    link (UAV-UAV, USV-USV, UAV-USV); dotted lines in the same colour: the link
    ranges; link failures of the plan marked at their moment (gid
    ``violation:<k>``).  Distances are in metres, shown in km.
    """
    fig = Figure(figsize=(8.0, 4.6), layout="constrained")
    ax = fig.add_subplot()
    cats = data.categories()
    top, banded = 0.0, False
    for cat in cats:
        res = data.max_distance(cat)
        if res is None:
            continue
        curve, ranges = res
        colour = style.category_color(data.kind_pair(cat))
        name = style.pair_category_label(data.kind_pair(cat))
        key = "-".join(cat)
        name += data.category_tag(cat)  # domains of one kind: say which
        ax.plot(data.times, curve, color=colour, linewidth=1.7, label=f"max {name} distance",
                gid=f"max_distance:{key}")
        band = data.max_band(cat)
        _draw_band(ax, data, band, colour, f"band:{key}", labelled=not banded)  # one legend entry says it
        if band is not None:
            top, banded = max(top, band[1].max()), True
        for k, r in enumerate(ranges):
            _reference_line(ax, r, colour, f"{name} link range {r / 1000:g} km",
                            f"range:{key}" if k == 0 else f"range:{key}:{k}")
        top = max(top, curve.max(), max(ranges))
    _mark_pair_failures(ax, data, "communication", lambda v: True)
    ax.set_ylim(0, math.ceil(top * 1.12 / 1000.0) * 1000.0 if top else 1.0)
    ax.yaxis.set_major_formatter(style.km_formatter())
    ax.set_ylabel("3-D distance (km)" if any(p.vertical_m > 0.0 for p in data.pairs) else "distance (km)")
    ax.set_xlabel("time (s)")
    ax.set_xlim(0, data.mission_time_s)
    ax.grid(True, color="0.9", linewidth=0.6)
    fig.legend(handles=ax.get_legend_handles_labels()[0], loc="outside right upper", fontsize=8.5, frameon=False)
    fig.suptitle(f"Maximum distance between linked platforms\n{plan_summary(data)}", fontsize=11)
    return fig
