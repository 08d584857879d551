"""Fitting a PDE curve set to a mesh: alignment, sections, errors, CLI."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pdeanim.errors import PdeanimError
from pdeanim.extract.fit import check_sections, fit_mesh
from pdeanim.extract.load import LoadedMesh, load_mesh
from pdeanim.extract.sections import Alignment, compute_alignment, resample_loop

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data" / "fish"
BLUB = DATA / "blub.obj"
BLUB_LOW = DATA / "blub_low.obj"
needs_blub = pytest.mark.skipif(not BLUB.exists(), reason=f"Blub test meshes not found in {DATA}")

# Fit errors reached with the defaults (25 sections x 40 points, a = 0.5, smoothness penalties
# 0.004 / 0.01), in units of body length L, mesh vertices -> PDE surface (mean, p95, max); surface -> mesh
# in the test output:
#   blub.obj      0.0053  0.0216  0.060   (plain least squares: 0.0054  0.0198  0.058)
#   blub_low.obj  0.0066  0.0269  0.081   (plain least squares: 0.0067  0.0261  0.080)
FIT_BOUNDS = {"blub.obj": (0.006, 0.022, 0.065), "blub_low.obj": (0.0075, 0.029, 0.09)}


@pytest.fixture(scope="module")
def blub_fit():
    return fit_mesh(BLUB)


@needs_blub
@pytest.mark.parametrize("name", ["blub.obj", "blub_low.obj"])
def test_blub_fits_with_a_small_error(name):
    res = fit_mesh(DATA / name)
    e = res.report["errors"]["mesh_to_surface"]
    back = res.report["errors"]["surface_to_mesh"]
    print(name, {k: round(v, 4) for k, v in e.items()}, "back", {k: round(v, 4) for k, v in back.items()})
    mean, p95, mx = FIT_BOUNDS[name]
    assert e["mean"] < mean and e["p95"] < p95 and e["max"] < mx
    assert back["mean"] < mean and back["max"] < mx
    assert res.curves.shape == (25, 40, 3)
    # collapsed ends at the snout and the tail; snout at z = 0, tail at z = -1 (model units)
    assert np.ptp(res.curves[0], axis=0).max() == 0 and np.ptp(res.curves[-1], axis=0).max() == 0
    assert abs(res.curves[0][0, 2]) < 0.01 and abs(res.curves[-1][0, 2] + 1) < 0.01


def normal_turning_along_u(curves, smoothing=0.5, grid=(41, 41)):
    """Roughness figure of a fitted chain: the total turning (radians) of the PDE surface normal
    along the body (u), averaged over the v columns. A smooth fish turns its normal by a few
    radians snout to tail; every ripple along the body adds to it."""
    from pdeanim.pde.body import PDEBody

    G = PDEBody.from_curves(curves, order=4, smoothing=smoothing, scale=3.0).stacked_grid(grid)[2:-2]
    gu = np.gradient(G, axis=0)
    gv = (np.roll(G, -1, axis=1) - np.roll(G, 1, axis=1)) / 2
    nrm = np.cross(gu, gv)
    nrm /= np.linalg.norm(nrm, axis=2, keepdims=True)
    return float(np.arccos(np.clip((nrm[1:] * nrm[:-1]).sum(-1), -1, 1)).sum(0).mean())


@needs_blub
def test_smoothness_penalties_calm_the_ripples_along_the_body():
    # blub_low, normal turning along u: plain least squares 13.4 rad, with the default penalties 11.5
    # (mesh -> surface mean 0.0067 -> 0.0066 L, p95 0.0261 -> 0.0269 L, max 0.0795 -> 0.0807 L)
    smooth = fit_mesh(BLUB_LOW, report=False)
    plain = fit_mesh(BLUB_LOW, report=False, smooth_chain=0.0, smooth_v=0.0)
    r_smooth, r_plain = normal_turning_along_u(smooth.curves), normal_turning_along_u(plain.curves)
    print("normal turning along u: plain", round(r_plain, 2), "smoothed", round(r_smooth, 2))
    assert r_smooth < 12.2 < r_plain
    # the joints are still the sections on the mesh: only the control curves move
    assert np.allclose(smooth.curves[::3], plain.curves[::3])
    # and the control curves zig-zag less along the chain
    d2 = [np.linalg.norm(c[2:] - 2 * c[1:-1] + c[:-2], axis=2).mean() for c in (smooth.curves, plain.curves)]
    assert d2[0] < 0.9 * d2[1]


@needs_blub
def test_head_is_found_and_flip_overrides_it(blub_fit):
    # Blub's head is at +Z in the file (big head, thin tail fin)
    assert blub_fit.report["head"].startswith("+")
    np.testing.assert_allclose(blub_fit.alignment.rotation[2], [0, 0, 1], atol=1e-12)
    flipped = fit_mesh(BLUB, flip=True, report=False)
    np.testing.assert_allclose(flipped.alignment.rotation[2], [0, 0, -1], atol=1e-12)
    assert flipped.alignment.info["head"] == "flipped by user"


@needs_blub
def test_alignment_follows_a_rotated_mesh():
    m = load_mesh(BLUB_LOW)
    rng = np.random.default_rng(3)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    if np.linalg.det(q) < 0:
        q[:, 0] *= -1
    rotated = LoadedMesh(m.vertices @ q.T * 2.5 + [1, 2, 3], m.faces)
    a = fit_mesh(m, report=False)
    b = fit_mesh(rotated, report=False, up=tuple(q @ [0, 1, 0]))
    # the same body axis (head end), the same model-frame geometry up to the mesh's own sampling
    np.testing.assert_allclose(b.alignment.rotation[2], q @ a.alignment.rotation[2], atol=0.05)
    mb = b.model_vertices()
    ma = a.model_vertices()
    assert np.abs(mb - ma).max() < 0.05


@needs_blub
def test_user_axis_and_sections():
    res = fit_mesh(BLUB_LOW, axis="z", up="y", sections=13, K=24, report=False)
    assert res.curves.shape == (13, 24, 3)
    assert res.alignment.info["axis_source"] == "user"


def test_section_count_must_be_3p_plus_1():
    assert check_sections(None) == 25
    assert check_sections(7) == 7
    with pytest.raises(PdeanimError, match="3p \\+ 1.*try 10 or 13"):
        check_sections(12)
    with pytest.raises(PdeanimError, match="3p \\+ 1"):
        check_sections(2)


def test_loops_start_on_the_lateral_ray_and_turn_towards_dorsal():
    t = np.linspace(0, 2 * np.pi, 200, endpoint=False) + 1.0  # starts anywhere
    loop = np.stack([0.3 * np.cos(t) + 0.1, 0.2 * np.sin(t), np.full_like(t, -0.5)], 1)
    out = resample_loop(loop, 16, angle_weight=0.5)
    assert out[0, 0] == pytest.approx(0.4, abs=1e-3) and out[0, 1] == pytest.approx(0.0, abs=1e-9)
    assert out[4, 1] > 0.15  # a quarter turn later it is on the dorsal side (+Y)
    np.testing.assert_allclose(out[:, 2], -0.5)


def test_tiny_and_flat_meshes_are_refused():
    import trimesh

    tet = trimesh.creation.box()
    with pytest.raises(PdeanimError, match="only .* triangles"):
        fit_mesh((tet.vertices, tet.faces[:6]))
    plane = trimesh.creation.box(extents=(1.0, 1e-6, 1.0))
    flat = trimesh.remesh.subdivide_to_size(plane.vertices, plane.faces, 0.1)
    with pytest.raises(PdeanimError, match="too thin"):
        fit_mesh(flat)
    with pytest.raises(PdeanimError, match="NaN|non-finite"):
        v = np.array(trimesh.creation.icosphere().vertices)
        v[5] = np.nan
        fit_mesh((v, trimesh.creation.icosphere().faces))
    with pytest.raises(PdeanimError, match="fins="):
        fit_mesh(trimesh.creation.icosphere(), fins="webbed")


def test_a_long_capsule_is_fitted_closely():
    import trimesh

    cap = trimesh.creation.capsule(height=3.0, radius=0.3, count=[32, 32])
    res = fit_mesh(cap, axis="z", sections=25, K=32)
    e = res.report["errors"]["mesh_to_surface"]
    assert e["mean"] < 0.002 and e["max"] < 0.005


def test_alignment_round_trip_and_composition():
    rng = np.random.default_rng(0)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.linalg.det(q))
    a = Alignment(q, [1, 2, 3], 0.5)
    p = rng.normal(size=(10, 3))
    np.testing.assert_allclose(a.to_mesh(a.to_model(p)), p, atol=1e-12)
    b = Alignment(q.T, [0, 1, 0], 3.0)
    np.testing.assert_allclose(a.then(b).to_model(p), b.to_model(a.to_model(p)), atol=1e-12)
    assert Alignment.from_dict(a.to_dict()).to_model(p) == pytest.approx(a.to_model(p))
    with pytest.raises(PdeanimError, match="malformed"):
        Alignment.from_dict({"rotation": 1})


def test_compute_alignment_rejects_parallel_up():
    import trimesh

    cap = trimesh.creation.capsule(height=3.0, radius=0.3)
    with pytest.raises(PdeanimError, match="parallel"):
        compute_alignment(cap.vertices, cap.faces, axis="z", up="-z")
    with pytest.raises(PdeanimError, match="--axis"):
        compute_alignment(cap.vertices, cap.faces, axis="sideways")


def _cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "pdeanim.cli", *args], capture_output=True, text=True, cwd=cwd)


@needs_blub
def test_cli_fit_writes_a_curve_set_the_core_reads(tmp_path):
    from pdeanim.io.curves import load_curves

    r = _cli("fit", str(BLUB_LOW), "-o", "c.json", "--report", "rep.json", "--picture", "fig.png", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "head: +" in r.stdout and "mesh to surface: mean" in r.stdout
    cs = load_curves(tmp_path / "c.json")
    assert cs.curves.shape == (25, 40, 3) and cs.order == 4
    body = cs.body()
    assert body.n_patches == 8
    rep = json.loads((tmp_path / "rep.json").read_text())
    assert rep["errors"]["mesh_to_surface"]["max"] < FIT_BOUNDS["blub_low.obj"][2]
    assert (tmp_path / "fig.png").stat().st_size > 10_000
    # no clobbering without --force
    r2 = _cli("fit", str(BLUB_LOW), "-o", "c.json", cwd=tmp_path)
    assert r2.returncode == 2 and "already exists" in r2.stderr and "Traceback" not in r2.stderr


def test_cli_fit_errors_are_clear(tmp_path):
    (tmp_path / "junk.obj").write_text("not a mesh\n")
    r = _cli("fit", "junk.obj", "-o", "c.json", cwd=tmp_path)
    assert r.returncode == 2 and "empty" in r.stderr and "Traceback" not in r.stderr
    r = _cli("fit", "missing.ply", "-o", "c.json", cwd=tmp_path)
    assert r.returncode == 2 and "no such file" in r.stderr
    if BLUB_LOW.exists():
        r = _cli("fit", str(BLUB_LOW), "-o", "c.json", "--sections", "12", cwd=tmp_path)
        assert r.returncode == 2 and "3p + 1" in r.stderr
        r = _cli("fit", str(BLUB_LOW), "-o", "c.txt", cwd=tmp_path)
        assert r.returncode == 2 and ".json" in r.stderr


def test_more_input_errors():
    import trimesh

    from pdeanim.extract.fit import chain_from_sections
    from pdeanim.extract.load import validate_mesh

    sphere = trimesh.creation.icosphere()
    with pytest.raises(PdeanimError, match="at least 8"):
        fit_mesh(sphere, K=4)
    with pytest.raises(PdeanimError, match="chain fit"):
        chain_from_sections(np.zeros((7, 8, 3)), fit="bezier")
    with pytest.raises(PdeanimError, match="smooth_chain must be a finite weight"):
        chain_from_sections(np.zeros((7, 8, 3)), smooth_chain=-1.0)
    with pytest.raises(PdeanimError, match="smooth_v must be a finite weight"):
        chain_from_sections(np.zeros((7, 8, 3)), smooth_v=float("nan"))
    with pytest.raises(PdeanimError, match="shape \\(V, 3\\)"):
        validate_mesh(np.zeros((5, 2)), sphere.faces)
    with pytest.raises(PdeanimError, match="refers to vertex"):
        validate_mesh(sphere.vertices, sphere.faces + 1000)
    with pytest.raises(PdeanimError, match="zero surface area"):
        compute_alignment(np.zeros((3, 3)), np.array([[0, 1, 2]]))


def test_an_open_sheet_is_refused_as_too_open_to_slice():
    import trimesh

    # a long half-pipe: every cut is an open arc, never a closed section
    t = np.linspace(0, np.pi, 24)
    z = np.linspace(0, 3, 60)
    T, Z = np.meshgrid(t, z)
    v = np.stack([0.3 * np.cos(T).ravel(), 0.3 * np.sin(T).ravel(), Z.ravel()], 1)
    f = []
    for i in range(59):
        for j in range(23):
            a = i * 24 + j
            f += [[a, a + 1, a + 24], [a + 1, a + 25, a + 24]]
    mesh = trimesh.Trimesh(v, np.array(f), process=False)
    try:
        res = fit_mesh(mesh, axis="z", report=False)
    except PdeanimError as exc:
        assert "slice" in str(exc) or "thin" in str(exc)
    else:  # open arcs are closed across their ends: a usable, if flat-sided, fit
        assert np.all(np.isfinite(res.curves))
