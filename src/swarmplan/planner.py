"""Planning and checking: scenario in, verified plan out.

This is the glue between the scenario, the problem, a solver and the plan; the
command line and the Python API both call :func:`plan` and :func:`check`.
"""

from __future__ import annotations

import contextlib
import signal
import threading
import time
from typing import Callable

import numpy as np

from .bound import lower_bound
from .errors import ScenarioError
from .plan import Plan, build_plan
from .problem import Problem, effective_clearance
from .io.loader import load_scenario
from .scenario import Scenario
from .seeding import auto_waypoints, seed_paths, seed_population
from .solvers import Progress, make_solver


#: Share of the initial population built from the shortest paths.  Measured on the paper
#: lake (8 seeds): 10 % reaches SaDE's final median ATT after ~8,300 evaluations, 25 %
#: ~8,000 (NP_init 60) ... 75 % ~1,050 and 100 % ~750, same final ATT; on the archipelago
#: 75 % and 100 % both work.  The rest stays random, to keep other routes in reach.
SEED_FRACTION = 0.75


CLEARANCE_M = 0.01
"""Metres of slack the planner keeps from every limit (fences, turning radius, separation,
link range): its plans pass an exact check with room to spare, whatever the rounding of
the checker.  :func:`check` applies the limits exactly."""


def plan(scenario: Scenario | dict | str | None = None, *, seed: int | None = 1,
         rng: np.random.Generator | None = None, algorithm: str | None = None,
         population: int | None = None, generations: int | None = None,
         F0: float | None = None, CR: float | None = None, penalty_M: float | None = None,
         time_check: str = "continuous", penalty: str = "feasibility", constraint_mode: str = "polyline",
         waypoints: str | None = None, seeding: bool | None = None, workers: int | None = None,
         progress: Callable[[dict], None] | None = None) -> Plan:
    """Plan routes and departures for every platform of a scenario.

    Parameters
    ----------
    scenario : Scenario, dict, path or None (the built-in paper lake)
    seed : int, used when ``rng`` is not given
    rng : numpy Generator, the only source of randomness
    algorithm, population, generations, F0, CR, penalty_M : override the scenario's
        ``solver`` block
    time_check : "continuous" (exact) or "discrete" (the seed's samples every dT)
    penalty : "feasibility" (graded violations, feasibility rules) or "paper" (eq. 18)
    constraint_mode : "polyline" (the paper: corners) or "flyable" (the flown turn arcs
        are what the constraints check)
    waypoints : None (the scenario's n_i) or "auto" (n_i from the bends of each
        platform's shortest path, see :func:`swarmplan.seeding.auto_waypoints`)
    seeding : start most of the population from the shortest paths; ``None`` means
        yes, except for the paper's ``sade`` (which starts at random, as in the paper)
    workers : threads evaluating the population (default 1); plans do not depend on
        it.  Worth it for large populations on an idle machine: a busy core stalls the
        others at every generation
    progress : called after each generation with a dict (generation, generations,
        best_fitness, best_att, feasible_fraction, nfev, done = share of the budget used)

    Returns
    -------
    Plan, with ``feasible`` true only when every constraint of every platform holds.
    Ctrl-C stops the search; the plan then holds the best candidate so far and
    ``solver["interrupted"]`` is true.
    """
    sc = load_scenario(scenario)
    if waypoints not in (None, "auto"):
        raise ScenarioError(f"waypoints: must be 'auto' or omitted, not {waypoints!r}")
    cfg = sc.solver
    name = algorithm or cfg.algorithm
    seeding = name != "sade" if seeding is None else seeding
    paths = seed_paths(sc) if seeding or waypoints == "auto" else None
    if waypoints == "auto":
        sc = auto_waypoints(sc, paths=paths)
    gens = cfg.generations if generations is None else generations
    pop = cfg.population if population is None else population
    workers = workers or 1
    problem = Problem(sc, time_check=time_check, penalty=penalty, penalty_M=penalty_M,
                      clearance_m=effective_clearance(sc, CLEARANCE_M), constraint_mode=constraint_mode,
                      workers=workers)
    try:
        solver = make_solver(name, population=pop, generations=gens, F0=F0 if F0 is not None else cfg.F0,
                             CR=CR if CR is not None else cfg.CR)
    except ValueError as exc:
        raise ScenarioError(f"solver.algorithm: {exc}") from None
    rng = rng if rng is not None else np.random.default_rng(seed)
    x0 = None
    if seeding and problem.dim:
        n0 = solver.initial_size(problem.dim) if hasattr(solver, "initial_size") else pop
        x0 = seed_population(problem, max(1, round(SEED_FRACTION * n0)), rng, paths=paths)

    history = {"best_fitness": [], "best_att": [], "feasible_fraction": [], "first_feasible_generation": None,
               "nfev": []}

    def func(X):
        ev = problem.evaluate(X)
        return ev.f, ev.cv, np.column_stack([ev.fitness, ev.att, ev.feasible])

    def callback(state: Progress) -> bool:
        fitness, att, feas = state.aux[:, 0], state.aux[:, 1], state.aux[:, 2] > 0
        best_att = float(att[feas].min()) if feas.any() else None
        history["best_fitness"].append(float(fitness[state.best]))
        history["best_att"].append(best_att)
        history["feasible_fraction"].append(float(feas.mean()))
        history["nfev"].append(int(state.nfev))
        if feas.any() and history["first_feasible_generation"] is None:
            history["first_feasible_generation"] = state.generation
        if progress is not None:
            progress({"generation": state.generation, "generations": gens, "nfev": state.nfev,
                      "best_fitness": history["best_fitness"][-1], "best_att": best_att,
                      "feasible_fraction": history["feasible_fraction"][-1],
                      # Share of the evaluation budget used: solvers differ in generation sizes.
                      "done": min(1.0, state.nfev / (pop * (gens + 1)))})
        return stop.is_set()

    t0 = time.perf_counter()
    with _stop_on_sigint() as stop:
        result = solver.solve(func, problem.lower, problem.upper, rng, callback=callback, x0=x0)
    wall = time.perf_counter() - t0
    info = {"algorithm": name, "population": pop, "generations": gens, "seed": seed,
            "evaluations": result.nfev, "generations_run": result.nit, "wall_s": wall,
            "interrupted": result.interrupted or stop.is_set(), "message": result.message, "seeded": bool(seeding)}
    info.update({k: v for k, v in vars(solver).items() if k in ("F0", "CR")})
    info["penalty_M"] = problem.M
    info["clearance_m"] = problem.clearance
    info["workers"] = workers
    info.update(result.extra)  # e.g. L-SHADE's initial and final population sizes
    if stop.is_set():
        info["message"] = f"interrupted by Ctrl-C after {result.nit} generations"
    if waypoints == "auto":
        info["waypoints"] = {p.id: p.waypoints for p in sc.platforms}
    out = build_plan(problem, result.x, solver=info, history=history)
    if sc.geo:
        from .io.geo import add_lonlat  # pyproj only for geographic scenarios

        add_lonlat(out, sc.geo)
    out.bound = lower_bound(sc).report(out.att_s)
    return out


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


def check(scenario: Scenario | dict | str | None, plan: Plan | dict | str, *,
          time_check: str | None = None, penalty: str | None = None, constraint_mode: str | None = None) -> Plan:
    """Re-evaluate any plan against a scenario.

    The plan's paths must match the scenario's platforms (same ids, starts and
    finishes); their waypoint counts may differ (plans made with ``waypoints="auto"``).
    The checks default to those the plan was made with.

    Returns
    -------
    Plan, freshly evaluated (solver and history are carried over).
    """
    sc = load_scenario(scenario)
    if isinstance(plan, dict):
        plan = Plan.from_dict(plan)
    elif not isinstance(plan, Plan):
        plan = Plan.read(plan)
    by_id = {p["id"]: np.asarray(p["path"], dtype=float) for p in plan.platforms}
    extra = set(by_id) - {p.id for p in sc.platforms}
    if extra:
        raise ScenarioError(f"plan.platforms: unknown platform {sorted(extra)[0]!r} for this scenario")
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
    problem = Problem(sc, time_check=time_check or plan.time_check, penalty=penalty or plan.penalty,
                      constraint_mode=constraint_mode or plan.constraint_mode)
    out = build_plan(problem, problem.encode(paths), solver=plan.solver, history=plan.history)
    if sc.geo:
        from .io.geo import add_lonlat  # pyproj only for geographic scenarios

        add_lonlat(out, sc.geo)
    return out
