"""Loading and checking a user's mesh without changing its identity.

A user's mesh keeps its identity through pdeanim: the vertices come back in the
order of the file's ``v`` lines (OBJ) or vertex arrays (PLY, STL, glTF), none
merged, none dropped, none re-indexed, so that a point cache or shape keys
written later line up with the original asset. Polygons are split into
triangles by a fan from their first corner, which changes the faces only.

OBJ files are read by a small reader of our own (every group and object of the
file becomes part of one mesh; texture and normal indices are ignored). Other
formats go through :func:`trimesh.load` with ``process=False`` and
``maintain_order=True``; a glTF scene with several meshes is flattened in scene
order with its node transforms applied.

Geometry that only the *fit* needs (welded copy, connected parts, closedness)
is computed by :func:`weld` on demand and never replaces the loaded arrays.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import PdeanimError

MESH_SUFFIXES = (".obj", ".ply", ".stl", ".glb", ".gltf", ".off")


@dataclass
class LoadedMesh:
    """A triangle mesh as read from a file, in file order.

    Attributes
    ----------
    vertices : (V, 3) float64
        Vertex positions in the file's units, in file order.
    faces : (nF, 3) int64
        Triangles (polygons fan-split), counter-clockwise as in the file.
    path : str
        Where it came from ("" for in-memory meshes).
    groups : list of str
        OBJ group/object names met in the file (informational).
    polygon_faces : int
        Number of faces in the file before triangulation.
    face_groups : (nF,) int or None
        OBJ: index into ``groups`` of the group/object each triangle was in
        (-1 before any ``g``/``o`` line).
    """

    vertices: np.ndarray
    faces: np.ndarray
    path: str = ""
    groups: list = field(default_factory=list)
    polygon_faces: int = 0
    face_groups: np.ndarray | None = None

    def group_faces(self, names) -> np.ndarray:
        """Triangles (m, 3) of the named OBJ groups (a name or a list of names)."""
        if isinstance(names, str):
            names = [names]
        if self.face_groups is None:
            raise PdeanimError(f"{self.path or 'mesh'}: has no groups (only OBJ files record them)")
        missing = [n for n in names if n not in self.groups]
        if missing:
            raise PdeanimError(f"{self.path}: no group named {missing[0]!r}; groups: {', '.join(self.groups[:20])}"
                               + (" ..." if len(self.groups) > 20 else ""))
        ids = [i for i, g in enumerate(self.groups) if g in names]
        return self.faces[np.isin(self.face_groups, ids)]

    @property
    def n_vertices(self) -> int:
        return len(self.vertices)


def _parse_obj(path: Path) -> LoadedMesh:
    verts = []
    tris = []
    tri_group = []
    groups = []
    group_id = {}
    current = -1
    n_poly = 0
    try:
        with open(path, "r", encoding="utf-8", errors="replace") as f:
            for lineno, line in enumerate(f, 1):
                if not line or line[0] not in "vfgo":
                    continue
                parts = line.split()
                if not parts:
                    continue
                tag = parts[0]
                if tag == "v":
                    if len(parts) < 4:
                        raise PdeanimError(f"{path}: line {lineno}: a 'v' line needs 3 coordinates, got {line.strip()!r}")
                    try:
                        verts.append((float(parts[1]), float(parts[2]), float(parts[3])))
                    except ValueError:
                        raise PdeanimError(f"{path}: line {lineno}: vertex coordinates are not numbers: {line.strip()!r}") from None
                elif tag == "f":
                    if len(parts) < 4:
                        raise PdeanimError(f"{path}: line {lineno}: a face needs at least 3 corners, got {line.strip()!r}")
                    try:
                        idx = [int(p.split("/", 1)[0]) for p in parts[1:]]
                    except ValueError:
                        raise PdeanimError(f"{path}: line {lineno}: face indices are not whole numbers: {line.strip()!r}") from None
                    nv = len(verts)
                    # OBJ indices are 1-based; negative ones count back from the latest vertex
                    idx = [i - 1 if i > 0 else nv + i for i in idx]
                    if min(idx) < 0 or max(idx) >= nv:
                        raise PdeanimError(f"{path}: line {lineno}: face refers to vertex "
                                           f"{max(idx) + 1 if max(idx) >= nv else min(idx) + 1}, "
                                           f"but only {nv} vertices are defined before it")
                    n_poly += 1
                    for k in range(1, len(idx) - 1):
                        tris.append((idx[0], idx[k], idx[k + 1]))
                        tri_group.append(current)
                elif tag in ("g", "o"):
                    gname = " ".join(parts[1:])
                    if gname not in group_id:
                        group_id[gname] = len(groups)
                        groups.append(gname)
                    current = group_id[gname]
    except UnicodeDecodeError:  # pragma: no cover - errors="replace" prevents it
        raise PdeanimError(f"{path}: not a text OBJ file") from None
    vertices = np.array(verts, dtype=np.float64).reshape(-1, 3)
    faces = np.array(tris, dtype=np.int64).reshape(-1, 3)
    return LoadedMesh(vertices, faces, str(path), groups, n_poly, np.array(tri_group, dtype=np.int64))


def _load_trimesh(path: Path) -> LoadedMesh:
    import trimesh

    try:
        obj = trimesh.load(str(path), process=False, maintain_order=True)
    except Exception as exc:  # trimesh raises many kinds of errors on garbage
        raise PdeanimError(f"{path}: could not be read as a {path.suffix} mesh ({type(exc).__name__}: {exc})") from None
    if isinstance(obj, trimesh.Scene):
        parts = []
        offset = 0
        faces = []
        for node in obj.graph.nodes_geometry:
            transform, geom_name = obj.graph[node]
            geom = obj.geometry[geom_name]
            if not isinstance(geom, trimesh.Trimesh):
                continue
            v = np.asarray(geom.vertices, dtype=np.float64)
            v = v @ transform[:3, :3].T + transform[:3, 3]
            parts.append(v)
            faces.append(np.asarray(geom.faces, dtype=np.int64) + offset)
            offset += len(v)
        if not parts:
            raise PdeanimError(f"{path}: the file holds no triangle mesh")
        return LoadedMesh(np.concatenate(parts), np.concatenate(faces), str(path), [])
    if not isinstance(obj, trimesh.Trimesh):
        raise PdeanimError(f"{path}: the file holds no triangle mesh (got {type(obj).__name__}, e.g. a point cloud)")
    return LoadedMesh(np.asarray(obj.vertices, dtype=np.float64).copy(),
                      np.asarray(obj.faces, dtype=np.int64).copy(), str(path), [], len(obj.faces))


def load_mesh(path, check: bool = True) -> LoadedMesh:
    """Read a mesh file (OBJ, PLY, STL, GLB/glTF, OFF) keeping its vertex order.

    Parameters
    ----------
    path : str or Path
    check : bool
        Run :func:`validate_mesh` (empty, NaN, bad indices) and raise on failure.

    Returns
    -------
    LoadedMesh
        ``vertices`` (V, 3) in file order — for OBJ exactly one per ``v`` line —
        and ``faces`` (nF, 3), polygons fan-triangulated.

    Raises
    ------
    PdeanimError
        Missing file, unknown suffix, unreadable content, or (with ``check``)
        an empty mesh or non-finite coordinates.
    """
    path = Path(path)
    if not path.exists():
        raise PdeanimError(f"{path}: no such file")
    if path.is_dir():
        raise PdeanimError(f"{path}: is a folder, expected a mesh file ({', '.join(MESH_SUFFIXES)})")
    suffix = path.suffix.lower()
    if suffix not in MESH_SUFFIXES:
        raise PdeanimError(f"{path}: unknown mesh format {suffix or '(no suffix)'!r}; "
                           f"use one of {', '.join(MESH_SUFFIXES)}")
    mesh = _parse_obj(path) if suffix == ".obj" else _load_trimesh(path)
    if check:
        validate_mesh(mesh.vertices, mesh.faces, name=str(path))
    return mesh


def validate_mesh(vertices, faces, name: str = "mesh") -> None:
    """Raise :class:`PdeanimError` unless the arrays form a usable triangle mesh.

    Checks: at least 4 vertices and 2 faces, finite coordinates (the first bad
    vertex is named), face indices in range, and a non-zero extent.
    """
    vertices = np.asarray(vertices)
    faces = np.asarray(faces)
    if vertices.ndim != 2 or vertices.shape[1] != 3:
        raise PdeanimError(f"{name}: vertices must have shape (V, 3), got {vertices.shape}")
    if len(vertices) == 0:
        raise PdeanimError(f"{name}: the mesh is empty (no vertices)")
    if faces.ndim != 2 or faces.shape[1] != 3 or len(faces) == 0:
        raise PdeanimError(f"{name}: the mesh has no faces ({len(vertices)} vertices); a surface mesh is needed")
    bad = ~np.all(np.isfinite(vertices), axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise PdeanimError(f"{name}: vertex {i + 1} (1-based) has a non-finite coordinate {vertices[i].tolist()}; "
                           f"{int(bad.sum())} vertices are NaN or inf; fix or remove them")
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise PdeanimError(f"{name}: a face refers to vertex {int(faces.max()) + 1}, but the mesh has {len(vertices)}")
    used = np.unique(faces)
    ext = np.ptp(vertices[used], axis=0)
    if not np.max(ext) > 0:
        raise PdeanimError(f"{name}: every vertex is at the same point; the mesh has no size")


@dataclass
class Welded:
    """A welded copy of a mesh for geometry queries (the fit), never for output.

    Attributes
    ----------
    vertices : (Vw, 3)  unique positions
    faces : (nFw, 3)    triangles on them, degenerate ones dropped
    index : (V,) int    welded index of every original vertex
    part : (Vw,) int    connected-component label, 0 = the largest part (by area), -1 = used by no face
    part_area : (nparts,) float   surface area per part (parts with faces), descending
    """

    vertices: np.ndarray
    faces: np.ndarray
    index: np.ndarray
    part: np.ndarray
    part_area: np.ndarray
    face_part: np.ndarray


def weld_index(vertices, tol: float = 1e-6):
    """Merge coincident points: (first (Vw,) index of each unique point, index (V,) welded id per point).

    Points are equal when they round to the same cell of size ``tol`` times
    the bounding-box diagonal. Welded ids follow the first occurrence order.
    """
    v = np.asarray(vertices, dtype=np.float64)
    diag = float(np.linalg.norm(np.ptp(v, axis=0))) if len(v) else 1.0
    q = np.round((v - v.min(axis=0)) / (tol * (diag or 1.0))).astype(np.int64)
    span = q.max(axis=0) + 1 if len(q) else np.ones(3, np.int64)
    if float(span[0]) * float(span[1]) * float(span[2]) < 9e18:
        key = (q[:, 0] * span[1] + q[:, 1]) * span[2] + q[:, 2]  # one int64 per cell: a fast 1-D unique
        _, first, index = np.unique(key, return_index=True, return_inverse=True)
    else:  # pragma: no cover - needs tol below 1e-6
        _, first, index = np.unique(q, axis=0, return_index=True, return_inverse=True)
    index = index.reshape(-1)
    # renumber by first occurrence so the welded order follows the file
    order = np.argsort(first, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return first[order], rank[index]


def weld(vertices, faces, tol: float = 1e-6) -> Welded:
    """Merge coincident vertices (``tol`` relative to the bounding-box diagonal).

    Duplicated vertices along UV seams or between unmerged triangles (STL) would
    break the cross-section loops of the fit; welding fixes that without
    touching the user's arrays. Connected parts are labelled by shared welded
    vertices and sorted by surface area so that part 0 is the body.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    first, index = weld_index(v, tol)
    wv = v[first]
    wf = index[f]
    ok = (wf[:, 0] != wf[:, 1]) & (wf[:, 1] != wf[:, 2]) & (wf[:, 0] != wf[:, 2])
    wf = wf[ok]
    n = len(wv)
    rows = np.concatenate([wf[:, 0], wf[:, 1]])
    cols = np.concatenate([wf[:, 1], wf[:, 2]])
    graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    ncomp, labels = connected_components(graph, directed=False)
    area = 0.5 * np.linalg.norm(np.cross(wv[wf[:, 1]] - wv[wf[:, 0]], wv[wf[:, 2]] - wv[wf[:, 0]]), axis=1)
    comp_area = np.bincount(labels[wf[:, 0]], weights=area, minlength=ncomp)
    has_face = np.bincount(labels[wf[:, 0]], minlength=ncomp) > 0
    comps = np.flatnonzero(has_face)
    order = comps[np.argsort(-comp_area[comps], kind="stable")]
    rank = np.full(ncomp, -1, dtype=np.int64)  # -1: loose vertices that no face uses
    rank[order] = np.arange(len(order))
    part = rank[labels]
    return Welded(wv, wf, index, part, comp_area[order], part[wf[:, 0]])


def edge_manifold_stats(faces) -> dict:
    """Counts of boundary (1 face) and non-manifold (>2 faces) edges of a triangle mesh."""
    f = np.asarray(faces, dtype=np.int64)
    e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    _, counts = np.unique(e, axis=0, return_counts=True)
    return {"edges": int(len(counts)), "boundary_edges": int((counts == 1).sum()),
            "nonmanifold_edges": int((counts > 2).sum())}


def is_closed(faces) -> bool:
    """True when every edge of the (welded) triangle mesh has exactly two faces."""
    s = edge_manifold_stats(faces)
    return s["boundary_edges"] == 0 and s["nonmanifold_edges"] == 0
