"""Helpers shared by the exporters: resolved scenario, geo look-up, lon/lat paths."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from swarmplan.errors import ScenarioError
from swarmplan.io.extensions import CRS_HINT
from swarmplan.io.geo import parse_crs, to_geographic
from swarmplan.io.margins import written_fence
from swarmplan.io.resolve import resolve_scenario
from swarmplan.io.schedule import checked_lonlat


def basic_scenario(scenario: dict, base_dir) -> dict:
    """The scenario in basic form (resolving it if it still uses extensions)."""
    return resolve_scenario(scenario, Path(base_dir) if base_dir is not None else Path.cwd())


def geo_block(plan: dict, scenario: dict, what: str) -> dict:
    """The plan's (else the scenario's) ``geo`` block, or ScenarioError."""
    geo = plan.get("geo") or scenario.get("geo")
    if not isinstance(geo, dict) or "local_crs" not in geo:
        raise ScenarioError(
            f"geo: {what} needs geographic coordinates, but the scenario has no \"crs\" (local plane only): {CRS_HINT}"
        )
    return geo


def path_lonlat(platform: dict, geo: dict, key: str = "path") -> np.ndarray:
    """A plan platform's path as lon/lat, shape (n, 2): ``path_lonlat`` or computed from ``path``.

    Either way the points are checked (finite, in range): a plan file is input too.
    """
    field = f"plan.platforms[{platform.get('id')}].{key}"
    if platform.get(f"{key}_lonlat") is not None:
        return checked_lonlat(platform[f"{key}_lonlat"], field + "_lonlat")
    if platform.get(key) is None:
        raise ScenarioError(f"{field}: missing")
    return checked_lonlat(to_geographic(platform[key], geo), field + " (as lon/lat)")


def domain_fences(scenario: dict, domain: str) -> tuple[dict | None, list[dict]]:
    """(keep_in, keep_out list) of a basic-form scenario's domain; (None, []) if absent."""
    d = (scenario.get("domains") or {}).get(domain) or {}
    return d.get("keep_in"), list(d.get("keep_out") or [])


def written_fences(scenario: dict, domain: str) -> tuple[dict | None, list[dict]]:
    """:func:`domain_fences` as written (:func:`written_fence`; a chart's reopened)."""
    keep_in, keep_out = domain_fences(scenario, domain)
    return ((None if keep_in is None else written_fence(keep_in, "keep_in")),
            [written_fence(f, "keep_out") for f in keep_out])


def export_inputs(scenario: dict, plan: dict, base_dir, crs: str | None, what: str) -> tuple[dict, dict, dict]:
    """(basic-form scenario, plan, geo block) for a geographic export.

    With ``crs`` (for a scenario without ``geo``), the local metres are taken to be
    in that CRS and transformed from it directly; a plan's ``path_lonlat`` is then
    ignored. Without it, the plan's or scenario's ``geo`` block is required.
    """
    scenario = basic_scenario(scenario, base_dir)
    if crs is None:
        return scenario, plan, geo_block(plan, scenario, what)
    parse_crs(crs, "crs")
    platforms = [{k: v for k, v in p.items() if k != "path_lonlat"} for p in plan.get("platforms", [])]
    return scenario, {**plan, "platforms": platforms}, {"crs": crs, "local_crs": crs}
