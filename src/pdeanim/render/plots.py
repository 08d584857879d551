"""Figures in the style of the paper (González Castro, Athanasopoulos & Ugail 2010).

* :func:`plot_spine_cycle` -- the spine over one cycle, every frame overlaid (Fig. 7).
* :func:`filmstrip` -- rendered frames side by side with their numbers (Figs. 13-15).
* :func:`surface_picture` -- a shaded PDE surface with its spine and boundary curves (Fig. 1).
* :func:`side_by_side` -- panels sharing one camera, e.g. mesh / curves / PDE surface (Figs. 9, 12).

matplotlib is imported inside the functions with the Agg backend, so importing
this module is cheap and nothing needs a display. Every output is a PNG written
atomically that refuses to overwrite unless ``force``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._fileio import atomic_path, check_writable
from ..errors import PdeanimError

__all__ = ["plot_spine_cycle", "filmstrip", "filmstrip_indices", "paper_frames", "surface_picture", "side_by_side"]

_AXIS = "xyz"


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _check_png(path, force):
    if Path(path).suffix.lower() != ".png":
        raise PdeanimError(f"{path}: figures are written as PNG; give a path ending in .png")
    check_writable(path, force)


def _save(fig, path, force, dpi=150):
    plt = _pyplot()
    try:
        with atomic_path(path, force) as tmp:
            fig.savefig(tmp, format="png", dpi=dpi, facecolor="white")
    finally:
        plt.close(fig)
    return Path(path)


# --------------------------------------------------------------------------- Fig. 7


def plot_spine_cycle(spines, path, axis_along=2, axis_lateral=0, force=False, body_length=None, title=None,
                     envelope=True):
    """Plot the spine of every frame of one cycle on one axes, coloured by phase (the paper's Fig. 7).

    Parameters
    ----------
    spines : (F, S, 3) float
        Spine points per frame (snout first for fish).
    path : str or Path
        Output .png.
    axis_along, axis_lateral : int
        Coordinate axes of the horizontal (along the body; 2 = z) and vertical
        (lateral; 0 = x) plot axes.
    force : bool
        Overwrite an existing file.
    body_length : float, optional
        Length unit of the axes; default the median arc length of the spines,
        so both axes read in body lengths (L).
    title : str, optional
    envelope : bool
        Also draw the lateral envelope (min and max over the cycle per spine point).
    """
    s = np.asarray(spines, dtype=float)
    if s.ndim == 2:
        s = s[None]
    if s.ndim != 3 or s.shape[2] != 3 or s.shape[1] < 2 or s.shape[0] < 1:
        raise PdeanimError(f"plot_spine_cycle: spines must have shape (F, S, 3) with S >= 2, got {s.shape}")
    if not np.all(np.isfinite(s)):
        raise PdeanimError("plot_spine_cycle: spines contain NaN or inf")
    for name, ax in (("axis_along", axis_along), ("axis_lateral", axis_lateral)):
        if ax not in (0, 1, 2):
            raise PdeanimError(f"plot_spine_cycle: {name} must be 0, 1 or 2 (x, y, z), got {ax!r}")
    if axis_along == axis_lateral:
        raise PdeanimError("plot_spine_cycle: axis_along and axis_lateral must differ")
    _check_png(path, force)
    if body_length is None:
        body_length = float(np.median(np.linalg.norm(np.diff(s, axis=1), axis=2).sum(1)))
    if not (body_length > 0 and np.isfinite(body_length)):
        raise PdeanimError(f"plot_spine_cycle: body length must be positive, got {body_length}")
    plt = _pyplot()
    from matplotlib import cm
    from matplotlib.colors import Normalize

    F = s.shape[0]
    along = s[..., axis_along] / body_length
    lateral = s[..., axis_lateral] / body_length
    fig, ax = plt.subplots(figsize=(7.5, 3.6))
    cmap = plt.get_cmap("twilight")  # cyclic, like the phase
    norm = Normalize(0.0, 1.0)
    for k in range(F):
        ax.plot(along[k], lateral[k], color=cmap(norm(k / F)), lw=1.4)
    if envelope and F > 1:
        order = np.argsort(along.mean(0))
        ax.plot(along.mean(0)[order], lateral.max(0)[order], "k--", lw=0.8, label="envelope")
        ax.plot(along.mean(0)[order], lateral.min(0)[order], "k--", lw=0.8)
        ax.legend(loc="best", frameon=False, fontsize=8)
    sm = cm.ScalarMappable(norm=norm, cmap=cmap)
    sm.set_array([])
    cb = fig.colorbar(sm, ax=ax, pad=0.02)
    cb.set_label("phase t / T")
    ax.set_xlabel(f"{_AXIS[axis_along]} / L (body lengths, along the body)")
    ax.set_ylabel(f"{_AXIS[axis_lateral]} / L (lateral)")
    ax.set_title(title or f"spine over one cycle ({F} frames overlaid)")
    ax.grid(True, lw=0.3, alpha=0.5)
    fig.tight_layout()
    return _save(fig, path, force)


# --------------------------------------------------------------------------- Figs. 13-15


def paper_frames(n_frames: int) -> tuple:
    """The paper's filmstrip frames 1, 6, 12, 18, 24 of its 24-frame cycle, at the same phases of an
    ``n_frames`` cycle (48 frames: 2, 12, 24, 36, 48).

    >>> paper_frames(24), paper_frames(48)
    ((1, 6, 12, 18, 24), (2, 12, 24, 36, 48))
    """
    return tuple(max(1, int(k * n_frames / 24 + 0.5)) for k in (1, 6, 12, 18, 24))


def filmstrip_indices(numbers, n_frames):
    """Map the paper's frame numbers to stored frame indices.

    Frame number ``k`` is the pose at ``t = kT/F`` (``docs/conventions.md``), so
    in an ``F``-frame cycle frame ``F`` is the closing frame, which *is* frame 0,
    and larger numbers wrap round the cycle.

    Returns
    -------
    list of (number, index, note) with ``note`` a short remark ("" if none).
    """
    out = []
    for k in numbers:
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 0:
            raise PdeanimError(f"filmstrip: frame numbers must be whole numbers >= 0, got {k!r}")
        idx = int(k) % n_frames
        if int(k) == n_frames:
            note = "= frame 0 (closing)"
        elif int(k) > n_frames:
            note = f"= frame {idx} (wrapped)"
        else:
            note = ""
        out.append((int(k), idx, note))
    return out


def filmstrip(animation, path, frames=None, view="three_quarter", force=False, width=320, height=240,
              backend="numpy", spine=False, supersample=2, title=None, **render_kw):
    """Rendered frames of a cycle side by side with their numbers (the paper's Figs. 13-15).

    Parameters
    ----------
    animation : pdeanim.animation.Animation
    path : str or Path
        Output .png.
    frames : sequence of int
        Frame numbers as the paper counts them: frame ``k`` is the pose at
        ``t = kT/F``; frame ``F`` is the closing frame (= frame 0) and numbers
        beyond ``F`` wrap (the title says so). Default :func:`paper_frames`:
        the paper's 1, 6, 12, 18, 24 at the same phases of this cycle.
    view : {"side", "top", "three_quarter"}
        One camera frames the whole cycle, so the panels are comparable.
    force : bool
    width, height : int
        Size of each panel in pixels.
    backend : {"numpy", "vtk"}
    spine : bool
        Draw the spine in red.
    supersample : int
        Anti-aliasing of the numpy renderer.
    title : str, optional
    """
    from .video import animation_camera, render_frames

    F = animation.n_frames
    frames = paper_frames(F) if frames is None else tuple(frames)
    if not frames:
        raise PdeanimError("filmstrip: give at least one frame number")
    _check_png(path, force)
    picks = filmstrip_indices(frames, F)
    cam = animation_camera(animation, view, width, height)
    images = list(render_frames(animation, [i for _, i, _ in picks], width, height, view, backend, spine,
                                camera=cam, supersample=supersample, **render_kw))
    plt = _pyplot()
    n = len(images)
    fig, axes = plt.subplots(1, n, figsize=(2.6 * n * width / height, 2.6 + 0.5), squeeze=False)
    for ax, img, (k, idx, note) in zip(axes[0], images, picks):
        ax.imshow(img)
        ax.set_axis_off()
        ax.set_title(f"frame {k}" + (f" {note}" if note else ""), fontsize=9)
    notes = [f"frame {k} {note}" for k, _, note in picks if note]
    head = title or f"{animation.name}: {F}-frame cycle, frame k at t = kT/{F}"
    if notes:
        head += "\n" + "; ".join(notes)
    fig.suptitle(head, fontsize=10)
    fig.tight_layout()
    return _save(fig, path, force)


# --------------------------------------------------------------------------- Fig. 1


def _curves(curves, name):
    c = np.asarray(curves, dtype=float)
    if c.ndim == 2:
        c = c[None]
    if c.ndim != 3 or c.shape[2] != 3 or c.shape[1] < 2:
        raise PdeanimError(f"{name}: curves must have shape (C, K, 3) (or (K, 3)) with K >= 2, got {c.shape}")
    if not np.all(np.isfinite(c)):
        raise PdeanimError(f"{name}: curves contain NaN or inf")
    return c


def surface_picture(vertices, faces, spine, path, force=False, boundary_curves=None, view="three_quarter",
                    width=800, height=600, color=(0.62, 0.72, 0.86), supersample=2, title=None):
    """A shaded surface with its spine and boundary curves on a white background (the paper's Fig. 1).

    Parameters
    ----------
    vertices : (V, 3) float
    faces : (nF, 3) int
    spine : (S, 3) float or None
        Drawn in red on top (it runs inside the body, so without depth test).
    path : str or Path
        Output .png.
    force : bool
    boundary_curves : (C, K, 3) float, optional
        Closed boundary curves (v periodic), drawn in dark blue, hidden where
        behind the surface.
    view : {"side", "top", "three_quarter"}
    width, height : int
        Image size in pixels.
    color : colour
    supersample : int
    title : str, optional
    """
    from .raster import Polyline, fit_camera, render

    _check_png(path, force)
    lines, pts = [], [np.asarray(vertices, float).reshape(-1, 3)]
    if boundary_curves is not None:
        curves = _curves(boundary_curves, "surface_picture boundary_curves")
        pts.append(curves.reshape(-1, 3))
        lines += [Polyline(c, color=(0.1, 0.15, 0.45), width=1.6, depth_test=True, closed=True) for c in curves]
    if spine is not None:
        sp = _curves(spine, "surface_picture spine")
        pts.append(sp.reshape(-1, 3))
        lines += [Polyline(c, color=(0.85, 0.1, 0.1), width=2.5, depth_test=False) for c in sp]
    cam = fit_camera(np.concatenate(pts), view=view, aspect=width / height)
    img = render(vertices, faces, cam, width, height, color=color, polylines=lines, supersample=supersample)
    plt = _pyplot()
    from matplotlib.lines import Line2D

    fig = plt.figure(figsize=(width / 100, height / 100 + (0.4 if title else 0)), dpi=100)
    ax = fig.add_axes([0, 0, 1, height / (height + (40 if title else 0))])
    ax.imshow(img)
    ax.set_axis_off()
    handles = []
    if spine is not None:
        handles.append(Line2D([], [], color=(0.85, 0.1, 0.1), lw=2, label="spine"))
    if boundary_curves is not None:
        handles.append(Line2D([], [], color=(0.1, 0.15, 0.45), lw=1.5, label="boundary curves"))
    if handles:
        ax.legend(handles=handles, loc="lower right", frameon=False, fontsize=9)
    if title:
        fig.suptitle(title, fontsize=11)
    return _save(fig, path, force, dpi=100)


# --------------------------------------------------------------------------- Figs. 9, 12


def side_by_side(panels, path, force=False, view="three_quarter", width=400, height=300, shared_camera=True,
                 supersample=2, title=None):
    """Several geometries in one row of panels with titles (the paper's Figs. 9 and 12).

    Parameters
    ----------
    panels : sequence of (vertices, faces, title) or (vertices, faces, title, options)
        ``faces`` None means ``vertices`` are curves (C, K, 3) drawn as closed
        polylines (e.g. the boundary curves between a mesh and its PDE surface).
        ``options`` is a dict of :func:`pdeanim.render.raster.render` keywords
        (``color``, ``shading``, ``edges``, ``polylines``...).
    path : str or Path
        Output .png.
    force : bool
    view : {"side", "top", "three_quarter"}
    width, height : int
        Size of each panel in pixels.
    shared_camera : bool
        One camera framing every panel, so sizes compare; else one per panel.
    supersample : int
    title : str, optional
    """
    from .raster import Polyline, fit_camera, render

    panels = list(panels)
    if not panels:
        raise PdeanimError("side_by_side: give at least one panel")
    _check_png(path, force)
    prepared = []
    for k, p in enumerate(panels):
        if not isinstance(p, (tuple, list)) or len(p) not in (3, 4):
            raise PdeanimError(f"side_by_side: panel {k} must be (vertices, faces, title[, options])")
        geom, faces, label = p[0], p[1], p[2]
        opts = dict(p[3]) if len(p) == 4 else {}
        if faces is None:  # curves only: closed polylines, no surface
            curves = _curves(geom, f"side_by_side panel {k}")
            colour = opts.pop("color", (0.1, 0.15, 0.45))
            lines = [Polyline(c, color=colour, width=1.6, closed=True) for c in curves]
            opts["polylines"] = lines + list(opts.get("polylines", ()))
            prepared.append((None, None, str(label), opts, curves.reshape(-1, 3)))
        else:
            prepared.append((geom, faces, str(label), opts, np.asarray(geom, float).reshape(-1, 3)))
    allpts = np.concatenate([q[4] for q in prepared])
    images = []
    for geom, faces, label, opts, pts in prepared:
        cam = fit_camera(allpts if shared_camera else pts, view=view, aspect=width / height)
        opts.setdefault("supersample", supersample)
        images.append(render(geom, faces, cam, width, height, **opts))
    plt = _pyplot()
    n = len(images)
    fig, axes = plt.subplots(1, n, figsize=(3.2 * n * width / height, 3.2 + (0.5 if title else 0.2)), squeeze=False)
    for ax, img, q in zip(axes[0], images, prepared):
        ax.imshow(img)
        ax.set_axis_off()
        ax.set_title(q[2], fontsize=10)
    if title:
        fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return _save(fig, path, force)
