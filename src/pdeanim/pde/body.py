"""Multi-patch PDE bodies: a chain of patches sharing end curves, plus blended children.

A chain of ``3p + 1`` curves (order 4; ``5p + 1`` for order 6) makes p patches;
patch k uses curves ``C[3k] .. C[3k+3]``. Neighbouring patches share their end
curve, so the body is C0 there exactly (the remainder makes the boundary
conditions exact); it is C1 when the shared curve is the midpoint of its
neighbours (Bézier's rule). A global parameter ``s ∈ [0, 1]``, ``s = (k + u)/p``,
runs along the body, and the body has one spine: the patches' spines A0 joined.

Children (fins, limbs) are :class:`BlendedChild` patches whose first boundary
curve is a closed curve drawn in a parent patch's (u, v) domain and evaluated on
the parent surface, so the join is watertight; their other curves are stored in
a local frame at the blend centre and follow the parent when it moves.

>>> import numpy as np
>>> from pdeanim import PDEBody
>>> K = 16; v = 2 * np.pi * np.arange(K) / K
>>> z = np.linspace(0, -1, 7)
>>> r = np.array([0, .08, .1, .1, .1, .06, 0])
>>> curves = np.stack([np.stack([ri * np.cos(v), ri * np.sin(v), np.full(K, zi)], 1) for ri, zi in zip(r, z)])
>>> body = PDEBody.from_curves(curves)
>>> body.n_patches
2
>>> mesh = body.mesh((11, 17))
>>> mesh.faces.shape[1]
3
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import PdeanimError
from .mesh import Mesh, grid_topology
from .patch import PDEPatch, grid_params
from .solver import PatchSolver, as_curve_array, check_conditions, normalise_order


def chain_patch_count(n_curves: int, order: int) -> int:
    """Number of patches p of a chain of ``n_curves`` (3p+1 for order 4, 5p+1 for order 6)."""
    step = 2 * normalise_order(order) - 1
    if n_curves < step + 1 or (n_curves - 1) % step:
        valid = ", ".join(str(step * p + 1) for p in range(1, 5))
        raise PdeanimError(f"a chain for the order-{2 * normalise_order(order)} PDE needs {step}p + 1 curves "
                           f"({valid}, ...), got {n_curves}")
    return (n_curves - 1) // step


def chain_curves(curves, order: int):
    """Split a chain (C, K, 3) into the per-patch curve sets: list of (2N, K, 3)."""
    step = 2 * normalise_order(order) - 1
    p = chain_patch_count(len(curves), order)
    return [curves[k * step:(k + 1) * step + 1] for k in range(p)]


@dataclass
class BlendedChild:
    """A child patch (fin, limb) blended onto a parent patch.

    Parameters
    ----------
    name : str
    parent : int
        Index of the parent patch in the body's chain.
    blend_uv : (K, 2) array
        The closed blending curve in the parent's (u, v) domain, one point per
        sample of the child's curves (u in [0, 1], v in radians).
    local_curves : (2N − 1, K, 3) array
        The child's other position curves, in the local frame at the blend
        centre: coordinates along the parent's u direction, sideways, and
        along the parent's outward normal.
    order, smoothing, scale, modes : as for :class:`~pdeanim.pde.patch.PDEPatch`.
    """

    name: str
    parent: int
    blend_uv: np.ndarray
    local_curves: np.ndarray
    order: int = 4
    smoothing: float = 1.0
    scale: object = None
    modes: int | None = None
    normal_sign: float = 1.0

    def __post_init__(self):
        self.blend_uv = np.asarray(self.blend_uv, dtype=float)
        self.local_curves = np.asarray(self.local_curves, dtype=float)
        N = normalise_order(self.order)
        K = self.blend_uv.shape[0] if self.blend_uv.ndim == 2 else -1
        if self.blend_uv.ndim != 2 or self.blend_uv.shape[1] != 2:
            raise PdeanimError(f"child {self.name!r}: blend_uv must have shape (K, 2), got {self.blend_uv.shape}")
        if self.local_curves.shape != (2 * N - 1, K, 3):
            raise PdeanimError(f"child {self.name!r}: local_curves must have shape ({2 * N - 1}, {K}, 3) "
                               f"for order {2 * N} and K = {K}, got {self.local_curves.shape}")
        if not (np.all(np.isfinite(self.blend_uv)) and np.all(np.isfinite(self.local_curves))):
            raise PdeanimError(f"child {self.name!r}: blend curve or local curves contain NaN or inf")
        if self.blend_uv[:, 0].min() < 0 or self.blend_uv[:, 0].max() > 1:
            raise PdeanimError(f"child {self.name!r}: the blend curve's u must lie in [0, 1], "
                               f"got [{self.blend_uv[:, 0].min():g}, {self.blend_uv[:, 0].max():g}]")

    @classmethod
    def ellipse(cls, name, parent, center, radii, local_curves, **kw) -> "BlendedChild":
        """A child whose blend curve is an ellipse about ``center`` = (u_c, v_c) with ``radii`` = (du, dv)."""
        local_curves = np.asarray(local_curves, float)
        K = local_curves.shape[1]
        t = 2 * np.pi * np.arange(K) / K
        uv = np.stack([center[0] + radii[0] * np.cos(t), center[1] + radii[1] * np.sin(t)], axis=1)
        return cls(name, parent, uv, local_curves, **kw)

    @property
    def K(self) -> int:
        return self.blend_uv.shape[0]

    @property
    def center(self) -> np.ndarray:
        """(2,) centre of the blend curve in (u, v) (circular mean in v)."""
        v = self.blend_uv[:, 1]
        vc = np.arctan2(np.sin(v).mean(), np.cos(v).mean()) % (2 * np.pi)
        return np.array([self.blend_uv[:, 0].mean(), vc])

    def frame(self, parent_eval, h: float = 1e-4):
        """Local frame at the blend centre of the (possibly moved) parent.

        Parameters
        ----------
        parent_eval : callable
            ``parent_eval(u (P,), v (P,)) -> (P, 3)`` evaluates the parent surface.

        Returns
        -------
        origin : (3,)
        axes : (3, 3)
            Rows: along (the parent's u direction), side, normal (outwards).
        """
        uc, vc = self.center
        u0, u1 = max(uc - h, 0.0), min(uc + h, 1.0)
        pts = parent_eval(np.array([uc, u1, u0, uc, uc]), np.array([vc, vc, vc, vc + h, vc - h]))
        origin = pts[0]
        eu = pts[1] - pts[2]
        ev = pts[3] - pts[4]
        along = eu / np.linalg.norm(eu)
        normal = self.normal_sign * np.cross(eu, ev)
        normal /= np.linalg.norm(normal)
        # make the frame orthonormal: along stays tangent to the surface
        along = along - normal * (along @ normal)
        along /= np.linalg.norm(along)
        side = np.cross(normal, along)
        return origin, np.stack([along, side, normal])

    def world_curves(self, blend_points, origin, axes) -> np.ndarray:
        """(2N, K, 3): curve 0 = ``blend_points`` exactly, the others mapped out of the local frame."""
        rest = origin + self.local_curves @ np.asarray(axes)
        return np.concatenate([np.asarray(blend_points, float)[None], rest])

    def curves_on(self, parent_eval) -> np.ndarray:
        """(2N, K, 3) world curves of the child on the parent surface evaluated by ``parent_eval``."""
        blend = parent_eval(self.blend_uv[:, 0], self.blend_uv[:, 1])
        origin, axes = self.frame(parent_eval)
        return self.world_curves(blend, origin, axes)

    def patch(self, curves) -> PDEPatch:
        return PDEPatch.from_curves(curves, self.order, self.smoothing, self.scale, self.modes)

    def solver(self, nu: int) -> PatchSolver:
        """Solver for this child on ``nu`` rows and its own K sample columns (so row 0 lies on the parent)."""
        return PatchSolver(self.order, self.smoothing, self.modes, self.K, np.linspace(0, 1, nu),
                           2 * np.pi * np.arange(self.K) / self.K)


@dataclass
class PDEBody:
    """A chain of PDE patches sharing end curves, with blended children.

    Build with :meth:`from_curves`. ``patches[k]`` covers s ∈ [k/p, (k+1)/p].
    """

    patches: list
    chain: np.ndarray
    half_order: int = 2
    smoothing: float = 1.0
    scale: object = None
    modes: int | None = None
    remainder: bool = True
    children: list = field(default_factory=list)
    _solvers: dict = field(default_factory=dict, repr=False)

    @classmethod
    def from_curves(cls, curves, order=4, smoothing=1.0, scale=None, modes=None, remainder=True) -> "PDEBody":
        """Body from a chain of curves: (3p+1, K, 3) for order 4, (5p+1, K, 3) for order 6."""
        N = normalise_order(order)
        curves = as_curve_array(curves)
        if curves.ndim != 3 or curves.shape[2] != 3:
            raise PdeanimError(f"curves must have shape (C, K, 3), got {curves.shape}")
        check_conditions(curves[: 2 * N], N, what="curves")  # K, finiteness of the first ones
        if not np.all(np.isfinite(curves)):
            c, j, _ = np.argwhere(~np.isfinite(curves))[0]
            raise PdeanimError(f"curves: curve {c} point {j} is not finite (NaN or inf)")
        patches = [PDEPatch.from_curves(c, N, smoothing, scale, modes, remainder) for c in chain_curves(curves, N)]
        return cls(patches, curves.copy(), N, float(smoothing), scale, patches[0].modes, remainder)

    # -- structure ----------------------------------------------------------------------------
    @property
    def n_patches(self) -> int:
        return len(self.patches)

    @property
    def order(self) -> int:
        """The PDE's order, 4 or 6."""
        return 2 * self.half_order

    @property
    def K(self) -> int:
        return self.chain.shape[1]

    def add_child(self, child: BlendedChild) -> BlendedChild:
        """Attach ``child``; its normal sign is fixed at rest so that 'normal' points outwards."""
        if not 0 <= child.parent < self.n_patches:
            raise PdeanimError(f"child {child.name!r}: parent patch {child.parent} does not exist "
                               f"(the body has patches 0..{self.n_patches - 1})")
        patch = self.patches[child.parent]
        uc, vc = child.center
        Xu, Xv = patch.derivatives([uc], [vc])
        n = np.cross(Xu[0, 0], Xv[0, 0])
        radial = patch.evaluate([uc], [vc])[0, 0] - patch.spine([uc])[0]
        child.normal_sign = 1.0 if n @ radial >= 0 else -1.0
        self.children.append(child)
        return child

    def parent_evaluator(self, index: int):
        """``f(u, v) -> (P, 3)`` evaluating patch ``index`` at rest."""
        return self.patches[index].evaluate_points

    # -- global parameter ---------------------------------------------------------------------
    def locate(self, s):
        """Patch index (ns,) and local u (ns,) of global parameters s ∈ [0, 1]."""
        s = np.atleast_1d(np.asarray(s, float))
        if np.any(~np.isfinite(s)) or s.min() < -1e-12 or s.max() > 1 + 1e-12:
            raise PdeanimError("global parameter s must lie in [0, 1]")
        t = np.clip(s, 0, 1) * self.n_patches
        k = np.minimum(np.floor(t).astype(int), self.n_patches - 1)
        return k, t - k

    def spine(self, s) -> np.ndarray:
        """The body's spine at global parameters s: (ns,) -> (ns, 3)."""
        k, u = self.locate(s)
        out = np.empty((k.size, 3))
        for i in np.unique(k):
            m = k == i
            out[m] = self.patches[i].spine(u[m])
        return out

    def spine_derivative(self, s) -> np.ndarray:
        """dA0/ds (ns, 3) (the patch u-derivative times p)."""
        k, u = self.locate(s)
        out = np.empty((k.size, 3))
        for i in np.unique(k):
            m = k == i
            out[m] = self.patches[i].spine_derivative(u[m]) * self.n_patches
        return out

    def evaluate_at(self, s, v) -> np.ndarray:
        """Surface points at scattered (s, v): (P,), (P,) -> (P, 3)."""
        k, u = self.locate(s)
        v = np.broadcast_to(np.asarray(v, float), u.shape)
        out = np.empty((k.size, 3))
        for i in np.unique(k):
            m = k == i
            out[m] = self.patches[i].evaluate_points(u[m], v[m])
        return out

    def frame_at(self, s, v, h: float = 1e-5):
        """Surface frames at scattered (s, v).

        Returns
        -------
        origin : (P, 3)
        axes : (P, 3, 3)
            Rows: along (dX/ds), side, outward normal; orthonormal.
        """
        s = np.atleast_1d(np.asarray(s, float))
        v = np.broadcast_to(np.asarray(v, float), s.shape)
        origin = self.evaluate_at(s, v)
        es = self.evaluate_at(np.clip(s + h, 0, 1), v) - self.evaluate_at(np.clip(s - h, 0, 1), v)
        ev = self.evaluate_at(s, v + h) - self.evaluate_at(s, v - h)
        normal = np.cross(es, ev)
        radial = origin - self.spine(s)
        normal *= np.where(np.sum(normal * radial, axis=1) < 0, -1.0, 1.0)[:, None]
        normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-300)
        along = es - normal * np.sum(es * normal, axis=1, keepdims=True)
        along /= np.maximum(np.linalg.norm(along, axis=1, keepdims=True), 1e-300)
        side = np.cross(normal, along)
        return origin, np.stack([along, side, normal], axis=1)

    # -- grids ---------------------------------------------------------------------------------
    def solver(self, grid=(41, 41)) -> PatchSolver:
        """Cached :class:`PatchSolver` for the chain's patches at ``grid``."""
        key = tuple(int(g) for g in grid)
        if key not in self._solvers:
            u, v = grid_params(key)
            self._solvers[key] = PatchSolver(self.half_order, self.smoothing, self.modes, self.K, u, v, self.remainder)
        return self._solvers[key]

    def grid(self, grid=(41, 41)) -> list:
        """Per-patch surface grids at ``grid``: list of (nu, nv − 1, 3)."""
        solver = self.solver(grid)
        return [solver.solve(p.conditions) for p in self.patches]

    def grid_from_curves(self, chain, grid=(41, 41)) -> list:
        """Per-patch grids for moved chain curves (C, K, 3) with this body's settings (no rebuild)."""
        solver = self.solver(grid)
        return [solver.solve_curves(c, self.scale) for c in chain_curves(np.asarray(chain, float), self.half_order)]

    def stacked_grid(self, grid=(41, 41), grids=None) -> np.ndarray:
        """The chain as one grid (p (nu − 1) + 1, nv − 1, 3); shared rows appear once."""
        grids = self.grid(grid) if grids is None else grids
        return np.concatenate([grids[0]] + [g[1:] for g in grids[1:]], axis=0)

    def s_grid(self, grid=(41, 41)) -> np.ndarray:
        """(p (nu − 1) + 1,) global parameter of the stacked grid's rows."""
        nu = int(grid[0])
        return np.linspace(0.0, 1.0, self.n_patches * (nu - 1) + 1)

    def child_grids(self, grid=(41, 41), parent_evals=None) -> list:
        """Grids (nu, K_child, 3) of every child on the rest body (or on moved parents)."""
        nu = int(grid[0])
        out = []
        for child in self.children:
            f = parent_evals[child.parent] if parent_evals is not None else self.parent_evaluator(child.parent)
            out.append(child.solver(nu).solve_curves(child.curves_on(f), child.scale))
        return out

    def topology(self, grid=(41, 41)):
        """Mesh topology (a :class:`~pdeanim.pde.mesh.GridTopology`) of the chain plus children."""
        grids = [self.stacked_grid(grid)] + self.child_grids(grid)
        return grid_topology(grids)

    def mesh(self, grid=(41, 41)) -> Mesh:
        """Triangle mesh of the whole body at ``grid`` per patch (NU x NV counting the seam)."""
        grids = [self.stacked_grid(grid)] + self.child_grids(grid)
        topo = grid_topology(grids)
        return Mesh(topo.vertices(grids), topo.faces, topo.part, ["body"] + [c.name for c in self.children])
