"""The price of robustness: ATT against the execution envelope, and what it buys.

Run by hand: ``python benchmarks/robustness_price.py [--seeds 1-3] [--rollouts 1000]
[--scenarios lake,crossing_fast,bay_of_islands] [--workers 2]``.  For every scenario,
envelope (delay 0, 2, 5, 10, 20, 30 s x speed 0, 1, 3, 5 %) and seed it plans with the
default solver and options, re-checks the plan under its envelope with the brute-force
re-timed check of ``tests/test_envelope.py`` (corners and interior of a grid, for every
pair: an independent check of the guarantee), and flies it in Monte-Carlo rollouts with
the robustness command's default error model (speed sd 3 %, delays U(0, 10 s)), once in
still air and water and once with ``--current 0.5,90 --wind 5,270``.  Results go to
``benchmarks/results/robustness_price.{json,md,png}`` (resumable: finished points in the
JSON are not planned again).  ATT cost is against the knife-edge plan (envelope 0, 0)
of the same seed.  The numbers are ATT and survival, not timings; walls are printed for
information only.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
RESULTS = HERE / "results"
SCENARIOS = {"lake": None, "crossing_fast": ROOT / "examples" / "crossing_fast.json",
             "bay_of_islands": ROOT / "examples" / "bay_of_islands" / "scenario.json"}
DELAYS = (0.0, 2.0, 5.0, 10.0, 20.0, 30.0)
SPEEDS = (0.0, 1.0, 3.0, 5.0)
FLOWS = {"still": {}, "flow": {"current": "0.5,90", "wind": "5,270"}}


def _seeds(text: str) -> list[int]:
    if "-" in text:
        a, b = text.split("-")
        return list(range(int(a), int(b) + 1))
    return [int(v) for v in text.split(",")]


def independent_check(plan, scenario, grid: int = 3) -> float:
    """Smallest margin (metres, negative: a failure) over every pair and a grid of
    ``grid`` delays x ``grid`` speed factors per vehicle of the pair, each timing judged
    by the reference evaluator's exact continuous check (tests/reference.py)."""
    sys.path.insert(0, str(ROOT / "tests"))
    import reference as ref

    import swarmplan

    sc = swarmplan.load_scenario(scenario)
    delay, pct = plan.envelope
    ds = np.linspace(0.0, delay, grid) if delay else [0.0]
    fs = np.linspace(1 - pct / 100, 1 + pct / 100, grid) if pct else [1.0]
    checked = [np.asarray(p["flown_path" if plan.constraint_mode == "flyable" else "path"]) for p in plan.platforms]
    polys = [ref.polyline(p) for p in checked]
    speeds = [p["speed_mps"] for p in plan.platforms]
    deps = [p["departure_s"] for p in plan.platforms]
    worst = np.inf
    pair_i, pair_j, safe, reach = sc.pair_limits()
    for q, (i, j) in enumerate(zip(pair_i, pair_j)):
        if np.isnan(safe[q]) and not np.isfinite(reach[q]):
            continue
        for d1, f1, d2, f2 in itertools.product(ds, fs, ds, fs):
            v = (speeds[i] * f1, speeds[j] * f2)
            dep = (deps[i] + d1, deps[j] + d2)
            cums = (polys[i][1], polys[j][1])
            t_end = max(dd + c[-1] / vv for c, vv, dd in zip(cums, v, dep))
            times = ref.continuous_times(list(cums), list(v), list(dep), t_end, samples=1)
            pos = [[ref.position_on(polys[k][0], polys[k][1], vv, dd, t) for t in times]
                   for k, vv, dd in zip((i, j), v, dep)]
            dmin, _, dmax, _ = ref.extremes(times, pos[0], pos[1], exact=True)
            if not np.isnan(safe[q]):
                worst = min(worst, dmin - safe[q])
            if np.isfinite(reach[q]):
                worst = min(worst, reach[q] - dmax)
    return float(worst)


def one_point(name: str, delay: float, pct: float, seed: int, rollouts: int) -> dict:
    """Plan one (scenario, envelope, seed) and measure it."""
    import swarmplan

    scenario = SCENARIOS[name]
    t0 = time.perf_counter()
    plan = swarmplan.plan(scenario, seed=seed, tolerance=(delay, pct))
    wall = time.perf_counter() - t0
    row = {"scenario": name, "delay_s": delay, "speed_pct": pct, "seed": seed, "feasible": plan.feasible,
           "att_s": plan.att_s, "evaluations": plan.solver.get("evaluations"), "plan_wall_s": wall,
           "independent_margin_m": independent_check(plan, scenario) if plan.feasible else None,
           "refined": "refined" in plan.solver}  # auto's polish and priority swaps ran (since 2026-12-22)
    for label, flow in FLOWS.items():
        res = swarmplan.robustness(plan, scenario, rollouts=rollouts, speed_sd=0.03, delay_max=10.0, seed=1,
                                   in_process=True, **flow)
        row[f"survival_{label}"] = res.probability
        row[f"inside_{label}"] = res.summary["envelope"]["rollouts_inside"]
        row[f"inside_failed_{label}"] = res.summary["envelope"]["inside_failed"]
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="1-3")
    ap.add_argument("--rollouts", type=int, default=1000)
    ap.add_argument("--scenarios", default=",".join(SCENARIOS))
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--out", type=Path, default=RESULTS / "robustness_price.json")
    args = ap.parse_args()
    names = args.scenarios.split(",")
    done = json.loads(args.out.read_text()) if args.out.exists() else []
    key = lambda r: (r["scenario"], r["delay_s"], r["speed_pct"], r["seed"])  # noqa: E731
    have = {key(r) for r in done}
    todo = [(n, d, p, s) for n in names for d in DELAYS for p in SPEEDS for s in _seeds(args.seeds)
            if (n, d, p, s) not in have]
    print(f"{len(todo)} points to plan ({len(have)} already in {args.out})", flush=True)
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        futures = {pool.submit(one_point, *t, args.rollouts): t for t in todo}
        for fut in as_completed(futures):
            row = fut.result()
            done.append(row)
            args.out.parent.mkdir(parents=True, exist_ok=True)
            tmp = args.out.with_suffix(".tmp")
            tmp.write_text(json.dumps(sorted(done, key=key), indent=1))
            tmp.replace(args.out)
            print(f"{row['scenario']:>15} delay {row['delay_s']:>4g} s speed {row['speed_pct']:g} % seed "
                  f"{row['seed']}: {'feasible' if row['feasible'] else 'INFEASIBLE'} ATT {row['att_s']:.1f} s, "
                  f"survival {row['survival_still']:.3f} still / {row['survival_flow']:.3f} flow, "
                  f"independent margin {row['independent_margin_m']}", flush=True)
    write_report(sorted(done, key=key), names)


def write_report(rows: list[dict], names: list[str]) -> None:
    from matplotlib.figure import Figure

    base = {(r["scenario"], r["seed"]): r["att_s"] for r in rows if r["delay_s"] == 0 and r["speed_pct"] == 0}
    lines = ["# The price of robustness", "",
             "`python benchmarks/robustness_price.py`: each scenario planned with the default solver for each "
             "execution envelope (delay x speed band) and seed; ATT cost against the knife-edge plan (0, 0) of "
             "the same seed; survival = share of 1,000 rollouts (speed sd 3 %, delays U(0, 10 s); 'flow' adds "
             "a 0.5 m/s current toward 90 deg and a 5 m/s wind toward 270 deg) in which every constraint holds; "
             "'indep.' = smallest margin over every pair under a 3 x 3 grid of delays and speed factors per "
             "vehicle, each timing checked by the reference evaluator (>= 0: the guarantee holds); 'inside "
             "failed' = rollouts inside the envelope that failed. Medians over the seeds whose plan is "
             "feasible ('feasible' counts them; the figure draws a point only when every seed is).", ""]
    fig = Figure(figsize=(5 * len(names), 4.2))
    axes = fig.subplots(1, len(names), squeeze=False)[0]
    for ax, name in zip(axes, names):
        mine = [r for r in rows if r["scenario"] == name]
        if not mine:
            continue
        lines += [f"## {name}", ""]
        if any("refined" not in r for r in mine):
            lines += ["Planned before `auto` refined a feasible joint plan (polish and priority swaps, "
                      "2026-12-22): delete these rows from the JSON and re-run to measure them with it.", ""]
        lines += ["| delay s | speed % | feasible | ATT s | cost % | survival still | survival flow | inside failed "
                  "| indep. margin m |", "|---|---|---|---|---|---|---|---|---|"]
        for pct in SPEEDS:
            xs, ys = [], []
            for delay in DELAYS:
                pts = [r for r in mine if r["delay_s"] == delay and r["speed_pct"] == pct]
                if not pts:
                    continue
                ok = [r for r in pts if r["feasible"]]  # an infeasible plan holds no envelope: not counted
                feas = len(ok)
                if not ok:
                    lines.append(f"| {delay:g} | {pct:g} | 0/{len(pts)} | - | - | - | - | - | - |")
                    continue
                costs = [100 * (r["att_s"] / base[(name, r["seed"])] - 1) for r in ok if (name, r["seed"]) in base]
                margins = [r["independent_margin_m"] for r in ok if r["independent_margin_m"] is not None]
                inside_failed = sum(r["inside_failed_still"] + r["inside_failed_flow"] for r in ok)
                cost = float(np.median(costs)) if costs else float("nan")
                lines.append(f"| {delay:g} | {pct:g} | {feas}/{len(pts)} | {np.median([r['att_s'] for r in ok]):.1f} "
                             f"| {cost:+.2f} | {np.median([r['survival_still'] for r in ok]):.3f} "
                             f"| {np.median([r['survival_flow'] for r in ok]):.3f} | {inside_failed} "
                             f"| {min(margins) if margins else float('nan'):.2f} |")
                if feas == len(pts):
                    xs.append(delay)
                    ys.append(cost)
            ax.plot(xs, ys, marker="o", label=f"speed +-{pct:g} %")
        lines.append("")
        ax.set_title(f"{name}: ATT cost of the envelope")
        ax.set_xlabel("departure delay allowed, s")
        ax.set_ylabel("ATT over the knife-edge plan, %")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.subplots_adjust(left=0.07, right=0.98, bottom=0.14, top=0.9, wspace=0.3)
    fig.savefig(RESULTS / "robustness_price.png", dpi=110)
    (RESULTS / "robustness_price.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {RESULTS / 'robustness_price.md'} and .png")


if __name__ == "__main__":
    main()
