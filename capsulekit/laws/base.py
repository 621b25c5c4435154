"""The membrane-law contract: a strain energy w_s(I1, I2) and its derivatives (physics.md §2).

A law is defined by its strain energy per unit *reference* area w_s(I1, I2), with the invariants of
Barthès-Biesel & Rallison (1981)

    I1 = λ1² + λ2² − 2,    I2 = λ1² λ2² − 1 = J² − 1,

and its partial derivatives w_1 = ∂w/∂I1, w_2 = ∂w/∂I2. Everything else (principal Cauchy tensions,
finite-element forces) follows from these, so a plugin law supplies only ``energy`` and ``denergy``
(and optionally ``d2energy`` for implicit solvers).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import fields
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike

from capsulekit._typing import Array
from capsulekit.errors import ParameterError


class MembraneLaw(ABC):
    """Isotropic hyperelastic membrane law w_s(I1, I2).

    Subclasses are frozen dataclasses whose fields are the law's parameters, all with defaults, and
    whose first field is ``shear_modulus`` (G_s [N/m], 1 in nondimensional runs). ``aliases`` maps
    the short names used on the command line (``C``) to field names (``area_ratio``).
    """

    name: ClassVar[str] = ""
    aliases: ClassVar[dict[str, str]] = {}
    shear_modulus: float

    def __post_init__(self) -> None:
        """Check G_s > 0; a law with parameters of its own checks them after calling this."""
        if not self.shear_modulus > 0:
            raise ParameterError(f"shear_modulus must be positive, got {self.shear_modulus!r}")

    @abstractmethod
    def energy(self, I1: Array, I2: Array) -> Array:
        """Strain energy per unit reference area w_s [N/m] (same units as G_s)."""

    @abstractmethod
    def denergy(self, I1: Array, I2: Array) -> tuple[Array, Array]:
        """Partial derivatives (∂w/∂I1, ∂w/∂I2) [N/m]."""

    def d2energy(self, I1: Array, I2: Array) -> tuple[Array, Array, Array]:
        """Second derivatives (∂²w/∂I1², ∂²w/∂I1∂I2, ∂²w/∂I2²) by central differences of
        :meth:`denergy` (step 1e-6); laws with closed forms override this."""
        h = 1e-6
        I1, I2 = np.asarray(I1, float), np.asarray(I2, float)
        a1, a2 = self.denergy(I1 + h, I2)
        b1, b2 = self.denergy(I1 - h, I2)
        c1, c2 = self.denergy(I1, I2 + h)
        d1, d2 = self.denergy(I1, I2 - h)
        return (a1 - b1) / (2 * h), 0.5 * ((a2 - b2) + (c1 - d1)) / (2 * h), (c2 - d2) / (2 * h)

    def tensions(self, l1: ArrayLike, l2: ArrayLike) -> tuple[Array, Array]:
        """Principal Cauchy tensions (force per unit *deformed* length) [N/m].

        τ1 = (2 λ1/λ2)(w_1 + λ2² w_2),  τ2 = (2 λ2/λ1)(w_1 + λ1² w_2)  (physics.md §2; for NH this
        is paper eq. 11, for SK paper eq. 12).

        Parameters
        ----------
        l1, l2
            Principal stretch ratios λ1, λ2 (> 0), any broadcastable shapes.
        """
        l1, l2 = np.asarray(l1, dtype=float), np.asarray(l2, dtype=float)
        w1, w2 = self.denergy(l1**2 + l2**2 - 2.0, (l1 * l2) ** 2 - 1.0)
        return 2.0 * l1 / l2 * (w1 + l2**2 * w2), 2.0 * l2 / l1 * (w1 + l1**2 * w2)

    @property
    def area_modulus(self) -> float:
        """Small-strain area dilatation modulus K_s [N/m], from the law itself.

        Isotropic stretch λ: τ ≈ K_s (J − 1), J = λ², so K_s = dτ/dJ at J = 1 = (1/2) dτ/dλ.
        """
        lam = 1.0 + np.array([1e-5, -1e-5])
        (tp, tm), _ = self.tensions(lam, lam)
        h = 1e-5
        return float((tp - tm) / (2 * h) / 2.0)

    def parameters(self) -> dict[str, float]:
        """The law's parameters as ``{field name: value}``."""
        return {f.name: getattr(self, f.name) for f in fields(self)}  # type: ignore[arg-type]
