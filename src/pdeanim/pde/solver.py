"""Spectral (Fourier-multiplier) solution of the PDE on a periodic patch.

The boundary data of a patch are 2N closed curves of K samples. Their real FFT
gives, for every frequency bin n, 2N complex coefficients; mode n is carried
into the interior by the transfer function ``T_n(u) = φ_λ(u)ᵀ A(λ)⁻¹`` with
``λ = a n`` (``pde-method.md`` §1.4). Bloor & Wilson's spectral remainder is
exactly this multiplier with λ frozen at ``w = a (M + 1)`` for every bin above
M, so the boundary conditions hold to rounding whatever the curves are.

:class:`SpectralSolver` holds the per-bin λ for one (order, smoothing, modes, K);
:class:`PatchSolver` adds a fixed (u, v) grid and precomputes everything, so
re-solving from moved curves is one real FFT and two small matrix products —
the per-frame path of the animation code.
"""

from __future__ import annotations

import numpy as np

from ..errors import PdeanimError
from .basis import condition_numbers, transfer_table

#: Largest condition number accepted for a per-mode boundary matrix.
MAX_CONDITION = 1e10


def check_conditions(conditions, order: int, what: str = "conditions") -> np.ndarray:
    """Validate a (2N, K, 3) array of boundary data and return it as float64."""
    n_cond = 2 * order
    c = as_curve_array(conditions, what)
    if c.ndim != 3 or c.shape[2] != 3:
        raise PdeanimError(f"{what} must have shape ({n_cond}, K, 3) — {n_cond} closed curves of K points "
                           f"in 3-D — got shape {c.shape}")
    if c.shape[0] != n_cond:
        raise PdeanimError(f"{what}: order {2 * order} needs {n_cond} boundary conditions, got {c.shape[0]}")
    if c.shape[1] < 8:
        raise PdeanimError(f"{what}: curves need at least K = 8 samples, got K = {c.shape[1]}")
    bad = ~np.isfinite(c)
    if bad.any():
        i, j, _ = np.argwhere(bad)[0]
        raise PdeanimError(f"{what}: curve {i} point {j} is not finite (NaN or inf); all coordinates must be finite numbers")
    return c


def as_curve_array(curves, what: str = "curves") -> np.ndarray:
    """A (C, K, 3) float array from an array or a list of (K, 3) curves, with a clear error for ragged input."""
    if isinstance(curves, np.ndarray) and curves.dtype != object:
        try:
            return curves.astype(float, copy=False)
        except (TypeError, ValueError):
            raise PdeanimError(f"{what} must hold numbers, got dtype {curves.dtype}") from None
    try:
        items = [np.asarray(c, dtype=float) for c in curves]
    except TypeError:
        raise PdeanimError(f"{what} must be an array of shape (C, K, 3) or a list of (K, 3) curves, "
                           f"got {type(curves).__name__}") from None
    except ValueError as exc:
        raise PdeanimError(f"{what} must hold numbers only ({exc})") from None
    shapes = [c.shape for c in items]
    for i, shape in enumerate(shapes):
        if shape != shapes[0]:
            raise PdeanimError(f"{what}: curve {i} has shape {shape} but curve 0 has {shapes[0]}; every curve "
                               f"needs the same number K of 3-D points (resample them to one K)")
    return np.stack(items) if items else np.zeros((0, 0, 3))


def default_modes(K: int) -> int:
    """Default number of Fourier modes M for K samples: every mode the samples resolve, K//2 − 1."""
    return K // 2 - 1


class SpectralSolver:
    """λ per frequency bin for one (order, smoothing, modes, K).

    Parameters
    ----------
    order : {2, 3, ...}
        Half-order N of the PDE: 2 for the 4th-order PDE, 3 for the 6th-order one.
    smoothing : float
        The smoothing parameter a > 0.
    modes : int or None
        Number of Fourier modes M (1 <= M <= K//2 − 1); None for :func:`default_modes`.
    K : int
        Samples per boundary curve (>= 8).
    remainder : bool
        Add Bloor & Wilson's spectral remainder (bins above M carried with
        λ = a(M+1)); without it they are dropped (plain truncation).
    """

    def __init__(self, order: int, smoothing: float, modes: int | None, K: int, remainder: bool = True):
        if isinstance(order, bool) or not isinstance(order, (int, np.integer)):
            raise PdeanimError(f"order must be the half-order N as an int or the PDE order 4 or 6, got {order!r}")
        if order < 2:
            raise PdeanimError(f"order N must be >= 2 (the 4th-order PDE), got N = {order}")
        try:
            smoothing = float(smoothing)
        except (TypeError, ValueError):
            raise PdeanimError(f"smoothing must be a number a > 0, got {smoothing!r}") from None
        if not np.isfinite(smoothing) or smoothing <= 0:
            raise PdeanimError(f"smoothing a must be a finite number > 0, got {smoothing}")
        if K < 8:
            raise PdeanimError(f"curves need at least K = 8 samples, got K = {K}")
        max_modes = K // 2 - 1
        if modes is None:
            modes = default_modes(K)
        if isinstance(modes, bool) or not isinstance(modes, (int, np.integer)):
            raise PdeanimError(f"modes must be a whole number, got {modes!r}")
        if not 1 <= modes <= max_modes:
            raise PdeanimError(f"modes M = {modes} is out of range for K = {K} samples per curve: "
                               f"use 1 <= M <= K//2 - 1 = {max_modes} (or more samples per curve)")
        self.order, self.smoothing, self.modes, self.K, self.remainder = int(order), smoothing, int(modes), int(K), bool(remainder)
        n = np.arange(K // 2 + 1)
        lam = smoothing * n.astype(float)
        w = smoothing * (modes + 1)
        self.active = np.ones(n.size, bool)
        if remainder:
            lam[n > modes] = w
        else:
            self.active[n > modes] = False
        self.lams = lam
        worst = condition_numbers(self.order, [smoothing])[0]
        if worst > MAX_CONDITION:
            raise PdeanimError(
                f"smoothing a = {smoothing:g} is too small for the order-{2 * order} PDE: its first mode's "
                f"boundary system has condition number {worst:.1e} (limit {MAX_CONDITION:.0e}); "
                f"use a >= {0.1 if order == 3 else 0.01:g}")

    @property
    def n_bins(self) -> int:
        return self.lams.size

    def transfer(self, u, deriv: int = 0) -> np.ndarray:
        """(nb, nu, 2N) transfer functions of every bin on the u grid (zero for dropped bins)."""
        T = transfer_table(self.order, self.lams, np.asarray(u, float), deriv)
        T[~self.active] = 0.0
        return T

    def synthesis(self, v, deriv: int = 0) -> np.ndarray:
        """(2 nb, nv) real matrix W with ``X(v) = Wᵀ @ [Re Y; Im Y]`` for spectra Y of length nb.

        Implements the inverse real FFT at arbitrary v (trigonometric
        interpolation; the Nyquist bin of an even K counts once).
        """
        v = np.asarray(v, dtype=float)
        n = np.arange(self.n_bins)[:, None]
        weight = np.full((self.n_bins, 1), 2.0 / self.K)
        weight[0] = 1.0 / self.K
        if self.K % 2 == 0:
            weight[-1] = 1.0 / self.K
        phase = n * v[None, :] + deriv * np.pi / 2  # d/dv e^{inv} = (in)^d e^{inv}
        amp = weight * (n.astype(float) ** deriv)
        # Re(Y e^{iθ}) = Re Y cos θ − Im Y sin θ
        return np.vstack([amp * np.cos(phase), -amp * np.sin(phase)])

    def spectra(self, conditions: np.ndarray) -> np.ndarray:
        """(nb, 2N, 6) real array: [Re, Im] of the rFFT of each condition curve per bin."""
        F = np.fft.rfft(conditions, axis=1)  # (2N, nb, 3)
        F = np.swapaxes(F, 0, 1)  # (nb, 2N, 3)
        return np.concatenate([F.real, F.imag], axis=2)


class PatchSolver:
    """Precomputed solver for a fixed (order, a, M, K, u grid, v grid).

    Parameters
    ----------
    order : int
        Half-order N (2 or 3); the PDE order 4 or 6 is also accepted.
    smoothing : float
    modes : int or None
    K : int
    u : (nu,) array
        Rows in u, in [0, 1].
    v : (nv,) array
        Columns in v, in [0, 2π).
    remainder : bool

    Examples
    --------
    >>> import numpy as np
    >>> K = 16; v = 2 * np.pi * np.arange(K) / K
    >>> ring = np.stack([np.cos(v), np.sin(v), 0 * v], axis=1)
    >>> curves = np.stack([ring, ring + [0, 0, 1], ring + [0, 0, 2], ring + [0, 0, 3]])
    >>> solver = PatchSolver(2, 1.0, None, K, np.linspace(0, 1, 5), v)
    >>> X = solver.solve_curves(curves)
    >>> bool(np.allclose(X[0], ring)) and bool(np.allclose(X[-1], ring + [0, 0, 3]))
    True
    """

    def __init__(self, order, smoothing, modes, K, u, v, remainder: bool = True):
        order = normalise_order(order)
        self.spectral = SpectralSolver(order, smoothing, modes, K, remainder)
        self.u = np.asarray(u, dtype=float)
        self.v = np.asarray(v, dtype=float)
        self.order = order
        T = self.spectral.transfer(self.u)  # (nb, nu, 2N)
        self._T = T
        self._W = self.spectral.synthesis(self.v)  # (2nb, nv)

    def solve(self, conditions) -> np.ndarray:
        """Surface (nu, nv, 3) from boundary conditions (2N, K, 3)."""
        c = check_conditions(conditions, self.order)
        if c.shape[1] != self.spectral.K:
            raise PdeanimError(f"this solver was built for K = {self.spectral.K} samples per curve, got K = {c.shape[1]}")
        return self._solve(c)

    def _solve(self, c: np.ndarray) -> np.ndarray:
        S = self.spectral.spectra(c)  # (nb, 2N, 6)
        Y = self._T @ S  # (nb, nu, 6)
        nb, nu = Y.shape[:2]
        # stack [Re; Im] over bins -> (2nb, nu*3)
        Z = np.concatenate([Y[..., :3].reshape(nb, nu * 3), Y[..., 3:].reshape(nb, nu * 3)], axis=0)
        X = self._W.T @ Z  # (nv, nu*3)
        return X.reshape(-1, nu, 3).transpose(1, 0, 2)

    def solve_curves(self, curves, scale=None) -> np.ndarray:
        """Surface (nu, nv, 3) from position curves ((4, K, 3) for order 4, (6, K, 3) for order 6)."""
        return self._solve(conditions_from_curves(curves, self.order, scale))


def normalise_order(order) -> int:
    """Accept the PDE order (4, 6) or the half-order N (2, 3); return N."""
    if isinstance(order, bool) or not isinstance(order, (int, np.integer)):
        raise PdeanimError(f"order must be 4 or 6 (the PDE's order), got {order!r}")
    order = int(order)
    if order in (4, 6, 8):
        return order // 2
    if order in (2, 3):
        return order
    raise PdeanimError(f"order must be 4 or 6 (the PDE's order; 2 or 3 as the half-order N), got {order}")


def default_scale(order: int):
    """Default derivative scale: 3 for order 4; (5, 20) for order 6 (Bézier-consistent)."""
    return 3.0 if order == 2 else (5.0, 20.0)


def conditions_from_curves(curves, order: int, scale=None) -> np.ndarray:
    """Boundary conditions (2N, K, 3) from 2N position curves (2N, K, 3).

    Order 4 (N = 2), curves P0..P3::

        X(0) = P0, X_u(0) = s (P1 − P0), X(1) = P3, X_u(1) = s (P3 − P2),   s = 3 by default

    Order 6 (N = 3), curves P0..P5, with (s1, s2) = (5, 20) by default so the
    spine is the quintic Bézier curve of the curve means::

        X_u(0) = s1 (P1 − P0),  X_uu(0) = s2 (P2 − 2 P1 + P0)
        X_u(1) = s1 (P5 − P4),  X_uu(1) = s2 (P5 − 2 P4 + P3)

    A scalar ``scale`` s for order 6 means (s, s (s − 1)), the Bézier rule for degree s.
    """
    order = normalise_order(order)
    c = check_conditions(curves, order, what="curves")
    if scale is None:
        scale = default_scale(order)
    if order == 2:
        s = _positive_scalar(scale, "scale")
        P0, P1, P2, P3 = c
        return np.stack([P0, s * (P1 - P0), P3, s * (P3 - P2)])
    if order == 3:
        if np.ndim(scale) == 0:
            s1 = _positive_scalar(scale, "scale")
            s2 = s1 * (s1 - 1.0)
        else:
            if len(scale) != 2:
                raise PdeanimError(f"scale for order 6 must be a number or a pair (s1, s2), got {scale!r}")
            s1, s2 = (_positive_scalar(x, "scale") for x in scale)
        P0, P1, P2, P3, P4, P5 = c
        return np.stack([P0, s1 * (P1 - P0), s2 * (P2 - 2 * P1 + P0),
                         P5, s1 * (P5 - P4), s2 * (P5 - 2 * P4 + P3)])
    raise PdeanimError(f"building conditions from curves is defined for orders 4 and 6, not {2 * order}")


def _positive_scalar(x, name):
    try:
        x = float(x)
    except (TypeError, ValueError):
        raise PdeanimError(f"{name} must be a positive number, got {x!r}") from None
    if not np.isfinite(x) or x <= 0:
        raise PdeanimError(f"{name} must be a positive finite number, got {x}")
    return x
