"""The four constraints of the paper (sec. 2.2), for a whole population at once.

One compiled pass per candidate builds every platform's path, its length, its
geo-fence and turning violations, the departure schedule (eq. 14) and, for every
pair of platforms, the smallest and largest distance over the mission with the
moments they occur.  :mod:`swarmplan.problem` turns these raw measurements into
the collision (eq. 15) and link (eq. 16) violations.

Every violation is a non-negative magnitude in metres, zero when the constraint
holds:

- geo-fence: for each piece of path outside the keep-in or inside a keep-out, its
  length plus its penetration depth (see :mod:`swarmplan.geometry`);
- turning: sum over waypoints of ``max(0, R_t - rho)``, ``rho = l tan(alpha/2)``
  (eq. 9-11); flyable mode: how far the turn arcs fail to fit on their legs, corners
  taken at the distinct points (a repeated waypoint is skipped, :func:`_distinct_points`);
- collision, link: the worst shortfall of separation / excess over the range,
  taken from the pair distances below.

Time checks
-----------
``continuous``: platforms move at constant speed on straight segments, so between
two consecutive breakpoints of a pair (a departure, a corner or an arrival of
either platform) their relative position is linear in time.  The distance is then
convex on the interval: its maximum is at an end and its minimum has a closed form.
``discrete``: the paper's samples at ``t = k * dT`` (we also include ``t = 0`` and the
common arrival time, where the swarm surely is).
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path
from typing import NamedTuple

import numba
import numpy as np
from numba import njit, prange

from .geometry import segment_circle_length, segment_polygon_length
from .timeline import departures_into, hold_drift, leg_times_into, sample_field


def _drop_stale_cache() -> None:
    """Forget this module's compiled kernels when a module they inline has changed.

    Numba's on-disk cache is keyed on the file that defines a kernel only, but these
    kernels inline the kernels of ``geometry.py`` and ``timeline.py``: after an edit of
    those they would silently keep running old code.  Only a source checkout (the
    ``pyproject.toml`` two levels up) is edited in place; an installed package changes
    only by reinstalling, which rewrites this file too, so nothing is written there.
    """
    here = Path(__file__).parent
    if not (here.parent.parent / "pyproject.toml").is_file():
        return
    cache = here / "__pycache__"
    marker = cache / "constraints.inlined-stamp"
    try:
        digest = hashlib.sha1()
        for name in _INLINED:
            digest.update((here / name).read_bytes())
        stamp = digest.hexdigest()
        if marker.exists() and marker.read_text() == stamp:
            return
        for f in cache.glob("constraints.*.nb[ic]"):
            f.unlink()
        cache.mkdir(exist_ok=True)
        marker.write_text(stamp)
    except OSError:  # read-only checkout: numba then caches elsewhere or not at all
        pass


_INLINED = ("geometry.py", "timeline.py", "dynamics.py")
_drop_stale_cache()

CONTINUOUS = 0
DISCRETE = 1

NO_FENCE = -2  # no violation
KEEP_IN = -1  # the keep-in fence; keep-outs are numbered 0.. within their domain


class Geometry(NamedTuple):
    """The fences of every domain as flat arrays for the kernels: static for a scenario
    and its margin, built once by :mod:`swarmplan.problem` and never replaced (what a
    query changes is in :class:`Tables`)."""

    kin_kind: np.ndarray  # (n_dom,) 0 polygon, 1 circle
    kin_xy: np.ndarray  # (m, 2) keep-in polygon vertices, flattened
    kin_off: np.ndarray  # (n_dom + 1,)
    kin_circ: np.ndarray  # (n_dom, 3) cx, cy, r of circular keep-ins
    ko_xy: np.ndarray  # (M, 2) keep-out polygon vertices, flattened, grouped by domain
    ko_off: np.ndarray  # (K + 1,)
    ko_bbox: np.ndarray  # (K, 4)
    kin_cbox: np.ndarray  # (C, 4) chunk boxes of the keep-ins (geometry.polygon_chunks)
    kin_coff: np.ndarray  # (n_dom + 1,) first chunk of each domain's keep-in polygon
    ko_cbox: np.ndarray  # (C', 4) chunk boxes of the keep-out polygons
    ko_coff: np.ndarray  # (K + 1,) first chunk of each keep-out polygon
    ko_index: np.ndarray  # (K,) index of the polygon in its domain's keep_out list
    ko_dom_off: np.ndarray  # (n_dom + 1,) polygons of domain d: ko_dom_off[d]:ko_dom_off[d+1]
    kc: np.ndarray  # (C, 3) keep-out circles cx, cy, r, grouped by domain
    kc_index: np.ndarray  # (C,)
    kc_dom_off: np.ndarray  # (n_dom + 1,)
    buf_len: int  # scratch size for segment crossings


class Tables(NamedTuple):
    """What one query measures, as flat arrays for the kernels: the platforms, the pairs
    and the settings (built by :mod:`swarmplan.problem`; a sub-problem, an exact check or
    a rollout is the same tables with fields replaced).  The fences are in
    :class:`Geometry`."""

    # -- the platforms measured (a sub-problem keeps some of them)
    start: np.ndarray  # (n, 2) metres
    finish: np.ndarray  # (n, 2) metres
    speed: np.ndarray  # (n,) m/s
    turn_r: np.ndarray  # (n,) metres
    n_wp: np.ndarray  # (n,) free waypoints per platform
    gene_off: np.ndarray  # (n,) first gene of each platform in a candidate vector
    pt_off: np.ndarray  # (n + 1,) first path point of each platform
    dom: np.ndarray  # (n,) domain index
    active: np.ndarray  # (n,) 1: measure this platform's fences and turns, 0: skip (held fixed)
    # -- the pairs measured (all pairs, or those of a sub-problem) and their limits
    pair_i: np.ndarray  # (P,)
    pair_j: np.ndarray  # (P,)
    pair_safe: np.ndarray  # (P,) metres a pair must keep apart as checked; -inf: no collision check
    pair_range: np.ndarray  # (P,) metres a pair may be apart as checked; inf: no link needed
    # -- settings of the query (scalars)
    broad: int  # 1: skip pairs whose path boxes prove them clear, reporting the boxes' bounds
    t_floor: float  # seconds: the common arrival is at least this (platforms left out of a sub-problem)
    dt: float  # seconds, the discrete check's time step
    flyable: int  # 1: check the flown paths (legs joined by turn arcs), 0: the polylines
    arc_tol: float  # metres, largest gap between a turn arc and its chords
    arc_pts: int  # most points one turn adds to a flown path
    env_delay: float  # seconds: execution envelope, latest departure after the schedule (0: none)
    env_speed: float  # fraction: execution envelope, speed within 1 +- this (0: as planned)
    hold_off: int  # gene of platform 0's hold (seconds it arrives after the common arrival; the
    #                others follow it), -1: no holds (every platform arrives together, eq. 14)
    # -- flows (current on surface platforms, wind on air platforms)
    flow: np.ndarray  # (n, 2) m/s, the steady flow on each platform (east, north)
    flowing: int  # 1: legs timed one by one (a flow: ground speed per leg; or the dynamics model), 0: constant speed
    field_of: np.ndarray  # (n,) gridded flow of each platform (index into the fields), -1: steady ``flow``
    fdata: np.ndarray  # (M, 2) m/s, the gridded flows' nodes, field after field (time, y, x order)
    fshape: np.ndarray  # (F, 4) int: first node in ``fdata``, nt, ny, nx
    fmeta: np.ndarray  # (F, 7) x0, y0, dx, dy (metres), t0, dt (seconds from the mission's start), longest
    #                    sub-piece a leg is timed in (metres)
    passes: int  # timing passes (a flow that changes in time depends on the departures), >= 1
    dyn: np.ndarray  # (n, DYN_COLS) each platform's dynamics (swarmplan.dynamics.as_row); zeros: constant speed


class Raw(NamedTuple):
    """Raw measurements for a population; shapes use ``b`` = candidates, ``n`` = platforms,
    ``P`` = pairs."""

    length: np.ndarray  # (b, n) metres
    geofence: np.ndarray  # (b, n) metres outside keep-in / inside keep-outs
    geo_fence: np.ndarray  # (b, n) worst fence: KEEP_IN, keep-out index, or NO_FENCE
    geo_seg: np.ndarray  # (b, n) segment index of the worst geo-fence violation
    turning: np.ndarray  # (b, n) metres of turning-radius shortfall, summed over waypoints
    rho_min: np.ndarray  # (b, n) smallest inscribed radius, metres (inf if no waypoint)
    rho_wp: np.ndarray  # (b, n) waypoint (1-based path index) with the smallest radius
    dmin: np.ndarray  # (b, P) closest approach, metres
    tmin: np.ndarray  # (b, P) its time, seconds
    dmax: np.ndarray  # (b, P) largest separation, metres
    tmax: np.ndarray  # (b, P) its time, seconds
    travel: np.ndarray  # (b, n) seconds from departure to arrival (at ground speed in a flow)
    unflyable: np.ndarray  # (b, n) metres of path that cannot be flown in the flow


#: dtype of each :class:`Raw` field and whether it is per pair ``(b, P)`` or per platform
#: ``(b, n)``.  A new measurement is a field of ``Raw``, an entry here and its computation.
RAW_LAYOUT = {
    "length": (np.float64, False), "geofence": (np.float64, False), "geo_fence": (np.int64, False),
    "geo_seg": (np.int64, False), "turning": (np.float64, False), "rho_min": (np.float64, False),
    "rho_wp": (np.int64, False), "dmin": (np.float64, True), "tmin": (np.float64, True),
    "dmax": (np.float64, True), "tmax": (np.float64, True), "travel": (np.float64, False),
    "unflyable": (np.float64, False),
}
assert tuple(RAW_LAYOUT) == Raw._fields

#: Candidates per thread below which waking threads costs more than it saves.
PARALLEL_MIN_PER_WORKER = 32


def measure(geometry: Geometry, tables: Tables, X: np.ndarray, time_check: int = CONTINUOUS,
            workers: int = 1, skip: np.ndarray | None = None) -> Raw:
    """Measure a population.

    Parameters
    ----------
    geometry : Geometry, the fences
    tables : Tables, the platforms, pairs and settings
    X : array (n_pop, D)
        Candidate vectors: for each platform its waypoints ``x1, y1, x2, y2, ...``.
    time_check : CONTINUOUS or DISCRETE
    workers : threads to spread the candidates over (same results for any number)
    skip : (n_pop, P) bool, optional: pairs the caller has proven clear for a candidate;
        they are not measured (``dmin`` inf, ``dmax`` 0, times NaN)

    Returns
    -------
    Raw
    """
    X = np.ascontiguousarray(X, dtype=np.float64)
    if X.ndim == 1:
        X = X[None, :]
    b = X.shape[0]
    n = tables.speed.shape[0]
    p = tables.pair_i.shape[0]
    raw = Raw(**{name: np.empty((b, p if per_pair else n), dtype=dtype)
                 for name, (dtype, per_pair) in RAW_LAYOUT.items()})
    skip = np.zeros((0, p), dtype=np.bool_) if skip is None else np.ascontiguousarray(skip, dtype=np.bool_)
    workers = max(1, min(int(workers), numba.config.NUMBA_NUM_THREADS))
    if workers > 1 and b >= PARALLEL_MIN_PER_WORKER * workers:
        previous = numba.get_num_threads()
        numba.set_num_threads(workers)
        try:
            _measure_parallel(X, geometry, tables, int(time_check), workers, raw, skip)
        finally:
            numba.set_num_threads(previous)  # the caller's setting, not ours
    else:
        _measure(X, geometry, tables, int(time_check), raw, skip)
    return raw


@njit(cache=True)
def _measure(X, geo, tb, time_check, out, skip):
    _measure_range(X, geo, tb, time_check, 0, X.shape[0], out, skip)


@njit(cache=True, parallel=True)
def _measure_parallel(X, geo, tb, time_check, n_chunks, out, skip):
    # One chunk of candidates per thread, each with its own scratch space; candidates are
    # independent, so the results are the same as the serial pass.
    size = (X.shape[0] + n_chunks - 1) // n_chunks
    for c in prange(n_chunks):
        lo = c * size
        hi = min(X.shape[0], lo + size)
        if lo < hi:
            _measure_range(X, geo, tb, time_check, lo, hi, out, skip)


@njit(cache=True)
def _measure_range(X, geo, tb, time_check, lo, hi, out, skip):
    n = tb.speed.shape[0]
    n_pts = tb.pt_off[n]
    pts = np.empty((n_pts, 2))
    cum = np.empty(n_pts)
    dep = np.empty(n)
    travel = np.empty(n)
    buf = np.empty(geo.buf_len)
    n_fly = n_pts + (n_pts - 2 * n) * tb.arc_pts
    fpts = np.empty((n_fly, 2))
    fcum = np.empty(n_fly)
    foff = np.empty(n + 1, dtype=np.int64)
    fit = np.empty(n)
    box = np.empty((n, SLABS, 4))
    tcum = np.empty(n_fly)
    dev = np.zeros(n)
    shift = np.zeros(n)
    tail = np.zeros(n)
    dep_pos = np.empty(n)
    fast = np.empty(n)
    slow = np.empty(n)
    unit = np.ones(n)
    hold = np.zeros(n)
    measure_all = np.zeros(tb.pair_i.shape[0], dtype=np.bool_)
    for b in range(lo, hi):
        skipped = skip[b] if skip.shape[0] > 0 else measure_all
        _build_paths(X[b], tb, pts, cum)
        _holds_into(X[b], tb, hold)
        for p in range(n):
            t, r, w = 0.0, np.inf, -1
            if tb.active[p]:
                t, r, w = _turning(pts, tb.pt_off[p], tb.pt_off[p + 1] - tb.pt_off[p], tb.turn_r[p])
            out.rho_min[b, p] = r
            out.rho_wp[b, p] = w
            out.turning[b, p] = t
        if tb.flyable:
            # The flown path is what is checked; the turn constraint becomes "the arcs fit".
            _build_flown(pts, tb, fpts, fcum, foff, fit)
            for p in range(n):
                out.turning[b, p] = fit[p] if tb.active[p] else 0.0
            gp, gc, goff = fpts, fcum, foff
        else:
            gp, gc, goff = pts, cum, tb.pt_off
        for p in range(n):
            o = goff[p]
            m = goff[p + 1] - o
            out.length[b, p] = gc[o + m - 1]
            g, f, s = 0.0, NO_FENCE, -1
            if tb.active[p]:
                g, f, s = _geofence(gp, o, m, geo, tb.dom[p], buf)
            out.geofence[b, p] = g
            out.geo_fence[b, p] = f
            out.geo_seg[b, p] = s
        spread = tb.env_speed
        if tb.flowing:
            # Ground speed per piece: the pair kernels run on the time coordinate
            # (arc length = seconds at ground speed, speed 1), see leg_times_into.
            _timing(gp, gc, goff, tb, tcum, travel, dep, out.unflyable[b], fast, slow, dev, shift, tail, hold)
            _hold_ramps(goff, tcum, shift, tail)
            tc, speed = tcum, unit
        else:
            for p in range(n):
                out.unflyable[b, p] = 0.0
                travel[p] = out.length[b, p] / tb.speed[p]
                fast[p] = tb.speed[p] * (1.0 + spread)
                slow[p] = tb.speed[p] * (1.0 - spread)
            tc, speed = gc, tb.speed
        for p in range(n):
            out.travel[b, p] = travel[p]
        t_end = departures_into(travel, dep, tb.t_floor, hold)
        for p in range(n):  # when each starts to move in the pair checks (a start from rest: later)
            dep_pos[p] = dep[p] + shift[p]
        enveloped = tb.env_delay > 0.0 or spread > 0.0
        if enveloped:  # the last moment any vehicle may still be under way
            for p in range(n):
                if tb.flowing:
                    t_end = max(t_end, dep[p] + tb.env_delay + travel[p] / slow[p])
                else:
                    t_end = max(t_end, dep[p] + tb.env_delay + travel[p] / (1.0 - spread))
        if tb.flowing:  # waiting at the start and at the finish means holding against the flow
            for p in range(n):
                if tb.active[p]:
                    a, z = _drift_of(tb, p, dep[p], travel[p], fast[p], t_end)
                    out.unflyable[b, p] += a + z
        if tb.broad:
            _slab_boxes(gp, tc, goff, dep_pos, fast, slow, t_end, box, tb.env_delay)
            if tb.flowing:
                _widen_boxes(dev, box)
        if time_check == CONTINUOUS and enveloped:
            _pairs_envelope(gp, tc, goff, dep_pos, fast, slow, tb, box, skipped, out.dmin[b], out.tmin[b],
                            out.dmax[b], out.tmax[b])
        elif time_check == CONTINUOUS:
            _pairs_continuous(gp, tc, goff, dep_pos, speed, t_end, tb, box, skipped, out.dmin[b], out.tmin[b],
                              out.dmax[b], out.tmax[b])
        else:
            _pairs_discrete(gp, tc, goff, dep_pos, speed, t_end, tb, box, skipped, out.dmin[b], out.tmin[b],
                            out.dmax[b], out.tmax[b])
        if tb.flowing:
            _widen_pairs(tb, dev, out.dmin[b], out.tmin[b], out.dmax[b])


@njit(cache=True)
def _timing(pts, cum, off, tb, tcum, travel, dep, unflyable, fast, slow, dev, shift, tail, hold):
    """Every platform's time coordinate in its flow: the one timing of the kernels
    (:func:`~swarmplan.timeline.leg_times_into` per platform).

    In a gridded flow that changes in time, when a platform flies a piece depends on its
    departure (eq. 14), which depends on every travel time: ``tb.passes`` passes, each
    with the previous one's departures (the first with everybody leaving at t = 0).

    Fills ``tcum`` (seconds after departure at each point), ``travel``, ``dep``,
    ``unflyable`` (metres, 0 for held platforms), ``fast``, ``slow``, ``dev`` (metres),
    ``shift`` and ``tail`` (seconds, the vehicle dynamics' start and stop,
    :func:`~swarmplan.timeline.leg_times_into`).
    """
    n = off.shape[0] - 1
    steady = np.full(4, -1, dtype=np.int64)
    none = np.zeros(7)
    for p in range(n):
        dep[p] = 0.0
    for it in range(tb.passes):
        for p in range(n):
            o = off[p]
            f = tb.field_of[p]
            shape = tb.fshape[f] if f >= 0 else steady
            meta = tb.fmeta[f] if f >= 0 else none
            u, fa, sl, dv, sh, ta = leg_times_into(pts, cum, o, off[p + 1] - o, tb.speed[p], tb.flow[p, 0],
                                                   tb.flow[p, 1],
                                           tb.env_speed, tcum, tb.fdata, shape, meta, dep[p], tb.dyn[p])
            unflyable[p] = u if tb.active[p] else 0.0
            travel[p] = tcum[off[p + 1] - 1]
            fast[p] = fa
            slow[p] = sl
            dev[p] = dv
            shift[p] = sh
            tail[p] = ta
        if it + 1 < tb.passes:
            departures_into(travel, dep, tb.t_floor, hold)


@njit(cache=True)
def _drift_of(tb, p, dep, travel, fast, t_end):
    """(at its start, at its finish) metres platform ``p`` may drift while it waits
    (:func:`~swarmplan.timeline.hold_drift`): at its start until its latest departure
    ``dep + delay``, at its finish from its earliest arrival ``dep + travel / fast`` to
    ``t_end`` (the last moment anybody may still be under way), holding against the flow
    at the slow end of the envelope's speed band."""
    f = tb.field_of[p]
    shape = tb.fshape[f] if f >= 0 else np.full(4, -1, dtype=np.int64)
    meta = tb.fmeta[f] if f >= 0 else np.zeros(7)
    v = tb.speed[p] * (1.0 - tb.env_speed)
    wx, wy = tb.flow[p, 0], tb.flow[p, 1]
    at_start = hold_drift(tb.start[p, 0], tb.start[p, 1], 0.0, dep + tb.env_delay, v, wx, wy, tb.fdata, shape, meta)
    at_finish = hold_drift(tb.finish[p, 0], tb.finish[p, 1], dep + travel / fast, t_end, v, wx, wy, tb.fdata,
                           shape, meta)
    return at_start, at_finish


def hold_drifts(tables: Tables, travel: np.ndarray, holds: np.ndarray, fast: np.ndarray,
                slow: np.ndarray) -> np.ndarray:
    """(n, 2) metres each platform may drift while it waits at its start and at its finish
    (:func:`_drift_of`; 0 where it holds against its flow), timed as the kernels time it.

    Parameters
    ----------
    travel, holds : (n,) seconds, travel times as the kernels time them, and holds
    fast, slow : (n,) the envelope's pace factors (:func:`checked_times`)
    """
    n = len(travel)
    out = np.zeros((n, 2))
    if not tables.flowing:
        return out
    dep = np.zeros(n)
    t_end = departures_into(np.asarray(travel, dtype=float), dep, tables.t_floor, np.asarray(holds, dtype=float))
    if tables.env_delay > 0.0 or tables.env_speed > 0.0:  # the last moment anybody may be under way
        t_end = max(t_end, float((dep + tables.env_delay + travel / slow).max(initial=0.0)))
    for p in range(n):
        if tables.active[p]:
            out[p] = _drift_of(tables, p, float(dep[p]), float(travel[p]), float(fast[p]), float(t_end))
    return out


@njit(cache=True)
def _holds_into(x, tb, hold):
    """Each platform's hold (seconds after the common arrival) from candidate ``x`` (D,)
    into ``hold`` (n,): its hold gene, or 0 without holds (``tb.hold_off`` -1)."""
    for p in range(hold.shape[0]):
        hold[p] = x[tb.hold_off + p] if tb.hold_off >= 0 else 0.0


@njit(cache=True)
def _hold_ramps(off, tcum, shift, tail):
    """The pair checks' time coordinate from the true passing times ``tcum``: a vehicle
    that starts from rest waits ``shift`` seconds longer at its start and one that stops
    arrives ``tail`` seconds early, each then at full speed (within the ``dev`` of
    :func:`~swarmplan.timeline.leg_times_into`)."""
    for p in range(off.shape[0] - 1):
        if shift[p] > 0.0 or tail[p] > 0.0:
            last = off[p + 1] - 1
            for q in range(off[p] + 1, last + 1):
                tcum[q] -= shift[p]
            tcum[last] -= tail[p]


@njit(cache=True)
def _widen_boxes(dev, box):
    """Slab boxes grown by ``dev`` (:func:`_widen_pairs`)."""
    for p in range(dev.shape[0]):
        if dev[p] > 0.0:
            for s in range(box.shape[1]):
                box[p, s, 0] -= dev[p]
                box[p, s, 1] -= dev[p]
                box[p, s, 2] += dev[p]
                box[p, s, 3] += dev[p]


@njit(cache=True)
def _widen_pairs(tb, dev, dmin, tmin, dmax):
    """Pair extremes made good for a platform up to ``dev`` metres from where constant
    speed between its passing times puts it (a gridded flow; 0 otherwise).  Pairs not
    measured (``tmin`` NaN) are left: a pair cleared by its slab boxes reports the bounds
    of boxes already grown by ``dev`` (:func:`_widen_boxes`), and growing them once more
    would report a conflict the exact measurement does not."""
    for q in range(tb.pair_i.shape[0]):
        d = dev[tb.pair_i[q]] + dev[tb.pair_j[q]]
        if d > 0.0 and not np.isnan(tmin[q]):
            dmin[q] -= d
            dmax[q] += d


@njit(cache=True)
def _build_paths(x, tb, pts, cum):
    """Decode one candidate into start, waypoints, finish per platform, with arc lengths."""
    for p in range(tb.speed.shape[0]):
        o = tb.pt_off[p]
        k = tb.n_wp[p]
        g = tb.gene_off[p]
        pts[o, 0] = tb.start[p, 0]
        pts[o, 1] = tb.start[p, 1]
        for w in range(k):
            pts[o + 1 + w, 0] = x[g + 2 * w]
            pts[o + 1 + w, 1] = x[g + 2 * w + 1]
        pts[o + k + 1, 0] = tb.finish[p, 0]
        pts[o + k + 1, 1] = tb.finish[p, 1]
        cum[o] = 0.0
        for w in range(1, k + 2):
            cum[o + w] = cum[o + w - 1] + math.hypot(pts[o + w, 0] - pts[o + w - 1, 0], pts[o + w, 1] - pts[o + w - 1, 1])


@njit(cache=True)
def _geofence(pts, o, m, geo, d, buf):
    """Geo-fence violation (S1) of one path: metres outside the keep-in or inside keep-outs.

    Returns the total, the worst fence and the worst segment (index of its first point).
    """
    total = 0.0
    worst = 0.0
    worst_fence = NO_FENCE
    worst_seg = -1
    for s in range(m - 1):
        ax, ay = pts[o + s, 0], pts[o + s, 1]
        bx, by = pts[o + s + 1, 0], pts[o + s + 1, 1]
        if geo.kin_kind[d] == 0:
            v = segment_polygon_length(ax, ay, bx, by, geo.kin_xy, geo.kin_off[d], geo.kin_off[d + 1],
                                       geo.kin_cbox, geo.kin_coff[d], False, buf)
        else:
            c = geo.kin_circ[d]
            v = _circle_outside(ax, ay, bx, by, c[0], c[1], c[2])
        total += v
        if v > worst:
            worst, worst_fence, worst_seg = v, KEEP_IN, s
        x0, x1 = min(ax, bx), max(ax, bx)
        y0, y1 = min(ay, by), max(ay, by)
        for k in range(geo.ko_dom_off[d], geo.ko_dom_off[d + 1]):
            bb = geo.ko_bbox[k]
            if x1 <= bb[0] or x0 >= bb[2] or y1 <= bb[1] or y0 >= bb[3]:
                continue  # bounding boxes apart: the segment cannot enter this polygon
            v = segment_polygon_length(ax, ay, bx, by, geo.ko_xy, geo.ko_off[k], geo.ko_off[k + 1],
                                       geo.ko_cbox, geo.ko_coff[k], True, buf)
            total += v
            if v > worst:
                worst, worst_fence, worst_seg = v, geo.ko_index[k], s
        for k in range(geo.kc_dom_off[d], geo.kc_dom_off[d + 1]):
            c = geo.kc[k]
            v = segment_circle_length(ax, ay, bx, by, c[0], c[1], c[2], True)
            total += v
            if v > worst:
                worst, worst_fence, worst_seg = v, geo.kc_index[k], s
    return total, worst_fence, worst_seg


@njit(cache=True, inline="always")
def _circle_outside(ax, ay, bx, by, cx, cy, r):
    # The keep-in disc is closed: a tangent segment is inside.
    return segment_circle_length(ax, ay, bx, by, cx, cy, r, False)


@njit(cache=True)
def _turning(pts, o, m, r_t):
    """Turning violation (S2, eq. 9-13) of one path.

    ``rho = l tan(alpha/2)`` with ``alpha`` the angle between the two legs at the
    waypoint and ``l`` the shorter leg.  ``tan(alpha/2) = |u x w| / (|u||w| + u.w)
    = (|u||w| - u.w) / |u x w|`` is eq. 9-11 written without arccos, which loses
    precision for near-straight legs; the second form is used for obtuse angles,
    where the first divides two rounding errors (a waypoint on a straight line).
    """
    total = 0.0
    rho_min = np.inf
    wp = -1
    for k in range(1, m - 1):
        ux = pts[o + k - 1, 0] - pts[o + k, 0]
        uy = pts[o + k - 1, 1] - pts[o + k, 1]
        wx = pts[o + k + 1, 0] - pts[o + k, 0]
        wy = pts[o + k + 1, 1] - pts[o + k, 1]
        lu = math.hypot(ux, uy)
        lw = math.hypot(wx, wy)
        dot = ux * wx + uy * wy
        cross = abs(ux * wy - uy * wx)
        if lu * lw == 0.0:  # a repeated point, or legs so short (< 1e-154 m) the product underflows
            rho = 0.0
        elif dot < 0.0:
            rho = min(lu, lw) * (lu * lw - dot) / cross if cross > 0.0 else np.inf  # inf: straight on
        else:
            rho = min(lu, lw) * cross / (lu * lw + dot)
        if rho < rho_min:
            rho_min = rho
            wp = k
        if rho < r_t:
            total += r_t - rho
    return total, rho_min, wp


@njit(cache=True, inline="always")
def _locate(pts, cum, o, m, s, k):
    """Point at arc length ``s`` on path ``o``; ``k`` is a segment hint that only grows."""
    if m < 2:  # a path of one point (start = finish, no move): never read past it
        return pts[o, 0], pts[o, 1], 0
    while k < m - 2 and cum[o + k + 1] < s:
        k += 1
    seg = cum[o + k + 1] - cum[o + k]
    f = (s - cum[o + k]) / seg if seg > 0.0 else 0.0
    f = min(1.0, max(0.0, f))
    x = pts[o + k, 0] + f * (pts[o + k + 1, 0] - pts[o + k, 0])
    y = pts[o + k, 1] + f * (pts[o + k + 1, 1] - pts[o + k, 1])
    return x, y, k


@njit(cache=True, inline="always")
def _arc(t, dep, v, total):
    """Arc length travelled at time ``t``: waits at the start, stops at the finish."""
    return min(total, max(0.0, (t - dep) * v))


#: Time slabs of the broad phase: each platform's whereabouts are boxed per slab.
SLABS = 16


@njit(cache=True)
def _slab_boxes(pts, cum, off, dep, fast, slow, t_end, box, delay=0.0):
    """Box ``xmin, ymin, xmax, ymax`` of each platform's positions in each time slab.

    Slab ``s`` is ``[s, s + 1] * t_end / S``; in it a platform covers the arc lengths
    from ``(t - dep) v`` at its start to that at its end (clipped to the path), so its
    positions lie in the box of the two points there and the corners between.  Under an
    execution envelope (up to ``delay`` seconds late, speed within ``1 +- spread``) the
    arc lengths run from the slowest, latest one at the slab's start to the fastest,
    earliest one at its end: ``slow`` and ``fast`` are each platform's slowest and fastest
    speed along ``cum`` (``v (1 -+ spread)``; in a flow, along the time coordinate).
    ``box`` is (n, S, 4), metres.
    """
    n_slabs = box.shape[1]
    for p in range(off.shape[0] - 1):
        o = off[p]
        m = off[p + 1] - o
        total = cum[o + m - 1]
        # Each end of the slabs' arc ranges grows from slab to slab, but under an envelope
        # a slab's range starts before the previous one ends: each end has its own hint.
        k0 = 0
        k1 = 0
        for s in range(n_slabs):
            a0 = _arc(t_end * s / n_slabs, dep[p] + delay, slow[p], total)
            a1 = _arc(t_end * (s + 1) / n_slabs, dep[p], fast[p], total)
            x0, y0, k0 = _locate(pts, cum, o, m, a0, k0)
            x1, y1, k1 = _locate(pts, cum, o, m, a1, k1)
            bx0, bx1 = min(x0, x1), max(x0, x1)
            by0, by1 = min(y0, y1), max(y0, y1)
            for c in range(k0 + 1, k1 + 1):  # corners passed within the slab
                bx0 = min(bx0, pts[o + c, 0])
                bx1 = max(bx1, pts[o + c, 0])
                by0 = min(by0, pts[o + c, 1])
                by1 = max(by1, pts[o + c, 1])
            box[p, s, 0] = bx0
            box[p, s, 1] = by0
            box[p, s, 2] = bx1
            box[p, s, 3] = by1


@njit(cache=True, inline="always")
def _clear_by_boxes(tb, box, q, i, j, dmin, tmin, dmax, tmax):
    """Broad phase: True when pair ``q`` is provably clear from its slab boxes.

    In every time slab both platforms stay in their boxes, so the boxes' smallest gap
    bounds the pair's distance from below and their farthest corners from above.  When
    those bounds pass both checks in every slab, the bounds are reported (times NaN).
    """
    low = np.inf
    high = 0.0
    for s in range(box.shape[1]):
        gx = max(0.0, max(box[i, s, 0], box[j, s, 0]) - min(box[i, s, 2], box[j, s, 2]))
        gy = max(0.0, max(box[i, s, 1], box[j, s, 1]) - min(box[i, s, 3], box[j, s, 3]))
        fx = max(box[i, s, 2], box[j, s, 2]) - min(box[i, s, 0], box[j, s, 0])
        fy = max(box[i, s, 3], box[j, s, 3]) - min(box[i, s, 1], box[j, s, 1])
        lo = math.hypot(gx, gy)
        hi = math.hypot(fx, fy)
        if lo < tb.pair_safe[q] or hi > tb.pair_range[q]:
            return False
        low = min(low, lo)
        high = max(high, hi)
    dmin[q] = low
    dmax[q] = high
    tmin[q] = np.nan
    tmax[q] = np.nan
    return True


# -- held platforms a moving one can meet (sub-problems) -----------------------------
#
# Everybody arrives together (eq. 14), so how two platforms move relative to each other
# depends only on their travel times, not on when the common arrival is: put it at a
# fixed ``t_ref`` no travel time can exceed and every platform's positions in each time
# slab can be boxed once for the held ones and per candidate for the moving ones.  A
# held platform whose boxes are, in every slab, clear of a moving one's by its
# separation and within its link range cannot break either limit with it.


def time_boxes(tables: Tables, X: np.ndarray, t_ref: float, t_end: float, slabs: int) -> tuple[np.ndarray, np.ndarray]:
    """Box each platform's positions in each time slab, the common arrival at ``t_ref``.

    Parameters
    ----------
    tables : Tables of the platforms boxed (no flow: constant speeds)
    X : (b, D) candidates of those platforms
    t_ref : seconds, the common arrival; at least every travel time of ``X`` (checked by
        the caller: a platform that would have left before 0 is not boxed); a platform
        with a hold arrives that much later
    t_end : seconds, the last moment any platform may move (``t_ref`` plus the longest
        hold and the envelope's latest late arrival)
    slabs : number of equal time slabs of ``[0, t_end]``

    Returns
    -------
    box : (b, n, slabs, 4) metres, ``xmin, ymin, xmax, ymax`` (:func:`_slab_boxes`)
    length : (b, n) metres, each checked path's length (travel time: ``length / speed``)
    """
    X = np.ascontiguousarray(np.atleast_2d(X), dtype=np.float64)
    n = tables.speed.shape[0]
    box = np.empty((X.shape[0], n, int(slabs), 4))
    length = np.empty((X.shape[0], n))
    _time_boxes(X, tables, float(t_ref), float(t_end), box, length)
    return box, length


@njit(cache=True)
def _time_boxes(X, tb, t_ref, t_end, box, length):
    n = tb.speed.shape[0]
    n_pts = tb.pt_off[n]
    pts = np.empty((n_pts, 2))
    cum = np.empty(n_pts)
    n_fly = n_pts + (n_pts - 2 * n) * tb.arc_pts
    fpts = np.empty((n_fly, 2))
    fcum = np.empty(n_fly)
    foff = np.empty(n + 1, dtype=np.int64)
    fit = np.empty(n)
    dep = np.empty(n)
    fast = np.empty(n)
    slow = np.empty(n)
    hold = np.zeros(n)
    for b in range(X.shape[0]):
        _build_paths(X[b], tb, pts, cum)
        _holds_into(X[b], tb, hold)
        if tb.flyable:
            _build_flown(pts, tb, fpts, fcum, foff, fit)
            gp, gc, goff = fpts, fcum, foff
        else:
            gp, gc, goff = pts, cum, tb.pt_off
        for p in range(n):
            length[b, p] = gc[goff[p + 1] - 1]
            dep[p] = t_ref - length[b, p] / tb.speed[p] + hold[p]
            fast[p] = tb.speed[p] * (1.0 + tb.env_speed)
            slow[p] = tb.speed[p] * (1.0 - tb.env_speed)
        _slab_boxes(gp, gc, goff, dep, fast, slow, t_end, box[b], tb.env_delay)


class HeldIndex(NamedTuple):
    """Held platforms' slab boxes arranged for queries (:func:`held_index`)."""

    box: np.ndarray  # (h, S, 4) metres
    sorted_box: np.ndarray  # (S, h, 4) metres, each slab's boxes in the order of ``order``
    axis: np.ndarray  # (S,) 0 or 1: the axis (x or y) along which a slab's boxes spread most
    order: np.ndarray  # (S, h) held platforms by increasing lower edge along that axis in each slab
    low: np.ndarray  # (S, h) metres, those lower edges, sorted
    width: np.ndarray  # (S,) metres, the widest box along the axis in each slab
    support: np.ndarray  # (S, K) metres, how far the held boxes of a slab reach along each of K directions


#: Directions of :attr:`HeldIndex.support`: the farthest a held box reaches from a point is
#: bounded from the K support values within a factor 1 / cos(pi / K).
SUPPORT_DIRECTIONS = 32


def held_index(box: np.ndarray) -> HeldIndex:
    """Arrange held boxes (h, S, 4) for :func:`flag_meetings`."""
    box = np.ascontiguousarray(box, dtype=np.float64)
    centre = (box[:, :, :2] + box[:, :, 2:]) / 2.0  # (h, S, 2)
    axis = np.argmax(centre.max(axis=0) - centre.min(axis=0), axis=1)  # (S,)
    lo = np.where(axis[None, :] == 0, box[:, :, 0], box[:, :, 1]).T  # (S, h)
    hi = np.where(axis[None, :] == 0, box[:, :, 2], box[:, :, 3]).T
    order = np.argsort(lo, axis=1, kind="stable").astype(np.int64)
    width = (hi - lo).max(axis=1, initial=0.0)
    support = np.full((box.shape[1], SUPPORT_DIRECTIONS), -np.inf)
    _support(box, support)
    sorted_box = np.ascontiguousarray(np.take_along_axis(box.transpose(1, 0, 2), order[:, :, None], axis=1))
    return HeldIndex(box, sorted_box, axis.astype(np.int64), np.ascontiguousarray(order),
                     np.ascontiguousarray(np.take_along_axis(lo, order, axis=1)), width, support)


@njit(cache=True)
def _support(box, support):
    n_dir = support.shape[1]
    for k in range(n_dir):
        ux = math.cos(2.0 * math.pi * k / n_dir)
        uy = math.sin(2.0 * math.pi * k / n_dir)
        for j in range(box.shape[0]):
            for s in range(box.shape[1]):
                h = max(ux * box[j, s, 0], ux * box[j, s, 2]) + max(uy * box[j, s, 1], uy * box[j, s, 3])
                support[s, k] = max(support[s, k], h)


def flag_meetings(moving: np.ndarray, row: np.ndarray, held: HeldIndex, safe: np.ndarray,
                  reach: np.ndarray) -> np.ndarray:
    """Held platforms that some moving platform's boxes do not prove clear of.

    Parameters
    ----------
    moving : (c, S, 4) metres, slab boxes of ``c`` moving platforms (candidates)
    row : (c,) int, each one's row of ``safe`` and ``reach``
    held : HeldIndex of ``h`` held platforms
    safe, reach : (k, h) metres, the checked separation (``-inf``: none) and link range
        (``inf``: none) of each moving platform with each held one

    Returns
    -------
    (c, h) bool: True where, in some slab, the boxes of a moving platform and the held
    one come closer than their separation or reach farther than their range.  False
    proves the pair clear of both limits at every moment.
    """
    flags = np.zeros((len(moving), held.box.shape[0]), dtype=np.bool_)
    _flag_meetings(np.ascontiguousarray(moving, dtype=np.float64), np.asarray(row, dtype=np.int64), held.box,
                   held.sorted_box, held.axis, held.order, held.low, held.width, held.support,
                   np.ascontiguousarray(safe), np.ascontiguousarray(reach), flags)
    return flags


@njit(cache=True)
def _flag_meetings(moving, row, hbox, sbox, axis, order, low, width, support, safe, reach, flags):
    h = hbox.shape[0]
    n_slabs = hbox.shape[1]
    safe_max = np.empty(safe.shape[0])
    reach_min = np.empty(safe.shape[0])
    for r in range(safe.shape[0]):
        safe_max[r] = -np.inf
        reach_min[r] = np.inf
        for j in range(h):
            safe_max[r] = max(safe_max[r], safe[r, j])
            reach_min[r] = min(reach_min[r], reach[r, j])
    n_dir = support.shape[1]
    dirs = np.empty((n_dir, 2))
    for k in range(n_dir):
        dirs[k, 0] = math.cos(2.0 * math.pi * k / n_dir)
        dirs[k, 1] = math.sin(2.0 * math.pi * k / n_dir)
    stretch = 1.0 / math.cos(math.pi / n_dir) * (1.0 + 1e-12)
    for c in range(moving.shape[0]):
        r = row[c]
        for s in range(n_slabs):
            ax0, ay0 = moving[c, s, 0], moving[c, s, 1]
            ax1, ay1 = moving[c, s, 2], moving[c, s, 3]
            if safe_max[r] > 0.0:
                # Only boxes whose extent along the slab's axis comes within the largest
                # separation can be too close.
                e0, e1 = (ax0, ax1) if axis[s] == 0 else (ay0, ay1)
                t = np.searchsorted(low[s], e0 - safe_max[r] - width[s])
                while t < h and low[s, t] <= e1 + safe_max[r]:
                    gx = max(0.0, max(ax0, sbox[s, t, 0]) - min(ax1, sbox[s, t, 2]))
                    gy = max(0.0, max(ay0, sbox[s, t, 1]) - min(ay1, sbox[s, t, 3]))
                    j = order[s, t]
                    t += 1
                    lim = safe[r, j]
                    if lim > 0.0 and gx * gx + gy * gy < lim * lim:
                        flags[c, j] = True
            if reach_min[r] < np.inf:
                # The farthest a held box reaches from this one's corners, along the
                # nearest support direction, and at most 1 / cos(pi / K) times that.
                far = 0.0
                for k in range(n_dir):
                    ux, uy = dirs[k, 0], dirs[k, 1]
                    near = min(ux * ax0, ux * ax1) + min(uy * ay0, uy * ay1)
                    far = max(far, support[s, k] - near)
                if far * stretch > reach_min[r]:
                    for j in range(h):
                        lim = reach[r, j]
                        if flags[c, j] or lim == np.inf:
                            continue
                        fx = max(ax1, hbox[j, s, 2]) - min(ax0, hbox[j, s, 0])
                        fy = max(ay1, hbox[j, s, 3]) - min(ay0, hbox[j, s, 1])
                        if fx * fx + fy * fy > lim * lim:
                            flags[c, j] = True


@njit(cache=True, inline="always")
def _unmeasured(q, dmin, tmin, dmax, tmax):
    """What a pair the caller proved clear reports: no distance measured."""
    dmin[q] = np.inf
    dmax[q] = 0.0
    tmin[q] = np.nan
    tmax[q] = np.nan


@njit(cache=True)
def _pairs_continuous(pts, cum, off, dep, speed, t_end, tb, box, skip, dmin, tmin, dmax, tmax):
    times = np.empty(2 * (np.max(off[1:] - off[:-1])) + 2)
    for q in range(tb.pair_i.shape[0]):
        i = tb.pair_i[q]
        j = tb.pair_j[q]
        if skip[q] or (tb.broad and _clear_by_boxes(tb, box, q, i, j, dmin, tmin, dmax, tmax)):
            if skip[q]:
                _unmeasured(q, dmin, tmin, dmax, tmax)
            continue
        oi, mi = off[i], off[i + 1] - off[i]
        oj, mj = off[j], off[j + 1] - off[j]
        li, lj = cum[oi + mi - 1], cum[oj + mj - 1]
        vi, vj = speed[i], speed[j]
        # Merge both platforms' breakpoint times (each already sorted) into one list.
        nt = 0
        times[nt] = 0.0
        nt += 1
        a = 0
        c = 0
        while a < mi or c < mj:
            ta = dep[i] + cum[oi + a] / vi if a < mi else np.inf
            tc = dep[j] + cum[oj + c] / vj if c < mj else np.inf
            if ta <= tc:
                tnext = ta
                a += 1
            else:
                tnext = tc
                c += 1
            tnext = min(tnext, t_end)
            if tnext > times[nt - 1]:
                times[nt] = tnext
                nt += 1
        ki = 0
        kj = 0
        best_min = np.inf
        best_tmin = 0.0
        best_max = -1.0
        best_tmax = 0.0
        px = 0.0
        py = 0.0
        for k in range(nt):
            t = times[k]
            xi, yi, ki = _locate(pts, cum, oi, mi, _arc(t, dep[i], vi, li), ki)
            xj, yj, kj = _locate(pts, cum, oj, mj, _arc(t, dep[j], vj, lj), kj)
            rx = xj - xi
            ry = yj - yi
            d = math.hypot(rx, ry)
            if d > best_max:
                best_max, best_tmax = d, t
            if d < best_min:
                best_min, best_tmin = d, t
            if k > 0:
                # Relative motion is linear on [times[k-1], t]: closed-form closest point.
                ex = rx - px
                ey = ry - py
                e2 = ex * ex + ey * ey
                if e2 > 0.0:
                    u = -(px * ex + py * ey) / e2
                    if 0.0 < u < 1.0:
                        dm = math.hypot(px + u * ex, py + u * ey)
                        if dm < best_min:
                            best_min = dm
                            best_tmin = times[k - 1] + u * (t - times[k - 1])
            px = rx
            py = ry
        dmin[q] = best_min
        tmin[q] = best_tmin
        dmax[q] = best_max
        tmax[q] = best_tmax


# -- execution envelope ------------------------------------------------------------
#
# Each vehicle may leave up to ``D = env_delay`` seconds after its scheduled departure
# and move at any speed within ``v (1 +- s)``, ``s = env_speed``.  It is then at arc
# length ``a`` exactly during a window of time: from the earliest moment
# ``E(a) = dep + a / (v (1 + s))`` to the latest ``L(a) = dep + D + a / (v (1 - s))``
# (at its start from time 0 on, at its finish for ever after).  Two vehicles can be at
# arc lengths ``a`` and ``b`` at the same moment exactly when their windows overlap:
# ``E_i(a) <= L_j(b)`` and ``E_j(b) <= L_i(a)``.  On a pair of straight pieces both
# conditions are linear in the pieces' parameters, so the places the pair can occupy
# together are the unit square cut by two half-planes, a convex polygon; their relative
# position is affine on it, so the closest approach is the distance from the origin to
# a convex polygon and the largest distance is at one of its vertices.  Both are exact:
# the worst combination of delays and speeds may lie anywhere inside the envelope.

_ENV_VERTS = 8  # a square cut by two half-planes has at most 6 vertices


@njit(cache=True, inline="always")
def _env_earliest(a, dep, fast):
    return dep + a / fast


@njit(cache=True, inline="always")
def _env_latest(a, dep, slow, delay):
    return dep + delay + a / slow


@njit(cache=True)
def _clip_half_plane(va, vb, n, h0, ha, hb, oa, ob):
    """Sutherland-Hodgman: the convex polygon ``(va, vb)[:n]`` cut to
    ``h0 + ha * alpha + hb * beta <= 0``, written to ``(oa, ob)``; returns its size."""
    m = 0
    for k in range(n):
        k2 = k + 1 if k + 1 < n else 0
        f1 = h0 + ha * va[k] + hb * vb[k]
        f2 = h0 + ha * va[k2] + hb * vb[k2]
        if f1 <= 0.0:
            oa[m] = va[k]
            ob[m] = vb[k]
            m += 1
        if (f1 < 0.0 < f2) or (f2 < 0.0 < f1):
            u = f1 / (f1 - f2)
            oa[m] = va[k] + u * (va[k2] - va[k])
            ob[m] = vb[k] + u * (vb[k2] - vb[k])
            m += 1
    return m


@njit(cache=True, inline="always")
def _clip_interval(lo, hi, g0, g1):
    """``[lo, hi]`` cut to ``g0 + g1 * x <= 0`` (empty when ``lo > hi``)."""
    if g1 > 0.0:
        hi = min(hi, -g0 / g1)
    elif g1 < 0.0:
        lo = max(lo, -g0 / g1)
    elif g0 > 0.0:
        hi = lo - 1.0
    return lo, hi


@njit(cache=True, inline="always")
def _origin_to_segment(rx0, ry0, rx1, ry1):
    """Distance from the origin to the segment ``r0 r1`` and the parameter of its
    closest point."""
    ex = rx1 - rx0
    ey = ry1 - ry0
    e2 = ex * ex + ey * ey
    u = 0.0
    if e2 > 0.0:
        u = min(1.0, max(0.0, -(rx0 * ex + ry0 * ey) / e2))
    return math.hypot(rx0 + u * ex, ry0 + u * ey), u


@njit(cache=True)
def _env_point_piece(px, py, w0, w1, pts, cum, oj, l, dep_j, fj, sj, delay, best):
    """A point occupied during ``[w0, w1]`` against piece ``l`` of path ``oj`` (fastest
    ``fj``, slowest ``sj`` along ``cum``); updates ``best = [dmin, tmin, dmax, tmax]``."""
    c0 = cum[oj + l]
    span = cum[oj + l + 1] - c0
    # E_j(b) <= w1 and w0 <= L_j(b), b = c0 + x span, x in [0, 1]
    e0 = _env_earliest(c0, dep_j, fj)
    lo, hi = _clip_interval(0.0, 1.0, e0 - w1, span / fj)
    lt0 = _env_latest(c0, dep_j, sj, delay)
    lo, hi = _clip_interval(lo, hi, w0 - lt0, -span / sj)
    if lo > hi:
        return
    ax, ay = pts[oj + l, 0], pts[oj + l, 1]
    dx, dy = pts[oj + l + 1, 0] - ax, pts[oj + l + 1, 1] - ay
    r0x, r0y = ax + lo * dx - px, ay + lo * dy - py
    r1x, r1y = ax + hi * dx - px, ay + hi * dy - py
    d, u = _origin_to_segment(r0x, r0y, r1x, r1y)
    if d < best[0]:
        x = lo + u * (hi - lo)
        best[0] = d
        best[1] = max(w0, _env_earliest(c0 + x * span, dep_j, fj))
    for x in (lo, hi):
        d = math.hypot(ax + x * dx - px, ay + x * dy - py)
        if d > best[2]:
            best[2] = d
            best[3] = max(w0, _env_earliest(c0 + x * span, dep_j, fj))


@njit(cache=True)
def _env_pieces(pts, cum, oi, k, oj, l, dep_i, dep_j, fi, si, fj, sj, delay, vscale, gscale, va, vb, wa, wb, best):
    """Piece ``k`` of path ``oi`` against piece ``l`` of path ``oj`` (see above); a meeting
    is graded below 0 m by its time slack at ``vscale`` m/s, down to ``-gscale`` m."""
    ca, sa = cum[oi + k], cum[oi + k + 1] - cum[oi + k]
    cb, sb = cum[oj + l], cum[oj + l + 1] - cum[oj + l]
    va[0], vb[0] = 0.0, 0.0
    va[1], vb[1] = 1.0, 0.0
    va[2], vb[2] = 1.0, 1.0
    va[3], vb[3] = 0.0, 1.0
    # E_i(a) - L_j(b) <= 0 and E_j(b) - L_i(a) <= 0 in (alpha, beta)
    n = _clip_half_plane(va, vb, 4, dep_i + ca / fi - dep_j - delay - cb / sj, sa / fi, -sb / sj, wa, wb)
    if n == 0:
        return
    n = _clip_half_plane(wa, wb, n, dep_j + cb / fj - dep_i - delay - ca / si, -sa / si, sb / fj, va, vb)
    if n == 0:
        return
    ax, ay = pts[oi + k, 0], pts[oi + k, 1]
    ux, uy = pts[oi + k + 1, 0] - ax, pts[oi + k + 1, 1] - ay
    bx, by = pts[oj + l, 0], pts[oj + l, 1]
    wx, wy = pts[oj + l + 1, 0] - bx, pts[oj + l + 1, 1] - by
    cx, cy = bx - ax, by - ay  # relative position (j minus i) is c - alpha u + beta w
    # Largest distance: at a vertex.  Closest approach: zero if the origin is inside the
    # image polygon (the two can be at the same place), else on an edge.
    area = 0.0
    scale = 0.0
    sign_pos = True
    sign_neg = True
    for q in range(n):
        q2 = q + 1 if q + 1 < n else 0
        r0x, r0y = cx - va[q] * ux + vb[q] * wx, cy - va[q] * uy + vb[q] * wy
        r1x, r1y = cx - va[q2] * ux + vb[q2] * wx, cy - va[q2] * uy + vb[q2] * wy
        d = math.hypot(r0x, r0y)
        scale = max(scale, d)
        if d > best[2]:
            best[2] = d
            best[3] = max(_env_earliest(ca + va[q] * sa, dep_i, fi),
                          _env_earliest(cb + vb[q] * sb, dep_j, fj))
        cr = r0x * r1y - r0y * r1x
        area += cr
        sign_pos = sign_pos and cr >= 0.0
        sign_neg = sign_neg and cr <= 0.0
        dm, u = _origin_to_segment(r0x, r0y, r1x, r1y)
        if dm < best[0]:
            al = va[q] + u * (va[q2] - va[q])
            be = vb[q] + u * (vb[q2] - vb[q])
            best[0] = dm
            best[1] = max(_env_earliest(ca + al * sa, dep_i, fi), _env_earliest(cb + be * sb, dep_j, fj))
    if n >= 3 and (sign_pos or sign_neg) and abs(area) > 1e-12 * scale * scale:
        # The origin is inside: the two can be at the same place.  Where: solve
        # alpha u - beta w = c.  How deep: the smaller time slack of the two window
        # conditions there (seconds the timing must shift before they can no longer meet
        # at that spot) at ``vscale`` m/s, saturating at ``gscale`` m, as a negative
        # distance: the search then sees crossings that almost part, not one flat 0 m,
        # and a meeting never weighs more than twice the separation (feasibility is
        # unchanged).
        det = -ux * wy + uy * wx
        if det != 0.0:
            al = (-cx * wy + cy * wx) / det
            be = (ux * cy - uy * cx) / det
            ai, bj = ca + al * sa, cb + be * sb
            slack = min(_env_latest(bj, dep_j, sj, delay) - _env_earliest(ai, dep_i, fi),
                        _env_latest(ai, dep_i, si, delay) - _env_earliest(bj, dep_j, fj))
            depth = -gscale * (1.0 - math.exp(-max(0.0, slack) * vscale / gscale)) if gscale > 0.0 else 0.0
            if depth < best[0]:
                best[0] = depth
                best[1] = max(_env_earliest(ai, dep_i, fi), _env_earliest(bj, dep_j, fj))


@njit(cache=True)
def _env_ends(pts, cum, o, m, dep, fast, delay):
    """The two resting places of a path and when they are occupied: start ``[0, dep + D]``,
    finish ``[E(L), inf)``.  Returns ``sx, sy, s1, fx, fy, f0``."""
    total = cum[o + m - 1]
    return (pts[o, 0], pts[o, 1], dep + delay, pts[o + m - 1, 0], pts[o + m - 1, 1],
            _env_earliest(total, dep, fast))


@njit(cache=True)
def _env_point_path(px, py, w0, w1, pts, cum, oj, mj, dep_j, fj, sj, delay, best):
    """A resting point against every piece of the other path and its two ends."""
    for l in range(mj - 1):
        _env_point_piece(px, py, w0, w1, pts, cum, oj, l, dep_j, fj, sj, delay, best)
    sx, sy, s1, fx, fy, f0 = _env_ends(pts, cum, oj, mj, dep_j, fj, delay)
    for qx, qy, q0, q1 in ((sx, sy, 0.0, s1), (fx, fy, f0, np.inf)):
        if w0 <= q1 and q0 <= w1:
            d = math.hypot(qx - px, qy - py)
            t = max(w0, q0)
            if d < best[0]:
                best[0] = d
                best[1] = t
            if d > best[2]:
                best[2] = d
                best[3] = t


@njit(cache=True)
def _pairs_envelope(pts, cum, off, dep, fast, slow, tb, box, skip, dmin, tmin, dmax, tmax):
    """Closest approach and largest distance of every pair over every timing of the
    execution envelope (``tb.env_delay``, ``tb.env_speed``); see above.  ``tmin`` and
    ``tmax`` are a moment at which the extreme can happen.  ``fast``, ``slow``: (n,) each
    platform's fastest and slowest speed along ``cum`` (``v (1 +- spread)``)."""
    delay = tb.env_delay
    va = np.empty(_ENV_VERTS)
    vb = np.empty(_ENV_VERTS)
    wa = np.empty(_ENV_VERTS)
    wb = np.empty(_ENV_VERTS)
    best = np.empty(4)
    for q in range(tb.pair_i.shape[0]):
        i = tb.pair_i[q]
        j = tb.pair_j[q]
        if skip[q] or (tb.broad and _clear_by_boxes(tb, box, q, i, j, dmin, tmin, dmax, tmax)):
            if skip[q]:
                _unmeasured(q, dmin, tmin, dmax, tmax)
            continue
        oi, mi = off[i], off[i + 1] - off[i]
        oj, mj = off[j], off[j + 1] - off[j]
        fi, si, fj, sj = fast[i], slow[i], fast[j], slow[j]
        vscale = min(tb.speed[i], tb.speed[j])
        gscale = tb.pair_safe[q] if np.isfinite(tb.pair_safe[q]) else 0.0
        best[0] = np.inf
        best[1] = 0.0
        best[2] = -1.0
        best[3] = 0.0
        # Resting ends of each path against the whole of the other.
        sx, sy, s1, fx, fy, f0 = _env_ends(pts, cum, oi, mi, dep[i], fi, delay)
        _env_point_path(sx, sy, 0.0, s1, pts, cum, oj, mj, dep[j], fj, sj, delay, best)
        _env_point_path(fx, fy, f0, np.inf, pts, cum, oj, mj, dep[j], fj, sj, delay, best)
        sx, sy, s1, fx, fy, f0 = _env_ends(pts, cum, oj, mj, dep[j], fj, delay)
        for l in range(mi - 1):
            _env_point_piece(sx, sy, 0.0, s1, pts, cum, oi, l, dep[i], fi, si, delay, best)
            _env_point_piece(fx, fy, f0, np.inf, pts, cum, oi, l, dep[i], fi, si, delay, best)
        # Moving pieces against moving pieces: windows grow along each path, so the
        # pieces of j that piece k can meet form a band that only moves forward.
        l0 = 0
        for k in range(mi - 1):
            k_first = _env_earliest(cum[oi + k], dep[i], fi)
            k_last = _env_latest(cum[oi + k + 1], dep[i], si, delay)
            while l0 < mj - 1 and _env_latest(cum[oj + l0 + 1], dep[j], sj, delay) < k_first:
                l0 += 1
            for l in range(l0, mj - 1):
                if _env_earliest(cum[oj + l], dep[j], fj) > k_last:
                    break
                _env_pieces(pts, cum, oi, k, oj, l, dep[i], dep[j], fi, si, fj, sj, delay, vscale, gscale, va, vb, wa, wb,
                            best)
        dmin[q] = best[0]
        tmin[q] = best[1]
        dmax[q] = best[2]
        tmax[q] = best[3]


@njit(cache=True)
def _pairs_discrete(pts, cum, off, dep, speed, t_end, tb, box, skip, dmin, tmin, dmax, tmax):
    n = tb.speed.shape[0]
    n_t = int(math.ceil(t_end / tb.dt)) + 1
    pos = np.empty((n, n_t, 2))
    for p in range(n):
        o, m = off[p], off[p + 1] - off[p]
        total = cum[o + m - 1]
        k = 0
        for s in range(n_t):
            t = min(s * tb.dt, t_end)
            x, y, k = _locate(pts, cum, o, m, _arc(t, dep[p], speed[p], total), k)
            pos[p, s, 0] = x
            pos[p, s, 1] = y
    for q in range(tb.pair_i.shape[0]):
        i = tb.pair_i[q]
        j = tb.pair_j[q]
        if skip[q] or (tb.broad and _clear_by_boxes(tb, box, q, i, j, dmin, tmin, dmax, tmax)):
            if skip[q]:
                _unmeasured(q, dmin, tmin, dmax, tmax)
            continue
        best_min = np.inf
        best_max = -1.0
        smin = 0
        smax = 0
        for s in range(n_t):
            dx = pos[j, s, 0] - pos[i, s, 0]
            dy = pos[j, s, 1] - pos[i, s, 1]
            d2 = dx * dx + dy * dy  # squared: one sqrt per pair, not per sample
            if d2 < best_min:
                best_min, smin = d2, s
            if d2 > best_max:
                best_max, smax = d2, s
        dmin[q] = math.sqrt(best_min)
        tmin[q] = min(smin * tb.dt, t_end)
        dmax[q] = math.sqrt(best_max)
        tmax[q] = min(smax * tb.dt, t_end)


# -- flyable turns -----------------------------------------------------------------


@njit(cache=True)
def arc_step(radius, tol):
    """Largest angle (radians) one chord may span so it stays within ``tol`` of the arc."""
    if tol >= radius:
        return 0.5 * math.pi
    return 2.0 * math.acos(1.0 - tol / radius)


@njit(cache=True)
def _build_flown(pts, tb, fpts, fcum, foff, fit):
    """Flown paths: straight legs joined by arcs of radius R_t tangent to both legs.

    At a waypoint with interior angle alpha, the arc starts and ends at
    ``d = R_t / tan(alpha/2)`` from the corner along each leg and turns the heading by
    ``pi - alpha``.  Arcs are sampled so no chord strays more than ``tb.arc_tol`` from
    the arc, and ``fcum`` holds the *arc* length at each sample, so positions in time
    are exact at the samples and within ``arc_tol`` in between.

    ``fit[p]`` receives how far the arcs fail to fit on their legs, metres: a leg must
    hold the tangent lengths of both its turns, ``d_k + d_{k+1} <= |p_k p_{k+1}|``.
    When they do not fit, the tangent lengths are scaled down so a path still exists.

    Corners, legs and arcs are those of the path's *distinct* points
    (:func:`_distinct_points`): a repeated waypoint is the same waypoint, so the
    corner it sits on turns from the previous distinct point to the next one.
    """
    n = tb.speed.shape[0]
    w = 0
    dbuf = np.zeros(np.max(tb.n_wp) + 2)
    q = np.empty((np.max(tb.n_wp) + 2, 2))
    for p in range(n):
        m = _distinct_points(pts, tb.pt_off[p], tb.pt_off[p + 1] - tb.pt_off[p], q)
        r = tb.turn_r[p]
        # tangent lengths d[k] for interior points
        for k in range(m):
            dbuf[k] = 0.0
        for k in range(1, m - 1):
            ux = q[k - 1, 0] - q[k, 0]
            uy = q[k - 1, 1] - q[k, 1]
            vx = q[k + 1, 0] - q[k, 0]
            vy = q[k + 1, 1] - q[k, 1]
            # distinct points: both legs > 0; unit vectors leg by leg, as |u| |v| may underflow
            lu = math.hypot(ux, uy)
            lv = math.hypot(vx, vy)
            ux, uy, vx, vy = ux / lu, uy / lu, vx / lv, vy / lv
            cross = abs(ux * vy - uy * vx)
            dot = ux * vx + uy * vy
            if cross < 1e-12:
                dbuf[k] = 0.0 if dot < 0.0 else np.inf  # straight on, or a full reversal
            else:
                dbuf[k] = r * _half_turn_tan(ux, uy, vx, vy)
        misfit = 0.0
        for k in range(m - 1):
            leg = math.hypot(q[k + 1, 0] - q[k, 0], q[k + 1, 1] - q[k, 1])
            need = dbuf[k] + dbuf[k + 1]
            if need > leg:
                misfit += min(need - leg, 1e7)  # a reversal counts as a large, finite misfit
        fit[p] = misfit
        foff[p] = w
        fpts[w, 0] = q[0, 0]
        fpts[w, 1] = q[0, 1]
        fcum[w] = 0.0
        w += 1
        for k in range(1, m - 1):
            d = dbuf[k]
            if d == 0.0 or not np.isfinite(d):
                w = _append(fpts, fcum, w, q[k, 0], q[k, 1])
                continue
            lin = math.hypot(q[k - 1, 0] - q[k, 0], q[k - 1, 1] - q[k, 1])
            lout = math.hypot(q[k + 1, 0] - q[k, 0], q[k + 1, 1] - q[k, 1])
            # Shrink tangent lengths that do not fit (the misfit is already counted).
            d = min(d, lin * d / (dbuf[k - 1] + d), lout * d / (dbuf[k + 1] + d))
            rk = r * d / dbuf[k]
            ux = (q[k - 1, 0] - q[k, 0]) / lin
            uy = (q[k - 1, 1] - q[k, 1]) / lin
            vx = (q[k + 1, 0] - q[k, 0]) / lout
            vy = (q[k + 1, 1] - q[k, 1]) / lout
            tix = q[k, 0] + d * ux
            tiy = q[k, 1] + d * uy
            w = _append(fpts, fcum, w, tix, tiy)
            # heading in h = -u; turn left if h x v > 0; centre on that side of the leg
            side = 1.0 if (-ux) * vy - (-uy) * vx > 0.0 else -1.0
            cx = tix + side * rk * uy  # left normal of h=(-ux,-uy) is (uy, -ux)
            cy = tiy - side * rk * ux
            theta = 2.0 * math.atan(_half_turn_tan(ux, uy, vx, vy))
            n_ch = max(1, int(math.ceil(theta / arc_step(rk, tb.arc_tol))))
            n_ch = min(n_ch, tb.arc_pts - 1)
            phi0 = math.atan2(tiy - cy, tix - cx)
            step = side * theta / n_ch  # left turns run counter-clockwise around the centre
            for c in range(1, n_ch + 1):
                phi = phi0 + c * step
                fpts[w, 0] = cx + rk * math.cos(phi)
                fpts[w, 1] = cy + rk * math.sin(phi)
                fcum[w] = fcum[w - 1] + rk * abs(step)
                w += 1
        w = _append(fpts, fcum, w, q[m - 1, 0], q[m - 1, 1])
    foff[n] = w


@njit(cache=True, inline="always")
def _is_repeat(ax, ay, x, y):
    """Whether point (x, y) repeats point (a): within rounding of it, 1e-12 of the
    coordinates' size (``geometry._ON_EDGE_REL``; the same test as :func:`_append`)."""
    return math.hypot(x - ax, y - ay) <= 1e-12 * (abs(x) + abs(y))


@njit(cache=True, inline="always")
def _distinct_points(pts, o, m, q):
    """Copy path ``o`` (``m`` points) into ``q`` without repeated points; return their count.

    A point repeating its predecessor (:func:`_is_repeat`: exactly, or up to rounding) is
    dropped: it is the same waypoint, and keeping it would show its corner a zero-length
    leg, which has no direction, so that corner's arc and misfit would be lost.  The
    start and the finish stay exactly where they are: a waypoint repeating the finish
    gives way to it.
    """
    q[0, 0] = pts[o, 0]
    q[0, 1] = pts[o, 1]
    c = 1
    for k in range(1, m):
        x = pts[o + k, 0]
        y = pts[o + k, 1]
        if _is_repeat(q[c - 1, 0], q[c - 1, 1], x, y):
            if k < m - 1 or c == 1:
                continue
            c -= 1  # the finish replaces the waypoint it repeats
        q[c, 0] = x
        q[c, 1] = y
        c += 1
    return c


@njit(cache=True, inline="always")
def _half_turn_tan(ux, uy, vx, vy):
    """``tan(theta / 2)`` of the turn at a corner, from the unit vectors towards the
    previous (u) and next (v) points: ``|u + v| / |u - v|``.

    The textbook ``(1 + u.v) / |u x v|`` cancels catastrophically on nearly straight
    corners (``1 + u.v`` is a rounding error there), which once put tangent points
    kilometres off; the sum and difference of the unit vectors keep full precision.
    """
    return math.hypot(ux + vx, uy + vy) / math.hypot(ux - vx, uy - vy)


@njit(cache=True, inline="always")
def _append(fpts, fcum, w, x, y):
    """Append a straight-line point to the flown path, skipping repeats: points within
    rounding (1e-12 of the coordinates' size, as ``geometry._ON_EDGE_REL``) of their
    predecessor, e.g. where two shrunk turns meet.  Such a sub-nanometre chord covers
    no ground; the fence kernels count it as 0 (its ends' depths are its neighbours')."""
    if _is_repeat(fpts[w - 1, 0], fpts[w - 1, 1], x, y):
        return w
    dist = math.hypot(x - fpts[w - 1, 0], y - fpts[w - 1, 1])
    fpts[w, 0] = x
    fpts[w, 1] = y
    fcum[w] = fcum[w - 1] + dist
    return w + 1


def flown_paths(tables: Tables, x: np.ndarray) -> tuple[list[np.ndarray], np.ndarray, np.ndarray]:
    """Flown paths of one candidate.

    Returns
    -------
    paths : list of arrays (k_i, 2), metres, densely sampled along the turn arcs
    lengths : array (n,), flown lengths (arcs counted at their true length), metres
    misfit : array (n,), metres by which turn arcs fail to fit on their legs
    """
    n = tables.speed.shape[0]
    fpts, fcum, foff, fit = _flown_arrays(tables, *_polyline_arrays(tables, x))
    paths = [fpts[foff[p]:foff[p + 1]].copy() for p in range(n)]
    lengths = np.array([fcum[foff[p + 1] - 1] for p in range(n)])
    return paths, lengths, fit


def flown_arrays(tables: Tables, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The flown paths of one candidate as the kernels hold them: ``pts`` (N, 2),
    ``cum`` (N,) arc length, ``off`` (n + 1,) (whatever the constraint mode)."""
    fpts, fcum, foff, _ = _flown_arrays(tables, *_polyline_arrays(tables, x))
    end = foff[-1]
    return fpts[:end].copy(), fcum[:end].copy(), foff


def checked_paths(tables: Tables, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The paths the kernels check for one candidate, as the kernels hold them.

    Returns
    -------
    pts : array (N, 2), metres: every platform's points, platform after platform (the
        polylines, or the flown paths when ``tables.flyable``)
    cum : array (N,), metres: arc length from the platform's start at each point
    off : int array (n + 1,): platform ``p`` owns points ``off[p]:off[p + 1]``
    """
    pts, cum = _polyline_arrays(tables, x)
    if not tables.flyable:
        return pts, cum, tables.pt_off.copy()
    fpts, fcum, foff, _ = _flown_arrays(tables, pts, cum)
    end = foff[-1]
    return fpts[:end].copy(), fcum[:end].copy(), foff


def checked_times(tables: Tables, pts: np.ndarray, cum: np.ndarray, off: np.ndarray,
                  holds: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """When each platform passes each point of its checked path, after its departure, in
    its flow (:func:`_timing`, the kernels' one timing, on one candidate's paths).

    Parameters
    ----------
    tables : Tables (speeds, flows, the envelope's speed band)
    pts, cum, off : the checked paths (:func:`checked_paths`)
    holds : (n,) seconds, each platform's hold (a flow that changes in time is met
        when the platform flies); default 0

    Returns
    -------
    times : (N,) seconds, 0 at each platform's start
    unflyable : (n,) metres that cannot be flown (within the envelope's speed band)
    fast, slow : (n,) the envelope's bounds on how much faster / slower than planned a
        platform covers its time coordinate (:func:`~swarmplan.timeline.leg_times_into`)
    """
    n = off.shape[0] - 1
    pts = np.ascontiguousarray(pts, dtype=np.float64)
    cum = np.ascontiguousarray(cum, dtype=np.float64)
    off = np.ascontiguousarray(off, dtype=np.int64)
    times = np.empty(len(pts))
    travel, dep, unflyable, fast, slow, dev, shift, tail = (np.zeros(n) for _ in range(8))
    tb = tables._replace(active=np.ones(n, dtype=np.int64))
    hold = np.zeros(n) if holds is None else np.ascontiguousarray(holds, dtype=np.float64)
    _timing(pts, cum, off, tb, times, travel, dep, unflyable, fast, slow, dev, shift, tail, hold)
    return times, unflyable, fast, slow


def checked_ramps(tables: Tables, pts: np.ndarray, cum: np.ndarray, off: np.ndarray,
                  holds: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(shift, tail) (n,) seconds of each platform's start from rest and final stop, as
    the kernels time them (:func:`checked_times`; zeros at constant speed)."""
    n = off.shape[0] - 1
    times = np.empty(len(pts))
    travel, dep, unflyable, fast, slow, dev, shift, tail = (np.zeros(n) for _ in range(8))
    tb = tables._replace(active=np.ones(n, dtype=np.int64))
    hold = np.zeros(n) if holds is None else np.ascontiguousarray(holds, dtype=np.float64)
    _timing(np.ascontiguousarray(pts, dtype=np.float64), np.ascontiguousarray(cum, dtype=np.float64),
            np.ascontiguousarray(off, dtype=np.int64), tb, times, travel, dep, unflyable, fast, slow, dev, shift,
            tail, hold)
    return shift, tail


def hold_ramps(times: np.ndarray, off: np.ndarray, shift: np.ndarray, tail: np.ndarray) -> np.ndarray:
    """The pair checks' time coordinate from true passing times (:func:`_hold_ramps`):
    ``times`` (R, N) seconds after departure, each platform's points after its start
    ``shift`` (R, n) seconds sooner and its finish ``tail`` seconds sooner still.  A
    platform flown on it departs ``shift`` seconds later: it waits at its start through
    its ramp from rest, then passes its points when it truly does (0 ``shift`` and
    ``tail``, constant speed: the times as they are).  A copy."""
    out = np.array(times, dtype=float, copy=True)
    for p in range(len(off) - 1):
        o, last = int(off[p]), int(off[p + 1]) - 1
        if last > o:
            out[:, o + 1:last + 1] -= shift[:, p:p + 1]
            out[:, last] -= tail[:, p]
    return out


def _polyline_arrays(tables: Tables, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n_pts = tables.pt_off[tables.speed.shape[0]]
    pts = np.empty((n_pts, 2))
    cum = np.empty(n_pts)
    _build_paths(np.ascontiguousarray(x, dtype=np.float64), tables, pts, cum)
    return pts, cum


def _flown_arrays(tables: Tables, pts: np.ndarray, cum: np.ndarray):
    n = tables.speed.shape[0]
    n_pts = pts.shape[0]
    n_fly = n_pts + (n_pts - 2 * n) * tables.arc_pts
    fpts = np.empty((n_fly, 2))
    fcum = np.empty(n_fly)
    foff = np.empty(n + 1, dtype=np.int64)
    fit = np.empty(n)
    _build_flown(pts, tables, fpts, fcum, foff, fit)
    return fpts, fcum, foff, fit


# -- re-timed paths (robustness rollouts) --------------------------------------------


def pair_extremes_timed(tables: Tables, pts: np.ndarray, off: np.ndarray, times: np.ndarray,
                        dep: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Closest approach and largest distance of every pair, for paths flown on any timing.

    The planning kernel moves each platform at one constant speed.  A platform that
    instead passes its path points at given times (constant speed *per segment*) is,
    at every moment, where a unit-speed platform would be whose arc-length coordinate
    is that time: within a segment both positions are linear in time between the same
    two points at the same two moments.  So the continuous check of the planning kernel
    (:func:`_pairs_continuous`, breakpoints and closed-form minima included) runs
    unchanged on ``cum = times`` and ``speed = 1``.

    Parameters
    ----------
    tables : Tables, whose pairs (``pair_i``, ``pair_j``) are measured; its speeds and
        broad phase are not used (every pair is measured exactly)
    pts : array (N, 2), metres, the checked paths (:func:`checked_paths`)
    off : int array (n + 1,), the platforms' first points in ``pts``
    times : array (R, N), seconds after its departure at which each platform passes
        each of its points, one row per timing (non-decreasing within a platform, 0 at
        its start)
    dep : array (R, n), seconds, the departures of each timing

    Returns
    -------
    dmin, tmin, dmax, tmax : arrays (R, P): metres, seconds, metres, seconds; the mission
    of a timing ends when its last platform arrives.
    """
    times = np.ascontiguousarray(np.atleast_2d(times), dtype=np.float64)
    dep = np.ascontiguousarray(np.atleast_2d(dep), dtype=np.float64)
    n = off.shape[0] - 1
    tb = tables._replace(speed=np.ones(n), broad=0)
    shape = (times.shape[0], tables.pair_i.shape[0])
    dmin, tmin, dmax, tmax = (np.empty(shape) for _ in range(4))
    _pairs_timed(np.ascontiguousarray(pts, dtype=np.float64), times, np.ascontiguousarray(off, dtype=np.int64),
                 dep, tb, dmin, tmin, dmax, tmax)
    return dmin, tmin, dmax, tmax


@njit(cache=True)
def _pairs_timed(pts, times, off, dep, tb, dmin, tmin, dmax, tmax):
    box = np.empty((0, SLABS, 4))  # no broad phase: every pair measured
    skip = np.zeros(tb.pair_i.shape[0], dtype=np.bool_)
    n = off.shape[0] - 1
    for r in range(times.shape[0]):
        t_end = 0.0
        for p in range(n):
            t_end = max(t_end, dep[r, p] + times[r, off[p + 1] - 1])
        _pairs_continuous(pts, times[r], off, dep[r], tb.speed, t_end, tb, box, skip, dmin[r], tmin[r], dmax[r],
                          tmax[r])


def kernels_cached(parallel: bool = False) -> bool:
    """Whether numba's on-disk cache holds the kernels a run calls from Python.

    Cheap (it reads their cache index files, no compiling): False means the first
    call will compile them, which takes a minute or so.  An entry counts only when it
    was made by this numba for this source file and this function's bytecode; a cache
    made on another CPU is not told apart (numba then compiles anyway).  When numba's
    cache cannot be read this way (another numba), the answer is True: say nothing
    rather than something wrong.

    Parameters
    ----------
    parallel : include the multi-threaded pass (``workers > 1``)
    """
    from .timeline import departures_into as timeline_departures

    entry = [_measure, _build_paths, _build_flown, arc_step, timeline_departures]
    if parallel:
        entry.append(_measure_parallel)
    try:
        for kernel in entry:
            code = hashlib.sha256(kernel.py_func.__code__.co_code).hexdigest()
            index = kernel._cache._cache_file._load_index()  # {(sig, machine, (code hash, ...)): file}
            if not any(key[2][0] == code for key in index):
                return False
    except Exception:  # numba's cache internals moved: do not guess
        return True
    return True
