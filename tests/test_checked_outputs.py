"""What is checked is what is flown: export and report re-check a plan file and write only
the check's numbers; an infeasible or edited plan is refused in one line (exit 2, nothing
written) unless --allow-infeasible, and then every output says NOT FEASIBLE."""

from __future__ import annotations

import copy
import csv
import json
from pathlib import Path

import numpy as np
import pytest
import shapely

import swarmplan
from swarmplan.io.geo import to_geographic
from swarmplan.limits import NO_RANGE, NO_SEPARATION, PairLimits
from swarmplan.mission import Checker
from swarmplan.planner import checked_mission, plan_problem
from swarmplan.report.data import build_report_data
from swarmplan.report.figures import plan_summary

ROOT = Path(__file__).resolve().parents[1]
CRS = ("--crs", "EPSG:32760")  # the lake's metres placed on the Earth, for QGroundControl files


@pytest.fixture(scope="module")
def lake_plan(tmp_path_factory):
    """A feasible plan of the built-in lake, as a plan file: (path, its dict)."""
    plan = swarmplan.plan(None, seed=1, max_evaluations=1500, tolerance=(0, 0))
    assert plan.feasible
    path = tmp_path_factory.mktemp("lake") / "plan.json"
    plan.write(path)
    return path, json.loads(path.read_text())


def _edited(tmp_path, plan: dict, edit) -> Path:
    d = copy.deepcopy(plan)
    edit(d)
    path = tmp_path / "edited.json"
    path.write_text(json.dumps(d))
    return path


def _refused(res, *words):
    """Exit 2, one line on stderr naming ``words``, no traceback."""
    assert res.returncode == 2, res.stdout + res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in res.stderr, res.stderr
    for w in words:
        assert w in lines[0], lines[0]
    return lines[0]


# ----------------------------------------------------------------- the core


def test_one_encoding_of_no_limit(lake):
    lim = PairLimits.of(lake, 0.5)
    cross = ~lim.has_separation
    assert cross.any() and not np.isnan(lim.separation).any() and not np.isnan(lim.range).any()
    assert (lim.separation[cross] == NO_SEPARATION).all() and (lim.separation_checked[cross] == NO_SEPARATION).all()
    unlinked = PairLimits.of(lake.model_copy(update={"communication_range_m": {
        k: None for k in lake.communication_range_m}}))
    assert (unlinked.range == NO_RANGE).all()
    d = np.full(len(lim.pair_i), 1.0)  # everybody 1 m apart
    col, link = lim.margins(d, d)
    assert (col[cross] == np.inf).all() and (col[~cross] == 1.0 - lim.separation[~cross] - 0.5).all()
    assert (link == lim.range - 0.5 - 1.0).all()
    v_col, v_link = lim.violations(d, d)
    assert (v_col == np.maximum(0.0, -col)).all() and (v_link == 0.0).all() and v_col[~cross].min() > 0


def test_mission_settles_kind_altitude_type_and_schedule(lake, lake_plan):
    _, plan = lake_plan
    m = checked_mission(lake, plan)
    assert m.feasible and m.disagreements == () and m.tolerance == (0.0, 0.0)
    for v, p in zip(m.vehicles, lake.platforms):
        kind = lake.domains[p.domain].kind
        assert v.kind == kind and v.vehicle_type == ("boat" if kind == "surface" else "plane")
        assert v.altitude_m == (0.0 if kind == "surface" else lake.domains[p.domain].altitude_m)
        t = v.passing_times()
        assert t.shape == (len(v.checked_path),) and t[0] == v.departure_s
        assert t[-1] == pytest.approx(v.arrival_s) and (np.diff(t) >= 0).all()
    assert any(v.surface for v in m.vehicles) and any(v.altitude_m > 0 for v in m.vehicles)
    col, link = m.margins()
    assert min(col.min(), link.min()) >= 0.0  # feasible: every margin held
    # The checker owns the limits: its margins are the mission's.
    _, _, problem, _ = plan_problem(lake, plan)
    assert np.array_equal(Checker.of(problem).margins(m.min_distance_m, m.max_distance_m)[0], col)


# ----------------------------------------------------------------- export and report refuse


def test_every_stated_number_is_compared_with_the_check(lake, lake_plan):
    _, plan = lake_plan
    for field in ("departure_s", "speed_mps", "travel_time_s", "arrival_s", "length_m"):
        d = copy.deepcopy(plan)
        d["platforms"][5][field] += 0.01
        (line,) = checked_mission(lake, d).disagreements
        assert line.startswith(f"plan.platforms[{d['platforms'][5]['id']}].{field}: ")
    d = copy.deepcopy(plan)
    d["platforms"][5]["flown_path"][3][0] += 1.0
    d["mission_time_s"] += 1.0
    assert [x.split(":")[0] for x in checked_mission(lake, d).disagreements] == [
        f"plan.platforms[{d['platforms'][5]['id']}].flown_path", "plan.mission_time_s"]
    d = {"platforms": [{"id": p["id"], "path": p["path"]} for p in plan["platforms"]]}  # minimal: nothing stated
    assert checked_mission(lake, d).disagreements == ()


@pytest.mark.parametrize("field, value", [("departure_s", "+15.8"), ("departure_s", -100.0), ("speed_mps", 1.0)])
def test_an_edited_number_is_refused_by_export_and_report(cli, tmp_path, lake_plan, field, value):
    path, plan = lake_plan

    def edit(d):
        p = d["platforms"][3]
        p[field] = p[field] + float(value) if isinstance(value, str) else value

    edited = _edited(tmp_path, plan, edit)
    assert cli("check", ROOT / "src/swarmplan/data/paper_lake.json", edited).returncode == 0  # check reads paths only
    for cmd in (["export", edited, "-o", tmp_path / "out", *CRS], ["report", edited, "-o", tmp_path / "rep"]):
        _refused(cli(*cmd), f"plan.platforms[{plan['platforms'][3]['id']}].{field}", "--allow-infeasible")
    assert not (tmp_path / "out").exists() and not (tmp_path / "rep").exists()


def test_an_allowed_edited_plan_is_exported_with_the_checks_numbers(cli, tmp_path, lake_plan):
    path, plan = lake_plan

    def edit(d):
        d["platforms"][3]["departure_s"] = 17.0
        d["platforms"][3]["speed_mps"] = 1.0

    edited = _edited(tmp_path, plan, edit)
    res = cli("export", edited, "-o", tmp_path / "out", *CRS, "--allow-infeasible")
    assert res.returncode == 0, res.stderr
    assert "warning: ignoring what the plan file states" in res.stderr
    rows = {r["id"]: r for r in csv.DictReader((tmp_path / "out" / "schedule.csv").open())}
    mine = plan["platforms"][3]
    assert float(rows[mine["id"]]["departure_s"]) == mine["departure_s"] != 17.0
    assert float(rows[mine["id"]]["speed_mps"]) == mine["speed_mps"] != 1.0
    doc = json.loads((tmp_path / "out" / f"{mine['id']}.plan").read_text())
    speed = next(i["params"][1] for i in doc["mission"]["items"] if i["command"] == 178)
    assert speed == mine["speed_mps"] and doc["swarmplan"]["departure_s"] == mine["departure_s"]


@pytest.mark.parametrize("how", ["swapped ids", "moved start", "missing platform", "extra platform"])
def test_a_plan_of_other_platforms_is_refused_cleanly(cli, tmp_path, lake_plan, how):
    path, plan = lake_plan

    def edit(d):
        ps = d["platforms"]
        if how == "swapped ids":
            ps[0]["id"], ps[1]["id"] = ps[1]["id"], ps[0]["id"]
        elif how == "moved start":
            ps[2]["path"][0][0] += 50.0
        elif how == "missing platform":
            ps.pop()
        else:
            ps.append({**ps[0], "id": "ZZ9"})

    edited = _edited(tmp_path, plan, edit)
    for cmd in (["export", edited, "-o", tmp_path / "out", *CRS], ["report", edited, "-o", tmp_path / "rep"],
                ["export", edited, "-o", tmp_path / "out", *CRS, "--allow-infeasible"]):
        _refused(cli(*cmd), "plan.platforms")
    assert not (tmp_path / "out").exists() and not (tmp_path / "rep").exists()


@pytest.fixture(scope="module")
def collision_only(tmp_path_factory, lake_plan):
    """The lake plan checked against a lake whose boats need more room: a plan file that
    fails by collision only, and says so itself (as `plan` would write it)."""
    _, plan = lake_plan
    lake = swarmplan.load_scenario(None)
    sea = [k for k, p in enumerate(lake.platforms) if lake.domains[p.domain].kind == "surface"]
    closest = min(q["min_distance_m"] for q in plan["pairs"] if q["same_domain"]
                  and {q["between"][0], q["between"][1]} <= {lake.platforms[k].id for k in sea})
    d = lake.to_dict()
    for k in sea:
        d["platforms"][k]["safety_radius_m"] = (closest + 10.0) / 2.0
    folder = tmp_path_factory.mktemp("crowded")
    (folder / "crowded.json").write_text(json.dumps(d))
    checked = swarmplan.check(folder / "crowded.json", plan)
    assert not checked.feasible and {f["constraint"] for f in checked.failures} == {"collision"}
    checked.write(folder / "plan.json")
    return folder / "plan.json"


def test_an_infeasible_plan_is_not_exported_unless_allowed_and_then_says_so(cli, tmp_path, collision_only):
    line = _refused(cli("export", collision_only, "-o", tmp_path / "out", *CRS), "not feasible", "--allow-infeasible")
    assert "apart" in line  # the first failure, in words
    assert not (tmp_path / "out").exists()
    res = cli("export", collision_only, "-o", tmp_path / "out", *CRS, "--allow-infeasible")
    assert res.returncode == 0, res.stderr
    assert "warning: NOT FEASIBLE" in res.stderr
    for name in ("schedule.csv", "waypoints.csv"):
        rows = list(csv.DictReader((tmp_path / "out" / name).open()))
        assert rows and {r["plan_feasible"] for r in rows} == {"false"}, name
    params = list((tmp_path / "out").glob("*.param"))
    assert params and all("# NOT FEASIBLE" in p.read_text() for p in params)
    docs = [json.loads(p.read_text()) for p in (tmp_path / "out").glob("*.plan")]
    assert docs and all(d["swarmplan"]["plan_feasible"] is False and "NOT FEASIBLE" in d["swarmplan"]["warning"]
                        for d in docs)
    assert "(NOT FEASIBLE)</name>" in (tmp_path / "out" / "plan.kml").read_text()
    geo = json.loads((tmp_path / "out" / "plan.geojson").read_text())
    assert geo["swarmplan"]["feasible"] is False
    assert all(f["properties"]["plan_feasible"] is False for f in geo["features"] if f["properties"]["kind"] == "path")


def test_a_hand_flipped_feasible_flag_is_never_titled_feasible(cli, tmp_path, lake, lake_plan):
    _, plan = lake_plan
    # U1's first waypoint moved into the air domain's first keep-out; the flag left at true
    u1 = next(k for k, p in enumerate(lake.platforms) if p.id == "U1")
    fence = lake.domains[lake.platforms[u1].domain].keep_out[0].shape()
    inside = fence.representative_point()

    def edit(d):
        d["platforms"][u1]["path"][1] = [inside.x, inside.y]
        d["feasible"] = True

    edited = _edited(tmp_path, plan, edit)
    _refused(cli("report", edited, "-o", tmp_path / "rep"), "plan.")
    data = build_report_data(lake, json.loads(edited.read_text()))
    assert not data.feasible and "NOT feasible" in plan_summary(data)
    res = cli("report", edited, "-o", tmp_path / "rep", "--allow-infeasible")
    assert res.returncode == 0, res.stderr
    assert "warning" in res.stderr and (tmp_path / "rep" / "fig5_map.png").exists()


@pytest.fixture(scope="module")
def geo_plan(tmp_path_factory):
    """A feasible plan of the QGroundControl-fence example (lon/lat): (path, dict, scenario)."""
    sc = swarmplan.load_scenario(ROOT / "examples/qgc_fence/scenario.json")
    plan = swarmplan.plan(sc, seed=1, max_evaluations=600)
    assert plan.feasible
    path = tmp_path_factory.mktemp("geo") / "plan.json"
    plan.write(path)
    return path, json.loads(path.read_text()), sc


def test_path_lonlat_moved_onto_a_keep_out_is_refused_and_never_exported(cli, tmp_path, geo_plan):
    _, plan, sc = geo_plan
    fence = sc.domains["air"].keep_out[0].shape()
    spot = to_geographic(np.array([[fence.representative_point().x, fence.representative_point().y]]), sc.geo)[0]

    def edit(d):
        d["platforms"][0]["path_lonlat"][1] = spot.tolist()

    edited = _edited(tmp_path, plan, edit)
    assert cli("check", ROOT / "examples/qgc_fence/scenario.json", edited).returncode == 0
    _refused(cli("export", edited, "-o", tmp_path / "out"), "plan.platforms[A1].path_lonlat[1]")
    assert not (tmp_path / "out").exists()
    res = cli("export", edited, "-o", tmp_path / "out", "--format", "qgc", "--allow-infeasible")
    assert res.returncode == 0, res.stderr
    doc = json.loads((tmp_path / "out" / "A1.plan").read_text())
    wps = np.array([i["params"][5:3:-1] for i in doc["mission"]["items"] if i["command"] in (16, 19)])
    expect = to_geographic(np.asarray(plan["platforms"][0]["path"]), sc.geo)
    # the checked path's corners, not the file's lon/lat (with points put into a long leg
    # where it bows in lon/lat)
    hit = [int(np.flatnonzero(np.abs(wps - e).max(axis=1) < 1e-8)[0]) for e in expect]
    assert hit == sorted(hit) and hit[0] == 0 and hit[-1] == len(wps) - 1
    assert not shapely.Polygon(to_geographic(np.asarray(fence.exterior.coords), sc.geo)).contains(
        shapely.MultiPoint(wps))


def test_export_says_when_a_plan_holds_less_than_its_scenario_asks(cli, lake_plan, tmp_path):
    # The lake asks for the default envelope; this plan was made for none (tolerance 0,0).
    path, _ = lake_plan
    res = cli("export", path, "--format", "csv", "-o", tmp_path / "knife")
    assert res.returncode == 0, res.stderr
    assert ("the plan holds the execution envelope it was made for, departures up to 0 s late and speeds within "
            "0 % (continuous check), less than its scenario's 10 s and 5 %") in res.stderr
    robust = swarmplan.plan(None, seed=1)
    assert robust.feasible and robust.tolerance == {"delay_s": 10.0, "speed_pct": 5.0}
    robust.write(tmp_path / "robust.json")
    res = cli("export", tmp_path / "robust.json", "--format", "csv", "-o", tmp_path / "robust")
    assert res.returncode == 0 and "warning" not in res.stderr, res.stderr


def test_a_circle_fence_is_written_in_ground_metres_under_a_given_crs(cli, lake_plan, tmp_path):
    # The lake's metres read as UTM zone 60S are grid metres: at the lake the zone's scale is
    # about 1.00046, so a circle of r grid metres is r / 1.00046 metres on the ground.
    import pyproj

    path, _ = lake_plan
    res = cli("export", path, "--format", "qgc", *CRS, "-o", tmp_path / "out")
    assert res.returncode == 0, res.stderr
    lake = json.loads((ROOT / "examples" / "paper_lake.json").read_text())
    radius = {f["radius"] for d in lake["domains"].values() for f in d.get("keep_out", []) if f["type"] == "circle"}
    utm = pyproj.Proj("EPSG:32760")
    written = []
    for plan_file in (tmp_path / "out").glob("*.plan"):
        for c in json.loads(plan_file.read_text())["geoFence"]["circles"]:
            lat, lon = c["circle"]["center"]
            k = utm.get_factors(lon, lat).meridional_scale
            assert abs(k - 1.0) > 1e-4  # the check below tells the scaled radius from the grid one
            written.append(c["circle"]["radius"] * k)
    assert written and all(min(abs(w - r) for r in radius) < 1e-6 for w in written)


def test_a_plan_of_the_built_in_scenario_exports_its_fences_whatever_path_it_names(cli, lake_plan, tmp_path):
    # The check uses the built-in lake when the plan says so; the fences written must be its
    # too, not those of a file the plan's record also names.
    path, d = lake_plan
    edited = _edited(tmp_path, d, lambda p: p["source"].update(path=str(ROOT / "examples" / "crossing_fast.json")))
    for plan_file, out in ((path, "own"), (edited, "named")):
        res = cli("export", plan_file, "--format", "geojson", *CRS, "-o", tmp_path / out)
        assert res.returncode == 0, res.stderr
    assert d["source"]["builtin"] is True
    assert (tmp_path / "own" / "plan.geojson").read_text() == (tmp_path / "named" / "plan.geojson").read_text()


def test_a_plan_made_with_the_discrete_check_is_exported_only_if_it_holds_in_continuous_time(cli, tmp_path):
    # Two aircraft at 40 m/s on parallel tracks 50 m apart meet at t = 122.5 s, between the
    # 5 s samples: the discrete plan says feasible, and export sent it on that word.
    from swarmplan.plan import build_plan
    from swarmplan.problem import Problem

    big = {"type": "polygon", "points": [[-20000, -20000], [20000, -20000], [20000, 20000], [-20000, 20000]]}
    raw = {"name": "head-on", "time_step_s": 5.0, "domains": {"air": {"altitude_m": 500, "keep_in": big}},
           "communication_range_m": {"air-air": None},
           "platforms": [{"id": i, "domain": "air", "start": s, "finish": f, "speed_mps": 40.0,
                          "min_turn_radius_m": 50.0, "safety_radius_m": 100.0, "waypoints": 0}
                         for i, s, f in (("A", [0, 0], [9800, 0]), ("B", [9800, 50], [0, 50]))]}
    (tmp_path / "head-on.json").write_text(json.dumps(raw))
    sc = swarmplan.load_scenario(tmp_path / "head-on.json")
    pr = Problem(sc, time_check="discrete", tolerance=(0.0, 0.0))
    plan = build_plan(pr, pr.encode([np.array([[0.0, 0.0], [9800.0, 0.0]]), np.array([[9800.0, 50.0], [0.0, 50.0]])]))
    assert plan.feasible and plan.time_check == "discrete"
    plan.write(tmp_path / "plan.json")
    line = _refused(cli("export", tmp_path / "plan.json", "--format", "csv", "-o", tmp_path / "out"),
                    "in continuous time", "discrete check", "A-B", "--allow-infeasible")
    assert "122.5" in line and not (tmp_path / "out").exists()
    # the API checks it so too: its files say NOT FEASIBLE
    from swarmplan.io import export_qgc_plans

    paths = export_qgc_plans(raw, plan, tmp_path / "api", crs="EPSG:32760")
    docs = [json.loads(p.read_text()) for p in paths if p.suffix == ".plan"]
    assert docs and all(d["swarmplan"]["plan_feasible"] is False for d in docs)
    # its own check still says what it was made with
    assert cli("check", tmp_path / "head-on.json", tmp_path / "plan.json").returncode == 0
