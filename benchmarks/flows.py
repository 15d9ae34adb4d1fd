"""Planning in wind and current: what a still-water plan does in the flow, and what a
flow-aware plan costs.

Run by hand: ``python benchmarks/flows.py [--seeds 1-3] [--scenarios lake,bay_of_islands]
[--current 0.5,90] [--wind 5,270] [--evals 2000]``.  For every scenario and seed it plans
twice with the default solver and options: in still air and water, and with the flow in
the scenario (each domain's ``flow``: the current on the surface domains, the wind on
the air domains).  The still-water plan is then flown in the flow with no other error
(the robustness command's nominal rollout: its schedule, each leg at its ground speed)
and compared with the flow-aware plan: the spread of arrivals at the finish (all are
meant to arrive together), the pairs that break separation or link, unflyable vehicles,
and the ATT actually flown.  Then the cost of one evaluation (a random population,
``--evals`` candidates, best of 3) in still water, in the steady flow, and in a gridded
field (``examples/bay_of_islands/scenario_flows.json``: a synthetic tidal current and an
ERA5 wind; needs ``pip install ".[flows]"``).

Results go to ``benchmarks/results/flows.{json,md}``; ``--tiny`` (one seed, small
budgets) only prints, to see that the script runs.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
RESULTS = HERE / "results"
SCENARIOS = {"lake": ROOT / "examples" / "paper_lake.json",
             "bay_of_islands": ROOT / "examples" / "bay_of_islands" / "scenario.json"}
GRIDDED = ROOT / "examples" / "bay_of_islands" / "scenario_flows.json"


def _seeds(text: str) -> list[int]:
    if "-" in text:
        a, b = text.split("-")
        return list(range(int(a), int(b) + 1))
    return [int(v) for v in text.split(",")]


def with_flows(path: Path, current, wind) -> dict:
    """The scenario (resolved, local metres) with a steady flow in every domain."""
    import swarmplan

    sc = swarmplan.load_scenario(path).to_dict()
    for d in sc["domains"].values():
        speed, toward = current if d.get("kind") == "surface" else wind
        d["flow"] = {"speed_mps": speed, "toward_deg": toward}
    return sc


def flown_in(plan, still, flows_sc) -> dict:
    """The still-water plan flown in the flow (no other error): arrivals, conflicts, ATT."""
    import swarmplan
    from swarmplan.problem import platform_flows
    from swarmplan.robustness.rollouts import mission, passing_times, simulate

    m = mission(plan, still)
    flow = platform_flows(swarmplan.load_scenario(flows_sc))
    ones, zeros = np.ones((1, m.n)), np.zeros((1, m.n))
    out = simulate(m, ones, zeros, flow)
    times, flyable, bad = passing_times(m, ones, flow)
    travel = times[0, m.off[1:] - 1]
    arrival = m.departure + travel
    failing = int(np.sum((out.collision[0] < 0) | (out.link[0] < 0))) if flyable[0] else None
    return {"arrival_spread_s": float(arrival.max() - arrival.min()) if flyable[0] else None,
            "conflicting_pairs": failing, "flyable": bool(flyable[0]),
            "att_flown_s": float(travel.mean()) if flyable[0] else None}


def eval_cost(problem, n: int, rng) -> float:
    """Seconds per candidate, best of 3 (after a warm-up)."""
    X = rng.uniform(problem.lower, problem.upper, size=(n, problem.dim))
    problem.evaluate(X[:2])
    best = np.inf
    for _ in range(3):
        t = time.perf_counter()
        problem.evaluate(X)
        best = min(best, time.perf_counter() - t)
    return best / n


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="1-3")
    ap.add_argument("--scenarios", default=",".join(SCENARIOS))
    ap.add_argument("--current", default="0.5,90")
    ap.add_argument("--wind", default="5,270")
    ap.add_argument("--evals", type=int, default=2000)
    ap.add_argument("--max-evaluations", type=int, default=None, help="planning budget (default: the default)")
    ap.add_argument("--tiny", action="store_true", help="one seed, small budgets, print only (no results file)")
    args = ap.parse_args(argv)
    import swarmplan
    from swarmplan.problem import Problem

    current = tuple(float(v) for v in args.current.split(","))
    wind = tuple(float(v) for v in args.wind.split(","))
    seeds = [1] if args.tiny else _seeds(args.seeds)
    budget = 600 if args.tiny else args.max_evaluations
    rows, costs = [], []
    rng = np.random.default_rng(0)
    for name in args.scenarios.split(","):
        still = swarmplan.load_scenario(SCENARIOS[name])
        flows_sc = with_flows(SCENARIOS[name], current, wind)
        for seed in seeds:
            opts = {} if budget is None else {"max_evaluations": budget}
            a = swarmplan.plan(still, seed=seed, **opts)
            b = swarmplan.plan(swarmplan.load_scenario(flows_sc), seed=seed, **opts)
            row = {"scenario": name, "seed": seed, "still_att_s": a.att_s, "still_feasible": a.feasible,
                   "still_in_flow": flown_in(a, still, flows_sc), "aware_att_s": b.att_s,
                   "aware_feasible": b.feasible}
            rows.append(row)
            print(json.dumps(row))
        n = 50 if args.tiny else args.evals
        cost = {"scenario": name, "still_s": eval_cost(Problem(still), n, rng),
                "steady_s": eval_cost(Problem(swarmplan.load_scenario(flows_sc)), n, rng)}
        if name == "bay_of_islands":
            try:
                cost["gridded_s"] = eval_cost(Problem(swarmplan.load_scenario(GRIDDED)), n, rng)
            except swarmplan.ScenarioError as err:  # the readers are an optional extra
                cost["gridded_s"] = None
                print(f"gridded: {err}")
        cost["steady_over_still"] = cost["steady_s"] / cost["still_s"]
        if cost.get("gridded_s"):
            cost["gridded_over_still"] = cost["gridded_s"] / cost["still_s"]
        costs.append(cost)
        print(json.dumps(cost))
    if args.tiny:
        return
    RESULTS.mkdir(exist_ok=True)
    result = {"current": current, "wind": wind, "seeds": seeds, "plans": rows, "cost_per_evaluation": costs}
    (RESULTS / "flows.json").write_text(json.dumps(result, indent=1) + "\n")
    lines = ["# Flows: the still-water plan flown in the flow vs the flow-aware plan", "",
             f"Current {current[0]:g} m/s toward {current[1]:g} deg on the boats, wind {wind[0]:g} m/s toward "
             f"{wind[1]:g} deg on the aircraft; default solver and envelope; `python benchmarks/flows.py`.", "",
             "| scenario | seed | still ATT s | flown in the flow: ATT s | arrival spread s | conflicting pairs "
             "| flow-aware ATT s | feasible |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        f = r["still_in_flow"]
        fmt = lambda v: "-" if v is None else f"{v:.1f}"  # noqa: E731
        lines.append(f"| {r['scenario']} | {r['seed']} | {r['still_att_s']:.1f} | {fmt(f['att_flown_s'])} | "
                     f"{fmt(f['arrival_spread_s'])} | {f['conflicting_pairs']} | {r['aware_att_s']:.1f} | "
                     f"{r['aware_feasible']} |")
    lines += ["", "Cost per evaluation (best of 3):", "", "| scenario | still us | steady flow us | ratio | gridded us | ratio |",
              "|---|---|---|---|---|---|"]
    for c in costs:
        g = c.get("gridded_s")
        grid = f"{1e6 * g:.1f} | {c['gridded_over_still']:.2f}" if g else "- | -"
        lines.append(f"| {c['scenario']} | {1e6 * c['still_s']:.1f} | {1e6 * c['steady_s']:.1f} | "
                     f"{c['steady_over_still']:.2f} | {grid} |")
    (RESULTS / "flows.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {RESULTS / 'flows.md'}")


if __name__ == "__main__":
    main()
