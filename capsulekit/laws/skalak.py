"""Skalak et al. (1973) membrane law (SK), strain-hardening, K_s = G_s (1 + 2C)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from capsulekit.errors import ParameterError
from capsulekit.laws.base import Array, MembraneLaw


@dataclass(frozen=True)
class Skalak(MembraneLaw):
    """Skalak membrane: w = (G_s/4)(I1² + 2 I1 − 2 I2 + C I2²) (Skalak et al. 1973).

    Principal tensions (paper eq. 12): τ1 = G_s/(λ1λ2) [λ1²(λ1² − 1) + C J²(J² − 1)], J = λ1λ2.
    Small-strain area modulus K_s = G_s (1 + 2C); C = 1 matches NH at small strain.

    Parameters
    ----------
    shear_modulus
        G_s [N/m].
    area_ratio
        C (dimensionless, > −1/2 so that K_s > 0); command-line alias ``C``.
    """

    name = "sk"
    aliases: ClassVar[dict[str, str]] = {"C": "area_ratio"}
    shear_modulus: float = 1.0
    area_ratio: float = 1.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.area_ratio > -0.5:
            raise ParameterError(f"Skalak C must exceed -1/2 (K_s = G_s(1+2C) > 0), got {self.area_ratio!r}")

    def energy(self, I1: Array, I2: Array) -> Array:
        Gs, C = self.shear_modulus, self.area_ratio
        return Gs / 4.0 * (I1**2 + 2.0 * I1 - 2.0 * I2 + C * I2**2)

    def denergy(self, I1: Array, I2: Array) -> tuple[Array, Array]:
        Gs, C = self.shear_modulus, self.area_ratio
        return Gs / 2.0 * (I1 + 1.0), Gs / 2.0 * (C * I2 - 1.0)

    def d2energy(self, I1: Array, I2: Array) -> tuple[Array, Array, Array]:
        Gs, C = self.shear_modulus, self.area_ratio
        z = np.zeros_like(np.asarray(I1 + I2, float))
        return Gs / 2.0 + z, z, Gs * C / 2.0 + z
