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

A run is driven a generation at a time (:class:`Run`: ``ask`` the candidates to
evaluate, ``tell`` what ``func`` said of them), by :meth:`EvolutionarySolver.solve` or by
a caller that interleaves several runs.  When it ends is one :class:`Termination`: its
budget of evaluations, a stop the caller requests (Ctrl-C), or its stop rule
(:class:`Convergence` or :class:`Stagnation`); :attr:`SolverResult.stop` says which.
"""

from __future__ import annotations

import bisect
import dataclasses
import math
from dataclasses import dataclass, field
from typing import Callable, Literal, Protocol

import numpy as np

Func = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]
Callback = Callable[["Progress"], None]
#: Why a run ended: its budget was used, it had converged, the caller asked, Ctrl-C.
Stop = Literal["budget", "converged", "requested", "interrupted", "gave up"]  # "gave up": decompose only


@dataclass
class Progress:
    """State after each generation: what the callback, the stop rule and the caller see."""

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


def _check_window(name: str, window, unit: str, tol) -> None:
    """A stop rule's window (>= 1) and relative tolerance (finite, >= 0)."""
    if int(window) < 1:
        raise ValueError(f"{name}: must be >= 1{unit}, not {window}")
    if not (tol >= 0 and math.isfinite(tol)):
        raise ValueError(f"tol: must be a finite number >= 0, not {tol}")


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
        _check_window("window", self.window, " evaluations", self.tol)

    def watcher(self) -> "_Watcher":
        return _Watcher(self)

    def describe(self) -> str:
        return f"best improved less than {self.tol:g} over the last {self.window} evaluations"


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


@dataclass(frozen=True)
class Stagnation:
    """Stop rule: the run has stagnated when its best candidate (by the feasibility rules)
    is feasible and its ``f`` has not improved by more than ``tol`` (relative) for
    ``generations`` generations.

    Parameters
    ----------
    generations : int (>= 1)
    tol : float, relative improvement (>= 0) that counts as progress
    """

    generations: int
    tol: float = 0.0

    def __post_init__(self):
        _check_window("generations", self.generations, "", self.tol)

    def watcher(self) -> "_StagnationWatcher":
        return _StagnationWatcher(self)

    def describe(self) -> str:
        return f"best improved less than {self.tol:g} over the last {self.generations} generations"


class _StagnationWatcher:
    """State of a :class:`Stagnation` rule during one run."""

    def __init__(self, rule: Stagnation):
        self.rule = rule
        self.best = np.inf  # best feasible f that counted as progress
        self.since = 0  # the generation it came

    def converged(self, state: "Progress") -> bool:
        b = state.best
        feasible = state.cv[b] <= 0
        f = float(state.f[b])
        if feasible and f < self.best * (1.0 - self.rule.tol):
            self.best, self.since = f, state.generation
        return bool(feasible and state.generation - self.since >= self.rule.generations)


#: A stop rule: anything with ``watcher()`` (a fresh state per run, answering
#: ``converged(Progress) -> bool`` after each generation) and ``describe()``.
Rule = Convergence | Stagnation


@dataclass(frozen=True)
class Stuck:
    """Restart rule: a run is stuck when none of its candidates is feasible and its
    smallest ``cv`` improved by less than ``tol`` (relative) over the last ``window``
    evaluations.  A run that has found a feasible candidate is never stuck.

    Parameters
    ----------
    window : int, evaluations (>= 1)
    tol : float, relative decrease of the smallest ``cv`` (>= 0) that still counts as
        progress
    """

    window: int
    tol: float = 0.01

    def __post_init__(self):
        _check_window("window", self.window, " evaluations", self.tol)

    def watcher(self) -> "_StuckWatcher":
        return _StuckWatcher(self)

    def describe(self) -> str:
        return f"no feasible candidate and cv improved less than {self.tol:g} over {self.window} evaluations"


class _StuckWatcher:
    """State of a :class:`Stuck` rule during one run."""

    def __init__(self, rule: Stuck):
        self.rule = rule
        self.nfev: list[int] = []
        self.best: list[float] = []

    def stuck(self, state: "Progress") -> bool:
        if (state.cv <= 0.0).any():
            return False
        now = float(state.cv.min())
        now = min(now, self.best[-1]) if self.best else now
        self.nfev.append(state.nfev)
        self.best.append(now)
        then = state.nfev - self.rule.window
        if then < self.nfev[0]:
            return False
        old = self.best[bisect.bisect_right(self.nfev, then) - 1]
        return old - now <= self.rule.tol * now


def solve_restarting(solver: "EvolutionarySolver", func: Func, lower, upper, rng: np.random.Generator, *,
                     stuck: Stuck, termination: Termination | None = None, callback: Callback | None = None,
                     x0: Callable[[int, np.random.Generator], np.ndarray | None] | None = None) -> SolverResult:
    """:meth:`EvolutionarySolver.solve` that starts afresh when a run is :class:`Stuck`.

    Runs one after another on one budget (``termination.max_evaluations``, else the
    solver's), each from a new first population, while the last one is stuck and at
    least two windows of the budget are left; each run ends by ``termination``'s rule
    or request as a single run would.  The best candidate of all runs (feasibility
    rules) is the result.

    Parameters
    ----------
    stuck : when to give up on a run
    x0 : optional ``(restart, rng) -> candidates`` for the first rows of each run's first
        population (``restart`` counts from 0)
    callback : sees every generation of every run, with ``nfev`` and ``generation``
        counted over all runs

    Returns
    -------
    SolverResult, whose ``extra["restarts"]`` counts the runs after the first
    """
    t = termination if termination is not None else Termination()
    budget = solver.max_evaluations if t.max_evaluations is None else int(t.max_evaluations)
    used = generations = restarts = 0
    best: SolverResult | None = None
    while True:
        watch = stuck.watcher()
        left = budget - used
        gave_up = []

        def requested(state, watch=watch, left=left, gave_up=gave_up):
            if t.requested is not None and t.requested(state):
                return True
            if left - state.nfev >= 2 * stuck.window and watch.stuck(state):
                gave_up.append(True)
                return True
            return False

        def shifted(state, used=used, generations=generations):
            if callback is not None:
                callback(dataclasses.replace(state, nfev=state.nfev + used, generation=state.generation + generations))

        run_t = Termination(max_evaluations=left, rule=t.rule, requested=requested)
        start = None if x0 is None else x0(restarts, rng)
        res = solver.solve(func, lower, upper, rng, termination=run_t, callback=shifted, x0=start)
        used += res.nfev
        generations += res.nit
        if best is None or _better(res, best):
            best = res
        if not gave_up or res.interrupted:
            break
        restarts += 1
    why = res.stop
    extra = dict(best.extra, restarts=restarts)
    message = res.message if not restarts else f"{res.message} ({restarts} restarts after runs that were stuck)"
    return dataclasses.replace(best, nfev=used, nit=generations, extra=extra, stop=why, message=message,
                               interrupted=res.interrupted, success=best.success and not res.interrupted)


def _better(a: SolverResult, b: SolverResult) -> bool:
    """Is result ``a`` better than ``b`` by the feasibility rules?"""
    if (a.cv <= 0.0) != (b.cv <= 0.0):
        return a.cv <= 0.0
    return a.fun < b.fun if a.cv <= 0.0 else a.cv < b.cv


@dataclass(frozen=True)
class Termination:
    """When a run ends: the first of its budget, a stop the caller requests and its rule.

    After each generation (the first population included) the run checks, in this
    order: ``requested(state)`` (the caller: Ctrl-C, an outer budget), the budget (or a
    problem without genes), then ``rule``.  Ctrl-C that interrupts a generation ends the
    run too (:attr:`SolverResult.interrupted`).  A generation never overruns the budget
    (SaDE's generations all have NP trials: give it a multiple of NP).

    Parameters
    ----------
    max_evaluations : int or None, the budget of the run; None: the solver's own
        (:attr:`EvolutionarySolver.max_evaluations`).  L-SHADE's population reduction
        is scheduled over it.
    rule : optional stop rule (:class:`Convergence`, :class:`Stagnation`); None: run
        the whole budget
    requested : optional ``Progress -> bool``, True to stop now
    """

    max_evaluations: int | None = None
    rule: Rule | None = None
    requested: Callable[["Progress"], bool] | None = field(default=None, compare=False)

    def __post_init__(self):
        if self.max_evaluations is not None and int(self.max_evaluations) < 1:
            raise ValueError(f"max_evaluations: must be >= 1, not {self.max_evaluations}")


class Solver(Protocol):
    """What the planner relies on; :class:`EvolutionarySolver` implements it."""

    name: str
    max_evaluations: int

    def initial_size(self, dim: int, budget: int | None = None) -> int:
        """Size of the first population for a problem of ``dim`` genes and a run of
        ``budget`` evaluations (None: :attr:`max_evaluations`)."""

    def start(self, lower: np.ndarray, upper: np.ndarray, rng: np.random.Generator, *,
              x0: np.ndarray | None = None, termination: Termination | None = None) -> "Run": ...

    def solve(self, func: Func, lower: np.ndarray, upper: np.ndarray, rng: np.random.Generator, *,
              termination: Termination | None = None, callback: Callback | None = None,
              x0: np.ndarray | None = None) -> SolverResult: ...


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


def _told(X: np.ndarray, f, cv, aux) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    f, cv, aux = np.asarray(f, dtype=float), np.asarray(cv, dtype=float), np.asarray(aux)
    if f.shape != (len(X),) or cv.shape != (len(X),) or len(aux) != len(X):
        raise ValueError(f"func: one f, cv and aux row per candidate ({len(X)}), not {f.shape}, {cv.shape}, "
                         f"{len(aux)}")
    return f, cv, aux


class Run:
    """One run of an :class:`EvolutionarySolver`, a generation at a time (ask/tell).

    ::

        run = solver.start(lower, upper, rng, x0=x0, termination=Termination(rule=rule))
        while (X := run.ask()) is not None:   # (n, D) candidates, None once it has ended
            state = run.tell(*func(X))        # f (n,), cv (n,), aux (n, k) -> Progress
        result = run.result()

    The first :meth:`ask` is the initial population (drawn uniformly in the box when
    the run starts; rows of ``x0`` replace its first rows); each later one the trials
    of the next generation.  Several runs may be driven in turn: each holds its own
    population and adaptive state and draws from the ``rng`` it was given, in the order
    its steps are taken.

    Attributes
    ----------
    pop : Population or None (before the first :meth:`tell`)
    nfev, generation : evaluations told, generations completed
    budget : evaluations this run may use
    stop : why it ended (None while it runs)
    state : the solver's adaptive state for this run (see :meth:`EvolutionarySolver.new_state`)
    """

    def __init__(self, solver: "EvolutionarySolver", lower, upper, rng: np.random.Generator,
                 x0: np.ndarray | None = None, termination: Termination | None = None):
        self.solver = solver
        self.lower = np.asarray(lower, dtype=float)
        self.upper = np.asarray(upper, dtype=float)
        self.rng = rng
        self.termination = termination if termination is not None else Termination()
        t = self.termination
        self.budget = solver.max_evaluations if t.max_evaluations is None else int(t.max_evaluations)
        D = self.lower.size
        n0 = solver.initial_size(D, self.budget)
        X = rng.uniform(self.lower, self.upper, size=(n0, D))
        if x0 is not None:
            x0 = np.atleast_2d(x0)[:n0]
            X[: len(x0)] = np.clip(x0, self.lower, self.upper)
        self.state = solver.new_state(D, n0)
        self._watch = t.rule.watcher() if t.rule is not None else None
        self._asked: np.ndarray | None = X
        self.pop: Population | None = None
        self.nfev = 0
        self.generation = 0
        self.stop: Stop | None = None

    @property
    def done(self) -> bool:
        return self.stop is not None

    def ask(self) -> np.ndarray | None:
        """The candidates (n, D) to evaluate next, or None once the run has ended.
        Asking again before :meth:`tell` gives the same candidates."""
        if self.stop is not None:
            return None
        if self._asked is None:
            self.generation += 1
            self._asked = self.solver.trials(self)
        return self._asked

    def tell(self, f, cv, aux) -> Progress:
        """What ``func`` said of the last candidates asked: ``f``, ``cv`` (n,), ``aux``
        (n, k).  Returns the state after the generation; the run then checks its
        :class:`Termination`."""
        X, self._asked = self._asked, None
        if X is None:
            raise RuntimeError("tell: nothing was asked")
        told = Population(X, *_told(X, f, cv, aux))
        self.pop = told if self.pop is None else self.solver.select(self, told)
        self.nfev += len(X)
        state = progress(self.generation, self.nfev, self.pop)
        self.stop = self._ended(state)
        return state

    def interrupt(self) -> None:
        """End the run now (Ctrl-C during a generation); its result is the last population."""
        self._asked = None
        self.stop = "interrupted"

    def _ended(self, state: Progress) -> Stop | None:
        t = self.termination
        if t.requested is not None and t.requested(state):
            return "requested"
        if self.lower.size == 0 or self.nfev >= self.budget:
            return "budget"
        if self._watch is not None and self._watch.converged(state):
            return "converged"
        return None

    def result(self) -> SolverResult:
        """The run's outcome (its best candidate so far, while it runs)."""
        if self.pop is None:
            raise RuntimeError("result: the first population was not told yet")
        pop, why = self.pop, self.stop or "budget"
        return final_result(pop.X, pop.f, pop.cv, self.nfev, self.generation, why == "interrupted",
                            f"{self._why(why)}: {self.generation} generations, {self.nfev} evaluations",
                            self.solver.extra(self), stop=why)

    def _why(self, reason: Stop) -> str:
        if reason == "converged":
            return f"converged ({self.termination.rule.describe()})"
        return {"budget": "budget used", "requested": "stopped by the caller"}.get(reason, reason)


class EvolutionarySolver:
    """What every population solver shares; subclasses write one generation.

    A solver is its settings only: every run (:meth:`start`, :meth:`solve`) holds its
    own state, so one solver serves any number of runs, one after another or
    interleaved.  A subclass writes :meth:`trials` (the next generation's candidates)
    and :meth:`select` (the next population from them, once evaluated), keeping its
    adaptive state in :meth:`new_state`'s object.
    """

    name = "abstract"
    #: Default budget of a run (its :class:`Termination` may say another).
    max_evaluations: int

    def initial_size(self, dim: int, budget: int | None = None) -> int:
        raise NotImplementedError

    def new_state(self, dim: int, size: int):
        """The adaptive state of a new run (``size``: its first population's); None if none."""
        return None

    def trials(self, run: Run) -> np.ndarray:
        """Candidates (m, D) of generation ``run.generation`` (1-based) from ``run.pop``;
        at most ``run.budget - run.nfev`` of them."""
        raise NotImplementedError

    def select(self, run: Run, trial: Population) -> Population:
        """The next population from ``run.pop`` and the evaluated ``trial`` (what
        :meth:`trials` asked); ``run.nfev`` still counts the evaluations before them."""
        raise NotImplementedError

    def extra(self, run: Run) -> dict:
        """Solver-specific facts for the result (population sizes...)."""
        return {}

    def start(self, lower, upper, rng: np.random.Generator, *, x0: np.ndarray | None = None,
              termination: Termination | None = None) -> Run:
        """A new run in the box ``[lower, upper]`` (D,), stepped with :meth:`Run.ask` and
        :meth:`Run.tell`."""
        return Run(self, lower, upper, rng, x0, termination)

    def solve(self, func: Func, lower, upper, rng: np.random.Generator, *, termination: Termination | None = None,
              callback: Callback | None = None, x0: np.ndarray | None = None) -> SolverResult:
        """Run to the end: ask, evaluate with ``func``, tell, hand each state to
        ``callback``, until the :class:`Termination` says stop or Ctrl-C comes."""
        run = self.start(lower, upper, rng, x0=x0, termination=termination)
        try:
            while (X := run.ask()) is not None:
                state = run.tell(*func(X))
                if callback is not None:
                    callback(state)
        except KeyboardInterrupt:
            if run.pop is None:
                raise
            run.interrupt()
        return run.result()


def progress(generation: int, nfev: int, pop: Population) -> Progress:
    """The state after a generation, as the callback and the stop rule see it."""
    return Progress(generation, nfev, pop.X, pop.f, pop.cv, pop.aux, best_index(pop.f, pop.cv))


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
