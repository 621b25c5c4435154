"""Rigid sphere on the tube axis: the Ca → 0 limit of a capsule, by a direct mobility solve.

A rigid, force-free sphere moving at U e_z in the Poiseuille flow u∞ = 2V(1 − r²/R²) has, on its
surface C, u∞ + u_d = U e_z with u_d = (1/μ)(−S_C[q] + S_B[φ(q)]) (physics.md §3; q: the traction
jump, φ: the tube density of :class:`~capsulekit.axisym.wall.TubeWall`), and ∫_C q_z dS = 0. The
single layer of the closed surface C has the normal as null vector (a uniform pressure moves nothing),
so ∫_C q·n dS = 0 is added; the 2n + 2 equations in the 2n + 1 unknowns (q at the nodes, U) are solved
by least squares (their residual is round-off). Reference: the reflection formula of Haberman & Sayre
(1958), :func:`capsulekit.verification.limits.haberman_sayre`, accurate to about 1 % up to a/R ≈ 0.5.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import lu_solve

from capsulekit._typing import Array
from capsulekit.axisym.capsule_layer import capsule_panels, capsule_self_weights
from capsulekit.axisym.flow import poiseuille
from capsulekit.axisym.meridian import Meridian, MeridianBasis, sphere_nodes, uniform_theta
from capsulekit.axisym.operators import flat, layer_weights
from capsulekit.axisym.wall import TubeWall


def surface_integrals(meridian: Meridian) -> tuple[Array, Array]:
    """Rows ``(2n,)`` (flat, 2j + β) with row @ q.ravel() = ∫_C q_z dS and ∫_C q·n dS for nodal q."""
    b = meridian.basis
    x, w = meridian.panel_points(0)
    E0, E1, O0, O1 = b.level_matrices(0)
    dz, dr = E1 @ meridian.nodes[:, 0], O1 @ meridian.nodes[:, 1]
    J = np.hypot(dz, dr)
    dA = 2.0 * np.pi * w * x[..., 1]
    force, flux = np.zeros(2 * b.n), np.zeros(2 * b.n)
    force[0::2] = np.einsum("sp,spj->j", dA, E0)
    flux[0::2] = np.einsum("sp,spj->j", dA * dr / J, E0)
    flux[1::2] = np.einsum("sp,spj->j", dA * -dz / J, O0)
    return force, flux


def rigid_sphere_velocity(size_ratio: float, *, nodes: int = 33, wall: TubeWall | None = None) -> float:
    """v_o/V of a rigid, force-free sphere of radius a = ``size_ratio`` · R on the axis of the tube.

    Parameters
    ----------
    size_ratio
        a/R.
    nodes
        Meridian nodes.
    wall
        Tube (default :class:`TubeWall`).

    Examples
    --------
    >>> round(rigid_sphere_velocity(0.5), 3)
    1.68
    """
    tube = wall or TubeWall()
    basis = MeridianBasis(uniform_theta(nodes))
    m = Meridian(basis, sphere_nodes(basis.theta, size_ratio))
    n = basis.n
    G = -flat(capsule_self_weights(m).matrix())
    Sbc = flat(layer_weights(tube.collocation, capsule_panels(m)).matrix())
    Scb = flat(tube.weights_at(m.nodes).matrix())
    G += Scb @ lu_solve(tube.factor, Sbc)
    A = np.zeros((2 * n + 2, 2 * n + 1))
    rhs = np.zeros(2 * n + 2)
    A[: 2 * n, : 2 * n] = G
    A[0 : 2 * n : 2, 2 * n] = -1.0
    rhs[: 2 * n] = -poiseuille(m.nodes).ravel()
    A[2 * n, : 2 * n], A[2 * n + 1, : 2 * n] = surface_integrals(m)
    keep = np.ones(2 * n + 1, dtype=bool)
    keep[[1, 2 * n - 1]] = False  # radial components at the poles: identically zero
    rows = np.ones(2 * n + 2, dtype=bool)
    rows[[1, 2 * n - 1]] = False
    solution = np.linalg.lstsq(A[rows][:, keep], rhs[rows], rcond=None)[0]
    return float(solution[-1])
