"""The :class:`Animation` container: a cyclic vertex animation.

Loop convention (see ``docs/conventions.md``): an animation of ``F`` frames at
``fps`` frames per second has period ``T = F / fps`` and stores the frames at
``t_k = k T / F`` for ``k = 0 .. F-1``. Frame ``F`` would equal frame 0 and is
*not* stored; keyframed exporters add it as the closing key at ``t = T``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import PdeanimError


@dataclass
class Animation:
    """A looping vertex animation of one triangle mesh.

    Parameters
    ----------
    frames : (F, V, 3) float array
        Vertex positions per frame, model units (body length L = 1 unless
        ``metadata['units']`` says otherwise), Y up.
    faces : (nF, 3) int array
        Triangle indices into the vertices, counter-clockwise seen from outside.
    fps : float
        Frames per second. The period is ``F / fps`` seconds.
    spine : (F, S, 3) float array, optional
        The PDE spine A0 per frame, for plots and the viewer.
    metadata : dict
        Every parameter used and the metrics measured (JSON-serialisable).
    name : str
        Short name used for clips and files.
    """

    frames: np.ndarray
    faces: np.ndarray
    fps: float = 24.0
    spine: np.ndarray | None = None
    metadata: dict = field(default_factory=dict)
    name: str = "cycle"

    def __post_init__(self):
        self.frames = np.asarray(self.frames, dtype=float)
        self.faces = np.asarray(self.faces, dtype=np.int64)
        if self.frames.ndim != 3 or self.frames.shape[2] != 3 or self.frames.shape[0] < 1:
            raise PdeanimError(f"Animation.frames must have shape (F, V, 3) with F >= 1, got {self.frames.shape}")
        if self.faces.ndim != 2 or self.faces.shape[1] != 3:
            raise PdeanimError(f"Animation.faces must have shape (nF, 3), got {self.faces.shape}")
        if self.faces.size and (self.faces.min() < 0 or self.faces.max() >= self.frames.shape[1]):
            raise PdeanimError("Animation.faces index vertices that do not exist")
        if not np.all(np.isfinite(self.frames)):
            raise PdeanimError("Animation.frames contain NaN or inf")
        if not (np.isfinite(self.fps) and self.fps > 0):
            raise PdeanimError(f"Animation.fps must be a positive number, got {self.fps}")
        if self.spine is not None:
            self.spine = np.asarray(self.spine, dtype=float)
            if self.spine.ndim != 3 or self.spine.shape[0] != self.frames.shape[0]:
                raise PdeanimError(f"Animation.spine must have shape (F, S, 3), got {self.spine.shape}")

    @property
    def n_frames(self) -> int:
        return self.frames.shape[0]

    @property
    def n_vertices(self) -> int:
        return self.frames.shape[1]

    @property
    def duration(self) -> float:
        """Period T in seconds."""
        return self.n_frames / self.fps

    @property
    def times(self) -> np.ndarray:
        """(F,) frame times t_k = k T / F on [0, T)."""
        return np.arange(self.n_frames) / self.fps

    @property
    def rest(self) -> np.ndarray:
        """(V, 3) frame 0, the base mesh of keyframed exports."""
        return self.frames[0]

    def scaled(self, factor: float) -> "Animation":
        """A copy with every coordinate multiplied by ``factor`` (e.g. body length in metres)."""
        meta = dict(self.metadata)
        meta["scale"] = meta.get("scale", 1.0) * factor
        return Animation(self.frames * factor, self.faces.copy(), self.fps,
                         None if self.spine is None else self.spine * factor, meta, self.name)
