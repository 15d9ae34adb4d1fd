"""A parameter file per vehicle: what the plan assumes of the autopilot's settings.

The file is the ``NAME VALUE`` text that MAVProxy's ``param load`` and Mission
Planner read (one parameter a line, ``#`` comments), written beside each vehicle's
``.plan`` as ``<id>.param``; ``swarmplan fly`` uploads the same values. Names and
units were read in the firmware sources (ArduPilot at Rover-4.5.7):

* ArduPilot Rover (boat, rover): ``WP_SPEED`` m/s and ``WP_RADIUS`` m
  (``libraries/AR_WPNav``); Copter: ``WPNAV_SPEED`` cm/s and ``WPNAV_RADIUS`` cm
  (``libraries/AC_WPNav``) and ``AUTO_OPTIONS 2`` (AUTO's takeoff without a pilot raising
  the throttle: ``ArduCopter/mode.h`` ``ModeAuto::Options``); Plane and QuadPlane: ``AIRSPEED_CRUISE`` m/s,
  ``AIRSPEED_MAX`` raised to the planned speed when it is above the default 22 m/s
  (DO_CHANGE_SPEED is refused above it: ``Plane::do_change_speed``); Plane's WP_RADIUS
  (its turn anticipation, default 90 m) is left as it is;
* fences (``libraries/AC_Fence/AC_Fence.cpp``): ``FENCE_ENABLE 1``, ``FENCE_TYPE 4``
  (polygons and circles of the uploaded fence only: the default 6 or 7 adds a 300 m
  circle around home, and for aircraft a 100 m altitude ceiling), ``FENCE_ACTION``
  (Rover 2 hold: a boat sent home in a straight line may cross land; aircraft 1 RTL,
  to the nearest rally point), ``FENCE_MARGIN`` (the least clearance the route keeps
  from its exported fences, at most the default 2 m);
* PX4: ``NAV_ACC_RAD`` m, ``MPC_XY_CRUISE`` (multicopter; ``MPC_XY_VEL_MAX`` raised
  above its default 12 m/s when the planned speed is), ``FW_AIRSPD_TRIM`` (fixed wing;
  ``FW_AIRSPD_MAX`` raised above its default 20 m/s likewise), ``GND_SPEED_TRIM``
  (rover), ``GF_ACTION`` (2 hold, 3 return; an INT32, sent in PX4's bytewise encoding);
  PX4 has no fence margin parameter and no home circle unless ``GF_MAX_HOR_DIST`` is set.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from swarmplan.errors import ScenarioError

#: ArduPlane's default WP_LOITER_RAD, m: the circle a plane (and a QuadPlane flying as
#: one) loiters on when a loiter item gives radius 0, as the exported waits and finishes do.
PLANE_LOITER_RADIUS_M = 60.0
#: ArduPlane's default AIRSPEED_MAX (ArduPlane/config.h AIRSPEED_FBW_MAX), m/s.
PLANE_AIRSPEED_MAX_DEFAULT = 22.0
#: PX4's defaults that cap a cruise speed: FW_AIRSPD_MAX (fixed wing) and MPC_XY_VEL_MAX
#: (multicopter), m/s (PX4 parameter reference).
PX4_AIRSPEED_MAX_DEFAULT = 20.0
PX4_XY_VEL_MAX_DEFAULT = 12.0
#: PX4 parameters of type INT32 (sent bytewise, PX4's parameter encoding).
PX4_INT32 = frozenset({"GF_ACTION"})
#: The air temperature at sea level an export assumes unless told (ISA), degrees C.
ISA_TEMP_C = 15.0
#: Air temperatures an export accepts, degrees C at sea level.
AIR_TEMP_RANGE_C = (-60.0, 60.0)
_SEA_LEVEL_PA, _SEA_LEVEL_DENSITY, _GAS_CONSTANT, _LAPSE_K_PER_M = 101_325.0, 1.225, 287.053, 0.0065
#: Highest altitude the air model holds for (metres): the standard atmosphere's lapse
#: rate ends at the tropopause.
TROPOPAUSE_M = 11_000.0


def check_air_temp(air_temp_c) -> float:
    """``air_temp_c`` as a float, or a one-line :class:`ScenarioError` naming ``--air-temp``."""
    lo, hi = AIR_TEMP_RANGE_C
    if isinstance(air_temp_c, bool) or not isinstance(air_temp_c, (int, float)) \
            or not (math.isfinite(air_temp_c) and lo <= air_temp_c <= hi):
        raise ScenarioError(f"--air-temp: must be a sea-level air temperature from {lo:g} to {hi:g} degrees C, "
                            f"not {air_temp_c!r}")
    return float(air_temp_c)


def equivalent_airspeed(true_airspeed_mps: float, altitude_m: float, air_temp_c: float = ISA_TEMP_C) -> float:
    """The equivalent airspeed (what a pitot tube holds) of a true airspeed.

    The plan's speed through the air is a true airspeed; ArduPlane's AIRSPEED_CRUISE and
    DO_CHANGE_SPEED, and PX4's FW_AIRSPD_TRIM, are equivalent (calibrated) airspeeds, so
    a plane told the true airspeed flies faster than planned by the square root of the
    density ratio: 3 % at 25 degrees C and 100 m (ArduPilot SITL's simulated air,
    ``AP_HAL_SITL/sitl_airspeed.cpp``). The air is the standard atmosphere's pressure
    with the given sea-level temperature and the standard lapse rate.

    Parameters
    ----------
    true_airspeed_mps : float
        Planned speed through the air, m/s.
    altitude_m : float
        Flight altitude above sea level, metres.
    air_temp_c : float
        Air temperature at sea level, degrees C.

    Returns
    -------
    float
        Equivalent airspeed, m/s.

    Raises
    ------
    ValueError
        ``altitude_m`` above :data:`TROPOPAUSE_M`, where the lapse rate no longer holds.
    """
    h = max(0.0, float(altitude_m))
    if not h <= TROPOPAUSE_M:
        raise ValueError(f"altitude {altitude_m!r} m is above the tropopause ({TROPOPAUSE_M:g} m)")
    pressure = _SEA_LEVEL_PA * (1.0 - _LAPSE_K_PER_M * h / 288.15) ** 5.25588
    density = pressure / (_GAS_CONSTANT * (float(air_temp_c) + 273.15 - _LAPSE_K_PER_M * h))
    return float(true_airspeed_mps) * math.sqrt(density / _SEA_LEVEL_DENSITY)


@dataclass(frozen=True)
class Param:
    """One autopilot parameter: its name, value and why it is set."""

    name: str
    value: float
    why: str


def _fence(firmware: str, vehicle_type: str, margin_m: float) -> list[Param]:
    if firmware == "px4":
        return [Param("GF_ACTION", 2 if vehicle_type in ("boat", "rover") else 3,
                      "on a breach: hold (surface), return (aircraft)")]
    surface = vehicle_type in ("boat", "rover")
    return [Param("FENCE_ENABLE", 1, "enforce the uploaded fence"),
            Param("FENCE_TYPE", 4, "polygons and circles only: no 300 m home circle, no altitude fence"),
            Param("FENCE_ACTION", 2 if surface else 1,
                  "on a breach: hold (a boat sent home straight may cross land)" if surface
                  else "on a breach: RTL to the nearest rally point"),
            Param("FENCE_MARGIN", round(margin_m, 2), "m: the route's least clearance from its fences, "
                  "at most the default 2")]


def vehicle_parameters(firmware: str, vehicle_type: str, speed_mps: float, clearance_m: float,
                       acceptance_radius_m: float, air_temp_c: float = ISA_TEMP_C) -> list[Param]:
    """The parameters one vehicle's mission assumes.

    Parameters
    ----------
    firmware : str
        ``"ardupilot"`` or ``"px4"``.
    vehicle_type : str
        ``boat``, ``rover``, ``plane``, ``copter`` or ``vtol``.
    speed_mps : float
        The speed the autopilot is told, m/s: for planes and VTOL the equivalent airspeed
        (:func:`equivalent_airspeed`), else the planned speed.
    clearance_m : float
        The route's least clearance from its exported fences, metres (the fence margin
        is at most this, and at most ArduPilot's default 2 m).
    acceptance_radius_m : float
        The waypoint radius of the mission's items, metres.
    air_temp_c : float
        The air temperature at sea level the airspeeds were converted with, degrees C:
        ArduPlane gets it as BARO_GND_TEMP, so that its own conversion to true airspeed
        agrees (without it the autopilot guesses from the barometer's temperature, which
        reads high: up to its 35 degree clamp).

    Returns
    -------
    list of Param, in the order written.
    """
    if not (isinstance(speed_mps, (int, float)) and math.isfinite(speed_mps) and speed_mps > 0):
        raise ScenarioError(f"speed_mps: must be a number > 0, not {speed_mps!r}")
    speed = round(float(speed_mps), 3)
    margin = max(0.0, min(2.0, float(clearance_m)))
    out: list[Param]
    if firmware == "px4":
        out = [Param("NAV_ACC_RAD", acceptance_radius_m, "waypoint acceptance radius, m")]
        # A cap first: PX4 clamps (and stores) a cruise speed above its cap when it is set.
        if vehicle_type in ("plane", "vtol") and speed > PX4_AIRSPEED_MAX_DEFAULT:
            out.append(Param("FW_AIRSPD_MAX", math.ceil(speed + 2.0), f"above the default "
                             f"{PX4_AIRSPEED_MAX_DEFAULT:g} m/s, which would cap the planned speed; check the "
                             "airframe flies it"))
        if vehicle_type == "copter" and speed > PX4_XY_VEL_MAX_DEFAULT:
            out.append(Param("MPC_XY_VEL_MAX", math.ceil(speed + 1.0), f"above the default "
                             f"{PX4_XY_VEL_MAX_DEFAULT:g} m/s, which would cap the planned speed"))
        out += {"copter": [Param("MPC_XY_CRUISE", speed, "cruise speed, m/s")],
                "plane": [Param("FW_AIRSPD_TRIM", speed, "cruise calibrated airspeed, m/s")],
                "vtol": [Param("FW_AIRSPD_TRIM", speed, "cruise calibrated airspeed, m/s")]}.get(
                    vehicle_type, [Param("GND_SPEED_TRIM", speed, "cruise ground speed, m/s")])
        return out + _fence(firmware, vehicle_type, margin)
    if firmware != "ardupilot":
        raise ScenarioError(f"--firmware: {firmware!r} is not one of ardupilot, px4")
    if vehicle_type in ("boat", "rover"):
        out = [Param("WP_SPEED", speed, "waypoint speed, m/s (also set by the mission's DO_CHANGE_SPEED)"),
               Param("WP_RADIUS", acceptance_radius_m, "waypoint radius, m")]
    elif vehicle_type == "copter":
        out = [Param("WPNAV_SPEED", round(speed * 100, 1), "waypoint speed, cm/s"),
               Param("WPNAV_RADIUS", round(acceptance_radius_m * 100, 1), "waypoint radius, cm"),
               Param("AUTO_OPTIONS", 2, "the mission's takeoff starts without a pilot raising the throttle "
                     "(ModeAuto::Options; a ground station starts the swarm)")]
    else:  # plane, vtol (QuadPlane flies its route as a plane)
        out = [Param("AIRSPEED_CRUISE", speed, "cruise equivalent airspeed, m/s (the planned true airspeed "
                     "converted)")]
        if speed > PLANE_AIRSPEED_MAX_DEFAULT:
            out.append(Param("AIRSPEED_MAX", math.ceil(speed + 2.0),
                             "above the default 22 m/s, which would refuse the planned speed; "
                             "check the airframe flies it"))
        out.append(Param("BARO_GND_TEMP", round(check_air_temp(air_temp_c), 1),
                         "air temperature, degrees C, the airspeeds were converted with"))
    return out + _fence(firmware, vehicle_type, margin)


def param_file_text(params: list[Param], header: list[str] = ()) -> str:
    """``NAME VALUE`` lines (``#`` comments: the header, then why each is set)."""
    lines = [f"# {h}" for h in header]
    for p in params:
        value = int(p.value) if float(p.value).is_integer() else p.value
        lines.append(f"{p.name:<16} {value:<10} # {p.why}")
    return "\n".join(lines) + "\n"


def read_param_file(text: str) -> dict[str, float]:
    """The ``NAME VALUE`` pairs of a parameter file (commas also separate, ``#`` starts a comment).

    Raises
    ------
    ScenarioError
        A line that is not a name and a number (names the line).
    """
    out = {}
    for n, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].replace(",", " ").split()
        if not line:
            continue
        try:
            if len(line) != 2:
                raise ValueError
            out[line[0]] = float(line[1])
        except ValueError:
            raise ScenarioError(f"parameter file line {n}: must be NAME VALUE, not {raw.strip()[:60]!r}") from None
    return out


def parameter_notes(firmware: str) -> list[str]:
    """What the parameter files cannot set, once per export."""
    if firmware == "px4":
        return ["each <id>.param sets PX4's cruise speed, acceptance radius and geofence action; PX4 has no "
                "fence margin parameter, and its acceleration limits (MPC_ACC_HOR, ...) are left as they are"]
    return ["each <id>.param sets the speed, waypoint radius and fence parameters the mission assumes "
            "(FENCE_TYPE 4: without it ArduPilot adds a 300 m circle around home and breaches beyond it); "
            "acceleration limits (ATC_ACCEL_MAX, WPNAV_ACCEL) are left as they are: arrivals are later than "
            "planned by the time they take (swarmplan.dynamics)"]
