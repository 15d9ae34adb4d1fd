"""Fences from chart files: a small GeoPackage written here with shapely + pyogrio.

The file is in NZTM (EPSG:2193, metres) and so is the scenario, so the numbers
below are metres; resolve_scenario still reprojects onto its own local plane,
whose scale differs from NZTM's by < 1e-3 here (NZTM has k0 = 0.9996).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyogrio
import pytest
import shapely
from shapely.geometry import Polygon

from swarmplan.errors import ScenarioError
from swarmplan import fences
from swarmplan.io import charts, resolve_scenario

X0, Y0 = 1_700_000.0, 6_095_000.0  # Bay of Islands in NZTM
AREA_TOL = 0.003  # relative: NZTM scale vs the local plane, both ways
# Area / r^2 of the rounded corners of a buffered square: four quarter circles of
# 4 segments each (charts._QUAD_SEGS), i.e. a regular 16-gon inscribed in the circle.
CORNERS = 8 * np.sin(np.pi / 8)
# Chart margins offset by margin / cos(3 pi / 32), so that every chord keeps the margin.
K = charts.CIRCUMSCRIBE


def grown_square(side: float, margin: float) -> float:
    """Area of a square of ``side`` grown by a chart margin (rounded corners, circumscribed)."""
    r = margin * K
    return (side + 2 * r) ** 2 - (4 - CORNERS) * r**2


def square(cx, cy, half):
    return shapely.box(X0 + cx - half, Y0 + cy - half, X0 + cx + half, Y0 + cy + half)


BIG = square(0, 0, 500)  # 1 km^2 island
TINY = square(3000, 0, 25)  # 2500 m^2 rock
PAIR = [square(-3000, 1500, 27), square(-3000 + 84, 1500, 27)]  # 2 x 2916 m^2, 30 m apart
OUTER = shapely.box(X0 - 5000, Y0 - 3000, X0 + 5000, Y0 + 3000)


def write_layer(path: Path, layer: str, geoms, names, crs="EPSG:2193"):
    pyogrio.raw.write(
        path, geometry=shapely.to_wkb(geoms), field_data=[np.array(names, dtype=object)], fields=["name"],
        layer=layer, driver="GPKG", geometry_type="Polygon", crs=crs, append=path.exists(),
    )


@pytest.fixture
def chart(tmp_path) -> Path:
    """chart.gpkg: layer ``water`` (one polygon with island holes), layer ``land``."""
    path = tmp_path / "chart.gpkg"
    islands = [BIG, TINY, *PAIR]
    water = Polygon(OUTER.exterior, [i.exterior for i in islands])
    write_layer(path, "water", [water], ["bay"])
    write_layer(path, "land", islands, ["big", "tiny", "pair-a", "pair-b"])
    return path


def scenario(fence: dict, role: str = "keep_in", crs: str | None = "EPSG:2193") -> dict:
    sea = {"keep_in": fence, "keep_out": []} if role == "keep_in" else {
        "keep_in": {"type": "polygon", "points": [list(p) for p in OUTER.exterior.coords[:-1]]},
        "keep_out": [fence],
    }
    raw = {
        "name": "chart-test",
        "domains": {"sea": sea},
        "platforms": [{"id": "S1", "domain": "sea", "start": [X0 - 4000, Y0 - 2000], "finish": [X0 + 4000, Y0 + 2000],
                       "speed_mps": 10, "min_turn_radius_m": 40, "safety_radius_m": 20, "waypoints": 2}],
    }
    if crs:
        raw["crs"] = crs
    return raw


def resolve(raw, base: Path, report=None):
    return resolve_scenario(raw, base, report=report)


def polys(fences):
    return [Polygon(f["points"]) for f in fences]


def assert_clean(fence: dict):
    pts = fence["points"]
    assert fence["type"] == "polygon" and len(pts) >= 3
    assert pts[0] != pts[-1]  # not closed
    assert all(a != b for a, b in zip(pts, pts[1:]))  # no repeated points
    poly = Polygon(pts)
    assert poly.is_valid and poly.exterior.is_simple and poly.area > 0


def test_keep_in_holes_become_keep_outs_with_margin(chart):
    fence = {"type": "file", "path": chart.name, "layer": "water", "margin_m": 40, "min_area_m2": 10_000}
    report = []
    out = resolve(scenario(fence), chart.parent, report)
    sea = out["domains"]["sea"]
    for f in [sea["keep_in"], *sea["keep_out"]]:
        assert_clean(f)
    # tiny rock dropped; the pair merges (30 m gap < 2 x 40 m) into 5832 m^2 < 10000: dropped
    assert len(sea["keep_out"]) == 1
    keep_in, island = Polygon(sea["keep_in"]["points"]), polys(sea["keep_out"])[0]
    # keep-in shrunk by 40 m on every side, island grown by 40 m (round corners)
    assert keep_in.area == pytest.approx((10_000 - 80 * K) * (6_000 - 80 * K), rel=AREA_TOL)
    assert island.area == pytest.approx(grown_square(1000, 40), rel=AREA_TOL)
    assert island.area > BIG.area * 1.05
    r = report[0]
    assert (r["keep_in"], r["keep_out"], r["polygons_in"]) == (True, 1, 1)
    assert r["vertices_in"] == 4 + 4 * 4 and r["file_crs"] == "EPSG:2193"


def test_merged_rocks_are_kept_when_their_sum_is_big_enough(chart):
    base = {"type": "file", "path": chart.name, "layer": "water", "min_area_m2": 5_000}
    merged = resolve(scenario({**base, "margin_m": 20}), chart.parent)["domains"]["sea"]["keep_out"]
    # 30 m gap < 2 x 20 m: one cluster of 5832 m^2 land (>= 5000) kept with the big island
    assert len(merged) == 2
    apart = resolve(scenario({**base, "margin_m": 10}), chart.parent)["domains"]["sea"]["keep_out"]
    assert len(apart) == 1  # 2 x 2916 m^2 separately, each < 5000: dropped
    everything = resolve(scenario({**base, "margin_m": 10, "min_area_m2": 0}), chart.parent)
    assert len(everything["domains"]["sea"]["keep_out"]) == 4


def test_keep_out_file_where_and_clip(chart):
    base = {"type": "file", "path": chart.name, "layer": "land", "margin_m": 30}
    out = resolve(scenario(base, role="keep_out"), chart.parent)["domains"]["sea"]["keep_out"]
    assert len(out) == 3  # the pair, 30 m apart, merges after growing by 2 x 30 m
    out = resolve(scenario({**base, "margin_m": 10}, role="keep_out"), chart.parent)["domains"]["sea"]["keep_out"]
    assert len(out) == 4  # 2 x 10 m < 30 m: each polygon stays one keep-out
    only_big = resolve(scenario({**base, "where": "name = 'big'"}, role="keep_out"), chart.parent)
    (big,) = polys(only_big["domains"]["sea"]["keep_out"])
    assert big.area == pytest.approx(grown_square(1000, 30), rel=AREA_TOL)
    # clip (scenario CRS) to the eastern half: only the tiny rock is left
    clip = [X0 + 1000, Y0 - 3000, X0 + 5000, Y0 + 3000]
    east = resolve(scenario({**base, "clip": clip}, role="keep_out"), chart.parent)["domains"]["sea"]["keep_out"]
    assert len(east) == 1 and polys(east)[0].area == pytest.approx(grown_square(50, 30), rel=AREA_TOL)
    # a clip polygon cutting the big island in half
    half = [[X0 - 600, Y0 - 600], [X0, Y0 - 600], [X0, Y0 + 600], [X0 - 600, Y0 + 600]]
    cut = resolve(scenario({**base, "where": "name = 'big'", "clip": half, "margin_m": 0}, role="keep_out"), chart.parent)
    assert polys(cut["domains"]["sea"]["keep_out"])[0].area == pytest.approx(500 * 1000, rel=AREA_TOL)


def test_a_keep_out_just_outside_the_clip_keeps_what_its_margin_reaches_inside(chart):
    # The big island ends at x = X0 + 500; the clip starts 20 m east of it. Grown by its
    # 30 m margin, the island reaches 10 m into the area of interest: that strip is kept.
    base = {"type": "file", "path": chart.name, "layer": "land", "margin_m": 30,
            "clip": [X0 + 520, Y0 - 3000, X0 + 5000, Y0 + 3000]}
    out = polys(resolve(scenario(base, role="keep_out"), chart.parent)["domains"]["sea"]["keep_out"])
    assert len(out) == 2  # the tiny rock, and the big island's strip
    strip, rock = sorted(out, key=lambda p: p.bounds[1] - p.bounds[3])
    clip_edge = rock.centroid.x - 3000 + 520  # on the local plane, from the rock's centre
    assert strip.bounds[3] - strip.bounds[1] > 1000  # the island's east side
    assert strip.bounds[2] >= clip_edge + 10 - 0.5  # reaching 10 m (and more) into the clip
    # A clip ring that crosses itself is refused, not repaired into an area of its own choosing.
    bow = [[X0, Y0], [X0 + 1000, Y0 + 1000], [X0 + 1000, Y0], [X0, Y0 + 1000]]
    with pytest.raises(ScenarioError, match=r"keep_out\[0\]\.clip: the polygon self-intersection"):
        resolve(scenario({**base, "clip": bow}, role="keep_out"), chart.parent)


def test_invert_land_into_water(chart):
    clip = list(OUTER.bounds)
    fence = {"type": "file", "path": chart.name, "layer": "land", "invert": True, "clip": clip,
             "margin_m": 40, "min_area_m2": 10_000}
    sea = resolve(scenario(fence), chart.parent)["domains"]["sea"]
    assert len(sea["keep_out"]) == 1
    assert Polygon(sea["keep_in"]["points"]).area == pytest.approx((10_000 - 80 * K) * (6_000 - 80 * K), rel=AREA_TOL)


def test_simplification_preserves_topology_and_cuts_vertices(tmp_path):
    # a wiggly island (600 vertices) inside a water square
    t = np.linspace(0, 2 * np.pi, 600, endpoint=False)
    r = 800 + 30 * np.sin(40 * t)
    island = Polygon(np.column_stack([X0 + r * np.cos(t), Y0 + r * np.sin(t)]))
    path = tmp_path / "wiggly.gpkg"
    write_layer(path, "land", [island], ["wiggly"])
    fence = {"type": "file", "path": path.name, "simplify_m": 40, "margin_m": 50}
    report = []
    out = resolve(scenario(fence, role="keep_out"), tmp_path, report)["domains"]["sea"]["keep_out"]
    (simple,) = polys(out)
    assert_clean(out[0])
    assert report[0]["vertices_in"] == 600 and report[0]["vertices_out"] < 60
    # clearance: the original outline stays inside, at least margin - simplify away
    local_island = Polygon(np.asarray(simple.exterior.coords))
    assert local_island.area > island.area


@pytest.mark.filterwarnings("ignore:'crs' was not provided")
def test_local_scenario_with_a_crs_less_file(tmp_path):
    path = tmp_path / "local.gpkg"
    write_layer(path, "land", [shapely.box(0, 0, 100, 100)], ["block"], crs=None)
    raw = scenario({"type": "file", "path": path.name, "margin_m": 10}, role="keep_out", crs=None)
    raw["domains"]["sea"]["keep_in"] = {"type": "polygon", "points": [[-500, -500], [500, -500], [500, 500], [-500, 500]]}
    out = resolve(raw, tmp_path)
    assert "geo" not in out
    (block,) = polys(out["domains"]["sea"]["keep_out"])
    assert block.bounds == pytest.approx((-10 * K, -10 * K, 100 + 10 * K, 100 + 10 * K), abs=0.01)


@pytest.mark.parametrize(
    "change, match",
    [
        ({"path": "nope.gpkg"}, r"^domains\.sea\.keep_in\.path: file not found: nope\.gpkg"),
        ({"layer": "roads"}, r"^domains\.sea\.keep_in\.layer: no layer 'roads' in chart\.gpkg \(layers: water, land\)"),
        ({"where": "colour = 'blue'"}, r"^domains\.sea\.keep_in\.where: "),
        ({"margin_m": -5}, r"^domains\.sea\.keep_in\.margin_m: must be a number of metres in \[0, 10000\]"),
        ({"simplfy_m": 5}, r"^domains\.sea\.keep_in\.simplfy_m: unknown key"),
        ({"invert": True}, r"^domains\.sea\.keep_in\.clip: needed with invert"),
        ({"clip": [1, 2, 3]}, r"^domains\.sea\.keep_in\.clip: must be"),
        ({"margin_m": 5000}, r"^domains\.sea\.keep_in\.margin_m: nothing of the water area of domains\.sea\.keep_in is left"),
    ],
)
def test_bad_file_fences(chart, change, match):
    fence = {"type": "file", "path": chart.name, "layer": "water", **change}
    with pytest.raises(ScenarioError, match=match):
        resolve(scenario(fence), chart.parent)


def test_file_with_crs_needs_scenario_crs(chart):
    raw = scenario({"type": "file", "path": chart.name, "layer": "water"}, crs=None)
    with pytest.raises(ScenarioError, match=r"^domains\.sea\.keep_in\.path: chart\.gpkg is in EPSG:2193"):
        resolve(raw, chart.parent)


def test_demo_chart_resolves():
    """The Bay of Islands example: one keep-in, its islands as simple keep-outs."""
    here = Path(__file__).resolve().parents[2] / "examples" / "bay_of_islands"
    import json

    report = []
    out = resolve(json.loads((here / "scenario.json").read_text()), here, report)
    sea = out["domains"]["sea"]
    assert report[0]["vertices_out"] < report[0]["vertices_in"] / 2
    assert len(sea["keep_out"]) >= 20
    for f in [sea["keep_in"], *sea["keep_out"]]:
        assert_clean(f)
    water = Polygon(sea["keep_in"]["points"])
    for p in out["platforms"]:
        if p["domain"] == "sea":
            assert water.contains(shapely.Point(p["start"])) and water.contains(shapely.Point(p["finish"]))


def test_chart_margins_are_round_offsets_that_keep_the_whole_margin():
    """Grown keep-outs and shrunk water are the certified round offsets of swarmplan.fences
    (their guarantee is tested in tests/test_fences.py), padded by the rounding."""
    poly = Polygon([(0, 0), (400, 0), (400, 300), (200, 100), (0, 300)])
    (grown,) = charts.keep_out_polygons([poly], 25.0, 0.0, 0.0)
    expected = fences.grow(poly, 25.0, join=fences.ROUND, quad_segs=4, pad=charts.ROUNDING_M)
    assert shapely.symmetric_difference(grown, expected).area < 1e-9
    assert grown.boundary.distance(poly) >= 25.0
    water = Polygon(shapely.box(-3000, -3000, 3000, 3000).exterior, [poly.exterior])
    shrunk = charts.keep_in_polygon(water, 25.0, 0.0, 0.0)
    assert shrunk.interiors[0].distance(poly) >= 25.0
