"""First contact (issue 19 item 4): how to get missions from local metres, a compact
export table, a BOM in JSON, slow vehicles, UTC rounded, the penalty in Fig. 6."""

from __future__ import annotations

import codecs
import json
import math
import shutil
from datetime import datetime, timezone
from pathlib import Path

import pytest
from typer.testing import CliRunner

import swarmplan
from builders import minimal
from swarmplan.cli import app
from swarmplan.errors import ScenarioError
from swarmplan.io import parse_start_time, read_fence_record
from swarmplan.io.schedule import utc
from swarmplan.study import load_study

ROOT = Path(__file__).parents[1]
QGC = ROOT / "examples" / "qgc_fence"
runner = CliRunner()


def _run(*args):
    res = runner.invoke(app, [str(a) for a in args], catch_exceptions=False)
    return res.exit_code, res.output


@pytest.fixture(scope="module")
def lake_plan(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("lake") / "plan.json"
    swarmplan.plan(None, seed=1, max_evaluations=300, tolerance=(0, 0)).write(path)  # feasible in 300
    return path


def test_a_local_plane_export_says_in_one_line_how_to_get_missions(lake_plan, tmp_path):
    code, text = _run("export", lake_plan, "-o", tmp_path / "all")
    notes = [line for line in text.splitlines() if line.startswith("note:")]
    assert code == 0 and len(notes) == 1 and "--crs EPSG:" in notes[0] and "QGroundControl" in notes[0], text
    code, text = _run("export", lake_plan, "--format", "qgc", "-o", tmp_path / "qgc")
    errors = [line for line in text.splitlines() if line.startswith("error:")]
    assert code == 2 and len(errors) == 1 and "--crs" in errors[0], text
    assert not (tmp_path / "qgc").exists()


def test_the_export_prints_a_compact_table_with_the_notes_below(tmp_path):
    scenario = tmp_path / "scenario.json"
    shutil.copy(QGC / "scenario.json", scenario)
    shutil.copy(QGC / "fence.plan", tmp_path / "fence.plan")
    swarmplan.plan(scenario, seed=1, max_evaluations=600).write(tmp_path / "plan.json")
    code, text = _run("export", tmp_path / "plan.json", "--firmware", "px4", "-o", tmp_path / "out")
    assert code == 0, text
    lines = text.splitlines()
    assert max(len(line) for line in lines if not line.startswith("wrote ")) <= 112, text  # no 250-character lines
    header = next(k for k, line in enumerate(lines) if line.split()[:3] == ["id", "type", "fence"])
    rows = [line.split() for line in lines[header + 1:] if line.split() and line.split()[0] in ("A1", "A2", "A3")]
    assert [r[0] for r in rows] == ["A1", "A2", "A3"] and all(r[1] == "plane" for r in rows), text
    assert all("2/8/1" in " ".join(r) for r in rows)  # the fence before -> after, one row per vehicle
    first_note = next(k for k, line in enumerate(lines) if line.startswith("note"))
    assert first_note > header and "one inclusion fence per mission" in lines[first_note]


def _bom(path: Path, text: str) -> Path:
    path.write_bytes(codecs.BOM_UTF8 + text.encode("utf-8"))
    return path


def test_a_byte_order_mark_is_accepted_in_json_as_in_yaml(tmp_path, lake_plan):
    sc = swarmplan.load_scenario(_bom(tmp_path / "s.json", json.dumps(minimal())))
    assert [p.id for p in sc.platforms] == ["S1", "A1"]
    assert swarmplan.Plan.read(_bom(tmp_path / "p.json", lake_plan.read_text())).platforms
    record = read_fence_record(_bom(tmp_path / "fence.plan", (QGC / "fence.plan").read_text()))
    assert record["keep_in"] is not None
    code, text = _run("import-qgc", QGC / "fence.plan", "-o", tmp_path / "fences.json")
    assert code == 0, text
    fences = _bom(tmp_path / "fences.json", (tmp_path / "fences.json").read_text())
    assert read_fence_record(fences)["keep_in"] is not None
    study = {"scenarios": [str(ROOT / "examples" / "paper_lake.json")], "seeds": 1}
    spec, _ = load_study(_bom(tmp_path / "study.json", json.dumps(study)))
    assert spec is not None


def test_slow_vehicles_within_the_limits_plan_with_the_continuous_check():
    d = json.loads((ROOT / "examples" / "paper_lake.json").read_text())
    d["platforms"][3]["speed_mps"] = 0.001  # the documented minimum: 7.4 km take 86 days
    sc = swarmplan.load_scenario(d)  # loads: the step rule is the discrete check's
    plan = swarmplan.plan(sc, seed=1, max_evaluations=60)
    assert plan.platforms[3]["travel_time_s"] > 7e6
    assert swarmplan.check(sc, plan.to_dict()).att_s == pytest.approx(plan.att_s)
    for run in (lambda: swarmplan.plan(sc, seed=1, max_evaluations=60, time_check="discrete"),
                lambda: swarmplan.check(sc, plan.to_dict(), time_check="discrete")):
        with pytest.raises(ScenarioError, match=r"^time_step_s: 5 s is too fine for the discrete check: U4's "
                                                r"straight route alone takes 1,489,410 steps"):
            run()


def test_the_discrete_checks_step_rule_counts_the_arrival_window():
    """A held vehicle moves up to the window later, and the discrete check holds every
    position until then: 990,000 steps of straight route pass, a day's window more not."""
    d = json.loads((ROOT / "examples" / "paper_lake.json").read_text())
    u4 = d["platforms"][3]
    u4["speed_mps"] = math.dist(u4["start"], u4["finish"]) / (d["time_step_s"] * 990_000)
    swarmplan.load_scenario(d).check_time_steps()
    sc = swarmplan.load_scenario({**d, "arrival_window_s": 86400})
    with pytest.raises(ScenarioError, match=r"^time_step_s: 5 s is too fine for the discrete check: U4's straight "
                                            r"route and the 86400 s arrival window alone take 1,007,280 steps"):
        sc.check_time_steps()
    with pytest.raises(ScenarioError, match=r"^time_step_s: .*86400 s arrival window"):
        swarmplan.plan(d, seed=1, max_evaluations=60, time_check="discrete", arrival_window_s=86400)


def test_utc_times_are_rounded_to_the_millisecond_not_truncated():
    start = datetime(2025, 3, 1, 9, 30, tzinfo=timezone.utc)
    assert utc(start, 0.9996) == "2025-03-01T09:30:01.000Z"
    assert utc(start, 0.0004) == "2025-03-01T09:30:00.000Z"
    assert utc(start, 59.9995) == "2025-03-01T09:31:00.000Z"  # half a millisecond rounds up
    assert utc(parse_start_time("2025-03-01T09:30:00.0006Z"), 0.0) == "2025-03-01T09:30:00.001Z"


@pytest.mark.parametrize("penalty, words", [("feasibility", "feasibility rules"), ("paper", "eq. 18 penalty")])
def test_the_convergence_legend_names_the_penalty_used(penalty, words):
    from swarmplan.report import build_report_data, convergence_figure

    sc = swarmplan.load_scenario(minimal())
    plan = swarmplan.plan(sc, seed=1, max_evaluations=200, penalty=penalty)
    fig = convergence_figure(build_report_data(sc.to_dict(), plan.to_dict()))
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert any(words in label for label in labels), labels
    other = "eq. 18" if penalty == "feasibility" else "feasibility rules"
    assert not any(other in label for label in labels), labels
