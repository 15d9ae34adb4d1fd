"""Reading QGroundControl ``.plan`` files: the geo-fence and the mission waypoints.

The format notes are in :mod:`swarmplan.io.qgc` (which also writes plans). This half
is apart so that :mod:`swarmplan.io.resolve` (``"qgc_fence"``) can use it without an
import cycle through the exporters.
"""

from __future__ import annotations

import math
from pathlib import Path

import shapely
from shapely.geometry import Polygon

from swarmplan.errors import ScenarioError, brief
from swarmplan.fences import INNER, circle_polygon
from swarmplan.files import read_mapping
from swarmplan.io.charts import polygons_of, ring_points
from swarmplan.io.geo import WGS84, choose_local_plane, transform_xy
from swarmplan.scenario import LENGTH_MAX

# MAV_CMD numbers (MAVLink common.xml) of the items swarmplan writes and reads.
MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_NAV_LOITER_UNLIM = 17
MAV_CMD_NAV_LOITER_TIME = 19
MAV_CMD_NAV_LAND = 21
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_NAV_VTOL_TAKEOFF = 84
MAV_CMD_NAV_VTOL_LAND = 85
MAV_CMD_NAV_DELAY = 93
MAV_CMD_DO_CHANGE_SPEED = 178
#: Vertices of the polygon standing for an inclusion circle in a union of several.
CIRCLE_VERTICES = 64


# --------------------------------------------------------------------------- import


#: MAV_AUTOPILOT values QGroundControl writes as ``mission.firmwareType``.
FIRMWARE_NAMES = {0: "generic", 3: "ArduPilot", 12: "PX4"}
#: How several inclusion fences combine into one keep-in.
INCLUSION_RULES = ("union", "intersection")
#: ``format`` of the fences file :func:`read_fence_record` reads and ``import-qgc`` writes.
FENCES_FORMAT = "swarmplan-fences"
FENCES_VERSION = 1


def _load_plan(plan_path) -> tuple[dict, str]:
    data = read_mapping(plan_path, what="QGroundControl plan")
    name = Path(plan_path).name
    if data.get("fileType") != "Plan":
        raise ScenarioError(f"{name}: fileType: must be \"Plan\" (a QGroundControl .plan file)")
    return data, name


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _lonlat(latlon, field: str) -> list[float]:
    """QGC [lat, lon(, alt)] -> [lon, lat], checked."""
    if (
        not isinstance(latlon, list)
        or len(latlon) < 2
        or not all(_number(v) for v in latlon[:2])
        or not (-90.0 <= latlon[0] <= 90.0 and -180.0 <= latlon[1] <= 180.0)
    ):
        raise ScenarioError(f"{field}: must be [latitude, longitude] in degrees, got {brief(latlon)}")
    return [float(latlon[1]), float(latlon[0])]


def _lonlat_alt(latlonalt, field: str) -> list[float]:
    """QGC [lat, lon, alt] (altitude required, as QGC's loader requires it) -> [lon, lat, alt]."""
    if not isinstance(latlonalt, list) or len(latlonalt) != 3 or not _number(latlonalt[2]):
        raise ScenarioError(f"{field}: must be [latitude, longitude, altitude], got {brief(latlonalt)}")
    return _lonlat(latlonalt, field) + [float(latlonalt[2])]


def _inclusion(item, field: str) -> bool:
    if not isinstance(item, dict):
        raise ScenarioError(f"{field}: must be an object")
    if not isinstance(item.get("inclusion"), bool):
        raise ScenarioError(f"{field}.inclusion: must be true or false")
    if item.get("version", 1) != 1:
        raise ScenarioError(f"{field}.version: {brief(item.get('version'))} not supported (QGC writes 1)")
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
    if not _number(radius) or not 0 < radius <= LENGTH_MAX:
        raise ScenarioError(f"{field}.circle.radius: must be a number > 0 and <= {LENGTH_MAX:,.0f} (metres)")
    return {"type": "circle", "center": _lonlat(circle.get("center"), f"{field}.circle.center"), "radius": float(radius)}


def _shapes_on_plane(fences: list[dict]):
    """Inclusion fences as shapely polygons on a local plane, and the way back to lon/lat."""
    pts = [p for f in fences for p in (f["points"] if f["type"] == "polygon" else [f["center"]])]
    local = choose_local_plane(pts, WGS84)
    shapes = []
    for f in fences:
        if f["type"] == "polygon":
            shapes.append(shapely.make_valid(Polygon(transform_xy(f["points"], WGS84, local))))
        else:
            center = transform_xy([f["center"]], WGS84, local)[0]
            # Inscribed: the keep-in must not grow past the drawn circle.
            shapes.append(circle_polygon(center, f["radius"], INNER, CIRCLE_VERTICES))

    def back(ring):
        return transform_xy(ring_points(ring, decimals=6), local, WGS84).tolist()

    return shapes, back


def _combine_inclusions(fences: list[dict], rule: str, name: str) -> tuple[dict, list[dict]]:
    """One keep-in from several inclusion fences by ``rule``; enclosed gaps become keep-outs."""
    shapes, back = _shapes_on_plane(fences)
    area = shapely.union_all(shapes) if rule == "union" else shapely.intersection_all(shapes)
    parts = polygons_of(area)
    if not parts:
        raise ScenarioError(
            f"{name}: geoFence: the {len(fences)} inclusion fences do not overlap, so their intersection "
            "(ArduPilot's rule) is empty; use --inclusion union (\"inclusion\": \"union\") if the vehicle "
            "has FENCE_OPTIONS bit 1 set"
        )
    if len(parts) != 1:
        raise ScenarioError(
            f"{name}: geoFence: the {rule} of {len(fences)} inclusion fences makes {len(parts)} separate "
            "areas; swarmplan needs one keep-in per domain"
        )
    poly = parts[0]
    holes = [{"type": "polygon", "points": back(h)} for h in poly.interiors]
    return {"type": "polygon", "points": back(poly.exterior)}, holes


def firmware_rule(firmware_type) -> tuple[str, str]:
    """How a firmware combines several inclusion fences, and why.

    ArduPilot (``firmwareType`` 3) flies the intersection: outside any inclusion
    fence is a breach (``AC_PolyFence_loader::breached``), unless ``FENCE_OPTIONS``
    bit 1 asks for the union. PX4 (12) flies the union: inside any one is enough
    (``Geofence::checkPolygons``). Other or unknown firmware: the union, PX4's rule
    and QGroundControl's drawing.

    Returns
    -------
    (rule, reason) : ("union" | "intersection", str)
    """
    if firmware_type == 3:
        return "intersection", "ArduPilot (firmwareType 3) intersects inclusion fences"
    if firmware_type == 12:
        return "union", "PX4 (firmwareType 12) unions inclusion fences"
    what = "no firmwareType" if firmware_type is None else f"firmwareType {brief(firmware_type)}"
    return "union", f"{what}: PX4's rule, the union of inclusion fences"


def _rally_points(data: dict, name: str, notes: list[str]) -> list[list[float]]:
    """QGC's RallyPointController::load rules: version 1 ignored, version 2 read."""
    rally = data.get("rallyPoints")
    if rally is None:
        return []
    if not isinstance(rally, dict):
        raise ScenarioError(f"{name}: rallyPoints: must be an object")
    if rally.get("version") == 1:
        if rally.get("points"):
            notes.append("rallyPoints version 1: ignored, as QGroundControl ignores it")
        return []
    if rally.get("version") != 2:
        raise ScenarioError(f"{name}: rallyPoints.version: {brief(rally.get('version'))} not supported (QGC reads 2)")
    points = rally.get("points")
    if not isinstance(points, list):
        raise ScenarioError(f"{name}: rallyPoints.points: must be a list of [latitude, longitude, altitude]")
    return [_lonlat_alt(p, f"{name}: rallyPoints.points[{k}]") for k, p in enumerate(points)]


def _plan_record(data: dict, name: str, inclusion: str | None) -> dict:
    """The fence record of a parsed ``.plan`` (see :func:`read_fence_record`)."""
    mission = data.get("mission") if isinstance(data.get("mission"), dict) else {}
    firmware_type = mission.get("firmwareType")
    rule, reason = firmware_rule(firmware_type)
    if inclusion is not None:
        if inclusion not in INCLUSION_RULES:
            raise ScenarioError(f"inclusion: {brief(inclusion)} is not one of {', '.join(INCLUSION_RULES)}")
        if inclusion != rule:
            reason = f"{inclusion} asked for ({reason} by default)"
        rule = inclusion
    notes: list[str] = []
    record = {
        "format": FENCES_FORMAT, "version": FENCES_VERSION, "source": name, "crs": WGS84,
        "firmware_type": firmware_type if isinstance(firmware_type, int) else None,
        "firmware": FIRMWARE_NAMES.get(firmware_type, "unknown") if isinstance(firmware_type, int) else "unknown",
        "inclusion_rule": rule, "inclusion_reason": reason, "inclusion_fences": 0,
        "keep_in": None, "keep_out": [], "breach_return": None,
        "rally_points": _rally_points(data, name, notes), "notes": notes,
    }
    fence = data.get("geoFence")
    if fence is None:
        notes.append("no geoFence in the plan")
        return record
    if not isinstance(fence, dict):
        raise ScenarioError(f"{name}: geoFence: must be an object")
    # GeoFenceController::load: no version, or version 1 (before QGC 3.3), is ignored.
    if fence.get("version", 1) == 1:
        what = "has no version" if "version" not in fence else "is version 1"
        notes.append(f"geoFence {what}: ignored, as QGroundControl ignores it (no fences read)")
        return record
    if fence.get("version") != 2:
        raise ScenarioError(f"{name}: geoFence.version: {brief(fence.get('version'))} not supported (QGC reads 2)")
    inclusions: list[dict] = []
    exclusions: list[dict] = []
    for key, parse in (("polygons", _qgc_polygon), ("circles", _qgc_circle)):
        items = fence.get(key)
        if not isinstance(items, list):
            raise ScenarioError(f"{name}: geoFence.{key}: must be a list (QGroundControl requires it in version 2)")
        for k, item in enumerate(items):
            field = f"{name}: geoFence.{key}[{k}]"
            (inclusions if _inclusion(item, field) else exclusions).append(parse(item, field))
    if "breachReturn" in fence:
        record["breach_return"] = _lonlat_alt(fence["breachReturn"], f"{name}: geoFence.breachReturn")
    record["inclusion_fences"] = len(inclusions)
    record["keep_out"] = exclusions
    if len(inclusions) == 1:
        record["keep_in"] = inclusions[0]
    elif inclusions:
        record["keep_in"], holes = _combine_inclusions(inclusions, rule, name)
        record["keep_out"] = exclusions + holes
    return record


def _check_record(data: dict, name: str) -> dict:
    """A fences file as written by ``import-qgc``, checked enough to plan with."""
    if data.get("version") != FENCES_VERSION:
        raise ScenarioError(f"{name}: version: {brief(data.get('version'))} not supported (swarmplan writes 1)")
    if data.get("crs", WGS84) != WGS84:
        raise ScenarioError(f"{name}: crs: fences files are in {WGS84} (lon/lat)")

    def lonlat(pt, field):
        ok = isinstance(pt, list) and len(pt) in (2, 3) and all(_number(v) for v in pt)
        if not ok or not (-180.0 <= pt[0] <= 180.0 and -90.0 <= pt[1] <= 90.0):
            raise ScenarioError(f"{name}: {field}: must be [longitude, latitude] in degrees, got {brief(pt)}")

    def fence(f, field):
        if not isinstance(f, dict) or f.get("type") not in ("polygon", "circle"):
            raise ScenarioError(f"{name}: {field}: must be a polygon or circle fence")
        if f["type"] == "polygon":
            pts = f.get("points")
            if not isinstance(pts, list) or len(pts) < 3:
                raise ScenarioError(f"{name}: {field}.points: needs at least 3 [longitude, latitude] points")
            for k, pt in enumerate(pts):
                lonlat(pt, f"{field}.points[{k}]")
        else:
            lonlat(f.get("center"), f"{field}.center")
            if not _number(f.get("radius")) or not f["radius"] > 0:
                raise ScenarioError(f"{name}: {field}.radius: must be a number > 0 (metres)")

    if data.get("keep_in") is not None:
        fence(data["keep_in"], "keep_in")
    if not isinstance(data.get("keep_out", []), list):
        raise ScenarioError(f"{name}: keep_out: must be a list of fences")
    for k, f in enumerate(data.get("keep_out", [])):
        fence(f, f"keep_out[{k}]")
    if data.get("breach_return") is not None:
        lonlat(data["breach_return"], "breach_return")
    if not isinstance(data.get("rally_points") or [], list):
        raise ScenarioError(f"{name}: rally_points: must be a list of [longitude, latitude] points")
    for k, pt in enumerate(data.get("rally_points") or []):
        lonlat(pt, f"rally_points[{k}]")
    notes = data.get("notes") or []
    if not isinstance(notes, list) or not all(isinstance(t, str) for t in notes):
        raise ScenarioError(f"{name}: notes: must be a list of texts")
    for key in ("inclusion_rule", "inclusion_reason"):
        if not isinstance(data.get(key, ""), str):
            raise ScenarioError(f"{name}: {key}: must be a text, got {brief(data[key])}")
    n_in = data.get("inclusion_fences", 1 if data.get("keep_in") is not None else 0)
    if not isinstance(n_in, int) or isinstance(n_in, bool) or n_in < 0:
        raise ScenarioError(f"{name}: inclusion_fences: must be a whole number >= 0, got {brief(n_in)}")
    return {"keep_in": None, "keep_out": [], "breach_return": None, "inclusion_rule": "union",
            "inclusion_reason": "as written in the fences file", **data,
            "rally_points": data.get("rally_points") or [], "notes": notes, "inclusion_fences": n_in,
            "source": data.get("source") or name}


def read_fence_record(path, inclusion: str | None = None) -> dict:
    """Everything swarmplan takes from a QGroundControl plan's fence, or from a fences file.

    Parameters
    ----------
    path : str or Path
        A QGroundControl ``.plan`` (``"fileType": "Plan"``), or a fences file written
        by ``swarmplan import-qgc`` (``"format": "swarmplan-fences"``).
    inclusion : {"union", "intersection"}, optional
        How several inclusion fences combine; default: the firmware's rule
        (:func:`firmware_rule`, from ``mission.firmwareType``). A fences file was
        combined when written: asking for the other rule is refused.

    Returns
    -------
    dict
        The fences file contents, all points WGS84 ``[lon, lat]`` (``[lon, lat, alt]``
        for points with an altitude): ``format``, ``version``, ``source``, ``crs``,
        ``firmware_type``, ``firmware``, ``inclusion_rule``, ``inclusion_reason``,
        ``inclusion_fences`` (how many were combined), ``keep_in`` (fence or None),
        ``keep_out`` (list; the exclusion fences, then gaps enclosed by the union),
        ``breach_return`` (``geoFence.breachReturn`` or None), ``rally_points``
        (``rallyPoints.points``) and ``notes`` (what was ignored, as QGC ignores it:
        a geoFence without version or of version 1, rally points of version 1).
        Fences are as drawn: margins are applied when a scenario uses them.

    Raises
    ------
    ScenarioError
        Neither kind of file, unsupported versions, malformed fences, inclusion fences
        that make no area or separate areas.
    """
    data = read_mapping(path, what="QGroundControl plan or fences")
    name = Path(path).name
    if data.get("format") == FENCES_FORMAT:
        record = _check_record(data, name)
        if inclusion is not None and inclusion != record.get("inclusion_rule") and record.get("inclusion_fences", 0) > 1:
            raise ScenarioError(f"inclusion: {name} was combined by {record.get('inclusion_rule')}; import the "
                                f".plan again with --inclusion {inclusion}")
        return record
    if data.get("fileType") != "Plan":
        raise ScenarioError(f"{name}: fileType: must be \"Plan\" (a QGroundControl .plan file), or "
                            f"\"format\": \"{FENCES_FORMAT}\" (a fences file from swarmplan import-qgc)")
    return _plan_record(data, name, inclusion)


def import_qgc_fences(plan_path, inclusion: str | None = None) -> dict:
    """Read the geo-fence of a QGroundControl ``.plan`` file.

    Parameters
    ----------
    plan_path : str or Path
        A ``.plan`` file (geoFence version 2; others are ignored as QGC ignores them),
        or a fences file from ``swarmplan import-qgc``.
    inclusion : {"union", "intersection"}, optional
        How several inclusion fences combine (default: the firmware's rule, see
        :func:`firmware_rule`).

    Returns
    -------
    dict
        ``{"keep_in": fence or None, "keep_out": [fence, ...]}`` with fences in
        WGS84 lon/lat (for a scenario with ``"crs": "EPSG:4326"``):
        ``{"type": "polygon", "points": [[lon, lat], ...]}`` or
        ``{"type": "circle", "center": [lon, lat], "radius": metres}``.
        Inclusion fences (``inclusion: true``) give the keep-in, combined by the
        rule, and must make one area. Exclusion fences are keep-outs.
        :func:`read_fence_record` gives the rest (rule, breach return, rally points).

    Raises
    ------
    ScenarioError
        Not a plan file, unsupported version, malformed fence, inclusion fences
        that make no area or separate areas.
    """
    record = read_fence_record(plan_path, inclusion)
    return {"keep_in": record["keep_in"], "keep_out": record["keep_out"]}


#: Items :func:`read_qgc_mission` reads: the route (waypoints, a loiter-time start).
ROUTE_COMMANDS = (MAV_CMD_NAV_WAYPOINT, MAV_CMD_NAV_LOITER_TIME)
#: Takeoff and finish items, by command: what they are.
TAKEOFFS = {MAV_CMD_NAV_TAKEOFF: "takeoff", MAV_CMD_NAV_VTOL_TAKEOFF: "vtol_takeoff"}
FINISH_ITEMS = {MAV_CMD_NAV_LOITER_UNLIM: "loiter", MAV_CMD_NAV_LAND: "land", MAV_CMD_NAV_VTOL_LAND: "vtol_land"}


def _params(item: dict, field: str) -> list:
    params = item.get("params")
    if not isinstance(params, list) or len(params) != 7 or not all(v is None or _number(v) for v in params):
        raise ScenarioError(f"{field}.params: must be 7 numbers (or null)")
    return params


def _position(item: dict, params: list, field: str) -> list[float]:
    # V3 items carry lat/lon/alt in params 5-7; V2 items in a separate coordinate.
    lat_lon_alt = params[4:7] if params[4] is not None else item.get("coordinate")
    if not isinstance(lat_lon_alt, list) or len(lat_lon_alt) != 3:
        raise ScenarioError(f"{field}.params: params 5-7 must be latitude, longitude, altitude")
    return _lonlat(lat_lon_alt, field) + [_altitude(lat_lon_alt[2], field)]


def _altitude(alt, field: str) -> float:
    """A position's altitude, metres: 0 for none (null), else a finite number."""
    if alt is None:
        return 0.0
    try:
        value = float(alt)
    except (TypeError, ValueError):
        value = math.nan
    if isinstance(alt, bool) or not math.isfinite(value):
        raise ScenarioError(f"{field}: the altitude must be a number of metres or null, got {brief(alt)}")
    return value


def _utc_wait(wait: dict, reached_s: float, start_time) -> float | None:
    """Seconds from the mission start until a UTC time-of-day delay ends (None: not known)."""
    from datetime import timedelta

    from swarmplan.io.schedule import later

    if start_time is None or min(wait["hour"], wait["minute"], wait["second"]) < 0:
        return None
    now = later(start_time, reached_s)
    target = now.replace(hour=int(wait["hour"]), minute=int(wait["minute"]), second=int(wait["second"]), microsecond=0)
    # ArduPilot waits for the next such time; a second is allowed for the rounding to whole seconds
    if target < now - timedelta(seconds=1):
        target = later(target, 86400.0)
    return max(reached_s, (target - start_time).total_seconds())


def read_qgc_mission(plan_path, *, start_time=None) -> dict:
    """Read a ``.plan`` mission: its route, speed, wait, takeoff and finish, and its timing.

    Every item swarmplan writes is understood (:mod:`swarmplan.io.qgc`): takeoff
    (MAV_CMD_NAV_TAKEOFF 22, MAV_CMD_NAV_VTOL_TAKEOFF 84), speed (MAV_CMD_DO_CHANGE_SPEED
    178), the wait (MAV_CMD_NAV_DELAY 93: seconds, or a UTC time of day), the route
    (MAV_CMD_NAV_WAYPOINT 16, and MAV_CMD_NAV_LOITER_TIME 19, a waypoint where the
    vehicle waits) and the finish (MAV_CMD_NAV_LOITER_UNLIM 17, MAV_CMD_NAV_LAND 21,
    MAV_CMD_NAV_VTOL_LAND 85). Other items are listed in ``ignored``.

    Timing follows the plan's model: t = 0 when the vehicle is ready at its first
    waypoint (a takeoff takes no plan time), waits add their seconds where they are, and
    legs take their geodesic length (WGS84) over the speed last set.

    Parameters
    ----------
    plan_path : str or Path
    start_time : datetime, optional
        UTC of t = 0, for a wait until a UTC time of day (ArduPilot: the next such time).

    Returns
    -------
    dict
        ``home`` [lon, lat, alt]; ``waypoints`` list of [lon, lat, alt] (the route, in
        order); ``takeoff`` (None or ``{"kind", "command", "lon", "lat", "alt"}``);
        ``speed_mps`` and ``speed_type`` (DO_CHANGE_SPEED's speed and param1, the first
        one; None without: an airspeed, type 0, is the equivalent airspeed the autopilot is
        told, and ``speed_mps`` the true airspeed it stands for when the file's
        ``swarmplan.airspeed`` says, with ``told_speed_mps`` as written); ``wait`` (None, ``{"kind": "delay", "seconds"}``,
        ``{"kind": "loiter", "seconds"}`` or ``{"kind": "utc", "hour", "minute",
        "second"}``); ``finish`` (None or ``{"kind", "command", "lon", "lat", "alt"}``);
        ``departure_s`` and ``arrival_s`` (seconds from t = 0 when the vehicle leaves its
        first waypoint, and per waypoint when it leaves it; None when not known: no speed,
        or a UTC wait without ``start_time``); ``ignored`` (commands not read);
        ``vehicle_type``, ``firmware_type``, ``cruise_speed`` and the extra ``swarmplan``
        object if present.

    Raises
    ------
    ScenarioError
        Not a plan, no mission object, an item with bad parameters or position.
    """
    from pyproj import Geod

    data, name = _load_plan(plan_path)
    mission = data.get("mission")
    if not isinstance(mission, dict):
        raise ScenarioError(f"{name}: mission: must be an object")
    home = mission.get("plannedHomePosition")
    out = {
        "home": _lonlat(home, f"{name}: mission.plannedHomePosition")
        + [_altitude(home[2], f"{name}: mission.plannedHomePosition") if len(home) > 2 else 0.0],
        "waypoints": [], "takeoff": None, "speed_mps": None, "speed_type": None, "told_speed_mps": None, "wait": None, "finish": None,
        "departure_s": None, "arrival_s": None, "ignored": [],
        "vehicle_type": mission.get("vehicleType"),
        "firmware_type": mission.get("firmwareType"),
        "cruise_speed": mission.get("cruiseSpeed"),
        "swarmplan": data.get("swarmplan"),
    }
    items = mission.get("items") or []
    if not isinstance(items, list):
        raise ScenarioError(f"{name}: mission.items: must be a list")
    geod = Geod(ellps="WGS84")
    speed, t, times = None, 0.0, []  # times: when the vehicle leaves each waypoint (None: unknown)
    # An airspeed item is an equivalent airspeed; our export records the true one it stands for.
    told = out["swarmplan"].get("airspeed") if isinstance(out["swarmplan"], dict) else None
    true_per_told = 1.0
    if isinstance(told, dict) and all(_number(told.get(k)) and told[k] > 0 for k in ("true_mps", "equivalent_mps")):
        true_per_told = float(told["true_mps"]) / float(told["equivalent_mps"])

    def go(lonlat):
        nonlocal t
        if out["waypoints"] and t is not None:
            prev = out["waypoints"][-1]
            t = None if not speed else t + geod.inv(prev[0], prev[1], lonlat[0], lonlat[1])[2] / speed

    def wait(seconds, until: bool = False):
        """Wait ``seconds`` (or, ``until``, until ``seconds`` from t = 0) where the vehicle is."""
        nonlocal t
        t = None if t is None or seconds is None else (max(t, seconds) if until else t + seconds)
        if times:
            times[-1] = t

    for k, item in enumerate(items):
        field = f"{name}: mission.items[{k}]"
        cmd = item.get("command") if isinstance(item, dict) and item.get("type") == "SimpleItem" else None
        if cmd not in ROUTE_COMMANDS + (MAV_CMD_DO_CHANGE_SPEED, MAV_CMD_NAV_DELAY) + tuple(TAKEOFFS) + \
                tuple(FINISH_ITEMS):
            out["ignored"].append(cmd if cmd is not None else (item.get("type") if isinstance(item, dict) else None))
            continue
        p = _params(item, field)
        if cmd == MAV_CMD_DO_CHANGE_SPEED:
            if _number(p[1]) and p[1] > 0:  # -1: unchanged
                speed = float(p[1]) * (true_per_told if p[0] == 0 else 1.0)
                if out["speed_mps"] is None:
                    out["speed_mps"], out["speed_type"], out["told_speed_mps"] = speed, p[0], float(p[1])
        elif cmd == MAV_CMD_NAV_DELAY:
            if p[0] is not None and p[0] >= 0:
                out["wait"] = out["wait"] or {"kind": "delay", "seconds": float(p[0])}
                wait(float(p[0]))
            else:
                when = {"kind": "utc", "hour": int(p[1] or 0), "minute": int(p[2] or 0), "second": int(p[3] or 0)}
                out["wait"] = out["wait"] or when
                wait(_utc_wait(when, t, start_time) if t is not None else None, until=True)
        elif cmd in TAKEOFFS:
            out["takeoff"] = {"kind": TAKEOFFS[cmd], "command": cmd, **_named(_position(item, p, field))}
        elif cmd in FINISH_ITEMS:
            out["finish"] = {"kind": FINISH_ITEMS[cmd], "command": cmd, **_named(_position(item, p, field))}
        else:  # the route
            pos = _position(item, p, field)
            go(pos)
            out["waypoints"].append(pos)
            times.append(t)
            if cmd == MAV_CMD_NAV_LOITER_TIME:
                seconds = float(p[0] or 0.0)
                out["wait"] = out["wait"] or {"kind": "loiter", "seconds": seconds}
                wait(seconds)
    if times and all(x is not None for x in times):
        out["arrival_s"], out["departure_s"] = times, times[0]
    return out


def _named(lon_lat_alt: list[float]) -> dict:
    return dict(zip(("lon", "lat", "alt"), lon_lat_alt))
