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

With ``--bisect``, instead, each row of ``--size-ratios`` has its onset bracketed: the Ca between its
last convex node and its first parachute node halved ``--steps`` times, each case run from the convex
node's stored shape (the convex branch continued up in Ca, as a chart's build meets it) and called a
parachute when its L_p > 0; rows on two processes.

How to run (the square NH chart's row a/ℓ 1.0, from the dense 15 × 18 chart of
``benchmarks/chart_density.py``; two processes, a pair of runs 2–7 minutes on the idle 2-core machine)
    python benchmarks/onset_states.py dense.h5 --key nh-square-3d-n2562-bf845d31 --size-ratio 1.0 \\
        --between 0.01,0.015 --ca 0.0115,0.0125,0.0135 --tolerance 1e-6 --json onset-1e-6.json
    python benchmarks/onset_states.py dense.h5 --key nh-square-3d-n2562-bf845d31 --size-ratio 1.0 \\
        --between 0.01,0.015 --ca 0.0125 --tolerance 1e-7 --speed-tolerance 0.002 --max-time 60
    python benchmarks/onset_states.py capsulekit/charts/data/shipped.h5 --key nh-square-3d-n2562-bf845d31 \
        --bisect --size-ratios 0.95,1.0,1.05,1.1,1.15,1.2 --tolerance 1e-6 --json onset-curve.json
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


def onset_bracket(job: tuple) -> dict:
    """One row's onset bracket (module docstring, ``--bisect``): the runs, and the last convex and first
    parachute Ca."""
    chart, size_ratio, tolerance, steps = job
    i = grid_node(chart, size_ratio, float(chart.capillary_numbers[0]))[0]
    depth = np.where(chart.steady[i], chart.observables["Lp"][i], np.nan)
    convex = np.flatnonzero(depth == 0)
    above = [j for j in np.flatnonzero(depth > 0) if convex.size and j > convex[0]]
    if not convex.size or not above:
        return {"a": size_ratio, "bracket": None, "runs": [], "why": "no convex node below a parachute node"}
    low_j = max(j for j in convex if j < above[0])
    low, high = float(chart.capillary_numbers[low_j]), float(chart.capillary_numbers[above[0]])
    spec, start = spec_of(chart), np.asarray(chart.data["shape"][i, low_j])
    runs = []
    for _ in range(steps):
        ca = 0.5 * (low + high)
        run = {"ca": ca, **run_from((spec, size_ratio, ca, start, tolerance, None, 40.0))}
        runs.append(run)
        print(json.dumps({"a": size_ratio, **run}), flush=True)
        if run["outcome"] != "steady":
            break
        low, high = (low, ca) if run["Lp"] > 0 else (ca, high)
    return {"a": size_ratio, "bracket": [low, high], "runs": runs}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("chart", type=Path)
    parser.add_argument("--key", required=True)
    parser.add_argument("--size-ratio", type=float, default=None)
    parser.add_argument("--between", default=None, help="CA_CONVEX,CA_PARACHUTE: the row's two nodes to start from.")
    parser.add_argument("--ca", default=None, help="Comma-separated Ca between them.")
    parser.add_argument("--bisect", action="store_true", help="Bracket the onset of each row of --size-ratios.")
    parser.add_argument("--size-ratios", default=None, help="Comma-separated a/ℓ rows for --bisect.")
    parser.add_argument("--steps", type=int, default=3, help="--bisect's halvings of each row's bracket.")
    parser.add_argument("--tolerance", type=float, default=1e-6, help="Area tolerance over one ℓ/V.")
    parser.add_argument("--speed-tolerance", type=float, default=None,
                        help="Largest node speed [V] (default: the chart's runs' criterion).")
    parser.add_argument("--max-time", type=float, default=40.0, help="Run length limit [ℓ/V].")
    parser.add_argument("--bending-modulus", type=float, default=0.0, help="k_b/(G_s ℓ²).")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    chart = chart_in(args.chart, args.key)
    if args.bisect:
        if not args.size_ratios:
            raise SystemExit("--bisect takes --size-ratios A,A,...")
        jobs = [(chart, float(a), args.tolerance, args.steps) for a in args.size_ratios.split(",")]
        with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as pool:
            rows = list(pool.map(onset_bracket, jobs))
        for row in rows:
            print(f"a/ℓ {row['a']:g}: onset between Ca {row['bracket']}", flush=True)
        if args.json:
            args.json.write_text(json.dumps({"chart": args.key, "tolerance": args.tolerance, "rows": rows}, indent=1))
        return
    if args.size_ratio is None or not args.between or not args.ca:
        raise SystemExit("give --size-ratio, --between and --ca (or --bisect with --size-ratios)")
    between = tuple(float(x) for x in args.between.split(","))
    if len(between) != 2:
        raise SystemExit("--between takes two Ca: the convex node's and the parachute node's")
    report = {"chart": args.key, "tolerance": args.tolerance, "speed_tolerance": args.speed_tolerance,
              "max_time": args.max_time, "bending_modulus": args.bending_modulus,
              "runs": onset_states(chart, args.size_ratio, between,
                                   sorted(float(x) for x in args.ca.split(",")), tolerance=args.tolerance,
                                   speed=args.speed_tolerance, max_time=args.max_time,
                                   bending_modulus=args.bending_modulus)}
    if args.json:
        args.json.write_text(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
