"""A small, dependency-free software rasteriser in vectorised numpy.

It draws shaded triangle meshes (several at once, each its own colour) with a
perspective camera, a z-buffer, smooth per-vertex normals and Lambert +
Blinn-Phong lighting, and overlays polylines (a spine, boundary curves) with or
without a depth test. It is the default renderer of previews and figures; it
needs nothing but numpy and gives the same pixels on every machine.

How it stays fast without a compiled kernel
-------------------------------------------
Python loops over triangles are far too slow for 20k triangles, so every step
works on flat arrays:

1. *Coverage.* Each triangle's bounding box is clipped to the pixel centres it
   can cover; all boxes are flattened into one list of candidate pixels
   (``np.repeat`` + a running offset, so no padding is wasted on small
   triangles) and tested against the three edge functions at once.
2. *Visibility.* Each covered sample gets an integer key ``depth << bits | id``;
   ``np.minimum.at`` keeps the nearest per pixel, so the z-buffer also says
   which triangle won.
3. *Deferred shading.* Normals, positions and colours are interpolated
   (perspective-correct) and lit once per visible pixel, not per sample.

Coordinates: right-handed, Y up (``docs/conventions.md``). The camera looks
from ``eye`` to ``target``; in camera space x is right, y up and the camera
looks down -z (OpenGL's convention). Pixel (row i, column j) covers
``[j, j+1) x [i, i+1)`` and is sampled at its centre.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import PdeanimError

__all__ = [
    "Camera",
    "Polyline",
    "look_at",
    "fit_camera",
    "vertex_normals",
    "render",
    "render_vtk",
    "VtkScene",
    "VIEWS",
    "DEFAULT_COLOR",
    "DEFAULT_LIGHTS",
]

VIEWS = ("side", "top", "three_quarter")

#: A light blue-grey that reads well on white.
DEFAULT_COLOR = (0.55, 0.66, 0.82)

#: (direction towards the light in camera space: x right, y up, z to the viewer; intensity)
DEFAULT_LIGHTS = (((-0.45, 0.65, 1.0), 0.80), ((0.7, -0.25, 0.5), 0.25))

# Most candidate samples held at once (memory ~ 100 bytes per sample).
_CHUNK = 1 << 21


# --------------------------------------------------------------------------- helpers


def _rgb(color, name="color") -> np.ndarray:
    """Parse a colour: (r, g, b) floats in [0, 1], ints in [0, 255] or ``"#rrggbb"``."""
    if isinstance(color, str):
        text = color.strip().lstrip("#")
        if len(text) != 6:
            raise PdeanimError(f"{name}: expected '#rrggbb' or an (r, g, b) triple, got {color!r}")
        try:
            return np.array([int(text[i:i + 2], 16) for i in (0, 2, 4)], float) / 255.0
        except ValueError:
            raise PdeanimError(f"{name}: expected '#rrggbb' or an (r, g, b) triple, got {color!r}") from None
    arr = np.asarray(color, dtype=float)
    if arr.shape[-1:] != (3,) or not np.all(np.isfinite(arr)) or arr.min() < 0:
        raise PdeanimError(f"{name}: expected an (r, g, b) triple of numbers >= 0, got {color!r}")
    integer = np.issubdtype(np.asarray(color).dtype, np.integer) or arr.max() > 1.0
    return arr / 255.0 if integer else arr


def _unit(v, name="vector") -> np.ndarray:
    v = np.asarray(v, dtype=float)
    n = np.linalg.norm(v)
    if v.shape != (3,) or not np.isfinite(n) or n < 1e-12:
        raise PdeanimError(f"{name}: expected a non-zero 3-vector, got {v.tolist()}")
    return v / n


def _points(vertices, name) -> np.ndarray:
    v = np.asarray(vertices, dtype=float)
    if v.ndim != 2 or v.shape[1] != 3:
        raise PdeanimError(f"{name}: vertices must have shape (V, 3), got {v.shape}")
    if not np.all(np.isfinite(v)):
        raise PdeanimError(f"{name}: vertices contain NaN or inf")
    return v


def _faces(faces, n_vertices, name) -> np.ndarray:
    f = np.asarray(faces)
    if f.size == 0:
        return np.zeros((0, 3), np.int64)
    if f.ndim != 2 or f.shape[1] != 3 or not np.issubdtype(f.dtype, np.integer):
        raise PdeanimError(f"{name}: faces must be an (nF, 3) integer array, got shape {f.shape} dtype {f.dtype}")
    f = f.astype(np.int64)
    if f.min() < 0 or f.max() >= n_vertices:
        bad = int(np.flatnonzero((f < 0).any(1) | (f >= n_vertices).any(1))[0])
        raise PdeanimError(f"{name}: face {bad} = {f[bad].tolist()} indexes a vertex outside 0..{n_vertices - 1}")
    return f


# --------------------------------------------------------------------------- camera


@dataclass(frozen=True)
class Camera:
    """A perspective camera.

    Parameters
    ----------
    eye, target : (3,) float
        Camera position and the point it looks at (model units).
    up : (3,) float
        Roughly "up" in the image; made orthogonal to the view direction.
    fov : float
        Vertical field of view in degrees.
    """

    eye: tuple
    target: tuple
    up: tuple = (0.0, 1.0, 0.0)
    fov: float = 30.0

    def basis(self) -> np.ndarray:
        """(3, 3) rows = camera right, up and backward (-view direction) in world space."""
        eye, target = np.asarray(self.eye, float), np.asarray(self.target, float)
        back = _unit(eye - target, "camera eye - target")
        right = np.cross(_unit(self.up, "camera up"), back)
        if np.linalg.norm(right) < 1e-9:
            raise PdeanimError("camera: 'up' is parallel to the view direction; choose another up vector")
        right /= np.linalg.norm(right)
        return np.stack([right, np.cross(back, right), back])

    def to_camera(self, points) -> np.ndarray:
        """(..., 3) world points -> camera space (x right, y up, looking down -z)."""
        R = self.basis()
        return (np.asarray(points, float) - np.asarray(self.eye, float)) @ R.T

    def focal(self, height: int) -> float:
        """Focal length in pixels for an image ``height`` pixels tall."""
        return 0.5 * height / math.tan(math.radians(self.fov) / 2)

    def project(self, points, width: int, height: int):
        """World points -> (sx, sy, depth): pixel coordinates and distance along the view axis."""
        pc = self.to_camera(points)
        depth = -pc[..., 2]
        f = self.focal(height)
        with np.errstate(divide="ignore", invalid="ignore"):
            sx = 0.5 * width + f * pc[..., 0] / depth
            sy = 0.5 * height - f * pc[..., 1] / depth
        return sx, sy, depth


def look_at(eye, target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0), fov=30.0) -> Camera:
    """A :class:`Camera` at ``eye`` looking at ``target`` with vertical field of view ``fov`` degrees."""
    if not (0.1 <= float(fov) < 179):
        raise PdeanimError(f"camera fov must be in degrees between 0.1 and 179, got {fov}")
    cam = Camera(tuple(map(float, eye)), tuple(map(float, target)), tuple(map(float, up)), float(fov))
    cam.basis()  # validate now, not at render time
    return cam


_AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0),
         "-x": (-1.0, 0.0, 0.0), "-y": (0.0, -1.0, 0.0), "-z": (0.0, 0.0, -1.0)}


def _axis(value, name):
    """A 3-vector, or an axis name such as ``"Y"`` or ``"-z"``."""
    if isinstance(value, str):
        key = value.strip().lower().lstrip("+")
        if key not in _AXES:
            raise PdeanimError(f"fit_camera: {name} must be a 3-vector or one of X, Y, Z, -X, -Y, -Z; got {value!r}")
        return np.array(_AXES[key])
    return np.asarray(value, float)


def _view_directions(view, up, front):
    """(direction from target to eye, image-up vector) for a named view."""
    up = _unit(_axis(up, "up"), "up")
    front = _axis(front, "front")
    front = _unit(front - np.dot(front, up) * up, "front")
    lateral = np.cross(up, front)  # +X for Y up and +Z front
    if view == "side":
        # from -lateral, so the front (+Z, the way the model swims or walks) is on the image's right
        return -lateral, up
    if view == "top":
        return up, lateral
    if view == "three_quarter":
        return -0.75 * lateral + 0.45 * up + 0.55 * front, up
    raise PdeanimError(f"unknown view {view!r}; valid views: {', '.join(VIEWS)}")


def fit_camera(bounds, view="side", up=(0.0, 1.0, 0.0), front=(0.0, 0.0, 1.0), fov=30.0,
               aspect=4 / 3, margin=1.08) -> Camera:
    """A camera that frames everything in ``bounds`` from a named view.

    Pass the points of *all* frames of a cycle (or their box) so the camera
    stays still while the model moves.

    Parameters
    ----------
    bounds : (..., 3) float
        Points to frame; a (2, 3) array is taken as a min/max box and its
        eight corners are framed. Points give a tighter fit than a box.
    view : {"side", "top", "three_quarter"}
        ``side`` looks along the lateral axis (X for Y up, +Z front) with the
        front on the right; ``top`` looks down the up axis with the front on the
        right; ``three_quarter`` looks from front-left and above.
    up, front : (3,) float or str
        The model's up axis (Y) and facing direction (+Z), as vectors or axis
        names (``"Y"``, ``"-Z"``...).
    fov : float
        Vertical field of view in degrees.
    aspect : float
        Image width / height.
    margin : float
        Extra room around the geometry (1.08 = 8 %).

    Returns
    -------
    Camera whose image holds every point, centred, with the margin on the
    tighter of the two image axes.
    """
    pts = np.asarray(bounds, dtype=float)
    if pts.size == 0 or pts.shape[-1:] != (3,) or not np.all(np.isfinite(pts)):
        raise PdeanimError("fit_camera: bounds must be finite (..., 3) points, got an empty or non-finite array "
                           f"of shape {pts.shape}")
    if not (aspect > 0 and margin > 0):
        raise PdeanimError(f"fit_camera: aspect and margin must be positive, got {aspect}, {margin}")
    pts = pts.reshape(-1, 3)
    if len(pts) == 2:
        lo, hi = pts.min(0), pts.max(0)
        pts = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    lo, hi = pts.min(0), pts.max(0)
    centre = 0.5 * (lo + hi)
    extent = max(float(np.linalg.norm(hi - lo)), 1e-9)
    direction, image_up = _view_directions(view, up, front)
    R = look_at(centre + _unit(direction), centre, image_up, fov).basis()
    c = (pts - centre) @ R.T  # x right, y up, z towards the camera
    tan_v = math.tan(math.radians(fov) / 2) / margin
    tan_h = tan_v * aspect
    shift = np.zeros(2)
    for _ in range(4):
        # a point at distance d - z from the eye needs |x - sx| <= tan_h (d - z), |y - sy| <= tan_v (d - z)
        x, y = c[:, 0] - shift[0], c[:, 1] - shift[1]
        d = max(float(np.max(c[:, 2] + np.abs(x) / tan_h)), float(np.max(c[:, 2] + np.abs(y) / tan_v)),
                float(np.max(c[:, 2])) + 1e-3 * extent)
        # re-centre on the projected extent: perspective makes the near side look bigger
        depth = d - c[:, 2]
        u, v = x / depth, y / depth
        du, dv = 0.5 * (u.max() + u.min()), 0.5 * (v.max() + v.min())
        if abs(du) < 1e-4 * tan_h and abs(dv) < 1e-4 * tan_v:
            break
        shift += np.array([du, dv]) * float(np.median(depth))
    target = centre + shift[0] * R[0] + shift[1] * R[1]
    return look_at(target + d * R[2], target, image_up, fov)


# --------------------------------------------------------------------------- geometry


def vertex_normals(vertices, faces) -> np.ndarray:
    """(V, 3) unit vertex normals, the area-weighted mean of the adjacent face normals.

    Vertices used by no face get (0, 0, 0).
    """
    v = np.asarray(vertices, float)
    f = np.asarray(faces, np.int64)
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])  # length = 2 x area: the weight
    idx = f.ravel()
    n = np.empty((len(v), 3))
    for k in range(3):
        n[:, k] = np.bincount(idx, weights=np.repeat(fn[:, k], 3), minlength=len(v))
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    np.divide(n, norm, out=n, where=norm > 0)
    return n


def _edges(faces) -> np.ndarray:
    """(E, 2) unique undirected edges of a triangle list."""
    e = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    return np.unique(e, axis=0)


@dataclass
class Polyline:
    """A curve drawn on top of the shaded image.

    Parameters
    ----------
    points : (P, 3) float
        World points, joined in order.
    color : colour
        Line colour (default red).
    width : float
        Line width in output pixels.
    depth_test : bool
        Hide the parts behind surfaces (with a small tolerance, so a curve lying
        on a surface shows). A spine is inside the body, so draw it without.
    closed : bool
        Join the last point back to the first (a boundary curve).
    """

    points: np.ndarray
    color: object = (0.85, 0.1, 0.1)
    width: float = 2.0
    depth_test: bool = False
    closed: bool = False


def _as_polyline(item, k) -> Polyline:
    if isinstance(item, Polyline):
        line = item
    elif isinstance(item, dict):
        line = Polyline(**item)
    else:
        line = Polyline(np.asarray(item, float))
    pts = np.asarray(line.points, float)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 1 or not np.all(np.isfinite(pts)):
        raise PdeanimError(f"polylines[{k}]: points must be a finite (P, 3) array, got shape {pts.shape}")
    if not line.width > 0:
        raise PdeanimError(f"polylines[{k}]: width must be > 0, got {line.width}")
    return Polyline(pts, _rgb(line.color, f"polylines[{k}].color"), float(line.width), bool(line.depth_test),
                    bool(line.closed))


def _scene(vertices, faces, color, meshes):
    """Concatenate the main mesh and the extra meshes into one triangle list with per-face colours."""
    items = []
    if vertices is not None:
        items.append((vertices, faces, color, "render"))
    for k, m in enumerate(meshes or ()):
        if isinstance(m, dict):
            items.append((m.get("vertices"), m.get("faces"), m.get("color", DEFAULT_COLOR), f"meshes[{k}]"))
        else:
            if len(m) not in (2, 3):
                raise PdeanimError(f"meshes[{k}]: expected (vertices, faces) or (vertices, faces, color)")
            items.append((m[0], m[1], m[2] if len(m) == 3 else DEFAULT_COLOR, f"meshes[{k}]"))
    verts, tris, vcols = [], [], []
    offset = 0
    for v, f, col, name in items:
        v = _points(v, name)
        f = _faces(f, len(v), name)
        if not isinstance(col, str) and np.ndim(col) == 2:
            c = np.asarray(col)
            if c.shape != (len(v), 3):
                raise PdeanimError(f"{name}: per-vertex colours must have shape ({len(v)}, 3), got {c.shape}")
            vc = _rgb(c, f"{name} color")
        else:
            vc = np.broadcast_to(_rgb(col, f"{name} color"), (len(v), 3))
        verts.append(v)
        tris.append(f + offset)
        vcols.append(vc)
        offset += len(v)
    if not verts:
        return np.zeros((0, 3)), np.zeros((0, 3), np.int64), np.zeros((0, 3))
    return np.concatenate(verts), np.concatenate(tris), np.concatenate(vcols)


# --------------------------------------------------------------------------- rasterisation


def _rasterize(sx, sy, iz, faces, W, H, cull=False):
    """Visible triangle per pixel.

    Returns
    -------
    tri : (H*W,) int64, -1 where no triangle covers the pixel centre.
    coef : (nF, 12) per-triangle plane coefficients [A0 B0 C0 A1 B1 C1 A2 B2 C2 Az Bz Cz]
        so that barycentric w_k = A_k x + B_k y + C_k and 1/depth = Az x + Bz y + Cz
        at pixel centre (x, y).
    """
    nF = len(faces)
    tri_img = np.full(H * W, -1, np.int64)
    if nF == 0:
        return tri_img, np.zeros((0, 12))
    a, b, c = faces.T
    x0, x1, x2 = sx[a], sx[b], sx[c]
    y0, y1, y2 = sy[a], sy[b], sy[c]
    area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
    ok = (iz[a] > 0) & (iz[b] > 0) & (iz[c] > 0) & (np.abs(area) > 1e-12) & np.isfinite(area)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = np.where(ok, 1.0 / area, 0.0)
    coef = np.empty((nF, 12))
    for k, (xa, ya, xb, yb) in enumerate(((x1, y1, x2, y2), (x2, y2, x0, y0), (x0, y0, x1, y1))):
        coef[:, 3 * k] = (ya - yb) * inv
        coef[:, 3 * k + 1] = (xb - xa) * inv
        coef[:, 3 * k + 2] = (xa * yb - xb * ya) * inv
    izs = (iz[a], iz[b], iz[c])
    for j in range(3):
        coef[:, 9 + j] = sum(coef[:, 3 * k + j] * izs[k] for k in range(3))
    coef[~ok] = 0.0

    # pixel centres j + 0.5 inside [min, max]  <=>  j in [ceil(min - .5), floor(max - .5)]
    with np.errstate(invalid="ignore"):
        xmin = np.ceil(np.minimum(np.minimum(x0, x1), x2) - 0.5)
        xmax = np.floor(np.maximum(np.maximum(x0, x1), x2) - 0.5)
        ymin = np.ceil(np.minimum(np.minimum(y0, y1), y2) - 0.5)
        ymax = np.floor(np.maximum(np.maximum(y0, y1), y2) - 0.5)
    # on screen, and covering at least one pixel centre
    ok &= (xmax >= 0) & (ymax >= 0) & (xmin <= W - 1) & (ymin <= H - 1) & (xmax >= xmin) & (ymax >= ymin)
    if cull:
        ok &= area < 0  # counter-clockwise seen from outside = clockwise on the y-down screen
    ids = np.flatnonzero(ok)
    if ids.size == 0:
        return tri_img, coef
    ymin = np.clip(ymin[ids], 0, H - 1).astype(np.int64)
    ymax = np.clip(ymax[ids], 0, H - 1).astype(np.int64)
    bw = np.clip(xmax[ids], 0, W - 1) - np.clip(xmin[ids], 0, W - 1) + 1
    cf = coef[ids]

    izmax = float(max(iz[a][ids].max(), iz[b][ids].max(), iz[c][ids].max()))
    tbits = max(1, int(nF).bit_length())
    dbits = 62 - tbits
    dscale = float((1 << dbits) - 1) / izmax
    keys = np.full(H * W, np.iinfo(np.int64).max, np.int64)

    # Scanline spans. Along the row y, edge k's inequality A_k x + B_k y + C_k >= -eps
    # bounds x from below (A_k > 0) or above (A_k < 0) by x = alpha_k y + beta_k, so the
    # covered pixel centres of each (triangle, row) are one interval and only those pixels
    # become samples. A horizontal edge (A_k = 0) only limits the rows, which the box does.
    # Per triangle: [alpha, beta] of the lower bounds (3 edges) and the upper bounds.
    # Columns: lower bounds alpha 0..2, beta 3..5; upper bounds 6..8, 9..11; 1/depth plane 12..14.
    tab = np.empty((len(ids), 15))
    with np.errstate(divide="ignore", invalid="ignore"):
        for k in range(3):
            A, B, Cc = cf[:, 3 * k], cf[:, 3 * k + 1], cf[:, 3 * k + 2]
            alpha, beta = -B / A, -(Cc + 1e-7) / A
            tab[:, k] = np.where(A > 0, alpha, 0.0)
            tab[:, 3 + k] = np.where(A > 0, beta, -np.inf)
            tab[:, 6 + k] = np.where(A < 0, alpha, 0.0)
            tab[:, 9 + k] = np.where(A < 0, beta, np.inf)
    tab[:, 12:15] = cf[:, 9:12]
    nrow = ymax - ymin + 1
    ends = np.cumsum(nrow * bw)  # box areas bound the samples of a chunk of triangles
    start_t = 0
    while start_t < ids.size:
        base = ends[start_t - 1] if start_t else 0
        stop_t = max(int(np.searchsorted(ends, base + _CHUNK, side="right")), start_t + 1)
        cnt = nrow[start_t:stop_t]
        rt = np.repeat(np.arange(start_t, stop_t), cnt)  # row -> index into ids
        ry = ymin[rt] + (np.arange(int(cnt.sum())) - np.repeat(np.cumsum(cnt) - cnt, cnt))
        yc = ry + 0.5
        T = tab[rt]
        lo = np.maximum(np.maximum(T[:, 0] * yc + T[:, 3], T[:, 1] * yc + T[:, 4]), T[:, 2] * yc + T[:, 5])
        hi = np.minimum(np.minimum(T[:, 6] * yc + T[:, 9], T[:, 7] * yc + T[:, 10]), T[:, 8] * yc + T[:, 11])
        # first and last pixel centre j + 0.5 in [lo, hi], clipped to the image
        jl = np.ceil(np.clip(lo, -1.0, W) - 0.5).astype(np.int64).clip(0, None)
        jh = np.floor(np.clip(hi, -1.0, W) - 0.5).astype(np.int64).clip(None, W - 1)
        span = np.maximum(jh - jl + 1, 0)
        sr = np.repeat(np.arange(len(rt)), span)  # sample -> row
        first = np.cumsum(span) - span
        jx = np.arange(int(span.sum())) - (first - jl)[sr]
        # 1/depth along a row is linear in x: slope and offset per row, two 1-D gathers per sample
        iz_slope = T[:, 12]
        iz_row0 = iz_slope * 0.5 + T[:, 13] * yc + T[:, 14]
        izs_ = iz_slope[sr] * jx + iz_row0[sr]
        # nearest = largest 1/depth = smallest key
        dq = ((izmax - izs_) * dscale).clip(0, (1 << dbits) - 1).astype(np.int64)
        np.minimum.at(keys, (ry * W)[sr] + jx, (dq << tbits) | ids[rt][sr])
        start_t = stop_t
    hit = keys != np.iinfo(np.int64).max
    tri_img[hit] = keys[hit] & ((1 << tbits) - 1)
    return tri_img, coef


def _draw_polylines(img, iz_img, lines, cam, W, H, scale, bias):
    """Stamp polylines into ``img`` (H, W, 3), values 0..255, in list order (later ones on top)."""
    for line in lines:
        pts = line.points
        if line.closed and len(pts) > 2:
            pts = np.concatenate([pts, pts[:1]])
        a, b = (pts, pts) if len(pts) == 1 else (pts[:-1], pts[1:])
        _draw_segments(img, iz_img, a, b, line.color, line.width, cam, W, H, scale, bias, line.depth_test)


def _normalise(a):
    """Rows of ``a`` scaled to unit length (zero rows stay zero)."""
    n = np.sqrt(np.einsum("ij,ij->i", a, a))
    return a / np.maximum(n, 1e-12)[:, None]


def _face_table(P, N, C, coef, faces, sx, sy, iz, face_n):
    """(nF, 41) float32: one row per face with everything its pixels need.

    Columns: barycentric planes A_k, B_k, C_k re-based at vertex 0 (0..8; small
    numbers, so float32 is exact enough), that origin (9, 10), 1/depth of the
    vertices (11..13), then position, normal and colour of vertex 0, 1, 2
    (14..22, 23..31, 32..40), all in camera space.
    """
    ox, oy = sx[faces[:, 0]], sy[faces[:, 0]]
    table = np.empty((len(faces), 41), np.float32)
    for k in range(3):
        A, B = coef[:, 3 * k], coef[:, 3 * k + 1]
        table[:, 3 * k] = A
        table[:, 3 * k + 1] = B
        table[:, 3 * k + 2] = coef[:, 3 * k + 2] + A * ox + B * oy
        table[:, 14 + 9 * k:17 + 9 * k] = P[faces[:, k]]
        table[:, 17 + 9 * k:20 + 9 * k] = N[faces[:, k]] if face_n is None else face_n
        table[:, 20 + 9 * k:23 + 9 * k] = C[faces[:, k]]
    table[:, 9] = ox
    table[:, 10] = oy
    table[:, 11:14] = iz[faces]
    return table


def _shade(g, x, y, lights, ambient, specular, shininess):
    """Light pixels at centres (x, y) from their face rows ``g`` (see :func:`_face_table`).

    Returns
    -------
    rgb : (n, 3) float32, colours in [0, 1] before clipping
    iz : (n,) float32, 1/depth at the pixels (for depth-tested lines)
    """
    dx = (x - g[:, 9]).astype(np.float32)
    dy = (y - g[:, 10]).astype(np.float32)
    pw = np.empty((len(g), 3), np.float32)
    for k in range(3):
        # screen-space barycentric times 1/z_k: perspective-correct once normalised
        pw[:, k] = np.clip(g[:, 3 * k] * dx + g[:, 3 * k + 1] * dy + g[:, 3 * k + 2], 0.0, 1.0) * g[:, 11 + k]
    iz = pw.sum(1)
    pw /= np.maximum(iz, np.float32(1e-30))[:, None]
    att = g[:, 14:23] * pw[:, :1] + g[:, 23:32] * pw[:, 1:2] + g[:, 32:41] * pw[:, 2:3]
    n = _normalise(att[:, 3:6])
    view = -_normalise(att[:, 0:3])
    # two-sided lighting: open surfaces and fins are seen from both sides
    n *= np.where(np.einsum("ij,ij->i", n, view) < 0, np.float32(-1), np.float32(1))[:, None]
    diffuse = np.full(len(g), ambient, np.float32)
    highlight = None
    for i, (direction, intensity) in enumerate(lights):
        ld = _unit(direction, "light direction").astype(np.float32)
        diffuse += np.float32(intensity) * np.clip(n @ ld, 0.0, None)
        if i == 0 and specular > 0:  # Blinn-Phong highlight of the key (first) light only
            h = _normalise(view + ld)
            highlight = np.float32(specular * intensity) * np.clip(np.einsum("ij,ij->i", n, h), 0.0, None) ** \
                np.float32(shininess)
    rgb = att[:, 6:9] * diffuse[:, None]
    if highlight is not None:
        rgb += highlight[:, None]
    return rgb, iz


def _check_size(width, height, supersample):
    for name, value in (("width", width), ("height", height), ("supersample", supersample)):
        if not isinstance(value, (int, np.integer)) or value < 1:
            raise PdeanimError(f"render: {name} must be a whole number >= 1, got {value!r}")
    if width * height * supersample * supersample > 64_000_000:
        raise PdeanimError(f"render: {width}x{height} at supersample {supersample} is too large "
                           "(more than 64 million samples); lower the size or the supersampling")


def _camera_for(camera, points, width, height):
    if camera is None:
        camera = "three_quarter"
    if isinstance(camera, str):
        if len(points) == 0:
            points = np.zeros((1, 3))
        return fit_camera(points, view=camera, aspect=width / height)
    if not isinstance(camera, Camera):
        raise PdeanimError(f"render: camera must be a Camera, a view name ({', '.join(VIEWS)}) or None, "
                           f"got {type(camera).__name__}")
    return camera


def _prepare(what, vertices, faces, camera, width, height, color, background, lights, shading, supersample,
             polylines, meshes, light):
    """Checks and scene set-up shared by the numpy and VTK renderers.

    Returns (lights, background rgb, V, F, per-vertex colours, polylines, camera).
    """
    _check_size(width, height, supersample)
    if shading not in ("smooth", "flat"):
        raise PdeanimError(f"{what}: unknown shading {shading!r}; valid: smooth, flat")
    if light is not None:
        lights = [(light, 0.85)]
    bg = _rgb(background, "background")
    V, F, C = _scene(vertices, faces, color, meshes)
    lines = [_as_polyline(p, k) for k, p in enumerate(polylines or ())]
    allpts = np.concatenate([V] + [ln.points for ln in lines]) if lines else V
    return lights, bg, V, F, C, lines, _camera_for(camera, allpts, width, height)


def render(vertices, faces, camera=None, width=640, height=480, color=DEFAULT_COLOR, background=(1.0, 1.0, 1.0),
           lights=DEFAULT_LIGHTS, ambient=0.22, specular=0.25, shininess=40.0, shading="smooth",
           supersample=1, polylines=None, meshes=None, edges=False, edge_color=(0.2, 0.2, 0.25),
           line_bias=0.01, light=None, cull_backfaces=False) -> np.ndarray:
    """Render shaded triangle meshes (and polylines) to an RGB image.

    Parameters
    ----------
    vertices : (V, 3) float or None
        The main mesh, model units (Y up). ``None`` to draw only ``meshes``.
    faces : (nF, 3) int
        Triangles of the main mesh.
    camera : Camera, str or None
        A :class:`Camera`, or a view name (``"side"``, ``"top"``,
        ``"three_quarter"``) to frame all the geometry with
        :func:`fit_camera`; ``None`` means ``"three_quarter"``. For an
        animation pass one camera fitted to every frame, so it does not jitter.
    width, height : int
        Image size in pixels.
    color : colour or (V, 3) float
        Mesh colour: (r, g, b) floats in [0, 1] (ints in [0, 255]), ``"#rrggbb"``,
        or one colour per vertex.
    background : colour
        Background colour (white).
    lights : sequence of ((3,) direction, intensity)
        Directional lights; the direction points *towards* the light in camera
        space (x right, y up, z towards the viewer), so lighting follows the view.
    light : (3,) float, optional
        Shortcut for a single key light ``[(light, 0.85)]``.
    ambient, specular, shininess : float
        Lambert ambient term, Blinn-Phong specular strength and exponent.
    shading : {"smooth", "flat"}
        Interpolated vertex normals (smooth) or one normal per face (flat).
    supersample : int
        Render ``supersample`` times larger and average down (anti-aliasing).
    polylines : sequence of Polyline, dict or (P, 3) array, optional
        Curves drawn on top, in order; a bare array is a red line without depth test.
    meshes : sequence of (vertices, faces[, color]) or dict, optional
        More meshes in the same image (fins, a second surface), each its own colour.
    edges : bool
        Also draw every mesh edge (depth-tested), e.g. for a mesh panel.
    edge_color : colour
        Colour of those edges.
    line_bias : float
        Relative depth tolerance of depth-tested lines (0.01 = 1 % of the distance).
    cull_backfaces : bool
        Skip triangles facing away (faster, for closed meshes with outward,
        counter-clockwise faces). Off by default: open surfaces, fins and
        meshes of mixed winding are drawn from both sides with two-sided lighting.

    Returns
    -------
    (height, width, 3) uint8 image.

    Notes
    -----
    Triangles with a vertex behind the camera are skipped, not clipped; frame
    the scene with :func:`fit_camera` and this never happens.
    """
    lights, bg, V, F, C, lines, cam = _prepare("render", vertices, faces, camera, width, height, color, background,
                                               lights, shading, supersample, polylines, meshes, light)

    ss = int(supersample)
    W, H = width * ss, height * ss
    P = cam.to_camera(V)
    depth = -P[:, 2]
    f = cam.focal(H)
    iz = np.where(depth > 1e-9, 1.0 / np.where(depth > 1e-9, depth, 1.0), 0.0)
    sx = 0.5 * W + f * P[:, 0] * iz
    sy = 0.5 * H - f * P[:, 1] * iz
    tri_img, coef = _rasterize(sx, sy, iz, F, W, H, cull_backfaces)

    R = cam.basis()
    N = vertex_normals(V, F) @ R.T if len(F) else np.zeros_like(V)
    face_n = None
    if shading == "flat" and len(F):
        face_n = _normalise(np.cross(P[F[:, 1]] - P[F[:, 0]], P[F[:, 2]] - P[F[:, 0]]))
    pix = np.flatnonzero(tri_img >= 0)
    t = tri_img[pix]
    # the shading table only for faces that won a pixel (often a small part of a dense mesh)
    seen = np.zeros(len(F), bool)
    seen[t] = True
    vis = np.flatnonzero(seen)
    slot = np.cumsum(seen) - 1
    table = _face_table(P, N, C, coef[vis], F[vis], sx, sy, iz, None if face_n is None else face_n[vis])
    # 0..255 throughout; straight to uint8 when there is no supersampling to average
    dtype = np.uint8 if ss == 1 else np.float32
    img = np.empty((H * W, 3), dtype)
    img[:] = np.rint(bg * 255.0)
    iz_pix = np.empty(len(pix), np.float32)
    step = 1 << 17  # pixels shaded at a time: the gathered rows (164 bytes each) stay in cache
    for i in range(0, len(pix), step):
        p = pix[i:i + step]
        rgb, iz_pix[i:i + step] = _shade(table[slot[t[i:i + step]]], (p % W) + 0.5, (p // W) + 0.5, lights,
                                         ambient, specular, shininess)
        img[p] = np.clip(np.rint(rgb * 255.0), 0, 255) if ss == 1 else rgb * 255.0
    img = img.reshape(H, W, 3)
    if (edges and len(F)) or any(ln.depth_test for ln in lines):
        iz_img = np.zeros(H * W)
        iz_img[pix] = iz_pix
        iz_img = iz_img.reshape(H, W)
    else:
        iz_img = None
    if edges and len(F):
        e = _edges(F)
        _draw_segments(img, iz_img, V[e[:, 0]], V[e[:, 1]], _rgb(edge_color, "edge_color"), 1.0, cam, W, H, ss,
                       line_bias, True, 0.55)
    _draw_polylines(img, iz_img, lines, cam, W, H, ss, line_bias)
    if ss > 1:
        img = np.clip(np.rint(img.reshape(height, ss, width, ss, 3).mean(axis=(1, 3))), 0, 255).astype(np.uint8)
    return img


def _draw_segments(img, iz_img, a, b, color, width, cam, W, H, scale, bias, depth_test=True, alpha=1.0):
    """Draw segments a[i] -> b[i] of ``width`` output pixels, optionally depth-tested against ``iz_img``."""
    sa, sb = cam.project(a, W, H), cam.project(b, W, H)
    ok = (sa[2] > 0) & (sb[2] > 0)
    x0, y0, z0 = sa[0][ok], sa[1][ok], 1.0 / sa[2][ok]
    x1, y1, z1 = sb[0][ok], sb[1][ok], 1.0 / sb[2][ok]
    n = np.ceil(np.minimum(np.hypot(x1 - x0, y1 - y0), 4.0 * (W + H)) / 0.5).astype(np.int64) + 1
    rep = np.repeat(np.arange(len(x0)), n)
    t = (np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n)) / np.repeat(np.maximum(n - 1, 1), n)
    x = x0[rep] + t * (x1 - x0)[rep]
    y = y0[rep] + t * (y1 - y0)[rep]
    z = z0[rep] + t * (z1 - z0)[rep]
    r = max(0.5 * width * scale, 0.5)
    k = int(math.ceil(r))
    oy, ox = np.mgrid[-k:k + 1, -k:k + 1]
    disc = ox ** 2 + oy ** 2 <= r * r + 1e-9
    px = (np.floor(x)[:, None] + ox[disc][None, :]).ravel().astype(np.int64)
    py = (np.floor(y)[:, None] + oy[disc][None, :]).ravel().astype(np.int64)
    zz = np.repeat(z, int(disc.sum()))
    keep = (px >= 0) & (px < W) & (py >= 0) & (py < H)
    px, py, zz = px[keep], py[keep], zz[keep]
    if depth_test:
        # 1/depth of the line at least that of the surface, within a relative tolerance
        visible = zz * (1.0 + bias) >= iz_img[py, px]
        px, py = px[visible], py[visible]
    color = np.rint(np.asarray(color, float) * 255.0)  # images hold 0..255
    if alpha >= 1.0:
        img[py, px] = color
    else:
        flat = np.unique(py * W + px)  # blend each pixel once however many samples hit it
        im = img.reshape(-1, 3)
        im[flat] = np.rint((1 - alpha) * im[flat] + alpha * color)


# --------------------------------------------------------------------------- optional VTK backend


def _import_pyvista():
    try:
        import pyvista as pv
    except ImportError:
        raise PdeanimError("the 'vtk' backend needs pyvista (pip install pyvista, ~0.8 GB); "
                           "use the default 'numpy' backend instead") from None
    return pv


class VtkScene:
    """A reusable off-screen pyvista plotter with :func:`render`'s signature.

    Building a VTK pipeline costs far more than drawing a frame, so an
    animation renders all its frames through one scene: while the triangles,
    colours and number of polylines stay the same only the points are updated.
    Use as a context manager (or call :meth:`close`).

    Examples
    --------
    >>> with VtkScene() as scene:                     # doctest: +SKIP
    ...     images = [scene.render(v, faces, cam) for v in frames]
    """

    def __init__(self):
        self._pv = _import_pyvista()
        self._pl = None
        self._key = None
        self._mesh = None
        self._polys = []

    def close(self):
        if self._pl is not None:
            self._pl.close()
        self._pl, self._key, self._mesh, self._polys = None, None, None, []

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def render(self, vertices, faces, camera=None, width=640, height=480, color=DEFAULT_COLOR,
               background=(1.0, 1.0, 1.0), lights=DEFAULT_LIGHTS, ambient=0.22, specular=0.25, shininess=40.0,
               shading="smooth", supersample=1, polylines=None, meshes=None, edges=False,
               edge_color=(0.2, 0.2, 0.25), line_bias=0.01, light=None, cull_backfaces=False) -> np.ndarray:
        """Same parameters and result as :func:`render`."""
        lights, bg, V, F, C, lines, cam = _prepare("render_vtk", vertices, faces, camera, width, height, color,
                                                   background, lights, shading, supersample, polylines, meshes, light)
        rgb = np.clip(np.rint(C * 255), 0, 255).astype(np.uint8)
        line_pts = [np.concatenate([ln.points, ln.points[:1]]) if ln.closed and len(ln.points) > 2 else ln.points
                    for ln in lines]
        key = (int(width), int(height), F.shape, hash(F.tobytes()), hash(rgb.tobytes()), shading, bool(edges),
               bool(cull_backfaces), tuple(bg), repr(lights), ambient, specular, shininess, supersample,
               repr(edge_color), tuple((len(p), tuple(ln.color), ln.width, ln.depth_test)
                                       for p, ln in zip(line_pts, lines)))
        if key != self._key:
            self._build(V, F, rgb, lines, line_pts, width, height, bg, lights, ambient, specular, shininess,
                        shading, edges, edge_color, cull_backfaces, supersample)
            self._key = key
        else:
            if self._mesh is not None:
                self._mesh.points = V
            for poly, pts in zip(self._polys, line_pts):
                poly.points = pts
        pl = self._pl
        pl.camera.position = tuple(cam.eye)
        pl.camera.focal_point = tuple(cam.target)
        pl.camera.up = tuple(cam.basis()[1])
        pl.camera.view_angle = cam.fov
        d = float(np.linalg.norm(np.subtract(cam.eye, cam.target)))
        allpts = np.concatenate([V] + [ln.points for ln in lines]) if lines else V
        ext = float(np.ptp(allpts, axis=0).max()) if len(allpts) else 1.0
        pl.camera.clipping_range = (max(d - 2 * ext, d * 1e-3), d + 2 * ext)
        pl.render()  # screenshot() alone may return the last image after only the points changed
        img = np.asarray(pl.screenshot(return_img=True, scale=int(supersample)))[..., :3]
        if supersample > 1:
            img = img.reshape(height, supersample, width, supersample, 3).mean(axis=(1, 3))
            img = np.clip(np.rint(img), 0, 255)
        return img.astype(np.uint8)

    def _build(self, V, F, rgb, lines, line_pts, width, height, bg, lights, ambient, specular, shininess, shading,
               edges, edge_color, cull_backfaces, supersample):
        pv = self._pv
        self.close()
        pl = pv.Plotter(off_screen=True, window_size=(int(width), int(height)))
        self._pl = pl
        pl.set_background(tuple(bg))
        if lights:
            # the numpy renderer's camera-space lights (VTK camera lights sit at positions in a
            # frame where the camera is at +z looking at the origin)
            pl.remove_all_lights()
            for direction, intensity in lights:
                pl.add_light(pv.Light(position=tuple(_unit(direction, "light direction")), focal_point=(0, 0, 0),
                                      light_type="camera light", intensity=float(intensity)))
        if len(F):
            mesh = pv.PolyData(V.copy(), np.hstack([np.full((len(F), 1), 3), F]).ravel())
            mesh.point_data["rgb"] = rgb
            pl.add_mesh(mesh, scalars="rgb", rgb=True, smooth_shading=(shading == "smooth"),
                        ambient=ambient, diffuse=0.85, specular=specular, specular_power=shininess,
                        show_edges=bool(edges), edge_color=tuple(_rgb(edge_color, "edge_color")),
                        culling="back" if cull_backfaces else None)
            self._mesh = mesh
        for line, pts in zip(lines, line_pts):
            poly = pv.lines_from_points(pts) if len(pts) > 1 else pv.PolyData(pts.copy())
            actor = pl.add_mesh(poly, color=tuple(line.color), line_width=line.width * supersample,
                                point_size=line.width * supersample, lighting=False)
            if not line.depth_test:
                # drawn over the surface: a large coincident-topology offset towards the camera
                actor.mapper.SetResolveCoincidentTopologyToPolygonOffset()
                actor.mapper.SetRelativeCoincidentTopologyLineOffsetParameters(0, -66000)
            self._polys.append(poly)


def render_vtk(vertices, faces, camera=None, width=640, height=480, color=DEFAULT_COLOR, background=(1.0, 1.0, 1.0),
               lights=DEFAULT_LIGHTS, ambient=0.22, specular=0.25, shininess=40.0, shading="smooth",
               supersample=1, polylines=None, meshes=None, edges=False, edge_color=(0.2, 0.2, 0.25),
               line_bias=0.01, light=None, cull_backfaces=False) -> np.ndarray:
    """:func:`render` through pyvista/VTK (off-screen, EGL or OSMesa); same signature and output.

    Needs ``pip install pyvista`` (about 0.8 GB); with no display VTK falls
    back to EGL (it prints one "bad X server connection" warning). ``lights``
    become VTK camera lights; ``ambient``, ``specular`` and ``shininess`` map to
    the VTK material, so the look is close to, not identical with, :func:`render`.
    Polyline widths are in output pixels. For many frames use one
    :class:`VtkScene` (what :func:`pdeanim.render.video.render_animation` does):
    a new VTK pipeline per call costs ~0.1 s.
    """
    with VtkScene() as scene:
        return scene.render(vertices, faces, camera, width, height, color, background, lights, ambient, specular,
                            shininess, shading, supersample, polylines, meshes, edges, edge_color, line_bias, light,
                            cull_backfaces)
