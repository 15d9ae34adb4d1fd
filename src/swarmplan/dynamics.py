"""How long an autopilot takes over a route: acceleration, deceleration, turns, the stops.

A constant-speed schedule (leg length over speed) is what the planner assumes; an
autopilot accelerates from rest, slows where a corner is too sharp for its lateral
acceleration, and decelerates to a stop at the end. On ArduPilot Rover SITL (boat
frame) that made every Bay of Islands boat 21-30 s late on a 1300 s plan
(``../shared/sitl/README.md``). This module is a pure model of it (NumPy, no I/O):
a jerk-limited (S-curve) speed profile along the route, with the speed at each
waypoint bounded by the corner, and the defaults of each firmware's parameters.

The profile: at waypoint ``k`` the vehicle passes at ``u_k <= v`` (``v`` the planned
speed), ``u_k = min(v, sqrt(a_lat R_k))`` with ``R_k`` the radius of an arc tangent
to both legs that passes ``corner_deviation_m`` inside the waypoint (the corner an
S-curve cuts within its waypoint radius): ``R = e / (1 / cos(theta / 2) - 1)`` for a
turn of ``theta``, at most ``min(leg in, leg out) / (2 tan(theta / 2))`` (the arc fits
on half of each leg: the chords that sample a flown turn arc of radius r give about r,
however many there are). The first and last speeds are 0 for vehicles that start from rest
and stop (``start_moving``, ``stops_at_end``). Forward and backward passes make the
waypoint speeds reachable within each leg; each leg then runs up to ``v`` (or the
highest speed the leg allows) and down again. A speed change of ``dv`` with
acceleration ``a`` and jerk ``j`` takes ``dv / a + a / j`` (``2 sqrt(dv / j)`` when
``dv < a^2 / j``) at the mean of its two speeds.

Defaults (:data:`DEFAULTS`) come from the firmware parameters named in
:attr:`Dynamics.sources`; :func:`dynamics_for` applies a platform's overrides.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np
from numba import njit

G = 9.80665  # m/s^2


@dataclass(frozen=True)
class Dynamics:
    """Speed-change and cornering limits of one vehicle type.

    Attributes
    ----------
    accel_mps2, decel_mps2 : float
        Along-track acceleration and deceleration limits, m/s^2 (> 0).
    jerk_mps3 : float
        Jerk limit of the S-curve, m/s^3 (``inf``: trapezoidal ramps).
    lateral_accel_mps2 : float
        Lateral acceleration allowed in a corner, m/s^2 (``inf``: corners never slow
        the vehicle, as a plane holding its airspeed through a banked turn).
    corner_deviation_m : float
        How far inside a waypoint the vehicle cuts the corner, metres (its waypoint
        radius); 0 makes every turn a stop.
    start_moving : bool
        The vehicle is already at its speed at the start (an aircraft after its takeoff).
    stops_at_end : bool
        The vehicle stops at its finish (a plane flies on, or loiters, at its speed).
    sources : tuple of str
        The firmware parameters the numbers come from.
    """

    accel_mps2: float
    decel_mps2: float
    jerk_mps3: float
    lateral_accel_mps2: float
    corner_deviation_m: float
    start_moving: bool = False
    stops_at_end: bool = True
    sources: tuple[str, ...] = ()

    def __post_init__(self):
        for name in ("accel_mps2", "decel_mps2", "jerk_mps3", "lateral_accel_mps2"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and not isinstance(value, bool) and value > 0):
                raise ValueError(f"dynamics.{name}: must be a number > 0, not {value!r}")
        if not (isinstance(self.corner_deviation_m, (int, float)) and math.isfinite(self.corner_deviation_m)
                and self.corner_deviation_m >= 0):
            raise ValueError(f"dynamics.corner_deviation_m: must be a number of metres >= 0, "
                             f"not {self.corner_deviation_m!r}")


#: Fields a platform may override (its scenario's ``"dynamics"`` object).
OVERRIDABLE = ("accel_mps2", "decel_mps2", "jerk_mps3", "lateral_accel_mps2", "corner_deviation_m",
               "start_moving", "stops_at_end")

_ROVER = Dynamics(
    accel_mps2=1.0, decel_mps2=1.0, jerk_mps3=1.0, lateral_accel_mps2=0.6 * G, corner_deviation_m=2.0,
    sources=("ArduPilot Rover ATC_ACCEL_MAX 1.0 m/s^2 (AR_AttitudeControl.cpp AR_ATTCONTROL_THR_ACCEL_MAX)",
             "ATC_DECEL_MAX 0: the acceleration limit (AR_AttitudeControl::get_decel_max)",
             "WP_ACCEL 0 and WP_JERK 0: ATC_ACCEL_MAX, and a jerk of the same value (AR_WPNav::init)",
             "ATC_TURN_MAX_G 0.6 g, WP_RADIUS 2 m (AR_AttitudeControl.cpp, AR_WPNav.cpp)"))
_COPTER = Dynamics(
    accel_mps2=2.5, decel_mps2=2.5, jerk_mps3=1.0, lateral_accel_mps2=5.0, corner_deviation_m=2.0,
    start_moving=False,
    sources=("ArduPilot Copter WPNAV_ACCEL 250 cm/s^2, WPNAV_JERK 1 m/s^3 (AC_WPNav.cpp)",
             "WPNAV_ACCEL_C 0: twice WPNAV_ACCEL in corners; WPNAV_RADIUS 200 cm"))
_PLANE = Dynamics(
    accel_mps2=1.0, decel_mps2=1.0, jerk_mps3=math.inf, lateral_accel_mps2=math.inf, corner_deviation_m=0.0,
    start_moving=True, stops_at_end=False,
    sources=("ArduPlane holds AIRSPEED_CRUISE through its turns (TECS, L1/ROLL_LIMIT_DEG 45)",
             "airborne at its speed after the takeoff, flying on at the finish; "
             "no along-track acceleration parameter: 1 m/s^2 assumed for speed changes"))
_PX4_ROVER = replace(_ROVER, sources=("PX4 rover: ArduPilot Rover's values assumed (no PX4 source read)",))
_PX4_COPTER = replace(_COPTER, accel_mps2=3.0, decel_mps2=3.0, jerk_mps3=4.0, lateral_accel_mps2=3.0,
                      sources=("PX4 MPC_ACC_HOR 3 m/s^2, MPC_JERK_AUTO 4 m/s^3 (PX4 defaults)",
                               "corner acceleration assumed MPC_ACC_HOR; NAV_ACC_RAD 2 m"))
_PX4_PLANE = replace(_PLANE, sources=("PX4 fixed wing holds FW_AIRSPD_TRIM through its turns",))

#: (firmware, vehicle type) -> the firmware's defaults.
DEFAULTS: dict[tuple[str, str], Dynamics] = {
    ("ardupilot", "boat"): _ROVER, ("ardupilot", "rover"): _ROVER,
    ("ardupilot", "copter"): _COPTER, ("ardupilot", "plane"): _PLANE, ("ardupilot", "vtol"): _PLANE,
    ("px4", "boat"): _PX4_ROVER, ("px4", "rover"): _PX4_ROVER,
    ("px4", "copter"): _PX4_COPTER, ("px4", "plane"): _PX4_PLANE, ("px4", "vtol"): _PX4_PLANE,
}


def dynamics_for(vehicle_type: str, firmware: str = "ardupilot", overrides=None) -> Dynamics:
    """The dynamics of a vehicle type on a firmware, with a platform's overrides.

    Parameters
    ----------
    vehicle_type : str
        ``boat``, ``rover``, ``plane``, ``copter`` or ``vtol``.
    firmware : str
        ``ardupilot`` or ``px4``.
    overrides : mapping, optional
        Values of :data:`OVERRIDABLE` (None values are ignored).

    Raises
    ------
    ValueError
        An unknown vehicle type, firmware or field, or a value out of range (the
        message names the field).
    """
    try:
        base = DEFAULTS[(firmware, vehicle_type)]
    except KeyError:
        raise ValueError(f"dynamics: no defaults for {firmware!r} {vehicle_type!r}") from None
    given = {k: v for k, v in dict(overrides or {}).items() if v is not None}
    unknown = sorted(set(given) - set(OVERRIDABLE))
    if unknown:
        raise ValueError(f"dynamics.{unknown[0]}: not one of {', '.join(OVERRIDABLE)}")
    if not given:
        return base
    return replace(base, **given, sources=base.sources + (f"overridden: {', '.join(sorted(given))}",))


def turn_angles(points) -> np.ndarray:
    """Heading change at each interior point of a polyline, radians in [0, pi].

    Parameters
    ----------
    points : array (k, 2), metres

    Returns
    -------
    (k - 2,) radians (0 where a leg has no length)
    """
    p = np.asarray(points, dtype=float)
    d = np.diff(p, axis=0)
    a, b = d[:-1], d[1:]
    na, nb = np.hypot(*a.T), np.hypot(*b.T)
    ok = (na > 0) & (nb > 0)
    cos = np.where(ok, np.einsum("ij,ij->i", a, b) / np.where(ok, na * nb, 1.0), 1.0)
    return np.arccos(np.clip(cos, -1.0, 1.0))


def corner_speeds(angles, speed_mps: float, dyn: Dynamics) -> np.ndarray:
    """The highest speed through each corner between long legs, m/s (``angles`` in
    radians, see the module notes; short legs cap the radius further, as
    :func:`waypoint_speeds_into` does)."""
    th = np.asarray(angles, dtype=float)
    if math.isinf(dyn.lateral_accel_mps2):
        return np.full(th.shape, float(speed_mps))
    with np.errstate(divide="ignore"):
        excess = 1.0 / np.cos(np.minimum(th, math.pi * 0.999999) / 2) - 1.0
        radius = np.where(excess > 1e-12, dyn.corner_deviation_m / excess, np.inf)
    return np.minimum(float(speed_mps), np.sqrt(dyn.lateral_accel_mps2 * radius))


#: Bisection steps where a speed has no closed form (a leg too short to reach cruise):
#: 2^-40 of the speed, far below what a schedule can tell.
BISECT = 40

@njit(cache=True, inline="always")
def ramp_nb(v0, v1, accel, jerk):
    """(seconds, metres) of a jerk-limited speed change from v0 to v1 at ``accel``."""
    dv = abs(v1 - v0)
    if dv == 0.0:
        return 0.0, 0.0
    if dv >= accel * accel / jerk:
        t = dv / accel + accel / jerk
    else:
        t = 2.0 * math.sqrt(dv / jerk)
    return t, 0.5 * (v0 + v1) * t


@njit(cache=True, inline="always")
def ramp_to_nb(v0, v1, row):
    """(seconds, metres) of a speed change from v0 to v1 with a dynamics row's limits."""
    return ramp_nb(v0, v1, row[0] if v1 >= v0 else row[1], row[2])


@njit(cache=True)
def _reachable_nb(v0, length, cap, accel, jerk):
    """The highest speed reachable from v0 within ``length`` at ``accel`` (at most ``cap``)."""
    if ramp_nb(v0, cap, accel, jerk)[1] <= length:
        return cap
    lo, hi = v0, cap
    for _ in range(BISECT):
        mid = 0.5 * (lo + hi)
        if ramp_nb(v0, mid, accel, jerk)[1] <= length:
            lo = mid
        else:
            hi = mid
    return lo


@njit(cache=True)
def _span_nb(u0, peak, u1, row):
    return ramp_to_nb(u0, peak, row)[1] + ramp_to_nb(peak, u1, row)[1]


@njit(cache=True)
def leg_time_nb(u0, u1, length, v, row):
    """Seconds over one leg of ``length`` metres entered at u0 and left at u1 (m/s),
    cruising at up to ``v``."""
    peak = v
    if _span_nb(u0, v, u1, row) > length:  # too short to reach v: the highest peak that fits
        lo, hi = max(u0, u1), v
        for _ in range(BISECT):
            mid = 0.5 * (lo + hi)
            if _span_nb(u0, mid, u1, row) <= length:
                lo = mid
            else:
                hi = mid
        peak = lo
    t0, d0 = ramp_to_nb(u0, peak, row)
    t1, d1 = ramp_to_nb(peak, u1, row)
    rest = max(length - d0 - d1, 0.0)
    return t0 + t1 + (rest / peak if peak > 0.0 else 0.0)


@njit(cache=True)
def waypoint_speeds_into(pts, o, m, v, row, u):
    """The speed at each point of the path ``pts[o:o + m]``, m/s, into ``u[:m]``: the
    start and the stop, each corner's :func:`corner_speeds` with its radius capped by its
    legs (the module notes), then made reachable."""
    u[0] = v if row[5] > 0.0 else 0.0
    u[m - 1] = v if row[6] <= 0.0 else 0.0
    for k in range(1, m - 1):
        ax, ay = pts[o + k, 0] - pts[o + k - 1, 0], pts[o + k, 1] - pts[o + k - 1, 1]
        bx, by = pts[o + k + 1, 0] - pts[o + k, 0], pts[o + k + 1, 1] - pts[o + k, 1]
        na, nb = math.hypot(ax, ay), math.hypot(bx, by)
        c = (ax * bx + ay * by) / (na * nb) if na > 0.0 and nb > 0.0 else 1.0
        th = math.acos(min(1.0, max(-1.0, c)))
        u[k] = v
        if not math.isinf(row[3]):
            excess = 1.0 / math.cos(min(th, math.pi * 0.999999) / 2.0) - 1.0
            if excess > 1e-12:
                # The corner's arc must fit on half of each leg: a turn sampled by short
                # chords (a flown arc) is a string of gentle corners on a small radius.
                radius = min(row[4] / excess, 0.5 * min(na, nb) / math.tan(min(th, math.pi * 0.999999) / 2.0))
                u[k] = min(v, math.sqrt(row[3] * radius))
    for k in range(m - 1):  # forward: what accelerating from the previous point allows
        seg = math.hypot(pts[o + k + 1, 0] - pts[o + k, 0], pts[o + k + 1, 1] - pts[o + k, 1])
        u[k + 1] = min(u[k + 1], _reachable_nb(u[k], seg, v, row[0], row[2]))
    for k in range(m - 2, -1, -1):  # backward: what braking to the next point allows
        seg = math.hypot(pts[o + k + 1, 0] - pts[o + k, 0], pts[o + k + 1, 1] - pts[o + k, 1])
        u[k] = min(u[k], _reachable_nb(u[k + 1], seg, v, row[1], row[2]))


def as_row(dyn: Dynamics) -> np.ndarray:
    """A :class:`Dynamics` as the compiled kernels' row (:data:`DYN_COLS` values):
    accel, decel, jerk, lateral acceleration, corner deviation, start moving (0/1),
    stops at end (0/1)."""
    return np.array([dyn.accel_mps2, dyn.decel_mps2, dyn.jerk_mps3, dyn.lateral_accel_mps2,
                     dyn.corner_deviation_m, float(dyn.start_moving), float(dyn.stops_at_end)])


#: Columns of a platform's row (:func:`as_row`); a row of zeros is "constant speed".
DYN_COLS = 7


def waypoint_speeds(points, speed_mps: float, dyn: Dynamics) -> np.ndarray:
    """The speed at each point of the route, m/s: corners, the start and the stop, made reachable.

    Parameters
    ----------
    points : array (k, 2), metres
    speed_mps : float, the planned speed
    dyn : Dynamics

    Returns
    -------
    (k,) m/s
    """
    p = np.ascontiguousarray(points, dtype=float).reshape(-1, 2)
    u = np.empty(len(p))
    waypoint_speeds_into(p, 0, len(p), float(speed_mps), as_row(dyn), u)
    return u


def leg_durations(points, speed_mps: float, dyn: Dynamics) -> np.ndarray:
    """Seconds over each leg of a route flown with these dynamics.

    Parameters
    ----------
    points : array (k, 2)
        The route (start, waypoints, finish), metres.
    speed_mps : float
        The planned (cruise) speed, m/s (> 0).
    dyn : Dynamics

    Returns
    -------
    (k - 1,) seconds, each at least the leg's length over the speed.
    """
    if not speed_mps > 0:
        raise ValueError(f"speed_mps: must be > 0, not {speed_mps!r}")
    p = np.asarray(points, dtype=float)
    lengths = np.hypot(*np.diff(p, axis=0).T)
    u, row = waypoint_speeds(p, speed_mps, dyn), as_row(dyn)
    return np.array([leg_time_nb(u[k], u[k + 1], lengths[k], float(speed_mps), row) for k in range(len(lengths))])


def extra_seconds(points, speed_mps: float, dyn: Dynamics) -> np.ndarray:
    """Seconds each leg takes beyond its constant-speed time (length / speed), (k - 1,)."""
    p = np.asarray(points, dtype=float)
    return leg_durations(p, speed_mps, dyn) - np.hypot(*np.diff(p, axis=0).T) / float(speed_mps)


def passing_times(points, speed_mps: float, dyn: Dynamics, departure_s: float = 0.0) -> np.ndarray:
    """When the vehicle passes each point, seconds from t = 0 (it leaves the start at ``departure_s``), (k,)."""
    return float(departure_s) + np.concatenate([[0.0], np.cumsum(leg_durations(points, speed_mps, dyn))])


def as_dict(dyn: Dynamics) -> dict:
    """The fields of :class:`Dynamics` as JSON-ready values (``inf`` as None)."""
    out = {}
    for f in fields(dyn):
        value = getattr(dyn, f.name)
        out[f.name] = list(value) if isinstance(value, tuple) else (None if value == math.inf else value)
    return out
