"""Cost of one candidate of a decomposition repair, with the sub-problems' sweep and without.

Run by hand: ``python benchmarks/sweep.py [--sizes 256,1000] [--layers 60,90,120]``.
For each size, the strait of ``benchmarks/scale_scenarios.py`` (seed 1, ``--tolerance``
as given, default 0,0), every vehicle on its fitted shortest path; for a few vehicles,
the one-vehicle sub-problem of a repair (waypoints free within 8 % of the path length,
every other vehicle held), 40 candidates jittered by 2 % of it.  It prints the held
vehicles (members) the sub-problem keeps, how many of them a candidate measures with
the sweep (the rest are proven clear by time-slab boxes), and microseconds per
candidate with the sweep and measuring every member, best of 5 after a warm-up.  The
verdicts of both are compared (they must be equal).  Run it alone: it times one core.
"""

from __future__ import annotations

import argparse
import copy
import importlib.util
import time
from pathlib import Path

import numpy as np

import swarmplan
from swarmplan.layers import assign_layers
from swarmplan.problem import Problem
from swarmplan.seeding import seed_population

_PATH = Path(__file__).with_name("scale_scenarios.py")
_spec = importlib.util.spec_from_file_location("scale_scenarios", _PATH)
scale_scenarios = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(scale_scenarios)


def per_candidate_us(sub, X: np.ndarray, repeats: int = 5) -> float:
    sub.evaluate(X)  # warm-up (compilation, caches)
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        sub.evaluate(X)
        best = min(best, time.perf_counter() - t0)
    return best / len(X) * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="256,1000")
    ap.add_argument("--layers", default=None, help="aircraft altitude layers, e.g. 60,90,120")
    ap.add_argument("--tolerance", default="0,0", help="DELAY_S,SPEED_PCT of the checks")
    a = ap.parse_args()
    tolerance = tuple(float(v) for v in a.tolerance.split(","))
    layers = [float(v) for v in a.layers.split(",")] if a.layers else None
    print(f"{'N':>5} {'vehicle':>8} {'members':>8} {'measured':>9} {'sweep us':>9} {'every us':>9} {'same':>5}")
    for n in (int(v) for v in a.sizes.split(",")):
        data = scale_scenarios.with_layers(scale_scenarios.make_strait(n, 1), layers)
        sc = swarmplan.load_scenario(data)
        if sc.layered:
            sc = assign_layers(sc, tolerance)
        problem = Problem(sc, tolerance=tolerance, clearance_m=0.01)
        rng = np.random.default_rng(1)
        x = seed_population(problem, 1, rng, jitter=0.0)[0]
        lengths = problem.evaluate(x[None]).raw.length[0]
        tb = problem.tables
        for v in (5, n // 2, n - 3):
            genes = np.arange(tb.gene_off[v], tb.gene_off[v] + 2 * tb.n_wp[v])
            half = 0.08 * lengths[v]
            lower = np.maximum(problem.lower[genes], x[genes] - half)
            upper = np.minimum(problem.upper[genes], x[genes] + half)
            sub = problem.restrict([v], x, lengths, lower, upper)
            X = np.clip(x[genes] + 0.02 * lengths[v] * rng.standard_normal((40, genes.size)), lower, upper)
            every = copy.copy(sub)
            every._sweep = None
            fast, slow = per_candidate_us(sub, X), per_candidate_us(every, X)
            a_ev, b_ev = sub.evaluate(X), every.evaluate(X)
            same = bool(np.array_equal(a_ev.feasible, b_ev.feasible) and np.allclose(a_ev.cv, b_ev.cv, atol=1e-9))
            measured = float(np.mean((~np.isinf(a_ev.raw.dmin)).sum(axis=1)))
            print(f"{n:>5} {sc.platforms[v].id:>8} {len(sub.members) - 1:>8} {measured:>9.1f} {fast:>9.1f} "
                  f"{slow:>9.1f} {str(same):>5}")


if __name__ == "__main__":
    main()
