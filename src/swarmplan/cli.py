"""The command line: a thin layer over :mod:`swarmplan.planner`.

Exit codes: 0 the plan is feasible, 1 it is not (the plan file is still written and
says what fails), 2 bad input (one line on stderr, nothing written).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Optional

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from .errors import ScenarioError
from .plan import Plan
from .problem import CONSTRAINTS, TIME_CHECKS

app = typer.Typer(add_completion=False, no_args_is_help=True, context_settings={"help_option_names": ["-h", "--help"]},
                  help="Plan safe routes and a departure schedule for mixed USV/UAV swarms.")
err = Console(stderr=True)
out = Console(width=None if sys.stdout.isatty() else 110)

ScenarioArg = typer.Argument(None, help="Scenario file (JSON or YAML); omit for the built-in paper lake.",
                             show_default=False)


def _print_version(value: bool) -> None:
    if value:
        from . import __version__

        print(f"swarmplan {__version__}")
        raise typer.Exit()


@app.callback()
def _main(version: bool = typer.Option(False, "--version", callback=_print_version, is_eager=True,
                                       help="Print the version and exit.")) -> None:
    """Plan safe routes and a departure schedule for mixed USV/UAV swarms."""


def _fail(message: str) -> None:
    err.print(f"[bold red]error:[/] {escape(message)}", highlight=False, soft_wrap=True)  # ids may hold [..]
    raise typer.Exit(2)


def _choice(name: str, value: str, allowed) -> str:
    if value not in allowed:
        _fail(f"{name}: {value!r} is not one of {', '.join(sorted(allowed))}")
    return value


@app.command("plan")
def plan_cmd(
    scenario: Optional[Path] = ScenarioArg,
    output: Path = typer.Option(Path("plan.json"), "-o", "--output", help="Plan file to write."),
    seed: int = typer.Option(1, "--seed", help="Random seed: the same seed gives the same plan."),
    population: Optional[int] = typer.Option(None, "--population", help="Population size NP."),
    generations: Optional[int] = typer.Option(None, "--generations", help="Generations Gm."),
    max_evaluations: Optional[int] = typer.Option(None, "--max-evaluations",
                                                  help="Budget in evaluations (default: population x "
                                                       "(generations + 1))."),
    algorithm: Optional[str] = typer.Option(None, "--algorithm", help="auto (the default: joint lshade up to 16 vehicles, "
                                                              "decompose above), decompose, lshade or sade."),
    paper: bool = typer.Option(False, "--paper", help="The paper's method exactly: SaDE, samples every time "
                                                       "step, eq. 18 penalty, NP 200, Gm 500, F0 0.3, CR 0.1."),
    time_check: Optional[str] = typer.Option(None, "--time-check",
                                   help="continuous (exact) or discrete (the paper's samples every time step)."),
    penalty: Optional[str] = typer.Option(None, "--penalty",
                                          help="feasibility (graded violations; the default) or paper (eq. 18 "
                                               "penalty; the default for sade)."),
    waypoints: Optional[str] = typer.Option(None, "--waypoints",
                                            help="auto: choose each platform's waypoint count from the "
                                                 "bends of its shortest path."),
    flyable: bool = typer.Option(False, "--flyable",
                                 help="Check the flown paths (legs joined by turn arcs), not the corners."),
    report: Optional[Path] = typer.Option(None, "--report", help="Also write the figures to this folder."),
    workers: int = typer.Option(1, "--workers", help="Threads evaluating candidates "
                                                                   "(default 1; the plan is the same)."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bar."),
) -> None:
    """Plan routes and departures; write the plan file."""
    from .files import check_output, check_output_dir
    from .io import load_scenario
    from .options import PlanOptions
    from .planner import plan

    try:
        options = PlanOptions.of(paper=paper, seed=seed, algorithm=algorithm, population=population, generations=generations,
                                 max_evaluations=max_evaluations, time_check=time_check, penalty=penalty,
                                 waypoints=waypoints, workers=workers,
                                 constraint_mode="flyable" if flyable else "polyline")
        check_output(output, inputs=[scenario])  # before the search, not after it
        if report is not None:
            check_output_dir(report, "--report")
        sc = load_scenario(scenario)
        options.resolve(sc)  # refuse bad options before the progress bar starts
        with _progress(quiet) as update:
            result = plan(sc, options, progress=update)
    except ScenarioError as exc:
        _fail(str(exc))
    except KeyboardInterrupt:
        err.print("interrupted before the search started: nothing written")
        raise typer.Exit(130)
    result.write(output)
    if result.solver.get("interrupted"):
        err.print(f"[yellow]interrupted:[/] wrote the best plan found so far to {output}")
    _summary(result)
    out.print(f"plan written to {output}")
    if report is not None:
        _write_report(sc, result, report)
    raise typer.Exit(0 if result.feasible else 1)


@app.command("check")
def check_cmd(
    scenario: Path = typer.Argument(..., help="Scenario file."),
    plan_file: Path = typer.Argument(..., metavar="PLAN", help="Plan file to check."),
    time_check: Optional[str] = typer.Option(None, "--time-check", help="Override the plan's time check."),
    flyable: Optional[bool] = typer.Option(None, "--flyable/--polyline",
                                           help="Override the plan's constraint mode."),
) -> None:
    """Re-evaluate a plan file against a scenario: every constraint for every platform."""
    from .planner import check, margin_changes

    if time_check is not None:
        _choice("--time-check", time_check, TIME_CHECKS)
    mode = None if flyable is None else ("flyable" if flyable else "polyline")
    try:
        planned = Plan.read(plan_file)
        result = check(scenario, planned, time_check=time_check, constraint_mode=mode)
    except ScenarioError as exc:
        _fail(str(exc))
    for line in margin_changes(planned.fence_margins_m, result.fence_margins_m):
        err.print(f"note: fence margins differ from the plan's, checked with the scenario's: {escape(line)}",
                  highlight=False, soft_wrap=True)
    _summary(result)
    raise typer.Exit(0 if result.feasible else 1)


@app.command("report")
def report_cmd(
    plan_file: Path = typer.Argument(..., metavar="PLAN", help="Plan file."),
    scenario: Optional[Path] = typer.Option(None, "--scenario", help="Scenario file (default: built-in)."),
    output: Path = typer.Option(Path("report"), "-o", "--output", help="Folder for the figures."),
) -> None:
    """Draw the figures of a plan (map, convergence, schedule, distances, animation, HTML)."""
    from .files import check_output_dir
    from .io import load_scenario

    try:
        check_output_dir(output)
        sc = load_scenario(scenario)
        result = Plan.read(plan_file)
    except ScenarioError as exc:
        _fail(str(exc))
    _write_report(sc, result, output)


EXPORT_FORMATS = ("qgc", "geojson", "csv", "all")


@app.command("export")
def export_cmd(
    plan_file: Path = typer.Argument(..., metavar="PLAN", help="Plan file."),
    scenario: Optional[Path] = typer.Option(None, "--scenario", help="Scenario file (default: built-in)."),
    fmt: str = typer.Option("all", "--format", help="qgc (one QGroundControl .plan per vehicle), geojson, "
                                                    "csv (departure schedule) or all."),
    crs: Optional[str] = typer.Option(None, "--crs", help="CRS of a local-plane scenario's metres, for "
                                                          "geographic exports (e.g. EPSG:32760)."),
    output: Path = typer.Option(Path("export"), "-o", "--output", help="Folder for the files."),
) -> None:
    """Export a plan for the tools vehicles run on: QGroundControl missions, GeoJSON, CSV."""
    from . import io

    from .files import check_output_dir

    _choice("--format", fmt, EXPORT_FORMATS)
    try:
        check_output_dir(output)
        sc_raw, base = io.raw_scenario(scenario)
        plan_dict = Plan.read(plan_file).to_dict()
        written = []
        if fmt == "all" and crs is None and "crs" not in sc_raw:
            err.print("note: a local-plane scenario without --crs: writing the CSV schedule only "
                      "(GeoJSON and QGroundControl need geographic coordinates)")
            fmt = "csv"
        if fmt in ("csv", "all"):
            written.append(io.export_schedule_csv(plan_dict, output / "schedule.csv"))
        if fmt in ("geojson", "all"):
            written.append(io.export_geojson(sc_raw, plan_dict, output / "plan.geojson", base_dir=base, crs=crs))
        if fmt in ("qgc", "all"):
            written += io.export_qgc_plans(_with_crs(sc_raw, crs), plan_dict, output, base_dir=base,
                                           schedule=False)
    except ScenarioError as exc:
        _fail(str(exc))
    for path in written:
        out.print(f"wrote {path}")


@app.command("import-qgc")
def import_qgc_cmd(
    qgc_plan: Path = typer.Argument(..., metavar="FILE.plan", help="QGroundControl plan file."),
    output: Path = typer.Option(Path("fences.json"), "-o", "--output", help="Fences file (JSON)."),
    inclusion: Optional[str] = typer.Option(None, "--inclusion",
                                            help="union or intersection: how several inclusion fences combine "
                                                 "(default: the firmware's rule, from the plan's firmwareType: "
                                                 "ArduPilot intersection, PX4 and others union)."),
) -> None:
    """Read the geo-fence of a QGroundControl .plan into a fences file for a domain's "qgc_fence"."""
    import json

    from . import io
    from .files import check_output, write_text_atomic
    from .io.margins import DEFAULT_MARGIN_M

    if inclusion is not None:
        _choice("--inclusion", inclusion, ("union", "intersection"))
    try:
        check_output(output, inputs=[qgc_plan])
        record = io.read_fence_record(qgc_plan, inclusion)
    except ScenarioError as exc:
        _fail(str(exc))
    record = {**record, "fence_margin_m": record.get("fence_margin_m", DEFAULT_MARGIN_M["qgc"])}
    write_text_atomic(output, json.dumps(record, indent=1) + "\n")
    for note in record["notes"]:
        err.print(f"note: {escape(note)}", highlight=False, soft_wrap=True)
    out.print(f"wrote {escape(str(output))}: {escape(_fences_summary(record, output.name))}",
              highlight=False, soft_wrap=True)


def _fences_summary(record: dict, name: str) -> str:
    """What ``import-qgc`` read and how to use the file, in one sentence."""
    def count(n: int, what: str) -> str:
        return f"{n} {what}{'' if n == 1 else 's'}"

    n_in = record["inclusion_fences"]
    parts = ["no keep-in" if not n_in else f"a keep-in from {count(n_in, 'inclusion fence')} "
             f"(rule: {record['inclusion_rule']}; {record['inclusion_reason']})", count(len(record["keep_out"]), "keep-out")]
    if record["breach_return"] is not None:
        parts.append("the breach return point")
    if record["rally_points"]:
        parts.append(count(len(record["rally_points"]), "rally point"))
    if record["keep_in"] is None and not record["keep_out"]:
        use = (f"no fences to plan with; a domain may still name it as \"qgc_fence\": {{\"path\": \"{name}\", "
               "\"optional\": true}")
    else:
        use = (f"use it in a domain as \"qgc_fence\": \"{name}\" (a path from the scenario's folder) in a "
               f"scenario with a \"crs\"; its fences get a {record['fence_margin_m']:g} m margin unless the domain "
               "gives \"fence_margin_m\"")
    return ", ".join(parts) + ". " + use[0].upper() + use[1:]


def _with_crs(raw: dict, crs: Optional[str]) -> dict:
    return raw if crs is None or "crs" in raw else {**raw, "crs": crs}


def _write_report(sc, result: Plan, folder: Path) -> None:
    from .report import write_report

    paths = write_report(sc.to_dict(), result.to_dict(), folder)
    out.print(f"report: {len(paths)} files in {folder}")


class _progress:
    """Live progress on stderr: evaluations used of the budget, best fitness, ATT, feasible share."""

    def __init__(self, quiet: bool):
        self.quiet = quiet
        self.task = None

    def __enter__(self):
        if self.quiet:
            return None
        self.bar = Progress(TextColumn("evaluations"), MofNCompleteColumn(), BarColumn(),
                            TextColumn("{task.fields[info]}"), TimeElapsedColumn(), console=err, transient=False)
        self.bar.start()
        return self.update

    def update(self, s: dict) -> None:
        if self.task is None:
            self.task = self.bar.add_task("plan", total=s["max_evaluations"], info="")
        # Redraw at most 20 times a second: L-SHADE runs thousands of small generations.
        now = time.monotonic()
        if now - getattr(self, "_last", -1.0) < 0.05 and s["done"] < 1.0:
            return
        self._last = now
        att = "-" if s["best_att"] is None else f"{s['best_att']:.1f} s"
        info = s.get("status") or (f"fitness {s['best_fitness']:.1f}  ATT {att}  "
                                   f"feasible {100 * s['feasible_fraction']:.0f}%")
        self.bar.update(self.task, completed=s["evaluations"], total=s["max_evaluations"], info=info)

    def __exit__(self, *exc):
        if not self.quiet:
            if self.task is not None:  # converged before the cap: the bar ends full, at what was used
                used = self.bar.tasks[0].completed
                self.bar.update(self.task, total=max(used, 1), completed=used)
            self.bar.stop()
        return False


def _summary(p: Plan) -> None:
    table = Table(title=f"{p.scenario}: {'FEASIBLE' if p.feasible else 'NOT FEASIBLE'}  "
                        f"ATT {p.att_s:.1f} s  ({p.time_check} time check)")
    for col in ("id", "domain", "length m", "travel s", "depart s", "geo-fence", "turning", "collision", "link"):
        table.add_column(col, justify="right" if col.endswith((" m", " s")) else "left")
    for pl in p.platforms:
        marks = []
        for c in CONSTRAINTS:
            ok = pl["constraints"][c]
            v = pl.get("violations", {}).get(c, 0.0) or 0.0
            marks.append("[green]ok[/]" if ok else f"[red]FAIL {v:.1f} m[/]")
        table.add_row(pl["id"], pl["domain"], f"{pl['length_m']:.0f}", f"{pl['travel_time_s']:.1f}",
                      f"{pl['departure_s']:.1f}", *marks)
    out.print(table)
    for f in p.failures:
        out.print(f"  [red]✗[/] {f['constraint']}: {f['message']}", highlight=False)
    margins = _margin_words(p.fence_margins_m)
    if margins:
        out.print(f"fence margins: {margins}", highlight=False)
    bound = getattr(p, "bound", None)
    if bound:
        out.print(f"ATT lower bound {bound['att_lower_bound_s']:.1f} s (shortest fence-respecting paths): "
                  f"gap {bound['gap_s']:.1f} s ({bound['gap_pct']:.2f} %)", highlight=False)
    solver = p.solver or {}
    if "evaluations" in solver:
        hist = p.history or {}
        first = hist.get("first_feasible_generation")
        nfev = hist.get("nfev") or []
        when = ("-" if first is None else f"{nfev[first]:,} evaluations" if first < len(nfev)
                else f"generation {first}")
        out.print(f"{solver.get('algorithm')} seed {solver.get('seed')}: {solver['evaluations']:,} evaluations in "
                  f"{solver.get('wall_s', 0):.2f} s; first feasible after {when}", highlight=False)


def _margin_words(margins: dict | None) -> str:
    """``sea: keep-in 5 m, keep-outs 5 m; air: ...`` for the domains that have a margin."""
    from .planner import margin_text

    return "; ".join(f"{escape(name)}: {margin_text(m)}" for name, m in (margins or {}).items()
                     if m.get("keep_in") or any(m.get("keep_out", [])))


def main() -> None:
    try:
        app()
    except KeyboardInterrupt:  # outside the search: nothing was written
        err.print("interrupted")
        sys.exit(130)


if __name__ == "__main__":
    main()
