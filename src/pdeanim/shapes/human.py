"""The built-in mannequin: a PDE person that needs no input.

Torso with head (one chain of six order-4 patches, crotch to crown), two arms and
two legs (four patches each) blended to the torso at the shoulders and hips —
their first boundary curve is drawn on the torso surface and re-evaluated on
the moved torso every frame — and two feet (three patches each, flat soles on
y = 0, bound rigidly to the foot bones so a planted foot neither slides nor
sinks). Metres, Y up, facing +Z, feet on y = 0, 1.75 m tall, built around the
joints of :func:`pdeanim.motion.skeleton.human_skeleton` so every limb's cross
sections are centred on its bones.

>>> from pdeanim.shapes.human import mannequin
>>> body = mannequin()
>>> [p.name for p in body.parts]
['torso', 'l_arm', 'r_arm', 'l_leg', 'r_leg', 'l_foot', 'r_foot']
>>> round(float(body.rest_vertices()[:, 1].max()), 2)
1.75
"""

from __future__ import annotations

import numpy as np

from ..errors import PdeanimError
from ..motion.human_body import BatchSolver, BodyPart, HumanBody, proximity_weights

__all__ = ["mannequin", "section", "MANNEQUIN_K"]

MANNEQUIN_K = 40
_X, _Y, _Z = np.eye(3)


def section(centre, e1, e2, a, b, K, exponent=1.0):
    """(K, 3) closed curve ``c + a f(cos t) e1 + b f(sin t) e2``, t_j = 2πj/K, f(x) = sign(x)|x|^exponent."""
    t = 2 * np.pi * np.arange(K) / K
    c, s = np.cos(t), np.sin(t)
    if exponent != 1.0:
        c = np.sign(c) * np.abs(c) ** exponent
        s = np.sign(s) * np.abs(s) ** exponent
    return np.asarray(centre, float) + a * c[:, None] * np.asarray(e1, float) + b * s[:, None] * np.asarray(e2, float)


def _c1(curves):
    """Make every shared curve of a chain the midpoint of its neighbours (C1 joins)."""
    for k in range(3, len(curves) - 1, 3):
        curves[k] = 0.5 * (curves[k - 1] + curves[k + 1])
    return curves


def _torso(h, K):
    # (y, half-width x, half-depth z, z centre) from crotch to crown, metres for h = 1.75
    rows = [
        (0.850, 0.000, 0.000, 0.000),
        (0.850, 0.115, 0.080, 0.000),
        (0.885, 0.172, 0.112, 0.000),
        (0.950, 0.178, 0.118, 0.000),
        (1.015, 0.172, 0.114, 0.000),
        (1.060, 0.150, 0.100, 0.005),
        (1.100, 0.145, 0.098, 0.005),
        (1.140, 0.150, 0.102, 0.005),
        (1.220, 0.160, 0.112, 0.005),
        (1.300, 0.165, 0.115, 0.000),
        (1.360, 0.170, 0.110, -0.005),
        (1.420, 0.172, 0.090, -0.010),
        (1.452, 0.100, 0.070, -0.012),
        (1.470, 0.060, 0.056, -0.012),
        (1.515, 0.055, 0.055, -0.008),
        (1.560, 0.068, 0.080, 0.008),
        (1.645, 0.085, 0.102, 0.010),
        (1.750, 0.055, 0.068, 0.005),
        (1.750, 0.000, 0.000, 0.005),
    ]
    f = h / 1.75
    return _c1(np.stack([section((0, y * f, cz * f), _X, _Z, a * f, b * f, K) for y, a, b, cz in rows]))


def _arm(h, K, side):
    """Left arm curves (mirrored for the right); curve 0 is a placeholder for the blend curve."""
    f = h / 1.75
    x0 = 0.125 * h  # the skeleton's shoulder / elbow / wrist x
    dg = (_X + _Y) / np.sqrt(2)
    cur = [
        section((0.170 * f, 1.370 * f, -0.010 * f), _Y, _Z, 0.040 * f, 0.045 * f, K),  # placeholder (blend)
        section((0.200 * f, 1.368 * f, -0.010 * f), _Y, _Z, 0.046 * f, 0.048 * f, K),
        section((x0 + 0.003 * f, 1.340 * f, -0.010 * f), dg, _Z, 0.047 * f, 0.048 * f, K),
        section((x0, 1.285 * f, -0.010 * f), _X, _Z, 0.045 * f, 0.047 * f, K),
    ]
    arm_rows = [  # (y, a (x), b (z)) below the shoulder
        (1.220, 0.043, 0.044), (1.160, 0.038, 0.039), (1.103, 0.034, 0.036),
        (1.040, 0.036, 0.038), (0.950, 0.030, 0.032), (0.860, 0.022, 0.028),
        (0.800, 0.016, 0.044), (0.725, 0.014, 0.038), (0.675, 0.000, 0.000),
    ]
    cur += [section((x0, y * f, -0.010 * f), _X, _Z, a * f, b * f, K) for y, a, b in arm_rows]
    c = _c1(np.stack(cur))
    if side == "r":
        c = c * np.array([-1.0, 1.0, 1.0])
    return c


def _leg(h, K, side):
    f = h / 1.75
    x0 = 0.052 * h
    rows = [  # (y, a, b, z centre); row 0 is the ring projected onto the pelvis for the blend
        (0.840, 0.072, 0.085, 0.000),
        (0.800, 0.078, 0.088, 0.000),
        (0.760, 0.077, 0.086, 0.000),
        (0.700, 0.074, 0.082, 0.000),
        (0.640, 0.068, 0.075, 0.000),
        (0.565, 0.058, 0.062, 0.000),
        (0.500, 0.050, 0.054, 0.000),
        (0.435, 0.050, 0.056, -0.005),
        (0.330, 0.052, 0.060, -0.012),
        (0.200, 0.040, 0.044, -0.008),
        (0.105, 0.033, 0.036, -0.004),
        (0.075, 0.028, 0.030, 0.000),
        (0.050, 0.000, 0.000, 0.000),
    ]
    c = np.stack([section((x0, y * f, cz * f), _X, _Z, a * f, b * f, K) for y, a, b, cz in rows])
    c = _c1(c)
    if side == "r":
        c = c * np.array([-1.0, 1.0, 1.0])
    return c


def _foot(h, K, side):
    """Foot curves: sections in planes z = const, heel to toe, flat sole on y = 0.

    Behind the heel joint (the heel-rocker pivot of the gait, z = -0.030 h) the
    sole rises at 30 degrees, so rotating the foot toe-up about the heel by up to
    30 degrees never takes a sole point below the floor.
    """
    f = h / 1.75
    x0 = 0.052 * h
    z_heel = -0.030 * h
    rows = [  # (z, half-width, top height); row 3 is the heel pivot section
        (-0.075, 0.000, 0.058),
        (-0.074, 0.022, 0.060),
        (-0.062, 0.032, 0.080),
        (z_heel / f, 0.035, 0.090),
        (0.000, 0.037, 0.100),
        (0.050, 0.041, 0.085),
        (0.100, 0.045, 0.062),
        (0.150, 0.046, 0.046),
        (0.200, 0.038, 0.032),
        (0.222, 0.000, 0.020),
    ]
    slope = np.tan(np.deg2rad(32.0))
    cur = []
    for z, a, top in rows:
        z = z * f
        bottom = slope * max(0.0, z_heel - z)
        top = max(top * f, bottom + 0.02 * f)
        half = (top - bottom) / 2
        centre = (x0 + 0.004 * f * (z > 0), bottom + half, z)
        if a == 0.0:
            cur.append(np.tile(centre, (K, 1)))
        else:
            cur.append(section(centre, _X, _Y, a * f, half, K, 0.55))
    c = np.stack(cur)
    # C1 at the mid-foot join only: the heel-pivot section (3) must keep its sole point on y = 0
    c[6] = 0.5 * (c[5] + c[7])
    if side == "r":
        c = c * np.array([-1.0, 1.0, 1.0])
    return c


def _foot_weights(sk, foot, side, blend=0.025):
    """Foot points on the foot bone, toe points (ahead of the ball) on the toe bone.

    The blend zone lies *behind* the ball: when the heel rises about the ball
    (toe-off) the foot bone lifts those points and the toe bone keeps them on
    the floor, so their blend never goes below it.
    """
    zb = sk.rest_positions()[sk.index(f"{side}_toe"), 2]
    w_toe = np.clip((foot[..., 2] - (zb - blend * sk.rest_positions()[sk.index("head_end"), 1] / 1.75))
                    / (blend * sk.rest_positions()[sk.index("head_end"), 1] / 1.75), 0.0, 1.0)
    j = np.zeros(foot.shape[:2] + (4,), np.int64)
    w = np.zeros(foot.shape[:2] + (4,))
    j[..., 0], j[..., 1] = sk.index(f"{side}_foot"), sk.index(f"{side}_toe")
    j[..., 2:] = sk.index(f"{side}_foot")
    w[..., 0], w[..., 1] = 1.0 - w_toe, w_toe
    return j, w


def _project_up(solver, patch_curves, ring, u0=0.45, v0=0.0):
    """(K, 2) (u, v) on a torso patch directly above each ring point (same x, z), by Gauss-Newton."""
    K = ring.shape[0]
    uv = np.tile([u0, v0], (K, 1)).astype(float)
    # start from the best of a coarse grid
    us = np.linspace(0.02, 0.98, 49)
    vs = 2 * np.pi * np.arange(120) / 120
    X = BatchSolver(2, 1.0, None, K, us, vs).solve_curves(patch_curves[None])[0].reshape(-1, 3)
    for i in range(K):
        d = np.linalg.norm(X[:, [0, 2]] - ring[i, [0, 2]], axis=1)
        j = int(np.argmin(d))
        uv[i] = us[j // vs.size], vs[j % vs.size]
    h = 1e-6
    for _ in range(30):
        P = np.einsum("ick,ckd->id", solver.point_map(uv[:, 0], uv[:, 1]), patch_curves)
        hu = np.where(uv[:, 0] + h > 1.0, -h, h)
        Pu = np.einsum("ick,ckd->id", solver.point_map(uv[:, 0] + hu, uv[:, 1]), patch_curves)
        Pv = np.einsum("ick,ckd->id", solver.point_map(uv[:, 0], uv[:, 1] + h), patch_curves)
        r = (P - ring)[:, [0, 2]]
        J = np.stack([(Pu - P)[:, [0, 2]] / hu[:, None], (Pv - P)[:, [0, 2]] / h], axis=2)  # (K, 2, 2)
        # damped Gauss-Newton (Levenberg-Marquardt): safe where the patch degenerates
        JtJ = np.einsum("kai,kaj->kij", J, J)
        lam = 1e-9 + 1e-6 * np.trace(JtJ, axis1=1, axis2=2)[:, None, None] * np.eye(2)
        step = np.linalg.solve(JtJ + lam, np.einsum("kai,ka->ki", J, r)[..., None])[..., 0]
        uv -= np.clip(step, -0.2, 0.2)
        uv[:, 0] = np.clip(uv[:, 0], 0.0, 1.0)
        if np.abs(r).max() < 1e-10:
            break
    return uv


def _segments(sk, names):
    """Bone segments (joint -> its main child) for the built-in skeleton's joint names."""
    P = sk.rest_positions()
    ix = sk.index
    child = {"hips": "spine", "spine": "chest", "chest": "neck", "neck": "head", "head": "head_end"}
    segs, bones = [], []
    for n in names:
        j = ix(n)
        if n == "hips":
            a = 0.5 * (P[ix("l_thigh")] + P[ix("r_thigh")]) - np.array([0, 0.06, 0]) * (P[ix("head_end"), 1] / 1.75)
            b = P[ix("spine")]
        elif n in child:
            a, b = P[j], P[ix(child[n])]
        else:
            kids = sk.children(j)
            if not kids:
                raise PdeanimError(f"joint {n!r} has no child to define its bone")
            a, b = P[j], P[kids[0]]
        segs.append((a, b))
        bones.append(j)
    return np.array(segs), np.array(bones)


def _bind(sk, curves, names, power=6.0):
    C, K, _ = curves.shape
    seg, bones = _segments(sk, names)
    j, w = proximity_weights(curves.reshape(-1, 3), seg, bones, power=power)
    return j.reshape(C, K, -1), w.reshape(C, K, -1)


def mannequin(height: float = 1.75, K: int = MANNEQUIN_K, grid=(41, 41), skeleton=None) -> HumanBody:
    """The built-in PDE mannequin with its skeleton.

    Parameters
    ----------
    height : float
        Standing height in metres (crown of the head); everything scales with it.
    K : int
        Samples per boundary curve (the grid's columns unless ``grid`` says otherwise).
    grid : (NU, NV)
        Per-patch grid, NV counting the seam (NV − 1 columns).
    skeleton : Skeleton, optional
        Default :func:`pdeanim.motion.skeleton.human_skeleton` of ``height``.

    Returns
    -------
    HumanBody
        Parts torso, l_arm, r_arm, l_leg, r_leg (blended to the torso), l_foot, r_foot.
    """
    from ..motion.skeleton import human_skeleton

    if not (np.isfinite(height) and 0.5 <= height <= 2.5):
        raise PdeanimError(f"mannequin: height must be between 0.5 and 2.5 m, got {height}")
    if int(K) != K or K < 12:
        raise PdeanimError(f"mannequin: K must be a whole number >= 12, got {K}")
    K = int(K)
    sk = human_skeleton(height) if skeleton is None else skeleton
    torso = _torso(height, K)
    solver = BatchSolver(2, 1.0, None, K, np.linspace(0, 1, 3), 2 * np.pi * np.arange(K) / K)
    parts = []
    tj, tw = _bind(sk, torso, ["hips", "spine", "chest", "neck", "head"])
    parts.append(BodyPart("torso", torso, joints=tj, weights=tw, role="torso"))
    # arms: blend ellipse on torso patch 3 (y 1.30 .. 1.45) around the side (v = 0 left, pi right)
    t = 2 * np.pi * np.arange(K) / K
    for side, vc, sgn in (("l", 0.0, 1.0), ("r", np.pi, -1.0)):
        arm = _arm(height, K, side)
        uv = np.stack([0.42 + 0.27 * np.cos(t), (vc + sgn * 0.42 * np.sin(t)) % (2 * np.pi)], axis=1)
        arm[0] = np.einsum("ick,ckd->id", solver.point_map(uv[:, 0], uv[:, 1]), torso[9:13])
        names = ["chest", f"{side}_shoulder", f"{side}_upper_arm", f"{side}_forearm", f"{side}_hand"]
        j, w = _bind(sk, arm, names)
        parts.append(BodyPart(f"{side}_arm", arm, "torso", 3, uv, j, w, role="arm", side=side))
    for side in ("l", "r"):
        leg = _leg(height, K, side)
        uv = _project_up(solver, torso[0:4], leg[0], v0=0.0 if side == "l" else np.pi)
        leg[0] = np.einsum("ick,ckd->id", solver.point_map(uv[:, 0], uv[:, 1]), torso[0:4])
        names = ["hips", f"{side}_thigh", f"{side}_shin", f"{side}_foot"]
        j, w = _bind(sk, leg, names)
        parts.append(BodyPart(f"{side}_leg", leg, "torso", 0, uv, j, w, role="leg", side=side))
    feet = []
    for side in ("l", "r"):
        foot = _foot(height, K, side)
        j, w = _foot_weights(sk, foot, side)
        feet.append(BodyPart(f"{side}_foot", foot, joints=j, weights=w, role="foot", side=side))
    parts += feet
    body = HumanBody(sk, parts, grid=(int(grid[0]), K + 1), metadata={"name": "mannequin", "height_m": height})
    # put the lowest sole vertex exactly on the floor (the PDE surface may dip a little below its curves)
    low = body.rest_vertices()[np.isin(body.part_of_vertex, [5, 6]), 1].min()
    if abs(low) > 0:
        for p in feet:
            p.curves[..., 1] -= low
        body._setup()
    if tuple(grid) != (int(grid[0]), K + 1):
        body.set_grid(grid)
    body.metadata.update({"parts": body.part_names, "K": K, "units": "m"})
    return body
