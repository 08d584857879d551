"""OBJ export that keeps the caller's vertex order, OBJ sequences, and the raw `v` reader."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from test_io_samples import swim, tube

from pdeanim.errors import PdeanimError
from pdeanim.io.obj import read_obj_vertices, write_obj, write_obj_sequence


def test_vertex_order_and_duplicates_kept(tmp_path):
    rng = np.random.default_rng(3)
    pts, faces = tube()
    perm = rng.permutation(len(pts))
    verts = pts[perm]
    inv = np.argsort(perm)
    f = inv[faces]
    verts = np.vstack([verts, verts[:5]])  # duplicated and unused vertices must survive too
    path = write_obj(tmp_path / "a.obj", verts, f)
    got = read_obj_vertices(path)
    assert got.shape == verts.shape
    np.testing.assert_allclose(got, verts, rtol=1e-8, atol=1e-12)  # %.9g
    lines = path.read_text().splitlines()
    assert sum(line.startswith("f ") for line in lines) == len(f)
    m = trimesh.load(path, process=False)  # a real reader, no merging: same faces
    np.testing.assert_array_equal(m.faces, f)


def test_float32_values_round_trip_exactly(tmp_path):
    v = np.random.default_rng(0).standard_normal((50, 3)).astype(np.float32)
    path = write_obj(tmp_path / "a.obj", v, [[0, 1, 2]])
    np.testing.assert_array_equal(read_obj_vertices(path).astype(np.float32), v)


def test_normals_written_in_order(tmp_path):
    pts, faces = tube()
    n = pts * [1, 1, 0]
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    path = write_obj(tmp_path / "n.obj", pts, faces, normals=n)
    text = path.read_text()
    assert text.count("\nvn ") == len(pts)
    a, b, c = faces[0] + 1
    assert f"f {a}//{a} {b}//{b} {c}//{c}\n" in text
    with pytest.raises(PdeanimError, match="normals must have"):
        write_obj(tmp_path / "m.obj", pts, faces, normals=n[:3])


def test_obj_sequence(tmp_path):
    anim = swim(5)
    out = write_obj_sequence(tmp_path / "seq/", anim)
    assert out == tmp_path / "seq"
    files = sorted(p.name for p in out.iterdir())
    assert files == [f"frame_{k:04d}.obj" for k in range(5)]
    for k in range(5):
        np.testing.assert_allclose(read_obj_vertices(out / files[k]), anim.frames[k], rtol=1e-8, atol=1e-12)
    with pytest.raises(PdeanimError, match="already exists"):
        write_obj_sequence(out, anim)
    write_obj_sequence(out, swim(2), force=True)
    assert len(list(out.iterdir())) == 2  # replaced, not merged
    assert [p.name for p in tmp_path.iterdir()] == ["seq"]


def test_sequence_is_atomic(tmp_path, monkeypatch):
    import pathlib

    calls = []
    real = pathlib.Path.write_text

    def flaky(self, *a, **k):
        calls.append(self)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(self, *a, **k)

    monkeypatch.setattr(pathlib.Path, "write_text", flaky)
    with pytest.raises(KeyboardInterrupt):
        write_obj_sequence(tmp_path / "seq", swim(5))
    assert list(tmp_path.iterdir()) == []


def test_errors(tmp_path):
    pts, faces = tube()
    p = write_obj(tmp_path / "a.obj", pts, faces)
    with pytest.raises(PdeanimError, match="already exists"):
        write_obj(p, pts, faces)
    with pytest.raises(PdeanimError, match=r"shape \(V, 3\)"):
        write_obj(tmp_path / "b.obj", pts[:, :2], faces)
    with pytest.raises(PdeanimError, match="NaN"):
        write_obj(tmp_path / "b.obj", np.full((3, 3), np.nan), [[0, 1, 2]])
    with pytest.raises(PdeanimError, match="faces index vertices"):
        write_obj(tmp_path / "b.obj", pts, faces + len(pts))
    with pytest.raises(PdeanimError, match="faces must have shape"):
        write_obj(tmp_path / "b.obj", pts, [0, 1, 2])
    with pytest.raises(PdeanimError, match="no such file"):
        read_obj_vertices(tmp_path / "none.obj")
    (tmp_path / "e.obj").write_text("# nothing\nf 1 2 3\n")
    with pytest.raises(PdeanimError, match="no 'v' lines"):
        read_obj_vertices(tmp_path / "e.obj")
    (tmp_path / "bad.obj").write_text("v 1 2 3\nv 1 two 3\n")
    with pytest.raises(PdeanimError, match=r"bad\.obj:2: a 'v' line"):
        read_obj_vertices(tmp_path / "bad.obj")
    assert sorted(x.name for x in tmp_path.iterdir()) == ["a.obj", "bad.obj", "e.obj"]


def test_reader_ignores_vt_vn_and_extra_columns(tmp_path):
    (tmp_path / "x.obj").write_text("v 1 2 3 1.0\nvt 0 0\nvn 0 0 1\nv\t4 5 6 0.5 0.5 0.5\n")
    np.testing.assert_array_equal(read_obj_vertices(tmp_path / "x.obj"), [[1, 2, 3], [4, 5, 6]])
