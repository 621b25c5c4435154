"""Neo-Hookean membrane law (NH), strain-softening, K_s = 3 G_s."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from capsulekit.laws.base import Array, MembraneLaw


@dataclass(frozen=True)
class NeoHookean(MembraneLaw):
    """Neo-Hookean membrane: w = (G_s/2)(I1 − 1 + 1/(I2 + 1)) (Barthès-Biesel et al. 2002).

    Infinitely thin sheet of an incompressible 3D neo-Hookean solid. Principal tensions (paper eq. 11):
    τ1 = G_s/(λ1λ2) [λ1² − 1/(λ1λ2)²]. Small-strain area modulus K_s = 3 G_s.

    Parameters
    ----------
    shear_modulus
        G_s [N/m].
    """

    name = "nh"
    shear_modulus: float = 1.0

    def energy(self, I1: Array, I2: Array) -> Array:
        Gs = self.shear_modulus
        return Gs / 2.0 * (I1 - 1.0 + 1.0 / (I2 + 1.0))

    def denergy(self, I1: Array, I2: Array) -> tuple[Array, Array]:
        Gs = self.shear_modulus
        return Gs / 2.0 * np.ones_like(np.asarray(I1, float)), -Gs / 2.0 / (I2 + 1.0) ** 2

    def d2energy(self, I1: Array, I2: Array) -> tuple[Array, Array, Array]:
        Gs = self.shear_modulus
        z = np.zeros_like(np.asarray(I1 + I2, float))
        return z, z, Gs / (I2 + 1.0) ** 3 + z
