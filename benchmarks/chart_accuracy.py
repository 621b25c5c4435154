"""Accuracy of a chart file: leave-one-out interpolation errors, continued cases against runs from rest,
and the resolution error against one resolution finer (charts issue, "Accuracy").

For every chart in FILE:
1. leave-one-out errors of L/ℓ, L_p/ℓ, a_app/ℓ and v_o/V (:mod:`capsulekit.charts.accuracy`);
2. at ``--samples`` steady cases spread over the chart that were continued from a neighbour, the same
   case run from rest: the differences, and the evaluations and seconds of each (one process);
3. at the same cases, one resolution finer (2n − 1 meridian nodes, or the next icosphere), from rest:
   the chart's resolution error per observable (largest |Δ|), stored with ``--store`` in the chart's
   attribute ``resolution_error`` (JSON: observable → largest absolute error, and the finer nodes),
   which the inverse can carry. ``--no-finer`` skips it (a 3D chart's finer mesh, 10 242 nodes, costs
   some 20× a run here).

How long: the tube charts at 33 nodes, 6 samples: about 3 minutes (the 65-node runs dominate).

    python benchmarks/chart_accuracy.py capsulekit/charts/data/shipped.h5 --json accuracy.json --store
    python benchmarks/chart_accuracy.py FILE --chart KEY --json one.json   # one chart (run two at once)
    python benchmarks/chart_accuracy.py FILE --chart KEY --no-finer --points 0.95:0.15,1.05:0.4   # chosen points
"""

from __future__ import annotations

import argparse
import json
import os
import time
import uuid
from dataclasses import replace
from pathlib import Path

import h5py
import numpy as np

from capsulekit.charts import ChartSpec, read_charts, run_case
from capsulekit.charts.accuracy import error_table
from capsulekit.charts.chart import Chart

COMPARED = ("L", "Lp", "a_app", "vo_over_V")


def spec_of(chart: Chart) -> ChartSpec:
    a = chart.attrs
    law_parameters = {k: v for k, v in a["law_parameters"].items() if k != "shear_modulus"}
    return ChartSpec(law=a["law"], law_parameters=law_parameters, geometry=a["geometry"],
                     size_ratios=tuple(chart.size_ratios), capillary_numbers=tuple(chart.capillary_numbers),
                     solver=a["solver"], nodes=int(a["nodes"]), width_over_depth=float(a["width_over_depth"]),
                     bending_modulus=float(a["bending_modulus"]), max_time=float(a["max_time"]),
                     area_tolerance=float(a["area_tolerance"]))


def spread_sample(chart: Chart, count: int) -> list[tuple[int, int]]:
    """``count`` continued steady cases spread over the chart (evenly through its list of them)."""
    cases = [(i, j) for i in range(len(chart.size_ratios)) for j in range(len(chart.capillary_numbers))
             if chart.steady[i, j] and chart.data["start"][i, j][0] >= 0]
    picks = np.linspace(0, len(cases) - 1, min(count, len(cases))).round().astype(int)
    return [cases[k] for k in picks]


def grid_points(chart: Chart, text: str) -> list[tuple[int, int]]:
    """The grid indices of ``A:CA,A:CA,...`` (grid values of the chart)."""
    out = []
    for item in text.split(","):
        a, ca = (float(v) for v in item.split(":"))
        i, j = np.flatnonzero(np.isclose(chart.size_ratios, a)), np.flatnonzero(np.isclose(chart.capillary_numbers, ca))
        if not (i.size and j.size):
            raise SystemExit(f"--points: ({a:g}, {ca:g}) is not a grid point of {chart.key}")
        out.append((int(i[0]), int(j[0])))
    return out


def compare(chart: Chart, samples: int, finer_runs: bool = True, points: str | None = None) -> dict:
    spec = spec_of(chart)
    finer = replace(spec, nodes=2 * spec.nodes - 1 if spec.solver == "axisymmetric" else 4 * spec.nodes - 6)
    rows, resolution = [], dict.fromkeys(COMPARED, 0.0)
    for i, j in (spread_sample(chart, samples) if points is None else grid_points(chart, points)):
        t0 = time.perf_counter()
        rest = run_case(spec, (i, j))
        fine = run_case(finer, (i, j)) if finer_runs else None
        row = {"size_ratio": float(chart.size_ratios[i]), "ca": float(chart.capillary_numbers[j]),
               "rest_outcome": rest.outcome, "continued_evaluations": int(chart.data["evaluations"][i, j]),
               "continued_s": float(chart.data["wall_time_s"][i, j]), "rest_evaluations": rest.evaluations,
               "rest_s": rest.wall_time_s, "finer_outcome": fine.outcome if fine else None,
               "seconds": time.perf_counter() - t0}
        for name in COMPARED:
            stored = float(chart.observables[name][i, j])
            row[f"d_{name}"] = stored - rest.observables[name]
            row[f"res_{name}"] = stored - fine.observables[name] if fine else float("nan")
            row[f"rel_{name}"] = row[f"d_{name}"] / rest.observables[name] if name != "Lp" else row["d_Lp"]
            if fine is not None and fine.steady:
                resolution[name] = max(resolution[name], abs(row[f"res_{name}"]))
        rows.append(row)
    if not finer_runs:
        return {"continuation": rows}
    return {"continuation": rows, "resolution_error": {**resolution, "finer_nodes": finer.nodes}}


def store_resolution_error(path: Path, key: str, error: dict) -> None:
    """Write ``error`` into the chart's attribute ``resolution_error``, replacing the file atomically."""
    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex[:8]}.tmp")
    tmp.write_bytes(path.read_bytes())
    with h5py.File(tmp, "r+") as f:
        f["charts"][key].attrs["resolution_error"] = json.dumps(error)
    os.replace(tmp, path)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("file", type=Path)
    parser.add_argument("--samples", type=int, default=6)
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--store", action="store_true", help="store the resolution error in the file")
    parser.add_argument("--chart", default=None, help="only this chart (its key; default: every chart)")
    parser.add_argument("--no-finer", action="store_true", help="skip the runs one resolution finer")
    parser.add_argument("--points", default=None, help="these grid points A:CA,... instead of --samples spread ones")
    args = parser.parse_args()
    if args.store and args.no_finer:
        parser.error("--store needs the finer runs")
    report = {}
    for chart in read_charts(args.file):
        if args.chart is not None and chart.key != args.chart:
            continue
        entry = {"describe": chart.describe(), "leave_one_out": error_table(chart),
                 **compare(chart, args.samples, not args.no_finer, args.points)}
        report[chart.key] = entry
        print(f"## {chart.key}: {entry['describe']}")
        for name, row in entry["leave_one_out"].items():
            print(f"  leave-one-out {name}: along Ca max {row['ca']['max']:.2e} rms {row['ca']['rms']:.2e}; "
                  f"along a/ℓ max {row['a']['max']:.2e} rms {row['a']['rms']:.2e} ({'ℓ' if name == 'Lp' else 'rel.'})")
        for r in entry["continuation"]:
            print(f"  a/ℓ {r['size_ratio']:g} Ca {r['ca']:g}: continued − rest dL/L {r['rel_L']:+.2e} "
                  f"dLp {r['d_Lp']:+.4f} dvo/vo {r['rel_vo_over_V']:+.2e}; evaluations {r['continued_evaluations']} "
                  f"vs {r['rest_evaluations']} from rest ({r['continued_s']:.1f} s vs {r['rest_s']:.1f} s); "
                  + (f"vs finer: dL {r['res_L']:+.4f} dLp {r['res_Lp']:+.4f} dvo {r['res_vo_over_V']:+.4f}"
                     if r["finer_outcome"] else ""))
        if "resolution_error" in entry:
            print(f"  resolution error (largest |chart − finer|): {entry['resolution_error']}")
        if args.store:
            store_resolution_error(args.file, chart.key, entry["resolution_error"])
    if args.json:
        args.json.write_text(json.dumps(report, indent=2, default=float))


if __name__ == "__main__":
    main()
