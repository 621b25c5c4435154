"""Prestress by osmotic inflation (physics.md §7): a capsule at rest stretched isotropically.

A capsule whose stress-free sphere has radius a₀ and which sits at rest as the sphere of radius
a = (1+α) a₀ has its membrane stretched equally in every direction, λ1 = λ2 = 1+α, and carries the
isotropic tension τ(1+α) of its law (:meth:`~capsulekit.laws.base.MembraneLaw.tensions`); the
internal overpressure that holds it is Laplace's Δp = 2τ/a. For the built-in laws

    NH:  τ = G_s (1 − λ⁻⁶),        SK:  τ = G_s [λ² − 1 + C λ² (λ⁴ − 1)],

(paper eqs. 11 and 12 with λ1 = λ2 = λ). A uniform normal load on a sphere drives no flow when the
viscosities inside and outside are equal (the single layer of a constant normal traction vanishes on
and inside the sphere), so the prestressed capsule stays at rest: both solvers are tested on it. The
size a of a chart or a measurement is the inflated radius, the one a microscope sees at rest.
"""

from __future__ import annotations

import math

from capsulekit.errors import ParameterError
from capsulekit.laws.base import MembraneLaw

MAX_PRESTRESS = 0.5
"""Largest inflation accepted (α; real capsules are prestressed by a few per cent)."""


def check_prestress(alpha: float) -> float:
    """``alpha`` if it is a valid inflation 0 ≤ α ≤ :data:`MAX_PRESTRESS`, else a ParameterError (a
    deflated capsule, α < 0, would be compressed at rest: without bending it has no equilibrium)."""
    if not (isinstance(alpha, (int, float)) and math.isfinite(alpha) and 0.0 <= alpha <= MAX_PRESTRESS):
        raise ParameterError(f"prestress α must be in [0, {MAX_PRESTRESS}] (a₀ = a/(1+α)), got {alpha!r}")
    return float(alpha)


def rest_tension(law: MembraneLaw, alpha: float) -> float:
    """Isotropic tension τ(1+α) [N/m, units of G_s] of the membrane of a capsule inflated by α."""
    lam = 1.0 + check_prestress(alpha)
    tension, _ = law.tensions(lam, lam)
    return float(tension)


def rest_pressure(law: MembraneLaw, alpha: float, radius: float) -> float:
    """Internal overpressure Δp = 2 τ(1+α)/a [units of G_s / length] that holds the inflated capsule of
    radius ``radius`` at rest (Laplace's law for the isotropic tension of :func:`rest_tension`)."""
    return 2.0 * rest_tension(law, alpha) / radius
