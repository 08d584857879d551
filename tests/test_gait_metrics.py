"""Gait metrics on synthetic positions with known answers."""

import numpy as np
import pytest

from pdeanim.errors import PdeanimError
from pdeanim.metrics.gait import (
    PUBLISHED, bone_length_drift, cadence, contact_phases, cycle_closure, foot_contacts, foot_skate,
    gait_summary, ground_penetration, in_range, seam_jump)
from pdeanim.metrics.gait import _runs

FPS = 100.0


def planted_foot(F=100, stance=0.6, slide=0.0, start=0):
    """Two sole points: on the floor and still (or sliding at ``slide`` m/s) during stance, lifted in swing."""
    t = np.arange(F) / FPS
    ph = (np.arange(F) - start) % F / F
    st = ph < stance
    y = np.where(st, 0.0, 0.1)
    z = np.where(st, slide * t, 0.0)
    P = np.stack([np.zeros(F), y, z], -1)
    return np.stack([P, P + [0, 0, 0.2]], 1), st


def test_runs_join_across_the_seam():
    f = np.array([1, 1, 0, 0, 1, 1, 0, 1], bool)
    assert sorted(_runs(f)) == [(4, 2), (7, 3)]
    assert _runs(np.ones(4, bool)) == [(0, 4)] and _runs(np.zeros(4, bool)) == []
    assert sorted(_runs(f, cyclic=False)) == [(0, 2), (4, 2), (7, 1)]


def test_contacts_phases_and_cadence():
    Lp, lst = planted_foot(stance=0.6)
    Rp, rst = planted_foot(stance=0.6, start=50)
    lc, _ = foot_contacts(Lp, FPS)
    rc, _ = foot_contacts(Rp, FPS)
    np.testing.assert_array_equal(lc, lst)
    ph = contact_phases(lc, rc)
    assert ph["stance_fraction"] == pytest.approx(0.6)
    assert ph["double_support_fraction"] == pytest.approx(0.2)
    assert ph["double_support_phases"] == 2 and ph["flight_fraction"] == 0
    assert cadence(lc, rc, 1.0) == pytest.approx(120.0)
    # a running-like split has two flight phases
    Lp, _ = planted_foot(stance=0.35)
    Rp, _ = planted_foot(stance=0.35, start=50)
    ph = contact_phases(foot_contacts(Lp, FPS)[0], foot_contacts(Rp, FPS)[0])
    assert ph["flight_phases"] == 2 and ph["flight_fraction"] == pytest.approx(0.3)


def test_skate_measures_sliding_and_ignores_the_treadmill():
    P, st = planted_foot(slide=0.05)  # 5 cm/s for 0.6 s: 3 cm (less the frames at lift-off)
    _, per = foot_contacts(P, FPS, speed_tol=0.1)
    sk = foot_skate(P, per, FPS)
    assert len(sk) == 1 and 0.05 * 0.57 <= sk[0] <= 0.05 * 0.6
    # a treadmill stance moving at -v is still once v is added back
    F = 100
    t = np.arange(F) / FPS
    P2, _ = planted_foot()
    P2 = P2 - (1.3 * t)[:, None, None] * [0, 0, 1]
    v = [0, 0, 1.3]
    _, per = foot_contacts(P2, FPS, ground_velocity=v)
    assert per[:, 0].sum() >= 58  # the frames next to lift-off see the swing jump
    assert foot_skate(P2, per, FPS, ground_velocity=v)[0] == pytest.approx(0.0, abs=1e-12)
    # without the correction it moves at 1.3 m/s and is not a contact at all
    assert not foot_contacts(P2, FPS)[0].any()


def test_debounce_fills_short_gaps():
    P, _ = planted_foot()
    P = P.copy()
    P[20:22, :, 1] = 0.02  # a two-frame flicker in stance
    f, _ = foot_contacts(P, FPS)
    assert len(_runs(f)) == 2
    f, _ = foot_contacts(P, FPS, min_duration=0.05)
    assert len(_runs(f)) == 1


def test_penetration_closure_seam_and_bones():
    P, _ = planted_foot()
    P = P.copy()
    P[10, 0, 1] = -0.004
    pen = ground_penetration(P)
    assert pen["max_depth"] == pytest.approx(0.004) and pen["frames_over_tol"] == pytest.approx(0.01)
    T = 1.2
    per = cycle_closure(lambda t: np.stack([np.sin(2 * np.pi * t / T), np.cos(2 * np.pi * t / T), 0 * t], -1), T)
    assert per["pose"] < 1e-12 and per["velocity"] < 1e-9
    bad = cycle_closure(lambda t: np.stack([t, t ** 2, 0 * t], -1), T)
    assert bad["pose"] == pytest.approx(T * T) and bad["velocity"] == pytest.approx(2 * T)
    x = np.sin(2 * np.pi * np.arange(50) / 50)[:, None] * [1.0, 0, 0]
    ok = seam_jump(x)
    assert ok["wrap_step"] <= ok["max_interior_step"] * 1.0001
    x2 = x + np.linspace(0, 0.5, 50)[:, None]
    j = seam_jump(x2)
    assert j["wrap_step"] > 3 * j["max_interior_step"]
    J = np.zeros((3, 2, 3))
    J[:, 1, 1] = [1.0, 1.0, 1.01]
    assert bone_length_drift(J, [-1, 0]) == pytest.approx(0.01)


def test_summary_and_published_ranges():
    Lp, _ = planted_foot()
    Rp, _ = planted_foot(start=50)
    s = gait_summary(Lp, Rp, FPS, kind="walk", speed=1.3, height=1.75)
    assert s["cadence_spm"] == pytest.approx(120.0)
    assert s["step_length_m"] == pytest.approx(0.65)
    assert s["in_published_range"]["cadence_spm"]
    for kind, ranges in PUBLISHED.items():
        for name, (lo, hi, src) in ranges.items():
            assert lo <= hi and len(src) > 10, (kind, name)
    assert in_range("walk", "cadence_spm", 110) and not in_range("walk", "cadence_spm", 170)
    assert in_range("run", "cadence_spm", 170)
    with pytest.raises(PdeanimError, match="unknown kind 'hop'"):
        gait_summary(Lp, Rp, FPS, kind="hop")
    with pytest.raises(PdeanimError, match=r"\(F, P, 3\)"):
        foot_contacts(Lp[:, :, :2], FPS)
    with pytest.raises(PdeanimError, match="at least 3"):
        seam_jump(np.zeros((2, 1, 3)))
