"""PC2 / MDD point caches: byte layout Blender's Mesh Cache modifier reads, round trips, errors."""

from __future__ import annotations

import struct

import numpy as np
import pytest
from test_io_samples import swim

from pdeanim.errors import PdeanimError
from pdeanim.io.pointcache import read_mdd, read_pc2, write_mdd, write_pc2


def test_pc2_round_trip_and_header(tmp_path):
    anim = swim(7)
    path = write_pc2(tmp_path / "a.pc2", anim.frames, anim.fps)
    frames, head = read_pc2(path, with_header=True)
    np.testing.assert_array_equal(frames, anim.frames.astype(np.float32))
    assert head == {"version": 1, "points": anim.n_vertices, "start": 0.0, "sample_rate": 1.0, "samples": 7}
    raw = path.read_bytes()
    # the exact struct of Blender's MOD_meshcache_pc2 (little-endian, 32-byte header)
    assert raw[:12] == b"POINTCACHE2\0"
    assert struct.unpack_from("<iiffi", raw, 12) == (1, anim.n_vertices, 0.0, 1.0, 7)
    assert len(raw) == 32 + 7 * anim.n_vertices * 12
    np.testing.assert_array_equal(np.frombuffer(raw, "<f4", 3, 32), anim.frames[0, 0].astype(np.float32))


def test_mdd_round_trip_big_endian_with_times(tmp_path):
    anim = swim(5, fps=30.0)
    path = write_mdd(tmp_path / "a.mdd", anim.frames, anim.fps)
    frames, times = read_mdd(path, n_points=anim.n_vertices)
    np.testing.assert_array_equal(frames, anim.frames.astype(np.float32))
    np.testing.assert_allclose(times, np.arange(5) / 30.0, rtol=1e-7)
    raw = path.read_bytes()
    assert struct.unpack_from(">ii", raw) == (5, anim.n_vertices)
    assert struct.unpack_from(">f", raw, 8 + 4)[0] == pytest.approx(1 / 30)
    assert len(raw) == 8 + 5 * 4 + 5 * anim.n_vertices * 12


def test_no_overwrite_without_force(tmp_path):
    anim = swim(3)
    for writer, name in ((write_pc2, "a.pc2"), (write_mdd, "a.mdd")):
        p = writer(tmp_path / name, anim.frames, anim.fps)
        before = p.read_bytes()
        with pytest.raises(PdeanimError, match="already exists"):
            writer(p, anim.frames * 2, anim.fps)
        assert p.read_bytes() == before
        writer(p, anim.frames * 2, anim.fps, force=True)
        assert p.read_bytes() != before


@pytest.mark.parametrize("writer", [write_pc2, write_mdd])
def test_writer_errors(tmp_path, writer):
    anim = swim(3)
    with pytest.raises(PdeanimError, match=r"shape \(F, V, 3\)"):
        writer(tmp_path / "x", anim.frames[0], 24)
    bad = anim.frames.copy()
    bad[1, 2, 0] = np.nan
    with pytest.raises(PdeanimError, match="NaN"):
        writer(tmp_path / "x", bad, 24)
    with pytest.raises(PdeanimError, match="fps must be a positive"):
        writer(tmp_path / "x", anim.frames, 0)
    assert list(tmp_path.iterdir()) == []


def test_pc2_sample_rate_error(tmp_path):
    with pytest.raises(PdeanimError, match="sample_rate"):
        write_pc2(tmp_path / "x.pc2", swim(2).frames, 24, sample_rate=0)


def test_reader_errors(tmp_path):
    anim = swim(3)
    with pytest.raises(PdeanimError, match="no such file"):
        read_pc2(tmp_path / "none.pc2")
    with pytest.raises(PdeanimError, match="no such file"):
        read_mdd(tmp_path / "none.mdd")
    junk = tmp_path / "junk.pc2"
    junk.write_bytes(b"POINTCACHE3\0" + bytes(40))
    with pytest.raises(PdeanimError, match="not a PC2 file"):
        read_pc2(junk)
    p = write_pc2(tmp_path / "a.pc2", anim.frames, 24)
    cut = tmp_path / "cut.pc2"
    cut.write_bytes(p.read_bytes()[:-4])
    with pytest.raises(PdeanimError, match="but the file has"):
        read_pc2(cut)
    m = write_mdd(tmp_path / "a.mdd", anim.frames, 24)
    with pytest.raises(PdeanimError, match="expected 7"):
        read_mdd(m, n_points=7)
    cut = tmp_path / "cut.mdd"
    cut.write_bytes(m.read_bytes()[:-1])
    with pytest.raises(PdeanimError, match="not an MDD file"):
        read_mdd(cut)
    tiny = tmp_path / "tiny.mdd"
    tiny.write_bytes(b"\0\0")
    with pytest.raises(PdeanimError, match="too short"):
        read_mdd(tiny)
