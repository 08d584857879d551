"""write_animation: dispatch on the extension, no-clobber, atomic outputs, clear errors."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from test_io_samples import swim

from pdeanim import _fileio
from pdeanim.errors import PdeanimError
from pdeanim.io import FORMATS, output_kind, write_animation
from pdeanim.io.gltf import read_glb_animation
from pdeanim.io.npz import load_animation
from pdeanim.io.obj import read_obj_vertices
from pdeanim.io.pointcache import read_mdd, read_pc2


def test_every_format(tmp_path):
    anim = swim(4)
    f32 = anim.frames.astype(np.float32)
    (glb,) = write_animation(tmp_path / "a.glb", anim, extras={"cmd": "x"})
    assert np.abs(read_glb_animation(glb)[0][:4] - f32).max() < 1e-7
    (gltf,) = write_animation(tmp_path / "a.gltf", anim)
    assert gltf.read_bytes().startswith(b"{")
    pc2, obj = write_animation(tmp_path / "p.pc2", anim)
    assert obj == tmp_path / "p.obj"
    np.testing.assert_array_equal(read_pc2(pc2), f32)
    np.testing.assert_allclose(read_obj_vertices(obj), anim.frames[0], rtol=1e-8, atol=1e-12)
    mdd, obj2 = write_animation(tmp_path / "m.mdd", anim)
    np.testing.assert_array_equal(read_mdd(mdd)[0], f32)
    assert obj2.exists()
    (npz,) = write_animation(tmp_path / "a.npz", anim)
    back = load_animation(npz)
    np.testing.assert_array_equal(back.frames, anim.frames)
    np.testing.assert_array_equal(back.spine, anim.spine)
    assert back.metadata["species"] == "eel" and back.fps == anim.fps
    (seq,) = write_animation(str(tmp_path / "seq") + "/", anim)
    assert len(list(seq.iterdir())) == 4
    (seq2,) = write_animation(tmp_path / "noext", anim)
    assert seq2.is_dir()


def test_usd_dispatch(tmp_path):
    pytest.importorskip("pxr", reason="usd-core (pip install 'pdeanim[usd]') is not installed")
    (p,) = write_animation(tmp_path / "a.usda", swim(3))
    assert p.read_text().startswith("#usda")
    (q,) = write_animation(tmp_path / "a.usdc", swim(3))
    assert q.read_bytes()[:8] == b"PXR-USDC"


def test_unknown_extension_lists_formats(tmp_path):
    with pytest.raises(PdeanimError) as err:
        write_animation(tmp_path / "a.fbx", swim(2))
    msg = str(err.value)
    assert "'.fbx'" in msg and "a.fbx" in msg
    for ext in (".glb", ".gltf", ".pc2", ".mdd", ".usda", ".usdc", ".npz", "FOLDER/"):
        assert ext in msg and ext in FORMATS
    assert list(tmp_path.iterdir()) == []
    assert output_kind("X.GLB") == ".glb" and output_kind("out/") == "FOLDER/"


@pytest.mark.parametrize("name", ["a.glb", "a.gltf", "a.npz", "a.mdd", "seq/"])
def test_refuses_to_overwrite_without_force(tmp_path, name):
    anim = swim(3)
    first = write_animation(tmp_path / name, anim)
    stamp = {p: (p.stat().st_mtime_ns, p.is_dir()) for p in first}
    with pytest.raises(PdeanimError, match="already exists"):
        write_animation(tmp_path / name, swim(2))
    assert {p: (p.stat().st_mtime_ns, p.is_dir()) for p in first} == stamp
    write_animation(tmp_path / name, swim(2), force=True)


def test_point_cache_pair_refused_if_either_exists(tmp_path):
    anim = swim(3)
    (tmp_path / "a.obj").write_text("mine\n")  # a user's own OBJ beside: never clobbered silently
    with pytest.raises(PdeanimError, match=r"a\.obj: already exists.*a\.pc2 and a\.obj"):
        write_animation(tmp_path / "a.pc2", anim)
    assert not (tmp_path / "a.pc2").exists()
    assert (tmp_path / "a.obj").read_text() == "mine\n"
    write_animation(tmp_path / "a.pc2", anim, force=True)
    assert read_obj_vertices(tmp_path / "a.obj").shape == (anim.n_vertices, 3)


@pytest.mark.parametrize("name", ["a.glb", "a.gltf", "a.pc2", "a.mdd", "a.npz", "seq", "a.usda"])
def test_atomic_no_temp_files_after_failure(tmp_path, monkeypatch, name):
    if name.endswith(".usda"):
        pytest.importorskip("pxr", reason="usd-core (pip install 'pdeanim[usd]') is not installed")

    def boom(*args, **kwargs):
        raise OSError("disk full (simulated)")

    monkeypatch.setattr(_fileio.os, "replace", boom)
    with pytest.raises(OSError, match="simulated"):
        write_animation(tmp_path / name, swim(3))
    assert list(tmp_path.iterdir()) == []


def test_pc2_removed_when_its_obj_fails(tmp_path, monkeypatch):
    import pdeanim.io.obj as obj

    def boom(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(obj, "write_obj", boom)
    with pytest.raises(KeyboardInterrupt):
        write_animation(tmp_path / "a.pc2", swim(3))
    assert list(tmp_path.iterdir()) == []


def test_import_is_light():
    code = "import sys, pdeanim.io; bad = {'numpy', 'pygltflib', 'pxr', 'scipy'} & set(sys.modules); print(sorted(bad))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
