"""Generate ``archipelago.json``: a dozen platforms crossing a sound full of islands.

A larger test case than the paper lake: 5 UAVs and 7 USVs cross a 24 km x 16 km sound
from west to east.  The sea keep-in is a concave coastline (two headlands that force a
zigzag, and funnel every USV past their tips), with 45 islands (polygons and round
rocks); the air has three no-fly zones.  Everything is drawn from a fixed random seed,
so the file is reproducible::

    python examples/make_archipelago.py

It prints the fence and vertex counts and each platform's straight-line and shortest
fence-respecting distance (all platforms must have a route).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import shapely

HERE = Path(__file__).resolve().parent
OUT = HERE / "archipelago.json"
SEED = 20240613
W, H = 24000.0, 16000.0


def _island(rng, center, radius) -> list[list[float]]:
    """A star-shaped island: 7-11 vertices at jittered angles and radii (metres)."""
    k = int(rng.integers(7, 12))
    ang = np.sort(rng.uniform(0, 2 * math.pi, k))
    rad = radius * rng.uniform(0.6, 1.0, k)
    pts = np.column_stack([center[0] + rad * np.cos(ang), center[1] + rad * np.sin(ang)])
    return np.round(pts, 1).tolist()


def build() -> dict:
    rng = np.random.default_rng(SEED)
    # Sea keep-in: the sound with a headland from the north and one from the south.
    sea_in = [[0, 1500], [7000, 800], [8200, 9500], [9800, 800], [W, 1200], [W, H - 1000],
              [17000, H - 700], [15500, 6500], [14000, H - 800], [0, H - 1200]]
    sea_poly = shapely.Polygon(sea_in)
    west, east = (1500.0, 4000.0), (W - 1500.0, W - 1500.0)
    usv_y = np.linspace(4000, 12000, 7)
    starts = [(1800.0 + 300 * (k % 2), y) for k, y in enumerate(usv_y)]
    finishes = [(W - 1800.0 - 300 * (k % 2), y + rng.uniform(-800, 800)) for k, y in enumerate(usv_y[::-1])]
    ends = shapely.MultiPoint(starts + finishes).buffer(900)
    islands, taken = [], shapely.Polygon()
    tries = 0
    while len(islands) < 45 and tries < 20000:
        tries += 1
        c = (rng.uniform(west[1], east[0]), rng.uniform(1500, H - 1500))
        r = float(rng.uniform(300, 1200))
        if rng.random() < 0.2:
            shape = {"type": "circle", "center": [round(c[0], 1), round(c[1], 1)], "radius": round(r * 0.6, 1)}
            geom = shapely.Point(c).buffer(r * 0.6)
        else:
            pts = _island(rng, c, r)
            shape, geom = {"type": "polygon", "points": pts}, shapely.Polygon(pts)
        # Keep clear channels (>= 400 m) between islands, the coast and the ends.
        if not sea_poly.buffer(-300).contains(geom) or geom.buffer(400).intersects(taken) or geom.intersects(ends):
            continue
        islands.append(shape)
        taken = taken.union(geom)
    uav_y = np.linspace(3000, 13000, 5)
    platforms = []
    for k, y in enumerate(uav_y):
        platforms.append({"id": f"A{k + 1}", "domain": "air", "start": [800.0, round(float(y), 1)],
                          "finish": [W - 800.0, round(float(uav_y[::-1][k]), 1)],
                          "speed_mps": round(float(rng.uniform(20, 26)), 1), "min_turn_radius_m": 80,
                          "safety_radius_m": 100, "waypoints": 2})
    for k, (s, f) in enumerate(zip(starts, finishes)):
        platforms.append({"id": f"S{k + 1}", "domain": "sea", "start": [round(s[0], 1), round(s[1], 1)],
                          "finish": [round(f[0], 1), round(f[1], 1)],
                          "speed_mps": round(float(rng.uniform(11, 18)), 2),
                          "min_turn_radius_m": int(rng.choice([120, 160, 200])),
                          "safety_radius_m": 100, "waypoints": 7})
    return {
        "name": "archipelago",
        "description": ("Synthetic test case (examples/make_archipelago.py): 5 UAVs and 7 USVs cross a "
                        "24 x 16 km sound west to east; concave coast with two headlands, 45 islands, "
                        "three no-fly zones. Larger than the paper lake: 12 platforms, 66 pairs. The boats "
                        "finish in the reverse of their starting order past both headland tips. Planned "
                        "by decompose with 400,000 evaluations, which finds plans that hold the default "
                        "envelope (10 s, +-5 %) where the joint search does not (docs/solvers.md)."),
        "time_step_s": 5.0,
        "domains": {
            "air": {"altitude_m": 400,
                    "keep_in": {"type": "polygon", "points": [[0, 0], [W, 0], [W, H], [0, H]]},
                    "keep_out": [{"type": "circle", "center": [8000, 9000], "radius": 2200},
                                 {"type": "circle", "center": [16000, 5000], "radius": 1800},
                                 {"type": "polygon", "points": [[11000, 11500], [14000, 11000], [14500, 14500],
                                                                [11500, 15000]]}]},
            "sea": {"keep_in": {"type": "polygon", "points": sea_in}, "keep_out": islands},
        },
        "communication_range_m": {"air-air": 16000, "sea-sea": 12000, "air-sea": 14000},
        "platforms": platforms,
        "solver": {"algorithm": "decompose", "population": 200, "generations": 1999, "penalty_M": 1000},
    }


def main() -> None:
    data = build()
    OUT.write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
    import swarmplan
    from swarmplan.bound import lower_bound

    sc = swarmplan.load_scenario(OUT)
    b = lower_bound(sc)
    for name, dom in sc.domains.items():
        print(f"{name}: {len(dom.keep_out)} keep-outs")
    for p, m in zip(sc.platforms, b.shortest_m):
        print(f"{p.id}: straight {math.dist(p.start, p.finish):8.0f} m, shortest {m:8.0f} m")
    print(f"ATT lower bound {b.att_lower_bound_s:.1f} s; wrote {OUT}")


if __name__ == "__main__":
    main()
