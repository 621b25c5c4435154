"""The double layer of an axisymmetric capsule: the 3D stresslet integrated around rings, with singularity
subtraction (the meridian counterpart of :mod:`capsulekit.bem.double_layer`).

For an axisymmetric velocity u = u_z e_z + u_r e_r on the capsule surface C and its outward normal n,

    K[u](x0) = (1/8π) ∫_C (u(y) − u⁰)·T(y − x0)·n(y) dS_y + c u⁰,    T_ikl(r) = −6 r_i r_k r_l / |r|⁵,

with u⁰ a constant vector and c = −1/2 at a node of C (u⁰ = u(x0)), c = 0 outside C (u⁰ = u at the node
nearest to x0, seen as a constant vector in the meridian plane of x0): the identity (1/8π) ∫_C T·n dS = −I,
−I/2, 0 inside, on, outside C (Pozrikidis 1992, eq. 2.3.19) makes the two forms equal and the integrand
bounded. With the field point x0 = (z0, σ0) in the plane φ = 0 and a ring point y(φ) = (z, σ cos φ, σ sin φ),
r = y − x0, X = z − z0, F = −6 (r·n)/|r|⁵ and r·n = n_r (σ − σ0 cos φ) + n_z X, the ring integrals (even in
φ, so 2 ∫_0^π) of the components along e_z and e_r(0) are

    Q_zz = σ ∫ F X²,  Q_zr = σ ∫ F X (σ − σ0 cos φ),  Q_rz = σ ∫ F X (σ cos φ − σ0),
    Q_rr = σ ∫ F (σ − σ0 cos φ)(σ cos φ − σ0)                                     (density u(y)),
    P_αz = Q_αz,  P_zr = σ ∫ F X (σ cos φ − σ0),  P_rr = σ ∫ F (σ cos φ − σ0)²     (constant u⁰),

so that K_α(x0) = (1/8π) ∫_Γ [Q_αβ u_β(x) − P_αβ u⁰_β] dl(x) + c u⁰_α. The φ integral is a Gauss–Legendre
rule in t with φ = δ sinh(t asinh(π/δ)), δ the distance from x0 to the ring point over σ0, which resolves the
peak of width δ about φ = 0 when the ring passes close to x0; the meridian integral is a panel rule of the
spline segments (:class:`capsulekit.axisym.meridian.MeridianBasis`; level ℓ splits each in 4^ℓ panels of Q
Gauss points, ℓ by the distance of an outside target, :func:`double_layer_matrix`) with the density from the
nodal splines. On a deformed 33-node meridian the capsule's own nodes get K to 3e-8 of a level-3 reference. A rigid translation gives −u/2 on C and 0 outside exactly (Q_αz = P_αz);
the tests measure K[n] = n/2 on a sphere and two exact drop solutions.
"""

from __future__ import annotations

import numpy as np

from capsulekit._typing import Array, IntArray
from capsulekit.axisym.meridian import Meridian
from capsulekit.axisym.quadrature import gauss_legendre

PHI_POINTS = 16
"""Gauss points of the sinh-graded φ rule on [0, π] (32 changes K by ≤ 1.3e-12 on the test shapes)."""


def ring_stresslet(x0: Array, x: Array, normals: Array) -> tuple[Array, Array]:
    """Q and P above for every target and source point: ``(T, S, 2, 2)`` each, [α, β] over (z, r).

    Parameters
    ----------
    x0
        Targets (z0, σ0), ``(T, 2)``.
    x
        Meridian points (z, σ), ``(S, 2)``.
    normals
        Outward unit normals (n_z, n_r) at ``x``, ``(S, 2)``.
    """
    z0, s0 = x0[:, 0][:, None, None], x0[:, 1][:, None, None]
    z, s = x[:, 0][None, :, None], x[:, 1][None, :, None]
    nz, nr = normals[:, 0][None, :, None], normals[:, 1][None, :, None]
    X = z - z0
    distance = np.sqrt(X**2 + (s - s0) ** 2)
    delta = np.where(s0 > 0, distance / np.where(s0 > 0, s0, 1.0), np.inf)
    tau, w = gauss_legendre(PHI_POINTS)
    graded = delta < 1.0
    d = np.where(graded, np.maximum(delta, 1e-12), 1.0)
    span = np.arcsinh(np.pi / d)
    phi = np.where(graded, d * np.sinh(tau * span), np.pi * tau)
    dphi = np.where(graded, d * np.cosh(tau * span) * span, np.pi) * w
    c = np.cos(phi)
    radial = s - s0 * c  # e_r(φ)·r
    plane = s * c - s0  # e_r(0)·r
    r2 = X**2 + s**2 + s0**2 - 2.0 * s * s0 * c
    F = -6.0 * (nr * radial + nz * X) / (r2 * r2 * np.sqrt(r2)) * (2.0 * s * dphi)

    def ring(f: Array) -> Array:
        return np.sum(F * f, axis=-1)

    Qzz, Qzr, Qrz, Qrr = ring(X * X), ring(X * radial), ring(X * plane), ring(radial * plane)
    Q = np.stack([np.stack([Qzz, Qzr], -1), np.stack([Qrz, Qrr], -1)], -2)
    P = np.stack([np.stack([Qzz, ring(X * plane)], -1), np.stack([Qrz, ring(plane * plane)], -1)], -2)
    return Q, P


def double_layer_matrix(meridian: Meridian, targets: Array | None = None) -> Array:
    """The matrix D ``(T, 2, n, 2)`` of K[u] (module docstring; 1/8π included) for nodal velocities ``(n, 2)``.

    ``targets`` None: the capsule's own nodes (c = −1/2, level-0 panels); else points ``(T, 2)`` outside the
    capsule, e.g. the tube's collocation points (c = 0), each integrated on the panel level its distance d
    to the capsule asks for: 0 for d ≥ L, 1 for d ≥ L/4, 2 closer (L: the longest segment; a lubrication
    film of 0.01 at 33 nodes is then integrated to 1e-9). The radial rows of a target on the axis are zero."""
    n = meridian.basis.n
    if targets is None:
        D = _matrix(meridian, meridian.nodes, np.arange(n), 0)
        D[np.arange(n), :, np.arange(n), :] -= 0.5 * np.eye(2)
        return D
    x0 = np.asarray(targets, dtype=float)
    samples = meridian.sample(8)
    gaps = np.linalg.norm(x0[:, None, :] - samples[None], axis=-1)
    nearest = np.argmin(np.linalg.norm(x0[:, None, :] - meridian.nodes[None], axis=-1), axis=1)
    length = meridian.arc_length * float(np.max(meridian.basis.steps)) / np.pi
    levels = 2 - np.digitize(gaps.min(axis=1), [length / 4.0, length])
    D = np.zeros((len(x0), 2, n, 2))
    for level in np.unique(levels):
        rows = np.flatnonzero(levels == level)
        D[rows] = _matrix(meridian, x0[rows], nearest[rows], int(level))
    return D


def _matrix(meridian: Meridian, x0: Array, nearest: IntArray, level: int) -> Array:
    """D without the −u⁰/2 of targets on the capsule, on the level-``level`` panels, ``(T, 2, n, 2)``."""
    basis = meridian.basis
    E0, E1, O0, O1 = basis.level_matrices(level)
    z, r = meridian.nodes[:, 0], meridian.nodes[:, 1]
    points = np.stack([E0 @ z, O0 @ r], axis=-1).reshape(-1, 2)
    tangent = np.stack([E1 @ z, O1 @ r], axis=-1).reshape(-1, 2)
    J = np.hypot(tangent[:, 0], tangent[:, 1])
    normals = np.stack([tangent[:, 1], -tangent[:, 0]], axis=1) / J[:, None]
    w = basis.level(level)[1].ravel() * J
    n = basis.n
    Q, P = ring_stresslet(x0, points, normals)
    Q, P = Q * w[None, :, None, None], P * w[None, :, None, None]
    Bz, Br = E0.reshape(-1, n), O0.reshape(-1, n)
    D = np.stack([np.einsum("tsa,sj->taj", Q[..., 0], Bz), np.einsum("tsa,sj->taj", Q[..., 1], Br)], axis=-1)
    D[np.arange(len(x0)), :, nearest, :] -= P.sum(axis=1)
    D /= 8.0 * np.pi
    D[x0[:, 1] == 0.0, 1] = 0.0
    return D
