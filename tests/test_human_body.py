"""The built-in PDE mannequin and the skeleton -> curves -> PDE pipeline (pdeanim.motion.human_body)."""

import numpy as np
import pytest

from pdeanim.errors import PdeanimError
from pdeanim.motion.gait import gait_cycle
from pdeanim.motion.human_body import (BatchSolver, HumanBody, bone_length_error, closure_errors, skin_points,
                                       walk_animation, walker_metrics)
from pdeanim.motion.skeleton import rotation_x, rotation_y
from pdeanim.pde.patch import PDEPatch
from pdeanim.pde.solver import PatchSolver
from pdeanim.shapes.human import mannequin

GRID = (11, 41)


@pytest.fixture(scope="module")
def body():
    return mannequin(grid=GRID)


def test_batch_solver_matches_patch_solver(rng):
    K = 40
    u = np.linspace(0, 1, 9)
    curves = rng.normal(size=(3, 4, K, 3))
    for v in (2 * np.pi * np.arange(K) / K, 2 * np.pi * np.arange(17) / 17):
        X = BatchSolver(2, 1.0, None, K, u, v).solve_curves(curves)
        ref = PatchSolver(2, 1.0, None, K, u, v)
        for b in range(3):
            np.testing.assert_allclose(X[b], ref.solve_curves(curves[b]), atol=1e-12)


def test_point_map_matches_patch_evaluation(rng):
    K = 40
    curves = rng.normal(size=(4, K, 3))
    u, v = rng.random(7), rng.random(7) * 2 * np.pi
    E = BatchSolver(2, 1.0, None, K, np.linspace(0, 1, 3), 2 * np.pi * np.arange(K) / K).point_map(u, v)
    got = np.einsum("ick,ckd->id", E, curves)
    np.testing.assert_allclose(got, PDEPatch.from_curves(curves).evaluate_points(u, v), atol=1e-12)


def test_mannequin_proportions(body):
    V = body.rest_vertices()
    assert body.part_names == ["torso", "l_arm", "r_arm", "l_leg", "r_leg", "l_foot", "r_foot"]
    assert abs(V[:, 1].max() - 1.75) < 0.005  # crown at 1.75 m
    assert abs(V[:, 1].min()) < 1e-12  # soles on the floor, not below it
    feet = body.foot_vertices("l")
    assert V[feet, 2].max() > 0.2 and V[feet, 2].min() > -0.09  # toes point to +Z
    assert V[feet, 0].min() > 0  # left is +X
    # the skeleton's joints lie inside the limbs: knee within its leg's cross-section
    P = body.skeleton.rest_positions()
    knee = P[body.skeleton.index("l_shin")]
    leg = V[body.part_of_vertex == 3]
    near = leg[np.abs(leg[:, 1] - knee[1]) < 0.01]
    assert np.linalg.norm(near[:, [0, 2]].mean(0) - knee[[0, 2]]) < 0.01


def test_faces_point_outwards(body):
    V = body.rest_vertices()
    F = body.faces
    for k in range(len(body.parts)):
        f = F[np.all(body.part_of_vertex[F] == k, axis=1)]
        a, b, c = V[f[:, 0]], V[f[:, 1]], V[f[:, 2]]
        vol = np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6
        assert vol > 0, body.part_names[k]


def test_limbs_are_blended_watertight_on_the_moved_torso(body):
    cyc = gait_cycle("walk", 4, skeleton=body.skeleton)
    M = body.skin_matrices(cyc.rotations[1:2], cyc.root_translation[1:2])
    curves = body.frame_curves(body.skinned_curves(M)[0])
    grids = body._grids_from_curves(curves)
    torso = curves[0]
    for i in (1, 2, 3, 4):  # arms and legs: row 0 lies on the moved torso surface exactly
        p = body.parts[i]
        k = p.parent_patch
        on_torso = PDEPatch.from_curves(torso[3 * k:3 * k + 4]).evaluate_points(p.blend_uv[:, 0], p.blend_uv[:, 1])
        np.testing.assert_allclose(grids[i][0], on_torso, atol=1e-12)


def test_rest_pose_reproduces_rest_mesh(body):
    sk = body.skeleton
    X = body.frames(sk.rest_rotations(1), np.zeros((1, 3)))
    np.testing.assert_allclose(X[0], body.rest_vertices(), atol=1e-12)


def test_skinning_rigid_and_twist():
    rng = np.random.default_rng(3)
    p = rng.normal(size=(20, 3))
    M = np.zeros((1, 2, 4, 4))
    M[0, :, 3, 3] = 1
    M[0, 0, :3, :3] = rotation_y(0.7)
    M[0, 0, :3, 3] = [0.1, 0.2, 0.3]
    M[0, 1, :3, :3] = np.eye(3)
    j = np.zeros((20, 2), int)
    j[:, 1] = 1
    w = np.array([[1.0, 0.0]] * 20)
    for method in ("lbs", "dqs"):
        got = skin_points(p, j, w, M, method)[0]
        np.testing.assert_allclose(got, p @ M[0, 0, :3, :3].T + M[0, 0, :3, 3], atol=1e-12)
    # candy wrapper: a ring half-way between a bone and its 170-degree twisted copy about the ring's axis
    t = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    ring = np.stack([np.zeros_like(t), np.cos(t), np.sin(t)], 1) * 0.05
    M[0, 0, :3, :3] = rotation_x(np.deg2rad(170))
    M[0, 0, :3, 3] = 0
    w = np.full((16, 2), 0.5)
    j = np.tile([0, 1], (16, 1))
    r_lbs = np.linalg.norm(skin_points(ring, j, w, M, "lbs")[0], axis=1)
    r_dqs = np.linalg.norm(skin_points(ring, j, w, M, "dqs")[0], axis=1)
    assert r_lbs.max() < 0.01  # LBS collapses the ring
    np.testing.assert_allclose(r_dqs, 0.05, atol=1e-12)  # DQS keeps its radius
    with pytest.raises(PdeanimError, match="lbs, dqs"):
        skin_points(ring, j, w, M, "bogus")


@pytest.mark.parametrize("kind,target", [("walk", 0.60), ("run", 0.35)])
@pytest.mark.parametrize("skinning", ["lbs", "dqs"])
def test_gait_metrics_on_vertices(body, kind, target, skinning):
    cyc = gait_cycle(kind, 48, skeleton=body.skeleton, in_place=False)
    anim = walk_animation(body, cyc, skinning)
    m = anim.metadata["metrics"]
    v = m["vertices"]
    assert abs(v["stance_l"] - target) <= 0.05 and abs(v["stance_r"] - target) <= 0.05
    assert v["penetration_m"] <= 0.002
    assert v["slide_per_step_m_max"] <= 0.01
    if kind == "walk":
        assert v["flight"] == 0.0  # never both feet in the air
        assert v["double_support_phases"] == 2
        assert 81 <= v["cadence_steps_per_min"] <= 138
        assert 0.41 * 1.75 <= v["step_length_m"] <= 0.45 * 1.75
    else:
        assert v["flight_phases"] == 2 and v["double_support"] == 0.0
        assert 150 <= v["cadence_steps_per_min"] <= 190
        assert v["step_length_m"] > 0.45 * 1.75
    assert max(m["closure"].values()) <= 1e-9
    assert m["bone_length_rel_error"] <= 1e-9
    assert anim.frames[..., 1].min() >= -0.002


def test_in_place_treadmill_frame(body):
    cyc = gait_cycle("walk", 48, skeleton=body.skeleton, in_place=True)
    anim = walk_animation(body, cyc)
    v = anim.metadata["metrics"]["vertices"]
    assert v["slide_per_step_m_max"] <= 0.01  # after adding the treadmill velocity
    assert abs(v["speed_m_s"] - 1.37) < 1e-9
    assert np.ptp(anim.frames[..., 2].mean(axis=1)) < 0.2  # the body stays over the origin
    raw = walker_metrics(anim.frames, {s: body.sole_vertices(s) for s in "lr"}, cyc.fps)
    assert raw["slide_per_step_m_max"] > 0.3  # without it the planted foot moves back a step


def test_paper_gait_flaws_are_measured(body):
    cyc = gait_cycle("paper", 40, skeleton=body.skeleton, in_place=False)
    v = walk_animation(body, cyc).metadata["metrics"]["vertices"]
    assert v["penetration_m"] > 0.05  # Eqs. 9-10 go through the floor ...
    assert v["flight"] > 0.3  # ... and both feet lift together


def test_closure_and_bone_lengths(body):
    cyc = gait_cycle("run", 12, skeleton=body.skeleton, in_place=False)
    c = closure_errors(body, cyc, "dqs")
    assert max(c.values()) <= 1e-9
    assert bone_length_error(body.skeleton, cyc.rotations, cyc.root_translation) <= 1e-9


def test_body_errors(body):
    p = body.parts[1]
    with pytest.raises(PdeanimError, match="listed before"):
        HumanBody(body.skeleton, [p, body.parts[0]], grid=GRID)
    with pytest.raises(PdeanimError, match="valid: lbs, dqs"):
        body.skinned_curves(np.eye(4)[None, None].repeat(body.skeleton.n_joints, 1), "xyz")
    with pytest.raises(PdeanimError, match="height"):
        mannequin(height=7.0)
    with pytest.raises(PdeanimError, match="no foot part"):
        body.sole_vertices("x")


def test_mocap_feet_planted(body):
    from pathlib import Path

    bvh = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "human" / "cmu_12_03.bvh"
    if not bvh.exists():
        pytest.skip(f"test data {bvh} is absent")
    from pdeanim.motion.bvh import load_bvh, retarget
    from pdeanim.motion.cycles import extract_cycle
    from pdeanim.motion.human_body import PlantedCycle

    cyc = extract_cycle(retarget(load_bvh(bvh), skeleton=body.skeleton), frames=48, in_place=True)
    raw = walk_animation(body, cyc, ground=True).metadata["metrics"]["vertices"]
    planted = PlantedCycle(cyc, body)
    m = walk_animation(body, planted, ground=True).metadata["metrics"]
    v = m["vertices"]
    # measured on CMU 12_03 (48 frames): raw mocap never gets within 5 mm of the floor on this body
    # (it floats ~15 mm and slides ~10 cm per step); planted: stance 0.60/0.67, slide <= 0.5 cm/step
    assert raw["stance_l"] < 0.2 and raw["stance_r"] < 0.2
    assert 0.5 <= v["stance_l"] <= 0.75 and 0.5 <= v["stance_r"] <= 0.75
    assert v["flight"] == 0.0  # a walk: never both feet in the air
    assert v["penetration_m"] <= 0.002
    assert v["slide_per_step_m_max"] <= 0.01
    assert 80 <= v["cadence_steps_per_min"] <= 110  # the clip is a slow walk (~90 steps/min)
    assert max(m["closure"].values()) <= 1e-9  # still seamless (in place)
    assert abs(planted.metadata["foot_plant"]["body_drop_m"]) < 0.05
