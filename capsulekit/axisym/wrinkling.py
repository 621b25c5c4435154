"""Tension-field (relaxed) membrane tensions: a membrane without bending stiffness carries no compression.

A compressed bending-free membrane wrinkles at a vanishing wavelength; its mean surface then carries the
tensions of the relaxed strain energy (Pipkin 1986, IMA J. Appl. Math. 36, 85; Steigmann 1990, Proc. R.
Soc. A 429, 141). For an isotropic law with principal stretches (λ1, λ2) of the mean surface and law
tensions (τ1, τ2) = ``law.tensions(λ1, λ2)``:

- taut, τ1 ≥ 0 and τ2 ≥ 0: the law's tensions;
- wrinkled across direction 2 (τ2 < 0, λ1 ≥ 1): the material takes its natural width λ2* ∈ (λ2, 1],
  the root of τ2(λ1, λ2*) = 0 (uniaxial tension), the excess λ2*/λ2 hides in the wrinkles, and the mean
  surface carries τ2 = 0 and τ1 = τ1(λ1, λ2*) λ2*/λ2 (force over the mean-surface width);
- the same with 1 and 2 exchanged;
- slack, neither direction stretched (λ1, λ2 < 1 with a compressive tension): τ1 = τ2 = 0.

Only ``law.tensions`` is used (the root by bisection on [λ2, 1], where τ2(λ1, 1) ≥ 0 for λ1 ≥ 1 in
every law of the registry: the contract tests check it), so this works for any registered law. On an
axisymmetric meridian, meridional compression (ring wrinkles) keeps the hoop tension, which is what holds
a parachute rim together; zeroing both tensions instead lets the rim fold into a corner.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from capsulekit._typing import Array
from capsulekit.laws.base import MembraneLaw

BISECTIONS = 48
"""Bisection steps for the natural width (interval [λ2, 1] shrinks to 2⁻⁴⁸ of its length)."""


def natural_width(law: MembraneLaw, stretch: Array, compressed: Array, *, swap: bool = False) -> Array:
    """λ* ∈ [``compressed``, 1] with τ_compressed(``stretch``, λ*) = 0 (the uniaxial-tension width).

    Parameters
    ----------
    law
        Membrane law.
    stretch
        Stretch λ1 ≥ 1 of the taut direction.
    compressed
        Stretch λ2 of the wrinkled direction, with τ2(λ1, λ2) < 0.
    swap
        The wrinkled direction is the first argument of ``law.tensions`` (``tensions(λ*, λ1)[0]``).
    """
    lo, hi = np.array(compressed, dtype=float), np.ones_like(np.asarray(compressed, dtype=float))
    for _ in range(BISECTIONS):
        mid = 0.5 * (lo + hi)
        tension = law.tensions(mid, stretch)[0] if swap else law.tensions(stretch, mid)[1]
        negative = np.asarray(tension) < 0.0
        lo, hi = np.where(negative, mid, lo), np.where(negative, hi, mid)
    return 0.5 * (lo + hi)


def relaxed_tensions(law: MembraneLaw, l1: ArrayLike, l2: ArrayLike) -> tuple[Array, Array]:
    """Tension-field tensions (τ1, τ2) of the mean surface at principal stretches (λ1, λ2) (module
    docstring); equal to ``law.tensions`` where both are non-negative.

    Examples
    --------
    >>> import capsulekit as ck
    >>> t1, t2 = relaxed_tensions(ck.get_law("nh"), [1.2, 0.9], [0.7, 0.8])
    >>> float(t2[0]), float(t1[1]), float(t2[1])  # wrinkled across 2; slack
    (0.0, 0.0, 0.0)
    """
    l1, l2 = np.broadcast_arrays(np.asarray(l1, dtype=float), np.asarray(l2, dtype=float))
    t1, t2 = (np.array(np.broadcast_to(t, l1.shape), dtype=float) for t in law.tensions(l1, l2))
    out1, out2 = t1.copy(), t2.copy()
    taut = (t1 >= 0.0) & (t2 >= 0.0)
    across2 = ~taut & (t2 < 0.0) & (l1 >= 1.0)
    across1 = ~taut & ~across2 & (t1 < 0.0) & (l2 >= 1.0)
    slack = ~(taut | across2 | across1)
    if np.any(across2):
        w = natural_width(law, l1[across2], l2[across2])
        out1[across2] = np.maximum(law.tensions(l1[across2], w)[0], 0.0) * w / l2[across2]
        out2[across2] = 0.0
    if np.any(across1):
        w = natural_width(law, l2[across1], l1[across1], swap=True)
        out2[across1] = np.maximum(law.tensions(w, l2[across1])[1], 0.0) * w / l1[across1]
        out1[across1] = 0.0
    out1[slack] = 0.0
    out2[slack] = 0.0
    return out1, out2
