"""Autopilot limits as data (with their sources), and fences made to fit them.

A real autopilot stores a geo-fence in a few hundred bytes. The limits below were read
in the public sources of ArduPilot (github.com/ArduPilot/ardupilot) and PX4
(github.com/PX4/PX4-Autopilot); ``docs/export.md`` quotes them.

ArduPilot (``libraries/AC_Fence/AC_PolyFence_loader.{h,cpp}``,
``libraries/StorageManager/StorageManager.cpp``, ``libraries/AP_Mission/AP_Mission.cpp``):

* a polygon's vertex count is a ``uint8_t`` (``AC_PolyFenceItem::vertex_count``,
  ``InclusionBoundary::count``): at most 255 vertices per polygon;
* ``max_items()`` is ``MIN(255, fence_storage.size() / sizeof(Vector2l))``; the fence
  storage of a board with 16 KiB (the 13-area layout) is 160 + 256 + 256 = 672 bytes for
  Rover and Plane (84 items: "On Pixhawk this gives ... 84 fence points") and
  48 + 256 + 256 = 560 bytes for Copter (70 items);
* ``fence_storage_space_required``: 4 header bytes, then per polygon 1 type + 1 count +
  8 per vertex, per circle 1 + 12, per return point 1 + 8 (and a 1-byte end marker);
  "Fence exceeds storage size" otherwise;
* inclusion fences are intersected unless ``FENCE_OPTIONS`` has ``INCLUSION_UNION``;
* mission commands: ``(storage size - 4) / 15`` (``num_commands_max``): 655 on
  Rover/Plane, 650 on Copter with the same layout (the home position takes one).

PX4 (``src/modules/dataman/dataman.h``, ``src/modules/dataman/Kconfig``): fence items
(polygon vertices and circles) are capped at ``DM_KEY_FENCE_POINTS_MAX``: 64 in the
dataman of 2023 on, 128 in older releases and 16 on ``MEMORY_CONSTRAINED_SYSTEM``
boards, where item 0 held the statistics; an upload beyond it is answered
``MAV_MISSION_NO_SPACE``. We take 63 (the least of the current ones, less that slot).
Mission items: ``CONFIG_NUM_MISSION_ITEMS_SUPPORTED``, default 500 (board-configurable).
Several inclusion fences are unioned.

:func:`fit_fences` makes a domain's fences fit for one vehicle, conservatively: the
exported free space (inside the inclusion fence, outside every exclusion fence) lies
inside the scenario's, and the vehicle's route is re-checked against what is exported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import shapely
from shapely.geometry import LineString, Point, Polygon

from swarmplan.errors import ScenarioError

FIRMWARES = ("ardupilot", "px4")
DEFAULT_FIRMWARE = "ardupilot"
#: MAV_AUTOPILOT of QGC's ``firmwareType``.
MAV_AUTOPILOT = {"ardupilot": 3, "px4": 12}
#: MAV_TYPE of QGC's ``vehicleType`` (QGCMAVLink::vehicleClass: 10, 11 rover/boat,
#: 2 multirotor, 1 fixed wing, 19-25 VTOL; 22 is MAV_TYPE_VTOL_FIXEDROTOR, a QuadPlane).
MAV_TYPE = {"plane": 1, "copter": 2, "rover": 10, "boat": 11, "vtol": 22}


@dataclass(frozen=True)
class FirmwareLimits:
    """What one firmware build stores for one vehicle type.

    Attributes
    ----------
    firmware, label : str
        ``"ardupilot"`` or ``"px4"``; a name for messages (``"ArduPilot Rover"``).
    polygon_vertices_max : int or None
        Vertices per polygon (None: no limit of its own).
    fence_items_max : int
        Fence items in all: polygon vertices, circles, return point.
    fence_storage_bytes : int or None
        Fence storage (ArduPilot's byte layout; None: items only).
    mission_items_max : int
        Mission items, the home position included.
    absolute_delay : bool
        ``MAV_CMD_NAV_DELAY`` honours its hour/minute/second (UTC) fields.
    delay_while_flying : bool
        ``MAV_CMD_NAV_DELAY`` waits when armed (ArduPlane skips it then).
    fence_margin_default_m : float
        Distance the autopilot keeps from a fence by default (ArduPilot ``FENCE_MARGIN``).
    sources : tuple of str
        Where the numbers come from.
    """

    firmware: str
    label: str
    polygon_vertices_max: int | None
    fence_items_max: int
    fence_storage_bytes: int | None
    mission_items_max: int
    absolute_delay: bool
    delay_while_flying: bool
    fence_margin_default_m: float
    sources: tuple[str, ...]

    def storage_bytes(self, polygon_vertices: list[int], circles: int) -> int | None:
        """ArduPilot's fence storage for these items (header, items, end marker), bytes."""
        if self.fence_storage_bytes is None:
            return None
        return 4 + sum(2 + 8 * n for n in polygon_vertices) + 13 * circles + 1

    def fence_problems(self, polygon_vertices: list[int], circles: int) -> list[str]:
        """Why these fence items do not fit (empty when they do)."""
        out = []
        big = [n for n in polygon_vertices if self.polygon_vertices_max and n > self.polygon_vertices_max]
        if big:
            out.append(f"a polygon of {max(big)} vertices (at most {self.polygon_vertices_max})")
        items = sum(polygon_vertices) + circles
        if items > self.fence_items_max:
            out.append(f"{items} fence items (at most {self.fence_items_max})")
        used = self.storage_bytes(polygon_vertices, circles)
        if used is not None and used > self.fence_storage_bytes:
            out.append(f"{used} bytes of fence storage (at most {self.fence_storage_bytes})")
        return out


_AP_SOURCES = (
    "ArduPilot libraries/AC_Fence/AC_PolyFence_loader.h: vertex_count is uint8_t",
    "ArduPilot AC_PolyFence_loader.cpp: max_items() = MIN(255, storage / 8); fence_storage_space_required()",
    "ArduPilot libraries/StorageManager/StorageManager.cpp: StorageFence areas of the 16 KiB layout",
    "ArduPilot libraries/AP_Mission/AP_Mission.cpp: num_commands_max() = (storage - 4) / 15",
    "ArduPilot ArduPlane/commands_logic.cpp: verify_nav_delay() returns at once when armed",
    "ArduPilot libraries/AC_Fence/AC_Fence.cpp: AC_FENCE_MARGIN_DEFAULT 2.0 m",
)
_PX4_SOURCES = (
    "PX4 src/modules/dataman/dataman.h: DM_KEY_FENCE_POINTS_MAX (64; 128 before 2023, 16 on small boards)",
    "PX4 src/modules/dataman/Kconfig: NUM_MISSION_ITEMS_SUPPORTED default 500",
    "PX4 src/modules/navigator/mission_block.cpp: NAV_CMD_DELAY waits param1 seconds only",
)

_ARDUPILOT_LARGE = dict(firmware="ardupilot", polygon_vertices_max=255, fence_items_max=84, fence_storage_bytes=672,
                        mission_items_max=655, absolute_delay=True, delay_while_flying=True, fence_margin_default_m=2.0,
                        sources=_AP_SOURCES)
#: (firmware, vehicle type) -> limits.
LIMITS: dict[tuple[str, str], FirmwareLimits] = {
    ("ardupilot", "boat"): FirmwareLimits(label="ArduPilot Rover (boat)", **_ARDUPILOT_LARGE),
    ("ardupilot", "rover"): FirmwareLimits(label="ArduPilot Rover", **_ARDUPILOT_LARGE),
    ("ardupilot", "plane"): FirmwareLimits(label="ArduPilot Plane",
                                           **{**_ARDUPILOT_LARGE, "delay_while_flying": False}),
    ("ardupilot", "vtol"): FirmwareLimits(label="ArduPilot Plane (QuadPlane)", **_ARDUPILOT_LARGE),
    ("ardupilot", "copter"): FirmwareLimits(label="ArduPilot Copter", **{**_ARDUPILOT_LARGE, "fence_items_max": 70,
                                                                         "fence_storage_bytes": 560,
                                                                         "mission_items_max": 650}),
    **{("px4", v): FirmwareLimits(firmware="px4", label=f"PX4 ({v})", polygon_vertices_max=None, fence_items_max=63,
                                  fence_storage_bytes=None, mission_items_max=500, absolute_delay=False,
                                  delay_while_flying=True, fence_margin_default_m=0.0, sources=_PX4_SOURCES)
       for v in MAV_TYPE},
}


def firmware_limits(firmware: str, vehicle_type: str, *, fence_items: int | None = None) -> FirmwareLimits:
    """The limits of one firmware for one vehicle type; ``fence_items`` overrides the item cap.

    ``fence_items`` is for builds with another storage size (PX4 before 2023: 127;
    small PX4 boards: 15); with it, ArduPilot's byte budget scales to 8 bytes per item.
    """
    if firmware not in FIRMWARES:
        raise ScenarioError(f"--firmware: {firmware!r} is not one of {', '.join(FIRMWARES)}")
    limits = LIMITS[(firmware, vehicle_type)]
    if fence_items is not None:
        if isinstance(fence_items, bool) or not isinstance(fence_items, int) or not 3 <= fence_items <= 65535:
            raise ScenarioError(f"--fence-items: must be a whole number from 3 to 65535, not {fence_items!r}")
        storage = None if limits.fence_storage_bytes is None else 8 * fence_items
        limits = replace(limits, fence_items_max=fence_items, fence_storage_bytes=storage,
                         label=f"{limits.label}, {fence_items} fence items")
    return limits


# --------------------------------------------------------------------------- fitting


class RouteTooClose(ScenarioError):
    """A route does not keep the margin from its exported fences."""


#: Widths tried for the corridor around a route (metres), widest first.
CORRIDOR_WIDTHS_M = (5000.0, 2000.0, 1000.0, 500.0, 250.0, 120.0, 60.0)
#: A circle keep-in clipped to a corridor is a polygon inside the circle, at most this far from it.
CIRCLE_SAGITTA_M = 0.001


@dataclass
class FittedFences:
    """One vehicle's exported fences (local metres) and how they were made.

    Attributes
    ----------
    keep_in : dict
        The one inclusion fence (``{"type": "polygon", "points"}`` or a circle).
    keep_out : list of dict
        Exclusion fences.
    corridor_m : float or None
        None: the domain's fences as they are; else only the area within about this
        distance of the route (the route simplified by a quarter of it, then buffered).
    hulls : int
        Exclusion polygons replaced by a simpler polygon that contains them
        (:func:`_outer_simplified`).
    clearance_m : float
        Smallest distance from the route to an exported fence it must stay clear of.
    nearest : str
        That fence (``"keep-in"`` or ``"keep_out[3]"``).
    before, after : tuple of int
        (polygons, polygon vertices, circles) of the domain and of the export.
    items : int
        Fence items exported (vertices + circles).
    storage_bytes : int or None
        ArduPilot fence storage used.
    """

    keep_in: dict
    keep_out: list[dict]
    corridor_m: float | None
    hulls: int
    clearance_m: float
    nearest: str
    before: tuple[int, int, int]
    after: tuple[int, int, int]
    items: int
    storage_bytes: int | None


def _census(keep_in: dict | None, keep_out: list[dict]) -> tuple[list[int], int]:
    fences = ([keep_in] if keep_in else []) + list(keep_out)
    return [len(f["points"]) for f in fences if f["type"] == "polygon"], sum(f["type"] == "circle" for f in fences)


def _counts(keep_in, keep_out) -> tuple[int, int, int]:
    vertices, circles = _census(keep_in, keep_out)
    return len(vertices), sum(vertices), circles


def _circle_polygon(fence: dict, sagitta_m: float) -> Polygon:
    """A polygon inside the circle, its edges at most ``sagitta_m`` from it."""
    r = float(fence["radius"])
    sides = max(8, math.ceil(math.pi / math.acos(max(-1.0, 1.0 - sagitta_m / r))))
    return Point(fence["center"]).buffer(r, quad_segs=math.ceil(sides / 4))


def _shape(fence: dict) -> shapely.Geometry:
    if fence["type"] == "circle":
        return _circle_polygon(fence, CIRCLE_SAGITTA_M)
    return Polygon(fence["points"])


def route_clearance(route_xy, keep_in: dict | None, keep_out: list[dict]) -> tuple[float, str]:
    """Smallest distance from a route to the fences it must respect, and which fence.

    Parameters
    ----------
    route_xy : array (k, 2)
        The route as the vehicle flies it (waypoints joined by straight legs), metres.
    keep_in, keep_out : dict, list of dict
        Fences in local metres (circles exact, polygons as given).

    Returns
    -------
    (float, str)
        Metres, negative when the route crosses the fence (minus the length of route
        on the wrong side), and ``"keep-in"`` or ``"keep_out[j]"``.
    """
    pts = np.asarray(route_xy, dtype=float)
    line = LineString(pts) if len(pts) > 1 else Point(pts[0])
    worst = (math.inf, "")
    if keep_in:
        if keep_in["type"] == "circle":
            # a polyline's farthest point from the centre is one of its vertices
            c = float(keep_in["radius"]) - np.hypot(*(pts - np.asarray(keep_in["center"])).T).max()
        else:
            poly = Polygon(keep_in["points"])
            c = poly.exterior.distance(line) if poly.covers(line) else -max(line.difference(poly).length, 1e-9)
        worst = min(worst, (c, "keep-in"))
    for j, fence in enumerate(keep_out):
        if fence["type"] == "circle":
            c = line.distance(Point(fence["center"])) - float(fence["radius"])
        else:
            poly = Polygon(fence["points"])
            c = line.distance(poly) if not line.intersects(poly) else -max(line.intersection(poly).length, 1e-9)
        worst = min(worst, (c, f"keep_out[{j}]"))
    return worst


def _free_space(keep_in: dict, keep_out: list[dict]) -> shapely.Geometry:
    blocked = shapely.union_all([_shape(f) for f in keep_out]) if keep_out else Polygon()
    return _shape(keep_in).difference(blocked)


def _ring(poly: Polygon) -> dict:
    return {"type": "polygon", "points": np.asarray(poly.exterior.coords)[:-1].tolist()}


def _outer_simplified(poly: Polygon, route: LineString, floor: float) -> Polygon:
    """A polygon with fewer vertices that contains ``poly`` and keeps ``floor`` from the route (or ``poly``).

    Candidates: the convex hull, and the polygon grown by ``e`` and simplified by
    ``0.8 e`` (a Douglas-Peucker boundary within ``0.8 e`` of the grown one cannot reach
    the original), with ``e`` half the room the route leaves; each is checked.
    """
    room = route.distance(poly) - floor
    candidates = [poly.convex_hull]
    if room > 0:
        for e in (room / 2, room / 8):
            candidates.append(poly.buffer(e, quad_segs=2).simplify(0.8 * e, preserve_topology=False))
    best = poly
    for c in candidates:
        if (isinstance(c, Polygon) and c.is_valid and not c.interiors and c.contains(poly)
                and route.distance(c) >= floor and len(c.exterior.coords) < len(best.exterior.coords)):
            best = c
    return best


def _corridor_candidate(keep_in, keep_out, route: LineString, width: float, hull_floor: float | None):
    """Fences of the free space within about ``width`` of the route (None if the route leaves it)."""
    corridor = route.simplify(width / 4).buffer(width, quad_segs=2)
    polygons = [f for f in keep_out if f["type"] == "polygon"]
    circles = [f for f in keep_out if f["type"] == "circle"]
    blocks = [p for p in (Polygon(f["points"]) for f in polygons) if p.intersects(corridor)]
    free = _shape(keep_in).intersection(corridor)
    if blocks:
        free = free.difference(shapely.union_all(blocks))
    parts = [p for p in shapely.get_parts(free) if isinstance(p, Polygon) and not p.is_empty]
    if not parts:
        return None
    area = max(parts, key=lambda p: p.intersection(route).length)  # the piece the route runs in
    outs, hulls = [], 0
    for hole in area.interiors:
        poly = Polygon(hole)
        if hull_floor is not None and len(hole.coords) > 5:
            simpler = _outer_simplified(poly, route, hull_floor)
            if simpler is not poly:
                poly, hulls = simpler, hulls + 1
        outs.append(_ring(poly))
    outs += [c for c in circles if area.distance(Point(c["center"])) < float(c["radius"])]
    return _ring(area), outs, hulls


def fit_fences(keep_in: dict, keep_out: list[dict], route_xy, limits: FirmwareLimits, *,
               margin_m: float = 0.0, who: str = "route") -> FittedFences:
    """One vehicle's fences, made to fit ``limits``; the route re-checked against them.

    When the domain's fences fit they are exported as they are. Otherwise only the free
    space near the route is kept: the keep-in is intersected with a corridor around the
    route (so everything farther away lies outside the exported inclusion fence) and the
    keep-outs it touches are cut out of it, their vertices unchanged; islands inside the
    corridor stay exclusion polygons, or become their convex hull if that is what it
    takes (never closer to the route than its nearest fence already was). Corridors of
    :data:`CORRIDOR_WIDTHS_M` are tried, widest first. Each export is one inclusion
    fence, so ArduPilot (intersection) and PX4 (union) read the same area.

    Parameters
    ----------
    keep_in, keep_out : dict, list of dict
        The domain's fences, local metres.
    route_xy : array (k, 2)
        The route the mission flies (its waypoints), metres.
    limits : FirmwareLimits
    margin_m : float
        Clearance the route must keep from every exported fence, metres.
    who : str
        The vehicle, for messages.

    Raises
    ------
    ScenarioError
        The route does not keep ``margin_m`` from the exported fences, or no corridor fits.
    """
    route = LineString(np.asarray(route_xy, dtype=float))
    before = _counts(keep_in, keep_out)
    vertices, circles = _census(keep_in, keep_out)
    if not limits.fence_problems(vertices, circles):
        return _checked(keep_in, keep_out, None, 0, route, limits, margin_m, who, before)
    clearance, _ = route_clearance(route_xy, keep_in, keep_out)
    original = _free_space(keep_in, keep_out)
    problems = []
    for width in (w for w in CORRIDOR_WIDTHS_M if w > 2 * margin_m):
        for floor in (None, max(margin_m, clearance)):
            cand = _corridor_candidate(keep_in, keep_out, route, width, floor)
            if cand is None:
                continue
            inc, outs, hulls = cand
            problems = limits.fence_problems(*_census(inc, outs))
            if not problems:
                if not original.buffer(1e-6).covers(_free_space(inc, outs)):  # never less safe than the scenario
                    raise ScenarioError(f"{who}: internal error: the fitted fence is not inside the scenario's")
                return _checked(inc, outs, width, hulls, route, limits, margin_m, who, before)
    raise ScenarioError(
        f"{who}: its fences ({before[0]} polygons, {before[1]} vertices, {before[2]} circles) do not fit "
        f"{limits.label}, even within {CORRIDOR_WIDTHS_M[-1]:g} m of its route: {'; '.join(problems) or 'no area'}"
    )


def _checked(keep_in, keep_out, corridor, hulls, route, limits, margin_m, who, before) -> FittedFences:
    clearance, nearest = route_clearance(np.asarray(route.coords), keep_in, keep_out)
    if clearance < margin_m:
        where = "crosses" if clearance < 0 else f"comes {clearance:.2f} m from"
        raise RouteTooClose(f"{who}: its route {where} its exported {nearest}, needs >= {margin_m:g} m (--margin)")
    vertices, circles = _census(keep_in, keep_out)
    return FittedFences(keep_in=keep_in, keep_out=keep_out, corridor_m=corridor, hulls=hulls, clearance_m=clearance,
                        nearest=nearest, before=before, after=_counts(keep_in, keep_out),
                        items=sum(vertices) + circles, storage_bytes=limits.storage_bytes(vertices, circles))
