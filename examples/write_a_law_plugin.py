"""Write a new membrane law: a Mooney–Rivlin membrane, checked against the law contract and run.

What it shows
    A membrane law is a frozen dataclass deriving from :class:`capsulekit.MembraneLaw` that gives
    the strain energy per unit reference area w(I1, I2), with I1 = λ1² + λ2² − 2, I2 = λ1²λ2² − 1,
    and its two partial derivatives; the tensions, the finite-element forces and the whole solver
    follow from these. The law written here is the thin-sheet limit of an incompressible
    Mooney–Rivlin solid (Mooney 1940, J. Appl. Phys. 11, 582; Rivlin 1948, Phil. Trans. R. Soc. A
    241, 379): with λ3 = 1/(λ1λ2) the 3-D invariants minus 3 are

        Q = I1 − 1 + 1/(I2 + 1),      P = I2 − 2 + (I1 + 2)/(I2 + 1),

    and w = (G_s/2) [(1 − ψ) Q + ψ P]. ψ = 0 is the neo-Hookean law (paper eq. 11); ψ > 0 hardens
    under area dilatation (isotropic tension τ = G_s [(1 − ψ)(1 − λ⁻⁶) + ψ(λ² − λ⁻⁴)]) while the
    small-strain moduli stay those of NH, G_s and K_s = 3 G_s, whatever ψ.

    The example then checks the law the way ``tests/test_laws.py`` checks every registered law:
    ``denergy`` against central differences of ``energy``, the tensions against the stretch
    derivatives of the energy, zero tension at rest, symmetric tensions, and the small-strain
    shear and area moduli. Finally it runs the law in a square channel (a/ℓ = 0.9, Ca = 0.1) by
    passing the instance, ``Simulation(law=MooneyRivlin(...), ...)``, and writes the final
    profile ``profile.png`` and ``summary.json``.

    To make the law available by name (``capsulekit.get_law("mr", psi=0.3)``,
    ``capsulekit laws``, ``capsulekit simulate --law mr --law-param psi=0.3``, and the contract
    tests of ``tests/test_laws.py`` and ``tests/test_fem.py``), put the class in a package, say
    ``capsulekit_mooney/__init__.py``, and advertise it in that package's ``pyproject.toml``::

        [project.entry-points."capsulekit.laws"]
        mr = "capsulekit_mooney:MooneyRivlin"

    then ``pip install -e .`` it. The entry-point name is the name the law is found by; keep the
    class's ``name`` the same. ``plugins/capsulekit-yeoh/`` is a complete, tested plugin package
    to copy (``pyproject.toml``, the law, its tests).

How long
    About 1.5–2 minutes at the defaults (642 nodes, 0.1ℓ wall, steady at tV/ℓ ≈ 5.4) — estimated:
    measured once at 45 s on the earlier 0.2ℓ default wall; the 642-node runs on the 0.1ℓ wall
    take 2–2.5× longer (docs/validation.md). The contract checks take milliseconds.

How to run
    python examples/write_a_law_plugin.py --out mooney-rivlin --psi 0.5
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np

import capsulekit as ck
from capsulekit.output import profile_figure, save_figure


@dataclass(frozen=True)
class MooneyRivlin(ck.MembraneLaw):
    """Thin sheet of an incompressible Mooney–Rivlin solid (Mooney 1940, Rivlin 1948).

    w = (G_s/2) [(1 − ψ) Q + ψ P] with Q = I1 − 1 + 1/(I2 + 1) and P = I2 − 2 + (I1 + 2)/(I2 + 1),
    the first and second invariants of the 3-D incompressible sheet minus 3. Small-strain moduli
    G_s and K_s = 3 G_s; ψ = 0 is the neo-Hookean law.

    Parameters
    ----------
    shear_modulus
        G_s [N/m].
    second_invariant_weight
        ψ in [0, 1] (dimensionless); command-line alias ``psi``.
    """

    name = "mr"
    aliases: ClassVar[dict[str, str]] = {"psi": "second_invariant_weight"}
    shear_modulus: float = 1.0
    second_invariant_weight: float = 0.5

    def __post_init__(self) -> None:
        if not self.shear_modulus > 0:
            raise ck.ParameterError(f"shear_modulus must be positive, got {self.shear_modulus!r}")
        if not 0.0 <= self.second_invariant_weight <= 1.0:
            raise ck.ParameterError(f"Mooney–Rivlin ψ must lie in [0, 1], got {self.second_invariant_weight!r}")

    def energy(self, I1, I2):
        Gs, psi = self.shear_modulus, self.second_invariant_weight
        Q = I1 - 1.0 + 1.0 / (I2 + 1.0)
        P = I2 - 2.0 + (I1 + 2.0) / (I2 + 1.0)
        return Gs / 2.0 * ((1.0 - psi) * Q + psi * P)

    def denergy(self, I1, I2):
        Gs, psi = self.shear_modulus, self.second_invariant_weight
        J2 = I2 + 1.0
        w1 = Gs / 2.0 * ((1.0 - psi) + psi / J2) * np.ones_like(np.asarray(I1, float))
        w2 = Gs / 2.0 * (-(1.0 - psi) / J2**2 + psi * (1.0 - (I1 + 2.0) / J2**2))
        return w1, w2


FD_STEP = 1e-6  # as tests/test_laws.py
STRETCHES = np.meshgrid(np.linspace(0.6, 2.2, 9), np.linspace(0.5, 1.9, 8))
SIZE_RATIO = 0.9
CAPILLARY_NUMBER = 0.1


def _invariants(l1, l2):
    return l1**2 + l2**2 - 2, (l1 * l2) ** 2 - 1


def _error(value, reference) -> float:
    """Largest |value − reference| / (1 + |reference|): both an absolute and a relative error."""
    return float(np.max(np.abs(value - reference) / (1.0 + np.abs(reference))))


def contract_errors(law: ck.MembraneLaw, expected_area_modulus: float) -> dict[str, float]:
    """The law-contract checks of ``tests/test_laws.py`` as errors (tests/test_laws.py wants the
    finite-difference ones below 1e-7, the moduli within 1e-6 relative, the rest tension 1e-15).

    ``denergy_I1``, ``denergy_I2``: ∂w/∂I1, ∂w/∂I2 against central differences of w;
    ``tension1``, ``tension2``: τ1 = (1/λ2) ∂w/∂λ1, τ2 = (1/λ1) ∂w/∂λ2 against differences of w in λ;
    ``rest_tension``: largest |τ| at λ1 = λ2 = 1 [G_s]; ``symmetry``: τ1(λ1, λ2) against τ2(λ2, λ1);
    ``shear_modulus``, ``area_modulus``: relative errors of the small-strain moduli against G_s and
    ``expected_area_modulus``.
    """
    h = FD_STEP
    I1, I2 = _invariants(*STRETCHES)
    w1, w2 = law.denergy(I1, I2)
    fd1 = (law.energy(I1 + h, I2) - law.energy(I1 - h, I2)) / (2 * h)
    fd2 = (law.energy(I1, I2 + h) - law.energy(I1, I2 - h)) / (2 * h)
    l1, l2 = STRETCHES
    t1, t2 = law.tensions(l1, l2)

    def w(a, b):
        return law.energy(*_invariants(a, b))

    dw1 = (w(l1 + h, l2) - w(l1 - h, l2)) / (2 * h)
    dw2 = (w(l1, l2 + h) - w(l1, l2 - h)) / (2 * h)
    s1, s2 = law.tensions(l2, l1)
    eps = 1e-5
    p1, p2 = law.tensions(1 + eps, 1 / (1 + eps))  # pure shear: τ1 − τ2 ≈ 2 G_s (ε1 − ε2), ε = ln λ
    shear = (p1 - p2) / (4 * np.log1p(eps))
    return {
        "denergy_I1": _error(w1, fd1), "denergy_I2": _error(w2, fd2),
        "tension1": _error(t1, dw1 / l2), "tension2": _error(t2, dw2 / l1),
        "rest_tension": float(np.max(np.abs(law.tensions(1.0, 1.0)))),
        "symmetry": max(_error(t1, s2), _error(t2, s1)),
        "shear_modulus": abs(float(shear) / law.shear_modulus - 1.0),
        "area_modulus": abs(law.area_modulus / expected_area_modulus - 1.0),
    }


def run(out: Path, *, nodes: int = 642, max_time: float = 40.0, psi: float = 0.5, **options) -> dict:
    """Check the Mooney–Rivlin law's contract, then run it in a square channel into ``out``.

    Parameters
    ----------
    out
        Output folder (created): ``profile.png``, ``summary.json``.
    nodes
        Capsule mesh nodes (162, 642, 2562, 10242).
    max_time
        Stop here [ℓ/V] if no steady state is reached before.
    psi
        The law's ψ.
    **options
        Further :class:`capsulekit.Simulation` options (``wall_element_size``,
        ``wall_half_length``, ``cache_dir``, ``solver``).

    Returns
    -------
    dict
        ``errors`` (:func:`contract_errors`) and ``summary`` (the run's summary).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    law = MooneyRivlin(second_invariant_weight=psi)
    errors = contract_errors(law, expected_area_modulus=3.0 * law.shear_modulus)
    sim = ck.Simulation(law=law, flow=ck.SquareChannel(), size_ratio=SIZE_RATIO,
                        capillary_number=CAPILLARY_NUMBER, nodes=nodes,
                        criteria=ck.StopCriteria(max_time=max_time), **options)
    result = sim.run()
    summary = result.summary()
    save_figure(profile_figure(result.snapshot(), sim.description(), label=f"MR ψ = {psi:g}"), out / "profile.png")
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    return {"errors": errors, "summary": summary}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("mooney-rivlin"))
    parser.add_argument("--nodes", type=int, default=642)
    parser.add_argument("--max-time", type=float, default=40.0, help="stop here [ℓ/V]")
    parser.add_argument("--psi", type=float, default=0.5, help="Mooney–Rivlin ψ in [0, 1]")
    args = parser.parse_args()
    r = run(args.out, nodes=args.nodes, max_time=args.max_time, psi=args.psi)
    print(f"MooneyRivlin(ψ = {args.psi:g}): law contract (errors; tests/test_laws.py wants < 1e-7 "
          f"for the differences, < 1e-6 for the moduli)")
    for key, value in r["errors"].items():
        print(f"  {key:14s} {value:.1e}")
    s = r["summary"]
    print(f"square channel, a/ℓ = {SIZE_RATIO:g}, Ca = {CAPILLARY_NUMBER:g}, {args.nodes} nodes: "
          f"L/ℓ = {s['L']:.4f}, L_p/ℓ = {s['Lp']:.4f}, v_o/V = {s['vo_over_V']:.4f}, "
          f"steady: {s['steady']} at tV/ℓ = {s['time']:.2f}")
    print(f"wrote {args.out / 'profile.png'}, {args.out / 'summary.json'}")


if __name__ == "__main__":
    main()
