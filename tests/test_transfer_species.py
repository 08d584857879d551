"""Transfer of a built-in species' animation (model frame) onto a user's fish mesh in any orientation.

The source of ``pdeanim swim --species`` is in the model frame (snout at the origin, body along −Z,
dorsal +Y, lateral X, L = 1), so only the target is aligned (as ``pdeanim fit`` aligns it). A fish must
bend towards its own lateral axis whatever the file's axes are; before the fix an eel, whose bent
frame 0 is wider than high, made Blub flap up and down.
"""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pdeanim.extract.load import load_mesh
from pdeanim.extract.sections import Alignment
from pdeanim.io.npz import load_animation
from pdeanim.metrics.swim import lateral_from_frames, midline_lengths
from pdeanim.transfer import (FISH_AXIAL_WEIGHT, FISH_FAR, auto_alignment, source_model_alignment,
                              transfer_animation)

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data" / "fish"
pytestmark = pytest.mark.skipif(not (DATA / "blub_low.obj").exists(), reason=f"Blub test meshes not found in {DATA}")

# Blub's file frame: body along Z (head +Z), dorsal +Y, lateral X. Copies: body along X; Z up (dorsal +Z).
R_ALONG_X = np.array([[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]])  # z -> x, y kept
R_Z_UP = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])  # y -> z, z -> -y
TARGETS = {"blub_low": np.eye(3), "along_x": R_ALONG_X, "z_up": R_Z_UP}


def _cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "pdeanim.cli", *args], capture_output=True, text=True, cwd=cwd)


def _v_lines(path):
    return np.array([[float(x) for x in line.split()[1:4]] for line in open(path) if line.startswith("v ")])


def _rotated_copy(R, path):
    """blub_low.obj with every v and vn line rotated by R; every other line (faces, order) kept."""
    out = []
    for line in (DATA / "blub_low.obj").read_text().splitlines():
        if line.startswith(("v ", "vn ")):
            tok = line.split()
            p = np.array([float(t) for t in tok[1:4]]) @ R.T
            line = tok[0] + " " + " ".join(f"{x:.9g}" for x in p)
        out.append(line)
    path.write_text("\n".join(out) + "\n")
    return path


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("species_transfer")
    for sp in ("eel", "trout"):
        r = _cli("swim", "--species", sp, "--frames", "16", "--quiet", "-o", f"{sp}.npz", cwd=tmp)
        assert r.returncode == 0, r.stderr
    targets = {"blub_low": DATA / "blub_low.obj"}
    for name in ("along_x", "z_up"):
        targets[name] = _rotated_copy(TARGETS[name], tmp / f"blub_{name}.obj")
    return tmp, targets


def _dominant_direction(frames):
    d = (frames - frames[0]).reshape(-1, 3)
    return np.linalg.svd(d, full_matrices=False)[2][0]


def _midline_change(frames):
    lengths = midline_lengths(lateral_from_frames(frames)["centroids"])
    return float(np.max(np.abs(lengths / lengths.mean() - 1.0)))


@pytest.mark.parametrize("target", list(TARGETS))
@pytest.mark.parametrize("species", ["eel", "trout"])
def test_species_transfer_bends_the_target_towards_its_own_lateral_axis(work, species, target):
    tmp, targets = work
    path = targets[target]
    r = _cli("transfer", f"{species}.npz", "--to", str(path), "-o", f"out_{species}_{target}.npz", cwd=tmp)
    assert r.returncode == 0, r.stderr
    assert "alignment: model frame" in r.stderr and "principal axes" not in r.stderr
    out = load_animation(tmp / f"out_{species}_{target}.npz")
    v = _v_lines(path)
    mesh = load_mesh(path)
    assert out.frames.shape == (16, len(v), 3)
    np.testing.assert_array_equal(out.frames[0], v)  # frame 0 is the file's v lines, bit for bit
    np.testing.assert_array_equal(out.faces, mesh.faces)  # vertex order and faces kept
    R = TARGETS[target]
    lateral, dorsal, body = R @ [1.0, 0, 0], R @ [0, 1.0, 0], R @ [0, 0, 1.0]
    dom = _dominant_direction(out.frames)
    assert abs(dom @ lateral) > 0.99, (dom, lateral)  # side to side ...
    assert abs(dom @ dorsal) < 0.05 and abs(dom @ body) < 0.1  # ... not up and down
    # the cycle keeps the body's length: eel's frame 0 is strongly bent, and the default
    # (frame 0 = the mesh) carries that bend negated as an offset; swim --mesh pays the same (3.7 % on Blub)
    assert _midline_change(out.frames) < (0.035 if species == "eel" else 0.02)


@pytest.mark.parametrize("target", list(TARGETS))
@pytest.mark.parametrize("species", ["eel", "trout"])
def test_species_alignment_scales_the_target_to_the_model_length(work, species, target):
    tmp, targets = work
    anim, extra = load_animation(tmp / f"{species}.npz", with_extra=True)
    rest = extra["rest_vertices"]
    mesh = load_mesh(targets[target])
    src = source_model_alignment(anim.metadata)
    assert src is not None and src.info["mode"] == "model frame" and src.scale == 1.0
    al = auto_alignment(rest, anim.faces, mesh.vertices, mesh.faces, source_alignment=src)
    q = al.to_model(mesh.vertices)
    # the target lies along -Z from the snout at z = 0, as long as the source (L = 1) to 2 %
    assert abs(np.ptp(q[:, 2]) - 1.0) < 0.02 and abs(q[:, 2].max()) < 1e-9
    R = TARGETS[target]
    np.testing.assert_allclose(al.rotation @ R, np.eye(3), atol=1e-9)  # lateral -> X, dorsal -> +Y, head -> +Z
    # straight rest pose of the source: the bound animation keeps the midline length within 2 % over the cycle
    res = transfer_animation(anim, mesh.vertices, mesh.faces, alignment=al, axial_weight=FISH_AXIAL_WEIGHT,
                             far=FISH_FAR, rest=rest, relative_to="rest")
    assert _midline_change(res.frames) < 0.02
    assert abs(_dominant_direction(res.frames) @ (R @ [1.0, 0, 0])) > 0.99


def test_python_api_auto_alignment_knows_the_model_frame(work):
    tmp, targets = work
    anim, extra = load_animation(tmp / "eel.npz", with_extra=True)
    mesh = load_mesh(targets["z_up"])
    res = transfer_animation(anim, mesh.vertices, mesh.faces, alignment="auto", axial_weight=FISH_AXIAL_WEIGHT,
                             far=FISH_FAR, rest=extra["rest_vertices"])
    assert res.metadata["transfer"]["alignment"]["info"]["mode"].startswith("model frame")
    np.testing.assert_array_equal(res.frames[0], mesh.vertices)
    assert abs(_dominant_direction(res.frames) @ [1.0, 0, 0]) > 0.99


def test_metres_animation_scales_the_target_to_its_length(work):
    tmp, targets = work
    r = _cli("swim", "--species", "eel", "--frames", "8", "--length", "0.3", "--quiet", "-o", "eel_m.npz", cwd=tmp)
    assert r.returncode == 0, r.stderr
    anim, extra = load_animation(tmp / "eel_m.npz", with_extra=True)
    src = source_model_alignment(anim.metadata)
    assert src is not None and abs(src.info["length"] - 0.3) < 1e-12
    mesh = load_mesh(targets["along_x"])
    al = auto_alignment(extra["rest_vertices"], anim.faces, mesh.vertices, mesh.faces, source_alignment=src)
    q = al.to_model(mesh.vertices)
    assert abs(np.ptp(q[:, 2]) - 0.3) < 0.006


def test_source_model_alignment_reads_only_what_the_metadata_says():
    assert source_model_alignment({}) is None
    assert source_model_alignment(None) is None
    # a person (walk): metres, no species -> not the fish frame
    assert source_model_alignment({"units": "m", "generator": "pdeanim walk"}) is None
    assert source_model_alignment({"units": "m", "skin": "x"}) is None
    al = source_model_alignment({"generator": "pdeanim swim", "parameters": {"species": "shark"}, "units": "model"})
    assert al.info["mode"] == "model frame" and al.scale == 1.0
    al = source_model_alignment({"parameters": {"species": "trout"}, "units": "m", "body_length_m": 0.5,
                                 "scale": 0.5})
    assert abs(al.scale - 2.0) < 1e-12
    # swim --mesh: the fit's own alignment, scaled with --length
    rec = Alignment(np.eye(3)[[1, 0, 2]] * [[1], [-1], [1]], [1.0, 2.0, 3.0], 0.25).to_dict()
    al = source_model_alignment({"generator": "pdeanim swim --mesh", "alignment": rec,
                                 "parameters": {"species": "eel"}, "scale": 2.0})
    assert al.info["mode"] == "recorded fit"
    p = np.array([[0.5, -1.0, 4.0]])
    np.testing.assert_allclose(al.to_model(2.0 * p), Alignment.from_dict(rec).to_model(p), atol=1e-12)
    assert source_model_alignment({"generator": "pdeanim swim --mesh", "units": "mesh"}) is None
    assert source_model_alignment({"generator": "pdeanim swim --mesh", "alignment": {"rotation": 3}}) is None


def test_metadata_that_lies_about_the_frame_falls_back_to_principal_axes(work):
    tmp, targets = work
    anim, extra = load_animation(tmp / "trout.npz", with_extra=True)
    mesh = load_mesh(targets["blub_low"])
    rest = extra["rest_vertices"] @ R_ALONG_X.T  # a source not along -Z, whatever its metadata says
    al = auto_alignment(rest, anim.faces, mesh.vertices, mesh.faces, source_alignment=source_model_alignment(
        anim.metadata))
    assert al.info["mode"] == "principal axes"


def test_swim_mesh_animation_keeps_working(work):
    tmp, targets = work
    r = _cli("swim", "--species", "eel", "--mesh", str(DATA / "blub_low.obj"), "--frames", "8", "--quiet",
             "-o", "eel_mesh.npz", cwd=tmp)
    assert r.returncode == 0, r.stderr
    src = load_animation(tmp / "eel_mesh.npz")
    # back onto the same mesh: the meshes overlap, the motion is carried unchanged
    r = _cli("transfer", "eel_mesh.npz", "--to", str(DATA / "blub_low.obj"), "-o", "same.npz", cwd=tmp)
    assert r.returncode == 0, r.stderr
    assert "identity" in r.stderr
    np.testing.assert_allclose(load_animation(tmp / "same.npz").frames, src.frames, atol=1e-9)
    # onto the copy along X: the source side is the fit recorded in the file, the motion stays lateral
    r = _cli("transfer", "eel_mesh.npz", "--to", str(targets["along_x"]), "-o", "x.npz", cwd=tmp)
    assert r.returncode == 0, r.stderr
    assert "recorded source fit" in r.stderr
    out = load_animation(tmp / "x.npz")
    np.testing.assert_array_equal(out.frames[0], _v_lines(targets["along_x"]))
    np.testing.assert_allclose(out.frames - out.frames[0], (src.frames - src.frames[0]) @ R_ALONG_X.T, atol=2e-3)
    assert abs(_dominant_direction(out.frames) @ (R_ALONG_X @ [1.0, 0, 0])) > 0.99
