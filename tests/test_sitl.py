"""Plans flown by ArduPilot itself: Rover (boat frame) and Plane SITL, at speed-up 10.

They run when ``SWARMPLAN_SITL_BIN`` names the folder of the SITL binaries
(``../shared/sitl/build.sh`` builds them into ``ardupilot/build/sitl/bin``) and skip
with the reason otherwise (CI has none)::

    SWARMPLAN_SITL_BIN=/work/sitl/ardupilot/build/sitl/bin python -m pytest tests/test_sitl.py
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

pytest.importorskip("pymavlink")

import swarmplan  # noqa: E402
from swarmplan.fly import sitl  # noqa: E402
from swarmplan.fly.flown import compare, read_flight  # noqa: E402
from swarmplan.fly.session import Flight, flight_missions  # noqa: E402
from swarmplan.io.loader import raw_scenario  # noqa: E402
from swarmplan.planner import checked_mission  # noqa: E402

BOX = [[174.10, -35.29], [174.16, -35.29], [174.16, -35.24], [174.10, -35.24]]
BOATS = {
    "name": "sitl-boats", "crs": "EPSG:4326", "time_step_s": 5.0,
    "domains": {"sea": {"keep_in": {"type": "polygon", "points": BOX}, "keep_out": []}},
    "communication_range_m": {"sea-sea": 8000},
    "platforms": [
        {"id": "S1", "domain": "sea", "start": [174.105, -35.285], "finish": [174.125, -35.27], "speed_mps": 6.0,
         "min_turn_radius_m": 30, "safety_radius_m": 20, "waypoints": 1},
        {"id": "S2", "domain": "sea", "start": [174.107, -35.27], "finish": [174.127, -35.284], "speed_mps": 7.0,
         "min_turn_radius_m": 30, "safety_radius_m": 20, "waypoints": 1}],
}
PLANE = {
    "name": "sitl-plane", "crs": "EPSG:4326", "time_step_s": 5.0,
    "domains": {"air": {"altitude_m": 100, "keep_in": {"type": "polygon", "points": BOX}, "keep_out": []}},
    "communication_range_m": {"air-air": 15000},
    "platforms": [{"id": "A1", "domain": "air", "start": [174.115, -35.28], "finish": [174.145, -35.25],
                   "speed_mps": 20.0, "min_turn_radius_m": 100, "safety_radius_m": 50, "waypoints": 1}],
}


def _fly(tmp_path, scenario: dict, types: list[str], max_time_s: float):
    why = sitl.missing(types)
    if why:
        pytest.skip(f"ArduPilot SITL not available: {why}")
    (tmp_path / "scenario.json").write_text(json.dumps(scenario))
    plan = swarmplan.plan(swarmplan.load_scenario(tmp_path / "scenario.json"), seed=1, max_evaluations=800)
    assert plan.feasible
    plan.write(tmp_path / "plan.json")
    mission = checked_mission(tmp_path / "scenario.json", tmp_path / "plan.json")
    raw, base = raw_scenario(tmp_path / "scenario.json")
    crafts, missions, geo = flight_missions(mission, raw, base)
    instances = sitl.start_for(crafts, tmp_path / "sitl")
    said = []
    try:
        flight = Flight(crafts, {i.vid: i.url for i in instances}, tmp_path / "flight", geo, say=said.append,
                        timeout_s=10.0)
        flight.connect()
        flight.upload(position_timeout_s=120.0)
        flight.start()
        flight.watch(max_time_s)
        flight.close()
    finally:
        for i in instances:
            i.stop()
    _, tracks = read_flight(tmp_path / "flight", geo)
    fences = {m.id: (m.fences.keep_in, m.fences.keep_out) for m in missions}
    return flight, compare(crafts, tracks, fences), tracks, said


def test_rover_boats_fly_the_exported_missions_at_their_planned_speed(tmp_path):
    flight, result, tracks, said = _fly(tmp_path, BOATS, ["boat"], max_time_s=120.0)
    assert sum("read back identical" in s for s in said) == 2
    assert all(w.status == "arrived" for w in flight.watches), [w.status for w in flight.watches]
    for c in flight.crafts:
        tr = tracks[c.id]
        v = np.hypot(*np.diff(tr.xy, axis=0).T) / np.maximum(np.diff(tr.t), 1e-3)
        moving = v[(tr.t[1:] > c.route.departure_s + 30) & (tr.t[1:] < result.arrivals[c.id][0] - 30)]
        # DO_CHANGE_SPEED after the first NAV item took effect: not Rover's default WP_SPEED
        assert abs(np.median(moving) - c.route.speed_mps) < 0.15 * c.route.speed_mps
    for vid, (clear, _) in result.fences.items():
        assert clear > 0, vid  # never out of the exported fence
    late = [f - p for p, f in result.arrivals.values()]
    assert all(math.isfinite(x) and -10 < x < 60 for x in late), late


def test_plane_takes_off_flies_its_route_and_stays_in_its_fence(tmp_path):
    flight, result, tracks, said = _fly(tmp_path, PLANE, ["plane"], max_time_s=300.0)
    assert any("read back identical" in s for s in said)
    assert flight.watches[0].status == "arrived", flight.watches[0].status
    assert np.nanmax(tracks["A1"].alt_m) > 80.0  # it took off to its altitude
    assert result.fences["A1"][0] > 0
