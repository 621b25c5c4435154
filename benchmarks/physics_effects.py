"""How much each effect beyond the paper moves the steady capsule, and whether a change of a/ℓ and Ca
could mimic it (membrane-physics issue, "Sensitivity"; docs/physics-effects.md).

At three (a/ℓ, Ca) points, the steady state of the base model (NH, stress-free, no bending) and of each
effect at each of its values, in the same channel and at the resolution of a chart (``ChartSpec``'s
settings, so the base runs are chart cases):

- prestress α = 0.01, 0.02, 0.05 (NH);
- area dilatation K_s/G_s = 1, 3, 10 (Evans–Skalak, against ES with K_s/G_s = 3, NH's small-strain value);
- law family: Mooney–Rivlin ψ = 0, 0.5 (ψ = 1 is NH) and SK (C = 1);
- bending k_b/(G_s ℓ²) = 0.001, 0.01, 0.05 (NH).

For each (and for the base model itself, whose refit residual is the floor of the method: the chart's
interpolation and the freedom of the refit): the change of L/ℓ, L_p/ℓ, a_app/ℓ and v_o/V, and of the whole mid-plane profile (RMS normal
distance to the base profile, both centred on their area centroid). Then the question that matters to
the inverse: refit (a/ℓ, Ca) of the *base* chart to the effect's L, L_p and a_app (least squares with
the inverse's default errors) and report what is left — the profile's RMS distance to the refitted
chart profile and the v_o/V difference. An effect whose residual is below a recording's edge error
(0.5 µm at ℓ = 27.3 µm, the paper's channel: 0.018ℓ) and whose v_o/V residual is below the velocity
error (2 %) is **absorbed**: a profile cannot tell it from a change of a/ℓ or Ca.

The channel is the tube (``--geometry circular``: axisymmetric runs, 33 meridian nodes, a few seconds
each, refitted on the shipped NH tube chart) or the square channel (``--geometry square``, 2562 nodes,
refitted on the shipped square NH chart). Every run starts from the base chart's steady shape at the
same (a/ℓ, Ca) when the chart has one there (a continuation, as a chart sweep does: the same steady
state, fewer evaluations), and each finished run is appended to ``--cache`` (JSON lines), so that an
interrupted study resumes where it stopped.

    python benchmarks/physics_effects.py --json physics_effects.json          # tube, ~5 min
    python benchmarks/physics_effects.py --geometry square --cache square.runs.jsonl --json square.json
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
from scipy.optimize import least_squares

from capsulekit.charts import ChartSpec, OutsideChartError, read_charts, run_case, shipped_path
from capsulekit.charts.chart import area_centroid_z, find_chart
from capsulekit.charts.sweep import seed_shapes
from capsulekit.errors import ParameterError
from capsulekit.inverse.likelihood import polygon_distances

POINTS = ((0.9, 0.05), (1.0, 0.04), (1.1, 0.03))
"""(a/ℓ, Ca) of the study: a slug, a shallow parachute and a deep one, inside the NH tube chart."""

EFFECTS = {
    "none": [({}, "base model (floor)")],
    "prestress": [({"prestress": a}, f"α = {a:g}") for a in (0.01, 0.02, 0.05)],
    "area-dilatation": [({"law": "es", "law_parameters": {"dilatation_ratio": k}}, f"ES K_s/G_s = {k:g}")
                        for k in (1.0, 3.0, 10.0)],
    "law-family": [({"law": "mr", "law_parameters": {"nh_fraction": p}}, f"MR ψ = {p:g}") for p in (0.0, 0.5)]
                  + [({"law": "sk"}, "SK C = 1")],
    "bending": [({"bending_modulus": k}, f"k_b = {k:g}") for k in (0.001, 0.01, 0.05)],
}

SIGMA = {"L": 0.02, "Lp": 0.02, "a_app": 0.01}
"""The inverse's default errors (capsulekit.inverse.measurements.DEFAULT_ERRORS): L and a_app relative,
L_p absolute in ℓ."""

EDGE_ERROR = 0.5 / 27.34
"""A recording's edge error in ℓ: 0.5 µm (the inverse's CONTOUR_ERROR_UM) in the paper's channel
(ℓ = √(57.5 × 52)/2 = 27.34 µm)."""

VELOCITY_ERROR = 0.02


def centred(profile: np.ndarray) -> np.ndarray:
    return profile - np.array([area_centroid_z(profile), 0.0])


def profile_distance(a: np.ndarray, b: np.ndarray) -> float:
    """RMS distance of the points of profile ``a`` to the polygon ``b`` (both centred) [ℓ]."""
    return float(np.sqrt(np.mean(polygon_distances(centred(a), centred(b)[None])[0] ** 2)))


def refit(chart, observed: dict) -> tuple[float, float, float]:
    """(a/ℓ, Ca, χ²) of the base chart closest to ``observed``'s L, L_p, a_app."""
    def residual(x):
        a, log_ca = x
        try:
            got = {k: chart.interpolate(k, a, math.exp(log_ca)) for k in SIGMA}
        except OutsideChartError:
            return np.full(len(SIGMA), 1e3)
        return np.array([(got[k] - observed[k]) / (SIGMA[k] * (1.0 if k == "Lp" else observed[k])) for k in SIGMA])

    best = None
    for a0 in (observed["a"] - 0.03, observed["a"], observed["a"] + 0.03):
        for f in (0.6, 1.0, 1.6):
            fit = least_squares(residual, [a0, math.log(observed["Ca"] * f)], diff_step=1e-4)
            if best is None or fit.cost < best.cost:
                best = fit
    return float(best.x[0]), float(math.exp(best.x[1])), float(2 * best.cost)


class RunCache:
    """Finished runs by their settings, kept in a JSON-lines file (one line appended per run)."""

    def __init__(self, path: Path | None):
        self.path, self.runs = path, {}
        if path is not None and path.exists():
            for line in path.read_text().splitlines():
                if line.strip():
                    entry = json.loads(line)
                    self.runs[entry["key"]] = entry

    def get(self, key: str) -> SimpleNamespace | None:
        entry = self.runs.get(key)
        if entry is None:
            return None
        return SimpleNamespace(observables=entry["observables"], profile=np.asarray(entry["profile"]), steady=True,
                               evaluations=entry["evaluations"], wall_time_s=entry["wall_time_s"])

    def put(self, key: str, r) -> None:
        entry = {"key": key, "observables": r.observables, "profile": np.asarray(r.profile).tolist(),
                 "evaluations": r.evaluations, "wall_time_s": r.wall_time_s}
        self.runs[key] = entry
        if self.path is not None:
            with self.path.open("a") as f:
                f.write(json.dumps(entry) + "\n")


def steady_state(geometry: str, nodes: int | None, a: float, ca: float, law: str = "nh", *,
                 start_shape: np.ndarray | None = None, cache: RunCache | None = None, **physics):
    """The steady chart case (a/ℓ, Ca) of ``law`` with these physics parameters, continued from
    ``start_shape`` when given (exits if not steady)."""
    key = json.dumps([geometry, nodes, a, ca, law, physics], sort_keys=True)
    if cache is not None and (hit := cache.get(key)) is not None:
        return hit
    spec = ChartSpec(law=law, geometry=geometry, size_ratios=(a,), capillary_numbers=(ca,), nodes=nodes, **physics)
    r = run_case(spec, (0, 0), start_shape=start_shape, start=None if start_shape is None else (0, 0), check_tip=False)
    if not r.steady:
        raise SystemExit(f"{law} {physics} at a/ℓ {a}, Ca {ca}: {r.outcome} ({r.reason})")
    if cache is not None:
        cache.put(key, r)
    return r


def markdown(study: dict) -> str:
    """The study's table for docs/physics-effects.md (lengths over ℓ)."""
    header = ("| a/ℓ, Ca | effect | ΔL/ℓ | ΔL_p/ℓ | Δa_app/ℓ | Δv_o/V | profile moved | refit a/ℓ, Ca | "
              "left after refit: profile | v_o/V | verdict |")
    lines = [header, "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in study["rows"]:
        lines.append(f"| {r['a']:g}, {r['Ca']:g} | {r['variant']} | {r['d_L']:+.3f} | {r['d_Lp']:+.3f} | "
                     f"{r['d_a_app']:+.4f} | {100 * r['d_vo_over_V']:+.2f} % | {r['profile_change']:.4f} | "
                     f"{r['refit_a']:.3f}, {r['refit_Ca']:.4f} | {r['refit_profile_residual']:.4f} | "
                     f"{100 * r['refit_vo_residual']:+.2f} % | {'absorbed' if r['absorbed'] else '**visible**'} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--table", type=Path, default=None, help="Print the markdown table of a saved study and stop.")
    parser.add_argument("--geometry", default="circular", choices=("circular", "square"))
    parser.add_argument("--chart", type=Path, default=None, help="Base NH chart file for the refit (default: shipped).")
    parser.add_argument("--nodes", type=int, default=None)
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--cache", type=Path, default=None, help="JSON-lines file of finished runs (resumable).")
    args = parser.parse_args()
    if args.table:
        print(markdown(json.loads(args.table.read_text())))
        return
    chart = find_chart(read_charts(args.chart or shipped_path()), law="nh", geometry=args.geometry)
    rows = []
    cache = RunCache(args.cache)
    t0 = time.perf_counter()
    for a, ca in POINTS:
        start = None  # the tube's runs start from rest (as in the recorded table); the square's from the chart
        if args.geometry == "square":
            point = ChartSpec(law="nh", geometry="square", size_ratios=(a,), capillary_numbers=(ca,), nodes=args.nodes)
            with contextlib.suppress(ParameterError):  # another resolution or no steady state there: from rest
                start = seed_shapes(point, chart).get((0, 0))

        def run(law="nh", a=a, ca=ca, start=start, **physics):
            r = steady_state(args.geometry, args.nodes, a, ca, law, start_shape=start, cache=cache, **physics)
            print(f"    ran {law} {physics}: {r.evaluations} evaluations, {r.wall_time_s:.0f} s", flush=True)
            return r

        base = run()
        es_base = run(law="es", law_parameters={"dilatation_ratio": 3.0})
        print(f"a/ℓ {a}, Ca {ca}: base L {base.observables['L']:.4f}, Lp {base.observables['Lp']:.4f}, "
              f"v_o/V {base.observables['vo_over_V']:.4f} ({time.perf_counter() - t0:.0f} s)", flush=True)
        for effect, variants in EFFECTS.items():
            for settings, label in variants:
                r = base if effect == "none" else run(**settings)
                reference = es_base if effect == "area-dilatation" else base
                obs = {k: r.observables[k] for k in ("L", "Lp", "a_app", "vo_over_V")}
                fa, fca, chi2 = refit(chart, {**obs, "a": a, "Ca": ca})
                fitted = chart.profile(fa, fca)
                row = {"a": a, "Ca": ca, "effect": effect, "variant": label,
                       **{f"d_{k}": obs[k] - reference.observables[k] for k in obs},
                       "profile_change": profile_distance(r.profile, reference.profile),
                       "refit_a": fa, "refit_Ca": fca, "refit_chi2": chi2,
                       "refit_profile_residual": profile_distance(r.profile, fitted),
                       "refit_vo_residual": obs["vo_over_V"] / chart.interpolate("vo_over_V", fa, fca) - 1.0}
                row["absorbed"] = bool(row["refit_profile_residual"] < EDGE_ERROR
                                       and abs(row["refit_vo_residual"]) < VELOCITY_ERROR and chi2 < 1.0)
                rows.append(row)
                print(f"  {label:18s} dL {row['d_L']:+.4f} dLp {row['d_Lp']:+.4f} da_app {row['d_a_app']:+.4f} "
                      f"dv {row['d_vo_over_V']:+.4f} profile {row['profile_change']:.4f} | refit a {fa:.3f} "
                      f"Ca {fca:.4f} chi2 {chi2:.2f} residual {row['refit_profile_residual']:.4f}ℓ "
                      f"v {row['refit_vo_residual']:+.4f} {'absorbed' if row['absorbed'] else 'VISIBLE'}", flush=True)
    out = {"geometry": args.geometry, "chart": chart.key, "edge_error_ell": EDGE_ERROR,
           "velocity_error": VELOCITY_ERROR, "seconds": time.perf_counter() - t0,
           "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "rows": rows}
    if args.json:
        args.json.write_text(json.dumps(out, indent=1))
    print(f"{len(rows)} effect runs in {out['seconds']:.0f} s")


if __name__ == "__main__":
    main()
