"""How planning scales with the swarm size (issue 10, "Swarms, not squads").

``python benchmarks/scale.py [--sizes 8,16,32,64,128,256] [--seeds 1,2,3,4,5] [--plan-seeds 1-3]
[--methods default,lshade] [--crossing mirror|local] [--layout swarm|strait] [--tolerance DELAY_S,SPEED_PCT]
[--layers 60,90,120] [--arrival-window SECONDS] [--timeout-s 900] [--out benchmarks/results]``

For every size N, seed s and method M, the scenario ``make_swarm(N, s, crossing=C)`` of
``benchmarks/scale_scenarios.py`` (``--crossing``: ``mirror``, the default, every route
of a domain crossing near the centre; ``local``, routes crossing only within small
blocks, so the conflicts grow about linearly in N; ``--layout strait``: ``make_strait``
instead, the chokepoint crossing of issue 22: two headlands, islands, a no-fly circle on the
aircraft's lines; ``--tolerance``: the execution envelope written into every scenario,
e.g. ``0,0``; by default none is written and the planner's default applies; ``--layers``:
the air domain's ``altitude_layers_m``, none by default; ``--arrival-window``: the
scenarios' ``arrival_window_s``, none by default) is planned with ``swarmplan.plan(scenario, seed=s)``
(method ``default``: no ``algorithm=``, whatever the planner's default is) or
``swarmplan.plan(scenario, seed=s, algorithm=M)`` (``--plan-seeds``: with each of those
seeds instead, every scenario planned several times: one run per scenario cannot tell two
variants of the search apart, the random stream alone moves a 128-vehicle strait's gap
between 1.35 and 1.59 %), **each run in a fresh subprocess**
(``python benchmarks/scale.py --one N SEED METHOD OUT.json [CROSSING [LAYOUT [TOLERANCE
[LAYERS [PLAN_SEED [WINDOW]]]]]]``), so that peak memory
(the child's ``VmHWM``) is per run.  A run whose process exceeds ``--timeout-s`` (the
whole child: start-up, scenario, plan, re-check) is killed and counts as infeasible
with wall = timeout.  Before the sweep one tiny warm-up child
fills numba's on-disk cache, so the runs exclude compilation.

Each child times ``plan()`` with ``time.perf_counter``, writes the plan file to a
temporary directory, re-checks it independently with ``swarmplan.check(scenario,
plan_file, time_check="continuous")`` and reports: feasible, wall time, evaluations,
time per evaluation, gap to the ATT lower bound, peak RSS after ``plan()``, plan file
size, failures per constraint and whether the re-check agrees.  Rows record the
``crossing``; ``scale.md`` names it in its title and above the table.

Output: per (method, N) feasible k/runs, median wall, evaluations, microseconds per
evaluation, gap (feasible runs), max peak RSS, median plan size; the growth exponent
of the median wall time in N (least squares on log-log, over the N where every run
was feasible and over all N) and wall(128) / wall(32).  Files: ``scale.md``,
``scale.json`` (raw rows, written after every run) and ``scale.png`` in ``--out``; away
from the defaults the name says the options (:func:`results_stem`, e.g.
``scale-strait-tol0,0-layers.md``).
``--from-json PATH`` redraws table and plot from saved rows without running; with
``--merge NEW.json`` it first replaces those rows that ``NEW.json`` re-ran (same N, seed, plan seed
and method; e.g. a few runs re-done with ``--out`` elsewhere) and lists the re-runs under the table.

``--push``: N = 512 and 1000, one seed (the first of ``--seeds``), 600 s timeout
(unless ``--timeout-s`` is given); writes ``scale-push.*`` and reports the largest N
planned feasibly within the timeout.  Once a size times out, larger ones are skipped.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import shlex
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
RESULTS = HERE / "results"
SIZES = (8, 16, 32, 64, 128, 256)
PUSH_SIZES = (512, 1000)
CONSTRAINTS = ("geofence", "turning", "collision", "communication")


# -- the child: one run ------------------------------------------------------------


def _vm_hwm_mib(pid: int | str = "self") -> float | None:
    """Peak resident set size (``VmHWM``) of a process in MiB, None when unreadable."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    except (OSError, ValueError, IndexError):
        pass
    return None


def _plan_kwargs(method: str) -> dict:
    return {} if method == "default" else {"algorithm": method}


def scenario(n: int, seed: int, crossing: str = "mirror", layout: str = "swarm", tolerance: str = "default",
             layers: str = "none", window: str = "0") -> dict:
    """The scenario dict of one run: ``make_swarm`` or ``make_strait`` (``layout``), with
    ``tolerance`` ("default": no block; "DELAY_S,SPEED_PCT": that envelope), ``layers``
    ("none", or "A1,A2,...": the air domain's ``altitude_layers_m``, metres) and
    ``window`` (seconds, the ``arrival_window_s``; "0": none written)."""
    sys.path.insert(0, str(HERE))
    import scale_scenarios

    data = getattr(scale_scenarios, LAYOUTS[layout])(n, seed, crossing=crossing)
    if tolerance != "default":
        delay, pct = (float(v) for v in tolerance.split(","))
        data["tolerance"] = {"delay_s": delay, "speed_pct": pct}
    if layers != "none":
        scale_scenarios.with_layers(data, [float(v) for v in layers.split(",")])
    if float(window) > 0:
        data["arrival_window_s"] = float(window)
    return data


def run_one(n: int, seed: int, method: str, out: Path, crossing: str = "mirror", layout: str = "swarm",
            tolerance: str = "default", layers: str = "none", plan_seed: int | str | None = None,
            window: str = "0") -> dict:
    """Plan :func:`scenario` with ``method`` in this process; write the row to ``out``.
    ``plan_seed``: the planner's seed (default ``seed``, the scenario's)."""
    plan_seed = seed if plan_seed in (None, "") else int(plan_seed)
    import resource

    import swarmplan

    sc = swarmplan.load_scenario(scenario(n, seed, crossing, layout, tolerance, layers, window))
    t0 = time.perf_counter()
    p = swarmplan.plan(sc, seed=plan_seed, **_plan_kwargs(method))
    wall = time.perf_counter() - t0
    rss = _vm_hwm_mib()
    if rss is None:  # not Linux: ru_maxrss is KiB on Linux, bytes on macOS
        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / (1024.0 if sys.platform != "darwin" else 2**20)
    plan_path = out.with_suffix(".plan.json")
    p.write(plan_path)
    checked = swarmplan.check(sc, plan_path, time_check="continuous")
    evals = int(p.solver.get("evaluations") or 0)
    fails = Counter(f["constraint"] for f in p.failures)
    row = {
        "n": n, "seed": seed, "plan_seed": plan_seed, "method": method, "crossing": crossing, "layout": layout,
        "tolerance": tolerance,
        "layers": layers, "arrival_window_s": float(window), "algorithm": p.solver.get("algorithm"),
        "max_hold_s": float(p.holds.max(initial=0.0)), "mission_time_s": p.mission_time_s,
        "status": "ok", "feasible": bool(p.feasible), "att_s": p.att_s,
        "wall_s": wall, "solver_wall_s": p.solver.get("wall_s"), "evaluations": evals,
        "us_per_eval": 1e6 * wall / evals if evals else None,
        "gap_pct": (p.bound or {}).get("gap_pct"),
        "peak_rss_mib": rss, "peak_rss_mib_after_check": _vm_hwm_mib(),
        "plan_kb": plan_path.stat().st_size / 1024.0,
        "failures": len(p.failures), "failures_by_constraint": {c: fails.get(c, 0) for c in CONSTRAINTS},
        "check_feasible": bool(checked.feasible), "check_agrees": bool(checked.feasible) == bool(p.feasible),
        "dim": sum(2 * pl.waypoints for pl in sc.platforms), "pairs": n * (n - 1) // 2,
        "solver": {k: v for k, v in p.solver.items() if isinstance(v, (int, float, str, bool)) or v is None},
    }
    out.write_text(json.dumps(row, allow_nan=False, default=float) + "\n", encoding="utf-8")
    return row


def warm_up(methods: list[str]) -> None:
    """Fill numba's on-disk cache (a tiny scenario, two generations per method)."""
    sys.path.insert(0, str(HERE))
    import swarmplan
    from scale_scenarios import make_swarm

    sc = swarmplan.load_scenario(make_swarm(4, 0))
    for m in methods:
        swarmplan.plan(sc, seed=0, generations=2, **_plan_kwargs(m))


# -- the parent: the sweep ---------------------------------------------------------


def _child_cmd(*args: str) -> list[str]:
    return [sys.executable, str(Path(__file__).resolve()), *args]


def _child_env() -> dict:
    env = dict(os.environ)
    src = str(ROOT / "src")
    env["PYTHONPATH"] = src + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


def spawn(n: int, seed: int, method: str, timeout_s: float, crossing: str = "mirror", layout: str = "swarm",
          tolerance: str = "default", layers: str = "none", plan_seed: int | None = None,
          window: str = "0") -> dict:
    """One run in a fresh subprocess, killed after ``timeout_s`` (``plan_seed``: the
    planner's seed, default ``seed``; ``window``: the arrival window, seconds)."""
    plan_seed = seed if plan_seed is None else int(plan_seed)
    with tempfile.TemporaryDirectory(prefix="swarmplan-scale-") as tmp:
        out = Path(tmp) / f"run-{n}-{seed}-{plan_seed}-{method}.json"
        log = Path(tmp) / "child.log"
        t0 = time.perf_counter()
        with log.open("wb") as fh:
            proc = subprocess.Popen(_child_cmd("--one", str(n), str(seed), method, str(out), crossing, layout, tolerance,
                                              layers, str(plan_seed), window),
                                    env=_child_env(),
                                    stdout=fh, stderr=subprocess.STDOUT, start_new_session=True)
            peak, timed_out = None, False
            while proc.poll() is None:
                peak = _vm_hwm_mib(proc.pid) or peak
                if time.perf_counter() - t0 > timeout_s:
                    timed_out = True
                    os.killpg(proc.pid, signal.SIGKILL)  # our own child's process group
                    proc.wait()
                    break
                time.sleep(0.2)
        elapsed = time.perf_counter() - t0
        base = {"n": n, "seed": seed, "plan_seed": plan_seed, "method": method, "crossing": crossing,
                "process_s": elapsed}
        if timed_out:
            return {**base, "status": "timeout", "feasible": False, "wall_s": float(timeout_s), "peak_rss_mib": peak}
        if proc.returncode != 0 or not out.exists():
            tail = log.read_text(errors="replace").strip().splitlines()[-5:]
            return {**base, "status": f"error (exit {proc.returncode})", "feasible": False, "wall_s": None,
                    "peak_rss_mib": peak, "error": "\n".join(tail)}
        return {**base, **json.loads(out.read_text())}


# -- summaries, table, plot --------------------------------------------------------


def _median(xs):
    xs = [x for x in xs if x is not None and math.isfinite(x)]
    return statistics.median(xs) if xs else None


def summarize(rows: list[dict]) -> list[dict]:
    """One entry per (method, N)."""
    out = []
    methods = list(dict.fromkeys(r["method"] for r in rows))
    for m in methods:
        for n in sorted({r["n"] for r in rows if r["method"] == m}):
            rs = [r for r in rows if r["method"] == m and r["n"] == n]
            feas = [r for r in rs if r.get("feasible")]
            fails = Counter()
            for r in rs:
                fails.update(r.get("failures_by_constraint") or {})
            rss = [r.get("peak_rss_mib") for r in rs if r.get("peak_rss_mib") is not None]
            out.append({
                "method": m, "n": n, "runs": len(rs), "feasible": len(feas),
                "timeouts": sum(r.get("status") == "timeout" for r in rs),
                "errors": sum(str(r.get("status", "")).startswith("error") for r in rs),
                "check_disagrees": sum(r.get("check_agrees") is False for r in rs),
                "checked": sum(r.get("check_agrees") is not None for r in rs),
                "wall_s": _median([r.get("wall_s") for r in rs]),
                "evaluations": _median([r.get("evaluations") for r in rs]),
                "us_per_eval": _median([r.get("us_per_eval") for r in rs]),
                "gap_pct": _median([r.get("gap_pct") for r in feas]),
                "peak_rss_mib": max(rss) if rss else None,
                "plan_kb": _median([r.get("plan_kb") for r in rs]),
                "failures": _median([r.get("failures") for r in rs if "failures" in r]),
                "failures_by_constraint": {c: fails.get(c, 0) for c in CONSTRAINTS},
            })
    return out


def _slope(points: list[tuple[float, float]]) -> float | None:
    pts = [(n, w) for n, w in points if w is not None and w > 0]
    if len({n for n, _ in pts}) < 2:
        return None
    xs, ys = [math.log(n) for n, _ in pts], [math.log(w) for _, w in pts]
    mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
    return sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sum((x - mx) ** 2 for x in xs)


def growth(summary: list[dict]) -> dict:
    """Per method: log-log slope of median wall in N (all-feasible N, all N) and wall(128)/wall(32)."""
    out = {}
    for m in dict.fromkeys(s["method"] for s in summary):
        ss = [s for s in summary if s["method"] == m]
        wall = {s["n"]: s["wall_s"] for s in ss}
        ratio = wall[128] / wall[32] if wall.get(128) and wall.get(32) else None
        out[m] = {
            "exponent_all_feasible": _slope([(s["n"], s["wall_s"]) for s in ss if s["feasible"] == s["runs"]]),
            "exponent_all": _slope([(s["n"], s["wall_s"]) for s in ss]),
            "ratio_128_32": ratio,
        }
    return out


def _fmt(v, spec: str = ",.2f", none: str = "-") -> str:
    return none if v is None else format(v, spec)


def table(summary: list[dict]) -> list[str]:
    head = ("| method | N | feasible | median wall (s) | median evaluations | median µs/eval | median gap % "
            "(feasible) | max peak RSS (MiB) | median plan (kB) | failures (geo/turn/coll/link, all runs) | re-check agrees |")
    lines = [head, "|" + "---|" * head.count(" | ") + "---|"]
    for s in summary:
        f = s["failures_by_constraint"]
        extra = []
        if s["timeouts"]:
            extra.append(f"{s['timeouts']} timed out")
        if s["errors"]:
            extra.append(f"{s['errors']} errors")
        feas = f"{s['feasible']}/{s['runs']}" + (f" ({', '.join(extra)})" if extra else "")
        lines.append(f"| {s['method']} | {s['n']} | {feas} | {_fmt(s['wall_s'])} | {_fmt(s['evaluations'], ',.0f')} "
                     f"| {_fmt(s['us_per_eval'], ',.1f')} | {_fmt(s['gap_pct'])} | {_fmt(s['peak_rss_mib'], ',.0f')} "
                     f"| {_fmt(s['plan_kb'], ',.0f')} | {f['geofence']}/{f['turning']}/{f['collision']}/"
                     f"{f['communication']} | {s['checked'] - s['check_disagrees']}/{s['checked']} |")
    return lines


def growth_lines(g: dict) -> list[str]:
    lines = []
    for m, e in g.items():
        lines.append(f"- `{m}`: wall ~ N^{_fmt(e['exponent_all_feasible'], '.2f', '?')} over the N where every run "
                     f"was feasible, N^{_fmt(e['exponent_all'], '.2f', '?')} over all N; "
                     f"wall(128) / wall(32) = {_fmt(e['ratio_128_32'], '.1f')}")
    return lines


def plot(rows: list[dict], summary: list[dict], path: Path, crossing: str = "mirror") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 5))
    methods = list(dict.fromkeys(s["method"] for s in summary))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, m in enumerate(methods):
        c = colors[k % len(colors)]
        ss = [s for s in summary if s["method"] == m and s["wall_s"]]
        ax.plot([s["n"] for s in ss], [s["wall_s"] for s in ss], "-o", color=c, label=f"{m} (median)")
        ok = [r for r in rows if r["method"] == m and r.get("wall_s") and r.get("feasible")]
        bad = [r for r in rows if r["method"] == m and r.get("wall_s") and not r.get("feasible")]
        ax.scatter([r["n"] for r in ok], [r["wall_s"] for r in ok], s=12, color=c, alpha=0.5)
        ax.scatter([r["n"] for r in bad], [r["wall_s"] for r in bad], s=40, color=c, marker="x",
                   label=f"{m}: infeasible run" if bad else None)
    ref = [s for s in summary if s["wall_s"]]
    if ref:
        n0 = min(s["n"] for s in ref)
        w0 = min(s["wall_s"] for s in ref if s["n"] == n0)
        ns = sorted({s["n"] for s in ref})
        ax.plot(ns, [w0 * n / n0 for n in ns], "k--", lw=1, label="linear in N (reference)")
    timeouts = sorted({r["wall_s"] for r in rows if r.get("status") == "timeout"})
    for t in timeouts:
        ax.axhline(t, color="grey", lw=0.8, ls=":")
    ax.set_xscale("log", base=2)
    ax.set_yscale("log")
    ax.set_xlabel("platforms N")
    ax.set_ylabel("wall time of plan() (s)")
    ax.set_title(f"swarmplan scaling: make_swarm(N, seed, crossing={crossing!r})")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def machine_note() -> str:
    return (f"{os.cpu_count()} cores ({platform.machine()}, {platform.system()} {platform.release()}), "
            f"Python {platform.python_version()}; one run at a time, each in a fresh process")


def report(rows: list[dict], out: Path, stem: str, command: str, meta: dict | None = None,
           push: bool = False) -> str:
    """Print and write the table, exponents, ``<stem>.md`` and ``<stem>.png``."""
    summary = summarize(rows)
    g = growth(summary)
    meta = meta or {}
    crossing = _crossing(rows, meta)
    lines = [f"# Scaling: plan() wall time vs swarm size{' (push)' if push else ''}, crossing = {crossing}", "",
             f"Command: `{command}`", "",
             f"Machine: {meta.get('machine', machine_note())}.", "",
             f"Scenarios: `benchmarks/scale_scenarios.py` `{LAYOUTS[meta.get('layout', 'swarm')]}(N, seed, "
             f"crossing=\"{crossing}\")`, envelope {meta.get('tolerance', 'default')}, "
             f"air altitude layers {meta.get('layers', 'none')}, "
             f"arrival window {meta.get('arrival_window_s') or 0:g} s "
             f"(half UAVs, half USVs, west-to-east crossing in reversed order {CROSSING_NOTES.get(crossing, '')}, "
             f"{LAYOUT_NOTES[meta.get('layout', 'swarm')]}). "
             "`default` = `swarmplan.plan(scenario, seed=s)` with no `algorithm=`; other methods pass "
             "`algorithm=`. Wall = `time.perf_counter()` around `plan()` in the child (timeout runs: the "
             f"timeout, counted infeasible). Timeout per run: {meta.get('timeout_s', '?')} s.", "",
             f"Per (method, N), crossing = {crossing}:", "",
             *table(summary), "", "Growth of the median wall time (least squares on log N, log wall):", "",
             *growth_lines(g), ""]
    if meta.get("plan_seeds"):  # several runs per scenario: each one, to see the spread
        lines += ["Every run (scenario seed, plan seed):", "",
                  "| method | N | seed | plan seed | feasible | wall (s) | evaluations | gap % | failures |",
                  "|---|---|---|---|---|---|---|---|---|"]
        lines += [f"| {r['method']} | {r['n']} | {r['seed']} | {r.get('plan_seed', r['seed'])} | {r['feasible']} "
                  f"| {_fmt(r.get('wall_s'))} | {_fmt(r.get('evaluations'), ',.0f')} | {_fmt(r.get('gap_pct'))} "
                  f"| {r.get('failures', '-')} |" for r in rows]
        lines.append("")
    for rerun in meta.get("reruns", []):
        which = ", ".join(f"N={r[0]} seed={r[1]}" + (f" plan seed={r[3]}" if len(r) > 3 else "") for r in rerun["rows"])
        lines += [f"Rows run again or added on {rerun.get('started', '?')}: {which}, by `{rerun.get('command')}`.", ""]
    if push:
        best = {}
        for r in rows:
            if r.get("feasible"):
                best[r["method"]] = max(best.get(r["method"], 0), r["n"])
        for m in dict.fromkeys(r["method"] for r in rows):
            lines.append(f"- `{m}`: largest N planned feasibly within {meta.get('timeout_s', '?')} s: "
                         f"{best.get(m, 'none')}")
        lines.append("")
    bad = [r for r in rows if str(r.get("status", "")).startswith("error")]
    if bad:
        lines += ["Errors:", ""] + [f"- {r['method']} N={r['n']} seed={r['seed']}: "
                                    f"{r.get('error', '').splitlines()[-1] if r.get('error') else r['status']}"
                                    for r in bad] + [""]
    text = "\n".join(lines)
    out.mkdir(parents=True, exist_ok=True)
    (out / f"{stem}.md").write_text(text, encoding="utf-8")
    plot(rows, summary, out / f"{stem}.png", crossing)
    print(text)
    print(f"wrote {out / (stem + '.md')}, {out / (stem + '.png')}")
    return text


CROSSINGS = ("mirror", "local")
#: ``--layout``: the scenario maker of ``benchmarks/scale_scenarios.py``.
LAYOUTS = {"swarm": "make_swarm", "strait": "make_strait"}
LAYOUT_NOTES = {"swarm": "30 islands + 5 rocks, 2 no-fly zones, 3 waypoints each",
                "strait": "two headlands leaving an 8 km strait, 30 islands + 5 rocks, a no-fly circle on the "
                          "aircraft's straight lines, aircraft 2 waypoints, boats 3"}
CROSSING_NOTES = {"mirror": "(whole domain: one central conflict knot)",
                  "local": "within blocks of ~6 y-adjacent vehicles (conflicts ~ linear in N)"}


def _crossing(rows: list[dict], meta: dict) -> str:
    """The layout of a sweep: from its metadata, else its rows (rows before the option: mirror)."""
    if meta.get("crossing"):
        return str(meta["crossing"])
    found = sorted({r.get("crossing", "mirror") for r in rows}) or ["mirror"]
    return "+".join(found)


def _key(row: dict) -> tuple:
    return row["n"], row["seed"], row.get("plan_seed", row["seed"]), row["method"]


def merged(data: dict, new: dict) -> dict:
    """``data`` (a results file's content) with its rows replaced by ``new``'s rows of the
    same (N, seed, method), the others appended, and ``new``'s command listed under
    ``reruns``."""
    fresh = {_key(r): r for r in new["rows"]}
    rows = [fresh.pop(_key(r), r) for r in data["rows"]] + list(fresh.values())
    rerun = {"command": new.get("command"), "started": new.get("started"),
             "rows": [[r["n"], r["seed"], r["method"]] + ([r["plan_seed"]] if r.get("plan_seed", r["seed"]) != r["seed"]
                                                          else []) for r in new["rows"]]}
    return {**data, "rows": rows, "reruns": [*data.get("reruns", []), rerun]}


def results_stem(push: bool, crossing: str, layout: str, tolerance: str, layers: str,
                 plan_seeds: bool = False, window: str = "0") -> str:
    """The results' file name: ``scale``, with a part per option away from its default
    (e.g. ``scale-strait-tol0,0-layers`` for ``--layout strait --tolerance 0,0 --layers ...``,
    ``-plans`` with ``--plan-seeds``), so that one sweep does not overwrite another's."""
    parts = ["scale"] + ["push"] * push + ["local"] * (crossing == "local") + ["strait"] * (layout == "strait")
    parts += [f"tol{tolerance}"] * (tolerance != "default") + ["layers"] * (layers != "none")
    parts += [f"win{float(window):g}"] * (float(window) > 0)
    return "-".join(parts + ["plans"] * bool(plan_seeds))


def _ints(s: str) -> list[int]:
    out = []
    for part in s.split(","):
        part = part.strip()
        if "-" in part or ".." in part:
            a, b = part.replace("..", "-").split("-")
            out += list(range(int(a), int(b) + 1))
        elif part:
            out.append(int(part))
    return out


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--one"]:
        n, seed, method, out = argv[1:5]
        run_one(int(n), int(seed), method, Path(out), *argv[5:11])
        return
    if argv[:1] == ["--warm-up"]:
        warm_up(argv[1].split(","))
        return
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", type=_ints, default=list(SIZES), help="e.g. 8,16,32 (default 8..256)")
    ap.add_argument("--seeds", type=_ints, default=[1, 2, 3, 4, 5], help="e.g. 1,2 or 1-5 (default 1-5)")
    ap.add_argument("--plan-seeds", type=_ints, default=None,
                    help="plan every scenario seed with each of these planner seeds, e.g. 1-3 (default: the "
                         "scenario's own seed); one run per scenario cannot tell two variants of the search apart")
    ap.add_argument("--methods", default="default,lshade", help="comma-separated; 'default' = plan() without algorithm=")
    ap.add_argument("--crossing", choices=CROSSINGS, default="mirror",
                    help="scenario layout (make_swarm crossing=): 'mirror' (default, one central knot) or "
                         "'local' (routes cross within small blocks)")
    ap.add_argument("--layout", choices=tuple(LAYOUTS), default="swarm",
                    help="scenario maker: 'swarm' (make_swarm, default) or 'strait' (make_strait: chokepoints)")
    ap.add_argument("--tolerance", default="default",
                    help="execution envelope DELAY_S,SPEED_PCT written into every scenario (default: none written)")
    ap.add_argument("--layers", default="none",
                    help="altitude layers A1,A2,... (metres) written as the air domain's altitude_layers_m "
                         "with vertical_separation_m their smallest step (default: none, one altitude)")
    ap.add_argument("--arrival-window", default="0", metavar="SECONDS",
                    help="arrival_window_s written into every scenario: each vehicle may arrive up to this long "
                         "after the common arrival (default 0: none written, everybody arrives together)")
    ap.add_argument("--timeout-s", type=float, default=None, help="per run (default 900; 600 with --push)")
    ap.add_argument("--out", type=Path, default=None,
                    help="output directory (default benchmarks/results; with --from-json, that file's directory)")
    ap.add_argument("--from-json", type=Path, help="redraw table and plot from saved rows; no runs")
    ap.add_argument("--merge", type=Path,
                    help="with --from-json: first replace its rows by this file's rows of the same (N, seed, "
                         "method), e.g. a few runs re-done with --out elsewhere, and record them as re-runs")
    ap.add_argument("--push", action="store_true", help="N = 512 and 1000, one seed, 600 s timeout")
    ap.add_argument("--no-warm-up", action="store_true", help="skip the numba cache warm-up child")
    a = ap.parse_args(argv)
    command = "python benchmarks/scale.py " + " ".join(shlex.quote(x) for x in argv)

    if a.from_json:
        data = json.loads(a.from_json.read_text())
        if a.merge:
            data = merged(data, json.loads(a.merge.read_text()))
            a.from_json.write_text(json.dumps(data, indent=1, default=float) + "\n", encoding="utf-8")
        report(data["rows"], a.out or a.from_json.parent, a.from_json.stem, data.get("command", command), meta=data,
               push=bool(data.get("push")))
        return

    methods = [m.strip() for m in a.methods.split(",") if m.strip()]
    sizes = list(PUSH_SIZES) if a.push else a.sizes
    seeds = a.seeds[:1] if a.push else a.seeds
    timeout = a.timeout_s if a.timeout_s is not None else (600.0 if a.push else 900.0)
    stem = results_stem(a.push, a.crossing, a.layout, a.tolerance, a.layers, bool(a.plan_seeds), a.arrival_window)
    a.out = a.out or RESULTS
    meta = {"command": command, "machine": machine_note(), "timeout_s": timeout, "sizes": sizes, "seeds": seeds,
            "plan_seeds": a.plan_seeds,
            "methods": methods, "crossing": a.crossing, "layout": a.layout, "tolerance": a.tolerance, "layers": a.layers,
            "arrival_window_s": float(a.arrival_window), "push": a.push, "started": time.strftime("%Y-%m-%d %H:%M:%S")}
    a.out.mkdir(parents=True, exist_ok=True)
    if not a.no_warm_up:
        t0 = time.perf_counter()
        subprocess.run(_child_cmd("--warm-up", ",".join(methods)), env=_child_env(), check=True)
        print(f"warm-up (numba cache) {time.perf_counter() - t0:.1f} s", flush=True)
    rows: list[dict] = []
    skip: set[str] = set()
    for n in sizes:
        for seed in seeds:
            for m, ps in ((m, ps) for m in methods for ps in (a.plan_seeds or [seed])):
                if m in skip:
                    continue
                r = spawn(n, seed, m, timeout, a.crossing, a.layout, a.tolerance, a.layers, ps, a.arrival_window)
                rows.append(r)
                print(f"{m:>10} N={n:<5} seed={seed}{f' plan seed={ps}' if a.plan_seeds else ''}: "
                      f"{r['status']:<8} feasible={r['feasible']!s:<5} "
                      f"wall={_fmt(r.get('wall_s'))} s evals={_fmt(r.get('evaluations'), ',.0f')} "
                      f"gap={_fmt(r.get('gap_pct'))} % rss={_fmt(r.get('peak_rss_mib'), ',.0f')} MiB "
                      f"re-check agrees={r.get('check_agrees', '-')}", flush=True)
                (a.out / f"{stem}.json").write_text(json.dumps({**meta, "rows": rows}, indent=1, default=float)
                                                    + "\n", encoding="utf-8")
                if a.push and r["status"] == "timeout":
                    skip.add(m)  # a larger swarm will not be faster
    report(rows, a.out, stem, command, meta=meta, push=a.push)
    print(f"raw rows: {a.out / (stem + '.json')}")


if __name__ == "__main__":
    main()
