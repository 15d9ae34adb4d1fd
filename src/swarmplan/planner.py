"""Planning and checking: scenario in, verified plan out.

This is the glue between the scenario, the problem, a solver and the plan; the
command line and the Python API both call :func:`plan` and :func:`check`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import signal
import threading
import time
from typing import Callable

import numpy as np

from .bound import lower_bound
from .errors import ScenarioError
from .limits import PairLimits
from .mission import Checker, Mission, with_failures_first
from .plan import Plan, two_or_more, build_plan, format_against, plan_of
from .problem import ARC_TOL_M, Objective, Problem, effective_clearance, platform_flows
from .io.flows import check_cover
from .io.loader import load_scenario
from .layers import assign_layers
from .scenario import Scenario, check_tolerance, layer_text
from .seeding import auto_waypoints, seed_paths, seed_population
from .options import PlanOptions
from .solvers import Progress, Stuck, Termination, solve_restarting


#: Share of the initial population built from the shortest paths.  Measured on the paper
#: lake (8 seeds): 10 % reaches SaDE's final median ATT after ~8,300 evaluations, 25 %
#: ~8,000 (NP_init 60) ... 75 % ~1,050 and 100 % ~750, same final ATT; on the archipelago
#: 75 % and 100 % both work.  The rest stays random, to keep other routes in reach.
SEED_FRACTION = 0.75
#: Largest jitter of the seeded candidates, as a fraction of each path's length (the first
#: run's; each restart widens it by as much again).
SEED_JITTER = 0.02
#: A joint run with no feasible candidate whose violation improved less than 1 % over this
#: share of the budget (at least :data:`STUCK_MIN_EVALUATIONS`) starts afresh.
STUCK_FRACTION = 0.05
STUCK_MIN_EVALUATIONS = 2000


CLEARANCE_M = 0.01
"""Metres of slack the planner keeps from every limit (fences, turning radius, separation,
link range): its plans pass an exact check with room to spare, whatever the rounding of
the checker.  :func:`check` applies the limits exactly."""


def plan(scenario: Scenario | dict | str | None = None, options: PlanOptions | None = None, *,
         rng: np.random.Generator | None = None, progress: Callable[[dict], None] | None = None,
         **given) -> Plan:
    """Plan routes and departures for every platform of a scenario.

    Parameters
    ----------
    scenario : Scenario, dict, path or None (the built-in paper lake)
    options : PlanOptions, optional; keyword options (``seed=``, ``algorithm=``,
        ``population=``, ``generations=``, ``max_evaluations=``, ``F0=``, ``CR=``,
        ``penalty_M=``, ``time_check=``, ``penalty=``, ``constraint_mode=``,
        ``waypoints=``, ``seeding=``, ``early_stop=``, ``patience=``, ``workers=``,
        ``solver_options=``) override it;
        see :class:`swarmplan.options.PlanOptions`
    rng : numpy Generator, the only source of randomness; when given, ``seed`` is not
        used and the plan records no seed
    progress : called after each generation with a dict (evaluations, max_evaluations,
        best_fitness, best_att, feasible_fraction, done = share of the budget used;
        ``generation`` for the joint solvers; ``conflicts``, ``settled``, ``vehicles``
        and a ``status`` line for ``decompose``)

    Returns
    -------
    Plan, with ``feasible`` true only when every constraint of every platform holds
    exactly (the search keeps :data:`CLEARANCE_M` of slack; the verdict does not).
    Ctrl-C stops the search; the plan then holds the best candidate so far and
    ``solver["interrupted"]`` is true.  With ``algorithm`` left to ``auto``, a joint
    search that ends with nothing feasible is followed by ``decompose`` (the better
    plan is kept, ``solver["fallback"]`` says so), and a feasible one is refined by the
    decomposition's polish and priority swaps and a joint search around the result,
    within the budget left (``solver["refined"]``, :func:`_refine`).
    """
    sc = load_scenario(scenario)
    opts = PlanOptions.of(options, **given).resolve(sc)
    if opts.arrival_window_s is not None and opts.arrival_window_s != sc.window_s:
        widened = opts.arrival_window_s > sc.window_s
        sc = sc.model_copy(update={"arrival_window_s": float(opts.arrival_window_s)})
        if widened:  # a forecast file was checked to cover the scenario's own window only
            check_cover(sc)
    # Layers before all else: the pair limits depend on them.  They are chosen for the
    # shortest paths, the routes the search starts from.
    routes = seed_paths(sc) if sc.layered else None
    sc = assign_layers(sc, opts.tolerance, routes)
    impossible = structural_failures(sc, _fixed_end_margin(opts.constraint_mode), opts.tolerance)
    if impossible:
        return _impossible_plan(sc, opts, impossible, seed=None if rng is not None else opts.seed)
    sc, paths = _choose_waypoints(sc, opts, routes)
    problem = _problem(sc, opts).with_clearance(effective_clearance(sc, CLEARANCE_M))
    seed = None if rng is not None else opts.seed  # a plan claims no seed it did not use
    rng = rng if rng is not None else np.random.default_rng(opts.seed)
    fallback = None
    if opts.algorithm == "decompose":
        result, history, wall, stopped = _search_decomposed(problem, opts, rng, paths, progress)
    else:
        result, history, wall, stopped = _search(problem, opts, rng, paths, progress)
        decomposed = _fallback_options(opts, sc) if result.cv > 0 and problem.dim and not stopped else None
        if decomposed is not None:  # nothing feasible: the repairs from the shortest paths may find it
            joint = {"algorithm": opts.algorithm, "evaluations": result.nfev, "wall_s": wall,
                     "message": result.message}
            tried = _search_decomposed(problem, decomposed, rng, paths,
                                       _labelled(progress, f"decompose after {opts.algorithm}"))
            kept = _better(problem, tried[0].x, result.x)
            fallback = {"joint": joint, "decompose": {"evaluations": tried[0].nfev, "wall_s": tried[2],
                                                      "message": tried[0].message},
                        "kept": "decompose" if kept else opts.algorithm}
            if kept:  # the solver block is the kept run's; "fallback" has both
                opts, (result, history, wall, stopped) = decomposed, tried
            else:
                stopped = tried[3]
    refined = None
    if opts.asked == "auto" and opts.algorithm != "decompose" and opts.penalty == "feasibility" \
            and result.cv <= 0 and problem.dim and not stopped:
        result, refined, stopped = _refine(problem, opts, rng, paths, result, progress)
        wall += refined["wall_s"]
    info = _solver_info(opts, problem, result, wall, stopped, seed=seed)
    if fallback is not None:
        info["fallback"] = fallback
    if refined is not None:
        info["refined"] = refined
    out = build_plan(problem.exact(), result.x, solver=info, history=history)
    out.bound = lower_bound(sc).report(out.att_s)
    _add_geographic(out, sc)
    return out


def _fallback_options(opts, sc: Scenario):
    """The options of a decomposed search to try after a joint one that found nothing
    feasible, or None: only when the strategy was left to ``auto`` and with graded
    violations (the paper's penalty says nothing of feasibility), and not when the
    options given are ones ``decompose`` refuses (``patience``, ``early_stop``).

    Under an execution envelope the joint search can miss plans that the repairs find
    from the shortest paths in seconds (the archipelago at 10 s and +-0 %: 100,200
    evaluations in 67 s without a feasible candidate, against 28,315 in 4 s).
    """
    if opts.asked != "auto" or opts.penalty != "feasibility":
        return None
    try:
        decomposed = opts.options.model_copy(update={"algorithm": "decompose"}).resolve(sc)
    except ScenarioError:
        return None
    return dataclasses.replace(decomposed, asked=opts.asked)  # still what the caller asked for


def _labelled(progress, label: str):
    """``progress`` for a step that follows a joint search (the decomposed search, the
    refinement): its status line starts with ``label``."""
    if progress is None:
        return None
    return lambda s: progress({**s, "status": f"{label}: {s.get('status', '')}"})


#: Rounds of :func:`_refine`: each the polish and the priority swaps, then a joint search
#: around the result; a round whose joint search shortens the ATT by less than
#: :data:`REFINE_MIN_GAIN_S` seconds is the last.
REFINE_ROUNDS = 3
REFINE_MIN_GAIN_S = 0.01
#: The joint search of a round starts from the plan and copies of it jittered by up to
#: this share of each vehicle's path length.
REFINE_JITTER = 0.01


def _refine(problem: Problem, opts, rng, paths, result, progress):
    """Shorten a feasible joint plan within the budget its search left: (result, the
    plan's ``refined`` block, stopped by Ctrl-C).  ``result`` then holds the refined
    candidate and counts every run's evaluations.

    A joint search stops at a plan none of whose small moves helps; a vehicle it left on
    a long detour often gets its shortest route back once the one or two vehicles in
    its way move instead.  So each round runs the polish and priority swaps of
    :func:`swarmplan.decompose.refine`, then the joint solver again, from copies of the
    result (:data:`REFINE_JITTER`): the moves of one vehicle at a time leave a plan that
    small moves of all together can shorten further (the lake, seeds 1-3 under the
    default envelope: ATT 572.0 / 568.9 / 574.2 s after the joint search, 568.5 / 567.3 /
    567.7 s after one polish and swaps, 567.7 / 567.1 / 567.1 s after the rounds).  Up to
    :data:`REFINE_ROUNDS` rounds, while the joint search gains at least
    :data:`REFINE_MIN_GAIN_S`.
    """
    from .decompose import refine

    x0 = seed_population(problem, 1, rng, paths=paths)[0]

    def att_of(x: np.ndarray) -> float:
        return float(problem.evaluate(x[None, :]).att[0])

    before = att_of(result.x)
    cap, used = opts.solver.max_evaluations, result.nfev
    spent = 0  # evaluations of the refinement so far

    def counted(s: dict) -> None:  # the bar goes on counting the whole budget
        done = used + spent + s["evaluations"]
        progress({**s, "evaluations": done, "max_evaluations": cap, "done": min(1.0, done / cap),
                  "status": "refining: polish, swaps, joint"})

    t0 = time.perf_counter()
    x, polished, swapped, searched, interrupted = result.x, 0, 0, 0, False
    scale = problem.gene_scale(problem.evaluate(x[None, :]).raw.length[0])
    rule = opts.convergence(problem.dim)
    with _stop_on_sigint() as stop:
        for _ in range(REFINE_ROUNDS):
            out = refine(problem, x, x0, rng, solver=opts.solver, max_evaluations=cap - used - spent,
                         shortest_s=lower_bound(problem.scenario).time_s, progress=progress and counted,
                         should_stop=stop.is_set)
            spent += out.nfev
            x, polished, swapped = out.x, polished + out.polished, swapped + out.swapped
            n0 = opts.solver.initial_size(problem.dim, cap - used - spent)
            if out.interrupted or stop.is_set() or cap - used - spent < 2 * n0:
                interrupted = out.interrupted or stop.is_set()
                break
            start = x + np.linspace(0.0, REFINE_JITTER, n0)[:, None] * scale * rng.standard_normal((n0, x.size))
            until = Termination(max_evaluations=cap - used - spent,
                                rule=rule and dataclasses.replace(rule, value=Objective.best_feasible_att),
                                requested=lambda state: stop.is_set())
            joint = opts.solver.solve(Objective(problem), problem.lower, problem.upper, rng, termination=until,
                                      x0=np.clip(start, problem.lower, problem.upper),
                                      callback=progress and (lambda st: counted({
                                          "evaluations": st.nfev, "best_att": None,
                                          "best_fitness": float(st.f[st.best]),
                                          "feasible_fraction": float((st.cv <= 0).mean())})))
            spent += joint.nfev
            interrupted = stop.is_set()
            if joint.cv > 0 or att_of(joint.x) > att_of(x) - REFINE_MIN_GAIN_S:
                break
            x, searched = joint.x, searched + 1
            if interrupted:
                break
    wall = time.perf_counter() - t0
    ev = problem.evaluate(x[None, :])
    if progress is not None and spent:  # the bar ends at every evaluation counted
        counted({"evaluations": 0, "best_att": float(ev.att[0]), "best_fitness": float(ev.fitness[0]),
                 "feasible_fraction": 1.0})
    block = {"evaluations": spent, "wall_s": wall, "polished": polished, "swapped": swapped, "searched": searched,
             "att_before_s": before, "att_after_s": float(ev.att[0])}
    stop_reason = "interrupted" if interrupted else result.stop
    return (dataclasses.replace(result, x=x, fun=float(ev.fitness[0]), nfev=used + spent,
                                stop=stop_reason, interrupted=result.interrupted or interrupted),
            block, stop.is_set())


def _better(problem: Problem, x: np.ndarray, than: np.ndarray) -> bool:
    """Whether candidate ``x`` beats ``than`` by feasibility rules: less violation, or
    as little and a lower ATT."""
    ev = problem.evaluate(np.vstack([x, than]))
    return bool((ev.cv[0], ev.att[0]) < (ev.cv[1], ev.att[1]))


def _problem(sc: Scenario, opts) -> Problem:
    """The problem the options pose for ``sc``, its limits applied exactly (the verdict's;
    the search's is :meth:`~swarmplan.problem.Problem.with_clearance` of it)."""
    return Problem(sc, time_check=opts.time_check, penalty=opts.penalty, penalty_M=opts.penalty_M,
                   constraint_mode=opts.constraint_mode, workers=opts.workers, tolerance=opts.tolerance)


def _fixed_end_margin(constraint_mode: str) -> float:
    """Metres by which the checks tighten every pair limit, even at the starts and finishes
    (flyable mode: twice the arc tolerance, see :class:`~swarmplan.problem.Problem`)."""
    return 2.0 * ARC_TOL_M if constraint_mode == "flyable" else 0.0


def structural_failures(sc: Scenario, margin: float = 0.0, tolerance: tuple[float, float] = (0.0, 0.0)
                        ) -> list[dict]:
    """Conflicts no routes can avoid: where everybody is at the same moment.

    At ``t = 0`` every platform is at its start, and at the common arrival every one is
    at its finish (eq. 14; with an arrival window, once the last has arrived), whatever
    the routes and holds.  A pair farther apart there than its
    link range, or closer than its separation, makes every plan infeasible.  So does,
    under an execution envelope (which makes every vehicle wait at both ends), a steady
    flow stronger than a vehicle's slowest speed in it: it cannot hold station there.

    Parameters
    ----------
    margin : metres by which the checks tighten the pair limits (separation grown,
        range shrunk), as the verdict applies them
    tolerance : (delay_s, speed_pct), the envelope the plan is checked for

    Returns
    -------
    list of failure entries (plan-file form, ``"structural": true``), empty if none.
    """
    limits = PairLimits.of(sc, margin)
    pair_i, pair_j = limits.pair_i, limits.pair_j
    out = []
    last = "once the last has arrived" if sc.window_s > 0.0 else "the common arrival"
    for end, moment in (("start", "t = 0, before anyone departs"), ("finish", last)):
        xy = np.array([getattr(p, end) for p in sc.platforms], dtype=float)
        d = np.hypot(*(xy[pair_i] - xy[pair_j]).T)
        col, link = limits.margins(d, d)  # everybody is where it is: closest = largest distance
        bad_link = np.flatnonzero(link < 0.0)
        bad_sep = np.flatnonzero(col < 0.0)
        for q, kind in [(q, "communication") for q in bad_link] + [(q, "collision") for q in bad_sep]:
            a, b = sc.platforms[pair_i[q]], sc.platforms[pair_j[q]]
            limit = limits.range_checked[q] if kind == "communication" else limits.separation_checked[q]
            dist, lim = format_against(float(d[q]), float(limit))
            what = f"link range {lim} m" if kind == "communication" else f"need >= {lim} m apart"
            dz = limits.vertical(q)
            if kind == "communication" and dz > 0.0:  # layers: a horizontal range (limits.py)
                what = (f"link range {limits.stated_range_m(q):g} m in 3-D, {lim} m across at {dz:g} m of "
                        f"altitude difference" if limits.range[q] >= 0.0 else
                        f"their altitudes alone are {dz:g} m apart, beyond the link range "
                        f"{limits.stated_range_m(q):g} m")
            if margin:
                what += f" (with {margin:g} m for sampled turn arcs)"
            out.append({"constraint": kind, "platforms": [a.id, b.id], "structural": True, "at": end,
                        "distance_m": float(d[q]), ("range_m" if kind == "communication" else "required_m"):
                        float(limit),
                        "message": (f"{a.id}-{b.id}: {end} points {dist} m apart, {what}; no routes can "
                                    f"fix this (everybody is at its {end} at {moment})")})
    if tolerance[0] > 0.0 or tolerance[1] > 0.0:
        flows = np.hypot(*platform_flows(sc).T)
        for k, p in enumerate(sc.platforms):
            slowest = p.speed_mps * (1.0 - tolerance[1] / 100.0)
            if flows[k] > slowest:
                medium = "current" if sc.domains[p.domain].kind == "surface" else "wind"
                out.append({"constraint": "turning", "platforms": [p.id], "structural": True, "station": True,
                            "at": "start",
                            "where_m": [list(map(float, p.start))],
                            "message": (f"{p.id}: cannot hold station at its start or finish: the {flows[k]:g} m/s "
                                        f"{medium} is stronger than its {slowest:g} m/s (-{tolerance[1]:g} % within "
                                        f"the envelope), and within the envelope every vehicle waits at both; no "
                                        f"routes can fix this")})
    return out


def _impossible_plan(sc: Scenario, opts, impossible: list[dict], seed) -> Plan:
    """The plan of straight routes, marked infeasible with the structural failures first
    (no search: nothing a search finds could hold)."""
    problem = _problem(sc, opts)
    straight = [np.linspace(p.start, p.finish, p.waypoints + 2) for p in sc.platforms]
    info = {"algorithm": opts.algorithm, "asked": opts.asked, "seed": seed, "evaluations": 0, "wall_s": 0.0,
            "interrupted": False, "message": f"structurally infeasible ({len(impossible)} conflicts at the "
                                             f"starts or finishes): search skipped"}
    mission = with_failures_first(Checker.of(problem).mission(problem.encode(straight)), impossible, feasible=False)
    out = plan_of(mission, solver=info, history={})
    _add_geographic(out, sc)
    return out


def _choose_waypoints(sc: Scenario, opts, paths: list[np.ndarray] | None = None
                      ) -> tuple[Scenario, list[np.ndarray] | None]:
    """The scenario with its final n_i, and the shortest paths when they are needed
    (``paths``: those already found, :func:`~swarmplan.seeding.seed_paths`)."""
    needed = opts.seeding or opts.waypoints == "auto"
    paths = (seed_paths(sc) if paths is None else paths) if needed else None
    if opts.waypoints == "auto":
        sc = auto_waypoints(sc, paths=paths)
    return sc, paths


def _initial_candidates(problem: Problem, opts, rng, paths, restart: int = 0) -> np.ndarray | None:
    """Seeded candidates for the first population (:data:`SEED_FRACTION` of it), or None.
    Each restart spreads them wider around the shortest paths (a stuck run's seeds
    led it into a basin with no feasible plan)."""
    if not (opts.seeding and problem.dim):
        return None
    n0 = opts.solver.initial_size(problem.dim)
    return seed_population(problem, max(1, round(SEED_FRACTION * n0)), rng, paths=paths,
                           jitter=SEED_JITTER * (1 + restart))


def _search(problem: Problem, opts, rng, paths, progress):
    """Run the solver on the problem, from the seeded candidates, starting afresh while a
    run is stuck infeasible (:class:`~swarmplan.solvers.Stuck`: graded violations only;
    the paper's penalty says nothing of feasibility in ``cv``); returns (result, history,
    wall seconds, stopped by Ctrl-C)."""
    solver = opts.solver
    budget = solver.max_evaluations
    history = {"best_fitness": [], "best_att": [], "feasible_fraction": [], "first_feasible_generation": None,
               "nfev": []}
    column = Objective.column

    def callback(state: Progress) -> None:
        fitness, att, feas = column(state.aux, "fitness"), column(state.aux, "att"), column(state.aux, "feasible") > 0
        best_att = float(att[feas].min()) if feas.any() else None
        history["best_fitness"].append(float(fitness[state.best]))
        history["best_att"].append(best_att)
        history["feasible_fraction"].append(float(feas.mean()))
        history["nfev"].append(int(state.nfev))
        if feas.any() and history["first_feasible_generation"] is None:
            history["first_feasible_generation"] = state.generation
        if progress is not None:
            progress({"generation": state.generation, "evaluations": state.nfev, "max_evaluations": budget,
                      "best_fitness": history["best_fitness"][-1], "best_att": best_att,
                      "feasible_fraction": history["feasible_fraction"][-1],
                      "done": min(1.0, state.nfev / budget)})

    rule = opts.convergence(problem.dim)
    t0 = time.perf_counter()
    with _stop_on_sigint() as stop:
        # The rule watches the best feasible ATT (with the paper's penalty, cv says nothing).
        until = Termination(rule=rule and dataclasses.replace(rule, value=Objective.best_feasible_att),
                            requested=lambda state: stop.is_set())
        if problem.penalty == "feasibility":
            stuck = Stuck(window=max(STUCK_MIN_EVALUATIONS, round(STUCK_FRACTION * budget)))
            result = solve_restarting(solver, Objective(problem), problem.lower, problem.upper, rng, stuck=stuck,
                                      termination=until, callback=callback,
                                      x0=lambda k, r: _initial_candidates(problem, opts, r, paths, k))
        else:
            result = solver.solve(Objective(problem), problem.lower, problem.upper, rng, termination=until,
                                  callback=callback, x0=_initial_candidates(problem, opts, rng, paths))
    return result, history, time.perf_counter() - t0, stop.is_set()


def _search_decomposed(problem: Problem, opts, rng, paths, progress):
    """Conflict-driven decomposition from the fitted shortest paths (:mod:`swarmplan.decompose`)."""
    from .decompose import solve_decomposed
    from .solvers import SolverResult

    x0 = seed_population(problem, 1, rng, paths=paths)[0] if problem.dim else np.zeros(0)
    t0 = time.perf_counter()
    with _stop_on_sigint() as stop:
        bound = lower_bound(problem.scenario)
        out = solve_decomposed(problem, x0, rng, max_evaluations=opts.solver.max_evaluations,
                               shortest_s=bound.time_s, solver=opts.solver,
                               progress=progress, should_stop=stop.is_set)
    wall = time.perf_counter() - t0
    cap = opts.solver.max_evaluations
    why = ("interrupted" if out.interrupted else "converged" if out.conflicts_left == 0 and out.nfev < cap else
           "gave up" if out.given_up and out.nfev < cap else "budget")
    result = SolverResult(x=out.x, fun=float("nan"), cv=float(out.conflicts_left), nfev=out.nfev, nit=out.repairs,
                          success=out.conflicts_left == 0, message=out.message, interrupted=out.interrupted, stop=why,
                          extra={"rounds": out.rounds, "repairs": out.repairs, "polished": out.polished,
                                 "swapped": out.swapped,
                                 "conflicts_left": out.conflicts_left,
                                 "given_up": [[problem.scenario.platforms[k].id for k in g] for g in out.given_up]})
    return result, out.history, wall, stop.is_set()


def _solver_info(opts, problem: Problem, result, wall: float, stopped: bool, seed: int | None) -> dict:
    """The plan's ``solver`` block: what ran, with which settings, and how it ended."""
    solver = opts.solver
    info = {"algorithm": opts.algorithm, "asked": opts.asked, "max_evaluations": solver.max_evaluations, "seed": seed,
            "evaluations": result.nfev, "generations_run": result.nit, "wall_s": wall,
            "interrupted": result.interrupted or stopped, "message": result.message, "seeded": bool(opts.seeding)}
    if opts.algorithm == "sade":
        info.update(population=solver.population, generations=solver.generations, F0=solver.F0, CR=solver.CR)
    info["penalty_M"] = problem.M
    info["clearance_m"] = problem.clearance
    info["workers"] = opts.workers
    # Why the search ended (budget, converged, interrupted) after result.nfev evaluations.
    info["stopped"] = "interrupted" if stopped or result.interrupted else result.stop
    if opts.algorithm != "decompose":
        rule = opts.convergence(problem.dim)
        info["early_stop"] = None if rule is None else {"window": rule.window, "tol": rule.tol}
    info.update(result.extra)  # e.g. L-SHADE's initial and final population sizes
    if stopped:
        steps = "repairs" if opts.algorithm == "decompose" else "generations"
        info["message"] = f"interrupted by Ctrl-C after {result.nit} {steps}"
    if opts.waypoints == "auto":
        info["waypoints"] = {p.id: p.waypoints for p in problem.scenario.platforms}
    return info


def _add_geographic(out: Plan, sc: Scenario) -> None:
    """Lon/lat copies of the paths, for a geographic scenario (an :mod:`swarmplan.io` step)."""
    if sc.geo:
        from .io.geo import add_lonlat  # pyproj only for geographic scenarios

        add_lonlat(out, sc.geo)


@contextlib.contextmanager
def _stop_on_sigint():
    """Ctrl-C asks the search to stop after the current generation (a second one aborts).

    Stopping at a generation boundary keeps the population consistent, so the plan
    written is the best candidate found so far.
    """
    stop = threading.Event()
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return
    previous = signal.getsignal(signal.SIGINT)

    def handler(signum, frame):
        if stop.is_set():
            signal.signal(signal.SIGINT, previous)
            raise KeyboardInterrupt
        stop.set()

    signal.signal(signal.SIGINT, handler)
    try:
        yield stop
    finally:
        signal.signal(signal.SIGINT, previous)


def margin_changes(planned: dict | None, checked: dict | None) -> list[str]:
    """Where a check's fence margins differ from those the plan was made with.

    Parameters
    ----------
    planned, checked : dict or None
        ``fence_margins_m`` of the plan file and of the check (``{domain: {"keep_in":
        m, "keep_out": [m, ...]}}``); a plan from before margins has None.

    Returns
    -------
    list of str
        One line per domain that differs, e.g. ``"sea: keep-in 5 m planned, 0 m checked"``.
    """
    if not planned or not checked:
        return []
    lines = []
    for name in sorted(set(planned) | set(checked)):
        a, b = planned.get(name), checked.get(name)
        if a != b:
            lines.append(f"{name}: {margin_text(a) if a else 'absent'} planned, "
                         f"{margin_text(b) if b else 'absent'} checked")
    return lines


def margin_text(m: dict) -> str:
    """One domain's margins in words: ``keep-in 5 m, keep-outs 5 m`` (distinct values)."""
    outs = sorted(set(m.get("keep_out", [])))
    text = "no keep-outs" if not outs else "keep-outs " + "/".join(f"{v:g}" for v in outs) + " m"
    return f"keep-in {m.get('keep_in', 0):g} m, {text}"


def check(scenario: Scenario | dict | str | None, plan: Plan | dict | str, *,
          time_check: str | None = None, penalty: str | None = None, constraint_mode: str | None = None,
          tolerance: tuple[float, float] | None = None) -> Plan:
    """Re-evaluate any plan against a scenario.

    The plan's paths must match the scenario's platforms (same ids, starts and
    finishes); their waypoint counts may differ (plans made with ``waypoints="auto"``).
    The checks default to those the plan was made with, the execution envelope too
    (``tolerance=(delay_s, speed_pct)`` asks whether the plan holds another one; a plan
    that records none is checked as scheduled). The fences are the
    scenario's, with its fence margins (recorded in the result's ``fence_margins_m``;
    :func:`margin_changes` says where they differ from the plan's).

    Returns
    -------
    Plan, freshly evaluated (solver and history are carried over).
    """
    sc, plan, problem, x = plan_problem(scenario, plan, time_check=time_check, penalty=penalty,
                                        constraint_mode=constraint_mode, tolerance=tolerance)
    out = plan_of(_mission_of(sc, problem, x), solver=plan.solver, history=plan.history)
    _add_geographic(out, sc)
    return out


def held_envelope(scenario: Scenario | dict | str | None, plan: Plan | dict | str, *,
                  tolerance: tuple[float, float] | None = None):
    """The largest execution envelopes within ``tolerance`` (default: the plan's own) that
    a plan holds: ``((delay_s, speed_pct) at that delay, (delay_s, speed_pct) at that
    speed band)``, None when it fails as scheduled
    (:meth:`~swarmplan.mission.Checker.held_envelope`).  For a plan that fails its
    envelope: what it is safe for as it stands."""
    sc, plan, problem, x = plan_problem(scenario, plan, tolerance=tolerance)
    return Checker.of(problem).held_envelope(x)


def _mission_of(sc: Scenario, problem: Problem, x: np.ndarray) -> Mission:
    """The checked mission of a candidate, structural failures said first (as plan() does:
    no routes could fix these)."""
    mission = Checker.of(problem).mission(x)
    impossible = structural_failures(sc, _fixed_end_margin(problem.constraint_mode), problem.tolerance)
    return with_failures_first(mission, impossible) if impossible else mission


#: How far a number a plan file states may be from the check's before it is a
#: disagreement: seconds, metres, m/s (plus 1e-12 of the value: a plan file holds every
#: float exactly, and the check is deterministic).
STATED_TOL = 1e-6


def checked_mission(scenario: Scenario | dict | str | None, plan: Plan | dict | str, *,
                    time_check: str | None = None, constraint_mode: str | None = None) -> Mission:
    """A plan file checked against its scenario: the mission every output is made from.

    Nothing the file states beyond its ids and paths is trusted: departures, speeds,
    times, lengths and flown paths are recomputed, and what the file states otherwise is
    listed in :attr:`Mission.disagreements` (the first of them names the field, the
    file's value and the check's).  Callers that write what vehicles fly refuse a
    mission that is infeasible or disagrees (``swarmplan export``, ``report``), unless
    asked not to.

    Raises
    ------
    ScenarioError
        The plan does not fit the scenario (another platform set, ids, starts or
        finishes), or is malformed.
    """
    sc, plan, problem, x = plan_problem(scenario, plan, time_check=time_check, constraint_mode=constraint_mode)
    mission = _mission_of(sc, problem, x)
    return dataclasses.replace(mission, disagreements=tuple(stated_disagreements(plan, mission)),
                               planned_fence_margins_m=plan.fence_margins_m)


def stated_disagreements(plan: Plan, mission: Mission) -> list[str]:
    """Where a plan file's stated numbers differ from its checked mission, one line each.

    Compared: each platform's ``domain``, ``speed_mps``, ``departure_s``,
    ``travel_time_s``, ``arrival_s``, ``length_m``, ``altitude_m`` and ``flown_path`` (where stated; a
    minimal plan states only ids and paths), the plan's ``mission_time_s`` and ``att_s``,
    and a ``feasible`` flag that claims what the check does not find.  (Lon/lat paths
    are compared by :func:`swarmplan.io.geo.lonlat_disagreements`.)
    """
    out = []
    by_id = {str(p["id"]): p for p in plan.platforms}

    def differs(stated, checked) -> bool:
        return not (isinstance(stated, (int, float)) and abs(float(stated) - checked)
                    <= STATED_TOL + 1e-12 * abs(checked))

    for v in mission.vehicles:
        entry = by_id[v.id]
        where = f"plan.platforms[{v.id}]"
        if entry.get("domain") is not None and entry["domain"] != v.domain:
            out.append(f"{where}.domain: {entry['domain']!r} in the file, {v.domain!r} in the scenario")
        for key, checked, unit in (("speed_mps", v.speed_mps, "m/s"), ("departure_s", v.departure_s, "s"),
                                   ("travel_time_s", v.travel_time_s, "s"), ("arrival_s", v.arrival_s, "s"),
                                   ("length_m", v.length_m, "m"), ("altitude_m", v.altitude_m, "m")):
            stated = entry.get(key)
            if stated is not None and differs(stated, checked):
                out.append(f"{where}.{key}: {stated:.6g} {unit} in the file, {checked:.6g} {unit} as checked")
        flown = entry.get("flown_path")
        if flown is not None:
            flown = np.asarray(flown, dtype=float)
            held = np.asarray(two_or_more(v.flown_path))  # as plan_of writes it (a point: twice)
            if flown.shape != held.shape or not np.allclose(flown, held, rtol=0, atol=STATED_TOL):
                out.append(f"{where}.flown_path: differs from the flown path of its path, as checked")
    for key, checked in (("mission_time_s", mission.mission_time_s), ("att_s", mission.att_s)):
        stated = getattr(plan, key)
        if stated is not None and np.isfinite(stated) and differs(stated, checked):
            out.append(f"plan.{key}: {stated:.6g} s in the file, {checked:.6g} s as checked")
    if plan.feasible and not mission.feasible:
        out.append("plan.feasible: true in the file, but the plan is not feasible as checked")
    return out


def plan_altitudes(sc: Scenario, plan: Plan) -> list[float | None]:
    """The altitude layer a plan gives each aircraft of a layered domain (None for the
    other platforms), checked against the scenario.

    Raises
    ------
    ScenarioError
        An aircraft of a layered domain without ``altitude_m`` in the plan, at an altitude
        that is not one of its domain's layers, or at another than the one the scenario
        fixes for it.
    """
    by_id = {p["id"]: p.get("altitude_m") for p in plan.platforms}
    out = []
    for p in sc.platforms:
        dom = sc.domains[p.domain]
        if not dom.layered:
            out.append(None)
            continue
        where = f"plan.platforms[{p.id}].altitude_m"
        a = by_id[p.id]
        if a is None:
            raise ScenarioError(f"{where}: missing; {p.domain} flies at altitude_layers_m "
                                f"({layer_text(dom.altitude_layers_m)}), so the plan must say which")
        if a not in dom.altitude_layers_m:
            raise ScenarioError(f"{where}: {a:g} m is not one of {p.domain}'s altitude_layers_m "
                                f"({layer_text(dom.altitude_layers_m)})")
        if p.altitude_m is not None and a != p.altitude_m:
            raise ScenarioError(f"{where}: {a:g} m, but the scenario fixes {p.id} at {p.altitude_m:g} m")
        out.append(float(a))
    return out


def plan_holds(plan: Plan) -> np.ndarray:
    """Each platform's hold as the plan states it (seconds after the common arrival, 0
    where not stated), checked against the plan's ``arrival_window_s``: (n,) in the
    plan's order.

    Raises
    ------
    ScenarioError
        A hold longer than the plan's arrival window (or any hold without one).
    """
    window = float(plan.arrival_window_s or 0.0)
    holds = plan.holds
    for p, h in zip(plan.platforms, holds):
        if h > window:
            said = (f"the plan's arrival_window_s is {window:g} s" if window > 0 else
                    "the plan's arrival_window_s is 0" if plan.arrival_window_s is not None else
                    "the plan has no arrival_window_s")
            raise ScenarioError(f"plan.platforms[{p['id']}].hold_s: {h:g} s is longer than the arrival window "
                                f"({said}): a vehicle may arrive at most that long after the common arrival")
    return holds


def plan_problem(scenario: Scenario | dict | str | None, plan: Plan | dict | str, *,
                 time_check: str | None = None, penalty: str | None = None,
                 constraint_mode: str | None = None,
                 tolerance: tuple[float, float] | None = None) -> tuple[Scenario, Plan, Problem, np.ndarray]:
    """A plan's paths as a candidate of the problem that judges them (for :func:`check`
    and :mod:`swarmplan.robustness`).

    The plan's paths must match the scenario's platforms (same ids, starts and
    finishes); their waypoint counts may differ.  The checks default to the plan's.

    Returns
    -------
    scenario (with the plan's waypoint counts), the plan, the Problem (limits applied
    exactly, no clearance), the candidate vector (D,).
    """
    sc = load_scenario(scenario)
    if isinstance(plan, dict):
        plan = Plan.from_dict(plan)
    elif not isinstance(plan, Plan):
        plan = Plan.read(plan)
    by_id = {p["id"]: np.asarray(p["path"], dtype=float) for p in plan.platforms}
    extra = set(by_id) - {p.id for p in sc.platforms}
    if extra:
        first = next(p["id"] for p in plan.platforms if p["id"] in extra)  # in the plan's order
        raise ScenarioError(f"plan.platforms: unknown platform {first!r} for this scenario "
                            f"{sc.name!r} (give the plan's scenario with --scenario)")
    paths = []
    for p in sc.platforms:
        if p.id not in by_id:
            raise ScenarioError(f"plan.platforms: no path for platform {p.id!r}")
        path = by_id[p.id]
        for end, pt in (("start", path[0]), ("finish", path[-1])):
            if np.hypot(*(pt - np.asarray(getattr(p, end)))) > 1e-6:
                raise ScenarioError(f"plan.platforms[{p.id}].path: {end} {pt.tolist()} differs from the scenario's")
        paths.append(path)
    # A plan may carry other waypoint counts than the scenario (--waypoints auto): the
    # plan's paths are what is checked.
    counts = [len(path) - 2 for path in paths]
    if counts != [p.waypoints for p in sc.platforms]:
        sc = sc.model_copy(update={"platforms": [p.model_copy(update={"waypoints": c})
                                                 for p, c in zip(sc.platforms, counts)]})
    if sc.layered:
        sc = sc.with_altitudes(plan_altitudes(sc, plan))
    held = dict(zip((p["id"] for p in plan.platforms), plan_holds(plan)))
    holds = np.array([held[p.id] for p in sc.platforms])
    if (plan.arrival_window_s or 0.0) != sc.window_s:  # the window the plan was made for
        widened = (plan.arrival_window_s or 0.0) > sc.window_s
        sc = sc.model_copy(update={"arrival_window_s": plan.arrival_window_s or None})
        if widened:  # a forecast file was checked to cover the scenario's own window only
            check_cover(sc)
    time_check = time_check or plan.time_check
    if tolerance is None:  # the plan's own envelope, unless the check cannot see one
        tolerance = plan.envelope if time_check == "continuous" else (0.0, 0.0)
    try:
        tolerance = check_tolerance(tolerance)
    except ValueError as exc:
        raise ScenarioError(f"tolerance: {exc}") from None
    if time_check != "continuous" and tolerance != (0.0, 0.0):
        raise ScenarioError("tolerance: an execution envelope is checked in continuous time; "
                            "use the continuous time check, or tolerance 0,0")
    problem = Problem(sc, time_check=time_check, penalty=penalty or plan.penalty,
                      constraint_mode=constraint_mode or plan.constraint_mode, tolerance=tolerance)
    return sc, plan, problem, problem.encode(paths, holds if problem.window > 0.0 else None)
