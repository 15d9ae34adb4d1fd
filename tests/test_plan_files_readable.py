"""A plan file written by ``plan`` is readable by every other command, and the inputs
that used to end in a traceback end in one line or the right result (issue 19 item 3)."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

import swarmplan
from builders import minimal, platform
from swarmplan.cli import app

runner = CliRunner()
#: The local examples' metres placed near the Bay of Islands (any conformal plane would do).
LOCAL_CRS = "+proj=tmerc +lat_0=-35.2 +lon_0=174.1 +k=1 +x_0=0 +y_0=0 +datum=WGS84 +units=m +no_defs"


@pytest.fixture(autouse=True)
def quick_report(monkeypatch):
    """The report command as it is, drawn small: 2 GIF frames, 2 HTML positions, 20 dpi."""
    from swarmplan.report import write_report

    for key, value in (("gif_frames", 2), ("html_frames", 2), ("dpi", 20)):
        monkeypatch.setitem(write_report.__kwdefaults__, key, value)


def _run(*args) -> tuple[int, str]:
    """The command line in this process (an exception is raised, not caught): (exit code, output)."""
    res = runner.invoke(app, [str(a) for a in args], catch_exceptions=False)
    return res.exit_code, res.output


def _one_line_error(code: int, text: str, *words) -> None:
    lines = [line for line in text.strip().splitlines() if line.startswith("error:")]
    assert code == 2 and len(lines) == 1 and "Traceback" not in text, text
    assert all(w in lines[0] for w in words), lines[0]


def _written(tmp_path: Path, scenario: dict, *options: str, name: str = "s") -> tuple[Path, Path, int]:
    """Write ``scenario``, plan it with a small budget through the CLI: (scenario, plan file, exit code)."""
    path = tmp_path / f"{name}.json"
    path.write_text(json.dumps(scenario))
    plan = tmp_path / f"{name}-plan.json"
    code, text = _run("plan", path, "-q", "-o", plan, "--max-evaluations", "60", "--seed", "3", *options)
    assert code in (0, 1) and plan.is_file(), text
    return path, plan, code


def _refuses_file(text: str, plan: Path) -> bool:
    """Is the one error line a refusal of the plan file itself (a field of it, or the file)?"""
    line = next((x for x in text.splitlines() if x.startswith("error:")), "")
    return line.startswith(("error: plan.", "error: plan:", f"error: {plan}"))


def _every_command_reads(tmp_path: Path, scenario: Path, plan: Path) -> None:
    """check, report, export and robustness take the plan file: no traceback, no refusal of the file."""
    code, text = _run("check", scenario, plan)
    assert code in (0, 1), text
    feasible = code == 0
    code, text = _run("report", plan, "-o", tmp_path / "report")
    assert code == 0 or (code == 2 and "infeasible" in text), text
    code, text = _run("export", plan, "--crs", LOCAL_CRS, "--start-time", "2025-03-01T09:30:00.0006Z",
                      "-o", tmp_path / "export")
    # An infeasible plan is refused by export (one line: it writes only feasible plans unless
    # --allow-infeasible) or by its own fence check, never the file as unreadable.
    refused_as_infeasible = "not feasible as checked" in text
    # A plane waits at its start with a loiter AP_Mission stores in 16 bits of seconds: a
    # departure later than that is refused naming the vehicle (docs/export.md), never the file.
    too_long = code == 2 and re.search(r"^error: \S+: departs [\d,]+ s after the start, .*loiter of at most", text, re.M)
    assert code == 0 or too_long or (not feasible and code == 2 and (refused_as_infeasible or
                                                                   not _refuses_file(text, plan))), text
    result = swarmplan.robustness(plan, scenario, rollouts=4, in_process=True)
    assert 0.0 <= result.summary["probability"]["all"] <= 1.0


def test_stationary_vehicles_plan_and_every_command_reads_the_plan(tmp_path):
    d = minimal()
    d["platforms"][0].update(finish=d["platforms"][0]["start"], waypoints=0)  # it stays where it is
    scenario, plan, _ = _written(tmp_path, d)
    flown = json.loads(plan.read_text())["platforms"][0]["flown_path"]
    assert len(flown) == 2 and flown[0] == flown[1] == d["platforms"][0]["start"]
    _every_command_reads(tmp_path, scenario, plan)


def test_a_geographic_plan_with_a_vehicle_that_stays_put_is_exported_and_reported(tmp_path):
    # Its checked flown path is one point, the file's flown_path_lonlat two (as plan_of writes
    # it): export and report refused the plan that plan had just written.
    d = minimal()
    d["platforms"][0].update(finish=d["platforms"][0]["start"], waypoints=0)
    lon0, lat0 = 174.1, -35.2

    def lonlat(xy):
        return [round(lon0 + xy[0] / (111_320.0 * math.cos(math.radians(lat0))), 7), round(lat0 + xy[1] / 110_574.0, 7)]

    for dom in d["domains"].values():
        for fence in [dom["keep_in"], *dom.get("keep_out", [])]:
            if fence["type"] == "circle":
                fence["center"] = lonlat(fence["center"])
            else:
                fence["points"] = [lonlat(q) for q in fence["points"]]
    for q in d["platforms"]:
        q["start"], q["finish"] = lonlat(q["start"]), lonlat(q["finish"])
    d["crs"] = "EPSG:4326"
    path, plan = tmp_path / "geo.json", tmp_path / "geo-plan.json"
    path.write_text(json.dumps(d))
    code, text = _run("plan", path, "-q", "-o", plan, "--seed", "3")
    assert code == 0, text
    assert len(json.loads(plan.read_text())["platforms"][0]["flown_path_lonlat"]) == 2
    for command in (("report", plan, "-o", tmp_path / "report"), ("export", plan, "-o", tmp_path / "export")):
        code, text = _run(*command)
        assert code == 0, text


def test_start_equal_to_finish_everywhere_prints_a_zero_bound_without_a_percentage(tmp_path):
    d = minimal()
    for p in d["platforms"]:
        p["finish"] = p["start"]  # the ATT lower bound is 0 s: no gap in per cent
    path = tmp_path / "s.json"
    path.write_text(json.dumps(d))
    code, text = _run("plan", path, "-q", "-o", tmp_path / "p.json", "--max-evaluations", "60")
    assert code in (0, 1) and "ATT lower bound 0.0 s (shortest fence-respecting paths): gap" in text, text
    assert not re.search(r"ATT lower bound 0\.0 s.*%", text)


def test_report_of_a_minimal_plan(tmp_path):
    """Id and path suffice (docs/plan-schema.md); for another scenario's ids, one line."""
    scenario, plan, _ = _written(tmp_path, minimal())
    bare = {"platforms": [{"id": p["id"], "path": p["path"]} for p in json.loads(plan.read_text())["platforms"]]}
    bare_file = tmp_path / "bare.json"
    bare_file.write_text(json.dumps(bare))
    code, text = _run("report", bare_file, "--scenario", scenario, "-o", tmp_path / "r1")
    assert code == 0 and (tmp_path / "r1" / "fig5_map.png").is_file(), text
    code, text = _run("report", bare_file, "-o", tmp_path / "r2")  # no scenario recorded: the built-in lake
    _one_line_error(code, text, "plan.platforms: unknown platform 'S1'", "--scenario")
    assert not (tmp_path / "r2").exists()


@pytest.mark.parametrize("start, words", [
    ("9999-12-31T23:59:59Z", ["--start-time", "past the year 9999"]),
    ("0001-01-01T00:00:00+01:00", ["--start-time", "outside the years 1 to 9999"]),
])
def test_a_start_time_beyond_the_calendar_is_one_line(tmp_path, start, words):
    scenario, plan, _ = _written(tmp_path, minimal())
    for fmt in ("csv", "kml", "all"):  # QGroundControl missions hold no time past the departures
        code, text = _run("export", plan, "--crs", LOCAL_CRS, "--format", fmt, "--start-time", start,
                          "-o", tmp_path / fmt)
        _one_line_error(code, text, *words)
        assert not (tmp_path / fmt).exists()


# -- the property: any valid small scenario's plan file is read by every command ----------

_xy = st.tuples(st.integers(50, 1950), st.integers(50, 1950))


@st.composite
def small_scenarios(draw) -> dict:
    """One or two domains in a 2 km square, perhaps a keep-out, 1-3 vehicles; some stay
    put (start = finish, no waypoints), some end where they start after waypoints."""
    n = draw(st.integers(1, 3))
    domains = draw(st.sampled_from([["sea"], ["air"], ["sea", "air"]]))
    keep_out = draw(st.booleans())
    platforms = []
    for k in range(n):
        start = draw(_xy)
        how = draw(st.sampled_from(["moves", "stays", "returns"]))
        finish = start if how != "moves" else draw(_xy)
        waypoints = 0 if how == "stays" else draw(st.integers(0 if how == "moves" else 1, 2))
        speed = draw(st.sampled_from([0.001, 0.5, 5.0, 30.0]))
        platforms.append(platform(f"V{k}", domains[k % len(domains)], start, finish, speed=speed,
                                  turn=draw(st.sampled_from([1.0, 5.0, 40.0])), safety=5.0, waypoints=waypoints))
    square = [[0, 0], [2000, 0], [2000, 2000], [0, 2000]]
    rock = {"type": "circle", "center": [1000, 1000], "radius": 150}
    for p in platforms:  # starts and finishes are where a vehicle may be
        assume(not keep_out or min(math.dist(p["start"], rock["center"]), math.dist(p["finish"], rock["center"])) > 200)
    return {
        "name": "random",
        "time_step_s": 5.0,
        "domains": {d: {**({"altitude_m": 100} if d == "air" else {}), "keep_in": {"type": "polygon", "points": square},
                        "keep_out": [rock] if keep_out else []} for d in domains},
        "communication_range_m": {"sea-sea": None, "air-air": 5000, "air-sea": None},
        "platforms": platforms,
    }


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                HealthCheck.filter_too_much])
@given(scenario=small_scenarios(), options=st.sampled_from([(), ("--flyable",), ("--time-check", "discrete"),
                                                           ("--waypoints", "auto")]))
def test_every_command_reads_every_plan_file_that_plan_writes(tmp_path_factory, scenario, options):
    if "discrete" in options and min(p["speed_mps"] for p in scenario["platforms"]) < 0.1:
        options = ()  # too many time steps for the discrete check: refused, rightly (test_first_contact_export)
    tmp_path = tmp_path_factory.mktemp("random")
    path, plan, _ = _written(tmp_path, scenario, *options)
    _every_command_reads(tmp_path, path, plan)
