"""One chart row in the square channel, from rest against continued, in one run (charts issue benchmark).

NH, a/ℓ 1.0, Ca 0.03, 0.05, 0.07 at the default resolution (2562 nodes, uniform 0.1ℓ wall): each case
run from rest, then the row as a sweep runs it (each case from the previous steady shape); prints the
evaluations and seconds per case of both and the differences of L/ℓ, L_p/ℓ, v_o/V between them.

How long: about 15–20 minutes on the 2-core machine (three runs from rest of about 4–5 minutes each;
the wall factorisation is cached under ``$CAPSULEKIT_CACHE``).

    python benchmarks/chart_row.py --json row.json
    python benchmarks/chart_row.py --nodes 642      # a quick look
"""

from __future__ import annotations

import argparse
import json

from capsulekit.charts import ChartSpec, run_case


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nodes", type=int, default=2562)
    parser.add_argument("--size-ratio", type=float, default=1.0)
    parser.add_argument("--ca", type=float, nargs="+", default=[0.03, 0.05, 0.07])
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    spec = ChartSpec(law="nh", geometry="square", size_ratios=(args.size_ratio,),
                     capillary_numbers=tuple(args.ca), nodes=args.nodes)
    rows = []
    previous = None
    for j, ca in enumerate(spec.capillary_numbers):
        rest = run_case(spec, (0, j))
        continued = rest if previous is None else run_case(spec, (0, j), previous.shape, previous.index)
        previous = continued
        row = {"ca": ca, "rest_evaluations": rest.evaluations, "rest_s": rest.wall_time_s,
               "continued_evaluations": continued.evaluations, "continued_s": continued.wall_time_s,
               "outcomes": [rest.outcome, continued.outcome],
               **{f"d_{k}": continued.observables[k] - rest.observables[k] for k in ("L", "Lp", "vo_over_V")},
               **{f"rest_{k}": rest.observables[k] for k in ("L", "Lp", "vo_over_V")}}
        rows.append(row)
        print(f"Ca {ca:g}: from rest {rest.evaluations} evaluations, {rest.wall_time_s:.0f} s; continued "
              f"{continued.evaluations}, {continued.wall_time_s:.0f} s; L {rest.observables['L']:.4f} "
              f"(Δ {row['d_L']:+.2e}), L_p {rest.observables['Lp']:.4f} (Δ {row['d_Lp']:+.4f}), v_o/V "
              f"{rest.observables['vo_over_V']:.4f} (Δ {row['d_vo_over_V']:+.2e})", flush=True)
    if args.json:
        with open(args.json, "w") as handle:
            json.dump(rows, handle, indent=2)


if __name__ == "__main__":
    main()
