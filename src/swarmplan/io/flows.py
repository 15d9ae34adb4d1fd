"""Gridded flows read from forecast files: CF-NetCDF (xarray) and GRIB (cfgrib, ecCodes).

A domain's ``flow`` may name a file instead of a steady flow::

    "flow": {"file": "current.nc", "valid_from": "2025-03-01T09:30:00Z"}
    "flow": {"file": "era5.grib", "filter_by_keys": {"typeOfLevel": "isobaricInhPa", "level": 1000},
             "valid_from": "2017-10-18T18:00:00Z"}

The two components are found by their CF standard names (``eastward_sea_water_velocity``
and ``northward_sea_water_velocity`` for a current, ``eastward_wind`` and
``northward_wind`` for a wind: whichever the file holds), else by the names ``u``/``v``, ``uo``/``vo`` or
``u10``/``v10``, or as ``"variables": ["U", "V"]`` says.  A dimension besides time and
space (a level) is chosen with ``"select": {"isobaricInhPa": 1000}`` (GRIB: or with
``filter_by_keys``); one of a single value is dropped.

The field is sampled once, here, onto a regular grid over the domain's keep-in in the
scenario's local plane (bilinear interpolation in the file's own coordinates, longitude
and latitude or the scenario's x/y), and in time onto a regular axis in seconds from
``valid_from`` (the moment the mission starts, t = 0); the kernels interpolate that grid
bilinearly in space and linearly in time (:func:`swarmplan.timeline.sample_field`).  A
file that does not cover the keep-in, or the mission's times (from ``valid_from`` to
:data:`HORIZON_FACTOR` times the slowest vehicle's time across its keep-in, plus the
scenario's arrival window), is refused
(one line), unless the flow says ``"hold_edges": true``: values beyond the file's edges
are then those at its edges.  A file with one time is a field constant in time.

The result is the basic form :class:`swarmplan.scenario.GridFlow` validates.
"""

from __future__ import annotations

import math
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from swarmplan.errors import ScenarioError, brief

#: Keys of a file flow.
FLOW_FILE_KEYS = frozenset({"file", "variables", "select", "filter_by_keys", "valid_from", "hold_edges",
                            "tolerance_mps", "engine"})
#: CF standard names of the components: a current, a wind (whichever the file holds).
CF_NAMES = {"surface": ("eastward_sea_water_velocity", "northward_sea_water_velocity"),
            "air": ("eastward_wind", "northward_wind")}
#: Variable names tried when no standard name matches, in order.
SHORT_NAMES = (("u", "v"), ("uo", "vo"), ("u10", "v10"))
#: The file must cover the mission from ``valid_from`` for this many times the slowest
#: vehicle's straight time across its domain's keep-in (the mission's length is not
#: known before planning).
HORIZON_FACTOR = 3.0
#: Most grid nodes per side of the resampled field.
GRID_MAX = 32
GRIB_SUFFIXES = (".grib", ".grb", ".grib1", ".grib2", ".grb2")
EXTRA_HINT = "pip install 'swarmplan[flows]'"


def is_file_flow(flow) -> bool:
    """True for a ``{"file": ...}`` flow (to be read here); False for a steady one, and for
    one already read (its ``grid`` holds the field; ``file`` only says where it came from)."""
    return isinstance(flow, dict) and "file" in flow and "grid" not in flow


def _missing(module: str, what: str, field: str) -> ScenarioError:
    return ScenarioError(f"{field}: reading {what} needs the optional {module} package: {EXTRA_HINT}")


def _xarray(field: str):
    """xarray, or a one-line error saying which extra to install."""
    try:
        import xarray
    except ImportError:
        raise _missing("xarray", "gridded flows", field) from None
    return xarray


def _utc(text, field: str) -> datetime:
    try:
        when = datetime.fromisoformat(str(text).strip().replace("Z", "+00:00"))
    except ValueError:
        when = None
    if when is None or when.tzinfo is None:
        raise ScenarioError(f"{field}: {brief(text)} is not an ISO 8601 time with a time zone "
                            "(e.g. 2025-03-01T09:30:00Z)")
    return when.astimezone(timezone.utc)


def _open(path: Path, spec: dict, field: str):
    """The file's u and v DataArrays (one per component)."""
    xr = _xarray(field)
    grib = path.suffix.lower() in GRIB_SUFFIXES
    names = spec.get("variables")
    try:
        if grib:
            try:
                import cfgrib  # noqa: F401  (xarray's "cfgrib" engine)
            except ImportError:
                raise _missing("cfgrib", "GRIB files", field) from None
            try:
                import eccodes  # noqa: F401  (cfgrib needs the ecCodes library)
            except (ImportError, RuntimeError):
                raise ScenarioError(f"{field}: reading GRIB files needs the ecCodes library: {EXTRA_HINT}") from None
            keys = dict(spec.get("filter_by_keys") or {})
            out = []
            for k, short in enumerate(names or ("u", "v")):
                ds = xr.open_dataset(path, engine="cfgrib",
                                     backend_kwargs={"filter_by_keys": {**keys, "shortName": short}, "indexpath": ""})
                if not ds.data_vars:
                    raise ScenarioError(f"{field}: {path.name} has no GRIB messages with shortName {short!r}"
                                        + (f" and {keys}" if keys else ""))
                out.append(ds[list(ds.data_vars)[0]])
            return out
        ds = xr.open_dataset(path, engine=spec.get("engine"))
    except ScenarioError:
        raise
    except (OSError, ValueError, KeyError, RuntimeError) as err:
        raise ScenarioError(f"{field}: cannot read {path.name}: {str(err).splitlines()[0][:200]}") from None
    if names is not None:
        missing = [n for n in names if n not in ds.data_vars]
        if missing:
            raise ScenarioError(f"{field}.variables: {path.name} has no variable {missing[0]!r}")
        return [ds[n] for n in names]
    by_std = {ds[n].attrs.get("standard_name"): n for n in ds.data_vars}
    found = [pair for pair in CF_NAMES.values() if all(s in by_std for s in pair)]
    if len(found) > 1:
        raise ScenarioError(f"{field}: {path.name} holds both a current and a wind; name the components with "
                            "\"variables\"")
    if found:
        return [ds[by_std[s]] for s in found[0]]
    for pair in SHORT_NAMES:
        if all(n in ds.data_vars for n in pair):
            return [ds[n] for n in pair]
    names = " or ".join("/".join(pair) for pair in CF_NAMES.values())
    raise ScenarioError(f"{field}: {path.name} has no flow components (CF standard names {names}, or "
                        "variables u/v, uo/vo, u10/v10); name them with \"variables\"")


_LON = ("longitude", "lon")
_LAT = ("latitude", "lat")


def _reduce(da, spec: dict, field: str):
    """The component as (time, y, x): level chosen, valid times in one dimension."""
    if "step" in da.dims and "valid_time" in da.coords:  # GRIB forecast steps: time axis = valid time
        da = da.swap_dims({"step": "valid_time"})
    for dim, value in dict(spec.get("select") or {}).items():
        if dim not in da.dims:
            raise ScenarioError(f"{field}.select: the file has no dimension {dim!r} (it has {', '.join(da.dims)})")
        try:
            da = da.sel({dim: value})
        except KeyError:
            raise ScenarioError(f"{field}.select: {dim} has no value {value!r}") from None
    xname = next((n for n in (*_LON, "x") if n in da.dims), None)
    yname = next((n for n in (*_LAT, "y") if n in da.dims), None)
    if xname is None or yname is None:
        raise ScenarioError(f"{field}: the flow needs longitude/latitude (or x/y) dimensions, has {', '.join(da.dims)}")
    tname = next((n for n in ("valid_time", "time") if n in da.dims), None)
    for dim in list(da.dims):
        if dim not in (xname, yname, tname):
            if da.sizes[dim] != 1:
                raise ScenarioError(f"{field}: the flow has {da.sizes[dim]} values of {dim!r}; choose one with "
                                    f"\"select\": {{\"{dim}\": ...}}" + (" or filter_by_keys" if "isobaric" in dim else ""))
            da = da.isel({dim: 0})
    if tname is None:
        da = da.expand_dims("valid_time")
        tname = "valid_time"
    return da.transpose(tname, yname, xname), tname, yname, xname


def resolve_flow(spec: dict, field: str, base_dir: Path, bounds: tuple, horizon_s: float,
                 to_lonlat, to_xy) -> dict:
    """A file flow -> the basic form of a gridded flow (see the module docstring).

    Parameters
    ----------
    spec : the domain's ``flow`` dict (with ``file``)
    field : e.g. ``domains.sea.flow`` (for messages)
    base_dir : where a relative ``file`` starts
    bounds : (xmin, ymin, xmax, ymax), the keep-in's box in local metres
    horizon_s : seconds from ``valid_from`` the file must cover
    to_lonlat : callable (k, 2) local metres -> (k, 2) lon/lat, or None (a local-plane
        scenario: a lon/lat file cannot be placed)
    to_xy : callable (k, 2) local metres -> the scenario's own x/y (a file on x/y)
    """
    unknown = sorted(set(spec) - FLOW_FILE_KEYS)
    if unknown:
        raise ScenarioError(f"{field}.{unknown[0]}: unknown key (a file flow takes {', '.join(sorted(FLOW_FILE_KEYS))})")
    _check_spec(spec, field)
    path = Path(str(spec["file"]))
    path = path if path.is_absolute() else Path(base_dir) / path
    if not path.is_file():
        raise ScenarioError(f"{field}.file: no such file: {path}")
    hold = spec.get("hold_edges", False)
    if not isinstance(hold, bool):
        raise ScenarioError(f"{field}.hold_edges: must be true or false")
    parts = _open(path, spec, field)
    reduced = [_reduce(da, spec, field) for da in parts]
    (u, tname, yname, xname), (v, *_) = reduced
    lonlat = xname in _LON
    if lonlat and to_lonlat is None:
        raise ScenarioError(f"{field}: {path.name} is on longitude/latitude; give the scenario a top-level \"crs\"")
    # Nodes of the local grid: about twice the file's resolution over the keep-in.
    xmin, ymin, xmax, ymax = (float(b) for b in bounds)
    fx, fy = np.asarray(u[xname], dtype=float), np.asarray(u[yname], dtype=float)
    nodes = []
    for lo, hi in ((xmin, xmax), (ymin, ymax)):
        nodes.append(np.linspace(lo, hi, GRID_MAX if hi > lo else 1))
    gx, gy = np.meshgrid(*nodes)
    local = np.column_stack([gx.ravel(), gy.ravel()])
    fxy = to_lonlat(local) if lonlat else to_xy(local)
    if lonlat and fx.min() >= 0.0:  # a 0..360 longitude axis
        fxy[:, 0] = np.mod(fxy[:, 0], 360.0)
    inside = ((fxy[:, 0] >= fx.min()) & (fxy[:, 0] <= fx.max()) & (fxy[:, 1] >= fy.min()) & (fxy[:, 1] <= fy.max()))
    if not inside.all() and not hold:
        raise ScenarioError(f"{field}: {path.name} does not cover the domain's area ({xname} "
                            f"{fx.min():g}..{fx.max():g}, {yname} {fy.min():g}..{fy.max():g}); "
                            "add \"hold_edges\": true to hold its edge values")
    fxy[:, 0] = np.clip(fxy[:, 0], fx.min(), fx.max())
    fxy[:, 1] = np.clip(fxy[:, 1], fy.min(), fy.max())
    # Times: seconds from valid_from.
    times = np.asarray(u[tname].values)
    if np.issubdtype(times.dtype, np.datetime64) and times.size > 1:
        if "valid_from" not in spec:
            raise ScenarioError(f"{field}.valid_from: the file has {times.size} times; say when the mission "
                                "starts (ISO 8601 UTC)")
        start = np.datetime64(_utc(spec["valid_from"], f"{field}.valid_from").replace(tzinfo=None), "ns")
        t_s = (times - start) / np.timedelta64(1, "s")
        if (t_s[0] > 0.0 or t_s[-1] < horizon_s) and not hold:
            raise ScenarioError(f"{field}: {path.name} covers {np.datetime_as_string(times[0], 's')}Z to "
                                f"{np.datetime_as_string(times[-1], 's')}Z, the mission needs from valid_from to "
                                f"{horizon_s / 3600:.1f} h after it; add \"hold_edges\": true to hold its edge values")
    else:
        t_s = np.zeros(1)
        u, v = u.isel({tname: [0]}), v.isel({tname: [0]})
    xr = _xarray(field)
    px = xr.DataArray(fxy[:, 0], dims="node")
    py = xr.DataArray(fxy[:, 1], dims="node")
    comp = []
    for da in (u, v):
        da = da.sortby(xname).sortby(yname)
        vals = np.asarray(da.interp({xname: px, yname: py}, method="linear").values, dtype=float)  # (nt, node)
        if not np.all(np.isfinite(vals)):
            raise ScenarioError(f"{field}: {path.name} has missing values over the domain's area (land or fill)")
        raw = np.asarray(da.values, dtype=float)
        if raw.size and np.all(raw == raw.flat[0]):  # a constant field stays exactly that constant
            vals[:] = raw.flat[0]
        comp.append(vals)
    # A regular time axis (the kernels index it directly): the file's smallest step.
    if t_s.size > 1:
        dt = float(np.min(np.diff(t_s)))
        if not dt > 0:
            raise ScenarioError(f"{field}: the file's times are not increasing")
        axis = np.arange(t_s[0], t_s[-1] + 0.5 * dt, dt)
        comp = [np.stack([np.interp(axis, t_s, c[:, k]) for k in range(c.shape[1])], axis=1) for c in comp]
    else:
        axis, dt = t_s, 1.0
    nx, ny = len(nodes[0]), len(nodes[1])
    dx = (xmax - xmin) / (nx - 1) if nx > 1 else 1.0
    dy = (ymax - ymin) / (ny - 1) if ny > 1 else 1.0
    out = {"grid": {"x0": xmin, "y0": ymin, "dx": dx, "dy": dy, "nx": nx, "ny": ny,
                    "t0_s": float(axis[0]), "dt_s": dt, "nt": int(len(axis)),
                    "u": [float(a) for a in comp[0].ravel()], "v": [float(a) for a in comp[1].ravel()]},
           "hold_edges": hold, "file": str(path)}
    if "tolerance_mps" in spec:
        out["tolerance_mps"] = spec["tolerance_mps"]
    if "valid_from" in spec:  # as text (an unquoted YAML time is read as a datetime)
        out["valid_from"] = _utc(spec["valid_from"], f"{field}.valid_from").isoformat().replace("+00:00", "Z")
    return out


def _check_spec(spec: dict, field: str) -> None:
    """Refuse a file flow's keys of the wrong kind, naming the key."""
    names = spec.get("variables")
    if names is not None and not (isinstance(names, list) and len(names) == 2
                                  and all(isinstance(n, str) and n for n in names)):
        raise ScenarioError(f"{field}.variables: must be the two component names [u, v], got {brief(names)}")
    for key in ("select", "filter_by_keys"):
        if spec.get(key) is not None and not isinstance(spec[key], dict):
            raise ScenarioError(f"{field}.{key}: must be a mapping of names to values, got {brief(spec[key])}")
    if spec.get("engine") is not None and not isinstance(spec["engine"], str):
        raise ScenarioError(f"{field}.engine: must be an xarray engine name, got {brief(spec['engine'])}")
    if not isinstance(spec.get("file"), str) or not spec["file"]:
        raise ScenarioError(f"{field}.file: must be a file name, got {brief(spec.get('file'))}")


def horizon_s(raw_domain: dict, platforms: list, name: str, bounds: tuple, window_s=0.0) -> float:
    """Seconds a flow file must cover from ``valid_from`` for a domain
    (:data:`HORIZON_FACTOR` times its slowest vehicle's straight time across its keep-in,
    plus the arrival window: a held vehicle moves up to that much later)."""
    speeds = [p.get("speed_mps", 1.0) for p in platforms if isinstance(p, dict) and p.get("domain") == name]
    # A speed that is not a positive number is left out here: validation refuses it next.
    speeds = [float(v) for v in speeds if isinstance(v, (int, float)) and not isinstance(v, bool)
              and math.isfinite(v) and v > 0]
    window = float(window_s) if isinstance(window_s, (int, float)) and math.isfinite(window_s) else 0.0
    return _horizon(bounds, speeds, max(window, 0.0))


def _horizon(bounds: tuple, speeds: list, window_s: float) -> float:
    diag = math.hypot(bounds[2] - bounds[0], bounds[3] - bounds[1])
    return HORIZON_FACTOR * diag / max(min(speeds, default=1.0), 1e-3) + window_s


def check_cover(sc) -> None:
    """Refuse a forecast file that does not cover the mission of a scenario whose arrival
    window was widened after it was loaded (``--arrival-window``): its times must reach
    :func:`horizon_s` with that window, unless it holds its edge values.

    Raises
    ------
    ScenarioError
        ``arrival_window_s: ...`` naming the domain's flow file and the times it covers.
    """
    for name, dom in sc.domains.items():
        grid = getattr(dom.flow, "grid", None)
        if grid is None or dom.flow.hold_edges or dom.flow.file is None or grid.nt < 2:
            continue
        speeds = [p.speed_mps for p in sc.platforms if p.domain == name]
        need = _horizon(dom.keep_in.shape().bounds, speeds, sc.window_s)
        end = grid.t0_s + (grid.nt - 1) * grid.dt_s
        if grid.t0_s > 0.0 or end < need:
            raise ScenarioError(f"arrival_window_s: with {sc.window_s:g} s the mission needs domains.{name}.flow "
                                f"until {need / 3600:.1f} h after valid_from, {Path(dom.flow.file).name} ends "
                                f"{end / 3600:.1f} h after it; add \"hold_edges\": true to hold its edge values, "
                                "or give a shorter window")
