"""Exact tolerances: the largest delay and speed errors each vehicle absorbs alone.

For each vehicle alone (the others as planned, in the plan's own flow): the largest
departure delay and the largest speed errors, faster and slower, under which every
constraint it takes part in still holds.  In a flow only the delay is searched (a delay
shifts the vehicle's planned passing times, at most at its fastest ground speed); how a
speed error moves a vehicle through a current or wind has no bound the search could
step by, so its speed tolerances are not given (``speed_searched`` False).  The margin ``m(x)`` (smallest margin of its pairs) is not monotone in
the delay or speed, so bisection alone could miss an earlier failure.  It is Lipschitz:
delaying the vehicle by ``dx`` moves it by at most ``v dx`` at every moment, and scaling
its speed by ``exp(du)`` by at most ``length * du``, so no margin moves faster than
that.  The search steps from 0 by ``m(x) / L`` (sphere tracing): every step is
certified to hold throughout.  Within :data:`TOL_M` of a limit it steps by ``TOL_M / L``
instead, and at the first step where the exact check fails it stops: the tolerance lies
in ``[lo, hi]`` with ``hi - lo <= TOL_M / L``, the check holds exactly at ``lo`` and fails
exactly at ``hi``, and no margin on ``[0, lo]`` is below ``-TOL_M / 2``.  A delay that
starts the vehicle once everybody else has arrived (its travel time when all arrive
together; with an arrival window, up to the longest other hold more, :func:`delay_cap`)
changes nothing any more: a vehicle that holds up to there absorbs any delay.  Speed
errors are searched for speed factors in ``[1 / SPEED_FACTOR_CAP, SPEED_FACTOR_CAP]``.
"""

from __future__ import annotations

import math
from typing import Callable, NamedTuple, Optional

import numpy as np

from ..constraints import hold_ramps
from .rollouts import Mission, as_planned, mission, passing_each

#: Metres: the tolerance searches resolve each margin to this (see the module docstring).
TOL_M = 1e-5
#: Speed factors searched for the speed-error tolerances: ``[1/cap, cap]``.
SPEED_FACTOR_CAP = 10.0
#: Margin evaluations one tolerance search may spend before it reports what it certified.
MAX_STEPS = 50_000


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
    """x -> (smallest margin of vehicle p's pairs, what fails) for one perturbation of p
    (the others as planned)."""
    flow = np.zeros((sub.n, 2)) if sub.flow is None else sub.flow

    def margin(x: float):
        factor, delay = make(x)
        times, ok, ramps = passing_each(sub, factor[None, :], flow)
        out = as_planned(sub, p, times, delay[p:p + 1], ok[:, p], ramps)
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


def delay_cap(m: Mission, p: int) -> float:
    """Seconds: a delay of vehicle ``p`` from which on it starts after every other vehicle
    has arrived (as planned: their own passing times, in the plan's flow and dynamics),
    and never less than its travel time.  Any larger delay moves ``p`` against vehicles
    that all wait at their finishes, so it meets them as at this one.  When everybody
    arrives together that is ``p``'s travel time; with holds another vehicle may still be
    under way up to the longest hold after ``p`` would have arrived."""
    travel = m.planned_times[m.off[1:] - 1]
    others = np.delete(m.departure + travel, p)
    last = float(others.max()) if len(others) else -math.inf
    return max(float(travel[p]), last - float(m.departure[p]))


def _fastest(m: Mission, p: int) -> float:
    """m/s: vehicle ``p``'s fastest ground speed as planned (over its pieces), as it is
    flown: on the check's time coordinate, whose ramps from rest and to a stop are quicker
    pieces than the true ones (:func:`~swarmplan.robustness.rollouts.timed`)."""
    own = slice(int(m.off[p]), int(m.off[p + 1]))
    times = m.planned_times
    if m.ramps is not None:
        times = hold_ramps(times[None, :], m.off, m.ramps[0][None, :], m.ramps[1][None, :])[0]
    took, length = np.diff(times[own]), np.diff(m.cum[own])
    moving = (length > 0.0) & (took > 0.0)
    return float((length[moving] / took[moving]).max(initial=m.speed[p]))


def _flows_on(m: Mission, p: int) -> tuple[bool, bool]:
    """(a current or wind acts on vehicle ``p``, it is a gridded one)."""
    gridded = bool(m.tables.field_of[p] >= 0)
    return gridded or bool(m.flow is not None and np.any(m.flow[p] != 0.0)), gridded


def tolerances_of(m: Mission, tol_m: float = TOL_M) -> list[dict]:
    """Exact per-vehicle tolerances (module docstring): one dict per vehicle.

    Keys: ``id``; ``delay_s`` (the largest delay absorbed, ``None``: any), ``delay_s_bracket``;
    ``speed_error_plus`` and ``speed_error_minus`` (relative, e.g. 0.05 = 5 % faster,
    -0.04 = 4 % slower; ``None``: beyond the searched factor), their brackets; what fails
    first (``limited_by``); ``holds_as_planned`` (its constraints hold at no error);
    ``speed_searched`` False for a vehicle in a current or wind or timed by its dynamics
    (no speed tolerances),
    ``searched`` False in a gridded one (nothing certified).
    """
    out = []
    for p in range(m.n):
        pairs = m.pairs_of(p)
        sub = m.restricted(pairs)
        ones, zeros = np.ones(m.n), np.zeros(m.n)
        flowing, gridded = _flows_on(m, p)
        # A speed error through a flow, or under the vehicle's dynamics (its ramps change
        # with its speed, and stop fitting a short leg at once), has no bound to step by.
        unstepped = flowing or bool(m.tables.dyn[p].any())

        def delayed(x, p=p):
            d = zeros.copy()
            d[p] = x
            return ones, d

        def scaled(u, p=p, sign=1.0):
            f = ones.copy()
            f[p] = math.exp(sign * u)
            return f, zeros

        entry = {"id": m.ids[p]}
        # as the check: a vehicle that cannot hold station in the plan's flow fails its turning
        static = bool(m.fence_ok[p] and m.turning_ok[p] and (m.station_ok is None or m.station_ok[p]))
        if not static:  # its path fails whatever the timing
            why = "geofence" if not m.fence_ok[p] else "turning"
            entry.update(holds_as_planned=False, delay_s=0.0, delay_s_bracket=[0.0, 0.0], speed_error_plus=0.0,
                         speed_error_minus=0.0, speed_error_plus_bracket=[0.0, 0.0],
                         speed_error_minus_bracket=[0.0, 0.0],
                         limited_by={"delay": why, "speed_plus": why, "speed_minus": why})
            out.append(entry)
            continue
        if gridded:
            # A gridded flow may change in time: a later departure meets another flow, so a
            # delay is no shift of the planned passing times and nothing here is certified.
            entry.update(searched=False, speed_searched=False, holds_as_planned=None, delay_s=None,
                         delay_s_bracket=[None, None], speed_error_plus=None, speed_error_plus_bracket=[None, None],
                         speed_error_minus=None, speed_error_minus_bracket=[None, None],
                         limited_by={"delay": None, "speed_plus": None, "speed_minus": None})
            out.append(entry)
            continue
        entry["holds_as_planned"] = _margin_fn(sub, p, delayed)(0.0)[0] >= 0.0
        if m.length[p] <= 0.0 or not len(pairs):  # never moves, or no pair limit: timing cannot matter
            searches = {"delay": None, "plus": None, "minus": None}
        else:
            u_cap = math.log(SPEED_FACTOR_CAP)
            searches = {"delay": first_failure(_margin_fn(sub, p, delayed), _fastest(m, p), delay_cap(m, p), tol_m)}
            if unstepped:
                searches.update(plus=None, minus=None)
            else:
                searches.update(plus=first_failure(_margin_fn(sub, p, scaled), m.length[p], u_cap, tol_m),
                                minus=first_failure(_margin_fn(sub, p, lambda u, p=p: scaled(u, p, -1.0)),
                                                    m.length[p], u_cap, tol_m))
        if unstepped:
            entry["speed_searched"] = False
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
    :func:`tolerances_of`) in a scenario it fits, as ``swarmplan check`` takes one;
    ``scenario`` None is the plan's own."""
    return tolerances_of(mission(plan, scenario, constraint_mode, own=False))
