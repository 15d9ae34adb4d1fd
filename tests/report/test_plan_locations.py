"""The planner records where each failure happens (``where_m``), and the report marks it."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from swarmplan.io import load_scenario
from swarmplan.plan import build_plan
from swarmplan.problem import Problem
from swarmplan.report import build_report_data, map_figure
from swarmplan.timeline import positions_at


@pytest.fixture(scope="module", params=["polyline", "flyable"])
def bent(request):
    """Nearly straight routes on the paper lake, their waypoints bent 300 m aside (so
    flown arcs differ from corners): they cross keep-outs and each other."""
    sc = load_scenario(None)
    problem = Problem(sc, constraint_mode=request.param)
    paths = []
    for p in sc.platforms:
        path = np.linspace(p.start, p.finish, p.waypoints + 2)
        d = np.subtract(p.finish, p.start)
        path[1:-1] += 300.0 * np.array([-d[1], d[0]]) / np.hypot(*d)
        paths.append(path)
    return sc, problem, build_plan(problem, problem.encode(paths))


def test_failures_record_where(bent):
    sc, problem, plan = bent
    assert not plan.feasible
    kinds = {f["constraint"] for f in plan.failures}
    assert {"geofence", "collision"} <= kinds
    ent = {p["id"]: p for p in plan.platforms}
    checked = "flown_path" if problem.flyable else "path"
    for f in plan.failures:
        where = np.asarray(f["where_m"])
        if f["constraint"] == "geofence":
            (pid,) = f["platforms"]
            dom = sc.domains[ent[pid]["domain"]]
            (pt,) = where
            fence = f["fence"].split()[-1]
            if fence == "keep-in":
                assert not dom.keep_in.shape().buffer(-1e-6).contains(shapely.Point(pt))
            else:
                k = int(fence[len("keep_out["):-1])
                assert dom.keep_out[k].shape().buffer(1e-6).contains(shapely.Point(pt))
            # On the path that was checked.
            assert shapely.LineString(ent[pid][checked]).distance(shapely.Point(pt)) < 1e-6
        elif f["constraint"] in ("collision", "communication"):
            expect = [positions_at(np.asarray(ent[i][checked]), ent[i]["speed_mps"], ent[i]["departure_s"],
                                   [f["time_s"]])[0] for i in f["platforms"]]
            assert where == pytest.approx(np.array(expect), abs=1e-6)
            assert np.hypot(*(where[0] - where[1])) == pytest.approx(f["distance_m"], abs=1e-3)
        elif f["constraint"] == "turning" and "waypoint" in f:
            (pid,) = f["platforms"]
            assert where[0] == pytest.approx(ent[pid]["path"][f["waypoint"]])


def test_report_marks_every_failure(bent):
    sc, _, plan = bent
    d = plan.to_dict()
    fig = map_figure(build_report_data(sc.to_dict(), d))
    marks = [a for a in fig.axes[0].get_lines() if (a.get_gid() or "").startswith("violation:")]
    assert len(marks) == len(d["failures"])


def test_report_moves_platforms_as_the_plan_was_checked(bent):
    """The report's motion reproduces the checked distances: a pair failure's distance
    at its moment (polyline plans move on the corners, flyable plans on the arcs)."""
    sc, _, plan = bent
    d = build_report_data(sc.to_dict(), plan.to_dict())
    by = {p.id: p for p in d.platforms}
    pairs = [f for f in plan.failures if f["constraint"] in ("collision", "communication")]
    assert pairs
    for f in pairs:
        a, b = (by[i] for i in f["platforms"])
        xy = [positions_at(p.motion_path, p.speed_mps, p.departure_s, [f["time_s"]])[0] for p in (a, b)]
        assert np.hypot(*(xy[0] - xy[1])) == pytest.approx(f["distance_m"], abs=1e-3)
