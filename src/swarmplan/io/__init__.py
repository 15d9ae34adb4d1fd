"""Input/output around the planning core: geographic scenarios, chart files, exports.

Pre-processing (before the scenario model validates):
    :func:`resolve_scenario` turns ``"crs"``, ``{"type": "file"}`` chart fences and
    ``"qgc_fence"`` into the contract's basic form (local metres, explicit fences).
Post-processing (from a plan):
    :func:`export_qgc_plans`, :func:`export_geojson`, :func:`export_schedule_csv`.
QGroundControl:
    :func:`import_qgc_fences`, :func:`read_qgc_mission`.
Coordinates:
    :func:`to_geographic`, :func:`from_geographic` (local metres <-> WGS84 lon/lat).
"""

from swarmplan.io.geo import from_geographic, to_geographic
from swarmplan.io.geojson import export_geojson
from swarmplan.io.qgc import export_qgc_plans, import_qgc_fences, read_qgc_mission
from swarmplan.io.resolve import resolve_scenario, uses_extensions
from swarmplan.io.schedule import export_schedule_csv

__all__ = [
    "export_geojson",
    "export_qgc_plans",
    "export_schedule_csv",
    "from_geographic",
    "import_qgc_fences",
    "read_qgc_mission",
    "resolve_scenario",
    "to_geographic",
    "uses_extensions",
]
