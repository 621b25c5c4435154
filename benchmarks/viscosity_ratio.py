"""Viscosity ratio λ ≠ 1 (channel-physics issue): an NH capsule in simple shear and in the square channel
at λ = 0.2, 1 and 5 — the steady D12 and inclination in shear, the steady observables in the channel
(unchanged by λ: paper §III D) and the time to reach them, with the cost of each run.

References. Small deformation (Barthès-Biesel & Rallison 1981, J. Fluid Mech. 113; Regazzi & Leonetti 2026,
arXiv:2602.15626): D12 = (25/12) Ca at leading order for every λ, the inclination below 45° by an amount
growing with λ at the next order. Large deformation (Foessel, Walter, Salsac & Barthès-Biesel 2011,
J. Fluid Mech. 672, 477): a viscous interior (λ > 1) lowers the steady deformation and the inclination;
λ < 1 changes them little. The exact drop solutions the operator is tested against are in
tests/test_viscosity_ratio.py.

    python benchmarks/viscosity_ratio.py --nodes 642 --json viscosity_ratio.json

Measured 2026-12-17 beside a two-worker chart build: the six shear runs 5 minutes, the three 642-node
channel runs 16 minutes (548 + 53 + 335 s), the 162-node ones 8 minutes.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import capsulekit as ck


def run(sim: ck.Simulation) -> dict:
    t0 = time.perf_counter()
    s = sim.run().summary()
    s["seconds"] = time.perf_counter() - t0
    return s


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--nodes", type=int, default=642)
    parser.add_argument("--ratios", default="0.2,1,5")
    parser.add_argument("--shear-ca", default="0.15,0.3")
    parser.add_argument("--channel", default="0.9,0.05", help="a/ℓ,Ca of the square-channel case ('' for none).")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    ratios = [float(v) for v in args.ratios.split(",")]
    rows = []

    def keep(row: dict) -> None:
        rows.append(row)
        if args.json:
            args.json.write_text(json.dumps({"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
                                             "nodes": args.nodes, "rows": rows}, indent=1))

    law = ck.get_law("nh")
    for ca in (float(v) for v in args.shear_ca.split(",") if v):
        for lam in ratios:
            s = run(ck.Simulation(law=law, flow=ck.SimpleShear(), size_ratio=1.0, capillary_number=ca,
                                  nodes=args.nodes, viscosity_ratio=lam))
            keep({"flow": "shear", "ca": ca, "lambda": lam, "D12": s["D12"], "angle_deg": s["angle_deg"],
                  "outcome": s["outcome"], "time": s["time"], "steps": s.get("steps"), "seconds": s["seconds"]})
            print(f"shear Ca {ca:g} λ {lam:g}: D12 {s['D12']:.4f} (25/12 Ca = {25 / 12 * ca:.4f}), angle "
                  f"{s['angle_deg']:.2f}°, {s['outcome']} at γ̇t {s['time']:.2f}, {s['seconds']:.0f} s", flush=True)
    if args.channel:
        a, ca = (float(v) for v in args.channel.split(","))
        for lam in ratios:
            s = run(ck.Simulation(law=law, flow=ck.SquareChannel(), size_ratio=a, capillary_number=ca,
                                  nodes=args.nodes, viscosity_ratio=lam))
            keep({"flow": "square", "size_ratio": a, "ca": ca, "lambda": lam,
                  **{k: s[k] for k in ("L", "Lp", "a_app", "vo_over_V", "outcome", "time")},
                  "steps": s.get("steps"), "seconds": s["seconds"]})
            print(f"square a/ℓ {a:g} Ca {ca:g} λ {lam:g}: L {s['L']:.5f} Lp {s['Lp']:.5f} v_o/V "
                  f"{s['vo_over_V']:.5f}, {s['outcome']} at t {s['time']:.2f}, {s['seconds']:.0f} s", flush=True)


if __name__ == "__main__":
    main()
