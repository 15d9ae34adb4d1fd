"""A real S-57 chart: GDAL's sample cell 1B5X02NE.000 (examples/s57_cell, MIT/X like GDAL).

Land, depth areas, point hazards and lines all become fences, nothing is dropped
silently, ``where`` is limited to plain comparisons, and a planned route keeps the
margin from every original chart feature.
"""

from __future__ import annotations

import copy
import json
import math
import warnings
from pathlib import Path

import numpy as np
import pyogrio
import pytest
import shapely

from swarmplan import load_scenario
from swarmplan.errors import ScenarioError
from swarmplan.io import resolve_scenario
from swarmplan.io.geo import transform_xy

HERE = Path(__file__).resolve().parents[2] / "examples" / "s57_cell"
CELL = HERE / "1B5X02NE.000"


@pytest.fixture(scope="module")
def raw() -> dict:
    return json.loads((HERE / "scenario.json").read_text())


def with_sea(raw: dict, **sea) -> dict:
    out = copy.deepcopy(raw)
    out["domains"]["sea"].update(sea)
    return out


def chart_features(layer: str, local_crs: str, where: str | None = None) -> list:
    """The cell's features of a layer on the scenario's local plane, as read by GDAL."""
    _, _, wkb, _ = pyogrio.raw.read(CELL, layer=layer, where=where, columns=[])
    geoms = shapely.from_wkb(wkb)
    return [shapely.transform(g, lambda c: transform_xy(c, "EPSG:4326", local_crs)) for g in geoms]


def area(fences) -> float:
    return sum(shapely.Polygon(f["points"]).area for f in fences)


def test_a_cell_without_layer_lists_its_layers_and_what_they_hold(raw):
    bad = with_sea(raw, keep_in={"type": "file", "path": CELL.name})
    with pytest.raises(ScenarioError) as err:
        resolve_scenario(bad, HERE)
    msg = str(err.value)
    assert msg.startswith("domains.sea.keep_in.layer: 1B5X02NE.000 has 12 layers with geometry, name one")
    for listed in ("LNDARE (areas)", "DEPARE (areas)", "COALNE (lines)", "SBDARE (points, areas)", "SOUNDG (points)"):
        assert listed in msg
    assert "DSID" not in msg and "\n" not in msg  # the dataset record has no geometry


def test_land_depth_areas_points_and_lines_all_become_fences(raw):
    report = []
    out = resolve_scenario(raw, HERE, report=report)
    local = out["geo"]["local_crs"]
    land, shallow, seabed, coast = report[1:]
    assert (land["layers"], land["areas"], land["keep_out"]) == (["LNDARE"], 1, 1)
    # DEPARE: 4 areas (DRVAL1 -5, 0, 2, 5); the two shallower than 2 m become one keep-out
    assert (shallow["features"], shallow["areas"], shallow["keep_out"]) == (2, 2, 1)
    assert (seabed["points"], seabed["areas"]) == (1, 1)
    assert (coast["layers"], coast["lines"]) == (["COALNE", "SLCONS"], 2)
    keep_outs = out["domains"]["sea"]["keep_out"]
    assert len(keep_outs) == 1 + 1 + 2 + 1
    assert all(f["applied_margin_m"] == 5 for f in keep_outs)
    # the shallow keep-out covers both shallow depth areas, grown by the margin
    depare = chart_features("DEPARE", local, "DRVAL1 < 2")
    shallow_fence = shapely.Polygon(keep_outs[1]["points"])
    assert shallow_fence.contains(shapely.buffer(shapely.union_all(depare), 5.0))  # inscribed arcs
    # the seabed point: a disc of at least buffer_m + margin = 15 m around it
    (point,) = [g for g in chart_features("SBDARE", local) if g.geom_type == "Point"]
    disc = next(shapely.Polygon(f["points"]) for f in keep_outs[2:4] if shapely.Polygon(f["points"]).contains(point))
    assert disc.contains(point.buffer(15.0, quad_segs=32)) and disc.area < math.pi * 17**2
    # the coastline and the pier: strips of 5 + 5 m either side
    strip = shapely.Polygon(keep_outs[4]["points"])
    for line in chart_features("COALNE", local) + chart_features("SLCONS", local):
        assert strip.contains(line.buffer(10.0, quad_segs=16))


def test_deep_enough_depth_areas_make_the_keep_in(raw):
    """``safe_depth_m`` on a keep-in: the union of the depth areas at least that deep."""
    report = []
    keep_in = {"type": "file", "path": CELL.name, "layer": "DEPARE", "safe_depth_m": 2.0, "fence_margin_m": 0}
    out = resolve_scenario(with_sea(raw, keep_in=keep_in, keep_out=[]), HERE, report=report)
    deep = shapely.union_all(chart_features("DEPARE", out["geo"]["local_crs"], "DRVAL1 >= 2"))
    got = shapely.Polygon(out["domains"]["sea"]["keep_in"]["points"])
    assert report[0]["features"] == 2 and got.symmetric_difference(deep).area < 1e-3 * deep.area
    # 5 m draft: only the 5-10 m area is deep enough, and the USV's start is not in it
    keep_in["safe_depth_m"] = 5.0
    with pytest.raises(ScenarioError, match=r"^platforms\[0\]\.(start|finish): .* outside the sea keep-in"):
        load_scenario(resolve_scenario(with_sea(raw, keep_in=keep_in, keep_out=[]), HERE))


@pytest.mark.parametrize(
    "change, match",
    [
        ({"layer": "SBDARE", "buffer_m": None},
         r"^domains\.sea\.keep_out\[0\]\.buffer_m: needed for the 1 point and 0 line features of SBDARE"),
        ({"layer": "SOUNDG", "buffer_m": 0}, r"^domains\.sea\.keep_out\[0\]\.buffer_m: must be > 0 for point"),
        ({"layer": "LNDARE", "where": "OBJL = 1"},
         r"^domains\.sea\.keep_out\[0\]: no keep-out from 1B5X02NE\.000 \(LNDARE\): no feature passed where; "
         r"mark it \"optional\": true"),
        ({"layer": "DEPARE", "safe_depth_m": -10},
         r"^domains\.sea\.keep_out\[0\]\.safe_depth_m: must be a number >= 0"),
        ({"layer": "DEPARE", "safe_depth_m": -0.0, "where": "DRVAL1 > 100"}, r"no feature passed where and safe_depth_m"),
        ({"layer": "LNDARE", "safe_depth_m": 2}, r"^domains\.sea\.keep_out\[0\]\.depth_field: no field 'DRVAL1' in layer LNDARE"),
        ({"layer": "LNDARE", "min_area_m2": 1e9}, r"all 1 polygons are below min_area_m2 = 1e\+09"),
        ({"layer": "LNDARE", "where": "abs(OBJL) > 1"}, r"\.where: function calls such as abs\(\.\.\.\) are not allowed"),
        ({"layer": "LNDARE", "where": "OBJL = 71; DROP TABLE LNDARE"}, r"\.where: unexpected '; DROP TABLE'"),
        ({"layer": "LNDARE", "where": "OBJL IN (SELECT 1)"}, r"\.where: 'SELECT' is not a field of layer LNDARE"),
        ({"layer": "LNDARE", "where": "OBJL = 71 -- comment"}, r"\.where: unexpected '-- comment'|\.where: 'comment'"),
        ({"layer": "LNDARE", "where": "(" * 17 + "OBJL = 71" + ")" * 17}, r"\.where: more than 16 nested parentheses"),
        ({"layer": "LNDARE", "where": "OBJL = 71 OR " * 50 + "OBJL = 1"}, r"\.where: longer than 500 characters"),
        ({"layer": "LNDARE", "where": "(OBJL = 71"}, r"\.where: unbalanced parentheses"),
        ({"layer": "LNDARE", "optional": "yes"}, r"\.optional: must be true or false"),
    ],
)
def test_keep_outs_that_would_vanish_or_run_wild_are_refused(raw, change, match):
    fence = {"type": "file", "path": CELL.name, **change}
    fence = {k: v for k, v in fence.items() if v is not None}
    with pytest.raises(ScenarioError, match=match):
        resolve_scenario(with_sea(raw, keep_out=[fence]), HERE)


def _sbdare(raw, where, **extra):
    report = []
    fence = {"type": "file", "path": CELL.name, "layer": "SBDARE", "where": where, **extra}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = resolve_scenario(with_sea(raw, keep_out=[fence]), HERE, report=report)
    assert not [w for w in caught if "OGR_G_Area" in str(w.message)]  # GDAL's note on a point's area stays inside
    (stats,) = [r for r in report if r.get("layers") == ["SBDARE"]]
    return out["domains"]["sea"]["keep_out"], stats


def test_where_may_use_ogr_special_fields_on_a_mixed_s57_layer(raw):
    """SBDARE holds a point and an area: OGR_GEOMETRY, OGR_GEOM_AREA and FID pick one."""
    local = load_scenario(HERE / "scenario.json").geo["local_crs"]
    (point,) = [g for g in chart_features("SBDARE", local) if g.geom_type == "Point"]
    (area,) = [g for g in chart_features("SBDARE", local) if g.geom_type == "Polygon"]
    (disc,), stats = _sbdare(raw, "OGR_GEOMETRY='POINT'", buffer_m=10)
    assert (stats["features"], stats["points"], stats["areas"]) == (1, 1, 0)
    disc = shapely.Polygon(disc["points"])
    assert disc.contains(point) and not disc.intersects(area) and disc.area < math.pi * 20**2
    for where in ("OGR_GEOMETRY = 'POLYGON'", "OGR_GEOM_AREA > 0", '"OGR_GEOMETRY" <> \'POINT\' AND FID >= 0'):
        (grown,), stats = _sbdare(raw, where)  # no buffer_m needed: no point is read
        assert (stats["features"], stats["points"], stats["areas"]) == (1, 0, 1), where
        assert shapely.Polygon(grown["points"]).covers(area) and not shapely.Polygon(grown["points"]).contains(point)
    fid = int(pyogrio.raw.read(CELL, layer="SBDARE", columns=[], return_fids=True)[1][0])
    _, stats = _sbdare(raw, f"FID = {fid}", buffer_m=10)
    assert stats["features"] == 1
    # still bounded: no functions, no other special field, the same length
    for where, match in (("OGR_GEOM_AREA > abs(0)", r"function calls such as abs"),
                         ("OGR_GEOM_WKT LIKE '%POINT%'", r"'OGR_GEOM_WKT' is not a field of layer SBDARE \(fields: RCID"),
                         ("OGR_GEOMETRY = 'POINT' OR " * 25 + "FID = 1", r"longer than 500 characters")):
        with pytest.raises(ScenarioError, match=r"^domains\.sea\.keep_out\[0\]\.where: .*" + match):
            _sbdare(raw, where, buffer_m=10)


def test_an_optional_source_may_give_nothing_and_the_report_says_so(raw):
    report = []
    fence = {"type": "file", "path": CELL.name, "layer": "LNDARE", "where": "OBJL = 1", "optional": True}
    out = resolve_scenario(with_sea(raw, keep_out=[fence]), HERE, report=report)
    assert out["domains"]["sea"]["keep_out"] == []
    assert report[1]["note"] == "optional source gave no keep-out: no feature passed where"
    # a plain comparison is run: the land's object class is 71
    fence.update(where="OBJL = 71 AND NOT (RCID IS NULL)", optional=False)
    assert len(resolve_scenario(with_sea(raw, keep_out=[fence]), HERE)["domains"]["sea"]["keep_out"]) == 1
    with pytest.raises(ScenarioError, match=r"keep_in\.optional: only a keep-out can be optional"):
        resolve_scenario(with_sea(raw, keep_in={**raw["domains"]["sea"]["keep_in"], "optional": True}), HERE)


def test_a_planned_route_keeps_the_margin_from_every_chart_hazard(raw):
    from swarmplan import plan

    sc = load_scenario(HERE / "scenario.json")
    local = sc.geo["local_crs"]
    p = sc.platforms[0]
    straight = shapely.LineString([p.start, p.finish])
    (point,) = [g for g in chart_features("SBDARE", local) if g.geom_type == "Point"]
    assert straight.distance(point) < 10 + 5  # the straight line runs over the seabed point
    result = plan(sc, seed=1, population=24, generations=40)
    assert result.feasible
    assert result.fence_margins_m == {"sea": {"keep_in": 5.0, "keep_out": [5.0] * 5}}
    route = shapely.LineString(result.platforms[0]["path"])
    clear = 5.0 - 0.01  # the margin, less the checker's rounding
    hazards = (chart_features("LNDARE", local) + chart_features("DEPARE", local, "DRVAL1 < 2")
               + [g for g in chart_features("SBDARE", local) if g.geom_type == "Polygon"])
    for g in hazards:
        assert route.distance(g) >= clear
    assert route.distance(point) >= 10 + clear
    for line in chart_features("COALNE", local) + chart_features("SLCONS", local):
        assert route.distance(line) >= 5 + clear
    coverage = shapely.union_all(chart_features("M_COVR", local))
    assert coverage.exterior.distance(route) >= clear and coverage.contains(route)
    assert np.isfinite(result.att_s)
