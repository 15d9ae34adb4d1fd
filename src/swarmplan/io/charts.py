"""Fences from chart files (S-57 ENC cells, GeoJSON, GeoPackage, Shapefile, anything
pyogrio reads).

A fence ``{"type": "file", ...}`` is read, reprojected onto the local plane,
clipped, grown or shrunk by a safety margin, rid of small islands, simplified
with topology preserved and turned into plain polygon dicts (the paper's sec. 1.2:
coastline as keep-in, islands as keep-outs, coarse-grained outlines).

Order of operations and what it guarantees
------------------------------------------
1. read (the layer or layers, ``where``, bbox of ``clip``), keep the features of a
   ``safe_depth_m`` filter, make valid, reproject; points and lines (rocks, wrecks,
   coastlines) become discs and strips of ``buffer_m`` (circumscribed, so they
   contain the exact buffer); clip;
2. margin: keep-outs ``buffer(+margin_m)``, keep-in ``buffer(-margin_m)`` (which
   grows its holes, the islands, by the same margin), with round joins whose chords
   stay outside the margin (:data:`CIRCUMSCRIBE`); islands that touch after
   buffering merge into one;
3. islands whose *original* land area is below ``min_area_m2`` are dropped; a
   cluster of rocks that merged in step 2 counts with its summed land area;
4. ``simplify(simplify_m, preserve_topology=True)`` on the whole result at once,
   so no ring crosses another; then make valid, drop empty and sliver parts.

Douglas-Peucker moves a boundary by at most ``simplify_m``, so the clearance from
the original chart outline is at least ``margin_m - simplify_m`` (pick
``margin_m > simplify_m``). Buffering first lets simplification remove the arc
vertices the buffer creates, which keeps vertex counts low.

Nothing is dropped silently: a keep-out source that gives no polygon (no feature
matched, nothing inside ``clip``, everything below ``min_area_m2``) is refused
unless it says ``"optional": true``. A ``where`` filter is limited to comparisons
of the layer's fields (and OGR SQL's special fields, :data:`OGR_SPECIAL_FIELDS`) with
literals (:func:`check_where`), so the query costs one
pass over at most :data:`MAX_FEATURES` features: no functions, sub-queries or
other SQL that could run for long.
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np
import pyogrio
import shapely
from shapely.geometry import Polygon

from swarmplan import fences
from swarmplan.errors import ScenarioError, ScenarioWarning
from swarmplan.io.geo import lonlat_step_deg, parse_crs, transform_xy
from swarmplan.io.margins import margin_value

#: Keys a ``{"type": "file"}`` fence may have.
FILE_FENCE_KEYS = frozenset(
    {"type", "path", "layer", "where", "clip", "simplify_m", "margin_m", "fence_margin_m", "min_area_m2",
     "invert", "buffer_m", "safe_depth_m", "depth_field", "optional"}
)
#: Most features read from one layer (a bound on the time a ``where`` query takes).
MAX_FEATURES = 1_000_000
#: Longest ``where`` expression (characters) and deepest parenthesis nesting accepted.
MAX_WHERE_CHARS, MAX_WHERE_DEPTH = 500, 16
#: S-57's minimum depth of a depth area (``DEPARE``), the default ``depth_field``.
DEPTH_FIELD = "DRVAL1"

# Buffers use few segments per quarter circle: simplification removes most anyway.
_QUAD_SEGS = 4
#: Buffer distance / wanted distance of round joins, so that every GEOS chord keeps the
#: wanted distance (:func:`swarmplan.fences.chord_factor`: 1.045 for 4 segments per
#: quarter circle; tested in tests/test_fences.py).
CIRCUMSCRIBE = fences.chord_factor(_QUAD_SEGS)
#: Metres added to every chart offset: fences are written rounded to the millimetre.
ROUNDING_M = 1e-3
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


def polygon_dict(poly: Polygon, margin: float = 0.0, simplify_m: float = 0.0) -> dict:
    """Contract polygon fence (exterior ring, counter-clockwise, not closed); with
    ``applied_margin_m`` and ``chart_simplify_m`` when a margin is in it (the fence keeps
    at least their difference from the chart's outline)."""
    out = {"type": "polygon", "points": ring_points(shapely.orient_polygons(poly).exterior)}
    if margin > 0:
        out["applied_margin_m"] = float(margin)
        out["chart_simplify_m"] = float(simplify_m)
    return out


def _number(spec: dict, key: str, field: str, default: float = 0.0) -> float:
    value = spec.get(key, default)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value) or value < 0:
        raise ScenarioError(f"{field}.{key}: must be a number >= 0, got {value!r}")
    return float(value)


def clip_polygon(clip, field: str, to_local, geographic: bool = False) -> Polygon:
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
    geographic : bool
        The scenario CRS is lon/lat: its sides are cut short enough to bow less than
        :data:`swarmplan.io.geo.EDGE_TOLERANCE_M` on the plane (:func:`lonlat_step_deg`).
    """
    try:
        arr = np.asarray(clip, dtype=float)
    except (TypeError, ValueError):
        arr = None
    if arr is not None and arr.shape == (4,) and arr[0] < arr[2] and arr[1] < arr[3]:
        poly = shapely.box(*arr)
    elif arr is not None and arr.ndim == 2 and arr.shape[1] == 2 and len(arr) >= 3 and np.isfinite(arr).all():
        poly = Polygon(arr)
        if not poly.is_valid or poly.area <= 0.0:  # a repair would choose an area for the user
            raise ScenarioError(f"{field}.clip: the polygon {shapely.is_valid_reason(poly).lower()}; give a "
                                "simple ring (its edges crossing nowhere)")
    else:
        raise ScenarioError(
            f"{field}.clip: must be [xmin, ymin, xmax, ymax] with min < max, or a list of >= 3 [x, y] points"
        )
    # Densify before reprojecting: a straight lon/lat edge is curved on the plane.
    xmin, ymin, xmax, ymax = poly.bounds
    step = max(xmax - xmin, ymax - ymin) / 64.0
    if geographic:
        step = min(step, lonlat_step_deg(max(abs(ymin), abs(ymax))))
    poly = shapely.segmentize(poly, step)
    local = shapely.make_valid(shapely.transform(poly, to_local))
    parts = polygons_of(local)
    if not parts:
        raise ScenarioError(f"{field}.clip: the area of interest is empty")
    return shapely.union_all(parts)


_WHERE_TOKEN = re.compile(
    r"""\s*(?:(?P<num>(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)|(?P<str>'(?:[^']|'')*')|(?P<qid>"(?:[^"]|"")+")"""
    r"""|(?P<id>[A-Za-z_][A-Za-z0-9_]*)|(?P<op><>|!=|<=|>=|==|=|<|>|\+|-|\*|/|%|\(|\)|,))"""
)
_WHERE_WORDS = frozenset({"AND", "OR", "NOT", "IN", "IS", "NULL", "LIKE", "BETWEEN"})
#: OGR SQL's special fields a ``where`` may name besides the layer's own: the geometry
#: type (``OGR_GEOMETRY='POINT'`` keeps the points of a mixed S-57 layer), the area and
#: the feature id. Each is one value per feature, so the filter stays one pass.
OGR_SPECIAL_FIELDS = ("OGR_GEOMETRY", "OGR_GEOM_AREA", "FID")


def check_where(where, fields, field: str, layer: str) -> str:
    """Refuse a ``where`` that is more than comparisons of fields with literals.

    Allowed: field names of the layer (bare or ``"quoted"``) and OGR SQL's
    :data:`OGR_SPECIAL_FIELDS`, numbers, ``'strings'``,
    ``= == != <> < <= > >= + - * / %``, parentheses, commas and ``AND OR NOT IN IS
    NULL LIKE BETWEEN``. Refused: anything else (function calls, ``SELECT``,
    ``;``, comments), more than :data:`MAX_WHERE_CHARS` characters or
    :data:`MAX_WHERE_DEPTH` nested parentheses. Such an expression is evaluated in
    one pass over the features, by GDAL's OGR SQL or SQLite alike.

    Parameters
    ----------
    where : str
    fields : sequence of str
        Field names of the layer.
    field, layer : str
        Names for errors.

    Returns
    -------
    str
        ``where`` unchanged.
    """
    if not isinstance(where, str) or not where.strip():
        raise ScenarioError(f"{field}.where: must be an SQL WHERE expression string")
    if len(where) > MAX_WHERE_CHARS:
        raise ScenarioError(f"{field}.where: longer than {MAX_WHERE_CHARS} characters")
    known = {str(f).upper() for f in fields} | set(OGR_SPECIAL_FIELDS)
    pos, depth = 0, 0
    while pos < len(where):
        if not where[pos:].strip():
            break
        m = _WHERE_TOKEN.match(where, pos)
        if m is None:
            raise ScenarioError(f"{field}.where: unexpected {where[pos:].strip()[:12]!r} (only comparisons of "
                                "fields with numbers and 'strings', AND, OR, NOT, IN, IS NULL, LIKE, BETWEEN)")
        pos = m.end()
        kind, text = m.lastgroup, m.group(m.lastgroup)
        if kind in ("id", "qid"):
            name = text[1:-1].replace('""', '"') if kind == "qid" else text
            if kind == "id" and name.upper() in _WHERE_WORDS:
                continue
            if where[pos:].lstrip().startswith("("):
                raise ScenarioError(f"{field}.where: function calls such as {name}(...) are not allowed")
            if name.upper() not in known:
                listed = ", ".join(list(fields)[:12]) + (", ..." if len(fields) > 12 else "")
                raise ScenarioError(f"{field}.where: {name!r} is not a field of layer {layer} (fields: {listed}; "
                                    f"and {', '.join(OGR_SPECIAL_FIELDS)})")
        elif text == "(":
            depth += 1
            if depth > MAX_WHERE_DEPTH:
                raise ScenarioError(f"{field}.where: more than {MAX_WHERE_DEPTH} nested parentheses")
        elif text == ")":
            depth -= 1
            if depth < 0:
                raise ScenarioError(f"{field}.where: unbalanced parentheses")
    if depth != 0:
        raise ScenarioError(f"{field}.where: unbalanced parentheses")
    return where


def _open_layers(path: Path, rel: str, field: str) -> list[tuple[str, str | None]]:
    try:
        return [(str(name), None if gtype is None else str(gtype)) for name, gtype in pyogrio.list_layers(path)]
    except Exception as exc:  # GDAL raises several types for unreadable files
        raise ScenarioError(f"{field}.path: cannot read {rel}: {str(exc).splitlines()[0]}") from None


def _kinds_of(path: Path, layer: str, gtype: str | None) -> str:
    """What a layer holds, in words: 'areas', 'points, lines', 'no geometry'."""
    if gtype is None:
        return "no geometry"
    known = {"point": "points", "line": "lines", "polygon": "areas"}
    for key, word in known.items():
        if key in gtype.lower():
            return word
    # Mixed layers (S-57 objects may be points, lines or areas): look at the first features.
    try:
        _, _, wkb, _ = pyogrio.raw.read(path, layer=layer, columns=[], max_features=1000)
    except Exception:
        return gtype
    ids = set(shapely.get_type_id(shapely.from_wkb(wkb)).tolist()) if wkb is not None and len(wkb) else set()
    words = [w for w, group in (("points", {0, 4}), ("lines", {1, 2, 5}), ("areas", {3, 6}), ("mixed", {7}))
             if ids & group]
    return ", ".join(words) or "empty"


def choose_layers(spec: dict, path: Path, rel: str, field: str) -> list[str]:
    """The layers a file fence reads: ``layer`` (a name or a list), else the only one with geometry.

    A file with several layers that have geometry (an S-57 cell has dozens) and no
    ``layer`` is refused with one line listing them and what they hold.
    """
    layers = _open_layers(path, rel, field)
    names = [name for name, _ in layers]
    layer = spec.get("layer")
    if layer is not None:
        wanted = [layer] if isinstance(layer, str) else layer
        if not isinstance(wanted, list) or not wanted or not all(isinstance(x, str) and x for x in wanted):
            raise ScenarioError(f"{field}.layer: must be a layer name or a list of layer names")
        for name in wanted:
            if name not in names:
                raise ScenarioError(f"{field}.layer: no layer {name!r} in {rel} (layers: {', '.join(names)})")
        return list(dict.fromkeys(wanted))
    geometric = [(name, gtype) for name, gtype in layers if gtype is not None]
    if len(geometric) == 1:
        return [geometric[0][0]]
    if not geometric:
        raise ScenarioError(f"{field}.path: {rel} has no layer with geometry")
    listed = "; ".join(f"{name} ({_kinds_of(path, name, gtype)})" for name, gtype in geometric)
    raise ScenarioError(f"{field}.layer: {rel} has {len(geometric)} layers with geometry, name one or a list: {listed}")


def _flatten(geoms: np.ndarray, index: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Multi-part geometries and collections split into simple parts, keeping each part's feature."""
    while len(geoms) and np.isin(shapely.get_type_id(geoms), (4, 5, 6, 7)).any():
        geoms, where = shapely.get_parts(geoms, return_index=True)
        index = index[where]
    return geoms, index


def _depth_keep(values, safe_depth: float, role: str) -> np.ndarray:
    """Features kept by a safe-depth filter: deep enough for a keep-in, too shallow (or of
    unknown depth, to be safe) for a keep-out."""
    depth = np.asarray(values, dtype=float)
    with np.errstate(invalid="ignore"):
        deep = depth >= safe_depth  # NaN (no depth given) is never deep enough
    return deep if role == "keep_in" else ~deep


def read_chart(spec: dict, field: str, base_dir: Path, scenario_crs, local_crs, clip_local, role: str,
               reach: float = 0.0):
    """Read the features of a chart file fence onto the local plane, as polygons.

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
    role : {"keep_in", "keep_out"}
        A keep-out turns points and lines into areas (``buffer_m``); a keep-in uses
        areas only.
    reach : float
        Metres around the clip from which a keep-out's features are read and kept: a
        rock just outside the area of interest whose ``buffer_m`` and margin reach into
        it is a hazard inside it (its ``buffer_m`` plus the margin).

    Returns
    -------
    polys : list of Polygon
        Valid polygons on the local plane (metres), clipped (to the clip grown by ``reach``).
    info : dict
        ``layers``, ``features`` (read, after ``where`` and the depth filter),
        ``areas``, ``points``, ``lines`` (simple parts), ``file_crs``.
    """
    area = clip_local
    if clip_local is not None and reach > 0.0 and role == "keep_out":
        area = clip_local.buffer(reach)
    rel = spec.get("path")
    if not isinstance(rel, str) or not rel:
        raise ScenarioError(f"{field}.path: must be a file name")
    path = (Path(base_dir) / rel).resolve()
    if not path.is_file():
        raise ScenarioError(f"{field}.path: file not found: {rel}")
    layers = choose_layers(spec, path, rel, field)
    where = spec.get("where")
    safe_depth = None if "safe_depth_m" not in spec else _number(spec, "safe_depth_m", field)
    depth_field = spec.get("depth_field", DEPTH_FIELD)
    if not isinstance(depth_field, str) or not depth_field:
        raise ScenarioError(f"{field}.depth_field: must be a field name")
    if "depth_field" in spec and safe_depth is None:
        raise ScenarioError(f"{field}.depth_field: needs safe_depth_m")
    info = {"layers": layers, "features": 0, "areas": 0, "points": 0, "lines": 0, "file_crs": None}
    areas, others = [], []
    for layer in layers:
        meta = pyogrio.read_info(path, layer=layer)
        fields = [str(f) for f in meta.get("fields", [])]
        if meta.get("features", -1) > MAX_FEATURES:
            raise ScenarioError(f"{field}.layer: {layer} has {meta['features']:,} features, more than "
                                f"{MAX_FEATURES:,}; cut the file to the area first (ogr2ogr -spat)")
        if where is not None:
            check_where(where, fields, field, layer)
        columns = []
        if safe_depth is not None:
            match = [f for f in fields if f.upper() == depth_field.upper()]
            if not match:
                raise ScenarioError(f"{field}.depth_field: no field {depth_field!r} in layer {layer} "
                                    f"(a depth area layer such as S-57 DEPARE has {DEPTH_FIELD})")
            columns = match
        file_crs = meta.get("crs")
        if file_crs is not None and local_crs is None:
            raise ScenarioError(
                f"{field}.path: {rel} is in {file_crs}; give the scenario a top-level \"crs\" to use it"
            )
        info["file_crs"] = info["file_crs"] or (None if file_crs is None else str(file_crs))
        # A layer without a CRS is taken to be in the scenario's CRS.
        src_crs = file_crs if file_crs is not None else scenario_crs
        bbox = None
        if area is not None and src_crs is not None:
            corners = transform_xy(shapely.get_coordinates(area), local_crs, src_crs)
            bbox = (*corners.min(axis=0), *corners.max(axis=0))
        elif area is not None:
            bbox = area.bounds
        try:
            with warnings.catch_warnings():  # OGR_GEOM_AREA of a point or line: 0, as wanted
                warnings.filterwarnings("ignore", "OGR_G_Area.. called against non-surface", RuntimeWarning)
                _, _, wkb, values = pyogrio.raw.read(path, layer=layer, where=where, bbox=bbox, columns=columns,
                                                     max_features=MAX_FEATURES)
        except Exception as exc:
            key = "where" if where else "path"
            raise ScenarioError(f"{field}.{key}: cannot read {rel}: {str(exc).splitlines()[0]}") from None
        geoms = shapely.from_wkb(wkb) if wkb is not None else np.array([], dtype=object)
        keep = np.array([g is not None and not g.is_empty for g in geoms], dtype=bool)
        if safe_depth is not None and len(geoms):
            keep &= _depth_keep(values[0], safe_depth, role)
        geoms = geoms[keep]
        info["features"] += len(geoms)
        parts, _ = _flatten(geoms, np.arange(len(geoms)))
        if src_crs is not None and src_crs != local_crs and len(parts):
            if parse_crs(src_crs).is_geographic:  # a lon/lat side bows on the plane: follow it
                lat = np.abs(shapely.bounds(parts)[:, 1::2]).max()
                parts = shapely.segmentize(parts, lonlat_step_deg(lat))
            parts = shapely.transform(parts, lambda c, s=src_crs: transform_xy(c, s, local_crs))
        kinds = shapely.get_type_id(parts) if len(parts) else np.array([], dtype=int)
        info["areas"] += int(np.sum(kinds == 3))
        info["points"] += int(np.sum(kinds == 0))
        info["lines"] += int(np.sum(np.isin(kinds, (1, 2))))
        areas.extend(parts[kinds == 3])
        others.extend(parts[np.isin(kinds, (0, 1, 2))])
    polys = polygons_of(shapely.make_valid(shapely.GeometryCollection(areas))) if areas else []
    if role == "keep_out":
        polys += _hazard_areas(others, spec, field, info)
    elif "buffer_m" in spec:
        raise ScenarioError(f"{field}.buffer_m: only for keep-outs (a keep-in uses the areas of the file)")
    if area is not None and polys:
        polys = polygons_of(shapely.intersection(shapely.union_all(polys), area))
    return polys, info


def _hazard_areas(others: list, spec: dict, field: str, info: dict) -> list[Polygon]:
    """Points and lines as keep-out areas: discs and strips of ``buffer_m``, circumscribed."""
    if not others:
        return []
    if "buffer_m" not in spec:
        raise ScenarioError(
            f"{field}.buffer_m: needed for the {info['points']} point and {info['lines']} line features of "
            f"{', '.join(info['layers'])} (a rock or a coastline has no area: give its clearance in metres)"
        )
    radius = _number(spec, "buffer_m", field)
    if radius <= 0:
        raise ScenarioError(f"{field}.buffer_m: must be > 0 for point and line features")
    grown = fences.grow(np.asarray(others, dtype=object), radius, join=fences.ROUND, quad_segs=_QUAD_SEGS,
                        pad=ROUNDING_M)
    return polygons_of(shapely.union_all(grown))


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
    grown = fences.grow(land, margin, join=fences.ROUND, quad_segs=_QUAD_SEGS, pad=ROUNDING_M) if margin > 0 else land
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
    shrunk = (fences.shrink(water, margin, join=fences.ROUND, quad_segs=_QUAD_SEGS, pad=ROUNDING_M) if margin > 0
              else water)
    parts = polygons_of(shrunk)
    if not parts:
        return None
    main = max(parts, key=lambda p: p.area)
    holes = _land_area_at_least([Polygon(h) for h in main.interiors], land, min_area)
    parts = _finish(Polygon(main.exterior, [h.exterior for h in holes]), tolerance)
    return max(parts, key=lambda p: p.area) if parts else None


def _chart_margin(spec: dict, field: str, default: float) -> tuple[float, str]:
    """(margin, field it came from): ``margin_m`` or ``fence_margin_m`` (the same), else
    ``default`` (the domain's)."""
    given = [key for key in ("margin_m", "fence_margin_m") if key in spec]
    if not given:
        return default, f"{field.rsplit('.', 1)[0]}.fence_margin_m"
    values = {key: margin_value(spec[key], f"{field}.{key}") for key in given}
    if len(set(values.values())) > 1:
        raise ScenarioError(f"{field}.fence_margin_m: differs from margin_m (the same margin; give one)")
    return values[given[0]], f"{field}.{given[0]}"


def _nothing_kept(info: dict, spec: dict, polys: list, min_area: float) -> str:
    """Why a keep-out source gave no polygon, in words."""
    if info["features"] == 0:
        filters = [w for w, on in (("where", "where" in spec), ("safe_depth_m", "safe_depth_m" in spec),
                                   ("clip", "clip" in spec)) if on]
        return "no feature" + (f" passed {' and '.join(filters)}" if filters else " in the layer")
    if info["areas"] + info["points"] + info["lines"] == 0:
        return f"its {info['features']} features have no geometry"
    if not polys:
        return f"none of its {info['features']} features is inside clip"
    return f"all {len(polys)} polygons are below min_area_m2 = {min_area:g}"


def chart_fences(spec: dict, *, role: str, field: str, base_dir: Path, scenario_crs, local_crs, to_local,
                 default_margin: float = 0.0):
    """Resolve one file fence into contract polygon dicts.

    Parameters
    ----------
    spec : dict
        ``{"type": "file", "path", "layer", "where", "clip", "simplify_m",
        "margin_m" (or "fence_margin_m"), "min_area_m2", "invert", "buffer_m",
        "safe_depth_m", "depth_field", "optional"}``.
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
    default_margin : float
        Margin (metres) when the fence gives none: the domain's ``fence_margin_m``.

    Returns
    -------
    keep_in : dict or None
        The keep-in polygon dict (role ``keep_in`` only).
    keep_out : list of dict
        Keep-out polygon dicts (the file's polygons, or the keep-in's holes); each
        with ``applied_margin_m`` when the margin is not zero.
    stats : dict
        Counts for reports: features, polygons and vertices before and after.

    Raises
    ------
    ScenarioError
        Bad keys or values, unreadable file, unknown layer or field, a ``where``
        that is not a plain comparison, points or lines without ``buffer_m``, and a
        keep-out that gives no polygon unless it is ``optional``.
    """
    unknown = sorted(set(spec) - FILE_FENCE_KEYS)
    if unknown:
        raise ScenarioError(f"{field}.{unknown[0]}: unknown key (allowed: {', '.join(sorted(FILE_FENCE_KEYS))})")
    margin, margin_origin = _chart_margin(spec, field, default_margin)
    tolerance = _number(spec, "simplify_m", field)
    if tolerance > margin:
        # Simplifying moves an outline by up to simplify_m, either way: onto the land too.
        warnings.warn(f"{field}.simplify_m: {tolerance:g} m is more than the fence's margin of {margin:g} m, so "
                      f"its outline may move up to {tolerance - margin:g} m onto what it fences; give margin_m >= "
                      "simplify_m", ScenarioWarning, stacklevel=2)
    min_area = _number(spec, "min_area_m2", field)
    invert = spec.get("invert", False)
    if not isinstance(invert, bool):
        raise ScenarioError(f"{field}.invert: must be true or false")
    if invert and role != "keep_in":
        raise ScenarioError(f"{field}.invert: only a keep_in can be the area of interest minus the file's land")
    optional = spec.get("optional", False)
    if not isinstance(optional, bool):
        raise ScenarioError(f"{field}.optional: must be true or false")
    if optional and role != "keep_out":
        raise ScenarioError(f"{field}.optional: only a keep-out can be optional (a domain needs its keep-in)")
    clip = spec.get("clip")
    geographic = scenario_crs is not None and parse_crs(scenario_crs).is_geographic
    clip_local = None if clip is None else clip_polygon(clip, field, to_local, geographic)
    if invert and clip_local is None:
        raise ScenarioError(f"{field}.clip: needed with invert (water = clip area minus land)")
    reach = margin + _number(spec, "buffer_m", field) if role == "keep_out" else 0.0
    polys, info = read_chart(spec, field, base_dir, scenario_crs, local_crs, clip_local, role, reach)
    stats = {
        "field": field,
        "path": spec.get("path"),
        **info,
        "polygons_in": len(polys),
        "vertices_in": vertex_count(polys),
        "margin_m": margin,
    }
    keep_in = None
    if role == "keep_out":
        outs = keep_out_polygons(polys, margin, min_area, tolerance)
        if not outs:
            why = _nothing_kept(info, spec, polys, min_area)
            if not optional:
                raise ScenarioError(f"{field}: no keep-out from {spec.get('path')} "
                                    f"({', '.join(info['layers'])}): {why}; mark it \"optional\": true if that "
                                    "is expected")
            stats["note"] = f"optional source gave no keep-out: {why}"
    else:
        if invert:
            water_parts = polygons_of(shapely.difference(clip_local, shapely.union_all(polys))) if polys else [clip_local]
        else:
            # Adjacent areas (depth areas of a chart) are one body of water.
            water_parts = polygons_of(shapely.union_all(polys)) if polys else []
        if not water_parts:
            raise ScenarioError(f"{field}: no water polygon in {spec.get('path')} "
                                f"({_nothing_kept(info, spec, polys, 0.0)})")
        water = max(water_parts, key=lambda p: p.area)
        stats["water_parts_dropped"] = len(water_parts) - 1
        # Islands inside the water as one polygon: holes of the largest part.
        poly = keep_in_polygon(water, margin, min_area, tolerance)
        if poly is None:
            raise ScenarioError(f"{margin_origin}: nothing of the water area of {field} is left after a "
                                f"{margin:g} m margin")
        keep_in = polygon_dict(Polygon(poly.exterior), margin, tolerance)
        outs = [Polygon(h) for h in poly.interiors]
    keep_out = [polygon_dict(p, margin, tolerance) for p in outs]
    kept = ([Polygon(keep_in["points"])] if keep_in else []) + [Polygon(d["points"]) for d in keep_out]
    stats.update(keep_in=keep_in is not None, keep_out=len(keep_out), vertices_out=vertex_count(kept))
    return keep_in, keep_out, stats
