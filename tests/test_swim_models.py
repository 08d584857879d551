"""Swimming models, loop planning, the spine deformer and the swim metrics on plain midlines (no PDE)."""

import numpy as np
import pytest

from pdeanim.errors import PdeanimError
from pdeanim.metrics import swim as M
from pdeanim.motion import swim as S
from pdeanim.motion.spine import SpineDeformer

TWO_PI = 2 * np.pi


def straight_midline(n=401, length=1.0):
    x = np.linspace(0, length, n)
    return np.stack([0 * x, 0 * x, -x], axis=1)


def eq11(row, u, t, unit):
    """Eq. 11 written out from Table 1, independently of the library."""
    omega_u = row["omega0"] + row["omega1"] * u / TWO_PI
    return unit * omega_u[None, :] * np.cos(row["alpha"] * u + row["phi"])[None, :] * \
        np.sin(TWO_PI * row["omega"] * t)[:, None]


# ----------------------------------------------------------------------------- Table 1 / Eq. 11

def test_table1_is_as_printed():
    T = S.PAPER_TABLE1
    assert [T[s]["omega_text"] for s in S.SPECIES] == ["0.3u/2π", "u/2π", "0.1", "u/2π", "1.0"]
    assert [T[s]["alpha"] for s in S.SPECIES] == [1.5, 0.75, 1.0, 0.25, 0.75]
    assert [T[s]["phi"] for s in S.SPECIES] == [np.pi / 2, np.pi / 2, np.pi / 2, 0.0, np.pi / 2]
    assert [T[s]["omega"] for s in S.SPECIES] == [1.0, 2.0, 2.0, 1.0, 1.3]


@pytest.mark.parametrize("species", S.SPECIES)
def test_paper_model_equals_eq11(species):
    row = S.PAPER_TABLE1[species]
    model = S.paper_model(species, spine_length=0.85)
    x = np.linspace(0, 1, 257)
    t = np.linspace(0, 3, 37)
    direct = eq11(row, TWO_PI * x, t, 0.85 / TWO_PI)
    assert np.max(np.abs(model.displacement(x, t) - direct)) <= 1e-12


@pytest.mark.parametrize("species", S.SPECIES)
def test_paper_spine_through_deformer_equals_eq11(species):
    # verbatim: no corrections, so the moved spine is Sp0 + Eq. 11 along the lateral axis at every node
    rest = straight_midline(301, 1.0)
    model = S.paper_model(species, spine_length=1.0)
    plan = S.plan_loop(model.frequencies, 24, 24, "extend")
    d = SpineDeformer(rest, model, span=1.0, period=plan.period, plane=S.MODES[species]["plane"],
                      inextensible=False, rotate=False, recoil=False, preserve_volume=False)
    t = plan.times()
    st = d.state(t)
    direct = eq11(S.PAPER_TABLE1[species], TWO_PI * d.xi, t, 1.0 / TWO_PI)
    moved = st.centre - rest[None]
    assert np.max(np.abs(moved @ d.eb - direct)) <= 1e-12
    # nothing else moves
    other = moved - (moved @ d.eb)[..., None] * d.eb
    assert np.max(np.abs(other)) <= 1e-15


EXPECTED_NODES = {  # fish-swimming.md §1.3, s = u / 2π
    "eel": [0, 1 / 3, 2 / 3, 1], "trout": [0, 2 / 3], "tropical": [0, 0.5, 1], "shark": [0, 1], "dolphin": [0, 2 / 3],
}


@pytest.mark.parametrize("species", S.SPECIES)
def test_paper_model_is_standing_wave_with_table1_nodes(species):
    model = S.paper_model(species)
    np.testing.assert_allclose(model.nodes(), EXPECTED_NODES[species], atol=1e-12)
    x = np.linspace(0, 1, 241)
    t = np.arange(48) / 48 * (1 if model.omega == 1.3 else 1)
    y = model.displacement(x, t if model.omega != 1.3 else np.arange(240) / 24)
    assert M.travelling_index(y) < 0.05
    amp = M.amplitude_envelope(y)
    for node in EXPECTED_NODES[species]:
        assert amp[int(round(node * 240))] <= 1e-12 + 1e-3 * amp.max() * 0
    # away from the nodes the spine does move
    assert amp.max() > 0.01 / TWO_PI


# ----------------------------------------------------------------------------- envelopes and presets

def test_envelopes_published_values():
    x = np.linspace(0, 1, 1001)
    lin = S.envelope("linear", x, 0.125)
    assert lin[-1] == pytest.approx(0.125) and lin[0] == pytest.approx(0.125 * 0.03125 / 1.03125)
    q = S.envelope("quadratic", x, 0.1)
    assert q[-1] == pytest.approx(0.1) and x[np.argmin(q)] == pytest.approx(0.0825 / (2 * 0.1625), abs=1e-3)
    vh = S.envelope("videler-hess", x, 0.1)
    assert vh[0] == pytest.approx(0.02) and x[np.argmin(vh)] == pytest.approx(0.25, abs=1e-3)
    th = S.envelope("thunniform", x, 0.1)
    assert th[-1] == pytest.approx(0.1) and np.all(th[x < 0.35] == th[0]) and th[0] < 0.01
    with pytest.raises(PdeanimError, match="valid envelopes: linear"):
        S.envelope("sine", x, 0.1)


def test_presets_nominal_values_in_published_ranges():
    for sp in S.SPECIES:
        m = S.travelling_model(sp)
        r = S.PUBLISHED_RANGES[sp]
        assert r["tail_amplitude"][0] <= m.tail_amplitude <= r["tail_amplitude"][1]
        assert r["wavelength"][0] <= m.wavelength <= r["wavelength"][1]
        assert r["strouhal"][0] <= m.strouhal <= r["strouhal"][1]
        assert m.strouhal == pytest.approx(m.frequency * 2 * m.tail_amplitude / m.speed)


def test_model_errors():
    with pytest.raises(PdeanimError, match="valid species: eel, trout, tropical, shark, dolphin"):
        S.make_model("salmon")
    with pytest.raises(PdeanimError, match="valid models: travelling, paper"):
        S.make_model("eel", "lighthill")
    with pytest.raises(PdeanimError, match="wavelength must be a positive number"):
        S.travelling_model("eel", wavelength=-1.0)
    with pytest.raises(PdeanimError, match="must be < 0.5"):
        S.travelling_model("eel", tail_amplitude=0.7)
    with pytest.raises(PdeanimError, match="valid envelopes"):
        S.travelling_model("eel", envelope="box")


# ----------------------------------------------------------------------------- loops

def test_plan_loop_whole_cycles_untouched():
    plan = S.plan_loop([2.0], 24, 24)
    assert not plan.adjusted and plan.message is None and plan.cycles == (2,)
    np.testing.assert_allclose(plan.times(), np.arange(24) / 24)


def test_plan_loop_rounds_and_says_so():
    plan = S.plan_loop([1.3], 24, 24)
    assert plan.adjusted and plan.frequencies == (1.0,) and plan.n_frames == 24
    assert "1.3 Hz" in plan.message and "1 Hz" in plan.message and "95 %" in plan.message
    assert "10 s loop (240 frames)" in plan.message


def test_plan_loop_extend_keeps_frequency():
    plan = S.plan_loop([1.3], 24, 24, "extend")
    assert plan.frequencies == (1.3,) and plan.n_frames == 240 and plan.period == pytest.approx(10.0)
    assert plan.cycles == (13,)
    # no loop short enough: falls back on rounding, and says so
    plan = S.plan_loop([1.0 + 1e-4], 24, 24, "extend", max_frames=480)
    assert plan.frequencies == (1.0,) and "rounding instead" in plan.message


def test_plan_loop_errors():
    with pytest.raises(PdeanimError, match="does not loop"):
        S.plan_loop([1.3], 24, 24, "error")
    with pytest.raises(PdeanimError, match="valid: round, extend, error"):
        S.plan_loop([1.0], 24, 24, "wrap")
    with pytest.raises(PdeanimError, match="at least 2"):
        S.plan_loop([1.0], 1, 24)


def test_naive_eq11_at_1p3_hz_jumps_at_the_seam():
    # the failure plan_loop prevents: 1.3 cycles in the loop
    model = S.paper_model("dolphin")
    x = np.linspace(0, 1, 101)
    y_T = model.displacement(x, [1.0])[0]
    y_0 = model.displacement(x, [0.0])[0]
    assert np.max(np.abs(y_T - y_0)) > 0.9 * np.max(np.abs(model.shape(x)))
    frames = model.displacement(x, np.arange(24) / 24)
    assert M.seam_continuity(frames[..., None]) > 3


# ----------------------------------------------------------------------------- the deformer

@pytest.mark.parametrize("species", S.SPECIES)
def test_travelling_midline_is_a_head_to_tail_wave(species):
    model = S.travelling_model(species)
    plan = S.plan_loop(model.frequencies)
    d = SpineDeformer(straight_midline(), model, 1.0, plan.period, S.MODES[species]["plane"])
    st = d.state(plan.times())
    y = st.centre @ d.eb
    assert M.travelling_index(y) >= 0.5
    lam, direction = M.wavelength(d.xi, y)
    assert direction == "head-to-tail"
    r = S.PUBLISHED_RANGES[species]
    assert r["wavelength"][0] <= lam <= r["wavelength"][1]
    assert r["tail_amplitude"][0] <= M.amplitude_envelope(y)[-1] <= r["tail_amplitude"][1]
    # inextensible by default: polyline length exact
    assert M.length_change(st.centre, d.rest) <= 1e-12
    # seamless: the generator at T is frame 0
    assert M.seam_error(d.state([plan.period]).centre[0], st.centre[0]) <= 1e-12


def test_inextensibility_matters():
    model = S.travelling_model("eel")
    plan = S.plan_loop(model.frequencies)
    naive = SpineDeformer(straight_midline(), model, 1.0, plan.period, inextensible=False)
    kept = SpineDeformer(straight_midline(), model, 1.0, plan.period, inextensible=True)
    t = plan.times()
    assert M.length_change(naive.state(t).centre, naive.rest) > 0.01  # the Carling law stretches by ~4-6 %
    assert M.length_change(kept.state(t).centre, kept.rest) <= 1e-12


def test_recoil_holds_centre_of_mass_and_angular_momentum():
    rest = straight_midline(301)
    xi = np.linspace(0, 1, 301)
    w = np.sin(np.pi * np.clip(xi / 0.85, 0, 1) ** 0.6) ** 2 + 1e-3
    model = S.travelling_model("trout")
    plan = S.plan_loop(model.frequencies)
    d = SpineDeformer(rest, model, 1.0, plan.period, weights=w, recoil=True, time_samples=128)
    t = np.arange(128) / 128 * plan.period
    st = d.state(t)
    m = d.mass / d.mass.sum()
    com = np.einsum("s,tsk->tk", m, st.centre)
    assert np.max(np.abs(com - com[0])) <= 1e-12
    r = st.centre - com[:, None]
    dt = t[1] - t[0]
    v = (np.roll(st.centre, -1, 0) - np.roll(st.centre, 1, 0)) / (2 * dt)
    L = np.einsum("s,ts->t", d.mass, np.cross(r, v)[..., 1])
    Lnaive = SpineDeformer(rest, model, 1.0, plan.period, weights=w, recoil=False)
    st0 = Lnaive.state(t)
    r0 = st0.centre - np.einsum("s,tsk->tk", m, st0.centre)[:, None]
    v0 = (np.roll(st0.centre, -1, 0) - np.roll(st0.centre, 1, 0)) / (2 * dt)
    L0 = np.einsum("s,ts->t", d.mass, np.cross(r0, v0)[..., 1])
    assert np.max(np.abs(L)) < 0.01 * np.max(np.abs(L0))
    # the head now yaws, and the loop still closes
    head = M.amplitude_envelope(st.centre[..., 0])[0]
    assert head > M.amplitude_envelope(st0.centre[..., 0])[0]
    assert M.seam_error(d.state([plan.period]).centre[0], st.centre[0]) <= 1e-12


def test_dolphin_plane_is_vertical():
    model = S.travelling_model("dolphin")
    d = SpineDeformer(straight_midline(), model, 1.0, 1.0, "vertical")
    st = d.state(np.arange(24) / 24)
    assert np.max(np.abs(st.centre[..., 0])) == 0.0
    assert np.max(np.abs(st.centre[..., 1])) > 0.1


def test_deformer_errors():
    model = S.travelling_model("eel")
    with pytest.raises(PdeanimError, match="valid planes"):
        SpineDeformer(straight_midline(), model, 1.0, 1.0, "sideways")
    with pytest.raises(PdeanimError, match="shape"):
        SpineDeformer(np.zeros((2, 3)), model, 1.0, 1.0)
    with pytest.raises(PdeanimError, match="repeated nodes"):
        SpineDeformer(np.zeros((5, 3)), model, 1.0, 1.0)
    with pytest.raises(PdeanimError, match="period"):
        SpineDeformer(straight_midline(), model, 1.0, 0.0)
    steep = S.TravellingModel(0.45, 0.3, 1.0, "uniform")
    d = SpineDeformer(straight_midline(), steep, 1.0, 1.0)
    with pytest.raises(PdeanimError, match="slope of the wave reaches 1"):
        d.state([0.1, 0.2])


def test_bind_and_apply_rigid_offsets():
    # a point beside the midline keeps its distance and turns with the tangent
    model = S.travelling_model("trout")
    d = SpineDeformer(straight_midline(), model, 1.0, 1.0, preserve_volume=False)
    pts = np.array([[0.05, 0.0, -0.5], [0.0, 0.04, -0.7]])
    b = d.bind(pts)
    np.testing.assert_allclose(b.xi, [0.5, 0.7], atol=1e-12)
    st = d.state([0.3])
    moved = d.apply(b, st)[0]
    centre = d.spine(st, b.xi)[0]
    np.testing.assert_allclose(np.linalg.norm(moved - centre, axis=1), [0.05, 0.04], rtol=1e-12)


# ----------------------------------------------------------------------------- metrics

def test_travelling_index_limits():
    x = np.linspace(0, 1, 101)
    t = np.arange(64) / 64
    standing = np.sin(TWO_PI * t)[:, None] * np.cos(3 * x)[None]
    travelling = np.sin(TWO_PI * (t[:, None] - x[None] / 0.25))
    assert M.travelling_index(standing) < 1e-12
    assert M.travelling_index(travelling) > 0.98
    q = S.TravellingModel(0.1, 1.0, 1.0, "quadratic").displacement(x, t)
    assert M.travelling_index(q) == pytest.approx(0.64, abs=0.01)  # fish-swimming.md §5 M3


def test_wavelength_and_direction():
    x = np.linspace(0, 1, 101)
    t = np.arange(48) / 48
    fwd = 0.1 * np.sin(TWO_PI * (t[:, None] - x[None] / 0.7))
    back = 0.1 * np.sin(TWO_PI * (t[:, None] + x[None] / 0.7))
    lam, d = M.wavelength(x, fwd)
    assert lam == pytest.approx(0.7, rel=1e-9) and d == "head-to-tail"
    assert M.wavelength(x, back)[1] == "tail-to-head"
    assert M.amplitude_envelope(fwd) == pytest.approx(np.full(101, 0.1))
    with pytest.raises(PdeanimError, match="at least 3 stations"):
        M.wavelength(x[:5], fwd[:, :5], xi_min=0.9)


def test_volume_strouhal_seam():
    cube = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], float)
    faces = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
                      [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]])
    assert M.mesh_volume(cube, faces) == pytest.approx(1.0)
    assert M.volume_change(np.stack([cube, cube * 1.01]), faces) == pytest.approx(1.01 ** 3 - 1)
    assert M.strouhal(2.0, 0.1, 0.8) == pytest.approx(0.5)
    assert np.isnan(M.strouhal(2.0, 0.1, 0.0))
    assert M.seam_error(cube + 0.5, cube, length=2.0) == pytest.approx(np.sqrt(0.75) / 2)
    with pytest.raises(PdeanimError, match="at least 4 frames"):
        M.seam_continuity(np.zeros((3, 2, 3)))
    with pytest.raises(PdeanimError, match="shape"):
        M.travelling_index(np.zeros(5))


def test_lateral_from_frames_reads_a_synthetic_fish():
    # a tube of points swimming a known wave: the outsider's pipeline must recover it
    rng = np.random.default_rng(0)
    n = 4000
    xi = rng.uniform(0, 1, n)
    ang = rng.uniform(0, TWO_PI, n)
    r = 0.05 * np.sin(np.pi * xi) + 0.005
    body = np.stack([r * np.cos(ang), 1.5 * r * np.sin(ang), -xi], axis=1)
    model = S.TravellingModel(0.1, 0.9, 1.0, "quadratic")
    t = np.arange(24) / 24
    y = model.displacement(xi, t)
    frames = np.repeat(body[None], 24, axis=0)
    frames[..., 0] += y
    rep = M.frames_report(frames, fps=24, n_bins=40, speed=model.speed, head=np.zeros(3))
    assert rep["direction"] == "head-to-tail"
    assert rep["wavelength"] == pytest.approx(0.9, rel=0.05)
    assert rep["tail_amplitude"] == pytest.approx(0.1, rel=0.05)
    assert rep["travelling_index"] == pytest.approx(M.travelling_index(model.displacement(np.linspace(0, 1, 40), t)), abs=0.05)


def test_tu_terzopoulos_comparator_runs():
    import sys
    from pathlib import Path

    bench = Path(__file__).resolve().parents[1] / "benchmarks"
    sys.path.insert(0, str(bench))
    try:
        import tu_terzopoulos as tt
    finally:
        sys.path.remove(str(bench))
    nodes, springs, kind, muscles = tt.lattice()
    assert nodes.shape == (23, 3) and springs.shape == (91, 2)  # 23 masses, 91 springs: 69 ODEs
    assert sum(len(v) for v in muscles.values()) == 12 and (kind == "muscle").sum() == 12
    r = tt.run_cycle(frames=24, settle_cycles=1)
    assert r["odes"] == 69 and r["time_per_frame_s"] > 0
    assert r["tail_lateral_half_amplitude_L"] > 0.01  # it does swim
    assert r["seam_error_L"] > 1e-9  # and, unlike the analytic cycle, does not close exactly
