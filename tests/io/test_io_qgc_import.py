"""Faithful QGroundControl fence import: the firmware's inclusion rule, QGC's loader rules
for old and empty fences, breach return and rally points kept, and a fences file that
works exactly as ``import-qgc`` says."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest
import shapely
from io_samples import QGC_PLAN

from swarmplan import load_scenario
from swarmplan.errors import ScenarioError
from swarmplan.io import import_qgc_fences, read_fence_record, resolve_scenario
from swarmplan.io.qgc_import import firmware_rule

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "qgc_fence"
# A second inclusion square overlapping the first (174.10..174.20 x -35.28..-35.20) on its east half.
EAST = {"inclusion": True, "version": 1,
        "polygon": [[-35.22, 174.15], [-35.22, 174.25], [-35.30, 174.25], [-35.30, 174.15]]}


def plan_with(tmp_path, firmware: int | None = 12, extra=(), name="x.plan", **top) -> Path:
    data = copy.deepcopy(QGC_PLAN)
    if firmware is None:
        del data["mission"]["firmwareType"]
    else:
        data["mission"]["firmwareType"] = firmware
    data["geoFence"]["polygons"].extend(copy.deepcopy(list(extra)))
    data.update(top)
    path = tmp_path / name
    path.write_text(json.dumps(data))
    return path


def lonlat_bounds(fence: dict):
    return shapely.Polygon(fence["points"]).bounds


@pytest.mark.parametrize(
    "firmware, rule, bounds",
    [
        (3, "intersection", (174.15, -35.28, 174.20, -35.22)),  # ArduPilot: inside every one
        (12, "union", (174.10, -35.30, 174.25, -35.20)),  # PX4: inside any one
        (0, "union", (174.10, -35.30, 174.25, -35.20)),  # generic: PX4's rule
        (None, "union", (174.10, -35.30, 174.25, -35.20)),
    ],
)
def test_inclusion_fences_combine_by_the_firmware_rule(tmp_path, firmware, rule, bounds):
    record = read_fence_record(plan_with(tmp_path, firmware, [EAST]))
    assert record["inclusion_rule"] == rule and record["inclusion_fences"] == 2
    assert record["firmware"] == {3: "ArduPilot", 12: "PX4", 0: "generic", None: "unknown"}[firmware]
    # 2e-5 deg: the fences are combined on a plane, where a 9 km edge bows by a metre
    assert lonlat_bounds(record["keep_in"]) == pytest.approx(bounds, abs=2e-5)
    assert firmware_rule(firmware)[0] == rule


def test_the_rule_can_be_chosen_and_an_empty_intersection_is_refused(tmp_path):
    path = plan_with(tmp_path, 3, [EAST])
    union = import_qgc_fences(path, inclusion="union")["keep_in"]
    assert lonlat_bounds(union) == pytest.approx((174.10, -35.30, 174.25, -35.20), abs=2e-5)
    far = {**EAST, "polygon": [[-35.10, 174.30], [-35.10, 174.40], [-35.15, 174.40]]}
    with pytest.raises(ScenarioError, match=r"x\.plan: geoFence: the 2 inclusion fences do not overlap, so their "
                                            r"intersection \(ArduPilot's rule\) is empty"):
        read_fence_record(plan_with(tmp_path, 3, [far]))
    with pytest.raises(ScenarioError, match=r"^inclusion: 'both' is not one of union, intersection"):
        read_fence_record(path, inclusion="both")


def test_a_domain_chooses_the_rule_of_its_qgc_fence(tmp_path, geo_scenario):
    plan_with(tmp_path, 3, [EAST])
    raw = copy.deepcopy(geo_scenario)
    raw["platforms"] = [p for p in raw["platforms"] if p["domain"] == "sea"]
    raw["domains"]["sea"] = {"qgc_fence": "x.plan", "fence_margin_m": 0}
    raw["platforms"][0].update(start=[174.16, -35.27], finish=[174.19, -35.23])
    sea = resolve_scenario(raw, tmp_path)["domains"]["sea"]
    assert sea["qgc"]["inclusion_rule"] == "intersection" and sea["qgc"]["firmware"] == "ArduPilot"
    narrow = shapely.Polygon(sea["keep_in"]["points"]).area
    raw["domains"]["sea"]["qgc_fence"] = {"path": "x.plan", "inclusion": "union"}
    sea = resolve_scenario(raw, tmp_path)["domains"]["sea"]
    assert sea["qgc"]["inclusion_rule"] == "union" and shapely.Polygon(sea["keep_in"]["points"]).area > 2 * narrow
    raw["domains"]["sea"]["qgc_fence"] = {"path": "x.plan", "rule": "union"}
    with pytest.raises(ScenarioError, match=r"^domains\.sea\.qgc_fence\.rule: unknown key"):
        resolve_scenario(raw, tmp_path)


@pytest.mark.parametrize("fence, note", [
    ({}, "geoFence has no version: ignored, as QGroundControl ignores it"),  # as another project writes it
    ({"polygon": [], "version": 1}, "geoFence is version 1: ignored, as QGroundControl ignores it"),  # QGC < 3.3
])
def test_old_and_empty_fences_are_ignored_as_qgc_does(tmp_path, fence, note):
    """QGC's GeoFenceController::load returns with no fences for a geoFence without a
    version or of version 1 (as in QGC's own SectionTest.plan)."""
    record = read_fence_record(plan_with(tmp_path, 12, geoFence=fence))
    assert record["keep_in"] is None and record["keep_out"] == []
    assert any(n.startswith(note) for n in record["notes"])
    assert record["firmware"] == "PX4"


def test_a_fence_that_gives_nothing_is_refused_unless_optional(tmp_path, geo_scenario):
    data = copy.deepcopy(QGC_PLAN)
    data["geoFence"] = {}
    (tmp_path / "empty.plan").write_text(json.dumps(data))
    raw = copy.deepcopy(geo_scenario)
    raw["domains"]["air"]["qgc_fence"] = "empty.plan"
    with pytest.raises(ScenarioError, match=r"^domains\.air\.qgc_fence: empty\.plan gives no fence \(geoFence has no "
                                            r"version: ignored.*\"optional\": true"):
        resolve_scenario(raw, tmp_path)
    raw["domains"]["air"]["qgc_fence"] = {"path": "empty.plan", "optional": True}
    air = resolve_scenario(raw, tmp_path)["domains"]["air"]
    assert len(air["keep_out"]) == 1  # the domain's own circle, nothing added


def test_breach_return_and_rally_points_are_kept(tmp_path, geo_scenario):
    data = copy.deepcopy(QGC_PLAN)
    data["geoFence"]["breachReturn"] = [-35.21, 174.13, 60]
    (tmp_path / "f.plan").write_text(json.dumps(data))
    record = read_fence_record(tmp_path / "f.plan")
    assert record["breach_return"] == [174.13, -35.21, 60.0]
    assert record["rally_points"] == [[174.13, -35.22, 50.0]]
    raw = copy.deepcopy(geo_scenario)
    raw["domains"]["air"] = {"altitude_m": 300, "qgc_fence": "f.plan"}
    sc = load_scenario(resolve_scenario(raw, tmp_path))
    qgc = sc.domains["air"].qgc
    assert qgc["breach_return"] == [174.13, -35.21, 60.0] and qgc["rally_points"] == [[174.13, -35.22, 50.0]]
    assert qgc["source"] == "f.plan" and qgc["fence_margin_m"] == 5.0
    data["rallyPoints"] = {"version": 1, "points": [[-35.22, 174.13, 50]]}
    (tmp_path / "old.plan").write_text(json.dumps(data))
    record = read_fence_record(tmp_path / "old.plan")
    assert record["rally_points"] == [] and "rallyPoints version 1: ignored" in record["notes"][0]


def test_import_qgc_says_the_rule_and_its_file_works_as_it_says(cli, tmp_path):
    """The message of import-qgc is followed to the letter: plan and check with the file."""
    source = plan_with(tmp_path, 3, [EAST], name="ardu.plan")
    res = cli("import-qgc", source, "-o", tmp_path / "fences.json")
    assert res.returncode == 0, res.stderr
    said = " ".join(res.stdout.split())
    assert "a keep-in from 2 inclusion fences (rule: intersection; ArduPilot (firmwareType 3) intersects" in said
    assert 'Use it in a domain as "qgc_fence": "fences.json"' in said and "5 m margin" in said
    written = json.loads((tmp_path / "fences.json").read_text())
    assert written["format"] == "swarmplan-fences" and written["inclusion_rule"] == "intersection"
    assert written["rally_points"] == [[174.13, -35.22, 50.0]] and written["fence_margin_m"] == 5.0
    scenario = json.loads((EXAMPLE / "scenario.json").read_text())
    scenario["domains"]["air"]["qgc_fence"] = "fences.json"
    scenario["platforms"] = [{"id": "A1", "domain": "air", "start": [174.16, -35.27], "finish": [174.19, -35.23],
                              "speed_mps": 18.0, "min_turn_radius_m": 60, "safety_radius_m": 30, "waypoints": 2}]
    (tmp_path / "scenario.json").write_text(json.dumps(scenario))
    res = cli("plan", tmp_path / "scenario.json", "-o", tmp_path / "plan.json", "-q", "--generations", "20",
              "--population", "16")
    assert res.returncode == 0, res.stdout + res.stderr
    assert "fence margins: air: keep-in 5 m, keep-outs 5 m" in res.stdout
    res = cli("check", tmp_path / "scenario.json", tmp_path / "plan.json")
    assert res.returncode == 0 and "note" not in res.stderr
    # asking for the other rule from a fences file is refused: it was combined already
    with pytest.raises(ScenarioError, match=r"^inclusion: fences\.json was combined by intersection"):
        read_fence_record(tmp_path / "fences.json", inclusion="union")


def test_a_fences_file_whose_points_carry_an_altitude_reads_the_same_fence(cli, tmp_path):
    # [lon, lat, alt] points are allowed in a fences file; they were reshaped two values at a
    # time, so a keep-in of 4 vertices became 6 points of mixed longitudes, latitudes and heights.
    source = plan_with(tmp_path, 3, [EAST], name="ardu.plan")
    assert cli("import-qgc", source, "-o", tmp_path / "fences.json").returncode == 0
    written = json.loads((tmp_path / "fences.json").read_text())
    tall = copy.deepcopy(written)
    tall["keep_in"]["points"] = [[*p, 50.0] for p in tall["keep_in"]["points"]]
    for f in tall["keep_out"]:
        if f["type"] == "polygon":
            f["points"] = [[*p, 50.0] for p in f["points"]]
        else:
            f["center"] = [*f["center"], 50.0]
    (tmp_path / "tall.json").write_text(json.dumps(tall))
    scenario = json.loads((EXAMPLE / "scenario.json").read_text())
    scenario["platforms"] = [{"id": "A1", "domain": "air", "start": [174.16, -35.27], "finish": [174.19, -35.23],
                              "speed_mps": 18.0, "min_turn_radius_m": 60, "safety_radius_m": 30, "waypoints": 2}]
    loaded = []
    for name in ("fences.json", "tall.json"):
        scenario["domains"]["air"]["qgc_fence"] = name
        (tmp_path / "scenario.json").write_text(json.dumps(scenario))
        loaded.append(load_scenario(tmp_path / "scenario.json").domains["air"])
    assert loaded[1].keep_in == loaded[0].keep_in and loaded[1].keep_out == loaded[0].keep_out


def test_import_qgc_of_an_empty_fence_says_how_to_use_it(cli, tmp_path):
    res = cli("import-qgc", plan_with(tmp_path, 12, geoFence={}), "-o", tmp_path / "f.json")
    assert res.returncode == 0
    assert "note: geoFence has no version: ignored" in res.stderr
    assert '"qgc_fence": {"path": "f.json", "optional": true}' in " ".join(res.stdout.split())
    res = cli("import-qgc", tmp_path / "x.plan", "-o", tmp_path / "g.json", "--inclusion", "all")
    assert res.returncode == 2 and "--inclusion: 'all' is not one of intersection, union" in res.stderr
