"""Planning swarms: sub-problems, conflict groups, the decomposed search, structural checks."""

from __future__ import annotations

import copy
import dataclasses
import importlib.util
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import builders
import reference
import swarmplan
from swarmplan.decompose import Conflicts, conflicts
from swarmplan.layers import assign_layers
from swarmplan.problem import Problem
from swarmplan.seeding import seed_population

_PATH = Path(__file__).parents[1] / "benchmarks" / "scale_scenarios.py"
_spec = importlib.util.spec_from_file_location("scale_scenarios", _PATH)
scale_scenarios = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(scale_scenarios)


@pytest.fixture(scope="module")
def swarm24():
    return swarmplan.load_scenario(scale_scenarios.make_swarm(24, 2))


@pytest.mark.parametrize("mode", ["polyline", "flyable"])
@pytest.mark.parametrize("window", [None, 0.05])
def test_sub_problem_measures_what_the_whole_problem_does(swarm24, mode, window):
    problem = Problem(swarm24, constraint_mode=mode, clearance_m=0.01)
    rng = np.random.default_rng(3)
    x = seed_population(problem, 1, rng)[0]
    lengths = problem.evaluate(x[None]).raw.length[0]
    group = [1, 5, 17]
    tb = problem.tables
    genes = np.concatenate([np.arange(tb.gene_off[k], tb.gene_off[k] + 2 * tb.n_wp[k]) for k in group])
    lower = upper = None
    if window:
        half = window * 40000.0
        lower, upper = np.maximum(problem.lower[genes], x[genes] - half), np.minimum(problem.upper[genes],
                                                                                     x[genes] + half)
    sub = problem.restrict(group, x, lengths, lower, upper)
    lo, hi = sub.lower, sub.upper
    Xs = np.vstack([x[genes], lo + rng.random((12, sub.dim)) * (hi - lo)])
    ev_sub = sub.evaluate(Xs)
    ev_full = problem.evaluate(sub.full(Xs), exact=True)
    np.testing.assert_allclose(ev_sub.att, ev_full.att, rtol=1e-12)
    np.testing.assert_array_equal(ev_sub.pair_collision, ev_full.pair_collision[:, sub.pairs])
    np.testing.assert_array_equal(ev_sub.pair_link, ev_full.pair_link[:, sub.pairs])
    local = np.searchsorted(sub.members, group)
    np.testing.assert_array_equal(ev_sub.raw.geofence[:, local], ev_full.raw.geofence[:, group])
    np.testing.assert_array_equal(ev_sub.raw.turning[:, local], ev_full.raw.turning[:, group])
    # Pairs of a free vehicle with a vehicle left out are provably clear for every candidate.
    free = np.zeros(len(swarm24.platforms), bool)
    free[group] = True
    touching = np.flatnonzero(free[tb.pair_i] | free[tb.pair_j])
    left_out = np.setdiff1d(touching, sub.pairs)
    assert (ev_full.pair_collision[:, left_out] == 0).all() and (ev_full.pair_link[:, left_out] == 0).all()


@pytest.fixture(scope="module")
def strait64():
    return swarmplan.load_scenario(scale_scenarios.make_strait(64, 1))


@pytest.mark.parametrize("kw, layered", [({}, False), ({"tolerance": (10, 5)}, False),
                                         ({"time_check": "discrete"}, False),
                                         ({"constraint_mode": "flyable"}, False), ({}, True),
                                         ({"window": 120.0}, False), ({"window": 120.0, "tolerance": (10, 5)}, False)])
def test_a_crowded_sub_problem_measures_only_whom_it_can_meet_and_the_same_verdicts(strait64, kw, layered):
    """With many held vehicles a sub-problem measures, per candidate, only those its time
    boxes do not prove clear (everyone crosses everyone here: every path box meets every
    other).  What it measures, and every verdict, is what the whole problem measures
    (with an arrival window too: every vehicle, free or held, with a hold of its own)."""
    sc = strait64
    kw = dict(kw)
    window = kw.pop("window", 0.0)
    if layered:
        sc = assign_layers(swarmplan.load_scenario(
            scale_scenarios.with_layers(scale_scenarios.make_strait(64, 1), [60, 90, 120])))
    if window:
        sc = sc.model_copy(update={"arrival_window_s": window})
    problem = Problem(sc, clearance_m=0.01, **kw)
    rng = np.random.default_rng(5)
    x = seed_population(problem, 1, rng, jitter=0.0)[0]
    if window:
        x[problem.tables.hold_off:] = rng.uniform(0.0, window, len(sc.platforms))
    lengths = problem.evaluate(x[None]).raw.length[0]
    for group in ([3], [10, 40], [63]):
        genes = problem.genes(group)
        half = 0.06 * problem.gene_scale(lengths)[genes]
        lower = np.maximum(problem.lower[genes], x[genes] - half)
        upper = np.minimum(problem.upper[genes], x[genes] + half)
        sub = problem.restrict(group, x, lengths, lower, upper)
        assert sub._sweep is not None and len(sub.members) == 64
        Xs = np.vstack([x[genes], lower + rng.random((24, sub.dim)) * (upper - lower)])
        ev_sub = sub.evaluate(Xs)
        every = copy.copy(sub)
        every._sweep = None  # the same sub-problem measuring every member
        ev_every = every.evaluate(Xs)
        ev_full = problem.evaluate(sub.full(Xs), exact=True)
        assert (ev_every.pair_collision > 0).any()  # candidates that do meet somebody
        np.testing.assert_array_equal(ev_sub.feasible, ev_every.feasible)
        np.testing.assert_array_equal(ev_sub.att, ev_every.att)
        np.testing.assert_allclose(ev_sub.cv, ev_every.cv, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(ev_sub.att, ev_full.att, rtol=1e-12)
        np.testing.assert_allclose(ev_sub.pair_collision, ev_full.pair_collision[:, sub.pairs], atol=1e-9)
        np.testing.assert_allclose(ev_sub.pair_link, ev_full.pair_link[:, sub.pairs], atol=1e-9)
        local = np.searchsorted(sub.members, group)
        np.testing.assert_array_equal(ev_sub.raw.geofence[:, local], ev_full.raw.geofence[:, group])
        np.testing.assert_array_equal(ev_sub.raw.length, ev_full.raw.length[:, sub.members])
        # Most pairs were not measured at all (no distance), and those were clear.
        unmeasured = np.isinf(ev_sub.raw.dmin)
        assert unmeasured.mean() > 0.25, unmeasured.mean()
        assert (ev_full.pair_collision[:, sub.pairs][unmeasured] == 0).all()
        assert (ev_full.pair_link[:, sub.pairs][unmeasured] == 0).all()
        # Measuring every member (the reports' way) gives the same verdicts.
        exact = sub.evaluate(Xs, exact=True)
        assert not np.isinf(exact.raw.dmin).any()
        np.testing.assert_allclose(exact.cv, ev_sub.cv, rtol=1e-12, atol=1e-9)


def test_a_free_vehicle_that_becomes_the_slowest_is_measured_whole(strait64):
    """The time boxes put the common arrival at the longest travel time; a candidate
    slower than that leaves the frame, and its population is measured with every member."""
    problem = Problem(strait64)
    x = seed_population(problem, 1, np.random.default_rng(1), jitter=0.0)[0]
    lengths = problem.evaluate(x[None]).raw.length[0]
    tb = problem.tables
    k = int(np.argmax(lengths / tb.speed))  # the slowest vehicle
    sub = problem.restrict([k], x, lengths)
    detour = x[sub.genes].copy()
    detour[1::2] = problem.upper[sub.genes][1::2]  # every waypoint at the north edge: a long way round
    Xs = np.vstack([x[sub.genes], detour])
    assert sub._sweep.measure(sub, Xs, sub.full(Xs)[:, sub._member_genes]) is None
    ev, full = sub.evaluate(Xs), problem.evaluate(sub.full(Xs), exact=True)
    assert not np.isinf(ev.raw.dmin).any()
    np.testing.assert_allclose(ev.pair_collision, full.pair_collision[:, sub.pairs], atol=1e-9)
    np.testing.assert_allclose(ev.pair_link, full.pair_link[:, sub.pairs], atol=1e-9)
    np.testing.assert_allclose(ev.att, full.att, rtol=1e-12)
    assert sub.evaluate(Xs[:1]).raw.dmin.size and np.isinf(sub.evaluate(Xs[:1]).raw.dmin).any()  # alone: swept


def test_a_sub_problem_times_each_member_with_its_own_dynamics():
    """Under the dynamics timing each platform's speed profile is its own; a sub-problem
    that leaves a platform out must not time the others with a neighbour's profile."""
    plats = [builders.platform("S1", "sea", (0, -3000), (4000, -3000), speed=8.0),
             builders.platform("S2", "sea", (0, 3000), (4000, 3000), speed=8.0),
             builders.platform("S3", "sea", (0, 0), (4000, 0), speed=8.0, waypoints=2)]
    plats[0]["dynamics"] = {"accel_mps2": 0.05, "decel_mps2": 0.05}  # S1 much slower to speed up
    raw = builders.open_water(plats)
    raw["timing"] = "dynamics"
    sc = swarmplan.load_scenario(raw)
    problem = Problem(sc)
    x = seed_population(problem, 1, np.random.default_rng(2), jitter=0.0)[0]
    lengths = problem.evaluate(x[None]).raw.length[0]
    ignore = np.array([True, False, False])  # S1 not placed yet: S2 and S3 are the members
    sub = problem.restrict([2], x, lengths, ignore=ignore)
    assert list(sub.members) == [1, 2]
    ev = sub.evaluate(x[sub.genes][None])
    whole = problem.evaluate(x[None])
    np.testing.assert_allclose(ev.travel_time[0], whole.travel_time[0, [1, 2]], rtol=1e-12)


def test_vehicles_out_of_reach_are_left_out_and_still_count_in_time():
    from builders import open_water, platform

    lanes = [platform(f"S{k}", "sea", [0, 20000 * (k // 2) + 300 * (k % 2)], [10000 + 5000 * k, 20000 * (k // 2)],
                      waypoints=1) for k in range(6)]
    sc = swarmplan.load_scenario(open_water(lanes, ranges={"sea-sea": 100000}))
    problem = Problem(sc)
    x = problem.encode([np.linspace(p.start, p.finish, 3) for p in sc.platforms])
    lengths = problem.evaluate(x[None]).raw.length[0]
    sub = problem.restrict([0, 1], x, lengths, x[:4] - 1000, x[:4] + 1000)
    assert sub.members.tolist() == [0, 1]  # the other lanes are beyond reach: never near, always in range
    assert sub.tables.t_floor == pytest.approx(lengths[5] / sc.platforms[5].speed_mps)  # the slowest, left out
    Xs = x[:4] + np.random.default_rng(0).uniform(-1000, 1000, (6, 4))
    ev, full = sub.evaluate(Xs), problem.evaluate(sub.full(Xs), exact=True)
    np.testing.assert_allclose(ev.att, full.att, rtol=1e-12)
    np.testing.assert_array_equal(ev.pair_link, full.pair_link[:, sub.pairs])
    near = problem.restrict([0, 1], x, lengths, x[:4] - 1000, x[:4] + 1000)
    assert near.members.tolist() == [0, 1]
    wide = problem.restrict([0, 1], x, lengths)  # the whole box: every lane within reach
    assert wide.members.tolist() == list(range(6))


def test_conflict_groups_respect_the_limit_and_put_the_worst_first():
    pair_i, pair_j = np.triu_indices(8, k=1)
    pair = np.zeros(len(pair_i))

    def q(i, j):
        return int(np.flatnonzero((pair_i == i) & (pair_j == j))[0])

    pair[q(0, 1)] = 5.0
    pair[q(1, 2)] = 1.0
    pair[q(2, 3)] = 1.0
    pair[q(6, 7)] = 50.0
    own = np.zeros(8)
    own[4] = 2.0
    c = Conflicts(own=own, pair=pair, pair_i=pair_i, pair_j=pair_j)
    assert c.count == 5 and c.vehicles().tolist() == [0, 1, 2, 3, 4, 6, 7]
    assert c.groups(limit=3) == [[6, 7], [0, 1, 2], [4]]  # (2, 3) would make a group of 4: next round
    assert c.groups(limit=6) == [[6, 7], [0, 1, 2, 3], [4]]


def test_decomposed_plan_is_feasible_near_the_bound_and_independently_checked(swarm24, tmp_path):
    # the schedule as planned (this dense crossing is not feasible under the default envelope)
    p = swarmplan.plan(swarm24, algorithm="decompose", seed=1, tolerance=(0, 0))
    assert p.feasible and p.solver["algorithm"] == "decompose" and p.solver["conflicts_left"] == 0
    assert p.bound["gap_pct"] < 1.0
    problem = Problem(swarm24)
    x = problem.encode(p.paths)
    assert reference.evaluate(swarm24, x, "continuous").feasible  # the loop-based evaluator agrees
    p.write(tmp_path / "p.json")
    assert swarmplan.check(swarm24, tmp_path / "p.json").feasible
    again = swarmplan.plan(swarm24, algorithm="decompose", seed=1, tolerance=(0, 0))
    assert again.paths[0].tolist() == p.paths[0].tolist() and again.att_s == p.att_s  # deterministic


def test_decomposition_repairs_a_link_conflict():
    """Two boats whose shortest paths pass either side of an island lose their link in the
    middle (3 km apart, range 2.5 km): the decomposed search must see that conflict and
    repair it (one boat goes round the same side), not polish a plan that never saw it."""
    from builders import open_water, platform

    island = {"type": "polygon", "points": [[3500, -1500], [6500, -1500], [6500, 1500], [3500, 1500]]}
    boats = [platform("N", "sea", [0, 150], [10000, 150], waypoints=2),
             platform("S", "sea", [0, -150], [10000, -150], waypoints=2)]
    sc = swarmplan.load_scenario(open_water(boats, keep_out=[island], ranges={"sea-sea": 2500}))
    problem = Problem(sc)
    start = problem.encode(swarmplan.bound.lower_bound(sc).paths)  # where the decomposition starts
    ev = problem.evaluate(start[None])
    assert ev.pair_link[0, 0] >= 400 and ev.pair_collision[0, 0] == 0
    assert conflicts(problem, start).pair[0] == ev.pair_link[0, 0]  # listed as a conflict
    p = swarmplan.plan(sc, algorithm="decompose", seed=1, tolerance=(0, 0))
    assert p.feasible and p.solver["conflicts_left"] == 0 and p.solver["repairs"] >= 1
    assert p.bound["gap_pct"] < 3.0  # repaired near the bound (a polish that never saw the link: 14 %)
    assert _independently_feasible(sc, p)
    # both boats pass the island on the same side
    north = [np.asarray(path)[1:-1, 1].mean() > 0 for path in p.paths]
    assert north[0] == north[1]


def test_auto_decomposes_large_swarms_and_keeps_joint_search_for_small_ones(swarm24):
    small = swarmplan.load_scenario(None)
    assert swarmplan.options.PlanOptions.of(algorithm="auto").resolve(small).algorithm == "lshade"
    assert swarmplan.options.PlanOptions.of().resolve(swarm24).algorithm == "decompose"


def test_auto_tries_decompose_when_the_joint_search_ends_infeasible(monkeypatch):
    """A joint search that ends with nothing feasible (here: one that returns its start,
    the shortest paths, which lose the link round the island) is followed by the
    decomposed search; the better plan is kept and the plan says what happened.  A
    solver asked for by name is not second-guessed."""
    from builders import open_water, platform
    from swarmplan import planner
    from swarmplan.solvers import SolverResult

    island = {"type": "polygon", "points": [[3500, -1500], [6500, -1500], [6500, 1500], [3500, 1500]]}
    boats = [platform("N", "sea", [0, 150], [10000, 150], waypoints=2),
             platform("S", "sea", [0, -150], [10000, -150], waypoints=2)]
    sc = swarmplan.load_scenario(open_water(boats, keep_out=[island], ranges={"sea-sea": 2500}))

    def no_search(problem, opts, rng, paths, progress):
        x = seed_population(problem, 1, rng, paths=paths)[0]
        cv = float(problem.evaluate(x[None]).cv[0])
        assert cv > 0  # the start is infeasible
        return SolverResult(x=x, fun=np.nan, cv=cv, nfev=1, nit=0, success=False, message="no search",
                            interrupted=False, stop="budget"), {}, 0.0, False

    monkeypatch.setattr(planner, "_search", no_search)
    p = swarmplan.plan(sc, seed=1)
    assert p.feasible and p.solver["algorithm"] == "decompose" and p.solver["asked"] == "auto"
    fb = p.solver["fallback"]
    assert fb["kept"] == "decompose" and fb["joint"] == {"algorithm": "lshade", "evaluations": 1, "wall_s": 0.0,
                                                         "message": "no search"}
    assert fb["decompose"]["evaluations"] == p.solver["evaluations"] and fb["decompose"]["message"] == "no conflict left"
    assert _independently_feasible(sc, p)
    named = swarmplan.plan(sc, seed=1, algorithm="lshade")
    assert not named.feasible and "fallback" not in named.solver


def test_auto_refines_a_feasible_joint_plan_within_its_budget():
    """The built-in lake: the joint search ends feasible, then the decomposition's polish
    and priority swaps, and a joint search around their result, shorten its plan within
    the budget left, and the plan says so.
    The same search asked for by name is not refined: it ends where auto started."""
    p = swarmplan.plan(None, seed=1)
    rf = p.solver["refined"]
    assert p.feasible and p.solver["algorithm"] == "lshade" and rf["swapped"] + rf["polished"] >= 1
    assert rf["att_after_s"] == pytest.approx(p.att_s) and rf["att_after_s"] < rf["att_before_s"] - 1.0
    assert rf["searched"] >= 1  # a joint search around the polished plan shortened it further
    assert rf["evaluations"] > 0 and p.solver["evaluations"] <= p.solver["max_evaluations"]
    named = swarmplan.plan(None, seed=1, algorithm="lshade")
    assert "refined" not in named.solver and named.att_s == pytest.approx(rf["att_before_s"])
    assert p.solver["evaluations"] == named.solver["evaluations"] + rf["evaluations"]


def test_structural_infeasibility_is_reported_at_once_with_the_pair(tmp_path):
    data = scale_scenarios.make_swarm(64, 1, structural_break=True)
    t0 = time.perf_counter()
    p = swarmplan.plan(data)
    assert time.perf_counter() - t0 < 5.0  # no search (well under a second once compiled)
    assert not p.feasible and p.solver["evaluations"] == 0
    first = p.failures[0]
    assert first["structural"] and first["constraint"] == "communication" and "A001" in first["platforms"]
    assert first["distance_m"] > first["range_m"]
    assert "start points" in first["message"]
    path = tmp_path / "s.json"
    path.write_text(__import__("json").dumps(data))
    run = subprocess.run([sys.executable, "-m", "swarmplan.cli", "plan", str(path), "-q", "-o",
                          str(tmp_path / "p.json")], capture_output=True, text=True)
    assert run.returncode == 1 and "start points" in run.stdout and "A001-" in run.stdout


def test_large_swarm_plans_list_only_pairs_near_a_limit():
    from swarmplan.plan import PAIRS_LISTED_MAX, Plan, build_plan

    sc = swarmplan.load_scenario(scale_scenarios.make_swarm(PAIRS_LISTED_MAX + 8, 1))
    problem = Problem(sc)
    x = seed_population(problem, 1, np.random.default_rng(0))[0]
    plan = build_plan(problem, x)
    n_pairs = len(problem.pairs)
    assert plan.pairs_listed == "near limits" and 0 < len(plan.pairs) < n_pairs / 4
    ev = problem.evaluate(x[None], exact=True)
    failing = {tuple(f["platforms"]) for f in plan.failures if f["constraint"] in ("collision", "communication")}
    listed = {tuple(p["between"]) for p in plan.pairs}
    assert failing <= listed  # a failing pair is always listed
    for p in plan.pairs:
        near_sep = p["safe_distance_m"] is not None and p["min_distance_m"] < 2 * p["safe_distance_m"]
        near_link = p["range_m"] is not None and p["max_distance_m"] > 0.8 * p["range_m"]
        assert near_sep or near_link
    assert np.isfinite(ev.raw.dmin).all()
    again = Plan.from_dict(plan.to_dict())
    assert again.pairs_listed == "near limits"


def _independently_feasible(sc, plan) -> bool:
    """tests/reference.py's loop-based check of a plan (the schedule as planned)."""
    return reference.evaluate(sc, Problem(sc).encode(plan.paths), "continuous").feasible


#: A sound split by two headlands that leave a 1.2 km strait between x = 4.5 and 5.5 km.
STRAIT = [[0, -5000], [4500, -5000], [4500, -600], [5500, -600], [5500, -5000], [10000, -5000],
          [10000, 5000], [5500, 5000], [5500, 600], [4500, 600], [4500, 5000], [0, 5000]]


@pytest.mark.parametrize("tolerance", [(0, 0), None])
def test_decomposition_repairs_a_collision_in_a_strait(tolerance):
    """Two boats swap sides through the strait: their shortest paths meet in its middle at
    the same moment (equal lengths and speeds, everybody arrives together). The search
    must move them apart inside the strait (by route or by timing), with the envelope
    (default) and without."""
    from builders import open_water, platform

    boats = [platform("N", "sea", [500, 3000], [9500, -3000], safety=150, waypoints=2),
             platform("S", "sea", [500, -3000], [9500, 3000], safety=150, waypoints=2)]
    sc = swarmplan.load_scenario(open_water(boats, keep_in={"type": "polygon", "points": STRAIT}))
    problem = Problem(sc)
    start = problem.encode([np.vstack([pl.start, swarmplan.seeding.fit_waypoints(p, pl.waypoints), pl.finish])
                            for p, pl in zip(swarmplan.seeding.seed_paths(sc), sc.platforms)])
    first = conflicts(problem, start)
    assert first.pair[0] > 0 and first.own.max() == 0  # a collision, nothing else
    kw = {} if tolerance is None else {"tolerance": tolerance}
    p = swarmplan.plan(sc, algorithm="decompose", seed=1, **kw)
    assert p.feasible and p.solver["conflicts_left"] == 0 and p.solver["given_up"] == []
    assert np.abs(problem.encode(p.paths) - start).max() > 10.0  # repaired, not the start
    assert _independently_feasible(sc, p)
    for path in p.paths:  # both still go through the strait
        path = np.asarray(path)
        assert (np.abs(path[:, 1])[(path[:, 0] > 4500) & (path[:, 0] < 5500)] < 600).all()


def test_a_stubborn_pair_is_given_up_and_reported_not_looped_on():
    """Two boats meet head-on in a channel narrower than their separation: no route or
    timing lets them pass (the starts and finishes are fine, so no structural check sees
    it). The search gives the pair up after GIVE_UP_TRIES failed repairs and says so,
    leaving most of its budget unspent."""
    from builders import open_water, platform
    from swarmplan.decompose import GIVE_UP_TRIES, RESTART_ROUNDS

    channel = {"type": "polygon", "points": [[0, -30], [6000, -30], [6000, 30], [0, 30]]}
    boats = [platform("E", "sea", [100, 0], [5900, 0], safety=50, waypoints=1),
             platform("W", "sea", [5900, 0], [100, 0], safety=50, waypoints=1)]
    sc = swarmplan.load_scenario(open_water(boats, keep_in=channel))
    cap = 100_000
    p = swarmplan.plan(sc, algorithm="decompose", seed=1, tolerance=(0, 0), max_evaluations=cap)
    assert not p.feasible and p.solver["conflicts_left"] == 1
    assert p.solver["given_up"] == [["E", "W"]]
    assert f"after {GIVE_UP_TRIES} failed repairs" in p.solver["message"]
    # nobody else constrains the pair, so its restarts cannot grow: RESTART_ROUNDS of them
    assert f"and {RESTART_ROUNDS} restart(s)" in p.solver["message"]
    assert p.solver["evaluations"] < cap / 4  # not the whole budget on one pair
    assert p.solver["stopped"] == "gave up"  # not "budget": most of it is left
    assert [f["platforms"] for f in p.failures] == [["E", "W"]]


def test_a_lone_vehicle_is_decomposed_without_a_pair():
    # Found by tests/test_plan_files_readable.py once auto fell back to decompose: one
    # boat, start = finish, too slow and too tight to turn in its box, has no pair, and
    # the sub-problem's broad phase indexed the empty pair table.
    sc = {"name": "lone", "time_step_s": 5.0,
          "domains": {"sea": {"keep_in": {"type": "polygon", "points": [[0, 0], [2000, 0], [2000, 2000], [0, 2000]]}}},
          "communication_range_m": {"sea-sea": None},
          "platforms": [{"id": "V0", "domain": "sea", "start": [50, 50], "finish": [50, 50], "speed_mps": 0.001,
                         "min_turn_radius_m": 1.0, "safety_radius_m": 5.0, "waypoints": 1}]}
    p = swarmplan.plan(sc, seed=1, algorithm="decompose", max_evaluations=2000)
    assert p.solver["algorithm"] == "decompose" and p.solver["evaluations"] > 0
    assert p.feasible == (p.solver["conflicts_left"] == 0)


def test_a_priority_swap_gives_a_detoured_vehicle_its_route_back():
    """K (5 m/s, 10 km north) and B (15 m/s, 30 km east) reach the crossing of their
    straight routes at the same moment (1000 s before everybody arrives).  A plan in which
    K goes 3 km out of its way is feasible but dear; the swap gives K its straight route
    back, moves B (which needs much less for the same seconds) and keeps that plan:
    feasible and faster."""
    from builders import open_water, platform
    from swarmplan import decompose
    from swarmplan.bound import lower_bound
    from swarmplan.options import PlanOptions

    boats = [platform("K", "sea", [0, -5000], [0, 5000], speed=5.0, waypoints=1),
             platform("B", "sea", [-15000, 0], [15000, 0], speed=15.0, waypoints=1)]
    sc = swarmplan.load_scenario(open_water(boats))
    problem = Problem(sc)
    straight = np.array([0.0, 0.0, 0.0, 0.0])
    assert conflicts(problem, straight).pair[0] > 0  # they meet
    detoured = np.array([3000.0, 0.0, 0.0, 0.0])
    before = conflicts(problem, detoured)
    assert before.count == 0
    shortest = lower_bound(sc).time_s

    def swap(x):
        lengths = problem.evaluate(x[None]).raw.length[0]
        ctx = decompose._Search(problem, PlanOptions.of(algorithm="decompose").resolve(sc).solver,
                                np.random.default_rng(1), np.repeat(lengths, 2), 0.75, 20_000, None, lambda: False)
        return decompose._swap(ctx, x.copy(), straight, shortest)

    x, kept, stopped = swap(detoured)
    after = conflicts(problem, x)
    assert kept == 1 and not stopped and after.count == 0
    assert x[:2].tolist() == [0.0, 0.0]  # K's own route back
    assert after.att < before.att - 50.0  # K's detour cost 166 s; B's timing costs a few
    assert reference.evaluate(sc, x, "continuous").feasible


def _head_on_in_a_channel(solver):
    """Two boats head-on in a channel narrower than their separation, both waypoints at
    its middle: (problem, x, its conflicts, a search context of 20,000 evaluations)."""
    from builders import open_water, platform
    from swarmplan import decompose

    channel = {"type": "polygon", "points": [[0, -30], [6000, -30], [6000, 30], [0, 30]]}
    head_on = [platform("E", "sea", [100, 0], [5900, 0], safety=50), platform("W", "sea", [5900, 0], [100, 0], safety=50)]
    problem = Problem(swarmplan.load_scenario(open_water(head_on, keep_in=channel)))
    x = np.array([3000.0, 0.0, 3000.0, 0.0])
    state = conflicts(problem, x)
    ctx = decompose._Search(problem, solver, np.random.default_rng(1), np.repeat(state.lengths, 2), 0.75, 20_000,
                            None, lambda: False)
    return problem, x, state, ctx


def test_a_placement_that_meets_the_end_of_the_budget_returns_unplaced():
    # Its first check spent the last evaluation: a repair of 0 evaluations was started,
    # and Termination(max_evaluations=0) raised, so a plan ended in a ValueError.
    from swarmplan import decompose
    from swarmplan.options import PlanOptions

    problem, x, state, ctx = _head_on_in_a_channel(None)
    ctx.solver = PlanOptions.of(algorithm="decompose").resolve(problem.scenario).solver
    ctx.nfev = ctx.cap - 1
    before = x.copy()
    placed, stop = decompose._place(ctx, x, 0, state.lengths.copy(), np.zeros(2, dtype=bool), "placing", 1, 0)
    assert (placed, stop) == (False, False) and ctx.left == 0
    np.testing.assert_array_equal(x, before)


def test_re_placing_moves_the_vehicles_in_the_way_and_keeps_the_one_they_block():
    """K (5 m/s, 10 km north) meets B1 and B2 (15 m/s, east) at the crossings of their
    straight routes at the same moments (1400 s and 600 s before everybody arrives): K is
    in two conflicts, each B in one.  Re-placing the group moves the Bs, fewest conflicts
    first, each against everybody; K then needs nothing and keeps its straight route."""
    from builders import open_water, platform
    from swarmplan import decompose
    from swarmplan.options import PlanOptions

    boats = [platform("K", "sea", [0, -5000], [0, 5000], speed=5.0, waypoints=1),
             platform("B1", "sea", [-9000, -2000], [21000, -2000], speed=15.0, waypoints=1),
             platform("B2", "sea", [-21000, 2000], [9000, 2000], speed=15.0, waypoints=1)]
    sc = swarmplan.load_scenario(open_water(boats))
    problem = Problem(sc)
    x = np.array([0.0, 0.0, 6000.0, -2000.0, -6000.0, 2000.0])  # each waypoint mid-route
    state = conflicts(problem, x)
    assert state.count == 2 and set(zip(state.pair_i[state.pair > 0], state.pair_j[state.pair > 0])) == {(0, 1), (0, 2)}
    ctx = decompose._Search(problem, PlanOptions.of(algorithm="decompose").resolve(sc).solver,
                            np.random.default_rng(1), np.repeat(state.lengths, 2), 0.75, 50_000, None, lambda: False)
    moved = x.copy()
    cv, stopped = decompose._replace(ctx, moved, [0, 1, 2], state)
    after = conflicts(problem, moved)
    assert cv == 0.0 and not stopped and after.count == 0
    assert moved[:2].tolist() == [0.0, 0.0]  # K kept its route
    assert np.abs(moved[2:] - x[2:]).max() > 1.0  # the Bs moved
    assert reference.evaluate(sc, moved, "continuous").feasible
    # A group it cannot clear (head-on in a channel narrower than their separation) keeps
    # the least violation found, and the violation returned is the plan's.
    problem2, x2, state2, ctx2 = _head_on_in_a_channel(ctx.solver)
    kept = x2.copy()
    cv2, _ = decompose._replace(ctx2, kept, [0, 1], state2)
    left = conflicts(problem2, kept)
    assert 0 < cv2 <= float(state2.pair.sum()) and cv2 == pytest.approx(float(left.pair.sum() + left.own.sum()))


def test_a_restart_replans_a_stuck_group_from_its_shortest_routes_and_keeps_only_a_better_plan():
    """A restart puts a given-up group (and whoever constrains it most) back on the
    shortest routes and places them one at a time in a random order: K's two meetings
    with B1 and B2 are cleared so.  A group that nothing clears (head-on in a channel
    narrower than the separation) keeps its conflict, with less violation if the restart
    found that, and a restart that does worse leaves the plan exactly as it was."""
    from builders import open_water, platform
    from swarmplan import decompose
    from swarmplan.options import PlanOptions

    boats = [platform("K", "sea", [0, -5000], [0, 5000], speed=5.0, waypoints=1),
             platform("B1", "sea", [-9000, -2000], [21000, -2000], speed=15.0, waypoints=1),
             platform("B2", "sea", [-21000, 2000], [9000, 2000], speed=15.0, waypoints=1)]
    sc = swarmplan.load_scenario(open_water(boats))
    problem = Problem(sc)
    solver = PlanOptions.of(algorithm="decompose").resolve(sc).solver
    x0 = np.array([0.0, 0.0, 6000.0, -2000.0, -6000.0, 2000.0])  # the straight routes
    stuck = np.array([0.0, 400.0, 6000.0, -2000.0, -6000.0, 2000.0])  # K a little off them: still both meetings
    state = conflicts(problem, stuck)
    assert state.count == 2
    ctx = decompose._Search(problem, solver, np.random.default_rng(4), np.repeat(state.lengths, 2), 0.75, 50_000,
                            None, lambda: False)
    x = stuck.copy()
    hood = decompose._grown(problem, x, [0, 1], 1, state.lengths)  # K, B1 and who constrains them: B2
    assert hood == [0, 1, 2]
    after, stopped = decompose._restart(ctx, x, x0, conflicts(problem, x0).lengths, hood, state)
    assert after is not None and after.count == 0 and not stopped
    assert conflicts(problem, x).count == 0 and reference.evaluate(sc, x, "continuous").feasible
    problem2, x2, state2, ctx2 = _head_on_in_a_channel(solver)
    moved = x2.copy()
    out, stopped = decompose._restart(ctx2, moved, x2, state2.lengths, [0, 1], state2)
    assert not stopped and out.count == 1 and out.pair.sum() < state2.pair.sum()  # less violation: kept
    np.testing.assert_array_equal(conflicts(problem2, moved).pair, out.pair)
    # Measured against a plan that had no conflict, the restart's is worse: nothing changes.
    clear = dataclasses.replace(state2, pair=np.zeros(1))
    kept = x2.copy()
    assert decompose._restart(ctx2, kept, x2, state2.lengths, [0, 1], clear) == (None, False)
    np.testing.assert_array_equal(kept, x2)


def test_the_broad_phase_is_used_where_it_pays_and_never_changes_a_verdict(swarm24):
    """Slab boxes pay under an envelope and with the discrete check; the exact check of a
    planned schedule is as cheap as them, so there it is off by default.  Whichever is
    used, every verdict and measured pair violation is the same."""
    x = seed_population(Problem(swarm24), 6, np.random.default_rng(3))
    for kw, broad in [({"tolerance": (0, 0)}, 0), ({"tolerance": (10, 5)}, 1), ({"time_check": "discrete"}, 1)]:
        chosen = Problem(swarm24, **kw)
        assert chosen.tables.broad == broad, kw
        other = Problem(swarm24, broad_phase=not broad, **kw)
        a, b = chosen.evaluate(x), other.evaluate(x)
        np.testing.assert_array_equal(a.feasible, b.feasible)
        np.testing.assert_allclose(a.pair_collision, b.pair_collision, atol=1e-9)
        np.testing.assert_allclose(a.pair_link, b.pair_link, atol=1e-9)
    # A copy for another envelope follows it, unless the caller fixed the broad phase.
    assert Problem(swarm24, tolerance=(0, 0)).with_tolerance((10, 5)).tables.broad == 1
    assert Problem(swarm24, tolerance=(10, 5)).with_tolerance((0, 0)).tables.broad == 0
    assert Problem(swarm24, tolerance=(0, 0), broad_phase=True).with_tolerance((0, 0)).tables.broad == 1


def test_detours_are_measured_in_batches_with_the_same_numbers(strait64):
    """The detours and hold scans measure thousands of candidates in batches of
    ``decompose.BATCH`` (bounded memory): the numbers are those of one evaluation."""
    import swarmplan.decompose as dec

    sc = strait64.model_copy(update={"arrival_window_s": 300.0})
    problem = Problem(sc, clearance_m=0.01)
    x = seed_population(problem, 1, np.random.default_rng(2), jitter=0.0)[0]
    lengths = problem.evaluate(x[None]).raw.length[0]
    sub = problem.restrict([3, 30], x, lengths)
    C = np.vstack([x[sub.genes][None, :], dec.detour_candidates(problem, sub, x, lengths)])
    assert len(C) > dec.BATCH  # holds included: several batches
    f, cv, measured = dec._measured(sub, C)
    whole = sub.evaluate(C)
    np.testing.assert_array_equal(f, whole.f)
    np.testing.assert_array_equal(cv, whole.cv)
    np.testing.assert_array_equal(measured, whole.raw.length)


@pytest.mark.parametrize("window", [0.0, 120.0])
def test_a_groups_detours_are_each_vehicles_own(strait64, window):
    """The detours of a group are those of each of its vehicles alone, the others held:
    the second vehicle's moves are as large as its own path asks, with or without a
    window (until 2026-12-25 the hold steps replaced the detour steps after the first
    vehicle of a group with a window, so the others' detours were flung to the box)."""
    import swarmplan.decompose as dec

    sc = strait64.model_copy(update={"arrival_window_s": window})
    problem = Problem(sc, clearance_m=0.01)
    x = seed_population(problem, 1, np.random.default_rng(2), jitter=0.0)[0]
    lengths = problem.evaluate(x[None]).raw.length[0]
    group = problem.restrict([3, 30], x, lengths)
    together = dec.detour_candidates(problem, group, x, lengths)
    alone = []
    for a in (3, 30):
        sub = problem.restrict([a], x, lengths)
        own = dec.detour_candidates(problem, sub, x, lengths)
        C = np.repeat(x[group.genes][None, :], len(own), axis=0)
        C[:, np.searchsorted(group.genes, sub.genes)] = own
        alone.append(C)
    np.testing.assert_allclose(together, np.vstack(alone))
