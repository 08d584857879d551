"""Swimming by transfer: animate the PDE body fitted to Blub, carry the motion back onto Blub."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pdeanim.animation import Animation
from pdeanim.extract.fit import fit_mesh
from pdeanim.extract.load import LoadedMesh, load_mesh
from pdeanim.metrics.transfer import transfer_quality
from pdeanim.transfer import transfer_to_fit

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data" / "fish"
pytestmark = pytest.mark.skipif(not (DATA / "blub.obj").exists(), reason=f"Blub test meshes not found in {DATA}")


def travelling_wave(V, n_frames=16, a_tail=0.10, wavelength=1.05):
    """A seamless lateral travelling wave on model-frame points (body along −Z, L = 1).

    Half amplitude 0.02 L at the snout rising quadratically to ``a_tail`` at
    the tail, head-to-tail wave of the tropical preset's wavelength; frame 0 is
    the rest pose and frame n would repeat it.
    """
    s = np.clip(-V[:, 2], 0.0, 1.0)
    A = 0.02 + (a_tail - 0.02) * s ** 2
    out = []
    for k in range(n_frames):
        dx = A * (np.sin(2 * np.pi * (k / n_frames - s / wavelength)) - np.sin(-2 * np.pi * s / wavelength))
        X = V.copy()
        X[:, 0] += dx
        out.append(X)
    return np.array(out)


def swim_animation(fit, n_frames=16):
    sv, sf = fit.surface_mesh()
    return Animation(travelling_wave(sv, n_frames), sf, fps=16.0, name="swim")


@pytest.fixture(scope="module", params=["blub.obj", "blub_low.obj"])
def fitted(request):
    fit = fit_mesh(DATA / request.param, report=False)
    return request.param, fit, swim_animation(fit)


def _v_lines(name):
    return np.array([[float(x) for x in line.split()[1:4]] for line in open(DATA / name) if line.startswith("v ")])


@pytest.mark.parametrize("method", ["closest", "nearest"])
def test_transfer_keeps_the_mesh_frame0_exact_and_its_volume(fitted, method):
    name, fit, anim = fitted
    out = transfer_to_fit(anim, fit, method=method)
    v_lines = _v_lines(name)
    assert out.frames.shape == (16, len(v_lines), 3)
    np.testing.assert_array_equal(out.frames[0], v_lines)  # frame 0 is the file, bit for bit
    np.testing.assert_array_equal(out.faces, fit.mesh.faces)
    q = transfer_quality(out.frames, out.faces)["summary"]
    print(name, method, q)
    assert q["closed"]
    # measured: 0 flipped triangles except blub.obj/closest with the harmonic far-field binding (2 of 21,568)
    assert q["flipped_max"] <= 2
    assert q["volume_change_max"] < 0.01
    # it really swims: the tail moves by about its amplitude (mesh units: Blub is 2.8 long)
    L = fit.alignment.info["length"]
    tail = np.linalg.norm(out.frames - out.frames[0], axis=2).max()
    assert 0.1 * L < tail < 0.3 * L


@pytest.mark.parametrize("species", ["tropical", "trout"])
def test_swim_by_transfer_with_the_swim_model(fitted, species):
    """The fish engineer's swim of the fitted body, carried back from its straight rest pose."""
    from pdeanim.motion import swim
    name, fit, _ = fitted
    rig = swim.FishRig(species, None, body=fit.curve_set.body())
    X, _ = rig.frames()
    rest = rig.rest_vertices()
    anim = Animation(X, rig.faces, fps=24.0, name=species)
    out = transfer_to_fit(anim, fit, rest=rest, relative_to="rest")
    assert out.frames.shape[1] == len(fit.mesh.vertices)
    q = transfer_quality(out.frames, out.faces, rest=fit.mesh.vertices)["summary"]
    src = transfer_quality(X, rig.faces, rest=rest)["summary"]
    print(name, species, "target", q, "source flips", src["flipped_max"])
    assert q["flipped_max"] == 0
    assert q["volume_change_max"] < 0.01
    # with relative_to='frame0' the same transfer starts on the mesh exactly
    out0 = transfer_to_fit(anim, fit, rest=rest)
    np.testing.assert_array_equal(out0.frames[0], fit.mesh.vertices)


def test_a_messy_mesh_fits_its_body_and_carries_every_part():
    """Blub plus two eyes (separate shells) and a duplicated, unwelded copy of some of its vertices."""
    import trimesh

    blub = load_mesh(DATA / "blub_low.obj")
    V, F = blub.vertices.copy(), blub.faces.copy()
    parts_v, parts_f = [V], [F]
    n = len(V)
    head = V[np.argmax(V[:, 2])]
    for side in (-1, 1):
        eye = trimesh.creation.icosphere(subdivisions=1, radius=0.06)
        ev = eye.vertices + head + [side * 0.25, 0.25, -0.35]
        parts_v.append(ev)
        parts_f.append(eye.faces + n)
        n += len(ev)
    # unweld one face: its corners become new vertices at the same positions
    dup = V[F[0]]
    parts_v.append(dup)
    allF = np.concatenate(parts_f)
    allF[0] = [n, n + 1, n + 2]
    mesh = LoadedMesh(np.concatenate(parts_v), allF)
    fit = fit_mesh(mesh)
    assert fit.report["parts"] == 3
    assert fit.body_vertices.sum() == len(V) + 3  # the duplicated corners weld onto the body
    anim = swim_animation(fit)
    out = transfer_to_fit(anim, fit)
    np.testing.assert_array_equal(out.frames[0], mesh.vertices)
    # the eyes move with the head and keep their size (the wave itself varies ~0.02 across an eye)
    eye0 = slice(len(V), len(V) + 42)
    d = out.frames[:, eye0] - out.frames[0, eye0]
    assert np.abs(d).max() > 0.01
    assert np.ptp(d, axis=1).max() < 0.05
    r = np.linalg.norm(out.frames[:, eye0] - out.frames[:, eye0].mean(axis=1, keepdims=True), axis=2)
    assert np.abs(r / r[0] - 1).max() < 0.25
    # the duplicated corners move exactly with the originals they sit on
    np.testing.assert_allclose(out.frames[:, -3:], out.frames[:, F[0]], atol=1e-12)


def _cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "pdeanim.cli", *args], capture_output=True, text=True, cwd=cwd)


def test_cli_transfer_of_a_saved_animation(tmp_path):
    from pdeanim.io.npz import load_animation, save_animation

    fit = fit_mesh(DATA / "blub_low.obj", report=False)
    anim = swim_animation(fit)
    # an animation in the model frame (as `pdeanim swim` writes), onto Blub in its own coordinates
    save_animation(tmp_path / "swim.npz", anim)
    r = _cli("transfer", "swim.npz", "--to", str(DATA / "blub_low.obj"), "-o", "out.npz", "--quality", "q.json",
             cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "principal axes" in r.stderr
    out = load_animation(tmp_path / "out.npz")
    blub = load_mesh(DATA / "blub_low.obj")
    np.testing.assert_array_equal(out.frames[0], blub.vertices)
    ref = transfer_to_fit(anim, fit)
    # principal-axes alignment of the PDE rest surface is close to the fit's own alignment
    L = fit.alignment.info["length"]
    assert np.abs(out.frames - ref.frames).max() < 0.05 * L
    r = _cli("transfer", "swim.npz", "--to", str(DATA / "blub_low.obj"), "-o", "out.glb", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "out.glb").stat().st_size > 10_000


def test_cli_transfer_errors(tmp_path):
    r = _cli("transfer", "missing.npz", "--to", str(DATA / "blub_low.obj"), "-o", "o.npz", cwd=tmp_path)
    assert r.returncode == 2 and "no such file" in r.stderr and "Traceback" not in r.stderr
    (tmp_path / "bad.npz").write_bytes(b"garbage")
    r = _cli("transfer", "bad.npz", "--to", str(DATA / "blub_low.obj"), "-o", "o.npz", cwd=tmp_path)
    assert r.returncode == 2 and "not a pdeanim" in r.stderr
    r = _cli("transfer", "bad.npz", "--to", str(DATA / "blub_low.obj"), "-o", "o.npz", "--method", "magic",
             cwd=tmp_path)
    assert r.returncode == 2 and "closest, nearest" in r.stderr
    r = _cli("transfer", "bad.npz", "--to", str(DATA / "blub_low.obj"), "-o", "o.npz", "--align", "magic",
             cwd=tmp_path)
    assert r.returncode == 2 and "auto, none, principal" in r.stderr


def test_cli_transfer_relative_to_rest_needs_a_rest_pose(tmp_path):
    from pdeanim.io.npz import save_animation

    fit = fit_mesh(DATA / "blub_low.obj", report=False)
    save_animation(tmp_path / "swim.npz", swim_animation(fit))
    r = _cli("transfer", "swim.npz", "--to", str(DATA / "blub_low.obj"), "-o", "o.npz", "--relative-to", "rest",
             cwd=tmp_path)
    assert r.returncode == 2 and "rest_vertices" in r.stderr
    r = _cli("transfer", "swim.npz", "--to", str(DATA / "blub_low.obj"), "-o", "o.npz", "--relative-to", "now",
             cwd=tmp_path)
    assert r.returncode == 2 and "frame0, rest" in r.stderr
    r = _cli("transfer", "swim.npz", "--to", str(DATA / "blub_low.obj"), "-o", "o.npz", "--axial-weight", "-1",
             cwd=tmp_path)
    assert r.returncode == 2 and "axial-weight" in r.stderr


def _messy_fish():
    """A Z-up fish along X: thick head at +X, a hole, a non-manifold flap, a separate dorsal-fin shell."""
    import trimesh

    s = trimesh.creation.icosphere(subdivisions=4)
    v = s.vertices.copy()
    x = v[:, 0]
    taper = 0.55 + 0.45 * (x + 1) / 2  # thicker towards +X (the head)
    v[:, 1] *= 0.25 * taper
    v[:, 2] *= 0.4 * taper
    v[:, 0] *= 1.5
    f = s.faces.copy()
    hole = np.flatnonzero(np.abs(s.vertices[f].mean(1) - [0, 0, -1]).sum(1) < 0.25)
    f = np.delete(f, hole, axis=0)  # a hole in the belly
    a, b = f[0, 0], f[0, 1]
    apex = len(v)
    v = np.vstack([v, v[[a, b]].mean(0) + [0, 0.2, 0]])
    f = np.vstack([f, [[a, b, apex]]])  # a third face on an edge: non-manifold
    fin = trimesh.creation.box(extents=(0.5, 0.02, 0.3))
    fv = fin.vertices + [0.0, 0.0, 0.5]
    return np.vstack([v, fv]), np.vstack([f, fin.faces + len(v)])


def test_cli_fit_and_transfer_on_a_messy_z_up_ply(tmp_path):
    import trimesh

    from pdeanim.io.npz import load_animation, save_animation

    v, f = _messy_fish()
    trimesh.Trimesh(v, f, process=False).export(tmp_path / "fish.ply")
    r = _cli("fit", "fish.ply", "-o", "c.json", "--report", "rep.json", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    import json

    rep = json.loads((tmp_path / "rep.json").read_text())
    assert rep["head"].startswith("+X")  # the thick end
    assert rep["parts"] == 2 and rep["topology"]["boundary_edges"] > 0 and rep["topology"]["nonmanifold_edges"] == 1
    np.testing.assert_allclose(rep["alignment"]["rotation"][1], [0, 0, 1], atol=1e-9)  # dorsal = file +Z
    assert rep["errors"]["mesh_to_surface"]["mean"] < 0.01
    # swim the built-in-like travelling wave on the fitted body and carry it onto the file
    fit = fit_mesh(tmp_path / "fish.ply", report=False)
    save_animation(tmp_path / "a.npz", swim_animation(fit))
    r = _cli("transfer", "a.npz", "--to", "fish.ply", "-o", "out.npz", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    out = load_animation(tmp_path / "out.npz")
    loaded = load_mesh(tmp_path / "fish.ply")
    np.testing.assert_array_equal(out.frames[0], loaded.vertices)
    fin = slice(len(v) - 8, len(v))
    assert np.abs(out.frames[:, fin] - out.frames[0, fin]).max() > 1e-3  # the separate fin moves too


def test_cli_transfer_uses_the_fit_alignment_recorded_in_the_animation(tmp_path):
    from pdeanim.io.npz import load_animation, save_animation

    fit = fit_mesh(DATA / "blub_low.obj")
    anim = swim_animation(fit)
    anim.metadata = {"fit": fit.report}  # as an animation of a fitted curve set carries it
    save_animation(tmp_path / "swim.npz", anim)
    r = _cli("transfer", "swim.npz", "--to", str(DATA / "blub_low.obj"), "-o", "out.npz", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "recorded by pdeanim fit" in r.stderr
    out = load_animation(tmp_path / "out.npz")
    np.testing.assert_allclose(out.frames, transfer_to_fit(anim, fit).frames, atol=1e-12)
