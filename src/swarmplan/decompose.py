"""Conflict-driven decomposition: plan a swarm by repairing its conflicts one group at a time.

One differential evolution over every waypoint of every vehicle (D = 2 sum n_i) stops
finding feasible plans at a few dozen vehicles, although the shortest paths are almost
right: what fails are local conflicts between a few vehicles.  So:

1. start from each vehicle's shortest fence-respecting path (fitted to its n_i
   waypoints): the ATT is then at its lower bound, up to the fitting;
2. measure the whole plan and list its conflicts: vehicles whose own fences or turns
   fail, pairs that come too close or lose their link;
3. group the conflicts (vehicles sharing a conflict join one group, at most
   :data:`GROUP_MAX` vehicles) and repair each group in turn: a solver optimises only
   the group's waypoints (ATT under feasibility rules) while every other vehicle holds
   its path (:class:`~swarmplan.problem.SubProblem`: the cost of a candidate is
   O(k N) pair checks, not O(N^2));
   Before each repair the group's vehicles are re-placed one at a time against every
   other vehicle (:func:`_replace`: the priority re-ordering of prioritised planning),
   then its geometric detours are tried (:func:`detour_candidates`:
   waypoints moved sideways, around the conflict point, to an island's far side or
   another gap, or lengthening the route after a crossing so the vehicle passes it
   earlier); the cheapest that clears the group's conflicts replaces the repair, else
   the repair starts from the detour that leaves the least violation;
4. repeat until no conflict is left or the budget is spent.  A group that stays in
   conflict grows by the vehicles that constrain it most, and its budget doubles; after
   :data:`GIVE_UP_TRIES` failed repairs it is given up.  Once only such groups are left,
   each is **restarted** while budget remains (:func:`_restart`, each round with more
   of the vehicles that constrain it most, and :data:`RESTART_ROUNDS` more once that
   neighbourhood stops growing): it and those vehicles are put back on their shortest
   routes and placed again one at a time, in a random order; a restart that leaves the
   whole plan fewer conflicts is kept and the repairs go on.  What is still in conflict
   then is reported in :attr:`Outcome.given_up`;
5. once feasible, polish: the vehicles furthest above their shortest time are re-optimised
   alone (:func:`_polish`), then priority swaps (:func:`_swap`) give a vehicle that a late
   place left on a long detour its shortest route back and move the few vehicles in its
   way instead, when that lowers the ATT.

With an arrival window (``Scenario.arrival_window_s``) each vehicle's hold is one more
gene of its own: a placement that fails first tries its route with each hold of
:func:`hold_steps` (:func:`_hold_scan`: leaving later costs no travel time), the
detours try them too, and the repairs search the hold with the waypoints.

Departures couple everybody only through the slowest vehicle (eq. 14); a repair that
changes which vehicle is slowest shifts every departure alike, which leaves the pairs
of held vehicles as they were (exactly so for the continuous check; the discrete
check's samples move, which the whole-plan measurement after every repair catches).
The final plan is measured whole, exactly.

The solver used on each group is any :class:`~swarmplan.solvers.Solver` (L-SHADE by
default); it sees a black box and bounds, as in a joint run.  One solver serves every
repair: each repair is a run of its own (:meth:`~swarmplan.solvers.EvolutionarySolver.start`)
with its own budget and stop rule.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .problem import Objective, Problem
from .solvers import Solver, SolverResult, Stagnation, Termination

#: Most vehicles repaired together (a group of conflicts that would be larger is split).
GROUP_MAX = 6
#: Most vehicles a group grows to after failed repairs.
GROUP_GROWN_MAX = 12
#: Evaluations per gene for one repair (doubled after each failed repair of a group).
EVALS_PER_GENE = 120
#: A repair stops early once feasible and its best ATT has not improved by more than
#: this fraction over :data:`PATIENCE` generations (:data:`REPAIR_RULE`).
IMPROVEMENT_TOL = 1e-7
PATIENCE = 25
REPAIR_RULE = Stagnation(generations=PATIENCE, tol=IMPROVEMENT_TOL)
#: Attempts to place one vehicle in the prioritised pass.
PLACE_TRIES = 3
#: A repair moves waypoints within this fraction of their vehicle's path length (doubled
#: after each failed repair of the group, up to 8 times).
WINDOW = 0.08
#: Polish vehicles whose travel time exceeds their shortest possible one by this fraction.
POLISH_MIN_EXCESS = 1e-3
#: Sideways moves of a detour, as fractions of the vehicle's path length (both sides).
DETOUR_STEPS = (0.004, 0.01, 0.02, 0.04, 0.07, 0.11, 0.16, 0.22, 0.32, 0.45)
#: Holds a placement or a detour tries on a vehicle's current route (with an arrival
#: window: waiting at the start costs no travel time): 0 to the window evenly, in steps of
#: :data:`HOLD_STEP_S` seconds, or more when that would take over :data:`HOLD_TRIES` holds
#: (a window over 300 s: steps of window / 150) (:func:`hold_steps`).
HOLD_STEP_S = 2.0
HOLD_TRIES = 151
#: Candidates the detours and hold scans measure at once: their pair arrays are (batch,
#: pairs), and a group's detours with holds number in the thousands.
BATCH = 256
#: Failed repairs of one group after which its conflicts are given up (and reported).
GIVE_UP_TRIES = 3
#: Once only given-up groups are left, rounds of restarts (:func:`_restart`) while budget
#: remains; round r re-plans a group with the r * :data:`RESTART_NEIGHBOURS` vehicles that
#: constrain it most (at most :data:`GROUP_GROWN_MAX` vehicles in all).
RESTART_ROUNDS = 4
RESTART_NEIGHBOURS = 2
#: Priority swaps (:func:`_swap`): vehicles this far above their shortest time (fraction)
#: get their original route back when at most :data:`SWAP_BLOCKERS_MAX` vehicles block
#: it; at most :data:`SWAP_ROUNDS` passes over the swarm.
SWAP_MIN_EXCESS = 0.03
SWAP_BLOCKERS_MAX = 6
SWAP_ROUNDS = 2


@dataclass
class Conflicts:
    """What fails in one whole candidate.

    Attributes
    ----------
    own : (n,) metres of geo-fence and turning violation per vehicle
    pair : (P,) metres of collision and link violation per pair
    pair_i, pair_j : (P,) the pairs' vehicles
    """

    own: np.ndarray
    pair: np.ndarray
    pair_i: np.ndarray
    pair_j: np.ndarray
    lengths: np.ndarray | None = None  # (n,) metres, each measured path
    att: float = np.nan
    fitness: float = np.nan

    @property
    def count(self) -> int:
        return int((self.own > 0).sum() + (self.pair > 0).sum())

    def vehicles(self) -> np.ndarray:
        """Vehicles involved in any conflict, (k,)."""
        bad = self.own > 0
        q = self.pair > 0
        bad[self.pair_i[q]] = True
        bad[self.pair_j[q]] = True
        return np.flatnonzero(bad)

    def groups(self, limit: int = GROUP_MAX) -> list[list[int]]:
        """Vehicles to repair together, worst conflicts first.

        Conflicts are taken by decreasing violation; one joins the group of any vehicle
        it shares, unless the group would exceed ``limit`` vehicles (it then waits for
        the next round).  Groups are returned by decreasing total violation.
        """
        items = [(float(v), (int(k),)) for k, v in enumerate(self.own) if v > 0]
        items += [(float(self.pair[q]), (int(self.pair_i[q]), int(self.pair_j[q])))
                  for q in np.flatnonzero(self.pair > 0)]
        items.sort(key=lambda t: -t[0])
        member: dict[int, int] = {}
        groups: list[set[int]] = []
        weight: list[float] = []
        for v, vehicles in items:
            touched = sorted({member[k] for k in vehicles if k in member})
            merged = set(vehicles).union(*(groups[g] for g in touched))
            if len(merged) > limit:
                continue
            if touched:
                g = touched[0]
                for other in touched[1:]:
                    groups[other] = set()
                    weight[g] += weight[other]
                    weight[other] = 0.0
            else:
                g = len(groups)
                groups.append(set())
                weight.append(0.0)
            groups[g] = merged
            weight[g] += v
            for k in merged:
                member[k] = g
        order = sorted((g for g in range(len(groups)) if groups[g]), key=lambda g: -weight[g])
        return [sorted(groups[g]) for g in order]


def conflicts(problem: Problem, x: np.ndarray) -> Conflicts:
    """Measure one whole candidate (D,) and list what fails."""
    ev = problem.evaluate(np.asarray(x, dtype=float)[None, :])
    # The evaluation's own columns: in a flow, a leg that cannot be flown counts under turning.
    return Conflicts(own=ev.violation[0, :, 0] + ev.violation[0, :, 1],
                     pair=ev.pair_collision[0] + ev.pair_link[0],
                     pair_i=problem.tables.pair_i, pair_j=problem.tables.pair_j, lengths=ev.raw.length[0],
                     att=float(ev.att[0]), fitness=float(ev.fitness[0]))


def margins(problem: Problem, x: np.ndarray, vehicles, lengths: np.ndarray) -> np.ndarray:
    """For each vehicle, how tightly it constrains ``vehicles``: (n,) metres.

    The smallest margin (separation above its limit, link range left) over the pairs
    between a vehicle and a member of ``vehicles``; ``inf`` for members themselves and
    for vehicles that share no checked pair with them.
    """
    sub = problem.restrict(vehicles, x, lengths)
    ev = sub.evaluate(x[sub.genes][None, :], exact=True)
    q = sub.pairs
    col, link = problem.limits.margins(ev.raw.dmin[0], ev.raw.dmax[0], q)
    m = np.minimum(col, link)
    out = np.full(len(problem.scenario.platforms), np.inf)
    i, j = sub.members[sub.tables.pair_i], sub.members[sub.tables.pair_j]
    free = np.zeros(len(out), dtype=bool)
    free[sub.platforms] = True
    other = np.where(free[i], j, i)
    ok = ~free[other]
    np.minimum.at(out, other[ok], m[ok])
    return out


@dataclass
class Outcome:
    """The end of a decomposed search."""

    x: np.ndarray
    nfev: int
    rounds: int
    repairs: int
    conflicts_left: int
    interrupted: bool
    message: str
    history: dict = field(default_factory=dict)
    polished: int = 0
    swapped: int = 0  # priority swaps kept (:func:`_swap`)
    given_up: list = field(default_factory=list)  # groups (vehicle indices) left in conflict after GIVE_UP_TRIES


def repair_start(sub, x_sub: np.ndarray, size: int, rng: np.random.Generator, scale: np.ndarray,
                 jitter: float = 0.03) -> np.ndarray:
    """Candidates around the group's current waypoints: the current ones first, then
    copies jittered by up to ``jitter`` times each vehicle's path length (``scale``)."""
    spread = np.linspace(0.0, jitter, size)[:, None]
    X = x_sub + spread * scale * rng.standard_normal((size, x_sub.size))
    return np.clip(X, sub.lower, sub.upper)


@dataclass
class _Search:
    """What every step of one decomposed search shares: the whole problem, the solver
    and the randomness, the scale of each gene, the caller's hooks, and the evaluations
    counted so far against the cap (``nfev``, updated as the steps use them)."""

    problem: Problem
    solver: Solver
    rng: np.random.Generator
    gene_scale: np.ndarray  # (D,) each gene's vehicle's path length (metres), or the window (a hold, s)
    seed_fraction: float
    cap: int
    progress: Callable[[dict], None] | None
    should_stop: Callable[[], bool]
    nfev: int = 0

    @property
    def left(self) -> int:
        """Evaluations left under the cap."""
        return self.cap - self.nfev


def solve_decomposed(problem: Problem, x0: np.ndarray, rng: np.random.Generator, *,
                     solver: Solver, max_evaluations: int,
                     shortest_s: np.ndarray | None = None, seed_fraction: float = 0.75,
                     progress: Callable[[dict], None] | None = None,
                     should_stop: Callable[[], bool] = lambda: False) -> Outcome:
    """Repair the conflicts of ``x0`` group by group (see the module docstring).

    Parameters
    ----------
    problem : Problem (the search's, with its clearance)
    x0 : (D,) the starting candidate (fitted shortest paths)
    rng : the only source of randomness
    solver : the solver of every repair (each a run with its own budget in evaluations)
    max_evaluations : cap on candidate evaluations over all repairs
    shortest_s : (n,) each vehicle's shortest possible travel time, seconds; when given,
        a feasible plan is polished: the vehicles furthest above it are re-optimised
        alone (from their current route and from ``x0``'s), while budget remains
    seed_fraction : share of a repair's first population built around the current paths
    progress : called after each repair generation with a dict (evaluations,
        max_evaluations, conflicts, settled, vehicles, best_att, status)
    should_stop : polled after every generation (Ctrl-C)
    """
    x = np.asarray(x0, dtype=float).copy()
    n = len(problem.scenario.platforms)
    tb = problem.tables
    lengths = problem.evaluate(x[None, :]).raw.length[0]
    ctx = _Search(problem, solver, rng, problem.gene_scale(lengths), seed_fraction, max_evaluations,
                  progress, should_stop, nfev=1)
    rounds = repairs = 0
    failures: dict[tuple, int] = {}
    history = {"nfev": [], "conflicts": [], "best_att": [], "best_fitness": [], "feasible_fraction": [],
               "first_feasible_generation": None}
    interrupted = False
    state = conflicts(problem, x)

    def record(c: Conflicts) -> None:
        history["nfev"].append(ctx.nfev)
        history["conflicts"].append(c.count)
        history["best_fitness"].append(c.fitness)
        history["best_att"].append(c.att if c.count == 0 else None)
        history["feasible_fraction"].append(1.0 if c.count == 0 else 0.0)
        if c.count == 0 and history["first_feasible_generation"] is None:
            history["first_feasible_generation"] = len(history["nfev"]) - 1

    record(state)
    lengths0 = state.lengths.copy()  # of the shortest routes (x0)
    if state.count:
        x, interrupted = _prioritised(ctx, x, state)
        state = conflicts(problem, x)
        record(state)
    given_up: set[tuple] = set()
    restarts = flat = 0  # restart rounds, and those in a row whose neighbourhoods could not grow
    hoods: dict[tuple, int] = {}  # each given-up group's last restart neighbourhood, vehicles
    while state.count and ctx.nfev < max_evaluations and not interrupted:
        rounds += 1
        tried = False
        for group in state.groups():
            if ctx.nfev >= max_evaluations or interrupted:
                break
            key = tuple(group)
            tries = failures.get(key, 0)
            if tries >= GIVE_UP_TRIES:
                given_up.add(key)  # a stubborn group: reported, not looped on
                continue
            tried = True
            if tries:
                group = _grown(problem, x, group, tries, state.lengths)
            cv, interrupted = _replace(ctx, x, group, state)
            if cv > 0 and not interrupted:
                cv = _detour(ctx, x, group, state.lengths)
            if cv > 0 and not interrupted:
                sub = _window(problem, x, group, state.lengths, ctx.gene_scale, WINDOW * 2 ** min(tries, 3))
                if sub.dim == 0:
                    failures[key] = GIVE_UP_TRIES
                    continue  # nothing to move: a fixed-path vehicle (its conflict stays)
                budget = min(ctx.left, EVALS_PER_GENE * sub.dim * 2 ** min(tries, 4))
                settled_before = n - len(state.vehicles())
                result, interrupted = _repair(ctx, sub, x, max(budget, 1), state.count, settled_before, n)
                x[sub.genes] = result.x
                cv = result.cv
            repairs += 1
            state = conflicts(problem, x)
            ctx.nfev += 1
            if cv > 0:
                failures[key] = tries + 1
            record(state)
        if not tried:  # every group left has been given up: restart them, or stop
            if flat >= RESTART_ROUNDS or ctx.left <= 0 or interrupted:
                break
            restarts += 1
            kept = grew = False
            for key in sorted(given_up):
                if ctx.left <= 0 or interrupted or not set(state.vehicles().tolist()).intersection(key):
                    continue
                hood = _grown(problem, x, list(key), restarts * RESTART_NEIGHBOURS // 2, state.lengths)
                grew |= len(hood) > hoods.get(key, len(key))
                hoods[key] = len(hood)
                better, interrupted = _restart(ctx, x, x0, lengths0, hood, state)
                if better is not None:
                    state, kept = better, True
                    record(state)
            flat = 0 if grew or kept else flat + 1
            if kept:  # a new plan: its groups are repaired (and restarted) afresh
                failures.clear()
                given_up.clear()
    polished = swapped = 0
    if not state.count and not interrupted and shortest_s is not None:
        x, polished, swapped, interrupted = _finish(ctx, x, x0, shortest_s)
        state = conflicts(problem, x)
        record(state)
    left = set(state.vehicles().tolist())
    stubborn = [list(g) for g in sorted(given_up) if left.intersection(g)]
    message = ("no conflict left" if not state.count else
               "interrupted" if interrupted else
               f"gave up on {len(stubborn)} conflict group(s) after {GIVE_UP_TRIES} failed repairs each"
               f"{f' and {restarts} restart(s)' if restarts else ''}, {state.count} conflicts left"
               if stubborn and ctx.left > 0 else
               f"budget spent with {state.count} conflicts left")
    return Outcome(x=x, nfev=ctx.nfev, rounds=rounds, repairs=repairs, conflicts_left=state.count,
                   interrupted=interrupted, message=message, history=history, polished=polished, swapped=swapped,
                   given_up=stubborn)


def refine(problem: Problem, x: np.ndarray, x0: np.ndarray, rng: np.random.Generator, *, solver: Solver,
           max_evaluations: int, shortest_s: np.ndarray,
           progress: Callable[[dict], None] | None = None,
           should_stop: Callable[[], bool] = lambda: False) -> Outcome:
    """Shorten a feasible plan found otherwise (by a joint search) with the last steps of
    the decomposition: the polish and the priority swaps (module docstring, step 5).

    Parameters
    ----------
    problem : Problem (the search's, with its clearance)
    x : (D,) a feasible candidate
    x0 : (D,) the fitted shortest paths (the routes a swap gives back)
    rng, solver, progress, should_stop : as for :func:`solve_decomposed`
    max_evaluations : cap on the evaluations this step may use
    shortest_s : (n,) each vehicle's shortest possible travel time, seconds

    Returns
    -------
    Outcome, its ``x`` feasible and no slower than ``x`` (an infeasible ``x`` is returned
    as it is, with no evaluation spent).
    """
    x = np.asarray(x, dtype=float).copy()
    left = conflicts(problem, x).count
    if left or max_evaluations <= 1:
        return Outcome(x=x, nfev=0, rounds=0, repairs=0, conflicts_left=left, interrupted=False,
                       message="not refined")
    lengths = problem.evaluate(x[None, :]).raw.length[0]
    ctx = _Search(problem, solver, rng, problem.gene_scale(lengths), 0.75, max_evaluations,
                  progress, should_stop, nfev=2)
    x, polished, swapped, interrupted = _finish(ctx, x, np.asarray(x0, dtype=float), shortest_s)
    left = conflicts(problem, x).count
    return Outcome(x=x, nfev=ctx.nfev + 1, rounds=0, repairs=0, conflicts_left=left, interrupted=interrupted,
                   message="interrupted" if interrupted else "refined", polished=polished, swapped=swapped)


def _finish(ctx: _Search, x, x0, shortest_s):
    """The polish, then the priority swaps, of a feasible ``x``: (x, polished, swapped,
    interrupted)."""
    x, polished, interrupted = _polish(ctx, x, x0, shortest_s)
    swapped = 0
    if not interrupted:
        x, swapped, interrupted = _swap(ctx, x, x0, shortest_s)
    return x, polished, swapped, interrupted


def _prioritised(ctx: _Search, x, state: Conflicts):
    """One prioritised pass: vehicles in turn, each repaired against those before it.

    Vehicles without conflicts come first and keep their routes; then those in conflict,
    fewest conflicts first.  Each one's route is checked against the vehicles already
    placed (the rest are ignored for now) and, when it fails, repaired alone in a window
    around it.  Every pair is thus checked once, by its later vehicle, at O(N) pair work
    per candidate.  Returns (x, interrupted).
    """
    n = len(state.own)
    involved = (state.own > 0).astype(int)
    q = state.pair > 0
    np.add.at(involved, state.pair_i[q], 1)
    np.add.at(involved, state.pair_j[q], 1)
    order = np.lexsort((np.arange(n), involved))
    placed = np.zeros(n, dtype=bool)
    lengths = state.lengths.copy()
    for rank, v in enumerate(order):
        if involved[v] == 0:
            placed[v] = True
            continue
        if ctx.left <= 0:
            break
        ignore = ~placed
        placed[v] = True
        _, stop = _place(ctx, x, int(v), lengths, ignore, f"placing {rank + 1}/{n}", int(n - placed.sum()), rank)
        if stop:
            return x, True
    return x, False


def _place(ctx: _Search, x, v: int, lengths, ignore, label: str, n_conflicts: int, settled: int):
    """Check vehicle ``v`` against every vehicle not in ``ignore`` and, when it fails
    (and no hold clears it, :func:`_hold_scan`), repair it alone in a window around its
    route (then in a window and with a budget twice, then four times as large).
    Updates ``x`` and ``lengths[v]`` in place; returns (placed without conflict, the
    caller asked to stop)."""
    n = len(lengths)
    for attempt in range(PLACE_TRIES):
        sub = _window(ctx.problem, x, [v], lengths, ctx.gene_scale, WINDOW * 2 ** attempt, ignore=ignore)
        if sub.dim == 0 or ctx.left <= 0:
            return False, False
        if attempt == 0:
            ctx.nfev += 1
            if sub.evaluate(x[sub.genes][None, :]).cv[0] <= 0 or _hold_scan(ctx, sub, x, v):
                return True, False
        budget = int(min(ctx.left, EVALS_PER_GENE * sub.dim * 2 ** attempt))
        if budget <= 0:  # the check or the hold scan above spent what was left
            return False, False
        result, stop = _repair(ctx, sub, x, budget, n_conflicts, settled, n, label=label, jitter=0.03 * 2 ** attempt)
        x[sub.genes] = result.x
        lengths[v] = sub.evaluate(result.x[None, :]).raw.length[0][np.searchsorted(sub.members, v)]
        if stop or result.cv <= 0:
            return result.cv <= 0, stop
    return False, False


def hold_steps(window: float) -> np.ndarray:
    """The holds a scan tries, seconds: ``0 .. window`` evenly (:data:`HOLD_STEP_S`)."""
    return np.linspace(0.0, window, int(min(HOLD_TRIES, math.ceil(window / HOLD_STEP_S) + 1)))


def _hold_scan(ctx: _Search, sub, x: np.ndarray, v: int) -> bool:
    """With an arrival window: vehicle ``v`` on its current route with each hold of
    :func:`hold_steps`.  The shortest hold that clears its conflicts is kept in ``x``
    (D,); when none does, the one with the least violation if that is less than now.
    Returns whether ``v`` is now clear (always False without a window)."""
    problem = ctx.problem
    if problem.tables.hold_off < 0:
        return False
    steps = hold_steps(problem.window)
    if ctx.left <= len(steps):
        return False
    col = int(np.searchsorted(sub.genes, problem.tables.hold_off + v))
    C = np.repeat(x[sub.genes][None, :], len(steps) + 1, axis=0)
    C[1:, col] = np.clip(steps, sub.lower[col], sub.upper[col])
    _, cv, _ = _measured(sub, C)
    ctx.nfev += len(C)
    k = int(np.lexsort((C[:, col], cv))[0])  # least violation, then the shortest hold
    if cv[k] < cv[0]:
        x[sub.genes] = C[k]
    return bool(cv[k] <= 0)


def _measured(sub, C: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(f, cv, lengths (b, members)) of sub-candidates ``C`` (b, dim), :data:`BATCH` at
    a time (the same numbers as all at once, in bounded memory)."""
    f, cv, lengths = np.empty(len(C)), np.empty(len(C)), np.empty((len(C), len(sub.members)))
    for i in range(0, len(C), BATCH):  # each batch's evaluation (its pair arrays) dropped at once
        ev = sub.evaluate(C[i:i + BATCH])
        f[i:i + BATCH], cv[i:i + BATCH], lengths[i:i + BATCH] = ev.f, ev.cv, ev.raw.length
    return f, cv, lengths


def detour_candidates(problem: Problem, sub, x: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Geometric detours of each free vehicle of ``sub``: (m, sub.dim) sub-candidates.

    Each one moves one free vehicle's waypoint, or that waypoint and every later one
    (the rest of the route), sideways (across the route at that waypoint) by each of
    :data:`DETOUR_STEPS` times the vehicle's path length, to either side; the other free
    vehicles stay as in ``x`` (D,).  Small moves go around a conflict point; large ones
    take the far side of an island or another gap; a move after a crossing lengthens the
    rest of the route, so the vehicle passes the crossing earlier (everybody arrives
    together, eq. 14: a vehicle's time at a point is set by the route left after it).
    With an arrival window, each free vehicle's route is also tried with each hold of
    :func:`hold_steps` (a later departure, at no cost in travel time).  ``lengths``
    (n,) metres, every path's.
    """
    tb = problem.tables
    base = x[sub.genes]
    steps = np.concatenate([np.asarray(DETOUR_STEPS), -np.asarray(DETOUR_STEPS)])
    out = [np.zeros((0, sub.dim))]
    for a in sub.platforms:
        m = int(tb.n_wp[a])
        g0 = int(tb.gene_off[a])
        cols = np.searchsorted(sub.genes, np.arange(g0, g0 + 2 * m))
        pts = np.vstack([tb.start[a], x[g0:g0 + 2 * m].reshape(-1, 2), tb.finish[a]])
        for w in range(1, m + 1):
            d = pts[w + 1] - pts[w - 1]
            if np.hypot(*d) == 0.0:
                d = pts[-1] - pts[0]
            normal = np.array([-d[1], d[0]]) / max(float(np.hypot(*d)), 1e-9)
            for last in sorted({w, m}):
                shift = np.zeros((len(steps), m, 2))
                shift[:, w - 1:last] = (steps * lengths[a])[:, None, None] * normal
                C = np.repeat(base[None, :], len(steps), axis=0)
                C[:, cols] = (pts[1:-1][None] + shift).reshape(len(steps), -1)
                out.append(C)
        if tb.hold_off >= 0:  # the same route, leaving later (an arrival window)
            holds = hold_steps(problem.window)
            C = np.repeat(base[None, :], len(holds), axis=0)
            C[:, np.searchsorted(sub.genes, tb.hold_off + a)] = holds
            out.append(C)
    return np.clip(np.vstack(out), sub.lower, sub.upper)


def _replace(ctx: _Search, x: np.ndarray, group, state: Conflicts) -> tuple[float, bool]:
    """Re-place the vehicles of ``group`` one at a time, each against every other
    vehicle (:func:`_place`), those with the fewest conflicts first.

    A vehicle the prioritised pass could not place had to avoid everybody placed before
    it; the few it conflicts with were placed earlier, when the strait was emptier, and
    can often still make room.  Moving them one by one is a search over one vehicle's
    waypoints at a time, where the group's repair searches all of theirs at once; each
    placement keeps clear of every vehicle, so it adds no conflict elsewhere.  The
    result is kept when it lowers the group's violation.  Updates ``x`` (D,) and
    ``state.lengths`` (n,) in place; returns the group's violation (metres) and whether
    the caller asked to stop.
    """
    n = len(state.own)
    q = state.pair > 0
    count = (state.own > 0).astype(int)
    np.add.at(count, state.pair_i[q], 1)
    np.add.at(count, state.pair_j[q], 1)
    before = ctx.problem.restrict(group, x, state.lengths)
    cv0 = float(before.evaluate(x[before.genes][None, :]).cv[0])
    trial, lengths = x.copy(), state.lengths.copy()
    settled = n - len(state.vehicles())
    stop = False
    for k in sorted(group, key=lambda k: (count[k], k)):
        if ctx.left <= 0 or stop:
            break
        _, stop = _place(ctx, trial, int(k), lengths, np.zeros(n, dtype=bool), "re-placing", state.count, settled)
    after = ctx.problem.restrict(group, trial, lengths)
    cv = float(after.evaluate(trial[after.genes][None, :]).cv[0])
    ctx.nfev += 2
    if cv >= cv0:
        return cv0, stop
    x[:] = trial
    state.lengths[:] = lengths
    return cv, stop


def _restart(ctx: _Search, x: np.ndarray, x0: np.ndarray, lengths0: np.ndarray, hood,
             state: Conflicts) -> tuple[Conflicts | None, bool]:
    """Re-plan a given-up group and the vehicles that constrain it most from scratch.

    Repairs and re-placings move a stubborn group's vehicles from where they are, and a
    group that failed :data:`GIVE_UP_TRIES` times is stuck there.  So the vehicles of
    ``hood`` (the group and those that constrain it most, :func:`_grown`) are put back
    on their shortest routes (``x0`` (D,), lengths ``lengths0`` (n,)) and placed one at
    a time in a random order, each against every vehicle outside them and those of them
    placed before (a local prioritised pass with another priority order).  The result is
    kept, in ``x`` (D,), when the whole plan then has fewer conflicts, or as many with
    less violation.  Returns (the new plan's conflicts, or None when not kept; whether
    the caller asked to stop).
    """
    problem = ctx.problem
    tb = problem.tables
    n = len(state.own)
    trial, lengths = x.copy(), state.lengths.copy()
    for k in hood:
        genes = problem.genes([k])  # its route and its hold
        trial[genes] = x0[genes]
        lengths[k] = lengths0[k]
    placed = np.ones(n, dtype=bool)
    placed[hood] = False
    settled = n - len(state.vehicles())
    for k in ctx.rng.permutation(np.asarray(hood)):
        if ctx.left <= 0:
            return None, False
        ignore = ~placed
        placed[k] = True
        _, stop = _place(ctx, trial, int(k), lengths, ignore, "restarting", state.count, settled)
        if stop:
            return None, True
    after = conflicts(problem, trial)
    ctx.nfev += 1
    total = float(after.own.sum() + after.pair.sum())
    if (after.count, total) < (state.count, float(state.own.sum() + state.pair.sum())):
        x[:] = trial
        return after, False
    return None, False


def _detour(ctx: _Search, x: np.ndarray, group, lengths: np.ndarray) -> float:
    """Try the geometric detours of ``group`` (:func:`detour_candidates`) before a repair.

    Under an execution envelope two vehicles whose stretches of path overlap can come
    0 m apart over a whole range of routes: their violation is flat, which a local search
    in a window climbs out of slowly or never, and an island's far side or another gap
    lies outside any window.  Every detour of the current routes is measured (every other
    vehicle held, within the whole box) and the best by feasibility rules is kept if it
    lowers the group's violation: the cheapest (by ATT) that clears the conflicts, or
    the one that leaves least for the repair that follows.  (In the prioritised pass,
    against only the vehicles placed so far, detours made the later placements fail
    more often; they are used in the conflict repair only.)  Updates ``x`` (D,) and the
    group's ``lengths`` (n,) in place; returns the group's remaining violation, metres
    (``inf`` when nothing was measured).
    """
    sub = ctx.problem.restrict(group, x, lengths)
    if sub.dim == 0 or ctx.left <= 1:
        return np.inf
    C = np.vstack([x[sub.genes][None, :], detour_candidates(ctx.problem, sub, x, lengths)])[:ctx.left]
    f, cv, measured = _measured(sub, C)
    ctx.nfev += len(C)
    k = int(np.lexsort((f, cv))[0])
    if cv[k] < cv[0]:
        x[sub.genes] = C[k]
        lengths[sub.members] = measured[k]
    return float(cv[k])


def _polish(ctx: _Search, x, x0, shortest_s):
    """Shorten the routes that conflicts made longest, one vehicle at a time.

    Each vehicle whose travel time exceeds its shortest possible one by more than
    :data:`POLISH_MIN_EXCESS` (worst first) is re-optimised alone, from its current
    route (feasible: the result stays feasible) and from its original one (often just
    a small move away from feasible).  Returns (x, vehicles polished, interrupted).
    """
    problem = ctx.problem
    ev = problem.evaluate(x[None, :])
    travel, lengths = ev.travel_time[0], ev.raw.length[0].copy()
    excess = (travel - shortest_s) / np.maximum(shortest_s, 1e-9)
    polished = 0
    for k in np.argsort(-excess, kind="stable"):
        if excess[k] <= POLISH_MIN_EXCESS or ctx.left <= 0:
            break
        sub = problem.restrict([k], x, lengths)  # the whole box: the original route may be far
        if sub.dim == 0:
            continue
        # Half of the copies start between the current route and the original one.
        result, stop = _repair(ctx, sub, x, int(min(ctx.left, EVALS_PER_GENE * sub.dim)), 0, len(travel),
                               len(travel), label=f"polishing {k + 1}", jitter=0.01, toward=x0)
        if result.cv <= 0:
            before = x[sub.genes].copy()
            x[sub.genes] = result.x
            if (problem.time_check == "discrete" or problem.tables.passes > 1) and conflicts(problem, x).count:
                # A new slowest vehicle moves every departure, and with them the samples of
                # the pairs the repair did not measure (and, in a flow that changes in time,
                # every held vehicle's timing): keep the route that held.
                x[sub.genes] = before
                if stop:
                    return x, polished, True
                continue
            lengths[k] = sub.evaluate(result.x[None, :]).raw.length[0][np.searchsorted(sub.members, k)]
            polished += 1
        if stop:
            return x, polished, True
    return x, polished, False


def _swap(ctx: _Search, x, x0, shortest_s):
    """Priority swaps: give a detoured vehicle its original route back and move the
    vehicles that block it there instead.

    In the prioritised pass a vehicle placed late has to go around every vehicle placed
    before it, and a repair or a polish moves it alone: it keeps a long detour although
    the few vehicles in its way could often make room for less.  So, worst first, each
    vehicle more than :data:`SWAP_MIN_EXCESS` above its shortest time gets its route of
    ``x0`` (D,) back (when that route keeps its own fences and turns), the vehicles it
    then conflicts with (at most :data:`SWAP_BLOCKERS_MAX`) are re-placed one by one,
    longest first, each against every other vehicle (:func:`_place`), and the swap
    is kept when the whole plan is then feasible and its ATT lower (measured whole, so a
    new slowest vehicle cannot hide a conflict).  Up to :data:`SWAP_ROUNDS` passes, while
    a pass keeps a swap and budget remains.  Returns (x, swaps kept, interrupted).
    """
    problem = ctx.problem
    tb = problem.tables
    n = len(shortest_s)
    kept = 0
    for _ in range(SWAP_ROUNDS):
        ev = problem.evaluate(x[None, :])
        att = float(ev.att[0])
        excess = (ev.travel_time[0] - shortest_s) / np.maximum(shortest_s, 1e-9)
        kept_before = kept
        for k in np.argsort(-excess, kind="stable"):
            if excess[k] < SWAP_MIN_EXCESS or ctx.left <= 0:
                break
            genes = slice(int(tb.gene_off[k]), int(tb.gene_off[k] + 2 * tb.n_wp[k]))
            trial = x.copy()
            trial[genes] = x0[genes]
            if tb.hold_off >= 0:  # the original route leaving later may need nobody to move
                _hold_scan(ctx, problem.restrict([k], trial), trial, int(k))
            c = conflicts(problem, trial)
            ctx.nfev += 1
            q = (c.pair > 0) & ((c.pair_i == k) | (c.pair_j == k))
            blockers = np.unique(np.where(c.pair_i[q] == k, c.pair_j[q], c.pair_i[q]))
            if c.own[k] > 0 or len(blockers) > SWAP_BLOCKERS_MAX or (len(blockers) == 0 and c.count):
                continue
            lengths = c.lengths.copy()
            placed = True
            for b in blockers[np.argsort(-shortest_s[blockers], kind="stable")]:
                placed, stop = _place(ctx, trial, int(b), lengths, np.zeros(n, dtype=bool),
                                      f"swapping {k + 1}", 0, n)
                if stop:
                    return x, kept, True
                if not placed:
                    break
            if not placed:
                continue
            c = conflicts(problem, trial)
            ctx.nfev += 1
            if c.count == 0 and c.att < att:
                x, att = trial, c.att
                kept += 1
        if kept == kept_before:
            break
    return x, kept, False


def _window(problem: Problem, x: np.ndarray, group, lengths: np.ndarray, gene_scale: np.ndarray,
            fraction: float, ignore: np.ndarray | None = None):
    """The sub-problem of ``group``, its waypoints free within ``fraction`` of their
    vehicle's path length around where they are (a repair is a local change; a small box
    also leaves out the vehicles it cannot reach)."""
    idx = problem.genes(group)
    half = fraction * gene_scale[idx]
    # A hold may take any value in the window: waiting longer costs no travel time.
    half[idx >= problem.tables.hold_off if problem.tables.hold_off >= 0 else np.zeros(len(idx), dtype=bool)] = np.inf
    lower = np.maximum(problem.lower[idx], x[idx] - half)
    upper = np.minimum(problem.upper[idx], x[idx] + half)
    return problem.restrict(group, x, lengths, lower, upper, ignore)


def _grown(problem: Problem, x: np.ndarray, group: list[int], tries: int, lengths: np.ndarray) -> list[int]:
    """``group`` plus the vehicles that constrain it most (two more per failed try)."""
    room = max(0, min(GROUP_GROWN_MAX, len(group) + 2 * tries) - len(group))
    m = margins(problem, x, group, lengths)
    extra = [int(k) for k in np.argsort(m, kind="stable")[:room] if np.isfinite(m[k])]
    return sorted(set(group) | set(extra))


def _repair(ctx: _Search, sub, x: np.ndarray, budget: int, n_conflicts: int, settled: int, n: int,
            label: str | None = None, jitter: float = 0.03,
            toward: np.ndarray | None = None) -> tuple[SolverResult, bool]:
    """One repair: a run of the solver on the sub-problem with ``budget`` evaluations,
    stopped early once it has stagnated (:data:`REPAIR_RULE`).

    Its first population starts around the group's waypoints in ``x`` (``seed_fraction``
    of it, :func:`repair_start`); with ``toward``, the second half of those copies lies
    between ``x`` and ``toward``.  Counts its evaluations in ``ctx.nfev``; returns the
    result and whether the caller asked to stop.
    """
    n0 = ctx.solver.initial_size(sub.dim, budget)
    start = repair_start(sub, x[sub.genes], max(1, round(ctx.seed_fraction * n0)), ctx.rng,
                         ctx.gene_scale[sub.genes], jitter=jitter)
    if toward is not None:
        half = len(start) // 2
        w = np.linspace(0.0, 1.0, half)[:, None]
        start[len(start) - half:] = np.clip((1 - w) * x[sub.genes] + w * toward[sub.genes], sub.lower, sub.upper)
    nfev0 = ctx.nfev

    def callback(state) -> None:
        if ctx.progress is None:
            return
        b = state.best
        ctx.progress({"evaluations": nfev0 + state.nfev, "max_evaluations": ctx.cap, "conflicts": n_conflicts,
                      "settled": settled, "vehicles": n, "best_att": None, "best_fitness": float(state.f[b]),
                      "feasible_fraction": float((state.cv <= 0).mean()),
                      "done": min(1.0, (nfev0 + state.nfev) / ctx.cap),
                      "status": f"conflicts {n_conflicts}  settled {settled}/{n}  "
                                f"{label or f'repairing {len(sub.platforms)} vehicles'}"})

    until = Termination(max_evaluations=budget, rule=REPAIR_RULE, requested=lambda state: ctx.should_stop())
    result = ctx.solver.solve(Objective(sub), sub.lower, sub.upper, ctx.rng, termination=until, callback=callback,
                              x0=start)
    ctx.nfev += result.nfev
    return result, result.stop in ("requested", "interrupted")
