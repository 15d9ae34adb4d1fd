"""Pictures of a plan: the paper's Figures 5-9, an animated GIF and an HTML viewer.

Entry point: :func:`write_report`.  The figure builders return matplotlib
``Figure`` objects (no pyplot state), so they can be inspected or embedded.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from swarmplan.files import atomic_path

from .animation import GIF_FRAMES, NEAR_LIMIT, write_gif
from .data import ReportData, build_report_data
from .figures import (convergence_figure, map_figure, max_distance_figure, min_distance_figure,
                      time_sequence_figure)
from .interactive import HTML_FRAMES, plan_html, plan_html_figure
from .style import PNG_DPI

__all__ = ["write_report", "build_report_data", "ReportData", "map_figure", "convergence_figure",
           "time_sequence_figure", "min_distance_figure", "max_distance_figure", "write_gif",
           "plan_html", "plan_html_figure", "FIGURES", "GIF_NAME", "HTML_NAME", "REPORT_FILES"]

#: PNG file name -> figure builder, numbered after the paper's figures.
FIGURES: dict[str, Callable[[ReportData], object]] = {
    "fig5_map.png": map_figure,
    "fig6_convergence.png": convergence_figure,
    "fig7_time_sequence.png": time_sequence_figure,
    "fig8_min_distance.png": min_distance_figure,
    "fig9_max_distance.png": max_distance_figure,
}
GIF_NAME = "swarm.gif"
HTML_NAME = "plan.html"
#: Every file :func:`write_report` may write.
REPORT_FILES = (*FIGURES, GIF_NAME, HTML_NAME)


def write_report(mission, plan, out_dir: Path, *, gif: bool = True, html: bool = True,
                 gif_frames: int = GIF_FRAMES, html_frames: int = HTML_FRAMES,
                 near_limit: float = NEAR_LIMIT, dpi: int = PNG_DPI) -> list[Path]:
    """Write every picture of a plan into ``out_dir``.

    Parameters
    ----------
    mission : Mission, the plan as checked (what is drawn); or a scenario (Scenario
        or contract-form dict) against which ``plan`` is checked
    plan : Plan or plan-schema dict: the search's history (Fig. 6) and settings
    out_dir : Path
        Created if missing.
    gif, html : bool
        Also write ``swarm.gif`` / ``plan.html``.
    gif_frames, html_frames : int
        Frames of the GIF / slider positions of the HTML viewer.
    near_limit : float
        Fraction of a link's range above which a link is drawn red.
    dpi : int
        PNG resolution (print quality by default).

    Returns
    -------
    list of Path, the files written: the PNGs (``fig5_map.png`` ...
    ``fig9_max_distance.png``; ``fig6`` only when the plan has a history),
    then ``swarm.gif`` and ``plan.html``.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    data = build_report_data(mission, plan)
    written = []
    for name, build in FIGURES.items():
        if build is convergence_figure and not (data.plan.get("history") or {}).get("best_fitness"):
            continue  # nothing to plot: the plan was not made by an evolutionary run
        fig = build(data)
        with atomic_path(out_dir / name) as tmp:  # a reader never sees half a file
            fig.savefig(tmp, dpi=dpi, format="png")
        written.append(out_dir / name)
    if gif:
        with atomic_path(out_dir / GIF_NAME) as tmp:
            write_gif(data, tmp, frames=gif_frames, near_limit=near_limit)
        written.append(out_dir / GIF_NAME)
    if html:
        page = plan_html(data, frames=html_frames, near_limit=near_limit)
        with atomic_path(out_dir / HTML_NAME) as tmp:
            tmp.write_text(page, encoding="utf-8")
        written.append(out_dir / HTML_NAME)
    return written
