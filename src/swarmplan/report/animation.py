"""Animated GIF of the swarm moving along its routes (matplotlib, blitted; Pillow writes the GIF).

Every platform waits at its start until its departure, moves at constant speed
along its flown path (or its planned path when the plan has no flown path) and
stays at its finish.  Thin link lines join every pair that needs a link; a link
turns red when the pair is farther apart than ``near_limit`` times its range.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from . import style
from .data import ReportData
from .figures import HALO, draw_fences, draw_paths, draw_violations, fit_map_height, plan_summary, setup_map_axes

#: Default frame count and frame rate: a loop of about 8 s that renders in seconds.
GIF_FRAMES = 100
GIF_FPS = 12
GIF_DPI = 80
#: A link is "near its limit" above this fraction of its range.
NEAR_LIMIT = 0.9


def frame_indices(data: ReportData, n_frames: int) -> np.ndarray:
    """Indices into ``data.times`` of ``n_frames`` evenly spaced frames, first and last included.

    Returns
    -------
    array (n_frames,) of int.
    """
    t = np.linspace(0.0, data.mission_time_s, max(int(n_frames), 1))
    return np.clip(np.searchsorted(data.times, t), 0, data.times.size - 1)


class SwarmAnimation:
    """The GIF's figure and a per-frame update.

    Parameters
    ----------
    data : ReportData
    near_limit : float
        Fraction of a link's range above which the link is drawn red.
    figsize : (float, float), inches; default 7 wide, tall enough for the map
    """

    def __init__(self, data: ReportData, *, near_limit: float = NEAR_LIMIT,
                 figsize: tuple[float, float] | None = None):
        self.data = data
        fitted = figsize is None
        figsize = figsize or (7.0, 6.0)
        self.near_limit = near_limit
        self.fig = Figure(figsize=figsize, layout="constrained")
        ax = self.ax = self.fig.add_subplot()
        colours = style.platform_colors(data.ids, [p.kind for p in data.platforms])
        draw_fences(ax, data, labels=False)
        draw_paths(ax, data, colours, labels=False, alpha=0.35)
        draw_violations(ax, data, labels=False, links=False)
        setup_map_axes(ax, data)
        self.links = LineCollection([], linewidths=0.8, alpha=0.8, zorder=6, gid="links")
        ax.add_collection(self.links)
        self.markers = []
        self.labels = []
        start = data.map_positions[:, 0]
        for n, p in enumerate(data.platforms):
            (m,) = ax.plot([], [], marker=style.waypoint_marker(p.kind), markersize=9,
                           color=colours[p.id], markeredgecolor="k", linestyle="none", zorder=7,
                           gid=f"platform:{p.id}")
            self.markers.append(m)
            # Placed at the start, not at (0, 0): a text off the map would stretch the layout.
            self.labels.append(ax.text(*start[n], p.id, fontsize=8, fontweight="bold", color=colours[p.id],
                                       path_effects=HALO, zorder=8))
        self.clock = ax.text(0.02, 0.98, "", transform=ax.transAxes, ha="left", va="top",
                             fontsize=10, zorder=9,
                             bbox=dict(facecolor="white", edgecolor="none", alpha=0.85, pad=2))
        ax.legend(handles=[Line2D([], [], color=style.LINK_OK_COLOR, label="link"),
                           Line2D([], [], color=style.LINK_NEAR_COLOR,
                                  label=f"link > {near_limit:.0%} of range")],
                  loc="lower right", fontsize=8)
        ax.set_title(f"Swarm motion ({plan_summary(data)})", fontsize=10)
        if fitted:
            fit_map_height(self.fig, ax, data, max_in=8.0)

    def dynamic(self) -> list:
        """The moving artists (markers, labels, links, clock), in drawing order."""
        return sorted([self.links, self.clock, *self.markers, *self.labels], key=lambda a: a.get_zorder())

    def frames(self, indices, dpi: float):
        """Render the frames at time indices ``indices`` of ``data.times``: PIL RGB images.

        The static map (fences, paths, ticks, legend) costs most of a drawing, so it is
        rendered once and restored into the canvas before each frame; only the moving
        artists are drawn on top (matplotlib's blitting).
        """
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        canvas = FigureCanvasAgg(self.fig)
        self.fig.set_dpi(dpi)
        moving = self.dynamic()
        for art in moving:
            art.set_visible(False)
        canvas.draw()
        background = canvas.copy_from_bbox(self.fig.bbox)
        for art in moving:
            art.set_visible(True)
        size = canvas.get_width_height()
        for k in indices:
            canvas.restore_region(background)
            self.update(int(k))
            for art in moving:
                self.fig.draw_artist(art)
            yield Image.frombuffer("RGBA", size, canvas.buffer_rgba(), "raw", "RGBA", 0, 1).convert("RGB")

    def update(self, k: int) -> None:
        """Move everything to time index ``k`` of ``data.times``."""
        pos = self.data.map_positions[:, k]
        label_at = self.data.frame.offset_m(pos, 150.0, 150.0)  # labels 150 m north-east of a platform
        for m, txt, xy, at in zip(self.markers, self.labels, pos, label_at):
            m.set_data([xy[0]], [xy[1]])
            txt.set_position((at[0], at[1]))
        state = self.data.link_state(k, self.near_limit)
        self.links.set_segments([pos[[i, j]] for i, j, _ in state])
        self.links.set_colors([style.LINK_NEAR_COLOR if near else style.LINK_OK_COLOR
                               for _, _, near in state])
        n_near = sum(near for _, _, near in state)
        self.clock.set_text(f"t = {self.data.times[k]:6.1f} s"
                            + (f"   {n_near} link(s) near limit" if n_near else ""))


def shared_palette(frames) -> list:
    """Map every frame onto the first frame's palette, without dithering.

    Quantising each frame on its own gives each a different palette and dithering, so
    every pixel changes and the GIF grows to megabytes; with one palette and no
    dithering only the moving parts differ between frames, which the GIF encoder
    stores as small deltas.
    """
    out, palette = [], None
    for frame in frames:
        if palette is None:
            palette = frame.quantize(colors=255, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
        out.append(frame.quantize(palette=palette, dither=Image.Dither.NONE))
    return out


def write_gif(data: ReportData, path: Path, *, frames: int = GIF_FRAMES, fps: int = GIF_FPS,
              dpi: int = GIF_DPI, near_limit: float = NEAR_LIMIT) -> Path:
    """Render the swarm animation to a GIF file (not atomic; see ``write_report``).

    Parameters
    ----------
    data : ReportData
    path : Path
        Output file (written as GIF whatever its name).
    frames : int
        Number of frames, evenly spread over the mission time.
    fps : int
        Frames per second of the GIF.
    dpi : int
        Resolution; the frame is ``figsize * dpi`` pixels.
    near_limit : float
        Fraction of a link's range above which the link is drawn red.

    Returns
    -------
    Path written.
    """
    anim = SwarmAnimation(data, near_limit=near_limit)
    images = shared_palette(anim.frames(frame_indices(data, frames), dpi))
    images[0].save(path, format="GIF", save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
    return Path(path)
