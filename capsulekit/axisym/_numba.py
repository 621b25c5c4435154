"""Numba backend of the axisymmetric Stokeslet, same signature as :func:`capsulekit.axisym.kernels.ring_stokeslet`.

Same closed forms as the NumPy reference (:mod:`capsulekit.axisym.kernels`), evaluated per pair in one
compiled loop, with two differences that the tests compare against the reference:

- K(m) and E(m) from the Cephes approximations in m1 = 1 − m (Moshier 1989, *Methods and Programs for
  Mathematical Functions*; the polynomials behind ``scipy.special.ellipkm1`` and ``ellipe``):
  K = P_K(m1) − ln(m1) Q_K(m1), E = P_E(m1) − ln(m1) m1 Q_E(m1), one logarithm for both;
- where the closed forms cancel (m < :data:`SERIES_M`: the ring far from the field point, or the field
  point on the axis), the combinations (K − E)/m, 2(K − E)/m − K and E/(1 − m) − 2(K − E)/m are taken
  from their power series in m, built from K = (π/2) Σ c_n mⁿ and E = (π/2) Σ c_n mⁿ/(1 − 2n) with
  c_n = [(2n − 1)!!/(2n)!!]², instead of the trapezoidal rule of the reference.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import ArrayLike

from capsulekit._typing import Array

SERIES_M = 0.05
_TERMS = 16

_PK = np.array([1.37982864606273237150E-4, 2.28025724005875567385E-3, 7.97404013220415179367E-3,
                9.85821379021226008714E-3, 6.87489687449949877925E-3, 6.18901033637687613229E-3,
                8.79078273952743772254E-3, 1.49380448916805252718E-2, 3.08851465246711995998E-2,
                9.65735902811690126535E-2, 1.38629436111989062502E0])[::-1].copy()
_QK = np.array([2.94078955048598507511E-5, 9.14184723865917226571E-4, 5.94058303753167793257E-3,
                1.54850516649762399335E-2, 2.39089602715924892727E-2, 3.01204715227604046988E-2,
                3.73774314173823228969E-2, 4.88280347570998239232E-2, 7.03124996963957469739E-2,
                1.24999999999870820058E-1, 4.99999999999999999821E-1])[::-1].copy()
_PE = np.array([1.53552577301013293365E-4, 2.50888492163602060990E-3, 8.68786816565889628429E-3,
                1.07350949056076193403E-2, 7.77395492516787092951E-3, 7.58395289413514708519E-3,
                1.15688436810574127319E-2, 2.18317996015557253103E-2, 5.68051945617860553470E-2,
                4.43147180560990850618E-1, 1.00000000000000000299E0])[::-1].copy()
_QE = np.array([3.27954898576485872656E-5, 1.00962792679356715133E-3, 6.50609489976927491433E-3,
                1.68862163993311317300E-2, 2.61769742454493659583E-2, 3.34833904888224918614E-2,
                4.27180926518931511717E-2, 5.85936634471101055642E-2, 9.37499997197644278445E-2,
                2.49999999999888314361E-1])[::-1].copy()
_ELLIPTIC = np.stack([_PK, _QK, _PE, np.append(_QE, 0.0)])
"""Coefficients in increasing powers of m1 (rows P_K, Q_K, P_E, Q_E)."""


def _series_coefficients() -> tuple[Array, Array, Array]:
    order = np.arange(_TERMS + 2)
    c = np.ones(len(order))
    for j in range(1, len(order)):
        c[j] = c[j - 1] * ((2 * j - 1) / (2 * j)) ** 2
    e = c / (1.0 - 2.0 * order)
    k = np.arange(_TERMS)
    kem = c[k + 1] * (2 * k + 2) / (2 * k + 1)
    p = 2.0 * kem - c[k]
    q = np.cumsum(e)[k] - 2.0 * kem
    half_pi = 0.5 * np.pi
    return half_pi * kem, half_pi * p, half_pi * q


_KEM, _P, _Q = _series_coefficients()


@numba.njit(cache=True, inline="always")
def _horner(coef: Array, m: float) -> float:
    acc = 0.0
    for i in range(len(coef) - 1, -1, -1):
        acc = acc * m + coef[i]
    return acc


@numba.njit(cache=True, error_model="numpy")
def _ring(X: float, s0: float, s: float, ell: Array, kem_c: Array, p_c: Array, q_c: Array) -> tuple[float, float, float, float]:
    a2 = X * X + (s + s0) * (s + s0)
    a = math.sqrt(a2)
    m1 = (X * X + (s - s0) * (s - s0)) / a2
    m = 4.0 * s * s0 / a2
    if m1 > 1e-300:
        lg = math.log(m1)
        K = _horner(ell[0], m1) - lg * _horner(ell[1], m1)
        E = _horner(ell[2], m1) - lg * m1 * _horner(ell[3], m1)
    else:
        K, E = math.inf, 1.0
    if m < SERIES_M:
        kem = _horner(kem_c, m)
        P = _horner(p_c, m)
        Q = _horner(q_c, m)
    else:
        kem = (K - E) / m
        P = 2.0 * kem - K
        Q = E / m1 - 2.0 * kem
    a3 = a * a2
    I30 = 4.0 * E / (a3 * m1)
    D31 = -8.0 * kem / a3
    I31 = 4.0 * Q / a3
    mzz = s * (4.0 * K / a + X * X * I30)
    mzr = s * X * ((s0 - s) * I30 + s0 * D31)
    mrz = s * X * ((s0 - s) * I30 - s * D31)
    mrr = s * (4.0 / a * P - X * X * I31)
    return mzz, mzr, mrz, mrr


@numba.njit(cache=True, error_model="numpy")
def _pairs(z0: Array, s0: Array, z: Array, s: Array, ell: Array, kem_c: Array, p_c: Array,
           q_c: Array) -> Array:
    out = np.empty((len(z0), 2, 2))
    for k in range(len(z0)):
        mzz, mzr, mrz, mrr = _ring(z0[k] - z[k], s0[k], s[k], ell, kem_c, p_c, q_c)
        out[k, 0, 0] = mzz
        out[k, 0, 1] = mzr
        out[k, 1, 0] = mrz
        out[k, 1, 1] = mrr
    return out


def ring_stokeslet(x0: ArrayLike, x: ArrayLike) -> Array:
    """Axisymmetric Stokeslet M ``(..., 2, 2)`` of rings through ``x`` at field points ``x0`` (both
    ``(..., 2)`` as (z, r), broadcast); see :func:`capsulekit.axisym.kernels.ring_stokeslet`."""
    x0, x = np.asarray(x0, dtype=float), np.asarray(x, dtype=float)
    z0, s0, z, s = np.broadcast_arrays(x0[..., 0], x0[..., 1], x[..., 0], x[..., 1])
    shape = z0.shape
    a, b, c, d = (np.ascontiguousarray(v).ravel() for v in (z0, s0, z, s))
    return _pairs(a, b, c, d, _ELLIPTIC, _KEM, _P, _Q).reshape(shape + (2, 2))


@numba.njit(cache=True, error_model="numpy")
def _outer(x0: Array, x: Array, ell: Array, kem_c: Array, p_c: Array, q_c: Array) -> Array:
    out = np.empty((x0.shape[0], 2, x.shape[0], 2))
    for t in range(x0.shape[0]):
        for k in range(x.shape[0]):
            mzz, mzr, mrz, mrr = _ring(x0[t, 0] - x[k, 0], x0[t, 1], x[k, 1], ell, kem_c, p_c, q_c)
            out[t, 0, k, 0] = mzz
            out[t, 0, k, 1] = mzr
            out[t, 1, k, 0] = mrz
            out[t, 1, k, 1] = mrr
    return out


@numba.njit(cache=True)
def polyline_distance(targets: Array, poly: Array) -> Array:
    """Distance ``(T, S)`` from each target ``(T, 2)`` to each polyline ``(S, k, 2)``."""
    T, S, k = targets.shape[0], poly.shape[0], poly.shape[1]
    out = np.empty((T, S))
    for t in range(T):
        x, y = targets[t, 0], targets[t, 1]
        for s in range(S):
            best = np.inf
            for j in range(k - 1):
                ax, ay = poly[s, j, 0], poly[s, j, 1]
                bx, by = poly[s, j + 1, 0] - ax, poly[s, j + 1, 1] - ay
                dx, dy = x - ax, y - ay
                den = bx * bx + by * by
                u = (dx * bx + dy * by) / den if den > 0 else 0.0
                u = min(max(u, 0.0), 1.0)
                ex, ey = dx - u * bx, dy - u * by
                best = min(best, ex * ex + ey * ey)
            out[t, s] = math.sqrt(best)
    return out


def ring_stokeslet_outer(x0: ArrayLike, x: ArrayLike) -> Array:
    """M ``(T, 2, K, 2)`` (indexed [t, α, k, β]) for every field point ``x0`` ``(T, 2)`` and ring ``x``
    ``(K, 2)``."""
    x0 = np.ascontiguousarray(x0, dtype=float).reshape(-1, 2)
    x = np.ascontiguousarray(x, dtype=float).reshape(-1, 2)
    return _outer(x0, x, _ELLIPTIC, _KEM, _P, _Q)
