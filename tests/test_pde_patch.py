"""The analytic solver: the checklist of pde-method.md §4."""

import numpy as np
import pytest
from _manufactured import conditions_of, manufactured
from conftest import ring, superellipse_curves

from pdeanim import PDEBody, PDEPatch, PdeanimError
from pdeanim.pde.basis import condition_numbers, exp_basis, hermite_basis
from pdeanim.pde.solver import PatchSolver

U = np.linspace(0, 1, 23)
V = np.linspace(0, 2 * np.pi, 37)


@pytest.mark.parametrize("N", [2, 3])
@pytest.mark.parametrize("a", [0.5, 1.0, 3.0])
def test_manufactured_solution_reproduced(N, a):
    f = manufactured(N, a, n_modes=8, seed=N)
    patch = PDEPatch.from_conditions(conditions_of(f, N, 32), order=2 * N, smoothing=a)
    ref = f(U, V)
    assert np.abs(patch.evaluate(U, V) - ref).max() <= 1e-13 * np.abs(ref).max()
    Xu, Xv = patch.derivatives(U, V)
    assert np.abs(Xu - f(U, V, du=1)).max() <= 1e-12 * np.abs(f(U, V, du=1)).max()
    assert np.abs(Xv - f(U, V, dv=1)).max() <= 1e-12 * np.abs(f(U, V, dv=1)).max()


@pytest.mark.parametrize("N", [2, 3])
def test_boundary_conditions_exact_with_remainder(N, rng):
    K = 32
    data = rng.normal(size=(2 * N, K, 3))  # not band-limited at all
    with_r = PDEPatch.from_conditions(data, order=2 * N, smoothing=1.2, modes=4)
    without = PDEPatch.from_conditions(data, order=2 * N, smoothing=1.2, modes=4, remainder=False)
    # the second-derivative rows of order 6 carry factors up to w² = (a(M+1))², hence the looser bound
    assert with_r.boundary_residual() <= (1e-13 if N == 2 else 1e-12)
    assert without.boundary_residual() > 1e-2  # truncation alone misses the boundary data


@pytest.mark.parametrize("N", [2, 3])
def test_remainder_direct_form_equals_multiplier(N, rng):
    """Bloor & Wilson's R = Σ r_j(v) basis_j(w, u) solved at each v_j equals the frozen multiplier."""
    K, a, M = 64, 1.2, 10
    data = conditions_of(manufactured(N, a, n_modes=20, seed=7), N, K) + 0.1 * rng.normal(size=(2 * N, K, 3))
    truncated = PDEPatch.from_conditions(data, 2 * N, a, M, remainder=False)
    full = PDEPatch.from_conditions(data, 2 * N, a, M, remainder=True)
    v = truncated.v_samples
    w = a * (M + 1)
    # residuals of the truncated solution at both ends, per sample v_j
    rho = []
    for end_i, end in enumerate((0.0, 1.0)):
        for k in range(N):
            rho.append(data[end_i * N + k] - truncated._eval(np.array([end]), v, du=k)[0])
    rho = np.stack(rho)  # (2N, K, 3)
    rows = [exp_basis(N, w, [end], k)[0] for end in (0.0, 1.0) for k in range(N)]
    r = np.linalg.solve(np.array(rows), rho.reshape(2 * N, -1)).reshape(2 * N, K, 3)
    R = np.einsum("uj,jkd->ukd", exp_basis(N, w, U), r)
    direct = truncated.evaluate(U, v) + R
    assert np.abs(direct - full.evaluate(U, v)).max() <= 1e-12 * max(1, np.abs(direct).max())


@pytest.mark.parametrize("N", [2, 3])
def test_spine_is_v_mean_and_hermite_of_means(N, rng):
    K = 40
    data = rng.normal(size=(2 * N, K, 3))
    patch = PDEPatch.from_conditions(data, 2 * N, 0.8)
    X = patch.evaluate(U, patch.v_samples)
    assert np.abs(X.mean(axis=1) - patch.spine(U)).max() <= 1e-13 * np.abs(X).max()
    hermite = hermite_basis(N, U) @ data.mean(axis=1)
    assert np.abs(patch.spine(U) - hermite).max() <= 1e-13
    # derivative of the spine by central differences
    h = 1e-6
    fd = (patch.spine(U[1:-1] + h) - patch.spine(U[1:-1] - h)) / (2 * h)
    assert np.abs(fd - patch.spine_derivative(U[1:-1])).max() < 1e-6


def test_spine_is_cubic_bezier_of_curve_means_with_scale_3():
    curves = superellipse_curves(K=48)
    patch = PDEPatch.from_curves(curves, order=4, scale=3.0)
    P = curves.mean(axis=1)
    t = U[:, None]
    bezier = (1 - t) ** 3 * P[0] + 3 * (1 - t) ** 2 * t * P[1] + 3 * (1 - t) * t ** 2 * P[2] + t ** 3 * P[3]
    assert np.abs(patch.spine(U) - bezier).max() <= 1e-13


def test_order6_spine_is_quintic_bezier_by_default(rng):
    curves = rng.normal(size=(6, 16, 3))
    patch = PDEPatch.from_curves(curves, order=6)
    P = curves.mean(axis=1)
    from math import comb

    t = U[:, None]
    bezier = sum(comb(5, i) * (1 - t) ** (5 - i) * t ** i * P[i] for i in range(6))
    assert np.abs(patch.spine(U) - bezier).max() <= 1e-12


def fd_residual(X, a, du, dv):
    """Relative finite-difference residual of (δ_uu + a² δ_vv)² X, periodic in v (rows 2..nu-3)."""
    def d2u(Y):
        return (Y[2:] - 2 * Y[1:-1] + Y[:-2]) / du ** 2

    def d2v(Y):
        return (np.roll(Y, -1, 1) - 2 * Y + np.roll(Y, 1, 1)) / dv ** 2

    Luu = d2u(d2u(X))
    Luv = d2u(d2v(X))[1:-1]
    Lvv = d2v(d2v(X))[2:-2]
    res = Luu + 2 * a * a * Luv + a ** 4 * Lvv
    scale = np.abs(Luu) + 2 * a * a * np.abs(Luv) + a ** 4 * np.abs(Lvv)
    return np.abs(res).max() / scale.max()


def test_fd_residual_of_truncated_solution_falls_at_second_order():
    curves = superellipse_curves(K=128, bump=False)
    a = 1.0
    residuals = []
    for n in (41, 81, 161):
        patch = PDEPatch.from_curves(curves, smoothing=a, modes=6, remainder=False)
        u = np.linspace(0, 1, n)
        v = 2 * np.pi * np.arange(n - 1) / (n - 1)
        residuals.append(fd_residual(patch.evaluate(u, v), a, u[1] - u[0], v[1] - v[0]))
    ratios = np.array(residuals[:-1]) / np.array(residuals[1:])
    assert np.all(ratios > 3.5), (residuals, ratios)


def test_convergence_in_modes_is_monotone():
    curves = superellipse_curves(K=256)
    ref = PDEPatch.from_curves(curves, modes=127).evaluate(U, V)
    errors = [np.abs(PDEPatch.from_curves(curves, modes=m).evaluate(U, V) - ref).max() for m in (2, 4, 8, 16, 32, 64)]
    assert all(e2 < e1 for e1, e2 in zip(errors, errors[1:])), errors


@pytest.mark.parametrize("N,limit", [(2, 1e4), (3, 1e7)])
def test_conditioning_guard(N, limit):
    lams = np.geomspace(0.5, 700, 60)
    assert condition_numbers(N, lams).max() < limit


def test_large_smoothing_and_many_modes_stay_finite():
    curves = superellipse_curves(K=64)
    for N in (2, 3):
        data = np.concatenate([curves, curves[:2] + 0.1]) if N == 3 else curves
        patch = PDEPatch.from_curves(data, order=2 * N, smoothing=5.0, modes=31)
        X = patch.evaluate(U, V)
        assert np.all(np.isfinite(X))
        assert patch.boundary_residual() < (1e-12 if N == 2 else 2e-11)


def rotation(rng):
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


def test_rigid_motion_equivariance(rng):
    curves = superellipse_curves(K=48)
    R, t = rotation(rng), rng.normal(size=3)
    X = PDEPatch.from_curves(curves).evaluate(U, V)
    Y = PDEPatch.from_curves(curves @ R.T + t).evaluate(U, V)
    assert np.abs(X @ R.T + t - Y).max() <= 1e-13


def test_cyclic_shift_shifts_columns():
    curves = superellipse_curves(K=48)
    patch = PDEPatch.from_curves(curves)
    shifted = PDEPatch.from_curves(np.roll(curves, -5, axis=1))
    v = patch.v_samples
    assert np.abs(np.roll(patch.evaluate(U, v), -5, axis=1) - shifted.evaluate(U, v)).max() <= 1e-13


@pytest.mark.parametrize("N", [2, 3])
def test_reversal_mirrors_surface(N, rng):
    data = rng.normal(size=(2 * N, 32, 3))
    patch = PDEPatch.from_conditions(data, 2 * N, 2.0, modes=10)
    # u -> 1 - u: swap the ends, odd derivatives change sign
    sign = np.array([(-1.0) ** k for k in range(N)])
    rev = np.concatenate([data[N:] * sign[:, None, None], data[:N] * sign[:, None, None]])
    reversed_patch = PDEPatch.from_conditions(rev, 2 * N, 2.0, modes=10)
    assert np.abs(patch.evaluate(U, V)[::-1] - reversed_patch.evaluate(U, V)).max() <= 1e-12


def test_collapsed_curves_give_closed_ends():
    K = 32
    curves = np.stack([np.zeros((K, 3)), ring(0.3, 0.2, -0.3, K), ring(0.3, 0.2, -0.7, K), np.tile([0, 0, -1.0], (K, 1))])
    patch = PDEPatch.from_curves(curves)
    X = patch.evaluate([0.0, 1.0], patch.v_samples)
    assert np.abs(X[0]).max() < 1e-14 and np.abs(X[1] - [0, 0, -1]).max() < 1e-14
    n = patch.normals([0.0, 0.5, 1.0], patch.v_samples)
    assert np.all(np.isfinite(n))
    assert np.allclose(np.linalg.norm(n, axis=2), 1)
    assert n[0, 0, 2] > 0.99 and n[2, 0, 2] < -0.99  # out of the snout (+z) and the tail (-z)


def test_normals_are_unit_outward_and_perpendicular():
    curves = superellipse_curves(K=48)
    patch = PDEPatch.from_curves(curves)
    n = patch.normals(U, V)
    Xu, Xv = patch.derivatives(U, V)
    assert np.allclose(np.linalg.norm(n, axis=2), 1)
    assert np.abs(np.sum(n * Xu, axis=2)).max() < 1e-12 * np.abs(Xu).max()
    radial = patch.evaluate(U, V) - patch.spine(U)[:, None]
    assert np.mean(np.sum(n * radial, axis=2) > 0) > 0.95


def test_patch_solver_matches_patch_and_reuses_precomputation(rng):
    curves = superellipse_curves(K=40)
    u = np.linspace(0, 1, 41)
    v = 2 * np.pi * np.arange(40) / 40
    solver = PatchSolver(4, 1.0, None, 40, u, v)
    for _ in range(3):
        moved = curves + 0.05 * rng.normal(size=curves.shape)
        assert np.abs(solver.solve_curves(moved) - PDEPatch.from_curves(moved).evaluate(u, v)).max() < 1e-13


def test_evaluate_points_matches_grid():
    patch = PDEPatch.from_curves(superellipse_curves(K=40))
    u = np.array([0.1, 0.5, 0.9]); v = np.array([0.3, 2.0, 5.5])
    grid = patch.evaluate(u, v)
    assert np.allclose(patch.evaluate_points(u, v), grid[np.arange(3), np.arange(3)], atol=1e-14)


# -- errors -----------------------------------------------------------------------------------

def test_bad_inputs_get_clear_errors():
    good = superellipse_curves(K=16)
    with pytest.raises(PdeanimError, match="shape"):
        PDEPatch.from_curves(good[..., :2])
    with pytest.raises(PdeanimError, match="order 4 needs 4"):
        PDEPatch.from_curves(good[:3])
    with pytest.raises(PdeanimError, match="order 6 needs 6"):
        PDEPatch.from_curves(good, order=6)
    bad = good.copy(); bad[2, 5, 1] = np.nan
    with pytest.raises(PdeanimError, match="curve 2 point 5"):
        PDEPatch.from_curves(bad)
    bad[2, 5, 1] = np.inf
    with pytest.raises(PdeanimError, match="not finite"):
        PDEPatch.from_curves(bad)
    with pytest.raises(PdeanimError, match="K = 8"):
        PDEPatch.from_curves(good[:, :6])
    with pytest.raises(PdeanimError, match="smoothing"):
        PDEPatch.from_curves(good, smoothing=0)
    with pytest.raises(PdeanimError, match="smoothing"):
        PDEPatch.from_curves(good, smoothing=-1)
    with pytest.raises(PdeanimError, match=r"K//2 - 1 = 7"):
        PDEPatch.from_curves(good, modes=8)
    with pytest.raises(PdeanimError, match="order must be 4 or 6"):
        PDEPatch.from_curves(good, order=5)
    with pytest.raises(PdeanimError, match="too small"):
        PDEPatch.from_curves(np.concatenate([good, good[:2]]), order=6, smoothing=0.01)
    with pytest.raises(PdeanimError, match="scale"):
        PDEPatch.from_curves(good, scale=-3)
    ragged = [good[0], good[1][:10], good[2], good[3]]
    with pytest.raises(PdeanimError, match="curve 1 has shape \\(10, 3\\) but curve 0 has \\(16, 3\\)"):
        PDEPatch.from_curves(ragged)
    with pytest.raises(PdeanimError, match="curve 1 has shape"):
        PDEBody.from_curves(ragged)
    with pytest.raises(PdeanimError, match="numbers"):
        PDEPatch.from_curves([[["a", 0, 0]] * 8] * 4)
