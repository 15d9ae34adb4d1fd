"""Where a vehicle is against its plan and its execution envelope (pure, local metres).

A vehicle's route is its checked path; the plan passes the distance ``a`` along it at
``T(a) = dep + a / v`` (constant speed; :mod:`swarmplan.dynamics` gives the times an
autopilot takes instead). The execution envelope (``delay_s``, ``speed_pct``: leave up
to ``delay_s`` late, move within ``speed_pct`` % of the speed) allows passing ``a``
between ``E(a) = dep + a / (v (1 + s))`` and ``L(a) = dep + D + a / (v (1 - s))``, the
window the planner's checks hold for (:mod:`swarmplan.constraints`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Route:
    """A planned route and its schedule.

    Attributes
    ----------
    xy : (k, 2) metres, the checked path
    speed_mps, departure_s : the plan's speed and departure
    delay_s, speed_pct : the execution envelope
    model_times_s : (k,) when the timing model passes each point (None: constant speed)
    times_s : (k,) when the plan passes each point, as checked (its flows and timing
        model included; None: constant speed in still air and water)
    earliest_s, latest_s : (k,) the envelope's window at each point, as the export's
        ``waypoints.csv`` gives it (None: from ``delay_s`` and ``speed_pct`` at constant speed)
    """

    xy: np.ndarray
    speed_mps: float
    departure_s: float
    delay_s: float = 0.0
    speed_pct: float = 0.0
    model_times_s: np.ndarray | None = None
    times_s: np.ndarray | None = None
    earliest_s: np.ndarray | None = None
    latest_s: np.ndarray | None = None

    @property
    def along(self) -> np.ndarray:
        """(k,) metres along the route at each point."""
        return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(self.xy, axis=0).T))])

    def planned_time(self, a) -> np.ndarray:
        """When the plan passes distance ``a`` (metres along), seconds."""
        if self.times_s is not None:
            return np.interp(a, self.along, self.times_s)
        return self.departure_s + np.asarray(a, dtype=float) / self.speed_mps

    def model_time(self, a) -> np.ndarray:
        """When the timing model passes ``a`` (the plan's time without one), seconds."""
        if self.model_times_s is None:
            return self.planned_time(a)
        return np.interp(a, self.along, self.model_times_s)

    def window(self, a) -> tuple[np.ndarray, np.ndarray]:
        """(earliest, latest) passing time of ``a`` inside the execution envelope, seconds."""
        if self.earliest_s is not None and self.latest_s is not None:
            along = self.along
            return np.interp(a, along, self.earliest_s), np.interp(a, along, self.latest_s)
        s = self.speed_pct / 100.0
        a = np.asarray(a, dtype=float)
        return (self.departure_s + a / (self.speed_mps * (1 + s)),
                self.departure_s + self.delay_s + a / (self.speed_mps * max(1 - s, 1e-9)))


def project(xy, point, from_along: float = 0.0) -> tuple[float, float]:
    """The nearest point of a polyline at or after ``from_along`` metres: (along, cross-track distance).

    Parameters
    ----------
    xy : (k, 2) metres
    point : (2,) metres
    from_along : float
        Metres along the route before which the vehicle is not looked for (its
        progress so far: a route that passes near itself is not jumped back on).
    """
    p = np.asarray(xy, dtype=float)
    q = np.asarray(point, dtype=float)
    a0, d = p[:-1], np.diff(p, axis=0)
    seg = np.hypot(*d.T)
    along0 = np.concatenate([[0.0], np.cumsum(seg)])[:-1]
    with np.errstate(invalid="ignore", divide="ignore"):
        u = np.where(seg > 0, np.einsum("ij,ij->i", q - a0, d) / np.where(seg > 0, seg * seg, 1.0), 0.0)
    # on the segment that holds from_along the foot goes no further back than it
    low = np.clip(np.where(seg > 0, (from_along - along0) / np.where(seg > 0, seg, 1.0), 0.0), 0.0, 1.0)
    u = np.clip(u, low, 1.0)
    foot = a0 + u[:, None] * d
    dist = np.hypot(*(q - foot).T)
    along = along0 + u * seg
    dist = np.where(along + 1e-9 >= from_along, dist, np.inf)
    k = int(np.argmin(dist))
    if not np.isfinite(dist[k]):
        return float(from_along), float(np.hypot(*(q - p[-1])))
    return float(along[k]), float(dist[k])


@dataclass(frozen=True)
class Progress:
    """One vehicle at one moment against its plan.

    Attributes
    ----------
    along_m, cross_m : metres along the route, metres off it
    lag_s : seconds behind the plan at this progress (negative: ahead)
    model_lag_s : seconds behind the timing model
    status : ``"waiting"``, ``"on plan"``, ``"early"``, ``"late"``, ``"off route"``, ``"arrived"``
    """

    along_m: float
    cross_m: float
    lag_s: float
    model_lag_s: float
    status: str


def progress(route: Route, point, t: float, *, from_along: float = 0.0, off_route_m: float = 25.0,
             arrive_m: float = 5.0, finish_radius_m: float | None = None) -> Progress:
    """Where a vehicle at ``point`` (metres) at mission time ``t`` (seconds) is against ``route``.

    Before its departure a vehicle at its start is ``waiting``; ``off route`` (more than
    ``off_route_m`` from the route) beats the others but ``arrived``: within ``arrive_m``
    of the finish along the route and within ``finish_radius_m`` of it across (default
    ``off_route_m``; an aircraft swings onto the circle it loiters on at its finish).
    """
    along, cross = project(route.xy, point, from_along)
    total = float(route.along[-1])
    lag = float(t - route.planned_time(along))
    model_lag = float(t - route.model_time(along))
    early, late = route.window(along)
    at_end = total - along <= arrive_m
    if at_end and cross <= (off_route_m if finish_radius_m is None else max(off_route_m, finish_radius_m)):
        status = "arrived"
    elif cross > off_route_m:
        status = "off route"
    elif along <= arrive_m and t <= route.departure_s + route.delay_s:
        status = "waiting"
    elif t < float(early) - 1e-9:
        status = "early"
    elif t > float(late) + 1e-9:
        status = "late"
    else:
        status = "on plan"
    return Progress(along, cross, lag, model_lag, status)
