"""An independent, scalar reference evaluator written from the seed paper (sec. 2, eq. 5-16).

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
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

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
    return piece.length + max(boundary.distance(q) for q in pts)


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


def segment_geofence(a, b, domain) -> float:
    """Violation of one segment against a domain's keep-in and keep-outs, metres."""
    if a == b:
        return 0.0  # a repeated point covers no ground
    kin = domain.keep_in
    if kin.type == "circle":
        total = circle_keep_in(a, b, kin.center, kin.radius)
    else:
        total = polygon_keep_in(a, b, kin.points)
    for fence in domain.keep_out:
        if fence.type == "circle":
            total += circle_keep_out(a, b, fence.center, fence.radius)
        else:
            total += polygon_keep_out(a, b, fence.points)
    return total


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
    if a == 0.0 or b == 0.0:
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


def turning(path, r_t) -> tuple[float, float]:
    """(violation, smallest inscribed radius) of one path."""
    total, rho_min = 0.0, math.inf
    for k in range(1, len(path) - 1):
        rho = inscribed_radius(path[k - 1], path[k], path[k + 1])
        rho_min = min(rho_min, rho)
        total += max(0.0, r_t - rho)
    return total, rho_min


# -- time (eq. 14-16) ------------------------------------------------------------------


def position(path, speed, departure, t) -> tuple[float, float]:
    """Where a platform is at time t: waiting at its start before departure, then moving at
    constant speed along its path, then staying at its finish."""
    s = (t - departure) * speed
    if s <= 0.0:
        return path[0]
    for k in range(len(path) - 1):
        seg = math.dist(path[k], path[k + 1])
        if s <= seg:
            f = s / seg if seg > 0 else 0.0
            return (path[k][0] + f * (path[k + 1][0] - path[k][0]), path[k][1] + f * (path[k + 1][1] - path[k][1]))
        s -= seg
    return path[-1]


def discrete_times(t_end, dt) -> list[float]:
    """The seed's detection times k dT, k = 0 .. ceil(T / dT), the last clamped to T."""
    return [min(k * dt, t_end) for k in range(int(math.ceil(t_end / dt)) + 1)]


def breakpoints(path, speed, departure) -> list[float]:
    """Departure, every corner and the arrival of one platform, seconds."""
    out, s = [departure], 0.0
    for k in range(len(path) - 1):
        s += math.dist(path[k], path[k + 1])
        out.append(departure + s / speed)
    return out


def continuous_times(paths, speeds, deps, t_end, samples=200) -> list[float]:
    """Dense samples of [0, T] plus every breakpoint of every platform: between two
    consecutive times every platform, hence every pair's relative position, moves linearly."""
    times = {0.0, t_end}
    times.update(t_end * k / samples for k in range(samples + 1))
    for path, v, dep in zip(paths, speeds, deps):
        times.update(min(t_end, max(0.0, t)) for t in breakpoints(path, v, dep))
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


# -- everything -----------------------------------------------------------------------


def evaluate(sc, x, time_check: str = "continuous") -> Result:
    """Evaluate one candidate vector against a scenario, constraint by constraint."""
    paths = decode(sc, x)
    plats = sc.platforms
    speeds = [p.speed_mps for p in plats]
    length = [path_length(path) for path in paths]
    travel = [L / v for L, v in zip(length, speeds)]  # eq. 6
    t_end = max(travel)
    deps = [t_end - T for T in travel]  # eq. 14
    violation, rho = [], []
    fence_length = [geofence_length(path, sc.domains[p.domain]) for p, path in zip(plats, paths)]
    for p, path in zip(plats, paths):
        turn, r = turning(path, p.min_turn_radius_m)
        rho.append(r)
        violation.append({"geofence": geofence_violation(path, sc.domains[p.domain]), "turning": turn,
                          "collision": 0.0, "communication": 0.0})
    if time_check == "continuous":
        times = continuous_times(paths, speeds, deps, t_end)
    elif time_check == "discrete":
        times = discrete_times(t_end, sc.time_step_s)
    else:
        raise ValueError(time_check)
    pos = [[position(path, v, dep, t) for t in times] for path, v, dep in zip(paths, speeds, deps)]
    pairs = []
    for i in range(len(plats)):
        for j in range(i + 1, len(plats)):
            ext = extremes(times, pos[i], pos[j], exact=time_check == "continuous")
            same = plats[i].domain == plats[j].domain
            safe = plats[i].safety_radius_m + plats[j].safety_radius_m if same else None
            pr = PairResult(i, j, safe, link_range(sc, i, j), *ext)
            pairs.append(pr)
            for k in (i, j):
                violation[k]["collision"] += pr.collision
                violation[k]["communication"] += pr.link
    return Result(paths, length, travel, deps, rho, fence_length, violation, pairs)
