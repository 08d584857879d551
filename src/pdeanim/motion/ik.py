"""Analytic two-bone inverse kinematics with a pole vector and a soft reach clamp.

The law of cosines on root-mid-end (hip-knee-ankle, shoulder-elbow-wrist)
places the middle joint; the bend plane is the plane through the root, the
target and a *pole* point, with the middle joint on the pole's side (Holden,
"Simple Two Joint IK", 2017). The reach ``d = |target - root|`` is clamped
softly on both ends:

* near full extension, beyond ``d_a = d_max - s`` (``s = softness * (l1 + l2)``),
  ``d' = d_a + s (1 - exp(-(d - d_a) / s))`` — C1 at ``d_a``, never reaching
  ``d_max``, so the knee never snaps straight ("knee pop") and its angular speed
  stays bounded;
* near full flexion, below ``d_b = d_min + s``, the mirror image, so the hinge
  never exceeds its flexion limit.

``d_max`` and ``d_min`` come from the hinge range of the middle joint
(:class:`~pdeanim.motion.skeleton.JointLimit`): 0 deg flexion (no
hyperextension) to e.g. 150 deg. Targets with ``d_b <= d <= d_a`` are reached
exactly; others are approached continuously and the end stops short along the
root-target line. The middle joint is always on the pole's side of the
root-target line, so the knee never flips.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import PdeanimError
from .skeleton import LIMBS, Skeleton, _as_matrices, axis_angle_matrix

__all__ = ["two_bone_ik", "soft_reach", "IKHandle", "solve_limb", "solve_ik"]

DEFAULT_SOFTNESS = 0.004


def soft_reach(d, l1, l2, softness=DEFAULT_SOFTNESS, min_flexion=0.0, max_flexion=np.deg2rad(150.0)):
    """Clamp reach distances ``d`` (any shape) softly to the range the hinge allows.

    Returns ``d'`` with ``d_min < d' < d_max``; ``d' = d`` on ``[d_min + s, d_max - s]``,
    C1 everywhere. ``d_max`` is the end distance at ``min_flexion`` (0 = straight),
    ``d_min`` the distance at ``max_flexion``.
    """
    d = np.asarray(d, dtype=float)
    dmax = np.sqrt(l1 * l1 + l2 * l2 + 2 * l1 * l2 * np.cos(min_flexion))
    dmin = np.sqrt(l1 * l1 + l2 * l2 + 2 * l1 * l2 * np.cos(max_flexion))
    s = softness * (l1 + l2)
    if s <= 0:
        return np.clip(d, dmin, dmax)
    if dmax - dmin < 2 * s:
        raise PdeanimError(f"soft_reach: softness {softness} is too large for the hinge range")
    da, db = dmax - s, dmin + s
    out = d.copy()
    hi = d > da
    out[hi] = da + s * (1 - np.exp(-(d[hi] - da) / s))
    lo = d < db
    out[lo] = db - s * (1 - np.exp(-(db - d[lo]) / s))
    return out


def _unit(v, fallback):
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    ok = n > 1e-12
    return np.where(ok, v / np.where(ok, n, 1.0), fallback)


def _two_bone(root, target, pole, l1, l2, softness, min_flexion, max_flexion, fallback_pole):
    a = np.atleast_2d(np.asarray(root, dtype=float))
    t = np.atleast_2d(np.asarray(target, dtype=float))
    p = np.broadcast_to(np.asarray(pole, dtype=float), t.shape)
    v = t - a
    d = np.linalg.norm(v, axis=-1)
    u = _unit(v, np.array([0.0, -1.0, 0.0]))
    dd = soft_reach(d, l1, l2, softness, min_flexion, max_flexion)
    fb = np.broadcast_to(np.asarray(fallback_pole, dtype=float), t.shape)
    w = p - a
    w = w - np.sum(w * u, axis=-1, keepdims=True) * u
    fbw = fb - np.sum(fb * u, axis=-1, keepdims=True) * u
    w = _unit(w, _unit(fbw, np.array([1.0, 0.0, 0.0])))
    cos_a = np.clip((l1 * l1 + dd * dd - l2 * l2) / (2 * l1 * dd), -1.0, 1.0)
    sin_a = np.sqrt(1 - cos_a * cos_a)
    mid = a + l1 * (cos_a[:, None] * u + sin_a[:, None] * w)
    end = a + dd[:, None] * u
    cos_k = np.clip((l1 * l1 + l2 * l2 - dd * dd) / (2 * l1 * l2), -1.0, 1.0)
    flex = np.pi - np.arccos(cos_k)
    return mid, end, flex, u, w, cos_a, sin_a


def two_bone_ik(root, target, pole, l1, l2, *, softness=DEFAULT_SOFTNESS, min_flexion=0.0,
                max_flexion=np.deg2rad(150.0), fallback_pole=(0.0, 0.0, 1.0)):
    """Positions of the middle and end joints of a two-bone chain.

    Parameters
    ----------
    root, target : (F, 3)
        Root joint (hip) and end-effector target (ankle), metres.
    pole : (F, 3) or (3,)
        A point on the side the middle joint (knee) should point to.
    l1, l2 : float
        Upper and lower bone lengths.
    softness : float
        Width of the soft clamp as a fraction of ``l1 + l2`` (0 = hard clamp).
    min_flexion, max_flexion : float
        Hinge range (radians); flexion = pi - interior angle at the middle joint.
    fallback_pole : (3,) or (F, 3)
        Direction used when the pole lies on the root-target line.

    Returns
    -------
    mid : (F, 3), end : (F, 3), flexion : (F,)
        ``end`` equals ``target`` wherever the target is inside the exact-reach band.
    """
    mid, end, flex, *_ = _two_bone(root, target, pole, l1, l2, softness, min_flexion, max_flexion,
                                   fallback_pole)
    return mid, end, flex


@dataclass
class IKHandle:
    """An end-effector goal.

    Parameters
    ----------
    end : str
        Effector joint (``"l_foot"``, ``"r_hand"`` ...), a key of the chain table.
    target : (F, 3)
        World position for the effector joint.
    pole : (F, 3) or (3,), optional
        World point the middle joint points to. Default: in front of (knees) or
        behind (elbows) the upper joint along the parent's rest bend direction.
    orientation : (F, 3, 3), optional
        World rotation for the effector (relative to rest). Default: keep the
        effector's world orientation from before the solve.
    """

    end: str
    target: np.ndarray
    pole: np.ndarray | None = None
    orientation: np.ndarray | None = None


def _rest_frame(h, d1):
    h = h - np.dot(h, d1) * d1
    h = h / np.linalg.norm(h)
    e2 = -d1
    return np.stack([h, e2, np.cross(h, e2)], axis=1)


def solve_limb(skeleton: Skeleton, rotations, root_translation, handle: IKHandle, *, chains=None,
               softness=DEFAULT_SOFTNESS):
    """Solve one two-bone chain; returns new local rotations ``(F, J, 3, 3)`` (a copy).

    The middle joint must carry a :class:`JointLimit` whose axis is perpendicular
    to both rest bones (true for the built-in knees and elbows).
    """
    chains = LIMBS if chains is None else chains
    if handle.end not in chains:
        raise PdeanimError(f"IK handle {handle.end!r}: no chain for it; chains exist for {sorted(chains)}")
    un, mn, en = chains[handle.end]
    ju, jm, je = skeleton.index(un), skeleton.index(mn), skeleton.index(en)
    lim = skeleton.limits.get(mn)
    if lim is None:
        raise PdeanimError(f"IK chain {handle.end!r}: middle joint {mn!r} has no hinge limit")
    R = np.array(_as_matrices(rotations), dtype=float)
    F = R.shape[0]
    G = skeleton.fk(R, root_translation)
    target = np.asarray(handle.target, dtype=float)
    if target.shape != (F, 3):
        raise PdeanimError(f"IK handle {handle.end!r}: target must be ({F}, 3), got {target.shape}")
    P = G[:, skeleton.parents[ju], :3, :3]
    a = G[:, ju, :3, 3]
    l1 = float(np.linalg.norm(skeleton.offsets[jm]))
    l2 = float(np.linalg.norm(skeleton.offsets[je]))
    d1 = skeleton.offsets[jm] / l1
    d2 = skeleton.offsets[je] / l2
    h = np.asarray(lim.axis, dtype=float)
    Fr = _rest_frame(h, d1)
    side = Fr[:, 2]  # rest direction the middle joint moves to when flexing
    if handle.pole is None:
        pole = a + np.einsum("fab,b->fa", P, side) * (l1 + l2)
    else:
        pole = np.broadcast_to(np.asarray(handle.pole, dtype=float), (F, 3))
    fallback = np.einsum("fab,b->fa", P, side)
    b, c, flex, u, w, ca, sa = _two_bone(a, target, pole, l1, l2, softness, lim.lo, lim.hi, fallback)
    ub = ca[:, None] * u + sa[:, None] * w
    e3 = -sa[:, None] * u + ca[:, None] * w  # pole side, orthogonal to the upper bone
    e2 = -ub
    e1 = np.cross(e2, e3)
    Fw = np.stack([e1, e2, e3], axis=-1)
    Gu = Fw @ Fr.T
    theta = flex
    hh = Fr[:, 0]
    theta0 = np.arctan2(np.dot(np.cross(d1, d2), hh), np.dot(d1, d2))
    Rm = axis_angle_matrix(hh, theta - theta0)
    old_end = G[:, je, :3, :3]
    end_rot = old_end if handle.orientation is None else np.asarray(handle.orientation, dtype=float)
    R[:, ju] = np.swapaxes(P, 1, 2) @ Gu
    R[:, jm] = Rm
    # rotations between the middle joint and the effector (none for the built-ins) are kept
    chain_to_end = []
    j = skeleton.parents[je]
    while j != jm:
        chain_to_end.append(j)
        j = skeleton.parents[j]
    Gm = Gu @ Rm
    for k in reversed(chain_to_end):
        Gm = Gm @ R[:, k]
    R[:, je] = np.swapaxes(Gm, 1, 2) @ end_rot
    return R


def solve_ik(skeleton: Skeleton, rotations, root_translation, handles, *, chains=None,
             softness=DEFAULT_SOFTNESS):
    """Solve several handles in turn (independent chains); returns ``(F, J, 3, 3)``."""
    R = np.array(_as_matrices(rotations), dtype=float)
    for hnd in handles:
        R = solve_limb(skeleton, R, root_translation, hnd, chains=chains, softness=softness)
    return R
