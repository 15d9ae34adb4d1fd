"""The execution envelope: pair checks that hold for every departure delay up to
``delay_s`` and every speed within ``1 +- speed_pct / 100``, each vehicle on its own.

The kernel's verdict is compared with an independent brute force: each pair re-timed
over a dense grid of delays and speed factors (corners and interior), every timing
judged exactly in continuous time by the loop-based reference (``tests/reference.py``).
The kernel is exact, so the grid can only find more clearance (never less), and no more
than the grid's spacing lets a vehicle's position move.
"""

from __future__ import annotations

import itertools
import math
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import reference as ref
import swarmplan
from builders import open_water, platform
from swarmplan.problem import Problem


def pair_problem(paths, speeds, tolerance, safety=10.0, link=50_000.0):
    """Two boats on the given paths (start, waypoints, finish) and their problem."""
    plats = [platform(f"S{k + 1}", "sea", p[0], p[-1], speed=v, turn=1.0, safety=safety, waypoints=len(p) - 2)
             for k, (p, v) in enumerate(zip(paths, speeds))]
    sc = swarmplan.load_scenario(open_water(plats, ranges={"sea-sea": link}))
    pr = Problem(sc, tolerance=tolerance)
    x = pr.encode([np.asarray(p, dtype=float) for p in paths])
    return pr, x


def timed_extremes(paths, speeds, deps, delays, factors):
    """(dmin, dmax) of the pair flown with these delays and constant speed factors,
    exact in continuous time (reference evaluator, breakpoints plus closed-form minima)."""
    polys = [ref.polyline(p) for p in paths]
    v = [s * f for s, f in zip(speeds, factors)]
    d = [a + b for a, b in zip(deps, delays)]
    t_end = max(dd + cum[-1] / vv for (_, cum), vv, dd in zip(polys, v, d))
    times = ref.continuous_times([cum for _, cum in polys], v, d, t_end, samples=1)
    pos = [[ref.position_on(pts, cum, vv, dd, t) for t in times] for (pts, cum), vv, dd in zip(polys, v, d)]
    dmin, _, dmax, _ = ref.extremes(times, pos[0], pos[1], exact=True)
    return dmin, dmax


def brute(paths, speeds, deps, tolerance, n=5):
    """Extremes over an n x n grid of (delay, factor) per vehicle (n^4 timings)."""
    delay, pct = tolerance
    ds = np.linspace(0.0, delay, n) if delay > 0 else [0.0]
    fs = np.linspace(1 - pct / 100, 1 + pct / 100, n) if pct > 0 else [1.0]
    lo, hi = math.inf, -math.inf
    for d1, f1, d2, f2 in itertools.product(ds, fs, ds, fs):
        a, b = timed_extremes(paths, speeds, deps, (d1, d2), (f1, f2))
        lo, hi = min(lo, a), max(hi, b)
    return lo, hi, ds, fs


def grid_slack(paths, speeds, tolerance, n) -> float:
    """How far, at any moment, a vehicle flown on some timing inside the envelope can be
    from the nearest grid timing: the arc length moves by at most v (1 + s) per second
    of delay and by at most L / (1 - s) per unit of speed factor."""
    delay, pct = tolerance
    s = pct / 100
    out = 0.0
    for p, v in zip(paths, speeds):
        length = ref.polyline(p)[1][-1]
        out += v * (1 + s) * delay / (n - 1) / 2 + length / (1 - s) * (2 * s / (n - 1)) / 2
    return out


def kernel(paths, speeds, tolerance):
    pr, x = pair_problem(paths, speeds, tolerance)
    raw = pr.evaluate(x[None, :], exact=True).raw
    travel = raw.length[0] / np.asarray(speeds)
    return raw.dmin[0, 0], raw.dmax[0, 0], (travel.max() - travel).tolist()


xy = st.floats(-2000, 2000, allow_nan=False)
point = st.tuples(xy, xy)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(paths=st.lists(st.lists(point, min_size=2, max_size=4), min_size=2, max_size=2),
       speeds=st.lists(st.floats(2.0, 30.0), min_size=2, max_size=2),
       delay=st.sampled_from([0.0, 3.0, 20.0, 60.0]), pct=st.sampled_from([0.0, 1.0, 5.0, 15.0]))
def test_envelope_matches_brute_force_retimed_checks(paths, speeds, delay, pct):
    if (delay, pct) == (0.0, 0.0):
        delay = 5.0
    tolerance = (delay, pct)
    n = 5
    dmin, dmax, deps = kernel(paths, speeds, tolerance)
    lo, hi, _, _ = brute(paths, speeds, deps, tolerance, n)
    eps = 1e-7 * (1.0 + hi)
    # Sound: no timing inside the envelope comes closer, or goes farther, than the kernel says.
    assert dmin <= lo + eps
    assert dmax >= hi - eps
    # Exact: the grid gets as close as its spacing allows (a meeting is graded below 0 m
    # by how much time the two have to spare there; its distance is 0).
    slack = grid_slack(paths, speeds, tolerance, n)
    assert lo <= max(dmin, 0.0) + slack + eps
    assert hi >= dmax - slack - eps


def test_zero_envelope_is_the_schedule_as_planned(lake):
    pr = Problem(lake)
    rng = np.random.default_rng(3)
    X = rng.uniform(pr.lower, pr.upper, size=(20, pr.dim))
    a = pr.evaluate(X, exact=True).raw
    tiny = Problem(lake, tolerance=(1e-9, 0.0)).evaluate(X, exact=True).raw
    # A vanishing envelope converges to the planned schedule's exact extremes.
    assert np.allclose(tiny.dmin, a.dmin, atol=1e-4)
    assert np.allclose(tiny.dmax, a.dmax, atol=1e-4)
    wide = Problem(lake, tolerance=(30.0, 5.0)).evaluate(X, exact=True).raw
    assert np.all(wide.dmin <= a.dmin + 1e-9) and np.all(wide.dmax >= a.dmax - 1e-9)
    assert np.any(wide.dmin < a.dmin - 1.0)  # and it does make a difference


def crossing_paths(lead_m: float):
    """A east along y = 0, B north along x = 0, both 2000 m at 10 m/s (same departure);
    A reaches the crossing ``lead_m / 10`` seconds before B."""
    a = [(-1000.0 + lead_m, 0.0), (300.0 + lead_m, 0.0), (1000.0 + lead_m, 0.0)]
    b = [(0.0, -1000.0), (0.0, 300.0), (0.0, 1000.0)]  # the crossing is inside B's first piece
    return [a, b], [10.0, 10.0]


def test_an_interior_worst_case_that_corners_miss():
    # A is 5 s ahead at the crossing; a 10 s envelope lets it be exactly there with B
    # (delay 5 s, halfway), while every corner of the envelope keeps them >= 35 m apart.
    paths, speeds = crossing_paths(50.0)
    tolerance = (10.0, 0.0)
    dmin, _, deps = kernel(paths, speeds, tolerance)
    # They can meet; graded by the time they have to spare there: A may pass from 0 to
    # 10 s after its planned time, B from 5 to 15 s after A's: min(15, 5) s at 10 m/s,
    # saturating at the 20 m separation.
    assert dmin == pytest.approx(-20.0 * (1.0 - math.exp(-50.0 / 20.0)), abs=1e-9)
    corners = min(timed_extremes(paths, speeds, deps, (d1, d2), (1.0, 1.0))[0]
                  for d1, d2 in itertools.product((0.0, 10.0), repeat=2))
    assert corners == pytest.approx(25 * math.sqrt(2), rel=1e-9)
    assert timed_extremes(paths, speeds, deps, (5.0, 0.0), (1.0, 1.0))[0] == pytest.approx(0.0, abs=1e-9)
    pr, x = pair_problem(paths, speeds, tolerance, safety=10.0)  # 20 m needed
    assert not pr.evaluate(x[None, :], exact=True).feasible[0]
    assert Problem(pr.scenario).evaluate(x[None, :], exact=True).feasible[0]


@pytest.mark.parametrize("lead_m", [0.0, 20.0, 50.0, 80.0, 99.0])
def test_a_meeting_is_graded_by_the_time_to_spare(lead_m):
    # A reaches the crossing lead/10 s before B, both may be up to 10 s late: they can
    # meet there until A is 10 s ahead, and the grade rises steadily to 0 m on the way
    # (10 - lead/10 s to spare, at 10 m/s, saturating at the 200 m separation), so a
    # search sees which way parts them; the verdict stays "they can meet".
    paths, speeds = crossing_paths(lead_m)
    pr, x = pair_problem(paths, speeds, (10.0, 0.0), safety=100.0)
    ev = pr.evaluate(x[None, :], exact=True)
    spare_m = (10.0 - lead_m / 10.0) * 10.0
    dmin = ev.raw.dmin[0, 0]
    assert dmin == pytest.approx(-200.0 * (1.0 - math.exp(-spare_m / 200.0)), abs=1e-9)
    assert not ev.feasible[0] and ev.pair_collision[0, 0] == pytest.approx(200.0 - dmin)


@pytest.mark.parametrize("delay,pct", [(10.0, 0.0), (5.0, 3.0), (0.0, 4.0), (20.0, 10.0)])
def test_two_boat_crossing_closed_form(delay, pct):
    # A reaches the crossing 60 s before B.  B can be at y (from the crossing) from
    # E_B(y) = t_B + y / (v (1 + s)); A can be at x until L_A(x) = t_A + D + x / (v (1 - s)).
    # They can meet where E_B(y) <= L_A(x): a half-plane y / p - x / q <= c, so the closest
    # approach is |c| / sqrt(1 / p^2 + 1 / q^2) when c < 0 (0 otherwise).
    paths, speeds = crossing_paths(600.0)
    s = pct / 100
    dmin, _, deps = kernel(paths, speeds, (delay, pct))
    p, q = 10.0 * (1 + s), 10.0 * (1 - s)
    t_a = deps[0] + 400.0 / q  # A's latest time at the crossing, less the delay
    t_b = deps[1] + 1000.0 / p  # B's earliest time there
    c = t_a + delay - t_b
    expected = max(0.0, -c) / math.hypot(1 / p, 1 / q)
    assert dmin == pytest.approx(expected, rel=1e-9, abs=1e-9)


def test_a_stationary_vehicle_is_there_all_the_time():
    # B never moves; A passes 30 m from it. Any envelope: 30 m, and the largest distance
    # is A's farthest point, whatever the timing.
    paths = [[(-1000.0, 30.0), (1000.0, 30.0)], [(0.0, 0.0), (0.0, 0.0)]]
    dmin, dmax, _ = kernel(paths, [10.0, 10.0], (20.0, 5.0))
    assert dmin == pytest.approx(30.0)
    assert dmax == pytest.approx(math.hypot(1000.0, 30.0))


def test_envelope_needs_the_continuous_check_and_sane_values(lake):
    with pytest.raises(ValueError, match="continuous"):
        Problem(lake, time_check="discrete", tolerance=(10, 3))
    for bad, word in [((-1, 3), "delay_s"), ((10, 100), "speed_pct"), ((math.nan, 3), "delay_s"),
                      ((10, math.inf), "speed_pct"), (("x", 3), "two numbers"), ((1,), "two numbers")]:
        with pytest.raises(ValueError, match=word):
            Problem(lake, tolerance=bad)


# -- options, files and the command line ---------------------------------------------------


def test_the_default_envelope_and_who_overrides_it(lake):
    from swarmplan.options import PlanOptions

    assert PlanOptions.of().resolve(lake).tolerance == (10.0, 5.0)
    assert PlanOptions.of(tolerance=(2, 1)).resolve(lake).tolerance == (2.0, 1.0)
    assert PlanOptions.of(paper=True).resolve(lake).tolerance == (0.0, 0.0)
    assert PlanOptions.of(time_check="discrete").resolve(lake).tolerance == (0.0, 0.0)
    own = lake.model_copy(update={"tolerance": swarmplan.scenario.Tolerance(delay_s=4, speed_pct=2)})
    assert PlanOptions.of().resolve(own).tolerance == (4.0, 2.0)
    assert PlanOptions.of(tolerance=(0, 0)).resolve(own).tolerance == (0.0, 0.0)
    with pytest.raises(swarmplan.ScenarioError, match="^tolerance: .*continuous"):
        PlanOptions.of(time_check="discrete", tolerance=(10, 3)).resolve(lake)
    with pytest.raises(swarmplan.ScenarioError, match="^tolerance: --paper"):
        PlanOptions.of(paper=True, tolerance=(10, 3))
    with pytest.raises(swarmplan.ScenarioError, match="^tolerance: .*speed_pct"):
        PlanOptions.of(tolerance=(10, 100))


@pytest.mark.parametrize("value,word", [("-1,3", "delay_s"), ("10,100", "speed_pct"), ("nan,3", "delay_s"),
                                        ("10,inf", "speed_pct"), ("10", "two numbers"), ("a,b", "two numbers")])
def test_bad_tolerance_on_the_command_line_is_one_line(cli, tmp_path, value, word):
    out = tmp_path / "plan.json"
    r = cli("plan", "-q", "-o", out, "--tolerance", value)
    assert r.returncode == 2 and not out.exists()
    assert r.stderr.count("\n") == 1 and "--tolerance" in r.stderr and word in r.stderr
    assert "Traceback" not in r.stderr


def test_a_bad_tolerance_block_in_a_scenario_names_the_field(cli, tmp_path):
    import json

    sc = swarmplan.load_scenario(None).to_dict() | {"tolerance": {"delay_s": 10, "speed_pct": 120}}
    path = tmp_path / "sc.json"
    path.write_text(json.dumps(sc))
    r = cli("plan", path, "-q", "-o", tmp_path / "p.json")
    assert r.returncode == 2 and "tolerance.speed_pct" in r.stderr and r.stderr.count("\n") == 1


def test_plan_records_its_envelope_and_check_judges_it(cli, tmp_path):
    knife = tmp_path / "knife.json"
    r = cli("plan", "-q", "-o", knife, "--tolerance", "0,0", "--max-evaluations", "3000")
    assert r.returncode == 0, r.stderr
    assert swarmplan.Plan.read(knife).envelope == (0.0, 0.0)
    assert "(continuous, no envelope)" in r.stdout
    ok = cli("check", "examples/paper_lake.json", knife, cwd=ROOT)
    assert ok.returncode == 0 and "(continuous, no envelope)" in ok.stdout
    asked = cli("check", "examples/paper_lake.json", knife, "--tolerance", "10,3", cwd=ROOT)
    assert asked.returncode == 1 and "NOT FEASIBLE" in asked.stdout and "(continuous, envelope 10 s, +-3 %)" in asked.stdout
    assert "within the envelope" in asked.stdout
    # What it does hold, as it stands: every envelope the line names passes the check.
    line = re.search(r"largest envelope it holds within 10 s, \+-3 %: (.*)", asked.stdout)
    assert line, asked.stdout
    held = [(float(d), float(s)) for d, s in re.findall(r"([0-9.]+) s late with speed \+-([0-9.]+) %", line[1])]
    assert held and all(d <= 10.0 and s <= 3.0 and (d, s) != (10.0, 3.0) for d, s in held)
    for d, s in held:
        ok = cli("check", "examples/paper_lake.json", knife, "--tolerance", f"{d:g},{s:g}", cwd=ROOT)
        assert ok.returncode == 0 and "largest envelope" not in ok.stdout


def _held_speed_closed_form(delay: float) -> float:
    """The largest speed band (fraction) under which the boats of ``crossing_paths(600)``
    keep 20 m apart with up to ``delay`` s of delay (test_two_boat_crossing_closed_form)."""
    from scipy.optimize import brentq

    def margin(s):
        p, q = 10.0 * (1 + s), 10.0 * (1 - s)
        return (1000.0 / p - 400.0 / q - delay) / math.hypot(1 / p, 1 / q) - 20.0

    return brentq(margin, 0.0, 0.9, xtol=1e-12)


def test_the_largest_envelope_a_plan_holds_is_the_closed_forms():
    from swarmplan.mission import HELD_DELAY_STEP_S, HELD_SPEED_STEP_PCT, Checker

    paths, speeds = crossing_paths(600.0)  # A 60 s ahead at the crossing, 20 m needed
    pr, x = pair_problem(paths, speeds, (10.0, 50.0))
    check = Checker.of(pr)
    assert check.held_envelope(x, (10.0, 5.0)) == ((10.0, 5.0), (10.0, 5.0))  # holds what is asked
    (delay, pct), (late, band) = check.held_envelope(x)  # within 10 s, +-50 %
    best = 100 * _held_speed_closed_form(10.0)  # keeping 10 s, the speed band narrows
    assert delay == 10.0 and best - HELD_SPEED_STEP_PCT - 1e-9 <= pct <= best
    # +-50 % fails even with no delay: then the band alone narrows, wider than at 10 s.
    best = 100 * _held_speed_closed_form(0.0)
    assert late == 0.0 and best - HELD_SPEED_STEP_PCT - 1e-9 <= band <= best and band > pct
    # With no speed error the delay alone may reach 60 s less the lead that 20 m takes
    # (the closest approach is 10 / sqrt(2) m per second of lead); with +-5 %, until A's
    # latest and B's earliest passing at the crossing part by that much.
    (delay, pct), (late, band) = check.held_envelope(x, (80.0, 5.0))
    best = 60.0 - 20.0 * math.hypot(1 / 10.0, 1 / 10.0)
    assert pct == 0.0 and best - HELD_DELAY_STEP_S - 1e-9 <= delay <= best
    p, q = 10.0 * 1.05, 10.0 * 0.95
    best = 1000.0 / p - 400.0 / q - 20.0 * math.hypot(1 / p, 1 / q)
    assert band == 5.0 and best - HELD_DELAY_STEP_S - 1e-9 <= late <= best
    # Boats that meet as scheduled hold no envelope at all.
    paths, speeds = crossing_paths(0.0)
    pr, x = pair_problem(paths, speeds, (10.0, 5.0))
    assert Checker.of(pr).held_envelope(x) is None


ROOT = __import__("pathlib").Path(__file__).resolve().parent.parent


def test_waypoints_csv_gives_each_waypoints_window_under_the_envelope(cli, tmp_path):
    import csv

    plan_file = tmp_path / "plan.json"
    assert cli("plan", "-q", "-o", plan_file).returncode == 0  # the default envelope, 10 s and 5 %
    plan = swarmplan.Plan.read(plan_file)
    res = cli("export", plan_file, "-o", tmp_path / "exp")
    assert res.returncode == 0, res.stderr
    rows = list(csv.DictReader((tmp_path / "exp" / "waypoints.csv").open()))
    dep = {p["id"]: p["departure_s"] for p in plan.platforms}
    assert len(rows) == sum(len(p["path"]) for p in plan.platforms)
    for r in rows:
        t, t0, t1, d = float(r["arrival_s"]), float(r["earliest_s"]), float(r["latest_s"]), dep[r["id"]]
        assert t0 == pytest.approx(d + (t - d) / 1.05, abs=2e-3)
        assert t1 == pytest.approx(d + 10.0 + (t - d) / 0.95, abs=2e-3)
        assert t0 <= t <= t1


def test_the_decomposition_repairs_under_the_envelope():
    # Two boats either side of an island lose their link (tests/test_decompose.py); with
    # the default envelope the decomposed search must still repair it, and the plan must
    # hold under the brute-force re-timed check of the whole envelope.
    island = {"type": "polygon", "points": [[3500, -1500], [6500, -1500], [6500, 1500], [3500, 1500]]}
    boats = [platform("N", "sea", [0, 150], [10000, 150], waypoints=2),
             platform("S", "sea", [0, -150], [10000, -150], waypoints=2)]
    sc = swarmplan.load_scenario(open_water(boats, keep_out=[island], ranges={"sea-sea": 2500}))
    p = swarmplan.plan(sc, algorithm="decompose", seed=1)
    assert p.envelope == (10.0, 5.0)
    assert p.feasible and p.solver["conflicts_left"] == 0 and p.solver["repairs"] >= 1
    lo, hi, _, _ = brute([q["path"] for q in p.platforms], [10.0, 10.0], [q["departure_s"] for q in p.platforms],
                         (10.0, 5.0), n=4)
    assert lo >= 100.0 and hi <= 2500.0


def assert_re_timed(p, sc, tolerance, n=3):
    """Every pair of plan ``p`` keeps its separation and its link when re-timed over an
    n x n grid of delays and speed factors per vehicle (:func:`brute`)."""
    lim = Problem(sc).limits
    rows = p.platforms
    for q, (i, j) in enumerate(zip(lim.pair_i, lim.pair_j)):
        a, b = rows[i], rows[j]
        lo, hi, _, _ = brute([a["path"], b["path"]], [a["speed_mps"], b["speed_mps"]],
                             [a["departure_s"], b["departure_s"]], tolerance, n=n)
        assert lo >= lim.separation_checked[q] - 1e-6 and hi <= lim.range_checked[q] + 1e-6, (a["id"], b["id"])


@pytest.mark.parametrize("seed", [1, 2, 3, 4])
def test_the_built_in_lake_holds_the_default_envelope_under_a_re_timed_check(seed):
    # The default plan of the built-in lake, seed by seed (some seeds used to end
    # infeasible: the search now starts afresh when stuck); every pair re-timed over a
    # 3 x 3 grid of delays and speed factors per vehicle, each timing judged exactly by
    # the reference, keeps its separation and its link.
    p = swarmplan.plan(seed=seed)
    assert p.feasible and p.envelope == (10.0, 5.0)
    assert p.att_s < 1.03 * 561.7  # the knife-edge optimum of seeds 1-3 is 561.3-562.0 s
    assert_re_timed(p, swarmplan.load_scenario(None), (10.0, 5.0))


def test_the_archipelago_holds_the_default_envelope_under_a_re_timed_check():
    # The archipelago states its own strategy and budget (decompose, 400,000
    # evaluations) but not an envelope: its default plan must hold the default one
    # pair by pair, each pair re-timed over a 3 x 3 grid per vehicle by the reference.
    path = Path(__file__).resolve().parents[1] / "examples" / "archipelago.json"
    sc = swarmplan.load_scenario(path)
    assert sc.tolerance is None
    p = swarmplan.plan(path)
    assert p.feasible and p.envelope == (10.0, 5.0) and p.solver["algorithm"] == "decompose"
    assert_re_timed(p, sc, (10.0, 5.0))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 2**32 - 1), st.sampled_from([(0.0, 0.0), (10.0, 5.0), (30.0, 3.0), (5.0, 20.0)]))
def test_time_slab_boxes_hold_every_timing_in_the_envelope(seed, tolerance):
    """Every position a vehicle can be at in a time slab, for any delay and speed factor
    in the envelope, lies in that slab's box (the broad phase and the sub-problems'
    sweep skip pairs on these boxes).  A zigzag with short legs makes a slab's range of
    arc lengths start legs before the previous slab's ends."""
    from swarmplan.constraints import time_boxes

    rng = np.random.default_rng(seed)
    k = int(rng.integers(2, 7))
    pts = np.cumsum(rng.uniform(-400.0, 900.0, (k + 2, 2)), axis=0)
    speed = float(rng.uniform(3.0, 30.0))
    pr, x = pair_problem([pts, pts[::-1]], [speed, speed], tolerance)
    L = float(np.hypot(*np.diff(pts, axis=0).T).sum())
    t_ref = L / speed * float(rng.uniform(1.0, 2.0))
    d, s = pr.tables.env_delay, pr.tables.env_speed
    t_end = t_ref + d + t_ref * s / (1.0 - s)
    slabs = int(rng.integers(4, 64))
    box = time_boxes(pr.tables, x[None], t_ref, t_end, slabs)[0][0, 0]
    dep = t_ref - L / speed
    cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
    t = rng.uniform(0.0, t_end, 4000)
    arc = np.clip((1.0 + s * rng.uniform(-1.0, 1.0, t.size)) * speed * (t - dep - d * rng.random(t.size)), 0.0, L)
    p = np.column_stack([np.interp(arc, cum, pts[:, 0]), np.interp(arc, cum, pts[:, 1])])
    b = box[np.minimum((t / t_end * slabs).astype(int), slabs - 1)]
    assert (p >= b[:, :2] - 1e-6).all() and (p <= b[:, 2:] + 1e-6).all()


@pytest.mark.parametrize("flowing", [False, True])
@pytest.mark.parametrize("seed", range(4))
def test_a_pair_failure_under_the_envelope_is_placed_where_its_worst_case_is(seed, flowing):
    # where_m gave each vehicle's scheduled position at the failure's moment, which may be
    # kilometres apart when the envelope's worst case has them metres apart; it is now the
    # closest (a link: farthest) points of the stretches each can occupy then, exactly the
    # distance the failure states.
    from swarmplan.mission import Checker

    rng = np.random.default_rng(seed)
    paths = [[tuple(rng.uniform(-800, 800, 2)) for _ in range(4)] for _ in range(3)]
    speeds = list(rng.uniform(4.0, 12.0, 3))
    plats = [platform(f"S{k + 1}", "sea", p[0], p[-1], speed=v, turn=1.0, safety=60.0, waypoints=2)
             for k, (p, v) in enumerate(zip(paths, speeds))]
    raw = open_water(plats, ranges={"sea-sea": 900.0})
    if flowing:  # a current: the envelope bounds each one's pace along its planned times
        raw["domains"]["sea"]["flow"] = {"speed_mps": 1.5, "toward_deg": float(rng.uniform(0.0, 360.0))}
    pr = Problem(swarmplan.load_scenario(raw), tolerance=(10.0, 5.0))
    x = pr.encode([np.asarray(p, dtype=float) for p in paths])
    failures = [f for f in Checker.of(pr).mission(x).failures if f["constraint"] in ("collision", "communication")]
    assert failures
    for f in failures:
        a, b = np.asarray(f["where_m"], dtype=float)
        if f["distance_m"] > 0.0:
            assert math.hypot(*(a - b)) == pytest.approx(f["distance_m"], rel=1e-6, abs=1e-6), f["message"]
        else:  # they can meet there
            assert math.hypot(*(a - b)) < 1e-6
