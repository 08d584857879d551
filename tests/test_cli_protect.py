"""No output may replace an input, even with --force (a point cache's frame-0 OBJ beside it)."""

import hashlib
import shutil

import numpy as np
import pytest
from conftest import DATA

from pdeanim import PdeanimError
from pdeanim.animation import Animation
from pdeanim.cli import main
from pdeanim.io import write_animation


def test_write_animation_refuses_to_replace_a_protected_input(tmp_path):
    mesh = tmp_path / "fish.obj"
    mesh.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    anim = Animation(np.zeros((2, 3, 3)) + [[[0, 0, 0]], [[0, 0, 0.1]]], [[0, 1, 2]], 24)
    with pytest.raises(PdeanimError, match="would replace the input"):
        write_animation(tmp_path / "fish.pc2", anim, force=True, protect=[mesh])
    assert mesh.read_text().startswith("v 0 0 0") and not (tmp_path / "fish.pc2").exists()
    write_animation(tmp_path / "other.pc2", anim, force=True, protect=[mesh])  # another name is fine
    assert (tmp_path / "other.obj").exists()


def test_swim_mesh_point_cache_keeps_the_input_mesh(tmp_path, monkeypatch, capsys):
    src = DATA / "fish" / "blub_low.obj"
    if not src.exists():
        pytest.skip(f"test data {src} is not available")
    mesh = tmp_path / "fish.obj"
    shutil.copyfile(src, mesh)
    before = hashlib.md5(mesh.read_bytes()).hexdigest()
    monkeypatch.chdir(tmp_path)
    assert main(["swim", "--mesh", "fish.obj", "-o", "fish.pc2", "--force", "--quiet", "--frames", "8"]) == 2
    assert "would replace the input" in capsys.readouterr().err
    assert hashlib.md5(mesh.read_bytes()).hexdigest() == before


def test_walk_mesh_units(tmp_path, monkeypatch, capsys):
    suit = DATA / "human" / "male_elegantsuit01.obj"
    if not suit.exists():
        pytest.skip(f"test data {suit} is not available")
    lines = []
    for line in suit.read_text().splitlines():  # the suit in centimetres
        if line.startswith("v "):
            x = line.split()
            line = "v " + " ".join(str(float(c) * 10) for c in x[1:4])
        lines.append(line)
    cm = tmp_path / "suit_cm.obj"
    cm.write_text("\n".join(lines))
    monkeypatch.chdir(tmp_path)
    common = ["walk", "--mesh", "suit_cm.obj", "--frames", "8", "--quiet", "--force"]
    assert main(common + ["-o", "a.npz"]) == 2
    assert "--mesh-units" in capsys.readouterr().err and not (tmp_path / "a.npz").exists()
    assert main(common + ["--mesh-units", "cm", "-o", "b.npz"]) == 0
    from pdeanim.io.npz import load_animation

    b = load_animation(tmp_path / "b.npz")
    assert b.n_vertices == 7613 and 1.0 < np.ptp(b.frames[0][:, 1]) < 2.0  # a person-sized suit, in metres
