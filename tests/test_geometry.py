"""The polygon fence kernel on hand-computed cases: segments on, a hair off, and clearly
across an edge; near-zero segments; the chords where two shrunk turns meet."""

from __future__ import annotations

import math

import numpy as np
import pytest

from builders import NOTCHED_SEA, open_water, platform
from swarmplan import load_scenario
from swarmplan.constraints import flown_paths
from swarmplan.geometry import _ON_EDGE_REL, polygon_chunks, segment_circle_length, segment_polygon_length
from swarmplan.problem import Problem

#: Counter-clockwise: bottom y = 0, right x = 1000, top y = 1000 (x 400..1000), a sloped
#: edge (400, 1000) -> (0, 1300) of length 500, left x = 0.
POLY = np.array([[0.0, 0.0], [1000.0, 0.0], [1000.0, 1000.0], [400.0, 1000.0], [0.0, 1300.0]])
EDGES = {"bottom": 0, "right": 1, "top": 2, "sloped": 3, "left": 4}
OFFSETS = [0.0, 1e-12, -1e-12, 1e-9, -1e-9, 1e-6, -1e-6, 1.0, -1.0]  # metres, outwards > 0
KEEP_IN, KEEP_OUT = False, True  # want_inside: a keep-in counts the outside, a keep-out the inside


def violation(a, b, poly=POLY, want_inside=KEEP_IN) -> float:
    buf = np.zeros(2 * len(poly) + 2)
    xy = np.ascontiguousarray(poly, dtype=float)
    cbox, coff = polygon_chunks(xy, np.array([0, len(xy)]))
    return segment_polygon_length(float(a[0]), float(a[1]), float(b[0]), float(b[1]),
                                  xy, 0, len(poly), cbox, 0, want_inside, buf)


def tol(a, b) -> float:
    """The kernel's on-edge tolerance for segment ab."""
    return _ON_EDGE_REL * (abs(a[0]) + abs(a[1]) + abs(b[0]) + abs(b[1]) + math.dist(a, b))


def edge_frame(name):
    """(start, unit direction, outward unit normal, length) of an edge of POLY."""
    i = EDGES[name]
    p, q = POLY[i], POLY[(i + 1) % len(POLY)]
    length = math.dist(p, q)
    u = (q - p) / length
    return p, u, np.array([u[1], -u[0]]), length  # right of a CCW edge is outside


def expected(offset, length, want_inside, tolerance) -> float:
    """Length plus depth of a segment ``offset`` metres outside an edge (inside if < 0)."""
    wrong_side = offset > 0.0 if want_inside == KEEP_IN else offset < 0.0
    if abs(offset) <= tolerance or not wrong_side:
        return 0.0  # on the boundary (within the tolerance, either side), or allowed
    return length + abs(offset)


@pytest.mark.parametrize("want_inside", [KEEP_IN, KEEP_OUT], ids=["keep_in", "keep_out"])
@pytest.mark.parametrize("edge", list(EDGES))
@pytest.mark.parametrize("offset", OFFSETS)
def test_segment_along_an_edge(edge, offset, want_inside):
    # The middle 60 % of the edge, moved off it along the normal: its deepest points are
    # all `offset` from the edge, so a violation is 0.6 edge + |offset|.
    p, u, n, length = edge_frame(edge)
    a = p + 0.2 * length * u + offset * n
    b = p + 0.8 * length * u + offset * n
    t = tol(a, b)
    assert 1e-9 < t < 1e-6  # 1e-12 and 1e-9 are on the boundary, 1e-6 is off it
    want = expected(offset, 0.6 * length, want_inside, t)
    assert violation(a, b, want_inside=want_inside) == pytest.approx(want, abs=1e-10)
    assert violation(b, a, want_inside=want_inside) == pytest.approx(want, abs=1e-10)


@pytest.mark.parametrize("want_inside", [KEEP_IN, KEEP_OUT], ids=["keep_in", "keep_out"])
@pytest.mark.parametrize("edge", list(EDGES))
@pytest.mark.parametrize("offset", OFFSETS)
def test_short_segment_tilted_off_an_edge(edge, offset, want_inside):
    # 0.1 m from the edge's middle, ending `offset` off it: so slightly tilted that the
    # edge's ends, 250-500 m away, can be farther than the tolerance from its line (not
    # collinear), as in the property test's case.  Deepest point: the far end.
    p, u, n, length = edge_frame(edge)
    a = p + 0.5 * length * u
    b = a + 0.1 * u + offset * n
    want = expected(offset, math.dist(a, b), want_inside, tol(a, b))
    assert violation(a, b, want_inside=want_inside) == pytest.approx(want, abs=1e-10)
    assert violation(b, a, want_inside=want_inside) == pytest.approx(want, abs=1e-10)


@pytest.mark.parametrize("want_inside", [KEEP_IN, KEEP_OUT], ids=["keep_in", "keep_out"])
@pytest.mark.parametrize("edge", list(EDGES))
@pytest.mark.parametrize("offset", [o for o in OFFSETS if o != 0.0])
def test_segment_across_an_edge(edge, offset, want_inside):
    # Perpendicular through the edge's middle, from 1 m on the allowed side to `offset` past
    # the edge: the offending piece is |offset| long and as deep at its waypoint end.
    p, u, n, length = edge_frame(edge)
    mid = p + 0.5 * length * u
    allowed = -1.0 if want_inside == KEEP_IN else 1.0  # inside a keep-in, outside a keep-out
    a = mid + allowed * n
    b = mid - allowed * offset * n  # offset > 0: past the edge, onto the wrong side
    t = tol(a, b)
    assert 1e-9 < t < 1e-6
    want = 0.0 if offset <= t else 2.0 * offset
    assert violation(a, b, want_inside=want_inside) == pytest.approx(want, abs=1e-12)
    assert violation(b, a, want_inside=want_inside) == pytest.approx(want, abs=1e-12)


def test_segment_from_a_corner_a_hair_inside_the_top_edge():
    # The property test's case: from the corner (10000, 10000) of the notched keep-in, 0.105 m
    # along the top edge and 1.8e-12 m below it.  Its midpoint rounds onto y = 10000, which
    # the half-open crossing-number test puts outside; the edge's far end is 7e-8 m from the
    # segment's line, more than the tolerance, so it was not taken as collinear either.
    poly = np.array(NOTCHED_SEA, dtype=float)
    a, b = (10000.0, 10000.0), (9999.895095825195, 9999.999999999998)
    assert violation(a, b, poly, KEEP_IN) == 0.0
    assert violation(a, b, poly, KEEP_OUT) == 0.0  # as a keep-out: on its boundary, not inside
    above = (9999.895095825195, 10000.000000000002)  # mirrored: a hair outside
    assert violation(a, above, poly, KEEP_IN) == 0.0
    assert violation(a, above, poly, KEEP_OUT) == 0.0
    # 1000 m along the edge to 1 m inside / outside it: the whole length and 1 m of depth
    inside, outside = (9000.0, 9999.0), (9000.0, 10001.0)
    assert violation(a, outside, poly, KEEP_IN) == pytest.approx(math.dist(a, outside) + 1.0, abs=1e-9)
    assert violation(a, inside, poly, KEEP_IN) == 0.0
    assert violation(a, inside, poly, KEEP_OUT) == pytest.approx(math.dist(a, inside) + 1.0, abs=1e-9)
    assert violation(a, outside, poly, KEEP_OUT) == 0.0


SQUARE = np.array([[0.0, 0.0], [1000.0, 0.0], [1000.0, 1000.0], [0.0, 1000.0]])


@pytest.mark.parametrize("step", [0.0, 1e-13, 1e-12, 1e-10])
def test_near_zero_segment_is_a_point(step):
    # Shorter than the tolerance (2e-9 m here): a point, which covers no ground, even 500 m
    # inside a keep-out or 4000 m outside a keep-in; its neighbours carry its depth.
    for a, want_inside in (((500.0, 500.0), KEEP_OUT), ((5000.0, 5000.0), KEEP_IN)):
        b = (a[0] + step * 0.6, a[1] + step * 0.8)
        assert violation(a, b, SQUARE, want_inside) == 0.0


def test_short_segment_is_counted():
    # 1e-6 m is well above the tolerance: its length and the depth of its point
    a, b = (500.0, 500.0), (500.0 + 0.6e-6, 500.0 + 0.8e-6)
    assert violation(a, b, SQUARE, KEEP_OUT) == pytest.approx(1e-6 + 500.0, abs=1e-9)
    a, b = (5000.0, 5000.0), (5000.0 + 0.6e-6, 5000.0 + 0.8e-6)
    assert violation(a, b, SQUARE, KEEP_IN) == pytest.approx(1e-6 + 4000.0 * math.sqrt(2), abs=1e-6)



@pytest.mark.parametrize("length", [1e-140, 1e-160, 1e-200, 1e-307, 1e-315])
def test_tiny_segment_at_the_origin_is_counted(length):
    # Near the origin the on-edge tolerance is tiny too (1e-12 of the coordinates): such a
    # segment is not a repeated point, it is a piece costing its length plus its depth.  The
    # kernels once took its length as sqrt(dx^2 + dy^2), which underflows to 0 below 1e-154 m,
    # and counted nothing (waypoints a denormal from a box corner at 0, found by the
    # reference property test).
    a, b = (0.0, 0.0), (0.6 * length, 0.8 * length)
    assert length > 1e3 * tol(a, b)
    keep_in = SQUARE + 1.0  # the origin is sqrt(2) outside its corner (1, 1)
    assert violation(a, b, keep_in, KEEP_IN) == pytest.approx(math.sqrt(2.0), abs=1e-12)
    assert violation(a, b, SQUARE - 1.0, KEEP_OUT) == pytest.approx(1.0, abs=1e-12)  # 1 inside its corner
    assert violation(a, b, SQUARE + 1.0, KEEP_OUT) == 0.0
    assert violation(a, b, SQUARE - 1.0, KEEP_IN) == 0.0
    # circles: 2 m outside a keep-in, 2 m inside a keep-out, and clear of both
    assert segment_circle_length(*a, *b, 5.0, 0.0, 3.0, False) == pytest.approx(2.0, abs=1e-12)
    assert segment_circle_length(*a, *b, 1.0, 0.0, 3.0, True) == pytest.approx(2.0, abs=1e-12)
    assert segment_circle_length(*a, *b, 1.0, 0.0, 3.0, False) == 0.0
    assert segment_circle_length(*a, *b, 5.0, 0.0, 3.0, True) == 0.0

def _zigzag(angle, ox, oy):
    """A flyable zigzag whose two 90-degree turns (R_t = 200) share a 100 m leg, so both
    shrink to meet at its middle; inside a 600 m square keep-out centred there.  Rotated
    by `angle` about (0, 0) and moved to (ox, oy)."""
    c, s = math.cos(angle), math.sin(angle)

    def place(local):
        local = np.asarray(local, dtype=float)
        return np.c_[ox + c * local[:, 0] - s * local[:, 1], oy + s * local[:, 0] + c * local[:, 1]]

    path = place([[0, 0], [1000, 0], [1000, 100], [0, 100]])
    square = place([[700, -250], [1300, -250], [1300, 350], [700, 350]])
    sc = load_scenario(open_water([platform("S", "sea", path[0], path[-1], turn=200.0, waypoints=2)],
                                  keep_out=[{"type": "polygon", "points": square.tolist()}]))
    problem = Problem(sc, constraint_mode="flyable")
    x = problem.encode([path])
    [flown], _, _ = flown_paths(problem.tables, x)
    return flown, float(problem.evaluate(x[None], exact=True).violation[0, 0, 0])


def test_shrunk_turns_meet_without_a_tiny_chord():
    # Rotated, the second turn's tangent point lands 2.6e-12 m from the first turn's last arc
    # point; that chord used to be kept, and its end's depth (300 m into the keep-out) added.
    aligned, v_aligned = _zigzag(0.0, 0.0, 0.0)
    rotated, v_rotated = _zigzag(0.10384619671527331, 7506.161913602179, 8302.044618221775)
    assert len(rotated) == len(aligned)
    assert np.hypot(*np.diff(rotated, axis=0).T).min() > 1.0
    assert v_rotated == pytest.approx(v_aligned, rel=1e-12, abs=1e-9)


@pytest.mark.parametrize("keep_out", [False, True])
def test_the_chunk_index_gives_what_a_scan_of_every_edge_gives_on_a_detailed_coast(keep_out):
    # A 400-vertex star (25 chunks): crossings, point-in-polygon and depth all skip chunks.
    import reference

    rng = np.random.default_rng(7)
    k = 400
    ang = np.sort(rng.uniform(0, 2 * math.pi, k))
    rad = 5000.0 * rng.uniform(0.7, 1.0, k)
    star = np.column_stack([rad * np.cos(ang), rad * np.sin(ang)])
    cost = reference.polygon_keep_out if keep_out else reference.polygon_keep_in
    for _ in range(60):
        a, b = rng.uniform(-6000, 6000, 2), rng.uniform(-6000, 6000, 2)
        mine = violation(a, b, poly=star, want_inside=keep_out)
        theirs = cost(tuple(a), tuple(b), [tuple(p) for p in star])
        assert mine == pytest.approx(theirs, rel=1e-6, abs=1e-6)


def test_a_circle_is_judged_on_its_boundary_up_to_rounding_as_a_polygon_is():
    # A start on a keep-in circle, or a leg tangent to a keep-out circle, came out a hair
    # off by rounding (1e-13 m outside, 2e-5 m of chord inside) in about half the cases,
    # and any violation above 0 fails the plan.
    from swarmplan.geometry import segment_circle_length

    rng = np.random.default_rng(0)
    for _ in range(500):
        th = rng.uniform(0, 2 * math.pi)
        cx, cy = rng.uniform(-5e4, 5e4, 2)
        r = rng.uniform(100, 5000)
        ax, ay = cx + r * math.cos(th), cy + r * math.sin(th)
        bx, by = cx + 0.3 * r * math.cos(th + 2), cy + 0.3 * r * math.sin(th + 2)
        assert segment_circle_length(ax, ay, bx, by, cx, cy, r, False) == 0.0  # keep-in: from its edge inwards
        ux, uy = -math.sin(th), math.cos(th)
        assert segment_circle_length(ax - 500 * ux, ay - 500 * uy, ax + 500 * ux, ay + 500 * uy, cx, cy, r, True) == 0.0
        # a micrometre inside is no rounding: it counts, with its length
        ix, iy = ax - 1e-6 * math.cos(th), ay - 1e-6 * math.sin(th)
        assert segment_circle_length(ix - 500 * ux, iy - 500 * uy, ix + 500 * ux, iy + 500 * uy, cx, cy, r, True) > 0.02
        ox, oy = cx + (r + 1e-6) * math.cos(th), cy + (r + 1e-6) * math.sin(th)
        assert segment_circle_length(ox, oy, bx, by, cx, cy, r, False) > 0.0
