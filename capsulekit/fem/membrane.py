"""Hyperelastic membrane on P1 triangles: energy, nodal forces, load, tensions, stiffness.

For a law w(I1, I2) per unit reference area (physics.md §2) the discrete elastic energy is

    E = Σ_e A⁰_e w(I1_e, I2_e),

and the nodal elastic forces are its exact negative gradient F_i = −∂E/∂x_i. With C = FᵀF,
∂I1/∂C = I and ∂I2/∂C = det C C⁻¹ = adj C, the first Piola–Kirchhoff stress is

    P = ∂w/∂F = F S,    S = 2 ∂w/∂C = 2 (w_1 I + w_2 det C C⁻¹)   (second Piola–Kirchhoff),

and, since F_e = Σ_k x_k ⊗ b_k (:mod:`capsulekit.fem.kinematics`), ∂E_e/∂x_k = A⁰_e P_e b_k. Virtual
work gives the load that the fluid exerts on the membrane (physics.md §2): q_i A_i = −F_i, with A_i
the lumped current nodal area. Principal tensions follow from the law (paper eqs. 11–13):
τ1 = (2λ1/λ2)(w_1 + λ2² w_2), τ2 = (2λ2/λ1)(w_1 + λ1² w_2).

Units: lengths of the caller; energy densities, tensions and forces per length in units of G_s (so
in units of G_s when G_s = 1); loads q in G_s / length.

Examples
--------
>>> import capsulekit as ck
>>> from capsulekit.fem.kinematics import reference_configuration
>>> ref = reference_configuration(ck.icosphere(2))
>>> q = membrane_load(ck.NeoHookean(), ref, 1.1 * ck.icosphere(2).points)
>>> q.shape
(162, 3)
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray

from capsulekit._typing import Array, IntArray
from capsulekit.fem.kinematics import (
    MembraneReference,
    cauchy_green,
    deformation_gradient,
    invariants,
    principal_directions,
    principal_stretches,
)
from capsulekit.laws.base import MembraneLaw


# ------------------------------------------------------------------------------------ kernels
def second_piola_kirchhoff(w1: Array, w2: Array, C: Array) -> Array:
    """S = 2 (w_1 I + w_2 det C C⁻¹), shape ``(m, 2, 2)``; det C C⁻¹ = adj C needs no inverse."""
    S = np.empty_like(C)
    S[:, 0, 0] = 2.0 * (w1 + w2 * C[:, 1, 1])
    S[:, 1, 1] = 2.0 * (w1 + w2 * C[:, 0, 0])
    S[:, 0, 1] = S[:, 1, 0] = -2.0 * w2 * C[:, 0, 1]
    return S


def element_gradients(F: Array, S: Array, inverse_edge_matrices: Array, areas: Array) -> Array:
    """∂E_e/∂x_k = A⁰_e (F S)_e b_k for the three nodes of each element, shape ``(m, 3, 3)``
    indexed ``[element, local node k, component]``; b_1, b_2 are the rows of D⁻¹ and
    b_0 = −(b_1 + b_2), so the three nodal gradients of an element sum to zero."""
    P0 = F[:, :, 0] * S[:, 0, 0, None] + F[:, :, 1] * S[:, 1, 0, None]
    P1 = F[:, :, 0] * S[:, 0, 1, None] + F[:, :, 1] * S[:, 1, 1, None]
    AD = inverse_edge_matrices * areas[:, None, None]
    g = np.empty((len(F), 3, 3))
    g[:, 1] = P0 * AD[:, 0, 0, None] + P1 * AD[:, 0, 1, None]
    g[:, 2] = P0 * AD[:, 1, 0, None] + P1 * AD[:, 1, 1, None]
    g[:, 0] = -(g[:, 1] + g[:, 2])
    return g


def scatter_to_nodes(values: Array, triangles: IntArray, n_points: int) -> Array:
    """Sum per-element nodal values ``(m, 3, 3)`` into nodal vectors ``(n, 3)``."""
    idx = triangles.ravel()
    out = np.empty((n_points, 3))
    for a in range(3):
        out[:, a] = np.bincount(idx, weights=values[:, :, a].ravel(), minlength=n_points)
    return out


def lumped_areas(points: Array, triangles: IntArray) -> Array:
    """Current lumped nodal areas A_i (a third of each adjacent triangle), shape ``(n,)``; the same
    as :attr:`SurfaceMesh.vertex_areas`."""
    x0 = points.take(triangles[:, 0], axis=0)
    u = points.take(triangles[:, 1], axis=0) - x0
    v = points.take(triangles[:, 2], axis=0) - x0
    c0 = u[:, 1] * v[:, 2] - u[:, 2] * v[:, 1]
    c1 = u[:, 2] * v[:, 0] - u[:, 0] * v[:, 2]
    c2 = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
    third = np.sqrt(c0**2 + c1**2 + c2**2) / 6.0
    areas = np.bincount(triangles.ravel(), weights=np.repeat(third, 3), minlength=len(points))
    return np.asarray(areas, dtype=np.float64)


def _kinematics(reference: MembraneReference, points: ArrayLike) -> tuple[Array, Array, Array, Array]:
    x = reference.check_points(points)
    F = deformation_gradient(x, reference.triangles, reference.inverse_edge_matrices)
    C = cauchy_green(F)
    I1, I2 = invariants(C)
    return F, C, I1, I2


# -------------------------------------------------------------------------------- public API
def membrane_energy(law: MembraneLaw, reference: MembraneReference, points: ArrayLike) -> float:
    """Elastic energy E = Σ_e A⁰_e w(I1_e, I2_e) (physics.md §2) [G_s · length²].

    Parameters
    ----------
    law
        Membrane law.
    reference
        Stress-free reference configuration.
    points
        Current node positions, shape ``(n, 3)``.
    """
    _, _, I1, I2 = _kinematics(reference, points)
    return float(np.dot(reference.areas, law.energy(I1, I2)))


def nodal_forces(law: MembraneLaw, reference: MembraneReference, points: ArrayLike) -> Array:
    """Elastic nodal forces F_i = −∂E/∂x_i, exact gradient of :func:`membrane_energy`.

    ∂E/∂x_k = Σ_e A⁰_e (F S)_e b_k with S = 2 (w_1 I + w_2 det C C⁻¹) (physics.md §2).

    Parameters
    ----------
    law
        Membrane law.
    reference
        Stress-free reference configuration.
    points
        Current node positions, shape ``(n, 3)``.

    Returns
    -------
    Array
        Forces, shape ``(n, 3)`` [G_s · length]. They sum to zero, and so do their moments.

    Raises
    ------
    MeshError
        If ``points`` does not have the reference's shape ``(n, 3)``.
    """
    F, C, I1, I2 = _kinematics(reference, points)
    w1, w2 = law.denergy(I1, I2)
    S = second_piola_kirchhoff(np.broadcast_to(w1, I1.shape), np.broadcast_to(w2, I1.shape), C)
    g = element_gradients(F, S, reference.inverse_edge_matrices, reference.areas)
    return -scatter_to_nodes(g, reference.triangles, reference.n_points)


def membrane_load(law: MembraneLaw, reference: MembraneReference, points: ArrayLike) -> Array:
    """Load the fluid exerts on the membrane, q_i = −F_i / A_i (physics.md §2, virtual work).

    For a sphere under isotropic tension τ, q·n = 2τ/r (Laplace's law, n outward).

    Parameters
    ----------
    law
        Membrane law.
    reference
        Stress-free reference configuration.
    points
        Current node positions, shape ``(n, 3)``.

    Returns
    -------
    Array
        Load per unit current area, shape ``(n, 3)`` [G_s / length].
    """
    x = reference.check_points(points)
    return -nodal_forces(law, reference, x) / lumped_areas(x, reference.triangles)[:, None]


@dataclass(frozen=True, eq=False)
class MembraneState:
    """Per-element stretches and tensions of a deformed membrane (physics.md §2).

    Parameters
    ----------
    stretches
        Principal stretch ratios (λ1, λ2) with λ1 ≥ λ2, shape ``(m, 2)``.
    tensions
        Principal Cauchy tensions (τ1, τ2), τ_α along λ_α, shape ``(m, 2)`` [G_s]
        (paper eqs. 11–12 for NH and SK).
    directions
        Unit principal directions in the current configuration, shape ``(m, 2, 3)``.
    energy_density
        w per unit reference area, shape ``(m,)`` [G_s].
    reference_areas
        A⁰_e, shape ``(m,)``.
    """

    stretches: Array
    tensions: Array
    directions: Array
    energy_density: Array
    reference_areas: Array

    @cached_property
    def isotropic_tension(self) -> Array:
        """(τ1 + τ2)/2, shape ``(m,)`` [G_s]."""
        return 0.5 * (self.tensions[:, 0] + self.tensions[:, 1])

    @cached_property
    def min_tension(self) -> Array:
        """min(τ1, τ2), shape ``(m,)`` [G_s]."""
        return self.tensions.min(axis=1)

    @cached_property
    def compressed(self) -> NDArray[np.bool_]:
        """Buckling map: True where min(τ1, τ2) < 0 (compression; without bending stiffness the
        wall folds there, paper §III C), shape ``(m,)`` bool. At rest the tensions are round-off:
        compare :attr:`min_tension` with a tolerance there."""
        return self.min_tension < 0.0

    @property
    def energy(self) -> float:
        """Total elastic energy Σ_e A⁰_e w_e [G_s · length²]."""
        return float(np.dot(self.reference_areas, self.energy_density))


def membrane_state(law: MembraneLaw, reference: MembraneReference, points: ArrayLike) -> MembraneState:
    """Stretches, principal directions, tensions and energy density of every element.

    Parameters
    ----------
    law
        Membrane law.
    reference
        Stress-free reference configuration.
    points
        Current node positions, shape ``(n, 3)``.

    Examples
    --------
    >>> import capsulekit as ck
    >>> from capsulekit.fem.kinematics import reference_configuration
    >>> ref = reference_configuration(ck.icosphere(1))
    >>> s = membrane_state(ck.NeoHookean(), ref, 0.9 * ck.icosphere(1).points)
    >>> bool(s.compressed.all())
    True
    """
    F, C, I1, I2 = _kinematics(reference, points)
    l1, l2 = principal_stretches(C)
    t1, t2 = law.tensions(l1, l2)
    shape = I1.shape
    return MembraneState(
        stretches=np.stack([l1, l2], axis=1),
        tensions=np.stack([np.broadcast_to(t1, shape), np.broadcast_to(t2, shape)], axis=1),
        directions=principal_directions(F, C),
        energy_density=np.broadcast_to(law.energy(I1, I2), shape).copy(),
        reference_areas=reference.areas,
    )


# ---------------------------------------------------------------------------------- stiffness
def _outer(A: Array, B: Array) -> Array:
    """Per-element dyadic product (A ⊗ B)_aαbβ = A_aα B_bβ, ``(m, 3, 2)`` × 2 -> ``(m, 3, 2, 3, 2)``."""
    return np.einsum("mab,mcd->mabcd", A, B)


def tangent_moduli(F: Array, C: Array, w: tuple[Array, ...]) -> Array:
    """∂P/∂F for P = ∂w/∂F, shape ``(m, 3, 2, 3, 2)`` indexed ``[e, a, α, b, β]``.

    With G1 = ∂I1/∂F = 2F and G2 = ∂I2/∂F = 2F adj C (adj C = tr C I − C in 2D), P = w_1 G1 + w_2 G2:

        ∂P/∂F = w_11 G1⊗G1 + w_12 (G1⊗G2 + G2⊗G1) + w_22 G2⊗G2 + 2 w_1 δ_ab δ_αβ
                + w_2 [2 δ_ab adj_βα + 4 F_aα F_bβ − 2 F_aβ F_bα − 2 δ_αβ (FFᵀ)_ab].

    ``w`` is (w_1, w_2, w_11, w_12, w_22), each ``(m,)``.
    """
    w1, w2, w11, w12, w22 = (np.broadcast_to(v, (len(F),)) for v in w)
    adj = np.empty_like(C)
    adj[:, 0, 0], adj[:, 1, 1] = C[:, 1, 1], C[:, 0, 0]
    adj[:, 0, 1] = adj[:, 1, 0] = -C[:, 0, 1]
    G1 = 2.0 * F
    G2 = 2.0 * np.einsum("mag,mgb->mab", F, adj)
    I3, I2d = np.eye(3), np.eye(2)
    FF = np.einsum("mab,mcb->mac", F, F)
    D = (
        w11[:, None, None, None, None] * _outer(G1, G1)
        + w12[:, None, None, None, None] * (_outer(G1, G2) + _outer(G2, G1))
        + w22[:, None, None, None, None] * _outer(G2, G2)
        + 2.0 * w1[:, None, None, None, None] * np.einsum("ab,gd->agbd", I3, I2d)[None]
    )
    geo = (
        2.0 * np.einsum("ab,mdg->magbd", I3, adj)
        + 4.0 * _outer(F, F)
        - 2.0 * np.einsum("mad,mbg->magbd", F, F)
        - 2.0 * np.einsum("gd,mab->magbd", I2d, FF)
    )
    return D + w2[:, None, None, None, None] * geo


def stiffness_matrix(law: MembraneLaw, reference: MembraneReference, points: ArrayLike) -> sp.csr_matrix:
    """Tangent stiffness K = ∂²E/∂x∂x = −∂F/∂x, a sparse symmetric ``(3n, 3n)`` matrix.

    Flat ordering (linear-solver boundary only): row ``3 i + a`` is component a of node i. Element
    blocks K_e[k a, l b] = A⁰_e Σ_αβ b_kα (∂P/∂F)_aαbβ b_lβ (:func:`tangent_moduli`), with the second
    derivatives from ``law.d2energy``. For implicit or semi-implicit time steps and Newton solves.
    """
    F, C, I1, I2 = _kinematics(reference, points)
    w1, w2 = law.denergy(I1, I2)
    w11, w12, w22 = law.d2energy(I1, I2)
    A4 = tangent_moduli(F, C, (w1, w2, w11, w12, w22))
    b = reference.shape_gradients
    Ke = np.einsum("m,mkg,magbd,mld->mkalb", reference.areas, b, A4, b, optimize=True)
    dof = 3 * reference.triangles[:, :, None] + np.arange(3)  # (m, 3 nodes, 3 comps)
    rows = np.broadcast_to(dof[:, :, :, None, None], Ke.shape).ravel()
    cols = np.broadcast_to(dof[:, None, None, :, :], Ke.shape).ravel()
    n3 = 3 * reference.n_points
    return sp.coo_matrix((Ke.ravel(), (rows, cols)), shape=(n3, n3)).tocsr()
