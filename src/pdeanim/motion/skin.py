"""Skinning: linear blend (LBS) and dual-quaternion (DQS) skinning, and proximity weights.

Both skin arbitrary points ``(V, 3)`` with ``k`` influences per point
(``indices (V, k)`` into the joints, ``weights (V, k)`` summing to one) and are
vectorised over frames. The skinning transform of joint ``j`` is
``M_j = G_j(pose) @ inv(G_j(rest))`` from the global joint transforms
(:meth:`Skeleton.fk`).

* LBS blends the matrices: ``x' = sum_i w_i M_i x``. Blending rotations
  linearly shrinks the cross-section at a bend and collapses it under twist
  ("candy wrapper"); Magnenat-Thalmann et al. 1988, Lewis et al. 2000.
* DQS (Kavan, Collins, Zara & O'Sullivan, I3D 2007 / TOG 2008) blends unit
  dual quaternions, sign-aligned to the first influence, and normalises: the
  result is always a rigid motion, so cross-sections keep their size.

A joint's transform drives the bone *from* that joint to its children, so
:func:`bone_weights` measures each point's distance to those segments.
"""

from __future__ import annotations

import numpy as np

from ..errors import PdeanimError
from .skeleton import matrix_to_quat, quat_conj, quat_mul

__all__ = ["skinning_matrices", "linear_blend_skinning", "dual_quaternion_skinning", "bone_weights",
           "segment_distance"]


def skinning_matrices(rest_globals, pose_globals) -> np.ndarray:
    """(F, J, 4, 4) ``G_pose @ inv(G_rest)``; ``rest_globals`` (J, 4, 4), ``pose_globals`` (F, J, 4, 4)."""
    rest = np.asarray(rest_globals, dtype=float)
    pose = np.asarray(pose_globals, dtype=float)
    if rest.ndim == 4:
        rest = rest[0]
    if pose.ndim == 3:
        pose = pose[None]
    if rest.shape[-2:] != (4, 4) or pose.shape[1:] != rest.shape:
        raise PdeanimError(f"skinning: rest globals (J, 4, 4) and pose globals (F, J, 4, 4) must agree; "
                           f"got {rest.shape} and {pose.shape}")
    return pose @ np.linalg.inv(rest)[None]


def _check(points, indices, weights, J):
    P = np.asarray(points, dtype=float)
    idx = np.asarray(indices, dtype=np.int64)
    w = np.asarray(weights, dtype=float)
    if P.ndim != 2 or P.shape[1] != 3:
        raise PdeanimError(f"skinning: points must be (V, 3), got {P.shape}")
    if idx.ndim == 1:
        idx, w = idx[:, None], w[:, None]
    if idx.shape != w.shape or idx.shape[0] != P.shape[0]:
        raise PdeanimError(f"skinning: indices {idx.shape} and weights {w.shape} must both be (V, k) with "
                           f"V = {P.shape[0]}")
    if idx.size and (idx.min() < 0 or idx.max() >= J):
        raise PdeanimError(f"skinning: bone indices must be in [0, {J}), got {idx.min()}..{idx.max()}")
    s = w.sum(axis=1, keepdims=True)
    if np.any(s <= 0):
        raise PdeanimError("skinning: every point needs a positive total weight")
    return P, idx, w / s


def linear_blend_skinning(points, indices, weights, rest_globals, pose_globals) -> np.ndarray:
    """LBS of ``points (V, 3)``; returns ``(F, V, 3)``."""
    M = skinning_matrices(rest_globals, pose_globals)
    P, idx, w = _check(points, indices, weights, M.shape[1])
    Mv = M[:, idx]  # (F, V, k, 4, 4)
    blend = np.einsum("vk,fvkab->fvab", w, Mv)
    return np.einsum("fvab,vb->fva", blend[..., :3, :3], P) + blend[..., :3, 3]


def _dual_quats(M):
    """Unit dual quaternions (real (…, 4), dual (…, 4)) of rigid transforms (…, 4, 4)."""
    qr = matrix_to_quat(M[..., :3, :3])
    t = np.concatenate([np.zeros(M.shape[:-2] + (1,)), M[..., :3, 3]], axis=-1)
    qd = 0.5 * quat_mul(t, qr)
    return qr, qd


def dual_quaternion_skinning(points, indices, weights, rest_globals, pose_globals) -> np.ndarray:
    """DQS of ``points (V, 3)``; returns ``(F, V, 3)``. The transforms must be rigid (no scale)."""
    M = skinning_matrices(rest_globals, pose_globals)
    P, idx, w = _check(points, indices, weights, M.shape[1])
    qr, qd = _dual_quats(M)  # (F, J, 4)
    r = qr[:, idx]  # (F, V, k, 4)
    d = qd[:, idx]
    # hemisphere alignment with the first influence (antipodality)
    sgn = np.sign(np.sum(r * r[:, :, :1], axis=-1))
    sgn[sgn == 0] = 1.0
    ww = w[None] * sgn
    br = np.einsum("fvk,fvkc->fvc", ww, r)
    bd = np.einsum("fvk,fvkc->fvc", ww, d)
    n = np.linalg.norm(br, axis=-1, keepdims=True)
    br, bd = br / n, bd / n
    # x' = R(br) x + 2 * vec(bd * conj(br)) (the dual part's orthogonal component drops out)
    w0, v = br[..., :1], br[..., 1:]
    x = P[None]
    xr = x + 2 * np.cross(v, np.cross(v, x) + w0 * x)
    t = 2 * quat_mul(bd, quat_conj(br))[..., 1:]
    return xr + t


def segment_distance(points, a, b) -> np.ndarray:
    """(V, S) distance from points ``(V, 3)`` to segments ``a[s]``–``b[s]`` (``(S, 3)`` each)."""
    P = np.asarray(points, dtype=float)[:, None, :]
    a = np.asarray(a, dtype=float)[None]
    b = np.asarray(b, dtype=float)[None]
    ab = b - a
    L2 = np.sum(ab * ab, axis=-1)
    t = np.clip(np.sum((P - a) * ab, axis=-1) / np.where(L2 > 0, L2, 1.0), 0.0, 1.0)
    return np.linalg.norm(P - (a + t[..., None] * ab), axis=-1)


def bone_weights(points, skeleton, k: int = 4, power: float = 4.0, falloff: float | None = None,
                 rest_positions=None):
    """Skin weights from bone proximity.

    Each joint's "bone" is the set of segments from it to its children (a point
    for a leaf). A point's weight for joint ``j`` is
    ``(1 + d_j / falloff) ** -power`` over its ``k`` nearest bones, normalised;
    ``d_j`` is the distance to the bone and ``falloff`` (default 5 % of the skeleton's
    height) sets how far an influence reaches: smooth in the point position, one
    at a bone, decaying smoothly away from it.

    Returns ``indices (V, k)`` and ``weights (V, k)``.
    """
    P = np.asarray(points, dtype=float)
    X = skeleton.rest_positions() if rest_positions is None else np.asarray(rest_positions, dtype=float)
    J = skeleton.n_joints
    k = int(min(k, J))
    if k < 1:
        raise PdeanimError(f"bone_weights: k must be >= 1, got {k}")
    if falloff is None:
        falloff = 0.05 * float(np.ptp(X[:, 1]) or 1.0)
    seg_a, seg_b, owner = [], [], []
    for j in range(J):
        kids = skeleton.children(j)
        if not kids:
            kids = [j]
        for c in kids:
            seg_a.append(X[j])
            seg_b.append(X[c])
            owner.append(j)
    d_seg = segment_distance(P, np.array(seg_a), np.array(seg_b))
    owner = np.array(owner)
    d = np.full((P.shape[0], J), np.inf)
    np.minimum.at(d.T, owner, d_seg.T)
    # bones of zero length (coincident joints) do not compete
    idx = np.argsort(d, axis=1)[:, :k]
    dk = np.take_along_axis(d, idx, axis=1)
    w = (1.0 + dk / falloff) ** (-power)
    w = w / w.sum(axis=1, keepdims=True)
    return idx, w
