"""Mooney–Rivlin membrane law (MR): a family from strain-softening (NH) to strain-hardening."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from capsulekit.errors import ParameterError
from capsulekit.laws.base import Array, MembraneLaw


@dataclass(frozen=True)
class MooneyRivlin(MembraneLaw):
    """Mooney–Rivlin membrane: the thin sheet of an incompressible 3D Mooney–Rivlin solid
    (Barthès-Biesel, Diaz & Dhenin 2002),

        w = (G_s/2) [ψ (I₁ − 3) + (1 − ψ)(I₂ − 3)],   I₁ = λ1² + λ2² + 1/J²,  I₂ = J² + (λ1² + λ2²)/J²,

    the 3D invariants of the sheet (λ3 = 1/J), in the membrane invariants I₁ − 3 = I1 − 1 + 1/(I2 + 1)
    and I₂ − 3 = I2 − 2 + (I1 + 2)/(I2 + 1). ψ = 1 is NH; as ψ falls to 0 the law turns from
    strain-softening to strain-hardening (isotropic stretch λ: τ = G_s [ψ (1 − λ⁻⁶) + (1 − ψ)(λ² − λ⁻⁴)],
    which saturates at ψ = 1 and grows like λ² at large λ for ψ < 1; the secant modulus τ/(λ − 1) of
    ψ = 0 falls up to λ ≈ 2 and rises past it). Small-strain moduli G_s and K_s = 3 G_s for every ψ.

    Parameters
    ----------
    shear_modulus
        G_s [N/m].
    nh_fraction
        ψ in [0, 1]; command-line alias ``psi``.
    """

    name = "mr"
    aliases: ClassVar[dict[str, str]] = {"psi": "nh_fraction"}
    shear_modulus: float = 1.0
    nh_fraction: float = 0.5

    def __post_init__(self) -> None:
        super().__post_init__()
        if not 0.0 <= self.nh_fraction <= 1.0:
            raise ParameterError(f"Mooney–Rivlin ψ must be in [0, 1], got {self.nh_fraction!r}")

    def energy(self, I1: Array, I2: Array) -> Array:
        Gs, psi = self.shear_modulus, self.nh_fraction
        u = I2 + 1.0
        return Gs / 2.0 * (psi * (I1 - 1.0 + 1.0 / u) + (1.0 - psi) * (I2 - 2.0 + (I1 + 2.0) / u))

    def denergy(self, I1: Array, I2: Array) -> tuple[Array, Array]:
        Gs, psi = self.shear_modulus, self.nh_fraction
        u = I2 + 1.0
        return (Gs / 2.0 * (psi + (1.0 - psi) / u) + 0.0 * I1,
                Gs / 2.0 * (-psi / u**2 + (1.0 - psi) * (1.0 - (I1 + 2.0) / u**2)))
