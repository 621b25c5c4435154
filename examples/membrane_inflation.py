"""Membrane-only example: an osmotically inflated capsule, every registered law.

What it shows
    A capsule whose stress-free sphere has radius a₀ is inflated to radius a = a₀(1 + α) (the
    prestress of physics.md §7) and then stretched into a prolate ellipsoid (axes a, a, 1.3 a). For
    each registered membrane law it computes the per-element stretches and principal tensions with
    P1 finite elements, checks the inflated state against the closed-form isotropic tension
    τ(λ) = law.tensions(λ, λ) and the Laplace law q·n = 2τ/a, and writes one ParaView file per law
    with λ1, λ2, τ1, τ2, the isotropic tension and the buckling (compression) map.

How long
    About 2 seconds (2562-node capsule).

How to run
    python examples/membrane_inflation.py --out demo-output
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import capsulekit as ck
from capsulekit.fem import membrane_load, membrane_state, reference_configuration

LEVEL = 4  # 2562 nodes, as in the paper
ALPHA = 0.05  # inflation a/a₀ − 1
STRETCH = 1.3  # prolate stretch along z after inflation


def run(out: Path | None = None, level: int = LEVEL) -> dict[str, dict[str, float]]:
    """Inflate and stretch a capsule for every law; return {law: key numbers}."""
    reference = ck.icosphere(level, radius=1.0 / (1.0 + ALPHA))
    ref = reference_configuration(reference)
    inflated = ck.icosphere(level, radius=1.0)
    stretched = inflated.with_points(inflated.points * [1.0, 1.0, STRETCH])
    results = {}
    for name in ck.available_laws():
        law = ck.get_law(name)
        state = membrane_state(law, ref, inflated.points)
        tau_exact = float(law.tensions(1.0 + ALPHA, 1.0 + ALPHA)[0])
        qn = np.einsum("ij,ij->i", membrane_load(law, ref, inflated.points), inflated.vertex_normals)
        laplace = float(np.average(qn, weights=inflated.vertex_areas))
        deformed = membrane_state(law, ref, stretched.points)
        results[name] = {
            "tension_inflated": float(state.isotropic_tension.mean()),
            "tension_closed_form": tau_exact,
            "laplace_load": laplace,
            "laplace_closed_form": 2.0 * tau_exact,
            "max_tension_stretched": float(deformed.tensions.max()),
            "compressed_fraction_stretched": float(deformed.compressed.mean()),
        }
        if out is not None:
            out.mkdir(parents=True, exist_ok=True)
            stretched.write(out / f"capsule_{name}.vtu", cell_data={
                "lambda1": deformed.stretches[:, 0], "lambda2": deformed.stretches[:, 1],
                "tau1": deformed.tensions[:, 0], "tau2": deformed.tensions[:, 1],
                "tension_isotropic": deformed.isotropic_tension,
                "buckling": deformed.compressed.astype(np.int8)})
    return results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("demo-output"))
    parser.add_argument("--level", type=int, default=LEVEL)
    args = parser.parse_args()
    results = run(args.out, args.level)
    print(f"inflated capsule a = a0 (1 + {ALPHA}), then stretched x{STRETCH} along z "
          f"({ck.icosphere(args.level).n_points} nodes); tensions in units of G_s, lengths of a")
    print(f"{'law':6s} {'tau (FEM)':>10s} {'tau exact':>10s} {'q.n (FEM)':>10s} {'2 tau/a':>10s}"
          f" {'max tau stretched':>18s} {'compressed':>10s}")
    for name, r in results.items():
        print(f"{name:6s} {r['tension_inflated']:10.6f} {r['tension_closed_form']:10.6f} "
              f"{r['laplace_load']:10.6f} {r['laplace_closed_form']:10.6f} "
              f"{r['max_tension_stretched']:18.4f} {r['compressed_fraction_stretched']:10.1%}")
    print(f"wrote {', '.join(str(p) for p in sorted(args.out.glob('*.vtu')))}")
    print("open them in ParaView and colour by tension_isotropic, tau1, tau2 or buckling")


if __name__ == "__main__":
    main()
