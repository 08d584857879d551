"""A PDE body built from a real human mesh: the MakeHuman base mesh (the paper's Fig. 2).

:func:`makehuman_body` reads ``base.obj`` (decimetres, converted to metres and
put on the floor y = 0), its skeleton ``default.mhskel`` (joint = mean of listed
vertices) and weights ``default_weights.mhw`` from the same folder, and builds a
:class:`~pdeanim.motion.human_body.HumanBody`:

1. a skeleton with the built-in joint names (so the procedural gaits and BVH
   retargeting drive it) placed at the MakeHuman joints;
2. the body's vertices split into torso, arms, legs and feet by their dominant
   weights (MakeHuman bones merged onto our joints);
3. cross sections of each part taken perpendicular to its bone chain (torso:
   horizontal planes, limbs: planes normal to the shoulder-elbow-wrist-hand and
   hip-knee-ankle polylines, feet: planes normal to heel-toe), each resampled to
   K points by rays from the section centre at angles 2πj/K in a frame carried
   along the chain (outer envelope; gaps filled by periodic interpolation);
4. order-4 chains whose inner curves are solved so that the PDE surface passes
   through *every* section (per Fourier mode, a regularised 2x2 system for the
   two inner curves of each patch), limbs blended to the torso (leg rings
   projected onto the pelvis, arm ellipses on the torso's side);
5. curve-point skin weights interpolated from the mesh's own weights (feet
   rigid on the foot and toe bones, as for the mannequin);
6. a fit report: distances mesh -> PDE surface and PDE surface -> mesh, mean,
   95th percentile and max, relative to the body height.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from ..errors import PdeanimError

__all__ = ["makehuman_body", "makehuman_rig", "makehuman_skeleton", "interpolating_chain", "section_ring",
           "JOINT_MAP"]

K_DEFAULT = 40

#: MakeHuman default-rig bone -> our joint (bones not listed inherit their parent's mapping).
JOINT_MAP = {
    "root": "hips", "spine05": "hips", "pelvis.L": "hips", "pelvis.R": "hips",
    "spine04": "spine", "spine03": "spine",
    "spine02": "chest", "spine01": "chest", "breast.L": "chest", "breast.R": "chest",
    "neck01": "neck", "neck02": "neck", "neck03": "neck",
    "head": "head",
}
for _s, _o in (("L", "l"), ("R", "r")):
    JOINT_MAP.update({
        f"clavicle.{_s}": f"{_o}_shoulder", f"shoulder01.{_s}": f"{_o}_shoulder",
        f"upperarm01.{_s}": f"{_o}_upper_arm", f"upperarm02.{_s}": f"{_o}_upper_arm",
        f"lowerarm01.{_s}": f"{_o}_forearm", f"lowerarm02.{_s}": f"{_o}_forearm",
        f"wrist.{_s}": f"{_o}_hand",
        f"upperleg01.{_s}": f"{_o}_thigh", f"upperleg02.{_s}": f"{_o}_thigh",
        f"lowerleg01.{_s}": f"{_o}_shin", f"lowerleg02.{_s}": f"{_o}_shin",
        f"foot.{_s}": f"{_o}_foot",
    })

PART_JOINTS = {
    "torso": ("hips", "spine", "chest", "neck", "head", "head_end", "l_shoulder", "r_shoulder"),
    "l_arm": ("l_upper_arm", "l_forearm", "l_hand", "l_hand_end"),
    "r_arm": ("r_upper_arm", "r_forearm", "r_hand", "r_hand_end"),
    "l_leg": ("l_thigh", "l_shin"),
    "r_leg": ("r_thigh", "r_shin"),
    "l_foot": ("l_foot", "l_toe", "l_toe_end", "l_heel"),
    "r_foot": ("r_foot", "r_toe", "r_toe_end", "r_heel"),
}


def _progress(msg, on):
    if on:
        print(f"  {msg}", file=sys.stderr, flush=True)


def _files(base_obj):
    base = Path(base_obj)
    if not base.exists():
        raise PdeanimError(f"{base}: no such file")
    skel, weights = base.with_name("default.mhskel"), base.with_name("default_weights.mhw")
    for p in (skel, weights):
        if not p.exists():
            raise PdeanimError(f"{base}: a MakeHuman body needs {p.name} beside it ({p} is missing)")
    return base, skel, weights


def _load(base_obj):
    """Vertices (m, on the floor), body triangles, rig JSON and weights JSON."""
    from ..io.makehuman import load_makehuman_obj, read_json_asset

    base, skel_path, w_path = _files(base_obj)
    mesh = load_makehuman_obj(base, units="m")
    if "body" not in mesh.groups:
        raise PdeanimError(f"{base}: no 'body' group; expected the MakeHuman base mesh hm08 (groups: "
                           f"{', '.join(mesh.groups[:8])}...)")
    body_faces = mesh.group_faces("body")
    V = np.asarray(mesh.vertices, float).copy()
    used = np.unique(body_faces)
    _load.floor_offset = -float(V[used, 1].min())
    V[:, 1] += _load.floor_offset  # feet on the floor
    return V, np.asarray(mesh.faces, np.int64), body_faces, read_json_asset(skel_path), read_json_asset(w_path), base


def _joint_pos(rig, V, name, where):
    try:
        idx = rig["joints"][name]
    except KeyError:
        raise PdeanimError(f"{where}: joint {name!r} is missing from the skeleton file") from None
    idx = np.asarray(idx, np.int64)
    if idx.size == 0 or idx.max() >= len(V):
        raise PdeanimError(f"{where}: joint {name!r} lists vertices outside the mesh (0..{len(V) - 1})")
    return V[idx].mean(axis=0)


def makehuman_skeleton(V, body_faces, rig, where="default.mhskel"):
    """Our 28-joint skeleton placed on the MakeHuman joints (metres, feet on y = 0)."""
    from ..motion.skeleton import JointLimit, Skeleton, human_skeleton

    ref = human_skeleton()
    P = {}

    def jp(bone, end="head"):
        return _joint_pos(rig, V, f"{bone}____{end}", where)

    used = np.unique(body_faces)
    top = V[used, 1].max()
    P["hips"] = jp("spine05")
    P["spine"] = jp("spine04")
    P["chest"] = jp("spine02")
    P["neck"] = jp("neck01")
    P["head"] = jp("head")
    P["head_end"] = np.array([0.0, top, P["head"][2]])
    for s, o in (("L", "l"), ("R", "r")):
        P[f"{o}_shoulder"] = jp(f"clavicle.{s}")
        P[f"{o}_upper_arm"] = jp(f"upperarm01.{s}")
        P[f"{o}_forearm"] = jp(f"lowerarm01.{s}")
        P[f"{o}_hand"] = jp(f"wrist.{s}")
        P[f"{o}_hand_end"] = jp(f"finger3-3.{s}", "tail")
        P[f"{o}_thigh"] = jp(f"upperleg01.{s}")
        ankle = jp(f"foot.{s}")
        # knee on the hip-ankle line: a straight rest leg, so the knee hinge (perpendicular to the
        # leg and to the facing direction) is perpendicular to both bones, as two-bone IK needs
        hip, knee = P[f"{o}_thigh"], jp(f"lowerleg01.{s}")
        d = (ankle - hip) / np.linalg.norm(ankle - hip)
        P[f"{o}_shin"] = hip + d * np.dot(knee - hip, d)
        P[f"{o}_foot"] = ankle
        ball = jp(f"toe3-1.{s}")
        # sole points on the floor: heel below the back of the planted sole, toe end at the tip
        side = np.sign(ankle[0])
        foot = V[used][(np.sign(V[used, 0]) == side) & (V[used, 1] < 0.6 * ankle[1] + 0.02)
                       & (np.abs(V[used, 0] - ankle[0]) < 0.08)]
        sole = foot[foot[:, 1] < 0.005]
        P[f"{o}_toe"] = np.array([ball[0], ball[1], ball[2]])
        P[f"{o}_toe_end"] = np.array([ball[0], 0.0, foot[:, 2].max() - 0.005])
        P[f"{o}_heel"] = np.array([ankle[0], 0.0, sole[:, 2].min() if len(sole) else foot[:, 2].min() + 0.02])
    names = list(ref.names)
    glob = np.array([P[n] for n in names])
    parents = ref.parents.copy()
    offsets = glob.copy()
    offsets[1:] = glob[1:] - glob[parents[1:]]
    lim = {}
    z = np.array([0.0, 0.0, 1.0])
    for n, l in ref.limits.items():
        d = offsets[names.index(n)]
        d = d / np.linalg.norm(d)
        h = np.cross(z, d) if "shin" in n else np.cross(d, z)  # hinge axis perpendicular to the bone
        lim[n] = JointLimit(tuple(h / np.linalg.norm(h)), l.lo, l.hi)
    return Skeleton(names, parents, offsets, lim)


def _dense_weights(weights_json, rig, n_vertices, skeleton, where="default_weights.mhw"):
    """(V, J) weights of our joints for every base-mesh vertex (MakeHuman bones merged)."""
    bones = rig["bones"]

    def ours(b):
        seen = 0
        while b is not None and b not in JOINT_MAP and seen < 64:
            b = bones.get(b, {}).get("parent")
            seen += 1
        return JOINT_MAP.get(b, "hips")

    W = np.zeros((n_vertices, skeleton.n_joints))
    data = weights_json.get("weights")
    if not isinstance(data, dict):
        raise PdeanimError(f"{where}: expected a 'weights' object of bone -> [[vertex, weight], ...]")
    for bone, pairs in data.items():
        j = skeleton.index(ours(bone))
        arr = np.asarray(pairs, float).reshape(-1, 2)
        idx = arr[:, 0].astype(np.int64)
        if idx.size and (idx.min() < 0 or idx.max() >= n_vertices):
            raise PdeanimError(f"{where}: bone {bone!r} weights vertex {idx.max()} outside 0..{n_vertices - 1}")
        np.add.at(W[:, j], idx, arr[:, 1])
    s = W.sum(axis=1, keepdims=True)
    W = np.where(s > 0, W / np.where(s > 0, s, 1), 0.0)
    W[s[:, 0] == 0, skeleton.index("hips")] = 1.0
    return W


def _top4(W):
    j = np.argsort(-W, axis=1)[:, :4]
    w = np.take_along_axis(W, j, axis=1)
    w = w / np.maximum(w.sum(axis=1, keepdims=True), 1e-12)
    return j, w


def makehuman_rig(base_obj) -> dict:
    """The full MakeHuman mesh (all 19,158 vertices, metres) with our skeleton and its own weights.

    Returns dict: vertices (V, 3), faces (nF, 3), skeleton, joints (V, 4), weights (V, 4).
    """
    V, F, body_faces, rig, wj, base = _load(base_obj)
    sk = makehuman_skeleton(V, body_faces, rig, str(base.with_name("default.mhskel")))
    W = _dense_weights(wj, rig, len(V), sk, str(base.with_name("default_weights.mhw")))
    j, w = _top4(W)
    return {"vertices": V, "faces": F, "body_faces": body_faces, "skeleton": sk, "joints": j, "weights": w,
            "dense_weights": W, "floor_offset_m": _load.floor_offset}


# --------------------------------------------------------------------------- sections

def section_ring(vertices, faces, origin, normal, e1, e2, K=K_DEFAULT):
    """K points of the plane section of a mesh, by rays from ``origin`` at angles 2πj/K in (e1, e2).

    Each ray takes its farthest crossing (the outer envelope). Angles without a
    crossing get their radius by periodic interpolation. Returns (K, 3) or None
    when fewer than K/4 rays hit.
    """
    import trimesh

    m = trimesh.Trimesh(vertices, faces, process=False)
    segs = trimesh.intersections.mesh_plane(m, normal, origin)
    if len(segs) == 0:
        return None
    A = np.stack([(segs[:, 0] - origin) @ e1, (segs[:, 0] - origin) @ e2], axis=1)
    B = np.stack([(segs[:, 1] - origin) @ e1, (segs[:, 1] - origin) @ e2], axis=1)
    t = 2 * np.pi * np.arange(K) / K
    d = np.stack([np.cos(t), np.sin(t)], axis=1)  # (K, 2)
    E = B - A  # (n, 2)
    # origin + s d = A + lam E  ->  s d - lam E = A
    det = d[:, None, 0] * (-E[None, :, 1]) - d[:, None, 1] * (-E[None, :, 0])  # (K, n)
    ok = np.abs(det) > 1e-14
    detn = np.where(ok, det, 1.0)
    s = (A[None, :, 0] * (-E[None, :, 1]) - A[None, :, 1] * (-E[None, :, 0])) / detn
    lam = (d[:, None, 0] * A[None, :, 1] - d[:, None, 1] * A[None, :, 0]) / detn
    hit = ok & (s > 0) & (lam >= 0) & (lam <= 1)
    r = np.where(hit, s, -np.inf).max(axis=1)
    good = np.isfinite(r)
    if good.sum() < K / 4:
        return None
    if not good.all():
        tg = t[good]
        r = np.interp(t, np.concatenate([tg - 2 * np.pi, tg, tg + 2 * np.pi]), np.tile(r[good], 3))
    return origin + r[:, None] * (d[:, :1] * e1 + d[:, 1:] * e2)


def _polyline_stations(points, n, start=0.0, end=1.0):
    """n points (and unit tangents) at equal arc length between fractions start..end of a polyline."""
    P = np.asarray(points, float)
    seg = np.linalg.norm(np.diff(P, axis=0), axis=1)
    s = np.concatenate([[0], np.cumsum(seg)])
    q = np.linspace(start, end, n) * s[-1]
    out, tan = [], []
    for x in q:
        k = min(np.searchsorted(s, x, side="right") - 1, len(seg) - 1)
        f = (x - s[k]) / seg[k]
        out.append(P[k] + f * (P[k + 1] - P[k]))
        # tangent blended across joints (smoothly turning section planes)
        tk = (P[k + 1] - P[k]) / seg[k]
        if f < 0.25 and k > 0:
            tp = (P[k] - P[k - 1]) / seg[k - 1]
            a = 0.5 + 2 * f
            tk = a * tk + (1 - a) * tp
        elif f > 0.75 and k < len(seg) - 1:
            tn = (P[k + 2] - P[k + 1]) / seg[k + 1]
            a = 0.5 + 2 * (1 - f)
            tk = a * tk + (1 - a) * tn
        tan.append(tk / np.linalg.norm(tk))
    return np.array(out), np.array(tan)


def _frame(tangent, up_hint):
    e1 = up_hint - np.dot(up_hint, tangent) * tangent
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(tangent, e1)
    return e1, e2


def interpolating_chain(sections, smoothing=1.0, fixed_first=None, mu=1e-3):
    """Order-4 chain curves (3p+1, K, 3) whose PDE surface passes through every section.

    ``sections[3k]`` become the shared curves; the inner curves of each patch
    are solved per Fourier mode so the surface meets ``sections[3k+1]`` at
    u = 1/3 and ``sections[3k+2]`` at u = 2/3, regularised towards the cubic
    Bézier interpolant (weight ``mu``) where a high mode's system is weak.
    """
    from ..pde.solver import SpectralSolver

    S = np.asarray(sections, float)
    C, K = S.shape[:2]
    if (C - 1) % 3:
        raise PdeanimError(f"interpolating_chain: need 3p+1 sections, got {C}")
    sp = SpectralSolver(2, smoothing, None, K, True)
    T = sp.transfer(np.array([1.0 / 3.0, 2.0 / 3.0]))  # (nb, 2, 4): coefficients of [X0, Xu0, X1, Xu1]
    out = S.copy()
    if fixed_first is not None:
        out[0] = fixed_first
    for k in range((C - 1) // 3):
        P0, S1, S2, P3 = out[3 * k], S[3 * k + 1], S[3 * k + 2], S[3 * k + 3]
        # Bézier interpolant controls (exact for the spine) as the regularisation target
        b1 = (2 * (27 * S1 - 8 * P0 - P3) - (27 * S2 - P0 - 8 * P3)) / 18
        b2 = (2 * (27 * S2 - P0 - 8 * P3) - (27 * S1 - 8 * P0 - P3)) / 18
        F = {n: np.fft.rfft(x, axis=0) for n, x in (("P0", P0), ("S1", S1), ("S2", S2), ("P3", P3),
                                                     ("b1", b1), ("b2", b2))}
        nb = T.shape[0]
        X1 = np.empty_like(F["P0"])
        X2 = np.empty_like(F["P0"])
        for n in range(nb):
            a, b = T[n, 0], T[n, 1]
            # X(u) = c0 P0 + c1 3(P1 - P0) + c2 P3 + c3 3(P3 - P2)
            M = np.array([[3 * a[1], -3 * a[3]], [3 * b[1], -3 * b[3]]])
            r1 = F["S1"][n] - (a[0] - 3 * a[1]) * F["P0"][n] - (a[2] + 3 * a[3]) * F["P3"][n]
            r2 = F["S2"][n] - (b[0] - 3 * b[1]) * F["P0"][n] - (b[2] + 3 * b[3]) * F["P3"][n]
            A = np.vstack([M, np.sqrt(mu) * np.eye(2)])
            rhs = np.vstack([r1, r2, np.sqrt(mu) * F["b1"][n], np.sqrt(mu) * F["b2"][n]])
            sol = np.linalg.lstsq(A, rhs, rcond=None)[0]
            X1[n], X2[n] = sol[0], sol[1]
        out[3 * k + 1] = np.fft.irfft(X1, n=K, axis=0)
        out[3 * k + 2] = np.fft.irfft(X2, n=K, axis=0)
    return out


def _rings_along(Vp, Fp, stations, tangents, up_hint, K, where):
    rings = []
    for c, t in zip(stations, tangents):
        e1, e2 = _frame(t, up_hint)
        if np.dot(e2, [0.0, 0.0, 1.0]) < 0 and abs(np.dot(t, [0.0, 0.0, 1.0])) < 0.7:
            e2 = -e2
        r = section_ring(Vp, Fp, c, t, e1, e2, K)
        if r is None:
            raise PdeanimError(f"{where}: no closed cross-section at {np.round(c, 3).tolist()} "
                               "(is this the MakeHuman base mesh in its default pose?)")
        rings.append(r)
    return np.stack(rings)


def makehuman_body(base_obj, grid=(41, 41), K=K_DEFAULT, progress=False):
    """The MakeHuman base mesh as a skeleton-driven PDE body, and the fit report.

    Parameters
    ----------
    base_obj : path of ``base.obj`` (``default.mhskel`` and ``default_weights.mhw`` beside it)
    grid : (NU, NV) per patch (NV − 1 = K)
    K : samples per curve

    Returns
    -------
    body : HumanBody
    fit : dict
        ``mean_rel``, ``p95_rel``, ``max_rel`` (distance / height, both directions pooled)
        and the same per direction in metres.
    """
    from ..motion.human_body import BodyPart, HumanBody
    from ..shapes.human import _foot_weights, _project_up
    from ..motion.human_body import BatchSolver

    rig = makehuman_rig(base_obj)
    V, body_faces, sk = rig["vertices"], rig["body_faces"], rig["skeleton"]
    W = rig["dense_weights"]
    where = str(base_obj)
    _progress("MakeHuman body: separating the limbs by their weights", progress)
    # part label of every vertex: the part owning most of its weight
    part_names = list(PART_JOINTS)
    PW = np.stack([W[:, [sk.index(j) for j in PART_JOINTS[p]]].sum(axis=1) for p in part_names], axis=1)
    label = np.argmax(PW, axis=1)
    face_label = label[body_faces]
    J = sk.rest_positions()
    ix = sk.index
    height = float(J[ix("head_end"), 1])

    def part_mesh(name, extra=()):
        keep = np.isin(face_label, [part_names.index(n) for n in (name, *extra)]).sum(axis=1) >= 2
        return V, body_faces[keep]

    solver = BatchSolver(2, 1.0, None, K, np.linspace(0, 1, 3), 2 * np.pi * np.arange(K) / K)
    up = np.array([0.0, 1.0, 0.0])
    # torso: horizontal sections from the crotch to the crown
    _progress("sections of the torso", progress)
    Vt, Ft = part_mesh("torso")
    tv = np.unique(Ft)
    mid = tv[np.abs(V[tv, 0]) < 0.02]
    y0 = float(V[mid, 1].min())
    y1 = height
    n_t = 19
    ys = np.linspace(y0, y1, n_t)
    ys[1], ys[-2] = y0 + 0.012, y1 - 0.012
    cz = np.interp(ys, [J[ix("hips"), 1], J[ix("chest"), 1], J[ix("neck"), 1], J[ix("head"), 1], y1],
                   [J[ix("hips"), 2], J[ix("chest"), 2], J[ix("neck"), 2], J[ix("head"), 2], J[ix("head"), 2]])
    rings = [None]
    for y, z in zip(ys[1:-1], cz[1:-1]):
        r = section_ring(Vt, Ft, np.array([0.0, y, z]), up, np.array([1.0, 0, 0]), np.array([0, 0, 1.0]), K)
        if r is None:
            raise PdeanimError(f"{where}: no torso cross-section at y = {y:.3f} m")
        rings.append(r)
    rings.append(None)
    rings[0] = np.tile([*rings[1].mean(axis=0)[[0]], y0, rings[1].mean(axis=0)[2]], (K, 1))
    rings[-1] = np.tile([*rings[-2].mean(axis=0)[[0]], y1, rings[-2].mean(axis=0)[2]], (K, 1))
    torso = interpolating_chain(np.stack(rings))
    parts = []
    tj, tw = _curve_weights(torso, V, W, sk, label, part_names.index("torso"))
    parts.append(BodyPart("torso", torso, joints=tj, weights=tw, role="torso"))
    # arms
    for side, sgn in (("l", 1.0), ("r", -1.0)):
        _progress(f"sections of the {side} arm", progress)
        Va, Fa = part_mesh(f"{side}_arm")
        chain = np.stack([J[ix(f"{side}_upper_arm")], J[ix(f"{side}_forearm")], J[ix(f"{side}_hand")],
                          J[ix(f"{side}_hand_end")]])
        L = np.sum(np.linalg.norm(np.diff(chain, axis=0), axis=1))
        st, tg = _polyline_stations(chain, 12, 0.06 / L, 1.0 - 0.01 / L)
        rings = _rings_along(Va, Fa, st[:-1], tg[:-1], up, K, where)
        tip = np.tile(chain[-1], (K, 1))
        arm_sections = np.concatenate([rings[:1], rings, tip[None]])  # curve 0: placeholder for the blend
        # blend ellipse on the torso patch at shoulder height
        sh = J[ix(f"{side}_upper_arm")]
        frac = (sh[1] - 0.06 - y0) / (y1 - y0) * 6
        kp = int(min(max(np.floor(frac), 0), 5))
        uc = float(np.clip(frac - kp, 0.25, 0.75))
        vc = 0.0 if sgn > 0 else np.pi
        t = 2 * np.pi * np.arange(K) / K
        uv = np.stack([uc + 0.22 * np.cos(t), (vc + sgn * 0.40 * np.sin(t)) % (2 * np.pi)], axis=1)
        blend = np.einsum("ick,ckd->id", solver.point_map(uv[:, 0], uv[:, 1]), torso[3 * kp:3 * kp + 4])
        arm = interpolating_chain(arm_sections, fixed_first=blend)
        aj, aw = _curve_weights(arm, V, W, sk, label, part_names.index(f"{side}_arm"))
        parts.append(BodyPart(f"{side}_arm", arm, "torso", kp, uv, aj, aw, role="arm", side=side))
    # legs
    for side in ("l", "r"):
        _progress(f"sections of the {side} leg", progress)
        Vl, Fl = part_mesh(f"{side}_leg")
        hip, knee, ankle = (J[ix(f"{side}_{n}")] for n in ("thigh", "shin", "foot"))
        top = np.array([hip[0], y0 - 0.03, hip[2]])
        chain = np.stack([top, knee, ankle + [0, 0.05, 0]])
        st, tg = _polyline_stations(chain, 11)
        rings = _rings_along(Vl, Fl, st, tg, np.array([1.0, 0.0, 0.0]), K, where)
        # e1 along +x, e2 along +z for both legs (same orientation as the torso rings)
        end = np.tile(ankle - [0.0, 0.02, 0.0], (K, 1))
        leg_sections = np.concatenate([rings[:1], rings, end[None]])
        centre = rings[0].mean(axis=0)
        ring0 = centre + 0.8 * (rings[0] - centre)
        uv = _project_up(solver, torso[0:4], ring0, v0=0.0 if side == "l" else np.pi)
        blend = np.einsum("ick,ckd->id", solver.point_map(uv[:, 0], uv[:, 1]), torso[0:4])
        leg = interpolating_chain(leg_sections, fixed_first=blend)
        lj, lw = _curve_weights(leg, V, W, sk, label, part_names.index(f"{side}_leg"))
        parts.append(BodyPart(f"{side}_leg", leg, "torso", 0, uv, lj, lw, role="leg", side=side))
    feet = []
    for side in ("l", "r"):
        _progress(f"sections of the {side} foot", progress)
        # the foot region of the whole body surface (weights split the heel between shin and foot)
        ank = J[ix(f"{side}_foot")]
        Vf = V
        keep = np.all((V[body_faces, 1] < 1.25 * ank[1]) & (np.abs(V[body_faces, 0] - ank[0]) < 0.1), axis=1)
        Ff = body_faces[keep]
        fv = np.unique(Ff)
        P = V[fv]
        heel = P[np.argmin(P[:, 2])]
        toe = P[np.argmax(P[:, 2])]
        axis = toe - heel
        axis[1] = 0.0
        axis /= np.linalg.norm(axis)
        span = np.ptp((P - heel) @ axis)
        cs = np.linspace(0.04, 0.97, 8)
        rings = []
        for c in cs:
            o = heel + axis * (c * span)
            o = np.array([o[0], 0.0, o[2]])
            sel = np.abs((P - o) @ axis) < 0.01
            o[1] = 0.5 * (P[sel, 1].min() + P[sel, 1].max()) if sel.any() else 0.04
            o[0] = P[sel, 0].mean() if sel.any() else o[0]
            e1 = np.array([1.0, 0.0, 0.0]) - axis * axis[0]
            e1 /= np.linalg.norm(e1)
            e2 = np.cross(axis, e1)
            if e2[1] < 0:
                e2 = -e2
            r = section_ring(Vf, Ff, o, axis, e1, e2, K)
            if r is None:
                raise PdeanimError(f"{where}: no cross-section of the {side} foot at {np.round(o, 3).tolist()}")
            rings.append(r)
        rings = np.stack(rings)
        first = np.tile(rings[0].mean(axis=0), (K, 1))
        last = np.tile(rings[-1].mean(axis=0), (K, 1))
        foot = interpolating_chain(np.concatenate([first[None], rings, last[None]]))
        fj, fw = _foot_weights(sk, foot, side)
        feet.append(BodyPart(f"{side}_foot", foot, joints=fj, weights=fw, role="foot", side=side))
    parts += feet
    _progress("solving the PDE body", progress)
    body = HumanBody(sk, parts, grid=(int(grid[0]), K + 1), metadata={"name": "makehuman", "height_m": height,
                                                                     "source": str(base_obj),
                                                                     "floor_offset_m": rig["floor_offset_m"]})
    feet_ids = [len(parts) - 2, len(parts) - 1]
    low = body.rest_vertices()[np.isin(body.part_of_vertex, feet_ids), 1].min()
    if low != 0.0:
        for p in feet:
            p.curves[..., 1] -= low
        body._setup()
    if tuple(grid) != (int(grid[0]), K + 1):
        body.set_grid(grid)
    _progress("fit report", progress)
    fit = fit_report(body, V, body_faces, height)
    body.metadata.update({"parts": body.part_names, "K": K, "units": "m", "fit": fit})
    return body, fit


def _curve_weights(curves, V, W, sk, label, part_id, k=6):
    """Curve-point weights interpolated from the mesh's own weights (nearest vertices of the same part)."""
    from scipy.spatial import cKDTree

    ids = np.nonzero(label == part_id)[0]
    tree = cKDTree(V[ids])
    pts = curves.reshape(-1, 3)
    d, i = tree.query(pts, k=k)
    wd = 1.0 / np.maximum(d, 1e-4) ** 2
    wd /= wd.sum(axis=1, keepdims=True)
    Wp = np.einsum("pk,pkj->pj", wd, W[ids[i]])
    j, w = _top4(Wp)
    return j.reshape(curves.shape[:2] + (4,)), w.reshape(curves.shape[:2] + (4,))


def fit_report(body, V, body_faces, height) -> dict:
    """Distances between the MakeHuman body surface and the rest PDE surface (both ways)."""
    from ..transfer import closest_points

    P = body.rest_vertices()
    used = np.unique(body_faces)
    _, d_mesh_to_pde, _, _ = closest_points(P, body.faces, V[used])
    _, d_pde_to_mesh, _, _ = closest_points(V, body_faces, P)
    both = np.concatenate([d_mesh_to_pde, d_pde_to_mesh])

    def st(d):
        return {"mean_m": float(d.mean()), "p95_m": float(np.percentile(d, 95)), "max_m": float(d.max())}

    return {"height_m": float(height), "mean_rel": float(both.mean() / height),
            "p95_rel": float(np.percentile(both, 95) / height), "max_rel": float(both.max() / height),
            "mesh_to_pde": st(d_mesh_to_pde), "pde_to_mesh": st(d_pde_to_mesh)}


def pde_vertex_weights(body):
    """(V, 4) joints and weights for the PDE mesh's vertices: those of the nearest rest curve point of the same part."""
    from scipy.spatial import cKDTree

    rest = body.rest_vertices()
    J = np.zeros((len(rest), 4), np.int64)
    Wt = np.zeros((len(rest), 4))
    for i, p in enumerate(body.parts):
        sel = np.nonzero(body.part_of_vertex == i)[0]
        pts = body.rest_curves()[i].reshape(-1, 3)
        _, k = cKDTree(pts).query(rest[sel])
        J[sel] = p.joints.reshape(-1, 4)[k]
        Wt[sel] = p.weights.reshape(-1, 4)[k]
    return J, Wt


def target_skin_weights(body, binding):
    """(Vt, 4) joints and weights for a target bound to the PDE surface (the binding's blend of PDE-vertex weights)."""
    J, Wt = pde_vertex_weights(body)
    dense = np.zeros((len(J), body.skeleton.n_joints))
    np.add.at(dense, (np.repeat(np.arange(len(J)), 4), J.ravel()), Wt.ravel())
    Wtarget = binding.matrix @ dense
    return _top4(Wtarget)


def clothes_transfer_error(body, cycle, base_obj, fitting_path, skinning="lbs"):
    """Score the PDE-surface transfer onto a MakeHuman garment against its MHCLO ground truth.

    Ground truth: the full base mesh skinned (LBS, its own weights) by the same skeleton
    motion, then the garment evaluated on it from its ``.mhclo`` rows (offset scales
    measured at rest). Transfer: the garment at rest (the MHCLO on the rest base) bound
    to the rest PDE surface (:func:`pdeanim.transfer.bind_closest`) and moved by the PDE
    surface's displacements.

    Returns
    -------
    dict of errors in millimetres (mean, p95, max over frames and vertices), the garment's
    mean displacement (mm) for scale, and the frames (F, N, 3) of both.
    """
    from ..io.makehuman import evaluate_fitting, read_fitting
    from ..motion.skin import linear_blend_skinning
    from ..transfer import bind_closest

    rig = makehuman_rig(base_obj)
    fit = read_fitting(fitting_path)
    sk = body.skeleton
    G0 = sk.fk(sk.rest_rotations(1))[0]
    G = sk.fk(cycle.rotations, cycle.root_translation)
    base_t = linear_blend_skinning(rig["vertices"], rig["joints"], rig["weights"], G0, G)
    rest_suit = evaluate_fitting(fit, rig["vertices"], units="m")
    gt = np.stack([evaluate_fitting(fit, b, rig["vertices"], units="m") for b in base_t])
    frames = body.frames(cycle.rotations, cycle.root_translation, skinning)
    binding = bind_closest(body.rest_vertices(), body.faces, rest_suit)
    ours = binding.apply(frames)
    e = np.linalg.norm(ours - gt, axis=2) * 1000
    disp = np.linalg.norm(gt - rest_suit, axis=2) * 1000
    return {"mean_mm": float(e.mean()), "p95_mm": float(np.percentile(e, 95)), "max_mm": float(e.max()),
            "garment_displacement_mean_mm": float(disp.mean()), "vertices": int(len(rest_suit)),
            "frames": int(len(frames)), "ours": ours, "ground_truth": gt}
