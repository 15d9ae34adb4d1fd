"""Altitude layers: which layer each aircraft flies at.

A domain with ``altitude_layers_m`` lets its aircraft fly at any of those altitudes,
one each for the whole mission; two aircraft of the domain at least its
``vertical_separation_m`` apart vertically never conflict, and links count 3-D distance
(:class:`swarmplan.limits.PairLimits` turns both into horizontal limits, so the kernels,
the search and the decomposition are unchanged).  :func:`assign_layers` chooses the
layers before the search, once, deterministically:

- the **conflict graph**: an edge between two aircraft of one layered domain whose
  straight routes pass within twice their separation (weight 1), and more (weight 3)
  when, flown as scheduled (eq. 14) with the envelope's timing spread, they also come
  that close in time;
- **links shorten with height**: a layer is refused (when any other is left) if it puts
  a linked pair beyond its range at the start or finish (no route could fix that), and
  costs where it leaves the straight routes' largest distance out of range; near layers
  are preferred for pairs close to their range;
- greedy colouring, most-conflicted aircraft first (fixed layers are given), each taking
  the layer of least cost (conflicts with vertically close neighbours, then links, then
  the least used layer), followed by a few passes in which every free aircraft moves to
  its best layer given all the others.

Why this one: on 10 random layouts of 24 aircraft crossing an 8 km square on 3 layers
30 m apart, the straight routes kept 180 conflicting pairs in one layer, 53 with the
layers dealt round-robin, 58 at random, 31 with the graph of space alone, 13 with this
graph without the improvement passes and 9 with them (``docs/checks.md``).  The
straight routes stand for the routes: cheap, and what the search starts near.
"""

from __future__ import annotations

import numpy as np

from .geometry import point_segment_distance, segment_distance
from .scenario import Scenario

#: Improvement passes after the greedy colouring (each moves every free aircraft to its
#: best layer given the others; stops early once nothing moves).
PASSES = 4
#: Costs of a layer choice, in order of weight: a link broken at a start or finish
#: (structural), a link the straight routes break, a conflict weight unit, one more
#: aircraft already in that layer (spread ties), metres of altitude difference on a link.
_STRUCTURAL, _LINK, _CONFLICT, _LOAD, _HEIGHT = 1e6, 1e2, 1.0, 1e-3, 1e-6
#: Weight of a conflict the scheduled straight routes also meet in time (1 for space only).
_TIMED = 3.0


def assign_layers(scenario: Scenario, tolerance: tuple[float, float] = (0.0, 0.0)) -> Scenario:
    """The scenario with every aircraft of a layered domain at a layer.

    Parameters
    ----------
    scenario : Scenario
    tolerance : (delay_s, speed_pct), the execution envelope: how far timings may spread,
        which widens the conflicts counted as meeting in time

    Returns
    -------
    Scenario, the same object when no domain has layers or every aircraft already has its
    own ``altitude_m``; else a copy with each free aircraft's ``altitude_m`` set.
    """
    alt = scenario.altitudes()
    free = np.isnan(alt)
    if not free.any():
        return scenario
    plats = scenario.platforms
    n = len(plats)
    start = np.array([p.start for p in plats], dtype=float)
    finish = np.array([p.finish for p in plats], dtype=float)
    speed = np.array([p.speed_mps for p in plats], dtype=float)
    radius = np.array([p.safety_radius_m for p in plats], dtype=float)
    names = list(scenario.domains)
    dom = np.array([names.index(p.domain) for p in plats])
    pair_i, pair_j, _, link = scenario.pair_limits()
    # Only pairs that touch a free aircraft matter.
    touch = free[pair_i] | free[pair_j]
    pi, pj, link = pair_i[touch], pair_j[touch], link[touch]
    vsep = np.array([scenario.domains[p.domain].vertical_separation_m or np.inf for p in plats])

    conflict = np.zeros(len(pi))
    same = (dom[pi] == dom[pj]) & np.isfinite(vsep[pi])
    if same.any():
        a, b = pi[same], pj[same]
        reach = 2.0 * (radius[a] + radius[b])
        apart = segment_distance(start[a], finish[a], start[b], finish[b])
        travel = np.hypot(*(finish - start).T) / speed
        t_end = float(travel.max())
        delay, pct = tolerance
        spread = (delay + pct / 100.0 * t_end) * np.maximum(speed[a], speed[b])
        timed = _closest_scheduled(start, finish, travel, t_end, a, b)
        conflict[same] = np.where(apart < reach, 1.0, 0.0) + np.where(timed < reach + spread, _TIMED - 1.0, 0.0)
    linked = np.isfinite(link)
    ends = np.maximum(np.hypot(*(start[pi] - start[pj]).T), np.hypot(*(finish[pi] - finish[pj]).T))
    straight = np.full(len(pi), np.inf)
    straight[linked] = _farthest_scheduled(start, finish, speed, pi[linked], pj[linked])
    with np.errstate(invalid="ignore"):  # dz allowed: sqrt(r^2 - d^2), -1 where even dz = 0 fails
        dz_end = np.where(linked & (ends <= link), np.sqrt(np.maximum(0.0, link**2 - ends**2)), -1.0)
        dz_route = np.where(linked & (straight <= link), np.sqrt(np.maximum(0.0, link**2 - straight**2)), -1.0)
    keep = (conflict > 0) | linked
    pi, pj, conflict, link = pi[keep], pj[keep], conflict[keep], link[keep]
    dz_end, dz_route, linked = dz_end[keep], dz_route[keep], linked[keep]

    # Per platform: its pairs (index into the kept pairs) and the other platform.
    edges = [[] for _ in range(n)]
    for q, (i, j) in enumerate(zip(pi.tolist(), pj.tolist())):
        edges[i].append(q)
        edges[j].append(q)
    edges = [np.array(e, dtype=np.int64) for e in edges]
    layers = {k: np.array(sorted(scenario.domains[p.domain].altitude_layers_m), dtype=float)
              for k, p in enumerate(plats) if free[k]}
    load = {d: {} for d in range(len(names))}
    for k in np.flatnonzero(~np.isnan(alt)):
        load[dom[k]][alt[k]] = load[dom[k]].get(alt[k], 0) + 1

    def cost(k: int) -> np.ndarray:
        """(L,) cost of each layer for aircraft ``k``, given the others' altitudes."""
        h = layers[k]
        e = edges[k]
        other = np.where(pi[e] == k, pj[e], pi[e])
        known = ~np.isnan(alt[other])
        e, other = e[known], other[known]
        dz = np.abs(h[:, None] - alt[other][None, :])  # (L, E)
        close = dz < vsep[k]
        c = _CONFLICT * (close * conflict[e]).sum(axis=1)
        lk = linked[e]
        c = c + _STRUCTURAL * ((dz > dz_end[e]) & lk).sum(axis=1)
        c = c + _LINK * ((dz > dz_route[e]) & lk).sum(axis=1)
        c = c + _HEIGHT * (dz * lk).sum(axis=1)
        return c + _LOAD * np.array([load[dom[k]].get(v, 0) for v in h])

    degree = np.array([conflict[e].sum() + linked[e].sum() * 1e-3 for e in edges])
    order = sorted(np.flatnonzero(free).tolist(), key=lambda k: (-degree[k], k))
    for k in order:  # greedy colouring
        alt[k] = layers[k][int(np.argmin(cost(k)))]
        load[dom[k]][alt[k]] = load[dom[k]].get(alt[k], 0) + 1
    for _ in range(PASSES):  # each free aircraft to its best layer given all the others
        moved = False
        for k in order:
            load[dom[k]][alt[k]] -= 1
            best = layers[k][int(np.argmin(cost(k)))]
            moved |= best != alt[k]
            alt[k] = best
            load[dom[k]][alt[k]] = load[dom[k]].get(alt[k], 0) + 1
        if not moved:
            break
    return scenario.with_altitudes([float(alt[k]) if free[k] else None for k in range(n)])


def _positions(start, finish, travel, t_end, k, t) -> np.ndarray:
    """(m, 2) where platforms ``k`` (m,) are at times ``t`` (m,), flying straight and
    arriving together at ``t_end`` (eq. 14)."""
    depart = t_end - travel[k]
    with np.errstate(invalid="ignore", divide="ignore"):
        share = np.where(travel[k] > 0, np.clip((t - depart) / travel[k], 0.0, 1.0), 1.0)
    return start[k] + share[:, None] * (finish[k] - start[k])


def _closest_scheduled(start, finish, travel, t_end, a, b) -> np.ndarray:
    """(m,) closest approach of pairs ``a``, ``b`` flying their straight routes as
    scheduled: between the departures and the common arrival both move linearly, so the
    relative position is piecewise linear with breaks at the two departures."""
    da, db = t_end - travel[a], t_end - travel[b]
    times = [np.zeros(len(a)), np.minimum(da, db), np.maximum(da, db), np.full(len(a), t_end)]
    rel = [_positions(start, finish, travel, t_end, a, t) - _positions(start, finish, travel, t_end, b, t)
           for t in times]
    zero = np.zeros_like(rel[0])
    return np.minimum.reduce([point_segment_distance(zero, rel[m], rel[m + 1]) for m in range(3)])


def _farthest_scheduled(start, finish, speed, a, b) -> np.ndarray:
    """(m,) largest distance of pairs ``a``, ``b`` on their straight routes as scheduled
    (a convex function of time on each linear piece: its largest value is at a break)."""
    travel = np.hypot(*(finish - start).T) / speed
    t_end = float(travel.max())
    da, db = t_end - travel[a], t_end - travel[b]
    times = [np.zeros(len(a)), da, db, np.full(len(a), t_end)]
    return np.maximum.reduce([np.hypot(*(_positions(start, finish, travel, t_end, a, t)
                                         - _positions(start, finish, travel, t_end, b, t)).T) for t in times])
