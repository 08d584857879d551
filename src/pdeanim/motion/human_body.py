"""Skeleton-driven PDE bodies: skeleton pose -> skinned curves -> PDE grids -> mesh frames.

A :class:`HumanBody` is a set of *parts*, each a chain of closed boundary curves
(``3p + 1`` curves for p order-4 patches, all with the same K samples, metres,
Y up, facing +Z) plus the skeleton that drives them:

* a **root part** (the torso with the head) whose curves are all skinned;
* **blended parts** (arms, legs): their first curve is not stored but drawn
  in the (u, v) domain of one patch of their parent part (``blend_uv``, K
  points) and *evaluated on the moved parent surface every frame*, so the
  join is watertight (the paper's Fig. 2); their other curves are skinned;
* **free parts** (feet): all curves skinned, overlapping another part.

Every curve point is bound to up to four joints (linear-blend or
dual-quaternion skinning of the *curves*, never of a dense mesh). Each frame the
PDE surface of every patch is regenerated from the moved curves with one
batched spectral solve (:class:`BatchSolver`, the multi-patch form of
:class:`pdeanim.pde.solver.PatchSolver`: per frame one real FFT and two small
matrix products for all patches together). The blend curves are a precomputed
linear map of the parent patch's curves. The mesh topology is computed once at
rest (:class:`pdeanim.pde.mesh.GridTopology`); a frame's vertices are a gather
from its grids.

Joint transforms follow :class:`pdeanim.motion.skeleton.Skeleton`: joint j's
skinning matrix is ``G_j(t) G_j(rest)^-1``.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import PdeanimError
from ..pde.body import chain_patch_count
from ..pde.mesh import grid_topology
from ..pde.solver import SpectralSolver

__all__ = ["BodyPart", "HumanBody", "BatchSolver", "proximity_weights", "skin_points",
           "walker_metrics", "SKINNING"]

SKINNING = ("lbs", "dqs")


# --------------------------------------------------------------------------- batched solver

class BatchSolver:
    """Solve many order-4/6 patches of the same K on one (u, v) grid at once.

    Parameters
    ----------
    order, smoothing, modes, K, remainder : as for :class:`~pdeanim.pde.solver.SpectralSolver`
    u : (nu,) rows in [0, 1]
    v : (nv,) columns in [0, 2π)

    The result of :meth:`solve_curves` for patch b equals
    ``PatchSolver(...).solve_curves(curves[b])`` to rounding.
    """

    def __init__(self, order, smoothing, modes, K, u, v, remainder=True, scale=None):
        from ..pde.solver import default_scale, normalise_order

        self.N = normalise_order(order)
        self.spectral = SpectralSolver(self.N, smoothing, modes, K, remainder)
        self.u = np.asarray(u, float)
        self.v = np.asarray(v, float)
        self.K = int(K)
        self.scale = default_scale(self.N) if scale is None else scale
        self._T = self.spectral.transfer(self.u)  # (nb, nu, 2N)
        self._W = self.spectral.synthesis(self.v)  # (2nb, nv)
        self._Tc = self._T.astype(complex)
        self._on_samples = (self.v.size == self.K and bool(remainder)
                            and np.allclose(self.v, 2 * np.pi * np.arange(self.K) / self.K))

    def conditions(self, curves) -> np.ndarray:
        """(..., 2N, K, 3) boundary conditions from (..., 2N, K, 3) position curves."""
        c = curves
        if self.N == 2:
            s = float(self.scale)
            return np.stack([c[..., 0, :, :], s * (c[..., 1, :, :] - c[..., 0, :, :]),
                             c[..., 3, :, :], s * (c[..., 3, :, :] - c[..., 2, :, :])], axis=-3)
        s1, s2 = (self.scale, self.scale * (self.scale - 1)) if np.ndim(self.scale) == 0 else self.scale
        P0, P1, P2, P3, P4, P5 = (c[..., i, :, :] for i in range(6))
        return np.stack([P0, s1 * (P1 - P0), s2 * (P2 - 2 * P1 + P0),
                         P5, s1 * (P5 - P4), s2 * (P5 - 2 * P4 + P3)], axis=-3)

    def solve_conditions(self, cond) -> np.ndarray:
        """(B, nu, nv, 3) surfaces from (B, 2N, K, 3) conditions."""
        B = cond.shape[0]
        S = np.fft.rfft(cond, axis=2)  # (B, 2N, nb, 3)
        nb = S.shape[2]
        S = S.transpose(2, 1, 0, 3).reshape(nb, 2 * self.N, B * 3)  # (nb, 2N, B*3)
        Y = self._Tc @ S  # (nb, nu, B*3)
        nu = Y.shape[1]
        if self._on_samples:
            # the columns are the curves' own samples: the synthesis is an inverse real FFT
            Y = np.ascontiguousarray(Y.transpose(1, 2, 0))  # (nu, B*3, nb)
            X = np.fft.irfft(Y, n=self.K, axis=2)  # (nu, B*3, K)
            return X.reshape(nu, B, 3, self.K).transpose(1, 0, 3, 2)
        Z = np.concatenate([Y.real.reshape(nb, -1), Y.imag.reshape(nb, -1)], axis=0)
        X = self._W.T @ Z  # (nv, nu*B*3)
        return X.reshape(-1, nu, B, 3).transpose(2, 1, 0, 3)

    def solve_curves(self, curves) -> np.ndarray:
        """(B, nu, nv, 3) surfaces from (B, 2N, K, 3) position curves."""
        return self.solve_conditions(self.conditions(np.asarray(curves, float)))

    def point_map(self, u, v) -> np.ndarray:
        """(P, 2N, K) matrix E with ``X(u_i, v_i) = Σ E[i] * curves`` for one patch's position curves.

        The surface at fixed parameter points is linear in the curves, so the
        blend curve of a child on a moving parent is one small product per frame.
        """
        u = np.atleast_1d(np.asarray(u, float))
        v = np.atleast_1d(np.asarray(v, float))
        n = 2 * self.N
        T = self.spectral.transfer(u)  # (nb, P, 2N)
        W = self.spectral.synthesis(v)  # (2nb, P)
        nb = T.shape[0]
        # impulse responses: curve c, sample k -> point i (x coordinate of a unit impulse)
        imp = np.zeros((n * self.K, n, self.K, 3))
        imp[np.arange(n * self.K), np.repeat(np.arange(n), self.K), np.tile(np.arange(self.K), n), 0] = 1.0
        cond = self.conditions(imp)[..., 0]  # (nK, 2N, K)
        S = np.fft.rfft(cond, axis=2)  # (nK, 2N, nb)
        X = np.zeros((n * self.K, u.size))
        for b in range(nb):  # per frequency bin: (nK, 2N) @ (2N, P)
            Yb = S[:, :, b] @ T[b].T
            X += W[b] * Yb.real + W[nb + b] * Yb.imag
        return X.T.reshape(-1, n, self.K)


# --------------------------------------------------------------------------- skinning

def _segment_distance(p, a, b):
    """(P, S) distance from points (P, 3) to segments a (S, 3) -> b (S, 3)."""
    ab = b - a
    L2 = np.maximum(np.sum(ab * ab, axis=1), 1e-18)
    t = np.clip(np.einsum("psk,sk->ps", p[:, None, :] - a[None], ab) / L2, 0.0, 1.0)
    q = a[None] + t[..., None] * ab[None]
    return np.linalg.norm(p[:, None, :] - q, axis=2)


def proximity_weights(points, segments, bones, power=6.0, max_influences=4):
    """Skin weights of points from their distance to bone segments.

    Parameters
    ----------
    points : (P, 3)
    segments : (S, 2, 3)
        Bone segments (joint -> its child), one per candidate bone.
    bones : (S,) int
        Joint index of each segment.
    power : float
        Weight ∝ d^-power: high powers give a tight blend at the joints.
    max_influences : int

    Returns
    -------
    joints : (P, max_influences) int, weights : (P, max_influences) float (rows sum to 1)
    """
    p = np.asarray(points, float).reshape(-1, 3)
    seg = np.asarray(segments, float)
    d = _segment_distance(p, seg[:, 0], seg[:, 1])  # (P, S)
    d = np.maximum(d, 1e-4)
    w = (d.min(axis=1, keepdims=True) / d) ** power
    k = min(max_influences, w.shape[1])
    order = np.argsort(-w, axis=1)[:, :k]
    ww = np.take_along_axis(w, order, axis=1)
    ww[ww < 1e-3] = 0.0
    ww /= ww.sum(axis=1, keepdims=True)
    jj = np.asarray(bones, np.int64)[order]
    if k < max_influences:
        pad = max_influences - k
        jj = np.concatenate([jj, np.repeat(jj[:, :1], pad, 1)], 1)
        ww = np.concatenate([ww, np.zeros((len(p), pad))], 1)
    return jj, ww


def skin_points(rest_points, joints, weights, skin_matrices, method="lbs"):
    """Skin points with per-joint rigid transforms (an adapter over :mod:`pdeanim.motion.skin`).

    Parameters
    ----------
    rest_points : (P, 3)
    joints, weights : (P, k)
    skin_matrices : (F, J, 4, 4)
        ``G_j(t) G_j(rest)^-1`` per frame and joint.
    method : 'lbs' (linear blend) or 'dqs' (dual quaternion, Kavan et al. 2007)

    Returns
    -------
    (F, P, 3)
    """
    from .skin import dual_quaternion_skinning, linear_blend_skinning

    M = np.asarray(skin_matrices, float)
    if method not in SKINNING:
        raise PdeanimError(f"unknown skinning {method!r}; valid: {', '.join(SKINNING)}")
    eye = np.broadcast_to(np.eye(4), M.shape[1:])
    fn = linear_blend_skinning if method == "lbs" else dual_quaternion_skinning
    return fn(rest_points, joints, weights, eye, M)


# --------------------------------------------------------------------------- the body

@dataclass
class BodyPart:
    """One chain of curves of a :class:`HumanBody`.

    Attributes
    ----------
    name : str
    curves : (C, K, 3)
        Rest curves, C = 3p + 1. For a blended part curve 0 is replaced by the
        blend curve evaluated on the parent (the stored one is its rest value).
    parent : str or None
        Name of the part it is blended to (None: root or free part).
    parent_patch : int
        Patch of the parent holding the blend curve.
    blend_uv : (K, 2) or None
        The blend curve in that patch's (u, v) domain.
    joints, weights : (C, K, 4)
        Skin binding of every curve point.
    role : str
        'torso', 'arm', 'leg', 'foot', ... (free text used by metrics: 'foot' parts give the soles).
    side : str
        'l', 'r' or ''.
    """

    name: str
    curves: np.ndarray
    parent: str | None = None
    parent_patch: int = 0
    blend_uv: np.ndarray | None = None
    joints: np.ndarray | None = None
    weights: np.ndarray | None = None
    role: str = ""
    side: str = ""

    @property
    def n_patches(self) -> int:
        return chain_patch_count(len(self.curves), 4)


@dataclass
class HumanBody:
    """A skeleton-driven multi-part PDE body (see the module docstring).

    Parameters
    ----------
    skeleton : pdeanim.motion.skeleton.Skeleton
    parts : list of BodyPart (parents before children)
    grid : (NU, NV)
        Per patch, NV counting the seam column; NV − 1 must equal K.
    smoothing : float
    metadata : dict
    """

    skeleton: object
    parts: list
    grid: tuple = (41, 41)
    smoothing: float = 1.0
    metadata: dict = field(default_factory=dict)

    def __post_init__(self):
        self.grid = (int(self.grid[0]), int(self.grid[1]))
        Ks = {p.curves.shape[1] for p in self.parts}
        if len(Ks) != 1:
            raise PdeanimError(f"HumanBody: every part needs the same K samples per curve, got {sorted(Ks)}")
        self.K = Ks.pop()
        names = [p.name for p in self.parts]
        self._index = {n: i for i, n in enumerate(names)}
        for i, p in enumerate(self.parts):
            if p.parent is not None and self._index.get(p.parent, i) >= i:
                raise PdeanimError(f"HumanBody: part {p.name!r} is blended to {p.parent!r}, which must be "
                                   f"listed before it; parts: {names}")
            if p.joints is None or p.weights is None:
                raise PdeanimError(f"HumanBody: part {p.name!r} has no skin binding")
        self._setup()

    # -- precomputation -------------------------------------------------------------------
    def set_grid(self, grid):
        """Change the per-patch grid (recomputes the solver and the topology)."""
        self.grid = (int(grid[0]), int(grid[1]))
        self._setup()

    def _setup(self):
        nu, nv = self.grid
        K = self.K
        u = np.linspace(0.0, 1.0, nu)
        # columns: the K curve samples (so a blended part's first row lies on its parent exactly),
        # or an (nv-1)-column resampling when the grid asks for another count
        ncol = nv - 1
        v = 2 * np.pi * np.arange(ncol) / ncol
        self.solver = BatchSolver(2, self.smoothing, None, K, u, v)
        self._blend_solver = BatchSolver(2, self.smoothing, None, K, u, 2 * np.pi * np.arange(K) / K)
        # flat skin arrays over all curve points
        self._offsets = []  # start index of each part's points
        pts, jj, ww = [], [], []
        off = 0
        for p in self.parts:
            self._offsets.append(off)
            pts.append(p.curves.reshape(-1, 3))
            jj.append(p.joints.reshape(-1, p.joints.shape[-1]))
            ww.append(p.weights.reshape(-1, p.weights.shape[-1]))
            off += p.curves.shape[0] * K
        self._rest_points = np.concatenate(pts)
        self._joints = np.concatenate(jj)
        self._weights = np.concatenate(ww)
        self._patch_start = np.cumsum([0] + [p.n_patches for p in self.parts])
        self._blend_maps = {}
        for i, p in enumerate(self.parts):
            if p.parent is not None:
                self._blend_maps[i] = self.solver.point_map(p.blend_uv[:, 0], p.blend_uv[:, 1])  # (K, 4, K)
        G = self.skeleton.fk(self.skeleton.rest_rotations(1))[0]
        self._rest_inv = np.linalg.inv(G)
        grids = self._grids_from_curves(self.rest_curves())
        self.topology = grid_topology(grids)
        self.faces = self.topology.faces
        self.part_of_vertex = self.topology.part
        # vertex -> index into the solver's flat output (B, nu, ncol, 3): one gather per frame
        src = []
        for i in range(len(self.parts)):
            a, b = self._patch_start[i], self._patch_start[i + 1]
            idx = [np.arange(nu * ncol).reshape(nu, ncol) + a * nu * ncol]
            idx += [(np.arange(nu * ncol).reshape(nu, ncol) + k * nu * ncol)[1:] for k in range(a + 1, b)]
            src.append(np.concatenate(idx).ravel())
        self._flat_take = np.concatenate(src)[self.topology.take]

    def rest_curves(self) -> list:
        """Per-part rest curves (C, K, 3) with blend curves evaluated on the rest parents."""
        return self._assemble([p.curves.copy() for p in self.parts])

    def _assemble(self, curves):
        """Replace curve 0 of every blended part by its blend curve on the (moved) parent."""
        for i, p in enumerate(self.parts):
            if p.parent is None:
                continue
            j = self._index[p.parent]
            k = p.parent_patch
            pc = curves[j][3 * k:3 * k + 4]  # (4, K, 3)
            curves[i][0] = np.einsum("ick,ckd->id", self._blend_maps[i], pc)
        return curves

    def _solve_flat(self, curves) -> np.ndarray:
        """(B, nu, ncol, 3) contiguous surfaces of every patch of every part."""
        sets = []
        for c in curves:
            p = chain_patch_count(len(c), 4)
            sets.extend(c[3 * k:3 * k + 4] for k in range(p))
        return np.ascontiguousarray(self.solver.solve_curves(np.stack(sets)))

    def _grids_from_curves(self, curves, stacked=True):
        X = self._solve_flat(curves)  # (B, nu, ncol, 3)
        out = []
        for i in range(len(self.parts)):
            a, b = self._patch_start[i], self._patch_start[i + 1]
            g = [X[a]] + [X[k][1:] for k in range(a + 1, b)]
            out.append(np.concatenate(g, axis=0))
        return out

    # -- evaluation -------------------------------------------------------------------------
    @property
    def n_vertices(self) -> int:
        return len(self.topology.take)

    @property
    def part_names(self) -> list:
        return [p.name for p in self.parts]

    def rest_vertices(self) -> np.ndarray:
        return self.topology.vertices(self._grids_from_curves(self.rest_curves()))

    def skin_matrices(self, rotations, root_translation=None) -> np.ndarray:
        """(F, J, 4, 4) ``G(t) G(rest)^-1``."""
        G = self.skeleton.fk(rotations, root_translation)
        return G @ self._rest_inv

    def skinned_curves(self, skin_matrices, skinning="lbs") -> np.ndarray:
        """(F, P, 3) all curve points, moved (before blend curves are re-evaluated)."""
        if skinning not in SKINNING:
            raise PdeanimError(f"unknown skinning {skinning!r}; valid: {', '.join(SKINNING)}")
        return skin_points(self._rest_points, self._joints, self._weights, skin_matrices, skinning)

    def frame_curves(self, points) -> list:
        """Split flat skinned points (P, 3) into per-part curves and re-evaluate the blends."""
        K = self.K
        curves = []
        for i, p in enumerate(self.parts):
            a = self._offsets[i]
            curves.append(points[a:a + p.curves.shape[0] * K].reshape(-1, K, 3))
        return self._assemble(curves)

    def frames(self, rotations, root_translation=None, skinning="lbs", progress=False,
               return_spine=False):
        """Mesh vertices of every frame.

        Parameters
        ----------
        rotations : (F, J, 3, 3) local joint rotations
        root_translation : (F, 3), optional
        skinning : 'lbs' or 'dqs'
        progress : bool
            Print a progress line on stderr.

        Returns
        -------
        (F, V, 3) vertices (and the (F, S, 3) torso spine with ``return_spine``).
        """
        M = self.skin_matrices(rotations, root_translation)
        F = M.shape[0]
        V = self.n_vertices
        out = np.empty((F, V, 3))
        spine = []
        t0 = time.perf_counter()
        for f in range(F):
            pts = self.skinned_curves(M[f:f + 1], skinning)[0]
            X = self._solve_flat(self.frame_curves(pts))
            out[f] = X.reshape(-1, 3)[self._flat_take]
            if return_spine:
                p0 = self._patch_start[1]
                spine.append(np.concatenate([X[0]] + [X[k][1:] for k in range(1, p0)]).mean(axis=1))
            if progress and (f % 10 == 9 or f == F - 1):
                el = time.perf_counter() - t0
                print(f"\r  PDE body frames {f + 1}/{F} ({el:.1f} s)", end="" if f < F - 1 else "\n",
                      file=sys.stderr, flush=True)
        if return_spine:
            return out, np.stack(spine)
        return out

    def sole_vertices(self, side: str, height: float = 0.01) -> np.ndarray:
        """Indices of the vertices of the ``side`` foot within ``height`` of its lowest rest vertex."""
        rest = self.rest_vertices()
        ids = [i for i, p in enumerate(self.parts) if p.role == "foot" and p.side == side]
        if not ids:
            raise PdeanimError(f"this body has no foot part on side {side!r}")
        mask = np.isin(self.part_of_vertex, ids)
        y = rest[:, 1]
        low = y[mask].min()
        return np.nonzero(mask & (y <= low + height))[0]

    def foot_vertices(self, side: str) -> np.ndarray:
        ids = [i for i, p in enumerate(self.parts) if p.role == "foot" and p.side == side]
        return np.nonzero(np.isin(self.part_of_vertex, ids))[0]


# --------------------------------------------------------------------------- walker metrics

def _intervals(flags):
    """Runs of True in a cyclic bool array: list of index arrays."""
    flags = np.asarray(flags, bool)
    n = flags.size
    if flags.all():
        return [np.arange(n)]
    if not flags.any():
        return []
    start = int(np.argmin(flags))  # a False frame: runs do not wrap across it
    order = (np.arange(n) + start) % n
    runs, cur = [], []
    for i in order:
        if flags[i]:
            cur.append(i)
        elif cur:
            runs.append(np.array(cur))
            cur = []
    if cur:
        runs.append(np.array(cur))
    return runs


def walker_metrics(frames, soles: dict, fps: float, treadmill_velocity=(0.0, 0.0, 0.0),
                   contact_height=0.005, floor=0.0, forward_offset=(0.0, 0.0, 0.0)) -> dict:
    """Gait metrics measured on mesh vertices (the way an outside tool sees the .glb).

    Parameters
    ----------
    frames : (F, V, 3) one cycle on [0, T)
    soles : dict side -> (n,) vertex indices of that foot's sole
    fps : float
    treadmill_velocity : (3,)
        Added as ``v t`` to make an in-place cycle's planted foot stationary.
    contact_height : float
        A foot is in contact when its lowest sole vertex is within this of the floor (m).
    forward_offset : (3,)
        Root advance per cycle (frame F = frame 0 + offset), for slide across the seam.

    Returns
    -------
    dict with per-foot stance fractions, double support and flight fractions,
    ground penetration (max depth of any sole vertex below the floor, m),
    foot slide per step (m, horizontal motion of the lowest sole vertices
    while in contact, treadmill frame), steps per minute, step length.
    """
    X = np.asarray(frames, float)
    F = X.shape[0]
    t = np.arange(F) / fps
    vel = np.asarray(treadmill_velocity, float)
    W = X + t[:, None, None] * vel  # world frame
    off = np.asarray(forward_offset, float) + vel * F / fps
    out = {"frames": F, "fps": float(fps), "period_s": F / fps}
    contact = {}
    pen = 0.0
    slides = []
    for side, idx in soles.items():
        y = X[:, idx, 1] - floor
        pen = max(pen, float(max(0.0, -y.min())))
        low = y.min(axis=1)
        c = low <= contact_height
        contact[side] = c
        out[f"stance_{side}"] = float(c.mean())
        side_slides = []
        for run in _intervals(c):
            # slip of the sole vertices touching the floor in both of two consecutive frames
            total = 0.0
            for i0, i1 in zip(run[:-1], run[1:]):
                both = (y[i0] <= contact_height) & (y[i1] <= contact_height)
                if not both.any():
                    continue
                shift = off[[0, 2]] if i1 < i0 else 0.0  # across the cycle seam
                d = W[i1, idx[both]][:, [0, 2]] + shift - W[i0, idx[both]][:, [0, 2]]
                total += float(np.linalg.norm(d, axis=1).mean())
            side_slides.append(total)
        slides.extend(side_slides)
        out[f"steps_{side}"] = len(side_slides)
    both = contact.get("l", np.zeros(F, bool)) & contact.get("r", np.zeros(F, bool))
    none = ~contact.get("l", np.zeros(F, bool)) & ~contact.get("r", np.zeros(F, bool))
    out["double_support"] = float(both.mean())
    out["flight"] = float(none.mean())
    out["flight_phases"] = len(_intervals(none))
    out["double_support_phases"] = len(_intervals(both))
    out["penetration_m"] = pen
    out["slide_per_step_m_max"] = float(max(slides)) if slides else 0.0
    out["slide_per_step_m_mean"] = float(np.mean(slides)) if slides else 0.0
    steps = sum(out.get(f"steps_{s}", 0) for s in soles)
    out["cadence_steps_per_min"] = steps / (F / fps) * 60.0
    speed = float(np.linalg.norm(off[[0, 2]])) / (F / fps)
    out["speed_m_s"] = speed
    out["step_length_m"] = speed * (F / fps) / steps if steps else 0.0
    return out


# --------------------------------------------------------------------------- cycles -> animations

def closure_errors(body: HumanBody, cycle, skinning="lbs", h=1e-4) -> dict:
    """Seam of a cycle measured on joints and on the PDE-surface vertices.

    Evaluates the motion at t = 0 and t = T (and ± h for the velocities) and
    compares, after removing the cycle's forward offset. Returns metres and m/s.
    """
    T = float(cycle.period)
    t = np.array([0.0, h, T, T + h, T - h, -h])
    e = cycle.evaluate(t)
    R, root = e["rotations"], e["root_translation"]
    off = np.asarray(getattr(cycle, "forward_offset", np.zeros(3)), float)
    J = body.skeleton.positions(R, root)
    X = body.frames(R, root, skinning)

    def errs(P):
        pose = np.abs(P[2] - off - P[0]).max()
        v0 = (P[1] - P[5]) / (2 * h)
        vT = (P[3] - P[4]) / (2 * h)
        return float(pose), float(np.abs(vT - v0).max())

    jp, jv = errs(J)
    vp, vv = errs(X)
    return {"joint_pose_m": jp, "joint_velocity_m_s": jv, "vertex_pose_m": vp, "vertex_velocity_m_s": vv}


def bone_length_error(skeleton, rotations, root_translation=None) -> float:
    """Largest relative change of any bone's length over the frames (FK keeps it at rounding)."""
    P = skeleton.positions(rotations, root_translation)
    par = skeleton.parents
    L0 = skeleton.bone_lengths[1:]
    L = np.linalg.norm(P[:, 1:] - P[:, par[1:]], axis=2)
    ok = L0 > 1e-9
    return float(np.abs(L[:, ok] / L0[ok] - 1).max())


def joint_walker_metrics(skeleton, cycle, contact_height=0.01) -> dict:
    """Stance / skate / penetration on the skeleton's sole joints (heel, toe end) for comparison."""
    P = skeleton.positions(cycle.rotations, cycle.root_translation)
    soles = {}
    names = []
    for side in ("l", "r"):
        ids = [skeleton.index(f"{side}_heel"), skeleton.index(f"{side}_toe_end")]
        soles[side] = np.arange(len(names), len(names) + 2)
        names += ids
    return walker_metrics(P[:, names], soles, cycle.fps, _treadmill(cycle), contact_height,
                          forward_offset=np.asarray(getattr(cycle, "forward_offset", np.zeros(3)), float))


def _treadmill(cycle) -> np.ndarray:
    if hasattr(cycle, "treadmill_velocity"):
        return np.asarray(cycle.treadmill_velocity(), float)
    meta = getattr(cycle, "metadata", None) or {}
    if meta.get("treadmill_velocity") is not None:
        return np.asarray(meta["treadmill_velocity"], float)
    if getattr(cycle, "in_place", False):
        # an in-place mocap cycle: the horizontal drift removed from the root, per second
        for key in ("forward_offset_m", "residual_root_m"):
            d = np.asarray(meta.get(key) or np.zeros(3), float) * [1.0, 0.0, 1.0]
            if np.linalg.norm(d) > 0:
                return d / float(cycle.period)
    return np.zeros(3)


def walk_animation(body: HumanBody, cycle, skinning="lbs", name="walk", progress=False,
                   metrics=True, treadmill_velocity=None, ground=False, contact_height=0.005) -> "Animation":
    """Animate a PDE body with a cycle (a :class:`~pdeanim.motion.gait.GaitCycle` or a mocap cycle).

    Parameters
    ----------
    body : HumanBody
    cycle : object with ``rotations (F, J, 3, 3)``, ``root_translation (F, 3)``, ``fps``,
        ``period``, ``forward_offset`` and ``evaluate(times)``
    skinning : 'lbs' or 'dqs'
    treadmill_velocity : (3,), optional
        For in-place mocap cycles: the walking velocity removed from the root.
    ground : bool
        Shift the whole cycle vertically so that the lowest sole vertex over the
        cycle is on y = 0 (for motion capture, whose feet were grounded on the
        source skeleton's joints, not on this body's soles).
    contact_height : float
        Sole height (m) counted as floor contact by the metrics.

    Returns
    -------
    pdeanim.animation.Animation
        Frames (F, V, 3) in metres, the torso spine, metadata with the
        measured metrics (vertex soles and joints), the cycle's forward offset
        and treadmill velocity.
    """
    from ..animation import Animation

    frames, spine = body.frames(cycle.rotations, cycle.root_translation, skinning, progress=progress,
                                return_spine=True)
    tv = _treadmill(cycle) if treadmill_velocity is None else np.asarray(treadmill_velocity, float)
    shift = 0.0
    if ground:
        soles_all = np.concatenate([body.foot_vertices(s) for s in ("l", "r")])
        shift = -float(frames[:, soles_all, 1].min())
        frames[..., 1] += shift
        spine[..., 1] += shift
    off = np.asarray(getattr(cycle, "forward_offset", np.zeros(3)), float)
    meta = {"units": "m", "up": "+Y", "front": "+Z", "skinning": skinning,
            "grid": list(body.grid), "body": body.metadata.get("name", "body"),
            "parts": body.part_names, "forward_offset_m": off.tolist(),
            "treadmill_velocity_m_s": tv.tolist(), "in_place": bool(getattr(cycle, "in_place", True)),
            "ground_shift_m": shift, "contact_height_m": contact_height}
    if metrics:
        soles = {s: body.sole_vertices(s) for s in ("l", "r")}
        m = walker_metrics(frames, soles, cycle.fps, tv, contact_height, forward_offset=off)
        meta["metrics"] = {"vertices": m,
                           "joints": joint_walker_metrics(body.skeleton, cycle, max(contact_height, 0.01)),
                           "closure": closure_errors(body, cycle, skinning),
                           "bone_length_rel_error": bone_length_error(body.skeleton, cycle.rotations,
                                                                      cycle.root_translation)}
        meta["sole_vertices"] = {s: soles[s].tolist() for s in soles}
    return Animation(frames, body.faces.copy(), float(cycle.fps), spine, meta, name)


class HangingArmsAdapter:
    """A procedural gait re-expressed for a skeleton whose rest arms are not hanging down.

    The built-in gaits rotate the arms relative to a rest pose with the arms
    hanging straight down. For a rest A-pose (MakeHuman), with ``A`` the
    rotation taking "down" onto the rest upper-arm direction, the upper arm's
    local rotation becomes ``R A^-1`` and the forearm's and hand's ``A R A^-1``,
    so the arm ends in the same world directions as on the built-in skeleton.
    Everything else passes through. For hanging rest arms A = I (no change).
    """

    def __init__(self, cycle, skeleton):
        from .skeleton import rotation_between

        self._cycle = cycle
        P = skeleton.rest_positions()
        ix = skeleton.index
        self._fix = []
        for side in ("l", "r"):
            d = P[ix(f"{side}_forearm")] - P[ix(f"{side}_upper_arm")]
            A = rotation_between(np.array([0.0, -1.0, 0.0]), d)
            self._fix.append((ix(f"{side}_upper_arm"), ix(f"{side}_forearm"), ix(f"{side}_hand"), A))
        self.rotations = self._correct(cycle.rotations)

    def _correct(self, R):
        R = np.array(R, dtype=float)
        for ju, jf, jh, A in self._fix:
            R[:, ju] = R[:, ju] @ A.T
            R[:, jf] = A @ R[:, jf] @ A.T
            R[:, jh] = A @ R[:, jh] @ A.T
        return R

    def evaluate(self, times):
        e = dict(self._cycle.evaluate(times))
        e["rotations"] = self._correct(e["rotations"])
        return e

    def __getattr__(self, name):
        return getattr(self._cycle, name)


# --------------------------------------------------------------------------- foot plants for motion capture

def _runs_clean(flags, min_len=3, max_gap=2):
    """Cyclic contact flags without runs shorter than ``min_len`` or gaps shorter than ``max_gap``."""
    f = np.asarray(flags, bool).copy()
    for run in _intervals(~f):  # fill short gaps
        if len(run) <= max_gap and len(run) < f.size:
            f[run] = True
    for run in _intervals(f):  # drop blips
        if len(run) < min_len and len(run) < f.size:
            f[run] = False
    return f


def _hinge_side(skeleton, mid):
    """(3,) rest direction, perpendicular to the upper bone and the hinge axis, that joint
    ``mid`` (a knee) moves to when it flexes: in the upper bone's frame, so ``G_upper @ side``
    is where that bone's own pose sends the knee, defined even for a straight leg."""
    d1 = skeleton.offsets[mid] / np.linalg.norm(skeleton.offsets[mid])
    h = np.asarray(skeleton.limits[skeleton.names[mid]].axis, float)
    h = h - np.dot(h, d1) * d1
    h /= np.linalg.norm(h)
    return np.cross(h, -d1)


class PlantedCycle:
    """A motion-capture cycle with its feet planted: no sliding and no floating during contact.

    Contacts are found on the sole joints (heel, toe end): low (within ``height``
    of the floor, the 5th percentile of their heights) and slow (under ``speed``
    m/s in the world frame). During each contact the ankle is moved so that the
    lower sole joint stays where it was at the middle of the contact and sits on
    y = 0; the correction eases in and out over ``ease`` frames either side and
    is a periodic cubic spline in time, so the cycle stays seamless in pose and
    velocity. The legs are re-solved with two-bone IK (knee in the mocap thigh's
    own hinge plane, so the swivel follows the capture; foot orientation kept).
    :meth:`fk` and :meth:`positions` give the planted joints, the ones the
    surface is skinned with.
    """

    def __init__(self, cycle, body, height=0.04, speed=0.6, ease=4, drop_percentile=50.0):
        from scipy.interpolate import CubicSpline

        skeleton = body.skeleton
        self._cycle = cycle
        self.skeleton = skeleton
        self.period = float(cycle.period)
        self.frames = int(cycle.frames)
        self.in_place = bool(getattr(cycle, "in_place", True))
        self.forward_offset = np.asarray(getattr(cycle, "forward_offset", np.zeros(3)), float)
        self._tv = _treadmill(cycle)
        self.metadata = dict(getattr(cycle, "metadata", {}) or {})
        self.metadata["treadmill_velocity"] = self._tv.tolist()
        sk = skeleton
        ix = sk.index
        F, T = self.frames, self.period
        t = np.arange(F) * T / F
        # the body's own sole vertices, carried rigidly by the foot bones (world frame)
        G = sk.fk(cycle.rotations, cycle.root_translation)
        G0 = sk.fk(sk.rest_rotations(1))[0]
        rest = body.rest_vertices()
        sole = {}
        for s in ("l", "r"):
            ids = body.foot_vertices(s)
            # LBS of the foot's vertices with the weights of their nearest curve points
            part = [p for p in body.parts if p.role == "foot" and p.side == s][0]
            from scipy.spatial import cKDTree

            _, k = cKDTree(part.curves.reshape(-1, 3)).query(rest[ids])
            jj, ww = part.joints.reshape(-1, 4)[k], part.weights.reshape(-1, 4)[k]
            q = skin_points(rest[ids], jj, ww, G @ np.linalg.inv(G0)[None], "lbs")
            sole[s] = q + t[:, None, None] * self._tv
        floor = float(np.percentile(np.concatenate([sole[s][..., 1].min(axis=1) for s in sole]), 5))
        seam = self.forward_offset + self._tv * T
        corr = {}
        info = {"floor_m": floor}
        track = {}
        for s in ("l", "r"):
            Y = sole[s][..., 1]
            low = Y.min(axis=1)
            wt = np.exp(-(Y - low[:, None]) / 0.003)  # soft choice of the lowest sole points
            c = np.einsum("fv,fvd->fd", wt, sole[s]) / wt.sum(axis=1, keepdims=True)
            nxt = np.roll(c, -1, axis=0)
            nxt[-1] += seam
            prv = np.roll(c, 1, axis=0)
            prv[0] -= seam
            vel = np.linalg.norm((nxt - prv)[:, [0, 2]], axis=1) / (2 * T / F)
            contact = _runs_clean((low - floor < height) & (vel < speed))
            track[s] = (low, c, contact)
        # lower the whole body onto the floor it stands on (the contacts' median sole height)
        lows = np.concatenate([track[s][0][track[s][2]] for s in track])
        self._drop = float(np.percentile(lows, drop_percentile)) if lows.size else 0.0
        info["body_drop_m"] = self._drop
        for s in ("l", "r"):
            low, c, contact = track[s]
            low = low - self._drop
            c = c - [0.0, self._drop, 0.0]
            def corrections(contact, low=low, c=c, s=s):
                d = np.zeros((F, 3))
                wsum = np.zeros(F)
                for run in _intervals(contact):
                    if len(run) == F:
                        continue
                    # unwrap the run across the seam
                    cr = c[run].copy()
                    wrap = np.concatenate([[0], np.cumsum(np.diff(run) < 0)])
                    cr += wrap[:, None] * seam
                    # the sole points touching the floor in two consecutive frames must not move:
                    # integrate their mean horizontal motion (a rolling foot changes which points touch)
                    Ys = sole[s][..., 1]
                    inc = np.zeros((len(run), 2))
                    for n in range(1, len(run)):
                        i0, i1 = run[n - 1], run[n]
                        sel = (Ys[i0] - Ys[i0].min() < 0.005) & (Ys[i1] - Ys[i1].min() < 0.005)
                        shift = seam[[0, 2]] if i1 < i0 else 0.0
                        if sel.any():
                            inc[n] = (sole[s][i1, sel][:, [0, 2]] + shift - sole[s][i0, sel][:, [0, 2]]).mean(axis=0)
                        else:
                            inc[n] = cr[n, [0, 2]] - cr[n - 1, [0, 2]]
                    moved = np.cumsum(inc, axis=0)
                    dr = np.zeros((len(run), 3))
                    dr[:, [0, 2]] = moved[len(run) // 2] - moved
                    dr[:, 1] = -low[run]
                    ext = np.arange(-ease, len(run) + ease)
                    vals = np.concatenate([np.repeat(dr[:1], ease, 0), dr, np.repeat(dr[-1:], ease, 0)])
                    ramp = np.ones(ext.size)
                    ramp[:ease] = 0.5 - 0.5 * np.cos(np.pi * (np.arange(ease) + 1) / (ease + 1))
                    ramp[-ease:] = ramp[:ease][::-1]
                    idx = (run[0] + ext) % F
                    np.add.at(d, idx, vals * ramp[:, None])
                    np.add.at(wsum, idx, ramp)
                d = d / np.maximum(wsum, 1.0)[:, None]
                d[:, 1] = np.maximum(d[:, 1], -low)  # never below the floor, in contact or not
                return d

            d = corrections(contact)
            # a second pass: frames the correction already brings onto the floor are contact too
            # (the foot gliding in just before the detected contact is stopped, not eased)
            grown = _runs_clean(contact | (low + d[:, 1] < 0.006))
            if (grown != contact).any():
                contact = grown
                d = corrections(contact)
            corr[s] = d
            info[f"contact_{s}"] = float(contact.mean())
        self.metadata["foot_plant"] = info
        tt = np.concatenate([t, [T]])
        self._spline = {s: CubicSpline(tt, np.concatenate([corr[s], corr[s][:1]]), bc_type="periodic", axis=0)
                        for s in corr}
        # lower the pelvis where a planted foot is out of the leg's reach (toe-off with a lowered heel)
        self._reach_drop = None
        self._reach_drop = self._reach_spline(t, cycle)
        info["reach_drop_max_m"] = float(self._reach_drop(t).max())
        e = self._solve(t, {"rotations": cycle.rotations, "root_translation": cycle.root_translation})
        self.rotations = e["rotations"]
        self.root_translation = e["root_translation"]
        self.times = t

    @property
    def fps(self) -> float:
        return self.frames / self.period

    def _targets(self, t, G):
        ix = self.skeleton.index
        tau = np.mod(t, self.period)
        return {s: G[:, ix(f"{s}_foot"), :3, 3] + self._spline[s](tau) for s in ("l", "r")}

    def _reach_spline(self, t, cycle):
        """Periodic spline of the extra pelvis drop that brings every ankle target within reach."""
        from scipy.interpolate import CubicSpline

        sk = self.skeleton
        ix = sk.index
        root = np.asarray(cycle.root_translation, float) - [0.0, self._drop, 0.0]
        G = sk.fk(cycle.rotations, root)
        tg = self._targets(t, G)
        need = np.zeros(len(t))
        for s in ("l", "r"):
            l1 = np.linalg.norm(sk.offsets[ix(f"{s}_shin")])
            l2 = np.linalg.norm(sk.offsets[ix(f"{s}_foot")])
            reach = 0.992 * (l1 + l2)
            hip = G[:, ix(f"{s}_thigh"), :3, 3]
            h2 = np.sum((hip - tg[s])[:, [0, 2]] ** 2, axis=1)
            dy = (hip[:, 1] - tg[s][:, 1]) - np.sqrt(np.maximum(reach ** 2 - h2, 0.0))
            need = np.maximum(need, np.where(h2 < reach ** 2, np.maximum(dy, 0.0), 0.0))
        # widen and smooth the bumps (circular), never below what is needed
        F = len(t)
        k = np.hanning(7)[1:-1]
        k /= k.sum()
        wide = np.max([np.roll(need, i) for i in range(-3, 4)], axis=0)
        smooth = np.real(np.fft.ifft(np.fft.fft(wide) * np.fft.fft(np.roll(np.pad(k, (0, F - k.size)), -2))))
        drop = np.maximum(smooth, need)
        return CubicSpline(np.concatenate([t, [self.period]]), np.concatenate([drop, drop[:1]]), bc_type="periodic")

    def _solve(self, t, e):
        from .ik import IKHandle, solve_limb

        sk = self.skeleton
        ix = sk.index
        R = np.array(e["rotations"], float)
        root0 = np.asarray(e["root_translation"], float) - [0.0, self._drop, 0.0]
        G = sk.fk(R, root0)
        tau = np.mod(t, self.period)
        targets = self._targets(t, G)
        root = root0
        if self._reach_drop is not None:
            root = root0 - np.outer(self._reach_drop(tau), [0.0, 1.0, 0.0])
        for s in ("l", "r"):
            jt = ix(f"{s}_thigh")
            # the knee bends towards the side the mocap thigh itself flexes to (G_thigh @ side,
            # its hinge plane), so the swivel is the mocap's own and continuous. Not towards the
            # knee's offset from the hip-ankle line: that offset vanishes and turns round where
            # the mocap knee is straight or slightly hyperextended (CMU 12_03, right leg, 5
            # frames), which swivelled the planted leg by ~77 degrees and back
            toward = np.einsum("fab,b->fa", G[:, jt, :3, :3], _hinge_side(sk, ix(f"{s}_shin")))
            pole = G[:, jt, :3, 3] + (root - root0) + toward
            R = solve_limb(sk, R, root, IKHandle(f"{s}_foot", targets[s], pole=pole,
                                                 orientation=G[:, ix(f"{s}_foot"), :3, :3]))
        return {"rotations": R, "root_translation": root}

    def evaluate(self, times):
        """Planted pose at ``times (n,)`` s: ``rotations (n, J, 3, 3)``, ``root_translation (n, 3)``."""
        t = np.atleast_1d(np.asarray(times, float))
        return self._solve(t, self._cycle.evaluate(t))

    def fk(self, times=None) -> np.ndarray:
        """(N, J, 4, 4) global joint transforms of the planted pose, at the stored frames (or at
        ``times``): the joints the surface is skinned with, not the unplanted cycle's."""
        if times is None:
            return self.skeleton.fk(self.rotations, self.root_translation)
        e = self.evaluate(times)
        return self.skeleton.fk(e["rotations"], e["root_translation"])

    def positions(self, times=None) -> np.ndarray:
        """(N, J, 3) planted joint positions at the stored frames (or at ``times``), metres."""
        return self.fk(times)[..., :3, 3]

    def treadmill_velocity(self):
        return self._tv

    def __getattr__(self, name):
        return getattr(self._cycle, name)
