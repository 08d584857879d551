"""``pdeanim view FILE.glb [FILE2.glb ...]``: play .glb loops in a local web viewer.

Serves a three.js page on 127.0.0.1 (a free port unless ``--port``), prints its
address and opens the default browser when there is one. Several files play side
by side in sync (e.g. the PDE body next to the mesh it drives, the paper's Fig. 9).
three.js comes from a local ``node_modules`` (``npm install`` in the pdeanim
checkout, or ``npm install three`` in the current folder); nothing is fetched from
the internet.
"""

from __future__ import annotations

import os
import sys

_CI_VARS = ("CI", "GITHUB_ACTIONS", "GITLAB_CI", "BUILDKITE", "JENKINS_URL", "TF_BUILD")


def add_parser(sub, name, help_text):
    p = sub.add_parser(
        name, help=help_text,
        description="Play one or more .glb animations in a local web viewer (three.js, WebGL). "
                    "Several files play side by side in sync. Controls: space = play/pause, "
                    "arrows = step one frame, the slider scrubs, [ and ] change the speed, "
                    "w = wireframe, s = spine, 1-4 = camera. Page options: ?t=SECONDS shows a paused "
                    "still (deterministic), ?loop=once clamps at the closing key, ?hud=0 hides the "
                    "controls. Serves 127.0.0.1 only and only the files given; three.js comes from "
                    "a local node_modules (npm install three), never from a CDN. Ctrl-C stops it.")
    p.add_argument("files", nargs="+", metavar="FILE.glb",
                   help="glTF binaries to show (.glb, or .gltf with embedded buffers)")
    p.add_argument("--port", type=_port, default=0,
                   help="TCP port on 127.0.0.1 (default: any free port)")
    p.add_argument("--no-browser", action="store_true",
                   help="only print the address; do not open a browser")
    p.add_argument("--verbose", action="store_true", help="log every request on stderr")
    return p


def _port(text: str) -> int:
    import argparse

    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a port number 1..65535 (or 0 for any free one), got {text!r}") from None
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"expected a port number 1..65535 (or 0 for any free one), got {text!r}")
    return value


def _browser_reason() -> str | None:
    """Why no browser should be opened here, or None when one may be."""
    for var in _CI_VARS:
        if os.environ.get(var):
            return f"${var} is set (CI)"
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        # without a display, webbrowser would fall back to a text browser in this terminal
        return "no $DISPLAY"
    return None


def run(args) -> int:
    from pdeanim.viewer.server import ViewerServer

    server = ViewerServer(args.files, port=args.port, verbose=args.verbose)
    n = len(server.files)
    print(f"pdeanim view: serving {n} file{'s' if n != 1 else ''} at {server.url}  (Ctrl-C to stop)", flush=True)
    for i, name in enumerate(server.names):
        print(f"  {server.url}files/{i}{server.files[i].suffix.lower()}  <- {name}", flush=True)
    if not args.no_browser:
        reason = _browser_reason()
        if reason is None:
            import webbrowser

            try:
                opened = webbrowser.open(server.url)
            except webbrowser.Error:
                opened = False
            if not opened:
                print("pdeanim view: no browser found; open the address above yourself", flush=True)
        else:
            print(f"pdeanim view: not opening a browser ({reason}); open the address above yourself", flush=True)
    import signal

    def _terminate(signum, frame):  # `kill PID` stops it as cleanly as Ctrl-C
        raise KeyboardInterrupt

    try:
        previous = signal.signal(signal.SIGTERM, _terminate)
    except ValueError:  # not the main thread (embedded use): leave signals alone
        previous = None
    try:
        server.serve_forever(poll_interval=0.2)
    except KeyboardInterrupt:
        print("\npdeanim view: stopped", flush=True)
    finally:
        server.server_close()
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
    return 0
