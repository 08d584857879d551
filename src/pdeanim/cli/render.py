"""``pdeanim render IN -o preview.{mp4,gif,png}``: a preview of an animation.

IN is a pdeanim ``.npz`` (``pdeanim swim/walk ... -o x.npz``) or a ``.glb``
(read with :func:`pdeanim.io.gltf.load_glb_animation`, dropping the closing key). ``.mp4`` and
``.gif`` hold the F stored frames and loop seamlessly; ``.png`` is a filmstrip
of frames 1, 6, 12, 18, 24 of a 24-frame cycle (the paper's Figs. 13-15; the same
phases for other frame counts).
"""

from __future__ import annotations

import argparse

from ._common import add_force, positive_int

VIEWS = ("side", "top", "three_quarter")
BACKENDS = ("numpy", "vtk")
OUTPUTS = (".mp4", ".gif", ".png")
INPUTS = (".npz", ".glb")


def _frame_list(text: str) -> tuple[int, ...]:
    try:
        values = tuple(int(x) for x in text.replace(" ", "").split(",") if x)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected frame numbers like 1,6,12,18,24, got {text!r}") from None
    if not values or min(values) < 0:
        raise argparse.ArgumentTypeError(f"expected frame numbers >= 0 like 1,6,12,18,24, got {text!r}")
    return values


def add_parser(sub, name, help_text):
    p = sub.add_parser(
        name, help=help_text,
        description="Render a pdeanim animation (.npz, or .glb) to a seamless looping .mp4 or .gif, "
                    "or a .png filmstrip of selected frames. The camera frames the whole cycle and stays still.")
    p.add_argument("input", metavar="IN", help="animation file: .npz written by pdeanim, or .glb")
    p.add_argument("-o", "--output", required=True, metavar="OUT",
                   help="preview file: .mp4 (H.264), .gif (looping) or .png (filmstrip)")
    p.add_argument("--width", type=positive_int, default=640,
                   help="frame width in pixels (default 640; filmstrip panels at most 400)")
    p.add_argument("--height", type=positive_int, default=480,
                   help="frame height in pixels (default 480; filmstrip panels at most 300)")
    p.add_argument("--view", default="three_quarter", choices=VIEWS,
                   help="camera direction (default three_quarter; top shows a fish's lateral undulation)")
    p.add_argument("--backend", default="numpy", choices=BACKENDS,
                   help="numpy software rasteriser (default) or pyvista/VTK (needs pyvista)")
    p.add_argument("--fps", type=float, default=None, help="playback rate (default: the animation's own)")
    p.add_argument("--supersample", type=positive_int, default=1,
                   help="anti-aliasing factor (2 = 4 samples per pixel; slower)")
    p.add_argument("--frames", type=_frame_list, default=None,
                   help="filmstrip frame numbers for .png; frame k is the pose at t = kT/F, so frame F is the "
                        "closing frame (= frame 0). Default: the paper's 1,6,12,18,24 for a 24-frame cycle, "
                        "the same phases scaled to F frames otherwise (48 frames: 2,12,24,36,48)")
    p.add_argument("--no-spine", action="store_true", help="do not draw the spine in red")
    p.add_argument("--quiet", action="store_true", help="no progress line")
    add_force(p)
    return p


def _load(path):
    from pathlib import Path

    import numpy as np

    from pdeanim.animation import Animation
    from pdeanim.errors import PdeanimError

    ext = Path(path).suffix.lower()
    if ext == ".npz":
        from pdeanim.io.npz import load_animation

        return load_animation(path)
    if ext == ".glb":
        if not Path(path).exists():
            raise PdeanimError(f"{path}: no such file")
        import importlib

        try:
            gltf = importlib.import_module("pdeanim.io.gltf")
        except ImportError:
            gltf = None
        if hasattr(gltf, "load_glb_animation"):
            return gltf.load_glb_animation(path)  # an Animation without the closing key
        if not hasattr(gltf, "read_glb_animation"):
            raise PdeanimError(f"{path}: reading .glb needs pdeanim.io.gltf.read_glb_animation, which this "
                               "installation does not have; render the .npz written alongside it instead")
        result = gltf.read_glb_animation(path)
        if isinstance(result, Animation):
            return result
        frames, faces, times = result[:3]
        frames = np.asarray(frames, float)
        if len(frames) > 1 and np.allclose(frames[-1], frames[0], atol=1e-5 * max(np.abs(frames).max(), 1e-12)):
            frames = frames[:-1]  # the closing key at t = T repeats frame 0: a seamless loop stores F frames
        fps = 1.0 / float(np.diff(times)[0]) if len(times) > 1 else 24.0
        return Animation(frames, faces, fps, None, {}, Path(path).stem)
    raise PdeanimError(f"{path}: unknown input extension {ext or '(none)'!r}; valid: {', '.join(INPUTS)}")


def run(args) -> int:
    from pathlib import Path

    from pdeanim.errors import PdeanimError

    out = Path(args.output)
    if out.suffix.lower() not in OUTPUTS:
        raise PdeanimError(f"{out}: unknown output extension {out.suffix or '(none)'!r}; "
                           f"valid: {', '.join(OUTPUTS)}")
    if out.exists() and not args.force:
        raise PdeanimError(f"{out}: already exists; pass --force to overwrite it")
    if args.fps is not None and not (args.fps > 0 and args.fps < float("inf")):
        raise PdeanimError(f"--fps must be a positive number, got {args.fps}")
    anim = _load(args.input)

    from pdeanim.render.video import render_animation

    if out.suffix.lower() == ".png":
        from pdeanim.render.plots import filmstrip

        frames = args.frames
        if frames is None:  # the paper's frames of its 24-frame cycle, at the same phases of this one
            from ..render.plots import paper_frames

            frames = paper_frames(anim.n_frames)
            frames = tuple(dict.fromkeys(frames))  # short cycles: no repeats
        filmstrip(anim, out, frames=frames, view=args.view, force=args.force, backend=args.backend,
                  spine=not args.no_spine, width=min(args.width, 400), height=min(args.height, 300),
                  supersample=max(args.supersample, 2))
        print(f"wrote {out} (filmstrip of frames {', '.join(map(str, frames))} of {anim.n_frames})")
        return 0
    render_animation(anim, out, force=args.force, width=args.width, height=args.height, view=args.view,
                     backend=args.backend, spine=not args.no_spine, fps=args.fps, supersample=args.supersample,
                     quiet=args.quiet)
    print(f"wrote {out} ({anim.n_frames} frames, {args.width}x{args.height}, "
          f"{anim.fps if args.fps is None else args.fps:g} fps, loops seamlessly)")
    return 0
