"""Built-in example curve sets for the PDE core (no input needed).

:func:`example_curves` is a streamlined body of 13 cross-section curves (four
order-4 patches) with a collapsed snout and tail, and a dorsal fin blended on
its second patch: the default of ``pdeanim demo`` and of the tests.
"""

from __future__ import annotations

import numpy as np

from ..io.curves import CurveSet
from ..pde.body import BlendedChild


def ring(width, height, z, K, y0=0.0):
    """(K, 3) ellipse of semi-axes ``width`` (x) and ``height`` (y) at depth z, centre (0, y0)."""
    v = 2 * np.pi * np.arange(K) / K
    return np.stack([width * np.cos(v), y0 + height * np.sin(v), np.full(K, float(z))], axis=1)


def example_curves(K: int = 40) -> CurveSet:
    """A streamlined body, body length 1 along −Z (snout at z = 0), with a dorsal fin.

    The 13 curves follow a NACA-like thickness law; every shared curve is the
    midpoint of its neighbours, so the body is C1 across patch joins.

    Returns
    -------
    CurveSet
        Order 4, smoothing 1, scale 3, one child ``dorsal_fin`` on patch 1.
    """
    # control sections along the body: z and half-width, half-height; midpoints inserted below
    z = np.linspace(0.0, -1.0, 13)
    t = -z
    thickness = 0.6 * (0.2969 * np.sqrt(t) - 0.1260 * t - 0.3516 * t ** 2 + 0.2843 * t ** 3 - 0.1036 * t ** 4)
    thickness[0] = thickness[-1] = 0.0
    width, height = 0.55 * thickness, 0.9 * thickness
    curves = np.stack([ring(w, h, zi, K) for w, h, zi in zip(width, height, z)])
    # enforce C1 at the shared curves 3, 6, 9: shared = midpoint of its neighbours
    for k in (3, 6, 9):
        curves[k] = 0.5 * (curves[k - 1] + curves[k + 1])
    # dorsal fin: blend ellipse around the top (v = π/2) of patch 1, swept back and up
    Kf = 24
    tf = 2 * np.pi * np.arange(Kf) / Kf
    root_len, root_w = 0.10, 0.012
    local = []
    for height_frac, back, shrink in ((0.35, 0.03, 0.8), (0.7, 0.07, 0.5), (1.0, 0.11, 0.0)):
        along = -back + shrink * root_len * np.cos(tf)
        side = shrink * root_w * np.sin(tf)
        normal = np.full(Kf, 0.09 * height_frac)
        local.append(np.stack([along, side, normal], axis=1))
    fin = BlendedChild.ellipse("dorsal_fin", 1, center=(0.5, np.pi / 2), radii=(0.28, 0.35),
                               local_curves=np.stack(local))
    return CurveSet(curves, order=4, smoothing=1.0, scale=3.0, children=[fin],
                    metadata={"name": "example", "description": "streamlined body with a dorsal fin"})
