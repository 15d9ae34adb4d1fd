"""The command line: a thin layer over :mod:`swarmplan.planner`.

Exit codes: 0 the plan is feasible, 1 it is not (the plan file is still written and
says what fails), 2 bad input (one line on stderr, nothing written).
"""

from __future__ import annotations

import math
import os
import sys
import time
import unicodedata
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

# Plain help (no rich panels): flags show no "<bool>" value and options with choices list them.
app = typer.Typer(add_completion=False, no_args_is_help=True, rich_markup_mode=None, pretty_exceptions_enable=False,
                  context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100},
                  help="Plan safe routes and a departure schedule for mixed USV/UAV swarms.")
class _Console(Console):
    """A console that outlives its reader: `swarmplan plan | head -1` still writes the
    plan and exits with the plan's code (rich's default exits 1, read as "infeasible")."""

    def on_broken_pipe(self) -> None:
        self.quiet = True
        _silence_stdout() if not self.stderr else None


err = _Console(stderr=True)
out = _Console(width=None if sys.stdout.isatty() else 110)

SCENARIO_OF_PLAN_HELP = ("Scenario file (default: the one the plan was made for, which the plan records; "
                         "another is refused).")
TIME_CHECK_CHOICES = "[" + "|".join(TIME_CHECKS) + "]"
TOLERANCE_HELP = ("Execution envelope DELAY_S,SPEED_PCT: every vehicle may leave up to DELAY_S seconds late "
                  "and move within SPEED_PCT % of its speed; 0,0 for none")


def _tolerance(text: str | None) -> tuple[float, float] | None:
    """``--tolerance DELAY_S,SPEED_PCT`` as two numbers (None: not given)."""
    from .scenario import check_tolerance

    if text is None:
        return None
    try:
        parts = [float(v) for v in text.split(",")]
        if len(parts) != 2:
            raise ValueError("must be two numbers, delay_s and speed_pct (e.g. 10,5)")
        return check_tolerance(parts)
    except ValueError as exc:
        msg = str(exc) if "must" in str(exc) else "must be two numbers, delay_s and speed_pct (e.g. 10,5)"
        _fail(f"--tolerance {_shown(text, 40)!r}: {msg}")


def _check_window(seconds: float | None) -> None:
    """``--arrival-window SECONDS``: a number of seconds from 0 to a day (or not given)."""
    from .scenario import ARRIVAL_WINDOW_MAX

    if seconds is not None and not (math.isfinite(seconds) and 0.0 <= seconds <= ARRIVAL_WINDOW_MAX):
        _fail(f"--arrival-window {seconds:g}: must be a number of seconds from 0 to {ARRIVAL_WINDOW_MAX:g}")


ScenarioArg = typer.Argument(None, metavar="SCENARIO", help="Scenario file (JSON or YAML); omit for the built-in paper lake.",
                             show_default=False)


def _print_version(value: bool) -> None:
    if value:
        from . import __version__

        out.print(f"swarmplan {__version__}", highlight=False)
        raise typer.Exit()


@app.callback()
def _main(version: bool = typer.Option(False, "--version", callback=_print_version, is_eager=True,
                                       help="Print the version and exit.")) -> None:
    """Plan safe routes and a departure schedule for mixed USV/UAV swarms."""


def _fail(message: str) -> None:
    err.print(f"[bold red]error:[/] {_shown(message, 2000)}", highlight=False, soft_wrap=True)
    raise typer.Exit(2)


def _shown(text, limit: int = 200) -> str:
    """User text as rich prints it literally: markup escaped (ids may hold ``[/x]``),
    control characters spelled out (no terminal escapes, one line), at most ``limit``."""
    text = "".join(repr(c)[1:-1] if unicodedata.category(c) in ("Cc", "Cf", "Zl", "Zp") else c for c in str(text))
    return escape(text if len(text) <= limit else text[: limit - 3] + "...")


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
    algorithm: Optional[str] = typer.Option(None, "--algorithm", metavar="[auto|decompose|lshade|sade]", help="auto (the default: joint lshade up to 16 vehicles, "
                                                              "decompose above), decompose, lshade or sade."),
    paper: bool = typer.Option(False, "--paper", help="The paper's method exactly: SaDE, samples every time "
                                                       "step, eq. 18 penalty, NP 200, Gm 500, F0 0.3, CR 0.1."),
    time_check: Optional[str] = typer.Option(None, "--time-check", metavar=TIME_CHECK_CHOICES,
                                   help="continuous (exact) or discrete (the paper's samples every time step)."),
    penalty: Optional[str] = typer.Option(None, "--penalty", metavar="[feasibility|paper]",
                                          help="feasibility (graded violations; the default) or paper (eq. 18 "
                                               "penalty; the default for sade)."),
    waypoints: Optional[str] = typer.Option(None, "--waypoints", metavar="[auto]",
                                            help="auto: choose each platform's waypoint count from the "
                                                 "bends of its shortest path."),
    flyable: bool = typer.Option(False, "--flyable",
                                 help="Check the flown paths (legs joined by turn arcs), not the corners."),
    tolerance: Optional[str] = typer.Option(None, "--tolerance", metavar="DELAY_S,SPEED_PCT",
                                            help=TOLERANCE_HELP + " (default: the scenario's "
                                                 "tolerance, else 10,5; none with --paper or the discrete check)."),
    arrival_window: Optional[float] = typer.Option(
        None, "--arrival-window", metavar="SECONDS",
        help="Arrivals may spread over this many seconds: each vehicle may arrive up to SECONDS after the "
             "common arrival, leaving later at no cost in travel time (default: the scenario's "
             "arrival_window_s, else 0: everybody arrives together, as in the paper)."),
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

    _check_window(arrival_window)
    try:
        options = PlanOptions.of(paper=paper, seed=seed, algorithm=algorithm, population=population, generations=generations,
                                 max_evaluations=max_evaluations, time_check=time_check, penalty=penalty,
                                 waypoints=waypoints, workers=workers, patience=patience,
                                 early_stop=False if no_early_stop else None, tolerance=_tolerance(tolerance),
                                 arrival_window_s=arrival_window,
                                 constraint_mode="flyable" if flyable else "polyline")
        inputs = _inputs(scenario)
        check_output(output, inputs=inputs)  # before the search, not after it
        if report is not None:
            _check_report_folder(report, [*inputs, output], "--report")
            if os.path.abspath(output) == os.path.abspath(report):  # neither exists yet
                raise ScenarioError(f"--report {report}: is the plan file -o {output}; give the figures a folder "
                                    "of their own")
            if output.resolve().parent == report.resolve() and output.name in _report_files():
                raise ScenarioError(f"-o {output}: --report {report} writes a file of that name; choose another")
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
    try:
        result.write(output)
    except ScenarioError as exc:  # disk full, read-only: nothing is left half-written
        _fail(str(exc))
    if result.solver.get("interrupted"):
        err.print(f"[yellow]interrupted:[/] wrote the best plan found so far to {_shown(output, 2000)}")
    _summary(result)
    _held_line(sc, result)
    out.print(f"plan written to {_shown(output, 2000)}")
    if report is not None:
        from .planner import checked_mission

        _write_report(checked_mission(sc, result), result, report, [*inputs, output], "--report")
    raise typer.Exit(0 if result.feasible else 1)


@app.command("check")
def check_cmd(
    scenario: Path = typer.Argument(..., metavar="SCENARIO", help="Scenario file."),
    plan_file: Path = typer.Argument(..., metavar="PLAN", help="Plan file to check."),
    time_check: Optional[str] = typer.Option(None, "--time-check", metavar=TIME_CHECK_CHOICES,
                                             help="Override the plan's time check."),
    flyable: Optional[bool] = typer.Option(None, "--flyable/--polyline",
                                           help="Override the plan's constraint mode."),
    tolerance: Optional[str] = typer.Option(None, "--tolerance", metavar="DELAY_S,SPEED_PCT",
                                            help="Does the plan hold this execution envelope? (default: the one "
                                                 "the plan records it was made for)."),
    tolerances: bool = typer.Option(False, "--tolerances",
                                    help="Also the exact delay and speed-error tolerances of each vehicle alone "
                                         "(continuous check)."),
) -> None:
    """Re-evaluate a plan file against a scenario: every constraint for every platform."""
    from .planner import check, margin_changes

    if time_check is not None:
        _choice("--time-check", time_check, TIME_CHECKS)
    mode = None if flyable is None else ("flyable" if flyable else "polyline")
    envelope = _tolerance(tolerance)
    _say_if_compiling()
    try:
        planned = Plan.read(plan_file)
        made_for = planned.source
        result = check(scenario, planned, time_check=time_check, constraint_mode=mode, tolerance=envelope)
        window = planned.arrival_window_s or 0.0
        own = _scenario_window(scenario) if window > 0.0 else 0.0
        if tolerances:
            from .robustness import tolerances as exact_tolerances

            tol = exact_tolerances(plan_file, scenario, constraint_mode=mode)
    except ScenarioError as exc:
        _fail(str(exc))
    for line in margin_changes(planned.fence_margins_m, result.fence_margins_m):
        err.print(f"note: fence margins differ from the plan's, checked with the scenario's: {escape(line)}",
                  highlight=False, soft_wrap=True)
    if made_for and made_for.get("sha256") not in (None, (result.source or {}).get("sha256")):
        err.print(f"note: the plan was made for a different scenario ({escape(str(made_for.get('name')))!r}, "
                  f"{escape(str(made_for.get('sha256')))[:19]}); checking it against {escape(str(scenario))}",
                  highlight=False, soft_wrap=True)
    if time_check == "discrete" and envelope is None and planned.time_check != "discrete" and any(planned.envelope):
        delay, pct = planned.envelope
        err.print(f"note: the discrete check has no execution envelope: the plan, made for departures up to {delay:g} s "
                  f"late and speeds within {pct:g} %, is checked as scheduled", highlight=False, soft_wrap=True)
    if window > own:
        err.print(f"note: the plan is checked with the arrival window it was made for ({window:g} s: arrivals "
                  f"spread over it), wider than its scenario's ({own:g} s)", highlight=False, soft_wrap=True)
    _summary(result)
    _held_line(scenario, result)
    if tolerances:
        _tolerance_table(tol)
    raise typer.Exit(0 if result.feasible else 1)


def _scenario_window(scenario: Path) -> float:
    """The scenario's own ``arrival_window_s``, seconds (0 for none)."""
    from .io.loader import load_scenario

    return load_scenario(scenario).window_s


@app.command("robustness")
def robustness_cmd(
    plan_file: Path = typer.Argument(..., metavar="PLAN", help="Plan file."),
    scenario: Optional[Path] = typer.Option(None, "--scenario", help=SCENARIO_OF_PLAN_HELP),
    output: Path = typer.Option(Path("robustness"), "-o", "--output",
                                help="Folder for robustness.json, rollouts.parquet and robustness.png."),
    rollouts: int = typer.Option(1000, "--rollouts", help="Monte-Carlo rollouts."),
    speed_sd: float = typer.Option(0.03, "--speed-sd", help="Standard deviation of each vehicle's relative "
                                                            "speed error (0.03 = 3 %)."),
    delay_max: float = typer.Option(10.0, "--delay-max", help="Departure delays are uniform in [0, this] s."),
    current: Optional[str] = typer.Option(None, "--current", help="Steady current on surface vehicles: SPEED,DIR "
                                                                  "(m/s, degrees it flows toward, clockwise from "
                                                                  "north)."),
    wind: Optional[str] = typer.Option(None, "--wind", help="Steady wind on air vehicles: SPEED,DIR (m/s, degrees "
                                                            "it blows toward, clockwise from north)."),
    seed: int = typer.Option(1, "--seed", help="Random seed: the same seed gives the same rollouts."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="Dask scheduler address "
                                                                      "(tcp://host:8786); default: a local cluster."),
    local_workers: Optional[int] = typer.Option(None, "--local-workers",
                                                help="Worker processes of the local cluster (default: all cores)."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bar."),
) -> None:
    """Monte-Carlo rollouts of a plan under speed errors, delays, current and wind; exact tolerances."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from .files import check_output, check_output_dir
    from .robustness import OUTPUT_FILES, robustness

    try:
        check_output_dir(output)
        inputs = _inputs(_scenario_path(scenario, Plan.read(plan_file)), plan_file)
        if output.is_dir():  # what is there must be files we may replace
            for name in OUTPUT_FILES:
                check_output(output / name, inputs=inputs)
        bar = None if quiet else Progress(TextColumn("rollouts"), MofNCompleteColumn(), BarColumn(),
                                          TimeElapsedColumn(), console=err, transient=False)
        task = [None]

        def update(done: int, total: int) -> None:
            if task[0] is None:
                bar.start()
                task[0] = bar.add_task("rollouts", total=total)
            bar.update(task[0], completed=done)

        try:
            result = robustness(plan_file, scenario, rollouts=rollouts, speed_sd=speed_sd, delay_max=delay_max,
                                current=current, wind=wind, seed=seed, scheduler=scheduler,
                                local_workers=local_workers, progress=None if quiet else update)
        finally:
            if bar is not None and task[0] is not None:
                bar.stop()
        result.write(output, inputs)  # the three files at once, or none
    except ScenarioError as exc:
        _fail(str(exc))
    except KeyboardInterrupt:  # the cluster is closed by now; its workers ignore Ctrl-C
        err.print("interrupted: nothing written")
        raise typer.Exit(130)
    _robustness_summary(result.summary)
    out.print(f"wrote {', '.join(str(output / n) for n in OUTPUT_FILES)}")


def _robustness_summary(s: dict) -> None:
    pr = s["probability"]
    run = s["run"]
    out.print(f"{s['model']['rollouts']} rollouts ({run['ran_on']}, {run['wall_s']:.1f} s): "
              f"P(all hold) = {pr['all']:.3f}   collision {pr['collision']:.3f}   link {pr['communication']:.3f}   "
              f"geo-fence {pr['geofence']:.3f}   turning {pr['turning']:.3f}   flyable {pr['flyable']:.3f}",
              highlight=False)
    env = s.get("envelope") or {}
    if env.get("delay_s") or env.get("speed_pct"):
        failed = env["inside_failed"]
        verdict = "none of them failed" if not failed else f"[red]{failed} of them failed[/]: the plan does not hold it"
        out.print(f"{env['rollouts_inside']} of {s['model']['rollouts']} rollouts stayed inside the plan's envelope "
                  f"(delay <= {env['delay_s']:g} s, speed +-{env['speed_pct']:g} %): {verdict}", highlight=False)
    worst = [p for p in s["pairs"] if p["probability"] < 1.0][:5]
    for p in worst:
        out.print(f"  {p['constraint']} {'-'.join(p['between'])}: holds in {100 * p['probability']:.1f} % "
                  f"(margin as planned {p['nominal_margin_m']:.2f} m, worst {p['worst_margin_m']:.2f} m)",
                  highlight=False)
    ranked = ", ".join(f"{v['id']} {100 * v['failure_rate_alone']:.1f} %" for v in s["vehicles"][:3])
    out.print(f"vehicles whose errors matter most (failure rate when only they err): {ranked}", highlight=False)
    _tolerance_table(s["tolerances"]["vehicles"])


def _tolerance_table(tol: list[dict]) -> None:
    table = Table(title="Exact tolerances, each vehicle alone (continuous check)")
    for col in ("id", "delay s", "faster %", "slower %", "first to fail (delay / faster / slower)"):
        table.add_column(col, justify="right" if col.endswith(("s", "%")) else "left")

    from .robustness import SPEED_FACTOR_CAP

    def pct(v, beyond):
        return beyond if v is None else f"{100 * v:+.4g}"

    for t in tol:
        why = t.get("limited_by") or {}
        delay = "n/a" if t.get("searched") is False else "any" if t["delay_s"] is None else f"{t['delay_s']:.4g}"
        speeds = (("n/a", "n/a") if t.get("speed_searched") is False else
                  (pct(t["speed_error_plus"], f">+{100 * (SPEED_FACTOR_CAP - 1):g}"),
                   pct(t["speed_error_minus"], f"<{100 * (1 / SPEED_FACTOR_CAP - 1):g}")))
        table.add_row(t["id"], delay, *speeds, " / ".join(why.get(k) or "-" for k in ("delay", "speed_plus", "speed_minus")))
    out.print(table)
    if any(t.get("speed_searched") is False for t in tol):
        out.print("n/a: in a current or wind a speed error has no bound to search by (a gridded flow that changes "
                  "in time: nor a delay); the robustness command's rollouts fly them", highlight=False)


@app.command("report")
def report_cmd(
    plan_file: Path = typer.Argument(..., metavar="PLAN", help="Plan file."),
    scenario: Optional[Path] = typer.Option(None, "--scenario", help=SCENARIO_OF_PLAN_HELP),
    output: Path = typer.Option(Path("report"), "-o", "--output", help="Folder for the figures."),
    allow_infeasible: bool = typer.Option(False, "--allow-infeasible",
                                          help="Draw a plan whose file states other numbers than its check "
                                               "(they are ignored; the check's are drawn)."),
    flown: Optional[Path] = typer.Option(None, "--flown", metavar="LOGS",
                                         help="A flight folder of swarmplan fly: draw the flown tracks and "
                                              "times against the plan instead (flown.png, flown.csv)."),
) -> None:
    """Draw the figures of a plan (map, convergence, schedule, distances, animation, HTML)."""
    from .files import check_output_dir
    from .io.loader import scenario_for_plan

    if flown is not None:
        _flown_report(plan_file, scenario, flown, output)
        return
    try:
        check_output_dir(output)
        result = Plan.read(plan_file)
        inputs = _inputs(_scenario_path(scenario, result), plan_file)
        _check_report_folder(output, inputs)
        sc, note = scenario_for_plan(result.source, scenario)
        if note:
            err.print(f"note: {escape(note)}", highlight=False, soft_wrap=True)
        mission = _verified_mission(result, sc, allow_infeasible, "report")
    except ScenarioError as exc:
        _fail(str(exc))
    _write_report(mission, result, output, inputs)


def _flown_report(plan_file: Path, scenario: Path | None, flown: Path, output: Path) -> None:
    """``report --flown``: a flight's tracks and times against its plan."""
    import json

    from .files import check_output_dir, staged_folder
    from .fly.flown import compare, read_flight
    from .report.flown import write_flown

    changes: dict = {}
    try:
        check_output_dir(output)
        try:
            firmware = json.loads((flown / "flight.json").read_text()).get("vehicles", [{}])[0].get("firmware")
        except (OSError, ValueError, AttributeError, IndexError, KeyError, TypeError):
            firmware = None  # read_flight says what is wrong with the file
        crafts, missions, geo, inputs, _ = _flight_crafts(plan_file, scenario, firmware or "ardupilot", "loiter")
        record, tracks = read_flight(flown, geo)
        fences = {m.id: (m.fences.keep_in, m.fences.keep_out) for m in missions}
        result = compare(crafts, tracks, fences)
        with staged_folder(output, inputs, kind="flown-report", changes=changes) as staging:
            paths = write_flown(result, crafts, tracks, staging)
    except ScenarioError as exc:
        _fail(str(exc))
    _folder_changes(output, changes, "report")
    planned, spread = result.arrival_spread_s()
    out.print(f"report: {len(paths)} files in {_shown(output, 2000)}; arrival spread {spread:.1f} s flown, "
              f"{planned:.1f} s planned", highlight=False)


EXPORT_FORMATS = ("qgc", "geojson", "csv", "kml", "all")
ALLOW_INFEASIBLE_HELP = ("Write a plan that is not feasible as checked, or whose file states other numbers than "
                         "its check (they are ignored): every output is marked NOT FEASIBLE.")


def _verified_mission(plan: Plan, sc, allow_infeasible: bool, what: str):
    """The plan checked against its scenario, as ``export`` and ``report`` write it.

    A plan that is infeasible as checked (``export``), or whose file states another
    number than its check (departures, speeds, times, lengths, flown or lon/lat paths,
    the ``feasible`` flag), is refused in one line naming the first disagreement,
    unless ``allow_infeasible``; then a warning says what is ignored.  What is exported
    or flown is checked in continuous time, whatever check the plan was made with (the
    discrete check's samples miss a meeting between them).
    """
    from .planner import checked_mission

    sent = what in ("export", "fly")
    mission = checked_mission(sc, plan, time_check="continuous" if sent else None)
    stated = list(mission.disagreements)
    if sc.geo:
        from .io._common import lonlat_disagreements

        stated += lonlat_disagreements(plan, mission, dict(sc.geo))
    infeasible = not mission.feasible and sent
    if not allow_infeasible and infeasible:
        first = mission.failures[0]["message"] if mission.failures else "a constraint fails"
        how = (" in continuous time (it was made with the discrete check, which looks at its time samples only)"
               if plan.time_check != "continuous" else "")
        raise ScenarioError(f"plan: not feasible as checked against its scenario{how} ({first}); {what} refuses it "
                            f"(--allow-infeasible writes it, marked NOT FEASIBLE)")
    if not allow_infeasible and stated:
        more = f" (and {len(stated) - 1} more)" if len(stated) > 1 else ""
        raise ScenarioError(f"{stated[0]}{more}: the plan file does not state what its check recomputes; {what} "
                            f"writes only what is checked (plan again, or --allow-infeasible writes the check's "
                            f"numbers, marked)")
    if stated:
        err.print(f"[yellow]warning:[/] ignoring what the plan file states: {_shown(stated[0], 500)}"
                  f"{f' (and {len(stated) - 1} more)' if len(stated) > 1 else ''}; writing the check's numbers",
                  highlight=False, soft_wrap=True)
    if not mission.feasible and allow_infeasible:
        err.print(f"[yellow]warning:[/] {_shown(mission.warning(), 1000)}", highlight=False, soft_wrap=True)
    return mission


def _below_scenario(sc, plan: Plan, mission) -> list[str]:
    """Warnings for a plan that holds less than its scenario asks: a narrower execution
    envelope (a plan made with ``--tolerance``, or checked in discrete time), or a wider
    arrival window (``--arrival-window``).  The plan's own terms are what was checked and
    are written; the scenario's are what the mission was meant to meet."""
    from .scenario import DEFAULT_TOLERANCE

    lines = []
    wanted = sc.tolerance.pair() if sc.tolerance is not None else DEFAULT_TOLERANCE
    delay, pct = (float(v) for v in mission.tolerance)
    if delay < wanted[0] or pct < wanted[1]:
        lines.append(f"the plan holds the execution envelope it was made for, departures up to {delay:g} s late "
                     f"and speeds within {pct:g} % ({plan.time_check} check), less than its scenario's "
                     f"{wanted[0]:g} s and {wanted[1]:g} %: a later departure or a larger speed error can bring "
                     f"vehicles into conflict ('swarmplan check --tolerance {wanted[0]:g},{wanted[1]:g}' says "
                     "whether it holds the scenario's)")
    if (plan.arrival_window_s or 0.0) > sc.window_s:
        lines.append(f"the plan's arrivals spread over up to {plan.arrival_window_s:g} s (--arrival-window), its "
                     f"scenario's over {sc.window_s:g} s")
    return lines


def _cautions(lines: list[str]) -> None:
    for line in lines:
        err.print(f"[yellow]warning:[/] {_shown(line, 1000)}", highlight=False, soft_wrap=True)


@app.command("export")
def export_cmd(
    plan_file: Path = typer.Argument(..., metavar="PLAN", help="Plan file."),
    scenario: Optional[Path] = typer.Option(None, "--scenario", help=SCENARIO_OF_PLAN_HELP),
    fmt: str = typer.Option("all", "--format", metavar="[" + "|".join(EXPORT_FORMATS) + "]", help="qgc (one QGroundControl .plan per vehicle), geojson, "
                                                    "csv (schedule.csv and waypoints.csv), kml (Google Earth) "
                                                    "or all."),
    firmware: str = typer.Option("ardupilot", "--firmware", metavar="[ardupilot|px4]", help="ardupilot or px4: the fence and mission "
                                                                 "limits the .plan files must fit."),
    start_time: Optional[str] = typer.Option(None, "--start-time", help="UTC of the plan's t = 0, ISO 8601 "
                                                                        "(e.g. 2025-03-01T09:30:00Z): absolute "
                                                                        "departures where the firmware can, UTC "
                                                                        "columns, KML times."),
    finish: str = typer.Option("none", "--finish", metavar="[none|loiter|land]", help="What a mission does at its finish: none, loiter or "
                                                        "land (aircraft; boats hold)."),
    margin: Optional[float] = typer.Option(None, "--margin", help="Clearance in metres each route must keep "
                                                                  "from every exported fence (the fences as "
                                                                  "written); default: the plan's own margin of "
                                                                  "each fence, less 0.01 m."),
    fence_items: Optional[int] = typer.Option(None, "--fence-items", help="Override the firmware's fence item "
                                                                          "limit (e.g. 127 for PX4 before 2023)."),
    air_temp: float = typer.Option(15.0, "--air-temp", help="Air temperature at sea level, degrees C: aircraft "
                                                            "are told the equivalent airspeed of their planned "
                                                            "true airspeed in it (default: standard 15)."),
    crs: Optional[str] = typer.Option(None, "--crs", help="CRS of a local-plane scenario's metres, for "
                                                          "geographic exports (e.g. EPSG:32760)."),
    output: Path = typer.Option(Path("export"), "-o", "--output", help="Folder for the files."),
    allow_infeasible: bool = typer.Option(False, "--allow-infeasible", help=ALLOW_INFEASIBLE_HELP),
) -> None:
    """Export a plan for the tools vehicles run on: QGroundControl missions, GeoJSON, KML, CSV."""
    from . import io

    from .files import check_output_dir, staged_folder, write_text_atomic
    from .io.extensions import CRS_HINT

    _choice("--format", fmt, EXPORT_FORMATS)
    _choice("--firmware", firmware, ("ardupilot", "px4"))
    _choice("--finish", finish, ("none", "loiter", "land"))
    changes: dict = {}
    try:
        check_output_dir(output)
        start = io.parse_start_time(start_time)
        mission, sc_raw, base, inputs, cautions = _plan_to_fly(plan_file, scenario, allow_infeasible, "export")
        # A scenario places its metres by its crs, or (resolved already) by its geo block.
        geo_block = sc_raw.get("geo") if isinstance(sc_raw.get("geo"), dict) else mission.geo or {}
        own = sc_raw.get("crs") or geo_block.get("crs") or geo_block.get("local_crs")
        placed = "crs" in sc_raw or bool(geo_block)
        if crs is not None and placed:
            raise ScenarioError(f"--crs: the scenario gives its own crs ({str(own)[:40]!r}); "
                                "--crs is for local-plane scenarios")
        if fmt == "all" and crs is None and not placed:
            err.print("note: a local-plane scenario: writing the CSV files only; for QGroundControl missions, "
                      f"GeoJSON and KML {CRS_HINT}", highlight=False, soft_wrap=True)
            fmt = "csv"
        geographic = crs is not None or placed
        missions = []
        if fmt in ("qgc", "all"):  # every mission built and checked before any file is written
            # with --crs the plan's metres are in that CRS (not re-projected onto a new plane)
            basic, _, geo = io.export_inputs(sc_raw, mission, base, crs, "QGroundControl export")
            missions = io.vehicle_missions(basic, mission, geo, firmware=firmware, start_time=start,
                                           finish=finish, margin_m=margin, fence_items=fence_items,
                                           air_temp_c=air_temp)
        texts = {}  # built (and checked) before anything is written
        flown = {m.id: m.route for m in missions}  # the missions' routes, drawn as they fly
        if fmt in ("geojson", "all"):
            texts["plan.geojson"] = io.geojson_text(sc_raw, mission, base_dir=base, crs=crs, routes=flown)
        if fmt in ("kml", "all"):
            texts["plan.kml"] = io.kml_document(sc_raw, mission, base_dir=base, crs=crs, start_time=start,
                                                routes=flown)
        # Every file goes into a folder beside the output first, then all move in together:
        # a failure (or a file that must not be replaced) leaves the output folder as it was.
        with staged_folder(output, inputs, kind="export", changes=changes) as staging:
            written = []
            if fmt in ("csv", "all"):
                geo_csv = io.export_inputs(sc_raw, mission, base, crs, "CSV export")[2] if geographic else None
                written += io.export_schedule_files(mission, staging, geo=geo_csv, start_time=start,
                                                    routes=flown)
            written += [write_text_atomic(staging / name, text) for name, text in texts.items()]
            if missions:
                written += io.write_qgc_plans(missions, geo, staging, scenario_name=mission.name,
                                              start_time=start)
    except ScenarioError as exc:
        _fail(str(exc))
    if missions:
        _mission_table(missions)
    for path in written:
        out.print(f"wrote {_shown(output / path.name, 2000)}")
    _folder_changes(output, changes, "export")
    _cautions(cautions)


def _plan_to_fly(plan_file: Path, scenario: Path | None, allow_infeasible: bool, what: str):
    """(checked mission, raw scenario, its folder, the input files) of a plan that is to be exported or flown.

    Every number written or sent comes from the check, none from the plan file.
    """
    from . import io

    result = Plan.read(plan_file)
    sc, _ = io.scenario_for_plan(result.source, scenario)  # the plan's own, or refused
    if scenario is None and result.source and result.source.get("path") and not result.source.get("builtin"):
        scenario = Path(result.source["path"])  # the file the check loaded (a built-in one has none)
    inputs = _inputs(scenario, plan_file)
    sc_raw, base = io.raw_scenario(scenario)
    mission = _verified_mission(result, sc, allow_infeasible, what)
    return mission, sc_raw, base, inputs, _below_scenario(sc, result, mission)


def _flight_crafts(plan_file: Path, scenario: Path | None, firmware: str, finish: str, air_temp_c: float = 15.0):
    """The crafts of a flight of a plan (its missions as exported, waits in seconds), the geo
    block, the input files, and the warnings for a plan that holds less than its scenario asks."""
    from .fly.session import flight_missions

    mission, sc_raw, base, inputs, cautions = _plan_to_fly(plan_file, scenario, False, "fly")
    crafts, missions, geo = flight_missions(mission, sc_raw, base, firmware, finish, air_temp_c)
    # fly starts every mission at once: an aircraft still climbing at its departure leaves late
    cautions += [n for m in missions for n in m.notes if " takeoff to " in n]
    return crafts, missions, geo, inputs, cautions


def _mission_table(missions) -> None:
    """The export's missions, one row each (fences before and after fitting, clearance), notes below."""
    from rich import box

    from .io.firmware import FIRMWARE_NAMES
    from .io.qgc import FENCE_COLUMNS, fence_cells, mission_notes

    firmware = sorted({FIRMWARE_NAMES[m.limits.firmware] for m in missions})
    table = Table(title=f"{'/'.join(firmware)} missions: fence as polygons/vertices/circles, route clearance from "
                        "the exported fences", title_justify="left", box=box.SIMPLE_HEAD, pad_edge=False)
    for col in FENCE_COLUMNS:
        table.add_column(col, justify="right" if col in ("items", "bytes", "clear m", "need m", "mission")
                         else "left", no_wrap=col == "fence p/v/c")
    for m in missions:
        table.add_row(*(_shown(v, 100) for v in fence_cells(m).values()))
    out.print(table)
    everyone = {m.id for m in missions}
    for note, ids in mission_notes(missions).items():
        who = "" if set(ids) == everyone else f" ({_shown(', '.join(ids))})"
        out.print(f"note{who}: {escape(note)}", highlight=False)


@app.command("fly")
def fly_cmd(
    plan_file: Path = typer.Argument(..., metavar="PLAN", help="Plan file."),
    connect: list[str] = typer.Option([], "--connect", metavar="ID=URL",
                                      help="A vehicle of the plan and its MAVLink connection (pymavlink: "
                                           "tcp:HOST:PORT, udpin:0.0.0.0:14550, /dev/ttyUSB0,57600); one per "
                                           "vehicle."),
    scenario: Optional[Path] = typer.Option(None, "--scenario", help=SCENARIO_OF_PLAN_HELP),
    firmware: str = typer.Option("ardupilot", "--firmware", metavar="[ardupilot|px4]",
                                 help="The vehicles' firmware: the missions and parameters sent."),
    finish: str = typer.Option("loiter", "--finish", metavar="[none|loiter|land]",
                               help="What each mission does at its finish (boats hold)."),
    start_time: Optional[str] = typer.Option(None, "--start-time",
                                             help="UTC to start every vehicle (the plan's t = 0), ISO 8601; "
                                                  "default: as soon as all are uploaded and verified."),
    output: Path = typer.Option(Path("flight"), "-o", "--output",
                                help="Folder for the tlogs and flight.json."),
    timeout: float = typer.Option(10.0, "--timeout", help="Seconds to wait for each MAVLink answer."),
    position_timeout: float = typer.Option(180.0, "--position-timeout",
                                           help="Seconds to wait for each vehicle's position."),
    max_time: float = typer.Option(600.0, "--max-time",
                                   help="Stop watching this many mission seconds after the planned arrival."),
    upload_only: bool = typer.Option(False, "--upload-only", help="Upload and verify, do not start."),
    air_temp: float = typer.Option(15.0, "--air-temp", help="Air temperature at sea level, degrees C: aircraft "
                                                            "are told the equivalent airspeed of their planned "
                                                            "true airspeed in it (default: standard 15)."),
) -> None:
    """Fly a plan: upload each vehicle's mission, fence, rally points and parameters over
    MAVLink, verify them, start all vehicles together and watch them against the plan."""
    import math

    from .files import check_output, check_output_dir
    from .fly.link import LinkError
    from .fly.session import Flight, parse_connections, status_table

    _choice("--firmware", firmware, ("ardupilot", "px4"))
    _choice("--finish", finish, ("none", "loiter", "land"))
    try:
        from .io import parse_start_time

        if not (math.isfinite(timeout) and timeout > 0 and math.isfinite(position_timeout)
                and position_timeout > 0 and math.isfinite(max_time) and max_time >= 0):
            raise ScenarioError("--timeout, --position-timeout, --max-time: must be positive numbers of seconds")
        start = parse_start_time(start_time)
        check_output_dir(output)
        crafts, missions, geo, inputs, cautions = _flight_crafts(plan_file, scenario, firmware, finish, air_temp)
        urls = parse_connections(connect, [c.id for c in crafts])
        flight = Flight(crafts, urls, output, geo, str(plan_file), timeout_s=timeout,
                        say=lambda m: err.print(escape(m), highlight=False, soft_wrap=True))
        names = [*flight.tlog_names.values(), "flight.json"]
        for name in names if output.is_dir() else []:
            check_output(output / name, inputs)  # logs are written as they come: never over an input
        earlier = [n for n in names if (output / n).exists() or (output / n).is_symlink()]
        if earlier:  # a new flight's logs would truncate an earlier one's while its record stays
            raise ScenarioError(f"-o {output}: holds an earlier flight's {', '.join(earlier[:3])}"
                                f"{' ...' if len(earlier) > 3 else ''}; fly into another folder, or move them away")
    except ScenarioError as exc:
        _fail(str(exc))
    _cautions(cautions)  # before anything is sent
    try:
        flight.connect()
        flight.upload(position_timeout)
        if upload_only:
            flight.close()
            out.print("uploaded and verified; not started (--upload-only)")
            return
        flight.start(start.timestamp() if start else None)
        from rich.live import Live

        with Live(status_table(flight), console=out, refresh_per_second=2, transient=False) as live:
            flight.watch(max_time, lambda f: live.update(status_table(f)))
    except LinkError as exc:
        flight.close()
        err.print(f"error: {escape(str(exc))}", highlight=False, soft_wrap=True)
        err.print("vehicles already started go on with their missions" if flight.started
                  else "no vehicle was started", highlight=False)
        raise typer.Exit(1)
    except KeyboardInterrupt:
        flight.close()
        err.print(("interrupted: the vehicles go on with their missions (switch them to HOLD/LOITER from a ground "
                   "station to stop them)" if flight.started else "interrupted before the start: no vehicle armed")
                  + f"; logs in {_shown(output, 500)}", highlight=False, soft_wrap=True)
        raise typer.Exit(130)
    flight.close()
    late = [w for w in flight.watches if w.status != "arrived"]
    out.print(f"flight logs: {_shown(output, 2000)}; " + ("every vehicle arrived" if not late else
              f"not arrived: {', '.join(w.craft.id for w in late)}"), highlight=False)
    raise typer.Exit(0 if not late and not flight.warnings else 1)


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
        record = {**record, "fence_margin_m": record.get("fence_margin_m", DEFAULT_MARGIN_M["qgc"])}
        write_text_atomic(output, json.dumps(record, indent=1) + "\n")
    except ScenarioError as exc:
        _fail(str(exc))
    for note in record["notes"]:
        err.print(f"note: {escape(note)}", highlight=False, soft_wrap=True)
    out.print(f"wrote {_shown(output, 2000)}: {escape(_fences_summary(record, output.name))}",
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


@app.command("study")
def study_cmd(
    study_file: Path = typer.Argument(..., metavar="STUDY", help="Study file (YAML or JSON): scenarios, seeds, "
                                                                 "options, grid; see docs/study.md."),
    output: Path = typer.Option(..., "-o", "--output", help="Folder of the results (runs/, plans/, summary.md, "
                                                           "study.png); a study run again resumes there."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="Address of a running Dask scheduler "
                                                                      "(tcp://host:8786)."),
    local_workers: Optional[int] = typer.Option(None, "--local-workers",
                                                help="Worker processes of the local cluster (default: one per core)."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bar."),
) -> None:
    """Plan every run of a study on a Dask cluster; exit 1 if a run failed."""
    from .study import study, summarize, summary_table

    try:
        frame = study(study_file, output, scheduler=scheduler, local_workers=local_workers, progress=not quiet)
    except ScenarioError as exc:
        _fail(str(exc))
    except KeyboardInterrupt:
        err.print(f"interrupted: the finished runs are kept in {output}; run the same command again to resume")
        raise typer.Exit(130)
    out.print(summary_table(frame, summarize(frame)))
    failed = int((frame["status"] != "ok").sum())
    out.print(f"{frame.attrs['ran']} runs ran, {frame.attrs['resumed']} resumed, {failed} failed; "
              f"results in {output} (runs/, plans/, summary.md, study.png)", highlight=False)
    raise typer.Exit(1 if failed else 0)


def _say_if_compiling(workers: int = 1) -> None:
    """One status line on stderr before numba compiles the kernels (no cache yet), even
    with -q: it explains a pause of a minute or so, and says that it will not recur."""
    from .constraints import kernels_cached

    if not kernels_cached(parallel=workers > 1):
        err.print("compiling kernels (first run only)...", highlight=False)


def _inputs(scenario: Path | str | None, *others) -> list:
    """The files a run reads: ``others``, the scenario file and every file it names
    (charts, QGroundControl fences); outputs must replace none of them."""
    from .io.extensions import input_files
    from .io.loader import raw_scenario

    if scenario is None or not Path(scenario).is_file():  # the built-in reads no file; a missing one
        return [scenario, *others]                        # is refused where it is loaded
    raw, base = raw_scenario(scenario)
    return [Path(scenario), *input_files(raw, base), *others]


def _scenario_path(given: Path | None, plan: Plan) -> Path | None:
    """The scenario file of a run on ``plan``: the one given, else the one the plan records (None: built-in)."""
    if given is not None:
        return given
    recorded = (plan.source or {}).get("path")
    return None if not recorded or (plan.source or {}).get("builtin") else Path(recorded)


def _check_report_folder(folder: Path, inputs: list, option: str = "-o") -> None:
    """Refuse a report folder before drawing: not a folder, or holding an input under a figure's name."""
    from .files import check_output, check_output_dir

    check_output_dir(folder, option)
    if folder.is_dir():
        for name in _report_files():
            check_output(folder / name, inputs, option)


def _report_files() -> tuple[str, ...]:
    from .report import REPORT_FILES

    return REPORT_FILES


def _write_report(mission, result: Plan, folder: Path, inputs: list, option: str = "-o") -> None:
    """The report of a checked mission (its plan file gives the search's history)."""
    from .files import staged_folder
    from .report import write_report

    changes: dict = {}
    try:
        with staged_folder(folder, inputs, option, kind="report", changes=changes) as staging:  # all, or none
            paths = write_report(mission, result, staging)
    except ScenarioError as exc:
        _fail(str(exc))
    out.print(f"report: {len(paths)} files in {_shown(folder, 2000)}")
    _folder_changes(folder, changes, "report")


def _folder_changes(folder: Path, changes: dict, what: str) -> None:
    """Say which earlier files of ours a staged write removed, and what else the folder holds."""
    def names(files: list[str]) -> str:
        return ", ".join(_shown(n) for n in files[:6]) + (", ..." if len(files) > 6 else "")

    removed, others = changes.get("removed", []), changes.get("others", [])
    if removed:
        out.print(f"removed from {_shown(folder, 500)} {len(removed)} file(s) of the last {what} there that this "
                  f"one does not write: {names(removed)}", highlight=False, soft_wrap=True)
    if others:
        err.print(f"note: {_shown(folder, 500)} also holds {len(others)} file(s) this {what} did not write "
                  f"({names(others)}); they were left as they are", highlight=False, soft_wrap=True)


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
        self.last = s  # what the bar ends at, even if this update is not drawn
        # Redraw at most 20 times a second: L-SHADE runs thousands of small generations.
        now = time.monotonic()
        if now - getattr(self, "_last", -1.0) < 0.05 and s["done"] < 1.0:
            return
        self._last = now
        self.bar.update(self.task, completed=s["evaluations"], total=s["max_evaluations"], info=self._info(s))

    @staticmethod
    def _info(s: dict) -> str:
        att = "-" if s["best_att"] is None else f"{s['best_att']:.1f} s"
        return s.get("status") or (f"fitness {s['best_fitness']:.1f}  ATT {att}  "
                                     f"feasible {100 * s['feasible_fraction']:.0f}%")

    def __exit__(self, *exc):
        if not self.quiet:
            if self.task is not None:  # converged before the cap: the bar ends full, at what was used
                used = self.last["evaluations"]
                self.bar.update(self.task, total=max(used, 1), completed=used, info=self._info(self.last))
            self.bar.stop()
        return False


def _envelope_words(p: Plan) -> str:
    """The execution envelope as the summary names it (see docs/checks.md)."""
    delay, pct = p.envelope
    if (delay, pct) == (0.0, 0.0):
        return "no envelope" if p.time_check == "continuous" else ""
    return f"envelope {delay:g} s, +-{pct:g} %"


def _held_line(scenario, p: Plan) -> None:
    """For a plan that fails its execution envelope: the largest one it holds as it stands."""
    from .planner import held_envelope

    if p.feasible or p.envelope == (0.0, 0.0):
        return
    try:
        held = held_envelope(scenario, p, tolerance=p.envelope)
    except ScenarioError as exc:
        _fail(str(exc))
    delay, pct = p.envelope
    if held is None:
        words = "none: it fails even as scheduled (no delay, no speed error)"
    else:
        words = " or ".join(dict.fromkeys(f"{d:g} s late with speed +-{s:g} %" for d, s in held))
    out.print(f"largest envelope it holds within {delay:g} s, +-{pct:g} %: {words}", highlight=False)


def _summary(p: Plan) -> None:
    window = f"arrivals within {p.arrival_window_s:g} s" if p.arrival_window_s else ""
    checks = ", ".join(w for w in (p.time_check, _envelope_words(p), window) if w)
    table = Table(title=f"{_shown(p.scenario)}: {'FEASIBLE' if p.feasible else 'NOT FEASIBLE'}  "
                        f"ATT {p.att_s:.1f} s  ({checks})")
    layered = any("altitude_m" in pl for pl in p.platforms)  # altitude layers: each aircraft's
    held = bool(p.arrival_window_s)  # an arrival window: each vehicle's hold
    cols = ("id", "domain", *(("alt m",) if layered else ()), "length m", "travel s", "depart s",
            *(("hold s",) if held else ()), "geo-fence", "turning", "collision", "link")
    for col in cols:
        table.add_column(col, justify="right" if col.endswith((" m", " s")) else "left")
    for pl in p.platforms:
        marks = []
        for c in CONSTRAINTS:
            ok = pl["constraints"][c]
            v = pl.get("violations", {}).get(c, 0.0) or 0.0
            marks.append("[green]ok[/]" if ok else f"[red]FAIL {v:.1f} m[/]")
        alt = (f"{pl['altitude_m']:g}" if "altitude_m" in pl else "-",) if layered else ()
        table.add_row(_shown(pl["id"]), _shown(pl["domain"]), *alt, f"{pl['length_m']:.0f}", f"{pl['travel_time_s']:.1f}",
                      f"{pl['departure_s']:.1f}", *((f"{pl.get('hold_s') or 0.0:.1f}",) if held else ()), *marks)
    out.print(table)
    for f in p.failures:
        out.print(f"  [red]✗[/] {_shown(f['constraint'])}: {_shown(f['message'], 2000)}", highlight=False)
    if (not p.arrival_window_s and p.time_check == "continuous"
            and any(f.get("constraint") == "collision" for f in p.failures)):
        # Everybody arriving together leaves a longer route as the only way to pass a
        # crossing earlier; waiting is often what a crowded crossing needs.
        out.print("hint: every vehicle arrives at the same moment (the paper's eq. 14), so only longer routes "
                  "separate a crossing in time; --arrival-window SECONDS lets arrivals spread and vehicles wait "
                  "instead (docs/checks.md, Arrival windows)", highlight=False)
    margins = _margin_words(p.fence_margins_m)
    if margins:
        out.print(f"fence margins: {margins}", highlight=False)
    bound = getattr(p, "bound", None)
    if bound and bound.get("att_lower_bound_s") is not None:
        gap = bound.get("gap_s")
        pct = bound.get("gap_pct")  # None when the bound is 0 (every vehicle already at its finish)
        words = "" if gap is None else f": gap {gap:.1f} s" + ("" if pct is None else f" ({pct:.2f} %)")
        out.print(f"ATT lower bound {bound['att_lower_bound_s']:.1f} s (shortest fence-respecting paths){words}",
                  highlight=False)
    solver = p.solver or {}
    if "evaluations" in solver:
        # What the search did, as the file records it (a hand-edited file may hold anything).
        hist = p.history or {}
        first = hist.get("first_feasible_generation")
        nfev = hist.get("nfev") or []
        when = ("-" if first is None else f"{_fmt(nfev[first], ',.0f')} evaluations" if first < len(nfev)
                else f"generation {first}")
        why = {"converged": " (converged)", "budget": " (budget)", "interrupted": " (interrupted)",
               "gave up": " (gave up on its stubborn conflicts)"}.get(
            solver.get("stopped") if isinstance(solver.get("stopped"), str) else None, "")
        fb, rf = (solver.get(k) if isinstance(solver.get(k), dict) else {} for k in ("fallback", "refined"))
        if fb:  # auto: the joint search found nothing feasible, then decompose ran
            j, d = (fb.get(k) if isinstance(fb.get(k), dict) else {} for k in ("joint", "decompose"))
            out.print(f"{_shown(j.get('algorithm'))} found no feasible plan in {_fmt(j.get('evaluations'), ',.0f')} "
                      f"evaluations ({_fmt(j.get('wall_s'), '.2f')} s); decompose then used "
                      f"{_fmt(d.get('evaluations'), ',.0f')}; kept: {_shown(fb.get('kept'))}", highlight=False)
        if rf.get("polished") or rf.get("swapped") or rf.get("searched"):  # auto: the joint plan was shortened
            out.print(f"refined: {_fmt(rf.get('swapped'), 'd')} priority swap(s), {_fmt(rf.get('polished'), 'd')} "
                      f"vehicle(s) polished, {_fmt(rf.get('searched', 0), 'd')} joint search(es) kept, ATT "
                      f"{_fmt(rf.get('att_before_s'), '.1f')} -> {_fmt(rf.get('att_after_s'), '.1f')} s "
                      f"({_fmt(rf.get('evaluations'), ',.0f')} evaluations)", highlight=False)
        out.print(f"{_shown(solver.get('algorithm'))} seed {solver.get('seed')}: {_fmt(solver['evaluations'], ',.0f')} "
                  f"evaluations{why} in {_fmt(solver.get('wall_s'), '.2f')} s; first feasible after {when}",
                  highlight=False)


def _fmt(value, spec: str) -> str:
    """A number as ``spec`` formats it, or ``-`` for anything else (a file's missing or
    mistyped record of the search)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return "-"
    if spec == "d" and isinstance(value, float):
        value = int(value) if value.is_integer() else value
        spec = "d" if isinstance(value, int) else "g"
    return format(value, spec)


# The command-line parser's usage error (typer's own, or click's in older typers).
_UsageError = next(c for c in typer.BadParameter.__mro__ if c.__name__ == "UsageError")


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """Warnings about the user's input as one line each; others as Python prints them."""
    from .errors import ScenarioWarning

    if issubclass(category, ScenarioWarning):
        err.print(f"[yellow]warning:[/] {escape(str(message))}", highlight=False, soft_wrap=True)
    else:
        _python_showwarning(message, category, filename, lineno, file, line)
def _margin_words(margins: dict | None) -> str:
    """``sea: keep-in 5 m, keep-outs 5 m; air: ...`` for the domains that have a margin."""
    from .planner import margin_text

    return "; ".join(f"{escape(name)}: {margin_text(m)}" for name, m in (margins or {}).items()
                     if m.get("keep_in") or any(m.get("keep_out", [])))


def main() -> None:
    """Run the command line: exit 0 feasible, 1 infeasible, 2 bad input, 130 interrupted."""
    import gc
    import warnings

    global _python_showwarning
    _python_showwarning, warnings.showwarning = warnings.showwarning, _show_warning
    # The imports (numba's above all) leave ~70,000 long-lived objects, a plan ~130,000:
    # freezing them keeps the search's full collections and the one at exit from
    # walking them again (measured: exit 0.13 -> 0.02 s, the search's collections
    # 0.07 -> 0.04 s on the paper lake).  Nothing they hold is garbage.
    try:
        gc.freeze()
        code = app(standalone_mode=False)
    except _UsageError as exc:  # one line, like every other bad input
        if type(exc).__name__ == "NoArgsIsHelpError":  # bare `swarmplan`: the help, not an error
            print(exc.format_message())
            sys.exit(2)
        hint = f" (see '{exc.ctx.command_path} --help')" if getattr(exc, "ctx", None) is not None else ""
        err.print(f"[bold red]error:[/] {escape(exc.format_message())}{escape(hint)}", highlight=False,
                  soft_wrap=True)
        sys.exit(2)
    except KeyboardInterrupt:  # outside the search: nothing was written
        err.print("interrupted")
        sys.exit(130)
    except BrokenPipeError:  # a plain print() to a reader that left
        _silence_stdout()
        sys.exit(0)
    except typer.Abort:
        err.print("interrupted")
        sys.exit(130)
    gc.freeze()  # what the run built (numba's loaded kernels too) lives until exit
    try:
        sys.stdout.flush()
    except BrokenPipeError:
        _silence_stdout()
    sys.exit(code if isinstance(code, int) else 0)


def _silence_stdout() -> None:
    """Point stdout at /dev/null so the interpreter's final flush cannot fail again."""
    import os

    try:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    except (OSError, ValueError):
        pass


if __name__ == "__main__":
    main()
