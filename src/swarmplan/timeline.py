"""Departure alignment (the paper's eq. 14), leg durations and positions over time.

Every platform moves at constant speed through its medium along its path; in a flow
(current, wind) its ground speed is constant per leg (:func:`ground_speed`), and
:func:`leg_times_into` is the one computation of how long each leg takes.  Departures are chosen so
that all platforms arrive at the same moment (or, with a scenario's
``arrival_window_s``, each its own hold after it); before its departure a platform
waits at its start point, after its arrival it stays at its finish point.

:func:`departures_into` is the one implementation of eq. 14: the compiled kernels
call it per candidate, :func:`departures` (NumPy, any batch shape) and the plan use it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .dynamics import leg_time_nb, ramp_to_nb, waypoint_speeds_into


@njit(cache=True)
def departures_into(travel_times, out, t_floor, hold):
    """Departure times that align all arrivals (eq. 14), written into ``out``.

    Parameters
    ----------
    travel_times : array (n_platforms,), seconds
    out : array (n_platforms,), receives ``max(T) - T_i + hold_i``, seconds
    t_floor : float, seconds: the slowest travel time of platforms not listed (a
        sub-problem leaves some out; they arrive with everybody else)
    hold : array (n_platforms,), seconds each platform arrives after the common
        arrival ``max(T)`` (within a scenario's ``arrival_window_s``; zeros: all together)

    Returns
    -------
    float, the last arrival ``max(T) + max(hold)`` (``t_floor`` for no platform), seconds.
    """
    t_end = t_floor
    for p in range(travel_times.shape[0]):
        t_end = max(t_end, travel_times[p])
    last = t_end
    for p in range(travel_times.shape[0]):
        out[p] = t_end - travel_times[p] + hold[p]
        last = max(last, t_end + hold[p])
    return last


def departures(travel_times: np.ndarray, holds: np.ndarray | None = None) -> np.ndarray:
    """Departure times that align all arrivals (eq. 14), each arrival ``holds`` later.

    Parameters
    ----------
    travel_times : array (..., n_platforms), seconds
    holds : array (..., n_platforms), optional, seconds after the common arrival
        ``max(T)`` at which each platform arrives (0: all together, the paper's model)

    Returns
    -------
    array (..., n_platforms), seconds: ``max(T) - T_i + hold_i``.
    """
    t = np.ascontiguousarray(travel_times, dtype=float)
    h = np.zeros_like(t) if holds is None else np.ascontiguousarray(np.broadcast_to(holds, t.shape), dtype=float)
    out = np.empty_like(t)
    flat_t, flat_h, flat_out = (a.reshape(-1, t.shape[-1]) for a in (t, h, out))
    for row in range(flat_t.shape[0]):
        departures_into(flat_t[row], flat_out[row], 0.0, flat_h[row])
    return out


def positions_at(path: np.ndarray, speed: float, departure: float, times: np.ndarray) -> np.ndarray:
    """Positions of one platform along its polyline at the given times.

    Parameters
    ----------
    path : array (n_points, 2), metres
    speed : float, metres per second
    departure : float, seconds
    times : array (n_times,), seconds

    Returns
    -------
    array (n_times, 2), metres.
    """
    path = np.asarray(path, dtype=float)
    times = np.asarray(times, dtype=float)
    seg = np.hypot(*np.diff(path, axis=0).T)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    s = np.clip((times - departure) * speed, 0.0, cum[-1])
    x = np.interp(s, cum, path[:, 0])
    y = np.interp(s, cum, path[:, 1])
    return np.stack([x, y], axis=-1)


def positions_passing(path: np.ndarray, passing: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Positions of one platform at the given times, from when it passes its points.

    Parameters
    ----------
    path : array (n_points, 2), metres
    passing : array (n_points,), seconds, non-decreasing (constant speed between points)
    times : array (n_times,), seconds; before the first passing time it waits at its
        start, after the last at its finish

    Returns
    -------
    array (n_times, 2), metres.
    """
    path = np.asarray(path, dtype=float)
    passing = np.asarray(passing, dtype=float)
    times = np.asarray(times, dtype=float)
    x = np.interp(times, passing, path[:, 0])
    y = np.interp(times, passing, path[:, 1])
    return np.stack([x, y], axis=-1)


# -- ground speed in a flow (current on the water, wind in the air) -------------------


@njit(cache=True, inline="always")
def ground_speed(v, ux, uy, wx, wy):
    """Ground speed along a leg in a steady flow, the one formula of the package.

    A vehicle holds its track: it heads so that its velocity through the medium (size
    ``v``) plus the flow ``w`` points along the leg's unit direction ``u``.  Then
    ``g = u.w + sqrt(v^2 - (u x w)^2)``.

    Parameters
    ----------
    v : float, m/s through the medium
    ux, uy : float, the leg's unit direction (0, 0 for a point: ``g = v``)
    wx, wy : float, m/s, the flow (east, north in the local plane)

    Returns
    -------
    float, m/s; ``<= 0`` (``-inf`` when the cross-flow exceeds ``v``) when the leg
    cannot be flown: no heading holds the track, or it makes no headway.
    """
    across = ux * wy - uy * wx
    disc = v * v - across * across
    if disc < 0.0:
        return -np.inf
    return (wx * ux + wy * uy) + math.sqrt(disc)


@njit(cache=True, inline="always")
def leg_duration(length, ground):
    """Seconds to cover a leg of ``length`` metres at ``ground`` m/s: the one place a
    leg's duration is formed (a timing model of the vehicle, e.g. acceleration and
    turns, adds its seconds here)."""
    return length / ground


#: Most sub-pieces one piece is timed in, in a gridded flow.
SUB_MAX = 256


@njit(cache=True, inline="always")
def _sub_flow(fdata, fshape, fmeta, pts, a, cx, cy, j, n_sub, sub, v, ux, uy, t_start):
    """The flow sub-piece ``j`` of the piece from point ``a`` is flown in: at its middle,
    when the vehicle passes it (midpoint rule: the flow at its start gives the time it
    takes to reach the middle)."""
    f0 = j / n_sub
    wx, wy = sample_field(fdata, fshape[0], fshape[1], fshape[2], fshape[3], fmeta,
                          pts[a, 0] + f0 * cx, pts[a, 1] + f0 * cy, t_start)
    g = ground_speed(v, ux, uy, wx, wy)
    fm = (j + 0.5) / n_sub
    return sample_field(fdata, fshape[0], fshape[1], fshape[2], fshape[3], fmeta, pts[a, 0] + fm * cx,
                        pts[a, 1] + fm * cy, t_start + 0.5 * sub / (g if g > 0.0 else v))


@njit(cache=True)
def hold_drift(x, y, t0, t1, v, wx, wy, fdata, fshape, fmeta):
    """How far a vehicle waiting at ``(x, y)`` from ``t0`` to ``t1`` seconds may drift:
    metres, ``max(|w| - v, 0) (t1 - t0)`` with ``|w|`` the strongest flow there in that
    time (0 when it can hold against it: a vehicle waits at its start before it departs
    and at its finish after it arrives, and holding station takes its speed).

    ``v`` m/s through the medium; ``wx, wy`` the steady flow (m/s); ``fdata, fshape,
    fmeta`` a gridded flow as for :func:`leg_times_into` (``fshape[0] < 0``: none).  The
    flow is linear in time between the field's time nodes, so its strength is largest at
    a node or at an end of the wait: those are what is sampled.
    """
    if not t1 > t0 + 1e-9 * (1.0 + abs(t1)):  # no wait (or one of rounding: ends computed apart)
        return 0.0
    if fshape[0] < 0:
        peak = math.hypot(wx, wy)
    else:
        peak = 0.0
        t_first, dt, nt = fmeta[4], fmeta[5], fshape[1]
        k0 = max(0, int(math.ceil((t0 - t_first) / dt)))
        k1 = min(nt - 1, int(math.floor((t1 - t_first) / dt)))
        for k in range(-2, max(k1 - k0 + 1, 0)):
            t = t0 if k == -2 else t1 if k == -1 else t_first + (k0 + k) * dt
            fx, fy = sample_field(fdata, fshape[0], fshape[1], fshape[2], fshape[3], fmeta, x, y, t)
            peak = max(peak, math.hypot(fx, fy))
    return max(peak - v, 0.0) * (t1 - t0)


@njit(cache=True)
def leg_times_into(pts, cum, o, m, v, wx, wy, spread, tcum, fdata, fshape, fmeta, t0, dyn):
    """Time coordinate of one path in its flow: the one leg-duration kernel.

    ``tcum[o + k]`` receives the seconds from the path's start to its point ``k``, each
    piece flown at its ground speed (:func:`ground_speed` on the piece's chord direction,
    its arc length from ``cum``).  In a steady flow the ground speed is constant on a
    piece, so the vehicle is where a unit-speed vehicle with arc-length coordinate
    ``tcum`` is: the pair kernels run unchanged on ``cum = tcum`` and speed 1.  In a
    gridded flow (``fshape[0] >= 0``) each piece is timed in sub-pieces no longer than
    ``fmeta[6]`` metres, each at the flow at its middle at the moment it is flown
    (:func:`sample_field`); the returned ``dev`` bounds how far the vehicle is, within a
    piece, from where constant speed between its passing times would put it.

    Parameters
    ----------
    pts : (N, 2) metres; cum : (N,) metres, arc length from each path's start
    o, m : first point of the path and its number of points
    v : m/s through the medium
    wx, wy : m/s, the steady flow on this vehicle (a gridded flow: not used)
    spread : fraction, the execution envelope's speed band (``v (1 +- spread)``)
    tcum : (N,) receives seconds
    fdata, fshape, fmeta : the gridded flow (:func:`sample_field`; ``fshape`` is
        ``(first node, nt, ny, nx)``, ``fshape[0] < 0``: none; ``fmeta[6]`` the longest
        sub-piece, metres)
    t0 : seconds, the vehicle's departure on the field's clock (mission time)
    dyn : (DYN_COLS,) the vehicle's dynamics (:func:`swarmplan.dynamics.as_row`); all
        zeros: constant speed on every leg. Otherwise each leg also takes the seconds the
        autopilot's speed profile adds (from rest, corners, the stop; at most the leg's
        ground speed), and ``dev`` grows by ``L e / T`` for a leg of ``L`` metres taking
        ``T`` seconds of which ``e`` are those: a vehicle never faster than its ground
        speed is never farther than that from uniform motion between its passing times.

    Returns
    -------
    unflyable : metres of the path that cannot be flown at ``v (1 - spread)`` (a
        piece then takes its still-water time, so times stay finite)
    fast, slow : the largest ``g(v (1 + spread)) / g(v)`` and the smallest
        ``g(v (1 - spread)) / g(v)`` over the (sub-)pieces (1, 1 with no band): a vehicle
        inside the envelope covers any stretch of ``tcum`` between ``1 / fast`` and
        ``1 / slow`` times as fast as planned, whatever the flow does per piece.
    dev : metres (0 in a steady flow at constant speed)
    shift, tail : seconds of the start from rest and of the final stop (0 at constant
        speed): ``tcum`` holds the true passing times; the pair checks hold the vehicle
        at its start ``shift`` seconds longer and let it arrive ``tail`` seconds early
        (within ``dev``), see :func:`swarmplan.constraints._timing`.
    """
    tcum[o] = 0.0
    unflyable = 0.0
    fast = 1.0
    slow = 1.0
    dev = 0.0
    gridded = fshape[0] >= 0
    timed = dyn[0] > 0.0
    shift = 0.0
    tail = 0.0
    u = np.empty(m if timed else 0)
    if timed:
        waypoint_speeds_into(pts, o, m, v, dyn, u)
    for k in range(m - 1):
        seg = cum[o + k + 1] - cum[o + k]
        if not seg > 0.0:
            tcum[o + k + 1] = tcum[o + k]
            continue
        cx = pts[o + k + 1, 0] - pts[o + k, 0]
        cy = pts[o + k + 1, 1] - pts[o + k, 1]
        size = math.hypot(cx, cy)
        ux, uy = (cx / size, cy / size) if size > 0.0 else (0.0, 0.0)
        n_sub = 1
        if gridded:
            n_sub = max(1, min(SUB_MAX, int(math.ceil(seg / fmeta[6]))))
        sub = seg / n_sub
        took = 0.0
        worst_ahead = 0.0  # of (arc done) - seg * (time so far) / (piece's time): needs the total
        for j in range(n_sub):
            if gridded:
                wx, wy = _sub_flow(fdata, fshape, fmeta, pts, o + k, cx, cy, j, n_sub, sub, v, ux, uy,
                                   t0 + tcum[o + k] + took)
            g = ground_speed(v, ux, uy, wx, wy)
            ok = g > 0.0
            if spread > 0.0 and ok:
                gs = ground_speed(v * (1.0 - spread), ux, uy, wx, wy)
                if gs > 0.0:
                    fast = max(fast, ground_speed(v * (1.0 + spread), ux, uy, wx, wy) / g)
                    slow = min(slow, gs / g)
                else:
                    ok = False
            if not ok:
                unflyable += sub
                g = v
            took += leg_duration(sub if n_sub > 1 else seg, g)
        if n_sub > 1:
            # Deviation from constant speed on the piece: at the sub-piece ends (the
            # motion is linear in between), |j sub - seg T_j / T|.  A second sweep of the
            # same samples' durations (recomputed, so nothing is stored per sub-piece).
            t_run = 0.0
            for j in range(n_sub - 1):
                wx, wy = _sub_flow(fdata, fshape, fmeta, pts, o + k, cx, cy, j, n_sub, sub, v, ux, uy,
                                   t0 + tcum[o + k] + t_run)
                g = ground_speed(v, ux, uy, wx, wy)
                t_run += leg_duration(sub, g if g > 0.0 else v)
                worst_ahead = max(worst_ahead, abs((j + 1) * sub - seg * t_run / took))
            dev = max(dev, worst_ahead)
        if timed:  # the speed profile's seconds on this leg, at its (mean) ground speed
            g = seg / took
            a0, a1 = min(u[k], g), min(u[k + 1], g)
            extra = leg_time_nb(a0, a1, seg, g, dyn) - took
            if extra > 0.0:
                # The start from rest and the final stop are held out of the leg's uniform
                # motion: a ramp of t_r seconds over d_r metres is a wait of t_r - d_r / g
                # then full speed, within g t_r / 8 (a symmetric ramp lags the linear one).
                t0r, d0r = ramp_to_nb(a0, g, dyn)
                t1r, d1r = ramp_to_nb(g, a1, dyn)
                s0 = t0r - d0r / g if k == 0 else 0.0
                s1 = t1r - d1r / g if k == m - 2 else 0.0
                t0r = t0r if k == 0 else 0.0
                t1r = t1r if k == m - 2 else 0.0
                rest = extra - s0 - s1
                # Held only where the leg reaches g (its two ramps fit): else all spread on it.
                if d0r + d1r > seg or rest < -1e-9:
                    s0 = t0r = s1 = t1r = 0.0
                    rest = extra
                rest = max(rest, 0.0)
                shift += s0
                tail += s1
                dev = max(dev, (worst_ahead if n_sub > 1 else 0.0) + g * max(t0r, t1r) / 8.0
                          + seg * rest / (took + rest))
                took += extra
        tcum[o + k + 1] = tcum[o + k] + took
    return unflyable, fast, slow, dev, shift, tail


@njit(cache=True)
def leg_times_batch(pts, cum, off, v, flow, spread, times, unflyable, fast, slow, dyn, shift, tail):
    """:func:`leg_times_into` for every platform of several timings.

    Parameters
    ----------
    pts : (N, 2) metres; cum : (N,) metres; off : (n + 1,) first point of each platform
    v : (R, n) m/s through the medium; flow : (R, n, 2) m/s, steady per platform
    spread : fraction, the envelope's speed band
    times : (R, N) receives seconds after departure; unflyable, fast, slow : (R, n)
    dyn : (n, DYN_COLS) each platform's dynamics (zeros: constant speed)
    shift, tail : (R, n) receive the seconds of the start from rest and of the final stop
    """
    n = off.shape[0] - 1
    none = np.zeros((0, 2))
    steady = np.full(4, -1, dtype=np.int64)
    meta = np.zeros(7)
    for r in range(v.shape[0]):
        for p in range(n):
            o = off[p]
            u, f, s, _, sh, ta = leg_times_into(pts, cum, o, off[p + 1] - o, v[r, p], flow[r, p, 0], flow[r, p, 1],
                                                spread, times[r], none, steady, meta, 0.0, dyn[p])
            unflyable[r, p] = u
            fast[r, p] = f
            slow[r, p] = s
            shift[r, p] = sh
            tail[r, p] = ta


@njit(cache=True, inline="always")
def _cell(x, x0, dx, n):
    """Index of the grid cell holding ``x`` and the fraction across it (clamped to the grid)."""
    if n < 2:
        return 0, 0.0
    f = min(max((x - x0) / dx, 0.0), n - 1.0)
    i = min(int(f), n - 2)
    return i, f - i


@njit(cache=True)
def sample_field(data, base, nt, ny, nx, meta, x, y, t):
    """A gridded flow at ``(x, y)`` metres and ``t`` seconds: bilinear in space, linear in
    time, edge values beyond the grid.

    Parameters
    ----------
    data : (M, 2) m/s, every field's nodes flattened (time, y, x order)
    base : first node of this field in ``data``; nt, ny, nx : its sizes
    meta : (6,) or more, ``x0, y0, dx, dy, t0, dt`` (metres, seconds)

    Returns
    -------
    wx, wy : m/s
    """
    i, a = _cell(x, meta[0], meta[2], nx)
    j, b = _cell(y, meta[1], meta[3], ny)
    k, c = _cell(t, meta[4], meta[5], nt)
    wx = 0.0
    wy = 0.0
    for dk in range(2 if nt > 1 else 1):
        ck = c if dk else 1.0 - c
        for dj in range(2 if ny > 1 else 1):
            cj = b if dj else 1.0 - b
            for di in range(2 if nx > 1 else 1):
                w = ck * cj * (a if di else 1.0 - a)
                q = base + ((k + dk) * ny + (j + dj)) * nx + (i + di)
                wx += w * data[q, 0]
                wy += w * data[q, 1]
    return wx, wy
