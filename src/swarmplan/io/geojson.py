"""GeoJSON (RFC 7946) export of a plan's paths and its scenario's fences (as written).

RFC 7946 fixes the CRS to WGS84 lon/lat and removed the ``crs`` member, so a
local-plane-only scenario cannot be written as is: :func:`export_geojson` refuses
it with a ScenarioError unless the caller names the CRS the local metres are in
(``crs="EPSG:2193"`` say), in which case positions are transformed from it.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import shapely
from shapely.geometry import Polygon

from swarmplan.fences import INNER, OUTER, as_polygon
from swarmplan.files import write_text_atomic
from swarmplan.io._common import export_inputs, written_fences
from swarmplan.io.geo import lonlat_ring, to_geographic
from swarmplan.io.schedule import mission_route

#: Decimal places of a position: 1e-7 degree is about 1 cm.
COORD_DECIMALS = 7
#: Vertices of a circle fence written as a polygon.
CIRCLE_VERTICES = 64


def _positions(lonlat) -> list[list[float]]:
    return np.round(np.asarray(lonlat, dtype=float), COORD_DECIMALS).tolist()


def fence_ring_local(fence: dict, *, keep_out: bool) -> np.ndarray:
    """A fence's boundary on the local plane, shape (n, 2) metres, not closed.

    Circles become regular polygons of CIRCLE_VERTICES vertices, on the safe side
    for a vehicle that obeys the polygon: a keep-out's polygon contains the disc
    (circumscribed), a keep-in's lies inside it (inscribed).
    """
    if fence["type"] == "circle":
        poly = as_polygon(fence, OUTER if keep_out else INNER, sides=CIRCLE_VERTICES)
        return np.asarray(poly.exterior.coords)[:-1]
    return np.asarray(fence["points"], dtype=float)


def _polygon_geometry(ring_lonlat: np.ndarray) -> dict:
    """GeoJSON Polygon, exterior ring closed and counter-clockwise (right-hand rule)."""
    ring = shapely.orient_polygons(Polygon(ring_lonlat)).exterior
    return {"type": "Polygon", "coordinates": [_positions(ring.coords)]}


def _fence_features(scenario: dict, geo: dict) -> list[dict]:
    features = []
    for domain in sorted(scenario.get("domains") or {}):
        keep_in, keep_out = written_fences(scenario, domain)
        fences = ([("keep_in", 0, keep_in)] if keep_in else []) + [("keep_out", j, f) for j, f in enumerate(keep_out)]
        for kind, index, fence in fences:
            props = {"kind": kind, "domain": domain, "index": index, "shape": fence["type"],
                     "margin_m": fence["margin_m"]}
            if fence["type"] == "circle":
                props["radius_m"] = float(fence["radius"])
                props["center"] = _positions(to_geographic([fence["center"]], geo))[0]
            ring = fence_ring_local(fence, keep_out=kind == "keep_out")
            geometry = _polygon_geometry(lonlat_ring(ring, geo))
            features.append({"type": "Feature", "geometry": geometry, "properties": props})
    return features


def _path_features(mission, geo: dict, routes: dict | None = None) -> list[dict]:
    features = []
    for v in mission.vehicles:
        props = {"kind": "path", "id": v.id, "domain": v.domain, "departure_s": v.departure_s,
                 "arrival_s": v.arrival_s, "travel_time_s": v.travel_time_s, "length_m": v.length_m,
                 "speed_mps": v.speed_mps, "plan_feasible": mission.feasible}
        # The route the vehicle flies, as the KML draws it: in flyable mode the checked flown
        # path (its arcs as chords), not the polyline's corners.
        route = (routes or {}).get(v.id) or mission_route(v, mission.constraint_mode, geo=geo)
        coords = _positions(route.lonlat)
        if mission.scenario.layered:  # altitude layers: each position's z, metres above ground
            props["altitude_m"] = v.altitude_m
            coords = [[*c, v.altitude_m] for c in coords]
        geometry = {"type": "LineString", "coordinates": coords}
        features.append({"type": "Feature", "geometry": geometry, "properties": props})
    return features


def geojson_dict(scenario: dict, plan, *, base_dir=None, crs: str | None = None, routes: dict | None = None) -> dict:
    """The FeatureCollection written by :func:`export_geojson` (``routes``: as for
    :func:`swarmplan.io.kml.kml_document`)."""
    scenario, mission, geo = export_inputs(scenario, plan, base_dir, crs, "GeoJSON (RFC 7946, WGS84 only)")
    doc = {"type": "FeatureCollection",
           "features": _path_features(mission, geo, routes) + _fence_features(scenario, geo)}
    # A foreign member (RFC 7946 section 6.1): readers that know it see the verdict.
    doc["swarmplan"] = {"scenario": mission.name, "feasible": mission.feasible, "warning": mission.warning()}
    return doc


def export_geojson(scenario: dict, plan, path, *, base_dir=None, crs: str | None = None) -> Path:
    """Write paths and fences as an RFC 7946 FeatureCollection.

    Parameters
    ----------
    scenario : dict
        Scenario (basic form with ``geo``, or raw with ``crs``: it is resolved).
    plan : Mission, or a plan (docs/plan-schema.md), checked against the scenario
        (:func:`swarmplan.io._common.as_mission`): every number is the check's.
    path : str or Path
        Output file; written atomically.
    base_dir : Path, optional
        Where a raw scenario's chart files are (default: current directory).
    crs : str, optional
        For a scenario without ``geo``: the CRS its local metres are in. Without
        it such a scenario is refused (RFC 7946 allows WGS84 only).

    Returns
    -------
    Path
        ``path``. Features: one LineString per platform route (the path's points; in flyable
        mode the flown path, arcs as chords within 0.5 m, as the KML draws it) (properties
        ``kind="path"``, ``id``, ``domain``, ``departure_s``, ``arrival_s``,
        ``travel_time_s``, ``length_m``, ``speed_mps``, ``plan_feasible``), then one Polygon per
        fence as written, before its margin (``kind`` keep_in/keep_out, ``domain``,
        ``index``, ``shape``, ``margin_m``: the margin routes were planned to keep from
        it, for a chart's fence the part of its margin taken out, m' (docs/export.md); circles
        as 64-gons with ``radius_m`` and ``center``, circumscribed for keep-outs
        and inscribed for keep-ins, so obeying the polygon obeys the circle).
        Rings are closed, exterior counter-clockwise; positions [lon, lat]
        rounded to 1e-7 degree. The foreign member ``swarmplan`` holds the
        scenario's name, ``feasible`` and a ``warning`` (null when feasible).

    Raises
    ------
    ScenarioError
        No ``geo`` and no ``crs``; bad ``crs``.
    """
    return write_text_atomic(path, geojson_text(scenario, plan, base_dir=base_dir, crs=crs))


def geojson_text(scenario: dict, plan, *, base_dir=None, crs: str | None = None, routes: dict | None = None) -> str:
    """The text :func:`export_geojson` writes (JSON, no NaN or Infinity)."""
    return json.dumps(geojson_dict(scenario, plan, base_dir=base_dir, crs=crs, routes=routes), allow_nan=False) + "\n"
