"""Each constraint on hand-computed cases, through the kernel, the reference and the plan."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

import reference
from builders import NOTCHED_SEA, open_water, platform
from swarmplan import load_scenario
from swarmplan.plan import build_plan
from swarmplan.problem import Problem

GEO, TURN, COL, LINK = range(4)


def run(d: dict, paths, time_check="continuous"):
    """Load a dict scenario, evaluate the given paths; return (problem, x, evaluation, plan)."""
    sc = load_scenario(d)
    problem = Problem(sc, time_check=time_check, broad_phase=True)  # so the check below means something
    x = problem.encode([np.asarray(p, dtype=float) for p in paths])
    ev = problem.evaluate(x[None], exact=True)  # measurements of every pair, no broad phase
    assert (problem.evaluate(x[None]).pair_collision == ev.pair_collision).all()
    return problem, x, ev, build_plan(problem, x)


def failures(plan, constraint):
    return [f for f in plan.failures if f["constraint"] == constraint]


def straight(a, b, n):
    """a, n evenly spaced points on ab, b."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return a + np.linspace(0, 1, n + 2)[:, None] * (b - a)


# -- turning (eq. 9-13) --------------------------------------------------------------


def _turn_case(r_t, legs=(1000.0, 1000.0)):
    d = open_water([platform("U1", "sea", [0, 0], [legs[0], legs[1]], turn=r_t)])
    return run(d, [[[0, 0], [legs[0], 0], [legs[0], legs[1]]]])


def test_right_angle_with_1km_legs_has_inscribed_radius_1000():
    problem, x, ev, plan = _turn_case(1200.0)
    assert ev.raw.rho_min[0, 0] == pytest.approx(1000.0, rel=1e-12)
    assert ev.raw.rho_wp[0, 0] == 1
    assert ev.violation[0, 0, TURN] == pytest.approx(200.0, rel=1e-12)
    assert not ev.feasible[0]
    (f,) = failures(plan, "turning")
    assert f["platforms"] == ["U1"] and f["waypoint"] == 1
    assert f["radius_m"] == pytest.approx(1000.0) and f["required_m"] == 1200.0
    assert "U1" in f["message"] and "waypoint 1" in f["message"] and "1000.0 m" in f["message"]
    assert not plan.platforms[0]["constraints"]["turning"]
    assert reference.evaluate(problem.scenario, x).violation[0]["turning"] == pytest.approx(200.0)


@pytest.mark.parametrize("r_t", [900.0, 1000.0])
def test_right_angle_fits_a_smaller_or_equal_radius(r_t):
    _, _, ev, plan = _turn_case(r_t)
    assert ev.violation[0, 0, TURN] == 0.0
    assert ev.feasible[0] and plan.feasible and plan.failures == []


def test_inscribed_radius_uses_the_shorter_leg_and_half_angle():
    _, _, ev, _ = _turn_case(600.0, legs=(1000.0, 500.0))
    assert ev.raw.rho_min[0, 0] == pytest.approx(500.0)  # l = 500, alpha = 90 deg
    assert ev.violation[0, 0, TURN] == pytest.approx(100.0)
    # interior angle 60 deg: rho = l tan(30 deg)
    p = [0, 0], [1000, 0], [1000 - 1000 * math.cos(math.pi / 3), 1000 * math.sin(math.pi / 3)]
    _, _, ev, _ = run(open_water([platform("U1", "sea", p[0], p[2], turn=1000)]), [p])
    assert ev.raw.rho_min[0, 0] == pytest.approx(1000 * math.tan(math.pi / 6), rel=1e-12)
    assert ev.violation[0, 0, TURN] == pytest.approx(1000 - 1000 * math.tan(math.pi / 6), rel=1e-12)


@pytest.mark.parametrize("alpha_deg, legs", [(120.0, (1000.0, 1000.0)), (135.0, (1000.0, 800.0)),
                                             (150.0, (600.0, 1000.0)), (170.0, (1000.0, 1000.0))])
def test_obtuse_corners_have_inscribed_radius_l_tan_half_alpha(alpha_deg, legs):
    # alpha is the interior angle between the legs (180 deg: straight on), so an obtuse
    # alpha is a gentle turn by 180 - alpha; rho = l tan(alpha / 2) > l
    alpha = math.radians(alpha_deg)
    p = [[0.0, 0.0], [legs[0], 0.0], [legs[0] + legs[1] * math.cos(math.pi - alpha), legs[1] * math.sin(math.pi - alpha)]]
    rho = min(legs) * math.tan(alpha / 2)
    for r_t, short in ((0.9 * rho, 0.0), (1.1 * rho, 0.1 * rho)):
        problem, x, ev, plan = run(open_water([platform("U1", "sea", p[0], p[2], turn=r_t)]), [p])
        assert ev.raw.rho_min[0, 0] == pytest.approx(rho, rel=1e-12) and ev.raw.rho_wp[0, 0] == 1
        assert ev.violation[0, 0, TURN] == pytest.approx(short, rel=1e-9, abs=1e-9)
        assert plan.feasible == (short == 0.0)
        assert reference.evaluate(problem.scenario, x).violation[0]["turning"] == pytest.approx(short, abs=1e-6)


def test_straight_through_waypoints_are_no_turn():
    # Waypoints on the start-finish line: alpha = pi, no turn at all, whatever the rounding.
    rows = []
    cases = [([2822, 6020], [11330, 11900], 1), ([3317, 4994], [9785, 8685], 3), ([0.1, 0.3], [7777.7, 1234.5], 2),
             ([1, 1], [9001, 1], 3)]
    for start, finish, n in cases:
        d = open_water([platform("U1", "sea", start, finish, turn=300, waypoints=n)])
        _, _, ev, plan = run(d, [straight(start, finish, n)])
        rows.append((ev.violation[0, 0, TURN], plan.feasible))
    assert rows == [(0.0, True)] * len(cases)


def test_reversal_and_repeated_waypoint_are_impossible_turns():
    d = open_water([platform("U1", "sea", [0, 0], [0, 500], turn=50, waypoints=2)])
    _, _, ev, _ = run(d, [[[0, 0], [1000, 0], [1000, 0], [0, 500]]])  # repeated point: rho = 0
    assert ev.raw.rho_min[0, 0] == 0.0 and ev.violation[0, 0, TURN] >= 50.0
    _, _, ev, _ = run(d, [[[0, 0], [1000, 0], [0, 0.0], [0, 500]]])  # back the same way
    assert ev.raw.rho_min[0, 0] == pytest.approx(0.0, abs=1e-9)



@pytest.mark.parametrize("mode", ["polyline", "flyable"])
def test_legs_too_short_to_multiply_are_a_repeated_point(mode):
    # Two legs of 1e-300 m: |u| |w| underflows to 0, which used to divide by zero in the
    # turning and flown-path kernels (ZeroDivisionError).  Such a corner is a repeated point.
    d = open_water([platform("U1", "sea", [0, 0], [0, 500], turn=50, waypoints=2)])
    problem = Problem(load_scenario(d), constraint_mode=mode)
    x = problem.encode([np.array([[0, 0], [0, 1e-300], [1e-300, 1e-300], [0, 500]])])
    ev = problem.evaluate(x[None], exact=True)
    if mode == "polyline":
        assert ev.raw.rho_min[0, 0] == 0.0 and ev.violation[0, 0, TURN] >= 50.0
    ref = reference.evaluate(load_scenario(d), x, constraint_mode=mode, arc_tol=problem.arc_tol)
    assert ev.violation[0, 0, TURN] == pytest.approx(ref.violation[0]["turning"], abs=1e-9)

# -- geo-fence (eq. 8) -------------------------------------------------------------


def _notch(paths, keep_out=(), finish=(9000, 8000)):
    d = open_water([platform("S1", "sea", [1000, 8000], finish, waypoints=2)],
                   keep_in={"type": "polygon", "points": NOTCHED_SEA}, keep_out=keep_out)
    return run(d, paths)


def test_segment_crossing_a_concave_keep_ins_notch():
    path = [[1000, 8000], [3000, 5000], [7000, 5000], [9000, 8000]]
    keep_in = shapely.Polygon(NOTCHED_SEA)
    assert all(keep_in.covers(shapely.Point(p)) for p in path)  # every point inside: the paper's convex test passes
    problem, x, ev, plan = _notch([path])
    ref = reference.evaluate(problem.scenario, x)
    assert ref.fence_length[0] == pytest.approx(2000.0, rel=1e-12)  # x = 4000 .. 6000 at y = 5000
    # graded: the piece's length plus its depth, 1000 m from both notch walls at x = 5000
    assert ev.violation[0, 0, GEO] == pytest.approx(2000.0 + 1000.0, rel=1e-12)
    assert ref.violation[0]["geofence"] == pytest.approx(3000.0, rel=1e-12)
    (f,) = failures(plan, "geofence")
    assert f["platforms"] == ["S1"] and f["fence"] == "sea keep-in"
    assert f["segment"] == ["waypoint 1", "waypoint 2"]
    assert f["violation_m"] == pytest.approx(3000.0)
    assert "outside the sea keep-in" in f["message"]


def test_diagonal_notch_crossing_exact_length():
    # (3000, 6000) -> (7000, 4500) enters the notch at x=4000 (y=5625), leaves at x=6000 (y=4875)
    problem, x, ev, plan = _notch([[[1000, 8000], [3000, 6000], [7000, 4500], [9000, 8000]]])
    assert reference.evaluate(problem.scenario, x).fence_length[0] == pytest.approx(math.hypot(2000, 750))
    # deepest at x = 5000, 1000 m from both walls (and 1250 m above the notch's bottom)
    assert ev.violation[0, 0, GEO] == pytest.approx(math.hypot(2000, 750) + 1000.0, rel=1e-12)
    assert plan.platforms[0]["violations"]["geofence"] == pytest.approx(math.hypot(2000, 750) + 1000.0)


def test_path_around_the_notch_is_inside():
    _, _, ev, plan = _notch([[[1000, 8000], [3900, 3900], [6100, 3900], [9000, 8000]]])
    assert ev.violation[0, 0, GEO] == 0.0 and plan.platforms[0]["constraints"]["geofence"]


def test_running_along_the_keep_in_boundary_is_inside():
    # The notch's walls are keep-in boundary: the keep-in is closed.
    _, _, ev, _ = _notch([[[1000, 8000], [4000, 9000], [4000, 5000], [1000, 3000]]], finish=(1000, 3000))
    assert ev.violation[0, 0, GEO] == pytest.approx(0.0, abs=1e-9)
    _, _, ev, _ = _notch([[[1000, 8000], [4000, 4000], [6000, 4000], [9000, 8000]]])
    assert ev.violation[0, 0, GEO] == pytest.approx(0.0, abs=1e-9)


CIRCLE = {"type": "circle", "center": [0, 0], "radius": 500}
FAR_BOX = {"type": "polygon", "points": [[5000, 5000], [6000, 5000], [6000, 6000]]}


def _circle_case(y):
    d = open_water([platform("S1", "sea", [-2000, y], [2000, y])], keep_out=[FAR_BOX, CIRCLE])
    return run(d, [[[-2000, y], [0, y], [2000, y]]])


def test_path_tangent_to_a_circle_keep_out_is_allowed():
    _, _, ev, plan = _circle_case(500.0)
    assert ev.violation[0, 0, GEO] == 0.0
    assert plan.feasible


def test_path_one_metre_inside_a_circle_keep_out():
    problem, x, ev, plan = _circle_case(499.0)
    chord = 2 * math.sqrt(500**2 - 499**2)
    ref = reference.evaluate(problem.scenario, x)
    assert ref.fence_length[0] == pytest.approx(chord, rel=1e-9)
    # two pieces (the waypoint splits the chord), each 1 m deep at the waypoint
    assert ev.violation[0, 0, GEO] == pytest.approx(chord + 2 * 1.0, rel=1e-9)
    assert ref.violation[0]["geofence"] == pytest.approx(chord + 2.0, rel=1e-9)
    (f,) = failures(plan, "geofence")
    assert f["fence"] == "sea keep_out[1]" and f["platforms"] == ["S1"]
    assert f["segment"] in (["start", "waypoint 1"], ["waypoint 1", "finish"])
    assert "inside sea keep_out[1]" in f["message"]
    # the chord is analytic: a buffered polygon would give a shorter one
    buffered = shapely.LineString([(-2000, 499), (2000, 499)]).intersection(shapely.Point(0, 0).buffer(500)).length
    assert buffered < chord - 0.1


def test_a_flyable_geofence_failure_names_the_routes_leg():
    # The kernels count segments of the flown path (its sampled arcs): a keep-out on the
    # last leg was named "waypoint 9 -> waypoint 10" on a route of three waypoints.
    box = {"type": "polygon", "points": [[2900, 1800], [3100, 1800], [3100, 2200], [2900, 2200]]}
    d = open_water([platform("S1", "sea", [0, 0], [3000, 3000], turn=200.0, waypoints=3)], keep_out=[box])
    route = [[0, 0], [1000, 0], [2000, 1000], [3000, 1000], [3000, 3000]]
    problem = Problem(load_scenario(d), constraint_mode="flyable")
    x = problem.encode([np.asarray(route, dtype=float)])
    (f,) = failures(build_plan(problem, x), "geofence")
    assert f["segment"] == ["waypoint 3", "finish"] and "segment waypoint 3 -> finish" in f["message"]
    assert 2900 <= f["where_m"][0][0] <= 3100 and 1800 <= f["where_m"][0][1] <= 2200


def test_tangent_to_a_circular_keep_in_is_inside():
    d = open_water([platform("S1", "sea", [-400, 0], [400, 0])],
                   keep_in={"type": "circle", "center": [0, 0], "radius": 1000})
    _, _, ev, _ = run(d, [[[-400, 0], [0, 1000], [400, 0]]])  # waypoint on the circle: inside
    assert ev.violation[0, 0, GEO] == 0.0
    _, _, ev, _ = run(d, [[[-400, 0], [0, 1100], [400, 0]]])
    assert ev.violation[0, 0, GEO] > 0.0


@pytest.mark.parametrize("side", ["lower", "upper"])
def test_running_along_a_keep_out_polygon_edge_is_allowed(side):
    # A diamond: its edges are not on its bounding box, so only the edge test can spare them.
    y0 = 1.0 if side == "lower" else -1.0
    diamond = {"type": "polygon", "points": [[0, 0], [1000, -1000 * y0], [2000, 0], [1000, 1000 * y0]]}
    finish = [2500, -1000 * y0]
    d = open_water([platform("S1", "sea", [-500, 500 * y0], finish, waypoints=2)], keep_out=[diamond])
    along = [[-500, 500 * y0], [0, 0], [1000, -1000 * y0], finish]
    problem, x, ev, plan = run(d, [along])
    assert ev.violation[0, 0, GEO] == pytest.approx(0.0, abs=1e-9)
    assert reference.evaluate(problem.scenario, x).violation[0]["geofence"] == pytest.approx(0.0, abs=1e-9)
    inside = [[-500, 500 * y0], [1, 0], [1000, -999 * y0], finish]  # parallel, 1/sqrt(2) m in
    problem, x, ev, plan = run(d, [inside])
    assert reference.evaluate(problem.scenario, x).fence_length[0] == pytest.approx(math.hypot(999, 999), abs=2.0)
    assert ev.violation[0, 0, GEO] == pytest.approx(reference.evaluate(problem.scenario, x).violation[0]["geofence"])
    assert failures(plan, "geofence")[0]["segment"] == ["waypoint 1", "waypoint 2"]


def test_crossing_overlapping_keep_outs_counts_each():
    a = {"type": "polygon", "points": [[0, -100], [600, -100], [600, 100], [0, 100]]}
    b = {"type": "circle", "center": [500, 0], "radius": 200}
    d = open_water([platform("S1", "sea", [-500, 0], [1500, 0])], keep_out=[a, b])
    problem, x, ev, _ = run(d, [straight([-500, 0], [1500, 0], 1)])
    assert reference.evaluate(problem.scenario, x).fence_length[0] == pytest.approx(600.0 + 400.0)
    # the waypoint (500, 0) splits both: box pieces 500 + 100 m deep and 100 + 100 m deep,
    # circle pieces 200 + 200 m deep each (the waypoint is the centre)
    assert ev.violation[0, 0, GEO] == pytest.approx(600 + 200 + 400 + 400)


# -- collision (eq. 14, 15) --------------------------------------------------------


def _head_on(time_step=5.0, speed2=10.0, offset=60.0, extra=()):
    plats = [platform("S1", "sea", [0, 0], [10000, 0], speed=10, safety=50),
             platform("S2", "sea", [10000, offset], [0, offset], speed=speed2, safety=50), *extra]
    return open_water(plats, time_step=time_step)


def _straight_paths(d):
    return [straight(p["start"], p["finish"], p["waypoints"]) for p in d["platforms"]]


@pytest.mark.parametrize("time_check", ["continuous", "discrete"])
def test_two_usvs_meeting_head_on(time_check):
    d = _head_on()
    problem, x, ev, plan = run(d, _straight_paths(d), time_check)
    assert ev.raw.dmin[0, 0] == pytest.approx(60.0, abs=1e-9)
    assert ev.raw.tmin[0, 0] == pytest.approx(500.0, abs=1e-9)
    assert ev.violation[0, :, COL] == pytest.approx([40.0, 40.0])  # safe 100 - 60
    (f,) = failures(plan, "collision")
    assert f["platforms"] == ["S1", "S2"] and f["time_s"] == pytest.approx(500.0)
    assert f["required_m"] == 100.0 and f["distance_m"] == pytest.approx(60.0)
    assert "S1-S2" in f["message"] and "t=500.0 s" in f["message"]
    pair = plan.pairs[0]
    assert pair["safe_distance_m"] == 100.0 and pair["same_domain"] and pair["range_m"] is None
    ref = reference.evaluate(problem.scenario, x, time_check)
    assert ref.pairs[0].dmin == pytest.approx(60.0) and ref.pairs[0].tmin == pytest.approx(500.0)


def test_discrete_samples_can_miss_the_closest_approach():
    d = _head_on(time_step=7.0)
    _, _, ev_c, _ = run(d, _straight_paths(d), "continuous")
    _, _, ev_d, _ = run(d, _straight_paths(d), "discrete")
    assert ev_c.raw.dmin[0, 0] == pytest.approx(60.0)
    # samples at 497 s and 504 s: 60 m across, 60 m and 80 m along
    assert ev_d.raw.dmin[0, 0] == pytest.approx(math.hypot(60, 60))
    assert ev_d.raw.tmin[0, 0] == pytest.approx(497.0)
    assert ev_d.violation[0, 0, COL] == pytest.approx(100 - math.hypot(60, 60))


def test_head_on_with_a_late_departure():
    # S2 is twice as fast: it waits 500 s at its start (eq. 14), then they meet at t = 2000/3 s.
    d = _head_on(speed2=20.0)
    _, _, ev, plan = run(d, _straight_paths(d))
    assert [p["departure_s"] for p in plan.platforms] == pytest.approx([0.0, 500.0])
    assert plan.mission_time_s == pytest.approx(1000.0)
    assert ev.raw.tmin[0, 0] == pytest.approx(2000.0 / 3.0)
    assert ev.raw.dmin[0, 0] == pytest.approx(60.0)


def test_collision_violation_of_a_platform_sums_its_pairs():
    s3 = platform("S3", "sea", [10000, -70], [0, -70], speed=10, safety=50)
    d = _head_on(extra=[s3])
    _, _, ev, plan = run(d, _straight_paths(d))
    assert ev.pair_collision[0] == pytest.approx([40.0, 30.0, 0.0])  # S1-S2, S1-S3, S2-S3 (130 m)
    assert ev.violation[0, :, COL] == pytest.approx([70.0, 40.0, 30.0])
    assert [f["platforms"] for f in failures(plan, "collision")] == [["S1", "S2"], ["S1", "S3"]]


def test_no_collision_check_across_domains():
    d = _head_on(offset=0.0)
    d["platforms"][1]["domain"] = "air"
    d["domains"]["air"] = dict(d["domains"]["sea"])
    d["communication_range_m"] = {"sea-sea": None, "air-sea": None}
    _, _, ev, plan = run(d, _straight_paths(d))
    assert ev.raw.dmin[0, 0] == pytest.approx(0.0, abs=1e-9)
    assert ev.violation[0, :, COL].tolist() == [0.0, 0.0] and plan.feasible
    assert plan.pairs[0]["safe_distance_m"] is None


# -- communication link (eq. 16) ------------------------------------------------------


def _waiting(range_m=6500.0, time_step=5.0, key="air-sea", overrides=()):
    """A1 (air) flies 8 km east at 20 m/s, 400 s; S1 (sea) sails a 10 km diagonal at 50 m/s,
    200 s, so it waits at its start until t = 200 s while A1 is already 4 km away."""
    plats = [platform("A1", "air", [0, 0], [8000, 0], speed=20),
             platform("S1", "sea", [0, 6000], [8000, 0], speed=50)]
    big = {"keep_in": {"type": "polygon", "points": [[-1e5, -1e5], [1e5, -1e5], [1e5, 1e5], [-1e5, 1e5]]}}
    d = {"name": "waiting", "time_step_s": time_step, "domains": {"air": big, "sea": big},
         "communication_range_m": {key: range_m}, "communication_overrides": list(overrides), "platforms": plats}
    return d


@pytest.mark.parametrize("time_check", ["continuous", "discrete"])
def test_link_lost_while_one_platform_waits_at_its_start(time_check):
    d = _waiting()
    problem, x, ev, plan = run(d, _straight_paths(d), time_check)
    assert [p["departure_s"] for p in plan.platforms] == pytest.approx([0.0, 200.0])
    worst = math.hypot(4000, 6000)  # at t = 200 s, S1 still at its start
    assert ev.raw.dmax[0, 0] == pytest.approx(worst)
    assert ev.raw.tmax[0, 0] == pytest.approx(200.0)
    assert ev.raw.dmin[0, 0] == pytest.approx(0.0, abs=1e-9)  # same finish point, at t = 400 s
    assert ev.raw.tmin[0, 0] == pytest.approx(400.0)
    assert ev.violation[0, :, LINK] == pytest.approx([worst - 6500.0] * 2)
    (f,) = failures(plan, "communication")
    assert f["platforms"] == ["A1", "S1"] and f["time_s"] == pytest.approx(200.0)
    assert f["range_m"] == 6500.0 and "A1-S1" in f["message"] and "link range 6500 m" in f["message"]
    pair = plan.pairs[0]
    assert pair["max_time_s"] == pytest.approx(200.0) and pair["min_time_s"] == pytest.approx(400.0)
    assert not pair["same_domain"] and pair["safe_distance_m"] is None
    ref = reference.evaluate(problem.scenario, x, time_check)
    assert ref.pairs[0].dmax == pytest.approx(worst) and ref.pairs[0].tmax == pytest.approx(200.0)


def test_discrete_link_check_off_the_breakpoint():
    # dT = 30 s: no sample at 200 s, but the samples at 180 s and 210 s are out of range already.
    d = _waiting(time_step=30.0)
    _, _, ev, _ = run(d, _straight_paths(d), "discrete")
    assert ev.violation[0, 0, LINK] > 0.0
    assert ev.raw.tmax[0, 0] in (180.0, 210.0)
    assert ev.raw.dmax[0, 0] < math.hypot(4000, 6000)


def test_a_platform_moving_from_t0_would_keep_the_link():
    # Sanity of the scenario above: had S1 left at t = 0, the largest gap would be 6000 m at t = 0.
    d = _waiting()
    d["platforms"][1]["speed_mps"] = 25.0  # 400 s too: both leave at t = 0
    _, _, ev, plan = run(d, _straight_paths(d))
    assert ev.raw.dmax[0, 0] == pytest.approx(6000.0) and plan.feasible


@pytest.mark.parametrize("key", ["air-sea", "sea-air"])
def test_range_key_order_does_not_matter(key):
    d = _waiting(key=key)
    _, _, ev, _ = run(d, _straight_paths(d))
    assert ev.violation[0, 0, LINK] == pytest.approx(math.hypot(4000, 6000) - 6500)


@pytest.mark.parametrize("override, feasible", [(None, True), (8000, True), (5000, False)])
def test_override_comes_before_the_domain_range(override, feasible):
    d = _waiting(overrides=[{"between": ["S1", "A1"], "range_m": override}])
    _, _, ev, plan = run(d, _straight_paths(d))
    assert bool(ev.feasible[0]) is feasible
    assert plan.pairs[0]["range_m"] == override


@pytest.mark.parametrize("rotation", [0.0, 1.1, 2.5])
@pytest.mark.parametrize("deflection", [0.0, 1e-15, 1e-12, 1e-9, 1e-6, 1e-3])
def test_nearly_straight_corners_give_tiny_arcs_not_wild_points(deflection, rotation):
    # A corner turning by `deflection` rad (the whole path rotated, so that rounding puts
    # u.w below -1): the tangent points sit r tan(theta/2) from it, on the legs.
    from swarmplan.constraints import flown_paths

    r, leg = 200.0, 5000.0
    c, s = math.cos(rotation), math.sin(rotation)
    turn = np.array([[c, -s], [s, c]])
    corner = turn @ [leg, 0.0]
    finish = turn @ [leg + leg * math.cos(deflection), leg * math.sin(deflection)]
    d = open_water([platform("S1", "sea", [0, 0], finish.tolist(), turn=r, waypoints=1)])
    problem = Problem(load_scenario(d), constraint_mode="flyable")
    x = problem.encode([np.vstack([[0.0, 0.0], corner, finish])])
    paths, lengths, misfit = flown_paths(problem.tables, x)
    pts = paths[0]
    assert np.isfinite(pts).all() and misfit[0] == 0.0
    tangent = r * math.tan(deflection / 2)
    assert np.hypot(*(pts - corner).T).min() <= tangent + 1e-6
    along = pts @ (turn @ [1.0, 0.0])  # position along the first leg's direction
    assert (along >= -1e-6).all() and (along <= 2 * leg + 1e-6).all()  # nothing far off
    assert 2 * leg - 2 * tangent - 1e-6 <= lengths[0] <= 2 * leg + 1e-9


def test_every_turn_keeps_its_chords_within_the_tolerance_whatever_the_fleets_smallest_radius():
    # The chord budget of a turn was sized by the fleet's smallest radius: beside a 5 m boat, an
    # 80 m turn of 150 degrees got 6 chords instead of 12, 1.9 m off its arc (tolerance 0.5 m).
    from swarmplan.constraints import flown_paths

    r, tol = 80.0, 0.5
    corner, finish = [3000.0, 0.0], [3000.0 - 3000.0 * math.cos(math.radians(30)), 3000.0 * math.sin(math.radians(30))]
    wide = platform("S1", "sea", [0, 0], finish, turn=r, waypoints=1)
    tight = platform("S2", "sea", [0, 20000], [1000, 20000], turn=5.0, waypoints=0)
    out = []
    for fleet in ([wide], [wide, tight]):
        problem = Problem(load_scenario(open_water(fleet)), constraint_mode="flyable", arc_tol=tol)
        x = problem.encode([np.vstack([[0.0, 0.0], corner, finish])] + [np.array([[0.0, 20000.0], [1000.0, 20000.0]])] * (len(fleet) - 1))
        out.append(flown_paths(problem.tables, x)[0][0])
    alone, beside = out
    np.testing.assert_array_equal(beside, alone)
    chords = np.hypot(*np.diff(beside, axis=0).T)
    on_arc = chords[(chords > 0) & (chords < 2 * r)]  # the legs are kilometres long
    assert len(on_arc) >= 12
    assert (r - np.sqrt(r ** 2 - (on_arc / 2) ** 2)).max() <= tol + 1e-9  # each chord's sagitta


# -- repeated waypoints in flyable mode ----------------------------------------------------

# (path, its points without repeats): a hairpin whose turn arc (r = 200 m, tangent length
# 1361 m) cannot fit on its legs (1000 m, 1044 m), doubled and tripled; a repeat on a
# straight line; a waypoint repeating the start, one repeating the finish.
HAIRPIN = [[0.0, 0.0], [1000.0, 0.0], [0.0, 300.0]]
REPEATS = {
    "double corner": ([HAIRPIN[0], HAIRPIN[1], HAIRPIN[1], HAIRPIN[2]], HAIRPIN),
    "triple corner": ([HAIRPIN[0], HAIRPIN[1], HAIRPIN[1], HAIRPIN[1], HAIRPIN[2]], HAIRPIN),
    "straight": ([[0, 0], [500, 0], [500, 0], [1000, 0]], [[0, 0], [500, 0], [1000, 0]]),
    "on the start": ([[0, 0], [0, 0], [1000, 0], [1000, 900]], [[0, 0], [1000, 0], [1000, 900]]),
    "on the finish": ([[0, 0], [1000, 0], [1000, 900], [1000, 900]], [[0, 0], [1000, 0], [1000, 900]]),
}


def _flyable_run(path, turn=200.0):
    path = np.asarray(path, dtype=float)
    d = open_water([platform("U1", "sea", path[0], path[-1], turn=turn, waypoints=len(path) - 2)])
    sc = load_scenario(d)
    problem = Problem(sc, constraint_mode="flyable")
    x = problem.encode([path])
    return sc, problem, x, problem.evaluate(x[None], exact=True), build_plan(problem, x)


@pytest.mark.parametrize("case", REPEATS, ids=str)
def test_flyable_repeated_waypoint_is_the_same_waypoint(case):
    # A repeated waypoint used to show each of its two corners a zero-length leg, so
    # neither got an arc or a misfit: the flown path kept a sharp corner and a turn that
    # cannot be flown passed.  It is the same waypoint: everything equals the path without it.
    repeated, distinct = REPEATS[case]
    sc, problem, x, ev, plan = _flyable_run(repeated)
    _, _, _, ev1, plan1 = _flyable_run(distinct)
    for name in ("length", "geofence", "turning"):
        assert getattr(ev.raw, name)[0, 0] == pytest.approx(getattr(ev1.raw, name)[0, 0], rel=1e-12, abs=1e-9), name
    assert ev.violation[0, 0, TURN] == pytest.approx(ev1.violation[0, 0, TURN], rel=1e-12, abs=1e-9)
    assert bool(ev.feasible[0]) == bool(ev1.feasible[0]) == plan.feasible == plan1.feasible
    got, want = plan.platforms[0], plan1.platforms[0]
    np.testing.assert_allclose(got["flown_path"], want["flown_path"], rtol=0, atol=1e-9)
    for key in ("flown_length_m", "length_m", "travel_time_s", "departure_s", "turns_fit"):
        assert got[key] == pytest.approx(want[key], rel=1e-12), key
    ref = reference.evaluate(sc, x, constraint_mode="flyable", arc_tol=problem.arc_tol)
    assert ev.violation[0, 0, TURN] == pytest.approx(ref.violation[0]["turning"], rel=1e-9, abs=1e-9)
    assert ev.raw.length[0, 0] == pytest.approx(ref.length[0], rel=1e-12)
    np.testing.assert_allclose(got["flown_path"], ref.checked[0][0], rtol=0, atol=1e-6)


def test_flyable_repeated_hairpin_cannot_be_flown():
    _, problem, _, ev, plan = _flyable_run(REPEATS["double corner"][0])
    r = float(problem.tables.turn_r[0])
    u = np.array([-1.0, 0.0])
    v = np.array([-1000.0, 300.0]) / math.hypot(1000.0, 300.0)
    tangent = r / math.tan(0.5 * math.acos(u @ v))  # 1361 m along each leg
    misfit = (tangent - 1000.0) + (tangent - math.hypot(1000.0, 300.0))
    assert ev.violation[0, 0, TURN] == pytest.approx(misfit, rel=1e-9)
    assert not ev.feasible[0] and not plan.feasible
    assert not plan.platforms[0]["turns_fit"] and failures(plan, "turning")
    # the flown path turns (shrunk to fit): it never reaches the sharp corner
    corner = np.array(HAIRPIN[1])
    assert np.hypot(*(np.asarray(plan.platforms[0]["flown_path"]) - corner).T).min() > 1.0
    assert plan.platforms[0]["flown_length_m"] < plan.platforms[0]["polyline_length_m"] - 1.0


def test_flyable_repeat_within_rounding_is_a_repeat():
    # 1e-13 of the coordinates' size apart: a repeat, as for the fence kernels; 1e-9: a
    # (tiny) leg whose two corners each need their arc.
    base = REPEATS["double corner"][0]
    _, _, _, ev0, _ = _flyable_run(base)
    near = [list(p) for p in base]
    near[2] = [1000.0 + 1e-10, 1e-10]
    _, _, _, ev1, _ = _flyable_run(near)
    assert ev1.violation[0, 0, TURN] == pytest.approx(ev0.violation[0, 0, TURN], rel=1e-9)
    near[2] = [1000.0, 1e-3]
    _, _, _, ev2, _ = _flyable_run(near)
    assert ev2.violation[0, 0, TURN] != pytest.approx(ev0.violation[0, 0, TURN], rel=1e-3)


def test_a_structural_failure_keeps_the_pairs_worse_one_from_the_check():
    # 95 m apart at their starts (100 m needed, no route fixes it), and on the straight
    # routes they meet head on half-way: the 0 m meeting was hidden behind the 95 m one.
    import swarmplan

    d = open_water([platform("S1", "sea", [0, 0], [1000, 95], waypoints=0),
                    platform("S2", "sea", [0, 95], [1000, 0], waypoints=0)])
    plan = swarmplan.plan(load_scenario(d), seed=1)
    pair = [f for f in plan.failures if f["constraint"] == "collision"]
    assert [(f.get("structural", False), f.get("at")) for f in pair] == [(True, "start"), (True, "finish"),
                                                                          (False, None)]
    assert pair[0]["distance_m"] == pytest.approx(95.0) and pair[2]["distance_m"] < 1.0
    # a pair failing only at its ends is said once per end, whichever end is the closer
    for start, finish in ((50, 90), (90, 50)):
        d = open_water([platform("S1", "sea", [0, 0], [1000, 0], waypoints=0),
                        platform("S2", "sea", [0, start], [1000, finish], waypoints=0)])
        plan = swarmplan.plan(load_scenario(d), seed=1)
        pair = [f for f in plan.failures if f["constraint"] == "collision"]
        assert [f.get("at") for f in pair] == ["start", "finish"]
