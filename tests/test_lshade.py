"""L-SHADE on generic constrained functions (no boats): optimum, budget, determinism."""

from __future__ import annotations

import numpy as np
import pytest

from swarmplan.options import PlanOptions
from swarmplan import load_scenario
from swarmplan.solvers import LSHADE, Termination

D = 5
LO, HI = np.full(D, -5.0), np.full(D, 5.0)


def sphere_with_cut(X):
    """min sum (x - 1)^2 subject to x0 + x1 >= 3: optimum x = (1.5, 1.5, 1, 1, 1), f = 0.5."""
    f = ((X - 1.0) ** 2).sum(axis=1)
    cv = np.maximum(0.0, 3.0 - X[:, 0] - X[:, 1])
    return f, cv, f[:, None]


def test_finds_the_constrained_optimum():
    res = LSHADE(max_evaluations=20000).solve(sphere_with_cut, LO, HI, np.random.default_rng(1))
    assert res.success and res.cv == 0.0
    assert res.fun == pytest.approx(0.5, abs=1e-4)
    np.testing.assert_allclose(res.x, [1.5, 1.5, 1, 1, 1], atol=1e-2)


def test_budget_is_exact_and_the_population_shrinks_to_the_minimum():
    sizes, nfevs = [], []

    def callback(state):
        sizes.append(len(state.X))
        nfevs.append(state.nfev)

    solver = LSHADE(max_evaluations=7001, init_population=50, min_population=4)
    res = solver.solve(sphere_with_cut, LO, HI, np.random.default_rng(0), callback=callback)
    assert res.nfev == 7001 == nfevs[-1]
    assert sizes[0] == 50 and sizes[-1] == 4
    assert all(a >= b for a, b in zip(sizes, sizes[1:]))  # linear reduction never grows
    assert res.extra == {"initial_population": 50, "final_population": 4}


def test_same_seed_same_result():
    a = LSHADE(max_evaluations=3000).solve(sphere_with_cut, LO, HI, np.random.default_rng(5))
    b = LSHADE(max_evaluations=3000).solve(sphere_with_cut, LO, HI, np.random.default_rng(5))
    c = LSHADE(max_evaluations=3000).solve(sphere_with_cut, LO, HI, np.random.default_rng(6))
    np.testing.assert_array_equal(a.x, b.x)
    assert not np.array_equal(a.x, c.x)


def test_stays_in_bounds_and_uses_given_starts():
    seen = []

    def func(X):
        seen.append(X.copy())
        return sphere_with_cut(X)

    x0 = np.array([[1.5, 1.5, 1.0, 1.0, 1.0]])
    res = LSHADE(max_evaluations=500).solve(func, LO, HI, np.random.default_rng(2), x0=x0)
    np.testing.assert_array_equal(seen[0][0], x0[0])
    assert res.fun <= 0.5 + 1e-12
    allX = np.vstack(seen)
    assert (allX >= LO).all() and (allX <= HI).all()


def test_budget_from_population_and_generations_matches_sade():
    sc = load_scenario(None)
    opts = PlanOptions.of(algorithm="lshade", population=200, generations=500).resolve(sc)
    assert opts.solver.max_evaluations == 100_200 == opts.solver.max_evaluations
    assert PlanOptions.of(algorithm="sade", max_evaluations=20_100, population=100).resolve(sc).solver.generations == 200
    assert LSHADE().initial_size(20) == 60 and LSHADE().initial_size(1000) == LSHADE().max_init


def test_the_caller_can_stop_and_infeasible_problems_report_failure():
    res = LSHADE(max_evaluations=10_000).solve(sphere_with_cut, LO, HI, np.random.default_rng(0),
                                              termination=Termination(requested=lambda s: s.generation >= 3))
    assert res.nit == 3 and res.nfev < 10_000 and res.stop == "requested"

    def impossible(X):
        f, _, aux = sphere_with_cut(X)
        return f, 1.0 + np.abs(X).sum(axis=1), aux  # cv > 0 everywhere, least at x = 0

    res = LSHADE(max_evaluations=3000).solve(impossible, LO, HI, np.random.default_rng(0))
    assert not res.success and res.cv == pytest.approx(1.0, abs=0.05)


def test_runs_of_one_solver_step_and_interleave_as_if_each_ran_alone():
    # One solver, two runs driven a generation at a time in turn: each run keeps its own
    # population, memory and archive, so each ends as a run of its own would.
    solver = LSHADE(max_evaluations=2_000)
    alone = [solver.solve(sphere_with_cut, LO, HI, np.random.default_rng(s)) for s in (1, 2)]
    runs = [solver.start(LO, HI, np.random.default_rng(s)) for s in (1, 2)]
    while not all(r.done for r in runs):
        for r in runs:
            if (X := r.ask()) is not None:
                r.tell(*sphere_with_cut(X))
    for a, r in zip(alone, runs):
        b = r.result()
        np.testing.assert_array_equal(a.x, b.x)
        assert (a.nfev, a.nit, a.extra) == (b.nfev, b.nit, b.extra) and b.nfev == 2_000
    assert not np.array_equal(alone[0].x, alone[1].x)  # two different runs, not one twice


def test_a_run_takes_its_budget_from_its_termination():
    solver = LSHADE(max_evaluations=100_000, init_population=50, min_population=4)
    res = solver.solve(sphere_with_cut, LO, HI, np.random.default_rng(0), termination=Termination(max_evaluations=900))
    assert res.nfev == 900 and res.stop == "budget"
    assert res.extra == {"initial_population": 50, "final_population": 4}  # shrunk over the run's budget
    assert solver.initial_size(5, budget=10) == 10  # never a first population above the budget
