"""Fences from chart files (GeoJSON, GeoPackage, Shapefile, anything pyogrio reads).

A fence ``{"type": "file", ...}`` is read, reprojected onto the local plane,
clipped, grown or shrunk by a safety margin, rid of small islands, simplified
with topology preserved and turned into plain polygon dicts (the paper's sec. 1.2:
coastline as keep-in, islands as keep-outs, coarse-grained outlines).

Order of operations and what it guarantees
------------------------------------------
1. read (layer, ``where``, bbox of ``clip``), make valid, reproject, clip;
2. margin: keep-outs ``buffer(+margin_m)``, keep-in ``buffer(-margin_m)`` (which
   grows its holes, the islands, by the same margin); islands that touch after
   buffering merge into one;
3. islands whose *original* land area is below ``min_area_m2`` are dropped; a
   cluster of rocks that merged in step 2 counts with its summed land area;
4. ``simplify(simplify_m, preserve_topology=True)`` on the whole result at once,
   so no ring crosses another; then make valid, drop empty and sliver parts.

Douglas-Peucker moves a boundary by at most ``simplify_m``, so the clearance from
the original chart outline is at least ``margin_m - simplify_m`` (pick
``margin_m > simplify_m``). Buffering first lets simplification remove the arc
vertices the buffer creates, which keeps vertex counts low.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyogrio
import shapely
from shapely.geometry import Polygon

from swarmplan.errors import ScenarioError
from swarmplan.io.geo import transform_xy

#: Keys a ``{"type": "file"}`` fence may have.
FILE_FENCE_KEYS = frozenset(
    {"type", "path", "layer", "where", "clip", "simplify_m", "margin_m", "min_area_m2", "invert"}
)

# Buffers use few segments per quarter circle: simplification removes most anyway.
_QUAD_SEGS = 4
# Parts smaller than this (m^2) after all steps are numerical slivers, not islands.
_SLIVER_M2 = 1.0


def polygons_of(geom) -> list[Polygon]:
    """Every non-empty polygon in a geometry (collections and multi-parts flattened)."""
    if geom is None or geom.is_empty:
        return []
    parts = shapely.get_parts(geom)
    out: list[Polygon] = []
    for part in parts:
        if isinstance(part, Polygon):
            if not part.is_empty:
                out.append(part)
        elif part.geom_type in ("MultiPolygon", "GeometryCollection"):
            out.extend(polygons_of(part))
    return out


def vertex_count(geoms) -> int:
    """Vertices of polygons, closing points not counted."""
    total = 0
    for poly in geoms:
        for ring in (poly.exterior, *poly.interiors):
            total += len(ring.coords) - 1
    return total


def ring_points(ring, decimals: int = 3) -> list[list[float]]:
    """Ring coordinates as a not-closed point list, rounded, without repeated points.

    Parameters
    ----------
    ring : shapely LinearRing
    decimals : int
        Rounding (3 = millimetres for a metric ring).

    Returns
    -------
    list of [x, y]
    """
    xy = np.round(np.asarray(ring.coords)[:, :2], decimals)
    keep = np.ones(len(xy), dtype=bool)
    keep[1:] = np.any(xy[1:] != xy[:-1], axis=1)
    xy = xy[keep]
    if len(xy) > 1 and np.all(xy[0] == xy[-1]):
        xy = xy[:-1]
    return xy.tolist()


def polygon_dict(poly: Polygon) -> dict:
    """Contract polygon fence (exterior ring, counter-clockwise, not closed)."""
    return {"type": "polygon", "points": ring_points(shapely.orient_polygons(poly).exterior)}


def _number(spec: dict, key: str, field: str, default: float = 0.0) -> float:
    value = spec.get(key, default)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value) or value < 0:
        raise ScenarioError(f"{field}.{key}: must be a number >= 0, got {value!r}")
    return float(value)


def clip_polygon(clip, field: str, to_local) -> Polygon:
    """The ``clip`` area of interest as a polygon on the local plane.

    Parameters
    ----------
    clip : list
        ``[xmin, ymin, xmax, ymax]`` or a list of at least three ``[x, y]`` points,
        in the scenario's CRS.
    field : str
        Field name for errors.
    to_local : callable
        ``(n, 2) array -> (n, 2) array`` from the scenario CRS to the local plane.
    """
    try:
        arr = np.asarray(clip, dtype=float)
    except (TypeError, ValueError):
        arr = None
    if arr is not None and arr.shape == (4,) and arr[0] < arr[2] and arr[1] < arr[3]:
        poly = shapely.box(*arr)
    elif arr is not None and arr.ndim == 2 and arr.shape[1] == 2 and len(arr) >= 3:
        poly = shapely.make_valid(Polygon(arr))
    else:
        raise ScenarioError(
            f"{field}.clip: must be [xmin, ymin, xmax, ymax] with min < max, or a list of >= 3 [x, y] points"
        )
    # Densify before reprojecting: a straight lon/lat edge is curved on the plane.
    xmin, ymin, xmax, ymax = poly.bounds
    poly = shapely.segmentize(poly, max(xmax - xmin, ymax - ymin) / 64.0)
    local = shapely.make_valid(shapely.transform(poly, to_local))
    parts = polygons_of(local)
    if not parts:
        raise ScenarioError(f"{field}.clip: the area of interest is empty")
    return shapely.union_all(parts)


def read_chart_polygons(spec: dict, field: str, base_dir: Path, scenario_crs, local_crs, clip_local):
    """Read the polygons of a chart file onto the local plane, clipped.

    Parameters
    ----------
    spec : dict
        The file fence.
    field : str
        Field name for errors, e.g. ``domains.sea.keep_in``.
    base_dir : Path
        Directory relative paths start from.
    scenario_crs : str or None
        CRS of the scenario's points (None: local metres).
    local_crs : str or None
        The local plane (None: the scenario has no CRS, coordinates are local).
    clip_local : Polygon or None
        Area of interest on the local plane.

    Returns
    -------
    polys : list of Polygon
        Valid polygons on the local plane (metres), clipped.
    info : dict
        ``features`` read and ``file_crs``.
    """
    rel = spec.get("path")
    if not isinstance(rel, str) or not rel:
        raise ScenarioError(f"{field}.path: must be a file name")
    path = (Path(base_dir) / rel).resolve()
    if not path.is_file():
        raise ScenarioError(f"{field}.path: file not found: {rel}")
    try:
        layers = [str(name) for name, _ in pyogrio.list_layers(path)]
    except Exception as exc:  # GDAL raises several types for unreadable files
        raise ScenarioError(f"{field}.path: cannot read {rel}: {exc}") from None
    layer = spec.get("layer")
    if layer is not None and layer not in layers:
        raise ScenarioError(f"{field}.layer: no layer {layer!r} in {rel} (layers: {', '.join(layers)})")
    layer = layer if layer is not None else (layers[0] if layers else None)
    if layer is None:
        raise ScenarioError(f"{field}.path: {rel} has no layers")
    file_crs = pyogrio.read_info(path, layer=layer).get("crs")
    if file_crs is not None and local_crs is None:
        raise ScenarioError(
            f"{field}.path: {rel} is in {file_crs}; give the scenario a top-level \"crs\" to use it"
        )
    # A file without a CRS is taken to be in the scenario's CRS.
    src_crs = file_crs if file_crs is not None else scenario_crs
    bbox = None
    if clip_local is not None and src_crs is not None:
        corners = transform_xy(shapely.get_coordinates(clip_local), local_crs, src_crs)
        bbox = (*corners.min(axis=0), *corners.max(axis=0))
    elif clip_local is not None:
        bbox = clip_local.bounds
    where = spec.get("where")
    if where is not None and not isinstance(where, str):
        raise ScenarioError(f"{field}.where: must be an SQL WHERE expression string")
    try:
        _, _, wkb, _ = pyogrio.raw.read(path, layer=layer, where=where, bbox=bbox, columns=[])
    except Exception as exc:
        key = "where" if where else "path"
        raise ScenarioError(f"{field}.{key}: cannot read {rel}: {str(exc).splitlines()[0]}") from None
    geoms = [g for g in shapely.from_wkb(wkb) if g is not None] if wkb is not None else []
    polys = polygons_of(shapely.make_valid(shapely.GeometryCollection(geoms))) if geoms else []
    if src_crs is not None and src_crs != local_crs:
        polys = [shapely.transform(p, lambda c: transform_xy(c, src_crs, local_crs)) for p in polys]
        polys = polygons_of(shapely.make_valid(shapely.MultiPolygon(polys))) if polys else []
    if clip_local is not None and polys:
        polys = polygons_of(shapely.intersection(shapely.MultiPolygon(polys), clip_local))
    return polys, {"features": len(geoms), "file_crs": None if file_crs is None else str(file_crs)}


def _finish(geom, tolerance: float):
    """Simplify with topology preserved, make valid, drop slivers."""
    if tolerance > 0:
        geom = shapely.simplify(geom, tolerance, preserve_topology=True)
    return [p for p in polygons_of(shapely.make_valid(geom)) if p.area > _SLIVER_M2]


def _land_area_at_least(parts, land, min_area: float):
    """Parts whose original land content (area of ``land`` inside) is >= min_area."""
    if min_area <= 0:
        return list(parts)
    return [p for p in parts if shapely.intersection(p, land).area >= min_area]


def keep_out_polygons(polys, margin: float, min_area: float, tolerance: float) -> list[Polygon]:
    """Obstacle polygons: grown, merged, small ones dropped, simplified, holes filled.

    Parameters
    ----------
    polys : list of Polygon
        Obstacles on the local plane.
    margin, min_area, tolerance : float
        ``margin_m`` (m), ``min_area_m2`` (m^2), ``simplify_m`` (m).
    """
    land = shapely.union_all(polys)
    grown = shapely.buffer(land, margin, quad_segs=_QUAD_SEGS) if margin > 0 else land
    parts = _land_area_at_least(polygons_of(grown), land, min_area)
    # A lake on an island is no water for the planner: fill holes (conservative).
    filled = [Polygon(p.exterior) for p in parts]
    if not filled:
        return []
    return [Polygon(p.exterior) for p in _finish(shapely.MultiPolygon(filled), tolerance)]


def keep_in_polygon(water: Polygon, margin: float, min_area: float, tolerance: float):
    """Water area shrunk by the margin; its holes (islands, grown) kept if big enough.

    Parameters
    ----------
    water : Polygon
        Navigable water on the local plane; holes are islands.
    margin, min_area, tolerance : float
        ``margin_m`` (m), ``min_area_m2`` (m^2), ``simplify_m`` (m).

    Returns
    -------
    Polygon or None
        The keep-in with its island holes; None when nothing is left.
    """
    land = shapely.difference(Polygon(water.exterior), water)
    shrunk = shapely.buffer(water, -margin, quad_segs=_QUAD_SEGS) if margin > 0 else water
    parts = polygons_of(shrunk)
    if not parts:
        return None
    main = max(parts, key=lambda p: p.area)
    holes = _land_area_at_least([Polygon(h) for h in main.interiors], land, min_area)
    parts = _finish(Polygon(main.exterior, [h.exterior for h in holes]), tolerance)
    return max(parts, key=lambda p: p.area) if parts else None


def chart_fences(spec: dict, *, role: str, field: str, base_dir: Path, scenario_crs, local_crs, to_local):
    """Resolve one file fence into contract polygon dicts.

    Parameters
    ----------
    spec : dict
        ``{"type": "file", "path", "layer", "where", "clip", "simplify_m",
        "margin_m", "min_area_m2", "invert"}``.
    role : {"keep_in", "keep_out"}
        How the fence is used.
    field : str
        Field name for errors.
    base_dir : Path
        Directory of the scenario file.
    scenario_crs, local_crs : str or None
        Scenario CRS and local plane (None: local metres, no CRS).
    to_local : callable
        Scenario CRS to local plane, ``(n, 2) -> (n, 2)``.

    Returns
    -------
    keep_in : dict or None
        The keep-in polygon dict (role ``keep_in`` only).
    keep_out : list of dict
        Keep-out polygon dicts (the file's polygons, or the keep-in's holes).
    stats : dict
        Counts for reports: features, polygons and vertices before and after.
    """
    unknown = sorted(set(spec) - FILE_FENCE_KEYS)
    if unknown:
        raise ScenarioError(f"{field}.{unknown[0]}: unknown key (allowed: {', '.join(sorted(FILE_FENCE_KEYS))})")
    margin = _number(spec, "margin_m", field)
    tolerance = _number(spec, "simplify_m", field)
    min_area = _number(spec, "min_area_m2", field)
    invert = spec.get("invert", False)
    if not isinstance(invert, bool):
        raise ScenarioError(f"{field}.invert: must be true or false")
    if invert and role != "keep_in":
        raise ScenarioError(f"{field}.invert: only a keep_in can be the area of interest minus the file's land")
    clip = spec.get("clip")
    clip_local = None if clip is None else clip_polygon(clip, field, to_local)
    if invert and clip_local is None:
        raise ScenarioError(f"{field}.clip: needed with invert (water = clip area minus land)")
    polys, info = read_chart_polygons(spec, field, base_dir, scenario_crs, local_crs, clip_local)
    stats = {
        "field": field,
        "path": spec.get("path"),
        **info,
        "polygons_in": len(polys),
        "vertices_in": vertex_count(polys),
    }
    keep_in = None
    if role == "keep_out":
        outs = keep_out_polygons(polys, margin, min_area, tolerance)
    else:
        if invert:
            water_parts = polygons_of(shapely.difference(clip_local, shapely.union_all(polys))) if polys else [clip_local]
        else:
            water_parts = polys
        if not water_parts:
            raise ScenarioError(f"{field}: no water polygon in {spec.get('path')} (inside clip)")
        water = max(water_parts, key=lambda p: p.area)
        # Islands inside the water as one polygon: holes of the largest part.
        poly = keep_in_polygon(water, margin, min_area, tolerance)
        if poly is None:
            raise ScenarioError(f"{field}.margin_m: nothing of the water area is left after a {margin:g} m margin")
        keep_in = polygon_dict(Polygon(poly.exterior))
        outs = [Polygon(h) for h in poly.interiors]
    keep_out = [polygon_dict(p) for p in outs]
    kept = ([Polygon(keep_in["points"])] if keep_in else []) + [Polygon(d["points"]) for d in keep_out]
    stats.update(keep_in=keep_in is not None, keep_out=len(keep_out), vertices_out=vertex_count(kept))
    return keep_in, keep_out, stats
