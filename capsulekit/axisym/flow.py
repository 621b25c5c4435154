"""Node velocities of an axisymmetric capsule on the axis of a tube: membrane load → boundary integrals.

Nondimensional units (physics.md §1): lengths over ℓ = R, velocities over the mean velocity V, tensions
over G_s, so the viscosity is Ca. With λ = 1 (physics.md §3)

    u(x) = u∞(x) + (1/Ca) (−S_C[q](x) + S_B[φ](x)),   S_B[φ] = S_C[q] on B,   u∞ = 2 (1 − r²) e_z,

with q the membrane load (:func:`capsulekit.axisym.membrane.membrane_load`), S_C the capsule single
layer (:mod:`capsulekit.axisym.capsule_layer`) and φ the tube density (:class:`~capsulekit.axisym.wall.TubeWall`);
without a wall, u∞ is the same unbounded Poiseuille profile. In the capsule frame the centroid velocity
v_o e_z is subtracted (paper §III C), with v_o = (1/V) ∮ z (u·n) dS, exact for the spline capsule.

Volume: the discrete velocity is not exactly solenoidal, so with ``volume_correction`` a uniform normal
velocity c n is added at the nodes with c such that the exact volume flux of the spline capsule vanishes;
:meth:`AxisymmetricFlow.volume_flux_correction` reports c (it shrinks under refinement, see the tests).

Viscosity ratio λ ≠ 1: ((1 + λ)/2) u − (1 − λ) W[u] = u1, with u1 the λ = 1 velocity above and W the
capsule's double layer (:mod:`capsulekit.axisym.double_layer`), deflated of its volume mode, plus the tube's
answer to it, as in the 3D solver (:mod:`capsulekit.flow`, "Deflation"); here W is a dense 2n × 2n matrix
and the equation one direct solve.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import lu_solve

from capsulekit._typing import Array
from capsulekit.axisym.capsule_layer import capsule_panels, capsule_self_weights
from capsulekit.axisym.double_layer import double_layer_matrix
from capsulekit.axisym.membrane import membrane_load
from capsulekit.axisym.meridian import Meridian
from capsulekit.axisym.operators import flat, layer_weights
from capsulekit.axisym.wall import TubeWall
from capsulekit.laws.base import MembraneLaw


def poiseuille(x: Array) -> Array:
    """u∞ = 2 (1 − r²) e_z (R = 1, V = 1) at points ``(n, 2)``, as (u_z, u_r)."""
    u = np.zeros_like(np.asarray(x, dtype=float))
    u[:, 0] = 2.0 * (1.0 - x[:, 1] ** 2)
    return u


@dataclass(frozen=True, eq=False)
class AxisymmetricFlow:
    """The velocity callable of an axisymmetric capsule: ``flow(nodes) -> (n, 2)``.

    Parameters
    ----------
    law
        Membrane law (tensions over G_s: use G_s = 1).
    reference
        Stress-free meridian; its basis carries the material parameters of the nodes.
    capillary_number
        Ca = μV/G_s.
    wall
        The tube, or None for unbounded Poiseuille flow.
    comoving
        Subtract the centroid velocity along z (the capsule frame).
    volume_correction
        Add the uniform normal velocity that cancels the volume flux (module docstring).
    wrinkling
        Tension-field cut-off of compressive tensions (:mod:`capsulekit.axisym.membrane`).
    bending_modulus
        Helfrich k_b over G_s ℓ² (:mod:`capsulekit.axisym.membrane`); 0 for the bending-free model.
    spontaneous_curvature
        Its H₀ [1/ℓ]; 0: every sphere is free of bending load.
    viscosity_ratio
        λ, inner over outer viscosity (1: the paper's); module docstring, "Viscosity ratio".
    """

    law: MembraneLaw
    reference: Meridian
    capillary_number: float
    wall: TubeWall | None = None
    comoving: bool = True
    volume_correction: bool = True
    wrinkling: bool = True
    bending_modulus: float = 0.0
    spontaneous_curvature: float = 0.0
    viscosity_ratio: float = 1.0

    @property
    def viscosity(self) -> float:
        return self.capillary_number * self.law.shear_modulus

    def meridian(self, nodes: Array) -> Meridian:
        return self.reference.with_nodes(nodes)

    def load(self, nodes: Array) -> Array:
        """Membrane load q ``(n, 2)`` [G_s/ℓ]."""
        return membrane_load(self.law, self.reference, self.meridian(nodes), wrinkling=self.wrinkling,
                             bending_modulus=self.bending_modulus, spontaneous_curvature=self.spontaneous_curvature)

    def disturbance(self, nodes: Array, q: Array) -> Array:
        """u_d = (1/μ)(−S_C[q] + S_B[φ]) at the nodes, ``(n, 2)``."""
        m = self.meridian(nodes)
        u = -capsule_self_weights(m).apply(q)
        if self.wall is not None:
            rhs = layer_weights(self.wall.collocation, capsule_panels(m)).apply(q)
            u += self.wall.weights_at(m.nodes).apply(self.wall.density(rhs))
        u[[0, -1], 1] = 0.0
        return u / self.viscosity

    def mobility(self, nodes: Array) -> Array:
        """G ``(2n, 2n)`` with u_d = G q (flat, rows 2i + α), at fixed shape."""
        m = self.meridian(nodes)
        G = -flat(capsule_self_weights(m).matrix())
        if self.wall is not None:
            Sbc = flat(layer_weights(self.wall.collocation, capsule_panels(m)).matrix())
            Scb = flat(self.wall.weights_at(m.nodes).matrix())
            G += Scb @ lu_solve(self.wall.factor, Sbc)
        return G / self.viscosity

    def lab_velocity(self, nodes: Array) -> Array:
        """u = u∞ + u_d at the nodes, laboratory frame, ``(n, 2)``."""
        nodes = np.asarray(nodes, dtype=float)
        u = poiseuille(nodes) + self.disturbance(nodes, self.load(nodes))
        return u if self.viscosity_ratio == 1.0 else self.second_kind_solve(nodes, u)

    def double_layer_operator(self, nodes: Array) -> Array:
        """W ``(2n, 2n)`` (flat, rows 2i + α): W u = K_C[u] − (1/2) n ∮u·n dS/A + S_B[φ_u] with
        S_B[φ_u] = −K_C[u] on B (the double layer deflated of its volume mode, and the tube's answer)."""
        m = self.meridian(nodes)
        W = flat(double_layer_matrix(m)) - 0.5 * np.outer(m.normals.ravel(), m.volume_flux_weights.ravel()) / m.area
        if self.wall is not None:
            Dbc = flat(double_layer_matrix(m, self.wall.collocation))
            W -= flat(self.wall.weights_at(m.nodes).matrix()) @ lu_solve(self.wall.factor, Dbc)
        return W

    def second_kind_solve(self, nodes: Array, u1: Array) -> Array:
        """u ``(n, 2)`` of ((1 + λ)/2) u − (1 − λ) W u = u1, u1 the λ = 1 velocity (a dense solve of 2n)."""
        lam = self.viscosity_ratio
        A = 0.5 * (1.0 + lam) * np.eye(u1.size) - (1.0 - lam) * self.double_layer_operator(nodes)
        u = np.linalg.solve(A, np.asarray(u1, dtype=float).ravel()).reshape(u1.shape)
        u[[0, -1], 1] = 0.0
        return u

    def volume_flux_correction(self, m: Meridian, u: Array) -> float:
        """c such that u + c n has zero volume flux (n: nodal normals)."""
        return -m.volume_flux(u) / m.volume_flux(m.normals)

    def to_frame(self, nodes: Array, u: Array) -> Array:
        """Volume-corrected velocity in the integration frame (linear in u at fixed shape)."""
        m = self.meridian(nodes)
        u = np.array(u, dtype=float)
        if self.volume_correction:
            u += self.volume_flux_correction(m, u) * m.normals
        if self.comoving:
            u[:, 0] -= m.centroid_velocity(u)
        u[[0, -1], 1] = 0.0
        return u

    def __call__(self, nodes: Array) -> Array:
        """Node velocities in the integration frame, ``(n, 2)``."""
        nodes = np.array(nodes, dtype=float)
        nodes[[0, -1], 1] = 0.0
        return self.to_frame(nodes, self.lab_velocity(nodes))

    def pressure_drop(self, nodes: Array) -> float:
        """Additional pressure drop ΔP ℓ/(μV) by the reciprocal theorem, Q ΔP = ∫_C u∞·q dS (Q = π)."""
        m = self.meridian(nodes)
        q = self.load(nodes)
        x, w = m.panel_points(0)
        E0 = m.basis.level_matrices(0)[0]
        qz = E0 @ q[:, 0]
        integral = 2.0 * np.pi * float(np.sum(w * x[..., 1] * 2.0 * (1.0 - x[..., 1] ** 2) * qz))
        return integral / np.pi / self.capillary_number
