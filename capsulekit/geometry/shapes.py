"""Closed surfaces the capsule starts from: the icosahedral sphere of the paper (§III C) and the geodesic
spheres between its levels."""

from __future__ import annotations

import math

import numpy as np

from capsulekit.errors import ParameterError
from capsulekit.geometry.mesh import SurfaceMesh, split_triangles

_PHI = (1.0 + 5.0**0.5) / 2.0
_ICOSAHEDRON_POINTS = np.array(
    [[-1, _PHI, 0], [1, _PHI, 0], [-1, -_PHI, 0], [1, -_PHI, 0],
     [0, -1, _PHI], [0, 1, _PHI], [0, -1, -_PHI], [0, 1, -_PHI],
     [_PHI, 0, -1], [_PHI, 0, 1], [-_PHI, 0, -1], [-_PHI, 0, 1]], dtype=float)  # fmt: skip
_ICOSAHEDRON_TRIANGLES = np.array(
    [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11],
     [1, 5, 9], [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8],
     [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9],
     [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]])  # fmt: skip


def icosphere_nodes(level: int) -> int:
    """Number of nodes of :func:`icosphere` at ``level``: 10·4^level + 2."""
    return 10 * 4**level + 2


def icosphere_level(n_nodes: int) -> int:
    """Subdivision level whose icosphere has exactly ``n_nodes`` nodes (162, 642, 2562, 10242, ...)."""
    for level in range(9):
        if icosphere_nodes(level) == n_nodes:
            return level
    valid = ", ".join(str(icosphere_nodes(k)) for k in range(1, 7))
    raise ParameterError(f"no icosahedral sphere has {n_nodes} nodes; choose one of {valid}")


MAX_FREQUENCY = 256
"""The finest geodesic sphere :func:`sphere_frequency` accepts (655 362 nodes, the icosphere of level 8)."""


def sphere_frequency(n_nodes: int) -> int:
    """The frequency f of the geodesic sphere with ``n_nodes`` = 10 f² + 2 nodes (:func:`geodesic_sphere`):
    2^level for the icosphere's counts (162, 642, 2562, 10242), and others between them (1442: f 12,
    4002: f 20). Raises :class:`~capsulekit.errors.ParameterError` for any other count."""
    f = math.isqrt(max(int(n_nodes) - 2, 0) // 10) if isinstance(n_nodes, (int, np.integer)) else 0
    if f < 1 or f > MAX_FREQUENCY or 10 * f * f + 2 != n_nodes:
        raise ParameterError(f"no geodesic sphere has {n_nodes!r} nodes: a sphere has 10 f² + 2 (f = 1 to "
                             f"{MAX_FREQUENCY}), e.g. 162, 642, 2562 (the paper's), 4002 or 10242")
    return f


def geodesic_sphere(frequency: int, radius: float = 1.0) -> SurfaceMesh:
    """Sphere of 10 f² + 2 nodes and 20 f² triangles, f = 2^level · k with k odd: the :func:`icosphere` of
    that level with each triangle cut into k² by the lines parallel to its sides (class I), the new nodes
    lifted radially onto the sphere. k = 1 is :func:`icosphere` itself, node for node.

    It fills the gaps between the icosphere's levels (a factor 4 in nodes): 4002 nodes (f 20, the level-2
    icosphere cut by 5) is 1.25 times finer than the paper's 2562 in edge length, with the same element
    quality (longest over shortest edge 1.20 against 1.19, largest over smallest triangle 1.32 against
    1.30; cutting the icosahedron itself by 5 before halving twice gives 1.33 and 1.62), and the three
    coordinate planes stay mirror planes of the mesh. :meth:`SurfaceMesh.refined` of a k > 1 sphere is
    not the sphere of frequency 2f (whose cuts come after the halvings).

    Parameters
    ----------
    frequency
        f ≥ 1: the number of segments each edge of the icosahedron is divided into.
    radius
        Sphere radius (length units of the caller).

    Examples
    --------
    >>> geodesic_sphere(20).n_points
    4002
    """
    if not isinstance(frequency, (int, np.integer)) or not 1 <= frequency <= MAX_FREQUENCY:
        raise ParameterError(f"geodesic sphere frequency must be an integer from 1 to {MAX_FREQUENCY}, got {frequency!r}")
    level = (frequency & -frequency).bit_length() - 1  # the power of two in f
    k = int(frequency) >> level
    coarse = icosphere(level, radius)
    if k == 1:
        return coarse
    i, j = np.array([(i, j) for i in range(k + 1) for j in range(k + 1 - i)]).T
    local = {(a, b): n for n, (a, b) in enumerate(zip(i, j, strict=True))}
    up = [(local[a, b], local[a + 1, b], local[a, b + 1]) for a in range(k) for b in range(k - a)]
    down = [(local[a + 1, b], local[a + 1, b + 1], local[a, b + 1]) for a in range(k) for b in range(k - a - 1)]
    cut = np.array(up + down)  # k² triangles of the barycentric grid, oriented as the triangle they cut
    x = coarse.points[coarse.triangles]  # (m, 3, 3)
    grid = x[:, :1] + (i[None, :, None] * (x[:, 1:2] - x[:, :1]) + j[None, :, None] * (x[:, 2:3] - x[:, :1])) / k
    grid = radius * grid / np.linalg.norm(grid, axis=2, keepdims=True)
    triangles = (cut[None] + len(i) * np.arange(coarse.n_triangles)[:, None, None]).reshape(-1, 3)
    grid = grid.reshape(-1, 3)
    # the nodes neighbouring triangles share merged (their copies agree to rounding, the nodes are
    # ≥ 1e-3 radius apart), numbered in order of first appearance with the icosphere's nodes first
    keys = np.round(np.concatenate([coarse.points, grid]) / (radius * 1e-7)).astype(np.int64)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    number = np.argsort(np.argsort(first))[inverse.ravel()][coarse.n_points:]
    points = np.empty((len(first), 3))
    points[number] = grid
    points[: coarse.n_points] = coarse.points  # exactly (the grid's copies are renormalised)
    return SurfaceMesh(points, number[triangles])


def icosphere(level: int = 4, radius: float = 1.0) -> SurfaceMesh:
    """Sphere from an icosahedron subdivided ``level`` times (Walter et al. 2010; paper §III C).

    Parameters
    ----------
    level
        Subdivision level; the mesh has 10·4^level + 2 nodes and 20·4^level triangles
        (level 2: 162 nodes, 3: 642, 4: 2562 as in the paper, 5: 10242).
    radius
        Sphere radius (length units of the caller).

    Returns
    -------
    SurfaceMesh
        Nodes on the sphere, triangles oriented with outward normals.

    Examples
    --------
    >>> icosphere(2).n_points
    162
    """
    if not 0 <= int(level) <= 8 or int(level) != level:
        raise ParameterError(f"icosphere level must be an integer from 0 to 8, got {level!r}")
    if not radius > 0:
        raise ParameterError(f"radius must be positive, got {radius!r}")
    points = _ICOSAHEDRON_POINTS / np.linalg.norm(_ICOSAHEDRON_POINTS, axis=1, keepdims=True)
    triangles = _ICOSAHEDRON_TRIANGLES.copy()
    for _ in range(int(level)):
        edges, triangles = split_triangles(triangles, len(points))
        mid = points[edges[:, 0]] + points[edges[:, 1]]
        points = np.concatenate([points, mid / np.linalg.norm(mid, axis=1, keepdims=True)])
    return SurfaceMesh(radius * points, triangles)



def sphere_of_nodes(n_nodes: int, radius: float = 1.0) -> SurfaceMesh:
    """The geodesic sphere of ``n_nodes`` = 10 f² + 2 nodes (:func:`sphere_frequency`,
    :func:`geodesic_sphere`): the capsule mesh of a 3D run of that many nodes."""
    return geodesic_sphere(sphere_frequency(n_nodes), radius)
