"""Shared fixtures for the core tests (scenarios, the CLI runner)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
from hypothesis import settings

import swarmplan
from builders import minimal, notched

# CI runs the property tests derandomized, so a green run stays green; locally they
# explore new examples each run (use --hypothesis-seed to repeat one).
settings.register_profile("ci", derandomize=True, database=None)
if os.environ.get("CI"):
    settings.load_profile("ci")


@pytest.fixture(scope="session")
def lake():
    """The built-in paper lake."""
    return swarmplan.load_scenario(None)


@pytest.fixture(scope="session")
def notched_sc():
    return swarmplan.load_scenario(notched())


@pytest.fixture
def minimal_dict():
    return minimal()


def run_cli(*args, cwd=None, timeout=120) -> subprocess.CompletedProcess:
    """``swarmplan ARGS`` in a fresh interpreter, through the real entry point (real exit
    code, real stderr)."""
    env = dict(os.environ, COLUMNS="80", NO_COLOR="1")
    return subprocess.run([sys.executable, "-m", "swarmplan", *map(str, args)], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=timeout)


@pytest.fixture
def cli():
    return run_cli
