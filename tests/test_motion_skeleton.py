"""Skeleton, rotations and forward kinematics."""

import numpy as np
import pytest

from pdeanim.errors import PdeanimError
from pdeanim.motion.skeleton import (
    CMU_NAMES, LIMBS, Skeleton, axis_angle_matrix, human_skeleton, matrix_to_quat, quat_exp, quat_log,
    quat_mul, quat_slerp, quat_to_matrix, rotation_between, rotation_vector, rotation_x, rotation_y,
    rotation_z)

RNG = np.random.default_rng(1234)


def random_rotations(shape):
    return rotation_vector(RNG.normal(size=shape + (3,)) * 0.8)


def test_basis_rotations_match_axis_angle():
    a = RNG.uniform(-3, 3, 7)
    for R, ax in ((rotation_x, (1, 0, 0)), (rotation_y, (0, 1, 0)), (rotation_z, (0, 0, 1))):
        np.testing.assert_allclose(R(a), axis_angle_matrix(np.array(ax, float), a), atol=1e-14)
    # right-handed: Rz(90) takes +X to +Y
    np.testing.assert_allclose(rotation_z(np.pi / 2) @ [1, 0, 0], [0, 1, 0], atol=1e-15)


def test_quaternion_round_trip_and_product():
    R = random_rotations((50,))
    q = matrix_to_quat(R)
    np.testing.assert_allclose(quat_to_matrix(q), R, atol=1e-13)
    R2 = random_rotations((50,))
    np.testing.assert_allclose(quat_to_matrix(quat_mul(q, matrix_to_quat(R2))), R @ R2, atol=1e-13)
    r = quat_log(q)
    np.testing.assert_allclose(quat_exp(r) * np.sign(quat_exp(r)[:, :1]), q, atol=1e-13)
    # near-pi rotations take the stable branches
    Rpi = axis_angle_matrix(np.array([0.3, -0.5, 0.8]), np.pi - 1e-9)
    np.testing.assert_allclose(quat_to_matrix(matrix_to_quat(Rpi)), Rpi, atol=1e-12)


def test_slerp_endpoints_and_midpoint():
    a = matrix_to_quat(random_rotations((5,)))
    b = matrix_to_quat(random_rotations((5,)))
    np.testing.assert_allclose(np.abs(np.sum(quat_slerp(a, b, np.zeros(5)) * a, -1)), 1, atol=1e-12)
    np.testing.assert_allclose(np.abs(np.sum(quat_slerp(a, b, np.ones(5)) * b, -1)), 1, atol=1e-12)
    m = quat_slerp(a, b, np.full(5, 0.5))
    # equal angles to both ends
    da = np.abs(np.sum(m * a, -1))
    db = np.abs(np.sum(m * b, -1))
    np.testing.assert_allclose(da, db, atol=1e-12)


def test_rotation_between_including_antiparallel():
    a = RNG.normal(size=(20, 3))
    b = RNG.normal(size=(20, 3))
    R = rotation_between(a, b)
    out = np.einsum("nab,nb->na", R, a / np.linalg.norm(a, axis=1, keepdims=True))
    np.testing.assert_allclose(out, b / np.linalg.norm(b, axis=1, keepdims=True), atol=1e-12)
    R = rotation_between([0, 1, 0], [0, -1, 0])
    np.testing.assert_allclose(R @ [0, 1, 0], [0, -1, 0], atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)


def test_human_rest_pose_conventions():
    sk = human_skeleton()
    P = sk.rest_positions()
    ix = sk.index
    assert sk.names[0] == "hips"
    assert abs(P[ix("head_end"), 1] - 1.75) < 1e-12  # about 1.75 m tall
    for s in "lr":
        assert abs(P[ix(f"{s}_heel"), 1]) < 1e-12 and abs(P[ix(f"{s}_toe_end"), 1]) < 1e-12  # on y = 0
        assert P[ix(f"{s}_toe_end"), 2] > P[ix(f"{s}_heel"), 2]  # facing +Z
    assert P[ix("l_thigh"), 0] > 0 > P[ix("r_thigh"), 0]  # left is +X
    assert P[:, 1].min() > -1e-12
    # scaled skeleton
    P2 = human_skeleton(1.6).rest_positions()
    np.testing.assert_allclose(P2, P * 1.6 / 1.75, atol=1e-12)
    # every CMU-mapped and IK joint exists
    for n in list(CMU_NAMES) + [j for ch in LIMBS.values() for j in ch]:
        sk.index(n)


def test_fk_vectorised_keeps_bone_lengths_and_matches_loop():
    sk = human_skeleton()
    F = 6
    R = random_rotations((F, sk.n_joints))
    t = RNG.normal(size=(F, 3))
    G = sk.fk(R, t)
    assert G.shape == (F, sk.n_joints, 4, 4)
    P = G[..., :3, 3]
    L = np.linalg.norm(P[:, 1:] - P[:, sk.parents[1:]], axis=-1)
    np.testing.assert_allclose(L, np.broadcast_to(sk.bone_lengths[1:], L.shape), atol=1e-12)
    # a naive per-frame recursion agrees
    f = 3
    M = [None] * sk.n_joints
    for j in range(sk.n_joints):
        T = np.eye(4)
        T[:3, :3] = R[f, j]
        T[:3, 3] = sk.offsets[j] + (t[f] if j == 0 else 0)
        M[j] = T if j == 0 else M[sk.parents[j]] @ T
    np.testing.assert_allclose(G[f], np.array(M), atol=1e-12)
    # quaternions give the same result
    np.testing.assert_allclose(sk.fk(matrix_to_quat(R), t), G, atol=1e-12)


def test_hinge_limits():
    sk = human_skeleton()
    F = 5
    R = sk.rest_rotations(F)
    ang = np.array([-0.5, 0.0, 1.0, 2.0, 3.0])
    R[:, sk.index("l_shin")] = rotation_x(ang)
    np.testing.assert_allclose(sk.hinge_angles(R, "l_shin"), ang, atol=1e-12)
    C = sk.apply_limits(R)
    np.testing.assert_allclose(sk.hinge_angles(C, "l_shin"), np.clip(ang, 0, np.deg2rad(150)), atol=1e-12)
    # the elbow's flexion is about -X: the forearm goes forward
    R[:, sk.index("l_forearm")] = rotation_x(-ang)
    assert sk.hinge_angles(R, "l_forearm")[2] == pytest.approx(1.0)
    P = sk.positions(R)
    assert P[2, sk.index("l_hand"), 2] > P[2, sk.index("l_forearm"), 2]
    with pytest.raises(PdeanimError, match="no hinge limit"):
        sk.hinge_angles(R, "hips")


def test_skeleton_errors():
    with pytest.raises(PdeanimError, match="unique"):
        Skeleton(["a", "a"], [-1, 0], np.zeros((2, 3)))
    with pytest.raises(PdeanimError, match="parents must precede"):
        Skeleton(["a", "b", "c"], [-1, 2, 0], np.zeros((3, 3)))
    with pytest.raises(PdeanimError, match="root"):
        Skeleton(["a"], [0], np.zeros((1, 3)))
    sk = human_skeleton()
    with pytest.raises(PdeanimError, match="unknown joint 'knee'"):
        sk.index("knee")
    with pytest.raises(PdeanimError, match=r"rotations must have shape \(F, 28"):
        sk.fk(np.zeros((2, 5, 3, 3)))
    with pytest.raises(PdeanimError, match="root_translation"):
        sk.fk(sk.rest_rotations(2), np.zeros((3, 3)))
    with pytest.raises(PdeanimError, match="height"):
        human_skeleton(-1)
