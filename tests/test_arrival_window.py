"""Arrival windows: each vehicle may arrive up to ``arrival_window_s`` after the common
arrival of eq. 14, its hold a decision of the plan (a later departure, no longer route).

The kernels' distances with holds are compared with the loop-based reference
(``tests/reference.py``) re-timing the pair from the departures the holds give; a
crossing that only waiting resolves is checked against its closed form; the plan file,
the check and the rollouts carry the holds, and a hold outside the window is refused.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import reference as ref
import swarmplan
from builders import open_water, platform
from swarmplan.mission import Checker
from swarmplan.problem import Problem

SPEED, SAFETY, HALF = 10.0, 50.0, 2000.0  # m/s, m each (separation 100 m), m from the crossing
SEPARATION = 2 * SAFETY


def crossing(window: float, **extra) -> dict:
    """Two boats crossing at right angles halfway along equal straight routes: together
    they reach the crossing at the same moment, so straight routes collide unless one
    waits at least ``sqrt 2 * separation / speed`` (14.1 s) longer than the other."""
    plats = [platform("A", "sea", (-HALF, 0.0), (HALF, 0.0), speed=SPEED, turn=1.0, safety=SAFETY),
             platform("B", "sea", (0.0, -HALF), (0.0, HALF), speed=SPEED, turn=1.0, safety=SAFETY)]
    return {**open_water(plats), "arrival_window_s": window, **extra}


def straight(problem: Problem, holds) -> np.ndarray:
    paths = [np.linspace(p.start, p.finish, p.waypoints + 2) for p in problem.scenario.platforms]
    return problem.encode(paths, holds)


def test_without_a_window_candidates_and_plans_are_as_before():
    sc = swarmplan.load_scenario(crossing(0.0))
    pr = Problem(sc)
    assert pr.dim == 4 and pr.tables.hold_off == -1  # two waypoints each, no hold gene
    assert np.array_equal(pr.holds(straight(pr, None)), [0.0, 0.0])
    with pytest.raises(ValueError, match="arrival window"):
        straight(pr, [0.0, 5.0])
    plan = swarmplan.plan(sc, seed=1, tolerance=(0, 0))
    assert "arrival_window_s" not in plan.to_dict() and all("hold_s" not in p for p in plan.platforms)
    arrivals = {p["arrival_s"] for p in plan.platforms}
    assert len(arrivals) == 1  # everybody arrives together (eq. 14)


@pytest.mark.parametrize("wait", [5.0, 14.0, 14.2, 30.0])
def test_a_hold_shifts_the_crossing_by_its_closed_form(wait):
    """B waits ``wait`` s longer: it is ``SPEED * wait`` behind A's moment at the crossing,
    so the closest approach is ``SPEED * wait / sqrt 2`` (both straight, same speed)."""
    pr = Problem(swarmplan.load_scenario(crossing(60.0)))
    assert pr.dim == 6 and pr.tables.hold_off == 4
    ev = pr.evaluate(straight(pr, [0.0, wait])[None, :], exact=True)
    closest = SPEED * wait / math.sqrt(2.0)
    assert ev.raw.dmin[0, 0] == pytest.approx(closest, rel=1e-9)
    assert bool(ev.feasible[0]) is (closest >= SEPARATION)
    assert ev.att[0] == pytest.approx(2 * HALF / SPEED)  # waiting costs no travel time
    mission = Checker.of(pr).mission(straight(pr, [0.0, wait]))
    a, b = mission.vehicles
    assert (a.departure_s, b.departure_s) == pytest.approx((0.0, wait))
    assert (a.arrival_s, b.arrival_s) == pytest.approx((400.0, 400.0 + wait))
    assert mission.mission_time_s == pytest.approx(400.0 + wait) and b.hold_s == wait


paths2 = st.lists(st.lists(st.tuples(st.floats(-2000, 2000), st.floats(-2000, 2000)), min_size=2, max_size=4),
                  min_size=2, max_size=2)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(paths=paths2, speeds=st.lists(st.floats(2.0, 30.0), min_size=2, max_size=2),
       holds=st.lists(st.floats(0.0, 300.0), min_size=2, max_size=2))
def test_holds_match_the_reference_re_timed_from_their_departures(paths, speeds, holds):
    plats = [platform(f"S{k}", "sea", p[0], p[-1], speed=v, turn=1.0, safety=10.0, waypoints=len(p) - 2)
             for k, (p, v) in enumerate(zip(paths, speeds))]
    sc = swarmplan.load_scenario({**open_water(plats, ranges={"sea-sea": 50_000.0}), "arrival_window_s": 300.0})
    pr = Problem(sc)
    x = pr.encode([np.asarray(p, dtype=float) for p in paths], holds)
    raw = pr.evaluate(x[None, :], exact=True).raw
    polys = [ref.polyline(p) for p in paths]
    travel = np.array([cum[-1] / v for (_, cum), v in zip(polys, speeds)])
    deps = travel.max() - travel + np.asarray(holds)
    t_end = max(d + t for d, t in zip(deps, travel))
    times = ref.continuous_times([cum for _, cum in polys], speeds, deps, t_end, samples=1)
    pos = [[ref.position_on(pts, cum, v, d, t) for t in times] for (pts, cum), v, d in zip(polys, speeds, deps)]
    dmin, _, dmax, _ = ref.extremes(times, pos[0], pos[1], exact=True)
    assert raw.dmin[0, 0] == pytest.approx(dmin, abs=1e-6 * (1 + dmax))
    assert raw.dmax[0, 0] == pytest.approx(dmax, abs=1e-6 * (1 + dmax))


@pytest.mark.parametrize("tolerance", [(0.0, 0.0), (10.0, 5.0)])
@pytest.mark.parametrize("algorithm", [None, "decompose"])
def test_a_crossing_is_planned_on_straight_routes_by_waiting(tolerance, algorithm):
    """With a window the crossing needs no detour: the plan is at the lower bound and its
    holds keep the pair apart, as an independent re-timed simulation confirms; without
    one it must detour."""
    plan = swarmplan.plan(crossing(120.0), seed=1, tolerance=tolerance, algorithm=algorithm)
    assert plan.feasible and plan.arrival_window_s == 120.0
    assert plan.att_s == pytest.approx(plan.bound["att_lower_bound_s"], rel=1e-6)
    holds = plan.holds
    assert np.all((0.0 <= holds) & (holds <= 120.0))
    assert abs(holds[0] - holds[1]) >= math.sqrt(2.0) * SEPARATION / SPEED - 1e-6
    # Every timing of the envelope, re-timed from the plan's own departures, keeps 100 m.
    delay, pct = tolerance
    deps = np.array([p["departure_s"] for p in plan.platforms])
    for d1 in np.linspace(0.0, delay, 3):
        for d2 in np.linspace(0.0, delay, 3):
            for f1 in (1 - pct / 100, 1.0, 1 + pct / 100):
                for f2 in (1 - pct / 100, 1.0, 1 + pct / 100):
                    t = np.linspace(0.0, deps.max() + delay + 2 * HALF / (SPEED * (1 - pct / 100)) + 1, 20_001)
                    a = np.clip((t - deps[0] - d1) * SPEED * f1, 0.0, 2 * HALF) - HALF
                    b = np.clip((t - deps[1] - d2) * SPEED * f2, 0.0, 2 * HALF) - HALF
                    assert np.hypot(a, b).min() >= SEPARATION - 1e-6
    tight = swarmplan.plan(crossing(0.0), seed=1, tolerance=tolerance, algorithm=algorithm)
    assert tight.feasible and tight.att_s > plan.att_s + 0.1  # a detour instead


def test_the_plan_file_carries_the_holds_and_the_check_judges_them(tmp_path, cli):
    sc_file = tmp_path / "crossing.json"
    sc_file.write_text(json.dumps(crossing(0.0)))  # the scenario has no window: the plan's counts
    plan_file = tmp_path / "plan.json"
    r = cli("plan", str(sc_file), "-o", str(plan_file), "--tolerance", "0,0", "--arrival-window", "60", "-q")
    assert r.returncode == 0, r.stderr
    data = json.loads(plan_file.read_text())
    assert data["arrival_window_s"] == 60.0 and data["feasible"]
    holds = [p["hold_s"] for p in data["platforms"]]
    assert abs(holds[0] - holds[1]) >= 14.14
    checked = swarmplan.check(str(sc_file), str(plan_file))
    assert checked.feasible and checked.holds.tolist() == holds
    # check says it judged the plan by its own window, wider than its scenario's
    r = cli("check", str(sc_file), str(plan_file))
    assert r.returncode == 0 and "arrival window it was made for (60 s" in r.stderr and "scenario's (0 s)" in r.stderr
    # The same routes with both holds 0 collide: the check uses the file's holds.
    for p in data["platforms"]:
        p["hold_s"] = 0.0
    (tmp_path / "same.json").write_text(json.dumps(data))
    bad = swarmplan.check(str(sc_file), str(tmp_path / "same.json"))
    assert not bad.feasible and {f["constraint"] for f in bad.failures} == {"collision"}
    # A hold longer than the window is refused before any check, one line, exit 2.
    data["platforms"][1]["hold_s"] = 61.0
    (tmp_path / "long.json").write_text(json.dumps(data))
    r = cli("check", str(sc_file), str(tmp_path / "long.json"))
    assert r.returncode == 2 and "Traceback" not in r.stderr
    line = r.stderr.strip()
    assert "\n" not in line and "plan.platforms[B].hold_s" in line and "61 s" in line and "60 s" in line
    del data["arrival_window_s"]
    data["platforms"][1]["hold_s"] = 5.0
    (tmp_path / "none.json").write_text(json.dumps(data))
    with pytest.raises(swarmplan.ScenarioError, match="no arrival_window_s"):
        swarmplan.check(str(sc_file), str(tmp_path / "none.json"))
    data["arrival_window_s"] = 0.0
    (tmp_path / "zero.json").write_text(json.dumps(data))
    with pytest.raises(swarmplan.ScenarioError, match="the plan's arrival_window_s is 0\\)"):
        swarmplan.check(str(sc_file), str(tmp_path / "zero.json"))


@pytest.mark.parametrize("value, needle", [("-1", "--arrival-window -1"), ("nan", "--arrival-window nan"),
                                           ("1e6", "from 0 to 86400")])
def test_bad_windows_are_refused_before_any_work(tmp_path, cli, value, needle):
    out = tmp_path / "plan.json"
    r = cli("plan", "-o", str(out), "--arrival-window", value, "-q")
    assert r.returncode == 2 and needle in r.stderr and "Traceback" not in r.stderr
    assert not out.exists()
    with pytest.raises(swarmplan.ScenarioError, match="arrival_window_s"):
        swarmplan.load_scenario({**crossing(0.0), "arrival_window_s": -5})


def test_rollouts_fly_the_planned_holds():
    """Flown without errors, the plan's holds keep the crossing clear; the same routes
    flown with no holds would not (the pair passes the crossing together)."""
    plan = swarmplan.plan(crossing(60.0), seed=1, tolerance=(0, 0), algorithm="decompose")
    assert plan.feasible and plan.holds.max() > 0
    res = swarmplan.robustness(plan, crossing(60.0), rollouts=50, speed_sd=0.0, delay_max=0.0, in_process=True)
    assert res.probability == 1.0
    flat = plan.to_dict()
    for p in flat["platforms"]:
        p["hold_s"] = 0.0
    res = swarmplan.robustness(flat, crossing(60.0), rollouts=50, speed_sd=0.0, delay_max=0.0, in_process=True)
    assert res.probability == 0.0


def test_a_delay_tolerance_looks_until_every_held_vehicle_has_arrived():
    """A crosses B's line 200 s after leaving; B, held 300 s, reaches the crossing 690 s
    after A leaves, near its own finish.  A delayed by 476-504 s meets it there, later
    than A's travel time (400 s), where without holds nothing could change any more: the
    search must go on until B has arrived and report the delay that meets it."""
    from swarmplan.plan import plan_of
    from swarmplan.robustness.certified import delay_cap, tolerances_of
    from swarmplan.robustness.rollouts import mission

    plats = [platform("A", "sea", (-2000.0, 0.0), (2000.0, 0.0), speed=SPEED, turn=1.0, safety=SAFETY),
             platform("B", "sea", (0.0, -3900.0), (0.0, 100.0), speed=SPEED, turn=1.0, safety=SAFETY)]
    sc = swarmplan.load_scenario({**open_water(plats), "arrival_window_s": 300.0})
    pr = Problem(sc, tolerance=(0.0, 0.0))
    x = straight(pr, [0.0, 300.0])
    m = mission(plan_of(Checker.of(pr).mission(x)), sc)
    assert m.departure == pytest.approx([0.0, 300.0])
    assert delay_cap(m, 0) == pytest.approx(700.0) and delay_cap(m, 1) == pytest.approx(400.0)
    a, b = tolerances_of(m)
    assert a["holds_as_planned"] and b["holds_as_planned"]
    # A's closest approach to B at delay D is |690 - 200 - D| * SPEED / sqrt 2.
    first = 490.0 - SEPARATION * math.sqrt(2.0) / SPEED
    assert a["delay_s"] == pytest.approx(first, abs=1e-3) and a["limited_by"]["delay"]
    assert b["delay_s"] is None  # B later still only moves away from A's finished line


def test_a_plan_left_in_collision_without_a_window_points_to_one(tmp_path, cli):
    """The summary of a plan that ends with a collision and no window names the lever
    that waiting gives; with a window, or with no collision left, it says nothing of it."""
    sc_file = tmp_path / "crossing.json"
    sc_file.write_text(json.dumps(crossing(0.0)))
    r = cli("plan", str(sc_file), "-o", str(tmp_path / "p.json"), "--tolerance", "0,0", "--max-evaluations", "1",
            "--algorithm", "decompose")  # the straight routes, not repaired
    assert r.returncode == 1 and "collision" in r.stdout, r.stdout
    assert "hint: every vehicle arrives at the same moment" in r.stdout and "--arrival-window" in r.stdout
    r = cli("plan", str(sc_file), "-o", str(tmp_path / "q.json"), "--tolerance", "0,0", "--max-evaluations", "1",
            "--algorithm", "decompose", "--arrival-window", "60")
    assert r.returncode == 1 and "collision" in r.stdout, r.stdout
    assert "hint:" not in r.stdout
    r = cli("plan", str(sc_file), "-o", str(tmp_path / "r.json"), "--tolerance", "0,0")
    assert r.returncode == 0 and "hint:" not in r.stdout
