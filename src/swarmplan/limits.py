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

Altitude layers (a domain's ``altitude_layers_m``) change only these limits: every
vehicle keeps a constant altitude, so a pair ``dz`` metres apart vertically is ``d``
apart in 3-D exactly when it is ``sqrt(d^2 - dz^2)`` apart in the plane.  The kernels
therefore measure horizontal distances as always, against horizontal limits: a link
range ``r`` becomes ``sqrt(r^2 - dz^2)`` (negative, so that no distance holds, when
``dz > r``), and two aircraft of one domain at least its ``vertical_separation_m`` apart
need no separation.  Without layers the limits are the scenario's, as stated.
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
    vertical_m : (P,) metres, each pair's altitude difference where it is checked in 3-D
        (a platform in a layered domain), else 0; None for a scenario without layers.
        ``separation`` and ``range`` are then the horizontal limits (module docstring).
    """

    pair_i: np.ndarray
    pair_j: np.ndarray
    separation: np.ndarray
    range: np.ndarray
    tighten_m: float = 0.0
    vertical_m: np.ndarray | None = None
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
        if not scenario.layered:
            return cls(pair_i, pair_j, sep, rng, float(tighten_m))
        alt = scenario.altitudes()
        missing = np.flatnonzero(np.isnan(alt))
        if missing.size:
            k = int(missing[0])
            raise ValueError(f"platforms[{k}].altitude_m: {scenario.platforms[k].id} has no altitude layer "
                             f"(swarmplan.layers.assign_layers chooses them)")
        doms = [scenario.domains[p.domain] for p in scenario.platforms]
        layered = np.array([d.layered for d in doms])
        vsep = np.array([d.vertical_separation_m if d.layered else np.inf for d in doms], dtype=float)
        three_d = layered[pair_i] | layered[pair_j]
        dz = np.where(three_d, np.abs(alt[pair_i] - alt[pair_j]), 0.0)
        # Same domain (the only pairs with a separation) means the same vertical separation.
        apart = three_d & np.isfinite(sep) & (dz >= vsep[pair_i])
        return cls(pair_i, pair_j, np.where(apart, NO_SEPARATION, sep), horizontal_range(rng, dz),
                   float(tighten_m), dz)

    def vertical(self, q: int) -> float:
        """Metres between the altitudes of pair ``q`` (0 where it is checked in the plane)."""
        return 0.0 if self.vertical_m is None else float(self.vertical_m[q])

    def stated_range_m(self, q: int) -> float | None:
        """The link range of pair ``q`` as the scenario states it (3-D for a pair at two
        altitudes), metres; None where it needs no link."""
        r = float(self.range[q])
        if not np.isfinite(r):
            return None
        dz = self.vertical(q)
        return float(np.sqrt(r * r + dz * dz)) if r >= 0.0 else float(np.sqrt(dz * dz - r * r))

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


def horizontal_range(link: np.ndarray, dz: np.ndarray) -> np.ndarray:
    """The horizontal distance within which a pair ``dz`` apart vertically stays within a
    3-D link range.

    Parameters
    ----------
    link : (P,) metres, 3-D link ranges (:data:`NO_RANGE` where none)
    dz : (P,) metres, altitude differences

    Returns
    -------
    (P,) metres: ``sqrt(link^2 - dz^2)``; where ``dz > link`` the negative
    ``-sqrt(dz^2 - link^2)``, which no distance holds (and which grades a violation by how
    far beyond reach the altitudes alone are); :data:`NO_RANGE` stays.
    """
    with np.errstate(invalid="ignore"):
        gap = link * link - dz * dz
        out = np.where(gap >= 0.0, np.sqrt(np.abs(gap)), -np.sqrt(np.abs(gap)))
    return np.where(np.isfinite(link), out, NO_RANGE)
