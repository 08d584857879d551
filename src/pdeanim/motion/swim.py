"""Swimming motion models acting on a fish's spine, with loop planning.

Two models give the lateral displacement of the midline, ``y(x, t)``, as a
fraction of the body length ``L`` (model units, ``L = 1``):

* :class:`PaperModel` -- the paper's Eq. 11, verbatim::

      Sp(u, t) = Sp0(u) + Ω(u) cos(α u + φ) sin(2π ω t),   u = 2π x ∈ [0, 2π]

  with the five rows of its Table 1 (:data:`PAPER_TABLE1`) exactly as printed.
  ``x`` runs along the PDE body's spine (0 at the snout, 1 at the end of the
  spine, which stops where the caudal fin begins). **Unit of Ω:** the spine is
  taken to be 2π long in ``u`` units, so one unit of Ω is ``ℓ/2π`` where ``ℓ``
  is the rest length of the spine on which ``u`` runs (``ℓ = spine_length`` in
  model units; about 0.8-0.96 L for the built-in fish). Eq. 11 separates into a
  function of ``u`` times a function of ``t``: it is a *standing* wave whose nodes
  ``cos(αu + φ) = 0`` never move.

* :class:`TravellingModel` (the default) -- a head-to-tail travelling wave::

      y(x, t) = A(x) sin(2π (f t − x / λ) + φ0),   x = z-distance from the snout / L

  with the published envelopes of :data:`ENVELOPES` (the linear anguilliform law of
  Carling et al. / IBAMR's eel, the quadratic carangiform laws of Videler & Hess
  1984 and Maertens et al. 2017, a tail-confined thunniform law) and per-mode
  presets (:data:`TRAVELLING_PRESETS`). Here ``x`` covers the whole fish, caudal
  fin included, so ``A(1)`` is the half amplitude at the tail tip.

Both are periodic in time; :func:`plan_loop` checks that every periodic term
completes a whole number of cycles in the loop ``T = frames / fps`` and, when it
cannot, picks the nearest setting that does and says so.

Numbers and sources are in ``shared/reference/fish-swimming.md`` §1.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from fractions import Fraction

import numpy as np

from ..errors import PdeanimError
from ..shapes.fish import SPECIES, check_species  # the species list and its check live with the shapes

TWO_PI = 2.0 * np.pi

#: Swimming mode and bending plane of each built-in species.
MODES = {
    "eel": {"mode": "anguilliform", "plane": "lateral"},
    "trout": {"mode": "subcarangiform", "plane": "lateral"},
    "tropical": {"mode": "carangiform", "plane": "lateral"},
    "shark": {"mode": "thunniform", "plane": "lateral"},
    "dolphin": {"mode": "thunniform (cetacean)", "plane": "vertical"},
}

#: The paper's Table 1, exactly as printed: Ω(u) = omega0 + omega1 · u/2π (the
#: printed text in ``omega_text``), α, φ and ω (cycles per unit time).
PAPER_TABLE1 = {
    "eel": {"omega_text": "0.3u/2π", "omega0": 0.0, "omega1": 0.3, "alpha": 1.5, "phi": np.pi / 2, "omega": 1.0},
    "trout": {"omega_text": "u/2π", "omega0": 0.0, "omega1": 1.0, "alpha": 0.75, "phi": np.pi / 2, "omega": 2.0},
    "tropical": {"omega_text": "0.1", "omega0": 0.1, "omega1": 0.0, "alpha": 1.0, "phi": np.pi / 2, "omega": 2.0},
    "shark": {"omega_text": "u/2π", "omega0": 0.0, "omega1": 1.0, "alpha": 0.25, "phi": 0.0, "omega": 1.0},
    "dolphin": {"omega_text": "1.0", "omega0": 1.0, "omega1": 0.0, "alpha": 0.75, "phi": np.pi / 2, "omega": 1.3},
}


# --------------------------------------------------------------------------- envelopes

def _env_linear(x, a_tail, **_):
    # Carling et al. 1998 / IBAMR eel2d body_shape_equation: 0.125 (s + 0.03125) / 1.03125
    return a_tail * (x + 0.03125) / 1.03125


def _env_quadratic(x, a_tail, **_):
    # Maertens et al. 2017 via CubismUP_3D CarlingFish getQuadAmp: 0.02 - 0.0825 s + 0.1625 s^2 (tail 0.1)
    return a_tail * (0.02 - 0.0825 * x + 0.1625 * x * x) / 0.1


def _env_videler_hess(x, a_tail, **_):
    # Videler & Hess 1984 mackerel, as used by Borazjani & Sotiropoulos 2008: 0.02 - 0.08 s + 0.16 s^2 (tail 0.1)
    return a_tail * (0.02 - 0.08 * x + 0.16 * x * x) / 0.1


def _env_exponential(x, a_tail, rate=1.0, **_):
    # Borazjani & Sotiropoulos 2009 lamprey: a_max exp(alpha (s - 1)), alpha ~ 1
    return a_tail * np.exp(rate * (x - 1.0))


def _env_thunniform(x, a_tail, onset=0.35, head=0.08, **_):
    # Motion confined to the peduncle and tail (Donley & Dickson 2000; Lindsey 1978):
    # a small uniform head term plus a quadratic rise behind `onset`. The shape is the
    # project's, not a published law; only its qualitative form is from the literature.
    r = np.clip((x - onset) / (1.0 - onset), 0.0, None)
    return a_tail * (head + (1.0 - head) * r * r)


def _env_uniform(x, a_tail, **_):
    return a_tail * np.ones_like(x)


#: name -> (function(x, a_tail, **params), one-line description with source)
ENVELOPES = {
    "linear": (_env_linear, "anguilliform linear law A(s) = A_tail (s + 0.03125)/1.03125 (Carling et al. 1998; IBAMR eel2d)"),
    "quadratic": (_env_quadratic, "carangiform quadratic law A_tail (0.02 - 0.0825 s + 0.1625 s^2)/0.1 (Maertens et al. 2017; CubismUP_3D)"),
    "videler-hess": (_env_videler_hess, "carangiform quadratic law A_tail (0.02 - 0.08 s + 0.16 s^2)/0.1 (Videler & Hess 1984 mackerel)"),
    "exponential": (_env_exponential, "anguilliform exponential law A_tail exp(s - 1) (Borazjani & Sotiropoulos 2009 lamprey)"),
    "thunniform": (_env_thunniform, "tail-confined: A_tail (0.08 + 0.92 r^2), r = max(0, (s - 0.35)/0.65) (peduncle and tail; the project's law)"),
    "uniform": (_env_uniform, "constant A_tail along the body (a test envelope)"),
}


def envelope(name: str, x, tail_amplitude: float, **params) -> np.ndarray:
    """Half amplitude A(x) (fraction of L) of a named envelope.

    Parameters
    ----------
    name : str
        One of :data:`ENVELOPES`.
    x : (n,) array
        Position along the body, 0 at the snout, 1 at the tail tip.
    tail_amplitude : float
        A(1), the half amplitude at the tail tip (fraction of L).
    """
    if name not in ENVELOPES:
        raise PdeanimError(f"envelope {name!r} is unknown; valid envelopes: {', '.join(ENVELOPES)}")
    return ENVELOPES[name][0](np.asarray(x, dtype=float), float(tail_amplitude), **params)


# --------------------------------------------------------------------------- models

@dataclass(frozen=True)
class PaperModel:
    """Eq. 11 of the paper: ``Ω(u) cos(α u + φ) sin(2π ω t + phase)``, ``u = 2π x``.

    Parameters
    ----------
    omega0, omega1 : float
        Ω(u) = omega0 + omega1 · u / 2π, in units of ``spine_length / 2π``.
    alpha : float
        Spatial factor of the cosine (radians per unit of u).
    phi : float
        Spatial phase (radians).
    omega : float
        Temporal frequency (cycles per second).
    spine_length : float
        Rest length ℓ of the spine the displacement runs along (model units); one
        unit of Ω is ℓ/2π. Set by the caller from the body.
    phase : float
        Temporal phase offset (radians), for schools.
    """

    omega0: float
    omega1: float
    alpha: float
    phi: float
    omega: float
    spine_length: float = 1.0
    phase: float = 0.0
    name: str = "paper"

    @property
    def frequencies(self) -> tuple[float, ...]:
        return (float(self.omega),)

    @property
    def omega_unit(self) -> float:
        """Model units per unit of Ω (ℓ / 2π)."""
        return self.spine_length / TWO_PI

    def Omega(self, u):
        """Ω(u) in units of ℓ/2π."""
        return self.omega0 + self.omega1 * np.asarray(u, dtype=float) / TWO_PI

    def shape(self, x) -> np.ndarray:
        """Spatial factor Ω(u) cos(α u + φ) in model units, u = 2π x."""
        u = TWO_PI * np.asarray(x, dtype=float)
        return self.omega_unit * self.Omega(u) * np.cos(self.alpha * u + self.phi)

    def displacement(self, x, t) -> np.ndarray:
        """Lateral displacement (model units), shape (nt, nx)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        return np.sin(TWO_PI * self.omega * t + self.phase)[:, None] * self.shape(x)[None, :]

    def with_frequency_scale(self, k: float) -> "PaperModel":
        return replace(self, omega=self.omega * k)

    def with_frequencies(self, freqs) -> "PaperModel":
        return replace(self, omega=float(freqs[0]))

    def nodes(self) -> np.ndarray:
        """x in [0, 1] where the spatial factor vanishes (cos = 0 or Ω = 0)."""
        xs = []
        # cos(α u + φ) = 0  <=>  α u + φ = π/2 + kπ
        if self.alpha != 0:
            for k in range(-10, 40):
                u = (np.pi / 2 + k * np.pi - self.phi) / self.alpha
                if -1e-12 <= u <= TWO_PI + 1e-12:
                    xs.append(u / TWO_PI)
        if self.omega1 != 0:
            u = -self.omega0 / self.omega1 * TWO_PI
            if -1e-12 <= u <= TWO_PI + 1e-12:
                xs.append(u / TWO_PI)
        return np.unique(np.clip(np.round(np.array(xs, dtype=float), 14), 0.0, 1.0))

    def params(self) -> dict:
        d = asdict(self)
        d["model"] = "paper"
        d["omega_unit_model_units"] = self.omega_unit
        return d


@dataclass(frozen=True)
class TravellingModel:
    """Head-to-tail travelling wave ``A(x) sin(2π (f t − x/λ) + phase)``.

    Parameters
    ----------
    tail_amplitude : float
        A(1), half amplitude at the tail tip, fraction of L.
    wavelength : float
        Body wavelength λ, fraction of L.
    frequency : float
        Tail-beat frequency f (Hz).
    envelope : str
        Name in :data:`ENVELOPES`.
    envelope_params : dict
        Extra parameters of the envelope (e.g. ``onset`` for ``thunniform``).
    slip : float
        U / (f λ): the forward speed a free swimmer would reach.
    phase : float
        Temporal phase offset (radians), for schools.
    """

    tail_amplitude: float
    wavelength: float
    frequency: float
    envelope: str
    envelope_params: dict = field(default_factory=dict)
    slip: float = 0.7
    phase: float = 0.0
    name: str = "travelling"

    def __post_init__(self):
        if self.envelope not in ENVELOPES:
            raise PdeanimError(f"envelope {self.envelope!r} is unknown; valid envelopes: {', '.join(ENVELOPES)}")
        for key in ("tail_amplitude", "wavelength", "frequency", "slip"):
            v = getattr(self, key)
            if not (np.isfinite(v) and v > 0):
                raise PdeanimError(f"travelling model: {key} must be a positive number, got {v!r}")
        if self.tail_amplitude >= 0.5:
            raise PdeanimError(f"travelling model: tail_amplitude is a fraction of L and must be < 0.5, got {self.tail_amplitude}")

    @property
    def frequencies(self) -> tuple[float, ...]:
        return (float(self.frequency),)

    @property
    def speed(self) -> float:
        """Forward speed U = slip · f · λ (L/s)."""
        return self.slip * self.frequency * self.wavelength

    @property
    def strouhal(self) -> float:
        """St = f · 2 A_tail / U = 2 A_tail / (slip λ)."""
        return self.frequency * 2.0 * self.tail_amplitude / self.speed

    def amplitude(self, x) -> np.ndarray:
        return envelope(self.envelope, x, self.tail_amplitude, **self.envelope_params)

    def displacement(self, x, t) -> np.ndarray:
        """Lateral displacement (model units), shape (nt, nx)."""
        x = np.asarray(x, dtype=float)
        t = np.atleast_1d(np.asarray(t, dtype=float))
        arg = TWO_PI * (self.frequency * t[:, None] - x[None, :] / self.wavelength) + self.phase
        return self.amplitude(x)[None, :] * np.sin(arg)

    def with_frequency_scale(self, k: float) -> "TravellingModel":
        return replace(self, frequency=self.frequency * k)

    def with_frequencies(self, freqs) -> "TravellingModel":
        return replace(self, frequency=float(freqs[0]))

    def params(self) -> dict:
        d = asdict(self)
        d["model"] = "travelling"
        d["envelope_description"] = ENVELOPES[self.envelope][1]
        d["speed_L_per_s"] = self.speed
        d["strouhal_nominal"] = self.strouhal
        return d


#: Travelling-wave presets per species: numbers from fish-swimming.md §1.2 (tail half
#: amplitude A/L, wavelength λ/L, slip chosen so St = 2A/(slip λ) lands in the mode's range).
TRAVELLING_PRESETS = {
    "eel": dict(tail_amplitude=0.09, wavelength=0.65, frequency=1.0, envelope="linear", slip=0.75),
    "trout": dict(tail_amplitude=0.08, wavelength=1.0, frequency=1.0, envelope="videler-hess", slip=0.6),
    "tropical": dict(tail_amplitude=0.10, wavelength=1.05, frequency=1.0, envelope="quadratic", slip=0.75),
    "shark": dict(tail_amplitude=0.09, wavelength=0.9, frequency=1.0, envelope="thunniform", slip=0.8),
    "dolphin": dict(tail_amplitude=0.12, wavelength=0.9, frequency=1.0, envelope="thunniform", slip=0.8),
}

#: Published ranges per mode (fish-swimming.md §1.2, "distilled targets"): tail half
#: amplitude / L, wavelength / L and Strouhal number (St = f · A_pp / U).
PUBLISHED_RANGES = {
    "eel": {"tail_amplitude": (0.07, 0.125), "wavelength": (0.6, 0.7), "strouhal": (0.3, 0.45),
            "source": "D'Août & Aerts 1999; Borazjani & Sotiropoulos 2009; Carling et al. 1998"},
    "trout": {"tail_amplitude": (0.05, 0.1), "wavelength": (0.9, 1.1), "strouhal": (0.25, 0.35),
              "source": "Jayne & Lauder 1995; Webb et al. (trout median fins); Bainbridge 1958"},
    "tropical": {"tail_amplitude": (0.08, 0.12), "wavelength": (0.95, 1.2), "strouhal": (0.2, 0.3),
                 "source": "Videler & Hess 1984; Borazjani & Sotiropoulos 2008; Dowis et al. 2003"},
    "shark": {"tail_amplitude": (0.06, 0.12), "wavelength": (0.8, 1.2), "strouhal": (0.2, 0.4),
              "source": "Donley & Dickson 2000; Taylor, Nudds & Thomas 2003"},
    "dolphin": {"tail_amplitude": (0.10, 0.17), "wavelength": (0.8, 1.3), "strouhal": (0.2, 0.4),
                "source": "Kramer, Sheehan & Fish 2024 (fluke p-p 0.2-0.34 L); Taylor et al. 2003"},
}


def paper_model(species: str, spine_length: float = 1.0, **overrides) -> PaperModel:
    """The Table 1 row of ``species`` as a :class:`PaperModel` (overrides: any field)."""
    row = dict(PAPER_TABLE1[check_species(species)])
    row.pop("omega_text")
    row.update({k: v for k, v in overrides.items() if v is not None})
    return PaperModel(spine_length=spine_length, **row)


def travelling_model(species: str, **overrides) -> TravellingModel:
    """The travelling-wave preset of ``species`` (overrides: any field, None = preset)."""
    row = dict(TRAVELLING_PRESETS[check_species(species)])
    row.update({k: v for k, v in overrides.items() if v is not None})
    return TravellingModel(**row)


def make_model(species: str, model: str = "travelling", spine_length: float = 1.0, **overrides):
    """Build the ``model`` ("travelling" or "paper") for ``species``."""
    if model == "travelling":
        return travelling_model(species, **overrides)
    if model == "paper":
        return paper_model(species, spine_length=spine_length, **overrides)
    raise PdeanimError(f"model {model!r} is unknown; valid models: travelling, paper")


# --------------------------------------------------------------------------- loops

@dataclass
class LoopPlan:
    """How a cycle is sampled: ``n_frames`` frames at ``fps`` on [0, period)."""

    n_frames: int
    fps: float
    period: float
    frequencies: tuple
    requested_frequencies: tuple
    cycles: tuple
    adjusted: bool
    message: str | None

    def times(self) -> np.ndarray:
        return np.arange(self.n_frames) / self.fps

    def as_dict(self) -> dict:
        return {
            "n_frames": self.n_frames, "fps": self.fps, "period_s": self.period,
            "frequencies_hz": list(self.frequencies), "requested_frequencies_hz": list(self.requested_frequencies),
            "cycles_per_loop": list(self.cycles), "adjusted": self.adjusted, "message": self.message,
        }


LOOP_POLICIES = ("round", "extend", "error")


def plan_loop(frequencies, n_frames: int = 24, fps: float = 24.0, policy: str = "round",
              max_frames: int = 2400, tol: float = 1e-9) -> LoopPlan:
    """Choose a loop in which every periodic term completes a whole number of cycles.

    Parameters
    ----------
    frequencies : sequence of float
        Frequencies (Hz) of the periodic terms of the motion.
    n_frames, fps : int, float
        Requested sampling; the loop length is ``T = n_frames / fps``.
    policy : {"round", "extend", "error"}
        What to do when some ``f · T`` is not a whole number: "round" each frequency
        to the nearest ``k / T`` (k >= 1, the loop length stays); "extend" keep the
        frequencies and lengthen the loop to the shortest multiple of T that
        holds whole cycles (at most ``max_frames`` frames; otherwise round);
        "error" refuse.

    Returns
    -------
    LoopPlan
        ``message`` says what was changed and why (None when nothing was).
    """
    if policy not in LOOP_POLICIES:
        raise PdeanimError(f"loop policy {policy!r} is unknown; valid: {', '.join(LOOP_POLICIES)}")
    n_frames = int(n_frames)
    if n_frames < 2:
        raise PdeanimError(f"--frames must be at least 2 for a loop, got {n_frames}")
    if not (np.isfinite(fps) and fps > 0):
        raise PdeanimError(f"--fps must be a positive number, got {fps}")
    freqs = tuple(float(f) for f in frequencies)
    period = n_frames / fps
    cycles = [f * period for f in freqs]
    if all(abs(c - round(c)) <= tol * max(1.0, abs(c)) and round(c) >= 1 for c in cycles):
        return LoopPlan(n_frames, fps, period, freqs, freqs, tuple(int(round(c)) for c in cycles), False, None)

    jump = max(abs(math.sin(2 * math.pi * c)) for c in cycles)
    what = ", ".join(f"{f:g} Hz makes {c:.4g} cycles" for f, c in zip(freqs, cycles))
    head = (f"the motion does not loop in T = {period:g} s ({n_frames} frames at {fps:g} fps): {what}; "
            f"the seam would jump by {100 * jump:.0f} % of the amplitude")
    if policy == "error":
        raise PdeanimError(head + "; choose frequencies that are whole multiples of fps/frames, "
                           "or use --loop round / --loop extend")
    if policy == "extend":
        m = 1
        for c in cycles:
            frac = Fraction(c).limit_denominator(max(1, max_frames // n_frames))
            if abs(float(frac) - c) > 1e-9 * max(1.0, c) or frac == 0:
                m = None
                break
            m = m * frac.denominator // math.gcd(m, frac.denominator)
        if m is not None and n_frames * m <= max_frames:
            new_cycles = tuple(int(round(c * m)) for c in cycles)
            msg = (f"{head}. Using a loop of {period * m:g} s ({n_frames * m} frames at {fps:g} fps) "
                   f"that holds {', '.join(str(k) for k in new_cycles)} whole cycles at the requested frequencies.")
            return LoopPlan(n_frames * m, fps, period * m, freqs, freqs, new_cycles, True, msg)
        head += f" (no loop of at most {max_frames} frames holds whole cycles, so rounding instead)"
    new_cycles = tuple(max(1, int(round(c))) for c in cycles)
    new_freqs = tuple(k / period for k in new_cycles)
    msg = (f"{head}. Using {', '.join(f'{f:g} Hz' for f in new_freqs)} "
           f"({', '.join(str(k) for k in new_cycles)} whole cycle(s) in {period:g} s), the nearest setting that loops")
    if policy == "round":
        ext = plan_loop(freqs, n_frames, fps, "extend", max_frames, tol)
        if ext.n_frames != n_frames and ext.frequencies == freqs:
            msg += f"; --loop extend would keep {', '.join(f'{f:g} Hz' for f in freqs)} with a {ext.period:g} s loop ({ext.n_frames} frames)"
    return LoopPlan(n_frames, fps, period, new_freqs, freqs, new_cycles, True, msg + ".")


# --------------------------------------------------------------------------- the fish rig

def _solve_batch(solver, curves, vu: bool = False, chunk: int = 128) -> np.ndarray:
    """Solve many patches at once: curves (B, 4, K, 3) -> grids (B, nu, nv, 3).

    With ``vu`` the grids come back as (B, nv, nu, 3), the order the products leave
    them in (contiguous, no transpose).

    The same linear map as :meth:`pdeanim.pde.solver.PatchSolver.solve_curves`,
    applied to a batch with two matrix products instead of a Python loop.
    """
    curves = np.asarray(curves, dtype=float)
    B = curves.shape[0]
    if B > chunk:  # keep the spectral intermediates in cache: solve in chunks
        parts = [_solve_batch(solver, curves[i:i + chunk], vu) for i in range(0, B, chunk)]
        return np.concatenate(parts)
    T = getattr(solver, "_T", None)
    W = getattr(solver, "_W", None)
    if T is None or W is None or solver.order != 2:  # pragma: no cover - fall back on the public API
        return np.stack([solver.solve_curves(c) for c in curves])
    K = curves.shape[2]
    on_samples = getattr(solver, "v", None) is not None and len(solver.v) == K and \
        np.allclose(solver.v, 2 * np.pi * np.arange(K) / K)
    if on_samples:
        # the grid's columns are the curves' own samples, so the synthesis is an inverse real FFT;
        # the order-4 curve rule (X_u = 3 (P1 - P0), ...) is folded into the transfer functions
        Tr = getattr(solver, "_pdeanim_swim_Tr", None)
        if Tr is None:
            rule = np.array([[1, 0, 0, 0], [-3, 3, 0, 0], [0, 0, 0, 1], [0, 0, -3, 3]], dtype=float)
            Tr = np.ascontiguousarray(T @ rule)  # (nb, nu, 4 curves), real
            solver._pdeanim_swim_Tr = Tr
        F = np.fft.rfft(curves, axis=2)  # (B, 4, nb, 3)
        nb = F.shape[2]
        # the transfer functions are real: multiply real and imaginary parts together as one real GEMM per bin
        Fr = np.ascontiguousarray(F.transpose(2, 1, 0, 3)).view(np.float64).reshape(nb, 4, B * 6)
        Y = np.matmul(Tr, Fr).view(np.complex128)  # (nb, nu, B*3)
        Xk = np.fft.irfft(Y.reshape(nb, Y.shape[1], B, 3), n=K, axis=0)  # (K, nu, B, 3)
        return Xk.transpose(2, 0, 1, 3) if vu else Xk.transpose(2, 1, 0, 3)
    P0, P1, P2, P3 = curves[:, 0], curves[:, 1], curves[:, 2], curves[:, 3]
    cond = np.stack([P0, 3.0 * (P1 - P0), P3, 3.0 * (P3 - P2)], axis=1)  # (B, 4, K, 3), order-4 rule, s = 3
    F = np.swapaxes(np.fft.rfft(cond, axis=2), 1, 2)  # (B, nb, 4, 3) complex
    S = np.concatenate([F.real, F.imag], axis=3)  # (B, nb, 4, 6)
    Y = np.matmul(T[None], S)  # (B, nb, nu, 6)
    nb, nu = Y.shape[1:3]
    Z = np.concatenate([Y[..., :3].reshape(B, nb, nu * 3), Y[..., 3:].reshape(B, nb, nu * 3)], axis=1)
    X = np.matmul(W.T[None], Z).reshape(B, -1, nu, 3)  # (B, nv, nu, 3)
    return X if vu else X.transpose(0, 2, 1, 3)


@dataclass
class SwimOptions:
    """Everything that shapes a swimming cycle besides the species (defaults per model)."""

    model: str = "travelling"
    frames: int = 24
    fps: float = 24.0
    grid: tuple = (41, 41)
    loop: str = "round"
    inextensible: bool | None = None
    rotate: bool | None = None
    recoil: bool | None = None
    preserve_volume: bool | None = None
    forward: bool = False
    phase: float = 0.0
    overrides: dict = field(default_factory=dict)

    def resolved(self) -> dict:
        travelling = self.model == "travelling"
        pick = lambda v, d: d if v is None else bool(v)  # noqa: E731
        return {
            "inextensible": pick(self.inextensible, travelling),
            "rotate": pick(self.rotate, travelling),
            "recoil": pick(self.recoil, False),
            "preserve_volume": pick(self.preserve_volume, travelling),
        }


class FishRig:
    """A built-in fish ready to swim: rest grid, spine, fins and the deformer.

    Per frame the body's vertices move with the spine (no PDE re-solve); every
    fin is re-solved from its four boundary curves (curve 0 evaluated on the moved
    body, so it stays attached; curves 1-3 moved with the spine).

    Parameters
    ----------
    species : str
    options : SwimOptions
    """

    def __init__(self, species: str, options: SwimOptions | None = None, body=None, fins=None):
        from ..motion.spine import SpineDeformer
        from ..pde.mesh import grid_topology
        from ..pde.solver import PatchSolver
        from ..shapes import fish as fishshapes

        self.species = check_species(species)
        self.options = opts = options or SwimOptions()
        if opts.model not in ("travelling", "paper"):
            raise PdeanimError(f"model {opts.model!r} is unknown; valid models: travelling, paper")
        nu, nv = (int(g) for g in opts.grid)
        if nu < 3 or nv < 9:
            raise PdeanimError(f"--grid {nu}x{nv} is too coarse for a fish: use at least 3x9")
        self.grid = (nu, nv)
        K = nv - 1
        self.K = K
        if body is None:
            self.body = fishshapes.fish_body(species, K=max(K, 16), children=False)
            self.fins = fishshapes.build_fins(species, self.body, K)
            self.source = "built-in"
        else:  # a body fitted to the user's mesh (fins, if any, are inside its sections)
            self.body = body
            self.fins = list(fins or [])
            self.source = "fitted"
        self.rest_body = self.body.stacked_grid(self.grid)  # (R, nv-1, 3)
        self.s_rows = self.body.s_grid(self.grid)

        # rest midline: the PDE spine sampled finely (every body row is a node), extended straight to the tail tip
        fine = np.linspace(0.0, 1.0, 601)
        near = np.min(np.abs(fine[:, None] - self.s_rows[None, :]), axis=1) < 1e-6
        s_nodes = np.union1d(fine[~near], self.s_rows)
        spine = self.body.spine(s_nodes)
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(spine, axis=0), axis=1))])
        self.spine_length = float(arc[-1])
        self.body_end = self.spine_length
        tangent = spine[-1] - spine[-2]
        tangent /= np.linalg.norm(tangent)
        step = self.spine_length / 600
        n_ext = max(int(np.ceil((1.03 - self.spine_length) / step)), 2)
        ext = spine[-1] + np.outer(step * np.arange(1, n_ext + 1), tangent)
        rest_mid = np.concatenate([spine, ext])
        self.row_nodes = np.searchsorted(s_nodes, self.s_rows)

        # mass per unit length: the area of the body's cross-sections (grid rows, shoelace in the X-Y plane)
        x, y = self.rest_body[..., 0], self.rest_body[..., 1]
        row_area = 0.5 * np.abs(np.sum(x * np.roll(y, -1, axis=1) - np.roll(x, -1, axis=1) * y, axis=1))
        xi_nodes = np.concatenate([arc, self.spine_length + step * np.arange(1, n_ext + 1)])
        area = np.interp(xi_nodes, arc[self.row_nodes], row_area, right=0.0)
        weights = area + 1e-6 * max(row_area.max(), 1e-12)
        self.row_xi = arc[self.row_nodes]
        # a fitted spine may pause (repeated points): drop zero-length segments, bind rows by ξ
        keep = np.concatenate([[True], np.linalg.norm(np.diff(rest_mid, axis=0), axis=1) > 1e-12])
        rest_mid, weights = rest_mid[keep], weights[keep]

        # Ω of the paper model is in units of (spine length)/2π: u = 2π runs along the PDE spine
        model = make_model(species, opts.model, spine_length=self.spine_length, **opts.overrides)
        if opts.phase:
            model = replace(model, phase=float(opts.phase))
        self.plan = plan_loop(model.frequencies, opts.frames, opts.fps, opts.loop)
        self.model = model.with_frequencies(self.plan.frequencies)
        flags = opts.resolved()
        self.flags = flags
        self.plane = MODES[species]["plane"]
        # the paper's u runs along the PDE spine; the travelling wave along the whole fish (to the tail tip,
        # which is the end of the spine for a fitted body whose fins are inside its sections)
        span = self.spine_length if opts.model == "paper" else max(1.0, self.spine_length)
        #: arc length ξ of the tail tip (1 for the built-in fish: the caudal fin reaches z = -1)
        self.tail_xi = max(1.0, self.spine_length)
        speed = 0.0
        if isinstance(self.model, TravellingModel):
            speed = self.model.speed
        self.nominal_speed = speed
        self.deformer = SpineDeformer(rest_mid, self.model, span=span, period=self.plan.period, plane=self.plane,
                                      weights=weights, inextensible=flags["inextensible"], rotate=flags["rotate"],
                                      recoil=flags["recoil"], preserve_volume=flags["preserve_volume"],
                                      forward_speed=speed if opts.forward else 0.0)
        d = self.deformer
        # bind the body rows at their exact nodes, the fins' blend points and curves by position
        row_xi = np.interp(self.row_xi, d.xi, d.xi)  # the node values themselves where rows are nodes
        self.bind_body = d.bind(self.rest_body, xi=np.broadcast_to(row_xi[:, None], self.rest_body.shape[:2]))
        self.bind_blend = []
        self.bind_curves = []
        s_arc = np.interp  # ξ of a blend point from its body parameter s
        for fin in self.fins:
            xi_b = s_arc(fin.blend_s, s_nodes, arc)
            self.bind_blend.append(d.bind(fin.rest_curves[0], xi=xi_b))
            self.bind_curves.append(d.bind(fin.rest_curves[1:]))
        self.fin_solver = PatchSolver(2, 1.0, None, K, np.linspace(0.0, 1.0, nu), 2 * np.pi * np.arange(K) / K)
        rest_fins = _solve_batch(self.fin_solver, np.stack([f.rest_curves for f in self.fins])) if self.fins else []
        self.topology = grid_topology([self.rest_body] + list(rest_fins))
        # per part: the slice of vertices it owns and which of its grid points they are
        self._part_take = []
        start_pt = 0
        for p_id, (gnu, gnv) in enumerate(self.topology.shapes):
            verts = np.nonzero(self.topology.part == p_id)[0]
            self._part_take.append((slice(int(verts[0]), int(verts[-1]) + 1), self.topology.take[verts] - start_pt))
            start_pt += gnu * gnv
        # the same for grids stored v-major (nv, nu): point i*nv + j lives at j*nu + i
        self._part_take_vu = [(sl, (tk % gnv) * gnu + tk // gnv)
                              for (sl, tk), (gnu, gnv) in zip(self._part_take, self.topology.shapes)]
        self.faces = self.topology.faces
        self.part = self.topology.part
        self.part_names = ["body"] + [f.name for f in self.fins]
        self.body_faces = self.faces[np.all(self.part[self.faces] == 0, axis=1)]
        n_body_vertices = int(np.sum(self.part == 0))
        self._body_vertex_count = n_body_vertices
        self.rest_volume = None
        #: Newton steps of the global volume correction per frame (0: the local sweep correction only)
        self.volume_iterations = 0

    # ------------------------------------------------------------------ frames

    def _raw_frames(self, t, extra_scale=None):
        d = self.deformer
        state = d.state(t)
        nt = len(state.t)
        X = np.empty((nt, len(self.part), 3))
        self._write_body(state, extra_scale, X)
        fin_grids = []
        if self.fins:
            nf = len(self.fins)
            curves = np.empty((nt, nf, 4, self.K, 3))
            for i, (bb, bc) in enumerate(zip(self.bind_blend, self.bind_curves)):
                curves[:, i, 0] = d.apply(bb, state, extra_scale)
                curves[:, i, 1:] = d.apply(bc, state, extra_scale)
            grids = _solve_batch(self.fin_solver, curves.reshape(-1, 4, self.K, 3))
            grids = grids.reshape(nt, nf, *grids.shape[1:])  # (nt, nf, nu, K, 3)
            for i in range(nf):
                self._write_grid(i + 1, grids[:, i], X)
            fin_grids = (grids, curves)
        return X, state, fin_grids

    def _layout(self, part):
        """How a part's grid maps to its vertices: (slice, first row collapsed, last row collapsed) or None."""
        if not hasattr(self, "_layouts"):
            self._layouts = {}
        if part not in self._layouts:
            sl, take = self._part_take[part]
            nu, nv = self.topology.shapes[part]
            first = take[0] == 0 and (len(take) < 2 or take[1] == nv)
            body = np.arange(nu * nv)
            expect = []
            r0 = 1 if first else 0
            if first:
                expect.append(np.array([0]))
            last = (len(take) - (1 if first else 0)) % nv == 1
            r1 = nu - 1 if last else nu
            expect.append(body[r0 * nv:r1 * nv])
            if last:
                expect.append(np.array([(nu - 1) * nv]))
            expect = np.concatenate(expect)
            ok = len(expect) == len(take) and np.array_equal(expect, take)
            self._layouts[part] = (sl, first, last, r0, r1) if ok else None
        return self._layouts[part]

    def _write_grid(self, part, grid, X):
        """Copy a part's grids (nt, nu, nv, 3) into the vertex array X (nt, V, 3)."""
        lay = self._layout(part)
        nt = grid.shape[0]
        if lay is None:  # pragma: no cover - a grid layout the fast path does not know
            sl, take = self._part_take[part]
            X[:, sl] = grid.reshape(nt, -1, 3)[:, take]
            return
        sl, first, last, r0, r1 = lay
        i = sl.start
        if first:
            X[:, i] = grid[:, 0, 0]
            i += 1
        n = (r1 - r0) * grid.shape[2]
        X[:, i:i + n] = grid[:, r0:r1].reshape(nt, n, 3)
        if last:
            X[:, i + n] = grid[:, -1, 0]

    def _write_body(self, state, extra_scale, X):
        """The body's vertices moved around the spine, written straight into X."""
        d = self.deformer
        lay = self._layout(0)
        nt = X.shape[0]
        R, ncol = self.bind_body.shape
        if lay is None:  # pragma: no cover
            body = d.apply(self.bind_body, state, extra_scale)
            self._write_grid(0, body, X)
            return
        sl, first, last, r0, r1 = lay
        i = sl.start
        n = (r1 - r0) * ncol
        view = X[:, i + (1 if first else 0):i + (1 if first else 0) + n].reshape(nt, r1 - r0, ncol, 3)
        d.apply_rows(self.bind_body, state, view, rows=np.arange(r0, r1), extra_scale=extra_scale)
        ends = []
        if first:
            ends.append(0)
        if last:
            ends.append(R - 1)
        if ends:
            tmp = np.empty((nt, len(ends), ncol, 3))
            d.apply_rows(self.bind_body, state, tmp, rows=np.array(ends), extra_scale=extra_scale)
            if first:
                X[:, i] = tmp[:, 0, 0]
            if last:
                X[:, i + (1 if first else 0) + n] = tmp[:, -1, 0]

    def frames(self, t=None):
        """Vertices (nt, V, 3) at times ``t`` (default: the loop's frame times), plus the midline state.

        With ``preserve_volume`` every cross-section is scaled by the local sweep
        correction (exact in the continuum); when :attr:`volume_iterations` > 0 a
        global radial factor per frame (Newton steps on the body's mesh volume,
        V ∝ factor²) follows it.
        """
        t = self.plan.times() if t is None else np.atleast_1d(np.asarray(t, dtype=float))
        X, state, fins, g = self._frames_full(t, self.volume_iterations)
        return X, state

    def _frames_full(self, t, volume_iterations: int | None = None):
        from ..metrics.swim import mesh_volume

        if volume_iterations is None:
            volume_iterations = self.volume_iterations
        X, state, fins = self._raw_frames(t)
        g = None
        if self.flags["preserve_volume"] and volume_iterations > 0:
            if self.rest_volume is None:
                self.rest_volume = float(mesh_volume(self.rest_vertices(), self.body_faces))
            g = np.ones(len(t))
            for _ in range(volume_iterations):
                vol = mesh_volume(X, self.body_faces)
                g = g * np.sqrt(self.rest_volume / vol)
                X, state, fins = self._raw_frames(t, g)
        return X, state, fins, g

    def rest_vertices(self) -> np.ndarray:
        """(V, 3) the fish at rest (straight, fins attached)."""
        flat = [self.rest_body.reshape(-1, 3)]
        if self.fins:
            flat.append(_solve_batch(self.fin_solver, np.stack([f.rest_curves for f in self.fins])).reshape(-1, 3))
        return self.topology.vertices(np.concatenate(flat))

    def fin_gaps(self, t=None) -> dict:
        """Per fin, the largest distance (model units) over the frames between the fin's root
        row and the moved body surface at the blend curve's (s, v), evaluated independently
        (rest PDE body at (s, v), moved by the same spine map)."""
        t = self.plan.times() if t is None else np.atleast_1d(np.asarray(t, dtype=float))
        _, state, fins, g = self._frames_full(t)
        out = {}
        if not self.fins:
            return out
        grids, _ = fins
        d = self.deformer
        for i, fin in enumerate(self.fins):
            rest_pts = self.body.evaluate_at(fin.blend_s, fin.blend_v)
            b = d.bind(rest_pts, xi=self.bind_blend[i].xi)
            on_body = d.apply(b, state, g)
            out[fin.name] = float(np.max(np.linalg.norm(grids[:, i, 0] - on_body, axis=-1)))
        return out

    def spine_samples(self, state, n: int = 101) -> np.ndarray:
        """(nt, n, 3) the moved midline at n points from the snout to the tail tip."""
        return self.deformer.spine(state, np.linspace(0.0, self.tail_xi, n))

    def lateral(self, state, xi) -> np.ndarray:
        """(nt, n) displacement of the midline at ``xi`` along the bending plane's lateral axis, model units."""
        d = self.deformer
        xi = np.asarray(xi, dtype=float)
        rest = np.interp(xi, d.xi, d.rest @ d.eb)
        return d.spine(state, xi) @ d.eb - rest[None]

    def parameters(self) -> dict:
        """Every parameter of the cycle (JSON-able)."""
        p = {
            "species": self.species,
            "mode": MODES[self.species]["mode"],
            "bending_plane": self.plane,
            "model": self.model.params(),
            "loop": self.plan.as_dict(),
            "grid": list(self.grid),
            "patches": self.body.n_patches,
            "curves_per_body": int(self.body.chain.shape[0]),
            "K": self.K,
            "fins": [f.name for f in self.fins],
            "spine_length": self.spine_length,
            "body_end": self.body_end,
            "units": "model (body length L = 1, snout at the origin, tail tip at z = -1)",
            "forward": bool(self.options.forward),
            "nominal_speed_L_per_s": self.nominal_speed,
        }
        p.update(self.flags)
        if isinstance(self.model, PaperModel):
            p["table1_row"] = dict(PAPER_TABLE1[self.species])
            p["omega_unit"] = f"spine_length/2π = {self.model.omega_unit:.6g} L"
        if self.flags["recoil"]:
            p["recoil_mean_rate_residual"] = self.deformer.recoil_residual
        return p


#: Relative volume change above which the global per-frame volume correction is switched on.
VOLUME_TOLERANCE = 1e-3


def swim_cycle(species: str, options: SwimOptions | None = None, metrics: bool = True, progress=None):
    """A seamless swimming cycle of a built-in fish as an :class:`~pdeanim.animation.Animation`.

    Parameters
    ----------
    species : str
        One of :data:`SPECIES`.
    options : SwimOptions
    metrics : bool
        Measure the cycle (:func:`pdeanim.metrics.swim.cycle_metrics`) into
        ``metadata["metrics"]``.

    Returns
    -------
    Animation
        Frames (F, V, 3) on [0, T), faces, the moved midline per frame as ``spine``
        (F, 101, 3), and ``metadata`` = every parameter (+ metrics, + the loop note).
    """
    import time

    from ..animation import Animation

    rig = FishRig(species, options)
    t0 = time.perf_counter()
    X, state = rig.frames()
    elapsed = time.perf_counter() - t0
    if rig.flags["preserve_volume"]:
        from ..metrics.swim import volume_change

        # the local correction is exact in the continuum; on the mesh add the global step if needed
        if volume_change(X, rig.body_faces, rig.rest_vertices()) > VOLUME_TOLERANCE:
            rig.volume_iterations = 2
            X, state = rig.frames()
    spine = rig.spine_samples(state)
    meta = {"generator": "pdeanim swim", "parameters": rig.parameters(), "part_names": rig.part_names,
            "time_per_frame_s": elapsed / len(X)}
    if rig.plan.message:
        meta["loop_note"] = rig.plan.message
    anim = Animation(X, rig.faces, rig.plan.fps, spine, meta, name=f"{species}_swim")
    if metrics:
        from ..metrics.swim import cycle_metrics

        meta["metrics"] = cycle_metrics(rig, anim, state)
        meta["metrics"]["time_per_frame_s"] = elapsed / len(X)
    anim.rig = rig  # for callers that want the fins, the deformer or the rest grid
    return anim


def swim_mesh(mesh_path, species: str, options: SwimOptions | None = None, progress: bool = False,
              method: str = "closest", frame0_is_mesh: bool = False):
    """Swim the user's fish mesh: fit a PDE body to it, swim the body, carry the motion back.

    The fit (:func:`pdeanim.extract.fit.fit_mesh`) gives a chain of curves in the
    model frame (L = 1, snout at the origin, body along −Z); that body swims like
    a built-in one with the species' motion (its fins, if any, are inside its
    sections, so nothing is re-blended); the mesh is bound once at rest to the PDE
    surface (:func:`pdeanim.transfer.bind`, closest point, axial weight for fish)
    and every frame adds the surface's displacement at the bound points.

    With ``frame0_is_mesh`` the displacement is taken relative to frame 0 instead of
    the rest pose, so frame 0 is the input mesh bit for bit; the price is that the
    whole cycle then carries frame 0's bend, negated, as a constant offset (the
    temporal harmonics, hence the wave metrics, are unchanged).

    Returns
    -------
    Animation
        The mesh's own vertices (file order, its units and axes) and faces, frame
        k = mesh + displacement at t_k (from rest, or from frame 0); ``metadata`` holds the parameters, the fit
        report, the binding and the metrics (spine metrics of the PDE cycle, and
        ``from_vertices`` read from the mesh frames).
    """
    from ..animation import Animation
    from ..extract.fit import fit_mesh
    from ..metrics.swim import cycle_metrics, frames_report
    from ..transfer import FISH_AXIAL_WEIGHT, FISH_FAR, bind

    import time

    fit = fit_mesh(mesh_path, progress=progress)
    rig = FishRig(species, options, body=fit.curve_set.body())
    t0 = time.perf_counter()
    X, state = rig.frames()
    elapsed = time.perf_counter() - t0
    pde = Animation(X, rig.faces, rig.plan.fps, rig.spine_samples(state), {}, name=f"{species}_swim_pde")
    # the far field blends vertices that stand off the PDE surface (thin fins) from their neighbours
    binding = bind(method, rig.rest_vertices(), rig.faces, fit.mesh.vertices, fit.alignment, FISH_AXIAL_WEIGHT,
                   target_faces=fit.mesh.faces, far=FISH_FAR)
    rest = binding.source_rest
    # frame0_is_mesh: displacements from frame 0, so frame 0 is the mesh bit for bit; the cycle then carries
    # frame 0's bend, negated, as a constant offset (about 1.5 % volume drift on Blub); from the straight rest
    # pose instead the motion is faithful (no flipped triangles, 0.05 % volume on Blub) but frame 0 is bent.
    frames = binding.apply(X - (X[:1] - rest[None]) if frame0_is_mesh else X)
    spine = fit.alignment.to_mesh(pde.spine.reshape(-1, 3)).reshape(pde.spine.shape)
    metrics = cycle_metrics(rig, pde, state)
    metrics["time_per_frame_s"] = elapsed / len(X)
    snout = fit.alignment.to_mesh(np.zeros((1, 3)))[0]
    speed = rig.nominal_speed
    # measured on the vertices the faces use (a stray unreferenced vertex says nothing about the swim), and a
    # report that cannot be made must not cost the user the animation
    used = np.unique(np.asarray(fit.mesh.faces))
    try:
        metrics["from_vertices"] = frames_report(frames[:, used], rig.plan.fps, speed=speed if speed > 0 else None,
                                                 head=snout)
    except PdeanimError as exc:
        metrics["from_vertices"] = {"error": str(exc)}
    for key in ("envelope", "envelope_xi"):
        metrics["from_vertices"].pop(key, None)
    d = binding.distance
    meta = {"generator": "pdeanim swim --mesh", "source_mesh": str(mesh_path), "parameters": rig.parameters(),
            "fit": fit.report, "alignment": fit.alignment.to_dict(),
            "transfer": {"method": binding.method, "axial_weight": FISH_AXIAL_WEIGHT, "far_field": list(FISH_FAR),
                         "displacement_from": "frame 0" if frame0_is_mesh else "rest pose",
                         "target_vertices": int(len(fit.mesh.vertices)),
                         "bind_distance_model_units": {"mean": float(d.mean()), "max": float(d.max())}},
            "metrics": metrics, "units": "mesh (the input's own units and axes)"}
    if rig.plan.message:
        meta["loop_note"] = rig.plan.message
    anim = Animation(frames, np.asarray(fit.mesh.faces, dtype=np.int64), rig.plan.fps, spine, meta,
                     name=f"{species}_swim")
    anim.rig = rig
    anim.fit = fit
    return anim
