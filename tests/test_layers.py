"""Altitude layers: validation, the layer assignment, 3-D links, plans and their files."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

import reference
import swarmplan
from swarmplan.errors import ScenarioError
from swarmplan.layers import assign_layers
from swarmplan.limits import PairLimits
from swarmplan.problem import Problem
from swarmplan.scenario import validate_scenario

LOCAL_CRS = "+proj=tmerc +lat_0=-35.2 +lon_0=174.1 +k=1 +x_0=0 +y_0=0 +datum=WGS84 +units=m +no_defs"
SQUARE = {"type": "polygon", "points": [[-4000, -4000], [4000, -4000], [4000, 4000], [-4000, 4000]]}


def _aircraft(k, start, finish, **extra):
    return {"id": f"A{k}", "domain": "air", "start": list(start), "finish": list(finish), "speed_mps": 20.0 + k % 3,
            "min_turn_radius_m": 30, "safety_radius_m": 50, "waypoints": 1, **extra}


def _scenario(platforms, layers=(60, 90, 120), vsep=30.0, link=None, boats=(), **air):
    domains = {"air": {"kind": "air", "keep_in": SQUARE, **air}}
    if layers is not None:
        domains["air"].update(altitude_layers_m=list(layers), vertical_separation_m=vsep)
    ranges = {"air-air": link}
    if boats:
        domains["sea"] = {"kind": "surface", "keep_in": SQUARE}
        ranges.update({"air-sea": link, "sea-sea": None})
    return {"name": "layers", "time_step_s": 1.0, "domains": domains, "platforms": [*platforms, *boats],
            "communication_range_m": ranges, "tolerance": {"delay_s": 0, "speed_pct": 0}}


def _crossing(n, radius=2000.0):
    """n aircraft on a circle, each flying to the opposite point: everyone crosses everyone."""
    out = []
    for k in range(n):
        a = 2 * math.pi * k / n
        s = (radius * math.cos(a), radius * math.sin(a))
        out.append(_aircraft(k, s, (-s[0], -s[1])))
    return out


# -- bad input -----------------------------------------------------------------------

@pytest.mark.parametrize("change, field, words", [
    (lambda d: d["domains"]["sea"].update(altitude_layers_m=[60], vertical_separation_m=30),
     "domains.sea.altitude_layers_m", "only an air domain"),
    (lambda d: d["domains"]["air"].update(vertical_separation_m=0), "vertical_separation_m", "> 0"),
    (lambda d: d["domains"]["air"].update(vertical_separation_m=-5), "vertical_separation_m", "> 0"),
    (lambda d: d["domains"]["air"].pop("vertical_separation_m"), "vertical_separation_m", "needed"),
    (lambda d: d["domains"]["air"].update(altitude_layers_m=[]), "altitude_layers_m", "must not be empty"),
    (lambda d: d["domains"]["air"].update(altitude_layers_m=[60, 60]), "altitude_layers_m", "twice"),
    (lambda d: d["domains"]["air"].update(altitude_layers_m=[-10, 60]), "altitude_layers_m", ">= 0"),
    (lambda d: d["domains"]["air"].update(altitude_m=100), "domains.air.altitude_m", "not both"),
    (lambda d: d["platforms"][0].update(altitude_m=75), "platforms[0].altitude_m", "not one of"),
    (lambda d: d["platforms"][2].update(altitude_m=60), "platforms[2].altitude_m", "no altitude_layers_m"),
])
def test_bad_layers_are_refused_naming_the_field(change, field, words):
    d = _scenario(_crossing(2), boats=[{"id": "B0", "domain": "sea", "start": [0, -3000], "finish": [0, 3000],
                                        "speed_mps": 8, "min_turn_radius_m": 10, "safety_radius_m": 10,
                                        "waypoints": 1}], link=6000)
    change(d)
    with pytest.raises(ScenarioError) as err:
        validate_scenario(d)
    msg = str(err.value)
    assert "\n" not in msg and field in msg and words in msg, msg


def test_vertical_separation_without_layers_is_refused():
    d = _scenario(_crossing(2), layers=None)
    d["domains"]["air"]["vertical_separation_m"] = 30
    with pytest.raises(ScenarioError, match="vertical_separation_m: needs altitude_layers_m"):
        validate_scenario(d)


def test_cli_plan_and_check_show_each_aircrafts_altitude(tmp_path):
    path = tmp_path / "s.json"
    path.write_text(json.dumps(_scenario(_stacked(), layers=(60, 90), vsep=30)))
    for args in (["plan", str(path), "-o", str(tmp_path / "p.json"), "-q", "--max-evaluations", "400"],
                 ["check", str(path), str(tmp_path / "p.json")]):
        r = subprocess.run([sys.executable, "-m", "swarmplan", *args], capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        rows = [line for line in r.stdout.splitlines() if line.startswith("│ A")]
        assert "alt m" in r.stdout and sorted(row.split("│")[3].strip() for row in rows) == ["60", "90"]


def test_cli_refuses_a_bad_layer_in_one_line_with_exit_2(tmp_path):
    d = _scenario(_crossing(2))
    d["platforms"][1]["altitude_m"] = 100
    path = tmp_path / "s.json"
    path.write_text(json.dumps(d))
    r = subprocess.run([sys.executable, "-m", "swarmplan", "plan", str(path), "-o", str(tmp_path / "p.json"), "-q"],
                       capture_output=True, text=True)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "platforms[1].altitude_m" in lines[0] and "Traceback" not in r.stderr
    assert not (tmp_path / "p.json").exists()


# -- the assignment ------------------------------------------------------------------

def test_assignment_respects_fixed_layers_and_separates_conflicting_pairs():
    # Two crossing pairs far apart (A0-A1 left, A2-A3 right) and A4 fixed at 90 m on A0's
    # line: A0 and A1 must not share a layer close to each other, nor A0 and A4.
    plats = [_aircraft(0, (-3000, -1000), (-1000, 1000)), _aircraft(1, (-3000, 1000), (-1000, -1000)),
             _aircraft(2, (1000, -1000), (3000, 1000)), _aircraft(3, (1000, 1000), (3000, -1000)),
             _aircraft(4, (-1000, 1000), (-3000, -1000), altitude_m=90)]
    sc = assign_layers(validate_scenario(_scenario(plats, layers=(60, 90, 120), vsep=30)))
    alt = sc.altitudes()
    assert alt[4] == 90
    assert abs(alt[0] - alt[1]) >= 30 and abs(alt[2] - alt[3]) >= 30 and abs(alt[0] - alt[4]) >= 30
    assert assign_layers(sc) is sc  # nothing left to choose
    again = assign_layers(validate_scenario(_scenario(plats, layers=(60, 90, 120), vsep=30)))
    assert again.altitudes().tolist() == alt.tolist()  # deterministic


def test_assignment_spreads_an_everyone_crosses_everyone_swarm_over_layers():
    sc = assign_layers(validate_scenario(_scenario(_crossing(6), layers=(60, 90, 120), vsep=30)))
    alt = sc.altitudes()
    assert sorted(np.unique(alt, return_counts=True)[1].tolist()) == [2, 2, 2]


def test_assignment_keeps_links_in_range_at_the_ends():
    # A boat linked at 300 m to an aircraft straight below it: only the 60 m layer keeps
    # sqrt(300^2 - dz^2) >= the 250 m between them at the start; 240 m would be out of reach.
    plane = _aircraft(0, (0, 0), (0, 2000))
    boat = {"id": "B0", "domain": "sea", "start": [250, 0], "finish": [250, 2000], "speed_mps": 20.0,
            "min_turn_radius_m": 10, "safety_radius_m": 10, "waypoints": 1}
    sc = assign_layers(validate_scenario(_scenario([plane], layers=(240, 60), vsep=30, link=300, boats=[boat])))
    assert sc.altitudes().tolist() == [60.0, 0.0]


# -- limits: 3-D links, vertical separation ------------------------------------------

def test_link_range_shrinks_with_the_altitude_difference_and_matches_3d_distance():
    plane = _aircraft(0, (0, 0), (0, 2000), altitude_m=300)
    boat = {"id": "B0", "domain": "sea", "start": [390, 0], "finish": [390, 2000], "speed_mps": 20.0,
            "min_turn_radius_m": 10, "safety_radius_m": 10, "waypoints": 1}
    d = _scenario([plane], layers=(300,), link=500, boats=[boat])
    lim = PairLimits.of(validate_scenario(d))
    assert lim.range[0] == pytest.approx(400.0) and lim.vertical(0) == 300 and lim.stated_range_m(0) == 500
    for gap, ok in ((390, True), (410, False)):  # 3-D: hypot(390, 300) = 492 m, hypot(410, 300) = 508 m
        d["platforms"][1]["start"], d["platforms"][1]["finish"] = [gap, 0], [gap, 2000]
        sc = validate_scenario(d)
        pr = Problem(sc)
        x = pr.encode([np.array([p.start, np.add(p.start, p.finish) / 2, p.finish]) for p in sc.platforms])
        assert bool(pr.evaluate(x[None]).feasible[0]) is ok
        ref = reference.evaluate(sc, x)
        assert (ref.pairs[0].link == 0.0) is ok


def test_altitudes_beyond_the_link_range_are_named_before_any_search():
    plane = _aircraft(0, (0, 0), (0, 2000), altitude_m=600)
    boat = {"id": "B0", "domain": "sea", "start": [10, 0], "finish": [10, 2000], "speed_mps": 20.0,
            "min_turn_radius_m": 10, "safety_radius_m": 10, "waypoints": 1}
    out = swarmplan.plan(_scenario([plane], layers=(600,), link=500, boats=[boat]), seed=1)
    assert not out.feasible and out.solver["evaluations"] == 0
    assert "altitudes alone are 600 m apart, beyond the link range 500 m" in out.failures[0]["message"]


def test_without_layers_the_limits_are_the_scenarios():
    sc = swarmplan.load_scenario(None)
    lim = PairLimits.of(sc)
    _, _, safe, link = sc.pair_limits()
    assert lim.vertical_m is None
    assert np.array_equal(np.isfinite(lim.separation), ~np.isnan(safe))
    assert np.array_equal(lim.range, link)


# -- plans ---------------------------------------------------------------------------

def _stacked():
    """Two aircraft starting 60 m apart (their separation is 100 m): infeasible in one
    layer whatever the routes, feasible on two layers 30 m apart."""
    return [_aircraft(0, (-2000, 0), (2000, 30)), _aircraft(1, (-2000, 60), (2000, -30))]


def test_a_swarm_infeasible_without_layers_is_feasible_with_them(tmp_path):
    flat = swarmplan.plan(_scenario(_stacked(), layers=None, altitude_m=90), seed=1, max_evaluations=400)
    assert not flat.feasible and flat.failures[0].get("structural")
    d = _scenario(_stacked(), layers=(60, 90), vsep=30)
    out = swarmplan.plan(d, seed=1, max_evaluations=400)
    assert out.feasible
    alts = [p["altitude_m"] for p in out.platforms]
    assert sorted(alts) == [60.0, 90.0]
    # The independent reference, in 3-D, with the plan's altitudes.
    sc = validate_scenario(d).with_altitudes(alts)
    pr = Problem(sc)
    ref = reference.evaluate(sc, pr.encode(out.paths))
    assert ref.pairs[0].safe is None and all(sum(v.values()) == 0.0 for v in ref.violation)
    # The plan file records the altitudes; check uses them, and refuses a wrong one.
    path = tmp_path / "plan.json"
    out.write(path)
    assert swarmplan.check(d, str(path)).feasible
    data = json.loads(path.read_text())
    data["platforms"][1]["altitude_m"] = data["platforms"][0]["altitude_m"]  # both in one layer
    assert not swarmplan.check(d, data).feasible
    data["platforms"][1]["altitude_m"] = 75.0
    with pytest.raises(ScenarioError, match=r"plan.platforms\[A1\].altitude_m: 75 m is not one of air's"):
        swarmplan.check(d, data)
    del data["platforms"][1]["altitude_m"]
    with pytest.raises(ScenarioError, match=r"plan.platforms\[A1\].altitude_m: missing"):
        swarmplan.check(d, data)
    d["platforms"][0]["altitude_m"] = 90.0 if alts[0] == 60.0 else 60.0
    with pytest.raises(ScenarioError, match="but the scenario fixes A0 at"):
        swarmplan.check(d, json.loads(path.read_text()))


def test_exports_and_the_report_carry_each_aircrafts_altitude(tmp_path):
    from swarmplan.io.geojson import geojson_dict
    from swarmplan.io.kml import export_kml
    from swarmplan.io.qgc import export_qgc_plans
    from swarmplan.planner import checked_mission
    from swarmplan.report.data import build_report_data

    d = _scenario(_stacked(), layers=(60, 90), vsep=30)
    out = swarmplan.plan(d, seed=1, max_evaluations=400)
    mission = checked_mission(d, out)
    alts = {v.id: v.altitude_m for v in mission.vehicles}
    assert sorted(alts.values()) == [60.0, 90.0]
    data = build_report_data(mission, out)
    assert [p.label("UAV") for p in data.platforms] == [f"{p.id} (UAV, {alts[p.id]:g} m)" for p in data.platforms]
    gj = geojson_dict(d, out.to_dict(), crs=LOCAL_CRS)
    paths = [f for f in gj["features"] if f["properties"].get("kind") == "path"]
    assert len(paths) == 2
    for f in paths:
        assert {c[2] for c in f["geometry"]["coordinates"]} == {alts[f["properties"]["id"]]}
    kml = export_kml(d, out.to_dict(), tmp_path / "swarm.kml", crs=LOCAL_CRS).read_text()
    for pid, alt in alts.items():  # each route's coordinates end in its aircraft's altitude
        route = kml.split(f"<name>{pid} route")[1].split("</coordinates>")[0].split("<coordinates>")[1]
        assert {float(c.split(",")[2]) for c in route.split()} == {alt}
    for firmware in ("ardupilot", "px4"):
        files = export_qgc_plans(d, out.to_dict(), tmp_path / firmware, crs=LOCAL_CRS, firmware=firmware)
        for f in (f for f in files if f.suffix == ".plan"):
            items = json.loads(f.read_text())["mission"]["items"]
            heights = {it["params"][6] for it in items if it["command"] in (16, 22)}  # waypoints, takeoff
            assert heights == {alts[f.stem]}, (firmware, f.name, heights)


def test_the_decomposition_plans_a_dense_crossing_on_layers():
    # 18 aircraft crossing everyone in the middle, on three layers: the decomposition
    # (auto above 16 vehicles) sees the layers through the pair limits.
    d = _scenario(_crossing(18), layers=(60, 90, 120), vsep=30)
    out = swarmplan.plan(d, seed=1)
    assert out.solver["algorithm"] == "decompose" and out.feasible
    alts = [p["altitude_m"] for p in out.platforms]
    assert sorted(set(alts)) == [60.0, 90.0, 120.0]
    sc = validate_scenario(d).with_altitudes(alts)
    ref = reference.evaluate(sc, Problem(sc).encode(out.paths))
    assert all(v["collision"] == 0.0 for v in ref.violation)
    # Pairs on one layer do pass each other: the routes, not only the layers, keep them apart.
    same = [pr for pr in ref.pairs if pr.safe is not None]
    assert same and min(pr.dmin for pr in same) >= same[0].safe


def test_fig9_marks_a_link_failure_at_its_3d_distance():
    # A plane at 300 m and a boat 410 m off its track: 508 m apart in 3-D, beyond the 500 m
    # range. Fig. 9 draws 3-D distances, so its failure mark is at 508 m, above the range.
    from swarmplan.plan import plan_of
    from swarmplan.mission import Checker
    from swarmplan.report.data import build_report_data
    from swarmplan.report.figures import max_distance_figure

    plane = _aircraft(0, (0, 0), (0, 2000), altitude_m=300)
    boat = {"id": "B0", "domain": "sea", "start": [410, 0], "finish": [410, 2000], "speed_mps": 20.0,
            "min_turn_radius_m": 10, "safety_radius_m": 10, "waypoints": 1}
    sc = validate_scenario(_scenario([plane], layers=(300,), link=500, boats=[boat]))
    pr = Problem(sc)
    x = pr.encode([np.array([p.start, np.add(p.start, p.finish) / 2, p.finish]) for p in sc.platforms])
    mission = Checker.of(pr).mission(x)
    (fail,) = [f for f in mission.failures if f["constraint"] == "communication"]
    fig = max_distance_figure(build_report_data(mission, plan_of(mission)))
    (mark,) = [a for ax in fig.axes for a in ax.get_lines() if (a.get_gid() or "").startswith("violation:")]
    assert mark.get_ydata()[0] == pytest.approx(math.hypot(fail["distance_m"], 300.0))
    assert mark.get_ydata()[0] > 500.0
