"""Population-based solvers.  They see a black box ``func(X) -> (f, cv, aux)`` and a box
of bounds, nothing of boats or drones (see :mod:`swarmplan.solvers.base`)."""

from __future__ import annotations

from .base import Convergence, EvolutionarySolver, Progress, Solver, SolverResult
from .lshade import LSHADE
from .sade import SaDE

#: Algorithm name -> solver class.  Each is built explicitly by the planner's options.
SOLVERS: dict[str, type[EvolutionarySolver]] = {"sade": SaDE, "lshade": LSHADE}

__all__ = ["SOLVERS", "Convergence", "EvolutionarySolver", "Progress", "Solver", "SolverResult", "SaDE", "LSHADE"]
