"""The result of planning: paths, schedule, per-constraint report, history; to/from JSON.

The file format is the contract of ``docs/scenario-format.md`` plus the fields
listed in ``docs/plan-schema.md``.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, Strict, ValidationError, model_validator

from .errors import ScenarioError
from .files import read_mapping, write_text_atomic
from .mission import Checker, Mission, format_against  # noqa: F401 (format_against: its old home)
from .problem import CONSTRAINT_MODES, CONSTRAINTS, PENALTIES, TIME_CHECKS, Problem
from .scenario import ALTITUDE_MAX, ARRIVAL_WINDOW_MAX, COORD_MAX, TOLERANCE_DELAY_MAX
from .validation import LABEL_MAX, FieldError, check_label, json_ready, one_line


@dataclass
class Plan:
    """A plan; every field is JSON-ready (see ``docs/plan-schema.md``)."""

    scenario: str
    feasible: bool
    att_s: float
    fitness: float
    violation_total: float
    time_check: str
    penalty: str
    constraint_mode: str
    mission_time_s: float
    platforms: list[dict]
    pairs: list[dict]
    failures: list[dict]
    solver: dict = field(default_factory=dict)
    history: dict = field(default_factory=dict)
    geo: dict | None = None
    bound: dict | None = None  # ATT lower bound and gap (swarmplan.bound), set by planner.plan
    pairs_listed: str = "all"  # or "near limits": large swarms list only the pairs that matter
    source: dict | None = None  # the scenario it was made for: Scenario.source()
    fence_margins_m: dict | None = None  # {domain: {"keep_in": m, "keep_out": [m, ...]}}, in the fences
    # The execution envelope the pair checks held for: {"delay_s": s, "speed_pct": %};
    # None (plans from before envelopes) reads as no envelope.
    tolerance: dict | None = None
    # The steady flow of each domain that has one, as planned in:
    # {domain: {"speed_mps": m/s, "toward_deg": deg}}; None: still air and water.
    flows: dict | None = None
    # Seconds by which arrivals may spread (the scenario's arrival_window_s, as planned);
    # None: everybody arrives together.  Each platform then states its ``hold_s``.
    arrival_window_s: float | None = None

    # -- views ---------------------------------------------------------------------

    @property
    def paths(self) -> list[np.ndarray]:
        """Path of each platform, arrays (n_i + 2, 2) in metres."""
        return [np.asarray(p["path"], dtype=float) for p in self.platforms]

    @property
    def envelope(self) -> tuple[float, float]:
        """The execution envelope ``(delay_s, speed_pct)`` the plan was checked for."""
        t = self.tolerance or {}
        return float(t.get("delay_s", 0.0)), float(t.get("speed_pct", 0.0))

    @property
    def holds(self) -> np.ndarray:
        """Each platform's hold, seconds after the common arrival (0 where not stated)."""
        return np.array([float(p.get("hold_s") or 0.0) for p in self.platforms])

    @property
    def departures(self) -> np.ndarray:
        """Departure time of each platform, seconds."""
        return np.array([p["departure_s"] for p in self.platforms])

    def status(self) -> dict[str, dict[str, bool]]:
        """``{platform id: {constraint: holds}}``."""
        return {p["id"]: dict(p["constraints"]) for p in self.platforms}

    # -- JSON ----------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        for key in ("geo", "source", "tolerance", "flows", "arrival_window_s"):
            if d[key] is None:
                del d[key]
        return json_ready(d)

    def to_json(self, indent: int | None = 1) -> str:
        return json.dumps(self.to_dict(), indent=indent, allow_nan=False)

    def write(self, path: str | Path) -> Path:
        """Write the plan file atomically."""
        return write_text_atomic(path, self.to_json() + "\n")

    @classmethod
    def from_dict(cls, d: dict) -> "Plan":
        """A plan from its JSON form, validated as strictly as a scenario (:class:`PlanFile`).

        Raises
        ------
        ScenarioError
            One line naming the field, e.g. ``plan.platforms[3].path[2][0]: must be a
            finite number (not NaN or Infinity)``.
        """
        try:
            PlanFile.model_validate(d)
        except ValidationError as err:
            e = err.errors(include_url=False)[0]
            named = e["loc"] or isinstance((e.get("ctx") or {}).get("error"), FieldError)
            where = "plan." if named else "plan: "
            raise ScenarioError(where + one_line(err, model=PlanFile)) from None
        _check_margins(d.get("fence_margins_m"))
        known = {f for f in cls.__dataclass_fields__}
        defaults = dict(feasible=False, att_s=math.nan, fitness=math.nan, violation_total=math.nan,
                        time_check="continuous", penalty="feasibility", constraint_mode="polyline",
                        mission_time_s=math.nan, pairs=[], failures=[], scenario="")
        given = {k: v for k, v in d.items() if k in known}
        for key in ("att_s", "fitness", "violation_total", "mission_time_s"):
            if given.get(key, 0.0) is None:  # what to_dict writes for a non-finite value
                given[key] = math.nan
        return cls(**{**defaults, **given})

    @classmethod
    def read(cls, path: str | Path) -> "Plan":
        """Read a plan file (JSON); every problem is a one-line ScenarioError."""
        return cls.from_dict(read_mapping(path, what="plan"))


# -- the plan file, validated (docs/plan-schema.md) ---------------------------------------
# Types are strict (no "10" for 10, no 1 for true); every field but the platforms'
# ids and paths may be missing (older or hand-made plans), and unknown fields are
# kept, so a later version's plans still read.

Num = Annotated[float, Strict(), Field(allow_inf_nan=False)]
Count = Annotated[int, Strict(), Field(ge=0)]
Text = Annotated[str, Strict()]
Flag = Annotated[bool, Strict()]
Id = Annotated[str, Strict(), Field(min_length=1, max_length=LABEL_MAX), AfterValidator(check_label)]
_XY = Annotated[float, Strict(), Field(ge=-COORD_MAX, le=COORD_MAX, allow_inf_nan=False)]
_Lon = Annotated[float, Strict(), Field(ge=-180, le=180, allow_inf_nan=False)]
_Lat = Annotated[float, Strict(), Field(ge=-90, le=90, allow_inf_nan=False)]
XYPath = Annotated[list[tuple[_XY, _XY]], Field(min_length=2)]
LonLatPath = Annotated[list[tuple[_Lon, _Lat]], Field(min_length=2)]
ConstraintName = Literal[CONSTRAINTS]


class _Part(BaseModel):
    model_config = ConfigDict(extra="allow")


class PlanPlatform(_Part):
    """One platform of a plan file."""

    id: Id
    domain: Id | None = None
    path: XYPath
    flown_path: XYPath | None = None
    path_lonlat: LonLatPath | None = None
    flown_path_lonlat: LonLatPath | None = None
    speed_mps: Num | None = None
    altitude_m: Annotated[float, Strict(), Field(ge=0, le=ALTITUDE_MAX, allow_inf_nan=False)] | None = None
    length_m: Num | None = None
    travel_time_s: Num | None = None
    departure_s: Num | None = None
    arrival_s: Num | None = None
    hold_s: Annotated[float, Strict(), Field(ge=0, le=ARRIVAL_WINDOW_MAX, allow_inf_nan=False)] | None = None
    polyline_length_m: Num | None = None
    flown_length_m: Num | None = None
    flown_time_s: Num | None = None
    turns_fit: Flag | None = None
    constraints: dict[ConstraintName, Flag] | None = None
    violations: dict[ConstraintName, Num | None] | None = None


class PlanPair(_Part):
    between: Annotated[list[Id], Field(min_length=2, max_length=2)]
    same_domain: Flag | None = None
    safe_distance_m: Num | None = None
    range_m: Num | None = None
    vertical_m: Num | None = None
    min_distance_m: Num | None = None
    min_time_s: Num | None = None
    max_distance_m: Num | None = None
    max_time_s: Num | None = None


class PlanFailure(_Part):
    constraint: Text
    message: Text
    platforms: list[Id] | None = None


class PlanSolver(_Part):
    algorithm: Text | None = None
    asked: Text | None = None
    evaluations: Count | None = None
    max_evaluations: Count | None = None
    seed: Count | None = None
    wall_s: Num | None = None
    interrupted: Flag | None = None


class PlanHistory(_Part):
    best_fitness: list[Num | None] | None = None
    best_att: list[Num | None] | None = None
    feasible_fraction: list[Num | None] | None = None
    nfev: list[Num | None] | None = None
    conflicts: list[Num | None] | None = None
    first_feasible_generation: Count | None = None


class PlanBound(_Part):
    att_lower_bound_s: Num | None = None
    gap_s: Num | None = None
    gap_pct: Num | None = None


class PlanGeo(_Part):
    crs: Text | None = None
    local_crs: Text


class PlanSource(_Part):
    name: Text | None = None
    path: Text | None = None
    builtin: Flag | None = None
    sha256: Text | None = None


class PlanTolerance(_Part):
    delay_s: Annotated[float, Strict(), Field(ge=0, le=TOLERANCE_DELAY_MAX, allow_inf_nan=False)]
    speed_pct: Annotated[float, Strict(), Field(ge=0, lt=100, allow_inf_nan=False)]


class PlanFlow(_Part):
    """A domain's flow as a plan records it: steady (speed, direction), or gridded (where
    it came from; the grid itself is in the scenario, whose ``source.sha256`` covers it)."""

    speed_mps: Annotated[float, Strict(), Field(ge=0, allow_inf_nan=False)] | None = None
    toward_deg: Num | None = None
    gridded: Flag | None = None
    file: Text | None = None
    valid_from: Text | None = None


class PlanFile(_Part):
    """A plan file as :meth:`Plan.from_dict` accepts it (every field of docs/plan-schema.md)."""

    scenario: Annotated[str, Strict(), Field(max_length=LABEL_MAX), AfterValidator(check_label)] = ""
    feasible: Flag = False
    att_s: Num | None = None
    fitness: Num | None = None
    violation_total: Num | None = None
    mission_time_s: Num | None = None
    time_check: Literal[tuple(TIME_CHECKS)] = "continuous"
    penalty: Literal[PENALTIES] = "feasibility"
    constraint_mode: Literal[CONSTRAINT_MODES] = "polyline"
    pairs_listed: Literal["all", "near limits"] = "all"
    platforms: Annotated[list[PlanPlatform], Field(min_length=1)]
    pairs: list[PlanPair] = []
    failures: list[PlanFailure] = []
    solver: PlanSolver | None = None
    history: PlanHistory | None = None
    bound: PlanBound | None = None
    geo: PlanGeo | None = None
    source: PlanSource | None = None
    tolerance: PlanTolerance | None = None
    flows: dict[Id, PlanFlow] | None = None
    arrival_window_s: Annotated[float, Strict(), Field(ge=0, le=ARRIVAL_WINDOW_MAX, allow_inf_nan=False)] | None = None

    @model_validator(mode="after")
    def _unique_ids(self) -> "PlanFile":
        seen: dict[str, int] = {}
        for k, p in enumerate(self.platforms):
            if p.id in seen:
                raise FieldError(f"platforms[{k}].id",
                                  f"duplicate platform id {p.id!r} (also plan.platforms[{seen[p.id]}])")
            seen[p.id] = k
        return self


def _check_margins(margins) -> None:
    """A plan's ``fence_margins_m``: None, or ``{domain: {"keep_in": m, "keep_out": [m, ...]}}``."""
    if margins is None:
        return

    def metres(v) -> bool:
        return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v >= 0

    ok = isinstance(margins, dict) and all(
        isinstance(m, dict) and metres(m.get("keep_in")) and isinstance(m.get("keep_out"), list)
        and all(metres(v) for v in m["keep_out"]) for m in margins.values())
    if not ok:
        raise ScenarioError('plan.fence_margins_m: must map each domain to {"keep_in": metres, '
                            '"keep_out": [metres, ...]}')


#: Above this many vehicles a plan lists only the pairs near a limit (the file would grow
#: as N^2: 32,640 pairs, about 9 MB, at 256 vehicles).
PAIRS_LISTED_MAX = 64
#: "Near a limit": closest approach within this multiple of the separation, or largest
#: distance above this share of the link range.
NEAR_SEPARATION, NEAR_RANGE = 2.0, 0.8


def _listed_pairs(mission: Mission) -> np.ndarray:
    """Indices of the pairs the plan lists: all of them for small swarms, else those near
    a limit (failing pairs always are)."""
    lim = mission.limits
    q = np.arange(len(lim.pair_i))
    if len(mission.vehicles) <= PAIRS_LISTED_MAX:
        return q
    near = (mission.min_distance_m < NEAR_SEPARATION * lim.separation) | \
        (mission.max_distance_m > NEAR_RANGE * lim.range)
    return q[near]


def build_plan(problem: Problem, x: np.ndarray, solver: dict | None = None, history: dict | None = None) -> Plan:
    """Evaluate one candidate and describe it completely (:meth:`Checker.mission`, then
    :func:`plan_of`).

    Paths are in local metres only: for a geographic scenario the caller adds the
    lon/lat paths with :func:`swarmplan.io.geo.add_lonlat` (this module does no I/O).

    Parameters
    ----------
    problem : Problem
    x : array (D,), the candidate
    solver, history : dicts copied into the plan
    """
    return plan_of(Checker.of(problem).mission(x), solver=solver, history=history)


def two_or_more(points: np.ndarray) -> list:
    """A flown path as the plan file holds it, (k >= 2, 2): a vehicle that does not move
    (start = finish, no waypoints) flies a single point, written as its start and finish."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    return (pts if len(pts) >= 2 else np.repeat(pts[:1], 2, axis=0)).tolist()


def _flow_record(flow) -> dict:
    """What a plan file says of a domain's flow (``flows``)."""
    if not hasattr(flow, "grid"):
        return flow.model_dump()
    g = flow.grid
    return {"gridded": True, "file": flow.file, "valid_from": flow.valid_from, "hold_edges": flow.hold_edges,
            "tolerance_mps": flow.tolerance_mps, "grid_nodes": [g.nt, g.ny, g.nx]}


def plan_of(mission: Mission, solver: dict | None = None, history: dict | None = None) -> Plan:
    """The plan file of a checked mission (every number from the mission).

    Parameters
    ----------
    mission : Mission
    solver, history : dicts copied into the plan
    """
    sc = mission.scenario
    platforms = [{
        "id": v.id,
        "domain": v.domain,
        "speed_mps": v.speed_mps,
        "path": v.path.tolist(),
        # With altitude layers every aircraft's altitude (without, plans stay as they were).
        **({"altitude_m": v.altitude_m} if sc.layered and not v.surface else {}),
        # What is checked and scheduled: the polyline, or the flown path in flyable mode.
        "length_m": v.length_m,
        "travel_time_s": v.travel_time_s,
        "departure_s": v.departure_s,
        "arrival_s": v.arrival_s,
        # With an arrival window each platform's hold, the plan's decision (without, as before).
        **({"hold_s": v.hold_s} if sc.window_s > 0.0 else {}),
        "constraints": dict(v.constraints),
        "violations": dict(v.violations),
        "polyline_length_m": v.polyline_length_m,
        "flown_length_m": v.flown_length_m,
        "flown_time_s": v.flown_length_m / v.speed_mps if v.flown_time_s is None else v.flown_time_s,
        "turns_fit": v.turns_fit,
        "flown_path": two_or_more(v.flown_path),
    } for v in mission.vehicles]
    listed = _listed_pairs(mission)
    lim = mission.limits
    pairs = []
    for q in listed:
        i, j = int(lim.pair_i[q]), int(lim.pair_j[q])
        pairs.append({
            "between": [sc.platforms[i].id, sc.platforms[j].id],
            "same_domain": sc.platforms[i].domain == sc.platforms[j].domain,
            "safe_distance_m": lim.separation_m(q),
            "range_m": lim.range_m(q),
            "min_distance_m": max(0.0, float(mission.min_distance_m[q])),  # below 0: a meeting's grade (envelope)
            "min_time_s": float(mission.min_time_s[q]),
            "max_distance_m": float(mission.max_distance_m[q]),
            "max_time_s": float(mission.max_time_s[q]),
            # Altitude layers: distances and limits above are horizontal (limits.py).
            **({"vertical_m": lim.vertical(q)} if lim.vertical(q) > 0.0 else {}),
        })
    return Plan(
        scenario=sc.name,
        feasible=mission.feasible,
        att_s=mission.att_s,
        fitness=mission.fitness,
        violation_total=mission.violation_total,
        time_check=mission.time_check,
        penalty=mission.penalty,
        constraint_mode=mission.constraint_mode,
        mission_time_s=mission.mission_time_s,
        platforms=platforms,
        pairs=pairs,
        pairs_listed="all" if len(listed) == len(lim.pair_i) else "near limits",
        failures=[dict(f) for f in mission.failures],
        solver=dict(solver or {}),
        history=dict(history or {}),
        geo=dict(sc.geo) if sc.geo else None,
        source=sc.source(),
        fence_margins_m=sc.fence_margins(),
        tolerance={"delay_s": mission.tolerance[0], "speed_pct": mission.tolerance[1]},
        flows={name: _flow_record(d.flow) for name, d in sc.domains.items() if d.flow is not None} or None,
        arrival_window_s=sc.window_s or None,
    )


