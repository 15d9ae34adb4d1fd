"""Robustness rollouts per second: in-process, and on a local Dask cluster of 1 and 2 workers.

Run by hand: ``python benchmarks/robustness.py [--rollouts 20000] [--plan plan.json
--scenario S]`` (default: a plan of the built-in lake from a 4,000-evaluation search).
Prints the numbers and writes ``benchmarks/results/robustness.md``.

A rollout here is what ``swarmplan robustness`` does per sample: the full perturbed
rollout plus one re-run per vehicle with only that vehicle perturbed (for the ranking),
each checked by the exact continuous pair kernel.  Walls exclude the cluster's start
and the exact tolerance search (timed separately); each configuration is warmed first
(numba's cache loaded in every worker).  On a shared machine the numbers are noisy.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from pathlib import Path

import swarmplan
from swarmplan.cluster import connect
from swarmplan.robustness import CHUNK_SIZE, mission, tolerances_of

RESULTS = Path(__file__).resolve().parent / "results" / "robustness.md"
MODEL = dict(speed_sd=0.03, delay_max=10.0, current="0.5,90", wind="5,270", seed=1)


def timed(plan, scenario, rollouts: int, **where) -> tuple[float, float]:
    """(rollouts per second, wall s) of one run after a warm-up run."""
    swarmplan.robustness(plan, scenario, rollouts=4 * CHUNK_SIZE, **MODEL, **where)  # warm every worker
    res = swarmplan.robustness(plan, scenario, rollouts=rollouts, **MODEL, **where)
    return res.summary["run"]["rollouts_per_s"], res.summary["run"]["wall_s"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rollouts", type=int, default=20_000)
    ap.add_argument("--plan", type=Path, default=None)
    ap.add_argument("--scenario", type=Path, default=None)
    args = ap.parse_args()
    plan = args.plan or swarmplan.plan(args.scenario, seed=1, max_evaluations=4000)
    m = mission(plan, args.scenario)
    tolerances_of(m)  # compile / load the cache
    t0 = time.perf_counter()
    tolerances_of(m)
    tol_wall = time.perf_counter() - t0

    rows = [("in-process", *timed(plan, args.scenario, args.rollouts, in_process=True))]
    for workers in (1, 2):
        with connect(local_workers=workers) as client:
            rows.append((f"LocalCluster, {workers} worker process{'es' if workers > 1 else ''}",
                         *timed(plan, args.scenario, args.rollouts, client=client)))
    base = rows[1][1]
    lines = [
        "# Robustness rollouts per second",
        "",
        f"`python benchmarks/robustness.py --rollouts {args.rollouts}`; {m.n} vehicles, {len(m.pair_i)} pairs, "
        f"{len(m.pts)} checked path points; chunks of {CHUNK_SIZE} rollouts; speed sd 0.03, delays U(0, 10) s, "
        "current 0.5 m/s toward 90 deg, wind 5 m/s toward 270 deg.",
        f"Machine: {platform.machine()}, {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at the end "
        "(shared with other jobs while measured: **the numbers are noisy**; run again on an idle machine before "
        "quoting them).",
        "",
        "| where | rollouts/s | wall s | vs 1 worker |",
        "|---|---:|---:|---:|",
    ]
    for name, rate, wall in rows:
        lines.append(f"| {name} | {rate:,.0f} | {wall:.2f} | {rate / base:.2f}x |")
    lines += ["", f"Exact tolerances (3 searches per vehicle, {m.n} vehicles): {tol_wall:.3f} s in-process.", ""]
    text = "\n".join(lines)
    print(text)
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    from swarmplan.files import write_text_atomic

    write_text_atomic(RESULTS, text)
    print(f"wrote {RESULTS}")


if __name__ == "__main__":
    main()
