"""Departure alignment (seed eq. 14) and positions over time.

Every platform moves at constant speed along its path.  Departures are chosen so
that all platforms arrive at the same moment; before its departure a platform
waits at its start point, after its arrival it stays at its finish point.
"""

from __future__ import annotations

import numpy as np


def departures(travel_times: np.ndarray) -> np.ndarray:
    """Departure times that align all arrivals (seed eq. 14).

    Parameters
    ----------
    travel_times : array (..., n_platforms), seconds

    Returns
    -------
    array (..., n_platforms), seconds: ``max(T) - T_i``.
    """
    t = np.asarray(travel_times, dtype=float)
    return t.max(axis=-1, keepdims=True) - t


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
