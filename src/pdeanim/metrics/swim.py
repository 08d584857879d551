"""Swimming metrics computed from midlines or from vertex positions alone.

Every function takes plain arrays. The lateral displacement ``y`` of a midline
is an (F, S) array: F frames on [0, T) (frame F would repeat frame 0 and is not
stored), S stations from head (index 0) to tail. See
``shared/reference/fish-swimming.md`` §5 for what each metric should read.

* :func:`seam_error` (M1), :func:`seam_continuity`
* :func:`amplitude_envelope` (M2), :func:`phase_profile`
* :func:`wavelength` and wave direction, :func:`travelling_index` (M3, Feeny's
  complex orthogonal decomposition: 0 for a standing wave)
* :func:`strouhal` (M4)
* :func:`midline_lengths`, :func:`length_change` (M5)
* :func:`mesh_volume`, :func:`volume_change` (M6)
* :func:`lateral_from_frames`: the outsider's pipeline (body axis from the mean
  shape, lateral displacement per axial bin) that reads a swimming cycle from
  nothing but vertex positions, and :func:`frames_report` built on it.
"""

from __future__ import annotations

import numpy as np

from ..errors import PdeanimError

#: Below this travelling index a wave is reported as standing (no direction).
STANDING_INDEX = 0.05


def _as_y(y) -> np.ndarray:
    y = np.asarray(y, dtype=float)
    if y.ndim != 2 or y.shape[0] < 3:
        raise PdeanimError(f"lateral displacement must have shape (F >= 3, S), got {y.shape}")
    return y


def dominant_harmonic(y) -> int:
    """Index k >= 1 of the temporal harmonic holding most energy (cycles per loop)."""
    y = _as_y(y)
    spec = np.abs(np.fft.rfft(y - y.mean(axis=0), axis=0)) ** 2
    e = spec[1:].sum(axis=1)
    return int(np.argmax(e) + 1)


def fundamental(y, harmonic: int | None = None) -> np.ndarray:
    """Complex temporal Fourier coefficient of every station, (S,).

    ``y ≈ mean + Re(c e^{i 2π k t / T})`` for the chosen harmonic ``k``
    (default: the dominant one); |c| is the half amplitude.
    """
    y = _as_y(y)
    k = dominant_harmonic(y) if harmonic is None else int(harmonic)
    F = y.shape[0]
    return 2.0 * np.fft.fft(y, axis=0)[k] / F


def amplitude_envelope(y, harmonic: int | None = None) -> np.ndarray:
    """Half amplitude of the fundamental at each station (same units as y), (S,)."""
    return np.abs(fundamental(y, harmonic))


def phase_profile(y, harmonic: int | None = None) -> np.ndarray:
    """Unwrapped phase of the fundamental along the body (radians), (S,)."""
    return np.unwrap(np.angle(fundamental(y, harmonic)))


def wavelength(xi, y, xi_min: float = 0.2, harmonic: int | None = None) -> tuple[float, str]:
    """Body wavelength (units of ξ) and wave direction from the phase slope.

    A linear fit of the unwrapped phase against ξ over ``ξ >= xi_min``, weighted by
    the amplitude squared, gives ``dφ/dξ``; λ = 2π / |dφ/dξ|. With
    ``y = A sin(2π(f t − ξ/λ))`` the phase falls along the body: "head-to-tail".

    Returns
    -------
    (lam, direction) with direction "head-to-tail", "tail-to-head" or "none".
    """
    xi = np.asarray(xi, dtype=float)
    c = fundamental(y, harmonic)
    sel = xi >= xi_min
    if sel.sum() < 3:
        raise PdeanimError("wavelength needs at least 3 stations behind xi_min")
    amp = np.abs(c[sel])
    phase = np.unwrap(np.angle(c[sel]))
    wts = amp ** 2
    if not np.any(wts > 0):
        return float("inf"), "none"
    X = np.stack([xi[sel], np.ones(sel.sum())], axis=1)
    coef = np.linalg.lstsq(X * wts[:, None] ** 0.5, phase * wts ** 0.5, rcond=None)[0]
    slope = coef[0]
    if abs(slope) < 1e-9:
        return float("inf"), "none"
    return float(2 * np.pi / abs(slope)), ("head-to-tail" if slope < 0 else "tail-to-head")


def travelling_index(y) -> float:
    """Feeny's travelling index of a wave (complex orthogonal decomposition).

    The analytic signal of each station's time series (negative frequencies
    removed) gives a complex matrix Z (F, S); its dominant complex mode q (the top
    eigenvector of Z^H Z) is split into Re q and Im q, and the index is the ratio
    of the smaller to the larger singular value of [Re q, Im q]. 0 is a pure
    standing wave, 1 a pure travelling wave with uniform amplitude (Feeny 2008,
    J. Sound Vib. 310).
    """
    y = _as_y(y)
    F = y.shape[0]
    Y = np.fft.fft(y - y.mean(axis=0), axis=0)
    h = np.zeros(F)
    h[0] = 1.0
    if F % 2 == 0:
        h[1:F // 2] = 2.0
        h[F // 2] = 1.0
    else:
        h[1:(F + 1) // 2] = 2.0
    Z = np.fft.ifft(Y * h[:, None], axis=0)
    R = Z.conj().T @ Z / F
    vals, vecs = np.linalg.eigh(R)
    q = vecs[:, -1]
    if vals[-1] <= 0:
        return 0.0
    sv = np.linalg.svd(np.stack([q.real, q.imag], axis=1), compute_uv=False)
    return float(sv[1] / sv[0]) if sv[0] > 0 else 0.0


def strouhal(frequency: float, tail_amplitude: float, speed: float) -> float:
    """St = f · A_pp / U with A_pp = 2 × the tail half amplitude."""
    if not speed > 0:
        return float("nan")
    return float(frequency * 2.0 * tail_amplitude / speed)


def midline_lengths(midlines) -> np.ndarray:
    """Polyline length of each frame's midline, (F,) from (F, S, 3)."""
    m = np.asarray(midlines, dtype=float)
    return np.linalg.norm(np.diff(m, axis=-2), axis=-1).sum(axis=-1)


def length_change(midlines, rest=None) -> float:
    """max |ℓ(t)/ℓ_rest − 1| over the frames (rest: (S, 3), default frame 0)."""
    lengths = midlines_lengths = midline_lengths(midlines)
    ref = midline_lengths(rest) if rest is not None else midlines_lengths[0]
    return float(np.max(np.abs(lengths / ref - 1.0)))


def mesh_volume(vertices, faces) -> np.ndarray:
    """Signed volume of a closed triangle mesh (divergence theorem); vertices (..., V, 3)."""
    v = np.asarray(vertices, dtype=float)
    f = np.asarray(faces)
    a, b, c = v[..., f[:, 0], :], v[..., f[:, 1], :], v[..., f[:, 2], :]
    # a · (b × c), written out: np.cross is slow on large stacks
    det = (a[..., 0] * (b[..., 1] * c[..., 2] - b[..., 2] * c[..., 1])
           + a[..., 1] * (b[..., 2] * c[..., 0] - b[..., 0] * c[..., 2])
           + a[..., 2] * (b[..., 0] * c[..., 1] - b[..., 1] * c[..., 0]))
    return det.sum(axis=-1) / 6.0


def volume_change(frames, faces, rest=None) -> float:
    """max |V(t)/V_rest − 1| over the frames (rest vertices default: frame 0)."""
    vol = mesh_volume(frames, faces)
    ref = mesh_volume(rest, faces) if rest is not None else vol[0]
    return float(np.max(np.abs(vol / ref - 1.0)))


def seam_error(frame_at_T, frame_0, length: float = 1.0) -> float:
    """max_v ‖x_v(T) − x_v(0)‖ / L: the jump at the seam of an analytic generator."""
    d = np.asarray(frame_at_T, dtype=float) - np.asarray(frame_0, dtype=float)
    return float(np.max(np.linalg.norm(d, axis=-1)) / length)


def seam_continuity(frames) -> float:
    """Velocity continuity across the seam, from stored frames only.

    The ratio of the largest second difference ``x_{k+1} − 2x_k + x_{k−1}`` at the
    seam (k = 0 and k = F−1, wrapping round) to the largest elsewhere. About 1 (or
    less) for a seamless loop; much larger when the last frame does not lead back
    into the first.
    """
    X = np.asarray(frames, dtype=float)
    F = X.shape[0]
    if F < 4:
        raise PdeanimError("seam continuity needs at least 4 frames")
    d2 = np.roll(X, -1, axis=0) - 2 * X + np.roll(X, 1, axis=0)
    mag = np.linalg.norm(d2, axis=-1).max(axis=-1)
    inner = mag[1:-1].max()
    return float(max(mag[0], mag[-1]) / inner) if inner > 0 else float(max(mag[0], mag[-1]) > 0)


# --------------------------------------------------------------------------- from vertices only

def lateral_from_frames(frames, n_bins: int = 40, head: np.ndarray | None = None, lateral=None):
    """Read a swimming cycle from vertex positions alone.

    The body axis is the first principal direction of the cycle's mean shape; the
    vertices are binned along it; the lateral direction is the direction
    perpendicular to the axis along which the bin centroids move most. The head
    is the end that moves least (or the end nearest ``head``).

    Parameters
    ----------
    frames : (F, V, 3) array
    n_bins : int
    head : (3,) array, optional
        A point near the snout, to orient the axis.
    lateral : (3,) array, optional
        Force the lateral direction.

    Returns
    -------
    dict with ``xi`` (n,) bin centres from head (0) to tail (1), ``y`` (F, n) lateral
    displacement, ``centroids`` (F, n, 3), ``axis`` (3,), ``lateral`` (3,), ``length``
    (extent along the axis) and ``counts`` (n,) vertices per bin.
    """
    X = np.asarray(frames, dtype=float)
    mean = X.mean(axis=0)
    c0 = mean.mean(axis=0)
    _, _, vt = np.linalg.svd(mean - c0, full_matrices=False)
    axis = vt[0]
    proj = (mean - c0) @ axis
    lo, hi = proj.min(), proj.max()
    edges = np.linspace(lo, hi, n_bins + 1)
    which = np.clip(np.searchsorted(edges, proj, side="right") - 1, 0, n_bins - 1)
    counts = np.bincount(which, minlength=n_bins)
    ok = counts > 0
    sums = np.zeros((X.shape[0], n_bins, 3))
    for k in range(3):
        sums[..., k] = np.stack([np.bincount(which, weights=X[f, :, k], minlength=n_bins) for f in range(X.shape[0])])
    cent = sums[:, ok] / counts[ok][None, :, None]
    xi = 0.5 * (edges[:-1] + edges[1:])[ok]
    disp = cent - cent.mean(axis=0)
    disp_perp = disp - (disp @ axis)[..., None] * axis
    if lateral is None:
        _, _, vt2 = np.linalg.svd(disp_perp.reshape(-1, 3), full_matrices=False)
        lateral = vt2[0]
    lateral = np.asarray(lateral, dtype=float)
    lateral = lateral - (lateral @ axis) * axis
    lateral /= np.linalg.norm(lateral)
    y = disp_perp @ lateral
    amp = amplitude_envelope(y)
    flip = False
    if head is not None:
        flip = abs(np.asarray(head) @ axis - (c0 @ axis + hi)) < abs(np.asarray(head) @ axis - (c0 @ axis + lo))
    else:
        k = max(1, len(amp) // 5)
        flip = amp[:k].mean() > amp[-k:].mean()
    length = hi - lo
    xi = (xi - lo) / length
    if flip:
        xi = 1.0 - xi[::-1]
        y = y[:, ::-1]
        cent = cent[:, ::-1]
        axis = -axis
    return {"xi": xi, "y": y, "centroids": cent, "axis": axis, "lateral": lateral, "length": float(length),
            "counts": counts[ok][::-1] if flip else counts[ok]}


def frames_report(frames, fps: float, n_bins: int = 40, speed: float | None = None, head=None,
                  xi_min: float = 0.2) -> dict:
    """Swimming metrics from vertex positions alone (see :func:`lateral_from_frames`).

    Lengths are reported as fractions of the measured body length. ``speed`` (L/s)
    gives the Strouhal number.
    """
    X = np.asarray(frames, dtype=float)
    F = X.shape[0]
    lat = lateral_from_frames(X, n_bins=n_bins, head=head)
    y = lat["y"] / lat["length"]
    k = dominant_harmonic(y)
    amp = amplitude_envelope(y, k)
    lam, direction = wavelength(lat["xi"], y, xi_min=xi_min, harmonic=k)
    f = k * fps / F
    lengths = midline_lengths(lat["centroids"])
    ti = travelling_index(y)
    if ti < STANDING_INDEX:
        direction = "standing"
    out = {
        "bins": int(len(lat["xi"])),
        "harmonic": int(k),
        "frequency_hz": float(f),
        "tail_amplitude": float(amp[-1]),
        "head_amplitude": float(amp[0]),
        "envelope": amp.tolist(),
        "envelope_xi": lat["xi"].tolist(),
        "envelope_min_xi": float(lat["xi"][int(np.argmin(amp))]),
        "wavelength": lam,
        "direction": direction,
        "travelling_index": ti,
        "midline_length_change": float(np.max(np.abs(lengths / lengths.mean() - 1.0))),
        "seam_continuity": seam_continuity(X),
        "length_model_units": lat["length"],
    }
    if speed is not None:
        out["strouhal"] = strouhal(f, amp[-1], speed)
    return out


# --------------------------------------------------------------------------- a whole cycle

def cycle_metrics(rig, animation, state) -> dict:
    """Every metric of a swimming cycle made by :class:`pdeanim.motion.swim.FishRig`.

    Spine metrics use the moved midline at 101 stations from snout to tail tip; the
    ``from_vertices`` block re-reads the cycle from the vertex positions alone.
    Lengths are fractions of L (model units, L = 1).
    """
    T = rig.plan.period
    X_T, _ = rig.frames([T])
    shift = np.zeros(3)
    speed = rig.nominal_speed
    if rig.options.forward:
        shift[2] = speed * T
    seam = seam_error(X_T[0] - shift, animation.frames[0])
    tail = rig.tail_xi
    xi = np.linspace(0.0, tail, 101)
    y = rig.lateral(state, xi)  # model units = fractions of L
    xi = xi / tail
    k = dominant_harmonic(y)
    env = amplitude_envelope(y, k)
    lam, direction = wavelength(xi, y, harmonic=k)
    ti = travelling_index(y)
    if ti < STANDING_INDEX:
        direction = "standing"
    f = k / T
    d = rig.deformer
    inside = d.xi <= tail + 1e-12
    centre = state.centre[:, inside]
    if rig.options.forward:
        centre = centre - (speed * state.t)[:, None, None] * np.array([0.0, 0.0, 1.0])
    rest_mid = d.rest[inside]
    from ..motion.swim import PaperModel

    out = {
        "seam_error": seam,
        "seam_continuity": seam_continuity(animation.frames),
        "frequency_hz": f,
        "cycles_per_loop": int(k),
        "tail_amplitude": float(env[-1]),
        "head_amplitude": float(env[0]),
        "envelope_xi": xi[::5].tolist(),
        "envelope": env[::5].tolist(),
        "envelope_min_xi": float(xi[int(np.argmin(env[:90]))]),
        "wavelength": lam,
        "direction": direction,
        "travelling_index": ti,
        "midline_length_change": length_change(centre, rest_mid),
        "volume_change": volume_change(animation.frames, rig.body_faces, rig.rest_vertices()),
        "fin_gap_max": max(rig.fin_gaps().values(), default=0.0),
        "speed_L_per_s": speed if speed > 0 else None,
        "strouhal": strouhal(f, env[-1], speed) if speed > 0 else None,
        "slip": getattr(rig.model, "slip", None),
    }
    if isinstance(rig.model, PaperModel):
        out["table1_nodes_xi"] = (rig.model.nodes() * rig.spine_length).tolist()
    if d.slope_clipped:
        out["note"] = "the fitted spine bends in the swimming plane; where it turns, the lateral slope was limited"
    try:
        out["from_vertices"] = frames_report(animation.frames, animation.fps, speed=speed if speed > 0 else None,
                                             head=np.zeros(3))
        out["from_vertices"].pop("envelope")
        out["from_vertices"].pop("envelope_xi")
    except PdeanimError as exc:  # pragma: no cover - very coarse grids
        out["from_vertices"] = {"error": str(exc)}
    return out


def format_report(metrics: dict) -> str:
    """A readable table of :func:`cycle_metrics`."""
    def fmt(v):
        if v is None:
            return "-"
        if isinstance(v, float):
            return f"{v:.4g}"
        return str(v)

    rows = [
        ("seam error / L", "seam_error"), ("seam continuity (1 = smooth)", "seam_continuity"),
        ("frequency (Hz)", "frequency_hz"), ("tail amplitude / L (half)", "tail_amplitude"),
        ("head amplitude / L (half)", "head_amplitude"), ("envelope minimum at x/L", "envelope_min_xi"),
        ("wavelength / L", "wavelength"), ("wave direction", "direction"),
        ("travelling index (0 = standing)", "travelling_index"), ("Strouhal number", "strouhal"),
        ("speed U (L/s)", "speed_L_per_s"), ("midline length change", "midline_length_change"),
        ("volume change", "volume_change"), ("fin gap to body / L", "fin_gap_max"),
        ("time per frame (s)", "time_per_frame_s"),
    ]
    lines = ["metric                              spine        vertices"]
    fv = metrics.get("from_vertices", {})
    for label, key in rows:
        lines.append(f"{label:34s}  {fmt(metrics.get(key)):>11s}  {fmt(fv.get(key)) if key in fv else '':>10s}")
    env = metrics.get("envelope")
    if env:
        lines.append("envelope A(x)/L at x = " + " ".join(f"{x:.2f}" for x in metrics["envelope_xi"][::2]))
        lines.append("                       " + " ".join(f"{a:.3f}" for a in env[::2]))
    if metrics.get("table1_nodes_xi") is not None:
        lines.append("Table 1 nodes at x/L = " + ", ".join(f"{x:.3f}" for x in metrics["table1_nodes_xi"]))
    return "\n".join(lines)
