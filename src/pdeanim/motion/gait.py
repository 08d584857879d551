"""Procedural walk and run cycles, and the paper's foot expressions (Eqs. 9-10).

Three gaits, all *seamless by construction*: every term is a function of the
cycle phase ``phi = (t / T) mod 1`` that is periodic (and C1 in pose, C2 in the
foot's fore-aft motion) in the cycle time ``T``, so evaluating at ``t = T``
gives exactly the pose at ``t = 0``.

``paper``
    González Castro, Athanasopoulos & Ugail (2010), Eqs. 9-10, verbatim::

        Ty = sin(w t),  Tz = cos(w t),  w = 2 pi / T
        RF_y = Ty (H + HR) + HRF,    RF_z = -Tz (L + LR)
        LF_y = Ty (H + HR) + HRF,    LF_z = +Tz (L + LR)

    added to the rest ankle positions and driving the foot IK handles (feet
    level, pelvis at a constant height that keeps every handle within reach,
    arms at rest). Taken literally this is *not* a walk (see
    ``docs``/human-motion.md §1.2):

    * the feet go **through the floor** for half the cycle (``RF_y < 0``
      whenever ``sin(w t) < 0``; nothing clamps it);
    * **both feet lift together**: only ``Tz`` changes sign between the feet,
      ``LF_y == RF_y`` always, so the figure hops;
    * taking "at or below the rest height" as contact, stance is **exactly
      50 %** with no double support;
    * the fore-aft motion is a cosine, so the "planted" foot moves at
      ``L w |sin(w t)|``, not at a constant speed: against a body moving at the
      mean speed ``4 L / T`` it **slides** about 0.84 L per stance.

    ``H, HR, HRF, L, LR`` are parameters (``HR = HRF = LR = 0`` by default).

``walk`` / ``run`` (defaults fixed from published gait data)
    Fix those flaws. The feet are in antiphase on both axes (the left foot's
    phase is shifted by half a cycle). Each stance is a foot *roll* on the
    floor: a heel rocker (the foot pivots about the planted heel from
    ``heel_pitch`` toe-up to flat, until ``foot_flat``), flat foot, then a toe
    rocker from ``heel_off`` (the foot pivots about the ball, toes kept flat,
    up to ``toe_off_pitch``); every planted point moves backwards at exactly
    the walking speed in the treadmill frame, so in the world it does not
    slide, and the sole never goes below y = 0. The swing is a C1 lift
    (``step_height`` of the ankle, ``lift_sharpness`` for a quick clearance)
    and a fore-aft profile that leaves with the toe-off velocity and lands with
    the ground's, overshooting the landing point by about 1 cm. Stance is
    ``stance`` of the cycle: 60 % walking (two double-support periods of
    10 %), 36 % running (two flight phases of 14 %). The pelvis bobs at twice
    the stride frequency (``bob_sign`` +1: highest at mid-stance, walking; -1:
    lowest at mid-stance, running), sways towards the stance leg, rotates
    (swing side forward, ``pelvis_rotation``) and lists (swing side drops,
    ``pelvis_list``); the chest counter-rotates, the head stays level, the
    trunk leans forward (``trunk_lean``), and the arms swing in counter-phase
    with the legs with the elbows flexing as they come forward. The legs are
    solved by :func:`~pdeanim.motion.ik.solve_limb` with the knees pointing
    forward; the pelvis height is the highest that keeps every foot target
    inside ``reach`` (default 99.5 %) of the leg length, so the targets are met
    exactly, and ``foot_forward`` (default: optimised) places the stance under
    the hip where the pelvis can ride highest. Every piece is C1 across the
    foot events (heel strike, foot flat, heel off, toe off).

Root motion
    ``in_place=True`` (default): treadmill frame, the pelvis stays over the
    origin (apart from sway) and the planted foot moves at ``-speed`` along Z.
    ``in_place=False``: the root and the foot targets move forward at
    ``speed``; the cycle then repeats with a forward offset of
    ``speed * T`` per cycle (``GaitCycle.forward_offset``), so the pose is
    periodic *relative to the root*, and the planted foot is stationary in the
    world.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace

import numpy as np

from ..errors import PdeanimError
from .ik import IKHandle, solve_limb
from .skeleton import LIMBS, PoseSequenceFK, Skeleton, human_skeleton, rotation_x, rotation_y, rotation_z

__all__ = ["GaitParams", "GaitCycle", "PRESETS", "GAITS", "gait_cycle", "paper_feet"]

GAITS = ("walk", "run", "paper")


@dataclass(frozen=True)
class GaitParams:
    """Parameters of a gait (SI units, angles in radians).

    ``speed`` (m/s), ``cadence`` (steps/min) and ``step_length`` (m) are tied by
    ``speed = step_length * cadence / 60``; the stride period is
    ``T = 120 / cadence`` s (two steps).
    """

    speed: float = 1.37
    cadence: float = 111.0
    stance: float = 0.60
    height: float = 1.75
    step_height: float = 0.10
    lift_sharpness: int = 2
    step_width: float = 0.10
    bob: float = 0.022
    bob_sign: float = 1.0
    sway: float = 0.02
    pelvis_rotation: float = np.deg2rad(4.0)
    pelvis_list: float = np.deg2rad(5.0)
    trunk_lean: float = np.deg2rad(3.0)
    chest_counter: float = 0.7
    arm_swing: float = np.deg2rad(18.0)
    arm_abduction: float = np.deg2rad(6.0)
    elbow: float = np.deg2rad(18.0)
    elbow_swing: float = np.deg2rad(8.0)
    heel_pitch: float = np.deg2rad(20.0)
    toe_off_pitch: float = np.deg2rad(55.0)
    foot_flat: float = 0.10
    heel_off: float = 0.28
    foot_forward: float | None = None
    reach: float = 0.995
    # the paper's Eqs. 9-10
    H: float = 0.10
    HR: float = 0.0
    HRF: float = 0.0
    L: float = 0.35
    LR: float = 0.0

    @property
    def period(self) -> float:
        return 120.0 / self.cadence

    @property
    def step_length(self) -> float:
        return self.speed * 60.0 / self.cadence


#: Published-data presets. Walk: 1.37 m/s, 0.74 m steps (0.42 x height), 111 steps/min,
#: stance 60 %, pelvis excursion ~4.4 cm peak to peak, pelvic rotation 4 deg and list 5 deg
#: (human-motion.md §1.3-1.4: Tudor-Locke 2011, Saunders 1953, Zijlstra & Hof 1997).
#: Run: 3.0 m/s at 166 steps/min (1.08 m steps), stance 36 % (two flight phases of 14 %),
#: pelvis lowest at mid-stance (spring-mass), forward lean, elbows bent ~85 deg.
PRESETS = {
    "walk": GaitParams(),
    "run": GaitParams(speed=3.0, cadence=166.0, stance=0.36, step_height=0.24, lift_sharpness=3, step_width=0.05,
                      bob=0.03, bob_sign=-1.0, sway=0.01, pelvis_rotation=np.deg2rad(6.0),
                      pelvis_list=np.deg2rad(4.0), trunk_lean=np.deg2rad(8.0), chest_counter=0.8,
                      arm_swing=np.deg2rad(35.0), arm_abduction=np.deg2rad(8.0),
                      elbow=np.deg2rad(85.0), elbow_swing=np.deg2rad(12.0),
                      heel_pitch=np.deg2rad(8.0), toe_off_pitch=np.deg2rad(55.0), foot_flat=0.05,
                      heel_off=0.20, reach=0.99),
    "paper": GaitParams(cadence=100.0, stance=0.5, bob=0.0, sway=0.0, pelvis_rotation=0.0,
                        pelvis_list=0.0, trunk_lean=0.0, chest_counter=0.0, arm_swing=0.0,
                        arm_abduction=0.0, elbow=0.0, elbow_swing=0.0, heel_pitch=0.0,
                        toe_off_pitch=0.0),
}


def paper_feet(t, period, H=0.10, HR=0.0, HRF=0.0, L=0.35, LR=0.0):
    """The paper's Eqs. 9-10: foot-handle offsets ``(right, left)``, each ``(n, 3)`` (x = 0).

    Offsets are added to the rest ankle positions; y up, z forward.
    """
    t = np.asarray(t, dtype=float)
    w = 2 * np.pi / period
    Ty, Tz = np.sin(w * t), np.cos(w * t)
    right = np.stack([np.zeros_like(t), Ty * (H + HR) + HRF, -Tz * (L + LR)], axis=-1)
    left = np.stack([np.zeros_like(t), Ty * (H + HR) + HRF, Tz * (L + LR)], axis=-1)
    return right, left


def _W(s):
    # integral of 1 - cos(2 pi s): W(0) = 0, W(1) = 1, W' = W'' = 0 at both ends
    return s - np.sin(2 * np.pi * s) / (2 * np.pi)


def _Wz(s):
    # integral of 12 s^2 (1 - s): starts like W (C2 at lift-off) but ends with a finite
    # deceleration, so the foot overshoots its landing point by ~1 cm instead of ~6 cm
    return 4 * s ** 3 - 3 * s ** 4


def _ease(s):
    # C1 ease 0 -> 1 with zero slope at both ends
    return 0.5 - 0.5 * np.cos(np.pi * np.clip(s, 0.0, 1.0))


def _rx_apply(pitch, v):
    """Rotate the fixed vector v (3,) about +X by pitch (n,) -> (n, 3)."""
    c, s = np.cos(pitch), np.sin(pitch)
    return np.stack([np.full_like(pitch, v[0]), v[1] * c - v[2] * s, v[1] * s + v[2] * c], axis=-1)


def _stance_pose(p, prm: GaitParams, foot, heel_z0):
    """Ankle, pitch and toe angle during stance, phase p in [0, stance] (works beyond for the ends).

    Heel rocker on [0, p1): the foot pivots about the planted heel from ``-heel_pitch``
    (toe up) to flat; flat on [p1, p2); toe rocker on [p2, stance): the foot pivots about
    the planted ball (toe joint) up to ``toe_off_pitch`` (heel up) while the toes stay flat.
    Every planted point moves at exactly -speed (treadmill frame).
    """
    T, v, b = prm.period, prm.speed, prm.stance
    p1, p2 = prm.foot_flat, prm.heel_off
    heel, toe, ankle, x = foot
    hz = heel_z0 - v * T * p
    heel_pt = np.stack([np.full_like(p, x), np.zeros_like(p), hz], axis=-1)
    toe_pt = heel_pt + (toe - heel)
    pitch = np.where(p < p1, -prm.heel_pitch * (1 - _ease(p / p1)),
                     np.where(p < p2, 0.0, prm.toe_off_pitch * np.clip((p - p2) / (b - p2), 0, None) ** 2))
    a_heel = heel_pt + _rx_apply(pitch, ankle - heel)
    a_toe = toe_pt + _rx_apply(pitch, ankle - toe)
    anc = np.where((p < p2)[:, None], a_heel, a_toe)
    toe_rot = np.where(p < p2, 0.0, -pitch)
    return anc, pitch, toe_rot


def _rx_deriv(pitch, v):
    """d/dpitch of _rx_apply(pitch, v) for a scalar pitch -> (3,)."""
    c, s = np.cos(pitch), np.sin(pitch)
    return np.array([0.0, -v[1] * s - v[2] * c, v[1] * c - v[2] * s])


def _foot_track(p, prm: GaitParams, foot):
    """Ankle target (treadmill frame), foot pitch, toe angle and stance flag for foot phase p."""
    T, v, b = prm.period, prm.speed, prm.stance
    heel, toe, ankle, x = foot
    # heel lands so that the stance is centred under the hip (ankle excursion symmetric)
    a_hs, _, _ = _stance_pose(np.array([0.0]), prm, foot, 0.0)
    a_to, _, _ = _stance_pose(np.array([b]), prm, foot, 0.0)
    z0 = -(a_hs[0, 2] + a_to[0, 2]) / 2 + (prm.foot_forward or 0.0)
    st = p < b
    anc_st, pitch_st, toe_st = _stance_pose(np.where(st, p, 0.0), prm, foot, z0)
    A_to = a_to[0] + [0.0, 0.0, z0]
    A_hs = a_hs[0] + [0.0, 0.0, z0]
    s = np.where(st, 0.0, (p - b) / (1.0 - b))
    W = _W(s)
    # the toe rocker ends with the foot still rotating (pitch ~ u^2): the swing starts with the
    # same pitch rate and the ankle velocity it gives, carried by h(s) = s (1 - s)^2
    Ts = (1 - b) * T
    dpsi = 2 * prm.toe_off_pitch / ((b - prm.heel_off) * T)
    dank = dpsi * _rx_deriv(prm.toe_off_pitch, ankle - toe)
    h = s * (1 - s) ** 2 * Ts
    z = A_to[2] - v * T * (1 - b) * s + (A_hs[2] - A_to[2] + v * T * (1 - b)) * _Wz(s) + dank[2] * h
    # 1 - cos^2k: zero slope at lift-off and touch-down (C1) but k times quicker off the floor
    lift = 1.0 - np.cos(np.pi * s) ** (2 * prm.lift_sharpness)
    y = A_to[1] + (A_hs[1] - A_to[1]) * W + prm.step_height * lift + dank[1] * h
    pitch_sw = prm.toe_off_pitch + (-prm.heel_pitch - prm.toe_off_pitch) * W + dpsi * h
    toe_sw = -prm.toe_off_pitch * (1 - W) - dpsi * h
    sw = np.stack([np.full_like(p, x), y, z], axis=-1)
    anc = np.where(st[:, None], anc_st, sw)
    return anc, np.where(st, pitch_st, pitch_sw), np.where(st, toe_st, toe_sw), st


@dataclass
class GaitCycle(PoseSequenceFK):
    """A gait cycle sampled at ``frames`` times ``t_k = k T / frames`` on [0, T).

    Attributes
    ----------
    skeleton : Skeleton
    kind : str
    params : GaitParams
    period : float (s)
    in_place : bool
    times : (F,)
    rotations : (F, J, 3, 3) local joint rotations
    root_translation : (F, 3) added to the root's rest offset (metres)
    targets : dict name -> (F, 3) IK handle positions (``l_foot``, ``r_foot``, ``l_hand``, ``r_hand``)
    contacts : dict ``"l"``/``"r"`` -> (F,) bool, the model's stance flags
    forward_offset : (3,) root advance per cycle (zero in place)
    """

    skeleton: Skeleton
    kind: str
    params: GaitParams
    in_place: bool
    frames: int
    _h0: float = 0.0
    times: np.ndarray = field(default=None, repr=False)
    rotations: np.ndarray = field(default=None, repr=False)
    root_translation: np.ndarray = field(default=None, repr=False)
    targets: dict = field(default=None, repr=False)
    contacts: dict = field(default=None, repr=False)

    @property
    def period(self) -> float:
        return self.params.period

    @property
    def fps(self) -> float:
        return self.frames / self.period

    @property
    def forward_offset(self) -> np.ndarray:
        return np.zeros(3) if self.in_place else np.array([0.0, 0.0, self._speed() * self.period])

    def _speed(self):
        if self.kind == "paper":
            return 4.0 * (self.params.L + self.params.LR) / self.period
        return self.params.speed

    @property
    def metadata(self) -> dict:
        """JSON-friendly description: kind, parameters, period, frames, root motion."""
        return {"gait": self.kind, "params": params_dict(self.params), "period_s": self.period,
                "frames": self.frames, "fps": self.fps, "in_place": self.in_place,
                "forward_offset_m": [float(v) for v in self.forward_offset]}

    def treadmill_velocity(self) -> np.ndarray:
        """(3,) velocity to add to in-place positions to get the world frame (ground at rest)."""
        return np.array([0.0, 0.0, self._speed()]) if self.in_place else np.zeros(3)

    # -- the model ------------------------------------------------------------
    def evaluate(self, times) -> dict:
        """Evaluate the gait at arbitrary times ``(n,)`` (seconds).

        Returns a dict with ``rotations (n, J, 3, 3)``, ``root_translation (n, 3)``,
        ``targets`` {name: (n, 3)}, ``contacts`` {"l", "r": (n,) bool}.
        """
        t = np.atleast_1d(np.asarray(times, dtype=float))
        out = self._evaluate(t, self._h0)
        return out

    def _upper(self, t, h0):
        """Root translation (treadmill), local rotations without legs, and foot tracks."""
        sk, prm = self.skeleton, self.params
        T = self.period
        n = t.size
        phi = np.mod(t / T, 1.0)
        ix = sk.index
        R = sk.rest_rotations(n)
        root_rest = sk.offsets[0]
        ankle = sk.rest_positions()
        la, ra = ankle[ix("l_foot")], ankle[ix("r_foot")]
        if self.kind == "paper":
            rf, lf = paper_feet(t, T, prm.H, prm.HR, prm.HRF, prm.L, prm.LR)
            rt = ra + rf
            lt = la + lf
            root = np.zeros((n, 3))
            root[:, 1] = h0
            rpitch = np.zeros(n)
            lpitch = np.zeros(n)
            rc = rf[:, 1] <= 0
            lc = lf[:, 1] <= 0
            yaw = np.zeros(n)
        else:
            b = prm.stance
            c1 = np.cos(2 * np.pi * (phi - b / 2))
            root = np.zeros((n, 3))
            root[:, 0] = -prm.sway * c1
            root[:, 1] = h0 + prm.bob_sign * prm.bob * np.cos(4 * np.pi * (phi - b / 2))
            yaw = prm.pelvis_rotation * np.cos(2 * np.pi * phi)
            lst = -prm.pelvis_list * c1
            R[:, 0] = rotation_y(yaw) @ rotation_z(lst)
            k = prm.chest_counter
            half_lean = rotation_x(np.full(n, prm.trunk_lean / 2))
            R[:, ix("spine")] = half_lean @ rotation_y(-0.5 * (1 + k) * yaw) @ rotation_z(-0.6 * lst)
            R[:, ix("chest")] = half_lean @ rotation_y(-0.5 * (1 + k) * yaw) @ rotation_z(-0.4 * lst)
            Gc = R[:, 0] @ R[:, ix("spine")] @ R[:, ix("chest")]
            R[:, ix("neck")] = np.swapaxes(Gc, 1, 2)  # head level and facing forward
            # arms: the right arm is forward when the left leg is (phi = 0.5)
            ar = -prm.arm_swing * np.cos(2 * np.pi * phi)
            al = -ar
            for side, a, sgn in (("r", ar, -1.0), ("l", al, 1.0)):
                R[:, ix(f"{side}_upper_arm")] = rotation_z(np.full(n, sgn * prm.arm_abduction)) @ rotation_x(-a)
                flex = prm.elbow + prm.elbow_swing * (a / prm.arm_swing if prm.arm_swing else 0.0)
                R[:, ix(f"{side}_forearm")] = rotation_x(-flex)
            rest = sk.rest_positions()
            feet = {}
            for side, ph, sx in (("r", phi, -prm.step_width / 2), ("l", np.mod(phi + 0.5, 1.0), prm.step_width / 2)):
                heel, toe, ank = (rest[ix(f"{side}_{n}")] for n in ("heel", "toe", "foot"))
                off = np.array([sx - ank[0], 0.0, 0.0])
                tg, pitch, toe_ang, con = _foot_track(ph, prm, (heel + off, toe + off, ank + off, sx))
                R[:, ix(f"{side}_toe")] = rotation_x(toe_ang)
                feet[side] = (tg, pitch, con)
            (rt, rpitch, rc), (lt, lpitch, lc) = feet["r"], feet["l"]
        root_translation = root - root_rest[None, :] * np.array([0.0, 1.0, 0.0])
        return root_translation, R, (rt, rpitch, rc), (lt, lpitch, lc), yaw

    def _leg_reach(self):
        sk = self.skeleton
        return self.params.reach * (np.linalg.norm(sk.offsets[sk.index("l_shin")])
                                    + np.linalg.norm(sk.offsets[sk.index("l_foot")]))

    def _hip_positions(self, root_translation, R):
        sk = self.skeleton
        G = sk.fk(R, root_translation)
        return G[:, sk.index("r_thigh"), :3, 3], G[:, sk.index("l_thigh"), :3, 3]

    def _solve_h0(self, samples=2000):
        """Highest pelvis that keeps all foot targets within ``reach`` of the leg length."""
        sk = self.skeleton
        t = np.linspace(0.0, self.period, samples + 1)[:-1]
        rtr, R, rfoot, lfoot, _ = self._upper(t, 0.0)
        rh, lh = self._hip_positions(rtr, R)
        D = self._leg_reach()
        best = np.inf
        for hip, (tg, _, _) in ((rh, rfoot), (lh, lfoot)):
            r2 = (hip[:, 0] - tg[:, 0]) ** 2 + (hip[:, 2] - tg[:, 2]) ** 2
            if np.any(r2 >= D * D):
                raise PdeanimError(
                    f"gait {self.kind!r}: a foot target is {np.sqrt(r2.max()):.3f} m from the hip "
                    f"horizontally, beyond the leg's reach {D:.3f} m; use a shorter step_length/L or a "
                    "higher cadence")
            best = min(best, float(np.min(tg[:, 1] - hip[:, 1] + np.sqrt(D * D - r2))))
        return best

    def _evaluate(self, t, h0):
        sk, prm = self.skeleton, self.params
        rtr, R, (rt, rp, rc), (lt, lp, lc), yaw = self._upper(t, h0)
        if not self.in_place:
            adv = self._speed() * t
            rtr = rtr.copy()
            rtr[:, 2] += adv
            rt = rt.copy()
            lt = lt.copy()
            rt[:, 2] += adv
            lt[:, 2] += adv
        fwd = np.stack([np.sin(yaw), np.zeros_like(yaw), np.cos(yaw)], axis=-1)
        rh, lh = self._hip_positions(rtr, R)
        leg = 1.0
        for end, tg, pitch, hip in (("r_foot", rt, rp, rh), ("l_foot", lt, lp, lh)):
            pole = hip + fwd * leg
            R = solve_limb(sk, R, rtr, IKHandle(end, tg, pole=pole, orientation=rotation_x(pitch)))
        G = sk.fk(R, rtr)
        targets = {"r_foot": rt, "l_foot": lt,
                   "r_hand": G[:, sk.index("r_hand"), :3, 3].copy(),
                   "l_hand": G[:, sk.index("l_hand"), :3, 3].copy()}
        return {"times": t, "rotations": R, "root_translation": rtr, "targets": targets,
                "contacts": {"r": rc, "l": lc}}


def _resolve_params(kind, overrides) -> GaitParams:
    base = PRESETS[kind]
    known = {f for f in GaitParams.__dataclass_fields__}
    bad = sorted(set(overrides) - known - {"step_length"})
    if bad:
        raise PdeanimError(f"gait: unknown parameter(s) {bad}; valid: step_length, {', '.join(sorted(known))}")
    ov = {k: v for k, v in overrides.items() if v is not None}
    sl = ov.pop("step_length", None)
    if sl is not None:
        if "speed" in ov and "cadence" in ov:
            if abs(ov["speed"] - sl * ov["cadence"] / 60.0) > 1e-9 * max(1.0, ov["speed"]):
                raise PdeanimError(
                    f"gait: speed {ov['speed']} m/s, cadence {ov['cadence']} steps/min and step_length "
                    f"{sl} m disagree (speed must equal step_length * cadence / 60); give two of them")
        elif "cadence" in ov:
            ov["speed"] = sl * ov["cadence"] / 60.0
        else:
            spd = ov.get("speed", base.speed)
            ov["cadence"] = spd * 60.0 / sl
    prm = replace(base, **ov)
    for name in ("speed", "cadence", "height"):
        val = getattr(prm, name)
        if not (np.isfinite(val) and val > 0):
            raise PdeanimError(f"gait: {name} must be a positive number, got {val}")
    if not (0.05 <= prm.stance <= 0.95):
        raise PdeanimError(f"gait: stance must be a fraction in [0.05, 0.95], got {prm.stance}")
    if not (0.5 < prm.reach < 1.0):
        raise PdeanimError(f"gait: reach must be in (0.5, 1), got {prm.reach}")
    return prm


def gait_cycle(kind: str = "walk", frames: int | None = 60, *, fps: float | None = None,
               skeleton: Skeleton | None = None, in_place: bool = True, **params) -> GaitCycle:
    """Build a seamless gait cycle.

    Parameters
    ----------
    kind : {"walk", "run", "paper"}
    frames : int
        Number of stored frames F on [0, T).
    fps : float, optional
        Instead of ``frames``: ``F = round(T * fps)``; the cycle's own ``fps``
        (``F / T``) is then as close to it as a whole number of frames allows.
    skeleton : Skeleton, optional
        Default: :func:`human_skeleton` of ``height`` (1.75 m). Must have the
        built-in joint names.
    in_place : bool
        Treadmill frame (default) or moving forward at ``speed``.
    **params
        Any :class:`GaitParams` field (``speed``, ``cadence``, ``step_length``,
        ``stance``, ``height``, ``step_height``, the paper's ``H, HR, HRF, L, LR`` ...).

    Returns
    -------
    GaitCycle
    """
    if kind not in GAITS:
        raise PdeanimError(f"unknown gait {kind!r}; valid gaits: {', '.join(GAITS)}")
    prm = _resolve_params(kind, params)
    if fps is not None:
        if not (np.isfinite(fps) and fps > 0):
            raise PdeanimError(f"gait: fps must be a positive number, got {fps}")
        frames = max(2, int(round(prm.period * fps)))
    if frames is None or int(frames) != frames or frames < 2:
        raise PdeanimError(f"gait: frames must be an integer >= 2, got {frames}")
    sk = human_skeleton(prm.height) if skeleton is None else skeleton
    for ch in LIMBS.values():
        for j in ch:
            sk.index(j)
    if prm.foot_forward is None and kind != "paper":
        # place the stance under the hip where it lets the pelvis ride highest
        from scipy.optimize import minimize_scalar

        def neg_h0(ff):
            # the mean pelvis height the legs allow
            try:
                trial = GaitCycle(sk, kind, replace(prm, foot_forward=float(ff)), True, 2)
                h0 = trial._solve_h0(600)
                ts = np.linspace(0.0, trial.period, 201)[:-1]
                return -(h0 + float(np.mean(trial._upper(ts, 0.0)[0][:, 1])))
            except PdeanimError:
                return 10.0

        res = minimize_scalar(neg_h0, bounds=(-0.3, 0.3), method="bounded", options={"xatol": 1e-4})
        prm = replace(prm, foot_forward=round(float(res.x), 4))
    cyc = GaitCycle(sk, kind, prm, bool(in_place), int(frames))
    cyc._h0 = cyc._solve_h0()
    t = np.arange(int(frames)) * (prm.period / int(frames))
    e = cyc._evaluate(t, cyc._h0)
    cyc.times = t
    cyc.rotations = e["rotations"]
    cyc.root_translation = e["root_translation"]
    cyc.targets = e["targets"]
    cyc.contacts = e["contacts"]
    return cyc


def params_dict(prm: GaitParams) -> dict:
    """JSON-friendly parameters (with the derived period and step length)."""
    d = asdict(prm)
    d["period"] = prm.period
    d["step_length"] = prm.step_length
    return d
