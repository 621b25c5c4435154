"""The channel's two mirror symmetries, x → −x and y → −y, in the wall solve.

A centred capsule in a square, rectangular or circular channel, meshed symmetrically (the icosphere
is symmetric under both mirrors, and so are the channel meshes), keeps both symmetries: its load q
satisfies q(M x) = M q(x) for M ∈ G = {I, M_x, M_y, M_x M_y}, and so do the wall's right-hand side
r = S_C[q] and density φ. Then φ is known from its values on one representative node of each orbit
of G, and the wall equation S_B[φ] = r reduces to those nodes (group-theoretically: to the trivial
representation of G),

    Σ_j Σ_{g ∈ images(j)} A(i, g j) M_g φ_j = r_i      (i, j representatives),

where images(j) are the distinct nodes g j, and on a node of a mirror plane the component that mirror
flips is zero (so it is no unknown and its equation 0 = 0 is dropped). The reduced matrix has about a
quarter of the unknowns: a sixteenth of the LU's storage, a 64th of its factorisation, a sixteenth of
each triangular solve, and the right-hand side S_C[q] is needed on a quarter of the wall nodes. The
reduction is exact for symmetric right-hand sides (tests/test_wall.py compares it with the full solve).

The capsule's own single layer and the wall's velocity on it are then needed on one capsule node of
each orbit too (:meth:`capsulekit.flow.CapsuleFlow.disturbance`), and a run in the reduced subspace
keeps the capsule exactly symmetric: its velocity is a symmetric field by construction, of the
symmetric part of the shape (:meth:`MirrorSymmetry.symmetrise`). Without that, rounding errors of 1e-15 in the
modes that break the symmetry grow (the element-scale wrinkles of a compressed bending-free membrane
grow from any seed, docs/validation.md) and reach 1e-6 ℓ within a 162-node run, which the reduced
wall could not follow. Those modes are then not followed at all: a centred capsule's physics, as in the
paper, but not an off-centre one's — ``Simulation(mirror_wall=False)`` or an asymmetric start solves
the full wall.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from capsulekit.geometry.mesh import Array, SurfaceMesh

MIRRORS = np.array([[1.0, 1.0, 1.0], [-1.0, 1.0, 1.0], [1.0, -1.0, 1.0], [-1.0, -1.0, 1.0]])
"""The diagonals of the four elements of G: I, M_x, M_y, M_x M_y."""

SYMMETRIC_START_TOLERANCE = 1e-8
"""Largest departure [ℓ] of a start shape's node from the mirror image of its partner for a run to be
solved in the mirror-symmetric subspace (:meth:`capsulekit.simulation.Simulation.capsule_flow`)."""

MATCH_TOLERANCE = 1e-9
"""A node's mirror image must lie this close (relative to the mesh's size) to another node."""


@dataclass(frozen=True, eq=False)
class MirrorSymmetry:
    """How G permutes the nodes of one mesh.

    Attributes
    ----------
    permutations
        ``(4, n)``: node ``permutations[g, i]`` is the image of node i under element g of G.
    representatives
        One node per orbit (its smallest index), ``(r,)``.
    images
        ``(r, 4)`` bool: element g gives a new node of representative k's orbit (the first element
        of G reaching each node).
    free
        ``(r, 3)`` bool: component c of the density at representative k is an unknown (not flipped
        by a mirror that fixes the node).
    """

    permutations: np.ndarray
    representatives: np.ndarray
    images: np.ndarray
    free: np.ndarray = field(repr=False)

    @property
    def size(self) -> int:
        """Unknowns of the reduced problem."""
        return int(self.free.sum())

    def expand(self, reduced: Array) -> Array:
        """The full field ``(n, 3)`` of the symmetric field whose free representative components are
        ``reduced`` (``(size,)``)."""
        values = np.zeros((len(self.representatives), 3))
        values[self.free] = reduced
        out = np.empty((self.permutations.shape[1], 3))
        for g in range(4):
            sel = self.images[:, g]
            out[self.permutations[g, self.representatives[sel]]] = values[sel] * MIRRORS[g]
        return out

    def restrict(self, values: Array) -> Array:
        """The free representative components ``(size,)`` of values ``(r, 3)`` at the representatives."""
        return np.asarray(values, dtype=float)[self.free]

    def reduce_columns(self, matrix: Array) -> Array:
        """``matrix`` ``(rows, 3 n)`` acting on a full symmetric field, as a matrix ``(rows, size)``
        acting on its free representative components: Σ over each representative's images of the
        columns of the image node times M_g."""
        reps = len(self.representatives)
        out = np.zeros((matrix.shape[0], reps, 3))
        for g in range(4):
            sel = np.flatnonzero(self.images[:, g])
            nodes = self.permutations[g, self.representatives[sel]]
            cols = (3 * nodes[:, None] + np.arange(3)[None, :]).ravel()
            out[:, sel, :] += matrix[:, cols].reshape(matrix.shape[0], len(sel), 3) * MIRRORS[g]
        return out[:, self.free]

    def symmetrise(self, values: Array) -> Array:
        """The projection ``(n, 3)`` of a nodal vector field onto the symmetric fields:
        (1/4) Σ_g M_g v(g x) at every node (each element of G is its own inverse)."""
        v = np.asarray(values, dtype=float)
        return np.sum([v[self.permutations[g]] * MIRRORS[g] for g in range(4)], axis=0) / 4.0

    def asymmetry(self, points: Array) -> float:
        """Largest distance between a node of a mesh with these permutations and the mirror image
        of its partner: 0 for a symmetric shape."""
        p = np.asarray(points, dtype=float)
        return float(max(np.abs(p[self.permutations[g]] - p * MIRRORS[g]).max() for g in range(1, 4)))


def mirror_symmetry(mesh: SurfaceMesh) -> MirrorSymmetry | None:
    """The permutations of ``mesh``'s nodes under G, or None if the mesh is not symmetric under both
    mirrors (to :data:`MATCH_TOLERANCE`)."""
    points = mesh.points
    scale = float(np.abs(points).max()) or 1.0
    tree = cKDTree(points)
    permutations = np.empty((4, len(points)), dtype=np.int64)
    for g in range(4):
        distance, index = tree.query(points * MIRRORS[g])
        if distance.max() > MATCH_TOLERANCE * scale or len(np.unique(index)) != len(points):
            return None
        permutations[g] = index
    orbit_min = permutations.min(axis=0)
    representatives = np.flatnonzero(orbit_min == np.arange(len(points)))
    images = np.zeros((len(representatives), 4), dtype=bool)
    for k, j in enumerate(representatives):
        seen: set[int] = set()
        for g in range(4):
            node = int(permutations[g, j])
            if node not in seen:
                seen.add(node)
                images[k, g] = True
    fixed = permutations[:, representatives] == representatives[None, :]  # (4, r): g fixes the node
    flipped = (MIRRORS[:, None, :] < 0) & fixed[:, :, None]  # (4, r, 3)
    return MirrorSymmetry(permutations, representatives, images, ~flipped.any(axis=0))
