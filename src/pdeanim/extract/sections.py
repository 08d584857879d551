"""Alignment, slicing and cross-section loops: the geometric half of the fit.

The pipeline, in the model frame of ``docs/conventions.md`` (snout at the
origin, body along −Z to the tail at z = −L, dorsal +Y, lateral X):

1. :func:`compute_alignment` — principal axes of the area-weighted surface,
   snapped to the file's own axes when they are close (most files are already
   axis-aligned, and a snapped frame keeps left/right and up/down as modelled);
   the head is the end where the thickness is concentrated (fish carry their
   volume forward and taper into a thin tail).
2. :func:`station_parameters` — where to cut: s = −z/L in [0, 1], denser where
   the cross-section changes fast (equidistribution of the profile's slope).
3. :func:`plane_loops` — the closed loops of the mesh in the plane z = c,
   built from the crossing edges so that holes, extra shells and non-manifold
   edges cost at most a loop, never the section.
4. :func:`resample_loop` — the main loop resampled to K points with the start
   point on the lateral (+X) ray from the loop centre and a counter-clockwise
   turn seen from the head (v = 0 at +X, v = π/2 at +Y), so consecutive
   sections correspond point to point and the surface does not twist.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import PdeanimError

_AXES = {"x": 0, "y": 1, "z": 2}


@dataclass
class Alignment:
    """A similarity transform from mesh coordinates to the model frame.

    ``q = scale * (p - origin) @ rotation.T`` maps a mesh point p to model
    coordinates q. The rows of ``rotation`` are the model's X (lateral),
    Y (dorsal) and Z (front, tail to head) axes written in mesh coordinates.

    Attributes
    ----------
    rotation : (3, 3) float   orthonormal, det +1
    origin : (3,) float       mesh point that becomes the model origin (the snout)
    scale : float             model units per mesh unit (1 / body length for fish)
    info : dict               how it was chosen (axis source, head end, eigenvalues)
    """

    rotation: np.ndarray
    origin: np.ndarray
    scale: float = 1.0
    info: dict = field(default_factory=dict)

    def __post_init__(self):
        self.rotation = np.asarray(self.rotation, dtype=float).reshape(3, 3)
        self.origin = np.asarray(self.origin, dtype=float).reshape(3)
        self.scale = float(self.scale)

    @classmethod
    def identity(cls) -> "Alignment":
        return cls(np.eye(3), np.zeros(3), 1.0, {"axis_source": "identity"})

    def to_model(self, points) -> np.ndarray:
        """Mesh coordinates (..., 3) -> model coordinates (..., 3)."""
        return self.scale * (np.asarray(points, dtype=float) - self.origin) @ self.rotation.T

    def to_mesh(self, points) -> np.ndarray:
        """Model coordinates (..., 3) -> mesh coordinates (..., 3)."""
        return (np.asarray(points, dtype=float) / self.scale) @ self.rotation + self.origin

    def vectors_to_mesh(self, vectors) -> np.ndarray:
        """Displacements (..., 3) in model units -> mesh units (no translation)."""
        return (np.asarray(vectors, dtype=float) / self.scale) @ self.rotation

    def then(self, other: "Alignment") -> "Alignment":
        """The composition: apply ``self`` first, then ``other``."""
        R = other.rotation @ self.rotation
        s = self.scale * other.scale
        # q2 = s2 (s1 (p - o1) R1^T - o2) R2^T = s (p - o) R^T with o = o1 + o2 R1 / s1
        o = self.origin + (other.origin @ self.rotation) / self.scale
        return Alignment(R, o, s, {"composed": [self.info, other.info]})

    def to_dict(self) -> dict:
        return {"rotation": self.rotation.tolist(), "origin": self.origin.tolist(),
                "scale": self.scale, "info": self.info}

    @classmethod
    def from_dict(cls, d) -> "Alignment":
        try:
            return cls(d["rotation"], d["origin"], d.get("scale", 1.0), d.get("info", {}))
        except (KeyError, TypeError, ValueError) as exc:
            raise PdeanimError(f"alignment record is malformed ({exc}); it needs rotation (3x3), origin (3), scale") from None


def parse_direction(text, name="--axis") -> np.ndarray:
    """'x', '-y', 'z' or 'a,b,c' -> unit (3,) vector in mesh coordinates."""
    if text is None:
        return None
    if isinstance(text, (list, tuple, np.ndarray)):
        d = np.asarray(text, dtype=float)
    else:
        t = str(text).strip().lower()
        sign = -1.0 if t.startswith("-") else 1.0
        core = t.lstrip("+-")
        if core in _AXES:
            d = np.zeros(3)
            d[_AXES[core]] = sign
        else:
            try:
                d = np.array([float(x) for x in t.split(",")])
            except ValueError:
                d = np.zeros(0)
    if d.shape != (3,) or not np.all(np.isfinite(d)) or np.linalg.norm(d) == 0:
        raise PdeanimError(f"{name}: expected x, y, z (optionally signed, e.g. -z) or three numbers 'a,b,c', got {text!r}")
    return d / np.linalg.norm(d)


def surface_samples(vertices, faces):
    """Face centroids (nF, 3) and areas (nF,) — an area-weighted sampling of the surface."""
    tri = vertices[faces]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    return tri.mean(axis=1), area


def _snap(d, tol_deg=20.0):
    """Snap a unit vector to the nearest signed coordinate axis when within tol."""
    k = int(np.argmax(np.abs(d)))
    if np.abs(d[k]) >= np.cos(np.radians(tol_deg)):
        e = np.zeros(3)
        e[k] = np.sign(d[k])
        return e, True
    return d, False


def compute_alignment(vertices, faces, axis=None, up=None, flip=None, normalize=True) -> Alignment:
    """Find the body frame of a mesh: axis, up, head end, snout and length.

    Parameters
    ----------
    vertices : (V, 3) float, faces : (nF, 3) int
        The body (pass the largest connected part for multi-part meshes).
    axis : str or (3,) array, optional
        The body axis in mesh coordinates (``'z'``, ``'-x'``, ``'0,0,1'``);
        default: the principal axis of largest extent. Only the line matters;
        the head end is still found from the thickness unless ``flip`` is set.
    up : str or (3,) array, optional
        The dorsal direction (projected perpendicular to the axis); default:
        the second principal axis, or the file's +Y (+Z when the axis is Y)
        when the two cross-section axes are too alike to tell apart.
    flip : bool, optional
        None: head at the thicker end (reported in ``info``). True: the head is
        the other end from the automatic choice. False: keep it.
    normalize : bool
        Scale so the body length is 1 model unit (fish convention).

    Returns
    -------
    Alignment
        ``info`` has ``axis_source``, ``up_source``, ``head`` (which mesh end
        was taken as the head), ``length`` in mesh units and the eigenvalues.
    """
    v = np.asarray(vertices, dtype=float)
    f = np.asarray(faces, dtype=np.int64)
    pts, w = surface_samples(v, f)
    if not w.sum() > 0:
        raise PdeanimError("the mesh has zero surface area; nothing to fit")
    c = (pts * w[:, None]).sum(0) / w.sum()
    X = pts - c
    cov = (X * w[:, None]).T @ X / w.sum()
    evals, evecs = np.linalg.eigh(cov)
    evals, evecs = evals[::-1], evecs[:, ::-1].T  # descending, rows
    info = {"eigenvalues": evals.tolist()}
    if axis is None:
        a, snapped = _snap(evecs[0])
        info["axis_source"] = "principal" + (" (snapped to a file axis)" if snapped else "")
    else:
        a = parse_direction(axis, "--axis")
        info["axis_source"] = "user"
    if up is None:
        alike = evals[2] > 0.75 * evals[1]
        if alike:
            k = 2 if abs(a[1]) > 0.7 else 1
            u0 = np.zeros(3)
            u0[k] = 1.0
            info["up_source"] = f"file +{'xyz'[k].upper()} (cross-section axes too alike: {evals[1]:.3g} vs {evals[2]:.3g})"
        else:
            u0, snapped = _snap(evecs[1])
            # point it along the file's own positive direction it is closest to
            k = int(np.argmax(np.abs(u0)))
            u0 = u0 * np.sign(u0[k])
            info["up_source"] = "principal" + (" (snapped)" if snapped else "")
    else:
        u0 = parse_direction(up, "--up")
        info["up_source"] = "user"
    u0 = u0 - a * (u0 @ a)
    if np.linalg.norm(u0) < 1e-6:
        raise PdeanimError("--up is parallel to the body axis; give a direction across the body")
    u0 /= np.linalg.norm(u0)

    # head end by thickness: cross-section size per axial bin, weighted centroid
    t = X @ a
    tv = (v - c) @ a
    lo, hi = float(tv.min()), float(tv.max())
    length = hi - lo
    if not length > 0:
        raise PdeanimError("the mesh has no extent along its axis; nothing to slice")
    nb = 40
    b = np.clip(((t - lo) / length * nb).astype(int), 0, nb - 1)
    lat = np.cross(u0, a)
    thick = np.zeros(nb)
    for coord in (X @ u0, X @ lat):
        mx = np.full(nb, -np.inf)
        mn = np.full(nb, np.inf)
        np.maximum.at(mx, b, coord)
        np.minimum.at(mn, b, coord)
        ext = np.where(np.isfinite(mx) & np.isfinite(mn), mx - mn, 0.0)
        thick = thick + np.log(np.maximum(ext, 1e-12 * length))
    # thickness ~ sqrt(height * width); weight bins by their cross-section area ~ thick^2
    area = np.exp(thick)
    centres = lo + (np.arange(nb) + 0.5) / nb * length
    centroid = float((area * centres).sum() / max(area.sum(), 1e-300))
    mid = 0.5 * (lo + hi)
    head_positive = centroid >= mid
    info["thickness_centroid"] = (centroid - lo) / length  # 0 .. 1 from the negative end
    if flip is None:
        info["head"] = "auto"
    elif flip:
        head_positive = not head_positive
        info["head"] = "flipped by user"
    else:
        info["head"] = "kept by user"
    front = a if head_positive else -a
    info["head_end"] = _fmt_dir(front) + " end"
    ez = front
    ey = u0
    ex = np.cross(ey, ez)
    R = np.stack([ex, ey, ez])
    # snout: the extreme point towards the front, averaged over a thin cap
    proj = (v - c) @ ez
    tip_cut = proj.max() - 0.005 * length
    snout = v[proj >= tip_cut].mean(axis=0)
    # put the origin on the snout's axial level and the body's axis line
    origin = c + ez * float(proj.max())
    info["length"] = float(length)
    info["snout_mesh"] = snout.tolist()
    scale = 1.0 / length if normalize else 1.0
    return Alignment(R, origin, scale, info)


def _fmt_dir(d):
    k = int(np.argmax(np.abs(d)))
    if abs(d[k]) > 0.999:
        return ("+" if d[k] > 0 else "-") + "XYZ"[k]
    return "(" + ", ".join(f"{x:.3f}" for x in d) + ")"


def axial_profile(points, areas, nbins=200):
    """Cross-section size (height, width) per axial bin of model-frame samples.

    Returns s centres (nbins,), height (nbins,), width (nbins,) for s = −z in [0, 1].
    """
    s = -points[:, 2]
    b = np.clip((s * nbins).astype(int), 0, nbins - 1)
    out = []
    for k in (1, 0):
        mx = np.full(nbins, -np.inf)
        mn = np.full(nbins, np.inf)
        np.maximum.at(mx, b, points[:, k])
        np.minimum.at(mn, b, points[:, k])
        ext = np.where(np.isfinite(mx), mx - mn, np.nan)
        # fill empty bins by interpolation
        good = np.isfinite(ext)
        if good.sum() >= 2:
            ext = np.interp(np.arange(nbins), np.flatnonzero(good), ext[good])
        else:
            ext = np.zeros(nbins)
        out.append(ext)
    return (np.arange(nbins) + 0.5) / nbins, out[0], out[1]


def station_parameters(n, points, areas, adapt=1.0):
    """n stations s_0 = 0 < ... < s_{n-1} = 1 along the body, denser where it changes fast.

    The density is ``1 + adapt * g(s)``, g the smoothed slope of the
    cross-section size normalised to mean 1, equidistributed (the classic
    moving-mesh monitor). ``adapt = 0`` gives uniform stations.
    """
    s, h, w = axial_profile(points, areas)
    size = np.sqrt(np.maximum(h, 0) * np.maximum(w, 0)) + 0.5 * (h + w)
    g = np.abs(np.gradient(size, s))
    k = 5
    g = np.convolve(np.pad(g, k, mode="edge"), np.ones(2 * k + 1) / (2 * k + 1), mode="same")[k:-k]
    g = g / max(g.mean(), 1e-300)
    dens = 1.0 + adapt * np.minimum(g, 6.0)
    F = np.concatenate([[0.0], np.cumsum(dens)])
    F /= F[-1]
    grid = np.linspace(0.0, 1.0, len(F))
    st = np.interp(np.linspace(0.0, 1.0, n), F, grid)
    st[0], st[-1] = 0.0, 1.0
    return st


def plane_loops(vertices, faces, z):
    """Closed loops where the plane z = const cuts a triangle mesh.

    Parameters
    ----------
    vertices : (V, 3) welded, model frame; faces : (nF, 3)
    z : float

    Returns
    -------
    list of (n_i, 3) arrays, each a closed polyline (last point not repeated),
    with a ``closed`` flag per loop: list of (points, closed).
    Open chains (holes in the mesh) are joined end to end when their ends
    are close and then closed.
    """
    d = vertices[:, 2] - z
    d = np.where(d == 0.0, 1e-12, d)
    pos = d > 0
    fp = pos[faces]
    cross = fp.any(1) & ~fp.all(1)
    F = faces[cross]
    if len(F) == 0:
        return []
    ea = np.stack([F[:, 0], F[:, 1], F[:, 2]], 1)
    eb = np.stack([F[:, 1], F[:, 2], F[:, 0]], 1)
    sc = pos[ea] != pos[eb]  # (m, 3), exactly two True per row
    # the two crossing edges of each face, in face order
    idx = np.argsort(~sc, axis=1, kind="stable")[:, :2]
    rows = np.arange(len(F))[:, None]
    a = ea[rows, idx]
    b = eb[rows, idx]
    lo = np.minimum(a, b)
    hi = np.maximum(a, b)
    nv = len(vertices)
    keys = lo * nv + hi
    ukeys, inv = np.unique(keys.reshape(-1), return_inverse=True)
    inv = inv.reshape(-1, 2)
    ulo, uhi = ukeys // nv, ukeys % nv
    t = d[ulo] / (d[ulo] - d[uhi])
    P = vertices[ulo] + (vertices[uhi] - vertices[ulo]) * t[:, None]
    # adjacency: node -> list of segment ids
    nn = len(ukeys)
    seg_a, seg_b = inv[:, 0], inv[:, 1]
    order = np.argsort(np.concatenate([seg_a, seg_b]), kind="stable")
    ends = np.concatenate([seg_a, seg_b])[order]
    segs = np.concatenate([np.arange(len(F)), np.arange(len(F))])[order]
    start = np.searchsorted(ends, np.arange(nn + 1))
    used = np.zeros(len(F), bool)
    deg = np.diff(start)
    chains = []

    def other(sg, node):
        return seg_b[sg] if seg_a[sg] == node else seg_a[sg]

    def walk(node):
        path = [node]
        while True:
            nxt = None
            for k in range(start[node], start[node + 1]):
                sg = segs[k]
                if not used[sg]:
                    nxt = sg
                    break
            if nxt is None:
                return path
            used[nxt] = True
            node = other(nxt, node)
            path.append(node)

    # open chains first (start at odd-degree nodes), then cycles
    for node in list(np.flatnonzero(deg % 2 == 1)) + list(range(nn)):
        if start[node + 1] - start[node] == 0:
            continue
        while any(not used[segs[k]] for k in range(start[node], start[node + 1])):
            path = walk(node)
            if len(path) > 1:
                chains.append(path)
    loops = []
    opens = []
    for path in chains:
        if path[0] == path[-1] and len(path) > 3:
            loops.append(P[path[:-1]])
        elif len(path) >= 2:
            opens.append(P[path])
    if opens:
        loops.extend(_join_open_chains(opens))
    return loops


def _join_open_chains(opens, rel_tol=0.1):
    """Greedily join open polylines end to end; close each result."""
    allp = np.concatenate(opens)
    tol = rel_tol * float(np.linalg.norm(np.ptp(allp[:, :2], axis=0)) or 1.0)
    chains = [c for c in opens]
    out = []
    while chains:
        cur = chains.pop(0)
        changed = True
        while changed and chains:
            changed = False
            best = None
            for i, c in enumerate(chains):
                for rev_c in (False, True):
                    cc = c[::-1] if rev_c else c
                    dist = np.linalg.norm(cur[-1] - cc[0])
                    if best is None or dist < best[0]:
                        best = (dist, i, cc)
            if best is not None and best[0] < tol:
                cur = np.concatenate([cur, best[2]])
                chains.pop(best[1])
                changed = True
        if len(cur) >= 3:
            out.append(cur)
    return out


def loop_area(loop) -> float:
    """Signed area in the (x, y) plane (shoelace); positive = counter-clockwise."""
    x, y = loop[:, 0], loop[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def loop_centroid(loop) -> np.ndarray:
    """Area centroid (x, y) of a closed polygon (falls back to the mean)."""
    x, y = loop[:, 0], loop[:, 1]
    cr = x * np.roll(y, -1) - np.roll(x, -1) * y
    A = 0.5 * cr.sum()
    if abs(A) < 1e-300:
        return loop[:, :2].mean(0)
    cx = ((x + np.roll(x, -1)) * cr).sum() / (6 * A)
    cy = ((y + np.roll(y, -1)) * cr).sum() / (6 * A)
    return np.array([cx, cy])


def main_loop(loops):
    """The loop of largest |area|, oriented counter-clockwise in (x, y); None if none."""
    if not loops:
        return None
    areas = [abs(loop_area(lp)) for lp in loops]
    lp = loops[int(np.argmax(areas))]
    if loop_area(lp) < 0:
        lp = lp[::-1]
    return lp


def point_in_polygon(pt, poly) -> bool:
    """Even-odd test of a 2-D point against a closed polygon (n, >=2)."""
    x, y = pt
    xs, ys = poly[:, 0], poly[:, 1]
    xn, yn = np.roll(xs, -1), np.roll(ys, -1)
    with np.errstate(divide="ignore", invalid="ignore"):
        cross = ((ys > y) != (yn > y)) & (x < (xn - xs) * (y - ys) / (yn - ys) + xs)
    return bool(cross.sum() % 2)


def merge_fin_loops(loops, min_area=0.001, max_gap=1.5):
    """The main loop with nearby outer loops spliced in ("keyhole" joins).

    A plane across a fish often cuts a fin apart from the body (a pectoral fin
    swept back, a dorsal fin leaning over): the fin shows as a separate loop
    beside the body's. To capture such fins inside the sections, every loop
    outside the main one whose area is at least ``min_area`` of the main
    loop's and whose gap to it is at most ``max_gap`` times the main loop's
    mean radius is joined to it through its closest pair of points: the result
    runs out along the gap, round the fin and back. Loops inside the main
    loop (inner shells such as eyes or a mouth) are ignored.

    Returns
    -------
    (n, 3) counter-clockwise loop, and the number of loops merged.
    """
    main = main_loop(loops)
    if main is None:
        return None, 0
    A0 = abs(loop_area(main))
    c0 = loop_centroid(main)
    r0 = float(np.mean(np.linalg.norm(main[:, :2] - c0, axis=1)))
    others = []
    for lp in loops:
        if lp is main or len(lp) < 3:
            continue
        a = loop_area(lp)
        if abs(a) < min_area * A0:
            continue
        if a < 0:
            lp = lp[::-1]
        if point_in_polygon(loop_centroid(lp), main[:, :2]):
            continue
        others.append(lp)
    merged = 0
    cur = main
    # nearest first, so each fin attaches where it is closest to the growing outline
    while others:
        best = None
        for k, lp in enumerate(others):
            d = np.linalg.norm(cur[:, None, :2] - lp[None, :, :2], axis=2)
            i, j = np.unravel_index(int(np.argmin(d)), d.shape)
            if best is None or d[i, j] < best[0]:
                best = (float(d[i, j]), k, i, j)
        gap, k, i, j = best
        if gap > max_gap * r0:
            break
        lp = others.pop(k)
        cur = np.concatenate([cur[:i + 1], np.roll(lp, -j, axis=0), lp[j:j + 1], cur[i:]])
        merged += 1
    return cur, merged


def resample_loop(loop, K, centre=None, angle_weight=0.5):
    """Resample a closed CCW loop to K points starting on the +X ray from ``centre``.

    Parameters
    ----------
    loop : (n, 3) closed polyline (last point not repeated), counter-clockwise in (x, y)
    K : int
    centre : (2,) float, optional
        Reference point for the start ray and the angle (default: area centroid).
    angle_weight : float in [0, 1]
        The sample parameter is ``(1 - w) * arc-length fraction + w * angle
        fraction`` around ``centre``: arc length follows thin fins, the angle
        keeps v aligned between sections of different shape (no twist).

    Returns
    -------
    (K, 3) points at v_j = 2πj/K.
    """
    loop = np.asarray(loop, dtype=float)
    c = loop_centroid(loop) if centre is None else np.asarray(centre, float)
    rel = loop[:, :2] - c
    ang = np.arctan2(rel[:, 1], rel[:, 0])
    # start: where the loop crosses the +X ray upwards
    nxt = np.roll(np.arange(len(loop)), -1)
    y0, y1 = rel[:, 1], rel[nxt, 1]
    crosses = (y0 <= 0) & (y1 > 0)
    if crosses.any():
        tt = -y0 / np.where(y1 - y0 == 0, 1, y1 - y0)
        xx = rel[:, 0] + tt * (rel[nxt, 0] - rel[:, 0])
        cand = np.flatnonzero(crosses & (xx > 0))
        if len(cand) == 0:
            cand = np.flatnonzero(crosses)
            i0 = cand[np.argmax(xx[cand])]
        else:
            # the innermost crossing: on the body even where a fin lies across the ray
            i0 = cand[np.argmin(xx[cand])]
        t0 = tt[i0]
    else:  # degenerate loop: start at the point of largest x
        i0 = int(np.argmax(rel[:, 0]))
        t0 = 0.0
    # rotate so the loop starts at segment i0, insert the exact start point
    p_start = loop[i0] + t0 * (loop[nxt[i0]] - loop[i0])
    pts = np.concatenate([[p_start], np.roll(loop, -(i0 + 1), axis=0), [p_start]])
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    total = arc[-1]
    if not total > 0:
        return np.repeat(pts[:1], K, axis=0)
    arc /= total
    if angle_weight > 0:
        a = np.arctan2(pts[:, 1] - c[1], pts[:, 0] - c[0])
        da = np.diff(a)
        da = (da + np.pi) % (2 * np.pi) - np.pi
        ua = np.concatenate([[0.0], np.cumsum(da)])
        if ua[-1] > 1e-9:
            ua = np.maximum.accumulate(np.clip(ua, 0, None)) / max(ua[-1], 1e-300)
            ua = np.minimum(ua, 1.0)
            param = (1 - angle_weight) * arc + angle_weight * ua
        else:
            param = arc
    else:
        param = arc
    param = np.maximum.accumulate(param)
    # tiny strictly increasing guard for np.interp
    param = param + np.arange(len(param)) * 1e-15
    param /= param[-1]
    targets = np.arange(K) / K
    out = np.empty((K, 3))
    for k in range(3):
        out[:, k] = np.interp(targets, param, pts[:, k])
    return out
