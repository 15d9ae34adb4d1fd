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
from shapely.geometry import Point, Polygon

from swarmplan.errors import ScenarioError
from swarmplan.files import write_text_atomic
from swarmplan.io._common import domain_fences, export_inputs, path_lonlat
from swarmplan.io.charts import polygons_of, ring_points
from swarmplan.io.geo import WGS84, choose_local_plane, to_geographic, transform_xy
from swarmplan.io.schedule import export_schedule_csv

MAV_CMD_NAV_WAYPOINT = 16
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_TYPE_FIXED_WING = 1
MAV_TYPE_QUADROTOR = 2
MAV_TYPE_SURFACE_BOAT = 11
# QGC's default fence action (QGCFenceCircle.h: DEFAULT_FENCE_ACTION = 2).
_QGC_DEFAULT_FENCE_ACTION = 2
# Inclusion circles are unioned as polygons with this many vertices.
_CIRCLE_VERTICES = 64


# --------------------------------------------------------------------------- import


def _load_plan(plan_path) -> tuple[dict, str]:
    path = Path(plan_path)
    name = path.name
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ScenarioError(f"{name}: file not found") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{name}: not a JSON file ({exc})") from None
    if not isinstance(data, dict) or data.get("fileType") != "Plan":
        raise ScenarioError(f"{name}: fileType: must be \"Plan\" (a QGroundControl .plan file)")
    return data, name


def _lonlat(latlon, field: str) -> list[float]:
    """QGC [lat, lon(, alt)] -> [lon, lat], checked."""
    if (
        not isinstance(latlon, list)
        or len(latlon) < 2
        or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in latlon[:2])
        or not (-90.0 <= latlon[0] <= 90.0 and -180.0 <= latlon[1] <= 180.0)
    ):
        raise ScenarioError(f"{field}: must be [latitude, longitude] in degrees, got {latlon!r}")
    return [float(latlon[1]), float(latlon[0])]


def _inclusion(item, field: str) -> bool:
    if not isinstance(item, dict):
        raise ScenarioError(f"{field}: must be an object")
    if not isinstance(item.get("inclusion"), bool):
        raise ScenarioError(f"{field}.inclusion: must be true or false")
    if item.get("version", 1) != 1:
        raise ScenarioError(f"{field}.version: {item.get('version')!r} not supported (QGC writes 1)")
    return item["inclusion"]


def _qgc_polygon(item, field: str) -> dict:
    pts = item.get("polygon")
    if not isinstance(pts, list):
        raise ScenarioError(f"{field}.polygon: must be a list of [latitude, longitude]")
    lonlat = [_lonlat(p, f"{field}.polygon[{k}]") for k, p in enumerate(pts)]
    if len(lonlat) > 1 and lonlat[0] == lonlat[-1]:
        lonlat = lonlat[:-1]  # tolerate a closed ring written by hand
    if len(lonlat) < 3:
        raise ScenarioError(f"{field}.polygon: needs at least 3 points")
    return {"type": "polygon", "points": lonlat}


def _qgc_circle(item, field: str) -> dict:
    circle = item.get("circle")
    if not isinstance(circle, dict):
        raise ScenarioError(f"{field}.circle: must be an object with center and radius")
    radius = circle.get("radius")
    if isinstance(radius, bool) or not isinstance(radius, (int, float)) or not radius > 0:
        raise ScenarioError(f"{field}.circle.radius: must be a number > 0 (metres)")
    return {"type": "circle", "center": _lonlat(circle.get("center"), f"{field}.circle.center"), "radius": float(radius)}


def _union_inclusions(fences: list[dict], name: str) -> tuple[dict, list[dict]]:
    """One keep-in from several inclusion fences, if their union is one polygon."""
    pts = [p for f in fences for p in (f["points"] if f["type"] == "polygon" else [f["center"]])]
    local = choose_local_plane(pts, WGS84)
    shapes = []
    for f in fences:
        if f["type"] == "polygon":
            shapes.append(shapely.make_valid(Polygon(transform_xy(f["points"], WGS84, local))))
        else:
            center = transform_xy([f["center"]], WGS84, local)[0]
            shapes.append(Point(center).buffer(f["radius"], quad_segs=_CIRCLE_VERTICES // 4))
    parts = polygons_of(shapely.union_all(shapes))
    if len(parts) != 1:
        raise ScenarioError(
            f"{name}: geoFence: {len(fences)} inclusion fences make {len(parts)} separate areas; "
            "swarmplan needs one keep-in per domain"
        )
    poly = parts[0]

    def back(ring):
        return transform_xy(ring_points(ring, decimals=6), local, WGS84).tolist()

    # Gaps enclosed by the union are not allowed either: they become keep-outs.
    holes = [{"type": "polygon", "points": back(h)} for h in poly.interiors]
    return {"type": "polygon", "points": back(poly.exterior)}, holes


def import_qgc_fences(plan_path) -> dict:
    """Read the geo-fence of a QGroundControl ``.plan`` file.

    Parameters
    ----------
    plan_path : str or Path
        A ``.plan`` file (geoFence version 2).

    Returns
    -------
    dict
        ``{"keep_in": fence or None, "keep_out": [fence, ...]}`` with fences in
        WGS84 lon/lat (for a scenario with ``"crs": "EPSG:4326"``):
        ``{"type": "polygon", "points": [[lon, lat], ...]}`` or
        ``{"type": "circle", "center": [lon, lat], "radius": metres}``.
        Inclusion fences (``inclusion: true``) give the keep-in; several are
        unioned, and must make one area. Exclusion fences are keep-outs.

    Raises
    ------
    ScenarioError
        Not a plan file, unsupported version, malformed fence, inclusion fences
        that make separate areas.
    """
    data, name = _load_plan(plan_path)
    fence = data.get("geoFence")
    if fence is None:
        return {"keep_in": None, "keep_out": []}
    if not isinstance(fence, dict):
        raise ScenarioError(f"{name}: geoFence: must be an object")
    if fence.get("version") != 2:
        raise ScenarioError(f"{name}: geoFence.version: {fence.get('version')!r} not supported (QGC writes 2)")
    inclusions: list[dict] = []
    exclusions: list[dict] = []
    for key, parse in (("polygons", _qgc_polygon), ("circles", _qgc_circle)):
        items = fence.get(key, [])
        if not isinstance(items, list):
            raise ScenarioError(f"{name}: geoFence.{key}: must be a list")
        for k, item in enumerate(items):
            field = f"{name}: geoFence.{key}[{k}]"
            (inclusions if _inclusion(item, field) else exclusions).append(parse(item, field))
    if not inclusions:
        return {"keep_in": None, "keep_out": exclusions}
    if len(inclusions) == 1:
        return {"keep_in": inclusions[0], "keep_out": exclusions}
    keep_in, holes = _union_inclusions(inclusions, name)
    return {"keep_in": keep_in, "keep_out": exclusions + holes}


def read_qgc_mission(plan_path) -> dict:
    """Read the waypoints of a ``.plan`` mission (MAV_CMD_NAV_WAYPOINT simple items).

    Parameters
    ----------
    plan_path : str or Path

    Returns
    -------
    dict
        ``home`` [lon, lat, alt], ``waypoints`` list of [lon, lat, alt],
        ``vehicle_type``, ``firmware_type``, ``cruise_speed``, and the extra
        ``swarmplan`` object if present.
    """
    data, name = _load_plan(plan_path)
    mission = data.get("mission")
    if not isinstance(mission, dict):
        raise ScenarioError(f"{name}: mission: must be an object")
    home = mission.get("plannedHomePosition")
    out = {
        "home": _lonlat(home, f"{name}: mission.plannedHomePosition") + [float(home[2]) if len(home) > 2 else 0.0],
        "waypoints": [],
        "vehicle_type": mission.get("vehicleType"),
        "firmware_type": mission.get("firmwareType"),
        "cruise_speed": mission.get("cruiseSpeed"),
        "swarmplan": data.get("swarmplan"),
    }
    for k, item in enumerate(mission.get("items") or []):
        if not isinstance(item, dict) or item.get("type") != "SimpleItem" or item.get("command") != MAV_CMD_NAV_WAYPOINT:
            continue
        params = item.get("params") or []
        # V3 items carry lat/lon/alt in params 5-7; V2 items in a separate coordinate.
        lat_lon_alt = params[4:7] if len(params) == 7 else item.get("coordinate")
        field = f"{name}: mission.items[{k}]"
        if not isinstance(lat_lon_alt, list) or len(lat_lon_alt) != 3:
            raise ScenarioError(f"{field}.params: must have 7 values")
        out["waypoints"].append(_lonlat(lat_lon_alt, field) + [float(lat_lon_alt[2] or 0.0)])
    return out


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
        MAV_TYPE of air platforms: 1 fixed wing (default: 20-30 m/s with turn
        radii of tens of metres is a fixed-wing profile) or 2 quadrotor.
    """
    domain = platform.get("domain")
    if domain == "sea":
        vehicle_type, altitude = MAV_TYPE_SURFACE_BOAT, 0.0
    else:
        vehicle_type = air_vehicle_type
        altitude = float(((scenario.get("domains") or {}).get(domain) or {}).get("altitude_m", 0.0))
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
