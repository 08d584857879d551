"""Transfer onto the MakeHuman suit, scored against its MHCLO ground truth.

The base mesh (metres) is deformed by a smooth known motion; the suit's true
motion is its MHCLO fitting evaluated on every deformed frame (offset scales
measured at rest, so the garment keeps its thickness). The transfer binds the
rest suit (the fitting evaluated on the rest base, as the data README advises)
to the base mesh and carries the base mesh's displacement over.
"""

from pathlib import Path

import numpy as np
import pytest

from pdeanim.animation import Animation
from pdeanim.extract.load import load_mesh
from pdeanim.io.makehuman import DM_TO_M, evaluate_fitting, load_makehuman_obj, read_fitting
from pdeanim.metrics.transfer import transfer_quality
from pdeanim.transfer import transfer_animation

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data" / "human"

pytestmark = pytest.mark.skipif(not (DATA / "base.obj").exists(), reason=f"MakeHuman data not found in {DATA}")

# Error bounds held by the test, millimetres at human scale (metres x 1000). Measured on this data
# (12 frames, motion up to 100 mm on the suit):
#   source = whole base mesh:          closest mean 0.39 max 10.7 | nearest mean 0.74 max 9.2
#   source = body + helper-tights:     closest mean 0.21 max 8.4  | nearest mean 0.67 max 9.1
# The max sits where the suit stands ~2 cm off the body in a region that rotates (collar, shoulders):
# a displacement map carries no rotation of that offset, so the error is about |grad D| x offset.
BOUNDS_MM = {
    ("all", "closest"): (0.5, 12.0), ("all", "nearest"): (0.9, 11.0),
    ("worn", "closest"): (0.3, 9.5), ("worn", "nearest"): (0.8, 10.5),
}
WORN = ["body", "helper-tights"]  # the surfaces the suit is fitted over


def smooth_motion(V, n_frames=12):
    """A known smooth cyclic motion of a standing body (metres, Y up).

    A twist about the vertical axis growing with height (up to ±20° at the
    head), a forward bend about the hips (±15°) and a sideways sway, all
    sin(2πk/F): a smooth displacement field with real rotations in it.
    """
    V = np.asarray(V, float)
    y = V[:, 1]
    y0, y1 = y.min(), y.max()
    h = (y - y0) / (y1 - y0)
    hip = 0.53
    frames = []
    for k in range(n_frames):
        ph = 2 * np.pi * k / n_frames
        tw = np.radians(20) * np.sin(ph) * h ** 2
        c, s = np.cos(tw), np.sin(tw)
        X = V.copy()
        X[:, 0] = c * V[:, 0] + s * V[:, 2]
        X[:, 2] = -s * V[:, 0] + c * V[:, 2]
        # bend forward about a horizontal axis at hip height, weighted smoothly above it
        w = np.clip((h - hip) / (1 - hip), 0, 1) ** 2
        b = np.radians(15) * np.sin(ph + 0.7) * w
        yc = y0 + hip * (y1 - y0)
        cy, sy = np.cos(b), np.sin(b)
        Y = X[:, 1] - yc
        Z = X[:, 2]
        X[:, 1] = yc + cy * Y - sy * Z
        X[:, 2] = sy * Y + cy * Z
        X[:, 0] += 0.04 * np.sin(ph) * h ** 3
        frames.append(X)
    frames = np.array(frames)
    frames[0] = V  # the cycle starts at rest exactly
    return frames


@pytest.fixture(scope="module")
def human():
    base = load_makehuman_obj(DATA / "base.obj", units="m")
    fit = read_fitting(DATA / "male_elegantsuit01.mhclo")
    suit = load_mesh(DATA / "male_elegantsuit01.obj")
    frames = smooth_motion(base.vertices)
    truth = evaluate_fitting(fit, frames, scale_vertices=base.vertices, units="m")
    rest_suit = truth[0]
    anim = Animation(frames, base.faces, fps=12.0, name="bend")
    return base, suit, anim, truth, rest_suit


def test_base_mesh_keeps_its_vertices_and_is_converted_to_metres(human):
    base = human[0]
    n_v = sum(1 for line in open(DATA / "base.obj") if line.startswith("v "))
    assert len(base.vertices) == n_v == 19158
    raw = load_mesh(DATA / "base.obj").vertices
    np.testing.assert_array_equal(base.vertices, raw * DM_TO_M)
    assert 1.5 < np.ptp(base.vertices[:, 1]) < 1.9  # about 1.7 m tall


def test_rest_suit_from_mhclo_is_the_shipped_obj_modelled_on_another_body(human):
    base, suit, _, truth, rest_suit = human
    d = np.linalg.norm(rest_suit - suit.vertices * DM_TO_M, axis=1)
    # data README: mean 0.69 dm (max 1.2 dm) away from the OBJ as shipped
    assert 0.06 < d.mean() < 0.08 and d.max() < 0.13


def _source(base, anim, which):
    if which == "all":
        return anim
    F = base.group_faces(WORN)
    used = np.unique(F)
    remap = np.full(len(base.vertices), -1)
    remap[used] = np.arange(len(used))
    return Animation(anim.frames[:, used], remap[F], anim.fps, name=anim.name)


@pytest.mark.parametrize("which", ["all", "worn"])
@pytest.mark.parametrize("method", ["closest", "nearest"])
def test_suit_transfer_matches_mhclo_ground_truth(human, method, which):
    base, suit, anim, truth, rest_suit = human
    out = transfer_animation(_source(base, anim, which), rest_suit, suit.faces, method=method)
    assert out.frames.shape == truth.shape
    np.testing.assert_array_equal(out.frames[0], rest_suit)  # frame 0 is the target exactly
    np.testing.assert_array_equal(out.faces, suit.faces)
    err_mm = np.linalg.norm(out.frames - truth, axis=2) * 1000.0
    motion_mm = np.linalg.norm(truth - truth[0], axis=2).max() * 1000.0
    assert motion_mm > 100  # the motion is large: up to tens of centimetres
    print(f"{which}/{method}: mean {err_mm.mean():.3f} mm, max {err_mm.max():.3f} mm (motion up to {motion_mm:.0f} mm)")
    mean_bound, max_bound = BOUNDS_MM[which, method]
    assert err_mm.mean() < mean_bound
    assert err_mm.max() < max_bound
    q = transfer_quality(out.frames, out.faces)["summary"]
    # the suit has sliver triangles: the MHCLO ground truth itself flips up to 4 of its 14,956
    truth_flips = transfer_quality(truth, suit.faces)["summary"]["flipped_max"]
    assert truth_flips <= 4
    if method == "closest":
        assert q["flipped_max"] <= truth_flips + 2
    else:
        assert q["flipped_max"] < 0.005 * len(suit.faces)


def test_group_faces_of_the_base_mesh(human):
    base = human[0]
    body = base.group_faces("body")
    assert len(np.unique(body)) == 13380  # the body group of hm08
    with pytest.raises(Exception, match="no group named"):
        base.group_faces("no-such-group")


def test_fitting_errors(tmp_path):
    from pdeanim.errors import PdeanimError

    bad = tmp_path / "bad.mhclo"
    bad.write_text("name x\nverts 0\n1 2 3 0.5\n")
    with pytest.raises(PdeanimError, match="line 3"):
        read_fitting(bad)
    empty = tmp_path / "empty.mhclo"
    empty.write_text("name x\n")
    with pytest.raises(PdeanimError, match="no 'verts' rows"):
        read_fitting(empty)
    with pytest.raises(PdeanimError, match="no such file"):
        read_fitting(tmp_path / "missing.mhclo")
    fit = read_fitting(DATA / "male_elegantsuit01.mhclo")
    with pytest.raises(PdeanimError, match="keep the full base mesh"):
        evaluate_fitting(fit, np.zeros((13380, 3)))


def test_proxy_fitting_and_json_assets():
    from pdeanim.io.makehuman import read_json_asset

    base = load_mesh(DATA / "base.obj")
    proxy = read_fitting(DATA / "male1591.proxy")
    low = load_mesh(DATA / "male1591.obj")
    d = np.linalg.norm(evaluate_fitting(proxy, base.vertices) - low.vertices, axis=1)
    assert proxy.n_vertices == len(low.vertices) == 1591
    assert 0.5 < d.mean() < 0.75  # dm; data README: about 0.62 dm (modelled on a modified body)
    skel = read_json_asset(DATA / "default.mhskel")
    assert isinstance(skel, dict) and skel


def test_makehuman_unit_and_json_errors(tmp_path):
    from pdeanim.errors import PdeanimError
    from pdeanim.io.makehuman import read_json_asset

    fit = read_fitting(DATA / "male_elegantsuit01.mhclo")
    base = load_mesh(DATA / "base.obj")
    with pytest.raises(PdeanimError, match="units"):
        evaluate_fitting(fit, base.vertices, units="inch")
    with pytest.raises(PdeanimError, match="units"):
        load_makehuman_obj(DATA / "base.obj", units="ft")
    bad = tmp_path / "x.mhskel"
    bad.write_text("{not json")
    with pytest.raises(PdeanimError, match="not valid JSON"):
        read_json_asset(bad)
    arr = tmp_path / "y.mhw"
    arr.write_text("[1, 2]")
    with pytest.raises(PdeanimError, match="JSON object"):
        read_json_asset(arr)
    with pytest.raises(PdeanimError, match="no such file"):
        read_json_asset(tmp_path / "none.mhw")
    with pytest.raises(PdeanimError, match="has no groups"):
        LoadedMesh = type(base)
        LoadedMesh(base.vertices, base.faces).group_faces("body")


def test_cli_transfer_onto_the_suit_keeps_its_obj_vertices(tmp_path):
    """Quads of the suit OBJ are split for glTF; the .glb base mesh is the OBJ's v lines, in order."""
    import subprocess
    import sys

    import trimesh

    from pdeanim.io.npz import save_animation

    base = load_mesh(DATA / "base.obj")  # decimetres, as the suit OBJ
    anim = Animation(smooth_motion(base.vertices * DM_TO_M) / DM_TO_M, base.faces, fps=12.0, name="bend")
    save_animation(tmp_path / "bend.npz", anim)
    r = subprocess.run([sys.executable, "-m", "pdeanim.cli", "transfer", "bend.npz", "--to",
                        str(DATA / "male_elegantsuit01.obj"), "-o", "suit.glb", "--quality", "q.json"],
                       capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "identity" in r.stderr  # the suit already sits on the base mesh: no re-alignment
    v_lines = np.array([[float(x) for x in line.split()[1:4]]
                        for line in open(DATA / "male_elegantsuit01.obj") if line.startswith("v ")])
    scene = trimesh.load(tmp_path / "suit.glb", process=False, maintain_order=True)
    geom = list(scene.geometry.values())[0] if isinstance(scene, trimesh.Scene) else scene
    assert len(geom.vertices) == len(v_lines) == 7613
    np.testing.assert_allclose(geom.vertices, v_lines, atol=1e-5 * np.abs(v_lines).max())
    assert len(geom.faces) == 2 * 7478  # every quad split in two
