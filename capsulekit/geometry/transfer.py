"""A deformed capsule carried from one mesh of its rest sphere onto another (a chart's 2562-node shape as
the start of a 4002-node run): material points matched by where they sit on the rest sphere."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from capsulekit.errors import MeshError
from capsulekit.geometry.mesh import Array, IntArray, SurfaceMesh

CANDIDATES = 8
"""Rest-sphere triangles (nearest by centroid) searched for the one holding each target node."""


def rest_barycentric(reference: SurfaceMesh, directions: Array) -> tuple[IntArray, Array]:
    """For each unit vector of ``directions`` ``(n, 3)``, the triangle of ``reference`` (a sphere about
    the origin) that the ray from the origin crosses, and the barycentric coordinates of the crossing,
    ``(n,)`` and ``(n, 3)`` (each row ≥ 0, summing to 1)."""
    x = reference.points[reference.triangles]  # (m, 3, 3)
    centroids = x.mean(axis=1)
    centroids /= np.linalg.norm(centroids, axis=1, keepdims=True)
    _, near = cKDTree(centroids).query(directions, k=min(CANDIDATES, reference.n_triangles))
    corners = x[near]  # (n, k, 3 corners, 3)
    # d = Σ μ_i x_i solved per candidate: the μ are ≥ 0 for the triangle the ray crosses
    mu = np.linalg.solve(np.swapaxes(corners, -1, -2), np.broadcast_to(directions[:, None, :], near.shape + (3,))[..., None])[..., 0]
    worst = mu.min(axis=2)
    pick = np.argmax(worst, axis=1)
    rows = np.arange(len(directions))
    if np.any(worst[rows, pick] < -1e-9):
        raise MeshError("a target node lies outside every nearby triangle of the reference sphere")
    weights = np.clip(mu[rows, pick], 0.0, None)
    triangles: IntArray = near[rows, pick]
    return triangles, weights / weights.sum(axis=1, keepdims=True)


def carried_onto(reference: SurfaceMesh, shape: Array, target: SurfaceMesh) -> Array:
    """The deformed capsule ``shape`` (nodes ``(n, 3)`` of ``reference``, its rest sphere about the origin)
    carried onto ``target``, another mesh of the same rest sphere: each target node goes where the
    material point at its place on the rest sphere went, linearly across the reference triangles, and
    the result is scaled about its centroid to ``shape``'s volume times the ratio of the two rest meshes'
    volumes (the chords of the coarser facets would otherwise deflate the finer capsule by their
    O(h²) volume defect, 0.08 % from 2562 to 4002 nodes). A start for a run, not a steady state: the
    nodes sit on the coarse facets, O(h²) inside the smooth surface, until the run relaxes them."""
    points = np.asarray(shape, dtype=float)
    if points.shape != reference.points.shape:
        raise MeshError(f"the shape has {len(points)} nodes, its reference sphere {reference.n_points}")
    directions = target.points / np.linalg.norm(target.points, axis=1, keepdims=True)
    triangle, weights = rest_barycentric(reference, directions)
    carried = np.einsum("nk,nkd->nd", weights, points[reference.triangles[triangle]])
    volume = SurfaceMesh(points, reference.triangles).volume * target.volume / reference.volume
    centre = carried.mean(axis=0)
    scale = (volume / target.with_points(carried).volume) ** (1.0 / 3.0)
    return centre + scale * (carried - centre)
