"""Kinematics of P1 membrane triangles: reference configuration, deformation gradient, stretches.

Each flat triangle e carries a local orthonormal basis (g1, g2) of its *reference* plane, with g1
along the reference edge X1 − X0 and g3 = g1 × g2 the reference normal. The reference edge matrix

    D_e = [[(X1 − X0)·g1, (X2 − X0)·g1],
           [(X1 − X0)·g2, (X2 − X0)·g2]]        (2 × 2, upper triangular)

maps local reference coordinates to the reference edges; the current edge matrix is
E_e = [x1 − x0, x2 − x0] (3 × 2). The in-plane deformation gradient (physics.md §2) is

    F_e = E_e D_e⁻¹        (3 × 2: local reference coordinates -> current 3D vectors),

constant over the element, and C = FᵀF (2 × 2) is the right Cauchy–Green tensor, with the invariants
of Barthès-Biesel & Rallison (1981) I1 = tr C − 2 = λ1² + λ2² − 2 and I2 = det C − 1 = λ1²λ2² − 1.
Equivalently F_e = Σ_k x_k ⊗ b_k, where b_k (k = 0, 1, 2) are the reference gradients of the P1
shape functions in the local basis (:attr:`MembraneReference.shape_gradients`).

Everything below the dataclass is a pure function of arrays (no meshes, no laws), vectorised over
elements. Shapes: points ``(n, 3)``, triangles ``(m, 3)``, F ``(m, 3, 2)``, C ``(m, 2, 2)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike

from capsulekit._typing import Array, IntArray
from capsulekit.errors import MeshError
from capsulekit.geometry.mesh import SurfaceMesh, readonly

#: Triangles whose reference area is below this fraction of the mean area are rejected.
DEGENERATE_AREA_FRACTION = 1e-12


@dataclass(frozen=True, eq=False)
class MembraneReference:
    """Stress-free reference configuration of a P1 membrane, built once by
    :func:`reference_configuration`.

    The reference may differ from the initial shape of the capsule (prestress, physics.md §7: a
    sphere of radius a/(1 + α) as reference while the capsule starts at radius a); the current
    configuration must share its connectivity.

    Parameters
    ----------
    triangles
        Node indices per element, shape ``(m, 3)``.
    areas
        Reference element areas A⁰_e, shape ``(m,)`` [length²].
    inverse_edge_matrices
        D_e⁻¹ per element in the local reference basis, shape ``(m, 2, 2)`` [1/length].
    n_points
        Number of nodes n.
    """

    triangles: IntArray
    areas: Array
    inverse_edge_matrices: Array
    n_points: int

    @property
    def n_triangles(self) -> int:
        return len(self.triangles)

    @cached_property
    def shape_gradients(self) -> Array:
        """Reference gradients b_k of the three P1 shape functions in the local basis, shape
        ``(m, 3, 2)``: b_0 = −(row 0 + row 1 of D⁻¹), b_1 = row 0, b_2 = row 1, so that
        F_e = Σ_k x_k ⊗ b_k and ∂F_e/∂x_k = I ⊗ b_k."""
        Dinv = self.inverse_edge_matrices
        b = np.empty((self.n_triangles, 3, 2))
        b[:, 1] = Dinv[:, 0]
        b[:, 2] = Dinv[:, 1]
        b[:, 0] = -(Dinv[:, 0] + Dinv[:, 1])
        return readonly(b)

    def check_points(self, points: ArrayLike) -> Array:
        """``points`` as a float ``(n, 3)`` array; :class:`~capsulekit.errors.MeshError` if its shape
        does not match the reference or it holds NaN or infinite values."""
        x = np.asarray(points, dtype=np.float64)
        if x.shape != (self.n_points, 3):
            raise MeshError(
                f"points must have shape ({self.n_points}, 3) to match the reference "
                f"configuration, got {x.shape}"
            )
        if not np.all(np.isfinite(x)):
            raise MeshError("points contain NaN or infinite coordinates")
        return x


def reference_configuration(mesh: SurfaceMesh) -> MembraneReference:
    """The stress-free reference data of every element of ``mesh`` (physics.md §2).

    Parameters
    ----------
    mesh
        Reference (stress-free) surface; its triangles are the elements.

    Returns
    -------
    MembraneReference
        Reference areas A⁰_e and inverse edge matrices D_e⁻¹ in a local orthonormal basis.

    Raises
    ------
    MeshError
        If a triangle is degenerate (zero reference area).

    Examples
    --------
    >>> import capsulekit as ck
    >>> ref = reference_configuration(ck.icosphere(2))
    >>> ref.inverse_edge_matrices.shape
    (320, 2, 2)
    """
    X = mesh.points[mesh.triangles]
    e1, e2 = X[:, 1] - X[:, 0], X[:, 2] - X[:, 0]
    normal = np.cross(e1, e2)
    twice_area = np.linalg.norm(normal, axis=1)
    L = np.linalg.norm(e1, axis=1)
    if len(twice_area) == 0:
        raise MeshError("the reference mesh has no triangles")
    if np.any(twice_area <= DEGENERATE_AREA_FRACTION * twice_area.mean()) or np.any(L == 0):
        bad = np.flatnonzero(twice_area <= DEGENERATE_AREA_FRACTION * twice_area.mean())
        raise MeshError(f"degenerate reference triangles (zero area): {bad[:10].tolist()}")
    g1 = e1 / L[:, None]
    # g2 = g3 × g1, so D = [[L, e2·g1], [0, e2·g2]] with e2·g2 = 2A/L > 0: invert in closed form.
    a, b = np.einsum("ij,ij->i", e2, g1), twice_area / L
    Dinv = np.zeros((len(L), 2, 2))
    Dinv[:, 0, 0] = 1.0 / L
    Dinv[:, 0, 1] = -a / (L * b)
    Dinv[:, 1, 1] = 1.0 / b
    return MembraneReference(
        triangles=readonly(mesh.triangles),
        areas=readonly(0.5 * twice_area),
        inverse_edge_matrices=readonly(Dinv),
        n_points=mesh.n_points,
    )


# ------------------------------------------------------------------------------------ kernels
def deformation_gradient(points: Array, triangles: IntArray, inverse_edge_matrices: Array) -> Array:
    """In-plane deformation gradient F_e = E_e D_e⁻¹ per element (physics.md §2).

    Parameters
    ----------
    points
        Current node positions, shape ``(n, 3)``.
    triangles
        Elements, shape ``(m, 3)``.
    inverse_edge_matrices
        D_e⁻¹, shape ``(m, 2, 2)``.

    Returns
    -------
    Array
        F, shape ``(m, 3, 2)``; column α is the current image of the reference basis vector g_α.
    """
    x0 = points.take(triangles[:, 0], axis=0)
    E1 = points.take(triangles[:, 1], axis=0) - x0
    E2 = points.take(triangles[:, 2], axis=0) - x0
    Dinv = inverse_edge_matrices
    F = np.empty((len(triangles), 3, 2))
    F[:, :, 0] = E1 * Dinv[:, 0, 0, None] + E2 * Dinv[:, 1, 0, None]
    F[:, :, 1] = E1 * Dinv[:, 0, 1, None] + E2 * Dinv[:, 1, 1, None]
    return F


def cauchy_green(F: Array) -> Array:
    """Right Cauchy–Green tensor C = FᵀF, shape ``(m, 2, 2)`` from F ``(m, 3, 2)``."""
    C = np.empty((len(F), 2, 2))
    C[:, 0, 0] = np.einsum("ij,ij->i", F[:, :, 0], F[:, :, 0])
    C[:, 1, 1] = np.einsum("ij,ij->i", F[:, :, 1], F[:, :, 1])
    C[:, 0, 1] = C[:, 1, 0] = np.einsum("ij,ij->i", F[:, :, 0], F[:, :, 1])
    return C


def invariants(C: Array) -> tuple[Array, Array]:
    """Invariants I1 = tr C − 2 and I2 = det C − 1 (Barthès-Biesel & Rallison 1981), each ``(m,)``."""
    I1 = C[:, 0, 0] + C[:, 1, 1] - 2.0
    I2 = C[:, 0, 0] * C[:, 1, 1] - C[:, 0, 1] ** 2 - 1.0
    return I1, I2


def principal_stretches(C: Array) -> tuple[Array, Array]:
    """Principal stretch ratios λ1 ≥ λ2 > 0, each ``(m,)``: square roots of the eigenvalues of C.

    Closed form for a symmetric 2 × 2 matrix: c1 = tr C/2 + √(((C11 − C22)/2)² + C12²) and
    c2 = det C / c1 (free of the cancellation of tr C/2 − √…).
    """
    half_trace = 0.5 * (C[:, 0, 0] + C[:, 1, 1])
    radius = np.hypot(0.5 * (C[:, 0, 0] - C[:, 1, 1]), C[:, 0, 1])
    c1 = half_trace + radius
    det = np.maximum(C[:, 0, 0] * C[:, 1, 1] - C[:, 0, 1] ** 2, 0.0)
    c2 = np.minimum(det / c1, c1)
    return np.sqrt(c1), np.sqrt(c2)


def principal_directions(F: Array, C: Array) -> Array:
    """Unit principal directions in the *current* configuration, shape ``(m, 2, 3)``.

    Row 0 is the direction of λ1, row 1 that of λ2: F v_α / |F v_α| with v_α the unit eigenvectors of
    C (reference local basis). The two rows are orthogonal and tangent to the deformed element.
    Where λ1 = λ2 (isotropic stretch) the directions are arbitrary in-plane: the image of g1 is used.
    """
    C11, C22, C12 = C[:, 0, 0], C[:, 1, 1], C[:, 0, 1]
    c1 = 0.5 * (C11 + C22) + np.hypot(0.5 * (C11 - C22), C12)
    # two candidate eigenvectors for c1; take the better-conditioned one
    va = np.stack([C12, c1 - C11], axis=1)
    vb = np.stack([c1 - C22, C12], axis=1)
    na, nb = np.einsum("ij,ij->i", va, va), np.einsum("ij,ij->i", vb, vb)
    v = np.where((na > nb)[:, None], va, vb)
    nv = np.sqrt(np.maximum(na, nb))
    isotropic = nv <= 1e-14 * (C11 + C22)
    v = np.where(isotropic[:, None], np.array([1.0, 0.0]), v / np.where(isotropic, 1.0, nv)[:, None])
    w = np.stack([-v[:, 1], v[:, 0]], axis=1)
    d = np.stack([np.einsum("mab,mb->ma", F, v), np.einsum("mab,mb->ma", F, w)], axis=1)
    return d / np.linalg.norm(d, axis=2, keepdims=True)
