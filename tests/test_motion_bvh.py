"""BVH parsing, errors, units, mapping and retargeting."""

import json
from pathlib import Path

import numpy as np
import pytest

from pdeanim.errors import PdeanimError
from pdeanim.motion.bvh import CMU_UNIT, load_bvh, load_mapping, parse_bvh, retarget
from pdeanim.motion.skeleton import CMU_NAMES, rotation_x, rotation_y, rotation_z

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"
CMU = DATA / "human" / "cmu_12_03.bvh"
needs_cmu = pytest.mark.skipif(not CMU.exists(), reason=f"shared test data not found: {CMU}")

SMALL = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Leg
  {
    OFFSET 1 -2 0
    CHANNELS 3 Xrotation Yrotation Zrotation
    End Site
    {
      OFFSET 0 -3 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.04
1 2 3 10 20 30 40 50 60
0 0 0 0 0 0 0 0 0
"""


def write(tmp_path, text, name="bad.bvh"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_small_file_channel_order_and_units():
    b = parse_bvh(SMALL, "small.bvh", scale=0.5)
    assert b.names == ["Hips", "Leg"] and list(b.parents) == [-1, 0]
    assert b.fps == pytest.approx(25.0)
    np.testing.assert_allclose(b.offsets[1], [0.5, -1.0, 0.0])
    np.testing.assert_allclose(b.end_sites[1], [0.0, -1.5, 0.0])
    R = b.rotations()
    d = np.deg2rad
    # intrinsic, in the listed order: Z X Y for the root, X Y Z for the leg
    np.testing.assert_allclose(R[0, 0], rotation_z(d(10)) @ rotation_x(d(20)) @ rotation_y(d(30)), atol=1e-14)
    np.testing.assert_allclose(R[0, 1], rotation_x(d(40)) @ rotation_y(d(50)) @ rotation_z(d(60)), atol=1e-14)
    root, _ = b.translations()
    np.testing.assert_allclose(root[0], [0.5, 1.0, 1.5])
    P = b.positions()
    np.testing.assert_allclose(P[0, 1], root[0] + R[0, 0] @ [0.5, -1.0, 0.0], atol=1e-14)
    sk = b.skeleton(end_sites=True)
    assert sk.names[-1] == "Leg_End"


@pytest.mark.parametrize("text, match", [
    ("\n".join(SMALL.splitlines()[:11]), r"bad\.bvh:11: file ends while reading .*truncated file\?"),
    (SMALL.split("MOTION")[0], r"bad\.bvh:\d+: no MOTION section \(truncated file\?\)"),
    (SMALL.replace("Xrotation Yrotation Zrotation", "Xrotation Yrotation Wrotation"),
     r"bad\.bvh:9: unknown channel 'Wrotation' for joint 'Leg'; valid channels: Xposition"),
    (SMALL.replace("Frames: 2", "Frames: 3"), r"bad\.bvh:\d+: 'Frames: 3' declared but 2 frame lines"),
    (SMALL.replace("0 0 0 0 0 0 0 0 0\n", ""), r"'Frames: 2' declared but 1 frame lines found \(truncated"),
    (SMALL.replace("1 2 3 10", "1 2 x 10"), r"bad\.bvh:19: frame 0: 'x' is not a number"),
    (SMALL.replace("1 2 3 10 20 30 40 50 60", "1 2 3 10 20 30 40 50"),
     r"bad\.bvh:19: frame 0 has 8 values; the hierarchy declares 9 channels"),
    (SMALL.replace("OFFSET 1 -2 0", "OFFSET 1 -2 zero"), r"bad\.bvh:8: OFFSET of joint 'Leg': 'zero' is not a number"),
    (SMALL.replace("Frame Time: 0.04", "Frame Time: -1"), r"bad\.bvh:18: 'Frame Time:' must be positive"),
    (SMALL.replace("HIERARCHY", "HIERARCH"), r"bad\.bvh:1: a BVH file starts with HIERARCHY"),
    (SMALL.replace("CHANNELS 3", "CHANNELS 7"), r"joint 'Leg' declares 7 channels"),
])
def test_bad_files_give_clear_errors(tmp_path, text, match):
    with pytest.raises(PdeanimError, match=match):
        load_bvh(write(tmp_path, text))


def test_missing_file_and_bad_scale(tmp_path):
    with pytest.raises(PdeanimError, match="cannot read BVH file"):
        load_bvh(tmp_path / "nope.bvh")
    with pytest.raises(PdeanimError, match="scale"):
        parse_bvh(SMALL, "s.bvh", scale=0)


def test_mapping_file_errors(tmp_path):
    p = tmp_path / "map.json"
    p.write_text("{not json")
    with pytest.raises(PdeanimError, match=r"map\.json:1: not valid JSON"):
        load_mapping(p)
    p.write_text("[1, 2]")
    with pytest.raises(PdeanimError, match="JSON object of strings"):
        load_mapping(p)
    b = parse_bvh(SMALL, "small.bvh")
    p.write_text(json.dumps({"Hips": "pelvis"}))
    with pytest.raises(PdeanimError, match="our skeleton has no joint 'pelvis'"):
        retarget(b, mapping=p)
    p.write_text(json.dumps({"Leg": "l_thigh"}))
    with pytest.raises(PdeanimError, match="onto our root 'hips'"):
        retarget(b, mapping=p)


@needs_cmu
def test_cmu_clip_parses():
    b = load_bvh(CMU, drop_tpose=False)
    assert b.n_frames == 566
    assert b.fps == pytest.approx(120.0, rel=1e-4)
    assert len(b.names) == 31
    assert b.scale == CMU_UNIT
    b2 = load_bvh(CMU)  # frame 0 is the cgspeed T-pose and is dropped
    assert b2.n_frames == 565
    P = b2.positions()
    hips = P[:, b2.names.index("Hips")]
    assert 0.85 < hips[:, 1].mean() < 1.0  # hip height ~0.9 m: units are right
    v = np.linalg.norm(hips[-1, [0, 2]] - hips[0, [0, 2]]) / (b2.n_frames / b2.fps)
    assert 0.75 < v < 0.95  # ~0.85 m/s


@needs_cmu
def test_cmu_retarget_follows_bone_directions(tmp_path):
    b = load_bvh(CMU)
    m = retarget(b)
    P = m.positions()
    Ps = b.positions()
    sk = m.skeleton
    for ours, child in (("l_thigh", "l_shin"), ("r_shin", "r_foot"), ("l_upper_arm", "l_forearm"),
                        ("r_forearm", "r_hand"), ("spine", "chest")):
        do = P[:, sk.index(child)] - P[:, sk.index(ours)]
        ds = Ps[:, b.names.index(CMU_NAMES[child])] - Ps[:, b.names.index(CMU_NAMES[ours])]
        cos = np.sum(do * ds, 1) / np.linalg.norm(do, axis=1) / np.linalg.norm(ds, axis=1)
        assert cos.min() > 1 - 1e-9, ours
    # bone lengths are ours
    L = np.linalg.norm(P[:, 1:] - P[:, sk.parents[1:]], axis=-1)
    np.testing.assert_allclose(L, np.broadcast_to(sk.bone_lengths[1:], L.shape), atol=1e-9)
    # on the floor, walking towards +Z, upright
    sole = P[:, [sk.index(n) for n in ("l_heel", "l_toe_end", "r_heel", "r_toe_end")], 1]
    assert abs(np.percentile(sole.min(1), 10)) < 1e-9
    assert P[-1, 0, 2] - P[0, 0, 2] > 3.0
    assert np.all(P[:, sk.index("head"), 1] > P[:, 0, 1] + 0.4)
    # an explicit mapping file gives the same result
    mp = tmp_path / "cmu.json"
    mp.write_text(json.dumps({v: k for k, v in CMU_NAMES.items()}))
    m2 = retarget(b, mapping=mp)
    np.testing.assert_allclose(m2.rotations, m.rotations, atol=1e-12)


@needs_cmu
def test_z_up_source_is_turned_upright():
    from scipy.spatial.transform import Rotation

    from pdeanim.motion.bvh import BVH

    b = load_bvh(CMU)
    # a Z-up copy of the clip: the world turned by +90 deg about X (offsets C o, rotations C R C^T)
    C = rotation_x(np.array(np.pi / 2))
    R = C @ b.rotations() @ C.T
    mot = b.motion.copy()
    mot[:, :3] = mot[:, :3] @ C.T
    for j, (ch, cols) in enumerate(zip(b.channels, b._columns())):
        rot = [(n, c) for n, c in zip(ch, cols) if n.endswith("rotation")]
        order = "".join(n[0] for n, _ in rot)
        assert order == "ZYX"
        mot[:, [c for _, c in rot]] = Rotation.from_matrix(R[:, j]).as_euler(order, degrees=True)
    bz = BVH(b.path, b.names, b.parents, b.offsets @ C.T, b.channels,
             {k: v @ C.T for k, v in b.end_sites.items()}, b.frame_time, mot, b.scale)
    assert bz.positions()[:, 0, 2].mean() > 0.8  # really Z up
    m = retarget(b)
    mz = retarget(bz, up="z")
    np.testing.assert_allclose(mz.positions(), m.positions(), atol=1e-9)
    with pytest.raises(PdeanimError, match="unknown up axis 'x'"):
        retarget(b, up="x")


@needs_cmu
def test_retarget_with_hinge_limits():
    b = load_bvh(CMU)
    m = retarget(b, limits=True)
    for j in ("l_shin", "r_shin", "l_forearm", "r_forearm"):
        a = m.skeleton.hinge_angles(m.rotations, j)
        assert a.min() >= -1e-12 and a.max() <= np.deg2rad(150) + 1e-12
    P = m.positions()
    sk = m.skeleton
    L = np.linalg.norm(P[:, 1:] - P[:, sk.parents[1:]], axis=-1)
    np.testing.assert_allclose(L, np.broadcast_to(sk.bone_lengths[1:], L.shape), atol=1e-9)
