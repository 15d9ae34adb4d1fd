"""KML (Google Earth) export of a plan: routes, fences, start and finish, times.

Written with ``simplekml``. One folder per vehicle holds its route as a LineString
(the mission's waypoints, see :func:`swarmplan.io.schedule.mission_route`; aircraft at
their domain's altitude above ground, boats clamped to the sea), a start and a finish
placemark, and, with a start time, a ``gx:Track`` (one ``when`` per waypoint) and a
TimeSpan from departure to arrival, so Google Earth's time slider replays the
schedule. One folder per domain holds its fences as written, before their margins
(as the QGroundControl export writes them), as polygons: the keep-in as an outline,
keep-outs filled; circles as 64-gons (containing the disc for a keep-out,
inside it for a keep-in, as in the GeoJSON export).
"""

from __future__ import annotations

import re
from datetime import datetime
from pathlib import Path

import numpy as np

from swarmplan.files import write_text_atomic
from swarmplan.io._common import export_inputs, written_fences
from swarmplan.io.geo import lonlat_ring, to_geographic
from swarmplan.io.geojson import fence_ring_local
from swarmplan.io.schedule import checked_lonlat, mission_route, utc

_COLORS = ("ff0000ff", "ffff0000", "ff00aa00", "ff00aaff", "ffaa00aa", "ffaaaa00", "ff0055aa", "ff5500ff")


def _text(value) -> str:
    """Characters XML 1.0 can hold (ids are user input)."""
    return re.sub(r"[\x00-\x08\x0b\x0c\x0e-\x1f\ufffe\uffff]", "?", str(value))


def kml_document(scenario: dict, plan, *, base_dir=None, crs: str | None = None,
                 start_time: datetime | None = None, routes: dict | None = None) -> str:
    """The KML text written by :func:`export_kml`; ``routes`` {id: MissionRoute}, the
    missions' own routes when they are exported beside it (their chords may have been
    tightened to keep a fence's margin), else each checked vehicle's at 0.5 m."""
    import simplekml  # only for this export

    flown = dict(routes or {})  # (``routes`` names the KML folder below)
    scenario, mission, geo = export_inputs(scenario, plan, base_dir, crs, "KML export")
    verdict = "" if mission.feasible else " (NOT FEASIBLE)"
    kml = simplekml.Kml(name=_text(mission.name) + verdict)
    if not mission.feasible:
        kml.document.description = _text(mission.warning())
    fences = kml.newfolder(name="fences")
    for domain in sorted(scenario.get("domains") or {}):
        folder = fences.newfolder(name=_text(domain))
        keep_in, keep_out = written_fences(scenario, domain)
        for kind, k, fence in ([("keep-in", 0, keep_in)] if keep_in else []) + \
                [("keep-out", j, f) for j, f in enumerate(keep_out)]:
            # every point (KML viewers need not draw a side straight in lon/lat)
            ring = checked_lonlat(lonlat_ring(fence_ring_local(fence, keep_out=kind == "keep-out"), geo, merge=False),
                                  f"domains.{domain}.{kind}[{k}]")
            poly = folder.newpolygon(name=f"{_text(domain)} {kind}" + (f" {k}" if kind == "keep-out" else ""),
                                     outerboundaryis=[tuple(p) for p in np.vstack([ring, ring[:1]])])
            if fence["margin_m"] > 0:
                poly.description = f"as written; routes were planned {fence['margin_m']:g} m from it"
            poly.style.linestyle.color = "ff0000ff" if kind == "keep-out" else "ff00ff00"
            poly.style.linestyle.width = 2
            poly.style.polystyle.color = "660000ff" if kind == "keep-out" else "00000000"
    routes = kml.newfolder(name="routes")
    for n, v in enumerate(mission.vehicles):
        pid = _text(v.id)
        route = flown.get(v.id) or mission_route(v, mission.constraint_mode, geo=geo)
        coords = [(float(lon), float(lat), v.altitude_m) for lon, lat in route.lonlat]
        folder = routes.newfolder(name=pid)
        altmode = simplekml.AltitudeMode.clamptoground if v.surface else simplekml.AltitudeMode.relativetoground
        line = folder.newlinestring(name=f"{pid} route{verdict}", coords=coords, altitudemode=altmode)
        line.description = (f"domain {_text(v.domain)}, departure {route.departure_s:.1f} s, "
                            f"arrival {float(route.arrival_s[-1]):.1f} s, speed {route.speed_mps:.2f} m/s"
                            + ("" if mission.feasible else "; the plan is NOT FEASIBLE as checked"))
        line.style.linestyle.color = _COLORS[n % len(_COLORS)]
        line.style.linestyle.width = 3
        for label, point, t in (("start", coords[0], route.departure_s), ("finish", coords[-1], route.arrival_s[-1])):
            mark = folder.newpoint(name=f"{pid} {label}", coords=[point], altitudemode=altmode)
            mark.description = f"{label} at {float(t):.1f} s" + (f" ({utc(start_time, t)})" if start_time else "")
        if start_time is not None:
            line.timespan.begin = utc(start_time, route.departure_s)
            line.timespan.end = utc(start_time, route.arrival_s[-1])
            track = folder.newgxtrack(name=f"{pid} track", altitudemode=altmode)
            track.newwhen([utc(start_time, t) for t in route.arrival_s])
            track.newgxcoord(coords)
    return kml.kml()


def export_kml(scenario: dict, plan, path, *, base_dir=None, crs: str | None = None,
               start_time: datetime | None = None) -> Path:
    """Write the plan as KML for Google Earth.

    Parameters
    ----------
    scenario : dict
        Scenario (basic form with ``geo``, or raw with ``crs``: it is resolved).
    plan : Mission, or a plan (docs/plan-schema.md), checked against the scenario
        (:func:`swarmplan.io._common.as_mission`): every number is the check's. An
        infeasible plan's document and route names end in "(NOT FEASIBLE)".
    path : str or Path
        Output ``.kml`` file; written atomically.
    base_dir : Path, optional
        Where a raw scenario's chart files are.
    crs : str, optional
        For a scenario without ``geo``: the CRS its local metres are in.
    start_time : datetime, optional
        UTC of the plan's t = 0: adds TimeSpans and a gx:Track per vehicle.

    Returns
    -------
    Path
        ``path``. Coordinates are lon, lat, altitude (metres above ground).
    """
    return write_text_atomic(path, kml_document(scenario, plan, base_dir=base_dir, crs=crs, start_time=start_time))
