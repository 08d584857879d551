"""``pdeanim transfer ANIMATION --to MESH -o OUT``: carry an animation onto a mesh."""

from __future__ import annotations

from ._common import add_force

DESCRIPTION = """\
Carry a pdeanim animation (.npz written by pdeanim swim/walk) onto another mesh.
The target is bound once, at rest, to the animation's rest pose (the straight
fish pdeanim swim stores in the .npz, else the first frame): 'closest' (default) takes the exact closest point on the triangulated source surface with
barycentric weights; 'nearest' is the paper's map to the nearest source grid
point. Every frame then adds the source's displacement at the bound points to
the target's vertices, so the output keeps the target's vertices (count and
order of the file's v lines) and faces, and frame 0 is the target mesh exactly.
An animation of a built-in species is in the model frame (+Y dorsal, body along -Z,
L = 1), so only the target is aligned, as pdeanim fit aligns it, whatever its axes.
The output format follows the suffix of -o (.glb, .pc2, .usda/.usdc, .npz, or a
folder for an OBJ sequence)."""

ALIGN = ("auto", "none", "principal")


def add_parser(sub, name, help_text):
    p = sub.add_parser(name, help=help_text, description=DESCRIPTION)
    p.add_argument("animation", metavar="ANIMATION", help="animation .npz written by pdeanim")
    p.add_argument("--to", dest="target", required=True, metavar="MESH", help="target mesh")
    p.add_argument("-o", "--output", required=True, metavar="OUT", help="output animation file or folder")
    p.add_argument("--method", default="closest", help="closest (default) or nearest")
    p.add_argument("--align", default="auto",
                   help="auto (default: the fit's alignment recorded in the animation; else, for an animation of "
                        "a built-in species (model frame: +Y dorsal, body along -Z, L = 1), the target aligned as "
                        "pdeanim fit does; else identity when the meshes overlap, else principal axes), none (same "
                        "coordinates), principal")
    p.add_argument("--axial-weight", type=float, default=None,
                   help="weight of distances along the body axis when binding (default: 8 when the target is "
                        "aligned into a fish's model frame, 1 when the meshes share coordinates)")
    p.add_argument("--relative-to", default="frame0",
                   help="frame0 (default: the target stands for frame 0, so frame 0 of the output is the target "
                        "exactly) or rest (the target stands for the source's rest pose stored in the .npz by "
                        "pdeanim swim, e.g. a straight fish whose cycle starts bent)")
    p.add_argument("--flip", action="store_true", help="with principal-axes alignment, take the target's other end "
                                                       "as the head")
    p.add_argument("--quality", metavar="QUALITY.json", default=None,
                   help="also write the transfer quality report (flipped triangles, stretch, volume, jumps)")
    add_force(p)
    return p


def _recorded_alignment(meta, n_vertices):
    """An alignment recorded by `pdeanim fit` in the animation's metadata, for a mesh of n_vertices."""
    from ..extract.sections import Alignment

    stack = [meta]
    while stack:
        d = stack.pop()
        if not isinstance(d, dict):
            continue
        a = d.get("alignment")
        if isinstance(a, dict) and "rotation" in a and d.get("vertices") == n_vertices:
            return Alignment.from_dict(a)
        stack.extend(v for v in d.values() if isinstance(v, dict))
    return None


def run(args) -> int:
    import json
    import sys

    import numpy as np

    from .._fileio import atomic_output, check_writable
    from ..errors import PdeanimError
    from ..extract.load import load_mesh
    from ..extract.sections import Alignment
    from ..io import output_kind, write_animation
    from ..io.npz import load_animation
    from ..transfer import (FISH_AXIAL_WEIGHT, FISH_FAR, METHODS, auto_alignment, source_model_alignment,
                            transfer_animation)

    if args.method not in METHODS:
        raise PdeanimError(f"--method {args.method!r} is unknown; valid methods: {', '.join(METHODS)}")
    if args.align not in ALIGN:
        raise PdeanimError(f"--align {args.align!r} is unknown; valid values: {', '.join(ALIGN)}")
    output_kind(args.output)  # an unknown extension fails before any work
    check_writable(args.output, args.force)
    if args.quality:
        check_writable(args.quality, args.force)
    if args.relative_to not in ("frame0", "rest"):
        raise PdeanimError(f"--relative-to {args.relative_to!r} is unknown; valid values: frame0, rest")
    anim, extra = load_animation(args.animation, with_extra=True)
    rest = extra.get("rest_vertices")
    if rest is not None and np.shape(rest) != anim.frames[0].shape:
        rest = None
    if args.relative_to == "rest" and rest is None:
        raise PdeanimError(f"{args.animation}: --relative-to rest needs the rest pose ('rest_vertices', written by "
                           "pdeanim swim -o FILE.npz); this file has none, so use --relative-to frame0")
    mesh = load_mesh(args.target)
    # a built-in species' animation is in the model frame (+Y dorsal, -Z tail, L = scale): only the target
    # is aligned; principal axes of its bent frame 0 could take the lateral X for dorsal
    src_al = source_model_alignment(anim.metadata)
    # the straight rest pose (swim writes it) rather than the bent frame 0, for alignment and binding
    src_rest = anim.frames[0] if rest is None else rest
    if args.align == "none":
        al = Alignment.identity()
    elif args.align == "principal" or args.flip:
        al = auto_alignment(src_rest, anim.faces, mesh.vertices, mesh.faces, flip=True if args.flip else False,
                            source_alignment=src_al)
    else:
        rec = _recorded_alignment(anim.metadata, mesh.n_vertices)
        if rec is not None:
            rec.info["mode"] = "recorded by pdeanim fit"
        # the recorded one only if the animation is in that fit's model frame (it overlaps the aligned mesh)
        al = auto_alignment(src_rest, anim.faces, mesh.vertices, mesh.faces, candidates=(rec,),
                            source_alignment=src_al)
    print(f"transfer: alignment: {al.info.get('mode', al.info.get('axis_source'))}", file=sys.stderr)
    identity = np.allclose(al.rotation, np.eye(3)) and np.allclose(al.origin, 0) and al.scale == 1.0
    model_frame = str(al.info.get("mode", "")).startswith("model frame")
    w = args.axial_weight if args.axial_weight is not None else (
        FISH_AXIAL_WEIGHT if model_frame or not identity else 1.0)
    if not (np.isfinite(w) and w > 0):
        raise PdeanimError(f"--axial-weight must be a positive number, got {w}")
    fish = model_frame or not identity
    res = transfer_animation(anim, mesh.vertices, mesh.faces, method=args.method, alignment=al, axial_weight=w,
                             far=FISH_FAR if fish else None, rest=rest, relative_to=args.relative_to)
    write_animation(args.output, res, force=args.force, protect=(args.target, args.animation))
    what = "frame 0" if args.relative_to == "frame0" else "rest pose"
    print(f"{args.output}: {res.n_frames} frames of {res.n_vertices} vertices ({args.method}), "
          f"{what} = {args.target}")
    if args.quality:
        from ..metrics.transfer import transfer_quality

        q = transfer_quality(res.frames, res.faces, rest=mesh.vertices)
        with atomic_output(args.quality, args.force, "w") as f:
            json.dump(q, f, indent=1)
        s = q["summary"]
        print(f"{args.quality}: flipped <= {s['flipped_max']}, stretch <= {s['stretch_max']:.3g}, "
              f"volume change <= {s['volume_change_max']}, jump <= {s['jump_max']:.3g}")
    return 0
