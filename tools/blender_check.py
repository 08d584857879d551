"""Import pdeanim exports into Blender (``bpy``) and compare the evaluated vertices with the frames.

Run with the Python of the Blender virtual environment (``bpy`` 5.0.1 pins numpy < 2, so it
cannot share pdeanim's environment; this script imports only the standard library, numpy and
bpy, never pdeanim)::

    .venv-blender/bin/python tools/blender_check.py --frames X.npy --glb X.glb \\
        [--pc2 X.pc2] [--mdd X.mdd] [--obj X.obj] [--normals N.npy] [--fps FPS] [--json OUT.json]
        [--tolerance 1e-6] [--no-default-scene]

``--frames`` holds the expected (F, V, 3) frames on [0, T) in glTF axes (Y up), as a ``.npy``
array or a pdeanim ``.npz`` archive (its ``frames``). What is checked:

* ``glb``: ``import_scene.gltf`` into a scene whose frame rate is the file's (read from
  ``scenes[0].extras.pdeanim.fps``, else from the key times), then at every key k = 0..F
  (F + 1 keys, the last the closing key = frame 0) ``scene.frame_set`` and the evaluated
  mesh (shape keys applied, ``matrix_world`` applied, Blender's Z-up turned back into glTF's
  Y-up: glTF (x, y, z) = Blender (x, z, -y)) against frame k mod F. Also the mid-points
  k + 1/2 against the mean of frames k and k+1 mod F (LINEAR keys; the last segment is
  the wrap F-1 -> 0), and that the importer put key k at scene frame k.
  A skinned .glb (armature) is checked at the keys only (its vertices are not linear
  between keys).
* ``glb_default_scene``: the same in Blender's default 24 fps scene, as a user who just
  opens the file gets it: the importer puts time t at frame t x 24, so the keys are
  evaluated at (sub)frames k x 24 / fps.
* ``pc2`` / ``mdd``: ``wm.obj_import`` of the frame-0 OBJ (default axes: the OBJ's Y-up
  becomes a +90 degree X rotation in ``matrix_world``, the vertices stay as written), a
  MESH_CACHE modifier on the cache, frame_start 0, then frames k = 0..F-1 against frame k,
  and frame F (past the last sample) reported as ``after_end``.
* with ``--normals`` (F, V, 3): the angle between Blender's evaluated corner normals and
  these at every .glb key, for information only (Blender turns the glTF NORMAL into custom
  normals of the base mesh and drops the NORMAL morph deltas).

Writes one JSON report (``--json``) and prints a summary. Exit status 0 when every max
error <= tolerance x L (L = largest bounding-box extent of frame 0), 1 when not, 2 for bad
usage or an unreadable file.
"""

from __future__ import annotations

import argparse
import json
import math
import struct
import sys
from pathlib import Path

import numpy as np

try:
    import bpy
except ImportError as exc:  # the caller (tests, make blender-check) turns this into a skip
    print(f"blender_check: cannot import bpy ({exc}); use the Python of .venv-blender "
          "(python3.11 -m venv .venv-blender && .venv-blender/bin/pip install bpy==5.0.1)", file=sys.stderr)
    sys.exit(3)

AXES = "glTF (x, y, z) = Blender (x, z, -y)"


class CheckError(Exception):
    """A bad input file or argument: reported on stderr, exit status 2."""


# --------------------------------------------------------------------------- inputs

def load_frames(path: Path) -> np.ndarray:
    try:
        if path.suffix == ".npz":
            with np.load(path, allow_pickle=False) as data:
                if "frames" not in data:
                    raise CheckError(f"{path}: a pdeanim .npz archive needs a 'frames' array; "
                                     f"it has {sorted(data.files)}")
                frames = np.asarray(data["frames"], dtype=float)
        else:
            frames = np.asarray(np.load(path, allow_pickle=False), dtype=float)
    except FileNotFoundError:
        raise CheckError(f"{path}: no such file") from None
    except ValueError as exc:
        raise CheckError(f"{path}: not a numpy .npy/.npz file ({exc})") from None
    if frames.ndim != 3 or frames.shape[2] != 3 or frames.shape[0] < 1:
        raise CheckError(f"{path}: frames must have shape (F, V, 3), got {frames.shape}")
    return frames


def glb_json(path: Path) -> dict:
    """The JSON chunk of a .glb (or the whole .gltf)."""
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise CheckError(f"{path}: no such file") from None
    if raw[:4] != b"glTF":
        try:
            return json.loads(raw.decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError):
            raise CheckError(f"{path}: neither a GLB (magic 'glTF') nor glTF JSON") from None
    if len(raw) < 20:
        raise CheckError(f"{path}: truncated GLB ({len(raw)} bytes)")
    length, kind = struct.unpack_from("<II", raw, 12)
    if kind != 0x4E4F534A:
        raise CheckError(f"{path}: the first GLB chunk is not JSON")
    return json.loads(raw[20:20 + length].decode("utf-8"))


def file_fps(gltf: dict, path: Path) -> float:
    """The frame rate of a pdeanim morph .glb: its extras, else (keys - 1) / last key time."""
    try:
        return float(gltf["scenes"][0]["extras"]["pdeanim"]["fps"])
    except (KeyError, IndexError, TypeError, ValueError):
        pass
    try:
        acc = gltf["accessors"][gltf["animations"][0]["samplers"][0]["input"]]
        return (acc["count"] - 1) / float(acc["max"][0])
    except (KeyError, IndexError, TypeError, ZeroDivisionError):
        raise CheckError(f"{path}: no fps in scenes[0].extras.pdeanim and no animation keys to infer it; "
                         "pass --fps") from None


# --------------------------------------------------------------------------- Blender helpers

def reset_scene(fps: float) -> "bpy.types.Scene":
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    # Blender's glTF importer maps t -> t * render.fps * render.fps_base (sic, add-on 5.0.1),
    # so keep fps_base = 1 and an integer rate; a non-integer file rate is handled through
    # the key frames read back from the action.
    scene.render.fps = max(1, int(round(fps)))
    scene.render.fps_base = 1.0
    return scene


def mesh_objects() -> list:
    """The imported mesh objects; the glTF importer's bone-shape helper (its 'Icosphere' in the
    collection 'glTF_not_exported') is not one of the file's."""
    return [ob for ob in bpy.data.objects if ob.type == "MESH"
            and not any(c.name.startswith("glTF_not_exported") for c in ob.users_collection)]


def evaluated_vertices(ob) -> np.ndarray:
    """(V, 3) float64 world positions of the evaluated mesh, in glTF axes (Y up)."""
    depsgraph = bpy.context.evaluated_depsgraph_get()
    ev = ob.evaluated_get(depsgraph)
    me = ev.to_mesh()
    try:
        co = np.empty(3 * len(me.vertices), dtype=np.float32)
        me.vertices.foreach_get("co", co)
    finally:
        ev.to_mesh_clear()
    m = np.array(ev.matrix_world, dtype=float)
    b = co.reshape(-1, 3).astype(float) @ m[:3, :3].T + m[:3, 3]
    return np.stack([b[:, 0], b[:, 2], -b[:, 1]], axis=1)


def set_frame(scene, frame: float) -> None:
    whole = math.floor(frame + 1e-9)
    sub = frame - whole
    scene.frame_set(int(whole), subframe=max(0.0, min(sub, 0.999999)))


def action_fcurves(action) -> list:
    """F-curves of an action: Blender >= 4.4 layered actions (layers/strips/channelbags) or legacy."""
    if hasattr(action, "layers"):
        out = []
        for layer in action.layers:
            for strip in layer.strips:
                for bag in getattr(strip, "channelbags", []):
                    out.extend(bag.fcurves)
        if out:
            return out
    return list(getattr(action, "fcurves", []))


def corner_normal_angles(ob, want: np.ndarray) -> np.ndarray:
    """(corners,) angle in degrees between Blender's evaluated corner normals and ``want`` (V, 3)."""
    depsgraph = bpy.context.evaluated_depsgraph_get()
    ev = ob.evaluated_get(depsgraph)
    me = ev.to_mesh()
    try:
        n = np.empty(3 * len(me.corner_normals), dtype=np.float32)
        me.corner_normals.foreach_get("vector", n)
        vi = np.empty(len(me.loops), dtype=np.int32)
        me.loops.foreach_get("vertex_index", vi)
    finally:
        ev.to_mesh_clear()
    m = np.array(ev.matrix_world, dtype=float)[:3, :3]
    b = n.reshape(-1, 3).astype(float) @ np.linalg.inv(m)  # normals transform by the inverse transpose
    b /= np.linalg.norm(b, axis=1, keepdims=True)
    g = np.stack([b[:, 0], b[:, 2], -b[:, 1]], axis=1)
    w = want[vi] / np.linalg.norm(want[vi], axis=1, keepdims=True)
    return np.degrees(np.arccos(np.clip(np.sum(g * w, axis=1), -1.0, 1.0)))


def diagnose(got: np.ndarray, want: np.ndarray) -> dict:
    """Why frame 0 differs: vertex order (same point set) or axes (the raw Blender axes fit)?"""
    out = {}
    if got.shape != want.shape:
        return out
    key = lambda a: a[np.lexsort(np.round(a, 5).T[::-1])]  # noqa: E731
    out["same_points_other_order_error"] = float(np.abs(key(got) - key(want)).max())
    raw = np.stack([got[:, 0], -got[:, 2], got[:, 1]], axis=1)  # back to Blender's own axes
    out["blender_axes_error"] = float(np.abs(raw - want).max())
    return out


def compare(got: np.ndarray, want: np.ndarray) -> float:
    if got.shape != want.shape:
        raise CheckError(f"Blender's mesh has {len(got)} vertices, the frames {len(want)}")
    return float(np.abs(got - want).max())


# --------------------------------------------------------------------------- checks

def check_glb(path: Path, frames: np.ndarray, fps: float, scene_fps: float | None,
              normals: np.ndarray | None = None) -> dict:
    """Import the .glb into a scene at ``scene_fps`` (None: Blender's default 24) and compare."""
    F, V = frames.shape[:2]
    if scene_fps is None:
        bpy.ops.wm.read_factory_settings(use_empty=True)
        scene = bpy.context.scene
    else:
        scene = reset_scene(scene_fps)
    rate = scene.render.fps * scene.render.fps_base  # what the importer multiplies t by
    bpy.ops.import_scene.gltf(filepath=str(path), merge_vertices=False)
    obs = mesh_objects()
    report = {"file": str(path), "file_fps": fps, "scene_fps": scene.render.fps / scene.render.fps_base,
              "mesh_objects": len(obs), "scene_frame_range": [scene.frame_start, scene.frame_end]}
    if len(obs) != 1:
        raise CheckError(f"{path}: Blender made {len(obs)} mesh objects, expected 1")
    ob = obs[0]
    report["blender_vertices"] = len(ob.data.vertices)
    if len(ob.data.vertices) != V:
        raise CheckError(f"{path}: Blender imported {len(ob.data.vertices)} vertices, the frames have {V} "
                         "(the importer drops vertices that no triangle uses)")
    keys = ob.data.shape_keys
    armatures = [o for o in bpy.data.objects if o.type == "ARMATURE"]
    report["shape_keys"] = 0 if keys is None else len(keys.key_blocks) - 1
    report["kind"] = "morph" if report["shape_keys"] else ("skin" if armatures else "static")
    if armatures:
        report["bones"] = sum(len(a.data.bones) for a in armatures)
    expected_frames = np.arange(F + 1) / fps * rate
    if F > 1:
        actions = list(bpy.data.actions)
        if not actions:
            raise CheckError(f"{path}: Blender found no animation (no action) in a file of {F} frames")
        report["actions"] = [a.name for a in actions]
        report["action_frame_range"] = [float(min(a.frame_range[0] for a in actions)),
                                        float(max(a.frame_range[1] for a in actions))]
        fcurves = [fc for a in actions for fc in action_fcurves(a)]
        report["fcurves"] = len(fcurves)
        key_frames = np.unique(np.round(np.concatenate(
            [[kp.co[0] for kp in fc.keyframe_points] for fc in fcurves]), 4))
        report["keys"] = int(len(key_frames))
        report["interpolations"] = sorted({kp.interpolation for fc in fcurves for kp in fc.keyframe_points})
        if len(key_frames) == F + 1:
            report["key_timing_error_frames"] = float(np.abs(key_frames - expected_frames).max())
        else:
            report["key_timing_error_frames"] = None
    errs, errs32, mids, nrm = [], [], [], []
    frames32 = frames.astype(np.float32).astype(float)  # what the file stores
    for k in range(F + 1):
        set_frame(scene, expected_frames[k])
        got = evaluated_vertices(ob)
        if k == 0:
            report["frame0_diagnosis"] = diagnose(got, frames[0])
        errs.append(compare(got, frames[k % F]))
        errs32.append(compare(got, frames32[k % F]))
        if normals is not None:
            ang = corner_normal_angles(ob, normals[k % F])
            nrm.append([float(ang.max()), float(np.percentile(ang, 99)), float(np.median(ang)),
                        float(np.mean(ang > 2.0))])
    if F > 1 and report["kind"] == "morph":  # morph positions are linear between keys; a skin's are not
        for k in range(F):
            set_frame(scene, 0.5 * (expected_frames[k] + expected_frames[k + 1]))
            mids.append(compare(evaluated_vertices(ob), 0.5 * (frames[k] + frames[(k + 1) % F])))
    if F > 1:  # past the closing key the F-curves hold it (constant extrapolation): frame 0
        set_frame(scene, expected_frames[F] + 0.5 * expected_frames[F // 2])
        report["after_end"] = {"frame": float(expected_frames[F] + 0.5 * expected_frames[F // 2]),
                               "error_vs_frame0": compare(evaluated_vertices(ob), frames[0])}
    report["max_error_per_frame"] = errs
    report["max_error"] = max(errs)
    report["max_error_vs_float32_frames"] = max(errs32)
    report["closing_key_error"] = errs[-1]
    if normals is not None:  # informational: shading, not part of the pass/fail
        a = np.array(nrm)
        report["normals_deg"] = {"per_key_max_p99_median_fraction_over_2deg": nrm,
                                 "max": float(a[:, 0].max()), "p99": float(a[:, 1].max()),
                                 "median": float(a[:, 2].max()), "fraction_over_2deg": float(a[:, 3].max())}
    report["midpoint_max_error_per_segment"] = mids
    report["midpoint_max_error"] = max(mids) if mids else None
    return report


def check_cache(kind: str, cache: Path, obj: Path, frames: np.ndarray, fps: float) -> dict:
    """OBJ (frame 0) + MESH_CACHE modifier reading ``cache`` (kind 'PC2' or 'MDD')."""
    F, V = frames.shape[:2]
    for p in (cache, obj):
        if not p.exists():
            raise CheckError(f"{p}: no such file")
    scene = reset_scene(fps)
    bpy.ops.wm.obj_import(filepath=str(obj))
    obs = mesh_objects()
    report = {"file": str(cache), "obj": str(obj), "mesh_objects": len(obs),
              "scene_fps": scene.render.fps / scene.render.fps_base}
    if len(obs) != 1:
        raise CheckError(f"{obj}: Blender made {len(obs)} mesh objects, expected 1")
    ob = obs[0]
    report["blender_vertices"] = len(ob.data.vertices)
    if len(ob.data.vertices) != V:
        raise CheckError(f"{obj}: Blender imported {len(ob.data.vertices)} vertices, the frames have {V}")
    got = evaluated_vertices(ob)
    report["obj_error"] = compare(got, frames[0])
    report["frame0_diagnosis"] = diagnose(got, frames[0])
    mod = ob.modifiers.new("pdeanim_cache", "MESH_CACHE")
    mod.cache_format = kind
    mod.filepath = str(cache)
    mod.frame_start = 0.0
    mod.time_mode = "FRAME"
    mod.play_mode = "SCENE"
    report["modifier"] = {"cache_format": mod.cache_format, "time_mode": mod.time_mode,
                          "play_mode": mod.play_mode, "frame_start": mod.frame_start,
                          "forward_axis": mod.forward_axis, "up_axis": mod.up_axis,
                          "interpolation": mod.interpolation}
    errs, errs32, mids = [], [], []
    frames32 = frames.astype(np.float32).astype(float)
    for k in range(F):
        set_frame(scene, k)
        got = evaluated_vertices(ob)
        errs.append(compare(got, frames[k]))
        errs32.append(compare(got, frames32[k]))
    for k in range(F - 1):
        set_frame(scene, k + 0.5)
        mids.append(compare(evaluated_vertices(ob), 0.5 * (frames[k] + frames[k + 1])))
    set_frame(scene, F)
    after = evaluated_vertices(ob)
    report["after_end"] = {"frame": F, "error_vs_frame0": compare(after, frames[0]),
                           "error_vs_last_frame": compare(after, frames[F - 1])}
    report["max_error_per_frame"] = errs
    report["max_error"] = max(errs)
    report["max_error_vs_float32_frames"] = max(errs32)
    report["midpoint_max_error"] = max(mids) if mids else 0.0
    return report


# --------------------------------------------------------------------------- main

def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="blender_check.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--frames", required=True, type=Path, help="expected (F, V, 3) frames: .npy, or a pdeanim .npz")
    p.add_argument("--glb", type=Path, help="morph-target .glb (or .gltf) to import")
    p.add_argument("--pc2", type=Path, help="PC2 point cache (needs --obj)")
    p.add_argument("--mdd", type=Path, help="MDD point cache (needs --obj)")
    p.add_argument("--obj", type=Path, help="frame-0 OBJ that goes with --pc2/--mdd")
    p.add_argument("--normals", type=Path,
                   help="(F, V, 3) expected vertex normals (.npy): report the angle of Blender's corner normals "
                        "to them at every .glb key (informational)")
    p.add_argument("--fps", type=float, help="frame rate (default: the .glb's, else 24)")
    p.add_argument("--json", type=Path, help="write the full report here")
    p.add_argument("--tolerance", type=float, default=1e-6,
                   help="allowed max error as a fraction of L, the largest extent of frame 0 (default 1e-6)")
    p.add_argument("--no-default-scene", action="store_true",
                   help="skip the extra .glb import into Blender's default 24 fps scene")
    args = p.parse_args(argv)
    if args.glb is None and args.pc2 is None and args.mdd is None:
        p.error("give at least one of --glb, --pc2, --mdd")
    if (args.pc2 or args.mdd) and args.obj is None:
        p.error("--pc2/--mdd need --obj (the frame-0 mesh written beside the cache)")
    try:
        frames = load_frames(args.frames)
        fps = args.fps
        if fps is None:
            fps = file_fps(glb_json(args.glb), args.glb) if args.glb else 24.0
        if not (math.isfinite(fps) and fps > 0):
            raise CheckError(f"--fps must be a positive number, got {fps}")
        size = float(np.ptp(frames[0], axis=0).max())
        report = {"blender": bpy.app.version_string, "numpy": np.__version__, "axes": AXES,
                  "frames": int(frames.shape[0]), "vertices": int(frames.shape[1]), "fps": fps,
                  "size_L": size, "tolerance": args.tolerance, "checks": {}}
        normals = None
        if args.normals is not None:
            normals = load_frames(args.normals)
            if normals.shape != frames.shape:
                raise CheckError(f"{args.normals}: normals must have the frames' shape {frames.shape}, "
                                 f"got {normals.shape}")
        if args.glb:
            report["checks"]["glb"] = check_glb(args.glb, frames, fps, fps, normals)
            if not args.no_default_scene:
                report["checks"]["glb_default_scene"] = check_glb(args.glb, frames, fps, None)
        if args.pc2:
            report["checks"]["pc2"] = check_cache("PC2", args.pc2, args.obj, frames, fps)
        if args.mdd:
            report["checks"]["mdd"] = check_cache("MDD", args.mdd, args.obj, frames, fps)
    except CheckError as exc:
        print(f"blender_check: {exc}", file=sys.stderr)
        return 2
    limit = args.tolerance * size
    ok = True
    print(f"Blender {report['blender']}: {report['frames']} frames x {report['vertices']} vertices, "
          f"fps {fps:g}, L = {size:.6g}, limit {limit:.3g}")
    for name, r in report["checks"].items():
        mid = r["midpoint_max_error"]
        mid_text = "-" if mid is None else f"{mid:.3g}"
        worst = max(r["max_error"], mid or 0.0)
        passed = worst <= limit
        ok &= passed
        extra = ""
        if "closing_key_error" in r:
            extra = f", closing key {r['closing_key_error']:.3g}, key timing {r.get('key_timing_error_frames')}"
        if "after_end" in r and "closing_key_error" not in r:
            extra = f", frame F shows frame F-1 ({r['after_end']['error_vs_last_frame']:.3g})"
        if "normals_deg" in r:
            nd = r["normals_deg"]
            extra += (f"; normals vs ours: median {nd['median']:.3g} deg, p99 {nd['p99']:.3g}, "
                      f"max {nd['max']:.3g}, {100 * nd['fraction_over_2deg']:.2g} % of corners > 2 deg")
        print(f"  {name:18s} max {r['max_error']:.3g} (= {r['max_error'] / size:.3g} L), "
              f"mid-frames {mid_text}{extra}  {'ok' if passed else 'FAIL'}")
    report["passed"] = bool(ok)
    if args.json:
        args.json.write_text(json.dumps(report, indent=1))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
