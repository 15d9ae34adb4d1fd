"""Fixtures for the report tests: the paper lake scenario and a hand-built plan.

The real planner is not needed: the plan's paths go straight from start to
evenly spaced waypoints on the start-finish segment (so the waypoint count
matches the scenario) and then bend by a fixed offset, departures follow seed
eq. 14, and the pair extremes are found by sampling once per second.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import shapely

from swarmplan.report.data import build_report_data
from swarmplan.timeline import departures, positions_at

DATA = Path(__file__).resolve().parents[2] / "src" / "swarmplan" / "data" / "paper_lake.json"
#: Sideways offset of the free waypoints from the start-finish line, metres.
BEND_M = 400.0


def _path(start, finish, n_waypoints: int, bend: float) -> np.ndarray:
    """Start, ``n_waypoints`` points spread along the segment and pushed ``bend`` m left, finish."""
    a, b = np.asarray(start, float), np.asarray(finish, float)
    d = b - a
    normal = np.array([-d[1], d[0]]) / np.hypot(*d)
    f = np.arange(1, n_waypoints + 1) / (n_waypoints + 1)
    mids = a + f[:, None] * d + bend * normal
    return np.vstack([a, mids, b])


def _fence_geom(fence: dict):
    if fence["type"] == "circle":
        return shapely.Point(fence["center"]).buffer(fence["radius"])
    return shapely.Polygon(fence["points"])


def _flown(path: np.ndarray, n_per_segment: int = 20) -> np.ndarray:
    """A dense path that cuts each corner (stands in for turn arcs)."""
    dense = []
    for a, b in zip(path[:-1], path[1:]):
        s = np.linspace(0.0, 1.0, n_per_segment, endpoint=False)[:, None]
        dense.append(a + s * (b - a))
    dense.append(path[-1:])
    pts = np.vstack(dense)
    # A moving average rounds the corners but keeps both ends.
    smooth = pts.copy()
    smooth[1:-1] = (pts[:-2] + pts[1:-1] + pts[2:]) / 3.0
    return smooth


def make_plan(scenario: dict, *, flown: bool = False, with_pairs: bool = True,
              generations: int = 200) -> dict:
    """A plausible plan dict for ``scenario`` in the plan-schema form."""
    plats = scenario["platforms"]
    paths = [_path(p["start"], p["finish"], p["waypoints"], BEND_M) for p in plats]
    if flown:
        flown_paths = [_flown(x) for x in paths]
    motion = flown_paths if flown else paths
    lengths = np.array([np.hypot(*np.diff(x, axis=0).T).sum() for x in motion])
    speeds = np.array([p["speed_mps"] for p in plats])
    travel = lengths / speeds
    dep = departures(travel)
    mission = float(travel.max())
    times = np.arange(0.0, mission + 1.0, 1.0)
    pos = [positions_at(x, v, t0, times) for x, v, t0 in zip(motion, speeds, dep)]

    rng_table = scenario["communication_range_m"]
    ok = {p["id"]: dict(collision=True, communication=True) for p in plats}
    pairs = []
    for i, a in enumerate(plats):
        for j in range(i + 1, len(plats)):
            b = plats[j]
            d = np.hypot(*(pos[i] - pos[j]).T)
            same = a["domain"] == b["domain"]
            safe = a["safety_radius_m"] + b["safety_radius_m"] if same else None
            key = f"{a['domain']}-{b['domain']}"
            rng = rng_table.get(key, rng_table.get(f"{b['domain']}-{a['domain']}"))
            for ov in scenario.get("communication_overrides", []):
                if set(ov["between"]) == {a["id"], b["id"]}:
                    rng = ov["range_m"]
            kmin, kmax = int(d.argmin()), int(d.argmax())
            pairs.append({"between": [a["id"], b["id"]], "same_domain": same,
                          "safe_distance_m": safe, "range_m": rng,
                          "min_distance_m": float(d[kmin]), "min_time_s": float(times[kmin]),
                          "max_distance_m": float(d[kmax]), "max_time_s": float(times[kmax])})
            for pid in (a["id"], b["id"]):
                ok[pid]["collision"] &= bool(safe is None or d[kmin] >= safe)
                ok[pid]["communication"] &= bool(rng is None or d[kmax] <= rng)

    entries = []
    for k, p in enumerate(plats):
        dom = scenario["domains"][p["domain"]]
        line = shapely.LineString(motion[k])
        geo = bool(_fence_geom(dom["keep_in"]).covers(line)
                   and not any(_fence_geom(f).intersects(line) for f in dom["keep_out"]))
        cons = {"geofence": geo, "turning": True, **ok[p["id"]]}
        entry = {"id": p["id"], "domain": p["domain"], "speed_mps": p["speed_mps"],
                 "path": paths[k].tolist(), "length_m": float(lengths[k]),
                 "travel_time_s": float(travel[k]), "departure_s": float(dep[k]),
                 "arrival_s": float(dep[k] + travel[k]), "constraints": cons,
                 "violations": {c: 0.0 if v else 1.0 for c, v in cons.items()}}
        if flown:
            entry["flown_path"] = flown_paths[k].tolist()
        entries.append(entry)

    # Synthetic SaDE-like history: penalised values fall by multiples of M until
    # the first feasible generation, then the ATT creeps down to its final value.
    att = float(travel.mean())
    g = np.arange(generations)
    g0 = generations // 5
    penalty = np.maximum(0, np.ceil(12 * (1 - g / g0))) * 1000.0
    best_att = att * (1 + 0.25 * np.exp(-(g - g0) / (generations / 6)))
    best = np.where(g < g0, best_att + penalty, best_att)
    feasible = all(all(e["constraints"].values()) for e in entries)
    plan = {
        "scenario": scenario["name"], "feasible": feasible, "att_s": att,
        "fitness": float(best[-1]), "violation_total": 0.0, "time_check": "continuous",
        "penalty": "feasibility", "constraint_mode": "flyable" if flown else "polyline",
        "mission_time_s": mission, "platforms": entries, "failures": [],
        "solver": {"algorithm": "sade", "population": 200, "generations": generations, "seed": 1,
                   "evaluations": 200 * (generations + 1), "wall_s": 1.7, "interrupted": False},
        "history": {"best_fitness": best.tolist(),
                    "best_att": [None if k < g0 else float(v) for k, v in enumerate(best_att)],
                    "feasible_fraction": np.clip((g - g0 + 1) / (generations / 2), 0, 1).tolist(),
                    "first_feasible_generation": g0},
    }
    if with_pairs:
        plan["pairs"] = pairs
    return plan


@pytest.fixture(scope="session")
def scenario() -> dict:
    return json.loads(DATA.read_text())


@pytest.fixture(scope="session")
def plan(scenario) -> dict:
    return make_plan(scenario)


@pytest.fixture(scope="session")
def flown_plan(scenario) -> dict:
    return make_plan(scenario, flown=True)


@pytest.fixture(scope="session")
def plan_factory():
    """``make_plan`` itself, for tests that need a variant plan."""
    return make_plan


@pytest.fixture(scope="session")
def data(scenario, plan):
    return build_report_data(scenario, plan)


@pytest.fixture(scope="session")
def geo_scenario(scenario) -> dict:
    """The paper lake placed on the Earth (a resolved geographic scenario: local metres
    plus a ``geo`` block), its sea keep-in and first sea keep-out read from a chart."""
    from swarmplan.io.geo import local_plane

    scen = json.loads(json.dumps(scenario))
    scen["geo"] = {"crs": "EPSG:4326", "local_crs": local_plane(174.1, -35.25)}
    sea = scen["domains"]["sea"]
    sea["keep_in"]["name"] = "chart:coast.gpkg"
    sea["keep_out"][0]["name"] = "chart:coast.gpkg"
    return scen


@pytest.fixture(scope="session")
def geo_data(geo_scenario, plan):
    return build_report_data(geo_scenario, plan)


@pytest.fixture(scope="session")
def infeasible_plan(scenario) -> dict:
    """A plan with one collision (U4-U5 at their closest approach) and one geo-fence
    failure (U1's first leg), recorded with ``where_m`` as the planner records them."""
    plan = make_plan(scenario)
    pair = next(q for q in plan["pairs"] if q["between"] == ["U4", "U5"])
    ent = {p["id"]: p for p in plan["platforms"]}
    t = pair["min_time_s"]
    where = [positions_at(np.asarray(ent[i]["path"]), ent[i]["speed_mps"], ent[i]["departure_s"], [t])[0].tolist()
             for i in ("U4", "U5")]
    u1 = np.asarray(ent["U1"]["path"])
    plan["failures"] = [
        {"constraint": "geofence", "platforms": ["U1"], "fence": "air keep_out[0]",
         "segment": ["start", "waypoint 1"], "violation_m": 120.0,
         "where_m": [u1[:2].mean(axis=0).tolist()], "message": "U1: geo-fence violation"},
        {"constraint": "collision", "platforms": ["U4", "U5"], "distance_m": pair["min_distance_m"],
         "time_s": t, "required_m": pair["min_distance_m"] + 50.0, "where_m": where,
         "message": "U4-U5: too close"},
    ]
    plan["feasible"] = False
    return plan


@pytest.fixture(scope="session")
def infeasible_data(scenario, infeasible_plan):
    return build_report_data(scenario, infeasible_plan)
