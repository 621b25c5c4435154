"""The paper's inverse algorithm (Hu et al. 2013, §III F; physics.md §6), on a tabulated chart.

For one capsule under one law:

1. Ca starts at the middle of the chart's Ca range;
2. a/ℓ from the measured a_app/ℓ at that Ca (the chart's a_app/ℓ is monotonic in a/ℓ);
3. at that a/ℓ, the Ca where the chart's L/ℓ is within ±4 % of the measured one, and the Ca where its
   L_p/ℓ agrees within the paper's tolerance (:func:`parachute_consistent`);
4. if the two sets intersect, Ca ← the mean of the intersection and back to 2, until Ca changes by
   less than 10⁻³;
5. for each Ca of the intersection, V = v_o / (v_o/V)_chart and G_s = μ V / Ca (paper eq. 3);
6. steps 1–5 for a_app/ℓ × (1, 0.99, 1.01, 0.98, 1.02); G_s is the mean and standard deviation of all
   the values found.

The paper interpolated its charts linearly; here the chart's own interpolant is sampled on the fine grid
of :class:`~capsulekit.inverse.table.ChartTable` (1 % in Ca), and the mean of the intersection is its
integral mean in Ca.
"""

from __future__ import annotations

import math

import numpy as np

from capsulekit._typing import Array
from capsulekit.inverse.fit import CapsuleFit
from capsulekit.inverse.measurements import Capsule
from capsulekit.inverse.table import ChartTable

LENGTH_TOLERANCE = 0.04
"""Relative tolerance on L/ℓ (the paper's 2 % on ℓ and on L)."""

PARACHUTE_TOLERANCES = ((0.05, None), (0.1, 0.5), (0.2, 0.25), (math.inf, 0.15))
"""(upper L_p/ℓ, relative tolerance): below 0.05 no parachute (the chart's L_p/ℓ below 0.05 too);
0.05–0.1 ±50 %; 0.1–0.2 ±25 %; above ±15 %."""

CA_SETTLED = 1e-3
"""The iteration stops when Ca changes by less than this over two successive iterations."""

MAX_ITERATIONS = 50

APPARENT_RADIUS_SCALES = (1.0, 0.99, 1.01, 0.98, 1.02)
"""The five a_app/ℓ of step 6."""


def parachute_consistent(measured: float, chart: Array) -> np.ndarray:
    """Where the chart's L_p/ℓ agrees with the measured one within the paper's tolerance."""
    for upper, tolerance in PARACHUTE_TOLERANCES:
        if measured < upper:
            if tolerance is None:
                return chart < upper
            return np.abs(chart - measured) <= tolerance * measured
    raise AssertionError("unreachable: the last tolerance has no upper bound")


def apparent_along(table: ChartTable, ca: float) -> Array:
    """The chart's a_app/ℓ along its a/ℓ grid at ``ca``, each row's Ca clipped to its steady domain.

    The clip is this implementation's one addition to the paper's step 2: where a chart's domain ends
    at a Ca below ``ca`` (NH near Ca_max) the row's a_app/ℓ is read at its largest Ca — a_app/ℓ hardly
    varies with Ca there (paper §III E) — so that large capsules are not declared outside the chart
    by the iteration's starting Ca alone.
    """
    return table.column(table.apparent_clipped, ca)


def size_ratio_from_apparent(table: ChartTable, apparent: float, ca: float) -> float:
    """a/ℓ whose chart a_app/ℓ at ``ca`` (:func:`apparent_along`) is ``apparent``; NaN outside the chart."""
    along = apparent_along(table, ca)
    ok = np.isfinite(along)
    if ok.sum() < 2 or not (along[ok].min() <= apparent <= along[ok].max()):
        return math.nan
    return float(np.interp(apparent, along[ok], table.size_ratios[ok]))


def _one(table: ChartTable, capsule: Capsule, apparent: float) -> tuple[str, float, Array, float, str]:
    """Steps 1–4 at one a_app/ℓ: (status, a/ℓ, the intersection's Ca values, their mean, message)."""
    obs = capsule.observed
    ca_grid = table.capillary_numbers
    width = table.ca_widths
    ca = 0.5 * (ca_grid[0] + ca_grid[-1])
    for _ in range(MAX_ITERATIONS):
        a = size_ratio_from_apparent(table, apparent, ca)
        if math.isnan(a):
            along = apparent_along(table, ca)
            ok = np.isfinite(along)
            edge = table.size_ratios[ok][0 if apparent < np.nanmin(along) else -1] if ok.any() else math.nan
            return ("outside chart", math.nan, np.empty(0), math.nan,
                    (f"a_app/ℓ {apparent:.4g} is outside the chart's a_app/ℓ range at Ca {ca:.3g} "
                    f"[{np.nanmin(along):.4g}, {np.nanmax(along):.4g}]; nearest chart point a/ℓ {edge:.4g}, Ca {ca:.3g}"))
        L, Lp = table.row("L", a), table.row("Lp", a)
        length_ok = np.abs(L / obs["L"] - 1.0) <= LENGTH_TOLERANCE
        parachute_ok = parachute_consistent(obs["Lp"], Lp)
        both = np.isfinite(L) & np.isfinite(Lp) & length_ok & parachute_ok
        if not both.any():
            return ("no intersection", a, np.empty(0), math.nan,
                    (f"at a/ℓ {a:.4g} the Ca ranges of L/ℓ {obs['L']:.4g} ±4 % ({_span(ca_grid, length_ok)}) and of "
                    f"L_p/ℓ {obs['Lp']:.3g} ({_span(ca_grid, parachute_ok)}) do not intersect"))
        new = float(np.sum(width[both] * ca_grid[both]) / np.sum(width[both]))
        if abs(new - ca) < CA_SETTLED:
            return "fitted", a, ca_grid[both], new, ""
        ca = new
    return "not converged", a, ca_grid[both], ca, f"Ca did not settle to {CA_SETTLED:g} in {MAX_ITERATIONS} iterations"


def _span(ca: Array, mask: np.ndarray) -> str:
    return f"Ca {ca[mask].min():.3g}–{ca[mask].max():.3g}" if mask.any() else "none"


def paper_fit(table: ChartTable, capsule: Capsule) -> CapsuleFit:
    """The paper's algorithm (module docstring) for one capsule on one chart."""
    law, key = table.chart.law, table.chart.key
    status, a, cas, ca, message = _one(table, capsule, capsule.observed["a_app"])
    fit = CapsuleFit(capsule.capsule, law, "paper", status, key, message=message)
    if status != "fitted":
        return fit
    values = []
    for scale in APPARENT_RADIUS_SCALES:
        s, a_s, cas_s, _, _ = (status, a, cas, ca, "") if scale == 1.0 else _one(table, capsule, scale * capsule.observed["a_app"])
        if s != "fitted":
            continue
        vo_over_V = table.at("vo_over_V", np.full(len(cas_s), a_s), cas_s)
        values.append(capsule.mu_Pa_s * capsule.vo_m_s / vo_over_V / cas_s)
    Gs = np.concatenate(values)
    mean, std = float(Gs.mean()), float(Gs.std())
    perimeter = capsule.observed.get("perimeter")
    Lambda = (perimeter / (2 * math.pi * a) if perimeter is not None
              else float(table.at("Lambda", np.array(a), np.array(ca))))
    fit.size_ratio, fit.ca, fit.ca_low, fit.ca_high = a, ca, float(cas.min()), float(cas.max())
    fit.Gs_N_m, fit.Gs_low_N_m, fit.Gs_high_N_m = mean, mean - std, mean + std
    fit.Lambda, fit.vo_over_V = Lambda, float(table.at("vo_over_V", np.array(a), np.array(ca)))
    fit.message = f"{len(values)} of {len(APPARENT_RADIUS_SCALES)} a_app/ℓ perturbations fitted, {Gs.size} G_s values"
    return fit
