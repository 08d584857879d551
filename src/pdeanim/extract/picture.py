"""The fit picture (the paper's Fig. 12): mesh, extracted curves, PDE surface side by side."""

from __future__ import annotations

import numpy as np

from .._fileio import atomic_path


def _shade(ax, V, F, color, max_faces=60000):
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    if len(F) > max_faces:  # very large meshes: a regular subset (a preview, holes and all)
        F = F[np.linspace(0, len(F) - 1, max_faces).astype(int)]
    tri = V[F]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    light = np.array([0.4, 0.7, 0.6])
    light /= np.linalg.norm(light)
    k = 0.35 + 0.65 * np.abs(n @ light)
    col = np.clip(np.asarray(color)[None, :] * k[:, None], 0, 1)
    pc = Poly3DCollection(tri, facecolors=col, edgecolors="none", linewidths=0)
    ax.add_collection3d(pc)


def _frame(ax, pts, title):
    # pts are already (z, x, y): the body axis runs left-right, dorsal up; equal scales on all axes
    lo, hi = pts.min(0), pts.max(0)
    pad = 0.02 * float(np.max(hi - lo))
    lo, hi = lo - pad, hi + pad
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(tuple(hi - lo), zoom=1.25)
    ax.view_init(elev=20, azim=-65)
    ax.set_axis_off()
    ax.set_title(title, fontsize=10)


def _zxy(P):
    return P[..., [2, 0, 1]]


def fit_picture(result, path, force=False, grid=(41, 41), dpi=110):
    """Write a PNG with the mesh, the curves and the fitted PDE surface side by side.

    Parameters
    ----------
    result : FitResult
    path : str or Path   (.png)
    force : bool         overwrite an existing file
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    mv = result.model_vertices()
    sv, sf = result.surface_mesh(grid)
    fig = plt.figure(figsize=(15, 4.2))
    ax = fig.add_subplot(1, 3, 1, projection="3d")
    _shade(ax, _zxy(mv), result.mesh.faces, np.array([0.75, 0.72, 0.66]))
    _frame(ax, _zxy(mv), f"mesh ({result.mesh.n_vertices} vertices)")
    ax = fig.add_subplot(1, 3, 2, projection="3d")
    C = _zxy(result.curves)
    for i, c in enumerate(C):
        cc = np.vstack([c, c[:1]])
        on = i % 3 == 0
        ax.plot(cc[:, 0], cc[:, 1], cc[:, 2], lw=1.2 if on else 0.6,
                color="tab:blue" if on else "tab:orange", alpha=1.0 if on else 0.7)
    _frame(ax, _zxy(mv), f"{len(C)} curves (blue: sections on the mesh, orange: control curves)")
    ax = fig.add_subplot(1, 3, 3, projection="3d")
    _shade(ax, _zxy(sv), sf, np.array([0.55, 0.7, 0.9]))
    e = result.report.get("errors", {}).get("mesh_to_surface")
    sub = f"mean {e['mean'] * 100:.2f}% L, p95 {e['p95'] * 100:.2f}% L" if e else ""
    _frame(ax, _zxy(mv), f"PDE surface, {(len(C) - 1) // 3} patches\n{sub}")
    fig.tight_layout()
    with atomic_path(path, force) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png", bbox_inches="tight")
    plt.close(fig)
