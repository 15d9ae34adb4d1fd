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
import shapely
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, Strict, ValidationError, model_validator

from ._callable import make_callable
from .constraints import KEEP_IN, flown_paths
from .errors import ScenarioError
from .files import read_mapping, write_text_atomic
from .problem import CONSTRAINT_MODES, CONSTRAINTS, PENALTIES, TIME_CHECKS, Evaluation, Problem
from .scenario import COORD_MAX, LABEL_MAX, _FieldError, _label, _one_line
from .timeline import departures, positions_at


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

    # -- views ---------------------------------------------------------------------

    @property
    def paths(self) -> list[np.ndarray]:
        """Path of each platform, arrays (n_i + 2, 2) in metres."""
        return [np.asarray(p["path"], dtype=float) for p in self.platforms]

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
        for key in ("geo", "source"):
            if d[key] is None:
                del d[key]
        return _json_ready(d)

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
            named = e["loc"] or isinstance((e.get("ctx") or {}).get("error"), _FieldError)
            where = "plan." if named else "plan: "
            raise ScenarioError(where + _one_line(err)) from None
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
Id = Annotated[str, Strict(), Field(min_length=1, max_length=LABEL_MAX), AfterValidator(_label)]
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
    length_m: Num | None = None
    travel_time_s: Num | None = None
    departure_s: Num | None = None
    arrival_s: Num | None = None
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


class PlanFile(_Part):
    """A plan file as :meth:`Plan.from_dict` accepts it (every field of docs/plan-schema.md)."""

    scenario: Annotated[str, Strict(), Field(max_length=LABEL_MAX), AfterValidator(_label)] = ""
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

    @model_validator(mode="after")
    def _unique_ids(self) -> "PlanFile":
        seen: dict[str, int] = {}
        for k, p in enumerate(self.platforms):
            if p.id in seen:
                raise _FieldError(f"platforms[{k}].id",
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


def _json_ready(obj):
    """numpy scalars to Python, non-finite floats to None (JSON has no inf/nan)."""
    if isinstance(obj, dict):
        return {k: _json_ready(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_ready(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.ndarray):
        return _json_ready(obj.tolist())
    return obj


#: Above this many vehicles a plan lists only the pairs near a limit (the file would grow
#: as N^2: 32,640 pairs, about 9 MB, at 256 vehicles).
PAIRS_LISTED_MAX = 64
#: "Near a limit": closest approach within this multiple of the separation, or largest
#: distance above this share of the link range.
NEAR_SEPARATION, NEAR_RANGE = 2.0, 0.8


def _listed_pairs(problem: Problem, raw) -> np.ndarray:
    """Indices of the pairs the plan lists: all of them for small swarms, else those near
    a limit (failing pairs always are)."""
    q = np.arange(len(problem.pairs))
    if len(problem.scenario.platforms) <= PAIRS_LISTED_MAX:
        return q
    with np.errstate(invalid="ignore"):
        near = (raw.dmin[0] < NEAR_SEPARATION * problem.safe) | (raw.dmax[0] > NEAR_RANGE * problem.range)
    return q[near]


def format_against(value: float, limit: float) -> tuple[str, str]:
    """Both numbers with one decimal, or as many more as it takes for them to differ
    (a pair 99.996 m apart against 100 m must not read "100.0 m, need >= 100 m")."""
    for digits in range(1, 7):
        a, b = f"{value:.{digits}f}", f"{limit:.{digits}f}"
        if a != b:
            return a, b.rstrip("0").rstrip(".") if digits == 1 else b
    return f"{value:.6g}", f"{limit:.6g}"


def _point_name(k: int, m: int) -> str:
    if k == 0:
        return "start"
    if k == m - 1:
        return "finish"
    return f"waypoint {k}"


def build_plan(problem: Problem, x: np.ndarray, solver: dict | None = None, history: dict | None = None) -> Plan:
    """Evaluate one candidate and describe it completely.

    Paths are in local metres only: for a geographic scenario the caller adds the
    lon/lat paths with :func:`swarmplan.io.geo.add_lonlat` (this module does no I/O).

    Parameters
    ----------
    problem : Problem
    x : array (D,), the candidate
    solver, history : dicts copied into the plan
    """
    sc = problem.scenario
    ev: Evaluation = problem.evaluate(np.asarray(x, dtype=float)[None, :], exact=True)
    raw = ev.raw
    paths = problem.decode(x)
    flown, flown_len, misfit = flown_paths(problem.tables, x)
    travel = ev.travel_time[0]
    t_end = float(travel.max())
    depart = departures(travel)  # eq. 14
    platforms = []
    for k, (p, path) in enumerate(zip(sc.platforms, paths)):
        v = ev.violation[0, k]
        platforms.append({
            "id": p.id,
            "domain": p.domain,
            "speed_mps": p.speed_mps,
            "path": path.tolist(),
            # What is checked and scheduled: the polyline, or the flown path in flyable mode.
            "length_m": float(raw.length[0, k]),
            "travel_time_s": float(travel[k]),
            "departure_s": float(depart[k]),
            "arrival_s": t_end,
            "constraints": {c: bool(v[n] <= 0.0) for n, c in enumerate(CONSTRAINTS)},
            "violations": {c: float(v[n]) for n, c in enumerate(CONSTRAINTS)},
            "polyline_length_m": float(np.hypot(*np.diff(path, axis=0).T).sum()),
            "flown_length_m": float(flown_len[k]),
            "flown_time_s": float(flown_len[k]) / p.speed_mps,
            "turns_fit": bool(misfit[k] <= 0.0),
            "flown_path": _two_or_more(flown[k]),
        })
    listed = _listed_pairs(problem, raw)
    pairs = []
    for q in listed:
        i, j = problem.pairs[q]
        safe, rng = problem.safe[q], problem.range[q]
        pairs.append({
            "between": [sc.platforms[i].id, sc.platforms[j].id],
            "same_domain": sc.platforms[i].domain == sc.platforms[j].domain,
            "safe_distance_m": None if np.isnan(safe) else float(safe),
            "range_m": None if np.isinf(rng) else float(rng),
            "min_distance_m": float(raw.dmin[0, q]),
            "min_time_s": float(raw.tmin[0, q]),
            "max_distance_m": float(raw.dmax[0, q]),
            "max_time_s": float(raw.tmax[0, q]),
        })
    return Plan(
        scenario=sc.name,
        feasible=bool(ev.feasible[0]),
        att_s=float(ev.att[0]),
        fitness=float(ev.fitness[0]),
        violation_total=float(ev.total[0]),
        time_check=problem.time_check,
        penalty=problem.penalty,
        constraint_mode=problem.constraint_mode,
        mission_time_s=t_end,
        platforms=platforms,
        pairs=pairs,
        pairs_listed="all" if len(listed) == len(problem.pairs) else "near limits",
        failures=_failures(problem, ev, paths, [np.asarray(f) for f in flown], depart),
        solver=dict(solver or {}),
        history=dict(history or {}),
        geo=dict(sc.geo) if sc.geo else None,
        source=sc.source(),
        fence_margins_m=sc.fence_margins(),
    )


def _two_or_more(points: np.ndarray) -> list:
    """A flown path as the plan file holds it, (k >= 2, 2): a vehicle that does not move
    (start = finish, no waypoints) flies a single point, written as its start and finish."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    return (pts if len(pts) >= 2 else np.repeat(pts[:1], 2, axis=0)).tolist()


def _fence_point(problem: Problem, k: int, checked: np.ndarray, seg: int, fence: int) -> list[float]:
    """Middle of the part of segment ``seg`` of the checked path that breaks ``fence``
    (the segment's middle when that part is a single point), metres."""
    p = problem.scenario.platforms[k]
    dom = problem.scenario.domains[p.domain]
    seg = min(max(seg, 0), len(checked) - 2)
    line = shapely.LineString(checked[seg:seg + 2])
    area = dom.keep_in.shape() if fence == KEEP_IN else dom.keep_out[fence].shape()
    bad = line.difference(area) if fence == KEEP_IN else line.intersection(area)
    parts = [g for g in getattr(bad, "geoms", [bad]) if isinstance(g, shapely.LineString) and g.length > 0]
    if not parts:
        return checked[seg:seg + 2].mean(axis=0).tolist()
    pt = max(parts, key=lambda g: g.length).interpolate(0.5, normalized=True)
    return [pt.x, pt.y]


def _failures(problem: Problem, ev: Evaluation, paths: list[np.ndarray], flown: list[np.ndarray],
              depart: np.ndarray) -> list[dict]:
    """One entry per failed check, saying what failed, where and by how much.

    ``where_m`` lists the points (local metres) where the failure happens: the middle of
    the worst fence-breaking stretch, the waypoint of a tight turn, or both platforms'
    positions at the moment of a pair failure.
    """
    sc = problem.scenario
    raw = ev.raw
    checked = flown if problem.flyable else paths  # what the kernels measured
    speeds = [p.speed_mps for p in sc.platforms]

    def at(i: int, t: float) -> list[float]:
        return positions_at(checked[i], speeds[i], float(depart[i]), [t])[0].tolist()

    out = []
    for k, p in enumerate(sc.platforms):
        m = len(paths[k])
        if raw.geofence[0, k] > 0.0:
            fence = int(raw.geo_fence[0, k])
            seg = int(raw.geo_seg[0, k])
            name = f"{p.domain} keep-in" if fence == KEEP_IN else f"{p.domain} keep_out[{fence}]"
            where = "outside the" if fence == KEEP_IN else "inside"
            out.append({
                "constraint": "geofence", "platforms": [p.id], "fence": name,
                "segment": [_point_name(seg, m), _point_name(seg + 1, m)],
                "violation_m": float(raw.geofence[0, k]),
                "where_m": [_fence_point(problem, k, checked[k], seg, fence)],
                "message": (f"{p.id}: geo-fence violation {raw.geofence[0, k]:.1f} m (length plus depth of path "
                            f"where it may not go); worst: segment {_point_name(seg, m)} -> "
                            f"{_point_name(seg + 1, m)} {where} {name}"),
            })
        if raw.turning[0, k] > 0.0 and problem.flyable:
            out.append({
                "constraint": "turning", "platforms": [p.id], "misfit_m": float(raw.turning[0, k]),
                "message": (f"{p.id}: turn arcs of radius {p.min_turn_radius_m:g} m do not fit on the legs "
                            f"(short by {raw.turning[0, k]:.1f} m in total)"),
            })
        elif raw.turning[0, k] > 0.0:
            wp = int(raw.rho_wp[0, k])
            out.append({
                "constraint": "turning", "platforms": [p.id], "waypoint": wp,
                "radius_m": float(raw.rho_min[0, k]), "required_m": p.min_turn_radius_m,
                "where_m": [paths[k][wp].tolist()],
                "message": (f"{p.id}: turn at {_point_name(wp, m)} fits a radius of {raw.rho_min[0, k]:.1f} m, "
                            f"needs >= {p.min_turn_radius_m:g} m"),
            })
    for q, (i, j) in enumerate(problem.pairs):
        a, b = sc.platforms[i], sc.platforms[j]
        if ev.pair_collision[0, q] > 0.0:
            need = float(problem.safe_checked[q])
            d, lim = format_against(float(raw.dmin[0, q]), need)
            why = f"safety radii {a.safety_radius_m:g} + {b.safety_radius_m:g}"
            if need != problem.safe[q]:
                why += f", plus {need - problem.safe[q]:g} m for sampled turn arcs"
            out.append({
                "constraint": "collision", "platforms": [a.id, b.id],
                "distance_m": float(raw.dmin[0, q]), "time_s": float(raw.tmin[0, q]), "required_m": need,
                "where_m": [at(i, raw.tmin[0, q]), at(j, raw.tmin[0, q])],
                "message": f"{a.id}-{b.id}: {d} m apart at t={raw.tmin[0, q]:.1f} s, need >= {lim} m ({why})",
            })
        if ev.pair_link[0, q] > 0.0:
            limit = float(problem.range_checked[q])
            d, lim = format_against(float(raw.dmax[0, q]), limit)
            why = "" if limit == problem.range[q] else f" ({problem.range[q]:g} m less {problem.range[q] - limit:g} m for sampled turn arcs)"
            out.append({
                "constraint": "communication", "platforms": [a.id, b.id],
                "distance_m": float(raw.dmax[0, q]), "time_s": float(raw.tmax[0, q]), "range_m": limit,
                "where_m": [at(i, raw.tmax[0, q]), at(j, raw.tmax[0, q])],
                "message": f"{a.id}-{b.id}: {d} m apart at t={raw.tmax[0, q]:.1f} s, link range {lim} m{why}",
            })
    return out


make_callable(__name__, "swarmplan.planner:plan")  # swarmplan.plan(...) plans
