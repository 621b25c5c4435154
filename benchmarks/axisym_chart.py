"""Benchmark A1: one axisymmetric steady state, and a full NH circular-tube chart (axisymmetric issue).

Measures, in one process on this machine:
1. the wall-clock time of one steady state (NH, a/R = 0.9, Ca = 0.05, default 33 meridian nodes),
   median of 3, against the target of 5 s;
2. a chart: NH steady states on the grid a/ℓ = 0.8, 0.9, 1.0, 1.1, 1.2 × Ca = 0.01 … 0.2 (10 values),
   every case through ``capsulekit.Simulation`` with the axisymmetric solver, as a chart builder would
   call it: total time (target: 5 minutes), how many were steady, and L/ℓ, L_p/ℓ, v_o/V of each;
3. optionally (``--baseline-3d``) the same case as (1) by the 3D solver at 642 nodes, for the ratio.

How long: about 2–4 minutes (the chart); the 3D baseline adds several minutes.

    python benchmarks/axisym_chart.py [--json FILE] [--baseline-3d]
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time

import numpy as np

import capsulekit as ck
from capsulekit.axisym import AxisymmetricSolver
from capsulekit.errors import ConvergenceError

SIZES = (0.8, 0.9, 1.0, 1.1, 1.2)
CAPILLARY_NUMBERS = tuple(np.round(np.geomspace(0.01, 0.2, 10), 4))


def steady_state(size_ratio: float, ca: float, **kwargs) -> tuple[dict, float]:
    sim = ck.Simulation(ck.get_law("nh"), ck.CircularChannel(), size_ratio, ca, **kwargs)
    t0 = time.perf_counter()
    try:
        summary = sim.run().summary()
    except ConvergenceError as err:
        summary = {"steady": False, "reason": f"run failed: {err}"}
    return summary, time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", default=None)
    parser.add_argument("--baseline-3d", action="store_true")
    args = parser.parse_args()
    axi = AxisymmetricSolver()
    out: dict = {"machine": platform.node(), "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}

    times = [steady_state(0.9, 0.05, solver=axi)[1] for _ in range(3)]
    out["one_steady_state_s"] = statistics.median(times)
    print(f"one steady state (NH, a/R 0.9, Ca 0.05, 33 nodes): {out['one_steady_state_s']:.2f} s (median of 3)")

    t0, rows = time.perf_counter(), []
    for a in SIZES:
        for ca in CAPILLARY_NUMBERS:
            s, seconds = steady_state(a, float(ca), solver=axi)
            rows.append({"size_ratio": a, "capillary_number": float(ca), "steady": s["steady"],
                         "L": s.get("L"), "Lp": s.get("Lp"), "vo_over_V": s.get("vo_over_V"),
                         "seconds": seconds, "reason": s["reason"][:80]})
            print(f"a/ℓ {a:.1f} Ca {ca:<7g} {'steady' if s['steady'] else 'NOT   '} "
                  f"L {s.get('L', float('nan')):.3f} Lp {s.get('Lp', float('nan')):.3f} "
                  f"vo {s.get('vo_over_V', float('nan')):.4f} {seconds:5.1f} s", flush=True)
    out["chart_s"] = time.perf_counter() - t0
    out["chart_cases"], out["chart_steady"] = len(rows), sum(r["steady"] for r in rows)
    out["chart"] = rows
    print(f"chart: {len(rows)} cases ({out['chart_steady']} steady) in {out['chart_s']:.0f} s")

    if args.baseline_3d:
        s, seconds = steady_state(0.9, 0.05, nodes=642)
        out["baseline_3d_642_s"], out["baseline_3d_summary"] = seconds, {k: s.get(k) for k in ("L", "Lp", "vo_over_V")}
        print(f"3D, 642 nodes, same case: {seconds:.0f} s, {seconds / out['one_steady_state_s']:.0f}x the axisymmetric")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=2)


if __name__ == "__main__":
    main()
