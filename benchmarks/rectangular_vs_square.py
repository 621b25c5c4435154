"""The paper's channel (57.5 × 52 µm, W/h = 1.106) against the square channel of the same ℓ = √(Wh)/2, and
the bias of analysing it with the square chart (channel-physics issue; paper §V asks how large it is).

What it measures
    At three (a/ℓ, Ca) grid points of the square NH chart (``--square-chart``, 2562 nodes), the steady
    state in the rectangular channel from rest with the chart's own criteria (:class:`ChartSpec` with
    ``width_over_depth``): L, L_p, a_app, v_o/V there against the square chart's at the same point (the
    profile is the mid-plane section x = 0 seen along the depth h, the width W in the image). Then each
    rectangular capsule, measured exactly (no noise, ℓ = 27.34 µm), is inverted with the square chart by
    the paper's algorithm and the likelihood fit: the bias of a/ℓ, Ca and G_s = μV/Ca; the square chart's
    own node values, inverted the same way, are the method's floor.

How long: three runs from rest at 2562 nodes, 5–15 minutes each here.

    python benchmarks/rectangular_vs_square.py --square-chart nh-square.h5 --json rect.json

With ``--rect-chart`` (the 57.5 × 52 chart, e.g. the shipped one) the capsules are instead every steady
grid point of that chart (no run: a minute), and the bias is summarised row by row over the domain.

    python benchmarks/rectangular_vs_square.py --square-chart shipped.h5 --rect-chart shipped.h5 --json bias.json
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from capsulekit.charts import ChartSpec, find_chart, read_charts, run_case
from capsulekit.inverse import infer, read_measurements

POINTS = ((0.9, 0.05), (1.0, 0.03), (1.1, 0.05))
WIDTH, DEPTH = 57.5, 52.0  # µm
ELL = math.sqrt(WIDTH * DEPTH) / 2.0
MU, GS = 1.0, 0.036
KEYS = ("L", "Lp", "La", "a_app", "perimeter", "vo_over_V")


def measured(name: str, o: dict, ca: float) -> dict:
    """A measurements row of exact observables ``o`` (over ℓ) of a capsule at Ca, analysed as square."""
    V = GS * ca / MU
    return {"capsule": name, "channel": "square", "ell_um": ELL, "mu_Pa_s": MU, "L_um": o["L"] * ELL,
            "Lp_um": o["Lp"] * ELL, "a_app_um": o["a_app"] * ELL, "perimeter_um": o["perimeter"] * ELL,
            "vo_mm_s": o["vo_over_V"] * V * 1e3, "flow_rate_ul_min": V * WIDTH * DEPTH * 1e-12 * 1e9 * 60}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--square-chart", type=Path, required=True)
    parser.add_argument("--nodes", type=int, default=2562)
    parser.add_argument("--rect-chart", type=Path, default=None)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    square = find_chart(read_charts(args.square_chart), law="nh", geometry="square")
    if args.rect_chart is not None:
        rect = min((c for c in read_charts(args.rect_chart) if c.law == "nh" and c.geometry == "rectangular"),
                   key=lambda c: abs(c.attrs["width_over_depth"] / (WIDTH / DEPTH) - 1))  # the paper's channel's
        return chart_bias(square, rect, args.json)
    cache = args.json.with_suffix(".runs.json") if args.json else None
    runs = json.loads(cache.read_text()) if cache and cache.exists() else {}
    for a, ca in POINTS:
        key = f"{a:g},{ca:g}"
        if key in runs:
            continue
        spec = ChartSpec(law="nh", geometry="rectangular", width_over_depth=WIDTH / DEPTH, nodes=args.nodes,
                         size_ratios=(a,), capillary_numbers=(ca,))
        t0 = time.perf_counter()
        r = run_case(spec, (0, 0), check_tip=False)
        runs[key] = {"outcome": r.outcome, "observables": r.observables, "evaluations": r.evaluations,
                     "seconds": time.perf_counter() - t0}
        if cache:
            cache.write_text(json.dumps(runs, indent=1, default=float))
        print(f"rectangular a/ℓ {a:g} Ca {ca:g}: {r.outcome} in {runs[key]['seconds']:.0f} s", flush=True)
    rows, control, comparison = [], [], []
    for a, ca in POINTS:
        run = runs[f"{a:g},{ca:g}"]
        i, j = int(np.argmin(abs(square.size_ratios - a))), int(np.argmin(abs(square.capillary_numbers - ca)))
        sq = {k: float(square.observables[k][i, j]) for k in KEYS}
        o = run["observables"]
        comparison.append({"a": a, "ca": ca, "outcome": run["outcome"], "rectangular": {k: o[k] for k in KEYS},
                           "square": sq, "relative": {k: o[k] / sq[k] - 1 if sq[k] else math.nan for k in KEYS}})
        print(f"a/ℓ {a:g} Ca {ca:g}: " + ", ".join(f"{k} {o[k]:.4f} vs {sq[k]:.4f}" for k in KEYS), flush=True)
        rows.append(measured(f"rect-{a:g}-{ca:g}", o, ca))
        control.append(measured(f"square-{a:g}-{ca:g}", sq, ca))  # the square chart's own node: the floor
    table = read_measurements({k: [r[k] for r in rows + control] for k in rows[0]})
    result = infer(table, ["nh"], charts=[square], resolution=False)
    bias = []
    truth = {r["capsule"]: (a, ca) for batch in (rows, control) for r, (a, ca) in zip(batch, POINTS, strict=True)}
    for fit in result.fits:
        a, ca = truth[fit.capsule]
        entry = {"capsule": fit.capsule, "method": fit.method, "fitted": fit.fitted, "status": fit.status,
                 "message": fit.message}
        if fit.fitted:
            entry.update(a_bias=fit.size_ratio / a - 1, ca_bias=fit.ca / ca - 1, Gs_bias=fit.Gs_N_m / GS - 1)
            print(f"{fit.capsule} {fit.method}: a/ℓ {fit.size_ratio:.4f} ({entry['a_bias']:+.2%}), Ca {fit.ca:.4f} "
                  f"({entry['ca_bias']:+.1%}), G_s {entry['Gs_bias']:+.1%}", flush=True)
        else:
            print(f"{fit.capsule} {fit.method}: {fit.status} ({fit.message})", flush=True)
        bias.append(entry)
    if args.json:
        args.json.write_text(json.dumps({"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
                                         "nodes": args.nodes, "width_um": WIDTH, "depth_um": DEPTH,
                                         "square_chart_steady_cases": int(np.sum(square.steady)),
                                         "comparison": comparison, "bias": bias, "runs": runs},
                                        indent=1, default=float))


def chart_bias(square, rect, out: Path | None) -> None:
    """Every steady point of the rectangular chart measured exactly and inverted with the square chart:
    the bias of a/ℓ, Ca and G_s per point, summarised per a/ℓ row (median and range)."""
    points = [(float(rect.size_ratios[i]), float(rect.capillary_numbers[j])) for i, j in np.argwhere(rect.steady)]
    rows = []
    for a, ca in points:
        i, j = int(np.argmin(abs(rect.size_ratios - a))), int(np.argmin(abs(rect.capillary_numbers - ca)))
        rows.append(measured(f"{a:g},{ca:g}", {k: float(rect.observables[k][i, j]) for k in KEYS}, ca))
    result = infer(read_measurements({k: [r[k] for r in rows] for k in rows[0]}), ["nh"], charts=[square],
                   resolution=False)
    truth = dict(zip((r["capsule"] for r in rows), points, strict=True))
    bias: dict[str, list] = {"paper": [], "likelihood": []}
    for fit in result.fits:
        a, ca = truth[fit.capsule]
        entry = {"a": a, "ca": ca, "status": fit.status}
        if fit.fitted:
            entry.update(a_bias=fit.size_ratio / a - 1, ca_bias=fit.ca / ca - 1, Gs_bias=fit.Gs_N_m / GS - 1)
        bias[fit.method].append(entry)
    summary = []
    for method, entries in bias.items():
        for a in sorted({e["a"] for e in entries}):
            row = [e for e in entries if e["a"] == a]
            fitted = [e for e in row if "Gs_bias" in e]
            line = {"method": method, "a": a, "points": len(row), "fitted": len(fitted)}
            for key in ("a_bias", "ca_bias", "Gs_bias"):
                values = np.array([e[key] for e in fitted])
                line[key] = [float(values.min()), float(np.median(values)), float(values.max())] if len(values) else None
            summary.append(line)
            if fitted:
                print(f"{method:10s} a/ℓ {a:.2f}: {len(fitted)}/{len(row)} fitted, Ca {min(e['ca'] for e in row):g}–"
                      f"{max(e['ca'] for e in row):g}; G_s bias median {line['Gs_bias'][1]:+.1%} "
                      f"[{line['Gs_bias'][0]:+.1%}, {line['Gs_bias'][2]:+.1%}], a/ℓ {line['a_bias'][1]:+.2%}, "
                      f"Ca {line['ca_bias'][1]:+.1%}", flush=True)
    if out:
        out.write_text(json.dumps({"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "square": square.key,
                                   "rectangular": rect.key, "summary": summary, "points": bias}, indent=1, default=float))


if __name__ == "__main__":
    main()
