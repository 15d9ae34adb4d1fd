"""Compiled geometry kernels: segments against polygons and circles.

All kernels work on plain float64 arrays so Numba can compile them (``cache=True``).
Polygons are stored flattened: the vertices of polygon ``k`` are
``xy[off[k]:off[k + 1]]`` (not closed).  Fences are treated as sets whose interior
matters: touching a keep-out's boundary is allowed, entering its interior is not;
the keep-in is closed (its boundary is inside).

Geo-fence violations are *lengths*: how many metres of a segment lie inside a
keep-out or outside the keep-in.  A length of zero is the seed's S1 = 1; a positive
length is S1 = 0 and also says how far the candidate is from feasible.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_PARALLEL_EPS = 1e-15


@njit(cache=True, inline="always")
def point_in_polygon(px, py, xy, start, stop):
    """Crossing-number test: True when ``(px, py)`` is inside polygon ``xy[start:stop]``."""
    inside = False
    j = stop - 1
    for i in range(start, stop):
        xi, yi = xy[i, 0], xy[i, 1]
        xj, yj = xy[j, 0], xy[j, 1]
        if (yi > py) != (yj > py):
            xc = xi + (py - yi) * (xj - xi) / (yj - yi)
            if px < xc:
                inside = not inside
        j = i
    return inside


@njit(cache=True)
def point_in_polygon_many(pts, xy):
    """Vectorised :func:`point_in_polygon` for one polygon.

    Parameters
    ----------
    pts : array (n, 2), metres
    xy : array (m, 2), polygon vertices, metres

    Returns
    -------
    bool array (n,)
    """
    out = np.empty(pts.shape[0], dtype=np.bool_)
    for k in range(pts.shape[0]):
        out[k] = point_in_polygon(pts[k, 0], pts[k, 1], xy, 0, xy.shape[0])
    return out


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
def segment_polygon_length(ax, ay, bx, by, xy, start, stop, want_inside, buf):
    """Length of segment AB that lies inside (or outside) a polygon.

    The segment is cut at every crossing with a polygon edge; each piece is
    classified by its midpoint.

    Parameters
    ----------
    ax, ay, bx, by : float
        Segment end points, metres.
    xy : array (m, 2)
        Flattened polygon vertices; the polygon is ``xy[start:stop]``.
    want_inside : bool
        True to measure the part inside, False the part outside.
    buf : array (>= stop - start + 2,)
        Scratch space for the crossing parameters.

    Returns
    -------
    float, metres.
    """
    dx = bx - ax
    dy = by - ay
    seg_len = math.sqrt(dx * dx + dy * dy)
    n = 0
    buf[n] = 0.0
    n += 1
    j = stop - 1
    for i in range(start, stop):
        cx, cy = xy[j, 0], xy[j, 1]
        ex = xy[i, 0] - cx
        ey = xy[i, 1] - cy
        denom = dx * ey - dy * ex
        if abs(denom) > _PARALLEL_EPS * (abs(dx * ey) + abs(dy * ex)) and denom != 0.0:
            wx = cx - ax
            wy = cy - ay
            t = (wx * ey - wy * ex) / denom
            u = (wx * dy - wy * dx) / denom
            if 0.0 < t < 1.0 and 0.0 <= u <= 1.0:
                buf[n] = t
                n += 1
        j = i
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
        ins = point_in_polygon(ax + tm * dx, ay + tm * dy, xy, start, stop)
        if ins == want_inside:
            total += (t1 - t0) * seg_len
    return total


@njit(cache=True)
def segment_circle_length(ax, ay, bx, by, cx, cy, r, want_inside):
    """Length of segment AB inside (or outside) the open disc of centre C, radius r.

    Returns
    -------
    float, metres.  A segment tangent to the circle has zero length inside.
    """
    dx = bx - ax
    dy = by - ay
    seg_len = math.sqrt(dx * dx + dy * dy)
    if seg_len == 0.0:
        return 0.0
    # |A + t d - C|^2 = r^2  ->  t = t_mid -/+ half, in units of the segment.
    fx = ax - cx
    fy = ay - cy
    t_mid = -(fx * dx + fy * dy) / (seg_len * seg_len)
    px = fx + t_mid * dx
    py = fy + t_mid * dy
    h2 = r * r - (px * px + py * py)  # squared half chord, metres^2
    inside_len = 0.0
    if h2 > 0.0:
        half = math.sqrt(h2) / seg_len
        t0 = max(0.0, t_mid - half)
        t1 = min(1.0, t_mid + half)
        if t1 > t0:
            inside_len = (t1 - t0) * seg_len
    if want_inside:
        return inside_len
    return seg_len - inside_len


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
