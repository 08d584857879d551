"""Fit a PDE representation (a chain of 3p + 1 boundary curves) to a mesh.

How the curves are made (see :mod:`pdeanim.extract.sections` for the geometry):

* the mesh is welded (a copy) and split into connected parts; the **body** is
  the part of largest surface area, the rest (eyes, separate fins, helper
  shells) take no part in the fit but are carried along by the transfer;
* the body is aligned to the model frame (snout at the origin, body along −Z,
  dorsal +Y, length 1) and cut at n = 3p + 1 stations, denser where the
  cross-section changes fast; the first and last stations are the snout and
  tail tips, collapsed to a point;
* each cut's main loop (largest area) is resampled to K points starting on
  the lateral +X ray and turning towards +Y, so corresponding points line up
  from one section to the next;
* the chain: curves 3k are the sections themselves (the surface passes
  through them); curves 3k±1 are Hermite control curves ``P ± T/3`` whose
  tangents T are fitted by least squares so that the C1 piecewise-cubic loft
  passes as close as possible to the intermediate sections (see
  :func:`chain_from_sections`); with the order-4 rule ``X_u = 3 (P1 − P0)``
  the PDE surface takes those tangents at every joint. The least squares
  carries small second-difference penalties on the curves along the chain
  and on the control offsets along v (``smooth_chain``, ``smooth_v``): the
  plain solve makes the control curves zig-zag after every fin splice in
  the intermediate sections, and the surface ripples along the body.

Fins are **captured inside the sections**: a fin joined to the body surface
is part of the body's cross-section loops (the loop runs up one side of the
fin and down the other), and where a cut separates a swept-back fin from the
body its loop is spliced into the body's (:func:`merge_fin_loops`). Fins that
are separate shells are not fitted but follow the body in a transfer. The fit
report gives the error at fin vertices and on the rest of the body separately
(``report['errors']['regions']``); ``fins='drop'`` measures the alternative
(docs/fit-and-transfer.md has both on Blub).
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import PdeanimError
from .load import LoadedMesh, edge_manifold_stats, load_mesh, validate_mesh, weld
from .sections import (Alignment, compute_alignment, main_loop, merge_fin_loops, plane_loops, resample_loop,
                       station_parameters, surface_samples)

FIN_MODES = ("sections", "drop")

DEFAULT_PATCHES = 8
DEFAULT_K = 40
DEFAULT_SMOOTHING = 0.5
DEFAULT_SMOOTH_CHAIN = 0.004
DEFAULT_SMOOTH_V = 0.01


@dataclass
class FitResult:
    """What :func:`fit_mesh` returns.

    Attributes
    ----------
    curve_set : pdeanim.io.curves.CurveSet
        The chain (C = 3p + 1, K, 3) in model units (L = 1), ready for
        ``curve_set.body()`` and ``save_curves``.
    curves : (C, K, 3) float   the same curves as an array
    alignment : Alignment      mesh -> model frame (``alignment.to_mesh`` goes back)
    stations : (C,) float      s = −z/L of every curve's plane (0 snout, 1 tail)
    report : dict              fit errors and what was done (JSON-serialisable)
    mesh : LoadedMesh          the input as loaded (file order)
    body_vertices : (V,) bool  which input vertices belong to the fitted body part
    """

    curve_set: object
    curves: np.ndarray
    alignment: Alignment
    stations: np.ndarray
    report: dict
    mesh: LoadedMesh
    body_vertices: np.ndarray
    options: dict = field(default_factory=dict)

    def surface_mesh(self, grid=(41, 41)):
        """(vertices (V, 3), faces (nF, 3)) of the fitted PDE surface in model units."""
        return pde_surface(self.curves, self.options.get("smoothing", DEFAULT_SMOOTHING), grid=grid,
                           modes=self.options.get("modes"))

    def model_vertices(self) -> np.ndarray:
        """The input mesh's vertices (V, 3) in the model frame (file order)."""
        return self.alignment.to_model(self.mesh.vertices)


def _progress(msg, enabled):
    if enabled:
        print(msg, file=sys.stderr, flush=True)


def _as_mesh(mesh_or_path) -> LoadedMesh:
    if isinstance(mesh_or_path, LoadedMesh):
        validate_mesh(mesh_or_path.vertices, mesh_or_path.faces, mesh_or_path.path or "mesh")
        return mesh_or_path
    if isinstance(mesh_or_path, tuple) and len(mesh_or_path) == 2:
        v = np.asarray(mesh_or_path[0], dtype=float)
        f = np.asarray(mesh_or_path[1], dtype=np.int64)
        validate_mesh(v, f, "mesh")
        return LoadedMesh(v, f, "", [], len(f))
    if hasattr(mesh_or_path, "vertices") and hasattr(mesh_or_path, "faces"):
        v = np.asarray(mesh_or_path.vertices, dtype=float)
        f = np.asarray(mesh_or_path.faces, dtype=np.int64)
        validate_mesh(v, f, "mesh")
        return LoadedMesh(v, f, "", [], len(f))
    return load_mesh(mesh_or_path)


def check_sections(sections) -> int:
    """Validate a section count: it must be 3p + 1 with p >= 1."""
    if sections is None:
        return 3 * DEFAULT_PATCHES + 1
    try:
        n = int(sections)
    except (TypeError, ValueError):
        raise PdeanimError(f"--sections must be a whole number 3p + 1 (4, 7, 10, ...), got {sections!r}") from None
    if n < 4 or (n - 1) % 3 != 0:
        lo = max(4, 3 * ((n - 1) // 3) + 1)
        raise PdeanimError(f"--sections must be 3p + 1 (4, 7, 10, ..., 25, ...) so that the chain has p "
                           f"order-4 patches; got {n}; try {lo} or {lo + 3}")
    return n


def _second_difference(m, periodic=False):
    """(m, m) periodic or (m − 2, m) open second-difference matrix."""
    if periodic:
        I = np.eye(m)
        return np.roll(I, -1, axis=1) - 2 * I + np.roll(I, 1, axis=1)
    D = np.zeros((max(m - 2, 0), m))
    for i in range(m - 2):
        D[i, i:i + 3] = (1.0, -2.0, 1.0)
    return D


def chain_from_sections(sections, fit="lsq", reg=1e-3, smooth_chain=DEFAULT_SMOOTH_CHAIN,
                        smooth_v=DEFAULT_SMOOTH_V) -> np.ndarray:
    """Hermite control curves of a C1 piecewise cubic through n = 3p + 1 sections.

    Parameters
    ----------
    sections : (n, K, 3) float
        Curves lying on the mesh, in order along the body.
    fit : 'lsq' or 'spline'
        'lsq' (default): the joint curves 3k are sections, and the tangent
        curves T_k at the joints are chosen by least squares so that the
        piecewise cubic Hermite loft passes as close as possible to the two
        intermediate sections of every patch (at u = 1/3 and 2/3), C1 at the
        joints by construction, with the smoothness penalties below.
        'spline': tangents from a not-a-knot cubic spline through all sections
        (smoother, misses short features such as a fin lying between joints).
    reg : float
        Tikhonov weight pulling the tangents towards the spline's (keeps the
        least squares well posed at collapsed ends).
    smooth_chain : float
        Weight (relative to the data term, both in units of length) of the
        squared second difference of the n curves along the chain,
        ``c_{i+1} − 2 c_i + c_{i−1}`` at every point j. Without it the
        tangents chase every wiggle of the intermediate sections (fin
        splices) and the control curves zig-zag, which the PDE surface shows
        as ripples along the body.
    smooth_v : float
        Weight of the squared periodic second difference along v of the
        control offsets T_k / 3 (the control curves may be as detailed as
        the sections they start from, but their offsets from them vary
        smoothly round the loop).

    Returns
    -------
    (n, K, 3) chain: curve 3k = section 3k, curve 3k + 1 = section 3k + T_k / 3,
    curve 3k + 2 = section 3k + 3 − T_{k+1} / 3, so that the order-4 rule
    ``X_u = 3 (P1 − P0)`` gives the PDE surface the tangents T.
    """
    from scipy.interpolate import CubicSpline

    for name, w in (("smooth_chain", smooth_chain), ("smooth_v", smooth_v)):
        if not (np.isfinite(w) and w >= 0):
            raise PdeanimError(f"chain fit: {name} must be a finite weight >= 0 (0 = no penalty, default "
                               f"{DEFAULT_SMOOTH_CHAIN if name == 'smooth_chain' else DEFAULT_SMOOTH_V}), got {w!r}")
    sections = np.asarray(sections, dtype=float)
    n, K, _ = sections.shape
    p = (n - 1) // 3
    idx = np.arange(n, dtype=float)
    # spline slope per station index, times 3 = slope per patch parameter u
    T_spline = 3.0 * CubicSpline(idx, sections, axis=0, bc_type="not-a-knot")(idx[::3], 1)  # (p+1, K, 3)
    if fit == "lsq":
        P = sections[::3]  # (p+1, K, 3) joints
        rows, rhs = [], []
        for k in range(p):
            for j, u in ((1, 1 / 3), (2, 2 / 3)):
                h00 = 2 * u ** 3 - 3 * u ** 2 + 1
                h10 = u ** 3 - 2 * u ** 2 + u
                h01 = -2 * u ** 3 + 3 * u ** 2
                h11 = u ** 3 - u ** 2
                row = np.zeros(p + 1)
                row[k] = h10
                row[k + 1] = h11
                rows.append(row)
                rhs.append(sections[3 * k + j] - h00 * P[k] - h01 * P[k + 1])
        A = np.array(rows)                                  # (2p, p+1)
        Bm = np.array(rhs).reshape(len(rows), -1)           # (2p, K*3)
        # chain curves c = S + E T (per point and coordinate): c_3k = P_k, c_3k+1 = P_k + T_k/3, ...
        S = np.zeros((n, K, 3))
        S[::3] = P
        S[1::3] = P[:-1]
        S[2::3] = P[1:]
        E = np.zeros((n, p + 1))
        E[1::3, :-1] += np.eye(p) / 3.0
        E[2::3, 1:] -= np.eye(p) / 3.0
        Dc = _second_difference(n)
        # normal equations of  |A T − B|² + sc |Dc (S + E T)|² + sv |T Dv^T / 3|² + reg² |T − T_spline|²,
        # T as (p+1, K) per coordinate; the v term couples points, so solve on vec(T) ((p+1) K unknowns)
        DcE = Dc @ E
        Dv = _second_difference(K, periodic=True)
        Ik = np.eye(K)
        M = np.kron(A.T @ A + smooth_chain * DcE.T @ DcE + reg ** 2 * np.eye(p + 1), Ik)
        M += np.kron(np.eye(p + 1), smooth_v / 9.0 * Dv.T @ Dv)
        R = (A.T @ Bm).reshape(p + 1, K, 3) - smooth_chain * np.einsum("ck,cjx->kjx", DcE, np.einsum(
            "ic,cjx->ijx", Dc, S)) + reg ** 2 * T_spline
        T = np.linalg.solve(M, R.reshape((p + 1) * K, 3)).reshape(p + 1, K, 3)
    elif fit == "spline":
        T = T_spline
    else:
        raise PdeanimError(f"chain fit {fit!r} is unknown; use 'lsq' or 'spline'")
    chain = np.empty_like(sections)
    chain[::3] = sections[::3]
    for k in range(p):
        chain[3 * k + 1] = sections[3 * k] + T[k] / 3.0
        chain[3 * k + 2] = sections[3 * k + 3] - T[k + 1] / 3.0
    return chain


def pde_surface(curves, smoothing=DEFAULT_SMOOTHING, grid=(41, 41), modes=None, order=4, scale=3.0):
    """Vertices (V, 3) and faces (nF, 3) of the PDE chain through ``curves`` (C, K, 3).

    Built by :class:`pdeanim.pde.body.PDEBody` and its ``mesh`` (seam and
    collapsed ends welded, outward faces): the same mesh ``pdeanim surface``
    writes for the curve set.
    """
    from ..pde.body import PDEBody

    body = PDEBody.from_curves(np.asarray(curves, dtype=float), order=order, smoothing=smoothing, scale=scale,
                               modes=modes)
    m = body.mesh(grid)
    return np.asarray(m.vertices, dtype=float), np.asarray(m.faces, dtype=np.int64)


def fit_mesh(mesh_or_path, sections=None, K=DEFAULT_K, axis=None, up=None, flip=None,
             smoothing=DEFAULT_SMOOTHING, modes=None, adapt=1.0, angle_weight=0.5,
             fins="sections", chain_fit="lsq", smooth_chain=DEFAULT_SMOOTH_CHAIN, smooth_v=DEFAULT_SMOOTH_V,
             grid=(41, 41), normalize=True, report=True, progress=False) -> FitResult:
    """Fit a chain of PDE patches to a mesh.

    Parameters
    ----------
    mesh_or_path : str, Path, LoadedMesh, trimesh.Trimesh or (vertices, faces)
        OBJ, PLY, STL, GLB/glTF or OFF file, or arrays. Vertex order is kept.
    sections : int, optional
        Number of curves n = 3p + 1 (default 25, p = 8 patches).
    K : int
        Points per curve (default 40, the 41 x 41 grid's unique columns).
    axis, up : str or (3,) array, optional
        Body axis and dorsal direction in mesh coordinates ('z', '-x',
        'a,b,c'); default principal axes. See :func:`compute_alignment`.
    flip : bool, optional
        Override the head end found from the thickness (True: the other end).
    smoothing : float
        PDE smoothing parameter a of the fitted surface (default 0.5; smaller
        values follow the sections more closely between joints).
    modes : int, optional
        Fourier modes (default K // 2 − 1).
    adapt : float
        Section spacing adaptivity (0 = uniform).
    angle_weight : float in [0, 1]
        Loop resampling: 0 = by arc length, 1 = by angle about the centroid.
    fins : 'sections' or 'drop'
        'sections' (default): fin loops that a cut separates from the body
        are spliced into the body's loop (:func:`merge_fin_loops`), so the
        fins are captured inside the sections. 'drop': the main loop only.
    chain_fit : 'lsq' or 'spline'
        How the control curves are chosen (:func:`chain_from_sections`).
    smooth_chain, smooth_v : float
        Smoothness penalties of the 'lsq' control curves along the chain and
        along v (:func:`chain_from_sections`); 0, 0 is the plain least squares.
    grid : (NU, NV)
        PDE grid for the fit report (default 41 x 41 per patch).
    normalize : bool
        Scale to body length 1 (fish convention); False keeps mesh units.
    report : bool
        Measure the fit (mesh <-> surface distances); costs about a second.
    progress : bool
        Print progress lines on stderr.

    Returns
    -------
    FitResult

    Raises
    ------
    PdeanimError
        Unreadable/empty/NaN mesh, a bad section count, or a mesh too small
        or too thin to cut into sections.
    """
    t0 = time.perf_counter()
    n = check_sections(sections)
    K = int(K)
    if fins not in FIN_MODES:
        raise PdeanimError(f"fins={fins!r} is unknown; valid values: {', '.join(FIN_MODES)}")
    if K < 8:
        raise PdeanimError(f"K (points per curve) must be at least 8, got {K}")
    mesh = _as_mesh(mesh_or_path)
    name = mesh.path or "mesh"
    W = weld(mesh.vertices, mesh.faces)
    body_faces = W.faces[W.face_part == 0]
    if len(body_faces) < 8:
        raise PdeanimError(f"{name}: the largest connected part has only {len(body_faces)} triangles; "
                           "a closed body of at least a few dozen triangles is needed to cut sections")
    used = np.unique(body_faces)
    align = compute_alignment(W.vertices[used], _reindex(body_faces, used), axis=axis, up=up, flip=flip,
                              normalize=normalize)
    L = align.info["length"]
    mv = align.to_model(W.vertices)
    pts, areas = surface_samples(mv, body_faces)
    unit = 1.0 if normalize else L
    ext = np.ptp(mv[used], axis=0)
    thin = min(ext[0], ext[1]) / unit
    if thin < 1e-3:
        raise PdeanimError(f"{name}: the body is too thin to slice: its cross-section is {thin:.2g} of its length "
                           "(a flat or line-like mesh); fit needs a closed 3-D body")
    _progress(f"fit: {name}: {mesh.n_vertices} vertices, {len(W.part_area)} parts; body along "
              f"{align.info['head_end']} (head), length {L:.4g}", progress)

    st = station_parameters(n, pts / unit, areas, adapt=adapt)
    secs = np.empty((n, K, 3))
    missing = []
    bv = mv[used] / unit
    # collapsed ends: the mean of the thin cap at each tip
    for end, s_end in ((0, 0.0), (n - 1, 1.0)):
        zz = -bv[:, 2]
        cap = np.abs(zz - s_end) <= 0.005
        tip = bv[cap].mean(0) if cap.any() else bv[np.argmin(np.abs(zz - s_end))]
        secs[end] = tip * unit
    centres = []
    n_merged = 0
    for i in range(1, n - 1):
        z = -st[i] * unit
        loops = plane_loops(mv, body_faces, z)
        if fins == "sections":
            loop, m = merge_fin_loops(loops)
            n_merged += m
        else:
            loop = main_loop(loops)
        if loop is None or len(loop) < 3:
            missing.append(i)
            continue
        secs[i] = resample_loop(loop, K, angle_weight=angle_weight)
        centres.append(i)
    if len(centres) < max(2, (n - 2) // 2):
        raise PdeanimError(f"{name}: only {len(centres)} of {n - 2} cuts across the body found a closed "
                           "cross-section; the mesh is too small, too thin or too open to slice")
    if missing:
        good = np.array(centres)
        for i in missing:
            # fill a failed cut from its neighbours (linear in station parameter)
            j = np.searchsorted(good, i)
            a, b = good[max(j - 1, 0)], good[min(j, len(good) - 1)]
            w = 0.0 if a == b else (st[i] - st[a]) / (st[b] - st[a])
            secs[i] = (1 - w) * secs[a] + w * secs[b]
    chain = chain_from_sections(secs, fit=chain_fit, smooth_chain=smooth_chain, smooth_v=smooth_v)
    curve_set = make_curve_set(chain, smoothing, modes, units="model" if normalize else "mesh")
    _progress(f"fit: {n} sections x {K} points ({len(missing)} filled) in {time.perf_counter() - t0:.2f} s", progress)

    body_mask = np.zeros(mesh.n_vertices, bool)
    body_mask[W.part[W.index] == 0] = True
    opts = {"sections": n, "K": K, "fins": fins, "smoothing": smoothing, "modes": modes, "adapt": adapt,
            "angle_weight": angle_weight, "chain_fit": chain_fit,
            "smooth_chain": smooth_chain, "smooth_v": smooth_v, "grid": list(grid), "normalize": normalize}
    rep = {
        "mesh": name,
        "vertices": int(mesh.n_vertices),
        "faces": int(len(mesh.faces)),
        "parts": int(len(W.part_area)),
        "body_part_area_fraction": float(W.part_area[0] / W.part_area.sum()),
        "welded_vertices": int(len(W.vertices)),
        "topology": edge_manifold_stats(W.faces),
        "alignment": align.to_dict(),
        "head": align.info["head_end"],
        "length_mesh_units": float(L),
        "length": float(L),
        "stations": st.tolist(),
        "filled_sections": missing,
        "options": opts,
        "fins": ("captured inside the sections: fin loops cut apart from the body are spliced into its loop "
                 f"({n_merged} spliced)" if fins == "sections" else "dropped: main loop only") +
                "; separate shells are not fitted but follow in a transfer",
    }
    res = FitResult(curve_set, chain, align, st, rep, mesh, body_mask, opts)
    if report:
        t1 = time.perf_counter()
        rep["errors"] = fit_errors(res, grid=grid)
        _progress(f"fit: report in {time.perf_counter() - t1:.2f} s: mean {rep['errors']['mesh_to_surface']['mean']:.4f} L, "
                  f"p95 {rep['errors']['mesh_to_surface']['p95']:.4f} L, max {rep['errors']['mesh_to_surface']['max']:.4f} L",
                  progress)
    rep["seconds"] = time.perf_counter() - t0
    _attach_metadata(curve_set, rep)
    return res


def _reindex(faces, used):
    remap = np.full(int(faces.max()) + 1, -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return remap[faces]


def _attach_metadata(curve_set, rep):
    meta = {"source": "pdeanim fit", "fit": {k: rep[k] for k in rep if k not in ("stations",)}}
    meta["fit"]["stations"] = rep["stations"]
    if hasattr(curve_set, "metadata"):
        curve_set.metadata.update(meta)
    elif isinstance(curve_set, dict):
        curve_set.setdefault("metadata", {}).update(meta)


def make_curve_set(curves, smoothing, modes, units="model"):
    """A :class:`pdeanim.io.curves.CurveSet` for an order-4 chain."""
    from ..io.curves import CurveSet

    return CurveSet(curves=np.asarray(curves, dtype=float), order=4, smoothing=float(smoothing), scale=3.0,
                    modes=modes, remainder=True, units=units, children=[], metadata={})


def _stats(d, L):
    d = np.asarray(d, dtype=float) / L
    return {"mean": float(d.mean()), "p95": float(np.percentile(d, 95)), "max": float(d.max()),
            "rms": float(np.sqrt((d ** 2).mean()))}


def fit_errors(res: FitResult, grid=(41, 41)) -> dict:
    """Distances between the input mesh and the fitted PDE surface, relative to L.

    ``mesh_to_surface``: every vertex of the fitted body part to the closest
    point of the triangulated PDE surface. ``surface_to_mesh``: every PDE grid
    vertex to the closest point of the body. ``all_vertices``: every vertex of
    the file (other parts included). ``regions``: the mesh-to-surface error on
    fins (vertices farther than 1.5x the median radius of their section
    from the section centre... approximated by the radial distance from the
    spine exceeding the 90th percentile of its station) and on the rest.
    All in units of body length L.
    """
    from ..transfer import closest_points

    sv, sf = res.surface_mesh(grid)
    mv = res.model_vertices()
    L = 1.0 if res.options.get("normalize", True) else res.alignment.info["length"]
    body = res.body_vertices
    d_all = closest_points(sv, sf, mv)[1]
    W = weld(mv, res.mesh.faces)
    bf = W.faces[W.face_part == 0]
    d_back = closest_points(W.vertices, bf, sv)[1]
    # fins: where the body sticks out far from the spine relative to its station
    from scipy.interpolate import interp1d

    secs = res.curves[np.arange(0, len(res.curves), 3)]
    st = res.stations[np.arange(0, len(res.curves), 3)]
    cen = secs.mean(axis=1)
    rad = np.linalg.norm(secs - cen[:, None], axis=2).mean(axis=1)
    s = np.clip(-mv[:, 2] / L, 0, 1)
    c_at = interp1d(st, cen, axis=0)(s)
    r_at = interp1d(st, rad)(s)
    rv = np.linalg.norm((mv - c_at)[:, :2], axis=1)
    fin = body & (rv > 1.4 * np.maximum(r_at, 1e-9))
    regions = {"fin_vertices": int(fin.sum())}
    if fin.any():
        regions["fins"] = _stats(d_all[fin], L)
    rest = body & ~fin
    if rest.any():
        regions["body_without_fins"] = _stats(d_all[rest], L)
    return {
        "units": "fraction of body length L",
        "mesh_to_surface": _stats(d_all[body], L),
        "surface_to_mesh": _stats(d_back, L),
        "all_vertices": _stats(d_all, L),
        "regions": regions,
        "surface_grid": list(grid),
        "surface_vertices": int(len(sv)),
    }
