"""Self-contained interactive HTML viewer of a plan (plotly, JavaScript embedded).

Left: the map with fences and paths, and a time slider (and play button) that
moves every platform and redraws the links.  Right: the minimum same-domain
distances with their safety distances and the maximum linked distances with
their ranges, each with a cursor at the slider's time.  Hovering a platform
shows its speed, departure, arrival and constraint status.
"""

from __future__ import annotations

import numpy as np
import plotly.graph_objects as go
import plotly.io as pio
from plotly.subplots import make_subplots

from . import style
from .animation import NEAR_LIMIT, frame_indices
from .data import ReportData, fence_outline, is_chart_fence
from .figures import map_bounds, plan_summary, violation_style

#: Slider positions; every one is a plotly frame with the platforms' positions.
HTML_FRAMES = 120
KM = 1000.0
#: plotly marker symbols of the matplotlib markers used for failures.
_SYMBOL = {"X": "x", "P": "cross", "D": "diamond", "^": "triangle-up", "o": "circle"}


def _xy(data: ReportData, xy_m) -> np.ndarray:
    """Local metres to what the viewer's map axes show (km, or degrees lon/lat)."""
    return data.frame.to_map(xy_m) * data.frame.scale()


def _status_lines(constraints: dict) -> str:
    return "<br>".join(f"&nbsp;&nbsp;{c}: {'ok' if ok else 'FAILED'}" for c, ok in constraints.items())


def platform_hover(data: ReportData, n: int, k: int) -> str:
    """Hover text of platform ``n`` at time index ``k`` (HTML)."""
    p = data.platforms[n]
    layer = "" if p.layer_m is None else f", {p.layer_m:g} m"
    return (f"<b>{p.id}</b> ({style.domain_label(p.kind)}, {p.domain}{layer})<br>"
            f"speed {p.speed_mps:.2f} m/s<br>departure {p.departure_s:.1f} s<br>"
            f"arrival {p.arrival_s:.1f} s<br>path {p.length_m / KM:.2f} km<br>"
            f"status: {p.status}<br>{_status_lines(p.constraints)}<br>"
            f"t = {data.times[k]:.1f} s at {data.frame.describe(data.map_positions[n, k])}")


def _link_xy(data: ReportData, k: int, near_limit: float) -> tuple[list, list, list, list]:
    """Link segments at time index ``k`` as plotly line data (None-separated), map units.

    Returns
    -------
    (x_ok, y_ok, x_near, y_near)
    """
    out = ([], [], [], [])
    pos = data.map_positions[:, k] * data.frame.scale()
    for i, j, near in data.link_state(k, near_limit):
        xs, ys = out[2:] if near else out[:2]
        xs.extend([pos[i, 0], pos[j, 0], None])
        ys.extend([pos[i, 1], pos[j, 1], None])
    return out


def _add_land(fig: go.Figure, data: ReportData) -> bool:
    """Chart maps: land (everything outside a chart's water) as a filled background,
    the water on it, so islands and coast read as on a chart.  True when drawn."""
    if not any(is_chart_fence((data.scenario.get("domains", {}).get(d) or {}).get("keep_in")) for d in data.domains):
        return False
    lo, hi = (v * data.frame.scale() for v in map_bounds(data, margin_m=5000.0))
    fig.add_trace(go.Scatter(x=[lo[0], hi[0], hi[0], lo[0], lo[0]], y=[lo[1], lo[1], hi[1], hi[1], lo[1]],
                             mode="lines", fill="toself", fillcolor=style.LAND_COLOR, line=dict(width=0),
                             name="land (chart)", legendgroup="land", hoverinfo="skip"), row=1, col=1)
    for dom in data.domains:
        fence = (data.scenario.get("domains", {}).get(dom) or {}).get("keep_in")
        if is_chart_fence(fence):
            xy = _xy(data, fence_outline(fence))
            fig.add_trace(go.Scatter(x=xy[:, 0], y=xy[:, 1], mode="lines", fill="toself",
                                     fillcolor=style.WATER_COLOR, line=dict(color=style.COAST_COLOR, width=0.6),
                                     name=f"{dom} water (chart)", hoverinfo="name"), row=1, col=1)
    return True


def _add_map(fig: go.Figure, data: ReportData, colours: dict[str, str]) -> None:
    """Fences and planned paths on the map subplot (row 1, col 1), in map units."""
    land_shown = _add_land(fig, data)  # one legend entry for all land
    for dom in data.domains:
        spec = data.scenario.get("domains", {}).get(dom) or {}
        name = style.domain_label(data.kind(dom))
        fcol = style.fence_color(data.kind(dom))
        dash = "dot" if style.keep_in_style(data.kind(dom)) == ":" else "dashdot"
        fences = [("keep-in", spec.get("keep_in"))] + [("keep-out", f) for f in spec.get("keep_out", []) or []]
        shown = set()
        for kind, fence in fences:
            xy = None if fence is None else fence_outline(fence)
            if xy is None:
                continue
            xy = _xy(data, xy)
            keep_in = kind == "keep-in"
            if not keep_in and is_chart_fence(fence):
                fig.add_trace(go.Scatter(
                    x=xy[:, 0], y=xy[:, 1], mode="lines", name="land (chart)", legendgroup="land",
                    showlegend=not land_shown, line=dict(color=style.COAST_COLOR, width=0.8), fill="toself",
                    fillcolor=style.LAND_COLOR, hoverinfo="name"), row=1, col=1)
                land_shown = True
                continue
            fig.add_trace(go.Scatter(
                x=xy[:, 0], y=xy[:, 1], mode="lines", name=f"{dom} {kind} ({name})",
                legendgroup=f"{dom}-{kind}", showlegend=kind not in shown,
                line=dict(color="black" if keep_in else fcol, width=1.5, dash=dash if keep_in else "solid"),
                fill=None if keep_in else "toself", fillcolor=None if keep_in else style.css_rgba(fcol, 0.12),
                hoverinfo="name"), row=1, col=1)
            shown.add(kind)
    unit = "°" if data.frame.kind == "lonlat" else " km"
    for p in data.platforms:
        symbol = {"^": "triangle-up", "o": "circle"}.get(style.waypoint_marker(p.kind), "square")
        sizes = [9] + [7] * (len(p.path) - 2) + [9]
        symbols = ["circle"] + [symbol + "-open"] * (len(p.path) - 2) + ["square"]
        path = _xy(data, p.path)
        fig.add_trace(go.Scatter(
            x=path[:, 0], y=path[:, 1], mode="lines+markers",
            name=p.label(style.domain_label(p.kind)), legendgroup=p.id,
            line=dict(color=colours[p.id], width=2, dash="solid" if style.path_style(p.kind) == "-" else "dash"),
            marker=dict(size=sizes, symbol=symbols, color=colours[p.id], line=dict(color="black", width=1)),
            hovertemplate=f"{p.id} path point (%{{x:.5g}}{unit}, %{{y:.5g}}{unit})<extra></extra>"), row=1, col=1)
        if p.flown_path is not None:
            flown = _xy(data, p.flown_path)
            fig.add_trace(go.Scatter(
                x=flown[:, 0], y=flown[:, 1], mode="lines",
                name=f"{p.id} flown", legendgroup=p.id, showlegend=False,
                line=dict(color=colours[p.id], width=1), hoverinfo="skip"), row=1, col=1)
    for constraint in dict.fromkeys(v.constraint for v in data.violations):
        marker, colour = violation_style(constraint)
        xs, ys, texts = [], [], []
        for v in data.violations:
            if v.constraint == constraint:
                xy = _xy(data, v.points_m)
                xs += list(xy[:, 0]) + [None]
                ys += list(xy[:, 1]) + [None]
                texts += [v.message] * len(xy) + [None]
        fig.add_trace(go.Scatter(
            x=xs, y=ys, mode="lines+markers", name=f"{constraint} failure", text=texts, hoverinfo="text",
            line=dict(color=colour, width=1, dash="dot"),
            marker=dict(symbol=_SYMBOL.get(marker, "x"), size=12, color=colour, line=dict(color="white", width=1))),
            row=1, col=1)


def _add_distances(fig: go.Figure, data: ReportData) -> None:
    """Fig. 8 and Fig. 9 curves with their limits (col 2, rows 1 and 2)."""
    cats = data.categories()
    for dom in data.domains:
        res = data.min_distance(dom)
        if res is None:
            continue
        curve, safe = res
        name = style.domain_label(data.kind(dom))
        colour = style.category_color(data.kind_pair((dom, dom)))
        fig.add_trace(go.Scatter(x=data.times, y=curve, mode="lines",
                                 name=f"min {name}-{name} distance{data.domain_tag(dom)}",
                                 line=dict(color=colour, width=2), legendgroup="dist",
                                 hovertemplate="t=%{x:.0f} s: %{y:.0f} m<extra></extra>"), row=1, col=2)
        for s in safe:
            fig.add_trace(go.Scatter(x=[0, data.mission_time_s], y=[s, s], mode="lines",
                                     name=f"{name}{data.domain_tag(dom)} safety distance {s:.0f} m",
                                     legendgroup="dist",
                                     line=dict(color=colour, width=1.2, dash="dash")), row=1, col=2)
    for cat in cats:
        res = data.max_distance(cat)
        if res is None:
            continue
        curve, ranges = res
        name = style.pair_category_label(data.kind_pair(cat)) + data.category_tag(cat)
        colour = style.category_color(data.kind_pair(cat))
        fig.add_trace(go.Scatter(x=data.times, y=curve / KM, mode="lines", name=f"max {name} distance",
                                 line=dict(color=colour, width=2), legendgroup="dist",
                                 hovertemplate="t=%{x:.0f} s: %{y:.2f} km<extra></extra>"), row=2, col=2)
        for r in ranges:
            fig.add_trace(go.Scatter(x=[0, data.mission_time_s], y=[r / KM, r / KM], mode="lines",
                                     name=f"{name} link range {r / KM:g} km", legendgroup="dist",
                                     line=dict(color=colour, width=1.2, dash="dot")), row=2, col=2)


def _dynamic(data: ReportData, colours: dict[str, str], k: int, near_limit: float) -> list[dict]:
    """Traces that move with the slider, at time index ``k``: platforms, links, cursors, as
    plain plotly trace dicts (hundreds of frames: building validated objects for each
    took most of a report's time)."""
    t = float(data.times[k])
    traces = []
    for n, p in enumerate(data.platforms):
        x, y = data.map_positions[n, k] * data.frame.scale()
        symbol = {"^": "triangle-up", "o": "circle"}.get(style.waypoint_marker(p.kind), "square")
        traces.append(dict(
            type="scatter", x=[x], y=[y], mode="markers+text", text=[p.id], textposition="top right",
            name=f"{p.id} now", showlegend=False, hovertext=[platform_hover(data, n, k)],
            hoverinfo="text", marker=dict(size=14, symbol=symbol, color=colours[p.id],
                                          line=dict(color="black", width=1.5))))
    xo, yo, xn, yn = _link_xy(data, k, near_limit)
    traces.append(dict(type="scatter", x=xo, y=yo, mode="lines", name="link", hoverinfo="skip",
                             line=dict(color=style.LINK_OK_COLOR, width=1)))
    traces.append(dict(type="scatter", x=xn, y=yn, mode="lines", name=f"link > {near_limit:.0%} of range",
                             hoverinfo="skip", line=dict(color=style.LINK_NEAR_COLOR, width=2)))
    y_min = max([1.0] + [max(r[0].max(), *r[1]) for d in data.domains if (r := data.min_distance(d))])
    y_max = max([1.0] + [max(r[0].max(), *r[1]) for c in data.categories() if (r := data.max_distance(c))])
    for top, name in ((y_min * 1.05, "cursor-min"), (y_max * 1.05 / KM, "cursor-max")):
        traces.append(dict(type="scatter", x=[t, t], y=[0, top], mode="lines", name=name, showlegend=False,
                                 hoverinfo="skip", line=dict(color="#555", width=1)))
    return traces


def plan_html_figure(data: ReportData, *, frames: int = HTML_FRAMES,
                     near_limit: float = NEAR_LIMIT) -> go.Figure:
    """The interactive viewer as a plotly figure with animation frames and a time slider.

    Parameters
    ----------
    data : ReportData
    frames : int
        Number of slider positions over the mission time.
    near_limit : float
        Fraction of a link's range above which the link is drawn red.
    """
    fig, frame_list = _viewer(data, frames, near_limit)
    fig.frames = frame_list
    return fig


def _viewer(data: ReportData, frames: int, near_limit: float) -> tuple[go.Figure, list[dict]]:
    """:func:`plan_html_figure` without its frames, and the frames as plain dicts."""
    colours = style.platform_colors(data.ids, [p.kind for p in data.platforms])
    fig = make_subplots(rows=2, cols=2, column_widths=[0.6, 0.4], horizontal_spacing=0.08,
                        vertical_spacing=0.12, specs=[[{"rowspan": 2}, {}], [None, {}]],
                        subplot_titles=("Map (Fig. 5)", "Minimum same-domain distance (Fig. 8)",
                                        "Maximum linked distance (Fig. 9)"))
    _add_map(fig, data, colours)
    _add_distances(fig, data)
    first = len(fig.data)
    ks = frame_indices(data, frames)
    rows_cols = [(1, 1)] * (len(data.platforms) + 2) + [(1, 2), (2, 2)]
    for trace, (r, c) in zip(_dynamic(data, colours, int(ks[0]), near_limit), rows_cols):
        fig.add_trace(trace, row=r, col=c)
    moving = list(range(first, len(fig.data)))
    frame_list = [dict(name=f"{data.times[k]:.1f}", traces=moving, data=_dynamic(data, colours, int(k), near_limit))
                  for k in ks]
    step_args = dict(mode="immediate", frame=dict(duration=0, redraw=False), transition=dict(duration=0))
    fig.update_layout(
        title=f"swarmplan: {plan_summary(data)}", height=820, template="plotly_white",
        legend=dict(font=dict(size=10), groupclick="toggleitem"),
        sliders=[dict(active=0, currentvalue=dict(prefix="t = ", suffix=" s"), pad=dict(t=40),
                      x=0.1, len=0.9, y=0.0, yanchor="top",
                      steps=[dict(label=f["name"], method="animate", args=[[f["name"]], step_args])
                             for f in frame_list])],
        updatemenus=[dict(type="buttons", direction="left", x=0.0, y=0.0, xanchor="left", yanchor="top",
                          pad=dict(t=75, r=10), showactive=False,
                          buttons=[dict(label="Play", method="animate",
                                        args=[None, dict(frame=dict(duration=80, redraw=False),
                                                         fromcurrent=True, transition=dict(duration=0))]),
                                   dict(label="Pause", method="animate",
                                        args=[[None], dict(mode="immediate", frame=dict(duration=0))])])])
    xlabel, ylabel = data.frame.labels()
    lo, hi = (v * data.frame.scale() for v in map_bounds(data))
    suffix = "°" if data.frame.kind == "lonlat" else ""
    fig.update_xaxes(title_text=xlabel, range=[lo[0], hi[0]], ticksuffix=suffix, row=1, col=1)
    fig.update_yaxes(title_text=ylabel, scaleanchor="x", scaleratio=data.frame.aspect(0.5 * (lo[1] + hi[1])),
                     range=[lo[1], hi[1]], ticksuffix=suffix, row=1, col=1)
    fig.update_xaxes(title_text="time (s)", row=1, col=2)
    fig.update_xaxes(title_text="time (s)", row=2, col=2)
    fig.update_yaxes(title_text="distance (m)", rangemode="tozero", row=1, col=2)
    fig.update_yaxes(title_text="distance (km)", rangemode="tozero", row=2, col=2)
    return fig, frame_list


def plan_html(data: ReportData, *, frames: int = HTML_FRAMES, near_limit: float = NEAR_LIMIT) -> str:
    """The viewer as one self-contained HTML page (plotly.js embedded, works offline);
    the figure of :func:`plan_html_figure`, written without validating every frame again."""
    fig, frame_list = _viewer(data, frames, near_limit)
    page = fig.to_plotly_json()
    page["frames"] = frame_list
    return pio.to_html(page, include_plotlyjs=True, full_html=True, auto_play=False, config={"displaylogo": False},
                       validate=False)
