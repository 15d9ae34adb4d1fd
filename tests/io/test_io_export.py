"""Firmware-aware export: every example fits ArduPilot and PX4, stays in its own fence, and
replays its schedule from the .plan alone; KML; names; hostile plan values."""

from __future__ import annotations

import re

import copy
import csv
import json
import xml.etree.ElementTree as ET
from datetime import timedelta
from pathlib import Path

import numpy as np
import pytest
import shapely
from qgc_rules import check_qgc_plan, replay
from shapely.geometry import LineString, Point, Polygon

import swarmplan
from swarmplan.errors import ScenarioError
from swarmplan.io import from_geographic, parse_start_time, resolve_scenario, to_geographic
from swarmplan.io.firmware import AS_READ_TOLERANCE_M, LIMITS, Margins, fit_fences, firmware_limits
from swarmplan.io._common import as_mission
from swarmplan.io.kml import export_kml
from swarmplan.io.qgc import export_qgc_plans, file_degrees, plan_file_names, read_qgc_mission, vehicle_missions
from swarmplan.io.schedule import export_schedule_csv
from swarmplan.scenario import default_kind

ROOT = Path(__file__).resolve().parents[2]
#: The metres of the local examples placed near the Bay of Islands (any conformal plane would do).
LOCAL_CRS = "+proj=tmerc +lat_0=-35.2 +lon_0=174.1 +k=1 +x_0=0 +y_0=0 +datum=WGS84 +units=m +no_defs"
EXAMPLES = {
    "paper_lake": ("examples/paper_lake.json", 1500),
    "archipelago": ("examples/archipelago.json", 20000),
    "crossing_fast": ("examples/crossing_fast.json", 600),
    "bay_of_islands": ("examples/bay_of_islands/scenario.json", 800),
    "qgc_fence": ("examples/qgc_fence/scenario.json", 600),
    "s57_cell": ("examples/s57_cell/scenario.json", 400),
}
#: The planner's clearance the export allows (io/qgc.py MARGIN_TOLERANCE_M), and the file's rounding.
TOL_M, FILE_M = 0.01, 1e-3
#: Degrees an autopilot holds a position to (MAVLink MISSION_ITEM_INT: integers of 1e-7
#: degree, which QGroundControl makes by truncating the file's degrees times 1e7).
STORED_DEG = 1e-7
START = parse_start_time("2025-03-01T09:30:00Z")


@pytest.fixture(scope="session")
def example_plans():
    """Each example planned once (small budgets, seed 1): name -> (basic scenario, plan dict, geo)."""
    out = {}
    for name, (path, budget) in EXAMPLES.items():
        sc = swarmplan.load_scenario(ROOT / path)
        # the knife-edge schedule (no envelope): a short search gets these examples feasible
        plan = swarmplan.plan(sc, seed=1, max_evaluations=budget, tolerance=(0, 0)).to_dict()
        assert all(p["constraints"]["geofence"] for p in plan["platforms"]), name
        out[name] = (sc.to_dict(), plan, sc.to_dict().get("geo") or {"crs": LOCAL_CRS, "local_crs": LOCAL_CRS})
    sc = swarmplan.load_scenario(None)
    plan = swarmplan.plan(sc, seed=1, max_evaluations=1500, constraint_mode="flyable", tolerance=(0, 0)).to_dict()
    out["paper_lake_flyable"] = (sc.to_dict(), plan, {"crs": LOCAL_CRS, "local_crs": LOCAL_CRS})
    return out


def _export(case, tmp_path, **kw):
    scenario, plan, geo = case
    crs = None if "geo" in scenario else LOCAL_CRS
    report = []
    paths = export_qgc_plans(scenario, plan, tmp_path, crs=crs, report=report, **kw)
    return paths, report


def _local(latlon, geo) -> np.ndarray:
    return from_geographic(np.asarray(latlon, dtype=float)[:, ::-1], geo)


def _read(lonlat, geo, closed: bool) -> np.ndarray:
    """Lon/lat points as an autopilot reads them, each stored to 1e-7 degree and each side
    straight in lon/lat (which bows on the local plane): 64 points a side, on the local plane."""
    ll = np.trunc(file_degrees(lonlat) * 1e7) / 1e7  # the file's degrees, then QGC's int32
    if closed:
        ll = np.vstack([ll, ll[:1]])
    u = np.linspace(0.0, 1.0, 65)[:-1]
    dense = (ll[:-1, None, :] + u[None, :, None] * (ll[1:] - ll[:-1])[:, None, :]).reshape(-1, 2)
    return from_geographic(dense if closed else np.vstack([dense, ll[-1:]]), geo)


def _assert_follows(lonlat, platform: dict, geo: dict, tol: float = 0.5) -> None:
    """A polyline route written in lon/lat: the plan's path corners in order, points put
    in on its legs, and each leg as flown (straight in lon/lat) within ``tol`` metres of
    the checked path."""
    lonlat = np.asarray(lonlat, dtype=float)
    corners = to_geographic(platform["path"], geo)
    hit = [int(np.flatnonzero(np.abs(lonlat - c).max(axis=1) < 1e-7)[0]) for c in corners]
    assert hit == sorted(hit) and hit[0] == 0 and hit[-1] == len(lonlat) - 1
    path = LineString(platform["path"])
    assert shapely.distance(shapely.points(from_geographic(lonlat, geo)), path).max() < 1e-3  # 1e-9 degree files
    assert shapely.distance(shapely.points(_read(lonlat, geo, False)), path).max() <= tol


def _exported_fences(doc: dict, geo: dict):
    """The file's fences on the local plane as the autopilot reads them: (inclusions,
    exclusions) as shapely geometries."""
    inc, exc = [], []
    for p in doc["geoFence"]["polygons"]:
        (inc if p["inclusion"] else exc).append(Polygon(_read(np.asarray(p["polygon"])[:, ::-1], geo, True)))
    for c in doc["geoFence"]["circles"]:
        disc = Point(_local([c["circle"]["center"]], geo)[0]).buffer(c["circle"]["radius"], quad_segs=256)
        (inc if c["inclusion"] else exc).append(disc)
    return inc, exc


def _route(doc: dict, geo: dict) -> LineString:
    """The mission's route as flown: each leg straight in lon/lat."""
    items = [i for i in doc["mission"]["items"] if i["command"] in (16, 19)]
    return LineString(_read(np.asarray([i["params"][4:6] for i in items])[:, ::-1], geo, False))


def _as_written(f: dict) -> dict:
    """A resolved fence as written (its outline), and the margin the plan keeps from it."""
    if f.get("outline_radius") is not None:
        return {**f, "radius": f["outline_radius"], "need": f["applied_margin_m"] - TOL_M}
    if f.get("outline") is not None:
        return {**f, "points": f["outline"], "need": f["applied_margin_m"] - TOL_M}
    return {**f, "need": 0.0}  # no margin, or a chart's, which is in the fence


def _shape(f, geo=None):
    """A fence on the local plane; with ``geo``, as an autopilot reads its vertices written
    in lon/lat (each side straight in lon/lat)."""
    if f["type"] == "circle":
        return Point(f["center"]).buffer(f["radius"], quad_segs=256)
    if geo is not None:
        return Polygon(_read(to_geographic(f["points"], geo), geo, True))
    return Polygon(f["points"])


def _known_margin(f: dict) -> float:
    """What a chart fence keeps from the chart (its margin less its simplification), else 0."""
    return f["applied_margin_m"] - f["chart_simplify_m"] if f.get("chart_simplify_m") is not None else 0.0


def _written_free_space(scenario: dict, domain: str, geo: dict):
    """Free space as written, read in lon/lat; a chart's fences moved back by the margin they
    keep from the chart."""
    d = scenario["domains"][domain]

    def shape(f, sign):
        return _shape(_as_written(f), geo).buffer(sign * _known_margin(f), quad_segs=64)

    return shape(d["keep_in"], 1).difference(shapely.union_all([shape(f, -1) for f in d.get("keep_out", [])]))


def _least_need(scenario: dict, domain: str) -> float:
    d = scenario["domains"][domain]
    return min(_as_written(f)["need"] for f in [d["keep_in"], *d.get("keep_out", [])])


@pytest.mark.parametrize("firmware", ["ardupilot", "px4"])
@pytest.mark.parametrize("name", list(EXAMPLES) + ["paper_lake_flyable"])
def test_every_example_fits_the_firmware_and_stays_in_its_fence(example_plans, tmp_path, name, firmware):
    scenario, plan, geo = example_plans[name]
    paths, report = _export(example_plans[name], tmp_path, firmware=firmware)
    missions = [p for p in paths if p.suffix == ".plan"]
    assert len(missions) == len(plan["platforms"])
    assert len([r for r in report if " -> " in r]) == len(missions)  # vertex counts before and after, per vehicle
    for path, platform in zip(missions, plan["platforms"]):
        doc = check_qgc_plan(path.read_text())
        vtype = {11: "boat", 1: "plane"}[doc["mission"]["vehicleType"]]
        limits = LIMITS[(firmware, vtype)]
        polys, circles = doc["geoFence"]["polygons"], doc["geoFence"]["circles"]
        vertices = [len(p["polygon"]) for p in polys]
        assert not limits.fence_problems(vertices, len(circles)), (name, platform["id"])
        assert sum(vertices) + len(circles) <= limits.fence_items_max
        assert len(doc["mission"]["items"]) + 1 <= limits.mission_items_max
        # one inclusion fence: ArduPilot's intersection and PX4's union are the same area
        assert sum(p["inclusion"] for p in polys) + sum(c["inclusion"] for c in circles) == 1
        inc, exc = _exported_fences(doc, geo)
        route = _route(doc, geo)
        # the route keeps the plan's margin from its exported fence (the fence as written)
        need = max(0.0, _least_need(scenario, platform["domain"])) - FILE_M
        assert inc[0].covers(route) and inc[0].exterior.distance(route) >= need, (name, platform["id"])
        assert all(route.distance(e) >= need for e in exc), (name, platform["id"])
        # conservative: the exported free space lies inside the scenario's as written (a
        # corridor's new vertices, stored, within AS_READ_TOLERANCE_M)
        free = inc[0].difference(shapely.union_all(exc)) if exc else inc[0]
        assert _written_free_space(scenario, platform["domain"], geo).buffer(AS_READ_TOLERANCE_M).covers(free)
        # and the route keeps each fence's own margin from it as written
        d = scenario["domains"][platform["domain"]]
        keep_in = _as_written(d["keep_in"])
        assert _shape(keep_in, geo).exterior.distance(route) >= keep_in["need"] - FILE_M
        for f in map(_as_written, d.get("keep_out", [])):
            assert route.distance(_shape(f, geo)) >= f["need"] - FILE_M, (name, platform["id"])


def test_bay_of_islands_fences_are_fitted_for_ardupilot_rover_and_px4(example_plans, tmp_path):
    for firmware, limit in (("ardupilot", 84), ("px4", 63)):
        _, report = _export(example_plans["bay_of_islands"], tmp_path / firmware, firmware=firmware)
        boats = [r for r in report if r.startswith("S")]
        assert len(boats) == 4
        for line in boats:
            assert re.search(r"31 polygons/\d+ vertices/0 circles -> ", line) and "of its route" in line
            used = int(line.split(" items")[0].rsplit("; ", 1)[1].split("/")[0])
            assert used <= limit and line.split(" items")[0].endswith(f"/{limit}")


#: Bay of Islands' chart keep-in: margin_m 40, simplify_m 25; reopened by all but 2.5 % of the difference.
BOI_KNOWN_M = 40.0 - 25.0
BOI_REOPENED_M = BOI_KNOWN_M - max(0.01, 0.025 * BOI_KNOWN_M)


@pytest.fixture(scope="session")
def bay_of_islands_water():
    """The chart's water as read (no margin, no simplification), local metres: the free space of the sea."""
    raw = json.loads((ROOT / EXAMPLES["bay_of_islands"][0]).read_text())
    raw["domains"]["sea"]["keep_in"].update(margin_m=0, simplify_m=0)
    sc = resolve_scenario(raw, ROOT / "examples/bay_of_islands")
    sea = sc["domains"]["sea"]
    return _shape(sea["keep_in"]).difference(shapely.union_all([_shape(f) for f in sea["keep_out"]]))


@pytest.mark.parametrize("firmware", ["ardupilot", "px4"])
def test_bay_of_islands_chart_fences_are_exported_moved_back_inside_the_water(
        example_plans, bay_of_islands_water, tmp_path, firmware):
    scenario, plan, geo = example_plans["bay_of_islands"]
    paths, report = _export(example_plans["bay_of_islands"], tmp_path, firmware=firmware)
    sea = scenario["domains"]["sea"]
    assert sea["keep_in"]["applied_margin_m"] - sea["keep_in"]["chart_simplify_m"] == BOI_KNOWN_M
    checked_in = _shape(sea["keep_in"]).buffer(BOI_KNOWN_M, quad_segs=64)
    boats = 0
    for path in (p for p in paths if p.suffix == ".plan"):
        doc = check_qgc_plan(path.read_text())
        if doc["swarmplan"]["domain"] != "sea":
            continue
        boats += 1
        inc, exc = _exported_fences(doc, geo)
        route = _route(doc, geo)
        # the route keeps m' from every exported fence, not just the planner's slack
        assert inc[0].exterior.distance(route) >= BOI_REOPENED_M - FILE_M, path.name
        assert all(route.distance(e) >= BOI_REOPENED_M - FILE_M for e in exc), path.name
        # the exported keep-in lies inside the fence the planner checked grown by its known margin ...
        assert checked_in.buffer(0.01).covers(inc[0]), path.name
        # ... and the exported free space inside the chart's water: no land in it
        free = inc[0].difference(shapely.union_all(exc)) if exc else inc[0]
        assert bay_of_islands_water.buffer(FILE_M).covers(free), path.name
    assert boats == 4
    # no FENCE_MARGIN note for a boat: they keep m' (> 2 m) from the fences the autopilot enforces
    missions = vehicle_missions(scenario, plan, geo, firmware=firmware)
    assert all(not any("FENCE_MARGIN" in n for n in m.notes) for m in missions if m.domain == "sea")


@pytest.mark.parametrize("firmware", ["ardupilot", "px4"])
@pytest.mark.parametrize("start", [None, START])
@pytest.mark.parametrize("name", ["paper_lake", "paper_lake_flyable", "bay_of_islands"])
def test_a_mission_replayed_from_the_plan_file_keeps_the_schedule(example_plans, tmp_path, name, start, firmware):
    scenario, plan, geo = example_plans[name]
    paths, _ = _export(example_plans[name], tmp_path, firmware=firmware, start_time=start)
    rows = list(csv.DictReader((tmp_path / "waypoints.csv").open()))
    for path, platform in zip([p for p in paths if p.suffix == ".plan"], plan["platforms"]):
        doc = json.loads(path.read_text())
        flown = replay(doc, start)
        times = np.array([t for _, _, t in flown])
        # the plan's own numbers: departure, then arrival at the finish
        assert abs(times[0] - platform["departure_s"]) < 1.0
        assert abs(times[-1] - platform["arrival_s"]) < 1.0, (name, platform["id"])
        mine = [r for r in rows if r["id"] == platform["id"]]
        assert len(mine) == len(flown)
        planned = np.array([float(r["arrival_s"]) for r in mine])
        assert np.abs(times - planned).max() < 1.0
        if start is not None:
            utc = parse_start_time(mine[-1]["arrival_utc"])
            assert abs((utc - START).total_seconds() - platform["arrival_s"]) < 0.01
        if name == "paper_lake":  # polyline: the waypoints are the plan's path, long legs split
            _assert_follows([(lon, lat) for lat, lon, _ in flown], platform, geo)


def test_mission_layout_per_vehicle_type_and_firmware(tmp_path, geo_scenario, make_plan):
    raw = copy.deepcopy(geo_scenario)
    raw["platforms"][1]["vehicle_type"] = "copter"
    raw["platforms"].append({**raw["platforms"][1], "id": "V1", "vehicle_type": "vtol",
                             "start": [174.105, -35.205], "finish": [174.11, -35.275]})
    raw["platforms"].append({**raw["platforms"][1], "id": "P1", "vehicle_type": "plane",
                             "start": [174.193, -35.205], "finish": [174.188, -35.275]})
    raw["platforms"].append({**raw["platforms"][0], "id": "R1", "vehicle_type": "rover"})
    sc = resolve_scenario(raw, Path("."))
    plan = make_plan(sc)

    def layout(**kw):
        paths = export_qgc_plans(sc, plan, tmp_path / str(len(list(tmp_path.iterdir()))), schedule=False, **kw)
        docs = [check_qgc_plan(p.read_text()) for p in paths if p.suffix == ".plan"]
        return {d["swarmplan"]["platform"]: ([i["command"] for i in d["mission"]["items"]], d) for d in docs}

    ap = layout(firmware="ardupilot", finish="land")
    assert ap["S1"][0] == [16, 178, 93, 16, 16, 17]  # boats hold at the finish
    assert ap["A1"][0] == [22, 178, 16, 93, 16, 16, 21]  # copter: takeoff, ..., land
    assert ap["P1"][0] == [22, 178, 19, 16, 16, 21]  # ArduPlane waits in a loiter at the start
    assert ap["V1"][0] == [84, 178, 19, 16, 16, 85]  # so does QuadPlane (ArduPlane: NAV_DELAY ends when armed)
    assert {k: d["mission"]["vehicleType"] for k, (_, d) in ap.items()} == {"S1": 11, "A1": 2, "V1": 22,
                                                                           "P1": 1, "R1": 10}
    assert {d["mission"]["firmwareType"] for _, d in ap.values()} == {3}
    speed = {k: next(i["params"][:2] for i in d["mission"]["items"] if i["command"] == 178) for k, (_, d) in ap.items()}
    assert speed["S1"] == [1, 10.0] and speed["A1"] == [1, 25.0]  # type, m/s: ground speeds as planned
    # a plane is told the equivalent airspeed of its planned 25 m/s true airspeed at 300 m in standard air
    told = ap["P1"][1]["swarmplan"]["airspeed"]
    assert speed["P1"][0] == 0 and speed["P1"][1] == told["equivalent_mps"] and told["true_mps"] == 25.0
    assert 24.5 < told["equivalent_mps"] < 24.8 and told["air_temp_c"] == 15.0
    assert ap["S1"][1]["swarmplan"]["airspeed"] is None
    wp = next(i for i in ap["A1"][1]["mission"]["items"] if i["command"] == 16)
    assert wp["params"][1] == 2.0 and wp["params"][6] == 300.0  # acceptance radius, altitude
    px = layout(firmware="px4", finish="loiter", start_time=START)
    assert px["P1"][0] == [22, 178, 16, 93, 16, 16, 17]
    assert {d["mission"]["firmwareType"] for _, d in px.values()} == {12}
    delay = next(i for i in px["S1"][1]["mission"]["items"] if i["command"] == 93)
    assert delay["params"][:4] == [0.0, -1, -1, -1]  # PX4 reads the seconds only
    ap_utc = layout(firmware="ardupilot", start_time=START + timedelta(seconds=0.6))
    delay = next(i for i in ap_utc["A1"][1]["mission"]["items"] if i["command"] == 93)
    # A1 departs when the check says (eq. 14, never the file's departure_s), to the whole second of UTC
    depart = as_mission(sc, plan).vehicle("A1").departure_s
    assert depart >= 60.0 and depart != next(p for p in plan["platforms"] if p["id"] == "A1").get("departure_s")
    when = START + timedelta(seconds=0.6 + depart)
    when = (when + timedelta(microseconds=500_000)).replace(microsecond=0)
    assert delay["params"][:4] == [-1, when.hour, when.minute, when.second]
    # A departure under a minute after --start-time may have passed when the vehicle reaches
    # its wait, and ArduPilot would wait for that time of day the next day: seconds instead.
    checked = as_mission(sc, plan)
    first = min((v for v in checked.vehicles if v.id in ("S1", "R1", "A1")), key=lambda v: v.departure_s)
    assert first.departure_s < 60.0
    delay = next(i for i in ap_utc[first.id][1]["mission"]["items"] if i["command"] == 93)
    assert delay["params"][:4] == [pytest.approx(first.departure_s), -1, -1, -1]


def test_fences_that_cannot_fit_are_refused_in_one_line(example_plans, tmp_path):
    with pytest.raises(ScenarioError, match=r"^S1: its fences \(31 polygons, \d+ vertices, 0 circles\) do not fit "
                                            r"ArduPilot Rover \(boat\), 6 fence items, even within 60 m"):
        _export(example_plans["bay_of_islands"], tmp_path, fence_items=6)
    with pytest.raises(ScenarioError, match=r"^U1: its route comes [\d.]+ m from its "
                                            r"(keep-in|keep_out\[\d\]), needs >= 3000 m \(--margin\)$"):
        _export(example_plans["paper_lake"], tmp_path, margin_m=3000.0)
    assert not list(tmp_path.iterdir())  # nothing half-written


def test_fitting_keeps_the_route_clearance_and_is_conservative():
    # a keep-in of 400 vertices, an island of 300 vertices 80 m from a straight route, a rock 10 m from it
    t = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    keep_in = {"type": "polygon", "points": np.c_[5000 * np.cos(t), 3000 * np.sin(t) * (1 + 0.02 * np.sin(9 * t))].tolist()}
    s = np.linspace(0, 2 * np.pi, 300, endpoint=False)
    island = {"type": "polygon", "points": np.c_[200 * np.cos(s), 120 + 40 * np.sin(s)].tolist()}
    rock = {"type": "polygon", "points": [[500.0, -10.0], [510.0, -10.0], [510.0, -20.0], [500.0, -20.0]]}
    far = {"type": "circle", "center": [0.0, 2700.0], "radius": 100.0}
    route = np.array([[-3000.0, 0.0], [3000.0, 0.0]])
    limits = firmware_limits("ardupilot", "boat")
    fitted = fit_fences(keep_in, [island, rock, far], route, limits)
    assert fitted.corridor_m is not None and fitted.items <= 84 and fitted.storage_bytes <= 672
    assert fitted.before == (3, 704, 1) and fitted.after[2] == 0  # the far circle lies outside the corridor
    assert fitted.hulls == 1  # the island, grown and simplified
    assert fitted.clearance_m == pytest.approx(10.0, abs=0.01)  # the rock, as before
    original = Polygon(keep_in["points"]).difference(Polygon(island["points"])).difference(Polygon(rock["points"]))
    exported = Polygon(fitted.keep_in["points"]).difference(
        shapely.union_all([Polygon(f["points"]) for f in fitted.keep_out]))
    assert original.buffer(1e-6).covers(exported) and exported.buffer(1e-6).covers(LineString(route))


def test_px4_fitting_counts_circles_as_fence_items():
    # 80 rock circles along the coast of a square bay: 84 items as they are, past PX4's 63
    keep_in = {"type": "polygon", "points": [[-6000.0, -6000.0], [6000.0, -6000.0], [6000.0, 6000.0], [-6000.0, 6000.0]]}
    a = np.linspace(0, 2 * np.pi, 80, endpoint=False)
    rocks = [{"type": "circle", "center": [5000 * np.cos(t), 5000 * np.sin(t)], "radius": 30.0} for t in a]
    route = np.array([[-2000.0, 100.0], [2000.0, 100.0]])
    limits = firmware_limits("px4", "boat")
    assert limits.fence_problems([4], 80) == ["84 fence items (at most 63)"]
    fitted = fit_fences(keep_in, rocks, route, limits)
    exported = [fitted.keep_in, *fitted.keep_out]
    vertices = sum(len(f["points"]) for f in exported if f["type"] == "polygon")
    circles = sum(f["type"] == "circle" for f in exported)
    assert fitted.corridor_m is not None and fitted.before == (1, 4, 80)
    assert fitted.items == vertices + circles <= 63 and fitted.after[2] == circles < 80


def test_hostile_plan_values_are_refused_before_writing(tmp_path, geo_scenario, make_plan):
    sc = resolve_scenario(geo_scenario, Path("."))
    # The plan reader refuses them (the exports never read a file's lon/lat: they project the checked path).
    for bad, match in ((float("inf"), r"must be a finite number"), (200.0, r"must be <= 180")):
        plan = make_plan(sc, with_lonlat=True)
        plan["platforms"][0]["path_lonlat"][1][0] = bad
        with pytest.raises(ScenarioError, match=r"^plan\.platforms\[0\]\.path_lonlat\[1\]\[0\]: " + match):
            export_qgc_plans(sc, plan, tmp_path / "out")
        with pytest.raises(ScenarioError, match=r"^plan\.platforms\[0\]\.path_lonlat\[1\]\[0\]: " + match):
            export_kml(sc, plan, tmp_path / "out.kml")
    assert not (tmp_path / "out").exists() and not (tmp_path / "out.kml").exists()


def test_ids_that_share_a_file_name_keep_their_own_files(tmp_path, geo_scenario, make_plan):
    names = plan_file_names(["a/b", "a_b", "A_B", "ok", "x" * 300])
    assert len({n.lower() for n in names}) == 5 and names[3] == "ok.plan"
    assert names == plan_file_names(["a/b", "a_b", "A_B", "ok", "x" * 300])  # stable
    assert all(len(n) < 120 for n in names)
    sc = resolve_scenario(geo_scenario, Path("."))
    plan = make_plan(sc)
    plan["platforms"][0]["id"], plan["platforms"][1]["id"] = "=HYPERLINK(x)", "=HYPERLINK_x_"
    for p, new in zip(sc["platforms"], ("=HYPERLINK(x)", "=HYPERLINK_x_")):
        p["id"] = new
    paths = export_qgc_plans(sc, plan, tmp_path)
    plans = [p for p in paths if p.suffix == ".plan"]
    assert len(set(plans)) == 2 and all(p.exists() for p in plans)
    assert {json.loads(p.read_text())["swarmplan"]["platform"] for p in plans} == {"=HYPERLINK(x)", "=HYPERLINK_x_"}
    for name in ("schedule.csv", "waypoints.csv"):
        cells = [r[0] for r in csv.reader((tmp_path / name).open())][1:]
        assert cells and all(c.startswith("'=") for c in cells)


def test_schedule_csv_has_utc_columns_with_a_start_time(tmp_path, geo_scenario, make_plan):
    sc = resolve_scenario(geo_scenario, Path("."))
    mission = as_mission(sc, make_plan(sc))
    rows = list(csv.DictReader(export_schedule_csv(mission, tmp_path / "s.csv", start_time=START).open()))
    depart = mission.vehicles[1].departure_s
    assert rows[1]["departure_utc"] == (START + timedelta(seconds=round(depart, 3))).isoformat(
        timespec="milliseconds").replace("+00:00", "Z")  # rounded to the millisecond, not truncated
    with pytest.raises(ScenarioError, match=r"^--start-time: '9:30' is not an ISO 8601 time with a time zone"):
        parse_start_time("9:30")
    with pytest.raises(ScenarioError, match="with a time zone"):
        parse_start_time("2025-03-01T09:30:00")  # naive: which zone?


def test_kml_parses_and_has_the_route_coordinates(tmp_path, example_plans):
    scenario, plan, geo = example_plans["bay_of_islands"]
    path = export_kml(scenario, plan, tmp_path / "plan.kml", start_time=START)
    ns = {"k": "http://www.opengis.net/kml/2.2", "gx": "http://www.google.com/kml/ext/2.2"}
    root = ET.parse(path).getroot()
    marks = {m.findtext("k:name", namespaces=ns): m for m in root.iter(f"{{{ns['k']}}}Placemark")}
    for p in plan["platforms"]:
        line = marks[f"{p['id']} route"]
        coords = np.array([[float(v) for v in c.split(",")]
                           for c in line.findtext(".//k:LineString/k:coordinates", namespaces=ns).split()])
        _assert_follows(coords[:, :2], p, geo)
        assert line.findtext(".//k:TimeSpan/k:begin", namespaces=ns).startswith("2025-03-01T09:")
        whens = marks[f"{p['id']} track"].findall(".//k:when", namespaces=ns)
        assert len(whens) == len(coords)
        for end in ("start", "finish"):
            assert f"{p['id']} {end}" in marks
    fences = [m for name, m in marks.items() if "keep-" in name]
    assert len(fences) == sum(1 + len(d.get("keep_out", [])) for d in scenario["domains"].values())


def test_cli_export_reports_counts_and_refuses_bad_options(cli, tmp_path, example_plans):
    _, plan, _ = example_plans["qgc_fence"]
    plan_file = tmp_path / "plan.json"
    plan_file.write_text(json.dumps(plan))
    scen = ROOT / "examples/qgc_fence/scenario.json"
    res = cli("export", plan_file, "--scenario", scen, "--firmware", "px4", "--start-time", "2025-03-01T09:30:00Z",
              "--finish", "land", "-o", tmp_path / "out")
    assert res.returncode == 0, res.stderr
    row = next(line.split() for line in res.stdout.splitlines() if line.split()[:1] == ["A1"])
    assert row[:5] == ["A1", "plane", "2/8/1", "->", "2/8/1"] and "PX4 missions" in res.stdout  # the table
    assert "note: one inclusion fence per mission" in res.stdout
    assert {p.name for p in (tmp_path / "out").iterdir()} == {"A1.plan", "A2.plan", "A3.plan", "A1.param", "A2.param",
                                                              "A3.param", "plan.geojson", "plan.kml", "schedule.csv",
                                                              "waypoints.csv", ".swarmplan-export.json"}
    for args, match in ((["--firmware", "inav"], "--firmware: 'inav' is not one of ardupilot, px4"),
                        (["--start-time", "tomorrow"], "--start-time: 'tomorrow' is not an ISO 8601"),
                        (["--finish", "crash"], "--finish: 'crash' is not one of"),
                        (["--margin", "nan"], "--margin: must be a number of metres"),
                        (["--air-temp", "99"], "--air-temp: must be a sea-level air temperature")):
        res = cli("export", plan_file, "--scenario", scen, *args, "-o", tmp_path / "bad")
        assert res.returncode == 2 and match in res.stderr and len(res.stderr.strip().splitlines()) == 1, res.stderr
        assert not (tmp_path / "bad").exists()


def test_exported_fences_are_the_fences_as_written(example_plans, tmp_path):
    """The QGC example plans with a 5 m margin; its .plan files carry fence.plan's own fences."""
    paths, report = _export(example_plans["qgc_fence"], tmp_path, firmware="ardupilot")
    source = json.loads((ROOT / "examples/qgc_fence/fence.plan").read_text())["geoFence"]
    for path in (p for p in paths if p.suffix == ".plan"):
        fence = check_qgc_plan(path.read_text())["geoFence"]
        assert len(fence["polygons"]) == len(source["polygons"]) and len(fence["circles"]) == len(source["circles"])
        for mine, theirs in zip(fence["polygons"], source["polygons"]):
            assert mine["inclusion"] == theirs["inclusion"]
            a, b = np.asarray(mine["polygon"]), np.asarray(theirs["polygon"])
            # the same vertices as the autopilot holds them (QGC truncates degrees times 1e7
            # into an int32; a corner whose product falls a hair short is written half a step
            # out, so that it is held as given), clockwise, from any start
            held, given = np.trunc(a * 1e7), np.round(b * 1e7)
            assert len(a) == len(b) and all((given == h).all(axis=1).any() for h in held)
            assert max(np.abs(b - v).sum(axis=1).min() for v in a) < 1e-7
        assert fence["circles"][0]["circle"]["radius"] == pytest.approx(source["circles"][0]["circle"]["radius"])
    # no FENCE_MARGIN note: the 5 m margin is kept from the fence the autopilot enforces
    assert all(">= 4.99 m needed" in r for r in report if " -> " in r)
    assert not any("FENCE_MARGIN" in r for r in report)


def _sea_route_beside_its_rock(geo_scenario, make_plan, margin, gap):
    """A scenario whose sea keep-out (a square) has ``margin``, and a plan whose boat passes
    ``gap`` metres west of it as written."""
    raw = copy.deepcopy(geo_scenario)
    raw["domains"]["sea"]["fence_margin_m"] = margin
    sc = resolve_scenario(raw, Path("."))
    plan = make_plan(sc)
    rock = np.asarray(sc["domains"]["sea"]["keep_out"][0]["outline"])
    west = rock[np.argmin(rock[:, 0])]
    path = [[west[0] - gap, rock[:, 1].min() - 600.0], [west[0] - gap, rock[:, 1].max() + 600.0]]
    plan["platforms"][0] = {"id": "S1", "path": path}
    sc["platforms"][0].update(start=path[0], finish=path[-1])
    return sc, plan


def test_default_margin_is_the_plans_margin_from_the_fence_as_written(tmp_path, geo_scenario, make_plan):
    sc, plan = _sea_route_beside_its_rock(geo_scenario, make_plan, margin=5.0, gap=5.0)
    report = []
    export_qgc_plans(sc, plan, tmp_path / "ok", report=report, schedule=False)
    line = next(r for r in report if r.startswith("S1 "))
    assert re.search(r"route clearance 5\.0[01] m \(keep_out\[0\]\), >= 4\.99 m needed", line), line  # as stored
    sc, plan = _sea_route_beside_its_rock(geo_scenario, make_plan, margin=5.0, gap=4.0)
    with pytest.raises(ScenarioError, match=r"^S1: its route comes 4\.0[01] m from its keep_out\[0\], needs >= 4\.99 m "
                                            r"\(its planned fence margin less 0\.01 m; --margin overrides\)$"):
        export_qgc_plans(sc, plan, tmp_path / "close")
    assert not (tmp_path / "close").exists()
    # --margin overrides, for every fence
    export_qgc_plans(sc, plan, tmp_path / "override", margin_m=3.0, schedule=False)
    with pytest.raises(ScenarioError, match=r"needs >= 4\.5 m \(--margin\)$"):
        export_qgc_plans(sc, plan, tmp_path / "strict", margin_m=4.5)
    # a plan margin below ArduPilot's FENCE_MARGIN (2 m) is said; PX4 has none of its own
    sc, plan = _sea_route_beside_its_rock(geo_scenario, make_plan, margin=1.0, gap=1.0)
    for firmware, said in (("ardupilot", True), ("px4", False)):
        report = []
        export_qgc_plans(sc, plan, tmp_path / firmware, firmware=firmware, report=report, schedule=False)
        notes = [r for r in report if "FENCE_MARGIN" in r]
        assert bool(notes) == said and all("may breach at the firmware's margin" in n for n in notes)


def _with_breach_and_rally(tmp_path, rally: int, breach=(47.4200, 8.5000, 80.0)) -> Path:
    """examples/qgc_fence with a breach return point and ``rally`` rally points in its fence.plan."""
    folder = tmp_path / "qgc_fence"
    folder.mkdir(parents=True)
    (folder / "scenario.json").write_text((ROOT / "examples/qgc_fence/scenario.json").read_text())
    fence = json.loads((ROOT / "examples/qgc_fence/fence.plan").read_text())
    fence["geoFence"]["breachReturn"] = list(breach)
    fence["rallyPoints"]["points"] = [[47.3850 + 0.001 * k, 8.5100, 60.0] for k in range(rally)]
    (folder / "fence.plan").write_text(json.dumps(fence))
    return folder


@pytest.mark.parametrize("firmware", ["ardupilot", "px4"])
def test_breach_return_and_rally_points_are_carried_into_the_plan_files(example_plans, tmp_path, firmware):
    _, plan, _ = example_plans["qgc_fence"]
    folder = _with_breach_and_rally(tmp_path, rally=3)
    raw = json.loads((folder / "scenario.json").read_text())
    report = []
    paths = export_qgc_plans(raw, plan, tmp_path / "out", base_dir=folder, firmware=firmware, report=report,
                             schedule=False)
    for path in (p for p in paths if p.suffix == ".plan"):
        doc = check_qgc_plan(path.read_text())
        assert doc["geoFence"]["breachReturn"] == [47.42, 8.5, 80.0]
        assert doc["rallyPoints"] == {"points": [[47.385, 8.51, 60.0], [47.386, 8.51, 60.0], [47.387, 8.51, 60.0]],
                                      "version": 2}
    # the return point is one more fence item than 8 vertices and a circle (and 9 bytes more on ArduPilot)
    line = next(r for r in report if r.startswith("A1 "))
    assert re.search(r"; 10/(84|63) items" + (r", 95/672 bytes" if firmware == "ardupilot" else "") +
                     " with its breach return point; 3 rally points;", line), line
    assert any("does not fly to it" in r for r in report) == (firmware == "px4")
    assert not any("outside" in r for r in report)
    # a return point outside the fence is exported as it is, and said
    folder = _with_breach_and_rally(tmp_path / "outside", rally=0, breach=(47.5, 8.5, 80.0))
    report = []
    export_qgc_plans(raw, plan, tmp_path / "outside_out", base_dir=folder, firmware=firmware, report=report)
    assert any("its breach return point lie outside the free space of its fences" in r for r in report)
    # PX4 keeps 7 rally points (DM_KEY_SAFE_POINTS_MAX of older releases, less its statistics slot)
    folder = _with_breach_and_rally(tmp_path / "many", rally=8)
    if firmware == "px4":
        with pytest.raises(ScenarioError, match=r"^A1: its domain 'air' has 8 rally points, PX4 \(plane\) stores at "
                                                r"most 7$"):
            export_qgc_plans(raw, plan, tmp_path / "many_out", base_dir=folder, firmware=firmware)
    else:
        export_qgc_plans(raw, plan, tmp_path / "many_out", base_dir=folder, firmware=firmware, schedule=False)


def test_loader_rule_checker_refuses_what_qgc_refuses(example_plans, tmp_path):
    paths, _ = _export(example_plans["qgc_fence"], tmp_path)
    good = json.loads(paths[0].read_text())
    for edit in (lambda d: d["rallyPoints"].update(points=[[47.4, 8.5]]),  # altitude required
                 lambda d: d["rallyPoints"].update(version=1),  # ignored by QGC: never written
                 lambda d: d["rallyPoints"].pop("points"),
                 lambda d: d["geoFence"].update(breachReturn=[47.4, 8.5]),
                 lambda d: d["geoFence"].update(breachReturn=[98.0, 8.5, 10.0])):
        bad = copy.deepcopy(good)
        edit(bad)
        with pytest.raises((AssertionError, KeyError)):
            check_qgc_plan(json.dumps(bad))
    check_qgc_plan(json.dumps(good))


@pytest.mark.parametrize("firmware", ["ardupilot", "px4"])
@pytest.mark.parametrize("start", [None, START])
@pytest.mark.parametrize("name", ["paper_lake", "paper_lake_flyable", "bay_of_islands", "qgc_fence"])
def test_a_mission_read_back_gives_the_same_route_and_timing(example_plans, tmp_path, name, start, firmware):
    """export -> read_qgc_mission -> the plan's route, speed, wait, takeoff, finish and arrival times."""
    scenario, plan, geo = example_plans[name]
    paths, _ = _export(example_plans[name], tmp_path, firmware=firmware, start_time=start, finish="land")
    rows = list(csv.DictReader((tmp_path / "waypoints.csv").open()))
    for path, platform in zip([p for p in paths if p.suffix == ".plan"], plan["platforms"]):
        back = read_qgc_mission(path, start_time=start)
        mine = [r for r in rows if r["id"] == platform["id"]]
        lonlat = np.array([[float(r["lon"]), float(r["lat"])] for r in mine])
        # the same route (a point whose degrees times 1e7 fall a hair short of the 1e-7 grid
        # is written half a step out: held the same)
        assert np.abs(np.asarray(back["waypoints"])[:, :2] - lonlat).max() < 1e-7
        assert back["speed_mps"] == pytest.approx(platform["speed_mps"], rel=1e-9)
        air = (scenario["domains"][platform["domain"]].get("kind") or default_kind(platform["domain"])) == "air"
        assert (back["takeoff"] is not None) == air
        assert back["finish"]["kind"] == ("land" if air else "loiter") and back["ignored"] == []
        wait = back["wait"]["kind"]
        # A UTC time of day under a minute after the start may have passed when the wait is
        # reached (ArduPilot would wait a day): seconds then (qgc.UTC_DELAY_S_MIN).
        utc = start is not None and firmware == "ardupilot" and platform["departure_s"] >= 60.0
        assert wait == ("loiter" if air and firmware == "ardupilot" else "utc" if utc else "delay")
        # timing: UTC's whole seconds and a loiter's (AP_Mission keeps an integer), rounded
        # up: at most 1 s late, never early; else to the centisecond
        if wait in ("loiter", "utc"):
            assert 0.0 <= back["departure_s"] - platform["departure_s"] < 1.0
            assert -0.01 <= back["arrival_s"][-1] - platform["arrival_s"] < 1.01
            continue
        tol = 0.01
        assert back["departure_s"] == pytest.approx(platform["departure_s"], abs=tol)
        assert back["arrival_s"][-1] == pytest.approx(platform["arrival_s"], abs=tol + 0.01)
        planned = np.array([float(r["arrival_s"]) for r in mine])
        assert np.abs(np.asarray(back["arrival_s"]) - planned).max() < tol + 0.01
    for path in (p for p in paths if p.suffix == ".plan"):  # a UTC wait needs the start to be timed
        back = read_qgc_mission(path)
        assert (back["arrival_s"] is None) == (back["wait"]["kind"] == "utc")


@pytest.mark.parametrize("name", ["paper_lake", "paper_lake_flyable"])
def test_the_geojson_draws_the_routes_the_missions_fly(example_plans, tmp_path, name):
    # In flyable mode the GeoJSON drew the polyline's corners, where every vehicle flies arcs.
    from swarmplan.io import export_geojson

    scenario, plan, geo = example_plans[name]
    paths, _ = _export(example_plans[name], tmp_path)
    doc = json.loads(export_geojson(scenario, plan, tmp_path / "plan.geojson", crs=LOCAL_CRS).read_text())
    drawn = {f["properties"]["id"]: np.asarray(f["geometry"]["coordinates"]) for f in doc["features"]
             if f["properties"]["kind"] == "path"}
    for path, platform in zip([p for p in paths if p.suffix == ".plan"], plan["platforms"]):
        flown = np.asarray(read_qgc_mission(path)["waypoints"])[:, :2]
        assert drawn[platform["id"]].shape == flown.shape
        assert np.abs(drawn[platform["id"]] - flown).max() < 1e-7
        if name == "paper_lake_flyable":
            assert len(flown) > len(platform["path"])  # the arcs' chords


def test_an_export_of_all_draws_the_routes_its_missions_fly(example_plans, tmp_path, monkeypatch):
    # The missions may tighten a flyable route's chords to keep a fence's margin; the KML and
    # GeoJSON written beside them drew the 0.5 m chords instead.  Here a mission's route is
    # moved by 1e-4 degree, as a tightening would change it: the drawings follow it.
    import dataclasses

    from swarmplan.cli import app
    from swarmplan.io import qgc
    from typer.testing import CliRunner

    scenario, plan, geo = example_plans["paper_lake_flyable"]
    (tmp_path / "s.json").write_text(json.dumps(scenario))
    (tmp_path / "p.json").write_text(json.dumps(plan))
    real = qgc.vehicle_missions

    def moved(*args, **kw):
        return [dataclasses.replace(m, route=dataclasses.replace(m.route, lonlat=m.route.lonlat + 1e-4))
                for m in real(*args, **kw)]

    monkeypatch.setattr(qgc, "vehicle_missions", moved)
    monkeypatch.setattr("swarmplan.io.vehicle_missions", moved, raising=False)
    out = tmp_path / "out"
    r = CliRunner().invoke(app, ["export", str(tmp_path / "p.json"), "--scenario", str(tmp_path / "s.json"),
                                 "--crs", LOCAL_CRS, "-o", str(out)])
    assert r.exit_code == 0, r.output
    doc = json.loads((out / "plan.geojson").read_text())
    rows = list(csv.DictReader((out / "waypoints.csv").open()))
    for f in (f for f in doc["features"] if f["properties"]["kind"] == "path"):
        mine = np.array([[float(r["lon"]), float(r["lat"])] for r in rows if r["id"] == f["properties"]["id"]])
        assert np.abs(np.asarray(f["geometry"]["coordinates"]) - mine).max() < 1e-7
    kml = ET.parse(out / "plan.kml").getroot().iter("{http://www.opengis.net/kml/2.2}coordinates")
    first = rows[0]
    assert any(f"{float(first['lon']):.6f}"[:9] in (c.text or "") for c in kml)


def test_mission_reader_lists_what_it_does_not_read(tmp_path):
    doc = {"fileType": "Plan", "version": 1, "geoFence": {}, "rallyPoints": {"points": [], "version": 2},
           "mission": {"version": 2, "firmwareType": 3, "plannedHomePosition": [-35.2, 174.1, 0], "items": [
               {"type": "SimpleItem", "command": 178, "params": [1, 5.0, -1, 0, 0, 0, 0]},
               {"type": "SimpleItem", "command": 16, "params": [0, 2, 0, None, -35.2, 174.1, 0]},
               {"type": "SimpleItem", "command": 20, "params": [0, 0, 0, 0, 0, 0, 0]},
               {"type": "ComplexItem", "complexItemType": "survey"},
               {"type": "SimpleItem", "command": 16, "params": [0, 2, 0, None, -35.2, 174.2, 0]}]}}
    path = tmp_path / "m.plan"
    path.write_text(json.dumps(doc))
    back = read_qgc_mission(path)
    assert back["ignored"] == [20, "ComplexItem"] and len(back["waypoints"]) == 2 and back["wait"] is None
    assert back["arrival_s"][0] == 0.0 and back["arrival_s"][1] == pytest.approx(9_109.6 / 5.0, rel=1e-3)
    # a home or a waypoint without an altitude (null) is at 0 (it was float(None): a traceback)
    doc["mission"]["plannedHomePosition"] = [-35.2, 174.1, None]
    doc["mission"]["items"][1]["params"] = [0, 2, 0, None, -35.2, 174.1, None]
    path.write_text(json.dumps(doc))
    back = read_qgc_mission(path)
    assert back["home"][2] == 0.0 and back["waypoints"][0][2] == 0.0
    doc["mission"]["plannedHomePosition"] = [-35.2, 174.1, "high"]
    path.write_text(json.dumps(doc))
    with pytest.raises(ScenarioError, match=r"plannedHomePosition: the altitude must be a number of metres or null"):
        read_qgc_mission(path)
    doc["mission"]["plannedHomePosition"] = [-35.2, 174.1, 0]
    doc["mission"]["items"][1]["params"] = [0, 2, 0, None, -35.2]
    path.write_text(json.dumps(doc))
    with pytest.raises(ScenarioError, match=r"^m\.plan: mission\.items\[1\]\.params: must be 7 numbers"):
        read_qgc_mission(path)


def test_margin_notes_chart_margins_and_a_plan_with_other_margins(tmp_path, example_plans, geo_scenario, make_plan):
    _, report = _export(example_plans["bay_of_islands"], tmp_path / "boi")
    assert any("chart fences are exported moved back toward the chart by 14.62 m" in r for r in report)
    sc = resolve_scenario(geo_scenario, Path("."))
    plan = make_plan(sc)
    report = []
    export_qgc_plans(sc, plan, tmp_path / "same", report=report, schedule=False)
    assert not any("margin" in r for r in report if r.startswith("note"))
    plan["fence_margins_m"] = {"air": {"keep_in": 3.0, "keep_out": [3.0]}}
    export_qgc_plans(sc, plan, tmp_path / "other", report=report, schedule=False)
    assert any("domain 'air': the plan was made with other fence margins" in r for r in report)


def test_fitting_checks_each_fence_with_its_own_margin():
    t = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    keep_in = {"type": "polygon", "points": np.c_[5000 * np.cos(t), 3000 * np.sin(t)].tolist()}
    s = np.linspace(0, 2 * np.pi, 300, endpoint=False)
    island = {"type": "polygon", "points": np.c_[200 * np.cos(s), 120 + 40 * np.sin(s)].tolist()}  # 80 m off
    rock = {"type": "polygon", "points": [[500.0, -10.0], [510.0, -10.0], [510.0, -20.0], [500.0, -20.0]]}  # 10 m
    route = np.array([[-3000.0, 0.0], [3000.0, 0.0]])
    limits = firmware_limits("ardupilot", "boat")
    fitted = fit_fences(keep_in, [island, rock], route, limits, margins=Margins(50.0, (70.0, 9.99), "plan"))
    assert fitted.corridor_m is not None and fitted.corridor_m > 2 * 70.0  # the corridor keeps the largest margin
    route_line = LineString(route)
    assert all(route_line.distance(Polygon(f["points"])) >= 9.99 for f in fitted.keep_out)
    assert Polygon(fitted.keep_in["points"]).exterior.distance(route_line) >= 9.99
    # each fence is held to its own margin, and named
    with pytest.raises(ScenarioError, match=r"^route: its route comes 10\.00 m from its keep_out\[1\], "
                                            r"needs >= 12 m \(plan\)$"):
        fit_fences(keep_in, [island, rock], route, limits, margins=Margins(0.0, (0.0, 12.0), "plan"))
    with pytest.raises(ScenarioError, match=r"comes 80\.00 m from its keep_out\[0\], needs >= 81 m"):
        fit_fences(keep_in, [island, rock], route, limits, margins=Margins(0.0, (81.0, 0.0), "plan"))


def test_a_planes_loiter_circle_near_its_fence_is_noted(tmp_path, geo_scenario, make_plan):
    # ArduPlane waits on a 60 m circle (WP_LOITER_RAD) at its start: 30 m from the keep-in's
    # north edge, that circle leaves the fence although the route keeps clear of it.
    raw = copy.deepcopy(geo_scenario)
    raw["platforms"][1]["vehicle_type"] = "plane"
    north = -35.21 + 30.0 / 111_000  # the air keep-in's north edge 30 m north of A1's start
    raw["domains"]["air"]["keep_in"]["points"] = [[174.10, -35.28], [174.20, -35.28], [174.20, north], [174.10, north]]
    sc = resolve_scenario(raw, Path("."))
    plan = make_plan(sc)
    notes = [n for m in vehicle_missions(sc, plan, sc["geo"], firmware="ardupilot", finish="loiter")
             for n in m.notes if "loiters at its" in n]
    assert len(notes) == 1 and notes[0].startswith("A1 loiters at its start on a 60 m circle")
    assert "comes -" in notes[0]  # it crosses the fence
    far = copy.deepcopy(geo_scenario)
    far["platforms"][1]["vehicle_type"] = "plane"
    sc = resolve_scenario(far, Path("."))
    assert not [n for m in vehicle_missions(sc, make_plan(sc), sc["geo"], firmware="ardupilot", finish="loiter")
                for n in m.notes if "loiters at its" in n]


def test_an_aircraft_above_the_air_models_reach_is_one_line_not_a_traceback(tmp_path):
    # The equivalent airspeed's standard atmosphere ends at the tropopause: at 50 km its
    # pressure formula took a negative number to a fractional power (a TypeError).
    sc = swarmplan.load_scenario(None).to_dict()
    sc["domains"]["air"]["altitude_m"] = 50_000.0
    plan = swarmplan.plan(sc, seed=1, max_evaluations=300, tolerance=(0, 0)).to_dict()
    with pytest.raises(ScenarioError, match=r"^U\d+: altitude_m 50000: its equivalent airspeed .* up to 11000 m$"):
        export_qgc_plans(sc, plan, tmp_path / "out", crs=LOCAL_CRS)
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_the_api_export_writes_every_file_or_none(example_plans, tmp_path, monkeypatch):
    # export_qgc_plans wrote the .plan files one by one into the folder, then the CSV
    # files: a failure on the way left the missions without their schedule.
    import swarmplan.io.qgc as qgc

    out = tmp_path / "out"
    scenario, plan, geo = example_plans["bay_of_islands"]

    def broken(*args, **kwargs):
        raise ScenarioError("disk full, say")

    monkeypatch.setattr(qgc, "export_schedule_files", broken)
    with pytest.raises(ScenarioError, match="disk full"):
        export_qgc_plans(scenario, plan, out)
    assert not out.exists() or not list(out.iterdir())
    monkeypatch.undo()
    paths = export_qgc_plans(scenario, plan, out)
    assert all(p.parent == out and p.exists() for p in paths)
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == sorted(p.name for p in paths)
    assert {"schedule.csv", "waypoints.csv"} <= {p.name for p in paths}
