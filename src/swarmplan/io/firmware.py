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
  "Fence exceeds storage size" otherwise; the breach return point is one fence item;
* rally points (``libraries/AP_Rally/AP_Rally.cpp``, ``get_rally_max()``): the rally
  storage over 15 bytes per point, 150 + 300 + 300 bytes on Rover and Plane (50 points,
  "On Pixhawk this gives ... 50 rally points") and 90 + 300 + 300 on Copter (46);
* inclusion fences are intersected unless ``FENCE_OPTIONS`` has ``INCLUSION_UNION``;
* mission commands: ``(storage size - 4) / 15`` (``num_commands_max``): 655 on
  Rover/Plane, 650 on Copter with the same layout (the home position takes one).

PX4 (``src/modules/dataman/dataman.h``, ``src/modules/dataman/Kconfig``): fence items
(polygon vertices and circles) are capped at ``DM_KEY_FENCE_POINTS_MAX``: 64 in the
dataman of 2023 on, 128 in older releases and 16 on ``MEMORY_CONSTRAINED_SYSTEM``
boards, where item 0 held the statistics; an upload beyond it is answered
``MAV_MISSION_NO_SPACE``. We take 63 (the least of the current ones, less that slot).
A breach return point (``MAV_CMD_NAV_FENCE_RETURN_POINT``) takes a fence slot, but the
navigator skips it (``Geofence``: "TODO: do we need to store this?"). Rally ("safe")
points: ``DM_KEY_SAFE_POINTS_MAX``, 32 in the dataman of 2023 on, 8 before with item 0
the statistics: we take 7.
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
from swarmplan.fences import ROUND, SAFE_SIDE, as_polygon, grow

FIRMWARES = ("ardupilot", "px4")
DEFAULT_FIRMWARE = "ardupilot"
#: Firmware names for messages.
FIRMWARE_NAMES = {"ardupilot": "ArduPilot", "px4": "PX4"}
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
    rally_points_max : int
        Rally points stored (their own storage, not fence items).
    uses_breach_return : bool
        The firmware flies to the fence's breach return point (PX4 stores and ignores it).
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
    rally_points_max: int
    uses_breach_return: bool
    sources: tuple[str, ...]

    def storage_bytes(self, polygon_vertices: list[int], circles: int, return_point: bool = False) -> int | None:
        """ArduPilot's fence storage for these items (header, items, return point, end marker), bytes."""
        if self.fence_storage_bytes is None:
            return None
        return 4 + sum(2 + 8 * n for n in polygon_vertices) + 13 * circles + 9 * bool(return_point) + 1

    def fence_problems(self, polygon_vertices: list[int], circles: int, return_point: bool = False) -> list[str]:
        """Why these fence items (and a breach return point) do not fit (empty when they do)."""
        out = []
        big = [n for n in polygon_vertices if self.polygon_vertices_max and n > self.polygon_vertices_max]
        if big:
            out.append(f"a polygon of {max(big)} vertices (at most {self.polygon_vertices_max})")
        items = sum(polygon_vertices) + circles + bool(return_point)
        if items > self.fence_items_max:
            out.append(f"{items} fence items (at most {self.fence_items_max})")
        used = self.storage_bytes(polygon_vertices, circles, return_point)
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
    "ArduPilot libraries/AP_Rally/AP_Rally.cpp: get_rally_max() = rally storage / 15",
)
_PX4_SOURCES = (
    "PX4 src/modules/dataman/dataman.h: DM_KEY_FENCE_POINTS_MAX (64; 128 before 2023, 16 on small boards)",
    "PX4 src/modules/dataman/Kconfig: NUM_MISSION_ITEMS_SUPPORTED default 500",
    "PX4 src/modules/navigator/mission_block.cpp: NAV_CMD_DELAY waits param1 seconds only",
    "PX4 src/modules/dataman/dataman.h: DM_KEY_SAFE_POINTS_MAX (32; 8 before 2023, item 0 the statistics)",
    "PX4 src/modules/navigator/geofence.cpp: NAV_CMD_FENCE_RETURN_POINT is skipped",
)

_ARDUPILOT_LARGE = dict(firmware="ardupilot", polygon_vertices_max=255, fence_items_max=84, fence_storage_bytes=672,
                        mission_items_max=655, absolute_delay=True, delay_while_flying=True, fence_margin_default_m=2.0,
                        rally_points_max=50, uses_breach_return=True, sources=_AP_SOURCES)
#: (firmware, vehicle type) -> limits.
LIMITS: dict[tuple[str, str], FirmwareLimits] = {
    ("ardupilot", "boat"): FirmwareLimits(label="ArduPilot Rover (boat)", **_ARDUPILOT_LARGE),
    ("ardupilot", "rover"): FirmwareLimits(label="ArduPilot Rover", **_ARDUPILOT_LARGE),
    ("ardupilot", "plane"): FirmwareLimits(label="ArduPilot Plane",
                                           **{**_ARDUPILOT_LARGE, "delay_while_flying": False}),
    # QuadPlane is ArduPlane: its NAV_DELAY ends at once while armed too (verify_nav_delay).
    ("ardupilot", "vtol"): FirmwareLimits(label="ArduPilot Plane (QuadPlane)",
                                          **{**_ARDUPILOT_LARGE, "delay_while_flying": False}),
    ("ardupilot", "copter"): FirmwareLimits(label="ArduPilot Copter", **{**_ARDUPILOT_LARGE, "fence_items_max": 70,
                                                                         "fence_storage_bytes": 560,
                                                                         "mission_items_max": 650,
                                                                         "rally_points_max": 46}),
    **{("px4", v): FirmwareLimits(firmware="px4", label=f"PX4 ({v})", polygon_vertices_max=None, fence_items_max=63,
                                  fence_storage_bytes=None, mission_items_max=500, absolute_delay=False,
                                  delay_while_flying=True, fence_margin_default_m=0.0, rally_points_max=7,
                                  uses_breach_return=False, sources=_PX4_SOURCES)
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
#: How far a fitted fence as read may reach past the scenario's free space, metres: a
#: corridor's new vertices on a fence's side, stored to 1e-7 degree (``written``), move
#: by up to 1.1 cm in latitude and in longitude (1.6 cm together), and its sides are
#: read within 5 mm (the route is checked against the fence as read, so it keeps its margin).
AS_READ_TOLERANCE_M = 0.025
#: A circle as a polygon (a keep-in clipped to a corridor, the free space checked) is at
#: most this far from it, metres: inside a keep-in, containing a keep-out.
CIRCLE_TOLERANCE_M = 0.001


@dataclass(frozen=True)
class Margins:
    """The clearance a route must keep from each fence of its domain, and why.

    Attributes
    ----------
    keep_in : float
        Metres from the keep-in.
    keep_out : tuple of float
        Metres from each keep-out, in the domain's order.
    origin : str
        Where the numbers come from, for messages (``"--margin"``).
    """

    keep_in: float
    keep_out: tuple[float, ...]
    origin: str = "--margin"

    @classmethod
    def uniform(cls, margin_m: float, keep_outs: int, origin: str = "--margin") -> "Margins":
        """The same clearance from every fence."""
        return cls(float(margin_m), (float(margin_m),) * keep_outs, origin)

    def values(self, has_keep_in: bool = True) -> list[float]:
        """Keep-in (if any), then keep-outs: the order of :func:`fence_clearances`."""
        return ([self.keep_in] if has_keep_in else []) + list(self.keep_out)

    @property
    def least(self) -> float:
        return min([self.keep_in, *self.keep_out])

    @property
    def most(self) -> float:
        return max([self.keep_in, *self.keep_out])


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
        Fence items exported (vertices + circles + the breach return point).
    storage_bytes : int or None
        ArduPilot fence storage used.
    margins : Margins
        The clearance the route was checked to keep from each of the domain's fences.
    return_point : bool
        A breach return point is exported with the fences.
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
    margins: Margins
    return_point: bool = False


def _census(keep_in: dict | None, keep_out: list[dict]) -> tuple[list[int], int]:
    """(each polygon's vertices as written, circles)."""
    fences = ([keep_in] if keep_in else []) + list(keep_out)
    return ([f.get("written_vertices", len(f["points"])) for f in fences if f["type"] == "polygon"],
            sum(f["type"] == "circle" for f in fences))


def _counts(keep_in, keep_out) -> tuple[int, int, int]:
    vertices, circles = _census(keep_in, keep_out)
    return len(vertices), sum(vertices), circles


def _as_written(keep_in: dict | None, keep_out: list[dict], written) -> tuple[dict | None, list[dict]]:
    """The fences as the firmware will read them (``written``: see :func:`fit_fences`)."""
    if written is None:
        return keep_in, list(keep_out)

    def one(f):
        if f is None:
            return f
        if f["type"] == "circle":  # its centre is stored as a vertex is
            centre, _ = written(np.asarray([f["center"]], dtype=float))
            return {**f, "center": np.asarray(centre, dtype=float)[0].tolist()}
        ring, count = written(np.asarray(f["points"], dtype=float))
        return {**f, "points": np.asarray(ring, dtype=float).tolist(), "written_vertices": int(count)}

    return one(keep_in), [one(f) for f in keep_out]


def _shape(fence: dict, role: str) -> shapely.Geometry:
    return as_polygon(fence, SAFE_SIDE[role], CIRCLE_TOLERANCE_M)


def fence_clearances(route_xy, keep_in: dict | None, keep_out: list[dict]) -> list[tuple[float, str]]:
    """Distance from a route to each fence it must respect: keep-in (if any), then keep-outs.

    Parameters
    ----------
    route_xy : array (k, 2)
        The route as the vehicle flies it (waypoints joined by straight legs), metres.
    keep_in, keep_out : dict, list of dict
        Fences in local metres (circles exact, polygons as given).

    Returns
    -------
    list of (float, str)
        Metres, negative when the route crosses the fence (minus the length of route
        on the wrong side), and ``"keep-in"`` or ``"keep_out[j]"``.
    """
    pts = np.asarray(route_xy, dtype=float)
    line = LineString(pts) if len(pts) > 1 else Point(pts[0])
    out = []
    if keep_in:
        if keep_in["type"] == "circle":
            # a polyline's farthest point from the centre is one of its vertices
            c = float(keep_in["radius"]) - np.hypot(*(pts - np.asarray(keep_in["center"])).T).max()
        else:
            poly = Polygon(keep_in["points"])
            c = poly.exterior.distance(line) if poly.covers(line) else -max(line.difference(poly).length, 1e-9)
        out.append((float(c), "keep-in"))
    for j, fence in enumerate(keep_out):
        if fence["type"] == "circle":
            c = line.distance(Point(fence["center"])) - float(fence["radius"])
        else:
            poly = Polygon(fence["points"])
            c = line.distance(poly) if not line.intersects(poly) else -max(line.intersection(poly).length, 1e-9)
        out.append((float(c), f"keep_out[{j}]"))
    return out


def route_clearance(route_xy, keep_in: dict | None, keep_out: list[dict]) -> tuple[float, str]:
    """Smallest distance from a route to the fences it must respect, and which fence
    (see :func:`fence_clearances`; ``(inf, "")`` without fences)."""
    return min(fence_clearances(route_xy, keep_in, keep_out), default=(math.inf, ""))


def _where(clearance: float) -> str:
    return "crosses" if clearance < 0 else f"comes {clearance:.2f} m from"


def free_space(keep_in: dict, keep_out: list[dict]) -> shapely.Geometry:
    """Inside the keep-in, outside every keep-out (circles as polygons within 1 mm of them, on
    the safe side: inside a keep-in, containing a keep-out), metres."""
    blocked = shapely.union_all([_shape(f, "keep_out") for f in keep_out]) if keep_out else Polygon()
    return _shape(keep_in, "keep_in").difference(blocked)


def _ring(poly: Polygon) -> dict:
    return {"type": "polygon", "points": np.asarray(poly.exterior.coords)[:-1].tolist()}


def _outer_simplified(poly: Polygon, route: LineString, floor: float) -> Polygon:
    """A polygon with fewer vertices that contains ``poly`` and keeps ``floor`` from the route (or ``poly``).

    Candidates: the convex hull, and the polygon grown by ``e`` and simplified by
    ``0.8 e`` (the round grow of 2 segments per quarter circle keeps ``0.83 e``,
    :func:`swarmplan.fences.kept_margin`, so a Douglas-Peucker boundary within ``0.8 e``
    of it cannot reach the original), with ``e`` half the room the route leaves; each
    is checked.
    """
    room = route.distance(poly) - floor
    candidates = [poly.convex_hull]
    if room > 0:
        for e in (room / 2, room / 8):
            grown = grow(poly, e, join=ROUND, quad_segs=2, factor=1.0)
            candidates.append(grown.simplify(0.8 * e, preserve_topology=False))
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
    free = _shape(keep_in, "keep_in").intersection(corridor)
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
               margin_m: float = 0.0, margins: Margins | None = None, return_point: bool = False,
               who: str = "route", written=None) -> FittedFences:
    """One vehicle's fences, made to fit ``limits``; the route re-checked against them.

    The route must first keep its clearance from each of the domain's fences as given
    (``margins``, else ``margin_m`` from every fence). When the fences fit (with a breach
    return point, if ``return_point``) they are exported as they are. Otherwise only the
    free space near the route is kept: the keep-in is intersected with a corridor around
    the route (so everything farther away lies outside the exported inclusion fence) and
    the keep-outs it touches are cut out of it, their vertices unchanged; islands inside
    the corridor stay exclusion polygons, or become a simpler polygon that contains them
    if that is what it takes (never closer to the route than the largest clearance asked
    for, nor than its nearest fence already was). Corridors of :data:`CORRIDOR_WIDTHS_M`
    wider than twice the largest clearance are tried, widest first; the corridor's edge
    lies at least 3/4 of its width from the route. Each export is one inclusion fence,
    so ArduPilot (intersection) and PX4 (union) read the same area. Finally the route is
    checked against the exported fences (at least the least clearance asked for).

    Parameters
    ----------
    keep_in, keep_out : dict, list of dict
        The domain's fences, local metres: the fences the firmware is to enforce.
    route_xy : array (k, 2)
        The route the mission flies (its waypoints), metres.
    limits : FirmwareLimits
    margin_m : float
        Clearance the route must keep from every fence, metres (without ``margins``).
    margins : Margins, optional
        Clearance per fence (one per keep-out).
    return_point : bool
        A breach return point is exported too (one fence item, 9 bytes on ArduPilot).
    who : str
        The vehicle, for messages.
    written : callable, optional
        A polygon's ring (k, 2) local metres -> (the ring as the firmware reads it back,
        local metres; the vertices it is written with). A lon/lat export's sides are
        read straight in lon/lat, which bows on the plane: every fence, given and
        fitted, is counted and checked as read. Default: as it is.

    Raises
    ------
    RouteTooClose
        The route does not keep its clearance from a fence, or from the exported fences.
    ScenarioError
        No corridor fits.
    """
    need = margins if margins is not None else Margins.uniform(margin_m, len(keep_out))
    if len(need.keep_out) != len(keep_out):
        raise ValueError(f"{len(need.keep_out)} keep-out margins for {len(keep_out)} keep-outs")
    route = LineString(np.asarray(route_xy, dtype=float))
    keep_in, keep_out = _as_written(keep_in, keep_out, written)
    before = _counts(keep_in, keep_out)
    each = fence_clearances(route_xy, keep_in, keep_out)
    for (c, name), req in zip(each, need.values(keep_in is not None)):
        if c < req:
            raise RouteTooClose(f"{who}: its route {_where(c)} its {name}, needs >= {req:g} m ({need.origin})")
    vertices, circles = _census(keep_in, keep_out)
    if not limits.fence_problems(vertices, circles, return_point):
        return _checked(keep_in, keep_out, None, 0, route, limits, need, return_point, who, before)
    clearance = min(c for c, _ in each)
    original = free_space(keep_in, keep_out)
    problems = []
    for width in (w for w in CORRIDOR_WIDTHS_M if w > 2 * need.most):
        for floor in (None, max(need.most, clearance)):
            cand = _corridor_candidate(keep_in, keep_out, route, width, floor)
            if cand is None:
                continue
            inc, outs = _as_written(*cand[:2], written)
            hulls = cand[2]
            problems = limits.fence_problems(*_census(inc, outs), return_point)
            if not problems:
                slack = 1e-6 if written is None else AS_READ_TOLERANCE_M
                if not original.buffer(slack).covers(free_space(inc, outs)):  # never less safe than the scenario
                    if written is None:
                        raise ScenarioError(f"{who}: internal error: the fitted fence is not inside the scenario's")
                    # as read: a long corridor side written straight on the plane bows out
                    # in lon/lat, over an island the corridor left out; the next, or with
                    # points put into the sides (the caller's retry)
                    problems = ["its corridor as read in lon/lat reaches past the scenario's fences"]
                    continue
                return _checked(inc, outs, width, hulls, route, limits, need, return_point, who, before)
    raise ScenarioError(
        f"{who}: its fences ({before[0]} polygons, {before[1]} vertices, {before[2]} circles) do not fit "
        f"{limits.label}, even within {CORRIDOR_WIDTHS_M[-1]:g} m of its route: {'; '.join(problems) or 'no area'}"
    )


def _checked(keep_in, keep_out, corridor, hulls, route, limits, need, return_point, who, before) -> FittedFences:
    clearance, nearest = route_clearance(np.asarray(route.coords), keep_in, keep_out)
    if clearance < need.least:
        raise RouteTooClose(f"{who}: its route {_where(clearance)} its exported {nearest}, "
                            f"needs >= {need.least:g} m ({need.origin})")
    vertices, circles = _census(keep_in, keep_out)
    return FittedFences(keep_in=keep_in, keep_out=keep_out, corridor_m=corridor, hulls=hulls, clearance_m=clearance,
                        nearest=nearest, before=before, after=_counts(keep_in, keep_out),
                        items=sum(vertices) + circles + bool(return_point),
                        storage_bytes=limits.storage_bytes(vertices, circles, return_point), margins=need,
                        return_point=return_point)
