"""Triangle meshes from PDE surface grids.

A grid ``(nu, nv, 3)`` is periodic in v (columns v_j = 2πj/nv, the seam is
welded: column nv−1 connects back to column 0). A row whose points coincide (a
boundary curve collapsed to a point, such as a snout or a tail tip) becomes a
single vertex with a fan of triangles. Faces are oriented so their normals point
away from the row centroids (outwards for a tube).

The topology is computed once at rest (:class:`GridTopology`) and reused for
every animation frame: vertices of a frame are a gather from its grid.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import PdeanimError


@dataclass
class GridTopology:
    """Mesh topology of one or more periodic grids stacked in a flat point array.

    Attributes
    ----------
    shapes : list of (nu, nv)
        Grid shapes in the order their points are concatenated.
    take : (V,) int
        Index into the concatenated flattened grid points for each vertex.
    faces : (nF, 3) int
    part : (V,) int
        Which grid each vertex comes from.
    """

    shapes: list
    take: np.ndarray
    faces: np.ndarray
    part: np.ndarray

    def vertices(self, grids) -> np.ndarray:
        """(V, 3) vertices from a list of grids (or one flat (P, 3) / (F, P, 3) point array)."""
        if isinstance(grids, (list, tuple)):
            flat = np.concatenate([np.asarray(g).reshape(-1, 3) for g in grids])
            return flat[self.take]
        arr = np.asarray(grids)
        return arr[..., self.take, :]

    @property
    def n_points(self) -> int:
        return int(sum(nu * nv for nu, nv in self.shapes))


def collapsed_rows(grid: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """(nu,) bool: rows whose points all coincide within ``tol`` × the grid's size."""
    g = np.asarray(grid)
    scale = max(float(np.ptp(g.reshape(-1, 3), axis=0).max()), 1e-300)
    spread = np.linalg.norm(g - g.mean(axis=1, keepdims=True), axis=2).max(axis=1)
    return spread <= tol * scale


def grid_topology(grids, tol: float = 1e-9) -> GridTopology:
    """Topology for a list of periodic grids (each (nu, nv, 3)), welded seams and collapsed rows."""
    takes, faces, parts = [], [], []
    point_offset = 0
    vertex_offset = 0
    shapes = []
    for part_id, grid in enumerate(grids):
        grid = np.asarray(grid, dtype=float)
        if grid.ndim != 3 or grid.shape[2] != 3 or grid.shape[0] < 2 or grid.shape[1] < 3:
            raise PdeanimError(f"a surface grid must have shape (nu >= 2, nv >= 3, 3), got {grid.shape}")
        nu, nv = grid.shape[:2]
        shapes.append((nu, nv))
        collapsed = collapsed_rows(grid, tol)
        # vertex index of every grid point
        index = np.empty((nu, nv), dtype=np.int64)
        take = []
        count = vertex_offset
        for i in range(nu):
            if collapsed[i]:
                index[i, :] = count
                take.append(point_offset + i * nv)
                count += 1
            else:
                index[i, :] = count + np.arange(nv)
                take.extend(point_offset + i * nv + np.arange(nv))
                count += nv
        i0 = np.arange(nu - 1)[:, None]
        j0 = np.arange(nv)[None, :]
        j1 = (j0 + 1) % nv
        a = index[i0, j0]
        b = index[i0 + 1, j0]
        c = index[i0 + 1, j1]
        d = index[i0, j1]
        tri = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
        keep = (tri[:, 0] != tri[:, 1]) & (tri[:, 1] != tri[:, 2]) & (tri[:, 0] != tri[:, 2])
        tri = tri[keep]
        # orient outwards: normals away from the centroid of the rows they touch
        verts = np.concatenate([grid.reshape(-1, 3)[np.asarray(take) - point_offset]])
        local = tri - vertex_offset
        p0, p1, p2 = verts[local[:, 0]], verts[local[:, 1]], verts[local[:, 2]]
        normal = np.cross(p1 - p0, p2 - p0)
        rows = np.repeat(np.arange(nu - 1), 2 * nv)[keep]
        centre = grid.mean(axis=1)
        radial = (p0 + p1 + p2) / 3 - 0.5 * (centre[rows] + centre[rows + 1])
        if np.sum(normal * radial) < 0:
            tri = tri[:, [0, 2, 1]]
        takes.append(np.asarray(take, dtype=np.int64))
        faces.append(tri)
        parts.append(np.full(count - vertex_offset, part_id))
        vertex_offset = count
        point_offset += nu * nv
    return GridTopology(shapes, np.concatenate(takes), np.concatenate(faces), np.concatenate(parts))


@dataclass
class Mesh:
    """A triangle mesh with per-vertex part labels.

    Attributes
    ----------
    vertices : (V, 3) float
    faces : (nF, 3) int, outward
    part : (V,) int, index into ``part_names``
    part_names : list of str
    """

    vertices: np.ndarray
    faces: np.ndarray
    part: np.ndarray = None
    part_names: list = field(default_factory=list)

    def to_trimesh(self):
        import trimesh

        return trimesh.Trimesh(self.vertices, self.faces, process=False)


def grid_to_mesh(grid, tol: float = 1e-9):
    """(vertices (V, 3), faces (nF, 3)) of one periodic grid (nu, nv, 3).

    Examples
    --------
    >>> import numpy as np
    >>> v = 2 * np.pi * np.arange(8) / 8
    >>> r = np.array([0.0, 1.0, 1.0, 0.0])[:, None]
    >>> z = np.array([0.0, 0.3, 0.7, 1.0])[:, None]
    >>> grid = np.stack([r * np.cos(v), r * np.sin(v), z + 0 * v], axis=2)
    >>> V, F = grid_to_mesh(grid)
    >>> V.shape, F.shape     # two poles + two rings of 8
    ((18, 3), (32, 3))
    """
    topo = grid_topology([grid], tol)
    return topo.vertices([grid]), topo.faces


def patch_mesh(patch, grid=(41, 41)) -> Mesh:
    """Mesh of one :class:`~pdeanim.pde.patch.PDEPatch` at ``grid`` (NU x NV counting the seam)."""
    from .patch import grid_params

    u, v = grid_params(grid)
    X = patch.evaluate(u, v)
    V, F = grid_to_mesh(X)
    return Mesh(V, F, np.zeros(len(V), int), ["patch"])


MESH_FORMATS = {".obj": "Wavefront OBJ", ".ply": "Stanford PLY", ".stl": "STL", ".glb": "binary glTF"}


def write_mesh(path, vertices, faces, force: bool = False) -> None:
    """Write a static triangle mesh to .obj/.ply/.stl/.glb through trimesh, atomically.

    The vertex order is kept exactly as given.
    """
    from pathlib import Path

    import trimesh

    from .._fileio import atomic_path

    suffix = Path(path).suffix.lower()
    if suffix not in MESH_FORMATS:
        valid = ", ".join(MESH_FORMATS)
        raise PdeanimError(f"{path}: unknown mesh format {suffix or '(none)'!r}; use one of {valid}")
    mesh = trimesh.Trimesh(np.asarray(vertices, float), np.asarray(faces, np.int64), process=False)
    with atomic_path(path, force) as tmp:
        mesh.export(tmp, file_type=suffix[1:])
