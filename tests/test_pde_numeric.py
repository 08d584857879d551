"""The finite-difference solver: second-order convergence and agreement with the analytic solver."""

import numpy as np
import pytest
from conftest import superellipse_curves

from pdeanim import PDEPatch, PdeanimError
from pdeanim.pde.numeric import EdgeConditions, FiniteDifferenceSolver

A, LAM = 0.7, 2.0


def exact(u, v, du=0, dv=0):
    """e^{λu}cos(λv/a) + u e^{−λu} sin(λv/a) + u³ − 2v³ + u²v, an exact solution of the biharmonic-type PDE."""
    U, V = np.meshgrid(u, v, indexing="ij")
    k = LAM / A
    if du == 0 and dv == 0:
        return np.exp(LAM * U) * np.cos(k * V) + U * np.exp(-LAM * U) * np.sin(k * V) + U ** 3 - 2 * V ** 3 + U ** 2 * V
    if du == 1:
        return LAM * np.exp(LAM * U) * np.cos(k * V) + (1 - LAM * U) * np.exp(-LAM * U) * np.sin(k * V) + 3 * U ** 2 + 2 * U * V
    return -k * np.exp(LAM * U) * np.sin(k * V) + k * U * np.exp(-LAM * U) * np.cos(k * V) - 6 * V ** 2 + U ** 2


def solve_exact(n):
    S = FiniteDifferenceSolver(n, n, A)
    u, v = S.u, S.v
    col = lambda x: x[:, None]
    bc = EdgeConditions(u0=col(exact(u[:1], v)[0]), u1=col(exact(u[-1:], v)[0]),
                        du0=col(exact(u[:1], v, 1)[0]), du1=col(exact(u[-1:], v, 1)[0]),
                        v0=col(exact(u, v[:1])[:, 0]), v1=col(exact(u, v[-1:])[:, 0]),
                        dv0=col(exact(u, v[:1], 0, 1)[:, 0]), dv1=col(exact(u, v[-1:], 0, 1)[:, 0]))
    return np.abs(S.solve(bc)[..., 0] - exact(u, v)).max()


def test_second_order_convergence_open_patch():
    errors = [solve_exact(n) for n in (21, 41, 81)]
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all((ratios > 3.8) & (ratios < 4.2)), (errors, ratios)
    assert errors[1] < 6e-4  # the 41 x 41 baseline of pde-method.md §3.2 (4.6e-4)


def test_periodic_mode_agrees_with_analytic_solver_at_second_order():
    curves = superellipse_curves(K=64, bump=False)
    patch = PDEPatch.from_curves(curves, smoothing=1.0, modes=8, remainder=False)
    errs = []
    for nv in (32, 64):
        nu = nv + 1
        S = FiniteDifferenceSolver(nu, nv, 1.0, periodic=True)
        v = S.v
        ends = patch.evaluate([0.0, 1.0], v)
        Xu, _ = patch.derivatives([0.0, 1.0], v)
        X = S.solve(EdgeConditions(u0=ends[0], u1=ends[1], du0=Xu[0], du1=Xu[1]))
        errs.append(np.abs(X - patch.evaluate(S.u, v)).max())
    assert errs[1] < errs[0] / 3.5, errs
    assert errs[1] < 5e-3


def test_numeric_errors():
    with pytest.raises(PdeanimError, match="5 x 5"):
        FiniteDifferenceSolver(3, 10)
    with pytest.raises(PdeanimError, match="smoothing"):
        FiniteDifferenceSolver(10, 10, smoothing=0)
    S = FiniteDifferenceSolver(6, 6)
    z = np.zeros((6, 1))
    with pytest.raises(PdeanimError, match="v0"):
        S.solve(EdgeConditions(z, z, z, z))
    with pytest.raises(PdeanimError, match="u0 must have 6"):
        S.solve(EdgeConditions(np.zeros((5, 1)), z, z, z, z, z, z, z))
