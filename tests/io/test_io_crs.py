"""CRS sanity: only horizontal CRSs, and lon/lat within their ranges (one line, the field named)."""

from __future__ import annotations

import pytest

from builders import minimal
from io_samples import geo_scenario_dict
from swarmplan import ScenarioError, load_scenario
from swarmplan.io import export_geojson


def _refused(call) -> str:
    with pytest.raises(ScenarioError) as info:
        call()
    assert "\n" not in str(info.value)
    return str(info.value)


def _geo(change=None) -> dict:
    d = geo_scenario_dict()
    if change:
        change(d)
    return d


ENGINEERING = ('ENGCRS["site",EDATUM["d"],CS[Cartesian,2],AXIS["x",east,LENGTHUNIT["metre",1]],'
               'AXIS["y",north,LENGTHUNIT["metre",1]]]')

CRS_REFUSALS = [
    ("geocentric", lambda d: d.update(crs="EPSG:4978"), "crs: 'EPSG:4978' is a geocentric CRS"),
    ("geocentric-proj", lambda d: d.update(crs="+proj=geocent +datum=WGS84 +type=crs"), "is a geocentric CRS"),
    ("vertical", lambda d: d.update(crs="EPSG:5703"), "crs: 'EPSG:5703' is a vertical CRS"),
    ("engineering", lambda d: d.update(crs=ENGINEERING), "is an engineering CRS"),
    ("longitude", lambda d: d["platforms"][0].update(start=[200.0, -35.27]),
     "platforms[0].start: longitude 200 is outside [-180, 180]"),
    ("latitude", lambda d: d["domains"]["air"]["keep_in"]["points"][2].__setitem__(1, 95.0),
     "domains.air.keep_in.points[2]: latitude 95 is outside [-90, 90]"),
    ("longitude-circle", lambda d: d["domains"]["air"]["keep_out"][0].update(center=[-180.5, -35.23]),
     "domains.air.keep_out[0].center: longitude -180.5 is outside [-180, 180]"),
]


@pytest.mark.parametrize("change, message", [r[1:] for r in CRS_REFUSALS], ids=[r[0] for r in CRS_REFUSALS])
def test_crs_sanity(change, message):
    assert message in _refused(lambda: load_scenario(_geo(change)))


def test_a_compound_crs_with_a_horizontal_part_is_accepted():
    sc = load_scenario(_geo(lambda d: d.update(crs="EPSG:4326+5773")))
    assert sc.geo["crs"] == "EPSG:4326+5773"


def test_export_refuses_a_geocentric_crs(tmp_path):
    local = minimal()
    plan = {"platforms": [{"id": p["id"], "path": [p["start"], p["finish"]]} for p in local["platforms"]]}
    with pytest.raises(ScenarioError, match=r"^crs: 'EPSG:4978' is a geocentric CRS"):
        export_geojson(local, plan, tmp_path / "p.geojson", crs="EPSG:4978")
    assert not (tmp_path / "p.geojson").exists()


@pytest.mark.parametrize("geo, message", [
    ({"crs": "EPSG:4326", "local_crs": "EPSG:4978"}, "geo.local_crs: 'EPSG:4978' is a geocentric CRS"),
    ({"crs": "EPSG:4326"}, "geo.local_crs: is required (the local plane's CRS)"),
    ({"crs": "EPSG:5703", "local_crs": "EPSG:32760"}, "geo.crs: 'EPSG:5703' is a vertical CRS"),
])
def test_a_resolved_geo_block_is_checked_before_any_work(geo, message):
    d = minimal()
    d["geo"] = geo
    assert _refused(lambda: load_scenario(d)).startswith(message)


def test_a_resolved_scenario_loads_again():
    sc = load_scenario(geo_scenario_dict())
    assert load_scenario(sc.to_dict()) == sc
