"""The optimisation problem: decode candidate vectors into paths and evaluate them.

A candidate is one real vector of length ``D = 2 * sum(n_i)`` (the paper's eq. 19): for each
platform, in scenario order, its free waypoints ``x1, y1, x2, y2, ...`` in metres.  With
a scenario's ``arrival_window_s`` > 0 the vector ends with one more gene per platform,
its hold: the seconds, within the window, by which it arrives after the common arrival
of eq. 14 (``D = 2 * sum(n_i) + n``; :meth:`Problem.holds`).
:meth:`Problem.evaluate` takes a whole population ``(n_pop, D)`` and returns the
objective (ATT, eq. 7), the graded violation of each constraint for each platform,
and the two numbers a solver needs: a value ``f`` to minimise and a total violation
``cv`` (the solver applies feasibility rules to ``(f, cv)`` and knows nothing else).

Penalty modes
-------------
``feasibility`` (default): ``f = ATT``, ``cv`` = sum of violation magnitudes (metres).
``paper``: the paper's eq. 18, ``f = ATT + M * (number of failed platform constraints)`` and
``cv = 0``, so the solver compares ``f`` alone, as the paper's SaDE does.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import numpy as np
import shapely

from . import fences
from .constraints import (CONTINUOUS, DISCRETE, NO_FENCE, Geometry, Raw, Tables, arc_step, checked_paths,
                          RAW_LAYOUT, flag_meetings, held_index, measure, time_boxes)
from .dynamics import DYN_COLS, as_row, dynamics_for
from .geometry import polygon_arrays, polygon_chunks
from .limits import PairLimits
from .scenario import VEHICLE_TYPES, Circle, GridFlow, Polygon, Scenario, SteadyFlow, check_tolerance, pair_index

#: The paper's four constraints, in the order of :attr:`Evaluation.violation`'s last axis.
CONSTRAINTS = ("geofence", "turning", "collision", "communication")
TIME_CHECKS = {"continuous": CONTINUOUS, "discrete": DISCRETE}
PENALTIES = ("feasibility", "paper")
CONSTRAINT_MODES = ("polyline", "flyable")
#: Platforms from which the search uses the kernels' broad phase.  Below, boxing every
#: platform in every time slab costs more than the few pairs it skips (paper lake, 7
#: platforms: 36k evaluations/s with it, 62k without).  It pays only where a pair's
#: exact check costs more than its slab test: under an execution envelope or with the
#: discrete check.  The exact continuous check of a planned schedule is a walk over the
#: pair's breakpoints, about as cheap as the test (strait of 256 vehicles at tolerance
#: 0,0: 21 ms per whole candidate without the broad phase, 27 ms with it; a one-vehicle
#: repair 178 against 297 µs; 1,000 vehicles: 560-630 against 810-870 µs), so it is off
#: there.
BROAD_PHASE_MIN = 24
ARC_TOL_M = 0.5  # metres: how far a sampled turn arc may stray from the true arc


@dataclass(frozen=True)
class Evaluation:
    """Evaluation of a population of ``b`` candidates with ``n`` platforms and ``P`` pairs.

    Attributes
    ----------
    att : (b,) average travel time, seconds
    travel_time : (b, n) seconds
    violation : (b, n, 4) violation magnitude per platform and constraint, metres;
        a pair's collision or link violation counts for both of its platforms
    pair_collision, pair_link : (b, P) violation per pair, metres
    total : (b,) total violation, metres: every platform's geo-fence and turning
        violation plus every pair's collision and link violation, each pair counted once
        (:func:`total_violation`)
    feasible : (b,) bool
    f, cv : (b,) what the solver minimises (see module docstring)
    raw : Raw, the underlying measurements
    """

    att: np.ndarray
    travel_time: np.ndarray
    violation: np.ndarray
    pair_collision: np.ndarray
    pair_link: np.ndarray
    total: np.ndarray
    feasible: np.ndarray
    fitness: np.ndarray
    f: np.ndarray
    cv: np.ndarray
    raw: Raw


class Problem:
    """Scenario + options -> vectorised evaluation.

    Parameters
    ----------
    scenario : Scenario
    time_check : "continuous" or "discrete"
    penalty : "feasibility" or "paper"
    penalty_M : float, the paper's M (eq. 18); default from the scenario's solver block
    constraint_mode : "polyline" (corners, as the seed) or "flyable" (turn arcs)
    arc_tol : metres, how far sampled arcs may stray from the true arcs (flyable mode)
    clearance_m : metres by which every limit is tightened (fences, turning radius,
        separation, link range); 0 checks the limits exactly
    workers : threads for evaluating a population (results do not depend on it)
    broad_phase : skip pairs that their slab boxes prove clear (the verdict is the same);
        default: from :data:`BROAD_PHASE_MIN` platforms on, under an envelope or with the
        discrete check
    tolerance : (delay_s, speed_pct), the execution envelope the pair checks must hold
        for: every vehicle may depart up to ``delay_s`` seconds late and move at any
        speed within ``1 +- speed_pct / 100`` of its own; (0, 0) checks the schedule as
        planned.  Needs the continuous time check.
    """

    def __init__(self, scenario: Scenario, time_check: str = "continuous", penalty: str = "feasibility",
                 penalty_M: float | None = None, constraint_mode: str = "polyline", arc_tol: float = ARC_TOL_M,
                 clearance_m: float = 0.0, workers: int = 1, broad_phase: bool | None = None,
                 tolerance: tuple[float, float] = (0.0, 0.0)):
        if time_check not in TIME_CHECKS:
            raise ValueError(f"time_check must be one of {sorted(TIME_CHECKS)}")
        if time_check == "discrete":  # it samples every time step; the continuous check has none
            scenario.check_time_steps()
        if penalty not in PENALTIES:
            raise ValueError(f"penalty must be one of {PENALTIES}")
        if constraint_mode not in CONSTRAINT_MODES:
            raise ValueError(f"constraint_mode must be one of {CONSTRAINT_MODES}")
        self.tolerance = check_tolerance(tolerance)
        if time_check != "continuous" and self.tolerance != (0.0, 0.0):
            raise ValueError("an execution envelope (tolerance) needs the continuous time check")
        # What :meth:`with_clearance` builds the same problem from (the one copy of these).
        self._settings = dict(time_check=time_check, penalty=penalty, penalty_M=penalty_M,
                              constraint_mode=constraint_mode, arc_tol=arc_tol, clearance_m=clearance_m,
                              workers=workers, broad_phase=broad_phase, tolerance=self.tolerance)
        self.scenario = scenario
        self.window = scenario.window_s  # seconds; > 0: one hold gene per platform
        self.time_check = time_check
        self.penalty = penalty
        self.constraint_mode = constraint_mode
        self.flyable = constraint_mode == "flyable"
        self.arc_tol = float(arc_tol)
        self.M = float(scenario.solver.penalty_M if penalty_M is None else penalty_M)
        # Flown arcs are checked through chords that stray up to arc_tol from them, so in
        # flyable mode every limit is tightened by that much: what passes is safe.
        # ``clearance_m`` keeps a candidate that passes a hair away from every limit, so
        # that no other implementation's rounding can find it touching one.
        self.clearance = float(clearance_m)
        self.workers = int(workers)
        margin = self.clearance + (self.arc_tol if self.flyable else 0.0)
        # Both platforms of a pair stray by ``margin``: the pair's limits tighten by twice it.
        self.limits = PairLimits.of(scenario, 2.0 * margin)
        self.pairs = list(zip(self.limits.pair_i.tolist(), self.limits.pair_j.tolist()))
        # The NaN-encoded views robustness still reads (no separation: NaN; see limits.py),
        # horizontal as the kernels measure (altitude layers).
        self.safe = np.where(self.limits.has_separation, self.limits.separation, np.nan)
        self.range = self.limits.range
        self.safe_checked = self.safe + 2.0 * margin
        self.range_checked = self.range - 2.0 * margin
        # The kernels' broad phase skips pairs that their slab boxes prove clear of both;
        # for a handful of platforms, or an exact check as cheap as the test, boxing each
        # in every slab costs more than it saves (BROAD_PHASE_MIN).
        broad = _broad_default(scenario, time_check, self.tolerance) if broad_phase is None else broad_phase
        self.geometry, self.tables = build_tables(
            scenario, flyable=self.flyable, arc_tol=self.arc_tol, margin=margin, turn_margin=self.clearance,
            pair_safe=self.limits.separation_checked.copy(), pair_range=self.limits.range_checked.copy(),
            broad=bool(broad), tolerance=self.tolerance, holds=self.window > 0.0)
        self._incidence = _incidence(self.tables.pair_i, self.tables.pair_j, len(scenario.platforms))
        self.lower, self.upper = self._bounds()
        self.n_evaluations = 0

    def with_clearance(self, clearance_m: float) -> "Problem":
        """The same problem (scenario, checks, penalty, mode, workers) keeping
        ``clearance_m`` metres from every limit (the search's; see :data:`~swarmplan.planner.CLEARANCE_M`)."""
        return Problem(self.scenario, **{**self._settings, "clearance_m": float(clearance_m)})

    def with_tolerance(self, tolerance: tuple[float, float]) -> "Problem":
        """The same problem checking another execution envelope ``(delay_s, speed_pct)``.

        Only the tables' two envelope fields change, so the fences and tables are shared
        with this problem, not rebuilt (a check of many envelopes stays cheap).
        """
        tolerance = check_tolerance(tolerance)
        if self.time_check != "continuous" and tolerance != (0.0, 0.0):
            raise ValueError("an execution envelope (tolerance) needs the continuous time check")
        out = copy.copy(self)
        out.tolerance = tolerance
        out._settings = {**self._settings, "tolerance": tolerance}
        out.tables = self.tables._replace(env_delay=float(tolerance[0]), env_speed=float(tolerance[1]) / 100.0)
        if self._settings["broad_phase"] is None:  # the default follows the envelope
            out.tables = out.tables._replace(broad=int(_broad_default(self.scenario, self.time_check, tolerance)))
        out.n_evaluations = 0
        return out

    def exact(self) -> "Problem":
        """The same problem with every limit applied exactly (no clearance): the verdict's."""
        return self if self.clearance == 0.0 else self.with_clearance(0.0)

    @property
    def dim(self) -> int:
        """Length D of a candidate vector (eq. 19)."""
        return int(self.lower.size)

    def _bounds(self) -> tuple[np.ndarray, np.ndarray]:
        # Each waypoint lives in its domain's keep-in bounding box (the paper's Step 2).
        lo, hi = [], []
        for p in self.scenario.platforms:
            xmin, ymin, xmax, ymax = self.scenario.domains[p.domain].bounds()
            lo += [xmin, ymin] * p.waypoints
            hi += [xmax, ymax] * p.waypoints
        if self.window > 0.0:  # the holds, seconds within the arrival window
            lo += [0.0] * len(self.scenario.platforms)
            hi += [self.window] * len(self.scenario.platforms)
        return np.array(lo, dtype=float), np.array(hi, dtype=float)

    def decode(self, x: np.ndarray) -> list[np.ndarray]:
        """Paths of one candidate: for each platform an array (n_i + 2, 2), metres."""
        x = np.asarray(x, dtype=float)
        paths = []
        for k, p in enumerate(self.scenario.platforms):
            g = self.tables.gene_off[k]
            wps = x[g:g + 2 * p.waypoints].reshape(-1, 2)
            paths.append(np.vstack([p.start, wps, p.finish]))
        return paths

    def holds(self, x: np.ndarray) -> np.ndarray:
        """(n,) seconds: by how much each platform of candidate ``x`` (D,) arrives after
        the common arrival (all 0 without an arrival window)."""
        n = len(self.scenario.platforms)
        if self.tables.hold_off < 0:
            return np.zeros(n)
        return np.asarray(x, dtype=float)[self.tables.hold_off:self.tables.hold_off + n].copy()

    def encode(self, paths: list[np.ndarray], holds=None) -> np.ndarray:
        """Inverse of :meth:`decode` and :meth:`holds`: the free waypoints of each path,
        concatenated, then (with an arrival window) the holds, seconds (default 0)."""
        parts = []
        for path, p in zip(paths, self.scenario.platforms):
            path = np.asarray(path, dtype=float)
            if path.shape != (p.waypoints + 2, 2):
                raise ValueError(f"path of {p.id} must have {p.waypoints + 2} points, has {len(path)}")
            parts.append(path[1:-1].ravel())
        if self.tables.hold_off >= 0:
            parts.append(np.zeros(len(paths)) if holds is None else np.asarray(holds, dtype=float).reshape(-1))
        elif holds is not None and np.any(np.asarray(holds) != 0.0):
            raise ValueError("holds need an arrival window (the scenario's arrival_window_s)")
        return np.concatenate(parts) if parts else np.zeros(0)

    def gene_scale(self, lengths: np.ndarray) -> np.ndarray:
        """(D,) the scale of each gene for jitter and windows: its platform's path length
        ``lengths`` (n,) metres for a waypoint gene, the arrival window (seconds) for a hold."""
        scale = np.repeat(np.asarray(lengths, dtype=float), 2 * self.tables.n_wp)
        if self.tables.hold_off >= 0:
            scale = np.concatenate([scale, np.full(len(self.scenario.platforms), self.window)])
        return scale

    def genes(self, platforms) -> np.ndarray:
        """Gene indices of ``platforms`` (sorted or not) in a whole candidate: their
        waypoints, then their holds (with an arrival window), ascending."""
        return _genes(self.tables, np.sort(np.asarray(platforms, dtype=np.int64)))

    def evaluate(self, X: np.ndarray, exact: bool = False) -> Evaluation:
        """Evaluate a population ``X`` of shape (n_pop, D).

        With ``exact=False`` (the search) a pair that its path boxes prove clear is not
        measured: its ``dmin``/``dmax`` are the boxes' bounds and its times NaN.  The
        verdict is the same either way; ``exact=True`` measures every pair (reports).
        """
        X = np.atleast_2d(np.asarray(X, dtype=float))
        tables = self.tables._replace(broad=0) if exact else self.tables
        return self._evaluate_with(tables, X, slice(None), self._incidence)

    def travel_times(self, x: np.ndarray) -> np.ndarray:
        """(n,) seconds, every platform's travel time for candidate ``x`` (D,), at its
        ground speed per leg (not counted as an evaluation)."""
        tables = self.tables._replace(broad=0, pair_i=self.tables.pair_i[:0], pair_j=self.tables.pair_j[:0],
                                      pair_safe=self.tables.pair_safe[:0], pair_range=self.tables.pair_range[:0])
        raw = measure(self.geometry, tables, np.asarray(x, dtype=float)[None, :], TIME_CHECKS[self.time_check])
        return raw.travel[0]

    def restrict(self, platforms, base: np.ndarray, lengths: np.ndarray | None = None,
                 lower: np.ndarray | None = None, upper: np.ndarray | None = None,
                 ignore: np.ndarray | None = None) -> SubProblem:
        """The sub-problem of moving only ``platforms``, the others held as in ``base``
        (see :class:`SubProblem`; ``lengths`` are measured when not given)."""
        if lengths is None:
            lengths = self.evaluate(np.asarray(base, dtype=float)[None, :]).raw.length[0]
        return SubProblem(self, platforms, base, lengths, lower, upper, ignore)

    def _evaluate_with(self, tables: Tables, X: np.ndarray, pairs, incidence, held_travel: float = 0.0,
                       n_total: int | None = None) -> Evaluation:
        raw = self._measure(tables, X)
        return self._evaluation(raw, tables, pairs, incidence, held_travel, n_total)

    def _measure(self, tables: Tables, X: np.ndarray, skip: np.ndarray | None = None) -> Raw:
        """The kernels' measurements of ``X`` (b, D of ``tables``), counted as evaluations
        (``skip``: pairs proven clear, see :func:`~swarmplan.constraints.measure`)."""
        self.n_evaluations += X.shape[0]
        return measure(self.geometry, tables, X, TIME_CHECKS[self.time_check], workers=self.workers, skip=skip)

    def _evaluation(self, raw: Raw, tables: Tables, pairs, incidence, held_travel: float = 0.0,
                    n_total: int | None = None) -> Evaluation:
        travel = raw.travel
        att = (travel.sum(axis=1) + held_travel) / (n_total or travel.shape[1])
        pair_col, pair_link = self.limits.violations(raw.dmin, raw.dmax, pairs)
        # A leg that cannot be flown in the flow is a kinematic failure, as a turn too
        # tight is: its metres count under turning (0 in still air and water).
        turning = raw.turning + raw.unflyable if tables.flowing else raw.turning
        viol = np.stack(
            [raw.geofence, turning, _per_platform(pair_col, incidence), _per_platform(pair_link, incidence)],
            axis=-1
        )
        failed = viol > 0.0
        feasible = ~failed.any(axis=(1, 2))
        fitness = att + self.M * failed.sum(axis=(1, 2))  # eq. 18
        total = total_violation(raw.geofence, turning, pair_col, pair_link)
        if self.penalty == "paper":
            f, cv = fitness, np.zeros_like(att)
        else:
            f, cv = att, total  # the graded sum says how far from feasible a candidate is
        return Evaluation(att, travel, viol, pair_col, pair_link, total, feasible, fitness, f, cv, raw)


class Objective:
    """A problem (or sub-problem) as the solvers' black box ``func(X) -> (f, cv, aux)``.

    ``f`` and ``cv`` are the evaluation's (see the module docstring); ``aux`` (b, 3)
    carries the columns :attr:`AUX` along with each candidate: its fitness (eq. 18),
    its ATT (seconds) and 1.0 when feasible, 0.0 otherwise.  Read them by name with
    :meth:`column`.
    """

    AUX = ("fitness", "att", "feasible")

    def __init__(self, problem: "Problem | SubProblem"):
        self.problem = problem

    def __call__(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        ev = self.problem.evaluate(X)
        return ev.f, ev.cv, np.column_stack([getattr(ev, name) for name in self.AUX])

    @classmethod
    def column(cls, aux: np.ndarray, name: str) -> np.ndarray:
        """Column ``name`` (one of :attr:`AUX`) of ``aux`` (b, 3): (b,)."""
        return aux[:, cls.AUX.index(name)]

    @classmethod
    def best_feasible_att(cls, state) -> float | None:
        """Seconds, the best ATT among the feasible candidates of a solver's state (a
        :class:`~swarmplan.solvers.Progress`); None if none is feasible.  With the
        paper's penalty ``cv`` says nothing of feasibility: this does."""
        feas = cls.column(state.aux, "feasible") > 0
        return float(cls.column(state.aux, "att")[feas].min()) if feas.any() else None


def total_violation(geofence: np.ndarray, turning: np.ndarray, pair_collision: np.ndarray,
                    pair_link: np.ndarray) -> np.ndarray:
    """The one measure of how far candidates are from feasible, metres.

    Parameters
    ----------
    geofence, turning : (b, n) per platform
    pair_collision, pair_link : (b, P) per pair (each pair counted once)

    Returns
    -------
    (b,) sum of all four, zero exactly when every constraint holds.
    """
    return geofence.sum(axis=1) + turning.sum(axis=1) + pair_collision.sum(axis=1) + pair_link.sum(axis=1)


def _broad_default(scenario: Scenario, time_check: str, tolerance: tuple[float, float]) -> bool:
    """Whether the kernels' broad phase pays (:data:`BROAD_PHASE_MIN`)."""
    costly = time_check == "discrete" or tolerance != (0.0, 0.0)
    return costly and len(scenario.platforms) >= BROAD_PHASE_MIN


class SubProblem:
    """Some platforms' waypoints free, every other platform held on its path.

    The genes are those of ``platforms`` (in scenario order) within ``[lower, upper]``;
    the other genes stay as in ``base``.  Only what the free platforms can change is
    measured: their fences and turns, and the pairs that involve one of them.

    - The pairs of two held platforms cannot change: the departures (eq. 14) move
      together when the slowest platform changes, which shifts those pairs' distance
      curves in time without changing them (everybody waits at the start until then).
      That is exact for the continuous check; the discrete check's samples do move
      against the curves, so a caller re-measures the whole candidate after a change
      (as :mod:`swarmplan.decompose` does after every repair).
    - A held platform whose path box is provably clear of every free platform's reach
      (the box of its start, finish and waypoint bounds) for both checks is left out
      altogether; it only counts through its travel time (the common arrival is at least
      its arrival, and it adds to the ATT).
    - Of the held platforms left (the *members*), each population measures only those
      that some candidate's slab boxes in time do not prove clear (:class:`_Sweep`): in
      a crossing every path box meets every other, but at any one moment a vehicle is
      near a few.  So a candidate costs O(k * m) for the m platforms it can still meet
      or lose, not O(N).

    Parameters
    ----------
    problem : Problem
    platforms : int array (k,), the free platforms
    base : array (D,), the whole candidate the others are taken from
    lengths : (n,) metres, the measured length of every path of ``base`` (flown or not)
    lower, upper : (dim,) bounds of the free genes; default the problem's
    ignore : (n,) bool, held platforms whose pairs are not measured at all (not yet
        planned, in a prioritised pass); they still count through their travel time
    """

    def __init__(self, problem: "Problem", platforms, base: np.ndarray, lengths: np.ndarray,
                 lower: np.ndarray | None = None, upper: np.ndarray | None = None,
                 ignore: np.ndarray | None = None):
        self.problem = problem
        tb = problem.tables
        n = len(problem.scenario.platforms)
        self.platforms = np.asarray(sorted(set(int(k) for k in platforms)), dtype=np.int64)
        self.genes = _genes(tb, self.platforms)
        self.base = np.asarray(base, dtype=float).copy()
        self.lower = problem.lower[self.genes] if lower is None else np.asarray(lower, dtype=float)
        self.upper = problem.upper[self.genes] if upper is None else np.asarray(upper, dtype=float)
        free = np.zeros(n, dtype=bool)
        free[self.platforms] = True
        keep = free | self._may_meet(free)
        if ignore is not None:
            keep &= free | ~np.asarray(ignore, dtype=bool)
        self.members = np.flatnonzero(keep)  # platforms measured, in scenario order
        travel = np.asarray(lengths, dtype=float) / tb.speed
        if tb.flowing:  # per-leg ground speeds: the held paths' travel times as measured
            travel = problem.travel_times(self.base)
        self.lengths = np.asarray(lengths, dtype=float)
        self._held_travel = float(travel[~keep].sum())
        self._n = n
        # Pairs with a free platform, among the members, as full-problem pair indices
        # (in the order of the whole problem's pairs).
        f = self.members[free[self.members]]
        a, b = np.repeat(f, len(self.members)), np.tile(self.members, len(f))
        ok = (a != b) & ~(free[b] & (b < a))  # a pair of two free platforms once
        pi, pj = np.minimum(a, b)[ok], np.maximum(a, b)[ok]
        self.pairs = pair_index(pi, pj, n)
        order = np.argsort(self.pairs, kind="stable")
        self.pairs = self.pairs[order]
        self.tables = _take(tb, self.members, pi[order], pj[order], self.pairs, active=free[self.members],
                            t_floor=float(travel[~keep].max(initial=0.0)))
        self._member_genes = _genes(tb, self.members)
        self._free_cols = np.searchsorted(self._member_genes, self.genes)
        self._incidence = _incidence(self.tables.pair_i, self.tables.pair_j, len(self.members))
        self._sweep = _Sweep.of(self) if _Sweep.pays(self) else None

    def _may_meet(self, free: np.ndarray) -> np.ndarray:
        """Held platforms that some candidate could bring too close to, or too far from, a
        free one: (n,) bool.  Boxes: each free platform's reach, each held path's extent."""
        pr, tb = self.problem, self.problem.tables
        n = len(free)
        if tb.pair_safe.size == 0:  # a lone platform: no pair to meet
            return np.zeros(n, dtype=bool)
        pts, _, off = checked_paths(tb, self.base)
        held_box = np.hstack([np.minimum.reduceat(pts, off[:-1]), np.maximum.reduceat(pts, off[:-1])])
        out = np.zeros(n, dtype=bool)
        others = ~free
        lo_all, hi_all = np.full(pr.dim, np.nan), np.full(pr.dim, np.nan)
        lo_all[self.genes], hi_all[self.genes] = self.lower, self.upper
        for a in self.platforms:
            reach = _reach_box(tb, a, lo_all, hi_all)
            gap = np.hypot(np.maximum(0.0, np.maximum(reach[0], held_box[:, 0]) - np.minimum(reach[2], held_box[:, 2])),
                           np.maximum(0.0, np.maximum(reach[1], held_box[:, 1]) - np.minimum(reach[3], held_box[:, 3])))
            far = np.hypot(np.maximum(reach[2], held_box[:, 2]) - np.minimum(reach[0], held_box[:, 0]),
                           np.maximum(reach[3], held_box[:, 3]) - np.minimum(reach[1], held_box[:, 1]))
            i, j = np.minimum(a, np.arange(n)), np.maximum(a, np.arange(n))
            q = np.where(i == j, 0, pair_index(i, j, n))
            out |= others & (i != j) & ((gap < tb.pair_safe[q]) | (far > tb.pair_range[q]))
        return out

    @property
    def dim(self) -> int:
        return int(self.genes.size)

    def full(self, Xs: np.ndarray) -> np.ndarray:
        """Whole candidates (b, D) from sub-candidates (b, dim)."""
        Xs = np.atleast_2d(Xs)
        X = np.repeat(self.base[None, :], Xs.shape[0], axis=0)
        X[:, self.genes] = Xs
        return X

    def evaluate(self, Xs: np.ndarray, exact: bool = False) -> Evaluation:
        """Evaluate sub-candidates (b, dim).

        Per-platform arrays cover :attr:`members`, pair arrays the pairs :attr:`pairs`
        (full-problem indices); ``att`` is the whole swarm's.  With ``exact=False`` (the
        search) a pair that boxes prove clear may be left unmeasured: its ``dmin`` is
        then ``inf`` or a lower bound, its ``dmax`` 0 or an upper bound, its times NaN;
        its violations (zero) and every verdict are the same either way.
        """
        Xs = np.atleast_2d(np.asarray(Xs, dtype=float))
        X = np.repeat(self.base[self._member_genes][None, :], Xs.shape[0], axis=0)
        X[:, self._free_cols] = Xs
        if self._sweep is not None and not exact:
            raw = self._sweep.measure(self, Xs, X)
            if raw is not None:
                return self.problem._evaluation(raw, self.tables, self.pairs, self._incidence,
                                                held_travel=self._held_travel, n_total=self._n)
        tables = self.tables._replace(broad=0) if exact else self.tables
        return self.problem._evaluate_with(tables, X, self.pairs, self._incidence,
                                           held_travel=self._held_travel, n_total=self._n)


#: Held members from which a sub-problem sorts them out per population (:class:`_Sweep`),
#: and the time slabs it boxes them in.
SWEEP_MIN_HELD = 32
SWEEP_SLABS = 128
#: A free platform's travel time may grow by this factor before a population is measured whole.
SWEEP_ROOM = 1.1


@dataclass
class _Sweep:
    """Which held members of a sub-problem a population can meet or lose, per population.

    Everybody arrives together (eq. 14), so relative motion depends on travel times
    only: with the common arrival put at ``t_ref`` (the longest travel time of a held
    member, or :data:`SWEEP_ROOM` times a free one's if that is longer), each held
    member's positions are boxed once in each of :data:`SWEEP_SLABS` slabs of
    ``[0, t_end]`` (:func:`~swarmplan.constraints.time_boxes`; ``t_end`` adds the
    envelope's latest arrival), and each candidate's free platforms per population; a
    population with a candidate slower than ``t_ref`` is measured whole.  The members
    some candidate's boxes come within separation of, or reach beyond link range of
    (:func:`~swarmplan.constraints.flag_meetings`), are measured exactly, for those
    candidates only; the rest are provably clear.  Only without flows or dynamics: there
    a platform's timing depends on when it departs.
    """

    t_ref: float
    t_end: float
    free_tables: Tables  # the free platforms alone, no pairs
    held: np.ndarray  # (h,) members' local indices (rows of self.tables) of the held ones
    index: object  # constraints.HeldIndex
    safe: np.ndarray  # (k, h) checked separation of each free platform with each held one
    reach: np.ndarray  # (k, h) checked link range
    pair_held: np.ndarray  # (P,) column of the pair's held platform, -1 for two free ones
    defaults: dict  # per-platform Raw fields of every member, as measured when not moving

    @staticmethod
    def pays(sub: SubProblem) -> bool:
        return not sub.tables.flowing and len(sub.members) - len(sub.platforms) >= SWEEP_MIN_HELD

    @classmethod
    def of(cls, sub: SubProblem) -> "_Sweep":
        tb, pr = sub.tables, sub.problem
        free_local = np.flatnonzero(tb.active)
        held = np.flatnonzero(tb.active == 0)
        empty = np.zeros(0, dtype=np.int64)
        free_tables = _take(tb, free_local, empty, empty, empty, active=np.ones(len(free_local), dtype=bool),
                            t_floor=0.0)
        held_tables = _take(tb, held, empty, empty, empty, active=np.zeros(len(held), dtype=bool), t_floor=0.0)
        Xm = sub.base[sub._member_genes]
        held_x = Xm[_genes(tb, held)]
        # Slabs as short as the motion allows: the common arrival is put at the longest
        # travel time of a held platform or a little above the free ones' (a population
        # with a longer one is measured whole).
        held_length = time_boxes(held_tables, held_x[None, :], 0.0, 0.0, 1)[1][0]
        held_travel = held_length / held_tables.speed
        free_travel = sub.lengths[sub.platforms] / pr.tables.speed[sub.platforms]
        t_ref = max(float(held_travel.max(initial=0.0)), SWEEP_ROOM * float(free_travel.max(initial=0.0)))
        s = tb.env_speed
        # The latest any member may still move: the longest hold, then the envelope's
        # latest late arrival.
        t_end = t_ref + pr.window + tb.env_delay + t_ref * s / (1.0 - s)
        box = time_boxes(held_tables, held_x[None, :], t_ref, t_end, SWEEP_SLABS)[0][0]
        # The pair limits of each free platform (row) with each held one (column).
        col = np.full(len(tb.speed), -1, dtype=np.int64)
        col[held] = np.arange(len(held))
        row = np.full(len(tb.speed), -1, dtype=np.int64)
        row[free_local] = np.arange(len(free_local))
        i, j = tb.pair_i, tb.pair_j
        held_end = np.where(tb.active[j] == 0, j, np.where(tb.active[i] == 0, i, -1))
        free_end = np.where(held_end == j, i, j)
        mixed = held_end >= 0
        safe = np.full((len(free_local), len(held)), -np.inf)
        reach = np.full((len(free_local), len(held)), np.inf)
        safe[row[free_end[mixed]], col[held_end[mixed]]] = tb.pair_safe[mixed]
        reach[row[free_end[mixed]], col[held_end[mixed]]] = tb.pair_range[mixed]
        pair_held = np.where(mixed, col[np.maximum(held_end, 0)], -1)
        m = len(tb.speed)
        length, travel = np.zeros(m), np.zeros(m)
        length[held], travel[held] = held_length, held_travel
        defaults = {"length": length, "travel": travel, "geofence": np.zeros(m),
                    "geo_fence": np.full(m, NO_FENCE, dtype=np.int64), "geo_seg": np.full(m, -1, dtype=np.int64),
                    "turning": np.zeros(m), "rho_min": np.full(m, np.inf), "rho_wp": np.full(m, -1, dtype=np.int64),
                    "unflyable": np.zeros(m)}
        return cls(t_ref, t_end, free_tables, held, held_index(box), safe, reach, pair_held, defaults)

    def measure(self, sub: SubProblem, Xs: np.ndarray, X: np.ndarray) -> Raw | None:
        """The sub-problem's measurements of sub-candidates ``Xs`` (b, dim), whose member
        genes are ``X`` (b, member genes), measuring only the held members that some
        candidate may meet or lose; None when a candidate's travel time exceeds ``t_ref``
        (the caller then measures every member)."""
        box, length = time_boxes(self.free_tables, Xs, self.t_ref, self.t_end, SWEEP_SLABS)
        if length.size and (length / self.free_tables.speed).max() > self.t_ref:
            return None
        b, k = length.shape
        moving = box.reshape(b * k, SWEEP_SLABS, 4)
        met = flag_meetings(moving, np.tile(np.arange(k), b), self.index, self.safe, self.reach)
        met = met.reshape(b, k, -1).any(axis=1)  # (b, h): held members a candidate may meet
        tb = sub.tables
        kept = tb.active.astype(bool)
        kept[self.held[met.any(axis=0)]] = True
        rows = np.flatnonzero(kept)
        mixed = self.pair_held >= 0
        measured = ~mixed | kept[self.held[np.maximum(self.pair_held, 0)]]
        q = np.flatnonzero(measured)
        # A pair some candidate needs is measured for those candidates only.
        skip = np.zeros((b, len(q)), dtype=bool)
        m = mixed[q]
        skip[:, m] = ~met[:, self.pair_held[q[m]]]
        local = np.cumsum(kept) - 1
        idle = self.defaults["travel"][~kept]
        reduced = _take(tb, rows, local[tb.pair_i[q]], local[tb.pair_j[q]], q, active=tb.active[rows].astype(bool),
                        t_floor=max(tb.t_floor, float(idle.max(initial=0.0))), local=True)
        part = sub.problem._measure(reduced, X[:, _genes(tb, rows)], skip)
        out = {}
        for name, (dtype, per_pair) in RAW_LAYOUT.items():
            if per_pair:
                full = np.full((b, len(measured)), _UNMEASURED[name])
                full[:, q] = getattr(part, name)
            else:
                full = np.repeat(self.defaults[name][None, :], b, axis=0)
                full[:, rows] = getattr(part, name)
            out[name] = full
        return Raw(**out)


#: What a sub-problem reports for a pair it did not measure (provably clear of both limits).
_UNMEASURED = {"dmin": np.inf, "tmin": np.nan, "dmax": 0.0, "tmax": np.nan}


def _take(tb: Tables, rows: np.ndarray, pair_i: np.ndarray, pair_j: np.ndarray, pairs: np.ndarray, *,
          active: np.ndarray, t_floor: float, local: bool = False) -> Tables:
    """The tables of platforms ``rows`` of ``tb`` and of the pairs ``pairs`` between them.

    ``pair_i``, ``pair_j`` (P,) are the pairs' platforms as indices into the new tables'
    rows when ``local``, else as rows of ``tb`` (mapped here); ``pairs`` (P,) are the
    pairs' rows of ``tb``'s pair arrays; ``active`` (len(rows),) bool: the platforms whose
    fences and turns are measured; ``t_floor`` seconds: the common arrival is at least this.
    """
    if not local:
        index = np.full(len(tb.speed), -1, dtype=np.int64)
        index[rows] = np.arange(len(rows))
        pair_i, pair_j = index[pair_i], index[pair_j]
    n_wp = tb.n_wp[rows]
    return tb._replace(
        start=tb.start[rows], finish=tb.finish[rows], speed=tb.speed[rows], flow=tb.flow[rows],
        field_of=tb.field_of[rows], dyn=tb.dyn[rows], turn_r=tb.turn_r[rows], n_wp=n_wp,
        gene_off=np.concatenate([[0], np.cumsum(2 * n_wp)[:-1]]).astype(np.int64),
        pt_off=np.concatenate([[0], np.cumsum(n_wp + 2)]).astype(np.int64), dom=tb.dom[rows],
        pair_i=np.asarray(pair_i, dtype=np.int64), pair_j=np.asarray(pair_j, dtype=np.int64),
        pair_safe=tb.pair_safe[pairs], pair_range=tb.pair_range[pairs],
        active=np.asarray(active).astype(np.int64), t_floor=float(t_floor),
        hold_off=int(2 * n_wp.sum()) if tb.hold_off >= 0 else -1)


def _reach_box(tb: Tables, a: int, lo_all: np.ndarray, hi_all: np.ndarray) -> np.ndarray:
    """Box (4,) of platform ``a``'s start, finish and waypoint bounds ``lo_all``, ``hi_all`` (D,)."""
    g = slice(tb.gene_off[a], tb.gene_off[a] + 2 * tb.n_wp[a])
    xs = np.concatenate([[tb.start[a, 0], tb.finish[a, 0]], lo_all[g][0::2], hi_all[g][0::2]])
    ys = np.concatenate([[tb.start[a, 1], tb.finish[a, 1]], lo_all[g][1::2], hi_all[g][1::2]])
    return np.array([xs.min(), ys.min(), xs.max(), ys.max()])


def _genes(tb: Tables, platforms: np.ndarray) -> np.ndarray:
    """Gene indices of ``platforms`` in a whole candidate: their waypoints in their order,
    then their holds in the same order (with an arrival window, ``tb.hold_off`` >= 0).
    Ascending for ascending ``platforms``: the layout :func:`_take` gives their tables."""
    platforms = np.asarray(platforms, dtype=np.int64)
    size = 2 * tb.n_wp[platforms]
    first = np.repeat(tb.gene_off[platforms] - np.concatenate([[0], np.cumsum(size)[:-1]]), size)
    wp = (first + np.arange(int(size.sum()))).astype(np.int64)
    if tb.hold_off < 0:
        return wp
    return np.concatenate([wp, tb.hold_off + platforms]).astype(np.int64)


def _incidence(pair_i: np.ndarray, pair_j: np.ndarray, n: int):
    """Sparse (n, P) matrix: which platforms each pair touches (to spread pair violations)."""
    import scipy.sparse  # not at import time (`import swarmplan` stays light)

    P = len(pair_i)
    rows = np.concatenate([pair_i, pair_j])
    cols = np.concatenate([np.arange(P), np.arange(P)])
    return scipy.sparse.csr_matrix((np.ones(2 * P), (rows, cols)), shape=(n, P))


def _per_platform(per_pair: np.ndarray, incidence) -> np.ndarray:
    """(b, P) per-pair values summed onto their two platforms: (b, n)."""
    return np.asarray((incidence @ per_pair.T).T)


def effective_clearance(scenario: Scenario, wanted: float) -> float:
    """The clearance a planner can keep: ``wanted``, or less where the scenario itself
    sits closer than that to a limit.

    Starts and finishes are given, and at ``t = 0`` (mission end) every platform is at
    its start (finish).  A start on the keep-in boundary, or two starts exactly a safe
    distance apart, must not make every candidate infeasible, so the clearance is at
    most half the slack of those fixed configurations.

    Returns
    -------
    float, metres (>= 0).
    """
    slack = [2.0 * wanted]
    plats = scenario.platforms
    for p in plats:
        dom = scenario.domains[p.domain]
        for pt in (p.start, p.finish):
            point = shapely.Point(pt)
            slack.append(dom.keep_in.shape().exterior.distance(point))
            slack += [f.shape().exterior.distance(point) for f in dom.keep_out if isinstance(f, Polygon)]
            slack += [math.hypot(pt[0] - f.center[0], pt[1] - f.center[1]) - f.radius
                      for f in [*dom.keep_out, dom.keep_in] if isinstance(f, Circle)]
    lim = PairLimits.of(scenario)
    for end in ("start", "finish"):
        xy = np.array([getattr(p, end) for p in plats], dtype=float)
        d = np.hypot(*(xy[lim.pair_i] - xy[lim.pair_j]).T)
        slack.append(float(np.min(np.abs(d - lim.separation)[lim.has_separation], initial=np.inf)))
        slack.append(float(np.min(np.abs(lim.range - d)[lim.has_range], initial=np.inf)))
    return max(0.0, min(abs(v) for v in slack) / 2.0)


def build_tables(scenario: Scenario, flyable: bool = False, arc_tol: float = ARC_TOL_M,
                 margin: float = 0.0, turn_margin: float = 0.0, pair_safe: np.ndarray | None = None,
                 pair_range: np.ndarray | None = None, broad: bool = False,
                 tolerance: tuple[float, float] = (0.0, 0.0), holds: bool = False) -> tuple[Geometry, Tables]:
    """Flatten a scenario into the arrays the compiled kernels read: its fences
    (:class:`~swarmplan.constraints.Geometry`) and its platforms, pairs and settings
    (:class:`~swarmplan.constraints.Tables`).

    Parameters
    ----------
    flyable : check flown paths (turn arcs) instead of polylines
    arc_tol : metres, chord tolerance of sampled arcs
    margin : metres by which keep-outs grow and keep-ins shrink (conservative checks)
    turn_margin : metres added to every minimum turning radius
    pair_safe, pair_range : (P,) metres, every pair's limits as checked (see
        :class:`~swarmplan.constraints.Tables`); default no limits
    broad : use the kernels' broad phase
    tolerance : (delay_s, speed_pct), the execution envelope the pair checks hold for
    holds : candidates end with one hold gene per platform (an arrival window)
    """
    names = list(scenario.domains)
    plats = scenario.platforms
    n_wp = np.array([p.waypoints for p in plats], dtype=np.int64)
    gene_off = np.concatenate([[0], np.cumsum(2 * n_wp)[:-1]]).astype(np.int64)
    pt_off = np.concatenate([[0], np.cumsum(n_wp + 2)]).astype(np.int64)

    kin_kind, kin_polys, kin_circ = [], [], []
    ko_polys, ko_index, ko_dom_off = [], [], [0]
    kc, kc_index, kc_dom_off = [], [], [0]
    for name in names:
        dom = scenario.domains[name]
        if isinstance(dom.keep_in, Circle):
            kin_kind.append(1)
            kin_polys.append(np.zeros((0, 2)))
            kin_circ.append([*dom.keep_in.center, dom.keep_in.radius - margin])
        else:
            kin_kind.append(0)
            kin_polys.append(_offset(dom.keep_in.points, -margin))
            kin_circ.append([0.0, 0.0, 0.0])
        for k, fence in enumerate(dom.keep_out):
            if isinstance(fence, Circle):
                kc.append([*fence.center, fence.radius + margin])
                kc_index.append(k)
            else:
                ko_polys.append(_offset(fence.points, margin))
                ko_index.append(k)
        ko_dom_off.append(len(ko_polys))
        kc_dom_off.append(len(kc))

    kin_xy = np.concatenate(kin_polys) if kin_polys else np.zeros((0, 2))
    kin_off = np.concatenate([[0], np.cumsum([len(p) for p in kin_polys])]).astype(np.int64)
    ko_xy, ko_off, ko_bbox = polygon_arrays(ko_polys)
    kin_cbox, kin_coff = polygon_chunks(kin_xy.reshape(-1, 2), kin_off)
    ko_cbox, ko_coff = polygon_chunks(ko_xy.reshape(-1, 2), ko_off)
    sizes = [len(p) for p in kin_polys + ko_polys] or [0]
    pairs = scenario.pairs()
    flows = platform_flows(scenario)
    fields = _Fields.of(scenario)
    dyn = platform_dynamics(scenario)
    geometry = Geometry(
        kin_kind=np.array(kin_kind, dtype=np.int64),
        kin_xy=np.ascontiguousarray(kin_xy.reshape(-1, 2)),
        kin_off=kin_off,
        kin_circ=np.array(kin_circ, dtype=float).reshape(-1, 3),
        ko_xy=np.ascontiguousarray(ko_xy.reshape(-1, 2)),
        ko_off=ko_off,
        ko_bbox=ko_bbox.reshape(-1, 4),
        kin_cbox=kin_cbox, kin_coff=kin_coff, ko_cbox=ko_cbox, ko_coff=ko_coff,
        ko_index=np.array(ko_index, dtype=np.int64),
        ko_dom_off=np.array(ko_dom_off, dtype=np.int64),
        kc=np.array(kc, dtype=float).reshape(-1, 3),
        kc_index=np.array(kc_index, dtype=np.int64),
        kc_dom_off=np.array(kc_dom_off, dtype=np.int64),
        buf_len=int(2 * max(sizes) + 2),  # crossings, or both ends of collinear edges
    )
    tables = Tables(
        start=np.array([p.start for p in plats], dtype=float),
        finish=np.array([p.finish for p in plats], dtype=float),
        speed=np.array([p.speed_mps for p in plats], dtype=float),
        turn_r=np.array([p.min_turn_radius_m + turn_margin for p in plats], dtype=float),
        n_wp=n_wp,
        gene_off=gene_off,
        pt_off=pt_off,
        dom=np.array([names.index(p.domain) for p in plats], dtype=np.int64),
        active=np.ones(len(plats), dtype=np.int64),
        pair_i=np.array([i for i, _ in pairs], dtype=np.int64),
        pair_j=np.array([j for _, j in pairs], dtype=np.int64),
        pair_safe=np.full(len(pairs), -np.inf) if pair_safe is None else np.asarray(pair_safe, dtype=float),
        pair_range=np.full(len(pairs), np.inf) if pair_range is None else np.asarray(pair_range, dtype=float),
        broad=int(broad),
        t_floor=0.0,
        dt=float(scenario.time_step_s),
        flyable=int(flyable),
        arc_tol=float(arc_tol),
        # Enough chords for a half turn of the largest radius: a larger radius needs more
        # of them to stay within arc_tol of its arc (a turn's radius is at most turn_r).
        arc_pts=int(np.ceil(np.pi / arc_step(max(p.min_turn_radius_m for p in plats) + turn_margin, arc_tol))) + 3,
        env_delay=float(tolerance[0]),
        env_speed=float(tolerance[1]) / 100.0,
        hold_off=int(2 * n_wp.sum()) if holds else -1,
        flow=flows,
        flowing=int(bool(np.any(flows != 0.0)) or fields.n > 0 or bool(np.any(dyn != 0.0))),
        field_of=fields.field_of, fdata=fields.data, fshape=fields.shape, fmeta=fields.meta,
        passes=fields.passes,
        dyn=dyn,
    )
    return geometry, tables


def platform_dynamics(scenario: Scenario) -> np.ndarray:
    """(n, DYN_COLS) each platform's dynamics row (:func:`swarmplan.dynamics.as_row`):
    its ``vehicle_type``'s ArduPilot defaults (a boat on the water, a plane in the air
    when none is given) with its own ``dynamics`` overrides, when the scenario's
    ``timing`` is ``dynamics``; zeros (constant speed) otherwise."""
    out = np.zeros((len(scenario.platforms), DYN_COLS))
    if scenario.timing != "dynamics":
        return out
    for k, p in enumerate(scenario.platforms):
        kind = scenario.domains[p.domain].kind
        over = p.dynamics.model_dump() if p.dynamics is not None else None
        out[k] = as_row(dynamics_for(p.vehicle_type or VEHICLE_TYPES[kind][0], "ardupilot", over))
    return out


def platform_flows(scenario: Scenario) -> np.ndarray:
    """(n, 2) m/s, the steady flow each platform moves in (its domain's ``flow``: current
    on the water, wind in the air; 0 where a domain has none or its flow is gridded; a
    uniform gridded flow is that steady flow), ``(east, north)``."""
    out = np.zeros((len(scenario.platforms), 2))
    for k, p in enumerate(scenario.platforms):
        flow = scenario.domains[p.domain].flow
        if isinstance(flow, SteadyFlow):
            out[k] = flow.vector()
        elif isinstance(flow, GridFlow) and flow.uniform() is not None:
            out[k] = flow.uniform()
    return out


def peak_flows(scenario: Scenario) -> np.ndarray:
    """(n,) m/s, the strongest flow each platform can meet (steady or anywhere in its
    gridded field): no ground speed is above ``speed + peak``."""
    out = np.zeros(len(scenario.platforms))
    for k, p in enumerate(scenario.platforms):
        flow = scenario.domains[p.domain].flow
        if isinstance(flow, SteadyFlow):
            out[k] = flow.speed_mps
        elif isinstance(flow, GridFlow):
            out[k] = float(np.hypot(*flow.grid.arrays().reshape(-1, 2).T).max())
    return out


#: Timing passes in a flow that changes in time (each with the previous departures).
FLOW_PASSES = 3


@dataclass(frozen=True)
class _Fields:
    """The gridded flows of a scenario as the kernels read them (see :class:`Tables`)."""

    n: int
    field_of: np.ndarray
    data: np.ndarray
    shape: np.ndarray
    meta: np.ndarray
    passes: int

    @classmethod
    def of(cls, scenario: Scenario) -> "_Fields":
        names = [n for n, d in scenario.domains.items()
                 if isinstance(d.flow, GridFlow) and d.flow.uniform() is None]
        field_of = np.array([names.index(p.domain) if p.domain in names else -1 for p in scenario.platforms],
                            dtype=np.int64)
        data, shape, meta, passes, base = [], [], [], 1, 0
        for name in names:
            dom = scenario.domains[name]
            g, tol = dom.flow.grid, dom.flow.tolerance_mps
            a = g.arrays()  # (nt, ny, nx, 2)
            data.append(a.reshape(-1, 2))
            shape.append([base, g.nt, g.ny, g.nx])
            base += a.shape[0] * a.shape[1] * a.shape[2]
            # Legs are timed in sub-pieces along which the flow changes by at most ``tol``:
            # in space by the grid's steepest slope, in time by its fastest change over a
            # sub-piece's duration at the slowest ground speed.
            grad = max(float(np.abs(np.diff(a, axis=2)).max(initial=0.0)) / g.dx,
                       float(np.abs(np.diff(a, axis=1)).max(initial=0.0)) / g.dy)
            rate = float(np.abs(np.diff(a, axis=0)).max(initial=0.0)) / g.dt_s
            slowest = min([p.speed_mps for p in scenario.platforms if p.domain == name], default=1.0)
            peak = float(np.hypot(a[..., 0], a[..., 1]).max())
            pace = max(slowest - peak, 0.1 * slowest)
            change = max(grad, rate / pace)  # m/s of flow per metre of sub-piece
            meta.append([g.x0, g.y0, g.dx, g.dy, g.t0_s, g.dt_s, tol / change if change > 0 else 1e12])
            passes = max(passes, FLOW_PASSES if g.nt > 1 else 1)
        return cls(len(names), field_of, np.concatenate(data) if data else np.zeros((0, 2)),
                   np.array(shape, dtype=np.int64).reshape(-1, 4), np.array(meta, dtype=float).reshape(-1, 7), passes)


def _offset(points, distance: float) -> np.ndarray:
    """Polygon vertices grown (``distance > 0``) or shrunk by ``distance`` metres.

    Growing uses mitred corners (limit 10), which contain the exact (round) offset.
    Shrinking uses round corners of 4 segments per quarter circle buffered by 1.01 times
    the distance: this keeps at least ``1.01 cos(3 pi / 32) = 0.967`` of it at a reflex
    corner (:func:`swarmplan.fences.grow`), not the certified
    :func:`swarmplan.fences.chord_factor`; kept so that plans do not change.
    """
    pts = np.asarray(points, dtype=float)
    if distance == 0.0:
        return pts
    poly = shapely.Polygon(pts)
    if distance > 0:
        out = fences.grow(poly, distance, join=fences.MITRE, mitre_limit=10.0)
    else:
        out = fences.shrink(poly, -distance, join=fences.ROUND, quad_segs=4, factor=1.01)
    if out.geom_type == "MultiPolygon":  # a shrunken keep-in can split; keep the largest part
        out = max(out.geoms, key=lambda g: g.area)
    return np.asarray(out.exterior.coords[:-1], dtype=float)
