"""Helpers shared by the exporters: atomic writes, geo look-up, lon/lat paths."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

from swarmplan.errors import ScenarioError
from swarmplan.io.geo import to_geographic
from swarmplan.io.resolve import resolve_scenario


def atomic_write_text(path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically: temp file in the same directory, then os.replace.

    A reader never sees a half-written file, and a failed write leaves the old file.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        # mkstemp creates 0600 files; give the result the usual umask-based mode.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def basic_scenario(scenario: dict, base_dir) -> dict:
    """The scenario in basic form (resolving it if it still uses extensions)."""
    return resolve_scenario(scenario, Path(base_dir) if base_dir is not None else Path.cwd())


def geo_block(plan: dict, scenario: dict, what: str) -> dict:
    """The plan's (else the scenario's) ``geo`` block, or ScenarioError."""
    geo = plan.get("geo") or scenario.get("geo")
    if not isinstance(geo, dict) or "local_crs" not in geo:
        raise ScenarioError(
            f"geo: {what} needs geographic coordinates, but the scenario has no \"crs\" (local plane only)"
        )
    return geo


def path_lonlat(platform: dict, geo: dict) -> np.ndarray:
    """A plan platform's path as lon/lat, shape (n, 2): ``path_lonlat`` or computed from ``path``."""
    if platform.get("path_lonlat") is not None:
        return np.asarray(platform["path_lonlat"], dtype=float).reshape(-1, 2)
    if platform.get("path") is None:
        raise ScenarioError(f"platforms[{platform.get('id')}].path: missing")
    return to_geographic(platform["path"], geo)


def domain_fences(scenario: dict, domain: str) -> tuple[dict | None, list[dict]]:
    """(keep_in, keep_out list) of a basic-form scenario's domain; (None, []) if absent."""
    d = (scenario.get("domains") or {}).get(domain) or {}
    return d.get("keep_in"), list(d.get("keep_out") or [])
