"""L-SHADE: success-history adaptive DE with linear population size reduction.

Tanabe & Fukunaga, "Improving the search performance of SHADE using linear population
size reduction", IEEE CEC 2014.  Per generation:

- each target draws a memory slot ``r``; ``CR ~ N(M_CR[r], 0.1)`` clipped to [0, 1],
  ``F ~ Cauchy(M_F[r], 0.1)`` redrawn while <= 0, truncated at 1;
- mutation current-to-pbest/1 with an archive of replaced parents,
  ``v = x_i + F (x_pbest - x_i) + F (x_r1 - x~_r2)``, ``x_pbest`` among the best
  ``p * NP``, ``x~_r2`` from the population or the archive; genes that leave the box
  go half-way back to the parent's value; binomial crossover;
- one-to-one selection by the feasibility rules of :mod:`.base`; the F and CR of
  successful trials update one memory slot (weighted Lehmer means, weights = the
  improvement);
- the population shrinks linearly with the evaluations used, from ``NP_init`` to
  ``NP_min``, dropping the worst (by the feasibility rules).

The whole population is evaluated in one call per generation.
"""

from __future__ import annotations

import numpy as np

from dataclasses import dataclass

from .base import EvolutionarySolver, Population, Run, better_or_equal, rank_order


class LSHADE(EvolutionarySolver):
    """L-SHADE with feasibility rules.

    Parameters
    ----------
    max_evaluations : int, budget of function evaluations (>= 1)
    init_population : int or None, ``NP_init``; ``None`` means ``pop_per_dim * D``,
        clipped to ``[min_init, max_init]``
    pop_per_dim : float, ``r_Ninit``; the paper's 18 suits budgets of 10,000 D evaluations,
        ours are about 5,000 D and start from seeded candidates, where a small population
        that exploits early measured better (paper lake: 3 D reaches SaDE's final ATT
        about 4x sooner than 18 D, with the same final ATT).  The planner's joint search
        uses smaller still (``swarmplan.options.JOINT_LSHADE``), as it stops once converged
    min_population : int, ``NP_min`` (>= 4: pbest, r1 and r2 besides the target)
    memory : int, ``H``, slots of the success history
    p_best : float, fraction of the population that pbest is drawn from
    archive_rate : float, archive size as a multiple of the population

    ``max_evaluations`` is the default budget of a run; a run's
    :class:`~.base.Termination` may give another, over which the population shrinks.
    """

    name = "lshade"

    def __init__(self, max_evaluations: int = 100_200, init_population: int | None = None,
                 pop_per_dim: float = 3.0, min_init: int = 30, max_init: int = 300, min_population: int = 4,
                 memory: int = 6, p_best: float = 0.11, archive_rate: float = 2.6):
        if int(max_evaluations) < 1:
            raise ValueError(f"max_evaluations: must be >= 1, not {max_evaluations}")
        if int(min_population) < 4:
            raise ValueError(f"min_population: must be >= 4 for L-SHADE, not {min_population}")
        if init_population is not None and int(init_population) < int(min_population):
            raise ValueError(f"init_population: must be >= min_population ({min_population}), not {init_population}")
        if int(memory) < 1 or not 0 < p_best <= 1 or archive_rate < 0 or pop_per_dim <= 0:
            raise ValueError("memory must be >= 1, p_best in (0, 1], archive_rate >= 0 and pop_per_dim > 0")
        self.max_evaluations = int(max_evaluations)
        self.init_population = None if init_population is None else int(init_population)
        self.pop_per_dim = float(pop_per_dim)
        self.min_init, self.max_init = int(min_init), int(max_init)
        self.min_population = int(min_population)
        self.memory = int(memory)
        self.p_best = float(p_best)
        self.archive_rate = float(archive_rate)

    def initial_size(self, dim: int, budget: int | None = None) -> int:
        """``NP_init`` for a problem of dimension ``dim`` (never above the budget, default
        :attr:`max_evaluations`)."""
        if self.init_population is not None:
            n = self.init_population
        else:
            n = int(np.clip(round(self.pop_per_dim * dim), self.min_init, self.max_init))
        return max(self.min_population, min(n, self.max_evaluations if budget is None else int(budget)))

    def new_state(self, dim: int, size: int) -> "_Memory":
        return _Memory(MF=np.full(self.memory, 0.5), MCR=np.full(self.memory, 0.5), archive=np.zeros((0, dim)),
                       NP0=size)

    def trials(self, run: Run) -> np.ndarray:
        rng, pop, m = run.rng, run.pop, run.state
        NP = len(pop.X)
        # Never overrun the budget: the last generation may use fewer trials.
        n_trial = min(NP, run.budget - run.nfev)
        m.targets = np.arange(NP) if n_trial == NP else rng.choice(NP, n_trial, replace=False)
        m.F, m.CR = self._parameters(rng, m.MF, m.MCR, n_trial)
        return self._trials(rng, pop.X, pop.f, pop.cv, m.archive, m.targets, m.F, m.CR, run.lower, run.upper)

    def select(self, run: Run, trial: Population) -> Population:
        rng, pop, m = run.rng, run.pop, run.state
        targets, F, CR = m.targets, m.F, m.CR
        NP0, NPmin = m.NP0, self.min_population
        NP = len(pop.X)
        fp, cvp = pop.f[targets], pop.cv[targets]
        keep = better_or_equal(trial.f, trial.cv, fp, cvp)
        strict = keep & ~better_or_equal(fp, cvp, trial.f, trial.cv)
        if strict.any():
            m.archive = np.vstack([m.archive, pop.X[targets[strict]]])
            delta = _improvement(fp[strict], cvp[strict], trial.f[strict], trial.cv[strict])
            if delta.sum() > 0.0:
                w = delta / delta.sum()
                sf, scr = F[strict], CR[strict]
                m.MF[m.k] = np.sum(w * sf**2) / np.sum(w * sf)
                # The paper's "terminal" CR: once every success had CR = 0, stay at 0.
                m.MCR[m.k] = 0.0 if scr.max() <= 0.0 else np.sum(w * scr**2) / np.sum(w * scr)
                m.k = (m.k + 1) % self.memory
        pop.replace(targets, trial, keep)
        # Linear population size reduction (LPSR) over the run's budget: drop the worst.
        used = run.nfev + len(targets)
        NP_next = int(round(NP0 + (NPmin - NP0) * used / run.budget))
        NP_next = max(NPmin, min(NP, NP_next))
        if NP_next < NP:
            pop = pop.subset(rank_order(pop.f, pop.cv)[:NP_next])
        cap = int(round(self.archive_rate * len(pop.X)))
        if len(m.archive) > cap:
            m.archive = m.archive[rng.choice(len(m.archive), cap, replace=False)]
        return pop

    def extra(self, run: Run) -> dict:
        return {"initial_population": run.state.NP0, "final_population": len(run.pop.X)}

    def _parameters(self, rng, MF, MCR, n):
        """F (Cauchy) and CR (normal) for ``n`` trials from random memory slots; (n,) each."""
        r = rng.integers(0, len(MF), n)
        CR = np.clip(rng.normal(MCR[r], 0.1), 0.0, 1.0)
        CR[MCR[r] <= 0.0] = 0.0
        F = np.empty(n)
        todo = np.arange(n)
        while todo.size:
            F[todo] = MF[r[todo]] + 0.1 * rng.standard_cauchy(todo.size)
            todo = todo[F[todo] <= 0.0]
        return np.minimum(F, 1.0), CR

    def _trials(self, rng, X, f, cv, archive, targets, F, CR, lower, upper):
        """current-to-pbest/1/bin trial vectors for ``targets``; (len(targets), D)."""
        NP, D = X.shape
        n = len(targets)
        order = rank_order(f, cv)
        n_best = max(2, int(round(self.p_best * NP)))
        pbest = order[rng.integers(0, min(n_best, NP), n)]
        # r1 from the population, r2 from population + archive, all distinct from i.
        r1 = _other(rng, NP, targets)
        pool = np.vstack([X, archive]) if len(archive) else X
        r2 = _other(rng, len(pool), targets, r1)
        xi = X[targets]
        V = xi + F[:, None] * (X[pbest] - xi) + F[:, None] * (X[r1] - pool[r2])
        # Out of the box: half-way between the parent and the violated bound.
        V = np.where(V < lower, 0.5 * (lower + xi), V)
        V = np.where(V > upper, 0.5 * (upper + xi), V)
        cross = rng.random((n, D)) < CR[:, None]
        cross[np.arange(n), rng.integers(0, D, n)] = True
        return np.where(cross, V, xi)


@dataclass
class _Memory:
    """L-SHADE's adaptive state during one run."""

    MF: np.ndarray  # (H,) success history of F
    MCR: np.ndarray  # (H,) success history of CR
    archive: np.ndarray  # (a, D) replaced parents
    NP0: int  # the first population's size
    k: int = 0  # the memory slot updated next
    # the generation in progress (set by trials, read by select)
    targets: np.ndarray | None = None
    F: np.ndarray | None = None
    CR: np.ndarray | None = None


def _other(rng, size, *avoid):
    """One random index in ``range(size)`` per row, different from each array in ``avoid``."""
    n = len(avoid[0])
    out = rng.integers(0, size, n)
    if size <= len(avoid):
        return out  # too small a pool to avoid everything (only with NP < 3)
    bad = np.zeros(n, dtype=bool)
    for a in avoid:
        bad |= out == a
    while bad.any():
        out[bad] = rng.integers(0, size, int(bad.sum()))
        bad[:] = False
        for a in avoid:
            bad |= out == a
    return out


def _improvement(f_old, cv_old, f_new, cv_new):
    """How much each successful trial improved on its parent (the memory weights); (k,)."""
    feas_old, feas_new = cv_old <= 0.0, cv_new <= 0.0
    return np.where(feas_old & feas_new, f_old - f_new,
                    np.where(feas_new, cv_old, cv_old - cv_new))
