"""Preview files: MP4 (H.264), GIF and PNG, and rendering a whole cycle into one.

Loops are seamless because only the ``F`` stored frames ``t_k = kT/F`` are
written, never the closing duplicate of frame 0 (``docs/conventions.md``), so a
player looping the file goes from frame ``F-1`` straight back to frame 0.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from .._fileio import atomic_path, check_writable
from ..errors import PdeanimError

__all__ = ["VIDEO_FORMATS", "BACKENDS", "Progress", "write_video", "gif_durations", "render_frames",
           "render_animation", "animation_camera"]

#: Output extensions of :func:`write_video` and what they hold.
VIDEO_FORMATS = {".mp4": "H.264 video (libx264, yuv420p)", ".gif": "looping GIF", ".png": "one image"}
BACKENDS = ("numpy", "vtk")


class Progress:
    """A one-line progress report on stderr: ``rendering 12/24`` rewritten in place.

    On a terminal the line updates with ``\\r``; otherwise only the final line is
    printed, so logs stay short.
    """

    def __init__(self, total: int, label: str = "rendering", stream=None, enabled: bool = True):
        self.total, self.label, self.enabled = int(total), label, enabled
        self.stream = sys.stderr if stream is None else stream
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.count = 0

    def update(self, n: int = 1) -> None:
        self.count += n
        if self.enabled and self.tty:
            self.stream.write(f"\r{self.label} {self.count}/{self.total}")
            self.stream.flush()

    def close(self, message: str = "") -> None:
        if self.enabled:
            end = f" {message}" if message else ""
            self.stream.write(f"{chr(13) if self.tty else ''}{self.label} {self.count}/{self.total}{end}\n")
            self.stream.flush()


def _check_format(path) -> str:
    ext = Path(path).suffix.lower()
    if ext not in VIDEO_FORMATS:
        valid = ", ".join(f"{k} ({v})" for k, v in VIDEO_FORMATS.items())
        raise PdeanimError(f"{path}: unknown output extension {ext or '(none)'!r}; valid: {valid}")
    return ext


def _as_uint8(frame, k) -> np.ndarray:
    a = np.asarray(frame)
    if a.ndim == 2:
        a = np.repeat(a[..., None], 3, axis=2)
    if a.ndim != 3 or a.shape[2] not in (3, 4) or a.shape[0] < 1 or a.shape[1] < 1:
        raise PdeanimError(f"frame {k}: expected an (H, W, 3) image, got shape {a.shape}")
    a = a[..., :3]
    if a.dtype != np.uint8:
        if np.issubdtype(a.dtype, np.floating):
            # floats in [0, 1] as matplotlib and skimage use them
            a = np.clip(np.rint(np.nan_to_num(a) * 255.0), 0, 255)
        a = a.astype(np.uint8)
    return np.ascontiguousarray(a)


def _pad_even(a) -> np.ndarray:
    """H.264 with yuv420p needs even sizes: add one edge row/column (replicated) where odd."""
    h, w = a.shape[:2]
    if h % 2 == 0 and w % 2 == 0:
        return a
    return np.pad(a, ((0, h % 2), (0, w % 2), (0, 0)), mode="edge")


def write_video(path, frames, fps=24.0, force=False, quality=8, progress=None):
    """Write images as an .mp4, .gif or .png file, atomically.

    Parameters
    ----------
    path : str or Path
        Output; the extension picks the format (see :data:`VIDEO_FORMATS`).
    frames : (F, H, W, 3) array or iterable of (H, W, 3) arrays
        uint8 images (floats are taken as [0, 1]). An iterator is consumed
        lazily for .mp4, so a long render never holds every frame in memory.
        A .png takes exactly one image.
    fps : float
        Frames per second. GIF delays are whole centiseconds, so .gif frames
        last 1000 / fps ms rounded per frame such that the loop keeps its
        period (see :func:`gif_durations`).
    force : bool
        Overwrite an existing file.
    quality : int
        H.264 quality 0..10 (imageio-ffmpeg's scale; 8 is visually lossless for previews).
    progress : Progress, optional
        Updated once per frame written.

    Returns
    -------
    int : the number of frames written.
    """
    ext = _check_format(path)
    if not (np.isfinite(fps) and fps > 0):
        raise PdeanimError(f"write_video: fps must be a positive number, got {fps}")
    check_writable(path, force)
    it = iter(frames if not isinstance(frames, np.ndarray) or frames.ndim == 4 else [frames])
    with atomic_path(path, force) as tmp:
        if ext == ".png":
            n = _write_png(tmp, it, path, progress)
        elif ext == ".gif":
            n = _write_gif(tmp, it, fps, progress)
        else:
            n = _write_mp4(tmp, it, fps, quality, progress)
        if n == 0:
            raise PdeanimError(f"{path}: no frames to write")
    return n


def _write_png(tmp, it, path, progress):
    from PIL import Image

    images = [_as_uint8(f, k) for k, f in zip(range(2), it)]
    if not images:
        return 0
    if len(images) > 1:
        raise PdeanimError(f"{path}: a .png holds one image, got several frames; write .mp4 or .gif for an "
                           "animation, or use pdeanim.render.filmstrip() for a strip of frames")
    Image.fromarray(images[0]).save(tmp, format="PNG")
    if progress:
        progress.update()
    return 1


def _write_gif(tmp, it, fps, progress):
    from PIL import Image

    images = []
    size = None
    for k, f in enumerate(it):
        a = _as_uint8(f, k)
        if size is None:
            size = a.shape
        elif a.shape != size:
            raise PdeanimError(f"frame {k}: size {a.shape[:2]} differs from frame 0's {size[:2]}")
        images.append(Image.fromarray(a))
        if progress:
            progress.update()
    if images:
        images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:], loop=0,
                       duration=gif_durations(len(images), fps), disposal=1, optimize=False)
    return len(images)


def gif_durations(n, fps):
    """Per-frame GIF delays in ms (multiples of 10: GIF counts centiseconds) summing to the period.

    ``1000 / fps`` is rarely a whole number of centiseconds (24 fps: 41.7 ms), so
    a constant delay would drift the loop; rounding the frame *times* instead
    keeps each delay within 10 ms of ``1000 / fps`` and the loop exactly ``n / fps``
    seconds (to 10 ms). Rates above 50 fps get delays browsers slow down.
    """
    cs = np.round(np.arange(n + 1) * 100.0 / fps)
    return [int(max(d, 1)) * 10 for d in np.diff(cs)]


def _write_mp4(tmp, it, fps, quality, progress):
    import imageio_ffmpeg

    writer = None
    n = 0
    size = None
    try:
        for k, f in enumerate(it):
            a = _pad_even(_as_uint8(f, k))
            if writer is None:
                size = a.shape
                writer = imageio_ffmpeg.write_frames(
                    str(tmp), (a.shape[1], a.shape[0]), fps=float(fps), codec="libx264", pix_fmt_in="rgb24",
                    pix_fmt_out="yuv420p", quality=quality, macro_block_size=1, ffmpeg_log_level="error",
                    output_params=["-movflags", "+faststart"])
                writer.send(None)  # start ffmpeg
            elif a.shape != size:
                raise PdeanimError(f"frame {k}: size {a.shape[:2]} differs from frame 0's {size[:2]}")
            writer.send(a)
            n += 1
            if progress:
                progress.update()
    finally:
        if writer is not None:
            writer.close()
    return n


# --------------------------------------------------------------------------- animations


def _check_backend(backend):
    """The render function of a backend name (pyvista imported only for 'vtk')."""
    if backend not in BACKENDS:
        raise PdeanimError(f"unknown render backend {backend!r}; valid: {', '.join(BACKENDS)}")
    from . import raster

    if backend == "vtk":
        raster._import_pyvista()
        return raster.render_vtk
    return raster.render


def animation_camera(animation, view="three_quarter", width=640, height=480, fov=30.0):
    """One camera that frames every frame of ``animation`` (it never jitters)."""
    from .raster import fit_camera

    # every vertex of every frame (thinned to ~1e6 points): a tighter fit than the bounding box
    step = max(1, animation.frames.size // 3 // 1_000_000)
    pts = [animation.frames[:, ::step].reshape(-1, 3)]
    if animation.spine is not None:
        pts.append(animation.spine.reshape(-1, 3))
    return fit_camera(np.concatenate(pts), view=view, aspect=width / height, fov=fov)


def render_frames(animation, indices=None, width=640, height=480, view="three_quarter", backend="numpy",
                  spine=True, camera=None, progress=None, **render_kw):
    """Yield rendered (H, W, 3) uint8 images of frames ``indices`` (default: all F stored frames).

    Parameters
    ----------
    animation : pdeanim.animation.Animation
    indices : sequence of int, optional
        Frame indices 0..F-1.
    width, height : int
    view : {"side", "top", "three_quarter"}
        Used when ``camera`` is None to frame the whole cycle.
    backend : {"numpy", "vtk"}
    spine : bool
        Draw the animation's spine (when it has one) in red on top of the body.
    camera : Camera, optional
    progress : Progress, optional
    **render_kw
        Passed to :func:`pdeanim.render.raster.render` (color, supersample, ...).
    """
    draw = _check_backend(backend)
    cam = camera if camera is not None else animation_camera(animation, view, width, height)
    idx = range(animation.n_frames) if indices is None else indices
    scene = None
    if backend == "vtk":
        from .raster import VtkScene

        scene = VtkScene()  # one VTK pipeline for every frame
        draw = scene.render
    try:
        for k in idx:
            lines = None
            if spine and animation.spine is not None:
                lines = [dict(points=animation.spine[k], color=(0.85, 0.1, 0.1), width=2.5, depth_test=False)]
            yield draw(animation.frames[k], animation.faces, cam, width=width, height=height, polylines=lines,
                       **render_kw)
            if progress:
                progress.update()
    finally:
        if scene is not None:
            scene.close()


def render_animation(animation, path, force=False, width=640, height=480, view="three_quarter", backend="numpy",
                     spine=True, fps=None, supersample=1, quiet=False, **render_kw):
    """Render every frame of a cycle and write a preview file.

    Parameters
    ----------
    animation : pdeanim.animation.Animation
    path : str or Path
        ``.mp4`` or ``.gif``: the F stored frames, looping seamlessly (no
        closing duplicate). ``.png``: a filmstrip of frames 1, 6, 12, 18, 24
        (:func:`pdeanim.render.plots.filmstrip`), panels at most 400 x 300.
    force : bool
        Overwrite an existing file.
    width, height : int
        Frame size in pixels.
    view : {"side", "top", "three_quarter"}
        Camera direction; the camera frames the whole cycle and stays still.
    backend : {"numpy", "vtk"}
        The numpy rasteriser (default, no dependencies) or pyvista/VTK.
    spine : bool
        Overlay the spine in red when the animation has one.
    fps : float, optional
        Playback rate; default the animation's own ``fps``.
    supersample : int
        Anti-aliasing factor of the numpy renderer.
    quiet : bool
        No progress line on stderr.

    Returns
    -------
    Path : the file written.
    """
    ext = _check_format(path)
    _check_backend(backend)
    check_writable(path, force)  # refuse before spending time rendering
    if ext == ".png":
        from .plots import filmstrip

        filmstrip(animation, path, view=view, force=force, backend=backend, spine=spine,
                  width=min(width, 400), height=min(height, 300), supersample=supersample)
        return Path(path)
    prog = Progress(animation.n_frames, enabled=not quiet)
    frames = render_frames(animation, None, width, height, view, backend, spine, supersample=supersample,
                           **render_kw)
    write_video(path, frames, animation.fps if fps is None else fps, force, progress=prog)
    prog.close(f"frames -> {path}")
    return Path(path)
