"""The swarm scenario generator of the scaling benchmark (benchmarks/scale_scenarios.py)."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest
import shapely

import swarmplan
from swarmplan.bound import lower_bound

_PATH = Path(__file__).parents[1] / "benchmarks" / "scale_scenarios.py"
_spec = importlib.util.spec_from_file_location("scale_scenarios", _PATH)
scale_scenarios = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(scale_scenarios)
make_swarm = scale_scenarios.make_swarm


def _by_domain(data: dict) -> dict[str, list[dict]]:
    out: dict[str, list[dict]] = {}
    for p in data["platforms"]:
        out.setdefault(p["domain"], []).append(p)
    return out


def _range(data: dict, d1: str, d2: str) -> float:
    r = data["communication_range_m"]
    return r.get(f"{d1}-{d2}", r.get(f"{d2}-{d1}"))


@pytest.mark.parametrize("n", [8, 64])
def test_loads_and_every_platform_has_a_route(n):
    data = make_swarm(n, 1)
    sc = swarmplan.load_scenario(data)
    assert len(sc.platforms) == n
    assert sum(p.domain == "air" for p in sc.platforms) == n // 2
    assert "crs" not in data and data["time_step_s"] == 5.0
    assert all(p.waypoints == 3 for p in sc.platforms)
    assert np.isfinite(lower_bound(sc).shortest_m).all()


def test_deterministic_and_same_map_for_every_size():
    a, b = make_swarm(32, 7), make_swarm(32, 7)
    assert a == b
    assert make_swarm(32, 8) != a
    small, large = make_swarm(8, 7), make_swarm(256, 7)
    for key in ("air", "sea"):
        assert small["domains"][key] == a["domains"][key] == large["domains"][key]


def test_parameter_ranges():
    for p in make_swarm(64, 2)["platforms"]:
        if p["domain"] == "air":
            assert 35 <= p["speed_mps"] <= 50 and 80 <= p["min_turn_radius_m"] <= 150
            assert 50 <= p["safety_radius_m"] <= 100
        else:
            assert 8 <= p["speed_mps"] <= 15 and 50 <= p["min_turn_radius_m"] <= 150
            assert 20 <= p["safety_radius_m"] <= 60


@pytest.mark.parametrize("n", [8, 64, 256])
def test_routes_cross_in_reversed_order(n):
    data = make_swarm(n, 3)
    for dom, ps in _by_domain(data).items():
        sy = np.array([p["start"][1] for p in ps])
        fy = np.array([p["finish"][1] for p in ps])
        assert len(set(sy)) == len(ps) and len(set(fy)) == len(ps)
        # The north-most start goes to the south-most finish, and so on.
        assert list(np.argsort(sy)) == list(np.argsort(-fy))
        assert all(p["start"][0] < p["finish"][0] for p in ps)  # west to east


@pytest.mark.parametrize("n", [8, 16, 64, 256])
def test_start_and_finish_configurations_are_feasible(n):
    data = make_swarm(n, 4)
    ps = data["platforms"]
    for end in ("start", "finish"):
        xy = np.array([p[end] for p in ps])
        d = np.hypot(xy[:, None, 0] - xy[None, :, 0], xy[:, None, 1] - xy[None, :, 1])
        for i in range(n):
            for j in range(i + 1, n):
                a, b = ps[i], ps[j]
                assert d[i, j] <= _range(data, a["domain"], b["domain"]), (end, a["id"], b["id"])
                if a["domain"] == b["domain"]:
                    assert d[i, j] >= a["safety_radius_m"] + b["safety_radius_m"], (end, a["id"], b["id"])
    # Link ranges follow the rule: at least 15 km.
    assert min(data["communication_range_m"].values()) >= 15000


def test_large_swarms_get_a_larger_area():
    base = make_swarm(256, 1)["domains"]["air"]["keep_in"]["points"][2]
    big = make_swarm(1024, 1)["domains"]["air"]["keep_in"]["points"][2]
    assert base == [40000.0, 30000.0]
    assert big == pytest.approx([80000.0, 60000.0])


def test_structural_break_breaks_a_link_at_the_start():
    data = make_swarm(16, 1, structural_break=True)
    sc = swarmplan.load_scenario(data)
    ps = data["platforms"]
    broken = [(a["id"], b["id"]) for k, a in enumerate(ps) for b in ps[k + 1:]
              if math.dist(a["start"], b["start"]) > _range(data, a["domain"], b["domain"])]
    assert broken
    # Only the start moved; the rest is the ordinary scenario.
    plain = make_swarm(16, 1)
    assert data["communication_range_m"] == plain["communication_range_m"]
    assert [p["start"] for p in ps[1:]] == [p["start"] for p in plain["platforms"][1:]]
    assert len(sc.platforms) == 16


def test_cli_writes_a_scenario(tmp_path):
    out = tmp_path / "s8.json"
    scale_scenarios.main(["8", "--seed", "3", "-o", str(out)])
    sc = swarmplan.load_scenario(out)
    assert len(sc.platforms) == 8
    assert not sc.layered


def test_cli_writes_layers_that_the_planner_assigns(tmp_path):
    out = tmp_path / "s8.json"
    scale_scenarios.main(["8", "--seed", "3", "--layers", "90,60", "-o", str(out)])
    sc = swarmplan.load_scenario(out)
    assert sc.domains["air"].altitude_layers_m == [60.0, 90.0] and sc.domains["air"].vertical_separation_m == 30.0
    p = swarmplan.plan(sc, seed=1, max_evaluations=200)
    alts = {pl["id"]: pl.get("altitude_m") for pl in p.platforms}
    aircraft = [pl.id for pl in sc.platforms if pl.domain == "air"]
    assert {alts[a] for a in aircraft} <= {60.0, 90.0} and None not in {alts[a] for a in aircraft}


# -- the "local" crossing layout ------------------------------------------------------


def test_local_is_deterministic_and_differs_from_mirror_only_in_the_finishes():
    a, b = make_swarm(64, 5, crossing="local"), make_swarm(64, 5, crossing="local")
    assert a == b
    mirror = make_swarm(64, 5)
    assert a["domains"] == mirror["domains"]
    assert [p["start"] for p in a["platforms"]] == [p["start"] for p in mirror["platforms"]]
    assert sorted(p["finish"] for p in a["platforms"]) == sorted(p["finish"] for p in mirror["platforms"])
    assert [p["finish"] for p in a["platforms"]] != [p["finish"] for p in mirror["platforms"]]
    for key in ("speed_mps", "min_turn_radius_m", "safety_radius_m"):
        assert [p[key] for p in a["platforms"]] == [p[key] for p in mirror["platforms"]]
    # Small domains are one block: the same as the mirror layout (but the name).
    small, small_mirror = make_swarm(16, 5, crossing="local"), make_swarm(16, 5)
    assert small["platforms"] == small_mirror["platforms"]
    assert small["communication_range_m"] == small_mirror["communication_range_m"]


def test_unknown_crossing_is_refused():
    with pytest.raises(ValueError, match="crossing"):
        make_swarm(8, 1, crossing="diagonal")


@pytest.mark.parametrize("n", [32, 64, 256])
def test_local_routes_cross_within_blocks_only(n):
    data = make_swarm(n, 3, crossing="local")
    for dom, ps in _by_domain(data).items():
        sy = np.array([p["start"][1] for p in ps])
        fy = np.array([p["finish"][1] for p in ps])
        assert list(np.argsort(-sy, kind="stable")) == list(range(len(ps)))  # listed north to south
        assert all(p["start"][0] < p["finish"][0] for p in ps)  # west to east
        blocks = scale_scenarios.local_blocks(np.arange(len(ps)))
        assert len(blocks) > 1 and all(4 <= len(b) <= 8 for b in blocks)
        assert sorted(np.concatenate(blocks).tolist()) == list(range(len(ps)))
        for b in blocks:
            # The block's finishes are its starts' y values, in reversed order: routes cross.
            assert sorted(fy[b]) == sorted(sy[b])
            assert list(np.argsort(sy[b])) == list(np.argsort(-fy[b]))
        # ... and only there: each block's routes stay in its own y band.
        # (blocks run north to south: each lies wholly south of the one before it).
        assert all(sy[b].max() < sy[a].min() for a, b in zip(blocks[:-1], blocks[1:]))


@pytest.mark.parametrize("n", [16, 64, 256])
def test_local_start_and_finish_configurations_are_feasible(n):
    data = make_swarm(n, 4, crossing="local")
    ps = data["platforms"]
    for end in ("start", "finish"):
        xy = np.array([p[end] for p in ps])
        d = np.hypot(xy[:, None, 0] - xy[None, :, 0], xy[:, None, 1] - xy[None, :, 1])
        rng = np.array([[_range(data, a["domain"], b["domain"]) for b in ps] for a in ps])
        same = np.array([[a["domain"] == b["domain"] for b in ps] for a in ps])
        safe = np.array([p["safety_radius_m"] for p in ps])
        assert (d <= rng).all(), end
        off = same & ~np.eye(n, dtype=bool)
        assert (d[off] >= (safe[:, None] + safe[None, :])[off]).all(), end
    assert min(data["communication_range_m"].values()) >= 15000


def test_local_link_ranges_follow_the_routes_rule():
    data = make_swarm(64, 1, crossing="local")
    starts, finishes, speeds = {}, {}, {}
    for dom, ps in _by_domain(data).items():
        starts[dom] = np.array([p["start"] for p in ps])
        finishes[dom] = np.array([p["finish"] for p in ps])
        speeds[dom] = np.array([p["speed_mps"] for p in ps])
    assert data["communication_range_m"] == scale_scenarios.link_ranges(starts, finishes, speeds)


def test_local_loads_and_has_few_straight_line_conflicts():
    from swarmplan.problem import Problem

    data = make_swarm(64, 1, crossing="local")
    sc = swarmplan.load_scenario(data)
    assert len(sc.platforms) == 64 and data["name"] == "swarm-64-seed1-local"
    assert np.isfinite(lower_bound(sc).shortest_m).all()
    problem = Problem(sc)
    x = problem.encode([np.linspace(p.start, p.finish, p.waypoints + 2) for p in sc.platforms])
    ev = problem.evaluate(x[None], exact=True)
    assert not (ev.pair_link[0] > 0).any()
    # Far fewer conflicts than the central knot of the mirror layout (6 vs 30 for seed 1).
    assert (ev.pair_collision[0] > 0).sum() <= 12


def test_cli_writes_a_local_scenario(tmp_path):
    out = tmp_path / "s32.json"
    scale_scenarios.main(["32", "--seed", "2", "--crossing", "local", "-o", str(out)])
    sc = swarmplan.load_scenario(out)
    assert len(sc.platforms) == 32
    assert swarmplan.load_scenario(make_swarm(32, 2, crossing="local")).platforms == sc.platforms


@pytest.mark.parametrize("crossing", ["mirror", "local"])
def test_strait_has_its_narrows_and_every_vehicle_a_route(crossing):
    """The chokepoint layout: two headlands leave the strait's gap, the no-fly circle lies
    on the aircraft's straight lines, every vehicle has a route, starts and finishes hold
    every separation and link, and routes cross in reversed order."""
    data = scale_scenarios.make_strait(64, 2, crossing=crossing)
    sc = swarmplan.load_scenario(data)
    assert len(sc.platforms) == 64 and "tolerance" not in data
    assert np.isfinite(lower_bound(sc).shortest_m).all()
    sea = shapely.Polygon(data["domains"]["sea"]["keep_in"]["points"])
    mid = data["domains"]["air"]["keep_in"]["points"][2][0] / 2
    crossing_line = sea.intersection(shapely.LineString([(mid, -1), (mid, 1e6)]))
    assert crossing_line.length == pytest.approx(scale_scenarios.STRAIT_GAP_M)  # the narrows
    (zone,) = data["domains"]["air"]["keep_out"]
    air = [p for p in data["platforms"] if p["domain"] == "air"]
    hit = sum(shapely.LineString([p["start"], p["finish"]]).distance(shapely.Point(zone["center"])) < zone["radius"]
              for p in air)
    assert hit >= (len(air) // 4 if crossing == "mirror" else 2)  # on the straight lines
    for p in data["platforms"]:
        assert p["safety_radius_m"] == 100 and p["waypoints"] == (2 if p["domain"] == "air" else 3)
    for ps in _by_domain(data).values():
        sy, fy = np.array([p["start"][1] for p in ps]), np.array([p["finish"][1] for p in ps])
        if crossing == "mirror":
            assert list(np.argsort(sy)) == list(np.argsort(-fy))
    assert scale_scenarios.make_strait(64, 2, crossing=crossing) == data  # deterministic
    from swarmplan.planner import structural_failures

    assert structural_failures(sc) == []  # starts and finishes hold every separation and link, envelope too


def test_strait_writes_the_envelope_and_the_layer_hook():
    plain = scale_scenarios.make_strait(16, 1)
    knife = scale_scenarios.make_strait(16, 1, tolerance=(0, 0))
    assert knife["tolerance"] == {"delay_s": 0.0, "speed_pct": 0.0}
    tol = swarmplan.load_scenario(knife).tolerance
    assert (tol.delay_s, tol.speed_pct) == (0, 0)
    layered = scale_scenarios.make_strait(16, 1, altitude_layers_m=[120, 60, 90])
    air = layered["domains"]["air"]
    assert air["altitude_layers_m"] == [60.0, 90.0, 120.0] and air["vertical_separation_m"] == 30.0
    assert "altitude_m" not in air
    sc = swarmplan.load_scenario(layered)
    assert sc.domains["air"].layered and sc.domains["air"].vertical_separation_m == 30.0
    for d in (knife, layered):  # nothing else changes
        d.pop("tolerance", None)
        for key in ("altitude_layers_m", "vertical_separation_m"):
            d["domains"]["air"].pop(key, None)
        d["domains"]["air"].setdefault("altitude_m", plain["domains"]["air"]["altitude_m"])
        assert d == plain
