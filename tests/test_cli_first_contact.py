"""What a newcomer meets first: help text, parser errors, pipes and Ctrl-C at start-up."""

from __future__ import annotations

import os
import re
import subprocess
import sys

import pytest

COMMANDS = ["plan", "check", "report", "export", "import-qgc"]


@pytest.mark.parametrize("command", COMMANDS)
def test_help_shows_no_bool_placeholder_and_lists_choices(cli, command):
    res = cli(command, "-h")
    assert res.returncode == 0, res.stderr
    assert "<bool>" not in res.stdout  # a flag takes no value: `--flyable true` must not look right
    assert "Usage: " in res.stdout
    for flag, choices in {"--algorithm": "[auto|decompose|lshade|sade]",
                          "--time-check": "[continuous|discrete]",
                          "--penalty": "[feasibility|paper]",
                          "--waypoints": "[auto]",
                          "--format": "[qgc|geojson|csv|kml|all]",
                          "--firmware": "[ardupilot|px4]",
                          "--finish": "[none|loiter|land]"}.items():
        if re.search(rf"{flag}\b", res.stdout):
            assert f"{flag} {choices}" in res.stdout, (flag, res.stdout)


@pytest.mark.parametrize("args, words", [
    (["plan", "--bogus"], ["--bogus", "swarmplan plan --help"]),
    (["plan", "--seed", "abc"], ["--seed"]),
    (["nope"], ["nope"]),
    (["plan", "--flyable", "true"], ["true"]),  # a flag given a value: the value is a second scenario
])
def test_parser_errors_are_one_line_with_exit_2(cli, tmp_path, args, words):
    res = cli(*args, "-o", tmp_path / "p.json") if args[0] == "plan" else cli(*args)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:"), res.stderr
    assert all(w in lines[0] for w in words), lines[0]
    assert "Traceback" not in res.stderr and not (tmp_path / "p.json").exists()


def _piped_into_head(args) -> tuple[int, bytes, bytes]:
    """Run ``swarmplan ARGS | head -c 1``: the reader leaves after one byte."""
    env = dict(os.environ, COLUMNS="80", NO_COLOR="1")
    proc = subprocess.Popen([sys.executable, "-m", "swarmplan", *map(str, args)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, env=env)
    first = proc.stdout.read(1)
    proc.stdout.close()  # now every further write to stdout is a broken pipe
    err = proc.stderr.read()
    return proc.wait(timeout=120), first, err


def test_a_reader_that_leaves_early_does_not_change_the_exit_code(tmp_path):
    out = tmp_path / "p.json"
    code, first, err = _piped_into_head(["plan", "-q", "-o", out])
    assert first and b"Traceback" not in err and b"Broken pipe" not in err, err
    import json

    plan = json.loads(out.read_text())  # the plan is written whole
    assert plan["feasible"] and code == 0  # rich's default exits 1: "infeasible" to a caller
    code, _, err = _piped_into_head(["--version"])
    assert code == 0 and not err


def test_ctrl_c_while_starting_is_one_line():
    # Deterministic stand-in for a Ctrl-C during start-up: the interrupt arrives while
    # the entry point imports NumPy (as a real one would, that import takes the time).
    code = ("import builtins, sys\n"
            "real = builtins.__import__\n"
            "def slow(name, *a, **k):\n"
            "    if name == 'numpy':\n"
            "        raise KeyboardInterrupt\n"
            "    return real(name, *a, **k)\n"
            "builtins.__import__ = slow\n"
            "sys.argv = ['swarmplan', 'plan', '-q']\n"
            "from swarmplan.__main__ import main\n"
            "main()\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert res.returncode == 130
    assert res.stderr.strip().splitlines() == ["interrupted while starting: nothing written"]


def test_importing_the_package_loads_no_numerics():
    res = subprocess.run([sys.executable, "-c", "import sys, swarmplan; print(sorted(m for m in sys.modules "
                          "if m.split('.')[0] in ('numpy', 'numba', 'shapely', 'pydantic')))"],
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 0 and res.stdout.strip() == "[]", res.stdout + res.stderr


def test_the_progress_bar_ends_at_the_evaluations_the_plan_used(cli, tmp_path):
    """The bar redraws at most 20 times a second; its last frame still counts every evaluation."""
    import json

    res = cli("plan", "-o", tmp_path / "p.json")
    assert res.returncode == 0, res.stderr
    used = json.loads((tmp_path / "p.json").read_text())["solver"]["evaluations"]
    done, total = map(int, re.findall(r"evaluations (\d+)/(\d+)", res.stderr)[-1])
    assert done == total == used, (res.stderr, used)
