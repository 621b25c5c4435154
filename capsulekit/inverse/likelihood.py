"""The likelihood fit of one capsule: (a/ℓ, Ca) from all its observables at once, and G_s with its interval.

Beyond the paper (§III F uses L and L_p with fixed tolerances): every measured observable y_k — L/ℓ,
L_p/ℓ, a_app/ℓ, and where measured P/ℓ and v_o/V (when the flow rate gives V) — enters

    χ²(a/ℓ, Ca) = Σ_k (y_k − f_k(a/ℓ, Ca))² / (σ_k² + s_k²),

σ_k the measurement's standard deviation, s_k the chart's own (:mod:`capsulekit.inverse.table`),
evaluated on the chart's fine grid. The chart's error varies over the chart (larger where the parachute
forms and next to Ca_max), but s_k is one number per capsule: the largest of the chart's error over
the region the capsule's fit can be in (:func:`local_chart_error`: the 68 % region of a first fit with
the chart's error where it is smooth). Letting s_k vary over the χ² surface instead draws a fit to where
the chart states a large error (its χ² is smaller there), and the Gaussian's normalisation Σ ln s_k²
that would prevent it pushes the fit away from there just as wrongly: a noise-free capsule at
(a/ℓ 0.9, Ca_max) of the NH tube chart was fitted at Ca 0.0995 for 0.11, its interval excluding the
truth. The best fit is its minimum; the 68 % interval of each quantity —
a/ℓ, Ca, and G_s(a/ℓ, Ca) = μ V / Ca — is its range over the region χ² ≤ χ²_min + 1 (the profile
likelihood of a one-dimensional quantity), G_s's widened in quadrature by the relative errors of μ and
of V (v_o / (v_o/V)_chart, or the flow rate's V).

With a recorded contour the profile-derived scalars give way to the whole contour (they are measured on
it: counting both would count the edge twice): around the scalar fit (χ² ≤ χ²_min + :data:`SEARCH_DELTA`)
the chart's interpolated steady profile is compared with the contour, both centred at their area
centroid,

    χ²_contour = N_eff · mean_i d_i² / σ_c²,

d_i the normal distance of contour point i to the chart profile, σ_c the contour's edge error combined
with the chart's, N_eff (:data:`CONTOUR_SAMPLES`) the number of independent samples along the contour
(edge errors are correlated over a few microns), plus the v_o/V term when the flow rate is known.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange
from scipy.stats import chi2 as chi2_distribution

from capsulekit._typing import Array
from capsulekit.charts.cases import resample_closed
from capsulekit.charts.chart import OutsideChartError, area_centroid_z
from capsulekit.inverse.fit import CapsuleFit
from capsulekit.inverse.measurements import Capsule
from capsulekit.inverse.table import ChartTable

INTERVAL_DELTA = 1.0
"""Δχ² of the 68.3 % interval of a one-dimensional quantity."""

SEARCH_DELTA = 25.0
"""Δχ² of the scalar fit's region in which the contour fit searches (5 standard deviations)."""

CONTOUR_SAMPLES = 32
"""N_eff: independent samples along a recorded contour."""

CONTOUR_POINTS = 64
"""Points the recorded contour is resampled to (equally spaced in arc length)."""

CONTOUR_GRID = 25
"""Sub-grid points per direction of the contour fit."""

CONTOUR_ERROR_UM = 0.5
"""Default edge error of a recorded contour, one standard deviation [µm]."""

OUTSIDE_P_VALUE = 1e-3
"""A best fit on the domain's edge with a goodness-of-fit p-value below this is "outside chart"."""

ONSET_NOTE = "fitted where the parachute forms, which the chart interpolates least well"
"""Added to the message of a fit whose 68 % region reaches a chart cell of the parachute's onset
(:meth:`~capsulekit.inverse.table.ChartTable.at_onset`); for a 3D chart with :data:`ONSET_NOTE_3D`."""

ONSET_NOTE_3D = "and a bending-free membrane's L_p is not unique to 0.02ℓ there (docs/charts.md)"
"""The 3D charts' addition: two stationary rears 0.02ℓ apart in L_p at the square NH and SK charts'
onset (a/ℓ 1.0, Ca 0.0115–0.0125); the axisymmetric tube's starts met at one state."""

PROFILE_SCALARS = ("L", "Lp", "a_app", "perimeter")
"""The observables measured on the contour (replaced by it in a contour fit)."""


BAND_SIGMAS = 8.0
"""Grid points whose a_app/ℓ is further than this many standard deviations from the measured one are
not evaluated (their χ² is at least this squared): +inf in :func:`chi2_surface`."""


def chi2_surface(table: ChartTable, capsule: Capsule, names: tuple[str, ...] | None = None) -> Array:
    """χ²(a/ℓ, Ca) on the table's grid, ``(n, m)``: NaN outside the domain, +inf where a_app/ℓ alone is
    more than :data:`BAND_SIGMAS` away (module docstring)."""
    names = tuple(n for n in (names or tuple(capsule.observed)) if n in capsule.observed)
    reach = BAND_SIGMAS * math.hypot(capsule.error["a_app"], table.model_error["a_app"])
    low, high = table.apparent_bounds[:, 0], table.apparent_bounds[:, 1]
    rows = np.flatnonzero((high >= capsule.observed["a_app"] - reach) & (low <= capsule.observed["a_app"] + reach))
    total = np.full(table.values["L"].shape, np.inf)
    total[~table.inside] = np.nan
    if rows.size:
        var = capsule.error["a_app"] ** 2 + table.model_error["a_app"] ** 2
        band = (capsule.observed["a_app"] - table.values["a_app"][rows]) ** 2 / var
        near = ~(band > BAND_SIGMAS**2)  # NaN (outside the domain) stays in, to stay NaN
        values = band[near]
        for n in names:
            if n != "a_app":
                var = capsule.error[n] ** 2 + table.model_error[n] ** 2
                values += (capsule.observed[n] - table.values[n][rows][near]) ** 2 / var
        band[near] = values
        band[~near] = np.inf
        total[rows] = band
    return total


def fit_surface(table: ChartTable, capsule: Capsule, *, contour_error_um: float = CONTOUR_ERROR_UM,
                contour_samples: int = CONTOUR_SAMPLES) -> tuple[Array, Array, Array]:
    """The χ² the likelihood fit minimises and where: (a/ℓ, Ca, χ²), each ``(p, q)`` — the chart table's
    grid from the capsule's scalars (:func:`chi2_surface`) or, with a recorded contour, the contour's
    sub-grid (module docstring). Nowhere finite when a_app/ℓ is outside the chart."""
    surface = chi2_surface(table, capsule)
    if capsule.contour is None or not np.isfinite(surface).any():
        a, ca = np.meshgrid(table.size_ratios, table.capillary_numbers, indexing="ij")
        return a, ca, surface
    region = surface <= np.nanmin(surface) + SEARCH_DELTA
    return _contour_surface(table, capsule, capsule.contour, region, contour_error_um, contour_samples)


def local_chart_error(table: ChartTable, capsule: Capsule, *, contour_error_um: float = CONTOUR_ERROR_UM,
                      contour_samples: int = CONTOUR_SAMPLES) -> dict[str, float]:
    """The chart's standard deviation per observable for this capsule (module docstring): the largest
    of the chart's error (:meth:`~capsulekit.inverse.table.ChartTable.error_at`) over the 68 % region of
    the fit with its error where smooth; that error itself when the chart states one number, or when
    the capsule is outside the chart."""
    return _region_error(table, capsule, contour_error_um, contour_samples)[0]


def _region_error(table: ChartTable, capsule: Capsule, contour_error_um: float,
                  contour_samples: int) -> tuple[dict[str, float], tuple | None]:
    """:func:`local_chart_error`, and the first fit's surface (:func:`fit_surface`) where it computed one."""
    if not table.excess:
        return dict(table.model_error), None
    first = fit_surface(table.stating({}), capsule, contour_error_um=contour_error_um, contour_samples=contour_samples)
    a_grid, ca_grid, surface = first
    if not np.isfinite(surface).any():
        return dict(table.model_error), first
    region = np.flatnonzero(surface.ravel() <= np.nanmin(surface) + INTERVAL_DELTA)
    a, ca = a_grid.ravel()[region], ca_grid.ravel()[region]
    return {n: float(np.max(table.error_at(n, a, ca))) for n in table.model_error}, first


def likelihood_fit(table: ChartTable, capsule: Capsule, *, contour_error_um: float = CONTOUR_ERROR_UM,
                   contour_samples: int = CONTOUR_SAMPLES, chart_error: dict[str, float] | None = None) -> CapsuleFit:
    """The likelihood fit (module docstring) of one capsule on one chart.

    ``chart_error``: the chart's standard deviation per observable to weigh this capsule by (several
    laws fitted under one noise model, :func:`~capsulekit.inverse.analysis.infer`); by default
    :func:`local_chart_error`. Kept in the fit's ``chart_error``.
    """
    first = None
    if chart_error is None:
        chart_error, first = _region_error(table, capsule, contour_error_um, contour_samples)
    same = all(chart_error.get(n, v) == v for n, v in table.model_error.items())
    table = table.stating(chart_error)
    fit = CapsuleFit(capsule.capsule, table.chart.law, "likelihood", "fitted", table.chart.key,
                     chart_error=dict(chart_error))
    a_grid, ca_grid, surface = first if first is not None and same else fit_surface(
        table, capsule, contour_error_um=contour_error_um, contour_samples=contour_samples)
    if not np.isfinite(surface).any():
        fit.status = "outside chart"
        fit.message = (f"a_app/ℓ {capsule.observed['a_app']:.4g} is more than {BAND_SIGMAS:g} standard deviations "
                       f"from every a_app/ℓ of the chart ({np.nanmin(table.apparent_bounds):.4g}–"
                       f"{np.nanmax(table.apparent_bounds):.4g})")
        return fit
    names = tuple(capsule.observed)
    if capsule.contour is not None:
        fit.surface = (a_grid, ca_grid, surface)  # small (a sub-grid): kept for the population
        names = tuple(n for n in names if n not in PROFILE_SCALARS)
        fit.uses_contour = True
    best = np.unravel_index(np.nanargmin(surface), surface.shape)
    chi2_min = float(surface[best])
    inside = np.flatnonzero(surface.ravel() <= chi2_min + INTERVAL_DELTA)
    a_pts, ca_pts = a_grid.ravel()[inside], ca_grid.ravel()[inside]
    a, ca = float(a_grid[best]), float(ca_grid[best])
    Gs = shear_modulus(table, capsule, a_pts, ca_pts)
    relative = math.hypot(capsule.relative_error["mu"],
                          capsule.relative_error["V"] if capsule.has_flow_rate else capsule.relative_error["vo"])
    g = float(shear_modulus(table, capsule, np.array([a]), np.array([ca]))[0])
    spread_low, spread_high = math.log(g / np.nanmin(Gs)), math.log(np.nanmax(Gs) / g)
    fit.size_ratio, fit.ca = a, ca
    fit.size_ratio_low, fit.size_ratio_high = float(a_pts.min()), float(a_pts.max())
    fit.ca_low, fit.ca_high = float(ca_pts.min()), float(ca_pts.max())
    fit.Gs_N_m = g
    fit.Gs_low_N_m = g * math.exp(-math.hypot(spread_low, relative))
    fit.Gs_high_N_m = g * math.exp(math.hypot(spread_high, relative))
    perimeter = capsule.observed.get("perimeter")
    fit.Lambda = (perimeter / (2 * math.pi * a) if perimeter is not None
                  else float(chart_value(table, "Lambda", np.array(a), np.array(ca))))
    fit.vo_over_V = float(chart_value(table, "vo_over_V", np.array(a), np.array(ca)))
    fit.residuals = {n: float((capsule.observed[n] - table.at(n, np.array(a), np.array(ca))) /
                              math.hypot(capsule.error[n], table.model_error[n])) for n in tuple(capsule.observed)}
    measured = (contour_samples if fit.uses_contour else 0) + len(names)
    fit.chi2, fit.dof = chi2_min, max(measured - 2, 0)
    p = float(chi2_distribution.sf(chi2_min, fit.dof)) if fit.dof > 0 else math.nan
    if _on_edge(surface, best) and p < OUTSIDE_P_VALUE:
        fit.status = "outside chart"
        fit.message = (f"the best fit lies on the edge of the chart's steady domain with χ² {chi2_min:.3g} for "
                       f"{fit.dof} degrees of freedom: nearest chart point a/ℓ {a:.4g}, Ca {ca:.3g}")
    else:
        fit.message = f"χ²/dof {fit.chi2_per_dof:.3g} (p = {p:.2g})" if fit.dof > 0 else "exactly determined"
    if table.at_onset(a_pts, ca_pts):
        fit.message += f"; {ONSET_NOTE}" + (f", {ONSET_NOTE_3D}" if table.chart.attrs.get("solver") == "3d" else "")
    return fit


def shear_modulus(table: ChartTable, capsule: Capsule, a: Array, ca: Array) -> Array:
    """G_s = μ V / Ca [N/m] on the points (a, ca): V from the flow rate, else v_o over the chart's v_o/V
    (:func:`chart_value`)."""
    if capsule.has_flow_rate:
        return capsule.mu_Pa_s * capsule.mean_velocity_m_s / ca
    return capsule.mu_Pa_s * capsule.vo_m_s / chart_value(table, "vo_over_V", a, ca) / ca


def chart_value(table: ChartTable, name: str, a: Array, ca: Array) -> Array:
    """The chart's ``name`` at the points (a, ca): the fine table's bilinear reading, and where that is
    NaN (a contour sub-grid point between a fine node inside the domain and one outside, on the domain's
    edge) the chart's own interpolant; NaN outside the chart's domain. Before 2026-12-25 such a point
    gave G_s and Λ NaN: a contour fit on the edge (NH next to Ca_max) was "fitted" without them and left
    out of its population."""
    values = np.array(table.at(name, a, ca), dtype=float)
    flat = values.reshape(-1)
    size_ratios, capillary_numbers = (np.broadcast_to(x, values.shape).reshape(-1) for x in (a, ca))
    for k in np.flatnonzero(~np.isfinite(flat)):
        try:
            flat[k] = table.chart.interpolate(name, float(size_ratios[k]), float(capillary_numbers[k]))
        except OutsideChartError:
            pass
    return values


def contour_variance(table: ChartTable, capsule: Capsule, contour_error_um: float = CONTOUR_ERROR_UM) -> float:
    """σ_c² of the contour χ² (module docstring), over ℓ²: the edge error combined with the chart's (half
    its error on L, the length two edges make)."""
    return (contour_error_um / capsule.ell_um) ** 2 + (table.model_error["L"] / 2) ** 2


def _on_edge(surface: Array, index: tuple) -> bool:
    """Whether grid point ``index`` has a neighbour outside the domain or the grid."""
    for axis in range(surface.ndim):
        for step in (-1, 1):
            k = list(index)
            k[axis] += step
            if not 0 <= k[axis] < surface.shape[axis] or not np.isfinite(surface[tuple(k)]):
                return True
    return False


def _contour_surface(table: ChartTable, capsule: Capsule, contour: Array, region: np.ndarray,
                     contour_error_um: float, samples: int) -> tuple[Array, Array, Array]:
    """The contour χ² (module docstring) around ``region``: (a, Ca, χ²), each ``(p, q)``.

    Two passes of a :data:`CONTOUR_GRID`² sub-grid: over the bounding box of ``region``, then over the
    box of the first pass's points within :data:`SEARCH_DELTA` of its minimum, one first-pass cell wider
    on each side (so the 68 % region lies inside it at a fraction of the first pass's spacing).
    """
    recorded = resample_closed(contour, CONTOUR_POINTS)
    recorded[:, 0] -= area_centroid_z(recorded)
    sigma2 = contour_variance(table, capsule, contour_error_um)
    rows, cols = np.nonzero(region)
    a_box = (table.size_ratios[rows.min()], table.size_ratios[rows.max()])
    ca_box = (table.capillary_numbers[cols.min()], table.capillary_numbers[cols.max()])
    for _ in range(2):
        a_sub = np.linspace(*a_box, CONTOUR_GRID)
        ca_sub = np.geomspace(*ca_box, CONTOUR_GRID)
        profiles = table.chart.tabulate("profile", a_sub, ca_sub).reshape(-1, *table.chart.values("profile").shape[2:])
        flat = np.full(len(profiles), np.nan)
        ok = np.flatnonzero(np.isfinite(profiles).all(axis=(1, 2)))
        if ok.size:
            d = polygon_distances(recorded, np.ascontiguousarray(profiles[ok]))
            flat[ok] = samples * np.mean(d**2, axis=1) / sigma2
        surface = flat.reshape(CONTOUR_GRID, CONTOUR_GRID)
        a_grid, ca_grid = np.meshgrid(a_sub, ca_sub, indexing="ij")
        if "vo_over_V" in capsule.observed:
            var = capsule.error["vo_over_V"] ** 2 + table.model_error["vo_over_V"] ** 2
            surface += (capsule.observed["vo_over_V"] - table.at("vo_over_V", a_grid, ca_grid)) ** 2 / var
        if not np.isfinite(surface).any():
            break
        near = np.argwhere(surface <= np.nanmin(surface) + SEARCH_DELTA)
        (i0, j0), (i1, j1) = near.min(axis=0), near.max(axis=0)
        i0, j0, i1, j1 = max(i0 - 1, 0), max(j0 - 1, 0), min(i1 + 1, CONTOUR_GRID - 1), min(j1 + 1, CONTOUR_GRID - 1)
        a_box, ca_box = (a_sub[i0], a_sub[i1]), (ca_sub[j0], ca_sub[j1])
    return a_grid, ca_grid, surface


@njit(cache=True, parallel=True)
def polygon_distances(points: Array, polygons: Array) -> Array:  # pragma: no cover - numba
    """Distance of each point ``(k, 2)`` to each closed polygon ``(p, n, 2)`` (its nearest segment): ``(p, k)``."""
    out = np.empty((polygons.shape[0], points.shape[0]))
    n = polygons.shape[1]
    for q in prange(polygons.shape[0]):
        for k in range(points.shape[0]):
            px, py = points[k, 0], points[k, 1]
            best = np.inf
            for m in range(n):
                ax, ay = polygons[q, m, 0], polygons[q, m, 1]
                bx, by = polygons[q, (m + 1) % n, 0], polygons[q, (m + 1) % n, 1]
                ex, ey = bx - ax, by - ay
                length2 = ex * ex + ey * ey
                t = ((px - ax) * ex + (py - ay) * ey) / length2 if length2 > 0 else 0.0
                t = min(max(t, 0.0), 1.0)
                dx, dy = px - ax - t * ex, py - ay - t * ey
                best = min(best, dx * dx + dy * dy)
            out[q, k] = np.sqrt(best)
    return out
