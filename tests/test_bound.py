"""The ATT lower bound: exact on hand cases, never above a feasible plan."""

from __future__ import annotations

import math

import numpy as np
import pytest

import swarmplan
from swarmplan.bound import lower_bound
from swarmplan.problem import Problem
from swarmplan.seeding import seed_population

SQUARE = [[400, 400], [600, 400], [600, 600], [400, 600]]


def one_boat(keep_out=(), keep_in=None, start=(100, 500), finish=(900, 500), waypoints=1, speed=10.0):
    """A one-platform sea scenario in a 1 km box (dict form)."""
    keep_in = keep_in or {"type": "polygon", "points": [[0, 0], [1000, 0], [1000, 1000], [0, 1000]]}
    return swarmplan.load_scenario({
        "time_step_s": 5.0,
        "domains": {"sea": {"keep_in": keep_in, "keep_out": list(keep_out)}},
        "platforms": [{"id": "B", "domain": "sea", "start": list(start), "finish": list(finish),
                       "speed_mps": speed, "min_turn_radius_m": 1, "safety_radius_m": 1,
                       "waypoints": waypoints}],
    })


def polygon(points):
    return {"type": "polygon", "points": points}


def test_straight_line_when_nothing_blocks():
    b = lower_bound(one_boat())
    assert b.shortest_m[0] == pytest.approx(800.0)
    assert b.att_lower_bound_s == pytest.approx(80.0)
    assert b.bends() == [0]


def test_goes_around_a_square_island_via_two_corners():
    b = lower_bound(one_boat([polygon(SQUARE)]))
    assert b.shortest_m[0] == pytest.approx(2 * math.hypot(300, 100) + 200)
    corners = b.paths[0][1:-1]
    assert len(corners) == 2 and set(map(tuple, corners)) in ({(400, 600), (600, 600)}, {(400, 400), (600, 400)})


def test_concave_keep_in_wraps_its_reflex_corner():
    # A U-shaped lake: start in the left arm, finish in the right arm, around (500, 600)... (500, 1000).
    u = polygon([[0, 0], [1000, 0], [1000, 1000], [600, 1000], [600, 300], [400, 300], [400, 1000], [0, 1000]])
    b = lower_bound(one_boat(keep_in=u, start=(200, 800), finish=(800, 800)))
    assert b.shortest_m[0] == pytest.approx(2 * math.hypot(200, 500) + 200)


def test_circle_keep_out_stays_a_true_bound_and_is_tight():
    r, d = 200.0, 400.0
    b = lower_bound(one_boat([{"type": "circle", "center": [500, 500], "radius": r}]))
    # Exact shortest path: two tangents and the arc between the tangent points.
    exact = 2 * math.sqrt(d**2 - r**2) + r * (math.pi - 2 * math.acos(r / d))
    assert b.shortest_m[0] <= exact
    assert b.shortest_m[0] >= 0.999 * exact


def test_circle_keep_in_does_not_shorten_or_lengthen_a_clear_line():
    disc = {"type": "circle", "center": [500, 500], "radius": 450}
    b = lower_bound(one_boat(keep_in=disc))
    assert b.shortest_m[0] == pytest.approx(800.0)


def test_disconnected_gives_infinity():
    wall = polygon([[450, -10], [550, -10], [550, 1010], [450, 1010]])
    b = lower_bound(one_boat([wall]))
    assert math.isinf(b.shortest_m[0])


@pytest.mark.parametrize("fence", [polygon(SQUARE), {"type": "circle", "center": [500, 480], "radius": 150}])
def test_never_above_any_fence_respecting_polyline(fence):
    """Paths that clear the fences, random and close to the optimum, are never shorter."""
    sc = one_boat([fence], waypoints=3)
    bound = lower_bound(sc).shortest_m[0]
    problem = Problem(sc)
    rng = np.random.default_rng(7)
    near = seed_population(problem, 5000, rng, jitter=0.02)
    X = np.vstack([near, rng.uniform(problem.lower, problem.upper, size=(5000, problem.dim))])
    ev = problem.evaluate(X)
    clear = ev.raw.geofence[:, 0] <= 0.0
    assert clear.sum() > 1000
    assert ev.raw.length[clear, 0].min() >= bound - 1e-9
    assert ev.raw.length[clear, 0].min() <= 1.02 * bound  # and the bound is not loose


def test_plan_reports_bound_and_gap(lake):
    p = swarmplan.plan(lake, seed=3, algorithm="lshade", generations=60)
    b = p.bound
    assert p.feasible
    assert b["att_lower_bound_s"] <= p.att_s
    assert b["gap_s"] == pytest.approx(p.att_s - b["att_lower_bound_s"])
    assert b["gap_pct"] == pytest.approx(100 * b["gap_s"] / b["att_lower_bound_s"])
    assert [q["id"] for q in b["per_platform"]] == [q.id for q in lake.platforms]
    # Each platform's travel time is at least its shortest-path time.
    for q, plat in zip(b["per_platform"], p.platforms):
        assert plat["travel_time_s"] >= q["time_s"] - 1e-9
    assert swarmplan.Plan.from_dict(p.to_dict()).bound["att_lower_bound_s"] == b["att_lower_bound_s"]
