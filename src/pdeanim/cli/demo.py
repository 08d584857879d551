"""``pdeanim demo``: run the main job on built-in defaults and say where the outputs are."""

from __future__ import annotations

from pathlib import Path

from ._common import add_force


def add_parser(sub, name, help_text):
    p = sub.add_parser(name, help=help_text, description=(
        "Build the built-in example PDE body, swim the default fish (a looping .glb, a preview video, the "
        "spine plot) and walk and run the mannequin; write every output into one folder and list them."))
    p.add_argument("-o", "--output", default="out", metavar="DIR", help="output folder (default: out)")
    add_force(p)
    return p


def run(args) -> int:
    import time

    import numpy as np

    from ..pde.mesh import write_mesh
    from ..shapes.examples import example_curves

    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    t0 = time.perf_counter()
    cs = example_curves()
    body = cs.body()
    mesh = body.mesh((41, 41))
    write_mesh(out / "example_body.glb", mesh.vertices, mesh.faces, force=args.force)
    write_mesh(out / "example_body.obj", mesh.vertices, mesh.faces, force=args.force)
    written += [out / "example_body.glb", out / "example_body.obj"]
    from ..io.curves import save_curves

    save_curves(out / "example_curves.json", cs, force=args.force)
    written.append(out / "example_curves.json")
    try:
        from .picture import draw_picture

        draw_picture(body, out / "example_surface.png", force=args.force)
        written.append(out / "example_surface.png")
    except ImportError as exc:  # the renderer is optional while it is being built
        print(f"(skipping the picture: {exc})")
    spine = body.spine(np.linspace(0, 1, 5))
    print(f"PDE body: {body.n_patches} patches + {len(body.children)} fin, {len(mesh.vertices)} vertices, "
          f"spine from {np.round(spine[0], 3).tolist()} to {np.round(spine[-1], 3).tolist()} "
          f"({(time.perf_counter() - t0):.2f} s)")
    try:
        from .swim import demo_outputs
    except ImportError:
        demo_outputs = None
    if demo_outputs is not None:
        written += demo_outputs(out, force=args.force)
    try:
        from .walk import walk_demo_outputs
    except ImportError:
        walk_demo_outputs = None
    if walk_demo_outputs is not None:
        written += walk_demo_outputs(out, force=args.force)
    print("outputs:")
    for path in written:
        print(f"  {path}")
    return 0
