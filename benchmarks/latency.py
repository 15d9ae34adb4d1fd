"""End-to-end latency of ``swarmplan plan``: the whole command, before and after.

Times the whole process (``python -m swarmplan.cli plan [SCENARIO] -q -o TMP``, start-up,
imports, search and writing included, numba's kernels cached) for the paper lake (the
built-in default) and Bay of Islands, for two installations run in turn:

- **before**: an older commit installed in a scratch environment (``--setup`` makes one:
  ``git archive`` of the commit, ``python -m venv``, ``pip install``);
- **after**: this source tree, with the interpreter running this script.

The runs are interleaved (before, after, after, before, ...) so both see the same load
on a shared machine; each figure is the min and median of the runs, wall and CPU
(user + system of the child, from ``getrusage``).  Then both plan seeds 1-5 and the
median ATT is compared.  Nothing here is a test: it prints numbers.

Usage (from the repository root)::

    python benchmarks/latency.py --setup /tmp/before          # once: bbdb6f9 in /tmp/before/venv
    python benchmarks/latency.py --before /tmp/before/venv/bin/python --runs 7 --rounds 2 \\
        --out benchmarks/results/latency.md
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BEFORE_COMMIT = "bbdb6f9"
SCENARIOS = {"paper lake (built-in)": None, "Bay of Islands": ROOT / "examples" / "bay_of_islands" / "scenario.json"}


def setup(folder: Path, commit: str) -> Path:
    """The ``before`` environment: ``commit`` of this repository installed in ``folder/venv``.

    Dependencies are pinned to the versions of the running interpreter's environment
    (``pip freeze``), so that only swarmplan differs between the two.
    """
    folder.mkdir(parents=True, exist_ok=True)
    src = folder / "src"
    if not src.exists():
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", "--prefix=src/", commit],
                                 check=True, capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", str(folder)], input=archive, check=True)
    venv = folder / "venv"
    if not (venv / "bin" / "python").exists():
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    freeze = subprocess.run([sys.executable, "-m", "pip", "freeze"], check=True, capture_output=True, text=True)
    pins = folder / "constraints.txt"
    pins.write_text("".join(f"{line}\n" for line in freeze.stdout.splitlines()
                            if line and not line.startswith(("-e", "swarmplan")) and " @ " not in line))
    subprocess.run([str(venv / "bin" / "python"), "-m", "pip", "install", "-q", "-c", str(pins), str(src)], check=True)
    return venv / "bin" / "python"


class Install:
    """One installation of swarmplan: an interpreter and the environment to run it in."""

    def __init__(self, name: str, python: str, pythonpath: str | None):
        self.name = name
        self.python = python
        self.env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
        if pythonpath:
            self.env["PYTHONPATH"] = pythonpath

    def plan(self, scenario: Path | None, out: Path, seed: int = 1) -> tuple[float, float, subprocess.CompletedProcess]:
        """Run the whole command once; (wall s, CPU s of the child, the process)."""
        cmd = [self.python, "-m", "swarmplan.cli", "plan", *([str(scenario)] if scenario else []),
               "-q", "-o", str(out), "--seed", str(seed)]
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        # A scratch cwd: `python -m` puts the cwd on sys.path, and neither install may
        # see the other's sources.
        run = subprocess.run(cmd, env=self.env, cwd=out.parent, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
        if run.returncode not in (0, 1):
            raise SystemExit(f"{self.name}: {' '.join(cmd)} failed ({run.returncode}):\n{run.stderr}")
        return wall, cpu, run


def plan_facts(path: Path) -> dict:
    d = json.loads(path.read_text())
    s = d.get("solver", {})
    return {"att": d["att_s"], "feasible": d["feasible"], "algorithm": s.get("algorithm"),
            "evaluations": s.get("evaluations"), "stopped": s.get("stopped", "budget")}


def time_round(installs: list[Install], scenario: Path | None, runs: int, tmp: Path) -> dict[str, list[tuple]]:
    """``runs`` timed runs of each install, interleaved, alternating which goes first."""
    times: dict[str, list[tuple]] = {i.name: [] for i in installs}
    for r in range(runs):
        order = installs if r % 2 == 0 else installs[::-1]
        for inst in order:
            wall, cpu, _ = inst.plan(scenario, tmp / f"{inst.name}.json")
            times[inst.name].append((wall, cpu))
    return times


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--setup", type=Path, metavar="DIR",
                    help=f"install commit --commit (default {BEFORE_COMMIT}) in DIR/venv and exit")
    ap.add_argument("--commit", default=BEFORE_COMMIT)
    ap.add_argument("--before", metavar="PYTHON", help="interpreter of the 'before' install")
    ap.add_argument("--runs", type=int, default=5, help="timed runs of each install per scenario and round")
    ap.add_argument("--rounds", type=int, default=2, help="repeat the whole timing this many times")
    ap.add_argument("--seeds", type=int, default=5, help="seeds 1..N for the median ATT")
    ap.add_argument("--out", type=Path, help="also write the report (markdown) here")
    args = ap.parse_args(argv)
    if args.setup:
        print(setup(args.setup, args.commit))
        return
    if not args.before:
        ap.error("--before PYTHON is needed (make one with --setup DIR)")
    installs = [Install("before", args.before, None), Install("after", sys.executable, str(ROOT / "src"))]
    lines = [f"# End-to-end latency of `swarmplan plan -q` (before = {args.commit}, after = this tree)", "",
             f"{time.strftime('%Y-%m-%d %H:%M')}, {os.cpu_count()} cores, load average before the runs "
             f"{os.getloadavg()[0]:.1f}; {args.runs} runs of each per scenario and round, interleaved.", ""]
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        for inst in installs:  # warm-up: compile numba's kernels where they are not cached yet
            for sc in SCENARIOS.values():
                inst.plan(sc, tmp / f"{inst.name}.json")
        for rnd in range(1, args.rounds + 1):
            lines += [f"## Round {rnd}", "", "| scenario | install | wall min s | wall median s | CPU min s | "
                      "CPU median s | after/before (median wall) | (median CPU) |", "|---|---|---|---|---|---|---|---|"]
            for label, sc in SCENARIOS.items():
                t = time_round(installs, sc, args.runs, tmp)
                med = {k: (statistics.median(w for w, _ in v), statistics.median(c for _, c in v)) for k, v in t.items()}
                for inst in installs:
                    walls, cpus = [w for w, _ in t[inst.name]], [c for _, c in t[inst.name]]
                    ratio = ("", "") if inst.name == "before" else (
                        f"{med['before'][0] / med['after'][0]:.2f}x faster", f"{med['before'][1] / med['after'][1]:.2f}x faster")
                    lines.append(f"| {label} | {inst.name} | {min(walls):.2f} | {med[inst.name][0]:.2f} | {min(cpus):.2f} | "
                                 f"{med[inst.name][1]:.2f} | {ratio[0]} | {ratio[1]} |")
                print("\n".join(lines[-2:]), flush=True)
            lines.append("")
        lines += [f"## Plans, seeds 1-{args.seeds}", "", "| scenario | install | algorithm | median ATT s | ATT per seed | "
                  "feasible | evaluations (median) | stopped |", "|---|---|---|---|---|---|---|---|"]
        for label, sc in SCENARIOS.items():
            for inst in installs:
                facts = []
                for seed in range(1, args.seeds + 1):
                    out = tmp / f"{inst.name}-{seed}.json"
                    inst.plan(sc, out, seed)
                    facts.append(plan_facts(out))
                atts = [f["att"] for f in facts]
                stops = sorted({f["stopped"] for f in facts})
                lines.append(f"| {label} | {inst.name} | {facts[0]['algorithm']} | {statistics.median(atts):.2f} | "
                             f"{', '.join(f'{a:.2f}' for a in atts)} | {sum(f['feasible'] for f in facts)}/{len(facts)} | "
                             f"{statistics.median(f['evaluations'] for f in facts):,.0f} | {', '.join(stops)} |")
                print(lines[-1], flush=True)
    lines += ["", f"load average after the runs {os.getloadavg()[0]:.1f}", ""]
    report = "\n".join(lines)
    print(report)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(report)


if __name__ == "__main__":
    main()
