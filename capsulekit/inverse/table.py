"""A chart tabulated on a fine (a/ℓ, Ca) grid, with its own error per observable: what the inverse reads.

The chart's interpolant (:class:`~capsulekit.charts.Chart`) is evaluated once on a fine grid — a/ℓ
evenly, Ca evenly in log Ca (the fits' resolution is a fraction of a percent of Ca everywhere) — so
that the paper's algorithm and the likelihood fits of a whole batch are array operations on it.

The chart's own error, a standard deviation per observable that the likelihood adds to the
measurement's, has three parts, added in quadrature:

- *interpolation*: the leave-one-out error of the chart (:mod:`capsulekit.charts.accuracy`) divided
  by :data:`LOO_TO_INTERPOLATION` — leaving a node out doubles the local spacing, and the cubic row
  splines' error falls with its fourth power at most (16×), the linear domain edges with the square
  (4×): 4 is the conservative end. In a cell of the chart that holds the parachute's onset (a convex
  rear and a parachute among its four nodes), where the observables have a kink, it is 2
  (:data:`LOO_AT_ONSET`): there a kink's interpolation error falls with the spacing's first power,
  and over 4 the square NH chart's error at the cases of a denser chart off its grid reached 2.4
  (L) and 3.1 (L_p) standard deviations, 3.6 in L at a/ℓ 1.0, Ca 0.0115–0.0135 (docs/inverse.md).
  It varies over the chart (large where the parachute forms and next to Ca_max, small inside): at
  each point of the fine grid it is the largest of the four chart nodes around it
  (:func:`~capsulekit.charts.accuracy.node_errors`), and never less than the chart-wide RMS, so that
  where the chart is smooth the error is the one number per observable it carried before 2026-12-25
  (``model_error``), and above it by ``excess``. A fit weighs each capsule by the largest of it over
  the region the capsule is fitted in (:func:`~capsulekit.inverse.likelihood.local_chart_error`);
- *steady*: the chart's stored ``steady_error`` (the largest difference over its sample cases between
  the stored state and the same case settled to a tighter stop criterion, docs/charts.md), carried
  always: a capsule at the chart's own resolution settled further differs by it;
- *resolution*: the chart's stored ``resolution_error`` (the largest difference from one resolution
  finer over its sample cases — a 3D chart's extrapolated to the continuum from a finer capsule mesh
  and a finer wall —, docs/charts.md), taken as one standard deviation; left out with
  ``resolution=False`` for capsules simulated at the chart's own resolution (identical twins).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np

from capsulekit._typing import Array
from capsulekit.charts import Chart
from capsulekit.charts.accuracy import around_nodes, leave_one_out, node_errors, onset_cells, stored_errors

FIELDS = ("L", "Lp", "a_app", "perimeter", "vo_over_V", "Lambda")
"""The observables tabulated (summary.json's names; lengths over ℓ, v_o over V)."""

SIZE_RATIO_POINTS = 281
"""Fine grid points in a/ℓ (0.00125 apart over the shipped charts' 0.85–1.2)."""

CAPILLARY_POINTS = 401
"""Fine grid points in log Ca (1 % apart over a decade and a half)."""

LOO_TO_INTERPOLATION = 4.0
"""Leave-one-out error over the chart's own interpolation error (module docstring)."""

LOO_AT_ONSET = 2.0
"""The same in the chart's cells that hold the parachute's onset
(:func:`~capsulekit.charts.accuracy.onset_cells`; module docstring)."""

RESOLUTION_STAND_IN = {"perimeter": "L"}
"""Observables without a stored resolution error borrow another's (the perimeter that of the length)."""


@dataclass(frozen=True, eq=False)
class ChartTable:
    """One chart on a fine grid.

    Attributes
    ----------
    chart
        The chart.
    size_ratios, capillary_numbers
        The fine grid, ``(n,)`` and ``(m,)``.
    values
        Each of :data:`FIELDS` on the grid, ``(n, m)``, NaN outside the chart's steady domain.
    model_error
        The chart's own standard deviation per observable where it is smooth (module docstring), in
        its units: one number each.
    excess
        Where the chart's local interpolation error is above its chart-wide one, the difference in
        quadrature, ``(n, m)`` per observable (module docstring): the standard deviation at a point
        is √(model_error² + excess²) (:meth:`error_at`). Empty: one number everywhere.
    onset
        The fine grid's points in a chart cell that holds the parachute's onset
        (:func:`~capsulekit.charts.accuracy.onset_cells`), ``(n, m)`` bool; None: not known.
    """

    chart: Chart
    size_ratios: Array
    capillary_numbers: Array
    values: dict[str, Array]
    model_error: dict[str, float]
    inside: np.ndarray = field(repr=False)
    excess: dict[str, Array] = field(default_factory=dict, repr=False)
    onset: np.ndarray | None = field(default=None, repr=False)

    @classmethod
    def from_chart(cls, chart: Chart, *, resolution: bool = True, size_ratio_points: int = SIZE_RATIO_POINTS,
                   capillary_points: int = CAPILLARY_POINTS) -> ChartTable:
        """Tabulate ``chart`` (about 1 s for a shipped chart), with or without its resolution error."""
        names = tuple(n for n in FIELDS if n in chart.observables)
        ok = ~np.isnan(chart.row_ranges[:, 0])
        a = np.linspace(chart.size_ratios[ok].min(), chart.size_ratios[ok].max(), size_ratio_points)
        ca = np.geomspace(np.nanmin(chart.row_ranges[:, 0]), np.nanmax(chart.row_ranges[:, 1]), capillary_points)
        stacked = chart.tabulate(names, a, ca)
        values = {n: stacked[..., k] for k, n in enumerate(names)}
        errors = leave_one_out(chart, names)
        widest = around_nodes(node_errors(errors), chart.size_ratios, chart.capillary_numbers, a, ca)
        onset = onset_cells(chart, a, ca)
        widest /= np.where(onset, LOO_AT_ONSET, LOO_TO_INTERPOLATION)[..., None]
        wide = _chart_wide(errors, names)
        excess = {n: np.sqrt(np.maximum(np.nan_to_num(widest[..., k]) ** 2 - wide[n] ** 2, 0.0))
                  for k, n in enumerate(names)}
        return cls(chart, a, ca, values, model_errors(chart, names, resolution=resolution, errors=errors),
                   np.asarray(np.isfinite(stacked).all(axis=-1)), excess, onset)

    @cached_property
    def ca_widths(self) -> Array:
        """The width in Ca each fine Ca node stands for (an integral over Ca is Σ width f)."""
        return np.gradient(self.capillary_numbers)

    @cached_property
    def apparent_clipped(self) -> Array:
        """a_app/ℓ ``(n, m)`` with each row's Ca clipped to its domain (the row's first or last steady
        value beyond it), NaN on rows outside the chart: the paper's step 2 (:mod:`.paper`)."""
        out = np.full(self.values["a_app"].shape, np.nan)
        for i, row in enumerate(self.inside):
            idx = np.flatnonzero(row)
            if idx.size:
                out[i] = self.values["a_app"][i, np.clip(np.arange(row.size), idx[0], idx[-1])]
        return out

    def row(self, name: str, size_ratio: float) -> Array:
        """``name`` along the whole Ca grid at ``size_ratio`` (linear between fine rows), ``(m,)``."""
        x = float(np.interp(size_ratio, self.size_ratios, np.arange(len(self.size_ratios))))
        i = min(int(x), len(self.size_ratios) - 2)
        s = x - i
        v = self.values[name]
        return v[i] if s <= 1e-12 else v[i + 1] if s >= 1 - 1e-12 else (1 - s) * v[i] + s * v[i + 1]

    def column(self, values: Array, capillary_number: float) -> Array:
        """``values`` ``(n, m)`` at one Ca (linear in log Ca between fine columns), ``(n,)``."""
        lca = np.log(self.capillary_numbers)
        y = float(np.interp(math.log(capillary_number), lca, np.arange(len(lca))))
        j = min(int(y), len(lca) - 2)
        t = y - j
        return values[:, j] if t <= 1e-12 else values[:, j + 1] if t >= 1 - 1e-12 else (1 - t) * values[:, j] + t * values[:, j + 1]

    @cached_property
    def apparent_bounds(self) -> Array:
        """Per fine a/ℓ row, the smallest and largest a_app/ℓ over its domain, ``(n, 2)``."""
        v = np.where(self.inside, self.values["a_app"], np.nan)
        with np.errstate(invalid="ignore"):
            return np.column_stack([np.nanmin(np.where(self.inside, v, np.inf), axis=1),
                                    np.nanmax(np.where(self.inside, v, -np.inf), axis=1)])

    def at(self, name: str, size_ratio: Array, capillary_number: Array) -> Array:
        """``name`` bilinearly between the fine nodes (in a/ℓ and log Ca), NaN outside the domain."""
        return self._bilinear(self.values[name], size_ratio, capillary_number)

    def stating(self, model_error: dict[str, float]) -> ChartTable:
        """This table stating ``model_error`` (per observable; the others its own) as its one error
        everywhere, without ``excess``; its grid-derived caches shared, since only the errors differ."""
        out = replace(self, model_error={**self.model_error, **model_error}, excess={})
        out.__dict__["apparent_bounds"] = self.apparent_bounds  # every fit reads it: computed once
        for name in ("apparent_clipped", "ca_widths"):
            if name in self.__dict__:
                out.__dict__[name] = self.__dict__[name]
        return out

    def error_at(self, name: str, size_ratio: Array, capillary_number: Array) -> Array:
        """The chart's standard deviation of ``name`` at points between the fine nodes (bilinear in its
        variance)."""
        if name not in self.excess:
            return np.broadcast_to(self.model_error[name], np.broadcast(size_ratio, capillary_number).shape)
        return np.sqrt(self.model_error[name] ** 2 + self._bilinear(self.excess[name] ** 2, size_ratio, capillary_number))

    def at_onset(self, size_ratio: Array, capillary_number: Array) -> bool:
        """Whether any of the points (a/ℓ, Ca) reads a fine node in a chart cell of the parachute's onset."""
        if self.onset is None:
            return False
        return bool(np.any(self._bilinear(self.onset.astype(float), size_ratio, capillary_number) > 0))

    def _bilinear(self, v: Array, size_ratio: Array, capillary_number: Array) -> Array:
        a, lca = self.size_ratios, np.log(self.capillary_numbers)
        x = np.interp(size_ratio, a, np.arange(len(a)))
        y = np.interp(np.log(capillary_number), lca, np.arange(len(lca)))
        i = np.clip(np.floor(x).astype(int), 0, len(a) - 2)
        j = np.clip(np.floor(y).astype(int), 0, len(lca) - 2)
        s, t = x - i, y - j
        total = np.zeros(np.broadcast(s, t).shape)
        for weight, value in (((1 - s) * (1 - t), v[i, j]), (s * (1 - t), v[i + 1, j]),
                              ((1 - s) * t, v[i, j + 1]), (s * t, v[i + 1, j + 1])):
            total = total + np.where(weight > 1e-12, weight * value, 0.0)  # a node on the domain's edge is inside
        return total


def model_errors(chart: Chart, names: tuple[str, ...], *, resolution: bool = True,
                 errors: dict[str, Array] | None = None) -> dict[str, float]:
    """The chart's own standard deviation per observable where it is smooth (module docstring): its
    chart-wide interpolation error, stop-criterion error and (with ``resolution``) resolution error in
    quadrature. ``errors``: the chart's :func:`~capsulekit.charts.accuracy.leave_one_out` of ``names``,
    when already computed."""
    stored = stored_errors(chart, "resolution_error") if resolution else {}
    steady = stored_errors(chart, "steady_error")
    wide = _chart_wide(leave_one_out(chart, names) if errors is None else errors, names)
    out = {}
    for name in names:
        parts = [float(p.get(RESOLUTION_STAND_IN.get(name, name), p.get(name, 0.0))) for p in (stored, steady)]
        out[name] = math.hypot(wide[name], *(v for v in parts if math.isfinite(v)))
    return out


def _chart_wide(errors: dict[str, Array], names: tuple[str, ...]) -> dict[str, float]:
    """The chart-wide interpolation error per observable: the RMS of all its leave-one-out errors over
    :data:`LOO_TO_INTERPOLATION`."""
    out = {}
    for k, name in enumerate(names):
        finite = np.concatenate([e[..., k][np.isfinite(e[..., k])] for e in errors.values()])
        out[name] = float(np.sqrt(np.mean(finite**2))) / LOO_TO_INTERPOLATION if finite.size else 0.0
    return out
