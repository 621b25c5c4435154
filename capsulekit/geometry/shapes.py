"""Closed surfaces the capsule starts from: the icosahedral sphere of the paper (§III C)."""

from __future__ import annotations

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

