"""Maps people recognise: a geographic scenario is drawn in longitude/latitude with its
chart's land filled, in the PNG, the GIF and the HTML viewer."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from matplotlib.colors import to_rgba

from swarmplan.io.geo import transform_xy
from swarmplan.report import build_report_data, map_figure, plan_html, plan_html_figure
from swarmplan.report import style
from swarmplan.report.animation import SwarmAnimation
from swarmplan.report.figures import map_bounds

#: A script loaded from the network: the viewer would not work offline.
REMOTE_SCRIPT = re.compile(r"<script[^>]*\ssrc\s*=\s*[\"']?(?:https?:)?//", re.IGNORECASE)
EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def test_map_axes_in_lonlat(geo_data, geo_scenario):
    ax = map_figure(geo_data).axes[0]
    assert ax.get_xlabel().startswith("longitude") and ax.get_ylabel().startswith("latitude")
    # The view is in degrees around the scenario's place, metres kept square.
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    assert 174.0 < x0 < x1 < 174.3 and -35.3 < y0 < y1 < -35.0
    assert ax.get_aspect() == pytest.approx(1 / np.cos(np.radians(0.5 * (y0 + y1))), rel=1e-3)
    # Paths drawn where the local plane puts them on the Earth.
    u1 = next(a for a in ax.get_lines() if a.get_gid() == "path:U1")
    path_m = np.asarray(next(p for p in geo_data.plan["platforms"] if p["id"] == "U1")["path"])
    lonlat = transform_xy(path_m, geo_scenario["geo"]["local_crs"], "EPSG:4326")
    assert np.column_stack([u1.get_xdata(), u1.get_ydata()]) == pytest.approx(lonlat)


def test_local_scenario_keeps_km(data):
    ax = map_figure(data).axes[0]
    assert "km" in ax.get_xlabel() and "km" in ax.get_ylabel()


def test_chart_land_filled_distinct_from_keep_outs(geo_data, data):
    ax = map_figure(geo_data).axes[0]
    assert to_rgba(ax.get_facecolor()) == to_rgba(style.LAND_COLOR)  # outside the chart's water
    (water,) = [a for a in ax.patches if a.get_gid() == "water:sea"]
    assert to_rgba(water.get_facecolor()) == to_rgba(style.WATER_COLOR)
    chart = next(a for a in ax.patches if a.get_gid() == "keep_out:sea:0")  # named chart:...
    plain = next(a for a in ax.patches if a.get_gid() == "keep_out:sea:1")
    assert to_rgba(chart.get_facecolor()) == to_rgba(style.LAND_COLOR)
    assert to_rgba(plain.get_facecolor()) != to_rgba(style.LAND_COLOR)
    legend = [t.get_text() for t in ax.figure.legends[0].get_texts()]
    assert "land (chart)" in legend and "sea keep-out (USV)" in legend
    # Without chart fences nothing is drawn as land.
    plain_ax = map_figure(data).axes[0]
    assert to_rgba(plain_ax.get_facecolor()) != to_rgba(style.LAND_COLOR)
    assert not [a for a in plain_ax.patches if (a.get_gid() or "").startswith("water:")]


def test_gif_axes_in_lonlat(geo_data):
    anim = SwarmAnimation(geo_data)
    assert anim.ax.get_xlabel().startswith("longitude") and anim.ax.get_ylabel().startswith("latitude")
    k = geo_data.times.size // 2
    anim.update(k)
    u1 = next(m for m in anim.markers if m.get_gid() == "platform:U1")
    assert (u1.get_xdata()[0], u1.get_ydata()[0]) == pytest.approx(tuple(geo_data.map_positions[0, k]))
    lo, hi = map_bounds(geo_data)
    assert lo[0] <= u1.get_xdata()[0] <= hi[0] and lo[1] <= u1.get_ydata()[0] <= hi[1]


def test_html_axes_in_lonlat_and_offline(geo_data):
    fig = plan_html_figure(geo_data, frames=4)
    assert fig.layout.xaxis.title.text.startswith("longitude")
    assert fig.layout.yaxis.title.text.startswith("latitude")
    lo, hi = map_bounds(geo_data)
    assert tuple(fig.layout.xaxis.range) == pytest.approx((lo[0], hi[0]))
    assert fig.layout.yaxis.scaleratio == pytest.approx(1 / np.cos(np.radians(0.5 * (lo[1] + hi[1]))))
    names = [t.name for t in fig.data]
    assert "land (chart)" in names and "sea water (chart)" in names
    u1 = next(t for t in fig.data if t.name == "U1 (UAV)")
    assert 174.0 < min(u1.x) < max(u1.x) < 174.3
    page = plan_html(geo_data, frames=4)
    assert not REMOTE_SCRIPT.search(page)  # no http(s) script src: plotly.js is in the page
    assert "<script" in page and len(page) > 1_000_000


def test_chart_fences_named_when_resolved():
    """The loader names chart-derived fences ``chart:...``, which is what the report draws as land."""
    from swarmplan.io import load_scenario

    sc = load_scenario(EXAMPLES / "bay_of_islands" / "scenario.json").to_dict()
    sea, air = sc["domains"]["sea"], sc["domains"]["air"]
    assert sea["keep_in"]["name"] == "chart:bay_of_islands_land.gpkg"
    assert sea["keep_out"] and all(f["name"].startswith("chart:") for f in sea["keep_out"])
    assert "name" not in air["keep_out"][0]  # the no-fly circle is written in the scenario
    d = build_report_data(sc, {"scenario": sc["name"], "platforms": [
        {"id": p["id"], "domain": p["domain"], "speed_mps": p["speed_mps"], "path": [p["start"], p["finish"]]}
        for p in sc["platforms"]], "geo": sc["geo"]})
    ax = map_figure(d).axes[0]
    assert ax.get_xlabel().startswith("longitude")
    lands = [a for a in ax.patches if to_rgba(a.get_facecolor()) == to_rgba(style.LAND_COLOR)]
    assert len(lands) == len(sea["keep_out"])


def test_projected_crs_axes_in_its_units(geo_scenario, plan):
    """A scenario given in UTM (EPSG:32760) is drawn in UTM easting/northing, km."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from swarmplan.report.style import parse_tick

    scen = {**geo_scenario, "geo": {**geo_scenario["geo"], "crs": "EPSG:32760"}}
    fig = map_figure(build_report_data(scen, plan))
    FigureCanvasAgg(fig).draw()
    ax = fig.axes[0]
    assert ax.get_xlabel() == "easting (km, EPSG:32760)" and ax.get_ylabel() == "northing (km, EPSG:32760)"
    assert ax.get_aspect() == 1.0
    x0, x1 = ax.get_xlim()
    # The lake (0-15 km east of its plane's origin at 174.1 E) where UTM 60S puts it.
    e0 = transform_xy([[0.0, 0.0]], scen["geo"]["local_crs"], "EPSG:32760")[0, 0]
    assert e0 - 2_000 < x0 < x1 < e0 + 17_000
    ticks = [(t.get_loc(), parse_tick(t.label1.get_text())) for t in ax.xaxis.get_major_ticks()
             if x0 <= t.get_loc() <= x1 and t.label1.get_text()]
    assert ticks and all(v * 1000 == pytest.approx(loc) for loc, v in ticks)
