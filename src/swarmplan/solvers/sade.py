"""The seed paper's self-adaptive differential evolution (sec. 2.3, Steps 1-5).

DE/rand/1 mutation with the self-adaptive factor of eq. 20,
``F = 2**lambda * F0``, ``lambda = exp(1 - Gm / (Gm + 1 - G))`` (``2 F0`` at the first
generation, down to ``F0`` at the last), binomial crossover with rate ``CR``,
out-of-bound genes redrawn inside the bounds, and one-to-one selection.
"""

from __future__ import annotations

import math

import numpy as np

from .base import (Callback, Func, SolverResult, better_or_equal, distinct_others,
                   final_result, notify, redraw_out_of_bounds)


def mutation_factor(G: int, Gm: int, F0: float) -> float:
    """Seed eq. 20 for generation ``G`` (1-based) of ``Gm``."""
    lam = math.exp(1.0 - Gm / (Gm + 1.0 - G))
    return 2.0**lam * F0


class SaDE:
    """The paper's SaDE.

    Parameters
    ----------
    population : int, NP
    generations : int, Gm
    F0 : float, constant mutation factor
    CR : float, crossover rate
    """

    name = "sade"

    def __init__(self, population: int = 200, generations: int = 500, F0: float = 0.3, CR: float = 0.1):
        self.population = int(population)
        self.generations = int(generations)
        self.F0 = float(F0)
        self.CR = float(CR)

    def solve(self, func: Func, lower, upper, rng: np.random.Generator,
              callback: Callback | None = None, x0: np.ndarray | None = None) -> SolverResult:
        lower = np.asarray(lower, dtype=float)
        upper = np.asarray(upper, dtype=float)
        NP, D = self.population, lower.size
        # Step 2: random individuals inside the bounds (plus any seeds the caller gives).
        X = rng.uniform(lower, upper, size=(NP, D))
        if x0 is not None:
            x0 = np.atleast_2d(x0)[:NP]
            X[: len(x0)] = np.clip(x0, lower, upper)
        f, cv, aux = func(X)  # Step 3
        nfev = NP
        interrupted = False
        G = 0
        generations = self.generations if D > 0 else 0  # nothing to search without waypoints
        try:
            if notify(callback, 0, nfev, X, f, cv, aux):
                raise StopIteration
            for G in range(1, generations + 1):
                # Step 4: mutate (DE/rand/1, eq. 20), cross over, redraw, select one-to-one.
                F = mutation_factor(G, self.generations, self.F0)
                r = distinct_others(rng, NP, 3)
                V = X[r[:, 0]] + F * (X[r[:, 1]] - X[r[:, 2]])
                cross = rng.random((NP, D)) < self.CR
                cross[np.arange(NP), rng.integers(0, D, NP)] = True
                U = redraw_out_of_bounds(np.where(cross, V, X), lower, upper, rng)
                fu, cvu, auxu = func(U)
                nfev += NP
                keep = better_or_equal(fu, cvu, f, cv)
                X[keep], f[keep], cv[keep], aux[keep] = U[keep], fu[keep], cvu[keep], auxu[keep]
                # Step 5: terminate at Gm generations (or when the callback asks).
                if notify(callback, G, nfev, X, f, cv, aux):
                    break
        except StopIteration:
            pass
        except KeyboardInterrupt:
            interrupted = True
        return final_result(X, f, cv, nfev, G, interrupted, f"finished {G} generations")
