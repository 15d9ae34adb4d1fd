"""Evaluation speed on the paper lake, and the wall time of the paper's full configuration.

Run by hand: ``python benchmarks/speed.py`` (numba's cache is warmed first, so the
figures exclude compilation).  Evaluation rates are for one thread (one core); the
full runs are shown with one worker and with every core.
"""

from __future__ import annotations

import os
import time

import numpy as np  # noqa: E402

import swarmplan  # noqa: E402
from swarmplan.problem import Problem  # noqa: E402


def rate(problem: Problem, X: np.ndarray, seconds: float = 1.5) -> float:
    problem.evaluate(X)  # compile / load cache
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        problem.evaluate(X)
        n += X.shape[0]
    return n / (time.perf_counter() - t0)


def main() -> None:
    sc = swarmplan.load_scenario(None)
    rng = np.random.default_rng(0)
    converged = swarmplan.plan(sc, seed=1, algorithm="sade", time_check="discrete", penalty="paper", generations=300,
                               workers=1)
    base = Problem(sc).encode(converged.paths)
    print(f"{'time check':<12}{'population':<12}{'evaluations/s':>15}")
    for tc in ("discrete", "continuous"):
        pr = Problem(sc, time_check=tc, penalty="paper")
        random_pop = rng.uniform(pr.lower, pr.upper, size=(200, pr.dim))
        near = base + rng.normal(0.0, 30.0, size=(200, base.size))
        print(f"{tc:<12}{'random':<12}{rate(pr, random_pop):>15,.0f}")
        print(f"{tc:<12}{'converged':<12}{rate(pr, near):>15,.0f}")
    fly = Problem(sc, time_check="continuous", penalty="paper", constraint_mode="flyable")
    near = base + rng.normal(0.0, 30.0, size=(200, base.size))
    print(f"{'continuous':<12}{'flyable':<12}{rate(fly, near):>15,.0f}  (converged, flown paths)")
    print()
    for workers in (1, os.cpu_count() or 1):
        for tc, pen in (("discrete", "paper"), ("continuous", "feasibility")):
            swarmplan.plan(sc, seed=1, algorithm="sade", time_check=tc, penalty=pen, workers=workers, generations=2)
            t0 = time.perf_counter()
            p = swarmplan.plan(sc, seed=1, algorithm="sade", time_check=tc, penalty=pen, workers=workers,
                               early_stop=False)  # the paper runs all Gm generations
            wall = time.perf_counter() - t0
            print(f"full paper configuration (sade, NP=200, Gm=500, {tc}, {pen}, {workers} worker(s)): "
                  f"{p.solver['evaluations']} evaluations in {wall:.2f} s "
                  f"({p.solver['evaluations'] / wall:,.0f}/s), feasible={p.feasible}, ATT={p.att_s:.1f} s")


if __name__ == "__main__":
    main()
