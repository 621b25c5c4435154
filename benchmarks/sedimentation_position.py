"""Where a settling capsule sits across the square channel: the lift toward the axis against its weight
(channel-physics issue, "sedimentation"; docs/physics-effects.md).

A capsule held at a depth x off the axis (``Simulation(hold_offset=True)``: its lateral velocity
subtracted, so its shape settles to that of a capsule passing x while it migrates) reports the lateral
velocity it has there. Without weight that is the deformability-induced lift u_lift(x) (toward the axis:
negative for x > 0); with a Stokes settling velocity U_s along +x it is u_lift(x) + u_weight(x), and the
capsule's steady position across the channel is the x where the sum vanishes — stable if it falls
through zero as x grows. The held runs replace a free run's slow approach (about 12 ℓ/V per start, the
first version of this script) by a few runs to a settled shape, and give the lift curve too.

NH capsule a/ℓ = 0.5, gravity along x (the depth h, the microscope's line of sight), full 0.1ℓ wall (no
symmetry), 642 nodes; held at ``--positions`` x/ℓ with and without the weight ``--settling`` U_s/V; each
run to the off-centre steady criterion (area within 1e-4 over 1 ℓ/V, no node-speed condition) or
``--time`` ℓ/V. The equilibrium is the root of the linear interpolant of the weighted curve.

    python benchmarks/sedimentation_position.py --positions 0.1,0.2,0.3 --json sedimentation.json  # 13 min on 2 cores
"""

from __future__ import annotations

import argparse
import json
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

import capsulekit as ck


def held(args: tuple[float, float, float, int, float]) -> dict:
    """One capsule held at depth x with settling velocity u_s: its lateral velocity there."""
    x, u_s, ca, nodes, max_time = args
    t0 = time.perf_counter()
    sim = ck.Simulation(law=ck.get_law("nh"), flow=ck.SquareChannel(), size_ratio=0.5, capillary_number=ca,
                        nodes=nodes, offset=(x, 0.0), settling=(u_s, 0.0), hold_offset=True,
                        criteria=ck.StopCriteria(speed_tolerance=None, max_time=max_time))
    s = sim.run().summary()
    row = {"x": x, "settling": u_s, "ca": ca, "outcome": s["outcome"], "time": s["time"],
           "lateral_x": s["migration_x"], "lateral_y": s["migration_y"], "vo_over_V": s["vo_over_V"],
           "L": s["L"], "a_app": s["a_app"], "seconds": time.perf_counter() - t0}
    print(json.dumps(row), flush=True)
    return row


def equilibrium(xs: list[float], u: list[float]) -> dict:
    """The root of the piecewise-linear u(x), and its stability (du/dx < 0), or None where u keeps a sign."""
    for k in range(len(xs) - 1):
        if u[k] == 0 or u[k] * u[k + 1] < 0:
            x_eq = xs[k] - u[k] * (xs[k + 1] - xs[k]) / (u[k + 1] - u[k])
            return {"x_eq": float(x_eq), "stable": bool(u[k + 1] < u[k]), "bracket": [xs[k], xs[k + 1]]}
    return {"x_eq": None, "sign": float(np.sign(u[0]))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--positions", default="0.1,0.2,0.3,0.4", help="Held depths x/ℓ, comma-separated.")
    parser.add_argument("--settling", type=float, default=0.01)
    parser.add_argument("--ca", type=float, default=0.05)
    parser.add_argument("--time", type=float, default=8.0)
    parser.add_argument("--nodes", type=int, default=642)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    xs = [float(v) for v in args.positions.split(",")]
    jobs = [(x, u_s, args.ca, args.nodes, args.time) for u_s in (0.0, args.settling) for x in xs]
    with ProcessPoolExecutor(args.workers) as pool:
        rows = list(pool.map(held, jobs))
    lift = [r["lateral_x"] for r in rows if r["settling"] == 0.0]
    weighted = [r["lateral_x"] for r in rows if r["settling"] != 0.0]
    report = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "nodes": args.nodes, "ca": args.ca,
              "settling": args.settling, "rows": rows, "lift_equilibrium": equilibrium(xs, lift),
              "equilibrium": equilibrium(xs, weighted)}
    print(json.dumps({k: report[k] for k in ("lift_equilibrium", "equilibrium")}, indent=1))
    if args.json:
        args.json.write_text(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
