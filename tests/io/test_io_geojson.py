"""GeoJSON export validated against the RFC 7946 rules it relies on; CSV; atomic writes."""

from __future__ import annotations

import json
import stat
from pathlib import Path

import numpy as np
import pyproj
import pytest

from swarmplan.errors import ScenarioError
from swarmplan.io import export_geojson, export_schedule_csv, resolve_scenario, to_geographic
from swarmplan.io._common import as_mission


def _position(pos):
    assert isinstance(pos, list) and len(pos) in (2, 3), pos
    lon, lat = pos[:2]
    assert -180 <= lon <= 180 and -90 <= lat <= 90, pos


def _ring(ring):
    assert len(ring) >= 4 and ring[0] == ring[-1], "linear rings are closed, >= 4 positions"
    for pos in ring:
        _position(pos)
    xy = np.asarray(ring)
    return 0.5 * np.sum(xy[:-1, 0] * xy[1:, 1] - xy[1:, 0] * xy[:-1, 1])  # > 0: CCW


def validate_rfc7946(doc: dict) -> None:
    """The RFC 7946 rules used by the exporter (sec. 3, 3.1.6, 3.2, 3.3, 4)."""
    assert doc["type"] == "FeatureCollection" and isinstance(doc["features"], list)
    assert "crs" not in doc, "RFC 7946 removed the crs member"
    for f in doc["features"]:
        assert f["type"] == "Feature" and isinstance(f["properties"], dict)
        g = f["geometry"]
        if g["type"] == "LineString":
            assert len(g["coordinates"]) >= 2
            for pos in g["coordinates"]:
                _position(pos)
        elif g["type"] == "Polygon":
            exterior, *holes = g["coordinates"]
            assert _ring(exterior) > 0, "exterior ring counter-clockwise"
            assert all(_ring(h) < 0 for h in holes), "holes clockwise"
        else:
            raise AssertionError(f"unexpected geometry {g['type']}")


@pytest.fixture
def exported(tmp_path, geo_scenario, make_plan):
    scenario = resolve_scenario(geo_scenario, Path("."))
    plan = make_plan(scenario)
    path = export_geojson(scenario, plan, tmp_path / "plan.geojson")
    return json.loads(path.read_text()), scenario, plan, path


def test_geojson_validates(exported):
    doc, scenario, plan, _ = exported
    validate_rfc7946(doc)
    kinds = [f["properties"]["kind"] for f in doc["features"]]
    assert kinds == ["path", "path", "keep_in", "keep_out", "keep_in", "keep_out"]
    path = doc["features"][0]
    assert path["geometry"]["type"] == "LineString"
    assert {"id", "domain", "departure_s", "arrival_s", "length_m", "travel_time_s"} <= set(path["properties"])
    expected = to_geographic(plan["platforms"][0]["path"], scenario["geo"])
    assert np.abs(np.asarray(path["geometry"]["coordinates"]) - expected).max() < 1e-7


def test_circle_fence_as_polygon(exported):
    doc, *_ = exported
    (circle,) = [f for f in doc["features"] if f["properties"].get("shape") == "circle"]
    assert circle["properties"]["domain"] == "air" and circle["properties"]["radius_m"] == 400.0
    ring = np.asarray(circle["geometry"]["coordinates"][0])
    assert len(ring) == 65
    lon0, lat0 = circle["properties"]["center"]
    _, _, dist = pyproj.Geod(ellps="WGS84").inv(np.full(64, lon0), np.full(64, lat0), ring[:-1, 0], ring[:-1, 1])
    # a keep-out: circumscribed, so a vehicle that avoids the polygon avoids the disc
    assert circle["properties"]["kind"] == "keep_out"
    assert np.allclose(dist, 400.0 / np.cos(np.pi / 64), atol=0.05)


def test_local_scenario_refused_without_crs(tmp_path, make_plan):
    lake = json.loads((Path(__file__).resolve().parents[2] / "src/swarmplan/data/paper_lake.json").read_text())
    plan = make_plan(lake)
    with pytest.raises(ScenarioError, match=r"^geo: GeoJSON \(RFC 7946, WGS84 only\) needs geographic"):
        export_geojson(lake, plan, tmp_path / "x.geojson")
    assert not (tmp_path / "x.geojson").exists()
    # with the CRS the local metres are in, it works (here: pretend NZTM)
    shifted = json.loads(json.dumps(lake))
    doc = json.loads(export_geojson(shifted, plan, tmp_path / "x.geojson", crs="EPSG:2193").read_text())
    validate_rfc7946(doc)
    with pytest.raises(ScenarioError, match=r"^crs: unknown CRS"):
        export_geojson(lake, plan, tmp_path / "y.geojson", crs="EPSG:0")


def test_schedule_csv_and_atomic_writes(tmp_path, exported):
    _, scenario, plan, geojson_path = exported
    plan["platforms"][0]["speed_mps"] = 1.0  # a file's numbers are never exported: the check's are
    path = export_schedule_csv(as_mission(scenario, plan), tmp_path / "schedule.csv")
    lines = path.read_text().splitlines()
    assert lines[0] == "id,domain,departure_s,arrival_s,travel_time_s,length_m,speed_mps,plan_feasible"
    first = dict(zip(lines[0].split(","), lines[1].split(",")))
    assert float(first["speed_mps"]) == pytest.approx(10.0)  # the scenario's speed, as checked
    # no temp files left behind, files readable by others like any new file
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plan.geojson", "schedule.csv"]
    assert stat.S_IMODE(path.stat().st_mode) & stat.S_IRGRP
