"""Immutable triangulated surface meshes.

Array convention, used everywhere in capsulekit: points are ``(n, 3)`` float arrays, triangles
``(m, 3)`` int arrays of point indices, vector fields ``(n, 3)``, tensors ``(..., 3, 3)``; the
components are always on the last axis (as in meshio, pyvista and trimesh). Flat ``3n`` vectors
appear only at the boundary of a linear solver.

Triangles are oriented counter-clockwise seen from the side their normal points to; for a closed
surface that normal points outwards (into the suspending fluid, physics.md §3).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from capsulekit._typing import Array, IntArray
from capsulekit.errors import MeshError


def readonly(a: np.ndarray) -> np.ndarray:
    """A contiguous, read-only view of ``a`` (for arrays held by frozen dataclasses)."""
    a = np.ascontiguousarray(a)
    a.setflags(write=False)
    return a


def split_triangles(triangles: np.ndarray, n_points: int) -> tuple[np.ndarray, np.ndarray]:
    """Split each triangle in four at its edge midpoints: the edges (unique, sorted node pairs) in
    the order their midpoints are numbered from ``n_points`` on, and the new triangles."""
    t = triangles
    edges = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    unique, inverse = np.unique(np.sort(edges, axis=1), axis=0, return_inverse=True)
    m = len(t)
    a, b, c = (n_points + inverse.reshape(3, m)[k] for k in range(3))  # midpoints of 01, 12, 20
    new = np.concatenate(
        [np.stack([t[:, 0], a, c], 1), np.stack([a, t[:, 1], b], 1),
         np.stack([c, b, t[:, 2]], 1), np.stack([a, b, c], 1)])  # fmt: skip
    return unique, new


@dataclass(frozen=True, eq=False)
class SurfaceMesh:
    """A surface made of flat (P1) triangles.

    Parameters
    ----------
    points
        Node coordinates, shape ``(n, 3)``.
    triangles
        Node indices of each triangle, shape ``(m, 3)``, counter-clockwise about the normal.
    labels
        Optional integer label per triangle, shape ``(m,)`` (e.g. wall and end sections of a
        channel boundary).

    Examples
    --------
    >>> import capsulekit as ck
    >>> round(ck.icosphere(3).volume / (4 * 3.141592653589793 / 3), 2)
    0.99
    """

    points: Array
    triangles: IntArray
    labels: IntArray | None = field(default=None)

    def __post_init__(self) -> None:
        points = np.asarray(self.points, dtype=np.float64)
        triangles = np.asarray(self.triangles, dtype=np.int64)
        if points.ndim != 2 or points.shape[1] != 3:
            raise MeshError(f"points must have shape (n, 3), got {points.shape}")
        if triangles.ndim != 2 or triangles.shape[1] != 3:
            raise MeshError(f"triangles must have shape (m, 3), got {triangles.shape}")
        if triangles.size and (triangles.min() < 0 or triangles.max() >= len(points)):
            raise MeshError("triangle indices out of range of the points")
        if not np.all(np.isfinite(points)):
            raise MeshError("points contain NaN or infinite coordinates")
        object.__setattr__(self, "points", readonly(points))
        object.__setattr__(self, "triangles", readonly(triangles))
        if self.labels is not None:
            labels = np.asarray(self.labels, dtype=np.int64)
            if labels.shape != (len(triangles),):
                raise MeshError(f"labels must have shape ({len(triangles)},), got {labels.shape}")
            object.__setattr__(self, "labels", readonly(labels))

    # ------------------------------------------------------------------ sizes
    @property
    def n_points(self) -> int:
        return len(self.points)

    @property
    def n_triangles(self) -> int:
        return len(self.triangles)

    # ------------------------------------------------------------ per triangle
    @cached_property
    def _area_vectors(self) -> Array:
        """(x1 − x0) × (x2 − x0) per triangle, shape ``(m, 3)``: twice the area times the normal."""
        x = self.points[self.triangles]
        return np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0])

    @cached_property
    def triangle_areas(self) -> Array:
        """Triangle areas, shape ``(m,)``."""
        return readonly(0.5 * np.linalg.norm(self._area_vectors, axis=1))

    @cached_property
    def triangle_normals(self) -> Array:
        """Unit triangle normals, shape ``(m, 3)``."""
        return readonly(self._area_vectors / (2.0 * self.triangle_areas[:, None]))

    @cached_property
    def triangle_centroids(self) -> Array:
        """Triangle centroids, shape ``(m, 3)``."""
        return readonly(self.points[self.triangles].mean(axis=1))

    # ---------------------------------------------------------------- per node
    @cached_property
    def vertex_areas(self) -> Array:
        """Lumped nodal areas A_i (a third of each adjacent triangle), shape ``(n,)``."""
        a = np.zeros(self.n_points)
        np.add.at(a, self.triangles.ravel(), np.repeat(self.triangle_areas / 3.0, 3))
        return readonly(a)

    @cached_property
    def vertex_normals(self) -> Array:
        """Unit nodal normals, area-weighted average of the adjacent triangles, shape ``(n, 3)``."""
        nv = np.zeros((self.n_points, 3))
        for k in range(3):
            np.add.at(nv, self.triangles[:, k], self._area_vectors)
        return readonly(nv / np.linalg.norm(nv, axis=1, keepdims=True))

    # ----------------------------------------------------------------- global
    @property
    def area(self) -> float:
        """Total area."""
        return float(self.triangle_areas.sum())

    @property
    def volume(self) -> float:
        """Enclosed volume by the divergence theorem, V = (1/3) ∮ x·n dS (closed meshes only)."""
        x0 = self.points[self.triangles[:, 0]]
        return float(np.einsum("ij,ij->", x0, self._area_vectors) / 6.0)

    @property
    def centroid(self) -> Array:
        """Centroid of the enclosed volume (closed meshes), shape ``(3,)``.

        Sum over the tetrahedra (origin, x0, x1, x2) of their signed volume times their centroid.
        """
        x = self.points[self.triangles]
        vol = np.einsum("ij,ij->i", x[:, 0], self._area_vectors) / 6.0
        return (vol[:, None] * x.sum(axis=1) / 4.0).sum(axis=0) / vol.sum()

    @cached_property
    def edges(self) -> IntArray:
        """Unique undirected edges, shape ``(e, 2)`` with ``edges[:, 0] < edges[:, 1]``."""
        t = self.triangles
        e = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
        return readonly(np.unique(np.sort(e, axis=1), axis=0))

    @property
    def edge_lengths(self) -> Array:
        """Lengths of :attr:`edges`, shape ``(e,)``."""
        return np.linalg.norm(self.points[self.edges[:, 1]] - self.points[self.edges[:, 0]], axis=1)

    def is_closed(self) -> bool:
        """True when every edge is shared by exactly two triangles with opposite directions."""
        t = self.triangles
        directed = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
        _, counts = np.unique(np.sort(directed, axis=1), axis=0, return_counts=True)
        if not np.all(counts == 2):
            return False
        # consistent orientation: each directed edge appears once
        return len(np.unique(directed, axis=0)) == len(directed)

    # ------------------------------------------------------- new meshes
    def with_points(self, points: ArrayLike) -> SurfaceMesh:
        """Same connectivity and labels, new node positions."""
        return SurfaceMesh(np.asarray(points, dtype=float), self.triangles, self.labels)

    def with_labels(self, labels: ArrayLike) -> SurfaceMesh:
        """Same geometry, new triangle labels."""
        return SurfaceMesh(self.points, self.triangles, np.asarray(labels))

    def scaled(self, factor: float) -> SurfaceMesh:
        """Scaled about the origin."""
        return self.with_points(self.points * factor)

    def translated(self, offset: ArrayLike) -> SurfaceMesh:
        """Translated by ``offset`` (3,)."""
        return self.with_points(self.points + np.asarray(offset, dtype=float))

    def refined(self) -> SurfaceMesh:
        """Subdivided once, each triangle in four (:func:`split_triangles`, labels inherited), in
        the node order of :func:`~capsulekit.geometry.shapes.icosphere`: ``icosphere(k).refined()``
        has the connectivity of ``icosphere(k + 1)``, so a shape reached on a coarse mesh can start
        a run on the finer one (mesh continuation).

        The new node on edge ij is the chord midpoint lifted along the mean nodal normal by
        ``(x_j − x_i)·(n_j − n_i)/8``, the sag of the circular arc through x_i, x_j with normals
        n_i, n_j. With area-weighted nodal normals the distance to the surface stays O(h²), but
        7–17× smaller than the chord midpoint's (measured on an ellipsoid, levels 1–3,
        ``tests/test_mesh.py``). The first ``n_points`` nodes are the original ones.
        """
        x, n = self.points, self.vertex_normals
        edges, triangles = split_triangles(self.triangles, self.n_points)
        i, j = edges[:, 0], edges[:, 1]
        normal = n[i] + n[j]
        normal /= np.linalg.norm(normal, axis=1, keepdims=True)
        sag = np.einsum("ij,ij->i", x[j] - x[i], n[j] - n[i]) / 8.0
        mid = 0.5 * (x[i] + x[j]) + sag[:, None] * normal
        labels = None if self.labels is None else np.tile(self.labels, 4)
        return SurfaceMesh(np.concatenate([x, mid]), triangles, labels)

    def flipped(self) -> SurfaceMesh:
        """Reversed orientation (normals point the other way)."""
        return SurfaceMesh(self.points, self.triangles[:, ::-1], self.labels)

    # ----------------------------------------------------------- export
    def to_meshio(self, point_data: dict | None = None, cell_data: dict | None = None):
        """A ``meshio.Mesh`` with one triangle block; cell data arrays have shape ``(m, ...)``."""
        import meshio

        cells = [("triangle", np.asarray(self.triangles))]
        cd = {k: [np.asarray(v)] for k, v in (cell_data or {}).items()}
        if self.labels is not None:
            cd.setdefault("label", [np.asarray(self.labels)])
        return meshio.Mesh(np.asarray(self.points), cells, point_data=point_data or {}, cell_data=cd)

    def write(self, path: str | Path, **data) -> Path:
        """Write with meshio (format from the suffix: .vtu, .vtk, .obj, .stl, .ply, ...).

        The file is written to a temporary name in the same folder and renamed, so an interrupted
        write never leaves a truncated file behind. ``data`` goes to :meth:`to_meshio`.
        """
        path = Path(path)
        tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
        self.to_meshio(**data).write(tmp)
        tmp.replace(path)
        return path
