"""The ``.npz`` animation file: raw frames, spine per frame and every parameter used.

Layout (all arrays numpy, ``allow_pickle`` never needed):

* ``frames`` (F, V, 3) float64, ``faces`` (nF, 3) int64, ``fps`` () float64
* ``spine`` (F, S, 3) float64, present when the animation has one
* ``metadata_json`` () str: the metadata dict as JSON (parameters and metrics)
* ``name`` () str, ``format`` () str = "pdeanim-animation", ``version`` () int = 1
* any extra arrays passed by the writer under their own names (``extra_<key>``)
"""

from __future__ import annotations

import json
import zipfile

import numpy as np

from .._fileio import atomic_output
from ..animation import Animation
from ..errors import PdeanimError

FORMAT = "pdeanim-animation"
VERSION = 1


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def save_animation(path, animation: Animation, force: bool = False, extra: dict | None = None) -> None:
    """Write ``animation`` to ``path`` (.npz) atomically.

    Parameters
    ----------
    path : str or Path
    animation : Animation
    force : bool
        Overwrite an existing file.
    extra : dict of str -> array, optional
        More arrays to store, saved as ``extra_<key>``.
    """
    arrays = {
        "frames": animation.frames,
        "faces": animation.faces,
        "fps": np.float64(animation.fps),
        "metadata_json": np.array(json.dumps(_jsonable(animation.metadata))),
        "name": np.array(animation.name),
        "format": np.array(FORMAT),
        "version": np.int64(VERSION),
    }
    if animation.spine is not None:
        arrays["spine"] = animation.spine
    for key, value in (extra or {}).items():
        arrays[f"extra_{key}"] = np.asarray(value)
    with atomic_output(path, force) as f:
        np.savez_compressed(f, **arrays)


def load_animation(path, with_extra: bool = False):
    """Read an animation written by :func:`save_animation`.

    Returns
    -------
    Animation, or (Animation, dict of extra arrays) when ``with_extra``.
    """
    try:
        data = np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise PdeanimError(f"{path}: no such file") from None
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        raise PdeanimError(f"{path}: not a pdeanim .npz animation ({exc})") from None
    with data:
        if "format" not in data.files or str(data["format"]) != FORMAT:
            raise PdeanimError(f"{path}: not a pdeanim animation (no 'format' = {FORMAT!r} entry); "
                               "write one with `pdeanim swim ... -o OUT.npz` or `pdeanim walk ... -o OUT.npz`")
        for key in ("frames", "faces", "fps"):
            if key not in data.files:
                raise PdeanimError(f"{path}: missing the '{key}' array")
        try:
            metadata = json.loads(str(data["metadata_json"])) if "metadata_json" in data.files else {}
        except json.JSONDecodeError as exc:
            raise PdeanimError(f"{path}: 'metadata_json' is not valid JSON ({exc})") from None
        anim = Animation(
            frames=data["frames"],
            faces=data["faces"],
            fps=float(data["fps"]),
            spine=data["spine"] if "spine" in data.files else None,
            metadata=metadata,
            name=str(data["name"]) if "name" in data.files else "cycle",
        )
        extra = {k[len("extra_"):]: data[k] for k in data.files if k.startswith("extra_")}
    return (anim, extra) if with_extra else anim
