"""A plan knows the scenario it was made for; report and export use it and refuse others."""

from __future__ import annotations

import json

import pytest

import swarmplan
from swarmplan.errors import ScenarioError
from swarmplan.io.loader import scenario_for_plan

from builders import minimal


def _write(path, d):
    path.write_text(json.dumps(d))
    return path


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    """A small scenario file and a plan of it (short budget: feasibility does not matter)."""
    root = tmp_path_factory.mktemp("src")
    sc_file = _write(root / "small.json", minimal())
    plan = swarmplan.plan(str(sc_file), max_evaluations=300)
    plan_file = plan.write(root / "plan.json")
    return sc_file, plan_file, plan


def test_the_plan_records_name_path_and_hash(made):
    sc_file, _, plan = made
    sc = swarmplan.load_scenario(sc_file)
    assert plan.source == {"name": sc.name, "path": str(sc_file.absolute()), "builtin": False,
                           "sha256": sc.content_hash()}
    assert plan.source["sha256"].startswith("sha256:") and len(plan.source["sha256"]) == 7 + 64
    builtin = swarmplan.plan(None, max_evaluations=300).source
    assert builtin["builtin"] and builtin["path"] is None and builtin["name"] == "paper-lake"


def test_the_hash_is_the_problem_not_its_wording():
    base = swarmplan.load_scenario(minimal())
    h = base.content_hash()
    renamed = minimal()
    renamed.update(name="other", description="words")
    renamed.setdefault("solver", {})["algorithm"] = "sade"
    renamed["platforms"][0]["waypoints"] = renamed["platforms"][0]["waypoints"] + 2
    assert swarmplan.load_scenario(renamed).content_hash() == h
    faster = minimal()
    faster["platforms"][0]["speed_mps"] *= 1.01
    assert swarmplan.load_scenario(faster).content_hash() != h


def test_report_and_export_use_the_plans_own_scenario(cli, made, tmp_path):
    _, plan_file, _ = made
    res = cli("report", plan_file, "-o", tmp_path / "r")
    assert res.returncode == 0, res.stderr
    res = cli("export", plan_file, "--format", "csv", "-o", tmp_path / "e")
    assert res.returncode == 0, res.stderr
    ids = [line.split(",")[0] for line in (tmp_path / "e" / "schedule.csv").read_text().splitlines()[1:]]
    assert ids == [p["id"] for p in minimal()["platforms"]]


@pytest.mark.parametrize("command", ["report", "export"])
def test_another_scenario_is_refused_before_anything_is_written(cli, made, tmp_path, command):
    _, plan_file, _ = made
    res = cli(command, plan_file, "--scenario", _write(tmp_path / "x.json", {**minimal(), "time_step_s": 2.5}),
              "-o", tmp_path / "out")
    assert res.returncode == 2
    line, = res.stderr.strip().splitlines()
    assert "--scenario" in line and "not the scenario this plan was made for" in line
    assert not (tmp_path / "out").exists()
    res = cli(command, plan_file, "-o", tmp_path / "out")  # without --scenario: the plan's own
    assert res.returncode == 0, res.stderr


def test_a_changed_scenario_file_is_refused(made, tmp_path):
    sc_file, _, plan = made
    moved = _write(tmp_path / "small.json", minimal())
    source = {**plan.source, "path": str(moved)}
    assert scenario_for_plan(source, None)[0].content_hash() == plan.source["sha256"]
    changed = minimal()
    changed["platforms"][1]["safety_radius_m"] = changed["platforms"][1].get("safety_radius_m", 10) + 1
    _write(moved, changed)
    with pytest.raises(ScenarioError, match="has changed since this plan was made"):
        scenario_for_plan(source, None)
    moved.unlink()
    with pytest.raises(ScenarioError, match="no longer there"):
        scenario_for_plan(source, None)


def test_a_linked_scenario_is_found_again_where_it_was_read(tmp_path):
    # A scenario read through a link names its files from the link's folder; the plan recorded
    # the link's target, so every later command looked for them beside the target.
    from pathlib import Path

    example = Path(__file__).resolve().parents[1] / "examples" / "qgc_fence"
    here, there = tmp_path / "here", tmp_path / "there"
    here.mkdir(), there.mkdir()
    (here / "fence.plan").write_bytes((example / "fence.plan").read_bytes())
    (there / "scenario.json").write_text((example / "scenario.json").read_text())
    (here / "scenario.json").symlink_to(there / "scenario.json")
    plan = swarmplan.plan(str(here / "scenario.json"), max_evaluations=300)
    assert plan.source["path"] == str(here / "scenario.json")
    again, note = scenario_for_plan(plan.source, None)
    assert again.content_hash() == plan.source["sha256"] and note is None


def test_old_plans_without_a_record_fall_back_to_the_builtin_with_a_note():
    sc, note = scenario_for_plan(None, None)
    assert sc.name == "paper-lake" and "does not record its scenario" in note


def test_check_says_when_the_scenario_is_not_the_plans(cli, made, tmp_path):
    _, plan_file, _ = made
    other = minimal()
    other["platforms"][0]["speed_mps"] *= 1.5
    res = cli("check", _write(tmp_path / "o.json", other), plan_file)
    assert res.returncode in (0, 1) and "made for a different scenario" in res.stderr
    res = cli("check", made[0], plan_file)
    assert "different scenario" not in res.stderr
