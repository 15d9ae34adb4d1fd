"""Departure alignment (the paper's eq. 14) and positions over time.

Every platform moves at constant speed along its path.  Departures are chosen so
that all platforms arrive at the same moment; before its departure a platform
waits at its start point, after its arrival it stays at its finish point.

:func:`departures_into` is the one implementation of eq. 14: the compiled kernels
call it per candidate, :func:`departures` (NumPy, any batch shape) and the plan use it.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def departures_into(travel_times, out, t_floor=0.0):
    """Departure times that align all arrivals (eq. 14), written into ``out``.

    Parameters
    ----------
    travel_times : array (n_platforms,), seconds
    out : array (n_platforms,), receives ``max(T) - T_i``, seconds
    t_floor : float, seconds: the slowest travel time of platforms not listed (a
        sub-problem leaves some out; they arrive with everybody else)

    Returns
    -------
    float, the common arrival time ``max(T)`` (``t_floor`` for no platform), seconds.
    """
    t_end = t_floor
    for p in range(travel_times.shape[0]):
        t_end = max(t_end, travel_times[p])
    for p in range(travel_times.shape[0]):
        out[p] = t_end - travel_times[p]
    return t_end


def departures(travel_times: np.ndarray) -> np.ndarray:
    """Departure times that align all arrivals (eq. 14).

    Parameters
    ----------
    travel_times : array (..., n_platforms), seconds

    Returns
    -------
    array (..., n_platforms), seconds: ``max(T) - T_i``.
    """
    t = np.ascontiguousarray(travel_times, dtype=float)
    out = np.empty_like(t)
    flat_t, flat_out = t.reshape(-1, t.shape[-1]), out.reshape(-1, t.shape[-1])
    for row in range(flat_t.shape[0]):
        departures_into(flat_t[row], flat_out[row])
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
