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
from swarmplan.io.geo import to_geographic
from swarmplan.io.geojson import fence_ring_local
from swarmplan.io.schedule import checked_lonlat, mission_route, utc
from swarmplan.scenario import default_kind

_COLORS = ("ff0000ff", "ffff0000", "ff00aa00", "ff00aaff", "ffaa00aa", "ffaaaa00", "ff0055aa", "ff5500ff")


def _text(value) -> str:
    """Characters XML 1.0 can hold (ids are user input)."""
    return re.sub(r"[\x00-\x08\x0b\x0c\x0e-\x1f\ufffe\uffff]", "?", str(value))


def kml_document(scenario: dict, plan: dict, *, base_dir=None, crs: str | None = None,
                 start_time: datetime | None = None) -> str:
    """The KML text written by :func:`export_kml`."""
    import simplekml  # only for this export

    scenario, plan, geo = export_inputs(scenario, plan, base_dir, crs, "KML export")
    kml = simplekml.Kml(name=_text(plan.get("scenario") or scenario.get("name") or "plan"))
    mode = plan.get("constraint_mode") or "polyline"
    fences = kml.newfolder(name="fences")
    for domain in sorted(scenario.get("domains") or {}):
        folder = fences.newfolder(name=_text(domain))
        keep_in, keep_out = written_fences(scenario, domain)
        for kind, k, fence in ([("keep-in", 0, keep_in)] if keep_in else []) + \
                [("keep-out", j, f) for j, f in enumerate(keep_out)]:
            ring = checked_lonlat(to_geographic(fence_ring_local(fence, keep_out=kind == "keep-out"), geo),
                                  f"domains.{domain}.{kind}[{k}]")
            poly = folder.newpolygon(name=f"{_text(domain)} {kind}" + (f" {k}" if kind == "keep-out" else ""),
                                     outerboundaryis=[tuple(p) for p in np.vstack([ring, ring[:1]])])
            if fence["margin_m"] > 0:
                poly.description = f"as written; routes were planned {fence['margin_m']:g} m from it"
            poly.style.linestyle.color = "ff0000ff" if kind == "keep-out" else "ff00ff00"
            poly.style.linestyle.width = 2
            poly.style.polystyle.color = "660000ff" if kind == "keep-out" else "00000000"
    routes = kml.newfolder(name="routes")
    for n, p in enumerate(plan.get("platforms", [])):
        pid = _text(p.get("id"))
        spec = (scenario.get("domains") or {}).get(p.get("domain")) or {}
        air = (spec.get("kind") or default_kind(p.get("domain"))) == "air"
        alt = float(spec.get("altitude_m", 0.0)) if air else 0.0
        route = mission_route(p, mode, lonlat_of=lambda xy: to_geographic(xy, geo))
        coords = [(float(lon), float(lat), alt) for lon, lat in route.lonlat]
        folder = routes.newfolder(name=pid)
        altmode = simplekml.AltitudeMode.relativetoground if air else simplekml.AltitudeMode.clamptoground
        line = folder.newlinestring(name=f"{pid} route", coords=coords, altitudemode=altmode)
        line.description = (f"domain {_text(p.get('domain'))}, departure {route.departure_s:.1f} s, "
                            f"arrival {float(route.arrival_s[-1]):.1f} s, speed {route.speed_mps:.2f} m/s")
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


def export_kml(scenario: dict, plan: dict, path, *, base_dir=None, crs: str | None = None,
               start_time: datetime | None = None) -> Path:
    """Write the plan as KML for Google Earth.

    Parameters
    ----------
    scenario : dict
        Scenario (basic form with ``geo``, or raw with ``crs``: it is resolved).
    plan : dict
        A plan (docs/plan-schema.md).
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
