"""The paper lake under each time check and penalty: 5 seeds each.

``python benchmarks/modes.py [--seeds 5] [--algorithm sade]`` prints, per combination,
ATT per seed, how many runs are feasible, the generation of the first feasible plan,
and whether the plan holds under the *continuous* check (the exact one).
"""

from __future__ import annotations

import argparse
import statistics

import swarmplan


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--algorithm", default="sade")
    ap.add_argument("--scenario", default=None)
    ap.add_argument("--flyable", action="store_true")
    args = ap.parse_args()
    sc = swarmplan.load_scenario(args.scenario)
    mode = "flyable" if args.flyable else "polyline"
    print(f"| time check | penalty | ATT per seed (s) | median ATT | feasible | first feasible gen "
          f"| holds under continuous check |")
    print("|---|---|---|---|---|---|---|")
    for tc in ("discrete", "continuous"):
        for pen in ("paper", "feasibility"):
            atts, feas, firsts, exact = [], 0, [], 0
            for seed in range(1, args.seeds + 1):
                p = swarmplan.plan(sc, seed=seed, algorithm=args.algorithm, time_check=tc, penalty=pen,
                                   constraint_mode=mode)
                atts.append(p.att_s)
                feas += p.feasible
                firsts.append(p.history["first_feasible_generation"])
                exact += swarmplan.check(sc, p, time_check="continuous").feasible
            print(f"| {tc} | {pen} | {', '.join(f'{a:.1f}' for a in atts)} | {statistics.median(atts):.1f} "
                  f"| {feas}/{args.seeds} | {', '.join(str(f) for f in firsts)} | {exact}/{args.seeds} |")


if __name__ == "__main__":
    main()
