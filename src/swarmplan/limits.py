"""Pair limits (separation, link range) and the one rule of their margins and violations.

Every pair of platforms has a separation it must keep (the paper's eq. 15: the sum of
the safety radii, same-domain pairs only) and a link range it must stay within (eq. 16;
none where no link is needed).  "No limit" has one encoding, free of NaN:

- no separation: ``-inf`` (:data:`NO_SEPARATION`), so ``distance - separation`` is ``+inf``;
- no link range: ``+inf`` (:data:`NO_RANGE`), so ``range - distance`` is ``+inf``.

Tightening a limit by a margin (``separation + m``, ``range - m``) leaves "no limit"
as it is, and the kernels read the same arrays (``Tables.pair_safe``, ``pair_range``).
A pair's *margin* is how far it stays inside its limits (closest approach minus
separation; range minus largest distance); its *violation* is how far it breaks them
(``max(0, -margin)``).  :class:`PairLimits` writes both once; the planner, the checker,
the decomposition and the plan file read them from here.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: Separation of a pair that needs none (different domains), metres.
NO_SEPARATION = -np.inf
#: Link range of a pair that needs no link, metres.
NO_RANGE = np.inf


@dataclass(frozen=True)
class PairLimits:
    """The limits of every pair of a scenario, as a check applies them.

    Attributes
    ----------
    pair_i, pair_j : (P,) int, ``i < j``, in the order of ``Scenario.pairs()``
    separation, range : (P,) metres, the scenario's limits (:data:`NO_SEPARATION`,
        :data:`NO_RANGE` where there is none)
    tighten_m : metres by which the check tightens every limit (separation grown, range
        shrunk): the planner's clearance and, in flyable mode, the arc tolerance, on
        both platforms of a pair
    """

    pair_i: np.ndarray
    pair_j: np.ndarray
    separation: np.ndarray
    range: np.ndarray
    tighten_m: float = 0.0
    #: (P,) metres, the separation the check demands (``-inf`` where none)
    separation_checked: np.ndarray = field(init=False, repr=False)
    #: (P,) metres, the link range the check allows (``inf`` where none)
    range_checked: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        # Computed once: the search reads them at every evaluation.
        object.__setattr__(self, "separation_checked", self.separation + self.tighten_m)
        object.__setattr__(self, "range_checked", self.range - self.tighten_m)

    @classmethod
    def of(cls, scenario, tighten_m: float = 0.0) -> "PairLimits":
        """The limits of ``scenario`` (a :class:`~swarmplan.scenario.Scenario`), tightened
        by ``tighten_m`` metres."""
        pair_i, pair_j, safe, link = scenario.pair_limits()
        sep = np.where(np.isnan(safe), NO_SEPARATION, safe)
        rng = np.where(np.isinf(link), NO_RANGE, link)
        return cls(pair_i, pair_j, sep, rng, float(tighten_m))

    @property
    def has_separation(self) -> np.ndarray:
        """(P,) bool, the pairs that must keep a separation."""
        return np.isfinite(self.separation)

    @property
    def has_range(self) -> np.ndarray:
        """(P,) bool, the pairs that need a link."""
        return np.isfinite(self.range)

    def margins(self, dmin: np.ndarray, dmax: np.ndarray, pairs=slice(None)) -> tuple[np.ndarray, np.ndarray]:
        """How far pairs stay inside their checked limits, metres.

        Parameters
        ----------
        dmin, dmax : (..., P') closest approach and largest distance of the pairs
            ``pairs`` (an index or slice into the P pairs), metres
        pairs : which pairs the last axis holds (default all)

        Returns
        -------
        (separation margin, range margin), each (..., P'): ``dmin - separation`` and
        ``range - dmax``, ``+inf`` for a pair without that limit (whatever its distance).
        """
        sep, rng = self.separation_checked[pairs], self.range_checked[pairs]
        with np.errstate(invalid="ignore"):
            col = np.where(np.isfinite(sep), dmin - sep, np.inf)
            link = np.where(np.isfinite(rng), rng - dmax, np.inf)
        return col, link

    def violations(self, dmin: np.ndarray, dmax: np.ndarray, pairs=slice(None)) -> tuple[np.ndarray, np.ndarray]:
        """How far pairs break their checked limits, metres: ``max(0, -margin)`` of
        :meth:`margins` (0 where a pair holds, or has no such limit: ``-inf`` and ``inf``
        make the differences ``-inf``)."""
        return (np.maximum(0.0, self.separation_checked[pairs] - dmin),
                np.maximum(0.0, dmax - self.range_checked[pairs]))

    def separation_m(self, q: int) -> float | None:
        """The scenario's separation of pair ``q`` in metres, None where it needs none."""
        v = float(self.separation[q])
        return v if np.isfinite(v) else None

    def range_m(self, q: int) -> float | None:
        """The scenario's link range of pair ``q`` in metres, None where it needs no link."""
        v = float(self.range[q])
        return v if np.isfinite(v) else None
