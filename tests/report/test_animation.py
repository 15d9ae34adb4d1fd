"""The GIF moves the swarm along its routes and colours links near their limit."""

from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import to_rgb
from PIL import Image

from swarmplan.report import build_report_data, write_gif
from swarmplan.report.animation import SwarmAnimation, frame_indices
from swarmplan.report import style


def test_gif_frames(tmp_path, data):
    path = write_gif(data, tmp_path / "swarm.gif", frames=8, dpi=50)
    with Image.open(path) as im:
        assert im.n_frames == 8
        im.seek(0)
        first = np.asarray(im.convert("RGB"), dtype=int)
        im.seek(7)
        last = np.asarray(im.convert("RGB"), dtype=int)
    assert (first != last).any(axis=-1).sum() > 100  # the platforms moved


def test_frames_cover_mission(data):
    k = frame_indices(data, 10)
    assert k[0] == 0 and k[-1] == data.times.size - 1


def test_platforms_follow_flown_path(scenario, flown_plan):
    data = build_report_data(scenario, flown_plan)
    anim = SwarmAnimation(data)
    mid = data.times.size // 2
    anim.update(mid)
    u1 = next(m for m in anim.markers if m.get_gid() == "platform:U1")
    flown = data.mission.vehicles[0].flown_path  # as checked: the kernels' turn arcs, not the file's
    xy = np.array([u1.get_xdata()[0], u1.get_ydata()[0]])
    # On the flown polyline: close to one of its (dense) segments.
    seg_a, seg_b = flown[:-1], flown[1:]
    d = seg_b - seg_a
    s = np.clip(((xy - seg_a) * d).sum(1) / (d * d).sum(1), 0, 1)
    assert np.min(np.hypot(*(seg_a + s[:, None] * d - xy).T)) < 1.0


def _near_links(anim) -> int:
    red = to_rgb(style.LINK_NEAR_COLOR)
    return sum(np.allclose(c[:3], red) for c in anim.links.get_colors())


def test_link_colours_follow_threshold(data):
    n_links = sum(p.range_m is not None for p in data.pairs)
    for near_limit, expected in ((0.0, n_links), (10.0, 0)):
        anim = SwarmAnimation(data, near_limit=near_limit)
        anim.update(0)
        assert len(anim.links.get_segments()) == n_links
        assert _near_links(anim) == expected
    # At the default 90 %, the links red at t=0 are exactly the pairs above 90 % of range.
    anim = SwarmAnimation(data)
    anim.update(0)
    assert _near_links(anim) == sum(d > 0.9 * p.range_m for p, d in zip(data.pairs, data.distances[:, 0])
                                    if p.range_m is not None)


def test_a_blitted_frame_is_the_full_drawing_of_its_moment(data):
    # Frames restore the static map and draw only what moves: nothing of an earlier frame may stay.
    k = frame_indices(data, 6)
    blitted = list(SwarmAnimation(data).frames(k, dpi=50))[-1]
    anim = SwarmAnimation(data)
    anim.update(int(k[-1]))
    canvas = FigureCanvasAgg(anim.fig)
    anim.fig.set_dpi(50)
    canvas.draw()
    full = np.asarray(canvas.buffer_rgba())[..., :3]
    assert np.asarray(blitted).shape == full.shape
    assert (np.asarray(blitted) != full).any(axis=-1).sum() == 0
