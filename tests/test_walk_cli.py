"""``pdeanim walk`` end to end: the files it writes, read back the way an outside tool reads them."""

import json
from pathlib import Path

import numpy as np
import pytest

from pdeanim.cli import main
from pdeanim.io.gltf import read_glb_animation

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"
HUMAN = DATA / "human"
FAST = ["--grid", "11x41", "--frames", "24", "--quiet"]


def _soles(frames, faces):
    """Sole vertices found from the mesh alone: the lowest ones, per connected piece (the feet)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    V = frames.shape[1]
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    _, comp = connected_components(coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(V, V)), directed=False)
    lowest = frames[..., 1].min(axis=0)
    low = lowest < lowest.min() + 0.003
    pieces = np.unique(comp[low])
    assert len(pieces) == 2, "expected two feet touching the floor"
    x = {c: frames[:, comp == c, 0].mean() for c in pieces}
    left, right = sorted(pieces, key=lambda c: -x[c])
    return {"l": np.nonzero(low & (comp == left))[0], "r": np.nonzero(low & (comp == right))[0]}


def _outside_metrics(frames, faces, contact=0.005):
    """Stance per foot, both-airborne frames, penetration and slide measured on vertices only."""
    soles = _soles(frames, faces)
    out = {"penetration": max(0.0, -float(frames[..., 1].min()))}
    c = {}
    slide = 0.0
    for s, idx in soles.items():
        y = frames[:, idx, 1]
        c[s] = y.min(axis=1) <= contact
        out[f"stance_{s}"] = float(c[s].mean())
        for k in range(len(frames) - 1):
            both = (y[k] <= contact) & (y[k + 1] <= contact)
            if both.any():
                d = frames[k + 1, idx[both]][:, [0, 2]] - frames[k, idx[both]][:, [0, 2]]
                slide = max(slide, float(np.linalg.norm(d, axis=1).mean()))
    out["airborne"] = float((~c["l"] & ~c["r"]).mean())
    out["max_slide_per_frame"] = slide
    return out


def test_walk_run_glb(tmp_path, capsys):
    out = tmp_path / "x.glb"
    assert main(["walk", "--gait", "run", "-o", str(out), *FAST]) == 0
    frames, faces, times = read_glb_animation(out)
    assert len(times) == 25 and np.allclose(frames[-1], frames[0])  # closing key = frame 0
    m = _outside_metrics(frames[:-1], faces)
    assert m["penetration"] <= 0.002
    assert abs(m["stance_l"] - 0.35) <= 0.06 and abs(m["stance_r"] - 0.35) <= 0.06
    assert m["airborne"] > 0.1  # a run has flight
    assert m["max_slide_per_frame"] < 0.005  # planted soles stay put in the world frame
    assert frames[..., 1].max() < 1.9


def test_walk_default_and_in_place_with_report(tmp_path, capsys):
    out = tmp_path / "w.glb"
    assert main(["walk", "-o", str(out), "--in-place", "--report", *FAST]) == 0
    text = capsys.readouterr().out
    assert "vertices.stance_l" in text and "closure.vertex_pose_m" in text
    rep = json.loads((tmp_path / "w.glb.report.json").read_text())
    v = rep["metrics"]["vertices"]
    assert v["flight"] == 0.0 and v["penetration_m"] <= 0.002 and v["slide_per_step_m_max"] <= 0.01
    frames, faces, _ = read_glb_animation(out)
    assert np.ptp(frames[:-1, :, 2].mean(axis=1)) < 0.2  # in place
    assert _outside_metrics(frames[:-1], faces)["airborne"] == 0.0  # walking: never both feet in the air


@pytest.mark.parametrize("name", ["c.npz", "c.pc2", "seq/"])
def test_other_formats(tmp_path, name):
    out = tmp_path / name
    assert main(["walk", "--gait", "paper", "--skinning", "dqs", "-o", str(out), *FAST]) == 0
    assert out.exists()


def test_bvh_in_place(tmp_path):
    bvh = HUMAN / "cmu_12_03.bvh"
    if not bvh.exists():
        pytest.skip(f"test data {bvh} is absent")
    out = tmp_path / "b.glb"
    assert main(["walk", "--bvh", str(bvh), "--in-place", "-o", str(out), *FAST]) == 0
    frames, _, _ = read_glb_animation(out)
    assert frames[..., 1].min() >= -0.002  # grounded on the soles
    assert np.abs(frames[-1] - frames[0]).max() < 1e-5


def test_errors(tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["walk", "--gait", "jog", "-o", str(tmp_path / "a.glb")])
    assert "valid gaits: walk, run, paper" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["walk", "--skinning", "xyz", "-o", str(tmp_path / "a.glb")])
    assert "lbs, dqs" in capsys.readouterr().err
    assert main(["walk", "-o", str(tmp_path / "a.xyz")]) == 2
    assert "valid" in capsys.readouterr().err
    assert main(["walk", "--body", "robot", "-o", str(tmp_path / "a.glb")]) == 2
    assert "mannequin" in capsys.readouterr().err
    assert main(["walk", "--bvh", str(tmp_path / "none.bvh"), "-o", str(tmp_path / "a.glb")]) == 2
    assert "no such file" in capsys.readouterr().err
    assert main(["walk", "--mesh", str(tmp_path / "none.obj"), "-o", str(tmp_path / "a.glb")]) == 2
    assert "no such file" in capsys.readouterr().err
    out = tmp_path / "dup.glb"
    out.write_bytes(b"")
    assert main(["walk", "-o", str(out), *FAST]) == 2
    assert "already exists" in capsys.readouterr().err
    bvh = HUMAN / "cmu_12_03.bvh"
    if bvh.exists():
        assert main(["walk", "--bvh", str(bvh), "--frames", "10", "--fps", "30", "-o", str(tmp_path / "b.glb")]) == 2
        assert "not both" in capsys.readouterr().err


def test_filmstrip(tmp_path):
    out = tmp_path / "s.npz"
    strip = tmp_path / "strip.png"
    assert main(["walk", "-o", str(out), "--filmstrip", str(strip), *FAST]) == 0
    from PIL import Image

    assert Image.open(strip).size[0] > Image.open(strip).size[1]  # five panels side by side


def test_frames_and_fps_set_the_period(tmp_path):
    out = tmp_path / "f.npz"
    assert main(["walk", "--frames", "20", "--fps", "20", "-o", str(out), "--grid", "11x41", "--quiet"]) == 0
    from pdeanim.io.npz import load_animation

    a = load_animation(out)
    assert a.n_frames == 20 and abs(a.fps - 20) < 1e-9


def test_demo_outputs(tmp_path, capsys):
    from pdeanim.cli.walk import walk_demo_outputs

    paths = walk_demo_outputs(tmp_path, force=False)
    assert [p.name for p in paths] == ["mannequin_walk.glb", "mannequin_run.glb"]
    assert all(p.stat().st_size > 0 for p in paths)
