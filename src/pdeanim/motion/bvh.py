"""BVH motion capture: parsing, forward kinematics and retargeting onto our skeleton.

Format (Biovision hierarchy): a ``HIERARCHY`` section of nested ``ROOT`` /
``JOINT`` blocks with an ``OFFSET`` and a ``CHANNELS`` list each (``End Site``
blocks have an offset only), then ``MOTION`` with ``Frames:``, ``Frame Time:``
and one line of channel values per frame. Facts that bite (human-motion.md §3.1):

* the channel order is **per joint**, and the rotations are *intrinsic* in the
  listed order: ``Zrotation Yrotation Xrotation`` means ``R = Rz @ Ry @ Rx``
  (column vectors), angles in degrees;
* CMU files are in units of ``(1 / 0.45) * 2.54 cm = 0.056444 m``
  (:data:`CMU_UNIT`, the default ``scale``), Y up, facing +Z;
* CMU/cgspeed conversions put a T-pose in frame 0 (``drop_tpose="auto"``
  detects and drops it).

Position channels are *added* to the joint's OFFSET (CMU roots have a zero
offset, so this is the usual reading).

Retargeting (:func:`retarget`) copies *global* joint orientations across,
corrected by a constant per-joint rotation computed from the two rest poses:
for our joint ``j`` mapped to their joint ``k``, ``A_j`` rotates our rest bone
frame (towards the first mapped child, twist from the vector between the
other two mapped children where there are three, e.g. the hips) onto theirs,
and ``G_ours[j](t) = G_theirs[k](t) @ A_j``. The feet and toes are the exception
(``rest_equivalent``): both rest poses stand flat-footed, so ``A = I`` there. Our bone directions then follow
the source bone directions, whatever the two rest poses are (CMU's T-pose with
splayed legs against our arms-down rest pose). Joints without a mapped child
inherit their parent's correction. The root path is scaled by the ratio of the
leg lengths.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import PdeanimError
from .skeleton import CMU_NAMES, SOLE_JOINTS, Skeleton, human_skeleton, rotation_between, rotation_x, \
    rotation_y, rotation_z

__all__ = ["CMU_UNIT", "BVH", "Motion", "parse_bvh", "load_bvh", "load_mapping", "retarget", "CHANNEL_NAMES"]

#: One CMU motion-capture unit in metres.
CMU_UNIT = 0.056444

CHANNEL_NAMES = ("Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation")
_ROT = {"Xrotation": rotation_x, "Yrotation": rotation_y, "Zrotation": rotation_z}


@dataclass
class BVH:
    """A parsed BVH file (offsets and positions already scaled to metres).

    Attributes
    ----------
    path : str
    names : list of str (J)
    parents : (J,) int
    offsets : (J, 3) metres
    channels : list (J) of lists of channel names
    end_sites : dict joint index -> (3,) offset in metres
    frame_time : float seconds
    motion : (F, C) raw channel values (positions in file units, angles in degrees)
    scale : float, metres per file unit
    """

    path: str
    names: list
    parents: np.ndarray
    offsets: np.ndarray
    channels: list
    end_sites: dict
    frame_time: float
    motion: np.ndarray
    scale: float

    @property
    def n_frames(self) -> int:
        return self.motion.shape[0]

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time

    def _columns(self):
        cols, c = [], 0
        for ch in self.channels:
            cols.append(list(range(c, c + len(ch))))
            c += len(ch)
        return cols

    def rotations(self) -> np.ndarray:
        """(F, J, 3, 3) local rotations, intrinsic in each joint's channel order."""
        F, J = self.n_frames, len(self.names)
        R = np.broadcast_to(np.eye(3), (F, J, 3, 3)).copy()
        for j, (ch, cols) in enumerate(zip(self.channels, self._columns())):
            for name, col in zip(ch, cols):
                if name in _ROT:
                    R[:, j] = R[:, j] @ _ROT[name](np.deg2rad(self.motion[:, col]))
        return R

    def translations(self) -> tuple:
        """Root translation (F, 3) and per-joint local translations (F, J, 3), metres."""
        F, J = self.n_frames, len(self.names)
        local = np.broadcast_to(self.offsets, (F, J, 3)).copy()
        axis = {"Xposition": 0, "Yposition": 1, "Zposition": 2}
        for j, (ch, cols) in enumerate(zip(self.channels, self._columns())):
            for name, col in zip(ch, cols):
                if name in axis:
                    local[:, j, axis[name]] += self.motion[:, col] * self.scale
        root = local[:, 0] - self.offsets[0]
        local[:, 0] = self.offsets[0]
        return root, local

    def skeleton(self, end_sites: bool = False) -> Skeleton:
        """Our :class:`Skeleton` of the file's hierarchy (End Sites as ``<parent>_End`` leaves if asked)."""
        names, parents, offsets = list(self.names), list(self.parents), list(self.offsets)
        if end_sites:
            for j, off in sorted(self.end_sites.items()):
                names.append(f"{self.names[j]}_End")
                parents.append(j)
                offsets.append(off)
        return Skeleton(names, np.array(parents), np.array(offsets))

    def positions(self) -> np.ndarray:
        """(F, J, 3) global joint positions in metres."""
        root, local = self.translations()
        return self.skeleton().fk(self.rotations(), root, local)[..., :3, 3]

    def drop_frames(self, n: int) -> "BVH":
        """A copy without the first ``n`` frames."""
        return BVH(self.path, self.names, self.parents, self.offsets, self.channels, self.end_sites,
                   self.frame_time, self.motion[n:].copy(), self.scale)


def _tokens(text):
    for ln, line in enumerate(text.splitlines(), 1):
        for tok in line.split():
            yield tok, ln


def parse_bvh(text: str, path: str = "<string>", scale: float = CMU_UNIT) -> BVH:
    """Parse BVH text; every error is a :class:`PdeanimError` naming ``path`` and the line."""
    if not (np.isfinite(scale) and scale > 0):
        raise PdeanimError(f"{path}: scale must be a positive number of metres per file unit, got {scale}")
    lines = text.splitlines()
    # split at MOTION so the (large) data block is parsed line by line with numpy
    motion_line = None
    for i, line in enumerate(lines):
        if line.strip().upper().startswith("MOTION"):
            motion_line = i
            break
    head = "\n".join(lines if motion_line is None else lines[:motion_line])
    toks = list(_tokens(head))
    pos = 0
    last_line = len(lines)

    def eof(what):
        ln = toks[-1][1] if toks else 1
        raise PdeanimError(f"{path}:{ln}: file ends while reading {what} (truncated file?); "
                           "a BVH file needs a complete HIERARCHY and a MOTION section")

    def take(what):
        nonlocal pos
        if pos >= len(toks):
            eof(what)
        t = toks[pos]
        pos += 1
        return t

    def expect(word, what):
        tok, ln = take(what)
        if tok != word:
            raise PdeanimError(f"{path}:{ln}: expected {word!r} in {what}, found {tok!r}")
        return ln

    def number(what):
        tok, ln = take(what)
        try:
            v = float(tok)
        except ValueError:
            raise PdeanimError(f"{path}:{ln}: {what}: {tok!r} is not a number") from None
        if not np.isfinite(v):
            raise PdeanimError(f"{path}:{ln}: {what}: {tok!r} is not a finite number")
        return v

    names, parents, offsets, channels, end_sites = [], [], [], [], {}

    tok, ln = take("the HIERARCHY header")
    if tok.upper() != "HIERARCHY":
        raise PdeanimError(f"{path}:{ln}: a BVH file starts with HIERARCHY, found {tok!r}")

    def joint_block(parent, kind_line):
        tok, ln = take("a joint name")
        name = tok
        if name in names:
            raise PdeanimError(f"{path}:{ln}: joint name {name!r} is used twice")
        j = len(names)
        names.append(name)
        parents.append(parent)
        expect("{", f"joint {name!r}")
        expect("OFFSET", f"joint {name!r}")
        offsets.append([number(f"OFFSET of joint {name!r}") for _ in range(3)])
        tok, ln = take(f"CHANNELS of joint {name!r}")
        if tok != "CHANNELS":
            raise PdeanimError(f"{path}:{ln}: expected CHANNELS after the OFFSET of joint {name!r}, found {tok!r}")
        ntok, nln = take(f"CHANNELS count of joint {name!r}")
        try:
            n = int(ntok)
        except ValueError:
            raise PdeanimError(f"{path}:{nln}: CHANNELS count of joint {name!r}: {ntok!r} is not an integer") from None
        if not 0 <= n <= 6:
            raise PdeanimError(f"{path}:{nln}: joint {name!r} declares {n} channels; 0 to 6 are allowed")
        ch = []
        for _ in range(n):
            c, cln = take(f"channels of joint {name!r}")
            if c not in CHANNEL_NAMES:
                raise PdeanimError(f"{path}:{cln}: unknown channel {c!r} for joint {name!r}; "
                                   f"valid channels: {', '.join(CHANNEL_NAMES)}")
            if c in ch:
                raise PdeanimError(f"{path}:{cln}: channel {c!r} repeated for joint {name!r}")
            ch.append(c)
        channels.append(ch)
        while True:
            tok, ln = take(f"the body of joint {name!r}")
            if tok == "}":
                return
            if tok == "JOINT":
                joint_block(j, ln)
            elif tok == "End":
                expect("Site", f"the End Site of joint {name!r}")
                expect("{", f"the End Site of joint {name!r}")
                expect("OFFSET", f"the End Site of joint {name!r}")
                end_sites[j] = [number(f"End Site OFFSET of joint {name!r}") for _ in range(3)]
                expect("}", f"the End Site of joint {name!r}")
            else:
                raise PdeanimError(f"{path}:{ln}: expected JOINT, End Site or '}}' inside joint {name!r}, "
                                   f"found {tok!r}")

    tok, ln = take("the ROOT joint")
    if tok != "ROOT":
        raise PdeanimError(f"{path}:{ln}: expected ROOT after HIERARCHY, found {tok!r}")
    joint_block(-1, ln)
    if pos < len(toks):
        tok, ln = toks[pos]
        raise PdeanimError(f"{path}:{ln}: unexpected {tok!r} after the ROOT joint; only one root is supported")
    if motion_line is None:
        raise PdeanimError(f"{path}:{last_line}: no MOTION section (truncated file?); expected 'MOTION', "
                           "'Frames: N', 'Frame Time: dt' and N lines of channel values")

    def header_line(i, key):
        if i >= len(lines):
            raise PdeanimError(f"{path}:{len(lines)}: file ends before '{key} ...' in the MOTION section "
                               "(truncated file?)")
        s = lines[i].strip()
        if not s.lower().startswith(key.lower()):
            raise PdeanimError(f"{path}:{i + 1}: expected '{key} ...', found {s[:40]!r}")
        val = s[len(key):].strip()
        return val

    i = motion_line + 1
    val = header_line(i, "Frames:")
    try:
        n_frames = int(val)
    except ValueError:
        raise PdeanimError(f"{path}:{i + 1}: 'Frames:' must be followed by an integer, found {val!r}") from None
    if n_frames < 1:
        raise PdeanimError(f"{path}:{i + 1}: 'Frames:' must be at least 1, got {n_frames}")
    i += 1
    val = header_line(i, "Frame Time:")
    try:
        frame_time = float(val)
    except ValueError:
        raise PdeanimError(f"{path}:{i + 1}: 'Frame Time:' must be followed by a number, found {val!r}") from None
    if not (np.isfinite(frame_time) and frame_time > 0):
        raise PdeanimError(f"{path}:{i + 1}: 'Frame Time:' must be positive seconds, got {frame_time}")
    n_ch = sum(len(c) for c in channels)
    rows = []
    first = i + 1
    for k in range(first, len(lines)):
        s = lines[k].split()
        if not s:
            continue
        if len(s) != n_ch:
            raise PdeanimError(f"{path}:{k + 1}: frame {len(rows)} has {len(s)} values; the hierarchy "
                               f"declares {n_ch} channels")
        try:
            rows.append(np.array(s, dtype=float))
        except ValueError:
            bad = next(t for t in s if not _isfloat(t))
            raise PdeanimError(f"{path}:{k + 1}: frame {len(rows)}: {bad!r} is not a number") from None
        if not np.all(np.isfinite(rows[-1])):
            raise PdeanimError(f"{path}:{k + 1}: frame {len(rows) - 1} contains nan or inf")
    if len(rows) != n_frames:
        raise PdeanimError(f"{path}:{len(lines)}: 'Frames: {n_frames}' declared but {len(rows)} frame lines "
                           f"found ({'truncated file?' if len(rows) < n_frames else 'extra lines'})")
    motion = np.array(rows).reshape(n_frames, n_ch)
    offs = np.array(offsets, dtype=float) * scale
    es = {j: np.array(v, dtype=float) * scale for j, v in end_sites.items()}
    return BVH(str(path), names, np.array(parents), offs, channels, es, frame_time, motion, float(scale))


def _isfloat(t):
    try:
        float(t)
        return True
    except ValueError:
        return False


def _is_tpose_frame0(bvh: BVH) -> bool:
    """cgspeed-style T-pose in frame 0: a jump to frame 1 far above the usual frame-to-frame change."""
    if bvh.n_frames < 10:
        return False
    m = bvh.motion
    rot_cols = [c for ch, cols in zip(bvh.channels, bvh._columns()) for n, c in zip(ch, cols) if n in _ROT]
    d = np.abs(np.diff(m[:, rot_cols], axis=0)).max(axis=1)
    return bool(d[0] > 10 * max(np.median(d[1:]), 1e-6) and d[0] > 5.0)


def load_bvh(path, scale: float = CMU_UNIT, drop_tpose="auto") -> BVH:
    """Read a BVH file.

    Parameters
    ----------
    path : str or Path
    scale : float
        Metres per file unit; default the CMU unit 0.056444 m. Use 1.0 for files in metres,
        0.01 for centimetres.
    drop_tpose : "auto", bool
        Drop frame 0 if it is a T-pose (``"auto"``: when the jump from frame 0 to frame 1 is
        more than ten times the median frame-to-frame change and over 5 degrees).
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8", errors="replace")
    except OSError as e:
        raise PdeanimError(f"{p}: cannot read BVH file: {e.strerror}") from None
    bvh = parse_bvh(text, str(p), scale)
    if drop_tpose == "auto":
        drop_tpose = _is_tpose_frame0(bvh)
    if drop_tpose:
        bvh = bvh.drop_frames(1)
    return bvh


def load_mapping(path) -> dict:
    """A joint-name mapping file: JSON object ``{their_name: our_name}``. Returns it as a dict."""
    p = Path(path)
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except OSError as e:
        raise PdeanimError(f"{p}: cannot read mapping file: {e.strerror}") from None
    except json.JSONDecodeError as e:
        raise PdeanimError(f"{p}:{e.lineno}: not valid JSON ({e.msg}); expected an object "
                           '{"their_joint": "our_joint", ...}') from None
    if not isinstance(data, dict) or not all(isinstance(k, str) and isinstance(v, str) for k, v in data.items()):
        raise PdeanimError(f"{p}: a mapping file must be a JSON object of strings "
                           '{"their_joint": "our_joint", ...}')
    return data


@dataclass
class Motion:
    """A pose sequence on a skeleton: local rotations ``(F, J, 3, 3)``, root translation ``(F, 3)``."""

    skeleton: Skeleton
    rotations: np.ndarray
    root_translation: np.ndarray
    fps: float
    metadata: dict = field(default_factory=dict)

    @property
    def n_frames(self) -> int:
        return self.rotations.shape[0]

    def positions(self) -> np.ndarray:
        """(F, J, 3) joint positions, metres."""
        return self.skeleton.positions(self.rotations, self.root_translation)

    def fk(self) -> np.ndarray:
        """(F, J, 4, 4) global joint transforms."""
        return self.skeleton.fk(self.rotations, self.root_translation)


def _frame(primary, secondary=None):
    """Orthonormal frame: first axis along ``primary``, second towards ``secondary``."""
    a = primary / np.linalg.norm(primary)
    if secondary is None:
        return None
    b = secondary - np.dot(secondary, a) * a
    nb = np.linalg.norm(b)
    if nb < 1e-9:
        return None
    b = b / nb
    return np.stack([a, b, np.cross(a, b)], axis=1)


#: Joints whose rest orientation is taken to be the same in both skeletons (feet flat on
#: the floor in both rest poses), so the correction is the identity rather than the
#: bone-direction match (the CMU foot bone points 7 degrees down, ours 17.5).
REST_EQUIVALENT = ("l_foot", "r_foot", "l_toe", "r_toe")


UP_AXES = ("y", "z")


def retarget(bvh: BVH, skeleton: Skeleton | None = None, mapping=None, ground: bool = True,
             rest_equivalent=REST_EQUIVALENT, up: str = "y", limits: bool = False) -> Motion:
    """Retarget a BVH clip onto ``skeleton`` (default :func:`human_skeleton`).

    Parameters
    ----------
    bvh : BVH
    skeleton : Skeleton, optional
    mapping : dict, str or Path, optional
        ``{their_name: our_name}`` (a dict or a JSON file). Default: the CMU names
        (:data:`~pdeanim.motion.skeleton.CMU_NAMES`).
    rest_equivalent : sequence of str
        Our joints whose rest orientation matches the source's (identity correction);
        default the feet and toes.
    up : {"y", "z"}
        The source's up axis. CMU BVH is Y up (default); ``"z"`` turns a Z-up source
        (MakeHuman animations, many exporters) by -90 degrees about X, so +Z becomes +Y.
    limits : bool
        Project the hinge joints (knees, elbows) onto their axes and clamp them to their
        ranges (:meth:`Skeleton.apply_limits`). Mocap knees are not pure hinges and
        CMU 12_03 hyperextends by up to ~5 degrees after retargeting; this removes it at
        the cost of the small out-of-plane part of the shin and forearm motion.
    ground : bool
        Shift the clip vertically so the 10th percentile of the lowest sole point per frame
        is on y = 0 (needs the built-in sole joints; skipped if absent).

    Returns
    -------
    Motion with ``metadata`` holding the scale ratio and the vertical shift.
    """
    sk = human_skeleton() if skeleton is None else skeleton
    where = bvh.path
    if mapping is None:
        m = {v: k for k, v in CMU_NAMES.items()}
    elif isinstance(mapping, (str, Path)):
        where = str(mapping)
        m = load_mapping(mapping)
    else:
        m = dict(mapping)
    ours_to_theirs = {}
    src_index = {n: i for i, n in enumerate(bvh.names)}
    for theirs, ours in m.items():
        if theirs not in src_index:
            continue  # names of other skeletons in a shared mapping are ignored
        if ours not in sk.names:
            raise PdeanimError(f"{where}: mapping {theirs!r} -> {ours!r}: our skeleton has no joint {ours!r}; "
                               f"joints: {', '.join(sk.names)}")
        if ours in ours_to_theirs:
            raise PdeanimError(f"{where}: our joint {ours!r} is mapped twice ({ours_to_theirs[ours]!r} and {theirs!r})")
        ours_to_theirs[ours] = src_index[theirs]
    root_name = sk.names[0]
    if root_name not in ours_to_theirs:
        raise PdeanimError(f"{where}: the mapping must map a joint of {bvh.path} onto our root {root_name!r}; "
                           f"it maps {sorted(ours_to_theirs)}")
    if up not in UP_AXES:
        raise PdeanimError(f"retarget: unknown up axis {up!r}; valid: {', '.join(UP_AXES)}")
    src_sk = bvh.skeleton()
    Rs = bvh.rotations()
    root_s, local_s = bvh.translations()
    Gs = src_sk.fk(Rs, root_s, local_s)
    Ps = src_sk.rest_positions()
    if up == "z":
        # the whole source world turned by C: positions C p, rest-relative rotations C G C^T
        C = rotation_x(np.array(-np.pi / 2))
        Gs = Gs.copy()
        Gs[..., :3, :3] = C @ Gs[..., :3, :3] @ C.T
        Gs[..., :3, 3] = Gs[..., :3, 3] @ C.T
        Ps = Ps @ C.T
    Po = sk.rest_positions()
    F, J = Rs.shape[0], sk.n_joints
    A = np.broadcast_to(np.eye(3), (J, 3, 3)).copy()
    for j in range(J):
        name = sk.names[j]
        p = sk.parents[j]
        if name not in ours_to_theirs:
            A[j] = A[p] if p >= 0 else np.eye(3)
            continue
        k = ours_to_theirs[name]
        if name in rest_equivalent:
            A[j] = np.eye(3)
            continue
        kids = [c for c in sk.children(j) if sk.names[c] in ours_to_theirs]
        if not kids:
            A[j] = A[p] if p >= 0 else np.eye(3)
            continue
        c0 = kids[0]
        vo = Po[c0] - Po[j]
        vs = Ps[ours_to_theirs[sk.names[c0]]] - Ps[k]
        if np.linalg.norm(vs) < 1e-9 or np.linalg.norm(vo) < 1e-9:
            A[j] = A[p] if p >= 0 else np.eye(3)
            continue
        Fo = Fs = None
        if len(kids) >= 3:
            def side(c1, c2, P, idx):
                v = P[idx(c1)] - P[idx(c2)]
                if np.linalg.norm(v) < 1e-9:
                    g1 = [g for g in sk.children(c1) if sk.names[g] in ours_to_theirs]
                    g2 = [g for g in sk.children(c2) if sk.names[g] in ours_to_theirs]
                    if g1 and g2:
                        v = P[idx(g1[0])] - P[idx(g2[0])]
                return v
            so = side(kids[1], kids[2], Po, lambda c: c)
            ss = side(kids[1], kids[2], Ps, lambda c: ours_to_theirs[sk.names[c]])
            Fo, Fs = _frame(vo, so), _frame(vs, ss)
        if Fo is not None and Fs is not None:
            A[j] = Fs @ Fo.T
        else:
            A[j] = rotation_between(vo, vs)
    Go = np.empty((F, J, 3, 3))
    Ro = np.empty((F, J, 3, 3))
    for j in range(J):
        name = sk.names[j]
        p = sk.parents[j]
        if name in ours_to_theirs:
            Go[:, j] = Gs[:, ours_to_theirs[name], :3, :3] @ A[j]
        else:
            Go[:, j] = Go[:, p] if p >= 0 else np.eye(3)
        Ro[:, j] = Go[:, j] if p < 0 else np.swapaxes(Go[:, p], 1, 2) @ Go[:, j]
    # root path scaled by the leg-length ratio
    ratio = 1.0
    legs = [("l_thigh", "l_shin", "l_foot"), ("r_thigh", "r_shin", "r_foot")]
    lo, ls = [], []
    for chain in legs:
        if all(n in ours_to_theirs and n in sk.names for n in chain):
            a, b, c = (sk.index(n) for n in chain)
            lo.append(np.linalg.norm(Po[b] - Po[a]) + np.linalg.norm(Po[c] - Po[b]))
            a, b, c = (ours_to_theirs[n] for n in chain)
            ls.append(np.linalg.norm(Ps[b] - Ps[a]) + np.linalg.norm(Ps[c] - Ps[b]))
    if lo:
        ratio = float(np.sum(lo) / np.sum(ls))
    if limits:
        Ro = sk.apply_limits(Ro)
    src_root = Gs[:, ours_to_theirs[root_name], :3, 3]
    root_translation = src_root * ratio - sk.offsets[0]
    shift = 0.0
    soles = [sk.index(n) for pair in SOLE_JOINTS.values() for n in pair if n in sk.names]
    if ground and soles:
        P = sk.positions(Ro, root_translation)
        low = P[:, soles, 1].min(axis=1)
        shift = -float(np.percentile(low, 10.0))
        root_translation = root_translation + [0.0, shift, 0.0]
    meta = {"source": bvh.path, "scale": bvh.scale, "leg_ratio": ratio, "ground_shift_m": shift,
            "mapped": {k: bvh.names[v] for k, v in ours_to_theirs.items()}}
    return Motion(sk, Ro, root_translation, bvh.fps, meta)
