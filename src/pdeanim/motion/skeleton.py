"""Joint hierarchies, rotations and forward kinematics.

A :class:`Skeleton` is a tree of joints, each with a name, a parent index and
a *rest local offset* (the joint's position in its parent's frame when every
joint rotation is the identity). The rest pose is therefore "all local
rotations = identity"; a pose is a set of local rotations, one per joint, plus
a root translation. Forward kinematics composes, for every joint,

    G_j = G_parent(j) @ [[R_j, offset_j], [0, 1]],

and for the root ``G_root = [[R_root, offset_root + root_translation], [0, 1]]``.
Everything is vectorised over frames: rotations are ``(F, J, 3, 3)``
matrices (or ``(F, J, 4)`` unit quaternions ``(w, x, y, z)``) and results
``(F, J, 4, 4)``.

:func:`human_skeleton` builds the built-in person: metres, Y up, facing +Z,
standing on y = 0, about 1.75 m tall (joint heights from Winter's
anthropometric segment fractions of body height). Its joints map onto the CMU
MotionBuilder BVH names through :data:`CMU_NAMES`.

The small rotation toolkit (axis-angle, quaternions, slerp, minimal rotation
between directions) lives here too because every motion module needs it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import PdeanimError

__all__ = [
    "Skeleton",
    "JointLimit",
    "human_skeleton",
    "CMU_NAMES",
    "LIMBS",
    "axis_angle_matrix",
    "rotation_x",
    "rotation_y",
    "rotation_z",
    "quat_to_matrix",
    "matrix_to_quat",
    "quat_mul",
    "quat_conj",
    "quat_slerp",
    "quat_log",
    "quat_exp",
    "rotation_between",
    "rotation_vector",
]


# ---------------------------------------------------------------------------
# rotations
# ---------------------------------------------------------------------------


def axis_angle_matrix(axis, angle) -> np.ndarray:
    """Rotation matrices from axes ``(..., 3)`` and angles ``(...)`` (radians), Rodrigues."""
    axis = np.asarray(axis, dtype=float)
    angle = np.asarray(angle, dtype=float)
    axis, angle = np.broadcast_arrays(axis, angle[..., None])
    angle = angle[..., 0]
    n = np.linalg.norm(axis, axis=-1, keepdims=True)
    k = np.divide(axis, n, out=np.zeros_like(axis), where=n > 0)
    x, y, z = k[..., 0], k[..., 1], k[..., 2]
    c, s = np.cos(angle), np.sin(angle)
    C = 1.0 - c
    R = np.empty(angle.shape + (3, 3))
    R[..., 0, 0] = c + x * x * C
    R[..., 0, 1] = x * y * C - z * s
    R[..., 0, 2] = x * z * C + y * s
    R[..., 1, 0] = y * x * C + z * s
    R[..., 1, 1] = c + y * y * C
    R[..., 1, 2] = y * z * C - x * s
    R[..., 2, 0] = z * x * C - y * s
    R[..., 2, 1] = z * y * C + x * s
    R[..., 2, 2] = c + z * z * C
    return R


def rotation_vector(v) -> np.ndarray:
    """Rotation matrices from rotation vectors ``(..., 3)`` (axis times angle)."""
    v = np.asarray(v, dtype=float)
    return axis_angle_matrix(v, np.linalg.norm(v, axis=-1))


def _basis_rotation(angle, i):
    angle = np.asarray(angle, dtype=float)
    c, s = np.cos(angle), np.sin(angle)
    R = np.zeros(angle.shape + (3, 3))
    j, k = (i + 1) % 3, (i + 2) % 3
    R[..., i, i] = 1.0
    R[..., j, j] = c
    R[..., k, k] = c
    R[..., k, j] = s
    R[..., j, k] = -s
    return R


def rotation_x(angle) -> np.ndarray:
    """Rotation about +X by ``angle`` (radians), shape ``angle.shape + (3, 3)``."""
    return _basis_rotation(angle, 0)


def rotation_y(angle) -> np.ndarray:
    """Rotation about +Y by ``angle`` (radians)."""
    return _basis_rotation(angle, 1)


def rotation_z(angle) -> np.ndarray:
    """Rotation about +Z by ``angle`` (radians)."""
    return _basis_rotation(angle, 2)


def quat_to_matrix(q) -> np.ndarray:
    """Unit quaternions ``(..., 4)`` as ``(w, x, y, z)`` to rotation matrices ``(..., 3, 3)``."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - w * z)
    R[..., 0, 2] = 2 * (x * z + w * y)
    R[..., 1, 0] = 2 * (x * y + w * z)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - w * x)
    R[..., 2, 0] = 2 * (x * z - w * y)
    R[..., 2, 1] = 2 * (y * z + w * x)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def matrix_to_quat(R) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` to unit quaternions ``(..., 4)`` with w >= 0.

    Uses the numerically stable branch on the largest of ``w, x, y, z``.
    """
    R = np.asarray(R, dtype=float)
    m = R.reshape(-1, 3, 3)
    tr = np.trace(m, axis1=1, axis2=2)
    cand = np.stack([tr, m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]], axis=1)
    best = np.argmax(cand, axis=1)
    q = np.empty((m.shape[0], 4))
    for b in range(4):
        sel = best == b
        if not np.any(sel):
            continue
        a = m[sel]
        if b == 0:
            s = np.sqrt(1.0 + tr[sel]) * 2
            q[sel] = np.stack([0.25 * s, (a[:, 2, 1] - a[:, 1, 2]) / s, (a[:, 0, 2] - a[:, 2, 0]) / s,
                               (a[:, 1, 0] - a[:, 0, 1]) / s], axis=1)
        elif b == 1:
            s = np.sqrt(1.0 + a[:, 0, 0] - a[:, 1, 1] - a[:, 2, 2]) * 2
            q[sel] = np.stack([(a[:, 2, 1] - a[:, 1, 2]) / s, 0.25 * s, (a[:, 0, 1] + a[:, 1, 0]) / s,
                               (a[:, 0, 2] + a[:, 2, 0]) / s], axis=1)
        elif b == 2:
            s = np.sqrt(1.0 + a[:, 1, 1] - a[:, 0, 0] - a[:, 2, 2]) * 2
            q[sel] = np.stack([(a[:, 0, 2] - a[:, 2, 0]) / s, (a[:, 0, 1] + a[:, 1, 0]) / s, 0.25 * s,
                               (a[:, 1, 2] + a[:, 2, 1]) / s], axis=1)
        else:
            s = np.sqrt(1.0 + a[:, 2, 2] - a[:, 0, 0] - a[:, 1, 1]) * 2
            q[sel] = np.stack([(a[:, 1, 0] - a[:, 0, 1]) / s, (a[:, 0, 2] + a[:, 2, 0]) / s,
                               (a[:, 1, 2] + a[:, 2, 1]) / s, 0.25 * s], axis=1)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q[q[:, 0] < 0] *= -1
    return q.reshape(R.shape[:-2] + (4,))


def quat_mul(a, b) -> np.ndarray:
    """Hamilton product ``a * b`` of quaternions ``(..., 4)``."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ], axis=-1)


def quat_conj(q) -> np.ndarray:
    """Conjugate (inverse of a unit quaternion)."""
    q = np.array(q, dtype=float)
    q[..., 1:] *= -1
    return q


def quat_log(q) -> np.ndarray:
    """Rotation vectors ``(..., 3)`` (axis times angle) of unit quaternions ``(..., 4)``."""
    q = np.asarray(q, dtype=float)
    q = np.where(q[..., :1] < 0, -q, q)
    v = q[..., 1:]
    s = np.linalg.norm(v, axis=-1)
    ang = 2 * np.arctan2(s, q[..., 0])
    # ang / s -> 2 / w as s -> 0
    f = np.where(s > 1e-12, ang / np.where(s > 1e-12, s, 1.0), 2.0 / np.maximum(q[..., 0], 1e-300))
    return v * f[..., None]


def quat_exp(r) -> np.ndarray:
    """Unit quaternions of rotation vectors ``(..., 3)``."""
    r = np.asarray(r, dtype=float)
    a = np.linalg.norm(r, axis=-1)
    h = 0.5 * a
    # sin(h)/a -> 1/2 as a -> 0
    f = np.where(a > 1e-12, np.sin(h) / np.where(a > 1e-12, a, 1.0), 0.5 - a * a / 48.0)
    return np.concatenate([np.cos(h)[..., None], r * f[..., None]], axis=-1)


def quat_slerp(a, b, t) -> np.ndarray:
    """Spherical interpolation from ``a`` (t = 0) to ``b`` (t = 1), the short way round."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    t = np.asarray(t, dtype=float)
    d = np.sum(a * b, axis=-1, keepdims=True)
    b = np.where(d < 0, -b, b)
    rel = quat_mul(quat_conj(a), b)
    return quat_mul(a, quat_exp(quat_log(rel) * t[..., None]))


def rotation_between(a, b) -> np.ndarray:
    """The minimal rotation taking direction ``a`` to direction ``b`` (both ``(..., 3)``).

    Antiparallel inputs rotate by pi about an axis perpendicular to ``a``.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    a, b = np.broadcast_arrays(a, b)
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    axis = np.cross(a, b)
    s = np.linalg.norm(axis, axis=-1)
    c = np.sum(a * b, axis=-1)
    ang = np.arctan2(s, c)
    # antiparallel: any perpendicular axis
    perp = np.cross(a, np.array([1.0, 0.0, 0.0]))
    small = np.linalg.norm(perp, axis=-1) < 1e-6
    perp = np.where(small[..., None], np.cross(a, np.array([0.0, 1.0, 0.0])), perp)
    axis = np.where((s < 1e-12)[..., None], perp, axis)
    return axis_angle_matrix(axis, ang)


def _as_matrices(rotations, F_J=None) -> np.ndarray:
    r = np.asarray(rotations, dtype=float)
    if r.shape[-1] == 4:
        return quat_to_matrix(r)
    if r.shape[-2:] == (3, 3):
        return r
    raise PdeanimError(f"rotations must be (..., 3, 3) matrices or (..., 4) quaternions, got shape {r.shape}")


# ---------------------------------------------------------------------------
# skeleton
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class JointLimit:
    """A hinge joint: rotation about ``axis`` (joint-local, unit) by an angle in [lo, hi] radians.

    For the built-in skeleton the knee's axis is +X and the elbow's is -X, so that
    positive angles are *flexion* in both (shin goes back, forearm goes forward).
    """

    axis: tuple
    lo: float
    hi: float


@dataclass
class Skeleton:
    """A joint hierarchy with a rest pose.

    Parameters
    ----------
    names : list of str, length J
        Joint names, unique.
    parents : (J,) int
        Parent index per joint, ``-1`` for the root (joint 0). Parents precede children.
    offsets : (J, 3) float
        Rest local offset of each joint in its parent's frame (metres for humans);
        the root's offset is its rest position.
    limits : dict name -> JointLimit
        Hinge ranges (knees, elbows).
    """

    names: list
    parents: np.ndarray
    offsets: np.ndarray
    limits: dict = field(default_factory=dict)

    def __post_init__(self):
        self.names = list(self.names)
        self.parents = np.asarray(self.parents, dtype=np.int64)
        self.offsets = np.asarray(self.offsets, dtype=float)
        J = len(self.names)
        if self.parents.shape != (J,) or self.offsets.shape != (J, 3):
            raise PdeanimError(
                f"Skeleton: names ({J}), parents {self.parents.shape} and offsets {self.offsets.shape} "
                "must have J, (J,) and (J, 3) entries")
        if len(set(self.names)) != J:
            dup = sorted({n for n in self.names if self.names.count(n) > 1})
            raise PdeanimError(f"Skeleton: joint names must be unique, repeated: {dup}")
        if J == 0 or self.parents[0] != -1:
            raise PdeanimError("Skeleton: joint 0 must be the root (parent -1)")
        for j in range(1, J):
            if not (0 <= self.parents[j] < j):
                raise PdeanimError(
                    f"Skeleton: joint {j} ({self.names[j]!r}) has parent {self.parents[j]}; "
                    "parents must precede their children and only joint 0 may be a root")
        self._index = {n: i for i, n in enumerate(self.names)}

    # -- lookup -------------------------------------------------------------
    @property
    def n_joints(self) -> int:
        return len(self.names)

    def index(self, name) -> int:
        """Index of joint ``name`` (an int passes through)."""
        if isinstance(name, (int, np.integer)):
            return int(name)
        try:
            return self._index[name]
        except KeyError:
            raise PdeanimError(f"unknown joint {name!r}; the skeleton has: {', '.join(self.names)}") from None

    def children(self, j) -> list:
        j = self.index(j)
        return [int(c) for c in np.nonzero(self.parents == j)[0]]

    @property
    def bone_lengths(self) -> np.ndarray:
        """(J,) rest distance of each joint from its parent (0 for the root)."""
        L = np.linalg.norm(self.offsets, axis=1)
        L[0] = 0.0
        return L

    def scaled(self, factor: float) -> "Skeleton":
        """A copy with every offset multiplied by ``factor``."""
        return Skeleton(self.names, self.parents.copy(), self.offsets * factor, dict(self.limits))

    # -- poses --------------------------------------------------------------
    def rest_rotations(self, frames: int = 1) -> np.ndarray:
        """Identity local rotations ``(frames, J, 3, 3)``."""
        return np.broadcast_to(np.eye(3), (frames, self.n_joints, 3, 3)).copy()

    def rest_positions(self) -> np.ndarray:
        """(J, 3) global joint positions in the rest pose."""
        return self.fk(self.rest_rotations(1))[0, :, :3, 3]

    def fk(self, rotations, root_translation=None, local_translations=None) -> np.ndarray:
        """Forward kinematics.

        Parameters
        ----------
        rotations : (F, J, 3, 3) or (F, J, 4)
            Local joint rotations (matrices or unit quaternions ``w, x, y, z``).
        root_translation : (F, 3), optional
            Added to the root's rest offset. Default zero.
        local_translations : (F, J, 3), optional
            Per-frame local offsets replacing the rest offsets (BVH position
            channels on non-root joints). Default: the rest offsets.

        Returns
        -------
        (F, J, 4, 4) global joint transforms.
        """
        R = _as_matrices(rotations)
        if R.ndim != 4 or R.shape[1] != self.n_joints:
            raise PdeanimError(
                f"fk: rotations must have shape (F, {self.n_joints}, 3, 3) or (F, {self.n_joints}, 4), "
                f"got {np.shape(rotations)}")
        F, J = R.shape[:2]
        off = np.broadcast_to(self.offsets, (F, J, 3)) if local_translations is None else \
            np.asarray(local_translations, dtype=float)
        if off.shape != (F, J, 3):
            raise PdeanimError(f"fk: local_translations must be ({F}, {J}, 3), got {off.shape}")
        G = np.zeros((F, J, 4, 4))
        G[..., 3, 3] = 1.0
        root = off[:, 0].copy()
        if root_translation is not None:
            t = np.asarray(root_translation, dtype=float)
            if t.shape != (F, 3):
                raise PdeanimError(f"fk: root_translation must be ({F}, 3), got {t.shape}")
            root = root + t
        G[:, 0, :3, :3] = R[:, 0]
        G[:, 0, :3, 3] = root
        for j in range(1, J):
            p = self.parents[j]
            Gp = G[:, p]
            G[:, j, :3, :3] = Gp[:, :3, :3] @ R[:, j]
            G[:, j, :3, 3] = np.einsum("fab,fb->fa", Gp[:, :3, :3], off[:, j]) + Gp[:, :3, 3]
        return G

    def positions(self, rotations, root_translation=None) -> np.ndarray:
        """(F, J, 3) global joint positions (FK translations)."""
        return self.fk(rotations, root_translation)[..., :3, 3]

    # -- limits -------------------------------------------------------------
    def hinge_angles(self, rotations, joint) -> np.ndarray:
        """(F,) signed angle of ``joint``'s local rotation about its hinge axis (swing-twist twist part)."""
        j = self.index(joint)
        lim = self.limits.get(self.names[j])
        if lim is None:
            raise PdeanimError(f"joint {self.names[j]!r} has no hinge limit; hinges: {sorted(self.limits)}")
        q = matrix_to_quat(_as_matrices(rotations)[:, j])
        ax = np.asarray(lim.axis, dtype=float)
        proj = q[:, 1:] @ ax
        return 2 * np.arctan2(proj, q[:, 0])

    def apply_limits(self, rotations) -> np.ndarray:
        """Project every hinge joint's rotation onto its axis and clamp it to the range.

        Returns a copy of ``rotations`` as matrices ``(F, J, 3, 3)``.
        """
        R = np.array(_as_matrices(rotations), dtype=float)
        for name, lim in self.limits.items():
            j = self.index(name)
            ang = np.clip(self.hinge_angles(R, j), lim.lo, lim.hi)
            R[:, j] = axis_angle_matrix(np.asarray(lim.axis, dtype=float), ang)
        return R


# ---------------------------------------------------------------------------
# the built-in human
# ---------------------------------------------------------------------------

#: Our joint name -> CMU MotionBuilder BVH name (the names in CMU 12_03 and cmu_mb.mhskel).
CMU_NAMES = {
    "hips": "Hips",
    "spine": "Spine",
    "chest": "Spine1",
    "neck": "Neck1",
    "head": "Head",
    "l_shoulder": "LeftShoulder",
    "l_upper_arm": "LeftArm",
    "l_forearm": "LeftForeArm",
    "l_hand": "LeftHand",
    "r_shoulder": "RightShoulder",
    "r_upper_arm": "RightArm",
    "r_forearm": "RightForeArm",
    "r_hand": "RightHand",
    "l_thigh": "LeftUpLeg",
    "l_shin": "LeftLeg",
    "l_foot": "LeftFoot",
    "l_toe": "LeftToeBase",
    "r_thigh": "RightUpLeg",
    "r_shin": "RightLeg",
    "r_foot": "RightFoot",
    "r_toe": "RightToeBase",
}

#: IK chains of the built-in human: end effector -> (upper, lower, end).
LIMBS = {
    "l_foot": ("l_thigh", "l_shin", "l_foot"),
    "r_foot": ("r_thigh", "r_shin", "r_foot"),
    "l_hand": ("l_upper_arm", "l_forearm", "l_hand"),
    "r_hand": ("r_upper_arm", "r_forearm", "r_hand"),
}

# Global rest positions as fractions of body height H (Winter, "Biomechanics and Motor
# Control of Human Movement", segment-length fractions): hip joint 0.530 H, knee 0.285 H,
# ankle 0.039 H, shoulder 0.818 H, elbow 0.630 H, wrist 0.485 H, foot length 0.152 H.
# Arms hang straight down beside the body, legs straight, feet flat on y = 0.
_HUMAN = [
    # name, parent, (x, y, z) / H
    ("hips", None, (0.0, 0.575, 0.0)),
    ("spine", "hips", (0.0, 0.620, -0.005)),
    ("chest", "spine", (0.0, 0.720, -0.005)),
    ("neck", "chest", (0.0, 0.830, -0.010)),
    ("head", "neck", (0.0, 0.880, 0.000)),
    ("head_end", "head", (0.0, 1.000, 0.000)),
    ("l_shoulder", "chest", (0.020, 0.800, -0.010)),
    ("l_upper_arm", "l_shoulder", (0.125, 0.815, -0.010)),
    ("l_forearm", "l_upper_arm", (0.125, 0.630, -0.010)),
    ("l_hand", "l_forearm", (0.125, 0.485, -0.010)),
    ("l_hand_end", "l_hand", (0.125, 0.380, -0.010)),
    ("r_shoulder", "chest", (-0.020, 0.800, -0.010)),
    ("r_upper_arm", "r_shoulder", (-0.125, 0.815, -0.010)),
    ("r_forearm", "r_upper_arm", (-0.125, 0.630, -0.010)),
    ("r_hand", "r_forearm", (-0.125, 0.485, -0.010)),
    ("r_hand_end", "r_hand", (-0.125, 0.380, -0.010)),
    ("l_thigh", "hips", (0.052, 0.530, 0.0)),
    ("l_shin", "l_thigh", (0.052, 0.285, 0.0)),
    ("l_foot", "l_shin", (0.052, 0.039, 0.0)),
    ("l_toe", "l_foot", (0.052, 0.012, 0.085)),
    ("l_toe_end", "l_toe", (0.052, 0.000, 0.122)),
    ("l_heel", "l_foot", (0.052, 0.000, -0.030)),
    ("r_thigh", "hips", (-0.052, 0.530, 0.0)),
    ("r_shin", "r_thigh", (-0.052, 0.285, 0.0)),
    ("r_foot", "r_shin", (-0.052, 0.039, 0.0)),
    ("r_toe", "r_foot", (-0.052, 0.012, 0.085)),
    ("r_toe_end", "r_toe", (-0.052, 0.000, 0.122)),
    ("r_heel", "r_foot", (-0.052, 0.000, -0.030)),
]

#: Sole points of each foot of the built-in human (for contact, skate and penetration).
SOLE_JOINTS = {"l": ("l_heel", "l_toe_end"), "r": ("r_heel", "r_toe_end")}


def human_skeleton(height: float = 1.75) -> Skeleton:
    """The built-in human: metres, Y up, facing +Z, feet flat on y = 0.

    Joints (28): ``hips`` (root, pelvis), ``spine``, ``chest``, ``neck``, ``head``,
    ``head_end``; per side ``{l,r}_shoulder`` (clavicle), ``_upper_arm`` (shoulder joint),
    ``_forearm`` (elbow), ``_hand`` (wrist), ``_hand_end``; ``_thigh`` (hip joint),
    ``_shin`` (knee), ``_foot`` (ankle), ``_toe`` (ball of the foot), ``_toe_end`` and
    ``_heel`` (sole points on y = 0). Left is +X. The rest pose has the arms hanging
    down and the legs straight, so a rest leg is fully extended.

    Parameters
    ----------
    height : float
        Standing height in metres (top of ``head_end``); everything scales with it.
    """
    if not (np.isfinite(height) and 0.3 < height < 3.0):
        raise PdeanimError(f"human_skeleton: height must be between 0.3 and 3 m, got {height}")
    names = [n for n, _, _ in _HUMAN]
    idx = {n: i for i, n in enumerate(names)}
    glob = np.array([p for _, _, p in _HUMAN], dtype=float) * height
    parents = np.array([-1 if p is None else idx[p] for _, p, _ in _HUMAN])
    offsets = glob.copy()
    offsets[1:] = glob[1:] - glob[parents[1:]]
    lim = {
        "l_shin": JointLimit((1.0, 0.0, 0.0), 0.0, np.deg2rad(150.0)),
        "r_shin": JointLimit((1.0, 0.0, 0.0), 0.0, np.deg2rad(150.0)),
        "l_forearm": JointLimit((-1.0, 0.0, 0.0), 0.0, np.deg2rad(145.0)),
        "r_forearm": JointLimit((-1.0, 0.0, 0.0), 0.0, np.deg2rad(145.0)),
    }
    return Skeleton(names, parents, offsets, lim)


class PoseSequenceFK:
    """Joint positions and transforms of a cycle that has ``skeleton``, ``rotations``,
    ``root_translation`` (the stored frames) and ``evaluate(times)`` (any time).

    Shared by procedural gait cycles and motion-capture cycles.
    """

    def positions(self, times=None) -> np.ndarray:
        """(F, J, 3) joint positions at the stored frames (or at ``times``)."""
        return self.fk(times)[..., :3, 3]

    def fk(self, times=None) -> np.ndarray:
        """(F, J, 4, 4) global joint transforms at the stored frames (or at ``times``)."""
        if times is None:
            return self.skeleton.fk(self.rotations, self.root_translation)
        e = self.evaluate(times)
        return self.skeleton.fk(e["rotations"], e["root_translation"])
