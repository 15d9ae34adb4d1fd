"""Planning options: validated once, the same refusal from the API and the CLI."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import swarmplan
from swarmplan.errors import ScenarioError
from swarmplan.options import PlanOptions

from builders import open_water, platform


@pytest.fixture(scope="module")
def tiny():
    return swarmplan.load_scenario(open_water([platform("S1", "sea", [0, 0], [1000, 0])]))


@pytest.mark.parametrize("given, message", [
    (dict(algorithm="sade", population=3), "population: must be >= 4 for SaDE"),
    (dict(generations=-1), "generations: Input should be greater than or equal to 0"),
    (dict(max_evaluations=0), "max_evaluations: Input should be greater than or equal to 1"),
    (dict(workers=0), "workers: Input should be greater than or equal to 1"),
    (dict(algorithm="cmaes"), "algorithm: unknown algorithm 'cmaes' (choose from auto, decompose, sade, lshade)"),
    (dict(algorithm="lshade", solver_options={"memroy": 5}), "solver_options.memroy: not an option of lshade"),
    (dict(algorithm="sade", solver_options={"memory": 5}), "solver_options.memory: not an option of sade"),
    (dict(algorithm="lshade", F0=0.5), "F0: a SaDE option; lshade adapts its own"),
    (dict(algorithm="lshade", solver_options={"min_population": 2}), "min_population: must be >= 4"),
    (dict(time_check="sampled"), "time_check: 'sampled' is not one of 'continuous' or 'discrete'"),
    (dict(seed=-1), "seed: Input should be greater than or equal to 0"),
    (dict(populaton=10), "populaton: is not a planning option"),
])
def test_bad_options_are_refused_by_the_api(tiny, given, message):
    with pytest.raises(ScenarioError) as exc:
        swarmplan.plan(tiny, **given)
    assert str(exc.value).startswith(message), str(exc.value)


@pytest.mark.parametrize("args, message", [
    (["--population", "3", "--algorithm", "sade"], "population: must be >= 4 for SaDE"),
    (["--workers", "0"], "workers: Input should be greater than or equal to 1"),
    (["--algorithm", "cmaes"], "algorithm: unknown algorithm 'cmaes'"),
    (["--max-evaluations", "0"], "max_evaluations: Input should be greater than or equal to 1"),
])
def test_bad_options_are_refused_by_the_cli_the_same_way(tmp_path, args, message):
    out = tmp_path / "plan.json"
    run = subprocess.run([sys.executable, "-m", "swarmplan.cli", "plan", "-q", "-o", str(out), *args],
                         capture_output=True, text=True)
    assert run.returncode == 2
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], run.stderr
    assert not out.exists()


def test_budget_is_counted_in_evaluations(tiny):
    p = swarmplan.plan(tiny, algorithm="lshade", max_evaluations=500)
    assert p.solver["evaluations"] == 500 == p.solver["max_evaluations"]
    assert p.history["nfev"][-1] == 500
    q = swarmplan.plan(tiny, algorithm="sade", population=10, generations=4)
    assert q.solver["evaluations"] == 50 and q.history["nfev"] == [10, 20, 30, 40, 50]


def test_a_plan_made_with_rng_claims_no_seed(tiny):
    with_rng = swarmplan.plan(tiny, rng=np.random.default_rng(7), max_evaluations=200)
    assert with_rng.solver["seed"] is None
    assert swarmplan.plan(tiny, seed=7, max_evaluations=200).solver["seed"] == 7


def test_options_object_and_keywords_combine(tiny):
    base = PlanOptions.of(algorithm="sade", population=8, generations=2)
    p = swarmplan.plan(tiny, base, generations=3)
    assert p.solver["algorithm"] == "sade" and p.solver["generations"] == 3 and p.solver["population"] == 8


def test_paper_switch_is_the_papers_method_and_refuses_other_settings():
    lake = swarmplan.load_scenario(None)
    opts = PlanOptions.of(paper=True).resolve(lake)
    assert (opts.algorithm, opts.time_check, opts.penalty, opts.seeding) == ("sade", "discrete", "paper", False)
    assert (opts.solver.population, opts.solver.generations, opts.solver.F0, opts.solver.CR) == (200, 500, 0.3, 0.1)
    with pytest.raises(ScenarioError, match="algorithm: --paper runs the paper's method with algorithm='sade'"):
        PlanOptions.of(paper=True, algorithm="lshade")
    # The paper's own values given as a study file gives them (a list) are its values ...
    assert PlanOptions.of(paper=True, tolerance=[0, 0]).tolerance == (0.0, 0.0)
    assert PlanOptions.of(paper=True, tolerance={"delay_s": 0, "speed_pct": 0}).tolerance == (0.0, 0.0)
    # ... and another value in the options passed in is refused, as given by keyword (it was
    # silently replaced by the paper's 200).
    with pytest.raises(ScenarioError, match="population: --paper runs the paper's method with population=200"):
        PlanOptions.of(PlanOptions(population=50), paper=True)


@pytest.mark.parametrize("given, message", [
    (dict(arrival_window_s=True), "arrival_window_s: must be a number, not true"),
    (dict(workers=True), "workers: must be a number, not true"),
    (dict(max_evaluations=False), "max_evaluations: must be a number, not false"),
    (dict(F0=5.0), "F0: Input should be less than or equal to 2"),
    (dict(penalty_M=1e300), "penalty_M: Input should be less than or equal to 1000000000000"),
])
def test_planning_options_refuse_what_the_scenario_refuses(given, message):
    with pytest.raises(ScenarioError) as err:
        PlanOptions.of(**given)
    assert str(err.value) == message


def test_sade_without_a_penalty_uses_the_papers_and_the_default_solver_is_the_best():
    lake = swarmplan.load_scenario(None)
    assert PlanOptions.of(algorithm="sade").resolve(lake).penalty == "paper"
    assert PlanOptions.of(algorithm="sade", penalty="feasibility").resolve(lake).penalty == "feasibility"
    default = PlanOptions.of().resolve(lake)
    assert (default.algorithm, default.penalty) == ("lshade", "feasibility")  # the built-in example too


@pytest.mark.parametrize("given, message", [
    (dict(algorithm="sade", population=200, max_evaluations=50), "max_evaluations: must be >= the population (200)"),
    (dict(algorithm="sade", generations=5, max_evaluations=5000), "max_evaluations: give it or generations"),
    (dict(algorithm="lshade", population=50, max_evaluations=5000), "max_evaluations: give it or population"),
    (dict(algorithm="decompose", penalty="paper"), "penalty: decompose repairs graded violations"),
])
def test_budgets_and_penalties_that_would_be_ignored_are_refused(tiny, given, message):
    with pytest.raises(ScenarioError) as exc:
        swarmplan.plan(tiny, **given)
    assert str(exc.value).startswith(message), str(exc.value)


def test_a_vehicle_that_does_not_move_is_measured_in_flyable_mode():
    # start = finish and no waypoint: a one-point flown path must not read its neighbour's points
    sc = swarmplan.load_scenario(open_water([platform("S1", "sea", [0, 0], [3000, 0]),
                                             platform("S2", "sea", [1500, 60], [1500, 60], waypoints=0)]))
    from swarmplan.plan import build_plan
    from swarmplan.problem import Problem

    for mode in ("polyline", "flyable"):
        problem = Problem(sc, constraint_mode=mode)
        p = build_plan(problem, problem.encode([np.array([[0, 0], [1500, 0], [3000, 0]]), np.array([[1500, 60]] * 2)]))
        assert p.pairs[0]["min_distance_m"] == pytest.approx(60.0, abs=0.5) and not p.feasible, mode
        assert [f["constraint"] for f in p.failures] == ["collision"]
