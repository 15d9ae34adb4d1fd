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
from swarmplan.problem import CONSTRAINTS, Problem

LENGTH_RTOL = 1e-9
VIOL_ATOL = 1e-6  # metres
VIOL_RTOL = 1e-6
BAND = 1e-6  # metres: a violation this small may be zero on the other side


@functools.lru_cache(maxsize=None)
def _case(name: str, time_check: str):
    """(scenario, problem, base candidates to perturb) for one scenario and time check."""
    if name == "lake":
        sc = swarmplan.load_scenario(None)
        good = [lake_plan("discrete")]
    else:
        sc = swarmplan.load_scenario(notched())
        good = [_notched_plan()]
    problem = Problem(sc, time_check=time_check)
    bases = [straight_x(problem)] + [problem.encode(p.paths) for p in good]
    return sc, problem, bases


@functools.lru_cache(maxsize=None)
def _notched_plan():
    return swarmplan.plan(notched(), seed=1, generations=150, population=60, time_check="continuous")


def candidates(name: str, time_check: str):
    """A batch of candidates: uniform in the bounds, or a straight / planned path plus noise."""
    _, problem, bases = _case(name, time_check)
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


def assert_agrees(sc, problem: Problem, X: np.ndarray) -> None:
    ev = problem.evaluate(X, exact=True)
    assert_broad_phase_is_exact(ev, problem.evaluate(X))
    ids = [p.id for p in sc.platforms]
    for b, x in enumerate(X):
        ref = reference.evaluate(sc, x, problem.time_check)
        np.testing.assert_allclose(ev.raw.length[b], ref.length, rtol=LENGTH_RTOL, err_msg="length")
        np.testing.assert_allclose(ev.travel_time[b], ref.travel_time, rtol=LENGTH_RTOL, err_msg="travel time")
        assert ev.att[b] == pytest.approx(ref.att, rel=LENGTH_RTOL)
        for q, pr in enumerate(ref.pairs):
            where = f"candidate {b}, pair {ids[pr.i]}-{ids[pr.j]}"
            assert ev.raw.dmin[b, q] == pytest.approx(pr.dmin, abs=VIOL_ATOL, rel=VIOL_RTOL), where
            assert ev.raw.dmax[b, q] == pytest.approx(pr.dmax, abs=VIOL_ATOL, rel=VIOL_RTOL), where
            assert ev.pair_collision[b, q] == pytest.approx(pr.collision, abs=VIOL_ATOL, rel=VIOL_RTOL), where
            assert ev.pair_link[b, q] == pytest.approx(pr.link, abs=VIOL_ATOL, rel=VIOL_RTOL), where
        for k, pid in enumerate(ids):
            # eq. 9's arccos is ill-conditioned near alpha = 0: the reference's alpha is off by
            # up to ~sqrt(eps), so rho by up to ~1e-8 of the legs' length.
            legs = max(math.dist(p, q) for p, q in zip(ref.paths[k], ref.paths[k][1:]))
            turn_atol = VIOL_ATOL + 1e-7 * legs
            rho_k, rho_r = ev.raw.rho_min[b, k], ref.rho_min[k]
            if rho_r < 1e6:  # beyond that, straight on: both are huge or infinite
                assert rho_k == pytest.approx(rho_r, abs=turn_atol, rel=1e-6), f"candidate {b}, {pid} rho_min"
            for c, name in enumerate(CONSTRAINTS):
                kv, rv = float(ev.violation[b, k, c]), ref.violation[k][name]
                where = f"candidate {b}, {pid} {name}: kernel {kv!r}, reference {rv!r}"
                atol = turn_atol if name == "turning" else VIOL_ATOL
                assert kv == pytest.approx(rv, abs=atol, rel=VIOL_RTOL), where
                if (kv > 0.0) != (rv > 0.0):
                    assert max(kv, rv) <= BAND, where
        if bool(ev.feasible[b]) != ref.feasible:
            worst = max(max(v.values()) for v in ref.violation)
            assert worst <= BAND, f"candidate {b}: feasible {ev.feasible[b]} vs reference {ref.feasible}"


@pytest.mark.parametrize("time_check", ["continuous", "discrete"])
@pytest.mark.parametrize("name", ["lake", "notched"])
def test_kernel_matches_reference(name, time_check):
    sc, problem, _ = _case(name, time_check)

    @settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(batch=candidates(name, time_check))
    def check(batch):
        assert_agrees(sc, problem, np.array(batch))

    check()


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
