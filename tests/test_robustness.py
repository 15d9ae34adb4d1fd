"""Robustness rollouts and exact tolerances, on a real local Dask cluster.

The hand scenario (two boats crossing at right angles, 141.4 m apart at their closest,
100 m needed) has closed-form answers: the delay and speed errors each boat absorbs,
and the probability that the pair holds under uniform delays.  An independent
simulation (positions on a fine time grid, headings solved numerically) checks the
rollout kernel's closest approach under speed errors, delays and a current.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
from scipy.optimize import brentq

import swarmplan
from builders import open_water, platform
from swarmplan import robustness as rb
from swarmplan.cluster import connect

SAFE = 100.0  # two safety radii of 50 m


def crossing(collide: bool = False) -> tuple[dict, dict]:
    """Scenario and plan: S1 east along y = 0 (2000 m), S2 north along x = 1000 (2000 m),
    both 10 m/s, so both depart at t = 0.  S2 starts 1200 m south of the crossing (200 m
    behind S1: closest approach 200 / sqrt 2 = 141.4 m at t = 110 s), or 1000 m south
    (``collide``: both at the crossing at t = 100 s)."""
    s2_y = -1000.0 if collide else -1200.0
    sc = open_water([platform("S1", "sea", [0, 0], [2000, 0]),
                     platform("S2", "sea", [1000, s2_y], [1000, s2_y + 2000])],
                    ranges={"sea-sea": 3000})
    plan = {"platforms": [{"id": "S1", "path": [[0, 0], [1000, 0], [2000, 0]]},
                          {"id": "S2", "path": [[1000, s2_y], [1000, s2_y + 1000], [1000, s2_y + 2000]]}]}
    return sc, plan


def closest(f1: float = 1.0, f2: float = 1.0, d1: float = 0.0, d2: float = 0.0) -> float:
    """Closed-form closest approach of the crossing pair (both on straight lines, the
    minimum falls while both move for the values used here)."""
    a = np.array([-1000.0 - 10 * f1 * d1, 1200.0 + 10 * f2 * d2])  # S1 - S2 = a + b t
    b = np.array([10 * f1, -10 * f2])
    return abs(a[0] * b[1] - a[1] * b[0]) / np.hypot(*b)


def speed_root(a: float, b: float, lo: float, hi: float) -> float:
    """The speed factor g in (lo, hi) with |a g - b| / sqrt(1 + g^2) = SAFE."""
    return brentq(lambda g: abs(a * g - b) / math.hypot(1.0, g) - SAFE, lo, hi)


@pytest.fixture(scope="module")
def client():
    with connect(local_workers=2) as c:
        yield c


@pytest.fixture(scope="module")
def hand():
    sc, plan = crossing()
    return swarmplan.load_scenario(sc), plan


@pytest.fixture(scope="module")
def lake_plan():
    """A feasible plan of the built-in lake from a short search (tight: pairs 0.1 m from limits)."""
    p = swarmplan.plan(None, seed=1, max_evaluations=1200, tolerance=(0, 0))
    assert p.feasible
    return p


# -- the error model ------------------------------------------------------------------


def test_flow_direction_is_toward_clockwise_from_north():
    assert np.allclose(rb.Flow(2.0, 90.0).vector(), [2.0, 0.0])
    assert np.allclose(rb.Flow(2.0, 0.0).vector(), [0.0, 2.0])
    assert np.allclose(rb.Flow(2.0, 270.0).vector(), [-2.0, 0.0])
    assert rb.parse_flow("0.5,450") == rb.Flow(0.5, 90.0)


@pytest.mark.parametrize("text, needle", [("0.5", "SPEED,DIRECTION"), ("a,90", "SPEED,DIRECTION"),
                                          ("-1,90", "must be >= 0"), ("nan,3", "finite"), ("1,2,3", "SPEED")])
def test_bad_flow_is_refused(text, needle):
    with pytest.raises(swarmplan.ScenarioError, match="--wind") as e:
        rb.parse_flow(text, "--wind")
    assert needle in str(e.value)


def test_ground_speed_with_and_across_the_current(hand):
    sc, plan = hand
    m = rb.mission(plan, sc)
    # current 2 m/s toward the east: S1 (east) makes 12 m/s; S2 (north) heads into it,
    # making sqrt(10^2 - 2^2) m/s along its track.
    times, flyable, bad = rb.passing_times(m, np.ones((1, 2)), rb.ErrorModel(current=rb.Flow(2.0, 90.0)).flows(
        m.surface))
    assert flyable[0] and bad[0] == -1
    assert times[0, m.off[1] - 1] == pytest.approx(2000 / 12.0)
    assert times[0, m.off[2] - 1] == pytest.approx(2000 / math.sqrt(96.0))
    # a cross-current faster than the boat: S2 cannot hold its track (S1, with it, can)
    flow = rb.ErrorModel(current=rb.Flow(10.5, 90.0)).flows(m.surface)
    out = rb.simulate(m, np.ones((1, 2)), np.zeros((1, 2)), flow)
    assert not out.flyable[0] and out.unflyable_vehicle[0] == 1
    assert np.isnan(out.collision[0]).all()
    times, flyable, bad = rb.passing_times(m, np.ones((1, 2)), flow * [[1.0], [0.0]])
    assert flyable[0] and times[0, m.off[1] - 1] == pytest.approx(2000 / 20.5)
    # against a current faster than the boat, no headway
    times, flyable, bad = rb.passing_times(m, np.ones((1, 2)), -flow * [[1.0], [0.0]])
    assert not flyable[0] and bad[0] == 0


# -- exact tolerances ---------------------------------------------------------------


def test_tolerances_agree_with_the_closed_form(hand):
    sc, plan = hand
    tol = {t["id"]: t for t in rb.tolerances(plan, sc)}
    # S1 delayed by d: closest approach (200 - 10 d) / sqrt 2 = 100 m at d = 20 - 10 sqrt 2
    assert tol["S1"]["delay_s"] == pytest.approx(20.0 - 10.0 * math.sqrt(2.0), abs=1e-5)
    lo, hi = tol["S1"]["delay_s_bracket"]
    assert lo < hi and hi - lo <= rb.TOL_M / 10.0 * 1.0001
    # S2 delayed only falls further behind: any delay
    assert tol["S2"]["delay_s"] is None
    # speed factor f of S1: |1200 f - 1000| / sqrt(1 + f^2); slower brings it closer
    f = speed_root(1200.0, 1000.0, 0.9, 1.0)
    assert tol["S1"]["speed_error_minus"] == pytest.approx(f - 1.0, abs=1e-7)
    assert tol["S1"]["speed_error_plus"] is None  # faster never closes in
    g = speed_root(1000.0, 1200.0, 1.0, 1.2)  # speed factor g of S2: |1000 g - 1200| / sqrt(1 + g^2)
    assert tol["S2"]["speed_error_plus"] == pytest.approx(g - 1.0, abs=1e-7)
    assert tol["S2"]["speed_error_minus"] is None
    assert tol["S1"]["limited_by"]["delay"] == "collision S1-S2"


@pytest.mark.parametrize("centre, depth, cap", [(3.2, 0.5, 10.0), (0.7, 0.05, 10.0), (6.0, 2.0, 9.9)])
def test_the_certified_step_finds_a_margin_that_dips_and_recovers(centre, depth, cap):
    """A margin of slope at most L = 10 m per unit that is 20 m everywhere but for a narrow
    dip below zero (width 2 depth / L) and a second, deeper one later: the search must
    bracket the start of the first dip. A step longer than margin / L (or a bisection of
    [0, cap], which sees only the ends) would jump over it: both ends hold."""
    L = 10.0
    seen = []

    def margin(x):
        m = min(20.0, L * abs(x - centre) - depth, L * abs(x - centre - 1.5) - 3 * depth)
        seen.append((x, m))
        return m, (("collision", 0) if m < 0 else None)

    assert margin(0.0)[0] > 0 and margin(cap)[0] > 0  # holds at both ends
    seen.clear()
    first = centre - depth / L
    b = rb.first_failure(margin, L, cap)
    assert b.resolved and b.limited_by == ("collision", 0)
    assert b.lo <= first + 1e-12 <= b.hi + 1e-12 and b.hi - b.lo <= rb.TOL_M / L
    assert margin(b.hi)[0] < 0 <= margin(b.lo)[0]
    assert all(m >= 0 for x, m in seen if x <= b.lo)  # no failure before the bracket was ever seen


def test_the_closed_form_itself():
    """The helper the tests compare with, against the rollout kernel at a few points."""
    sc, plan = crossing()
    m = rb.mission(plan, swarmplan.load_scenario(sc))
    for f1, f2, d1, d2 in [(1, 1, 0, 0), (0.97, 1.02, 3.0, 1.0), (1.0, 1.0, 7.0, 0.0)]:
        out = rb.simulate(m, [[f1, f2]], [[d1, d2]])
        assert out.collision[0, 0] + SAFE == pytest.approx(closest(f1, f2, d1, d2), abs=1e-9)


def _check_bracket(m, p, lo, hi, make):
    """The exact rollout holds just below the tolerance and fails just above it."""
    below = rb.simulate(m, *make(lo))
    above = rb.simulate(m, *make(hi))
    assert np.nanmin(np.concatenate([below.collision[0], below.link[0]])) >= 0.0
    assert np.nanmin(np.concatenate([above.collision[0], above.link[0]])) < 0.0


@pytest.mark.parametrize("which", ["hand", "lake"])
def test_tolerances_agree_with_rollouts_at_that_error(which, hand, lake_plan):
    sc, plan = hand if which == "hand" else (None, lake_plan)
    m = rb.mission(plan, sc)
    n = m.n
    checked = 0
    for p, t in enumerate(rb.tolerances_of(m)):
        assert t["holds_as_planned"]

        def delay(x, p=p):
            d = np.zeros((1, n))
            d[0, p] = x
            return np.ones((1, n)), d

        def speed(e, p=p):
            f = np.ones((1, n))
            f[0, p] = 1.0 + e
            return f, np.zeros((1, n))

        if t["delay_s"] is not None:
            eps = 1e-3 * max(t["delay_s"], 1e-3)
            _check_bracket(m, p, t["delay_s"] - eps, t["delay_s"] + eps, delay)
            checked += 1
        for key, sign in (("speed_error_plus", 1.0), ("speed_error_minus", -1.0)):
            e = t[key]
            if e is not None:
                eps = 1e-3 * max(abs(e), 1e-4)
                _check_bracket(m, p, e - sign * eps, e + sign * eps, speed)
                checked += 1
    assert checked >= (3 if which == "hand" else 10)


# -- Monte-Carlo rollouts on the cluster -------------------------------------------------


def test_zero_perturbation_holds_for_a_feasible_plan(client, lake_plan):
    res = swarmplan.robustness(lake_plan, None, rollouts=300, speed_sd=0.0, delay_max=0.0, client=client,
                               chunk_size=100)
    assert res.probability == 1.0
    assert all(v == 1.0 for v in res.summary["probability"].values())
    assert res.summary["run"]["ran_on"].startswith("dask: 2 workers")
    frame = res.to_frame()
    assert len(frame) == 300 and frame["holds"].all()
    # the margins are the plan's own as scheduled (no envelope: the kernels agree)
    checked = swarmplan.check(None, lake_plan.to_dict(), tolerance=(0, 0))
    closest = min(q["min_distance_m"] - q["safe_distance_m"] for q in checked.pairs if q["safe_distance_m"])
    assert frame["worst_collision_margin_m"].iloc[0] == pytest.approx(closest, abs=1e-9)


def test_zero_perturbation_fails_for_a_plan_built_infeasible(client):
    sc, plan = crossing(collide=True)
    res = swarmplan.robustness(plan, sc, rollouts=200, speed_sd=0.0, delay_max=0.0, client=client)
    assert res.probability == 0.0
    assert res.summary["probability"]["collision"] == 0.0
    assert res.summary["probability"]["communication"] == 1.0
    assert res.to_frame()["worst_collision_margin_m"].max() == pytest.approx(-SAFE)
    assert all(not t["holds_as_planned"] and t["delay_s"] == 0.0 for t in res.tolerances)


def test_probability_agrees_with_the_closed_form(client, hand):
    """Delays only, uniform in [0, 10] s: the pair fails when d1 - d2 > 20 - 10 sqrt 2, so
    P(fail) = (10 - (20 - 10 sqrt 2))^2 / 200; S1 alone fails when d1 > 20 - 10 sqrt 2."""
    sc, plan = hand
    res = swarmplan.robustness(plan, sc, rollouts=4000, speed_sd=0.0, delay_max=10.0, seed=5, client=client)
    limit = 20.0 - 10.0 * math.sqrt(2.0)
    p_fail = (10.0 - limit) ** 2 / 200.0
    sd = math.sqrt(p_fail * (1 - p_fail) / 4000)
    assert abs((1.0 - res.probability) - p_fail) < 4 * sd
    frame = res.to_frame()
    # each rollout's verdict is the closed form's (not only on average)
    expected = frame["delay_s:S1"] - frame["delay_s:S2"] <= limit
    assert (frame["holds"] == expected).all()
    vehicles = {v["id"]: v for v in res.summary["vehicles"]}
    assert vehicles["S1"]["rank"] == 1
    assert vehicles["S1"]["failure_rate_alone"] == pytest.approx((frame["delay_s:S1"] > limit).mean())
    assert vehicles["S2"]["failure_rate_alone"] == 0.0
    assert vehicles["S1"]["involvement"] == 1.0


def test_same_seed_same_rollouts_on_one_or_two_workers(client, hand):
    sc, plan = hand
    kw = dict(rollouts=700, speed_sd=0.05, delay_max=8.0, current="0.7,30", seed=11, chunk_size=100)
    two = swarmplan.robustness(plan, sc, client=client, **kw).to_frame()
    one = swarmplan.robustness(plan, sc, local_workers=1, **kw).to_frame()
    here = swarmplan.robustness(plan, sc, in_process=True, **kw).to_frame()
    pd.testing.assert_frame_equal(one, two)
    pd.testing.assert_frame_equal(here, two)
    other = swarmplan.robustness(plan, sc, in_process=True, **{**kw, "seed": 12}).to_frame()
    assert not np.allclose(other["delay_s:S1"], two["delay_s:S1"])


def test_same_seed_same_results_as_before(hand):
    """The numbers this seed gave since the samples were drawn in blocks of rollouts (so a
    refactoring that changes the samples or the checks shows here)."""
    sc, plan = hand
    res = swarmplan.robustness(plan, sc, rollouts=300, speed_sd=0.05, delay_max=8.0, current="0.7,30", seed=11,
                               chunk_size=100, in_process=True)
    frame = res.to_frame()
    assert res.probability == pytest.approx(0.6833333333333333, abs=1e-15)
    assert frame["delay_s:S1"].sum() == pytest.approx(1256.3287525265555, rel=1e-13)
    assert frame["speed_error:S2"].sum() == pytest.approx(-0.5787665820911467, rel=1e-12)
    assert frame["worst_collision_margin_m"].min() == pytest.approx(-98.50662076876206, rel=1e-12)
    assert res.tolerances[0]["delay_s"] == pytest.approx(5.85786419241971, rel=1e-12)


def test_a_rollouts_errors_depend_on_the_seed_and_its_index_alone(hand):
    # One Generator per chunk: chunk_size 100 and 250 drew other rollouts from one seed,
    # and 500 rollouts changed the delays of the first 300's last chunk.
    sc, plan = hand
    kw = dict(speed_sd=0.05, delay_max=8.0, current="0.7,30", seed=11, in_process=True)
    frames = [swarmplan.robustness(plan, sc, rollouts=r, chunk_size=c, **kw).to_frame().drop(columns="chunk")
              for r, c in ((300, 100), (300, 37), (300, 250), (500, 250))]
    for other in frames[1:3]:
        pd.testing.assert_frame_equal(other, frames[0])
    pd.testing.assert_frame_equal(frames[3].iloc[:300], frames[0])
    assert len(frames[3]) == 500 and not frames[3].iloc[300:].duplicated().any()


def test_a_speed_factor_at_or_below_zero_is_unflyable(hand):
    # The ground speed of -v would pass for that of +v: such a rollout cannot move.
    sc, plan = hand
    m = rb.mission(plan, sc)
    _, flyable, bad = rb.passing_times(m, np.array([[-0.5, 1.0], [1.0, 0.0], [1.0, 1.0]]), np.zeros((2, 2)))
    assert flyable.tolist() == [False, False, True] and bad.tolist() == [0, 1, -1]
    res = swarmplan.robustness(plan, sc, rollouts=400, speed_sd=1.0, delay_max=0.0, seed=3, in_process=True)
    stopped = (res.to_frame()[["speed_error:S1", "speed_error:S2"]] <= -1.0).any(axis=1)
    assert stopped.sum() > 0 and res.summary["probability"]["flyable"] == pytest.approx(1.0 - stopped.mean())


def test_the_delay_search_reaches_the_arrivals_of_the_vehicles_dynamics():
    # With the vehicles' dynamics a boat takes longer than length / speed; a delay is
    # searched until every other one has arrived as planned.
    sc, plan = crossing()
    sc["timing"] = "dynamics"
    m = rb.mission(plan, swarmplan.load_scenario(sc))
    travel = m.planned_times[m.off[1:] - 1]
    assert np.all(travel > m.length / m.speed + 1.0)
    from swarmplan.robustness.certified import delay_cap

    for p in range(m.n):
        assert delay_cap(m, p) >= float(np.max(np.delete(m.departure + travel, p)) - m.departure[p]) - 1e-9
        assert delay_cap(m, p) >= travel[p] - 1e-9


# -- an independent simulation ------------------------------------------------------------


def _heading_speed(u: np.ndarray, v: float, w: np.ndarray) -> float:
    """Ground speed along unit track u of a vehicle of speed v in flow w, found by solving
    for the heading psi with (v cos psi, v sin psi) + w parallel to u (not the kernel's
    closed form)."""
    track = math.atan2(u[1], u[0])

    def cross(psi):
        g = v * np.array([math.cos(psi), math.sin(psi)]) + w
        return u[0] * g[1] - u[1] * g[0]

    psi = brentq(cross, track - math.pi / 2 + 1e-12, track + math.pi / 2 - 1e-12)
    g = v * np.array([math.cos(psi), math.sin(psi)]) + w
    return float(g @ u)


def _positions(path: np.ndarray, v: float, w: np.ndarray, depart: float, t: np.ndarray) -> np.ndarray:
    legs = np.diff(path, axis=0)
    length = np.hypot(*legs.T)
    ground = np.array([_heading_speed(leg / L, v, w) for leg, L in zip(legs, length)])
    stamps = depart + np.concatenate([[0.0], np.cumsum(length / ground)])
    return np.stack([np.interp(t, stamps, path[:, 0]), np.interp(t, stamps, path[:, 1])], axis=-1)


def test_closest_approach_agrees_with_an_independent_simulation():
    """Two boats on bent routes crossing twice, a current, speed errors and delays: the
    rollout kernel's closest approach against positions every 2 ms."""
    paths = {"A": [[0, 0], [900, 300], [1500, -200], [2400, 100]],
             "B": [[1200, -900], [1000, 200], [1300, 700], [700, 1300]]}
    sc = open_water([platform("A", "sea", paths["A"][0], paths["A"][-1], speed=9.0, waypoints=2),
                     platform("B", "sea", paths["B"][0], paths["B"][-1], speed=7.0, waypoints=2)],
                    ranges={"sea-sea": 2500})
    plan = {"platforms": [{"id": k, "path": v} for k, v in paths.items()]}
    m = rb.mission(plan, sc)
    rng = np.random.default_rng(4)
    errors = rb.ErrorModel(current=rb.Flow(1.5, 200.0))
    w = errors.current.vector()
    for _ in range(6):
        factor = 1.0 + rng.normal(0.0, 0.05, size=(1, 2))
        delay = rng.uniform(0.0, 30.0, size=(1, 2))
        out = rb.simulate(m, factor, delay, errors.flows(m.surface))
        t = np.arange(0.0, 700.0, 0.002)
        pos = [_positions(np.asarray(paths[k], float), m.speed[i] * factor[0, i], w, m.departure[i] + delay[0, i], t)
               for i, k in enumerate(("A", "B"))]
        d = np.hypot(*(pos[0] - pos[1]).T)
        grid_min, grid_max = d.min(), d.max()
        kernel_min = out.collision[0, 0] + SAFE
        kernel_max = m.reach[0] - out.link[0, 0]
        # the grid misses the true minimum by at most (relative speed) x (half a step)
        assert grid_min - 20.0 * 0.001 - 1e-9 <= kernel_min <= grid_min + 1e-9
        assert kernel_max == pytest.approx(grid_max, abs=1e-6)
        assert out.tmin[0, 0] == pytest.approx(t[np.argmin(d)], abs=0.01)


def test_flown_paths_as_planned_agree_with_check():
    """Flyable mode: the re-timed flown paths (turn arcs in pieces) at no error give
    exactly the pair distances ``swarmplan check`` reports."""
    paths = {"A": [[0, 0], [900, 300], [1500, -200], [2400, 100]],
             "B": [[1200, -900], [1000, 200], [1300, 700], [700, 1300]]}
    sc = open_water([platform("A", "sea", paths["A"][0], paths["A"][-1], speed=9.0, waypoints=2),
                     platform("B", "sea", paths["B"][0], paths["B"][-1], speed=7.0, waypoints=2)],
                    ranges={"sea-sea": 2500})
    plan = {"constraint_mode": "flyable", "platforms": [{"id": k, "path": v} for k, v in paths.items()]}
    m = rb.mission(plan, sc)
    assert m.constraint_mode == "flyable" and len(m.pts) > 20  # the arcs are there
    out = rb.simulate(m, np.ones((1, 2)), np.zeros((1, 2)))
    pair = swarmplan.check(sc, plan).pairs[0]
    assert out.collision[0, 0] + m.safe[0] == pytest.approx(pair["min_distance_m"], abs=1e-9)
    assert m.reach[0] - out.link[0, 0] == pytest.approx(pair["max_distance_m"], abs=1e-9)
    assert m.safe[0] == SAFE + 2 * 0.5  # the arc tolerance, as check applies it


# -- the command line and the files ----------------------------------------------------------


def test_result_files(tmp_path, client, hand):
    sc, plan = hand
    res = swarmplan.robustness(plan, sc, rollouts=300, client=client, wind="3,10")
    written = res.write(tmp_path / "out")
    assert sorted(p.name for p in written) == sorted(rb.OUTPUT_FILES)
    data = json.loads((tmp_path / "out" / "robustness.json").read_text())
    assert data["probability"] == res.summary["probability"]
    assert data["model"]["wind"] == {"speed_mps": 3.0, "toward_deg": 10.0}
    assert data["tolerances"]["vehicles"][0]["id"] == "S1"
    table = pd.read_parquet(tmp_path / "out" / "rollouts.parquet")
    pd.testing.assert_frame_equal(table, res.to_frame())
    assert (tmp_path / "out" / "robustness.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not [p for p in (tmp_path / "out").iterdir() if p.name.startswith(".")]  # no temporary left


def _write(tmp_path, sc, plan):
    (tmp_path / "sc.json").write_text(json.dumps(sc))
    (tmp_path / "plan.json").write_text(json.dumps(plan))
    return tmp_path / "sc.json", tmp_path / "plan.json"


@pytest.mark.parametrize("args, needle", [
    (["--speed-sd", "-0.1"], "--speed-sd: must be >= 0"),
    (["--delay-max", "-1"], "--delay-max: must be >= 0"),
    (["--current", "0.5"], "--current: expected SPEED,DIRECTION"),
    (["--wind", "x,90"], "--wind: expected SPEED,DIRECTION"),
    (["--current", "-2,90"], "--current: speed must be >= 0"),
    (["--rollouts", "0"], "--rollouts: must be"),
    (["--local-workers", "0"], "--local-workers: must be at least 1"),
    (["--seed", "-1"], "--seed: must be a whole number >= 0"),
])
def test_cli_bad_values(cli, tmp_path, args, needle):
    s, p = _write(tmp_path, *crossing())
    res = cli("robustness", p, "--scenario", s, "-o", tmp_path / "out", "-q", *args)
    assert res.returncode == 2, (res.stdout, res.stderr)
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], res.stderr
    assert not (tmp_path / "out").exists()


def test_cli_robustness_and_check_tolerances(cli, tmp_path, client):
    """The command against a running scheduler (the fixture's cluster, by address)."""
    s, p = _write(tmp_path, *crossing())
    res = cli("robustness", p, "--scenario", s, "-o", tmp_path / "out", "--rollouts", "400", "--speed-sd", "0",
              "--scheduler", client.scheduler.address, "--seed", "3", "-q")
    assert res.returncode == 0, res.stderr
    assert "P(all hold)" in res.stdout and "S1" in res.stdout
    data = json.loads((tmp_path / "out" / "robustness.json").read_text())
    assert data["model"]["rollouts"] == 400 and data["run"]["ran_on"].startswith("dask: 2 workers")
    assert len(pd.read_parquet(tmp_path / "out" / "rollouts.parquet")) == 400
    plain = cli("check", s, p)
    with_tol = cli("check", s, p, "--tolerances")
    assert plain.returncode == with_tol.returncode == 0
    assert with_tol.stdout.startswith(plain.stdout)
    assert "Exact tolerances" in with_tol.stdout and "5.858" in with_tol.stdout
    assert "Exact tolerances" not in plain.stdout


def test_cli_robustness_with_its_progress_bar(cli, tmp_path, client):
    """Without -q the rollouts bar is drawn on stderr and the command still ends with its summary."""
    s, p = _write(tmp_path, *crossing())
    res = cli("robustness", p, "--scenario", s, "-o", tmp_path / "out", "--rollouts", "100",
              "--scheduler", client.scheduler.address)
    assert res.returncode == 0, res.stderr
    assert "Traceback" not in res.stderr and "rollouts" in res.stderr
    assert "P(all hold)" in res.stdout and (tmp_path / "out" / "robustness.json").is_file()


# -- the plan's execution envelope ------------------------------------------------------


@pytest.fixture(scope="module")
def envelope_plan():
    """The built-in lake planned for the default envelope (10 s, +-5 %)."""
    return swarmplan.plan(None, seed=1)


def test_rollouts_inside_the_plans_envelope_never_fail(envelope_plan):
    assert envelope_plan.feasible and envelope_plan.envelope == (10.0, 5.0)
    # Errors that leave the envelope often enough to matter: delays up to 15 s (the plan
    # holds 15.4 s alone), speed sd 3 % (it holds +-6.26 % alone).
    res = swarmplan.robustness(envelope_plan, None, rollouts=2000, speed_sd=0.03, delay_max=15.0, in_process=True)
    env = res.summary["envelope"]
    frame = res.to_frame()
    inside = frame["inside_envelope"].to_numpy()
    assert env["rollouts_inside"] == inside.sum() > 20
    assert env["inside_failed"] == 0 and frame["holds"][inside].all()
    # the count is not vacuous: outside the envelope some rollouts fail
    assert not frame["holds"][~inside].all()
    # inside means every delay <= 10 s and every speed error within 5 % (no flow)
    ids = [p["id"] for p in envelope_plan.platforms]
    delays = frame[[f"delay_s:{i}" for i in ids]].to_numpy()
    speeds = frame[[f"speed_error:{i}" for i in ids]].to_numpy()
    assert np.array_equal(inside, (delays <= 10.0).all(axis=1) & (np.abs(speeds) <= 0.05).all(axis=1))


def test_a_plan_checked_without_its_envelope_fails_inside_it(envelope_plan):
    # The knife-edge plan (no envelope) holds as scheduled, but rollouts inside a 10 s,
    # 3 % envelope that it was never checked for do fail.
    knife = swarmplan.plan(None, seed=1, tolerance=(0, 0))
    assert knife.feasible and knife.envelope == (0.0, 0.0)
    assert not swarmplan.check(None, knife, tolerance=(10, 3)).feasible
    as_if = knife.to_dict() | {"tolerance": {"delay_s": 10.0, "speed_pct": 3.0}}
    res = swarmplan.robustness(as_if, None, rollouts=1000, speed_sd=0.03, delay_max=10.0, in_process=True)
    assert res.summary["envelope"]["inside_failed"] > 0


def test_the_figure_counts_unflyable_rollouts_as_the_summary_does(hand):
    # A 9.8 m/s current across 10 m/s boats: some rollouts cannot be flown. The summary
    # counts them as failing every pair; the figure's share left them out.
    from swarmplan.report.robustness import robustness_figure

    sc, plan = hand
    res = swarmplan.robustness(plan, sc, rollouts=200, speed_sd=0.05, current="9.8,0", in_process=True)
    p, unflyable = res.summary["probability"], res.summary["unflyable"]["rollouts"]
    assert 0 < unflyable < 200 and p["collision"] <= p["flyable"] < 1.0
    titles = [ax.get_title() for ax in robustness_figure(res).axes[:2]]
    assert f"fails in {100 * (1 - p['collision']):.1f} %, {unflyable} unflyable among them" in titles[0]
    assert f"fails in {100 * (1 - p['communication']):.1f} %, {unflyable} unflyable among them" in titles[1]
    assert "flyable rollouts" in res.summary["worst_margin_m"]["over"]


def test_a_failed_write_leaves_the_folder_as_it_was(tmp_path, hand, monkeypatch):
    sc, plan = hand
    res = swarmplan.robustness(plan, sc, rollouts=50, in_process=True)
    out = tmp_path / "out"
    out.mkdir()
    (out / "robustness.json").write_text("old")

    def broken(result):
        raise RuntimeError("no figure")

    monkeypatch.setattr("swarmplan.report.robustness.robustness_figure", broken)
    with pytest.raises(RuntimeError, match="no figure"):
        res.write(out)
    assert sorted(p.name for p in out.iterdir()) == ["robustness.json"]  # no new file, no temporary
    assert (out / "robustness.json").read_text() == "old"


def test_a_scenario_other_than_the_plans_own_is_refused(lake_plan):
    # --scenario was checked for ids, starts and finishes only: other fences or limits
    # were rolled out as if the plan had been made for them.
    sc = swarmplan.load_scenario(None).to_dict()
    sc["platforms"][0]["safety_radius_m"] += 1.0
    with pytest.raises(swarmplan.ScenarioError,
                       match=r"^--scenario: scenario 'paper-lake' is not the scenario this plan was made for"):
        swarmplan.robustness(lake_plan, sc, rollouts=4, in_process=True)
    same = swarmplan.robustness(lake_plan, swarmplan.load_scenario(None), rollouts=4, in_process=True)
    assert same.summary["model"]["rollouts"] == 4


def test_the_files_are_never_written_over_the_runs_own_inputs(tmp_path, hand):
    # The command checked its inputs before the rollouts, the write itself never.
    sc, plan = hand
    res = swarmplan.robustness(plan, sc, rollouts=20, in_process=True)
    out = tmp_path / "out"
    out.mkdir()
    kept = out / "robustness.json"
    kept.write_text("the scenario, say")
    with pytest.raises(swarmplan.ScenarioError, match=r"robustness\.json.*input"):
        res.write(out, inputs=[kept])
    assert kept.read_text() == "the scenario, say" and sorted(p.name for p in out.iterdir()) == ["robustness.json"]


#: ``swarmplan robustness`` with a Ctrl-C as its local cluster starts: the SIGINT goes to
#: the whole process group (as a terminal's does) right after the first worker process
#: is spawned, while it is still importing.
_CTRL_C_AT_START = """
import multiprocessing.process, os, signal, sys
signal.signal(signal.SIGINT, signal.default_int_handler)  # as in a terminal, even if the tests run without one
real = multiprocessing.process.BaseProcess.start
def start(self):
    real(self)
    if not getattr(start, "done", False):
        start.done = True
        os.killpg(os.getpgid(0), signal.SIGINT)
multiprocessing.process.BaseProcess.start = start
sys.argv = ["swarmplan", *sys.argv[1:]]
from swarmplan.__main__ import main
main()
"""


def test_ctrl_c_while_the_cluster_starts_is_one_line(tmp_path):
    s, p = _write(tmp_path, *crossing())
    res = subprocess.run([sys.executable, "-c", _CTRL_C_AT_START, "robustness", str(p), "--scenario", str(s),
                          "-o", str(tmp_path / "out"), "--rollouts", "100", "--local-workers", "2", "-q"],
                         capture_output=True, text=True, timeout=300, start_new_session=True)
    assert res.returncode == 130, res.stderr
    assert res.stderr.strip().splitlines() == ["interrupted: nothing written"], res.stderr
    assert not (tmp_path / "out").exists()
