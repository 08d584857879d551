"""Gait metrics from positions only (joints or mesh vertices), with published ranges.

Everything here takes point positions sampled over a cycle — FK joints, the
sole vertices of a PDE body, or mocap markers — in metres, Y up, and returns
plain numbers (human-motion.md §5):

* :func:`cycle_closure` — pose and velocity mismatch between t = 0 and t = T of
  a motion you can evaluate at any time; :func:`seam_jump` — the same seen on
  stored frames (wrap-around step and second difference against the interior);
* :func:`bone_length_drift` — max relative change of parent–child distances;
* :func:`foot_contacts` — contact per frame from height and *ground-frame*
  horizontal speed; :func:`contact_phases` — stance, double-support and flight
  fractions; :func:`foot_skate` — horizontal sliding of the contact points per
  stance, cm per step; :func:`ground_penetration`;
* :func:`cadence` / :func:`gait_summary` — steps per minute, step length,
  compared with :data:`PUBLISHED`.

In-place (treadmill) cycles: pass ``ground_velocity`` (the walking velocity,
``GaitCycle.treadmill_velocity()``) so positions are moved into the frame where
the ground is at rest before measuring speed and skate.
"""

from __future__ import annotations

import numpy as np

from ..errors import PdeanimError

__all__ = ["PUBLISHED", "cycle_closure", "seam_jump", "bone_length_drift", "foot_contacts", "contact_phases",
           "foot_skate", "ground_penetration", "cadence", "gait_summary", "in_range"]

#: Published ranges (min, max, source). See human-motion.md §1.4.
PUBLISHED = {
    "walk": {
        "stance_fraction": (0.58, 0.65, "stance 60-62 % per limb: clinicalgaitanalysis.com BE522 terminology; "
                                        "mece.utpa.edu phases of the normal gait cycle; 60-65 %: physiciansnotebook 2010"),
        "double_support_fraction": (0.16, 0.26, "2 x ~10-12 % double support (clinicalgaitanalysis.com); "
                                                "20-25 % in total (physiciansnotebook 2010)"),
        "flight_fraction": (0.0, 0.0, "walking has no flight phase"),
        "cadence_spm": (81.0, 135.0, "lab 'normal' for men, Tudor-Locke et al. 2011, Sports Med, "
                                     "doi:10.2165/11599170-000000000-00000; pedestrians average ~115"),
        "step_length_per_height": (0.36, 0.45, "step ~0.41-0.45 x height (biologyinsights.com, weak); 0.72 m "
                                               "at 1.37 m/s for a 1.75 m adult; slow walks shorter (0.36)"),
        "speed_mps": (0.8, 1.6, "comfortable 1.2-1.45 m/s, 1.37 often quoted; slow walks ~0.8 (CMU 12_03: 0.85)"),
        "pelvis_excursion_m": (0.02, 0.06, "~5 cm peak to peak (Saunders 1953); CMU 12_03 3.9 cm"),
    },
    "run": {
        "stance_fraction": (0.30, 0.40, "~40 % or less per limb, less when faster (healthystep.co.uk gait cycle "
                                        "in running)"),
        "double_support_fraction": (0.0, 0.0, "running has no double support"),
        "flight_fraction": (0.10, 0.40, "two flight ('double float') phases per cycle "
                                        "(medical-dictionary Running speed)"),
        "cadence_spm": (150.0, 190.0, "~150-180+ steps/min, elite >= 180 (Daniels; Heiderscheit 2011)"),
        "step_length_per_height": (0.45, 1.2, "derived: 2.5-6 m/s at 150-190 steps/min for a 1.75 m runner"),
        "speed_mps": (2.5, 6.0, "running ~2.5 m/s and up"),
        "pelvis_excursion_m": (0.03, 0.12, "larger than walking, lowest at mid-stance (Segers et al. 2007)"),
    },
}


def in_range(kind: str, name: str, value: float) -> bool:
    """Is ``value`` inside the published range ``PUBLISHED[kind][name]``?"""
    lo, hi, _ = PUBLISHED[kind][name]
    return bool(lo - 1e-12 <= value <= hi + 1e-12)


def cycle_closure(sample, period: float, h: float | None = None) -> dict:
    """Pose and velocity closure of a motion that can be evaluated at any time.

    Parameters
    ----------
    sample : callable
        ``sample(times (n,)) -> (n, ..., 3)`` positions (joints or vertices).
    period : float
        Cycle time T (s).
    h : float, optional
        Step of the symmetric velocity differences, default ``T * 1e-4``.

    Returns
    -------
    dict with ``pose`` = max |x(T) - x(0)| (m) and ``velocity`` = max |v(T) - v(0)| (m/s),
    ``v(t) = (x(t + h) - x(t - h)) / 2h``.
    """
    h = period * 1e-4 if h is None else h
    X = np.asarray(sample(np.array([-h, 0.0, h, period - h, period, period + h])), dtype=float)
    pose = float(np.abs(X[4] - X[1]).max())
    vel = float(np.abs((X[5] - X[3]) - (X[2] - X[0])).max() / (2 * h))
    return {"pose": pose, "velocity": vel}


def seam_jump(frames) -> dict:
    """Seam continuity of stored cyclic frames ``(F, ..., 3)`` on [0, T) (frame F would be frame 0).

    Returns the wrap-around step |x_0 - x_{F-1}| and the largest interior step, and the
    second differences across the seam against the largest interior one (a C1 seam has a
    seam second difference no larger than the interior ones).
    """
    X = np.asarray(frames, dtype=float)
    F = X.shape[0]
    if F < 3:
        raise PdeanimError(f"seam_jump: need at least 3 frames, got {F}")
    step = np.linalg.norm(np.diff(X, axis=0), axis=-1).reshape(F - 1, -1).max(axis=1)
    wrap = float(np.linalg.norm(X[0] - X[-1], axis=-1).max())
    nxt, prv = np.roll(X, -1, axis=0), np.roll(X, 1, axis=0)
    acc = np.linalg.norm(nxt - 2 * X + prv, axis=-1).reshape(F, -1).max(axis=1)
    return {"wrap_step": wrap, "max_interior_step": float(step.max()),
            "seam_second_difference": float(max(acc[0], acc[-1])),
            "max_interior_second_difference": float(acc[1:-1].max())}


def bone_length_drift(positions, parents, rest_lengths=None) -> float:
    """Max relative deviation of every parent–child distance over frames.

    ``positions (F, J, 3)``, ``parents (J,)``; lengths of zero at rest are skipped.
    Reference lengths are ``rest_lengths`` or the first frame's.
    """
    P = np.asarray(positions, dtype=float)
    par = np.asarray(parents)
    kids = np.nonzero(par >= 0)[0]
    L = np.linalg.norm(P[:, kids] - P[:, par[kids]], axis=-1)
    L0 = L[0] if rest_lengths is None else np.asarray(rest_lengths, dtype=float)[kids]
    ok = L0 > 1e-9
    return float(np.max(np.abs(L[:, ok] - L0[ok]) / L0[ok])) if np.any(ok) else 0.0


def _ground_frame(points, fps, ground_velocity):
    P = np.asarray(points, dtype=float)
    if ground_velocity is not None:
        t = np.arange(P.shape[0]) / fps
        P = P + t[:, None, None] * np.asarray(ground_velocity, dtype=float)
    return P


def _cyclic_speed(P, fps, cyclic, ground_velocity):
    """Horizontal speed per frame and point (central differences, wrapped if cyclic)."""
    if cyclic:
        nxt, prv = np.roll(P, -1, axis=0), np.roll(P, 1, axis=0)
        if ground_velocity is not None:
            # undo the wrap of the added ground motion: frame F is frame 0 moved by v T
            shift = np.asarray(ground_velocity, dtype=float) * P.shape[0] / fps
            nxt[-1] = nxt[-1] + shift
            prv[0] = prv[0] - shift
        d = (nxt - prv) * fps / 2
    else:
        d = np.gradient(P, 1.0 / fps, axis=0)
    return np.linalg.norm(d[..., [0, 2]], axis=-1)


def foot_contacts(points, fps, floor=0.0, height_tol=0.004, speed_tol=0.1, ground_velocity=None,
                  cyclic=True, min_duration=0.0):
    """Contact flags of one foot.

    Parameters
    ----------
    points : (F, P, 3)
        The foot's sole points (heel and toe joints, or sole vertices).
    fps : float
    floor : float
        Floor height (y). For mocap use a low percentile of the sole heights.
    height_tol, speed_tol : float
        A point is in contact when it is within ``height_tol`` (m) of the floor and moves
        slower than ``speed_tol`` (m/s) horizontally in the ground frame. Defaults suit
        procedural motion; mocap needs about 0.03 m and 0.5 m/s (human-motion.md §1.4).
    ground_velocity : (3,), optional
        Treadmill velocity for in-place cycles.
    cyclic : bool
        Frames are one cycle on [0, T) (wrap the differences).
    min_duration : float
        Seconds; gaps in the foot's contact shorter than this are filled and contacts
        shorter than this dropped (mocap noise and toe scuffs; about 0.15 s). Default 0.

    Returns
    -------
    foot (F,) bool (any point in contact), per_point (F, P) bool.
    """
    P = _ground_frame(points, fps, ground_velocity)
    if P.ndim != 3 or P.shape[2] != 3:
        raise PdeanimError(f"foot_contacts: points must be (F, P, 3), got {P.shape}")
    spd = _cyclic_speed(P, fps, cyclic, ground_velocity)
    per = (P[..., 1] - floor < height_tol) & (spd < speed_tol)
    foot = per.any(axis=1)
    n = int(round(min_duration * fps))
    if n > 0:
        foot = _debounce(foot, n, cyclic)
    return foot, per


def _debounce(flags, n, cyclic):
    f = np.array(flags, dtype=bool)
    for value in (False, True):  # fill short gaps, then drop short contacts
        runs = _runs(f == value, cyclic)
        if len(runs) <= 1 and value is False and f.all():
            continue
        for s, length in runs:
            if length < n and length < f.size:
                f[(s + np.arange(length)) % f.size] = not value
    return f


def _runs(flags, cyclic=True):
    """(start, length) of the runs of True in a boolean sequence (joined across the seam if cyclic)."""
    f = np.asarray(flags, dtype=bool)
    n = f.size
    if f.all():
        return [(0, n)]
    if not f.any():
        return []
    if cyclic:
        shift = int(np.argmin(f))  # start at a False frame
        g = np.roll(f, -shift)
    else:
        shift, g = 0, f
    d = np.diff(np.concatenate([[0], g.astype(int), [0]]))
    starts = np.nonzero(d == 1)[0]
    ends = np.nonzero(d == -1)[0]
    return [((s + shift) % n, e - s) for s, e in zip(starts, ends)]


def contact_phases(contacts_left, contacts_right) -> dict:
    """Stance fraction per foot, double-support and flight fractions of a cycle."""
    left = np.asarray(contacts_left, dtype=bool)
    right = np.asarray(contacts_right, dtype=bool)
    return {"stance_left": float(left.mean()), "stance_right": float(right.mean()),
            "stance_fraction": float((left.mean() + right.mean()) / 2),
            "double_support_fraction": float((left & right).mean()),
            "flight_fraction": float((~left & ~right).mean()),
            "flight_phases": len(_runs(~left & ~right)),
            "double_support_phases": len(_runs(left & right))}


def foot_skate(points, per_point_contacts, fps, ground_velocity=None, cyclic=True):
    """Horizontal sliding of the contact points during each stance, metres per step.

    For every stance (run of frames where the foot touches the floor) and every point of
    the foot, sum the horizontal ground-frame displacement between consecutive frames in
    which that point is in contact; the step's skate is the largest over its points.

    Returns a list of per-step skate values (m).
    """
    P = _ground_frame(points, fps, ground_velocity)
    C = np.asarray(per_point_contacts, dtype=bool)
    F = P.shape[0]
    if cyclic:
        nxt = np.roll(P, -1, axis=0)
        if ground_velocity is not None:
            nxt[-1] = nxt[-1] + np.asarray(ground_velocity, dtype=float) * F / fps
        step = np.linalg.norm((nxt - P)[..., [0, 2]], axis=-1)
        both = C & np.roll(C, -1, axis=0)
    else:
        step = np.zeros(C.shape)
        step[:-1] = np.linalg.norm(np.diff(P, axis=0)[..., [0, 2]], axis=-1)
        both = np.zeros_like(C)
        both[:-1] = C[:-1] & C[1:]
    out = []
    for s, n in _runs(C.any(axis=1), cyclic):
        frames = (s + np.arange(n)) % F
        # the step from the last frame of a run leaves the run
        inner = frames[:-1] if n > 1 else frames[:0]
        out.append(float((step[inner] * both[inner]).sum(axis=0).max()) if inner.size else 0.0)
    return out


def ground_penetration(points, floor=0.0, tol=0.001) -> dict:
    """Max depth below the floor (m, >= 0) and the fraction of frames deeper than ``tol``."""
    P = np.asarray(points, dtype=float)
    depth = np.maximum(floor - P[..., 1], 0.0).reshape(P.shape[0], -1).max(axis=1)
    return {"max_depth": float(depth.max()), "frames_over_tol": float((depth > tol).mean())}


def cadence(contacts_left, contacts_right, period: float) -> float:
    """Steps per minute of a cycle: contact onsets of both feet per period."""
    n = len(_runs(contacts_left)) + len(_runs(contacts_right))
    return 60.0 * n / period


def gait_summary(left_points, right_points, fps, *, kind="walk", ground_velocity=None, speed=None,
                 height=1.75, floor=0.0, pelvis=None, height_tol=0.004, speed_tol=0.1,
                 min_duration=0.0) -> dict:
    """All gait metrics of one cycle and whether each is in the published range.

    Parameters
    ----------
    left_points, right_points : (F, P, 3)
        Sole points (or vertices) of each foot over one cycle on [0, T), F = T * fps.
    fps : float
    kind : {"walk", "run"}
        Which published ranges to compare with.
    ground_velocity : (3,), optional
        Treadmill velocity (in-place cycles).
    speed : float, optional
        Walking speed for the step length (default ``|ground_velocity|``).
    height : float
        Body height for the normalised step length.
    pelvis : (F, 3), optional
        Pelvis (root joint) positions for the vertical excursion.
    height_tol, speed_tol, min_duration : float
        Contact thresholds (:func:`foot_contacts`); for mocap about 0.03 m, 0.5 m/s, 0.15 s.
    """
    if kind not in PUBLISHED:
        raise PdeanimError(f"gait_summary: unknown kind {kind!r}; valid: {', '.join(PUBLISHED)}")
    Lp = np.asarray(left_points, dtype=float)
    Rp = np.asarray(right_points, dtype=float)
    F = Lp.shape[0]
    T = F / fps
    kw = dict(floor=floor, height_tol=height_tol, speed_tol=speed_tol, ground_velocity=ground_velocity,
              min_duration=min_duration)
    lc, lpp = foot_contacts(Lp, fps, **kw)
    rc, rpp = foot_contacts(Rp, fps, **kw)
    out = contact_phases(lc, rc)
    skate = foot_skate(Lp, lpp, fps, ground_velocity) + foot_skate(Rp, rpp, fps, ground_velocity)
    out["skate_per_step_m"] = skate
    out["skate_max_m"] = float(max(skate)) if skate else 0.0
    pen = ground_penetration(np.concatenate([Lp, Rp], axis=1), floor)
    out["penetration_max_m"] = pen["max_depth"]
    out["penetration_frames_over_1mm"] = pen["frames_over_tol"]
    out["cadence_spm"] = cadence(lc, rc, T)
    if speed is None and ground_velocity is not None:
        speed = float(np.linalg.norm(ground_velocity))
    if speed is not None:
        steps = len(_runs(lc)) + len(_runs(rc))
        out["speed_mps"] = float(speed)
        out["step_length_m"] = float(speed * T / steps) if steps else float("nan")
        out["step_length_per_height"] = out["step_length_m"] / height
    if pelvis is not None:
        out["pelvis_excursion_m"] = float(np.ptp(np.asarray(pelvis, dtype=float)[:, 1]))
    out["in_published_range"] = {k: in_range(kind, k, out[k]) for k in PUBLISHED[kind] if k in out}
    return out
