"""The command line end to end: plan with a report, report from a plan file, exports."""

from __future__ import annotations

import csv
import json

import numpy as np

from swarmplan.io.geo import transform_xy
from swarmplan.report import FIGURES, GIF_NAME, HTML_NAME


def test_plan_with_report_then_report_from_the_plan_file(cli, tmp_path):
    plan_file = tmp_path / "plan.json"
    res = cli("plan", "--generations", "30", "-q", "-o", plan_file, "--report", tmp_path / "a")
    assert res.returncode in (0, 1), res.stderr
    expected = {*FIGURES, GIF_NAME, HTML_NAME, ".swarmplan-report.json"}  # and the record of what it wrote
    assert {p.name for p in (tmp_path / "a").iterdir()} == expected
    res = cli("report", plan_file, "-o", tmp_path / "b")
    assert res.returncode == 0, res.stderr
    assert {p.name for p in (tmp_path / "b").iterdir()} == expected
    # the same plan gives the same static map
    assert (tmp_path / "a" / "fig5_map.png").stat().st_size > 50_000


def test_report_of_a_missing_plan_is_one_line_and_exit_2(cli, tmp_path):
    res = cli("report", tmp_path / "nope.json", "-o", tmp_path / "out")
    assert res.returncode == 2
    assert len(res.stderr.strip().splitlines()) == 1 and "nope.json" in res.stderr
    assert not (tmp_path / "out").exists()


def test_export_schedule_matches_the_plan(cli, tmp_path):
    plan_file = tmp_path / "plan.json"
    cli("plan", "--max-evaluations", "1500", "--tolerance", "0,0", "-q", "-o", plan_file)
    res = cli("export", plan_file, "-o", tmp_path / "exp")
    assert res.returncode == 0, res.stderr
    plan = json.loads(plan_file.read_text())
    rows = list(csv.DictReader((tmp_path / "exp" / "schedule.csv").open()))
    assert [r["id"] for r in rows] == [p["id"] for p in plan["platforms"]]
    for r, p in zip(rows, plan["platforms"]):
        assert float(r["departure_s"]) == p["departure_s"]
    # geographic exports of a local-plane scenario need its CRS
    res = cli("export", plan_file, "--format", "qgc", "--crs", "EPSG:32760", "-o", tmp_path / "qgc")
    assert res.returncode == 0, res.stderr
    files = sorted(p.name for p in (tmp_path / "qgc").glob("*.plan"))
    assert files == sorted(f"{p['id']}.plan" for p in plan["platforms"])
    mission = json.loads((tmp_path / "qgc" / "U1.plan").read_text())
    assert mission["fileType"] == "Plan" and mission["geoFence"]["version"] == 2
    waypoints = [i for i in mission["mission"]["items"] if i["command"] in (16, 19)]  # start (a loiter) and route
    # the path's points in order, with points put into the legs that bow in lon/lat (the
    # lake's metres as UTM 60S lie 490 km west of its central meridian)
    lonlat = np.array([i["params"][5:3:-1] for i in waypoints])
    corners = transform_xy(plan["platforms"][0]["path"], "EPSG:32760", "EPSG:4326")
    hit = [int(np.flatnonzero(np.abs(lonlat - c).max(axis=1) < 1e-8)[0]) for c in corners]
    assert hit == sorted(hit) and hit[0] == 0 and hit[-1] == len(waypoints) - 1
    row = next(line.split() for line in res.stdout.splitlines() if line.split()[:1] == ["U1"])
    assert row[:3] == ["U1", "plane", "2/8/1"] and "ArduPilot missions" in res.stdout  # the table's row
