"""Benchmark of the fish swimming cycles (issue 3 targets on the project's 2-core machine).

Rows:

* one fish with fins at 41 x 41 per patch: frames per second of the whole per-frame
  path (spine state, body moved around it with no PDE re-solve, every fin re-solved
  from its four curves, vertices gathered); target >= 1,000 fps;
* cost per frame against the grid (21 to 161 per patch);
* a school of 100 fish, each with its own phase and speed: (a) evaluated exactly by
  :class:`pdeanim.motion.school.School` (vertex-major buffer, one batched spectral fin
  solve for all fish), with its error against (b); (b) the previous exact path,
  ``FishRig.frames`` at the 100 fish times; (c) from a precomputed table of the cycle
  looked up by phase (linear between table entries, float32), with its error against (b);
  target >= 24 school frames per second;
* the comparator the paper argues against: a Tu-Terzopoulos spring-mass fish
  (benchmarks/tu_terzopoulos.py: 23 masses, 91 springs, semi-implicit Euler, 69 ODEs)
  with its cost per frame, its own seam error and length drift over a cycle.

Medians of repeated runs; JSON in benchmarks/results/bench_swim.json.

    python benchmarks/bench_swim.py [--quick]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import median_time, report  # noqa: E402

import tu_terzopoulos  # noqa: E402

from pdeanim.motion.school import School  # noqa: E402
from pdeanim.motion.swim import FishRig, SwimOptions  # noqa: E402

SPECIES = "trout"


def one_fish(grid=(41, 41), species=SPECIES, repeat=7):
    rig = FishRig(species, SwimOptions(grid=grid))
    t = rig.plan.times()
    sec = median_time(lambda: rig.frames(t), repeat=repeat)
    per = sec / len(t)
    # the body alone (no fins) for the break-down
    fins, rig.fins = rig.fins, []
    saved = rig._part_take
    rig._part_take = saved[:1]
    body_only = median_time(lambda: rig._raw_frames(t), repeat=repeat) / len(t)
    rig.fins, rig._part_take = fins, saved
    return rig, per, body_only


def school(rig, n_fish=100, table_size=240, seed=0):
    """Seconds per school frame: exact (pdeanim.motion.school.School, every fish at its own time),
    the previous exact path (FishRig.frames over the 100 fish times), and by phase-table lookup."""
    rng = np.random.default_rng(seed)
    T = rig.plan.period
    phase = rng.uniform(0, T, n_fish)  # own phase (seconds into the cycle)
    speed = rng.uniform(0.5, 1.5, n_fish)  # own speed: 50-150 % playback rate (phase accumulates)
    offsets = rng.uniform(-3, 3, (n_fish, 3))
    fish = School(rig, phase, speed, offsets)
    out = fish.empty()  # vertex-major (V, n, 3) buffer, reused frame after frame

    def fish_times(k):
        return fish.times(k / rig.plan.fps)

    def exact(k):
        return fish.frame(k / rig.plan.fps, out=out)

    def previous(k):  # the batched single-rig path this replaces
        X, _ = rig.frames(fish_times(k))
        X += offsets[:, None, :]
        return X

    table, _ = rig.frames(np.arange(table_size) * T / table_size)
    table = table.astype(np.float32)
    step = (np.roll(table, -1, axis=0) - table).astype(np.float32)
    buf = np.empty((n_fish,) + table.shape[1:], dtype=np.float32)

    off32 = offsets.astype(np.float32)

    def lookup(k):
        out = buf
        u = fish_times(k) / T * table_size
        i = np.floor(u).astype(int) % table_size
        w = (u - np.floor(u)).astype(np.float32)
        for f in range(n_fish):  # fish by fish: no school-sized temporaries, each fish stays in cache
            np.multiply(step[i[f]], w[f], out=out[f])
            out[f] += table[i[f]]
            out[f] += off32[f]
        return out

    t_exact = median_time(lambda: exact(7), repeat=15, number=1)
    t_prev = median_time(lambda: previous(7), repeat=5, number=1)
    t_lookup = median_time(lambda: lookup(7), repeat=7)
    c_exact = cpu_time(lambda: exact(7), repeat=15)
    c_prev = cpu_time(lambda: previous(7), repeat=5)
    c_lookup = cpu_time(lambda: lookup(7), repeat=7)
    err = max(float(np.max(np.linalg.norm(lookup(k) - previous(k), axis=-1))) for k in (3, 11))
    # the School is exact: its frames against the single-rig frames, every fish
    exact_err = max(float(np.max(np.abs(exact(k) - previous(k)))) for k in (3, 11))
    return {"exact_s": t_exact, "previous_exact_s": t_prev, "lookup_s": t_lookup, "lookup_error_L": err,
            "exact_error_L": exact_err, "exact_cpu_s": c_exact, "previous_exact_cpu_s": c_prev,
            "lookup_cpu_s": c_lookup}


def cpu_time(fn, repeat=15):
    """Median CPU seconds of fn (less sensitive than wall time to other jobs on a busy machine)."""
    import time

    fn()
    runs = []
    for _ in range(repeat):
        t = time.process_time()
        fn()
        runs.append(time.process_time() - t)
    return float(np.median(runs))


def main(quick=False):
    import os

    rows = []
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    rig, per, body_only = one_fish()
    t = rig.plan.times()
    per_cpu = cpu_time(lambda: rig.frames(t)) / len(t)
    n_fins = len(rig.fins)
    rows.append({"case": f"one {SPECIES} + {n_fins} fins, 41x41 per patch", "vertices": len(rig.part),
                 "ms_per_frame": round(per * 1e3, 3), "frames_per_s": round(1 / per),
                 "cpu_ms_per_frame": round(per_cpu * 1e3, 3), "target": ">= 1000 fps"})
    rows.append({"case": "  of which body only (no PDE re-solve)", "vertices": int(np.sum(rig.part == 0)),
                 "ms_per_frame": round(body_only * 1e3, 3), "frames_per_s": round(1 / body_only), "target": ""})
    grids = (21, 41, 81) if quick else (21, 41, 81, 121, 161)
    scaling = []
    for g in grids:
        r, p, _ = one_fish((g, g), repeat=3 if g > 81 else 5)
        tg = r.plan.times()
        pc = cpu_time(lambda: r.frames(tg), repeat=3 if g > 81 else 7) / len(tg)
        scaling.append({"grid": f"{g}x{g}", "vertices": len(r.part), "ms_per_frame": p * 1e3, "cpu_ms_per_frame": pc * 1e3})
        rows.append({"case": f"grid {g}x{g} per patch", "vertices": len(r.part), "ms_per_frame": round(p * 1e3, 3),
                     "frames_per_s": round(1 / p), "cpu_ms_per_frame": round(pc * 1e3, 3), "target": ""})
    schools = {}
    for g in ((41, 41), (21, 21)):
        r = rig if g == (41, 41) else FishRig(SPECIES, SwimOptions(grid=g))
        res = school(r)
        schools[f"{g[0]}x{g[1]}"] = res
        rows.append({"case": f"school of 100 (own phase + speed), {g[0]}x{g[1]}, exact (School)",
                     "vertices": 100 * len(r.part), "ms_per_frame": round(res["exact_s"] * 1e3, 1),
                     "frames_per_s": round(1 / res["exact_s"], 1),
                     "cpu_ms_per_frame": round(res["exact_cpu_s"] * 1e3, 1),
                     "target": f">= 24 fps; float64, vertex-major, error {res['exact_error_L']:.0e} L"})
        rows.append({"case": f"school of 100, {g[0]}x{g[1]}, exact via FishRig.frames (previous)",
                     "vertices": 100 * len(r.part), "ms_per_frame": round(res["previous_exact_s"] * 1e3, 1),
                     "frames_per_s": round(1 / res["previous_exact_s"], 1),
                     "cpu_ms_per_frame": round(res["previous_exact_cpu_s"] * 1e3, 1), "target": ""})
        rows.append({"case": f"school of 100, {g[0]}x{g[1]}, phase table (240) lookup", "vertices": 100 * len(r.part),
                     "ms_per_frame": round(res["lookup_s"] * 1e3, 1), "frames_per_s": round(1 / res["lookup_s"], 1),
                     "cpu_ms_per_frame": round(res["lookup_cpu_s"] * 1e3, 1),
                     "target": f">= 24 fps; float32, max error {res['lookup_error_L']:.1e} L"})
    tu = [tu_terzopoulos.run_cycle() for _ in range(3)]
    tu_time = float(np.median([r["time_per_frame_s"] for r in tu]))
    rows.append({"case": "Tu-Terzopoulos spring-mass fish (69 ODEs)", "vertices": 23,
                 "ms_per_frame": round(tu_time * 1e3, 3), "frames_per_s": round(1 / tu_time),
                 "target": f"seam {tu[0]['seam_error_L']:.1e} L, length drift {tu[0]['length_drift']:.1e}"})
    from pdeanim.metrics.swim import seam_error

    seam = seam_error(rig.frames([rig.plan.period])[0][0], rig.frames([0.0])[0][0])
    extra = {"scaling": scaling, "school": schools, "tu_terzopoulos": tu[0], "pdeanim_seam_error_L": seam,
             "load_average_1min": load,
             "note": "2-core machine shared with other jobs: medians of repeated runs; CPU time beside wall time"}
    report("bench_swim", rows, ["case", "vertices", "ms_per_frame", "frames_per_s", "cpu_ms_per_frame", "target"], extra)
    print(f"load average {load:.1f} on {os.cpu_count()} cores")
    print(f"pdeanim seam error {seam:.1e} L; Tu-Terzopoulos seam error {tu[0]['seam_error_L']:.1e} L, "
          f"length drift {tu[0]['length_drift']:.1e}, tail half amplitude {tu[0]['tail_lateral_half_amplitude_L']:.3f} L")


if __name__ == "__main__":
    main(quick="--quick" in sys.argv)
