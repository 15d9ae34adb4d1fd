"""QGroundControl's loader rules for a .plan file, and a replay of a mission from the file alone.

The rules follow QGC's loader (PlanMasterController::loadFromFile,
MissionController::_loadJsonMissionFileV2, MissionItem::load/SimpleMissionItem::load,
GeoFenceController::load, QGCFencePolygon/QGCFenceCircle, RallyPointController::load),
as summarised in the notes of swarmplan/io/qgc.py.
"""

from __future__ import annotations

import json
import math
from datetime import datetime, timedelta

from pyproj import Geod

#: Commands the exporter may write (MAVLink common.xml numbers).
KNOWN_COMMANDS = {16, 17, 19, 21, 22, 84, 85, 93, 178}
POSITION_COMMANDS = {16, 17, 19, 21, 22, 84, 85}
ITEM_KEYS = {"autoContinue", "command", "doJumpId", "frame", "params", "type"}
ALT_TRIO = {"Altitude", "AltitudeMode", "AMSLAltAboveTerrain"}
_GEOD = Geod(ellps="WGS84")


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _latlon(p, what: str, n: int = 2):
    """[lat, lon] (n = 2) or [lat, lon, alt] (n = 3): exactly n numbers (QGC's Coordinate array)."""
    assert isinstance(p, list) and len(p) == n and all(_number(v) for v in p), f"{what}: {p!r}"
    assert -90 <= p[0] <= 90 and -180 <= p[1] <= 180, f"{what}: lat/lon out of range {p!r}"


def check_qgc_plan(text: str) -> dict:
    """Assert that ``text`` is a .plan QGC loads; return the parsed document."""
    def no_constant(name):
        raise AssertionError(f"JSON constant {name} (QGC's parser refuses NaN/Infinity)")

    doc = json.loads(text, parse_constant=no_constant)
    assert doc["fileType"] == "Plan" and doc["version"] == 1 and isinstance(doc["groundStation"], str)
    for key in ("mission", "geoFence", "rallyPoints"):
        assert isinstance(doc[key], dict), key
    m = doc["mission"]
    assert m["version"] == 2 and isinstance(m["firmwareType"], int) and isinstance(m.get("vehicleType", 0), int)
    assert m["firmwareType"] in (3, 12) and m["vehicleType"] in (1, 2, 10, 11, 22)
    _latlon(m["plannedHomePosition"], "plannedHomePosition", 3)
    for key in ("cruiseSpeed", "hoverSpeed"):
        assert key not in m or _number(m[key])
    items = m["items"]
    assert isinstance(items, list) and items
    assert [i["doJumpId"] for i in items] == list(range(1, len(items) + 1))
    for i in items:
        assert i["type"] == "SimpleItem"
        assert ITEM_KEYS <= set(i) <= ITEM_KEYS | ALT_TRIO, set(i)
        assert not (set(i) & ALT_TRIO) or ALT_TRIO <= set(i)  # all or none (SimpleMissionItem::load)
        assert isinstance(i["autoContinue"], bool) and isinstance(i["command"], int) and isinstance(i["frame"], int)
        assert i["command"] in KNOWN_COMMANDS, i["command"]
        params = i["params"]
        assert isinstance(params, list) and len(params) == 7
        assert all(v is None or _number(v) for v in params)
        if i["command"] in POSITION_COMMANDS:
            assert i["frame"] == 3  # MAV_FRAME_GLOBAL_RELATIVE_ALT
            _latlon(params[4:6], f"item {i['doJumpId']}")
            assert _number(params[6])
        else:
            assert i["frame"] == 2  # MAV_FRAME_MISSION
    f = doc["geoFence"]
    assert f["version"] == 2 and isinstance(f["polygons"], list) and isinstance(f["circles"], list)
    assert set(f) <= {"version", "polygons", "circles", "breachReturn"}
    if "breachReturn" in f:  # JsonHelper::loadGeoCoordinate(altitudeRequired): [lat, lon, alt]
        _latlon(f["breachReturn"], "breachReturn", 3)
    for p in f["polygons"]:
        assert p["version"] == 1 and isinstance(p["inclusion"], bool) and len(p["polygon"]) >= 3
        for v in p["polygon"]:
            _latlon(v, "fence vertex")
    for c in f["circles"]:
        assert c["version"] == 1 and isinstance(c["inclusion"], bool) and set(c["circle"]) == {"center", "radius"}
        _latlon(c["circle"]["center"], "circle centre")
        assert _number(c["circle"]["radius"]) and c["circle"]["radius"] > 0
    # RallyPointController::load: version 1 is ignored (so never written), else version 2 with
    # "points", each [lat, lon, alt] (loadGeoCoordinateArray, altitude required)
    r = doc["rallyPoints"]
    assert _number(r["version"]) and r["version"] == 2 and isinstance(r["points"], list)
    for p in r["points"]:
        _latlon(p, "rally point", 3)
    return doc


def replay(doc: dict, start_time: datetime | None = None) -> list[tuple[float, float, float]]:
    """Fly a mission from its items alone: (lat, lon, time s) of each route waypoint.

    The clock is the plan's (t = 0: the vehicle ready at its first waypoint; a takeoff
    takes no plan time). DO_CHANGE_SPEED sets the speed; NAV_DELAY waits its seconds or
    until its UTC time of day (``start_time`` is t = 0); LOITER_TIME waits at its point;
    legs take their geodesic length over the speed. A waypoint's time is when the
    vehicle leaves it (the start: after the wait).
    """
    speed, t, pos, out = None, 0.0, None, []
    for item in doc["mission"]["items"]:
        cmd, p = item["command"], item["params"]
        if cmd == 178:
            told = doc["swarmplan"].get("airspeed")
            # an airspeed is an equivalent one: the plan's true airspeed is what the air moves it at
            speed = p[1] * told["true_mps"] / told["equivalent_mps"] if p[0] == 0 and told else p[1]
        elif cmd in (16, 19):
            lat, lon = p[4], p[5]
            if pos is not None:
                t += _GEOD.inv(pos[1], pos[0], lon, lat)[2] / speed
            pos = (lat, lon)
            out.append((lat, lon, t))
            if cmd == 19:
                t += p[0]
                out[-1] = (lat, lon, t)
        elif cmd == 93:
            if p[0] >= 0:
                t += p[0]
            else:
                target = start_time.replace(hour=int(p[1]), minute=int(p[2]), second=int(p[3]), microsecond=0)
                if target < start_time - timedelta(hours=1):
                    target += timedelta(days=1)
                t = max(t, (target - start_time).total_seconds())
            out[-1] = (*out[-1][:2], t)
    return out
