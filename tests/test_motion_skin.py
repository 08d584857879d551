"""LBS vs DQS and proximity weights."""

import numpy as np
import pytest

from pdeanim.errors import PdeanimError
from pdeanim.motion.skeleton import Skeleton, human_skeleton, rotation_vector, rotation_x, rotation_y
from pdeanim.motion.skin import bone_weights, dual_quaternion_skinning, linear_blend_skinning, segment_distance

R0 = 0.1


def tube():
    sk = Skeleton(["a", "b", "c"], [-1, 0, 1], [[0, 0, 0], [0, 1, 0], [0, 1, 0]])
    ys = np.linspace(0.0, 2.0, 41)
    th = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    Y, TH = np.meshgrid(ys, th, indexing="ij")
    pts = np.stack([R0 * np.cos(TH), Y, R0 * np.sin(TH)], -1).reshape(-1, 3)
    return sk, pts, ys.size, th.size


def ring_size(P, n_rings, n_around, ring):
    """Smallest half-width of a ring: distance from its centroid to its nearest point."""
    r = P.reshape(-1, n_rings, n_around, 3)[:, ring]
    c = r.mean(axis=1, keepdims=True)
    return np.linalg.norm(r - c, axis=-1).min(axis=1)


def pose(sk, Rb):
    R = sk.rest_rotations(1)
    R[0, 1] = Rb
    return sk.fk(R)


def test_weights_are_a_partition_of_unity_and_follow_the_bones():
    sk, pts, nr, na = tube()
    idx, w = bone_weights(pts, sk, k=2, falloff=0.1)
    assert idx.shape == w.shape == (pts.shape[0], 2)
    np.testing.assert_allclose(w.sum(1), 1.0, atol=1e-12)
    assert np.all(w >= 0)
    # far along each bone the nearest bone dominates; at the joint the split is even
    rings = pts[:, 1].reshape(nr, na)[:, 0]
    wa = np.where(idx == 0, w, 0).sum(1).reshape(nr, na)[:, 0]
    assert wa[rings < 0.5].min() > 0.6 and wa[rings > 1.5].max() < 0.4
    j = np.argmin(np.abs(rings - 1.0))
    assert wa[j] == pytest.approx(0.5, abs=1e-9)
    # smooth: weights change by small amounts between neighbouring rings
    assert np.abs(np.diff(wa)).max() < 0.15
    d = segment_distance(np.array([[0.0, 0.5, 0.3]]), np.array([[0.0, 0, 0]]), np.array([[0.0, 1, 0]]))
    assert d[0, 0] == pytest.approx(0.3)


def test_rest_pose_is_identity_and_single_bone_is_rigid():
    sk, pts, nr, na = tube()
    idx, w = bone_weights(pts, sk, k=2)
    G0 = sk.fk(sk.rest_rotations(1))
    for fn in (linear_blend_skinning, dual_quaternion_skinning):
        np.testing.assert_allclose(fn(pts, idx, w, G0[0], G0)[0], pts, atol=1e-12)
    Rb = rotation_vector(np.array([0.3, -0.8, 0.5]))
    G = pose(sk, Rb)
    one = np.ones((pts.shape[0], 1))
    bi = np.ones((pts.shape[0], 1), dtype=int)
    expect = (pts - [0, 1, 0]) @ Rb.T + [0, 1, 0]
    for fn in (linear_blend_skinning, dual_quaternion_skinning):
        np.testing.assert_allclose(fn(pts, bi, one, G0[0], G)[0], expect, atol=1e-12)


def test_90_degree_bend_dqs_keeps_cross_section_lbs_shrinks():
    sk, pts, nr, na = tube()
    idx, w = bone_weights(pts, sk, k=2, falloff=0.1)
    G0 = sk.fk(sk.rest_rotations(1))
    G = pose(sk, rotation_x(np.pi / 2))
    j = nr // 2  # the ring at the joint
    lbs = ring_size(linear_blend_skinning(pts, idx, w, G0[0], G), nr, na, j)[0]
    dqs = ring_size(dual_quaternion_skinning(pts, idx, w, G0[0], G), nr, na, j)[0]
    rest = ring_size(pts[None], nr, na, j)[0]
    assert lbs < 0.85 * rest  # cos(45 deg) ~ 0.71 in the bend plane
    assert abs(dqs - rest) < 0.05 * rest


def test_180_degree_twist_candy_wrapper():
    sk, pts, nr, na = tube()
    idx, w = bone_weights(pts, sk, k=2, falloff=0.1)
    G0 = sk.fk(sk.rest_rotations(1))
    G = pose(sk, rotation_y(np.pi * 0.999))
    j = nr // 2
    lbs = ring_size(linear_blend_skinning(pts, idx, w, G0[0], G), nr, na, j)[0]
    dqs = ring_size(dual_quaternion_skinning(pts, idx, w, G0[0], G), nr, na, j)[0]
    assert lbs < 0.05 * R0  # collapses
    assert dqs == pytest.approx(R0, rel=0.02)


def test_vectorised_over_frames_on_the_human():
    sk = human_skeleton()
    rng = np.random.default_rng(0)
    P0 = sk.rest_positions()
    pts = P0[rng.integers(0, sk.n_joints, 200)] + rng.normal(scale=0.03, size=(200, 3))
    idx, w = bone_weights(pts, sk, k=4)
    R = rotation_vector(rng.normal(scale=0.3, size=(3, sk.n_joints, 3)))
    G = sk.fk(R)
    G0 = sk.fk(sk.rest_rotations(1))[0]
    out = dual_quaternion_skinning(pts, idx, w, G0, G)
    assert out.shape == (3, 200, 3)
    np.testing.assert_allclose(out[1], dual_quaternion_skinning(pts, idx, w, G0, G[1:2])[0], atol=1e-12)
    np.testing.assert_allclose(linear_blend_skinning(pts, idx, w, G0, G)[2],
                               linear_blend_skinning(pts, idx, w, G0, G[2])[0], atol=1e-12)


def test_skinning_errors():
    sk, pts, nr, na = tube()
    G0 = sk.fk(sk.rest_rotations(1))
    idx, w = bone_weights(pts, sk, k=2)
    with pytest.raises(PdeanimError, match=r"points must be \(V, 3\)"):
        linear_blend_skinning(pts[:, :2], idx, w, G0[0], G0)
    with pytest.raises(PdeanimError, match="bone indices"):
        linear_blend_skinning(pts, idx + 5, w, G0[0], G0)
    with pytest.raises(PdeanimError, match="positive total weight"):
        dual_quaternion_skinning(pts, idx, 0 * w, G0[0], G0)
    with pytest.raises(PdeanimError, match="must agree"):
        linear_blend_skinning(pts, idx, w, G0[0, :2], G0)
    with pytest.raises(PdeanimError, match="k must be"):
        bone_weights(pts, sk, k=0)
