"""``swarmplan check`` on bad input, ``import-qgc`` end to end, ``--version`` and ``-h``,
and ``swarmplan.plan`` as both the module and the planning function."""

from __future__ import annotations

import copy
import json
import tomllib
import types
from pathlib import Path

import pytest

import swarmplan

ROOT = Path(__file__).resolve().parents[1]
LAKE = ROOT / "examples" / "paper_lake.json"


@pytest.fixture(scope="module")
def plan_dict():
    return swarmplan.plan(swarmplan.load_scenario(LAKE), generations=2, population=8, algorithm="sade").to_dict()


def write_plan(tmp_path, d, name="plan.json") -> Path:
    path = tmp_path / name
    path.write_text(json.dumps(d))
    return path


def assert_one_line_exit_2(res, *needles):
    assert res.returncode == 2, (res.returncode, res.stdout, res.stderr)
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    for n in needles:
        assert n in lines[0], (n, lines[0])
    assert res.stdout == ""


def test_check_of_a_good_plan_file_agrees_with_the_plan(cli, tmp_path, plan_dict):
    res = cli("check", LAKE, write_plan(tmp_path, plan_dict))
    assert res.returncode == (0 if plan_dict["feasible"] else 1), res.stderr
    assert res.stderr == ""


def test_a_discrete_re_check_says_it_drops_the_plans_envelope(cli, tmp_path, plan_dict):
    assert plan_dict["tolerance"] == {"delay_s": 10.0, "speed_pct": 5.0}
    res = cli("check", LAKE, write_plan(tmp_path, plan_dict), "--time-check", "discrete")
    assert res.returncode in (0, 1), res.stderr
    assert "the discrete check has no execution envelope" in res.stderr and "up to 10 s late" in res.stderr


def test_check_tolerances_against_another_scenario_as_check_takes_it(cli, tmp_path, plan_dict):
    # robustness refuses a scenario other than the plan's own; check takes any the plan
    # fits, and its --tolerances went through the robustness refusal (naming --scenario).
    d = json.loads(Path(LAKE).read_text())
    d["platforms"][0]["safety_radius_m"] += 1.0
    (tmp_path / "edited.json").write_text(json.dumps(d))
    res = cli("check", tmp_path / "edited.json", write_plan(tmp_path, plan_dict), "--tolerances")
    assert res.returncode in (0, 1), res.stderr
    assert "made for a different scenario" in res.stderr and "--scenario" not in res.stderr
    assert "Exact tolerances, each vehicle alone" in res.stdout


def test_check_unknown_platform(cli, tmp_path, plan_dict):
    d = copy.deepcopy(plan_dict)
    extra = copy.deepcopy(d["platforms"][0])
    extra["id"] = "Z9"
    d["platforms"].append(extra)
    assert_one_line_exit_2(cli("check", LAKE, write_plan(tmp_path, d)), "plan.platforms", "unknown platform", "Z9")


def test_check_missing_platform(cli, tmp_path, plan_dict):
    d = copy.deepcopy(plan_dict)
    gone = d["platforms"].pop(1)["id"]
    assert_one_line_exit_2(cli("check", LAKE, write_plan(tmp_path, d)), "plan.platforms", "no path", gone)


@pytest.mark.parametrize("end", [0, -1])
def test_check_start_or_finish_differing(cli, tmp_path, plan_dict, end):
    d = copy.deepcopy(plan_dict)
    pid = d["platforms"][0]["id"]
    d["platforms"][0]["path"][end][0] += 25.0
    word = "start" if end == 0 else "finish"
    assert_one_line_exit_2(cli("check", LAKE, write_plan(tmp_path, d)), f"plan.platforms[{pid}].path", word,
                           "differs")


def test_check_bad_plan_json(cli, tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text('{"platforms": [')
    assert_one_line_exit_2(cli("check", LAKE, bad), "bad.json")


def test_check_not_a_plan(cli, tmp_path):
    assert_one_line_exit_2(cli("check", LAKE, write_plan(tmp_path, {"platforms": []})), "plan.platforms")


def test_check_missing_files(cli, tmp_path, plan_dict):
    good = write_plan(tmp_path, plan_dict)
    assert_one_line_exit_2(cli("check", LAKE, tmp_path / "nope.json"), "nope.json")
    assert_one_line_exit_2(cli("check", tmp_path / "nosc.json", good), "nosc.json")


def test_import_qgc_writes_fences_that_load_back(cli, tmp_path):
    out = tmp_path / "fences.json"
    res = cli("import-qgc", ROOT / "examples" / "qgc_fence" / "fence.plan", "-o", out)
    assert res.returncode == 0, res.stderr
    fences = json.loads(out.read_text())
    assert fences["crs"] == "EPSG:4326"
    assert fences["keep_in"]["type"] == "polygon" and len(fences["keep_out"]) == 2
    assert {f["type"] for f in fences["keep_out"]} == {"circle", "polygon"}
    # the fences go into a lon/lat scenario as they are, with the margin QGC fences get
    # (written inline, fences have none by default), and load (projected) back
    sc = json.loads((ROOT / "examples" / "qgc_fence" / "scenario.json").read_text())
    sc["domains"]["air"] = {"altitude_m": 120, "keep_in": fences["keep_in"], "keep_out": fences["keep_out"],
                            "fence_margin_m": fences["fence_margin_m"]}
    loaded = swarmplan.load_scenario(sc)
    air = loaded.domains["air"]
    assert len(air.keep_out) == 2
    # the same as the scenario that points at the .plan file
    direct = swarmplan.load_scenario(ROOT / "examples" / "qgc_fence" / "scenario.json").domains["air"]
    assert air.keep_in.shape().equals_exact(direct.keep_in.shape(), 1e-6)
    for a, b in zip(air.keep_out, direct.keep_out):
        assert a.shape().equals_exact(b.shape(), 1e-6)
    # in metres on a local plane: the field is a few km across, not a fraction of a degree
    xmin, ymin, xmax, ymax = air.keep_in.shape().bounds
    assert 1000 < xmax - xmin < 50_000 and 1000 < ymax - ymin < 50_000


def test_import_qgc_of_a_missing_file(cli, tmp_path):
    assert_one_line_exit_2(cli("import-qgc", tmp_path / "none.plan", "-o", tmp_path / "f.json"), "none.plan")
    assert not (tmp_path / "f.json").exists()


def test_version_is_the_pyproject_version(cli):
    version = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    res = cli("--version")
    assert res.returncode == 0 and res.stdout.strip() == f"swarmplan {version}"
    assert swarmplan.__version__ == version


@pytest.mark.parametrize("args", [["-h"], ["--help"], ["check", "-h"], ["plan", "-h"]])
def test_short_and_long_help(cli, args):
    res = cli(*args)
    assert res.returncode == 0, res.stderr
    assert "Usage:" in res.stdout
    if args[0] == "check":
        assert "Re-evaluate a plan file" in res.stdout


def test_plan_is_the_module_and_plans_when_called():
    import importlib
    import inspect

    import swarmplan.plan as m

    assert isinstance(m, types.ModuleType) and m is importlib.import_module("swarmplan.plan")
    assert m.Plan is swarmplan.Plan and callable(m.build_plan)
    assert swarmplan.plan is m
    p = swarmplan.plan(swarmplan.load_scenario(None), generations=1, population=8, algorithm="sade")
    assert isinstance(p, m.Plan) and len(p.platforms) == len(swarmplan.load_scenario(None).platforms)
    from swarmplan.planner import plan as function

    assert "options" in inspect.signature(swarmplan.plan).parameters
    assert swarmplan.plan.__doc__.startswith(function.__doc__)


def test_py_typed_is_package_data():
    assert (ROOT / "src" / "swarmplan" / "py.typed").is_file()
    data = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]["swarmplan"]
    assert "py.typed" in data


def test_import_qgc_of_odd_but_valid_sources(cli, tmp_path):
    # A fences file with no fences at all (every key may be left out) is read as such,
    # and a .plan whose firmwareType is no number counts as unknown firmware.
    bare = write_plan(tmp_path, {"format": "swarmplan-fences", "version": 1}, "bare.json")
    res = cli("import-qgc", bare, "-o", tmp_path / "bare_out.json")
    assert res.returncode == 0, res.stderr
    assert "no keep-in, 0 keep-outs" in res.stdout
    assert json.loads((tmp_path / "bare_out.json").read_text())["keep_in"] is None
    qgc = json.loads((ROOT / "examples" / "qgc_fence" / "fence.plan").read_text())
    qgc["mission"]["firmwareType"] = []
    res = cli("import-qgc", write_plan(tmp_path, qgc, "odd.plan"), "-o", tmp_path / "odd.json")
    assert res.returncode == 0, res.stderr
    record = json.loads((tmp_path / "odd.json").read_text())
    assert record["firmware"] == "unknown" and record["inclusion_rule"] == "union"


def test_check_prints_a_plan_whose_search_record_is_incomplete(cli, tmp_path, plan_dict):
    # What the search did is a record, not a verdict: missing or mistyped numbers in it
    # print as '-' and the plan is still checked.
    d = copy.deepcopy(plan_dict)
    d["solver"]["wall_s"] = None
    d["solver"]["refined"] = "yes"
    d["solver"]["fallback"] = {"joint": None}
    res = cli("check", LAKE, write_plan(tmp_path, d))
    assert res.returncode in (0, 1), res.stderr
    assert "Traceback" not in res.stderr
    assert f"{d['solver']['evaluations']:,} evaluations" in res.stdout and " in - s;" in res.stdout
