"""Departure schedule as CSV: one row per platform."""

from __future__ import annotations

import csv
import io
from pathlib import Path

from swarmplan.files import write_text_atomic

#: Column order of :func:`export_schedule_csv`.
SCHEDULE_COLUMNS = ("id", "domain", "departure_s", "arrival_s", "travel_time_s", "length_m", "speed_mps")


def _speed(platform: dict):
    if platform.get("speed_mps") is not None:
        return platform["speed_mps"]
    length, time = platform.get("length_m"), platform.get("travel_time_s")
    return length / time if length is not None and time else None


def export_schedule_csv(plan: dict, path) -> Path:
    """Write the departure schedule of a plan.

    Parameters
    ----------
    plan : dict
        A plan (docs/plan-schema.md).
    path : str or Path
        Output CSV file; written atomically.

    Returns
    -------
    Path
        ``path``. Columns: id, domain, departure_s, arrival_s, travel_time_s,
        length_m, speed_mps (seconds from mission start, metres, m/s); rows in
        plan order. ``speed_mps`` is length / travel time if the plan lacks it.
    """
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(SCHEDULE_COLUMNS)
    for p in plan.get("platforms", []):
        row = {**p, "speed_mps": _speed(p)}
        writer.writerow(["" if row.get(c) is None else row.get(c) for c in SCHEDULE_COLUMNS])
    return write_text_atomic(path, buf.getvalue())
