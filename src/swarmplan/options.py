"""Planning options: one validated object for :func:`swarmplan.plan` and the command line.

:class:`PlanOptions` holds what the caller asked for (``None`` = not said); its
:meth:`~PlanOptions.resolve` combines it with the scenario's ``solver`` block and
returns :class:`Resolved`, where every choice is concrete and the solver is built.
Every refusal is a :class:`~swarmplan.errors.ScenarioError` naming the option, for the
API and the CLI alike (exit 2).

The budget is counted in evaluations (``max_evaluations``), the quantity all solvers
share.  ``population`` and ``generations`` are SaDE's (and the paper's) way to state it:
``population * (generations + 1)`` evaluations.  It is a cap: a joint search stops
earlier once it has converged (``early_stop``, ``patience``; see
:class:`~swarmplan.solvers.base.Convergence`), except with ``--paper``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from .errors import ScenarioError
from .scenario import (ARRIVAL_WINDOW_MAX, DEFAULT_TOLERANCE, F0_MAX, GENERATIONS_MAX, PENALTY_MAX, POPULATION_MAX,
                       Scenario, check_tolerance)
from .solvers import SOLVERS, Convergence, Solver
from .validation import not_bool

TimeCheck = Literal["continuous", "discrete"]
Penalty = Literal["feasibility", "paper"]
ConstraintMode = Literal["polyline", "flyable"]

#: Options of each solver that ``solver_options`` may set (the rest come from the
#: common options: budget, population, F0, CR).
SOLVER_OPTIONS = {
    "sade": (),
    "decompose": ("init_population", "pop_per_dim", "min_init", "max_init", "min_population", "memory",
                  "p_best", "archive_rate"),
    "lshade": ("init_population", "pop_per_dim", "min_init", "max_init", "min_population", "memory",
               "p_best", "archive_rate"),
}


#: The paper's method exactly: SaDE from random candidates, samples every time step,
#: eq. 18 penalty, NP = 200, Gm = 500, F0 = 0.3, CR = 0.1, M = 1000.
#: Its Step 5 ends the search at Gm: no early stop.
#: It plans the schedule as it stands: no execution envelope, everybody arriving together.
PAPER = {"algorithm": "sade", "time_check": "discrete", "penalty": "paper", "population": 200,
         "generations": 500, "F0": 0.3, "CR": 0.1, "penalty_M": 1000.0, "seeding": False, "early_stop": False,
         "tolerance": (0.0, 0.0), "arrival_window_s": 0.0}

#: Early stop of a joint search: converged once the best feasible ATT improved by less
#: than :data:`CONVERGENCE_TOL` (relative) over the last ``patience`` evaluations,
#: counted from the first feasible plan on.  The default window is
#: :data:`PATIENCE_GENERATIONS` times the solver's initial population (a window in
#: generations suits SaDE's fixed population and L-SHADE's shrinking one alike; see
#: ``benchmarks/results/latency.md`` for how it was chosen).
CONVERGENCE_TOL = 1e-3
PATIENCE_GENERATIONS = 100

#: L-SHADE's population for a joint search, unless ``solver_options`` say otherwise:
#: ``NP_init = clip(pop_per_dim * D, min_init, max_init)``.  Smaller than the class
#: defaults (which decomposition's repairs keep): with the early stop, a small
#: population that converges soon is both faster and as good (measured in
#: ``benchmarks/results/latency.md``).
JOINT_LSHADE = {"pop_per_dim": 1.0, "min_init": 20}

#: Search strategies: the solvers run jointly over every waypoint, ``decompose`` repairs
#: conflicts group by group (:mod:`swarmplan.decompose`, L-SHADE on each group), and
#: ``auto`` picks by swarm size (:data:`JOINT_MAX_VEHICLES`).
ALGORITHMS = ("auto", "decompose", *SOLVERS)

#: ``auto`` searches jointly up to this many vehicles (measured: joint L-SHADE plans the
#: examples of up to 16 vehicles feasibly, and at most 0.5 % above the bound) and
#: decomposes larger swarms.
JOINT_MAX_VEHICLES = 16

#: Default evaluation cap of ``decompose`` per vehicle (when no budget is stated).  The
#: 256-vehicle strait (tolerance 0,0) first becomes feasible after about 700,000
#: evaluations for seed 1 (2,700 per vehicle) and 1,170,000 for seed 2 (4,600); a search
#: that is done stops before the cap, one left with given-up conflicts only as well.
DECOMPOSE_EVALS_PER_VEHICLE = 6_000


class PlanOptions(BaseModel):
    """What a planning run may be told; ``None`` leaves the choice to the scenario or default.

    Attributes
    ----------
    seed : random seed, used when no ``rng`` is given (>= 0)
    algorithm : one of :data:`swarmplan.solvers.SOLVERS`; default the scenario's
    population, generations : SaDE's NP and Gm; for other solvers they only state
        the budget ``population * (generations + 1)``
    max_evaluations : the budget in evaluations (overrides population x generations)
    F0, CR : SaDE's mutation factor and crossover rate
    penalty_M : the paper's M (eq. 18)
    time_check, constraint_mode : see :class:`swarmplan.problem.Problem`
    penalty : "feasibility" (graded violations) or "paper" (eq. 18); default the
        paper's for SaDE (the paper's method), graded violations otherwise
    waypoints : ``"auto"`` chooses each n_i from the shortest path's bends
    seeding : start from the shortest paths (default: yes, except SaDE as in the paper)
    early_stop : stop a joint search once converged (default yes; ``--paper``: no)
    patience : the convergence window in evaluations (default
        :data:`PATIENCE_GENERATIONS` x the initial population)
    workers : threads evaluating a population (>= 1; plans do not depend on it)
    solver_options : further options of the chosen solver (see :data:`SOLVER_OPTIONS`)
    tolerance : (delay_s, speed_pct), the execution envelope every pair check must hold
        for (see :class:`swarmplan.scenario.Tolerance`); default the scenario's
        ``tolerance`` block, else :data:`~swarmplan.scenario.DEFAULT_TOLERANCE` with the
        continuous check and none with the discrete one; (0, 0) plans the schedule as
        it stands (the knife-edge optimum)
    arrival_window_s : seconds by which arrivals may spread (each vehicle's hold, a
        decision of the plan; see ``Scenario.arrival_window_s``); default the scenario's,
        0 (everybody arrives together) with ``paper``
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    seed: int | None = Field(1, ge=0)
    algorithm: str | None = None
    population: int | None = Field(None, ge=1, le=POPULATION_MAX)
    generations: int | None = Field(None, ge=0, le=GENERATIONS_MAX)
    max_evaluations: int | None = Field(None, ge=1)
    F0: float | None = Field(None, gt=0, le=F0_MAX, allow_inf_nan=False)
    CR: float | None = Field(None, ge=0, le=1)
    penalty_M: float | None = Field(None, gt=0, le=PENALTY_MAX, allow_inf_nan=False)
    time_check: TimeCheck = "continuous"
    penalty: Penalty | None = None
    constraint_mode: ConstraintMode = "polyline"
    waypoints: Literal["auto"] | None = None
    seeding: bool | None = None
    early_stop: bool | None = None
    patience: int | None = Field(None, ge=1)
    workers: int = Field(1, ge=1)
    solver_options: dict[str, Any] = Field(default_factory=dict)
    tolerance: tuple[float, float] | None = None
    arrival_window_s: float | None = Field(None, ge=0, le=ARRIVAL_WINDOW_MAX, allow_inf_nan=False)

    @field_validator("seed", "population", "generations", "max_evaluations", "F0", "CR", "penalty_M", "patience",
                     "workers", "arrival_window_s", mode="before")
    @classmethod
    def _number(cls, v):
        return not_bool(v)  # true would be 1: a 1 s window, one worker

    @field_validator("tolerance", mode="before")
    @classmethod
    def _tolerance(cls, v):
        return None if v is None else check_tolerance(v)

    @classmethod
    def of(cls, options: "PlanOptions | None" = None, *, paper: bool = False, **given) -> "PlanOptions":
        """Validate keyword options (``None`` values mean "not given") on top of ``options``.

        ``paper=True`` is the paper's method exactly (:data:`PAPER`); an option given
        with another value than the paper's is refused.
        """
        given = {k: v for k, v in given.items() if v is not None}
        base = options.model_dump(exclude_unset=True) if options is not None else {}
        if paper:
            asked = {**base, **given}  # an option given either way must be the paper's
            for key, value in PAPER.items():
                mine = asked.get(key)
                if key == "tolerance" and mine is not None:
                    try:  # a list or a {delay_s, speed_pct} block alike (a bad one: refused below)
                        mine = check_tolerance(mine)
                    except ValueError:
                        mine = None
                if mine is not None and mine != value:
                    raise ScenarioError(f"{key}: --paper runs the paper's method with {key}={value!r}; "
                                        f"drop one of them")
            given = {**given, **PAPER}
        try:
            return cls.model_validate({**base, **given})
        except ValidationError as err:
            e = err.errors(include_url=False)[0]
            where = ".".join(str(p) for p in e["loc"])
            msg = e["msg"].removeprefix("Value error, ")
            if e["type"] == "extra_forbidden":
                msg = "is not a planning option"
            elif e["type"] == "literal_error":
                msg = f"{e['input']!r} is not one of {e['ctx']['expected']}"
            raise ScenarioError(f"{where}: {msg}") from None

    def resolve(self, scenario: Scenario) -> "Resolved":
        """Concrete choices for ``scenario``: its ``solver`` block fills what was not given."""
        cfg = scenario.solver
        if self.time_check == "discrete":  # before any work (Problem checks it again)
            scenario.check_time_steps()
        asked = self.algorithm or cfg.algorithm
        if asked not in ALGORITHMS:
            raise ScenarioError(f"algorithm: unknown algorithm {asked!r} (choose from {', '.join(ALGORITHMS)})")
        name = asked
        if asked == "auto":
            name = "lshade" if len(scenario.platforms) <= JOINT_MAX_VEHICLES else "decompose"
        population = cfg.population if self.population is None else self.population
        generations = cfg.generations if self.generations is None else self.generations
        if name != "sade" and self.max_evaluations is not None and (
                self.population is not None or self.generations is not None):
            raise ScenarioError("max_evaluations: give it or population and generations, not both "
                                f"({name} only uses them to state the budget)")
        budget = self.max_evaluations or population * (generations + 1)
        stated = (self.max_evaluations, self.population, self.generations) != (None, None, None) or \
            bool({"population", "generations"} & cfg.model_fields_set)
        if name == "decompose" and not stated:
            # Repairs are cheap and the search stops once no conflict is left and the
            # longest routes are polished: the default cap grows with the swarm.
            budget = max(budget, DECOMPOSE_EVALS_PER_VEHICLE * len(scenario.platforms))
        unknown = sorted(set(self.solver_options) - set(SOLVER_OPTIONS[name]))
        if unknown:
            allowed = ", ".join(SOLVER_OPTIONS[name]) or "none"
            raise ScenarioError(f"solver_options.{unknown[0]}: not an option of {name} (its options: {allowed})")
        if name != "sade" and (self.F0 is not None or self.CR is not None):
            raise ScenarioError(f"{'F0' if self.F0 is not None else 'CR'}: a SaDE option; {name} adapts its own")
        try:
            if name == "sade":
                if self.max_evaluations is not None:  # the budget in SaDE's terms
                    if self.generations is not None:
                        raise ScenarioError("max_evaluations: give it or generations, not both "
                                            "(SaDE's budget is population x (generations + 1))")
                    if self.max_evaluations < population:
                        raise ScenarioError(f"max_evaluations: must be >= the population ({population}) for "
                                            f"SaDE, not {self.max_evaluations}")
                    generations = self.max_evaluations // population - 1
                solver = SOLVERS[name](population=population, generations=generations,
                                       F0=cfg.F0 if self.F0 is None else self.F0,
                                       CR=cfg.CR if self.CR is None else self.CR)
            else:
                joint = JOINT_LSHADE if name == "lshade" else {}
                solver = SOLVERS["lshade"](max_evaluations=budget, **{**joint, **self.solver_options})
        except (TypeError, ValueError) as exc:
            raise ScenarioError(str(exc) if ":" in str(exc) else f"solver: {exc}") from None
        if name == "decompose" and self.penalty == "paper":
            raise ScenarioError("penalty: decompose repairs graded violations; the paper's eq. 18 penalty "
                                "goes with a joint solver (algorithm sade or lshade)")
        if name == "decompose" and self.seeding is False:
            raise ScenarioError("seeding: decompose starts from the shortest paths; it cannot be turned off")
        if self.patience is not None and self.early_stop is False:
            raise ScenarioError("patience: early stopping is off (early_stop=False, --no-early-stop or --paper); "
                                "drop one of them")
        if name == "decompose" and (self.patience is not None or self.early_stop is not None):
            key = "patience" if self.patience is not None else "early_stop"
            raise ScenarioError(f"{key}: decompose stops each repair by its own rule; it applies to the joint "
                                f"solvers (sade, lshade)")
        return Resolved(
            options=self, algorithm=name, asked=asked, solver=solver, tolerance=self._envelope(scenario),
            seeding=(name != "sade") if self.seeding is None else self.seeding,
            penalty=self.penalty or ("paper" if name == "sade" else "feasibility"),
            penalty_M=cfg.penalty_M if self.penalty_M is None else self.penalty_M,
            early_stop=name != "decompose" and self.early_stop is not False,
        )

    def _envelope(self, scenario: Scenario) -> tuple[float, float]:
        """The execution envelope to plan for: the option, the scenario's, or the default
        (none with the discrete check, which cannot check one)."""
        if self.tolerance is not None:
            chosen, source = self.tolerance, "tolerance"
        elif scenario.tolerance is not None:
            chosen, source = scenario.tolerance.pair(), "scenario tolerance"
        else:
            return DEFAULT_TOLERANCE if self.time_check == "continuous" else (0.0, 0.0)
        if self.time_check != "continuous" and chosen != (0.0, 0.0):
            raise ScenarioError(f"{source}: an execution envelope is checked in continuous time; "
                                f"use time_check continuous, or tolerance 0,0 with the discrete check")
        return chosen


@dataclass(frozen=True)
class Resolved:
    """Options with every choice made (see :meth:`PlanOptions.resolve`)."""

    options: PlanOptions
    algorithm: str  # what runs: a solver's name or "decompose"
    asked: str  # what was asked for ("auto" or one of the above)
    solver: Solver  # the joint solver, or the one "decompose" repairs with (its budget: the cap)
    seeding: bool
    penalty: str
    penalty_M: float
    early_stop: bool  # the joint search stops once converged (see :meth:`convergence`)
    tolerance: tuple[float, float]  # the execution envelope (delay_s, speed_pct) planned for

    def convergence(self, dim: int) -> "Convergence | None":
        """The stop rule for a joint search over ``dim`` genes (None: run the whole budget)."""
        if not self.early_stop:
            return None
        window = self.options.patience or PATIENCE_GENERATIONS * self.solver.initial_size(dim)
        return Convergence(window=window, tol=CONVERGENCE_TOL)

    def __getattr__(self, name):  # the caller's options read through: time_check, workers...
        return getattr(self.options, name)
