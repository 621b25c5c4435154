"""The whole inverse analysis on the example populations, scored against the truth kept beside them.

What it shows
    ``make_measurements.py`` simulated 18 NH and 18 SK capsules in a tube, all with G_s = 0.036 N/m,
    and wrote what a microscope would have measured (``measurements_<law>.csv``, ``contours/``) apart
    from the truth (``truth_<law>.csv``). This script inverts one population under NH and SK with
    :func:`capsulekit.inverse.infer` — the paper's algorithm and the likelihood fit for every capsule,
    then the population: one shared G_s, its drift with Λ, the law the batch prefers — writes the full
    report (the same as ``capsulekit infer``), and only then reads the truth to print, per capsule, the
    fitted a/ℓ, Ca and G_s under the true law beside the true values.

How long
    About 20 s with the contours (a contour fit is 0.13–0.4 s a capsule and law), 3 s with ``--no-contours``.

How to run
    python examples/inverse/run_inverse.py --population nh --out inverse-nh
    python examples/inverse/run_inverse.py --population sk --no-contours --out inverse-sk
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

from capsulekit.inverse import infer, read_measurements, write_report

HERE = Path(__file__).resolve().parent


def run(population: str, out: Path, *, contours: bool = True) -> dict:
    """Invert population ``population`` (``nh`` or ``sk``) under NH and SK into ``out``; return the
    per-capsule comparison with the truth and the verdict."""
    table = read_measurements(HERE / f"measurements_{population}.csv", contours=HERE / "contours" if contours else None)
    result = infer(table, ["nh", "sk"])
    write_report(result, out)
    with open(HERE / f"truth_{population}.csv") as handle:
        truth = {row["capsule"]: row for row in csv.DictReader(handle)}
    rows = []
    for fit in result.fits:
        if fit.law != population:
            continue
        t = truth[fit.capsule]
        rows.append({"capsule": fit.capsule, "method": fit.method, "status": fit.status,
                     "size_ratio": (fit.size_ratio, float(t["size_ratio"])), "ca": (fit.ca, float(t["ca"])),
                     "Gs_N_m": (fit.Gs_N_m, float(t["Gs_N_m"])), "interval": (fit.Gs_low_N_m, fit.Gs_high_N_m)})
    return {"rows": rows, "verdict": result.verdict(), "shared": result.population(population, "likelihood")}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--population", choices=("nh", "sk"), default="nh")
    parser.add_argument("--no-contours", action="store_true")
    parser.add_argument("--out", type=Path, default=Path("inverse-example"))
    args = parser.parse_args()
    outcome = run(args.population, args.out, contours=not args.no_contours)
    print(f"{'capsule':8} {'method':10} {'a/ℓ fit':>8} {'true':>7} {'Ca fit':>8} {'true':>7} {'G_s fit':>8} {'68 %':>17}")
    for r in outcome["rows"]:
        print(f"{r['capsule']:8} {r['method']:10} {r['size_ratio'][0]:8.4f} {r['size_ratio'][1]:7.4f} "
              f"{r['ca'][0]:8.4f} {r['ca'][1]:7.4f} {r['Gs_N_m'][0]:8.4f} "
              f"[{r['interval'][0]:.4f}, {r['interval'][1]:.4f}]  {r['status']}")
    shared = outcome["shared"]
    print(f"\nshared G_s ({args.population}, likelihood): {shared.Gs_N_m:.4f} N/m ({shared.Gs_low_N_m:.4f}–"
          f"{shared.Gs_high_N_m:.4f}); true 0.036")
    print(outcome["verdict"])
    print(f"report: {args.out}/report.html")


if __name__ == "__main__":
    main()
