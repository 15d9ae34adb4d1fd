"""How a plan holds up when the vehicles do not fly exactly as planned.

Execution errors
----------------
Each rollout draws, for every vehicle independently,

- a relative speed error ``e ~ Normal(0, speed_sd)``: the vehicle moves through the
  water (air) at ``(1 + e)`` times its ``speed_mps``;
- a departure delay ``d ~ Uniform(0, delay_max_s)`` seconds after its scheduled
  departure (the schedule is the plan's, eq. 14, made for the nominal speeds);

and applies a steady **current** to the vehicles of surface domains and a steady
**wind** to those of air domains.  A flow is ``(speed m/s, direction deg)``: the
direction the flow goes *toward*, degrees clockwise from north (+y), so ``0.5,90`` is
a 0.5 m/s current setting east (+x).  (For wind this is the opposite of the
meteorological "wind from": ``--wind 5,270`` blows toward the west.)

A vehicle holds its planned track: on a leg of unit direction ``u`` it heads so that its
velocity through the medium (size ``v``) plus the flow ``w`` points along ``u``, which
gives the ground speed ``g = u.w + sqrt(v^2 - (u x w)^2)``.  A leg where the cross-flow
is at least ``v`` (no heading holds the track) or where ``g <= 0`` (the vehicle cannot
make headway) is **unflyable**: the rollout fails with that reason.  On a flown turn arc
each sampled piece is flown at the ground speed of its chord.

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

Exact tolerances
----------------
For each vehicle alone (no flow, the others as planned): the largest departure delay and
the largest speed errors, faster and slower, under which every constraint it takes part
in still holds.  The margin ``m(x)`` (smallest margin of its pairs) is not monotone in
the delay or speed, so bisection alone could miss an earlier failure.  It is Lipschitz:
delaying the vehicle by ``dx`` moves it by at most ``v dx`` at every moment, and scaling
its speed by ``exp(du)`` by at most ``length * du``, so no margin moves faster than
that.  The search steps from 0 by ``m(x) / L`` (sphere tracing): every step is
certified to hold throughout.  Within :data:`TOL_M` of a limit it steps by ``TOL_M / L``
instead, and at the first step where the exact check fails it stops: the tolerance lies
in ``[lo, hi]`` with ``hi - lo <= TOL_M / L``, the check holds exactly at ``lo`` and fails
exactly at ``hi``, and no margin on ``[0, lo]`` is below ``-TOL_M / 2``.  A delay of the
vehicle's travel time or more starts it after everybody else has arrived, after which
nothing changes any more: a vehicle that holds up to there absorbs any delay.  Speed
errors are searched for speed factors in ``[1 / SPEED_FACTOR_CAP, SPEED_FACTOR_CAP]``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable, NamedTuple, Optional

import numpy as np

from ._callable import make_callable
from .constraints import Tables, checked_paths, pair_extremes_timed
from .errors import ScenarioError
from .timeline import departures

FLOW_CONVENTION = ("(speed m/s, direction deg): the direction the flow goes toward, clockwise from north (+y); "
                   "current acts on surface domains, wind on air domains")
#: Rollouts per task: fixed, so the samples (one Generator per chunk) do not depend on
#: how many workers run them.
CHUNK_SIZE = 250
#: Metres: the tolerance searches resolve each margin to this (see the module docstring).
TOL_M = 1e-5
#: Speed factors searched for the speed-error tolerances: ``[1/cap, cap]``.
SPEED_FACTOR_CAP = 10.0
#: Margin evaluations one tolerance search may spend before it reports what it certified.
MAX_STEPS = 50_000
QUANTILES = (0.0, 0.01, 0.05, 0.25, 0.5, 0.75, 0.95, 1.0)


# -- the error model ---------------------------------------------------------------


@dataclass(frozen=True)
class Flow:
    """A steady flow: speed (m/s) and the direction it goes toward (degrees clockwise
    from north, +y)."""

    speed_mps: float = 0.0
    toward_deg: float = 0.0

    def vector(self) -> np.ndarray:
        """(2,) m/s, ``(east, north)``."""
        a = math.radians(self.toward_deg)
        return np.array([self.speed_mps * math.sin(a), self.speed_mps * math.cos(a)])


def parse_flow(text: str | tuple | Flow | None, option: str = "--current") -> Flow:
    """A flow from ``"SPEED,DIRECTION"`` (or a pair, or a Flow); None is no flow.

    Raises
    ------
    ScenarioError
        One line naming ``option``: not two numbers, not finite, negative speed.
    """
    if text is None:
        return Flow()
    if isinstance(text, Flow):
        parts = [text.speed_mps, text.toward_deg]
    elif isinstance(text, str):
        parts = text.split(",")
    else:
        parts = list(text)
    try:
        if len(parts) != 2:
            raise ValueError
        speed, toward = (float(v) for v in parts)
    except (TypeError, ValueError):
        raise ScenarioError(f"{option}: expected SPEED,DIRECTION (m/s, degrees toward, clockwise from north), "
                            f"got {text!r}") from None
    if not (math.isfinite(speed) and math.isfinite(toward)):
        raise ScenarioError(f"{option}: speed and direction must be finite, got {text!r}")
    if speed < 0:
        raise ScenarioError(f"{option}: speed must be >= 0 m/s, got {speed:g}")
    return Flow(speed, toward % 360.0)


@dataclass(frozen=True)
class ErrorModel:
    """What goes wrong in execution (see the module docstring)."""

    speed_sd: float = 0.03
    delay_max_s: float = 10.0
    current: Flow = field(default_factory=Flow)
    wind: Flow = field(default_factory=Flow)

    def __post_init__(self):
        for name, option in (("speed_sd", "--speed-sd"), ("delay_max_s", "--delay-max")):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ScenarioError(f"{option}: must be a finite number, got {value!r}")
            if value < 0:
                raise ScenarioError(f"{option}: must be >= 0, got {value:g}")

    def flows(self, surface: np.ndarray) -> np.ndarray:
        """(n, 2) m/s: the current on surface vehicles, the wind on air vehicles."""
        return np.where(np.asarray(surface, dtype=bool)[:, None], self.current.vector(), self.wind.vector())

    def to_dict(self) -> dict:
        return {"speed_sd": self.speed_sd, "delay_max_s": self.delay_max_s,
                "current": {"speed_mps": self.current.speed_mps, "toward_deg": self.current.toward_deg},
                "wind": {"speed_mps": self.wind.speed_mps, "toward_deg": self.wind.toward_deg},
                "flow_convention": FLOW_CONVENTION}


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
    turning_ok: np.ndarray  # (n,) bool, turning (flyable: arcs fit) holds
    constraint_mode: str = "polyline"
    scenario: str = ""  # the scenario's name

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


def mission(plan, scenario=None, constraint_mode: str | None = None) -> Mission:
    """The mission of a plan (file, dict or :class:`~swarmplan.plan.Plan`) in a scenario
    (None: the one the plan records it was made for), judged by the exact continuous
    check in the plan's constraint mode (or ``constraint_mode``: "polyline" or "flyable").

    Raises
    ------
    ScenarioError
        The plan does not fit the scenario (as ``swarmplan check``), or ``scenario`` is
        None and the plan's own cannot be found (see :func:`swarmplan.io.scenario_for_plan`).
    """
    from .io.loader import scenario_for_plan
    from .plan import Plan
    from .planner import plan_problem

    if scenario is None:
        plan = plan if isinstance(plan, Plan) else Plan.from_dict(plan) if isinstance(plan, dict) else Plan.read(plan)
        scenario = scenario_for_plan(plan.source, None)[0]

    sc, _, problem, x = plan_problem(scenario, plan, time_check="continuous", constraint_mode=constraint_mode)
    ev = problem.evaluate(x[None, :], exact=True)
    pts, cum, off = checked_paths(problem.tables, x)
    n = len(sc.platforms)
    speed = problem.tables.speed.copy()
    length = cum[off[1:] - 1]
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
        speed=speed, departure=departures(length / speed), length=length, pts=pts, off=off,
        seg_len=seg_len, seg_dir=seg_dir, seg_owner=owner, tables=problem.tables, safe=safe,
        reach=problem.range_checked.copy(), fence_ok=ev.raw.geofence[0] <= 0.0, turning_ok=ev.raw.turning[0] <= 0.0,
        constraint_mode=problem.constraint_mode, scenario=sc.name)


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
    factor : (R, n) speed through the medium relative to ``speed_mps``
    flow : (n, 2) or (R, n, 2) m/s, the flow on each vehicle

    Returns
    -------
    times : (R, N) s, 0 at each vehicle's start
    flyable : (R,) bool
    unflyable_vehicle : (R,) int, the first vehicle with an unflyable leg (-1: none)
    """
    factor = np.atleast_2d(np.asarray(factor, dtype=float))
    R = factor.shape[0]
    flow = np.broadcast_to(np.asarray(flow, dtype=float), (R, m.n, 2))
    own = np.maximum(m.seg_owner, 0)
    v = m.speed[own][None, :] * factor[:, own]  # (R, S)
    w = flow[:, own, :]  # (R, S, 2)
    along = w[..., 0] * m.seg_dir[:, 0] + w[..., 1] * m.seg_dir[:, 1]
    across = m.seg_dir[:, 0] * w[..., 1] - m.seg_dir[:, 1] * w[..., 0]
    disc = v * v - across * across
    ground = along + np.sqrt(np.maximum(disc, 0.0))
    moving = (m.seg_owner >= 0) & (m.seg_len > 0.0)
    ok = ~moving | ((v > 0.0) & (disc >= 0.0) & (ground > 0.0))
    seg_t = np.where(moving, m.seg_len / np.where(moving & ok, ground, 1.0), 0.0)
    times = np.zeros((R, len(m.pts)))
    for p in range(m.n):
        o, e = m.off[p], m.off[p + 1]
        times[:, o + 1:e] = np.cumsum(seg_t[:, o:e - 1], axis=1)
    flyable = ok.all(axis=1)
    bad = np.where(flyable, -1, m.seg_owner[np.argmin(ok, axis=1)])
    return times, flyable, bad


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
    factor = np.atleast_2d(np.asarray(factor, dtype=float))
    delay = np.atleast_2d(np.asarray(delay, dtype=float))
    times, flyable, bad = passing_times(m, factor, np.zeros((m.n, 2)) if flow is None else flow)
    dep = m.departure[None, :] + delay
    dmin, tmin, dmax, tmax = pair_extremes_timed(m.tables, m.pts, m.off, times, dep)
    with np.errstate(invalid="ignore"):
        collision = dmin - m.safe[None, :]
        link = np.where(np.isfinite(m.reach), m.reach - dmax, np.nan)
    collision[~flyable] = np.nan
    link[~flyable] = np.nan
    return Outcome(flyable, bad, collision, link, tmin, tmax)


def _fails(out: Outcome) -> tuple[np.ndarray, np.ndarray]:
    """(R, P) bool each: the pair's collision / link check fails (unflyable: neither)."""
    return out.collision < 0.0, out.link < 0.0


# -- Monte-Carlo chunks -------------------------------------------------------------


def run_chunk(m: Mission, errors: ErrorModel, seed: np.random.SeedSequence, size: int) -> dict:
    """One task: ``size`` rollouts from their own Generator; everything the summary needs.

    Returns
    -------
    dict of arrays: per rollout (``R = size``) and per pair counts (see the keys).
    """
    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    n = m.n
    e = rng.normal(0.0, errors.speed_sd, size=(size, n))
    d = rng.uniform(0.0, errors.delay_max_s, size=(size, n))
    flow = errors.flows(m.surface)
    out = simulate(m, 1.0 + e, d, flow)
    col_fail, link_fail = _fails(out)
    static_ok = bool(m.fence_ok.all() and m.turning_ok.all())
    pair_fail = col_fail | link_fail
    holds = out.flyable & ~pair_fail.any(axis=1) & static_ok
    involved = np.zeros((size, n), dtype=bool)  # the vehicle is in a failing pair
    rows, cols = np.nonzero(pair_fail)
    involved[rows, m.pair_i[cols]] = True
    involved[rows, m.pair_j[cols]] = True
    alone = np.zeros((size, n), dtype=bool)
    for p in range(n):
        pairs = m.pairs_of(p)
        sub = m.restricted(pairs)
        f = np.ones((size, n))
        f[:, p] = 1.0 + e[:, p]
        dd = np.zeros((size, n))
        dd[:, p] = d[:, p]
        w = np.zeros((n, 2))
        w[p] = flow[p]
        o = simulate(sub, f, dd, w)
        cf, lf = _fails(o)
        alone[:, p] = ~o.flyable | cf.any(axis=1) | lf.any(axis=1) | ~m.fence_ok[p] | ~m.turning_ok[p]
    worst_col, worst_col_pair = _worst(out.collision)
    worst_link, worst_link_pair = _worst(out.link)
    return {
        "speed_error": e, "delay_s": d, "holds": holds, "flyable": out.flyable,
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


# -- exact tolerances ---------------------------------------------------------------


class Bracket(NamedTuple):
    """Result of a first-failure search over ``x >= 0``."""

    lo: float  # the check holds exactly here (and, certified, on [0, lo])
    hi: float  # the check fails exactly here; inf: it never fails (up to the cap)
    limited_by: Optional[tuple]  # (constraint, pair index) failing at hi
    steps: int
    resolved: bool  # False: MAX_STEPS ran out before a failure or the cap


def first_failure(margin: Callable[[float], tuple[float, Optional[tuple]]], lipschitz: float, cap: float,
                  tol_m: float = TOL_M, max_steps: int = MAX_STEPS) -> Bracket:
    """The first ``x`` in ``[0, cap]`` where ``margin(x) < 0``, for a margin that moves
    by at most ``lipschitz`` per unit of ``x`` (see the module docstring).

    Parameters
    ----------
    margin : x -> (metres, what fails or None)
    lipschitz : metres per unit of x (> 0)
    cap : the search ends here (inclusive)
    tol_m : metres, the resolution of the margin near a limit

    Returns
    -------
    Bracket
    """
    x = 0.0
    m, why = margin(x)
    if m < 0.0:
        return Bracket(0.0, 0.0, why, 1, True)
    floor = tol_m / lipschitz
    steps = 1
    while x < cap:
        if steps >= max_steps:
            return Bracket(x, math.nan, None, steps, False)
        nxt = min(cap, x + max(m / lipschitz, floor))
        m_next, why = margin(nxt)
        steps += 1
        if m_next < 0.0:
            lo, hi = x, nxt
            while hi - lo > floor:  # only after a rounding-level miss on a certified step
                mid = 0.5 * (lo + hi)
                m_mid, w = margin(mid)
                steps += 1
                if m_mid < 0.0:
                    hi, why = mid, w
                else:
                    lo = mid
            return Bracket(lo, hi, why, steps, True)
        x, m = nxt, m_next
    return Bracket(cap, math.inf, None, steps, True)


def _margin_fn(sub: Mission, p: int, make: Callable[[float], tuple[np.ndarray, np.ndarray]]):
    """x -> (smallest margin of vehicle p's pairs, what fails) for one perturbation."""

    def margin(x: float):
        factor, delay = make(x)
        out = simulate(sub, factor[None, :], delay[None, :])
        if not out.flyable[0]:
            return -math.inf, ("unflyable", -1)
        col = np.where(np.isnan(out.collision[0]), np.inf, out.collision[0])
        link = np.where(np.isnan(out.link[0]), np.inf, out.link[0])
        kc, kl = int(np.argmin(col)) if col.size else -1, int(np.argmin(link)) if link.size else -1
        mc = col[kc] if col.size else math.inf
        ml = link[kl] if link.size else math.inf
        if mc <= ml:
            return float(mc), ("collision", kc)
        return float(ml), ("communication", kl)

    return margin


def tolerances_of(m: Mission, tol_m: float = TOL_M) -> list[dict]:
    """Exact per-vehicle tolerances (module docstring): one dict per vehicle.

    Keys: ``id``; ``delay_s`` (the largest delay absorbed, ``None``: any), ``delay_s_bracket``;
    ``speed_error_plus`` and ``speed_error_minus`` (relative, e.g. 0.05 = 5 % faster,
    -0.04 = 4 % slower; ``None``: beyond the searched factor), their brackets; what fails
    first (``limited_by``); ``holds_as_planned`` (its constraints hold at no error).
    """
    out = []
    for p in range(m.n):
        pairs = m.pairs_of(p)
        sub = m.restricted(pairs)
        ones, zeros = np.ones(m.n), np.zeros(m.n)

        def delayed(x, p=p):
            d = zeros.copy()
            d[p] = x
            return ones, d

        def scaled(u, p=p, sign=1.0):
            f = ones.copy()
            f[p] = math.exp(sign * u)
            return f, zeros

        entry = {"id": m.ids[p]}
        static = bool(m.fence_ok[p] and m.turning_ok[p])
        entry["holds_as_planned"] = static and _margin_fn(sub, p, delayed)(0.0)[0] >= 0.0
        if m.length[p] <= 0.0 or not len(pairs):  # never moves, or no pair limit: timing cannot matter
            searches = {"delay": None, "plus": None, "minus": None}
        else:
            u_cap = math.log(SPEED_FACTOR_CAP)
            searches = {
                "delay": first_failure(_margin_fn(sub, p, delayed), m.speed[p], m.length[p] / m.speed[p], tol_m),
                "plus": first_failure(_margin_fn(sub, p, scaled), m.length[p], u_cap, tol_m),
                "minus": first_failure(_margin_fn(sub, p, lambda u, p=p: scaled(u, p, -1.0)), m.length[p], u_cap,
                                       tol_m),
            }
        if not static:  # its path fails whatever the timing
            why = "geofence" if not m.fence_ok[p] else "turning"
            entry.update(delay_s=0.0, delay_s_bracket=[0.0, 0.0], speed_error_plus=0.0, speed_error_minus=0.0,
                         speed_error_plus_bracket=[0.0, 0.0], speed_error_minus_bracket=[0.0, 0.0],
                         limited_by={"delay": why, "speed_plus": why, "speed_minus": why})
            out.append(entry)
            continue
        b = searches["delay"]
        entry["delay_s"], entry["delay_s_bracket"] = _value(b, lambda x: x, unlimited=True)
        entry["speed_error_plus"], entry["speed_error_plus_bracket"] = _value(
            searches["plus"], lambda u: math.expm1(u))
        entry["speed_error_minus"], entry["speed_error_minus_bracket"] = _value(
            searches["minus"], lambda u: math.expm1(-u))
        entry["limited_by"] = {key: _reason(m, pairs, searches[name])
                               for key, name in (("delay", "delay"), ("speed_plus", "plus"), ("speed_minus", "minus"))}
        entry["search_steps"] = {k: (v.steps if v else 0) for k, v in searches.items()}
        unresolved = [k for k, v in searches.items() if v is not None and not v.resolved]
        if unresolved:
            entry["unresolved"] = unresolved  # certified only up to the lower end
        out.append(entry)
    return out


def _value(b: Optional[Bracket], to_value, unlimited: bool = False):
    """(value, [lo, hi]) of a search; None for "no failure" (beyond the cap or any)."""
    if b is None or math.isinf(b.hi):
        return None, [float(to_value(b.lo)) if b else None, None]
    lo = float(to_value(b.lo))
    return lo, [lo, float(to_value(b.hi)) if b.resolved else None]


def _reason(m: Mission, pairs: np.ndarray, b: Optional[Bracket]) -> Optional[str]:
    if b is None or b.limited_by is None:
        return None
    kind, k = b.limited_by
    if kind == "unflyable":
        return "unflyable leg"
    q = pairs[k]
    return f"{kind} {m.ids[m.pair_i[q]]}-{m.ids[m.pair_j[q]]}"


def tolerances(plan, scenario=None, constraint_mode: str | None = None) -> list[dict]:
    """Exact per-vehicle delay and speed-error tolerances of a plan (see
    :func:`tolerances_of`); ``scenario`` None is the plan's own."""
    return tolerances_of(mission(plan, scenario, constraint_mode))


# -- the whole analysis -------------------------------------------------------------


@dataclass
class RobustnessResult:
    """What :func:`robustness` found.

    Attributes
    ----------
    summary : dict, JSON-ready: what ``robustness.json`` holds
    rollouts : dict of per-rollout columns (see :meth:`to_frame`)
    """

    summary: dict
    rollouts: dict

    @property
    def probability(self) -> float:
        """Probability that every constraint holds."""
        return self.summary["probability"]["all"]

    @property
    def tolerances(self) -> list[dict]:
        return self.summary["tolerances"]["vehicles"]

    def to_frame(self):
        """The rollouts as a pandas DataFrame, one row per rollout."""
        import pandas as pd

        return pd.DataFrame(self.rollouts)

    def to_dict(self) -> dict:
        return self.summary

    def write(self, folder: str | Path) -> list[Path]:
        """Write ``robustness.json``, ``rollouts.parquet`` and ``robustness.png`` to
        ``folder`` (made if missing), each atomically."""
        import json

        from .files import atomic_path, write_text_atomic
        from .validation import json_ready

        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        written = []
        with atomic_path(folder / "rollouts.parquet") as tmp:
            self.to_frame().to_parquet(tmp, engine="pyarrow", index=False)
        written.append(folder / "rollouts.parquet")
        with atomic_path(folder / "robustness.png") as tmp:
            figure(self).savefig(tmp, dpi=110, format="png")
        written.append(folder / "robustness.png")
        text = json.dumps(json_ready(self.summary), indent=1, allow_nan=False) + "\n"
        written.append(write_text_atomic(folder / "robustness.json", text))
        return written


OUTPUT_FILES = ("robustness.json", "rollouts.parquet", "robustness.png")


def robustness(plan, scenario=None, *, rollouts: int = 1000, speed_sd: float = 0.03, delay_max: float = 10.0,
               current=None, wind=None, seed: int = 1, scheduler: str | None = None,
               local_workers: int | None = None, client=None, in_process: bool = False,
               chunk_size: int = CHUNK_SIZE, progress: Callable[[int, int], None] | None = None) -> RobustnessResult:
    """Monte-Carlo rollouts of a plan under execution errors, and exact tolerances.

    Parameters
    ----------
    plan : plan file, dict or :class:`~swarmplan.plan.Plan`
    scenario : scenario (file, dict, Scenario) or None for the plan's own
    rollouts : number of rollouts (>= 1)
    speed_sd : standard deviation of each vehicle's relative speed error
    delay_max : s, departure delays are uniform in ``[0, delay_max]``
    current, wind : ``"SPEED,DIRECTION"``, a pair or a :class:`Flow` (see
        :data:`FLOW_CONVENTION`); None: none
    seed : the samples depend on it alone (not on workers or chunk scheduling)
    scheduler, local_workers : where the chunks run (:func:`swarmplan.cluster.connect`)
    client : a ``distributed.Client`` to use instead (not closed here)
    in_process : run the chunks here, one after another (no Dask; same results)
    chunk_size : rollouts per task
    progress : called with (rollouts done, rollouts) after each chunk

    Returns
    -------
    RobustnessResult
    """
    errors = ErrorModel(speed_sd=speed_sd, delay_max_s=delay_max, current=parse_flow(current, "--current"),
                        wind=parse_flow(wind, "--wind"))
    if isinstance(rollouts, bool) or not isinstance(rollouts, (int, np.integer)) or rollouts < 1:
        raise ScenarioError(f"--rollouts: must be a whole number >= 1, got {rollouts!r}")
    if isinstance(chunk_size, bool) or not isinstance(chunk_size, (int, np.integer)) or chunk_size < 1:
        raise ScenarioError(f"chunk_size: must be a whole number >= 1, got {chunk_size!r}")
    m = mission(plan, scenario)
    t0 = time.perf_counter()
    tol = tolerances_of(m)  # also compiles the timed kernel here, before any worker needs it
    tol_wall = time.perf_counter() - t0
    sizes = [min(chunk_size, rollouts - k) for k in range(0, rollouts, chunk_size)]
    seeds = np.random.SeedSequence(seed).spawn(len(sizes))
    if in_process:
        chunks, wall, where = *_run_here(m, errors, seeds, sizes, progress), "in-process"
    elif client is not None:
        chunks, wall, where = *_run_on(client, m, errors, seeds, sizes, progress), _describe(client)
    else:
        from .cluster import connect

        with connect(scheduler, local_workers) as c:
            chunks, wall, where = *_run_on(c, m, errors, seeds, sizes, progress), _describe(c)
    return _summarise(m, errors, chunks, tol, dict(seed=seed, rollouts=rollouts, chunk_size=chunk_size,
                                                   chunks=len(sizes), wall_s=wall, tolerance_wall_s=tol_wall,
                                                   rollouts_per_s=rollouts / wall if wall > 0 else None,
                                                   ran_on=where))


def _run_here(m, errors, seeds, sizes, progress) -> tuple[list[dict], float]:
    """The chunks here, in order; and their wall time, s."""
    t0 = time.perf_counter()
    chunks, done = [], 0
    for s, size in zip(seeds, sizes):
        chunks.append(run_chunk(m, errors, s, size))
        done += size
        if progress:
            progress(done, sum(sizes))
    return chunks, time.perf_counter() - t0


def _run_on(client, m, errors, seeds, sizes, progress) -> tuple[list[dict], float]:
    """The chunks as Dask tasks (results in chunk order, whichever worker ran them);
    and their wall time from the mission's scatter to the last result, s."""
    from distributed import as_completed

    t0 = time.perf_counter()
    shared = client.scatter(m, broadcast=True, hash=False)
    futures = [client.submit(run_chunk, shared, errors, s, size, pure=False) for s, size in zip(seeds, sizes)]
    index = {f.key: k for k, f in enumerate(futures)}
    chunks: list = [None] * len(futures)
    done = 0
    try:
        for fut in as_completed(futures):
            k = index[fut.key]
            chunks[k] = fut.result()
            done += sizes[k]
            if progress:
                progress(done, sum(sizes))
    finally:
        client.cancel(futures + [shared])
    return chunks, time.perf_counter() - t0


def _describe(client) -> str:
    try:
        workers = client.scheduler_info().get("workers", {})
        return f"dask: {len(workers)} workers at {client.scheduler.address}"
    except Exception:  # the description is informative only
        return "dask"


def _quantiles(values: np.ndarray) -> dict | None:
    v = values[~np.isnan(values)]
    if not v.size:
        return None
    return {f"q{round(q * 100):02d}": float(np.quantile(v, q)) for q in QUANTILES} | {"mean": float(v.mean())}


def _summarise(m: Mission, errors: ErrorModel, chunks: list[dict], tol: list[dict], run: dict) -> RobustnessResult:
    cat = {k: np.concatenate([c[k] for c in chunks]) for k in (
        "speed_error", "delay_s", "holds", "flyable", "unflyable_vehicle", "collision_ok", "link_ok",
        "worst_collision_margin_m", "worst_collision_pair", "worst_link_margin_m", "worst_link_pair",
        "fails_alone", "involved")}
    R = len(cat["holds"])
    pair_col_fail = sum(c["pair_collision_fail"] for c in chunks)
    pair_link_fail = sum(c["pair_link_fail"] for c in chunks)
    unflyable = sum(c["pair_unflyable"] for c in chunks)
    col_min = np.min([c["pair_collision_min"] for c in chunks], axis=0)
    link_min = np.min([c["pair_link_min"] for c in chunks], axis=0)
    nominal = simulate(m, np.ones((1, m.n)), np.zeros((1, m.n)))

    fence_p = float(m.fence_ok.all())
    turn_p = float(m.turning_ok.all())
    probability = {"all": float(cat["holds"].mean()), "collision": float(cat["collision_ok"].mean()),
                   "communication": float(cat["link_ok"].mean()), "geofence": fence_p, "turning": turn_p,
                   "flyable": float(cat["flyable"].mean())}
    pairs = []
    for q in range(len(m.pair_i)):
        a, b = m.ids[m.pair_i[q]], m.ids[m.pair_j[q]]
        for kind, limited, fails, worst, nom, limit in (
                ("collision", not np.isnan(m.safe[q]), pair_col_fail, col_min, nominal.collision, m.safe),
                ("communication", np.isfinite(m.reach[q]), pair_link_fail, link_min, nominal.link, m.reach)):
            if limited:
                pairs.append({"between": [a, b], "constraint": kind, "limit_m": float(limit[q]),
                              "probability": 1.0 - (int(fails[q]) + unflyable) / R,
                              "nominal_margin_m": float(nom[0, q]), "worst_margin_m": float(worst[q])})
    pairs.sort(key=lambda e: (e["probability"], e["worst_margin_m"]))
    failed = ~cat["holds"]
    vehicles = []
    for p in range(m.n):
        vehicles.append({"id": m.ids[p], "domain_kind": "surface" if m.surface[p] else "air",
                         "failure_rate_alone": float(cat["fails_alone"][:, p].mean()),
                         "involvement": float(cat["involved"][failed, p].mean()) if failed.any() else 0.0})
    order = sorted(range(m.n), key=lambda p: (-vehicles[p]["failure_rate_alone"], -vehicles[p]["involvement"]))
    for rank, p in enumerate(order, 1):
        vehicles[p]["rank"] = rank
    reasons = {}
    for v in cat["unflyable_vehicle"][cat["unflyable_vehicle"] >= 0]:
        reasons[m.ids[v]] = reasons.get(m.ids[v], 0) + 1
    summary = {
        "scenario": m.scenario,
        "model": errors.to_dict() | {"rollouts": R, "seed": run["seed"], "chunk_size": run["chunk_size"]},
        "check": {"time_check": "continuous", "constraint_mode": m.constraint_mode,
                  "timing_independent": ["geofence", "turning"],
                  "note": "geo-fence and turning depend on the paths only, which execution errors do not change"},
        "probability": probability,
        "worst_margin_m": {"collision": _quantiles(cat["worst_collision_margin_m"]),
                           "communication": _quantiles(cat["worst_link_margin_m"])},
        "pairs": pairs,
        "vehicles": sorted(vehicles, key=lambda v: v["rank"]),
        "ranking": "failure_rate_alone: share of rollouts failing a constraint of the vehicle when only it is "
                   "perturbed (its speed error, delay and the flow on it); ties by involvement",
        "unflyable": {"rollouts": int(unflyable), "first_vehicle": reasons,
                      "reason": "cross-flow >= the vehicle's speed, or no headway against the flow, on some leg"},
        "tolerances": {"vehicles": tol, "method": (
            "exact continuous check; first failure found by Lipschitz-certified stepping (sphere tracing): "
            f"bracket [lo, hi] with the check holding at lo and failing at hi, hi - lo <= {TOL_M:g} m / L "
            "(L: the vehicle's speed for delays, its path length per unit log speed factor); each vehicle alone, "
            f"no flow; speed factors searched in [1/{SPEED_FACTOR_CAP:g}, {SPEED_FACTOR_CAP:g}]; delay_s null: "
            "any delay is absorbed"), "tol_m": TOL_M},
        "run": run,
    }
    rollouts = {"rollout": np.arange(R), "chunk": np.concatenate([np.full(len(c["holds"]), k)
                                                                   for k, c in enumerate(chunks)]),
                "holds": cat["holds"], "flyable": cat["flyable"], "collision_ok": cat["collision_ok"],
                "link_ok": cat["link_ok"], "worst_collision_margin_m": cat["worst_collision_margin_m"],
                "worst_collision_pair": _pair_names(m, cat["worst_collision_pair"]),
                "worst_link_margin_m": cat["worst_link_margin_m"],
                "worst_link_pair": _pair_names(m, cat["worst_link_pair"]),
                "unflyable_vehicle": [m.ids[v] if v >= 0 else None for v in cat["unflyable_vehicle"]]}
    for p, vid in enumerate(m.ids):
        rollouts[f"speed_error:{vid}"] = cat["speed_error"][:, p]
        rollouts[f"delay_s:{vid}"] = cat["delay_s"][:, p]
        rollouts[f"fails_alone:{vid}"] = cat["fails_alone"][:, p]
    return RobustnessResult(summary, rollouts)


def _pair_names(m: Mission, k: np.ndarray) -> list:
    return [f"{m.ids[m.pair_i[q]]}-{m.ids[m.pair_j[q]]}" if q >= 0 else None for q in k]


# -- the figure ---------------------------------------------------------------------


def figure(result: RobustnessResult):
    """Worst-margin histograms (collision, link), failure rate per vehicle alone, exact
    tolerances (delay bars on a log scale, speed errors as text)."""
    from matplotlib.figure import Figure

    s = result.summary
    frame = result.rollouts
    fig = Figure(figsize=(12, 8))
    # fixed spacing: a layout engine costs seconds per figure here
    axes = fig.subplots(2, 2, gridspec_kw=dict(left=0.06, right=0.98, bottom=0.07, top=0.86, hspace=0.42,
                                               wspace=0.18))
    model = s["model"]
    fig.suptitle(f"{model['rollouts']} rollouts: P(all constraints hold) = {s['probability']['all']:.3f}\n"
                 f"speed error sd {model['speed_sd']:g}, delay U(0, {model['delay_max_s']:g}) s, current "
                 f"{model['current']['speed_mps']:g} m/s toward {model['current']['toward_deg']:g} deg, wind "
                 f"{model['wind']['speed_mps']:g} m/s toward {model['wind']['toward_deg']:g} deg", fontsize=10)
    for ax, key, title, colour in (
            (axes[0, 0], "worst_collision_margin_m", "collision: closest approach - separation needed", "tab:blue"),
            (axes[0, 1], "worst_link_margin_m", "link: range - largest distance", "tab:orange")):
        v = np.asarray(frame[key], dtype=float)
        v = v[np.isfinite(v)]
        if v.size:
            ax.hist(v, bins=50, color=colour, gid=f"hist:{key}")
            ax.axvline(0.0, color="red", lw=1.2, label="limit (< 0 fails)")
            ax.legend(fontsize=8)
            share = float((v < 0).mean())
            ax.set_title(f"Worst {title}\nper rollout: fails in {100 * share:.1f} %", fontsize=10)
        else:
            ax.set_title(f"Worst {title}: no such limit", fontsize=10)
        ax.set_xlabel("metres")
        ax.set_ylabel("rollouts")

    vehicles = s["vehicles"]
    ids = [v["id"] for v in vehicles]
    ax = axes[1, 0]
    ax.barh(ids[::-1], [v["failure_rate_alone"] for v in vehicles][::-1], color="tab:red", gid="alone")
    ax.set_xlim(0, 1)
    ax.set_xlabel("failure rate with only this vehicle perturbed")
    ax.set_title("Vehicles whose errors matter most", fontsize=10)

    ax = axes[1, 1]
    tol = {t["id"]: t for t in s["tolerances"]["vehicles"]}
    values = [tol[i]["delay_s"] for i in ids]
    finite = [v for v in values if v is not None and v > 0]
    low = min(finite + [1.0]) / 3.0
    top = max(finite + [1.0]) * 3.0
    widths = [top if v is None else max(v, low) for v in values]
    bars = ax.barh(ids[::-1], widths[::-1], color="tab:green", gid="delay_tolerance")
    for bar, i in zip(bars, ids[::-1]):
        t = tol[i]
        text = (" any delay" if t["delay_s"] is None else f" {t['delay_s']:.3g} s") + (
            f";  speed {_pct(t['speed_error_plus'], True)} / {_pct(t['speed_error_minus'], False)}")
        ax.text(bar.get_width(), bar.get_y() + bar.get_height() / 2, text, va="center", fontsize=8)
    ax.set_xscale("log")
    ax.set_xlim(low, top * 1e3)
    ax.set_xlabel("largest departure delay absorbed alone (s, log scale)")
    ax.set_title("Exact tolerances, each vehicle alone (delay; speed faster / slower)", fontsize=10)
    return fig


def _pct(value: float | None, faster: bool) -> str:
    """A relative speed tolerance as text; None: beyond the searched factor."""
    if value is None:
        return f">+{100 * (SPEED_FACTOR_CAP - 1):g}%" if faster else f"<{100 * (1 / SPEED_FACTOR_CAP - 1):g}%"
    return f"{100 * value:+.3g}%"


make_callable(__name__, "swarmplan.robustness:robustness")  # swarmplan.robustness(...) runs it
