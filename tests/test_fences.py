"""The fence rules of swarmplan.fences, conservative on their side (property tests).

Every circle-to-polygon and every margin in the package goes through these functions,
so their guarantees are tested here once: a circle's polygon on the side asked for and
within its tolerance; a grown fence holding every point within the margin, a shrunk one
only points at least the margin inside, for mitred and round joins (GEOS's chords).
Distances are shapely's exact segment distances, not samples.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from swarmplan import fences
from swarmplan.fences import INNER, MITRE, OUTER, ROUND, SAFE_SIDE
from swarmplan.scenario import Circle

SIDES = st.sampled_from([OUTER, INNER])
CENTRES = st.tuples(st.floats(-1e5, 1e5), st.floats(-1e5, 1e5))
RADII = st.floats(0.5, 5e4)
MARGINS = st.floats(0.05, 200.0)


def _rel(x: float) -> float:
    """Rounding allowance of a length ``x`` in metres."""
    return 1e-9 * max(1.0, abs(x))


@st.composite
def star_polygons(draw, holes: bool = False):
    """A random simple polygon (a star around the origin, reflex and sharp corners), metres;
    with ``holes``, water around it: a big square with the star as an island."""
    n = draw(st.integers(3, 12))
    # corners at least 0.026 rad apart: no zero-width spikes, which no fence has
    gaps = np.array(draw(st.lists(st.floats(0.05, 1.0), min_size=n, max_size=n)))
    t = draw(st.floats(0.0, 2 * math.pi)) + np.cumsum(gaps) / gaps.sum() * 2 * math.pi
    r = np.array(draw(st.lists(st.floats(20.0, 1000.0), min_size=n, max_size=n)))
    poly = shapely.Polygon(np.column_stack([r * np.cos(t), r * np.sin(t)]))
    assume(poly.is_valid and poly.area > 1.0)
    if holes:
        return shapely.Polygon(shapely.box(-3000, -3000, 3000, 3000).exterior, [poly.exterior])
    return poly


JOINS = st.one_of(
    st.builds(lambda lim: dict(join=MITRE, mitre_limit=lim), st.floats(1.01, 10.0)),  # 1: a tangent bevel
    st.builds(lambda q: dict(join=ROUND, quad_segs=q), st.integers(1, 16)),
)


@settings(max_examples=200, deadline=None)
@given(CENTRES, RADII, SIDES, st.floats(1e-4, 10.0))
def test_a_circle_polygon_is_on_its_side_within_its_tolerance(centre, radius, side, tolerance):
    poly = fences.as_polygon({"type": "circle", "center": centre, "radius": radius}, side, tolerance)
    xy = np.asarray(poly.exterior.coords)[:-1]
    far = float(np.hypot(*(xy - centre).T).max())  # vertices: the farthest points of a convex polygon
    near = poly.exterior.distance(shapely.Point(centre))  # mid-edges: the nearest
    if side == INNER:  # inside the disc, missing it by at most the tolerance
        assert far <= radius + _rel(radius) and near >= radius - tolerance - _rel(radius)
    else:  # contains the disc, reaching at most the tolerance beyond it
        assert near >= radius - _rel(radius) and far <= radius + tolerance + _rel(radius)
    n = len(xy)
    assert n % 4 == 0 and n >= fences.MIN_SIDES
    if n > fences.MIN_SIDES:  # the fewest sides: four fewer miss the tolerance
        fewer = fences.circle_polygon(centre, radius, side, n - 4)
        gap = (radius - fewer.exterior.distance(shapely.Point(centre)) if side == INNER
               else float(np.hypot(*(np.asarray(fewer.exterior.coords) - centre).T).max()) - radius)
        assert gap > tolerance - _rel(radius)


@pytest.mark.parametrize("sides", [4, 16, 64])
def test_a_circle_polygon_of_given_sides_is_inscribed_or_circumscribed(sides):
    c = Circle(type="circle", center=(100.0, -50.0), radius=30.0)
    inner = fences.as_polygon(c, INNER, sides=sides)
    outer = fences.as_polygon(c, OUTER, sides=sides)
    assert len(inner.exterior.coords) == len(outer.exterior.coords) == sides + 1
    assert np.allclose(np.hypot(*(np.asarray(inner.exterior.coords) - c.center).T), c.radius)  # on the circle
    assert inner.area == pytest.approx(sides / 2 * c.radius ** 2 * math.sin(2 * math.pi / sides))
    assert outer.area == pytest.approx(sides * c.radius ** 2 * math.tan(math.pi / sides))
    assert outer.exterior.distance(shapely.Point(c.center)) == pytest.approx(c.radius)  # edges touch the circle
    assert c.shape(sides // 4).equals_exact(inner, 0.0)  # the drawing shape is the inscribed one
    assert SAFE_SIDE == {"keep_out": OUTER, "keep_in": INNER}


def test_bad_sides_sides_or_tolerance_are_refused():
    c = {"type": "circle", "center": (0.0, 0.0), "radius": 1.0}
    for sides in (0, 6, 30):
        with pytest.raises(ValueError, match="multiple of 4"):
            fences.as_polygon(c, OUTER, sides=sides)
    for kwargs in ({}, {"tolerance": 0.1, "sides": 8}):
        with pytest.raises(ValueError, match="one of tolerance and sides"):
            fences.as_polygon(c, OUTER, **kwargs)
    with pytest.raises(ValueError, match="side must be"):
        fences.as_polygon(c, "keep_out", 0.1)
    with pytest.raises(ValueError, match="tolerance must be > 0"):
        fences.as_polygon(c, INNER, 0.0)


@settings(max_examples=50, deadline=None)
@given(star_polygons(), SIDES)
def test_a_polygon_fence_is_its_own_polygon_on_either_side(poly, side):
    points = np.asarray(poly.exterior.coords)[:-1].tolist()
    assert fences.as_polygon({"type": "polygon", "points": points}, side, 0.01).equals(poly)


def _kept(margin: float, join: dict, factor: float | None, pad: float = 0.0) -> float:
    """The margin a rule is certified to keep, less rounding."""
    kept = fences.kept_margin(margin, join["join"], join.get("quad_segs", 16), factor, pad)
    if factor is None:  # all of the margin: for mitred joins but for GEOS's tiny bevels
        assert kept >= (margin + pad * math.cos(0.75 * math.pi / 2 / join.get("quad_segs", 16))) * (
            1 - fences.MITRE_SHORTFALL)
    return kept - _rel(margin + 1000)


@settings(max_examples=200, deadline=None)
@given(st.one_of(star_polygons(), star_polygons(holes=True)), MARGINS, JOINS, st.sampled_from([None, 1.0, 1.01]))
def test_a_grown_fence_holds_every_point_within_the_margin(poly, margin, join, factor):
    assume(factor is None or join["join"] == ROUND)
    grown = fences.grow(poly, margin, factor=factor, **join)
    assert grown.covers(poly)
    # every point of the grown boundary is at least the kept margin from the fence
    assert grown.boundary.distance(poly) >= _kept(margin, join, factor)


@settings(max_examples=200, deadline=None)
@given(st.one_of(star_polygons(), star_polygons(holes=True)), MARGINS, JOINS, st.sampled_from([None, 1.0, 1.01]))
def test_a_shrunk_fence_holds_only_points_at_least_the_margin_inside(poly, margin, join, factor):
    assume(factor is None or join["join"] == ROUND)
    shrunk = fences.shrink(poly, margin, factor=factor, **join)
    assume(not shrunk.is_empty)
    assert poly.covers(shrunk)
    assert shrunk.boundary.distance(poly.boundary) >= _kept(margin, join, factor)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.tuples(st.floats(-500, 500), st.floats(-500, 500)), min_size=1, max_size=5), MARGINS,
       st.integers(1, 8))
def test_points_and_lines_grow_into_discs_and_strips_that_hold_the_margin(xy, margin, quad_segs):
    geom = shapely.Point(xy[0]) if len(xy) == 1 else shapely.LineString(xy)
    assume(geom.length > 0 or len(xy) == 1)
    grown = fences.grow(geom, margin, join=ROUND, quad_segs=quad_segs, pad=1e-3)
    assert grown.boundary.distance(geom) >= _kept(margin, dict(join=ROUND, quad_segs=quad_segs), None, 1e-3)


@settings(max_examples=100, deadline=None)
@given(star_polygons(), MARGINS)
def test_a_round_offset_reaches_at_most_its_distance_and_geos_simplification(poly, margin):
    """What a chart fence reopened by its margin relies on (swarmplan.io.margins): a round
    offset of a fence (no holes; 8 segments per quarter circle) lies within its buffer
    distance times 1 + GEOS_SIMPLIFY_FACTOR. (Not so for holes, or for parts about to
    vanish: GEOS may close them early.)"""
    quad_segs = 8
    reach = fences.buffer_distance(margin, ROUND, quad_segs) * (1 + fences.GEOS_SIMPLIFY_FACTOR)
    grown = fences.grow(poly, margin, join=ROUND, quad_segs=quad_segs)
    assert fences.grow(poly, reach * (1 + 1e-9), join=ROUND, quad_segs=64).covers(grown)
    shrunk = fences.shrink(poly, margin, join=ROUND, quad_segs=quad_segs)
    deep = fences.shrink(poly, reach * (1 + 1e-9), join=ROUND, quad_segs=64)
    assert deep.is_empty or shrunk.buffer(_rel(1000)).covers(deep)


def test_the_chord_factor_is_the_worst_chord_of_a_round_join():
    """A corner turning by just under 1.5 q gets one chord spanning all of it (just over,
    two): the chord factor is tight, not a guess."""
    q = math.pi / 2 / 4
    for turn, chords in ((1.5 * q - 1e-6, 1), (1.5 * q + 1e-6, 2)):
        corner = shapely.Polygon([(-1000.0, 0.0), (0.0, 0.0), (1000 * math.cos(turn), 1000 * math.sin(turn)),
                                  (-1000.0, 1000.0)])
        plain = shapely.buffer(corner, 10.0, quad_segs=4)
        assert plain.boundary.distance(shapely.Point(0, 0)) == pytest.approx(10 * math.cos(turn / 2 / chords))
    assert 10 * fences.chord_factor(4) * math.cos(0.75 * q) == pytest.approx(10.0)
    kept = fences.grow(corner, 10.0, join=ROUND, quad_segs=4).boundary.distance(shapely.Point(0, 0))
    assert 10.0 <= kept < 10.0 + 1e-6 + 10 * (fences.chord_factor(4) - 1)


@pytest.mark.parametrize("sides", [8, 12, 20])
def test_geos_specks_of_a_fence_narrower_than_twice_the_margin_are_dropped(sides):
    """GEOS's mitred offset of a regular polygon by its circumradius leaves a speck at the
    centre (a keep-in that should vanish) or a hole (an island that should close)."""
    ring = fences.circle_polygon((0.0, 0.0), 20.0, INNER, sides)
    water = shapely.Polygon(shapely.box(-300, -300, 300, 300).exterior, [ring.exterior])
    assert shapely.buffer(ring, -20.0, join_style="mitre").area > 0.1  # what GEOS gives
    assert len(shapely.buffer(water, 20.0, join_style="mitre").interiors) == 1
    assert fences.shrink(ring, 20.0, join=MITRE).is_empty
    assert not fences.grow(water, 20.0, join=MITRE).interiors
    assert fences.shrink(ring, 10.0, join=MITRE).area > 100  # a true part stays
    assert len(fences.grow(water, 10.0, join=MITRE).interiors) == 1
