"""Scenario files in, validated :class:`~swarmplan.scenario.Scenario` out.

This is where a scenario meets file formats: JSON/YAML (:func:`swarmplan.files.read_mapping`),
the built-in example, and the extended features (``crs``, chart files,
``qgc_fence``), which :mod:`swarmplan.io.resolve` turns into the basic form before
:func:`swarmplan.scenario.validate_scenario` checks it.  The geographic modules
(pyproj, pyogrio) are imported only when a scenario uses an extension.
"""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path

from swarmplan.files import read_mapping
from swarmplan.io.extensions import uses_extensions
from swarmplan.scenario import Scenario, validate_scenario

#: The built-in example (the paper's lake trial), in the package data.
DEFAULT_SCENARIO = "paper_lake.json"


def read_scenario_file(path: str | Path) -> tuple[dict, Path]:
    """A scenario file as written (extensions not resolved) and its folder.

    Parameters
    ----------
    path : str or Path
        JSON or YAML file.

    Returns
    -------
    (dict, Path)
        The parsed mapping and the folder relative chart/``.plan`` paths start from.

    Raises
    ------
    ScenarioError
        The file cannot be read or parsed (see :func:`swarmplan.files.read_mapping`).
    """
    path = Path(path)
    return read_mapping(path, what="scenario"), path.parent


def raw_scenario(path: str | Path | None = None) -> tuple[dict, Path]:
    """Like :func:`read_scenario_file`; ``None`` gives the built-in example and the cwd."""
    if path is None:
        text = resources.files("swarmplan.data").joinpath(DEFAULT_SCENARIO).read_text(encoding="utf-8")
        return json.loads(text), Path.cwd()
    return read_scenario_file(path)


def load_scenario(source: str | Path | dict | Scenario | None = None) -> Scenario:
    """Load and validate a scenario.

    Parameters
    ----------
    source : path, dict, Scenario or None
        A JSON or YAML file, a dict in the contract form (relative chart paths
        start from the current directory), or ``None`` for the built-in example
        (the paper lake).  A Scenario is returned as is.

    Returns
    -------
    Scenario
        Local metres; with ``geo`` when the source had a ``crs``.

    Raises
    ------
    ScenarioError
        With one line naming the field (or the file) and the problem.
    """
    if isinstance(source, Scenario):
        return source
    if isinstance(source, dict):
        raw, base_dir = source, Path.cwd()
    else:
        raw, base_dir = raw_scenario(source)
    if uses_extensions(raw):
        from swarmplan.io.resolve import resolve_scenario  # pyproj/pyogrio: only when needed

        raw = resolve_scenario(raw, base_dir)
    sc = validate_scenario(raw)
    if sc.geo is not None:  # a resolved scenario given again: its CRSs, before any work
        from swarmplan.io.geo import check_geo

        check_geo(sc.geo)
    return sc
