"""A side straight in lon/lat is not straight on the local plane: it bows from the chord
between its ends by about ``L**2 tan(lat) / 8R`` (425 m for the 112 km sides below, at 60
degrees north). Autopilots enforce a fence and fly a leg straight in lon/lat, and GeoJSON
draws them so: the planner must check fences given in lon/lat along their lon/lat sides,
and the exports must write a checked leg or side so that, read straight in lon/lat, it is
still the checked one."""

from __future__ import annotations

import json

import numpy as np
import pytest
import shapely
import swarmplan
from io_samples import hand_plan
from shapely.geometry import LineString, Point, Polygon

from swarmplan.io import export_qgc_plans, from_geographic, resolve_scenario
from swarmplan.io.geo import EDGE_TOLERANCE_M

KEEP_IN = [[9.0, 59.6], [11.0, 59.6], [11.0, 60.4], [9.0, 60.4]]


def _scenario() -> dict:
    return {
        "name": "north-sea", "crs": "EPSG:4326", "time_step_s": 5.0,
        "domains": {"sea": {"keep_in": {"type": "polygon", "points": KEEP_IN}, "keep_out": []}},
        "communication_range_m": {"sea-sea": 50000},
        "platforms": [{"id": "S1", "domain": "sea", "start": [9.2, 60.0], "finish": [10.8, 60.0],
                       "speed_mps": 10.0, "min_turn_radius_m": 40, "safety_radius_m": 20, "waypoints": 1}],
    }


def _side(a, b, geo, n=4001) -> np.ndarray:
    """A side straight in lon/lat, densely, on the local plane."""
    u = np.linspace(0.0, 1.0, n)[:, None]
    return from_geographic(np.asarray(a) + u * (np.subtract(b, a)), geo)


def test_a_lon_lat_fence_is_checked_along_its_lon_lat_sides(tmp_path):
    sc = resolve_scenario(_scenario(), tmp_path)
    geo = sc["geo"]
    ring = Polygon(sc["domains"]["sea"]["keep_in"]["points"])
    for a, b in zip(KEEP_IN, KEEP_IN[1:] + KEEP_IN[:1]):
        side = _side(a, b, geo)
        assert shapely.distance(shapely.points(side), ring.exterior).max() <= EDGE_TOLERANCE_M + 1e-6
    # Half-way along the north side (60.4 N), 100 m south of the chord between its corners:
    # 325 m north of the fence as drawn and enforced, so outside it.
    corners = from_geographic([KEEP_IN[2], KEEP_IN[3]], geo)
    chord = LineString(corners)
    mid = np.asarray(chord.interpolate(0.5, normalized=True).coords[0])
    outside = Point(mid + [0.0, -100.0])
    true_side = LineString(_side(KEEP_IN[2], KEEP_IN[3], geo))
    assert true_side.distance(Point(mid)) > 400.0  # the bow the chord would miss
    assert not ring.contains(outside)


def test_an_exported_mission_flies_the_checked_legs_when_read_straight_in_lon_lat(tmp_path):
    sc = resolve_scenario(_scenario(), tmp_path)
    plan = hand_plan(sc)
    paths = export_qgc_plans(sc, plan, tmp_path / "out", schedule=False, firmware="ardupilot")
    doc = json.loads(next(p for p in paths if p.suffix == ".plan").read_text())
    items = [i["params"][4:6] for i in doc["mission"]["items"] if i["command"] in (16, 19)]
    lonlat = np.asarray(items)[:, ::-1]
    checked = LineString(plan["platforms"][0]["path"])
    flown = np.vstack([_side(a, b, sc["geo"], 201) for a, b in zip(lonlat[:-1], lonlat[1:])])
    # 45 km legs at 60 N: straight in lon/lat between the corners they bow by ~70 m
    assert shapely.distance(shapely.points(flown), checked).max() <= 0.5
    assert len(items) > 3
    # the fence keeps the four corners it was given (the points put into its sides to
    # check it are on its lon/lat lines: not written)
    (fence,) = doc["geoFence"]["polygons"]
    written = np.asarray(fence["polygon"])[:, ::-1]
    assert len(written) == 4
    assert all(np.abs(written - c).max(axis=1).min() < 1e-7 for c in KEEP_IN)


def test_a_chart_in_lon_lat_is_checked_along_its_lon_lat_sides(tmp_path):
    import pyogrio

    path = tmp_path / "water.gpkg"
    pyogrio.raw.write(path, geometry=shapely.to_wkb([Polygon(KEEP_IN)]), field_data=[np.array(["sea"], dtype=object)],
                      fields=["name"], layer="water", driver="GPKG", geometry_type="Polygon", crs="EPSG:4326")
    raw = _scenario()
    raw["domains"]["sea"]["keep_in"] = {"type": "file", "path": path.name, "layer": "water", "margin_m": 0,
                                        "simplify_m": 0}
    sc = resolve_scenario(raw, tmp_path)
    ring = Polygon(sc["domains"]["sea"]["keep_in"]["points"])
    for a, b in zip(KEEP_IN, KEEP_IN[1:] + KEEP_IN[:1]):
        side = _side(a, b, sc["geo"])
        assert shapely.distance(shapely.points(side), ring.exterior).max() <= EDGE_TOLERANCE_M + 1e-6


def test_a_side_across_the_antimeridian_is_followed_the_short_way():
    # 179.9 E to 179.9 W is an 11 km side, not one around the globe (a metric scenario
    # exported with --crs may sit there).
    from swarmplan.io.geo import WGS84, follow_edges, local_plane, transform_xy

    plane = local_plane(180.0, 60.0)
    ends = np.array([[179.9, 60.0], [-179.9, 60.0]])
    for straight in ("other", "local"):
        xy, lonlat, _ = follow_edges(transform_xy(ends, WGS84, plane), ends, plane, WGS84, straight=straight,
                                     closed=False)
        assert 10 < len(xy) < 100 and np.all(np.abs(lonlat[:, 0]) >= 179.9 - 1e-9)
        assert np.hypot(*np.diff(xy, axis=0).T).sum() < 11_200.0
    u = np.linspace(0.0, 0.2, 201)
    side = transform_xy(np.column_stack([(179.9 + u + 180.0) % 360.0 - 180.0, np.full_like(u, 60.0)]), WGS84, plane)
    xy = follow_edges(transform_xy(ends, WGS84, plane), ends, plane, WGS84, straight="other", closed=False)[0]
    assert shapely.distance(shapely.points(side), LineString(xy)).max() <= EDGE_TOLERANCE_M + 1e-6


def test_a_fence_is_checked_where_the_autopilot_stores_its_vertices(tmp_path):
    # MAVLink's MISSION_ITEM_INT carries positions as integers of 1e-7 degree (QGC truncates:
    # up to 1.1 cm off the file's 1e-9): the export measures the fence and the route so stored.
    from swarmplan.io.qgc import STORED_DEG, _written, stored
    from swarmplan.io.geo import to_geographic

    sc = resolve_scenario(_scenario(), tmp_path)
    geo = sc["geo"]
    corners = np.asarray(KEEP_IN) + [3.7e-8, -2.1e-8]  # off the 1e-7 degree grid
    read, count = _written(geo, False)(from_geographic(corners, geo))
    assert count == 4
    lonlat = to_geographic(read, geo)
    for c in corners:
        k = int(np.argmin(np.abs(lonlat - c).max(axis=1)))
        grid = lonlat[k] / STORED_DEG
        assert np.abs(grid - np.round(grid)).max() < 1e-4  # as stored, not as computed
        assert 0 < np.abs(lonlat[k] - c).max() < STORED_DEG and (np.abs(lonlat[k]) <= np.abs(c)).all()  # toward 0
    assert np.array_equal(stored(stored(corners)), stored(corners))


def test_a_pair_the_check_passes_is_not_broken_by_its_missions_legs_as_flown(tmp_path):
    # S2 waits at its start 40.3 m south of S1's 45 km leg (40 m needed) while S1 passes.
    # Read straight in lon/lat (a parallel: south of the plane's chord), S1's leg split for
    # 0.5 m bows one piece 0.47 m south right there: flown, the pair came 39.8 m apart.
    # The export now checks each pair as flown.
    from swarmplan.io.qgc import ARC_TOLERANCES_M, mission_route

    raw = _scenario()
    raw["platforms"].append({**raw["platforms"][0], "id": "S2", "start": [9.3, 59.9], "finish": [9.3, 59.8]})
    raw["communication_range_m"] = {"sea-sea": 200000}
    sc = resolve_scenario(raw, tmp_path)
    geo = sc["geo"]
    a, b = (np.asarray(sc["platforms"][0][k], dtype=float) for k in ("start", "finish"))
    mid = (a + b) / 2
    pieces = 12  # S1's first leg at 0.5 m: 67 m of bow in 12 pieces of 0.47 m
    p = a + (mid - a) * 0.5 / pieces - [0.0, 40.3]  # by the middle of its first piece
    sc["platforms"][1].update(start=p.tolist(), finish=(p - [0.0, 2000.0]).tolist())
    plan = {"platforms": [{"id": "S1", "path": [a.tolist(), mid.tolist(), b.tolist()]},
                          {"id": "S2", "path": [p.tolist(), (p - [0.0, 1000.0]).tolist(), (p - [0.0, 2000.0]).tolist()]}]}
    checked = swarmplan.check(sc, plan)
    assert checked.feasible and checked.pairs[0]["min_distance_m"] == pytest.approx(40.3, abs=1e-6)
    from swarmplan.planner import checked_mission

    coarse = mission_route(checked_mission(sc, plan).vehicles[0], geo=geo, tolerance_m=ARC_TOLERANCES_M[0])
    assert len(coarse.xy) == 2 * pieces + 1  # the split this case is built on
    paths = export_qgc_plans(sc, plan, tmp_path / "out", schedule=False, firmware="ardupilot")
    doc = json.loads(next(q for q in paths if q.name.startswith("S1")).read_text())
    items = np.asarray([i["params"][4:6] for i in doc["mission"]["items"] if i["command"] in (16, 19)])[:, ::-1]
    items = np.trunc(items / 1e-7) * 1e-7  # as the autopilot stores them (QGC truncates)
    flown = np.vstack([_side(u, v, geo, 2001) for u, v in zip(items[:-1], items[1:])])
    assert shapely.distance(shapely.points(flown), Point(p)).min() >= 40.0 - 0.02
    assert len(items) > 2 * pieces + 1  # S1 got its route at a finer tolerance
