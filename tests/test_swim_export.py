"""`pdeanim swim` end to end: every output format, the Khronos validator, read-back, errors."""

import json

import numpy as np
import pytest

from pdeanim.cli import main
from pdeanim.io import gltf as G
from pdeanim.io.npz import load_animation


def run_cli(tmp_path, monkeypatch, *argv):
    monkeypatch.chdir(tmp_path)
    return main(list(argv))


def test_eel_glb_exact_command_validates_and_reloads(tmp_path, monkeypatch, capsys):
    assert run_cli(tmp_path, monkeypatch, "swim", "--species", "eel", "-o", "x.glb") == 0
    err = capsys.readouterr().err
    assert "wrote x.glb" in err
    path = tmp_path / "x.glb"
    why = G.validator_available()
    if why is None:
        report = G.validate(path)
        assert report["errors"] == 0 and report["warnings"] == 0, report["messages"][:5]
    frames, faces, times = G.read_glb_animation(path)
    assert len(times) == 25 and times[-1] == pytest.approx(1.0)  # closing key at T
    np.testing.assert_allclose(frames[-1], frames[0], atol=1e-6)
    anim = G.load_glb_animation(path)
    assert anim.n_frames == 24
    # the metadata travels with the file
    assert anim.metadata["parameters"]["species"] == "eel"
    assert anim.metadata["metrics"]["travelling_index"] >= 0.5
    # the same cycle written as .npz holds the float64 frames; the glb holds them as float32
    assert run_cli(tmp_path, monkeypatch, "swim", "--species", "eel", "-o", "x.npz") == 0
    raw = load_animation(tmp_path / "x.npz")
    np.testing.assert_allclose(anim.frames, raw.frames.astype(np.float32), atol=2e-7)
    np.testing.assert_array_equal(anim.faces, raw.faces)
    if why is not None:
        pytest.skip(f"glTF validator unavailable: {why}")


def test_paper_dolphin_exact_command(tmp_path, monkeypatch, capsys):
    assert run_cli(tmp_path, monkeypatch, "swim", "--model", "paper", "--species", "dolphin", "-o", "x.glb") == 0
    err = capsys.readouterr().err
    assert "note:" in err and "1.3 Hz" in err and "Using 1 Hz" in err
    anim = G.load_glb_animation(tmp_path / "x.glb")
    assert anim.metadata["parameters"]["loop"]["frequencies_hz"] == [1.0]
    d = anim.frames - anim.frames.mean(axis=0)
    assert np.abs(d[..., 1]).max() > 50 * np.abs(d[..., 0]).max()  # vertical plane
    if G.validator_available() is None:
        report = G.validate(tmp_path / "x.glb")
        assert report["errors"] == 0 and report["warnings"] == 0


def test_npz_has_everything(tmp_path, monkeypatch, capsys):
    assert run_cli(tmp_path, monkeypatch, "swim", "--species", "shark", "--grid", "21x21", "--frames", "12",
                   "--fps", "12", "--report", "-o", "s.npz") == 0
    out = capsys.readouterr().out
    assert "travelling index" in out and "seam error" in out and "Strouhal" in out
    anim, extra = load_animation(tmp_path / "s.npz", with_extra=True)
    assert anim.n_frames == 12 and anim.spine.shape == (12, 101, 3)
    m = anim.metadata["metrics"]
    for key in ("seam_error", "tail_amplitude", "envelope", "wavelength", "travelling_index", "strouhal",
                "midline_length_change", "volume_change", "time_per_frame_s"):
        assert key in m
    assert anim.metadata["parameters"]["grid"] == [21, 21]
    assert extra["rest_grid"].shape == (5 * 20 + 1, 20, 3)
    assert extra["rest_vertices"].shape == anim.frames.shape[1:]
    json.dumps(anim.metadata)  # JSON-clean (no inf/NaN)


def test_pc2_obj_sequence_and_length(tmp_path, monkeypatch):
    assert run_cli(tmp_path, monkeypatch, "swim", "--species", "tropical", "--grid", "21x21", "-o", "t.pc2") == 0
    assert (tmp_path / "t.pc2").is_file() and (tmp_path / "t.obj").is_file()
    from pdeanim.io.pointcache import read_pc2

    frames = read_pc2(tmp_path / "t.pc2")
    obj = load_animation  # noqa: F841
    assert frames.shape[0] == 24
    assert run_cli(tmp_path, monkeypatch, "swim", "--species", "trout", "--grid", "21x21", "-o", "seq/") == 0
    assert len(list((tmp_path / "seq").glob("*.obj"))) == 24
    assert run_cli(tmp_path, monkeypatch, "swim", "--species", "trout", "--grid", "21x21", "--length", "0.3",
                   "-o", "m.npz") == 0
    anim, extra = load_animation(tmp_path / "m.npz", with_extra=True)
    assert np.ptp(extra["rest_vertices"][:, 2]) == pytest.approx(0.3, rel=1e-6)
    assert np.ptp(anim.frames[..., 2]) < 0.31
    assert anim.metadata["units"] == "m"


def test_plots(tmp_path, monkeypatch):
    assert run_cli(tmp_path, monkeypatch, "swim", "--species", "eel", "--grid", "21x21", "-o", "e.npz",
                   "--plot", "spine.png", "--filmstrip", "strip.png") == 0
    assert (tmp_path / "spine.png").stat().st_size > 1000 and (tmp_path / "strip.png").stat().st_size > 1000


def test_errors(tmp_path, monkeypatch, capsys):
    with pytest.raises(SystemExit) as exc:
        run_cli(tmp_path, monkeypatch, "swim", "--species", "salmon", "-o", "x.glb")
    assert exc.value.code == 2
    capsys.readouterr()
    with pytest.raises(SystemExit):
        run_cli(tmp_path, monkeypatch, "swim", "--model", "lighthill", "-o", "x.glb")
    assert "valid models: travelling, paper" in capsys.readouterr().err
    assert run_cli(tmp_path, monkeypatch, "swim", "-o", "x.xyz") == 2
    assert "valid:" in capsys.readouterr().err
    assert run_cli(tmp_path, monkeypatch, "swim", "--model", "paper", "--tail-amplitude", "0.1", "-o", "x.glb") == 2
    assert "travelling model only" in capsys.readouterr().err
    assert run_cli(tmp_path, monkeypatch, "swim", "--envelope", "box", "-o", "x.glb") == 2
    assert "valid envelopes" in capsys.readouterr().err
    assert run_cli(tmp_path, monkeypatch, "swim", "--model", "paper", "--species", "dolphin", "--loop", "error",
                   "-o", "x.glb") == 2
    assert "does not loop" in capsys.readouterr().err
    (tmp_path / "y.npz").write_bytes(b"")
    assert run_cli(tmp_path, monkeypatch, "swim", "--grid", "11x11", "-o", "y.npz") == 2
    assert "already exists" in capsys.readouterr().err


def test_species_error_lists_valid(tmp_path, monkeypatch, capsys):
    with pytest.raises(SystemExit):
        run_cli(tmp_path, monkeypatch, "swim", "--species", "salmon", "-o", "x.glb")
    assert "valid species: eel, trout, tropical, shark, dolphin" in capsys.readouterr().err


def _obj_vertices(path):
    return np.array([[float(x) for x in line.split()[1:4]] for line in open(path) if line.startswith("v ")])


def test_mesh_fit_swim_transfer(tmp_path, monkeypatch, capsys):
    from pathlib import Path

    data = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "fish" / "blub_low.obj"
    if not data.is_file():
        pytest.skip(f"test data {data} is not available")
    assert run_cli(tmp_path, monkeypatch, "swim", "--mesh", str(data), "--species", "tropical", "-o", "x.glb",
                   "--quiet") == 0
    anim = G.load_glb_animation(tmp_path / "x.glb")
    src = _obj_vertices(data)
    assert anim.n_vertices == len(src) == 945  # the user's vertices, in file order
    np.testing.assert_allclose(anim.frames[0], src, atol=1e-6)  # frame 0 is the user's mesh (float32 file)
    rest_dist = np.linalg.norm(anim.frames - src[None], axis=-1)
    assert np.median(rest_dist) < 0.2 * np.ptp(src[:, 2])  # still that fish, moved by the wave only
    m = anim.metadata["metrics"]["from_vertices"]
    assert m["travelling_index"] >= 0.5 and m["direction"] == "head-to-tail"
    assert m["seam_continuity"] < 1.5
    assert anim.metadata["metrics"]["seam_error"] <= 1e-9
    if G.validator_available() is None:
        report = G.validate(tmp_path / "x.glb")
        assert report["errors"] == 0 and report["warnings"] == 0
    # by default frame 0 is the input mesh bit for bit; --mesh-is-rest takes the mesh as the unbent pose
    assert run_cli(tmp_path, monkeypatch, "swim", "--mesh", str(data), "--species", "tropical", "-o", "z.npz",
                   "--quiet") == 0
    z = load_animation(tmp_path / "z.npz")
    np.testing.assert_allclose(z.frames[0], src, atol=1e-12)
    assert z.metadata["transfer"]["displacement_from"] == "frame 0"
    assert run_cli(tmp_path, monkeypatch, "swim", "--mesh", str(data), "--species", "tropical", "-o", "r.npz",
                   "--mesh-is-rest", "--quiet") == 0
    r = load_animation(tmp_path / "r.npz")
    assert r.metadata["transfer"]["displacement_from"] == "rest pose"
    assert np.abs(r.frames[0] - src).max() > 1e-3  # the wave at t = 0 bends it
    assert run_cli(tmp_path, monkeypatch, "swim", "--mesh", "nope.obj", "-o", "y.glb") == 2
    assert "no such file" in capsys.readouterr().err


def test_demo_outputs(tmp_path, capsys):
    from pdeanim.cli.swim import demo_outputs

    written = demo_outputs(tmp_path)
    names = sorted(p.name for p in written)
    assert "trout_swim.glb" in names and "trout_spine_cycle.png" in names
    assert any(n.startswith("trout_swim.") and n.endswith((".mp4", ".gif")) for n in names)
    for p in written:
        assert p.stat().st_size > 1000
    assert "travelling index" in capsys.readouterr().out


def test_help_is_cheap():
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-c", "import sys; from pdeanim.cli import main; "
                          "sys.argv=['pdeanim','swim','--help']; main()"], capture_output=True, text=True)
    assert "--species" in out.stdout and "--model" in out.stdout and "spine_length/2π" in out.stdout


def test_usd(tmp_path, monkeypatch):
    pytest.importorskip("pxr", reason="the USD extra (usd-core) is not installed")
    assert run_cli(tmp_path, monkeypatch, "swim", "--species", "eel", "--grid", "11x17", "-o", "e.usda",
                   "--quiet") == 0
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.Open(str(tmp_path / "e.usda"))
    meshes = [p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)]
    assert len(meshes) == 1
    pts = UsdGeom.Mesh(meshes[0]).GetPointsAttr()
    times = pts.GetTimeSamples()
    assert len(times) == 25  # 24 frames + the closing key
    np.testing.assert_allclose(np.array(pts.Get(times[0])), np.array(pts.Get(times[-1])), atol=1e-6)
