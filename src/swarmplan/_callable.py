"""Modules that are also their main function: ``swarmplan.plan(...)``,
``swarmplan.robustness(...)``.

``import swarmplan.plan`` gives the module (the :class:`~swarmplan.plan.Plan` result
object lives there), and calling it plans. ``help()`` and ``inspect.signature()``
show the function's documentation, then the module's.
"""

from __future__ import annotations

import importlib
import inspect
import sys
import types


class CallableModule(types.ModuleType):
    # Properties, so the function's module is imported only when first called or inspected.

    def __call__(self, *args, **kwargs):
        return self.__wrapped__(*args, **kwargs)

    @property
    def __wrapped__(self):
        target = self.__dict__["_callable_target"]
        if callable(target):
            return target
        module, name = target  # imported on first use: the module cannot import it
        return getattr(importlib.import_module(module), name)

    @property
    def __doc__(self):
        return f"{self.__wrapped__.__doc__ or ''}\n\nThe module: {self.__dict__.get('_module_doc') or ''}"

    @property
    def __signature__(self):
        return inspect.signature(self.__wrapped__)


def make_callable(module_name: str, target) -> None:
    """Make the (already imported) module ``module_name`` call ``target`` when called:
    a function, or ``"package.module:function"`` for one in a module that imports this
    one (``swarmplan.plan`` calls :func:`swarmplan.planner.plan`)."""
    module = sys.modules[module_name]
    module.__dict__["_module_doc"] = module.__dict__.get("__doc__")
    module.__dict__["_callable_target"] = target if callable(target) else tuple(target.split(":"))
    module.__class__ = CallableModule
