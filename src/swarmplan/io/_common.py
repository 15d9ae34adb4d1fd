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
from swarmplan.plan import two_or_more


def basic_scenario(scenario: dict, base_dir) -> dict:
    """The scenario in basic form (resolving it if it still uses extensions)."""
    return resolve_scenario(scenario, Path(base_dir) if base_dir is not None else Path.cwd())


def geo_block(mission, scenario: dict, what: str) -> dict:
    """The checked scenario's ``geo`` block, or ScenarioError."""
    geo = mission.geo or scenario.get("geo")
    if not isinstance(geo, dict) or "local_crs" not in geo:
        raise ScenarioError(
            f"geo: {what} needs geographic coordinates, but the scenario has no \"crs\" (local plane only): {CRS_HINT}"
        )
    return geo


def as_mission(scenario: dict, plan):
    """The checked mission of a plan for a basic-form scenario: a :class:`~swarmplan.mission.Mission`
    as it is (the caller's check), else the plan (Plan, dict or file) checked
    (:func:`swarmplan.planner.checked_mission`) in continuous time, whatever check it was
    made with (the discrete check's samples miss a meeting between them), as
    ``swarmplan export`` checks it.

    Every number an export writes comes from this mission, never from the plan file.
    """
    from swarmplan.mission import Mission

    if isinstance(plan, Mission):
        return plan
    from swarmplan.io.loader import load_scenario
    from swarmplan.planner import checked_mission

    return checked_mission(load_scenario(scenario), plan, time_check="continuous")


def lonlat_disagreements(plan, mission, geo: dict | None) -> list[str]:
    """Where a plan file's ``geo`` block or lon/lat paths differ from its checked mission's.

    Parameters
    ----------
    plan : swarmplan.Plan, the file as read
    mission : Mission, its check
    geo : the ``geo`` block the export projects with (None: local plane only)

    Returns
    -------
    One line per disagreement (a lon/lat point farther than :data:`LONLAT_TOL_DEG` from
    the projection of the checked path counts).
    """
    out = []
    if plan.geo and mission.geo and dict(plan.geo) != mission.geo:
        out.append("plan.geo: differs from the scenario's geo block")
    if geo is None or mission.geo is None:
        return out  # a --crs export projects the metres itself, and ignores the file's lon/lat
    by_id = {str(p["id"]): p for p in plan.platforms}
    for v in mission.vehicles:
        entry = by_id[v.id]
        # The flown path as plan_of writes it (a vehicle that stays put: its point twice).
        for key, xy in (("path", v.path), ("flown_path", np.asarray(two_or_more(v.flown_path)))):
            stated = entry.get(f"{key}_lonlat")
            if stated is None:
                continue
            stated = checked_lonlat(stated, f"plan.platforms[{v.id}].{key}_lonlat")
            if stated.shape != xy.shape:
                out.append(f"plan.platforms[{v.id}].{key}_lonlat: has {len(stated)} points, {key} has {len(xy)}")
                continue
            gap = np.abs(stated - to_geographic(xy, geo)).max(initial=0.0)
            if gap > LONLAT_TOL_DEG:
                k = int(np.abs(stated - to_geographic(xy, geo)).max(axis=1).argmax())
                out.append(f"plan.platforms[{v.id}].{key}_lonlat[{k}]: {stated[k].round(7).tolist()} is not "
                           f"where its {key} puts it (off by up to {gap:.2g} degrees)")
    return out


#: How far a plan file's lon/lat point may be from its checked path's projection, degrees (about 1 cm).
LONLAT_TOL_DEG = 1e-7


def domain_fences(scenario: dict, domain: str) -> tuple[dict | None, list[dict]]:
    """(keep_in, keep_out list) of a basic-form scenario's domain; (None, []) if absent."""
    d = (scenario.get("domains") or {}).get(domain) or {}
    return d.get("keep_in"), list(d.get("keep_out") or [])


def written_fences(scenario: dict, domain: str) -> tuple[dict | None, list[dict]]:
    """:func:`domain_fences` as written (:func:`written_fence`; a chart's reopened)."""
    keep_in, keep_out = domain_fences(scenario, domain)
    return ((None if keep_in is None else written_fence(keep_in, "keep_in")),
            [written_fence(f, "keep_out") for f in keep_out])


def export_inputs(scenario: dict, plan, base_dir, crs: str | None, what: str) -> tuple[dict, object, dict]:
    """(basic-form scenario, checked Mission, geo block) for a geographic export.

    ``plan`` is a :class:`~swarmplan.mission.Mission`, or a plan that is checked
    against the scenario (:func:`as_mission`). With ``crs`` (for a scenario without
    ``geo``), the local metres are taken to be in that CRS and transformed from it
    directly. Without it, the scenario's ``geo`` block is required.
    """
    scenario = basic_scenario(scenario, base_dir)
    mission = as_mission(scenario, plan)
    if crs is None:
        return scenario, mission, geo_block(mission, scenario, what)
    parse_crs(crs, "crs")
    return scenario, mission, {"crs": crs, "local_crs": crs}
