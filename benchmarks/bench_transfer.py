"""Benchmark: fit, bind and per-frame transfer for Blub targets of about 1k, 10k and 100k vertices.

Run:  .venv/bin/python benchmarks/bench_transfer.py [--repeats N]

For each target (blub_low 945 v, blub 10,786 v, blub subdivided to ~100k v):
* fit      — ``fit_mesh`` without the error report (load, weld, align, slice, chain);
* bind     — ``bind_closest`` (plain, and with the fish harmonic far field ``FISH_FAR``) and
             ``bind_nearest`` of the target to the PDE surface fitted to Blub (41 x 41 grid per
             patch, 12,762 vertices), with the fish axial weight;
* frame    — one frame of ``Binding.apply`` (a sparse product and the add), per method.

Medians of ``--repeats`` runs; a table on stdout and JSON in benchmarks/results/transfer.json.
Targets on the reference machine (2-core CPU): bind <= 1 s and frame <= 5 ms at 100k vertices.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data" / "fish"
OUT = ROOT / "benchmarks" / "results" / "transfer.json"


def _median_time(fn, repeats):
    times = []
    result = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), result


def subdivided_blub(target=100_000):
    """Blub split until it has about ``target`` vertices (edge-length bisection on subdivide_to_size)."""
    import trimesh

    from pdeanim.extract.load import LoadedMesh, load_mesh

    m = load_mesh(DATA / "blub.obj")
    lo, hi = 0.002, 0.05
    best = None
    for _ in range(14):
        mid = np.sqrt(lo * hi)
        v, f = trimesh.remesh.subdivide_to_size(m.vertices, m.faces, max_edge=mid)
        best = (v, f) if best is None or abs(len(v) - target) < abs(len(best[0]) - target) else best
        if len(v) > target:
            lo = mid
        else:
            hi = mid
        if abs(len(v) - target) < 0.03 * target:
            break
    return LoadedMesh(np.asarray(best[0]), np.asarray(best[1]), "blub (subdivided)")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    if not DATA.exists():
        raise SystemExit(f"test data not found: {DATA}")
    from pdeanim.extract.fit import fit_mesh
    from pdeanim.extract.load import load_mesh
    from pdeanim.transfer import FISH_AXIAL_WEIGHT, FISH_FAR, bind_closest, bind_nearest

    targets = [("1k", load_mesh(DATA / "blub_low.obj")), ("10k", load_mesh(DATA / "blub.obj")),
               ("100k", subdivided_blub())]
    ref = fit_mesh(DATA / "blub.obj", report=False)
    sv, sf = ref.surface_mesh()
    rows = []
    for label, mesh in targets:
        r = max(1, args.repeats if len(mesh.vertices) < 50_000 else max(3, args.repeats // 2))
        t_fit, _ = _median_time(lambda: fit_mesh(mesh, report=False), r)
        row = {"target": label, "vertices": int(len(mesh.vertices)), "faces": int(len(mesh.faces)),
               "fit_s": t_fit, "source_vertices": int(len(sv))}
        frame = sv + np.random.default_rng(0).normal(0, 0.01, sv.shape)
        for name, binder in (("closest", lambda: bind_closest(sv, sf, mesh.vertices, ref.alignment,
                                                              axial_weight=FISH_AXIAL_WEIGHT)),
                             ("closest_far", lambda: bind_closest(sv, sf, mesh.vertices, ref.alignment,
                                                                  axial_weight=FISH_AXIAL_WEIGHT,
                                                                  target_faces=mesh.faces, far=FISH_FAR)),
                             ("nearest", lambda: bind_nearest(sv, mesh.vertices, ref.alignment,
                                                              axial_weight=FISH_AXIAL_WEIGHT))):
            t_bind, b = _median_time(binder, r)
            b.apply(frame[None])  # builds the sparse matrix once
            t_frame, _ = _median_time(lambda: b.apply(frame[None]), max(10, 4 * r))
            row[f"bind_{name}_s"] = t_bind
            row[f"frame_{name}_ms"] = t_frame * 1e3
        rows.append(row)
        print(f"{label:>5} {row['vertices']:>7} v | fit {t_fit:6.3f} s | bind closest {row['bind_closest_s']:6.3f} s"
              f" +far {row['bind_closest_far_s']:6.3f} s nearest {row['bind_nearest_s']:6.3f} s | frame closest "
              f"{row['frame_closest_ms']:6.2f} ms +far {row['frame_closest_far_ms']:6.2f} ms"
              f" nearest {row['frame_nearest_ms']:6.2f} ms", flush=True)
    OUT.parent.mkdir(parents=True, exist_ok=True)
    result = {"benchmark": "transfer", "machine": platform.processor() or platform.machine(),
              "python": platform.python_version(), "repeats": args.repeats, "rows": rows,
              "targets": {"bind_100k_s": 1.0, "frame_100k_ms": 5.0}}
    OUT.write_text(json.dumps(result, indent=1))
    print(f"wrote {OUT.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
