"""What fences cost per evaluation: many keep-out islands, and a detailed keep-in.

``python benchmarks/fences.py`` prints microseconds per evaluation (4 USVs with 3
waypoints each, continuous checks, one core) for a growing number of octagonal
islands and for a keep-in coast with a growing number of vertices, on a random
population and on one near straight lines (a converged search looks like the latter).
"""

from __future__ import annotations

import os
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import shapely  # noqa: E402

import swarmplan  # noqa: E402
from swarmplan.problem import Problem  # noqa: E402

SIZE = 20000.0
STARTS = [[1000, 2000 + 5000 * k] for k in range(4)]
FINISHES = [[19000, 3000 + 5000 * k] for k in range(4)]


def coast(n_vertices: int) -> list[list[float]]:
    """A wavy square coast with about ``n_vertices`` vertices."""
    t = np.linspace(0, 2 * np.pi, n_vertices, endpoint=False)
    r = 1.0 + 0.02 * np.sin(37 * t)
    c = np.stack([np.cos(t), np.sin(t)], axis=1)
    sq = c / np.max(np.abs(c), axis=1, keepdims=True)  # squircle-ish: project the circle onto a square
    pts = SIZE / 2 + (SIZE / 2 - 100) * sq * r[:, None] * 0.98
    return pts.tolist()


def islands(n: int, rng: np.random.Generator) -> list[dict]:
    """``n`` octagons that keep clear of each other and of the starts and finishes."""
    taken = [shapely.Point(p).buffer(400) for p in STARTS + FINISHES]
    out = []
    while len(out) < n:
        c = rng.uniform(1500, SIZE - 1500, 2)
        r = rng.uniform(100, 400)
        poly = shapely.Point(c).buffer(r, quad_segs=2)
        if any(poly.buffer(50).intersects(t) for t in taken):
            continue
        taken.append(poly)
        out.append({"type": "polygon", "points": np.asarray(poly.exterior.coords[:-1]).round(3).tolist()})
    return out


def scenario(n_islands: int, n_coast: int, rng) -> swarmplan.Scenario:
    return swarmplan.load_scenario({
        "name": f"fences-{n_islands}-{n_coast}",
        "time_step_s": 5.0,
        "domains": {"sea": {"keep_in": {"type": "polygon", "points": coast(n_coast)},
                            "keep_out": islands(n_islands, rng)}},
        "communication_range_m": {"sea-sea": None},
        "platforms": [{"id": f"S{k}", "domain": "sea", "start": s, "finish": f, "speed_mps": 10.0,
                       "min_turn_radius_m": 50.0, "safety_radius_m": 20.0, "waypoints": 3}
                      for k, (s, f) in enumerate(zip(STARTS, FINISHES))],
    })


def us_per_eval(problem: Problem, X: np.ndarray, seconds: float = 1.0) -> float:
    problem.evaluate(X)
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        problem.evaluate(X)
        n += len(X)
    return (time.perf_counter() - t0) / n * 1e6


def main() -> None:
    rng = np.random.default_rng(0)
    print(f"{'keep-outs':>10}{'coast vertices':>16}{'random us/eval':>16}{'straight us/eval':>18}")
    for n_islands, n_coast in [(0, 16), (25, 16), (100, 16), (400, 16), (0, 400), (0, 1600), (100, 400)]:
        sc = scenario(n_islands, n_coast, rng)
        pr = Problem(sc)
        X = rng.uniform(pr.lower, pr.upper, size=(200, pr.dim))
        lines = np.concatenate([np.linspace(s, f, 5)[1:-1].ravel() for s, f in zip(STARTS, FINISHES)])
        near = lines + rng.normal(0, 100, size=(200, lines.size))
        print(f"{n_islands:>10}{n_coast:>16}{us_per_eval(pr, X):>16.1f}{us_per_eval(pr, near):>18.1f}")


if __name__ == "__main__":
    main()
