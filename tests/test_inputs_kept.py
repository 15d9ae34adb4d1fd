"""No output replaces an input, a folder, a link or a special file; exports and reports
are written all or nothing (issue 19 item 2)."""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path

import pytest

import swarmplan
from swarmplan.errors import ScenarioError
from swarmplan.files import check_output, input_at, staged_folder
from swarmplan.io.extensions import input_files

ROOT = Path(__file__).parents[1]
QGC = ROOT / "examples" / "qgc_fence"
#: A small keep-out chart, far from the routes (lon/lat, GeoJSON).
CHART = {"type": "FeatureCollection", "features": [{"type": "Feature", "properties": {"name": "rock"}, "geometry": {
    "type": "Polygon", "coordinates": [[[8.482, 47.428], [8.484, 47.428], [8.484, 47.429], [8.482, 47.429],
                                        [8.482, 47.428]]]}}]}


@pytest.fixture(scope="module")
def field(tmp_path_factory) -> Path:
    """A scenario folder whose inputs are named like outputs: the QGC fence is ``A1.plan``
    (vehicle A1's mission), the chart is ``plan.geojson``; ``plan.json`` planned from it."""
    folder = tmp_path_factory.mktemp("field")
    raw = json.loads((QGC / "scenario.json").read_text())
    raw["domains"]["air"].update(qgc_fence="A1.plan", keep_out=[{"type": "file", "path": "plan.geojson"}])
    (folder / "scenario.json").write_text(json.dumps(raw))
    shutil.copy(QGC / "fence.plan", folder / "A1.plan")
    (folder / "plan.geojson").write_text(json.dumps(CHART))
    swarmplan.plan(folder / "scenario.json", seed=1, max_evaluations=600).write(folder / "plan.json")
    return folder


def _state(folder: Path) -> dict:
    return {p.name: (p.read_bytes() if p.is_file() else "dir") for p in sorted(folder.iterdir())}


def _one_line_refusal(res, *words):
    assert res.returncode == 2, (res.stdout, res.stderr)
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and "Traceback" not in res.stderr, res.stderr
    assert all(w in lines[0] for w in words), lines[0]


@pytest.mark.parametrize("args, words", [
    (["export", "plan.json", "-o", "."], ["A1.plan", "is an input of this run"]),  # the fence as A1's mission
    (["export", "plan.json", "--format", "geojson", "-o", "."], ["plan.geojson", "is an input"]),  # the chart
    (["plan", "scenario.json", "-q", "-o", "A1.plan"], ["A1.plan", "is an input"]),
    (["plan", "scenario.json", "-q", "-o", "sub/../plan.geojson"], ["plan.geojson", "is an input"]),
    (["plan", "scenario.json", "-q", "-o", "plan.html", "--report", "."], ["plan.html", "--report . writes"]),
    (["report", "plan.json", "-o", "."], []),  # nothing of the report's names is an input: see below
    (["import-qgc", "A1.plan", "-o", "./A1.plan"], ["A1.plan", "is an input"]),
    (["robustness", "plan.json", "--rollouts", "2", "-o", ".", "-q"], []),
])
def test_no_command_replaces_a_file_the_scenario_or_plan_reads(cli, field, tmp_path, args, words):
    work = tmp_path / "field"
    shutil.copytree(field, work)
    (work / "sub").mkdir()
    scenario = work / "scenario.json"
    plan = json.loads((work / "plan.json").read_text())
    plan["source"]["path"] = str(scenario)  # the copy's own scenario
    (work / "plan.json").write_text(json.dumps(plan))
    if args[0] in ("report", "robustness"):  # an input named like one of their outputs
        name = "plan.html" if args[0] == "report" else "robustness.json"
        (work / "plan.json").rename(work / name)
        args = [args[0], name, *args[2:]]
        words = [name, "is an input"]
    before = _state(work)
    res = cli(*args, cwd=work)
    _one_line_refusal(res, *words)
    assert _state(work) == before
    assert not [p for p in work.parent.iterdir() if p.name.startswith(".")]  # no staging folder left


def test_a_hard_link_or_symbolic_link_to_an_input_is_the_input(cli, tmp_path):
    scenario = tmp_path / "lake.json"
    shutil.copy(ROOT / "examples" / "paper_lake.json", scenario)
    os.link(scenario, tmp_path / "hard.json")
    (tmp_path / "soft.json").symlink_to(scenario)
    before = scenario.read_bytes()
    for name, words in (("hard.json", ["is an input of this run", "lake.json"]), ("soft.json", ["symbolic link"])):
        res = cli("plan", scenario, "-q", "-o", tmp_path / name, "--max-evaluations", "100")
        _one_line_refusal(res, *words)
        assert scenario.read_bytes() == before


def test_input_at_compares_files_not_spellings(tmp_path):
    (tmp_path / "charts").mkdir()
    chart = tmp_path / "charts" / "cell.000"
    chart.write_text("x")
    os.link(chart, tmp_path / "other-name.000")
    assert input_at(tmp_path / "other-name.000", [chart]) == chart  # a hard link
    assert input_at(tmp_path / "charts" / ".." / "charts" / "cell.000", [chart]) == chart
    assert input_at(chart, [tmp_path / "charts"]) == tmp_path / "charts"  # inside an input folder
    assert input_at(tmp_path / "other-name.000", [tmp_path / "charts", None]) is None


def test_input_files_lists_charts_their_sidecars_and_qgc_fences(tmp_path):
    for name in ("coast.shp", "coast.shx", "coast.DBF", "coast.prj", "coast.txt", "cell.000", "cell.001", "cell.x"):
        (tmp_path / name).write_text("x")
    raw = {"domains": {
        "sea": {"keep_in": {"type": "file", "path": "coast.shp"}, "keep_out": [{"type": "file", "path": "cell.000"}]},
        "air": {"qgc_fence": {"path": "fences.json", "inclusion": "union"}}}}
    names = {p.name for p in input_files(raw, tmp_path)}
    assert {"coast.shp", "coast.shx", "coast.DBF", "coast.prj", "cell.000", "cell.001", "fences.json"} <= names
    assert not {"coast.txt", "cell.x"} & names


@pytest.mark.parametrize("obstacle", ["directory", "read-only file", "fifo", "symlink"])
def test_an_export_that_cannot_replace_one_file_changes_nothing(cli, field, tmp_path, obstacle):
    out = tmp_path / "export"
    out.mkdir()
    (out / "schedule.csv").write_text("old schedule\n")
    blocked = out / "A2.plan"
    if obstacle == "directory":
        blocked.mkdir()
    elif obstacle == "read-only file":
        blocked.write_text("old mission\n")
        blocked.chmod(0o444)  # refused even by root, who could write it
    elif obstacle == "fifo":
        if not hasattr(os, "mkfifo"):
            pytest.skip("needs FIFOs")
        os.mkfifo(blocked)
    else:
        blocked.symlink_to(tmp_path / "elsewhere.plan")
    before = {p.name: (p.read_bytes() if p.is_file() and not p.is_symlink() else "other")
              for p in out.iterdir()}
    res = cli("export", field / "plan.json", "-o", out)
    _one_line_refusal(res, "A2.plan")
    after = {p.name: (p.read_bytes() if p.is_file() and not p.is_symlink() else "other") for p in out.iterdir()}
    assert after == before
    assert not (tmp_path / "elsewhere.plan").exists()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_a_move_that_fails_half_way_puts_the_old_files_back(tmp_path, monkeypatch):
    out = tmp_path / "out"
    out.mkdir()
    (out / "a.txt").write_text("old a")
    (out / "b.txt").write_text("old b")
    (out / "keep.txt").write_text("not ours")
    real_replace = os.replace
    moves = []

    def failing_replace(src, dst):
        if Path(dst).parent == out and Path(src).parent != out:
            moves.append(Path(dst).name)
            if len(moves) == 3:  # the third file cannot be replaced (a disk error, say)
                raise OSError(5, "Input/output error")
        return real_replace(src, dst)

    monkeypatch.setattr(os, "replace", failing_replace)
    with pytest.raises(ScenarioError, match=r"c\.txt: cannot write \(Input/output error\); nothing in .* was replaced"):
        with staged_folder(out) as staging:
            for name in ("a.txt", "b.txt", "c.txt"):
                (staging / name).write_text("new " + name)
    assert {p.name: p.read_text() for p in out.iterdir()} == {"a.txt": "old a", "b.txt": "old b", "keep.txt": "not ours"}
    assert [p.name for p in tmp_path.iterdir()] == ["out"]  # the staging folder is gone


def test_a_folder_holds_one_output_of_a_kind(tmp_path, monkeypatch):
    out = tmp_path / "out"
    changes: dict = {}
    with staged_folder(out, kind="export", changes=changes) as staging:
        for name in ("U1.plan", "U2.plan", "schedule.csv"):
            (staging / name).write_text("first " + name)
    assert changes == {"removed": [], "others": []}
    (out / "mine.txt").write_text("the user's")
    (out / "linked.plan").symlink_to(out / "mine.txt")
    record = json.loads((out / ".swarmplan-export.json").read_text())
    # A record that names files outside its folder, a link, or the user's file removes none of them.
    record["files"] += ["../outside.txt", "linked.plan", "/etc/passwd"]
    (out / ".swarmplan-export.json").write_text(json.dumps(record))
    (tmp_path / "outside.txt").write_text("not in the folder")
    with staged_folder(out, kind="report", changes=changes) as staging:  # another kind removes nothing
        (staging / "fig.png").write_text("figure")
    assert changes["removed"] == [] and (out / "U2.plan").exists()
    with staged_folder(out, kind="export", changes=changes) as staging:
        (staging / "U1.plan").write_text("second U1.plan")
        (staging / "schedule.csv").write_text("second schedule.csv")
    # The last export's U2.plan is gone with the new files' arrival; the user's files stay.
    assert changes["removed"] == ["U2.plan"]
    assert changes["others"] == ["fig.png", "linked.plan", "mine.txt"]
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == [
        "U1.plan", "fig.png", "linked.plan", "mine.txt", "schedule.csv"]
    assert (out / "U1.plan").read_text() == "second U1.plan" and (tmp_path / "outside.txt").exists()
    # A move that fails leaves the folder as it was, the last export's files too.
    with staged_folder(out, kind="export") as staging:
        (staging / "U1.plan").write_text("third U1.plan")
        (staging / "U3.plan").write_text("third U3.plan")
    real_replace = os.replace

    def failing_replace(src, dst):
        if Path(dst).name == "U1.plan" and Path(src).parent != out and "replaced" not in str(src):
            raise OSError(5, "Input/output error")
        return real_replace(src, dst)

    monkeypatch.setattr(os, "replace", failing_replace)
    with pytest.raises(ScenarioError, match="nothing in .* was replaced"):
        with staged_folder(out, kind="export") as staging:
            (staging / "U1.plan").write_text("fourth U1.plan")
    assert (out / "U3.plan").read_text() == "third U3.plan" and (out / "U1.plan").read_text() == "third U1.plan"


def test_ctrl_c_half_way_through_the_moves_puts_the_old_files_back(tmp_path, monkeypatch):
    out = tmp_path / "out"
    out.mkdir()
    for name in ("a.txt", "b.txt"):
        (out / name).write_text("old " + name)
    real_replace, moves, made_in = os.replace, [], []
    real_mkdtemp = tempfile.mkdtemp

    def interrupted(src, dst):
        if Path(dst).parent == out and Path(src).parent != out:
            moves.append(Path(dst).name)
            if len(moves) == 2:
                raise KeyboardInterrupt
        return real_replace(src, dst)

    def mkdtemp(**kw):
        made_in.append(Path(kw["dir"]))
        return real_mkdtemp(**kw)

    monkeypatch.setattr(os, "replace", interrupted)
    monkeypatch.setattr(tempfile, "mkdtemp", mkdtemp)
    with pytest.raises(KeyboardInterrupt):
        with staged_folder(out) as staging:
            for name in ("a.txt", "b.txt"):
                (staging / name).write_text("new " + name)
    assert {p.name: p.read_text() for p in out.iterdir()} == {"a.txt": "old a.txt", "b.txt": "old b.txt"}
    # Staged inside the existing folder (its parent need not be writable: -o /tmp).
    assert made_in[0] == out


def test_a_new_output_folder_appears_whole_or_not_at_all(tmp_path):
    with pytest.raises(RuntimeError):
        with staged_folder(tmp_path / "deep" / "new") as staging:
            (staging / "a.txt").write_text("a")
            raise RuntimeError("a writer failed")
    assert list(tmp_path.iterdir()) == []  # nor the parents made for it
    with staged_folder(tmp_path / "deep" / "new") as staging:
        (staging / "a.txt").write_text("a")
    assert [p.name for p in (tmp_path / "deep").iterdir()] == ["new"]
    assert (tmp_path / "deep" / "new" / "a.txt").read_text() == "a"


def test_check_output_refuses_read_only_and_links_in_one_line(tmp_path):
    ro = tmp_path / "ro.json"
    ro.write_text("{}")
    ro.chmod(0o444)
    with pytest.raises(ScenarioError, match=r"^-o .*ro\.json: is read-only"):
        check_output(ro)
    link = tmp_path / "link.json"
    link.symlink_to(tmp_path / "missing.json")  # even a dangling one
    with pytest.raises(ScenarioError, match=r"^-o .*link\.json: is a symbolic link"):
        check_output(link)


_KILLED_EXPORT = """
import os, sys
from pathlib import Path
from swarmplan.files import staged_folder
out, after = Path(sys.argv[1]), int(sys.argv[2])
real, moves = os.replace, []
def replace(src, dst):
    if Path(dst).parent == out and 'replaced' not in str(src):
        moves.append(dst)
        if len(moves) > after:
            os._exit(9)  # killed: no Python left to put anything back
    return real(src, dst)
os.replace = replace
with staged_folder(out, kind="export") as staging:
    for name in ("U1.plan", "U2.plan", "U4.plan"):
        (staging / name).write_text("second " + name)
"""


def test_an_export_killed_half_way_leaves_no_mission_that_a_later_export_keeps(tmp_path):
    # The record moved in first: killed then, the folder said {U1, U4} beside the first
    # export's U2 and U3, which no later export removed (a stale mission among new ones).
    import subprocess
    import sys

    for after in range(7):
        out = tmp_path / f"out{after}"
        with staged_folder(out, kind="export") as staging:
            for name in ("U1.plan", "U2.plan", "U3.plan"):
                (staging / name).write_text("first " + name)
        (out / "mine.txt").write_text("the user's")
        run = subprocess.run([sys.executable, "-c", _KILLED_EXPORT, str(out), str(after)], capture_output=True)
        assert run.returncode in (0, 9), run.stderr
        with staged_folder(out, kind="export") as staging:  # the next export: U1 only
            (staging / "U1.plan").write_text("third U1.plan")
        left = sorted(p.name for p in out.iterdir() if not p.name.startswith("."))
        assert left == ["U1.plan", "mine.txt"], (after, left)


def test_a_file_changed_since_the_last_output_is_not_removed_as_its(tmp_path):
    # Files were judged ours by name: a hand-made S3.plan put where the last export wrote
    # one was removed by the next export that wrote no S3.
    out = tmp_path / "out"
    with staged_folder(out, kind="export") as staging:
        for name in ("S1.plan", "S2.plan", "S3.plan", "S4.plan"):
            (staging / name).write_text("first " + name)
    (out / "S3.plan").write_text("the user's own S3")
    changes: dict = {}
    with staged_folder(out, kind="export", changes=changes) as staging:
        (staging / "S1.plan").write_text("second S1.plan")
    assert changes["removed"] == ["S2.plan", "S4.plan"]
    assert (out / "S3.plan").read_text() == "the user's own S3"
    assert "S3.plan" in changes["others"]
    # and a record that keeps no digests (written before records kept them) goes by name
    record = json.loads((out / ".swarmplan-export.json").read_text())
    assert set(record["sha256"]) == {"S1.plan"}
    with staged_folder(out, kind="export") as staging:
        (staging / "S5.plan").write_text("third")
    (out / ".swarmplan-export.json").write_text(json.dumps({"format": record["format"], "files": ["S5.plan"]}))
    with staged_folder(out, kind="export", changes=changes) as staging:
        (staging / "S1.plan").write_text("fourth")
    assert changes["removed"] == ["S5.plan"]
