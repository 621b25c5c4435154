"""Axisymmetric free-space Stokeslet: the 3D Stokeslet integrated around a ring (Pozrikidis 1992, §2.4).

Points of the meridian plane are ``(..., 2)`` arrays ``(z, r)``: axial coordinate first, distance from
the axis second. A ring of radius σ at axial position z carrying the force density f = f_z e_z + f_r e_r
(per unit area of the surface of revolution) induces at the field point x0 = (z0, σ0)

    u_α(x0) = (1/8πμ) ∫ M_αβ(x0, x) f_β(x) dl(x),    M_αβ = σ ∫_0^{2π} e_α(0)·G(x0 − y(φ))·e_β(φ) dφ,

where G_ij = δ_ij/ρ + x̂_i x̂_j/ρ³ is the 3D Stokeslet (physics.md §3), dl the meridian arc length and
α, β ∈ {z, r} (Pozrikidis 1992, eqs. 2.4.7–2.4.9; his I_nm are our integrals below). With X = z0 − z,
a² = X² + (σ + σ0)², the elliptic parameter m = k² = 4σσ0/a², its complement m1 = 1 − m =
(X² + (σ − σ0)²)/a² and K = K(m), E = E(m) (``scipy.special.ellipkm1(m1)``, ``ellipe(m)``):

    I10 = 4K/a,  I30 = 4E/(a³ m1),  I31 − I30 = −8(K − E)/(a³ m),  I11 = (4/a)[2(K − E)/m − K],

    M_zz = σ (I10 + X² I30)
    M_zr = σ X [(σ0 − σ) I30 + σ0 (I31 − I30)]
    M_rz = σ X [(σ0 − σ) I30 − σ (I31 − I30)]
    M_rr = σ (I11 − X² I31),

with I_nm = ∫_0^{2π} cos^m φ / ρ^n dφ. The form of M_rr uses the identity (A² − B²) I30 = ∫ρ dφ for
ρ² = A − B cos φ, which removes the cancellation of the textbook form σ[I11 + (σ² + σ0²) I31 −
σσ0(I30 + I32)] near the singular point. Where the ring is far from the field point compared with its
radius (m < :data:`SMALL_M`, in particular on the axis σ0 = 0 where m = 0), the closed forms lose digits
to cancellation in 1/m; there the φ integral is taken by the trapezoidal rule on the periodic, analytic
integrand, whose error decays as e^{−N acosh(2/m − 1)} (below 1e-30 with N = 24 at m < 0.1).

Singularity: as x → x0, K ≈ −½ ln m1 + ln 4, so M = C K + D with C smooth and D bounded, and
M ≈ −2 δ_αβ ln|x − x0| (:func:`ring_log_coefficient` gives C).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from scipy.special import ellipe, ellipkm1

from capsulekit._typing import Array

SMALL_M = 0.1
"""Below this elliptic parameter the ring integral is taken by the periodic trapezoidal rule."""

_N_PHI = 24
_PHI = np.linspace(0.0, np.pi, _N_PHI // 2 + 1)
_W_PHI = np.full(_PHI.shape, 2.0 * np.pi / _N_PHI)
_W_PHI[[0, -1]] *= 0.5
_W_PHI *= 2.0  # the integrand is even in φ: ∫_0^{2π} = 2 ∫_0^π


def _split(x0: ArrayLike, x: ArrayLike) -> tuple[Array, Array, Array, Array]:
    x0, x = np.asarray(x0, dtype=float), np.asarray(x, dtype=float)
    z0, s0, z, s = np.broadcast_arrays(x0[..., 0], x0[..., 1], x[..., 0], x[..., 1])
    return z0, s0, z, s


def _closed_form(X: Array, s0: Array, s: Array) -> Array:
    """M from K and E (m ≥ SMALL_M), shape ``(k, 2, 2)``."""
    a2 = X**2 + (s + s0) ** 2
    a = np.sqrt(a2)
    m1 = (X**2 + (s - s0) ** 2) / a2
    m = 4.0 * s * s0 / a2
    K, E = ellipkm1(m1), ellipe(m)
    KE = K - E
    I30 = 4.0 * E / (a * a2 * m1)
    D31 = -8.0 * KE / (a * a2 * m)  # I31 − I30
    out = np.empty(X.shape + (2, 2))
    out[..., 0, 0] = s * (4.0 * K / a + X**2 * I30)
    out[..., 0, 1] = s * X * ((s0 - s) * I30 + s0 * D31)
    out[..., 1, 0] = s * X * ((s0 - s) * I30 - s * D31)
    out[..., 1, 1] = s * (4.0 / a * (2.0 * KE / m - K) - X**2 * (I30 + D31))
    return out


def _trapezoid(X: Array, s0: Array, s: Array) -> Array:
    """M by the trapezoidal rule in φ (m < SMALL_M), shape ``(k, 2, 2)``."""
    c = np.cos(_PHI)
    X, s0, s = X[:, None], s0[:, None], s[:, None]
    rho2 = X**2 + s**2 + s0**2 - 2.0 * s * s0 * c
    inv = 1.0 / np.sqrt(rho2)
    inv3 = inv / rho2
    dx = s0 - s * c  # e_r(0)·(x0 − y)
    dr = s0 * c - s  # e_r(φ)·(x0 − y)
    out = np.empty(X.shape[:1] + (2, 2))
    out[:, 0, 0] = (s * (inv + X**2 * inv3)) @ _W_PHI
    out[:, 0, 1] = (s * X * dr * inv3) @ _W_PHI
    out[:, 1, 0] = (s * X * dx * inv3) @ _W_PHI
    out[:, 1, 1] = (s * (c * inv + dx * dr * inv3)) @ _W_PHI
    return out


def ring_stokeslet(x0: ArrayLike, x: ArrayLike) -> Array:
    """Axisymmetric Stokeslet M_αβ(x0, x) of a ring through x acting at x0 (Pozrikidis 1992, §2.4).

    Parameters
    ----------
    x0
        Field points ``(..., 2)`` as (z0, σ0), σ0 ≥ 0.
    x
        Ring (source) points ``(..., 2)`` as (z, σ), σ ≥ 0; broadcast against ``x0``.

    Returns
    -------
    Array
        M, shape ``(..., 2, 2)``, indexed ``[..., α, β]`` with 0 = z, 1 = r, such that
        u_α(x0) = (1/8πμ) ∫ M_αβ(x0, x) f_β(x) dl(x) [length⁻¹ · length = dimensionless per unit
        length of meridian: M has the dimension of the 3D Stokeslet times a length]. Infinite or NaN
        at x = x0 (logarithmic singularity).

    Examples
    --------
    >>> M = ring_stokeslet([0.0, 0.0], [0.0, 1.0])  # unit ring seen from its centre
    >>> bool(np.allclose(M, [[2 * np.pi, 0.0], [0.0, 0.0]]))
    True
    """
    z0, s0, z, s = _split(x0, x)
    shape = z0.shape
    X, s0, s = (z0 - z).ravel(), s0.ravel(), s.ravel()
    a2 = X**2 + (s + s0) ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        m = np.where(a2 > 0, 4.0 * s * s0 / np.where(a2 > 0, a2, 1.0), 0.0)
    out = np.empty(X.shape + (2, 2))
    small = m < SMALL_M
    if np.any(small):
        out[small] = _trapezoid(X[small], s0[small], s[small])
    big = ~small
    if np.any(big):
        with np.errstate(divide="ignore", invalid="ignore"):
            out[big] = _closed_form(X[big], s0[big], s[big])
    return out.reshape(shape + (2, 2))


def ring_log_coefficient(x0: ArrayLike, x: ArrayLike) -> Array:
    """C_αβ(x0, x), the coefficient of K(m) in M = C K(m) + D (D bounded as x → x0).

    C_zz = 4σ/a,  C_zr = −2X/a,  C_rz = 2σX/(σ0 a),  C_rr = 2a/σ0 − 4σ/a + 2X²/(σ0 a): smooth where
    σ0 > 0, and 2 δ_αβ at x = x0 (so M ≈ −2 δ_αβ ln|x − x0|). Zero for field points on the axis,
    where M has no singularity.

    Parameters
    ----------
    x0, x
        Field and ring points ``(..., 2)`` as (z, σ), broadcast together.

    Returns
    -------
    Array
        C, shape ``(..., 2, 2)``.
    """
    z0, s0, z, s = _split(x0, x)
    X = z0 - z
    a = np.sqrt(X**2 + (s + s0) ** 2)
    on_axis = s0 <= 0.0
    inv0 = 1.0 / np.where(on_axis, 1.0, s0)
    out = np.empty(X.shape + (2, 2))
    out[..., 0, 0] = 4.0 * s / a
    out[..., 0, 1] = -2.0 * X / a
    out[..., 1, 0] = 2.0 * s * X * inv0 / a
    out[..., 1, 1] = 2.0 * a * inv0 - 4.0 * s / a + 2.0 * X**2 * inv0 / a
    out[on_axis] = 0.0
    return out


def elliptic_k(x0: ArrayLike, x: ArrayLike) -> Array:
    """K(m) of the pair, m = 4σσ0/(X² + (σ + σ0)²), shape of the broadcast points (∞ at x = x0)."""
    z0, s0, z, s = _split(x0, x)
    a2 = (z0 - z) ** 2 + (s + s0) ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        m1 = np.where(a2 > 0, ((z0 - z) ** 2 + (s - s0) ** 2) / np.where(a2 > 0, a2, 1.0), 1.0)
        return np.asarray(ellipkm1(m1), dtype=float)


def ring_stokeslet_outer(x0: ArrayLike, x: ArrayLike) -> Array:
    """M ``(T, 2, K, 2)`` (indexed [t, α, k, β]) for every field point ``x0`` ``(T, 2)`` and ring ``x``
    ``(K, 2)``."""
    x0, x = np.asarray(x0, dtype=float).reshape(-1, 2), np.asarray(x, dtype=float).reshape(-1, 2)
    return ring_stokeslet(x0[:, None, :], x[None, :, :]).transpose(0, 2, 1, 3)
