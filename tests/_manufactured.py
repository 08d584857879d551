"""Manufactured exact PDE solutions shared by the PDE tests."""

import numpy as np

from pdeanim.pde.basis import exp_basis, poly_basis


def manufactured(order_N, a, n_modes=8, seed=0):
    """Random exact solution with modes 0..n_modes. Returns f(u, v, du=0) -> (nu, nv, 3)."""
    rng = np.random.default_rng(seed)
    c0 = rng.normal(size=(2 * order_N, 3))
    cc = rng.normal(size=(n_modes, 2 * order_N, 3))
    cs = rng.normal(size=(n_modes, 2 * order_N, 3))

    def f(u, v, du=0, dv=0):
        u = np.asarray(u, float)
        v = np.asarray(v, float)
        out = np.zeros((u.size, v.size, 3))
        if dv == 0:
            out += (poly_basis(order_N, u, du) @ c0)[:, None, :]
        for n in range(1, n_modes + 1):
            B = exp_basis(order_N, a * n, u, du)
            An, Bn = B @ cc[n - 1], B @ cs[n - 1]
            cosv = n ** dv * np.cos(n * v + dv * np.pi / 2)
            sinv = n ** dv * np.sin(n * v + dv * np.pi / 2)
            out += An[:, None, :] * cosv[None, :, None] + Bn[:, None, :] * sinv[None, :, None]
        return out

    return f


def conditions_of(f, order_N, K):
    v = 2 * np.pi * np.arange(K) / K
    rows = []
    for end in (0.0, 1.0):
        for k in range(order_N):
            rows.append(f(np.array([end]), v, du=k)[0])
    return np.stack(rows)
