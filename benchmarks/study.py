"""Studies on a local Dask cluster: parallel efficiency and per-run overhead (issue 12).

``python benchmarks/study.py [--budget 15000] [--trivial 100] [--out benchmarks/results]``

1. **Parallel efficiency.** One 40-run study (paper lake and ``examples/crossing_fast.json``
   x 10 seeds x lshade/sade, ``--budget`` evaluations each) on a local cluster of 1 worker
   process and of 2.  Each cluster is started and warmed first (every worker plans a
   tiny scenario, so numba's on-disk cache is loaded and the imports are done), then the
   study is timed: ``T_n`` = wall time of ``swarmplan.study(..., scheduler=...)``.
   Efficiency = ``T_1 / (2 T_2)`` (goal >= 85 %).  Because the machine may be shared,
   the runs' own times are reported too (``sum wall_s``: seconds inside ``plan()`` on
   the workers): if two workers each run slower than one alone, the cores were busy.
2. **Per-run overhead.** ``n * T_n - sum(wall_s)``, divided by the runs: everything a
   run costs besides planning (scheduling, sending the scenario and the plan, writing
   the row and plan files on the client).  And a study of ``--trivial`` near-empty runs
   (crossing_fast, lshade, 10 evaluations) on 2 warm workers: runs per second.
3. **Cold start.** A 2-run study with ``local_workers=2`` end to end: cluster start,
   worker imports and numba cache load (compilation itself happens once per machine:
   ``cache=True`` kernels are compiled by the first process and loaded by the others).

Writes ``study.md`` to ``--out``.  Every study writes into a fresh temporary folder
(no resume).
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
CROSSING = str(ROOT / "examples" / "crossing_fast.json")


def _warm() -> int:
    """On a worker: plan a tiny scenario once (imports, numba cache, bound code)."""
    import swarmplan

    swarmplan.plan(CROSSING, seed=1, algorithm="lshade", max_evaluations=10)
    return os.getpid()


def timed_study(spec: dict, workers: int) -> tuple[float, "object"]:
    """Wall seconds of ``swarmplan.study`` on a warm local cluster of ``workers`` processes."""
    import swarmplan
    from swarmplan.cluster import connect

    with connect(local_workers=workers) as client:
        client.run(_warm)
        with tempfile.TemporaryDirectory() as out:
            t0 = time.perf_counter()
            frame = swarmplan.study(spec, out, scheduler=client.scheduler.address)
            return time.perf_counter() - t0, frame


def efficiency(budget: int) -> dict:
    spec = {"name": "efficiency", "scenarios": ["builtin", CROSSING], "seeds": 10,
            "options": {"max_evaluations": budget}, "grid": {"algorithm": ["lshade", "sade"]}}
    out = {}
    for n in (1, 2):
        wall, frame = timed_study(spec, n)
        assert len(frame) == 40 and (frame["status"] == "ok").all()
        runs, cpu = float(frame["wall_s"].sum()), float(frame["cpu_s"].sum())
        out[n] = {"wall": wall, "runs_sum": runs, "cpu_sum": cpu, "busy": runs / (n * wall),
                  "overhead_per_run": (n * wall - runs) / len(frame), "workers_used": frame["worker"].nunique()}
        print(f"{n} worker(s): study {wall:.2f} s, sum of run times {runs:.2f} s (CPU {cpu:.2f} s), workers busy "
              f"{100 * out[n]['busy']:.1f} % of the time, overhead {1000 * out[n]['overhead_per_run']:.0f} ms/run",
              flush=True)
    out["efficiency"] = out[1]["wall"] / (2 * out[2]["wall"])
    # What an idle machine would give: runs at their CPU time, plus the measured overhead.
    out["idle_estimate"] = (out[1]["cpu_sum"] + 40 * out[1]["overhead_per_run"]) / (
        out[2]["cpu_sum"] + 40 * out[2]["overhead_per_run"])
    out["slowdown_per_run"] = out[2]["runs_sum"] / out[1]["runs_sum"]
    print(f"parallel efficiency T1 / (2 T2) = {100 * out['efficiency']:.1f} %; runs on 2 workers took "
          f"{out['slowdown_per_run']:.2f}x their time on 1; idle-machine estimate "
          f"{100 * out['idle_estimate']:.1f} %", flush=True)
    return out


def trivial(n_runs: int) -> dict:
    spec = {"name": "trivial", "scenarios": [CROSSING], "seeds": n_runs,
            "options": {"max_evaluations": 10, "algorithm": "lshade"}}
    wall, frame = timed_study(spec, 2)
    runs = float(frame["wall_s"].sum())
    res = {"runs": n_runs, "wall": wall, "runs_sum": runs, "rate": n_runs / wall,
           "overhead_per_run": (2 * wall - runs) / n_runs}
    print(f"{n_runs} trivial runs on 2 workers: {wall:.2f} s ({res['rate']:.1f} runs/s; planning itself "
          f"{1000 * runs / n_runs:.0f} ms/run, overhead {1000 * res['overhead_per_run']:.0f} ms/run)", flush=True)
    return res


def cold_start() -> dict:
    import swarmplan

    spec = {"name": "cold", "scenarios": [CROSSING], "seeds": 2,
            "options": {"max_evaluations": 10, "algorithm": "lshade"}}
    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        frame = swarmplan.study(spec, out, local_workers=2)
        wall = time.perf_counter() - t0
    res = {"wall": wall, "runs_sum": float(frame["wall_s"].sum())}
    print(f"cold start (local_workers=2, 2 trivial runs): {wall:.2f} s end to end, of which planning "
          f"{res['runs_sum']:.2f} s", flush=True)
    return res


def report(args, eff: dict, triv: dict, cold: dict, load: tuple) -> str:
    e1, e2 = eff[1], eff[2]
    return "\n".join([
        "# Studies on a local Dask cluster",
        "",
        f"Command: `python benchmarks/study.py --budget {args.budget} --trivial {args.trivial}`",
        "",
        f"Machine: {os.cpu_count()} cores ({platform.machine()}, {platform.system()} {platform.release()}), "
        f"Python {platform.python_version()}; load average before / after: "
        f"{load[0]:.2f} / {load[1]:.2f} (other processes share the cores: numbers are noisy).",
        "",
        f"## Parallel efficiency (40 runs: paper lake and crossing_fast x 10 seeds x lshade/sade, "
        f"{args.budget:,} evaluations)",
        "",
        "| workers | study wall (s) | sum of run times (s) | their CPU time (s) | workers busy | overhead per run (ms) |",
        "|---|---|---|---|---|---|",
        *(f"| {n} | {e['wall']:.2f} | {e['runs_sum']:.2f} | {e['cpu_sum']:.2f} | {100 * e['busy']:.1f} % | "
          f"{1000 * e['overhead_per_run']:.0f} |" for n, e in ((1, e1), (2, e2))),
        "",
        f"**Efficiency T1 / (2 T2) = {100 * eff['efficiency']:.1f} %** (goal >= 85 %). On 2 workers the runs "
        f"themselves took {eff['slowdown_per_run']:.2f}x their time on 1 worker (1.00 on an idle machine); "
        f"the clusters were warm (imports and numba cache loaded before timing). \"Workers busy\" = sum of "
        f"run times / (workers x study wall): the share of the workers' time spent planning, whatever "
        f"else ran on the machine; CPU time below run time means other processes held the cores.",
        "",
        "Overhead per run = (workers x study wall - sum of run times) / runs: scheduling, shipping the "
        "scenario and the plan, writing the row and plan files.",
        "",
        f"Idle-machine estimate (runs at their CPU time, plus the measured overheads): "
        f"(CPU_1 + 40 o_1) / (CPU_2 + 40 o_2) = {100 * eff['idle_estimate']:.1f} % -- an estimate, not a "
        f"measurement; the measured efficiency is the one above.",
        "",
        "## Per-run overhead, trivial runs",
        "",
        f"{triv['runs']} runs (crossing_fast, lshade, 10 evaluations) on 2 warm workers: "
        f"{triv['wall']:.2f} s, **{triv['rate']:.1f} runs/s**; planning itself {1000 * triv['runs_sum'] / triv['runs']:.0f} "
        f"ms/run (scenario validation, lower bound, seeding, plan building), overhead "
        f"{1000 * triv['overhead_per_run']:.0f} ms/run.",
        "",
        "## Cold start",
        "",
        f"`swarmplan.study(..., local_workers=2)` with 2 trivial runs: {cold['wall']:.2f} s end to end "
        f"(starting 2 worker processes, their imports and loading numba's cached kernels; planning "
        f"{cold['runs_sum']:.2f} s). numba compiles the kernels once per machine (a minute or so), into "
        f"its on-disk cache; every later worker process loads them.",
        "",
    ])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--budget", type=int, default=15000, help="evaluations per run of the 40-run study")
    ap.add_argument("--trivial", type=int, default=100, help="runs of the trivial study")
    ap.add_argument("--out", type=Path, default=HERE / "results")
    args = ap.parse_args()
    _warm()  # fill numba's cache in this process first: workers then only load it
    before = os.getloadavg()[0]
    cold = cold_start()
    eff = efficiency(args.budget)
    triv = trivial(args.trivial)
    text = report(args, eff, triv, cold, (before, os.getloadavg()[0]))
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "study.md").write_text(text, encoding="utf-8")
    print(f"wrote {args.out / 'study.md'}")


if __name__ == "__main__":
    main()
