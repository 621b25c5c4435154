"""The diagnosis on batches made from the shipped tube charts (docs/mismatch.md, "End to end on
tube-chart batches"): the table's rows, by the recipe of ``tests/test_diagnosis.py::batch`` (20 capsules
of one G_s at random (a/ℓ, Ca) inside a chart, their contours the chart's profiles with AR(1) edge noise
of 0.3 µm, ℓ = 20 µm, no flow rate). An inverse crime: these measure the machinery; the blind claim is
``benchmarks/mismatch_study.py``'s.

    python benchmarks/mismatch_chart_batches.py            # about 4 minutes here
    python benchmarks/mismatch_chart_batches.py --square   # the square channel's rows

In the square channel the contours are the shipped square NH chart's profiles moved a fraction of the
way to the outline of its mesh (``batch(..., focus=)``), or the shipped 57.5 × 52 chart's declared
square of the same width (``declared_square``: the aspect-ratio rows).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from test_diagnosis import GS_N_M, batch, declared_square  # the tests' batch recipe: one source

from capsulekit.charts import find_chart, shipped_charts
from capsulekit.diagnosis import diagnose, hypotheses

PAPER_ASPECT = 1.10577
"""W/h of the shipped chart of the paper's 57.5 × 52 µm channel."""

WALLS = {"pixel-size": (0.0, 0.003)}
"""The walls in the image pinning the pixel size (as ``capsulekit measure`` finds them)."""


def main() -> None:
    if "--square" in sys.argv:
        charts = [c for c in shipped_charts() if c.geometry in ("square", "rectangular")]
        square = find_chart(charts, law="nh", geometry="square", prestress=0.0)
        paper = find_chart(charts, law="nh", geometry="rectangular", width_over_depth=PAPER_ASPECT)
        report([(f"square, outline fraction {f:g}, walls", batch(square, 3, focus=f), WALLS, None)
                for f in (0.0, 0.2, 0.5)]
               + [(f"57.5 × 52 capsules declared square (seed {k}), walls",
                   declared_square(batch(paper, k), PAPER_ASPECT), WALLS, None) for k in (5, 6)]
               + [("square null (seed 5), walls", batch(square, 5), WALLS, None)], charts)
        return
    charts = [c for c in shipped_charts() if c.geometry == "circular"]
    nh = find_chart(charts, law="nh", geometry="circular")
    sk = find_chart(charts, law="sk", geometry="circular")
    inflated = find_chart(charts, law="nh", geometry="circular", prestress=0.02)
    stiff = next(c for c in charts if c.law == "es" and c.attrs["law_parameters"]["dilatation_ratio"] == 10)
    es3 = next(c for c in charts if c.law == "es" and c.attrs["law_parameters"]["dilatation_ratio"] == 3)
    rows = [
        ("null", batch(nh, 0), {}, None),
        ("SK (C = 1) capsules analysed as NH", batch(sk, 2), {}, None),
        ("edge offset 0.6 µm, no pixel calibration", batch(nh, 1, edge_um=0.6), {}, None),
        ("the same, pixel-size not a candidate", batch(nh, 1, edge_um=0.6), {}, "pixel-size"),
        ("capsules of the α = 0.02 tube chart, walls", batch(inflated, 3), WALLS, None),
        ("capsules of the ES K_s/G_s = 10 tube chart, walls", batch(stiff, 3), WALLS, None),
        ("capsules of the ES K_s/G_s = 3 tube chart, walls", batch(es3, 3), WALLS, None),
    ]
    report(rows, charts)


def report(rows: list, charts: list) -> None:
    """Diagnose each row (name, batch, measured, hypothesis left out) and print it as a table row."""
    for name, measurements, measured, without in rows:
        candidates = {k: v for k, v in hypotheses().items() if k != without}
        start = time.perf_counter()
        result = diagnose(measurements, "nh", charts=charts, measured=measured, candidates=candidates)
        seconds = time.perf_counter() - start
        named = result.named
        before, after = result.population("before"), result.population("after")
        print(f"| {name} | {result.verdict.code}: {result.verdict.words} | "
              + (f"{named.value:.3g} [{named.low:.3g}, {named.high:.3g}]" if named else "—") + " | "
              + (f"{before.Gs_N_m / GS_N_M - 1:+.1%}" if before else "—")
              + (f" → {after.Gs_N_m / GS_N_M - 1:+.1%}" if after else "") + f" | {seconds:.0f} s |", flush=True)


if __name__ == "__main__":
    main()
