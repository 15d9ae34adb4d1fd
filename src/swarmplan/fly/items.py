"""A vehicle's ``.plan`` document as MAVLink mission, fence and rally items (pure).

The MAVLink mission protocol (mavlink.io "Mission Protocol") carries three lists, each
as ``MISSION_ITEM_INT`` (latitude and longitude in 1e-7 degree):

* the mission (``MAV_MISSION_TYPE_MISSION``): on ArduPilot item 0 is the home
  position (``AP_Mission``: "the first command is home"), so the ``.plan``'s items
  follow from seq 1; PX4 takes them from seq 0;
* the fence (``MAV_MISSION_TYPE_FENCE``): a polygon is its vertices, each a
  ``MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION`` 5001 / ``_EXCLUSION`` 5002 item with
  param1 the polygon's vertex count; a circle is one ``_CIRCLE_INCLUSION`` 5003 /
  ``_EXCLUSION`` 5004 item with param1 its radius; the breach return point one
  ``MAV_CMD_NAV_FENCE_RETURN_POINT`` 5000;
* rally points (``MAV_MISSION_TYPE_RALLY``): ``MAV_CMD_NAV_RALLY_POINT`` 5100.

:func:`differences` compares what a vehicle sends back with what was sent, field by
field where the firmware stores it (positions to 1e-7 degree, altitudes to 1 cm, the
speed, delay and loiter time of their commands).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

MISSION, FENCE, RALLY = 0, 1, 2  # MAV_MISSION_TYPE
LIST_NAMES = {MISSION: "mission", FENCE: "fence", RALLY: "rally"}
MAV_FRAME_GLOBAL, MAV_FRAME_MISSION, MAV_FRAME_GLOBAL_RELATIVE_ALT = 0, 2, 3
_INT_FRAMES = {5: 0, 6: 3, 11: 10}  # the *_INT frames mean the same as these
CMD_FENCE_RETURN, CMD_FENCE_VERTEX_IN, CMD_FENCE_VERTEX_OUT = 5000, 5001, 5002
CMD_FENCE_CIRCLE_IN, CMD_FENCE_CIRCLE_OUT, CMD_RALLY = 5003, 5004, 5100
#: Commands whose x, y are a position (the rest carry 0 there).
_NO_POSITION = {93, 178}
#: The parameter of a command that the firmware stores and the plan depends on (index 0-3).
_KEY_PARAM = {178: 1, 93: 0, 19: 0, CMD_FENCE_VERTEX_IN: 0, CMD_FENCE_VERTEX_OUT: 0, CMD_FENCE_CIRCLE_IN: 0,
              CMD_FENCE_CIRCLE_OUT: 0}


@dataclass(frozen=True)
class Item:
    """One MAVLink mission item.

    Attributes
    ----------
    command, frame : int
    params : tuple of 4 float (NaN where unset)
    x, y : int, latitude and longitude in 1e-7 degree (0 without a position)
    z : float, altitude, metres (in the frame's reference)
    autocontinue : int
    """

    command: int
    frame: int
    params: tuple[float, float, float, float]
    x: int
    y: int
    z: float
    autocontinue: int = 1


def _e7(deg) -> int:
    # truncated toward 0, as QGroundControl sends a .plan's degrees (PlanManager): the
    # export checks the positions so stored (swarmplan.io.qgc.stored)
    return int(float(deg) * 1e7)


def _num(v) -> float:
    return math.nan if v is None else float(v)


def mission_items(doc: dict, firmware: str) -> list[Item]:
    """The mission of a ``.plan`` document as sent (ArduPilot: home first, no NaN parameter)."""
    out = []
    if firmware == "ardupilot":
        lat, lon, alt = doc["mission"]["plannedHomePosition"]
        out.append(Item(16, MAV_FRAME_GLOBAL, (0.0, 0.0, 0.0, 0.0), _e7(lat), _e7(lon), float(alt)))
    for it in doc["mission"]["items"]:
        p = [_num(v) for v in it["params"]]
        if firmware == "ardupilot":  # it refuses NaN (MAV_MISSION_INVALID_PARAM4 for a waypoint's yaw)
            p = [0.0 if math.isnan(v) else v for v in p]
        positioned = it["command"] not in _NO_POSITION
        out.append(Item(int(it["command"]), int(it["frame"]), tuple(p[:4]), _e7(p[4]) if positioned else 0,
                        _e7(p[5]) if positioned else 0, p[6] if positioned and math.isfinite(p[6]) else 0.0,
                        int(bool(it.get("autoContinue", True)))))
    return out


def fence_items(doc: dict) -> list[Item]:
    """The fence of a ``.plan`` document: polygons vertex by vertex, circles, the breach return point."""
    fence = doc["geoFence"]
    out = []
    for poly in fence.get("polygons", []):
        cmd = CMD_FENCE_VERTEX_IN if poly["inclusion"] else CMD_FENCE_VERTEX_OUT
        n = len(poly["polygon"])
        out += [Item(cmd, MAV_FRAME_GLOBAL, (float(n), 0.0, 0.0, 0.0), _e7(lat), _e7(lon), 0.0)
                for lat, lon in poly["polygon"]]
    for c in fence.get("circles", []):
        cmd = CMD_FENCE_CIRCLE_IN if c["inclusion"] else CMD_FENCE_CIRCLE_OUT
        lat, lon = c["circle"]["center"]
        out.append(Item(cmd, MAV_FRAME_GLOBAL, (float(c["circle"]["radius"]), 0.0, 0.0, 0.0), _e7(lat), _e7(lon), 0.0))
    if fence.get("breachReturn"):
        lat, lon, alt = fence["breachReturn"]
        out.append(Item(CMD_FENCE_RETURN, MAV_FRAME_GLOBAL_RELATIVE_ALT, (0.0,) * 4, _e7(lat), _e7(lon), float(alt)))
    return out


def rally_items(doc: dict) -> list[Item]:
    """The rally points of a ``.plan`` document."""
    return [Item(CMD_RALLY, MAV_FRAME_GLOBAL_RELATIVE_ALT, (0.0,) * 4, _e7(lat), _e7(lon), float(alt))
            for lat, lon, alt in doc["rallyPoints"]["points"]]


def _close(a: float, b: float, tol: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or abs(a - b) <= tol


def differences(sent: list[Item], got: list[Item], what: str = "mission") -> list[str]:
    """How a list read back from a vehicle differs from the list sent (empty: the same).

    Compared where the firmware keeps them: the count, each command, the position of
    positioned items (1e-7 degree, altitude within 1 cm; rally altitudes are whole
    metres on ArduPilot, within 0.5 m; fence items have none), and the one parameter the plan depends on
    (speed of DO_CHANGE_SPEED, seconds of NAV_DELAY and LOITER_TIME, a fence's vertex
    count or radius, to 0.01). Frames and the other parameters are the firmware's.
    """
    if len(sent) != len(got):
        return [f"{what}: {len(got)} items read back, {len(sent)} sent"]
    out = []
    for k, (a, b) in enumerate(zip(sent, got)):
        if a.command != b.command:
            out.append(f"{what}[{k}]: command {b.command} read back, {a.command} sent")
            continue
        if k == 0 and what == "mission" and a.command == 16 and a.frame == MAV_FRAME_GLOBAL:
            continue  # ArduPilot's home: the vehicle sets it where it is
        if a.command not in _NO_POSITION:
            alt_tol = 0.5 if a.command == CMD_RALLY else 0.01
            # A fence item has no altitude on the vehicle (ArduPilot keeps a return point's
            # latitude and longitude only, and reads every fence item back at 0).
            z_ok = what == "fence" or _close(a.z, b.z, alt_tol)
            if abs(a.x - b.x) > 1 or abs(a.y - b.y) > 1 or not z_ok:
                out.append(f"{what}[{k}]: position {b.x / 1e7:.7f}, {b.y / 1e7:.7f}, {b.z:.2f} read back, "
                           f"{a.x / 1e7:.7f}, {a.y / 1e7:.7f}, {a.z:.2f} sent")
        j = _KEY_PARAM.get(a.command)
        if j is not None and not _close(a.params[j], b.params[j], 0.01 if a.command != CMD_FENCE_CIRCLE_IN else 0.5):
            out.append(f"{what}[{k}]: param{j + 1} {b.params[j]:g} read back, {a.params[j]:g} sent")
    return out


def normal_frame(frame: int) -> int:
    """A frame with its ``*_INT`` twin folded onto the plain one."""
    return _INT_FRAMES.get(frame, frame)


def route_seqs(doc: dict, firmware: str) -> dict:
    """Where the schedule's items are in the uploaded mission: ``{"wait": seq, "first_leg": seq,
    "waypoints": [seq of each route point, the start first]}``."""
    base = 1 if firmware == "ardupilot" else 0
    items = doc["mission"]["items"]
    wait = next(k for k, it in enumerate(items) if it["command"] in (93, 19))
    # the start waypoint is the last NAV_WAYPOINT before the wait (or the loiter itself)
    start = max(k for k in range(wait + 1) if items[k]["command"] in (16, 19))
    route = [start] + [k for k in range(wait + 1, len(items)) if items[k]["command"] == 16]
    return {"wait": base + wait, "first_leg": base + wait + 1, "waypoints": [base + k for k in route]}
