"""``pdeanim fit MESH -o CURVES.json``: fit a PDE curve set to a mesh."""

from __future__ import annotations

from ._common import add_force, positive_float, positive_int

DESCRIPTION = """\
Fit a PDE representation to a mesh (OBJ, PLY, STL, GLB/glTF, OFF): align it to
its principal axes (the head is found from the thickness; --flip takes the other
end), cut it into 3p + 1 cross-sections perpendicular to the body axis, denser
where the shape changes fast, resample each section's main loop to K points with
a consistent start and turn, and write the chain of boundary curves in the PDE
core's curve-set format (model units: body length 1, snout at the origin, body
along -Z, dorsal +Y). Fins joined to the body are captured inside the sections.
Prints the fit error (mesh to surface and back, mean / 95th percentile / max,
as fractions of the body length)."""


def add_parser(sub, name, help_text):
    p = sub.add_parser(name, help=help_text, description=DESCRIPTION)
    p.add_argument("mesh", metavar="MESH", help="input mesh (.obj .ply .stl .glb .gltf .off)")
    p.add_argument("-o", "--output", required=True, metavar="CURVES.json", help="curve-set file to write")
    p.add_argument("--sections", type=positive_int, default=None,
                   help="number of curves, 3p + 1 (default 25 = 8 patches)")
    p.add_argument("-K", "--points", dest="K", type=positive_int, default=40, help="points per curve (default 40)")
    p.add_argument("--axis", default=None, help="body axis in mesh coordinates: x, y, z, -z or 'a,b,c' "
                                                "(default: principal axis)")
    p.add_argument("--up", default=None, help="dorsal direction in mesh coordinates (default: principal / file +Y)")
    p.add_argument("--flip", action="store_true", help="take the other end as the head")
    p.add_argument("--smoothing", type=positive_float, default=None,
                   help="PDE smoothing parameter a of the fitted surface (default 0.5)")
    p.add_argument("--report", metavar="REPORT.json", default=None, help="also write the fit report as JSON")
    p.add_argument("--picture", metavar="FIG.png", default=None,
                   help="also draw mesh, curves and PDE surface side by side (PNG)")
    p.add_argument("--no-errors", action="store_true", help="skip measuring the fit error (faster)")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    add_force(p)
    return p


def run(args) -> int:
    import json
    from pathlib import Path

    from .._fileio import atomic_output, check_writable
    from ..errors import PdeanimError
    from ..extract.fit import DEFAULT_SMOOTHING, fit_mesh

    out = Path(args.output)
    if out.suffix.lower() != ".json":
        raise PdeanimError(f"-o {out}: the curve set is a .json file; give a name ending in .json")
    if args.picture and Path(args.picture).suffix.lower() != ".png":
        raise PdeanimError(f"--picture {args.picture}: the picture is written as PNG; give a name ending in .png")
    for p in (args.output, args.report, args.picture):
        if p is not None:
            check_writable(p, args.force)
    res = fit_mesh(args.mesh, sections=args.sections, K=args.K, axis=args.axis, up=args.up,
                   flip=True if args.flip else None,
                   smoothing=args.smoothing if args.smoothing is not None else DEFAULT_SMOOTHING,
                   report=not args.no_errors, progress=not args.quiet)
    from ..io.curves import save_curves

    save_curves(out, res.curve_set, force=args.force)
    rep = res.report
    print(f"{out}: {len(res.curves)} curves x {res.curves.shape[1]} points, {(len(res.curves) - 1) // 3} patches")
    print(f"head: {rep['head']} of the mesh ({res.alignment.info.get('head')}; --flip takes the other end); "
          f"body length {rep['length_mesh_units']:.4g} mesh units")
    if "errors" in rep:
        for key in ("mesh_to_surface", "surface_to_mesh"):
            e = rep["errors"][key]
            print(f"{key.replace('_', ' ')}: mean {e['mean']:.4f} L, p95 {e['p95']:.4f} L, max {e['max']:.4f} L")
    if args.report:
        with atomic_output(args.report, args.force, "w") as f:
            json.dump(rep, f, indent=1)
        print(f"{args.report}: fit report")
    if args.picture:
        from ..extract.picture import fit_picture

        fit_picture(res, args.picture, force=args.force)
        print(f"{args.picture}: mesh | curves | PDE surface")
    return 0
