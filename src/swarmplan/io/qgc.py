"""QGroundControl ``.plan`` files: import the geo-fence, export one mission per vehicle.

Format, checked against QGroundControl's dev guide ("Plan File Format",
docs/en/qgc-dev-guide/file_formats/plan.md) and its source (src/MissionManager):

* top level (``PlanMasterController::saveToFile``/``loadFromFile``): ``fileType``
  "Plan", ``version`` 1, ``groundStation``, and the objects ``mission``,
  ``geoFence``, ``rallyPoints``; all three objects are required on load. The
  loader validates only the keys it knows (``JsonHelper::validateKeys``), so an
  extra top-level key is tolerated; QGC drops it when it saves the plan again.
* ``mission`` (``MissionController::_loadJsonMissionFileV2``): required
  ``plannedHomePosition`` [lat, lon, alt], ``items``, ``firmwareType``
  (MAV_AUTOPILOT); optional ``vehicleType`` (MAV_TYPE), ``cruiseSpeed``,
  ``hoverSpeed``, ``globalPlanAltitudeMode``; ``version`` 2.
* ``SimpleItem`` (``MissionItem::save``/``load``, format V3 in ``MissionItemTest``):
  ``type``, ``command``, ``frame``, ``autoContinue``, ``doJumpId``, ``params`` with
  seven values param1..param7 (= hold, acceptance radius, pass radius, yaw, lat,
  lon, alt for MAV_CMD_NAV_WAYPOINT); NaN is stored as null. The ``Altitude``/
  ``AltitudeMode``/``AMSLAltAboveTerrain`` trio is optional, and all-or-none
  (``SimpleMissionItem::load``); without it QGC takes the altitude from param7
  and the frame, so we leave it out.
* ``geoFence`` (``GeoFenceController::save``/``load``): ``version`` 2, ``polygons``,
  ``circles`` (both required), optional ``breachReturn``. A polygon
  (``QGCFencePolygon::saveToJson``, ``QGCMapPolygon::saveToJson``): ``version`` 1,
  ``inclusion``, ``polygon`` [[lat, lon], ...] (the guide: clockwise). A circle
  (``QGCFenceCircle``, ``QGCMapCircle::saveToJson``): ``version`` 1,
  ``inclusion``, ``circle`` {``center`` [lat, lon], ``radius`` metres}. Recent
  sources add ``fenceAction`` (one revision required it on polygons, default 2
  in ``QGCFenceCircle.h``); we write that default, older versions ignore it.
* ``rallyPoints`` (``RallyPointController``): ``version`` 2, ``points`` [[lat, lon, alt]].

QGC stores latitude first; swarmplan's geographic points are lon, lat.

Each mission carries the plan's schedule (``docs/export.md``): a takeoff for aircraft
(MAV_CMD_NAV_TAKEOFF 22, MAV_CMD_NAV_VTOL_TAKEOFF 84), a waypoint at the start, the
planned speed right after the first of these (MAV_CMD_DO_CHANGE_SPEED 178), the wait until the departure
(MAV_CMD_NAV_DELAY 93, or MAV_CMD_NAV_LOITER_TIME 19 on ArduPlane, which skips a delay
when armed), the route's waypoints (MAV_CMD_NAV_WAYPOINT 16; in flyable mode the turn
arcs as chords) and optionally a landing (21, 85) or an unlimited loiter (17). The
fences are fitted to the firmware's storage (:mod:`swarmplan.io.firmware`). The extra
top-level ``"swarmplan"`` object (kept by QGC on load, dropped on re-save) records
the schedule again, and ``schedule.csv``/``waypoints.csv`` list it.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
from dataclasses import dataclass, field
from datetime import datetime, timedelta
from pathlib import Path

import numpy as np
import shapely

from swarmplan.errors import ScenarioError, brief
from swarmplan.files import staged_folder, write_text_atomic
from swarmplan.io._common import as_mission, export_inputs, written_fences
from swarmplan.io.firmware import (DEFAULT_FIRMWARE, FIRMWARE_NAMES, MAV_AUTOPILOT, MAV_TYPE, FirmwareLimits,
                                   FittedFences, Margins,
                                   RouteTooClose, firmware_limits, fit_fences, free_space, route_clearance)
from swarmplan.io.geo import WGS84, follow_edges, from_geographic, lonlat_ring, read_ring, to_geographic
from swarmplan.io.params import (ISA_TEMP_C, PLANE_LOITER_RADIUS_M, TROPOPAUSE_M, Param, check_air_temp,
                                 equivalent_airspeed, param_file_text, parameter_notes, vehicle_parameters)
from swarmplan.io.qgc_import import (MAV_CMD_DO_CHANGE_SPEED, MAV_CMD_NAV_DELAY, MAV_CMD_NAV_LAND,
                                     MAV_CMD_NAV_LOITER_TIME, MAV_CMD_NAV_LOITER_UNLIM, MAV_CMD_NAV_TAKEOFF,
                                     MAV_CMD_NAV_VTOL_LAND, MAV_CMD_NAV_VTOL_TAKEOFF, MAV_CMD_NAV_WAYPOINT,
                                     import_qgc_fences, read_qgc_mission)
from swarmplan.io.schedule import (ARC_TOLERANCES_M, MissionRoute, checked_lonlat, export_schedule_files, later,
                                   mission_route, utc)
from swarmplan.scenario import VEHICLE_TYPES
from swarmplan.timeline import positions_passing

__all__ = ["export_qgc_plans", "fence_cells", "import_qgc_fences", "mission_notes", "plan_file_names", "planned_margins", "qgc_geofence",
           "read_qgc_mission", "vehicle_missions", "write_qgc_plans"]

MAV_FRAME_MISSION = 2
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3
#: DO_CHANGE_SPEED param1: airspeed for planes (ArduPlane reads a ground speed as its
#: minimum ground speed), ground speed for the rest.
SPEED_TYPE = {"plane": 0, "vtol": 0, "copter": 1, "boat": 1, "rover": 1}
#: Waypoint acceptance radius (param2), metres: ArduPilot Rover's default WP_RADIUS.
ACCEPTANCE_RADIUS_M = 2.0
#: Takeoff param1: ArduPlane's minimum climb pitch, degrees (multicopters ignore it).
TAKEOFF_PITCH_DEG = 15.0
FINISHES = ("none", "loiter", "land")
#: What the default clearance leaves of a fence's planned margin (metres): the planner's
#: routes may touch the fence with its margin, and the autopilot's storage moves points
#: by up to :data:`STORED_DEG` (the route and the fences are checked so stored).
MARGIN_TOLERANCE_M = 0.01
#: Degrees to which ArduPilot and PX4 hold a position sent to them: MAVLink's
#: MISSION_ITEM_INT carries latitude and longitude as integers of 1e-7 degree, which
#: QGroundControl makes by truncating (PlanManager: the file's degrees times 1e7 into an
#: int32), as swarmplan fly does: a point moves toward 0 degrees by up to 1.1 cm in each
#: of latitude and longitude; the file's own 1e-9 degree is finer.
STORED_DEG = 1e-7
#: Why one inclusion fence (printed with the export).
INCLUSION_NOTE = ("one inclusion fence per mission: ArduPilot intersects several inclusion fences "
                  "(unless FENCE_OPTIONS has INCLUSION_UNION) and PX4 unions them, so only one means the same area")
# QGC's default fence action (QGCFenceCircle.h: DEFAULT_FENCE_ACTION = 2).
_QGC_DEFAULT_FENCE_ACTION = 2


# --------------------------------------------------------------------------- fences


def file_degrees(deg) -> np.ndarray:
    """Degrees as the ``.plan`` file writes them: rounded to 1e-9 degree (0.1 mm). A value
    on the 1e-7 degree grid (a corner given so, or a point as stored, read back) whose
    product with 1e7 comes out a hair short of its integer, so that truncating it
    (:func:`stored`) would give the next step toward 0 (1.1 cm off), is written half a
    step further from 0 instead: the autopilot then holds that grid value itself."""
    r = np.round(np.asarray(deg, dtype=float), 9)
    k = np.round(r * 1e7)
    short = (np.abs(r * 1e7 - k) < 1e-3) & (np.trunc(r * 1e7) != k)
    return np.where(short, np.round((k + 0.5 * np.sign(k)) / 1e7, 9), r)


def _latlon(lonlat, field: str = "lon/lat") -> list[list[float]]:
    """[[lon, lat], ...] (checked) -> QGC's [[lat, lon], ...], as the file writes them
    (:func:`file_degrees`)."""
    return file_degrees(checked_lonlat(lonlat, field)[:, ::-1]).tolist()


def _scale(geo: dict, lon: float, lat: float) -> float:
    """The point scale of the scenario's plane (``geo["local_crs"]``) at ``lon``, ``lat``
    (conformal: one scale in every direction); 1 where pyproj gives none."""
    import pyproj

    try:
        k = float(pyproj.Proj(geo["local_crs"]).get_factors(lon, lat).meridional_scale)
    except (pyproj.exceptions.CRSError, RuntimeError, TypeError, KeyError, ValueError):
        return 1.0
    return k if math.isfinite(k) and k > 0 else 1.0


def _qgc_fence_item(fence: dict, inclusion: bool, geo: dict) -> tuple[str, dict]:
    """A swarmplan fence (local metres) as a QGC polygon or circle item."""
    if fence["type"] == "circle":
        center = _latlon(to_geographic([fence["center"]], geo), "fence centre")[0]
        # A circle's metres are the plane's; on the ground they are those over the plane's
        # scale at the centre (swarmplan's own plane is centred: < 1e-5; a --crs such as a
        # UTM zone: up to 1e-3, metres on a large circle).
        radius = float(fence["radius"]) / _scale(geo, center[1], center[0])
        item = {"circle": {"center": center, "radius": radius}, "inclusion": inclusion, "version": 1}
        return "circles", item
    lonlat = checked_lonlat(lonlat_ring(fence["points"], geo, follow=False), "fence vertices")
    # The guide asks for clockwise vertices: reverse a counter-clockwise ring.
    if shapely.is_ccw(shapely.linearrings(np.vstack([lonlat, lonlat[:1]]))):
        lonlat = lonlat[::-1]
    item = {
        "fenceAction": _QGC_DEFAULT_FENCE_ACTION,
        "inclusion": inclusion,
        "polygon": _latlon(lonlat),
        "version": 1,
    }
    return "polygons", item


def qgc_geofence(keep_in: dict | None, keep_out: list[dict], geo: dict, breach_return=None) -> dict:
    """The ``geoFence`` object (version 2) of a keep-in and keep-outs (local metres).

    ``breach_return`` ([lon, lat, alt], optional) becomes ``breachReturn`` [lat, lon, alt]
    (GeoFenceController::load requires the altitude).
    """
    fence = {"circles": [], "polygons": [], "version": 2}
    for f, inclusion in ([(keep_in, True)] if keep_in else []) + [(f, False) for f in keep_out]:
        key, item = _qgc_fence_item(f, inclusion, geo)
        fence[key].append(item)
    if breach_return is not None:
        fence["breachReturn"] = _latlon_alt(breach_return)
    return dict(sorted(fence.items()))


def _latlon_alt(point) -> list[float]:
    """[lon, lat, alt] -> QGC's [lat, lon, alt] (checked, rounded as :func:`_latlon`)."""
    return [*_latlon([point[:2]], "breach return / rally point")[0], float(point[2])]


# --------------------------------------------------------------------------- missions


def _item(command: int, params, frame: int = MAV_FRAME_GLOBAL_RELATIVE_ALT) -> dict:
    # params 1-7; NaN (yaw "unchanged") is written as null, as QGC does
    values = [None if isinstance(v, float) and math.isnan(v) else (float(v) if isinstance(v, float) else v)
              for v in params]
    return {"autoContinue": True, "command": command, "frame": frame, "params": values, "type": "SimpleItem"}


def _at(command: int, p1, p2, p3, lat: float, lon: float, alt: float) -> dict:
    return _item(command, [p1, p2, p3, math.nan, float(lat), float(lon), float(alt)])


@dataclass
class VehicleMission:
    """One vehicle's exported mission, before it is written.

    ``breach_return`` ([lon, lat, alt] or None) and ``rally_points`` (list of [lon, lat,
    alt]) come from the domain's QGroundControl source (its ``"qgc"`` record).
    """

    id: str
    domain: str
    vehicle_type: str
    limits: FirmwareLimits
    route: MissionRoute
    fences: FittedFences
    altitude_m: float
    items: list[dict]
    wait: dict
    notes: list[str] = field(default_factory=list)
    breach_return: list[float] | None = None
    rally_points: list[list[float]] = field(default_factory=list)
    #: The whole plan's verdict as checked, and the warning every file of an infeasible one carries.
    plan_feasible: bool = True
    warning: str | None = None
    #: The autopilot parameters the mission assumes (:mod:`swarmplan.io.params`), its ``<id>.param``.
    params: list[Param] = field(default_factory=list)
    #: Aircraft told an airspeed: the equivalent airspeed of the planned true airspeed
    #: (m/s) and the sea-level air temperature it was converted with (degrees C); else None.
    airspeed: dict | None = None


#: Longest loiter AP_Mission stores (whole seconds, a 16-bit integer).
LOITER_S_MAX = 65535
#: A departure at a UTC time of day (hour, minute, second) is unambiguous within a day.
UTC_DELAY_S_MAX = 86400.0
#: A UTC time of day less than this after ``--start-time`` may have passed when the
#: vehicle reaches its wait (a takeoff, a boat's first metres), and ArduPilot then waits
#: for it the next day (AP_RTC::get_time_utc): such a wait is a delay in seconds, s.
UTC_DELAY_S_MIN = 60.0


def _wait_item(pid: str, vtype: str, limits: FirmwareLimits, departure_s: float, start: datetime | None,
               lat: float, lon: float, alt: float) -> tuple[dict, dict, str | None]:
    """The wait before departure: (item, what it encodes, a note or None).

    A departure a day or more after ``start`` cannot be a UTC time of day (the same time
    comes round a day early): it is a delay in seconds from reaching the start instead,
    with a note.

    Raises
    ------
    ScenarioError
        A loiter over :data:`LOITER_S_MAX` (``pid`` names the vehicle): AP_Mission cannot
        store it.
    """
    if not limits.delay_while_flying:
        # AP_Mission stores a loiter's time as whole seconds (a 16-bit integer): rounded up
        # (at most 1 s late).  ArduPlane then leaves the circle once it heads for the next
        # waypoint, up to one more circle (2 pi WP_LOITER_RAD / v: 15 s at 60 m and 25 m/s);
        # swarmplan fly releases the wait at the departure itself.
        seconds = float(math.ceil(departure_s - 1e-9))
        if seconds > LOITER_S_MAX:
            raise ScenarioError(f"{pid}: departs {seconds:,.0f} s after the start, and {limits.label} waits with "
                                f"a loiter of at most {LOITER_S_MAX:,} s (counted from reaching the start): launch it "
                                "that much later, or plan with a shorter arrival window")
        item = _at(MAV_CMD_NAV_LOITER_TIME, seconds, 0, 0, lat, lon, alt)
        note = ("ArduPlane skips MAV_CMD_NAV_DELAY when armed: the wait is a loiter of "
                "departure_s seconds (rounded up to whole seconds) at the start, counted from reaching it, "
                "which it leaves once headed for its first leg, up to one loiter circle later (15 s at 60 m "
                "and 25 m/s: more than a 10 s envelope); swarmplan fly releases it on time")
        return item, {"kind": "loiter", "seconds": seconds}, note
    late = start is not None and departure_s >= UTC_DELAY_S_MAX - 0.5  # that time of day comes round sooner
    soon = start is not None and departure_s < UTC_DELAY_S_MIN  # that time of day may have passed already
    if start is not None and limits.absolute_delay and not late and not soon:
        # whole seconds of UTC (ArduPilot stores hour/min/sec as integers), rounded up: the
        # departure moves up to 1 s later (the envelope's delay_s allows lateness), never
        # earlier (which no envelope allows)
        when = later(start, departure_s, timedelta(seconds=1), up=True)
        item = _item(MAV_CMD_NAV_DELAY, [-1, when.hour, when.minute, when.second, 0, 0, 0], MAV_FRAME_MISSION)
        return item, {"kind": "utc", "utc": utc(when, 0.0)}, None
    item = _item(MAV_CMD_NAV_DELAY, [departure_s, -1, -1, -1, 0, 0, 0], MAV_FRAME_MISSION)
    note = (f"{pid} departs {departure_s:,.0f} s after --start-time, a day or more: a UTC time of day would "
            "come round a day early, so its delay is in seconds from reaching the start; start its mission at "
            "--start-time" if late and limits.absolute_delay else
            f"{pid} departs {departure_s:,.1f} s after --start-time, under {UTC_DELAY_S_MIN:g} s: that UTC time "
            "of day may have passed when it reaches its wait, and ArduPilot would then wait for it the next day, "
            "so its delay is in seconds from reaching the start; start its mission at --start-time"
            if soon and limits.absolute_delay else
            f"{limits.firmware} reads only the seconds of MAV_CMD_NAV_DELAY: delays count from reaching "
            "the start; start every mission at --start-time") if start else None
    return item, {"kind": "delay", "seconds": departure_s}, note


def _mission_items(pid: str, vtype: str, limits: FirmwareLimits, route: MissionRoute, alt: float,
                   start: datetime | None, finish: str,
                   airspeed: float | None = None) -> tuple[list[dict], dict, list[str]]:
    latlon = _latlon(route.lonlat, "route")
    (lat0, lon0), (lat1, lon1) = latlon[0], latlon[-1]
    items, notes = [], []
    if vtype in ("plane", "copter"):
        items.append(_at(MAV_CMD_NAV_TAKEOFF, TAKEOFF_PITCH_DEG if vtype == "plane" else 0.0, 0, 0, lat0, lon0, alt))
    elif vtype == "vtol":
        items.append(_at(MAV_CMD_NAV_VTOL_TAKEOFF, 0, 0, 0, lat0, lon0, alt))
    # In a flow a vehicle told a ground speed (boats, rovers, copters) gets each leg's
    # planned ground speed before that leg; a plane is told one equivalent airspeed
    # (``airspeed``: the planned true airspeed converted).
    ground = route.leg_ground_speeds() if SPEED_TYPE[vtype] == 1 else None
    told = float(route.speed_mps) if airspeed is None else float(airspeed)
    speeds = [told] * (len(latlon) - 1) if ground is None else [float(g) for g in ground]

    def speed_item(v):
        return _item(MAV_CMD_DO_CHANGE_SPEED, [SPEED_TYPE[vtype], v, -1, 0, 0, 0, 0], MAV_FRAME_MISSION)
    wait, what, note = _wait_item(pid, vtype, limits, float(route.departure_s), start, lat0, lon0, alt)
    if wait["command"] != MAV_CMD_NAV_LOITER_TIME:  # a loiter is itself at the start
        items.append(_at(MAV_CMD_NAV_WAYPOINT, 0, ACCEPTANCE_RADIUS_M, 0, lat0, lon0, alt))
    # The speed goes right after the first navigation item (the takeoff, or the waypoint at
    # the start): a DO item ahead of every NAV item runs when AUTO starts, in Rover's loiter
    # submode, which refuses it (ModeAuto::set_desired_speed; seen on SITL), while after a
    # NAV item it runs during that item (AP_Mission), as Plane, Copter and PX4 also take it.
    items.insert(1, speed_item(speeds[0] if speeds else told))
    items.append(wait)
    notes += [note] if note else []
    for k, (lat, lon) in enumerate(latlon[1:]):
        if ground is not None and k > 0 and speeds[k] != speeds[k - 1]:
            items.append(speed_item(speeds[k]))
        items.append(_at(MAV_CMD_NAV_WAYPOINT, 0, ACCEPTANCE_RADIUS_M, 0, lat, lon, alt))
    if finish == "loiter" or (finish == "land" and vtype in VEHICLE_TYPES["surface"]):
        items.append(_at(MAV_CMD_NAV_LOITER_UNLIM, 0, 0, 0, lat1, lon1, alt))
        if finish == "land":
            notes.append("surface vehicles cannot land: --finish land holds them at the finish (an unlimited loiter)")
    elif finish == "land":
        items.append(_at(MAV_CMD_NAV_VTOL_LAND if vtype == "vtol" else MAV_CMD_NAV_LAND, 0, 0, 0, lat1, lon1, 0.0))
    for n, item in enumerate(items, start=1):
        item["doJumpId"] = n
    return [dict(sorted(i.items())) for i in items], what, notes


#: (firmware, vehicle type) -> the firmware's default climb rate in a mission's takeoff
#: (m/s) and its parameter: how soon an aircraft can reach its start's altitude.
CLIMB_RATES = {("ardupilot", "plane"): (5.0, "TECS_CLMB_MAX"), ("ardupilot", "copter"): (2.5, "WPNAV_SPEED_UP"),
               ("px4", "plane"): (5.0, "FW_T_CLMB_MAX"), ("px4", "copter"): (3.0, "MPC_Z_V_AUTO_UP")}


def takeoff_note(pid: str, vtype: str, firmware: str, altitude_m: float, departure_s: float,
                 delay_s: float, absolute: bool = True) -> str | None:
    """A note for an aircraft that leaves later than the envelope's ``delay_s`` because of
    its climb: its mission starts at t = 0 with the takeoff, which takes at least the
    altitude over the firmware's default climb rate (:data:`CLIMB_RATES`). A wait that
    ends at the departure itself (``absolute``: a UTC time, or ``fly`` releasing it) makes
    up for the climb until then; one counted from reaching the start (seconds, a loiter)
    comes on top of the whole climb."""
    rate = CLIMB_RATES.get((firmware, vtype))
    if rate is None:
        return None
    climb = float(altitude_m) / rate[0]
    late = climb - float(departure_s) if absolute else climb
    if late <= delay_s:
        return None
    why = (f"departs {departure_s:.0f} s after the start, and its takeoff" if absolute else
           "waits for its departure from when it reaches its start, after its takeoff")
    return (f"{pid} {why} to {altitude_m:g} m takes at least {climb:.0f} s at {FIRMWARE_NAMES[firmware]}'s climb "
            f"rate ({rate[1]} {rate[0]:g} m/s): it leaves about {late:.0f} s late, more than the envelope's "
            f"{delay_s:g} s; start its mission that much before the others, or plan with a lower altitude")


def _loiter_notes(pid: str, vtype: str, limits: FirmwareLimits, route, fences: FittedFences, wait: dict,
                  finish: str, margins: Margins) -> list[str]:
    """A note for each circle a fixed wing flies beside its route that comes closer to its
    exported fences than the route may: the wait's loiter at the start (ArduPlane) and an
    unlimited loiter at the finish, both on WP_LOITER_RAD (the route's clearance is checked
    on its legs only)."""
    if vtype not in ("plane", "vtol"):
        return []
    where = [("start", route.xy[0])] if wait.get("kind") == "loiter" else []
    if finish == "loiter":
        where.append(("finish", route.xy[-1]))
    out = []
    angles = np.linspace(0.0, 2.0 * np.pi, 65)[:-1]
    for what, (x, y) in where:
        ring = np.column_stack([x + PLANE_LOITER_RADIUS_M * np.cos(angles), y + PLANE_LOITER_RADIUS_M * np.sin(angles)])
        clearance, nearest = route_clearance(np.vstack([ring, ring[:1]]), fences.keep_in, fences.keep_out)
        if clearance < margins.least:
            out.append(f"{pid} loiters at its {what} on a {PLANE_LOITER_RADIUS_M:g} m circle (WP_LOITER_RAD, "
                       f"the loiter's radius 0), which comes {clearance:.1f} m from its exported {nearest} where its "
                       f"route keeps {margins.least:.1f} m: lower WP_LOITER_RAD, or move the {what} further in")
    return out


def stored(lonlat) -> np.ndarray:
    """Lon/lat points (n, 2) as the autopilot holds them once sent: the file's degrees
    (:func:`file_degrees`) truncated toward 0 to :data:`STORED_DEG`, in QGroundControl's
    arithmetic (``int32(degrees * 1e7)``)."""
    return np.trunc(file_degrees(lonlat) * 1e7) / 1e7


def _written(geo: dict, follow: bool):
    """A fence's ring as ArduPilot and PX4 read it once written in lon/lat (each vertex
    stored to 1e-7 degree: :func:`stored`; each side straight in lon/lat), and its vertices as written
    (:func:`lonlat_ring`)."""
    def written(ring):
        lonlat = lonlat_ring(ring, geo, follow=follow)
        return read_ring(stored(lonlat), geo), len(lonlat)

    return written


def _fitted_route(vehicle, mode, geo, keep_in, keep_out, limits, margins, return_point, pid, start: int = 0):
    """The mission route and its fences, both as the firmware reads them (each leg and
    side straight in lon/lat, which bows on the plane): the route's chords of its arcs
    and the points put into its long legs (:func:`mission_route`) tighten until it
    keeps the margin, from ``ARC_TOLERANCES_M[start]`` on. Fences are written with their
    own vertices first; when the route comes too close to one as read (a side drawn
    straight on the plane), or no corridor fits, with points put into the sides of every
    fence (:func:`lonlat_ring`)."""
    for k, tol in enumerate(ARC_TOLERANCES_M[start:], start):
        route = mission_route(vehicle, mode, geo=geo, tolerance_m=tol)
        flown = read_ring(stored(route.lonlat), geo, closed=False)  # its legs as flown: straight in lon/lat
        for follow in (False, True):
            try:
                return route, fit_fences(keep_in, keep_out, flown, limits, margins=margins,
                                         return_point=return_point, who=pid, written=_written(geo, follow))
            except RouteTooClose:
                if follow and k == len(ARC_TOLERANCES_M) - 1:
                    raise
            except ScenarioError:  # no corridor fits: with points put into the sides, or give up
                if follow:
                    raise


def flown_deviation(vehicle, route: MissionRoute, geo: dict) -> float:
    """How far, metres, a vehicle flying its mission is from where the check had it, at
    the same moment of its schedule (or the same progress, under any speed factor).

    The mission as flown: its points as the autopilot stores them (:func:`stored`), each
    leg straight in lon/lat (followed on the plane within
    :data:`~swarmplan.io.geo.EDGE_TOLERANCE_M`, as :func:`~swarmplan.io.geo.read_ring`
    does), passed at the times the route gives its points, uniformly along each leg.
    Both motions are linear between the times either passes a point, so their distance
    is largest at one of those times: the maximum over them is exact for that polyline.
    """
    lonlat = stored(route.lonlat)
    local = geo["local_crs"]
    pts, _, at = follow_edges(from_geographic(lonlat, geo), lonlat, local, WGS84, straight="other", closed=False)
    flown_t = np.interp(at, np.arange(len(route.arrival_s)), np.asarray(route.arrival_s, dtype=float))
    checked, checked_t = np.asarray(vehicle.checked_path, dtype=float), vehicle.passing_times()
    if len(checked) < 2:
        checked, checked_t = np.repeat(checked[:1], 2, axis=0), np.repeat(checked_t[:1], 2)
    when = np.union1d(flown_t, checked_t)
    return float(np.hypot(*(positions_passing(pts, flown_t, when) - positions_passing(checked, checked_t, when)).T)
                 .max(initial=0.0))


def _pairs_flown_too_close(mission, deviation: np.ndarray) -> list[tuple[int, str, float, float]]:
    """Pairs the check passes that their missions as flown may break: (pair, "collision"
    or "communication", metres the two may move, metres the check leaves) each.

    Each vehicle of a pair may be :func:`flown_deviation` from where the check had it;
    as for the fences, :data:`MARGIN_TOLERANCE_M` of it is allowed each (the planner's
    clearance; the autopilot's storage moves a point by up to 1.1 cm a coordinate).
    """
    lim = mission.limits
    move = deviation[lim.pair_i] + deviation[lim.pair_j]
    allowed = 2.0 * MARGIN_TOLERANCE_M + lim.tighten_m  # the check's own tightening covers as much
    col_left, link_left = lim.margins(mission.min_distance_m, mission.max_distance_m)  # as checked, >= 0 if held
    out = []
    for q in np.flatnonzero(move > allowed):
        for kind, left, has in (("collision", col_left[q], lim.has_separation[q]),
                                ("communication", link_left[q], lim.has_range[q])):
            if has and 0.0 <= left < move[q] - allowed:
                out.append((int(q), kind, float(move[q]), float(left + allowed)))
    return out


def planned_margins(keep_in: dict | None, keep_out: list[dict], margin_m: float | None = None) -> Margins:
    """The clearance a route must keep from each fence as exported.

    Parameters
    ----------
    keep_in, keep_out : dict, list of dict
        The fences as written (:func:`swarmplan.io.margins.written_fence`, with ``margin_m``).
    margin_m : float, optional
        ``--margin``: this clearance from every fence. Default: each fence's planned
        margin (for a reopened chart fence the part taken out, ``m'``) less
        :data:`MARGIN_TOLERANCE_M`; 0 for a fence exported with all its margin in it.
    """
    if margin_m is not None:
        return Margins.uniform(margin_m, len(keep_out), "--margin")

    def need(f):
        return max(0.0, float(f.get("margin_m") or 0.0) - MARGIN_TOLERANCE_M) if f else 0.0

    return Margins(need(keep_in), tuple(need(f) for f in keep_out),
                   f"its planned fence margin less {MARGIN_TOLERANCE_M:g} m; --margin overrides")


def _qgc_extras(spec: dict, domain: str, limits: FirmwareLimits, pid: str):
    """(breach return or None, rally points) of a domain's QGroundControl source, checked against the limits."""
    record = spec.get("qgc") if isinstance(spec.get("qgc"), dict) else {}
    breach = record.get("breach_return")
    rally = record.get("rally_points") or []
    if not isinstance(rally, list):
        raise ScenarioError(f"domains.{domain}.qgc.rally_points: must be a list of [lon, lat, alt], got {brief(rally)}")
    for what, pts in (("breach_return", [breach] if breach is not None else []), ("rally_points", rally)):
        for k, p in enumerate(pts):
            if not (isinstance(p, (list, tuple)) and len(p) == 3):
                raise ScenarioError(f"domains.{domain}.qgc.{what}[{k}]: must be [lon, lat, alt]")
            checked_lonlat([p[:2]], f"domains.{domain}.qgc.{what}[{k}]")
            if not (isinstance(p[2], (int, float)) and math.isfinite(p[2])):
                raise ScenarioError(f"domains.{domain}.qgc.{what}[{k}]: altitude must be a finite number of metres")
    if len(rally) > limits.rally_points_max:
        raise ScenarioError(f"{pid}: its domain {domain!r} has {len(rally)} rally points, "
                            f"{limits.label} stores at most {limits.rally_points_max}")
    return breach, rally


def _outside_notes(fences: FittedFences, breach, rally, geo: dict) -> list[str]:
    """Notes on a breach return or rally points outside the exported free space."""
    free = None
    notes = []
    for what, pts in (("its breach return point", [breach] if breach is not None else []),
                      ("some rally points", rally)):
        if not pts:
            continue
        if free is None:
            free = free_space(fences.keep_in, fences.keep_out)
        xy = from_geographic(np.asarray([p[:2] for p in pts], dtype=float), geo)
        if not all(free.covers(shapely.Point(q)) for q in xy):
            where = "its fences" if fences.corridor_m is None else "its fences (cut to the corridor around its route)"
            notes.append(f"{what} lie outside the free space of {where}: a vehicle sent there leaves the fence")
    return notes


def _margin_notes(mission, domain: str, keep_in: dict | None, keep_out: list[dict]) -> list[str]:
    """Notes on margins still inside exported fences, and on a plan made with other margins."""
    notes = []
    inside = [f for f in [keep_in, *keep_out] if (f or {}).get("margin_inside_m")]
    if any(not f["margin_m"] for f in inside):
        notes.append("some chart fences are exported with their margin in them (a chart's outline is not kept; "
                     "margin within its simplify_m, or a keep-out too thin to shrink): routes keep that margin "
                     "from the chart, and only the planner's slack from the exported fence")
    elif inside:
        least = min(f["margin_m"] for f in inside)
        notes.append(f"chart fences are exported moved back toward the chart by {least:.2f} m or more of their "
                     "margin (its margin less simplify_m and a 2.5 % tolerance; inside the chart's water, "
                     "around its land): routes keep that from them")
    def applied(f):  # the margin resolution applied (taken out again, or still inside)
        return 0.0 if f is None else f["margin_m"] + f.get("margin_inside_m", 0.0)

    planned = (mission.planned_fence_margins_m or mission.fence_margins_m or {}).get(domain)
    now = [applied(keep_in)] + [applied(f) for f in keep_out]
    was = [planned.get("keep_in", 0.0), *planned.get("keep_out", [])] if isinstance(planned, dict) else now
    if len(was) != len(now) or not np.allclose(was, now, rtol=0, atol=1e-9):
        notes.append(f"domain {domain!r}: the plan was made with other fence margins than the scenario's "
                     "(plan.fence_margins_m): the export checks the scenario's; swarmplan check tells whether "
                     "the plan keeps them")
    return notes


def vehicle_missions(scenario: dict, plan, geo: dict, *, firmware: str = DEFAULT_FIRMWARE,
                     start_time: datetime | None = None, finish: str = "none", margin_m: float | None = None,
                     fence_items: int | None = None, air_temp_c: float = ISA_TEMP_C,
                     released: bool = False) -> list[VehicleMission]:
    """Every vehicle's mission and fences, checked against the firmware (nothing written).

    The fences exported are the domain's fences as written, before their margins
    (:func:`swarmplan.io.margins.written_fence`): the firmware enforces the real
    boundary, and the route is checked to keep its planned margin from it.

    Parameters
    ----------
    scenario : dict
        Basic-form scenario (its fences and QGroundControl records).
    plan : Mission, or a plan checked against the scenario (:func:`swarmplan.io._common.as_mission`)
        Every vehicle's kind, type, altitude, route and schedule come from the check.
    geo : dict
        ``geo`` block (see :func:`export_qgc_plans`).
    firmware : str
        ``"ardupilot"`` or ``"px4"`` (:data:`swarmplan.io.firmware.LIMITS`).
    start_time : datetime, optional
        UTC of the plan's t = 0.
    finish : str
        ``"none"``, ``"loiter"`` or ``"land"``.
    margin_m : float, optional
        Clearance each route must keep from every exported fence, metres. Default: the
        plan's own margin of each fence, less :data:`MARGIN_TOLERANCE_M`
        (:func:`planned_margins`).
    fence_items : int, optional
        Overrides the firmware's fence item limit.
    air_temp_c : float
        Air temperature at sea level, degrees C: planes and VTOL are told the equivalent
        airspeed of their planned true airspeed at their altitude in that air
        (:func:`swarmplan.io.params.equivalent_airspeed`). Default: the standard 15.
    released : bool
        Each wait is ended at its departure by the ground station (``swarmplan fly``), not
        by the vehicle (its takeoff's time is then made up for: :func:`takeoff_note`).

    Raises
    ------
    ScenarioError
        A vehicle's fences, rally points or mission do not fit, its route is too close
        to its fences, a pair the check passes that the missions as flown may break
        (:func:`flown_deviation`), bad lon/lat in the plan, an unknown option.
    """
    air_temp_c = check_air_temp(air_temp_c)
    if finish not in FINISHES:
        raise ScenarioError(f"--finish: {finish!r} is not one of {', '.join(FINISHES)}")
    if margin_m is not None and not (isinstance(margin_m, (int, float)) and math.isfinite(margin_m)
                                     and 0 <= margin_m <= 10_000):
        raise ScenarioError(f"--margin: must be a number of metres from 0 to 10000, not {margin_m!r}")
    mission = as_mission(scenario, plan)
    _timed_for(mission, firmware)
    fitted = _fitted_routes(scenario, mission, geo, firmware, fence_items, margin_m)
    missions = []
    for vehicle, (route, fences, limits, margins, breach, rally) in zip(mission.vehicles, fitted):
        pid, domain, vtype = vehicle.id, vehicle.domain, vehicle.vehicle_type
        keep_in, keep_out = written_fences(scenario, domain)
        alt = vehicle.altitude_m
        if not SPEED_TYPE[vtype] and not alt <= TROPOPAUSE_M:
            raise ScenarioError(f"{pid}: altitude_m {alt:g}: its equivalent airspeed is worked out in the standard "
                                f"atmosphere's troposphere, up to {TROPOPAUSE_M:g} m")
        airspeed = None if SPEED_TYPE[vtype] else round(equivalent_airspeed(route.speed_mps, alt, air_temp_c), 3)
        items, wait, notes = _mission_items(pid, vtype, limits, route, alt, start_time, finish, airspeed)
        if airspeed is not None:
            notes.append("aircraft are told equivalent airspeeds (what the pitot holds): each planned true "
                         f"airspeed at its altitude in {air_temp_c:g} degree C air at sea level (--air-temp; "
                         "AIRSPEED_CRUISE in each <id>.param)")
        if fences.clearance_m < limits.fence_margin_default_m:
            notes.append(f"some routes keep less than {FIRMWARE_NAMES[limits.firmware]}'s default fence margin "
                         f"({limits.fence_margin_default_m:g} m, FENCE_MARGIN) from their exported fences (their "
                         "planned margin is smaller, or a chart's margin is inside its exported fence): the vehicle "
                         "may breach at the firmware's margin there; plan with fence_margin_m of at least "
                         f"{limits.fence_margin_default_m:g} m, or lower FENCE_MARGIN")
        notes += _loiter_notes(pid, vtype, limits, route, fences, wait, finish, margins)
        climb = takeoff_note(pid, vtype, firmware, alt, float(route.departure_s), float(mission.tolerance[0]),
                             absolute=released or wait["kind"] == "utc")
        notes += [climb] if climb else []
        notes += _outside_notes(fences, breach, rally, geo) + _margin_notes(mission, domain, keep_in, keep_out)
        if breach is not None and not limits.uses_breach_return:
            notes.append(f"{FIRMWARE_NAMES[limits.firmware]} stores the breach return point as a fence item but does "
                         "not fly to it")
        if len(items) + 1 > limits.mission_items_max:  # the home position is item 0 on the vehicle
            raise ScenarioError(f"{pid}: its mission has {len(items)} items and the home position, "
                                f"{limits.label} holds {limits.mission_items_max}")
        params = vehicle_parameters(firmware, vtype, float(route.speed_mps if airspeed is None else airspeed),
                                    fences.clearance_m, ACCEPTANCE_RADIUS_M, air_temp_c)
        told = None if airspeed is None else {"true_mps": float(route.speed_mps), "equivalent_mps": airspeed,
                                              "air_temp_c": air_temp_c}
        missions.append(VehicleMission(pid, domain, vtype, limits, route, fences, alt, items, wait, notes,
                                       breach, rally, mission.feasible, mission.warning(), params, told))
    return missions


def _fitted_routes(scenario: dict, mission, geo: dict, firmware: str, fence_items, margin_m) -> list[tuple]:
    """Every vehicle's mission route and fences (:func:`_fitted_route`), with the pairs
    checked as flown: a vehicle in a pair its missions may break
    (:func:`_pairs_flown_too_close`) gets its route again at the next tolerance.
    Returns (route, fences, limits, margins, breach return, rally points) per vehicle.

    Raises
    ------
    ScenarioError
        A pair the check passes that its missions may break at the finest tolerance.
    """
    mode = mission.constraint_mode
    parts, level = [], np.zeros(len(mission.vehicles), dtype=int)
    for vehicle in mission.vehicles:
        limits = firmware_limits(firmware, vehicle.vehicle_type, fence_items=fence_items)
        keep_in, keep_out = written_fences(scenario, vehicle.domain)
        breach, rally = _qgc_extras(scenario["domains"][vehicle.domain], vehicle.domain, limits, vehicle.id)
        parts.append((keep_in, keep_out, limits, planned_margins(keep_in, keep_out, margin_m), breach, rally))

    def fit(k: int):
        keep_in, keep_out, limits, margins, breach, _ = parts[k]
        v = mission.vehicles[k]
        return _fitted_route(v, mode, geo, keep_in, keep_out, limits, margins, breach is not None, v.id, level[k])

    out = [fit(k) for k in range(len(parts))]
    deviation = np.array([flown_deviation(v, r, geo) for v, (r, _) in zip(mission.vehicles, out)])
    while True:
        bad = _pairs_flown_too_close(mission, deviation)
        if not bad:
            break
        lim = mission.limits
        again = sorted({int(k) for q, *_ in bad for k in (lim.pair_i[q], lim.pair_j[q])
                        if level[k] < len(ARC_TOLERANCES_M) - 1})
        if not again:
            q, kind, move, left = bad[0]
            a, b = mission.vehicles[lim.pair_i[q]].id, mission.vehicles[lim.pair_j[q]].id
            what = "separation" if kind == "collision" else "link range"
            raise ScenarioError(f"{a}-{b}: flown as exported (each leg straight in lon/lat, points stored to 1e-7 "
                                f"degree) the two may be {move:.3f} m from where the check had them, more than the "
                                f"{left:.3f} m it leaves them within their {what}: plan with more room between them")
        for k in again:
            level[k] += 1
            out[k] = fit(k)
            deviation[k] = flown_deviation(mission.vehicles[k], out[k][0], geo)
    return [(route, fences, p[2], p[3], p[4], p[5]) for (route, fences), p in zip(out, parts)]


def _timed_for(mission, firmware: str) -> None:
    """Refuse a schedule timed by another firmware's vehicle model than ``firmware``'s.

    Under ``timing: dynamics`` the check times every leg with ArduPilot's defaults
    (:func:`swarmplan.dynamics.dynamics_for`) and the platform's overrides; a vehicle
    whose firmware ramps or corners otherwise (PX4's copters) would not fly the checked
    schedule.
    """
    from dataclasses import asdict

    from swarmplan.dynamics import dynamics_for

    sc = mission.scenario
    if sc.timing != "dynamics" or firmware == "ardupilot":
        return
    for p, vehicle in zip(sc.platforms, mission.vehicles):
        over = p.dynamics.model_dump() if p.dynamics is not None else None
        checked = asdict(dynamics_for(vehicle.vehicle_type, "ardupilot", over))
        flown = asdict(dynamics_for(vehicle.vehicle_type, firmware, over))
        differ = {k: v for k, v in flown.items() if k != "sources" and v != checked[k]}
        if differ:
            values = ", ".join(f"{k} {v:g}" for k, v in differ.items())
            raise ScenarioError(f"{vehicle.id}: its schedule is timed by ArduPilot's {vehicle.vehicle_type} model "
                                f"(timing: dynamics), and {FIRMWARE_NAMES[firmware]}'s differs ({values}): give the "
                                "platform those values in its dynamics and plan again, or export for ArduPilot")


def qgc_plan_dict(mission: VehicleMission, geo: dict, *, scenario_name: str | None = None,
                  start_time: datetime | None = None) -> dict:
    """The ``.plan`` JSON of one vehicle's mission (see the module notes for the keys)."""
    firmware = mission.limits.firmware
    route = mission.route
    return {
        "fileType": "Plan",
        "geoFence": qgc_geofence(mission.fences.keep_in, mission.fences.keep_out, geo, mission.breach_return),
        "groundStation": "QGroundControl",
        "mission": {
            "cruiseSpeed": route.speed_mps,
            "firmwareType": MAV_AUTOPILOT[firmware],
            "hoverSpeed": route.speed_mps,
            "items": mission.items,
            "plannedHomePosition": [*_latlon(route.lonlat[:1], "route")[0], 0.0],
            "vehicleType": MAV_TYPE[mission.vehicle_type],
            "version": 2,
        },
        "rallyPoints": {"points": [_latlon_alt(p) for p in mission.rally_points], "version": 2},
        "swarmplan": {
            "scenario": scenario_name,
            "platform": mission.id,
            "domain": mission.domain,
            "vehicle_type": mission.vehicle_type,
            "firmware": firmware,
            "start_time": utc(start_time, 0.0) or None,
            "departure_s": route.departure_s,
            "arrival_s": float(route.arrival_s[-1]),
            "travel_time_s": float(route.arrival_s[-1] - route.departure_s),
            "wait": mission.wait,
            "airspeed": mission.airspeed,
            "waypoint_arrival_s": np.round(route.arrival_s, 3).tolist(),
            "plan_feasible": mission.plan_feasible,
            "warning": mission.warning,
        },
        "version": 1,
    }


def plan_file_names(ids) -> list[str]:
    """``<platform-id>.plan`` per id, unsafe characters replaced; never two alike.

    Ids that would share a name (``a/b`` and ``a_b``, or ``A1`` and ``a1`` on a
    case-insensitive disk) or need shortening get ``-`` and 8 hex digits of a hash of
    the id, so every vehicle keeps its own file and the names do not depend on order.
    """
    ids = [str(i) for i in ids]
    base = [re.sub(r"[^A-Za-z0-9._-]", "_", i)[:100] or "_" for i in ids]
    seen: dict[str, int] = {}
    for b in base:
        seen[b.lower()] = seen.get(b.lower(), 0) + 1
    names = [f"{b}-{hashlib.sha1(i.encode()).hexdigest()[:8]}" if seen[b.lower()] > 1 or len(i) > 100 else b
             for i, b in zip(ids, base)]
    if len({n.lower() for n in names}) != len(names):
        raise ScenarioError("platforms: ids map to the same export file name; rename them")
    return [n + ".plan" for n in names]


#: Columns of :func:`fence_cells`, in order (the export's table): id, vehicle type, the
#: fence as polygons/vertices/circles before -> after fitting, how it was fitted, fence
#: items and bytes used of the firmware's, the route's clearance from the exported
#: fences and the least needed (metres), the nearest fence, the mission's items.
FENCE_COLUMNS = ("id", "type", "fence p/v/c", "fitted", "items", "bytes", "clear m", "need m", "nearest", "mission")


def _fence_words(m: VehicleMission) -> tuple[str, str, str]:
    """(how the fence was fitted, its storage, its breach return and rally points) in words."""
    f, lim = m.fences, m.limits
    how = "as in the scenario" if f.corridor_m is None else f"within {f.corridor_m:g} m of its route"
    if f.hulls:
        how += f", {f.hulls} islands simplified outward"
    storage = "" if f.storage_bytes is None else f", {f.storage_bytes}/{lim.fence_storage_bytes} bytes"
    extras = (" with its breach return point" if f.return_point else "") + \
        (f"; {len(m.rally_points)} rally points" if m.rally_points else "")
    return how, storage, extras


def fence_cells(m: VehicleMission) -> dict[str, str]:
    """One vehicle's row of the export's table, by :data:`FENCE_COLUMNS` (short words)."""
    f, lim = m.fences, m.limits
    (bp, bv, bc), (ap, av, ac) = f.before, f.after
    how = "as written" if f.corridor_m is None else f"{f.corridor_m:g} m corridor"
    how += f", {f.hulls} hulls" if f.hulls else ""
    how += ", return point" if f.return_point else ""
    how += f", {len(m.rally_points)} rally" if m.rally_points else ""
    return {"id": m.id, "type": m.vehicle_type, "fence p/v/c": f"{bp}/{bv}/{bc} -> {ap}/{av}/{ac}", "fitted": how,
            "items": f"{f.items}/{lim.fence_items_max}",
            "bytes": "" if f.storage_bytes is None else f"{f.storage_bytes}/{lim.fence_storage_bytes}",
            "clear m": f"{f.clearance_m:.2f}", "need m": f"{f.margins.least:g}", "nearest": str(f.nearest),
            "mission": str(len(m.items))}


def fence_report(m: VehicleMission) -> str:
    """One line: the vehicle's fence before and after fitting, and its route's clearance."""
    f, lim = m.fences, m.limits
    (bp, bv, bc), (ap, av, ac) = f.before, f.after
    how, storage, extras = _fence_words(m)
    return (f"{m.id} ({m.vehicle_type}, {lim.label}): fence {bp} polygons/{bv} vertices/{bc} circles -> "
            f"{ap}/{av}/{ac} ({how}); {f.items}/{lim.fence_items_max} items{storage}{extras}; "
            f"route clearance {f.clearance_m:.2f} m ({f.nearest}), >= {f.margins.least:g} m needed; "
            f"{len(m.items)} mission items")


def mission_notes(missions: list[VehicleMission]) -> dict[str, list[str]]:
    """Every note of the missions, once (:data:`INCLUSION_NOTE` first) -> the ids it concerns."""
    notes: dict[str, list[str]] = {INCLUSION_NOTE: [m.id for m in missions]}
    for firmware in sorted({m.limits.firmware for m in missions}):
        notes[parameter_notes(firmware)[0]] = [m.id for m in missions if m.limits.firmware == firmware]
    for m in missions:
        for n in m.notes:
            ids = notes.setdefault(n, [])
            if m.id not in ids:
                ids.append(m.id)
    return notes


def export_qgc_plans(
    scenario: dict,
    plan,
    out_dir,
    *,
    base_dir=None,
    firmware: str = DEFAULT_FIRMWARE,
    start_time: datetime | None = None,
    finish: str = "none",
    margin_m: float | None = None,
    fence_items: int | None = None,
    air_temp_c: float = ISA_TEMP_C,
    schedule: bool = True,
    crs: str | None = None,
    report: list | None = None,
) -> list[Path]:
    """Write one QGroundControl ``.plan`` per vehicle (and ``schedule.csv``, ``waypoints.csv``).

    Parameters
    ----------
    scenario : dict
        The scenario (basic form with ``geo``, or raw with ``crs``: it is resolved).
    plan : Mission, or a plan (docs/plan-schema.md) checked against the scenario
        (:func:`swarmplan.io._common.as_mission`): every number is the check's.
    out_dir : str or Path
        Output directory (created).
    base_dir : Path, optional
        Where a raw scenario's chart files are (default: current directory).
    firmware, start_time, finish, margin_m, fence_items, air_temp_c
        See :func:`vehicle_missions`.
    schedule : bool
        Also write ``schedule.csv`` (per vehicle) and ``waypoints.csv`` (per waypoint).
    crs : str, optional
        For a scenario without ``geo``: the CRS its local metres are in.
    report : list, optional
        Receives one line per vehicle (:func:`fence_report`) and the notes.

    Returns
    -------
    list of Path
        The ``.plan`` files in plan order, then the CSV files if written. Every
        mission is built and checked before the first file is written, and the files
        move into ``out_dir`` together or not at all
        (:func:`swarmplan.files.staged_folder`: an earlier export's files it does not
        write again are removed with them).
    """
    scenario, mission, geo = export_inputs(scenario, plan, base_dir, crs, "QGroundControl export")
    missions = vehicle_missions(scenario, mission, geo, firmware=firmware, start_time=start_time, finish=finish,
                                margin_m=margin_m, fence_items=fence_items, air_temp_c=air_temp_c)
    out_dir = Path(out_dir)
    # all the files move in together, or none (as swarmplan export writes them)
    with staged_folder(out_dir, kind="export") as staging:
        written = write_qgc_plans(missions, geo, staging, scenario_name=mission.name, start_time=start_time,
                                  report=report)
        if schedule:
            written += export_schedule_files(mission, staging, geo=geo, start_time=start_time,
                                             routes={m.id: m.route for m in missions})
    return [out_dir / p.name for p in written]


def write_qgc_plans(missions: list[VehicleMission], geo: dict, out_dir, *, scenario_name: str | None = None,
                    start_time: datetime | None = None, report: list | None = None) -> list[Path]:
    """Write the ``.plan`` files of :func:`vehicle_missions` (names from :func:`plan_file_names`),
    each with its ``.param`` file (:func:`param_file_text`) beside it.

    ``report`` receives one line per vehicle (:func:`fence_report`) and the notes.
    """
    names = plan_file_names(m.id for m in missions)
    docs = [json.dumps(qgc_plan_dict(m, geo, scenario_name=scenario_name, start_time=start_time), indent=4,
                       allow_nan=False) + "\n" for m in missions]
    if report is not None:
        report += [fence_report(m) for m in missions]
        report += ["note: " + n for n in mission_notes(missions)]
    out_dir = Path(out_dir)
    written = [write_text_atomic(out_dir / name, doc) for name, doc in zip(names, docs)]
    for m, name in zip(missions, names):
        header = [f"{m.id}: {m.limits.label} parameters the swarmplan mission {name} assumes",
                  f"load with MAVProxy: param load {name[:-5]}.param", *([m.warning] if m.warning else [])]
        written.append(write_text_atomic(out_dir / (name[:-5] + ".param"), param_file_text(m.params, header)))
    return written
