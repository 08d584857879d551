"""Planted motion capture stays as smooth as the capture: no knee swivel, no leg pop.

CMU 12_03 hyperextends the right knee slightly for five frames of the cycle; a
knee pole taken from the knee's offset to the hip-ankle line turned round there
and swivelled the planted leg by ~77 degrees and back (a 14 cm vertex jump
between frames 20 and 21 of the 48-frame cycle, max step 14.9x its median).
"""

from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"
CMU = DATA / "human" / "cmu_12_03.bvh"
FRAMES = 48  # the CLI's default

pytestmark = pytest.mark.skipif(not CMU.exists(), reason=f"test data {CMU} is absent")


def _steps(X):
    """(K-1, N) step lengths of a closed sequence (K, N, 3) whose last frame repeats the first."""
    return np.linalg.norm(np.diff(X, axis=0), axis=-1)


def _closed(X):
    return np.concatenate([X, X[:1]])  # the seam step (last frame -> frame 0) included


def _jump_ratios(steps, floor=1e-3):
    """Per element: the largest step over the median step, and over the larger of its neighbours."""
    to_median = steps.max(axis=0) / np.maximum(np.median(steps, axis=0), floor)
    nb = np.maximum(np.roll(steps, 1, axis=0), np.roll(steps, -1, axis=0))  # cyclic neighbours
    to_neighbour = (steps / np.maximum(nb, floor)).max(axis=0)
    return float(to_median.max()), float(to_neighbour.max())


@pytest.fixture(scope="module")
def mocap():
    from pdeanim.motion.bvh import load_bvh, retarget
    from pdeanim.motion.cycles import extract_cycle
    from pdeanim.motion.human_body import PlantedCycle
    from pdeanim.shapes.human import mannequin

    body = mannequin()
    raw = extract_cycle(retarget(load_bvh(CMU), skeleton=body.skeleton), frames=FRAMES, in_place=True)
    return body, raw, PlantedCycle(raw, body)


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """The vertices of ``pdeanim walk --bvh CMU --in-place -o mocap.glb``, read back from the file."""
    from pdeanim.cli import main
    from pdeanim.io.gltf import read_glb_animation

    out = tmp_path_factory.mktemp("mocap") / "mocap.glb"
    assert main(["walk", "--bvh", str(CMU), "--in-place", "-o", str(out), "--quiet"]) == 0
    frames, _, _ = read_glb_animation(out)
    return frames


def test_exported_vertices_have_no_pop(mocap, exported):
    body, raw, _ = mocap
    from pdeanim.motion.human_body import walk_animation

    assert exported.shape[0] == FRAMES + 1  # closing key: the seam step is in the sequence
    med, nb = _jump_ratios(_steps(exported))
    raw_med, raw_nb = _jump_ratios(_steps(_closed(walk_animation(body, raw, metrics=False).frames)))
    # measured: raw capture 3.61 / 2.75; planted 3.70 / 2.48 (before the fix 14.9 / 13.8). A gait's
    # swinging foot is inherently ~3.6x its median speed on this clip, so "3x" is the capture's own ratio.
    assert raw_med < 4.0
    assert med <= max(4.0, 1.15 * raw_med)
    assert nb <= 3.0
    assert _steps(exported).max() <= 0.10  # m per frame; the capture's own largest is 0.085


def test_joints_have_no_pop(mocap):
    body, raw, planted = mocap
    P = _closed(planted.positions())
    med, nb = _jump_ratios(_steps(P))
    raw_med, _ = _jump_ratios(_steps(_closed(raw.positions())))
    # measured: raw 3.53, planted 3.57 / 2.05 (before the fix 7.6 / 4.4, at the right knee)
    assert med <= max(4.0, 1.15 * raw_med)
    assert nb <= 3.0
    # and no joint rotation turns by more than the capture does: the thighs and shins by < 20 deg
    ix = body.skeleton.index
    for name in ("l_thigh", "r_thigh", "l_shin", "r_shin"):
        A = planted.rotations[:, ix(name)]
        B = np.roll(A, -1, axis=0)
        cos = (np.einsum("fij,fij->f", A, B) - 1) / 2
        assert np.degrees(np.arccos(np.clip(cos, -1, 1))).max() < 20.0, name


def test_planted_swivel_is_the_captures(mocap):
    """The planted thighs keep the capture's orientation up to the foot correction (a few degrees)."""
    body, raw, planted = mocap
    sk = body.skeleton
    G0 = sk.fk(raw.rotations, raw.root_translation)
    G1 = planted.fk()
    for name in ("l_thigh", "r_thigh"):
        j = sk.index(name)
        cos = (np.einsum("fij,fij->f", G0[:, j, :3, :3], G1[:, j, :3, :3]) - 1) / 2
        # measured max 14 / 12 deg (before the fix the right thigh was 90 deg off the capture)
        assert np.degrees(np.arccos(np.clip(cos, -1, 1))).max() < 25.0, name


def test_fk_is_the_planted_skeleton(mocap, exported):
    body, raw, planted = mocap
    from scipy.spatial import cKDTree

    sk = body.skeleton
    G = planted.fk()
    assert G.shape == (FRAMES, sk.n_joints, 4, 4)
    np.testing.assert_allclose(G, sk.fk(planted.rotations, planted.root_translation), atol=1e-12)
    np.testing.assert_allclose(planted.positions(), G[..., :3, 3], atol=1e-12)
    # at given times: the same planted solve (the stored frames are the cycle's own times)
    np.testing.assert_allclose(planted.positions(planted.times), planted.positions(), atol=1e-9)
    # these are the transforms the surface is skinned with ...
    rest_inv = np.linalg.inv(sk.fk(sk.rest_rotations(1))[0])
    M = body.skin_matrices(planted.rotations, planted.root_translation)
    np.testing.assert_allclose(G @ rest_inv[None], M, atol=1e-12)
    # ... so the body's section curves skinned with fk() lie on the exported surface (up to the
    # grid sampling and the blends: measured median 2.5 mm, max 32 mm; the unplanted cycle's
    # joints, which PlantedCycle used to hand out, give 9.2 mm and 112 mm)
    for cyc, ok in ((planted, True), (raw, False)):
        pts = body.skinned_curves(cyc.fk() @ rest_inv[None], "lbs")
        d = np.array([cKDTree(exported[f]).query(pts[f])[0] for f in range(FRAMES)])
        close = np.median(d) < 0.005 and d.max() < 0.045
        assert close == ok, (np.median(d), d.max())
