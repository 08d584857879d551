"""Quality of a transferred animation, computed from vertex positions only.

Per frame, against frame 0 (the rest pose the transfer was bound on):

* ``flipped``: triangles whose normal turned by more than 90° from its rest
  normal (degenerate rest triangles are not counted);
* ``stretch_max`` / ``stretch_mean``: edge-length change |l / l0 − 1| over the
  unique edges;
* ``volume_change``: (V_t − V_0) / V_0 of the enclosed signed volume, for a
  closed mesh (every edge of the welded mesh on exactly two faces) — None
  otherwise;
* ``jump_max``: the largest difference of displacement between the two ends of
  an edge, in mesh units, and ``jump_max_rel`` the same over the rest edge
  length (a tear shows as a jump much larger than the edge).
"""

from __future__ import annotations

import numpy as np


def unique_edges(faces) -> np.ndarray:
    """(nE, 2) unique undirected edges of a triangle mesh."""
    f = np.asarray(faces, dtype=np.int64)
    e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    return np.unique(e, axis=0)


def face_normals(vertices, faces) -> np.ndarray:
    """Unnormalised face normals (nF, 3) (length = twice the area)."""
    t = vertices[faces]
    return np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])


def signed_volume(vertices, faces) -> float:
    """Enclosed volume by the divergence theorem (positive for outward faces)."""
    t = vertices[faces]
    return float(np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])).sum() / 6.0)


def _closed(vertices, faces) -> bool:
    from ..extract.load import is_closed, weld

    W = weld(vertices, faces)
    return len(W.faces) > 0 and is_closed(W.faces)


def transfer_quality(frames, faces, rest=None, closed=None) -> dict:
    """Per-frame transfer-quality measures and their worst values.

    Parameters
    ----------
    frames : (F, V, 3) float   the transferred animation
    faces : (nF, 3) int
    rest : (V, 3) float, optional   reference pose (default frames[0])
    closed : bool, optional   whether to report volume (default: test the welded mesh)

    Returns
    -------
    dict with per-frame lists ``flipped``, ``stretch_max``, ``stretch_mean``,
    ``volume_change`` (or None), ``jump_max``, ``jump_max_rel`` and a
    ``summary`` of their maxima (absolute values for the volume).
    """
    frames = np.asarray(frames, dtype=float)
    faces = np.asarray(faces, dtype=np.int64)
    rest = frames[0] if rest is None else np.asarray(rest, dtype=float)
    n0 = face_normals(rest, faces)
    a0 = np.linalg.norm(n0, axis=1)
    valid = a0 > 1e-12 * max(float(a0.max()), 1e-300)
    E = unique_edges(faces)
    l0 = np.linalg.norm(rest[E[:, 0]] - rest[E[:, 1]], axis=1)
    ok_e = l0 > 0
    if closed is None:
        closed = _closed(rest, faces)
    v0 = signed_volume(rest, faces) if closed else None
    out = {"flipped": [], "stretch_max": [], "stretch_mean": [], "volume_change": [] if closed else None,
           "jump_max": [], "jump_max_rel": []}
    for X in frames:
        n = face_normals(X, faces)
        out["flipped"].append(int(((np.einsum("ij,ij->i", n, n0) < 0) & valid).sum()))
        le = np.linalg.norm(X[E[:, 0]] - X[E[:, 1]], axis=1)
        st = np.abs(le[ok_e] / l0[ok_e] - 1.0)
        out["stretch_max"].append(float(st.max()) if st.size else 0.0)
        out["stretch_mean"].append(float(st.mean()) if st.size else 0.0)
        if closed:
            out["volume_change"].append((signed_volume(X, faces) - v0) / v0 if v0 else 0.0)
        d = X - rest
        jump = np.linalg.norm(d[E[:, 0]] - d[E[:, 1]], axis=1)
        out["jump_max"].append(float(jump.max()) if jump.size else 0.0)
        out["jump_max_rel"].append(float((jump[ok_e] / l0[ok_e]).max()) if ok_e.any() else 0.0)
    out["summary"] = {
        "frames": int(len(frames)),
        "flipped_max": int(max(out["flipped"])),
        "stretch_max": float(max(out["stretch_max"])),
        "volume_change_max": None if not closed else float(np.max(np.abs(out["volume_change"]))),
        "jump_max": float(max(out["jump_max"])),
        "jump_max_rel": float(max(out["jump_max_rel"])),
        "closed": bool(closed),
    }
    return out
