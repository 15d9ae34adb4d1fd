"""What every report picture needs, read once from a scenario dict and a plan dict.

The scenario is the JSON contract form (``docs/scenario-format.md``) and the plan
is the dict ``swarmplan plan`` writes (``docs/plan-schema.md``).  Both are taken as
plain dicts so the report does not depend on how the core models them.

Motion is sampled here once (positions and pair distances over the mission time)
and shared by the distance figures, the GIF and the HTML viewer, so they agree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from swarmplan.scenario import default_kind
from swarmplan.timeline import positions_at

#: Sampling step of the distance curves, seconds (bounded by the limits below).
TIME_STEP_S = 1.0
MIN_SAMPLES = 501
MAX_SAMPLES = 5001

CONSTRAINTS = ("geofence", "turning", "collision", "communication")


@dataclass
class PlatformView:
    """One platform of the plan, as the report draws it.

    Attributes
    ----------
    path : array (n_points, 2), metres
        Start, free waypoints, finish.
    flown_path : array (m, 2), metres, or None
        Densely sampled flown path with turn arcs, when the plan carries one.
    """

    id: str
    domain: str
    speed_mps: float
    departure_s: float
    arrival_s: float
    path: np.ndarray
    flown_path: np.ndarray | None = None
    length_m: float = float("nan")
    travel_time_s: float = float("nan")
    constraints: dict = field(default_factory=dict)
    #: ``"surface"`` or ``"air"``: how the platform is drawn (its domain's ``kind``).
    kind: str = "air"

    @property
    def motion_path(self) -> np.ndarray:
        """The polyline the platform moves along: the flown path when known."""
        return self.flown_path if self.flown_path is not None else self.path

    @property
    def status(self) -> str:
        """``"ok"`` when every known constraint holds, else the failed names."""
        failed = [c for c, ok in self.constraints.items() if ok is False]
        return "ok" if not failed else "failed: " + ", ".join(failed)


@dataclass
class PairView:
    """One pair of platforms with its limits.

    Attributes
    ----------
    i, j : int
        Indices into ``ReportData.platforms``.
    category : (str, str)
        The two domains, ordered as the scenario lists its domains.
    safe_distance_m : float or None
        Minimum allowed distance (same-domain pairs only), metres.
    range_m : float or None
        Maximum allowed distance (link range), metres; None when no link is needed.
    """

    i: int
    j: int
    category: tuple[str, str]
    safe_distance_m: float | None
    range_m: float | None

    @property
    def same_domain(self) -> bool:
        return self.category[0] == self.category[1]


@dataclass
class ReportData:
    """Everything the figures draw.

    Attributes
    ----------
    times : array (n_times,), seconds
        Sample times from 0 to the mission time.
    positions : array (n_platforms, n_times, 2), metres
    distances : array (n_pairs, n_times), metres
        Distance of each pair in ``pairs`` at each time.
    """

    scenario: dict
    plan: dict
    domains: list[str]
    platforms: list[PlatformView]
    pairs: list[PairView]
    times: np.ndarray
    positions: np.ndarray
    distances: np.ndarray
    #: Domain name -> ``"surface"`` or ``"air"`` (the figures style by kind, not by name).
    kinds: dict[str, str] = field(default_factory=dict)

    def kind(self, domain: str) -> str:
        """``"surface"`` or ``"air"``: the domain's ``kind``, else the default for its name."""
        return self.kinds.get(domain) or default_kind(domain)

    def kind_pair(self, category: tuple[str, str]) -> tuple[str, str]:
        """A pair category (two domain names) as the two domains' kinds."""
        return self.kind(category[0]), self.kind(category[1])

    @property
    def ids(self) -> list[str]:
        return [p.id for p in self.platforms]

    @property
    def mission_time_s(self) -> float:
        return float(self.times[-1])

    def domain_platforms(self, domain: str) -> list[PlatformView]:
        return [p for p in self.platforms if p.domain == domain]

    def categories(self) -> list[tuple[str, str]]:
        """Pair categories present, in scenario domain order (air-air, sea-sea, air-sea)."""
        cats = {p.category for p in self.pairs}
        same = [(d, d) for d in self.domains if (d, d) in cats]
        cross = sorted((c for c in cats if c[0] != c[1]),
                       key=lambda c: (self.domains.index(c[0]), self.domains.index(c[1])))
        return same + cross

    def min_distance(self, domain: str) -> tuple[np.ndarray, list[float]] | None:
        """Smallest distance between two platforms of one domain over time (Fig. 8).

        Returns
        -------
        (curve, safe) : array (n_times,) metres, and the sorted distinct safe
        distances of that domain's pairs (metres); None when the domain has
        fewer than two platforms.
        """
        rows = [k for k, p in enumerate(self.pairs) if p.category == (domain, domain)]
        if not rows:
            return None
        safe = sorted({self.pairs[k].safe_distance_m for k in rows
                       if self.pairs[k].safe_distance_m is not None})
        return self.distances[rows].min(axis=0), safe

    def max_distance(self, category: tuple[str, str]) -> tuple[np.ndarray, list[float]] | None:
        """Largest distance over the pairs of a category that need a link (Fig. 9).

        Returns
        -------
        (curve, ranges) : array (n_times,) metres, and the sorted distinct link
        ranges (metres); None when no pair of that category needs a link.
        """
        rows = [k for k, p in enumerate(self.pairs) if p.category == category and p.range_m is not None]
        if not rows:
            return None
        ranges = sorted({self.pairs[k].range_m for k in rows})
        return self.distances[rows].max(axis=0), ranges

    def link_state(self, k: int, near_limit: float) -> list[tuple[int, int, bool]]:
        """Links to draw at time index ``k``.

        Parameters
        ----------
        k : int
            Index into ``times``.
        near_limit : float
            Fraction of the link range above which a link counts as near its limit.

        Returns
        -------
        list of (i, j, near) for every pair that needs a link.
        """
        return [(p.i, p.j, bool(self.distances[n, k] > near_limit * p.range_m))
                for n, p in enumerate(self.pairs) if p.range_m is not None]


def _pairs_from_scenario(scenario: dict, platforms: list[PlatformView]) -> list[dict]:
    """Pair entries in plan-schema form, for plans written without ``pairs``.

    Safe distances and link ranges come from :class:`~swarmplan.scenario.Scenario`
    (``safe_distance``, ``link_range``): the report applies the planner's rules.
    """
    from swarmplan.scenario import Scenario

    sc = Scenario.model_validate(scenario)
    index = {p.id: k for k, p in enumerate(sc.platforms)}
    out = []
    for n, a in enumerate(platforms):
        for b in platforms[n + 1:]:
            i, j = index[a.id], index[b.id]
            out.append({"between": [a.id, b.id], "same_domain": a.domain == b.domain,
                        "safe_distance_m": sc.safe_distance(i, j), "range_m": sc.link_range(i, j)})
    return out


def _platform_view(entry: dict, scen: dict) -> PlatformView:
    """A plan platform entry, completed from its scenario entry where fields are missing."""
    path = np.asarray(entry["path"], dtype=float)
    flown = entry.get("flown_path")
    flown = None if flown is None else np.asarray(flown, dtype=float)
    length = float(entry.get("length_m", np.hypot(*np.diff(path, axis=0).T).sum()))
    speed = entry.get("speed_mps", scen.get("speed_mps"))
    if speed is None:
        speed = length / float(entry["travel_time_s"])
    travel = float(entry.get("travel_time_s", length / float(speed)))
    departure = float(entry.get("departure_s", 0.0))
    return PlatformView(
        id=str(entry["id"]),
        domain=str(entry.get("domain", scen.get("domain", "air"))),
        speed_mps=float(speed),
        departure_s=departure,
        arrival_s=float(entry.get("arrival_s", departure + travel)),
        path=path,
        flown_path=flown,
        length_m=length,
        travel_time_s=travel,
        constraints=dict(entry.get("constraints", {}) or {}),
    )


def sample_times(mission_time_s: float) -> np.ndarray:
    """Sample times over the mission, about one per second.

    Returns
    -------
    array (n_times,), seconds, from 0 to ``mission_time_s`` inclusive,
    ``MIN_SAMPLES <= n_times <= MAX_SAMPLES``.
    """
    n = int(math.ceil(mission_time_s / TIME_STEP_S)) + 1
    return np.linspace(0.0, max(mission_time_s, 1e-9), int(np.clip(n, MIN_SAMPLES, MAX_SAMPLES)))


def motion_end(p: PlatformView) -> float:
    """Time the platform reaches its finish moving along ``motion_path``, seconds."""
    seg = np.hypot(*np.diff(p.motion_path, axis=0).T)
    return p.departure_s + float(seg.sum()) / p.speed_mps


def build_report_data(scenario: dict, plan: dict) -> ReportData:
    """Read a scenario and a plan into what the report draws.

    Parameters
    ----------
    scenario : dict
        Scenario in the JSON contract form.
    plan : dict
        Plan as written by ``swarmplan plan``; ``pairs`` and ``flown_path`` are
        optional (pairs are then derived from the scenario).

    Returns
    -------
    ReportData
    """
    scen_by_id = {p["id"]: p for p in scenario.get("platforms", [])}
    platforms = [_platform_view(e, scen_by_id.get(e["id"], {})) for e in plan["platforms"]]
    domains = list(scenario.get("domains", {}))
    for p in platforms:  # a plan may use a domain the scenario has no fences for
        if p.domain not in domains:
            domains.append(p.domain)
    specs = scenario.get("domains", {}) or {}
    kinds = {d: (specs.get(d) or {}).get("kind") or default_kind(d) for d in domains}
    for p in platforms:
        p.kind = kinds[p.domain]

    index = {p.id: k for k, p in enumerate(platforms)}
    order = {d: k for k, d in enumerate(domains)}
    # A large swarm's plan lists only the pairs near a limit; the figures want them all.
    listed_all = plan.get("pairs_listed", "all") == "all"
    pair_entries = (plan.get("pairs") if listed_all else None) or _pairs_from_scenario(scenario, platforms)
    pairs = []
    for e in pair_entries:
        a, b = (index[x] for x in e["between"])
        cat = tuple(sorted((platforms[a].domain, platforms[b].domain), key=order.__getitem__))
        safe, rng = e.get("safe_distance_m"), e.get("range_m")
        pairs.append(PairView(a, b, cat, None if safe is None else float(safe),
                              None if rng is None else float(rng)))

    mission = max([float(plan.get("mission_time_s") or 0.0)] + [motion_end(p) for p in platforms])
    times = sample_times(mission)
    positions = np.stack([positions_at(p.motion_path, p.speed_mps, p.departure_s, times)
                          for p in platforms])
    if pairs:
        ii = np.array([p.i for p in pairs])
        jj = np.array([p.j for p in pairs])
        distances = np.linalg.norm(positions[ii] - positions[jj], axis=-1)
    else:
        distances = np.zeros((0, times.size))
    return ReportData(scenario, plan, domains, platforms, pairs, times, positions, distances, kinds)
