"""Population-based solvers.  They see a black box ``func(X) -> (f, cv, aux)`` and a box
of bounds, nothing of boats or drones (see :mod:`swarmplan.solvers.base`)."""

from __future__ import annotations

from .base import Progress, SolverResult
from .lshade import LSHADE
from .sade import SaDE

SOLVERS = {"sade": SaDE, "lshade": LSHADE}


def make_solver(name: str, **options):
    """Instantiate the solver called ``name`` with the options it understands."""
    try:
        cls = SOLVERS[name]
    except KeyError:
        raise ValueError(f"unknown algorithm {name!r} (choose from {', '.join(sorted(SOLVERS))})") from None
    import inspect

    accepted = inspect.signature(cls).parameters
    return cls(**{k: v for k, v in options.items() if k in accepted and v is not None})


__all__ = ["SOLVERS", "make_solver", "Progress", "SolverResult", "SaDE", "LSHADE"]
