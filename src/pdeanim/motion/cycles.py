"""Loop extraction from motion capture: find the best cycle, close its seam, resample.

1. :func:`estimate_period` — stride period from the autocorrelation of a foot's
   height (a foot signal has one peak per stride; the pelvis has two).
2. :func:`find_loop` — the frame pair ``(i, j)`` with ``j - i`` within
   ``[min_length, max_length]`` (default 0.8 to 1.25 strides) minimising the
   distance between the poses *and* the velocities at ``i`` and ``j``
   (root-relative joint positions; Kovar et al. 2002, Lee et al. 2002).
3. :func:`make_cycle` — closes the seam on ``[i, j]``:

   * rotations: ``q'(t) = exp(rho t/T + b g(t)) q(t)`` with ``exp(rho) = q_i q_j^-1``
     (a slerp from identity to the residual, linear in time) and
     ``g(t) = t (t - T) / T`` carrying half the angular-velocity mismatch with
     opposite signs at the ends;
   * root: the same linear-plus-quadratic correction of position and velocity;
     ``in_place=True`` removes the whole horizontal drift (the mean forward
     velocity) and centres the path; ``in_place=False`` keeps the forward drift
     ``d`` (per cycle) and removes only the vertical residual;
   * then a periodic cubic spline through the corrected samples (quaternion
     components, renormalised, and root), so value, velocity and acceleration
     agree at ``t = 0`` and ``t = T`` to rounding.

   ``face_forward=True`` first turns the clip about Y so that it travels along +Z.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import CubicSpline

from ..errors import PdeanimError
from .bvh import Motion
from .skeleton import PoseSequenceFK, matrix_to_quat, quat_conj, quat_exp, quat_log, quat_mul, quat_to_matrix, rotation_y

__all__ = ["estimate_period", "find_loop", "make_cycle", "extract_cycle", "MocapCycle", "pose_features"]


def estimate_period(signal, fps, min_period=0.4, max_period=3.0) -> float:
    """Period (s) of the strongest repetition of a 1-D signal ``(F,)``, by autocorrelation."""
    x = np.asarray(signal, dtype=float)
    x = x - x.mean()
    n = x.size
    lo, hi = int(np.ceil(min_period * fps)), int(min(max_period * fps, n - 2))
    if hi <= lo:
        raise PdeanimError(f"estimate_period: clip of {n} frames at {fps:g} fps is too short to find a "
                           f"period between {min_period} and {max_period} s")
    ac = np.correlate(x, x, mode="full")[n - 1:]
    ac = ac / (ac[0] if ac[0] > 0 else 1.0) / (n - np.arange(n)) * n
    seg = ac[lo:hi + 1]
    # the first local maximum nearly as high as the best one (not a multiple of the period)
    peaks = [k for k in range(1, seg.size - 1) if seg[k] >= seg[k - 1] and seg[k] >= seg[k + 1]]
    best = float(seg.max())
    good = [k for k in peaks if seg[k] >= 0.8 * best]
    lag = lo + (good[0] if good else int(np.argmax(seg)))
    # refine by a parabola through the peak
    if lo < lag < hi:
        y0, y1, y2 = ac[lag - 1], ac[lag], ac[lag + 1]
        den = y0 - 2 * y1 + y2
        if den < 0:
            return (lag + 0.5 * (y0 - y2) / den) / fps
    return lag / fps


def pose_features(positions, fps, velocity_weight=0.1) -> np.ndarray:
    """(F, 6J) features: root-relative joint positions and ``velocity_weight`` (s) x velocities.

    The root's horizontal position is removed (its height is kept); velocities are central
    differences (one-sided at the ends).
    """
    P = np.asarray(positions, dtype=float)
    rel = P.copy()
    rel[..., 0] -= P[:, :1, 0]
    rel[..., 2] -= P[:, :1, 2]
    vel = np.gradient(P, 1.0 / fps, axis=0)
    return np.concatenate([rel.reshape(len(P), -1), velocity_weight * vel.reshape(len(P), -1)], axis=1)


def find_loop(motion: Motion, min_length=None, max_length=None, velocity_weight=0.1, foot="l_foot"):
    """Best loop ``(start, end, cost)`` in a clip: frames ``start < end`` with similar pose and velocity.

    ``min_length`` / ``max_length`` are in frames; by default 0.8 and 1.25 times the stride
    period estimated from the height of joint ``foot``. ``cost`` is the RMS feature distance
    (metres).
    """
    P = motion.positions()
    F = P.shape[0]
    if min_length is None or max_length is None:
        per = estimate_period(P[:, motion.skeleton.index(foot), 1], motion.fps)
        min_length = int(round(0.8 * per * motion.fps)) if min_length is None else min_length
        max_length = int(round(1.25 * per * motion.fps)) if max_length is None else max_length
    min_length, max_length = int(min_length), int(min(max_length, F - 1))
    if min_length < 3 or max_length < min_length:
        raise PdeanimError(f"find_loop: need 3 <= min_length <= max_length < frames ({F}); "
                           f"got {min_length}, {max_length}")
    X = pose_features(P, motion.fps, velocity_weight)
    sq = np.sum(X * X, axis=1)
    D = sq[:, None] + sq[None, :] - 2 * X @ X.T
    i, j = np.indices(D.shape)
    lag = j - i
    # skip the first and last frames: their one-sided velocities are less accurate
    ok = (lag >= min_length) & (lag <= max_length) & (i >= 2) & (j <= F - 3)
    if not np.any(ok):
        raise PdeanimError(f"find_loop: no frame pair {min_length}..{max_length} frames apart in a clip of {F}")
    D = np.where(ok, np.maximum(D, 0.0), np.inf)
    k = int(np.argmin(D))
    s, e = divmod(k, F)
    return s, e, float(np.sqrt(D[s, e] / P.shape[1]))


def _d_start(y, h):
    return (-3 * y[0] + 4 * y[1] - y[2]) / (2 * h)


def _d_end(y, h):
    return (3 * y[-1] - 4 * y[-2] + y[-3]) / (2 * h)


@dataclass
class MocapCycle(PoseSequenceFK):
    """A closed cycle from motion capture, evaluated by periodic splines.

    Attributes
    ----------
    skeleton, period (s), frames (N), in_place
    times : (N,) on [0, T)
    rotations : (N, J, 3, 3)
    root_translation : (N, 3)
    forward_offset : (3,) root advance per cycle (zero in place)
    metadata : dict (source frames, loop cost, residuals before closing)
    """

    skeleton: object
    period: float
    frames: int
    in_place: bool
    forward_offset: np.ndarray
    _q: CubicSpline = field(repr=False, default=None)
    _x: CubicSpline = field(repr=False, default=None)
    metadata: dict = field(default_factory=dict)
    times: np.ndarray = field(default=None, repr=False)
    rotations: np.ndarray = field(default=None, repr=False)
    root_translation: np.ndarray = field(default=None, repr=False)

    @property
    def fps(self) -> float:
        return self.frames / self.period

    def evaluate(self, times) -> dict:
        """Rotations ``(n, J, 3, 3)`` and root translation ``(n, 3)`` at any times (s)."""
        t = np.atleast_1d(np.asarray(times, dtype=float))
        k = np.floor(t / self.period)
        tau = t - k * self.period
        q = self._q(tau)
        q = q / np.linalg.norm(q, axis=-1, keepdims=True)
        root = self._x(tau) + (k[:, None] + tau[:, None] / self.period) * self.forward_offset
        return {"rotations": quat_to_matrix(q), "root_translation": root}

    def treadmill_velocity(self) -> np.ndarray:
        """(3,) velocity to add to in-place positions to get the world frame (ground at rest).

        In place: the mean horizontal root velocity that was removed; otherwise zero.
        """
        if not self.in_place:
            return np.zeros(3)
        d = np.asarray(self.metadata.get("residual_root_m", np.zeros(3)), dtype=float) * [1.0, 0.0, 1.0]
        return d / self.period

    def seam_error(self) -> dict:
        """Mismatch of the raw splines between t = 0 and t = T: value and first derivative."""
        T = self.period
        out = {}
        for name, sp in (("rotation", self._q), ("root", self._x)):
            out[name] = float(np.abs(sp(T) - sp(0.0)).max())
            out[name + "_velocity"] = float(np.abs(sp(T, 1) - sp(0.0, 1)).max())
        return out


def make_cycle(motion: Motion, start: int, end: int, frames: int | None = None, in_place: bool = True,
               face_forward: bool = True) -> MocapCycle:
    """Close the loop ``motion[start..end]`` (``end`` is the frame matching ``start``) and resample.

    Parameters
    ----------
    motion : Motion
    start, end : int
        Loop frames; the period is ``(end - start) / fps``.
    frames : int, optional
        Stored frames N on [0, T); default ``end - start``.
    in_place : bool
        Remove the horizontal drift (treadmill) or keep it as a per-cycle forward offset.
    face_forward : bool
        Turn the clip about Y so that it travels along +Z.
    """
    F = motion.n_frames
    if not (0 <= start and start + 3 <= end < F):
        raise PdeanimError(f"make_cycle: need 0 <= start, start + 3 <= end < {F}; got start={start}, end={end}")
    n = end - start
    h = 1.0 / motion.fps
    T = n * h
    N = n if frames is None else int(frames)
    if N < 2:
        raise PdeanimError(f"make_cycle: frames must be >= 2, got {frames}")
    R = motion.rotations[start:end + 1].copy()
    x = motion.root_translation[start:end + 1].copy()
    sk = motion.skeleton
    rest_root = sk.offsets[0]
    drift = x[-1] - x[0]
    if face_forward and np.hypot(drift[0], drift[2]) > 1e-6:
        th = np.arctan2(drift[0], drift[2])
        Ry = rotation_y(-th)
        R[:, 0] = Ry @ R[:, 0]
        glob = x + rest_root
        x = glob @ Ry.T - rest_root
        drift = x[-1] - x[0]
    tau = np.arange(n + 1) * h
    g = tau * (tau - T) / T
    # rotations: hemisphere-continuous quaternions, then the seam correction
    q = matrix_to_quat(R)
    for k in range(1, n + 1):
        flip = np.sum(q[k] * q[k - 1], axis=-1) < 0
        q[k, flip] *= -1
    r = quat_mul(q[0], quat_conj(q[-1]))
    rho = quat_log(r)  # (J, 3)
    rel0 = quat_log(quat_mul(q[:3], quat_conj(q[0])[None]))
    reln = quat_log(quat_mul(q[-3:], quat_conj(q[-1])[None]))
    w0 = _d_start(rel0, h)
    wn = _d_end(reln, h)
    # end velocity carried to the start pose by the residual rotation
    wn = np.einsum("jab,jb->ja", quat_to_matrix(r), wn)
    b = -(wn - w0) / 2
    corr = quat_exp(rho[None] * (tau / T)[:, None, None] + b[None] * g[:, None, None])
    qc = quat_mul(corr, q)
    qc[-1] = qc[0]
    for k in range(1, n + 1):
        flip = np.sum(qc[k] * qc[k - 1], axis=-1) < 0
        qc[k, flip] *= -1
    if np.any(np.sum(qc[-1] * qc[0], axis=-1) < 0):
        raise PdeanimError("make_cycle: the loop turns a joint by a full revolution; pick other loop frames")
    qc[-1] = qc[0]
    # root: linear drift removal plus quadratic velocity correction
    keep = np.zeros(3) if in_place else np.array([drift[0], 0.0, drift[2]])
    xc = x - tau[:, None] / T * drift
    v0 = _d_start(x, h)
    vn = _d_end(x, h)
    xc = xc - g[:, None] * (vn - v0) / 2
    if in_place:
        xc[:, [0, 2]] -= xc[:-1, [0, 2]].mean(axis=0) + rest_root[[0, 2]]
    xc[-1] = xc[0]
    qs = CubicSpline(tau, qc.reshape(n + 1, -1), bc_type="periodic")
    xs = CubicSpline(tau, xc, bc_type="periodic")
    J = sk.n_joints

    class _QS:
        def __call__(self, t, nu=0):
            return qs(t, nu).reshape(np.shape(t) + (J, 4))

    cyc = MocapCycle(sk, T, N, bool(in_place), keep, _QS(), xs)
    ang = 2 * np.arccos(np.clip(np.abs(r[:, 0]), 0, 1))
    cyc.metadata = {"start": int(start), "end": int(end), "source_fps": motion.fps, "period_s": T,
                    "residual_rotation_deg_max": float(np.degrees(ang.max())),
                    "residual_root_m": [float(v) for v in (x[-1] - x[0])],
                    "forward_offset_m": [float(v) for v in keep]}
    cyc.times = np.arange(N) * (T / N)
    e = cyc.evaluate(cyc.times)
    cyc.rotations = e["rotations"]
    cyc.root_translation = e["root_translation"]
    return cyc


def extract_cycle(motion: Motion, frames: int | None = None, in_place: bool = True, **find_kw) -> MocapCycle:
    """:func:`find_loop` then :func:`make_cycle`; the loop cost is recorded in the metadata."""
    s, e, cost = find_loop(motion, **find_kw)
    cyc = make_cycle(motion, s, e, frames=frames, in_place=in_place)
    cyc.metadata["loop_cost_m"] = cost
    return cyc
