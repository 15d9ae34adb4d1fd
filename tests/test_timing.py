"""The vehicle-dynamics timing model in the plan (scenario ``"timing": "dynamics"``).

Each leg takes the seconds :mod:`swarmplan.dynamics` gives (from rest, slowing for
corners, the stop); the schedule aligns the arrivals on those times, and the pair
checks widen each vehicle's position by how far a speed profile that never exceeds
the leg's speed can be from uniform motion between its passing times.  The brute
force here flies the two extreme profiles of every leg (all the lost seconds first,
or all last) and is independent of the kernels.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import swarmplan
from builders import open_water, platform
from swarmplan import dynamics
from swarmplan.mission import Checker
from swarmplan.problem import Problem


def scenario(paths, speeds, timing="dynamics", safety=10.0, link=None, kind="sea"):
    plats = [platform(f"S{k + 1}", kind, p[0], p[-1], speed=v, turn=1.0, safety=safety, waypoints=len(p) - 2)
             for k, (p, v) in enumerate(zip(paths, speeds))]
    raw = open_water(plats, ranges={"sea-sea": link} if link else None)
    if timing is not None:
        raw["timing"] = timing
    return swarmplan.load_scenario(raw)


def checked(paths, speeds, **kw):
    pr = Problem(scenario(paths, speeds, **kw), tolerance=(0.0, 0.0))
    x = pr.encode([np.asarray(p, dtype=float) for p in paths])
    return pr, x, Checker.of(pr).mission(x)


PATHS = [[(-1000.0, 0.0), (0.0, 300.0), (1000.0, 0.0)], [(1000.0, 40.0), (0.0, -200.0), (-1000.0, 40.0)]]


def test_the_schedule_uses_the_boats_dynamics():
    pr, x, m = checked(PATHS, [5.0, 4.0])
    boat = dynamics.dynamics_for("boat")
    for v, path, speed in zip(m.vehicles, PATHS, [5.0, 4.0]):
        legs = dynamics.leg_durations(np.array(path), speed, boat)
        assert v.travel_time_s == pytest.approx(legs.sum(), rel=1e-9)
        assert v.travel_time_s > v.length_m / speed + 4.0  # from rest and the stop (v / a + a / j)
        assert np.diff(v.passing_times()) == pytest.approx(legs, rel=1e-9)
    assert len({round(v.arrival_s, 9) for v in m.vehicles}) == 1  # arrivals aligned on those times


def test_constant_timing_is_the_paper_model():
    for timing in (None, "constant"):
        _, _, m = checked(PATHS, [5.0, 4.0], timing=timing)
        assert [v.travel_time_s for v in m.vehicles] == pytest.approx([v.length_m / s for v, s in
                                                                      zip(m.vehicles, [5.0, 4.0])])


def _ramp_speed(va, vb, accel, jerk, t):
    """Speed ``t`` seconds into a jerk-limited change from ``va`` to ``vb`` (written out
    here from the profile's definition, independently of swarmplan.dynamics)."""
    dv, sign = abs(vb - va), (1.0 if vb >= va else -1.0)
    if dv == 0.0:
        return va
    if dv >= accel * accel / jerk:
        tj = accel / jerk
        total = dv / accel + tj
        if t < tj:
            return va + sign * jerk * t * t / 2
        if t > total - tj:
            return vb - sign * jerk * (total - t) ** 2 / 2
        return va + sign * (accel * tj / 2 + accel * (t - tj))
    th = (dv / jerk) ** 0.5
    return va + sign * jerk * t * t / 2 if t < th else vb - sign * jerk * (2 * th - t) ** 2 / 2


def _flown(path, speed, dyn, departure, times, dt=0.005):
    """Positions at ``times`` of a vehicle flying the dynamics' own profile: on each leg a
    ramp from its entry speed to the highest peak the leg allows, cruise, a ramp to its
    exit speed, integrated in steps of ``dt`` seconds."""
    path = np.asarray(path, dtype=float)
    u = dynamics.waypoint_speeds(path, speed, dyn)
    t_all, x_all = [departure], [path[0]]
    t = departure
    for k in range(len(path) - 1):
        a, b = path[k], path[k + 1]
        seg = float(np.hypot(*(b - a)))
        peak = speed
        for _ in range(60):  # the highest peak whose two ramps fit the leg
            d = sum(_ramp_distance(v0, v1, dyn) for v0, v1 in ((u[k], peak), (peak, u[k + 1])))
            if d <= seg:
                break
            peak = max(u[k], u[k + 1]) + 0.9 * (peak - max(u[k], u[k + 1]))
        r0 = _ramp_time(u[k], peak, dyn)
        r1 = _ramp_time(peak, u[k + 1], dyn)
        cruise = (seg - _ramp_distance(u[k], peak, dyn) - _ramp_distance(peak, u[k + 1], dyn)) / peak
        s, tau = 0.0, 0.0
        while s < seg:
            if tau < r0:
                v = _ramp_speed(u[k], peak, *_limits(u[k], peak, dyn), tau)
            elif tau < r0 + cruise:
                v = peak
            else:
                v = _ramp_speed(peak, u[k + 1], *_limits(peak, u[k + 1], dyn), min(tau - r0 - cruise, r1))
            s = min(seg, s + max(v, 1e-3) * dt)
            tau += dt
            t_all.append(t + tau)
            x_all.append(a + (b - a) * (s / seg))
        t += tau
    t_all, x_all = np.array(t_all), np.array(x_all)
    return np.stack([np.interp(times, t_all, x_all[:, 0]), np.interp(times, t_all, x_all[:, 1])], axis=-1)


def _limits(va, vb, dyn):
    return (dyn.accel_mps2 if vb >= va else dyn.decel_mps2), dyn.jerk_mps3


def _ramp_time(va, vb, dyn):
    accel, jerk = _limits(va, vb, dyn)
    dv = abs(vb - va)
    if dv == 0.0:
        return 0.0
    return dv / accel + accel / jerk if dv >= accel * accel / jerk else 2 * (dv / jerk) ** 0.5


def _ramp_distance(va, vb, dyn):
    return 0.5 * (va + vb) * _ramp_time(va, vb, dyn)


def test_the_pair_check_is_sound_for_the_flown_speed_profile():
    # Two boats crossing near their starts, their legs slowed by a sharp corner: the
    # closest approach the check reports is no more than that of the profiles flown.
    paths = [[(-300.0, 0.0), (0.0, 60.0), (300.0, -200.0)], [(0.0, -300.0), (40.0, 0.0), (-200.0, 300.0)]]
    speeds = [6.0, 5.0]
    pr, x, m = checked(paths, speeds, safety=5.0)
    boat = dynamics.dynamics_for("boat")
    passing = [v.passing_times() for v in m.vehicles]
    times = np.linspace(0.0, max(p[-1] for p in passing) + 1.0, 20001)
    flown = [_flown(p, v, boat, veh.departure_s, times) for p, v, veh in zip(paths, speeds, m.vehicles)]
    raw = pr.evaluate(x[None, :], exact=True).raw
    true_min = float(np.hypot(*(flown[0] - flown[1]).T).min())
    assert raw.dmin[0, 0] <= true_min + 1e-6
    assert raw.dmin[0, 0] > true_min - 40.0  # widened, not given up
    for f, path, when in zip(flown, paths, passing):  # the schedule is the profile's
        for k, point in enumerate(path[1:], start=1):
            last = k == len(path) - 1
            near = np.hypot(*(f - np.asarray(point)).T) < (1e-3 if last else 0.05)
            assert near.any()
            at = times[np.argmax(near)]
            # a stop creeps its last millimetre (speed -> 0): 0.6 s; a waypoint passed at speed: 0.05 s
            assert at == pytest.approx(when[k], abs=0.6 if last else 0.05)


def test_the_nominal_rollout_reproduces_the_plan_with_dynamics():
    from swarmplan.plan import plan_of
    from swarmplan.robustness.rollouts import mission, passing_times

    pr, x, checked_mission = checked(PATHS, [5.0, 4.0])
    m = mission(plan_of(checked_mission), pr.scenario)
    times, flyable, _ = passing_times(m, np.ones((1, m.n)), np.zeros((m.n, 2)))
    planned = np.concatenate([v.passing_times() - v.departure_s for v in checked_mission.vehicles])
    assert flyable.all()
    assert times[0] == pytest.approx(planned, rel=1e-12, abs=1e-9)


def test_a_rollout_at_no_error_is_where_the_check_measured_a_start_from_rest():
    # S2 crosses S1's first leg 20 m ahead of S1's start just after S1 leaves from rest.
    # The rollouts moved S1 at constant speed between its passing times, ahead of both its
    # ramp and the check's held coordinate: 9.5 m from S2 where the check measured 12.5 m,
    # so the plan the check passes failed in its own nominal rollout.
    from swarmplan.plan import plan_of
    from swarmplan.robustness import rollouts

    paths = [[(0.0, 0.0), (1000.0, 0.0), (2000.0, 0.0)], [(20.0, -800.0), (20.0, 0.0), (20.0, 1610.0)]]
    pr, x, checked_mission = checked(paths, [5.0, 4.0], safety=5.5)
    assert checked_mission.feasible
    m = rollouts.mission(plan_of(checked_mission), pr.scenario)
    nominal = rollouts.as_planned(m)
    assert nominal.collision[0, 0] >= 0.0  # 18.7 m apart, 11 m needed
    loose = rollouts.timed(m, m.planned_times[None, :], np.zeros((1, m.n)), np.ones(1, dtype=bool), np.full(1, -1))
    assert loose.collision[0, 0] < 0.0  # the old motion: 9.5 m
    # and the Monte-Carlo rollouts with no error at all agree
    out = rollouts.simulate(m, np.ones((1, m.n)), np.zeros((1, m.n)))
    assert out.collision[0, 0] == pytest.approx(nominal.collision[0, 0], abs=1e-9)
    # Its delay search steps by its fastest speed as flown (a ramp on that coordinate is a
    # quicker piece than the true one); a speed error changes the ramps: no speed search.
    from swarmplan.robustness.certified import _fastest, tolerances_of

    true_fastest = max(float(np.max(np.diff(m.cum[a:b]) / np.diff(m.planned_times[a:b])))
                       for a, b in zip(m.off[:-1], m.off[1:]))
    assert max(_fastest(m, p) for p in range(m.n)) > true_fastest
    found = tolerances_of(m)
    assert [t["speed_searched"] for t in found] == [False, False] and all("delay_s" in t for t in found)


def test_a_bad_timing_is_refused_in_one_line(tmp_path, cli):
    raw = json.loads(json.dumps(scenario(PATHS, [5.0, 4.0], timing=None).to_dict()))
    raw["timing"] = "fast"
    path = tmp_path / "sc.json"
    path.write_text(json.dumps(raw))
    r = cli("plan", path, "-q", "-o", tmp_path / "plan.json", "--max-evaluations", "200")
    assert r.returncode == 2
    assert "timing" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "plan.json").exists()


def test_the_lower_bound_counts_the_ramps_and_stays_below_every_route():
    from swarmplan.bound import lower_bound

    straight = [[(-1000.0, 0.0), (1000.0, 0.0)]]
    sc = scenario(straight, [5.0])
    boat = dynamics.dynamics_for("boat")
    b = lower_bound(sc)
    # one straight leg: the bound is that leg's time with its ramp from rest and its stop
    assert b.time_s[0] == pytest.approx(dynamics.leg_durations(np.array(straight[0]), 5.0, boat).sum(), rel=1e-9)
    assert b.time_s[0] > 2000.0 / 5.0 + 4.0
    assert lower_bound(scenario(straight, [5.0], timing=None)).time_s[0] == pytest.approx(400.0)
    # never above a route with corners or a longer one
    for path in ([(-1000.0, 0.0), (0.0, 300.0), (1000.0, 0.0)], [(-1000.0, 0.0), (0.0, 1.0), (1000.0, 0.0)],
                 [(-1000.0, 0.0), (-999.0, 0.0), (1000.0, 0.0)]):
        _, _, m = checked([path], [5.0])
        assert b.time_s[0] <= m.vehicles[0].travel_time_s + 1e-9


def test_the_autopilot_is_told_the_cruise_speed_and_makes_the_ramps_itself():
    # The schedule's legs include the model's start, corner and stop; what a boat is told
    # to hold on each leg is its cruising speed (told a leg's average speed, it would make
    # those losses a second time: on SITL 1-3 % slow per leg).
    from swarmplan.io.schedule import mission_route

    _, _, m = checked(PATHS, [5.0, 4.0])
    for v, speed in zip(m.vehicles, [5.0, 4.0]):
        route = mission_route(v)
        assert route.leg_ground_speeds() == pytest.approx([speed] * (len(route.xy) - 1), rel=1e-9)
        average = np.hypot(*np.diff(route.xy, axis=0).T) / np.diff(route.arrival_s)
        assert (average < 0.995 * speed).all()  # the schedule itself counts the ramps


def test_the_broad_phase_grows_a_pair_cleared_by_its_boxes_once():
    # Two boats side by side on parallel lines, G metres apart: the exact check widens
    # their distance by each one's dev (their speed profiles), to G - 2 dev.  A pair the
    # slab boxes clear must not be widened again (G - 4 dev): at G = sep + 3 dev the exact
    # verdict is clear, and the broad phase's must be too.
    def measured(gap, broad):
        paths = [[(-1000.0, 0.0), (0.0, 0.0), (1000.0, 0.0)], [(-1000.0, gap), (0.0, gap), (1000.0, gap)]]
        pr = Problem(scenario(paths, [5.0, 5.0], safety=50.0), tolerance=(0.0, 0.0), broad_phase=broad)
        ev = pr.evaluate(pr.encode([np.asarray(p) for p in paths])[None, :], exact=not broad)
        return float(ev.raw.dmin[0, 0]), float(ev.pair_collision[0, 0]), bool(np.isnan(ev.raw.tmin[0, 0]))

    dmin, _, _ = measured(300.0, False)
    dev = (300.0 - dmin) / 2
    assert dev > 0.5  # the dynamics' widening is there to be counted twice
    gap = 100.0 + 3 * dev
    exact_dmin, exact_violation, _ = measured(gap, False)
    broad_dmin, broad_violation, cleared = measured(gap, True)
    assert exact_dmin == pytest.approx(100.0 + dev) and exact_violation == 0.0
    assert cleared and broad_violation == 0.0 and 100.0 <= broad_dmin <= exact_dmin + 1e-9
