"""Built-in fish: PDE bodies from cross-section curves, with blended fins.

Each species is a chain of ``3p + 1`` elliptical cross-section curves (order 4,
``p`` patches) whose half-width ``w(ξ)`` and half-height ``h(ξ)`` follow a
profile of the animal (:data:`PROFILES`, stations as fractions of the total
length ``L``). The snout and the end of the body are collapsed to points. The
fins are child patches blended onto the body (the paper's blending): each is
given by a blend curve on the body surface (curve 0, evaluated on the possibly
moved body so the fin stays attached) and three further curves.

Geometry follows ``docs/conventions.md``: snout at the origin, body along −Z,
the tail tip (caudal fin trailing edge) at ``z = −L`` with ``L = 1``, dorsal +Y,
lateral X. A cross-section curve is sampled at ``v_j = 2πj/K`` with ``v = 0`` on
the +X side and ``v = π/2`` on the back, which makes ``X_u × X_v`` point outward.

Profile sources (all numbers are fractions of L; they are smooth, rounded
renderings of the cited shapes, not measurements):

* eel: American eel width (peak ≈ 0.05 L full width at 0.1 L, ≈ 0.04 along the
  trunk, tapering), ``tytell/fishmechr`` ``data/fishwidth.rda`` (CC BY 4.0);
  depth slightly above width, rising where the median fins start.
* trout: rainbow trout body depth ≈ 0.2 L, width ≈ 0.55 × depth, caudal fin
  ≈ 16 % of total length (common morphometrics of *Oncorhynchus mykiss*).
* tropical: a deep-bodied carangid (jack/trevally), depth ≈ 0.31 L, narrow
  peduncle, deeply forked caudal fin.
* shark: lamnid (mako-like) fineness ratio ≈ 5; thickness shape after the
  WaterLily dogfish spline (0.02, 0.07, 0.06, 0.048, 0.03, 0.019, 0.01 L at 7
  stations, Weymouth 2021), with a lunate caudal fin.
* dolphin: bottlenose dolphin, maximum diameter ≈ 0.2 L (fineness ratio ≈ 5),
  laterally compressed peduncle, horizontal flukes spanning ≈ 0.25 L.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import PdeanimError

TWO_PI = 2.0 * np.pi

#: Species names (same order as pdeanim.motion.swim.SPECIES).
SPECIES = ("eel", "trout", "tropical", "shark", "dolphin")

LATIN = {
    "eel": "Anguilla rostrata (anguilliform)",
    "trout": "Oncorhynchus mykiss (subcarangiform)",
    "tropical": "Caranx sp., a jack (carangiform)",
    "shark": "Isurus oxyrinchus, a mako (thunniform)",
    "dolphin": "Tursiops truncatus (thunniform, cetacean)",
}

#: Body profiles: stations ξ (fraction of L from the snout), half-width w and
#: half-height h (fractions of L). The last station is the end of the body, where
#: the caudal fin takes over.
PROFILES = {
    "eel": {
        "xi": [0.0, 0.03, 0.10, 0.20, 0.40, 0.60, 0.80, 0.90, 0.96],
        "w": [0.0, 0.016, 0.025, 0.022, 0.020, 0.017, 0.011, 0.007, 0.0],
        "h": [0.0, 0.016, 0.027, 0.030, 0.031, 0.029, 0.024, 0.017, 0.0],
    },
    "trout": {
        "xi": [0.0, 0.03, 0.10, 0.20, 0.30, 0.40, 0.50, 0.60, 0.70, 0.78, 0.84],
        "w": [0.0, 0.024, 0.044, 0.054, 0.057, 0.054, 0.047, 0.037, 0.026, 0.016, 0.0],
        "h": [0.0, 0.030, 0.068, 0.093, 0.104, 0.103, 0.094, 0.077, 0.057, 0.042, 0.0],
    },
    "tropical": {
        "xi": [0.0, 0.03, 0.10, 0.20, 0.30, 0.40, 0.50, 0.60, 0.70, 0.76, 0.80],
        "w": [0.0, 0.020, 0.038, 0.048, 0.051, 0.049, 0.042, 0.032, 0.020, 0.012, 0.0],
        "h": [0.0, 0.040, 0.100, 0.140, 0.155, 0.150, 0.130, 0.095, 0.052, 0.026, 0.0],
    },
    "shark": {
        "xi": [0.0, 0.03, 0.10, 0.20, 0.30, 0.40, 0.50, 0.60, 0.70, 0.76, 0.80],
        "w": [0.0, 0.025, 0.060, 0.080, 0.085, 0.080, 0.068, 0.050, 0.030, 0.018, 0.0],
        "h": [0.0, 0.024, 0.063, 0.088, 0.095, 0.090, 0.076, 0.056, 0.034, 0.022, 0.0],
    },
    "dolphin": {
        "xi": [0.0, 0.03, 0.08, 0.15, 0.25, 0.35, 0.45, 0.55, 0.65, 0.75, 0.83, 0.88],
        "w": [0.0, 0.020, 0.045, 0.070, 0.090, 0.095, 0.090, 0.075, 0.055, 0.030, 0.014, 0.0],
        "h": [0.0, 0.020, 0.050, 0.075, 0.095, 0.100, 0.097, 0.086, 0.070, 0.047, 0.030, 0.0],
    },
}


@dataclass(frozen=True)
class FinSpec:
    """One fin, blended onto the body.

    kind "blend": a fin grown from an elliptical blend region centred at
    (``xi``, ``v``) on the body, of ``chord`` (along the body) and ``thickness``
    (across), reaching ``span`` out along the surface normal, its tip swept back
    by ``sweep`` (fractions of L). ``tilt`` turns the outward direction towards
    the back (radians), for pectoral fins.

    kind "caudal": a fin that wraps the end of the body from the ring at ``xi``
    back to a trailing edge at ξ = 1. ``span`` (upper lobe) and ``span2``
    (lower lobe) are the half-spans of the trailing edge, ``fork`` the depth of
    its notch (fraction of L), ``orientation`` "vertical" (fish) or
    "horizontal" (dolphin flukes).
    """

    name: str
    kind: str
    xi: float
    v: float = 0.0
    chord: float = 0.1
    thickness: float = 0.012
    span: float = 0.08
    span2: float | None = None
    sweep: float = 0.04
    tilt: float = 0.0
    fork: float = 0.0
    orientation: str = "vertical"


FINS = {
    "eel": [
        FinSpec("caudal", "caudal", xi=0.925, span=0.030, span2=0.030, fork=0.0),
        FinSpec("dorsal", "blend", xi=0.66, v=np.pi / 2, chord=0.16, thickness=0.008, span=0.022, sweep=0.03),
        FinSpec("anal", "blend", xi=0.67, v=3 * np.pi / 2, chord=0.14, thickness=0.008, span=0.020, sweep=0.03),
        FinSpec("pectoral_left", "blend", xi=0.12, v=np.pi + 0.25, chord=0.03, thickness=0.006, span=0.03, sweep=0.02, tilt=0.5),
        FinSpec("pectoral_right", "blend", xi=0.12, v=-0.25, chord=0.03, thickness=0.006, span=0.03, sweep=0.02, tilt=0.5),
    ],
    "trout": [
        FinSpec("caudal", "caudal", xi=0.785, span=0.095, span2=0.095, fork=0.03),
        FinSpec("dorsal", "blend", xi=0.40, v=np.pi / 2, chord=0.11, thickness=0.012, span=0.085, sweep=0.05),
        FinSpec("anal", "blend", xi=0.61, v=3 * np.pi / 2, chord=0.08, thickness=0.010, span=0.06, sweep=0.04),
        FinSpec("pectoral_left", "blend", xi=0.21, v=np.pi + 0.75, chord=0.05, thickness=0.008, span=0.07, sweep=0.05, tilt=0.6),
        FinSpec("pectoral_right", "blend", xi=0.21, v=-0.75, chord=0.05, thickness=0.008, span=0.07, sweep=0.05, tilt=0.6),
    ],
    "tropical": [
        FinSpec("caudal", "caudal", xi=0.765, span=0.13, span2=0.13, fork=0.09),
        FinSpec("dorsal", "blend", xi=0.40, v=np.pi / 2, chord=0.14, thickness=0.012, span=0.09, sweep=0.07),
        FinSpec("anal", "blend", xi=0.55, v=3 * np.pi / 2, chord=0.12, thickness=0.012, span=0.08, sweep=0.06),
        FinSpec("pectoral_left", "blend", xi=0.25, v=np.pi + 0.5, chord=0.05, thickness=0.008, span=0.10, sweep=0.08, tilt=0.8),
        FinSpec("pectoral_right", "blend", xi=0.25, v=-0.5, chord=0.05, thickness=0.008, span=0.10, sweep=0.08, tilt=0.8),
    ],
    "shark": [
        FinSpec("caudal", "caudal", xi=0.765, span=0.16, span2=0.12, fork=0.10),
        FinSpec("dorsal", "blend", xi=0.39, v=np.pi / 2, chord=0.12, thickness=0.016, span=0.11, sweep=0.06),
        FinSpec("pectoral_left", "blend", xi=0.25, v=np.pi + 0.6, chord=0.09, thickness=0.012, span=0.16, sweep=0.08, tilt=0.7),
        FinSpec("pectoral_right", "blend", xi=0.25, v=-0.6, chord=0.09, thickness=0.012, span=0.16, sweep=0.08, tilt=0.7),
    ],
    "dolphin": [
        FinSpec("flukes", "caudal", xi=0.845, span=0.13, span2=0.13, fork=0.025, orientation="horizontal"),
        FinSpec("dorsal", "blend", xi=0.47, v=np.pi / 2, chord=0.11, thickness=0.016, span=0.075, sweep=0.07),
        FinSpec("pectoral_left", "blend", xi=0.22, v=np.pi + 0.8, chord=0.06, thickness=0.012, span=0.11, sweep=0.06, tilt=0.8),
        FinSpec("pectoral_right", "blend", xi=0.22, v=-0.8, chord=0.06, thickness=0.012, span=0.11, sweep=0.06, tilt=0.8),
    ],
}

#: Patches per body (3p + 1 curves).
N_PATCHES = 5


def species_names() -> tuple[str, ...]:
    """The built-in species, e.g. ``("eel", "trout", "tropical", "shark", "dolphin")``."""
    return SPECIES


def check_species(name: str) -> str:
    if name not in SPECIES:
        raise PdeanimError(f"species {name!r} is unknown; valid species: {', '.join(SPECIES)}")
    return name


def body_end(name: str) -> float:
    """ξ (fraction of L) where the PDE body ends and the caudal fin continues."""
    return float(PROFILES[check_species(name)]["xi"][-1])


def profile(name: str):
    """(w, h) as PCHIP interpolants of ξ for ``name`` (half-width, half-height, fractions of L)."""
    from scipy.interpolate import PchipInterpolator

    p = PROFILES[check_species(name)]
    return PchipInterpolator(p["xi"], p["w"]), PchipInterpolator(p["xi"], p["h"])


def _ellipse(w, h, z, K):
    v = TWO_PI * np.arange(K) / K
    return np.stack([w * np.cos(v), h * np.sin(v), np.full(K, z)], axis=1)


def fish_curves(name: str, patches: int = N_PATCHES, K: int = 40) -> np.ndarray:
    """The body's boundary curves, (3p + 1, K, 3), model units (L = 1).

    Through-curves ``3k`` are cross-sections at ξ_k = k ξ_end / p; the control
    curves ``3k + 1``, ``3k + 2`` are placed a third of a patch away along the
    profile's slope (Hermite to Bézier), so the chain is C1 and the spine (the
    cubic Bézier of the curve means) runs straight along −Z at uniform speed.
    The first and last curves are collapsed to points (snout, end of the body);
    the snout's control curve sits in the snout's plane so the nose is rounded.
    """
    check_species(name)
    if patches < 1 or K < 4:
        raise PdeanimError(f"fish_curves needs patches >= 1 and K >= 4, got {patches}, {K}")
    w, h = profile(name)
    dw, dh = w.derivative(), h.derivative()
    xe = body_end(name)
    knots = np.linspace(0.0, xe, patches + 1)
    d = xe / patches
    curves = []
    for k in range(patches):
        x0, x1 = knots[k], knots[k + 1]
        curves.append(_ellipse(w(x0), h(x0), -x0, K))
        if k == 0:
            # rounded snout: a control curve in the snout's own plane (X_u radial at u = 0)
            r = 0.55
            curves.append(_ellipse(w(r * d / 3) * 1.25, h(r * d / 3) * 1.25, -0.0, K))
        else:
            curves.append(_ellipse(w(x0) + d / 3 * dw(x0), h(x0) + d / 3 * dh(x0), -(x0 + d / 3), K))
        curves.append(_ellipse(max(w(x1) - d / 3 * dw(x1), 0.0), max(h(x1) - d / 3 * dh(x1), 0.0), -(x1 - d / 3), K))
    curves.append(_ellipse(0.0, 0.0, -xe, K))
    return np.array(curves)


def fish_body(name: str, patches: int = N_PATCHES, K: int = 40, children: bool = True):
    """The PDE body of ``name`` (pdeanim.pde.body.PDEBody), fins attached as children when possible."""
    from ..pde.body import PDEBody

    body = PDEBody.from_curves(fish_curves(name, patches, K), order=4, smoothing=1.0, scale=3.0)
    if children:
        for child in fin_children(name, body, K):
            body.add_child(child)
    return body


# --------------------------------------------------------------------------- fins

def _surface_frame(body, s, v, eps=1e-5):
    """Origin and orthonormal (along, side, normal) at global (s, v) by finite differences."""
    s = float(s)
    p = body.evaluate_at(np.array([s]), np.array([v]))[0]
    sp = body.evaluate_at(np.array([min(s + eps, 1.0)]), np.array([v]))[0]
    sm = body.evaluate_at(np.array([max(s - eps, 0.0)]), np.array([v]))[0]
    vp = body.evaluate_at(np.array([s]), np.array([v + eps]))[0]
    vm = body.evaluate_at(np.array([s]), np.array([v - eps]))[0]
    along = sp - sm
    along /= np.linalg.norm(along)
    side = vp - vm
    side -= (side @ along) * along
    side /= np.linalg.norm(side)
    normal = np.cross(along, side)
    return p, np.stack([along, side, normal])


def _s_of_xi(body, xi, n=2001):
    """Global body parameter s at arc length ξ along the rest spine (monotone interpolation)."""
    s = np.linspace(0, 1, n)
    sp = body.spine(s)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(sp, axis=0), axis=1))])
    return np.interp(xi, arc, s)


@dataclass
class Fin:
    """A fin ready to move: where its blend curve sits on the body and its other curves at rest.

    blend_s, blend_v : (K,) global body parameters of the blend curve (curve 0)
    rest_curves : (4, K, 3) the fin's boundary curves at rest (curve 0 on the body)
    spec : FinSpec
    """

    spec: FinSpec
    blend_s: np.ndarray
    blend_v: np.ndarray
    rest_curves: np.ndarray
    meta: dict = field(default_factory=dict)

    @property
    def name(self) -> str:
        return self.spec.name


def build_fins(name: str, body, K: int = 40) -> list[Fin]:
    """Rest curves of every fin of ``name`` on ``body`` (a PDEBody built by :func:`fish_body`)."""
    out = []
    for spec in FINS[check_species(name)]:
        j = np.arange(K)
        phi = TWO_PI * j / K
        if spec.kind == "caudal":
            s0 = _s_of_xi(body, spec.xi)
            bs = np.full(K, s0)
            # a ring round the body; warped slightly in v so that its circular mean (the
            # blended child's frame centre) is well defined: the back, v = π/2
            bv = phi - 0.05 * (1.0 - np.cos(phi))
            c0 = body.evaluate_at(bs, bv)
            centre = c0.mean(axis=0)
            z0 = centre[2]
            L_fin = 1.0 - spec.xi
            top, bot = spec.span, (spec.span2 if spec.span2 is not None else spec.span)
            wp = np.max(np.abs(c0[:, 0] - centre[0]))
            hp = np.max(np.abs(c0[:, 1] - centre[1]))
            c1 = c0.copy()
            c1[:, 2] = z0 - 0.18 * L_fin
            cs, sn = np.cos(phi), np.sin(phi)
            if spec.orientation == "vertical":
                lobe = np.where(sn >= 0, top, bot)
                c2 = np.stack([0.35 * wp * cs, centre[1] + 0.75 * lobe * sn, np.full(K, z0 - 0.65 * L_fin)], axis=1)
                ztip = -1.0 + spec.fork * (1.0 - np.abs(sn) ** 1.5)
                c3 = np.stack([0.0 * cs, centre[1] + lobe * sn, ztip], axis=1)
            else:
                c2 = np.stack([0.85 * top * cs, centre[1] + 0.3 * hp * sn, np.full(K, z0 - 0.55 * L_fin)], axis=1)
                ztip = -1.0 + spec.fork * (1.0 - np.abs(cs) ** 1.5)
                # swept flukes: the tips trail behind the notch less than a straight edge
                c3 = np.stack([top * cs, centre[1] + 0.0 * sn, ztip], axis=1)
            curves = np.stack([c0, c1, c2, c3])
        elif spec.kind == "blend":
            sc = _s_of_xi(body, spec.xi)
            origin, axes = _surface_frame(body, sc, spec.v)
            # blend ellipse: chord along the body, thickness across (converted to (s, v))
            ds_dxi = (_s_of_xi(body, spec.xi + 1e-4) - _s_of_xi(body, spec.xi - 1e-4)) / 2e-4
            xv = body.evaluate_at(np.array([sc, sc]), np.array([spec.v + 1e-5, spec.v - 1e-5]))
            dv_len = np.linalg.norm(xv[0] - xv[1]) / 2e-5  # |X_v|
            bs = sc + 0.5 * spec.chord * ds_dxi * np.cos(phi)
            bv = spec.v + 0.5 * spec.thickness / dv_len * np.sin(phi)
            c0 = body.evaluate_at(bs, bv)
            along, side, normal = axes
            out_dir = np.cos(spec.tilt) * normal + np.sin(spec.tilt) * along
            loc = c0 - origin
            la, lb = loc @ along, loc @ side
            def ring(scale_a, scale_b, height, back):
                return (origin + (scale_a * la)[:, None] * along + (scale_b * lb)[:, None] * side
                        + height * out_dir + back * along)
            c1 = ring(0.95, 0.9, 0.25 * spec.span, 0.1 * spec.sweep)
            c2 = ring(0.65, 0.55, 0.7 * spec.span, 0.55 * spec.sweep)
            c3 = ring(0.12, 0.1, spec.span, spec.sweep + 0.3 * spec.chord)
            curves = np.stack([c0, c1, c2, c3])
        else:
            raise PdeanimError(f"fin {spec.name!r}: kind {spec.kind!r} is unknown; valid kinds: blend, caudal")
        out.append(Fin(spec, bs, bv, curves))
    return out


def fin_children(name: str, body, K: int = 40):
    """The fins as :class:`pdeanim.pde.body.BlendedChild` objects, for a static body or a curve-set file.

    Each child's blend curve is the fin's in its parent patch's (u, v) domain and its
    local curves are the fin's rest curves expressed in the child's own frame, so
    ``child.curves_on(parent)`` gives back :func:`build_fins`'s curves on the rest body.
    Fins whose blend curve crosses a patch boundary are left out (none of the
    built-in ones do).
    """
    from ..pde.body import BlendedChild

    children = []
    for fin in build_fins(name, body, K):
        patch, u = body.locate(fin.blend_s)
        if np.any(patch != patch[0]):
            continue
        k = int(patch[0])
        uv = np.stack([u, fin.blend_v], axis=1)
        child = BlendedChild(name=fin.name, parent=k, blend_uv=uv, local_curves=np.zeros((3, K, 3)), order=4)
        # the child's frame depends on its normal sign, which add_child fixes; work it out the same way
        patch_obj = body.patches[k]
        uc, vc = child.center
        Xu, Xv = patch_obj.derivatives([uc], [vc])
        n = np.cross(Xu[0, 0], Xv[0, 0])
        radial = patch_obj.evaluate([uc], [vc])[0, 0] - patch_obj.spine([uc])[0]
        child.normal_sign = 1.0 if n @ radial >= 0 else -1.0
        origin, axes = child.frame(body.parent_evaluator(k))
        child.local_curves = (fin.rest_curves[1:] - origin) @ axes.T
        children.append(child)
    return children


def fish_curve_set(name: str, patches: int = N_PATCHES, K: int = 40):
    """The species as a :class:`pdeanim.io.curves.CurveSet` (save it with ``save_curves``)."""
    from ..io.curves import CurveSet
    from ..pde.body import PDEBody

    curves = fish_curves(name, patches, K)
    body = PDEBody.from_curves(curves, order=4, smoothing=1.0, scale=3.0)
    meta = {"species": name, "latin": LATIN[name], "profile": PROFILES[name], "body_end": body_end(name),
            "length": 1.0, "axes": "snout at the origin, body along -Z, dorsal +Y"}
    return CurveSet(curves=curves, order=4, smoothing=1.0, scale=3.0, units="model",
                    children=fin_children(name, body, K), metadata=meta)
