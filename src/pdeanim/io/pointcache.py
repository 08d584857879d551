"""Point caches: PC2 (3ds Max / Blender) and MDD (LightWave / Blender) vertex animation.

Both store the F unique frames of a loop (t_k = k / fps on [0, T); no closing frame, see
``docs/conventions.md``) for a mesh whose vertex order is exactly the OBJ's that goes with
them (:func:`pdeanim.io.write_animation` writes ``NAME.obj`` = frame 0 beside the cache).
In Blender: *File > Import > Wavefront (.obj)* with the default options (it keeps the
vertex order and puts the Y-up -> Z-up turn in the object's rotation), add a **Mesh Cache**
modifier with its default axes (forward +Y, up +Z: the cache is read in the object's own,
unconverted coordinates), pick the file and set the scene frame rate to the animation's
fps; sample k then shows at scene frame k (*Time Mode* = Frame, the default). Checked with
``bpy`` 5.0.1: every frame of a PC2 and an MDD equals the source to 8e-8.

PC2 layout (little-endian; this is the struct Blender's ``MOD_meshcache_pc2`` reads)::

    char[12]  "POINTCACHE2\\0"
    int32     version = 1
    int32     nPoints
    float32   startFrame   = 0.0   (frames, not seconds)
    float32   sampleRate   = 1.0   (frames between samples)
    int32     nSamples     = F
    float32   xyz[nSamples][nPoints][3]

PC2 has **no frame-rate field**: start and sample rate are counted in scene frames, so the
playback rate is the scene's. (Blender's *Time Mode = Seconds* divides the scene time by fps
again before applying start/sampleRate, so keep the default *Frame* mode.)

MDD layout (big-endian)::

    int32     nFrames = F
    int32     nPoints
    float32   times[nFrames]   = k / fps, seconds
    float32   xyz[nFrames][nPoints][3]

Here the frame rate is recoverable from the times; :func:`read_mdd` returns them.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from .._fileio import atomic_output
from ..errors import PdeanimError

__all__ = ["write_pc2", "read_pc2", "write_mdd", "read_mdd"]

_PC2_MAGIC = b"POINTCACHE2\0"
_PC2_HEADER = struct.Struct("<12siiffi")
_MDD_HEADER = struct.Struct(">ii")


def _frames32(frames, where: str, order: str) -> np.ndarray:
    arr = np.asarray(frames, dtype=float)
    if arr.ndim != 3 or arr.shape[2] != 3 or arr.shape[0] < 1 or arr.shape[1] < 1:
        raise PdeanimError(f"{where}: frames must have shape (F, V, 3) with F, V >= 1, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise PdeanimError(f"{where}: frames contain NaN or inf")
    return np.ascontiguousarray(arr, dtype=order + "f4")


def write_pc2(path, frames, fps: float = 24.0, force: bool = False, start: float = 0.0,
              sample_rate: float = 1.0) -> Path:
    """Write a PC2 point cache.

    Parameters
    ----------
    path : str or Path
    frames : (F, V, 3) float
        The F unique frames of the loop, stored as float32.
    fps : float
        Not stored (PC2 has no frame-rate field); checked to be positive so callers pass
        the real rate, and documented in the module notes.
    force : bool
        Overwrite an existing file.
    start, sample_rate : float
        Header fields, in frames (defaults 0 and 1: sample k at frame k).

    Returns
    -------
    Path of the file written.
    """
    data = _frames32(frames, str(path), "<")
    if not (np.isfinite(fps) and fps > 0):
        raise PdeanimError(f"{path}: fps must be a positive number, got {fps}")
    if not (np.isfinite(sample_rate) and sample_rate > 0):
        raise PdeanimError(f"{path}: sample_rate must be a positive number of frames, got {sample_rate}")
    F, V = data.shape[:2]
    with atomic_output(path, force) as f:
        f.write(_PC2_HEADER.pack(_PC2_MAGIC, 1, V, float(start), float(sample_rate), F))
        f.write(data.tobytes())
    return Path(path)


def read_pc2(path, with_header: bool = False):
    """Read a PC2 point cache.

    Returns
    -------
    frames : (F, V, 3) float64
    header : dict, only when ``with_header``
        ``{"version", "points", "start", "sample_rate", "samples"}``.
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise PdeanimError(f"{path}: no such file") from None
    if len(raw) < _PC2_HEADER.size or raw[:12] != _PC2_MAGIC:
        raise PdeanimError(f"{path}: not a PC2 file (it must start with 'POINTCACHE2\\0')")
    _, version, V, start, rate, F = _PC2_HEADER.unpack_from(raw)
    expected = _PC2_HEADER.size + F * V * 12
    if V < 1 or F < 1 or len(raw) != expected:
        raise PdeanimError(f"{path}: header says {F} samples x {V} points ({expected} bytes) "
                           f"but the file has {len(raw)} bytes")
    frames = np.frombuffer(raw, dtype="<f4", offset=_PC2_HEADER.size).reshape(F, V, 3).astype(float)
    if with_header:
        return frames, {"version": version, "points": V, "start": start, "sample_rate": rate, "samples": F}
    return frames


def write_mdd(path, frames, fps: float = 24.0, force: bool = False) -> Path:
    """Write an MDD point cache (big-endian) with frame times ``k / fps`` in seconds.

    Parameters
    ----------
    path : str or Path
    frames : (F, V, 3) float
        The F unique frames of the loop, stored as float32.
    fps : float
        Frames per second; sets the times array.
    force : bool
        Overwrite an existing file.

    Returns
    -------
    Path of the file written.
    """
    data = _frames32(frames, str(path), ">")
    if not (np.isfinite(fps) and fps > 0):
        raise PdeanimError(f"{path}: fps must be a positive number, got {fps}")
    F, V = data.shape[:2]
    times = (np.arange(F) / float(fps)).astype(">f4")
    with atomic_output(path, force) as f:
        f.write(_MDD_HEADER.pack(F, V))
        f.write(times.tobytes())
        f.write(data.tobytes())
    return Path(path)


def read_mdd(path, n_points: int | None = None):
    """Read an MDD point cache.

    Parameters
    ----------
    path : str or Path
    n_points : int, optional
        Expected vertex count (checked when given).

    Returns
    -------
    frames : (F, V, 3) float64
    times : (F,) float64, seconds
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise PdeanimError(f"{path}: no such file") from None
    if len(raw) < _MDD_HEADER.size:
        raise PdeanimError(f"{path}: too short to be an MDD file ({len(raw)} bytes)")
    F, V = _MDD_HEADER.unpack_from(raw)
    expected = _MDD_HEADER.size + F * 4 + F * V * 12
    if F < 1 or V < 1 or len(raw) != expected:
        raise PdeanimError(f"{path}: not an MDD file: header says {F} frames x {V} points "
                           f"({expected} bytes) but the file has {len(raw)} bytes")
    if n_points is not None and V != n_points:
        raise PdeanimError(f"{path}: has {V} points per frame, expected {n_points} (the mesh's vertex count)")
    times = np.frombuffer(raw, dtype=">f4", count=F, offset=_MDD_HEADER.size).astype(float)
    frames = np.frombuffer(raw, dtype=">f4", offset=_MDD_HEADER.size + 4 * F).reshape(F, V, 3).astype(float)
    return frames, times
