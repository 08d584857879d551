"""USD export: one ``UsdGeom.Mesh`` whose ``points`` and ``extent`` are time-sampled.

Time codes are frame numbers 0..F with ``timeCodesPerSecond = framesPerSecond = fps``;
time code F is the closing sample and equals frame 0 (seamless loop, see
``docs/conventions.md``). The stage is Y up with ``metersPerUnit`` taken from the
animation's metadata (``meters_per_unit``; default 1). Blender imports it as a Mesh
Sequence Cache. Needs the optional ``usd-core`` package (``pip install 'pdeanim[usd]'``);
``pxr`` is imported only when a USD file is written or read.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .._fileio import atomic_path
from ..errors import PdeanimError

__all__ = ["write_usd", "read_usd", "usd_available"]

_MISSING = "writing .usda/.usdc needs the optional USD extra: pip install 'pdeanim[usd]'"
_SUFFIXES = (".usda", ".usdc", ".usd")


def _pxr():
    try:
        from pxr import Gf, Sdf, Usd, UsdGeom, Vt  # noqa: F401
    except ImportError:
        raise PdeanimError(_MISSING) from None
    import pxr

    return pxr


def usd_available() -> bool:
    """True when ``usd-core`` (the ``pxr`` module) can be imported."""
    try:
        import pxr.Usd  # noqa: F401
    except ImportError:
        return False
    return True


def _prim_name(name: str) -> str:
    out = "".join(c if (c.isascii() and (c.isalnum() or c == "_")) else "_" for c in name) or "cycle"
    return "_" + out if out[0].isdigit() else out


def _meters_per_unit(metadata: dict, where: str) -> float:
    value = (metadata or {}).get("meters_per_unit", 1.0)
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise PdeanimError(f"{where}: metadata['meters_per_unit'] must be a number, got {value!r}") from None
    if not (np.isfinite(value) and value > 0):
        raise PdeanimError(f"{where}: metadata['meters_per_unit'] must be positive, got {value}")
    return value


def write_usd(path, animation, force: bool = False) -> Path:
    """Write an animation as a time-sampled USD mesh (.usda text or .usdc binary).

    Parameters
    ----------
    path : str or Path
        Ends with ``.usda``, ``.usdc`` or ``.usd`` (binary).
    animation : pdeanim.animation.Animation
    force : bool
        Overwrite an existing file.

    Returns
    -------
    Path of the file written.

    Notes
    -----
    The mesh is ``/<name>/<name>_mesh`` under an Xform default prim, ``subdivisionScheme =
    none`` (a polygon mesh, not a subdivision cage), right-handed (counter-clockwise faces).
    The animation metadata is stored as JSON in the layer's ``customLayerData["pdeanim"]``.
    """
    path = Path(path)
    if path.suffix.lower() not in _SUFFIXES:
        raise PdeanimError(f"{path}: a USD file must end with .usda, .usdc or .usd")
    pxr = _pxr()
    Usd, UsdGeom, Vt, Gf, Sdf = pxr.Usd, pxr.UsdGeom, pxr.Vt, pxr.Gf, pxr.Sdf
    anim = animation
    F = anim.n_frames
    mpu = _meters_per_unit(anim.metadata, str(path))
    frames = np.ascontiguousarray(np.concatenate([anim.frames, anim.frames[:1]]), dtype=np.float32)

    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, mpu)
    stage.SetStartTimeCode(0)
    stage.SetEndTimeCode(F)
    stage.SetTimeCodesPerSecond(float(anim.fps))
    stage.SetFramesPerSecond(float(anim.fps))
    root_name = _prim_name(anim.name)
    root = UsdGeom.Xform.Define(stage, f"/{root_name}")
    stage.SetDefaultPrim(root.GetPrim())
    mesh = UsdGeom.Mesh.Define(stage, f"/{root_name}/{root_name}_mesh")
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    mesh.CreateOrientationAttr(UsdGeom.Tokens.rightHanded)
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray([3] * len(anim.faces)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(np.ascontiguousarray(anim.faces.ravel(), np.int32)))
    points = mesh.CreatePointsAttr()
    extent = mesh.CreateExtentAttr()
    lo, hi = frames.min(axis=1), frames.max(axis=1)
    for k in range(F + 1):
        points.Set(Vt.Vec3fArray.FromNumpy(frames[k]), k)
        extent.Set(Vt.Vec3fArray([Gf.Vec3f(*map(float, lo[k])), Gf.Vec3f(*map(float, hi[k]))]), k)
    layer = stage.GetRootLayer()
    from .gltf import _json_safe

    info = {"fps": float(anim.fps), "frames": int(F), "period": float(anim.duration),
            "metadata": _json_safe(anim.metadata)}
    layer.customLayerData = {"pdeanim": json.dumps(info, allow_nan=False)}
    with atomic_path(path, force) as tmp:
        fmt = "usda" if path.suffix.lower() == ".usda" else "usdc"
        if not layer.Export(str(tmp), args={"format": fmt}):
            raise PdeanimError(f"{path}: USD could not write the file")
    return path


def read_usd(path):
    """Read the first mesh of a USD file at every authored time sample.

    Returns
    -------
    frames : (K, V, 3) float64
    faces : (nF, 3) int64 (triangles only)
    times : (K,) float64, seconds (time code / timeCodesPerSecond)
    """
    pxr = _pxr()
    Usd, UsdGeom = pxr.Usd, pxr.UsdGeom
    path = Path(path)
    if not path.is_file():
        raise PdeanimError(f"{path}: no such file")
    stage = Usd.Stage.Open(str(path))
    if stage is None:
        raise PdeanimError(f"{path}: not a readable USD file")
    meshes = [p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)]
    if not meshes:
        raise PdeanimError(f"{path}: contains no UsdGeom.Mesh")
    mesh = UsdGeom.Mesh(meshes[0])
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get())
    if np.any(counts != 3):
        raise PdeanimError(f"{path}: only triangle meshes are read")
    faces = np.asarray(mesh.GetFaceVertexIndicesAttr().Get(), dtype=np.int64).reshape(-1, 3)
    attr = mesh.GetPointsAttr()
    codes = attr.GetTimeSamples() or [Usd.TimeCode.Default()]
    frames = np.stack([np.asarray(attr.Get(c), dtype=float) for c in codes])
    tps = stage.GetTimeCodesPerSecond()
    times = np.asarray([c if isinstance(c, float) else 0.0 for c in codes], dtype=float) / tps
    return frames, faces, times
