"""Seeding from shortest paths, and ``waypoints="auto"``."""

from __future__ import annotations

import numpy as np
import pytest

import swarmplan
from swarmplan.problem import Problem
from swarmplan.seeding import auto_waypoints, fit_waypoints, merged_corners, seed_paths, seed_population
from test_bound import SQUARE, one_boat, polygon

AROUND = np.array([[100, 500], [400, 600], [600, 600], [900, 500]], dtype=float)


def test_fit_merges_two_corners_into_the_meeting_point_of_the_legs():
    (wp,) = fit_waypoints(AROUND, 1)
    # Legs y = 500 + x/3 - 100/3 and its mirror meet on x = 500.
    np.testing.assert_allclose(wp, [500, 500 + 400 / 3])
    sc = one_boat([polygon(SQUARE)], waypoints=1)
    ev = Problem(sc).evaluate(wp[None, :])
    assert ev.raw.geofence[0, 0] == 0.0  # the merged corner still clears the island


def test_fit_adds_points_on_the_longest_legs_and_keeps_corners():
    wps = fit_waypoints(AROUND, 4)
    assert wps.shape == (4, 2)
    assert {(400, 600), (600, 600)} <= set(map(tuple, wps))
    assert fit_waypoints(AROUND, 0).shape == (0, 2)


def test_merged_corners_counts_a_circle_once():
    sc = one_boat([{"type": "circle", "center": [500, 500], "radius": 200}])
    (path,) = seed_paths(sc)
    assert len(path) - 2 > 3  # the polygon of the circle has many corners
    assert len(merged_corners(path, 0.05 * 800)) == 3


def test_seed_population_shape_bounds_and_determinism(lake):
    problem = Problem(lake)
    a = seed_population(problem, 40, np.random.default_rng(3))
    b = seed_population(problem, 40, np.random.default_rng(3))
    assert a.shape == (40, problem.dim)
    assert (a >= problem.lower).all() and (a <= problem.upper).all()
    np.testing.assert_array_equal(a, b)
    # The first seed is the fitted shortest paths: close to the bound, geo-fences clear.
    ev = problem.evaluate(a[:1])
    assert (ev.raw.geofence[0] == 0.0).all()
    assert ev.att[0] < 1.02 * swarmplan.plan(lake, generations=0).bound["att_lower_bound_s"]


def test_auto_waypoints_copies_the_scenario(lake):
    auto = auto_waypoints(lake)
    assert [p.waypoints for p in lake.platforms] == [1, 2, 1, 1, 2, 1, 2]  # unchanged
    counts = [p.waypoints for p in auto.platforms]
    assert all(n >= 1 for n in counts) and counts != [1, 2, 1, 1, 2, 1, 2]
    assert [p.id for p in auto.platforms] == [p.id for p in lake.platforms]
    assert auto_waypoints(one_boat()).platforms[0].waypoints == 1  # straight line: minimum 1


def test_plan_with_auto_waypoints(lake):
    p = swarmplan.plan(lake, seed=1, algorithm="lshade", generations=40, waypoints="auto")
    assert p.solver["waypoints"] == {q.id: q.waypoints for q in auto_waypoints(lake).platforms}
    assert [len(q["path"]) - 2 for q in p.platforms] == list(p.solver["waypoints"].values())
    with pytest.raises(swarmplan.ScenarioError, match="waypoints"):
        swarmplan.plan(lake, waypoints="many")
