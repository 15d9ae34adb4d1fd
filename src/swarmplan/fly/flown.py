"""A flight's tracks (its tlogs) against the plan: per waypoint, arrivals, separation, fences.

A flight folder is what ``swarmplan fly`` writes (:mod:`swarmplan.fly.session`):
``flight.json`` and a tlog per vehicle. Times are mission times, each vehicle's own
clock since its start. A vehicle passes a route point when its progress along the
route (each fix projected on the route, never backwards) first comes within
``reach_m`` of the point's distance along; it departs when its progress first reaches
:data:`DEPARTED_M`.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from swarmplan.errors import ScenarioError, brief
from swarmplan.io.firmware import fence_clearances
from swarmplan.io.geo import from_geographic

from .link import mavutil
from .progress import Route, project
from .session import FLIGHT_FORMAT


@dataclass(frozen=True)
class Track:
    """One vehicle's flown track.

    Attributes
    ----------
    id : str
    t : (n,) seconds, mission time
    lonlat : (n, 2) degrees
    xy : (n, 2) metres, local plane
    alt_m : (n,) metres above home
    """

    id: str
    t: np.ndarray
    lonlat: np.ndarray
    xy: np.ndarray
    alt_m: np.ndarray


def read_tlog(path, start_boot_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, lonlat, alt) of every GLOBAL_POSITION_INT in a tlog, t = its clock - ``start_boot_s``."""
    log = mavutil().mavlink_connection(str(path))
    rows = []
    while True:
        msg = log.recv_match(type=["GLOBAL_POSITION_INT"])
        if msg is None:
            break
        if msg.lat or msg.lon:
            rows.append((msg.time_boot_ms / 1000.0 - start_boot_s, msg.lon / 1e7, msg.lat / 1e7,
                         msg.relative_alt / 1000.0))
    log.close()
    a = np.asarray(rows, dtype=float).reshape(-1, 4)
    keep = a[:, 0] >= 0
    a = a[keep]
    order = np.argsort(a[:, 0], kind="stable")
    return a[order, 0], a[order, 1:3], a[order, 3]


def read_flight(folder, geo: dict) -> tuple[dict, dict[str, Track]]:
    """``flight.json`` and every vehicle's track (from its start on).

    Raises
    ------
    ScenarioError
        No flight record, another format, a tlog missing (a vehicle whose start was called off
        before it has no track).
    """
    folder = Path(folder)
    try:
        record = json.loads((folder / "flight.json").read_text())
    except (OSError, ValueError) as exc:
        raise ScenarioError(f"--flown {folder}: no readable flight.json ({exc.__class__.__name__})") from None
    if not isinstance(record, dict) or record.get("format") != FLIGHT_FORMAT:
        raise ScenarioError(f"--flown {folder}/flight.json: not a swarmplan flight record ({FLIGHT_FORMAT})")
    vehicles = record.get("vehicles")
    if not isinstance(vehicles, list) or not vehicles:
        raise ScenarioError(f"--flown {folder}/flight.json: vehicles: must be a list of the vehicles flown")
    tracks = {}
    for k, v in enumerate(vehicles):
        ok = (isinstance(v, dict) and isinstance(v.get("id"), str) and isinstance(v.get("tlog"), str)
              and Path(v["tlog"]).name == v["tlog"] and v["tlog"] not in ("", ".", "..")
              and (v.get("start_boot_s") is None or isinstance(v["start_boot_s"], (int, float))))
        if not ok:
            raise ScenarioError(f"--flown {folder}/flight.json: vehicles[{k}]: must have an id, a tlog file name "
                                f"in the folder and start_boot_s (seconds or null), got {brief(v)}")
        if v.get("start_boot_s") is None:  # a start called off before it (its track: none)
            continue
        path = folder / v["tlog"]
        if not path.is_file():
            raise ScenarioError(f"--flown {folder}: {v['tlog']} is missing")
        t, lonlat, alt = read_tlog(path, float(v["start_boot_s"]))
        xy = from_geographic(lonlat, geo) if len(lonlat) else np.zeros((0, 2))
        tracks[v["id"]] = Track(v["id"], t, lonlat, np.asarray(xy, dtype=float), alt)
    return record, tracks


#: Progress along the route that counts as the departure, metres (a boat holding its start
#: with a tide and wind drifts a few metres).
DEPARTED_M = 10.0


def marks(route: Route) -> np.ndarray:
    """The distances along the route whose passing times are compared: the departure
    (:data:`DEPARTED_M`), then every route point after the start, metres."""
    along = route.along.copy()
    along[0] = min(DEPARTED_M, float(along[-1]))
    return along


def passing_times(track: Track, route: Route, reach_m: float = 2.0) -> np.ndarray:
    """When the track passes each of :func:`marks` (NaN: never), seconds.

    A route point counts as passed ``reach_m`` before it (the waypoint radius); between
    two fixes the time is interpolated on the progress along the route.
    """
    along_pts = marks(route)
    along_pts[1:] -= reach_m
    out = np.full(len(along_pts), np.nan)
    reached, t_prev, r_prev = 0.0, None, 0.0
    k = 0
    for t, p in zip(track.t, track.xy):
        a, _ = project(route.xy, p, reached)
        reached = max(reached, a)
        while k < len(along_pts) and reached >= along_pts[k]:
            target = along_pts[k]
            frac = 1.0 if t_prev is None or reached <= r_prev else (target - r_prev) / (reached - r_prev)
            out[k] = t if t_prev is None else t_prev + min(max(frac, 0.0), 1.0) * (t - t_prev)
            k += 1
        t_prev, r_prev = t, reached
    return out


def closest_approach(a: Track, b: Track, step_s: float = 0.5) -> tuple[float, float]:
    """(metres, mission time) of the closest approach of two tracks, horizontally, over their common time."""
    lo, hi = max(a.t[0], b.t[0]), min(a.t[-1], b.t[-1])
    if not len(a.t) or not len(b.t) or hi <= lo:
        return math.nan, math.nan
    ts = np.arange(lo, hi, step_s)
    pa = np.column_stack([np.interp(ts, a.t, a.xy[:, i]) for i in (0, 1)])
    pb = np.column_stack([np.interp(ts, b.t, b.xy[:, i]) for i in (0, 1)])
    d = np.hypot(*(pa - pb).T)
    k = int(np.argmin(d))
    return float(d[k]), float(ts[k])


def fence_clearance(track: Track, keep_in, keep_out) -> tuple[float, str]:
    """Least distance from the flown track to its exported fences (negative: breached), and which."""
    if len(track.xy) < 2:
        return math.nan, ""
    return min(fence_clearances(track.xy, keep_in, keep_out))


@dataclass(frozen=True)
class Comparison:
    """A flight against its plan.

    Attributes
    ----------
    waypoints : list of dict
        One row per vehicle and route point: ``id``, ``k`` (0 the start), ``planned_s``,
        ``model_s`` (the timing model), ``flown_s``, ``late_s`` (flown - planned),
        ``vs_model_s`` (flown - model), ``earliest_s``/``latest_s`` (the plan's envelope
        window there) and ``inside`` (flown within it).
    arrivals : dict
        id -> (planned, flown) arrival at the finish, seconds.
    pairs : list of dict
        ``a``, ``b``, ``flown_min_m`` and ``at_s``: the closest approach of the flown tracks
        of each pair of one domain, horizontally.
    fences : dict
        id -> (least clearance of the flown track from its exported fences, metres; which fence).
    """

    waypoints: list
    arrivals: dict
    pairs: list
    fences: dict

    def arrival_spread_s(self) -> tuple[float, float]:
        """(planned, flown) spread of the arrivals at the finish, seconds (NaN if one never arrived)."""
        planned = [p for p, _ in self.arrivals.values()]
        flown = [f for _, f in self.arrivals.values()]
        return float(np.ptp(planned)), float(np.ptp(flown)) if not np.isnan(flown).any() else math.nan


def compare(crafts, tracks: dict[str, Track], fences: dict, reach_m: float = 2.0) -> Comparison:
    """Compare the flown tracks with the crafts' routes (:class:`swarmplan.fly.session.Craft`).

    ``fences`` maps each id to its exported (keep_in, keep_out) in local metres.
    """
    rows, arrivals, clear = [], {}, {}
    for c in crafts:
        tr = tracks.get(c.id)
        planned = c.route.planned_time(marks(c.route))
        model = c.route.model_time(marks(c.route))
        earliest, latest = c.route.window(marks(c.route))
        flown = passing_times(tr, c.route, reach_m) if tr is not None and len(tr.t) else np.full(len(planned), np.nan)
        for k, (p, m, f, e, lt) in enumerate(zip(planned, model, flown, earliest, latest)):
            rows.append({"id": c.id, "k": k, "planned_s": float(p), "model_s": float(m), "flown_s": float(f),
                         "late_s": float(f - p), "vs_model_s": float(f - m), "earliest_s": float(e),
                         "latest_s": float(lt), "inside": bool(e <= f <= lt)})
        arrivals[c.id] = (float(planned[-1]), float(flown[-1]))
        if tr is not None and c.id in fences:
            clear[c.id] = fence_clearance(tr, *fences[c.id])
    pairs = []
    flown = [c for c in crafts if c.id in tracks and len(tracks[c.id].t)]
    for i, a in enumerate(flown):
        for b in flown[i + 1:]:
            if a.domain != b.domain:
                continue
            d, t = closest_approach(tracks[a.id], tracks[b.id])
            pairs.append({"a": a.id, "b": b.id, "flown_min_m": d, "at_s": t})
    return Comparison(rows, arrivals, pairs, clear)
