"""Speed of the inverse analysis: 100 capsules, two laws, once the charts are loaded.

What it measures
    100 capsules drawn at random inside both shipped tube charts' domains (a/ℓ 0.88–1.17, Ca 0.02 to
    0.8 of the NH domain's end), their observables read from the NH chart with the example's measurement
    noise, inverted under NH and SK: the seconds of (1) loading and tabulating the two charts (once per
    process), (2) the paper's algorithm, (3) the likelihood fit on the scalar observables, (4) the
    population statements (shared G_s, drifts, law comparison), each timed alone, best of ``--repeat``.
    Absolute seconds are noisy on a shared machine: the ratio of each to (1) is printed too.

How long: about 10 s.

How to run
    python benchmarks/inverse_speed.py [--capsules 100] [--repeat 3]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from capsulekit.charts import find_chart, shipped_charts
from capsulekit.inverse import likelihood_fit, paper_fit, read_measurements
from capsulekit.inverse.analysis import table_for
from capsulekit.inverse.population import compare_laws, population_fit

ELL, MU, GS = 30.0, 1.0, 0.036


def capsules(count: int, seed: int = 1):
    chart = find_chart(shipped_charts(), law="nh", geometry="circular")
    rng = np.random.default_rng(seed)
    cols: dict[str, list] = {}
    for k in range(count):
        a = rng.uniform(0.88, 1.17)
        high = chart.ca_bounds(a)[1]
        ca = math.exp(rng.uniform(math.log(0.02), math.log(0.8 * high)))
        q = chart.query(a, ca)
        V = GS * ca / MU
        row = {"capsule": f"c{k}", "channel": "circular", "ell_um": ELL, "mu_Pa_s": MU,
               "L_um": q["L"] * ELL + rng.normal(0, 0.3), "Lp_um": max(q["Lp"] * ELL + rng.normal(0, 0.3), 0.0),
               "a_app_um": q["a_app"] * ELL + rng.normal(0, 0.3),
               "perimeter_um": q["perimeter"] * ELL * (1 + rng.normal(0, 0.01)),
               "vo_mm_s": q["vo_over_V"] * V * 1e3 * (1 + rng.normal(0, 0.01)),
               "L_um_err": 0.3, "Lp_um_err": 0.3, "a_app_um_err": 0.3}
        for key, value in row.items():
            cols.setdefault(key, []).append(value)
    return read_measurements(cols)


def best(seconds: list[float]) -> float:
    return min(seconds)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--capsules", type=int, default=100)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    batch = capsules(args.capsules)
    t0 = time.perf_counter()
    charts = shipped_charts()
    tables = {law: table_for(find_chart(charts, law=law, geometry="circular")) for law in ("nh", "sk")}
    load = time.perf_counter() - t0
    timings: dict[str, list[float]] = {"paper": [], "likelihood": [], "population": []}
    for _ in range(args.repeat):
        t = time.perf_counter()
        paper = {law: [paper_fit(tables[law], c) for c in batch.capsules] for law in tables}
        timings["paper"].append(time.perf_counter() - t)
        t = time.perf_counter()
        fits = {law: [likelihood_fit(tables[law], c) for c in batch.capsules] for law in tables}
        timings["likelihood"].append(time.perf_counter() - t)
        t = time.perf_counter()
        by_name = {c.capsule: c for c in batch.capsules}
        populations = {law: population_fit(law, "likelihood", fits[law], by_name, tables[law]) for law in tables}
        comparison = compare_laws(populations)
        timings["population"].append(time.perf_counter() - t)
    fitted = {law: sum(f.fitted for f in fits[law]) for law in fits}
    paper_fitted = {law: sum(f.fitted for f in paper[law]) for law in paper}
    print(f"{args.capsules} capsules, laws nh and sk (best of {args.repeat})")
    print(f"  load and tabulate the two charts: {load:.2f} s (once per process)")
    for name, values in timings.items():
        print(f"  {name:>10}: {best(values):.3f} s  ({best(values) / load:.2f} × the loading)")
    print(f"  fitted: paper {paper_fitted}, likelihood {fitted}; {comparison.words if comparison else ''}")


if __name__ == "__main__":
    main()
