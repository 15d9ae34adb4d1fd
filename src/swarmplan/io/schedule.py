"""The schedule as missions fly it: waypoints with planned arrival times; CSV files.

:func:`mission_route` gives the waypoints an exported mission flies for one checked
vehicle (:class:`swarmplan.mission.Vehicle`, never a plan file's stated fields), and when
it reaches each of them: its path in polyline mode; in flyable mode its flown path (legs joined by turn arcs), the arcs kept as chords that
stay within :data:`ARC_TOLERANCES_M` of them. Times are seconds from the mission start
(the plan's t = 0): a vehicle waits at its start until ``departure_s``, then moves at
its constant speed, so it reaches a point ``s`` metres along its route at
``departure_s + travel_time_s * s / length`` (in a flow, at each leg's ground speed:
:meth:`swarmplan.mission.Vehicle.passing_times`).

CSV cells that hold text (ids, domain names) and start with ``=``, ``+``, ``-``,
``@``, a tab or a carriage return get a leading ``'``, so spreadsheets do not run them
as formulas.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from datetime import datetime, timedelta, timezone
from pathlib import Path

import numpy as np
from shapely.geometry import LineString

from swarmplan.errors import ScenarioError
from swarmplan.files import write_text_atomic

#: Column order of :func:`export_schedule_csv` (``departure_utc``, ``arrival_utc`` follow with a start time).
SCHEDULE_COLUMNS = ("id", "domain", "departure_s", "arrival_s", "travel_time_s", "length_m", "speed_mps",
                    "plan_feasible")
#: Column order of :func:`export_waypoints_csv`.
WAYPOINT_COLUMNS = ("id", "seq", "x_m", "y_m", "lon", "lat", "alt_m", "arrival_s", "arrival_utc",
                    "earliest_s", "latest_s", "earliest_utc", "latest_utc", "plan_feasible")
#: Largest distance between a turn arc and the chords a flyable mission flies instead, metres
#: (the exporter tries them in turn until the chords keep the route's margin from the fences).
ARC_TOLERANCES_M = (0.5, 0.1, 0.02, 0.005)
_FORMULA_START = ("=", "+", "-", "@", "\t", "\r")


def safe_cell(value):
    """A CSV cell: text that a spreadsheet would read as a formula gets a leading ``'``."""
    if isinstance(value, str) and value.startswith(_FORMULA_START):
        return "'" + value
    return "" if value is None else value


def parse_start_time(text: str | None) -> datetime | None:
    """``--start-time``: ISO 8601 with a time zone (``2025-03-01T09:30:00Z``), as UTC."""
    if text is None:
        return None
    try:
        when = datetime.fromisoformat(str(text).strip())
    except ValueError:
        when = None
    if when is None or when.tzinfo is None:
        raise ScenarioError(f"--start-time: {str(text)[:40]!r} is not an ISO 8601 time with a time zone "
                            "(e.g. 2025-03-01T09:30:00Z)")
    try:
        return when.astimezone(timezone.utc)
    except OverflowError:  # 0001-01-01T00:00+01:00 is in the year 0 in UTC
        raise ScenarioError(f"--start-time: {str(text)[:40]!r} is outside the years 1 to 9999 in UTC") from None


def later(start: datetime, seconds: float, step: timedelta = timedelta(microseconds=1), *,
          up: bool = False) -> datetime:
    """``start + seconds`` rounded to the nearest ``step`` (half up; ``up``: the next
    ``step`` at or after it), a UTC time.

    ``step`` divides a second (a millisecond for the written times, a second for
    ArduPilot's time-of-day delay, rounded up: a departure may be late, never early).

    Raises
    ------
    ScenarioError
        The time is past the year 9999 (or ``seconds`` is not finite): one line naming
        ``--start-time``.
    """
    try:
        when = start + timedelta(seconds=float(seconds))
        unit = step // timedelta(microseconds=1)
        rest = when.microsecond % unit
        return when - timedelta(microseconds=rest) + (step if (rest > 0 if up else 2 * rest >= unit) else timedelta(0))
    except (OverflowError, ValueError):
        raise ScenarioError(f"--start-time: {start.isoformat()} plus {float(seconds):.6g} s of the mission is "
                            "past the year 9999; give an earlier start") from None


def utc(start: datetime | None, seconds: float) -> str:
    """``start + seconds`` as ISO 8601 UTC, rounded to the millisecond; '' without a start."""
    if start is None:
        return ""
    return later(start, seconds, timedelta(milliseconds=1)).isoformat(timespec="milliseconds").replace("+00:00", "Z")


def checked_lonlat(lonlat, field: str) -> np.ndarray:
    """Lon/lat points, shape (n, 2), refused unless finite, lon in [-180, 180] and lat in [-90, 90]."""
    try:
        pts = np.asarray(lonlat, dtype=float).reshape(-1, 2)
    except (TypeError, ValueError):
        raise ScenarioError(f"{field}: must be a list of [lon, lat] numbers") from None
    bad = ~(np.isfinite(pts).all(axis=1) & (np.abs(pts[:, 0]) <= 180.0) & (np.abs(pts[:, 1]) <= 90.0))
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        lon, lat = pts[k]
        raise ScenarioError(f"{field}[{k}]: [{lon:.6g}, {lat:.6g}] is not a longitude in [-180, 180] "
                            "and a latitude in [-90, 90]")
    return pts


@dataclass
class MissionRoute:
    """The waypoints one vehicle's mission flies.

    Attributes
    ----------
    xy : array (k, 2)
        Waypoints in local metres, start first, finish last.
    lonlat : array (k, 2) or None
        The same in WGS84 degrees (None for a local-plane export).
    arrival_s : array (k,)
        Planned arrival at each, seconds from the mission start (``arrival_s[0]`` is the departure).
    departure_s, speed_mps : float
        ``speed_mps`` through the medium (water, air), what the autopilot is told to hold
    pace : (fast, slow) or None
        In a flow, the envelope's bounds on how much faster and slower than planned the
        vehicle passes its waypoints (:attr:`swarmplan.mission.Vehicle.envelope_pace`)
    """

    xy: np.ndarray
    lonlat: np.ndarray | None
    arrival_s: np.ndarray
    departure_s: float
    speed_mps: float
    pace: tuple | None = None
    ground_mps: np.ndarray | None = None

    def leg_ground_speeds(self) -> np.ndarray | None:
        """(k - 1,) m/s, the planned ground speed of each leg (distance over planned
        time) in a flow; None in still air and water (``speed_mps`` throughout)."""
        return self.ground_mps


def _subset_index(dense: np.ndarray, kept: np.ndarray) -> np.ndarray:
    """Indices into ``dense`` of the points ``kept`` (a subsequence of it, as simplify keeps)."""
    idx, start = [], 0
    for p in kept:
        hit = np.flatnonzero((dense[start:] == p).all(axis=1))
        idx.append(start + int(hit[0]))
        start = idx[-1]
    return np.asarray(idx)


def _cumulative(xy: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])


def mission_route(vehicle, constraint_mode: str = "polyline", *, geo: dict | None = None,
                  tolerance_m: float = ARC_TOLERANCES_M[0]) -> MissionRoute:
    """Waypoints and planned arrival times of one checked vehicle.

    Parameters
    ----------
    vehicle : swarmplan.mission.Vehicle
        Its checked path, speed and schedule (never a plan file's stated fields).
    constraint_mode : str
        ``"polyline"`` (the path's corners are the waypoints) or ``"flyable"`` (the
        flown path, arcs as chords within ``tolerance_m`` of them).
    geo : dict, optional
        The ``geo`` block (``local_crs``) of a lon/lat export. An autopilot flies a leg
        straight in lon/lat, which bows away from the checked leg on the local plane
        (1.4 m for 10 km east-west at 35 degrees): long legs get points in between, so
        the lon/lat legs stay within ``tolerance_m`` of the checked ones
        (:func:`swarmplan.io.geo.follow_edges`; their times interpolated along the leg,
        their ground speed the leg's).
    tolerance_m : float
        Largest distance between the checked path and what the mission flies, metres:
        flyable mode's chords of its arcs, and a lon/lat leg's bow.
    """
    dense = vehicle.checked_path
    times = vehicle.passing_times()
    if len(dense) < 2:  # a vehicle that does not move: its start and finish, as the plan file holds it
        dense, times = np.repeat(dense[:1], 2, axis=0), np.repeat(times[:1], 2)
    if constraint_mode == "flyable":
        kept = np.asarray(LineString(dense).simplify(tolerance_m, preserve_topology=False).coords)
        idx = _subset_index(dense, kept)
    else:
        idx = np.arange(len(dense))
    xy, arrival = dense[idx], times[idx]
    ground = None
    if getattr(vehicle, "leg_times_s", None) is not None:
        # Each leg's ground speed to hold: distance over time at cruise (the timing model's
        # starts, corners and stop are the autopilot's own: told the schedule's average
        # speed of a leg, a boat made those losses on top, 1-3 % late per leg on SITL).
        cruise = getattr(vehicle, "cruise_times_s", None)
        along = _cumulative(dense)[idx]
        took = np.diff(arrival if cruise is None else np.asarray(cruise, dtype=float)[idx])
        ground = np.divide(np.diff(along), took, out=np.full(len(took), float(vehicle.speed_mps)), where=took > 0)
    lonlat = None
    if geo is not None:
        from swarmplan.io.geo import WGS84, follow_edges, to_geographic

        where = f"platforms[{vehicle.id}] route (as lon/lat)"
        xy, lonlat, at = follow_edges(xy, checked_lonlat(to_geographic(xy, geo), where), geo["local_crs"], WGS84,
                                      straight="local", closed=False, tol=tolerance_m)
        lonlat = checked_lonlat(lonlat, where)
        arrival = np.interp(at, np.arange(len(arrival)), arrival)
        if ground is not None:
            ground = ground[np.floor(at[:-1]).astype(int)]  # each piece on its leg
    return MissionRoute(xy=xy, lonlat=lonlat, arrival_s=arrival, departure_s=vehicle.departure_s,
                        speed_mps=vehicle.speed_mps, pace=getattr(vehicle, "envelope_pace", None), ground_mps=ground)


def _csv(rows) -> str:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    for row in rows:
        writer.writerow([safe_cell(v) for v in row])
    return buf.getvalue()


def export_schedule_csv(mission, path, *, start_time: datetime | None = None) -> Path:
    """Write the departure schedule of a checked mission.

    Parameters
    ----------
    mission : swarmplan.mission.Mission
    path : str or Path
        Output CSV file; written atomically.
    start_time : datetime, optional
        UTC of the mission start; adds ``departure_utc`` and ``arrival_utc``.

    Returns
    -------
    Path
        ``path``. Columns :data:`SCHEDULE_COLUMNS`: id, domain, departure_s, arrival_s,
        travel_time_s, length_m, speed_mps (seconds from mission start, metres, m/s),
        ``plan_feasible`` (``true``, or ``false`` for a plan exported although it is
        not feasible); rows in scenario order.
    """
    columns = SCHEDULE_COLUMNS + (("departure_utc", "arrival_utc") if start_time else ())
    rows = [columns]
    for v in mission.vehicles:
        row = {"id": v.id, "domain": v.domain, "departure_s": v.departure_s, "arrival_s": v.arrival_s,
               "travel_time_s": v.travel_time_s, "length_m": v.length_m, "speed_mps": v.speed_mps,
               "plan_feasible": "true" if mission.feasible else "false"}
        if start_time:
            row["departure_utc"] = utc(start_time, v.departure_s)
            row["arrival_utc"] = utc(start_time, v.arrival_s)
        rows.append([row.get(c) for c in columns])
    return write_text_atomic(path, _csv(rows))


def envelope_times(route: MissionRoute, tolerance: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """Earliest and latest passing time of each waypoint under an execution envelope.

    A vehicle that leaves up to ``delay_s`` late and holds a speed within ``speed_pct``
    of its planned one passes a waypoint it is planned to pass ``t`` seconds after its
    departure ``t0`` no sooner than ``t0 + t / (1 + s)`` and no later than
    ``t0 + delay_s + t / (1 - s)`` (``s = speed_pct / 100``); in a flow ``1 +- s`` are
    the route's ``pace`` (the envelope's bounds over its legs' ground speeds).

    Returns
    -------
    earliest, latest : arrays like ``route.arrival_s``, seconds from mission start
    """
    delay, pct = tolerance
    s = pct / 100.0
    after = np.asarray(route.arrival_s, dtype=float) - route.departure_s
    fast, slow = route.pace if route.pace is not None else (1.0 + s, 1.0 - s)
    return route.departure_s + after / fast, route.departure_s + delay + after / slow


def export_waypoints_csv(routes: list[tuple[str, MissionRoute, float]], path, *,
                         start_time: datetime | None = None, tolerance: tuple[float, float] = (0.0, 0.0),
                         feasible: bool = True) -> Path:
    """Write every mission waypoint with its planned arrival time.

    Parameters
    ----------
    routes : list of (id, MissionRoute, altitude_m)
    path : str or Path
        Output CSV; written atomically.
    start_time : datetime, optional
        UTC of the mission start (fills the ``*_utc`` columns).
    tolerance : (delay_s, speed_pct), the plan's execution envelope
    feasible : the plan's verdict as checked (``plan_feasible`` on every row)

    Returns
    -------
    Path
        ``path``. Columns :data:`WAYPOINT_COLUMNS`: ``seq`` counts a vehicle's waypoints
        from 0 (its start), ``x_m``/``y_m`` local metres, ``lon``/``lat`` degrees (empty
        without geographic coordinates), ``arrival_s`` seconds from mission start as
        planned, ``earliest_s``/``latest_s`` the window in which the vehicle passes there
        anywhere inside the envelope (:func:`envelope_times`), ``plan_feasible`` ``true``,
        or ``false`` for a plan exported although it is not feasible.
    """
    rows = [WAYPOINT_COLUMNS]
    for pid, route, alt in routes:
        earliest, latest = envelope_times(route, tolerance)
        for k, (x, y) in enumerate(route.xy):
            lon, lat = (route.lonlat[k] if route.lonlat is not None else (None, None))
            t, t0, t1 = float(route.arrival_s[k]), float(earliest[k]), float(latest[k])
            rows.append([pid, k, round(float(x), 3), round(float(y), 3),
                         None if lon is None else round(float(lon), 9), None if lat is None else round(float(lat), 9),
                         alt, round(t, 3), utc(start_time, t) or None, round(t0, 3), round(t1, 3),
                         utc(start_time, t0) or None, utc(start_time, t1) or None,
                         "true" if feasible else "false"])
    return write_text_atomic(path, _csv(rows))


def export_schedule_files(mission, out_dir, *, geo: dict | None = None,
                          start_time: datetime | None = None, routes: dict | None = None) -> list[Path]:
    """Write ``schedule.csv`` (per vehicle) and ``waypoints.csv`` (per mission waypoint).

    Parameters
    ----------
    mission : swarmplan.mission.Mission
        The checked mission (kinds, altitudes, paths, schedule).
    out_dir : str or Path
    geo : dict, optional
        ``geo`` block for the lon/lat columns.
    start_time : datetime, optional
        UTC of the plan's t = 0 (adds the UTC columns).
    routes : dict, optional
        id -> :class:`MissionRoute` the missions fly (default: :func:`mission_route`).
    """
    rows = []
    for v in mission.vehicles:
        route = (routes or {}).get(v.id) or mission_route(v, mission.constraint_mode, geo=geo)
        rows.append((v.id, route, v.altitude_m))
    out_dir = Path(out_dir)
    return [export_schedule_csv(mission, out_dir / "schedule.csv", start_time=start_time),
            export_waypoints_csv(rows, out_dir / "waypoints.csv", start_time=start_time,
                                 tolerance=mission.tolerance, feasible=mission.feasible)]
