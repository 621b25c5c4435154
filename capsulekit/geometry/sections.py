"""Plane sections of triangulated surfaces: the profile a microscope sees (physics.md §5)."""

from __future__ import annotations

import numpy as np

from capsulekit.errors import MeshError
from capsulekit.geometry.mesh import Array, IntArray, SurfaceMesh


def _edge_crossings(mesh: SurfaceMesh, axis: int, offset: float) -> tuple[Array, IntArray, IntArray]:
    """Crossing points of the mesh edges with the plane x[axis] = offset.

    Returns the crossing point of every edge that changes sign (shape ``(e, 3)``), the edge index of
    each edge, and for every triangle the indices (into the crossing list) of its crossed edges, −1
    where an edge is not crossed, shape ``(m, 3)``. Nodes exactly on the plane are nudged by 1e-12
    (relative to the mesh size) to keep every crossing transversal.
    """
    d = mesh.points[:, axis] - offset
    scale = np.abs(mesh.points).max()
    d = np.where(np.abs(d) < 1e-12 * scale, 1e-12 * scale, d)
    t = mesh.triangles
    local = np.stack([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]], axis=1)  # (m, 3, 2)
    edges, inverse = np.unique(np.sort(local.reshape(-1, 2), axis=1), axis=0, return_inverse=True)
    da, db = d[edges[:, 0]], d[edges[:, 1]]
    crossed = da * db < 0
    s = da[crossed] / (da[crossed] - db[crossed])
    pa, pb = mesh.points[edges[crossed, 0]], mesh.points[edges[crossed, 1]]
    points = pa + s[:, None] * (pb - pa)
    index = np.full(len(edges), -1)
    index[crossed] = np.arange(crossed.sum())
    return points, np.flatnonzero(crossed), index[inverse.reshape(-1, 3)]


SMOOTH_LEVELS = 2
"""Butterfly subdivisions of the surface cut by :func:`surface_section` where the plane misses its nodes."""


def plane_section(mesh: SurfaceMesh, axis: int = 0, offset: float = 0.0) -> list[Array]:
    """Closed polylines where the plane x[axis] = offset cuts a closed surface.

    Each crossed triangle contributes one segment between two of its edges; segments sharing an edge
    crossing are chained into loops. The polyline vertices lie on the mesh edges, so the section of
    an inscribed P1 mesh converges at second order in the element size.

    Parameters
    ----------
    mesh
        Closed triangulated surface.
    axis
        0, 1 or 2: the plane is normal to x, y or z.
    offset
        Position of the plane along that axis [length].

    Returns
    -------
    list of arrays
        One ``(k, 3)`` array per closed loop (first point not repeated), longest loop first.

    Examples
    --------
    >>> import capsulekit as ck
    >>> loop, = plane_section(ck.icosphere(3), axis=0)
    >>> loop.shape[1]
    3
    """
    if axis not in (0, 1, 2):
        raise ValueError(f"axis must be 0, 1 or 2, got {axis!r}")
    points, _, tri_edges = _edge_crossings(mesh, axis, offset)
    if len(points) == 0:
        return []
    rows = tri_edges[(tri_edges >= 0).sum(axis=1) == 2]
    segments = np.sort(rows, axis=1)[:, 1:]  # the two crossed edges (the −1 sorts first)
    neighbours: dict[int, list[int]] = {}
    for a, b in segments:
        neighbours.setdefault(int(a), []).append(int(b))
        neighbours.setdefault(int(b), []).append(int(a))
    if any(len(v) != 2 for v in neighbours.values()):
        raise MeshError("the section is not a set of closed loops: is the mesh closed and manifold?")
    loops, seen = [], set()
    for start in neighbours:
        if start in seen:
            continue
        loop, prev, cur = [start], None, start
        seen.add(start)
        while True:
            a, b = neighbours[cur]
            nxt = b if a == prev else a
            if nxt == start:
                break
            loop.append(nxt)
            seen.add(nxt)
            prev, cur = cur, nxt
        loops.append(points[loop])
    return sorted(loops, key=len, reverse=True)


def mirror_plane(mesh: SurfaceMesh, axis: int = 0, offset: float = 0.0) -> bool:
    """Whether ``mesh`` is its own mirror image in the plane x[axis] = offset, node for node (to 1e-9 of
    its size): the mid-plane of a centred, symmetrically meshed capsule."""
    from scipy.spatial import cKDTree

    points = mesh.points
    image = points.copy()
    image[:, axis] = 2.0 * offset - image[:, axis]
    distance, _ = cKDTree(points).query(image)
    return bool(distance.max() <= 1e-9 * np.abs(points).max())


def butterfly(mesh: SurfaceMesh, levels: int = SMOOTH_LEVELS) -> SurfaceMesh:
    """``mesh`` subdivided ``levels`` times by the (modified) butterfly scheme (VTK's
    ``vtkButterflySubdivisionFilter``): interpolating — the nodes stay where they are — and converging
    to a smooth (C¹) surface, each level four times the triangles."""
    import pyvista as pv

    faces = np.hstack([np.full((mesh.n_triangles, 1), 3), mesh.triangles]).ravel()
    fine = pv.PolyData(np.asarray(mesh.points, dtype=float), faces).subdivide(levels, subfilter="butterfly")
    return SurfaceMesh(np.asarray(fine.points, dtype=float), np.asarray(fine.faces).reshape(-1, 4)[:, 1:])


def surface_section(mesh: SurfaceMesh, axis: int = 0, offset: float = 0.0) -> list[Array]:
    """The section of the smooth surface through ``mesh``'s nodes by the plane x[axis] = offset.

    Where the plane is a mirror plane of the mesh (:func:`mirror_plane`: a centred capsule's mid-plane,
    through a ring of its nodes) that is :func:`plane_section` of the mesh itself, as it always was.
    Elsewhere the plane cuts the flat triangles between rows of nodes, whose chords lie inside the
    surface by up to their sag: the section of a faceted capsule shrinks *linearly* in the plane's
    distance from its mirror plane (at 2562 nodes, L of a confined capsule's section 0.05ℓ off it
    0.2 % short), an artefact larger than the quadratic change of the smooth surface it stands for.
    There the section is that of the :func:`butterfly` subdivision (:data:`SMOOTH_LEVELS`): on an
    ellipsoid of 2562 nodes its length within 2e-4 of the exact section's at every offset, against
    up to 9e-4 for the faceted one (``tests/test_observables.py``).
    """
    if mirror_plane(mesh, axis, offset):
        return plane_section(mesh, axis, offset)
    return plane_section(butterfly(mesh), axis, offset)
