"""The numpy rasteriser: projection maths, z-buffer, lighting, overlays, cameras, errors."""

import math

import numpy as np
import pytest
from conftest import require_vtk_rendering

from pdeanim.errors import PdeanimError
from pdeanim.render import raster
from pdeanim.render.raster import Polyline, fit_camera, look_at, render, vertex_normals


def icosphere(subdivisions=4, radius=1.0, centre=(0.0, 0.0, 0.0)):
    """A unit icosphere (vertices on the sphere, outward counter-clockwise faces) without trimesh."""
    t = (1 + 5 ** 0.5) / 2
    v = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t), (0, -1, -t), (0, 1, -t),
         (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    f = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4), (11, 10, 2),
         (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5), (2, 4, 11),
         (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    v = np.array(v, float)
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    f = np.array(f)
    for _ in range(subdivisions):
        edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
        uniq, inv = np.unique(edges, axis=0, return_inverse=True)
        mids = v[uniq].mean(1)
        mids /= np.linalg.norm(mids, axis=1, keepdims=True)
        m = inv.reshape(3, -1).T + len(v)  # midpoints of edges 01, 12, 20
        v = np.concatenate([v, mids])
        a, b, c = f.T
        f = np.concatenate([np.c_[a, m[:, 0], m[:, 2]], np.c_[b, m[:, 1], m[:, 0]], np.c_[c, m[:, 2], m[:, 1]],
                            m])
    return v * radius + np.asarray(centre), f


def covered(img, background=255):
    return np.any(img != background, axis=2)


def test_icosphere_helper_is_outward():
    v, f = icosphere(2)
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    assert np.all((n * v[f].mean(1)).sum(1) > 0)


@pytest.mark.parametrize("distance,fov", [(4.0, 40.0), (2.5, 60.0)])
def test_sphere_projects_to_disk_of_perspective_radius(distance, fov):
    # A sphere of radius r at distance d subtends a cone of half-angle asin(r/d); its image is a disk of
    # radius f * tan(asin(r/d)) = f r / sqrt(d^2 - r^2) pixels (f = focal length in pixels), not f r / d.
    v, f = icosphere(5)
    W = H = 241
    cam = look_at((0, 0, distance), (0, 0, 0), fov=fov)
    img = render(v, f, cam, W, H, specular=0)
    mask = covered(img)
    focal = 0.5 * H / math.tan(math.radians(fov) / 2)
    expected = focal / math.sqrt(distance ** 2 - 1.0)
    area_radius = math.sqrt(mask.sum() / math.pi)
    assert area_radius == pytest.approx(expected, rel=0.01)
    assert abs(area_radius - focal / distance) > 0.02 * expected  # the orthographic answer is clearly wrong
    rows, cols = np.nonzero(mask)
    r = np.hypot(cols + 0.5 - W / 2, rows + 0.5 - H / 2)
    assert r.max() <= expected + 1.0
    # centred: the mean of the covered pixel centres is the image centre
    assert abs((cols + 0.5).mean() - W / 2) < 0.5 and abs((rows + 0.5).mean() - H / 2) < 0.5


def test_camera_project_matches_pinhole_formula():
    cam = look_at((0, 0, 5), (0, 0, 0), fov=90.0)
    sx, sy, depth = cam.project(np.array([[1.0, 2.0, 1.0]]), 200, 100)
    # focal = 50 px; point at depth 4: x = 100 + 50 * 1/4, y = 50 - 50 * 2/4
    assert depth[0] == pytest.approx(4.0)
    assert sx[0] == pytest.approx(112.5)
    assert sy[0] == pytest.approx(25.0)


def _two_triangles(z_red, z_blue):
    red = (np.array([[-1.0, -1, z_red], [1, -1, z_red], [0, 1, z_red]]), np.array([[0, 1, 2]]), (1.0, 0, 0))
    blue = (np.array([[-1.0, 1, z_blue], [0, -1, z_blue], [1, 1, z_blue]]), np.array([[0, 1, 2]]), (0, 0, 1.0))
    return red, blue


@pytest.mark.parametrize("order", [0, 1])
def test_z_buffer_keeps_the_nearest_triangle_whatever_the_order(order):
    cam = look_at((0, 0, 5), (0, 0, 0), fov=40)
    for z_red, z_blue, winner in ((0.3, -0.3, 0), (-0.3, 0.3, 2)):
        red, blue = _two_triangles(z_red, z_blue)
        meshes = [red, blue] if order == 0 else [blue, red]
        img = render(None, None, cam, 101, 101, meshes=meshes, specular=0).astype(int)

        def at(x, y, z):
            sx, sy, _ = cam.project(np.array([[x, y, z]]), 101, 101)
            return img[int(sy[0]), int(sx[0])]

        centre = at(0.0, 0.0, 0.0)
        assert centre[winner] > 100 and centre[2 - winner] < 30, centre
        # where only one triangle is, that one shows: bottom corners red only, top corners blue only
        only_red = at(-0.75, -0.85, z_red)
        only_blue = at(0.75, 0.85, z_blue)
        assert only_red[0] > 100 and only_red[2] < 30, only_red
        assert only_blue[2] > 100 and only_blue[0] < 30, only_blue


def test_lit_side_is_brighter():
    v, f = icosphere(4)
    cam = look_at((0, 0, 4), (0, 0, 0), fov=40)
    left = render(v, f, cam, 160, 160, lights=[((-1.0, 0.0, 0.3), 1.0)], specular=0).astype(float)
    mask = covered(left.astype(np.uint8))
    lum = left.sum(2)
    cols = np.nonzero(mask)[1]
    lhs = lum[:, :80][mask[:, :80]].mean()
    rhs = lum[:, 80:][mask[:, 80:]].mean()
    assert lhs > rhs + 100
    assert cols.size > 0
    # light from the right flips it
    right = render(v, f, cam, 160, 160, lights=[((1.0, 0.0, 0.3), 1.0)], specular=0).astype(float).sum(2)
    assert right[:, 80:][mask[:, 80:]].mean() > right[:, :80][mask[:, :80]].mean() + 100


def test_specular_highlight_adds_brightness():
    v, f = icosphere(4)
    cam = look_at((0, 0, 4), (0, 0, 0), fov=40)
    dull = render(v, f, cam, 120, 120, specular=0).astype(int)
    shiny = render(v, f, cam, 120, 120, specular=0.6).astype(int)
    assert shiny.sum() > dull.sum()
    assert np.all(shiny >= dull - 1)


def test_deterministic_and_uint8():
    v, f = icosphere(3)
    a = render(v, f, "three_quarter", 96, 64, supersample=2)
    b = render(v, f, "three_quarter", 96, 64, supersample=2)
    assert a.dtype == np.uint8 and a.shape == (64, 96, 3)
    assert np.array_equal(a, b)


def test_white_background_and_custom_background():
    v, f = icosphere(2)
    img = render(v, f, "side", 64, 48)
    assert tuple(img[0, 0]) == (255, 255, 255)
    img = render(v, f, "side", 64, 48, background="#000000")
    assert tuple(img[0, 0]) == (0, 0, 0)


def test_smooth_shading_is_smoother_than_flat():
    v, f = icosphere(2)
    cam = look_at((0, 0, 4), (0, 0, 0), fov=40)
    flat = render(v, f, cam, 200, 200, shading="flat", specular=0)
    smooth = render(v, f, cam, 200, 200, shading="smooth", specular=0)
    mask = covered(flat) & covered(smooth)

    def jumps(img):
        lum = img.astype(float).sum(2)
        d = np.abs(np.diff(lum, axis=1))
        return d[mask[:, 1:] & mask[:, :-1]]

    # flat faces give constant patches with hard steps; smooth shading varies gently everywhere
    assert np.percentile(jumps(flat), 99) > 2 * np.percentile(jumps(smooth), 99)
    assert len(np.unique(flat[mask].reshape(-1, 3), axis=0)) <= len(f) + 5


def test_supersampling_antialiases_edges():
    v, f = icosphere(3)
    cam = look_at((0, 0, 4), (0, 0, 0), fov=40)
    hard = render(v, f, cam, 80, 80, color=(0, 0, 0), ambient=0, lights=[], specular=0)
    soft = render(v, f, cam, 80, 80, color=(0, 0, 0), ambient=0, lights=[], specular=0, supersample=3)
    assert set(np.unique(hard)) <= {0, 255}
    assert len(np.unique(soft)) > 5


def test_backface_culling_same_picture_for_closed_mesh_and_drops_back_of_open_one():
    v, f = icosphere(3)
    cam = look_at((0, 0, 4), (0, 0, 0), fov=40)
    both = render(v, f, cam, 100, 100)
    culled = render(v, f, cam, 100, 100, cull_backfaces=True)
    assert np.mean(np.any(both != culled, axis=2)) < 0.002  # at most a few silhouette pixels
    # the inside of an open bowl (its back faces) shows only without culling
    bowl = f[(v[f].mean(1)[:, 2] < 0.3)]
    assert covered(render(v, bowl, cam, 100, 100)).sum() > 2 * covered(
        render(v, bowl, cam, 100, 100, cull_backfaces=True)).sum()


def test_chunked_rasterisation_gives_the_same_image(monkeypatch):
    # big meshes are rasterised in chunks of triangles; the chunk size must not change a pixel
    v, f = icosphere(3)
    big = (np.array([[-30.0, -30, -2], [30, -30, -2], [0, 30, -2]]), np.array([[0, 1, 2]]), (0.9, 0.8, 0.2))
    cam = look_at((0, 0, 4), (0, 0, 0), fov=40)
    whole = render(v, f, cam, 90, 70, meshes=[big])
    monkeypatch.setattr(raster, "_CHUNK", 50)
    assert np.array_equal(render(v, f, cam, 90, 70, meshes=[big]), whole)
    assert tuple(whole[0, 0]) != (255, 255, 255)  # the big triangle fills the background


def test_vertex_normals_of_sphere_are_radial():
    v, f = icosphere(3)
    n = vertex_normals(v, f)
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0)
    assert np.min((n * v).sum(1)) > 0.999


def test_polyline_overlay_with_and_without_depth_test():
    v, f = icosphere(3)
    cam = look_at((0, 0, 4), (0, 0, 0), fov=40)
    inside = np.array([[-0.5, 0.0, 0.0], [0.5, 0.0, 0.0]])  # a spine inside the body

    def red_pixels(img):
        return int(((img[..., 0] > 200) & (img[..., 1] < 60) & (img[..., 2] < 60)).sum())

    shown = render(v, f, cam, 120, 120, polylines=[inside])  # bare array: red, no depth test
    hidden = render(v, f, cam, 120, 120, polylines=[Polyline(inside, depth_test=True)])
    assert red_pixels(shown) > 30
    assert red_pixels(hidden) == 0
    # a curve lying on the front of the surface survives the depth test
    ang = np.linspace(-1.2, 1.2, 60)
    front = np.c_[np.sin(ang), np.zeros_like(ang), np.cos(ang)] * 1.0
    on = render(v, f, cam, 120, 120, polylines=[Polyline(front, depth_test=True, width=2)])
    assert red_pixels(on) > 40
    wide = render(v, f, cam, 120, 120, polylines=[Polyline(inside, width=5)])
    assert red_pixels(wide) > 1.5 * red_pixels(shown)


def test_several_meshes_each_with_its_colour():
    a = icosphere(3, 0.4, (-0.6, 0, 0))
    b = icosphere(3, 0.4, (0.6, 0, 0))
    cam = look_at((0, 0, 4), (0, 0, 0), fov=40)
    img = render(*a, cam, 160, 100, color=(1.0, 0, 0), meshes=[(b[0], b[1], "#0000ff")], specular=0).astype(int)
    (lx, rx), (ly, ry), _ = cam.project(np.array([[-0.6, 0, 0], [0.6, 0, 0]]), 160, 100)
    left, right = img[int(ly), int(lx)], img[int(ry), int(rx)]
    assert left[0] > 100 and left[2] < 20
    assert right[2] > 100 and right[0] < 20


def test_per_vertex_colours_are_interpolated():
    v, f = icosphere(3)
    col = np.where(v[:, :1] < 0, [[1.0, 0, 0]], [[0, 0, 1.0]])
    img = render(v, f, look_at((0, 0, 4)), 100, 100, color=col, specular=0).astype(int)
    assert img[50, 25, 0] > img[50, 25, 2] and img[50, 75, 2] > img[50, 75, 0]


def test_edges_darken_the_mesh():
    v, f = icosphere(2)
    plain = render(v, f, "side", 120, 90)
    wire = render(v, f, "side", 120, 90, edges=True)
    assert wire.astype(int).sum() < plain.astype(int).sum()


@pytest.mark.parametrize("view", raster.VIEWS)
def test_fit_camera_frames_all_points(view):
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(500, 3)) * [0.1, 0.15, 0.5] + [0, 0, -0.5]
    W, H = 200, 120
    cam = fit_camera(pts, view=view, aspect=W / H)
    sx, sy, depth = cam.project(pts, W, H)
    assert np.all(depth > 0)
    assert sx.min() >= 0 and sx.max() <= W and sy.min() >= 0 and sy.max() <= H
    # tight: the points reach close to one pair of image edges
    fill = max((sx.max() - sx.min()) / W, (sy.max() - sy.min()) / H)
    assert fill > 0.85
    # centred
    assert abs(0.5 * (sx.max() + sx.min()) - W / 2) < 0.02 * W


def test_fit_camera_orientation_conventions():
    front, back = np.array([[0, 0, 0.0]]), np.array([[0, 0, -1.0]])
    pts = np.array([[-0.1, -0.1, -1.0], [0.1, 0.1, 0.0]])
    side = fit_camera(pts, "side")
    assert side.project(front, 640, 480)[0][0] > side.project(back, 640, 480)[0][0]  # front (+Z) on the right
    top = fit_camera(pts, "top")
    assert top.project(front, 640, 480)[0][0] > top.project(back, 640, 480)[0][0]
    high, low = np.array([[0, 0.1, -0.5]]), np.array([[0, -0.1, -0.5]])
    assert top.project(high, 640, 480)[2][0] < top.project(low, 640, 480)[2][0]  # looks down: higher is nearer
    assert side.project(high, 640, 480)[1][0] < side.project(low, 640, 480)[1][0]  # Y up is image up


def test_fit_camera_axis_names_and_other_up_axes():
    pts = np.array([[-0.1, -0.1, -1.0], [0.1, 0.1, 0.0]])
    a, b = fit_camera(pts, "side", up="Y", front="+z"), fit_camera(pts, "side", up=(0, 1, 0), front=(0, 0, 1))
    assert np.allclose(a.eye, b.eye) and np.allclose(a.up, b.up)
    zup = fit_camera(pts, "side", up="z", front="y")  # a Z-up model facing +Y: image up is +Z
    assert np.allclose(zup.basis()[1], [0, 0, 1], atol=1e-9)
    with pytest.raises(PdeanimError, match="X, Y, Z"):
        fit_camera(pts, "side", up="w")


def test_bounds_box_form_frames_the_corners():
    box = np.array([[-1.0, -0.5, -2.0], [1.0, 0.5, 0.0]])
    cam = fit_camera(box, "three_quarter")
    corners = np.array([[x, y, z] for x in box[:, 0] for y in box[:, 1] for z in box[:, 2]])
    sx, sy, _ = cam.project(corners, 640, 480)
    assert sx.min() >= 0 and sx.max() <= 640 and sy.min() >= 0 and sy.max() <= 480


def test_triangles_behind_the_camera_are_skipped_not_drawn_wrong():
    v, f = icosphere(2)
    img = render(v, f, look_at((0, 0, -3), (0, 0, -10)), 64, 64)
    assert np.all(img == 255)


def test_empty_scene_is_background():
    img = render(np.zeros((0, 3)), np.zeros((0, 3), int), look_at((0, 0, 3)), 10, 8)
    assert img.shape == (8, 10, 3) and np.all(img == 255)


def test_errors_name_the_problem():
    v, f = icosphere(1)
    with pytest.raises(PdeanimError, match=r"face 3 .* outside 0\.\.41"):
        bad = f.copy()
        bad[3, 1] = 42
        render(v, bad, "side", 10, 10)
    with pytest.raises(PdeanimError, match="shape \\(V, 3\\)"):
        render(v[:, :2], f, "side")
    with pytest.raises(PdeanimError, match="NaN"):
        render(np.where(v > 0.9, np.nan, v), f, "side")
    with pytest.raises(PdeanimError, match="side, top, three_quarter"):
        render(v, f, "diagonal")
    with pytest.raises(PdeanimError, match="width must be a whole number"):
        render(v, f, "side", width=0)
    with pytest.raises(PdeanimError, match="valid: smooth, flat"):
        render(v, f, "side", 10, 10, shading="gouraud")
    with pytest.raises(PdeanimError, match="rrggbb"):
        render(v, f, "side", 10, 10, color="#12")
    with pytest.raises(PdeanimError, match="camera must be a Camera"):
        render(v, f, camera=42)
    with pytest.raises(PdeanimError, match="parallel"):
        look_at((0, 5, 0), (0, 0, 0), up=(0, 1, 0))
    with pytest.raises(PdeanimError, match="fov"):
        look_at((0, 0, 5), fov=0)
    with pytest.raises(PdeanimError, match="per-vertex colours"):
        render(v, f, "side", 10, 10, color=np.ones((3, 3)))
    with pytest.raises(PdeanimError, match=r"polylines\[0\]"):
        render(v, f, "side", 10, 10, polylines=[np.zeros((4, 2))])
    with pytest.raises(PdeanimError, match="meshes\\[0\\]"):
        render(v, f, "side", 10, 10, meshes=[(v,)])
    with pytest.raises(PdeanimError, match="non-finite"):
        fit_camera(np.full((3, 3), np.inf))
    with pytest.raises(PdeanimError, match="too large"):
        render(v, f, "side", 10000, 10000, supersample=2)


def test_vtk_backend_missing_gives_clear_error(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "pyvista", None)
    v, f = icosphere(1)
    with pytest.raises(PdeanimError, match="pip install pyvista"):
        raster.render_vtk(v, f, "side", 32, 24)


def test_vtk_backend_matches_numpy_silhouette():
    pytest.importorskip("pyvista", reason="pyvista (optional 'vtk' extra) is not installed")
    v, f = icosphere(4)
    cam = look_at((0, 0, 4), (0, 0, 0), fov=40)
    a = covered(render(v, f, cam, 160, 120))
    require_vtk_rendering()
    b = covered(raster.render_vtk(v, f, cam, 160, 120))
    assert b.sum() == pytest.approx(a.sum(), rel=0.05)
    assert (a & b).sum() > 0.95 * a.sum()


def test_vtk_scene_reuses_its_pipeline_and_follows_the_points():
    pytest.importorskip("pyvista", reason="pyvista (optional 'vtk' extra) is not installed")
    v, f = icosphere(3)
    cam = look_at((0, 0, 4), (0, 0, 0), fov=40)
    require_vtk_rendering()
    with raster.VtkScene() as scene:
        a = covered(scene.render(v, f, cam, 120, 90))
        pipeline = scene._pl
        b = covered(scene.render(v + [0.5, 0, 0], f, cam, 120, 90))  # same topology: points updated
        assert scene._pl is pipeline
        c = covered(scene.render(v + [0.5, 0, 0], f, cam, 120, 90, polylines=[v[5:10]]))
        assert scene._pl is not pipeline  # a polyline appeared: rebuilt
    cols = lambda m: np.nonzero(m)[1].mean()  # noqa: E731
    assert cols(b) > cols(a) + 5 and abs(cols(c) - cols(b)) < 2
