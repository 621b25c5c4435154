"""Quadrature rules on [0, 1] for smooth and log-singular panel integrals.

- :func:`gauss_legendre`: Q-point Gauss–Legendre, exact for polynomials of degree 2Q − 1.
- :func:`gauss_log`: Q-point Gauss rule for the weight −ln τ on [0, 1], exact for
  ∫_0^1 −ln(τ) p(τ) dτ with p of degree 2Q − 1. Its recurrence coefficients come from the exact
  moments ∫_0^1 −ln(τ) τ^k dτ = 1/(k + 1)² by the Chebyshev algorithm (Gautschi 2004, *Orthogonal
  Polynomials: Computation and Approximation*, §2.1.7) in exact rational arithmetic, where it is
  ill-conditioned in floating point; nodes and weights then follow by Golub–Welsch (Golub & Welsch
  1969).
- :func:`log_panel_rule`: the pair used by singularity subtraction on a panel of length h with the
  singular point at τ = 0: ∫_0^h ln(t) g(t) dt = h [ln h ∫_0^1 g(hτ) dτ − ∫_0^1 (−ln τ) g(hτ) dτ].
"""

from __future__ import annotations

from fractions import Fraction
from functools import cache

import numpy as np

from capsulekit._typing import Array


@cache
def gauss_legendre(order: int) -> tuple[Array, Array]:
    """Nodes and weights of the ``order``-point Gauss–Legendre rule on [0, 1].

    Examples
    --------
    >>> t, w = gauss_legendre(3)
    >>> round(float(w @ t**5), 15)  # ∫_0^1 τ⁵ dτ
    0.166666666666667
    """
    t, w = np.polynomial.legendre.leggauss(order)
    return 0.5 * (t + 1.0), 0.5 * w


def _log_recurrence(order: int) -> tuple[list[Fraction], list[Fraction]]:
    """α_k, β_k (k < order) of the monic orthogonal polynomials for −ln τ on [0, 1], exactly."""
    mu = [Fraction(1, (k + 1) ** 2) for k in range(2 * order)]
    alpha, beta = [mu[1] / mu[0]], [mu[0]]
    prev = [Fraction(0)] * (2 * order)
    cur = list(mu)
    for k in range(1, order):
        nxt = [Fraction(0)] * (2 * order)
        for j in range(k, 2 * order - k):
            nxt[j] = cur[j + 1] - alpha[k - 1] * cur[j] - beta[k - 1] * prev[j]
        alpha.append(nxt[k + 1] / nxt[k] - cur[k] / cur[k - 1])
        beta.append(nxt[k] / cur[k - 1])
        prev, cur = cur, nxt
    return alpha, beta


@cache
def gauss_log(order: int) -> tuple[Array, Array]:
    """Nodes and weights of the ``order``-point Gauss rule for the weight −ln τ on [0, 1].

    Examples
    --------
    >>> t, w = gauss_log(4)
    >>> round(float(w.sum()), 14), round(float(w @ t**7), 14)  # 1 and 1/64
    (1.0, 0.015625)
    """
    alpha, beta = _log_recurrence(order)
    J = np.diag([float(a) for a in alpha])
    off = np.sqrt([float(b) for b in beta[1:]])
    J += np.diag(off, 1) + np.diag(off, -1)
    nodes, vectors = np.linalg.eigh(J)
    return nodes, float(beta[0]) * vectors[0] ** 2


@cache
def log_panel_rule(order: int) -> tuple[Array, Array, Array, Array]:
    """(τ_g, w_g, τ_l, w_l) on [0, 1]: Gauss–Legendre and Gauss–log rules of the same order.

    For a panel of length h with its singular end at τ = 0,
    ∫_0^h ln(t) g(t) dt ≈ h [ln h Σ w_g g(h τ_g) − Σ w_l g(h τ_l)], exact for g polynomial of
    degree 2·order − 1.
    """
    return (*gauss_legendre(order), *gauss_log(order))
