"""Curve-set files: the JSON format that describes a PDE body.

Schema (``schema_version`` 1)::

    {
      "format": "pdeanim-curves",
      "schema_version": 1,
      "units": "model",                 # free text: "model" (body length 1), "m", "dm", ...
      "order": 4,                       # PDE order, 4 or 6
      "smoothing": 1.0,                 # a > 0
      "scale": 3.0,                     # derivative scale s (order 6: number or [s1, s2]); null = default
      "modes": null,                    # Fourier modes M; null = K//2 - 1
      "remainder": true,                # Bloor-Wilson spectral remainder
      "patches": "chain",               # curves form one chain of 3p+1 (order 4) or 5p+1 (order 6)
      "curves": [[[x, y, z], ...], ...],  # (C, K, 3): C closed curves of K points, v_j = 2πj/K
      "children": [                     # optional blended child patches (fins, limbs)
        {"name": "dorsal_fin", "parent_patch": 2,
         "blend": {"center": [u, v], "radii": [du, dv]}   # or {"uv": [[u, v], ...]} with K points
         "curves": [[[a, s, n], ...], ...],               # (2N-1, K, 3) in the local frame at the blend
                                                           # centre: along u, side, outward normal
         "order": 4, "smoothing": 1.0, "scale": null, "modes": null}
      ],
      "metadata": {}                    # anything else (provenance, fit report, ...)
    }

Every curve of one file has the same K (>= 8) and starts at corresponding
points running the same way round (see ``docs/conventions.md``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._fileio import atomic_output
from ..errors import PdeanimError

FORMAT = "pdeanim-curves"
SCHEMA_VERSION = 1


@dataclass
class CurveSet:
    """A PDE body description: chain curves, PDE settings and children.

    Attributes
    ----------
    curves : (C, K, 3) array
    order : int (4 or 6)
    smoothing : float
    scale : float, pair or None
    modes : int or None
    remainder : bool
    units : str
    children : list of :class:`pdeanim.pde.body.BlendedChild`
    metadata : dict
    """

    curves: np.ndarray
    order: int = 4
    smoothing: float = 1.0
    scale: object = None
    modes: int | None = None
    remainder: bool = True
    units: str = "model"
    children: list = field(default_factory=list)
    metadata: dict = field(default_factory=dict)

    def body(self):
        """Build the :class:`~pdeanim.pde.body.PDEBody` (children attached)."""
        from ..pde.body import PDEBody

        body = PDEBody.from_curves(self.curves, self.order, self.smoothing, self.scale, self.modes, self.remainder)
        for child in self.children:
            body.add_child(child)
        return body


def _fail(path, where, what):
    raise PdeanimError(f"{path}: {where}: {what}")


def _array(path, where, value, ndim_shape, ndim=3):
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        _fail(path, where, "must be nested lists of numbers (ragged lists or non-numbers found); "
                           "every curve needs the same number K of [x, y, z] points")
    if arr.ndim != ndim or arr.shape[-1] != 3:
        _fail(path, where, f"must have shape {ndim_shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        idx = tuple(int(i) for i in np.argwhere(~np.isfinite(arr))[0][:-1])
        _fail(path, f"{where}{list(idx)}", "is not finite (NaN or inf)")
    return arr


def load_curves(path) -> CurveSet:
    """Read a curve-set JSON file; a bad file gets an error naming the field or index."""
    from ..pde.body import BlendedChild, chain_patch_count
    from ..pde.solver import normalise_order

    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise PdeanimError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise PdeanimError(f"{path}: cannot read it as text ({exc})") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise PdeanimError(f"{path}: not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})") from None
    if not isinstance(doc, dict):
        _fail(path, "top level", "must be a JSON object with a 'curves' field")
    if doc.get("format", FORMAT) != FORMAT:
        _fail(path, "'format'", f"must be {FORMAT!r}, got {doc.get('format')!r}")
    version = doc.get("schema_version", SCHEMA_VERSION)
    if version != SCHEMA_VERSION:
        _fail(path, "'schema_version'", f"this pdeanim reads version {SCHEMA_VERSION}, got {version!r}")
    if "curves" not in doc:
        _fail(path, "'curves'", "missing: give the chain of closed curves as [[[x, y, z], ...], ...]")
    curves = _array(path, "'curves'", doc["curves"], "(C, K, 3)")
    order = doc.get("order", 4)
    try:
        N = normalise_order(order)
    except PdeanimError as exc:
        _fail(path, "'order'", str(exc))
    if N not in (2, 3):
        _fail(path, "'order'", f"must be 4 or 6, got {order!r}")
    try:
        chain_patch_count(len(curves), N)
    except PdeanimError as exc:
        _fail(path, "'curves'", str(exc))
    if curves.shape[1] < 8:
        _fail(path, "'curves'", f"each curve needs at least K = 8 points, got K = {curves.shape[1]}")
    smoothing = doc.get("smoothing", 1.0)
    if not isinstance(smoothing, (int, float)) or isinstance(smoothing, bool) or not smoothing > 0:
        _fail(path, "'smoothing'", f"must be a number > 0, got {smoothing!r}")
    modes = doc.get("modes")
    if modes is not None and (not isinstance(modes, int) or isinstance(modes, bool) or not 1 <= modes <= curves.shape[1] // 2 - 1):
        _fail(path, "'modes'", f"must be null or a whole number in 1..{curves.shape[1] // 2 - 1} (K//2 - 1), got {modes!r}")
    patches = doc.get("patches", "chain")
    if patches != "chain":
        _fail(path, "'patches'", f"only \"chain\" is supported, got {patches!r}")
    children = []
    for i, c in enumerate(doc.get("children", []) or []):
        where = f"'children'[{i}]"
        if not isinstance(c, dict):
            _fail(path, where, "must be an object with name, parent_patch, blend and curves")
        for key in ("parent_patch", "blend", "curves"):
            if key not in c:
                _fail(path, f"{where}.{key}", "missing")
        local = _array(path, f"{where}.curves", c["curves"], "(2N-1, K, 3)")
        blend = c["blend"]
        child_order = c.get("order", 4)
        try:
            if isinstance(blend, dict) and "uv" in blend:
                uv = np.asarray(blend["uv"], float)
                child = BlendedChild(c.get("name", f"child{i}"), int(c["parent_patch"]), uv, local,
                                     child_order, c.get("smoothing", 1.0), c.get("scale"), c.get("modes"))
            elif isinstance(blend, dict) and "center" in blend and "radii" in blend:
                child = BlendedChild.ellipse(c.get("name", f"child{i}"), int(c["parent_patch"]),
                                             tuple(blend["center"]), tuple(blend["radii"]), local,
                                             order=child_order, smoothing=c.get("smoothing", 1.0),
                                             scale=c.get("scale"), modes=c.get("modes"))
            else:
                _fail(path, f"{where}.blend", "must be {\"center\": [u, v], \"radii\": [du, dv]} or {\"uv\": [[u, v], ...]}")
        except (TypeError, ValueError) as exc:
            _fail(path, where, str(exc))
        n_patches = chain_patch_count(len(curves), N)
        if not 0 <= child.parent < n_patches:
            _fail(path, f"{where}.parent_patch", f"must be in 0..{n_patches - 1}, got {child.parent}")
        children.append(child)
    return CurveSet(curves, 2 * N, float(smoothing), doc.get("scale"), modes, bool(doc.get("remainder", True)),
                    str(doc.get("units", "model")), children, dict(doc.get("metadata", {}) or {}))


def _round(arr, digits=9):
    return np.round(np.asarray(arr, float), digits).tolist()


def save_curves(path, curve_set: CurveSet, force: bool = False) -> None:
    """Write ``curve_set`` as JSON, atomically (refuses to overwrite without ``force``)."""
    from .npz import _jsonable

    children = []
    for child in curve_set.children:
        children.append({"name": child.name, "parent_patch": int(child.parent),
                         "blend": {"uv": _round(child.blend_uv)}, "curves": _round(child.local_curves),
                         "order": int(child.order if child.order in (4, 6) else 2 * child.order),
                         "smoothing": float(child.smoothing), "scale": _jsonable(child.scale),
                         "modes": child.modes})
    doc = {"format": FORMAT, "schema_version": SCHEMA_VERSION, "units": curve_set.units,
           "order": int(curve_set.order if curve_set.order in (4, 6) else 2 * curve_set.order),
           "smoothing": float(curve_set.smoothing), "scale": _jsonable(curve_set.scale),
           "modes": curve_set.modes, "remainder": bool(curve_set.remainder), "patches": "chain",
           "curves": _round(curve_set.curves), "children": children,
           "metadata": _jsonable(curve_set.metadata)}
    with atomic_output(path, force, mode="w") as f:
        json.dump(doc, f, separators=(",", ":"))
