"""A settling capsule in the square channel: where the deformability-induced lift toward the axis balances
its weight (channel-physics issue, "sedimentation"; docs/physics-effects.md).

NH capsule a/ℓ = 0.5, Ca = 0.05, gravity along x (the depth h, the microscope's line of sight) with the
Stokes settling velocity U_s = 0.01 V, started on the axis and, for the bracket, at x = 0.35ℓ; full 0.1ℓ
wall (no symmetry), 642 nodes, run to t = 12 ℓ/V (no steady stop: the position, not the shape, is the
question). The centroid's x(t) is fitted with x_eq + (x_0 − x_eq) e^{−t/τ} over t ≥ 2; two starts on
either side of the equilibrium, if it exists, bracket it.

    python benchmarks/sedimentation_position.py --json sedimentation.json

Not run yet (2026-12-17): from off_centre.py's 266 s for 4 ℓ/V at these settings, expect roughly 15
minutes a start on idle cores.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from scipy.optimize import curve_fit

import capsulekit as ck
from capsulekit.dynamics import StopCriteria


def approach(t0: float, x0: float):
    """x(t) = x_eq + (x0 − x_eq) e^{−(t − t0)/τ}, as a function of (t, x_eq, τ)."""
    return lambda t, x_eq, tau: x_eq + (x0 - x_eq) * np.exp(-(t - t0) / tau)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--starts", default="0,0.35", help="Start offsets x/ℓ, comma-separated.")
    parser.add_argument("--settling", type=float, default=0.01)
    parser.add_argument("--ca", type=float, default=0.05)
    parser.add_argument("--time", type=float, default=12.0)
    parser.add_argument("--nodes", type=int, default=642)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    rows = []
    for x0 in (float(v) for v in args.starts.split(",")):
        sim = ck.Simulation(law=ck.get_law("nh"), flow=ck.SquareChannel(), size_ratio=0.5, capillary_number=args.ca,
                            nodes=args.nodes, offset=(x0, 0.0), settling=(args.settling, 0.0),
                            criteria=StopCriteria(speed_tolerance=None, min_time=args.time, max_time=args.time))
        t0 = time.perf_counter()
        result = sim.run()
        s = result.summary()
        h = result.run.history
        t, x = np.asarray(h.time), np.asarray(h.centroid_x)
        late = t >= 2.0
        try:
            (x_eq, tau), _ = curve_fit(approach(t[late][0], x[late][0]), t[late], x[late], p0=(x[-1], 3.0),
                                       maxfev=5000)
        except RuntimeError:
            x_eq, tau = float("nan"), float("nan")
        row = {"start_x": x0, "settling": args.settling, "ca": args.ca, "final_x": float(x[-1]),
               "migration_x": s["migration_x"], "fitted_x_eq": float(x_eq), "fitted_tau": float(tau),
               "vo_over_V": s["vo_over_V"], "seconds": time.perf_counter() - t0,
               "x_at": {f"{tt:g}": float(np.interp(tt, t, x)) for tt in range(0, int(args.time) + 1, 2)}}
        rows.append(row)
        print(json.dumps(row), flush=True)
        if args.json:
            args.json.write_text(json.dumps({"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
                                             "nodes": args.nodes, "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
