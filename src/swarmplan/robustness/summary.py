"""What a robustness analysis found: the summary (``robustness.json``), the rollouts
(``rollouts.parquet``) and the files written.

The summary is one dict, JSON-ready, built by :func:`summarise` from the chunks'
counts: ``probability`` (each constraint and all of them), ``worst_margin_m``
quantiles, ``pairs`` (each limited pair: how often it holds, its margin as planned and
at worst), ``vehicles`` (ranked by ``failure_rate_alone``), ``unflyable``,
``tolerances`` and ``run``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..files import staged_folder
from ..validation import json_ready
from .certified import SPEED_FACTOR_CAP, TOL_M
from .model import ErrorModel
from .rollouts import Mission, as_planned

#: The files :meth:`RobustnessResult.write` writes.
OUTPUT_FILES = ("robustness.json", "rollouts.parquet", "robustness.png")
#: Quantiles of the worst margins in the summary.
QUANTILES = (0.0, 0.01, 0.05, 0.25, 0.5, 0.75, 0.95, 1.0)


@dataclass
@dataclass
class RobustnessResult:
    """What :func:`robustness` found.

    Attributes
    ----------
    summary : dict, JSON-ready: what ``robustness.json`` holds
    rollouts : dict of per-rollout columns (see :meth:`to_frame`)
    """

    summary: dict
    rollouts: dict

    @property
    def probability(self) -> float:
        """Probability that every constraint holds."""
        return self.summary["probability"]["all"]

    @property
    def tolerances(self) -> list[dict]:
        return self.summary["tolerances"]["vehicles"]

    def to_frame(self):
        """The rollouts as a pandas DataFrame, one row per rollout."""
        import pandas as pd

        return pd.DataFrame(self.rollouts)

    def to_dict(self) -> dict:
        return self.summary

    def write(self, folder: str | Path, inputs=()) -> list[Path]:
        """Write ``robustness.json``, ``rollouts.parquet`` and ``robustness.png`` to
        ``folder`` (made if missing): each into a temporary file first, and the three
        replace what is there only once all are written (an error or Ctrl-C on the way
        leaves the folder as it was). ``inputs``: the files the run read (the plan, its
        scenario), which are never replaced (:func:`swarmplan.files.staged_folder`)."""
        from ..report.robustness import robustness_figure

        folder = Path(folder)
        text = json.dumps(json_ready(self.summary), indent=1, allow_nan=False) + "\n"
        with staged_folder(folder, inputs=inputs) as staging:  # the three move in together, or none does
            (staging / "robustness.json").write_text(text, encoding="utf-8")
            self.to_frame().to_parquet(staging / "rollouts.parquet", engine="pyarrow", index=False)
            robustness_figure(self).savefig(staging / "robustness.png", dpi=110, format="png")
        return [folder / name for name in OUTPUT_FILES]


def _quantiles(values: np.ndarray) -> dict | None:
    v = values[~np.isnan(values)]
    if not v.size:
        return None
    return {f"q{round(q * 100):02d}": float(np.quantile(v, q)) for q in QUANTILES} | {"mean": float(v.mean())}


def summarise(m: Mission, errors: ErrorModel, chunks: list[dict], tol: list[dict], run: dict) -> RobustnessResult:
    """The result of a robustness analysis from its parts.

    Parameters
    ----------
    m : the mission flown
    errors : the error model drawn from
    chunks : what :func:`~swarmplan.robustness.rollouts.run_chunk` returned for each
        chunk, in chunk order
    tol : :func:`~swarmplan.robustness.certified.tolerances_of` of the mission
    run : how the analysis ran (seed, rollouts, chunks, wall times, where)
    """
    cat = {k: np.concatenate([c[k] for c in chunks]) for k in (
        "speed_error", "delay_s", "holds", "flyable", "unflyable_vehicle", "collision_ok", "link_ok",
        "worst_collision_margin_m", "worst_collision_pair", "worst_link_margin_m", "worst_link_pair",
        "fails_alone", "involved", "inside_envelope", "station_ok")}
    R = len(cat["holds"])
    pair_col_fail = sum(c["pair_collision_fail"] for c in chunks)
    pair_link_fail = sum(c["pair_link_fail"] for c in chunks)
    unflyable = sum(c["pair_unflyable"] for c in chunks)
    col_min = np.min([c["pair_collision_min"] for c in chunks], axis=0)
    link_min = np.min([c["pair_link_min"] for c in chunks], axis=0)
    nominal = as_planned(m)  # its own passing times, in its own flow

    fence_p = float(m.fence_ok.all())
    # turning: the arcs and, per rollout, station keeping in that rollout's flow and speeds
    turn_p = float(m.turning_ok.all()) * float(cat["station_ok"].mean())
    probability = {"all": float(cat["holds"].mean()), "collision": float(cat["collision_ok"].mean()),
                   "communication": float(cat["link_ok"].mean()), "geofence": fence_p, "turning": turn_p,
                   "flyable": float(cat["flyable"].mean())}
    pairs = []
    for q in range(len(m.pair_i)):
        a, b = m.ids[m.pair_i[q]], m.ids[m.pair_j[q]]
        for kind, limited, fails, worst, nom, limit in (
                ("collision", not np.isnan(m.safe[q]), pair_col_fail, col_min, nominal.collision, m.safe),
                ("communication", np.isfinite(m.reach[q]), pair_link_fail, link_min, nominal.link, m.reach)):
            if limited:
                pairs.append({"between": [a, b], "constraint": kind, "limit_m": float(limit[q]),
                              "probability": 1.0 - (int(fails[q]) + unflyable) / R,
                              "nominal_margin_m": float(nom[0, q]), "worst_margin_m": float(worst[q])})
    pairs.sort(key=lambda e: (e["probability"], e["worst_margin_m"]))
    failed = ~cat["holds"]
    vehicles = []
    for p in range(m.n):
        vehicles.append({"id": m.ids[p], "domain_kind": "surface" if m.surface[p] else "air",
                         "failure_rate_alone": float(cat["fails_alone"][:, p].mean()),
                         "involvement": float(cat["involved"][failed, p].mean()) if failed.any() else 0.0})
    order = sorted(range(m.n), key=lambda p: (-vehicles[p]["failure_rate_alone"], -vehicles[p]["involvement"]))
    for rank, p in enumerate(order, 1):
        vehicles[p]["rank"] = rank
    reasons = {}
    for v in cat["unflyable_vehicle"][cat["unflyable_vehicle"] >= 0]:
        reasons[m.ids[v]] = reasons.get(m.ids[v], 0) + 1
    summary = {
        "scenario": m.scenario,
        "model": errors.to_dict() | {"rollouts": R, "seed": run["seed"], "chunk_size": run["chunk_size"]},
        "check": {"time_check": "continuous", "constraint_mode": m.constraint_mode,
                  "timing_independent": ["geofence", "turning"],
                  "note": "geo-fence and turning depend on the paths only, which execution errors do not change"},
        "probability": probability,
        "envelope": {"delay_s": m.tolerance[0], "speed_pct": m.tolerance[1],
                     "rollouts_inside": int(cat["inside_envelope"].sum()),
                     "inside_failed": int((cat["inside_envelope"] & ~cat["holds"]).sum()),
                     "note": "the plan's execution envelope: rollouts whose every vehicle left at most delay_s "
                             "late and flew every leg within speed_pct of its planned ground speed; a plan that "
                             "holds its envelope holds for each of them"},
        "worst_margin_m": {"collision": _quantiles(cat["worst_collision_margin_m"]),
                           "communication": _quantiles(cat["worst_link_margin_m"]),
                           "over": "the flyable rollouts (an unflyable one has no margins; it fails every pair)"},
        "pairs": pairs,
        "vehicles": sorted(vehicles, key=lambda v: v["rank"]),
        "ranking": "failure_rate_alone: share of rollouts failing a constraint of the vehicle when only it is "
                   "perturbed (its speed error, delay and the flow on it); ties by involvement",
        "unflyable": {"rollouts": int(unflyable), "first_vehicle": reasons,
                      "reason": "cross-flow >= the vehicle's speed, or no headway against the flow, on some leg"},
        "tolerances": {"vehicles": tol, "method": (
            "exact continuous check; first failure found by Lipschitz-certified stepping (sphere tracing): "
            f"bracket [lo, hi] with the check holding at lo and failing at hi, hi - lo <= {TOL_M:g} m / L "
            "(L: the vehicle's fastest ground speed for delays, its path length per unit log speed factor); "
            "each vehicle alone, the others as planned in the plan's flow; speed factors searched in "
            f"[1/{SPEED_FACTOR_CAP:g}, {SPEED_FACTOR_CAP:g}] for a vehicle in still water or air only "
            "(speed_searched false in a current or wind; searched false: in a gridded one, nothing certified); "
            "delay_s null: any delay is absorbed"), "tol_m": TOL_M},
        "run": run,
    }
    rollouts = {"rollout": np.arange(R), "chunk": np.concatenate([np.full(len(c["holds"]), k)
                                                                   for k, c in enumerate(chunks)]),
                "holds": cat["holds"], "flyable": cat["flyable"], "inside_envelope": cat["inside_envelope"],
                "station_ok": cat["station_ok"], "collision_ok": cat["collision_ok"],
                "link_ok": cat["link_ok"], "worst_collision_margin_m": cat["worst_collision_margin_m"],
                "worst_collision_pair": _pair_names(m, cat["worst_collision_pair"]),
                "worst_link_margin_m": cat["worst_link_margin_m"],
                "worst_link_pair": _pair_names(m, cat["worst_link_pair"]),
                "unflyable_vehicle": [m.ids[v] if v >= 0 else None for v in cat["unflyable_vehicle"]]}
    for p, vid in enumerate(m.ids):
        rollouts[f"speed_error:{vid}"] = cat["speed_error"][:, p]
        rollouts[f"delay_s:{vid}"] = cat["delay_s"][:, p]
        rollouts[f"fails_alone:{vid}"] = cat["fails_alone"][:, p]
    return RobustnessResult(summary, rollouts)


def _pair_names(m: Mission, k: np.ndarray) -> list:
    return [f"{m.ids[m.pair_i[q]]}-{m.ids[m.pair_j[q]]}" if q >= 0 else None for q in k]
