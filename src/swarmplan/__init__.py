"""swarmplan: safe routes and a departure schedule for mixed USV/UAV swarms.

>>> import swarmplan
>>> sc = swarmplan.load_scenario(None)            # the built-in paper lake
>>> p = swarmplan.plan(sc, seed=1, generations=50)  # doctest: +SKIP
>>> p.feasible, p.att_s                              # doctest: +SKIP

``swarmplan.plan`` is both the module :mod:`swarmplan.plan` (the :class:`Plan` result
object; ``import swarmplan.plan`` gives it) and, being callable, the planning function
:func:`swarmplan.planner.plan`.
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
    """A module that plans when called: ``swarmplan.plan(scenario, ...)``."""

    def __call__(self, *args, **kwargs):
        from .planner import plan

        return plan(*args, **kwargs)


def _make_plan_callable() -> types.ModuleType:
    from . import planner

    module = sys.modules[f"{__name__}.plan"]
    module.__class__ = _CallableModule
    # What help() and inspect.signature() show: the planning function's documentation.
    module.__wrapped__ = planner.plan
    module.__doc__ = (f"{planner.plan.__doc__}\n\nThe module: {_PLAN_MODULE_DOC}"
                      if planner.plan.__doc__ else _PLAN_MODULE_DOC)
    module.__signature__ = inspect.signature(planner.plan)
    return module


_PLAN_MODULE_DOC = sys.modules[f"{__name__}.plan"].__doc__ or ""
plan = _make_plan_callable()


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

__all__ = ["Plan", "Scenario", "ScenarioError", "__version__", "check", "load_scenario", "plan"]
