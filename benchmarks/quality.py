"""Plan quality side by side: the paper's SaDE, the default L-SHADE and scipy's DE.

``python benchmarks/quality.py [--seeds 10] [--quick] [--scenario PATH ...] [--methods a,b]``
(``--from-json benchmarks/results/quality.json`` redoes the table and plot from saved runs).

Every scenario in ``examples/`` (``*.json`` and ``*/scenario.json``; one that fails to
load is skipped with a message) is planned with each method and seeds 1..N, all at the
same budget of evaluations (the scenario's ``population * (generations + 1)``, 100,200
on the paper lake) and under the same constraint checks (continuous time check,
graded violations):

- ``sade``: the paper's SaDE (``--algorithm sade``: random start, eq. 20);
- ``lshade``: the default (L-SHADE, three quarters of the start from the shortest paths);
- ``scipy-de``: ``scipy.optimize.differential_evolution`` (its defaults, best1bin,
  vectorised, no polish, no early stop) on the penalised scalar ``ATT + M * cv``
  with the scenario's ``M``, population as close to the scenario's as ``popsize * D``
  allows;
- without ``--quick``, also ablations: ``sade+seeds`` (SaDE with the same seeding),
  ``lshade-noseed``, and ``sade-paper`` (the paper's own settings: discrete time check,
  eq. 18 penalty; its plans are then re-checked under the continuous check, and the
  feasible count is that of the re-check).

The table (``benchmarks/results/quality.md``) gives, per method, the feasible runs,
median and best final ATT (feasible runs only), the median gap to the lower bound of
:mod:`swarmplan.bound`, evaluations to the first feasible plan, wall time, the
evaluations needed to reach the SaDE runs' median final ATT and the wall time to reach
the scipy runs' median final ATT (medians over the runs; "-" when fewer than half of
the runs get there).  ``quality.png`` shows the convergence curves (median over seeds
of the best feasible ATT so far).  Timings are one process on one core (numba pinned
to one thread) with compilation excluded.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from scipy.optimize import differential_evolution  # noqa: E402

import swarmplan  # noqa: E402
from swarmplan.bound import lower_bound  # noqa: E402
from swarmplan.problem import Problem  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
MAIN = ("sade", "lshade", "scipy-de")
ABLATIONS = ("sade+seeds", "lshade-noseed", "sade-paper")
PLAN_OPTIONS = {
    "sade": dict(algorithm="sade", penalty="feasibility"),
    "lshade": dict(algorithm="lshade"),
    "sade+seeds": dict(algorithm="sade", penalty="feasibility", seeding=True),
    "lshade-noseed": dict(algorithm="lshade", seeding=False),
    "sade-paper": dict(algorithm="sade", time_check="discrete", penalty="paper"),
}


@dataclass
class Run:
    """One run: final ATT (nan when infeasible) and its curve.

    ``nfev``, ``best``, ``t`` are arrays (k,): evaluations so far, best feasible ATT so
    far in seconds (inf before the first feasible plan), wall seconds since the start.
    """

    att: float
    feasible: bool
    wall: float
    nfev: np.ndarray
    best: np.ndarray
    t: np.ndarray

    def summary(self) -> dict:
        """JSON-ready: final numbers and the curve (where the best changed)."""
        best = np.round(self.best, 2)  # centiseconds: finer steps only bloat the file
        changed = best[1:] != best[:-1]  # inf == inf before the first feasible plan
        keep = np.flatnonzero(np.r_[True, changed])
        keep = np.union1d(keep, [len(self.best) - 1])
        best = [b if math.isfinite(b) else None for b in best[keep].tolist()]
        return {"att_s": self.att if self.feasible else None, "feasible": self.feasible, "wall_s": self.wall,
                "nfev": self.nfev[keep].tolist(), "best_att_s": best, "t_s": self.t[keep].round(4).tolist()}

    @classmethod
    def from_summary(cls, d: dict) -> "Run":
        best = np.array([math.inf if b is None else b for b in d["best_att_s"]], dtype=float)
        att = math.nan if d["att_s"] is None else d["att_s"]
        return cls(att, d["feasible"], d["wall_s"], np.array(d["nfev"]), best, np.array(d["t_s"]))

    def first(self, target: float = math.inf, of: str = "nfev") -> float:
        """Evaluations (or seconds, ``of="t"``) until a feasible best <= ``target``; inf if never."""
        hit = np.flatnonzero(np.isfinite(self.best) & (self.best <= target))
        return float(getattr(self, of)[hit[0]]) if hit.size else math.inf


def run_plan(sc, seed: int, method: str, budget: int) -> Run:
    """Plan with :func:`swarmplan.plan`, recording the progress of each generation."""
    opts = dict(PLAN_OPTIONS[method])
    pop = sc.solver.population
    gens = max(0, budget // pop - 1)
    curve = []
    t0 = time.perf_counter()

    def progress(d):
        best = d["best_att"] if d["best_att"] is not None else math.inf
        curve.append((d["evaluations"], best, time.perf_counter() - t0))

    # A fixed-budget comparison: every method runs its whole budget (no convergence stop).
    p = swarmplan.plan(sc, seed=seed, population=pop, generations=gens, progress=progress, early_stop=False, **opts)
    wall = time.perf_counter() - t0
    feasible = p.feasible
    if opts.get("time_check") == "discrete":  # the curve stays that of the discrete check
        feasible = swarmplan.check(sc, p, time_check="continuous", penalty="feasibility").feasible
    nfev, best, t = (np.array(c) for c in zip(*curve))
    return Run(p.att_s if feasible else math.nan, feasible, wall, nfev, np.minimum.accumulate(best), t)


def run_scipy(sc, seed: int, budget: int) -> Run:
    """``scipy.optimize.differential_evolution`` on ``ATT + M * cv``, vectorised."""
    problem = Problem(sc)
    D = problem.dim
    popsize = max(1, round(sc.solver.population / D))
    NP = popsize * D
    curve = []
    best = [math.inf]
    t0 = time.perf_counter()

    def objective(xt):  # scipy hands (D, S) and wants (S,)
        ev = problem.evaluate(xt.T)
        if ev.feasible.any():
            best[0] = min(best[0], float(ev.att[ev.feasible].min()))
        curve.append((problem.n_evaluations, best[0], time.perf_counter() - t0))
        return ev.att + problem.M * ev.cv

    res = differential_evolution(objective, list(zip(problem.lower, problem.upper)), popsize=popsize,
                                 maxiter=max(0, budget // NP - 1), tol=0.0, atol=0.0, polish=False,
                                 vectorized=True, updating="deferred", rng=np.random.default_rng(seed))
    wall = time.perf_counter() - t0
    final = Problem(sc).evaluate(res.x[None, :])
    feasible = bool(final.feasible[0])
    nfev, b, t = (np.array(c) for c in zip(*curve))
    return Run(float(final.att[0]) if feasible else math.nan, feasible, wall, nfev, b, t)


def run(sc, seed: int, method: str, budget: int) -> Run:
    return run_scipy(sc, seed, budget) if method == "scipy-de" else run_plan(sc, seed, method, budget)


def _median(values) -> float:
    """Median where inf means "never": inf when fewer than half the values are finite."""
    v = np.asarray(list(values), dtype=float)
    return float(np.median(v)) if v.size else math.nan


def _fmt(v: float, digits: int = 1, unit: str = "") -> str:
    return "-" if not math.isfinite(v) else f"{v:,.{digits}f}{unit}"


def scenarios(paths: list[str] | None) -> list[tuple[str, object]]:
    """The scenarios to run, loaded; those that fail are reported and skipped."""
    files = [Path(p) for p in paths] if paths else sorted(
        [*ROOT.glob("examples/*.json"), *ROOT.glob("examples/*/scenario.json")])
    out = []
    for f in files:
        try:
            out.append((str(f.relative_to(ROOT) if f.is_relative_to(ROOT) else f), swarmplan.load_scenario(f)))
        except Exception as exc:  # noqa: BLE001 - a broken example must not stop the benchmark
            print(f"skipping {f}: {exc}", file=sys.stderr)
    return out


def table(name: str, sc, runs: dict[str, list[Run]], bound_s: float, budget: int) -> tuple[list[str], dict]:
    """Markdown lines for one scenario and the numbers behind the issue's claims."""
    finals = {m: [r.att for r in rs if r.feasible] for m, rs in runs.items()}
    # A method's "median final ATT", inf when most of its runs end infeasible.
    target = {m: _median([r.att if r.feasible else math.inf for r in rs]) for m, rs in runs.items()}
    sade_target, scipy_target = target.get("sade", math.inf), target.get("scipy-de", math.inf)
    lines = [f"### {name}", "",
             f"{len(sc.platforms)} platforms, D = {Problem(sc).dim}, budget {budget:,} evaluations, "
             f"ATT lower bound {bound_s:.1f} s; SaDE's median final ATT {_fmt(sade_target)} s, "
             f"scipy's {_fmt(scipy_target)} s.", "",
             "| method | feasible | median ATT (s) of feasible runs | best ATT (s) | gap to bound | evals to 1st feasible "
             "| wall (s) | evals to SaDE median | time to scipy median (s) |",
             "|---|---|---|---|---|---|---|---|---|"]
    claims = {"sade_target": sade_target, "scipy_target": scipy_target}
    for m, rs in runs.items():
        med = _median(finals[m]) if finals[m] else math.nan
        best = min(finals[m]) if finals[m] else math.nan
        gap = 100.0 * (med - bound_s) / bound_s if math.isfinite(med) else math.nan
        first = _median(r.first() for r in rs)
        wall = _median(r.wall for r in rs)
        to_sade = _median(r.first(sade_target) for r in rs) if math.isfinite(sade_target) else math.inf
        to_scipy = _median(r.first(scipy_target, "t") for r in rs) if math.isfinite(scipy_target) else math.inf
        lines.append(f"| {m} | {len(finals[m])}/{len(rs)} | {_fmt(med)} | {_fmt(best)} | {_fmt(gap, 2, ' %')} "
                     f"| {_fmt(first, 0)} | {_fmt(wall, 2)} | {_fmt(to_sade, 0)} | {_fmt(to_scipy, 2)} |")
        claims[m] = dict(median=med, feasible=len(finals[m]), runs=len(rs), wall=wall, to_sade=to_sade,
                         to_scipy=to_scipy)
    return lines, claims


def verdict(claims: dict, budget: int) -> list[str]:
    """The issue's criteria on the paper lake, measured."""
    s, l, d = claims.get("sade"), claims.get("lshade"), claims.get("scipy-de")
    out = []
    if s and l and not math.isfinite(claims["sade_target"]):
        out.append(f"- L-SHADE feasible in {l['feasible']}/{l['runs']} runs, SaDE in {s['feasible']}/{s['runs']}.")
    elif s and l:
        out.append(f"- L-SHADE feasible in {l['feasible']}/{l['runs']} runs; median ATT "
                   f"{_fmt(l['median'])} s vs SaDE's {_fmt(s['median'])} s: "
                   f"{_fmt(100 * (1 - l['median'] / s['median']), 2)} % lower.")
        out.append(f"- L-SHADE reaches SaDE's median final ATT after {_fmt(l['to_sade'], 0)} evaluations "
                   f"(median), {_fmt(100 * l['to_sade'] / budget, 1)} % of the {budget:,} budget.")
    if d and l and not math.isfinite(claims["scipy_target"]):
        out.append(f"- scipy DE feasible in {d['feasible']}/{d['runs']} runs.")
    elif d and l:
        out.append(f"- scipy DE: {_fmt(d['wall'], 2)} s for its run (median); L-SHADE reaches scipy's median "
                   f"final ATT in {_fmt(l['to_scipy'], 3)} s (median, seeding included): "
                   f"{_fmt(d['wall'] / l['to_scipy'], 0)}x faster.")
    return out


def plot(results: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(results)
    cols = min(n, 2)
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(6.5 * cols, 4.5 * rows), squeeze=False)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    for ax, (name, (runs, bound_s)) in zip(axes.flat, results.items()):
        top = []
        for m, rs in runs.items():
            grid = np.unique(np.concatenate([r.nfev for r in rs]))
            curves = np.array([r.best[np.clip(np.searchsorted(r.nfev, grid, side="right") - 1, 0, None)]
                               for r in rs])
            curves[:, grid < np.array([r.nfev[0] for r in rs]).max()] = np.inf
            med = np.sort(curves, axis=0)[(len(rs) - 1) // 2]
            ok = np.isfinite(med)
            if ok.any():
                ax.step(grid[ok], med[ok], where="post", label=m, lw=1.6 if m in MAIN else 1.0,
                        ls="-" if m in MAIN else "--", color=f"C{(MAIN + ABLATIONS).index(m)}")
                top.append(med[ok][0])
        ax.axhline(bound_s, color="k", lw=0.8, ls=":", label="lower bound")
        ax.set_xscale("log")
        if top:
            ax.set_ylim(bound_s * 0.995, min(max(top), bound_s * 1.3))
        ax.set_title(name)
        ax.set_xlabel("evaluations")
        ax.set_ylabel("best feasible ATT (s), median over seeds")
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def collect(args, seeds: int, methods: list[str]) -> dict:
    """Run every method on every scenario: ``{name: (runs by method, bound)}``."""
    swarmplan.plan(None, seed=0, generations=2)  # compile the kernels outside the timings
    results = {}
    for name, sc in scenarios(args.scenario):
        budget = sc.solver.population * (sc.solver.generations + 1)
        runs = {}
        for m in methods:
            runs[m] = []
            for seed in range(1, seeds + 1):
                runs[m].append(run(sc, seed, m, budget))
                r = runs[m][-1]
                print(f"{name} {m} seed {seed}: ATT {_fmt(r.att)} feasible={r.feasible} {r.wall:.2f} s", flush=True)
        results[name] = (runs, lower_bound(sc).att_lower_bound_s)
    return results


def load_runs(path: Path) -> dict:
    """The results saved in ``quality.json`` (to redo the table and plot without running)."""
    raw = json.loads(path.read_text(encoding="utf-8"))
    return {name: ({m: [Run.from_summary(d) for d in rs] for m, rs in entry["runs"].items()}, entry["bound_s"])
            for name, entry in raw.items()}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--quick", action="store_true", help="3 seeds, main methods only")
    ap.add_argument("--scenario", action="append", help="scenario file(s) instead of examples/")
    ap.add_argument("--methods", help="comma-separated subset of " + ",".join(MAIN + ABLATIONS))
    ap.add_argument("--out", type=Path, default=RESULTS)
    ap.add_argument("--from-json", type=Path, help="redo table and plot from a saved quality.json")
    args = ap.parse_args(argv)
    seeds = 3 if args.quick and args.seeds == 10 else args.seeds
    methods = args.methods.split(",") if args.methods else list(MAIN if args.quick else MAIN + ABLATIONS)
    args.out.mkdir(parents=True, exist_ok=True)
    results = load_runs(args.from_json) if args.from_json else collect(args, seeds, methods)
    seeds = max(len(rs) for runs, _ in results.values() for rs in runs.values())
    md = ["# Plan quality: SaDE vs L-SHADE vs scipy DE", "",
          f"Seeds 1..{seeds}; command: `python benchmarks/quality.py{' --quick' if args.quick else ''}"
          f"{f' --seeds {args.seeds}' if args.seeds != 10 else ''}`. See the module docstring for the setup.", ""]
    for name, (runs, bound_s) in results.items():
        sc = swarmplan.load_scenario(ROOT / name if not Path(name).is_absolute() else name)
        budget = sc.solver.population * (sc.solver.generations + 1)
        lines, claims = table(name, sc, runs, bound_s, budget)
        md += lines + [""] + verdict(claims, budget) + [""]
        print("\n".join(lines + verdict(claims, budget)), flush=True)
    (args.out / "quality.md").write_text("\n".join(md) + "\n", encoding="utf-8")
    plot(results, args.out / "quality.png")
    if not args.from_json:
        raw = {name: {"bound_s": b, "runs": {m: [r.summary() for r in rs] for m, rs in runs.items()}}
               for name, (runs, b) in results.items()}
        (args.out / "quality.json").write_text(json.dumps(raw) + "\n", encoding="utf-8")
    print(f"wrote {args.out / 'quality.md'}, quality.png and quality.json (every run's final ATT and curve)")


if __name__ == "__main__":
    main()
