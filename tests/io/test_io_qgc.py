"""QGroundControl: import a hand-written .plan, export per-vehicle plans, round trip."""

from __future__ import annotations

import copy
import csv
import math
import json
from pathlib import Path

import numpy as np
import pytest
import shapely
from io_samples import QGC_PLAN
from qgc_rules import check_qgc_plan

import swarmplan

from swarmplan.errors import ScenarioError
from swarmplan.io import export_qgc_plans, import_qgc_fences, read_qgc_mission, resolve_scenario
from swarmplan.io._common import as_mission
from swarmplan.io.params import read_param_file

TOL_DEG = 1e-7


def canonical(fence: dict):
    """A fence as comparable numbers: CCW ring from its smallest vertex, or circle."""
    if fence["type"] == "circle":
        return ("circle", np.asarray(fence["center"]), fence["radius"])
    pts = np.asarray(fence["points"], dtype=float)
    if not shapely.is_ccw(shapely.linearrings(np.vstack([pts, pts[:1]]))):
        pts = pts[::-1]
    start = np.lexsort((pts[:, 1], pts[:, 0]))[0]
    return ("polygon", np.roll(pts, -start, axis=0), None)


def assert_same_fences(a: list[dict], b: list[dict]):
    assert len(a) == len(b)
    for fa, fb in zip(a, b):
        (ka, pa, ra), (kb, pb, rb) = canonical(fa), canonical(fb)
        assert ka == kb and pa.shape == pb.shape
        assert np.abs(pa - pb).max() < TOL_DEG
        assert ra == pytest.approx(rb, abs=1e-6) if ra is not None else rb is None


def write(tmp_path, data, name="x.plan") -> Path:
    path = tmp_path / name
    path.write_text(json.dumps(data))
    return path


def test_import_hand_written_plan(qgc_plan_file):
    fences = import_qgc_fences(qgc_plan_file)
    # QGC's [lat, lon] become [lon, lat]
    assert fences["keep_in"] == {
        "type": "polygon", "points": [[174.10, -35.20], [174.20, -35.20], [174.20, -35.28], [174.10, -35.28]]
    }
    circle, square = sorted(fences["keep_out"], key=lambda f: f["type"])
    assert circle == {"type": "circle", "center": [174.15, -35.23], "radius": 400.5}
    assert square["points"][0] == [174.17, -35.25] and len(square["points"]) == 4
    mission = read_qgc_mission(qgc_plan_file)
    assert mission["home"] == [174.11, -35.21, 12.5]
    assert mission["waypoints"] == [[174.12, -35.21, 50.0]]
    assert mission["vehicle_type"] == 2


def test_hand_written_plan_fences_plan_in_a_scenario(qgc_plan_file, geo_scenario):
    """A domain can take its fences straight from a .plan file (``qgc_fence``)."""
    raw = copy.deepcopy(geo_scenario)
    raw["domains"]["air"] = {"altitude_m": 300, "qgc_fence": qgc_plan_file.name}
    out = resolve_scenario(raw, qgc_plan_file.parent)
    air = out["domains"]["air"]
    assert "qgc_fence" not in air
    assert air["keep_in"]["type"] == "polygon" and len(air["keep_out"]) == 2
    xs = np.asarray(air["keep_in"]["points"])[:, 0]
    assert xs.max() - xs.min() == pytest.approx(9090, rel=0.01)  # 0.1 deg of longitude at 35 S


def test_several_inclusion_fences(tmp_path):
    data = copy.deepcopy(QGC_PLAN)
    polygons = data["geoFence"]["polygons"]
    # an overlapping second inclusion polygon and an inclusion circle on the edge
    polygons.append({"inclusion": True, "version": 1,
                     "polygon": [[-35.19, 174.15], [-35.19, 174.25], [-35.24, 174.25], [-35.24, 174.15]]})
    data["geoFence"]["circles"].append({"circle": {"center": [-35.28, 174.10], "radius": 500}, "inclusion": True, "version": 1})
    fences = import_qgc_fences(write(tmp_path, data))
    union = shapely.Polygon(fences["keep_in"]["points"])
    assert union.is_valid and union.bounds[2] == pytest.approx(174.25)
    assert len(fences["keep_out"]) == 2
    # disjoint inclusion fences cannot be one keep-in
    polygons[-1]["polygon"] = [[-35.10, 174.30], [-35.10, 174.40], [-35.15, 174.40]]
    with pytest.raises(ScenarioError, match="union of 3 inclusion fences makes 2 separate areas"):
        import_qgc_fences(write(tmp_path, data))


@pytest.mark.parametrize(
    "edit, match",
    [
        (lambda d: d.update(fileType="Mission"), r"^x\.plan: fileType: must be \"Plan\""),
        (lambda d: d["geoFence"].update(version=3), r"geoFence\.version: 3 not supported"),
        (lambda d: d["geoFence"].pop("circles"), r"geoFence\.circles: must be a list \(QGroundControl requires it"),
        (lambda d: d["geoFence"].update(breachReturn=[-35.2, 174.1]), r"geoFence\.breachReturn: must be \[latitude, longitude, altitude\]"),
        (lambda d: d["rallyPoints"].update(version=3), r"rallyPoints\.version: 3 not supported"),
        (lambda d: d["geoFence"]["polygons"][0].pop("inclusion"), r"geoFence\.polygons\[0\]\.inclusion: must be"),
        (lambda d: d["geoFence"]["polygons"][1].update(polygon=[[-35.2, 174.1], [-35.3, 174.1]]), r"polygons\[1\]\.polygon: needs at least 3"),
        (lambda d: d["geoFence"]["circles"][0]["circle"].update(radius=-1), r"circles\[0\]\.circle\.radius: must be"),
        (lambda d: d["geoFence"]["circles"][0]["circle"].update(center=[174.15, -35.23]), r"circle\.center: must be \[latitude, longitude\]"),
    ],
)
def test_bad_plan_files(tmp_path, edit, match):
    data = copy.deepcopy(QGC_PLAN)
    edit(data)
    with pytest.raises(ScenarioError, match=match):
        import_qgc_fences(write(tmp_path, data))


def test_missing_and_non_json_files(tmp_path):
    with pytest.raises(ScenarioError, match="file not found"):
        import_qgc_fences(tmp_path / "none.plan")
    (tmp_path / "bad.plan").write_text("{")
    with pytest.raises(ScenarioError, match=r"bad\.plan: not valid JSON \(line 1"):
        import_qgc_fences(tmp_path / "bad.plan")


def test_export_format(tmp_path, geo_scenario, make_plan):
    scenario = resolve_scenario(geo_scenario, Path("."))
    plan = make_plan(scenario)
    paths = export_qgc_plans(scenario, plan, tmp_path / "out")
    assert [p.name for p in paths] == ["S1.plan", "A1.plan", "S1.param", "A1.param", "schedule.csv", "waypoints.csv"]
    boat, plane = (check_qgc_plan(p.read_text()) for p in paths[:2])  # QGC's loader rules
    for doc in (boat, plane):
        assert doc["groundStation"] == "QGroundControl" and doc["rallyPoints"] == {"points": [], "version": 2}
        assert doc["mission"]["firmwareType"] == 3  # ArduPilot by default
        # the guide asks for clockwise polygons (in lon/lat)
        for p in doc["geoFence"]["polygons"]:
            lonlat = np.asarray(p["polygon"])[:, ::-1]
            assert not shapely.is_ccw(shapely.linearrings(np.vstack([lonlat, lonlat[:1]])))
    # boat: start, speed (after the first NAV item: Rover refuses it before), wait, waypoints;
    # plane: takeoff, speed, loiter at the start (ArduPlane), waypoints
    assert [i["command"] for i in boat["mission"]["items"]] == [16, 178, 93, 16, 16]
    assert [i["command"] for i in plane["mission"]["items"]] == [22, 178, 19, 16, 16]
    assert boat["mission"]["vehicleType"] == 11 and plane["mission"]["vehicleType"] == 1
    assert {i["params"][6] for i in boat["mission"]["items"] if i["command"] == 16} == {0.0}
    assert {i["params"][6] for i in plane["mission"]["items"] if i["command"] in (16, 19, 22)} == {300.0}
    assert plane["mission"]["cruiseSpeed"] == 25.0
    assert [f["inclusion"] for f in plane["geoFence"]["polygons"]] == [True]
    assert [c["inclusion"] for c in plane["geoFence"]["circles"]] == [False]
    # the departures the check computes (eq. 14), not the file's (0 and 100 s)
    mission = as_mission(scenario, plan)
    depart = {v.id: v.departure_s for v in mission.vehicles}
    assert depart["A1"] != 100.0
    assert boat["swarmplan"]["departure_s"] == depart["S1"] and plane["swarmplan"]["departure_s"] == depart["A1"]
    loiter = plane["mission"]["items"][2]
    assert loiter["params"][0] == math.ceil(depart["A1"]) and loiter["params"][4:6] == plane["mission"]["items"][0]["params"][4:6]
    assert boat["swarmplan"]["plan_feasible"] == mission.feasible
    params = {p.name: read_param_file(p.read_text()) for p in paths[2:4]}
    assert params["S1.param"]["WP_SPEED"] == 10.0 and params["S1.param"]["FENCE_TYPE"] == 4
    assert params["S1.param"]["FENCE_ACTION"] == 2
    # the plane: the equivalent airspeed of its 25 m/s true airspeed at 300 m, as its mission says
    assert params["A1.param"]["AIRSPEED_CRUISE"] == plane["swarmplan"]["airspeed"]["equivalent_mps"] < 25.0
    assert next(i["params"][1] for i in plane["mission"]["items"] if i["command"] == 178) \
        == params["A1.param"]["AIRSPEED_CRUISE"]
    assert params["A1.param"]["AIRSPEED_MAX"] >= 25.0  # the default 22 would refuse the planned speed
    rows = list(csv.DictReader(paths[4].open()))
    assert [r["id"] for r in rows] == ["S1", "A1"]
    assert list(rows[0]) == ["id", "domain", "departure_s", "arrival_s", "travel_time_s", "length_m", "speed_mps",
                             "plan_feasible"]
    assert float(rows[1]["departure_s"]) == depart["A1"] and float(rows[1]["speed_mps"]) == 25.0
    waypoints = list(csv.DictReader(paths[5].open()))
    assert [(w["id"], w["seq"]) for w in waypoints] == [("S1", "0"), ("S1", "1"), ("S1", "2"),
                                                       ("A1", "0"), ("A1", "1"), ("A1", "2")]
    assert float(waypoints[3]["arrival_s"]) == pytest.approx(depart["A1"], abs=1e-3)
    assert float(waypoints[5]["arrival_s"]) == pytest.approx(mission.vehicle("A1").arrival_s, abs=1e-3)


def test_round_trip_import_plan_export_import(tmp_path, qgc_plan_file, geo_scenario, make_plan):
    """QGC fences -> scenario -> plan -> export -> import: same fences and waypoints."""
    imported = import_qgc_fences(qgc_plan_file)
    raw = copy.deepcopy(geo_scenario)
    raw["domains"]["air"] = {"altitude_m": 300, **imported}
    raw["platforms"][1]["finish"] = [174.19, -35.21]  # a route clear of the imported keep-outs
    raw["platforms"][1]["vehicle_type"] = "copter"  # its start is a waypoint (a plane's is a loiter)
    scenario = resolve_scenario(raw, tmp_path)
    plan = make_plan(scenario, with_lonlat=True)
    paths = export_qgc_plans(scenario, plan, tmp_path / "out", schedule=False)
    again = import_qgc_fences(tmp_path / "out" / "A1.plan")
    assert_same_fences([again["keep_in"]], [imported["keep_in"]])
    assert_same_fences(again["keep_out"], imported["keep_out"])
    for path, platform in zip(paths, plan["platforms"]):
        mission = read_qgc_mission(path)
        waypoints = np.asarray(mission["waypoints"])[:, :2]
        assert np.abs(waypoints - np.asarray(platform["path_lonlat"])).max() < TOL_DEG
        assert mission["swarmplan"]["platform"] == platform["id"]


def test_export_computes_lonlat_from_path(tmp_path, geo_scenario, make_plan):
    scenario = resolve_scenario(geo_scenario, Path("."))
    with_ll, without = make_plan(scenario, with_lonlat=True), make_plan(scenario)
    a = export_qgc_plans(scenario, with_ll, tmp_path / "a", schedule=False)
    b = export_qgc_plans(geo_scenario, without, tmp_path / "b", schedule=False)  # raw scenario is resolved
    for pa, pb in zip(a[:2], b[:2]):  # the .plan files, then the .param files
        wa, wb = (np.asarray(read_qgc_mission(p)["waypoints"]) for p in (pa, pb))
        assert np.abs(wa - wb).max() < 1e-9


def test_export_needs_geo(tmp_path):
    lake = json.loads((Path(__file__).resolve().parents[2] / "src/swarmplan/data/paper_lake.json").read_text())
    plan = swarmplan.plan(lake, seed=1, max_evaluations=1500).to_dict()
    with pytest.raises(ScenarioError, match=r"^geo: QGroundControl export needs geographic coordinates"):
        export_qgc_plans(lake, plan, tmp_path)
    # naming the CRS of the local metres makes it exportable
    paths = export_qgc_plans(lake, plan, tmp_path, crs="EPSG:32760", schedule=False)
    assert [p.suffix for p in paths] == [".plan"] * len(lake["platforms"]) + [".param"] * len(lake["platforms"])
    assert all(-90 <= w[1] <= 90 for w in read_qgc_mission(paths[0])["waypoints"])


def test_a_wait_that_the_item_cannot_hold_is_refused_or_counted_in_seconds(tmp_path, geo_scenario, make_plan):
    """A plane waits with a loiter of whole seconds in 16 bits: a departure beyond it (a
    long hold) is refused with the vehicle named, nothing written.  A boat told a UTC time
    of day would meet it a day early: a departure a day or more after --start-time is a
    delay in seconds from reaching the start, with a note; less than a day, the UTC time."""
    from datetime import timedelta

    from swarmplan.io import parse_start_time

    scenario = resolve_scenario({**geo_scenario, "arrival_window_s": 86400.0}, Path("."))
    plan = make_plan(scenario)
    plan["arrival_window_s"] = 86400.0

    def export(holds, name, start=None, report=None):
        for p in plan["platforms"]:
            p["hold_s"] = holds.get(p["id"], 0.0)
        when = parse_start_time(start) if start else None
        return export_qgc_plans(scenario, plan, tmp_path / name, start_time=when, report=report)

    with pytest.raises(ScenarioError, match=r"^A1: departs 70,\d{3} s after the start, and ArduPilot .*65,535 s"):
        export({"A1": 70000.0}, "plane")
    assert not (tmp_path / "plane").exists() or not any((tmp_path / "plane").iterdir())
    start = "2025-03-01T09:30:00Z"
    for hold, kind in ((86400.0, "delay"), (86400.0 - 7200.0, "utc")):
        report = []
        paths = export({"S1": hold}, kind, start, report)
        boat = json.loads(next(p for p in paths if p.name == "S1.plan").read_text())
        wait, depart = boat["swarmplan"]["wait"], boat["swarmplan"]["departure_s"]
        assert wait["kind"] == kind and depart >= hold and (kind == "utc") is (depart < 86400.0)
        item = next(i for i in boat["mission"]["items"] if i["command"] == 93)  # MAV_CMD_NAV_DELAY
        day_late = [n for n in report if "S1 departs" in n and "a day or more" in n]
        if kind == "delay":
            assert item["params"][:4] == [depart, -1, -1, -1] and wait["seconds"] == depart and day_late
        else:
            when = parse_start_time(start) + timedelta(seconds=round(depart))
            assert item["params"][:4] == [-1, when.hour, when.minute, when.second] and not day_late
