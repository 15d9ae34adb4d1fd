"""What every solver shares: the result object and the feasibility rules.

A solver minimises a black box ``func(X) -> (f, cv, aux)`` over a box ``[lower, upper]``:

- ``X``: array (n_pop, D), a whole population per call;
- ``f``: array (n_pop,), the value to minimise;
- ``cv``: array (n_pop,), total constraint violation, >= 0, zero when feasible;
- ``aux``: array (n_pop, k) of anything the caller wants carried along with each
  candidate (the solver selects its rows with the candidates and hands it to the
  callback; it never reads it).

Candidates are compared by feasibility rules (Deb; Lampinen for DE): a feasible
candidate beats an infeasible one, two feasible ones compare by ``f``, two infeasible
ones by ``cv``.  With ``cv`` identically zero this is plain comparison of ``f``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Protocol

import numpy as np

Func = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]
Callback = Callable[["Progress"], bool | None]


@dataclass
class Progress:
    """State handed to the callback after each generation (return True to stop)."""

    generation: int
    nfev: int
    X: np.ndarray
    f: np.ndarray
    cv: np.ndarray
    aux: np.ndarray
    best: int


@dataclass
class SolverResult:
    """Outcome of a run, in the spirit of ``scipy.optimize.OptimizeResult``."""

    x: np.ndarray
    fun: float
    cv: float
    nfev: int
    nit: int
    success: bool
    message: str
    interrupted: bool = False
    extra: dict = field(default_factory=dict)


class Solver(Protocol):
    """What the planner relies on; :class:`EvolutionarySolver` implements it."""

    name: str
    max_evaluations: int

    def initial_size(self, dim: int) -> int:
        """Size of the first population for a problem of ``dim`` genes."""

    def solve(self, func: Func, lower: np.ndarray, upper: np.ndarray, rng: np.random.Generator, *,
              callback: Callback | None = None, x0: np.ndarray | None = None) -> SolverResult: ...


@dataclass
class Population:
    """The current population and what ``func`` said of it; arrays with ``n`` rows."""

    X: np.ndarray  # (n, D)
    f: np.ndarray  # (n,)
    cv: np.ndarray  # (n,)
    aux: np.ndarray  # (n, k)

    def replace(self, rows: np.ndarray, other: "Population", take: np.ndarray) -> None:
        """Rows ``rows[take]`` become ``other``'s rows ``take`` (one-to-one selection)."""
        t = rows[take]
        self.X[t], self.f[t], self.cv[t], self.aux[t] = other.X[take], other.f[take], other.cv[take], other.aux[take]

    def subset(self, rows: np.ndarray) -> "Population":
        return Population(self.X[rows], self.f[rows], self.cv[rows], self.aux[rows])


def evaluate(func: Func, X: np.ndarray) -> Population:
    f, cv, aux = func(X)
    return Population(X, np.asarray(f, dtype=float), np.asarray(cv, dtype=float), np.asarray(aux))


class EvolutionarySolver:
    """The loop every population solver shares; subclasses write one generation.

    :meth:`solve` draws the first population uniformly in the box (rows of ``x0``
    replace its first rows), evaluates it, then calls :meth:`generation` until the
    budget of ``max_evaluations`` is used, the callback asks to stop or Ctrl-C comes.
    A generation never overruns the budget.
    """

    name = "abstract"
    max_evaluations: int

    def initial_size(self, dim: int) -> int:
        raise NotImplementedError

    def start(self, dim: int, rng: np.random.Generator) -> None:
        """Reset the solver's adaptive state before a run."""

    def generation(self, G: int, pop: Population, func: Func, lower: np.ndarray, upper: np.ndarray,
                   rng: np.random.Generator, nfev: int, budget: int) -> tuple[Population, int]:
        """Generation ``G`` (1-based) from ``pop``; returns the next population and the
        evaluations it used (at most ``budget``).  ``nfev`` counts those used so far."""
        raise NotImplementedError

    def extra(self, pop: Population) -> dict:
        """Solver-specific facts for the result (population sizes...)."""
        return {}

    def solve(self, func: Func, lower, upper, rng: np.random.Generator, *,
              callback: Callback | None = None, x0: np.ndarray | None = None) -> SolverResult:
        lower = np.asarray(lower, dtype=float)
        upper = np.asarray(upper, dtype=float)
        D = lower.size
        n0 = self.initial_size(D)
        X = rng.uniform(lower, upper, size=(n0, D))
        if x0 is not None:
            x0 = np.atleast_2d(x0)[:n0]
            X[: len(x0)] = np.clip(x0, lower, upper)
        self.start(D, rng)
        pop = evaluate(func, X)
        nfev, G, interrupted = n0, 0, False
        try:
            stop = notify(callback, 0, nfev, pop.X, pop.f, pop.cv, pop.aux)
            while not stop and D > 0 and nfev < self.max_evaluations:
                G += 1
                pop, used = self.generation(G, pop, func, lower, upper, rng, nfev, self.max_evaluations - nfev)
                nfev += used
                stop = notify(callback, G, nfev, pop.X, pop.f, pop.cv, pop.aux)
        except KeyboardInterrupt:
            interrupted = True
        return final_result(pop.X, pop.f, pop.cv, nfev, G, interrupted,
                            f"finished {G} generations, {nfev} evaluations", self.extra(pop))


def notify(callback: Callback | None, generation: int, nfev: int, X, f, cv, aux) -> bool:
    """Hand the state to the callback (if any); True when it asks to stop."""
    return callback is not None and bool(callback(Progress(generation, nfev, X, f, cv, aux, best_index(f, cv))))


def final_result(X: np.ndarray, f: np.ndarray, cv: np.ndarray, nfev: int, nit: int, interrupted: bool,
                 message: str, extra: dict | None = None) -> SolverResult:
    """The result of a run that ended with population ``X`` (n, D) and its ``f``, ``cv``."""
    b = best_index(f, cv)
    return SolverResult(
        x=X[b].copy(), fun=float(f[b]), cv=float(cv[b]), nfev=nfev, nit=nit,
        success=bool(cv[b] <= 0.0) and not interrupted,
        message="interrupted" if interrupted else message,
        interrupted=interrupted, extra=dict(extra or {}),
    )


def better_or_equal(f1, cv1, f2, cv2) -> np.ndarray:
    """Feasibility rules, elementwise: is candidate 1 at least as good as candidate 2?"""
    feas1 = cv1 <= 0.0
    feas2 = cv2 <= 0.0
    return np.where(feas1 & feas2, f1 <= f2, np.where(feas1 | feas2, feas1, cv1 <= cv2))


def best_index(f: np.ndarray, cv: np.ndarray) -> int:
    """Index of the best candidate by the feasibility rules."""
    feas = cv <= 0.0
    if feas.any():
        return int(np.flatnonzero(feas)[np.argmin(f[feas])])
    return int(np.argmin(cv))


def rank_order(f: np.ndarray, cv: np.ndarray) -> np.ndarray:
    """Indices from best to worst by the feasibility rules."""
    feas = cv <= 0.0
    # Feasible first by f, then infeasible by cv.
    return np.lexsort((np.where(feas, f, 0.0), np.where(feas, 0.0, cv), ~feas))


def distinct_others(rng: np.random.Generator, n: int, k: int) -> np.ndarray:
    """For each of ``n`` targets, ``k`` distinct indices in ``range(n)`` other than itself.

    Each column is drawn uniformly from the indices not yet excluded in its row (the
    target and the earlier columns): a draw ``r`` from ``range(n - 1 - c)`` is mapped
    past the sorted exclusions (``r += r >= e`` for each), which is O(n k^2) instead
    of sorting an (n, n) array of keys.

    Returns
    -------
    int array (n, k)
    """
    if n < k + 1:
        raise ValueError(f"population must be at least {k + 1}")
    out = np.empty((n, k), dtype=np.int64)
    excluded = np.arange(n, dtype=np.int64)[:, None]
    for c in range(k):
        r = rng.integers(0, n - 1 - c, size=n)
        for e in np.sort(excluded, axis=1).T:
            r += r >= e
        out[:, c] = r
        excluded = np.concatenate([excluded, r[:, None]], axis=1)
    return out


def redraw_out_of_bounds(trial: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                         rng: np.random.Generator) -> np.ndarray:
    """The paper's Step 4: genes outside their bounds are drawn again, uniformly inside."""
    bad = (trial < lower) | (trial > upper)
    if bad.any():
        fresh = rng.uniform(np.broadcast_to(lower, trial.shape), np.broadcast_to(upper, trial.shape))
        trial = np.where(bad, fresh, trial)
    return trial
