"""swim --mesh --length: the user's fish scaled to a body length in metres, with its figures."""

import numpy as np
import pytest
from conftest import DATA

from pdeanim.cli import main
from pdeanim.io.npz import load_animation


def test_swim_mesh_length_scales_and_draws(tmp_path, monkeypatch):
    mesh = DATA / "fish" / "blub_low.obj"
    if not mesh.exists():
        pytest.skip(f"test data {mesh} is not available")
    monkeypatch.chdir(tmp_path)
    assert main(["swim", "--mesh", str(mesh), "--length", "0.3", "--frames", "8", "-o", "l.npz",
                 "--plot", "p.png", "--filmstrip", "f.png", "--quiet"]) == 0
    a = load_animation(tmp_path / "l.npz")
    assert a.metadata["units"].startswith("m") and a.metadata["body_length_m"] == 0.3
    assert np.ptp(a.frames[0], axis=0).max() == pytest.approx(0.3, rel=0.05)
    assert (tmp_path / "p.png").stat().st_size > 1000 and (tmp_path / "f.png").stat().st_size > 1000
