"""Multi-patch bodies, blended children, meshes and curve-set files."""

import json

import numpy as np
import pytest
import trimesh
from conftest import ring

from pdeanim import PDEBody, PdeanimError, load_curves, save_curves
from pdeanim.io.curves import CurveSet
from pdeanim.pde.body import BlendedChild
from pdeanim.pde.mesh import collapsed_rows, grid_to_mesh, write_mesh
from pdeanim.shapes.examples import example_curves


def chain(K=32, p=3, midpoint=True, seed=0):
    rng = np.random.default_rng(seed)
    n = 3 * p + 1
    z = np.linspace(0, -1, n)
    curves = np.stack([ring(0.1 + 0.05 * rng.random(), 0.08 + 0.05 * rng.random(), zi, K) for zi in z])
    curves += 0.01 * rng.normal(size=curves.shape)
    if midpoint:
        for k in range(3, n - 1, 3):
            curves[k] = 0.5 * (curves[k - 1] + curves[k + 1])
    return curves


def test_chain_is_c0_exact_and_c1_with_midpoint_curves():
    body = PDEBody.from_curves(chain())
    v = body.patches[0].v_samples
    for a, b in zip(body.patches, body.patches[1:]):
        assert np.abs(a.evaluate([1.0], v) - b.evaluate([0.0], v)).max() <= 1e-14
        jump = np.abs(a.derivatives([1.0], v)[0] - b.derivatives([0.0], v)[0]).max()
        assert jump <= 1e-12
    # without midpoint-consistent curves, X_u jumps (the test above can fail)
    rough = PDEBody.from_curves(chain(midpoint=False))
    jumps = [np.abs(a.derivatives([1.0], v)[0] - b.derivatives([0.0], v)[0]).max()
             for a, b in zip(rough.patches, rough.patches[1:])]
    assert max(jumps) > 1e-3


def test_dolphin_sized_chain_and_global_spine():
    curves = chain(K=40, p=12)
    body = PDEBody.from_curves(curves)
    assert body.n_patches == 12 and len(curves) == 37
    s = np.linspace(0, 1, 121)
    spine = body.spine(s)
    assert np.allclose(spine[0], curves[0].mean(axis=0)) and np.allclose(spine[-1], curves[-1].mean(axis=0))
    grids = body.grid((41, 41))
    stacked = body.stacked_grid((41, 41), grids)
    assert stacked.shape == (12 * 40 + 1, 40, 3)
    # spine = v-mean of the surface along the whole body
    assert np.abs(stacked.mean(axis=1) - body.spine(body.s_grid((41, 41)))).max() < 1e-13
    k, u = body.locate([0.0, 0.5, 1.0])
    assert k.tolist() == [0, 6, 11] and np.allclose(u, [0, 0, 1])


def test_order6_chain():
    curves = chain(K=24, p=4)[:11]  # 5p + 1 = 11
    body = PDEBody.from_curves(curves, order=6)
    assert body.n_patches == 2 and body.order == 6
    v = body.patches[0].v_samples
    assert np.abs(body.patches[0].evaluate([1.0], v) - body.patches[1].evaluate([0.0], v)).max() < 1e-14


def test_chain_count_errors():
    with pytest.raises(PdeanimError, match="3p \\+ 1"):
        PDEBody.from_curves(chain()[:9])
    with pytest.raises(PdeanimError, match="5p \\+ 1"):
        PDEBody.from_curves(chain(), order=6)
    bad = chain(); bad[4, 2, 0] = np.nan
    with pytest.raises(PdeanimError, match="curve 4 point 2"):
        PDEBody.from_curves(bad)


def test_child_is_watertight_and_follows_the_parent():
    cs = example_curves()
    body = cs.body()
    child = body.children[0]
    grid = body.child_grids((41, 41))[0]
    f = body.parent_evaluator(child.parent)
    on_parent = f(child.blend_uv[:, 0], child.blend_uv[:, 1])
    assert np.abs(grid[0] - on_parent).max() <= 1e-12
    # move the whole body rigidly: the child must move with it
    R = trimesh.transformations.rotation_matrix(0.7, [0.3, 1, 0.2])[:3, :3]
    t = np.array([0.2, -0.1, 0.5])
    moved = CurveSet(cs.curves @ R.T + t, children=[BlendedChild.ellipse(
        child.name, child.parent, child.center, (0.28, 0.35), child.local_curves)])
    moved_body = moved.body()
    moved_grid = moved_body.child_grids((41, 41))[0]
    assert np.abs(grid @ R.T + t - moved_grid).max() < 1e-7
    # and bend with a deformed parent: evaluate on a translated parent surface
    shifted = body.child_grids((41, 41), parent_evals={child.parent: lambda u, v: f(u, v) + [0, 0.1, 0]})[0]
    assert np.abs(shifted - grid - [0, 0.1, 0]).max() < 1e-12


def test_body_mesh_is_closed_outward_and_welded():
    body = example_curves().body()
    stacked = body.stacked_grid((41, 41))
    V, F = grid_to_mesh(stacked)
    tm = trimesh.Trimesh(V, F, process=False)
    assert tm.is_watertight and tm.is_winding_consistent
    assert tm.volume > 0  # outward normals
    # seam welded and ends collapsed: vertex count
    assert collapsed_rows(stacked).sum() == 2
    assert len(V) == (stacked.shape[0] - 2) * stacked.shape[1] + 2
    # the mesh's volume converges to the PDE body's as the grid is refined
    fine = trimesh.Trimesh(*grid_to_mesh(body.stacked_grid((161, 161))), process=False)
    assert abs(tm.volume - fine.volume) / fine.volume < 0.01


@pytest.mark.parametrize("ext", [".obj", ".ply", ".stl", ".glb"])
def test_mesh_export_round_trip(tmp_path, ext):
    mesh = example_curves().body().mesh((21, 21))
    path = tmp_path / f"body{ext}"
    write_mesh(path, mesh.vertices, mesh.faces)
    loaded = trimesh.load(path, force="mesh", process=False)
    assert len(loaded.faces) == len(mesh.faces)
    if ext != ".stl":  # STL stores triangle soups
        assert np.allclose(np.asarray(loaded.vertices), mesh.vertices, atol=1e-5)
    with pytest.raises(PdeanimError, match="already exists"):
        write_mesh(path, mesh.vertices, mesh.faces)
    with pytest.raises(PdeanimError, match="unknown mesh format"):
        write_mesh(tmp_path / "x.fbx", mesh.vertices, mesh.faces)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temp files left


def test_curve_file_round_trip(tmp_path):
    cs = example_curves(K=24)
    path = tmp_path / "c.json"
    save_curves(path, cs)
    back = load_curves(path)
    assert np.allclose(back.curves, cs.curves, atol=1e-9)
    assert back.order == 4 and len(back.children) == 1
    a = cs.body().mesh((11, 11)).vertices
    b = back.body().mesh((11, 11)).vertices
    assert np.abs(a - b).max() < 1e-7
    with pytest.raises(PdeanimError, match="already exists"):
        save_curves(path, cs)


@pytest.mark.parametrize("doc,message", [
    ("not json", "not valid JSON"),
    ("[1, 2]", "JSON object"),
    ('{"format": "other", "curves": []}', "'format'"),
    ('{"schema_version": 7, "curves": []}', "schema_version"),
    ('{"order": 4}', "'curves': missing"),
    ('{"curves": [[[0, 0, 0]]]}', "3p \\+ 1"),
    ('{"curves": [[[0, 0, "x"]]]}', "nested lists of numbers"),
    ('{"curves": [[[0, 0]]]}', "shape"),
])
def test_bad_curve_files(tmp_path, doc, message):
    path = tmp_path / "bad.json"
    path.write_text(doc)
    with pytest.raises(PdeanimError, match=message) as info:
        load_curves(path)
    assert str(path) in str(info.value)


def test_bad_curve_file_fields(tmp_path):
    good = json.loads(json.dumps({"curves": chain(K=16, p=1).tolist()}))
    for field, value, message in [("order", 5, "'order'"), ("smoothing", -1, "'smoothing'"),
                                  ("modes", 99, "'modes'"), ("patches", "grid", "'patches'")]:
        doc = dict(good, **{field: value})
        path = tmp_path / f"{field}.json"
        path.write_text(json.dumps(doc))
        with pytest.raises(PdeanimError, match=message):
            load_curves(path)
    doc = json.loads(json.dumps(good)); doc["curves"][1][3][0] = float("nan")
    path = tmp_path / "nan.json"
    path.write_text(json.dumps(doc))  # Python's json writes NaN, as many tools do
    with pytest.raises(PdeanimError, match=r"\[1, 3\]"):
        load_curves(path)
    doc = dict(good, children=[{"parent_patch": 5, "blend": {"center": [0.5, 1], "radii": [0.1, 0.1]},
                                "curves": np.zeros((3, 8, 3)).tolist()}])
    path.write_text(json.dumps(doc))
    with pytest.raises(PdeanimError, match="parent_patch"):
        load_curves(path)
    with pytest.raises(PdeanimError, match="no such file"):
        load_curves(tmp_path / "missing.json")
