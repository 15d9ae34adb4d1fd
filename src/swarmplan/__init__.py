"""swarmplan: safe routes and a departure schedule for mixed USV/UAV swarms.

>>> import swarmplan
>>> sc = swarmplan.load_scenario(None)            # the built-in paper lake
>>> p = swarmplan.plan(sc, seed=1, generations=50)  # doctest: +SKIP
>>> p.feasible, p.att_s                              # doctest: +SKIP

``swarmplan.plan`` is both the module :mod:`swarmplan.plan` (the :class:`Plan` result
object; ``import swarmplan.plan`` gives it) and, being callable, the planning function
:func:`swarmplan.planner.plan`.  Likewise ``swarmplan.study(...)`` is
:func:`swarmplan.study.study` (imported on first use).
"""

from __future__ import annotations

import inspect
import sys
import types
from pathlib import Path

from .errors import ScenarioError
from .io.loader import load_scenario
from .plan import Plan
from .planner import check
from .scenario import Scenario


class _CallableModule(types.ModuleType):
    """A module that runs its main function when called: ``swarmplan.plan(scenario, ...)``."""

    def __call__(self, *args, **kwargs):
        return self.__wrapped__(*args, **kwargs)


def _make_callable(name: str, function) -> types.ModuleType:
    """Make the submodule ``name`` callable as ``function`` (help() shows the function)."""
    module = sys.modules[name]
    doc = module.__doc__ or ""
    module.__class__ = _CallableModule
    module.__wrapped__ = function
    module.__doc__ = f"{function.__doc__}\n\nThe module: {doc}" if function.__doc__ else doc
    module.__signature__ = inspect.signature(function)
    return module


def _planner_plan():
    from .planner import plan

    return plan


plan = _make_callable(f"{__name__}.plan", _planner_plan())


def __getattr__(name: str):
    # Studies load pandas, pyarrow and dask: only when asked for (``swarmplan.study``,
    # a callable module like ``swarmplan.plan``; see swarmplan/study.py's last line).
    if name == "study":
        import importlib

        return importlib.import_module(f"{__name__}.study")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _version() -> str:
    """The version in ``pyproject.toml``: read from it in a source tree, else from the
    installed distribution's metadata (which the build took from it)."""
    pyproject = Path(__file__).resolve().parents[2] / "pyproject.toml"
    try:
        import tomllib

        project = tomllib.loads(pyproject.read_text(encoding="utf-8")).get("project", {})
        if project.get("name") == "swarmplan" and "version" in project:
            return str(project["version"])
    except (OSError, ValueError):
        pass
    from importlib import metadata

    try:
        return metadata.version("swarmplan")
    except metadata.PackageNotFoundError:
        return "0+unknown"


__version__ = _version()

__all__ = ["Plan", "Scenario", "ScenarioError", "__version__", "check", "load_scenario", "plan", "study"]
