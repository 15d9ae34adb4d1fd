"""Outputs that cannot or must not be written are refused before any work (exit 2, one line)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
LAKE = ROOT / "examples" / "paper_lake.json"


def _run(*args, cwd):
    return subprocess.run([sys.executable, "-m", "swarmplan.cli", *args], capture_output=True, text=True, cwd=cwd,
                          timeout=120)


@pytest.mark.parametrize("target, message", [
    ("adir", "is a directory; give a file name"),
    ("missing/plan.json", "folder missing does not exist"),
    ("afile/plan.json", "afile is not a folder"),
    ("lake.json", "is an input of this run"),
])
def test_plan_refuses_a_bad_output_before_searching(tmp_path, target, message):
    (tmp_path / "adir").mkdir()
    (tmp_path / "afile").write_text("x")
    lake = tmp_path / "lake.json"
    lake.write_bytes(LAKE.read_bytes())
    before = lake.read_bytes()
    run = _run("plan", str(lake), "-q", "-o", target, "--max-evaluations", "100000000", cwd=tmp_path)
    assert run.returncode == 2, run.stderr
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in run.stderr
    assert lake.read_bytes() == before  # the input is untouched


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_a_fifo_is_never_replaced(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    run = _run("plan", "-q", "-o", str(fifo), cwd=tmp_path)
    assert run.returncode == 2 and "is not a regular file" in run.stderr
    assert fifo.exists() and not fifo.is_file()


def test_import_qgc_refuses_to_overwrite_its_input(tmp_path):
    src = tmp_path / "fence.plan"
    src.write_bytes((ROOT / "examples" / "qgc_fence" / "fence.plan").read_bytes())
    before = src.read_bytes()
    run = _run("import-qgc", str(src), "-o", str(src), cwd=tmp_path)
    assert run.returncode == 2 and "is an input of this run" in run.stderr
    assert src.read_bytes() == before


@pytest.mark.parametrize("command", ["report", "export"])
def test_report_and_export_refuse_a_file_as_their_folder(tmp_path, command):
    (tmp_path / "afile").write_text("x")
    run = _run(command, "nonexistent-plan.json", "-o", "afile", cwd=tmp_path)
    assert run.returncode == 2 and "is a file, not a folder" in run.stderr
