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
from rich.table import Table

from .errors import ScenarioError
from .options import CONVERGENCE_TOL, PATIENCE_GENERATIONS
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
    patience: Optional[int] = typer.Option(None, "--patience", metavar="EVALS",
                                           help=f"Stop once the best feasible ATT improved by less than "
                                                f"{100 * CONVERGENCE_TOL:g} % over the last EVALS evaluations "
                                                f"(default: {PATIENCE_GENERATIONS} generations of the initial "
                                                f"population; the budget stays the cap)."),
    no_early_stop: bool = typer.Option(False, "--no-early-stop",
                                       help="Use the whole budget (as --paper does): no convergence stop."),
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
                                 waypoints=waypoints, workers=workers, patience=patience,
                                 early_stop=False if no_early_stop else None,
                                 constraint_mode="flyable" if flyable else "polyline")
        check_output(output, inputs=[scenario])  # before the search, not after it
        if report is not None:
            check_output_dir(report, "--report")
        sc = load_scenario(scenario)
        options.resolve(sc)  # refuse bad options before the progress bar starts
        _say_if_compiling(workers)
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
    from .planner import check

    if time_check is not None:
        _choice("--time-check", time_check, TIME_CHECKS)
    mode = None if flyable is None else ("flyable" if flyable else "polyline")
    _say_if_compiling()
    try:
        result = check(scenario, plan_file, time_check=time_check, constraint_mode=mode)
    except ScenarioError as exc:
        _fail(str(exc))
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
) -> None:
    """Read the geo-fence of a QGroundControl .plan into a domain block (lon/lat, EPSG:4326)."""
    import json

    from . import io
    from .files import check_output, write_text_atomic

    try:
        check_output(output, inputs=[qgc_plan])
        fences = io.import_qgc_fences(qgc_plan)
    except ScenarioError as exc:
        _fail(str(exc))
    write_text_atomic(output, json.dumps({"crs": "EPSG:4326", **fences}, indent=1) + "\n")
    out.print(f"wrote {output}: keep-in and {len(fences.get('keep_out', []))} keep-out fences "
              f"(use them in a domain with \"crs\": \"EPSG:4326\", or point a domain's \"qgc_fence\" at the file)")


def _say_if_compiling(workers: int = 1) -> None:
    """One status line on stderr before numba compiles the kernels (no cache yet), even
    with -q: it explains a pause of a minute or so, and says that it will not recur."""
    from .constraints import kernels_cached

    if not kernels_cached(parallel=workers > 1):
        err.print("compiling kernels (first run only)...", highlight=False)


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
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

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
        why = {"converged": " (converged)", "budget": " (budget)"}.get(solver.get("stopped"), "")
        out.print(f"{solver.get('algorithm')} seed {solver.get('seed')}: {solver['evaluations']:,} evaluations{why} "
                  f"in {solver.get('wall_s', 0):.2f} s; first feasible after {when}", highlight=False)


def main() -> None:
    import gc

    # The imports (numba's above all) leave ~70,000 long-lived objects, a plan ~130,000:
    # freezing them keeps the search's full collections and the one at exit from
    # walking them again (measured: exit 0.13 -> 0.02 s, the search's collections
    # 0.07 -> 0.04 s on the paper lake).  Nothing they hold is garbage.
    gc.freeze()
    try:
        app()
    except KeyboardInterrupt:  # outside the search: nothing was written
        err.print("interrupted")
        sys.exit(130)
    finally:
        gc.freeze()  # what the run built (numba's loaded kernels too) lives until exit


if __name__ == "__main__":
    main()
