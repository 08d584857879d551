"""`pdeanim render`: npz in, mp4/gif/png out, no clobbering, clear errors."""

import numpy as np
import pytest
from PIL import Image

from pdeanim.animation import Animation
from pdeanim.cli import main
from pdeanim.io.npz import save_animation


def small_animation(F=6):
    u = np.linspace(0, 1, 10)
    v = np.linspace(0, 2 * np.pi, 8, endpoint=False)
    r = 0.08 * np.sin(np.pi * np.clip(u, 0.03, 0.97))
    faces = []
    for i in range(9):
        for j in range(8):
            a, b, c, d = i * 8 + j, i * 8 + (j + 1) % 8, (i + 1) * 8 + j, (i + 1) * 8 + (j + 1) % 8
            faces += [(a, c, b), (b, c, d)]
    fr, sp = [], []
    for k in range(F):
        lat = 0.1 * u ** 2 * np.sin(2 * np.pi * (u - k / F))
        x = lat[:, None] + r[:, None] * np.cos(v)
        y = r[:, None] * np.sin(v)
        z = np.broadcast_to(-u[:, None], x.shape)
        fr.append(np.stack([x, y, z], -1).reshape(-1, 3))
        sp.append(np.c_[lat, np.zeros(10), -u])
    return Animation(np.array(fr), np.array(faces), 12.0, np.array(sp), {}, "small")


@pytest.fixture
def npz(tmp_path):
    path = tmp_path / "anim.npz"
    save_animation(path, small_animation())
    return path


def test_render_gif_and_refuse_overwrite(npz, tmp_path, capsys):
    out = tmp_path / "p.gif"
    assert main(["render", str(npz), "-o", str(out), "--width", "64", "--height", "48", "--quiet"]) == 0
    with Image.open(out) as im:
        assert im.n_frames == 6 and im.size == (64, 48)
    assert "wrote" in capsys.readouterr().out
    before = out.read_bytes()
    assert main(["render", str(npz), "-o", str(out), "--width", "64", "--height", "48"]) == 2
    err = capsys.readouterr().err
    assert "already exists" in err and "--force" in err and "Traceback" not in err
    assert out.read_bytes() == before
    assert main(["render", str(npz), "-o", str(out), "--width", "32", "--height", "24", "--force",
                 "--quiet"]) == 0
    with Image.open(out) as im:
        assert im.size == (32, 24)


def test_render_mp4(npz, tmp_path):
    import imageio.v3 as iio

    out = tmp_path / "p.mp4"
    assert main(["render", str(npz), "-o", str(out), "--width", "64", "--height", "48", "--view", "top",
                 "--fps", "24", "--quiet"]) == 0
    assert iio.imread(out).shape == (6, 48, 64, 3)


def test_render_png_is_a_filmstrip(npz, tmp_path):
    out = tmp_path / "strip.png"
    assert main(["render", str(npz), "-o", str(out), "--width", "80", "--height", "60",
                 "--frames", "1,3,6", "--no-spine"]) == 0
    with Image.open(out) as im:
        assert im.size[0] > 2 * im.size[1]


def test_png_default_frames_follow_the_cycle_length(npz, tmp_path, capsys):
    # 6 frames: the paper's phases 1/24, 6/24, ... of the cycle become frames 1, 2, 3, 5, 6 (6 = closing = 0)
    out = tmp_path / "strip.png"
    assert main(["render", str(npz), "-o", str(out), "--width", "60", "--height", "45"]) == 0
    assert "frames 1, 2, 3, 5, 6 of 6" in capsys.readouterr().out


def test_unknown_output_extension_lists_valid(npz, tmp_path, capsys):
    assert main(["render", str(npz), "-o", str(tmp_path / "p.avi")]) == 2
    err = capsys.readouterr().err
    assert ".mp4" in err and ".gif" in err and ".png" in err
    assert not (tmp_path / "p.avi").exists()


def test_bad_inputs(tmp_path, capsys):
    assert main(["render", str(tmp_path / "missing.npz"), "-o", str(tmp_path / "p.gif")]) == 2
    assert "no such file" in capsys.readouterr().err
    (tmp_path / "x.obj").write_text("v 0 0 0\n")
    assert main(["render", str(tmp_path / "x.obj"), "-o", str(tmp_path / "p.gif")]) == 2
    err = capsys.readouterr().err
    assert ".npz" in err and ".glb" in err
    np.savez(tmp_path / "other.npz", a=np.zeros(3))
    assert main(["render", str(tmp_path / "other.npz"), "-o", str(tmp_path / "p.gif")]) == 2
    assert "not a pdeanim animation" in capsys.readouterr().err
    assert not (tmp_path / "p.gif").exists()


def test_glb_input_gives_a_clear_answer(tmp_path, capsys):
    # the glTF reader rejects this non-glTF file with a clear message, never a traceback
    bogus = tmp_path / "x.glb"
    bogus.write_bytes(b"not a glb")
    code = main(["render", str(bogus), "-o", str(tmp_path / "p.gif")])
    assert code == 2
    err = capsys.readouterr().err
    assert "x.glb" in err and "Traceback" not in err


def test_glb_round_trip_renders_the_unique_frames(tmp_path):
    import imageio.v3 as iio

    from pdeanim.io import gltf

    glb = tmp_path / "a.glb"
    gltf.write_morph_glb(glb, small_animation(F=6))
    out = tmp_path / "a.mp4"
    assert main(["render", str(glb), "-o", str(out), "--width", "64", "--height", "48", "--quiet"]) == 0
    assert iio.imread(out).shape[0] == 6  # the closing key is not rendered twice


def test_glb_reader_missing_message(tmp_path, capsys, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "pdeanim.io.gltf", None)  # as if the module did not exist
    bogus = tmp_path / "x.glb"
    bogus.write_bytes(b"glTF")
    assert main(["render", str(bogus), "-o", str(tmp_path / "p.gif")]) == 2
    assert "read_glb_animation" in capsys.readouterr().err


@pytest.mark.parametrize("args,needle", [(["--view", "front"], "invalid choice"),
                                         (["--backend", "opengl"], "invalid choice"),
                                         (["--width", "0"], ">= 1"),
                                         (["--frames", "a,b"], "frame numbers")])
def test_bad_options_are_rejected_by_argparse(npz, tmp_path, capsys, args, needle):
    with pytest.raises(SystemExit) as exc:
        main(["render", str(npz), "-o", str(tmp_path / "p.gif")] + args)
    assert exc.value.code == 2
    assert needle in capsys.readouterr().err


def test_bad_fps(npz, tmp_path, capsys):
    assert main(["render", str(npz), "-o", str(tmp_path / "p.gif"), "--fps", "-3"]) == 2
    assert "--fps" in capsys.readouterr().err


def test_vtk_backend_without_pyvista(npz, tmp_path, capsys, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "pyvista", None)
    assert main(["render", str(npz), "-o", str(tmp_path / "p.gif"), "--backend", "vtk"]) == 2
    assert "pyvista" in capsys.readouterr().err
