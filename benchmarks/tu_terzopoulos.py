"""A Tu–Terzopoulos spring–mass fish: the comparator the paper argues against.

Tu & Terzopoulos, *Artificial fishes* (SIGGRAPH 1994; Tu's 1996 thesis, §4):
23 point masses joined by 91 spring–damper units, 12 of them muscles in three
segments of two left/right pairs; one second-order ODE per node (23 × 3 = 69
scalar ODEs, the paper's "69 ODEs"); a semi-implicit Euler step whose stiffness
and damping terms go into an "effective stiffness" on the left-hand side, giving
a symmetric, banded 23 × 23 system per step; a drag-like hydrodynamic force on
the body's faces; swimming from sinusoidal contraction of the muscles' rest
lengths (the back two segments).

This is a reimplementation from that description for benchmarking, not Tu's
code: the lattice (a nose node, five square cross-sections of four nodes, two
tail nodes), the masses, stiffnesses and the controller amplitudes are the
project's choices (spring constants of the same order as the public
``vanish87/UnityFishSimulation`` port: 38 cross, 28 muscle, 30 normal, damping
0.1; fish-swimming.md §3).

    python benchmarks/tu_terzopoulos.py     # one cycle, its cost and its own metrics
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

N_RINGS = 5


def lattice(length: float = 1.0):
    """Rest node positions (23, 3), springs (91, 2), spring kind per spring, muscle table.

    Snout at the origin, body along −Z (pdeanim's convention), X lateral, Y up.
    """
    z = -np.linspace(0.12, 0.82, N_RINGS) * length
    half = np.array([0.05, 0.075, 0.08, 0.06, 0.03]) * length  # half-width of each ring
    heig = np.array([0.06, 0.09, 0.09, 0.07, 0.035]) * length
    nodes = [[0.0, 0.0, 0.0]]
    for r in range(N_RINGS):
        # ring order: top-left, top-right, bottom-right, bottom-left (left = -X)
        for sx, sy in ((-1, 1), (1, 1), (1, -1), (-1, -1)):
            nodes.append([sx * half[r], sy * heig[r], z[r]])
    nodes.append([0.0, 0.08 * length, -1.0 * length])  # tail fin, upper
    nodes.append([0.0, -0.08 * length, -1.0 * length])  # tail fin, lower
    nodes = np.array(nodes)

    def ring(r, k):
        return 1 + 4 * r + k

    springs, kind = [], []
    # nose to the first ring
    for k in range(4):
        springs.append((0, ring(0, k)))
        kind.append("normal")
    for r in range(N_RINGS):
        # ring edges and its two diagonals (cross struts against shear)
        for k in range(4):
            springs.append((ring(r, k), ring(r, (k + 1) % 4)))
            kind.append("normal")
        springs += [(ring(r, 0), ring(r, 2)), (ring(r, 1), ring(r, 3))]
        kind += ["cross", "cross"]
    muscles = {}
    for r in range(N_RINGS - 1):
        # four longitudinal units; on the middle three gaps the side ones are muscles
        for k in range(4):
            springs.append((ring(r, k), ring(r + 1, k)))
            side = "left" if k in (0, 3) else "right"
            if 1 <= r <= 3:
                muscles.setdefault((r - 1, side), []).append(len(springs) - 1)
                kind.append("muscle")
            else:
                kind.append("normal")
        # two diagonals on each of the four side faces
        for k in range(4):
            k2 = (k + 1) % 4
            springs += [(ring(r, k), ring(r + 1, k2)), (ring(r, k2), ring(r + 1, k))]
            kind += ["cross", "cross"]
    last = N_RINGS - 1
    for t in (21, 22):
        for k in range(4):
            springs.append((ring(last, k), t))
            kind.append("normal")
    springs.append((21, 22))
    kind.append("normal")
    springs = np.array(springs)
    assert len(nodes) == 23 and len(springs) == 91, (len(nodes), len(springs))
    return nodes, springs, np.array(kind), muscles


@dataclass
class TuFish:
    """State and parameters of one spring–mass fish."""

    dt: float = 1.0 / 120.0
    frequency: float = 1.0
    contraction: float = 0.3
    drag: float = 20.0
    # the port's 38 for the cross struts makes the lattice too stiff to bend with these muscles
    stiffness: dict = field(default_factory=lambda: {"cross": 5.0, "muscle": 28.0, "normal": 30.0})
    damping: float = 0.1
    scale_k: float = 400.0  # stiffness scale for the unit-length fish (the port's constants are per unit mass)

    def __post_init__(self):
        self.x, self.springs, self.kind, self.muscles = lattice()
        self.n = len(self.x)
        self.v = np.zeros_like(self.x)
        self.m = np.full(self.n, 1.1)
        self.m[1:21] = np.repeat([6.6, 11.0, 11.0, 6.6, 1.1], 4) / 4
        self.m[21:] = 0.165
        self.m /= self.m.sum()
        self.k = self.scale_k * np.array([self.stiffness[k] for k in self.kind])
        i, j = self.springs.T
        self.rest = np.linalg.norm(self.x[j] - self.x[i], axis=1)
        self.rest0 = self.rest.copy()
        self.t = 0.0
        # side faces of each body segment (quads between consecutive rings) for the hydrodynamic force
        quads = []
        for r in range(N_RINGS - 1):
            for k in range(4):
                a, b = 1 + 4 * r + k, 1 + 4 * r + (k + 1) % 4
                quads.append((a, b, b + 4, a + 4))
        quads += [(17, 18, 21, 22), (20, 19, 22, 21)]  # the tail fin, both sides
        self.quads = np.array(quads)

    def muscle_rest(self, t):
        """Rest lengths with the back two segments contracting left/right in antiphase."""
        rest = self.rest0.copy()
        w = 2 * np.pi * self.frequency * t
        for seg, phase in ((1, 0.0), (2, -np.pi / 2)):  # the wave runs backwards along the segments
            s = self.contraction * np.sin(w + phase)
            for idx in self.muscles[(seg, "left")]:
                rest[idx] = self.rest0[idx] * (1 - s)
            for idx in self.muscles[(seg, "right")]:
                rest[idx] = self.rest0[idx] * (1 + s)
        return rest

    def forces(self, x, v, rest):
        i, j = self.springs.T
        d = x[j] - x[i]
        L = np.linalg.norm(d, axis=1)
        u = d / L[:, None]
        rel = np.einsum("sk,sk->s", v[j] - v[i], u)
        f = (self.k * (L - rest) + self.damping * self.k * 0.01 * rel)[:, None] * u
        F = np.zeros_like(x)
        np.add.at(F, i, f)
        np.add.at(F, j, -f)
        # hydrodynamics: each face pushes against the water it moves into (Tu's drag-like law)
        q = x[self.quads]
        n = np.cross(q[:, 2] - q[:, 0], q[:, 3] - q[:, 1]) / 2  # area-weighted normal
        area = np.linalg.norm(n, axis=1)
        nh = n / area[:, None]
        vq = v[self.quads].mean(axis=1)
        vn = np.einsum("qk,qk->q", vq, nh)
        fq = (-self.drag * area * np.abs(vn) * vn)[:, None] * nh
        for c in range(4):
            np.add.at(F, self.quads[:, c], fq / 4)
        return F, L

    def step(self):
        """One semi-implicit Euler step: (M + dt² K_eff) v' = M v + dt F."""
        rest = self.muscle_rest(self.t + self.dt)
        F, L = self.forces(self.x, self.v, rest)
        i, j = self.springs.T
        keff = self.k * (1.0 + self.damping * 0.01 / self.dt)
        A = np.diag(self.m)
        w = self.dt * self.dt * keff
        np.add.at(A, (i, i), w)
        np.add.at(A, (j, j), w)
        np.add.at(A, (i, j), -w)
        np.add.at(A, (j, i), -w)
        # implicit part: the spring force at the new positions, linearised isotropically (Tu's banded system)
        rhs = self.m[:, None] * self.v + self.dt * F
        self.v = np.linalg.solve(A, rhs)
        self.x = self.x + self.dt * self.v
        self.t += self.dt

    def midline(self):
        """(7, 3) nose, ring centroids, tail centroid."""
        rings = self.x[1:21].reshape(N_RINGS, 4, 3).mean(axis=1)
        return np.concatenate([self.x[:1], rings, self.x[21:].mean(axis=0, keepdims=True)])


def _align(a, b):
    """b rigidly aligned onto a (Kabsch), both (n, 3)."""
    ca, cb = a.mean(axis=0), b.mean(axis=0)
    H = (b - cb).T @ (a - ca)
    U, _, Vt = np.linalg.svd(H)
    D = np.diag([1, 1, np.sign(np.linalg.det(Vt.T @ U.T))])
    R = Vt.T @ D @ U.T
    return (b - cb) @ R.T + ca


def run_cycle(fps: float = 24.0, frames: int = 24, settle_cycles: int = 3, **kw):
    """Simulate, then measure one cycle: cost per frame, seam error and length drift.

    Returns a dict (times in seconds, lengths as fractions of the rest length).
    """
    fish = TuFish(**kw)
    T = 1.0 / fish.frequency
    sub = max(1, int(round(1.0 / (fps * fish.dt))))
    fish.dt = 1.0 / (fps * sub)
    for _ in range(int(settle_cycles * T / fish.dt)):
        fish.step()
    rest_mid = TuFish(**kw).midline()
    rest_len = np.linalg.norm(np.diff(rest_mid, axis=0), axis=1).sum()
    start = fish.x.copy()
    z0 = fish.x[:, 2].mean()
    lengths, mids = [], []
    t0 = time.perf_counter()
    for _ in range(frames):
        for _ in range(sub):
            fish.step()
        mids.append(fish.midline())
        lengths.append(np.linalg.norm(np.diff(mids[-1], axis=0), axis=1).sum())
    elapsed = time.perf_counter() - t0
    end = fish.x.copy()
    seam = float(np.max(np.linalg.norm(_align(start, end) - start, axis=1)))  # after removing the rigid motion
    lengths = np.array(lengths)
    mids = np.array(mids)
    disp = mids - mids.mean(axis=0)
    lateral = np.abs(disp[..., 0]).max(axis=0)
    return {
        "nodes": fish.n, "springs": len(fish.springs), "odes": 3 * fish.n, "substeps_per_frame": sub,
        "dt_s": fish.dt, "time_per_frame_s": elapsed / frames, "time_per_step_s": elapsed / (frames * sub),
        "seam_error_L": seam, "length_drift": float(np.max(np.abs(lengths / rest_len - 1))),
        "length_change_in_cycle": float(np.ptp(lengths) / rest_len),
        "forward_travel_L_per_cycle": float(fish.x[:, 2].mean() - z0),
        "tail_lateral_half_amplitude_L": float(lateral[-1]),
        "frames": frames, "fps": fps,
    }


if __name__ == "__main__":  # pragma: no cover
    r = run_cycle()
    for k, v in r.items():
        print(f"{k:32s} {v}")
