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
A mission has no start time, so a vehicle's departure time goes into an extra
top-level ``"swarmplan"`` object (kept by QGC on load, dropped on re-save) and
into ``schedule.csv`` next to the plans.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import shapely

from swarmplan.files import write_text_atomic
from swarmplan.io._common import domain_fences, export_inputs, path_lonlat
from swarmplan.io.geo import to_geographic
from swarmplan.io.qgc_import import MAV_CMD_NAV_WAYPOINT, import_qgc_fences, read_qgc_mission
from swarmplan.io.schedule import export_schedule_csv
from swarmplan.scenario import default_kind

__all__ = ["export_qgc_plans", "import_qgc_fences", "qgc_geofence", "qgc_plan_dict", "read_qgc_mission"]

MAV_FRAME_GLOBAL_RELATIVE_ALT = 3
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_TYPE_FIXED_WING = 1
MAV_TYPE_QUADROTOR = 2
MAV_TYPE_SURFACE_BOAT = 11
# QGC's default fence action (QGCFenceCircle.h: DEFAULT_FENCE_ACTION = 2).
_QGC_DEFAULT_FENCE_ACTION = 2


# --------------------------------------------------------------------------- export


def _latlon(lonlat) -> list[list[float]]:
    """[[lon, lat], ...] -> QGC's [[lat, lon], ...], rounded to 1e-9 degree (0.1 mm)."""
    return np.round(np.asarray(lonlat, dtype=float).reshape(-1, 2)[:, ::-1], 9).tolist()


def _qgc_fence_item(fence: dict, inclusion: bool, geo: dict) -> tuple[str, dict]:
    """A swarmplan fence (local metres) as a QGC polygon or circle item."""
    if fence["type"] == "circle":
        center = _latlon(to_geographic([fence["center"]], geo))[0]
        # The local plane is conformal and centred: its scale error is < 1e-5, so
        # the radius in metres carries over as is.
        item = {"circle": {"center": center, "radius": float(fence["radius"])}, "inclusion": inclusion, "version": 1}
        return "circles", item
    lonlat = to_geographic(fence["points"], geo)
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


def qgc_geofence(scenario: dict, domain: str, geo: dict) -> dict:
    """The ``geoFence`` object (version 2) of one domain of a basic-form scenario."""
    keep_in, keep_out = domain_fences(scenario, domain)
    fence = {"circles": [], "polygons": [], "version": 2}
    for f, inclusion in ([(keep_in, True)] if keep_in else []) + [(f, False) for f in keep_out]:
        key, item = _qgc_fence_item(f, inclusion, geo)
        fence[key].append(item)
    return fence


def _waypoint_item(n: int, lon: float, lat: float, alt: float) -> dict:
    # params: hold 0 s, acceptance radius 0 (firmware default), pass through,
    # yaw NaN (= unchanged; QGC writes null), lat, lon, altitude above home.
    return {
        "autoContinue": True,
        "command": MAV_CMD_NAV_WAYPOINT,
        "doJumpId": n,
        "frame": MAV_FRAME_GLOBAL_RELATIVE_ALT,
        "params": [0, 0, 0, None, float(lat), float(lon), float(alt)],
        "type": "SimpleItem",
    }


def qgc_plan_dict(
    scenario: dict,
    platform: dict,
    geo: dict,
    *,
    firmware_type: int = MAV_AUTOPILOT_ARDUPILOTMEGA,
    air_vehicle_type: int = MAV_TYPE_FIXED_WING,
    scenario_name: str | None = None,
) -> dict:
    """The ``.plan`` JSON of one plan platform (see the module notes for the keys).

    Parameters
    ----------
    scenario : dict
        Basic-form scenario (with ``geo``).
    platform : dict
        One entry of ``plan["platforms"]``.
    geo : dict
        The ``geo`` block.
    firmware_type : int
        MAV_AUTOPILOT (3 ArduPilot, 12 PX4).
    air_vehicle_type : int
        MAV_TYPE of platforms of an air domain (a surface domain, see the domain's
        ``kind``, gives 11 surface boat at altitude 0): 1 fixed wing (default: 20-30 m/s with turn
        radii of tens of metres is a fixed-wing profile) or 2 quadrotor.
    """
    domain = platform.get("domain")
    spec = (scenario.get("domains") or {}).get(domain) or {}
    if (spec.get("kind") or default_kind(domain)) == "surface":
        vehicle_type, altitude = MAV_TYPE_SURFACE_BOAT, 0.0
    else:
        vehicle_type = air_vehicle_type
        altitude = float(spec.get("altitude_m", 0.0))
    lonlat = path_lonlat(platform, geo)
    speed = platform.get("speed_mps")
    if speed is None:
        speed = next((p.get("speed_mps") for p in scenario.get("platforms", []) if p.get("id") == platform.get("id")), None)
    speed = float(speed) if speed is not None else 0.0
    # Every path point, start included, is a waypoint: an airborne UAV's start is
    # a point to fly to at mission altitude, and a boat's start is its home.
    items = [_waypoint_item(n, lon, lat, altitude) for n, (lat, lon) in enumerate(_latlon(lonlat), start=1)]
    return {
        "fileType": "Plan",
        "geoFence": qgc_geofence(scenario, domain, geo),
        "groundStation": "QGroundControl",
        "mission": {
            "cruiseSpeed": speed,
            "firmwareType": int(firmware_type),
            "hoverSpeed": speed,
            "items": items,
            "plannedHomePosition": [*_latlon(lonlat[:1])[0], 0.0],
            "vehicleType": int(vehicle_type),
            "version": 2,
        },
        "rallyPoints": {"points": [], "version": 2},
        "swarmplan": {
            "scenario": scenario_name,
            "platform": platform.get("id"),
            "domain": domain,
            "departure_s": platform.get("departure_s"),
            "arrival_s": platform.get("arrival_s"),
            "travel_time_s": platform.get("travel_time_s"),
        },
        "version": 1,
    }


def plan_file_name(platform_id) -> str:
    """``<platform-id>.plan`` with characters unsafe in file names replaced."""
    return re.sub(r"[^A-Za-z0-9._-]", "_", str(platform_id)) + ".plan"


def export_qgc_plans(
    scenario: dict,
    plan: dict,
    out_dir,
    *,
    base_dir=None,
    firmware_type: int = MAV_AUTOPILOT_ARDUPILOTMEGA,
    air_vehicle_type: int = MAV_TYPE_FIXED_WING,
    schedule: bool = True,
    crs: str | None = None,
) -> list[Path]:
    """Write one QGroundControl ``.plan`` per vehicle (and ``schedule.csv``).

    Parameters
    ----------
    scenario : dict
        The scenario (basic form with ``geo``, or raw with ``crs``: it is resolved).
    plan : dict
        A plan (docs/plan-schema.md); ``path_lonlat`` is used if present.
    out_dir : str or Path
        Output directory (created).
    base_dir : Path, optional
        Where a raw scenario's chart files are (default: current directory).
    firmware_type, air_vehicle_type : int
        See :func:`qgc_plan_dict`.
    schedule : bool
        Also write ``schedule.csv`` (departure times; QGC missions have none).
    crs : str, optional
        For a scenario without ``geo``: the CRS its local metres are in.

    Returns
    -------
    list of Path
        The ``.plan`` files in plan order, then ``schedule.csv`` if written.
    """
    scenario, plan, geo = export_inputs(scenario, plan, base_dir, crs, "QGroundControl export")
    out_dir = Path(out_dir)
    name = plan.get("scenario") or scenario.get("name")
    written = []
    for platform in plan.get("platforms", []):
        data = qgc_plan_dict(
            scenario, platform, geo, firmware_type=firmware_type, air_vehicle_type=air_vehicle_type, scenario_name=name
        )
        written.append(write_text_atomic(out_dir / plan_file_name(platform.get("id")), json.dumps(data, indent=4) + "\n"))
    if schedule:
        written.append(export_schedule_csv(plan, out_dir / "schedule.csv"))
    return written
