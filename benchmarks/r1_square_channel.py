"""Benchmark R1: square channel, NH, a/ℓ = 1.0, Ca = 0.05 (solver issue).

Measures, in one run and one process:
1. the cost of one velocity evaluation (fem load -> capsule and wall single layers -> u), median of 3;
2. wall-clock time to the steady state with the default solver (RKC2);
3. the paper's scheme (forward Euler at fixed Δt V/ℓ = 5e-5) timed over a fixed number of steps and
   extrapolated to the physical time that (2) needed; the speed-up is the ratio (3)/(2).

How long: minutes at 642 nodes; at 2562 nodes (the reference resolution) the steady-state run is
long on 2 cores — see docs/benchmarks.md for the measured numbers.

    python benchmarks/r1_square_channel.py --nodes 2562 --paper-steps 20
    python benchmarks/r1_square_channel.py --wall-element-size 0.2   # the paper's wall resolution
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np

import capsulekit as ck
from capsulekit.dynamics import FixedStepEuler, StopCriteria
from capsulekit.simulation import Simulation


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nodes", type=int, default=2562)
    parser.add_argument("--paper-steps", type=int, default=20)
    parser.add_argument("--max-time", type=float, default=40.0)
    parser.add_argument("--json", default=None)
    parser.add_argument("--wall-element-size", type=float, default=None,
                        help="wall element size over ℓ (default: the channel default, 0.1)")
    args = parser.parse_args()

    sim = Simulation(law=ck.get_law("nh"), flow=ck.SquareChannel(), size_ratio=1.0, capillary_number=0.05,
                     nodes=args.nodes, criteria=StopCriteria(max_time=args.max_time),
                     wall_element_size=args.wall_element_size)
    t0 = time.perf_counter()
    flow = sim.capsule_flow()
    setup = time.perf_counter() - t0
    x = sim.initial_mesh().points * [1.02, 1.02, 0.97]  # a loaded, non-trivial shape
    flow(x)  # JIT warm-up
    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        flow(x)
        times.append(time.perf_counter() - t0)
    one_eval = float(np.median(times))

    result = sim.run()
    summary = result.summary()
    steady_wall = summary["wall_time_s"]

    t0 = time.perf_counter()
    paper_run = FixedStepEuler(step=5e-5, max_steps=args.paper_steps).run(flow, sim.initial_mesh(), StopCriteria())
    per_step = (time.perf_counter() - t0) / paper_run.steps
    paper_total = per_step * summary["time"] / 5e-5

    report = {
        "case": "R1 square NH a/l=1.0 Ca=0.05", "nodes": args.nodes, "wall_nodes": flow.wall.mesh.n_points, "machine": platform.processor() or platform.machine(),
        "wall_setup_s": setup, "one_velocity_evaluation_s": one_eval,
        "steady": summary["steady"], "reason": summary["reason"], "physical_time": summary["time"],
        "steps": summary["steps"], "velocity_evaluations": summary["velocity_evaluations"],
        "to_steady_state_s": steady_wall, "paper_scheme_s_per_step": per_step,
        "paper_scheme_extrapolated_s": paper_total, "speedup": paper_total / steady_wall,
        "L": summary["L"], "Lp": summary["Lp"], "vo_over_V": summary["vo_over_V"],
    }
    print(json.dumps(report, indent=2))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(report, fh, indent=2)


if __name__ == "__main__":
    main()
