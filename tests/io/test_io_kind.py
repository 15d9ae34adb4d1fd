"""A domain's kind (surface or air), not its name, decides boat vs aircraft; the bound's circle polygons
(the polygons themselves: tests/test_fences.py)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
import shapely

import swarmplan
from swarmplan import ScenarioError
from swarmplan.bound import _fence_polygon
from swarmplan.io import export_qgc_plans, resolve_scenario
from swarmplan.report import map_figure, write_report
from swarmplan.report.data import build_report_data
from swarmplan.scenario import Circle, default_kind


def _renamed(scenario: dict, names: dict, kinds: dict | None = None) -> dict:
    """The scenario with its domains renamed (and given kinds)."""
    out = json.loads(json.dumps(scenario))
    out["domains"] = {names[d]: spec for d, spec in out["domains"].items()}
    for d, kind in (kinds or {}).items():
        out["domains"][d]["kind"] = kind
    out["communication_range_m"] = {"-".join(names[x] for x in k.split("-")): v
                                    for k, v in out["communication_range_m"].items()}
    for p in out["platforms"]:
        p["domain"] = names[p["domain"]]
    return out


def test_kind_defaults_from_the_name_and_can_be_stated(geo_scenario):
    assert [default_kind(n) for n in ("sea", "Water", "surface", "USV", "air", "boats", "land")] == \
        ["surface"] * 4 + ["air"] * 3
    sc = swarmplan.load_scenario(geo_scenario)
    assert {d: spec.kind for d, spec in sc.domains.items()} == {"air": "air", "sea": "surface"}
    named = swarmplan.load_scenario(_renamed(geo_scenario, {"air": "drones", "sea": "boats"}, {"boats": "surface"}))
    assert {d: spec.kind for d, spec in named.domains.items()} == {"drones": "air", "boats": "surface"}
    assert named.to_dict()["domains"]["boats"]["kind"] == "surface"  # written out, so exports see it
    flipped = swarmplan.load_scenario(_renamed(geo_scenario, {"air": "air", "sea": "sea"}, {"sea": "air"}))
    assert flipped.domains["sea"].kind == "air"


def test_a_bad_kind_is_one_line_naming_the_field(geo_scenario):
    bad = _renamed(geo_scenario, {"air": "air", "sea": "boats"}, {"boats": "boat"})
    with pytest.raises(ScenarioError) as info:
        swarmplan.load_scenario(bad)
    assert str(info.value) == "domains.boats.kind: must be 'surface' or 'air' (got 'boat')"


def test_freely_named_domains_plan_export_and_draw_by_kind(tmp_path, geo_scenario, make_plan):
    raw = _renamed(geo_scenario, {"air": "drones", "sea": "boats"}, {"boats": "surface", "drones": "air"})
    sc = swarmplan.load_scenario(raw)
    result = swarmplan.plan(sc, generations=3, population=12)
    assert [p["domain"] for p in result.platforms] == ["boats", "drones"]
    assert all(len(p["path_lonlat"]) == len(p["path"]) for p in result.platforms)

    boat, drone = (json.loads(p.read_text())
                   for p in export_qgc_plans(sc.to_dict(), result.to_dict(), tmp_path / "qgc", schedule=False)
                   if p.suffix == ".plan")
    def altitudes(doc):  # of the position items
        return {i["params"][6] for i in doc["mission"]["items"] if i["command"] in (16, 19, 22)}

    assert boat["mission"]["vehicleType"] == 11 and altitudes(boat) == {0.0}
    assert drone["mission"]["vehicleType"] == 1 and altitudes(drone) == {300.0}
    # the raw form (kind written, names free) exports the same way
    raw_boat = json.loads(export_qgc_plans(raw, make_plan(resolve_scenario(raw, Path("."))),
                                           tmp_path / "raw", schedule=False)[0].read_text())
    assert raw_boat["mission"]["vehicleType"] == 11

    data = build_report_data(sc.to_dict(), result.to_dict())
    assert data.kinds == {"boats": "surface", "drones": "air"}
    ax = map_figure(data).axes[0]
    styles = {a.get_gid(): a.get_linestyle() for a in ax.get_lines() if (a.get_gid() or "").startswith("path:")}
    assert styles == {"path:S1": "--", "path:A1": "-"}  # USVs dashed, UAVs solid
    labels = [t.get_text() for t in ax.figure.legends[0].get_texts()]  # the map legend is the figure's
    assert "S1 (USV)" in labels and "A1 (UAV)" in labels and "boats keep-in (USV)" in labels
    assert len(write_report(sc.to_dict(), result.to_dict(), tmp_path / "rep", gif=False, html=True)) >= 5


def test_a_surface_kind_is_a_boat_whatever_the_name(tmp_path, geo_scenario, make_plan):
    # the name says "air", the kind says surface: the kind wins
    raw = _renamed(geo_scenario, {"air": "air", "sea": "sea"}, {"air": "surface"})
    plans = [p for p in export_qgc_plans(raw, make_plan(resolve_scenario(raw, Path("."))), tmp_path, schedule=False)
             if p.suffix == ".plan"]
    assert {json.loads(p.read_text())["mission"]["vehicleType"] for p in plans} == {11}


def test_the_bound_keeps_its_64_sided_polygons():
    c = Circle(type="circle", center=(10.0, 20.0), radius=500.0)
    grown = shapely.Point(c.center).buffer(c.radius / math.cos(math.pi / 64), quad_segs=16)
    assert _fence_polygon(c, grow=True).equals_exact(grown, 0.0)
    assert _fence_polygon(c, grow=False).equals_exact(shapely.Point(c.center).buffer(c.radius, quad_segs=16), 0.0)
