"""USD export (optional usd-core): time-sampled points 0..F, closing sample = frame 0."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest
from test_io_samples import swim

from pdeanim.animation import Animation
from pdeanim.errors import PdeanimError
from pdeanim.io import usd


def test_missing_pxr_gives_install_hint(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "pxr", None)  # makes `import pxr` fail
    assert not usd.usd_available()
    with pytest.raises(PdeanimError, match=r"pip install 'pdeanim\[usd\]'"):
        usd.write_usd(tmp_path / "a.usda", swim(3))
    assert list(tmp_path.iterdir()) == []


def test_bad_suffix(tmp_path):
    with pytest.raises(PdeanimError, match=".usda, .usdc or .usd"):
        usd.write_usd(tmp_path / "a.abc", swim(3))


needs_pxr = pytest.mark.skipif(not usd.usd_available(),
                               reason="usd-core (pip install 'pdeanim[usd]') is not installed")


@needs_pxr
@pytest.mark.parametrize("suffix", [".usda", ".usdc"])
def test_usd_round_trip(tmp_path, suffix):
    from pxr import Usd, UsdGeom

    anim = swim(6, fps=25.0)
    anim.metadata["meters_per_unit"] = 0.01
    path = usd.write_usd(tmp_path / f"a{suffix}", anim)
    frames, faces, times = usd.read_usd(path)
    assert frames.shape == (7, anim.n_vertices, 3)
    np.testing.assert_array_equal(frames[:6], anim.frames.astype(np.float32))
    np.testing.assert_array_equal(frames[6], frames[0])
    np.testing.assert_array_equal(faces, anim.faces)
    np.testing.assert_allclose(times, np.arange(7) / 25.0)
    stage = Usd.Stage.Open(str(path))
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.y
    assert UsdGeom.GetStageMetersPerUnit(stage) == pytest.approx(0.01)
    assert stage.GetTimeCodesPerSecond() == 25.0 and stage.GetFramesPerSecond() == 25.0
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (0, 6)
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/swim/swim_mesh"))
    assert mesh.GetSubdivisionSchemeAttr().Get() == UsdGeom.Tokens.none
    ext = np.asarray(mesh.GetExtentAttr().Get(3))
    np.testing.assert_allclose(ext, [anim.frames[3].min(0), anim.frames[3].max(0)], rtol=1e-6)
    # interpolated between samples: USD linearly interpolates points
    half = np.asarray(mesh.GetPointsAttr().Get(2.5))
    np.testing.assert_allclose(half, 0.5 * (frames[2] + frames[3]), atol=1e-6)
    info = json.loads(stage.GetRootLayer().customLayerData["pdeanim"])
    assert info["fps"] == 25.0 and info["metadata"]["species"] == "eel"


@needs_pxr
def test_usd_errors(tmp_path):
    anim = swim(3)
    p = usd.write_usd(tmp_path / "a.usdc", anim)
    with pytest.raises(PdeanimError, match="already exists"):
        usd.write_usd(p, anim)
    usd.write_usd(p, anim, force=True)
    bad = Animation(anim.frames, anim.faces, metadata={"meters_per_unit": -1})
    with pytest.raises(PdeanimError, match="must be positive"):
        usd.write_usd(tmp_path / "b.usda", bad)
    bad.metadata["meters_per_unit"] = "cm"
    with pytest.raises(PdeanimError, match="must be a number"):
        usd.write_usd(tmp_path / "b.usda", bad)
    with pytest.raises(PdeanimError, match="no such file"):
        usd.read_usd(tmp_path / "none.usda")
    assert [x.name for x in tmp_path.iterdir()] == ["a.usdc"]
