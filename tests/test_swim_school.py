"""A school of fish (pdeanim.motion.school): every fish is its rig's exact frame at its own time."""

import numpy as np
import pytest

from pdeanim.errors import PdeanimError
from pdeanim.motion import swim as S
from pdeanim.motion.school import School

TOL = 1e-12  # model units (L = 1)
_RIGS = {}


def rig(species="trout", **kw):
    key = (species, tuple(sorted(kw.items())))
    if key not in _RIGS:
        _RIGS[key] = S.FishRig(species, S.SwimOptions(**kw))
    return _RIGS[key]


def random_school(r, n, seed=0, offsets=True):
    rng = np.random.default_rng(seed)
    T = r.plan.period
    return School(r, rng.uniform(0, T, n), rng.uniform(0.5, 1.5, n),
                  rng.uniform(-3, 3, (n, 3)) if offsets else None)


def max_error_vs_rig(school, t):
    X = school.frame(t)
    ref, _ = school.rig.frames(school.times(t))
    return float(np.max(np.abs(X - (ref + school.offsets[:, None, :]))))


def test_school_of_trout_at_41x41_equals_each_fish_alone():
    r = rig("trout")  # the benchmark's case: 41 x 41 per patch, 5 fins
    school = random_school(r, 12)
    for t in (0.0, 7 / 24, 1.37, 25.0):
        X = school.frame(t)
        assert X.shape == (12, len(r.part), 3) and X.dtype == np.float64
        tau = school.times(t)
        for f in (0, 5, 11):  # fish by fish, each through the single-fish path
            one, _ = r.frames([tau[f]])
            assert np.max(np.abs(X[f] - (one[0] + school.offsets[f]))) <= TOL
        assert max_error_vs_rig(school, t) <= TOL


def test_school_frames_are_the_swim_cycle_frames():
    anim = S.swim_cycle("trout", S.SwimOptions(grid=(21, 21)), metrics=False)
    fps, F = anim.fps, anim.n_frames
    # fish f starts f frames into the cycle and plays at the rig's tempo: at school frame k it shows frame (f + k) mod F
    school = School(anim.rig, np.arange(5) / fps, np.ones(5))
    for k in (0, 3, F - 1, F + 2):
        X = school.frame(k / fps)
        for f in range(5):
            assert np.max(np.abs(X[f] - anim.frames[(f + k) % F])) <= TOL


def test_phases_and_speeds_really_differ_between_fish():
    r = rig("trout", grid=(21, 21))
    T = r.plan.period
    school = School(r, [0.0, 0.25 * T, 0.0, 0.0], [1.0, 1.0, 2.0, 0.0])
    t = 0.1 * T
    X = school.frame(t)
    tau = school.times(t)
    np.testing.assert_allclose(tau, [0.1 * T, 0.35 * T, 0.2 * T, 0.0], rtol=0, atol=1e-15)
    # every pair of fish is in a different pose (the bend moves by ~0.1 L over a quarter cycle)
    for a in range(4):
        for b in range(a + 1, 4):
            assert np.max(np.abs(X[a] - X[b])) > 1e-3
    # the fast fish at t is the plain fish at 2t; the frozen fish stays at its phase
    assert np.max(np.abs(X[2] - school.frame(2 * t)[0])) <= TOL
    assert np.max(np.abs(school.frame(0.7 * T)[3] - X[3])) <= TOL
    # and the school loops: each fish returns to its pose after its own period T / speed
    assert np.max(np.abs(school.frame(t + T)[0] - X[0])) <= 1e-9
    assert np.max(np.abs(school.frame(t + T / 2)[2] - X[2])) <= 1e-9


@pytest.mark.parametrize("species,options", [
    ("eel", {"model": "paper"}),  # no rotation, no inextensibility, no volume scale
    ("dolphin", {}),  # bends in the vertical plane
    ("shark", {"recoil": True, "forward": True}),  # head yaw and forward translation
    ("tropical", {"grid": (11, 17)}),
])
def test_other_species_and_options_match_the_rig(species, options):
    opts = {"grid": (21, 21), **options}
    school = random_school(rig(species, **opts), 7, seed=3)
    for t in (0.0, 0.41):
        assert max_error_vs_rig(school, t) <= TOL


def test_global_volume_correction_follows_the_rig():
    r = S.FishRig("tropical", S.SwimOptions(grid=(21, 21)))
    r.volume_iterations = 2  # what swim_cycle switches on when the local correction is not enough
    school = random_school(r, 4, seed=1)
    assert max_error_vs_rig(school, 0.3) <= TOL


def test_output_buffer_is_reused_and_vertex_major():
    r = rig("trout", grid=(21, 21))
    school = random_school(r, 3, offsets=False)
    buf = school.empty()
    assert buf.shape == (len(r.part), 3, 3)
    X = school.frame(0.2, out=buf)
    assert np.shares_memory(X, buf) and X.base is buf
    assert np.array_equal(X, buf.transpose(1, 0, 2))
    np.testing.assert_array_equal(X, school.frame(0.2))
    assert school.faces is r.faces


def test_one_speed_for_all():
    r = rig("trout", grid=(21, 21))
    school = School(r, [0.0, 0.1], 1.5)
    np.testing.assert_array_equal(school.speeds, [1.5, 1.5])


@pytest.mark.parametrize("kwargs,match", [
    ({"phases": []}, "at least one fish"),
    ({"phases": np.zeros((2, 2))}, r"phases must be a \(n,\) array"),
    ({"phases": [0.0, np.nan]}, r"phases\[1\] is nan"),
    ({"phases": [0.0, 1.0], "speeds": [1.0, 1.0, 1.0]}, r"speeds must be a \(2,\) array"),
    ({"phases": [0.0, 1.0], "speeds": [1.0, -0.5]}, r"speeds\[1\] is -0.5.*>= 0"),
    ({"phases": [0.0, 1.0], "speeds": [np.inf, 1.0]}, r"speeds\[0\] is inf"),
    ({"phases": [0.0, 1.0], "offsets": np.zeros((2, 2))}, r"offsets must have shape \(2, 3\)"),
    ({"phases": [0.0, 1.0], "offsets": [[0, 0, 0], [0, np.nan, 0]]}, r"offsets\[1\] is not finite"),
])
def test_bad_school_arguments_are_explained(kwargs, match):
    with pytest.raises(PdeanimError, match=match):
        School(rig("trout", grid=(21, 21)), **kwargs)


def test_bad_frame_arguments_are_explained():
    school = School(rig("trout", grid=(21, 21)), [0.0, 0.5])
    with pytest.raises(PdeanimError, match="time t must be a finite number"):
        school.frame(np.nan)
    with pytest.raises(PdeanimError, match=r"out must be a C-contiguous float64 array of shape"):
        school.frame(0.0, out=np.empty((2, len(school.rig.part), 3)))
    with pytest.raises(PdeanimError, match=r"got float32"):
        school.frame(0.0, out=school.empty().astype(np.float32))
