import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"
sys.path.insert(0, str(Path(__file__).resolve().parent))


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


def ring(width, height, z, K, phase=0.0):
    v = 2 * np.pi * np.arange(K) / K + phase
    return np.stack([width * np.cos(v), height * np.sin(v), np.full(K, float(z))], axis=1)


def superellipse_curves(K=64, bump=True):
    """Four superellipse sections, one with a Gaussian 'fin' bump (pde-method.md §1.4)."""
    v = 2 * np.pi * np.arange(K) / K
    out = []
    for i, (a, b, z) in enumerate(((1.0, 0.7, 0.0), (1.3, 0.9, 1.0), (1.2, 1.0, 2.0), (0.6, 0.5, 3.0))):
        c, s = np.cos(v), np.sin(v)
        x = a * np.sign(c) * np.abs(c) ** 0.6
        y = b * np.sign(s) * np.abs(s) ** 0.6
        if bump and i == 1:
            y = y + 0.5 * np.exp(-((v - np.pi / 2) / 0.25) ** 2)
        out.append(np.stack([x, y, np.full(K, z)], axis=1))
    return np.stack(out)


_VTK_PROBE = {}


def require_vtk_rendering():
    """Skip unless pyvista is installed and can render off screen on this machine.

    The probe is a plain pyvista render (no pdeanim code), so a bug in pdeanim's VTK
    backend fails its test instead of being mistaken for a missing OpenGL context.
    """
    pytest.importorskip("pyvista", reason="pyvista (optional 'vtk' extra) is not installed")
    if "ok" not in _VTK_PROBE:
        try:
            import pyvista as pv

            pl = pv.Plotter(off_screen=True, window_size=(32, 24))
            pl.add_mesh(pv.Sphere())
            pl.screenshot(return_img=True)
            pl.close()
            _VTK_PROBE["ok"], _VTK_PROBE["why"] = True, ""
        except Exception as exc:  # no OpenGL context on this machine
            _VTK_PROBE["ok"], _VTK_PROBE["why"] = False, str(exc)
    if not _VTK_PROBE["ok"]:
        pytest.skip(f"VTK could not render off-screen here: {_VTK_PROBE['why']}")
