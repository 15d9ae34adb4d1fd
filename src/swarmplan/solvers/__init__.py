"""Population-based solvers.  They see a black box ``func(X) -> (f, cv, aux)`` and a box
of bounds, nothing of boats or drones (see :mod:`swarmplan.solvers.base`): run to the
end with ``solve``, or step by step with ``start`` (a :class:`Run`: ask/tell), each run
ending by its :class:`Termination`."""

from __future__ import annotations

from .base import (Convergence, EvolutionarySolver, Progress, Run, Solver, SolverResult, Stagnation, Stuck, Termination,
                   solve_restarting)
from .lshade import LSHADE
from .sade import SaDE

#: Algorithm name -> solver class.  Each is built explicitly by the planner's options.
SOLVERS: dict[str, type[EvolutionarySolver]] = {"sade": SaDE, "lshade": LSHADE}

__all__ = ["SOLVERS", "Convergence", "EvolutionarySolver", "Progress", "Run", "Solver", "SolverResult", "Stagnation",
           "Stuck", "Termination", "SaDE", "LSHADE", "solve_restarting"]
