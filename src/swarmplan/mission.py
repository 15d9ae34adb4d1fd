"""The checked mission: what every vehicle flies, when, and how close it comes to a limit.

A :class:`Checker` (the scenario and the check's settings: time check, constraint
mode, penalty) turns a candidate, the paths of a plan, into a :class:`Mission`, once.
Everything downstream reads the Mission instead of re-deriving the rules from dicts:
the plan file (:func:`swarmplan.plan.build_plan`), the exporters (QGroundControl,
GeoJSON, KML, CSV) and the report.  Per vehicle it holds its domain kind, its altitude
(0 for surface vehicles, decided here only), its vehicle type, its paths as checked
(the polyline, or the flown path in flyable mode), its schedule (departure, travel
time, arrival, the passing time at every point of its checked path) and its verdict;
per pair the limits as checked (:class:`~swarmplan.limits.PairLimits`, one encoding of
"no limit") with the closest approach and largest distance.

The execution envelope (a vehicle may leave up to ``delay_s`` late and move up to
``speed_pct`` % off its speed) is :attr:`Mission.tolerance`; :meth:`Vehicle.passing_times`
is where the earliest and latest passing times belong.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
import shapely

from .constraints import KEEP_IN, checked_paths, checked_times, flown_arrays, flown_paths, hold_drifts
from .limits import PairLimits
from .problem import CONSTRAINTS, Evaluation, Problem
from .scenario import VEHICLE_TYPES, Scenario
from .timeline import departures, positions_at, positions_passing

#: The envelope of a plan made without one: no delay, no speed error (seconds, percent).
NO_TOLERANCE = (0.0, 0.0)


@dataclass(frozen=True)
class Vehicle:
    """One vehicle of a checked mission.

    Attributes
    ----------
    id, domain : str
    kind : ``"surface"`` or ``"air"``, its domain's kind
    altitude_m : metres above ground: 0 for a surface vehicle, its layer in a layered
        domain, else its domain's ``altitude_m`` (:meth:`Scenario.altitudes`)
    vehicle_type : ``boat``/``rover`` (surface), ``plane``/``copter``/``vtol`` (air)
    speed_mps : m/s through its medium
    path : (n_i + 2, 2) metres, start, free waypoints, finish (the polyline)
    flown_path : (m, 2) metres, the legs joined by turn arcs (sampled)
    checked_path : (k, 2) metres, what was checked and scheduled: ``flown_path`` in
        flyable mode, else ``path``
    length_m : metres of ``checked_path`` as the kernels measured it
    travel_time_s, departure_s, arrival_s : seconds from the mission's t = 0
    hold_s : seconds it arrives after the common arrival of eq. 14 (within the scenario's
        ``arrival_window_s``; 0 without one)
    constraints : {constraint: holds}, violations : {constraint: metres}
    polyline_length_m, flown_length_m : metres
    turns_fit : the turn arcs fit on the legs
    flow : (2,) m/s, the steady flow it moves in (east, north); zero in still air and water
    leg_times_s : (k,) seconds after departure at which it passes each point of
        ``checked_path`` at its ground speed per leg; None in still air and water
        (constant speed: in proportion to the distance)
    unflyable_m : metres of its path it cannot fly in the flow (within the envelope's
        speed band)
    drift_m : (at its start, at its finish) metres it may drift while it waits there,
        where the flow is stronger than it (at the slow end of the envelope's speed band);
        (0, 0) when it holds station (also counted under turning)
    flown_time_s : seconds to fly ``flown_path`` at its ground speeds in a flow (None in
        still air and water: ``flown_length_m / speed_mps``)
    envelope_pace : (fast, slow) in a flow: inside the envelope it covers its planned
        passing times between ``1 / fast`` and ``1 / slow`` times as fast as planned
        (:func:`~swarmplan.timeline.leg_times_into`); None in still air and water
        (``1 +- speed_pct / 100``)
    cruise_times_s : (k,) like ``leg_times_s`` but at each leg's cruising ground speed,
        without the timing model's starts, corners and stop (what an autopilot is told to
        hold: it makes those itself); None where ``leg_times_s`` has none of them
    """

    id: str
    domain: str
    kind: str
    altitude_m: float
    vehicle_type: str
    speed_mps: float
    path: np.ndarray
    flown_path: np.ndarray
    checked_path: np.ndarray
    length_m: float
    travel_time_s: float
    departure_s: float
    arrival_s: float
    constraints: dict
    violations: dict
    polyline_length_m: float
    flown_length_m: float
    turns_fit: bool
    flow: tuple = (0.0, 0.0)
    leg_times_s: np.ndarray | None = None
    unflyable_m: float = 0.0
    envelope_pace: tuple | None = None
    flown_time_s: float | None = None
    cruise_times_s: np.ndarray | None = None
    hold_s: float = 0.0
    drift_m: tuple = (0.0, 0.0)

    @property
    def surface(self) -> bool:
        """True for a boat or rover."""
        return self.kind == "surface"

    @property
    def holds(self) -> bool:
        """True when every constraint of this vehicle holds."""
        return all(self.constraints.values())

    def passing_times(self) -> np.ndarray:
        """When the vehicle passes each point of :attr:`checked_path`, nominally.

        Returns
        -------
        (k,) seconds from t = 0: ``departure_s`` at the start, ``arrival_s`` at the
        finish, in between in proportion to the distance along the path (constant speed),
        or in a flow at each leg's ground speed.
        """
        if self.leg_times_s is not None:
            return self.departure_s + np.asarray(self.leg_times_s, dtype=float)
        along = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(self.checked_path, axis=0).T))])
        total = float(along[-1])
        if total <= 0.0:
            return np.full(len(along), self.departure_s)
        return self.departure_s + self.travel_time_s * along / total


@dataclass(frozen=True)
class Mission:
    """A plan as checked: its vehicles, its pairs, its verdict.

    Attributes
    ----------
    scenario : Scenario, with the plan's waypoint counts
    vehicles : tuple of Vehicle, in scenario order
    limits : PairLimits, the pair limits as checked (tightened in flyable mode)
    min_distance_m, min_time_s, max_distance_m, max_time_s : (P,) each pair's closest
        approach and largest distance (metres) and when (seconds)
    pair_collision, pair_link : (P,) violation per pair, metres
    feasible : every constraint of every vehicle holds
    att_s, fitness, violation_total, mission_time_s : as in the plan file
    time_check, penalty, constraint_mode : the check's settings
    failures : plan-file failure entries (what fails, where, by how much)
    tolerance : (delay_s, speed_pct), the execution envelope the check applies
    fence_margins_m : the fence margins checked, the scenario's
        (``{domain: {"keep_in": m, "keep_out": [m, ...]}}``)
    planned_fence_margins_m : those a plan file says it was made with (None: the same)
    disagreements : what a plan file stated that the check recomputed otherwise,
        one line each (empty for a fresh plan; see :func:`swarmplan.planner.checked_mission`)
    """

    scenario: Scenario
    vehicles: tuple
    limits: PairLimits
    min_distance_m: np.ndarray
    min_time_s: np.ndarray
    max_distance_m: np.ndarray
    max_time_s: np.ndarray
    pair_collision: np.ndarray
    pair_link: np.ndarray
    feasible: bool
    att_s: float
    fitness: float
    violation_total: float
    mission_time_s: float
    time_check: str
    penalty: str
    constraint_mode: str
    failures: list = field(default_factory=list)
    tolerance: tuple = NO_TOLERANCE
    fence_margins_m: dict | None = None
    planned_fence_margins_m: dict | None = None
    disagreements: tuple = ()

    @property
    def name(self) -> str:
        return self.scenario.name

    @property
    def geo(self) -> dict | None:
        """The scenario's ``geo`` block (``crs``, ``local_crs``), None on a local plane."""
        return dict(self.scenario.geo) if self.scenario.geo else None

    @property
    def ids(self) -> list[str]:
        return [v.id for v in self.vehicles]

    def vehicle(self, vehicle_id: str) -> Vehicle:
        """The vehicle with this id (KeyError if none)."""
        for v in self.vehicles:
            if v.id == vehicle_id:
                return v
        raise KeyError(vehicle_id)

    def margins(self) -> tuple[np.ndarray, np.ndarray]:
        """(separation margin, range margin), each (P,) metres (:meth:`PairLimits.margins`)."""
        return self.limits.margins(self.min_distance_m, self.max_distance_m)

    def passing_times(self) -> list[np.ndarray]:
        """:meth:`Vehicle.passing_times` of every vehicle, in scenario order."""
        return [v.passing_times() for v in self.vehicles]

    def warning(self) -> str | None:
        """One line for every output of an infeasible mission (None when feasible)."""
        if self.feasible:
            return None
        first = self.failures[0]["message"] if self.failures else "a constraint fails"
        return f"NOT FEASIBLE as checked ({len(self.failures)} failures; first: {first}): do not fly it as is"


class Checker:
    """The one judge of plans for a scenario: its limits, its margins, its missions.

    Parameters
    ----------
    scenario : Scenario
    time_check, penalty, penalty_M, constraint_mode : as :class:`~swarmplan.problem.Problem`
        takes them; the limits are applied exactly (no clearance)
    tolerance : (delay_s, speed_pct), the execution envelope (default none)
    problem : Problem, optional; the problem to judge with (its settings win)
    """

    def __init__(self, scenario: Scenario, *, time_check: str = "continuous", penalty: str = "feasibility",
                 penalty_M: float | None = None, constraint_mode: str = "polyline",
                 tolerance: tuple = NO_TOLERANCE, problem: Problem | None = None):
        self.problem = problem if problem is not None else Problem(
            scenario, time_check=time_check, penalty=penalty, penalty_M=penalty_M, constraint_mode=constraint_mode,
            tolerance=tolerance)
        self.scenario = self.problem.scenario
        self.tolerance = self.problem.tolerance  # the problem's kernels check it

    @classmethod
    def of(cls, problem: Problem) -> "Checker":
        """The checker of an existing problem (its settings and its limits)."""
        return cls(problem.scenario, problem=problem)

    @property
    def limits(self) -> PairLimits:
        """The pair limits as checked."""
        return self.problem.limits

    def margins(self, dmin: np.ndarray, dmax: np.ndarray, pairs=slice(None)) -> tuple[np.ndarray, np.ndarray]:
        """(separation margin, range margin) of pairs at these distances (:meth:`PairLimits.margins`)."""
        return self.limits.margins(dmin, dmax, pairs)

    def violations(self, dmin: np.ndarray, dmax: np.ndarray, pairs=slice(None)) -> tuple[np.ndarray, np.ndarray]:
        """(collision, link) violation of pairs at these distances (:meth:`PairLimits.violations`)."""
        return self.limits.violations(dmin, dmax, pairs)

    def mission(self, x: np.ndarray) -> Mission:
        """Evaluate one candidate exactly and describe it completely.

        Parameters
        ----------
        x : (D,) the candidate (free waypoints, metres)
        """
        problem, sc = self.problem, self.scenario
        x = np.asarray(x, dtype=float)
        ev: Evaluation = problem.evaluate(x[None, :], exact=True)
        raw = ev.raw
        paths = problem.decode(x)
        flown, flown_len, misfit = flown_paths(problem.tables, x)
        flown = [np.asarray(f, dtype=float) for f in flown]
        travel = ev.travel_time[0]
        holds = problem.holds(x)
        depart = departures(travel, holds)  # eq. 14, each arrival its hold later
        arrive = float(travel.max(initial=0.0)) + holds
        t_end = float(arrive.max(initial=0.0))
        legs = [None] * len(sc.platforms)
        cruise = [None] * len(sc.platforms)
        unflyable = np.zeros(len(sc.platforms))
        drift = np.zeros((len(sc.platforms), 2))
        fast = slow = flown_t = [None] * len(sc.platforms)
        if problem.tables.flowing:
            pts, cum, off = checked_paths(problem.tables, x)
            times, unflyable, fast, slow = checked_times(problem.tables, pts, cum, off, holds)
            legs = [times[off[k]:off[k + 1]].copy() for k in range(len(sc.platforms))]
            if problem.tables.dyn.any():  # the timing model: and without it, to cruise on
                still = checked_times(problem.tables._replace(dyn=np.zeros_like(problem.tables.dyn)), pts, cum,
                                      off, holds)[0]
                cruise = [still[off[k]:off[k + 1]].copy() for k in range(len(sc.platforms))]
            fp, fc, fo = flown_arrays(problem.tables, x)
            flown_t = checked_times(problem.tables, fp, fc, fo, holds)[0][fo[1:] - 1]
            drift = hold_drifts(problem.tables, travel, holds, fast, slow)
        vehicles = []
        altitudes = sc.altitudes()
        for k, (p, path) in enumerate(zip(sc.platforms, paths)):
            v = ev.violation[0, k]
            kind = sc.domains[p.domain].kind
            vehicles.append(Vehicle(
                id=p.id, domain=p.domain, kind=kind,
                altitude_m=float(altitudes[k]),
                vehicle_type=p.vehicle_type or VEHICLE_TYPES[kind][0],
                speed_mps=p.speed_mps, path=path, flown_path=flown[k],
                checked_path=flown[k] if problem.flyable else path,
                length_m=float(raw.length[0, k]), travel_time_s=float(travel[k]), departure_s=float(depart[k]),
                arrival_s=float(arrive[k]), hold_s=float(holds[k]),
                constraints={c: bool(v[n] <= 0.0) for n, c in enumerate(CONSTRAINTS)},
                violations={c: float(v[n]) for n, c in enumerate(CONSTRAINTS)},
                polyline_length_m=float(np.hypot(*np.diff(path, axis=0).T).sum()),
                flown_length_m=float(flown_len[k]), turns_fit=bool(misfit[k] <= 0.0),
                flow=tuple(float(w) for w in problem.tables.flow[k]), leg_times_s=legs[k],
                unflyable_m=float(unflyable[k]), drift_m=(float(drift[k, 0]), float(drift[k, 1])),
                envelope_pace=None if legs[k] is None else (float(fast[k]), float(slow[k])),
                flown_time_s=None if legs[k] is None else float(flown_t[k]), cruise_times_s=cruise[k]))
        return Mission(
            scenario=sc, vehicles=tuple(vehicles), limits=self.limits,
            min_distance_m=raw.dmin[0].copy(), min_time_s=raw.tmin[0].copy(),
            max_distance_m=raw.dmax[0].copy(), max_time_s=raw.tmax[0].copy(),
            pair_collision=ev.pair_collision[0].copy(), pair_link=ev.pair_link[0].copy(),
            feasible=bool(ev.feasible[0]), att_s=float(ev.att[0]), fitness=float(ev.fitness[0]),
            violation_total=float(ev.total[0]), mission_time_s=t_end, time_check=problem.time_check,
            penalty=problem.penalty, constraint_mode=problem.constraint_mode,
            failures=_failures(problem, ev, paths, flown, depart, vehicles), tolerance=self.tolerance,
            fence_margins_m=sc.fence_margins())

    def held_envelope(self, x: np.ndarray, within: tuple[float, float] | None = None
                      ) -> tuple[tuple[float, float], tuple[float, float]] | None:
        """The largest execution envelopes inside ``within`` that candidate ``x`` holds.

        Envelopes are nested (a smaller delay or speed band allows fewer timings), so a
        bisection on the exact check finds where one stops holding, to
        :data:`HELD_SPEED_STEP_PCT` and :data:`HELD_DELAY_STEP_S`.  Two answers, one per
        way of giving in: keeping the delay of ``within`` (default: the checker's
        envelope), the widest speed band; keeping its speed band, the longest delay.
        Where keeping one fails even when the other is 0, the other alone is reduced
        (the largest delay with no speed error, or the widest band with no delay).

        Returns
        -------
        ((delay_s, speed_pct) at the asked delay, (delay_s, speed_pct) at the asked band),
        both ``within`` when that holds; None when ``x`` fails as scheduled (no envelope
        helps: a fence, a turn, or a pair without any timing error).
        """
        x = np.asarray(x, dtype=float)
        delay, pct = (float(v) for v in (self.tolerance if within is None else within))

        def holds(d: float, s: float) -> bool:
            return bool(self.problem.with_tolerance((d, s)).evaluate(x[None, :], exact=True).feasible[0])

        def largest(at, top: float, step: float) -> tuple[float, float]:
            lo, hi = 0.0, top  # holds at(lo), fails at(hi)
            while hi - lo > step:
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if holds(*at(mid)) else (lo, mid)
            return at(math.floor(lo / step) * step)  # a round value below lo: it holds too

        if holds(delay, pct):
            return (delay, pct), (delay, pct)
        if not holds(0.0, 0.0):
            return None
        band = (largest(lambda v: (delay, v), pct, HELD_SPEED_STEP_PCT) if holds(delay, 0.0) else
                largest(lambda v: (v, 0.0), delay, HELD_DELAY_STEP_S))
        late = (largest(lambda v: (v, pct), delay, HELD_DELAY_STEP_S) if holds(0.0, pct) else
                largest(lambda v: (0.0, v), pct, HELD_SPEED_STEP_PCT))
        return band, late


#: Resolution of :meth:`Checker.held_envelope`: percentage points of speed, seconds of delay.
HELD_SPEED_STEP_PCT = 0.01
HELD_DELAY_STEP_S = 0.1


def with_failures_first(mission: Mission, first: list[dict], feasible: bool | None = None) -> Mission:
    """The mission with ``first`` (structural failures) said before its own failures,
    without saying a pair's failure twice (the check's own is kept when it is worse: a
    pair too close at its starts may meet closer still on the way)."""
    def key(f):  # a vehicle's station keeping is said apart from its other turning failures
        return f["constraint"], tuple(f["platforms"]), bool(f.get("station"))

    said: dict = {}  # each key's structural failures (a pair's start and finish)
    for f in first:
        said.setdefault(key(f), []).append(f)

    def worse(f, given) -> bool:  # the check's own failure of a pair is worse than every structural one
        if "distance_m" not in f or any("distance_m" not in g for g in given):
            return False
        if f["constraint"] == "collision":  # closer elsewhere than at the ends
            return f["distance_m"] < min(g["distance_m"] for g in given) - 1e-9
        return f["constraint"] == "communication" and f["distance_m"] > max(g["distance_m"] for g in given) + 1e-9

    rest = [f for f in mission.failures if key(f) not in said or worse(f, said[key(f)])]
    return dataclasses.replace(mission, failures=first + rest,
                               feasible=mission.feasible if feasible is None else feasible)


def format_against(value: float, limit: float) -> tuple[str, str]:
    """Both numbers with one decimal, or as many more as it takes for them to differ
    (a pair 99.996 m apart against 100 m must not read "100.0 m, need >= 100 m")."""
    for digits in range(1, 7):
        a, b = f"{value:.{digits}f}", f"{limit:.{digits}f}"
        if a != b:
            return a, b.rstrip("0").rstrip(".") if digits == 1 else b
    return f"{value:.6g}", f"{limit:.6g}"


def _point_name(k: int, m: int) -> str:
    if k == 0:
        return "start"
    if k == m - 1:
        return "finish"
    return f"waypoint {k}"


def _fence_point(problem: Problem, k: int, checked: np.ndarray, seg: int, fence: int) -> list[float]:
    """Middle of the part of segment ``seg`` of the checked path that breaks ``fence``
    (the segment's middle when that part is a single point), metres."""
    p = problem.scenario.platforms[k]
    dom = problem.scenario.domains[p.domain]
    seg = min(max(seg, 0), len(checked) - 2)
    line = shapely.LineString(checked[seg:seg + 2])
    area = dom.keep_in.shape() if fence == KEEP_IN else dom.keep_out[fence].shape()
    bad = line.difference(area) if fence == KEEP_IN else line.intersection(area)
    parts = [g for g in getattr(bad, "geoms", [bad]) if isinstance(g, shapely.LineString) and g.length > 0]
    if not parts:
        return checked[seg:seg + 2].mean(axis=0).tolist()
    pt = max(parts, key=lambda g: g.length).interpolate(0.5, normalized=True)
    return [pt.x, pt.y]


def _leg_near(path: np.ndarray, point) -> int:
    """The leg of ``path`` (k, 2) nearest to ``point``: its first point's index."""
    a, b = path[:-1], path[1:]
    d = b - a
    t = np.clip(np.einsum("ij,ij->i", np.asarray(point) - a, d) / np.maximum(np.einsum("ij,ij->i", d, d), 1e-300),
                0.0, 1.0)
    return int(np.argmin(np.hypot(*(a + t[:, None] * d - point).T))) if len(d) else 0


def envelope_text(tolerance: tuple[float, float]) -> str:
    """`` within the envelope (departing up to 10 s late, speed +-5 %)``, or "" for none."""
    delay, pct = tolerance
    if (delay, pct) == (0.0, 0.0):
        return ""
    return f" within the envelope (departing up to {delay:g} s late, speed +-{pct:g} %)"


def _stretch(v: Vehicle, path: np.ndarray, t: float, tolerance: tuple[float, float]) -> np.ndarray:
    """(k, 2) metres: the stretch of its checked ``path`` a vehicle can occupy at time ``t``
    inside the envelope (departing up to ``delay_s`` late, at its planned pace times
    ``envelope_pace`` or ``1 +- speed_pct / 100``), as the pair kernels bound it."""
    delay, pct = tolerance
    tau = v.passing_times() - v.departure_s  # its nominal time coordinate, s
    fast, slow = v.envelope_pace if v.envelope_pace is not None else (1.0 + pct / 100.0, 1.0 - pct / 100.0)
    lo = float(np.clip(slow * (t - v.departure_s - delay), 0.0, tau[-1]))
    hi = float(np.clip(fast * (t - v.departure_s), lo, tau[-1]))
    ends = positions_passing(path, tau, [lo, hi])
    return np.vstack([ends[:1], path[(tau > lo) & (tau < hi)], ends[1:]])


def _geometry(points: np.ndarray):
    """A polyline's points as a shapely geometry (a point when they coincide)."""
    return shapely.Point(points[0]) if not np.ptp(points, axis=0).any() else shapely.LineString(points)


def _failures(problem: Problem, ev: Evaluation, paths: list[np.ndarray], flown: list[np.ndarray],
              depart: np.ndarray, vehicles: list[Vehicle]) -> list[dict]:
    """One entry per failed check, saying what failed, where and by how much.

    ``where_m`` lists the points (local metres) where the failure happens: the middle of
    the worst fence-breaking stretch, the waypoint of a tight turn, or both platforms'
    positions at the moment of a pair failure.
    """
    sc = problem.scenario
    raw = ev.raw
    lim = problem.limits
    checked = flown if problem.flyable else paths  # what the kernels measured
    speeds = [p.speed_mps for p in sc.platforms]
    envelope = envelope_text(problem.tolerance)
    can = "can come" if envelope else "are"

    def at(i: int, t: float) -> list[float]:
        if vehicles[i].leg_times_s is not None:
            return positions_passing(checked[i], vehicles[i].passing_times(), [t])[0].tolist()
        return positions_at(checked[i], speeds[i], float(depart[i]), [t])[0].tolist()

    def extreme(i: int, j: int, t: float, far: bool) -> list[list[float]]:
        """Where the two are at ``t``: as scheduled, or under an envelope the closest
        (``far``: farthest) points of the stretches each can occupy then."""
        timed = problem.tables.dyn[i].any() or problem.tables.dyn[j].any()
        if not envelope or timed:  # dynamics: the kernels' held time coordinate, not this one's
            return [at(i, t), at(j, t)]
        a, b = (_stretch(vehicles[k], checked[k], t, problem.tolerance) for k in (i, j))
        if far:  # the farthest points of two polylines are vertices of both
            d = np.hypot(*(a[:, None, :] - b[None, :, :]).transpose(2, 0, 1))
            p, q = np.unravel_index(int(np.argmax(d)), d.shape)
            return [a[p].tolist(), b[q].tolist()]
        pa, pb = shapely.get_coordinates(shapely.shortest_line(_geometry(a), _geometry(b)))
        return [pa.tolist(), pb.tolist()]

    out = []
    for k, p in enumerate(sc.platforms):
        m = len(paths[k])
        if vehicles[k].unflyable_m > 0.0:
            # A gridded flow has no one speed (Vehicle.flow is the steady one, 0 there).
            gridded = problem.tables.field_of[k] >= 0
            w = "gridded" if gridded else f"{float(np.hypot(*vehicles[k].flow)):g} m/s"
            band = problem.tolerance[1]
            at_speed = f"{p.speed_mps:g} m/s" + (f" (-{band:g} % within the envelope)" if band > 0 else "")
            out.append({
                "constraint": "turning", "platforms": [p.id], "unflyable_m": vehicles[k].unflyable_m,
                "message": (f"{p.id}: {vehicles[k].unflyable_m:.1f} m of its path cannot be flown in the "
                            f"{w} {'current' if vehicles[k].surface else 'wind'} at {at_speed}: the "
                            f"cross-flow exceeds its speed or it makes no headway"),
            })
        for end, drift, wait in (("start", vehicles[k].drift_m[0], "before it departs"),
                                 ("finish", vehicles[k].drift_m[1], "after it arrives")):
            if drift > 0.0:
                band = problem.tolerance[1]
                at_speed = f"{p.speed_mps:g} m/s" + (f" (-{band:g} % within the envelope)" if band > 0 else "")
                medium = "current" if vehicles[k].surface else "wind"
                out.append({
                    "constraint": "turning", "platforms": [p.id], "station": True, "at": end, "drift_m": drift,
                    "where_m": [[float(c) for c in (p.start if end == "start" else p.finish)]],
                    "message": (f"{p.id}: cannot hold its {end} {wait}: the {medium} there is stronger than its "
                                f"{at_speed}, and it may drift {drift:.1f} m while it waits"),
                })
        if raw.geofence[0, k] > 0.0:
            fence = int(raw.geo_fence[0, k])
            spot = _fence_point(problem, k, checked[k], int(raw.geo_seg[0, k]), fence)
            # The kernels count segments of the checked path (in flyable mode its sampled
            # arcs): the failure names the route's leg there.
            seg = _leg_near(paths[k], spot) if problem.flyable else int(raw.geo_seg[0, k])
            name = f"{p.domain} keep-in" if fence == KEEP_IN else f"{p.domain} keep_out[{fence}]"
            where = "outside the" if fence == KEEP_IN else "inside"
            out.append({
                "constraint": "geofence", "platforms": [p.id], "fence": name,
                "segment": [_point_name(seg, m), _point_name(seg + 1, m)],
                "violation_m": float(raw.geofence[0, k]),
                "where_m": [spot],
                "message": (f"{p.id}: geo-fence violation {raw.geofence[0, k]:.1f} m (length plus depth of path "
                            f"where it may not go); worst: segment {_point_name(seg, m)} -> "
                            f"{_point_name(seg + 1, m)} {where} {name}"),
            })
        if raw.turning[0, k] <= 0.0:
            pass
        elif problem.flyable:
            out.append({
                "constraint": "turning", "platforms": [p.id], "misfit_m": float(raw.turning[0, k]),
                "message": (f"{p.id}: turn arcs of radius {p.min_turn_radius_m:g} m do not fit on the legs "
                            f"(short by {raw.turning[0, k]:.1f} m in total)"),
            })
        else:
            wp = int(raw.rho_wp[0, k])
            out.append({
                "constraint": "turning", "platforms": [p.id], "waypoint": wp,
                "radius_m": float(raw.rho_min[0, k]), "required_m": p.min_turn_radius_m,
                "where_m": [paths[k][wp].tolist()],
                "message": (f"{p.id}: turn at {_point_name(wp, m)} fits a radius of {raw.rho_min[0, k]:.1f} m, "
                            f"needs >= {p.min_turn_radius_m:g} m"),
            })
    for q, (i, j) in enumerate(problem.pairs):
        a, b = sc.platforms[i], sc.platforms[j]
        if ev.pair_collision[0, q] > 0.0:
            need, base = float(lim.separation_checked[q]), float(lim.separation[q])
            closest = max(0.0, float(raw.dmin[0, q]))  # the envelope grades a meeting below 0
            d, shown = format_against(closest, need)
            why = f"safety radii {a.safety_radius_m:g} + {b.safety_radius_m:g}"
            if need != base:
                why += f", plus {need - base:g} m for sampled turn arcs"
            out.append({
                "constraint": "collision", "platforms": [a.id, b.id],
                "distance_m": closest, "time_s": float(raw.tmin[0, q]), "required_m": need,
                "where_m": extreme(i, j, float(raw.tmin[0, q]), far=False),
                "message": (f"{a.id}-{b.id}: {can} {d} m apart at t={raw.tmin[0, q]:.1f} s{envelope}, "
                            f"need >= {shown} m ({why})"),
            })
        if ev.pair_link[0, q] > 0.0:
            limit, base = float(lim.range_checked[q]), float(lim.range[q])
            d, shown = format_against(float(raw.dmax[0, q]), limit)
            why = "" if limit == base else f" ({base:g} m less {base - limit:g} m for sampled turn arcs)"
            if lim.vertical(q) > 0.0:  # altitude layers: the kernels measure across (limits.py)
                why += (f" across, {lim.stated_range_m(q):g} m in 3-D at {lim.vertical(q):g} m of altitude "
                        f"difference")
            out.append({
                "constraint": "communication", "platforms": [a.id, b.id],
                "distance_m": float(raw.dmax[0, q]), "time_s": float(raw.tmax[0, q]), "range_m": limit,
                "where_m": extreme(i, j, float(raw.tmax[0, q]), far=True),
                "message": (f"{a.id}-{b.id}: {can.replace('come', 'be')} {d} m apart at t={raw.tmax[0, q]:.1f} s"
                            f"{envelope}, link range {shown} m{why}"),
            })
    return out
