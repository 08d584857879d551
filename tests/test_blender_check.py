"""Blender check: our .glb and .pc2/.mdd + .obj, imported by Blender itself, give our frames.

Blender's Python module (``bpy`` 5.0.1) pins numpy < 2, so it lives in its own environment
(``make blender-check`` builds ``.venv-blender``) and runs ``tools/blender_check.py`` through
``subprocess``; this file writes the inputs with pdeanim and judges the JSON report. Every
test is skipped, with the reason, when that Python is absent or cannot import bpy. Point
``PDEANIM_BLENDER_PYTHON`` at another interpreter to use it instead of
``.venv-blender/bin/python``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pdeanim.animation import Animation
from pdeanim.io import write_animation

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "tools" / "blender_check.py"
TOL = 1e-6  # max error allowed, as a fraction of the body length L


def _blender_python() -> tuple[str | None, str]:
    """(interpreter, reason): the interpreter when it imports bpy, else None and why not."""
    env = os.environ.get("PDEANIM_BLENDER_PYTHON")
    py = Path(env) if env else ROOT / ".venv-blender" / "bin" / "python"
    where = "PDEANIM_BLENDER_PYTHON" if env else ".venv-blender/bin/python"
    if not py.exists():
        return None, (f"Blender's Python module is absent: {where} ({py}) does not exist; "
                      "`make blender-check` creates .venv-blender with bpy==5.0.1")
    try:
        r = subprocess.run([str(py), "-c", "import bpy, numpy; print(bpy.app.version_string)"],
                           capture_output=True, text=True, timeout=120)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return None, f"{where} ({py}) could not be run: {exc}"
    if r.returncode != 0:
        last = (r.stderr.strip().splitlines() or ["no output"])[-1]
        return None, f"{where} ({py}) cannot import bpy: {last}"
    return str(py), r.stdout.strip()


@pytest.fixture(scope="module")
def blender():
    py, why = _blender_python()
    if py is None:
        pytest.skip(why)
    return py


def run_check(blender, tmp_path, frames, *args, name="report"):
    """Run tools/blender_check.py; return (exit status, report dict or None, output text)."""
    npy = tmp_path / f"{name}_frames.npy"
    np.save(npy, np.asarray(frames, dtype=float))
    out = tmp_path / f"{name}.json"
    r = subprocess.run([blender, str(SCRIPT), "--frames", str(npy), "--json", str(out), *map(str, args)],
                       capture_output=True, text=True, timeout=600, cwd=tmp_path)
    report = json.loads(out.read_text()) if out.exists() else None
    return r.returncode, report, r.stdout + r.stderr


def body_length(frames) -> float:
    return float(np.ptp(frames[0], axis=0).max())


def synthetic_swim(n_frames=15, fps=30.0, grid=(21, 21)) -> Animation:
    """The built-in PDE example body (snout at 0, tail at z = -1) with a seamless travelling wave.

    Lateral (X) wave growing to the tail, a small vertical (Y) heave and an axial (Z) surge, so a
    swapped or negated axis, a shifted frame or a reordered vertex all show. fps = 30 is not
    Blender's default 24, so the time mapping is exercised too.
    """
    from pdeanim.shapes.examples import example_curves

    mesh = example_curves().body().mesh(grid)
    rest = np.asarray(mesh.vertices, dtype=float)
    s = -rest[:, 2]  # 0 at the snout, 1 at the tail
    frames = []
    for k in range(n_frames):
        phase = 2 * np.pi * (k / n_frames - s / 0.9)
        p = rest.copy()
        p[:, 0] += (0.02 + 0.08 * s ** 2) * np.sin(phase)
        p[:, 1] += 0.01 * np.sin(2 * np.pi * k / n_frames)
        p[:, 2] += 0.005 * np.cos(4 * np.pi * k / n_frames)
        frames.append(p)
    return Animation(np.stack(frames), mesh.faces, fps, None, {"units": "model", "test": "blender"}, "swim")


def assert_report(report, L):
    """Every check: max error at the keys and at the mid-frames within TOL x L."""
    assert report is not None
    for name, r in report["checks"].items():
        assert r["max_error"] <= TOL * L, (name, r["max_error"])
        assert r["midpoint_max_error"] <= TOL * L, (name, r["midpoint_max_error"])


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("blender_synth")
    anim = synthetic_swim()
    (glb,) = write_animation(tmp / "swim.glb", anim)
    pc2, obj = write_animation(tmp / "swim.pc2", anim)
    mdd, _ = write_animation(tmp / "swim_mdd.mdd", anim)
    return anim, glb, pc2, obj, mdd, tmp / "swim_mdd.obj"


def test_synthetic_glb_pc2_mdd_in_blender(blender, synthetic, tmp_path):
    anim, glb, pc2, obj, mdd, mdd_obj = synthetic
    F, V = anim.frames.shape[:2]
    rc, rep, out = run_check(blender, tmp_path, anim.frames, "--glb", glb, "--pc2", pc2, "--obj", obj)
    assert rc == 0, out
    L = body_length(anim.frames)
    assert_report(rep, L)
    g = rep["checks"]["glb"]
    # the F + 1 keys (closing key = frame 0) land on scene frames 0..F at the file's rate
    assert g["keys"] == F + 1 and g["key_timing_error_frames"] < 1e-3
    assert g["action_frame_range"] == [0.0, float(F)]
    assert g["interpolations"] == ["LINEAR"] and g["shape_keys"] == F - 1
    assert len(g["max_error_per_frame"]) == F + 1
    assert g["closing_key_error"] <= TOL * L
    # the wrap segment F-1 -> 0 interpolates like every other one
    assert len(g["midpoint_max_error_per_segment"]) == F
    # Blender's default 24 fps scene: the importer maps t -> 24 t, the keys fall on sub-frames
    d = rep["checks"]["glb_default_scene"]
    assert d["scene_fps"] == 24.0 and d["action_frame_range"][1] == pytest.approx(F / anim.fps * 24, abs=1e-4)
    assert d["key_timing_error_frames"] < 1e-3
    p = rep["checks"]["pc2"]
    assert p["blender_vertices"] == V and p["obj_error"] <= TOL * L
    assert len(p["max_error_per_frame"]) == F
    # a point cache does not wrap by itself: past the last sample Blender holds it
    assert p["after_end"]["error_vs_last_frame"] <= TOL * L
    assert g["blender_vertices"] == V
    # after the closing key Blender holds it, i.e. frame 0
    assert g["after_end"]["error_vs_frame0"] <= TOL * L
    # the MDD flavour of the same cache
    rc, rep2, out = run_check(blender, tmp_path, anim.frames, "--mdd", mdd, "--obj", mdd_obj, name="mdd")
    assert rc == 0, out
    assert_report(rep2, L)
    # and the .gltf flavour of the glb (JSON, buffer as a base64 data URI)
    (gltf,) = write_animation(tmp_path / "swim.gltf", anim)
    rc, rep3, out = run_check(blender, tmp_path, anim.frames, "--glb", gltf, "--no-default-scene", name="gltf")
    assert rc == 0, out
    assert_report(rep3, L)
    assert rep3["checks"]["glb"]["keys"] == F + 1


def test_check_catches_a_shifted_loop(blender, synthetic, tmp_path):
    # negative control: frames one step late must fail at every key, in both file kinds
    anim, glb, pc2, obj, *_ = synthetic
    rc, rep, out = run_check(blender, tmp_path, np.roll(anim.frames, 1, axis=0),
                             "--glb", glb, "--pc2", pc2, "--obj", obj, "--no-default-scene")
    assert rc == 1, out
    assert "FAIL" in out
    L = body_length(anim.frames)
    for name in ("glb", "pc2"):
        assert min(rep["checks"][name]["max_error_per_frame"]) > 1e-3 * L, name
    assert not rep["passed"]


def test_check_catches_wrong_axes_and_order(blender, synthetic, tmp_path):
    anim, glb, *_ = synthetic
    # glTF Y-up read as if Blender's Z-up were ours: the diagnosis names the axes
    flipped = anim.frames[:, :, [0, 2, 1]] * np.array([1.0, -1.0, 1.0])
    rc, rep, out = run_check(blender, tmp_path, flipped, "--glb", glb, "--no-default-scene", name="axes")
    assert rc == 1, out
    diag = rep["checks"]["glb"]["frame0_diagnosis"]
    assert diag["blender_axes_error"] < 1e-6
    # the same points in another order: the diagnosis says so
    perm = np.random.default_rng(0).permutation(anim.n_vertices)
    rc, rep, out = run_check(blender, tmp_path, anim.frames[:, perm], "--glb", glb, "--no-default-scene",
                             name="order")
    assert rc == 1, out
    diag = rep["checks"]["glb"]["frame0_diagnosis"]
    assert diag["same_points_other_order_error"] < 1e-6 < rep["checks"]["glb"]["max_error"]


def test_bad_inputs_exit_2_with_a_reason(blender, synthetic, tmp_path):
    anim, glb, pc2, obj, *_ = synthetic
    rc, _, out = run_check(blender, tmp_path, anim.frames, "--glb", tmp_path / "missing.glb", name="m")
    assert rc == 2 and "missing.glb: no such file" in out
    rc, _, out = run_check(blender, tmp_path, anim.frames[:, :-1], "--glb", glb, "--no-default-scene", name="v")
    assert rc == 2 and f"{anim.n_vertices - 1}" in out and "vertices" in out
    rc, _, out = run_check(blender, tmp_path, anim.frames, "--pc2", pc2, name="o")
    assert rc == 2 and "--obj" in out
    bad = tmp_path / "bad.npy"
    np.save(bad, np.zeros((3, 4)))
    r = subprocess.run([blender, str(SCRIPT), "--frames", str(bad), "--glb", str(glb)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and "(F, V, 3)" in r.stderr
    junk = tmp_path / "junk.glb"
    junk.write_bytes(b"not a glb at all")
    rc, _, out = run_check(blender, tmp_path, anim.frames, "--glb", junk, name="j")
    assert rc == 2 and "junk.glb" in out


@pytest.mark.parametrize("species, extra, exts", [
    ("eel", [], (".glb", ".pc2", ".npz")),                   # lateral bending (X-Z plane)
    ("dolphin", ["--model", "paper"], (".glb", ".npz")),      # dorso-ventral bending (Y-Z plane)
])
def test_pdeanim_swim_output_in_blender(blender, tmp_path, species, extra, exts):
    # the documented command, as a user runs it (small: 8 frames at 8 fps, 21x21 grid);
    # the .npz of an identical run gives the frames
    cmd = [sys.executable, "-m", "pdeanim", "swim", "--species", species, *extra,
           "--frames", "8", "--fps", "8", "--grid", "21x21", "--quiet"]
    outputs = {ext: tmp_path / f"{species}{ext}" for ext in exts}
    for path in outputs.values():
        r = subprocess.run(cmd + ["-o", str(path)], capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, r.stdout + r.stderr
    from pdeanim.io.npz import load_animation

    anim = load_animation(outputs[".npz"])
    L = body_length(anim.frames)
    args = ["--glb", outputs[".glb"]]
    if ".pc2" in outputs:
        args += ["--pc2", outputs[".pc2"], "--obj", tmp_path / f"{species}.obj"]
    rc, rep, out = run_check(blender, tmp_path, anim.frames, *args)
    assert rc == 0, out
    assert_report(rep, L)
    g = rep["checks"]["glb"]
    assert g["keys"] == anim.n_frames + 1 and g["key_timing_error_frames"] < 1e-3
    assert g["blender_vertices"] == anim.n_vertices


def test_pdeanim_walk_output_in_blender(blender, tmp_path):
    # a walker (metres, walks forward along +Z, fps = frames / period: not an integer)
    cmd = [sys.executable, "-m", "pdeanim", "walk", "--frames", "12", "--grid", "11x11", "--quiet"]
    for ext in (".glb", ".npz"):
        r = subprocess.run(cmd + ["-o", str(tmp_path / f"walk{ext}")], capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, r.stdout + r.stderr
    from pdeanim.io.npz import load_animation

    anim = load_animation(tmp_path / "walk.npz")
    rc, rep, out = run_check(blender, tmp_path, anim.frames, "--glb", tmp_path / "walk.glb")
    assert rc == 0, out
    assert_report(rep, body_length(anim.frames))
    g = rep["checks"]["glb"]
    assert g["keys"] == anim.n_frames + 1 and g["key_timing_error_frames"] < 1e-3


def test_skinned_glb_in_blender(blender, tmp_path):
    # the walkers' format: Blender's armature + ARMATURE modifier at the keys = our reader's frames
    from test_io_gltf import _bar_rig

    from pdeanim.io.gltf import read_glb_animation, write_skinned_glb

    rig = _bar_rig(8)
    glb = write_skinned_glb(tmp_path / "bar.glb", **rig)
    frames = read_glb_animation(glb)[0]
    np.testing.assert_allclose(frames[-1], frames[0], atol=1e-6)  # closing key = frame 0
    rc, rep, out = run_check(blender, tmp_path, frames[:-1], "--glb", glb, name="skin")
    assert rc == 0, out
    L = body_length(frames)
    for name in ("glb", "glb_default_scene"):
        r = rep["checks"][name]
        assert r["kind"] == "skin" and r["bones"] == 4 and r["midpoint_max_error"] is None
        assert r["keys"] == 9 and r["key_timing_error_frames"] < 1e-3
        assert r["max_error"] <= TOL * L, (name, r["max_error"])
