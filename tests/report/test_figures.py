"""The PNG figures show what the paper's Figures 5-9 show."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from swarmplan.report import (FIGURES, GIF_NAME, HTML_NAME, convergence_figure, map_figure,
                              max_distance_figure, min_distance_figure, time_sequence_figure,
                              write_report)
from swarmplan.report.data import build_report_data
from swarmplan.report.style import parse_tick


def _gids(ax, prefix):
    return [a for a in ax.get_children() if (a.get_gid() or "").startswith(prefix)]


def _ref_y(ax, gid):
    (line,) = [a for a in ax.get_lines() if a.get_gid() == gid]
    ys = np.unique(line.get_ydata())
    assert ys.size == 1
    return float(ys[0])


def test_map(data, scenario):
    fig = map_figure(data)
    (ax,) = fig.axes
    assert ax.get_aspect() == 1.0
    paths = [a for a in ax.get_lines() if (a.get_gid() or "").startswith("path:")]
    assert len(paths) == len(scenario["platforms"])
    # km ticks: the data are metres, the labels kilometres.
    fig.canvas.draw()
    labels = [t.get_text() for t in ax.get_xticklabels() if t.get_text()]
    values = [parse_tick(t) for t in labels]
    assert max(values) <= 20 and ax.get_xlim()[1] > 10_000
    assert "km" in ax.get_xlabel() and "km" in ax.get_ylabel()
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    for p in scenario["platforms"]:
        assert any(t.startswith(p["id"] + " ") for t in legend)
    for dom in scenario["domains"]:
        assert any(t.startswith(f"{dom} keep-in") for t in legend)
        assert any(t.startswith(f"{dom} keep-out") for t in legend)
    assert {"start", "finish"} <= set(legend)
    # Every fence is drawn, air and sea keep-out in different colours.
    n_out = {d: len(s["keep_out"]) for d, s in scenario["domains"].items()}
    colours = {}
    for dom, n in n_out.items():
        patches = _gids(ax, f"keep_out:{dom}:")
        assert len(patches) == n
        colours[dom] = patches[0].get_edgecolor()
        assert len(_gids(ax, f"keep_in:{dom}")) == 1
    assert colours["air"] != colours["sea"]
    # UAV and USV paths have different line styles.
    style = {p.get_gid()[5:]: p.get_linestyle() for p in paths}
    assert style["U1"] != style["U4"]
    # Waypoints are marked at the interior points only.
    u2 = next(p for p in paths if p.get_gid() == "path:U2")
    assert list(u2.get_markevery()) == [1, 2]
    # Platform labels are drawn at the start points.
    texts = {t.get_text() for t in ax.texts}
    assert {p["id"] for p in scenario["platforms"]} <= texts


def test_map_draws_flown_paths(scenario, flown_plan):
    ax = map_figure(build_report_data(scenario, flown_plan)).axes[0]
    assert len(_gids(ax, "flown:")) == len(scenario["platforms"])
    assert len(_gids(ax, "path:")) == len(scenario["platforms"])


def test_convergence(data, plan):
    fig = convergence_figure(data)
    ax = fig.axes[0]
    assert ax.get_yscale() == "log"
    best = next(a for a in ax.get_lines() if a.get_gid() == "best_fitness")
    assert len(best.get_ydata()) == len(plan["history"]["best_fitness"])
    att = next(a for a in ax.get_lines() if a.get_gid() == "best_att")
    assert np.isnan(att.get_ydata()[0]) and np.isfinite(att.get_ydata()[-1])
    mark = next(a for a in ax.get_lines() if a.get_gid() == "first_feasible")
    g0 = plan["history"]["first_feasible_generation"]
    assert list(mark.get_xdata()) == [g0]
    assert any(str(g0) in t.get_text() for t in ax.get_legend().get_texts())
    assert fig.axes[-1].get_xlabel() == "generation"


def test_convergence_first_feasible_derived(scenario, plan):
    plan = {**plan, "history": {k: v for k, v in plan["history"].items()
                                if k != "first_feasible_generation"}}
    ax = convergence_figure(build_report_data(scenario, plan)).axes[0]
    mark = next(a for a in ax.get_lines() if a.get_gid() == "first_feasible")
    assert list(mark.get_xdata()) == [plan["history"]["best_att"].index(
        next(v for v in plan["history"]["best_att"] if v is not None))]


def test_time_sequence(data, plan):
    ax = time_sequence_figure(data).axes[0]
    rows = _gids(ax, "row:")
    assert len(rows) == len(plan["platforms"])
    labels = [t.get_text() for t in ax.get_yticklabels()]
    assert len(labels) == len(plan["platforms"])
    for row, p in zip(rows, plan["platforms"]):
        assert row.get_gid() == f"row:{p['id']}"
        assert labels[int(row.get_ydata()[0])].startswith(p["id"])
        assert list(row.get_xdata()) == pytest.approx([p["departure_s"], p["arrival_s"]])
    assert ax.get_xlabel() == "time (s)"


def test_min_distance(data, plan):
    fig = min_distance_figure(data)
    assert len(fig.axes) == 2  # one per domain
    for ax, dom in zip(fig.axes, ("air", "sea")):
        assert _ref_y(ax, f"safety:{dom}") == 200.0
        curve = next(a for a in ax.get_lines() if a.get_gid() == f"min_distance:{dom}")
        pairs = [q for q in plan["pairs"] if q["same_domain"]
                 and next(p for p in plan["platforms"] if p["id"] == q["between"][0])["domain"] == dom]
        # Sampled finely, the curve's minimum matches the plan's pair minima.
        assert np.min(curve.get_ydata()) == pytest.approx(min(q["min_distance_m"] for q in pairs), abs=15)


def test_max_distance(data):
    fig = max_distance_figure(data)
    ax = fig.axes[0]
    assert _ref_y(ax, "range:air-air") == 12000.0
    assert _ref_y(ax, "range:sea-sea") == 5000.0
    assert _ref_y(ax, "range:air-sea") == 10000.0
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    for name in ("UAV-UAV", "USV-USV", "UAV-USV"):
        assert any(name in t for t in legend)
    assert len(_gids(ax, "max_distance:")) == 3


def test_pairs_derived_from_scenario(scenario, plan_factory):
    """A plan without ``pairs`` gets ranges and overrides from the scenario."""
    scen = {**scenario, "communication_overrides": [{"between": ["U1", "U7"], "range_m": None},
                                                    {"between": ["U4", "U5"], "range_m": 3000}]}
    data = build_report_data(scen, plan_factory(scen, with_pairs=False))
    by = {tuple(data.ids[i] for i in (p.i, p.j)): p for p in data.pairs}
    assert by["U1", "U7"].range_m is None
    assert by["U4", "U5"].range_m == 3000 and by["U4", "U5"].safe_distance_m == 200
    assert by["U1", "U4"].safe_distance_m is None and by["U1", "U4"].range_m == 10000
    assert data.max_distance(("sea", "sea"))[1] == [3000.0, 5000.0]


def test_write_report(tmp_path, scenario, plan):
    paths = write_report(scenario, plan, tmp_path, gif=False, html=False, dpi=200)
    assert [p.name for p in paths] == list(FIGURES)
    for p in paths:
        with Image.open(p) as im:
            assert im.format == "PNG"
            assert im.info["dpi"][0] == pytest.approx(200, abs=1)
            assert im.width >= 1200
            # Not blank: many colours.
            assert len(im.convert("RGB").getcolors(1 << 20)) > 50
    assert not list(tmp_path.glob(".*"))  # no temporary files left behind
    assert not (tmp_path / GIF_NAME).exists() and not (tmp_path / HTML_NAME).exists()


def test_write_report_without_history(tmp_path, scenario, plan):
    plan = {k: v for k, v in plan.items() if k != "history"}
    names = [p.name for p in write_report(scenario, plan, tmp_path, gif=False, html=False, dpi=60)]
    assert "fig6_convergence.png" not in names and "fig5_map.png" in names


def test_convergence_counts_evaluations_like_the_progress_bar(scenario, plan):
    hist = plan["history"]
    nfev = [100 + 37 * k for k in range(len(hist["best_fitness"]))]  # uneven generations, as L-SHADE's
    plan = {**plan, "penalty": "paper", "history": {**hist, "nfev": nfev}}
    fig = convergence_figure(build_report_data(scenario, plan))
    ax = fig.axes[0]
    best = next(a for a in ax.get_lines() if a.get_gid() == "best_fitness")
    assert list(best.get_xdata()) == nfev
    assert fig.axes[-1].get_xlabel() == "evaluations" and ax.get_xlim()[1] == nfev[-1]
    mark = next(a for a in ax.get_lines() if a.get_gid() == "first_feasible")
    assert list(mark.get_xdata()) == [nfev[hist["first_feasible_generation"]]]
    assert "penalty 'paper': eq. 18 penalty" in ax.get_title()


def test_two_domains_of_one_kind_are_told_apart():
    import swarmplan
    from builders import BIG, platform
    from swarmplan.report.data import build_report_data
    from swarmplan.report.figures import max_distance_figure, min_distance_figure

    keep_in = {"type": "polygon", "points": BIG}
    raw = {"name": "two-air", "time_step_s": 5.0,
           "domains": {"high": {"kind": "air", "keep_in": keep_in}, "low": {"kind": "air", "keep_in": keep_in}},
           "communication_range_m": {"high-high": 20000, "low-low": 20000, "high-low": 20000},
           "platforms": [platform("H1", "high", [0, 0], [5000, 0], speed=20.0),
                         platform("H2", "high", [0, 800], [5000, 800], speed=20.0),
                         platform("L1", "low", [0, 3000], [5000, 3000], speed=20.0),
                         platform("L2", "low", [0, 3800], [5000, 3800], speed=20.0)]}
    from swarmplan.planner import checked_mission

    sc = swarmplan.load_scenario(raw)
    data = build_report_data(checked_mission(sc, swarmplan.plan(sc, seed=1, max_evaluations=200)))
    fig8 = min_distance_figure(data)
    assert [ax.get_ylabel() for ax in fig8.axes] == ["UAV-UAV (high) (m)", "UAV-UAV (low) (m)"]
    labels = [line.get_label() for ax in max_distance_figure(data).axes for line in ax.get_lines()
              if (line.get_gid() or "").startswith("max_distance:")]
    assert len(set(labels)) == len(labels) == 3 and any("(high-low)" in t for t in labels)
