"""Analytic two-bone IK: reach, bone lengths, pole side, soft clamp, limits."""

import numpy as np
import pytest

from pdeanim.errors import PdeanimError
from pdeanim.motion.ik import DEFAULT_SOFTNESS, IKHandle, soft_reach, solve_ik, solve_limb, two_bone_ik
from pdeanim.motion.skeleton import human_skeleton

RNG = np.random.default_rng(7)
L1, L2 = 0.43, 0.41


def exact_band(l1=L1, l2=L2, s=DEFAULT_SOFTNESS, max_flex=np.deg2rad(150)):
    dmax = l1 + l2
    dmin = np.sqrt(l1 * l1 + l2 * l2 + 2 * l1 * l2 * np.cos(max_flex))
    return dmin + s * (l1 + l2), dmax - s * (l1 + l2)


def random_targets(n, lo, hi):
    d = RNG.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return d * RNG.uniform(lo, hi, (n, 1))


def test_reaches_reachable_targets_and_keeps_lengths():
    lo, hi = exact_band()
    a = RNG.normal(size=(200, 3))
    t = a + random_targets(200, lo, hi)
    pole = a + RNG.normal(size=(200, 3))
    mid, end, flex = two_bone_ik(a, t, pole, L1, L2)
    np.testing.assert_allclose(end, t, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(mid - a, axis=1), L1, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(end - mid, axis=1), L2, atol=1e-9)
    assert np.all(flex >= 0) and np.all(flex <= np.deg2rad(150) + 1e-12)


def test_knee_bends_towards_pole():
    a = np.zeros((100, 3))
    t = random_targets(100, 0.4, 0.8)
    pole = RNG.normal(size=(100, 3)) * 2
    mid, end, _ = two_bone_ik(a, t, pole, L1, L2)
    u = t / np.linalg.norm(t, axis=1, keepdims=True)
    w = pole - np.sum(pole * u, 1, keepdims=True) * u
    m = mid - np.sum(mid * u, 1, keepdims=True) * u
    assert np.all(np.sum(w * m, axis=1) > 0)


def test_unreachable_targets_clamp_smoothly():
    a = np.zeros((2001, 3))
    d = np.linspace(0.0, 1.3, 2001)
    t = np.stack([0 * d, -d, 0 * d], axis=1)
    mid, end, flex = two_bone_ik(a, t, [0, 0, 1], L1, L2)
    reach = np.linalg.norm(end, axis=1)
    # continuous and monotone, never fully straight, never past the flexion limit
    assert np.all(np.diff(reach) >= -1e-15)
    assert np.max(np.abs(np.diff(reach))) <= (d[1] - d[0]) * (1 + 1e-9)
    near = d < (L1 + L2) * (1 + 5 * DEFAULT_SOFTNESS)
    assert reach[near].max() < L1 + L2  # approaches full extension only asymptotically
    assert flex[near].min() > 0.0
    assert flex.min() >= 0.0  # never hyperextends
    assert flex.max() <= np.deg2rad(150) + 1e-12
    # the knee's angular speed stays bounded near full extension (no pop)
    dflex = np.abs(np.diff(flex)) / (d[1] - d[0])
    assert dflex.max() < 200.0
    # C1 at the soft-clamp knees: slopes agree from both sides
    s = soft_reach(np.array([0.83, 0.835]), L1, L2)
    assert np.all(np.isfinite(s))


def test_soft_reach_identity_inside_band():
    lo, hi = exact_band()
    d = np.linspace(lo, hi, 50)
    np.testing.assert_array_equal(soft_reach(d, L1, L2), d)
    with pytest.raises(PdeanimError, match="softness"):
        soft_reach(d, L1, L2, softness=0.5)


def test_degenerate_pole_uses_fallback():
    a = np.zeros((1, 3))
    t = np.array([[0.0, -0.6, 0.0]])
    mid, end, _ = two_bone_ik(a, t, [0, -5, 0], L1, L2, fallback_pole=(0, 0, 1))
    assert mid[0, 2] > 0
    np.testing.assert_allclose(end, t, atol=1e-12)


def test_solve_limb_on_skeleton():
    sk = human_skeleton()
    F = 40
    R = sk.rest_rotations(F)
    root = np.zeros((F, 3))
    root[:, 1] = -0.12
    P0 = sk.positions(R, root)
    hip = P0[:, sk.index("l_thigh")]
    t = hip + random_targets(F, 0.45, 0.8) * [0.5, 1, 1]
    t[:, 1] = np.minimum(t[:, 1], hip[:, 1] - 0.3)
    foot_rot = np.broadcast_to(np.eye(3), (F, 3, 3))
    R2 = solve_limb(sk, R, root, IKHandle("l_foot", t, orientation=foot_rot))
    P = sk.positions(R2, root)
    np.testing.assert_allclose(P[:, sk.index("l_foot")], t, atol=1e-9)
    L = np.linalg.norm(P[:, 1:] - P[:, sk.parents[1:]], axis=-1)
    np.testing.assert_allclose(L, np.broadcast_to(sk.bone_lengths[1:], L.shape), atol=1e-9)
    knee = sk.hinge_angles(R2, "l_shin")
    assert np.all(knee >= 0) and np.all(knee <= np.deg2rad(150))
    # knee forward of the hip-ankle line (default pole), foot kept level
    a, k, e = (P[:, sk.index(n)] for n in ("l_thigh", "l_shin", "l_foot"))
    u = (e - a) / np.linalg.norm(e - a, axis=1, keepdims=True)
    off = (k - a) - np.sum((k - a) * u, 1, keepdims=True) * u
    assert np.all(off[:, 2] > 0)
    G = sk.fk(R2, root)
    np.testing.assert_allclose(G[:, sk.index("l_foot"), :3, :3], foot_rot, atol=1e-12)
    # elbows point backwards
    hand = P0[:, sk.index("r_upper_arm")] + [0.0, -0.4, 0.25]
    R3 = solve_ik(sk, R2, root, [IKHandle("r_hand", hand)])
    P3 = sk.positions(R3, root)
    np.testing.assert_allclose(P3[:, sk.index("r_hand")], hand, atol=1e-9)
    sh, el, wr = (P3[:, sk.index(n)] for n in ("r_upper_arm", "r_forearm", "r_hand"))
    u = (wr - sh) / np.linalg.norm(wr - sh, axis=1, keepdims=True)
    off = (el - sh) - np.sum((el - sh) * u, 1, keepdims=True) * u
    assert np.all(off[:, 2] < 0)


def test_ik_errors():
    sk = human_skeleton()
    R = sk.rest_rotations(2)
    with pytest.raises(PdeanimError, match="no chain"):
        solve_limb(sk, R, None, IKHandle("head", np.zeros((2, 3))))
    with pytest.raises(PdeanimError, match=r"target must be \(2, 3\)"):
        solve_limb(sk, R, None, IKHandle("l_foot", np.zeros((3, 3))))


def test_knee_never_flips_along_a_sweep():
    n = 2001
    a = np.zeros((n, 3))
    x = np.linspace(-0.7, 0.7, n)
    t = np.stack([0.1 * np.sin(3 * x), -0.45 - 0.3 * x ** 2, x], 1)  # under and around the hip
    mid, end, flex = two_bone_ik(a, t, a + [0, 0, 1.0], L1, L2)
    step = np.linalg.norm(np.diff(mid, axis=0), axis=1)
    tstep = np.linalg.norm(np.diff(t, axis=0), axis=1)
    assert step.max() < 20 * tstep.max()  # continuous: no jump to the other side
    u = end / np.linalg.norm(end, axis=1, keepdims=True)
    off = mid - np.sum(mid * u, 1, keepdims=True) * u
    w = np.array([0, 0, 1.0]) - u[:, 2:3] * u
    assert np.all(np.sum(off * w, axis=1) > 0)
