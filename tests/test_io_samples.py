"""Samples shared by the tests/test_io_*.py files, and a check that they obey the conventions."""

from __future__ import annotations

import numpy as np

from pdeanim.animation import Animation


def tube(nu: int = 12, nv: int = 10, radius: float = 0.1, length: float = 1.0):
    """A closed-seam tube along -Z (fish-like axis): (V, 3) vertices, (nF, 3) outward faces."""
    u = np.linspace(0.0, 1.0, nu)
    v = 2 * np.pi * np.arange(nv) / nv
    U, W = np.meshgrid(u, v, indexing="ij")
    pts = np.stack([radius * np.cos(W), radius * np.sin(W), -length * U], -1).reshape(-1, 3)
    faces = []
    for i in range(nu - 1):
        for j in range(nv):
            a, b = i * nv + j, i * nv + (j + 1) % nv
            c, d = (i + 1) * nv + j, (i + 1) * nv + (j + 1) % nv
            faces += [[a, c, b], [b, c, d]]
    return pts, np.array(faces)


def swim(n_frames: int = 8, fps: float = 24.0, seed: int = 0) -> Animation:
    """A travelling lateral wave on the tube, with a spine and some metadata."""
    rng = np.random.default_rng(seed)
    pts, faces = tube()
    pts = pts + 1e-3 * rng.standard_normal(pts.shape)
    t = np.arange(n_frames) / n_frames
    amp = 0.1 * (0.2 + 0.8 * -pts[:, 2:3])
    frames = np.stack([pts + np.array([1.0, 0, 0]) * amp * np.sin(2 * np.pi * (tk + pts[:, 2:3]))
                       for tk in t])
    spine = frames[:, ::10].copy()
    meta = {"species": "eel", "amplitude": np.float64(0.1), "wave": np.arange(3), "bad": float("nan"),
            "units": "model"}
    return Animation(frames, faces, fps, spine, meta, "swim")


def test_tube_faces_point_outward():
    # the shared sample must obey the conventions (CCW seen from outside) or the normal tests mean nothing
    pts, faces = tube()
    a, b, c = (pts[faces[:, i]] for i in range(3))
    n = np.cross(b - a, c - a)
    radial = (a + b + c) / 3
    radial[:, 2] = 0
    assert np.all(np.sum(n * radial, axis=1) > 0)

