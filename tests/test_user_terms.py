"""Errors and warnings in the user's terms: their coordinates, their likely mistakes."""

from __future__ import annotations

import copy
import warnings

import pytest

import swarmplan
from swarmplan.errors import ScenarioError, ScenarioWarning

from builders import minimal


def _lonlat(lon0=174.1, lat0=-35.2) -> dict:
    """`minimal()` moved to lon/lat near (lon0, lat0): 1 m is about 1e-5 degree."""
    d = minimal()
    to = lambda p: [lon0 + p[0] * 1e-5, lat0 + p[1] * 1e-5]  # noqa: E731
    for pl in d["platforms"]:
        pl["start"], pl["finish"] = to(pl["start"]), to(pl["finish"])
    for dom in d["domains"].values():
        for f in [dom["keep_in"], *dom.get("keep_out", [])]:
            if f["type"] == "polygon":
                f["points"] = [to(p) for p in f["points"]]
            else:
                f["center"] = to(f["center"])
    d["crs"] = "EPSG:4326"
    return d


def _error(d) -> str:
    with pytest.raises(ScenarioError) as info:
        swarmplan.load_scenario(d)
    return str(info.value)


def test_a_geographic_scenario_quotes_points_in_lon_lat():
    d = _lonlat()
    d["platforms"][0]["start"] = [174.1 + 500e-5, -35.2 + 500e-5]  # the centre of the keep-out circle
    msg = _error(d)
    assert msg == "platforms[0].start: (lon 174.10500, lat -35.19500) is inside sea keep_out[0]"
    local = minimal()
    local["platforms"][0]["start"] = [500, 500]
    assert _error(local) == "platforms[0].start: (500.0, 500.0) is inside sea keep_out[0]"


def test_swapped_lon_lat_is_named():
    d = _lonlat()
    for pl in d["platforms"]:
        pl["start"], pl["finish"] = pl["start"][::-1], pl["finish"][::-1]
    for dom in d["domains"].values():
        for f in [dom["keep_in"], *dom.get("keep_out", [])]:
            if f["type"] == "polygon":
                f["points"] = [p[::-1] for p in f["points"]]
            else:
                f["center"] = f["center"][::-1]
    assert "look swapped" in _error(d)
    far = _lonlat()
    far["platforms"][0]["start"] = [200.0, -35.2]
    assert "longitude 200 is outside [-180, 180]" in _error(far) and "swapped" not in _error(far)


def test_degree_like_coordinates_without_a_crs_warn():
    d = _lonlat()
    del d["crs"]
    d["domains"]["sea"]["keep_out"] = []  # a 100 "m" circle would cover this whole 0.01-unit scenario
    with pytest.warns(ScenarioWarning, match=r'look like degrees.*add "crs": "EPSG:4326"'):
        swarmplan.load_scenario(copy.deepcopy(d))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # metre scenarios, like the paper lake, stay quiet
        swarmplan.load_scenario(minimal())
        swarmplan.load_scenario(None)


def test_a_radius_that_looks_like_degrees_warns():
    d = _lonlat()
    d["domains"]["sea"]["keep_out"][0]["radius"] = 0.001
    with pytest.warns(ScenarioWarning, match=r"keep_out\[0\]\.radius: 0.001 m; radii are metres"):
        try:
            swarmplan.load_scenario(d)
        except ScenarioError:
            pass  # a 1 mm keep-out may still fail validation elsewhere; the warning is what is tested
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        swarmplan.load_scenario(_lonlat())


def test_a_margin_that_looks_like_degrees_warns():
    d = _lonlat()
    d["domains"]["sea"]["fence_margin_m"] = 0.0005  # 0.5 mm, or about 56 m meant in degrees
    with pytest.warns(ScenarioWarning, match=r"domains\.sea\.fence_margin_m: 0.0005 m; lengths are metres"):
        swarmplan.load_scenario(d)


@pytest.mark.parametrize("where, wrong, right", [
    (("platforms", 0), "speed_mp", "speed_mps"),
    (("domains", "sea", "keep_out", 0), "radus", "radius"),
    ((), "time_step", "time_step_s"),
    (("solver",), "algoritm", "algorithm"),
    (("domains", "sea"), "keepout", "keep_out"),
])
def test_an_unknown_key_close_to_a_known_one_says_did_you_mean(where, wrong, right):
    d = minimal()
    d["solver"] = {"algorithm": "lshade"}
    node = d
    for k in where:
        node = node[k]
    node[wrong] = node.pop(right)
    msg = _error(d)
    assert msg.endswith(f"{wrong}: is not a known field (did you mean {right!r}?)"), msg


def test_an_unknown_key_far_from_every_known_one_has_no_guess():
    d = minimal()
    d["platforms"][0]["colour"] = "red"
    assert _error(d) == "platforms[0].colour: is not a known field"


def test_the_cli_prints_a_warning_as_one_line(cli, tmp_path):
    import json

    d = _lonlat()
    del d["crs"]
    d["domains"]["sea"]["keep_out"] = []
    f = tmp_path / "deg.json"
    f.write_text(json.dumps(d))
    res = cli("plan", f, "-q", "--max-evaluations", "200", "-o", tmp_path / "p.json")
    warn = [line for line in res.stderr.splitlines() if line.startswith("warning:")]
    assert len(warn) == 1 and "look like degrees" in warn[0], res.stderr
