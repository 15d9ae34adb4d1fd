"""The picture of a robustness analysis (``robustness.png``).

Built with ``matplotlib.figure.Figure`` (no pyplot state), like the plan figures.
Artists carry a ``gid``: ``hist:worst_collision_margin_m``, ``hist:worst_link_margin_m``
(the worst-margin histograms), ``alone`` (failure rate per vehicle alone),
``delay_tolerance`` (the delay tolerance bars).
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from ..robustness.certified import SPEED_FACTOR_CAP


def robustness_figure(result) -> Figure:
    """Worst-margin histograms (collision, link), failure rate per vehicle alone, exact
    tolerances (delay bars on a log scale, speed errors as text)."""
    s = result.summary
    frame = result.rollouts
    fig = Figure(figsize=(12, 8))
    # fixed spacing: a layout engine costs seconds per figure here
    axes = fig.subplots(2, 2, gridspec_kw=dict(left=0.06, right=0.98, bottom=0.07, top=0.86, hspace=0.42,
                                               wspace=0.18))
    model = s["model"]
    fig.suptitle(f"{model['rollouts']} rollouts: P(all constraints hold) = {s['probability']['all']:.3f}\n"
                 f"speed error sd {model['speed_sd']:g}, delay U(0, {model['delay_max_s']:g}) s, current "
                 f"{model['current']['speed_mps']:g} m/s toward {model['current']['toward_deg']:g} deg, wind "
                 f"{model['wind']['speed_mps']:g} m/s toward {model['wind']['toward_deg']:g} deg", fontsize=10)
    unflyable = int((~np.asarray(frame["flyable"], dtype=bool)).sum())
    for ax, key, ok, title, colour in (
            (axes[0, 0], "worst_collision_margin_m", "collision_ok", "collision: closest approach - separation needed",
             "tab:blue"),
            (axes[0, 1], "worst_link_margin_m", "link_ok", "link: range - largest distance", "tab:orange")):
        v = np.asarray(frame[key], dtype=float)
        v = v[np.isfinite(v)]
        if v.size:
            ax.hist(v, bins=50, color=colour, gid=f"hist:{key}")
            ax.axvline(0.0, color="red", lw=1.2, label="limit (< 0 fails)")
            ax.legend(fontsize=8)
            # as the summary counts: an unflyable rollout fails every pair (its margins are
            # not drawn: none was measured)
            share = 1.0 - float(np.asarray(frame[ok], dtype=bool).mean())
            more = f", {unflyable} unflyable among them" if unflyable else ""
            ax.set_title(f"Worst {title}\nper rollout: fails in {100 * share:.1f} %{more}", fontsize=10)
        else:
            ax.set_title(f"Worst {title}: no such limit", fontsize=10)
        ax.set_xlabel("metres")
        ax.set_ylabel("rollouts")

    vehicles = s["vehicles"]
    ids = [v["id"] for v in vehicles]
    ax = axes[1, 0]
    ax.barh(ids[::-1], [v["failure_rate_alone"] for v in vehicles][::-1], color="tab:red", gid="alone")
    ax.set_xlim(0, 1)
    ax.set_xlabel("failure rate with only this vehicle perturbed")
    ax.set_title("Vehicles whose errors matter most", fontsize=10)

    ax = axes[1, 1]
    tol = {t["id"]: t for t in s["tolerances"]["vehicles"]}
    values = [tol[i]["delay_s"] for i in ids]
    finite = [v for v in values if v is not None and v > 0]
    low = min(finite + [1.0]) / 3.0
    top = max(finite + [1.0]) * 3.0
    # "any delay" spans the axis; a delay not searched (a gridded flow) draws no bar
    widths = [low if tol[i].get("searched") is False else top if v is None else max(v, low)
              for i, v in zip(ids, values)]
    bars = ax.barh(ids[::-1], widths[::-1], color="tab:green", gid="delay_tolerance")
    for bar, i in zip(bars, ids[::-1]):
        t = tol[i]
        text = (" n/a" if t.get("searched") is False else " any delay" if t["delay_s"] is None
                else f" {t['delay_s']:.3g} s") + (
            ";  speed n/a (flow)" if t.get("speed_searched") is False else
            f";  speed {_pct(t['speed_error_plus'], True)} / {_pct(t['speed_error_minus'], False)}")
        ax.text(bar.get_width(), bar.get_y() + bar.get_height() / 2, text, va="center", fontsize=8)
    ax.set_xscale("log")
    ax.set_xlim(low, top * 1e3)
    ax.set_xlabel("largest departure delay absorbed alone (s, log scale)")
    ax.set_title("Exact tolerances, each vehicle alone (delay; speed faster / slower)", fontsize=10)
    return fig


def _pct(value: float | None, faster: bool) -> str:
    """A relative speed tolerance as text; None: beyond the searched factor."""
    if value is None:
        return f">+{100 * (SPEED_FACTOR_CAP - 1):g}%" if faster else f"<{100 * (1 / SPEED_FACTOR_CAP - 1):g}%"
    return f"{100 * value:+.3g}%"
