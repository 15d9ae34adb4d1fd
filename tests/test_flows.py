"""Flows: a steady current (surface domains) or wind (air domains) in the plan.

Every leg is flown at its ground speed ``g = u.w + sqrt(v^2 - (u x w)^2)``; travel
times, departures (eq. 14), the pair checks and the execution envelope use it.  The
brute force here re-times the vehicles itself (heading solved per leg, positions
interpolated between passing times) and is independent of the kernels.
"""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import swarmplan
from builders import open_water, platform
from swarmplan.mission import Checker
from swarmplan.problem import Problem
from swarmplan.timeline import ground_speed


def flow(speed, toward):
    return {"speed_mps": speed, "toward_deg": toward}


def scenario(paths, speeds, current=None, safety=10.0, link=None):
    plats = [platform(f"S{k + 1}", "sea", p[0], p[-1], speed=v, turn=1.0, safety=safety, waypoints=len(p) - 2)
             for k, (p, v) in enumerate(zip(paths, speeds))]
    raw = open_water(plats, ranges={"sea-sea": link} if link else None)
    if current is not None:
        raw["domains"]["sea"]["flow"] = current
    return swarmplan.load_scenario(raw)


def problem(paths, speeds, current=None, tolerance=(0.0, 0.0), **kw):
    sc = scenario(paths, speeds, current, **kw)
    pr = Problem(sc, tolerance=tolerance)
    return pr, pr.encode([np.asarray(p, dtype=float) for p in paths])


# -- the ground speed --------------------------------------------------------------------


@pytest.mark.parametrize("w", [0.0, 0.5, 2.0])
def test_ground_speed_closed_forms_head_tail_cross(w):
    v = 5.0
    assert ground_speed(v, 1.0, 0.0, w, 0.0) == pytest.approx(v + w)  # tail
    assert ground_speed(v, 1.0, 0.0, -w, 0.0) == pytest.approx(v - w)  # head
    assert ground_speed(v, 1.0, 0.0, 0.0, w) == pytest.approx(math.sqrt(v * v - w * w))  # cross
    # 45 degrees off the leg: u.w + sqrt(v^2 - (u x w)^2) with both parts w / sqrt(2)
    c = w / math.sqrt(2)
    assert ground_speed(v, 1.0, 0.0, c, c) == pytest.approx(c + math.sqrt(v * v - c * c))


def test_no_headway_and_too_much_cross_flow_are_unflyable():
    assert ground_speed(2.0, 1.0, 0.0, -2.0, 0.0) <= 0.0  # a headwind as fast as the vehicle
    assert ground_speed(2.0, 1.0, 0.0, -3.0, 0.0) <= 0.0
    assert ground_speed(2.0, 0.0, 1.0, 2.5, 0.0) <= 0.0  # cross-flow beyond its speed


def test_travel_times_and_departures_use_ground_speed():
    # S1 east into... a current setting east: 1000 m at 5 + 1 m/s; S2 north: sqrt(25 - 1).
    paths = [[(0.0, 0.0), (1000.0, 0.0)], [(5000.0, 0.0), (5000.0, 1000.0)]]
    pr, x = problem(paths, [5.0, 5.0], flow(1.0, 90))
    ev = pr.evaluate(x[None, :], exact=True)
    assert ev.travel_time[0] == pytest.approx([1000 / 6, 1000 / math.sqrt(24)])
    still = Problem(scenario(paths, [5.0, 5.0])).evaluate(x[None, :], exact=True)
    assert still.travel_time[0] == pytest.approx([200.0, 200.0])
    mission = Checker.of(pr).mission(x)
    assert [v.departure_s for v in mission.vehicles] == pytest.approx([1000 / math.sqrt(24) - 1000 / 6, 0.0])
    # passing times are the ground-speed ones (waypoints.csv, report)
    legs = [[(0.0, 0.0), (600.0, 0.0), (600.0, 800.0)]]
    pr2, x2 = problem(legs, [5.0], flow(1.0, 90))
    v = Checker.of(pr2).mission(x2).vehicles[0]
    assert v.passing_times() == pytest.approx([0.0, 100.0, 100.0 + 800 / math.sqrt(24)])


def test_the_pair_check_follows_the_flow():
    # Head-on on one line, 2000 m apart, both at 5 m/s: in still water they meet in the
    # middle; with a 1 m/s current east, S1 (going east) covers 6/10 of the gap.
    paths = [[(-1000.0, 0.0), (1000.0, 0.0)], [(1000.0, 1.0), (-1000.0, 1.0)]]
    pr, x = problem(paths, [5.0, 5.0], flow(1.0, 90))
    raw = pr.evaluate(x[None, :], exact=True).raw
    # S1 takes 2000/6 s, S2 2000/4 s: S1 leaves later by 2000/4 - 2000/6 s
    dep1 = 2000 / 4 - 2000 / 6
    # they meet where -1000 + 6 (t - dep1) = 1000 - 4 t
    t = (2000 + 6 * dep1) / 10
    assert raw.dmin[0, 0] == pytest.approx(1.0, abs=1e-9)
    assert raw.tmin[0, 0] == pytest.approx(t, rel=1e-9)


def test_an_unflyable_leg_is_a_violation_named_per_vehicle():
    paths = [[(0.0, 0.0), (1000.0, 0.0)], [(0.0, 500.0), (0.0, 1500.0)]]
    pr, x = problem(paths, [3.0, 1.0], flow(2.0, 270))  # S2 crosses a 2 m/s current at 1 m/s
    ev = pr.evaluate(x[None, :], exact=True)
    assert not ev.feasible[0]
    assert ev.violation[0, 1, 1] == pytest.approx(1000.0)  # its leg's metres, under turning
    assert ev.violation[0, 0, 1] == 0.0
    mission = Checker.of(pr).mission(x)
    msgs = [f["message"] for f in mission.failures if f["platforms"] == ["S2"]]
    assert any("cannot be flown" in m and "current" in m for m in msgs), msgs
    # and within the envelope: a leg flyable at its speed but not 5 % slower
    pr3, x3 = problem([[(0.0, 0.0), (1000.0, 0.0)]], [2.05], flow(2.0, 270), tolerance=(0.0, 5.0))
    assert Problem(pr3.scenario).evaluate(x3[None, :], exact=True).feasible[0]
    assert not pr3.evaluate(x3[None, :], exact=True).feasible[0]


def test_a_vehicle_that_cannot_hold_against_the_current_while_it_waits_fails():
    # S1 at 1.5 m/s rides a 2 m/s current east; it could fly its leg but not wait at its
    # start (under the envelope it may leave 10 s late) or at its finish (it may arrive
    # early): it drifts.  S2 at 3 m/s holds.  Both plans were feasible.
    paths = [[(0.0, 0.0), (1000.0, 0.0)], [(0.0, 500.0), (2500.0, 500.0)]]
    pr, x = problem(paths, [1.5, 3.0], flow(2.0, 90), tolerance=(10.0, 5.0))
    ev = pr.evaluate(x[None, :], exact=True)
    assert not ev.feasible[0] and ev.violation[0, 1, 1] == 0.0
    # at its start up to 10 s at 2 - 1.5 * 0.95 m/s; at its finish from its earliest arrival
    # (1000 m at 1.425 + 2 ... 1.575 + 2 m/s) to the last moment S2 may still be under way
    mission = Checker.of(pr).mission(x)
    s1 = mission.vehicles[0]
    lack = 2.0 - 1.5 * 0.95
    t_last = mission.vehicles[1].departure_s + 10.0 + 2500.0 / (3.0 * 0.95 + 2.0)  # S2 may arrive last
    earliest = s1.departure_s + 1000.0 / (1.5 * 1.05 + 2.0)
    assert s1.drift_m == pytest.approx((lack * (s1.departure_s + 10.0), lack * (t_last - earliest)), rel=1e-9)
    assert ev.violation[0, 0, 1] == pytest.approx(sum(s1.drift_m), rel=1e-9) and s1.unflyable_m == 0.0
    msgs = [f["message"] for f in mission.failures if f["platforms"] == ["S1"]]
    assert len(msgs) == 2 and all("cannot hold its" in m and "current" in m for m in msgs), msgs
    assert mission.vehicles[1].drift_m == (0.0, 0.0)
    # As scheduled (no envelope) S2 is the slower: S1 waits at its start, never at its finish.
    pr0, x0 = problem(paths, [1.5, 3.0], flow(2.0, 90))
    s1 = Checker.of(pr0).mission(x0).vehicles[0]
    assert s1.drift_m[1] == 0.0 and s1.drift_m[0] == pytest.approx(0.5 * s1.departure_s) and s1.departure_s > 0
    # the slower of the two at the front departs at once and arrives last: nothing to hold
    pr1, x1 = problem([paths[0], [(0.0, 500.0), (500.0, 500.0)]], [1.5, 3.0], flow(2.0, 90))
    assert Checker.of(pr1).mission(x1).vehicles[0].drift_m == (0.0, 0.0)
    assert pr1.evaluate(x1[None, :], exact=True).feasible[0]


def test_robustness_fails_a_vehicle_that_cannot_hold_its_start_as_the_check_does():
    # The rollouts' static turning verdict left out the drift: robustness called the plan
    # sound in every rollout that the check rejects.
    paths = [[(0.0, 0.0), (1000.0, 0.0)], [(0.0, 500.0), (2500.0, 500.0)]]
    sc = scenario(paths, [1.5, 3.0], flow(2.0, 90))
    plan = swarmplan.plan(sc, seed=1, tolerance=(0.0, 0.0), max_evaluations=200)
    assert not plan.feasible and any(f.get("station") for f in plan.failures)
    result = swarmplan.robustness(plan, sc, rollouts=8, in_process=True)
    assert result.summary["probability"]["turning"] == 0.0 and result.summary["probability"]["all"] == 0.0


def test_robustness_judges_station_keeping_in_each_rollouts_flow_not_the_plans():
    # Planned in a 2 m/s current S1 (1.5 m/s) cannot hold its start; flown in still water
    # every rollout holds it.  The plan's own drift was still counted in every rollout.
    paths = [[(0.0, 0.0), (1000.0, 0.0)], [(0.0, 500.0), (2500.0, 500.0)]]
    sc = scenario(paths, [1.5, 3.0], flow(2.0, 90))
    plan = swarmplan.plan(sc, seed=1, tolerance=(0.0, 0.0), max_evaluations=200)
    assert not plan.feasible and all(f.get("station") for f in plan.failures if f["constraint"] == "turning")
    still = swarmplan.robustness(plan, sc, rollouts=20, speed_sd=0.0, delay_max=0.0, current="0,90",
                                 in_process=True)
    p = still.summary["probability"]
    assert p["flyable"] == 1.0 and p["turning"] == 1.0 and p["all"] == 1.0
    # the certified tolerances stay the plan's own: S1 fails whatever its timing
    s1 = [e for e in still.summary["tolerances"]["vehicles"] if e["id"] == "S1"][0]
    assert s1["holds_as_planned"] is False and s1["limited_by"]["delay"] == "turning"


def test_robustness_holds_station_in_each_rollouts_own_current_and_speed():
    # Planned in still water; flown in a current toward the east (downstream on every leg,
    # so every leg can be flown): S1 (1.5 m/s) waits at its start for S2's longer trip and
    # cannot hold there against 2 m/s, nor, in some rollouts, against 1.5 m/s at a speed
    # error that slows it.  The rollouts measured only the legs.
    paths = [[(0.0, 0.0), (1000.0, 0.0)], [(0.0, 500.0), (2500.0, 500.0)]]
    sc = scenario(paths, [1.5, 3.0])
    plan = swarmplan.plan(sc, seed=1, tolerance=(0.0, 0.0), max_evaluations=200)
    assert plan.feasible
    strong = swarmplan.robustness(plan, sc, rollouts=40, speed_sd=0.0, delay_max=0.0, current="2,90",
                                  in_process=True).summary["probability"]
    assert strong["flyable"] == 1.0 and strong["turning"] == 0.0 and strong["all"] == 0.0
    edge = swarmplan.robustness(plan, sc, rollouts=400, speed_sd=0.03, delay_max=0.0, current="1.5,90",
                                in_process=True).summary["probability"]
    assert 0.3 < edge["all"] < 0.7 and edge["all"] == edge["turning"]  # S1 slowed (e < 0) drifts
    weak = swarmplan.robustness(plan, sc, rollouts=40, current="1,90", in_process=True).summary["probability"]
    assert weak["all"] == 1.0 and weak["turning"] == 1.0


def test_holding_station_meets_the_strongest_flow_of_the_wait_between_the_fields_time_nodes():
    # A field of one cell: 0, 3 and 0 m/s east at t = 0, 1800 and 3600 s.  Its strength is
    # linear between the nodes, so the strongest moment of a wait is a node or one of its ends.
    from swarmplan.timeline import hold_drift

    data = np.array([[0.0, 0.0], [3.0, 0.0], [0.0, 0.0]])
    shape = np.array([0, 3, 1, 1], dtype=np.int64)
    meta = np.array([0.0, 0.0, 100.0, 100.0, 0.0, 1800.0, 1e12])
    v = 1.9
    assert hold_drift(0.0, 0.0, 0.0, 3000.0, v, 0.0, 0.0, data, shape, meta) == pytest.approx((3.0 - v) * 3000.0)
    # ends alone (1.0 m/s at 3000 s) would have missed it; a wait before the peak is held
    assert hold_drift(0.0, 0.0, 0.0, 1000.0, v, 0.0, 0.0, data, shape, meta) == 0.0
    assert hold_drift(0.0, 0.0, 0.0, 1500.0, v, 0.0, 0.0, data, shape, meta) == pytest.approx((2.5 - v) * 1500.0)
    assert hold_drift(0.0, 0.0, 500.0, 500.0, v, 0.0, 0.0, data, shape, meta) == 0.0  # no wait
    # a steady flow (no field): its own strength
    none = np.full(4, -1, dtype=np.int64)
    assert hold_drift(0.0, 0.0, 0.0, 10.0, v, 2.0, 0.0, data, none, meta) == pytest.approx(1.0)


def test_a_steady_flow_a_vehicle_cannot_hold_against_under_an_envelope_is_structural(tmp_path):
    # Within an envelope every vehicle waits at its start and at its finish: no route can
    # save a 1.5 m/s boat in a 2 m/s current, so the search is skipped and the plan says why.
    from swarmplan.planner import structural_failures

    paths = [[(0.0, 0.0), (1000.0, 0.0)], [(0.0, 500.0), (2500.0, 500.0)]]
    sc = scenario(paths, [1.5, 3.0], flow(2.0, 90))
    assert structural_failures(sc) == []  # as scheduled the slowest may leave at once
    found = structural_failures(sc, tolerance=(10.0, 5.0))
    assert [(f["constraint"], f["platforms"], f["station"]) for f in found] == [("turning", ["S1"], True)]
    assert "cannot hold station" in found[0]["message"] and "1.425 m/s" in found[0]["message"]
    plan = swarmplan.plan(sc, seed=1, tolerance=(10.0, 5.0))
    assert not plan.feasible and plan.solver["evaluations"] == 0
    assert plan.failures[0]["message"] == found[0]["message"]
    # the check's own station failures (start, finish) are said once, by the structural one
    assert sum(f.get("station", False) for f in plan.failures) == 1


def test_the_decomposition_counts_an_unflyable_leg_as_a_conflict():
    """A leg the current makes unflyable is the vehicle's own failure to the
    decomposition, as to the evaluation: its pass and repairs see it, and it never ends
    saying no conflict is left while the plan fails (until 2026-12-25 its conflicts
    counted only fences and turns)."""
    from swarmplan.decompose import conflicts, solve_decomposed
    from swarmplan.solvers import LSHADE

    paths = [[(0.0, 0.0), (1000.0, 0.0)], [(0.0, 500.0), (0.0, 1500.0)]]
    pr, x = problem(paths, [3.0, 1.0], flow(2.0, 270))  # S2 cannot cross the current
    c = conflicts(pr, x)
    assert c.count == 1 and c.vehicles().tolist() == [1] and c.own[1] == pytest.approx(1000.0)
    out = solve_decomposed(pr, x, np.random.default_rng(1), solver=LSHADE(), max_evaluations=2000)
    assert out.conflicts_left >= 1 and out.message != "no conflict left"
    assert not pr.evaluate(out.x[None, :]).feasible[0]


def test_a_bad_flow_names_its_field():
    paths = [[(0.0, 0.0), (1000.0, 0.0)]]
    for bad, word in [(flow(-1, 90), "speed_mps"), (flow(1, math.nan), "toward_deg"), ({"speed_mps": 1}, "toward_deg")]:
        with pytest.raises(swarmplan.ScenarioError, match=r"^domains\.sea\.flow\." + word):
            scenario(paths, [5.0], bad)


# -- the envelope stays sound in a flow --------------------------------------------------


def passing(path, v, w):
    """Passing times of a vehicle holding its track at ``v`` through a flow ``w``: the
    heading solved per leg (independently of the kernels' formula)."""
    t = [0.0]
    for a, b in zip(path[:-1], path[1:]):
        d = np.subtract(b, a)
        L = float(np.hypot(*d))
        if L == 0.0:
            t.append(t[-1])
            continue
        u = d / L
        n = np.array([-u[1], u[0]])
        # heading h (unit): v h . n + w . n = 0; ground speed = v h . u + w . u
        s = -float(np.dot(w, n)) / v
        g = v * math.sqrt(1.0 - s * s) + float(np.dot(w, u))
        assert abs(s) < 1 and g > 0
        t.append(t[-1] + L / g)
    return np.array(t)


def timed_min(paths, times):
    """Closest approach of two vehicles passing their points at these (absolute) times,
    exact: relative motion is linear between merged breakpoints."""
    bps = sorted(set(np.concatenate([times[0], times[1], [0.0]])))

    def pos(k, t):
        return np.array([np.interp(t, times[k], np.asarray(paths[k])[:, c]) for c in (0, 1)])
    best = math.inf
    for t0, t1 in zip(bps[:-1], bps[1:]):
        r0, r1 = pos(1, t0) - pos(0, t0), pos(1, t1) - pos(0, t1)
        e = r1 - r0
        ee = float(np.dot(e, e))
        u = min(1.0, max(0.0, -float(np.dot(r0, e)) / ee)) if ee > 0.0 else 0.0
        best = min(best, float(np.hypot(*(r0 + u * e))))
    return min(best, float(np.hypot(*(pos(1, bps[-1]) - pos(0, bps[-1])))))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(paths=st.lists(st.lists(st.tuples(st.floats(-2000, 2000), st.floats(-2000, 2000)), min_size=2, max_size=4),
                      min_size=2, max_size=2),
       speeds=st.lists(st.floats(3.0, 8.0), min_size=2, max_size=2),
       w=st.floats(0.5, 2.0), toward=st.floats(0, 360), delay=st.sampled_from([0.0, 10.0]),
       pct=st.sampled_from([3.0, 10.0]))
def test_envelope_in_a_flow_is_sound_against_brute_force(paths, speeds, w, toward, delay, pct):
    pr, x = problem(paths, speeds, flow(w, toward), tolerance=(delay, pct))
    ev = pr.evaluate(x[None, :], exact=True)
    if ev.violation[0, :, 1].any():  # an unflyable leg: nothing to time
        return
    dmin = ev.raw.dmin[0, 0]
    dep = ev.travel_time[0].max() - ev.travel_time[0]
    wv = swarmplan.scenario.flow_vector(w, toward)
    lo = math.inf
    s = pct / 100
    for d1, f1, d2, f2 in itertools.product(np.linspace(0, delay, 3), np.linspace(1 - s, 1 + s, 5), repeat=2):
        times = [dep[0] + d1 + passing(paths[0], speeds[0] * f1, wv), dep[1] + d2 + passing(paths[1], speeds[1] * f2, wv)]
        lo = min(lo, timed_min(paths, times))
    # Sound: no timing inside the envelope comes closer than the kernel says.
    assert dmin <= lo + 1e-7 * (1.0 + lo)


def test_envelope_widens_more_for_a_headwind_leg():
    # One vehicle into a 4 m/s current at 5 m/s: +-3 % through the water is -15 %/+12 %
    # over ground, so the envelope's latest arrival is far later than in still water.
    from swarmplan.constraints import checked_paths, checked_times

    pr, x = problem([[(0.0, 0.0), (1000.0, 0.0)]], [5.0], flow(4.0, 270), tolerance=(0.0, 3.0))
    pts, cum, off = checked_paths(pr.tables, x)
    _, _, fast, slow = checked_times(pr.tables, pts, cum, off)
    assert fast[0] == pytest.approx((5.15 - 4) / 1.0)
    assert slow[0] == pytest.approx((4.85 - 4) / 1.0)


# -- the same model in the rollouts, the plan file and check -----------------------------


def test_the_nominal_rollout_reproduces_the_plan_exactly():
    from swarmplan.robustness.rollouts import mission, simulate

    paths = [[(-1000.0, 0.0), (0.0, 300.0), (1000.0, 0.0)], [(1000.0, 40.0), (0.0, -200.0), (-1000.0, 40.0)]]
    pr, x = problem(paths, [5.0, 4.0], flow(0.8, 60), tolerance=(0.0, 0.0), safety=5.0, link=10_000.0)
    from swarmplan.plan import plan_of

    checked = Checker.of(pr).mission(x)
    m = mission(plan_of(checked), pr.scenario)
    assert np.array_equal(m.departure, [v.departure_s for v in checked.vehicles])
    assert np.array_equal(m.planned_times, np.concatenate([v.leg_times_s for v in checked.vehicles]))
    out = simulate(m, np.ones((1, m.n)), np.zeros((1, m.n)), m.flow)
    raw = Problem(pr.scenario).evaluate(x[None, :], exact=True).raw
    assert np.array_equal(out.collision[0], raw.dmin[0] - m.safe)
    assert np.array_equal(out.link[0], m.reach - raw.dmax[0])
    assert np.array_equal(out.tmin[0], raw.tmin[0])


def test_robustness_measures_each_vehicle_against_the_others_as_planned_in_their_flow():
    # Two boats crossing twice in a current, on a schedule made for the current: at no
    # error the summary's margins are the check's, no vehicle fails alone, and each one's
    # delay tolerance is where, flown in the current with the other as planned, a delay
    # first breaks the separation (the search flew still water, off the plan's schedule).
    from swarmplan.plan import plan_of
    from swarmplan.robustness import robustness, tolerances_of
    from swarmplan.robustness.rollouts import mission, simulate

    paths = [[(-1000.0, 0.0), (0.0, 300.0), (1000.0, 0.0)], [(1000.0, 40.0), (0.0, -200.0), (-1000.0, 40.0)]]
    pr, x = problem(paths, [5.0, 4.0], flow(0.8, 60), tolerance=(0.0, 0.0), safety=20.0, link=10_000.0)
    checked = Checker.of(pr).mission(x)
    assert checked.feasible
    plan = plan_of(checked)
    s = robustness(plan, pr.scenario, rollouts=20, speed_sd=0.0, delay_max=0.0, in_process=True).summary
    raw = pr.evaluate(x[None, :], exact=True).raw
    nominal = {p["constraint"]: p["nominal_margin_m"] for p in s["pairs"]}
    assert nominal["collision"] == pytest.approx(float(raw.dmin[0, 0] - 40.0), abs=1e-9)
    assert s["probability"]["all"] == 1.0 and all(v["failure_rate_alone"] == 0.0 for v in s["vehicles"])
    m = mission(plan, pr.scenario)
    for p, t in enumerate(tolerances_of(m)):
        assert t["speed_searched"] is False and t["speed_error_plus"] is None
        lo, hi = t["delay_s_bracket"]
        assert 0.0 < lo <= hi < lo + 1e-3 and t["limited_by"]["delay"] == "collision S1-S2"
        for d, holds in ((lo, True), (hi, False)):
            late = np.zeros((1, m.n))
            late[0, p] = d
            assert (simulate(m, np.ones((1, m.n)), late, m.flow).collision[0, 0] >= 0.0) == holds


def test_the_plan_file_records_the_flows_and_check_uses_them(tmp_path, cli):
    paths = [[(0.0, 0.0), (1000.0, 0.0)], [(0.0, 500.0), (1000.0, 500.0)]]
    raw = json.loads(json.dumps(scenario(paths, [5.0, 5.0], flow(1.0, 90)).to_dict()))
    path = tmp_path / "sc.json"
    path.write_text(json.dumps(raw))
    out = tmp_path / "plan.json"
    r = cli("plan", path, "-q", "-o", out, "--max-evaluations", "400", "--tolerance", "0,0")
    assert r.returncode in (0, 1), r.stderr
    plan = json.loads(out.read_text())
    assert plan["flows"] == {"sea": {"speed_mps": 1.0, "toward_deg": 90.0}}
    assert [p["travel_time_s"] for p in plan["platforms"]] == pytest.approx(
        [p["length_m"] / 6.0 for p in plan["platforms"]])
    ok = cli("check", path, out)
    assert ok.returncode == r.returncode, ok.stdout + ok.stderr
    # in still water the same plan's times differ: check says the plan disagrees
    raw["domains"]["sea"].pop("flow")
    still = tmp_path / "still.json"
    still.write_text(json.dumps(raw))
    other = cli("check", still, out)
    assert "travel" in (other.stdout + other.stderr) or other.returncode != 0


# -- gridded fields (CF-NetCDF, GRIB) ------------------------------------------------------

xr = pytest.importorskip("xarray")


def write_field(path, xs, ys, u, v, times=None, names=("uo", "vo"), std=True):
    """A CF-NetCDF flow on local x/y metres: u, v of shape (nt, ny, nx) (or (ny, nx))."""
    dims = ("time", "y", "x") if times is not None else ("y", "x")
    attrs = [{"standard_name": s, "units": "m s-1"} if std else {} for s in
             ("eastward_sea_water_velocity", "northward_sea_water_velocity")]
    coords = {"x": ("x", np.asarray(xs, dtype=float)), "y": ("y", np.asarray(ys, dtype=float))}
    if times is not None:
        coords["time"] = ("time", np.asarray(times, dtype="datetime64[ns]"))
    ds = xr.Dataset({names[0]: (dims, np.asarray(u, dtype=float), attrs[0]),
                     names[1]: (dims, np.asarray(v, dtype=float), attrs[1])}, coords=coords)
    ds.to_netcdf(path, engine="scipy")
    return path


def file_scenario(tmp_path, paths, speeds, flow_spec):
    plats = [platform(f"S{k + 1}", "sea", p[0], p[-1], speed=v, turn=1.0, safety=10.0, waypoints=len(p) - 2)
             for k, (p, v) in enumerate(zip(paths, speeds))]
    raw = open_water(plats)
    raw["domains"]["sea"]["flow"] = flow_spec
    path = tmp_path / "sc.json"
    path.write_text(json.dumps(raw))
    return path


BIG = (-5e4, 5e4)  # the builders' keep-in: a square of +-50 km


def test_a_gridded_field_equal_to_a_steady_one_gives_the_same_plan(tmp_path):
    w = swarmplan.scenario.flow_vector(0.7, 60)
    nc = write_field(tmp_path / "c.nc", BIG, BIG, np.full((2, 2), w[0]), np.full((2, 2), w[1]))
    paths = [[(-800.0, 0.0), (0.0, 100.0), (800.0, 0.0)], [(-800.0, 60.0), (0.0, -100.0), (800.0, 60.0)]]
    gridded = swarmplan.load_scenario(file_scenario(tmp_path, paths, [5.0, 4.0], {"file": "c.nc"}))
    steady = scenario(paths, [5.0, 4.0], flow(0.7, 60))
    a = swarmplan.plan(gridded, seed=3, max_evaluations=400)
    b = swarmplan.plan(steady, seed=3, max_evaluations=400)
    assert a.att_s == b.att_s and a.paths[0].tolist() == b.paths[0].tolist()
    assert [p["travel_time_s"] for p in a.platforms] == [p["travel_time_s"] for p in b.platforms]


def test_a_flow_file_scenario_hashes_and_reloads_the_same_however_its_path_was_typed(tmp_path, monkeypatch):
    # The hash held the flow file's path as typed: a plan made with `plan s.json` was refused
    # by a later check ("has changed since this plan was made"), which reloads the scenario
    # from its absolute path.  And a resolved scenario (its grid read) could not be loaded
    # again: its `file` key was taken for a file to read (studies load them so).
    w = swarmplan.scenario.flow_vector(0.7, 60)
    write_field(tmp_path / "c.nc", BIG, BIG, np.array([[w[0], 0.0], [0.0, w[0]]]), np.full((2, 2), w[1]))
    paths = [[(-800.0, 0.0), (0.0, 100.0), (800.0, 0.0)]]
    path = file_scenario(tmp_path, paths, [5.0], {"file": "c.nc"})
    absolute = swarmplan.load_scenario(path)
    monkeypatch.chdir(tmp_path)
    relative = swarmplan.load_scenario("sc.json")
    assert relative.content_hash() == absolute.content_hash()
    again = swarmplan.load_scenario(absolute.to_dict())
    assert again.content_hash() == absolute.content_hash()
    assert again.domains["sea"].flow.grid == absolute.domains["sea"].flow.grid


def test_a_current_changing_along_a_leg_matches_the_integral(tmp_path):
    # u = a + b x from x = 0 to 4000 m, a boat east at 5 m/s: T = ln((v + a + b L) / (v + a)) / b
    a0, slope, v, L = -0.5, 2e-4, 5.0, 4000.0
    xs = np.linspace(-5e4, 5e4, 1001)
    u = np.tile(np.clip(a0 + slope * xs, -2.0, 2.0), (2, 1))
    write_field(tmp_path / "c.nc", xs, BIG, u, np.zeros_like(u))
    sc = swarmplan.load_scenario(file_scenario(tmp_path, [[(0.0, 0.0), (L, 0.0)]], [v], {"file": "c.nc"}))
    pr = Problem(sc)
    x = pr.encode([np.array([(0.0, 0.0), (L, 0.0)])])
    got = pr.evaluate(x[None, :], exact=True).travel_time[0, 0]
    expected = math.log((v + a0 + slope * L) / (v + a0)) / slope
    assert got == pytest.approx(expected, rel=2e-3)
    assert got != pytest.approx(L / (v + a0 + slope * L / 2), rel=1e-6)  # not one mean flow


def test_time_interpolation_from_valid_from(tmp_path):
    # A uniform current rising from 0 at 09:00 to 1 m/s at 10:00; the mission starts at
    # 09:30 (u = 0.5 + t / 3600): a boat east at 4 m/s covers L = 4.5 t + t^2 / 7200.
    times = ["2025-03-01T09:00", "2025-03-01T10:00"]
    u = np.stack([np.zeros((2, 2)), np.ones((2, 2))])
    write_field(tmp_path / "c.nc", BIG, BIG, u, np.zeros_like(u), times=times)
    L, v = 6000.0, 4.0
    spec = {"file": "c.nc", "valid_from": "2025-03-01T09:30:00Z", "hold_edges": True}
    sc = swarmplan.load_scenario(file_scenario(tmp_path, [[(0.0, 0.0), (L, 0.0)]], [v], spec))
    pr = Problem(sc)
    x = pr.encode([np.array([(0.0, 0.0), (L, 0.0)])])
    got = pr.evaluate(x[None, :], exact=True).travel_time[0, 0]
    c = 1 / 7200
    expected = (-(v + 0.5) + math.sqrt((v + 0.5) ** 2 + 4 * c * L)) / (2 * c)
    assert got == pytest.approx(expected, rel=2e-3)
    spec["valid_from"] = "2025-03-01T09:00:00Z"  # an earlier start meets a weaker current
    slower = swarmplan.load_scenario(file_scenario(tmp_path, [[(0.0, 0.0), (L, 0.0)]], [v], spec))
    assert Problem(slower).evaluate(x[None, :], exact=True).travel_time[0, 0] > got + 50
    # An unquoted YAML time is read as a datetime: the same start (it was refused as not text).
    import yaml

    raw = json.loads(file_scenario(tmp_path, [[(0.0, 0.0), (L, 0.0)]], [v], spec).read_text())
    text = yaml.safe_dump(raw).replace("valid_from: '2025-03-01T09:00:00Z'", "valid_from: 2025-03-01T09:00:00Z")
    assert "valid_from: 2025-03-01T09:00:00Z" in text
    (tmp_path / "sc.yaml").write_text(text)
    from_yaml = swarmplan.load_scenario(tmp_path / "sc.yaml")
    assert from_yaml.domains["sea"].flow.grid == slower.domains["sea"].flow.grid
    assert from_yaml.domains["sea"].flow.valid_from == "2025-03-01T09:00:00Z"


def test_a_file_that_misses_the_area_or_the_times_is_refused(tmp_path, cli):
    write_field(tmp_path / "small.nc", [-100.0, 100.0], [-100.0, 100.0], np.zeros((2, 2)), np.zeros((2, 2)))
    sc = file_scenario(tmp_path, [[(0.0, 0.0), (1000.0, 0.0)]], [5.0], {"file": "small.nc"})
    out = tmp_path / "plan.json"
    r = cli("plan", sc, "-q", "-o", out)
    assert r.returncode == 2 and not out.exists() and r.stderr.count("\n") == 1, r.stderr
    assert "domains.sea.flow" in r.stderr and "does not cover" in r.stderr and "Traceback" not in r.stderr
    held = file_scenario(tmp_path, [[(0.0, 0.0), (1000.0, 0.0)]], [5.0], {"file": "small.nc", "hold_edges": True})
    assert swarmplan.load_scenario(held).domains["sea"].flow is not None
    times = ["2025-03-01T09:00", "2025-03-01T09:10"]
    write_field(tmp_path / "short.nc", BIG, BIG, np.zeros((2, 2, 2)), np.zeros((2, 2, 2)), times=times)
    spec = {"file": "short.nc", "valid_from": "2025-03-01T09:00:00Z"}
    with pytest.raises(swarmplan.ScenarioError, match=r"^domains\.sea\.flow: short\.nc covers .*hold_edges"):
        swarmplan.load_scenario(file_scenario(tmp_path, [[(0.0, 0.0), (1000.0, 0.0)]], [5.0], spec))
    with pytest.raises(swarmplan.ScenarioError, match=r"^domains\.sea\.flow\.valid_from"):
        swarmplan.load_scenario(file_scenario(tmp_path, [[(0.0, 0.0), (1000.0, 0.0)]], [5.0], {"file": "short.nc"}))


def test_components_are_found_by_standard_name_or_short_name(tmp_path):
    write_field(tmp_path / "a.nc", BIG, BIG, np.ones((2, 2)), np.zeros((2, 2)), names=("east", "north"))
    sc = swarmplan.load_scenario(file_scenario(tmp_path, [[(0.0, 0.0), (1000.0, 0.0)]], [5.0], {"file": "a.nc"}))
    assert sc.domains["sea"].flow.uniform().tolist() == [1.0, 0.0]
    write_field(tmp_path / "b.nc", BIG, BIG, np.ones((2, 2)), np.zeros((2, 2)), names=("u", "v"), std=False)
    sc = swarmplan.load_scenario(file_scenario(tmp_path, [[(0.0, 0.0), (1000.0, 0.0)]], [5.0], {"file": "b.nc"}))
    assert sc.domains["sea"].flow.uniform().tolist() == [1.0, 0.0]
    write_field(tmp_path / "c.nc", BIG, BIG, np.ones((2, 2)), np.zeros((2, 2)), names=("p", "q"), std=False)
    with pytest.raises(swarmplan.ScenarioError, match="no flow components"):
        swarmplan.load_scenario(file_scenario(tmp_path, [[(0.0, 0.0), (1000.0, 0.0)]], [5.0], {"file": "c.nc"}))


def test_the_grib_sample_loads_and_the_bay_of_islands_plans_in_it():
    pytest.importorskip("cfgrib")
    from pathlib import Path

    sc = swarmplan.load_scenario(Path(__file__).parent.parent / "examples/bay_of_islands/scenario_flows.json")
    air = sc.domains["air"].flow
    # ERA5 1000 hPa over 174-175 E, 35-40 S, 2017-10-18 18:00 and 2017-10-19 00:00 UTC
    assert air.grid.nt == 2 and air.grid.dt_s == 6 * 3600
    w = air.grid.arrays()
    assert 1.0 < np.hypot(w[..., 0], w[..., 1]).max() < 30.0
    import xarray as xr

    ds = xr.open_dataset(Path(__file__).parent.parent / "examples/bay_of_islands/era5_uv_sample.grib", engine="cfgrib",
                         backend_kwargs={"filter_by_keys": {"shortName": "u", "level": 1000}, "indexpath": ""})
    corner = ds["u"].isel(step=0).sel(latitude=[-35.0, -40.0], longitude=[170.0, 175.0]).values
    assert corner.min() - 1e-6 <= w[0, ..., 0].min() and w[0, ..., 0].max() <= corner.max() + 1e-6
    pr = Problem(sc)
    x = np.random.default_rng(1).uniform(pr.lower, pr.upper, size=(4, pr.dim))
    ev = pr.evaluate(x, exact=True)
    assert np.isfinite(ev.travel_time).all()
    # the plan file records where the gridded flows came from, and reads back
    from swarmplan.plan import Plan, plan_of

    again = Plan.from_dict(json.loads(plan_of(Checker.of(pr).mission(x[0])).to_json()))
    assert again.flows["air"]["gridded"] and again.flows["sea"]["file"].endswith("tidal_current_synthetic.nc")


def test_a_missing_reader_says_which_extra_to_install(tmp_path, monkeypatch):
    import builtins

    real = builtins.__import__

    def no_xarray(name, *a, **k):
        if name == "xarray":
            raise ImportError(name)
        return real(name, *a, **k)

    write_field(tmp_path / "c.nc", BIG, BIG, np.ones((2, 2)), np.zeros((2, 2)))
    sc = file_scenario(tmp_path, [[(0.0, 0.0), (1000.0, 0.0)]], [5.0], {"file": "c.nc"})
    monkeypatch.setattr(builtins, "__import__", no_xarray)
    monkeypatch.delitem(__import__("sys").modules, "xarray", raising=False)
    with pytest.raises(swarmplan.ScenarioError, match=r"pip install 'swarmplan\[flows\]'"):
        swarmplan.load_scenario(sc)


# -- what is exported and drawn follows the flow -------------------------------------------


@pytest.fixture(scope="module")
def lake_in_flows(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("flows")
    raw = swarmplan.load_scenario(None).to_dict()
    raw["domains"]["sea"]["flow"] = flow(0.5, 90)
    raw["domains"]["air"]["flow"] = flow(5.0, 270)
    sc_path = tmp / "lake.json"
    sc_path.write_text(json.dumps(raw))
    plan = swarmplan.plan(swarmplan.load_scenario(sc_path), seed=1, max_evaluations=300, tolerance=(10, 3))
    plan_path = tmp / "plan.json"
    plan.write(plan_path)
    return sc_path, plan_path


def test_missions_and_waypoints_follow_the_flow(lake_in_flows, tmp_path, cli):
    import csv

    from swarmplan.io.params import equivalent_airspeed

    sc_path, plan_path = lake_in_flows
    r = cli("export", plan_path, "--scenario", sc_path, "--crs", "EPSG:32760", "--format", "all",
            "--allow-infeasible", "-o", tmp_path / "out")
    assert r.returncode == 0, r.stderr
    checked = Checker(swarmplan.load_scenario(sc_path), tolerance=(10, 3)).mission(
        Problem(swarmplan.load_scenario(sc_path)).encode(swarmplan.Plan.read(plan_path).paths))
    rows = list(csv.DictReader((tmp_path / "out" / "waypoints.csv").open()))
    for v in checked.vehicles:
        # the checked path's points (a long leg also gets points in between: it bows in lon/lat)
        corners = {(round(float(x), 3), round(float(y), 3)) for x, y in v.checked_path}
        mine = [r for r in rows if r["id"] == v.id and (float(r["x_m"]), float(r["y_m"])) in corners]
        times = v.passing_times()
        assert [float(r["arrival_s"]) for r in mine] == pytest.approx(times, abs=1e-3)
        fast, slow = v.envelope_pace
        assert [float(r["latest_s"]) for r in mine] == pytest.approx(
            v.departure_s + 10 + (times - v.departure_s) / slow, abs=1e-3)
        items = json.loads((tmp_path / "out" / f"{v.id}.plan").read_text())["mission"]["items"]
        speeds = [i["params"] for i in items if i["command"] == 178]
        if v.surface:  # boats hold ground speed: each leg's planned one
            legs = np.hypot(*np.diff(v.checked_path, axis=0).T) / np.diff(times)
            assert [s[0] for s in speeds] == [1] * len(speeds)
            assert sorted(set(round(s[1], 6) for s in speeds)) == sorted(set(np.round(legs, 6)))
        else:  # planes hold airspeed: the planned one, as the equivalent airspeed in standard air
            told = round(equivalent_airspeed(v.speed_mps, v.altitude_m), 3)
            assert speeds == [[0, told, -1, 0, 0, 0, 0]] and told < v.speed_mps


def test_fig5_draws_the_flows(lake_in_flows):
    from swarmplan.planner import checked_mission
    from swarmplan.report.data import build_report_data
    from swarmplan.report.figures import map_figure

    sc_path, plan_path = lake_in_flows
    data = build_report_data(checked_mission(swarmplan.load_scenario(sc_path), swarmplan.Plan.read(plan_path)))
    fig = map_figure(data)
    arrows = {c.get_gid(): c for c in fig.axes[0].collections if (c.get_gid() or "").startswith("flow:")}
    assert set(arrows) == {"flow:sea", "flow:air"}
    u, v = arrows["flow:air"].U, arrows["flow:air"].V
    assert np.all(u < 0) and np.allclose(v, 0.0, atol=1e-9 * np.abs(u).max())  # toward 270: west
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert any("current (sea) 0.5 m/s toward 90" in t for t in labels)


def test_robustness_flies_the_plans_own_steady_flow_unless_told_otherwise(lake_in_flows):
    from swarmplan.robustness import as_planned
    from swarmplan.robustness.model import ErrorModel, Flow
    from swarmplan.robustness.rollouts import mission

    sc_path, plan_path = lake_in_flows
    m = mission(plan_path, swarmplan.load_scenario(sc_path))
    errors = as_planned(ErrorModel(), m, current=True, wind=True)
    assert errors.current.speed_mps == pytest.approx(0.5) and errors.current.toward_deg == pytest.approx(90)
    assert errors.wind.speed_mps == pytest.approx(5.0) and errors.wind.toward_deg == pytest.approx(270)
    given = as_planned(ErrorModel(current=Flow(1.0, 0.0)), m, current=False, wind=True)
    assert given.current == Flow(1.0, 0.0)


def test_an_arrival_window_lengthens_the_times_a_forecast_must_cover(tmp_path, cli):
    """A held vehicle moves up to the window later: a file covering the mission of a
    scenario without one (24 h here, 23.6 h needed) is refused for a 1 h window, in the
    scenario or widened on the command line, and accepted when it holds its edges."""
    times = ["2025-03-01T09:00", "2025-03-02T09:00"]
    write_field(tmp_path / "day.nc", BIG, BIG, np.zeros((2, 2, 2)), np.zeros((2, 2, 2)), times=times)
    spec = {"file": "day.nc", "valid_from": "2025-03-01T09:00:00Z"}
    path = file_scenario(tmp_path, [[(0.0, 0.0), (1000.0, 0.0)]], [5.0], spec)
    sc = swarmplan.load_scenario(path)  # no window: 24 h cover the 23.6 h the check asks
    raw = json.loads(path.read_text())
    raw["arrival_window_s"] = 3600.0
    (tmp_path / "windowed.json").write_text(json.dumps(raw))
    with pytest.raises(swarmplan.ScenarioError, match=r"^domains\.sea\.flow: day\.nc covers .*24\.6 h"):
        swarmplan.load_scenario(tmp_path / "windowed.json")
    with pytest.raises(swarmplan.ScenarioError, match=r"^arrival_window_s: with 3600 s .*day\.nc ends 24\.0 h"):
        swarmplan.plan(sc, seed=1, max_evaluations=200, arrival_window_s=3600)
    out = tmp_path / "plan.json"
    r = cli("plan", path, "-q", "-o", out, "--arrival-window", "3600")
    assert r.returncode == 2 and not out.exists() and r.stderr.count("\n") == 1, r.stderr
    assert r.stderr.startswith("error: arrival_window_s: with 3600 s") and "Traceback" not in r.stderr
    made = swarmplan.plan(sc, seed=1, max_evaluations=200, arrival_window_s=60)
    assert made.feasible  # within the cover
    # A plan made for a wider window is checked by that window: the file must cover it too
    # (it was sampled past its end, with edge values).
    wide = made.to_dict()
    wide["arrival_window_s"] = 3600.0
    with pytest.raises(swarmplan.ScenarioError, match=r"^arrival_window_s: with 3600 s .*day\.nc ends 24\.0 h"):
        swarmplan.check(sc, wide)
    spec["hold_edges"] = True
    held = swarmplan.load_scenario(file_scenario(tmp_path, [[(0.0, 0.0), (1000.0, 0.0)]], [5.0], spec))
    assert swarmplan.plan(held, seed=1, max_evaluations=200, arrival_window_s=3600).feasible
