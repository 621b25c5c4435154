"""Prestress in both solvers: the 3D solver against the axisymmetric one in the tube (membrane-physics
issue, "Prestress": within 1 % on L and v_o for α = 0.02 and 0.05).

NH, a/ℓ = 0.9, Ca = 0.05 in a tube of radius ℓ, from rest, each solver's default settings (3D: 2562
nodes, mirror-reduced 0.1ℓ wall, RKC2; axisymmetric: tension-field membrane, 65 meridian nodes, the
reference resolution of docs/validation.md's cross-check) and the default steady criterion. α = 0 is
run too: the base model's own 3D–axisymmetric difference at this point (docs/validation.md: L −0.17 %,
v_o −0.58 %) is the yardstick the prestressed differences are read against.

    python benchmarks/prestress_crosscheck.py --json prestress_crosscheck.json   # ~10 min on 2 idle cores
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import capsulekit as ck
from capsulekit.axisym import AxisymmetricSolver

COMPARED = ("L", "Lp", "a_app", "vo_over_V")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--alphas", default="0,0.02,0.05")
    parser.add_argument("--size-ratio", type=float, default=0.9)
    parser.add_argument("--ca", type=float, default=0.05)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    rows = []
    for alpha in (float(a) for a in args.alphas.split(",")):
        out = {"prestress": alpha}
        for method, kwargs in (("axisymmetric", {"solver": AxisymmetricSolver(), "nodes": 65}), ("3d", {})):
            t0 = time.perf_counter()
            sim = ck.Simulation(law=ck.get_law("nh"), flow=ck.CircularChannel(), size_ratio=args.size_ratio,
                                capillary_number=args.ca, prestress=alpha, **kwargs)
            s = sim.run().summary()
            out[method] = {**{k: s[k] for k in COMPARED}, "outcome": s["outcome"], "seconds": time.perf_counter() - t0,
                           "evaluations": s["velocity_evaluations"]}
            print(f"α {alpha:g} {method}: " + ", ".join(f"{k} {s[k]:.4f}" for k in COMPARED)
                  + f" ({s['outcome']}, {out[method]['seconds']:.0f} s)", flush=True)
        out["difference"] = {"L_percent": 100 * (out["3d"]["L"] / out["axisymmetric"]["L"] - 1),
                             "vo_percent": 100 * (out["3d"]["vo_over_V"] / out["axisymmetric"]["vo_over_V"] - 1),
                             "Lp": out["3d"]["Lp"] - out["axisymmetric"]["Lp"]}
        print(f"  3D − axisymmetric: L {out['difference']['L_percent']:+.2f} %, v_o {out['difference']['vo_percent']:+.2f} %, "
              f"L_p {out['difference']['Lp']:+.4f}ℓ", flush=True)
        rows.append(out)
    if args.json:
        args.json.write_text(json.dumps({"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
                                         "size_ratio": args.size_ratio, "ca": args.ca, "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
