"""The example dataset of the inverse analysis: capsule populations simulated by capsulekit, "measured".

What it makes
    Two populations of 18 capsules each in a circular tube of radius ℓ = 30 µm, carried by glycerol
    (μ = 1.0 Pa·s), all with the same membrane shear modulus G_s = 0.036 N/m (the paper's ovalbumin
    value): one with a neo-Hookean membrane (``nh``), one with a Skalak membrane, C = 1 (``sk``). Each
    capsule has its own size a/ℓ (0.88–1.17) and flow rate, hence its own Ca, drawn off the chart
    grids and inside each law's steady domain. Each is simulated from rest by the axisymmetric solver
    at the shipped charts' resolution (the same code path as ``capsulekit simulate --geometry
    circular``), its steady observables converted to microns with measurement noise of a good
    microscope (edge ±0.3 µm on L, L_p and a_app, 1 % on the perimeter and on v_o, 2 % on the
    flow rate), and written as the measurements table ``capsulekit infer`` reads:

    - ``simulated.json``: the noise-free steady states (observables over ℓ and V, mid-plane profile);
      the simulations are cached there, so a second run only redraws the noise;
    - ``measurements_nh.csv``, ``measurements_sk.csv``: one row per capsule (units in the column
      names, ``*_err`` one standard deviation);
    - ``truth_nh.csv``, ``truth_sk.csv``: the true a/ℓ, Ca and G_s beside them (kept apart: the
      inverse never reads them);
    - ``contours/<capsule>.csv``: each capsule's steady mid-plane contour in µm, ``z_um,y_um``, with
      edge noise.

How long
    36 axisymmetric runs from rest at 33 meridian nodes: about 15 s each here, 10 minutes in all the
    first time; seconds after that.

How to run
    python examples/inverse/make_measurements.py            # (re)writes the files beside this script
    capsulekit infer examples/inverse/measurements_nh.csv --law nh --law sk --contours examples/inverse/contours --out inverse-nh
"""

from __future__ import annotations

import argparse
import csv
import json
import math
from pathlib import Path

import numpy as np

from capsulekit.charts import ChartSpec, find_chart, run_case, shipped_charts
from capsulekit.charts.chart import area_centroid_z

HERE = Path(__file__).resolve().parent
TUBE_RADIUS_UM = 30.0
VISCOSITY_PA_S = 1.0
SHEAR_MODULUS_N_M = 0.036
CAPSULES = 18
EDGE_ERROR_UM = 0.3
RELATIVE_ERROR = {"perimeter_um": 0.01, "vo_mm_s": 0.01, "flow_rate_ul_min": 0.02}
CONTOUR_ERROR_UM = 0.3
SEED = {"nh": 20261217, "sk": 20261218}
LAW_PARAMETERS = {"nh": {}, "sk": {"area_ratio": 1.0}}
CA_CEILING = {"nh": 1.0, "sk": 0.2}
"""Largest Ca drawn: the shipped SK tube chart has branch jumps of its 33-node meridian above Ca ≈ 0.22–0.34
(L_p/ℓ steps by 0.04–0.15 between neighbouring cases; docs/charts.md), which no interpolation error model
covers: the example stays below them."""


def population(law: str, count: int = CAPSULES) -> list[tuple[float, float]]:
    """(a/ℓ, Ca) of each capsule: a/ℓ evenly over 0.88–1.17 (off the chart rows), Ca log-uniform from
    0.02 to 0.85 of the shipped chart's largest Ca at that a/ℓ or :data:`CA_CEILING` (off its columns
    with probability one)."""
    chart = find_chart(shipped_charts(), law=law, geometry="circular")
    rng = np.random.default_rng(SEED[law])
    points = []
    for a in np.linspace(0.88, 1.17, count):
        low, high = chart.ca_bounds(float(a))
        ca_low, ca_high = max(low, 0.02), min(0.85 * high, CA_CEILING[law])
        ca = math.exp(rng.uniform(math.log(ca_low), math.log(ca_high)))
        points.append((round(float(a), 4), round(ca, 5)))
    return points


def simulate(law: str, points: list[tuple[float, float]], cache: dict) -> None:
    """Run every (a/ℓ, Ca) not yet in ``cache`` (updated in place and saved after each run)."""
    for k, (a, ca) in enumerate(points):
        name = f"{law}-{k + 1:02d}"
        if name in cache:
            continue
        spec = ChartSpec(law=law, size_ratios=(a,), capillary_numbers=(ca,), geometry="circular",
                         law_parameters=LAW_PARAMETERS[law])
        result = run_case(spec, (0, 0))
        print(f"{name}: a/ℓ {a}, Ca {ca}: {result.outcome} in {result.wall_time_s:.0f} s", flush=True)
        cache[name] = {"law": law, "size_ratio": a, "capillary_number": ca, "outcome": result.outcome,
                       "observables": result.observables, "profile": result.profile.tolist()}
        (HERE / "simulated.json").write_text(json.dumps(cache, indent=1))


def measurements(law: str, cache: dict, seed: int | None = None,
                 contours: Path | None = HERE / "contours") -> tuple[list[dict], list[dict]]:
    """The noisy measurement rows and the truth rows of population ``law`` (noise drawn with ``seed``,
    by default the example's own); each capsule's noisy contour is written into ``contours`` unless None."""
    rng = np.random.default_rng(SEED[law] + 1 if seed is None else seed)
    ell = TUBE_RADIUS_UM
    rows, truth = [], []
    for name, case in sorted(cache.items()):
        if case["law"] != law or case["outcome"] != "steady":
            continue
        obs = case["observables"]
        V = SHEAR_MODULUS_N_M * case["capillary_number"] / VISCOSITY_PA_S  # m/s
        exact = {"L_um": obs["L"] * ell, "Lp_um": obs["Lp"] * ell, "a_app_um": obs["a_app"] * ell,
                 "perimeter_um": obs["perimeter"] * ell, "vo_mm_s": obs["vo_over_V"] * V * 1e3,
                 "flow_rate_ul_min": V * math.pi * (ell * 1e-6) ** 2 * 1e9 * 60}
        row: dict = {"capsule": name, "channel": "circular", "ell_um": ell, "mu_Pa_s": VISCOSITY_PA_S}
        for column, value in exact.items():
            sigma = RELATIVE_ERROR[column] * value if column in RELATIVE_ERROR else EDGE_ERROR_UM
            row[column] = round(float(value + rng.normal(0.0, sigma)), 4)
            row[f"{column}_err"] = round(float(sigma), 4)
        row["Lp_um"] = max(row["Lp_um"], 0.0)
        rows.append(row)
        truth.append({"capsule": name, "law": law, "size_ratio": case["size_ratio"],
                      "ca": case["capillary_number"], "Gs_N_m": SHEAR_MODULUS_N_M, "Lambda": obs["Lambda"]})
        profile = np.asarray(case["profile"]) * ell
        profile[:, 0] -= area_centroid_z(profile)
        noisy = profile + rng.normal(0.0, CONTOUR_ERROR_UM, profile.shape)
        if contours is not None:
            write_csv(contours / f"{name}.csv", [{"z_um": round(z, 4), "y_um": round(y, 4)} for z, y in noisy])
    return rows, truth


def write_csv(path: Path, rows: list[dict]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--laws", nargs="+", default=["nh", "sk"])
    args = parser.parse_args()
    cache_path = HERE / "simulated.json"
    cache = json.loads(cache_path.read_text()) if cache_path.exists() else {}
    for law in args.laws:
        simulate(law, population(law), cache)
        rows, truth = measurements(law, cache)
        write_csv(HERE / f"measurements_{law}.csv", rows)
        write_csv(HERE / f"truth_{law}.csv", truth)
        print(f"{law}: {len(rows)} capsules written to {HERE / f'measurements_{law}.csv'}")


if __name__ == "__main__":
    main()
