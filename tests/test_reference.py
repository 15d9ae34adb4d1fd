"""The compiled population evaluation agrees with the scalar reference, constraint by constraint."""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import reference
import swarmplan
from builders import lake_plan, notched, straight_x
from swarmplan.constraints import NO_FENCE, flown_paths
from swarmplan.problem import CONSTRAINTS, Problem

LENGTH_RTOL = 1e-9
VIOL_ATOL = 1e-6  # metres
VIOL_RTOL = 1e-6
BAND = 1e-6  # metres: a violation this small may be zero on the other side


@functools.lru_cache(maxsize=None)
def _case(name: str, time_check: str, mode: str = "polyline", clearance: float = 0.0):
    """(scenario, problem, base candidates to perturb) for one scenario and configuration."""
    if name == "lake":
        sc = swarmplan.load_scenario(None)
        good = [lake_plan("discrete")]
    else:
        sc = swarmplan.load_scenario(notched())
        good = [_notched_plan()]
    problem = Problem(sc, time_check=time_check, constraint_mode=mode, clearance_m=clearance)
    bases = [straight_x(problem)] + [problem.encode(p.paths) for p in good]
    return sc, problem, bases


@functools.lru_cache(maxsize=None)
def _notched_plan():
    return swarmplan.plan(notched(), seed=1, generations=150, population=60, time_check="continuous")


def candidates(name: str, *config):
    """A batch of candidates: uniform in the bounds, or a straight / planned path plus noise."""
    _, problem, bases = _case(name, *config)
    lo, hi, D = problem.lower, problem.upper, problem.dim
    uniform = st.lists(st.floats(0.0, 1.0), min_size=D, max_size=D).map(lambda u: lo + np.asarray(u) * (hi - lo))
    near = st.builds(lambda base, scale, n: base + scale * np.asarray(n),
                     st.sampled_from(bases), st.sampled_from([0.0, 1.0, 20.0, 200.0, 1500.0]),
                     st.lists(st.floats(-1.0, 1.0), min_size=D, max_size=D))
    return st.lists(st.one_of(uniform, near, near), min_size=1, max_size=4)


def assert_broad_phase_is_exact(ev_exact, ev_broad) -> None:
    """The search's broad phase skips pairs only when they are provably clear: same
    violations, and the bounds it reports for skipped pairs hold."""
    np.testing.assert_array_equal(ev_broad.pair_collision, ev_exact.pair_collision)
    np.testing.assert_array_equal(ev_broad.pair_link, ev_exact.pair_link)
    np.testing.assert_array_equal(ev_broad.feasible, ev_exact.feasible)
    skipped = np.isnan(ev_broad.raw.tmin)
    assert (ev_broad.raw.dmin[skipped] <= ev_exact.raw.dmin[skipped] + 1e-9).all()
    assert (ev_broad.raw.dmax[skipped] >= ev_exact.raw.dmax[skipped] - 1e-9).all()
    np.testing.assert_array_equal(ev_broad.raw.dmin[~skipped], ev_exact.raw.dmin[~skipped])


def _dedup(points) -> np.ndarray:
    """Points without the ones less than a nanometre from their predecessor."""
    pts = np.asarray(points, dtype=float)
    keep = np.r_[True, np.hypot(*np.diff(pts, axis=0).T) > 1e-9]
    return pts[keep]


def assert_agrees(sc, problem: Problem, X: np.ndarray) -> None:
    ev = problem.evaluate(X, exact=True)
    broad = Problem(sc, time_check=problem.time_check, constraint_mode=problem.constraint_mode,
                    clearance_m=problem.clearance, broad_phase=True)  # small scenarios: forced on
    assert_broad_phase_is_exact(ev, broad.evaluate(X))
    ids = [p.id for p in sc.platforms]
    for b, x in enumerate(X):
        ref = reference.evaluate(sc, x, problem.time_check, problem.constraint_mode, problem.clearance,
                                 problem.arc_tol)
        flown = flown_paths(problem.tables, x)[0] if problem.flyable else None
        fence_costs = ref.fence_costs
        if problem.flyable:
            # The flown paths agree (up to the sub-nanometre chords where two shrunk turns
            # meet, which either side may or may not produce) ...
            for k, pid in enumerate(ids):
                mine, theirs = _dedup(flown[k]), _dedup(ref.checked[k][0])
                assert mine.shape == theirs.shape, f"candidate {b}, {pid}: flown path points"
                np.testing.assert_allclose(mine, theirs, rtol=0, atol=1e-6, err_msg=f"candidate {b}, {pid} flown path")
            # ... and the fences are judged on the kernel's chords, those tiny ones included.
            fence_costs = [reference.path_fence_costs(flown[k], ref.domains[p.domain])
                           for k, p in enumerate(sc.platforms)]
        np.testing.assert_allclose(ev.raw.length[b], ref.length, rtol=LENGTH_RTOL, err_msg="length")
        np.testing.assert_allclose(ev.travel_time[b], ref.travel_time, rtol=LENGTH_RTOL, err_msg="travel time")
        assert ev.att[b] == pytest.approx(ref.att, rel=LENGTH_RTOL)
        for q, pr in enumerate(ref.pairs):
            where = f"candidate {b}, pair {ids[pr.i]}-{ids[pr.j]}"
            assert ev.raw.dmin[b, q] == pytest.approx(pr.dmin, abs=VIOL_ATOL, rel=VIOL_RTOL), where
            assert ev.raw.dmax[b, q] == pytest.approx(pr.dmax, abs=VIOL_ATOL, rel=VIOL_RTOL), where
            assert ev.pair_collision[b, q] == pytest.approx(pr.collision, abs=VIOL_ATOL, rel=VIOL_RTOL), where
            assert ev.pair_link[b, q] == pytest.approx(pr.link, abs=VIOL_ATOL, rel=VIOL_RTOL), where
            # the moments failure messages give: the reference's distance then is the extreme
            # (ties, e.g. both waiting at their starts, may pick another moment)
            for t, d, what in ((ev.raw.tmin[b, q], pr.dmin, "tmin"), (ev.raw.tmax[b, q], pr.dmax, "tmax")):
                assert 0.0 <= t <= max(ref.travel_time) * (1 + 1e-12), f"{where} {what}"
                assert ref.distance(q, t) == pytest.approx(d, abs=VIOL_ATOL, rel=VIOL_RTOL), f"{where} {what}"
                if problem.time_check == "discrete":  # a detection time
                    k = t / sc.time_step_s
                    assert abs(k - round(k)) < 1e-9 or t == pytest.approx(max(ref.travel_time)), f"{where} {what}"
        for k, pid in enumerate(ids):
            # eq. 9's arccos is ill-conditioned near alpha = 0: the reference's alpha is off by
            # up to ~sqrt(eps), so rho by up to ~1e-8 of the legs' length.
            legs = max(math.dist(p, q) for p, q in zip(ref.paths[k], ref.paths[k][1:]))
            turn_atol = VIOL_ATOL + 1e-7 * legs
            rho_k, rho_r = ev.raw.rho_min[b, k], ref.rho_min[k]
            if rho_r < 1e6:  # beyond that, straight on: both are huge or infinite
                assert rho_k == pytest.approx(rho_r, abs=turn_atol, rel=1e-6), f"candidate {b}, {pid} rho_min"
            # the waypoint failure messages name: its radius is the smallest (straight on,
            # both radii are huge or infinite and either waypoint, or none, may be named)
            wp = int(ev.raw.rho_wp[b, k])
            if rho_r < 1e6:
                path = ref.paths[k]
                assert 1 <= wp <= len(path) - 2, f"candidate {b}, {pid} rho_wp {wp}"
                rho_at = reference.inscribed_radius(path[wp - 1], path[wp], path[wp + 1])
                assert rho_at == pytest.approx(rho_r, abs=turn_atol, rel=1e-6), f"candidate {b}, {pid} rho_wp {wp}"
            elif ref.rho_wp[k] == -1:
                assert wp == -1 or rho_k >= 1e6, f"candidate {b}, {pid} rho_wp {wp}"
            # the fence and segment failure messages name: the worst single violation
            costs = fence_costs[k]
            worst = max(costs.values(), default=0.0)
            fence, seg = int(ev.raw.geo_fence[b, k]), int(ev.raw.geo_seg[b, k])
            if worst > BAND:
                assert fence != NO_FENCE, f"candidate {b}, {pid}: no worst fence, reference {worst}"
                # the segment as the kernel numbers it (flown paths: its points may differ from
                # the reference's by a repeated point, which shifts the numbering)
                pts = flown[k] if problem.flyable else ref.checked[k][0]
                got = reference.segment_fence_costs(tuple(pts[seg]), tuple(pts[seg + 1]),
                                                    ref.domains[sc.platforms[k].domain]).get(fence, 0.0)
                assert got == pytest.approx(worst, abs=VIOL_ATOL, rel=VIOL_RTOL), \
                    f"candidate {b}, {pid}: fence {fence} segment {seg}, reference {max(costs, key=costs.get)}"
            elif worst == 0.0 and ev.raw.geofence[b, k] == 0.0:
                assert fence == NO_FENCE and seg == -1, f"candidate {b}, {pid}: fence {fence} segment {seg}"
            for c, name in enumerate(CONSTRAINTS):
                kv, rv = float(ev.violation[b, k, c]), ref.violation[k][name]
                if name == "geofence":
                    rv = sum(costs.values())
                where = f"candidate {b}, {pid} {name}: kernel {kv!r}, reference {rv!r}"
                atol = turn_atol if name == "turning" else VIOL_ATOL
                assert kv == pytest.approx(rv, abs=atol, rel=VIOL_RTOL), where
                if (kv > 0.0) != (rv > 0.0):
                    assert max(kv, rv) <= BAND, where
        if bool(ev.feasible[b]) != ref.feasible:
            worst = max(max(*v.values(), sum(fence_costs[k].values())) for k, v in enumerate(ref.violation))
            assert worst <= BAND, f"candidate {b}: feasible {ev.feasible[b]} vs reference {ref.feasible}"


#: (scenario, time check, constraint mode, clearance): the paper's configurations, the
#: flown paths, and the clearance the planner keeps (``clearance_m``).
CONFIGS = [(name, tc, "polyline", 0.0) for name in ("lake", "notched") for tc in ("continuous", "discrete")] + [
    ("lake", "continuous", "flyable", 0.0), ("notched", "discrete", "flyable", 0.0),
    ("notched", "continuous", "flyable", 0.01), ("lake", "continuous", "polyline", 0.01),
    ("notched", "discrete", "polyline", 0.01),
]


@pytest.mark.parametrize("config", CONFIGS, ids=lambda c: "-".join(map(str, c)))
def test_kernel_matches_reference(config):
    name = config[0]
    sc, problem, _ = _case(*config)
    examples = 50 if config[2:] == ("polyline", 0.0) else 30

    @settings(max_examples=examples, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(batch=candidates(*config))
    def check(batch):
        assert_agrees(sc, problem, np.array(batch))

    check()



@pytest.mark.parametrize("config", [("notched", "discrete", "polyline", 0.01), ("notched", "discrete", "flyable", 0.0),
                                    ("notched", "continuous", "flyable", 0.01)], ids=lambda c: "-".join(map(str, c)))
def test_waypoints_a_denormal_from_the_box_corner(config):
    # Saved examples that failed: S1's two waypoints at the box corner (0, 0), 0.0143 m
    # (0.714 m flyable) outside the shrunk keep-in, the second moved up by 2e-307 m.  That
    # leg (and the flown chords around it) is a piece outside, costing its depth; the kernel
    # took its length as sqrt(dx^2 + dy^2) = 0 (underflow) and counted nothing.
    sc, problem, _ = _case(*config)
    lo, hi = problem.lower, problem.upper
    u = np.zeros(problem.dim)
    u[3] = 2.225073858507e-311
    X = np.array([lo, lo + u * (hi - lo)])
    assert_agrees(sc, problem, X)
    ev = problem.evaluate(X, exact=True)
    depth = math.dist((0.0, 0.0), (problem.clearance + (problem.arc_tol if problem.flyable else 0.0)) * 1.01 * np.ones(2))
    assert ev.violation[1, 0, 0] > ev.violation[0, 0, 0] + 0.99 * depth  # at least the moved leg counts

@pytest.mark.parametrize("time_check", ["continuous", "discrete"])
@pytest.mark.parametrize("name", ["lake", "notched"])
def test_reference_sees_feasible_and_infeasible(name, time_check):
    """The candidate mix exercises both outcomes: the planned paths hold, straight lines fail."""
    sc, problem, bases = _case(name, time_check)
    straight, planned = bases[0], bases[-1]
    assert not reference.evaluate(sc, straight, time_check).feasible
    if time_check == "discrete" or name == "notched":
        assert reference.evaluate(sc, planned, time_check).feasible
    assert_agrees(sc, problem, np.array([straight, planned]))


def test_reference_circle_chord_is_exact():
    # A buffer is an inscribed polygon; the reference computes the chord analytically.
    assert reference.segment_in_circle((-10, 0), (10, 0), (0, 0), 5) == pytest.approx(10.0, abs=1e-12)
    assert reference.segment_in_circle((-10, 4), (10, 4), (0, 0), 5) == pytest.approx(6.0, abs=1e-12)
    assert reference.segment_in_circle((-10, 5), (10, 5), (0, 0), 5) == 0.0  # tangent
    assert reference.segment_in_circle((0, 0), (10, 0), (0, 0), 5) == pytest.approx(5.0, abs=1e-12)


def test_reference_inscribed_radius():
    assert reference.inscribed_radius((0, 0), (1000, 0), (1000, 1000)) == pytest.approx(1000.0)
    assert reference.inscribed_radius((0, 0), (1000, 0), (2000, 0)) > 1e12
    assert reference.inscribed_radius((0, 0), (1000, 0), (0, 0)) == pytest.approx(0.0, abs=1e-9)


def test_segment_hugging_the_keep_in_edge_is_inside():
    # The kernel used to count this segment as 0.105 m outside: its midpoint rounds onto the
    # edge y = 10000, which the half-open crossing-number test puts outside.  A piece within
    # the on-edge tolerance of the boundary is on it (geometry.segment_polygon_length).
    sc, problem, _ = _case("notched", "continuous")
    u = np.array([0, 0, 0, 0, 0, 0, 1, 1, 0.9999895095825195, 0.9999999999999999, 0, 0, 0, 0, 0, 0, 0, 0.0])
    x = problem.lower + u * (problem.upper - problem.lower)
    ref = reference.evaluate(sc, x)
    # S3 runs along the top edge y = 10000 from the corner, just inside it (by 2e-12 m)
    assert reference.segment_geofence(ref.paths[2][1], ref.paths[2][2], sc.domains["sea"]) == 0.0
    assert_agrees(sc, problem, x[None])


@pytest.mark.parametrize("corner", [(5000.0, 4000.0), (9500.0, 8100.0)], ids=["arc fits", "hairpin"])
def test_flyable_repeated_waypoint_on_notched(corner):
    # S1's two waypoints exactly equal (as bound clipping can make them): once judged as two
    # corners each with a zero-length leg, so no arc and no misfit.  It is one corner: every
    # measurement equals that of the scenario where S1 has that single waypoint.
    sc, problem, _ = _case("notched", "continuous", "flyable")
    x = straight_x(problem)
    x[0:4] = [*corner, *corner]
    d1 = notched()
    d1["platforms"][0]["waypoints"] = 1
    sc1 = swarmplan.load_scenario(d1)
    problem1 = Problem(sc1, time_check="continuous", constraint_mode="flyable")
    x1 = np.r_[corner, x[4:]]
    ev, ev1 = problem.evaluate(x[None], exact=True), problem1.evaluate(x1[None], exact=True)
    for name in ("length", "geofence", "turning", "dmin", "tmin", "dmax", "tmax"):
        np.testing.assert_allclose(getattr(ev.raw, name), getattr(ev1.raw, name), rtol=1e-12, atol=1e-9, err_msg=name)
    np.testing.assert_allclose(flown_paths(problem.tables, x)[0][0], flown_paths(problem1.tables, x1)[0][0],
                               rtol=0, atol=1e-9)
    r = float(problem.tables.turn_r[0])
    to_corner = np.hypot(*(flown_paths(problem.tables, x)[0][0] - np.asarray(corner)).T).min()
    if corner == (5000.0, 4000.0):  # a right angle: the arc passes r (sqrt 2 - 1) from it
        assert ev.violation[0, 0, 1] == 0.0
        assert to_corner == pytest.approx(r * (math.sqrt(2.0) - 1.0), abs=problem.arc_tol)
    else:
        assert ev.violation[0, 0, 1] > 1000.0 and not ev.feasible[0] and to_corner > 1.0
    assert_agrees(sc, problem, x[None])
