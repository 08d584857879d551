"""A local, loopback-only web server for the pdeanim viewer.

``pdeanim view FILE.glb ...`` starts :class:`ViewerServer`: a stdlib
:class:`http.server.ThreadingHTTPServer` bound to ``127.0.0.1`` that serves

* the viewer's own page and scripts (``/``, ``/viewer.js``, ``/style.css``, from
  ``pdeanim/viewer/static``),
* three.js from a local ``node_modules/three`` (``/three/build/...`` and
  ``/three/examples/jsm/...``; no CDN, see :func:`find_three`),
* the files it was given, and only those, under opaque URLs ``/files/0.glb``,
  ``/files/1.glb``, ... with a manifest at ``/files.json``.

Every other request gets 404: URLs are matched *undecoded* against a fixed table,
so ``../``, ``%2e%2e``, double encoding, backslashes and absolute paths never
reach the file system; the three.js subtree is matched component by component
and its real path (symlinks resolved) must stay inside the three package. A
request whose ``Host`` header is not this server's loopback address gets 403
(DNS-rebinding guard). The page's Content-Security-Policy only allows requests
to the server itself, so nothing the viewer does leaves the machine.

Where three.js comes from
-------------------------
pdeanim does not vendor three.js (24 MB) into the Python package. At start-up
:func:`find_three` looks, in order, at ``$PDEANIM_THREE`` (a folder holding
three's ``package.json``), ``node_modules/three`` in the pdeanim source checkout,
and ``node_modules/three`` in the current folder and its parents. When none is
found, :class:`~pdeanim.errors.PdeanimError` says how to get it
(``npm install three``).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import struct
import sys
import threading
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

from ..errors import PdeanimError

__all__ = ["ViewerServer", "find_three", "check_model_file", "STATIC_DIR", "THREE_MIN_VERSION"]

STATIC_DIR = Path(__file__).resolve().parent / "static"
_REPO_ROOT = Path(__file__).resolve().parents[3]  # src/pdeanim/viewer/server.py -> checkout root

#: Oldest three.js release the viewer is written for (Mesh.getVertexPosition, three.core.js split).
THREE_MIN_VERSION = (0, 160)

_CONTENT_TYPES = {
    ".html": "text/html; charset=utf-8",
    ".js": "text/javascript; charset=utf-8",
    ".mjs": "text/javascript; charset=utf-8",
    ".css": "text/css; charset=utf-8",
    ".json": "application/json",
    ".glb": "model/gltf-binary",
    ".gltf": "model/gltf+json",
    ".png": "image/png",
    ".svg": "image/svg+xml",
}
_SAFE_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.\-]*\Z")
# the parts of the three package a page may load: ES modules only
_THREE_SUBTREES = (("build",), ("examples", "jsm"))
_THREE_HELP = (
    "the viewer loads three.js from a local node_modules folder (never from a CDN). "
    "In the pdeanim source checkout run `npm install` (or `make node`); anywhere else run "
    "`npm install three` in the current folder, or set PDEANIM_THREE to a folder that holds "
    "three's package.json"
)


# --------------------------------------------------------------------------- three.js

def _three_version(root: Path) -> tuple[int, ...] | None:
    try:
        info = json.loads((root / "package.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(info, dict) or info.get("name") != "three":
        return None
    parts = re.findall(r"\d+", str(info.get("version", "")))
    return tuple(int(p) for p in parts[:3]) if parts else None


def _three_ok(root: Path) -> bool:
    return (_three_version(root) is not None
            and (root / "build" / "three.module.js").is_file()
            and (root / "examples" / "jsm" / "loaders" / "GLTFLoader.js").is_file())


def find_three(explicit=None) -> Path:
    """Locate the three.js npm package the viewer serves.

    Parameters
    ----------
    explicit : str or Path, optional
        A folder holding three's ``package.json`` (overrides the search).

    Returns
    -------
    Path
        The package folder (resolved), with ``build/three.module.js`` and
        ``examples/jsm/loaders/GLTFLoader.js`` in it.

    Raises
    ------
    PdeanimError
        When three.js cannot be found, is broken, or is older than
        :data:`THREE_MIN_VERSION`; the message says how to install it.
    """
    if explicit is not None:
        candidates = [("the given folder", Path(explicit))]
    elif os.environ.get("PDEANIM_THREE"):
        candidates = [("PDEANIM_THREE", Path(os.environ["PDEANIM_THREE"]))]
    else:
        candidates = [("the pdeanim checkout", _REPO_ROOT / "node_modules" / "three")]
        here = Path.cwd().resolve()
        for folder in (here, *here.parents):
            candidates.append(("the current folder", folder / "node_modules" / "three"))
    for origin, root in candidates:
        if _three_ok(root):
            version = _three_version(root)
            if version[:2] < THREE_MIN_VERSION:
                need = ".".join(map(str, THREE_MIN_VERSION))
                have = ".".join(map(str, version))
                raise PdeanimError(f"{root}: three.js {have} is too old for the viewer (needs >= {need}); "
                                   "run `npm install three@latest` there")
            return root.resolve()
        if explicit is not None or origin == "PDEANIM_THREE":
            raise PdeanimError(f"{origin} = {root}: not a three.js package (no package.json named 'three' "
                               "with build/three.module.js and examples/jsm/loaders/GLTFLoader.js); "
                               + _THREE_HELP)
    raise PdeanimError("three.js was not found: " + _THREE_HELP)


# --------------------------------------------------------------------------- model files

def check_model_file(path) -> tuple[Path, str]:
    """Check that ``path`` is a glTF file the viewer can show on its own.

    Returns
    -------
    (Path, str)
        The absolute path and its extension (``".glb"`` or ``".gltf"``).

    Raises
    ------
    PdeanimError
        Missing or unreadable file, a ``.glb`` without the ``glTF`` magic, or a ``.gltf``
        whose buffers or images are separate files (the viewer serves only the files it
        is given; convert to ``.glb``).
    """
    p = Path(path)
    ext = p.suffix.lower()
    if ext not in (".glb", ".gltf"):
        raise PdeanimError(f"{path}: the viewer shows glTF files (.glb, or .gltf with embedded buffers), "
                           f"not {ext or 'files without an extension'!r}")
    if not p.is_file():
        raise PdeanimError(f"{path}: no such file")
    try:
        with open(p, "rb") as fh:
            head = fh.read(12)
            if ext == ".gltf":
                fh.seek(0)
                text = fh.read()
    except OSError as exc:
        raise PdeanimError(f"{path}: cannot read ({exc.strerror})") from None
    if ext == ".glb":
        if len(head) < 12 or head[:4] != b"glTF":
            raise PdeanimError(f"{path}: not a glTF binary (the first 4 bytes are {head[:4]!r}, expected b'glTF')")
        version = struct.unpack("<I", head[4:8])[0]
        if version != 2:
            raise PdeanimError(f"{path}: glTF binary version {version}; the viewer reads glTF 2.0")
    else:
        try:
            gltf = json.loads(text.decode("utf-8"))
        except (UnicodeDecodeError, ValueError) as exc:
            raise PdeanimError(f"{path}: not glTF JSON ({exc})") from None
        for kind in ("buffers", "images"):
            for i, item in enumerate(gltf.get(kind) or []):
                uri = item.get("uri") if isinstance(item, dict) else None
                if uri is not None and not str(uri).startswith("data:"):
                    raise PdeanimError(f"{path}: {kind}[{i}].uri = {uri!r} is a separate file; the viewer serves "
                                       "only the files it is given: write a .glb instead "
                                       "(or embed the data as a data: URI)")
    return p.resolve(), ext


# --------------------------------------------------------------------------- server

def _import_map_hash(html: str) -> str:
    """CSP source for the page's inline import map (sha256 of its exact text)."""
    m = re.search(r'<script type="importmap">(.*?)</script>', html, re.S)
    if not m:
        raise RuntimeError(f"{STATIC_DIR / 'index.html'}: no <script type=\"importmap\"> found")
    digest = hashlib.sha256(m.group(1).encode("utf-8")).digest()
    import base64

    return "'sha256-" + base64.b64encode(digest).decode("ascii") + "'"


class _Handler(BaseHTTPRequestHandler):
    server_version = "pdeanim-view"
    sys_version = ""
    protocol_version = "HTTP/1.1"

    # quiet by default; the CLI's --verbose turns the access log on
    def log_message(self, fmt, *args):  # noqa: D401 - stdlib signature
        if self.server.verbose:
            super().log_message(fmt, *args)

    def _host_ok(self) -> bool:
        host = (self.headers.get("Host") or "").strip().lower()
        return host in self.server.allowed_hosts

    def _not_found(self):
        self.send_error(HTTPStatus.NOT_FOUND, "Not Found")

    def _resolve(self):
        """(file path, content type) for the request, or None (-> 404)."""
        raw = self.path
        # the request target is matched as sent: no decoding, no normalisation
        if not raw.startswith("/") or raw.startswith("//"):
            return None
        path = raw.split("?", 1)[0].split("#", 1)[0]
        if "%" in path or "\\" in path or "\x00" in path:
            return None
        hit = self.server.routes.get(path)
        if hit is not None:
            return hit
        if path.startswith("/three/"):
            return self.server.three_file(path[len("/three/"):])
        return None

    def _serve(self, head_only: bool):
        if not self._host_ok():
            self.send_error(HTTPStatus.FORBIDDEN, "Forbidden: unexpected Host header")
            return
        hit = self._resolve()
        if hit is None:
            self._not_found()
            return
        file_path, ctype = hit
        try:
            if isinstance(file_path, bytes):
                data, size, fh = file_path, len(file_path), None
            else:
                fh = open(file_path, "rb")
                size = os.fstat(fh.fileno()).st_size
        except OSError:
            self._not_found()
            return
        try:
            self.send_response(HTTPStatus.OK)
            self.send_header("Content-Type", ctype)
            self.send_header("Content-Length", str(size))
            self.send_header("Cache-Control", "no-store")
            self.send_header("X-Content-Type-Options", "nosniff")
            self.send_header("Referrer-Policy", "no-referrer")
            self.send_header("Cross-Origin-Resource-Policy", "same-origin")
            if ctype.startswith("text/html"):
                self.send_header("Content-Security-Policy", self.server.csp)
            self.end_headers()
            if head_only:
                return
            if fh is None:
                self.wfile.write(data)
            else:
                shutil.copyfileobj(fh, self.wfile, 1 << 20)
        except (BrokenPipeError, ConnectionResetError):
            pass
        finally:
            if fh is not None:
                fh.close()

    def do_GET(self):  # noqa: N802 - stdlib name
        self._serve(head_only=False)

    def do_HEAD(self):  # noqa: N802
        self._serve(head_only=True)

    def _refuse(self):
        self.send_error(HTTPStatus.METHOD_NOT_ALLOWED, "Only GET and HEAD")

    do_POST = do_PUT = do_DELETE = do_PATCH = do_OPTIONS = _refuse


class ViewerServer(ThreadingHTTPServer):
    """The viewer's HTTP server (loopback only).

    Parameters
    ----------
    files : sequence of str or Path
        The ``.glb`` (or self-contained ``.gltf``) files to show, side by side in
        this order; checked with :func:`check_model_file`.
    port : int
        TCP port on 127.0.0.1; 0 (the default) picks a free one.
    three : str or Path, optional
        The three.js package folder (default: :func:`find_three`).
    verbose : bool
        Log every request on stderr.

    Attributes
    ----------
    url : str
        ``http://127.0.0.1:PORT/``.
    files : list of Path
        The files served, ``/files/{i}{ext}`` for ``files[i]``.

    Examples
    --------
    >>> srv = ViewerServer(["fish.glb"])          # doctest: +SKIP
    >>> srv.start_background(); print(srv.url)    # doctest: +SKIP
    >>> srv.shutdown(); srv.server_close()        # doctest: +SKIP
    """

    daemon_threads = True
    # POSIX SO_REUSEADDR only lets a restarted viewer take its port back from TIME_WAIT (two
    # listeners still cannot share it); on Windows it would allow port stealing, so not there
    allow_reuse_address = not sys.platform.startswith("win")
    host = "127.0.0.1"

    def __init__(self, files, port: int = 0, three=None, verbose: bool = False):
        if not files:
            raise PdeanimError("give at least one .glb file to view")
        checked = [check_model_file(f) for f in files]
        if not isinstance(port, int) or not 0 <= port <= 65535:
            raise PdeanimError(f"--port must be 0..65535 (0 = any free port), got {port!r}")
        self.three_root = find_three(three)
        self.verbose = verbose
        self.files = [p for p, _ in checked]
        self.names = [Path(str(f)).name for f in files]

        routes = {}
        for name in sorted(os.listdir(STATIC_DIR)):
            full = STATIC_DIR / name
            if _SAFE_NAME.match(name) and full.is_file() and not full.is_symlink():
                routes["/" + name] = (full, _CONTENT_TYPES.get(full.suffix.lower(), "application/octet-stream"))
        if "/index.html" not in routes or "/viewer.js" not in routes:
            raise RuntimeError(f"{STATIC_DIR}: the viewer's index.html or viewer.js is missing (broken install)")
        routes["/"] = routes["/index.html"]
        manifest = []
        for i, (p, ext) in enumerate(checked):
            url = f"/files/{i}{ext}"
            routes[url] = (p, _CONTENT_TYPES[ext])
            manifest.append({"url": url, "name": self.names[i], "bytes": p.stat().st_size})
        three_version = ".".join(map(str, _three_version(self.three_root)))
        routes["/files.json"] = (json.dumps({"files": manifest, "three": three_version}).encode("utf-8"),
                                 "application/json")
        self.routes = routes
        self.csp = ("default-src 'none'; script-src 'self' " + _import_map_hash(routes["/index.html"][0].read_text("utf-8"))
                    + "; style-src 'self'; img-src 'self' data: blob:; connect-src 'self' data: blob:; "
                    "font-src 'self'; worker-src 'self' blob:; base-uri 'none'; form-action 'none'; "
                    "frame-ancestors 'none'")
        try:
            super().__init__((self.host, port), _Handler)
        except OSError as exc:
            if port:
                raise PdeanimError(f"cannot listen on 127.0.0.1:{port} ({exc.strerror}); choose another "
                                   "--port, or leave --port out to use a free one") from None
            raise
        self.port = self.server_address[1]
        self.allowed_hosts = {f"127.0.0.1:{self.port}", f"localhost:{self.port}"}
        self.url = f"http://127.0.0.1:{self.port}/"
        self._thread = None

    def three_file(self, rel: str):
        """(path, content type) of a three.js module at ``/three/<rel>``, or None."""
        parts = rel.split("/")
        if not any(tuple(parts[:len(s)]) == s and len(parts) > len(s) for s in _THREE_SUBTREES):
            return None
        if not all(_SAFE_NAME.match(p) and ".." not in p for p in parts):
            return None
        if not parts[-1].endswith(".js"):
            return None
        candidate = self.three_root.joinpath(*parts)
        try:
            real = candidate.resolve(strict=True)
        except (OSError, RuntimeError):
            return None
        # symlinks are followed only when they stay inside the three package
        if not real.is_relative_to(self.three_root) or not real.is_file():
            return None
        return real, _CONTENT_TYPES[".js"]

    def start_background(self) -> threading.Thread:
        """Serve from a daemon thread (for tests and embedding); stop with :meth:`shutdown`."""
        self._thread = threading.Thread(target=self.serve_forever, kwargs={"poll_interval": 0.1},
                                        name="pdeanim-view", daemon=True)
        self._thread.start()
        return self._thread

    def stop(self) -> None:
        """Stop a background server and close its socket."""
        if self._thread is not None:
            self.shutdown()
            self._thread.join(5)
            self._thread = None
        self.server_close()
