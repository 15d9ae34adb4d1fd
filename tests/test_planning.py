"""Planning end to end: determinism, a short paper-lake plan, the CLI, Ctrl-C."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from typer.testing import CliRunner

import reference
import swarmplan
from builders import lake_plan
from swarmplan.cli import app
from swarmplan.plan import Plan
from swarmplan.problem import CONSTRAINTS

runner = CliRunner()


def _without_wall_time(plan: Plan) -> dict:
    d = plan.to_dict()
    d["solver"] = _no_clock(d["solver"])
    return d


def _no_clock(d: dict) -> dict:
    """``d`` without its wall times, nested ones (the refinement's, a fallback's) too."""
    return {k: _no_clock(v) if isinstance(v, dict) else v for k, v in d.items() if k != "wall_s"}


def test_same_seed_same_plan():
    a = swarmplan.plan(None, seed=7, generations=40)
    b = swarmplan.plan(None, seed=7, generations=40)
    assert json.dumps(_without_wall_time(a)) == json.dumps(_without_wall_time(b))


def test_different_seed_different_plan():
    a = swarmplan.plan(None, seed=7, generations=40)
    c = swarmplan.plan(None, seed=8, generations=40)
    assert a.solver["seed"] == 7 and c.solver["seed"] == 8
    assert any(not np.array_equal(p, q) for p, q in zip(a.paths, c.paths))


def test_rng_is_the_only_randomness():
    a = swarmplan.plan(None, rng=np.random.default_rng(3), generations=20)
    b = swarmplan.plan(None, rng=np.random.default_rng(3), generations=20)
    assert _without_wall_time(a)["platforms"] == _without_wall_time(b)["platforms"]


def test_short_paper_lake_plan_is_feasible(lake):
    plan = lake_plan("discrete")  # seed 1, 150 generations, discrete check, eq. 18 penalty
    assert plan.feasible and plan.failures == []
    assert plan.att_s < 700.0
    assert plan.fitness == pytest.approx(plan.att_s)  # no penalty term
    assert plan.solver["generations_run"] == 150 and not plan.solver["interrupted"]
    assert all(all(p["constraints"].values()) for p in plan.platforms)
    # eq. 14: everybody arrives at the same moment
    arrivals = [p["departure_s"] + p["travel_time_s"] for p in plan.platforms]
    assert arrivals == pytest.approx([plan.mission_time_s] * len(arrivals))
    assert min(p["departure_s"] for p in plan.platforms) == pytest.approx(0.0, abs=1e-9)
    # the independent reference agrees
    x = np.concatenate([np.asarray(p)[1:-1].ravel() for p in plan.paths])
    ref = reference.evaluate(lake, x, "discrete")
    assert ref.feasible and ref.att == pytest.approx(plan.att_s)
    # history: one entry per generation plus the initial population, ending feasible
    hist = plan.history
    assert len(hist["best_fitness"]) == 151 and hist["best_att"][-1] == pytest.approx(plan.att_s)
    assert hist["first_feasible_generation"] is not None


def test_check_agrees_with_the_plan(lake):
    plan = lake_plan("discrete")
    again = swarmplan.check(None, plan)
    assert again.feasible and again.att_s == pytest.approx(plan.att_s)
    assert [p["violations"] for p in again.platforms] == [p["violations"] for p in plan.platforms]
    # a round trip through JSON changes nothing
    assert swarmplan.check(lake, Plan.from_dict(json.loads(plan.to_json()))).to_dict()["platforms"] == \
        again.to_dict()["platforms"]


def test_continuous_check_of_the_discrete_plan(lake):
    # The continuous check sees between the samples: it can only be stricter.
    plan = lake_plan("discrete")
    cont = swarmplan.check(None, plan, time_check="continuous")
    for p, q in zip(plan.pairs, cont.pairs):
        assert q["min_distance_m"] <= p["min_distance_m"] + 1e-9
        assert q["max_distance_m"] >= p["max_distance_m"] - 1e-9


def test_cli_plan_then_check(tmp_path, lake):
    scenario = tmp_path / "lake.json"
    scenario.write_text(json.dumps(lake.to_dict()))
    out = tmp_path / "plan.json"
    r = runner.invoke(app, ["plan", str(scenario), "-o", str(out), "--seed", "1", "--algorithm", "sade", "--generations", "150",
                            "--time-check", "discrete", "--penalty", "paper", "--quiet"])
    assert r.exit_code == 0, r.output
    assert "FEASIBLE" in r.stdout and f"plan written to {out}" in r.stdout
    written = json.loads(out.read_text())
    assert written["feasible"] and written["time_check"] == "discrete"
    assert written["att_s"] == pytest.approx(lake_plan("discrete").att_s)
    for key in ("scenario", "feasible", "att_s", "fitness", "platforms", "solver", "history"):
        assert key in written
    for p in written["platforms"]:
        assert set(p["constraints"]) == set(CONSTRAINTS)
        for key in ("id", "domain", "path", "length_m", "travel_time_s", "departure_s", "arrival_s"):
            assert key in p
    r = runner.invoke(app, ["check", str(scenario), str(out)])
    assert r.exit_code == 0, r.output
    assert "FEASIBLE" in r.stdout


def test_impossible_scenario_is_infeasible_and_says_why(tmp_path, lake):
    d = lake.to_dict()
    d["communication_range_m"]["sea-sea"] = 10.0  # the USVs start kilometres apart
    scenario = tmp_path / "impossible.json"
    scenario.write_text(json.dumps(d))
    out = tmp_path / "plan.json"
    r = runner.invoke(app, ["plan", str(scenario), "-o", str(out), "--generations", "10", "--quiet"])
    assert r.exit_code == 1, r.output
    assert "NOT FEASIBLE" in r.stdout
    plan = Plan.read(out)
    assert not plan.feasible
    sea = {p.id for p in lake.platforms if p.domain == "sea"}
    links = [f for f in plan.failures if f["constraint"] == "communication"]
    assert {frozenset(f["platforms"]) for f in links} >= {frozenset((a, b)) for a in sea for b in sea if a < b}
    assert all(f["range_m"] == 10.0 and f["distance_m"] > 10.0 for f in links if set(f["platforms"]) <= sea)
    assert all(not p["constraints"]["communication"] for p in plan.platforms if p["id"] in sea)
    r = runner.invoke(app, ["check", str(scenario), str(out)])
    assert r.exit_code == 1


def test_ctrl_c_writes_the_best_plan_so_far(tmp_path):
    out = tmp_path / "plan.json"
    cmd = [sys.executable, "-m", "swarmplan.cli", "plan", "-o", str(out), "--generations", "1000000", "--quiet",
           "--no-early-stop"]  # a search that would run for hours
    for wait in (3.0, 10.0):  # a cold start (imports, numba cache) may need the longer wait
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            time.sleep(wait)
            proc.send_signal(signal.SIGINT)
            stdout, stderr = proc.communicate(timeout=60)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        # 130: interrupted before the search started, nothing written; -SIGINT: so early
        # (a loaded machine) that the command line's own imports were still running
        if proc.returncode not in (130, -signal.SIGINT):
            break
        assert not out.exists()
    assert proc.returncode in (0, 1), stderr
    assert "Traceback" not in stderr
    assert "interrupted" in stderr
    plan = Plan.read(out)
    assert plan.solver["interrupted"] is True and plan.solver["stopped"] == "interrupted"
    assert "evaluations (interrupted)" in stdout  # the summary says so too, not only stderr
    assert 0 < plan.solver["generations_run"] < 1000000
    # history: the initial population and every completed generation (generations_run also
    # counts the generation that Ctrl-C cut short)
    assert len(plan.history["best_fitness"]) - 1 in (plan.solver["generations_run"], plan.solver["generations_run"] - 1)
    assert proc.returncode == (0 if plan.feasible else 1)


@pytest.mark.parametrize("gap, feasible, text", [
    (100.005, True, None),
    (99.996, False, "start points 99.996 m apart, need >= 100.000 m apart; no routes can fix this "
                    "(everybody is at its start at t = 0, before anyone departs)"),
])
def test_plan_and_check_give_the_same_verdict_at_the_limit(tmp_path, gap, feasible, text):
    from builders import open_water, platform

    sc = swarmplan.load_scenario(open_water([
        platform("A", "sea", [0, 0], [1000, 0], waypoints=0, safety=50),
        platform("B", "sea", [0, gap], [1000, gap], waypoints=0, safety=50)]))
    made = swarmplan.plan(sc)
    made.write(tmp_path / "p.json")
    again = swarmplan.check(sc, tmp_path / "p.json")
    assert made.feasible is again.feasible is feasible
    if text:
        assert made.failures[0]["message"] == f"A-B: {text}" == again.failures[0]["message"]
