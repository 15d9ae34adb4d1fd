"""The one JSON/YAML reader and the one atomic writer (swarmplan.files)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

import swarmplan
from swarmplan import ScenarioError
from swarmplan.files import atomic_path, read_mapping
from swarmplan.io import import_qgc_fences


def _bad_files(tmp_path: Path, suffix: str) -> list[tuple[Path, str]]:
    """(file, expected message after '<path>: ') for every way a file can be unusable."""
    folder = tmp_path / f"folder{suffix}"
    folder.mkdir()
    latin1 = tmp_path / f"latin1{suffix}"
    latin1.write_bytes(b'{"name": "caf\xe9"}')
    broken = tmp_path / f"broken{suffix}"
    broken.write_text('{\n "a": 1,\n "b": \n}')
    empty = tmp_path / f"empty{suffix}"
    empty.write_text(" \n\t\n")
    listed = tmp_path / f"list{suffix}"
    listed.write_text("[1, 2]")
    return [
        (tmp_path / f"missing{suffix}", "file not found"),
        (folder, "is a directory, not a"),
        (latin1, "not a text file (not UTF-8)"),
        (broken, "not valid JSON (line 4"),
        (empty, "file is empty"),
        (listed, "the top level must be a mapping"),
    ]


READERS = {
    "scenario": lambda p: swarmplan.load_scenario(p),
    "plan": lambda p: swarmplan.Plan.read(p),
    "qgc": lambda p: import_qgc_fences(p),
}


@pytest.mark.parametrize("reader", sorted(READERS))
def test_every_reader_refuses_bad_files_in_one_line(tmp_path, reader):
    suffix = ".plan" if reader == "qgc" else ".json"
    for path, problem in _bad_files(tmp_path, suffix):
        with pytest.raises(ScenarioError) as info:
            READERS[reader](path)
        msg = str(info.value)
        assert msg.startswith(f"{path}: {problem}"), msg
        assert "\n" not in msg


def test_directory_message_names_what_was_expected(tmp_path):
    with pytest.raises(ScenarioError, match=r"is a directory, not a QGroundControl plan file$"):
        read_mapping(tmp_path, what="QGroundControl plan")


def test_unreadable_file(tmp_path, monkeypatch):
    f = tmp_path / "locked.json"
    f.write_text("{}")

    def denied(self, *a, **k):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(Path, "open", denied)  # chmod does not stop root
    with pytest.raises(ScenarioError, match=r"locked\.json: cannot read \(Permission denied\)$"):
        read_mapping(f)


def test_yaml_errors_have_the_line(tmp_path):
    f = tmp_path / "s.yaml"
    f.write_text("name: x\nplatforms: [1, 2\n")
    with pytest.raises(ScenarioError, match=r"s\.yaml: not valid YAML at line 3"):
        read_mapping(f)
    f.write_text("- 1\n- 2\n")
    with pytest.raises(ScenarioError, match="the top level must be a mapping"):
        read_mapping(f)
    f.write_text("a: 1\n")
    assert read_mapping(f) == {"a": 1}
    (tmp_path / "p.plan").write_text('{"fileType": "Plan"}')
    assert read_mapping(tmp_path / "p.plan") == {"fileType": "Plan"}  # not YAML: JSON


def test_import_qgc_of_a_directory_is_one_line_and_exit_2(cli, tmp_path):
    out = tmp_path / "fences.json"
    res = cli("import-qgc", tmp_path, "-o", out)
    assert res.returncode == 2
    assert res.stderr.count("\n") == 1 and "Traceback" not in res.stderr
    assert re.match(rf"error: {re.escape(str(tmp_path))}: is a directory", res.stderr)
    assert not out.exists()


class _Boom(Exception):
    pass


@pytest.mark.parametrize("error", [_Boom, KeyboardInterrupt])
def test_an_interrupted_write_leaves_the_old_file(tmp_path, error):
    target = tmp_path / "plan.json"
    old = b'{"old": true}\n'
    target.write_bytes(old)
    with pytest.raises(error):
        with atomic_path(target) as tmp:
            tmp.write_text('{"new": tru', encoding="utf-8")  # half written
            assert tmp.parent == target.parent and tmp.exists()
            raise error()
    assert target.read_bytes() == old
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plan.json"]


def test_a_completed_write_replaces_the_file(tmp_path):
    target = tmp_path / "sub" / "fig.png"
    with atomic_path(target) as tmp:
        assert tmp.suffix == ".png"  # writers that pick the format by name still do
        tmp.write_bytes(b"new")
    assert target.read_bytes() == b"new"
    assert [p.name for p in target.parent.iterdir()] == ["fig.png"]
