"""A PDE body from the MakeHuman base mesh (pdeanim.extract.human) and the suit transfer it drives."""

from pathlib import Path

import numpy as np
import pytest

from pdeanim.errors import PdeanimError
from pdeanim.extract.human import interpolating_chain, section_ring
from pdeanim.motion.gait import gait_cycle
from pdeanim.motion.human_body import BatchSolver, HangingArmsAdapter, walk_animation

ROOT = Path(__file__).resolve().parents[1]
HUMAN = ROOT.parent / "shared" / "data" / "human"
BASE = HUMAN / "base.obj"
needs_data = pytest.mark.skipif(not BASE.exists(), reason=f"MakeHuman test data {HUMAN} is absent")


@pytest.fixture(scope="module")
def mh():
    if not BASE.exists():
        pytest.skip(f"MakeHuman test data {HUMAN} is absent")
    from pdeanim.extract.human import makehuman_body

    return makehuman_body(BASE, grid=(11, 41))


def test_section_ring_of_a_cylinder():
    import trimesh

    cyl = trimesh.creation.cylinder(radius=0.3, height=2.0, sections=256)
    r = section_ring(cyl.vertices, cyl.faces, np.array([0.0, 0.0, 0.1]), np.array([0.0, 0.0, 1.0]),
                     np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), K=24)
    np.testing.assert_allclose(np.linalg.norm(r[:, :2], axis=1), 0.3, rtol=1e-3)
    assert section_ring(cyl.vertices, cyl.faces, np.array([0.0, 0, 5.0]), np.array([0.0, 0, 1.0]),
                        np.array([1.0, 0, 0]), np.array([0, 1.0, 0])) is None


def test_interpolating_chain_passes_through_every_section():
    K = 40
    t = 2 * np.pi * np.arange(K) / K
    z = np.linspace(0, 1, 7)
    r = 0.2 + 0.05 * np.sin(3 * z)
    S = np.stack([np.stack([ri * np.cos(t) * (1 + 0.1 * np.cos(2 * t)), ri * np.sin(t), np.full(K, zi)], 1)
                  for ri, zi in zip(r, z)])
    C = interpolating_chain(S)
    X = BatchSolver(2, 1.0, None, K, np.array([0.0, 1 / 3, 2 / 3, 1.0]), t).solve_curves(np.stack([C[0:4], C[3:7]]))
    got = np.concatenate([X[0], X[1][1:]])
    assert np.abs(got - S).max() < 1e-4


@needs_data
def test_fit_report_and_parts(mh):
    body, fit = mh
    assert body.part_names == ["torso", "l_arm", "r_arm", "l_leg", "r_leg", "l_foot", "r_foot"]
    assert 1.6 < fit["height_m"] < 1.75  # decimetres converted to metres
    assert fit["mean_rel"] < 0.005 and fit["p95_rel"] < 0.02 and fit["max_rel"] < 0.07
    V = body.rest_vertices()
    assert abs(V[:, 1].min()) < 1e-12  # on the floor
    for i in (1, 2, 3, 4):  # limbs blended to the torso
        assert body.parts[i].parent == "torso"


@needs_data
@pytest.mark.parametrize("kind,target", [("walk", 0.60), ("run", 0.35)])
def test_makehuman_body_walks(mh, kind, target):
    body, _ = mh
    cyc = HangingArmsAdapter(gait_cycle(kind, 40, skeleton=body.skeleton, in_place=False), body.skeleton)
    m = walk_animation(body, cyc).metadata["metrics"]
    v = m["vertices"]
    assert abs(v["stance_l"] - target) <= 0.05 and abs(v["stance_r"] - target) <= 0.05
    assert v["penetration_m"] <= 0.002 and v["slide_per_step_m_max"] <= 0.01
    assert max(m["closure"].values()) <= 1e-9 and m["bone_length_rel_error"] <= 1e-9


@needs_data
@pytest.mark.parametrize("fitting,limit_mm", [("male_elegantsuit01.mhclo", 6.0), ("male1591.proxy", 5.0)])
def test_clothes_transfer_against_mhclo_ground_truth(mh, fitting, limit_mm):
    from pdeanim.extract.human import clothes_transfer_error

    body, _ = mh
    cyc = HangingArmsAdapter(gait_cycle("walk", 12, skeleton=body.skeleton, in_place=True), body.skeleton)
    r = clothes_transfer_error(body, cyc, BASE, HUMAN / fitting)
    # measured (walk, 12 frames, 11x41 grid): suit ~3.7 mm mean, proxy ~2.4 mm, garments moving ~110-160 mm
    assert r["mean_mm"] < limit_mm
    assert r["p95_mm"] < 25.0
    assert r["garment_displacement_mean_mm"] > 10 * r["mean_mm"]


@needs_data
def test_cli_body_and_mesh(tmp_path):
    from pdeanim.cli import main
    from pdeanim.io.gltf import read_glb_animation
    from pdeanim.io.obj import read_obj_vertices

    suit = HUMAN / "male_elegantsuit01.obj"
    out = tmp_path / "x.glb"
    assert main(["walk", "--body", str(BASE), "--mesh", str(suit), "-o", str(out), "--grid", "11x41",
                 "--frames", "16", "--quiet"]) == 0
    frames, faces, times = read_glb_animation(out)
    n = len(read_obj_vertices(suit))
    assert frames.shape[1] == n  # the suit keeps its vertices (count and order)
    assert np.allclose(frames[-1], frames[0], atol=1e-5)
    skinned = tmp_path / "x.skinned.glb"
    assert skinned.exists() and skinned.stat().st_size < out.stat().st_size
    sframes, _, _ = read_glb_animation(skinned)
    assert sframes.shape[1] == n
    # the skin and the PDE transfer agree to a few centimetres on average
    assert np.linalg.norm(sframes[:-1] - frames[:-1], axis=2).mean() < 0.03


def test_body_file_errors(tmp_path):
    from pdeanim.cli import main

    fake = tmp_path / "body.obj"
    fake.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    assert main(["walk", "--body", str(fake), "-o", str(tmp_path / "a.glb"), "--quiet"]) == 2
    with pytest.raises(PdeanimError, match="default.mhskel"):
        from pdeanim.extract.human import makehuman_body

        makehuman_body(fake)
    with pytest.raises(PdeanimError, match="no such file"):
        makehuman_body(tmp_path / "none.obj")
