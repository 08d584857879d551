"""Basis functions of one Fourier mode and the boundary-condition matrices.

For the PDE ``(∂²/∂u² + a²∂²/∂v²)^N X = 0`` each Fourier mode ``n >= 1`` of X
satisfies ``(d²/du² − λ²)^N A_n = 0`` with ``λ = a n``. Its 2N solutions are
written in the *rescaled* basis (``pde-method.md`` §1.3)::

    u^k e^{λ(u−1)},  k = 0..N−1      (grows towards u = 1, never above 1 on [0, 1])
    u^k e^{−λu},     k = 0..N−1      (decays from u = 0)

which spans the same space as the papers' ``u^k e^{±λu}`` without overflowing
(e^{λ} overflows at λ ≈ 709). The mean mode n = 0 solves ``d^{2N}A_0/du^{2N} = 0``:
a polynomial of degree 2N−1, handled with the monomials ``u^k``.

Boundary-condition rows are the derivatives ``d^k/du^k`` (k < N) at u = 0 and
then at u = 1, in the order of the conditions array
``[X(0), X_u(0), (X_uu(0)), X(1), X_u(1), (X_uu(1))]``. Row k is divided by
max(λ, 1)^k, which keeps the 2-norm condition number below ~3e3 (N = 2) and ~5e6
(N = 3) for every λ in [1, 700]; below λ = 1 the rows are left unscaled
(scaling would amplify them) and the exponentials become nearly dependent, so
very small smoothing is refused by the solvers (see ``SpectralSolver``).
"""

from __future__ import annotations

from math import comb, factorial

import numpy as np


def exp_basis(order: int, lam, u, deriv: int = 0) -> np.ndarray:
    """Derivative ``deriv`` of the rescaled exponential basis of one mode.

    Parameters
    ----------
    order : int
        Half-order N of the PDE (2 for 4th order, 3 for 6th order).
    lam : float or (nl,) array
        λ = a n > 0; an array gives one table per value.
    u : (nu,) array
        Parameter values in [0, 1].
    deriv : int
        Order of the u-derivative.

    Returns
    -------
    (nu, 2N) array, or (nl, nu, 2N) for an array ``lam``
        Columns ``u^k e^{λ(u−1)}`` for k < N, then ``u^k e^{−λu}`` for k < N.

    Examples
    --------
    >>> exp_basis(2, 3.0, [1.0]).round(6).tolist()
    [[1.0, 1.0, 0.049787, 0.049787]]
    """
    lam_arr = np.asarray(lam, dtype=float)
    u = np.asarray(u, dtype=float)
    L = lam_arr[..., None]  # (..., 1) broadcasts against u (nu,)
    shape = np.broadcast_shapes(L.shape, u.shape)
    out = np.empty(shape + (2 * order,))
    grow = np.exp(L * (u - 1.0))
    decay = np.exp(-L * u)
    for half, (sigma, e) in enumerate(((L, grow), (-L, decay))):
        for j in range(order):
            # d^k/du^k [u^j e^{σu}] = Σ_i C(k,i) j!/(j−i)! u^{j−i} σ^{k−i} e^{σu}
            acc = np.zeros(shape)
            for i in range(min(j, deriv) + 1):
                coef = comb(deriv, i) * factorial(j) / factorial(j - i)
                acc = acc + coef * sigma ** (deriv - i) * u ** (j - i)
            out[..., half * order + j] = acc * e
    return out


def poly_basis(order: int, u, deriv: int = 0) -> np.ndarray:
    """Derivative ``deriv`` of the monomials ``u^k``, k < 2N (the mean mode).

    Returns
    -------
    (nu, 2N) array
    """
    u = np.asarray(u, dtype=float)
    out = np.zeros(u.shape + (2 * order,))
    for k in range(deriv, 2 * order):
        out[..., k] = factorial(k) / factorial(k - deriv) * u ** (k - deriv)
    return out


def row_scale(order: int, lam: float) -> np.ndarray:
    """(2N,) factors ``max(λ, 1)^{−k}`` applied to the derivative rows."""
    # Dividing by λ^k only helps for λ > 1; below that it would amplify the rows.
    k = np.tile(np.arange(order), 2).astype(float)
    return max(float(lam), 1.0) ** (-k)


def bc_matrix(order: int, lam: float, scaled: bool = True) -> np.ndarray:
    """The 2N × 2N boundary-condition matrix of one mode.

    Rows: ``d^k/du^k`` at u = 0 for k < N, then at u = 1; columns: the basis
    (:func:`exp_basis` for λ > 0, :func:`poly_basis` for λ = 0). With
    ``scaled`` the derivative rows are divided by λ^k.

    Examples
    --------
    >>> A = bc_matrix(2, 10.0)
    >>> bool(np.linalg.cond(A) < 100)
    True
    """
    rows = []
    for end in (0.0, 1.0):
        for k in range(order):
            if lam == 0:
                rows.append(poly_basis(order, np.array([end]), k)[0])
            else:
                rows.append(exp_basis(order, lam, np.array([end]), k)[0])
    A = np.array(rows)
    if scaled:
        A = A * row_scale(order, lam)[:, None]
    return A


def mode_transfer(order: int, lam: float, u, deriv: int = 0) -> np.ndarray:
    """Transfer function of one mode: boundary data -> value on the u grid.

    A mode with boundary data ``b`` (2N values, one per condition) takes the
    value ``T(u) @ b`` at u. ``T = φ(u)ᵀ A⁻¹`` with A the unscaled matrix;
    computed through the row-scaled matrix, ``A⁻¹ = A_s⁻¹ D``.

    Returns
    -------
    (nu, 2N) array
    """
    A_s = bc_matrix(order, lam, scaled=True)
    phi = poly_basis(order, u, deriv) if lam == 0 else exp_basis(order, lam, u, deriv)
    # φ A_s⁻¹ = (A_s⁻ᵀ φᵀ)ᵀ
    T = np.linalg.solve(A_s.T, phi.T).T
    return T * row_scale(order, lam)[None, :]


def hermite_basis(order: int, u, deriv: int = 0) -> np.ndarray:
    """Hermite basis of the mean mode (the spine): same as ``mode_transfer(order, 0, u)``.

    For N = 2 the columns are ``h00, h10, h01, h11`` weighting
    ``[p0, d0, p1, d1]``.

    Examples
    --------
    >>> hermite_basis(2, [0.5]).round(6).tolist()
    [[0.5, 0.125, 0.5, -0.125]]
    """
    return mode_transfer(order, 0.0, u, deriv)


def transfer_table(order: int, lams, u, deriv: int = 0) -> np.ndarray:
    """Transfer functions of many modes at once.

    Parameters
    ----------
    order : int
    lams : (nl,) array
        λ per mode; 0 selects the polynomial (mean) mode.
    u : (nu,) array
    deriv : int

    Returns
    -------
    (nl, nu, 2N) array
        ``out[i] = mode_transfer(order, lams[i], u, deriv)``.
    """
    lams = np.asarray(lams, dtype=float)
    u = np.asarray(u, dtype=float)
    out = np.empty((lams.size, u.size, 2 * order))
    zero = lams == 0
    if zero.any():
        out[zero] = mode_transfer(order, 0.0, u, deriv)
    pos = ~zero
    if pos.any():
        lp = lams[pos]
        ends = np.array([0.0, 1.0])
        # A_s rows: derivative k at each end, scaled by λ^-k: shape (nl, 2N, 2N)
        A = np.empty((lp.size, 2 * order, 2 * order))
        for e_i, end in enumerate(ends):
            for k in range(order):
                A[:, e_i * order + k, :] = exp_basis(order, lp, [end], k)[:, 0, :] * np.maximum(lp, 1.0)[:, None] ** (-float(k))
        phi = exp_basis(order, lp, u, deriv)  # (nl, nu, 2N)
        T = np.linalg.solve(np.swapaxes(A, 1, 2), np.swapaxes(phi, 1, 2))  # (nl, 2N, nu)
        scale = np.maximum(lp, 1.0)[:, None] ** (-np.tile(np.arange(order), 2)[None, :].astype(float))
        out[pos] = np.swapaxes(T, 1, 2) * scale[:, None, :]
    return out


def condition_numbers(order: int, lams) -> np.ndarray:
    """2-norm condition numbers of the row-scaled boundary matrices, one per λ."""
    return np.array([np.linalg.cond(bc_matrix(order, float(lam))) for lam in np.atleast_1d(lams)])
