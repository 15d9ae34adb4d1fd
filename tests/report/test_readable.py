"""Figures a reader can trust: ticks at their true values, nothing clipped or overlapping,
every figure names its scenario, and failures are marked where they happen."""

from __future__ import annotations

import dataclasses

import copy

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.text import Text
from matplotlib.ticker import MultipleLocator

from swarmplan.report import FIGURES, build_report_data, convergence_figure, map_figure, plan_html_figure
from swarmplan.report.animation import SwarmAnimation
from swarmplan.report.figures import min_distance_figure, time_sequence_figure
from swarmplan.report.style import km_formatter, parse_tick
from swarmplan.timeline import positions_at


def _draw(fig):
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    return canvas.get_renderer()


def _tick_pairs(axis) -> list[tuple[float, float]]:
    """(location, printed value) of every labelled major tick inside the view."""
    lo, hi = sorted(axis.get_view_interval())
    return [(t.get_loc(), parse_tick(t.label1.get_text())) for t in axis.get_major_ticks()
            if t.label1.get_visible() and t.label1.get_text() and lo <= t.get_loc() <= hi]


def test_km_ticks_print_their_true_values():
    """A 2.5 km step printed with 0 decimals read -8, -5, -2, 0, 2, 5, 8."""
    fig = Figure()
    ax = fig.add_subplot()
    ax.set_xlim(-8000, 8000)
    ax.xaxis.set_major_locator(MultipleLocator(2500))
    ax.xaxis.set_major_formatter(km_formatter())
    _draw(fig)
    pairs = _tick_pairs(ax.xaxis)
    assert [v for _, v in pairs] == [-7.5, -5.0, -2.5, 0.0, 2.5, 5.0, 7.5]
    assert "\N{MINUS SIGN}7.5" in [t.get_text() for t in ax.get_xticklabels()]


@pytest.mark.parametrize("which", ["local", "geographic"])
def test_map_ticks_are_true_values(which, data, geo_data):
    d = data if which == "local" else geo_data
    fig = map_figure(d)
    _draw(fig)
    ax = fig.axes[0]
    scale = 1e3 if which == "local" else 1.0  # km labels for metres, degrees as they are
    for axis in (ax.xaxis, ax.yaxis):
        pairs = _tick_pairs(axis)
        assert len(pairs) >= 3
        for loc, value in pairs:
            assert value * scale == pytest.approx(loc, abs=1e-6 * scale)


def _convergence_plan(plan, best, penalty="feasibility"):
    n = len(best)
    hist = {"best_fitness": list(best), "best_att": list(best), "feasible_fraction": [1.0] * n,
            "first_feasible_generation": 0, "nfev": [50 * (k + 1) for k in range(n)]}
    return {**plan, "penalty": penalty, "history": hist}


@pytest.mark.parametrize("best", [np.linspace(620.0, 581.0, 40), np.geomspace(12000.0, 560.0, 40)],
                         ids=["narrow", "wide"])
def test_convergence_ticks_readable(best, scenario, plan):
    """Narrow log ranges get plain labels (not none, not 6x10^2) at their true values."""
    fig = convergence_figure(build_report_data(scenario, _convergence_plan(plan, best)))
    _draw(fig)
    ax = fig.axes[0]
    pairs = _tick_pairs(ax.yaxis)
    assert len(pairs) >= 3
    for loc, value in pairs:
        assert value == pytest.approx(loc, rel=1e-9)
    # The x axis counts evaluations, like the progress bar, and its labels are true too.
    assert fig.axes[-1].get_xlabel() == "evaluations"
    for loc, value in _tick_pairs(fig.axes[-1].xaxis):
        assert value == pytest.approx(loc)


@pytest.mark.parametrize("penalty", ["paper", "feasibility"])
def test_convergence_names_the_penalty_used(penalty, scenario, plan):
    fig = convergence_figure(build_report_data(scenario, _convergence_plan(plan, [700, 650, 600], penalty)))
    title = fig.axes[0].get_title()
    assert f"penalty '{penalty}'" in title
    other = "feasibility" if penalty == "paper" else "paper"
    assert f"'{other}'" not in title


def test_every_figure_names_its_scenario(scenario, plan):
    named = {**copy.deepcopy(scenario), "name": "zz-test-sound"}
    d = build_report_data(named, {**plan, "scenario": "zz-test-sound"})
    for name, build in FIGURES.items():
        fig = build(d)
        titles = [ax.get_title() for ax in fig.axes] + [fig._suptitle.get_text() if fig._suptitle else ""]
        assert any("zz-test-sound" in t for t in titles), name
    assert "zz-test-sound" in SwarmAnimation(d).ax.get_title()
    assert "zz-test-sound" in plan_html_figure(d, frames=3).layout.title.text


def _texts(fig):
    """Every text drawn: titles, axis labels, annotations, legend entries, and the tick
    labels of the ticks inside the view (matplotlib draws no others)."""
    out = []
    for ax in fig.axes:
        out += [ax.title, ax._left_title, ax._right_title, ax.xaxis.label, ax.yaxis.label, *ax.texts]
        for axis in (ax.xaxis, ax.yaxis):
            lo, hi = sorted(axis.get_view_interval())
            out += [t.label1 for t in axis.get_major_ticks() if lo <= t.get_loc() <= hi]
        if ax.get_legend():
            out += ax.get_legend().get_texts()
    for legend in fig.legends:
        out += legend.get_texts()
    return [t for t in out if t.get_visible() and t.get_text().strip()]


@pytest.mark.parametrize("which", ["local", "geographic", "infeasible"])
def test_no_text_clipped(which, data, geo_data, infeasible_data):
    """Every title, label, tick label, annotation and legend entry lies inside the figure."""
    d = {"local": data, "geographic": geo_data, "infeasible": infeasible_data}[which]
    for name, build in FIGURES.items():
        fig = build(d)
        renderer = _draw(fig)
        box = fig.bbox
        for t in _texts(fig):
            ext = t.get_window_extent(renderer)
            assert ext.x0 >= box.x0 - 1 and ext.x1 <= box.x1 + 1 and ext.y0 >= box.y0 - 1 \
                and ext.y1 <= box.y1 + 1, f"{name}: {t.get_text()!r} clipped at {ext}"


def test_departure_label_at_zero_inside_axes(data):
    fig = time_sequence_figure(data)
    renderer = _draw(fig)
    ax = fig.axes[0]
    first = next(p for p in data.platforms if p.departure_s == 0.0)
    label = next(t for t in ax.texts if t.get_gid() == f"departure_label:{first.id}")
    assert label.get_text() == "0.0 s"
    assert label.get_window_extent(renderer).x0 >= ax.get_window_extent(renderer).x0


def test_minimum_stated_in_legend_not_on_curve(data):
    fig = min_distance_figure(data)
    for ax, dom in zip(fig.axes, ("air", "sea")):
        curve, _ = data.min_distance(dom)
        legend = [t.get_text() for t in ax.get_legend().get_texts()]
        assert f"min {curve.min():.1f} m at t = {data.times[curve.argmin()]:.0f} s" in legend


def test_close_start_labels_do_not_overlap(scenario, plan_factory):
    """Starts 30-60 m apart (Bay of Islands' USVs) get stacked labels with leader lines."""
    scen = copy.deepcopy(scenario)
    x0, y0 = scen["platforms"][3]["start"]  # U4; the other USVs start next to it
    for k, p in enumerate(scen["platforms"][4:], start=1):
        p["start"] = [x0 + 30.0 * k, y0 + 40.0 * k]
    d = build_report_data(scen, plan_factory(scen))
    fig = map_figure(d)
    renderer = _draw(fig)
    ax = fig.axes[0]
    labels = [t for t in ax.texts if (t.get_gid() or "").startswith("start_label:")]
    assert len(labels) == len(scen["platforms"])
    boxes = [Text.get_window_extent(t, renderer) for t in labels]  # the text, not its leader line
    for i in range(len(boxes)):
        for j in range(i + 1, len(boxes)):
            assert not boxes[i].overlaps(boxes[j]), (labels[i].get_text(), labels[j].get_text())
    stacked = [t for t in labels if t.get_text() in {"U4", "U5", "U6", "U7"}]
    assert all(t.arrow_patch is not None for t in stacked)  # leader lines to the points


# ------------------------------------------------------------------ violations


def _gid_artists(fig, prefix):
    return [a for ax in fig.axes for a in ax.get_children() if (a.get_gid() or "").startswith(prefix)]


def test_violations_marked_where_they_happen(infeasible_data):
    # The check's failures, never the file's (the fixture's file lists only two, by hand).
    failures = infeasible_data.mission.failures
    assert len(failures) > 2
    fig = map_figure(infeasible_data)
    marks = _gid_artists(fig, "violation:")
    assert len(marks) == len(failures)
    for f, mark in zip(failures, sorted(marks, key=lambda a: int(a.get_gid().split(":")[1]))):
        xy = np.column_stack([mark.get_xdata(), mark.get_ydata()])
        assert xy == pytest.approx(np.asarray(f["where_m"]))
    # Legend names each failed constraint with its count.
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    counts = {c: sum(f["constraint"] == c for f in failures) for c in ("collision", "geofence")}
    assert all(f"{c} failure ({n})" in legend for c, n in counts.items())


def test_pair_failures_on_the_time_plots(infeasible_data):
    (col,) = [f for f in infeasible_data.mission.failures if f["constraint"] == "collision"]
    fig8 = min_distance_figure(infeasible_data)
    (mark,) = _gid_artists(fig8, "violation:")
    assert (mark.get_xdata()[0], mark.get_ydata()[0]) == pytest.approx((col["time_s"], col["distance_m"]))
    fig7 = time_sequence_figure(infeasible_data)
    (mark,) = _gid_artists(fig7, "violation:")
    assert list(mark.get_xdata()) == pytest.approx([col["time_s"]] * 2)
    rows = {p.id: k for k, p in enumerate(infeasible_data.platforms)}
    assert sorted(mark.get_ydata()) == sorted(rows[i] for i in col["platforms"])
    # A mission without failures has no marks at all.
    clean = dataclasses.replace(infeasible_data.mission, failures=[], feasible=True)
    assert not _gid_artists(map_figure(build_report_data(clean)), "violation:")


def test_violations_without_where_located_from_time(infeasible_data):
    """A failure entry without ``where_m`` (a structural one, say): a pair failure is placed from its time."""
    stripped = [{k: v for k, v in f.items() if k != "where_m"} for f in infeasible_data.mission.failures]
    d = build_report_data(dataclasses.replace(infeasible_data.mission, failures=stripped))
    (v,) = [v for v in d.violations if v.constraint == "collision"]
    by = {p.id: p for p in d.platforms}
    expect = [positions_at(by[i].motion_path, by[i].speed_mps, by[i].departure_s, [v.time_s])[0]
              for i in v.platforms]
    assert v.points_m == pytest.approx(np.array(expect))


def test_violation_marks_are_numbered_by_the_plans_failures(infeasible_data):
    # A failure with no place to draw (nothing locates it) is skipped, and the marks of
    # the others keep their own index in the plan's failures.
    failures = list(infeasible_data.mission.failures)
    unplaced = {"constraint": "turning", "platforms": [infeasible_data.platforms[0].id], "message": "no place"}
    mission = dataclasses.replace(infeasible_data.mission, failures=[unplaced, *failures])
    marks = _gid_artists(map_figure(build_report_data(mission)), "violation:")
    assert sorted(int(a.get_gid().split(":")[1]) for a in marks) == list(range(1, len(failures) + 1))
