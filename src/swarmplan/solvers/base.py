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

A run ends when its budget of evaluations is used, when the callback asks (or Ctrl-C
comes), or, with a :class:`Convergence` rule, once the best feasible value has stopped
improving; :attr:`SolverResult.stop` says which.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field
from typing import Callable, Literal, Protocol

import numpy as np

Func = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]
Callback = Callable[["Progress"], bool | None]
#: Why a run ended: its budget was used, it had converged, the callback asked, Ctrl-C.
Stop = Literal["budget", "converged", "callback", "interrupted"]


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
    stop: Stop = "budget"


@dataclass(frozen=True)
class Convergence:
    """Stop rule: the run has converged when its best feasible value improved by less
    than ``tol`` (relative) over the last ``window`` evaluations.

    The window only counts from the first feasible candidate on, so a run never stops
    before it has one (unless its budget ends first); the budget stays the cap.

    Parameters
    ----------
    window : int, evaluations (>= 1)
    tol : float, relative improvement (>= 0) that still counts as progress
    value : optional ``Progress -> float | None``, the value watched (``None``: no
        feasible candidate yet); default the smallest ``f`` among candidates with
        ``cv <= 0``.  A caller whose ``cv`` does not say feasibility (a penalty folded
        into ``f``) says here what is feasible.
    """

    window: int
    tol: float = 1e-4
    value: Callable[["Progress"], float | None] | None = field(default=None, compare=False)

    def __post_init__(self):
        if int(self.window) < 1:
            raise ValueError(f"window: must be >= 1 evaluations, not {self.window}")
        if not (self.tol >= 0 and math.isfinite(self.tol)):
            raise ValueError(f"tol: must be a finite number >= 0, not {self.tol}")

    def watcher(self) -> "_Watcher":
        return _Watcher(self)


class _Watcher:
    """State of a :class:`Convergence` rule during one run."""

    def __init__(self, rule: Convergence):
        self.rule = rule
        self.nfev: list[int] = []  # after each generation since the first feasible one
        self.best: list[float] = []  # best value so far at those points

    def converged(self, state: "Progress") -> bool:
        """Record the state after a generation; True once the rule says stop."""
        rule = self.rule
        v = rule.value(state) if rule.value is not None else best_feasible(state.f, state.cv)
        if v is None or not math.isfinite(v):
            if not self.best:
                return False
            v = self.best[-1]
        now = min(v, self.best[-1]) if self.best else float(v)
        self.nfev.append(state.nfev)
        self.best.append(now)
        then = state.nfev - rule.window
        if then < self.nfev[0]:
            return False  # not a whole window since the first feasible candidate
        old = self.best[bisect.bisect_right(self.nfev, then) - 1]
        return old - now <= rule.tol * abs(now)


class Solver(Protocol):
    """What the planner relies on; :class:`EvolutionarySolver` implements it."""

    name: str
    max_evaluations: int
    convergence: Convergence | None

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
    budget of ``max_evaluations`` is used, the callback asks to stop, Ctrl-C comes or,
    when :attr:`convergence` is set, the run has converged.  A generation never
    overruns the budget.
    """

    name = "abstract"
    max_evaluations: int
    #: Stop rule checked after every generation (``None``: run the whole budget).
    convergence: Convergence | None = None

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
        watch = self.convergence.watcher() if self.convergence is not None else None
        pop = evaluate(func, X)
        nfev, G, reason = n0, 0, "budget"
        try:
            state = progress(0, nfev, pop)
            while True:
                if notify(callback, state):
                    reason = "callback"
                    break
                if D == 0 or nfev >= self.max_evaluations:
                    break
                if watch is not None and watch.converged(state):
                    reason = "converged"
                    break
                G += 1
                pop, used = self.generation(G, pop, func, lower, upper, rng, nfev, self.max_evaluations - nfev)
                nfev += used
                state = progress(G, nfev, pop)
        except KeyboardInterrupt:
            reason = "interrupted"
        return final_result(pop.X, pop.f, pop.cv, nfev, G, reason == "interrupted",
                            f"{self._why(reason)}: {G} generations, {nfev} evaluations", self.extra(pop), stop=reason)

    def _why(self, reason: Stop) -> str:
        if reason == "converged":
            c = self.convergence
            return f"converged (best improved less than {c.tol:g} over the last {c.window} evaluations)"
        return {"budget": "budget used", "callback": "stopped by the caller"}.get(reason, reason)


def progress(generation: int, nfev: int, pop: Population) -> Progress:
    """The state after a generation, as the callback and the stop rule see it."""
    return Progress(generation, nfev, pop.X, pop.f, pop.cv, pop.aux, best_index(pop.f, pop.cv))


def notify(callback: Callback | None, state: Progress) -> bool:
    """Hand the state to the callback (if any); True when it asks to stop."""
    return callback is not None and bool(callback(state))


def best_feasible(f: np.ndarray, cv: np.ndarray) -> float | None:
    """The smallest ``f`` among candidates with ``cv <= 0``; None when there is none."""
    feas = cv <= 0.0
    return float(f[feas].min()) if feas.any() else None


def final_result(X: np.ndarray, f: np.ndarray, cv: np.ndarray, nfev: int, nit: int, interrupted: bool,
                 message: str, extra: dict | None = None, stop: Stop | None = None) -> SolverResult:
    """The result of a run that ended with population ``X`` (n, D) and its ``f``, ``cv``."""
    b = best_index(f, cv)
    return SolverResult(
        x=X[b].copy(), fun=float(f[b]), cv=float(cv[b]), nfev=nfev, nit=nit,
        success=bool(cv[b] <= 0.0) and not interrupted,
        message="interrupted" if interrupted else message,
        interrupted=interrupted, extra=dict(extra or {}),
        stop="interrupted" if interrupted else (stop or "budget"),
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
