"""glTF 2.0 binary (.glb) animation export, a reader for checks, and the Khronos validator.

Two kinds of animated file are written, both clean under the Khronos glTF validator
(0 errors, 0 warnings, 0 infos, 0 hints):

* :func:`write_morph_glb` — vertex animation as **morph targets**. The base mesh is frame 0;
  frame k >= 1 is morph target k-1 (POSITION deltas, optionally NORMAL deltas); one
  animation drives the mesh ``weights`` with one-hot LINEAR keys at ``t_k = k / fps`` and a
  closing key at ``t = T`` whose weights are all zero (= frame 0), so the loop is seamless.
  Works for any deforming mesh (fish, cloth). Size is about ``F * V * 24`` bytes.
* :func:`write_skinned_glb` — a **skin** (joint hierarchy + linear-blend weights) with one
  rotation track per joint and a root translation track, again with the closing key at
  ``T`` equal to frame 0. Far smaller than morph targets for walking humans.

:func:`read_glb_animation` evaluates a file the way an outside tool does: at every key time
it applies the morph weights to the base mesh, then the skin (or the node transforms).
:func:`validate` runs ``tools/gltf_validate.mjs`` (node + npm ``gltf-validator``).

The JSON is written by hand (no pygltflib on the write path: it is only used to read), all
binary data is little-endian in one GLB BIN chunk, every bufferView is 4-byte aligned, and
every file is written atomically through :func:`pdeanim._fileio.atomic_output`.
"""

from __future__ import annotations

import base64
import json
import math
import shutil
import struct
import subprocess
from pathlib import Path

import numpy as np

from .._fileio import atomic_output
from ..errors import PdeanimError

__all__ = [
    "write_morph_glb",
    "write_skinned_glb",
    "write_skeleton_glb",
    "read_glb_animation",
    "load_glb_animation",
    "vertex_normals",
    "validate",
    "validator_available",
]

# glTF enums
_FLOAT, _UINT, _USHORT, _UBYTE = 5126, 5125, 5123, 5121
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963
_TRIANGLES = 4
_NCOMP = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}
_DTYPE = {_FLOAT: "<f4", _UINT: "<u4", _USHORT: "<u2", _UBYTE: "u1", 5122: "<i2", 5120: "i1"}

_GLB_MAGIC = b"glTF"
_CHUNK_JSON = 0x4E4F534A
_CHUNK_BIN = 0x004E4942

_ROOT = Path(__file__).resolve().parents[3]  # repository root (src/pdeanim/io/gltf.py)
_VALIDATE_SCRIPT = _ROOT / "tools" / "gltf_validate.mjs"


# --------------------------------------------------------------------------- helpers

def _generator() -> str:
    from .. import __version__

    return f"pdeanim {__version__}"


def _json_safe(obj):
    """Plain-JSON copy of ``obj``: numpy -> lists/scalars, non-finite floats -> None."""
    if isinstance(obj, dict):
        return {str(k): _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_safe(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _json_safe(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if obj is None or isinstance(obj, (bool, int, float, str)):
        return obj
    return str(obj)  # Paths, enums...: keep something readable rather than failing the export


class _Bin:
    """Accumulates the BIN chunk, its bufferViews and accessors."""

    def __init__(self):
        self.parts: list[bytes] = []
        self.length = 0
        self.buffer_views: list[dict] = []
        self.accessors: list[dict] = []

    def add(self, array, gltf_type: str, component: int, target: int | None = None,
            bounds: bool = False) -> int:
        """Append ``array`` as its own bufferView + accessor; return the accessor index.

        ``bounds`` writes ``min``/``max`` computed from the exact stored values (the validator
        compares them bit for bit with the data).
        """
        arr = np.ascontiguousarray(array, dtype=_DTYPE[component])
        n = _NCOMP[gltf_type]
        flat = arr.reshape(-1, n)
        data = flat.tobytes()
        view = {"buffer": 0, "byteOffset": self.length, "byteLength": len(data)}
        if target is not None:
            view["target"] = target
        self.buffer_views.append(view)
        self.parts.append(data)
        self.length += len(data)
        pad = (-self.length) % 4
        if pad:
            self.parts.append(b"\0" * pad)
            self.length += pad
        acc = {"bufferView": len(self.buffer_views) - 1, "componentType": component,
               "count": int(flat.shape[0]), "type": gltf_type}
        if bounds:
            if component == _FLOAT:
                acc["min"] = [float(x) for x in flat.min(axis=0)]
                acc["max"] = [float(x) for x in flat.max(axis=0)]
            else:
                acc["min"] = [int(x) for x in flat.min(axis=0)]
                acc["max"] = [int(x) for x in flat.max(axis=0)]
        self.accessors.append(acc)
        return len(self.accessors) - 1

    def blob(self) -> bytes:
        return b"".join(self.parts)


def _glb_bytes(gltf: dict, blob: bytes) -> bytes:
    js = json.dumps(gltf, separators=(",", ":"), allow_nan=False).encode("utf-8")
    js += b" " * ((-len(js)) % 4)
    blob += b"\0" * ((-len(blob)) % 4)
    chunks = struct.pack("<II", len(js), _CHUNK_JSON) + js
    if blob:
        chunks += struct.pack("<II", len(blob), _CHUNK_BIN) + blob
    return struct.pack("<4sII", _GLB_MAGIC, 2, 12 + len(chunks)) + chunks


def _finish(path, gltf: dict, b: _Bin, force: bool) -> Path:
    """Attach buffers and write ``path`` (.glb binary, or .gltf with an embedded data URI)."""
    path = Path(path)
    blob = b.blob()
    gltf["bufferViews"] = b.buffer_views
    gltf["accessors"] = b.accessors
    if path.suffix.lower() == ".gltf":
        gltf["buffers"] = [{"byteLength": len(blob),
                            "uri": "data:application/octet-stream;base64," + base64.b64encode(blob).decode()}]
        data = json.dumps(gltf, separators=(",", ":"), allow_nan=False).encode("utf-8")
    else:
        gltf["buffers"] = [{"byteLength": len(blob)}]
        data = _glb_bytes(gltf, blob)
    with atomic_output(path, force) as f:
        f.write(data)
    return path


def vertex_normals(frames, faces) -> np.ndarray:
    """Area-weighted unit vertex normals.

    Parameters
    ----------
    frames : (F, V, 3) or (V, 3) float array
    faces : (nF, 3) int array, counter-clockwise seen from outside

    Returns
    -------
    (F, V, 3) or (V, 3) float64 unit normals. Vertices used by no face of non-zero area get
    +Y, so every normal is a unit vector (the validator rejects zero normals).
    """
    from scipy import sparse

    pts = np.asarray(frames, dtype=float)
    single = pts.ndim == 2
    if single:
        pts = pts[None]
    faces = np.asarray(faces, dtype=np.int64)
    nf, nv = len(faces), pts.shape[1]
    inc = sparse.csr_matrix((np.ones(3 * nf), (faces.ravel(), np.repeat(np.arange(nf), 3))),
                            shape=(nv, nf))
    vn = np.empty(pts.shape)
    for s in range(0, len(pts), 16):  # chunks of frames bound the (F, nF, 3) temporaries
        p = pts[s:s + 16]
        a, b, c = (p[:, faces[:, i]] for i in range(3))
        fn = np.cross(b - a, c - a)  # length = 2 x area: area weighting for free
        vn[s:s + 16] = (inc @ fn.transpose(1, 0, 2).reshape(nf, -1)).reshape(nv, -1, 3).transpose(1, 0, 2)
    norm = np.linalg.norm(vn, axis=-1, keepdims=True)
    bad = norm[..., 0] <= 1e-300
    vn = np.divide(vn, norm, out=np.zeros_like(vn), where=norm > 1e-300)
    vn[bad] = (0.0, 1.0, 0.0)
    return vn[0] if single else vn


def _check_faces(faces, n_vertices: int, where: str) -> np.ndarray:
    faces = np.asarray(faces)
    if faces.ndim != 2 or faces.shape[1] != 3 or len(faces) == 0:
        raise PdeanimError(f"{where}: faces must have shape (nF, 3) with nF >= 1, got {faces.shape}")
    if faces.min() < 0 or faces.max() >= n_vertices:
        raise PdeanimError(f"{where}: faces index vertices outside 0..{n_vertices - 1} "
                           f"(found {faces.min()}..{faces.max()})")
    return faces.astype(np.uint32)


def _key_times(n_frames: int, fps: float) -> np.ndarray:
    """(F+1,) float32 key times k/fps, k = 0..F (the last is the closing key at T)."""
    # strictly increasing in float32 for any F < 2**24 (consecutive keys differ by 1/F of T)
    return (np.arange(n_frames + 1) / float(fps)).astype(np.float32)


def _pdeanim_extras(fps, n_frames, metadata, spine, extras) -> dict:
    info = {
        "fps": float(fps),
        "frames": int(n_frames),
        "period": float(n_frames / fps),
        "units": _json_safe((metadata or {}).get("units", "model")),
        "metadata": _json_safe(metadata or {}),
    }
    if spine is not None:
        info["spine"] = np.round(np.asarray(spine, dtype=float), 6).tolist()
    out = {"pdeanim": info}
    if extras is not None and not isinstance(extras, dict):
        raise PdeanimError(f"extras must be a dict of JSON-able values, got {type(extras).__name__}")
    for key, value in (extras or {}).items():
        if key == "pdeanim":
            raise PdeanimError("extras: the key 'pdeanim' is reserved for the exporter's own metadata")
        out[str(key)] = _json_safe(value)
    return out


# --------------------------------------------------------------------------- morph targets

def write_morph_glb(path, animation, force: bool = False, normals: bool = True,
                    extras: dict | None = None) -> Path:
    """Write a looping vertex animation as a morph-target glTF binary.

    Parameters
    ----------
    path : str or Path
        Output ``.glb`` (a ``.gltf`` suffix writes the same asset as JSON with the buffer
        embedded as a base64 data URI).
    animation : pdeanim.animation.Animation
        F frames (F, V, 3) on [0, T), faces (nF, 3), fps; optional spine (F, S, 3).
    force : bool
        Overwrite an existing file.
    normals : bool
        Write area-weighted vertex normals for the base and NORMAL deltas for every target
        (adds 12 bytes per vertex per frame; without them viewers compute flat/smooth
        normals of the base mesh only).
    extras : dict, optional
        JSON-able entries added to ``scenes[0].extras`` beside ``"pdeanim"``.

    Returns
    -------
    Path of the file written.

    Notes
    -----
    Layout: node 0 holds mesh 0 (no transform: vertex coordinates are the model's, Y up);
    primitive attributes POSITION (float32, min/max) and NORMAL, uint32 indices; target
    k-1 = frame k - frame 0 (float32 deltas, min/max on every target accessor);
    ``meshes[0].extras.targetNames = ["frame_0001", ...]``. ``animations[0]`` (named after
    the animation) has one sampler, input = F+1 key times ``k / fps`` (k = 0..F, min/max),
    output = (F+1) x (F-1) one-hot weights, LINEAR. Between keys k and k+1 the weights
    cross-fade target k-1 into target k, i.e. the positions interpolate linearly.
    ``scenes[0].extras.pdeanim`` = {fps, frames, period, units, metadata, spine?}.
    A one-frame animation is written as a static mesh (no targets, no animation).
    """
    anim = animation
    where = str(path)
    F, V = anim.frames.shape[:2]
    faces = _check_faces(anim.faces, V, where)
    frames32 = anim.frames.astype(np.float32)
    base = frames32[0]

    b = _Bin()
    attributes = {"POSITION": b.add(base, "VEC3", _FLOAT, _ARRAY_BUFFER, bounds=True)}
    if normals:
        nrm = vertex_normals(anim.frames, faces).astype(np.float32)
        attributes["NORMAL"] = b.add(nrm[0], "VEC3", _FLOAT, _ARRAY_BUFFER, bounds=True)
    primitive = {"attributes": attributes,
                 "indices": b.add(faces.ravel(), "SCALAR", _UINT, _ELEMENT_ARRAY_BUFFER, bounds=True),
                 "mode": _TRIANGLES}

    targets = []
    for k in range(1, F):
        tgt = {"POSITION": b.add(frames32[k] - base, "VEC3", _FLOAT, _ARRAY_BUFFER, bounds=True)}
        if normals:
            tgt["NORMAL"] = b.add(nrm[k] - nrm[0], "VEC3", _FLOAT, _ARRAY_BUFFER, bounds=True)
        targets.append(tgt)
    mesh = {"name": anim.name, "primitives": [primitive]}
    if targets:
        primitive["targets"] = targets
        mesh["extras"] = {"targetNames": [f"frame_{k:04d}" for k in range(1, F)]}

    gltf = {
        "asset": {"version": "2.0", "generator": _generator()},
        "scene": 0,
        "scenes": [{"name": anim.name, "nodes": [0],
                    "extras": _pdeanim_extras(anim.fps, F, anim.metadata, anim.spine, extras)}],
        "nodes": [{"name": anim.name, "mesh": 0}],
        "meshes": [mesh],
    }
    if targets:
        times = _key_times(F, anim.fps)
        weights = np.zeros((F + 1, F - 1), dtype=np.float32)
        weights[np.arange(1, F), np.arange(F - 1)] = 1.0  # key F (closing) stays all zero = frame 0
        sampler = {"input": b.add(times, "SCALAR", _FLOAT, bounds=True),
                   "output": b.add(weights.ravel(), "SCALAR", _FLOAT),
                   "interpolation": "LINEAR"}
        gltf["animations"] = [{"name": anim.name, "samplers": [sampler],
                               "channels": [{"sampler": 0, "target": {"node": 0, "path": "weights"}}]}]
    return _finish(path, gltf, b, force)


# --------------------------------------------------------------------------- skin

def _quat_normalise(q, what: str) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(~np.isfinite(q)) or np.any(n < 1e-8):
        idx = np.argwhere((n[..., 0] < 1e-8) | ~np.all(np.isfinite(q), axis=-1))[0]
        raise PdeanimError(f"{what}: quaternion at index {tuple(int(i) for i in idx)} is zero or not finite; "
                           "rotations are unit quaternions (x, y, z, w)")
    return q / n


def _quat_to_matrix(q) -> np.ndarray:
    """(..., 4) unit quaternions (x, y, z, w) -> (..., 3, 3) rotation matrices."""
    x, y, z, w = np.moveaxis(np.asarray(q, dtype=float), -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def _trs_matrix(t=None, r=None, s=None) -> np.ndarray:
    m = np.eye(4)
    rs = np.eye(3)
    if r is not None:
        rs = _quat_to_matrix(r)
    if s is not None:
        rs = rs * np.asarray(s, dtype=float)[None, :]
    m[:3, :3] = rs
    if t is not None:
        m[:3, 3] = t
    return m


def _check_parents(parents, n_joints: int) -> np.ndarray:
    parents = np.asarray(parents)
    if parents.shape != (n_joints,):
        raise PdeanimError(f"joint_parents must have shape ({n_joints},), got {parents.shape}")
    parents = parents.astype(np.int64)
    if parents[0] != -1:
        raise PdeanimError(f"joint_parents[0] must be -1 (joint 0 is the root), got {parents[0]}")
    for j in range(1, n_joints):
        if not 0 <= parents[j] < j:
            raise PdeanimError(f"joint_parents[{j}] = {parents[j]}: every joint after the root needs a parent "
                               f"listed before it (0..{j - 1}); a skin has exactly one root")
    return parents


def write_skinned_glb(path, vertices, faces, joint_names, joint_parents, rest_translations,
                      rest_rotations, skin_joints, skin_weights, rotations, root_translations,
                      fps: float, force: bool = False, extras: dict | None = None,
                      name: str = "cycle", normals: bool = True, metadata: dict | None = None,
                      spine=None) -> Path:
    """Write a looping skinned (linear-blend) animation as a glTF binary.

    Parameters
    ----------
    path : str or Path
        Output ``.glb`` (``.gltf`` embeds the buffer as a data URI).
    vertices : (V, 3) float
        The mesh in its bind (rest) pose, metres, Y up, facing +Z.
    faces : (nF, 3) int
    joint_names : sequence of J str
    joint_parents : (J,) int
        Parent of each joint; joint 0 is the single root (-1) and every parent comes before
        its children (BVH order).
    rest_translations : (J, 3) float
        Local translation of each joint relative to its parent in the rest pose.
    rest_rotations : (J, 4) float
        Local rest rotation, unit quaternions (x, y, z, w) — glTF's order.
    skin_joints : (V, 4) int
        Up to four joint indices per vertex (stored as uint16).
    skin_weights : (V, 4) float
        Their weights, >= 0; normalised here to sum to 1. A slot with weight 0 gets joint 0
        (the validator warns about non-zero joints with zero weight).
    rotations : (F, J, 4) float
        Local rotation of every joint at frame k (x, y, z, w), replacing the rest rotation.
    root_translations : (F, 3) float
        Local translation of the root joint at frame k (absolute, replacing
        ``rest_translations[0]``).
    fps : float
    force : bool
        Overwrite an existing file.
    extras : dict, optional
        Added to ``scenes[0].extras`` beside ``"pdeanim"``.
    name : str
        Name of the mesh, skin and animation clip.
    normals : bool
        Write rest-pose vertex normals (skinned by the viewer).
    metadata : dict, optional
        Stored in ``scenes[0].extras.pdeanim.metadata``.
    spine : (F, S, 3) float, optional
        Stored in ``scenes[0].extras.pdeanim.spine``.

    Returns
    -------
    Path of the file written.

    Notes
    -----
    Node 0 holds the skinned mesh (a root node with no transform, as the validator wants);
    nodes 1..J are the joints (node j+1 = joint j) with their rest TRS; ``skins[0].joints``
    lists them in order, ``skeleton`` = the root joint, ``inverseBindMatrices`` = inverse of
    each joint's global rest matrix, stored column-major as glTF requires. ``animations[0]``
    has one LINEAR rotation channel per joint and a translation channel for the root, with
    keys at ``k / fps`` for k = 0..F; key F is the closing key and equals frame 0. Quaternion
    signs are made continuous from key to key (q and -q are the same rotation), so the
    closing key may be ``-q0``: players that lerp components (Blender) never swing the long
    way round.
    """
    where = str(path)
    verts = np.asarray(vertices, dtype=float)
    if verts.ndim != 2 or verts.shape[1] != 3 or not np.all(np.isfinite(verts)):
        raise PdeanimError(f"{where}: vertices must be a finite (V, 3) array, got shape {verts.shape}")
    V = len(verts)
    faces = _check_faces(faces, V, where)
    names = [str(n) for n in joint_names]
    J = len(names)
    if J < 1:
        raise PdeanimError(f"{where}: a skin needs at least one joint")
    if J > 65535:
        raise PdeanimError(f"{where}: {J} joints do not fit in uint16 joint indices (max 65535)")
    parents = _check_parents(joint_parents, J)
    rest_t = np.asarray(rest_translations, dtype=float)
    if rest_t.shape != (J, 3):
        raise PdeanimError(f"{where}: rest_translations must have shape ({J}, 3), got {rest_t.shape}")
    rest_r = np.asarray(rest_rotations, dtype=float)
    if rest_r.shape != (J, 4):
        raise PdeanimError(f"{where}: rest_rotations must have shape ({J}, 4) (x, y, z, w), got {rest_r.shape}")
    rest_r = _quat_normalise(rest_r, f"{where}: rest_rotations")
    rot = np.asarray(rotations, dtype=float)
    if rot.ndim != 3 or rot.shape[1:] != (J, 4) or rot.shape[0] < 1:
        raise PdeanimError(f"{where}: rotations must have shape (F, {J}, 4), got {rot.shape}")
    F = rot.shape[0]
    rot = _quat_normalise(rot, f"{where}: rotations")
    root_t = np.asarray(root_translations, dtype=float)
    if root_t.shape != (F, 3) or not np.all(np.isfinite(root_t)):
        raise PdeanimError(f"{where}: root_translations must be a finite ({F}, 3) array (one per frame of "
                           f"rotations), got shape {root_t.shape}")
    sj = np.asarray(skin_joints)
    sw = np.asarray(skin_weights, dtype=float)
    if sj.shape != (V, 4) or sw.shape != (V, 4):
        raise PdeanimError(f"{where}: skin_joints and skin_weights must both have shape ({V}, 4), "
                           f"got {sj.shape} and {sw.shape}")
    if sj.min() < 0 or sj.max() >= J:
        raise PdeanimError(f"{where}: skin_joints must index joints 0..{J - 1}, found {sj.min()}..{sj.max()}")
    if np.any(~np.isfinite(sw)) or np.any(sw < 0):
        raise PdeanimError(f"{where}: skin_weights must be finite and >= 0")
    total = sw.sum(axis=1)
    if np.any(total <= 0):
        raise PdeanimError(f"{where}: vertex {int(np.argmax(total <= 0))} has all skin weights zero; "
                           "every vertex needs at least one joint with a positive weight")
    sw = sw / total[:, None]
    sw32 = sw.astype(np.float32)
    # float32 rounding can leave the sum a few ulps off 1: put the residue on the largest weight
    big = np.argmax(sw32, axis=1)
    sw32[np.arange(V), big] += (1.0 - sw32.astype(np.float64).sum(axis=1)).astype(np.float32)
    sj = np.where(sw32 > 0, sj, 0).astype(np.uint16)
    used = np.sort(np.where(sw32 > 0, sj.astype(np.int64), -1 - np.arange(4)), axis=1)
    dup = np.any(used[:, 1:] == used[:, :-1], axis=1)
    if np.any(dup):
        raise PdeanimError(f"{where}: vertex {int(np.argmax(dup))} lists the same joint twice with non-zero "
                           "weights in skin_joints; merge the weights into one slot")

    # global rest matrices -> inverse bind matrices
    glob = np.empty((J, 4, 4))
    for j in range(J):
        local = _trs_matrix(rest_t[j], rest_r[j])
        glob[j] = local if parents[j] < 0 else glob[parents[j]] @ local
    ibm = np.zeros((J, 4, 4))
    rt = np.transpose(glob[:, :3, :3], (0, 2, 1))
    ibm[:, :3, :3] = rt
    ibm[:, :3, 3] = -np.einsum("jab,jb->ja", rt, glob[:, :3, 3])
    ibm[:, 3, 3] = 1.0
    ibm_colmajor = np.transpose(ibm, (0, 2, 1)).astype(np.float32)  # column-major storage

    # continuous quaternion signs along time, closing key = frame 0 on the continued sign
    keys = np.concatenate([rot, rot[:1]], axis=0)
    for k in range(1, F + 1):
        flip = np.sum(keys[k] * keys[k - 1], axis=-1) < 0
        keys[k, flip] *= -1
    tkeys = np.concatenate([root_t, root_t[:1]], axis=0)

    b = _Bin()
    attributes = {"POSITION": b.add(verts, "VEC3", _FLOAT, _ARRAY_BUFFER, bounds=True)}
    if normals:
        attributes["NORMAL"] = b.add(vertex_normals(verts, faces), "VEC3", _FLOAT, _ARRAY_BUFFER, bounds=True)
    attributes["JOINTS_0"] = b.add(sj, "VEC4", _USHORT, _ARRAY_BUFFER)
    attributes["WEIGHTS_0"] = b.add(sw32, "VEC4", _FLOAT, _ARRAY_BUFFER)
    primitive = {"attributes": attributes,
                 "indices": b.add(faces.ravel(), "SCALAR", _UINT, _ELEMENT_ARRAY_BUFFER, bounds=True),
                 "mode": _TRIANGLES}
    ibm_acc = b.add(ibm_colmajor.reshape(J, 16), "MAT4", _FLOAT)

    nodes = [{"name": name, "mesh": 0, "skin": 0}]
    for j in range(J):
        node = {"name": names[j]}
        if np.any(rest_r[j, :3] != 0) or rest_r[j, 3] != 1:
            node["rotation"] = [float(x) for x in rest_r[j]]
        if np.any(rest_t[j] != 0):
            node["translation"] = [float(x) for x in rest_t[j]]
        kids = [int(c) + 1 for c in np.flatnonzero(parents == j)]
        if kids:
            node["children"] = kids
        nodes.append(node)

    samplers, channels = [], []
    times = b.add(_key_times(F, fps), "SCALAR", _FLOAT, bounds=True)
    for j in range(J):
        out = b.add(keys[:, j].astype(np.float32), "VEC4", _FLOAT)
        channels.append({"sampler": len(samplers), "target": {"node": j + 1, "path": "rotation"}})
        samplers.append({"input": times, "output": out, "interpolation": "LINEAR"})
    out = b.add(tkeys.astype(np.float32), "VEC3", _FLOAT)
    channels.append({"sampler": len(samplers), "target": {"node": 1, "path": "translation"}})
    samplers.append({"input": times, "output": out, "interpolation": "LINEAR"})

    gltf = {
        "asset": {"version": "2.0", "generator": _generator()},
        "scene": 0,
        "scenes": [{"name": name, "nodes": [0, 1],
                    "extras": _pdeanim_extras(fps, F, metadata, spine, extras)}],
        "nodes": nodes,
        "meshes": [{"name": name, "primitives": [primitive]}],
        "skins": [{"name": name, "joints": list(range(1, J + 1)), "skeleton": 1,
                   "inverseBindMatrices": ibm_acc}],
        "animations": [{"name": name, "samplers": samplers, "channels": channels}],
    }
    return _finish(path, gltf, b, force)


def write_skeleton_glb(path, skeleton, vertices, faces, skin_joints, skin_weights, rotations,
                       root_translation=None, fps: float = 24.0, force: bool = False,
                       extras: dict | None = None, name: str = "cycle", normals: bool = True,
                       metadata: dict | None = None, spine=None) -> Path:
    """:func:`write_skinned_glb` for a :class:`pdeanim.motion.skeleton.Skeleton`-like rig.

    Takes the motion module's conventions and converts them to glTF's.

    Parameters
    ----------
    skeleton : object with ``names`` (J), ``parents`` (J,) and ``offsets`` (J, 3)
        The rest pose is "every local rotation = identity", joints at their offsets.
    vertices, faces, skin_joints, skin_weights
        As for :func:`write_skinned_glb` (vertices in the skeleton's rest pose).
    rotations : (F, J, 3, 3) matrices or (F, J, 4) quaternions **(w, x, y, z)**
        Local joint rotations per frame (the Skeleton's order, not glTF's).
    root_translation : (F, 3), optional
        **Added** to the root's rest offset, as in ``Skeleton.fk``. Default zero.
    fps, force, extras, name, normals, metadata, spine
        As for :func:`write_skinned_glb`.
    """
    from scipy.spatial.transform import Rotation

    names = list(skeleton.names)
    J = len(names)
    offsets = np.asarray(skeleton.offsets, dtype=float)
    rot = np.asarray(rotations, dtype=float)
    if rot.ndim == 4 and rot.shape[1:] == (J, 3, 3):
        F = rot.shape[0]
        q = Rotation.from_matrix(rot.reshape(-1, 3, 3)).as_quat().reshape(F, J, 4)  # x, y, z, w
    elif rot.ndim == 3 and rot.shape[1:] == (J, 4):
        F = rot.shape[0]
        q = rot[..., [1, 2, 3, 0]]  # (w, x, y, z) -> glTF (x, y, z, w)
    else:
        raise PdeanimError(f"{path}: rotations must have shape (F, {J}, 3, 3) or (F, {J}, 4) (w, x, y, z), "
                           f"got {rot.shape}")
    root = np.zeros((F, 3)) if root_translation is None else np.asarray(root_translation, dtype=float)
    if root.shape != (F, 3):
        raise PdeanimError(f"{path}: root_translation must have shape ({F}, 3), got {root.shape}")
    rest_r = np.tile([0.0, 0.0, 0.0, 1.0], (J, 1))
    return write_skinned_glb(path, vertices, faces, names, skeleton.parents, offsets, rest_r, skin_joints,
                             skin_weights, q, offsets[0] + root, fps, force=force, extras=extras, name=name,
                             normals=normals, metadata=metadata, spine=spine)


# --------------------------------------------------------------------------- reader

def _load_gltf(path):
    import pygltflib

    path = Path(path)
    if not path.is_file():
        raise PdeanimError(f"{path}: no such file")
    try:
        gltf = pygltflib.GLTF2().load(str(path))
    except Exception as exc:  # pygltflib raises assorted errors on junk input
        raise PdeanimError(f"{path}: not a readable glTF/GLB file ({exc})") from None
    if gltf is None:
        raise PdeanimError(f"{path}: not a readable glTF/GLB file")
    buffers = []
    for i, buf in enumerate(gltf.buffers):
        if buf.uri is None:
            blob = gltf.binary_blob()
            if blob is None:
                raise PdeanimError(f"{path}: buffers[{i}] has no uri and the file has no BIN chunk")
            buffers.append(bytes(blob))
        elif buf.uri.startswith("data:"):
            buffers.append(base64.b64decode(buf.uri.split(",", 1)[1]))
        else:
            from urllib.parse import unquote

            ext = path.parent / unquote(buf.uri)
            if not ext.is_file():
                raise PdeanimError(f"{path}: buffers[{i}].uri = {buf.uri!r} does not exist beside the file")
            buffers.append(ext.read_bytes())
    return gltf, buffers


def _read_accessor(gltf, buffers, index: int, path) -> np.ndarray:
    """Accessor ``index`` as a float64 (or int64) array of shape (count, ncomp)."""
    acc = gltf.accessors[index]
    n = _NCOMP[acc.type]
    dtype = np.dtype(_DTYPE[acc.componentType])
    if acc.bufferView is None:
        out = np.zeros((acc.count, n), dtype=dtype)
    else:
        view = gltf.bufferViews[acc.bufferView]
        data = buffers[view.buffer]
        start = (view.byteOffset or 0) + (acc.byteOffset or 0)
        elem = dtype.itemsize * n
        stride = view.byteStride or elem
        if stride == elem:
            out = np.frombuffer(data, dtype=dtype, count=acc.count * n, offset=start).reshape(acc.count, n)
        else:
            raw = np.frombuffer(data, dtype=np.uint8, count=stride * (acc.count - 1) + elem, offset=start)
            idx = (np.arange(acc.count)[:, None] * stride + np.arange(elem)[None, :])
            out = raw[idx].copy().view(dtype).reshape(acc.count, n)
        out = out.copy()
    if acc.sparse is not None and acc.sparse.count:
        sp = acc.sparse
        iv = gltf.bufferViews[sp.indices.bufferView]
        idx = np.frombuffer(buffers[iv.buffer], dtype=_DTYPE[sp.indices.componentType], count=sp.count,
                            offset=(iv.byteOffset or 0) + (sp.indices.byteOffset or 0))
        vv = gltf.bufferViews[sp.values.bufferView]
        vals = np.frombuffer(buffers[vv.buffer], dtype=dtype, count=sp.count * n,
                             offset=(vv.byteOffset or 0) + (sp.values.byteOffset or 0)).reshape(sp.count, n)
        out[idx.astype(np.int64)] = vals
    if acc.normalized and acc.componentType != _FLOAT:
        info = np.iinfo(dtype)
        return np.maximum(out.astype(float) / info.max, -1.0)
    return out.astype(np.int64) if acc.componentType != _FLOAT else out.astype(float)


def _sample(times, values, interp: str, t: np.ndarray, is_rotation: bool) -> np.ndarray:
    """Evaluate one sampler at times ``t``; values (K, n) (CUBICSPLINE: (3K, n))."""
    times = np.asarray(times, dtype=float).ravel()
    if interp == "CUBICSPLINE":
        values = values.reshape(len(times), 3, -1)[:, 1]  # in-tangent, value, out-tangent
    values = values.reshape(len(times), -1)
    i = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 1)
    exact = np.isclose(t, times[i], rtol=0, atol=1e-7)
    j = np.minimum(i + 1, len(times) - 1)
    span = times[j] - times[i]
    a = np.where(span > 0, (t - times[i]) / np.where(span > 0, span, 1), 0.0)
    a = np.clip(a, 0.0, 1.0)
    if interp == "STEP":
        return values[i]
    if interp == "CUBICSPLINE" and not np.all(exact | (t >= times[-1]) | (t <= times[0])):
        raise PdeanimError("CUBICSPLINE animation samplers are only read at their own key times")
    v0, v1 = values[i], values[j]
    if not is_rotation:
        return v0 + a[:, None] * (v1 - v0)
    dot = np.sum(v0 * v1, axis=1)
    v1 = np.where(dot[:, None] < 0, -v1, v1)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1, 1))
    s = np.sin(theta)
    small = s < 1e-8
    w0 = np.where(small, 1 - a, np.sin((1 - a) * theta) / np.where(small, 1, s))
    w1 = np.where(small, a, np.sin(a * theta) / np.where(small, 1, s))
    q = w0[:, None] * v0 + w1[:, None] * v1
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _node_local(node) -> tuple[np.ndarray | None, tuple]:
    if node.matrix is not None and len(node.matrix) == 16:
        return np.asarray(node.matrix, dtype=float).reshape(4, 4).T, (None, None, None)
    t = np.asarray(node.translation if node.translation is not None else [0, 0, 0], dtype=float)
    r = np.asarray(node.rotation if node.rotation is not None else [0, 0, 0, 1], dtype=float)
    s = np.asarray(node.scale if node.scale is not None else [1, 1, 1], dtype=float)
    return None, (t, r, s)


def read_glb_animation(path, animation: int = 0):
    """Evaluate an animated glTF at every key time, the way an outside tool sees it.

    Parameters
    ----------
    path : str or Path
        A ``.glb`` or ``.gltf`` file (external ``.bin`` buffers are read beside it).
    animation : int
        Which animation to evaluate.

    Returns
    -------
    frames : (K, V, 3) float64
        World-space vertex positions of the first mesh primitive at every key time: morph
        weights applied to the base mesh, then the skin (linear blend over the node
        hierarchy) if the mesh is skinned, otherwise the mesh node's global transform.
        For pdeanim files K = F + 1 and the last frame is the closing key at T.
    faces : (nF, 3) int64
    times : (K,) float64
        The sorted union of every channel's key times.

    Notes
    -----
    Only triangle primitives (mode 4) are read; with several primitives only the first.
    LINEAR and STEP samplers are evaluated anywhere, CUBICSPLINE only at its own keys.
    """
    path = Path(path)
    gltf, buffers = _load_gltf(path)
    read = lambda i: _read_accessor(gltf, buffers, i, path)  # noqa: E731

    mesh_nodes = [i for i, n in enumerate(gltf.nodes) if n.mesh is not None]
    if not mesh_nodes:
        raise PdeanimError(f"{path}: no node holds a mesh")
    node_index = mesh_nodes[0]
    node = gltf.nodes[node_index]
    prim = gltf.meshes[node.mesh].primitives[0]
    if prim.mode not in (None, _TRIANGLES):
        raise PdeanimError(f"{path}: meshes[{node.mesh}].primitives[0] has mode {prim.mode}; only triangles (4)")
    base = read(prim.attributes.POSITION)
    V = len(base)
    faces = (read(prim.indices).reshape(-1, 3) if prim.indices is not None
             else np.arange(V, dtype=np.int64).reshape(-1, 3))
    targets = [read(t["POSITION"]) if "POSITION" in t else np.zeros_like(base) for t in (prim.targets or [])]
    default_w = np.asarray(gltf.meshes[node.mesh].weights or [0.0] * len(targets), dtype=float)
    if getattr(node, "weights", None):  # pygltflib drops node.weights; kept for other loaders
        default_w = np.asarray(node.weights, dtype=float)

    if not gltf.animations:
        raise PdeanimError(f"{path}: has no animations")
    if not 0 <= animation < len(gltf.animations):
        raise PdeanimError(f"{path}: animation {animation} does not exist (the file has {len(gltf.animations)})")
    anim = gltf.animations[animation]
    chans = []
    for ch in anim.channels:
        smp = anim.samplers[ch.sampler]
        chans.append((ch.target.node, ch.target.path, read(smp.input).ravel(), read(smp.output),
                      smp.interpolation or "LINEAR"))
    if not chans:
        raise PdeanimError(f"{path}: animation {animation} has no channels")
    times = np.unique(np.concatenate([c[2] for c in chans]))

    # per node, per key time: local transform
    n_nodes = len(gltf.nodes)
    K = len(times)
    local = np.empty((K, n_nodes, 4, 4))
    weights = np.tile(default_w, (K, 1))
    trs = {}
    for i, n in enumerate(gltf.nodes):
        m, (t, r, s) = _node_local(n)
        if m is not None:
            local[:, i] = m
        else:
            trs[i] = [np.tile(t, (K, 1)), np.tile(r, (K, 1)), np.tile(s, (K, 1))]
    for target_node, tpath, tin, tout, interp in chans:
        if tpath == "weights":
            if target_node == node_index and len(targets):
                weights = _sample(tin, tout.reshape(-1, len(targets)) if interp != "CUBICSPLINE"
                                  else tout.reshape(-1, len(targets)), interp, times, False)
            continue
        if target_node not in trs:
            continue  # matrix nodes cannot be animated (validator error); ignore
        slot = {"translation": 0, "rotation": 1, "scale": 2}.get(tpath)
        if slot is not None:
            trs[target_node][slot] = _sample(tin, tout, interp, times, tpath == "rotation")
    for i, (t, r, s) in trs.items():
        m = np.zeros((K, 4, 4))
        m[:, :3, :3] = _quat_to_matrix(r / np.linalg.norm(r, axis=1, keepdims=True)) * s[:, None, :]
        m[:, :3, 3] = t
        m[:, 3, 3] = 1
        local[:, i] = m

    parent = np.full(n_nodes, -1)
    for i, n in enumerate(gltf.nodes):
        for c in n.children or []:
            parent[c] = i
    world = np.empty_like(local)
    done = np.zeros(n_nodes, bool)

    def resolve(i):
        if done[i]:
            return
        if parent[i] >= 0:
            resolve(parent[i])
            world[:, i] = world[:, parent[i]] @ local[:, i]
        else:
            world[:, i] = local[:, i]
        done[i] = True

    for i in range(n_nodes):
        resolve(i)

    pos = base[None] + (np.einsum("kt,tvc->kvc", weights, np.stack(targets)) if targets else 0.0)
    pos = np.broadcast_to(pos, (K, V, 3))
    hom = np.concatenate([pos, np.ones((K, V, 1))], axis=2)
    if node.skin is not None:
        skin = gltf.skins[node.skin]
        joints_nodes = np.asarray(skin.joints)
        ibm = (read(skin.inverseBindMatrices).reshape(-1, 4, 4).transpose(0, 2, 1)
               if skin.inverseBindMatrices is not None else np.tile(np.eye(4), (len(joints_nodes), 1, 1)))
        jm = world[:, joints_nodes] @ ibm[None]  # (K, J, 4, 4)
        out = np.zeros((K, V, 3))
        sets = sorted(k for k, v in vars(prim.attributes).items() if k.startswith("JOINTS_") and v is not None)
        for name in sets:
            sj = read(getattr(prim.attributes, name)).astype(np.int64)
            sw = read(getattr(prim.attributes, "WEIGHTS_" + name.split("_")[1]))
            for c in range(sj.shape[1]):
                m = jm[:, sj[:, c]]  # (K, V, 4, 4)
                out += sw[None, :, c, None] * np.einsum("kvab,kvb->kva", m[..., :3, :], hom)
        frames = out
    else:
        frames = np.einsum("kab,kvb->kva", world[:, node_index, :3, :], hom)
    return frames, faces, times


def load_glb_animation(path, animation: int = 0):
    """Read a looping glTF animation back as an :class:`~pdeanim.animation.Animation`.

    The frames are those of :func:`read_glb_animation` without the closing key (when the
    last key repeats the first, as pdeanim files do). ``fps``, ``metadata`` and ``spine``
    come from ``scenes[0].extras.pdeanim`` when present; otherwise fps = 1 / (first key
    interval). Keys must be evenly spaced (an Animation is sampled uniformly).

    Returns
    -------
    pdeanim.animation.Animation
    """
    from ..animation import Animation

    frames, faces, times = read_glb_animation(path, animation)
    gltf, _ = _load_gltf(path)
    extras = (gltf.scenes[gltf.scene or 0].extras if gltf.scenes else None) or {}
    info = extras.get("pdeanim", {}) if isinstance(extras, dict) else {}
    if len(times) >= 2:
        steps = np.diff(times)
        if np.ptp(steps) > 1e-4 * steps.mean():
            raise PdeanimError(f"{path}: key times are not evenly spaced ({steps.min():.6g}..{steps.max():.6g} s); "
                               "resample it at a fixed frame rate first")
        scale = max(np.abs(frames).max(), 1e-12)
        if np.abs(frames[-1] - frames[0]).max() <= 1e-5 * scale:
            frames = frames[:-1]  # the closing key at T
    fps = float(info.get("fps") or (1.0 / np.diff(times)[0] if len(times) >= 2 else 24.0))
    spine = info.get("spine")
    spine = np.asarray(spine, dtype=float) if spine is not None else None
    if spine is not None and (spine.ndim != 3 or len(spine) != len(frames)):
        spine = None
    name = gltf.animations[animation].name or Path(path).stem
    return Animation(frames, faces, fps, spine, dict(info.get("metadata") or {}), name)


# --------------------------------------------------------------------------- validator

def validator_available() -> str | None:
    """Why the Khronos validator cannot run here, or None when it can."""
    if shutil.which("node") is None:
        return "node is not installed (needed for the Khronos glTF validator)"
    if not _VALIDATE_SCRIPT.is_file():
        return f"{_VALIDATE_SCRIPT} is missing"
    if not (_ROOT / "node_modules" / "gltf-validator" / "package.json").is_file():
        return "node_modules/gltf-validator is missing: run `npm install` (or `make node`) in the repository root"
    return None


def validate(path, timeout: float = 300.0) -> dict | None:
    """Validate a .glb/.gltf with the Khronos glTF validator.

    Returns
    -------
    dict or None
        ``{"uri", "validator", "errors", "warnings", "infos", "hints", "messages": [{"code",
        "severity", "pointer", "message"}]}``, or None when node or the npm package
        ``gltf-validator`` is not available (see :func:`validator_available`).
    """
    if validator_available() is not None:
        return None
    path = Path(path)
    if not path.is_file():
        raise PdeanimError(f"{path}: no such file")
    proc = subprocess.run(["node", str(_VALIDATE_SCRIPT), str(path), "--json"],
                          capture_output=True, text=True, timeout=timeout)
    if proc.returncode not in (0, 1) or not proc.stdout.strip():
        raise RuntimeError(f"gltf_validate.mjs failed (exit {proc.returncode}): {proc.stderr.strip()}")
    return json.loads(proc.stdout.strip().splitlines()[-1])
