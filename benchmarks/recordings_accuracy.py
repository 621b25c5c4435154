"""Accuracy of the recordings pipeline on synthetic recordings (recordings issue, docs/recordings.md).

Steady states of the shipped tube charts (NH and SK, slugs and parachutes, a/ℓ 0.9–1.15) rendered at
several blur / noise / contrast levels (ℓ = 20 µm, 0.425 µm per pixel, 40 frames of 1024 × 256), then
measured with the default settings. For every quantity: the error against the manifest's truth, the
stated uncertainty, and whether |error| ≤ 2 × uncertainty ("covered"). Prints a markdown table and the
worst errors against the issue's tolerances (L, L_a, a_app 1 µm; L_p 1.5 µm; P 2 %; v_o 2 %).

How long: about 3 minutes on the 2-core machine.

    python benchmarks/recordings_accuracy.py --json accuracy.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from capsulekit.charts import find_chart, shipped_charts
from capsulekit.recordings import (
    Microscope,
    Recording,
    SteadyCapsule,
    measure_recording,
    render,
    resolve_metadata,
)
from capsulekit.recordings.synthetic import sidecar

CASES = [("nh", 0.9, 0.05), ("nh", 1.0, 0.03), ("nh", 1.1, 0.05), ("nh", 1.15, 0.04),
         ("sk", 0.9, 0.1), ("sk", 1.05, 0.2), ("sk", 1.15, 0.3)]
"""(law, a/ℓ, Ca) of the shipped tube charts' steady states."""

LEVELS = {"sharp": {"blur_px": 0.7, "noise": 2.0}, "blurred": {"blur_px": 1.5, "noise": 6.0},
          "heavy": {"blur_px": 2.5, "noise": 10.0}, "faint": {"blur_px": 1.0, "noise": 4.0, "contrast": 25.0}}
"""Microscope settings (membrane 1 µm, contrast 70 grey levels unless given)."""

QUANTITIES = ("L_um", "La_um", "Lp_um", "a_app_um", "perimeter_um", "vo_mm_s")
TOLERANCES = {"L_um": 1.0, "La_um": 1.0, "a_app_um": 1.0, "Lp_um": 1.5}
RELATIVE = {"perimeter_um": 0.02, "vo_mm_s": 0.02}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=40)
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    charts = shipped_charts()
    rows = []
    print("| law | a/ℓ | Ca | L_p true µm | level | ΔL | ΔL_a | ΔL_p | Δa_app | ΔP % | Δv_o % | covered |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for law, a, ca in CASES:
        capsule = SteadyCapsule.from_chart(find_chart(charts, law=law, geometry="circular"), a, ca)
        for level, settings in LEVELS.items():
            frames, truth = render(capsule, frames=args.frames, microscope=Microscope(**settings))
            m = measure_recording(Recording(frames=frames, source=Path("synthetic"), file_metadata={}),
                                  resolve_metadata({}, sidecar(truth)))
            got = m.capsules[0]
            row = {"law": law, "size_ratio": a, "capillary_number": ca, "level": level,
                   "frames_used": got["frames_used"], "truth": {q: truth[q] for q in QUANTITIES}}
            for q in QUANTITIES:
                row[q] = {"error": got[q] - truth[q], "stated": got[f"{q}_err"],
                          "covered": abs(got[q] - truth[q]) <= 2 * got[f"{q}_err"]}
            rows.append(row)
            uncovered = [q.split("_")[0] for q in QUANTITIES if not row[q]["covered"]]
            print(f"| {law.upper()} | {a:g} | {ca:g} | {truth['Lp_um']:.2f} | {level} | "
                  + " | ".join(f"{row[q]['error']:+.2f} ± {row[q]['stated']:.2f}" for q in QUANTITIES[:4])
                  + f" | {100 * row['perimeter_um']['error'] / truth['perimeter_um']:+.2f} ± "
                  f"{100 * row['perimeter_um']['stated'] / truth['perimeter_um']:.2f}"
                  + f" | {100 * row['vo_mm_s']['error'] / truth['vo_mm_s']:+.3f} ± "
                  f"{100 * row['vo_mm_s']['stated'] / truth['vo_mm_s']:.3f}"
                  + f" | {'all' if not uncovered else 'not ' + ', '.join(uncovered)} |", flush=True)
    print()
    for q in QUANTITIES:
        worst = max(rows, key=lambda r: abs(r[q]["error"]) / (RELATIVE.get(q, 0) * r["truth"][q] or TOLERANCES[q]))
        limit = RELATIVE.get(q, 0) * worst["truth"][q] or TOLERANCES[q]
        covered = sum(r[q]["covered"] for r in rows)
        print(f"{q}: worst error {worst[q]['error']:+.4g} ({worst['law']} a/ℓ {worst['size_ratio']} Ca "
              f"{worst['capillary_number']}, {worst['level']}), tolerance {limit:.3g}; covered in {covered}/{len(rows)}")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
