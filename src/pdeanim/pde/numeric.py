"""Finite-difference solver of ``(∂²/∂u² + a²∂²/∂v²)² X = 0`` for general boundary data.

The analytic Fourier solution needs periodic data in v. For an open four-sided
patch (u, v) ∈ [0, 1] × [0, 1] with positions and normal derivatives given on
all four edges, this module discretises the 13-point stencil
``∂⁴_u + 2a²∂²_u∂²_v + a⁴∂⁴_v`` built from 3-point second differences, with one
row of ghost nodes outside each edge carrying the normal-derivative conditions
by central differences, and solves the sparse system with SuperLU
(``pde-method.md`` §3.2). Rows are scaled — PDE rows by h⁴, derivative rows by
h — so that fine grids keep their accuracy. The error falls at second order.

The same solver runs in ``periodic=True`` mode (v ∈ [0, 2π) wrapped, conditions
on the u edges only), where it cross-checks the analytic solver.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..errors import PdeanimError


@dataclass
class EdgeConditions:
    """Boundary data of an open patch on an (nu, nv) node grid.

    Each array has a trailing dimension d (1 for a scalar field, 3 for X).

    Attributes
    ----------
    u0, u1 : (nv, d)
        Positions on the edges u = 0 and u = 1.
    du0, du1 : (nv, d)
        ∂X/∂u on those edges.
    v0, v1 : (nu, d)
        Positions on v = 0 and v = v_max (ignored when periodic).
    dv0, dv1 : (nu, d)
        ∂X/∂v there (ignored when periodic).
    """

    u0: np.ndarray
    u1: np.ndarray
    du0: np.ndarray
    du1: np.ndarray
    v0: np.ndarray | None = None
    v1: np.ndarray | None = None
    dv0: np.ndarray | None = None
    dv1: np.ndarray | None = None


class FiniteDifferenceSolver:
    """Sparse LU solver on a fixed grid; factor once, solve many right-hand sides.

    Parameters
    ----------
    nu, nv : int
        Nodes in u (on [0, 1]) and v (on [0, v_max], or periodic [0, 2π)).
    smoothing : float
        a > 0.
    periodic : bool
        Wrap v with period 2π (no v edges).
    v_max : float
        Length of the v side when not periodic.
    """

    def __init__(self, nu: int, nv: int, smoothing: float = 1.0, periodic: bool = False, v_max: float = 1.0):
        if nu < 5 or nv < 5:
            raise PdeanimError(f"the finite-difference grid needs at least 5 x 5 nodes, got {nu} x {nv}")
        if not np.isfinite(smoothing) or smoothing <= 0:
            raise PdeanimError(f"smoothing a must be > 0, got {smoothing}")
        self.nu, self.nv, self.a, self.periodic = nu, nv, float(smoothing), periodic
        self.hu = 1.0 / (nu - 1)
        self.hv = 2 * np.pi / nv if periodic else v_max / (nv - 1)
        self.u = np.linspace(0, 1, nu)
        self.v = np.arange(nv) * self.hv
        self._index()
        self._assemble()

    # Unknown numbering: grid nodes, then ghost rows u=-1 and u=nu, then ghost columns.
    def _index(self):
        nu, nv = self.nu, self.nv
        idx = {}
        n = 0
        for i in range(nu):
            for j in range(nv):
                idx[(i, j)] = n
                n += 1
        jr = range(nv) if self.periodic else range(1, nv - 1)
        for j in jr:
            idx[(-1, j)] = n
            idx[(nu, j)] = n + 1
            n += 2
        if not self.periodic:
            for i in range(1, nu - 1):
                idx[(i, -1)] = n
                idx[(i, nv)] = n + 1
                n += 2
        self._idx = idx
        self.n_unknowns = n

    def _node(self, i, j):
        if self.periodic:
            j %= self.nv
        return self._idx[(i, j)]

    def _assemble(self):
        nu, nv, hu, hv, a = self.nu, self.nv, self.hu, self.hv, self.a
        rows, cols, vals = [], [], []
        r = 0
        d2 = np.array([1.0, -2.0, 1.0])
        d4 = np.array([1.0, -4.0, 6.0, -4.0, 1.0])
        # PDE rows at interior nodes, scaled by h_u⁴: ∂⁴_u + 2a²∂²_u∂²_v + a⁴∂⁴_v
        jr = range(nv) if self.periodic else range(1, nv - 1)
        ratio = hu / hv
        self._pde_rows = []
        for i in range(1, nu - 1):
            for j in jr:
                terms = {}
                for di, c in zip(range(-2, 3), d4):
                    terms[(i + di, j)] = terms.get((i + di, j), 0.0) + c
                for di, ci in zip(range(-1, 2), d2):
                    for dj, cj in zip(range(-1, 2), d2):
                        key = (i + di, j + dj)
                        terms[key] = terms.get(key, 0.0) + 2 * a * a * ci * cj * ratio ** 2
                for dj, c in zip(range(-2, 3), d4):
                    terms[(i, j + dj)] = terms.get((i, j + dj), 0.0) + a ** 4 * c * ratio ** 4
                for (ii, jj), c in terms.items():
                    rows.append(r)
                    cols.append(self._node(ii, jj))
                    vals.append(c)
                self._pde_rows.append(r)
                r += 1
        self._bc = []  # (row, kind, edge, index)
        # u edges: positions and derivatives through ghosts, derivative rows scaled by h
        jr_u = range(nv) if self.periodic else range(nv)
        for edge, i, g, sign in (("u0", 0, -1, 1), ("u1", nu - 1, nu, 1)):
            for j in jr_u:
                rows.append(r); cols.append(self._node(i, j)); vals.append(1.0)
                self._bc.append((r, edge, j)); r += 1
            jg = range(nv) if self.periodic else range(1, nv - 1)
            for j in jg:
                inner = 1 if edge == "u0" else nu - 2
                # (X[inner] − X[ghost]) / 2h for u0, (X[ghost] − X[inner]) / 2h for u1; scaled by h
                s = 0.5 if edge == "u0" else -0.5
                rows += [r, r]; cols += [self._node(inner, j), self._node(g, j)]; vals += [s, -s]
                self._bc.append((r, "d" + edge, j)); r += 1
        if not self.periodic:
            for edge, j, g in (("v0", 0, -1), ("v1", nv - 1, nv)):
                for i in range(1, nu - 1):
                    rows.append(r); cols.append(self._node(i, j)); vals.append(1.0)
                    self._bc.append((r, edge, i)); r += 1
                for i in range(1, nu - 1):
                    inner = 1 if edge == "v0" else nv - 2
                    s = 0.5 if edge == "v0" else -0.5
                    rows += [r, r]; cols += [self._node(i, inner), self._node(i, g)]; vals += [s, -s]
                    self._bc.append((r, "d" + edge, i)); r += 1
        if r != self.n_unknowns:
            raise AssertionError(f"finite-difference system is {r} x {self.n_unknowns}")
        A = sp.csc_matrix((vals, (rows, cols)), shape=(r, self.n_unknowns))
        self._lu = spla.splu(A)

    def solve(self, bc: EdgeConditions) -> np.ndarray:
        """Solve for the node values (nu, nv, d)."""
        data = {k: None if getattr(bc, k) is None else np.asarray(getattr(bc, k), float) for k in
                ("u0", "u1", "du0", "du1", "v0", "v1", "dv0", "dv1")}
        for k in ("u0", "u1", "du0", "du1"):
            if data[k] is None or data[k].shape[0] != self.nv:
                raise PdeanimError(f"edge condition {k} must have {self.nv} values (one per v node)")
        if not self.periodic:
            for k in ("v0", "v1", "dv0", "dv1"):
                if data[k] is None or data[k].shape[0] != self.nu:
                    raise PdeanimError(f"edge condition {k} must have {self.nu} values (one per u node)")
        d = data["u0"].reshape(self.nv, -1).shape[1]
        b = np.zeros((self.n_unknowns, d))
        h = {"u": self.hu, "v": self.hv}
        for row, kind, index in self._bc:
            value = data[kind].reshape(-1, d)[index]
            # derivative rows were scaled by h, so their data are too
            b[row] = value * h[kind[1]] if kind.startswith("d") else value
        x = self._lu.solve(b)
        return x[: self.nu * self.nv].reshape(self.nu, self.nv, d)
