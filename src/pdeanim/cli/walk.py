"""``pdeanim walk``: a seamless walk or run cycle of a skeleton-driven PDE body.

The pipeline per frame: skeleton pose (procedural gait or a BVH cycle) ->
skinned boundary curves (LBS or DQS) -> every PDE patch re-solved from its moved
curves (limbs re-blended on the moved torso) -> mesh vertices. The result is
written in any animation format (by the output's extension).

Choices documented here:

* Without ``--in-place`` the body walks forward in the file (root motion in the
  vertices: the planted foot is still on the floor and frame F would be frame
  0 moved by one stride; the closing key of a .glb is frame 0 as the loop
  convention says). ``--in-place`` writes the treadmill frame (the planted foot
  moves back at the walking speed); the speed is stored in the metadata.
* ``--mesh TARGET`` carries the PDE surface's motion onto TARGET (the paper's
  Fig. 11) with :func:`pdeanim.transfer.bind_closest` made at the rest pose
  (frame t = TARGET + B (S_t - S_rest)); TARGET keeps its vertex order. With a
  ``.glb`` output a second file ``OUT.skinned.glb`` holds TARGET with the
  skeleton as a glTF skin (weights from the PDE body's curve binding at the
  bound points) whenever that file is smaller than the morph-target one.
"""

from __future__ import annotations

import sys
from pathlib import Path

from ._common import Choice, add_force, grid, positive_float, positive_int

GAITS = ("walk", "run", "paper")
SKINNINGS = ("lbs", "dqs")
BODIES = ("mannequin",)
DEFAULT_FRAMES = 48
DEFAULT_GRID = (21, 41)


def add_parser(sub, name, help_text):
    p = sub.add_parser(
        name, help=help_text,
        description="Animate a PDE person with a procedural walk/run (or the paper's Eqs. 9-10) or a BVH "
                    "motion-capture cycle: the skeleton moves the boundary curves, every PDE patch is "
                    "regenerated from them each frame. Output format from the extension: "
                    ".glb .gltf .pc2 .mdd .usda .usdc .npz or FOLDER/ (OBJ sequence).")
    p.add_argument("-o", "--output", required=True, metavar="OUT", help="output file (format from its extension)")
    p.add_argument("--gait", type=Choice("gait", GAITS), default="walk",
                   help="procedural gait: walk (default), run, or paper (Eqs. 9-10 verbatim)")
    p.add_argument("--bvh", metavar="FILE", default=None,
                   help="use a cycle extracted from this BVH clip instead of a procedural gait (CMU units)")
    p.add_argument("--bvh-scale", type=positive_float, default=None, metavar="M",
                   help="metres per BVH unit (default the CMU unit 0.056444)")
    p.add_argument("--in-place", action="store_true",
                   help="treadmill frame: the body stays over the origin (default: it walks forward along +Z)")
    p.add_argument("--body", default="mannequin", metavar="mannequin|MESH",
                   help="the PDE body: the built-in mannequin (default) or a MakeHuman base mesh (.obj) "
                        "with default.mhskel and default_weights.mhw beside it")
    p.add_argument("--mesh", metavar="TARGET", default=None,
                   help="carry the motion onto this mesh (.obj), e.g. the MakeHuman body or a suit")
    p.add_argument("--mesh-units", type=Choice("units", ("auto", "m", "dm", "cm", "mm", "in")), default="auto",
                   help="units of TARGET's coordinates (default auto: decimetres when taller than 5 units, as "
                        "MakeHuman assets, else metres)")
    p.add_argument("--frames", type=positive_int, default=None,
                   help=f"frames per cycle (default {DEFAULT_FRAMES}, or --fps times the cycle's period)")
    p.add_argument("--fps", type=positive_float, default=None,
                   help="frames per second (default frames / period; with --frames too, the gait's "
                        "cadence is set so that the period is frames / fps)")
    p.add_argument("--skinning", type=Choice("skinning", SKINNINGS), default="lbs",
                   help="how the skeleton moves the curves: lbs (linear blend, default) or dqs (dual quaternion)")
    p.add_argument("--grid", type=grid, default=DEFAULT_GRID, metavar="NUxNV",
                   help=f"PDE grid per patch written out (default {DEFAULT_GRID[0]}x{DEFAULT_GRID[1]}; "
                        "NV - 1 must be the body's curve samples, 40)")
    p.add_argument("--report", action="store_true", help="print every metric (and write OUT.report.json)")
    p.add_argument("--filmstrip", metavar="STRIP.png", default=None, help="also write a filmstrip (Figs. 6, 10)")
    p.add_argument("--preview", metavar="VIDEO", default=None, help="also write a preview .mp4 or .gif")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors (and --report)")
    add_force(p)
    return p


def _say(args, msg):
    if not args.quiet:
        print(f"pdeanim walk: {msg}", file=sys.stderr)


def build_body(spec, grid_shape=DEFAULT_GRID, quiet=True):
    """The PDE body named by ``--body``: 'mannequin' or a MakeHuman base mesh path."""
    from ..errors import PdeanimError

    if spec == "mannequin":
        from ..shapes.human import mannequin

        return mannequin(grid=grid_shape), None
    path = Path(spec)
    if path.suffix.lower() != ".obj":
        raise PdeanimError(f"--body {spec!r}: unknown body; valid: {', '.join(BODIES)}, or a MakeHuman base "
                           "mesh file MESH.obj (with default.mhskel and default_weights.mhw beside it)")
    if not path.exists():
        raise PdeanimError(f"--body {spec}: no such file")
    from ..extract.human import makehuman_body

    body, report = makehuman_body(path, grid=grid_shape, progress=not quiet)
    return body, report


def build_cycle(args, skeleton, body=None):
    """The motion: a GaitCycle or a mocap cycle on ``skeleton``. Returns (cycle, description)."""
    import numpy as np

    from ..errors import PdeanimError

    if args.bvh:
        from ..motion.bvh import load_bvh, retarget
        from ..motion.cycles import extract_cycle

        if args.frames and args.fps:
            raise PdeanimError("--bvh: give --frames or --fps, not both (the clip fixes the cycle's period)")
        kw = {} if args.bvh_scale is None else {"scale": args.bvh_scale}
        bvh = load_bvh(args.bvh, **kw)
        motion = retarget(bvh, skeleton=skeleton)
        frames = args.frames
        if frames is None and args.fps:
            probe = extract_cycle(motion, frames=8, in_place=args.in_place)
            frames = max(8, int(round(args.fps * probe.period)))
        cyc = extract_cycle(motion, frames=frames or DEFAULT_FRAMES, in_place=args.in_place)
        if body is not None:
            from ..motion.human_body import PlantedCycle

            cyc = PlantedCycle(cyc, body)  # feet planted on this body's soles: no slide, no float
        return cyc, f"BVH {Path(args.bvh).name} cycle of {cyc.period:.3f} s"
    from ..motion.gait import PRESETS, gait_cycle
    from ..motion.human_body import HangingArmsAdapter

    prm = PRESETS[args.gait]
    kw = {}
    period = prm.period
    if args.frames and args.fps:
        period = args.frames / args.fps
        kw = {"cadence": 120.0 / period, "step_length": prm.step_length}
        if args.gait == "paper":
            kw = {"cadence": 120.0 / period}
        frames = args.frames
    elif args.fps:
        frames = max(4, int(round(args.fps * period)))
    else:
        frames = args.frames or DEFAULT_FRAMES
    cyc = gait_cycle(args.gait, frames, skeleton=skeleton, in_place=args.in_place, **kw)
    cyc = HangingArmsAdapter(cyc, skeleton)  # no-op for the mannequin; A-pose arms for MakeHuman
    speed = float(np.linalg.norm(cyc.treadmill_velocity()) if args.in_place else cyc.forward_offset[2] / cyc.period)
    return cyc, f"{args.gait} gait, {speed:.2f} m/s, {cyc.params.cadence:.0f} steps/min"


def _fmt(m, prefix=""):
    lines = []
    for k, v in m.items():
        if isinstance(v, dict):
            lines += _fmt(v, prefix + k + ".")
        elif isinstance(v, float):
            lines.append(f"  {prefix}{k}: {v:.6g}")
        elif isinstance(v, (int, str, bool)):
            lines.append(f"  {prefix}{k}: {v}")
    return lines


def summary_line(m):
    """One line of the headline walker metrics measured on the exported vertices."""
    v = m["vertices"]
    return (f"stance L/R {v['stance_l']:.2f}/{v['stance_r']:.2f}, double support {v['double_support']:.2f}, "
            f"flight {v['flight']:.2f} ({v['flight_phases']} phases), foot slide <= "
            f"{100 * v['slide_per_step_m_max']:.2f} cm/step, penetration {1000 * v['penetration_m']:.2f} mm, "
            f"cadence {v['cadence_steps_per_min']:.0f} steps/min, step {v['step_length_m']:.2f} m, "
            f"closure {max(m['closure'].values()):.1e}")


MESH_UNITS = {"m": 1.0, "dm": 0.1, "cm": 0.01, "mm": 0.001, "in": 0.0254}


def transfer_to_mesh(anim, body, target_path, quiet=True, mesh_units="auto"):
    """Carry the PDE body's animation onto the mesh in ``target_path`` (bound at the rest pose).

    ``mesh_units`` is the unit of the file's coordinates (``MESH_UNITS``), or ``auto``:
    decimetres when the mesh is taller than 5 units (MakeHuman's), metres otherwise.
    """
    import numpy as np

    from ..animation import Animation
    from ..errors import PdeanimError
    from ..extract.load import load_mesh
    from ..transfer import bind_closest

    tgt = load_mesh(target_path)  # empty meshes and NaN coordinates are clear errors
    verts = np.asarray(tgt.vertices, float)
    faces = np.asarray(tgt.faces, np.int64)
    units = "m"
    if mesh_units == "auto":
        mesh_units = "dm" if verts[:, 1].max() - verts[:, 1].min() > 5.0 else "m"  # MakeHuman: decimetres
    if mesh_units != "m":
        verts = verts * MESH_UNITS[mesh_units]
        units = f"m (converted from {mesh_units})"
    height = float(np.ptp(verts[:, 1]))
    if not 0.3 <= height <= 3.0:
        raise PdeanimError(f"--mesh {target_path}: read as {mesh_units} the mesh is {height:.3g} m tall, not a person; "
                           f"give its units with --mesh-units ({', '.join(MESH_UNITS)})")
    # on the floor like the body: a MakeHuman asset moves with its base mesh, anything else stands on y = 0
    lift = body.metadata.get("floor_offset_m")
    if lift is None or units == "m":
        lift = -float(verts[:, 1].min())
    verts = verts + [0.0, lift, 0.0]
    rest = body.rest_vertices()
    # a MakeHuman garment with its fitting file beside it, on a MakeHuman body: bind the garment where
    # its MHCLO puts it on this body (the shipped OBJ sits ~7 cm off the raw base mesh), then move the
    # user's own vertices by the same displacements
    bind_at, fitted = verts, None
    src = body.metadata.get("source")
    for ext in (".mhclo", ".proxy"):
        fpath = Path(target_path).with_suffix(ext)
        if src and fpath.exists():
            from ..extract.human import makehuman_rig
            from ..io.makehuman import evaluate_fitting, read_fitting

            fit = read_fitting(fpath)
            if fit.n_vertices == len(verts):
                bind_at = evaluate_fitting(fit, makehuman_rig(src)["vertices"], units="m")
                fitted = str(fpath)
            break
    binding = bind_closest(rest, body.faces, bind_at)
    frames = binding.apply(anim.frames) - bind_at + verts
    meta = dict(anim.metadata)
    meta["transfer"] = {"target": str(target_path), "method": "closest", "target_units": units,
                        "target_lift_m": lift, "bound_with_fitting": fitted,
                        "target_vertices": int(len(verts)),
                        "bind_distance_m": {"mean": float(binding.distance.mean()),
                                            "p95": float(np.percentile(binding.distance, 95)),
                                            "max": float(binding.distance.max())}}
    return Animation(frames, faces, anim.fps, anim.spine, meta, anim.name), binding, verts


def write_skinned_companion(output, anim, body, cycle, binding, target_vertices, args):
    """OUT.skinned.glb: TARGET with the skeleton as a glTF skin, when it is smaller than the morph file.

    Weights: each target vertex takes the weights of the PDE surface points it is bound to
    (which carry the curve-point weights of the body). Returns the paths written.
    """
    from ..extract.human import target_skin_weights
    from ..io.gltf import write_skeleton_glb

    out = Path(output)
    path = out.with_name(out.stem + ".skinned.glb")
    F, V = anim.frames.shape[:2]
    # morph file ~ 24 bytes per vertex per frame; skin ~ 48 bytes per vertex + 32 per joint per frame
    if 48 * V + 32 * body.skeleton.n_joints * F >= 24 * V * F:
        return []
    joints, weights = target_skin_weights(body, binding)
    write_skeleton_glb(path, body.skeleton, target_vertices, anim.faces, joints, weights, cycle.rotations,
                       cycle.root_translation, fps=cycle.fps, force=args.force, name=anim.name,
                       metadata={"units": "m", "skin": "skeleton weights from the PDE binding",
                                 "note": "linear-blend skin of TARGET; the .glb beside it holds the PDE transfer"})
    return [path]


def run(args) -> int:
    import time

    import numpy as np

    from ..errors import PdeanimError
    from ..io import output_kind, write_animation
    from ..motion.human_body import walk_animation

    output_kind(args.output)  # an unknown extension fails before any work
    from ._common import precheck

    precheck(args.filmstrip, args.force, (".png",), "--filmstrip")
    precheck(args.preview, args.force, (".mp4", ".gif"), "--preview")
    if args.bvh and args.gait != "walk":
        raise PdeanimError(f"--gait {args.gait} and --bvh {args.bvh}: the motion comes from the clip; give one of them")
    t0 = time.perf_counter()
    if args.bvh and not Path(args.bvh).exists():
        raise PdeanimError(f"--bvh {args.bvh}: no such file")
    if args.mesh and not Path(args.mesh).exists():
        raise PdeanimError(f"--mesh {args.mesh}: no such file")
    body, fit = build_body(args.body, args.grid, quiet=args.quiet)
    if fit is not None:
        _say(args, f"PDE body from {args.body}: fit mean {fit['mean_rel']:.4f}, p95 {fit['p95_rel']:.4f}, "
                   f"max {fit['max_rel']:.4f} of the height")
    cyc, what = build_cycle(args, body.skeleton, body)
    _say(args, f"{what}; {cyc.frames} frames at {cyc.fps:.2f} fps; body {body.metadata.get('name')} "
               f"{body.n_vertices} vertices, grid {body.grid[0]}x{body.grid[1]} per patch, {args.skinning}")
    name = f"{body.metadata.get('name', 'body')}_{args.gait if not args.bvh else Path(args.bvh).stem}"
    # motion capture: planted and grounded on this body's soles; contact = sole within 5 mm of the floor
    anim = walk_animation(body, cyc, args.skinning, name=name,
                          progress=not args.quiet, ground=bool(args.bvh),
                          contact_height=0.005)
    if fit is not None:
        anim.metadata["fit"] = fit
    m = anim.metadata["metrics"]
    written = []
    extras = {"walker": {"sole_vertices": anim.metadata.get("sole_vertices"),
                         "treadmill_velocity_m_s": anim.metadata["treadmill_velocity_m_s"],
                         "forward_offset_m": anim.metadata["forward_offset_m"], "floor_y": 0.0}}
    out_anim = anim
    if args.mesh:
        out_anim, binding, tverts = transfer_to_mesh(anim, body, args.mesh, quiet=args.quiet,
                                                     mesh_units=args.mesh_units)
        _say(args, f"carried onto {args.mesh}: {len(tverts)} vertices, bind distance mean "
                   f"{1000 * binding.distance.mean():.1f} mm")
        extras = {"walker": {k: v for k, v in extras["walker"].items() if k != "sole_vertices"}}
    kind = output_kind(args.output)
    if not args.in_place and kind in (".glb", ".gltf", ".usda", ".usdc"):
        offset = float(np.linalg.norm(anim.metadata["forward_offset_m"]))
        print(f"pdeanim walk: note: the body walks forward {offset:.2f} m per cycle, so a player that loops the "
              f"clip jumps back by that much at the seam; pass --in-place for a loop that stays in place "
              f"(treadmill frame)", file=sys.stderr)
    written += write_animation(args.output, out_anim, force=args.force,
                               extras=extras if kind in (".glb", ".gltf") else None,
                               protect=[p for p in (args.mesh, args.body, args.bvh) if p and p != "mannequin"])
    if args.mesh and kind == ".glb":
        written += write_skinned_companion(args.output, out_anim, body, cyc, binding, tverts, args)
    if args.filmstrip or args.preview:
        from ..render import filmstrip, render_animation

        if args.filmstrip:
            filmstrip(out_anim, args.filmstrip, view="side", force=args.force)  # the paper's phases of the cycle
            written.append(Path(args.filmstrip))
        if args.preview:
            render_animation(out_anim, args.preview, force=args.force, view="three_quarter")
            written.append(Path(args.preview))
    if args.report:
        import json

        print("metrics (measured on the exported PDE-surface vertices and on the joints):")
        print("\n".join(_fmt(m)))
        if fit is not None:
            print("fit (mesh <-> PDE surface):")
            print("\n".join(_fmt(fit)))
        rep = Path(str(args.output).rstrip("/\\") + ".report.json")
        from .._fileio import atomic_output

        with atomic_output(rep, force=args.force, mode="w") as f:
            json.dump({"metrics": m, "fit": fit, "transfer": out_anim.metadata.get("transfer")}, f, indent=1,
                      default=float)
        written.append(rep)
    _say(args, summary_line(m) + f" ({time.perf_counter() - t0:.1f} s)")
    for p in written:
        _say(args, f"  wrote {p}")
    return 0


def walk_demo_outputs(out_dir, force=False) -> list:
    """For ``pdeanim demo``: a walk and a run of the mannequin as .glb files in ``out_dir``.

    Returns the paths written.
    """
    from ..io import write_animation
    from ..motion.gait import gait_cycle
    from ..motion.human_body import walk_animation
    from ..shapes.human import mannequin

    out = Path(out_dir)
    body = mannequin(grid=DEFAULT_GRID)
    written = []
    for kind in ("walk", "run"):
        # in place: a looping viewer shows the demo without the stride jump at the seam
        cyc = gait_cycle(kind, DEFAULT_FRAMES, skeleton=body.skeleton, in_place=True)
        anim = walk_animation(body, cyc, name=f"mannequin_{kind}")
        written += write_animation(out / f"mannequin_{kind}.glb", anim, force=force)
        print(f"{kind}: {summary_line(anim.metadata['metrics'])}")
    return written
