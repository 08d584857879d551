"""Benchmark of the walking pipeline (issue 5): time per full-body frame.

Rows (medians of repeated runs, one frame at a time, as an interactive player would):

* mannequin at 41x41 per patch: skeleton FK, curve skinning (LBS / DQS), every PDE
  patch regenerated from its moved curves (limbs re-blended on the moved torso),
  mesh vertices gathered — target >= 100 frames per second;
* the same split into its stages;
* the MakeHuman PDE body (``pdeanim.extract.human``) at 41x41 per patch, when the
  test data is present;
* comparator: linear-blend skinning of the full 19,158-vertex MakeHuman base mesh
  with its own weights (default_weights.mhw), when the test data is present.

    python benchmarks/bench_walk.py
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import median_time, report  # noqa: E402

from pdeanim.motion.gait import gait_cycle  # noqa: E402
from pdeanim.motion.skin import linear_blend_skinning  # noqa: E402
from pdeanim.shapes.human import mannequin  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
HUMAN = ROOT.parent / "shared" / "data" / "human"


def frame_fn(body, cyc, skinning):
    state = {"k": 0}

    def one():
        k = state["k"] = (state["k"] + 1) % cyc.frames
        body.frames(cyc.rotations[k:k + 1], cyc.root_translation[k:k + 1], skinning)
    return one


def row(name, sec, vertices, note=""):
    return {"case": name, "ms_per_frame": round(1000 * sec, 3), "frames_per_s": round(1.0 / sec, 1),
            "vertices": vertices, "note": note}


def main():
    rows = []
    body = mannequin(grid=(41, 41))
    cyc = gait_cycle("walk", 48, skeleton=body.skeleton, in_place=False)
    patches = sum(p.n_patches for p in body.parts)
    for sk in ("lbs", "dqs"):
        t = median_time(frame_fn(body, cyc, sk), repeat=7)
        rows.append(row(f"mannequin 41x41, {sk}", t, body.n_vertices, f"{patches} patches, whole pipeline"))
    # stages
    R, T = cyc.rotations[:1], cyc.root_translation[:1]
    M = body.skin_matrices(R, T)
    rows.append(row("  stage: skeleton FK", median_time(lambda: body.skin_matrices(R, T)), 0))
    rows.append(row("  stage: curve skinning (LBS)", median_time(lambda: body.skinned_curves(M, "lbs")), 0,
                    f"{len(body._rest_points)} curve points"))
    pts = body.skinned_curves(M, "lbs")[0]
    curves = body.frame_curves(pts)
    rows.append(row("  stage: PDE regeneration", median_time(lambda: body._solve_flat(body.frame_curves(pts))),
                    0, "batched spectral solve + blends"))
    X = body._solve_flat(curves)
    rows.append(row("  stage: mesh gather", median_time(lambda: X.reshape(-1, 3)[body._flat_take]), body.n_vertices))
    extra = {}
    base = HUMAN / "base.obj"
    if base.exists():
        from pdeanim.extract.human import makehuman_body, makehuman_rig

        mh, fit = makehuman_body(base, grid=(41, 41))
        mcyc = gait_cycle("walk", 48, skeleton=mh.skeleton, in_place=False)
        t = median_time(frame_fn(mh, mcyc, "lbs"), repeat=7)
        rows.append(row("MakeHuman PDE body 41x41, lbs", t, mh.n_vertices,
                        f"{sum(p.n_patches for p in mh.parts)} patches"))
        rig = makehuman_rig(base)
        G = mh.skeleton.fk(mcyc.rotations, mcyc.root_translation)
        G0 = mh.skeleton.fk(mh.skeleton.rest_rotations(1))[0]
        state = {"k": 0}

        def lbs_mesh():
            k = state["k"] = (state["k"] + 1) % mcyc.frames
            linear_blend_skinning(rig["vertices"], rig["joints"], rig["weights"], G0, G[k:k + 1])
        t = median_time(lbs_mesh, repeat=7)
        rows.append(row("comparator: LBS of the MakeHuman mesh", t, len(rig["vertices"]),
                        "19,158 vertices, default_weights.mhw"))
        extra["makehuman_fit"] = fit
    else:
        print(f"(MakeHuman rows skipped: {base} is absent)")
    report("bench_walk", rows, ["case", "ms_per_frame", "frames_per_s", "vertices", "note"], extra)


if __name__ == "__main__":
    main()
