"""The paper's self-adaptive differential evolution (sec. 2.3, Steps 1-5).

DE/rand/1 mutation with the self-adaptive factor of eq. 20,
``F = 2**lambda * F0``, ``lambda = exp(1 - Gm / (Gm + 1 - G))`` (``2 F0`` at the first
generation, down to ``F0`` at the last), binomial crossover with rate ``CR``,
out-of-bound genes redrawn inside the bounds, and one-to-one selection.
"""

from __future__ import annotations

import math

import numpy as np

from .base import EvolutionarySolver, Population, Run, better_or_equal, distinct_others, redraw_out_of_bounds


def mutation_factor(G: int, Gm: int, F0: float) -> float:
    """The paper's eq. 20 for generation ``G`` (1-based) of ``Gm``; a run given more
    evaluations than ``NP (Gm + 1)`` keeps the last generation's factor after ``Gm``
    (eq. 20 divides by zero at ``G = Gm + 1``)."""
    if Gm < 1:  # no schedule to follow: the constant factor
        return F0
    lam = math.exp(1.0 - Gm / max(Gm + 1.0 - G, 1.0))
    return 2.0**lam * F0


class SaDE(EvolutionarySolver):
    """The paper's SaDE.

    Parameters
    ----------
    population : int, NP (>= 4: DE/rand/1 needs three donors besides the target)
    generations : int, Gm (>= 0); the budget is ``NP * (Gm + 1)`` evaluations
    F0 : float, constant mutation factor (> 0)
    CR : float, crossover rate in [0, 1]

    A run without a stop rule (:class:`~.base.Termination`) runs all ``Gm``
    generations (Step 5, the paper's rule).
    """

    name = "sade"

    def __init__(self, population: int = 200, generations: int = 500, F0: float = 0.3, CR: float = 0.1):
        if int(population) < 4:
            raise ValueError(f"population: must be >= 4 for SaDE (DE/rand/1 needs 3 donors), not {population}")
        if int(generations) < 0:
            raise ValueError(f"generations: must be >= 0, not {generations}")
        if not F0 > 0:
            raise ValueError(f"F0: must be > 0, not {F0}")
        if not 0 <= CR <= 1:
            raise ValueError(f"CR: must be in [0, 1], not {CR}")
        self.population = int(population)
        self.generations = int(generations)
        self.F0 = float(F0)
        self.CR = float(CR)
        self.max_evaluations = self.population * (self.generations + 1)

    def initial_size(self, dim: int, budget: int | None = None) -> int:
        return self.population  # Step 2: NP random individuals inside the bounds

    def trials(self, run: Run) -> np.ndarray:
        # Step 4: mutate (DE/rand/1, eq. 20), cross over, redraw.
        # Step 5 (terminate at Gm) is the budget of NP (Gm + 1) evaluations.
        rng, X = run.rng, run.pop.X
        NP, D = X.shape
        F = mutation_factor(run.generation, self.generations, self.F0)
        r = distinct_others(rng, NP, 3)
        V = X[r[:, 0]] + F * (X[r[:, 1]] - X[r[:, 2]])
        cross = rng.random((NP, D)) < self.CR
        cross[np.arange(NP), rng.integers(0, D, NP)] = True
        return redraw_out_of_bounds(np.where(cross, V, X), run.lower, run.upper, rng)

    def select(self, run: Run, trial: Population) -> Population:
        # Step 4: one-to-one selection, in place.
        pop = run.pop
        keep = better_or_equal(trial.f, trial.cv, pop.f, pop.cv)
        pop.replace(np.arange(len(pop.X)), trial, keep)
        return pop
