"""pdeanim.io: animation exporters, chosen by the output's extension.

>>> from pdeanim.io import FORMATS
>>> sorted(FORMATS)[:3]
['.glb', '.gltf', '.mdd']

Every writer is atomic and refuses to overwrite an existing output unless ``force``.
The submodules (``gltf``, ``pointcache``, ``obj``, ``usd``, ``npz``) are imported only when
used, so importing this package stays cheap.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import PdeanimError

__all__ = ["FORMATS", "write_animation", "output_kind"]

#: Output formats of :func:`write_animation`, by extension.
FORMATS = {
    ".glb": "glTF 2.0 binary: morph-target vertex animation, one-hot LINEAR weights, closing key at T "
            "(three.js, Blender, Unity, Unreal)",
    ".gltf": "glTF 2.0 JSON with the buffer embedded (base64): same content as .glb",
    ".pc2": "PC2 point cache (F unique frames) + NAME.obj = frame 0 beside it (Blender/3ds Max Mesh Cache)",
    ".mdd": "MDD point cache (F unique frames, times k/fps) + NAME.obj = frame 0 beside it (Blender, LightWave)",
    ".usda": "USD text: UsdGeom.Mesh with time-sampled points, frames 0..F (needs pdeanim[usd])",
    ".usdc": "USD binary (crate): same content as .usda (needs pdeanim[usd])",
    ".npz": "pdeanim archive: raw float64 frames, faces, spine and every parameter (pdeanim.io.npz)",
    "FOLDER/": "OBJ sequence: FOLDER/frame_0000.obj ... (a path ending with '/' or with no extension)",
}


def _valid_list() -> str:
    return ", ".join(FORMATS)


def output_kind(path) -> str:
    """The FORMATS key that ``path`` selects (``"FOLDER/"`` for an OBJ sequence).

    Raises
    ------
    PdeanimError
        For an unknown extension, listing the valid ones.
    """
    text = str(path)
    if text.endswith(("/", "\\")):
        return "FOLDER/"
    suffix = Path(text).suffix.lower()
    if suffix == "":
        return "FOLDER/"
    if suffix in FORMATS:
        return suffix
    raise PdeanimError(f"{text}: unknown output format {suffix!r}; valid: {_valid_list()}")


def write_animation(path, animation, force: bool = False, extras: dict | None = None, protect=()) -> list[Path]:
    """Write ``animation`` in the format named by ``path``'s extension.

    Parameters
    ----------
    path : str or Path
        ``.glb``, ``.gltf``, ``.pc2``, ``.mdd``, ``.usda``, ``.usdc``, ``.npz``, or a folder
        (ending with ``/`` or with no extension) for an OBJ sequence. See :data:`FORMATS`.
    animation : pdeanim.animation.Animation
    force : bool
        Overwrite existing outputs. Without it nothing is written if any output exists
        (for .pc2/.mdd both the cache and its .obj are checked first).
    extras : dict, optional
        glTF only: JSON-able entries added to ``scenes[0].extras`` (beside ``"pdeanim"``).
        The other formats ignore it (their metadata comes from ``animation.metadata``).
    protect : iterable of paths
        Inputs that no output may replace, even with ``force`` (a point cache's
        frame-0 ``.obj`` beside ``fish.pc2`` would otherwise overwrite ``fish.obj``).

    Returns
    -------
    list of Path
        Every file (or folder) written, the main output first.
    """
    kind = output_kind(path)
    path = Path(path)
    if kind in (".glb", ".gltf"):
        from .gltf import write_morph_glb

        return [write_morph_glb(path, animation, force=force, extras=extras)]
    if kind in (".pc2", ".mdd"):
        from .obj import write_obj
        from .pointcache import write_mdd, write_pc2

        obj_path = path.with_suffix(".obj")
        for p in protect or ():
            if Path(p).exists() and obj_path.exists() and obj_path.resolve() == Path(p).resolve():
                raise PdeanimError(f"{path}: its frame-0 mesh {obj_path.name} would replace the input {p}; "
                                   f"name the output differently (e.g. {path.stem}_anim{kind})")
        if not force:
            for p in (path, obj_path):
                if p.exists():
                    raise PdeanimError(f"{p}: already exists; pass --force (force=True) to overwrite it "
                                       f"({kind} writes {path.name} and {obj_path.name})")
        writer = write_pc2 if kind == ".pc2" else write_mdd
        writer(path, animation.frames, animation.fps, force=force)
        try:
            write_obj(obj_path, animation.frames[0], animation.faces, force=force)
        except BaseException:
            path.unlink(missing_ok=True)  # never leave a cache without its mesh
            raise
        return [path, obj_path]
    if kind in (".usda", ".usdc"):
        from .usd import write_usd

        return [write_usd(path, animation, force=force)]
    if kind == ".npz":
        from .npz import save_animation

        save_animation(path, animation, force=force)
        return [path]
    from .obj import write_obj_sequence

    return [write_obj_sequence(path, animation, force=force)]
