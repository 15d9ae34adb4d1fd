"""A lower bound on the ATT: each platform's shortest fence-respecting path.

Any plan moves platform ``i`` along some curve from its start to its finish that
stays inside the keep-in and outside every keep-out of its domain, so its length is
at least that of the *shortest* such curve.  Dividing by the speed and averaging over
platforms gives a lower bound on the ATT (eq. 7 of the paper) that holds whatever the
waypoint counts, turning radii, schedule, collision and link constraints are.

The shortest path in a polygonal domain bends only at reflex vertices of the free
region (convex corners of keep-outs, concave corners of the keep-in), along edges
that are tangent at both ends, so it is found by Dijkstra (scipy.sparse.csgraph) on that reduced
visibility graph, tested for visibility with shapely.  One graph is built per domain;
each platform's start and finish are joined to it on demand.

Every approximation is made on the *permissive* side, so that the result stays a
true lower bound (a larger free region can only shorten the shortest path):

- a keep-out circle becomes an **inscribed** polygon (vertices on the circle, so the
  polygon lies inside the disc: avoiding it is easier than avoiding the disc);
  a circumscribed one would contain the disc and could make the path *longer* than the
  true one.  A keep-in circle, conversely, becomes a **circumscribed** polygon;
- very detailed keep-outs (charted islands) may be simplified after shrinking them by
  the same tolerance, so the simplified outline stays inside the original; a
  detailed keep-in is grown, then simplified;
- visibility is tested against the free region grown by a few millimetres, so that
  floating-point rounding never hides a valid edge.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import shapely

from . import fences
from .dynamics import leg_time_nb
from .problem import peak_flows, platform_dynamics
from .scenario import Domain, Scenario

#: Sides of the polygon that stands for a circle.
CIRCLE_SIDES = 64
#: Above this many free-region vertices per domain, detailed outlines are simplified.
MAX_VERTICES = 1500


def _fence_polygon(fence, grow: bool) -> shapely.Geometry:
    """A polygon for one fence, circles as a polygon of :data:`CIRCLE_SIDES` sides.

    ``grow=False``: inscribed (vertices on the circle, polygon inside the disc);
    ``grow=True``: circumscribed (polygon contains the disc).
    """
    return fences.as_polygon(fence, fences.OUTER if grow else fences.INNER, sides=CIRCLE_SIDES)


def _vertex_count(geom) -> int:
    return int(shapely.get_num_coordinates(geom))


def free_region(domain: Domain, simplify_m: float | None = None, margin_m: float = 0.0) -> shapely.Geometry:
    """The region a platform of ``domain`` may cross: keep-in minus keep-outs.

    Parameters
    ----------
    domain : Domain
    simplify_m : float or None
        Tolerance in metres for simplifying outlines; ``None`` chooses one only when the
        region has more than :data:`MAX_VERTICES` vertices.  Keep-outs are shrunk and
        the keep-in grown by the tolerance before simplifying, so the region only grows.
    margin_m : float
        0 (default): the permissive region of the bound (keep-out circles inscribed,
        keep-in circle circumscribed).  > 0: the opposite, a *strict* region for
        seeding: circles approximated the other way round and every fence moved
        inwards by ``margin_m`` metres, so paths in it satisfy the true fences.

    Returns
    -------
    shapely Polygon or MultiPolygon
    """
    strict = margin_m > 0.0
    keep_in = _fence_polygon(domain.keep_in, grow=not strict)
    outs = [_fence_polygon(f, grow=strict) for f in domain.keep_out]
    holes = shapely.union_all(outs) if outs else shapely.Polygon()
    if strict:
        # Round holes of 2 segments per quarter circle without the chord factor keep
        # 0.83 of the margin (cos(3 pi / 16)): a seeding region needs no more, and
        # plans must not change.
        keep_in = fences.shrink(keep_in, margin_m, join=fences.MITRE)
        holes = fences.grow(holes, margin_m, join=fences.ROUND, quad_segs=2, factor=1.0)
    free = keep_in.difference(holes)
    if simplify_m is None:
        simplify_m = 0.0
        if _vertex_count(free) > MAX_VERTICES:
            xmin, ymin, xmax, ymax = keep_in.bounds
            simplify_m = 2e-3 * math.hypot(xmax - xmin, ymax - ymin)
    if simplify_m > 0.0:
        # Douglas-Peucker keeps the outline within its tolerance (Hausdorff), so move it
        # first by the same amount to stay on the wanted side (see the module docstring).
        move_keep_in, move_holes = (fences.shrink, fences.grow) if strict else (fences.grow, fences.shrink)
        keep_in = move_keep_in(keep_in, simplify_m, join=fences.MITRE).simplify(simplify_m)
        if not holes.is_empty:
            holes = move_holes(holes, simplify_m, join=fences.MITRE).simplify(simplify_m)
        free = keep_in.difference(holes)
    return free


def _reflex_vertices(free: shapely.Geometry) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vertices where the free region is locally non-convex, with their two neighbours.

    Returns
    -------
    points, prev, next : arrays (V, 2), metres
    """
    pts, prv, nxt = [], [], []
    for poly in shapely.get_parts(shapely.normalize(free)):
        poly = shapely.orient_polygons(poly)
        # Oriented: exterior counter-clockwise, holes clockwise, so the free region is
        # always on the left; a right turn (negative cross product) is a reflex vertex.
        for ring in (poly.exterior, *poly.interiors):
            xy = np.asarray(ring.coords)[:-1]
            if len(xy) < 3:
                continue
            a, b = np.roll(xy, 1, axis=0), np.roll(xy, -1, axis=0)
            cross = (xy[:, 0] - a[:, 0]) * (b[:, 1] - xy[:, 1]) - (xy[:, 1] - a[:, 1]) * (b[:, 0] - xy[:, 0])
            keep = cross < 0.0
            pts.append(xy[keep]), prv.append(a[keep]), nxt.append(b[keep])
    if not pts:
        z = np.zeros((0, 2))
        return z, z, z
    return np.concatenate(pts), np.concatenate(prv), np.concatenate(nxt)


def _tangent(u: np.ndarray, a: np.ndarray, b: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Whether the line from ``u`` (neighbours ``a``, ``b``) towards ``v`` is tangent at ``u``.

    A shortest path only wraps around a corner: both neighbours of the corner lie on
    the same side of the path's segment (or on it).  Arrays (k, 2) -> (k,) bool.
    """
    d = v - u
    ca = d[:, 0] * (a[:, 1] - u[:, 1]) - d[:, 1] * (a[:, 0] - u[:, 0])
    cb = d[:, 0] * (b[:, 1] - u[:, 1]) - d[:, 1] * (b[:, 0] - u[:, 0])
    return ca * cb >= 0.0


@dataclass
class DomainGraph:
    """Reduced visibility graph of one domain's free region.

    Attributes
    ----------
    free : the free region (approximated on the permissive side)
    test : ``free`` grown by a few millimetres, prepared, for visibility tests
    nodes : (V, 2) reflex vertices, metres
    edges : (E, 2) int, the visible node pairs ``i < j``
    weights : (E,) their lengths, metres
    """

    free: shapely.Geometry
    test: shapely.Geometry
    nodes: np.ndarray
    prev: np.ndarray
    next: np.ndarray
    edges: np.ndarray = field(repr=False)
    weights: np.ndarray = field(repr=False)

    @classmethod
    def build(cls, domain: Domain, simplify_m: float | None = None, margin_m: float = 0.0) -> "DomainGraph":
        """The graph of :func:`free_region` ``(domain, simplify_m, margin_m)``."""
        free = free_region(domain, simplify_m, margin_m)
        xmin, ymin, xmax, ymax = free.bounds if not free.is_empty else (0, 0, 1, 1)
        eps = 1e-7 * max(1.0, math.hypot(xmax - xmin, ymax - ymin))
        test = free.buffer(eps)
        shapely.prepare(test)
        nodes, prev, nxt = _reflex_vertices(free)
        i = j = np.zeros(0, dtype=np.int64)
        if len(nodes) > 1:
            i, j = np.triu_indices(len(nodes), k=1)
            ok = _tangent(nodes[i], prev[i], nxt[i], nodes[j]) & _tangent(nodes[j], prev[j], nxt[j], nodes[i])
            i, j = i[ok], j[ok]
            ok = _visible(test, nodes[i], nodes[j])
            i, j = i[ok], j[ok]
        w = np.hypot(*(nodes[j] - nodes[i]).T) if len(i) else np.zeros(0)
        return cls(free, test, nodes, prev, nxt, np.column_stack([i, j]).astype(np.int64), w)

    def shortest_path(self, start, finish) -> tuple[float, np.ndarray]:
        """Shortest fence-respecting path between two points.

        Returns
        -------
        length : float, metres (``inf`` when the two points are not connected)
        path : array (m, 2), from ``start`` to ``finish`` through graph corners
        """
        a, b = np.asarray(start, dtype=float), np.asarray(finish, dtype=float)
        if _visible(self.test, a[None], b[None])[0]:
            return float(np.hypot(*(b - a))), np.vstack([a, b])
        from scipy.sparse import csr_matrix  # only for a path around fences, not at import
        from scipy.sparse.csgraph import dijkstra

        # Nodes 0..V-1 are the graph's, V the start and V + 1 the finish.
        V = len(self.nodes)
        ends = [np.zeros((0, 2), dtype=np.int64)]
        lengths = [np.zeros(0)]
        for name, p in ((V, a), (V + 1, b)):
            if V == 0:
                break
            P = np.broadcast_to(p, self.nodes.shape)
            idx = np.flatnonzero(_tangent(self.nodes, self.prev, self.next, P))
            idx = idx[_visible(self.test, P[idx], self.nodes[idx])]
            ends.append(np.column_stack([np.full(len(idx), name), idx]))
            lengths.append(np.hypot(*(self.nodes[idx] - p).T))
        e = np.vstack([self.edges, *ends])
        # csgraph may read a zero weight as "no edge": a floor keeps coincident corners joined.
        w = np.maximum(np.concatenate([self.weights, *lengths]), np.finfo(float).tiny)
        graph = csr_matrix((w, (e[:, 0], e[:, 1])), shape=(V + 2, V + 2))
        dist, pred = dijkstra(graph, directed=False, indices=V, return_predecessors=True)
        if not np.isfinite(dist[V + 1]):
            return math.inf, np.vstack([a, b])
        route = [V + 1]
        while route[-1] != V:
            route.append(int(pred[route[-1]]))
        inner = [self.nodes[k] for k in route[-2:0:-1]]
        return float(dist[V + 1]), np.vstack([a, *inner, b])


def _visible(test: shapely.Geometry, p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Whether each segment ``p[k] -> q[k]`` lies in the (grown) free region; (k,) bool."""
    if len(p) == 0:
        return np.zeros(0, dtype=bool)
    lines = shapely.linestrings(np.stack([p, q], axis=1))
    return shapely.covers(test, lines)


@dataclass
class Bound:
    """Shortest paths and the ATT lower bound of a scenario.

    Attributes
    ----------
    att_lower_bound_s : float, seconds
    shortest_m : (n,) shortest path length per platform, metres
    time_s : (n,) ``shortest_m / speed`` (in a flow ``/ (speed + |flow|)``; timed by the
        dynamics model, one straight leg of that length with its ramps), seconds
    paths : list of arrays (m_i, 2), the shortest paths (corners included)
    """

    ids: list[str]
    att_lower_bound_s: float
    shortest_m: np.ndarray
    time_s: np.ndarray
    paths: list[np.ndarray]

    def bends(self) -> list[int]:
        """Number of corners on each platform's shortest path."""
        return [len(p) - 2 for p in self.paths]

    def report(self, att_s: float | None = None) -> dict:
        """The plan's ``bound`` field: the bound, the gap of ``att_s`` to it, per platform."""
        out = {"att_lower_bound_s": self.att_lower_bound_s}
        if att_s is not None and math.isfinite(att_s):
            gap = att_s - self.att_lower_bound_s
            out["gap_s"] = gap
            out["gap_pct"] = 100.0 * gap / self.att_lower_bound_s if self.att_lower_bound_s > 0 else None
        out["per_platform"] = [{"id": i, "shortest_m": float(m), "time_s": float(t)}
                               for i, m, t in zip(self.ids, self.shortest_m, self.time_s)]
        return out


def lower_bound(scenario: Scenario, simplify_m: float | None = None, margin_m: float = 0.0) -> Bound:
    """The ATT lower bound of ``scenario`` and each platform's shortest path.

    Parameters
    ----------
    scenario : Scenario
    simplify_m, margin_m : see :func:`free_region`; with ``margin_m > 0`` the paths are
        strictly inside the fences and their lengths are *not* a bound (for seeding)

    Returns
    -------
    Bound
    """
    graphs = {name: DomainGraph.build(scenario.domains[name], simplify_m, margin_m)
              for name in {p.domain for p in scenario.platforms}}
    lengths, paths = [], []
    for p in scenario.platforms:
        length, path = graphs[p.domain].shortest_path(p.start, p.finish)
        lengths.append(length), paths.append(path)
    lengths = np.array(lengths)
    # In a flow no leg is faster over ground than speed + flow (a tailwind all the way).
    speeds = np.array([p.speed_mps for p in scenario.platforms])
    flows = peak_flows(scenario)
    times = lengths / (speeds + flows)
    # Timed by the dynamics model (still water and air): no route is quicker than one
    # straight leg of the shortest length, from rest (or moving) to a stop (or not):
    # corners only slow a vehicle down and a longer route only takes longer.
    for k, row in enumerate(platform_dynamics(scenario)):
        if row.any() and flows[k] == 0.0:
            u0 = speeds[k] if row[5] > 0.0 else 0.0
            u1 = speeds[k] if row[6] <= 0.0 else 0.0
            times[k] = leg_time_nb(u0, u1, float(lengths[k]), float(speeds[k]), row)
    return Bound([p.id for p in scenario.platforms], float(times.mean()), lengths, times, paths)
