"""Projection round trip and resolve_scenario on explicit (non-file) fences."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pyproj
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmplan.errors import ScenarioError
from swarmplan.io import from_geographic, resolve_scenario, to_geographic, uses_extensions
from swarmplan.io.geo import local_plane

ROOT = Path(__file__).resolve().parents[2]
BASIC = [ROOT / "src/swarmplan/data/paper_lake.json", ROOT / "examples/paper_lake.json", ROOT / "examples/crossing_fast.json"]


@pytest.fixture
def geo(geo_scenario):
    return resolve_scenario(geo_scenario, Path("."))["geo"]


GEO = {"crs": "EPSG:4326", "local_crs": local_plane(174.15, -35.24)}


@settings(max_examples=60, deadline=None)
@given(st.floats(-25_000, 25_000), st.floats(-25_000, 25_000))
def test_local_round_trip_within_a_centimetre(x, y):
    geo = GEO
    xy = np.array([[x, y]])
    back = from_geographic(to_geographic(xy, geo), geo)
    assert np.abs(back - xy).max() < 0.01


def test_lonlat_round_trip_and_shapes(geo):
    rng = np.random.default_rng(1)
    lonlat = np.column_stack([rng.uniform(174.0, 174.3, 200), rng.uniform(-35.35, -35.1, 200)])
    xy = from_geographic(lonlat, geo)
    assert xy.shape == (200, 2)
    assert np.abs(to_geographic(xy, geo) - lonlat).max() < 1e-9  # ~0.1 mm


def test_local_plane_keeps_distances(geo):
    """Planar distances match geodesic ones to 1e-5 within the scenario area."""
    a, b = (174.10, -35.28), (174.20, -35.20)
    xy = from_geographic([a, b], geo)
    _, _, geodesic = pyproj.Geod(ellps="WGS84").inv(a[0], a[1], b[0], b[1])
    assert abs(np.linalg.norm(xy[1] - xy[0]) / geodesic - 1) < 1e-5


@pytest.mark.parametrize("path", BASIC, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_basic_form_passes_unchanged(path):
    raw = json.loads(path.read_text())
    before = copy.deepcopy(raw)
    out = resolve_scenario(raw, path.parent)
    assert not uses_extensions(raw)
    assert out == raw and out is not raw and raw == before


def test_crs_scenario_becomes_basic_form(geo_scenario):
    raw = copy.deepcopy(geo_scenario)
    out = resolve_scenario(raw, Path("."))
    assert raw == geo_scenario  # input untouched
    assert "crs" not in out
    assert out["geo"]["crs"] == "EPSG:4326"
    assert pyproj.CRS(out["geo"]["local_crs"]).is_projected
    circle = out["domains"]["air"]["keep_out"][0]
    assert circle["radius"] == 400.0
    # the plane is centred on the bounding box of the points: lon 174.15, lat -35.24
    assert abs(circle["center"][0]) < 1e-6 and abs(circle["center"][1] - 1109.4) < 1.0
    start = out["platforms"][0]["start"]
    assert np.allclose(to_geographic([start], out["geo"]), [[174.11, -35.27]], atol=1e-9)
    # resolving again changes nothing
    assert resolve_scenario(out, Path(".")) == out


def test_projected_source_crs(geo_scenario):
    """Points in NZTM (EPSG:2193) land on the same local plane as lon/lat ones."""
    to_nztm = pyproj.Transformer.from_crs("EPSG:4326", "EPSG:2193", always_xy=True)
    raw = copy.deepcopy(geo_scenario)
    raw["crs"] = "EPSG:2193"
    for p in raw["platforms"]:
        p["start"] = list(to_nztm.transform(*p["start"]))
        p["finish"] = list(to_nztm.transform(*p["finish"]))
    for d in raw["domains"].values():
        for f in [d["keep_in"], *d["keep_out"]]:
            if f["type"] == "polygon":
                f["points"] = [list(to_nztm.transform(*q)) for q in f["points"]]
            else:
                f["center"] = list(to_nztm.transform(*f["center"]))
    out = resolve_scenario(raw, Path("."))
    lonlat = to_geographic([out["platforms"][0]["start"]], out["geo"])
    assert np.allclose(lonlat, [[174.11, -35.27]], atol=1e-8)


@pytest.mark.parametrize("crs", ["EPSG:999999", "not a crs", "", 4326])
def test_bad_crs(geo_scenario, crs):
    geo_scenario["crs"] = crs
    with pytest.raises(ScenarioError, match=r"^crs: "):
        resolve_scenario(geo_scenario, Path("."))


def test_malformed_point_names_the_field(geo_scenario):
    geo_scenario["platforms"][1]["finish"] = [174.1]
    with pytest.raises(ScenarioError, match=r"^platforms\[1\]\.finish: must be \[x, y\]"):
        resolve_scenario(geo_scenario, Path("."))
    geo_scenario["platforms"][1]["finish"] = [174.1, -35.2]
    geo_scenario["domains"]["sea"]["keep_out"][0]["points"] = [[1, 2], "x"]
    with pytest.raises(ScenarioError, match=r"^domains\.sea\.keep_out\[0\]\.points: "):
        resolve_scenario(geo_scenario, Path("."))


def test_to_geographic_needs_geo():
    with pytest.raises(ScenarioError, match="geo.local_crs"):
        to_geographic([[0.0, 0.0]], {})
