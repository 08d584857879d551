"""Preview files: MP4/GIF/PNG round trips through real readers, seamless loops, atomic no-clobber writes."""

import io

import numpy as np
import pytest
from conftest import require_vtk_rendering
from PIL import Image

from pdeanim.animation import Animation
from pdeanim.errors import PdeanimError
from pdeanim.render.video import Progress, render_animation, write_video


def frames(n=10, h=48, w=64):
    # smooth content (H.264 with 4:2:0 chroma keeps it well), each frame distinct (GIF merges identical ones)
    yy, xx = np.mgrid[0:h, 0:w]
    out = np.empty((n, h, w, 3), np.uint8)
    for k in range(n):
        phase = 2 * np.pi * k / max(n, 1)
        out[k, ..., 0] = 127 + 100 * np.sin(2 * np.pi * xx / w + phase)
        out[k, ..., 1] = 255 * yy / max(h - 1, 1)
        out[k, ..., 2] = 127 + 100 * np.cos(2 * np.pi * yy / h - phase)
    return out


def tube_animation(F=8, nu=12, nv=10):
    """A small swimming tube: snout at z=0, tail at z=-1, lateral wave in X."""
    u = np.linspace(0, 1, nu)
    v = np.linspace(0, 2 * np.pi, nv, endpoint=False)
    r = 0.08 * np.sin(np.pi * np.clip(u, 0.02, 0.98))
    faces = []
    for i in range(nu - 1):
        for j in range(nv):
            a, b, c, d = i * nv + j, i * nv + (j + 1) % nv, (i + 1) * nv + j, (i + 1) * nv + (j + 1) % nv
            faces += [(a, c, b), (b, c, d)]
    fr, sp = [], []
    for k in range(F):
        lat = 0.1 * u ** 2 * np.sin(2 * np.pi * (u - k / F))
        x = lat[:, None] + r[:, None] * np.cos(v)[None]
        y = r[:, None] * np.sin(v)[None] * 1.3
        z = np.broadcast_to(-u[:, None], x.shape)
        fr.append(np.stack([x, y, z], -1).reshape(-1, 3))
        sp.append(np.c_[lat, np.zeros(nu), -u])
    return Animation(np.array(fr), np.array(faces), 12.0, np.array(sp), {"species": "test"}, "tube")


def test_mp4_round_trip_frame_count_and_size(tmp_path):
    import imageio.v3 as iio

    path = tmp_path / "a.mp4"
    assert write_video(path, frames(10), fps=12) == 10
    back = iio.imread(path)
    assert back.shape == (10, 48, 64, 3)
    meta = iio.immeta(path)
    assert meta["codec"] == "h264" and meta["pix_fmt"].startswith("yuv420p") and meta["fps"] == 12
    # H.264 is lossy but close
    assert np.abs(back.astype(int) - frames(10).astype(int)).mean() < 6


def test_mp4_odd_size_is_padded_to_even(tmp_path):
    import imageio.v3 as iio

    path = tmp_path / "odd.mp4"
    write_video(path, iter(frames(3, 47, 63)), fps=24)
    assert iio.imread(path).shape == (3, 48, 64, 3)


def test_gif_round_trip_frame_count_duration_loop(tmp_path):
    path = tmp_path / "a.gif"
    write_video(path, list(frames(6)), fps=20)
    with Image.open(path) as im:
        assert im.n_frames == 6
        assert im.size == (64, 48)
        assert im.info.get("loop") == 0
        assert im.info.get("duration") == pytest.approx(50, abs=10)


def test_gif_loop_keeps_its_period(tmp_path):
    from pdeanim.render.video import gif_durations

    d = gif_durations(24, 24.0)  # 41.7 ms a frame is not a whole number of centiseconds
    assert sum(d) == 1000 and set(d) <= {40, 50} and len(d) == 24
    assert sum(gif_durations(10, 30.0)) == 330  # 1/3 s to the nearest 10 ms
    path = tmp_path / "p.gif"
    write_video(path, frames(24), fps=24)
    total = 0
    with Image.open(path) as im:
        for k in range(im.n_frames):
            im.seek(k)
            total += im.info["duration"]
    assert total == 1000


def test_png_single_image_and_refuses_many(tmp_path):
    img = frames(1)[0]
    write_video(tmp_path / "one.png", img)
    assert np.array_equal(np.asarray(Image.open(tmp_path / "one.png")), img)
    with pytest.raises(PdeanimError, match="holds one image"):
        write_video(tmp_path / "two.png", frames(2))
    assert not (tmp_path / "two.png").exists()


def test_float_frames_are_taken_as_unit_range(tmp_path):
    write_video(tmp_path / "f.png", np.full((4, 6, 3), 0.5))
    assert np.all(np.asarray(Image.open(tmp_path / "f.png")) == 128)


def test_refuses_to_overwrite_without_force(tmp_path):
    path = tmp_path / "a.gif"
    write_video(path, frames(2))
    before = path.read_bytes()
    with pytest.raises(PdeanimError, match="already exists.*--force"):
        write_video(path, frames(3))
    assert path.read_bytes() == before
    write_video(path, frames(3), force=True)
    with Image.open(path) as im:
        assert im.n_frames == 3


def test_bad_inputs_leave_no_file(tmp_path):
    with pytest.raises(PdeanimError, match=r"'.avi'.*\.mp4.*\.gif.*\.png"):
        write_video(tmp_path / "x.avi", frames(2))
    with pytest.raises(PdeanimError, match="no frames"):
        write_video(tmp_path / "e.mp4", iter([]))
    with pytest.raises(PdeanimError, match="no frames"):
        write_video(tmp_path / "e.png", [])
    with pytest.raises(PdeanimError, match=r"frame 1: size"):
        write_video(tmp_path / "m.mp4", [frames(1)[0], frames(1, 32, 32)[0]])
    with pytest.raises(PdeanimError, match=r"frame 1: size"):
        write_video(tmp_path / "m.gif", [frames(1)[0], frames(1, 32, 32)[0]])
    with pytest.raises(PdeanimError, match=r"frame 0: expected an \(H, W, 3\)"):
        write_video(tmp_path / "b.gif", [np.zeros((4, 4, 5))])
    with pytest.raises(PdeanimError, match="fps"):
        write_video(tmp_path / "c.gif", frames(2), fps=0)
    assert list(tmp_path.iterdir()) == []  # no output and no temporary left behind


def test_render_animation_writes_exactly_the_stored_frames(tmp_path):
    import imageio.v3 as iio

    anim = tube_animation(F=8)
    path = render_animation(anim, tmp_path / "tube.mp4", width=96, height=64, view="top", quiet=True)
    back = iio.imread(path)
    assert back.shape == (8, 64, 96, 3)  # F frames, no closing duplicate of frame 0
    assert iio.immeta(path)["duration"] == pytest.approx(anim.duration, abs=0.01)  # T = F / fps
    # the loop is seamless: the last frame differs from the first by one step, like any two neighbours
    diff = [np.abs(back[k].astype(int) - back[(k + 1) % 8].astype(int)).mean() for k in range(8)]
    assert max(diff) < 3 * min(diff) + 1
    assert min(diff) > 0


def test_render_animation_gif_and_png(tmp_path):
    anim = tube_animation(F=6)
    render_animation(anim, tmp_path / "t.gif", width=80, height=60, quiet=True)
    with Image.open(tmp_path / "t.gif") as im:
        assert im.n_frames == 6
    render_animation(anim, tmp_path / "t.png", width=80, height=60)
    with Image.open(tmp_path / "t.png") as im:
        assert im.size[0] > im.size[1] > 0  # a filmstrip is wide


def test_render_animation_refuses_early(tmp_path):
    anim = tube_animation(F=4)
    (tmp_path / "t.mp4").write_bytes(b"keep")
    with pytest.raises(PdeanimError, match="already exists"):
        render_animation(anim, tmp_path / "t.mp4", quiet=True)
    assert (tmp_path / "t.mp4").read_bytes() == b"keep"
    with pytest.raises(PdeanimError, match="valid: numpy, vtk"):
        render_animation(anim, tmp_path / "u.mp4", backend="opengl")
    with pytest.raises(PdeanimError, match="valid views"):
        render_animation(anim, tmp_path / "u.mp4", view="front", quiet=True)
    assert not (tmp_path / "u.mp4").exists()


def test_progress_line():
    class Tty(io.StringIO):
        def isatty(self):
            return True

    s = io.StringIO()
    p = Progress(3, stream=s)
    for _ in range(3):
        p.update()
    p.close("done")
    assert s.getvalue() == "rendering 3/3 done\n"  # not a tty: just the final line
    t = Tty()
    p = Progress(2, stream=t)
    p.update()
    p.update()
    p.close()
    assert t.getvalue() == "\rrendering 1/2\rrendering 2/2\rrendering 2/2\n"


def test_render_animation_vtk_backend(tmp_path):
    pytest.importorskip("pyvista", reason="pyvista (optional 'vtk' extra) is not installed")
    anim = tube_animation(F=4)
    require_vtk_rendering()
    render_animation(anim, tmp_path / "v.gif", width=64, height=48, backend="vtk", quiet=True)
    with Image.open(tmp_path / "v.gif") as im:
        assert im.n_frames == 4 and im.size == (64, 48)
