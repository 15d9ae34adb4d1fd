"""Compiled geometry kernels: segments against polygons and circles.

All kernels work on plain float64 arrays so Numba can compile them (``cache=True``).
Polygons are stored flattened: the vertices of polygon ``k`` are
``xy[off[k]:off[k + 1]]`` (not closed).  Fences are treated as sets whose interior
matters: touching a keep-out's boundary is allowed, entering its interior is not;
the keep-in is closed (its boundary is inside).  "On the boundary" is up to rounding:
within ``_ON_EDGE_REL`` of the coordinates' size, on either side (see
``segment_polygon_length``).

Geo-fence violations are measured per offending piece of a segment (the part inside
a keep-out, or outside the keep-in) as its *length plus its penetration depth* (how far
its deepest point is from the fence boundary), in metres.  Zero is the paper's S1 = 1;
a positive value is S1 = 0 and also says how far the candidate is from feasible.  The
depth matters: a path through the middle of a square island keeps the same length
inside while it is moved towards the shore, but its depth shrinks.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_ON_EDGE_REL = 1e-12  # on an edge: closer than this times the coordinates' size
#: Metres: a segment shorter than this has squares that underflow (dx * dx < 1e-300), so
#: its length is taken with hypot and it is not cut at edge crossings (see
#: ``segment_polygon_length``).  It can be longer than the on-edge tolerance only within
#: about 1e-138 m of the origin, e.g. waypoints a denormal away from a box corner at 0.
_TINY = 1e-150


#: Edges per chunk of the polygon index: each chunk of consecutive edges has a bounding
#: box, so a query skips whole chunks that cannot matter (a coast of thousands of
#: vertices costs little more than a small polygon).
CHUNK = 16


@njit(cache=True, inline="always")
def _chunk_edges(start, stop, c):
    """Edges ``i`` (from vertex ``i - 1``, wrapping, to ``i``) of chunk ``c``: ``[i0, i1)``."""
    i0 = start + c * CHUNK
    return i0, min(stop, i0 + CHUNK)


@njit(cache=True)
def point_in_polygon(px, py, xy, start, stop, cbox, c0):
    """Crossing-number test: True when ``(px, py)`` is inside polygon ``xy[start:stop]``.

    ``cbox[c0:]`` are the polygon's chunk boxes (:func:`polygon_chunks`): a chunk whose
    y-range does not straddle ``py``, or that lies left of ``px``, has no edge that the
    ray to +x crosses.
    """
    inside = False
    for c in range((stop - start + CHUNK - 1) // CHUNK):
        box = cbox[c0 + c]
        if py < box[1] or py >= box[3] or box[2] <= px:
            continue
        i0, i1 = _chunk_edges(start, stop, c)
        j = i0 - 1 if i0 > start else stop - 1
        for i in range(i0, i1):
            xi, yi = xy[i, 0], xy[i, 1]
            xj, yj = xy[j, 0], xy[j, 1]
            if (yi > py) != (yj > py):
                xc = xi + (py - yi) * (xj - xi) / (yj - yi)
                if px < xc:
                    inside = not inside
            j = i
    return inside


@njit(cache=True)
def _sort_small(a, n):
    """Insertion sort of ``a[:n]`` in place (n is a handful of crossings)."""
    for i in range(1, n):
        v = a[i]
        j = i - 1
        while j >= 0 and a[j] > v:
            a[j + 1] = a[j]
            j -= 1
        a[j + 1] = v


@njit(cache=True)
def segment_polygon_length(ax, ay, bx, by, xy, start, stop, cbox, c0, want_inside, buf):
    """Violation of segment AB against a polygon: length plus depth of the pieces inside
    (or outside) it.

    The segment is cut at every crossing with a polygon edge; each piece is
    classified by its midpoint.  A piece's depth is the largest distance to the
    polygon boundary over a few points along it and its waypoint ends (a lower
    estimate of the true depth; positive whenever the piece is).

    On-boundary rule: a piece whose points are all within the on-edge tolerance
    ``tol = _ON_EDGE_REL * (|ax| + |ay| + |bx| + |by| + |AB|)`` of the boundary (its
    depth is at most ``tol``) lies on the boundary and is never counted, whichever side
    of the edge rounding puts it: the keep-in is closed, a keep-out's boundary is
    allowed.  This covers pieces along an edge, and pieces a hair inside (or outside)
    an edge whose midpoint the crossing-number test, being half-open, puts on the
    wrong side.  A segment shorter than ``tol`` is a point: it covers no ground and
    costs 0 (its neighbours on the path carry that point's depth).  A longer segment
    shorter than ``_TINY`` (only near the origin) is one piece judged by its midpoint,
    without cuts: its squared length underflows, and it is off by at most about twice
    its length.

    Parameters
    ----------
    ax, ay, bx, by : float
        Segment end points, metres.
    xy : array (m, 2)
        Flattened polygon vertices; the polygon is ``xy[start:stop]``.
    cbox, c0 : array (C, 4) and int
        Chunk boxes (:func:`polygon_chunks`); the polygon's first chunk is ``cbox[c0]``.
        Chunks that cannot matter are skipped; the result is the same as scanning
        every edge.
    want_inside : bool
        True to measure the part inside, False the part outside.
    buf : array (>= 2 * (stop - start) + 2,)
        Scratch space for the crossing parameters.

    Returns
    -------
    float, metres.
    """
    dx = bx - ax
    dy = by - ay
    seg_len = math.sqrt(dx * dx + dy * dy)
    if seg_len < _TINY:
        seg_len = math.hypot(dx, dy)  # the squares may have underflowed (to 0)
    tol = _ON_EDGE_REL * (abs(ax) + abs(ay) + abs(bx) + abs(by) + seg_len)
    if seg_len <= tol:
        return 0.0  # a (nearly) repeated point covers no ground
    n = 0
    buf[n] = 0.0
    n += 1
    # An edge can cut the segment only if it comes within tol of it: chunks whose box is
    # farther than that (2 tol, for rounding) from the segment's box are skipped.
    pad = 2.0 * tol
    sx0, sx1 = min(ax, bx) - pad, max(ax, bx) + pad
    sy0, sy1 = min(ay, by) - pad, max(ay, by) + pad
    for c in range((stop - start + CHUNK - 1) // CHUNK if seg_len >= _TINY else 0):  # tiny: uncut
        box = cbox[c0 + c]
        if box[2] < sx0 or box[0] > sx1 or box[3] < sy0 or box[1] > sy1:
            continue
        i0, i1 = _chunk_edges(start, stop, c)
        n = _cuts(ax, ay, dx, dy, seg_len, 1.0 / (seg_len * seg_len), tol, xy, i0, i1,
                  i0 - 1 if i0 > start else stop - 1, buf, n)
    buf[n] = 1.0
    n += 1
    _sort_small(buf, n)
    total = 0.0
    for k in range(n - 1):
        t0 = buf[k]
        t1 = buf[k + 1]
        if t1 <= t0:
            continue
        tm = 0.5 * (t0 + t1)
        mx = ax + tm * dx
        my = ay + tm * dy
        ins = point_in_polygon(mx, my, xy, start, stop, cbox, c0)
        if ins == want_inside:
            depth = 0.0
            for q in range(1, _DEPTH_SAMPLES + 1):
                tq = t0 + (t1 - t0) * q / (_DEPTH_SAMPLES + 1)
                depth = max(depth, _boundary_distance(ax + tq * dx, ay + tq * dy, xy, start, stop, cbox, c0))
            # end points that are waypoints (not crossings) can be the deepest points
            if t0 == 0.0:
                depth = max(depth, _boundary_distance(ax, ay, xy, start, stop, cbox, c0))
            if t1 == 1.0:
                depth = max(depth, _boundary_distance(bx, by, xy, start, stop, cbox, c0))
            if depth <= tol:
                # On the boundary (the rule above).  No edge crosses the piece inside it,
                # so an edge within tol of it runs nearly along it to one of its ends: the
                # points between the samples are within about 4/3 tol as well.
                continue
            total += (t1 - t0) * seg_len + depth
    return total


@njit(cache=True, inline="always")
def _cuts(ax, ay, dx, dy, seg_len, inv2, tol, xy, i0, i1, j, buf, n):
    """Append to ``buf[n:]`` where edges ``i0..i1 - 1`` cut segment A + t (dx, dy);
    returns the new count.  ``j`` is the vertex before ``i0``."""
    for i in range(i0, i1):
        cx, cy = xy[j, 0], xy[j, 1]
        ex, ey = xy[i, 0], xy[i, 1]
        j = i
        # Signed distances of the edge's ends from the segment's line: robust where the
        # edge is (nearly) parallel, unlike solving the 2x2 system.
        sc = (dx * (cy - ay) - dy * (cx - ax)) / seg_len
        se = (dx * (ey - ay) - dy * (ex - ax)) / seg_len
        if abs(sc) <= tol and abs(se) <= tol:
            # The edge lies on the segment's line: its ends cut the segment into pieces
            # that are on the boundary (depth <= tol, skipped below) or off it.
            for qx, qy in ((cx, cy), (ex, ey)):
                t = ((qx - ax) * dx + (qy - ay) * dy) * inv2
                if 0.0 < t < 1.0:
                    buf[n] = t
                    n += 1
            continue
        if (sc > tol and se > tol) or (sc < -tol and se < -tol):
            continue  # both ends on one side: no crossing
        u = sc / (sc - se)  # where the edge meets the line, as a fraction of the edge
        u = min(1.0, max(0.0, u))
        t = ((cx + u * (ex - cx) - ax) * dx + (cy + u * (ey - cy) - ay) * dy) * inv2
        if 0.0 < t < 1.0:
            buf[n] = t
            n += 1
    return n


_DEPTH_SAMPLES = 3


@njit(cache=True)
def _boundary_distance(px, py, xy, start, stop, cbox, c0):
    """Distance from P to the nearest edge of polygon ``xy[start:stop]``, metres (chunks
    whose box is farther than the best distance so far are skipped)."""
    best = np.inf
    for c in range((stop - start + CHUNK - 1) // CHUNK):
        box = cbox[c0 + c]
        gx = max(0.0, box[0] - px, px - box[2])
        gy = max(0.0, box[1] - py, py - box[3])
        if gx * gx + gy * gy >= best * best:
            continue
        i0, i1 = _chunk_edges(start, stop, c)
        j = i0 - 1 if i0 > start else stop - 1
        for i in range(i0, i1):
            best = min(best, segment_distance_to_point(xy[j, 0], xy[j, 1], xy[i, 0], xy[i, 1], px, py))
            j = i
    return best


@njit(cache=True)
def segment_circle_length(ax, ay, bx, by, cx, cy, r, want_inside):
    """Violation of segment AB against the open disc of centre C, radius r: length plus
    depth of the piece inside (or of the pieces outside) it.

    Returns
    -------
    float, metres.  A segment tangent to the circle has zero inside; one shorter than
    the on-edge tolerance is a point and costs 0, and one shorter than ``_TINY`` is
    judged by its midpoint, as in segment_polygon_length.  As there, a piece no deeper
    than the on-edge tolerance (of the segment's and the circle's size) is on the
    boundary and costs 0: rounding puts a start on the circle, or a tangent, a hair off.
    """
    dx = bx - ax
    dy = by - ay
    seg_len = math.sqrt(dx * dx + dy * dy)
    if seg_len < _TINY:
        seg_len = math.hypot(dx, dy)  # the squares may have underflowed (to 0)
    if seg_len <= _ON_EDGE_REL * (abs(ax) + abs(ay) + abs(bx) + abs(by) + seg_len):
        return 0.0
    tol = _ON_EDGE_REL * (abs(ax) + abs(ay) + abs(bx) + abs(by) + seg_len + abs(cx) + abs(cy) + r)
    # |A + t d - C|^2 = r^2  ->  t = t_mid -/+ half, in units of the segment.  A segment
    # shorter than _TINY is judged by its midpoint (all inside or all outside).
    fx = ax - cx
    fy = ay - cy
    t_mid = -(fx * dx + fy * dy) / (seg_len * seg_len) if seg_len >= _TINY else 0.5
    px = fx + t_mid * dx
    py = fy + t_mid * dy
    h2 = r * r - (px * px + py * py)  # squared half chord, metres^2
    t0 = t1 = 0.0
    if h2 > 0.0:
        half = math.sqrt(h2) / seg_len if seg_len >= _TINY else 0.5
        t0 = max(0.0, t_mid - half)
        t1 = min(1.0, t_mid + half)
    if want_inside:
        if t1 <= t0:
            return 0.0
        # deepest point: the point of the piece closest to the centre
        tc = min(t1, max(t0, t_mid))
        depth = r - math.hypot(fx + tc * dx, fy + tc * dy)
        return (t1 - t0) * seg_len + depth if depth > tol else 0.0
    if t1 <= t0:  # entirely outside
        depth = max(math.hypot(fx, fy), math.hypot(bx - cx, by - cy)) - r
        return seg_len + depth if depth > tol else 0.0
    total = 0.0
    depth = math.hypot(fx, fy) - r
    if t0 > 0.0 and depth > tol:  # piece before entering; deepest outside point is its start A
        total += t0 * seg_len + depth
    depth = math.hypot(bx - cx, by - cy) - r
    if t1 < 1.0 and depth > tol:
        total += (1.0 - t1) * seg_len + depth
    return total


@njit(cache=True)
def segment_distance_to_point(ax, ay, bx, by, px, py):
    """Shortest distance from point P to segment AB, metres."""
    dx = bx - ax
    dy = by - ay
    d2 = dx * dx + dy * dy
    t = 0.0
    if d2 > 0.0:
        t = min(1.0, max(0.0, ((px - ax) * dx + (py - ay) * dy) / d2))
    qx = ax + t * dx - px
    qy = ay + t * dy - py
    return math.sqrt(qx * qx + qy * qy)


def polygon_chunks(xy: np.ndarray, off: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The chunk index of flattened polygons: boxes of :data:`CHUNK` consecutive edges.

    Parameters
    ----------
    xy : array (m, 2), the vertices of every polygon
    off : int array (n + 1,), polygon ``k`` is ``xy[off[k]:off[k + 1]]``

    Returns
    -------
    cbox : array (C, 4), ``xmin, ymin, xmax, ymax`` of each chunk's edges (both ends)
    coff : int array (n + 1,), polygon ``k``'s chunks are ``cbox[coff[k]:coff[k + 1]]``
    """
    boxes, coff = [], [0]
    for k in range(len(off) - 1):
        start, stop = int(off[k]), int(off[k + 1])
        for i0 in range(start, stop, CHUNK):
            i1 = min(stop, i0 + CHUNK)
            idx = np.r_[i0 - 1 if i0 > start else stop - 1, np.arange(i0, i1)]
            pts = xy[idx]
            boxes.append([*pts.min(axis=0), *pts.max(axis=0)])
        coff.append(len(boxes))
    return np.array(boxes, dtype=float).reshape(-1, 4), np.array(coff, dtype=np.int64)


def polygon_arrays(polys: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Flatten polygons for the kernels.

    Parameters
    ----------
    polys : list of arrays (m_k, 2)

    Returns
    -------
    xy : array (sum m_k, 2)
    off : int array (n + 1,), polygon ``k`` is ``xy[off[k]:off[k + 1]]``
    bbox : array (n, 4), ``xmin, ymin, xmax, ymax`` per polygon
    """
    if not polys:
        return np.zeros((0, 2)), np.zeros(1, dtype=np.int64), np.zeros((0, 4))
    xy = np.concatenate([np.asarray(p, dtype=float) for p in polys])
    off = np.concatenate([[0], np.cumsum([len(p) for p in polys])]).astype(np.int64)
    bbox = np.array([[*np.min(p, axis=0), *np.max(p, axis=0)] for p in polys], dtype=float)
    return xy, off, bbox


# -- NumPy helpers (not compiled): many segments at once, for planning aids and figures --

def point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distances from points to segments, metres.

    Parameters
    ----------
    p, a, b : (..., 2) metres, broadcast together: the points and each segment's ends

    Returns
    -------
    (...,) metres
    """
    ab = b - a
    den = (ab * ab).sum(axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(den > 0.0, ((p - a) * ab).sum(axis=-1) / np.where(den > 0.0, den, 1.0), 0.0)
    t = np.clip(t, 0.0, 1.0)
    return np.hypot(*np.moveaxis(a + t[..., None] * ab - p, -1, 0))


def segment_distance(a0: np.ndarray, a1: np.ndarray, b0: np.ndarray, b1: np.ndarray) -> np.ndarray:
    """Least distance between segments ``a0``-``a1`` and ``b0``-``b1``, metres.

    Parameters
    ----------
    a0, a1, b0, b1 : (..., 2) metres, broadcast together

    Returns
    -------
    (...,) metres: 0 where they cross, else the least of the four end-to-segment distances.
    """
    def side(p, q, r):
        return np.sign((q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1])
                       - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0]))

    cross = (side(a0, a1, b0) * side(a0, a1, b1) < 0) & (side(b0, b1, a0) * side(b0, b1, a1) < 0)
    d = np.minimum(np.minimum(point_segment_distance(a0, b0, b1), point_segment_distance(a1, b0, b1)),
                   np.minimum(point_segment_distance(b0, a0, a1), point_segment_distance(b1, a0, a1)))
    return np.where(cross, 0.0, d)
