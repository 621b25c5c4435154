"""What one fitted capsule gives the diagnosis: its residual vector, its weights, the base model's response
to a/ℓ and Ca, and each hypothesis's signature, on the same components.

The components are the :data:`~capsulekit.diagnosis.residuals.STATIONS` contour offsets (over ℓ) and,
when the flow rate is known, v_o/V. The weights are inverse variances: a station counts
:data:`~capsulekit.inverse.likelihood.CONTOUR_SAMPLES` / ``STATIONS`` of an independent sample of the
contour's error σ_c (the edge error over ℓ combined with the chart's, as the likelihood fit does),
v_o/V its measurement error combined with the chart's. The response to a/ℓ and ln Ca is a central
difference of the base chart's predictions (one-sided at the domain's edge) with steps
:data:`SIZE_STEP` and :data:`LOG_CA_STEP`; a signature is (prediction(step) − prediction(0)) / step
(:class:`~capsulekit.diagnosis.hypotheses.Hypothesis`), both measured as normal offsets from the base
prediction's stations.

The batch's other evidence is its population: under the base model the capsules share one G_s, so each
capsule's fitted ln G_s differs from the batch's only by noise. A hypothesis that moves the fit
(a/ℓ, ln Ca) by c = (JᵀWJ)⁻¹JᵀW s per unit of its parameter (the part of its signature s that a/ℓ
and Ca absorb) moves ln G_s by ``gs_gradient`` · c, ``gs_gradient`` the derivative of ln G_s
= ln μV − ln Ca (V from the flow rate) or ln μ v_o − ln (v_o/V)(a/ℓ, Ca) − ln Ca along the same steps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from capsulekit._typing import Array
from capsulekit.charts.chart import OutsideChartError
from capsulekit.diagnosis.hypotheses import Hypothesis, Point, Prediction, Setting
from capsulekit.diagnosis.residuals import STATIONS, ContourResidual, contour_residual, normal_offsets
from capsulekit.inverse.fit import CapsuleFit
from capsulekit.inverse.likelihood import CONTOUR_ERROR_UM, CONTOUR_SAMPLES, contour_variance
from capsulekit.inverse.measurements import Capsule
from capsulekit.inverse.table import ChartTable

SIZE_STEP = 0.01
"""Step in a/ℓ of the base model's response."""

LOG_CA_STEP = 0.05
"""Step in ln Ca of the base model's response."""


@dataclass(frozen=True, eq=False)
class Evidence:
    """One capsule's part of the diagnosis (module docstring).

    Attributes
    ----------
    capsule
        The capsule's identifier.
    point
        Where the base model fitted it.
    contour
        Its :class:`~capsulekit.diagnosis.residuals.ContourResidual`.
    residual, weights
        The residual vector and its inverse variances, ``(K,)`` (K = STATIONS, + 1 with v_o/V).
    nuisance
        The base model's response to a/ℓ and ln Ca, ``(K, 2)``, per step (:data:`SIZE_STEP`,
        :data:`LOG_CA_STEP`).
    log_gs, gs_gradient
        ln G_s of the base fit [ln N/m] (NaN where the fit has none) and its derivative along the same
        steps ``(2,)``.
    """

    capsule: str
    point: Point
    contour: ContourResidual
    residual: Array
    weights: Array
    nuisance: Array
    log_gs: float
    gs_gradient: Array


def _vector(prediction: Prediction, base: Prediction) -> Array:
    """The offsets of ``prediction`` from ``base`` at its stations, then the v_o/V difference: ``(STATIONS + 1,)``."""
    return np.append(normal_offsets(prediction.profile, base.profile), prediction.vo_over_V - base.vo_over_V)


def gather(capsule: Capsule, fit: CapsuleFit, setting: Setting, table: ChartTable, *,
           contour_error_um: float = CONTOUR_ERROR_UM) -> Evidence | None:
    """The :class:`Evidence` of a capsule with a recorded contour and a fit on ``setting``'s chart; None
    without a contour or a fit, or where the base model's response cannot be had (the fit on the
    domain's corner)."""
    if capsule.contour is None or not fit.fitted:
        return None
    point = Point(fit.size_ratio, fit.ca, capsule.ell_um)
    try:
        base = setting.base(point)
    except OutsideChartError:
        return None
    contour = contour_residual(capsule.capsule, capsule.contour, base.profile)
    velocity = "vo_over_V" in capsule.observed
    weights = np.full(STATIONS, CONTOUR_SAMPLES / STATIONS / contour_variance(table, capsule, contour_error_um))
    residual = contour.offsets
    if velocity:
        variance = capsule.error["vo_over_V"] ** 2 + table.model_error["vo_over_V"] ** 2
        weights = np.append(weights, 1.0 / variance)
        residual = np.append(residual, capsule.observed["vo_over_V"] - base.vo_over_V)
    columns = []
    for move in (lambda h: Point(point.size_ratio + h * SIZE_STEP, point.capillary_number, point.ell_um),
                 lambda h: Point(point.size_ratio, point.capillary_number * math.exp(h * LOG_CA_STEP), point.ell_um)):
        column = _difference(setting, move, base)
        if column is None:
            return None
        columns.append(column)
    response = np.column_stack(columns)
    if capsule.has_flow_rate:
        gradient = np.array([0.0, -LOG_CA_STEP])
    else:
        gradient = -response[-1] / base.vo_over_V - np.array([0.0, LOG_CA_STEP])
    return Evidence(capsule.capsule, point, contour, residual, weights, response[: len(residual)],
                    math.log(fit.Gs_N_m) if fit.Gs_N_m > 0 else math.nan, gradient)


def _difference(setting: Setting, move, base: Prediction) -> Array | None:
    """The derivative along one per-capsule parameter (:func:`_vector`'s components): central, else one-sided."""
    sides = {}
    for h in (-1, 1):
        try:
            sides[h] = _vector(setting.base(move(h)), base)
        except OutsideChartError:
            pass
    if len(sides) == 2:
        return (sides[1] - sides[-1]) / 2
    if sides:
        h, value = sides.popitem()
        return h * value
    return None


def signature(hypothesis: Hypothesis, setting: Setting, evidence: Evidence) -> Array | None:
    """The change of ``evidence``'s components per unit of ``hypothesis``'s parameter at its point
    (module docstring); None where the charts it needs do not reach the point."""
    assert hypothesis.predict is not None, "an alternative has no signature: it is scored by refits"
    try:
        base = setting.base(evidence.point)
        moved = hypothesis.predict(setting, evidence.point, hypothesis.step)
    except OutsideChartError:
        return None
    return _vector(moved, base)[: len(evidence.residual)] / hypothesis.step
