"""Free-space Stokes kernels, NumPy reference backend.

Pure functions of arrays (no meshes, no quadrature): points ``(n, 3)``, vector fields ``(n, 3)``,
tensors ``(..., 3, 3)``. The Stokeslet (Oseen tensor) of Pozrikidis (1992), *Boundary Integral and
Singularity Methods for Linearized Viscous Flow*, eq. (2.2.8), without the ``1/8πμ`` prefactor
(physics.md §3):

    G_ij(r) = δ_ij / |r| + r_i r_j / |r|³,   r = x − y,

so that the velocity of a point force ``F`` at ``y`` is ``u(x) = G(x − y)·F / (8πμ)``.

**Coincident points.** ``G`` is singular at ``r = 0``. These functions return ``G = 0`` there
(``stokeslet``) and leave such terms out of sums (``stokeslet_sum``): by default exactly
``r == 0``, no tolerance; with ``exclusion_radius = δ > 0`` every pair with ``|r| ≤ δ``. This is
the value a quadrature sum needs when a target happens to sit on (or, for δ > 0, within rounding
of) a quadrature node of a regular rule; the singular integrals themselves are handled by the
quadrature (``capsulekit.bem.quadrature``), and the operators subtract the excluded terms with the
same δ, so that nothing depends on its value.

The Numba backend ``capsulekit.bem._numba`` has the same signatures and is tested against these.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from capsulekit._typing import Array

__all__ = ["stokeslet", "stokeslet_r", "stokeslet_sum", "stresslet_sum"]


def _inverse_distance(r: Array, exclusion_radius: float) -> Array:
    """1/|r| over the last axis of ``r``, 0 where ``|r| ≤ exclusion_radius`` (only r = 0 for 0)."""
    r2 = np.einsum("...i,...i->...", r, r)
    zero = r2 <= exclusion_radius**2
    return np.where(zero, 0.0, 1.0 / np.sqrt(np.where(zero, 1.0, r2)))


def stokeslet_r(r: ArrayLike, exclusion_radius: float = 0.0) -> Array:
    """Stokeslet as a function of the separation ``r = x − y``.

    Parameters
    ----------
    r
        Separations, shape ``(..., 3)`` [length].
    exclusion_radius
        ``δ``: ``G = 0`` where ``|r| ≤ δ`` (only ``r == 0`` for the default 0).

    Returns
    -------
    Array
        ``G(r)``, shape ``(..., 3, 3)`` [1/length]; zero where ``|r| ≤ δ``.

    Examples
    --------
    >>> float(stokeslet_r([2.0, 0.0, 0.0])[0, 0])  # 1/r + r_x²/r³ = 1/2 + 1/2
    1.0
    """
    r = np.asarray(r, dtype=float)
    inv = _inverse_distance(r, exclusion_radius)
    inv3 = inv**3
    G = r[..., :, None] * r[..., None, :] * inv3[..., None, None]
    G += inv[..., None, None] * np.eye(3)
    return G


def stokeslet(x: ArrayLike, y: ArrayLike, exclusion_radius: float = 0.0) -> Array:
    """Stokeslet between every target and every source point.

    Parameters
    ----------
    x
        Targets, shape ``(n, 3)``.
    y
        Sources, shape ``(m, 3)``.
    exclusion_radius
        ``δ``: ``G = 0`` for ``|x_i − y_j| ≤ δ`` (coincident points only for the default 0).

    Returns
    -------
    Array
        ``G(x_i − y_j)``, shape ``(n, m, 3, 3)``; zero for coincident points.

    Examples
    --------
    >>> import numpy as np
    >>> stokeslet(np.zeros((1, 3)), [[0.0, 0.0, 1.0], [0.0, 0.0, 0.0]]).shape
    (1, 2, 3, 3)
    """
    x = np.atleast_2d(np.asarray(x, dtype=float))
    y = np.atleast_2d(np.asarray(y, dtype=float))
    return stokeslet_r(x[:, None, :] - y[None, :, :], exclusion_radius)


def stokeslet_sum(
    targets: ArrayLike, sources: ArrayLike, forces: ArrayLike, exclusion_radius: float = 0.0
) -> Array:
    """Sum of point-force velocities ``u_i = Σ_j G(x_i − y_j)·f_j`` (no ``1/8πμ``).

    Terms with ``|x_i − y_j| ≤ exclusion_radius`` are left out (``x_i == y_j`` exactly for the
    default 0). The sum is evaluated in blocks of targets so that the memory stays bounded (about
    16 MB of temporaries).

    Parameters
    ----------
    targets
        ``x``, shape ``(n, 3)``.
    sources
        ``y``, shape ``(m, 3)``.
    forces
        Weighted forces ``f_j`` (quadrature weight times density), shape ``(m, 3)``.
    exclusion_radius
        ``δ`` [length].

    Returns
    -------
    Array
        Shape ``(n, 3)``.
    """
    x = np.atleast_2d(np.asarray(targets, dtype=float))
    y = np.atleast_2d(np.asarray(sources, dtype=float))
    f = np.atleast_2d(np.asarray(forces, dtype=float))
    out = np.empty((len(x), 3))
    block = max(1, 2**21 // max(1, len(y)))
    for lo in range(0, len(x), block):
        r = x[lo : lo + block, None, :] - y[None, :, :]
        inv = _inverse_distance(r, exclusion_radius)
        rf = np.einsum("nmi,mi->nm", r, f)
        out[lo : lo + block] = inv @ f + np.einsum("nm,nmi->ni", rf * inv**3, r)
    return out


def stresslet_sum(
    targets: ArrayLike,
    sources: ArrayLike,
    densities: ArrayLike,
    normals: ArrayLike,
    subtract: ArrayLike,
    exclusion_radius: float = 0.0,
) -> Array:
    """Sum of double-layer (stresslet) terms ``Σ_j (u_j − u⁰_i)·T(y_j − x_i)·N_j`` (no ``1/8π``).

    ``T_ikl(r) = −6 r_i r_k r_l / |r|⁵`` is the stress of the Stokeslet (Pozrikidis 1992, eq. 2.2.9),
    ``r = y − x`` points from the target to the source, so that the term of source ``j`` at target
    ``i`` is ``−6 ((u_j − u⁰_i)·r)(r·N_j) r / |r|⁵``. Terms with ``|r| ≤ exclusion_radius`` are left
    out, as in :func:`stokeslet_sum`.

    Parameters
    ----------
    targets
        ``x``, shape ``(n, 3)``.
    sources
        ``y``, shape ``(m, 3)``.
    densities
        ``u_j``, the double-layer density at the sources (a velocity), shape ``(m, 3)``.
    normals
        ``N_j``, the quadrature weight times the unit normal at the sources, shape ``(m, 3)``.
    subtract
        ``u⁰_i``, subtracted from every density at target ``i`` (singularity subtraction), ``(n, 3)``.
    exclusion_radius
        ``δ`` [length]. Returns the sums, ``(n, 3)``.
    """
    x = np.atleast_2d(np.asarray(targets, dtype=float))
    y = np.atleast_2d(np.asarray(sources, dtype=float))
    u = np.atleast_2d(np.asarray(densities, dtype=float))
    N = np.atleast_2d(np.asarray(normals, dtype=float))
    u0 = np.atleast_2d(np.asarray(subtract, dtype=float))
    out = np.empty((len(x), 3))
    block = max(1, 2**20 // max(1, len(y)))
    for lo in range(0, len(x), block):
        r = y[None, :, :] - x[lo : lo + block, None, :]
        inv = _inverse_distance(r, exclusion_radius)
        du = u[None, :, :] - u0[lo : lo + block, None, :]
        c = -6.0 * np.einsum("nmi,nmi->nm", du, r) * np.einsum("nmi,mi->nm", r, N) * inv**5
        out[lo : lo + block] = np.einsum("nm,nmi->ni", c, r)
    return out
