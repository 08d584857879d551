"""``pdeanim swim``: a seamless swimming cycle for a built-in fish, exported by extension.

Examples::

    pdeanim swim --species eel -o eel.glb
    pdeanim swim --model paper --species dolphin -o dolphin.glb
    pdeanim swim --species trout --frames 48 --report -o trout.npz
    pdeanim swim --species shark --tail-amplitude 0.1 --wavelength 0.9 -o shark.pc2

The output format follows OUT's extension: .glb/.gltf (morph-target loop, closing
key at T), .pc2/.mdd (+ the frame-0 .obj beside it), .usda/.usdc (needs the USD
extra), .npz (raw frames, the spine per frame, every parameter and the metrics),
or a folder (OBJ sequence).
"""

from __future__ import annotations

import argparse
import sys

from ._common import Choice, add_force, grid, positive_float, positive_int

SPECIES = ("eel", "trout", "tropical", "shark", "dolphin")
MODELS = ("travelling", "paper")
LOOPS = ("round", "extend", "error")
DEFAULT_SPECIES = "trout"


def _fraction(text):
    value = positive_float(text)
    if value >= 0.5:
        raise argparse.ArgumentTypeError(f"expected a fraction of the body length below 0.5, got {text!r}")
    return value


def add_parser(sub, name, help_text):
    p = sub.add_parser(
        name, help=help_text,
        description="Swim a built-in PDE fish through one seamless cycle: the spine is moved analytically "
                    "(no PDE re-solve for the body), the fins are re-solved every frame, and the frames are "
                    "written by OUT's extension (.glb, .gltf, .pc2, .mdd, .usda, .usdc, .npz, or a folder "
                    "for an OBJ sequence).",
        epilog="Models: 'travelling' (default) is a head-to-tail wave A(x) sin(2π(f t - x/λ)) with published "
               "envelopes; 'paper' is the paper's Eq. 11 with its Table 1 row for the species, a standing wave, "
               "with u = 2π along the PDE spine and Ω in units of spine_length/2π. "
               "Lengths are fractions of the body length L (model units, L = 1; --length scales the export).")
    p.add_argument("-o", "--output", required=True, metavar="OUT", help="output file (format from its extension)")
    p.add_argument("--species", type=Choice("species", SPECIES, "species"), default=DEFAULT_SPECIES,
                   help=f"built-in fish: {', '.join(SPECIES)} (default {DEFAULT_SPECIES})")
    p.add_argument("--model", type=Choice("model", MODELS), default="travelling",
                   help="travelling (default) or paper (Eq. 11 with Table 1)")
    p.add_argument("--mesh", metavar="FISH.obj", default=None,
                   help="swim your own fish mesh (fit a PDE body to it, swim, carry the motion back)")
    p.add_argument("--mesh-is-rest", action="store_true",
                   help="with --mesh: treat the mesh as the unbent rest pose (frame 0 is then the mesh plus the "
                        "wave at t = 0); default: frame 0 is the input mesh exactly, the motion taken relative to "
                        "frame 0 (the wave's harmonics are the same either way)")
    p.add_argument("--frames", type=positive_int, default=24, help="frames per loop (default 24, as in the paper)")
    p.add_argument("--fps", type=positive_float, default=24.0, help="frames per second (default 24); T = frames/fps")
    p.add_argument("--grid", type=grid, default=(41, 41), metavar="NUxNV",
                   help="grid per patch, NU x NV counting the seam column (default 41x41)")
    p.add_argument("--loop", type=Choice("loop policy", LOOPS, "policies"), default="round",
                   help="when a frequency makes no whole number of cycles in T: round it to the nearest that does "
                        "(default), extend the loop, or error")
    p.add_argument("--length", type=positive_float, default=None, metavar="METRES",
                   help="scale the export so the body is this long (metres); default: model units (L = 1)")
    g = p.add_argument_group("travelling-wave parameters (default: the species' preset)")
    g.add_argument("--tail-amplitude", type=_fraction, default=None, metavar="A",
                   help="half amplitude at the tail tip, fraction of L")
    g.add_argument("--wavelength", type=positive_float, default=None, metavar="LAMBDA", help="body wavelength / L")
    g.add_argument("--frequency", type=positive_float, default=None, metavar="HZ",
                   help="tail-beat frequency f (travelling) or ω (paper), Hz")
    g.add_argument("--envelope", default=None, metavar="NAME",
                   help="amplitude envelope: linear, quadratic, videler-hess, exponential, thunniform, uniform")
    g.add_argument("--slip", type=positive_float, default=None, help="U / (f λ), sets the swimming speed")
    g.add_argument("--phase", type=float, default=0.0, help="temporal phase offset (radians)")
    c = p.add_argument_group("corrections beyond the paper (default: on for travelling, off for paper; recoil off)")
    c.add_argument("--inextensible", action=argparse.BooleanOptionalAction, default=None,
                   help="keep the midline's arc length")
    c.add_argument("--rotate", action=argparse.BooleanOptionalAction, default=None,
                   help="turn cross-sections with the spine's tangent (off: the paper's X - A0 added back as is)")
    c.add_argument("--recoil", action=argparse.BooleanOptionalAction, default=None,
                   help="hold the centre of mass and cancel the angular momentum (the head yaws)")
    c.add_argument("--preserve-volume", action=argparse.BooleanOptionalAction, default=None,
                   help="hold the enclosed volume (the paper's future work)")
    c.add_argument("--forward", action="store_true",
                   help="swim forward along +Z at U = slip f λ (the loop then repeats in shape, not in place)")
    o = p.add_argument_group("reports and pictures")
    o.add_argument("--report", action="store_true", help="print the cycle's metrics")
    o.add_argument("--plot", metavar="SPINE.png", default=None, help="also plot the spine over one cycle (Fig. 7)")
    o.add_argument("--filmstrip", metavar="STRIP.png", default=None,
                   help="also render frames 1, 6, 12, 18, 24 side by side (Figs. 13-15)")
    o.add_argument("--quiet", action="store_true", help="print nothing but errors (and --report)")
    add_force(p)
    return p


def _options(args):
    from ..motion.swim import ENVELOPES, SwimOptions
    from ..errors import PdeanimError

    overrides = {}
    if args.model == "travelling":
        if args.envelope is not None and args.envelope not in ENVELOPES:
            raise PdeanimError(f"--envelope {args.envelope!r} is unknown; valid envelopes: {', '.join(ENVELOPES)}")
        overrides = {"tail_amplitude": args.tail_amplitude, "wavelength": args.wavelength,
                     "frequency": args.frequency, "envelope": args.envelope, "slip": args.slip}
    else:
        given = [n for n, v in (("--tail-amplitude", args.tail_amplitude), ("--wavelength", args.wavelength),
                                ("--envelope", args.envelope), ("--slip", args.slip)) if v is not None]
        if given:
            raise PdeanimError(f"{', '.join(given)} apply to the travelling model only; the paper model uses "
                               f"Table 1 (only --frequency, which sets ω, can change it)")
        overrides = {"omega": args.frequency}
    overrides = {k: v for k, v in overrides.items() if v is not None}
    return SwimOptions(model=args.model, frames=args.frames, fps=args.fps, grid=tuple(args.grid), loop=args.loop,
                       inextensible=args.inextensible, rotate=args.rotate, recoil=args.recoil,
                       preserve_volume=args.preserve_volume, forward=args.forward, phase=args.phase,
                       overrides=overrides)


def _mesh_swim(args, options):
    """--mesh: fit + swim + transfer, writing the user's mesh with its own vertices and faces."""
    import time
    from pathlib import Path

    from ..errors import PdeanimError
    from ..io import write_animation

    if not Path(args.mesh).exists():
        raise PdeanimError(f"--mesh {args.mesh}: no such file")
    try:
        from ..motion.swim import swim_mesh
    except ImportError as exc:  # pragma: no cover - every release has extract and transfer
        raise PdeanimError(f"--mesh {args.mesh}: swimming your own mesh needs pdeanim.extract and "
                           f"pdeanim.transfer ({exc})") from None
    t0 = time.perf_counter()
    if not args.quiet:
        print(f"pdeanim swim: fitting a PDE body to {args.mesh}, then {args.species} ({args.model}) ...",
              file=sys.stderr)
    anim = swim_mesh(args.mesh, args.species, options, progress=not args.quiet, frame0_is_mesh=not args.mesh_is_rest)
    note = anim.metadata.get("loop_note")
    if note:
        print(f"pdeanim swim: note: {note}", file=sys.stderr)
    anim.metadata = _clean(anim.metadata)
    if args.length:
        # the mesh keeps its own units; --length rescales them so the fitted body is that long
        factor = args.length / float(anim.fit.report.get("length", 1.0) or 1.0) if isinstance(anim.fit.report, dict) else 1.0
        rig, fit = anim.rig, anim.fit
        anim = anim.scaled(factor)
        anim.rig, anim.fit = rig, fit
        anim.metadata["units"] = "m (the mesh scaled so the fitted body is --length long; its own axes)"
        anim.metadata["body_length_m"] = args.length
    written = write_animation(args.output, anim, force=args.force, protect=(args.mesh,))
    written += _figures(args, anim, anim.rig.plane, what=f" motion on {Path(args.mesh).name}")
    m = anim.metadata["metrics"]
    if args.report:
        from ..metrics.swim import format_report

        print(format_report(m))
    if not args.quiet:
        fv = m.get("from_vertices", {})
        print(f"pdeanim swim: {anim.n_frames} frames x {anim.n_vertices} vertices (the input's own), seam error "
              f"{m['seam_error']:.1e} L, travelling index {fv.get('travelling_index', float('nan')):.2f} on the mesh "
              f"({time.perf_counter() - t0:.1f} s)", file=sys.stderr)
        for path in written:
            print(f"  wrote {path}", file=sys.stderr)
    return 0


def _figures(args, anim, plane, what=""):
    """The --plot (spine over a cycle, Fig. 7) and --filmstrip (Figs. 13-15) pictures; returns their paths."""
    written = []
    if args.plot:
        if anim.spine is None:
            from ..errors import PdeanimError

            raise PdeanimError("--plot needs the spine, which this animation does not carry")
        from ..render import plot_spine_cycle

        plot_spine_cycle(anim.spine, args.plot, axis_along=2, axis_lateral=0 if plane == "lateral" else 1,
                         force=args.force, title=f"{args.species}{what}: spine over one cycle ({args.model})")
        written.append(args.plot)
    if args.filmstrip:
        from ..render import filmstrip

        filmstrip(anim, args.filmstrip, view="top" if plane == "lateral" else "side", force=args.force,
                  title=f"{args.species}{what} ({args.model}) frames 1, 6, 12, 18, 24")
        written.append(args.filmstrip)
    return written


def _clean(obj):
    """JSON-safe copy: inf/NaN become None."""
    import math

    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def write_swim(animation, path, force=False):
    """Write a swim animation by extension; .npz also stores the rest grid and spine. Returns the paths."""
    from pathlib import Path

    from ..io import output_kind, write_animation

    rig = getattr(animation, "rig", None)
    if output_kind(path) == ".npz" and rig is not None:
        import numpy as np

        from ..io.npz import save_animation

        scale = animation.metadata.get("scale", 1.0)
        extra = {"rest_grid": rig.rest_body * scale, "rest_midline": rig.deformer.rest * scale,
                 "rest_midline_xi": rig.deformer.xi, "rest_vertices": rig.rest_vertices() * scale,
                 "part": rig.part, "part_names": np.array(rig.part_names), "times": animation.times}
        save_animation(path, animation, force=force, extra=extra)
        return [Path(path)]
    return write_animation(path, animation, force=force)


def run(args) -> int:
    import time

    from ..errors import PdeanimError
    from ..io import output_kind
    from ..metrics.swim import format_report
    from ..motion.swim import swim_cycle

    output_kind(args.output)  # an unknown extension fails before any work
    from ._common import precheck

    precheck(args.plot, args.force, (".png",), "--plot")
    precheck(args.filmstrip, args.force, (".png",), "--filmstrip")
    if args.frames < 3:
        raise PdeanimError(f"--frames {args.frames}: a cycle needs at least 3 frames to show its motion (24 by default)")
    options = _options(args)
    if args.mesh:
        return _mesh_swim(args, options)
    t0 = time.perf_counter()
    if not args.quiet:
        print(f"pdeanim swim: {args.species}, {args.model} model, {args.frames} frames at {args.fps:g} fps, "
              f"grid {args.grid[0]}x{args.grid[1]} ...", file=sys.stderr)
    anim = swim_cycle(args.species, options)
    note = anim.metadata.get("loop_note")
    if note:
        print(f"pdeanim swim: note: {note}", file=sys.stderr)
    anim.metadata = _clean(anim.metadata)
    rig = anim.rig
    if args.length:
        scaled = anim.scaled(args.length)
        scaled.metadata["units"] = "m"
        scaled.metadata["body_length_m"] = args.length
        scaled.rig = rig
        anim = scaled
    else:
        anim.metadata["units"] = "model"
    try:
        written = write_swim(anim, args.output, force=args.force)
    except PdeanimError:
        raise
    m = anim.metadata.get("metrics", {})
    written += _figures(args, anim, rig.plane)
    if args.report:
        print(format_report(m))
    if not args.quiet:
        print(f"pdeanim swim: {anim.n_frames} frames x {anim.n_vertices} vertices, loop T = {anim.duration:g} s, "
              f"seam error {m.get('seam_error', float('nan')):.1e} L, travelling index "
              f"{m.get('travelling_index', float('nan')):.2f} ({time.perf_counter() - t0:.1f} s)", file=sys.stderr)
        for path in written:
            print(f"  wrote {path}", file=sys.stderr)
    return 0


def demo_outputs(out, force=False):
    """For ``pdeanim demo``: swim the default species, write the .glb, a preview video and the spine plot.

    Returns the paths written.
    """
    from pathlib import Path

    from ..motion.swim import swim_cycle

    out = Path(out)
    anim = swim_cycle(DEFAULT_SPECIES)
    anim.metadata = _clean(anim.metadata)
    rig = anim.rig
    written = []
    glb = out / f"{DEFAULT_SPECIES}_swim.glb"
    written += write_swim(anim, glb, force=force)
    m = anim.metadata["metrics"]
    print(f"swim: {DEFAULT_SPECIES}, travelling wave, {anim.n_frames} frames, tail amplitude "
          f"{m['tail_amplitude']:.3f} L, wavelength {m['wavelength']:.2f} L, travelling index "
          f"{m['travelling_index']:.2f}, seam error {m['seam_error']:.1e} L")
    try:
        from ..render import plot_spine_cycle, render_animation

        video = out / f"{DEFAULT_SPECIES}_swim.mp4"
        try:
            render_animation(anim, video, force=force, view="top", width=480, height=360)
        except Exception as exc:  # noqa: BLE001 - no ffmpeg: fall back on a GIF
            print(f"(mp4 failed: {exc}; writing a GIF)")
            video = out / f"{DEFAULT_SPECIES}_swim.gif"
            render_animation(anim, video, force=force, view="top", width=480, height=360)
        written.append(video)
        plot = out / f"{DEFAULT_SPECIES}_spine_cycle.png"
        plot_spine_cycle(anim.spine, plot, axis_along=2, axis_lateral=0 if rig.plane == "lateral" else 1,
                         force=force, title=f"{DEFAULT_SPECIES}: spine over one cycle")
        written.append(plot)
    except ImportError as exc:  # pragma: no cover - the renderer is part of the package
        print(f"(skipping the swim preview: {exc})")
    return written
