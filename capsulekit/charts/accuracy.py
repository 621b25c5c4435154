"""How well a chart interpolates — leave-one-out errors of its observables — and how far a resolution
is from the continuum (Richardson).

Each interior steady case is left out of its row and predicted from the others (the Ca direction),
and each interior row is left out and predicted from the other rows at its steady Ca (the a/ℓ
direction), with the chart's own interpolation (:class:`~capsulekit.charts.chart.Chart`). Leaving a
point out doubles the local grid spacing, so for a cubic interpolant these errors overestimate the
chart's own interpolation error by up to 2⁴ = 16: they are an upper bound, the one the charts issue
asks for (0.5 % on L/ℓ and v_o/V, 0.005ℓ on L_p/ℓ). Runs at points off the grid measure the
interpolant at its own spacing instead (:func:`off_grid_errors`).

A chart's resolution error (its attribute ``resolution_error``, ``benchmarks/chart_accuracy.py``) is
its difference from a finer run extrapolated to h → 0 (:func:`extrapolated_error`).
"""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np

from capsulekit._typing import Array
from capsulekit.charts.chart import Chart, OutsideChartError, clipped, row_spline


def extrapolated_error(coarse: float | Array, fine: float | Array, ratio: float, order: float) -> float | Array:
    """The discretisation error of ``coarse`` estimated from ``fine``, the same quantity ``ratio`` times finer
    (h_coarse / h_fine > 1), both where the error goes as h^order (Richardson): since
    coarse − exact = c h^p and fine − exact = c (h/ratio)^p, the error is (coarse − fine) / (1 − ratio^−p).
    """
    if not (ratio > 1.0 and order > 0.0):
        raise ValueError(f"a finer run has ratio > 1 and the error a positive order (got {ratio!r}, {order!r})")
    return (np.asarray(coarse) - np.asarray(fine)) / (1.0 - ratio ** -order)


def stored_errors(chart: Chart, attribute: str) -> dict[str, float]:
    """The chart's stored error ``attribute`` (``resolution_error`` or ``steady_error``: JSON, observable →
    absolute error over ℓ or V, with the settings that measured it), empty where it stores none."""
    value = chart.attrs.get(attribute)
    return dict(json.loads(value) if isinstance(value, str) else (value or {}))


ERROR_NAMES = {"L": "L", "Lp": "L_p", "a_app": "a_app", "vo_over_V": "v_o/V"}
"""The stored observables' errors and how :func:`describe_errors` names them."""


def describe_errors(chart: Chart) -> str:
    """The chart's stored errors in words (``capsulekit chart show``): each one standard deviation the
    inverse adds to a measurement's, lengths over ℓ, v_o over V."""
    parts, said = [], ""
    for attribute, label in (("resolution_error", "resolution"), ("steady_error", "stop criterion")):
        stored = stored_errors(chart, attribute)
        if not stored:
            continue
        values = ", ".join(f"{shown} {stored[k]:.2g}" for k, shown in ERROR_NAMES.items() if k in stored)
        how = (f"borrowed from {stored['borrowed_from']}" if "borrowed_from" in stored else
               f"against {int(stored['finer_nodes'])} nodes" + (f" and a {stored['finer_wall']:g}ℓ wall, extrapolated"
                                                               if "finer_wall" in stored else "")
               if "finer_nodes" in stored else f"settled to area tolerance {stored['area_tolerance']:g}"
               if "area_tolerance" in stored else "")
        parts.append(f"{label} {values}" + (f" ({how})" if how and how != said else ""))
        said = how
    return "; ".join(parts) if parts else "none stored: the inverse carries its interpolation error alone"


def _without(chart: Chart, steady: np.ndarray) -> Chart:
    """``chart`` with only the ``steady`` cases (a chart read from a file or one blended in a family)."""
    return replace(chart, steady=steady, data={**chart.data, "steady": steady.astype(np.int8)})


def leave_one_out(chart: Chart, name: str | tuple[str, ...]) -> dict[str, Array]:
    """Errors (predicted − stored) of observable ``name`` (or of several at once, stacked on a last
    axis) at the chart's interior steady cases.

    Returns
    -------
    ``{"ca": (n_a, n_ca), "a": (n_a, n_ca)}``: leaving the case out of its row, and leaving its row out
    of the chart; NaN where the case is not interior (a row's ends, the first and last rows, cases
    next to an unsteady one).
    """
    values = chart.values(name)
    along_ca = np.full(values.shape, math.nan)
    along_a = np.full(values.shape, math.nan)
    for i in range(len(chart.size_ratios)):
        low, high = chart.row_ranges[i]
        if math.isnan(low):
            continue
        cols = np.flatnonzero((chart.capillary_numbers >= low) & (chart.capillary_numbers <= high))
        for j in cols[1:-1]:  # leave case j out of row i: the row's spline through the others
            keep = cols[cols != j]
            x, y = chart.capillary_numbers[keep], values[i, keep]
            along_ca[i, j] = clipped(name, row_spline(x, y)(chart.capillary_numbers[j])) - values[i, j]
    for i in range(1, len(chart.size_ratios) - 1):  # leave row i out: the other rows at its Ca
        steady = chart.steady.copy()
        steady[i] = False
        reduced = _without(chart, steady)
        cols = np.flatnonzero(chart.steady[i])  # NaN where outside the reduced chart's domain
        along_a[i, cols] = reduced.tabulate(name, [chart.size_ratios[i]], chart.capillary_numbers[cols])[0] - values[i, cols]
    return {"ca": along_ca, "a": along_a}


def node_errors(errors: dict[str, Array]) -> Array:
    """Each grid node's leave-one-out error magnitude, for an interpolation error that varies over the chart.

    Parameters
    ----------
    errors
        :func:`leave_one_out`'s, observables stacked on the last axis, ``(n_a, n_ca, k)``.

    Returns
    -------
    ``(n_a, n_ca, k)``: at each node the larger magnitude of its two leave-one-out errors; nodes without
    one — a row's ends, the first and last rows, cases next to an unsteady one, unsteady nodes — take
    that of the nearest node of their row that has one, and rows with none that of the nearest row that
    has, so that a domain's edge carries the error of the nearest interior case (an interpolant is
    rarely better at its edge than inside). NaN only if the chart has no interior case at all.
    """
    node = np.fmax(np.abs(errors["ca"]), np.abs(errors["a"]))
    out = np.full(node.shape, math.nan)
    columns = np.arange(node.shape[1])
    for k in range(node.shape[2]):
        for i in range(node.shape[0]):  # along each row
            have = np.flatnonzero(np.isfinite(node[i, :, k]))
            if have.size:
                out[i, :, k] = node[i, have[np.argmin(np.abs(have[None, :] - columns[:, None]), axis=1)], k]
        rows = np.flatnonzero(np.isfinite(out[:, 0, k]))
        if rows.size:  # then across rows
            out[:, :, k] = out[rows[np.argmin(np.abs(rows[None, :] - np.arange(node.shape[0])[:, None]), axis=1)], :, k]
    return out


def around_nodes(nodes: Array, size_ratios: Array, capillary_numbers: Array, a: Array, ca: Array) -> Array:
    """The largest of ``nodes`` ``(n_a, n_ca, k)`` (NaN ignored) over the four chart nodes of the grid
    ``size_ratios`` × ``capillary_numbers`` around each point of the grid ``a`` × ``ca``:
    ``(len(a), len(ca), k)``."""
    def corners(grid: Array, at: Array) -> tuple[np.ndarray, np.ndarray]:
        low = np.clip(np.searchsorted(grid, at, side="right") - 1, 0, len(grid) - 1)
        return low, np.minimum(low + 1, len(grid) - 1)

    (i0, i1), (j0, j1) = corners(size_ratios, np.atleast_1d(a)), corners(capillary_numbers, np.atleast_1d(ca))
    return np.fmax(np.fmax(nodes[i0][:, j0], nodes[i1][:, j0]), np.fmax(nodes[i0][:, j1], nodes[i1][:, j1]))


def onset_cells(chart: Chart, a: Array, ca: Array) -> np.ndarray:
    """The points of the grid ``a`` × ``ca`` in a cell of the chart that holds the parachute's onset:
    among its four nodes' steady states, a convex rear (L_p = 0) and a parachute (L_p > 0),
    ``(len(a), len(ca))`` bool; all False for a chart without L_p.

    The observables have a kink there — as the rear caves in, L falls by some 2 % within ΔCa 0.0015 and
    then rises again with Ca (square NH, a/ℓ 1.0: docs/charts.md, "Two steady states at the onset") —
    that the chart's cubics round off over the whole cell.
    """
    if "Lp" not in chart.observables:
        return np.zeros((np.size(a), np.size(ca)), dtype=bool)
    depth = chart.observables["Lp"]
    parachute = np.where(chart.steady & np.isfinite(depth), depth > 0, np.nan).astype(float)
    kinds = around_nodes(np.stack([parachute, 1.0 - parachute], axis=-1), chart.size_ratios,
                         chart.capillary_numbers, a, ca)
    return np.asarray((kinds[..., 0] == 1.0) & (kinds[..., 1] == 1.0))


TABLE_NAMES = ("L", "Lp", "a_app", "vo_over_V")
"""The observables of :func:`error_table` and :func:`off_grid_errors`."""


def error_table(chart: Chart, names: tuple[str, ...] = TABLE_NAMES, columns: np.ndarray | None = None) -> dict[str, dict]:
    """Largest and RMS leave-one-out errors per observable and direction (relative for all but L_p,
    absolute in ℓ for L_p, whose relative error means nothing near 0); ``columns``, a mask over the
    chart's Ca grid, keeps those cases only."""
    table: dict[str, dict] = {}
    keep = slice(None) if columns is None else columns
    for name in names:
        scale = 1.0 if name == "Lp" else np.abs(chart.observables[name])
        table[name] = {direction: _largest_and_rms((np.abs(e) / scale)[:, keep])
                       for direction, e in leave_one_out(chart, name).items()}
    return table


def off_grid_errors(chart: Chart, runs: list[dict], names: tuple[str, ...] = TABLE_NAMES) -> dict[str, dict]:
    """The chart's error where it is used: interpolated − simulated at runs off its grid.

    Unlike :func:`leave_one_out` this measures the interpolant at the chart's own spacing, but each
    difference also holds the chart's cases' own stop-criterion error against a run settled further
    (``steady_error`` samples it at a few cases, and may miss where it is largest: docs/charts.md).

    Parameters
    ----------
    runs
        Each ``{"a": a/ℓ, "ca": Ca, "observables": {name: value}}`` (over ℓ, v_o over V), steady; runs
        outside the chart's domain are left out and counted.

    Returns
    -------
    Per observable ``{"max", "rms", "count", "worst_at": [a/ℓ, Ca]}`` (relative for all but L_p, absolute
    in ℓ for L_p, as :func:`error_table`), and ``"outside"``: how many runs were outside the domain.
    """
    inside = [r for r in runs if inside_domain(chart, r["a"], r["ca"])]
    table: dict[str, dict] = {"outside": {"count": len(runs) - len(inside)}}
    for name in names:
        errors = np.array([chart.interpolate(name, r["a"], r["ca"]) - r["observables"][name] for r in inside])
        scale = 1.0 if name == "Lp" else np.abs([r["observables"][name] for r in inside])
        rel = np.abs(errors) / scale
        table[name] = _largest_and_rms(rel)
        if rel.size:
            worst = inside[int(np.argmax(rel))]
            table[name]["worst_at"] = [worst["a"], worst["ca"]]
    return table


def inside_domain(chart: Chart, size_ratio: float, capillary_number: float) -> bool:
    """Whether (a/ℓ, Ca) is inside the chart's steady domain (:meth:`Chart.check_inside` does not raise)."""
    try:
        chart.check_inside(size_ratio, capillary_number)
    except OutsideChartError:
        return False
    return True


def _largest_and_rms(errors: Array) -> dict:
    finite = errors[np.isfinite(errors)]
    return {"max": float(finite.max()) if finite.size else math.nan,
            "rms": float(np.sqrt(np.mean(finite**2))) if finite.size else math.nan, "count": int(finite.size)}
