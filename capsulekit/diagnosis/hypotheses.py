"""Candidate physics the base model left out, each a parameter and the recording it predicts.

A :class:`Hypothesis` says what a capsule fitted at (a/ℓ, Ca) by the base model would look like in the
recording if its parameter had the value θ instead of 0 (the base model): a :class:`Prediction` — the
recorded contour's stations (:func:`~capsulekit.diagnosis.residuals.stations`) and v_o/V. The
diagnosis uses only its linear response about 0 (the signature, :mod:`capsulekit.diagnosis.score`),
taken at θ = ``step``. The built-ins (physics.md §7):

- optics — ``edge-offset``: the detected edge sits δ outside the mid-plane membrane (half the dark
  band's thickness, a threshold); ``blur``: a Gaussian point-spread function (and contour smoothing) of
  variance σ² moves a thin curved edge toward its centre of curvature by σ²κ/2 (to first order in σ²κ);
  ``focus``: the microscope sees a blend f of the outline (the capsule's projection along the line of
  sight) and the mid-plane section (f = 0), which differ at a parachute's dimple; ``pixel-size``: a
  calibration error ε scales every recorded length and v_o by 1 + ε;
- experiment — ``viscosity``: a wrong μ scales G_s and nothing recorded (never identifiable from the
  recording: measure μ); ``aspect-ratio``: the channel declared square is W × h, as wide as its walls
  show in the recording (else as declared) but shallower (W/h > 1), an alternative scored by
  refitting the batch on the base law's rectangular charts (``values``: W/h from 1 to the largest of
  those at hand, the charts between them interpolated in W/h) — a capsule squeezed in depth spreads
  across the image
  and its parachute is shallower, a change neither small nor linear in W/h over 1 to 1.1
  (docs/physics-effects.md: square charts put G_s 8–27 % high at W/h 1.106, the median by a/ℓ);
- membrane — ``prestress`` (α), ``bending`` (k_b/(G_s ℓ²)): the base chart's family in that parameter
  (:mod:`capsulekit.charts.family`); ``area-dilatation``: Evans–Skalak with K_s/G_s = 3 + Δ (3: NH's
  and SK C = 1's small-strain value) in place of the base law; ``law-family``: the other family's law
  (NH ↔ SK C = 1). These two are **alternatives**, scored by refitting the batch under them
  (``alternative``, ``values``), with no prediction of their own: a strain-softening and a
  strain-hardening capsule of the same shape differ in Ca by up to several times, and from K_s/G_s 3 to
  10 the change of the steady states is far from linear (a linear score at Δ = 2 found Δ ≈ 4.6, p 0.05,
  for a batch at 7);
- position — ``off-centre``: the capsules flow a depth x off the channel's axis along the line of sight
  (the microscope focused on the mid-plane sees their section off their own centre), parameter
  (x/ℓ)², the batch's mean square offset (the observables are even in x): the family of the base chart
  and a chart of capsules held off the axis (``chart build --depth-offset``), a member that may cover
  only the part of the grid where a capsule fits off the axis (:func:`~capsulekit.charts.family.on_grid_of`).

A hypothesis that needs charts the user does not have says which (``missing``), and is reported as
untested with the command that builds them. Plugins add hypotheses through the entry-point group
``capsulekit.hypotheses`` (:mod:`capsulekit.plugins`), each a :class:`Hypothesis`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from capsulekit._typing import Array
from capsulekit.charts.chart import SHAPE, Chart, OutsideChartError, area_centroid_z
from capsulekit.charts.family import chart_at, family, section_members, select_chart
from capsulekit.diagnosis import refit
from capsulekit.diagnosis.residuals import centred, curvature, normal_offsets, outward_normals, stations
from capsulekit.geometry.shapes import sphere_of_nodes
from capsulekit.inverse.measurements import Capsule
from capsulekit.observables import meridian_outline, mid_plane_profile, projected_outline

GROUPS = ("optics", "experiment", "membrane", "position")
"""Kinds of hypothesis, instrument first."""

BASE_AREA_RATIO = 3.0
"""K_s/G_s of NH and of SK with C = 1 at small strain (physics.md §2): ``area-dilatation``'s origin."""


@dataclass(frozen=True)
class Point:
    """Where the base model fitted a capsule: a/ℓ, Ca, and the capsule's ℓ [µm]."""

    size_ratio: float
    capillary_number: float
    ell_um: float


@dataclass(frozen=True)
class Prediction:
    """What the recording would show: the contour's stations ``(k, 2)`` (z, y) over ℓ, centred on their
    area centroid, and v_o/V."""

    profile: Array
    vo_over_V: float


@dataclass(frozen=True, eq=False)
class Setting:
    """The charts a hypothesis predicts from: ``chart``, the base model's (the one the capsules were
    fitted on), and ``charts``, all at hand (its families, other laws)."""

    chart: Chart
    charts: tuple[Chart, ...] = ()
    _cache: dict = field(default_factory=dict, repr=False)

    def prediction(self, chart: Chart, point: Point) -> Prediction:
        """``chart``'s steady state at ``point`` (raises :class:`OutsideChartError` outside it)."""
        key = (chart.key, point.size_ratio, point.capillary_number)
        if key not in self._cache:
            profile = stations(chart.profile(point.size_ratio, point.capillary_number))
            self._cache[key] = Prediction(profile, chart.interpolate("vo_over_V", point.size_ratio,
                                                                     point.capillary_number))
        return self._cache[key]

    def base(self, point: Point) -> Prediction:
        """The base model's steady state at ``point``."""
        return self.prediction(self.chart, point)

    def member(self, name: str, value: float, like: Chart | None = None) -> Chart | None:
        """The chart like ``like`` (the base chart) with parameter ``name`` at ``value``: a member of its
        family or the blend between members; None when the family does not reach ``value``."""
        like = like or self.chart
        key = (like.key, name, value)
        if key not in self._cache:
            try:
                self._cache[key] = chart_at(family(list(self.charts) + [like], name, like), name, value)
            except OutsideChartError:
                self._cache[key] = None
        return self._cache[key]

    def law_chart(self, law: str, **parameters: float) -> Chart | None:
        """A chart of ``law`` with the law's ``parameters`` (others at their defaults), without prestress
        or bending, on the base chart's channel and resolution (:func:`~capsulekit.charts.family.select_chart`)."""
        text = law + (":" + ",".join(f"{k}={v:g}" for k, v in parameters.items()) if parameters else "")
        nodes = self.chart.attrs.get("nodes")
        return select_chart(list(self.charts), text, self.chart.geometry, lambda c: c.attrs.get("nodes") == nodes)


def _always(setting: Setting) -> str | None:
    return None


@dataclass(frozen=True)
class Hypothesis:
    """One candidate (module docstring).

    Attributes
    ----------
    name, group
        Its name (``prestress``, ...) and kind (one of :data:`GROUPS`).
    parameter
        What its value measures, with its unit (e.g. ``"δ [µm]"``).
    step
        The value at which its linear response is taken, in the parameter's units.
    predict
        ``predict(setting, point, value)``: the :class:`Prediction` at ``value`` (raises
        :class:`OutsideChartError` where the charts it needs do not reach); None for an alternative.
    record
        What to record to tell it apart from what it resembles.
    missing
        ``missing(setting)``: None when it can be tested with these charts, else what to build.
    refit
        ``refit(capsules, law, value)``: the capsules, law and chart parameters to analyse the batch
        with at ``value`` (:mod:`capsulekit.diagnosis.refit`); None when it has no refit.
    alternative
        True for an alternative too far from the base model for its linear response to say anything
        (another law family, a large change of K_s/G_s): it is scored by refitting the batch
        (:func:`~capsulekit.diagnosis.ranking.score_alternative`) at each of ``values``.
    values
        ``values(setting)``: the values an alternative's refit scans, the best fitting one its estimate
        (:func:`~capsulekit.diagnosis.ranking.scan_alternative`); None: the value 1 alone.
    """

    name: str
    group: str
    parameter: str
    step: float
    predict: Callable[[Setting, Point, float], Prediction] | None
    record: str
    missing: Callable[[Setting], str | None] = _always
    refit: Callable[[list[Capsule], str, float], tuple[list[Capsule], str, dict]] | None = None
    alternative: bool = False
    values: Callable[[Setting], tuple[float, ...]] | None = None


def _along_normal(base: Prediction, offset: Array, vo_over_V: float | None = None) -> Prediction:
    profile = base.profile + offset[:, None] * outward_normals(base.profile)
    return Prediction(centred(profile), base.vo_over_V if vo_over_V is None else vo_over_V)


def _edge_offset(setting: Setting, point: Point, delta_um: float) -> Prediction:
    base = setting.base(point)
    return _along_normal(base, np.full(len(base.profile), delta_um / point.ell_um))


def _blur(setting: Setting, point: Point, variance_um2: float) -> Prediction:
    base = setting.base(point)
    return _along_normal(base, -0.5 * variance_um2 / point.ell_um**2 * curvature(base.profile))


def outline(setting: Setting, point: Point) -> Array:
    """The base model's capsule at ``point`` as the microscope sees it out of focus: its outline along the
    line of sight (:mod:`capsulekit.observables`) over ℓ, in the frame of the base prediction's profile
    (its area centroid at z = 0) — from the meridian profile in the tube, from the chart's interpolated
    3D mesh otherwise (:meth:`~capsulekit.charts.chart.Chart.shape`), shifted as its own mid-plane
    profile is."""
    key = ("outline", setting.chart.key, point.size_ratio, point.capillary_number)
    if key not in setting._cache:
        if setting.chart.geometry == "circular":
            seen = meridian_outline(setting.base(point).profile)
        else:
            nodes = setting.chart.shape(point.size_ratio, point.capillary_number)
            mesh = sphere_of_nodes(len(nodes)).with_points(nodes)
            seen = projected_outline(mesh)
            seen[:, 0] -= area_centroid_z(mid_plane_profile(mesh))
        setting._cache[key] = seen
    return setting._cache[key]


def _focus(setting: Setting, point: Point, fraction: float) -> Prediction:
    base = setting.base(point)
    return _along_normal(base, fraction * normal_offsets(outline(setting, point), base.profile))


def _outline_missing(setting: Setting) -> str | None:
    chart = setting.chart
    if chart.geometry == "circular" or np.shape(chart.data.get(SHAPE, ()))[-1:] == (3,):
        return None
    return f"chart {chart.key} stores no 3D steady shapes to project (rebuild it with this capsulekit)"


def _pixel_size(setting: Setting, point: Point, error: float) -> Prediction:
    base = setting.base(point)
    return Prediction(base.profile * (1.0 + error), base.vo_over_V * (1.0 + error))


def _viscosity(setting: Setting, point: Point, error: float) -> Prediction:
    return setting.base(point)


def _family_member(name: str) -> Callable[[Setting, Point, float], Prediction]:
    def predict(setting: Setting, point: Point, value: float) -> Prediction:
        chart = setting.member(name, value)
        if chart is None:
            raise OutsideChartError(f"no {name} chart reaches {value:g}")
        return setting.prediction(chart, point)

    return predict


def _off_centre(setting: Setting, point: Point, square: float) -> Prediction:
    """The base prediction plus what the depth-offset family's chart at √``square`` changes of the base
    chart's on the same domain (:meth:`~capsulekit.charts.Chart.masked`): an offset member covers part of
    the base grid, and the two charts' interpolants at a point differ there by more than the offset's
    effect (a quadratic in a/ℓ through three rows against the base's cubic through four), a difference
    the subtraction cancels."""
    chart = setting.member("depth_offset", depth_offset(square))
    if chart is None:
        raise OutsideChartError(f"no depth_offset chart reaches (x/ℓ)² {square:g}")
    if chart.steady.shape != setting.chart.steady.shape:
        raise OutsideChartError(f"the depth-offset chart {chart.key} is on a grid larger than the base chart's "
                                f"{setting.chart.key}: build the offset member on part of the base chart's grid")
    key = ("masked", chart.key)
    if key not in setting._cache:
        setting._cache[key] = setting.chart.masked(chart.steady)
    moved, centred, base = setting.prediction(chart, point), setting.prediction(setting._cache[key], point), setting.base(point)
    return Prediction(base.profile + moved.profile - centred.profile,
                      base.vo_over_V + moved.vo_over_V - centred.vo_over_V)


def depth_offset(square: float) -> float:
    """The depth offset x/ℓ of ``off-centre``'s parameter (x/ℓ)² (the observables are even in x, so its
    response is linear in the square); a negative square is given as −√|·|, outside every family."""
    return math.copysign(math.sqrt(abs(square)), square)


def _offset_missing(setting: Setting) -> str | None:
    if setting.chart.geometry == "circular":
        return "a channel with a depth (the tube's capsules are charted on its axis, axisymmetric)"
    if len(family(list(setting.charts) + [setting.chart], "depth_offset", setting.chart)) > 1:
        return None
    return (f"a chart of capsules held off the axis in depth, seeded by this one's shapes, on the part of its grid "
            f"where they fit between the walls: chart build --law {setting.chart.law} --geometry "
            f"{setting.chart.geometry} --depth-offset 0.08 --seed CHARTS.h5 --size-ratios 0.85,0.9,0.95 --ca 0.04:0.1:0.02")


def _family_missing(name: str, flag: str, example: str) -> Callable[[Setting], str | None]:
    def missing(setting: Setting) -> str | None:
        if len(family(list(setting.charts) + [setting.chart], name, setting.chart)) > 1:
            return None
        return f"a chart family in {name}: chart build ... {flag} 0,{example}"

    return missing


AREA_STEP = 1.0
"""Spacing of the K_s/G_s values ``area-dilatation``'s refit scans."""


def _area_values(setting: Setting) -> tuple[float, ...]:
    """Δ(K_s/G_s) from 0 to the Evans–Skalak family's largest member, every :data:`AREA_STEP`."""
    low = setting.law_chart("es", dilatation_ratio=BASE_AREA_RATIO)
    members = family(list(setting.charts), "dilatation_ratio", low) if low is not None else []
    top = max((value for value, _ in members), default=BASE_AREA_RATIO)
    return tuple(float(v) for v in np.arange(0.0, top - BASE_AREA_RATIO + 1e-9, AREA_STEP))


def _area_missing(setting: Setting) -> str | None:
    low = setting.law_chart("es", dilatation_ratio=BASE_AREA_RATIO)
    if low is not None and len(family(list(setting.charts), "dilatation_ratio", low)) > 1:
        return None
    return "Evans-Skalak charts at K_s/G_s = 3 and another value: chart build --law es --law-param dilatation_ratio=3,10 ..."


def _rectangular_charts(setting: Setting) -> list[Chart]:
    """The base law's rectangular charts at hand on the square base chart's mesh, of its law parameters and
    physics, one per W/h (:func:`~capsulekit.charts.family.section_members`)."""
    chart = setting.chart
    if chart.geometry != "square":
        return []
    parameters = {k: v for k, v in dict(chart.attrs.get("law_parameters") or {}).items() if k != "shear_modulus"}
    law = chart.law + (":" + ",".join(f"{k}={v:g}" for k, v in parameters.items()) if parameters else "")
    physics = {k: float(chart.attrs.get(k) or 0.0) for k in ("prestress", "bending_modulus")}
    nodes = chart.attrs.get("nodes")
    return [c for c in section_members(list(setting.charts), law, lambda c: c.attrs.get("nodes") == nodes, **physics)
            if c.geometry == "rectangular"]


ASPECT_STEP = 0.02
"""Spacing of the W/h values ``aspect-ratio``'s refit scans between the charts at hand."""


def _aspect_values(setting: Setting) -> tuple[float, ...]:
    """W/h from 1 (the square base chart) to the largest rectangular chart at hand (:func:`_rectangular_charts`)
    every :data:`ASPECT_STEP`, and each chart's own: the refit reads the charts in between interpolated in
    W/h (:func:`~capsulekit.charts.family.section_chart`)."""
    members = [float(c.attrs["width_over_depth"]) for c in _rectangular_charts(setting)]
    if not members:
        return ()
    grid = np.arange(1.0, max(members) + 1e-9, ASPECT_STEP)
    return tuple(sorted({round(float(v), 10) for v in grid} | set(members)))


def _aspect_missing(setting: Setting) -> str | None:
    if setting.chart.geometry != "square":
        return f"a channel declared square (this batch's is {setting.chart.geometry})"
    if _rectangular_charts(setting):
        return None
    return (f"a rectangular {setting.chart.law} chart on the square chart's mesh and grid: chart build --law "
            f"{setting.chart.law} --geometry rectangular --width-over-depth 1.106 --seed CHARTS.h5 ...")


OTHER_FAMILY = {"nh": ("sk", {"area_ratio": 1.0}), "sk": ("nh", {})}
"""The law family ``law-family`` moves toward, by base law."""


def _other_law(setting: Setting) -> Chart | None:
    if setting.chart.law not in OTHER_FAMILY:
        return None
    law, parameters = OTHER_FAMILY[setting.chart.law]
    return setting.law_chart(law, **parameters)


def _law_missing(setting: Setting) -> str | None:
    if _other_law(setting) is not None:
        return None
    if setting.chart.law not in OTHER_FAMILY:
        return f"no other law family is defined for {setting.chart.law} (only {sorted(OTHER_FAMILY)})"
    law, _ = OTHER_FAMILY[setting.chart.law]
    return f"a {law} chart on the same channel and grid: chart build --law {law} ..."


OFFSET_STEP = 0.0025
"""``off-centre``'s step in (x/ℓ)²: a capsule 0.05ℓ off the axis (inside the family of a centred chart and
one member at 0.08ℓ, the response linear in the square between them)."""


BUILTIN_HYPOTHESES: dict[str, Hypothesis] = {h.name: h for h in (
    Hypothesis("edge-offset", "optics", "δ [µm]", 0.5, _edge_offset,
               "an image of a bead or a capsule of known size (the edge's offset from the membrane)",
               refit=refit.edge_offset),
    Hypothesis("blur", "optics", "σ² [µm²]", 1.0, _blur, "the point-spread function (an image of a sub-micron bead)",
               refit=refit.blur),
    Hypothesis("focus", "optics", "outline fraction", 0.5, _focus,
               "a focus series (z-stack) of one capsule", _outline_missing),
    Hypothesis("pixel-size", "optics", "ε (relative)", 0.01, _pixel_size,
               "a calibration grid or the channel width in the image", refit=refit.pixel_size),
    Hypothesis("viscosity", "experiment", "relative error of μ", 0.1, _viscosity,
               "the carrier's viscosity, measured at the experiment's temperature and shear rate"),
    Hypothesis("aspect-ratio", "experiment", "W/h", 1.0, None,
               "the channel's depth (a side view, or the focus travel between its floor and ceiling)",
               _aspect_missing, refit.aspect_ratio, alternative=True, values=_aspect_values),
    Hypothesis("prestress", "membrane", "α", 0.02, _family_member("prestress"),
               "the flow rate (v_o/V) or capsules at a second flow rate",
               _family_missing("prestress", "--prestress", "0.02,0.05"), refit.family_parameter("prestress")),
    Hypothesis("area-dilatation", "membrane", "Δ(K_s/G_s)", 1.0, None,
               "the flow rate (v_o/V) or capsules at a second flow rate", _area_missing, refit.area_dilatation(BASE_AREA_RATIO),
               alternative=True, values=_area_values),
    Hypothesis("law-family", "membrane", "the other family (1)", 1.0, None,
               "capsules over a wider range of deformation (Λ)", _law_missing, refit.law_family(OTHER_FAMILY),
               alternative=True),
    Hypothesis("bending", "membrane", "k_b/(G_s ℓ²)", 0.01, _family_member("bending_modulus"),
               "the rear's curvature at high magnification",
               _family_missing("bending_modulus", "--bending-modulus", "0.01"), refit.family_parameter("bending_modulus")),
    Hypothesis("off-centre", "position", "(x/ℓ)²", OFFSET_STEP, _off_centre,
               "the capsules' depth in the channel (a focus series, or a side view)", _offset_missing,
               refit.family_parameter("depth_offset", depth_offset)),
)}
"""The built-in hypotheses, by name (module docstring)."""
