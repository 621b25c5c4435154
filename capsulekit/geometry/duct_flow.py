"""Pressure-driven flow in a rectangular duct: a series solution converged uniformly, corners included.

The kernels are pure functions of arrays in *raw* units: u solves

    ∇²u = −1 in |x| < a, |y| < b,   u = 0 on |x| = a and |y| = b,

i.e. u is the axial velocity for a pressure gradient −dp/dz = μ. A channel rescales u to its mean
velocity V with the exact flux :func:`duct_flux` (physics.md §3).

**Series.** With the Poiseuille profile in the thinner direction (a ≤ b; the caller's axes are
swapped otherwise) and α_k = (2k + 1)π/(2a) (e.g. White, *Viscous Fluid Flow*, ch. 3):

    u = (a² − x²)/2 − Σ_{k≥0} (2 (−1)^k / (a α_k³)) cos(α_k x) cosh(α_k y)/cosh(α_k b).

With d_c = a − |x|, d_h = b − |y| (distances to the walls) and (−1)^k cos(α_k x) = sin(α_k d_c), the
cosh ratio splits into the image of the nearest short wall and a remainder:

    cosh(α y)/cosh(α b) = e^{−α d_h} + ρ(α),   ρ = (e^{−α(b+|y|)} − e^{−α(3b−|y|)}) / (1 + e^{−2αb}),

so that u = d_c (2a − d_c)/2 − N − R with

    N = Σ_k (2/(a α_k³)) sin(α_k d_c) e^{−α_k d_h} = (16 a²/π³) Im χ₃(q),   q = e^{−π (d_h − i d_c)/(2a)},
    R = Σ_k (2/(a α_k³)) sin(α_k d_c) ρ(α_k).

N, the slowly convergent part (terms ∝ k⁻³ on the wall y = ±b), is summed in closed form with
Legendre's chi function χ₃(q) = Σ_{k≥0} q^{2k+1}/(2k+1)³ = Li₃(q) − Li₃(q²)/8 (:func:`legendre_chi3`).
R converges like e^{−α_k b} uniformly over the section, since 0 ≤ ρ(α) ≤ e^{−α b}.

**A-priori error bounds** (:func:`duct_error_bound`; each term count is fixed):

- R truncated after K_R = 10 terms: |tail| ≤ (2/a) α_K^{−3} e^{−α_K b} / (1 − e^{−πb/a}), K = K_R;
  with b ≥ a this is ≤ 3 × 10⁻¹⁹ a².
- χ₃ by its power series when t = π d_h/(2a) ≥ 1 (|q| = e^{−t} ≤ e^{−1}), K_q = 16 terms:
  |tail| ≤ |q|^{2K_q+1} / ((2K_q + 1)³ (1 − |q|²)).
- χ₃ otherwise from the logarithmic series of Li₃ (m = μ and 2μ, μ = ln q, |m| ≤ 2√(1 + π²/4) <
  2π), Li₃(e^m) = (m²/2)(3/2 − ln(−m)) + Σ_{k≠2} ζ(3 − k) m^k/k!, truncated after k = K_L = 50:
  since |ζ(3 − k)|/k! ≤ 2ζ(2)(2π)²/((2π)^k (k−2)(k−1)k) for k ≥ 4,
  |tail| ≤ 2ζ(2)(2π)² r^{K_L+1} / ((K_L − 1) K_L (K_L + 1)(1 − r)),  r = |m|/(2π).

Together the truncation error is below 5 × 10⁻¹⁶ a² for every point of the section, walls and
corners included, at a fixed cost per point; rounding adds a few 10⁻¹⁵ a² (the logarithmic series
has terms up to ≈ 6). As the mean velocity is at least 0.14 a², that is ~10⁻¹⁴ V.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import bernoulli, zeta

from capsulekit._typing import Array

ComplexArray = NDArray[np.complex128]

N_REMAINDER = 10  # K_R, terms of R
N_POWER = 16  # K_q, terms of the power series of χ₃ (|q| ≤ 1/e)
N_LOG = 50  # K_L, last power of the logarithmic series of Li₃
_T_SWITCH = 1.0  # power series of χ₃ where π d_h / (2a) ≥ this
_BLOCK = 2**21  # largest (points × terms) block of the reference series


def _li3_log_coefficients(n: int) -> Array:
    """c_k = ζ(3 − k)/k!, k = 0..n, with c_2 = 0 (its place is taken by the logarithmic term)."""
    B = bernoulli(n)  # B_0..B_n
    c = np.zeros(n + 1)
    c[0], c[1] = zeta(3.0), zeta(2.0)
    c[3] = -0.5 / 6.0  # ζ(0)/3!
    fact = 6.0
    for k in range(4, n + 1):
        fact *= k
        c[k] = -B[k - 2] / (k - 2) / fact  # ζ(−(k−3)) = −B_{k−2}/(k−2)
    return c


_LI3_COEF = _li3_log_coefficients(N_LOG)


def _li3_exp(m: ComplexArray) -> ComplexArray:
    """Li₃(e^m) for |m| < 2π, Re m ≤ 0, by the logarithmic series (module docstring)."""
    p = np.full_like(m, _LI3_COEF[-1])
    for c in _LI3_COEF[-2::-1]:
        p = p * m + c
    with np.errstate(divide="ignore", invalid="ignore"):
        log_term = np.where(m == 0, 0.0, 0.5 * m**2 * (1.5 - np.log(-m)))
    return p + log_term


def legendre_chi3(mu: ArrayLike) -> ComplexArray:
    """Legendre's chi function χ₃(e^μ) = Σ_{k≥0} e^{(2k+1)μ}/(2k+1)³ (Lewin, *Polylogarithms and
    Associated Functions*, 1981).

    Parameters
    ----------
    mu
        ln q, with Re μ ≤ 0 (|q| ≤ 1) and 0 ≤ Im μ ≤ π/2.

    Returns
    -------
    ComplexArray
        χ₃(q), shape of ``mu``; power series for Re μ ≤ −1, else χ₃ = Li₃(q) − Li₃(q²)/8 by the
        logarithmic series of Li₃. Error bounds in the module docstring.
    """
    mu = np.asarray(mu, dtype=complex)
    out = np.empty_like(mu)
    power = mu.real <= -_T_SWITCH
    q = np.exp(mu[power])
    q2 = q * q
    s = np.full_like(q, 1.0 / (2 * N_POWER - 1) ** 3)
    for k in range(N_POWER - 2, -1, -1):
        s = s * q2 + 1.0 / (2 * k + 1) ** 3
    out[power] = q * s
    m = mu[~power]
    out[~power] = _li3_exp(m) - 0.125 * _li3_exp(m + m)
    return out


def duct_flux(a: float, b: float) -> float:
    """Flux Q = ∫∫ u dx dy of the raw duct flow (∇²u = −1, half-sides a along x and b along y).

    Q = (4 a³ b / 3) [1 − (192 a / (π⁵ b)) Σ_{n odd} tanh(nπb / (2a)) / n⁵], evaluated with the thin
    half-side as ``a`` (Q is symmetric) and Σ_{n odd} n⁻⁵ = (31/32) ζ(5), so that only the
    exponentially small terms 1 − tanh(nπb/2a) = 2q/(1 + q), q = e^{−nπb/a}, are summed (n ≤ 41:
    e^{−41π} ≈ 10⁻⁵⁶). The mean raw velocity is Q / (4ab).
    """
    a, b = min(a, b), max(a, b)
    n = np.arange(1, 42, 2, dtype=float)
    q = np.exp(-n * np.pi * b / a)
    s = 31.0 / 32.0 * float(zeta(5.0)) - float(np.sum(2.0 * q / (1.0 + q) / n**5))
    return 4.0 * a**3 * b / 3.0 * (1.0 - 192.0 * a / (np.pi**5 * b) * s)


def duct_error_bound(a: float, b: float) -> float:
    """A-priori bound on the truncation error of :func:`duct_velocity`, raw units (module docstring)."""
    a, b = min(a, b), max(a, b)
    alpha = (2 * N_REMAINDER + 1) * np.pi / (2 * a)
    remainder = 2 / a * alpha**-3 * np.exp(-alpha * b) / -np.expm1(-np.pi * b / a)
    qmax = np.exp(-_T_SWITCH)
    power = qmax ** (2 * N_POWER + 1) / ((2 * N_POWER + 1) ** 3 * (1 - qmax**2))
    K = N_LOG
    log_tail = [
        2 * zeta(2.0) * (2 * np.pi) ** 2 * r ** (K + 1) / ((K - 1) * K * (K + 1) * (1 - r))
        for r in (np.hypot(_T_SWITCH, np.pi / 2) / (2 * np.pi) * s for s in (1.0, 2.0))
    ]
    chi = max(power, log_tail[0] + log_tail[1] / 8)
    return float(remainder + 16 * a**2 / np.pi**3 * chi)


def duct_velocity(x: ArrayLike, y: ArrayLike, a: float, b: float) -> Array:
    """Raw duct velocity u(x, y) (∇²u = −1, u = 0 on the walls), error ≤ :func:`duct_error_bound`.

    Parameters
    ----------
    x, y
        Coordinates (same shape), x along the half-side ``a`` and y along ``b``. Points outside the
        section are projected onto it (u = 0 beyond the walls).
    a, b
        Half-sides (length units), in either order of size.

    Returns
    -------
    Array
        u, shape of ``x``.
    """
    if a > b:
        return duct_velocity(y, x, b, a)
    shape = np.shape(x)
    xa = np.minimum(np.abs(np.asarray(x, dtype=float)), a).ravel()
    ya = np.minimum(np.abs(np.asarray(y, dtype=float)), b).ravel()
    dc, dh = a - xa, b - ya
    c = np.pi / (2.0 * a)
    near = 16.0 * a**2 / np.pi**3 * legendre_chi3(-c * dh + 1j * c * dc).imag
    alpha = (2.0 * np.arange(N_REMAINDER) + 1.0) * c
    coef = 2.0 / (a * alpha**3 * (1.0 + np.exp(-2.0 * alpha * b)))
    rho = np.exp(-np.multiply.outer(b + ya, alpha)) - np.exp(-np.multiply.outer(3.0 * b - ya, alpha))
    remainder = (np.sin(np.multiply.outer(dc, alpha)) * rho) @ coef
    u = dc * (2.0 * a - dc) / 2.0 - near - remainder
    u[dh == 0.0] = 0.0  # on y = ±b, N = d_c (2a − d_c)/2 and R = 0 exactly; skip the rounding
    return u.reshape(shape)


def duct_velocity_reference(x: ArrayLike, y: ArrayLike, a: float, b: float, n_terms: int) -> Array:
    """Reference backend: the textbook series with a fixed number of terms, Poiseuille in x.

    u = (a² − x²)/2 − Σ_{k<N} 2(−1)^k/(a α_k³) cos(α_k x) cosh(α_k y)/cosh(α_k b), the cosh ratio
    written with decaying exponentials. Brute force (cost ∝ points × N), for tests; its truncation
    error is below (2/a)(a/π)³/(2N²) everywhere, e^{−α_N (b − |y|)}-small away from y = ±b.
    """
    shape = np.shape(x)
    xs = np.asarray(x, dtype=float).ravel()
    ya = np.abs(np.asarray(y, dtype=float)).ravel()
    w = np.zeros_like(xs)
    chunk = max(1, _BLOCK // max(1, len(xs)))
    for k0 in range(0, n_terms, chunk):
        k = np.arange(k0, min(n_terms, k0 + chunk))
        alpha = (2.0 * k + 1.0) * np.pi / (2.0 * a)
        coef = 2.0 * (-1.0) ** k / (a * alpha**3 * (1.0 + np.exp(-2.0 * alpha * b)))
        ratio = np.exp(np.multiply.outer(ya - b, alpha)) + np.exp(-np.multiply.outer(ya + b, alpha))
        w += (np.cos(np.multiply.outer(xs, alpha)) * ratio) @ coef
    return ((a**2 - xs**2) / 2.0 - w).reshape(shape)
