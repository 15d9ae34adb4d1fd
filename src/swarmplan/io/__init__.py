"""Input/output around the planning core: scenario files, geographic scenarios, exports.

Loading:
    :func:`load_scenario` (file, dict, ``None`` for the built-in example -> a validated
    :class:`~swarmplan.scenario.Scenario`), :func:`raw_scenario` (the scenario as
    written, and its folder).
Pre-processing (before the scenario model validates):
    :func:`resolve_scenario` turns ``"crs"``, ``{"type": "file"}`` chart fences and
    ``"qgc_fence"`` into the contract's basic form (local metres, explicit fences).
Post-processing (from a plan):
    :func:`export_qgc_plans` (missions fitted to :func:`firmware_limits`),
    :func:`export_geojson`, :func:`export_kml`, :func:`export_schedule_files`
    (:func:`export_schedule_csv` and per-waypoint times), :func:`add_lonlat`.
QGroundControl:
    :func:`import_qgc_fences`, :func:`read_fence_record` (fences, inclusion rule,
    breach return, rally points), :func:`read_qgc_mission`.
Coordinates:
    :func:`to_geographic`, :func:`from_geographic` (local metres <-> WGS84 lon/lat).

The names are imported on first use: pyproj and pyogrio load only when a
geographic feature is used, never for a local-metre scenario.
"""

from __future__ import annotations

import importlib

# public name -> submodule that defines it
_WHERE = {
    "add_lonlat": "geo",
    "export_geojson": "geojson",
    "export_inputs": "_common",
    "geojson_text": "geojson",
    "kml_document": "kml",
    "export_kml": "kml",
    "export_qgc_plans": "qgc",
    "export_schedule_csv": "schedule",
    "export_schedule_files": "schedule",
    "firmware_limits": "firmware",
    "parse_start_time": "schedule",
    "from_geographic": "geo",
    "import_qgc_fences": "qgc_import",
    "load_scenario": "loader",
    "raw_scenario": "loader",
    "scenario_for_plan": "loader",
    "read_fence_record": "qgc_import",
    "read_qgc_mission": "qgc_import",
    "read_scenario_file": "loader",
    "resolve_scenario": "resolve",
    "to_geographic": "geo",
    "uses_extensions": "extensions",
    "vehicle_missions": "qgc",
    "write_qgc_plans": "qgc",
}

__all__ = sorted(_WHERE)


def __getattr__(name: str):
    if name not in _WHERE:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{_WHERE[name]}"), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_WHERE))
