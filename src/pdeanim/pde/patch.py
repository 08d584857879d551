"""One Bloor–Wilson PDE patch: the analytic solution from its boundary data.

>>> import numpy as np
>>> from pdeanim import PDEPatch
>>> K = 32; v = 2 * np.pi * np.arange(K) / K
>>> ring = lambda r, z: np.stack([r * np.cos(v), r * np.sin(v), np.full(K, z)], axis=1)
>>> patch = PDEPatch.from_curves(np.stack([ring(1, 0), ring(1.5, 1), ring(1.5, 2), ring(0.5, 3)]))
>>> X = patch.evaluate(np.linspace(0, 1, 41), np.linspace(0, 2 * np.pi, 40, endpoint=False))
>>> X.shape
(41, 40, 3)
>>> bool(np.allclose(patch.spine([0.0, 1.0]), [[0, 0, 0], [0, 0, 3]]))
True
"""

from __future__ import annotations

import numpy as np

from ..errors import PdeanimError
from .solver import (SpectralSolver, check_conditions, conditions_from_curves, default_scale,
                     normalise_order)


class PDEPatch:
    """The solution of ``(∂²/∂u² + a²∂²/∂v²)^N X = 0`` on u ∈ [0, 1], v ∈ [0, 2π) periodic.

    Build one with :meth:`from_conditions` or :meth:`from_curves`.

    Attributes
    ----------
    conditions : (2N, K, 3) array
        ``[X(0), X_u(0), (X_uu(0)), X(1), X_u(1), (X_uu(1))]`` sampled at v_j = 2πj/K.
    order : int
        The PDE's order, 4 or 6 (``half_order`` N = 2 or 3).
    smoothing : float
        a.
    modes : int
        M, Fourier modes solved exactly; the rest go through the remainder.
    remainder : bool
    K : int
    """

    def __init__(self, conditions, order=4, smoothing=1.0, modes=None, remainder=True):
        N = normalise_order(order)
        c = check_conditions(conditions, N)
        self.half_order = N
        self.conditions = c.copy()
        self._solver = SpectralSolver(N, smoothing, modes, c.shape[1], remainder)
        self._spectra = self._solver.spectra(self.conditions)  # (nb, 2N, 6)

    # -- construction -------------------------------------------------------------------------
    @classmethod
    def from_conditions(cls, conditions, order=4, smoothing=1.0, modes=None, remainder=True) -> "PDEPatch":
        """Patch from explicit boundary conditions, shape (2N, K, 3)."""
        return cls(conditions, order, smoothing, modes, remainder)

    @classmethod
    def from_curves(cls, curves, order=4, smoothing=1.0, scale=None, modes=None, remainder=True) -> "PDEPatch":
        """Patch from position curves: (4, K, 3) for order 4, (6, K, 3) for order 6.

        See :func:`pdeanim.pde.solver.conditions_from_curves` for how the
        derivative conditions are formed (``scale`` s = 3 for order 4).
        """
        N = normalise_order(order)
        return cls(conditions_from_curves(curves, N, scale), N, smoothing, modes, remainder)

    # -- properties ---------------------------------------------------------------------------
    @property
    def order(self) -> int:
        return 2 * self.half_order

    @property
    def smoothing(self) -> float:
        return self._solver.smoothing

    @property
    def modes(self) -> int:
        return self._solver.modes

    @property
    def remainder(self) -> bool:
        return self._solver.remainder

    @property
    def K(self) -> int:
        return self._solver.K

    @property
    def v_samples(self) -> np.ndarray:
        """(K,) the sample angles v_j = 2πj/K of the boundary curves."""
        return 2 * np.pi * np.arange(self.K) / self.K

    # -- evaluation ---------------------------------------------------------------------------
    def _eval(self, u, v, du=0, dv=0) -> np.ndarray:
        u = _as_1d(u, "u")
        v = _as_1d(v, "v")
        T = self._solver.transfer(u, du)  # (nb, nu, 2N)
        Y = T @ self._spectra  # (nb, nu, 6)
        W = self._solver.synthesis(v, dv)  # (2nb, nv)
        nb, nu = Y.shape[:2]
        Z = np.concatenate([Y[..., :3].reshape(nb, nu * 3), Y[..., 3:].reshape(nb, nu * 3)], axis=0)
        return (W.T @ Z).reshape(v.size, nu, 3).transpose(1, 0, 2)

    def evaluate(self, u, v) -> np.ndarray:
        """Surface points on the grid u × v.

        Parameters
        ----------
        u : (nu,) array in [0, 1]
        v : (nv,) array, radians (periodic, 2π)

        Returns
        -------
        (nu, nv, 3) array
        """
        return self._eval(u, v)

    def evaluate_points(self, u, v) -> np.ndarray:
        """Surface at scattered parameter pairs: u (P,), v (P,) -> (P, 3)."""
        u = _as_1d(u, "u")
        v = _as_1d(v, "v")
        if u.shape != v.shape:
            raise PdeanimError(f"u and v must have the same length, got {u.size} and {v.size}")
        T = self._solver.transfer(u)  # (nb, P, 2N)
        Y = T @ self._spectra  # (nb, P, 6)
        W = self._solver.synthesis(v)  # (2nb, P)
        nb = W.shape[0] // 2
        return np.einsum("np,npd->pd", W[:nb], Y[..., :3]) + np.einsum("np,npd->pd", W[nb:], Y[..., 3:])

    def derivatives(self, u, v):
        """Analytic partial derivatives ``(X_u, X_v)``, each (nu, nv, 3)."""
        return self._eval(u, v, du=1), self._eval(u, v, dv=1)

    def normals(self, u, v) -> np.ndarray:
        """Unit normals (nu, nv, 3), pointing away from the spine.

        Where the surface is degenerate (a curve collapsed to a point, X_v = 0)
        the normal is taken along the spine's tangent, out of the end.
        """
        u = _as_1d(u, "u")
        Xu, Xv = self.derivatives(u, v)
        n = np.cross(Xu, Xv)
        length = np.linalg.norm(n, axis=2)
        X = self.evaluate(u, v)
        radial = X - self.spine(u)[:, None, :]
        if np.sum(n * radial) < 0:
            n = -n
        scale = max(float(np.abs(X).max()), 1.0)
        tiny = length < 1e-9 * scale ** 2
        with np.errstate(invalid="ignore", divide="ignore"):
            n = n / length[..., None]
        if tiny.any():
            tangent = self.spine_derivative(u)
            tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-300)
            end_sign = np.where(u < 0.5, -1.0, 1.0)[:, None]
            fallback = np.broadcast_to((end_sign * tangent)[:, None, :], n.shape)
            n = np.where(tiny[..., None], fallback, n)
        return n

    def spine(self, u) -> np.ndarray:
        """The spine A0(u): the mean mode, equal to the v-mean of the surface. (nu,) -> (nu, 3)."""
        return self._spine(u, 0)

    def spine_derivative(self, u) -> np.ndarray:
        """dA0/du, (nu, 3)."""
        return self._spine(u, 1)

    def _spine(self, u, deriv):
        u = _as_1d(u, "u")
        T0 = self._solver.transfer(u, deriv)[0]  # (nu, 2N)
        means = self._spectra[0, :, :3] / self.K  # (2N, 3)
        return T0 @ means

    def boundary_residual(self) -> float:
        """Largest error in the boundary conditions, relative to the size of the data.

        With the remainder it is at rounding level for any data.
        """
        N = self.half_order
        v = self.v_samples
        worst = 0.0
        for end_i, end in enumerate((0.0, 1.0)):
            for k in range(N):
                got = self._eval(np.array([end]), v, du=k)[0]
                want = self.conditions[end_i * N + k]
                size = max(np.abs(want).max(), 1.0)
                worst = max(worst, float(np.abs(got - want).max() / size))
        return worst

    def mesh(self, grid=(41, 41)):
        """Triangle mesh of the patch; see :func:`pdeanim.pde.mesh.patch_mesh`."""
        from .mesh import patch_mesh

        return patch_mesh(self, grid)

    def __repr__(self):
        return (f"PDEPatch(order={self.order}, smoothing={self.smoothing:g}, modes={self.modes}, "
                f"K={self.K}, remainder={self.remainder})")


def _as_1d(x, name) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(x, dtype=float))
    if arr.ndim != 1:
        raise PdeanimError(f"{name} must be a 1-D array of parameter values, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise PdeanimError(f"{name} contains NaN or inf")
    return arr


def grid_params(grid) -> tuple[np.ndarray, np.ndarray]:
    """u (nu,) and v (nv−1,) for a grid ``(nu, nv)`` that counts the repeated seam column.

    >>> u, v = grid_params((41, 41)); u.size, v.size
    (41, 40)
    """
    try:
        nu, nv = (int(x) for x in grid)
    except (TypeError, ValueError):
        raise PdeanimError(f"grid must be a pair (NU, NV), got {grid!r}") from None
    if nu < 2 or nv < 4:
        raise PdeanimError(f"grid needs NU >= 2 rows and NV >= 4 columns, got {nu}x{nv}")
    return np.linspace(0.0, 1.0, nu), 2 * np.pi * np.arange(nv - 1) / (nv - 1)


__all__ = ["PDEPatch", "grid_params", "default_scale"]
