"""What every report picture needs, read once from a checked mission.

The report draws a :class:`~swarmplan.mission.Mission`: the plan as the check found it
(paths, schedule, limits, verdict and failures), never the plan file's stated fields;
the plan file gives only the search's history and settings (Fig. 6).

Motion is sampled here once (positions and pair distances over the mission time)
and shared by the distance figures, the GIF and the HTML viewer, so they agree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from swarmplan.fences import INNER, circle_polygon
from swarmplan.geometry import segment_distance
from swarmplan.timeline import positions_at, positions_passing

#: Sampling step of the distance curves, seconds (bounded by the limits below).
TIME_STEP_S = 1.0
MIN_SAMPLES = 501
MAX_SAMPLES = 5001
#: Values per array when the envelope band measures pieces of two paths at many times.
_BAND_BLOCK = 1_000_000

CONSTRAINTS = ("geofence", "turning", "collision", "communication")

#: Fences whose ``name`` starts with this came from a chart file (land, hazards); the
#: figures draw them as land, not as plain keep-outs (set by ``swarmplan.io.resolve``).
CHART_PREFIX = "chart:"


def is_chart_fence(fence: dict | None) -> bool:
    """True for a fence read from a chart file (see :data:`CHART_PREFIX`)."""
    return bool(fence) and str(fence.get("name") or "").startswith(CHART_PREFIX)


def fence_outline(fence: dict, n_circle: int = 120) -> np.ndarray | None:
    """Closed outline of a fence, metres; a circle's of ``n_circle`` vertices on it
    (a multiple of 4, :func:`swarmplan.fences.circle_polygon`).

    Returns
    -------
    array (n, 2), first point repeated at the end; None for an unknown shape.
    """
    if fence.get("type") == "circle":
        return np.asarray(circle_polygon(fence["center"], float(fence["radius"]), INNER, n_circle).exterior.coords)
    if "points" in fence:
        pts = np.asarray(fence["points"], dtype=float)
        return np.vstack([pts, pts[:1]])
    return None


class MapFrame:
    """How map coordinates are shown: local km, or the scenario's own CRS.

    A geographic scenario (``geo`` block with ``crs`` and ``local_crs``) is drawn in
    its source CRS: longitude/latitude in degrees for a geographic CRS (with the
    aspect ratio that keeps metres square), easting/northing in km for a projected
    one.  A local-plane scenario is drawn in km of its own x/y.

    Parameters
    ----------
    geo : dict or None
        ``{"crs": <source CRS>, "local_crs": <PROJ string>}`` or None.
    """

    def __init__(self, geo: dict | None):
        self.geo = geo if geo and geo.get("crs") and geo.get("local_crs") else None
        self.kind = "local"
        self.crs_name = ""
        if self.geo is not None:
            import pyproj

            crs = pyproj.CRS.from_user_input(self.geo["crs"])
            self.kind = "lonlat" if crs.is_geographic else "projected"
            self.crs_name = crs.to_string() if crs.to_epsg() is None else f"EPSG:{crs.to_epsg()}"

    @property
    def geographic(self) -> bool:
        """True when the map is drawn in the scenario's own CRS."""
        return self.geo is not None

    def to_map(self, xy) -> np.ndarray:
        """Local-plane metres to map coordinates.

        Parameters
        ----------
        xy : array (..., 2), metres

        Returns
        -------
        array (..., 2): metres (local), degrees lon/lat, or source-CRS units.
        """
        xy = np.asarray(xy, dtype=float)
        if self.geo is None:
            return xy.copy()
        from swarmplan.io.geo import transform_xy

        flat = transform_xy(xy.reshape(-1, 2), self.geo["local_crs"], self.geo["crs"])
        return flat.reshape(xy.shape)

    def aspect(self, centre_map_y: float) -> float:
        """Data aspect ratio (y unit over x unit on screen) that keeps metres square."""
        if self.kind == "lonlat":
            return 1.0 / math.cos(math.radians(centre_map_y))
        return 1.0

    def offset_m(self, xy_map, dx_m: float, dy_m: float) -> np.ndarray:
        """A map point moved by metres east and north (for label offsets), map units."""
        if self.kind != "lonlat":
            return np.asarray(xy_map, dtype=float) + [dx_m, dy_m]
        lat = np.radians(np.asarray(xy_map, dtype=float)[..., 1])
        deg = 1.0 / 111_320.0
        return np.asarray(xy_map, dtype=float) + np.stack(
            [dx_m * deg / np.cos(lat), np.full_like(lat, dy_m * deg)], axis=-1)

    def labels(self) -> tuple[str, str]:
        """Axis titles (x, y)."""
        if self.kind == "lonlat":
            return f"longitude ({self.crs_name})", f"latitude ({self.crs_name})"
        if self.kind == "projected":
            return f"easting (km, {self.crs_name})", f"northing (km, {self.crs_name})"
        return "x east (km)", "y north (km)"

    def formatters(self):
        """Tick formatters (x, y) that print the ticks' true values."""
        from .style import TrueValueFormatter

        if self.kind == "lonlat":
            return TrueValueFormatter(hemispheres=("E", "W")), TrueValueFormatter(hemispheres=("N", "S"))
        return TrueValueFormatter(scale=1e-3), TrueValueFormatter(scale=1e-3)

    def scale(self) -> float:
        """Factor from map units to the printed unit (km for metre maps, 1 for degrees)."""
        return 1.0 if self.kind == "lonlat" else 1e-3

    def describe(self, xy_map) -> str:
        """A map point as text in the printed units (hover texts)."""
        x, y = (float(v) for v in xy_map)
        if self.kind == "lonlat":
            return f"{abs(y):.5f}\N{DEGREE SIGN}{'N' if y >= 0 else 'S'}, {abs(x):.5f}\N{DEGREE SIGN}{'E' if x >= 0 else 'W'}"
        return f"({x * 1e-3:.2f}, {y * 1e-3:.2f}) km"


@dataclass
class Violation:
    """Where one failed check of the plan happens.

    Attributes
    ----------
    constraint : str
        ``geofence``, ``turning``, ``collision`` or ``communication``.
    platforms : list of str
        The platform (or the pair) concerned.
    points_m : array (k, 2), metres
        Where it happens: the worst point of a fence violation, the waypoint of a
        tight turn, both platforms' positions for a pair failure.
    time_s : float or None
        When it happens (pair failures).
    value_m : float or None
        The distance of a pair failure, metres.
    message : str
    """

    constraint: str
    platforms: list[str]
    points_m: np.ndarray
    time_s: float | None = None
    value_m: float | None = None
    message: str = ""
    #: Its place in the plan's failures (``violation:<index>`` in the figures).
    index: int = -1


@dataclass
class PlatformView:
    """One platform of the plan, as the report draws it.

    Attributes
    ----------
    path : array (n_points, 2), metres
        Start, free waypoints, finish.
    flown_path : array (m, 2), metres, or None
        Densely sampled flown path with turn arcs, when the plan carries one.
    """

    id: str
    domain: str
    speed_mps: float
    departure_s: float
    arrival_s: float
    path: np.ndarray
    flown_path: np.ndarray | None = None
    length_m: float = float("nan")
    travel_time_s: float = float("nan")
    constraints: dict = field(default_factory=dict)
    #: ``"surface"`` or ``"air"``: how the platform is drawn (its domain's ``kind``).
    kind: str = "air"
    #: True when the plan was checked and scheduled on the flown paths (flyable mode).
    flies_arcs: bool = True
    #: Metres above ground of an aircraft flying at an altitude layer (None otherwise).
    layer_m: float | None = None

    #: In a flow: when it passes each point of ``motion_path`` (seconds); None: constant speed.
    passing_s: np.ndarray | None = None
    #: The steady flow it moves in, ``(east, north)`` m/s.
    flow_mps: tuple = (0.0, 0.0)
    #: In a flow: ``(fast, slow)``, its pace inside the envelope relative to the plan.
    envelope_pace: tuple | None = None

    def positions(self, times) -> np.ndarray:
        """(len(times), 2) metres: where it is at these times (waits before, stays after)."""
        if self.passing_s is not None:
            return positions_passing(self.motion_path, self.passing_s, times)
        return positions_at(self.motion_path, self.speed_mps, self.departure_s, times)

    def label(self, kind_label: str) -> str:
        """``U1 (UAV)``, or ``U1 (UAV, 90 m)`` for an aircraft at an altitude layer."""
        return f"{self.id} ({kind_label})" if self.layer_m is None else f"{self.id} ({kind_label}, {self.layer_m:g} m)"

    @property
    def motion_path(self) -> np.ndarray:
        """The polyline the platform moves along, the one the plan was checked on: the
        flown path in flyable mode (when known), else the planned polyline."""
        return self.flown_path if self.flown_path is not None and self.flies_arcs else self.path

    @property
    def status(self) -> str:
        """``"ok"`` when every known constraint holds, else the failed names."""
        failed = [c for c, ok in self.constraints.items() if ok is False]
        return "ok" if not failed else "failed: " + ", ".join(failed)


@dataclass
class PairView:
    """One pair of platforms with its limits.

    Attributes
    ----------
    i, j : int
        Indices into ``ReportData.platforms``.
    category : (str, str)
        The two domains, ordered as the scenario lists its domains.
    safe_distance_m : float or None
        Minimum allowed distance (same-domain pairs only), metres.
    range_m : float or None
        Maximum allowed distance (link range), metres; None when no link is needed.
    """

    i: int
    j: int
    category: tuple[str, str]
    safe_distance_m: float | None
    range_m: float | None
    #: Metres between the pair's altitudes where it is checked in 3-D (altitude layers):
    #: ``safe_distance_m`` and ``range_m`` are then horizontal, ``link_range_m`` the 3-D range.
    vertical_m: float = 0.0
    link_range_m: float | None = None

    @property
    def same_domain(self) -> bool:
        return self.category[0] == self.category[1]


@dataclass
class ReportData:
    """Everything the figures draw.

    Attributes
    ----------
    times : array (n_times,), seconds
        Sample times from 0 to the mission time.
    positions : array (n_platforms, n_times, 2), metres
    distances : array (n_pairs, n_times), metres
        Distance of each pair in ``pairs`` at each time.
    """

    scenario: dict
    plan: dict
    mission: object  # swarmplan.mission.Mission: what is drawn
    domains: list[str]
    platforms: list[PlatformView]
    pairs: list[PairView]
    times: np.ndarray
    positions: np.ndarray
    distances: np.ndarray
    #: Domain name -> ``"surface"`` or ``"air"`` (the figures style by kind, not by name).
    kinds: dict[str, str] = field(default_factory=dict)
    #: How map coordinates are shown (local km, or the scenario's own CRS).
    frame: MapFrame = field(default_factory=lambda: MapFrame(None))
    #: Where each failed check happens (empty for a feasible plan).
    violations: list[Violation] = field(default_factory=list)
    _map_positions: np.ndarray | None = field(default=None, repr=False)

    @property
    def name(self) -> str:
        """The scenario's name, as every figure title shows it."""
        return str(self.mission.name or "scenario")

    @property
    def feasible(self) -> bool:
        """The verdict of the check (never the plan file's flag)."""
        return bool(self.mission.feasible)

    @property
    def map_positions(self) -> np.ndarray:
        """``positions`` in map coordinates, array (n_platforms, n_times, 2) (computed once)."""
        if self._map_positions is None:
            self._map_positions = self.frame.to_map(self.positions)
        return self._map_positions

    def kind(self, domain: str) -> str:
        """``"surface"`` or ``"air"``: the domain's ``kind``."""
        return self.kinds[domain]

    def kind_pair(self, category: tuple[str, str]) -> tuple[str, str]:
        """A pair category (two domain names) as the two domains' kinds."""
        return self.kind(category[0]), self.kind(category[1])

    def domain_tag(self, domain: str) -> str:
        """`` (name)`` when another domain has the same kind (labels come from the kind), else ``""``."""
        return f" ({domain})" if sum(self.kind(d) == self.kind(domain) for d in self.domains) > 1 else ""

    def category_tag(self, category: tuple[str, str]) -> str:
        """`` (a-b)`` when another pair category has the same kinds, else ``""``."""
        same = sum(self.kind_pair(c) == self.kind_pair(category) for c in self.categories())
        return f" ({'-'.join(category)})" if same > 1 else ""

    @property
    def ids(self) -> list[str]:
        return [p.id for p in self.platforms]

    @property
    def mission_time_s(self) -> float:
        return float(self.times[-1])

    def domain_platforms(self, domain: str) -> list[PlatformView]:
        return [p for p in self.platforms if p.domain == domain]

    def categories(self) -> list[tuple[str, str]]:
        """Pair categories present, in scenario domain order (air-air, sea-sea, air-sea)."""
        cats = {p.category for p in self.pairs}
        same = [(d, d) for d in self.domains if (d, d) in cats]
        cross = sorted((c for c in cats if c[0] != c[1]),
                       key=lambda c: (self.domains.index(c[0]), self.domains.index(c[1])))
        return same + cross

    def min_distance(self, domain: str) -> tuple[np.ndarray, list[float]] | None:
        """Smallest distance between two platforms of one domain over time (Fig. 8).

        Returns
        -------
        (curve, safe) : array (n_times,) metres, and the sorted distinct safe
        distances of that domain's pairs (metres); None when the domain has
        fewer than two platforms.
        """
        # Pairs that need a separation (aircraft at layers far enough apart need none).
        rows = [k for k, p in enumerate(self.pairs)
                if p.category == (domain, domain) and p.safe_distance_m is not None]
        if not rows:
            return None
        safe = sorted({self.pairs[k].safe_distance_m for k in rows})
        return self.distances[rows].min(axis=0), safe

    def max_distance(self, category: tuple[str, str]) -> tuple[np.ndarray, list[float]] | None:
        """Largest distance over the pairs of a category that need a link (Fig. 9).

        Returns
        -------
        (curve, ranges) : array (n_times,) metres, and the sorted distinct link
        ranges (metres); None when no pair of that category needs a link.
        """
        rows = [k for k, p in enumerate(self.pairs) if p.category == category and p.range_m is not None]
        if not rows:
            return None
        # In 3-D (the links' distance with altitude layers; the plane's without).
        ranges = sorted({self.pairs[k].link_range_m or self.pairs[k].range_m for k in rows})
        vertical = np.array([self.pairs[k].vertical_m for k in rows])[:, None]
        return np.hypot(self.distances[rows], vertical).max(axis=0), ranges

    @property
    def envelope(self) -> tuple[float, float]:
        """The execution envelope of the check, ``(delay_s, speed_pct)``."""
        return tuple(self.mission.tolerance)

    def min_band(self, domain: str) -> tuple[np.ndarray, np.ndarray] | None:
        """Where :meth:`min_distance`'s curve can be over every timing of the execution
        envelope (Fig. 8): at each time, ``lo <= min over pairs <= hi`` whatever each
        vehicle's delay and speed factor inside the envelope.

        Returns
        -------
        (lo, hi) : arrays (n_times,) metres; None without an envelope or without pairs.
        """
        rows = [k for k, p in enumerate(self.pairs)
                if p.category == (domain, domain) and p.safe_distance_m is not None]
        return self._band(rows, "min")

    def max_band(self, category: tuple[str, str]) -> tuple[np.ndarray, np.ndarray] | None:
        """Where :meth:`max_distance`'s curve can be over every timing of the execution
        envelope (Fig. 9; in 3-D for pairs at altitude layers), as :meth:`min_band`."""
        rows = [k for k, p in enumerate(self.pairs) if p.category == category and p.range_m is not None]
        return self._band(rows, "max")

    def _band(self, rows: list[int], which: str) -> tuple[np.ndarray, np.ndarray] | None:
        delay, pct = self.envelope
        if not rows or (delay, pct) == (0.0, 0.0):
            return None
        stretch = [_Stretch(p, self.times, delay, pct / 100.0) for p in self.platforms]
        rows = np.asarray(rows)
        n_t = len(self.times)
        blocks = [rows[k:k + max(1, _BAND_BLOCK // n_t)] for k in range(0, len(rows), max(1, _BAND_BLOCK // n_t))]

        def nominal_and_spread(block):
            """(rows, n_times) nominal distance (3-D for Fig. 9) and summed widths, metres."""
            dz = np.array([self.pairs[k].vertical_m for k in block])[:, None] if which == "max" else 0.0
            spread = np.array([stretch[self.pairs[k].i].width + stretch[self.pairs[k].j].width for k in block])
            return np.hypot(self.distances[block], dz), spread

        # A vehicle is within ``width`` (arc length) of its nominal point, so a pair's band
        # lies within the sum of its two widths of its nominal distance; a pair whose
        # nearest possible value is beyond the nominal extreme pair's farthest cannot set
        # either end of the band at that time (exact pruning, no sampling; the extreme pair
        # itself always stays).
        sign = 1.0 if which == "min" else -1.0
        best = np.full(n_t, np.inf)  # sign * the extreme nominal distance, per time
        reach = np.zeros(n_t)
        for block in blocks:
            nominal, spread = nominal_and_spread(block)
            k = np.argmin(sign * nominal, axis=0)
            cand = sign * nominal[k, np.arange(n_t)]
            better = cand < best
            best[better] = cand[better]
            reach[better] = (nominal + sign * spread)[k, np.arange(n_t)][better]
        near = []
        for block in blocks:
            nominal, spread = nominal_and_spread(block)
            near += block[(sign * (nominal - sign * spread) <= sign * reach).any(axis=1)].tolist()
        lo = np.full(n_t, np.inf if which == "min" else -np.inf)
        hi = lo.copy()
        for r in near:
            p = self.pairs[r]
            a, b = stretch[p.i], stretch[p.j]
            d_lo, d_hi = a.closest(b), a.farthest(b)
            if which == "max":
                d_lo, d_hi = np.hypot(d_lo, p.vertical_m), np.hypot(d_hi, p.vertical_m)
            agg = np.minimum if which == "min" else np.maximum
            lo, hi = agg(lo, d_lo), agg(hi, d_hi)
        return lo, hi

    def link_state(self, k: int, near_limit: float) -> list[tuple[int, int, bool]]:
        """Links to draw at time index ``k``.

        Parameters
        ----------
        k : int
            Index into ``times``.
        near_limit : float
            Fraction of the link range above which a link counts as near its limit.

        Returns
        -------
        list of (i, j, near) for every pair that needs a link.
        """
        # In 3-D where the pair is checked so (altitude layers): its distance and its range.
        return [(p.i, p.j, bool(math.hypot(self.distances[n, k], p.vertical_m) >
                                near_limit * (p.link_range_m if p.vertical_m > 0.0 else p.range_m)))
                for n, p in enumerate(self.pairs) if p.range_m is not None]


class _Stretch:
    """The stretch of a vehicle's path it can occupy at each time under an execution
    envelope: departing 0 to ``delay`` s late at a speed factor within ``1 +- spread``,
    it has covered between ``v (1 - spread) (t - dep - delay)`` and ``v (1 + spread)
    (t - dep)`` metres of its path (clipped to the path), and every length between
    (constraints.py bounds positions the same way).  Held as each segment of the path
    clipped to that interval: (n_times, K) ends, ``valid`` where the clip is not empty."""

    def __init__(self, p: PlatformView, times: np.ndarray, delay: float, spread: float):
        path = np.asarray(p.motion_path, dtype=float).reshape(-1, 2)
        path = np.vstack([path, path[-1:]]) if len(path) < 2 else path  # a vehicle that stays: one piece
        if p.passing_s is not None and len(p.passing_s) == len(path):
            # In a flow, on the planned time coordinate (seconds after departure, in which
            # the vehicle moves at unit pace): inside the envelope its pace lies within
            # ``1 / fast`` and ``1 / slow`` of the plan (constraints.py does the same).
            cum = np.asarray(p.passing_s, dtype=float) - p.departure_s
            fast, slow = p.envelope_pace or (1.0 + spread, 1.0 - spread)
            rate_lo, rate_hi = slow, fast
        else:
            cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(path, axis=0).T))])
            rate_lo, rate_hi = p.speed_mps * (1.0 - spread), p.speed_mps * (1.0 + spread)
        total = cum[-1]
        lo = np.clip(rate_lo * (times - p.departure_s - delay), 0.0, total)
        hi = np.clip(rate_hi * (times - p.departure_s), 0.0, total)
        #: (n_times,) metres of path between the least and the most covered
        self.width = hi - lo
        a = np.maximum(cum[None, :-1], lo[:, None])
        b = np.minimum(cum[None, 1:], hi[:, None])
        self.valid = a <= b  # the piece that holds ``lo`` always is
        a, b = np.minimum(a, b), np.maximum(a, b)
        self.a = np.stack([np.interp(a, cum, path[:, 0]), np.interp(a, cum, path[:, 1])], axis=-1)
        self.b = np.stack([np.interp(b, cum, path[:, 0]), np.interp(b, cum, path[:, 1])], axis=-1)

    def _blocks(self, other: "_Stretch"):
        """Slices of the times small enough for (times, K, K') arrays of ~10^6 values."""
        n, step = len(self.width), max(1, _BAND_BLOCK // (self.a.shape[1] * other.a.shape[1]))
        return [slice(k, k + step) for k in range(0, n, step)]

    def closest(self, other: "_Stretch") -> np.ndarray:
        """(n_times,) least distance between the two stretches, metres."""
        out = np.empty(len(self.width))
        for t in self._blocks(other):
            d = segment_distance(self.a[t, :, None], self.b[t, :, None], other.a[t, None, :], other.b[t, None, :])
            ok = self.valid[t, :, None] & other.valid[t, None, :]
            out[t] = np.where(ok, d, np.inf).min(axis=(1, 2))
        return out

    def farthest(self, other: "_Stretch") -> np.ndarray:
        """(n_times,) largest distance between the two stretches, metres: at two of their
        ends (the distance is convex along each piece)."""
        mine, theirs = np.concatenate([self.a, self.b], axis=1), np.concatenate([other.a, other.b], axis=1)
        mine_ok, theirs_ok = np.concatenate([self.valid] * 2, axis=1), np.concatenate([other.valid] * 2, axis=1)
        out = np.empty(len(self.width))
        for t in self._blocks(other):
            d = np.hypot(*np.moveaxis(mine[t, :, None] - theirs[t, None, :], -1, 0))
            out[t] = np.where(mine_ok[t, :, None] & theirs_ok[t, None, :], d, -np.inf).max(axis=(1, 2))
        return out


def _platform_view(v, flyable: bool, layer_m: float | None = None) -> PlatformView:
    """A checked vehicle as the report draws it."""
    return PlatformView(id=v.id, domain=v.domain, speed_mps=v.speed_mps, departure_s=v.departure_s,
                        arrival_s=v.arrival_s, path=v.path, flown_path=v.flown_path, length_m=v.length_m,
                        travel_time_s=v.travel_time_s, constraints=dict(v.constraints), kind=v.kind,
                        flies_arcs=flyable, layer_m=layer_m, flow_mps=tuple(v.flow),
                        passing_s=v.passing_times() if v.leg_times_s is not None else None,
                        envelope_pace=v.envelope_pace)


def sample_times(mission_time_s: float) -> np.ndarray:
    """Sample times over the mission, about one per second.

    Returns
    -------
    array (n_times,), seconds, from 0 to ``mission_time_s`` inclusive,
    ``MIN_SAMPLES <= n_times <= MAX_SAMPLES``.
    """
    n = int(math.ceil(mission_time_s / TIME_STEP_S)) + 1
    return np.linspace(0.0, max(mission_time_s, 1e-9), int(np.clip(n, MIN_SAMPLES, MAX_SAMPLES)))


def motion_end(p: PlatformView) -> float:
    """Time the platform reaches its finish moving along ``motion_path``, seconds."""
    if p.passing_s is not None:
        return float(p.passing_s[-1])
    seg = np.hypot(*np.diff(p.motion_path, axis=0).T)
    return p.departure_s + float(seg.sum()) / p.speed_mps


def _point_index(name: str, n_points: int) -> int | None:
    """Path index of a point named as in plan failures: start, waypoint k, finish."""
    if name == "start":
        return 0
    if name == "finish":
        return n_points - 1
    if name.startswith("waypoint "):
        try:
            return int(name.split()[1])
        except ValueError:
            return None
    return None


def _violation(entry: dict, by_id: dict[str, PlatformView]) -> Violation | None:
    """Where a plan failure entry happens; its own ``where_m`` when the plan records it,
    else derived from its time, waypoint or segment (plans written before ``where_m``)."""
    ids = [str(i) for i in entry.get("platforms") or []]
    plats = [by_id[i] for i in ids if i in by_id]
    if not plats or len(plats) != len(ids):
        return None
    t = entry.get("time_s")
    value = entry.get("distance_m")
    where = entry.get("where_m")
    pts = None
    if where:
        pts = np.asarray(where, dtype=float).reshape(-1, 2)
    elif entry.get("structural") and entry.get("at") in ("start", "finish"):
        pts = np.array([p.path[0 if entry["at"] == "start" else -1] for p in plats])
        t = 0.0 if entry["at"] == "start" else None
    elif t is not None:
        pts = np.array([p.positions([float(t)])[0] for p in plats])
    elif entry.get("waypoint") is not None and 0 <= int(entry["waypoint"]) < len(plats[0].path):
        pts = plats[0].path[[int(entry["waypoint"])]]
    elif entry.get("segment"):
        k = [_point_index(str(n), len(plats[0].path)) for n in entry["segment"]]
        if None not in k and all(0 <= i < len(plats[0].path) for i in k):
            pts = plats[0].path[k].mean(axis=0, keepdims=True)
    if pts is None or not np.isfinite(pts).all():
        return None
    return Violation(str(entry.get("constraint", "")), ids, pts,
                     None if t is None else float(t), None if value is None else float(value),
                     str(entry.get("message", "")))


def build_report_data(mission, plan=None) -> ReportData:
    """Read a checked mission into what the report draws.

    Parameters
    ----------
    mission : Mission, or a scenario (Scenario or contract-form dict) against which
        ``plan`` is checked (:func:`swarmplan.planner.checked_mission`)
    plan : Plan or plan-schema dict, optional; gives the search's history, solver and
        penalty (Fig. 6); every drawn number is the mission's

    Returns
    -------
    ReportData
    """
    from swarmplan.mission import Mission
    from swarmplan.plan import Plan

    if not isinstance(mission, Mission):
        from swarmplan.io.loader import load_scenario
        from swarmplan.planner import checked_mission

        mission = checked_mission(load_scenario(mission), plan)
    plan_dict = plan.to_dict() if isinstance(plan, Plan) else dict(plan or {})
    sc = mission.scenario
    flyable = mission.constraint_mode == "flyable"
    platforms = [_platform_view(v, flyable, v.altitude_m if sc.domains[v.domain].layered else None)
                 for v in mission.vehicles]
    domains = list(sc.domains)
    kinds = {d: sc.domains[d].kind for d in domains}
    order = {d: k for k, d in enumerate(domains)}
    lim = mission.limits
    pairs = []
    for q, (a, b) in enumerate(zip(lim.pair_i.tolist(), lim.pair_j.tolist())):
        cat = tuple(sorted((platforms[a].domain, platforms[b].domain), key=order.__getitem__))
        dz = lim.vertical(q)
        pairs.append(PairView(a, b, cat, lim.separation_m(q), lim.range_m(q), dz,
                              lim.stated_range_m(q) if dz > 0.0 else None))

    end = max([mission.mission_time_s] + [motion_end(p) for p in platforms])
    delay, pct = (float(v) for v in mission.tolerance)
    if delay > 0.0 or pct > 0.0:  # the envelope's latest arrival: its bands and failures reach there
        for v in mission.vehicles:
            slow = v.envelope_pace[1] if v.envelope_pace else 1.0 - pct / 100.0
            end = max(end, v.departure_s + delay + v.travel_time_s / slow)
    times = sample_times(end)
    positions = np.stack([p.positions(times) for p in platforms])
    if pairs:
        ii = np.array([p.i for p in pairs])
        jj = np.array([p.j for p in pairs])
        distances = np.linalg.norm(positions[ii] - positions[jj], axis=-1)
    else:
        distances = np.zeros((0, times.size))
    by_id = {p.id: p for p in platforms}
    vertical = {frozenset((platforms[p.i].id, platforms[p.j].id)): p.vertical_m for p in pairs}
    violations = []
    for k, e in enumerate(mission.failures):
        v = _violation(e, by_id)
        if v is None:
            continue
        dz = vertical.get(frozenset(v.platforms), 0.0) if len(v.platforms) == 2 else 0.0
        if v.constraint == "communication" and v.value_m is not None and dz > 0.0:
            v.value_m = float(math.hypot(v.value_m, dz))  # Fig. 9 draws links in 3-D
        v.index = k
        violations.append(v)
    return ReportData(sc.to_dict(), plan_dict, mission, domains, platforms, pairs, times, positions, distances,
                      kinds, MapFrame(mission.geo), violations)
