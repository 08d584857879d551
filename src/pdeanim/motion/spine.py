"""Deforming a body around a moved spine.

A point bound to the rest midline at arc-length position ``ξ`` with offset
``d = X − C0(ξ)`` moves to::

    X(t) = C(ξ, t) + k(ξ, t) · R(ξ, t) d

where ``C`` is the moved midline (the paper's spine ``Sp`` plus the corrections
below), ``R`` the rotation of the cross-section in the bending plane (the
change of the midline tangent angle; identity when ``rotate=False``, which is
the paper's "add back X − A0") and ``k`` a radial scale that keeps the volume
(1 unless ``preserve_volume``). The map is pointwise, so it applies equally to
the PDE body's grid, to the blend points of child patches (fins stay attached
to the moved surface) and to their boundary curves.

Corrections beyond the paper, each optional:

* ``inextensible``: the midline keeps its arc length. The lateral displacement
  ``y`` of each segment is kept and the axial advance is re-integrated as
  ``sqrt(ℓ² − Δy²)`` (the CubismUP_3D approach), so the polyline length is exact.
* ``recoil``: the centre of mass of the midline (weighted by the body's mass per
  unit length) is held fixed and the angular momentum of the deformation about
  it is cancelled by a small rigid rotation Θ(t), integrated spectrally over the
  loop so it stays periodic. The head then yaws a little, as real heads do.
* ``preserve_volume``: cross-sections are scaled by ``1/sqrt(J)`` where ``J`` is
  the local volume stretch of the sweep (stretch of the midline along the
  section normal), so each slab keeps its volume.
* ``forward_speed``: the whole body translates at U along +Z (the loop then
  repeats in shape, not in position).

Coordinates: fish bend in the X–Z plane (lateral = X, rotation about Y), the
dolphin in the Y–Z plane (lateral = Y, rotation about X); the body runs along −Z.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import PdeanimError

PLANES = {
    # plane: (axial unit vector, lateral unit vector)
    "lateral": (np.array([0.0, 0.0, -1.0]), np.array([1.0, 0.0, 0.0])),
    "vertical": (np.array([0.0, 0.0, -1.0]), np.array([0.0, 1.0, 0.0])),
}


@dataclass
class MidlineState:
    """The moved midline at ``nt`` times, on the deformer's ``S`` nodes.

    centre : (nt, S, 3) moved midline points C(ξ, t)
    angle : (nt, S) rotation of the cross-section in the bending plane (radians)
    scale : (nt, S) radial scale k
    t : (nt,) times
    """

    centre: np.ndarray
    angle: np.ndarray
    scale: np.ndarray
    t: np.ndarray


@dataclass
class Binding:
    """Points bound to the midline.

    ``xi`` (P,) their positions along it; ``local`` (P, 3) their offsets from the rest
    midline in the bending plane's frame (axial, lateral, normal); ``uniq_idx``,
    ``uniq_w`` the node interval and weight of each distinct ξ and ``inverse`` (P,)
    which one each point uses (a body grid has one ξ per row, so the per-frame work
    on the midline is per row, not per vertex).
    """

    xi: np.ndarray
    local: np.ndarray
    uniq_idx: np.ndarray
    uniq_w: np.ndarray
    inverse: np.ndarray
    shape: tuple

    @property
    def offsets(self) -> np.ndarray:
        return self.local


class SpineDeformer:
    """Moves a body around its spine under a swimming model.

    Parameters
    ----------
    rest : (S, 3) array
        Rest midline nodes from snout to tail (model units), sorted along the body.
        Usually the PDE spine A0 sampled finely, extended straight past the end of
        the body so that fins behind it can be bound.
    model : PaperModel or TravellingModel
        Gives ``displacement(x, t)`` (nt, nx) in model units and ``frequencies``.
    span : float
        The model's coordinate is ``x = ξ / span`` (ξ = arc length / length);
        behind ``ξ = span`` the midline continues straight along its end tangent.
    period : float
        Loop length T in seconds (every model frequency makes whole cycles in it).
    plane : {"lateral", "vertical"}
    length : float
        Body length L that normalises ξ (model units).
    weights : (S,) array, optional
        Mass per unit length at the nodes (e.g. cross-section area), for recoil.
    inextensible, rotate, recoil, preserve_volume : bool
    forward_speed : float
        Forward speed U (model units per second) along +Z; 0 swims in place.
    time_samples : int
        Samples per loop for the spectral recoil integration.
    """

    def __init__(self, rest, model, span: float, period: float, plane: str = "lateral", length: float = 1.0,
                 weights=None, inextensible: bool = True, rotate: bool = True, recoil: bool = False,
                 preserve_volume: bool = True, forward_speed: float = 0.0, time_samples: int = 96):
        rest = np.asarray(rest, dtype=float)
        if rest.ndim != 2 or rest.shape[1] != 3 or rest.shape[0] < 3:
            raise PdeanimError(f"rest midline must have shape (S >= 3, 3), got {rest.shape}")
        if plane not in PLANES:
            raise PdeanimError(f"bending plane {plane!r} is unknown; valid planes: {', '.join(PLANES)}")
        if not (period > 0 and np.isfinite(period)):
            raise PdeanimError(f"loop period must be positive, got {period}")
        self.rest = rest
        self.model = model
        self.span = float(span)
        self.period = float(period)
        self.plane = plane
        self.length = float(length)
        self.inextensible = bool(inextensible)
        self.rotate = bool(rotate)
        self.recoil = bool(recoil)
        self.preserve_volume = bool(preserve_volume)
        self.forward_speed = float(forward_speed)
        self.ea, self.eb = PLANES[plane]
        self.en = np.cross(self.ea, self.eb)
        self.basis = np.stack([self.ea, self.eb, self.en])  # rows: axial, lateral, normal
        seg = np.diff(rest, axis=0)
        self.seg_len = np.linalg.norm(seg, axis=1)
        if np.any(self.seg_len <= 0):
            raise PdeanimError("rest midline has repeated nodes; sample it at distinct points")
        self.xi = np.concatenate([[0.0], np.cumsum(self.seg_len)]) / self.length
        # in-plane coordinates of the rest midline
        self.a0 = rest @ self.ea
        self.b0 = rest @ self.eb
        self.theta0 = np.arctan2(seg @ self.eb, seg @ self.ea)  # (S-1,) segment angle from the axial direction
        # in-plane segment lengths: what the inextensible reconstruction keeps (the out-of-plane part is untouched)
        self.seg_len_plane = np.hypot(seg @ self.ea, seg @ self.eb)
        # last node on the model's domain (behind it: straight extension)
        self.i_span = int(np.searchsorted(self.xi, self.span * (1 + 1e-12), side="right") - 1)
        self.i_span = min(max(self.i_span, 1), len(self.xi) - 1)
        if weights is None:
            weights = np.ones(len(self.xi))
        weights = np.asarray(weights, dtype=float)
        # trapezoid node weights times mass per unit length
        dx = np.zeros(len(self.xi))
        dx[:-1] += self.seg_len / 2
        dx[1:] += self.seg_len / 2
        self.mass = weights * dx
        if not np.sum(self.mass) > 0:
            raise PdeanimError("midline weights must have a positive sum")
        self._com_rest = np.array([self.mass @ self.a0, self.mass @ self.b0]) / self.mass.sum()
        self.time_samples = int(time_samples)
        self.recoil_residual = 0.0
        self.slope_clipped = False
        self._theta_hat = None
        if self.recoil:
            self._prepare_recoil()

    # ------------------------------------------------------------------ midline

    def _raw(self, t):
        """In-plane moved midline before recoil: (a, b) each (nt, S), segment angle change (nt, S-1)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        x = np.minimum(self.xi / self.span, 1.0)
        y = self.model.displacement(x[: self.i_span + 1], t)  # (nt, i_span+1)
        nt = len(t)
        S = len(self.xi)
        if self.inextensible:
            dy = np.diff(y, axis=1)
            lp = self.seg_len_plane
            ratio = dy / lp[None, : self.i_span]
            if np.any(np.abs(ratio) >= 1):
                if np.max(np.abs(self.theta0)) < 1e-6:
                    raise PdeanimError("the lateral slope of the wave reaches 1 (amplitude too large for its "
                                       "wavelength); lower the tail amplitude or lengthen the wavelength")
                # a rest spine that bends in the plane (a fitted mesh): keep what length can be kept
                self.slope_clipped = True
                ratio = np.clip(ratio, -0.99, 0.99)
            beta = np.empty((nt, S - 1))
            beta[:, : self.i_span] = np.arcsin(ratio)
            beta[:, self.i_span:] = beta[:, self.i_span - 1: self.i_span]
            ang = self.theta0[None, :] + beta
            da = lp * np.cos(ang)
            db = lp * np.sin(ang)
            a = np.concatenate([np.full((nt, 1), self.a0[0]), self.a0[0] + np.cumsum(da, axis=1)], axis=1)
            b = np.concatenate([np.full((nt, 1), self.b0[0] + y[:, :1]), (self.b0[0] + y[:, :1]) + np.cumsum(db, axis=1)], axis=1)
            dtheta = beta
        else:
            a = np.broadcast_to(self.a0, (nt, S)).copy()
            b = np.broadcast_to(self.b0, (nt, S)).copy()
            b[:, : self.i_span + 1] += y
            if self.i_span < S - 1:
                i = self.i_span
                slope = (y[:, i] - y[:, i - 1]) / (self.a0[i] - self.a0[i - 1])
                b[:, i + 1:] += y[:, i:i + 1] + slope[:, None] * (self.a0[None, i + 1:] - self.a0[i])
            seg_a = np.diff(a, axis=1)
            seg_b = np.diff(b, axis=1)
            dtheta = np.arctan2(seg_b, seg_a) - self.theta0[None, :]
            dtheta = (dtheta + np.pi) % (2 * np.pi) - np.pi
        return a, b, dtheta

    def _com_correct(self, a, b):
        m = self.mass / self.mass.sum()
        ca = a @ m
        cb = b @ m
        return a - (ca - self._com_rest[0])[:, None], b - (cb - self._com_rest[1])[:, None]

    def _prepare_recoil(self):
        M = self.time_samples
        t = np.arange(M) * self.period / M
        a, b, _ = self._raw(t)
        a, b = self._com_correct(a, b)
        ra = a - self._com_rest[0]
        rb = b - self._com_rest[1]
        w = 2 * np.pi * np.fft.fftfreq(M, d=self.period / M)  # angular frequencies
        dra = np.real(np.fft.ifft(1j * w[:, None] * np.fft.fft(ra, axis=0), axis=0))
        drb = np.real(np.fft.ifft(1j * w[:, None] * np.fft.fft(rb, axis=0), axis=0))
        L = (ra * drb - rb * dra) @ self.mass
        inertia = (ra * ra + rb * rb) @ self.mass
        theta_dot = -L / inertia
        self.recoil_residual = float(abs(theta_dot.mean()) / (np.abs(theta_dot).max() + 1e-300))
        h = np.fft.fft(theta_dot - theta_dot.mean())
        with np.errstate(divide="ignore", invalid="ignore"):
            th = np.where(w != 0, h / (1j * w), 0.0)
        self._theta_hat = th / M  # Θ(t) = Σ th_k e^{i w_k t}, mean zero
        self._theta_w = w

    def recoil_angle(self, t) -> np.ndarray:
        """Θ(t) (radians), the rigid yaw (or pitch) that cancels the angular momentum."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if self._theta_hat is None:
            return np.zeros(len(t))
        return np.real(np.exp(1j * np.outer(t, self._theta_w)) @ self._theta_hat)

    def state(self, t) -> MidlineState:
        """The moved midline at times ``t`` (nt,)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        a, b, dtheta = self._raw(t)
        if self.recoil:
            a, b = self._com_correct(a, b)
            th = self.recoil_angle(t)
            c, s = np.cos(th)[:, None], np.sin(th)[:, None]
            ra = a - self._com_rest[0]
            rb = b - self._com_rest[1]
            a = self._com_rest[0] + c * ra - s * rb
            b = self._com_rest[1] + s * ra + c * rb
            dtheta = dtheta + th[:, None]
        # node angles: mean of the adjacent segments' angle changes
        nt, S = a.shape
        node_angle = np.empty((nt, S))
        node_angle[:, 1:-1] = 0.5 * (dtheta[:, 1:] + dtheta[:, :-1])
        node_angle[:, 0] = dtheta[:, 0]
        node_angle[:, -1] = dtheta[:, -1]
        if not self.rotate:
            rot = self.recoil_angle(t)[:, None] if self.recoil else np.zeros((nt, 1))
            node_angle = np.broadcast_to(rot, (nt, S)).copy()
        c_out = self.rest @ self.en
        centre = (a[..., None] * self.ea + b[..., None] * self.eb + c_out[None, :, None] * self.en)
        if self.forward_speed:
            centre = centre + (self.forward_speed * t)[:, None, None] * np.array([0.0, 0.0, 1.0])
        scale = np.ones((nt, S))
        if self.preserve_volume:
            scale = self._volume_scale(a, b, node_angle)
        return MidlineState(centre, node_angle, scale, t)

    def _volume_scale(self, a, b, node_angle):
        # local volume stretch J = (dC · n_section) / |dC0|, n_section = rest tangent rotated by the node angle
        def diff_nodes(z):
            d = np.empty_like(z)
            d[..., 1:-1] = z[..., 2:] - z[..., :-2]
            d[..., 0] = z[..., 1] - z[..., 0]
            d[..., -1] = z[..., -1] - z[..., -2]
            return d
        da, db = diff_nodes(a), diff_nodes(b)
        da0, db0 = diff_nodes(self.a0), diff_nodes(self.b0)
        n0 = np.hypot(da0, db0)
        ta, tb = da0 / n0, db0 / n0
        c, s = np.cos(node_angle), np.sin(node_angle)
        na = c * ta - s * tb
        nb = s * ta + c * tb
        J = (da * na + db * nb) / n0
        return 1.0 / np.sqrt(np.clip(J, 1e-6, None))

    # ------------------------------------------------------------------ points

    def bind(self, points, xi=None) -> Binding:
        """Bind points (..., 3) to the rest midline.

        Parameters
        ----------
        points : (..., 3) array
        xi : (...) array, optional
            Their position along the midline (ξ, arc length / L). Without it each
            point is projected onto the nearest rest segment.
        """
        points = np.asarray(points, dtype=float)
        shape = points.shape[:-1]
        P = points.reshape(-1, 3)
        if xi is None:
            xi_p = self._project(P)
        else:
            xi_p = np.broadcast_to(np.asarray(xi, dtype=float), shape).reshape(-1)
        uniq, inverse = np.unique(xi_p, return_inverse=True)
        idx = np.clip(np.searchsorted(self.xi, uniq, side="right") - 1, 0, len(self.xi) - 2)
        w = np.clip((uniq - self.xi[idx]) / (self.xi[idx + 1] - self.xi[idx]), 0.0, 1.0)
        # exact nodes stay exact
        w[np.abs(w) < 1e-13] = 0.0
        w[np.abs(w - 1) < 1e-13] = 1.0
        base = (1 - w)[:, None] * self.rest[idx] + w[:, None] * self.rest[idx + 1]
        local = (P - base[inverse]) @ self.basis.T
        return Binding(xi_p, local, idx, w, inverse.reshape(-1), shape)

    def _project(self, P):
        a = self.rest[:-1]
        d = np.diff(self.rest, axis=0)
        dd = np.einsum("ij,ij->i", d, d)
        out = np.empty(len(P))
        for start in range(0, len(P), 2048):
            p = P[start:start + 2048]
            tt = np.clip(np.einsum("pij,ij->pi", p[:, None, :] - a[None], d) / dd, 0.0, 1.0)
            q = a[None] + tt[..., None] * d[None]
            dist = np.einsum("pij,pij->pi", p[:, None] - q, p[:, None] - q)
            j = np.argmin(dist, axis=1)
            out[start:start + 2048] = self.xi[j] + tt[np.arange(len(p)), j] * (self.xi[j + 1] - self.xi[j])
        return out

    def _at(self, binding, state, extra_scale=None):
        """Per distinct ξ of a binding: centre (nt, U, 3), cos, sin, scale (nt, U)."""
        i, w = binding.uniq_idx, binding.uniq_w
        w1 = w[None, :, None]
        C = (1 - w1) * state.centre[:, i] + w1 * state.centre[:, i + 1]
        ang = (1 - w)[None] * state.angle[:, i] + w[None] * state.angle[:, i + 1]
        k = (1 - w)[None] * state.scale[:, i] + w[None] * state.scale[:, i + 1]
        if extra_scale is not None:
            k = k * np.asarray(extra_scale, dtype=float)[:, None]
        return C, np.cos(ang) * k, np.sin(ang) * k, k

    def apply(self, binding: Binding, state: MidlineState, extra_scale=None, out=None) -> np.ndarray:
        """Moved positions of bound points, (nt, ..., 3).

        ``extra_scale`` (nt,) multiplies every offset (a global volume correction);
        ``out`` (nt, P, 3) receives the result when given.
        """
        C, kc, ks, k = self._at(binding, state, extra_scale)
        nt = C.shape[0]
        P = len(binding.inverse)
        U = len(binding.uniq_idx)
        rows = binding.shape[0] if len(binding.shape) == 2 else 0
        loc = binding.local
        if rows and U == rows and np.array_equal(binding.inverse.reshape(binding.shape),
                                                 np.broadcast_to(np.arange(rows)[:, None], binding.shape)):
            # a grid with one ξ per row: broadcast the row's frame along the row
            ncol = binding.shape[1]
            la = loc[:, 0].reshape(rows, ncol)
            lb = loc[:, 1].reshape(rows, ncol)
            ln = loc[:, 2].reshape(rows, ncol)
            kc, ks, k = kc[..., None], ks[..., None], k[..., None]
            C = C[:, :, None, :]
        else:
            inv = binding.inverse
            la, lb, ln = loc[:, 0], loc[:, 1], loc[:, 2]
            kc, ks, k, C = kc[:, inv], ks[:, inv], k[:, inv], C[:, inv]
        comps = (kc * la - ks * lb, ks * la + kc * lb, k * ln)  # axial, lateral, normal
        res = np.empty((nt, P, 3)) if out is None else out
        view = res.reshape(C.shape[:2] + ((binding.shape[1],) if C.ndim == 4 else ()) + (3,)) if C.ndim == 4 else res
        for j in range(3):
            col = self.basis[:, j]
            i = int(np.argmax(np.abs(col)))
            if np.count_nonzero(col) == 1:  # axis-aligned frame: a signed copy, no matmul
                view[..., j] = C[..., j] + col[i] * comps[i]
            else:  # pragma: no cover - general planes
                view[..., j] = C[..., j] + col[0] * comps[0] + col[1] * comps[1] + col[2] * comps[2]
        return res.reshape((nt,) + binding.shape + (3,))

    def apply_rows(self, binding: Binding, state: MidlineState, out, rows=None, extra_scale=None) -> None:
        """Move a grid binding (R, K) row by row straight into ``out`` (nt, r, K, 3), a view allowed.

        ``rows`` (r,) picks the grid rows to write (default all). The fast path for PDE
        grids: one small rotation per row, applied to the row's offsets with a matmul.
        """
        if len(binding.shape) != 2:
            raise PdeanimError("apply_rows needs a binding of a (rows, columns) grid")
        R, ncol = binding.shape
        C, kc, ks, k = self._at(binding, state, extra_scale)  # per distinct ξ
        row_of = binding.inverse.reshape(R, ncol)[:, 0]
        if rows is None:
            rows = np.arange(R)
        u = row_of[rows]
        C, kc, ks, k = C[:, u], kc[:, u], ks[:, u], k[:, u]
        loc = binding.local.reshape(R, ncol, 3)[rows]  # (r, K, 3)
        nt = C.shape[0]
        rot = np.empty((nt, len(rows), 2, 2))
        rot[..., 0, 0] = kc
        rot[..., 0, 1] = -ks
        rot[..., 1, 0] = ks
        rot[..., 1, 1] = kc
        ab = np.matmul(rot, np.swapaxes(loc[..., :2], 1, 2)[None])  # (nt, r, 2, K)
        comps = (ab[:, :, 0], ab[:, :, 1], k[..., None] * loc[None, :, :, 2])
        for j in range(3):
            col = self.basis[:, j]
            i = int(np.argmax(np.abs(col)))
            if np.count_nonzero(col) == 1:
                if col[i] > 0:
                    np.add(C[..., j, None], comps[i], out=out[..., j])
                else:
                    np.subtract(C[..., j, None], comps[i], out=out[..., j])
            else:  # pragma: no cover - general planes
                out[..., j] = C[..., j, None] + col[0] * comps[0] + col[1] * comps[1] + col[2] * comps[2]

    def spine(self, state: MidlineState, xi) -> np.ndarray:
        """Moved midline at positions ``xi`` (n,), (nt, n, 3), linear between nodes (exact at nodes)."""
        xi = np.asarray(xi, dtype=float)
        b = self.bind(np.zeros(xi.shape + (3,)), xi=xi)
        C = self._at(b, state)[0]
        return C[:, b.inverse].reshape((C.shape[0],) + xi.shape + (3,))


def rest_midline_from_spine(spine_points, extend_to: float = 1.0, margin: float = 0.03, step: float | None = None):
    """Append a straight extension to a sampled spine, up to arc length ``extend_to + margin``.

    Parameters
    ----------
    spine_points : (S, 3) array
        Rest spine from snout to tail.
    extend_to : float
        Arc length (model units) the midline must reach (the tail tip of the fins).

    Returns
    -------
    (S', 3) array
    """
    p = np.asarray(spine_points, dtype=float)
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    keep = np.concatenate([[True], seg > 1e-12])
    p = p[keep]
    length = np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1))
    need = extend_to + margin - length
    if need <= 0:
        return p
    tangent = p[-1] - p[-2]
    tangent /= np.linalg.norm(tangent)
    if step is None:
        step = length / (len(p) - 1)
    n = max(2, int(np.ceil(need / step)))
    ext = p[-1] + np.outer(np.linspace(need / n, need, n), tangent)
    return np.concatenate([p, ext])
