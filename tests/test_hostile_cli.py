"""Hostile input through the command line: exit 2, one line on stderr naming the field,
no traceback, nothing written.  One row per cause (tests/test_input_limits.py has the
cases of each cause)."""

from __future__ import annotations

import copy
import errno
import json
import os
from pathlib import Path

import pytest
from typer.testing import CliRunner

import swarmplan
from builders import minimal
from swarmplan.cli import app

ROOT = Path(__file__).resolve().parents[1]
runner = CliRunner()


def _scenario(change):
    d = minimal()
    change(d)
    return json.dumps(d)


def _bomb() -> str:
    text = 'a0: &a0 ["x", "x", "x", "x", "x", "x", "x", "x", "x", "x"]\n'
    for k in range(1, 10):
        text += f"a{k}: &a{k} [" + ", ".join([f"*a{k - 1}"] * 10) + "]\n"
    return text + "time_step_s: *a9\n"


@pytest.fixture(scope="module")
def plan_json() -> dict:
    return swarmplan.plan(swarmplan.load_scenario(minimal()), max_evaluations=60).to_dict()


def _plan(change):
    def make(plan):
        d = copy.deepcopy(plan)
        change(d)
        return json.dumps(d)
    return make


def _p0(**kw):
    return lambda d: d["platforms"][0].update(**kw)


GEO = {"crs": "EPSG:4326", "time_step_s": 5.0,
       "domains": {"air": {"keep_in": {"type": "polygon",
                                       "points": [[174.1, -35.28], [174.2, -35.28], [174.2, -35.2], [174.1, -35.2]]}}},
       "communication_range_m": {"air-air": 15000},
       "platforms": [{"id": "A1", "domain": "air", "start": [174.11, -35.21], "finish": [174.19, -35.27],
                      "speed_mps": 25.0, "min_turn_radius_m": 150, "safety_radius_m": 50, "waypoints": 1}]}

#: (id, command line with {s} = the scenario file and {p} = the plan file, scenario text,
#:  plan text or a function of a good plan, what the one line must hold)
CASES = [
    ("waypoints-1e7", "plan {s} -o out.json", _scenario(_p0(waypoints=10**7)), None,
     "platforms[0].waypoints: must be <= 500"),
    ("waypoints-1e32", "plan {s} -o out.json", _scenario(_p0(waypoints=10**32)), None,
     "platforms[0].waypoints: must be <= 500"),
    ("speed-denormal", "plan {s} -o out.json", _scenario(_p0(speed_mps=1e-320)), None,
     "platforms[0].speed_mps: must be >= 0.001"),
    ("radius-1e308", "plan {s} -o out.json",
     _scenario(lambda d: d["domains"]["air"]["keep_in"].update(radius=1e308)), None,
     "domains.air.keep_in.radius: must be <= 10,000,000"),
    ("coordinates-1e13", "plan {s} -o out.json", _scenario(_p0(finish=[1e13, 900])), None,
     "platforms[0].finish[0]: must be <= 10,000,000"),
    ("markup-in-a-key", "plan {s} -o out.json", _scenario(lambda d: d.update({"[/nope]": 1})), None,
     "[/nope]: is not a known field"),
    ("escape-in-an-id", "plan {s} -o out.json", _scenario(_p0(id="\x1b]0;pwned\x07S1")), None,
     r"platforms[0].id: must not contain control characters (found '\x1b')"),
    ("surrogate-in-an-id", "plan {s} -o out.json", _scenario(_p0(id="A\ud800")), None,
     "platforms[0].id: Input should be a valid string, unable to parse raw data as a unicode string"),
    ("seed-negative", "plan {s} -o out.json --seed -1", _scenario(lambda d: None), None, "seed: "),
    ("deep-json", "plan {s} -o out.json", '{"a": ' + "[" * 50_000 + "]" * 50_000 + "}", None,
     "nested more than 64 levels deep"),
    ("5000-digits", "plan {s} -o out.json", '{"time_step_s": ' + "7" * 5000 + "}", None,
     "a number has too many digits (line 1"),
    ("alias-bomb", "plan {s:yaml} -o out.json", _bomb(), None, "YAML aliases expand"),
    ("device-input", "plan /dev/zero -o out.json", None, None, "/dev/zero: is not a regular file"),
    ("name-too-long", "plan {s} -o " + "n" * 300 + ".json", _scenario(lambda d: None), None, "File name too long"),
    ("population-1e9", "plan {s} -o out.json --population 1000000000 --algorithm sade --generations 1",
     _scenario(lambda d: None), None, "population: Input should be less than or equal to 100000"),
    ("device-output", "plan {s} -o /dev/null", _scenario(lambda d: None), None, "-o /dev/null: is not a regular file"),
    ("geocentric-crs", "plan {s} -o out.json", json.dumps({**GEO, "crs": "EPSG:4978"}), None,
     "crs: 'EPSG:4978' is a geocentric CRS"),
    ("crs-a-mapping", "plan {s} -o out.json", json.dumps({**GEO, "crs": {"init": "epsg:4326"}}), None,
     "crs: must be a CRS string such as 'EPSG:4326', got {'init': 'epsg:4326'}"),
    ("crs-a-list", "plan {s} -o out.json", json.dumps({**GEO, "crs": ["EPSG:4326"]}), None,
     "crs: must be a CRS string such as 'EPSG:4326', got ['EPSG:4326']"),
    ("geographic-domains-a-list", "plan {s} -o out.json", json.dumps({**GEO, "domains": [1, 2]}), None,
     "domains: must be a mapping"),
    ("longitude-200", "plan {s} -o out.json",
     json.dumps({**GEO, "platforms": [{**GEO["platforms"][0], "start": [200.0, -35.21]}]}), None,
     "platforms[0].start: longitude 200 is outside [-180, 180]"),
    ("platforms-not-a-list", "plan {s} -o out.json", _scenario(lambda d: d.update(platforms=5)), None,
     "platforms: must be a list"),
    ("platforms-not-a-list-lonlat", "plan {s} -o out.json", json.dumps({**GEO, "platforms": True}), None,
     "platforms: must be a list"),
    ("flow-file-keep-in-without-centre", "plan {s} -o out.json",
     _scenario(lambda d: (d["domains"]["air"].update(flow={"file": "wind.nc"}),
                          d["domains"]["air"]["keep_in"].pop("center"))), None,
     "domains.air.keep_in.center: must be [x, y]"),
    ("flow-file-one-variable", "plan {s} -o out.json",
     _scenario(lambda d: d["domains"]["air"].update(flow={"file": "wind.nc", "variables": ["U"]})), None,
     "domains.air.flow.variables: must be the two component names"),
    ("flow-file-select-a-text", "plan {s} -o out.json",
     _scenario(lambda d: d["domains"]["air"].update(flow={"file": "wind.nc", "select": "level"})), None,
     "domains.air.flow.select: must be a mapping"),
    ("fences-file-rally-points-a-number", "import-qgc {s} -o out.json",
     json.dumps({"format": "swarmplan-fences", "version": 1, "rally_points": 5}), None,
     "rally_points: must be a list"),
    ("import-qgc-temporary-name-too-long", "import-qgc {s} -o " + "n" * 250 + ".json",
     (ROOT / "examples" / "qgc_fence" / "fence.plan").read_text(), None, "File name too long"),
    ("duplicate-key-json", "plan {s} -o out.json", _scenario(lambda d: None).replace(
        '"domains": {', '"domains": {"air": {}, ', 1), None, "the key 'air' appears twice in one object"),
    ("duplicate-key-yaml", "plan {s:yaml} -o out.json", "time_step_s: 5\nname: a\ntime_step_s: 6\n", None,
     "the key 'time_step_s' appears twice in one mapping (line 3)"),
    ("lonlat-scenario-too-wide", "plan {s} -o out.json",
     json.dumps({**GEO, "domains": {"air": {"keep_in": {"type": "polygon", "points": [
         [150.0, -36.0], [175.0, -36.0], [175.0, -34.0], [150.0, -34.0]]}}},
         "platforms": [{**GEO["platforms"][0], "start": [151.0, -35.0], "finish": [174.0, -35.0]}]}), None,
     "crs: the scenario spreads so far that its local plane's distances are up to"),
    ("report-folder-is-the-plan-file", "plan {s} -o run1 --report run1", _scenario(lambda d: None), None,
     "--report run1: is the plan file -o run1"),
    ("plan-duplicate-id", "check {s} {p}", _scenario(lambda d: None), _plan(lambda d: d["platforms"].append(d["platforms"][0])),
     "plan.platforms[2].id: duplicate platform id 'S1'"),
    ("plan-enum", "check {s} {p}", _scenario(lambda d: None), _plan(lambda d: d.update(time_check="exact")),
     "plan.time_check: must be 'continuous' or 'discrete' (got 'exact')"),
    ("plan-infinite-lonlat", "export {p} --scenario {s} --format geojson --crs EPSG:32760 -o exported",
     _scenario(lambda d: None), _plan(_p0(path_lonlat=[[174.0, -35.0], [float("inf"), -35.0]])),
     "plan.platforms[0].path_lonlat[1][0]: must be a finite number"),
    ("plan-nan-path", "report {p} --scenario {s} -o figures", _scenario(lambda d: None),
     _plan(lambda d: d["platforms"][1]["path"][1].__setitem__(0, float("nan"))),
     "plan.platforms[1].path[1][0]: must be a finite number"),
]


def _run(tmp_path: Path, argv: str, scenario: str | None, plan: str | None):
    s = tmp_path / ("scenario.yaml" if "{s:yaml}" in argv else "scenario.json")
    if scenario is not None:
        s.write_text(scenario)
    p = tmp_path / "plan.json"
    if plan is not None:
        p.write_text(plan)
    before = sorted(tmp_path.iterdir())
    args = argv.replace("{s:yaml}", "{s}").format(s=s, p=p).split()
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        result = runner.invoke(app, args)
    finally:
        os.chdir(cwd)
    return result, before


@pytest.mark.parametrize("argv, scenario, plan, needle", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_hostile_input_is_one_line_and_exit_2(tmp_path, plan_json, argv, scenario, plan, needle):
    result, before = _run(tmp_path, argv, scenario, plan(plan_json) if callable(plan) else plan)
    assert result.exit_code == 2, (result.exit_code, result.output, result.exception)
    assert isinstance(result.exception, SystemExit)  # no exception escaped: no traceback
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    assert needle in lines[0], lines[0]
    assert "\x1b" not in result.stderr and "\x07" not in result.stderr
    assert sorted(tmp_path.iterdir()) == before  # nothing written


@pytest.mark.parametrize("command", ["plan", "report", "export"])
def test_a_full_disk_is_one_line_and_exit_2(tmp_path, plan_json, monkeypatch, command):
    (tmp_path / "scenario.json").write_text(json.dumps(minimal()))
    (tmp_path / "plan.json").write_text(json.dumps(plan_json))
    argv = {"plan": "plan scenario.json -q -o out.json --max-evaluations 60",
            "report": "report plan.json --scenario scenario.json -o figures",
            "export": "export plan.json --scenario scenario.json --format csv -o exported"}[command]
    import swarmplan.files as files

    real = files.tempfile.mkstemp

    def full(*a, **k):
        fd, name = real(*a, **k)
        os.close(fd)
        os.unlink(name)
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(files.tempfile, "mkstemp", full)
    monkeypatch.chdir(tmp_path)
    result = runner.invoke(app, argv.split())
    assert result.exit_code == 2, (result.output, result.exception)
    assert isinstance(result.exception, SystemExit)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "cannot write (No space left on device)" in lines[0], result.stderr
    written = {p.name for p in tmp_path.rglob("*") if p.is_file()}
    assert written == {"scenario.json", "plan.json"}


def test_markup_and_escapes_in_a_plan_are_printed_as_text(tmp_path, plan_json):
    d = minimal()
    d["platforms"][0]["id"] = "[/nope]"
    d["platforms"][1]["id"] = "[bold red]A1[/]"
    d["name"] = "[link=http://x]lake"
    (tmp_path / "s.json").write_text(json.dumps(d))
    out = tmp_path / "p.json"
    result = runner.invoke(app, ["plan", str(tmp_path / "s.json"), "-q", "-o", str(out), "--max-evaluations", "60"])
    assert result.exit_code in (0, 1), (result.output, result.exception)
    assert "[/nope]" in result.stdout and "[bold red]A1[/]" in result.stdout and "[link=http://x]lake" in result.stdout
    assert json.loads(out.read_text())["platforms"][0]["id"] == "[/nope]"
    # a plan file written by hand may hold what a scenario may not: it is refused, not printed
    plan = json.loads(out.read_text())
    plan["platforms"][0]["id"] = "\x1b[2J"
    out.write_text(json.dumps(plan))
    result = runner.invoke(app, ["check", str(tmp_path / "s.json"), str(out)])
    assert result.exit_code == 2 and "\x1b" not in result.stderr and r"'\x1b'" in result.stderr


def test_the_real_entry_point_refuses_a_fifo_without_waiting(tmp_path, cli):
    if not hasattr(os, "mkfifo"):
        pytest.skip("needs FIFOs")
    fifo = tmp_path / "scenario.json"
    os.mkfifo(fifo)
    proc = cli("plan", fifo, "-o", tmp_path / "out.json", timeout=60)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.strip().splitlines() == [f"error: {fifo}: is not a regular file (a device or FIFO?); "
                                                f"give a scenario file"]
    assert not (tmp_path / "out.json").exists()


@pytest.mark.parametrize("radius, needle", [(float("inf"), "circle.radius: must be a number > 0 and <= 10,000,000"),
                                            (1e308, "circle.radius: must be a number > 0 and <= 10,000,000")])
def test_import_qgc_refuses_an_endless_circle(tmp_path, radius, needle):
    fence = json.loads((ROOT / "examples" / "qgc_fence" / "fence.plan").read_text())
    fence["geoFence"]["circles"][0]["circle"]["radius"] = radius
    src = tmp_path / "fence.plan"
    src.write_text(json.dumps(fence))  # inf is written as the JSON literal Infinity
    result = runner.invoke(app, ["import-qgc", str(src), "-o", str(tmp_path / "fences.json")])
    assert result.exit_code == 2 and needle in result.stderr, (result.output, result.exception)
    assert not (tmp_path / "fences.json").exists()


def test_a_huge_seed_is_accepted_and_recorded(tmp_path):
    (tmp_path / "s.json").write_text(json.dumps(minimal()))
    out = tmp_path / "p.json"
    seed = 10**30
    result = runner.invoke(app, ["plan", str(tmp_path / "s.json"), "-q", "-o", str(out), "--seed", str(seed),
                                 "--max-evaluations", "60"])
    assert result.exit_code in (0, 1), (result.output, result.exception)
    assert json.loads(out.read_text())["solver"]["seed"] == seed
    assert runner.invoke(app, ["check", str(tmp_path / "s.json"), str(out)]).exit_code in (0, 1)
