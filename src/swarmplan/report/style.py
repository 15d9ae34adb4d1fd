"""Shared look of every report picture: colours, line styles, labels, km ticks.

One place decides how a domain or a platform looks, so the map, the time
sequence, the distance curves, the GIF and the HTML viewer all agree.
"""

from __future__ import annotations

from matplotlib.colors import to_rgb
from matplotlib.ticker import FuncFormatter

#: Human name of a platform class by domain (the paper says UAV and USV).
DOMAIN_LABEL = {"air": "UAV", "sea": "USV"}

#: Fence colour by domain, as in the paper's Fig. 5 (red air, blue sea keep-out).
DOMAIN_FENCE_COLOR = {"air": "#c62828", "sea": "#1565c0"}
#: Keep-in fence line style by domain (paper: black dotted; sea gets dash-dot so
#: the two keep-in fences stay apart where they run side by side).
DOMAIN_KEEP_IN_STYLE = {"air": ":", "sea": "-."}
#: Path line style by domain: UAVs solid, USVs dashed.
DOMAIN_PATH_STYLE = {"air": "-", "sea": "--"}
#: Waypoint marker by domain.
DOMAIN_MARKER = {"air": "^", "sea": "o"}
#: Colour families for paths: warm for UAVs, cool/green for USVs, so a platform's
#: domain is readable from its colour alone, and none clash with the fence red/blue.
DOMAIN_PALETTE = {
    "air": ["#ef6c00", "#8e24aa", "#6d4c41", "#d81b60", "#9e9d24", "#ffa000"],
    "sea": ["#2e7d32", "#0097a7", "#283593", "#546e7a", "#7cb342", "#004d40"],
}
_OTHER_PALETTE = ["#616161", "#37474f", "#795548", "#827717"]
_OTHER_FENCE = ["#6a1b9a", "#ef6c00", "#4e342e"]

#: Colour of link lines in the GIF / HTML: within limits, and near the limit.
LINK_OK_COLOR = "#78909c"
LINK_NEAR_COLOR = "#d50000"

#: Print quality for PNG files, dots per inch.
PNG_DPI = 220


def domain_label(domain: str) -> str:
    """Platform class name for a domain: ``"UAV"``, ``"USV"`` or the domain name."""
    return DOMAIN_LABEL.get(domain, domain)


def pair_category_label(domains: tuple[str, str]) -> str:
    """Label of a pair category such as ``"UAV-UAV"`` or ``"UAV-USV"``.

    Parameters
    ----------
    domains : (str, str)
        The two domains, in canonical order (see ``data.pair_category``).
    """
    return "-".join(domain_label(d) for d in domains)


def fence_color(domain: str, domain_order: list[str]) -> str:
    """Colour of a domain's keep-out fences."""
    if domain in DOMAIN_FENCE_COLOR:
        return DOMAIN_FENCE_COLOR[domain]
    others = [d for d in domain_order if d not in DOMAIN_FENCE_COLOR]
    return _OTHER_FENCE[others.index(domain) % len(_OTHER_FENCE)] if domain in others else "k"


def keep_in_style(domain: str) -> str:
    """Line style of a domain's keep-in fence."""
    return DOMAIN_KEEP_IN_STYLE.get(domain, "--")


def path_style(domain: str) -> str:
    """Line style of a platform path in a domain."""
    return DOMAIN_PATH_STYLE.get(domain, "-.")


def waypoint_marker(domain: str) -> str:
    """Marker of the free waypoints of a platform in a domain."""
    return DOMAIN_MARKER.get(domain, "s")


def platform_colors(ids: list[str], domains: list[str]) -> dict[str, str]:
    """One colour per platform, drawn from its domain's colour family.

    Parameters
    ----------
    ids : list of str, length n_platforms
    domains : list of str, length n_platforms

    Returns
    -------
    dict id -> hex colour, stable for a given platform order.
    """
    used: dict[str, int] = {}
    out = {}
    for pid, dom in zip(ids, domains):
        palette = DOMAIN_PALETTE.get(dom, _OTHER_PALETTE)
        k = used.get(dom, 0)
        used[dom] = k + 1
        out[pid] = palette[k % len(palette)]
    return out


def km_formatter(decimals: int = 0) -> FuncFormatter:
    """Tick formatter that shows metre data values in kilometres."""
    return FuncFormatter(lambda v, _pos: f"{v / 1000.0:.{decimals}f}")


#: Curve colour of a pair category in the distance figures (Fig. 8-9).
_CATEGORY_COLOR = {("air", "air"): "#c62828", ("sea", "sea"): "#1565c0", ("air", "sea"): "#6a1b9a"}
_OTHER_CATEGORY = ["#2e7d32", "#ef6c00", "#4e342e", "#00838f"]


def category_color(category: tuple[str, str], categories: list[tuple[str, str]]) -> str:
    """Colour of a pair category (UAV-UAV red, USV-USV blue, UAV-USV purple)."""
    if category in _CATEGORY_COLOR:
        return _CATEGORY_COLOR[category]
    others = [c for c in categories if c not in _CATEGORY_COLOR]
    return _OTHER_CATEGORY[others.index(category) % len(_OTHER_CATEGORY)] if category in others else "k"


def css_rgba(colour: str, alpha: float) -> str:
    """A matplotlib colour as a CSS ``rgba(...)`` string (for plotly fills)."""
    r, g, b = (int(round(255 * v)) for v in to_rgb(colour))
    return f"rgba({r},{g},{b},{alpha})"
