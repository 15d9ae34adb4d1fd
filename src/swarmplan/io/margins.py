"""Fence margins: every fence moved to the safe side by ``fence_margin_m`` metres.

A margin is applied once, when a scenario is resolved into its basic form
(:mod:`swarmplan.io.resolve`): a keep-in shrinks by it, a keep-out grows by it, a
circle's radius changes by it. Every check, the ATT bound and the figures then see
the fence with its margin, and nothing downstream needs to know about margins.
The resolved fence records what was done (never applied again):

``applied_margin_m``
    the margin, metres;
``outline`` (polygon) / ``outline_radius`` (circle)
    the fence as written, before the margin (inline and QGroundControl fences; a
    chart's fences have none, see :mod:`swarmplan.io.charts`).

Which margin a fence gets, first found wins:

1. the fence's own ``fence_margin_m`` (for a chart file also ``margin_m``, its older
   name; for ``qgc_fence`` the ``fence_margin_m`` of its object form);
2. the domain's ``fence_margin_m``;
3. the source's default, :data:`DEFAULT_MARGIN_M`.

Polygons are offset with mitred joins (``mitre_limit`` :data:`MITRE_LIMIT`): the
grown keep-out contains every point within the margin of the original, and the
shrunk keep-in holds only points at least the margin inside it (a bevelled corner
is cut at ``MITRE_LIMIT`` times the margin from the vertex, outside the margin's
circle). Unlike round joins, this adds at most one vertex per corner, which matters
for the fence item limits of autopilots.

A chart's fences keep no outline, but their margin can be taken back out for an export
(:func:`reopened_chart_fence`): a keep-in ``K`` (the chart's water ``A`` shrunk) is
exported as ``K`` grown by ``m'``, an *opening* of ``A`` (inside the water), and a
keep-out ``O`` (land ``B`` grown) as ``O`` shrunk by ``m'``, a *closing* of ``B`` (it still
contains the land), with ``m'`` a little less than the margin the chart fence is known
to keep from the chart.
"""

from __future__ import annotations

import math

import shapely
from shapely.geometry import Polygon

from swarmplan import fences
from swarmplan.errors import ScenarioError

#: Default margin (metres) per fence source. Inline fences and chart files: 0, as
#: before margins existed (the paper's fences have none). QGroundControl fences: 5 m,
#: ArduPilot's default ``FENCE_MARGIN`` (2 m, libraries/AC_Fence/AC_Fence.cpp,
#: ``AC_FENCE_MARGIN_DEFAULT``) plus about 3 m for the horizontal error of a GNSS fix,
#: so that a vehicle flying the plan neither trips the autopilot's own margin nor the
#: fence the ground station drew.
DEFAULT_MARGIN_M = {"inline": 0.0, "chart": 0.0, "qgc": 5.0}
#: Largest margin accepted (metres): more is a unit mistake, not a margin.
MAX_MARGIN_M = 10_000.0
#: Mitre limit of the polygon offsets (>= 1 keeps the offset conservative).
MITRE_LIMIT = 2.0
#: Round-join segments per quarter circle of a reopened chart fence (GEOS's chords are
#: kept the wanted distance away by :func:`swarmplan.fences.chord_factor`, 1.011 here).
REOPEN_QUAD_SEGS = 8
#: What a reopened chart fence leaves of its known margin: max(REOPEN_TOLERANCE_M,
#: REOPEN_TOLERANCE_FRACTION x the margin), metres. The buffer distance of m' (times
#: 1 + :data:`swarmplan.fences.GEOS_SIMPLIFY_FACTOR`) stays within the margin for
#: any fraction >= 2.07 % (8 segments per quarter circle).
REOPEN_TOLERANCE_M, REOPEN_TOLERANCE_FRACTION = 0.01, 0.025


def margin_value(value, field: str) -> float:
    """A validated margin in metres.

    Raises
    ------
    ScenarioError
        ``<field>: must be a number of metres in [0, 10000]`` for anything else.
    """
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or not 0.0 <= value <= MAX_MARGIN_M:
        shown = repr(value) if len(repr(value)) <= 40 else "a " + type(value).__name__
        raise ScenarioError(f"{field}: must be a number of metres in [0, {MAX_MARGIN_M:g}], got {shown}")
    return float(value)


def domain_margin(domain: dict, field: str) -> float | None:
    """The domain's ``fence_margin_m`` (validated), or None when it gives none."""
    if "fence_margin_m" not in domain:
        return None
    return margin_value(domain["fence_margin_m"], f"{field}.fence_margin_m")


def fence_margin(fence: dict, field: str, domain_m: float | None, source: str) -> tuple[float, str]:
    """The margin of one fence: its own, else the domain's, else the source default.

    Returns
    -------
    (float, str)
        The margin in metres and where it comes from, for messages (a field name, or
        ``"the default margin of <source> fences"``).
    """
    if isinstance(fence, dict) and "fence_margin_m" in fence:
        return margin_value(fence["fence_margin_m"], f"{field}.fence_margin_m"), f"{field}.fence_margin_m"
    if domain_m is not None:
        return domain_m, f"{field.rsplit('.', 1)[0]}.fence_margin_m"
    return DEFAULT_MARGIN_M[source], f"the default margin of {source} fences"


def offset_polygon(poly: Polygon, margin: float, role: str) -> list[Polygon]:
    """A polygon grown (keep-out) or shrunk (keep-in) by ``margin`` metres.

    Returns
    -------
    list of Polygon
        Keep-out: one polygon, holes filled (a gap closed by growing is no way
        through). Keep-in: the parts left, largest first (empty if none).
    """
    move = fences.grow if role == "keep_out" else fences.shrink
    out = move(poly, margin, join=fences.MITRE, mitre_limit=MITRE_LIMIT)
    parts = [p for p in shapely.get_parts(out) if isinstance(p, Polygon) and not p.is_empty and p.area > 0]
    if role == "keep_out":
        return [Polygon(max(parts, key=lambda p: p.area).exterior)]
    return sorted((Polygon(p.exterior) for p in parts), key=lambda p: -p.area)


def _ring(poly: Polygon) -> list[list[float]]:
    poly = shapely.orient_polygons(poly)
    return [[float(x), float(y)] for x, y in list(poly.exterior.coords)[:-1]]


def apply_margin(fence: dict, role: str, margin: float, field: str, origin: str | None = None) -> dict:
    """A contract fence (local metres) moved to its safe side by ``margin``.

    Parameters
    ----------
    fence : dict
        ``{"type": "polygon", "points"}`` or ``{"type": "circle", "center", "radius"}``,
        local metres (other keys are kept; ``fence_margin_m`` is dropped).
    role : {"keep_in", "keep_out"}
    margin : float
        Metres, >= 0. Zero returns the fence unchanged (without ``fence_margin_m``).
    field : str
        The fence, for errors: ``domains.sea.keep_in``, ``the keep-in of fence.plan``.
    origin : str, optional
        Where the margin comes from, for errors (default ``<field>.fence_margin_m``).

    Returns
    -------
    dict
        The fence with its margin, ``applied_margin_m`` and ``outline`` /
        ``outline_radius`` (the fence as given).

    Raises
    ------
    ScenarioError
        A keep-in that the margin makes vanish; a malformed fence (left to the
        scenario model when its shape cannot even be read).
    """
    out = {k: v for k, v in fence.items() if k != "fence_margin_m"}
    if margin <= 0.0 or not isinstance(fence, dict):
        return out
    kind = fence.get("type")
    if kind == "circle":
        radius = fence.get("radius")
        if isinstance(radius, str):  # the model reads "1000" (and YAML's 1e3) as 1000: so does the margin
            try:
                radius = float(radius)
            except ValueError:
                return out
        if isinstance(radius, bool) or not isinstance(radius, (int, float)) or not radius > 0:
            return out  # the model names the bad radius
        new = radius + margin if role == "keep_out" else radius - margin
        if new <= 0.0:
            raise ScenarioError(f"{origin or field + '.fence_margin_m'}: a {margin:g} m margin leaves nothing of "
                                f"{field} (a circle of radius {radius:g} m)")
        return {**out, "radius": float(new), "applied_margin_m": margin, "outline_radius": float(radius)}
    if kind != "polygon":
        return out
    try:
        poly = Polygon(fence["points"])
    except (KeyError, TypeError, ValueError, shapely.errors.GEOSException):
        return out  # malformed: the scenario model reports it
    if not poly.is_valid or poly.area <= 0.0:
        return out  # self-intersecting or flat: the scenario model reports it
    parts = offset_polygon(poly, margin, role)
    if not parts:
        raise ScenarioError(f"{origin or field + '.fence_margin_m'}: a {margin:g} m margin leaves nothing of "
                            f"{field} (it is nowhere {2 * margin:g} m wide)")
    return {**out, "points": _ring(parts[0]), "applied_margin_m": margin, "outline": fence["points"]}


def chart_reopening(fence: dict) -> tuple[float, float]:
    """(m', buffer distance) of a chart fence's reopening, metres; (0, 0) when there is none.

    The margin a chart fence is known to keep from the chart's outline is its
    ``applied_margin_m`` less its ``chart_simplify_m`` (Douglas-Peucker moves a boundary
    by at most that, :mod:`swarmplan.io.charts`); ``m'`` is that less the tolerance
    (:data:`REOPEN_TOLERANCE_FRACTION`), and the buffer distance of ``m'`` (round joins,
    :func:`swarmplan.fences.buffer_distance`) keeps GEOS's chords at least ``m'`` from the
    fence while ``(1 + GEOS_SIMPLIFY_FACTOR)`` times it stays within the known margin.
    """
    known = float(fence.get("applied_margin_m") or 0.0) - float(fence.get("chart_simplify_m") or 0.0)
    m_new = known - max(REOPEN_TOLERANCE_M, REOPEN_TOLERANCE_FRACTION * known)
    if m_new <= 0.0:
        return 0.0, 0.0
    distance = fences.buffer_distance(m_new, fences.ROUND, REOPEN_QUAD_SEGS)
    assert distance * (1 + fences.GEOS_SIMPLIFY_FACTOR) <= known, "REOPEN_TOLERANCE_FRACTION too small"
    return m_new, distance


def reopened_chart_fence(fence: dict, role: str) -> dict | None:
    """A chart's polygon fence moved back toward the chart's outline, or None.

    A keep-in ``K`` is grown by the distance of :func:`chart_reopening`, a keep-out ``O``
    shrunk by it (round joins, :data:`REOPEN_QUAD_SEGS`). The result keeps at least ``m'``
    of the fence's margin inside it: it lies within the chart's water (keep-in) or
    contains the chart's land (keep-out), and a route ``d`` from ``K`` or ``O`` is at least
    ``d + m'`` from it. Checked after buffering: the keep-in grown still covers ``K`` and
    the keep-out shrunk lies in ``O``, each one polygon without holes.

    Returns
    -------
    dict or None
        The fence with the new ``points``, ``margin_m`` = m' (the clearance a route keeps
        from it), ``margin_inside_m`` (what is left of the margin), ``as_written`` False;
        None for a fence without a chart margin, a circle, or a result that is not one
        simple polygon (a keep-out too thin for ``m'``).
    """
    if fence.get("type") != "polygon" or fence.get("outline") is not None or role not in ("keep_in", "keep_out"):
        return None
    m_new, _ = chart_reopening(fence)
    if m_new <= 0.0:
        return None
    poly = Polygon(fence["points"])
    move = fences.grow if role == "keep_in" else fences.shrink
    out = move(poly, m_new, join=fences.ROUND, quad_segs=REOPEN_QUAD_SEGS)
    if not isinstance(out, Polygon) or out.is_empty or out.interiors or not out.is_valid:
        return None
    if not (out.covers(poly) if role == "keep_in" else poly.covers(out)):
        return None
    margin = float(fence["applied_margin_m"])
    rest = {k: v for k, v in fence.items() if k not in ("applied_margin_m", "chart_simplify_m")}
    return {**rest, "points": _ring(out), "margin_m": m_new, "as_written": False, "margin_inside_m": margin - m_new}


def written_fence(fence: dict, role: str | None = None) -> dict:
    """A resolved fence as it was written, before its margin (:mod:`swarmplan.io.margins`).

    A fence whose margin was applied at resolution records the original in ``outline``
    (polygon) or ``outline_radius`` (circle): that is the boundary exports draw and
    autopilots enforce. A fence without a margin, or a chart's fence (whose margin is
    merged into the chart's outline, which is not kept), is returned as it is. The
    result has ``margin_m``, the planned margin a route keeps from it (``applied_margin_m``
    when the margin was taken out; 0 when none was applied or it is still in the fence),
    ``as_written`` (True when the margin was taken out) and, when not, ``margin_inside_m``
    (the margin still in the fence, a chart's). With ``role`` (``"keep_in"`` or
    ``"keep_out"``), a chart's polygon is reopened by most of its margin
    (:func:`reopened_chart_fence`), ``margin_m`` then being what was taken out.
    """
    reopened = reopened_chart_fence(fence, role) if role else None
    if reopened is not None:
        return reopened
    out = {k: v for k, v in fence.items()
           if k not in ("outline", "outline_radius", "applied_margin_m", "chart_simplify_m")}
    if fence.get("type") == "circle" and fence.get("outline_radius") is not None:
        return {**out, "radius": float(fence["outline_radius"]), "margin_m": float(fence.get("applied_margin_m") or 0.0),
                "as_written": True}
    if fence.get("type") == "polygon" and fence.get("outline") is not None:
        return {**out, "points": fence["outline"], "margin_m": float(fence.get("applied_margin_m") or 0.0),
                "as_written": True}
    return {**out, "margin_m": 0.0, "as_written": False, "margin_inside_m": float(fence.get("applied_margin_m") or 0.0)}
