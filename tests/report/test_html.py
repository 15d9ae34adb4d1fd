"""The HTML viewer is self-contained, and headless Chromium renders it offline."""

from __future__ import annotations

import json
import re
import subprocess
from pathlib import Path
from urllib.parse import urlparse

import numpy as np
import pytest
from PIL import Image

from swarmplan.report import HTML_NAME, plan_html_figure, write_report

CHROMIUM = Path("/usr/bin/chromium")
#: Hosts Chromium itself contacts at start-up (sign-in, time, component updates)
#: despite the flags; they are the browser's, not the page's.
BROWSER_HOSTS = ("google.com", "googleapis.com", "gvt1.com")
#: Page assets that would mean the viewer is not self-contained.
REMOTE_ASSET = re.compile(r"<(?:script|img|iframe)[^>]*\ssrc=[\"']?https?:|<link[^>]*\shref=[\"']?https?:",
                          re.IGNORECASE)


@pytest.fixture(scope="module")
def html_file(tmp_path_factory, scenario, plan) -> Path:
    out = tmp_path_factory.mktemp("html")
    (path,) = write_report(scenario, plan, out, gif=False, html=True, html_frames=20, dpi=40)[-1:]
    assert path.name == HTML_NAME
    return path


def test_html_is_self_contained(html_file):
    text = html_file.read_text(encoding="utf-8")
    assert not REMOTE_ASSET.search(text)
    assert 'class="plotly-graph-div"' in text
    assert len(text) > 1_000_000  # plotly.js itself is embedded


def test_html_figure_content(data):
    fig = plan_html_figure(data, frames=15)
    assert len(fig.frames) == 15
    assert fig.layout.sliders[0].steps[-1].label == f"{data.mission_time_s:.1f}"
    assert fig.layout.yaxis.scaleanchor == "x"
    names = [t.name for t in fig.data]
    for pid in data.ids:
        assert f"{pid} now" in names
    # Hover of each platform: speed, departure, arrival and constraint status.
    moving = fig.frames[7].data
    u4 = next(t for t in moving if t.name == "U4 now")
    hover = u4.hovertext[0]
    for word in ("speed", "departure", "arrival", "status", "collision"):
        assert word in hover
    # The distance curves with their limits are in the same page.
    assert any("safety distance 200 m" in n for n in names)
    assert any("link range 12 km" in n for n in names)


def _chromium(*args: str, user_dir: Path) -> subprocess.CompletedProcess:
    cmd = [str(CHROMIUM), "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
           "--no-first-run", "--disable-background-networking", "--disable-component-update",
           "--disable-sync", f"--user-data-dir={user_dir}", "--window-size=1280,900",
           "--virtual-time-budget=5000", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=90)


@pytest.mark.skipif(not CHROMIUM.exists(), reason="needs Debian's chromium package")
def test_chromium_renders_offline(html_file, tmp_path):
    shot = tmp_path / "shot.png"
    netlog = tmp_path / "net.json"
    url = html_file.resolve().as_uri()
    # Resolving no host at all: whatever renders, rendered offline.
    offline = "--host-resolver-rules=MAP * ~NOTFOUND"
    res = _chromium(f"--screenshot={shot}", f"--log-net-log={netlog}", offline, url,
                    user_dir=tmp_path / "profile1")
    assert shot.exists(), res.stderr[-2000:]
    with Image.open(shot) as im:
        rgb = np.asarray(im.convert("RGB"))
    assert rgb.shape[:2] == (900, 1280)
    assert rgb.std() > 20  # not a blank page
    colours = np.unique(rgb.reshape(-1, 3), axis=0)
    assert len(colours) > 100  # fences, paths, curves in many colours
    # The left part (the map) holds coloured path pixels, not only grey axes.
    left = rgb[100:750, 60:650].astype(int)
    chroma = left.max(axis=-1) - left.min(axis=-1)
    assert (chroma > 80).sum() > 2000

    events = json.loads(netlog.read_text()).get("events", [])
    hosts = {urlparse(e["params"][k]).hostname for e in events for k in ("url", "original_url")
             if k in e.get("params", {}) and str(e["params"][k]).startswith("http")}
    page_hosts = {h for h in hosts if h and not h.endswith(BROWSER_HOSTS)}
    assert not page_hosts

    res = _chromium("--dump-dom", offline, url, user_dir=tmp_path / "profile2")
    dom = res.stdout
    assert 'class="plotly-graph-div' in dom or "plotly-graph-div" in dom
    assert "main-svg" in dom  # plotly.js ran and drew the figure
    assert "U1 (UAV)" in dom  # the legend rendered the platform traces
