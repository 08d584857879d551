"""Loop detection and seam closing on motion capture."""

from pathlib import Path

import numpy as np
import pytest

from pdeanim.errors import PdeanimError
from pdeanim.metrics.gait import bone_length_drift, cadence, cycle_closure, foot_contacts, seam_jump
from pdeanim.motion.bvh import Motion, load_bvh, retarget
from pdeanim.motion.cycles import estimate_period, extract_cycle, find_loop, make_cycle
from pdeanim.motion.gait import gait_cycle
from pdeanim.motion.skeleton import rotation_x

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"
CMU = DATA / "human" / "cmu_12_03.bvh"
needs_cmu = pytest.mark.skipif(not CMU.exists(), reason=f"shared test data not found: {CMU}")


def synthetic_clip(period=1.1, fps=60, seconds=4.0, drift=0.03, noise=0.0):
    """A procedural walk, moving forward, with a slow drift of the hip flexion (not periodic)."""
    g = gait_cycle("walk", 8, in_place=False, cadence=120 / period)
    t = np.arange(int(seconds * fps)) / fps
    e = g.evaluate(t)
    R = e["rotations"].copy()
    sk = g.skeleton
    R[:, sk.index("spine")] = R[:, sk.index("spine")] @ rotation_x(drift * t)
    rng = np.random.default_rng(3)
    root = e["root_translation"] + noise * rng.normal(size=(t.size, 3))
    return Motion(sk, R, root, float(fps)), g


def test_estimate_period():
    t = np.arange(600) / 100
    assert estimate_period(np.sin(2 * np.pi * t / 1.3) + 0.3 * np.sin(4 * np.pi * t / 1.3), 100) == \
        pytest.approx(1.3, abs=0.01)
    with pytest.raises(PdeanimError, match="too short"):
        estimate_period(np.zeros(10), 100)


def test_synthetic_loop_found_and_closed():
    m, g = synthetic_clip()
    s, e, cost = find_loop(m)
    assert abs((e - s) / m.fps - g.period) <= 1.5 / m.fps
    c = make_cycle(m, s, e, frames=50, in_place=True)
    clo = cycle_closure(c.positions, c.period)
    assert clo["pose"] <= 1e-9 and clo["velocity"] <= 1e-9
    err = c.seam_error()
    assert max(err.values()) <= 1e-9
    P = c.positions()
    assert bone_length_drift(P, c.skeleton.parents, c.skeleton.bone_lengths) <= 1e-9
    sj = seam_jump(P)
    assert sj["seam_second_difference"] <= 1.5 * sj["max_interior_second_difference"]
    # in place: the root does not travel
    assert np.ptp(P[:, 0, 2]) < 0.1
    # kept root motion: one forward offset per cycle equal to the walking distance
    c2 = make_cycle(m, s, e, frames=50, in_place=False)
    assert c2.forward_offset[2] == pytest.approx(g.params.speed * c2.period, rel=0.02)
    ev = c2.evaluate([0.0, c2.period])
    np.testing.assert_allclose(ev["root_translation"][1] - ev["root_translation"][0], c2.forward_offset,
                               atol=1e-12)


def test_face_forward_turns_the_clip():
    m, _ = synthetic_clip()
    from pdeanim.motion.skeleton import rotation_y
    Ry = rotation_y(np.deg2rad(60.0))
    R = m.rotations.copy()
    R[:, 0] = Ry @ R[:, 0]
    root = (m.root_translation + m.skeleton.offsets[0]) @ Ry.T - m.skeleton.offsets[0]
    turned = Motion(m.skeleton, R, root, m.fps)
    s, e, _ = find_loop(turned)
    c = make_cycle(turned, s, e, in_place=False)
    assert abs(c.forward_offset[0]) < 1e-9 and c.forward_offset[2] > 0


def test_make_cycle_errors():
    m, _ = synthetic_clip(seconds=1.0)
    with pytest.raises(PdeanimError, match="start"):
        make_cycle(m, 10, 11)
    with pytest.raises(PdeanimError, match="min_length"):
        find_loop(m, min_length=2, max_length=1)


@needs_cmu
def test_cmu_clip_gives_a_closed_cycle_at_about_90_steps_per_min():
    b = load_bvh(CMU)
    m = retarget(b)
    c = extract_cycle(m, frames=64)
    clo = cycle_closure(c.positions, c.period)
    assert clo["pose"] <= 1e-9 and clo["velocity"] <= 1e-9
    assert max(c.seam_error().values()) <= 1e-9
    spm = 120.0 / c.period  # one stride = two steps
    assert 85 <= spm <= 100
    # contacts seen in the closed cycle: one stance per foot
    sk = c.skeleton
    P = c.positions()
    v = c.metadata["residual_root_m"][2] / c.period
    np.testing.assert_allclose(c.treadmill_velocity(), [0, 0, v], atol=1e-12)
    feet = [P[:, [sk.index(f"{s}_heel"), sk.index(f"{s}_toe_end")]] for s in "lr"]
    floor = np.percentile(np.concatenate(feet, 1)[..., 1], 2)
    con = [foot_contacts(f, c.fps, floor=floor, height_tol=0.03, speed_tol=0.5, ground_velocity=[0, 0, v], min_duration=0.15)[0]
           for f in feet]
    assert cadence(con[0], con[1], c.period) == pytest.approx(spm)
    assert bone_length_drift(P, sk.parents, sk.bone_lengths) <= 1e-9
    assert 0.75 < v < 1.1
