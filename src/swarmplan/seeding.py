"""Initial candidates from the shortest fence-respecting paths (see :mod:`swarmplan.bound`).

A platform's shortest path has as many corners as it has, the candidate vector wants
exactly ``n_i`` free waypoints.  :func:`fit_waypoints` reduces or extends the corners:

- two neighbouring corners turning the same way merge into the meeting point of the
  legs before and after them (the legs are tangent to the obstacle, so the merged
  corner stays outside it); the cheapest merge (least added length) goes first;
- when no such merge is left, the corner whose removal costs least is dropped (the
  candidate may then cut a fence; the solver repairs it);
- missing waypoints are added at the middle of the longest legs.

The paths come from the *strict* free region (fences moved inwards by a small
margin, circles circumscribed), so a seed with enough waypoints clears the fences.
:func:`seed_population` jitters copies of the fitted paths; the solver's own random
candidates make up the rest of the population.
"""

from __future__ import annotations

import math

import numpy as np

from .bound import lower_bound
from .problem import Problem
from .scenario import Scenario

#: Margin (fraction of the keep-in's diagonal) between seed paths and fences.
MARGIN_FRACTION = 2e-3


def _cross(o, a, b) -> float:
    return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))


def _line_meet(p0, p1, q0, q1):
    """Where the ray ``p0 -> p1`` (beyond ``p1``) meets the ray ``q1 -> q0`` (beyond ``q0``)."""
    d, e = p1 - p0, q1 - q0
    den = d[0] * e[1] - d[1] * e[0]
    if abs(den) < 1e-12 * (np.dot(d, d) + np.dot(e, e)):
        return None
    w = q0 - p0
    t = (w[0] * e[1] - w[1] * e[0]) / den
    s = (w[0] * d[1] - w[1] * d[0]) / den
    if t < 1.0 - 1e-9 or s > 1e-9:
        return None  # the legs diverge: no meeting point ahead
    return p0 + t * d


def _length(pts) -> float:
    return float(np.hypot(*np.diff(pts, axis=0).T).sum())


def _merge_once(pts: np.ndarray, max_cost: float = math.inf):
    """Cheapest merge of two same-turn neighbouring corners, or ``None``; (m - 1, 2)."""
    best, best_cost = None, max_cost
    for k in range(1, len(pts) - 2):
        a, b, c, d = pts[k - 1], pts[k], pts[k + 1], pts[k + 2]
        if _cross(a, b, c) * _cross(b, c, d) <= 0.0:
            continue
        m = _line_meet(a, b, c, d)
        if m is None:
            continue
        cost = (math.dist(b, m) + math.dist(m, c)) - math.dist(b, c)
        if cost < best_cost:
            best, best_cost = np.vstack([pts[:k], m, pts[k + 2:]]), cost
    return best


def merged_corners(path: np.ndarray, tolerance: float) -> np.ndarray:
    """Merge same-turn corners while each merge adds less than ``tolerance`` metres.

    Parameters
    ----------
    path : (m, 2) metres
    tolerance : float, metres

    Returns
    -------
    (m', 2) with ``m' <= m``, same start and finish
    """
    pts = np.asarray(path, dtype=float)
    while (nxt := _merge_once(pts, tolerance)) is not None:
        pts = nxt
    return pts


def fit_waypoints(path: np.ndarray, n: int) -> np.ndarray:
    """Exactly ``n`` waypoints following ``path`` (see the module docstring).

    Parameters
    ----------
    path : (m, 2) start, corners, finish (metres)
    n : int, waypoints wanted

    Returns
    -------
    (n, 2) waypoints, metres
    """
    pts = np.asarray(path, dtype=float)
    while len(pts) - 2 > n:
        nxt = _merge_once(pts)
        if nxt is None:
            # Drop the corner whose removal shortens the path least (the flattest one).
            gain = [math.dist(pts[k - 1], pts[k]) + math.dist(pts[k], pts[k + 1]) - math.dist(pts[k - 1], pts[k + 1])
                    for k in range(1, len(pts) - 1)]
            k = 1 + int(np.argmin(gain))
            nxt = np.delete(pts, k, axis=0)
        pts = nxt
    while len(pts) - 2 < n:
        seg = np.hypot(*np.diff(pts, axis=0).T)
        k = int(np.argmax(seg))
        pts = np.insert(pts, k + 1, 0.5 * (pts[k] + pts[k + 1]), axis=0)
    return pts[1:-1]


def seed_paths(scenario: Scenario) -> list[np.ndarray]:
    """Shortest paths that keep a small margin from every fence, one (m_i, 2) per platform.

    Where the margin closes a passage (a start right at a fence), the bound's path is used.
    """
    diag = max(math.dist(d.bounds()[:2], d.bounds()[2:]) for d in scenario.domains.values())
    strict = lower_bound(scenario, margin_m=MARGIN_FRACTION * diag)
    loose = None
    paths = []
    for k, length in enumerate(strict.shortest_m):
        if math.isfinite(length):
            paths.append(strict.paths[k])
        else:
            loose = loose or lower_bound(scenario)
            paths.append(loose.paths[k])
    return paths


def seed_population(problem: Problem, size: int, rng: np.random.Generator, jitter: float = 0.02,
                    paths: list[np.ndarray] | None = None) -> np.ndarray:
    """``size`` candidates built from the fence-respecting shortest paths.

    The first candidate is the fitted paths themselves; the others move each waypoint
    by a normal jitter of ``jitter`` times the length of its platform's path, with a
    spread that grows across the candidates, so both tight and loose copies exist (and,
    with an arrival window, each hold by ``jitter`` times the window, from 0).

    Parameters
    ----------
    problem : Problem
    size : int, number of candidates
    rng : Generator
    jitter : float, largest standard deviation, as a fraction of the path length
    paths : optional precomputed :func:`seed_paths`

    Returns
    -------
    (size, D) candidates inside ``[problem.lower, problem.upper]``
    """
    sc = problem.scenario
    paths = seed_paths(sc) if paths is None else paths
    base = np.concatenate([fit_waypoints(p, pl.waypoints).ravel() for p, pl in zip(paths, sc.platforms)]
                          + [np.zeros(0)])
    scale = np.concatenate([np.full(2 * pl.waypoints, _length(p)) for p, pl in zip(paths, sc.platforms)]
                           + [np.zeros(0)])
    if problem.window > 0.0:  # the holds: 0 in the first candidate, jittered over the window
        base = np.concatenate([base, np.zeros(len(paths))])
        scale = np.concatenate([scale, np.full(len(paths), problem.window)])
    spread = np.linspace(0.0, jitter, size)[:, None]
    X = base + spread * scale * rng.standard_normal((size, base.size))
    return np.clip(X, problem.lower, problem.upper)


def auto_waypoints(scenario: Scenario, tolerance: float = 0.005, paths: list[np.ndarray] | None = None) -> Scenario:
    """A copy of ``scenario`` with n_i chosen from each platform's shortest path.

    Corners closer than ``tolerance`` (fraction of the path length) to a merged corner
    count once (a circle's polygon is one bend, not many); n_i = corners + 1 so the
    optimiser has one waypoint to spare for turns and spacing, at least 1.

    Returns
    -------
    Scenario, with the platforms rebuilt (they are frozen models)
    """
    paths = seed_paths(scenario) if paths is None else paths
    platforms = []
    for p, path in zip(scenario.platforms, paths):
        corners = len(merged_corners(path, tolerance * _length(path))) - 2
        platforms.append(p.model_copy(update={"waypoints": max(1, corners + 1)}))
    return scenario.model_copy(update={"platforms": platforms})
