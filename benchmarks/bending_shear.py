"""Bending, the external anchor (membrane-physics issue): an NH capsule in simple shear with the bending
stiffness of Pozrikidis (2001) and the later papers on the same case, against their steady Taylor
deformation D12.

The published case: NH membrane, Ca_E = μγ̇a/E_s = 0.05 and E_b/(E_s a²) = 0.0375, with E_s = 3G_s the
surface Young's modulus of an incompressible NH sheet (Pozrikidis writes the NH tensions with E_s/3).
In capsulekit's units (G_s, a): Ca = μγ̇a/G_s = 3 × 0.05 = 0.15 and k_b/(G_s a²) = 3 × 0.0375 = 0.1125,
taking Pozrikidis's linear bending modulus E_B (m = E_B (k − k_R)) as the Helfrich k_b (both are the
coefficient of the squared curvature change at small deformation). The spontaneous curvature differs:
Pozrikidis bends against the sphere's curvature, capsulekit's Helfrich energy has c₀ = 0 (every sphere
is free of bending load: docs/physics-effects.md); the two loads differ at second order in the
deformation. The steady D12 read from the published time series (digitised curves collected in the
Basilisk sandbox of D. Huet, `tests/lagrangian_caps/data/bending_shear/`): Pozrikidis 2001 ≈ 0.143,
Le 2010 ≈ 0.146, Zhu & Brandt 2015 ≈ 0.154 — a 7 % spread between the methods. Run with both bending
references (``flat``: H₀ = 0; ``sphere``: H₀ = 1/a, Pozrikidis's), without bending, and with the other
reading of the parameters (Ca and k_b over G_s without the factor 3), to show which one the published
value belongs to.

    python benchmarks/bending_shear.py --nodes 642,2562 --json bending_shear.json    # ~15 min
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import capsulekit as ck

PUBLISHED = {"Pozrikidis 2001": 0.143, "Le 2010": 0.146, "Zhu & Brandt 2015": 0.154}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--nodes", default="642", help="Comma-separated resolutions (642,2562).")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    rows = []
    cases = [("E_s = 3 G_s (the issue's)", 0.15, 0.0, "flat"), ("E_s = 3 G_s (the issue's)", 0.15, 0.1125, "flat"),
             ("E_s = 3 G_s (the issue's)", 0.15, 0.1125, "sphere"), ("E_s read as G_s", 0.05, 0.0375, "flat")]
    for nodes in (int(n) for n in args.nodes.split(",")):
        for reading, ca, bending, reference in cases:
            t0 = time.perf_counter()
            sim = ck.Simulation(law=ck.get_law("nh"), flow=ck.SimpleShear(), size_ratio=1.0, capillary_number=ca,
                                nodes=nodes, bending_modulus=bending, bending_reference=reference)
            s = sim.run().summary()
            row = {"reading": reading, "ca": ca, "bending_modulus": bending, "bending_reference": reference,
                   "nodes": nodes, "D12": s["D12"], "angle_deg": s["angle_deg"], "outcome": s["outcome"],
                   "time": s["time"], "seconds": time.perf_counter() - t0}
            rows.append(row)
            print(f"{reading}: Ca {ca:g}, k_b {bending:g} ({reference}), {nodes} nodes: D12 {s['D12']:.4f}, angle "
                  f"{s['angle_deg']:.1f}° ({s['outcome']} at γ̇t {s['time']:.1f}, {row['seconds']:.0f} s)", flush=True)
    print("published (steady D12): " + ", ".join(f"{k} {v}" for k, v in PUBLISHED.items()))
    if args.json:
        args.json.write_text(json.dumps({"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
                                         "published": PUBLISHED, "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
