"""The paper's SaDE on its own: eq. 20, the bound rule, one-to-one selection, the donors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from swarmplan.solvers import SaDE
from swarmplan.solvers.base import better_or_equal, distinct_others, redraw_out_of_bounds
from swarmplan.solvers.sade import mutation_factor


# -- eq. 20 -----------------------------------------------------------------------


@pytest.mark.parametrize("Gm", [1, 2, 10, 500])
def test_mutation_factor_runs_from_2F0_down_to_F0(Gm):
    F0 = 0.3
    F = [mutation_factor(G, Gm, F0) for G in range(1, Gm + 1)]
    if Gm > 1:
        # lambda = exp(1 - Gm / Gm) = 1 at G = 1
        assert F[0] == pytest.approx(2.0 * F0, rel=1e-12)
    # lambda = exp(1 - Gm) at G = Gm: F0 * 2**exp(1 - Gm), F0 for large Gm
    assert F[-1] == pytest.approx(F0 * 2.0 ** math.exp(1.0 - Gm), rel=1e-12)
    assert all(a >= b for a, b in zip(F, F[1:]))  # never increases
    assert all(F0 <= f <= 2.0 * F0 for f in F)


def test_mutation_factor_matches_eq_20_midway():
    G, Gm, F0 = 7, 20, 0.5
    lam = math.exp(1.0 - Gm / (Gm + 1.0 - G))
    assert mutation_factor(G, Gm, F0) == pytest.approx(2.0**lam * F0, rel=1e-12)
    assert mutation_factor(500, 500, 0.3) == pytest.approx(0.3, rel=1e-12)


def test_a_run_past_its_last_generation_keeps_the_last_factor():
    # eq. 20 divides by zero at G = Gm + 1: a run given more than NP (Gm + 1) evaluations
    # ended in ZeroDivisionError at its generation Gm + 1.
    from swarmplan.solvers import Termination

    Gm, F0 = 5, 0.3
    last = mutation_factor(Gm, Gm, F0)
    assert [mutation_factor(G, Gm, F0) for G in (Gm + 1, Gm + 2, 10 * Gm)] == [last] * 3
    assert mutation_factor(1, 0, F0) == mutation_factor(7, 0, F0) == F0  # no schedule: the constant factor
    result = SaDE(population=20, generations=Gm).solve(lambda X: (np.sum(X ** 2, axis=1), np.zeros(len(X)), np.zeros((len(X), 0))),
                                                       -np.ones(2), np.ones(2), np.random.default_rng(1),
                                                       termination=Termination(max_evaluations=400))
    assert result.nfev == 400 and result.fun < 0.05


# -- bounds ---------------------------------------------------------------------------


def test_out_of_bound_genes_are_redrawn_inside_and_others_kept():
    rng = np.random.default_rng(3)
    lower, upper = np.array([0.0, 10.0, -5.0]), np.array([1.0, 20.0, 5.0])
    trial = rng.uniform(-30.0, 30.0, size=(400, 3))
    out = redraw_out_of_bounds(trial.copy(), lower, upper, rng)
    inside = (trial >= lower) & (trial <= upper)
    assert np.array_equal(out[inside], trial[inside])  # in-bound genes untouched
    assert ((out >= lower) & (out <= upper)).all()
    # redrawn, not clipped: the replaced genes do not pile up on the bounds
    moved = out[~inside[:, 1], 1]
    assert moved.size > 100
    assert np.mean(np.isclose(moved, 10.0) | np.isclose(moved, 20.0)) < 0.05
    assert 13.0 < moved.mean() < 17.0  # uniform on [10, 20]


def test_genes_on_the_bounds_are_in_bounds():
    rng = np.random.default_rng(0)
    lower, upper = np.zeros(2), np.ones(2)
    trial = np.array([[0.0, 1.0]])
    assert np.array_equal(redraw_out_of_bounds(trial, lower, upper, rng), trial)


# -- donors -----------------------------------------------------------------------------


@pytest.mark.parametrize("n", [4, 5, 37])
def test_donors_are_distinct_and_never_the_target(n):
    r = distinct_others(np.random.default_rng(n), n, 3)
    assert r.shape == (n, 3)
    assert ((r >= 0) & (r < n)).all()
    for i, row in enumerate(r):
        assert len(set(row.tolist())) == 3 and i not in row


def test_donors_are_roughly_uniform():
    n, reps = 8, 4000
    rng = np.random.default_rng(11)
    counts = np.zeros((n, n))
    for _ in range(reps):
        r = distinct_others(rng, n, 3)
        for c in range(3):
            np.add.at(counts, (np.arange(n), r[:, c]), 1)
    # each target sees each of its n - 1 others with probability 3 / (n - 1) per draw
    expected = reps * 3 / (n - 1)
    off = ~np.eye(n, dtype=bool)
    assert (counts[~off] == 0).all()
    assert np.abs(counts[off] / expected - 1.0).max() < 0.08
    # and every column on its own is uniform over the others too (no column bias)
    rng = np.random.default_rng(12)
    first = np.concatenate([distinct_others(rng, n, 3)[:, 2] for _ in range(reps)])
    target = np.tile(np.arange(n), reps)
    for i in range(n):
        c = np.bincount(first[target == i], minlength=n)
        assert c[i] == 0
        assert np.abs(np.delete(c, i) / (reps / (n - 1)) - 1.0).max() < 0.15


def test_donors_need_four_candidates():
    with pytest.raises(ValueError, match="at least 4"):
        distinct_others(np.random.default_rng(0), 3, 3)


# -- feasibility rules -------------------------------------------------------------------


def test_better_or_equal_feasibility_rules():
    f1 = np.array([1.0, 5.0, 9.0, 1.0, 3.0, 3.0, 2.0])
    cv1 = np.array([0.0, 0.0, 0.0, 1.0, 2.0, 2.0, 0.0])
    f2 = np.array([2.0, 5.0, 1.0, 0.0, 0.0, 9.0, 0.0])
    cv2 = np.array([0.0, 0.0, 4.0, 0.0, 2.0, 1.0, 0.0])
    # feasible by f (ties count) | feasible beats infeasible | infeasible loses | by cv (ties count)
    expected = [True, True, True, False, True, False, False]
    assert better_or_equal(f1, cv1, f2, cv2).tolist() == expected


# -- SaDE.solve with a synthetic function ----------------------------------------------------


def sphere(X):
    f = np.sum(X**2, axis=1)
    return f, np.zeros(len(X)), np.arange(len(X), dtype=float)[:, None]


def test_sade_solves_a_sphere_inside_the_bounds_and_is_deterministic():
    lower, upper = -5.0 * np.ones(4), 5.0 * np.ones(4)
    seen = []

    def func(X):
        seen.append(X.copy())
        return sphere(X)

    res = SaDE(population=20, generations=150, F0=0.5, CR=0.9).solve(func, lower, upper, np.random.default_rng(1))
    assert res.nfev == 20 * 151 and res.nit == 150 and res.success
    assert res.fun < 1e-3
    assert all(((X >= lower) & (X <= upper)).all() for X in seen)  # every evaluated trial in the box
    again = SaDE(population=20, generations=150, F0=0.5, CR=0.9).solve(sphere, lower, upper, np.random.default_rng(1))
    assert np.array_equal(res.x, again.x)


def test_sade_selection_is_one_to_one():
    """Each trial competes with its own parent only, and replaces it when better or equal
    by the feasibility rules; the population slot keeps its (f, cv, aux) together."""
    rng = np.random.default_rng(5)
    lower, upper = np.zeros(3), np.ones(3)
    state = {}

    def func(X):
        # cv > 0 on half the box, f = sum: mixes feasible and infeasible comparisons
        cv = np.maximum(0.0, X[:, 0] - 0.5)
        f = X.sum(axis=1)
        return f, cv, X[:, :1].copy()  # aux = first gene, to check it travels with its row

    history = []

    def callback(p):
        history.append((p.X.copy(), p.f.copy(), p.cv.copy(), p.aux.copy()))

    SaDE(population=10, generations=30, F0=0.3, CR=0.5).solve(func, lower, upper, rng, callback=callback)
    assert len(history) == 31
    for (X0, f0, cv0, _), (X1, f1, cv1, aux1) in zip(history, history[1:]):
        changed = ~np.all(X0 == X1, axis=1)
        # a replaced slot holds a candidate at least as good as the parent it replaced
        assert better_or_equal(f1, cv1, f0, cv0).all()
        # a slot either keeps its parent or takes a trial: never another member of the population
        for k in np.flatnonzero(changed):
            assert not any(np.array_equal(X1[k], X0[m]) for m in range(len(X0)))
        assert np.array_equal(aux1[:, 0], X1[:, 0])
        f_check, cv_check, _ = func(X1)
        assert np.array_equal(f_check, f1) and np.array_equal(cv_check, cv1)
    assert any(not np.array_equal(a[0], b[0]) for a, b in zip(history, history[1:]))


def test_sade_rejects_a_worse_trial_and_takes_an_equal_one():
    """With f constant every trial ties, so every slot is replaced each generation;
    with f rising in time (trials always worse) no slot ever changes."""
    lower, upper = np.zeros(2), np.ones(2)

    def tie(X):
        return np.zeros(len(X)), np.zeros(len(X)), np.zeros((len(X), 1))

    snaps = []
    SaDE(population=6, generations=3, CR=1.0).solve(tie, lower, upper, np.random.default_rng(2),
                                                   callback=lambda p: snaps.append(p.X.copy()))
    for a, b in zip(snaps, snaps[1:]):
        assert (~np.all(a == b, axis=1)).all()

    calls = [0]

    def worse(X):
        calls[0] += 1
        return np.full(len(X), float(calls[0])), np.zeros(len(X)), np.zeros((len(X), 1))

    snaps = []
    SaDE(population=6, generations=3, CR=1.0).solve(worse, lower, upper, np.random.default_rng(2),
                                                   callback=lambda p: snaps.append(p.X.copy()))
    assert all(np.array_equal(snaps[0], s) for s in snaps)


def test_sade_mutation_uses_the_eq_20_factor():
    """With CR = 1 and a bound box large enough that nothing is redrawn, generation 1's
    trials are exactly X[r0] + F(1) (X[r1] - X[r2]) for the donors the RNG draws."""
    lower, upper = -1e6 * np.ones(3), 1e6 * np.ones(3)
    NP, F0 = 8, 0.4
    x0 = np.random.default_rng(9).uniform(-1, 1, size=(NP, 3))
    trials = []

    def func(X):
        trials.append(X.copy())
        return sphere(X)

    rng = np.random.default_rng(4)
    SaDE(population=NP, generations=1, F0=F0, CR=1.0).solve(func, lower, upper, rng, x0=x0)
    # replay the solver's draws: the initial uniform population, then the donors
    replay = np.random.default_rng(4)
    replay.uniform(lower, upper, size=(NP, 3))
    r = distinct_others(replay, NP, 3)
    F = mutation_factor(1, 1, F0)
    assert F == pytest.approx(F0 * 2.0)  # Gm = 1: the first generation is the last
    expected = x0[r[:, 0]] + F * (x0[r[:, 1]] - x0[r[:, 2]])
    np.testing.assert_allclose(trials[1], expected, rtol=1e-12, atol=1e-12)
