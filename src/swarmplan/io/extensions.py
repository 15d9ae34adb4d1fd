"""Does a raw scenario use the extended features, and which files does it read?
(No pyproj, no pyogrio here.)

Kept apart from :mod:`swarmplan.io.resolve` so that loading a local-metre scenario
never imports the geographic libraries. :func:`input_files` lists what a scenario
reads besides itself, so that no output replaces it.
"""

from __future__ import annotations

import re
from pathlib import Path

#: How a local-plane scenario gets geographic exports (``crs=`` in Python).
CRS_HINT = "give --crs with the CRS its metres are in (e.g. --crs EPSG:32760, UTM zone 60S)"
#: Files GDAL opens beside a shapefile (``.shp``): index, attributes, projection, code
#: page, spatial indexes.
SHAPEFILE_SIDECARS = (".shx", ".dbf", ".prj", ".cpg", ".sbn", ".sbx", ".qix", ".shp.xml")
#: Files opened beside any chart: SQLite journals (GeoPackage) and GDAL's .aux.xml.
CHART_SIDECARS = ("-wal", "-shm", "-journal", ".aux.xml")


def domains_of(raw: dict) -> dict:
    """The ``domains`` mapping of a raw scenario, ``{}`` if it has none."""
    domains = raw.get("domains")
    return domains if isinstance(domains, dict) else {}


def fences_of(domain: dict):
    """(field suffix, fence) for the keep-in and every keep-out of a domain dict."""
    if not isinstance(domain, dict):
        return
    if isinstance(domain.get("keep_in"), dict):
        yield "keep_in", domain["keep_in"]
    keep_out = domain.get("keep_out")
    if isinstance(keep_out, list):
        for j, fence in enumerate(keep_out):
            if isinstance(fence, dict):
                yield f"keep_out[{j}]", fence


def uses_extensions(raw: dict) -> bool:
    """True when the scenario needs :func:`~swarmplan.io.resolve.resolve_scenario`.

    That is: a top-level ``crs``, a domain ``qgc_fence``, a ``{"type": "file"}`` fence,
    or a ``fence_margin_m`` (of a domain or of a fence).
    """
    if not isinstance(raw, dict):
        return False
    if "crs" in raw:
        return True
    for domain in domains_of(raw).values():
        if isinstance(domain, dict) and ("qgc_fence" in domain or "fence_margin_m" in domain):
            return True
        flow = domain.get("flow") if isinstance(domain, dict) else None
        if isinstance(flow, dict) and "file" in flow and "grid" not in flow:  # one already read: its grid
            return True
        if any(f.get("type") == "file" or "fence_margin_m" in f for _, f in fences_of(domain)):
            return True
    return False


def input_files(raw: dict, base_dir: str | Path) -> list[Path]:
    """Every file a raw scenario reads besides itself (what an output must not replace).

    That is each chart file of a ``{"type": "file"}`` fence with the files its reader
    opens beside it (:data:`SHAPEFILE_SIDECARS`, an S-57 cell's update files ``.001``,
    ``.002``, ..., :data:`CHART_SIDECARS`), and each ``qgc_fence`` file (a
    QGroundControl plan or a fences file), and each flow file. Paths start from ``base_dir`` (the
    scenario's folder); missing files are listed too (they cannot be replaced either).

    Parameters
    ----------
    raw : dict
        The scenario as written (not resolved).
    base_dir : str or Path
        The scenario's folder.

    Returns
    -------
    list of Path
    """
    base = Path(base_dir)
    named = []
    for domain in domains_of(raw).values():
        if not isinstance(domain, dict):
            continue
        qgc = domain.get("qgc_fence")
        qgc = qgc.get("path") if isinstance(qgc, dict) else qgc
        if isinstance(qgc, str) and qgc:
            named.append(("qgc", base / qgc))
        named += [("chart", base / f["path"]) for _, f in fences_of(domain)
                  if f.get("type") == "file" and isinstance(f.get("path"), str) and f["path"]]
        flow = domain.get("flow")
        if isinstance(flow, dict) and isinstance(flow.get("file"), str) and flow["file"]:
            named.append(("flow", base / flow["file"]))
    files = []
    for kind, path in named:
        files.append(path)
        if kind == "chart":
            files += _chart_sidecars(path)
    return list(dict.fromkeys(files))


def _chart_sidecars(path: Path) -> list[Path]:
    """The files beside a chart that its reader opens too (those that exist, and the journals)."""
    out = [path.with_name(path.name + s) for s in CHART_SIDECARS]
    suffix = path.suffix.lower()
    s57 = re.fullmatch(r"\.\d{3}", suffix) is not None
    if suffix == ".shp" or s57:
        stem = path.name[: -len(path.suffix)].lower()
        try:
            siblings = list(path.parent.iterdir())
        except OSError:
            siblings = []
        for p in siblings:
            name = p.name.lower()
            if not name.startswith(stem + "."):
                continue
            rest = name[len(stem):]
            if (s57 and re.fullmatch(r"\.\d{3}", rest)) or (not s57 and rest in SHAPEFILE_SIDECARS):
                out.append(p)
    return out
