"""The four constraints of the seed (sec. 2.2), for a whole population at once.

One compiled pass per candidate builds every platform's path, its length, its
geo-fence and turning violations, the departure schedule (eq. 14) and, for every
pair of platforms, the smallest and largest distance over the mission with the
moments they occur.  :mod:`swarmplan.problem` turns these raw measurements into
the collision (eq. 15) and link (eq. 16) violations.

Every violation is a non-negative magnitude in metres, zero when the constraint
holds:

- geo-fence: length of path outside the keep-in plus length inside keep-outs;
- turning: sum over waypoints of ``max(0, R_t - rho)``, ``rho = l tan(alpha/2)``
  (eq. 9-11);
- collision, link: the worst shortfall of separation / excess over the range,
  taken from the pair distances below.

Time checks
-----------
``continuous``: platforms move at constant speed on straight segments, so between
two consecutive breakpoints of a pair (a departure, a corner or an arrival of
either platform) their relative position is linear in time.  The distance is then
convex on the interval: its maximum is at an end and its minimum has a closed form.
``discrete``: the seed's samples at ``t = k * dT`` (we also include ``t = 0`` and the
common arrival time, where the swarm surely is).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from .geometry import segment_circle_length, segment_polygon_length

CONTINUOUS = 0
DISCRETE = 1

NO_FENCE = -2  # no violation
KEEP_IN = -1  # the keep-in fence; keep-outs are numbered 0.. within their domain


class Tables(NamedTuple):
    """Scenario data as flat arrays for the kernels (built by :mod:`swarmplan.problem`)."""

    start: np.ndarray  # (n, 2) metres
    finish: np.ndarray  # (n, 2) metres
    speed: np.ndarray  # (n,) m/s
    turn_r: np.ndarray  # (n,) metres
    n_wp: np.ndarray  # (n,) free waypoints per platform
    gene_off: np.ndarray  # (n,) first gene of each platform in a candidate vector
    pt_off: np.ndarray  # (n + 1,) first path point of each platform
    dom: np.ndarray  # (n,) domain index
    kin_kind: np.ndarray  # (n_dom,) 0 polygon, 1 circle
    kin_xy: np.ndarray  # (m, 2) keep-in polygon vertices, flattened
    kin_off: np.ndarray  # (n_dom + 1,)
    kin_circ: np.ndarray  # (n_dom, 3) cx, cy, r of circular keep-ins
    ko_xy: np.ndarray  # (M, 2) keep-out polygon vertices, flattened, grouped by domain
    ko_off: np.ndarray  # (K + 1,)
    ko_bbox: np.ndarray  # (K, 4)
    ko_index: np.ndarray  # (K,) index of the polygon in its domain's keep_out list
    ko_dom_off: np.ndarray  # (n_dom + 1,) polygons of domain d: ko_dom_off[d]:ko_dom_off[d+1]
    kc: np.ndarray  # (C, 3) keep-out circles cx, cy, r, grouped by domain
    kc_index: np.ndarray  # (C,)
    kc_dom_off: np.ndarray  # (n_dom + 1,)
    pair_i: np.ndarray  # (P,)
    pair_j: np.ndarray  # (P,)
    dt: float  # seconds, the discrete check's time step
    buf_len: int  # scratch size for segment crossings


class Raw(NamedTuple):
    """Raw measurements for a population; shapes use ``b`` = candidates, ``n`` = platforms,
    ``P`` = pairs."""

    length: np.ndarray  # (b, n) metres
    geofence: np.ndarray  # (b, n) metres outside keep-in / inside keep-outs
    geo_fence: np.ndarray  # (b, n) worst fence: KEEP_IN, keep-out index, or NO_FENCE
    geo_seg: np.ndarray  # (b, n) segment index of the worst geo-fence violation
    turning: np.ndarray  # (b, n) metres of turning-radius shortfall, summed over waypoints
    rho_min: np.ndarray  # (b, n) smallest inscribed radius, metres (inf if no waypoint)
    rho_wp: np.ndarray  # (b, n) waypoint (1-based path index) with the smallest radius
    dmin: np.ndarray  # (b, P) closest approach, metres
    tmin: np.ndarray  # (b, P) its time, seconds
    dmax: np.ndarray  # (b, P) largest separation, metres
    tmax: np.ndarray  # (b, P) its time, seconds


def measure(tables: Tables, X: np.ndarray, time_check: int = CONTINUOUS) -> Raw:
    """Measure a population.

    Parameters
    ----------
    tables : Tables
    X : array (n_pop, D)
        Candidate vectors: for each platform its waypoints ``x1, y1, x2, y2, ...``.
    time_check : CONTINUOUS or DISCRETE

    Returns
    -------
    Raw
    """
    X = np.ascontiguousarray(X, dtype=np.float64)
    if X.ndim == 1:
        X = X[None, :]
    b = X.shape[0]
    n = tables.speed.shape[0]
    p = tables.pair_i.shape[0]
    raw = Raw(
        length=np.empty((b, n)),
        geofence=np.empty((b, n)),
        geo_fence=np.empty((b, n), dtype=np.int64),
        geo_seg=np.empty((b, n), dtype=np.int64),
        turning=np.empty((b, n)),
        rho_min=np.empty((b, n)),
        rho_wp=np.empty((b, n), dtype=np.int64),
        dmin=np.empty((b, p)),
        tmin=np.empty((b, p)),
        dmax=np.empty((b, p)),
        tmax=np.empty((b, p)),
    )
    _measure(X, tables, int(time_check), *raw)
    return raw


@njit(cache=True)
def _measure(X, tb, time_check, length, geofence, geo_fence, geo_seg, turning, rho_min, rho_wp, dmin, tmin, dmax, tmax):
    n = tb.speed.shape[0]
    n_pts = tb.pt_off[n]
    pts = np.empty((n_pts, 2))
    cum = np.empty(n_pts)
    dep = np.empty(n)
    buf = np.empty(tb.buf_len)
    for b in range(X.shape[0]):
        _build_paths(X[b], tb, pts, cum)
        for p in range(n):
            o = tb.pt_off[p]
            m = tb.pt_off[p + 1] - o
            length[b, p] = cum[o + m - 1]
            g, f, s = _geofence(pts, o, m, tb, tb.dom[p], buf)
            geofence[b, p] = g
            geo_fence[b, p] = f
            geo_seg[b, p] = s
            t, r, w = _turning(pts, o, m, tb.turn_r[p])
            turning[b, p] = t
            rho_min[b, p] = r
            rho_wp[b, p] = w
        t_end = 0.0
        for p in range(n):
            t_end = max(t_end, length[b, p] / tb.speed[p])
        for p in range(n):
            dep[p] = t_end - length[b, p] / tb.speed[p]  # eq. 14
        if time_check == CONTINUOUS:
            _pairs_continuous(pts, cum, dep, t_end, tb, dmin[b], tmin[b], dmax[b], tmax[b])
        else:
            _pairs_discrete(pts, cum, dep, t_end, tb, dmin[b], tmin[b], dmax[b], tmax[b])


@njit(cache=True)
def _build_paths(x, tb, pts, cum):
    """Decode one candidate into start, waypoints, finish per platform, with arc lengths."""
    for p in range(tb.speed.shape[0]):
        o = tb.pt_off[p]
        k = tb.n_wp[p]
        g = tb.gene_off[p]
        pts[o, 0] = tb.start[p, 0]
        pts[o, 1] = tb.start[p, 1]
        for w in range(k):
            pts[o + 1 + w, 0] = x[g + 2 * w]
            pts[o + 1 + w, 1] = x[g + 2 * w + 1]
        pts[o + k + 1, 0] = tb.finish[p, 0]
        pts[o + k + 1, 1] = tb.finish[p, 1]
        cum[o] = 0.0
        for w in range(1, k + 2):
            cum[o + w] = cum[o + w - 1] + math.hypot(pts[o + w, 0] - pts[o + w - 1, 0], pts[o + w, 1] - pts[o + w - 1, 1])


@njit(cache=True)
def _geofence(pts, o, m, tb, d, buf):
    """Geo-fence violation (S1) of one path: metres outside the keep-in or inside keep-outs.

    Returns the total, the worst fence and the worst segment (index of its first point).
    """
    total = 0.0
    worst = 0.0
    worst_fence = NO_FENCE
    worst_seg = -1
    for s in range(m - 1):
        ax, ay = pts[o + s, 0], pts[o + s, 1]
        bx, by = pts[o + s + 1, 0], pts[o + s + 1, 1]
        if tb.kin_kind[d] == 0:
            v = segment_polygon_length(ax, ay, bx, by, tb.kin_xy, tb.kin_off[d], tb.kin_off[d + 1], False, buf)
        else:
            c = tb.kin_circ[d]
            v = _circle_outside(ax, ay, bx, by, c[0], c[1], c[2])
        total += v
        if v > worst:
            worst, worst_fence, worst_seg = v, KEEP_IN, s
        x0, x1 = min(ax, bx), max(ax, bx)
        y0, y1 = min(ay, by), max(ay, by)
        for k in range(tb.ko_dom_off[d], tb.ko_dom_off[d + 1]):
            bb = tb.ko_bbox[k]
            if x1 <= bb[0] or x0 >= bb[2] or y1 <= bb[1] or y0 >= bb[3]:
                continue  # bounding boxes apart: the segment cannot enter this polygon
            v = segment_polygon_length(ax, ay, bx, by, tb.ko_xy, tb.ko_off[k], tb.ko_off[k + 1], True, buf)
            total += v
            if v > worst:
                worst, worst_fence, worst_seg = v, tb.ko_index[k], s
        for k in range(tb.kc_dom_off[d], tb.kc_dom_off[d + 1]):
            c = tb.kc[k]
            v = segment_circle_length(ax, ay, bx, by, c[0], c[1], c[2], True)
            total += v
            if v > worst:
                worst, worst_fence, worst_seg = v, tb.kc_index[k], s
    return total, worst_fence, worst_seg


@njit(cache=True, inline="always")
def _circle_outside(ax, ay, bx, by, cx, cy, r):
    # The keep-in disc is closed: a tangent segment is inside.
    return segment_circle_length(ax, ay, bx, by, cx, cy, r, False)


@njit(cache=True)
def _turning(pts, o, m, r_t):
    """Turning violation (S2, eq. 9-13) of one path.

    ``rho = l tan(alpha/2)`` with ``alpha`` the angle between the two legs at the
    waypoint and ``l`` the shorter leg.  ``tan(alpha/2) = |u x w| / (|u||w| + u.w)``
    is eq. 9-11 written without arccos, which loses precision for near-straight legs.
    """
    total = 0.0
    rho_min = np.inf
    wp = -1
    for k in range(1, m - 1):
        ux = pts[o + k - 1, 0] - pts[o + k, 0]
        uy = pts[o + k - 1, 1] - pts[o + k, 1]
        wx = pts[o + k + 1, 0] - pts[o + k, 0]
        wy = pts[o + k + 1, 1] - pts[o + k, 1]
        lu = math.hypot(ux, uy)
        lw = math.hypot(wx, wy)
        denom = lu * lw + (ux * wx + uy * wy)
        cross = abs(ux * wy - uy * wx)
        if lu == 0.0 or lw == 0.0:
            rho = 0.0
        elif denom <= 0.0:
            rho = np.inf  # straight on: alpha = pi
        else:
            rho = min(lu, lw) * cross / denom
        if rho < rho_min:
            rho_min = rho
            wp = k
        if rho < r_t:
            total += r_t - rho
    return total, rho_min, wp


@njit(cache=True, inline="always")
def _locate(pts, cum, o, m, s, k):
    """Point at arc length ``s`` on path ``o``; ``k`` is a segment hint that only grows."""
    while k < m - 2 and cum[o + k + 1] < s:
        k += 1
    seg = cum[o + k + 1] - cum[o + k]
    f = (s - cum[o + k]) / seg if seg > 0.0 else 0.0
    f = min(1.0, max(0.0, f))
    x = pts[o + k, 0] + f * (pts[o + k + 1, 0] - pts[o + k, 0])
    y = pts[o + k, 1] + f * (pts[o + k + 1, 1] - pts[o + k, 1])
    return x, y, k


@njit(cache=True, inline="always")
def _arc(t, dep, v, total):
    """Arc length travelled at time ``t``: waits at the start, stops at the finish."""
    return min(total, max(0.0, (t - dep) * v))


@njit(cache=True)
def _pairs_continuous(pts, cum, dep, t_end, tb, dmin, tmin, dmax, tmax):
    n = tb.speed.shape[0]
    times = np.empty(2 * (np.max(tb.pt_off[1:] - tb.pt_off[:-1])) + 2)
    for q in range(tb.pair_i.shape[0]):
        i = tb.pair_i[q]
        j = tb.pair_j[q]
        oi, mi = tb.pt_off[i], tb.pt_off[i + 1] - tb.pt_off[i]
        oj, mj = tb.pt_off[j], tb.pt_off[j + 1] - tb.pt_off[j]
        li, lj = cum[oi + mi - 1], cum[oj + mj - 1]
        vi, vj = tb.speed[i], tb.speed[j]
        # Merge both platforms' breakpoint times (each already sorted) into one list.
        nt = 0
        times[nt] = 0.0
        nt += 1
        a = 0
        c = 0
        while a < mi or c < mj:
            ta = dep[i] + cum[oi + a] / vi if a < mi else np.inf
            tc = dep[j] + cum[oj + c] / vj if c < mj else np.inf
            if ta <= tc:
                tnext = ta
                a += 1
            else:
                tnext = tc
                c += 1
            tnext = min(tnext, t_end)
            if tnext > times[nt - 1]:
                times[nt] = tnext
                nt += 1
        ki = 0
        kj = 0
        best_min = np.inf
        best_tmin = 0.0
        best_max = -1.0
        best_tmax = 0.0
        px = 0.0
        py = 0.0
        for k in range(nt):
            t = times[k]
            xi, yi, ki = _locate(pts, cum, oi, mi, _arc(t, dep[i], vi, li), ki)
            xj, yj, kj = _locate(pts, cum, oj, mj, _arc(t, dep[j], vj, lj), kj)
            rx = xj - xi
            ry = yj - yi
            d = math.hypot(rx, ry)
            if d > best_max:
                best_max, best_tmax = d, t
            if d < best_min:
                best_min, best_tmin = d, t
            if k > 0:
                # Relative motion is linear on [times[k-1], t]: closed-form closest point.
                ex = rx - px
                ey = ry - py
                e2 = ex * ex + ey * ey
                if e2 > 0.0:
                    u = -(px * ex + py * ey) / e2
                    if 0.0 < u < 1.0:
                        dm = math.hypot(px + u * ex, py + u * ey)
                        if dm < best_min:
                            best_min = dm
                            best_tmin = times[k - 1] + u * (t - times[k - 1])
            px = rx
            py = ry
        dmin[q] = best_min
        tmin[q] = best_tmin
        dmax[q] = best_max
        tmax[q] = best_tmax


@njit(cache=True)
def _pairs_discrete(pts, cum, dep, t_end, tb, dmin, tmin, dmax, tmax):
    n = tb.speed.shape[0]
    n_t = int(math.ceil(t_end / tb.dt)) + 1
    pos = np.empty((n, n_t, 2))
    for p in range(n):
        o, m = tb.pt_off[p], tb.pt_off[p + 1] - tb.pt_off[p]
        total = cum[o + m - 1]
        k = 0
        for s in range(n_t):
            t = min(s * tb.dt, t_end)
            x, y, k = _locate(pts, cum, o, m, _arc(t, dep[p], tb.speed[p], total), k)
            pos[p, s, 0] = x
            pos[p, s, 1] = y
    for q in range(tb.pair_i.shape[0]):
        i = tb.pair_i[q]
        j = tb.pair_j[q]
        best_min = np.inf
        best_max = -1.0
        smin = 0
        smax = 0
        for s in range(n_t):
            dx = pos[j, s, 0] - pos[i, s, 0]
            dy = pos[j, s, 1] - pos[i, s, 1]
            d2 = dx * dx + dy * dy  # squared: one sqrt per pair, not per sample
            if d2 < best_min:
                best_min, smin = d2, s
            if d2 > best_max:
                best_max, smax = d2, s
        dmin[q] = math.sqrt(best_min)
        tmin[q] = min(smin * tb.dt, t_end)
        dmax[q] = math.sqrt(best_max)
        tmax[q] = min(smax * tb.dt, t_end)
