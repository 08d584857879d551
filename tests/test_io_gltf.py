"""glTF export: Khronos-validator clean, and frames read back by applying weights / the skin."""

from __future__ import annotations

import json
import struct
import subprocess
from pathlib import Path

import numpy as np
import pygltflib
import pytest
from scipy.spatial.transform import Rotation
from test_io_samples import swim

from pdeanim.animation import Animation
from pdeanim.errors import PdeanimError
from pdeanim.io import gltf as G

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "tools" / "gltf_validate.mjs"


@pytest.fixture(scope="module")
def validator():
    why = G.validator_available()
    if why is not None:
        pytest.skip(f"Khronos glTF validator unavailable: {why}")
    return G.validate


def _run_script(path):
    return subprocess.run(["node", str(SCRIPT), str(path)], capture_output=True, text=True, timeout=300)


def _glb_json(path):
    raw = Path(path).read_bytes()
    n, kind = struct.unpack_from("<II", raw, 12)
    assert kind == 0x4E4F534A
    js = json.loads(raw[20:20 + n])
    rest = raw[20 + n:]
    blen = struct.unpack_from("<I", rest, 0)[0]
    return js, rest[8:8 + blen]


def _assert_clean(report):
    assert report["errors"] == 0 and report["warnings"] == 0, report["messages"]
    assert report["infos"] == 0 and report["hints"] == 0, report["messages"]


# --------------------------------------------------------------------------- morph targets

@pytest.mark.parametrize("normals", [True, False])
def test_morph_glb_is_validator_clean(tmp_path, validator, normals):
    path = G.write_morph_glb(tmp_path / "swim.glb", swim(8), normals=normals)
    _assert_clean(validator(path))
    proc = _run_script(path)  # the plain script too: exit 0 and the counts line
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "0 errors, 0 warnings, 0 infos, 0 hints" in proc.stdout


def test_gltf_json_variant_is_validator_clean(tmp_path, validator):
    path = G.write_morph_glb(tmp_path / "swim.gltf", swim(5))
    _assert_clean(validator(path))
    frames, _, _ = G.read_glb_animation(path)
    assert np.allclose(frames[:-1], swim(5).frames.astype(np.float32), atol=1e-6)


def test_negative_control_fails_validation(tmp_path, validator):
    # drop POSITION min/max: the validator must flag it and the script must exit 1
    path = G.write_morph_glb(tmp_path / "ok.glb", swim(4))
    js, blob = _glb_json(path)
    pos = js["meshes"][0]["primitives"][0]["attributes"]["POSITION"]
    del js["accessors"][pos]["min"], js["accessors"][pos]["max"]
    bad = tmp_path / "bad.glb"
    bad.write_bytes(G._glb_bytes(js, blob))
    report = validator(bad)
    assert report["errors"] >= 1
    assert "MESH_PRIMITIVE_POSITION_ACCESSOR_WITHOUT_BOUNDS" in {m["code"] for m in report["messages"]}
    assert _run_script(bad).returncode == 1
    junk = tmp_path / "junk.glb"
    junk.write_bytes(b"not a gltf at all")
    assert _run_script(junk).returncode == 1
    assert validator(junk)["errors"] >= 1


def test_morph_glb_round_trip_equals_float32_frames(tmp_path):
    anim = swim(8, fps=30.0)
    path = G.write_morph_glb(tmp_path / "a.glb", anim)
    frames, faces, times = G.read_glb_animation(path)
    F = anim.n_frames
    assert frames.shape == (F + 1, anim.n_vertices, 3)
    np.testing.assert_array_equal(faces, anim.faces)
    np.testing.assert_allclose(times, np.arange(F + 1) / 30.0, rtol=0, atol=1e-6)
    f32 = anim.frames.astype(np.float32).astype(float)
    # base (float32) + 1 * (float32 delta): equal to the float32 frame up to one rounding
    assert np.abs(frames[:F] - f32).max() < 1e-7
    np.testing.assert_array_equal(frames[F], frames[0])  # closing key = frame 0 exactly


def test_morph_glb_layout(tmp_path):
    anim = swim(6, fps=12.0)
    path = G.write_morph_glb(tmp_path / "a.glb", anim, extras={"command": "pdeanim swim"})
    g = pygltflib.GLTF2().load(str(path))
    prim = g.meshes[0].primitives[0]
    assert len(prim.targets) == 5
    assert g.meshes[0].extras["targetNames"] == [f"frame_{k:04d}" for k in range(1, 6)]
    for t in prim.targets:
        for acc in t.values():
            assert g.accessors[acc].min is not None and g.accessors[acc].max is not None
    assert g.accessors[prim.indices].componentType == pygltflib.UNSIGNED_INT
    for view in g.bufferViews[:3]:
        assert view.target in (pygltflib.ARRAY_BUFFER, pygltflib.ELEMENT_ARRAY_BUFFER)
    (a,) = g.animations
    (s,) = a.samplers
    assert s.interpolation == "LINEAR" and a.channels[0].target.path == "weights"
    for acc in (s.input, s.output):
        assert g.bufferViews[g.accessors[acc].bufferView].target is None
    t_acc = g.accessors[s.input]
    assert t_acc.min == [0.0] and t_acc.max == [pytest.approx(0.5)]
    w = G._read_accessor(g, [g.binary_blob()], s.output, path).reshape(7, 5)
    expect = np.zeros((7, 5))
    expect[np.arange(1, 6), np.arange(5)] = 1
    np.testing.assert_array_equal(w, expect)  # one-hot, closing key all zero
    extras = g.scenes[0].extras
    assert extras["command"] == "pdeanim swim"
    info = extras["pdeanim"]
    assert info["fps"] == 12.0 and info["frames"] == 6 and info["period"] == 0.5 and info["units"] == "model"
    assert info["metadata"]["species"] == "eel" and info["metadata"]["bad"] is None
    assert info["metadata"]["wave"] == [0, 1, 2]
    spine = np.array(info["spine"])
    assert spine.shape == anim.spine.shape
    assert np.abs(spine - anim.spine).max() <= 5e-7


def test_morph_normals_are_unit_and_outward(tmp_path):
    anim = swim(4)
    path = G.write_morph_glb(tmp_path / "a.glb", anim)
    g = pygltflib.GLTF2().load(str(path))
    n = G._read_accessor(g, [g.binary_blob()], g.meshes[0].primitives[0].attributes.NORMAL, path)
    assert np.allclose(np.linalg.norm(n, axis=1), 1, atol=1e-6)
    radial = anim.frames[0] * [1, 1, 0]
    assert np.mean(np.sum(n * radial, axis=1) > 0) > 0.95


def test_single_frame_is_a_static_mesh(tmp_path, validator):
    anim = swim(1)
    path = G.write_morph_glb(tmp_path / "one.glb", anim)
    js, _ = _glb_json(path)
    assert "animations" not in js and "targets" not in js["meshes"][0]["primitives"][0]
    _assert_clean(validator(path))
    with pytest.raises(PdeanimError, match="no animations"):
        G.read_glb_animation(path)


def test_morph_errors(tmp_path):
    anim = swim(3)
    p = G.write_morph_glb(tmp_path / "a.glb", anim)
    with pytest.raises(PdeanimError, match="already exists"):
        G.write_morph_glb(p, anim)
    G.write_morph_glb(p, anim, force=True)
    with pytest.raises(PdeanimError, match="reserved"):
        G.write_morph_glb(tmp_path / "b.glb", anim, extras={"pdeanim": 1})
    with pytest.raises(PdeanimError, match="extras must be a dict"):
        G.write_morph_glb(tmp_path / "b.glb", anim, extras=["x"])
    with pytest.raises(PdeanimError, match="faces must have shape"):
        G.write_morph_glb(tmp_path / "c.glb", Animation(anim.frames, np.zeros((0, 3), int)))
    assert not (tmp_path / "b.glb").exists() and not (tmp_path / "c.glb").exists()


def test_reader_errors(tmp_path):
    with pytest.raises(PdeanimError, match="no such file"):
        G.read_glb_animation(tmp_path / "missing.glb")
    junk = tmp_path / "junk.glb"
    junk.write_bytes(b"\x00\x01garbage")
    with pytest.raises(PdeanimError, match="not a readable glTF"):
        G.read_glb_animation(junk)
    p = G.write_morph_glb(tmp_path / "a.glb", swim(3))
    with pytest.raises(PdeanimError, match="animation 3 does not exist"):
        G.read_glb_animation(p, animation=3)
    if G.validator_available() is None:
        with pytest.raises(PdeanimError, match="no such file"):
            G.validate(tmp_path / "missing.glb")


def test_validate_returns_none_without_validator(monkeypatch, tmp_path):
    monkeypatch.setattr(G.shutil, "which", lambda name: None)
    assert "node is not installed" in G.validator_available()
    assert G.validate(tmp_path / "whatever.glb") is None


def test_vertex_normals_fallback_for_unused_vertex():
    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [5, 5, 5.0]])
    n = G.vertex_normals(pts, np.array([[0, 1, 2]]))
    np.testing.assert_allclose(n[:3], [[0, 0, 1]] * 3)
    np.testing.assert_allclose(n[3], [0, 1, 0])


# --------------------------------------------------------------------------- skin

def _bar_rig(n_frames=6, seed=1):
    """A 2 m bar along +Y with a 4-joint chain, a rest rotation, 2-joint blend weights."""
    rng = np.random.default_rng(seed)
    nu, nv = 17, 8
    y = np.linspace(0, 2, nu)
    v = 2 * np.pi * np.arange(nv) / nv
    Y, W = np.meshgrid(y, v, indexing="ij")
    verts = np.stack([0.1 * np.cos(W), Y, 0.1 * np.sin(W)], -1).reshape(-1, 3)
    faces = []
    for i in range(nu - 1):
        for j in range(nv):
            a, b = i * nv + j, i * nv + (j + 1) % nv
            c, d = (i + 1) * nv + j, (i + 1) * nv + (j + 1) % nv
            faces += [[a, b, c], [b, d, c]]
    J = 4
    parents = np.array([-1, 0, 1, 2])
    rest_t = np.array([[0.0, 0.0, 0.0], [0, 0.5, 0], [0, 0.5, 0], [0, 0.5, 0]])
    rest_r = np.tile([0.0, 0, 0, 1], (J, 1))
    rest_r[2] = Rotation.from_euler("y", 0.3).as_quat()  # a twisted rest pose: IBMs are not pure offsets
    seg = np.clip(verts[:, 1] / 0.5, 0, 2.999)
    k = np.floor(seg).astype(int)
    a = seg - k
    sj = np.zeros((len(verts), 4), int)
    sw = np.zeros((len(verts), 4))
    sj[:, 0], sj[:, 1] = k, k + 1
    sw[:, 0], sw[:, 1] = 1 - a, a
    sj[:, 2:] = 3  # junk joints at zero weight: the writer must set them to 0
    F = n_frames
    ph = 2 * np.pi * np.arange(F) / F
    rot = np.empty((F, J, 4))
    for j in range(J):
        e = np.stack([0.4 * np.sin(ph + j), 0.2 * np.cos(ph), 0.1 * np.sin(2 * ph)], -1) * (j > 0)
        rot[:, j] = (Rotation.from_euler("zxy", e) * Rotation.from_quat(rest_r[j])).as_quat()
    rot[::2] *= -1  # sign flips must not matter
    root_t = np.stack([0.05 * np.sin(ph), 0.02 * np.cos(2 * ph), 0.3 * np.arange(F) / F], -1)
    return dict(vertices=verts + 1e-3 * rng.standard_normal(verts.shape), faces=np.array(faces),
                joint_names=["root", "j1", "j2", "j3"], joint_parents=parents, rest_translations=rest_t,
                rest_rotations=rest_r, skin_joints=sj, skin_weights=sw * 3.0,  # un-normalised on purpose
                rotations=rot, root_translations=root_t, fps=24.0)


def _numpy_lbs(rig):
    """Independent LBS: forward kinematics with scipy rotations, M_j = G_j(t) G_j(rest)^-1."""
    def fk(locals_r, locals_t):
        G = []
        for j, p in enumerate(rig["joint_parents"]):
            L = np.eye(4)
            L[:3, :3] = Rotation.from_quat(locals_r[j]).as_matrix()
            L[:3, 3] = locals_t[j]
            G.append(L if p < 0 else G[p] @ L)
        return np.array(G)

    rest = fk(rig["rest_rotations"], rig["rest_translations"])
    w = rig["skin_weights"] / rig["skin_weights"].sum(1, keepdims=True)
    hom = np.c_[rig["vertices"], np.ones(len(rig["vertices"]))]
    out = []
    for k in range(len(rig["rotations"])):
        t = rig["rest_translations"].copy()
        t[0] = rig["root_translations"][k]
        M = fk(rig["rotations"][k], t) @ np.linalg.inv(rest)
        out.append(sum(w[:, c, None] * np.einsum("vab,vb->va", M[rig["skin_joints"][:, c]], hom)[:, :3]
                       for c in range(4)))
    return np.array(out)


def test_skinned_glb_is_validator_clean(tmp_path, validator):
    path = G.write_skinned_glb(tmp_path / "walk.glb", **_bar_rig())
    _assert_clean(validator(path))


def test_skinned_frames_equal_numpy_lbs(tmp_path):
    rig = _bar_rig(8)
    path = G.write_skinned_glb(tmp_path / "walk.glb", **rig, metadata={"gait": "walk"})
    frames, faces, times = G.read_glb_animation(path)
    expect = _numpy_lbs(rig)
    assert frames.shape == (9, len(rig["vertices"]), 3)
    np.testing.assert_array_equal(faces, rig["faces"])
    np.testing.assert_allclose(times, np.arange(9) / 24.0, atol=1e-6)
    assert np.abs(frames[:8] - expect).max() < 1e-5
    assert np.abs(frames[8] - frames[0]).max() < 1e-6  # closing key = frame 0
    assert np.abs(frames[3] - frames[0]).max() > 0.05  # and it really moves
    g = pygltflib.GLTF2().load(str(path))
    assert g.scenes[0].extras["pdeanim"]["metadata"] == {"gait": "walk"}
    assert len(g.animations[0].channels) == 5  # 4 rotations + root translation


def test_skin_layout(tmp_path):
    rig = _bar_rig()
    path = G.write_skinned_glb(tmp_path / "walk.glb", **rig)
    g = pygltflib.GLTF2().load(str(path))
    blob = [g.binary_blob()]
    prim = g.meshes[0].primitives[0]
    sj = G._read_accessor(g, blob, prim.attributes.JOINTS_0, path)
    sw = G._read_accessor(g, blob, prim.attributes.WEIGHTS_0, path)
    assert np.all(sj[sw == 0] == 0)
    assert np.allclose(sw.sum(1), 1, atol=1e-7)
    ibm = G._read_accessor(g, blob, g.skins[0].inverseBindMatrices, path).reshape(-1, 4, 4)
    # column-major: the translation sits in elements 12..14, the last row in 3, 7, 11, 15
    np.testing.assert_allclose(ibm[:, :, 3], [[0, 0, 0, 1]] * 4, atol=0)
    np.testing.assert_allclose(ibm[1, 3, :3], [0, -0.5, 0], atol=1e-7)
    rot = G._read_accessor(g, blob, g.animations[0].samplers[1].output, path)
    assert np.all(np.sum(rot[1:] * rot[:-1], axis=1) >= 0)  # continuous signs, long swings never
    assert np.allclose(np.abs(np.sum(rot[-1] * rot[0])), 1, atol=1e-6)  # closing key = +-frame 0
    assert g.nodes[0].skin == 0 and g.nodes[0].translation is None and g.scenes[0].nodes == [0, 1]


@pytest.mark.parametrize("change, message", [
    (dict(joint_parents=np.array([-1, 0, 3, 2])), r"joint_parents\[2\] = 3"),
    (dict(joint_parents=np.array([0, 0, 1, 2])), r"joint_parents\[0\] must be -1"),
    (dict(joint_parents=np.array([-1, 0, 1])), r"shape \(4,\)"),
    (dict(rest_translations=np.zeros((3, 3))), "rest_translations"),
    (dict(rest_rotations=np.zeros((4, 4))), "zero or not finite"),
    (dict(rotations=np.ones((6, 3, 4))), r"rotations must have shape \(F, 4, 4\)"),
    (dict(root_translations=np.zeros((5, 3))), r"root_translations must be a finite \(6, 3\)"),
    (dict(skin_joints=np.full((136, 4), 7)), "must index joints 0..3"),
    (dict(skin_weights=-np.ones((136, 4))), "finite and >= 0"),
    (dict(skin_weights=np.zeros((136, 4))), "all skin weights zero"),
    (dict(skin_joints=np.zeros((136, 4), int), skin_weights=np.ones((136, 4))), "same joint twice"),
    (dict(faces=np.array([[0, 1, 999]])), "faces index vertices"),
    (dict(vertices=np.zeros((136, 2))), r"vertices must be a finite \(V, 3\)"),
])
def test_skin_errors(tmp_path, change, message):
    rig = _bar_rig()
    assert len(rig["vertices"]) == 136
    rig.update(change)
    with pytest.raises(PdeanimError, match=message):
        G.write_skinned_glb(tmp_path / "bad.glb", **rig)
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------- Skeleton adapter

def _chain_skeleton():
    from types import SimpleNamespace

    return SimpleNamespace(names=["hips", "spine", "chest", "head"], parents=np.array([-1, 0, 1, 2]),
                           offsets=np.array([[0.0, 0.0, 0.0], [0, 0.5, 0], [0, 0.5, 0], [0, 0.5, 0]]))


def _skeleton_motion(F=6):
    ph = 2 * np.pi * np.arange(F) / F
    e = np.stack([0.5 * np.sin(ph[:, None] + np.arange(4)), 0.2 * np.cos(ph)[:, None] * np.ones(4),
                  0.1 * np.sin(2 * ph)[:, None] * np.ones(4)], -1)
    R = Rotation.from_euler("zxy", e.reshape(-1, 3)).as_matrix().reshape(F, 4, 3, 3)
    root = np.stack([0.05 * np.sin(ph), 0.9 + 0.02 * np.cos(2 * ph), 0.1 * np.sin(ph)], -1)
    return R, root


@pytest.mark.parametrize("as_quat", [False, True])
def test_skeleton_adapter_matches_fk_convention(tmp_path, as_quat):
    rig = _bar_rig()
    sk = _chain_skeleton()
    R, root = _skeleton_motion()
    rotations = R
    if as_quat:  # the motion module's (w, x, y, z) order
        rotations = Rotation.from_matrix(R.reshape(-1, 3, 3)).as_quat().reshape(6, 4, 4)[..., [3, 0, 1, 2]]
    path = G.write_skeleton_glb(tmp_path / "sk.glb", sk, rig["vertices"], rig["faces"], rig["skin_joints"],
                                rig["skin_weights"], rotations, root, fps=30.0)
    frames, _, _ = G.read_glb_animation(path)
    # Skeleton.fk: G_root = [R_root, offset_root + root_translation]; rest = all identity rotations
    w = rig["skin_weights"] / rig["skin_weights"].sum(1, keepdims=True)
    hom = np.c_[rig["vertices"], np.ones(len(rig["vertices"]))]
    rest = np.eye(4)[None].repeat(4, 0)
    rest[:, :3, 3] = np.cumsum(sk.offsets, axis=0)
    for k in range(6):
        Gk = []
        for j, p in enumerate(sk.parents):
            L = np.eye(4)
            L[:3, :3] = R[k, j]
            L[:3, 3] = sk.offsets[j] + (root[k] if j == 0 else 0)
            Gk.append(L if p < 0 else Gk[p] @ L)
        M = np.array(Gk) @ np.linalg.inv(rest)
        expect = sum(w[:, c, None] * np.einsum("vab,vb->va", M[rig["skin_joints"][:, c]], hom)[:, :3]
                     for c in range(4))
        assert np.abs(frames[k] - expect).max() < 1e-5
    assert np.abs(frames[6] - frames[0]).max() < 1e-6


def test_skeleton_adapter_with_motion_skeleton(tmp_path):
    from pdeanim.motion import skeleton as sk_mod
    sk = sk_mod.Skeleton(**{k: getattr(_chain_skeleton(), k) for k in ("names", "parents", "offsets")})
    rig = _bar_rig()
    R, root = _skeleton_motion()
    path = G.write_skeleton_glb(tmp_path / "sk.glb", sk, rig["vertices"], rig["faces"], rig["skin_joints"],
                                rig["skin_weights"], R, root)
    g = pygltflib.GLTF2().load(str(path))
    frames, _, _ = G.read_glb_animation(path)
    # the glTF joint nodes, evaluated by the reader, must sit where Skeleton.fk puts the joints:
    # check through a vertex rigidly bound to each joint's origin
    joints = sk.positions(R, root)
    verts = np.asarray(sk.rest_positions())
    one = np.zeros((4, 4), int)
    one[:, 0] = np.arange(4)
    w = np.zeros((4, 4))
    w[:, 0] = 1
    p2 = G.write_skeleton_glb(tmp_path / "pts.glb", sk, verts, [[0, 1, 2], [1, 2, 3]], one, w, R, root)
    f2, _, _ = G.read_glb_animation(p2)
    np.testing.assert_allclose(f2[:6], joints, atol=1e-5)
    assert len(g.skins[0].joints) == 4 and frames.shape[0] == 7
    report = G.validate(path)
    if report is not None:
        _assert_clean(report)


def test_human_skeleton_glb_is_validator_clean(tmp_path, validator):
    from pdeanim.motion import skeleton as sk_mod
    sk = sk_mod.human_skeleton()
    J = sk.n_joints
    rest = sk.rest_positions()
    rng = np.random.default_rng(5)
    verts = np.repeat(rest, 3, axis=0) + 0.02 * rng.standard_normal((3 * J, 3))
    faces = np.arange(3 * J).reshape(J, 3)
    sj = np.zeros((3 * J, 4), int)
    sj[:, 0] = np.repeat(np.arange(J), 3)
    sj[:, 1] = sk.parents[sj[:, 0]].clip(0)
    sw = np.zeros((3 * J, 4))
    sw[:, 0], sw[:, 1] = 0.7, 0.3
    sw[sj[:, 0] == 0, 1] = 0  # the root's parent slot (-1 clipped to 0) must not repeat joint 0
    F = 8
    ph = 2 * np.pi * np.arange(F) / F
    rotvec = 0.3 * np.sin(ph[:, None, None] + np.arange(J)[None, :, None]) * np.array([1.0, 0.2, 0.1])
    R = Rotation.from_rotvec(rotvec.reshape(-1, 3)).as_matrix().reshape(F, J, 3, 3)
    path = G.write_skeleton_glb(tmp_path / "human.glb", sk, verts, faces, sj, sw, R, np.zeros((F, 3)))
    _assert_clean(validator(path))


def test_skeleton_adapter_errors(tmp_path):
    rig = _bar_rig()
    sk = _chain_skeleton()
    with pytest.raises(PdeanimError, match=r"rotations must have shape \(F, 4, 3, 3\) or \(F, 4, 4\)"):
        G.write_skeleton_glb(tmp_path / "x.glb", sk, rig["vertices"], rig["faces"], rig["skin_joints"],
                             rig["skin_weights"], np.zeros((6, 3, 3, 3)))
    R, root = _skeleton_motion()
    with pytest.raises(PdeanimError, match=r"root_translation must have shape \(6, 3\)"):
        G.write_skeleton_glb(tmp_path / "x.glb", sk, rig["vertices"], rig["faces"], rig["skin_joints"],
                             rig["skin_weights"], R, root[:2])


# --------------------------------------------------------------------------- load as Animation

def test_load_glb_animation_morph_and_skin(tmp_path):
    anim = swim(6, fps=12.0)
    back = G.load_glb_animation(G.write_morph_glb(tmp_path / "a.glb", anim))
    assert back.n_frames == 6 and back.fps == 12.0 and back.name == "swim"
    assert np.abs(back.frames - anim.frames).max() < 1e-6
    assert back.metadata["species"] == "eel"
    assert np.abs(back.spine - anim.spine).max() <= 5e-7
    rig = _bar_rig()
    skin = G.load_glb_animation(G.write_skinned_glb(tmp_path / "s.glb", **rig))
    assert skin.n_frames == 6 and skin.fps == 24.0 and skin.spine is None


def test_load_glb_animation_uneven_keys(tmp_path):
    path = G.write_morph_glb(tmp_path / "a.glb", swim(4))
    js, blob = _glb_json(path)
    acc = js["accessors"][js["animations"][0]["samplers"][0]["input"]]
    view = js["bufferViews"][acc["bufferView"]]
    times = np.array([0, 0.01, 0.1, 0.12, 0.3], np.float32)
    blob = bytearray(blob)
    blob[view["byteOffset"]:view["byteOffset"] + 20] = times.tobytes()
    acc["max"] = [float(times[-1])]
    bad = tmp_path / "uneven.glb"
    bad.write_bytes(G._glb_bytes(js, bytes(blob)))
    np.testing.assert_allclose(G.read_glb_animation(bad)[2], times)
    with pytest.raises(PdeanimError, match="not evenly spaced"):
        G.load_glb_animation(bad)


# --------------------------------------------------------------------------- reader on files others write

def test_reader_applies_node_hierarchy_transforms(tmp_path, validator):
    anim = swim(4)
    path = G.write_morph_glb(tmp_path / "a.glb", anim)
    js, blob = _glb_json(path)
    q = Rotation.from_euler("y", 0.7).as_quat()
    js["nodes"].append({"name": "parent", "children": [0], "translation": [1.0, 2.0, 3.0],
                        "rotation": [float(x) for x in q], "scale": [2.0, 2.0, 2.0]})
    js["scenes"][0]["nodes"] = [1]
    moved = tmp_path / "moved.glb"
    moved.write_bytes(G._glb_bytes(js, blob))
    _assert_clean(validator(moved))
    frames, _, _ = G.read_glb_animation(moved)
    expect = 2.0 * Rotation.from_quat(q).apply(anim.frames.reshape(-1, 3)).reshape(anim.frames.shape) + [1, 2, 3]
    assert np.abs(frames[:4] - expect).max() < 1e-5


def test_reader_handles_interleaved_and_sparse_accessors(tmp_path, validator):
    # a hand-built file in the style of other exporters: interleaved POSITION+NORMAL
    # (byteStride 24), a sparse morph target, and a STEP sampler
    base = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], np.float32)
    nrm = np.tile(np.array([0, 0, 1], np.float32), (4, 1))
    inter = np.concatenate([base, nrm], axis=1).tobytes()
    idx = np.array([0, 1, 2, 2, 1, 3], np.uint32).tobytes()
    sp_idx = np.array([3], np.uint32).tobytes()
    sp_val = np.array([[0, 0, 0.5]], np.float32).tobytes()
    times = np.array([0, 1], np.float32).tobytes()
    w = np.array([0, 1], np.float32).tobytes()
    blob = inter + idx + sp_idx + sp_val + times + w
    o = np.cumsum([0, len(inter), len(idx), len(sp_idx), len(sp_val), len(times)])
    js = {
        "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "NORMAL": 1}, "indices": 2,
                                    "targets": [{"POSITION": 3}]}]}],
        "buffers": [{"byteLength": len(blob)}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": int(o[0]), "byteLength": len(inter), "byteStride": 24, "target": 34962},
            {"buffer": 0, "byteOffset": int(o[1]), "byteLength": len(idx), "target": 34963},
            {"buffer": 0, "byteOffset": int(o[2]), "byteLength": len(sp_idx)},
            {"buffer": 0, "byteOffset": int(o[3]), "byteLength": len(sp_val)},
            {"buffer": 0, "byteOffset": int(o[4]), "byteLength": len(times)},
            {"buffer": 0, "byteOffset": int(o[5]), "byteLength": len(w)},
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
             "min": [0, 0, 0], "max": [1, 1, 0]},
            {"bufferView": 0, "byteOffset": 12, "componentType": 5126, "count": 4, "type": "VEC3"},
            {"bufferView": 1, "componentType": 5125, "count": 6, "type": "SCALAR"},
            {"componentType": 5126, "count": 4, "type": "VEC3", "min": [0, 0, 0], "max": [0, 0, 0.5],
             "sparse": {"count": 1, "indices": {"bufferView": 2, "componentType": 5125},
                        "values": {"bufferView": 3}}},
            {"bufferView": 4, "componentType": 5126, "count": 2, "type": "SCALAR", "min": [0], "max": [1]},
            {"bufferView": 5, "componentType": 5126, "count": 2, "type": "SCALAR"},
        ],
        "animations": [{"samplers": [{"input": 4, "output": 5, "interpolation": "STEP"}],
                        "channels": [{"sampler": 0, "target": {"node": 0, "path": "weights"}}]}],
    }
    path = tmp_path / "other.glb"
    path.write_bytes(G._glb_bytes(js, blob))
    report = validator(path)
    assert report["errors"] == 0 and report["warnings"] == 0, report["messages"]
    frames, faces, times = G.read_glb_animation(path)
    np.testing.assert_array_equal(times, [0, 1])
    np.testing.assert_array_equal(frames[0], base)
    np.testing.assert_array_equal(frames[1], base + np.array([[0, 0, 0]] * 3 + [[0, 0, 0.5]]))
    np.testing.assert_array_equal(faces, [[0, 1, 2], [2, 1, 3]])
