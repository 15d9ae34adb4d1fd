"""Continuous-time checks, graded violations and flyable turns on hand-computed cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

import swarmplan
from swarmplan.constraints import flown_paths
from swarmplan.plan import build_plan
from swarmplan.problem import Problem

BIG = {"type": "polygon", "points": [[-20000, -20000], [20000, -20000], [20000, 20000], [-20000, 20000]]}


def scenario(platforms, ranges=None, sea_keep_out=(), time_step=5.0):
    return swarmplan.load_scenario({
        "name": "hand",
        "time_step_s": time_step,
        "domains": {"air": {"altitude_m": 500, "keep_in": BIG},
                    "sea": {"keep_in": BIG, "keep_out": list(sea_keep_out)}},
        "communication_range_m": ranges or {"air-air": None, "sea-sea": None, "air-sea": None},
        "platforms": platforms,
    })


def platform(pid, domain, start, finish, speed, waypoints=0, turn=50.0, safety=100.0):
    return {"id": pid, "domain": domain, "start": start, "finish": finish, "speed_mps": speed,
            "min_turn_radius_m": turn, "safety_radius_m": safety, "waypoints": waypoints}


def evaluate(sc, paths, **kw):
    pr = Problem(sc, **kw)
    x = pr.encode([np.asarray(p, float) for p in paths])
    return pr, x, pr.evaluate(x[None])


class TestHeadOn:
    """Two UAVs at 40 m/s on parallel tracks 50 m apart meet at t = 122.5 s, between samples."""

    def setup_method(self):
        self.sc = scenario([platform("A", "air", [0, 0], [9800, 0], 40.0),
                            platform("B", "air", [9800, 50], [0, 50], 40.0)])
        self.paths = [[[0, 0], [9800, 0]], [[9800, 50], [0, 50]]]

    def test_discrete_check_misses_it(self):
        # At t = 120 s and 125 s they are sqrt(200^2 + 50^2) = 206 m apart: the samples pass.
        _, _, ev = evaluate(self.sc, self.paths, time_check="discrete")
        assert ev.feasible[0]
        assert ev.raw.dmin[0, 0] == pytest.approx(math.hypot(200, 50))

    def test_continuous_check_catches_it(self):
        pr, x, ev = evaluate(self.sc, self.paths, time_check="continuous")
        assert not ev.feasible[0]
        assert ev.raw.dmin[0, 0] == pytest.approx(50.0)
        assert ev.raw.tmin[0, 0] == pytest.approx(122.5)
        assert ev.pair_collision[0, 0] == pytest.approx(150.0)  # 200 m needed
        plan = build_plan(pr, x)
        assert plan.pairs[0]["min_distance_m"] == pytest.approx(50.0)
        assert plan.pairs[0]["min_time_s"] == pytest.approx(122.5)
        [fail] = plan.failures
        assert fail["constraint"] == "collision" and fail["platforms"] == ["A", "B"]
        assert not plan.platforms[0]["constraints"]["collision"]
        assert plan.platforms[0]["constraints"]["geofence"]


class TestLinkBreaksBetweenSamples:
    """A UAV's corner takes it out of range of a waiting USV for about 2 s around t = 112.5 s."""

    H = math.sqrt(2250.0**2 - 1000.0**2)  # the corner's distance from the USV, metres
    RATE = 20.0 * H / 2250.0  # how fast the distance changes near the corner, m/s

    def setup_method(self):
        rng = self.H - self.RATE * 1.0  # exceeded for +-1 s around the corner
        self.sc = scenario(
            [platform("UAV", "air", [-1000, 0], [1000, 0], 20.0, waypoints=1),
             platform("USV", "sea", [0, 0], [0, 10], 0.1)],
            ranges={"air-air": None, "sea-sea": None, "air-sea": rng},
        )
        self.paths = [[[-1000, 0], [0, self.H], [1000, 0]], [[0, 0], [0, 10]]]

    def test_discrete_misses_continuous_catches(self):
        _, _, disc = evaluate(self.sc, self.paths, time_check="discrete")
        pr, x, cont = evaluate(self.sc, self.paths, time_check="continuous")
        assert disc.feasible[0]
        assert not cont.feasible[0]
        # The USV is still waiting at its start (it departs at 225 - 100 = 125 s).
        plan = build_plan(pr, x)
        assert plan.platforms[1]["departure_s"] == pytest.approx(125.0)
        pair = plan.pairs[0]
        assert pair["max_time_s"] == pytest.approx(112.5)
        assert pair["max_distance_m"] == pytest.approx(self.H)
        assert cont.pair_link[0, 0] == pytest.approx(self.RATE, rel=1e-6)
        [fail] = plan.failures
        assert fail["constraint"] == "communication" and "112.5" in fail["message"]


class TestFlyableTurns:
    """A 90-degree corner at (1000, 0) with R_t = 200: the arc cuts the corner."""

    ISLAND = {"type": "polygon", "points": [[900, 5], [990, 5], [990, 60], [900, 60]]}

    def setup_method(self):
        self.sc = scenario([platform("S", "sea", [0, 0], [1000, 1000], 10.0, waypoints=1, turn=200.0)],
                           sea_keep_out=[self.ISLAND])
        self.paths = [[[0, 0], [1000, 0], [1000, 1000]]]

    def test_flown_path_geometry(self):
        pr = Problem(self.sc)
        [flown], [length], [misfit] = flown_paths(pr.tables, pr.encode([np.array(self.paths[0], float)]))
        assert misfit == 0.0
        # tangent points at R / tan(45 deg) = 200 m from the corner, arc of a quarter circle
        assert flown[1] == pytest.approx([800, 0])
        assert flown[-2] == pytest.approx([1000, 200])
        arc = flown[1:-1]
        assert np.hypot(arc[:, 0] - 800, arc[:, 1] - 200) == pytest.approx(np.full(len(arc), 200.0))
        assert length == pytest.approx(2000 - 400 + math.pi / 2 * 200)
        # chords stay within the tolerance of the arc: sagitta of the widest step
        step = np.max(np.hypot(*np.diff(arc, axis=0).T))
        assert 200 - math.sqrt(200**2 - (step / 2) ** 2) <= pr.arc_tol + 1e-9

    def test_arc_enters_island_that_polyline_avoids(self):
        _, _, poly = evaluate(self.sc, self.paths, constraint_mode="polyline")
        pr, x, fly = evaluate(self.sc, self.paths, constraint_mode="flyable")
        assert poly.feasible[0] and poly.violation[0, 0, 0] == 0.0
        assert not fly.feasible[0] and fly.violation[0, 0, 0] > 0.0
        plan = build_plan(pr, x)
        assert plan.constraint_mode == "flyable"
        assert "keep_out[0]" in plan.failures[0]["fence"]
        assert plan.platforms[0]["flown_length_m"] < plan.platforms[0]["polyline_length_m"]

    def test_polyline_plan_reports_flown_length_and_time(self):
        pr, x, _ = evaluate(self.sc, self.paths)
        p = build_plan(pr, x).platforms[0]
        assert p["length_m"] == pytest.approx(2000.0)
        assert p["flown_length_m"] == pytest.approx(1600 + math.pi * 100)
        assert p["flown_time_s"] == pytest.approx(p["flown_length_m"] / 10.0)
        assert len(p["flown_path"]) > 5

    def test_turns_that_do_not_fit_on_a_short_leg(self):
        # Each corner alone fits (rho = 300 m >= 200 m) but together they need 400 m of a 300 m leg.
        paths = [[[0, 0], [1000, 0], [1000, 300], [2000, 300]]]
        sc = scenario([platform("S", "sea", [0, 0], [2000, 300], 10.0, waypoints=2, turn=200.0)])
        _, _, poly = evaluate(sc, paths)
        _, _, fly = evaluate(sc, paths, constraint_mode="flyable")
        assert poly.violation[0, 0, 1] == 0.0
        assert fly.violation[0, 0, 1] == pytest.approx(100.0)


@pytest.mark.parametrize("fence", [
    {"type": "circle", "center": [5000, 0], "radius": 1000},
    {"type": "polygon", "points": [[4000, -1000], [6000, -1000], [6000, 1000], [4000, 1000]]},
])
def test_graded_geofence_shrinks_as_the_path_leaves_the_keep_out(fence):
    sc = scenario([platform("S", "sea", [0, 0], [10000, 0], 10.0, waypoints=1, turn=10.0)], sea_keep_out=[fence])
    pr = Problem(sc)
    offsets = [0, 300, 600, 900, 1200, 1600]
    X = np.array([[5000.0, y] for y in offsets])
    v = pr.evaluate(X).violation[:, 0, 0]
    assert np.all(np.diff(v[v > 0]) < 0)
    # waypoint at the centre: two pieces of 1000 m, each 1 km deep at the waypoint
    assert v[0] == pytest.approx(2 * (1000.0 + 1000.0))
    assert v[-1] == 0.0


def test_graded_separation_and_turning_magnitudes():
    # Separation shortfall grows as two parallel USV tracks come closer.
    def sep(gap):
        sc = scenario([platform("A", "sea", [0, 0], [1000, 0], 5.0), platform("B", "sea", [0, gap], [1000, gap], 5.0)])
        return evaluate(sc, [[[0, 0], [1000, 0]], [[0, gap], [1000, gap]]])[2].pair_collision[0, 0]

    assert sep(250) == 0.0
    assert sep(150) == pytest.approx(50.0)
    assert sep(50) == pytest.approx(150.0)
    # Turning shortfall: 90-degree corner with 1 km legs fits 1000 m.
    sc = scenario([platform("S", "sea", [0, 0], [1000, 1000], 5.0, waypoints=1, turn=1200.0)])
    _, _, ev = evaluate(sc, [[[0, 0], [1000, 0], [1000, 1000]]])
    assert ev.violation[0, 0, 1] == pytest.approx(200.0)


def test_feasibility_rules_prefer_smaller_violation():
    from swarmplan.solvers.base import better_or_equal, rank_order

    f = np.array([10.0, 5.0, 1.0, 2.0])
    cv = np.array([0.0, 0.0, 3.0, 1.0])
    assert list(rank_order(f, cv)) == [1, 0, 3, 2]
    assert better_or_equal(np.array([100.0]), np.array([0.0]), np.array([1.0]), np.array([0.5]))[0]
    assert not better_or_equal(np.array([1.0]), np.array([2.0]), np.array([100.0]), np.array([1.0]))[0]
