"""Benchmark of the PDE core (issue 2 targets on the project's 2-core machine).

Rows: one 41x41 patch re-solved from new curves and evaluated (target <= 0.3 ms);
a 37-curve, 12-patch body per frame at 41x41 per patch (target <= 4 ms); a 201x201
patch; the finite-difference solver on the same 41x41 problem (the analytic path
must be >= 20x faster); and a naive implementation that rebuilds its bases on
every call. Medians of repeated runs.

    python benchmarks/bench_pde.py
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import median_time, report  # noqa: E402

from pdeanim import PDEBody, PDEPatch  # noqa: E402
from pdeanim.pde.basis import exp_basis, poly_basis  # noqa: E402
from pdeanim.pde.numeric import EdgeConditions, FiniteDifferenceSolver  # noqa: E402
from pdeanim.pde.patch import grid_params  # noqa: E402
from pdeanim.pde.solver import PatchSolver  # noqa: E402


def body_curves(K, n_curves, seed=0):
    rng = np.random.default_rng(seed)
    v = 2 * np.pi * np.arange(K) / K
    z = np.linspace(0, -1, n_curves)
    r = 0.1 * np.sin(np.pi * np.linspace(0.02, 0.98, n_curves)) + 0.01
    c = np.stack([np.stack([ri * np.cos(v), 0.8 * ri * np.sin(v), np.full(K, zi)], 1) for ri, zi in zip(r, z)])
    return c + 0.002 * rng.normal(size=c.shape)


def naive_solve(curves, a, M, u, v):
    """Rebuild every basis and solve every mode's 4x4 system on each call (cos and sin separately)."""
    K = curves.shape[1]
    vs = 2 * np.pi * np.arange(K) / K
    cond = np.stack([curves[0], 3 * (curves[1] - curves[0]), curves[3], 3 * (curves[3] - curves[2])])
    X = np.zeros((u.size, v.size, 3))
    for n in range(M + 1):
        if n == 0:
            rows = np.array([poly_basis(2, [e], k)[0] for e in (0.0, 1.0) for k in range(2)])
            b = cond.mean(axis=1)
            X += (poly_basis(2, u) @ np.linalg.solve(rows, b))[:, None, :]
            continue
        lam = a * n
        rows = np.array([exp_basis(2, lam, [e], k)[0] for e in (0.0, 1.0) for k in range(2)])
        for trig, trig_v in ((np.cos, np.cos), (np.sin, np.sin)):
            b = 2 / K * np.einsum("ckd,k->cd", cond, trig(n * vs))
            coef = np.linalg.solve(rows, b)
            X += (exp_basis(2, lam, u) @ coef)[:, None, :] * trig_v(n * v)[None, :, None]
    return X


def main():
    rows = []
    rng = np.random.default_rng(1)
    K = 40
    u, v = grid_params((41, 41))
    curves = body_curves(K, 4)
    moves = [curves + 0.01 * rng.normal(size=curves.shape) for _ in range(16)]

    solver = PatchSolver(4, 1.0, None, K, u, v)
    it = iter(range(1 << 30))
    t_patch = median_time(lambda: solver.solve_curves(moves[next(it) % 16]), repeat=9)
    rows.append({"case": "41x41 patch, re-solve + evaluate (precomputed)", "ms": round(t_patch * 1e3, 4),
                 "target_ms": 0.3, "ok": t_patch * 1e3 <= 0.3})

    t_naive = median_time(lambda: naive_solve(moves[next(it) % 16], 1.0, K // 2 - 1, u, v), repeat=5)
    rows.append({"case": "41x41 patch, naive (bases rebuilt per call)", "ms": round(t_naive * 1e3, 3),
                 "speedup_vs_naive": round(t_naive / t_patch, 1)})

    t_build = median_time(lambda: PDEPatch.from_curves(moves[next(it) % 16]).evaluate(u, v), repeat=5)
    rows.append({"case": "41x41 patch, PDEPatch built + evaluated", "ms": round(t_build * 1e3, 3)})

    chain = body_curves(K, 37)
    body = PDEBody.from_curves(chain)
    chains = [chain + 0.005 * rng.normal(size=chain.shape) for _ in range(8)]
    body.grid_from_curves(chains[0], (41, 41))
    t_body = median_time(lambda: body.grid_from_curves(chains[next(it) % 8], (41, 41)), repeat=7)
    rows.append({"case": "12-patch body (37 curves) per frame, 41x41/patch", "ms": round(t_body * 1e3, 3),
                 "target_ms": 4.0, "ok": t_body * 1e3 <= 4.0})

    K2 = 200
    u2, v2 = grid_params((201, 201))
    big = body_curves(K2, 4)
    solver2 = PatchSolver(4, 1.0, None, K2, u2, v2)
    t_big = median_time(lambda: solver2.solve_curves(big), repeat=5)
    rows.append({"case": "201x201 patch (K=200, M=99), re-solve + evaluate", "ms": round(t_big * 1e3, 3)})

    # the finite-difference solver on the same 41x41 problem (periodic in v, same boundary data)
    patch = PDEPatch.from_curves(curves)
    ends = patch.evaluate([0.0, 1.0], v)
    Xu, _ = patch.derivatives([0.0, 1.0], v)
    bc = EdgeConditions(u0=ends[0], u1=ends[1], du0=Xu[0], du1=Xu[1])
    t_fd_full = median_time(lambda: FiniteDifferenceSolver(41, 40, 1.0, periodic=True).solve(bc), repeat=3)
    fd = FiniteDifferenceSolver(41, 40, 1.0, periodic=True)
    t_fd_solve = median_time(lambda: fd.solve(bc), repeat=5)
    rows.append({"case": "finite differences 41x41: assemble + factor + solve", "ms": round(t_fd_full * 1e3, 3),
                 "analytic_speedup": round(t_fd_full / t_patch, 1), "target_speedup": 20,
                 "ok": t_fd_full / t_patch >= 20})
    rows.append({"case": "finite differences 41x41: solve with a stored LU", "ms": round(t_fd_solve * 1e3, 3),
                 "analytic_speedup": round(t_fd_solve / t_patch, 1)})
    report("bench_pde", rows, ["case", "ms", "target_ms", "speedup_vs_naive", "analytic_speedup", "ok"])


if __name__ == "__main__":
    main()
