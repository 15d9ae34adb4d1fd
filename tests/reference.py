"""An independent, scalar reference evaluator written from the paper (*Cooperative path
planning of USV and UAV swarms under multiple constraints*, sec. 2, eq. 5-16).

It does not call any swarmplan kernel: only the validated ``Scenario`` (for its data),
plain Python loops, ``math`` and, for polygon fences, shapely's overlay operations.
Circles are handled analytically (a shapely buffer is an inscribed polygon, not a circle).

The violation magnitudes follow swarmplan's definitions (``constraints.py`` docstring):

- geofence: for each piece of a segment outside the (closed) keep-in or inside the
  interior of a keep-out, its length plus its depth (see "geo-fences" below);
- turning: sum over waypoints of ``max(0, R_t - l tan(alpha/2))``, alpha from eq. 9;
- collision: for each same-domain pair, ``max(0, R_i + R_j - min distance)``;
- communication: for each pair with a range, ``max(0, max distance - range)``;
  a platform's pair violation is the sum over the pairs it belongs to.

Options, as swarmplan documents them (``problem.py``, ``constraints.py``):

- ``clearance``: every limit tightened by that many metres: keep-outs grown (polygons
  with mitred corners, limit 10), keep-ins shrunk (polygons with round corners, by 1 %
  more), turning radii grown, safe distances grown and link ranges shrunk by twice it;
- ``constraint_mode="flyable"``: the flown path (straight legs joined by arcs of the
  minimum turning radius tangent to both legs, the arcs sampled by chords at most
  ``arc_tol`` from them) is what the fences and the pairs see, timed by arc length;
  limits are tightened by ``arc_tol`` more; the turning violation is how far the
  arcs' tangent lengths fail to fit on their legs (corners formed by the distinct
  points: a repeated waypoint is dropped).

Besides the violations it reports what failure messages use: the time of each pair's
closest approach and largest separation, each platform's waypoint with the smallest
inscribed radius, and the fence and segment of its worst geo-fence violation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import SimpleNamespace

import shapely

CONSTRAINTS = ("geofence", "turning", "collision", "communication")


@dataclass
class PairResult:
    i: int
    j: int
    safe: float | None  # R_i + R_j for same-domain pairs, else None
    range: float | None  # link range, None = no link needed
    dmin: float
    tmin: float
    dmax: float
    tmax: float

    @property
    def collision(self) -> float:
        return 0.0 if self.safe is None else max(0.0, self.safe - self.dmin)

    @property
    def link(self) -> float:
        return 0.0 if self.range is None else max(0.0, self.dmax - self.range)


@dataclass
class Result:
    paths: list[list[tuple[float, float]]]
    length: list[float]
    travel_time: list[float]
    departure: list[float]
    rho_min: list[float]
    fence_length: list[float]  # metres of path outside the keep-in / inside keep-outs
    violation: list[dict[str, float]]  # per platform, keyed by CONSTRAINTS
    pairs: list[PairResult] = field(default_factory=list)
    rho_wp: list[int] = field(default_factory=list)  # 1-based path index of rho_min, -1 if none
    fence_costs: list[dict[tuple[int, int], float]] = field(default_factory=list)  # (fence, segment)
    checked: list = field(default_factory=list)  # the checked paths: (points, arc lengths)
    domains: dict = field(default_factory=dict)  # the fences as checked (tightened)

    def distance(self, q: int, t: float) -> float:
        """Distance of pair ``q`` at time ``t``."""
        pr = self.pairs[q]
        a = position_on(*self.checked[pr.i], self._speed[pr.i], self.departure[pr.i], t)
        b = position_on(*self.checked[pr.j], self._speed[pr.j], self.departure[pr.j], t)
        return math.dist(a, b)

    _speed: list = field(default_factory=list)

    @property
    def att(self) -> float:
        return sum(self.travel_time) / len(self.travel_time)

    @property
    def feasible(self) -> bool:
        return all(v[c] <= 0.0 for v in self.violation for c in CONSTRAINTS)


# -- paths (eq. 5, 6) --------------------------------------------------------------


def decode(sc, x) -> list[list[tuple[float, float]]]:
    """Start, waypoints, finish of every platform; x holds x1, y1, x2, y2, ... per platform."""
    paths = []
    g = 0
    for p in sc.platforms:
        pts = [(float(p.start[0]), float(p.start[1]))]
        for _ in range(p.waypoints):
            pts.append((float(x[g]), float(x[g + 1])))
            g += 2
        pts.append((float(p.finish[0]), float(p.finish[1])))
        paths.append(pts)
    if g != len(x):
        raise ValueError(f"candidate has {len(x)} genes, the scenario needs {g}")
    return paths


def path_length(path) -> float:
    """Eq. 5: sum of the segment lengths."""
    return sum(math.dist(path[k], path[k + 1]) for k in range(len(path) - 1))


# -- geo-fences (eq. 8) ------------------------------------------------------------
#
# A segment's offending pieces are its parts outside the (closed) keep-in or inside a
# keep-out's interior.  Each piece costs its length plus its depth: how far its deepest
# point is from the fence boundary.  Circles: the exact deepest point.  Polygons: the
# largest boundary distance over DEPTH_SAMPLES evenly spaced interior points of the piece
# and those of its ends that are path points (not crossings), as swarmplan defines it.

DEPTH_SAMPLES = 3
ON_EDGE_REL = 1e-12  # swarmplan's on-edge tolerance, relative to the segment's coordinates


def on_edge_tol(a, b) -> float:
    """Metres: a piece of segment ab with all its points this close to the boundary is on
    it (allowed either way), and a segment shorter than this is a point (costs nothing)."""
    return ON_EDGE_REL * (abs(a[0]) + abs(a[1]) + abs(b[0]) + abs(b[1]) + math.dist(a, b))


def _circle_chord(a, b, center, r):
    """(seg, along, perp, lo, hi): the segment length, the foot of the centre on the line
    and its distance from it, and the part [lo, hi] (metres from a) inside the open disc
    (lo >= hi when there is none)."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    seg = math.hypot(dx, dy)
    if seg == 0.0:
        return seg, 0.0, math.dist(a, center), 0.0, 0.0
    ux, uy = dx / seg, dy / seg
    cx, cy = center[0] - a[0], center[1] - a[1]
    along = cx * ux + cy * uy
    perp = abs(cx * uy - cy * ux)
    if perp >= r:
        return seg, along, perp, 0.0, 0.0
    half = math.sqrt((r - perp) * (r + perp))
    return seg, along, perp, max(0.0, along - half), min(seg, along + half)


def segment_in_circle(a, b, center, r) -> float:
    """Length of segment ab inside the open disc (a tangent segment has length 0)."""
    _, _, _, lo, hi = _circle_chord(a, b, center, r)
    return max(0.0, hi - lo)


def circle_keep_out(a, b, center, r) -> float:
    seg, along, perp, lo, hi = _circle_chord(a, b, center, r)
    if hi <= lo:
        return 0.0
    nearest = min(hi, max(lo, along))  # the piece's point closest to the centre
    return (hi - lo) + r - math.hypot(perp, along - nearest)


def circle_keep_in(a, b, center, r) -> float:
    seg, _, _, lo, hi = _circle_chord(a, b, center, r)
    da, db = math.dist(a, center) - r, math.dist(b, center) - r
    if hi <= lo:  # nothing inside: the farthest point is an end
        return seg + max(0.0, da, db)
    total = 0.0
    if lo > 0.0:
        total += lo + da
    if hi < seg:
        total += (seg - hi) + db
    return total


def _line_pieces(geom) -> list:
    if geom.is_empty:
        return []
    if geom.geom_type == "LineString":
        return [geom] if geom.length > 0.0 else []
    if hasattr(geom, "geoms"):
        return [piece for part in geom.geoms for piece in _line_pieces(part)]
    return []  # points: touching only


def _piece_cost(piece, a, b, boundary) -> float:
    pts = [piece.interpolate(q / (DEPTH_SAMPLES + 1), normalized=True) for q in range(1, DEPTH_SAMPLES + 1)]
    for end in (piece.coords[0], piece.coords[-1]):
        for p in (a, b):
            if math.dist(end, p) <= 1e-9 * (1.0 + abs(p[0]) + abs(p[1])):
                pts.append(shapely.Point(p))
    depth = max(boundary.distance(q) for q in pts)
    if depth <= on_edge_tol(a, b):
        return 0.0  # on the boundary, whichever side of it rounding put the piece
    return piece.length + depth


def _polygon(points) -> shapely.Polygon:
    return shapely.Polygon([(float(x), float(y)) for x, y in points])


def polygon_keep_in(a, b, points) -> float:
    poly = _polygon(points)
    pieces = _line_pieces(shapely.LineString([a, b]).difference(poly))
    return sum(_piece_cost(piece, a, b, poly.exterior) for piece in pieces)


def polygon_keep_out(a, b, points) -> float:
    poly = _polygon(points)
    total = 0.0
    for piece in _line_pieces(shapely.LineString([a, b]).intersection(poly)):
        if poly.exterior.distance(piece.interpolate(0.5, normalized=True)) <= 1e-9:
            continue  # along an edge: on the boundary, allowed
        total += _piece_cost(piece, a, b, poly.exterior)
    return total


KEEP_IN = -1  # fence numbers: the keep-in, then keep-outs by their index in the domain


def segment_fence_costs(a, b, domain) -> dict[int, float]:
    """Violation of one segment against each fence of a domain, metres."""
    if math.dist(a, b) <= on_edge_tol(a, b):
        return {}  # a repeated point (up to rounding) covers no ground
    tiny = math.dist(a, b) <= 1e-9
    kin = domain.keep_in
    out = {KEEP_IN: circle_keep_in(a, b, kin.center, kin.radius) if kin.type == "circle"
           else _tiny_polygon(a, b, kin.points, False) if tiny else polygon_keep_in(a, b, kin.points)}
    for k, fence in enumerate(domain.keep_out):
        out[k] = (circle_keep_out(a, b, fence.center, fence.radius) if fence.type == "circle"
                  else _tiny_polygon(a, b, fence.points, True) if tiny else polygon_keep_out(a, b, fence.points))
    return out


def _tiny_polygon(a, b, points, keep_out: bool) -> float:
    """A segment shorter than a nanometre (flown paths whose turns were shrunk to fit
    repeat points up to rounding), judged as the point it is: shapely's overlay can
    misjudge such a segment, its point predicates do not."""
    poly, mid = _polygon(points), shapely.Point(0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]))
    offends = poly.contains(mid) if keep_out else not poly.covers(mid)
    return math.dist(a, b) + poly.exterior.distance(mid) if offends else 0.0


def path_fence_costs(pts, domain) -> dict[tuple[int, int], float]:
    """Violation of each segment of a path against each fence: {(fence, segment): metres}."""
    costs = {}
    for s in range(len(pts) - 1):
        for f, v in segment_fence_costs(tuple(pts[s]), tuple(pts[s + 1]), domain).items():
            costs[(f, s)] = v
    return costs


def segment_geofence(a, b, domain) -> float:
    """Violation of one segment against a domain's keep-in and keep-outs, metres."""
    return sum(segment_fence_costs(a, b, domain).values())


def tightened(domain, margin: float):
    """The domain's fences with every limit tightened by ``margin`` metres: circles
    exactly; polygon keep-outs grown with mitred corners (limit 10), polygon keep-ins
    shrunk with round corners by 1 % more (both contain the exact offset)."""
    if margin == 0.0:
        return domain

    def fence(f, grow: bool):
        if f.type == "circle":
            return SimpleNamespace(type="circle", center=tuple(f.center), radius=f.radius + (margin if grow else -margin))
        poly = _polygon(f.points)
        off = (poly.buffer(margin, join_style="mitre", mitre_limit=10.0) if grow
               else poly.buffer(-1.01 * margin, quad_segs=4))
        if off.geom_type == "MultiPolygon":
            off = max(off.geoms, key=lambda g: g.area)
        return SimpleNamespace(type="polygon", points=list(off.exterior.coords)[:-1])

    return SimpleNamespace(keep_in=fence(domain.keep_in, False), keep_out=[fence(f, True) for f in domain.keep_out])


def geofence_violation(path, domain) -> float:
    return sum(segment_geofence(path[k], path[k + 1], domain) for k in range(len(path) - 1))


def geofence_length(path, domain) -> float:
    """Metres of path outside the keep-in or inside keep-outs (no depth)."""
    total = 0.0
    for k in range(len(path) - 1):
        a, b = path[k], path[k + 1]
        line = shapely.LineString([a, b])
        kin = domain.keep_in
        total += (math.dist(a, b) - segment_in_circle(a, b, kin.center, kin.radius) if kin.type == "circle"
                  else line.difference(_polygon(kin.points)).length)
        for f in domain.keep_out:
            if f.type == "circle":
                total += segment_in_circle(a, b, f.center, f.radius)
            else:
                poly = _polygon(f.points)
                total += max(0.0, line.intersection(poly).length - line.intersection(poly.exterior).length)
    return total


# -- turning (eq. 9-13) --------------------------------------------------------------


def inscribed_radius(p0, p1, p2) -> float:
    """Eq. 9-11: rho = l tan(alpha/2), alpha the angle at p1 by the law of cosines.

    Eq. 9's numerator a^2 + b^2 - c^2 is 2 (p0 - p1).(p2 - p1); it is computed in that form,
    which does not cancel when one leg is tiny.  Near alpha = 0 or pi, arccos is
    ill-conditioned, and alpha is refined from the sine (the legs' cross product).
    """
    a = math.dist(p0, p1)
    b = math.dist(p1, p2)
    if a * b == 0.0:  # a repeated point, or legs under 1e-154 m (a b underflows): rho ~ 0
        return 0.0
    u = (p0[0] - p1[0], p0[1] - p1[1])
    w = (p2[0] - p1[0], p2[1] - p1[1])
    cos_alpha = max(-1.0, min(1.0, 2.0 * (u[0] * w[0] + u[1] * w[1]) / (2.0 * a * b)))
    alpha = math.acos(cos_alpha)
    if abs(cos_alpha) > 0.99:
        sin_alpha = min(1.0, abs(u[0] * w[1] - u[1] * w[0]) / (a * b))
        alpha = math.asin(sin_alpha) if cos_alpha > 0 else math.pi - math.asin(sin_alpha)
    if alpha >= math.pi:
        return math.inf
    return min(a, b) * math.tan(alpha / 2.0)


def turning(path, r_t) -> tuple[float, float, int]:
    """(violation, smallest inscribed radius, its 1-based path index or -1) of one path."""
    total, rho_min, wp = 0.0, math.inf, -1
    for k in range(1, len(path) - 1):
        rho = inscribed_radius(path[k - 1], path[k], path[k + 1])
        if rho < rho_min:
            rho_min, wp = rho, k
        total += max(0.0, r_t - rho)
    return total, rho_min, wp


# -- flown paths (flyable mode) ----------------------------------------------------------


def arc_chord_angle(radius, tol) -> float:
    """Largest angle one chord may span so it stays within ``tol`` of an arc of ``radius``:
    the sagitta r (1 - cos(phi/2)) equals tol."""
    return 0.5 * math.pi if tol >= radius else 2.0 * math.acos(1.0 - tol / radius)


def max_arc_points(sc, tol, clearance: float = 0.0) -> int:
    """Most chords one turn gets (+ 3): enough for a half turn of the largest radius (a
    larger radius needs more chords to stay within ``tol`` of its arc)."""
    r = max(p.min_turn_radius_m for p in sc.platforms) + clearance
    return int(math.ceil(math.pi / arc_chord_angle(r, tol))) + 3


def is_repeat(a, b) -> bool:
    """Whether point b repeats point a: within rounding, ON_EDGE_REL of b's coordinates."""
    return math.dist(a, b) <= ON_EDGE_REL * (abs(b[0]) + abs(b[1]))


def distinct_points(path) -> list:
    """The path without repeated points (each compared with the last point kept); a
    waypoint repeating the finish gives way to it, so start and finish stay as they are."""
    out = [tuple(path[0])]
    for k in range(1, len(path)):
        if is_repeat(out[-1], path[k]):
            if k < len(path) - 1 or len(out) == 1:
                continue
            out.pop()
        out.append(tuple(path[k]))
    return out


def flown(path, r, tol, arc_pts):
    """(points, arc lengths, misfit) of the flown path: at each corner of interior angle
    alpha, an arc of radius r tangent to both legs at d = r / tan(alpha/2) from the corner.

    Corners are those of the distinct points (:func:`distinct_points`): a repeated
    waypoint is the same waypoint, its corner is formed by the previous and the next
    distinct points.  Where the tangent lengths of a leg's two turns exceed the leg (the
    misfit, summed over legs, each at most 1e7 m), each turn's d is scaled down to its
    share of the leg and its radius with it.  A corner where the legs are collinear
    (|sin alpha| < 1e-12) has no arc: straight on, or (a reversal) d infinite.
    """
    path = distinct_points(path)
    m = len(path)
    d = [0.0] * m
    for k in range(1, m - 1):
        u = (path[k - 1][0] - path[k][0], path[k - 1][1] - path[k][1])
        w = (path[k + 1][0] - path[k][0], path[k + 1][1] - path[k][1])
        lu, lw = math.hypot(*u), math.hypot(*w)  # > 0: distinct points
        u, w = (u[0] / lu, u[1] / lu), (w[0] / lw, w[1] / lw)  # leg by leg: lu lw may underflow
        sin_a = abs(u[0] * w[1] - u[1] * w[0])
        cos_a = u[0] * w[0] + u[1] * w[1]
        if sin_a < 1e-12:
            d[k] = 0.0 if cos_a < 0.0 else math.inf
        else:
            d[k] = r / math.tan(0.5 * math.atan2(sin_a, cos_a))
    misfit = sum(min(max(0.0, d[k] + d[k + 1] - math.dist(path[k], path[k + 1])), 1e7) for k in range(m - 1))
    pts, cum = [tuple(path[0])], [0.0]

    def straight_to(q):
        step = math.dist(pts[-1], q)
        if step > 0.0:
            pts.append(tuple(q))
            cum.append(cum[-1] + step)

    for k in range(1, m - 1):
        c = path[k]
        if d[k] == 0.0 or math.isinf(d[k]):
            straight_to(c)
            continue
        lin, lout = math.dist(path[k - 1], c), math.dist(path[k + 1], c)
        dk = min(d[k], lin * d[k] / (d[k - 1] + d[k]), lout * d[k] / (d[k + 1] + d[k]))
        rk = r * dk / d[k]
        ui = ((path[k - 1][0] - c[0]) / lin, (path[k - 1][1] - c[1]) / lin)
        uo = ((path[k + 1][0] - c[0]) / lout, (path[k + 1][1] - c[1]) / lout)
        t_in = (c[0] + dk * ui[0], c[1] + dk * ui[1])
        straight_to(t_in)
        # the centre is on the bisector, rk / sin(alpha/2) from the corner
        bis = (ui[0] + uo[0], ui[1] + uo[1])
        nb = math.hypot(*bis)
        # atan2, not acos: acos of a dot product near -1 (a nearly straight corner) loses
        # half the digits
        alpha = math.atan2(abs(ui[0] * uo[1] - ui[1] * uo[0]), ui[0] * uo[0] + ui[1] * uo[1])
        h = math.hypot(dk, rk)
        centre = (c[0] + h * bis[0] / nb, c[1] + h * bis[1] / nb)
        sweep = math.pi - alpha
        # a left turn (heading -ui, then uo) runs counter-clockwise around the centre
        ax, ay = t_in[0] - centre[0], t_in[1] - centre[1]
        sign = 1.0 if -ui[0] * uo[1] + ui[1] * uo[0] > 0.0 else -1.0
        n_ch = min(max(1, math.ceil(sweep / arc_chord_angle(rk, tol))), arc_pts - 1)
        phi0 = math.atan2(ay, ax)
        for q in range(1, n_ch + 1):
            phi = phi0 + sign * sweep * q / n_ch
            pts.append((centre[0] + rk * math.cos(phi), centre[1] + rk * math.sin(phi)))
            cum.append(cum[-1] + rk * sweep / n_ch)  # arc length, not chord length
    straight_to(path[-1])
    return pts, cum, misfit


# -- time (eq. 14-16) ------------------------------------------------------------------


def polyline(path):
    """(points, arc lengths) of a polyline."""
    cum = [0.0]
    for k in range(len(path) - 1):
        cum.append(cum[-1] + math.dist(path[k], path[k + 1]))
    return [tuple(p) for p in path], cum


def position_on(pts, cum, speed, departure, t) -> tuple[float, float]:
    """Where a platform is at time t: waiting at its start before departure, then moving at
    constant speed along its path (``cum``: arc length at each point), then at its finish."""
    s = (t - departure) * speed
    if s <= 0.0:
        return pts[0]
    for k in range(len(pts) - 1):
        seg = cum[k + 1] - cum[k]
        if s <= cum[k + 1]:
            f = (s - cum[k]) / seg if seg > 0 else 0.0
            return (pts[k][0] + f * (pts[k + 1][0] - pts[k][0]), pts[k][1] + f * (pts[k + 1][1] - pts[k][1]))
    return pts[-1]


def position(path, speed, departure, t) -> tuple[float, float]:
    """:func:`position_on` for a polyline."""
    return position_on(*polyline(path), speed, departure, t)


def discrete_times(t_end, dt) -> list[float]:
    """The paper's detection times k dT, k = 0 .. ceil(T / dT), the last clamped to T."""
    return [min(k * dt, t_end) for k in range(int(math.ceil(t_end / dt)) + 1)]


def breakpoints(cum, speed, departure) -> list[float]:
    """Departure, every corner and the arrival of one platform, seconds."""
    return [departure + c / speed for c in cum]


def continuous_times(cums, speeds, deps, t_end, samples=200) -> list[float]:
    """Dense samples of [0, T] plus every breakpoint of every platform: between two
    consecutive times every platform, hence every pair's relative position, moves linearly."""
    times = {0.0, t_end}
    times.update(t_end * k / samples for k in range(samples + 1))
    for cum, v, dep in zip(cums, speeds, deps):
        times.update(min(t_end, max(0.0, t)) for t in breakpoints(cum, v, dep))
    return sorted(times)


def closest_on_segment(p, q) -> tuple[float, float]:
    """(distance from the origin to segment pq, the fraction s in [0, 1] where it is)."""
    vx, vy = q[0] - p[0], q[1] - p[1]
    vv = vx * vx + vy * vy
    s = 0.0 if vv == 0.0 else min(1.0, max(0.0, -(p[0] * vx + p[1] * vy) / vv))
    return math.hypot(p[0] + s * vx, p[1] + s * vy), s


def extremes(times, pos_i, pos_j, exact: bool):
    """(dmin, tmin, dmax, tmax) of a pair over the given times (positions per time).  With
    ``exact``, also the closest approach inside each interval, where motion is linear."""
    rel = [(b[0] - a[0], b[1] - a[1]) for a, b in zip(pos_i, pos_j)]
    dist = [math.hypot(*r) for r in rel]
    kmax = max(range(len(times)), key=lambda k: (dist[k], -k))  # first of the largest
    kmin = min(range(len(times)), key=lambda k: (dist[k], k))
    dmin, tmin = dist[kmin], times[kmin]
    if exact:
        for k in range(1, len(times)):
            d, s = closest_on_segment(rel[k - 1], rel[k])
            if d < dmin and 0.0 < s < 1.0:
                dmin, tmin = d, times[k - 1] + s * (times[k] - times[k - 1])
    return dmin, tmin, dist[kmax], times[kmax]


def link_range(sc, i, j) -> float | None:
    """Override first (either order), then the domain pair (either key order); None = no link."""
    a, b = sc.platforms[i], sc.platforms[j]
    for o in sc.communication_overrides:
        if sorted(o.between) == sorted([a.id, b.id]):
            return o.range_m
    for key in (f"{a.domain}-{b.domain}", f"{b.domain}-{a.domain}"):
        if key in sc.communication_range_m:
            return sc.communication_range_m[key]
    raise KeyError(f"no range for {a.id}-{b.id}")


def altitude(sc, k) -> float:
    """Metres above ground: 0 at the surface, an aircraft's own layer, else its domain's."""
    p = sc.platforms[k]
    dom = sc.domains[p.domain]
    if dom.kind == "surface":
        return 0.0
    return p.altitude_m if dom.altitude_layers_m is not None else dom.altitude_m


def vertical(sc, i, j) -> float | None:
    """The altitude difference of a pair checked in 3-D (one of them in a domain with
    altitude layers), None for a pair checked in the plane (no layers: the paper's model)."""
    if all(sc.domains[sc.platforms[k].domain].altitude_layers_m is None for k in (i, j)):
        return None
    return abs(altitude(sc, i) - altitude(sc, j))


# -- everything -----------------------------------------------------------------------


def evaluate(sc, x, time_check: str = "continuous", constraint_mode: str = "polyline", clearance: float = 0.0,
             arc_tol: float = 0.5) -> Result:
    """Evaluate one candidate vector against a scenario, constraint by constraint."""
    paths = decode(sc, x)
    plats = sc.platforms
    fly = constraint_mode == "flyable"
    if constraint_mode not in ("polyline", "flyable"):
        raise ValueError(constraint_mode)
    margin = clearance + (arc_tol if fly else 0.0)
    domains = {name: tightened(dom, margin) for name, dom in sc.domains.items()}
    speeds = [p.speed_mps for p in plats]
    violation, rho, rho_wp, checked = [], [], [], []
    arc_pts = max_arc_points(sc, arc_tol, clearance)
    for p, path in zip(plats, paths):
        r_t = p.min_turn_radius_m + clearance
        turn, r, wp = turning(path, r_t)
        rho.append(r)
        rho_wp.append(wp)
        if fly:
            pts, cum, turn = flown(path, r_t, arc_tol, arc_pts)
        else:
            pts, cum = polyline(path)
        checked.append((pts, cum))
        violation.append({"geofence": 0.0, "turning": turn, "collision": 0.0, "communication": 0.0})
    length = [cum[-1] for _, cum in checked]
    travel = [L / v for L, v in zip(length, speeds)]  # eq. 6
    t_end = max(travel)
    deps = [t_end - T for T in travel]  # eq. 14
    fence_costs, fence_length = [], []
    for k, (p, (pts, _)) in enumerate(zip(plats, checked)):
        dom = domains[p.domain]
        costs = path_fence_costs(pts, dom)
        fence_costs.append(costs)
        violation[k]["geofence"] = sum(costs.values())
        fence_length.append(geofence_length(pts, dom))
    if time_check == "continuous":
        times = continuous_times([cum for _, cum in checked], speeds, deps, t_end)
    elif time_check == "discrete":
        times = discrete_times(t_end, sc.time_step_s)
    else:
        raise ValueError(time_check)
    pos = [[position_on(pts, cum, v, dep, t) for t in times] for (pts, cum), v, dep in zip(checked, speeds, deps)]
    pairs = []
    for i in range(len(plats)):
        for j in range(i + 1, len(plats)):
            ext = extremes(times, pos[i], pos[j], exact=time_check == "continuous")
            same = plats[i].domain == plats[j].domain
            safe = plats[i].safety_radius_m + plats[j].safety_radius_m + 2.0 * margin if same else None
            dz = vertical(sc, i, j)
            if dz is not None:  # altitude layers: 3-D distance at constant altitudes
                dmin, tmin, dmax, tmax = ext
                ext = (math.hypot(dmin, dz), tmin, math.hypot(dmax, dz), tmax)
                vsep = sc.domains[plats[i].domain].vertical_separation_m
                if same and dz >= vsep:
                    safe = None
            rng = link_range(sc, i, j)
            pr = PairResult(i, j, safe, None if rng is None else rng - 2.0 * margin, *ext)
            pairs.append(pr)
            for k in (i, j):
                violation[k]["collision"] += pr.collision
                violation[k]["communication"] += pr.link
    return Result(paths, length, travel, deps, rho, fence_length, violation, pairs, rho_wp, fence_costs, checked,
                  domains, speeds)
