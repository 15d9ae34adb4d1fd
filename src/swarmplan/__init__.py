"""swarmplan: safe routes and a departure schedule for mixed USV/UAV swarms.

>>> import swarmplan
>>> sc = swarmplan.load_scenario(None)            # the built-in paper lake
>>> p = swarmplan.plan(sc, seed=1, generations=50)  # doctest: +SKIP
>>> p.feasible, p.att_s                              # doctest: +SKIP

``swarmplan.plan`` is both the module :mod:`swarmplan.plan` (the :class:`Plan` result
object; ``import swarmplan.plan`` gives it) and, being callable, the planning function
:func:`swarmplan.planner.plan`; likewise ``swarmplan.robustness`` and ``swarmplan.study``
are their modules and the functions :func:`swarmplan.robustness.robustness` and
:func:`swarmplan.study.study`.

Names are imported on first use: ``import swarmplan`` itself loads neither NumPy nor
the compiled kernels, so the command line starts (and answers ``--version``) at once.
"""

from __future__ import annotations

import importlib
import sys
import types
from pathlib import Path

from ._callable import make_callable
from .errors import ScenarioError

# public name -> (module, attribute); None: the module itself.
_LAZY = {
    "Plan": (".plan", "Plan"),
    "Scenario": (".scenario", "Scenario"),
    "load_scenario": (".io.loader", "load_scenario"),
    "check": (".planner", "check"),
    "plan": (".plan", None),
    "robustness": (".robustness", None),
    "study": (".study", None),  # loads pandas, pyarrow and dask: only when asked for
}


#: Submodules that the package makes callable, and the function a call runs.  The package
#: names the function, so that :mod:`swarmplan.plan` (the result object, below the planner)
#: never refers to the planner above it (see docs/architecture.md).
_CALLABLE = {"plan": "swarmplan.planner:plan"}


class _Package(types.ModuleType):
    """The package, making each of :data:`_CALLABLE` callable as it is first imported
    (the import system binds a new submodule on its package with ``setattr``)."""

    def __setattr__(self, name, value):
        if name in _CALLABLE and isinstance(value, types.ModuleType) and value.__name__ == f"{__name__}.{name}":
            make_callable(value.__name__, _CALLABLE[name])
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package


def __getattr__(name: str):
    try:
        module, attr = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module 'swarmplan' has no attribute {name!r}") from None
    obj = importlib.import_module(module, __name__)
    if attr is not None:
        obj = getattr(obj, attr)
    globals()[name] = obj
    return obj


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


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

__all__ = ["Plan", "Scenario", "ScenarioError", "__version__", "check", "load_scenario", "plan", "robustness", "study"]
