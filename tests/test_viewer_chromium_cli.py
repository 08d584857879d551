"""The viewer through Chromium's own command line (--dump-dom / --screenshot), no node needed.

A smaller check than test_viewer_browser.py for machines with Chromium and three.js but
without playwright-core: the page reaches document.title 'ready' and the still differs
between t = 0 and t = T/2.
"""

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader", "--disable-quic",
         "--disable-background-networking", "--disable-component-update", "--disable-sync", "--no-first-run",
         "--window-size=480,360", "--virtual-time-budget=15000"]


def _chromium():
    for name in ("chromium", "chromium-browser", "google-chrome"):
        if shutil.which(name):
            return shutil.which(name)
    return None


def _skip_reason():
    if _chromium() is None:
        return "Chromium is not installed (apt-get install -y chromium)"
    if not (ROOT / "node_modules" / "three" / "package.json").is_file():
        return "node_modules/three is missing: run `npm install` in the repository root"
    return None


pytestmark = pytest.mark.skipif(_skip_reason() is not None, reason=_skip_reason() or "")


def _run(url, *extra):
    with tempfile.TemporaryDirectory() as profile:
        return subprocess.run([_chromium(), *FLAGS, f"--user-data-dir={profile}", *extra, url],
                              capture_output=True, text=True, timeout=120)


def test_dump_dom_and_screenshots(tmp_path):
    from PIL import Image

    from pdeanim.io.gltf import write_morph_glb
    from pdeanim.viewer.server import ViewerServer
    from test_viewer_browser import fish_animation

    glb = write_morph_glb(tmp_path / "fish.glb", fish_animation())
    srv = ViewerServer([glb])
    srv.start_background()
    try:
        dom = _run(srv.url + "?t=0", "--dump-dom").stdout
        assert "<title>ready</title>" in dom, dom[-2000:]
        assert "864 vertices" in dom and "seam continuity" in dom
        shots = []
        for name, t in (("a", 0.0), ("b", 0.5), ("c", 1.0)):
            out = tmp_path / f"{name}.png"
            _run(srv.url + f"?hud=0&t={t}&loop=once", f"--screenshot={out}")
            shots.append(np.asarray(Image.open(out).convert("RGB")).astype(int))
    finally:
        srv.stop()
    a, b, c = shots
    assert np.mean(a.min(axis=2) < 235) > 0.01  # the mesh is drawn
    assert np.mean(np.abs(a - b).max(axis=2) > 24) > 0.005  # t = 0 and T/2 differ
    assert np.mean(np.abs(a - c).max(axis=2) > 2) == 0.0  # t = T (the closing key) is frame 0
