"""Small scenarios as dicts, for the hand-computed and property tests.

Every builder returns a fresh dict in the contract form of ``docs/scenario-format.md``
so a test can break one field and load it with ``swarmplan.load_scenario(dict)``.
"""

from __future__ import annotations

import copy
import functools

import numpy as np

BIG = [[-50000.0, -50000.0], [50000.0, -50000.0], [50000.0, 50000.0], [-50000.0, 50000.0]]


def platform(pid: str, domain: str, start, finish, *, speed=10.0, turn=50.0, safety=50.0, waypoints=1) -> dict:
    return {"id": pid, "domain": domain, "start": list(start), "finish": list(finish), "speed_mps": speed,
            "min_turn_radius_m": turn, "safety_radius_m": safety, "waypoints": waypoints}


def open_water(platforms: list[dict], *, keep_out=(), keep_in=None, ranges=None, overrides=(),
               time_step=5.0, domain="sea") -> dict:
    """One domain, a huge square keep-in (or ``keep_in``), the given keep-outs; no links by default."""
    return {
        "name": "hand",
        "time_step_s": time_step,
        "domains": {domain: {"keep_in": keep_in or {"type": "polygon", "points": BIG},
                             "keep_out": list(keep_out)}},
        "communication_range_m": dict(ranges) if ranges is not None else {f"{domain}-{domain}": None},
        "communication_overrides": list(overrides),
        "platforms": platforms,
    }


def minimal() -> dict:
    """A valid two-platform, two-domain scenario used as the base of the loading tests."""
    return {
        "name": "minimal",
        "time_step_s": 5.0,
        "domains": {
            "sea": {"keep_in": {"type": "polygon", "points": [[0, 0], [1000, 0], [1000, 1000], [0, 1000]]},
                    "keep_out": [{"type": "circle", "center": [500, 500], "radius": 100},
                                 {"type": "polygon", "points": [[700, 700], [800, 700], [800, 800]]}]},
            "air": {"altitude_m": 300, "keep_in": {"type": "circle", "center": [500, 500], "radius": 2000}},
        },
        "communication_range_m": {"sea-sea": 5000, "air-sea": 5000, "air-air": 5000},
        "platforms": [
            platform("S1", "sea", [100, 100], [900, 900]),
            platform("A1", "air", [100, 900], [900, 100], speed=20.0),
        ],
    }


#: The concave sea keep-in of :func:`notched`: a square with a notch cut from the top.
NOTCHED_SEA = [[0, 0], [10000, 0], [10000, 10000], [6000, 10000], [6000, 4000], [4000, 4000],
               [4000, 10000], [0, 10000]]


def notched() -> dict:
    """Property-test scenario: concave sea keep-in, circle + polygon keep-outs, a circular
    air keep-in with a polygon keep-out, an override to a range and one to no link."""
    return {
        "name": "notched",
        "time_step_s": 4.0,
        "domains": {
            "sea": {"keep_in": {"type": "polygon", "points": NOTCHED_SEA},
                    "keep_out": [{"type": "circle", "center": [2000, 2000], "radius": 600},
                                 {"type": "polygon", "points": [[7500, 5500], [9000, 6000], [8000, 7200]]}]},
            "air": {"altitude_m": 400, "keep_in": {"type": "circle", "center": [5000, 5000], "radius": 7000},
                    "keep_out": [{"type": "polygon", "points": [[4200, 6200], [5800, 6200], [5800, 7800],
                                                                [4200, 7800]]},
                                 {"type": "circle", "center": [8000, 2500], "radius": 400}]},
        },
        "communication_range_m": {"sea-sea": 10000, "air-air": 12000, "sea-air": 11000},
        "communication_overrides": [{"between": ["A1", "S2"], "range_m": None},
                                    {"between": ["S3", "S1"], "range_m": 15000}],
        "platforms": [
            platform("S1", "sea", [1000, 8000], [9000, 8000], speed=8.0, turn=150, safety=150, waypoints=2),
            platform("S2", "sea", [1000, 1000], [9000, 1000], speed=10.0, turn=100, safety=120, waypoints=1),
            platform("S3", "sea", [9000, 3000], [1000, 5000], speed=7.0, turn=200, safety=100, waypoints=2),
            platform("A1", "air", [500, 5000], [9500, 5000], speed=20.0, turn=80, safety=100, waypoints=1),
            platform("A2", "air", [5000, 500], [5000, 9500], speed=25.0, turn=60, safety=100, waypoints=3),
        ],
    }


def straight_x(problem, jitter: float = 0.0, rng=None) -> np.ndarray:
    """Candidate whose waypoints are evenly spread on each start-finish line (plus noise)."""
    paths = []
    for p in problem.scenario.platforms:
        a, b = np.asarray(p.start, float), np.asarray(p.finish, float)
        f = np.linspace(0.0, 1.0, p.waypoints + 2)[:, None]
        paths.append(a + f * (b - a))
    x = problem.encode(paths)
    if jitter and rng is not None:
        x = x + rng.normal(0.0, jitter, x.shape)
    return x


@functools.lru_cache(maxsize=None)
def _lake_plan(time_check: str):
    import swarmplan

    return swarmplan.plan(None, seed=1, algorithm="sade", generations=150, time_check=time_check, penalty="paper")


def lake_plan(time_check: str = "discrete"):
    """The short paper-lake plan of the end-to-end test (computed once per session)."""
    return _lake_plan(time_check)


def fresh(d: dict) -> dict:
    return copy.deepcopy(d)
