"""Altitude layers: which layer each aircraft flies at.

A domain with ``altitude_layers_m`` lets its aircraft fly at any of those altitudes,
one each for the whole mission; two aircraft of the domain at least its
``vertical_separation_m`` apart vertically never conflict, and links count 3-D distance
(:class:`swarmplan.limits.PairLimits` turns both into horizontal limits, so the kernels,
the search and the decomposition are unchanged).  :func:`assign_layers` chooses the
layers before the search, once, deterministically:

- the expected **routes**: the shortest fence-respecting paths the search starts from
  (the planner's), or straight lines;
- the **conflict graph**: an edge between two aircraft of one layered domain whose
  routes pass within twice their separation (weight 1), and more (weight 3) when,
  flown as scheduled (eq. 14) with the envelope's timing spread, they also come that
  close in time;
- **links shorten with height**: a layer is refused (when any other is left) if it puts
  a linked pair beyond its range at the start or finish (no route could fix that), and
  costs where it leaves the routes' largest distance out of range; near layers are
  preferred for pairs close to their range;
- greedy colouring, most-conflicted aircraft first (fixed layers are given), each taking
  the layer of least cost (conflicts with vertically close neighbours, then links, then
  the least used layer), followed by a few passes in which every free aircraft moves to
  its best layer given all the others.

Why this one: on 10 random layouts of 24 aircraft crossing an 8 km square on 3 layers
30 m apart, the straight routes kept 180 conflicting pairs in one layer, 53 with the
layers dealt round-robin, 58 at random, 31 with the graph of space alone, 13 with this
graph without the improvement passes and 9 with them; around a no-fly circle, the
search's starting routes kept 36 conflicting pairs with layers chosen for the straight
lines and 15 with layers chosen for those routes (``docs/checks.md``).
"""

from __future__ import annotations

import numpy as np

from .geometry import point_segment_distance, segment_distance
from .scenario import Scenario

#: Improvement passes after the greedy colouring (each moves every free aircraft to its
#: best layer given the others; stops early once nothing moves).
PASSES = 4
#: Costs of a layer choice, in order of weight: a link broken at a start or finish
#: (structural), a link the expected routes break, a conflict weight unit, one more
#: aircraft already in that layer (spread ties), metres of altitude difference on a link.
_STRUCTURAL, _LINK, _CONFLICT, _LOAD, _HEIGHT = 1e6, 1e2, 1.0, 1e-3, 1e-6
#: Weight of a conflict the expected routes, flown as scheduled, also meet in time (1 for
#: space only).
_TIMED = 3.0


def assign_layers(scenario: Scenario, tolerance: tuple[float, float] = (0.0, 0.0),
                  routes: list[np.ndarray] | None = None) -> Scenario:
    """The scenario with every aircraft of a layered domain at a layer.

    Parameters
    ----------
    scenario : Scenario
    tolerance : (delay_s, speed_pct), the execution envelope: how far timings may spread,
        which widens the conflicts counted as meeting in time
    routes : the routes expected, one (m_i, 2) array of metres per platform, start to
        finish (the planner passes the shortest fence-respecting paths it seeds the search
        with); default the straight lines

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
    flown = _Routes([np.array([p.start, p.finish], dtype=float) for p in plats] if routes is None else routes, speed)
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
        apart = flown.apart(a, b)
        delay, pct = tolerance
        spread = (delay + pct / 100.0 * flown.t_end) * np.maximum(speed[a], speed[b])
        timed = flown.closest(a, b)
        conflict[same] = np.where(apart < reach, 1.0, 0.0) + np.where(timed < reach + spread, _TIMED - 1.0, 0.0)
    linked = np.isfinite(link)
    ends = np.maximum(np.hypot(*(start[pi] - start[pj]).T), np.hypot(*(finish[pi] - finish[pj]).T))
    straight = np.full(len(pi), np.inf)
    straight[linked] = flown.farthest(pi[linked], pj[linked])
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


#: Moments at which :class:`_Routes` compares the expected routes in time.
SAMPLES = 129
#: Values per array when comparing many pairs of routes at once.
_BLOCK = 2_000_000


class _Routes:
    """The expected routes of every platform, flown as scheduled: at its speed, departing
    so that all arrive together (eq. 14), waiting at the start before and at the finish
    after; padded to one number of points (the last repeated) so pairs vectorise."""

    def __init__(self, routes: list[np.ndarray], speed: np.ndarray):
        routes = [np.asarray(r, dtype=float).reshape(-1, 2) for r in routes]
        m = max(len(r) for r in routes)
        self.points = np.stack([np.vstack([r, np.repeat(r[-1:], m - len(r), axis=0)]) for r in routes])
        cum = [np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(r, axis=0).T))]) for r in routes]
        travel = np.array([c[-1] for c in cum]) / speed
        self.t_end = float(travel.max())
        times = np.linspace(0.0, self.t_end, SAMPLES)
        #: (n, SAMPLES, 2) metres, where each platform is at each sample time
        self.at = np.stack([np.stack([np.interp(s, c, r[:, 0]), np.interp(s, c, r[:, 1])], axis=-1)
                            for r, c, s in ((r, c, np.clip((times - (self.t_end - t)) * v, 0.0, c[-1]))
                                            for r, c, t, v in zip(routes, cum, travel, speed))])

    def _blocks(self, a: np.ndarray, width: int):
        step = max(1, _BLOCK // max(1, width))
        return [slice(k, k + step) for k in range(0, len(a), step)]

    def apart(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """(m,) least distance between the routes of pairs ``a``, ``b`` whenever flown, metres."""
        p0, p1 = self.points[:, :-1], self.points[:, 1:]
        out = np.empty(len(a))
        for q in self._blocks(a, p0.shape[1] ** 2):
            i, j = a[q], b[q]
            out[q] = segment_distance(p0[i][:, :, None], p1[i][:, :, None], p0[j][:, None, :],
                                      p1[j][:, None, :]).min(axis=(1, 2))
        return out

    def closest(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """(m,) closest approach of pairs ``a``, ``b`` as scheduled (between samples the
        relative position is taken as linear), metres."""
        out = np.empty(len(a))
        for q in self._blocks(a, SAMPLES):
            rel = self.at[a[q]] - self.at[b[q]]
            out[q] = point_segment_distance(np.zeros(2), rel[:, :-1], rel[:, 1:]).min(axis=1)
        return out

    def farthest(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """(m,) largest distance of pairs ``a``, ``b`` as scheduled, at the samples, metres."""
        out = np.empty(len(a))
        for q in self._blocks(a, SAMPLES):
            out[q] = np.hypot(*np.moveaxis(self.at[a[q]] - self.at[b[q]], -1, 0)).max(axis=1)
        return out
