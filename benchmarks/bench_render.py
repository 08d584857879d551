"""Benchmark the numpy rasteriser: ms per frame for a 10k-triangle body at 640x480.

Run:  python benchmarks/bench_render.py [--repeats 5] [--frames 24]

Prints a table and writes benchmarks/results/bench_render.json. Every number is
the median over ``repeats`` renders of each of ``frames`` frames of a swimming
tube (the camera is fitted once to the whole cycle, as previews do). Also times
writing the 24 frames to .mp4 and .gif, and the pyvista backend when installed.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from pdeanim.animation import Animation
from pdeanim.render import raster
from pdeanim.render.video import animation_camera, write_video

ROOT = Path(__file__).resolve().parents[1]


def swimming_tube(n_frames=24, nu=51, nv=100):
    """(nu-1) * nv * 2 triangles: 10,000 for the defaults; snout at z = 0, tail at z = -1."""
    u = np.linspace(0.0, 1.0, nu)
    v = np.linspace(0.0, 2 * np.pi, nv, endpoint=False)
    r = 0.09 * np.sin(np.pi * np.clip(u, 0.01, 0.99)) ** 0.7
    i, j = np.meshgrid(np.arange(nu - 1), np.arange(nv), indexing="ij")
    a = i * nv + j
    b = i * nv + (j + 1) % nv
    c = a + nv
    d = b + nv
    faces = np.concatenate([np.stack([a, c, b], -1).reshape(-1, 3), np.stack([b, c, d], -1).reshape(-1, 3)])
    frames, spines = [], []
    for k in range(n_frames):
        lat = 0.1 * u ** 2 * np.sin(2 * np.pi * (u / 0.9 - k / n_frames))
        x = lat[:, None] + r[:, None] * np.cos(v)[None]
        y = 1.4 * r[:, None] * np.sin(v)[None]
        z = np.broadcast_to(-u[:, None], x.shape)
        frames.append(np.stack([x, y, z], -1).reshape(-1, 3))
        spines.append(np.c_[lat, np.zeros(nu), -u])
    return Animation(np.array(frames), faces, 24.0, np.array(spines), {}, "bench")


def time_frames(anim, draw, cam, repeats, **kw):
    """(median, min, max) over frames of the per-frame median wall time, and the median CPU time, in ms.

    CPU time (this process only) is less disturbed than wall time when other jobs share the cores.
    """
    per_frame, cpu = [], []
    for k in range(anim.n_frames):
        ts, cs = [], []
        for _ in range(repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            draw(anim.frames[k], anim.faces, cam, **kw)
            ts.append(time.perf_counter() - t0)
            cs.append(time.process_time() - c0)
        per_frame.append(statistics.median(ts))
        cpu.append(statistics.median(cs))
    return (1000 * statistics.median(per_frame), 1000 * min(per_frame), 1000 * max(per_frame),
            1000 * statistics.median(cpu))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--frames", type=int, default=24)
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "bench_render.json"))
    args = ap.parse_args(argv)

    anim = swimming_tube(args.frames)
    W, H = 640, 480
    rows = []
    raster.render(anim.frames[0], anim.faces, "side", W, H)  # warm-up
    cases = [
        ("three_quarter", {}),
        ("side", {}),
        ("top", {}),
        ("three_quarter + spine", {"spine": True}),
        ("three_quarter, flat", {"shading": "flat"}),
        ("three_quarter, cull_backfaces", {"cull_backfaces": True}),
        ("three_quarter, supersample 2", {"supersample": 2}),
    ]
    for label, opts in cases:
        view = label.split(",")[0].split(" +")[0]
        cam = animation_camera(anim, view, W, H)
        kw = {k: v for k, v in opts.items() if k != "spine"}
        if opts.get("spine"):
            def draw(v, f, c, _k=None, **kw2):
                k = draw.k = (getattr(draw, "k", -1) + 1) % anim.n_frames
                return raster.render(v, f, c, polylines=[anim.spine[k]], **kw2)
        else:
            draw = raster.render
        med, lo, hi, cpu = time_frames(anim, draw, cam, args.repeats, width=W, height=H, **kw)
        rows.append({"case": f"numpy {label}", "ms_per_frame_median": med, "ms_min": lo, "ms_max": hi,
                     "cpu_ms_median": cpu})

    # coverage of the frame, to compare with other renderers' numbers
    img = raster.render(anim.frames[0], anim.faces, animation_camera(anim, "three_quarter", W, H), W, H)
    coverage = float(np.any(img != 255, axis=2).mean())

    try:
        import pyvista  # noqa: F401

        cam = animation_camera(anim, "three_quarter", W, H)
        med, lo, hi, cpu = time_frames(anim, raster.render_vtk, cam, max(1, args.repeats // 2), width=W, height=H)
        rows.append({"case": "vtk three_quarter, new pipeline per frame", "ms_per_frame_median": med, "ms_min": lo,
                     "ms_max": hi, "cpu_ms_median": cpu})
        with raster.VtkScene() as scene:
            med, lo, hi, cpu = time_frames(anim, scene.render, cam, args.repeats, width=W, height=H)
        rows.append({"case": "vtk three_quarter, one VtkScene", "ms_per_frame_median": med, "ms_min": lo,
                     "ms_max": hi, "cpu_ms_median": cpu})
    except ImportError:
        pass

    cam = animation_camera(anim, "three_quarter", W, H)
    imgs = [raster.render(f, anim.faces, cam, W, H) for f in anim.frames]
    with tempfile.TemporaryDirectory() as d:
        for ext in (".mp4", ".gif"):
            ts = []
            for r in range(3):
                t0 = time.perf_counter()
                write_video(os.path.join(d, f"x{r}{ext}"), imgs, fps=24)
                ts.append(time.perf_counter() - t0)
            # ffmpeg runs in its own process, so no CPU time of ours is reported for .mp4
            rows.append({"case": f"write {len(imgs)} frames {ext}", "ms_per_frame_median":
                         1000 * statistics.median(ts) / len(imgs), "ms_min": 1000 * min(ts) / len(imgs),
                         "ms_max": 1000 * max(ts) / len(imgs), "cpu_ms_median": None})

    print(f"render benchmark: {len(anim.faces)} triangles, {anim.n_vertices} vertices, {W}x{H}, "
          f"{anim.n_frames} frames x {args.repeats} repeats, {coverage:.0%} of pixels covered")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"load average at the end {load:.1f} on {os.cpu_count()} cores (wall times grow with it; CPU times less)")
    print(f"{'case':<42} {'median ms/frame':>16} {'min':>8} {'max':>8} {'CPU ms':>8}")
    for r in rows:
        cpu = "" if r["cpu_ms_median"] is None else f"{r['cpu_ms_median']:.1f}"
        print(f"{r['case']:<42} {r['ms_per_frame_median']:>16.1f} {r['ms_min']:>8.1f} {r['ms_max']:>8.1f} {cpu:>8}")
    result = {
        "benchmark": "render",
        "triangles": int(len(anim.faces)), "vertices": int(anim.n_vertices), "width": W, "height": H,
        "frames": anim.n_frames, "repeats": args.repeats, "coverage": coverage, "rows": rows,
        "load_average": load,
        "machine": {"python": sys.version.split()[0], "numpy": np.__version__, "platform": platform.platform(),
                    "cpus": os.cpu_count()},
    }
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2))
    print(f"wrote {out}")
    return result


if __name__ == "__main__":
    main()
