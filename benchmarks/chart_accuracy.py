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

A 3D chart's error is measured instead with ``--reference-3d`` (no runs from rest): at each sample its
stored steady state is continued (i) on its own mesh and wall to the tighter stop criterion
``--tolerance`` (the chart's *steady error*: its value against this), (ii) from there on a finer capsule
mesh (``--finer-nodes``, default the 4002-node geodesic sphere, 1.25× finer in edge length) and
(iii) on a finer wall (``--finer-wall``, default 0.08ℓ against the 0.1ℓ default); each refinement's
difference extrapolated to h → 0 at :data:`MESH_ORDER` and :data:`WALL_ORDER` (Richardson) and the two
errors added: the chart's *resolution error* against the continuum, per observable the largest over the
samples. ``--store`` writes both attributes, ``resolution_error`` and ``steady_error``; the inverse
carries the steady error always and the resolution error unless told the capsules share the charts'
resolution.

How long: the tube charts at 33 nodes, 6 samples: about 3 minutes (the 65-node runs dominate). A 3D
chart with ``--reference-3d``, 6 samples: some 30–40 minutes (the 4002-node runs dominate).

    python benchmarks/chart_accuracy.py capsulekit/charts/data/shipped.h5 --json accuracy.json --store
    python benchmarks/chart_accuracy.py FILE --chart KEY --json one.json   # one chart (run two at once)
    python benchmarks/chart_accuracy.py FILE --chart KEY --no-finer --points 0.95:0.15,1.05:0.4   # chosen points
    python benchmarks/chart_accuracy.py FILE --chart KEY --reference-3d --json square.json --store
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
import uuid
from dataclasses import replace
from pathlib import Path
from typing import cast

import h5py
import numpy as np

from capsulekit.charts import ChartSpec, read_charts, run_case
from capsulekit.charts.accuracy import error_table, extrapolated_error
from capsulekit.charts.chart import SHAPE, Chart
from capsulekit.geometry.channel_mesh import MESH_DEFAULTS
from capsulekit.geometry.shapes import sphere_of_nodes
from capsulekit.geometry.transfer import carried_onto

COMPARED = ("L", "Lp", "a_app", "vo_over_V")

MESH_ORDER = 2.0
"""Order of a 3D capsule mesh's error in its edge length (P1 elements; docs/validation.md, "Confined
capsule": the 2562-node error against 10 242 nodes 0.085 % on L where 642 nodes err by 0.49 %)."""

WALL_ORDER = 2.0
"""Order of the wall's error in its element size between 0.1 and 0.08ℓ (docs/validation.md, "Fixed-shape
cross-check": local order 2.2 there, the order-2 extrapolation within 0.11 % of the axisymmetric v_o/V)."""

TIGHT_TOLERANCE = 3e-5
"""The reference runs' area tolerance (the mismatch study's and the inverse twins': the chart's 1e-4
stops some cases before they settle to it)."""


def spec_of(chart: Chart) -> ChartSpec:
    """The chart's :class:`ChartSpec`, every physics attribute included; refused unless its key is the
    chart's (a member's prestress or depth offset dropped would run another chart's physics)."""
    a = chart.attrs
    law_parameters = {k: v for k, v in a["law_parameters"].items() if k != "shear_modulus"}
    spec = ChartSpec(law=a["law"], law_parameters=law_parameters, geometry=a["geometry"],
                     size_ratios=tuple(chart.size_ratios), capillary_numbers=tuple(chart.capillary_numbers),
                     solver=a["solver"], nodes=int(a["nodes"]), width_over_depth=float(a["width_over_depth"]),
                     bending_modulus=float(a["bending_modulus"]), max_time=float(a["max_time"]),
                     area_tolerance=float(a["area_tolerance"]), prestress=float(a.get("prestress", 0.0)),
                     depth_offset=float(a.get("depth_offset", 0.0)),
                     bending_reference=str(a.get("bending_reference", "flat")))
    if spec.key != chart.key:
        raise SystemExit(f"{chart.key}: its attributes rebuild the chart {spec.key}; not measured")
    return spec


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


def reference_3d(chart: Chart, cases: list[tuple[int, int]], nodes: int, wall: float,
                 tolerance: float = TIGHT_TOLERANCE) -> dict:
    """The 3D chart's steady and resolution errors at ``cases`` (module docstring, ``--reference-3d``)."""
    spec = spec_of(chart)
    if spec.solver != "3d":
        raise SystemExit(f"--reference-3d is for 3D charts; {chart.key} is {spec.solver}")
    tight = replace(spec, area_tolerance=tolerance)
    finer_mesh, finer_wall = replace(tight, nodes=nodes), replace(tight, wall_element_size=wall)
    mesh_ratio = math.sqrt((nodes - 2) / (cast(int, spec.nodes) - 2))  # edge length ∝ 1/f, N = 10 f² + 2
    wall_ratio = MESH_DEFAULTS["element_size"] / wall
    rows, steady, resolution = [], dict.fromkeys(COMPARED, 0.0), dict.fromkeys(COMPARED, 0.0)
    shapes = chart.values(SHAPE)
    for i, j in cases:
        a = float(chart.size_ratios[i])
        row: dict = {"size_ratio": a, "ca": float(chart.capillary_numbers[j])}
        t0 = time.perf_counter()
        settled = run_case(tight, (i, j), shapes[i, j], (i, j))
        row["tight"] = {"outcome": settled.outcome, "evaluations": settled.evaluations, "s": settled.wall_time_s}
        if not settled.steady:
            rows.append(row)
            continue
        start = carried_onto(sphere_of_nodes(cast(int, spec.nodes), a), cast(np.ndarray, settled.shape),
                             sphere_of_nodes(nodes, a))
        mesh = run_case(finer_mesh, (i, j), start, (i, j))
        walled = run_case(finer_wall, (i, j), settled.shape, (i, j))
        row["mesh"] = {"outcome": mesh.outcome, "evaluations": mesh.evaluations, "s": mesh.wall_time_s}
        row["wall"] = {"outcome": walled.outcome, "evaluations": walled.evaluations, "s": walled.wall_time_s}
        row["seconds"] = time.perf_counter() - t0
        for name in COMPARED:
            value = settled.observables[name]
            row[f"steady_{name}"] = float(chart.observables[name][i, j]) - value
            steady[name] = max(steady[name], abs(row[f"steady_{name}"]))
            if not (mesh.steady and walled.steady):
                continue
            row[f"mesh_{name}"] = float(extrapolated_error(value, mesh.observables[name], mesh_ratio, MESH_ORDER))
            row[f"wall_{name}"] = float(extrapolated_error(value, walled.observables[name], wall_ratio, WALL_ORDER))
            row[f"res_{name}"] = row[f"mesh_{name}"] + row[f"wall_{name}"]
            resolution[name] = max(resolution[name], abs(row[f"res_{name}"]))
        rows.append(row)
        print(f"  sample {len(rows)} of {len(cases)}: {json.dumps(row, default=float)}", flush=True)
    return {"reference": rows,
            "steady_error": {**steady, "area_tolerance": tolerance},
            "resolution_error": {**resolution, "finer_nodes": nodes, "finer_wall": wall,
                                 "mesh_order": MESH_ORDER, "wall_order": WALL_ORDER}}


def store_attributes(path: Path, key: str, attributes: dict) -> None:
    """Write each of ``attributes`` (JSON) into the chart's attributes, replacing the file atomically."""
    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex[:8]}.tmp")
    tmp.write_bytes(path.read_bytes())
    with h5py.File(tmp, "r+") as f:
        for name, value in attributes.items():
            f["charts"][key].attrs[name] = json.dumps(value)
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
    parser.add_argument("--reference-3d", action="store_true",
                        help="a 3D chart: its steady and resolution errors from continued finer runs (module docstring)")
    parser.add_argument("--finer-nodes", type=int, default=4002, help="--reference-3d: the finer capsule mesh")
    parser.add_argument("--finer-wall", type=float, default=0.08, help="--reference-3d: the finer wall [ℓ]")
    parser.add_argument("--tolerance", type=float, default=TIGHT_TOLERANCE, help="--reference-3d: area tolerance")
    args = parser.parse_args()
    if args.store and args.no_finer:
        parser.error("--store needs the finer runs")
    report = {}
    for chart in read_charts(args.file):
        if args.chart is not None and chart.key != args.chart:
            continue
        print(f"## {chart.key}: {chart.describe()}", flush=True)
        if args.reference_3d:
            cases = spread_sample(chart, args.samples) if args.points is None else grid_points(chart, args.points)
            entry = {"describe": chart.describe(),
                     **reference_3d(chart, cases, args.finer_nodes, args.finer_wall, args.tolerance)}
            report[chart.key] = entry
            for r in entry["reference"]:
                print(f"  a/ℓ {r['size_ratio']:g} Ca {r['ca']:g}: " + ", ".join(
                    f"{k} {r[k]:+.4f}" for k in r if k.startswith(("steady_", "mesh_", "wall_", "res_"))
                    and isinstance(r[k], float)))
            print(f"  steady error: {entry['steady_error']}\n  resolution error: {entry['resolution_error']}")
            attributes = {"resolution_error": entry["resolution_error"], "steady_error": entry["steady_error"]}
        else:
            entry = {"describe": chart.describe(), "leave_one_out": error_table(chart),
                     **compare(chart, args.samples, not args.no_finer, args.points)}
            report[chart.key] = entry
            _print_accuracy(entry)
            attributes = {"resolution_error": entry.get("resolution_error")}
        if args.store:
            store_attributes(args.file, chart.key, attributes)
        if args.json:
            args.json.write_text(json.dumps(report, indent=2, default=float))


def _print_accuracy(entry: dict) -> None:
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


if __name__ == "__main__":
    main()
