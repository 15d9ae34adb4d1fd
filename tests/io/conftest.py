"""Fixtures for the io tests (data in io_samples.py)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from io_samples import QGC_PLAN, geo_scenario_dict, hand_plan


@pytest.fixture
def qgc_plan_file(tmp_path) -> Path:
    path = tmp_path / "hand.plan"
    path.write_text(json.dumps(QGC_PLAN, indent=4))
    return path


@pytest.fixture
def geo_scenario() -> dict:
    """A small lon/lat scenario (Bay of Islands) with both domains."""
    return geo_scenario_dict()


@pytest.fixture
def make_plan():
    return hand_plan
