"""``pdeanim picture CURVES.json -o OUT.png``: a PDE surface drawn with its spine (Fig. 1)."""

from __future__ import annotations

from ._common import add_force, grid


def add_parser(sub, name, help_text):
    p = sub.add_parser(name, help=help_text, description=(
        "Draw the PDE surface of a curve-set file, shaded, with its spine A0 and the boundary curves "
        "on it, like Fig. 1 of the paper."))
    p.add_argument("curves", metavar="CURVES.json", help="curve-set file ('builtin:example' for the built-in body)")
    p.add_argument("-o", "--output", required=True, metavar="PNG")
    p.add_argument("--grid", type=grid, default=(41, 41), metavar="NUxNV")
    add_force(p)
    return p


def draw_picture(body, path, grid_shape=(41, 41), force=False):
    """Shaded surface + spine + boundary curves of ``body`` to a PNG."""
    import numpy as np

    from ..errors import PdeanimError
    from ..render.plots import surface_picture

    if not str(path).lower().endswith(".png"):
        raise PdeanimError(f"{path}: the picture is written as PNG; give a name ending in .png")
    mesh = body.mesh(grid_shape)
    spine = body.spine(np.linspace(0, 1, 200))
    surface_picture(mesh.vertices, mesh.faces, spine, path, force=force, boundary_curves=body.chain)


def run(args) -> int:
    from .surface import load_curve_set

    body = load_curve_set(args.curves).body()
    draw_picture(body, args.output, args.grid, force=args.force)
    print(f"wrote {args.output}")
    return 0
