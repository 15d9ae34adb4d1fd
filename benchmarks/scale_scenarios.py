"""Swarm scenarios of any size for the scaling benchmark (issue 10, "Swarms, not squads").

:func:`make_swarm` ``(n, seed)`` returns a scenario dict in the contract form of
``docs/scenario-format.md`` (local metres, no ``crs``): ``n`` platforms, half UAVs and
half USVs, cross a ``width x height`` sound from west to east.

Rules
-----
- **Area.**  ``width_m x height_m`` (default 40 x 30 km) for ``n <= 256``; above that
  both sides are scaled by ``sqrt(n / 256)`` (so the area per vehicle stays that of
  256), and the islands, rocks, coastline bumps, no-fly zones and the clear edge bands
  are scaled with them (same counts).
- **Layout first.**  One ``numpy.random.default_rng(seed)`` draws the coastline, the
  islands and the no-fly zones *before* anything about the vehicles, and without
  looking at ``n``: for the same seed (and the same area, i.e. every ``n <= 256``) the
  map is the same; only the fleet changes with ``n``.
- **Sea.**  Keep-in: the rectangle with three trapezoidal headlands on the south and
  three on the north coast (a simple polygon).  Keep-outs: ``islands`` star-shaped
  islands (7-11 vertices) plus ``islands // 6`` round rocks, each >= 300 m inside the
  coast and >= 400 m from every other island (so the free sea is connected and every
  USV has a route).  No island, rock, headland or no-fly zone enters the clear bands
  of width ``2 km * scale`` along the west and east edges, where starts and finishes are
  (wider when the start lattice needs it: lattice width + 400 m; this only happens for
  ``n > 256`` with the default area).
- **Air.**  Keep-in: the same rectangle; keep-outs: ``no_fly`` circular no-fly zones
  (radius 1.5-3 km * scale) in the middle, 1 km apart and 1 km from the edges.
- **Fleet.**  ``n // 2`` UAVs (ids ``A001``...: domain ``air``, 35-50 m/s, turn radius
  80-150 m, safety radius 50-100 m) and ``n - n // 2`` USVs (``S001``...: ``sea``,
  8-15 m/s, turn radius 50-150 m, safety radius 20-60 m).
- **Starts and finishes.**  Per domain, a lattice of columns in the west band (starts)
  and its mirror image in the east band (finishes).  Lattice spacing (row pitch and
  column distance) >= ``3 x`` the largest possible safety sum of the domain (3 x 200 =
  600 m for UAVs, 3 x 120 = 360 m for USVs), row pitch at most 1 km; a column holds as
  many rows as fit in the height minus 1.5 km * scale at each end, and as many columns
  as needed are used (column ``c`` shifted north by ``c * pitch / columns`` so no two
  points share a y), the lattice centred on the sound's middle.  Air and sea lattices are offset by half a pitch.  The finishes
  are the same set in both layouts (``crossing=``, below); only which vehicle goes where differs.
- **Crossing layouts** (``crossing=``).  Both keep the same starts, finishes as a set,
  fleet and map (the random draws are identical), and reversed order, so routes cross:

  - ``"mirror"`` (default): the k-th north-most start of a domain goes to the k-th
    south-most finish of the *whole domain*.  Every same-domain pair's routes
    intersect, all near the centre of the sound: one dense conflict knot whose
    colliding pairs grow faster than N (see *Difficulty*).
  - ``"local"``: per domain, the starts sorted north to south are cut into
    ``max(1, round(count / 6))`` blocks of y-adjacent starts of near-equal length
    (4-8 platforms when the domain has at least 4; :func:`local_blocks`), and within a
    block the k-th north-most start goes to the mirror of the block's k-th south-most
    start.  Routes cross only inside their block (a block's routes stay within its
    own y band, which no other block's routes enter), so the crossing points spread
    north to south over the sound, one small knot per block, and the conflicts grow
    about linearly in N.  With a domain of at most 8 platforms (N <= 16) this is the
    "mirror" layout.
- **Link ranges.**  For each domain pair ("air-air", "sea-sea", "air-sea"),
  ``communication_range_m`` is ``max(15 km, 1.15 x d_ends)``, where ``d_ends`` is the
  largest distance between two platforms of that pair at the start and at the finish,
  so the start and finish configurations always satisfy every link.  With
  ``link_rule="routes"`` (the default) the range is also at least ``1.10 x d_routes``,
  ``d_routes`` the largest distance of such a pair while every platform flies its
  *straight line* on the planner's schedule (seed eq. 14: everyone arrives together, so
  the fast UAVs wait at their starts while the slow USVs are far out at sea).  Without
  that, ``link_rule="ends"``, the mixed speeds make the scenarios structurally
  infeasible: on ``make_swarm(8, 1)`` the joint L-SHADE ends with 12 link failures
  (air-sea pairs ~35 km apart mid-route against a 15 km range).  With it, routes near
  the straight lines keep every link, and the link constraint bites mid-route only,
  on plans that detour by more than the ~10 % slack.  Ranges are rounded up to 100 m.
  The rule is the same for both crossing layouts; ``d_ends`` is too (same start and
  finish sets), ``d_routes`` differs with the pairing: for seed 1 and N = 32 / 64 / 128 /
  256 the air-sea range is 36.8 / 39.1 / 41.9 / 43.1 km with ``"mirror"`` and 38.5 /
  44.0 / 44.7 / 45.0 km with ``"local"`` (same-domain ranges within 0-4 km of each other).
- **Difficulty.**  With ``"mirror"`` the finishes mirror the starts through the centre
  of the sound, so every straight line passes near that centre: a deliberate pinch
  where every same-domain pair must cross (the reversed order makes each pair's routes
  intersect somewhere).  With ``"local"`` each block has its own small pinch at the
  middle of the sound, at the block's latitude.  Colliding pairs of the straight-line
  routes (3 waypoints on the line, flown on the eq. 14 schedule: all arrive together,
  departures ``max(T) - T_i``; a pair counts when it comes closer than its safety sum,
  ``Problem(scenario).evaluate(x, exact=True).pair_collision > 0``), besides crossing
  islands and no-fly zones; no link failures in either layout:

  ========  ======  ======  ======  ======  ======  ======
  N         8       16      32      64      128     256
  ========  ======  ======  ======  ======  ======  ======
  mirror    1       0       5       30      117     520       (seed 1)
  local     1       0       1       6       13      56        (seed 1)
  local     -       -       4/3     2/6     12/12   63/53     (seeds 2/3)
  ========  ======  ======  ======  ======  ======  ======

  ``"local"`` stays near 0.1 colliding pairs per platform up to N = 128 and reaches ~0.2
  at N = 256: all its collisions are between routes of one block, and they get likelier
  as the lattice gets denser (at N = 256 the 128 UAVs stand in 3 columns, 209 m apart in
  y, so a block's routes cross at shallower angles and stay close for longer).  It is
  still ~10x fewer than ``"mirror"`` at N = 256.
- **Waypoints.**  Every platform gets ``waypoints`` free waypoints (default 3).
- ``time_step_s`` is 5; there is no ``solver`` block (the planner's defaults apply).
- ``structural_break=True`` moves the north-most UAV's start to the north-east corner
  of the air keep-in (400 m in from both edges), after the link ranges are set: its
  start distance to other platforms then exceeds their link range, so no plan can be
  feasible (for tests of structural infeasibility).

Chokepoints: :func:`make_strait` ``(n, seed)`` is the crossing of issue 22's "Why": the same
40 x 30 km sound, but its keep-in has two headlands (from the south and the north coast
at ``x = W / 2``) that narrow it to an 8 km strait, 30 islands and 5 rocks (as above), one
no-fly circle of radius 1.5 km at the centre, right on the aircraft's straight lines; half
boats (12-18 m/s, 3 waypoints), half aircraft (20-30 m/s, 2 waypoints), safety radius
100 m, starts and finishes as above in reversed order (``crossing="mirror"``: everyone
crosses everyone, in the strait; ``"local"``: within blocks), link ranges 15 % above the
widest start or finish spread (at least 15 km).  ``tolerance=(delay_s, speed_pct)`` writes
the scenario's envelope (``(0, 0)``: the schedule as planned; None: the planner's default),
``altitude_layers_m=[...]`` puts the aircraft at altitude layers (:func:`with_layers`,
which also serves ``make_swarm``'s dicts).

Command line: ``python benchmarks/scale_scenarios.py 64 --seed 3 [--crossing local] [--layout strait]
[--tolerance 0,0] [--layers 60,90,120] -o /tmp/s64.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np
import shapely

#: Below this many platforms the area is ``width_m x height_m``; above, it grows as sqrt(n).
BASE_N = 256
#: Width of the island-free bands along the west and east edges (metres, at scale 1).
BAND_M = 2000.0
#: Distance of the first start column from the west edge (and of finishes from the east).
EDGE_M = 400.0
#: Clear distance kept from the north and south edges by the start lattice (at scale 1).
END_MARGIN_M = 1500.0
#: Largest row pitch of the start lattice.
MAX_PITCH_M = 1000.0
#: Lattice spacing as a multiple of the domain's largest possible safety sum.
SPACING_FACTOR = 3.0
#: Link range rule: factor on the largest start/finish distance, and a floor.
LINK_FACTOR = 1.15
LINK_FLOOR_M = 15000.0
#: Link range rule "routes": factor on the largest distance along straight-line routes.
ROUTE_LINK_FACTOR = 1.10

#: Platform parameter ranges per domain: speed (m/s), turn radius (m), safety radius (m).
FLEET = {
    "air": {"prefix": "A", "speed": (35.0, 50.0), "turn": (80.0, 150.0), "safety": (50.0, 100.0)},
    "sea": {"prefix": "S", "speed": (8.0, 15.0), "turn": (50.0, 150.0), "safety": (20.0, 60.0)},
}


def area_scale(n: int) -> float:
    """Side-length factor of the area: 1 up to :data:`BASE_N` platforms, ``sqrt(n / 256)`` above."""
    return 1.0 if n <= BASE_N else math.sqrt(n / BASE_N)


def _island(rng, center, radius) -> list[list[float]]:
    """A star-shaped island: 7-11 vertices at jittered angles and radii (metres)."""
    k = int(rng.integers(7, 12))
    ang = np.sort(rng.uniform(0, 2 * math.pi, k))
    # Distinct angles keep the star simple; a repeated draw is nudged apart.
    ang = ang + np.arange(k) * 1e-6
    rad = radius * rng.uniform(0.6, 1.0, k)
    pts = np.column_stack([center[0] + rad * np.cos(ang), center[1] + rad * np.sin(ang)])
    return np.round(pts, 1).tolist()


def _coast(rng, W: float, H: float, band: float, s: float) -> list[list[float]]:
    """Sea keep-in: the rectangle with three headlands on each of the south and north coasts."""
    lo, hi = band + 1000.0 * s, W - band - 1000.0 * s
    slots = np.linspace(lo, hi, 4)

    def bumps():
        out = []
        for a, b in zip(slots[:-1], slots[1:]):
            width = rng.uniform(0.35, 0.8) * (b - a)
            x0 = rng.uniform(a, b - width)
            depth = rng.uniform(800.0, 2500.0) * s
            top = 0.3 * width  # trapezoid: narrower at its tip
            out.append((x0, x0 + (width - top) / 2, x0 + (width + top) / 2, x0 + width, depth))
        return out

    south, north = bumps(), bumps()
    pts = [[0.0, 0.0]]
    for x0, x1, x2, x3, d in south:
        pts += [[x0, 0.0], [x1, d], [x2, d], [x3, 0.0]]
    pts += [[W, 0.0], [W, H]]
    for x0, x1, x2, x3, d in reversed(north):
        pts += [[x3, H], [x2, H - d], [x1, H - d], [x0, H]]
    pts.append([0.0, H])
    return [[round(x, 1), round(y, 1)] for x, y in pts]


def _islands(rng, sea: shapely.Polygon, W: float, H: float, band: float, s: float,
             count: int, rocks: int) -> list[dict]:
    """``count`` star islands then ``rocks`` round rocks, kept apart from each other and the coast."""
    inner = sea.buffer(-300.0 * s)
    middle = shapely.box(band, 0.0, W - band, H)
    out, taken = [], shapely.Polygon()
    for want, rock in ((count, False), (rocks, True)):
        placed, tries = 0, 0
        while placed < want and tries < 20000:
            tries += 1
            c = (float(rng.uniform(band, W - band)), float(rng.uniform(0.0, H)))
            r = float(rng.uniform(300.0, 1200.0)) * s
            if rock:
                r *= 0.5
                shape = {"type": "circle", "center": [round(c[0], 1), round(c[1], 1)], "radius": round(r, 1)}
                geom = shapely.Point(shape["center"]).buffer(shape["radius"])
            else:
                pts = _island(rng, c, r)
                geom = shapely.Polygon(pts)
                if not geom.is_valid:
                    continue
                shape = {"type": "polygon", "points": pts}
            if not (inner.contains(geom) and middle.contains(geom)) or geom.buffer(400.0 * s).intersects(taken):
                continue
            out.append(shape)
            taken = taken.union(geom)
            placed += 1
    return out


def _no_fly(rng, W: float, H: float, band: float, s: float, count: int) -> list[dict]:
    """``count`` circular no-fly zones in the middle, 1 km (scaled) from each other and the edges."""
    out: list[tuple[float, float, float]] = []
    tries = 0
    gap = 1000.0 * s
    while len(out) < count and tries < 5000:
        tries += 1
        r = float(rng.uniform(1500.0, 3000.0)) * s
        x_lo, x_hi, y_lo, y_hi = band + r + gap, W - band - r - gap, r + gap, H - r - gap
        if x_lo >= x_hi or y_lo >= y_hi:
            continue
        c = (float(rng.uniform(x_lo, x_hi)), float(rng.uniform(y_lo, y_hi)))
        if all(math.dist(c, (x, y)) > r + q + gap for x, y, q in out):
            out.append((round(c[0], 1), round(c[1], 1), round(r, 1)))
    return [{"type": "circle", "center": [x, y], "radius": q} for x, y, q in out]


def _lattice(count: int, spacing: float, H: float, s: float, y_offset: float) -> np.ndarray:
    """Start lattice of one domain: (count, 2) points, x measured from the west edge.

    Rows ``pitch`` apart (``spacing <= pitch <= MAX_PITCH_M``), columns ``spacing``
    apart, column ``c`` shifted north by ``c * pitch / columns``; centred on ``H / 2``.
    """
    if count == 0:
        return np.zeros((0, 2))
    span = H - 2.0 * END_MARGIN_M * s - spacing  # room for the shifts and the half-pitch offset
    per_col = int(span // spacing) + 1
    cols = math.ceil(count / per_col)
    rows = math.ceil(count / cols)
    pitch = spacing if rows == 1 else max(spacing, min(MAX_PITCH_M, span / (rows - 1)))
    pts = []
    for k in range(count):
        c, r = k % cols, k // cols
        pts.append((EDGE_M + c * spacing, r * pitch + c * pitch / cols))
    pts = np.array(pts)
    pts[:, 1] += H / 2.0 + y_offset - 0.5 * (pts[:, 1].min() + pts[:, 1].max())
    return pts


def _max_dist(a: np.ndarray, b: np.ndarray | None = None) -> float:
    """Largest distance between points of ``a`` and ``b`` (within ``a`` when ``b`` is None)."""
    b = a if b is None else b
    if len(a) == 0 or len(b) == 0:
        return 0.0
    d = np.hypot(a[:, None, 0] - b[None, :, 0], a[:, None, 1] - b[None, :, 1])
    return float(d.max())


#: Start/finish layouts of :func:`make_swarm` (see the module docstring).
CROSSINGS = ("mirror", "local")
#: Target block length of the "local" layout (platforms of one domain, adjacent in y).
LOCAL_BLOCK = 6

PAIRS = {"air-air": ("air", "air"), "sea-sea": ("sea", "sea"), "air-sea": ("air", "sea")}


def _hull(pts: np.ndarray) -> np.ndarray:
    """Vertices of the convex hull of ``pts`` (the farthest pair of two sets lies on their hulls)."""
    if len(pts) <= 8:
        return pts
    hull = shapely.MultiPoint(pts).convex_hull
    return np.asarray(hull.exterior.coords if hull.geom_type == "Polygon" else hull.coords)


def route_distances(starts: dict[str, np.ndarray], finishes: dict[str, np.ndarray],
                    speeds: dict[str, np.ndarray], samples: int = 400) -> dict[str, float]:
    """Largest distance per domain pair while every platform flies its straight line.

    Departures follow the planner's schedule (seed eq. 14: all arrive together; a
    platform waits at its start before departing).  Two platforms moving linearly are
    farthest apart at a breakpoint (a departure, the start or the end), so the
    distances are evaluated at every departure time (thinned to ``samples`` quantiles
    for large swarms).
    """
    travel = {d: np.hypot(*(finishes[d] - starts[d]).T) / speeds[d] for d in starts}
    t_end = max(float(t.max()) for t in travel.values() if len(t))
    dep = {d: t_end - travel[d] for d in starts}
    times = np.unique(np.concatenate([[0.0, t_end], *dep.values()]))
    if len(times) > samples:
        times = np.unique(np.quantile(times, np.linspace(0.0, 1.0, samples)))
    out = dict.fromkeys(PAIRS, 0.0)
    for t in times:
        pos = {}
        for d in starts:
            frac = np.clip((t - dep[d]) / np.maximum(travel[d], 1e-9), 0.0, 1.0)[:, None]
            pos[d] = _hull(starts[d] + frac * (finishes[d] - starts[d]))
        for key, (a, b) in PAIRS.items():
            out[key] = max(out[key], _max_dist(pos[a], pos[b]))
    return out


def link_ranges(starts: dict[str, np.ndarray], finishes: dict[str, np.ndarray],
                speeds: dict[str, np.ndarray] | None = None) -> dict[str, float]:
    """The link-range rule, per domain pair, rounded up to 100 m.

    ``max(15 km, 1.15 x d_ends)``, ``d_ends`` the largest distance at the start and at the
    finish; with ``speeds`` also ``>= 1.10 x d_routes``, the largest distance while every
    platform flies its straight line on the eq. 14 schedule (:func:`route_distances`).
    """
    routes = route_distances(starts, finishes, speeds) if speeds is not None else None
    out = {}
    for key, (a, b) in PAIRS.items():
        d = max(_max_dist(starts[a], starts[b]), _max_dist(finishes[a], finishes[b]))
        need = max(LINK_FLOOR_M, LINK_FACTOR * d)
        if routes is not None:
            need = max(need, ROUTE_LINK_FACTOR * routes[key])
        out[key] = float(math.ceil(need / 100.0) * 100.0)
    return out


def local_blocks(north_first: np.ndarray, size: int = LOCAL_BLOCK) -> list[np.ndarray]:
    """Split platform indices (ordered north to south by start) into blocks of y-adjacent starts.

    ``max(1, round(count / size))`` blocks of near-equal length (lengths differ by at most
    one), so blocks hold 4-8 platforms when a domain has at least 4 (fewer: one block).
    """
    count = len(north_first)
    return [b for b in np.array_split(north_first, max(1, round(count / size))) if len(b)]


def reversed_finishes(start: np.ndarray, W: float, crossing: str) -> tuple[np.ndarray, np.ndarray]:
    """Starts listed north to south and their finishes in reversed order: (k, 2) each.

    The finishes are the starts mirrored through ``x = W / 2``; the k-th north-most start
    goes to the k-th south-most finish of the whole set (``"mirror"``) or of its block of
    y-adjacent starts (``"local"``, :func:`local_blocks`).
    """
    finish = start.copy()
    finish[:, 0] = W - finish[:, 0]
    north_first = np.argsort(-start[:, 1], kind="stable")
    paired = np.empty_like(finish)
    if crossing == "mirror":
        south_first = np.argsort(finish[:, 1], kind="stable")
        paired[north_first] = finish[south_first]
    else:
        for block in local_blocks(north_first):
            paired[block] = finish[block[::-1]]
    return start[north_first], paired[north_first]


def make_swarm(n: int, seed: int, *, width_m: float = 40000.0, height_m: float = 30000.0, islands: int = 30,
               no_fly: int = 2, waypoints: int = 3, link_rule: str = "routes",
               structural_break: bool = False, crossing: str = "mirror") -> dict:
    """A west-to-east crossing scenario with ``n`` platforms (see the module docstring).

    Parameters
    ----------
    n : int >= 2, platforms (``n // 2`` UAVs, the rest USVs)
    seed : int, seed of the one ``numpy.random.default_rng`` that draws everything
    width_m, height_m : size of the sound for ``n <= 256``; above 256 platforms both are
        multiplied by ``sqrt(n / 256)``
    islands : star-shaped islands (``islands // 6`` round rocks come on top)
    no_fly : circular no-fly zones in the air
    waypoints : free waypoints per platform
    link_rule : "routes" (default) or "ends", see the module docstring
    structural_break : move one UAV's start so that its start distance to other
        platforms exceeds their link range (no feasible plan exists)
    crossing : "mirror" (default: every route of a domain crosses every other near the
        centre) or "local" (routes cross only within blocks of ~6 y-adjacent starts),
        see the module docstring

    Returns
    -------
    dict in the scenario contract form (local metres).
    """
    n = int(n)
    if n < 2:
        raise ValueError("make_swarm: n must be >= 2 (one UAV and one USV at least)")
    if crossing not in CROSSINGS:
        raise ValueError(f"make_swarm: crossing must be one of {CROSSINGS}, not {crossing!r}")
    s = area_scale(n)
    W, H = round(float(width_m) * s, 1), round(float(height_m) * s, 1)
    counts = {"air": n // 2, "sea": n - n // 2}
    # Start lattices first (no randomness): the west band must hold them.
    lattices = {}
    for dom, count in counts.items():
        spacing = SPACING_FACTOR * 2.0 * FLEET[dom]["safety"][1]
        offset = 0.0 if dom == "air" else 0.5 * min(spacing, MAX_PITCH_M)
        lattices[dom] = _lattice(count, spacing, H, s, offset)
    widest = max(float(p[:, 0].max()) for p in lattices.values() if len(p))
    band = max(BAND_M * s, widest + 400.0)
    rng = np.random.default_rng(seed)

    # -- the map: drawn first, independent of n (for the same area) --------------
    sea_in = _coast(rng, W, H, band, s)
    sea_poly = shapely.Polygon(sea_in)
    assert sea_poly.is_valid, "coastline is not a simple polygon"
    sea_out = _islands(rng, sea_poly, W, H, band, s, int(islands), int(islands) // 6)
    air_out = _no_fly(rng, W, H, band, s, int(no_fly))

    # -- the fleet -------------------------------------------------------------
    starts, finishes, params = {}, {}, {}
    for dom, count in counts.items():
        spec = FLEET[dom]
        start = lattices[dom]
        # Finishes: the mirror image; the k-th north-most start goes to the k-th south-most finish
        # (of the whole domain, "mirror"; of its block of y-adjacent starts, "local").
        starts[dom], finishes[dom] = reversed_finishes(start, W, crossing)
        params[dom] = {
            "speed": rng.uniform(*spec["speed"], count),
            "turn": rng.uniform(*spec["turn"], count),
            "safety": rng.uniform(*spec["safety"], count),
        }
    for dom in counts:
        starts[dom] = np.round(starts[dom], 1)
        finishes[dom] = np.round(finishes[dom], 1)
    if link_rule not in ("routes", "ends"):
        raise ValueError(f"make_swarm: link_rule must be 'routes' or 'ends', not {link_rule!r}")
    speeds = {d: np.round(params[d]["speed"], 2) for d in counts} if link_rule == "routes" else None
    ranges = link_ranges(starts, finishes, speeds)

    if structural_break:
        if counts["air"] == 0:
            raise ValueError("make_swarm: structural_break needs a UAV")
        starts["air"][0] = (W - EDGE_M, H - EDGE_M)  # the north-most UAV, to the far corner

    platforms = []
    for dom, count in counts.items():
        spec, par = FLEET[dom], params[dom]
        for k in range(count):
            platforms.append({
                "id": f"{spec['prefix']}{k + 1:03d}", "domain": dom,
                "start": starts[dom][k].tolist(), "finish": finishes[dom][k].tolist(),
                "speed_mps": round(float(par["speed"][k]), 2),
                "min_turn_radius_m": round(float(par["turn"][k]), 1),
                "safety_radius_m": round(float(par["safety"][k]), 1),
                "waypoints": int(waypoints),
            })

    order = f" within blocks of ~{LOCAL_BLOCK} y-adjacent vehicles" if crossing == "local" else ""
    note = " (structural break: A001 starts in the north-east corner)" if structural_break else ""
    return {
        "name": (f"swarm-{n}-seed{seed}" + ("-local" if crossing == "local" else "")
                 + ("-broken" if structural_break else "")),
        "description": (f"Synthetic swarm (benchmarks/scale_scenarios.py): {counts['air']} UAVs and "
                        f"{counts['sea']} USVs cross a {W / 1000:.1f} x {H / 1000:.1f} km sound west to east in "
                        f"reversed order{order}; {len(sea_out)} islands and rocks, {len(air_out)} no-fly "
                        f"zones{note}."),
        "time_step_s": 5.0,
        "domains": {
            "air": {"altitude_m": 400.0,
                    "keep_in": {"type": "polygon", "points": [[0.0, 0.0], [W, 0.0], [W, H], [0.0, H]]},
                    "keep_out": air_out},
            "sea": {"keep_in": {"type": "polygon", "points": sea_in}, "keep_out": sea_out},
        },
        "communication_range_m": ranges,
        "platforms": platforms,
    }


#: The strait layout (:func:`make_strait`): fleet parameter ranges per domain, speed (m/s),
#: turn radius (m), safety radius (m), waypoints; the issue-22 crossing as a new user tried it.
STRAIT_FLEET = {
    "air": {"prefix": "A", "speed": (20.0, 30.0), "turn": (80.0, 150.0), "safety": (100.0, 100.0), "waypoints": 2},
    "sea": {"prefix": "S", "speed": (12.0, 18.0), "turn": (50.0, 150.0), "safety": (100.0, 100.0), "waypoints": 3},
}
#: Width of the strait's gap between its two headlands, and the no-fly circle's radius (metres, at scale 1).
STRAIT_GAP_M = 8000.0
STRAIT_NO_FLY_M = 1500.0


def _headlands(W: float, H: float, gap: float, s: float) -> list[list[float]]:
    """Sea keep-in of the strait: the rectangle with one trapezoidal headland from the south
    and one from the north coast, meeting ``x = W / 2`` and leaving ``gap`` metres between
    their tips (a simple polygon)."""
    depth = 0.5 * (H - gap)
    base, tip = 6000.0 * s, 2000.0 * s  # widths at the coast and at the tip
    c = W / 2.0
    pts = [[0.0, 0.0], [c - base / 2, 0.0], [c - tip / 2, depth], [c + tip / 2, depth], [c + base / 2, 0.0],
           [W, 0.0], [W, H], [c + base / 2, H], [c + tip / 2, H - depth], [c - tip / 2, H - depth],
           [c - base / 2, H], [0.0, H]]
    return [[round(x, 1), round(y, 1)] for x, y in pts]


def make_strait(n: int, seed: int, *, crossing: str = "mirror", tolerance: tuple[float, float] | None = None,
                altitude_layers_m: list[float] | None = None, width_m: float = 40000.0, height_m: float = 30000.0,
                islands: int = 30) -> dict:
    """A crossing through a strait (issue 22's "Why"): ``n`` platforms cross a sound whose
    two headlands narrow it to :data:`STRAIT_GAP_M`, among ``islands`` islands, with a
    no-fly circle (radius :data:`STRAIT_NO_FLY_M`) on the aircraft's straight lines.

    Half boats (12-18 m/s, 3 waypoints), half aircraft (20-30 m/s, 2 waypoints), safety
    radius 100 m (:data:`STRAIT_FLEET`); starts on a lattice in the west band, finishes
    mirrored in the east band in reversed order (``crossing``: "mirror", everyone crosses
    everyone, or "local", crossings within blocks of ~6; :func:`reversed_finishes`); link
    ranges 15 % above the widest start or finish spread (at least 15 km,
    :func:`link_ranges` without routes).  Above 256 platforms the area grows as in
    :func:`make_swarm` (``sqrt(n / 256)``), with the gap, headlands, islands and no-fly
    circle.  One ``numpy.random.default_rng(seed)`` draws the islands first, then the fleet.

    Parameters
    ----------
    n : int >= 2
    seed : int
    crossing : "mirror" or "local"
    tolerance : (delay_s, speed_pct) written as the scenario's ``tolerance`` block;
        None writes none (the planner's default envelope applies); (0, 0) is the schedule
        as planned
    altitude_layers_m : the aircraft's altitude layers, metres (:func:`with_layers`); None:
        one altitude
    width_m, height_m : the sound's size up to 256 platforms, metres
    islands : star-shaped islands (``islands // 6`` round rocks come on top)

    Returns
    -------
    dict in the scenario contract form (local metres).
    """
    n = int(n)
    if n < 2:
        raise ValueError("make_strait: n must be >= 2 (one aircraft and one boat at least)")
    if crossing not in CROSSINGS:
        raise ValueError(f"make_strait: crossing must be one of {CROSSINGS}, not {crossing!r}")
    s = area_scale(n)
    W, H = round(float(width_m) * s, 1), round(float(height_m) * s, 1)
    counts = {"air": n // 2, "sea": n - n // 2}
    lattices = {}
    for dom, count in counts.items():
        spacing = SPACING_FACTOR * 2.0 * STRAIT_FLEET[dom]["safety"][1]
        offset = 0.0 if dom == "air" else 0.5 * min(spacing, MAX_PITCH_M)
        lattices[dom] = _lattice(count, spacing, H, s, offset)
    widest = max(float(p[:, 0].max()) for p in lattices.values() if len(p))
    band = max(BAND_M * s, widest + 400.0)
    rng = np.random.default_rng(seed)
    sea_in = _headlands(W, H, STRAIT_GAP_M * s, s)
    sea_out = _islands(rng, shapely.Polygon(sea_in), W, H, band, s, int(islands), int(islands) // 6)
    air_out = [{"type": "circle", "center": [round(W / 2, 1), round(H / 2, 1)], "radius": STRAIT_NO_FLY_M * s}]
    starts, finishes, params = {}, {}, {}
    for dom, count in counts.items():
        spec = STRAIT_FLEET[dom]
        start, finish = reversed_finishes(lattices[dom], W, crossing)
        starts[dom], finishes[dom] = np.round(start, 1), np.round(finish, 1)
        params[dom] = {key: rng.uniform(*spec[key], count) for key in ("speed", "turn", "safety")}
    ranges = link_ranges(starts, finishes)
    platforms = []
    for dom, count in counts.items():
        spec, par = STRAIT_FLEET[dom], params[dom]
        for k in range(count):
            platforms.append({
                "id": f"{spec['prefix']}{k + 1:03d}", "domain": dom,
                "start": starts[dom][k].tolist(), "finish": finishes[dom][k].tolist(),
                "speed_mps": round(float(par["speed"][k]), 2),
                "min_turn_radius_m": round(float(par["turn"][k]), 1),
                "safety_radius_m": round(float(par["safety"][k]), 1),
                "waypoints": spec["waypoints"],
            })
    air = {"altitude_m": 120.0,
           "keep_in": {"type": "polygon", "points": [[0.0, 0.0], [W, 0.0], [W, H], [0.0, H]]}, "keep_out": air_out}
    out = {
        "name": f"strait-{n}-seed{seed}" + ("-local" if crossing == "local" else ""),
        "description": (f"Synthetic strait (benchmarks/scale_scenarios.py): {counts['air']} UAVs and "
                        f"{counts['sea']} USVs cross a {W / 1000:.1f} x {H / 1000:.1f} km sound narrowed by two "
                        f"headlands to {STRAIT_GAP_M * s / 1000:.1f} km, {len(sea_out)} islands and rocks, "
                        f"a no-fly circle on the aircraft's straight lines, reversed order"
                        + (" within blocks" if crossing == "local" else "") + "."),
        "time_step_s": 5.0,
        "domains": {"air": air, "sea": {"keep_in": {"type": "polygon", "points": sea_in}, "keep_out": sea_out}},
        "communication_range_m": ranges,
        "platforms": platforms,
    }
    if tolerance is not None:
        out["tolerance"] = {"delay_s": float(tolerance[0]), "speed_pct": float(tolerance[1])}
    return with_layers(out, altitude_layers_m)


def with_layers(data: dict, altitude_layers_m: list[float] | None) -> dict:
    """``data`` (a scenario dict, changed in place and returned) with its aircraft at
    altitude layers: the air domain's ``altitude_layers_m``, sorted, in place of its one
    ``altitude_m``, and ``vertical_separation_m`` the smallest step between neighbouring
    layers (so that every two layers count as separated; 30 m for a single layer).
    None leaves ``data`` as it is."""
    if altitude_layers_m is None:
        return data
    alts = sorted(float(a) for a in altitude_layers_m)
    air = data["domains"]["air"]
    air.pop("altitude_m", None)
    air["altitude_layers_m"] = alts
    air["vertical_separation_m"] = min((b - a for a, b in zip(alts, alts[1:])), default=30.0)
    return data


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description="Write one swarm scenario (see the module docstring).")
    ap.add_argument("n", type=int, help="number of platforms (half UAVs, half USVs)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--islands", type=int, default=30)
    ap.add_argument("--no-fly", type=int, default=2)
    ap.add_argument("--waypoints", type=int, default=3)
    ap.add_argument("--link-rule", choices=("routes", "ends"), default="routes")
    ap.add_argument("--structural-break", action="store_true")
    ap.add_argument("--crossing", choices=CROSSINGS, default="mirror",
                    help="start/finish layout: 'mirror' (one central knot) or 'local' (crossings within blocks)")
    ap.add_argument("--layout", choices=("swarm", "strait"), default="swarm",
                    help="'swarm' (make_swarm, default) or 'strait' (make_strait: headlands, a no-fly circle on the "
                         "lines; --islands and --crossing apply, the other options do not)")
    ap.add_argument("--tolerance", help="strait only: the envelope DELAY_S,SPEED_PCT written into the scenario")
    ap.add_argument("--layers", help="the aircraft's altitude layers A1,A2,... in metres (with_layers)")
    ap.add_argument("-o", "--output", type=Path, help="output file (default: standard output)")
    a = ap.parse_args(argv)
    if a.layout == "strait":
        tol = None if a.tolerance is None else tuple(float(v) for v in a.tolerance.split(","))
        data = make_strait(a.n, a.seed, crossing=a.crossing, tolerance=tol, islands=a.islands)
    else:
        data = make_swarm(a.n, a.seed, islands=a.islands, no_fly=a.no_fly, waypoints=a.waypoints,
                          link_rule=a.link_rule, structural_break=a.structural_break, crossing=a.crossing)
    if a.layers:
        with_layers(data, [float(v) for v in a.layers.split(",")])
    text = json.dumps(data, indent=1) + "\n"
    if a.output is None:
        sys.stdout.write(text)
    else:
        a.output.write_text(text, encoding="utf-8")
        print(f"wrote {a.output}: {len(data['platforms'])} platforms, "
              f"{len(data['domains']['sea']['keep_out'])} sea keep-outs, "
              f"{len(data['domains']['air']['keep_out'])} no-fly zones, links {data['communication_range_m']}",
              file=sys.stderr)


if __name__ == "__main__":
    main()
