"""Wavefront OBJ: single meshes that keep the caller's vertex order, and OBJ sequences.

Unlike general mesh libraries (which may merge, drop or re-index vertices), these writers put
the ``v`` lines exactly in the order of the array given, one per vertex, so that a point
cache (PC2/MDD) or a transfer result lines up with the user's original asset.
Coordinates are written with ``%.9g`` (round-trips float32 exactly).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._fileio import atomic_directory, atomic_output
from ..errors import PdeanimError

__all__ = ["write_obj", "write_obj_sequence", "read_obj_vertices"]


def _check(vertices, faces, where: str):
    v = np.asarray(vertices, dtype=float)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0:
        raise PdeanimError(f"{where}: vertices must have shape (V, 3) with V >= 1, got {v.shape}")
    if not np.all(np.isfinite(v)):
        raise PdeanimError(f"{where}: vertices contain NaN or inf")
    f = np.asarray(faces)
    if f.ndim != 2 or f.shape[1] < 3:
        raise PdeanimError(f"{where}: faces must have shape (nF, 3) (or (nF, k>=3) polygons), got {f.shape}")
    f = f.astype(np.int64)
    if f.size and (f.min() < 0 or f.max() >= len(v)):
        raise PdeanimError(f"{where}: faces index vertices outside 0..{len(v) - 1}")
    return v, f


def _obj_text(v, f, normals=None, header: str = "") -> str:
    parts = [header] if header else []
    parts.append(("v %.9g %.9g %.9g\n" * len(v)) % tuple(v.ravel()))
    one = f + 1
    k = f.shape[1]
    if normals is not None:
        parts.append(("vn %.9g %.9g %.9g\n" * len(normals)) % tuple(normals.ravel()))
        idx = np.repeat(one, 2, axis=1)  # a//a b//b c//c
        parts.append((("f" + " %d//%d" * k + "\n") * len(f)) % tuple(idx.ravel()))
    else:
        parts.append((("f" + " %d" * k + "\n") * len(f)) % tuple(one.ravel()))
    return "".join(parts)


def write_obj(path, vertices, faces, force: bool = False, normals=None) -> Path:
    """Write one OBJ mesh, vertex order kept exactly as given.

    Parameters
    ----------
    path : str or Path
    vertices : (V, 3) float
        Written in this order, one ``v`` line each (no merging or re-indexing).
    faces : (nF, 3) int
        0-based indices (written 1-based); (nF, k) polygons also accepted.
    force : bool
        Overwrite an existing file.
    normals : (V, 3) float, optional
        Per-vertex normals, written as ``vn`` lines in the same order (faces ``a//a``).

    Returns
    -------
    Path of the file written.
    """
    v, f = _check(vertices, faces, str(path))
    n = None
    if normals is not None:
        n = np.asarray(normals, dtype=float)
        if n.shape != v.shape:
            raise PdeanimError(f"{path}: normals must have the vertices' shape {v.shape}, got {n.shape}")
    text = _obj_text(v, f, n, header=f"# pdeanim OBJ: {len(v)} vertices, {len(f)} faces\n")
    with atomic_output(path, force, mode="w") as fh:
        fh.write(text)
    return Path(path)


def write_obj_sequence(folder, animation, force: bool = False) -> Path:
    """Write every frame of an animation as ``frame_0000.obj``, ``frame_0001.obj``, ...

    Parameters
    ----------
    folder : str or Path
        Output folder, created atomically (it appears only when every frame is written).
    animation : pdeanim.animation.Animation
        Its F unique frames are written (no closing frame: frame F would equal frame 0).
    force : bool
        Replace an existing folder.

    Returns
    -------
    Path of the folder.
    """
    folder = Path(str(folder).rstrip("/\\") or ".")
    frames = animation.frames
    F = len(frames)
    _, f = _check(frames[0], animation.faces, str(folder))
    width = max(4, len(str(F - 1)))
    with atomic_directory(folder, force) as tmp:
        for k in range(F):
            header = (f"# pdeanim {animation.name}: frame {k} of {F}, t = {k / animation.fps:.9g} s, "
                      f"fps = {animation.fps:g}\n")
            (tmp / f"frame_{k:0{width}d}.obj").write_text(_obj_text(frames[k], f, header=header))
    return folder


def read_obj_vertices(path) -> np.ndarray:
    """The raw ``v`` lines of an OBJ, in file order (no merging, no re-indexing).

    Returns
    -------
    (V, 3) float64. Extra columns (``w`` or vertex colours) are ignored.
    """
    path = Path(path)
    try:
        text = path.read_text(errors="replace")
    except FileNotFoundError:
        raise PdeanimError(f"{path}: no such file") from None
    rows = []
    for lineno, line in enumerate(text.splitlines(), 1):
        if line.startswith("v ") or line.startswith("v\t"):
            parts = line.split()
            try:
                rows.append((float(parts[1]), float(parts[2]), float(parts[3])))
            except (IndexError, ValueError):
                raise PdeanimError(f"{path}:{lineno}: a 'v' line needs three numbers, got {line.strip()!r}") from None
    if not rows:
        raise PdeanimError(f"{path}: no 'v' lines: not an OBJ mesh")
    return np.array(rows, dtype=float)
