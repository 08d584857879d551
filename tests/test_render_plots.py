"""Paper-style figures: every one writes a real, non-empty PNG; frame numbering; errors."""

import numpy as np
import pytest
from PIL import Image

from pdeanim.animation import Animation
from pdeanim.errors import PdeanimError
from pdeanim.render.plots import filmstrip, filmstrip_indices, plot_spine_cycle, side_by_side, surface_picture


def tube(nu=14, nv=12, bend=0.0):
    u = np.linspace(0, 1, nu)
    v = np.linspace(0, 2 * np.pi, nv, endpoint=False)
    r = 0.08 * np.sin(np.pi * np.clip(u, 0.03, 0.97))
    lat = bend * u ** 2
    x = lat[:, None] + r[:, None] * np.cos(v)[None]
    y = 1.3 * r[:, None] * np.sin(v)[None]
    z = np.broadcast_to(-u[:, None], x.shape)
    verts = np.stack([x, y, z], -1)
    faces = []
    for i in range(nu - 1):
        for j in range(nv):
            a, b, c, d = i * nv + j, i * nv + (j + 1) % nv, (i + 1) * nv + j, (i + 1) * nv + (j + 1) % nv
            faces += [(a, c, b), (b, c, d)]
    spine = np.c_[lat, np.zeros(nu), -u]
    return verts.reshape(-1, 3), np.array(faces), spine, verts  # verts (nu, nv, 3): rings = boundary curves


def animation(F=24):
    fr, sp = [], []
    for k in range(F):
        v, f, s, _ = tube(bend=0.1 * np.sin(2 * np.pi * k / F))
        fr.append(v)
        sp.append(s)
    return Animation(np.array(fr), f, 24.0, np.array(sp), {}, "bend")


def read_png(path):
    assert path.stat().st_size > 1000
    with Image.open(path) as im:
        assert im.format == "PNG"
        return np.asarray(im.convert("RGB"))


def test_spine_cycle_png(tmp_path):
    a = animation(12)
    path = plot_spine_cycle(a.spine, tmp_path / "spine.png")
    img = read_png(path)
    assert img.shape[1] > img.shape[0] > 100
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 20  # coloured by phase, not one colour


def test_spine_cycle_errors(tmp_path):
    with pytest.raises(PdeanimError, match=r"\(F, S, 3\)"):
        plot_spine_cycle(np.zeros((3, 4)), tmp_path / "s.png")
    with pytest.raises(PdeanimError, match="must differ"):
        plot_spine_cycle(np.zeros((2, 5, 3)), tmp_path / "s.png", axis_along=0, axis_lateral=0)
    with pytest.raises(PdeanimError, match="0, 1 or 2"):
        plot_spine_cycle(np.zeros((2, 5, 3)), tmp_path / "s.png", axis_along=3)
    with pytest.raises(PdeanimError, match="ending in .png"):
        plot_spine_cycle(animation(2).spine, tmp_path / "s.jpg")
    with pytest.raises(PdeanimError, match="body length must be positive"):
        plot_spine_cycle(np.zeros((2, 5, 3)), tmp_path / "s.png")
    assert list(tmp_path.iterdir()) == []


def test_filmstrip_numbering_closing_frame_and_wrap():
    assert filmstrip_indices((1, 6, 12, 18, 24), 24) == [
        (1, 1, ""), (6, 6, ""), (12, 12, ""), (18, 18, ""), (24, 0, "= frame 0 (closing)")]
    assert filmstrip_indices((0, 12, 18), 12) == [(0, 0, ""), (12, 0, "= frame 0 (closing)"),
                                                  (18, 6, "= frame 6 (wrapped)")]
    with pytest.raises(PdeanimError, match="whole numbers >= 0"):
        filmstrip_indices((-1,), 24)
    with pytest.raises(PdeanimError, match="whole numbers >= 0"):
        filmstrip_indices((1.5,), 24)


def test_filmstrip_png_and_no_clobber(tmp_path):
    a = animation(24)
    path = filmstrip(a, tmp_path / "strip.png", width=120, height=90, supersample=1)
    img = read_png(path)
    assert img.shape[1] > 3 * img.shape[0]  # five panels side by side
    with pytest.raises(PdeanimError, match="already exists"):
        filmstrip(a, path, width=120, height=90)
    filmstrip(a, path, frames=(1, 2), width=120, height=90, force=True, spine=True)
    with pytest.raises(PdeanimError, match="at least one"):
        filmstrip(a, tmp_path / "none.png", frames=())


def test_filmstrip_closing_frame_matches_frame_zero(tmp_path):
    # frame 24 of a 24-frame cycle is rendered from frame 0, so its panel equals the frame-0 panel
    from pdeanim.render.video import animation_camera, render_frames

    a = animation(24)
    cam = animation_camera(a, "three_quarter", 80, 60)
    f0, f24 = render_frames(a, [filmstrip_indices((0,), 24)[0][1], filmstrip_indices((24,), 24)[0][1]], 80, 60,
                            camera=cam)
    assert np.array_equal(f0, f24)


def test_surface_picture_png(tmp_path):
    v, f, spine, grid = tube(bend=0.1)
    path = surface_picture(v, f, spine, tmp_path / "fig1.png", boundary_curves=grid[::4], title="PDE surface")
    img = read_png(path)
    red = (img[..., 0] > 180) & (img[..., 1] < 80) & (img[..., 2] < 80)
    assert red.sum() > 50  # the spine is drawn
    assert np.all(img[0, 0] == 255)  # clean white background
    surface_picture(v, f, None, tmp_path / "plain.png")
    with pytest.raises(PdeanimError, match=r"\(C, K, 3\)"):
        surface_picture(v, f, spine, tmp_path / "bad.png", boundary_curves=np.zeros((2, 3, 2)))


def test_side_by_side_png(tmp_path):
    v, f, spine, grid = tube()
    v2, f2, _, _ = tube(bend=0.2)
    path = side_by_side([(v, f, "mesh", {"shading": "flat", "edges": True}), (grid[::3], None, "curves"),
                         (v2, f2, "PDE surface", {"color": "#d9a066"})], tmp_path / "fig12.png",
                        width=160, height=120, title="Fig. 12")
    img = read_png(path)
    assert img.shape[1] > 2 * img.shape[0]
    with pytest.raises(PdeanimError, match="panel 0 must be"):
        side_by_side([(v, f)], tmp_path / "bad.png")
    with pytest.raises(PdeanimError, match="at least one panel"):
        side_by_side([], tmp_path / "bad.png")
