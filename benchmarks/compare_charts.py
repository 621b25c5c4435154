"""Two builds of one chart compared case by case: observables, outcomes, evaluations and seconds.

Made for the Newton–Krylov build of the square NH chart against the shipped, time-stepped one (charts
issue: "continued or Newton-solved cases against from-rest runs", and the one-hour build), but any two
charts on the same grid compare: each common steady case's differences of L/ℓ, L_p/ℓ, a_app/ℓ and
v_o/V (against the issue's tolerances: L 0.2 %, L_p 0.003ℓ, v_o/V 0.1 %), which cases the second build
solved by Newton and which it time-stepped after Newton gave up (its ``reason``), and the evaluation
and worker-second totals of both.

    python benchmarks/compare_charts.py capsulekit/charts/data/shipped.h5 nh-square-newton.h5 \\
        --key nh-square-3d-n2562-bf845d31 --json compare.json
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from capsulekit.charts.chart import read_charts

TOLERANCES = {"L": ("relative", 2e-3), "Lp": ("absolute", 3e-3), "vo_over_V": ("relative", 1e-3)}
"""The charts issue's tolerances for two ways to one steady state."""

OBSERVED = ("L", "Lp", "a_app", "vo_over_V")


def chart(path: str, key: str):
    charts = {c.key: c for c in read_charts(path)}
    if key not in charts:
        raise SystemExit(f"{path} has no chart {key} (it has {sorted(charts)})")
    return charts[key]


def text(value) -> str:
    return value.decode() if isinstance(value, bytes) else str(value)


def method(reason: str) -> str:
    if reason.startswith("steady: Newton–Krylov"):
        return "newton"
    if reason.startswith("Newton–Krylov did not converge"):
        return "newton gave up, time-stepped"
    return "time-stepped"


def compare(a, b) -> dict:
    if not (np.array_equal(a.size_ratios, b.size_ratios) and np.array_equal(a.capillary_numbers, b.capillary_numbers)):
        raise SystemExit("the two charts have different grids")
    cases, worst = [], dict.fromkeys(OBSERVED, 0.0)
    for i, size_ratio in enumerate(a.size_ratios):
        for j, ca in enumerate(a.capillary_numbers):
            ran = int(b.data["evaluations"][i, j]) > 0 or int(a.data["evaluations"][i, j]) > 0
            if not ran:
                continue
            row = {"size_ratio": float(size_ratio), "ca": float(ca), "outcomes": [text(a.data["outcome"][i, j]),
                                                                                   text(b.data["outcome"][i, j])],
                   "method": method(text(b.data["reason"][i, j])),
                   "evaluations": [int(a.data["evaluations"][i, j]), int(b.data["evaluations"][i, j])],
                   "seconds": [float(a.data["wall_time_s"][i, j]), float(b.data["wall_time_s"][i, j])]}
            if a.steady[i, j] and b.steady[i, j]:
                for k in OBSERVED:
                    d = float(b.values(k)[i, j] - a.values(k)[i, j])
                    row[f"d_{k}"] = d
                    scale = abs(float(a.values(k)[i, j])) if TOLERANCES.get(k, ("absolute",))[0] == "relative" else 1.0
                    worst[k] = max(worst[k], abs(d) / scale)
                row["within"] = all(abs(row[f"d_{k}"]) <= tol * (abs(float(a.values(k)[i, j])) if kind == "relative" else 1.0)
                                    for k, (kind, tol) in TOLERANCES.items())
            cases.append(row)
    both = [c for c in cases if "within" in c]
    counts = {m: sum(c["method"] == m for c in cases) for m in ("newton", "newton gave up, time-stepped", "time-stepped")}
    by_method = {m: [sum(c["evaluations"][0] for c in cases if c["method"] == m),
                     sum(c["evaluations"][1] for c in cases if c["method"] == m)] for m in counts}
    return {"first": a.key, "cases": cases, "steady_in_both": len(both), "within_tolerances": sum(c["within"] for c in both),
            "outcomes_differ": [c for c in cases if c["outcomes"][0] != c["outcomes"][1]],
            "largest": worst, "methods": counts, "evaluations_by_method": by_method,
            "evaluations": [sum(c["evaluations"][0] for c in cases), sum(c["evaluations"][1] for c in cases)],
            "worker_seconds": [sum(c["seconds"][0] for c in cases), sum(c["seconds"][1] for c in cases)]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("first")
    parser.add_argument("second")
    parser.add_argument("--key", required=True)
    parser.add_argument("--second-key", default=None, help="the second file's chart, if its key differs")
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    out = compare(chart(args.first, args.key), chart(args.second, args.second_key or args.key))
    for c in out["cases"]:
        diffs = ", ".join(f"{k} {c[f'd_{k}']:+.1e}" for k in OBSERVED if f"d_{k}" in c)
        print(f"{c['size_ratio']:.2f} {c['ca']:.3f}  {c['outcomes'][0]:>12} {c['outcomes'][1]:>12}  "
              f"{c['evaluations'][0]:5d} → {c['evaluations'][1]:5d}  {c['method']:<28} {diffs}")
    print(f"steady in both: {out['steady_in_both']}, within the tolerances: {out['within_tolerances']}; "
          f"outcomes differ at {len(out['outcomes_differ'])} cases")
    print("largest differences (L, v_o/V relative; L_p, a_app in ℓ):",
          ", ".join(f"{k} {v:.1e}" for k, v in out["largest"].items()))
    print(f"methods of the second: {out['methods']}; evaluations by method (first, second): {out['evaluations_by_method']}")
    print(f"evaluations {out['evaluations'][0]} → {out['evaluations'][1]} "
          f"({out['evaluations'][1] / max(out['evaluations'][0], 1):.2f}); worker seconds "
          f"{out['worker_seconds'][0]:.0f} → {out['worker_seconds'][1]:.0f}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)


if __name__ == "__main__":
    main()
