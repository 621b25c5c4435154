"""Evans–Skalak membrane law (ES): shear and area dilatation decoupled, K_s/G_s free."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from capsulekit.errors import ParameterError
from capsulekit.laws.base import Array, MembraneLaw


@dataclass(frozen=True)
class EvansSkalak(MembraneLaw):
    """Evans–Skalak membrane: w = G_s [(λ1² + λ2²)/(2 λ1λ2) − 1] + (K_s/2)(λ1λ2 − 1)² (Evans & Skalak
    1980), in the invariants w = G_s [(I1 + 2)/(2J) − 1] + (K_s/2)(J − 1)², J = √(I2 + 1).

    The first term resists shear only (it depends on λ1/λ2), the second area change only, so the
    small-strain moduli are G_s and K_s independently: the law for an area dilatation K_s/G_s ≠ 3
    (physics.md §7). Isotropic stretch λ: τ = K_s (λ² − 1) (strain-hardening in area); the tensions
    follow from the shared formula of :meth:`~capsulekit.laws.base.MembraneLaw.tensions`.

    Parameters
    ----------
    shear_modulus
        G_s [N/m].
    dilatation_ratio
        K_s/G_s (> 0); command-line alias ``K``. 3 matches NH and SK (C = 1) at small strain.
    """

    name = "es"
    aliases: ClassVar[dict[str, str]] = {"K": "dilatation_ratio"}
    shear_modulus: float = 1.0
    dilatation_ratio: float = 3.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.dilatation_ratio > 0:
            raise ParameterError(f"Evans–Skalak K_s/G_s must be positive, got {self.dilatation_ratio!r}")

    def energy(self, I1: Array, I2: Array) -> Array:
        Gs, K = self.shear_modulus, self.dilatation_ratio
        J = np.sqrt(I2 + 1.0)
        return Gs * ((I1 + 2.0) / (2.0 * J) - 1.0) + 0.5 * K * Gs * (J - 1.0) ** 2

    def denergy(self, I1: Array, I2: Array) -> tuple[Array, Array]:
        Gs, K = self.shear_modulus, self.dilatation_ratio
        J = np.sqrt(I2 + 1.0)
        return Gs / (2.0 * J) + 0.0 * I1, (-Gs * (I1 + 2.0) / (2.0 * J**2) + K * Gs * (J - 1.0)) / (2.0 * J)
