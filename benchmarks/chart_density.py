"""How a chart's interpolation error falls when its grid is made denser: a chart and the same chart on
a finer grid (built by extending it: ``chart build`` with the finer grid and the coarse file's chart,
whose finished cases it keeps).

What it measures
    - the coarse chart at the dense chart's new steady cases, which are off its grid
      (:func:`~capsulekit.charts.accuracy.off_grid_errors`): its interpolation error at its own spacing,
      also by band (:func:`bands`: new rows or columns; the parachute's onset, the domain's edge, the
      interior);
    - the leave-one-out errors of both (:func:`~capsulekit.charts.accuracy.error_table`), the charts
      issue's measure: for the dense chart, leaving a row out leaves the coarse chart's spacing;
    - how well the error the inverse carries for the coarse chart (:func:`stated`: its one number per
      observable, and the one that varies over the chart, ``ChartTable.excess``) states those errors,
      also split between the cases in a cell that holds the parachute's onset
      (:func:`~capsulekit.charts.accuracy.onset_cells`, where that error is the leave-one-out over 2) and
      the rest;
    - with ``--twins DIR`` (the cached runs of ``benchmarks/inverse_square.py --shipped``), both charts
      at those runs off both grids, and the coarse chart's stated error there;
    - with ``--settle A,CA;A,CA``, the dense chart's case at each of those grid points run on to a tighter
      stop criterion (area tolerance 3e-5) from its stored state and from rest: whether a case is not
      settled, or the point has more than one steady state (where the parachute appears); with
      ``--no-rest``, from the stored state only (the stop criterion's error at those cases); ``--tolerance``
      another area tolerance;
    - with ``--settled F.json ...`` (such ``--no-rest`` runs' files), the coarse chart's leave-one-out at
      the parachute's onset and above it, as stored and with those cases settled.

How to run (the square NH chart with its a/ℓ step halved: 40 minutes for the build on two workers)
    python benchmarks/chart_density.py capsulekit/charts/data/shipped.h5 dense.h5 \
        --key nh-square-3d-n2562-bf845d31 --copy          # dense.h5: that chart alone, to extend
    capsulekit chart build --law nh --geometry square --size-ratios 0.85:1.2:0.025 \\
        --ca 0.005,0.01:0.15:0.01 --workers 2 --out dense.h5
    python benchmarks/chart_density.py capsulekit/charts/data/shipped.h5 dense.h5 \\
        --key nh-square-3d-n2562-bf845d31 --twins square-shipped/twins --json density.json
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

import h5py
import numpy as np
from chart_accuracy import spec_of  # the sibling script's: a chart's own ChartSpec

from capsulekit.charts import Chart, read_charts, run_case
from capsulekit.charts.accuracy import TABLE_NAMES, error_table, inside_domain, off_grid_errors, onset_cells
from capsulekit.inverse.analysis import table_for

SETTLED_TOLERANCE = 3e-5
"""The tighter area tolerance of ``--settle`` (the twins', and the charts' steady error's)."""


def new_cases(coarse: Chart, dense: Chart) -> list[dict]:
    """The dense chart's steady cases that are not on the coarse chart's grid, as runs."""
    runs = []
    for i, a in enumerate(dense.size_ratios):
        for j, ca in enumerate(dense.capillary_numbers):
            on_grid = np.isclose(coarse.size_ratios, a, rtol=0, atol=1e-9).any() and \
                np.isclose(coarse.capillary_numbers, ca, rtol=0, atol=1e-9).any()
            if dense.steady[i, j] and not on_grid:
                runs.append({"a": float(a), "ca": float(ca),
                             "observables": {k: float(dense.observables[k][i, j]) for k in TABLE_NAMES}})
    return runs


ONSET_CA = 0.03
"""Ca at or below which the square NH chart's parachute appears (the *onset* band of :func:`bands`)."""


def bands(coarse: Chart, dense: Chart, runs: list[dict]) -> dict[str, dict]:
    """The coarse chart at the new cases, split by where they are: on a new row or a new column, and
    *onset* (Ca ≤ :data:`ONSET_CA`), *edge* (the last two Ca steps of 0.01 before the dense row's
    largest steady Ca) or *interior* (the rest)."""
    def on(grid: np.ndarray, value: float) -> bool:
        return bool(np.isclose(grid, value, rtol=0, atol=1e-9).any())

    def band(r: dict) -> str:
        high = dense.row_ranges[int(np.flatnonzero(np.isclose(dense.size_ratios, r["a"], atol=1e-9))[0]), 1]
        return "onset" if r["ca"] <= ONSET_CA + 1e-9 else "edge" if r["ca"] > high - 0.02 + 1e-9 else "interior"

    groups = {"new rows": [r for r in runs if not on(coarse.size_ratios, r["a"])],
              "new columns": [r for r in runs if not on(coarse.capillary_numbers, r["ca"])]}
    for name in ("interior", "onset", "edge"):
        groups[f"new rows, {name}"] = [r for r in groups["new rows"] if band(r) == name]
    return {name: off_grid_errors(coarse, group) for name, group in groups.items()}


def stated(chart: Chart, runs: list[dict]) -> dict[str, dict]:
    """How well the chart's stated standard deviation (the inverse's, without the resolution error: the
    runs share the chart's mesh) describes its error at ``runs`` inside its domain: per observable, for
    the one number where smooth (``one``) and the error that varies over the chart (``local``), the share
    of runs whose error is within one standard deviation, the mean and largest squared error in standard
    deviations (z²), and the RMS standard deviation against the errors' RMS."""
    table = table_for(chart, resolution=False)
    inside = [r for r in runs if inside_domain(chart, r["a"], r["ca"])]
    out: dict[str, dict] = {}
    if not inside:  # a chart against itself (``--settle`` alone): no runs off its grid
        return out
    onset = np.array([bool(onset_cells(chart, r["a"], r["ca"])[0, 0]) for r in inside])
    for name in TABLE_NAMES:
        error = np.array([chart.interpolate(name, r["a"], r["ca"]) - r["observables"][name] for r in inside])
        local = np.array([float(table.error_at(name, np.array(r["a"]), np.array(r["ca"]))) for r in inside])
        out[name] = {"runs": len(inside), "rms_error": float(np.sqrt(np.mean(error**2)))}
        for label, sd, keep in (("one", np.full(len(inside), table.model_error[name]), slice(None)),
                                ("local", local, slice(None)), ("local, across the onset", local, onset),
                                ("local, elsewhere", local, ~onset)):
            z2 = (error[keep] / sd[keep]) ** 2
            out[name][label] = {"runs": int(z2.size)} if not z2.size else {
                "runs": int(z2.size), "within_1sd": float(np.mean(z2 <= 1)), "mean_z2": float(np.mean(z2)),
                "max_z2": float(np.max(z2)), "rms_sd": float(np.sqrt(np.mean(sd[keep] ** 2)))}
    return out


def settled_chart(chart: Chart, files: list[Path]) -> Chart:
    """``chart`` with the observables of the cases settled by earlier ``--settle --no-rest`` runs (their
    ``--json`` files) in place of the stored ones (in memory: the shapes and profiles stay)."""
    observables = {n: np.array(chart.observables[n], dtype=float) for n in TABLE_NAMES}
    for entry in (e for f in files for e in json.loads(f.read_text())["settled"]):
        if entry["continued"]["outcome"] == "steady":
            i, j = grid_node(chart, entry["a"], entry["ca"])
            for n in TABLE_NAMES:
                observables[n][i, j] = entry["continued"][n]
    return replace(chart, observables={**chart.observables, **observables})


def onset_leave_one_out(chart: Chart) -> dict[str, dict]:
    """The chart's leave-one-out error table (:func:`~capsulekit.charts.accuracy.error_table`) at Ca ≤
    :data:`ONSET_CA` and above."""
    onset = chart.capillary_numbers <= ONSET_CA + 1e-9
    return {"onset": error_table(chart, columns=onset), "above": error_table(chart, columns=~onset)}


def twin_runs(folder: Path, law: str) -> list[dict]:
    """The cached steady twins of ``law`` (and, for NH, the cross-law pairs, which are NH runs)."""
    files = sorted(folder.glob(f"{law}-[0-9][0-9].json")) + (sorted(folder.glob("pair-*.json")) if law == "nh" else [])
    return [t for t in (json.loads(f.read_text()) for f in files) if t["outcome"] == "steady"]


def copy_chart(source: Path, target: Path, key: str) -> None:
    """A new chart file ``target`` holding chart ``key`` of ``source`` alone, attributes included."""
    if target.exists():
        raise SystemExit(f"{target} exists: extend it, or remove it to copy again")
    with h5py.File(source) as f, h5py.File(target, "w") as g:
        g.attrs.update(f.attrs)
        g.create_group("charts").attrs.update(f["charts"].attrs)
        f.copy(f["charts"][key], g["charts"], name=key)


def settle(chart: Chart, points: list[tuple[float, float]], from_rest: bool = True,
           tolerance: float = SETTLED_TOLERANCE) -> list[dict]:
    """Each grid point's stored observables, and those of the same case run to area tolerance
    ``tolerance`` from its stored state and (``from_rest``) from rest, on two processes."""
    spec = replace(spec_of(chart), area_tolerance=tolerance)
    jobs = []
    for a, ca in points:
        i, j = grid_node(chart, a, ca)
        jobs += [(spec, (i, j), np.asarray(chart.data["shape"][i, j]))] + ([(spec, (i, j), None)] if from_rest else [])
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as pool:
        runs = list(pool.map(_run, jobs))
    out, per = [], 2 if from_rest else 1
    for k, (a, ca) in enumerate(points):
        i, j = jobs[per * k][1]
        entry = {"a": a, "ca": ca, "stored": {n: float(chart.observables[n][i, j]) for n in TABLE_NAMES}}
        for label, r in zip(("continued", "from_rest"), runs[per * k:per * (k + 1)], strict=False):
            entry[label] = {"outcome": r.outcome, "evaluations": r.evaluations, "time": r.time,
                            **{n: float(r.observables[n]) for n in TABLE_NAMES}}
        out.append(entry)
        print(json.dumps(entry), flush=True)
    return out


def grid_node(chart: Chart, size_ratio: float, capillary_number: float) -> tuple[int, int]:
    """The grid indices of the chart's node at (a/ℓ, Ca)."""
    return (int(np.flatnonzero(np.isclose(chart.size_ratios, size_ratio, atol=1e-9))[0]),
            int(np.flatnonzero(np.isclose(chart.capillary_numbers, capillary_number, atol=1e-9))[0]))


def _run(job):
    spec, index, shape = job
    return run_case(spec, index, shape)


def chart_in(path: Path, key: str) -> Chart:
    """Chart ``key`` of the file ``path`` (exits naming both if it is not there)."""
    found = [c for c in read_charts(path) if c.key == key]
    if not found:
        raise SystemExit(f"no chart {key} in {path}")
    return found[0]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("coarse", type=Path)
    parser.add_argument("dense", type=Path)
    parser.add_argument("--key", required=True, help="The chart's key, the same in both files.")
    parser.add_argument("--twins", type=Path, default=None, help="benchmarks/inverse_square.py's twins folder.")
    parser.add_argument("--settle", default=None, help="Grid points A,CA;A,CA of the dense chart to settle further.")
    parser.add_argument("--no-rest", action="store_true", help="--settle from the stored states only.")
    parser.add_argument("--tolerance", type=float, default=SETTLED_TOLERANCE, help="--settle's area tolerance.")
    parser.add_argument("--settled", type=Path, nargs="+", default=None,
                        help="Earlier --settle --no-rest JSON files: the coarse chart's leave-one-out at the onset "
                             "as stored and with those cases settled.")
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--copy", action="store_true", help="Only copy the coarse chart into DENSE, to extend.")
    args = parser.parse_args()
    if args.copy:
        copy_chart(args.coarse, args.dense, args.key)
        return
    coarse, dense = chart_in(args.coarse, args.key), chart_in(args.dense, args.key)
    if args.settled:
        report = {"stored": onset_leave_one_out(coarse), "settled": onset_leave_one_out(settled_chart(coarse, args.settled))}
        print(json.dumps(report, indent=1))
        if args.json is not None:
            args.json.write_text(json.dumps(report, indent=1))
        return
    runs = new_cases(coarse, dense)
    report: dict = {"coarse": coarse.describe(), "dense": dense.describe(),
                    "coarse_at_new_cases": off_grid_errors(coarse, runs), "by_band": bands(coarse, dense, runs),
                    "stated_at_new_cases": stated(coarse, runs),
                    "leave_one_out": {"coarse": error_table(coarse), "dense": error_table(dense)}}
    if args.twins is not None:
        twins = twin_runs(args.twins, coarse.law)
        report["at_twins"] = {"coarse": off_grid_errors(coarse, twins), "dense": off_grid_errors(dense, twins),
                              "stated": stated(coarse, twins)}
    if args.settle:
        report["settled"] = settle(dense, [tuple(float(x) for x in p.split(",")) for p in args.settle.split(";")],
                                   from_rest=not args.no_rest, tolerance=args.tolerance)
    print(json.dumps(report, indent=1))
    if args.json is not None:
        args.json.write_text(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
