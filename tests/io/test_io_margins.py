"""Fence margins (``fence_margin_m``): applied once at resolution, to every fence source,
recorded in the fences and in plans, and used by ``check``."""

from __future__ import annotations

import copy
import json
import subprocess
import sys

import numpy as np
import pytest
import shapely
from builders import open_water, platform
from io_samples import QGC_PLAN

from swarmplan import fences, load_scenario
from swarmplan.errors import ScenarioError
from swarmplan.io import resolve_scenario
from shapely.geometry import Polygon

from swarmplan.io.charts import CIRCUMSCRIBE, keep_in_polygon, keep_out_polygons, polygon_dict
from swarmplan.io.margins import DEFAULT_MARGIN_M, MITRE_LIMIT, apply_margin, written_fence
from swarmplan.planner import check, margin_changes

SQUARE = [[0, 0], [1000, 0], [1000, 1000], [0, 1000]]
ROCK = {"type": "polygon", "points": [[400, 400], [600, 400], [600, 600], [400, 600]]}
BUOY = {"type": "circle", "center": [200, 800], "radius": 50}


def lake(**domain) -> dict:
    raw = open_water([platform("S1", "sea", [100, 100], [900, 900], turn=10, safety=5)],
                     keep_in={"type": "polygon", "points": SQUARE}, keep_out=copy.deepcopy([ROCK, BUOY]))
    raw["domains"]["sea"].update(domain)
    return raw


def sea(raw: dict):
    return load_scenario(raw).domains["sea"]


def test_domain_margin_moves_every_inline_fence_to_its_safe_side():
    d = sea(lake(fence_margin_m=20))
    keep_in, rock, buoy = shapely.Polygon(d.keep_in.points), shapely.Polygon(d.keep_out[0].points), d.keep_out[1]
    # mitred offsets of squares are squares: exact areas
    assert keep_in.area == pytest.approx(960**2) and rock.area == pytest.approx(240**2)
    assert buoy.radius == 70 and buoy.outline_radius == 50
    assert d.keep_in.outline == [tuple(p) for p in SQUARE] and d.keep_out[0].applied_margin_m == 20
    assert d.fence_margins() == {"keep_in": 20.0, "keep_out": [20.0, 20.0]}


def test_a_circle_whose_radius_is_written_as_text_gets_its_margin():
    # YAML reads `radius: 1e3` as the text "1e3", which the model takes as 1000 m: the margin
    # skipped it, so routes kept no margin from that buoy and the plan said 0.
    raw = lake(fence_margin_m=20)
    raw["domains"]["sea"]["keep_out"][1]["radius"] = "50"
    buoy = sea(raw).keep_out[1]
    assert buoy.radius == 70 and buoy.outline_radius == 50 and buoy.applied_margin_m == 20


def test_fence_margin_overrides_the_domain_and_zero_changes_nothing():
    raw = lake(fence_margin_m=20)
    raw["domains"]["sea"]["keep_out"][1] = {**BUOY, "fence_margin_m": 0}
    raw["domains"]["sea"]["keep_in"] = {"type": "polygon", "points": SQUARE, "fence_margin_m": 5}
    d = sea(raw)
    assert d.keep_out[1].radius == 50 and d.keep_out[1].applied_margin_m is None
    assert shapely.Polygon(d.keep_in.points).area == pytest.approx(990**2)
    assert d.fence_margins() == {"keep_in": 5.0, "keep_out": [20.0, 0.0]}
    # no margin anywhere: the scenario is the paper's basic form, untouched
    assert resolve_scenario(lake(), ".") == lake()


def test_margins_are_the_mitred_offsets_of_the_fences_module():
    """apply_margin moves a polygon by swarmplan.fences's mitred offset (limit MITRE_LIMIT),
    whose guarantee is tested in tests/test_fences.py; a keep-in that splits keeps its
    largest part, one too thin for the margin is refused."""
    pts = [[0, 0], [400, 0], [400, 300], [200, 60], [0, 300]]
    poly = shapely.Polygon(pts)
    grown = shapely.Polygon(apply_margin({"type": "polygon", "points": pts}, "keep_out", 12.0, "f")["points"])
    assert shapely.symmetric_difference(grown, fences.grow(poly, 12.0, join=fences.MITRE,
                                                           mitre_limit=MITRE_LIMIT)).area < 1e-6
    shrunk = shapely.Polygon(apply_margin({"type": "polygon", "points": pts}, "keep_in", 12.0, "f")["points"])
    assert shrunk.exterior.distance(poly.exterior) >= 12.0 * (1 - fences.MITRE_SHORTFALL)
    with pytest.raises(ScenarioError, match="leaves nothing"):
        apply_margin({"type": "polygon", "points": pts}, "keep_in", 200.0, "f")
    assert MITRE_LIMIT > 1.0  # a bevel closer to the vertex than the margin would not be safe


@pytest.mark.parametrize(
    "where, value, match",
    [
        ("domain", -1, r"^domains\.sea\.fence_margin_m: must be a number of metres in \[0, 10000\], got -1$"),
        ("domain", float("nan"), r"^domains\.sea\.fence_margin_m: must be a number"),
        ("domain", float("inf"), r"^domains\.sea\.fence_margin_m: must be a number"),
        ("domain", True, r"^domains\.sea\.fence_margin_m: must be a number"),
        ("domain", "5", r"^domains\.sea\.fence_margin_m: must be a number"),
        ("domain", 1e6, r"^domains\.sea\.fence_margin_m: must be a number of metres in \[0, 10000\]"),
        ("keep_out", -0.5, r"^domains\.sea\.keep_out\[0\]\.fence_margin_m: must be a number"),
        ("domain", 500, r"^domains\.sea\.fence_margin_m: a 500 m margin leaves nothing of domains\.sea\.keep_in"),
    ],
)
def test_bad_margins_are_one_line_naming_the_field(where, value, match):
    raw = lake()
    if where == "domain":
        raw["domains"]["sea"]["fence_margin_m"] = value
    else:
        raw["domains"]["sea"]["keep_out"][0]["fence_margin_m"] = value
    with pytest.raises(ScenarioError, match=match):
        load_scenario(raw)


def test_a_circle_keep_in_that_the_margin_eats_is_refused():
    raw = lake()
    raw["domains"]["sea"]["keep_in"] = {"type": "circle", "center": [500, 500], "radius": 800, "fence_margin_m": 800}
    with pytest.raises(ScenarioError, match=r"keep_in\.fence_margin_m: a 800 m margin leaves nothing of "
                                            r"domains\.sea\.keep_in \(a circle of radius 800 m\)"):
        load_scenario(raw)


def test_a_start_inside_the_margin_says_so():
    raw = lake(fence_margin_m=150)
    with pytest.raises(ScenarioError, match=r"^platforms\[0\]\.start: .* outside the sea keep-in "
                                            r"\(the fence is shrunk by its 150 m fence margin\)$"):
        load_scenario(raw)
    raw = lake(fence_margin_m=5)
    raw["platforms"][0]["start"] = [398, 500]  # 2 m from the rock, inside its 5 m margin
    with pytest.raises(ScenarioError, match=r"inside sea keep_out\[0\] \(the fence is grown by its 5 m"):
        load_scenario(raw)


def test_resolving_twice_applies_the_margin_once():
    once = load_scenario(lake(fence_margin_m=20))
    twice = load_scenario(once.to_dict())
    assert twice.domains["sea"] == once.domains["sea"]


def test_qgc_fences_get_their_default_margin_and_the_domain_overrides_it(tmp_path, geo_scenario):
    (tmp_path / "f.plan").write_text(json.dumps(QGC_PLAN))
    raw = copy.deepcopy(geo_scenario)
    raw["domains"]["air"] = {"altitude_m": 300, "qgc_fence": "f.plan"}
    air = resolve_scenario(raw, tmp_path)["domains"]["air"]
    circle = next(f for f in air["keep_out"] if f["type"] == "circle")
    assert DEFAULT_MARGIN_M["qgc"] == 5.0
    assert circle["radius"] == pytest.approx(400.5 + 5.0) and circle["outline_radius"] == 400.5
    assert air["keep_in"]["applied_margin_m"] == 5.0 and air["qgc"]["fence_margin_m"] == 5.0
    raw["domains"]["air"]["fence_margin_m"] = 0
    air = resolve_scenario(raw, tmp_path)["domains"]["air"]
    assert next(f for f in air["keep_out"] if f["type"] == "circle")["radius"] == 400.5
    raw["domains"]["air"]["qgc_fence"] = {"path": "f.plan", "fence_margin_m": 30}
    air = resolve_scenario(raw, tmp_path)["domains"]["air"]  # the source's own margin wins
    assert next(f for f in air["keep_out"] if f["type"] == "circle")["radius"] == pytest.approx(430.5)


@pytest.mark.filterwarnings("ignore:'crs' was not provided")
def test_chart_fences_take_the_domain_margin(tmp_path):
    import pyogrio

    path = tmp_path / "rock.gpkg"
    pyogrio.raw.write(path, geometry=shapely.to_wkb([shapely.box(400, 400, 600, 600)]), field_data=[], fields=[],
                      layer="rock", driver="GPKG", geometry_type="Polygon", crs=None)
    raw = lake(fence_margin_m=20)
    raw["domains"]["sea"]["keep_out"] = [{"type": "file", "path": path.name}]
    (rock,) = resolve_scenario(raw, tmp_path)["domains"]["sea"]["keep_out"]
    assert rock["applied_margin_m"] == 20
    grown = 20 * CIRCUMSCRIBE + 0.001  # charts keep round joins, chords outside the margin
    assert shapely.Polygon(rock["points"]).bounds == pytest.approx((400 - grown, 400 - grown, 600 + grown, 600 + grown),
                                                                   abs=0.002)


def test_a_local_scenario_with_margins_loads_without_the_geographic_libraries():
    code = ("import sys, json; from swarmplan import load_scenario; "
            f"sc = load_scenario(json.loads({json.dumps(json.dumps(lake(fence_margin_m=20)))})); "
            "print(sc.domains['sea'].keep_out[1].radius, 'pyproj' in sys.modules, 'pyogrio' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["70.0", "False", "False"]


def _hand_plan(path) -> dict:
    return {"scenario": "hand", "platforms": [{"id": "S1", "path": path}]}


def test_check_applies_the_margin_and_plans_record_it():
    """A route 2 m from the rock passes without a margin and fails with a 5 m one."""
    path = [[100, 100], [398, 300], [398, 700], [900, 900]]  # along the rock's west side, 2 m off
    plain = check(lake(), _hand_plan(path))
    assert plain.platforms[0]["constraints"]["geofence"]
    assert plain.fence_margins_m == {"sea": {"keep_in": 0.0, "keep_out": [0.0, 0.0]}}
    strict = check(lake(fence_margin_m=5), _hand_plan(path))
    assert not strict.platforms[0]["constraints"]["geofence"]
    assert strict.fence_margins_m == {"sea": {"keep_in": 5.0, "keep_out": [5.0, 5.0]}}
    assert "fence_margins_m" in strict.to_dict()
    assert margin_changes(strict.fence_margins_m, plain.fence_margins_m) == [
        "sea: keep-in 5 m, keep-outs 5 m planned, keep-in 0 m, keep-outs 0 m checked"]
    assert margin_changes(None, plain.fence_margins_m) == []  # plans from before margins


def test_cli_check_notes_margins_that_differ_from_the_plan(cli, tmp_path):
    plan = check(lake(), _hand_plan([[100, 100], [100, 900], [900, 900]]))
    assert plan.feasible and plan.fence_margins_m["sea"]["keep_in"] == 0
    plan.write(tmp_path / "plan.json")
    (tmp_path / "strict.json").write_text(json.dumps(lake(fence_margin_m=5)))
    res = cli("check", tmp_path / "strict.json", tmp_path / "plan.json")
    assert res.returncode == 0, res.stderr
    assert ("note: fence margins differ from the plan's, checked with the scenario's: sea: keep-in 0 m, "
            "keep-outs 0 m planned, keep-in 5 m, keep-outs 5 m checked") in " ".join(res.stderr.split())
    assert "fence margins: sea: keep-in 5 m, keep-outs 5 m" in res.stdout
    assert margin_changes(plan.fence_margins_m, plan.fence_margins_m) == []


@pytest.mark.parametrize("bad", [5, {"sea": 5}, {"sea": {"keep_in": -1, "keep_out": []}},
                                 {"sea": {"keep_in": 0, "keep_out": [float("nan")]}}, {"sea": {"keep_in": True, "keep_out": []}}])
def test_a_plan_file_with_bad_margins_is_refused(bad):
    from swarmplan.plan import Plan

    with pytest.raises(ScenarioError, match=r"^plan\.fence_margins_m: must map each domain"):
        Plan.from_dict({**_hand_plan([[0, 0], [1, 1]]), "fence_margins_m": bad})


def _star(rng, n: int, radius: float) -> shapely.Polygon:
    """A star-shaped polygon with spikes and shallow notches (sharp convex and reflex corners)."""
    angles = np.sort(rng.uniform(0, 2 * np.pi, n))
    radii = radius * rng.uniform(0.35, 1.0, n)
    radii[::5] *= 0.995  # notches shallower than GEOS's 1 % input simplification
    return shapely.Polygon(np.c_[radii * np.cos(angles), radii * np.sin(angles)]).buffer(0)


@pytest.mark.parametrize("seed", range(6))
def test_a_reopened_chart_fence_is_an_opening_of_the_water_and_a_closing_of_the_land(seed):
    """Chart fences made from known water and land, moved back by m': the keep-in stays in the
    water and the keep-out around the land, and each is at least m' from the fence it came from."""
    rng = np.random.default_rng(seed)
    margin, simplify = float(rng.uniform(5, 60)), float(rng.uniform(0, 4))
    known = margin - simplify
    m_new = known - max(0.01, 0.025 * known)
    water, land = _star(rng, 40, 2000.0), _star(rng, 25, 400.0)
    k = keep_in_polygon(water, margin, 0.0, simplify)
    (o,) = keep_out_polygons([land], margin, 0.0, simplify)
    for role, fence, orig in (("keep_in", k, water), ("keep_out", o, land)):
        chart = polygon_dict(shapely.Polygon(fence.exterior), margin, simplify)
        out = written_fence(chart, role)
        assert out["margin_m"] == pytest.approx(m_new) and out["margin_inside_m"] == pytest.approx(margin - m_new)
        exported, given = shapely.Polygon(out["points"]), shapely.Polygon(chart["points"])
        assert len(out["points"]) > len(chart["points"])  # round joins add vertices
        if role == "keep_in":
            assert Polygon(orig.exterior).buffer(1e-6).covers(exported)  # inside the water (an opening)
            assert exported.covers(given) and exported.exterior.distance(given) >= m_new - 1e-6
        else:
            assert exported.covers(orig)  # still around the land (a closing)
            assert given.covers(exported) and given.exterior.distance(exported) >= m_new - 1e-6
        # without a role (figures) the fence stays as it is, its margin inside
        assert written_fence(chart)["points"] == chart["points"] and written_fence(chart)["margin_m"] == 0.0
    # a chart margin within its simplification leaves nothing to take out
    assert written_fence(polygon_dict(k, 10.0, 10.0), "keep_in")["margin_inside_m"] == 10.0
