"""Swimming cycles of the built-in fish: published kinematics, Eq. 11, seams, length, volume, fins."""

import numpy as np
import pytest

from pdeanim.metrics import swim as M
from pdeanim.motion import swim as S

SPECIES = S.SPECIES
_CACHE = {}


def cycle(species, model="travelling", **kw):
    key = (species, model, tuple(sorted(kw.items())))
    if key not in _CACHE:
        _CACHE[key] = S.swim_cycle(species, S.SwimOptions(model=model, **kw))
    return _CACHE[key]


def within(value, lo_hi):
    return lo_hi[0] <= value <= lo_hi[1]


@pytest.mark.parametrize("species", SPECIES)
def test_travelling_cycle_matches_published_ranges(species):
    anim = cycle(species)
    m = anim.metadata["metrics"]
    r = S.PUBLISHED_RANGES[species]
    for block in (m, m["from_vertices"]):  # the spine, and the vertices alone
        assert block["travelling_index"] >= 0.5
        assert block["direction"] == "head-to-tail"
        assert within(block["tail_amplitude"], r["tail_amplitude"]), block["tail_amplitude"]
        assert within(block["wavelength"], r["wavelength"]), block["wavelength"]
        assert within(block["strouhal"], r["strouhal"]), block["strouhal"]
    # the head moves a little, the envelope rises to the tail
    assert 0.001 <= m["head_amplitude"] < 0.5 * m["tail_amplitude"]
    assert m["envelope"][-1] == max(m["envelope"])


@pytest.mark.parametrize("species", SPECIES)
@pytest.mark.parametrize("model", ["travelling", "paper"])
def test_seam_fins_length_volume(species, model):
    anim = cycle(species, model)
    m = anim.metadata["metrics"]
    assert anim.n_frames == 24 and anim.fps == 24
    assert m["seam_error"] <= 1e-9
    assert m["seam_continuity"] < 1.5
    assert m["fin_gap_max"] <= 1e-9
    assert m["volume_change"] <= 0.005
    if model == "travelling":
        assert m["midline_length_change"] <= 0.005  # inextensible by default
    # the closing frame is not stored: the last frame leads into frame 0, it is not a copy of it
    assert np.abs(anim.frames[-1] - anim.frames[0]).max() > 1e-4


@pytest.mark.parametrize("species", SPECIES)
def test_paper_cycle_is_a_standing_wave_with_table1_nodes(species):
    anim = cycle(species, "paper")
    m = anim.metadata["metrics"]
    assert m["travelling_index"] < 0.05 and m["direction"] == "standing"
    assert m["from_vertices"]["travelling_index"] < 0.05
    rig = anim.rig
    t = rig.plan.times()
    _, state = rig.frames(t)
    nodes = np.array(m["table1_nodes_xi"])
    y = rig.lateral(state, nodes)
    assert np.max(np.abs(y)) <= 1e-9
    # and the spine equals Eq. 11 evaluated directly (u = 2π ξ / spine length)
    xi = rig.deformer.xi[rig.deformer.xi <= rig.spine_length][::7]  # midline nodes: no interpolation
    row = S.PAPER_TABLE1[species]
    u = 2 * np.pi * xi / rig.spine_length
    omega = rig.plan.frequencies[0]
    direct = (rig.spine_length / (2 * np.pi)) * (row["omega0"] + row["omega1"] * u / (2 * np.pi)) * \
        np.cos(row["alpha"] * u + row["phi"])[None] * np.sin(2 * np.pi * omega * t)[:, None]
    assert np.max(np.abs(rig.lateral(state, xi) - direct)) <= 1e-12


def test_paper_dolphin_loop_is_adjusted_and_says_so():
    anim = cycle("dolphin", "paper")
    assert "1.3 Hz" in anim.metadata["loop_note"] and "1 Hz" in anim.metadata["loop_note"]
    assert anim.metadata["parameters"]["loop"]["requested_frequencies_hz"] == [1.3]
    ext = S.swim_cycle("dolphin", S.SwimOptions(model="paper", loop="extend", grid=(11, 17)))
    assert ext.n_frames == 240 and ext.metadata["parameters"]["loop"]["frequencies_hz"] == [1.3]
    assert ext.metadata["metrics"]["seam_error"] <= 1e-9


@pytest.mark.parametrize("model", ["travelling", "paper"])
def test_dolphin_moves_vertically(model):
    anim = cycle("dolphin", model)
    d = anim.frames - anim.frames.mean(axis=0)
    # sideways only the tiny radial volume correction (scaling about the midline)
    assert np.abs(d[..., 0]).max() < 1e-4 * np.abs(d[..., 1]).max()
    assert np.abs(d[..., 1]).max() > 0.05
    lat = M.lateral_from_frames(anim.frames)
    assert abs(lat["lateral"][1]) > 0.99
    fish = cycle("trout", model)
    lat = M.lateral_from_frames(fish.frames)
    assert abs(lat["lateral"][0]) > 0.99


def test_inextensibility_switch():
    stretched = cycle("dolphin", "paper")  # verbatim Eq. 11 stretches the dolphin's spine (~11 %)
    assert stretched.metadata["metrics"]["midline_length_change"] > 0.05
    kept = cycle("dolphin", "paper", inextensible=True)
    assert kept.metadata["metrics"]["midline_length_change"] <= 0.005


def test_volume_preservation_switch():
    # turning the sections with a stretched spine changes the volume; the correction holds it
    loose = cycle("dolphin", "paper", rotate=True, preserve_volume=False)
    held = cycle("dolphin", "paper", rotate=True, preserve_volume=True)
    assert loose.metadata["metrics"]["volume_change"] > 0.02
    assert held.metadata["metrics"]["volume_change"] <= 0.005


def test_recoil_makes_the_head_yaw():
    plain = cycle("trout")
    rec = cycle("trout", recoil=True)
    assert rec.metadata["metrics"]["head_amplitude"] != pytest.approx(plain.metadata["metrics"]["head_amplitude"], rel=0.05)
    assert rec.metadata["metrics"]["seam_error"] <= 1e-9
    assert 0.004 <= rec.metadata["metrics"]["head_amplitude"] <= 0.06
    rig = rec.rig
    st = rig.deformer.state(np.arange(96) / 96)
    m = rig.deformer.mass / rig.deformer.mass.sum()
    com = np.einsum("s,tsk->tk", m, st.centre)
    assert np.ptp(com, axis=0).max() <= 1e-12


def test_forward_swimming():
    anim = cycle("tropical", forward=True)
    m = anim.metadata["metrics"]
    U = m["speed_L_per_s"]
    assert U == pytest.approx(0.75 * 1.0 * 1.05)
    assert m["seam_error"] <= 1e-9  # after removing the root motion U T
    still = cycle("tropical")
    d = anim.frames - still.frames
    np.testing.assert_allclose(d[..., 2], (U * anim.times)[:, None] + 0 * d[..., 2], atol=1e-12)
    np.testing.assert_allclose(d[..., :2], 0.0, atol=1e-12)


def test_parameters_recorded():
    anim = cycle("eel")
    p = anim.metadata["parameters"]
    assert p["species"] == "eel" and p["mode"] == "anguilliform" and p["bending_plane"] == "lateral"
    assert p["model"]["envelope"] == "linear" and p["model"]["wavelength"] == 0.65
    assert p["inextensible"] and p["rotate"] and p["preserve_volume"] and not p["recoil"]
    assert anim.spine.shape == (24, 101, 3)
    assert anim.metadata["part_names"][0] == "body" and "caudal" in anim.metadata["part_names"]
    paper = cycle("eel", "paper").metadata["parameters"]
    assert paper["table1_row"]["omega_text"] == "0.3u/2π" and "spine_length/2π" in paper["omega_unit"]


def test_other_frame_counts_and_grids():
    anim = S.swim_cycle("shark", S.SwimOptions(frames=12, fps=12, grid=(21, 21)))
    assert anim.n_frames == 12 and anim.metadata["metrics"]["seam_error"] <= 1e-9
    with pytest.raises(Exception, match="too coarse"):
        S.FishRig("shark", S.SwimOptions(grid=(3, 5)))
    with pytest.raises(Exception, match="valid models"):
        S.FishRig("shark", S.SwimOptions(model="lighthill"))
