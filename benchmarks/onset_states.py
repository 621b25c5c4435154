"""Whether the steady state at the parachute's onset is unique: cases of one chart row between a convex
node and a parachute node, each run from both nodes' stored steady shapes to a tight stop criterion.

What it measures
    For each Ca of ``--ca`` (between the row's nodes ``--between CA_CONVEX,CA_PARACHUTE``), two runs of
    the chart's own case (law, channel, resolution) from the two stored shapes, to area tolerance
    ``--tolerance`` over one ℓ/V and, with ``--speed-tolerance``, a largest node speed below that many
    V. If the two end on the same state, the onset there is determined and only slow; if they end
    apart while both are stationary, the model has two steady states there, and the chart's value is
    the one its continuation reached. ``--bending-modulus`` runs the same with a Helfrich bending
    stiffness k_b/(G_s ℓ²) (physics.md §7), which the bending-free charts leave out.

How to run (the square NH chart's row a/ℓ 1.0, from the dense 15 × 18 chart of
``benchmarks/chart_density.py``; two processes, a pair of runs 2–7 minutes on the idle 2-core machine)
    python benchmarks/onset_states.py dense.h5 --key nh-square-3d-n2562-bf845d31 --size-ratio 1.0 \\
        --between 0.01,0.015 --ca 0.0115,0.0125,0.0135 --tolerance 1e-6 --json onset-1e-6.json
    python benchmarks/onset_states.py dense.h5 --key nh-square-3d-n2562-bf845d31 --size-ratio 1.0 \\
        --between 0.01,0.015 --ca 0.0125 --tolerance 1e-7 --speed-tolerance 0.002 --max-time 60
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np
from chart_accuracy import spec_of  # the sibling script's: a chart's own ChartSpec
from chart_density import chart_in, grid_node

from capsulekit.charts.accuracy import TABLE_NAMES
from capsulekit.geometry.mesh import SurfaceMesh


def run_from(job: tuple) -> dict:
    """One run of ``spec``'s case at (a/ℓ, Ca) from ``start`` (nodes over ℓ) to the criteria given, on
    one BLAS and numba thread: its outcome, length of run and observables."""
    import numba
    from threadpoolctl import threadpool_limits

    spec, size_ratio, ca, start, tolerance, speed, max_time = job
    sim = spec.simulation(size_ratio, ca)
    sim = replace(sim, criteria=replace(sim.criteria, area_tolerance=tolerance, max_time=max_time,
                                        **({"speed_tolerance": speed} if speed is not None else {})))
    with threadpool_limits(limits=1):
        numba.set_num_threads(1)
        result = sim.run(start=SurfaceMesh(start, sim.reference_mesh().triangles))
    summary = result.summary()
    return {"outcome": summary["outcome"], "reason": summary["reason"], "time": float(result.run.time),
            "evaluations": int(result.run.velocity_evaluations),
            "largest_speed": float(result.run.history.max_speed[-1]),
            **{n: float(summary[n]) for n in TABLE_NAMES}}


def onset_states(chart, size_ratio: float, between: tuple[float, float], capillary_numbers: list[float], *,
                 tolerance: float, speed: float | None = None, max_time: float = 40.0,
                 bending_modulus: float = 0.0) -> list[dict]:
    """For each Ca, the runs from the row's stored convex and parachute shapes (:func:`run_from`), and
    their difference per observable (parachute start − convex start), on two processes."""
    spec = replace(spec_of(chart), bending_modulus=bending_modulus)
    starts = {ca: np.asarray(chart.data["shape"][grid_node(chart, size_ratio, ca)]) for ca in between}
    jobs = [(spec, size_ratio, ca, starts[s], tolerance, speed, max_time) for ca in capillary_numbers for s in between]
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as pool:
        runs = list(pool.map(run_from, jobs))
    out = []
    for k, ca in enumerate(capillary_numbers):
        convex, parachute = runs[2 * k], runs[2 * k + 1]
        entry = {"a": size_ratio, "ca": ca, "from_convex": convex, "from_parachute": parachute,
                 "difference": {n: parachute[n] - convex[n] for n in TABLE_NAMES}}
        out.append(entry)
        print(json.dumps(entry), flush=True)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("chart", type=Path)
    parser.add_argument("--key", required=True)
    parser.add_argument("--size-ratio", type=float, required=True)
    parser.add_argument("--between", required=True, help="CA_CONVEX,CA_PARACHUTE: the row's two nodes to start from.")
    parser.add_argument("--ca", required=True, help="Comma-separated Ca between them.")
    parser.add_argument("--tolerance", type=float, default=1e-6, help="Area tolerance over one ℓ/V.")
    parser.add_argument("--speed-tolerance", type=float, default=None,
                        help="Largest node speed [V] (default: the chart's runs' criterion).")
    parser.add_argument("--max-time", type=float, default=40.0, help="Run length limit [ℓ/V].")
    parser.add_argument("--bending-modulus", type=float, default=0.0, help="k_b/(G_s ℓ²).")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    between = tuple(float(x) for x in args.between.split(","))
    if len(between) != 2:
        raise SystemExit("--between takes two Ca: the convex node's and the parachute node's")
    report = {"chart": args.key, "tolerance": args.tolerance, "speed_tolerance": args.speed_tolerance,
              "max_time": args.max_time, "bending_modulus": args.bending_modulus,
              "runs": onset_states(chart_in(args.chart, args.key), args.size_ratio, between,
                                   sorted(float(x) for x in args.ca.split(",")), tolerance=args.tolerance,
                                   speed=args.speed_tolerance, max_time=args.max_time,
                                   bending_modulus=args.bending_modulus)}
    if args.json:
        args.json.write_text(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
