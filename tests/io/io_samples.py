"""Sample data for the io tests: a hand-written QGC plan and a hand-made plan builder.

Plans are built by hand (start, an offset midpoint, finish) because the io layer
must not depend on the planner.
"""

from __future__ import annotations

import numpy as np

# Written the way QGroundControl 4.x saves a plan: keys sorted, lat before lon,
# a mission item with the altitude trio, fences with version 1 items.
QGC_PLAN = {
    "fileType": "Plan",
    "geoFence": {
        "circles": [
            {"circle": {"center": [-35.2300, 174.1500], "radius": 400.5}, "inclusion": False, "version": 1}
        ],
        "polygons": [
            {
                "inclusion": True,
                "polygon": [[-35.20, 174.10], [-35.20, 174.20], [-35.28, 174.20], [-35.28, 174.10]],
                "version": 1,
            },
            {
                "inclusion": False,
                "polygon": [[-35.25, 174.17], [-35.25, 174.18], [-35.26, 174.18], [-35.26, 174.17]],
                "version": 1,
            },
        ],
        "version": 2,
    },
    "groundStation": "QGroundControl",
    "mission": {
        "cruiseSpeed": 15,
        "firmwareType": 12,
        "globalPlanAltitudeMode": 1,
        "hoverSpeed": 5,
        "items": [
            {
                "AMSLAltAboveTerrain": None,
                "Altitude": 50,
                "AltitudeMode": 1,
                "autoContinue": True,
                "command": 16,
                "doJumpId": 1,
                "frame": 3,
                "params": [0, 0, 0, None, -35.21, 174.12, 50],
                "type": "SimpleItem",
            }
        ],
        "plannedHomePosition": [-35.21, 174.11, 12.5],
        "vehicleType": 2,
        "version": 2,
    },
    "rallyPoints": {"points": [[-35.22, 174.13, 50]], "version": 2},
    "version": 1,
}


def geo_scenario_dict() -> dict:
    """A small lon/lat scenario (Bay of Islands) with both domains."""
    return {
        "name": "geo-test",
        "crs": "EPSG:4326",
        "time_step_s": 5.0,
        "domains": {
            "air": {
                "altitude_m": 300,
                "keep_in": {"type": "polygon", "points": [[174.10, -35.28], [174.20, -35.28], [174.20, -35.20], [174.10, -35.20]]},
                "keep_out": [{"type": "circle", "center": [174.15, -35.23], "radius": 400.0}],
            },
            "sea": {
                "keep_in": {"type": "polygon", "points": [[174.10, -35.28], [174.20, -35.28], [174.20, -35.20], [174.10, -35.20]]},
                "keep_out": [{"type": "polygon", "points": [[174.17, -35.25], [174.18, -35.25], [174.18, -35.26], [174.17, -35.26]]}],
            },
        },
        "communication_range_m": {"air-air": 15000, "sea-sea": 8000, "air-sea": 12000},
        "platforms": [
            {"id": "S1", "domain": "sea", "start": [174.11, -35.27], "finish": [174.19, -35.21],
             "speed_mps": 10.0, "min_turn_radius_m": 40, "safety_radius_m": 20, "waypoints": 1},
            {"id": "A1", "domain": "air", "start": [174.11, -35.21], "finish": [174.19, -35.27],
             "speed_mps": 25.0, "min_turn_radius_m": 150, "safety_radius_m": 50, "waypoints": 1},
        ],
    }


def hand_plan(scenario: dict, *, with_lonlat: bool = False) -> dict:
    """A plan for a resolved scenario: start, a midpoint offset 300 m, finish."""
    from swarmplan.io import to_geographic

    platforms = []
    for k, p in enumerate(scenario["platforms"]):
        a, b = np.asarray(p["start"]), np.asarray(p["finish"])
        d = b - a
        mid = (a + b) / 2 + 300.0 * np.array([-d[1], d[0]]) / np.linalg.norm(d)
        path = np.vstack([a, mid, b])
        length = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
        travel = length / p["speed_mps"]
        entry = {
            "id": p["id"], "domain": p["domain"], "speed_mps": p["speed_mps"], "path": path.tolist(),
            "length_m": length, "travel_time_s": travel, "departure_s": 100.0 * k, "arrival_s": 100.0 * k + travel,
        }
        if with_lonlat:
            entry["path_lonlat"] = to_geographic(path, scenario["geo"]).tolist()
        platforms.append(entry)
    plan = {"scenario": scenario.get("name"), "feasible": True, "platforms": platforms}
    if "geo" in scenario:
        plan["geo"] = scenario["geo"]
    return plan

