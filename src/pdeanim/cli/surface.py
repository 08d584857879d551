"""``pdeanim surface CURVES.json -o OUT.{obj,ply,stl,glb}``: a PDE surface as a mesh."""

from __future__ import annotations

from ._common import add_force, grid, positive_float, positive_int


def add_parser(sub, name, help_text):
    p = sub.add_parser(name, help=help_text, description=(
        "Solve the Bloor-Wilson PDE on the curves of a curve-set file (see docs/formats.md) and write "
        "the surface, with its blended children, as a triangle mesh. Options override the file's settings."))
    p.add_argument("curves", metavar="CURVES.json", help="curve-set file ('builtin:example' for the built-in body)")
    p.add_argument("-o", "--output", required=True, metavar="OUT", help="output mesh: .obj, .ply, .stl or .glb")
    p.add_argument("--grid", type=grid, default=(41, 41), metavar="NUxNV",
                   help="samples per patch in u and v, counting the repeated seam column (default 41x41)")
    p.add_argument("--order", type=int, choices=(4, 6), help="PDE order (default: the file's, else 4)")
    p.add_argument("--modes", type=positive_int, help="Fourier modes M (default: the file's, else K//2 - 1)")
    p.add_argument("--smoothing", type=positive_float, metavar="A", help="smoothing parameter a > 0")
    p.add_argument("--no-remainder", action="store_true", help="drop Bloor & Wilson's spectral remainder")
    p.add_argument("--picture", metavar="PNG", help="also draw the surface with its spine (like the paper's Fig. 1)")
    add_force(p)
    return p


def load_curve_set(spec: str):
    """A CurveSet from a file path or ``builtin:NAME``."""
    from ..errors import PdeanimError

    if spec.startswith("builtin:"):
        from ..shapes.examples import example_curves

        builtins = {"example": example_curves}
        try:
            from ..shapes import fish

            for species in fish.species_names():
                builtins[species] = lambda s=species: fish.fish_curve_set(s)
        except (ImportError, AttributeError):
            pass
        key = spec.split(":", 1)[1]
        if key not in builtins:
            raise PdeanimError(f"unknown built-in curve set {key!r}; valid: {', '.join(sorted(builtins))}")
        return builtins[key]()
    from ..io.curves import load_curves

    return load_curves(spec)


def apply_overrides(cs, args):
    if args.order is not None and args.order != cs.order:
        if args.order == 6 and cs.order == 4:
            from ..errors import PdeanimError
            n = len(cs.curves)
            if (n - 1) % 5:
                raise PdeanimError(f"--order 6 needs a chain of 5p + 1 curves; this file has {n} (a 3p + 1 chain "
                                   "for order 4)")
        cs.order = args.order
        cs.scale = None
    if args.modes is not None:
        cs.modes = args.modes
    if args.smoothing is not None:
        cs.smoothing = args.smoothing
    if args.no_remainder:
        cs.remainder = False
    return cs


def run(args) -> int:
    import time

    from ..pde.mesh import write_mesh

    from ._common import precheck

    precheck(args.picture, args.force, (".png",), "--picture")
    cs = apply_overrides(load_curve_set(args.curves), args)
    t0 = time.perf_counter()
    body = cs.body()
    mesh = body.mesh(args.grid)
    elapsed = time.perf_counter() - t0
    write_mesh(args.output, mesh.vertices, mesh.faces, force=args.force)
    print(f"wrote {args.output}: {len(mesh.vertices)} vertices, {len(mesh.faces)} triangles, "
          f"{body.n_patches} patches + {len(body.children)} children, order {body.order}, "
          f"a = {body.smoothing:g}, M = {body.modes}, grid {args.grid[0]}x{args.grid[1]} ({elapsed * 1e3:.1f} ms)")
    if args.picture:
        from .picture import draw_picture

        draw_picture(body, args.picture, args.grid, force=args.force)
        print(f"wrote {args.picture}")
    return 0
