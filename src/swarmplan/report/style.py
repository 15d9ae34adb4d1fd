"""Shared look of every report picture: colours, line styles, labels, km ticks.

One place decides how a domain or a platform looks, so the map, the time
sequence, the distance curves, the GIF and the HTML viewer all agree.
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib.colors import to_rgb
from matplotlib.ticker import Formatter

# Every table is keyed by a domain's ``kind`` ("air" or "surface", see
# swarmplan.scenario.Domain), never by its name, so domains may be named freely.

#: Human name of a platform class by kind (the paper says UAV and USV).
DOMAIN_LABEL = {"air": "UAV", "surface": "USV"}

#: Fence colour by kind, as in the paper's Fig. 5 (red air, blue sea keep-out).
DOMAIN_FENCE_COLOR = {"air": "#c62828", "surface": "#1565c0"}
#: Keep-in fence line style by kind (paper: black dotted; surface gets dash-dot so
#: the two keep-in fences stay apart where they run side by side).
DOMAIN_KEEP_IN_STYLE = {"air": ":", "surface": "-."}
#: Path line style by kind: UAVs solid, USVs dashed.
DOMAIN_PATH_STYLE = {"air": "-", "surface": "--"}
#: Waypoint marker by kind.
DOMAIN_MARKER = {"air": "^", "surface": "o"}
#: Colour families for paths: warm for UAVs, cool/green for USVs, so a platform's
#: kind is readable from its colour alone, and none clash with the fence red/blue.
DOMAIN_PALETTE = {
    "air": ["#ef6c00", "#8e24aa", "#6d4c41", "#d81b60", "#9e9d24", "#ffa000"],
    "surface": ["#2e7d32", "#0097a7", "#283593", "#546e7a", "#7cb342", "#004d40"],
}

#: Chart maps: land (and whatever lies outside a chart's water), water, coast line.
LAND_COLOR = "#efe6cf"
WATER_COLOR = "#e3f0fa"
COAST_COLOR = "#8d6e63"

#: Colour of link lines in the GIF / HTML: within limits, and near the limit.
LINK_OK_COLOR = "#78909c"
LINK_NEAR_COLOR = "#d50000"

#: Print quality for PNG files, dots per inch.
PNG_DPI = 220


def _kind(kind: str) -> str:
    """``"air"`` or ``"surface"`` (a domain's kind, settled by the scenario; never its name)."""
    if kind not in DOMAIN_LABEL:
        raise ValueError(f"kind must be 'air' or 'surface', not {kind!r}")
    return kind


def domain_label(kind: str) -> str:
    """Platform class name for a kind: ``"UAV"`` (air) or ``"USV"`` (surface)."""
    return DOMAIN_LABEL[_kind(kind)]


def pair_category_label(kinds: tuple[str, str]) -> str:
    """Label of a pair category such as ``"UAV-UAV"`` or ``"UAV-USV"``.

    Parameters
    ----------
    kinds : (str, str)
        The kinds of the two domains, in canonical order (see ``data.pair_category``).
    """
    return "-".join(domain_label(k) for k in kinds)


def fence_color(kind: str) -> str:
    """Colour of the keep-out fences of a domain of this kind."""
    return DOMAIN_FENCE_COLOR[_kind(kind)]


def keep_in_style(kind: str) -> str:
    """Line style of the keep-in fence of a domain of this kind."""
    return DOMAIN_KEEP_IN_STYLE[_kind(kind)]


def path_style(kind: str) -> str:
    """Line style of the path of a platform of this kind."""
    return DOMAIN_PATH_STYLE[_kind(kind)]


def waypoint_marker(kind: str) -> str:
    """Marker of the free waypoints of a platform of this kind."""
    return DOMAIN_MARKER[_kind(kind)]


def platform_colors(ids: list[str], kinds: list[str]) -> dict[str, str]:
    """One colour per platform, drawn from its kind's colour family.

    Parameters
    ----------
    ids : list of str, length n_platforms
    kinds : list of str, length n_platforms
        ``"air"`` or ``"surface"`` of each platform's domain.

    Returns
    -------
    dict id -> hex colour, stable for a given platform order.
    """
    used: dict[str, int] = {}
    out = {}
    for pid, kind in zip(ids, kinds):
        kind = _kind(kind)
        palette = DOMAIN_PALETTE[kind]
        k = used.get(kind, 0)
        used[kind] = k + 1
        out[pid] = palette[k % len(palette)]
    return out


def step_decimals(values, max_decimals: int = 8) -> int:
    """Fewest decimals that write every value exactly (to 1e-9 of its size).

    Parameters
    ----------
    values : array-like of float
        Tick values in the unit they are printed in.

    Returns
    -------
    int, 0 .. ``max_decimals``: a 2.5 km step needs 1, a 0.05 degree step 2.
    """
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if not v.size:
        return 0
    tol = 1e-9 * max(1.0, float(np.abs(v).max()))
    for d in range(max_decimals + 1):
        scaled = v * 10.0**d
        if np.all(np.abs(scaled - np.round(scaled)) <= tol * 10.0**d):
            return d
    return max_decimals


class TrueValueFormatter(Formatter):
    """Tick labels that read as the tick's true value, with as many decimals as the
    ticks need (a 2.5 km step prints -2.5, 0.0, 2.5, not -2, 0, 2).

    Parameters
    ----------
    scale : float
        Printed value = data value * scale (``1e-3``: metres printed as km).
    hemispheres : (str, str) or None
        ``("E", "W")`` or ``("N", "S")``: print ``|v|`` with a degree sign and the
        letter for its sign (longitude, latitude).
    thousands : bool
        Group thousands with commas (evaluation counts).
    """

    def __init__(self, scale: float = 1.0, hemispheres: tuple[str, str] | None = None,
                 thousands: bool = False):
        self.scale = scale
        self.hemispheres = hemispheres
        self.thousands = thousands
        self.decimals = 0

    def set_locs(self, locs):
        super().set_locs(locs)
        lo, hi = self.axis.get_view_interval() if self.axis is not None else (-math.inf, math.inf)
        lo, hi = min(lo, hi), max(lo, hi)
        shown = [v * self.scale for v in locs if lo - 1e-9 * abs(hi - lo) <= v <= hi + 1e-9 * abs(hi - lo)]
        self.decimals = step_decimals(shown or [v * self.scale for v in locs])

    def __call__(self, x, pos=None):
        v = x * self.scale
        if abs(v) < 0.5 * 10.0 ** -self.decimals:
            v = 0.0  # no "-0.0"
        if self.hemispheres is None:
            text = f"{v:,.{self.decimals}f}" if self.thousands else f"{v:.{self.decimals}f}"
            return text.replace("-", "\N{MINUS SIGN}")
        plus, minus = self.hemispheres
        letter = "" if v == 0 else (plus if v > 0 else minus)
        return f"{abs(v):.{self.decimals}f}\N{DEGREE SIGN}{letter}"


def km_formatter() -> TrueValueFormatter:
    """Tick formatter that shows metre data values in kilometres, at their true values."""
    return TrueValueFormatter(scale=1e-3)


def parse_tick(text: str) -> float:
    """The number a tick label of :class:`TrueValueFormatter` stands for (tests, readers).

    ``"2.5"`` -> 2.5, ``"\N{MINUS SIGN}2.5"`` -> -2.5, ``"35.25\N{DEGREE SIGN}S"`` -> -35.25.
    """
    t = text.replace("\N{MINUS SIGN}", "-").replace("\N{DEGREE SIGN}", "").replace(",", "").strip()
    sign = 1.0
    if t and t[-1] in "NSEW":
        sign = -1.0 if t[-1] in "SW" else 1.0
        t = t[:-1]
    return sign * float(t)


#: Curve colour of a pair category (two kinds, in any order) in the distance figures (Fig. 8-9).
_CATEGORY_COLOR = {("air", "air"): "#c62828", ("surface", "surface"): "#1565c0", ("air", "surface"): "#6a1b9a"}


def category_color(kinds: tuple[str, str]) -> str:
    """Colour of a pair category (UAV-UAV red, USV-USV blue, UAV-USV purple)."""
    return _CATEGORY_COLOR[tuple(sorted(_kind(k) for k in kinds))]


def css_rgba(colour: str, alpha: float) -> str:
    """A matplotlib colour as a CSS ``rgba(...)`` string (for plotly fills)."""
    r, g, b = (int(round(255 * v)) for v in to_rgb(colour))
    return f"rgba({r},{g},{b},{alpha})"
