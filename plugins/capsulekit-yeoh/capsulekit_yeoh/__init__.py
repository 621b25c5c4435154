"""Example capsulekit plugin: a Yeoh-type membrane law registered through an entry point.

The package's ``pyproject.toml`` advertises it::

    [project.entry-points."capsulekit.laws"]
    yeoh = "capsulekit_yeoh:Yeoh"

after which ``capsulekit.get_law("yeoh", hardening=0.5)`` works, and every capsulekit contract test
(laws, finite elements) runs on it. A plugin law supplies only w(I1, I2) and its two derivatives.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from capsulekit import MembraneLaw, ParameterError

__all__ = ["Yeoh"]


@dataclass(frozen=True)
class Yeoh(MembraneLaw):
    """Thin sheet of an incompressible Yeoh solid (Yeoh 1993), truncated at second order.

    With Q = I1 − 1 + 1/(I2 + 1) = λ1² + λ2² + (λ1λ2)⁻² − 3 (the first invariant of the 3D
    incompressible sheet minus 3),

        w = (G_s/2) (Q + β Q²).

    β = 0 is the neo-Hookean law; β > 0 stiffens at large strain while keeping the NH small-strain
    moduli (G_s, K_s = 3 G_s), since Q is of second order in the strain.

    Parameters
    ----------
    shear_modulus
        G_s [N/m].
    hardening
        β ≥ 0 (dimensionless); command-line alias ``beta``.
    """

    name = "yeoh"
    aliases: ClassVar[dict[str, str]] = {"beta": "hardening"}
    shear_modulus: float = 1.0
    hardening: float = 0.5

    def __post_init__(self) -> None:
        if not self.shear_modulus > 0:
            raise ParameterError(f"shear_modulus must be positive, got {self.shear_modulus!r}")
        if not self.hardening >= 0:
            raise ParameterError(f"Yeoh hardening β must be non-negative, got {self.hardening!r}")

    def energy(self, I1, I2):
        Q = I1 - 1.0 + 1.0 / (I2 + 1.0)
        return self.shear_modulus / 2.0 * (Q + self.hardening * Q**2)

    def denergy(self, I1, I2):
        Q = I1 - 1.0 + 1.0 / (I2 + 1.0)
        dw_dQ = self.shear_modulus / 2.0 * (1.0 + 2.0 * self.hardening * Q)
        return dw_dQ * np.ones_like(np.asarray(I2, float)), -dw_dQ / (I2 + 1.0) ** 2
