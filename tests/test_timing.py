"""The vehicle-dynamics timing model in the plan (scenario ``"timing": "dynamics"``).

Each leg takes the seconds :mod:`swarmplan.dynamics` gives (from rest, slowing for
corners, the stop); the schedule aligns the arrivals on those times, and the pair
checks widen each vehicle's position by how far a speed profile that never exceeds
the leg's speed can be from uniform motion between its passing times.  The brute
force here flies the two extreme profiles of every leg (all the lost seconds first,
or all last) and is independent of the kernels.
"""

from __future__ import annotations

import itertools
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


def _extreme_positions(path, passing, speed, times, late):
    """Where a vehicle is when each leg's lost seconds come all first (``late``: it
    waits, then runs at ``speed``) or all last (runs at ``speed``, then waits)."""
    path = np.asarray(path, dtype=float)
    out = np.empty((len(times), 2))
    for n, t in enumerate(times):
        if t <= passing[0]:
            out[n] = path[0]
            continue
        if t >= passing[-1]:
            out[n] = path[-1]
            continue
        k = int(np.searchsorted(passing, t, side="right") - 1)
        a, b = path[k], path[k + 1]
        seg = float(np.hypot(*(b - a)))
        dur = passing[k + 1] - passing[k]
        lost = dur - seg / speed
        run = t - passing[k] - (lost if late[k] else 0.0)
        s = float(np.clip(run * speed, 0.0, seg))
        out[n] = a + (b - a) * (s / seg if seg > 0 else 0.0)
    return out


def test_the_pair_check_is_sound_for_every_speed_profile_within_the_timing():
    # Two boats crossing, their legs slowed by the corners: the closest approach the check
    # reports is no more than any profile flown (each leg's lost seconds first or last).
    paths = [[(-600.0, 0.0), (0.0, 150.0), (600.0, 0.0)], [(0.0, -600.0), (60.0, 0.0), (0.0, 600.0)]]
    speeds = [5.0, 5.0]
    pr, x, m = checked(paths, speeds, safety=5.0)
    passing = [v.passing_times() for v in m.vehicles]
    times = np.linspace(0.0, max(p[-1] for p in passing) + 1.0, 6001)
    raw = pr.evaluate(x[None, :], exact=True).raw
    worst = np.inf
    for late0 in itertools.product([False, True], repeat=len(paths[0]) - 1):
        a = _extreme_positions(paths[0], passing[0], speeds[0], times, late0)
        for late1 in itertools.product([False, True], repeat=len(paths[1]) - 1):
            b = _extreme_positions(paths[1], passing[1], speeds[1], times, late1)
            worst = min(worst, float(np.hypot(*(a - b).T).min()))
    assert raw.dmin[0, 0] <= worst + 1e-6
    # ... and the widening is what makes it sound: uniform motion alone comes closer to the truth
    assert raw.dmin[0, 0] < worst - 1.0


def test_the_nominal_rollout_reproduces_the_plan_with_dynamics():
    from swarmplan.plan import plan_of
    from swarmplan.robustness.rollouts import mission, passing_times

    pr, x, checked_mission = checked(PATHS, [5.0, 4.0])
    m = mission(plan_of(checked_mission), pr.scenario)
    times, flyable, _ = passing_times(m, np.ones((1, m.n)), np.zeros((m.n, 2)))
    planned = np.concatenate([v.passing_times() - v.departure_s for v in checked_mission.vehicles])
    assert flyable.all()
    assert times[0] == pytest.approx(planned, rel=1e-12, abs=1e-9)


def test_a_bad_timing_is_refused_in_one_line(tmp_path, cli):
    raw = json.loads(json.dumps(scenario(PATHS, [5.0, 4.0], timing=None).to_dict()))
    raw["timing"] = "fast"
    path = tmp_path / "sc.json"
    path.write_text(json.dumps(raw))
    r = cli("plan", path, "-q", "-o", tmp_path / "plan.json", "--max-evaluations", "200")
    assert r.returncode == 2
    assert "timing" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "plan.json").exists()
