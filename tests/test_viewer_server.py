"""The viewer's HTTP server without a browser: what it serves, and the 404s for everything else.

Plain http.client against a ViewerServer started in a thread on 127.0.0.1 (bounded timeouts).
three.js is a small fake package in tmp_path, so these tests need neither npm nor Chromium.
"""

import http.client
import json
import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

from pdeanim.animation import Animation
from pdeanim.errors import PdeanimError
from pdeanim.io.gltf import write_morph_glb
from pdeanim.viewer import server as S

ROOT = Path(__file__).resolve().parents[1]
SECRET = "TOP-SECRET-do-not-serve"


def _tiny_animation(F=4):
    rest = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    frames = np.stack([rest + [0.1 * np.sin(2 * np.pi * k / F), 0, 0] for k in range(F)])
    faces = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    return Animation(frames, faces, 8.0, None, {"units": "model"}, "tiny")


def _fake_three(folder: Path, version="0.187.0") -> Path:
    root = folder / "node_modules" / "three"
    (root / "build").mkdir(parents=True)
    (root / "examples" / "jsm" / "loaders").mkdir(parents=True)
    (root / "src").mkdir()
    (root / "package.json").write_text(json.dumps({"name": "three", "version": version}))
    (root / "build" / "three.module.js").write_text("export const REVISION = '187';\n")
    (root / "build" / "three.cjs").write_text("module.exports = {};\n")
    (root / "examples" / "jsm" / "loaders" / "GLTFLoader.js").write_text("export class GLTFLoader {}\n")
    (root / "src" / "Three.js").write_text("// not served\n")
    return root


@pytest.fixture
def site(tmp_path):
    """A running server with two files, a secret beside them and a fake three with symlinks."""
    data = tmp_path / "data"
    data.mkdir()
    a = write_morph_glb(data / "fish.glb", _tiny_animation())
    b = write_morph_glb(data / "walk.glb", _tiny_animation(6))
    (data / "secret.txt").write_text(SECRET)
    (tmp_path / "secret.txt").write_text(SECRET)
    (tmp_path / "leak.js").write_text(SECRET)  # a .js outside three, reachable through a folder link
    three = _fake_three(tmp_path / "js")
    os.symlink(tmp_path / "secret.txt", three / "build" / "leak.js")           # points outside
    os.symlink(three / "build" / "three.module.js", three / "build" / "alias.js")  # stays inside
    os.symlink(tmp_path, three / "examples" / "jsm" / "outside")               # a folder outside
    srv = S.ViewerServer([a, b], port=0, three=three)
    srv.start_background()
    try:
        yield {"server": srv, "files": [a, b], "tmp": tmp_path, "three": three}
    finally:
        srv.stop()


def _get(srv, target, method="GET", host=None):
    conn = http.client.HTTPConnection("127.0.0.1", srv.port, timeout=10)
    try:
        # skip_host so the Host header is exactly ours; the target is sent byte for byte
        conn.putrequest(method, target, skip_host=True, skip_accept_encoding=True)
        conn.putheader("Host", f"127.0.0.1:{srv.port}" if host is None else host)
        conn.endheaders()
        resp = conn.getresponse()
        return resp.status, dict(resp.getheaders()), resp.read()
    finally:
        conn.close()


def test_binds_loopback_on_a_free_port(site):
    srv = site["server"]
    assert srv.server_address[0] == "127.0.0.1"
    assert srv.port > 0 and srv.url == f"http://127.0.0.1:{srv.port}/"


def test_serves_page_assets_three_and_the_given_files(site):
    srv = site["server"]
    status, headers, body = _get(srv, "/")
    assert status == 200 and headers["Content-Type"].startswith("text/html")
    assert b'<script type="importmap">' in body and b"/three/build/three.module.js" in body
    csp = headers["Content-Security-Policy"]
    assert "connect-src 'self' data: blob:" in csp and "default-src 'none'" in csp and "sha256-" in csp
    assert _get(srv, "/index.html?t=0.5&hud=0")[0] == 200
    for asset in ("/viewer.js", "/style.css"):
        status, headers, body = _get(srv, asset)
        assert status == 200 and body == (S.STATIC_DIR / asset[1:]).read_bytes()
    status, headers, body = _get(srv, "/three/build/three.module.js")
    assert status == 200 and headers["Content-Type"].startswith("text/javascript") and b"REVISION" in body
    assert _get(srv, "/three/examples/jsm/loaders/GLTFLoader.js")[0] == 200
    assert _get(srv, "/three/build/alias.js")[0] == 200  # a symlink that stays inside three is fine
    for i, path in enumerate(site["files"]):
        status, headers, body = _get(srv, f"/files/{i}.glb")
        assert status == 200 and headers["Content-Type"] == "model/gltf-binary"
        assert body == Path(path).read_bytes()
        assert headers["Cache-Control"] == "no-store" and headers["X-Content-Type-Options"] == "nosniff"
    status, _, body = _get(srv, "/files/1.glb", method="HEAD")
    assert status == 200 and body == b""
    manifest = json.loads(_get(srv, "/files.json")[2])
    assert [f["name"] for f in manifest["files"]] == ["fish.glb", "walk.glb"]
    assert [f["url"] for f in manifest["files"]] == ["/files/0.glb", "/files/1.glb"]
    assert manifest["three"] == "0.187.0"
    assert str(site["tmp"]) not in json.dumps(manifest)  # no local paths leak into the page


def test_the_served_csp_hash_matches_the_import_map(site):
    import base64
    import hashlib
    import re

    html = (S.STATIC_DIR / "index.html").read_text("utf-8")
    body = re.search(r'<script type="importmap">(.*?)</script>', html, re.S).group(1)
    expect = base64.b64encode(hashlib.sha256(body.encode()).digest()).decode()
    assert f"'sha256-{expect}'" in _get(site["server"], "/")[1]["Content-Security-Policy"]


def _bad_targets(site):
    files = site["files"]
    tmp = site["tmp"]
    return [
        # traversal, plain and through every route
        "/../secret.txt", "/../../../../etc/passwd", "/files/../secret.txt", "/files/0.glb/../../secret.txt",
        "/files/../../secret.txt", "/three/../secret.txt", "/three/build/../package.json",
        "/three/build/../../../secret.txt", "/three/examples/jsm/../../../../../../etc/passwd",
        "/./viewer.js", "/static/../viewer.js", "/files/./0.glb",
        # encoded dots and slashes, single and double
        "/%2e%2e/secret.txt", "/%2E%2E/%2E%2E/etc/passwd", "/files/%2e%2e/secret.txt", "/..%2fsecret.txt",
        "/files%2f0.glb", "/%252e%252e/secret.txt", "/files/%252e%252e%252fsecret.txt",
        "/three/build/%2e%2e/package.json", "/three/build/three.module%2ejs", "/%76iewer.js",
        "/files/0%2eglb", "/%2fetc%2fpasswd", "/files/0.glb%00", "/files/0.glb%00.js",
        # backslashes
        "/files\\..\\secret.txt", "/..\\..\\secret.txt", "/three\\build\\three.module.js",
        "/three/build/..\\package.json", "/files/0.glb\\..\\..\\secret.txt",
        # absolute paths and other forms of the request target
        "/etc/passwd", "//etc/passwd", "///etc/passwd", str(files[0]), "/" + str(files[0]),
        str(tmp / "secret.txt"), "/" + str(tmp / "secret.txt"), "/files/" + str(files[0]),
        "http://127.0.0.1/../secret.txt", "file:///etc/passwd", "*",
        # names that are not the opaque URLs
        "/files/fish.glb", "/files/walk.glb", "/files/secret.txt", "/files/2.glb", "/files/-1.glb",
        "/files/00.glb", "/files/0.gltf", "/files/0", "/files/", "/files", "/files/0.glb/",
        # the package's and the checkout's own files
        "/server.py", "/__init__.py", "/viewer/server.py", "/static/index.html", "/viewer.js/",
        "/index.html/", "/.git/config", "/pyproject.toml", "/node_modules/three/package.json",
        # three.js: outside the ES-module subtrees, not .js, hidden, symlinks leaving the package
        "/three/", "/three", "/three/package.json", "/three/src/Three.js", "/three/build/three.cjs",
        "/three/build/", "/three/build/.three.module.js", "/three/build/leak.js",
        "/three/examples/jsm/outside/secret.txt", "/three/examples/jsm/outside/leak.js", "/three/examples/jsm/outside/data/secret.txt",
        "/three/build/missing.js",
    ]


def test_everything_else_is_404(site):
    srv = site["server"]
    failures = []
    for target in _bad_targets(site):
        status, _, body = _get(srv, target)
        if status != 404 or SECRET.encode() in body or b"root:" in body:
            failures.append((target, status))
    assert not failures, failures


def test_symlinked_secret_really_exists(site):
    # the negative control for the symlink cases above: the link resolves, and is still refused
    leak = site["three"] / "build" / "leak.js"
    assert leak.is_symlink() and leak.read_text() == SECRET
    assert _get(site["server"], "/three/build/leak.js")[0] == 404
    via_folder = site["three"] / "examples" / "jsm" / "outside" / "leak.js"
    assert via_folder.read_text() == SECRET
    assert _get(site["server"], "/three/examples/jsm/outside/leak.js")[0] == 404


def test_other_methods_and_foreign_hosts_are_refused(site):
    srv = site["server"]
    for method in ("POST", "PUT", "DELETE", "OPTIONS"):
        assert _get(srv, "/files/0.glb", method=method)[0] == 405
    # DNS rebinding: a page on evil.example resolving to 127.0.0.1 must not read the files
    for host in ("evil.example", f"evil.example:{srv.port}", "127.0.0.1:1", ""):
        status, _, body = _get(srv, "/files/0.glb", host=host)
        assert status == 403 and not body.startswith(b"glTF")
    assert _get(srv, "/files/0.glb", host=f"localhost:{srv.port}")[0] == 200


def test_only_the_given_files_even_after_a_new_file_appears(site):
    srv = site["server"]
    write_morph_glb(site["tmp"] / "data" / "late.glb", _tiny_animation())
    assert _get(srv, "/files/2.glb")[0] == 404
    assert _get(srv, "/files/late.glb")[0] == 404


# --------------------------------------------------------------------------- errors


def test_model_file_errors(tmp_path):
    with pytest.raises(PdeanimError, match="no such file"):
        S.check_model_file(tmp_path / "missing.glb")
    (tmp_path / "mesh.obj").write_text("v 0 0 0\n")
    with pytest.raises(PdeanimError, match=r"\.glb.*not '\.obj'"):
        S.check_model_file(tmp_path / "mesh.obj")
    (tmp_path / "fake.glb").write_bytes(b"PK\x03\x04 not a glb at all")
    with pytest.raises(PdeanimError, match="not a glTF binary"):
        S.check_model_file(tmp_path / "fake.glb")
    (tmp_path / "v1.glb").write_bytes(b"glTF" + (1).to_bytes(4, "little") + (12).to_bytes(4, "little"))
    with pytest.raises(PdeanimError, match="version 1"):
        S.check_model_file(tmp_path / "v1.glb")
    (tmp_path / "ext.gltf").write_text(json.dumps({"asset": {"version": "2.0"}, "buffers": [{"uri": "ext.bin", "byteLength": 4}]}))
    with pytest.raises(PdeanimError, match=r"buffers\[0\]\.uri = 'ext\.bin' is a separate file.*\.glb"):
        S.check_model_file(tmp_path / "ext.gltf")
    (tmp_path / "bad.gltf").write_text("{not json")
    with pytest.raises(PdeanimError, match="not glTF JSON"):
        S.check_model_file(tmp_path / "bad.gltf")
    embedded = write_morph_glb(tmp_path / "ok.gltf", _tiny_animation())
    assert S.check_model_file(embedded) == (embedded.resolve(), ".gltf")


def test_server_argument_errors(tmp_path):
    three = _fake_three(tmp_path)
    glb = write_morph_glb(tmp_path / "a.glb", _tiny_animation())
    with pytest.raises(PdeanimError, match="at least one"):
        S.ViewerServer([], three=three)
    with pytest.raises(PdeanimError, match="0..65535"):
        S.ViewerServer([glb], port=70000, three=three)
    with pytest.raises(PdeanimError, match="no such file"):
        S.ViewerServer([glb, tmp_path / "nope.glb"], three=three)
    first = S.ViewerServer([glb], three=three)
    try:
        with pytest.raises(PdeanimError, match=rf"cannot listen on 127\.0\.0\.1:{first.port}.*--port"):
            S.ViewerServer([glb], port=first.port, three=three)
    finally:
        first.server_close()


def test_find_three_explains_how_to_install(tmp_path, monkeypatch):
    monkeypatch.delenv("PDEANIM_THREE", raising=False)
    monkeypatch.setattr(S, "_REPO_ROOT", tmp_path / "checkout")
    monkeypatch.chdir(tmp_path)
    with pytest.raises(PdeanimError, match=r"three\.js was not found.*npm install three.*PDEANIM_THREE"):
        S.find_three()
    with pytest.raises(PdeanimError, match=r"not a three\.js package.*npm install"):
        S.find_three(tmp_path)
    monkeypatch.setenv("PDEANIM_THREE", str(tmp_path / "elsewhere"))
    with pytest.raises(PdeanimError, match=r"PDEANIM_THREE = .*not a three\.js package"):
        S.find_three()
    monkeypatch.delenv("PDEANIM_THREE")
    old = _fake_three(tmp_path / "old", version="0.120.0")
    with pytest.raises(PdeanimError, match=r"0\.120\.0 is too old.*>= 0\.160"):
        S.find_three(old)
    # found from the current folder (a user's own `npm install three`), and through PDEANIM_THREE
    here = _fake_three(tmp_path / "project")
    monkeypatch.chdir(tmp_path / "project")
    assert S.find_three() == here.resolve()
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("PDEANIM_THREE", str(here))
    assert S.find_three() == here.resolve()


# --------------------------------------------------------------------------- the command


def _cli(*args, env=None, timeout=60):
    return subprocess.run([sys.executable, "-m", "pdeanim.cli", *args], capture_output=True, text=True,
                          timeout=timeout, env=env, cwd=ROOT)


def test_view_cli_errors(tmp_path):
    r = _cli("view", str(tmp_path / "missing.glb"), "--no-browser")
    assert r.returncode == 2 and "missing.glb: no such file" in r.stderr and "Traceback" not in r.stderr
    r = _cli("view", "x.glb", "--port", "http")
    assert r.returncode == 2 and "port number" in r.stderr
    r = _cli("view", "--help")
    assert r.returncode == 0 and "--no-browser" in r.stdout and "127.0.0.1" in r.stdout


def test_view_cli_serves_until_stopped(tmp_path):
    glb = write_morph_glb(tmp_path / "fish.glb", _tiny_animation())
    three = _fake_three(tmp_path / "js")
    env = dict(os.environ, PDEANIM_THREE=str(three), CI="1")
    proc = subprocess.Popen([sys.executable, "-m", "pdeanim.cli", "view", str(glb)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, cwd=ROOT)
    watchdog = threading.Timer(60, proc.kill)  # bounded even if the server never prints
    watchdog.start()
    try:
        line = proc.stdout.readline()  # blocks until the server prints its address
        assert line.startswith("pdeanim view: serving 1 file at http://127.0.0.1:")
        port = int(line.split("http://127.0.0.1:")[1].split("/")[0])
        lines = [proc.stdout.readline(), proc.stdout.readline()]
        assert lines[0].strip().endswith("files/0.glb  <- fish.glb")
        assert "not opening a browser ($CI is set" in lines[1]
        conn = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
        conn.request("GET", "/files/0.glb")
        resp = conn.getresponse()
        assert resp.status == 200 and resp.read() == glb.read_bytes()
        conn.close()
        # SIGTERM (SIGINT may be ignored in a background CI job, and so in its children)
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=20)
        assert proc.returncode == 0 and "stopped" in out, err
    finally:
        watchdog.cancel()
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)


def test_view_run_never_opens_a_browser_in_ci(tmp_path, monkeypatch, capsys):
    import webbrowser

    from pdeanim.cli import main, view

    glb = write_morph_glb(tmp_path / "fish.glb", _tiny_animation())
    monkeypatch.setenv("PDEANIM_THREE", str(_fake_three(tmp_path / "js")))
    opened = []
    monkeypatch.setattr(webbrowser, "open", lambda url, *a, **k: opened.append(url) or True)

    def interrupted(self, poll_interval=0.5):
        raise KeyboardInterrupt

    monkeypatch.setattr(S.ViewerServer, "serve_forever", interrupted)
    for var in view._CI_VARS:  # the CI this test itself runs under sets some of these
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setenv("GITHUB_ACTIONS", "true")
    assert main(["view", str(glb)]) == 0
    assert opened == [] and "not opening a browser ($GITHUB_ACTIONS" in capsys.readouterr().out
    # with a display and no CI the browser is opened on the printed address
    for var in view._CI_VARS:
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setenv("DISPLAY", ":0")
    assert main(["view", str(glb)]) == 0
    out = capsys.readouterr().out
    assert len(opened) == 1 and opened[0].startswith("http://127.0.0.1:") and opened[0] in out
    # --no-browser wins
    assert main(["view", str(glb), "--no-browser"]) == 0
    assert len(opened) == 1
    monkeypatch.delenv("DISPLAY")
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    if sys.platform.startswith("linux"):
        assert main(["view", str(glb)]) == 0
        assert len(opened) == 1 and "no $DISPLAY" in capsys.readouterr().out


def test_help_stays_fast():
    # `pdeanim view` must not import numpy or the viewer until it runs
    code = ("import sys; from pdeanim.cli import build_parser; build_parser(); "
            "print(sorted(m for m in ('numpy', 'pdeanim.viewer.server', 'http.server') if m in sys.modules))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    assert "pdeanim.viewer.server" not in r.stdout and "http.server" not in r.stdout
