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
    point_format = None
    if uses_extensions(raw):
        from swarmplan.io.resolve import resolve_scenario  # pyproj/pyogrio: only when needed

        raw = resolve_scenario(raw, base_dir)
        if isinstance(raw.get("geo"), dict) and "crs" in raw["geo"]:
            from swarmplan.io.geo import point_formatter

            point_format = point_formatter(raw["geo"])
    else:
        warn_degree_like(raw)
    sc = validate_scenario(raw, point_format)
    if sc.geo is not None:  # a resolved scenario given again: its CRSs, before any work
        from swarmplan.io.geo import check_geo

        check_geo(sc.geo)
    if source is None:
        sc._builtin = True
    elif not isinstance(source, dict):
        # Absolute, links kept: the files it names are found from the folder it was read
        # in (a linked scenario's charts beside the link, not beside its target).
        sc._path = str(Path(source).absolute())
    return sc


def warn_degree_like(raw: dict) -> None:
    """Warn when a scenario without a ``crs`` has coordinates that look like lon/lat.

    Such a scenario is read as metres: a harbour of 0.05 "metres". The test: every
    point lies within lon/lat bounds (|x| <= 180, |y| <= 90), the points span less
    than 2 units, and some are not whole numbers (metre scenarios rarely have all
    three).
    """
    import warnings

    from swarmplan.errors import ScenarioWarning

    pts = list(_points_of(raw))
    if len(pts) < 2:
        return
    try:
        xs, ys = [float(p[0]) for p in pts], [float(p[1]) for p in pts]
    except (TypeError, ValueError, IndexError):
        return  # malformed: validation will say so
    span = max(max(xs) - min(xs), max(ys) - min(ys))
    if (all(abs(x) <= 180 for x in xs) and all(abs(y) <= 90 for y in ys) and span < 2.0
            and any(v != int(v) for v in xs + ys if v == v)):
        warnings.warn(f"coordinates look like degrees (all within lon/lat bounds, spanning {span:.3g}) but "
                      f"the scenario has no \"crs\": they are read as metres; add \"crs\": \"EPSG:4326\" "
                      f"if they are lon/lat", ScenarioWarning, stacklevel=3)


def _points_of(raw: dict):
    """Starts, finishes and fence points of a scenario as written (no validation)."""
    platforms = raw.get("platforms")
    for p in platforms if isinstance(platforms, list) else []:  # anything else: validation says so
        if isinstance(p, dict):
            yield from (p[k] for k in ("start", "finish") if isinstance(p.get(k), (list, tuple)))
    domains = raw.get("domains")
    for d in domains.values() if isinstance(domains, dict) else []:
        if not isinstance(d, dict):
            continue
        keep_out = d.get("keep_out") if isinstance(d.get("keep_out"), list) else []
        for f in [d.get("keep_in"), *keep_out]:
            if isinstance(f, dict):
                if isinstance(f.get("points"), list):
                    yield from (q for q in f["points"] if isinstance(q, (list, tuple)))
                if isinstance(f.get("center"), (list, tuple)):
                    yield f["center"]


def scenario_for_plan(source: dict | None, given: str | Path | None,
                      option: str = "--scenario") -> tuple[Scenario, str | None]:
    """The scenario to draw, export or check a plan against, and a note for the user.

    Parameters
    ----------
    source : dict or None
        The plan's record of its scenario (:meth:`Scenario.source`); None for plans
        written before plans recorded it.
    given : path or None
        The scenario the user named. None: the plan's own (its file, or the built-in).
    option : str
        How the user names a scenario, for messages.

    Returns
    -------
    (Scenario, str or None)
        The scenario, and a note to show (or None).

    Raises
    ------
    ScenarioError
        ``given`` is not the scenario the plan was made for (content hashes differ), or
        the plan's own scenario file is gone or has changed.
    """
    from swarmplan.errors import ScenarioError

    if given is not None:
        sc = load_scenario(given)
        if source and source.get("sha256") and source["sha256"] != sc.content_hash():
            named = given if isinstance(given, (str, Path)) else f"scenario {sc.name!r}"
            raise ScenarioError(f"{option}: {named} is not the scenario this plan was made for "
                                f"({_describe(source)}; {named} poses a different problem: "
                                f"{sc.content_hash()[:19]}); omit {option} to use the plan's own")
        return sc, None
    if not source:
        return load_scenario(None), (f"the plan does not record its scenario: using the built-in example "
                                     f"(give {option} for another)")
    if source.get("builtin"):
        sc = load_scenario(None)
    elif source.get("path"):
        path = Path(source["path"])
        if not path.is_file():
            raise ScenarioError(f"{option}: the plan's scenario {path} is no longer there; give {option}")
        sc = load_scenario(path)
    else:
        raise ScenarioError(f"{option}: the plan was made for a scenario given as a mapping, not a file; "
                            f"give {option}")
    if source.get("sha256") and source["sha256"] != sc.content_hash():
        where = "the built-in example" if source.get("builtin") else str(source["path"])
        raise ScenarioError(f"{option}: {where} has changed since this plan was made ({_describe(source)}, "
                            f"now {sc.content_hash()[:19]}): plan again, or `swarmplan check` the plan against it")
    return sc, None


def _describe(source: dict) -> str:
    where = "built-in" if source.get("builtin") else source.get("path") or "a mapping"
    return f"plan: {source.get('name')!r} from {where}, {str(source.get('sha256'))[:19]}"
