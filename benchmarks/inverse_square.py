"""The inverse's law discrimination in the square channel, on coarse charts built here (642 nodes).

What it measures
    No square chart is shipped yet (the charts issue), so this builds two small ones at 642 capsule
    nodes — below the default 2562, to fit a session — over a/ℓ 0.9, 1.0, 1.1: NH at Ca 0.01–0.08, SK at
    Ca 0.02–0.18, on two local processes (tip checks off: a coarse demonstration); then simulates 8 NH
    and 8 SK capsules from rest at points off the grid, at the same resolution, measures them with the
    example's noise (0.3 µm edges, 1 % on P and v_o, 2 % on the flow rate; ℓ = 30 µm, μ = 1 Pa s,
    G_s = 0.036 N/m) and inverts each population with NH and with SK: per-capsule errors, the shared G_s,
    its drift with Λ, and the law comparison.

How long: about 25 minutes here (75 chart cases and 16 runs from rest of 25–50 s).

How to run
    python benchmarks/inverse_square.py --out square-inverse      # charts in square-inverse/charts.h5
"""

from __future__ import annotations

import argparse
import json
import math
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from capsulekit.charts import ChartSpec, build_chart, find_chart, read_charts, run_case
from capsulekit.inverse import infer, read_measurements

NODES = 642
ROWS = (0.9, 1.0, 1.1)
CA = {"nh": (0.01, 0.02, 0.03, 0.04, 0.05, 0.06, 0.07, 0.08), "sk": (0.02, 0.04, 0.06, 0.08, 0.1, 0.14, 0.18)}
PARAMETERS = {"nh": {}, "sk": {"area_ratio": 1.0}}
TWINS = {"nh": [(0.93, 0.025), (0.96, 0.055), (0.98, 0.035), (1.02, 0.045), (1.04, 0.015), (1.06, 0.038),
                (1.08, 0.028), (0.95, 0.068)],
         "sk": [(0.93, 0.05), (0.96, 0.15), (0.98, 0.09), (1.02, 0.12), (1.04, 0.03), (1.06, 0.07),
                (1.08, 0.11), (0.95, 0.03)]}
ELL, MU, GS = 30.0, 1.0, 0.036


def twin(args: tuple[str, float, float]) -> dict:
    law, a, ca = args
    spec = ChartSpec(law=law, geometry="square", nodes=NODES, size_ratios=(a,), capillary_numbers=(ca,),
                     law_parameters=PARAMETERS[law])
    r = run_case(spec, (0, 0), check_tip=False)
    return {"law": law, "a": a, "ca": ca, "outcome": r.outcome, "observables": r.observables}


def rows_for(twins: list[dict], seed: int) -> list[dict]:
    rng = np.random.default_rng(seed)
    rows = []
    for k, t in enumerate(twins):
        if t["outcome"] != "steady":
            continue
        o, V = t["observables"], GS * t["ca"] / MU
        exact = {"L_um": o["L"] * ELL, "Lp_um": o["Lp"] * ELL, "a_app_um": o["a_app"] * ELL,
                 "perimeter_um": o["perimeter"] * ELL, "vo_mm_s": o["vo_over_V"] * V * 1e3,
                 "flow_rate_ul_min": V * (2 * ELL * 1e-6) ** 2 * 1e9 * 60}
        row = {"capsule": f"{t['law']}-{k + 1}", "channel": "square", "ell_um": ELL, "mu_Pa_s": MU}
        for key, value in exact.items():
            sigma = {"perimeter_um": 0.01 * value, "vo_mm_s": 0.01 * value, "flow_rate_ul_min": 0.02 * value}.get(key, 0.3)
            row[key], row[f"{key}_err"] = value + rng.normal(0, sigma), sigma
        row["Lp_um"] = max(row["Lp_um"], 0.0)
        rows.append(row)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("square-inverse"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "charts.h5"
    for law in ("nh", "sk"):
        spec = ChartSpec(law=law, geometry="square", nodes=NODES, size_ratios=ROWS, capillary_numbers=CA[law],
                         law_parameters=PARAMETERS[law])
        build_chart(spec, path, workers=2, check_tips=False)
        print(f"chart {spec.key} built", flush=True)
    charts = read_charts(path)
    cache = args.out / "twins.json"
    twins = json.loads(cache.read_text()) if cache.exists() else []
    if not twins:
        jobs = [(law, a, ca) for law in ("nh", "sk") for a, ca in TWINS[law]]
        with ProcessPoolExecutor(2) as pool:
            twins = list(pool.map(twin, jobs))
        cache.write_text(json.dumps(twins, indent=1))
    report: dict = {"charts": [c.describe() for c in charts]}
    for law in ("nh", "sk"):
        batch = [t for t in twins if t["law"] == law]
        rows = rows_for(batch, seed=7 if law == "nh" else 8)
        keys = list(dict.fromkeys(k for r in rows for k in r))
        table = read_measurements({k: [r[k] for r in rows] for k in keys})
        result = infer(table, ["nh", "sk"], charts=charts, resolution=False)
        truth = {f"{t['law']}-{k + 1}": t for k, t in enumerate(batch)}
        errors = {m: [] for m in ("paper", "likelihood")}
        for fit in result.fits:
            if fit.law == law and fit.fitted:
                t = truth[fit.capsule]
                errors[fit.method].append({"capsule": fit.capsule, "a_err": fit.size_ratio / t["a"] - 1,
                                           "ca_err": fit.ca / t["ca"] - 1, "Gs_err": fit.Gs_N_m / GS - 1,
                                           "covered": bool(fit.ca_low <= t["ca"] <= fit.ca_high)
                                           if fit.method == "likelihood" else None})
        report[law] = {"capsules": len(rows), "verdict": result.verdict(), "errors": errors,
                       "populations": [{"law": p.law, "method": p.method, "Gs": p.Gs_N_m, "low": p.Gs_low_N_m,
                                        "high": p.Gs_high_N_m, "drifts": p.trends[0].drifts if p.trends else None,
                                        "slope": p.trends[0].slope if p.trends else math.nan}
                                       for p in result.populations]}
        print(f"\n{law.upper()} population ({len(rows)} capsules):\n{result.verdict()}", flush=True)
        for method, e in errors.items():
            if e:
                print(f"  {method}: |a/ℓ error| max {max(abs(x['a_err']) for x in e):.3f}, |Ca error| median "
                      f"{np.median([abs(x['ca_err']) for x in e]):.3f}, |G_s error| median "
                      f"{np.median([abs(x['Gs_err']) for x in e]):.3f} ({len(e)} fitted)")
    (args.out / "report.json").write_text(json.dumps(report, indent=1, default=float))
    find_chart(charts, law="nh", geometry="square")  # both charts are there (raises otherwise)


if __name__ == "__main__":
    main()
