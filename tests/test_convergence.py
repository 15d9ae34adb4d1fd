"""The convergence stop (the shared loop's termination rule), its options, and the
"compiling kernels" status line."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import swarmplan
from swarmplan.errors import ScenarioError
from swarmplan.options import PlanOptions
from swarmplan.solvers import LSHADE, Convergence, Progress, SaDE, Stagnation, Stuck, Termination, solve_restarting

from builders import open_water, platform


def sphere(X):
    """Feasible everywhere: f = 1 + |x|^2 (a relative tolerance needs an optimum away from 0), cv = 0."""
    return 1.0 + (X**2).sum(axis=1), np.zeros(len(X)), np.zeros((len(X), 1))


def never_feasible(X):
    """Converges on cv, never reaches cv = 0."""
    return (X**2).sum(axis=1), 1.0 + (X**2).sum(axis=1), np.zeros((len(X), 1))


BOX = (-np.ones(4), np.ones(4))


@pytest.mark.parametrize("make", [lambda: LSHADE(max_evaluations=60_000),
                                  lambda: SaDE(population=20, generations=3_000)])
def test_a_converged_run_stops_early_and_says_so(make):
    rule = Convergence(window=400, tol=1e-3)
    res = make().solve(sphere, *BOX, np.random.default_rng(1), termination=Termination(rule=rule))
    assert res.stop == "converged" and "converged" in res.message
    assert res.nfev < 20_000  # far below the budget
    assert res.fun < 1.01  # and it had converged: near the optimum 1
    full = make().solve(sphere, *BOX, np.random.default_rng(1))
    assert full.stop == "budget" and full.nfev == make().max_evaluations


def test_no_early_stop_before_a_feasible_candidate():
    res = LSHADE(max_evaluations=3_000).solve(never_feasible, *BOX, np.random.default_rng(2),
                                              termination=Termination(rule=Convergence(window=100, tol=1.0)))
    assert res.stop == "budget" and res.nfev == 3_000 and not res.success


def _state(nfev, f, feasible):
    f = np.array([f]) if f is not None else np.array([0.0])
    cv = np.zeros(1) if feasible else np.ones(1)
    return Progress(0, nfev, np.zeros((1, 1)), f, cv, np.zeros((1, 1)), 0)


def test_the_window_counts_from_the_first_feasible_candidate():
    watch = Convergence(window=100, tol=0.01).watcher()
    # 1,000 evaluations without a feasible candidate: never converged
    assert not any(watch.converged(_state(n, 5.0, False)) for n in range(10, 1_001, 10))
    # feasible from 1,010 on and flat: converged once a whole window has passed
    flags = [(n, watch.converged(_state(n, 5.0, True))) for n in range(1_010, 1_200, 10)]
    first = next(n for n, stop in flags if stop)
    assert first == 1_110


def test_improvement_above_the_tolerance_keeps_the_run_going():
    watch = Convergence(window=100, tol=0.01).watcher()
    # improves 2 % every 100 evaluations: never converged
    assert not any(watch.converged(_state(n, 100.0 * 0.98 ** (n / 100), True)) for n in range(10, 3_000, 10))
    # then improves only 0.5 % per window: converged within a window
    stops = [watch.converged(_state(n, 50.0 * 0.995 ** ((n - 3_000) / 100), True)) for n in range(3_000, 3_200, 10)]
    assert any(stops[:11])


def test_the_watched_value_can_say_what_is_feasible():
    # cv = 0 throughout (a penalty folded into f), but the caller says nothing is feasible
    rule = Convergence(window=50, tol=1.0, value=lambda s: None)
    res = LSHADE(max_evaluations=2_000).solve(sphere, *BOX, np.random.default_rng(3), termination=Termination(rule=rule))
    assert res.stop == "budget" and res.nfev == 2_000


@pytest.mark.parametrize("window, tol, message", [(0, 1e-3, "window: must be >= 1"), (10, -1.0, "tol: must be"),
                                                  (10, float("nan"), "tol: must be")])
def test_the_rule_refuses_nonsense(window, tol, message):
    with pytest.raises(ValueError, match=message):
        Convergence(window=window, tol=tol)


# -- the planner's options -------------------------------------------------------------


@pytest.fixture(scope="module")
def crossing():
    """Two boats crossing: feasible, converges fast."""
    return swarmplan.load_scenario(open_water([platform("S1", "sea", [0, 0], [3000, 0], waypoints=2),
                                               platform("S2", "sea", [1500, -1500], [1500, 1500], waypoints=2)]))


def test_a_plan_stops_once_converged_and_records_why(crossing):
    p = swarmplan.plan(crossing, max_evaluations=100_000)
    s = p.solver
    assert p.feasible and s["stopped"] == "converged" and s["evaluations"] < 100_000
    np_init = PlanOptions.of().resolve(crossing).solver.initial_size(8)  # D = 8 genes
    assert s["early_stop"] == {"window": 100 * np_init, "tol": 1e-3}
    assert "converged" in s["message"]
    q = swarmplan.plan(crossing, max_evaluations=6_000, patience=100)
    assert q.solver["early_stop"]["window"] == 100 and q.solver["evaluations"] < 6_000
    full = swarmplan.plan(crossing, max_evaluations=3_000, early_stop=False)
    assert full.solver["stopped"] == "budget" and full.solver["evaluations"] == 3_000
    assert full.solver["early_stop"] is None


def test_paper_keeps_the_fixed_generations():
    lake = swarmplan.load_scenario(None)
    paper = PlanOptions.of(paper=True).resolve(lake)
    assert not paper.early_stop and paper.convergence(20) is None
    default = PlanOptions.of().resolve(lake)
    assert default.convergence(20).window == 100 * default.solver.initial_size(20)


def test_sade_without_paper_stops_early_too(crossing):
    p = swarmplan.plan(crossing, algorithm="sade", population=20, generations=2_000, patience=200)
    assert p.solver["stopped"] == "converged" and p.solver["evaluations"] < 20 * 2_001


@pytest.mark.parametrize("given, message", [
    (dict(patience=0), "patience: Input should be greater than or equal to 1"),
    (dict(patience=100, early_stop=False), "patience: early stopping is off"),
    (dict(patience="soon"), "patience: Input should be a valid integer"),
    (dict(algorithm="decompose", patience=100), "patience: decompose stops each repair by its own rule"),
    (dict(algorithm="decompose", early_stop=False), "early_stop: decompose stops each repair by its own rule"),
])
def test_bad_early_stop_options_are_refused(crossing, given, message):
    with pytest.raises(ScenarioError) as exc:
        swarmplan.plan(crossing, **given)
    assert str(exc.value).startswith(message), str(exc.value)


def test_paper_refuses_a_patience():
    with pytest.raises(ScenarioError, match="patience: early stopping is off"):
        PlanOptions.of(paper=True, patience=500).resolve(swarmplan.load_scenario(None))


@pytest.mark.parametrize("args, message", [
    (["--patience", "0"], "patience: Input should be greater than or equal to 1"),
    (["--paper", "--patience", "500"], "patience: early stopping is off"),
    (["--no-early-stop", "--patience", "500"], "patience: early stopping is off"),
])
def test_the_cli_refuses_them_in_one_line(cli, tmp_path, args, message):
    out = tmp_path / "plan.json"
    res = cli("plan", "-q", "-o", out, *args)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], res.stderr
    assert not out.exists()


# -- "compiling kernels (first run only)" ------------------------------------------------

MESSAGE = "compiling kernels (first run only)"


def test_no_compile_message_when_the_kernels_are_cached(cli, crossing, tmp_path):
    swarmplan.plan(crossing, max_evaluations=200)  # compiles (and caches) if nothing was cached yet
    from swarmplan.constraints import kernels_cached

    assert kernels_cached()
    scenario = tmp_path / "sc.json"
    scenario.write_text(json.dumps(crossing.to_dict()))
    res = cli("plan", scenario, "-q", "-o", tmp_path / "plan.json", "--max-evaluations", "200")
    assert res.returncode == 0, res.stderr
    assert MESSAGE not in res.stderr and res.stderr == ""


def test_the_compile_message_comes_before_the_wait_when_nothing_is_cached(tmp_path):
    # An empty cache folder: numba has to compile.  The line must come before that
    # (long) compilation, so the process is stopped as soon as it has said it.
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "empty-cache"), NO_COLOR="1")
    probe = subprocess.run([sys.executable, "-c", "from swarmplan.constraints import kernels_cached as k; "
                            "print(k())"], env=env, capture_output=True, text=True, timeout=120)
    assert probe.stdout.strip() == "False", probe.stderr
    proc = subprocess.Popen([sys.executable, "-m", "swarmplan.cli", "plan", "-q", "-o", str(tmp_path / "p.json")],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        first = proc.stderr.readline()
    finally:
        proc.kill()
        proc.communicate()
    assert first.strip() == MESSAGE + "..."
    assert not (tmp_path / "p.json").exists()


def test_stagnation_stops_once_the_best_feasible_value_is_flat_for_its_generations():
    rule = Stagnation(generations=5, tol=0.0)
    watch = rule.watcher()
    states = [_state(n, f, feas) for n, (f, feas) in enumerate([(9, False)] * 8 + [(5, True)] * 3 + [(4, True)] * 6)]
    stops = []
    for g, s in enumerate(states):
        s.generation = g
        stops.append(watch.converged(s))
    # feasible from generation 8; improved at 11; flat since: stops 5 generations later
    assert stops.index(True) == 16
    res = LSHADE(max_evaluations=50_000).solve(sphere, *BOX, np.random.default_rng(1),
                                              termination=Termination(rule=Stagnation(generations=10, tol=1e-3)))
    assert res.stop == "converged" and res.nfev < 50_000 and "10 generations" in res.message


# -- restarts of a run that is stuck infeasible -------------------------------------------


def trap(X):
    """Feasible only in the corner x > 0.9 (every coordinate); cv elsewhere is flat at 1
    (no way to tell which way it is), f = |x|^2."""
    cv = np.where((X > 0.9).all(axis=1), 0.0, 1.0)
    return (X**2).sum(axis=1), cv, np.zeros((len(X), 1))


def test_a_stuck_run_starts_afresh_and_the_budget_is_shared():
    seen, starts = [], []

    def x0(k, rng):
        starts.append(k)
        return np.full((1, 4), 0.95) if k == 2 else None  # the third run is shown the corner

    res = solve_restarting(LSHADE(max_evaluations=20_000), trap, *BOX, np.random.default_rng(3),
                           stuck=Stuck(window=1_000), callback=lambda st: seen.append(st.nfev), x0=x0)
    assert starts == [0, 1, 2] and res.extra["restarts"] == 2 and "2 restarts" in res.message
    assert res.success and res.cv == 0.0 and (res.x > 0.9).all()
    assert res.nfev <= 20_000 and seen[-1] == res.nfev  # one budget over all runs
    assert all(b > a for a, b in zip(seen, seen[1:]))  # evaluations counted across the runs


def test_a_run_that_finds_a_feasible_candidate_is_never_restarted():
    rule = Convergence(window=400, tol=1e-3)
    res = solve_restarting(LSHADE(max_evaluations=60_000), sphere, *BOX, np.random.default_rng(1),
                           stuck=Stuck(window=200), termination=Termination(rule=rule))
    assert res.extra["restarts"] == 0 and res.stop == "converged"


def test_a_run_still_improving_is_not_stuck_and_restarts_stop_near_the_end_of_the_budget():
    watch = Stuck(window=100, tol=0.01).watcher()
    cv = [10.0, 9.0, 8.0, 7.9999, 7.9998]
    states = [Progress(0, 50 * (k + 1), np.zeros((1, 1)), np.zeros(1), np.array([c]), np.zeros((1, 1)), 0)
              for k, c in enumerate(cv)]
    assert [watch.stuck(st) for st in states] == [False, False, False, False, True]
    # Never feasible and flat: the runs restart while two windows are left, then the last
    # one uses the rest.
    res = solve_restarting(LSHADE(max_evaluations=5_000), never_feasible_flat, *BOX, np.random.default_rng(0),
                           stuck=Stuck(window=1_000))
    assert res.nfev == 5_000 and not res.success and res.extra["restarts"] >= 1


def never_feasible_flat(X):
    return np.zeros(len(X)), np.ones(len(X)), np.zeros((len(X), 1))


def test_restarts_are_deterministic():
    a, b = (solve_restarting(LSHADE(max_evaluations=8_000), trap, *BOX, np.random.default_rng(7),
                             stuck=Stuck(window=1_000)) for _ in range(2))
    assert a.extra["restarts"] == b.extra["restarts"] and np.array_equal(a.x, b.x) and a.nfev == b.nfev

