"""Regenerate the Bay of Islands chart from the LINZ coastline that nzgeom ships.

Contains data sourced from the LINZ Data Service licensed for reuse under CC BY 4.0
(NZ Coastlines and Islands Polygons, Topo 1:50k, layer 51153).

Run from anywhere (needs ``pip install nzgeom``, i.e. swarmplan's ``demo`` extra)::

    python examples/bay_of_islands/make_chart.py

It writes ``bay_of_islands_land.gpkg`` next to this file: the land polygons of the
area, clipped with a 1 km pad around the scenario's area of interest and lightly
simplified (5 m) in the chart's own CRS (NZTM2000, EPSG:2193), so that the
scenario still exercises reprojection, clipping, margin, island removal and the
final simplification. It then resolves ``scenario.json`` and prints fence and
vertex counts and a straight-line sanity check of the platforms.
"""

from __future__ import annotations

import json
import time
from importlib.resources import files
from pathlib import Path

import geopandas as gpd
import numpy as np
import pyogrio
import pyproj
import shapely

HERE = Path(__file__).resolve().parent
CHART = HERE / "bay_of_islands_land.gpkg"
LAYER = "land"
NZTM = "EPSG:2193"
#: Area of interest of the scenario (lon/lat) and the pad kept around it (degrees).
AOI = (174.05, -35.30, 174.25, -35.18)
PAD_DEG = 0.01
#: Light simplification of the stored chart (metres, NZTM); the scenario simplifies more.
FILE_SIMPLIFY_M = 8.0
#: Rocks smaller than this are not worth storing (the scenario drops far bigger).
FILE_MIN_AREA_M2 = 200.0


def nzgeom_chart_path() -> Path:
    """The LINZ 1:50k coastline GeoPackage inside the nzgeom package.

    ``nzgeom.coastlines.get_NZ_coastlines(bbox=...)`` reads all 9139 features and
    reprojects them; reading the same file with a bbox filter is much faster.
    """
    return Path(str(files("nzgeom.data").joinpath("coastlines/nz-coastlines-and-islands-polygons-topo-150k.gpkg")))


def vertices(geoms) -> int:
    """Vertices of (multi)polygons, closing points not counted."""
    total = 0
    for geom in geoms:
        for poly in shapely.get_parts(geom):
            total += sum(len(r.coords) - 1 for r in (poly.exterior, *poly.interiors))
    return total


def extract() -> gpd.GeoDataFrame:
    """Land of the padded area of interest, clipped and lightly simplified (NZTM)."""
    lo_lon, lo_lat, hi_lon, hi_lat = AOI
    box = shapely.segmentize(shapely.box(lo_lon - PAD_DEG, lo_lat - PAD_DEG, hi_lon + PAD_DEG, hi_lat + PAD_DEG), 0.005)
    to_nztm = pyproj.Transformer.from_crs("EPSG:4326", NZTM, always_xy=True)
    box_nztm = shapely.transform(box, lambda c: np.column_stack(to_nztm.transform(c[:, 0], c[:, 1])))
    src = nzgeom_chart_path()
    raw = pyogrio.read_dataframe(src, bbox=box_nztm.bounds, columns=["name"])
    print(f"source: {src.name}: {len(raw)} features in the bbox, {vertices(raw.geometry)} vertices")
    clipped = raw.set_geometry(raw.geometry.make_valid().intersection(box_nztm)).explode(index_parts=False)
    clipped = clipped[clipped.geometry.geom_type == "Polygon"]
    print(f"clipped: {len(clipped)} polygons, {vertices(clipped.geometry)} vertices")
    clipped = clipped[clipped.geometry.area >= FILE_MIN_AREA_M2]
    simple = clipped.set_geometry(clipped.geometry.simplify(FILE_SIMPLIFY_M, preserve_topology=True).make_valid())
    simple = simple[~simple.geometry.is_empty].reset_index(drop=True)
    simple["name"] = simple["name"].fillna("")
    print(
        f"stored: {len(simple)} polygons >= {FILE_MIN_AREA_M2:g} m2, "
        f"simplified {FILE_SIMPLIFY_M:g} m: {vertices(simple.geometry)} vertices"
    )
    return simple


def check_scenario() -> None:
    """Resolve scenario.json, print fence/vertex counts and straight-line checks."""
    from shapely.geometry import LineString, Point, Polygon

    from swarmplan.io import resolve_scenario

    raw = json.loads((HERE / "scenario.json").read_text())
    report: list = []
    t0 = time.perf_counter()
    scenario = resolve_scenario(raw, HERE, report=report)
    print(f"resolve_scenario: {time.perf_counter() - t0:.2f} s")
    for r in report:
        print(
            f"  {r['field']}: {r['polygons_in']} polygons / {r['vertices_in']} vertices in the clip -> "
            f"keep_in {int(r['keep_in'])} + {r['keep_out']} keep-outs / {r['vertices_out']} vertices"
        )
    domains = {}
    for name, d in scenario["domains"].items():
        keep_in = Polygon(d["keep_in"]["points"])
        outs = [
            Polygon(f["points"]) if f["type"] == "polygon" else Point(f["center"]).buffer(f["radius"])
            for f in d["keep_out"]
        ]
        domains[name] = (keep_in, shapely.union_all(outs) if outs else Polygon())
        print(f"  {name}: 1 keep-in ({len(d['keep_in']['points'])} vertices), {len(outs)} keep-outs")
    for p in scenario["platforms"]:
        keep_in, blocked = domains[p["domain"]]
        a, b = Point(p["start"]), Point(p["finish"])
        free = lambda q: keep_in.contains(q) and not blocked.contains(q)  # noqa: E731
        line = LineString([p["start"], p["finish"]])
        straight = keep_in.contains(line) and not line.intersects(blocked)
        clear = min(keep_in.exterior.distance(a), blocked.distance(a) if not blocked.is_empty else np.inf)
        print(
            f"  {p['id']:>4} {p['domain']}: start free={free(a)} finish free={free(b)} "
            f"straight line clear={straight} length={line.length:7.0f} m  start clearance={clear:5.0f} m"
        )
    ids = [p["id"] for p in scenario["platforms"]]
    ends = np.array([p["finish"] for p in scenario["platforms"]])
    gaps = np.linalg.norm(ends[:, None] - ends[None], axis=2)
    i, j = np.unravel_index(np.argmax(gaps), gaps.shape)
    print(f"  largest finish-finish distance: {ids[i]}-{ids[j]} {gaps[i, j]:.0f} m")


def main() -> None:
    land = extract()
    CHART.unlink(missing_ok=True)
    # No R-tree: the file is small and read whole; the index would double its size.
    pyogrio.write_dataframe(land, CHART, layer=LAYER, driver="GPKG", layer_options={"SPATIAL_INDEX": "NO"})
    print(f"wrote {CHART.name}: {CHART.stat().st_size / 1024:.0f} kB, layer {LAYER!r}, {NZTM}")
    if (HERE / "scenario.json").is_file():
        check_scenario()


if __name__ == "__main__":
    main()
