"""Carry an animation of a PDE surface onto another mesh (the paper's §5 map).

The map is made once, at rest, and applied to every frame:

* **bind** each target vertex to the source surface at rest —
  :func:`bind_nearest` (the paper's map: the nearest source grid point, found
  with a KD-tree) or :func:`bind_closest` (the exact closest point on the
  triangulated source surface, as barycentric weights on one triangle, which
  stays smooth when the source grid is coarser than the target mesh);
* **apply**: frame t of the target is ``target_rest + B (S_t − S_0)``, the
  source displacement at the bound points, expressed back in the target's own
  coordinates. Frame 0 is therefore the target mesh bit for bit, and the
  target's vertex count, order and faces are never touched.

Both bindings are a sparse (Vt, Vs) matrix B with one (nearest) or three
(closest) non-zeros per row, so a frame costs one sparse product.

An :class:`~pdeanim.extract.sections.Alignment` maps the target's coordinates
into the source's (for example mesh units -> model units, L = 1);
displacements are rotated and scaled back with its inverse.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import PdeanimError
from .extract.sections import Alignment

METHODS = ("closest", "nearest")

#: Axial distance weight for fish transfers (model frame, body along Z); see :func:`bind_closest`.
#: Measured on Blub under a tropical-fish travelling wave: weight 1 -> 52 flipped triangles,
#: 2 -> 21, 4 -> 2, 8 -> 0 (blub_low: 0 for every weight).
FISH_AXIAL_WEIGHT = 8.0

#: Harmonic extension of the binding beyond (f0, f1) source edge lengths off the surface, for
#: fish (see :func:`harmonic_far_rows`). Blub, tropical swim, axial weight 8: 28 flipped -> 0.
FISH_FAR = (0.5, 1.5)


# ---------------------------------------------------------------- closest point on triangles
def closest_point_on_triangles(p, a, b, c):
    """Closest points on triangles (a, b, c) to points p, all (n, 3).

    Ericson's region test (Real-Time Collision Detection §5.1.5), vectorised
    over coordinate rows (structure of arrays) for speed.

    Returns
    -------
    closest : (n, 3), bary : (n, 3) barycentric weights of a, b, c (sum 1, >= 0)
    """
    P, A, B, C = (np.ascontiguousarray(np.asarray(x, dtype=float).T) for x in (p, a, b, c))
    ab = B - A
    ac = C - A
    ap = P - A
    bp = P - B
    cp = P - C

    def dot(x, y):
        return x[0] * y[0] + x[1] * y[1] + x[2] * y[2]

    d1, d2 = dot(ab, ap), dot(ac, ap)
    d3, d4 = dot(ab, bp), dot(ac, bp)
    d5, d6 = dot(ab, cp), dot(ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        ok = denom != 0
        v = np.where(ok, vb / np.where(ok, denom, 1.0), 1 / 3)
        w = np.where(ok, vc / np.where(ok, denom, 1.0), 1 / 3)
        u = 1 - v - w
        # edges and corners, in reverse order of Ericson's tests so the first test wins
        m = (va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0)  # edge BC
        if m.any():
            t = (d4 - d3)[m] / ((d4 - d3) + (d5 - d6))[m]
            t = np.where(np.isfinite(t), t, 0.0)
            u[m], v[m], w[m] = 0.0, 1 - t, t
        m = (vb <= 0) & (d2 >= 0) & (d6 <= 0)  # edge AC
        if m.any():
            t = d2[m] / (d2 - d6)[m]
            t = np.where(np.isfinite(t), t, 0.0)
            u[m], v[m], w[m] = 1 - t, 0.0, t
        m = (d6 >= 0) & (d5 <= d6)  # corner C
        u[m], v[m], w[m] = 0.0, 0.0, 1.0
        m = (vc <= 0) & (d1 >= 0) & (d3 <= 0)  # edge AB
        if m.any():
            t = d1[m] / (d1 - d3)[m]
            t = np.where(np.isfinite(t), t, 0.0)
            u[m], v[m], w[m] = 1 - t, t, 0.0
        m = (d3 >= 0) & (d4 <= d3)  # corner B
        u[m], v[m], w[m] = 0.0, 1.0, 0.0
        m = (d1 <= 0) & (d2 <= 0)  # corner A
        u[m], v[m], w[m] = 1.0, 0.0, 0.0
    bary = np.clip(np.stack([u, v, w], axis=1), 0.0, 1.0)
    bary /= bary.sum(1, keepdims=True)
    closest = bary[:, :1] * np.asarray(a, float) + bary[:, 1:2] * np.asarray(b, float) + bary[:, 2:] * np.asarray(c, float)
    return closest, bary


def _cover_samples(tri, rho):
    """Sample points covering every triangle to within ``rho``, with their triangle index.

    A triangle of centroid radius r gets the centroids of its m x m lattice
    sub-triangles, m = ceil(r / rho), whose covering radius is r / m <= rho.
    """
    cen = tri.mean(axis=1)
    r = np.linalg.norm(tri - cen[:, None], axis=2).max(axis=1)
    m = np.maximum(1, np.ceil(r / rho - 1e-9)).astype(np.int64)
    pts = [cen[m == 1]]
    owner = [np.flatnonzero(m == 1)]
    for level in np.unique(m[m > 1]):
        ids = np.flatnonzero(m == level)
        # barycentric centroids of the level x level sub-triangles (up and down ones)
        bc = []
        for i in range(level):
            for j in range(level - i):
                bc.append(((i + 1 / 3), (j + 1 / 3)))
                if i + j < level - 1:
                    bc.append(((i + 2 / 3), (j + 2 / 3)))
        bc = np.array(bc) / level  # (nsub, 2) weights of corners 1 and 2
        w = np.column_stack([1 - bc.sum(1), bc])  # (nsub, 3)
        sp = np.einsum("sk,tkd->tsd", w, tri[ids]).reshape(-1, 3)
        pts.append(sp)
        owner.append(np.repeat(ids, len(w)))
    return np.concatenate(pts), np.concatenate(owner)


class TriangleLocator:
    """Exact closest-point queries on a fixed triangle mesh.

    A KD-tree over points covering every triangle to within ``rho`` (the
    median centroid radius) gives candidate triangles; a query is certified
    exact when its k-th nearest sample lies farther than the found distance
    plus ``rho`` (then no triangle without a candidate sample can be closer);
    uncertified queries are redone with 4x as many candidates, up to all.
    """

    def __init__(self, vertices, faces):
        from scipy.spatial import cKDTree

        self.vertices = np.asarray(vertices, dtype=float)
        self.faces = np.asarray(faces, dtype=np.int64)
        self.tri = self.vertices[self.faces]
        cen = self.tri.mean(axis=1)
        r = np.linalg.norm(self.tri - cen[:, None], axis=2).max(axis=1)
        self.centroid, self.radius = cen, r
        self.rho = max(float(np.median(r)), 1e-300)
        samples, self.owner = _cover_samples(self.tri, self.rho)
        self.tree = cKDTree(samples)

    def query(self, points, k=16, exact=False, chunk=100_000):
        """Closest points to ``points`` (P, 3).

        With ``exact=False`` the answer is the closest point over the
        triangles owning the ``k`` nearest cover samples (no certification
        pass: fast, and on the fish meshes within 1e-4 L of the exact answer
        for a handful of vertices in ten thousand); ``exact=True`` certifies
        every query and widens the search where needed (slower for points far
        from the surface).

        Returns
        -------
        closest : (P, 3), distance : (P,), face : (P,) int, bary : (P, 3)
        """
        points = np.asarray(points, dtype=float)
        P = len(points)
        tri = self.tri
        out_c = np.empty((P, 3))
        out_d = np.full(P, np.inf)
        out_f = np.zeros(P, dtype=np.int64)
        out_b = np.zeros((P, 3))
        todo = np.arange(P)
        n_samples = self.tree.n
        kk = min(k, n_samples)
        while len(todo):
            nxt = []
            for s in range(0, len(todo), chunk):
                q = todo[s:s + chunk]
                dk, ik = self.tree.query(points[q], k=kk, workers=-1)
                if kk == 1:
                    dk, ik = dk[:, None], ik[:, None]
                m = len(q)
                # candidate triangles per query, each once (neighbouring samples often share one)
                own = np.sort(self.owner[ik], axis=1)
                keep = np.ones_like(own, dtype=bool)
                keep[:, 1:] = own[:, 1:] != own[:, :-1]
                # samples lie on their triangles, so the nearest sample bounds the answer from above;
                # a triangle whose centroid ball lies beyond that bound cannot hold the closest point
                lower = np.linalg.norm(points[q][:, None, :] - self.centroid[own], axis=2) - self.radius[own]
                keep &= lower <= dk[:, :1] + 1e-12
                qi, kj = np.nonzero(keep)
                flat = own[qi, kj]
                pp = points[q][qi]
                cp, bary = closest_point_on_triangles(pp, tri[flat, 0], tri[flat, 1], tri[flat, 2])
                dist = np.full((m, kk), np.inf)
                dist[qi, kj] = np.linalg.norm(cp - pp, axis=1)
                pos = np.full((m, kk), -1, dtype=np.int64)
                pos[qi, kj] = np.arange(len(qi))
                j = np.argmin(dist, axis=1)
                rows = np.arange(m)
                best = dist[rows, j]
                sel = pos[rows, j]
                better = best < out_d[q]
                qb = q[better]
                out_d[qb] = best[better]
                out_c[qb] = cp[sel[better]]
                out_f[qb] = flat[sel[better]]
                out_b[qb] = bary[sel[better]]
                if exact and kk < n_samples:
                    nxt.append(q[~(dk[:, -1] > out_d[q] + self.rho)])
            todo = np.concatenate(nxt) if nxt else todo[:0]
            kk = min(kk * 4, n_samples)
        return out_c, out_d, out_f, out_b


def closest_points(vertices, faces, points, k=16, exact=False):
    """Exact closest points on a triangle mesh (see :class:`TriangleLocator`).

    Parameters
    ----------
    vertices : (V, 3), faces : (nF, 3), points : (P, 3)

    Returns
    -------
    closest : (P, 3), distance : (P,), face : (P,) int, bary : (P, 3)
    """
    return TriangleLocator(vertices, faces).query(points, k=k, exact=exact)


# ---------------------------------------------------------------- binding
@dataclass
class Binding:
    """A rest-pose map from target vertices to points of the source surface.

    Attributes
    ----------
    method : str                 'nearest' or 'closest'
    indices : (Vt, k) int        source vertex indices per target vertex (k = 1 or 3)
    weights : (Vt, k) float      their weights (rows sum to 1)
    target_rest : (Vt, 3)        the target vertices, in the target's coordinates, as given
    source_rest : (Vs, 3)        the source vertices at rest (source coordinates)
    alignment : Alignment        target coordinates -> source coordinates
    distance : (Vt,)             distance from each aligned target vertex to its bound point (source units)
    """

    method: str
    indices: np.ndarray
    weights: np.ndarray
    target_rest: np.ndarray
    source_rest: np.ndarray
    alignment: Alignment
    distance: np.ndarray
    info: dict = field(default_factory=dict)
    _matrix: object = None

    @property
    def matrix(self):
        """The sparse (Vt, Vs) interpolation matrix B (CSR)."""
        if self._matrix is None:
            from scipy.sparse import csr_matrix

            Vt, k = self.indices.shape
            M = csr_matrix(
                (self.weights.reshape(-1), self.indices.reshape(-1), np.arange(0, Vt * k + 1, k)),
                shape=(Vt, len(self.source_rest)))
            M.sum_duplicates()
            self._matrix = M
        return self._matrix

    def displacement(self, source_frame) -> np.ndarray:
        """(Vt, 3) displacement of the target, in target units, for one source frame (Vs, 3)."""
        d = np.asarray(source_frame, dtype=float) - self.source_rest
        return self.alignment.vectors_to_mesh(self.matrix @ d)

    def apply(self, source_frames, reference=None) -> np.ndarray:
        """Target frames (F, Vt, 3) from source frames (F, Vs, 3).

        Frame f is ``target_rest + B (source_frames[f] − reference)`` in target
        coordinates; ``reference`` defaults to the pose bound on. Where a
        source frame equals the reference the target is returned exactly.
        """
        S = np.asarray(source_frames, dtype=float)
        if S.ndim == 2:
            S = S[None]
        if S.ndim != 3 or S.shape[1:] != self.source_rest.shape:
            raise PdeanimError(f"source frames must have shape (F, {len(self.source_rest)}, 3) like the "
                               f"surface the binding was made on, got {S.shape}")
        ref = self.source_rest if reference is None else np.asarray(reference, dtype=float)
        if ref.shape != self.source_rest.shape:
            raise PdeanimError(f"reference pose must have shape {self.source_rest.shape}, got {ref.shape}")
        out = np.empty((len(S), len(self.target_rest), 3))
        lin = self.alignment.rotation.T / self.alignment.scale  # row-vector form of vectors_to_mesh
        B = self.matrix
        for f in range(len(S)):
            d = S[f] - ref
            if not d.any():
                out[f] = self.target_rest
                continue
            out[f] = self.target_rest + (B @ d) @ lin.T
        return out


def _prepare(source_vertices, target_vertices, alignment):
    src = np.asarray(source_vertices, dtype=float)
    tgt = np.asarray(target_vertices, dtype=float)
    if src.ndim != 2 or src.shape[1] != 3 or len(src) == 0:
        raise PdeanimError(f"source vertices must have shape (Vs, 3), got {src.shape}")
    if tgt.ndim != 2 or tgt.shape[1] != 3 or len(tgt) == 0:
        raise PdeanimError(f"target vertices must have shape (Vt, 3), got {tgt.shape}")
    if not (np.all(np.isfinite(src)) and np.all(np.isfinite(tgt))):
        raise PdeanimError("source or target vertices contain NaN or inf")
    al = Alignment.identity() if alignment is None else alignment
    return src, tgt, al, al.to_model(tgt)


def bind_nearest(source_vertices, target_vertices, alignment=None, axial_weight=1.0) -> Binding:
    """The paper's map: every target vertex to its nearest source vertex (KD-tree).

    Parameters
    ----------
    source_vertices : (Vs, 3)   the PDE surface's grid points at rest (source coordinates)
    target_vertices : (Vt, 3)   the target mesh at rest (target coordinates)
    alignment : Alignment, optional
        Maps target coordinates to source coordinates (default identity).
    axial_weight : float
        Weight of distances along the source's Z axis (see :func:`bind_closest`).

    Returns
    -------
    Binding with k = 1.
    """
    from scipy.spatial import cKDTree

    src, tgt, al, tq = _prepare(source_vertices, target_vertices, alignment)
    w = _check_axial(axial_weight)
    _, i = cKDTree(_axial(src, w)).query(_axial(tq, w), k=1, workers=-1)
    d = np.linalg.norm(src[i] - tq, axis=1)
    return Binding("nearest", i.astype(np.int64)[:, None], np.ones((len(tgt), 1)), tgt, src, al, d,
                   {"axial_weight": w})


def _median_edge(vertices, faces) -> float:
    t = vertices[faces]
    return float(np.median(np.linalg.norm(t - np.roll(t, 1, axis=1), axis=2)))


def _axial(points, axial_weight):
    """Stretch (..., 3) points along Z (the model's body axis) by ``axial_weight``."""
    if axial_weight == 1.0:
        return points
    return points * np.array([1.0, 1.0, float(axial_weight)])


def _check_axial(axial_weight):
    w = float(axial_weight)
    if not (np.isfinite(w) and w > 0):
        raise PdeanimError(f"axial_weight must be a positive number, got {axial_weight!r}")
    return w


def _umbrella(vertices, faces):
    """Row-normalised vertex adjacency (uniform Laplacian average) on a welded copy, expanded back.

    Duplicated vertices (UV seams, unwelded parts) share their neighbours, so a
    split mesh smooths as one surface.
    """
    from scipy.sparse import coo_matrix, diags

    from .extract.load import weld_index

    _, index = weld_index(vertices)
    f = index[np.asarray(faces, dtype=np.int64)]
    n = int(index.max()) + 1 if len(index) else 0
    r = np.concatenate([f[:, 0], f[:, 1], f[:, 2], f[:, 1], f[:, 2], f[:, 0]])
    c = np.concatenate([f[:, 1], f[:, 2], f[:, 0], f[:, 0], f[:, 1], f[:, 2]])
    A = coo_matrix((np.ones(len(r)), (r, c)), shape=(n, n)).tocsr()
    A.data[:] = 1.0
    V = len(index)
    copies = np.bincount(index, minlength=n).astype(float)
    E = coo_matrix((np.ones(V), (np.arange(V), index)), shape=(V, n)).tocsr()  # file -> welded
    Q = coo_matrix((1.0 / copies[index], (index, np.arange(V))), shape=(n, V)).tocsr()  # welded -> copies
    Mf = (E @ A @ Q).tocsr()
    deg = np.asarray(Mf.sum(axis=1)).ravel()
    return diags(1.0 / np.maximum(deg, 1e-300)) @ Mf, deg > 0


def harmonic_far_rows(B0, distance, target_vertices, target_faces, h, far=(0.5, 1.5), iterations=8,
                      prune=1e-3):
    """Extend the binding harmonically into vertices that stand off the source surface.

    Vertices closer than ``far[0]·h`` keep their rows of ``B0``; farther ones
    blend (smoothstep, full at ``far[1]·h``) into the average of their mesh
    neighbours' rows, iterated (``iterations`` Jacobi sweeps on the free rows
    only, weights below ``prune`` dropped to keep the rows short), so a fin
    the fit did not follow moves as a smooth blend of the body around its root
    instead of jumping between the two sides of the surface it is closest to.

    Returns
    -------
    (B (Vt, Vs) CSR, number of free vertices)
    """
    from scipy.sparse import diags

    t = np.clip((np.asarray(distance) - far[0] * h) / max((far[1] - far[0]) * h, 1e-300), 0.0, 1.0)
    alpha = t * t * (3 - 2 * t)
    M, has_nbr = _umbrella(target_vertices, target_faces)
    alpha[~has_nbr] = 0.0
    free = np.flatnonzero(alpha > 0)
    if len(free) == 0:
        return B0, 0
    fixed_mask = np.ones(len(alpha), bool)
    fixed_mask[free] = False
    Mfree = M[free]
    Mff = Mfree[:, free]
    C = Mfree[:, np.flatnonzero(fixed_mask)] @ B0[np.flatnonzero(fixed_mask)]
    a = alpha[free]
    A = diags(1 - a) @ B0[free] + diags(a) @ C
    Da = diags(a) @ Mff
    Bf = B0[free]
    for _ in range(int(iterations)):
        Bf = (A + Da @ Bf).tocsr()
        if prune:
            Bf.data[Bf.data < prune] = 0.0
            Bf.eliminate_zeros()
        rs = np.asarray(Bf.sum(axis=1)).ravel()
        Bf = diags(1.0 / np.maximum(rs, 1e-300)) @ Bf
    # assemble: fixed rows from B0, free rows from Bf
    from scipy.sparse import vstack

    P = np.empty(len(alpha), dtype=np.int64)
    order = np.concatenate([np.flatnonzero(fixed_mask), free])
    P[order] = np.arange(len(alpha))
    stacked = vstack([B0[np.flatnonzero(fixed_mask)], Bf]).tocsr()
    return stacked[P], len(free)


def bind_closest(source_vertices, source_faces, target_vertices, alignment=None, axial_weight=1.0,
                 k=8, target_faces=None, far=None) -> Binding:
    """Bind every target vertex to the exact closest point of the triangulated source surface.

    Parameters
    ----------
    source_vertices : (Vs, 3), source_faces : (nF, 3)   the PDE surface mesh at rest
    target_vertices : (Vt, 3)   the target mesh at rest (target coordinates)
    alignment : Alignment, optional   target -> source coordinates (default identity)
    axial_weight : float
        Distances along the source's Z axis (the body axis in the model frame)
        count ``axial_weight`` times (1 = plain Euclidean closest point). A
        closest-point map jumps where a vertex is about equidistant from two
        parts of the surface; on a fish whose fins or tail the fit does not
        follow exactly, such jumps run *along* the body and tear the mesh under
        a travelling wave. Weighting the axial distance binds each vertex to
        the surface near its own cross-section instead; fish transfers use
        :data:`FISH_AXIAL_WEIGHT`.
    k : int
        Nearest cover samples whose triangles are tested per query (see
        :meth:`TriangleLocator.query`; 8 keeps a 100k-vertex bind under a
        second, within 1e-3 L of the certified answer on Blub).
    target_faces : (nFt, 3), optional, and far : (f0, f1), optional
        With both, vertices farther than f0·h from the surface (h: the
        source's median edge) are bound by :func:`harmonic_far_rows` instead
        (smoothly from f0·h to f1·h): a harmonic blend of their neighbours'
        bindings. Fish transfers use :data:`FISH_FAR`. Default: off, every
        vertex keeps its exact closest point.

    Returns
    -------
    Binding with k = 3: the corners of the closest triangle and their
    barycentric weights; ``distance`` is the Euclidean distance from each
    aligned target vertex to its bound point.
    """
    src, tgt, al, tq = _prepare(source_vertices, target_vertices, alignment)
    w = _check_axial(axial_weight)
    faces = np.asarray(source_faces, dtype=np.int64)
    if faces.ndim != 2 or faces.shape[1] != 3 or len(faces) == 0:
        raise PdeanimError(f"source faces must have shape (nF, 3), got {faces.shape}")
    if faces.min() < 0 or faces.max() >= len(src):
        raise PdeanimError("source faces index vertices that do not exist")
    _, _, fi, bary = TriangleLocator(_axial(src, w), faces).query(_axial(tq, w), k=k)
    idx = faces[fi]
    bound = np.einsum("nk,nkd->nd", bary, src[idx])
    d = np.linalg.norm(bound - tq, axis=1)
    b = Binding("closest", idx, bary, tgt, src, al, d, {"axial_weight": w, "far_vertices": 0})
    if far is not None and target_faces is not None:
        tf = np.asarray(target_faces, dtype=np.int64)
        if tf.ndim != 2 or tf.shape[1] != 3 or (len(tf) and (tf.min() < 0 or tf.max() >= len(tgt))):
            raise PdeanimError(f"target faces must be (nF, 3) indices into the {len(tgt)} target vertices")
        h = _median_edge(src, faces)
        M, n_free = harmonic_far_rows(b.matrix, d, tq, tf, h, far)
        b._matrix = M
        b.info.update({"far_vertices": int(n_free), "far": list(far), "edge": h})
    return b


def bind(method, source_vertices, source_faces, target_vertices, alignment=None, axial_weight=1.0,
         target_faces=None, far=None) -> Binding:
    """:func:`bind_closest` or :func:`bind_nearest` by name (``far`` applies to 'closest' only)."""
    if method == "closest":
        return bind_closest(source_vertices, source_faces, target_vertices, alignment, axial_weight,
                            target_faces=target_faces, far=far)
    if method == "nearest":
        return bind_nearest(source_vertices, target_vertices, alignment, axial_weight)
    raise PdeanimError(f"unknown transfer method {method!r}; valid methods: {', '.join(METHODS)}")


# ---------------------------------------------------------------- alignment between meshes
def inverse_alignment(al: Alignment) -> Alignment:
    """The inverse similarity (source -> target)."""
    return Alignment(al.rotation.T, -al.scale * (al.origin @ al.rotation.T), 1.0 / al.scale,
                     {"inverse_of": al.info})


def overlaps(source_vertices, target_vertices, alignment=None, tol=0.15) -> bool:
    """True when the (aligned) target's bounding box matches the source's within ``tol`` of its diagonal."""
    s = np.asarray(source_vertices, float)
    t = np.asarray(target_vertices, float)
    if alignment is not None:
        t = alignment.to_model(t)
    diag = np.linalg.norm(np.ptp(s, axis=0))
    return bool(np.linalg.norm(s.min(0) - t.min(0)) < tol * diag and np.linalg.norm(s.max(0) - t.max(0)) < tol * diag)


#: Built-in fish of ``pdeanim swim --species`` (their animations are in the model frame).
FISH_SPECIES = ("eel", "trout", "tropical", "shark", "dolphin")


def source_model_alignment(metadata):
    """The map from an animation's coordinates to the fish model frame, when its metadata fixes it.

    * A pdeanim fish animation in the model frame (``pdeanim swim --species``:
      generator 'pdeanim swim', units 'model', or a built-in species in model
      units or metres): the frame is known — snout at the origin, body along
      −Z, dorsal +Y, lateral X — and the body is ``metadata['scale']`` long
      (1 model unit, or the metres of ``--length``). Returns a pure scaling
      with ``info['mode'] = 'model frame'``.
    * An animation of a user's mesh (``pdeanim swim --mesh``: frames in the
      mesh's own coordinates) with the fit's alignment recorded: that alignment
      (mesh -> model frame), ``info['mode'] = 'recorded fit'``.
    * Anything else (humans, foreign files, no metadata): None.

    Parameters
    ----------
    metadata : dict

    Returns
    -------
    Alignment (animation coordinates -> model frame, L = 1) or None
    """
    m = metadata if isinstance(metadata, dict) else {}
    gen = str(m.get("generator", ""))
    units = str(m.get("units", ""))
    params = m.get("parameters") if isinstance(m.get("parameters"), dict) else {}
    species = params.get("species")
    if gen.startswith("pdeanim swim --mesh") or units.startswith("mesh"):
        rec = m.get("alignment")
        if isinstance(rec, dict) and "rotation" in rec:
            try:
                al = Alignment.from_dict(rec)
            except PdeanimError:
                return None
            try:
                k = float(m.get("scale", 1.0))  # swim --mesh --length scales the frames, not the record
            except (TypeError, ValueError):
                return None
            if np.allclose(al.rotation @ al.rotation.T, np.eye(3), atol=1e-6) and al.scale > 0 and k > 0:
                return Alignment(al.rotation, al.origin * k, al.scale / k, {"mode": "recorded fit", "fit": al.info})
        return None
    builtin = species in FISH_SPECIES
    model = units == "model" and (builtin or gen == "pdeanim swim" or not gen)
    metres = units == "m" and builtin and m.get("body_length_m") is not None
    if not (model or metres or (builtin and gen == "pdeanim swim" and not units)):
        return None
    try:
        L = float(m.get("scale", m.get("body_length_m", 1.0) if metres else 1.0))
    except (TypeError, ValueError):
        return None
    if not (np.isfinite(L) and L > 0):
        return None
    return Alignment(np.eye(3), np.zeros(3), 1.0 / L,
                     {"mode": "model frame", "length": L, "species": species, "units": units or "model"})


def _plausible_model_frame(source_vertices, source_alignment) -> bool:
    """Whether a rest pose mapped by ``source_alignment`` looks like a fish in the model frame.

    Guards metadata that claims the model frame for geometry that is not in it:
    the body must run along Z over about [−1, 0] and be longest along Z.
    """
    q = source_alignment.to_model(np.asarray(source_vertices, float))
    lo, hi = q.min(0), q.max(0)
    ext = hi - lo
    return bool(0.8 < ext[2] < 1.25 and lo[2] > -1.25 and hi[2] < 0.25 and ext[2] > 1.5 * max(ext[0], ext[1]))


def mesh_model_alignment(vertices, faces, flip=None) -> Alignment:
    """A mesh's alignment to the fish model frame, exactly as ``pdeanim fit`` makes it.

    The mesh is welded, its largest connected part (the body) is put in the
    frame of :func:`pdeanim.extract.sections.compute_alignment`: principal
    axes snapped to file axes, head at the thicker end, dorsal by the second
    principal axis (file +Y, or +Z for a Y-long body, when the cross-section
    is round), snout level at z = 0, length 1.

    Parameters
    ----------
    vertices : (V, 3), faces : (nF, 3)
    flip : bool, optional   see :func:`compute_alignment`

    Returns
    -------
    Alignment (mesh coordinates -> model frame)
    """
    from .extract.load import weld
    from .extract.sections import compute_alignment

    W = weld(np.asarray(vertices, float), np.asarray(faces, dtype=np.int64))
    bf = W.faces[W.face_part == 0]
    used = np.unique(bf)
    remap = np.full(len(W.vertices), -1)
    remap[used] = np.arange(len(used))
    return compute_alignment(W.vertices[used], remap[bf], flip=flip)


def auto_alignment(source_vertices, source_faces, target_vertices, target_faces, flip=None, candidates=(),
                   source_alignment=None):
    """An alignment taking the target mesh onto the source's rest surface.

    The first of ``candidates`` (e.g. an alignment recorded by ``pdeanim
    fit``) under which the two meshes overlap (:func:`overlaps`) is used.
    Then:

    * when ``source_alignment`` says the source is a fish in the model frame
      (``info['mode'] == 'model frame'``, see :func:`source_model_alignment`),
      only the target is aligned, by :func:`mesh_model_alignment` (what
      ``pdeanim fit`` does), and scaled to the source's body length. The source
      is never put through principal axes: a swimming fish's frame 0 is bent
      and its cross-section may be wider than high, so its second principal
      axis can be the lateral X and would be taken for dorsal;
    * otherwise the identity, if the meshes already overlap;
    * otherwise both are put in the model frame (the source by
      ``source_alignment`` when given, e.g. the fit recorded by ``pdeanim swim
      --mesh``, else by principal axes) and composed.

    Parameters
    ----------
    source_vertices : (Vs, 3), source_faces : (nF, 3)
        The source at rest (its straight rest pose when there is one).
    target_vertices : (Vt, 3), target_faces : (nFt, 3)
    flip : bool, optional
        The target's head end (see :func:`compute_alignment`); when set, the
        candidates and the identity are not tried.
    candidates : sequence of Alignment or None
    source_alignment : Alignment, optional
        Source coordinates -> model frame, from :func:`source_model_alignment`.

    Returns
    -------
    Alignment (target -> source coordinates), with ``info['mode']``.
    """
    s = np.asarray(source_vertices, float)
    t = np.asarray(target_vertices, float)
    if flip is None:
        for cand in candidates:
            if cand is not None and overlaps(s, t, cand):
                cand.info["mode"] = cand.info.get("mode", "recorded alignment")
                return cand
    model = source_alignment is not None and source_alignment.info.get("mode") == "model frame"
    if model and not _plausible_model_frame(s, source_alignment):
        model = False
        source_alignment = None
    if model:
        a_t = mesh_model_alignment(t, target_faces, flip)
        al = a_t.then(inverse_alignment(source_alignment))
        al.info = {"mode": "model frame (target aligned as pdeanim fit does; source frame known)",
                   "source": source_alignment.info, "target": a_t.info}
        return al
    if flip is None and overlaps(s, t):
        al = Alignment.identity()
        al.info["mode"] = "identity (meshes already overlap)"
        return al
    if source_alignment is not None:
        a_s = source_alignment
        mode = "recorded source fit + target principal axes"
    else:
        a_s = mesh_model_alignment(s, source_faces, None)
        mode = "principal axes"
    a_t = mesh_model_alignment(t, target_faces, flip)
    al = a_t.then(inverse_alignment(a_s))
    al.info = {"mode": mode, "source": a_s.info, "target": a_t.info}
    return al


def transfer_animation(animation, target_vertices, target_faces, method="closest", alignment=None,
                       axial_weight=1.0, far=None, rest=None, relative_to="frame0", binding=None, name=None):
    """Carry ``animation`` (a PDE surface moving) onto a target mesh.

    Parameters
    ----------
    animation : pdeanim.animation.Animation
        Source frames (F, Vs, 3); frame 0 is the rest pose the binding is made on.
    target_vertices : (Vt, 3), target_faces : (nFt, 3)
        The target mesh at rest, in its own coordinates; kept as given.
    method : 'closest' (default) or 'nearest'
    alignment : Alignment or 'auto', optional
        Target coordinates -> animation coordinates. None = identity; 'auto'
        = :func:`auto_alignment` on the rest pose, with the source's frame from
        its metadata (:func:`source_model_alignment`): an animation of a
        built-in species is known to be in the model frame, so only the target
        is aligned.
    axial_weight : float
        Weight of distances along the animation's Z axis when binding (1 =
        Euclidean; :data:`FISH_AXIAL_WEIGHT` for fish in the model frame).
    far : (f0, f1), optional
        Harmonic binding of vertices standing off the surface (closest only;
        :data:`FISH_FAR` for fish; default off).
    rest : (Vs, 3), optional
        The source's rest (bind) pose when frame 0 is not it (a swimming
        cycle's frame 0 is already bent): the binding is made on ``rest``,
        which matches the straight target, while displacements are still
        taken from frame 0 so that frame 0 of the result is the target exactly.
        Default: frame 0.
    relative_to : 'frame0' or 'rest'
        Which source pose the target mesh stands for. 'frame0' (default):
        displacements from frame 0, so frame 0 of the result is the target
        bit for bit. 'rest': displacements from ``rest``, the physically
        faithful choice when frame 0 is not the rest pose (the target then
        moves exactly as the source moves away from its rest shape, and frame
        0 is the target plus the source's frame-0 offset).
    binding : Binding, optional
        Reuse a binding made earlier (then method/alignment are ignored).

    Returns
    -------
    Animation
        Frames (F, Vt, 3) in the target's coordinates, frame 0 equal to
        ``target_vertices``; the target's faces; the source's fps; the spine
        mapped into target coordinates; metadata with a ``transfer`` record.
    """
    from .animation import Animation

    tv = np.asarray(target_vertices, dtype=float)
    tf = np.asarray(target_faces, dtype=np.int64)
    if binding is None:
        if isinstance(alignment, str) and alignment != "auto":
            raise PdeanimError(f"unknown alignment {alignment!r}; use 'auto', None or an Alignment")
        bind_pose = animation.frames[0] if rest is None else np.asarray(rest, dtype=float)
        if bind_pose.shape != animation.frames[0].shape:
            raise PdeanimError(f"rest pose must have shape {animation.frames[0].shape}, got {bind_pose.shape}")
        if isinstance(alignment, str):
            alignment = auto_alignment(bind_pose, animation.faces, tv, tf,
                                       source_alignment=source_model_alignment(animation.metadata))
        binding = bind(method, bind_pose, animation.faces, tv, alignment, axial_weight,
                       target_faces=tf, far=far)
    if relative_to not in ("frame0", "rest"):
        raise PdeanimError(f"relative_to={relative_to!r} is unknown; valid values: frame0, rest")
    frames = binding.apply(animation.frames,
                           reference=animation.frames[0] if relative_to == "frame0" else binding.source_rest)
    spine = None
    if animation.spine is not None:
        spine = binding.alignment.to_mesh(animation.spine) if binding.alignment.info.get("axis_source") != "identity" \
            else animation.spine.copy()
    meta = dict(animation.metadata)
    d = binding.distance
    meta["transfer"] = {
        "method": binding.method,
        "source_vertices": int(len(binding.source_rest)),
        "target_vertices": int(len(tv)),
        "bind_distance_source_units": {"mean": float(d.mean()), "max": float(d.max())},
        "axial_weight": binding.info.get("axial_weight", 1.0),
        "relative_to": relative_to,
        "far_vertices": binding.info.get("far_vertices", 0),
        "alignment": binding.alignment.to_dict(),
    }
    return Animation(frames, tf.copy(), animation.fps, spine, meta, name or animation.name)


def transfer_to_fit(animation, fit, method="closest", axial_weight=FISH_AXIAL_WEIGHT, far=FISH_FAR, rest=None,
                    relative_to="frame0", name=None):
    """Carry an animation of a fitted PDE body back onto the mesh it was fitted to.

    Parameters
    ----------
    animation : Animation
        Frames of the PDE surface in the model frame of ``fit`` (what animating
        ``fit.curve_set.body()`` gives), frame 0 at rest.
    fit : pdeanim.extract.fit.FitResult
    method : 'closest' or 'nearest'
    axial_weight : float
        See :func:`bind_closest` (default :data:`FISH_AXIAL_WEIGHT`).
    far : (f0, f1) or None
        See :func:`bind_closest` (default :data:`FISH_FAR`).
    rest : (Vs, 3), optional
        The straight rest pose of the PDE surface when frame 0 is bent (see
        :func:`transfer_animation`).

    Returns
    -------
    Animation of the user's mesh in its own coordinates and units: the file's
    vertices in file order, its faces, frame 0 equal to the mesh.
    """
    return transfer_animation(animation, fit.mesh.vertices, fit.mesh.faces, method=method,
                              alignment=fit.alignment, axial_weight=axial_weight, far=far, rest=rest,
                              relative_to=relative_to, name=name)
