"""Turn a scenario that uses the extended features into the contract's basic form.

Extensions handled here (all optional; a basic-form scenario passes unchanged):

``"crs": "<CRS>"`` (top level)
    Fence points, circle centres and platform ``start``/``finish`` are in that CRS
    (x, y order: lon, lat for EPSG:4326). They are projected onto an automatic
    local plane (:mod:`swarmplan.io.geo`); circle radii stay metres. The result
    has no ``crs`` key but ``"geo": {"crs": <source>, "local_crs": <PROJ>}``.
``{"type": "file", ...}`` fences
    Keep-in or keep-out read from a chart file (:mod:`swarmplan.io.charts`). A
    keep-in's holes are appended to the domain's ``keep_out``.
``"qgc_fence": "<file.plan>"`` (in a domain)
    The geo-fence of a QGroundControl plan, or of a fences file from ``import-qgc``
    (:func:`swarmplan.io.qgc_import.read_fence_record`): its inclusion fence is the
    keep-in (the domain must then not give one), its exclusion fences are appended to
    ``keep_out``. The object form ``{"path", "inclusion", "fence_margin_m",
    "optional"}`` chooses the inclusion rule and the margin; the domain keeps what
    else the source said (rule, breach return, rally points) in ``"qgc"``.
``"fence_margin_m"`` (in a domain or a fence)
    Every fence moves to its safe side by the margin (:mod:`swarmplan.io.margins`).

The geographic libraries (pyproj, pyogrio) load only when a scenario needs them: a
local-metre scenario with margins only needs shapely.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np

from swarmplan.errors import ScenarioError, brief
from swarmplan.io.extensions import domains_of as _domains
from swarmplan.io.extensions import fences_of as _fences
from swarmplan.io.extensions import uses_extensions
from swarmplan.io.flows import is_file_flow
from swarmplan.io.margins import DEFAULT_MARGIN_M, apply_margin, domain_margin, fence_margin, margin_value

#: Keys of the object form of a domain's ``qgc_fence``.
QGC_FENCE_KEYS = frozenset({"path", "inclusion", "fence_margin_m", "optional"})


def _points(value, field: str, single: bool, crs: str | None = None) -> np.ndarray:
    """Validate a point ([x, y]) or point list, in degrees' range if ``crs`` is lon/lat;
    (n, 2) float array."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        arr = None
    shape_ok = arr is not None and (arr.shape == (2,) if single else (arr.ndim == 2 and arr.shape[1:] == (2,)))
    if not shape_ok or not np.all(np.isfinite(arr)):
        what = "[x, y]" if single else "a list of [x, y] points"
        raise ScenarioError(f"{field}: must be {what}, got {brief(value)}")
    if crs is not None:
        from swarmplan.io.geo import check_degrees

        check_degrees(arr, crs, field)
    return arr.reshape(-1, 2)


def _platforms(raw: dict) -> list:
    """The scenario's platforms as written, or none when they are not a list (the
    validation that follows the resolving says so)."""
    platforms = raw.get("platforms")
    return platforms if isinstance(platforms, list) else []


def _sample_points(raw: dict, crs: str) -> list:
    """Points of the scenario in its own CRS ``crs``, to centre the local plane on."""
    pts: list = []
    for i, p in enumerate(_platforms(raw)):
        for key in ("start", "finish"):
            if isinstance(p, dict) and key in p:
                pts.extend(_points(p[key], f"platforms[{i}].{key}", single=True, crs=crs))
    for name, domain in _domains(raw).items():
        for suffix, fence in _fences(domain):
            field = f"domains.{name}.{suffix}"
            kind = fence.get("type")
            if kind == "polygon" and "points" in fence:
                pts.extend(_points(fence["points"], f"{field}.points", single=False, crs=crs))
            elif kind == "circle" and "center" in fence:
                pts.extend(_points(fence["center"], f"{field}.center", single=True, crs=crs))
            elif kind == "file" and isinstance(fence.get("clip"), list):
                from swarmplan.io.charts import clip_polygon

                clip = clip_polygon(fence["clip"], field, lambda c: c)
                pts.extend(np.asarray(clip.exterior.coords))
    return pts


class _Frame:
    """Where the scenario's points are (``src``) and where planning runs (``local``)."""

    def __init__(self, src, local):
        self.src = src
        self.local = local

    def to_local(self, xy) -> np.ndarray:
        arr = np.asarray(xy, dtype=float).reshape(-1, 2)
        if self.src is None:
            return arr.copy()
        from swarmplan.io.geo import transform_xy

        return transform_xy(arr, self.src, self.local)

    def ring_to_local(self, xy) -> np.ndarray:
        """A polygon's ring on the local plane, its sides following the straight sides
        it has in the scenario's CRS (a lon/lat side bows on the plane: points are put in)."""
        arr = np.asarray(xy, dtype=float).reshape(-1, 2)
        if self.src is None:
            return arr.copy()
        from swarmplan.io.geo import follow_edges

        return follow_edges(self.to_local(arr), arr, self.local, self.src, straight="other", closed=True)[0]

    def from_wgs84(self, lonlat, field: str, ring: bool = False) -> np.ndarray:
        if self.local is None:
            raise ScenarioError(f"{field}: QGroundControl fences are lon/lat; give the scenario a top-level \"crs\"")
        from swarmplan.io.geo import WGS84, follow_edges, transform_xy

        xy = transform_xy(lonlat, WGS84, self.local)
        if ring:  # a fence's sides are straight in lon/lat, as its autopilot enforces them
            xy = follow_edges(xy, np.asarray(lonlat, dtype=float), self.local, WGS84, straight="other",
                              closed=True)[0]
        return xy


def _frame(raw: dict) -> _Frame:
    crs = raw.get("crs")
    geo = raw.get("geo")
    if crs is None and not (isinstance(geo, dict) and "local_crs" in geo):
        return _Frame(None, None)  # local metres: no projection library needed
    from swarmplan.io.geo import choose_local_plane, parse_crs

    if crs is not None:
        geographic = parse_crs(crs).is_geographic
        pts = _sample_points(raw, crs)
        if not pts:
            raise ScenarioError("crs: the scenario has no points to centre the local plane on")
        if geographic:
            _warn_degree_radii(raw)
        return _Frame(crs, choose_local_plane(pts, crs))
    if isinstance(geo, dict) and "local_crs" in geo:
        # Already resolved once: points are local, files still need reprojection.
        parse_crs(geo["local_crs"], "geo.local_crs")
        return _Frame(None, geo["local_crs"])
    return _Frame(None, None)


def _warn_degree_radii(raw: dict) -> None:
    """In a lon/lat scenario, a circle radius below 1 is almost surely meant in degrees."""
    import warnings

    from swarmplan.errors import ScenarioWarning

    def small(v, below: float) -> bool:
        return isinstance(v, (int, float)) and not isinstance(v, bool) and 0 < v < below

    for name, domain in _domains(raw).items():
        # A margin or a buffer of under a centimetre is a length in degrees (0.0005: 56 m).
        lengths = [("fence_margin_m", domain.get("fence_margin_m"))]
        for suffix, fence in _fences(domain):
            r = fence.get("radius") if fence.get("type") == "circle" else None
            if small(r, 1.0):
                warnings.warn(f"domains.{name}.{suffix}.radius: {r:g} m; radii are metres even when points "
                              f"are lon/lat ({r:g} looks like degrees: about {r * 111_320:,.0f} m)",
                              ScenarioWarning, stacklevel=2)
            lengths += [(f"{suffix}.{key}", fence.get(key)) for key in ("fence_margin_m", "margin_m", "buffer_m")]
        for key, v in lengths:
            if small(v, 0.01):
                warnings.warn(f"domains.{name}.{key}: {v:g} m; lengths are metres even when points are lon/lat "
                              f"({v:g} looks like degrees: about {v * 111_320:,.1f} m)", ScenarioWarning,
                              stacklevel=2)


def _explicit_fence(fence: dict, field: str, frame: _Frame, role: str, domain_m: float | None) -> dict:
    out = dict(fence)
    if fence.get("type") == "polygon" and "points" in fence:
        out["points"] = frame.ring_to_local(_points(fence["points"], f"{field}.points", single=False)).tolist()
    elif fence.get("type") == "circle" and "center" in fence:
        out["center"] = frame.to_local(_points(fence["center"], f"{field}.center", single=True))[0].tolist()
    margin, origin = fence_margin(fence, field, domain_m, "inline")
    return apply_margin(out, role, margin, field, origin)


def _qgc_spec(value, field: str) -> dict:
    """The ``qgc_fence`` of a domain as ``{"path", "inclusion", "fence_margin_m", "optional"}``."""
    spec = {"path": value} if isinstance(value, str) else value
    if not isinstance(spec, dict):
        raise ScenarioError(f"{field}: must be a file name or an object with \"path\"")
    unknown = sorted(set(spec) - QGC_FENCE_KEYS)
    if unknown:
        raise ScenarioError(f"{field}.{unknown[0]}: unknown key (allowed: {', '.join(sorted(QGC_FENCE_KEYS))})")
    if not isinstance(spec.get("path"), str) or not spec["path"]:
        raise ScenarioError(f"{field}.path: must be a .plan or fences file name")
    if spec.get("inclusion") not in (None, "union", "intersection"):
        raise ScenarioError(f"{field}.inclusion: must be \"union\" or \"intersection\" (default: the firmware's rule)")
    if not isinstance(spec.get("optional", False), bool):
        raise ScenarioError(f"{field}.optional: must be true or false")
    return spec


def _qgc_fences(domain: dict, field: str, base_dir: Path, frame: _Frame, domain_m: float | None):
    """(keep_in or None, keep-outs, record) of a domain's ``qgc_fence``, on the local plane,
    with margins."""
    from swarmplan.io.qgc_import import read_fence_record

    field = f"{field}.qgc_fence"
    spec = _qgc_spec(domain["qgc_fence"], field)
    path = Path(base_dir) / spec["path"]
    if not path.is_file():
        raise ScenarioError(f"{field}: file not found: {spec['path']}")
    record = read_fence_record(path, spec.get("inclusion"))
    if record["keep_in"] is None and not record["keep_out"] and not spec.get("optional", False):
        why = "; ".join(record["notes"]) or "it has no fences"
        raise ScenarioError(f"{field}: {spec['path']} gives no fence ({why}); "
                            "use {\"path\": ..., \"optional\": true} if that is expected")
    if "fence_margin_m" in spec:
        origin = f"{field}.fence_margin_m"
        margin = margin_value(spec["fence_margin_m"], origin)
    elif domain_m is not None:
        margin, origin = domain_m, f"{field.rsplit('.', 1)[0]}.fence_margin_m"
    elif "fence_margin_m" in record:  # a fences file states its own default
        origin = f"{field}: {spec['path']}: fence_margin_m"
        margin = margin_value(record["fence_margin_m"], origin)
    else:
        margin, origin = DEFAULT_MARGIN_M["qgc"], "the default margin of QGroundControl fences"

    def local(fence, role, what):
        out = dict(fence)
        # A fences file's points may carry an altitude ([lon, lat, alt]): the fence is the lon/lat.
        if fence["type"] == "polygon":
            out["points"] = frame.from_wgs84([list(p[:2]) for p in fence["points"]], field, ring=True).tolist()
        else:
            out["center"] = frame.from_wgs84([list(fence["center"][:2])], field)[0].tolist()
        return apply_margin(out, role, margin, f"{what} of {spec['path']} ({field})", origin)

    keep_in = None if record["keep_in"] is None else local(record["keep_in"], "keep_in", "the keep-in")
    keep_out = [local(f, "keep_out", f"keep-out {k}") for k, f in enumerate(record["keep_out"])]
    kept = {key: record.get(key) for key in
            ("source", "firmware_type", "firmware", "inclusion_rule", "breach_return", "rally_points")}
    return keep_in, keep_out, {**kept, "fence_margin_m": margin}


def _chart_named(fence: dict | None, spec: dict) -> dict | None:
    """A chart-derived fence named ``chart:<file>[:<its own name>]``, so pictures can
    draw it as land rather than as a plain keep-out (``swarmplan.report``)."""
    if fence is None:
        return None
    own = fence.get("name")
    return {**fence, "name": f"chart:{Path(str(spec.get('path'))).name}" + (f":{own}" if own else "")}


def _resolve_domain(domain: dict, field: str, base_dir: Path, frame: _Frame, report) -> dict:
    out = dict(domain)
    domain_m = domain_margin(domain, field)
    out.pop("fence_margin_m", None)  # applied below, recorded in each fence
    extra_out: list = []
    keep_in = domain.get("keep_in")
    if isinstance(keep_in, dict) and keep_in.get("type") == "file":
        fence, holes, stats = _chart(keep_in, "keep_in", f"{field}.keep_in", base_dir, frame, domain_m)
        out["keep_in"] = _chart_named(fence, keep_in)
        extra_out.extend(_chart_named(h, keep_in) for h in holes)
        report.append(stats)
    elif isinstance(keep_in, dict):
        out["keep_in"] = _explicit_fence(keep_in, f"{field}.keep_in", frame, "keep_in", domain_m)
    keep_out = domain.get("keep_out", [])
    if isinstance(keep_out, list):
        resolved = []
        for j, fence in enumerate(keep_out):
            sub = f"{field}.keep_out[{j}]"
            if isinstance(fence, dict) and fence.get("type") == "file":
                _, polys, stats = _chart(fence, "keep_out", sub, base_dir, frame, domain_m)
                resolved.extend(_chart_named(f, fence) for f in polys)
                report.append(stats)
            elif isinstance(fence, dict):
                resolved.append(_explicit_fence(fence, sub, frame, "keep_out", domain_m))
            else:
                resolved.append(fence)  # let the model report it
        keep_out = resolved
    if "qgc_fence" in domain:
        qgc_in, qgc_out, record = _qgc_fences(domain, field, base_dir, frame, domain_m)
        del out["qgc_fence"]
        out["qgc"] = record
        if qgc_in is not None:
            if "keep_in" in domain:
                raise ScenarioError(f"{field}.qgc_fence: has an inclusion fence but the domain already has a keep_in")
            out["keep_in"] = qgc_in
        extra_out.extend(qgc_out)
    if isinstance(keep_out, list):
        out["keep_out"] = keep_out + extra_out
    return out


def _chart(spec: dict, role: str, field: str, base_dir: Path, frame: _Frame, domain_m: float | None):
    from swarmplan.io.charts import chart_fences

    return chart_fences(spec, role=role, field=field, base_dir=base_dir, scenario_crs=frame.src,
                        local_crs=frame.local, to_local=frame.to_local,
                        default_margin=DEFAULT_MARGIN_M["chart"] if domain_m is None else domain_m)


def resolve_scenario(raw: dict, base_dir: Path, *, report: list | None = None) -> dict:
    """Scenario with extended features -> basic form (local metres, explicit fences).

    Parameters
    ----------
    raw : dict
        Scenario as loaded from JSON/YAML. Not modified.
    base_dir : Path
        Directory relative chart and ``.plan`` paths start from (the scenario's).
    report : list, optional
        If given, one dict per chart-file fence is appended: ``field``, ``path``,
        ``layers``, ``features``, ``areas``, ``points``, ``lines``, ``polygons_in``,
        ``vertices_in`` (after clipping, before simplification), ``margin_m``,
        ``keep_in``, ``keep_out`` (count), ``vertices_out``, and ``note`` for an
        optional source that gave nothing.

    Returns
    -------
    dict
        A new dict in the contract's basic form; with ``"geo": {"crs", "local_crs"}``
        when the input had a ``crs``. A basic-form input comes back equal.

    Raises
    ------
    ScenarioError
        Bad CRS, missing file or layer, bad filter, malformed points.
    """
    if not uses_extensions(raw):
        return copy.deepcopy(raw)
    report = [] if report is None else report
    frame = _frame(raw)
    out = copy.deepcopy(raw)
    out.pop("crs", None)
    for i, platform in enumerate(_platforms(out)):
        for key in ("start", "finish"):
            if isinstance(platform, dict) and key in platform:
                xy = _points(platform[key], f"platforms[{i}].{key}", single=True)
                platform[key] = frame.to_local(xy)[0].tolist()
    domains = _domains(raw)
    if domains:
        out["domains"] = {
            name: _resolve_domain(d, f"domains.{name}", Path(base_dir), frame, report) if isinstance(d, dict) else d
            for name, d in domains.items()
        }
    for name, d in _domains(out).items():  # not a mapping: the model says so
        if isinstance(d, dict) and is_file_flow(d.get("flow")):
            d["flow"] = _file_flow(d, name, out, Path(base_dir), frame)
    if frame.src is not None:
        out["geo"] = {"crs": frame.src, "local_crs": frame.local}
    return out


def _file_flow(domain: dict, name: str, scenario: dict, base_dir: Path, frame: _Frame) -> dict:
    """A domain's ``{"file": ...}`` flow read and sampled (:mod:`swarmplan.io.flows`)."""
    from swarmplan.io.flows import horizon_s, resolve_flow

    field = f"domains.{name}.flow"
    keep_in = domain.get("keep_in")
    if isinstance(keep_in, dict) and keep_in.get("type") == "circle":
        (cx, cy), = _points(keep_in.get("center"), f"domains.{name}.keep_in.center", single=True)
        r = keep_in.get("radius")
        if not (isinstance(r, (int, float)) and not isinstance(r, bool) and math.isfinite(r) and r > 0):
            raise ScenarioError(f"domains.{name}.keep_in.radius: must be a number > 0 (metres), got {brief(r)}")
        bounds = (cx - r, cy - r, cx + r, cy + r)
    elif isinstance(keep_in, dict) and "points" in keep_in:
        pts = _points(keep_in["points"], f"domains.{name}.keep_in.points", single=False)
        bounds = (*pts.min(axis=0), *pts.max(axis=0))
    else:
        raise ScenarioError(f"{field}: a flow file needs the domain's keep_in to place it")
    to_lonlat = to_xy = None
    if frame.local is not None:
        from swarmplan.io.geo import WGS84, transform_xy

        def to_lonlat(xy):
            return transform_xy(np.asarray(xy, dtype=float), frame.local, WGS84)

        def to_xy(xy):
            return transform_xy(np.asarray(xy, dtype=float), frame.local, frame.src) if frame.src else xy.copy()
    else:
        def to_xy(xy):
            return np.asarray(xy, dtype=float).copy()
    horizon = horizon_s(domain, _platforms(scenario), name, bounds, scenario.get("arrival_window_s") or 0.0)
    return resolve_flow(domain["flow"], field, base_dir, bounds, horizon, to_lonlat, to_xy)
