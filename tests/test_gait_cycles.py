"""Procedural walk/run cycles and the paper's Eqs. 9-10."""

import numpy as np
import pytest

from pdeanim.errors import PdeanimError
from pdeanim.metrics.gait import PUBLISHED, bone_length_drift, cycle_closure, gait_summary, seam_jump
from pdeanim.motion.gait import PRESETS, gait_cycle, paper_feet

FRAMES = 120


@pytest.fixture(scope="module")
def cycles():
    return {k: gait_cycle(k, FRAMES) for k in ("walk", "run", "paper")}


def soles(cyc, P=None):
    sk = cyc.skeleton
    P = cyc.positions() if P is None else P
    return {s: P[:, [sk.index(f"{s}_heel"), sk.index(f"{s}_toe"), sk.index(f"{s}_toe_end")]] for s in "lr"}


def summary(cyc, kind):
    P = cyc.positions()
    s = soles(cyc, P)
    return gait_summary(s["l"], s["r"], cyc.fps, kind=kind, ground_velocity=cyc.treadmill_velocity(),
                        height=cyc.params.height, pelvis=P[:, 0])


@pytest.mark.parametrize("kind", ["walk", "run", "paper"])
def test_seamless_by_construction(cycles, kind):
    c = cycles[kind]
    e = c.evaluate([0.0, c.period])
    np.testing.assert_allclose(e["rotations"][1], e["rotations"][0], atol=1e-12)
    np.testing.assert_allclose(e["root_translation"][1], e["root_translation"][0], atol=1e-12)
    for k in e["targets"]:
        np.testing.assert_allclose(e["targets"][k][1], e["targets"][k][0], atol=1e-12)
    clo = cycle_closure(c.positions, c.period)
    assert clo["pose"] <= 1e-9 and clo["velocity"] <= 1e-9
    # the stored frames are the model at t_k = k T / F
    np.testing.assert_allclose(c.times, np.arange(FRAMES) * c.period / FRAMES)
    sj = seam_jump(c.positions())
    assert sj["wrap_step"] <= sj["max_interior_step"] * (1 + 1e-9)
    assert sj["seam_second_difference"] <= sj["max_interior_second_difference"] * (1 + 1e-9)


@pytest.mark.parametrize("kind", ["walk", "run", "paper"])
def test_ik_meets_targets_and_keeps_bones(cycles, kind):
    c = cycles[kind]
    sk = c.skeleton
    P = c.positions()
    for f in ("l_foot", "r_foot", "l_hand", "r_hand"):
        np.testing.assert_allclose(P[:, sk.index(f)], c.targets[f], atol=1e-9)
    assert bone_length_drift(P, sk.parents, sk.bone_lengths) <= 1e-9
    for knee in ("l_shin", "r_shin"):
        a = sk.hinge_angles(c.rotations, knee)
        assert a.min() >= 0.0 and a.max() <= np.deg2rad(150)


def test_walk_phases_skate_penetration_and_published_ranges(cycles):
    s = summary(cycles["walk"], "walk")
    assert abs(s["stance_fraction"] - 0.60) <= 0.05
    assert s["flight_fraction"] == 0.0  # never both feet in the air
    assert s["double_support_phases"] == 2
    assert 0.16 <= s["double_support_fraction"] <= 0.26
    assert s["skate_max_m"] <= 0.01
    assert len(s["skate_per_step_m"]) == 2
    assert s["penetration_max_m"] <= 0.002
    for k in ("cadence_spm", "step_length_per_height", "speed_mps", "pelvis_excursion_m"):
        assert s["in_published_range"][k], (k, s[k], PUBLISHED["walk"][k])


def test_run_phases_skate_penetration_and_published_ranges(cycles):
    s = summary(cycles["run"], "run")
    assert 0.35 <= s["stance_fraction"] <= 0.40
    assert s["flight_phases"] == 2  # both feet in the air twice per cycle
    assert s["double_support_fraction"] == 0.0
    assert s["skate_max_m"] <= 0.01
    assert s["penetration_max_m"] <= 0.002
    for k in ("cadence_spm", "step_length_per_height", "speed_mps", "flight_fraction"):
        assert s["in_published_range"][k], (k, s[k], PUBLISHED["run"][k])


def test_pelvis_bob_twice_per_stride_with_the_right_phase(cycles):
    for kind, sign in (("walk", 1), ("run", -1)):
        c = cycles[kind]
        y = c.root_translation[:, 1]
        spec = np.abs(np.fft.rfft(y - y.mean()))
        assert np.argmax(spec) == 2  # twice the stride frequency
        mid_stance = int(round(c.params.stance / 2 * FRAMES))
        extreme = np.argmax(sign * y)
        assert min(abs(extreme - mid_stance), abs(extreme - mid_stance - FRAMES // 2)) <= 1
        # lateral sway once per stride, towards the stance (right, -X) leg at right mid-stance
        x = c.root_translation[:, 0]
        assert np.argmax(np.abs(np.fft.rfft(x))) == 1
        assert x[mid_stance] < 0


def test_arms_swing_in_counter_phase(cycles):
    c = cycles["walk"]
    sk = c.skeleton
    P = c.positions()
    rh = P[:, sk.index("r_hand"), 2] - P[:, 0, 2]
    lf = P[:, sk.index("l_foot"), 2] - P[:, 0, 2]
    assert np.corrcoef(rh, lf)[0, 1] > 0.8  # right arm forward with the left leg
    lh = P[:, sk.index("l_hand"), 2] - P[:, 0, 2]
    assert np.corrcoef(rh, lh)[0, 1] < -0.9


def test_paper_is_eqs_9_10_verbatim(cycles):
    c = cycles["paper"]
    p = c.params
    sk = c.skeleton
    rest = sk.rest_positions()
    t = c.times
    w = 2 * np.pi / c.period
    Ty, Tz = np.sin(w * t), np.cos(w * t)
    rf_y, rf_z = Ty * (p.H + p.HR) + p.HRF, -Tz * (p.L + p.LR)
    lf_y, lf_z = Ty * (p.H + p.HR) + p.HRF, Tz * (p.L + p.LR)
    r = c.targets["r_foot"] - rest[sk.index("r_foot")]
    l_ = c.targets["l_foot"] - rest[sk.index("l_foot")]
    np.testing.assert_allclose(r[:, 1], rf_y, atol=1e-12)
    np.testing.assert_allclose(r[:, 2], rf_z, atol=1e-12)
    np.testing.assert_allclose(l_[:, 1], lf_y, atol=1e-12)
    np.testing.assert_allclose(l_[:, 2], lf_z, atol=1e-12)
    np.testing.assert_allclose(r[:, 0], 0, atol=1e-12)
    # non-default parameters go straight into the expressions
    c2 = gait_cycle("paper", 16, H=0.12, HR=0.03, HRF=0.01, L=0.3, LR=0.02)
    rf, lf = paper_feet(c2.times, c2.period, 0.12, 0.03, 0.01, 0.3, 0.02)
    np.testing.assert_allclose(c2.targets["r_foot"] - rest[sk.index("r_foot")], rf, atol=1e-12)
    np.testing.assert_allclose(c2.targets["l_foot"] - rest[sk.index("l_foot")], lf, atol=1e-12)
    np.testing.assert_allclose(rf[:, 1], 0.15 * np.sin(2 * np.pi * c2.times / c2.period) + 0.01, atol=1e-12)


def test_paper_flaws_are_real(cycles):
    c = cycles["paper"]
    p = c.params
    P = c.positions()
    s = soles(c, P)
    # feet through the floor
    assert np.concatenate([s["l"], s["r"]], 1)[..., 1].min() < -0.05
    # both feet lift together
    np.testing.assert_array_equal(c.targets["l_foot"][:, 1], c.targets["r_foot"][:, 1])
    assert np.any(~c.contacts["l"] & ~c.contacts["r"])
    # exactly 50 % stance, no double support beyond the shared frames
    assert c.contacts["r"].mean() == pytest.approx(0.5, abs=1.5 / FRAMES)
    # the planted foot slides ~0.84 L per stance against a body moving at the mean speed
    m = gait_cycle("paper", 2000, in_place=False)
    z = m.targets["r_foot"][:, 2]
    st = m.contacts["r"]
    slide = np.sum(np.abs(np.diff(z))[st[:-1] & st[1:]])
    assert slide == pytest.approx(0.842 * p.L, rel=0.01)


def test_forward_root_motion():
    c = gait_cycle("walk", 60, in_place=False)
    e = c.evaluate([0.0, c.period])
    np.testing.assert_allclose(c.forward_offset, [0, 0, c.params.speed * c.period])
    np.testing.assert_allclose(e["root_translation"][1] - e["root_translation"][0], c.forward_offset, atol=1e-12)
    np.testing.assert_allclose(e["rotations"][1], e["rotations"][0], atol=1e-12)
    # the planted foot is stationary in the world without any treadmill correction
    P = c.positions()
    s = soles(c, P)
    g = gait_summary(s["l"], s["r"], c.fps, kind="walk", speed=c.params.speed)
    assert g["skate_max_m"] <= 0.01
    assert abs(g["stance_fraction"] - 0.6) <= 0.05


def test_parameters():
    c = gait_cycle("walk", 10, step_length=0.7, cadence=120)
    assert c.params.speed == pytest.approx(1.4)
    assert c.period == pytest.approx(1.0)
    c = gait_cycle("walk", 10, speed=1.2, step_length=0.66)
    assert c.params.cadence == pytest.approx(1.2 * 60 / 0.66)
    import json

    meta = json.loads(json.dumps(c.metadata))
    assert meta["gait"] == "walk" and meta["params"]["step_length"] == pytest.approx(0.66)
    assert c.fk().shape == (10, c.skeleton.n_joints, 4, 4)
    c = gait_cycle("walk", 10, height=1.6)
    assert c.skeleton.rest_positions()[:, 1].max() == pytest.approx(1.6)
    assert set(PRESETS) == {"walk", "run", "paper"}
    with pytest.raises(PdeanimError, match="valid gaits: walk, run, paper"):
        gait_cycle("hop")
    with pytest.raises(PdeanimError, match="unknown parameter"):
        gait_cycle("walk", bounce=1)
    with pytest.raises(PdeanimError, match="disagree"):
        gait_cycle("walk", speed=1.0, cadence=100, step_length=0.9)
    with pytest.raises(PdeanimError, match="beyond the leg's reach"):
        gait_cycle("walk", 10, step_length=2.5)
    with pytest.raises(PdeanimError, match="stance"):
        gait_cycle("walk", 10, stance=1.2)
    with pytest.raises(PdeanimError, match="frames"):
        gait_cycle("walk", 1)
    c = gait_cycle("walk", fps=30, cadence=120)
    assert c.frames == 30 and c.fps == pytest.approx(30.0)
    with pytest.raises(PdeanimError, match="fps"):
        gait_cycle("walk", fps=-1)


@pytest.mark.parametrize("kind", ["walk", "run"])
def test_c1_across_the_foot_events(cycles, kind):
    """Positions and velocities are continuous at heel strike, foot flat, heel off and toe off."""
    c = cycles[kind]
    p = c.params
    sk = c.skeleton
    dt = 1e-6
    for ev in (0.0, p.foot_flat, p.heel_off, p.stance, 0.5, 0.5 + p.stance):
        t = ev * c.period + np.array([-dt, 0.0, dt])
        e = c.evaluate(t)
        Q = sk.positions(e["rotations"], e["root_translation"])
        v_before = (Q[1] - Q[0]) / dt
        v_after = (Q[2] - Q[1]) / dt
        assert np.abs(v_after - v_before).max() < 1e-3, ev  # a kink would jump by ~0.1-1 m/s


def test_pelvic_rotation_and_list_signs(cycles):
    c = cycles["walk"]
    sk = c.skeleton
    P = c.positions()
    r, l_ = sk.index("r_thigh"), sk.index("l_thigh")
    # right heel strike (t = 0): the right hip is rotated forward
    assert P[0, r, 2] > P[0, l_, 2] + 0.005
    # right mid-stance: the swing-side (left) hip drops
    k = int(round(c.params.stance / 2 * FRAMES))
    assert P[k, l_, 1] < P[k, r, 1] - 0.005
    # the head stays level and facing +Z
    G = c.fk()
    np.testing.assert_allclose(G[:, sk.index("head"), :3, :3], np.broadcast_to(np.eye(3), (FRAMES, 3, 3)),
                               atol=1e-12)
