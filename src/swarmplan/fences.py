"""Fences as polygons, and fences moved by a margin: every such rule, written once.

A circle fence becomes a polygon on one *side* of it: :data:`OUTER` (the polygon
contains the disc, what a keep-out needs) or :data:`INNER` (the polygon lies inside
the disc, what a keep-in needs); :data:`SAFE_SIDE` maps a fence's role to its side.
A polygon fence is its own polygon on either side.

A fence is grown or shrunk with GEOS's buffer (:func:`grow`, :func:`shrink`):

- **mitred** joins contain the exact (round) offset: a bevelled corner is cut
  ``mitre_limit`` times the margin from the vertex, outside the margin's circle
  (``mitre_limit > 1``; at 1 the bevel is tangent to it and GEOS's rounding may cut a
  micrometre), and add at most one vertex per corner. Where a corner's mitre ratio is
  within about 1e-4 of the limit, GEOS drops one end of the tiny bevel and the edge
  next to it tilts inward by up to :data:`MITRE_SHORTFALL` of the margin (found by
  tests/test_fences.py; the plan-making callers keep GEOS's numbers so plans do not change);
- **round** joins put their vertices on the margin's circle and split a join into
  ``int(angle / q + 0.5)`` chords, ``q = 90 deg / quad_segs`` (GEOS
  ``OffsetSegmentGenerator::addDirectedFillet``), so one chord may span ``1.5 q`` and
  cut inside the circle by ``1 - cos(0.75 q)`` of the distance. Buffering by the
  margin times :func:`chord_factor` keeps every chord at least the margin away.

Coordinates are metres on a local plane. This module is part of the planning core:
it imports neither :mod:`swarmplan.io` nor :mod:`swarmplan.report`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
import shapely

#: The polygon contains the disc (a keep-out's side) / lies inside it (a keep-in's).
OUTER, INNER = "outer", "inner"
#: The side of a fence on which a vehicle that obeys the polygon is safe.
SAFE_SIDE = {"keep_out": OUTER, "keep_in": INNER}
#: Join styles of :func:`grow` and :func:`shrink`.
MITRE, ROUND = "mitre", "round"
#: Largest fraction of the margin a mitred offset may miss, GEOS's tiny bevels (see above).
MITRE_SHORTFALL = 2e-4
#: Fewest sides of a circle's polygon chosen by tolerance (a square is no circle).
MIN_SIDES = 8
#: GEOS simplifies a buffer's input by this fraction of the distance (BufferParameters
#: DEFAULT_SIMPLIFY_FACTOR), removing only concavities on the offset side: an offset can
#: overshoot the exact one by as much, away from the fence.
GEOS_SIMPLIFY_FACTOR = 0.01


def _field(fence, key: str):
    return fence[key] if isinstance(fence, Mapping) else getattr(fence, key)


def circle_polygon(center, radius: float, side: str, sides: int) -> shapely.Polygon:
    """A circle as a regular polygon of ``sides`` vertices on the given side of it.

    Parameters
    ----------
    center : (2,) metres
    radius : float, metres (> 0)
    side : {OUTER, INNER}
        :data:`INNER`: vertices on the circle, the polygon lies inside the disc (area
        ``sides/2 r^2 sin(2 pi/sides)``). :data:`OUTER`: vertex radius
        ``r / cos(pi/sides)``, edges tangent to the circle, the polygon contains the disc.
    sides : int
        A multiple of 4 (>= 4).

    Returns
    -------
    shapely.Polygon
        Clockwise from the vertex at angle 0, metres.
    """
    if sides < 4 or sides % 4:
        raise ValueError(f"sides must be a positive multiple of 4, not {sides}")
    r = radius / math.cos(math.pi / sides) if _side(side) == OUTER else radius
    # A point's buffer is a regular polygon of 4 * quad_segs vertices on the circle.
    return shapely.Point(center).buffer(r, quad_segs=sides // 4)


def circle_sides(radius: float, side: str, tolerance: float) -> int:
    """Fewest sides (a multiple of 4, >= :data:`MIN_SIDES`) of a circle's polygon
    within ``tolerance`` metres of the circle (Hausdorff distance).

    :data:`INNER` misses the circle by its sagitta ``r (1 - cos(pi/n))`` at mid-edge,
    :data:`OUTER` by ``r (1/cos(pi/n) - 1)`` at its vertices.
    """
    if not tolerance > 0:
        raise ValueError(f"tolerance must be > 0 metres, not {tolerance}")
    if _side(side) == INNER:
        half = math.acos(max(-1.0, 1.0 - tolerance / radius))
    else:
        half = math.acos(radius / (radius + tolerance))
    n = max(MIN_SIDES, math.ceil(math.pi / half))
    return 4 * math.ceil(n / 4)


def as_polygon(fence, side: str, tolerance: float | None = None, *, sides: int | None = None) -> shapely.Polygon:
    """A circle or polygon fence as a polygon, conservative on ``side``.

    Parameters
    ----------
    fence : Circle, Polygon or dict
        A fence of :mod:`swarmplan.scenario` or its contract dict (``type`` ``"circle"``
        with ``center``, ``radius``; ``"polygon"`` with ``points``), metres.
    side : {OUTER, INNER}
        :data:`OUTER` contains the disc (keep-out), :data:`INNER` is contained by it
        (keep-in); see :data:`SAFE_SIDE`. A polygon fence is exact on both.
    tolerance : float, optional
        Largest distance between a circle and its polygon, metres.
    sides : int, optional
        Instead of ``tolerance``: the polygon's vertex count (multiple of 4), for
        callers whose results must not change with the radius.

    Returns
    -------
    shapely.Polygon
    """
    if (tolerance is None) == (sides is None):
        raise ValueError("give one of tolerance and sides")
    if _field(fence, "type") == "polygon":
        return shapely.Polygon(_field(fence, "points"))
    radius = float(_field(fence, "radius"))
    n = circle_sides(radius, side, tolerance) if sides is None else sides
    return circle_polygon(_field(fence, "center"), radius, side, n)


def _side(side: str) -> str:
    if side not in (OUTER, INNER):
        raise ValueError(f"side must be {OUTER!r} or {INNER!r}, not {side!r}")
    return side


def chord_factor(quad_segs: int) -> float:
    """Buffer distance / margin that keeps every chord of a round join the margin away.

    One chord of a GEOS round join spans at most ``1.5 q``, ``q = pi / (2 quad_segs)``,
    and cuts inside the join's circle by ``1 - cos(0.75 q)`` of its radius, hence
    ``1 / cos(0.75 q)`` (1.045 for 4 segments per quarter circle, 1.011 for 8).
    """
    return 1.0 / math.cos(0.75 * math.pi / (2 * quad_segs))


def buffer_distance(margin: float, join: str = MITRE, quad_segs: int = 16, factor: float | None = None,
                    pad: float = 0.0) -> float:
    """The GEOS buffer distance of :func:`grow` and :func:`shrink`, metres (>= 0).

    ``margin`` for mitred joins; ``margin * factor + pad`` for round ones, ``factor``
    :func:`chord_factor` unless given.
    """
    if join == MITRE:
        return margin + pad
    if join != ROUND:
        raise ValueError(f"join must be {MITRE!r} or {ROUND!r}, not {join!r}")
    return margin * (chord_factor(quad_segs) if factor is None else factor) + pad


def kept_margin(margin: float, join: str = MITRE, quad_segs: int = 16, factor: float | None = None,
                pad: float = 0.0) -> float:
    """The distance :func:`grow` and :func:`shrink` are certified to keep, metres.

    Mitred joins: ``margin + pad`` less :data:`MITRE_SHORTFALL` of it. Round joins: the
    buffer distance times ``cos(0.75 q)``, which is ``margin + pad cos(0.75 q)`` with
    :func:`chord_factor` and less with a smaller ``factor``.
    """
    distance = buffer_distance(margin, join, quad_segs, factor, pad)
    return distance * (1 - MITRE_SHORTFALL) if join == MITRE else distance / chord_factor(quad_segs)


def _offset(geom, margin: float, sign: float, join: str, mitre_limit: float, quad_segs: int,
            factor: float | None, pad: float):
    distance = buffer_distance(margin, join, quad_segs, factor, pad)
    if isinstance(geom, np.ndarray):
        out = np.array([_buffer(g, sign * distance, join, mitre_limit, quad_segs) for g in geom.flat],
                       dtype=object).reshape(geom.shape)
    else:
        out = _buffer(geom, sign * distance, join, mitre_limit, quad_segs)
    if distance <= 0.0:
        return out
    # no sample of a true part (hole) lies nearer than this to the fence (farther from it)
    allow = kept_margin(margin, join, quad_segs, factor, pad) * (1 - 1e-9) - 1e-9
    if isinstance(out, np.ndarray):
        return np.array([_without_artefacts(o, g, sign, allow) for o, g in zip(out.flat, np.asarray(geom).flat)],
                        dtype=object).reshape(out.shape)
    return _without_artefacts(out, geom, sign, allow)


def _buffer(geom, distance: float, join: str, mitre_limit: float, quad_segs: int, snapped: bool = False):
    """GEOS's buffer, made right where GEOS 3.14 is not: a line that doubles back on
    itself (seen: a closed line with a reversal, grown by 2.6 m, came out with its
    boundary 0.59 m from the line) is grown as the union of its segments' buffers,
    which is the same set; coordinates far below a nanometre beside ordinary ones
    (seen: 1.7e-178 beside 1.0), which overflow GEOS's orientation test, are snapped
    to a 1e-9 m grid first."""
    kw = dict(quad_segs=quad_segs, join_style=join, mitre_limit=mitre_limit)
    try:
        if distance > 0 and shapely.get_type_id(geom) in (1, 5) and not geom.is_simple:
            coords = [np.asarray(line.coords) for line in shapely.get_parts(geom)]
            segments = shapely.linestrings(np.concatenate([np.stack([c[:-1], c[1:]], axis=1) for c in coords]))
            return shapely.union_all(shapely.buffer(segments, distance, **kw))
        return shapely.buffer(geom, distance, **kw)
    except shapely.errors.GEOSException:
        if snapped:
            raise
        return _buffer(shapely.set_precision(geom, 1e-9), distance, join, mitre_limit, quad_segs, True)


def _without_artefacts(out, geom, sign: float, allow: float):
    """``out`` without the parts (shrinking) or holes (growing) that GEOS leaves where the
    offset curves of a polygon or hole narrower than twice the margin cross: they lie
    wholly nearer to the fence than the margin, so one point of each tells. ``out`` itself
    when there is none (the usual case)."""
    parts = list(shapely.get_parts(out))
    if sign < 0:
        edge = geom.boundary
        good = [p for p in parts if edge.distance(p.point_on_surface()) >= allow]
        if len(good) == len(parts):
            return out
        return good[0] if len(good) == 1 else shapely.MultiPolygon(good) if good else shapely.Polygon()
    fixed = []
    for p in parts:
        holes = [h for h in p.interiors if geom.distance(shapely.Polygon(h).point_on_surface()) >= allow]
        fixed.append(p if len(holes) == len(p.interiors) else shapely.Polygon(p.exterior, holes))
    if all(f is p for f, p in zip(fixed, parts)):
        return out
    return fixed[0] if len(fixed) == 1 else shapely.MultiPolygon(fixed)


def grow(geom, margin: float, *, join: str = MITRE, mitre_limit: float = 5.0, quad_segs: int = 16,
         factor: float | None = None, pad: float = 0.0):
    """``geom`` grown by ``margin`` metres: it contains every point within the margin
    (:func:`kept_margin`); holes GEOS leaves where a hole is narrower than twice the
    margin are filled.

    Parameters
    ----------
    geom : shapely geometry or array of them
        Polygons (points and lines grow into discs and strips), metres.
    margin : float
        Metres, >= 0.
    join : {MITRE, ROUND}
        Mitred corners (with ``mitre_limit > 1``), or round ones of ``quad_segs``
        segments per quarter circle.
    mitre_limit, quad_segs : float, int
        GEOS's (the defaults are shapely's).
    factor : float, optional
        Round joins: buffer distance / margin instead of :func:`chord_factor`. A smaller
        one keeps only ``margin * factor * cos(0.75 q)`` (the planner's tables and the
        seeding region keep such older factors so that plans do not change).
    pad : float
        Metres added to the buffer distance (e.g. for coordinates rounded afterwards);
        round joins keep ``pad * cos(0.75 q)`` of it.

    Returns
    -------
    shapely geometry (or array), metres.
    """
    return _offset(geom, margin, 1.0, join, mitre_limit, quad_segs, factor, pad)


def shrink(geom, margin: float, *, join: str = MITRE, mitre_limit: float = 5.0, quad_segs: int = 16,
           factor: float | None = None, pad: float = 0.0):
    """``geom`` shrunk by ``margin`` metres: it keeps only points at least the margin inside.

    Parameters as :func:`grow`. A polygon may split into several parts or vanish; parts
    GEOS leaves where the polygon is narrower than twice the margin are dropped.
    """
    return _offset(geom, margin, -1.0, join, mitre_limit, quad_segs, factor, pad)
