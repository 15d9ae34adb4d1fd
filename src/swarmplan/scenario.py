"""The scenario: fences per domain, platforms, link ranges; validation.

A scenario in the contract form (``docs/scenario-format.md``) is validated with
pydantic by :func:`validate_scenario`.  Every refusal becomes a
:class:`~swarmplan.errors.ScenarioError` with one line that names the field, e.g.
``platforms[3].speed_mps: must be > 0``.  This module knows no file format: files,
the built-in example and geographic extensions are read by :mod:`swarmplan.io.loader`.
"""

from __future__ import annotations

import math
from functools import cached_property
from typing import Annotated, Any, Literal, Union

import numpy as np
import shapely
from pydantic import (AfterValidator, BaseModel, BeforeValidator, ConfigDict, Discriminator, Field, PrivateAttr, Tag,
                      ValidationError, field_validator, model_validator)

from .errors import ScenarioError, brief
from .fences import INNER, circle_polygon
from .validation import LABEL_MAX, FieldError, check_label, not_bool, one_line


# -- magnitude limits (docs/scenario-format.md, "Ranges") ------------------------------
# Beyond them the geometry loses its precision or overflows (a 1e13 m fence, a 1e308 m
# radius), a kernel's loops lose their bound (a speed of 1e-320 m/s), or seeding and
# memory blow up (10**7 waypoints).  Inside them float64 still resolves micrometres.

#: Largest |x| or |y| of a point in the local plane, metres (10,000 km).
COORD_MAX = 1e7
#: Largest circle radius, turning radius, safety radius or link range, metres.
LENGTH_MAX = 1e7
#: Speeds, m/s.
SPEED_MIN, SPEED_MAX = 1e-3, 1e4
#: Time step of the discrete check, seconds.
TIME_STEP_MIN, TIME_STEP_MAX = 1e-3, 1e5
#: The discrete check samples every time step: the slowest platform's straight route
#: may take at most this many steps (more would not finish in a day).
TIME_STEPS_MAX = 1_000_000
#: Altitude of a domain, metres.
ALTITUDE_MAX = 1e5
#: Altitude layers of one domain.
LAYERS_MAX = 100
#: Platforms of one scenario (pairs grow as N^2: 12.5 million at this many).
PLATFORMS_MAX = 5_000
#: Free waypoints of one platform.
WAYPOINTS_MAX = 500
# Characters of an id or name: LABEL_MAX (200), from swarmplan.validation.
#: Solver block limits: population, generations, F0, penalty M.
POPULATION_MAX, GENERATIONS_MAX, F0_MAX, PENALTY_MAX = 100_000, 1_000_000, 2.0, 1e12
#: Longest departure delay an execution envelope may allow, seconds (one day).
TOLERANCE_DELAY_MAX = 86_400.0
#: Longest arrival window a scenario may give (``arrival_window_s``), seconds (one day).
ARRIVAL_WINDOW_MAX = 86_400.0

#: The execution envelope planned for when neither the scenario (``tolerance``) nor the
#: caller names one: every vehicle may leave up to 10 s late and move within 5 % of its
#: planned speed.  Chosen in ``benchmarks/results/robustness_price.md``: the cheapest
#: envelope whose plans survive >= 99 % of the robustness command's default errors (speed
#: sd 3 %, delays up to 10 s) on the lake, the crossing and the Bay of Islands (99.4 %,
#: 99.7 %, 100 %, at +1.2 %, +0.6 %, +0.1 % ATT); 10 s and 3 % gave 96.0-97.2 %.
DEFAULT_TOLERANCE = (10.0, 5.0)


def _at_least(low: float):
    """After-validator ``value >= low`` (the ``> 0`` check runs first, so 0 says "> 0")."""
    def check(v: float) -> float:
        if v < low:
            raise ValueError(f"must be >= {low:g}")
        return v
    return AfterValidator(check)


# (the before-validator goes last: placed first, it would make NaN fail "> 0" instead)
Finite = Annotated[float, Field(allow_inf_nan=False), BeforeValidator(not_bool)]
Positive = Annotated[float, Field(gt=0, allow_inf_nan=False), BeforeValidator(not_bool)]
NonNegative = Annotated[float, Field(ge=0, allow_inf_nan=False), BeforeValidator(not_bool)]
Coordinate = Annotated[float, Field(ge=-COORD_MAX, le=COORD_MAX, allow_inf_nan=False), BeforeValidator(not_bool)]
Length = Annotated[float, Field(gt=0, le=LENGTH_MAX, allow_inf_nan=False), BeforeValidator(not_bool)]
Speed = Annotated[float, Field(gt=0, le=SPEED_MAX, allow_inf_nan=False), _at_least(SPEED_MIN),
                  BeforeValidator(not_bool)]
TimeStep = Annotated[float, Field(gt=0, le=TIME_STEP_MAX, allow_inf_nan=False), _at_least(TIME_STEP_MIN),
                     BeforeValidator(not_bool)]
Label = Annotated[str, Field(min_length=1, max_length=LABEL_MAX), AfterValidator(check_label)]
Point = tuple[Coordinate, Coordinate]
Altitude = Annotated[NonNegative, Field(le=ALTITUDE_MAX)]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Circle(_Model):
    """A circular fence: centre (metres) and radius (metres)."""

    type: Literal["circle"]
    center: Point
    radius: Length
    name: Label | None = None
    #: Record of a fence margin already in ``radius`` (see :mod:`swarmplan.io.margins`).
    applied_margin_m: NonNegative | None = None
    outline_radius: Length | None = None

    def contains(self, p) -> bool:
        """True when the point lies strictly inside the disc."""
        return math.hypot(p[0] - self.center[0], p[1] - self.center[1]) < self.radius

    def covers(self, p) -> bool:
        """True when the point lies inside the disc or on its boundary."""
        return math.hypot(p[0] - self.center[0], p[1] - self.center[1]) <= self.radius

    def shape(self, quad_segs: int = 64) -> shapely.Geometry:
        """The inscribed polygon of ``4 * quad_segs`` sides (drawing, distance previews;
        :func:`swarmplan.fences.as_polygon` for a polygon on a chosen side)."""
        return circle_polygon(self.center, self.radius, INNER, 4 * quad_segs)


class Polygon(_Model):
    """A simple polygon fence, not closed (the first point is not repeated)."""

    type: Literal["polygon"]
    points: list[Point] = Field(min_length=3)
    name: Label | None = None
    #: Record of a fence margin already in ``points``; ``outline`` is the fence as
    #: written (see :mod:`swarmplan.io.margins`).
    applied_margin_m: NonNegative | None = None
    outline: list[Point] | None = None
    #: A chart fence's ``simplify_m``: its boundary may lie this much nearer the chart's.
    chart_simplify_m: NonNegative | None = None

    @field_validator("points")
    @classmethod
    def _simple(cls, pts: list[Point]) -> list[Point]:
        if len(pts) > 3 and tuple(pts[0]) == tuple(pts[-1]):
            pts = pts[:-1]  # tolerate an explicitly closed ring
        ring = shapely.LinearRing(pts)
        if not ring.is_simple:
            raise ValueError("polygon is self-intersecting")
        if shapely.Polygon(ring).area <= 0.0:
            raise ValueError("polygon has zero area")
        return pts

    @cached_property
    def _shape(self) -> shapely.Polygon:
        poly = shapely.Polygon(self.points)
        shapely.prepare(poly)
        return poly

    def contains(self, p) -> bool:
        """True when the point lies strictly inside the polygon."""
        return bool(self._shape.contains(shapely.Point(p)))

    def covers(self, p) -> bool:
        """True when the point lies inside the polygon or on its boundary."""
        return bool(self._shape.covers(shapely.Point(p)))

    def shape(self, quad_segs: int = 64) -> shapely.Geometry:
        return self._shape


Fence = Annotated[Union[Circle, Polygon], Field(discriminator="type")]


#: Domain names whose platforms default to ``kind: surface`` (boats); others are air.
SURFACE_NAMES = frozenset({"sea", "water", "surface", "usv"})


def default_kind(domain_name: str) -> str:
    """The ``kind`` of a domain that does not state one: ``"surface"`` or ``"air"``.

    ``sea``, ``water``, ``surface`` and ``usv`` (any case) are surface; anything
    else is air.
    """
    return "surface" if str(domain_name).lower() in SURFACE_NAMES else "air"


def flow_vector(speed_mps: float, toward_deg: float) -> np.ndarray:
    """A flow's velocity from its speed and the direction it goes *toward* (degrees
    clockwise from north, +y): ``(east, north)`` m/s, shape (2,).  The one conversion
    (the robustness command's ``--current``/``--wind`` use it too)."""
    a = math.radians(toward_deg)
    return np.array([speed_mps * math.sin(a), speed_mps * math.cos(a)])


class SteadyFlow(_Model):
    """A steady, uniform flow over a domain: the current under its boats or the wind
    around its aircraft.  ``toward_deg`` is the direction the flow goes *toward*,
    degrees clockwise from north (+y): ``{"speed_mps": 0.5, "toward_deg": 90}`` is a
    0.5 m/s current setting east (for wind this is the opposite of the meteorological
    "wind from")."""

    speed_mps: Annotated[NonNegative, Field(le=SPEED_MAX)]
    toward_deg: Annotated[Finite, Field(ge=-360, le=360)]

    def vector(self) -> np.ndarray:
        """(2,) m/s, ``(east, north)`` (:func:`flow_vector`)."""
        return flow_vector(self.speed_mps, self.toward_deg)


#: Default tolerance of a gridded flow: legs are split so that the flow changes by at
#: most this much along one piece, m/s.
FLOW_TOLERANCE_MPS = 0.05


class FlowGrid(_Model):
    """A flow sampled on a regular grid of the local plane and a regular time axis:
    node ``(k, j, i)`` is at ``x0 + i dx``, ``y0 + j dy``, ``t0_s + k dt_s`` seconds from
    the mission's start; ``u``, ``v`` (east, north, m/s) flattened in that order."""

    x0: Coordinate
    y0: Coordinate
    dx: Length
    dy: Length
    nx: int = Field(ge=1, le=4096)
    ny: int = Field(ge=1, le=4096)
    t0_s: Finite
    dt_s: Positive
    nt: int = Field(ge=1, le=100_000)
    u: list[Annotated[Finite, Field(ge=-SPEED_MAX, le=SPEED_MAX)]]
    v: list[Annotated[Finite, Field(ge=-SPEED_MAX, le=SPEED_MAX)]]

    @model_validator(mode="after")
    def _sizes(self) -> "FlowGrid":
        n = self.nt * self.ny * self.nx
        for name in ("u", "v"):
            if len(getattr(self, name)) != n:
                raise ValueError(f"{name} must hold nt * ny * nx = {n} values, has {len(getattr(self, name))}")
        return self

    def arrays(self) -> np.ndarray:
        """(nt, ny, nx, 2) m/s."""
        shape = (self.nt, self.ny, self.nx)
        return np.stack([np.reshape(self.u, shape), np.reshape(self.v, shape)], axis=-1).astype(float)


class GridFlow(_Model):
    """A gridded flow (from a forecast file, :mod:`swarmplan.io.flows`): ``grid``, whether
    values beyond its edges hold the edge values, and the tolerance legs are split to."""

    grid: FlowGrid
    hold_edges: bool = False
    tolerance_mps: Annotated[Positive, Field(le=SPEED_MAX)] = FLOW_TOLERANCE_MPS
    file: str | None = None
    valid_from: str | None = None

    def uniform(self) -> np.ndarray | None:
        """(2,) m/s when the field is the same everywhere and always, else None."""
        a = self.grid.arrays().reshape(-1, 2)
        return a[0].copy() if np.all(a == a[0]) else None


def _flow_kind(v: Any) -> str:
    return "gridded_flow" if isinstance(v, GridFlow) or (isinstance(v, dict) and "grid" in v) else "steady_flow"


#: A domain's flow: steady, or gridded (a ``grid``).
Flow = Annotated[Union[Annotated[SteadyFlow, Tag("steady_flow")], Annotated[GridFlow, Tag("gridded_flow")]],
                 Discriminator(_flow_kind)]


class Domain(_Model):
    """One domain: one keep-in fence, any number of keep-outs.

    ``kind`` says what its platforms are: ``"surface"`` (boats, USVs) or ``"air"``
    (aircraft, UAVs).  Exports (the QGroundControl vehicle type) and figures use it,
    never the domain's name.  When a scenario omits it, it follows the name (see
    :func:`default_kind`); a lone ``Domain`` defaults to air.
    """

    kind: Literal["surface", "air"] = "air"
    altitude_m: Annotated[NonNegative, Field(le=ALTITUDE_MAX)] = 0.0
    #: Altitude layers (metres above ground) its aircraft fly at, one layer each (the
    #: planner assigns them, or a platform fixes its own ``altitude_m``); with them, two
    #: aircraft at least ``vertical_separation_m`` apart vertically never conflict and
    #: links count 3-D distance (see :mod:`swarmplan.layers`).  None: one altitude,
    #: ``altitude_m``, and planar checks (the paper's model).
    altitude_layers_m: Annotated[list[Altitude], Field(min_length=1, max_length=LAYERS_MAX)] | None = None
    vertical_separation_m: Length | None = None
    keep_in: Fence
    keep_out: list[Fence] = Field(default_factory=list)
    #: What a ``qgc_fence`` source said besides its fences (lon/lat): ``source``,
    #: ``firmware_type``, ``inclusion_rule``, ``breach_return``, ``rally_points``; kept
    #: for exports (see :func:`swarmplan.io.qgc_import.read_fence_record`).
    qgc: dict[str, Any] | None = None
    #: The flow its platforms move in (current for surface, wind for air); None: still.
    flow: Flow | None = None

    @property
    def layered(self) -> bool:
        """True when the domain's aircraft fly at altitude layers."""
        return self.altitude_layers_m is not None

    def fence_margins(self) -> dict[str, Any]:
        """Margins in the fences (metres): ``{"keep_in": m, "keep_out": [m, ...]}``."""
        return {"keep_in": self.keep_in.applied_margin_m or 0.0,
                "keep_out": [f.applied_margin_m or 0.0 for f in self.keep_out]}

    def bounds(self) -> tuple[float, float, float, float]:
        """Bounding box of the keep-in, ``(xmin, ymin, xmax, ymax)`` in metres."""
        if isinstance(self.keep_in, Circle):
            (cx, cy), r = self.keep_in.center, self.keep_in.radius
            return cx - r, cy - r, cx + r, cy + r
        pts = np.asarray(self.keep_in.points)
        return (*pts.min(axis=0), *pts.max(axis=0))


Accel = Annotated[float, Field(gt=0, le=1000.0, allow_inf_nan=False), BeforeValidator(not_bool)]


class PlatformDynamics(_Model):
    """A platform's own vehicle dynamics, over its firmware's defaults (:mod:`swarmplan.dynamics`):
    m/s^2, m/s^3 and metres; omitted fields keep the defaults."""

    accel_mps2: Accel | None = None
    decel_mps2: Accel | None = None
    jerk_mps3: Accel | None = None
    lateral_accel_mps2: Accel | None = None
    corner_deviation_m: NonNegative | None = None
    start_moving: bool | None = None
    stops_at_end: bool | None = None


class Platform(_Model):
    """One vehicle: a start, a finish, n_i free waypoints between them.

    ``dynamics`` (optional) overrides its firmware's acceleration and cornering
    defaults (:class:`PlatformDynamics`). ``vehicle_type`` (optional) is what the vehicle is, for exports (the autopilot's
    vehicle type, takeoff and landing items): ``boat`` or ``rover`` in a surface
    domain, ``plane``, ``copter`` or ``vtol`` in an air domain.  Without it a surface
    platform is a boat and an air platform a plane (the first of :data:`VEHICLE_TYPES`;
    :class:`swarmplan.mission.Vehicle` settles it).
    """

    id: Label
    domain: str
    start: Point
    finish: Point
    speed_mps: Speed
    min_turn_radius_m: Length
    safety_radius_m: Length
    waypoints: Annotated[int, BeforeValidator(not_bool)] = Field(ge=0, le=WAYPOINTS_MAX)
    vehicle_type: Literal["boat", "rover", "plane", "copter", "vtol"] | None = None
    #: An aircraft's own altitude layer (metres above ground), one of its domain's
    #: ``altitude_layers_m``; None: the planner chooses (:func:`swarmplan.layers.assign_layers`).
    altitude_m: Altitude | None = None
    #: Overrides of the vehicle-dynamics timing model (the plan's with ``timing: dynamics``,
    #: ``swarmplan fly``'s monitor, SITL runs).
    dynamics: PlatformDynamics | None = None


#: The vehicle types each domain kind allows; the first is the default (surface platforms
#: are boats; air platforms planes: the paper's UAVs fly 20-30 m/s with turn radii of tens
#: of metres, a fixed-wing profile).
VEHICLE_TYPES = {"surface": ("boat", "rover"), "air": ("plane", "copter", "vtol")}


class Override(_Model):
    """A link range for one pair of platforms; ``None`` means no link is needed."""

    between: tuple[str, str]
    range_m: Length | None


class SolverConfig(_Model):
    """Solver settings from the scenario file; command-line options override them."""

    algorithm: str = Field("auto", max_length=40)
    population: int = Field(200, ge=4, le=POPULATION_MAX)
    generations: int = Field(500, ge=0, le=GENERATIONS_MAX)
    F0: Annotated[Positive, Field(le=F0_MAX)] = 0.3
    CR: Annotated[float, Field(ge=0, le=1)] = 0.1
    penalty_M: Annotated[Positive, Field(le=PENALTY_MAX)] = 1000.0


def check_tolerance(tolerance) -> tuple[float, float]:
    """An execution envelope ``(delay_s, speed_pct)`` as two floats.

    Raises
    ------
    ValueError
        Naming what is wrong: not two numbers, a delay that is negative, not finite or
        over :data:`TOLERANCE_DELAY_MAX`, a speed band that is negative, not finite or
        100 % or more.
    """
    if isinstance(tolerance, dict):
        tolerance = (tolerance.get("delay_s"), tolerance.get("speed_pct"))
    try:
        delay, pct = tolerance
        if isinstance(delay, bool) or isinstance(pct, bool):
            raise TypeError
        delay, pct = float(delay), float(pct)
    except (TypeError, ValueError):
        raise ValueError("must be two numbers, delay_s and speed_pct (e.g. 10,5)") from None
    if not (math.isfinite(delay) and 0.0 <= delay <= TOLERANCE_DELAY_MAX):
        raise ValueError(f"delay_s must be a number of seconds from 0 to {TOLERANCE_DELAY_MAX:g}, not {delay:g}")
    if not (math.isfinite(pct) and 0.0 <= pct < 100.0):
        raise ValueError(f"speed_pct must be >= 0 and < 100 (per cent of the planned speed), not {pct:g}")
    return delay + 0.0, pct + 0.0  # -0.0 reads as 0


class Tolerance(_Model):
    """The execution envelope a plan must hold for: every vehicle may depart up to
    ``delay_s`` seconds after its scheduled departure and move at any speed within
    ``speed_pct`` per cent of its planned speed, each independently of the others."""

    delay_s: Annotated[float, Field(ge=0, le=TOLERANCE_DELAY_MAX, allow_inf_nan=False), BeforeValidator(not_bool)]
    speed_pct: Annotated[float, Field(ge=0, lt=100, allow_inf_nan=False), BeforeValidator(not_bool)]

    def pair(self) -> tuple[float, float]:
        return float(self.delay_s), float(self.speed_pct)


class Scenario(_Model):
    """A validated scenario.  Coordinates are metres in a local plane (x east, y north)."""

    name: Label = "scenario"
    description: str = ""
    time_step_s: TimeStep
    domains: dict[Label, Domain] = Field(min_length=1)
    communication_range_m: dict[str, Length | None] = Field(default_factory=dict)
    communication_overrides: list[Override] = Field(default_factory=list)
    platforms: list[Platform] = Field(min_length=1, max_length=PLATFORMS_MAX)
    solver: SolverConfig = Field(default_factory=SolverConfig)
    tolerance: Tolerance | None = None  # None: DEFAULT_TOLERANCE, unless the caller says
    #: Seconds by which arrivals may spread: each vehicle arrives up to this long after the
    #: common arrival of eq. 14, its hold a decision of the plan (a later departure at no
    #: cost in travel time: a timing lever for crossings).  None or 0: everybody arrives
    #: together, the paper's model (:attr:`window_s`).
    arrival_window_s: Annotated[float, Field(ge=0, le=ARRIVAL_WINDOW_MAX, allow_inf_nan=False),
                                BeforeValidator(not_bool)] | None = None
    #: How long a leg takes: ``constant`` (None, the paper's model: length over speed) or
    #: ``dynamics`` (the autopilot's speed profile: from rest, slowing for corners, the
    #: stop; :mod:`swarmplan.dynamics`, each platform's ``vehicle_type`` defaults on
    #: ArduPilot, its ``dynamics`` overrides).
    timing: Literal["constant", "dynamics"] | None = None
    geo: dict[str, str] | None = None
    # Set by the loader: the file it was read from (absolute), or the built-in example.
    _path: str | None = PrivateAttr(default=None)
    _builtin: bool = PrivateAttr(default=False)

    @model_validator(mode="before")
    @classmethod
    def _domain_kinds(cls, data: Any) -> Any:
        # A domain's kind defaults from its name, which only the scenario knows.
        domains = data.get("domains") if isinstance(data, dict) else None
        if isinstance(domains, dict) and any(isinstance(d, dict) and "kind" not in d for d in domains.values()):
            data = {**data, "domains": {name: {**d, "kind": default_kind(name)}
                                        if isinstance(d, dict) and "kind" not in d else d
                                        for name, d in domains.items()}}
        return data

    @property
    def window_s(self) -> float:
        """Seconds by which arrivals may spread (``arrival_window_s``; 0: all together)."""
        return float(self.arrival_window_s or 0.0)

    def check_time_steps(self) -> None:
        """Refuse a time step too fine for the discrete check (the continuous one has no steps).

        The discrete check holds every platform's position at every time step, so the
        slowest platform's straight route, and the arrival window after it (a held vehicle
        moves up to that much later), may take at most :data:`TIME_STEPS_MAX` steps.

        Raises
        ------
        ScenarioError
            ``time_step_s: ...`` naming the slowest platform and its number of steps.
        """
        slowest = max(self.platforms, key=lambda p: math.dist(p.start, p.finish) / p.speed_mps)
        steps = math.ceil((math.dist(slowest.start, slowest.finish) / slowest.speed_mps + self.window_s)
                          / self.time_step_s)
        if steps > TIME_STEPS_MAX:
            window = f" and the {self.window_s:g} s arrival window" if self.window_s else ""
            raise ScenarioError(f"time_step_s: {self.time_step_s:g} s is too fine for the discrete check: "
                                f"{slowest.id}'s straight route{window} alone take{'' if window else 's'} {steps:,} "
                                f"steps (at most {TIME_STEPS_MAX:,}); use the continuous check or a longer time step")

    @model_validator(mode="after")
    def _consistent(self) -> "Scenario":
        for name, dom in self.domains.items():
            _check_layers(name, dom)
        seen: dict[str, int] = {}
        for i, p in enumerate(self.platforms):
            where = f"platforms[{i}]"
            if p.id in seen:
                raise FieldError(f"{where}.id", f"duplicate platform id {p.id!r} (also platforms[{seen[p.id]}])")
            seen[p.id] = i
            if p.domain not in self.domains:
                raise FieldError(f"{where}.domain", f"domain {brief(p.domain)} is not defined in 'domains'")
            dom = self.domains[p.domain]
            if p.vehicle_type is not None and p.vehicle_type not in VEHICLE_TYPES[dom.kind]:
                raise FieldError(f"{where}.vehicle_type",
                                  f"{p.vehicle_type!r} does not fit {dom.kind} domain {p.domain!r} "
                                  f"(use {', '.join(VEHICLE_TYPES[dom.kind][:-1])} or {VEHICLE_TYPES[dom.kind][-1]})")
            if p.altitude_m is not None and not dom.layered:
                why = ("a surface platform stays at 0 m" if dom.kind == "surface"
                       else "its aircraft fly at the domain's altitude_m")
                raise FieldError(f"{where}.altitude_m", f"domain {p.domain!r} has no altitude_layers_m to fly at "
                                                        f"({why})")
            if p.altitude_m is not None and p.altitude_m not in dom.altitude_layers_m:
                raise FieldError(f"{where}.altitude_m", f"{p.altitude_m:g} m is not one of {p.domain}'s "
                                                        f"altitude_layers_m ({layer_text(dom.altitude_layers_m)})")
            for end in ("start", "finish"):
                pt = getattr(p, end)
                if not dom.keep_in.covers(pt):
                    raise FieldError(f"{where}.{end}", f"{{point}} is outside the {p.domain} keep-in"
                                                        f"{_margin_note(dom.keep_in, 'shrunk')}", pt)
                for k, f in enumerate(dom.keep_out):
                    if f.covers(pt):
                        raise FieldError(f"{where}.{end}", f"{{point}} is inside {p.domain} keep_out[{k}]"
                                                            f"{_margin_note(f, 'grown')}", pt)
        for key in self.communication_range_m:
            parts = key.split("-")
            if len(parts) != 2 or not all(parts):
                raise FieldError(f"communication_range_m.{key}", "key must be '<domain>-<domain>'")
            a, b = parts
            if a != b and f"{b}-{a}" in self.communication_range_m:
                raise FieldError(f"communication_range_m.{key}",
                                  f"'{b}-{a}' gives the same pair of domains; give one range per pair")
        overridden: dict[frozenset, int] = {}  # pair -> its override's index (a dict: 10^5 overrides stay fast)
        for i, o in enumerate(self.communication_overrides):
            for pid in o.between:
                if pid not in seen:
                    raise FieldError(f"communication_overrides[{i}].between", f"unknown platform id {brief(pid)}")
            if o.between[0] == o.between[1]:
                raise FieldError(f"communication_overrides[{i}].between", "a pair needs two different platforms")
            k = overridden.setdefault(frozenset(o.between), i)
            if k != i:
                raise FieldError(f"communication_overrides[{i}].between",
                                  f"pair {o.between[0]}-{o.between[1]} already has an override "
                                  f"(communication_overrides[{k}]); give one range per pair")
        used = list(dict.fromkeys(p.domain for p in self.platforms))
        missing = {frozenset((a, b)) for a in used for b in used
                   if _range_key(self.communication_range_m, a, b) is None}
        if missing:  # then every pair of those domains needs an override
            for i, j in self.pairs():
                a, b = self.platforms[i], self.platforms[j]
                if frozenset((a.domain, b.domain)) in missing and frozenset((a.id, b.id)) not in overridden:
                    raise FieldError(
                        "communication_range_m",
                        f"no range for '{a.domain}-{b.domain}' (needed by {a.id}-{b.id}; use null for no link)",
                    )
        return self

    # -- derived views -------------------------------------------------------------

    def pairs(self) -> list[tuple[int, int]]:
        """All unordered platform pairs ``(i, j)`` with ``i < j``."""
        n = len(self.platforms)
        return [(i, j) for i in range(n) for j in range(i + 1, n)]

    @property
    def layered(self) -> bool:
        """True when some domain has altitude layers (then pairs with an aircraft in one
        are checked in 3-D: :class:`swarmplan.limits.PairLimits`)."""
        return any(d.layered for d in self.domains.values())

    def altitudes(self) -> np.ndarray:
        """Each platform's altitude, metres above ground: 0 at the surface, an aircraft's
        own ``altitude_m`` in a layered domain (NaN while it has no layer), else its
        domain's ``altitude_m``.

        Returns
        -------
        (n,) metres
        """
        out = np.empty(len(self.platforms))
        for k, p in enumerate(self.platforms):
            dom = self.domains[p.domain]
            if dom.kind == "surface":
                out[k] = 0.0
            elif dom.layered:
                out[k] = np.nan if p.altitude_m is None else p.altitude_m
            else:
                out[k] = dom.altitude_m
        return out

    def with_altitudes(self, altitudes) -> "Scenario":
        """The scenario with these altitudes (metres; None leaves a platform as it is) as
        the platforms' ``altitude_m`` (not validated again: for assigned layers)."""
        return self.model_copy(update={"platforms": [p if a is None else p.model_copy(update={"altitude_m": float(a)})
                                                     for p, a in zip(self.platforms, altitudes)]})

    def pair_limits(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Every pair's limits at once, by the rules of :meth:`safe_distance` and
        :meth:`link_range` (for swarms of hundreds, without a Python loop per pair).

        :meth:`link_range` and :meth:`safe_distance` give the same for one pair (tested
        pair by pair in ``tests/test_scenario.py``).  These are the limits as stated, in
        3-D for pairs with an aircraft in a layered domain;
        :class:`swarmplan.limits.PairLimits` turns them into the plane's.

        Returns
        -------
        pair_i, pair_j : (P,) int, ``i < j``, in the order of :meth:`pairs`
        safe : (P,) metres, sum of the safety radii for same-domain pairs, NaN across
        link : (P,) metres, the link range, ``inf`` where no link is needed
        """
        n = len(self.platforms)
        pair_i, pair_j = (a.astype(np.int64) for a in np.triu_indices(n, k=1))
        names = list(self.domains)
        dom = np.array([names.index(p.domain) for p in self.platforms], dtype=np.int64)
        radius = np.array([p.safety_radius_m for p in self.platforms], dtype=float)
        safe = np.where(dom[pair_i] == dom[pair_j], radius[pair_i] + radius[pair_j], np.nan)
        by_domains = np.full((len(names), len(names)), np.inf)
        for a, da in enumerate(names):
            for b, db in enumerate(names):
                key = _range_key(self.communication_range_m, da, db)
                if key is not None and self.communication_range_m[key] is not None:
                    by_domains[a, b] = self.communication_range_m[key]
        link = by_domains[dom[pair_i], dom[pair_j]]
        index = {p.id: k for k, p in enumerate(self.platforms)}
        for o in self.communication_overrides:
            i, j = sorted((index[o.between[0]], index[o.between[1]]))
            link[pair_index(i, j, n)] = np.inf if o.range_m is None else o.range_m
        return pair_i, pair_j, safe, link

    def _override(self, a: str, b: str):
        for o in self.communication_overrides:
            if set(o.between) == {a, b}:
                return o  # at most one: duplicates are refused when validating
        return None

    def link_range(self, i: int, j: int) -> float | None:
        """Link range of platforms ``i`` and ``j`` in metres, ``None`` when no link is needed.

        The one rule: the pair's override if it has one (``range_m: null`` = no link),
        else the range of its two domains (``"air-sea"`` or ``"sea-air"``).
        """
        a, b = self.platforms[i], self.platforms[j]
        o = self._override(a.id, b.id)
        if o is not None:
            return o.range_m
        key = _range_key(self.communication_range_m, a.domain, b.domain)
        return self.communication_range_m[key]

    def safe_distance(self, i: int, j: int) -> float | None:
        """Separation needed by a same-domain pair (the paper's eq. 15), ``None`` across domains."""
        a, b = self.platforms[i], self.platforms[j]
        if a.domain != b.domain:
            return None
        return a.safety_radius_m + b.safety_radius_m

    def fence_margins(self) -> dict[str, dict[str, Any]]:
        """Fence margins per domain (metres), as plans record them (``fence_margins_m``)."""
        return {name: d.fence_margins() for name, d in self.domains.items()}

    def to_dict(self) -> dict[str, Any]:
        """The scenario in the JSON contract form."""
        out = self.model_dump(mode="json", exclude_none=True)
        # An override's null range ("no link needed") is a value, not an absent field.
        for entry, given in zip(out.get("communication_overrides", []), self.communication_overrides):
            entry["range_m"] = given.range_m
        return out

    def __eq__(self, other: object) -> bool:
        # The same scenario wherever it was read from: where it came from is not compared.
        if not isinstance(other, Scenario):
            return NotImplemented
        return self.__dict__ == other.__dict__

    def content_hash(self) -> str:
        """``sha256:<hex>`` of the problem this scenario poses: domains and their fences
        (as validated, so chart and flow files count by their content), platforms, link ranges,
        time step and CRS. Its name, description, solver block, execution envelope,
        waypoint counts and platforms' altitude layers are left out: renaming a scenario or
        changing its search settings does not change which plans are valid (a plan records
        the envelope and the layers it holds; the check holds a fixed layer to the plan's)."""
        import hashlib
        import json

        body = {k: v for k, v in self.to_dict().items() if k not in _NOT_HASHED}
        # A platform's waypoint count is a search setting too (``--waypoints auto``), and
        # so is its altitude layer: the plan records both, and the check judges them.
        body["platforms"] = [{k: v for k, v in p.items() if k not in ("waypoints", "altitude_m")}
                             for p in body["platforms"]]
        # An override's null range was absent from the dump before it was kept: hashed so still.
        for entry in body.get("communication_overrides", []):
            if entry.get("range_m") is None:
                entry.pop("range_m", None)
        # A gridded flow counts by its grid: where its file was (a path as typed, relative or
        # not) and the text of its start time (in the grid's times) are not the problem.
        for dom in (body.get("domains") or {}).values():
            if isinstance(dom.get("flow"), dict) and "grid" in dom["flow"]:
                dom["flow"] = {k: v for k, v in dom["flow"].items() if k not in ("file", "valid_from")}
        text = json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False)
        return "sha256:" + hashlib.sha256(text.encode()).hexdigest()

    def source(self) -> dict[str, Any]:
        """Where this scenario came from, as a plan records it: name, file path (absolute;
        None for the built-in example or a mapping), ``builtin`` and :meth:`content_hash`."""
        return {"name": self.name, "path": self._path, "builtin": self._builtin, "sha256": self.content_hash()}


#: What a plan's validity does not depend on, so not part of ``Scenario.content_hash``.
_NOT_HASHED = ("name", "description", "solver", "tolerance", "arrival_window_s")


def _margin_note(fence, how: str) -> str:
    m = fence.applied_margin_m or 0.0
    return f" (the fence is {how} by its {m:g} m fence margin)" if m > 0 else ""


def _check_layers(name: str, dom: Domain) -> None:
    """A domain's altitude layers: an air domain's, distinct, with a vertical separation."""
    layers, vsep = dom.altitude_layers_m, dom.vertical_separation_m
    where = f"domains.{name}"
    if layers is None:
        if vsep is not None:
            raise FieldError(f"{where}.vertical_separation_m", "needs altitude_layers_m (the layers it separates)")
        return
    if dom.kind != "air":
        raise FieldError(f"{where}.altitude_layers_m",
                         f"only an air domain has altitude layers (this one is {dom.kind})")
    if len(set(layers)) != len(layers):
        raise FieldError(f"{where}.altitude_layers_m", "the same altitude is given twice")
    if vsep is None:
        raise FieldError(f"{where}.vertical_separation_m", "needed with altitude_layers_m (metres between "
                                                          "aircraft that do not conflict, e.g. 30)")
    if "altitude_m" in dom.model_fields_set:
        raise FieldError(f"{where}.altitude_m", "give altitude_layers_m or altitude_m, not both")


def layer_text(layers) -> str:
    """``60, 90, 120 m``: altitude layers in words."""
    return ", ".join(f"{a:g}" for a in sorted(layers)) + " m"


def pair_index(i, j, n: int):
    """Index of pair ``(i, j)``, ``i < j``, in the order of :meth:`Scenario.pairs` (NumPy
    arrays work too)."""
    return i * n - i * (i + 1) // 2 + (j - i - 1)


def _range_key(ranges: dict, d1: str, d2: str) -> str | None:
    for key in (f"{d1}-{d2}", f"{d2}-{d1}"):
        if key in ranges:
            return key
    return None


def validate_scenario(raw: dict, point_format=None) -> Scenario:
    """Validate a scenario in the contract's basic form.

    Parameters
    ----------
    raw : dict
        The scenario as parsed (local metres, explicit fences; see
        :func:`swarmplan.io.loader.load_scenario` for files and extensions).
    point_format : callable, optional
        ``(x, y) metres -> str``: how messages quote a point (the loader passes one that
        writes lon/lat for a geographic scenario).

    Raises
    ------
    ScenarioError
        With one line naming the field and the problem.
    """
    try:
        return Scenario.model_validate(raw)
    except ValidationError as err:
        raise ScenarioError(one_line(err, point_format, Scenario)) from None
