"""Shared look of every report picture: colours, line styles, labels, km ticks.

One place decides how a domain or a platform looks, so the map, the time
sequence, the distance curves, the GIF and the HTML viewer all agree.
"""

from __future__ import annotations

from matplotlib.colors import to_rgb
from matplotlib.ticker import FuncFormatter

from swarmplan.scenario import default_kind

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

#: Colour of link lines in the GIF / HTML: within limits, and near the limit.
LINK_OK_COLOR = "#78909c"
LINK_NEAR_COLOR = "#d50000"

#: Print quality for PNG files, dots per inch.
PNG_DPI = 220


def _kind(kind: str) -> str:
    """``"air"`` or ``"surface"``; a domain name (``"sea"``) is read as its default kind."""
    return kind if kind in DOMAIN_LABEL else default_kind(kind)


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


def km_formatter(decimals: int = 0) -> FuncFormatter:
    """Tick formatter that shows metre data values in kilometres."""
    return FuncFormatter(lambda v, _pos: f"{v / 1000.0:.{decimals}f}")


#: Curve colour of a pair category (two kinds, in any order) in the distance figures (Fig. 8-9).
_CATEGORY_COLOR = {("air", "air"): "#c62828", ("surface", "surface"): "#1565c0", ("air", "surface"): "#6a1b9a"}


def category_color(kinds: tuple[str, str]) -> str:
    """Colour of a pair category (UAV-UAV red, USV-USV blue, UAV-USV purple)."""
    return _CATEGORY_COLOR[tuple(sorted(_kind(k) for k in kinds))]


def css_rgba(colour: str, alpha: float) -> str:
    """A matplotlib colour as a CSS ``rgba(...)`` string (for plotly fills)."""
    r, g, b = (int(round(255 * v)) for v in to_rgb(colour))
    return f"rgba({r},{g},{b},{alpha})"
