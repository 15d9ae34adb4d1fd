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
    The geo-fence of a QGroundControl plan (:func:`swarmplan.io.qgc_import.import_qgc_fences`):
    its inclusion fence is the keep-in (the domain must then not give one), its
    exclusion fences are appended to ``keep_out``.
"""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np

from swarmplan.errors import ScenarioError
from swarmplan.io.charts import chart_fences, clip_polygon
from swarmplan.io.extensions import domains_of as _domains
from swarmplan.io.extensions import fences_of as _fences
from swarmplan.io.extensions import uses_extensions
from swarmplan.io.geo import WGS84, choose_local_plane, parse_crs, transform_xy
from swarmplan.io.qgc_import import import_qgc_fences


def _points(value, field: str, single: bool) -> np.ndarray:
    """Validate a point ([x, y]) or point list; (n, 2) float array."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        arr = None
    shape_ok = arr is not None and (arr.shape == (2,) if single else (arr.ndim == 2 and arr.shape[1:] == (2,)))
    if not shape_ok or not np.all(np.isfinite(arr)):
        what = "[x, y]" if single else "a list of [x, y] points"
        raise ScenarioError(f"{field}: must be {what}, got {value!r}")
    return arr.reshape(-1, 2)


def _sample_points(raw: dict) -> list:
    """Points of the scenario in its own CRS, to centre the local plane on."""
    pts: list = []
    for i, p in enumerate(raw.get("platforms") or []):
        for key in ("start", "finish"):
            if isinstance(p, dict) and key in p:
                pts.extend(_points(p[key], f"platforms[{i}].{key}", single=True))
    for name, domain in _domains(raw).items():
        for suffix, fence in _fences(domain):
            field = f"domains.{name}.{suffix}"
            kind = fence.get("type")
            if kind == "polygon" and "points" in fence:
                pts.extend(_points(fence["points"], f"{field}.points", single=False))
            elif kind == "circle" and "center" in fence:
                pts.extend(_points(fence["center"], f"{field}.center", single=True))
            elif kind == "file" and isinstance(fence.get("clip"), list):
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
        return arr.copy() if self.src is None else transform_xy(arr, self.src, self.local)

    def from_wgs84(self, lonlat, field: str) -> np.ndarray:
        if self.local is None:
            raise ScenarioError(f"{field}: QGroundControl fences are lon/lat; give the scenario a top-level \"crs\"")
        return transform_xy(lonlat, WGS84, self.local)


def _frame(raw: dict) -> _Frame:
    crs = raw.get("crs")
    geo = raw.get("geo")
    if crs is not None:
        parse_crs(crs)
        pts = _sample_points(raw)
        if not pts:
            raise ScenarioError("crs: the scenario has no points to centre the local plane on")
        return _Frame(crs, choose_local_plane(pts, crs))
    if isinstance(geo, dict) and "local_crs" in geo:
        # Already resolved once: points are local, files still need reprojection.
        parse_crs(geo["local_crs"], "geo.local_crs")
        return _Frame(None, geo["local_crs"])
    return _Frame(None, None)


def _explicit_fence(fence: dict, field: str, frame: _Frame) -> dict:
    out = dict(fence)
    if fence.get("type") == "polygon" and "points" in fence:
        out["points"] = frame.to_local(_points(fence["points"], f"{field}.points", single=False)).tolist()
    elif fence.get("type") == "circle" and "center" in fence:
        out["center"] = frame.to_local(_points(fence["center"], f"{field}.center", single=True))[0].tolist()
    return out


def _qgc_fences(domain: dict, field: str, base_dir: Path, frame: _Frame):
    rel = domain["qgc_fence"]
    if not isinstance(rel, str):
        raise ScenarioError(f"{field}.qgc_fence: must be a .plan file name")
    path = Path(base_dir) / rel
    if not path.is_file():
        raise ScenarioError(f"{field}.qgc_fence: file not found: {rel}")
    fences = import_qgc_fences(path)

    def local(fence):
        out = dict(fence)
        if fence["type"] == "polygon":
            out["points"] = frame.from_wgs84(fence["points"], f"{field}.qgc_fence").tolist()
        else:
            out["center"] = frame.from_wgs84([fence["center"]], f"{field}.qgc_fence")[0].tolist()
        return out

    keep_in = None if fences["keep_in"] is None else local(fences["keep_in"])
    return keep_in, [local(f) for f in fences["keep_out"]]


def _chart_named(fence: dict | None, spec: dict) -> dict | None:
    """A chart-derived fence named ``chart:<file>[:<its own name>]``, so pictures can
    draw it as land rather than as a plain keep-out (``swarmplan.report``)."""
    if fence is None:
        return None
    own = fence.get("name")
    return {**fence, "name": f"chart:{Path(str(spec.get('path'))).name}" + (f":{own}" if own else "")}


def _resolve_domain(domain: dict, field: str, base_dir: Path, frame: _Frame, report) -> dict:
    out = dict(domain)
    chart_args = dict(base_dir=base_dir, scenario_crs=frame.src, local_crs=frame.local, to_local=frame.to_local)
    extra_out: list = []
    keep_in = domain.get("keep_in")
    if isinstance(keep_in, dict) and keep_in.get("type") == "file":
        fence, holes, stats = chart_fences(keep_in, role="keep_in", field=f"{field}.keep_in", **chart_args)
        out["keep_in"] = _chart_named(fence, keep_in)
        extra_out.extend(_chart_named(h, keep_in) for h in holes)
        report.append(stats)
    elif isinstance(keep_in, dict):
        out["keep_in"] = _explicit_fence(keep_in, f"{field}.keep_in", frame)
    keep_out = domain.get("keep_out", [])
    if isinstance(keep_out, list):
        resolved = []
        for j, fence in enumerate(keep_out):
            sub = f"{field}.keep_out[{j}]"
            if isinstance(fence, dict) and fence.get("type") == "file":
                _, polys, stats = chart_fences(fence, role="keep_out", field=sub, **chart_args)
                resolved.extend(_chart_named(f, fence) for f in polys)
                report.append(stats)
            elif isinstance(fence, dict):
                resolved.append(_explicit_fence(fence, sub, frame))
            else:
                resolved.append(fence)  # let the model report it
        keep_out = resolved
    if "qgc_fence" in domain:
        qgc_in, qgc_out = _qgc_fences(domain, field, base_dir, frame)
        del out["qgc_fence"]
        if qgc_in is not None:
            if "keep_in" in domain:
                raise ScenarioError(f"{field}.qgc_fence: has an inclusion fence but the domain already has a keep_in")
            out["keep_in"] = qgc_in
        extra_out.extend(qgc_out)
    if isinstance(keep_out, list):
        out["keep_out"] = keep_out + extra_out
    return out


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
        ``features``, ``polygons_in``, ``vertices_in`` (after clipping, before
        simplification), ``keep_in``, ``keep_out`` (count), ``vertices_out``.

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
    for i, platform in enumerate(out.get("platforms") or []):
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
    if frame.src is not None:
        out["geo"] = {"crs": frame.src, "local_crs": frame.local}
    return out
