"""Charts over an extra dimension: a family of charts that differ in one physics parameter, and the chart
in between.

``capsulekit chart build`` given a list for a physics parameter — the prestress α, the bending modulus
k_b/(G_s ℓ²), a depth offset, a law parameter (Evans–Skalak's K_s/G_s, Mooney–Rivlin's ψ, SK's C) or a rectangular
channel's W/h (``width_over_depth``, the square channel its member at 1) — builds one chart per value on
the same (a/ℓ, Ca) grid. :func:`chart_at` turns such a family into the chart at any
value inside it: each grid field (observables and steady profiles) is interpolated in the parameter by
the Lagrange polynomial through the nearest members (up to three: quadratic; two: linear; in the square
of a depth offset, :data:`EVEN_PARAMETERS`), and a grid
point is steady only where every member used is steady there. The result is an ordinary
:class:`~capsulekit.charts.Chart`, so the chart reader, ``chart query`` and the inverse treat it like
any other; at a member's value it is that member. Values outside the family's range raise
:class:`~capsulekit.charts.OutsideChartError`: the family is not extrapolated. A member built on part of
the grid (``--size-ratios``/``--ca`` a subset of the others') enters as its difference from the finest
member (:func:`on_grid_of`), and the chart between is steady only inside its domain.
"""

from __future__ import annotations

import json
import math

import numpy as np

from capsulekit._typing import Array
from capsulekit.charts.accuracy import stored_errors
from capsulekit.charts.chart import PROFILE, Chart, OutsideChartError, lagrange_weights
from capsulekit.errors import ParameterError
from capsulekit.laws.registry import get_law

PHYSICS_PARAMETERS = ("prestress", "bending_modulus", "depth_offset")
"""The physics parameters of a chart besides the law's own (whose names are the law's fields)."""

EVEN_PARAMETERS = ("depth_offset",)
"""Parameters the observables are even functions of (a capsule x off the axis is the mirror image of one
at −x): their families are interpolated in the parameter's square."""

SECTION_PARAMETER = "width_over_depth"
"""The channel parameter a family may run over: W/h of the square (1) and rectangular charts."""

SECTIONS = ("square", "rectangular")
"""The channels of one family in W/h."""

FAMILY_POINTS = 3
"""Members the interpolation in the parameter uses at most (the nearest ones): quadratic."""


def chart_parameter(chart: Chart, name: str) -> float:
    """The value of physics parameter ``name`` of ``chart``: ``prestress`` or ``bending_modulus`` (0 when
    not stored: the paper's model), or one of its law's parameters (e.g. ``area_ratio``)."""
    if name in PHYSICS_PARAMETERS:
        return float(chart.attrs.get(name, 0.0) or 0.0)
    if name == SECTION_PARAMETER:
        if chart.geometry not in SECTIONS:
            raise ParameterError(f"a {chart.geometry} channel has no {name}")
        return float(chart.attrs.get(name) or 1.0) if chart.geometry == "rectangular" else 1.0
    stored = dict(chart.attrs.get("law_parameters") or {})
    defaults = get_law(chart.law).parameters()
    if name not in defaults:
        raise ParameterError(f"{chart.law} has no parameter {name!r}; it has {sorted(defaults)} "
                             f"(and the physics parameters {list(PHYSICS_PARAMETERS)})")
    return float(stored.get(name, defaults[name]))


def _identity(chart: Chart, name: str) -> str:
    """Everything that makes a chart what it is except parameter ``name``, as a comparable string."""
    physics = dict(chart.attrs.get("physics") or {})
    if isinstance(physics, str):
        physics = json.loads(physics)
    physics.pop(name, None)
    if name == SECTION_PARAMETER and physics.get("geometry") in SECTIONS:
        physics.pop("geometry")  # the square channel is the family's member at W/h = 1
    law_parameters = dict(physics.pop("law_parameters", {}) or {})
    law_parameters.pop(name, None)
    defaults = get_law(chart.law).parameters()
    law_parameters = {k: v for k, v in law_parameters.items() if v != defaults.get(k)}
    for key in PHYSICS_PARAMETERS:
        if not physics.get(key):
            physics.pop(key, None)
    return json.dumps([physics, law_parameters], sort_keys=True, default=str)


def _within(inner: Chart, outer: Chart) -> bool:
    """Whether ``inner``'s grid is a sub-grid of ``outer``'s (every a/ℓ and Ca of it on ``outer``'s, to 1e-9)."""
    def on(values: Array, grid: Array) -> bool:
        return bool(all(np.abs(grid - v).min() <= 1e-9 * max(1.0, abs(v)) for v in values))

    return on(inner.size_ratios, outer.size_ratios) and on(inner.capillary_numbers, outer.capillary_numbers)


def family(charts: list[Chart], name: str, like: Chart) -> list[tuple[float, Chart]]:
    """The charts of ``charts`` that differ from ``like`` in parameter ``name`` only (same law, channel,
    resolution and other parameters), as ``(value, chart)`` sorted by value, one per value (the one on the
    largest grid). Their grids are ``like``'s, or sub-grids of it, or ``like``'s is a sub-grid of theirs: a
    member may be built on part of another's grid (:func:`chart_at`)."""
    identity = _identity(like, name)
    members: dict[float, Chart] = {}
    for chart in charts:
        if (chart.law == like.law and _identity(chart, name) == identity
                and (_within(chart, like) or _within(like, chart))):
            value = chart_parameter(chart, name)
            if value not in members or members[value].steady.size < chart.steady.size:
                members[value] = chart
    return sorted(members.items())


def on_grid_of(member: Chart, fine: Chart) -> tuple[dict[str, Array], Array, Array, Array]:
    """``member``'s observables, profiles, sections and steady flags on the grid of ``fine``, a chart of its
    family whose grid holds ``member``'s: on that grid itself, ``member``'s own fields; on a finer grid,
    ``fine``'s fields plus ``member``'s difference from ``fine`` on ``member``'s grid (observables and
    profiles) interpolated at ``fine``'s points (:meth:`~capsulekit.charts.Chart.tabulate`), steady within
    ``member``'s domain. Differences, not ``member``'s own values, so that the two grids' interpolation
    errors, larger than a small parameter's effect, cancel: the result at a point is ``fine``'s there
    plus the difference the member measured. A section is kept only at ``member``'s own points."""
    if _within(fine, member):
        return member.observables, np.asarray(member.data["profile"], dtype=float), \
            np.asarray(member.data["section"], dtype=float), member.steady
    coarse = fine.on_grid(member.size_ratios, member.capillary_numbers)
    a, ca = fine.size_ratios, fine.capillary_numbers

    def moved(name: str) -> Array:
        return member.tabulate(name, a, ca) - coarse.tabulate(name, a, ca)

    observables = {k: fine.observables[k] + moved(k) for k in fine.observables}
    profile = np.asarray(fine.data["profile"], dtype=float) + moved(PROFILE)
    steady = fine.steady & np.isfinite(profile).all(axis=(2, 3))
    section = np.full(np.shape(fine.data["section"]), np.nan)
    rows = [int(np.abs(a - v).argmin()) for v in member.size_ratios]
    cols = [int(np.abs(ca - v).argmin()) for v in member.capillary_numbers]
    section[np.ix_(rows, cols)] = np.asarray(member.data["section"], dtype=float)
    return observables, profile, section, steady


def chart_at(members: list[tuple[float, Chart]], name: str, value: float) -> Chart:
    """The chart at parameter ``name`` = ``value`` from a :func:`family` (module docstring).

    Raises
    ------
    OutsideChartError
        ``value`` outside the members' range (or a family of one member at another value).
    """
    if not members:
        raise OutsideChartError(f"no chart to interpolate in {name}")
    values = np.array([v for v, _ in members])
    fine = max((c for _, c in members), key=lambda c: c.steady.size)
    if not all(_within(c, fine) for _, c in members):
        raise OutsideChartError(f"the {name} charts' grids are not one inside the other's: "
                                f"{', '.join(c.key for _, c in members)}")
    for v, chart in members:
        if math.isclose(v, value, rel_tol=1e-9, abs_tol=1e-12) and _within(fine, chart):  # a member on the whole grid
            return chart
    if not values.min() <= value <= values.max():
        raise OutsideChartError(f"{name} {value:g} is outside the charts' range [{values.min():g}, {values.max():g}] "
                                f"({len(members)} chart{'s' if len(members) > 1 else ''} of {members[0][1].law} in the "
                                f"{members[0][1].geometry} channel); build one at it: chart build --{name.replace('_', '-')} {value:g}")
    nearest = np.sort(np.argsort(np.abs(values - value))[:FAMILY_POINTS])
    used = [members[k][1] for k in nearest]
    even = name in EVEN_PARAMETERS
    weights = lagrange_weights(values[nearest] ** 2 if even else values[nearest], value**2 if even else value)
    first = used[0]
    fields = [on_grid_of(c, fine) for c in used]
    steady = np.logical_and.reduce([f[3] for f in fields])
    observables = {}
    for key in first.observables:
        blended = np.tensordot(weights, np.stack([f[0][key] for f in fields]), axes=(0, 0))
        observables[key] = np.where(steady, blended, np.nan)
    data = {"profile": np.tensordot(weights, np.stack([f[1] for f in fields]), axes=(0, 0)),
            "section": np.tensordot(weights, np.stack([f[2] for f in fields]), axes=(0, 0))}
    outcome = np.where(steady, "steady", "not-all-steady")
    attrs = dict(first.attrs)
    attrs.update(_blended_parameter(first, name, value))
    attrs["blended_from"] = [c.key for c in used]
    attrs["blend_weights"] = [float(w) for w in weights]
    for attribute in ("resolution_error", "steady_error"):  # the largest of the members that measured it
        parsed = [p for p in (stored_errors(c, attribute) for c in used) if p]
        if parsed:
            numeric = set().union(*({k for k, v in p.items() if isinstance(v, (int, float))} for p in parsed))
            attrs[attribute] = {k: max(float(p.get(k, 0.0)) for p in parsed) for k in numeric}
    key = f"{first.key}@{name}={value:g}"
    return Chart(key=key, attrs=attrs, size_ratios=fine.size_ratios, capillary_numbers=fine.capillary_numbers,
                 observables=observables, steady=steady, outcome=outcome, data=data, source=first.source)


def _blended_parameter(chart: Chart, name: str, value: float) -> dict:
    """The attributes that say the blended chart's value of ``name``."""
    if name in PHYSICS_PARAMETERS:
        return {name: value}
    if name == SECTION_PARAMETER:
        physics = dict(chart.attrs.get("physics") or {})
        physics.update(geometry="rectangular", width_over_depth=value)
        return {"geometry": "rectangular", name: value, "physics": physics}
    law_parameters = dict(chart.attrs.get("law_parameters") or {})
    law_parameters[name] = value
    return {"law_parameters": law_parameters}


def parse_law(text: str) -> tuple[str, dict[str, float]]:
    """A law as named on the command line and in reports, ``NAME`` or ``NAME:PARAM=V[,PARAM=V]`` (``sk:C=2``,
    ``es:K=10``), as (registered name, parameters by field name).

    Raises
    ------
    ParameterError
        An unknown law or parameter, or a value that is not a number.
    """
    name, _, rest = text.partition(":")
    params: dict[str, float] = {}
    for item in filter(None, (part.strip() for part in rest.split(","))):
        key, sep, value = item.partition("=")
        try:
            params[key.strip()] = float(value)
        except ValueError:
            sep = ""
        if not sep:
            raise ParameterError(f"expected NAME:PARAM=VALUE[,PARAM=VALUE] (e.g. sk:C=2), got {text!r}")
    law = get_law(name.strip(), **params)  # checks the name and the parameters
    return name.strip().lower(), {law.aliases.get(k, k): v for k, v in params.items()}


def section_members(charts: list[Chart], law: str, accept=lambda chart: True, **physics: float) -> list[Chart]:
    """One chart of ``law`` with these physics parameters (:func:`select_chart`) per W/h among the square
    and rectangular ``charts`` that ``accept``, by increasing W/h."""
    ratios = sorted({chart_parameter(c, SECTION_PARAMETER) for c in charts if c.geometry in SECTIONS})
    members = []
    for ratio in ratios:
        def near(chart: Chart, ratio: float = ratio) -> bool:
            return accept(chart) and math.isclose(chart_parameter(chart, SECTION_PARAMETER), ratio, rel_tol=1e-9)

        found = select_chart(charts, law, "square" if ratio == 1.0 else "rectangular", near, **physics)
        if found is not None:
            members.append(found)
    return members


def section_chart(charts: list[Chart], law: str, width_over_depth: float, accept=lambda chart: True,
                  **physics: float) -> Chart | None:
    """The chart of ``law`` in a rectangular channel of this W/h, interpolated in W/h (:func:`chart_at`)
    between the square and rectangular charts among ``charts`` that ``accept``, of that law and physics
    (:func:`section_members`) on one mesh and grid; None where they do not bracket it."""
    members = section_members(charts, law, accept, **physics)
    for like in members:
        family_ = family(members, SECTION_PARAMETER, like)
        values = [v for v, _ in family_]
        if len(family_) >= 2 and min(values) <= width_over_depth <= max(values):
            return chart_at(family_, SECTION_PARAMETER, width_over_depth)
    return None


def select_chart(charts: list[Chart], law: str, geometry: str, accept=lambda chart: True, **physics: float) -> Chart | None:
    """The chart of ``law`` (:func:`parse_law`'s text) in ``geometry`` with these physics parameters
    (``prestress``, ``bending_modulus`` and the law's own; unnamed ones at their defaults, 0 for the
    first two), among ``charts`` that ``accept``: the first exact match, else the chart interpolated in
    the one parameter where the others' values bracket it (:func:`chart_at`), else None."""
    name, law_parameters = parse_law(law)
    wanted = {**{k: v for k, v in get_law(name).parameters().items() if k != "shear_modulus"},
              **dict.fromkeys(PHYSICS_PARAMETERS, 0.0), **law_parameters, **physics}
    candidates = [c for c in charts if c.law == name and c.geometry == geometry and accept(c)]

    def agree(chart: Chart, skip: str | None = None) -> bool:
        return all(math.isclose(chart_parameter(chart, k), v, rel_tol=1e-9, abs_tol=1e-12)
                   for k, v in wanted.items() if k != skip)

    for chart in candidates:
        if agree(chart):
            return chart
    for parameter, value in wanted.items():
        near = [c for c in candidates if agree(c, parameter)]
        if len(near) >= 2:
            members = family(near, parameter, near[0])
            values = [v for v, _ in members]
            if len(members) >= 2 and min(values) < value < max(values):
                return chart_at(members, parameter, value)
    return None
