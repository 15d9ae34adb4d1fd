"""Rollouts: a plan's mission re-timed under execution errors and checked exactly.

Checking a rollout
------------------
Perturbed timing changes only *when* a vehicle is where; its path is the plan's.  So
the geo-fence and turning constraints hold or fail exactly as in the plan, for every
rollout (they are reported, with those constant verdicts).  Separation and links are
checked by the planning kernel's exact continuous-time pair check on the re-timed paths
(:func:`swarmplan.constraints.pair_extremes_timed`), with the limits ``swarmplan check``
applies (no clearance; in flyable mode tightened by the arc tolerance).  The mission of
a rollout ends when its last vehicle arrives; a vehicle waits at its start before its
departure and at its finish after its arrival, as in planning.

Margins: collision, the closest approach minus the separation needed; link, the range
minus the largest distance.  A constraint holds when its margin is >= 0.

Which vehicles matter
---------------------
For every rollout and vehicle ``p`` the rollout is also flown with *only* ``p``
perturbed (its speed error, delay and the flow on it; everybody else as planned).
``failure_rate_alone`` is the share of those in which a constraint ``p`` takes part in
fails.  Vehicles are ranked by it: it is causal (the other vehicles' errors are held at
zero) and uses the very samples of the full rollouts.  ``involvement`` (the share of
failed full rollouts in which a failing pair includes ``p``) is reported beside it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np

from ..constraints import (Tables, checked_paths, checked_ramps, checked_times, hold_drifts, hold_ramps,
                           pair_extremes_timed)
from ..timeline import departures, leg_times_batch
from .model import ErrorModel

#: Rollouts per task (the samples do not depend on it: :data:`DRAW_BLOCK`).
CHUNK_SIZE = 250


# -- the mission as the kernels see it ----------------------------------------------


@dataclass
class Mission:
    """A plan's checked paths and schedule, flat, for re-timing (picklable: one copy per
    Dask worker).  ``n`` vehicles, ``N`` path points, ``P`` pairs."""

    ids: list
    surface: np.ndarray  # (n,) bool: surface domain (current), else air (wind)
    speed: np.ndarray  # (n,) m/s through the medium, as planned
    departure: np.ndarray  # (n,) s, the plan's schedule
    length: np.ndarray  # (n,) m, checked (arc) length
    pts: np.ndarray  # (N, 2) m, the checked paths
    off: np.ndarray  # (n + 1,)
    seg_len: np.ndarray  # (N - 1,) m, arc length of the piece from point k to k + 1
    seg_dir: np.ndarray  # (N - 1, 2) unit chord direction (0 for a zero-length piece)
    seg_owner: np.ndarray  # (N - 1,) vehicle of piece k, -1 between two vehicles' paths
    tables: Tables  # the problem's tables (pairs measured)
    safe: np.ndarray  # (P,) m, separation as checked; NaN: no collision check
    reach: np.ndarray  # (P,) m, link range as checked; inf: no link needed
    fence_ok: np.ndarray  # (n,) bool, geo-fence holds (timing does not change it)
    turning_ok: np.ndarray  # (n,) bool, turning (flyable: arcs fit) holds, whatever the flow
    constraint_mode: str = "polyline"
    scenario: str = ""  # the scenario's name
    tolerance: tuple = (0.0, 0.0)  # the execution envelope (delay_s, speed_pct) the plan was checked for
    flow: np.ndarray | None = None  # (n, 2) m/s, the steady flow the plan was made in (None: still)
    cum: np.ndarray | None = None  # (N,) m, arc length from each path's start (the kernels')
    planned_times: np.ndarray | None = None  # (N,) s after departure, the plan's passing times
    env_fast: np.ndarray | None = None  # (n,) the envelope's fastest progress relative to the plan
    env_slow: np.ndarray | None = None  # (n,) and its slowest (leg_times_into)
    ramps: tuple | None = None  # ((n,), (n,)) s, the planned start from rest and final stop (timing: dynamics)
    #: (n,) bool, holds station at its start and finish in the plan's own flow, as the check
    #: judges it (each rollout judges its own: :func:`holds_station`)
    station_ok: np.ndarray | None = None

    @property
    def n(self) -> int:
        return len(self.ids)

    @property
    def pair_i(self) -> np.ndarray:
        return self.tables.pair_i

    @property
    def pair_j(self) -> np.ndarray:
        return self.tables.pair_j

    def restricted(self, pairs: np.ndarray) -> "Mission":
        """The same mission measuring only the pairs ``pairs`` (indices)."""
        tb = self.tables._replace(pair_i=self.tables.pair_i[pairs], pair_j=self.tables.pair_j[pairs],
                                  pair_safe=self.tables.pair_safe[pairs], pair_range=self.tables.pair_range[pairs])
        return replace(self, tables=tb, safe=self.safe[pairs], reach=self.reach[pairs])

    def pairs_of(self, p: int) -> np.ndarray:
        """Indices of the pairs with a limit that vehicle ``p`` is part of."""
        limited = ~np.isnan(self.safe) | np.isfinite(self.reach)
        return np.flatnonzero(((self.pair_i == p) | (self.pair_j == p)) & limited)


def mission(plan, scenario=None, constraint_mode: str | None = None, *, own: bool = True) -> Mission:
    """The mission of a plan (file, dict or :class:`~swarmplan.plan.Plan`) in a scenario
    (None: the one the plan records it was made for), judged by the exact continuous
    check in the plan's constraint mode (or ``constraint_mode``: "polyline" or "flyable").
    ``own``: the scenario must be the plan's own (as for the rollouts); False: any the
    plan's platforms fit (as ``swarmplan check`` takes one, for its tolerances).

    Raises
    ------
    ScenarioError
        The plan does not fit the scenario (as ``swarmplan check``), ``scenario`` is not
        the one the plan records it was made for (its content differs), or ``scenario``
        is None and the plan's own cannot be found (see :func:`swarmplan.io.scenario_for_plan`).
    """
    from ..io.loader import scenario_for_plan
    from ..plan import Plan
    from ..planner import plan_problem

    plan = plan if isinstance(plan, Plan) else Plan.from_dict(plan) if isinstance(plan, dict) else Plan.read(plan)
    if own or scenario is None:
        scenario = scenario_for_plan(plan.source, scenario)[0]

    sc, _, problem, x = plan_problem(scenario, plan, time_check="continuous", constraint_mode=constraint_mode)
    ev = problem.evaluate(x[None, :], exact=True)
    pts, cum, off = checked_paths(problem.tables, x)
    n = len(sc.platforms)
    speed = problem.tables.speed.copy()
    length = cum[off[1:] - 1]
    holds = problem.holds(x)
    planned, _, fast, slow = checked_times(problem.tables, pts, cum, off, holds)
    ramps = checked_ramps(problem.tables, pts, cum, off, holds) if problem.tables.dyn.any() else None
    owner = np.full(len(pts) - 1, -1, dtype=np.int64)
    for p in range(n):
        owner[off[p]:off[p + 1] - 1] = p
    chord = np.diff(pts, axis=0)
    size = np.hypot(chord[:, 0], chord[:, 1])
    seg_dir = np.divide(chord, size[:, None], out=np.zeros_like(chord), where=size[:, None] > 0)
    seg_len = np.where(owner >= 0, np.diff(cum), 0.0)
    safe = np.where(np.isnan(problem.safe), np.nan, problem.safe_checked)
    return Mission(
        ids=[p.id for p in sc.platforms],
        surface=np.array([sc.domains[p.domain].kind == "surface" for p in sc.platforms]),
        speed=speed, departure=departures(ev.travel_time[0], holds), length=length, pts=pts, off=off,
        seg_len=seg_len, seg_dir=seg_dir, seg_owner=owner, tables=problem.tables, safe=safe,
        reach=problem.range_checked.copy(), fence_ok=ev.raw.geofence[0] <= 0.0,
        # the arcs only: station keeping depends on each rollout's flow and speeds
        turning_ok=ev.raw.turning[0] <= 0.0,
        station_ok=hold_drifts(problem.tables, ev.travel_time[0], holds, fast, slow).sum(axis=1) <= 0.0,
        constraint_mode=problem.constraint_mode, scenario=sc.name, tolerance=problem.tolerance,
        flow=problem.tables.flow.copy(), cum=cum, planned_times=planned, env_fast=fast, env_slow=slow, ramps=ramps)


# -- re-timing and checking ---------------------------------------------------------


class Outcome(NamedTuple):
    """Rollouts judged; ``R`` rollouts, ``P`` pairs of the mission."""

    flyable: np.ndarray  # (R,) bool: every leg of every vehicle could be flown
    unflyable_vehicle: np.ndarray  # (R,) int: first vehicle with an unflyable leg, -1 none
    collision: np.ndarray  # (R, P) m, closest approach minus separation; NaN: no check / unflyable
    link: np.ndarray  # (R, P) m, range minus largest distance; NaN: no link / unflyable
    tmin: np.ndarray  # (R, P) s, moment of the closest approach
    tmax: np.ndarray  # (R, P) s, moment of the largest distance


def passing_times(m: Mission, factor: np.ndarray, flow: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """When each vehicle passes each of its path points, after its departure.

    Parameters
    ----------
    factor : (R, n) speed through the medium relative to ``speed_mps`` (a factor <= 0
        cannot move: its vehicle is unflyable)
    flow : (n, 2) or (R, n, 2) m/s, the flow on each vehicle

    Returns
    -------
    times : (R, N) s, 0 at each vehicle's start
    flyable : (R,) bool
    unflyable_vehicle : (R,) int, the first vehicle with an unflyable leg (-1: none)
    """
    times, ok, _ = passing_each(m, factor, flow)
    flyable = ok.all(axis=1)
    bad = np.where(flyable, -1, np.argmin(ok, axis=1)) if m.n else np.full(len(flyable), -1)
    return times, flyable, bad


def passing_each(m: Mission, factor: np.ndarray, flow: np.ndarray) -> tuple[np.ndarray, np.ndarray, tuple | None]:
    """(times (R, N) s, flyable (R, n) bool per vehicle, ramps) of :func:`passing_times`;
    ``ramps`` (shift, tail), each (R, n) s, the start from rest and final stop of each
    vehicle's speed profile (None at constant speed: :func:`timed` flies them as the check does)."""
    factor = np.atleast_2d(np.asarray(factor, dtype=float))
    R = factor.shape[0]
    flow = np.ascontiguousarray(np.broadcast_to(np.asarray(flow, dtype=float), (R, m.n, 2)))
    times = np.zeros((R, len(m.pts)))
    unflyable, fast, slow, shift, tail = (np.empty((R, m.n)) for _ in range(5))
    moving = factor > 0.0  # the ground speed of a negative speed would pass for its opposite's
    # The planning kernels' one leg-duration computation (ground speed per piece, the
    # vehicles' dynamics when the scenario times them so).
    leg_times_batch(m.pts, m.cum, m.off, m.speed[None, :] * np.where(moving, factor, 1.0), flow, 0.0, times,
                    unflyable, fast, slow, m.tables.dyn, shift, tail)
    return times, (unflyable <= 0.0) & moving, (shift, tail) if m.tables.dyn.any() else None


def simulate(m: Mission, factor: np.ndarray, delay: np.ndarray, flow: np.ndarray | None = None) -> Outcome:
    """Fly rollouts and measure every pair with the exact continuous check.

    Parameters
    ----------
    factor : (R, n) speed through the medium relative to ``speed_mps`` (1: as planned)
    delay : (R, n) s after the scheduled departure
    flow : (n, 2) or (R, n, 2) m/s, or None for still air and water

    Returns
    -------
    Outcome
    """
    times, ok, ramps = passing_each(m, factor, np.zeros((m.n, 2)) if flow is None else flow)
    flyable = ok.all(axis=1)
    bad = np.where(flyable, -1, np.argmin(ok, axis=1)) if m.n else np.full(len(flyable), -1)
    return timed(m, times, delay, flyable, bad, ramps)


def as_planned(m: Mission, moved: int | None = None, times: np.ndarray | None = None,
               delay: np.ndarray | None = None, flyable: np.ndarray | None = None,
               ramps: tuple | None = None) -> Outcome:
    """The plan flown as planned (its own passing times, in its own flow): every vehicle,
    or every vehicle but ``moved``, which passes its points at ``times`` (R, N) s (its
    columns are used) after a departure ``delay`` (R,) s late, ``flyable`` (R,) bool, with
    its speed profile's ``ramps`` (:func:`passing_each`)."""
    planned_ramps = None if m.ramps is None else (m.ramps[0][None, :], m.ramps[1][None, :])
    if moved is None:
        return timed(m, m.planned_times[None, :], np.zeros((1, m.n)), np.ones(1, dtype=bool), np.full(1, -1),
                     planned_ramps)
    R = times.shape[0]
    planned = np.repeat(m.planned_times[None, :], R, axis=0)
    own = slice(int(m.off[moved]), int(m.off[moved + 1]))
    planned[:, own] = times[:, own]
    late = np.zeros((R, m.n))
    late[:, moved] = delay
    if planned_ramps is not None:
        shift, tail = (np.repeat(r, R, axis=0) for r in planned_ramps)
        if ramps is not None:
            shift[:, moved], tail[:, moved] = ramps[0][:, moved], ramps[1][:, moved]
        planned_ramps = (shift, tail)
    return timed(m, planned, late, flyable, np.where(flyable, -1, moved), planned_ramps)


def timed(m: Mission, times: np.ndarray, delay: np.ndarray, flyable: np.ndarray, bad: np.ndarray,
          ramps: tuple | None = None) -> Outcome:
    """Measure every pair of ``m`` whose vehicles pass their points at ``times`` (R, N) s
    after departures ``delay`` (R, n) s late (``flyable`` (R,) bool, ``bad`` (R,) the
    first unflyable vehicle or -1).  With ``ramps`` (shift, tail), each (R, n) s, a speed
    profile's start from rest and stop: the vehicles move on the check's time coordinate
    (:func:`~swarmplan.constraints.hold_ramps`), waiting at their starts through the ramp,
    so a rollout at no error is where the check measured it."""
    delay = np.atleast_2d(np.asarray(delay, dtype=float))
    dep = m.departure[None, :] + delay
    if ramps is not None:
        times = hold_ramps(times, m.off, ramps[0], ramps[1])
        dep = dep + ramps[0]
    dmin, tmin, dmax, tmax = pair_extremes_timed(m.tables, m.pts, m.off, np.ascontiguousarray(times), dep)
    with np.errstate(invalid="ignore"):
        collision = dmin - m.safe[None, :]
        link = np.where(np.isfinite(m.reach), m.reach - dmax, np.nan)
    collision[~flyable] = np.nan
    link[~flyable] = np.nan
    return Outcome(flyable, bad, collision, link, tmin, tmax)


def holds_station(m: Mission, factor: np.ndarray, delay: np.ndarray, times: np.ndarray,
                  flow: np.ndarray) -> np.ndarray:
    """(R, n) bool: each vehicle holds its start while it waits to depart and its finish
    after it arrives, in each rollout's flow at that rollout's speed (as the check does for
    the plan's: ``timeline.hold_drift``).  A vehicle that waits somewhere in a flow
    stronger than its speed drifts away.

    Parameters
    ----------
    factor : (R, n) its speed over the planned one
    delay : (R, n) s, departure delays
    times : (R, N) s, passing times after departure (:func:`passing_times`)
    flow : (n, 2) m/s, the steady flow on each vehicle
    """
    arrival = m.departure[None, :] + delay + times[:, m.off[1:] - 1]
    return ~(_waits(m.departure[None, :] + delay, arrival, arrival.max(axis=1, initial=0.0)[:, None])
             & _too_strong(m, factor, flow))


def _waits(departure, arrival, last) -> np.ndarray:
    """It waits at its start (departs after t = 0) or at its finish (arrives before
    ``last``), beyond rounding (as ``timeline.hold_drift``, which ignores a wait of 1e-9)."""
    eps = 1e-9 * np.maximum(1.0, np.abs(last))
    return (departure > eps) | (arrival < last - eps)


def _too_strong(m: Mission, factor: np.ndarray, flow: np.ndarray) -> np.ndarray:
    """(R, n) the flow on it is stronger than its speed (still air and water: never)."""
    w = np.hypot(flow[:, 0], flow[:, 1])[None, :]
    return (w > 0.0) & (w > m.speed[None, :] * factor)


def inside_envelope(m: Mission, times: np.ndarray, delay: np.ndarray) -> np.ndarray:
    """Rollouts that stayed inside the plan's execution envelope: every vehicle left at
    most ``delay_s`` late and covered every leg at a ground speed within ``speed_pct`` of
    its planned speed (a plan that holds its envelope holds for all of them).

    Parameters
    ----------
    times : (R, N) s, passing times after departure (:func:`passing_times`)
    delay : (R, n) s, departure delays

    Returns
    -------
    (R,) bool
    """
    d_max, pct = m.tolerance
    s = pct / 100.0
    own = np.maximum(m.seg_owner, 0)
    moving = (m.seg_owner >= 0) & (m.seg_len > 0.0)
    took = np.diff(times, axis=1)  # (R, N - 1) s per piece (across two paths: unused)
    lo, hi = 1.0 - s, 1.0 + s
    if m.planned_times is not None and m.tables.flowing:
        # In a flow the envelope bounds each vehicle's progress along its planned time
        # coordinate (constraints.checked_times): within [slow, fast] of the plan's pace.
        planned = np.where(moving, np.diff(m.planned_times), 1.0)
        lo, hi = m.env_slow[own], m.env_fast[own]
    else:
        planned = np.where(moving, m.seg_len / m.speed[own], 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(moving, planned / took, 1.0)  # ground speed over planned speed
    # a hair of slack: a rollout exactly on the envelope's edge is inside it
    ok = (ratio >= lo - 1e-12) & (ratio <= hi + 1e-12)
    return ok.all(axis=1) & (delay <= d_max + 1e-12).all(axis=1)


def _fails(out: Outcome) -> tuple[np.ndarray, np.ndarray]:
    """(R, P) bool each: the pair's collision / link check fails (unflyable: neither)."""
    return out.collision < 0.0, out.link < 0.0


# -- Monte-Carlo chunks -------------------------------------------------------------


#: Rollouts drawn from one Generator (its own child of the seed): a rollout's errors
#: depend on the seed and its index alone, however the rollouts are cut into chunks, and
#: more rollouts keep the first ones.
DRAW_BLOCK = 64


def draws(errors: ErrorModel, seed: int, start: int, size: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Speed errors (fractions) and departure delays (s) of rollouts ``start`` to
    ``start + size - 1``: (size, n) each, from the blocks of :data:`DRAW_BLOCK` rollouts
    they fall in (block ``b`` draws from ``SeedSequence(seed, spawn_key=(b,))``, its
    speed errors first)."""
    e, d = np.empty((size, n)), np.empty((size, n))
    for b in range(start // DRAW_BLOCK, (start + size - 1) // DRAW_BLOCK + 1):
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(b,)))
        eb = rng.normal(0.0, errors.speed_sd, size=(DRAW_BLOCK, n))
        db = rng.uniform(0.0, errors.delay_max_s, size=(DRAW_BLOCK, n))
        lo, hi = max(start, b * DRAW_BLOCK), min(start + size, (b + 1) * DRAW_BLOCK)
        e[lo - start:hi - start] = eb[lo - b * DRAW_BLOCK:hi - b * DRAW_BLOCK]
        d[lo - start:hi - start] = db[lo - b * DRAW_BLOCK:hi - b * DRAW_BLOCK]
    return e, d


def run_chunk(m: Mission, errors: ErrorModel, seed: int, start: int, size: int) -> dict:
    """One task: rollouts ``start`` to ``start + size - 1`` (their errors: :func:`draws`);
    everything the summary needs.

    Returns
    -------
    dict of arrays: per rollout (``R = size``) and per pair counts (see the keys).
    """
    t0 = time.perf_counter()
    n = m.n
    e, d = draws(errors, seed, start, size, n)
    flow = errors.flows(m.surface)
    times, ok, ramps = passing_each(m, 1.0 + e, flow)
    flyable = ok.all(axis=1)
    out = timed(m, times, d, flyable, np.where(flyable, -1, np.argmin(ok, axis=1)) if n else np.full(size, -1),
                ramps)
    col_fail, link_fail = _fails(out)
    static_ok = bool(m.fence_ok.all() and m.turning_ok.all())
    station = holds_station(m, 1.0 + e, d, times, flow) | ~flyable[:, None]  # unflyable: failed already
    pair_fail = col_fail | link_fail
    holds = out.flyable & ~pair_fail.any(axis=1) & static_ok & station.all(axis=1)
    inside = flyable & inside_envelope(m, times, d)
    involved = np.zeros((size, n), dtype=bool)  # the vehicle is in a failing pair
    rows, cols = np.nonzero(pair_fail)
    involved[rows, m.pair_i[cols]] = True
    involved[rows, m.pair_j[cols]] = True
    alone = np.zeros((size, n), dtype=bool)
    # alone: p with its errors, the others on their planned arrivals (its finish wait is
    # until the last of them)
    strong = _too_strong(m, 1.0 + e, flow)
    planned_end = m.departure + (m.planned_times[m.off[1:] - 1] if m.planned_times is not None else m.length / m.speed)
    for p in range(n):  # p with its errors, everybody else as planned (in the plan's own flow)
        o = as_planned(m.restricted(m.pairs_of(p)), p, times, d[:, p], ok[:, p], ramps)
        cf, lf = _fails(o)
        others = np.max(np.delete(planned_end, p), initial=0.0)
        drifts = ok[:, p] & strong[:, p] & _waits(m.departure[p] + d[:, p],
                                                  m.departure[p] + d[:, p] + times[:, m.off[p + 1] - 1], others)
        alone[:, p] = (~o.flyable | cf.any(axis=1) | lf.any(axis=1) | ~m.fence_ok[p] | ~m.turning_ok[p]
                       | drifts)
    worst_col, worst_col_pair = _worst(out.collision)
    worst_link, worst_link_pair = _worst(out.link)
    return {
        "speed_error": e, "delay_s": d, "holds": holds, "flyable": out.flyable, "inside_envelope": inside,
        "station_ok": station.all(axis=1),
        "unflyable_vehicle": out.unflyable_vehicle,
        "collision_ok": out.flyable & ~col_fail.any(axis=1), "link_ok": out.flyable & ~link_fail.any(axis=1),
        "worst_collision_margin_m": worst_col, "worst_collision_pair": worst_col_pair,
        "worst_link_margin_m": worst_link, "worst_link_pair": worst_link_pair,
        "fails_alone": alone, "involved": involved,
        "pair_collision_fail": col_fail.sum(axis=0), "pair_link_fail": link_fail.sum(axis=0),
        "pair_unflyable": int((~out.flyable).sum()),
        "pair_collision_min": _nanmin0(out.collision), "pair_link_min": _nanmin0(out.link),
        "wall_s": time.perf_counter() - t0,
    }


def _worst(margins: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per rollout the smallest margin and its pair (NaN, -1 where no pair has one)."""
    if margins.shape[1] == 0:
        return np.full(margins.shape[0], np.nan), np.full(margins.shape[0], -1)
    filled = np.where(np.isnan(margins), np.inf, margins)  # margins are finite or NaN
    k = np.argmin(filled, axis=1)
    worst = filled[np.arange(len(k)), k]
    none = np.isinf(worst)
    return np.where(none, np.nan, worst), np.where(none, -1, k)


def _nanmin0(a: np.ndarray) -> np.ndarray:
    """Column minimum ignoring NaN (inf where a column has none)."""
    return np.where(np.isnan(a), np.inf, a).min(axis=0, initial=np.inf)
