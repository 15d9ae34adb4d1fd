"""Reading QGroundControl ``.plan`` files: the geo-fence and the mission waypoints.

The format notes are in :mod:`swarmplan.io.qgc` (which also writes plans). This half
is apart so that :mod:`swarmplan.io.resolve` (``"qgc_fence"``) can use it without an
import cycle through the exporters.
"""

from __future__ import annotations

from pathlib import Path

import shapely
from shapely.geometry import Polygon

from swarmplan.errors import ScenarioError, brief
from swarmplan.files import read_mapping
from swarmplan.io.charts import polygons_of, ring_points
from swarmplan.io.geo import WGS84, choose_local_plane, transform_xy
from swarmplan.scenario import LENGTH_MAX, Circle

MAV_CMD_NAV_WAYPOINT = 16
#: Vertices of the polygon standing for an inclusion circle in a union of several.
CIRCLE_VERTICES = 64


# --------------------------------------------------------------------------- import


def _load_plan(plan_path) -> tuple[dict, str]:
    data = read_mapping(plan_path, what="QGroundControl plan")
    name = Path(plan_path).name
    if data.get("fileType") != "Plan":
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
        raise ScenarioError(f"{field}: must be [latitude, longitude] in degrees, got {brief(latlon)}")
    return [float(latlon[1]), float(latlon[0])]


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
    if isinstance(radius, bool) or not isinstance(radius, (int, float)) or not 0 < radius <= LENGTH_MAX:
        raise ScenarioError(f"{field}.circle.radius: must be a number > 0 and <= {LENGTH_MAX:,.0f} (metres)")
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
            circle = Circle(type="circle", center=tuple(center), radius=f["radius"])
            # Inscribed: the union is a keep-in, which must not grow past the drawn circle.
            shapes.append(circle.polygon(CIRCLE_VERTICES, contains_disc=False))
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
        raise ScenarioError(f"{name}: geoFence.version: {brief(fence.get('version'))} not supported (QGC writes 2)")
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


