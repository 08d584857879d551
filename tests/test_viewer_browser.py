"""The viewer in headless Chromium (playwright-core, tools/viewer_shot.mjs).

Synthetic periodic inputs: a "fish" (a tube bending in a travelling wave, morph targets, with
a spine), a "walk" (a torso and two legs swinging in antiphase, a skin) and a negative
control that drifts and does not loop. For each: the page loads, WebGL renders the mesh, the
frames at t = 0 and t = T/2 differ, t = 0 and t = T (the closing key) render the same, and
just before T the picture is already back near t = 0 -- except for the drifting control.

Skips (with the reason) when Chromium, node, node_modules/three or node_modules/playwright-core
is missing.
"""

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SHOT = ROOT / "tools" / "viewer_shot.mjs"
W, H = 480, 360


def _chromium():
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


def _skip_reason():
    if _chromium() is None:
        return "Chromium is not installed (apt-get install -y chromium)"
    if shutil.which("node") is None:
        return "node is not installed"
    for pkg in ("three", "playwright-core"):
        if not (ROOT / "node_modules" / pkg / "package.json").is_file():
            return f"node_modules/{pkg} is missing: run `npm install` in the repository root"
    return None


pytestmark = pytest.mark.skipif(_skip_reason() is not None, reason=_skip_reason() or "")


# --------------------------------------------------------------------------- inputs

def _tube_faces(nu, nv, offset=0):
    faces = []
    for i in range(nu - 1):
        for j in range(nv):
            a, b = i * nv + j, i * nv + (j + 1) % nv
            c, d = a + nv, b + nv
            faces += [[a, c, b], [b, c, d]]
    return np.array(faces) + offset


def fish_animation(F=24, fps=24.0, drift=0.0, declare=False):
    """A fish-like tube along -Z bending in X with a travelling wave (whole cycles in T).

    ``drift`` moves it along +X by that much per cycle, so the loop does not close; with
    ``declare`` the metadata says so (``forward_offset_m``, as ``pdeanim walk`` writes).
    """
    from pdeanim.animation import Animation

    nu, nv = 48, 18
    s = np.linspace(0.0, 1.0, nu)
    v = 2 * np.pi * np.arange(nv) / nv
    r = 0.09 * np.sin(np.pi * np.clip(s, 0.02, 0.98)) ** 0.6 + 0.004
    frames, spines = [], []
    for k in range(F):
        t = k / F
        lateral = 0.12 * (0.2 + s) ** 2 * np.sin(2 * np.pi * (s / 0.95 - t))
        spine = np.stack([lateral + drift * t, np.zeros(nu), -s], 1)
        ring = np.stack([r[:, None] * np.cos(v), 0.8 * r[:, None] * np.sin(v), np.zeros((nu, nv))], 2)
        frames.append((spine[:, None, :] + ring).reshape(-1, 3))
        spines.append(spine[::3])
    meta = {"units": "model", "species": "synthetic", "drift": drift}
    if declare:
        meta["forward_offset_m"] = [drift, 0.0, 0.0]
    return Animation(np.array(frames), _tube_faces(nu, nv), fps, np.array(spines), meta,
                     "drift" if drift else "fish")


def _box(lo, hi):
    x0, y0, z0 = lo
    x1, y1, z1 = hi
    verts = np.array([[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0],
                      [x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]], float)
    faces = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
                      [2, 3, 7], [2, 7, 6], [1, 2, 6], [1, 6, 5], [0, 4, 7], [0, 7, 3]])
    return verts, faces


def write_walk(path, F=32, fps=32.0):
    """A skinned walker: torso on the root, two legs swinging +-0.45 rad in antiphase."""
    from pdeanim.io.gltf import write_skinned_glb

    parts = [_box((-0.15, 0.9, -0.08), (0.15, 1.5, 0.08)),      # torso -> joint 0
             _box((0.04, 0.05, -0.05), (0.14, 0.9, 0.05)),      # left leg -> joint 1
             _box((-0.14, 0.05, -0.05), (-0.04, 0.9, 0.05))]    # right leg -> joint 2
    verts = np.concatenate([p[0] for p in parts])
    faces = np.concatenate([p[1] + 8 * i for i, p in enumerate(parts)])
    joints = np.zeros((24, 4), int)
    joints[8:16, 0], joints[16:, 0] = 1, 2
    weights = np.zeros((24, 4))
    weights[:, 0] = 1.0
    t = np.arange(F) / F
    theta = 0.45 * np.cos(2 * np.pi * t)  # legs swapped at T/2
    rot = np.zeros((F, 3, 4))
    rot[..., 3] = 1.0
    rot[:, 1, 0], rot[:, 1, 3] = np.sin(theta / 2), np.cos(theta / 2)
    rot[:, 2, 0], rot[:, 2, 3] = np.sin(-theta / 2), np.cos(-theta / 2)
    root = np.stack([np.zeros(F), 0.9 + 0.02 * np.cos(4 * np.pi * t), np.zeros(F)], 1)
    rest_t = np.array([[0, 0.9, 0], [0.09, 0, 0], [-0.09, 0, 0]], float)
    # skinned to the rest pose: vertices in the bind pose, joints at the hips
    return write_skinned_glb(path, verts, faces, ["hips", "leg_l", "leg_r"], [-1, 0, 0], rest_t,
                             np.tile([0, 0, 0, 1.0], (3, 1)), joints, weights, rot, root, fps,
                             name="walk", metadata={"units": "m", "gait": "synthetic"})


# --------------------------------------------------------------------------- running the page

@pytest.fixture(scope="module")
def shots(tmp_path_factory):
    from pdeanim.animation import Animation
    from pdeanim.io.gltf import write_morph_glb
    from pdeanim.viewer.server import ViewerServer

    tmp = tmp_path_factory.mktemp("viewer")
    fish = fish_animation()
    files = [write_morph_glb(tmp / "fish.glb", fish), write_walk(tmp / "walk.glb"),
             write_morph_glb(tmp / "drift.glb", fish_animation(drift=0.6)),
             write_morph_glb(tmp / "fish.gltf", fish),  # JSON with the buffer as a data: URI
             write_morph_glb(tmp / "forward.glb", fish_animation(drift=0.6, declare=True)),
             write_morph_glb(tmp / "static.glb", Animation(fish.frames[:1], fish.faces, 24.0, name="static"))]
    broken = tmp / "broken.glb"  # right magic, then garbage: passes the server's check, fails in three.js
    broken.write_bytes(b"glTF" + (2).to_bytes(4, "little") + (64).to_bytes(4, "little") + b"\x07" * 52)
    files.append(broken)
    periods = [1.0, 1.0, 1.0, 1.0, 1.0]
    fps = [24.0, 32.0, 24.0, 24.0, 24.0]
    srv = ViewerServer(files)
    srv.start_background()
    plan = {}
    job = []

    def add(key, query, hud=False, actions=None, width=W, height=H):
        out = tmp / f"{key}.png"
        url = srv.url + "?" + query + ("" if hud else "&hud=0")
        job.append({"url": url, "out": str(out), "width": width, "height": height, "actions": actions or []})
        plan[key] = len(job) - 1

    for i, name in enumerate(("fish", "walk", "drift")):
        T, dt = periods[i], 0.25 / fps[i]
        add(f"{name}_0", f"files={i}&t=0")
        add(f"{name}_half", f"files={i}&t={T / 2}")
        add(f"{name}_T", f"files={i}&t={T}&loop=once")        # the closing key itself
        add(f"{name}_Twrap", f"files={i}&t={T}")               # T wraps to 0 in a repeating loop
        add(f"{name}_before_T", f"files={i}&t={T - dt}")       # a quarter frame before the seam
        add(f"{name}_after_0", f"files={i}&t={dt}")            # a quarter frame after it
    add("fish_wire", "files=0&t=0&wireframe=1", actions=[
        # the page's CSP: no connection anywhere but the server (TEST-NET address: unroutable anyway)
        {"eval": "fetch('http://192.0.2.1/x').then(() => 'fetched', (e) => 'blocked: ' + e)", "as": "fetch"},
        {"eval": "new Promise((ok) => { const i = new Image(); i.onload = () => ok('loaded');"
                 " i.onerror = () => ok('blocked'); i.src = 'http://192.0.2.1/x.png'; })", "as": "image"},
    ])
    add("fish_nospine", "files=0&t=0&spine=0")
    add("walk_nofloor", "files=1&t=0&floor=0")
    add("fish_gltf", "files=3&t=0")
    add("static", "files=5&t=0.5")
    add("broken", "files=0,6&t=0", hud=True)
    add("fish_03", "files=0&t=0.3")
    add("forward_03", "files=4&t=0.3")
    add("forward_before_T", "files=4&t=0.98958333")
    add("forward_raw_before_T", "files=4&t=0.98958333&inplace=0")
    add("side_by_side", "files=0,1&t=0.25", hud=True, width=960, height=480)
    add("side_own", "files=0,1&t=0.25", width=960, height=480)
    add("side_shared", "files=0,1&t=0.25&fit=shared", width=960, height=480)
    add("all_hud", "files=0,1,2,3,4&t=0.4", hud=True, width=1200, height=520)
    add("controls", "files=0,1&t=0", hud=True, width=960, height=480, actions=[
        {"click": "#fwd"}, {"click": "#fwd"}, {"state": "two_steps"},
        {"click": "#back"}, {"click": "#back"}, {"click": "#back"}, {"state": "wrapped_back"},
        {"press": "w"}, {"state": "wire"}, {"press": "w"}, {"press": "s"}, {"state": "nospine"},
        {"press": "]"}, {"state": "faster"}, {"press": "["}, {"press": "["}, {"state": "slower"},
        {"eval": "(() => { const s = document.getElementById('scrub'); s.value = '500';"
                 " s.dispatchEvent(new Event('input')); })()"}, {"state": "scrubbed"},
        {"press": " "}, {"waitFor": "window.__viewer.time > 0.55"}, {"state": "playing"},
        {"shot": str(tmp / "controls_live.png")},
    ])
    (tmp / "job.json").write_text(json.dumps({"chromium": _chromium(), "timeout_ms": 60000, "shots": job}))
    try:
        proc = subprocess.run(["node", str(SHOT), str(tmp / "job.json")], capture_output=True, text=True,
                              timeout=300, cwd=ROOT)
    finally:
        srv.stop()
    assert proc.returncode in (0, 1), f"viewer_shot.mjs exit {proc.returncode}: {proc.stderr[-2000:]}"
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    return {"result": result, "plan": plan, "tmp": tmp, "url": srv.url, "fps": fps, "periods": periods}


def _shot(shots, key):
    return shots["result"]["shots"][shots["plan"][key]]


def _image(shots, key):
    from PIL import Image

    return np.asarray(Image.open(shots["tmp"] / f"{key}.png").convert("RGB")).astype(int)


def _changed(a, b, tol=24):
    """Fraction of pixels whose colour differs by more than ``tol`` in some channel."""
    return float(np.mean(np.abs(a - b).max(axis=2) > tol))


def _ink(img):
    """Fraction of non-background (non-white) pixels."""
    return float(np.mean(img.min(axis=2) < 235))


def test_every_page_gets_ready_without_errors(shots):
    for key in shots["plan"]:
        if key == "broken":
            continue
        s = _shot(shots, key)
        assert s.get("error") is None, (key, s.get("error"), s["viewer"])
        assert s["title"] == "ready" and s["viewer"]["ready"] is True, key
        assert s["pageErrors"] == [], (key, s["pageErrors"])
        noise = ("GPU stall due to ReadPixels", "Automatic fallback to software WebGL")
        if key == "fish_wire":  # the CSP probes' own complaints
            noise += ("Content Security Policy", "Failed to fetch", "ERR_BLOCKED_BY_CSP")
        assert [c for c in s["console"] if not any(n in c for n in noise)] == [], (key, s["console"])


def test_webgl_really_renders(shots):
    v = _shot(shots, "fish_0")["viewer"]
    assert v["webgl"].startswith(("webgl2", "webgl")), v["webgl"]
    assert v["morphTargets"] == 23 and v["clips"] == 1
    for name in ("fish", "walk"):
        img = _image(shots, f"{name}_0")
        assert img.shape == (H, W, 3)
        assert 0.01 < _ink(img) < 0.6, (name, _ink(img))  # a mesh, neither nothing nor a smear
    # the fish is drawn in the first palette colour (blue), lit: not black, not flat grey
    img = _image(shots, "fish_0")
    body = img[img.min(axis=2) < 235]
    r, g, b = body.mean(axis=0)
    assert b > r + 40 and body.max(axis=1).mean() > 80, (r, g, b)


def test_no_request_leaves_the_machine(shots):
    states = _shot(shots, "fish_wire")["states"]
    assert states["fetch"].startswith("blocked") and states["image"] == "blocked", states
    urls, failed = shots["result"]["requests"], shots["result"]["failed"]
    outside = [u for u in urls if not u.startswith(shots["url"]) and not u.startswith(("data:", "blob:"))]
    # the only outside URLs are the probes above, and the browser stopped them itself
    assert set(outside) <= {"http://192.0.2.1/x", "http://192.0.2.1/x.png"}, outside
    assert all(failed.get(u) in ("csp", "net::ERR_BLOCKED_BY_CSP") for u in outside), failed
    assert any("/three/build/three.module.js" in u for u in urls)
    assert any(u.endswith("/files/1.glb") for u in urls)


@pytest.mark.parametrize("name", ["fish", "walk"])
def test_the_loop_moves_and_is_seamless(shots, name):
    f0, half, at_T = _image(shots, f"{name}_0"), _image(shots, f"{name}_half"), _image(shots, f"{name}_T")
    moved = _changed(f0, half)
    assert moved > 0.005, (name, moved)                     # t = 0 and t = T/2 differ
    assert _changed(f0, at_T, tol=2) == 0.0, name           # the closing key at T renders as frame 0
    assert _changed(f0, _image(shots, f"{name}_Twrap"), tol=2) == 0.0
    # a quarter frame either side of the seam both stay close to frame 0 (no jump at the seam)
    before, after = _image(shots, f"{name}_before_T"), _image(shots, f"{name}_after_0")
    assert _changed(f0, before) < 0.25 * moved and _changed(f0, after) < 0.25 * moved, name
    v = _shot(shots, f"{name}_0")["viewer"]["views"][0]
    assert v["seamError"] < 1e-5 * v["size"]
    assert v["seamContinuity"] < 1.5, v


def test_a_loop_that_does_not_close_is_caught(shots):
    """Negative control: the drifting tube jumps at the seam, in pixels and in the HUD's numbers."""
    f0, half = _image(shots, "drift_0"), _image(shots, "drift_half")
    before, after = _image(shots, "drift_before_T"), _image(shots, "drift_after_0")
    jump, step = _changed(f0, before), _changed(f0, after)
    assert jump > 3 * step and jump > 0.25 * _changed(f0, half), (jump, step)
    v = _shot(shots, "drift_0")["viewer"]["views"][0]
    assert v["seamContinuity"] > 5, v


def test_a_declared_forward_walk_is_shown_in_place(shots):
    """forward_offset_m in the metadata: the drifting tube shown on a treadmill is the fish."""
    assert _changed(_image(shots, "fish_03"), _image(shots, "forward_03"), tol=8) < 0.001
    assert _changed(_image(shots, "fish_before_T"), _image(shots, "forward_before_T"), tol=8) < 0.001
    v = _shot(shots, "forward_03")["viewer"]["views"][0]
    assert v["inPlace"] is True and v["forward"] == [0.6, 0, 0] and v["seamContinuity"] < 1.5
    # inplace=0 shows the file as stored: like the undeclared drift, it glides back at the seam
    assert _changed(_image(shots, "drift_before_T"), _image(shots, "forward_raw_before_T"), tol=8) < 0.001
    raw = _shot(shots, "forward_raw_before_T")["viewer"]["views"][0]
    assert raw["inPlace"] is False and raw["seamContinuity"] > 5


def test_metrics_of_the_files(shots):
    views = _shot(shots, "all_hud")["viewer"]["views"]
    assert [v["name"] for v in views][:5] == ["fish.glb", "walk.glb", "drift.glb", "fish.gltf", "forward.glb"]
    fish, walk = views[0], views[1]
    assert (fish["frames"], fish["fps"], fish["period"], fish["vertices"]) == (24, 24, 1, 48 * 18)
    assert fish["hasSpine"] and fish["spinePoints"] == 16 and fish["units"] == "model"
    assert (walk["frames"], walk["fps"], walk["vertices"], walk["joints"]) == (32, 32, 24, 3)
    assert not walk["hasSpine"] and walk["units"] == "m" and walk["morphTargets"] == 0
    # the walker's legs swing +-0.45 rad, so the cycle's box is wider in z than the rest pose's 0.16 m
    assert walk["size"] > 1.5


def test_a_static_mesh_shows(shots):
    s = _shot(shots, "static")
    assert s["viewer"]["ready"] and s["viewer"]["views"][0]["frames"] == 1
    assert s["viewer"]["views"][0]["seamError"] is None and s["viewer"]["clips"] == 0
    assert _ink(_image(shots, "static")) > 0.01


def test_a_broken_file_gives_a_readable_error(shots):
    s = _shot(shots, "broken")
    assert s["title"] == "error" and s["viewer"]["ready"] is False
    assert s["viewer"]["error"].startswith("broken.glb: cannot load"), s["viewer"]["error"]


def test_wireframe_and_spine_toggles_change_the_picture(shots):
    f0 = _image(shots, "fish_0")
    assert _changed(f0, _image(shots, "fish_wire")) > 0.01
    nospine = _image(shots, "fish_nospine")
    changed = _changed(f0, nospine)
    assert 0.0005 < changed < 0.1, changed  # the red spine line and dots, and only those
    red = (f0[..., 0] > 150) & (f0[..., 1] < 90) & (f0[..., 2] < 90)
    assert red.sum() > 50 and ((nospine[..., 0] > 150) & (nospine[..., 1] < 90) & (nospine[..., 2] < 90)).sum() == 0


def test_floor_grid_under_people_only(shots):
    views = _shot(shots, "all_hud")["viewer"]["views"]
    assert [v["hasFloor"] for v in views] == [False, True, False, False, False]  # units m, feet on y = 0
    walk, bare = _image(shots, "walk_0"), _image(shots, "walk_nofloor")
    grid = (np.abs(walk - bare).max(axis=2) > 8)
    assert 0.002 < grid.mean() < 0.2, grid.mean()
    assert _ink(bare) < _ink(walk)


def test_side_by_side_in_sync(shots):
    s = _shot(shots, "side_by_side")
    assert [v["name"] for v in s["viewer"]["views"]] == ["fish.glb", "walk.glb"]
    img = _image(shots, "side_by_side")
    left, right = img[:, : img.shape[1] // 2], img[:, img.shape[1] // 2:]
    assert _ink(left) > 0.01 and _ink(right) > 0.01
    assert s["viewer"]["time"] == 0.25 and s["viewer"]["playing"] is False


def test_shared_scale(shots):
    own, shared = _image(shots, "side_own"), _image(shots, "side_shared")
    half = own.shape[1] // 2
    # the walker's box (1.5 m) is larger than the fish's (1 unit): on a shared scale the fish shrinks
    assert _ink(shared[:, :half]) < 0.8 * _ink(own[:, :half])
    assert _changed(own[:, half:], shared[:, half:], tol=2) < 0.001  # the larger one is unchanged


def test_embedded_gltf_plays_like_the_glb(shots):
    assert _changed(_image(shots, "fish_0"), _image(shots, "fish_gltf"), tol=2) == 0.0


def test_controls_step_scrub_speed_and_play(shots):
    st = _shot(shots, "controls")["states"]
    fps = 24.0  # steps follow the first file's frames
    assert st["two_steps"]["time"] == pytest.approx(2 / fps) and st["two_steps"]["playing"] is False
    assert st["wrapped_back"]["time"] == pytest.approx(23 / fps)  # frame -1 wraps to the last frame
    assert st["wire"]["wireframe"] is True
    assert st["nospine"]["wireframe"] is False and st["nospine"]["spine"] is False
    assert st["faster"]["speed"] == 2 and st["slower"]["speed"] == 0.5
    assert st["scrubbed"]["time"] == pytest.approx(0.5) and st["scrubbed"]["playing"] is False
    assert st["playing"]["playing"] is True
    assert st["playing"]["time"] > 0.55  # the clock runs (waited for, no timing assertion)
    assert _shot(shots, "controls")["viewer"]["renders"] > 2


def _glb_info(path):
    """scenes[0].extras.pdeanim of a .glb, read with the stdlib."""
    import struct

    data = Path(path).read_bytes()
    n = struct.unpack("<I", data[12:16])[0]
    gltf = json.loads(data[20:20 + n])
    return gltf["scenes"][gltf.get("scene", 0)]["extras"]["pdeanim"]


CLI_RUNS = {"swim": ["swim", "--frames", "12", "--grid", "21x21"],
            "walk": ["walk", "--frames", "16", "--grid", "11x41"]}


@pytest.fixture(scope="module")
def cli_shots(tmp_path_factory):
    """The real commands' output: `pdeanim swim` and `pdeanim walk` (skipped until they exist)."""
    import importlib.util
    import sys

    from pdeanim.viewer.server import ViewerServer

    missing = [c for c in CLI_RUNS if importlib.util.find_spec(f"pdeanim.cli.{c}") is None]
    if missing:
        pytest.skip(f"pdeanim {' / '.join(missing)} not available yet (src/pdeanim/cli/)")
    tmp = tmp_path_factory.mktemp("viewer_cli")
    files = []
    for name, args in CLI_RUNS.items():
        out = tmp / f"{name}.glb"
        r = subprocess.run([sys.executable, "-m", "pdeanim.cli", *args, "-o", str(out), "--quiet"],
                           capture_output=True, text=True, timeout=300, cwd=ROOT)
        assert r.returncode == 0, f"pdeanim {name}: {r.stderr[-2000:]}"
        files.append(out)
    srv = ViewerServer(files)
    srv.start_background()
    job, plan = [], {}
    for i, (name, path) in enumerate(zip(CLI_RUNS, files)):
        T = _glb_info(path)["period"]
        for key, q in (("0", f"t=0"), ("half", f"t={T / 2}"), ("T", f"t={T}&loop=once")):
            plan[f"{name}_{key}"] = len(job)
            job.append({"url": f"{srv.url}?hud=0&files={i}&{q}", "out": str(tmp / f"{name}_{key}.png"),
                        "width": W, "height": H})
    plan["both"] = len(job)
    job.append({"url": f"{srv.url}?t=0.3", "out": str(tmp / "both.png"), "width": 960, "height": 480})
    (tmp / "job.json").write_text(json.dumps({"chromium": _chromium(), "timeout_ms": 120000, "shots": job}))
    try:
        proc = subprocess.run(["node", str(SHOT), str(tmp / "job.json")], capture_output=True, text=True,
                              timeout=400, cwd=ROOT)
    finally:
        srv.stop()
    assert proc.returncode in (0, 1), f"viewer_shot.mjs exit {proc.returncode}: {proc.stderr[-2000:]}"
    return {"result": json.loads(proc.stdout.strip().splitlines()[-1]), "plan": plan, "tmp": tmp}


@pytest.mark.parametrize("name", list(CLI_RUNS))
def test_cli_output_plays_and_loops(cli_shots, name):
    for key in ("0", "half", "T"):
        s = _shot(cli_shots, f"{name}_{key}")
        assert s.get("error") is None and s["viewer"]["ready"] is True and s["pageErrors"] == [], s
    f0, half, at_T = (_image(cli_shots, f"{name}_{k}") for k in ("0", "half", "T"))
    assert _ink(f0) > 0.005
    assert _changed(f0, half) > 0.002
    assert _changed(f0, at_T, tol=2) == 0.0
    v = _shot(cli_shots, f"{name}_0")["viewer"]["views"][0]
    assert v["seamError"] < 1e-5 * v["size"] and v["seamContinuity"] < 1.5, v
    assert v["hasSpine"], v


def test_cli_outputs_side_by_side(cli_shots):
    s = _shot(cli_shots, "both")
    assert s["viewer"]["ready"] and [v["name"] for v in s["viewer"]["views"]] == ["swim.glb", "walk.glb"]
    img = _image(cli_shots, "both")
    assert _ink(img[:, :480]) > 0.01 and _ink(img[:, 480:]) > 0.01
