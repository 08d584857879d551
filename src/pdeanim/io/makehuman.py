"""MakeHuman assets: MHCLO / proxy fittings, base meshes, JSON rigs and weights.

MakeHuman files are decimetres on disk; pdeanim works in metres
(``docs/conventions.md``). :func:`load_makehuman_obj` converts on loading;
:func:`evaluate_fitting` takes the unit of the vertices it is given.

An MHCLO (clothes) or PROXY (low-poly body) fitting ties each of its vertices
to the base mesh ``hm08``. A ``verts`` row is either one base index (the vertex
sits on it) or ``i j k  wi wj wk  dx dy dz``: the barycentric combination of
three base vertices plus an offset, each offset component scaled by a body
measurement, ``scale_x = |B[a].x − B[b].x| / ref`` from the ``x_scale a b ref``
line (and likewise for y and z). Evaluating the rows on a *moved* base mesh
moves the garment with the body — the ground truth a transfer is scored
against. Only the file format is implemented here (from the CC0 data files);
no MakeHuman code is used.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import PdeanimError

DM_TO_M = 0.1


@dataclass
class Fitting:
    """A parsed MHCLO / PROXY file.

    Attributes
    ----------
    name, basemesh, obj_file : str
    indices : (N, 3) int        base-mesh vertex indices per fitted vertex
    weights : (N, 3) float      barycentric weights
    offsets : (N, 3) float      offsets in decimetres (before scaling)
    scales : dict axis -> (a, b, ref_dm)   body measurements for the offsets
    delete_verts : (D,) int     base vertices the garment hides
    header : dict               other ``key value`` lines
    """

    name: str
    basemesh: str
    obj_file: str
    indices: np.ndarray
    weights: np.ndarray
    offsets: np.ndarray
    scales: dict
    delete_verts: np.ndarray
    header: dict = field(default_factory=dict)
    path: str = ""

    @property
    def n_vertices(self) -> int:
        return len(self.indices)


def read_fitting(path) -> Fitting:
    """Read an ``.mhclo`` or ``.proxy`` file.

    Raises
    ------
    PdeanimError
        Missing file, a malformed ``verts`` row (line number given), or no rows.
    """
    path = Path(path)
    if not path.exists():
        raise PdeanimError(f"{path}: no such file")
    header = {}
    scales = {}
    idx, wts, offs = [], [], []
    deleted = []
    section = None
    with open(path, encoding="utf-8", errors="replace") as f:
        for lineno, raw in enumerate(f, 1):
            line = raw.split("#", 1)[0].strip()
            if not line:
                continue
            parts = line.split()
            key = parts[0]
            if key == "verts":
                section = "verts"
                continue
            if key == "delete_verts":
                section = "delete"
                continue
            if key in ("x_scale", "y_scale", "z_scale"):
                try:
                    scales[key[0]] = (int(parts[1]), int(parts[2]), float(parts[3]))
                except (IndexError, ValueError):
                    raise PdeanimError(f"{path}: line {lineno}: {key} needs 'a b reference', got {line!r}") from None
                continue
            if section == "verts" and _is_number(key):
                try:
                    nums = [float(x) for x in parts]
                except ValueError:
                    raise PdeanimError(f"{path}: line {lineno}: a verts row must be numbers, got {line!r}") from None
                if len(nums) == 1:
                    i = int(nums[0])
                    idx.append((i, i, i))
                    wts.append((1.0, 0.0, 0.0))
                    offs.append((0.0, 0.0, 0.0))
                elif len(nums) >= 9:
                    idx.append((int(nums[0]), int(nums[1]), int(nums[2])))
                    wts.append(tuple(nums[3:6]))
                    offs.append(tuple(nums[6:9]))
                else:
                    raise PdeanimError(f"{path}: line {lineno}: a verts row has 1 or 9 numbers "
                                       f"(i j k wi wj wk dx dy dz), got {len(nums)}")
                continue
            if section == "delete" and _is_number(key):
                toks = parts
                k = 0
                while k < len(toks):
                    if k + 2 < len(toks) and toks[k + 1] == "-":
                        deleted.extend(range(int(toks[k]), int(toks[k + 2]) + 1))
                        k += 3
                    else:
                        deleted.append(int(toks[k]))
                        k += 1
                continue
            section = None if key not in ("verts", "delete_verts") else section
            header[key] = " ".join(parts[1:])
    if not idx:
        raise PdeanimError(f"{path}: no 'verts' rows found; not an MHCLO/PROXY fitting file")
    return Fitting(header.get("name", path.stem), header.get("basemesh", ""), header.get("obj_file", ""),
                   np.array(idx, dtype=np.int64), np.array(wts, dtype=float), np.array(offs, dtype=float),
                   scales, np.array(sorted(set(deleted)), dtype=np.int64), header, str(path))


def _is_number(tok) -> bool:
    try:
        float(tok)
        return True
    except ValueError:
        return False


def fitting_scales(fitting: Fitting, vertices, units="dm") -> np.ndarray:
    """(3,) offset scale factors measured on ``vertices`` (1 where a scale line is absent)."""
    v = np.asarray(vertices, dtype=float)
    unit = 1.0 if units == "dm" else DM_TO_M
    s = np.ones(3)
    for k, axis in enumerate("xyz"):
        if axis in fitting.scales:
            a, b, ref = fitting.scales[axis]
            if max(a, b) >= len(v):
                raise PdeanimError(f"{fitting.path}: {axis}_scale refers to base vertex {max(a, b)}, "
                                   f"but the base mesh has {len(v)}")
            s[k] = abs(v[a, k] - v[b, k]) / (ref * unit) if ref else 1.0
    return s


def evaluate_fitting(fitting: Fitting, base_vertices, scale_vertices=None, units="dm") -> np.ndarray:
    """Positions (N, 3) of the fitted vertices on a base mesh.

    Parameters
    ----------
    fitting : Fitting
    base_vertices : (Vb, 3) or (F, Vb, 3)
        The (possibly moved) base mesh, every vertex (helpers included).
    scale_vertices : (Vb, 3), optional
        Where to measure the offset scales (default: ``base_vertices``; pass
        the rest pose to keep the garment's thickness fixed while it moves).
    units : 'dm' or 'm'
        Units of ``base_vertices``; offsets (decimetres in the file) follow.

    Returns
    -------
    (N, 3) or (F, N, 3) in the units of ``base_vertices``.
    """
    B = np.asarray(base_vertices, dtype=float)
    if units not in ("dm", "m"):
        raise PdeanimError(f"units must be 'dm' or 'm', got {units!r}")
    nb = B.shape[-2]
    if fitting.indices.max() >= nb:
        raise PdeanimError(f"{fitting.path}: fitting refers to base vertex {int(fitting.indices.max())}, "
                           f"but the base mesh has {nb} (keep the full base mesh with its helpers)")
    unit = 1.0 if units == "dm" else DM_TO_M
    if B.ndim == 3:
        return np.stack([evaluate_fitting(fitting, b, scale_vertices, units) for b in B])
    ref = B if scale_vertices is None else np.asarray(scale_vertices, dtype=float)
    s = fitting_scales(fitting, ref, units)
    pos = np.einsum("nk,nkd->nd", fitting.weights, B[fitting.indices])
    return pos + fitting.offsets * unit * s


def load_makehuman_obj(path, units="m"):
    """A MakeHuman OBJ (decimetres on disk) as a LoadedMesh in ``units`` ('m' or 'dm').

    Vertex order is the file's ``v`` order; quads are split into triangles.
    """
    from ..extract.load import load_mesh

    m = load_mesh(path)
    if units == "m":
        m.vertices = m.vertices * DM_TO_M
    elif units != "dm":
        raise PdeanimError(f"units must be 'm' or 'dm', got {units!r}")
    return m


def read_json_asset(path) -> dict:
    """Read a ``.mhskel`` skeleton or ``.mhw`` weights file (JSON)."""
    path = Path(path)
    if not path.exists():
        raise PdeanimError(f"{path}: no such file")
    try:
        with open(path, encoding="utf-8") as f:
            data = json.load(f)
    except json.JSONDecodeError as exc:
        raise PdeanimError(f"{path}: not valid JSON (line {exc.lineno}: {exc.msg}); "
                           ".mhskel and .mhw files are JSON") from None
    if not isinstance(data, dict):
        raise PdeanimError(f"{path}: expected a JSON object at the top level")
    return data
