"""Axisymmetric Stokeslet and the panel quadrature rules (capsulekit.axisym.kernels, _numba, quadrature).

The reference for the ring kernel is independent of its closed forms: the 3D Stokeslet (physics.md §3)
projected on (e_z, e_r) and integrated over the azimuth by adaptive QUADPACK.
"""

import numpy as np
import pytest
from scipy.integrate import quad

from capsulekit.axisym import _numba, kernels
from capsulekit.axisym.quadrature import gauss_legendre, gauss_log, log_panel_rule

BRUTE_RTOL = 1e-10  # closed forms vs adaptive quadrature of the 3D Stokeslet
BACKEND_RTOL = 1e-12  # numba (Cephes K, E and series) vs numpy (scipy K, E and trapezoid)
EXACT = 1e-13


def brute_force(x0, x):
    """σ ∫_0^{2π} e_α(0)·G(x0 − y(φ))·e_β(φ) dφ by QUADPACK, ``(2, 2)``."""
    (z0, s0), (z, s) = x0, x

    def integrand(phi, a, b):
        d = np.array([s0 - s * np.cos(phi), -s * np.sin(phi), z0 - z])
        rho = np.linalg.norm(d)
        G = np.eye(3) / rho + np.outer(d, d) / rho**3
        ea = (np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]))[a]
        eb = (np.array([0.0, 0.0, 1.0]), np.array([np.cos(phi), np.sin(phi), 0.0]))[b]
        return s * ea @ G @ eb

    return np.array([[quad(integrand, -np.pi, np.pi, args=(a, b), epsabs=1e-13, epsrel=1e-12, limit=400,
                           points=[0.0])[0] for b in range(2)] for a in range(2)])


PAIRS = [
    ((0.3, 0.7), (-0.2, 1.1)),  # generic, closed form
    ((0.0, 0.0), (0.5, 0.8)),  # field point on the axis (m = 0)
    ((0.1, 0.02), (0.4, 0.9)),  # near the axis, small m: trapezoid branch
    ((2.0, 0.5), (-1.0, 1.0)),  # far ring, m < 0.1
    ((0.0, 0.5), (0.001, 0.501)),  # near-singular, m → 1
    ((0.01, 1.0), (0.0, 1.0)),  # same radius, close
]


@pytest.mark.parametrize("x0, x", PAIRS)
def test_ring_kernel_matches_azimuthal_quadrature_of_the_3d_stokeslet(x0, x):
    ref = brute_force(x0, x)
    M = kernels.ring_stokeslet(x0, x)
    assert np.abs(M - ref).max() <= BRUTE_RTOL * np.abs(ref).max()
    assert np.abs(_numba.ring_stokeslet(x0, x) - ref).max() <= BRUTE_RTOL * np.abs(ref).max()


def test_numba_backend_matches_numpy_reference_everywhere():
    rng = np.random.default_rng(7)
    x0 = rng.random((60, 2)) * [4.0, 1.2] - [2.0, 0.0]
    x = rng.random((80, 2)) * [4.0, 1.2] - [2.0, 0.0]
    x0[:5, 1] = 0.0  # on the axis
    ref = kernels.ring_stokeslet_outer(x0, x)
    fast = _numba.ring_stokeslet_outer(x0, x)
    scale = np.abs(ref).max(axis=(1, 3), keepdims=True)
    assert np.all(np.abs(fast - ref) <= BACKEND_RTOL * scale)
    pairs = kernels.ring_stokeslet(x0[:, None], x[None])
    assert np.allclose(pairs.transpose(0, 2, 1, 3), ref, rtol=0, atol=EXACT * np.abs(ref).max())


def test_reciprocity_and_axis_limits():
    # the 3D Stokeslet is symmetric: σ0 M_αβ(x0, x) = σ M_βα(x, x0)
    x0, x = np.array([0.3, 0.4]), np.array([-0.5, 0.9])
    assert np.allclose(0.4 * kernels.ring_stokeslet(x0, x), 0.9 * kernels.ring_stokeslet(x, x0).T, rtol=1e-13)
    # a unit ring seen from its centre: u_z = (1/8πμ) 2π f_z, no radial velocity on the axis
    M = kernels.ring_stokeslet([0.0, 0.0], [0.0, 1.0])
    assert np.allclose(M, [[2 * np.pi, 0.0], [0.0, 0.0]], atol=EXACT)
    # a ring of zero radius carries nothing
    assert np.all(kernels.ring_stokeslet([0.2, 0.3], [0.0, 0.0]) == 0.0)


def test_log_singularity_coefficient():
    x0, t = np.array([0.2, 0.6]), np.array([0.6, 0.8])
    C = kernels.ring_log_coefficient(x0, x0 + 1e-9 * t)
    assert np.allclose(C, 2.0 * np.eye(2), atol=1e-8)  # M ≈ −2 δ ln|x − x0|
    # M + C K is bounded: M − C K(m) converges as x → x0
    rem = [kernels.ring_stokeslet(x0, x0 + d * t) - kernels.ring_log_coefficient(x0, x0 + d * t)
           * kernels.elliptic_k(x0, x0 + d * t) for d in (1e-3, 1e-4, 1e-5)]
    assert np.abs(rem[2] - rem[1]).max() < 0.1 * np.abs(rem[1] - rem[0]).max() + 1e-9
    assert np.abs(rem[2]).max() < 10.0
    assert np.all(kernels.ring_log_coefficient([0.0, 0.0], [0.1, 0.5]) == 0.0)  # no singularity on the axis


@pytest.mark.parametrize("order", [2, 4, 6, 8])
def test_gauss_log_rule_is_exact_for_polynomials(order):
    t, w = gauss_log(order)
    moments = [w @ t**k for k in range(2 * order)]
    assert np.allclose(moments, [1.0 / (k + 1) ** 2 for k in range(2 * order)], rtol=0, atol=EXACT)
    assert np.all((t > 0) & (t < 1) & (w > 0))
    tg, wg = gauss_legendre(order)
    assert np.allclose(wg @ tg ** (2 * order - 1), 1.0 / (2 * order), atol=EXACT)


def test_log_panel_rule_on_a_panel_of_length_h():
    tg, wg, tl, wl = log_panel_rule(6)
    h = 0.3
    g = lambda t: 1.0 + 2.0 * t - t**3  # ∫_0^h ln(t) g(t) dt in closed form
    exact = (h * np.log(h) - h) + 2.0 * (h**2 / 2 * np.log(h) - h**2 / 4) - (h**4 / 4 * np.log(h) - h**4 / 16)
    approx = h * (np.log(h) * wg @ g(h * tg) - wl @ g(h * tl))
    assert abs(approx - exact) < EXACT
