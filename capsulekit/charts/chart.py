"""Reading a chart: its observables interpolated at any (a/ℓ, Ca) where steady states exist.

A :class:`Chart` is one chart group of a file (:mod:`capsulekit.charts.store`) in memory. Its domain
is, at each a/ℓ row, the Ca range from the row's first to its last steady case with no gap; between
rows the bounds are interpolated linearly in a/ℓ. Inside it an observable is interpolated in two
steps, each exact on the nodes: along every row a cubic spline in Ca through its steady cases (not-a-
knot; linear with two cases), then across rows a Lagrange polynomial in a/ℓ through the nearest rows
(the two that bracket it, and the nearest others whose Ca range holds the point, up to four: cubic). Outside it :meth:`Chart.interpolate` raises
:class:`OutsideChartError` naming the bounds, e.g. "Ca 0.09 is above this chart's Ca_max ≈ 0.083 at
a/ℓ 1.1".
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline

from capsulekit._typing import Array
from capsulekit.charts.cases import OBSERVABLES
from capsulekit.charts.store import ChartFileError, chart_keys, read_group
from capsulekit.errors import CapsulekitError

DOMAIN_TOLERANCE = 1e-9
"""Relative slack on the domain bounds (a point on a node is inside)."""


LAGRANGE_ROWS = 4
"""Rows the interpolation across a/ℓ goes through (a cubic)."""

PROFILE = "profile"
"""The field name of the steady mid-plane profiles (:meth:`Chart.values`)."""

SHAPE = "shape"
"""The field name of the steady meshes' nodes (:meth:`Chart.values`)."""


NONNEGATIVE = "Lp"
"""The observable the interpolant clips at 0 (:meth:`Chart.tabulate`): the parachute's depth."""


class OutsideChartError(CapsulekitError, ValueError):
    """A point outside the domain where the chart has steady states."""


@dataclass(frozen=True, eq=False)
class Chart:
    """One chart in memory.

    Attributes
    ----------
    key
        Its group name in the file.
    attrs
        The group's attributes: law, law_parameters, geometry, solver, nodes, bending_modulus, ...,
        provenance.
    size_ratios, capillary_numbers
        The grid, ``(n_a,)`` and ``(n_ca,)``.
    observables
        Each observable on the grid, ``(n_a, n_ca)``, NaN where not run or not steady-valid.
    steady
        ``(n_a, n_ca)`` bool.
    outcome
        ``(n_a, n_ca)`` str.
    data
        Every dataset of the group (profiles, sections, shapes, bookkeeping), by name.
    source
        The file it was read from.
    """

    key: str
    attrs: dict
    size_ratios: Array
    capillary_numbers: Array
    observables: dict[str, Array]
    steady: np.ndarray
    outcome: np.ndarray
    data: dict = field(repr=False)
    source: Path | None = None
    _splines: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    @classmethod
    def from_group(cls, data: dict, key: str, source: Path | None = None) -> Chart:
        attrs = dict(data["attrs"])
        for name in ("law_parameters", "physics", "criteria"):
            if isinstance(attrs.get(name), str):
                attrs[name] = json.loads(attrs[name])
        return cls(key=key, attrs=attrs, size_ratios=np.asarray(data["size_ratio"], dtype=float),
                   capillary_numbers=np.asarray(data["capillary_number"], dtype=float),
                   observables={k: np.asarray(data[f"observables/{k}"], dtype=float) for k in OBSERVABLES},
                   steady=np.asarray(data["steady"]) == 1,
                   outcome=np.vectorize(lambda b: b.decode())(data["outcome"]).astype(str),
                   data=data, source=source)

    @property
    def law(self) -> str:
        return str(self.attrs["law"])

    @property
    def geometry(self) -> str:
        return str(self.attrs["geometry"])

    def describe(self) -> str:
        """One line: law, parameters, channel, solver, resolution, grid and steady count."""
        params = ", ".join(f"{k}={v:g}" for k, v in self.attrs.get("law_parameters", {}).items() if k != "shear_modulus")
        extra = f", W/h {self.attrs['width_over_depth']:g}" if self.geometry == "rectangular" else ""
        kb = f", k_b {self.attrs['bending_modulus']:g}" if self.attrs.get("bending_modulus") else ""
        kb += f", prestress α {self.attrs['prestress']:g}" if self.attrs.get("prestress") else ""
        kb += f", held {self.attrs['depth_offset']:g}ℓ off the axis in depth" if self.attrs.get("depth_offset") else ""
        return (f"{self.law}{f' ({params})' if params else ''} in a {self.geometry} channel{extra}{kb}, "
                f"{self.attrs['solver']} solver, {self.attrs['nodes']} nodes: a/ℓ {self.size_ratios.min():g}–"
                f"{self.size_ratios.max():g} ({len(self.size_ratios)}), Ca {self.capillary_numbers.min():g}–"
                f"{self.capillary_numbers.max():g} ({len(self.capillary_numbers)}), "
                f"{int(self.steady.sum())}/{self.steady.size} steady")

    @cached_property
    def row_ranges(self) -> Array:
        """Per a/ℓ row, the Ca range ``(n_a, 2)`` of its contiguous steady cases from the first steady
        one (NaN for a row with fewer than two)."""
        out = np.full((len(self.size_ratios), 2), np.nan)
        for i, row in enumerate(self.steady):
            idx = np.flatnonzero(row)
            if len(idx) == 0:
                continue
            first = idx[0]
            last = first
            while last + 1 < len(row) and row[last + 1]:
                last += 1
            if last > first:
                out[i] = self.capillary_numbers[first], self.capillary_numbers[last]
        return out

    def ca_bounds(self, size_ratio: float) -> tuple[float, float]:
        """The domain's Ca range at ``size_ratio`` (rows' bounds interpolated linearly in a/ℓ)."""
        a = self.size_ratios
        ok = ~np.isnan(self.row_ranges[:, 0])
        if ok.sum() == 0:
            raise OutsideChartError(f"chart {self.key} has no row with two or more steady cases")
        lo, hi = a[ok].min(), a[ok].max()
        span = DOMAIN_TOLERANCE * max(1.0, abs(hi))
        if not (lo - span <= size_ratio <= hi + span):
            raise OutsideChartError(f"a/ℓ {size_ratio:g} is outside this chart's a/ℓ range [{lo:g}, {hi:g}] "
                                    f"({self.describe()})")
        return (float(np.interp(size_ratio, a[ok], self.row_ranges[ok, 0])),
                float(np.interp(size_ratio, a[ok], self.row_ranges[ok, 1])))

    def check_inside(self, size_ratio: float, capillary_number: float) -> None:
        """Raise :class:`OutsideChartError` unless (a/ℓ, Ca) is in the domain."""
        low, high = self.ca_bounds(size_ratio)
        span = DOMAIN_TOLERANCE * high
        if capillary_number > high + span:
            raise OutsideChartError(f"Ca {capillary_number:g} is above this chart's Ca_max ≈ {high:.3g} at a/ℓ "
                                    f"{size_ratio:g} (the largest steady Ca there; {self.law} {self.geometry})")
        if capillary_number < low - span:
            raise OutsideChartError(f"Ca {capillary_number:g} is below this chart's smallest Ca ≈ {low:.3g} at a/ℓ "
                                    f"{size_ratio:g} ({self.law} {self.geometry})")

    def values(self, name: str | tuple[str, ...]) -> Array:
        """The stored values of field ``name`` on the grid: an observable ``(n_a, n_ca)``; several
        observables stacked, ``(n_a, n_ca, len(name))``; or ``profile`` ``(n_a, n_ca, K, 2)`` — each
        steady mid-plane profile (z, y) over ℓ, from its front tip, shifted along z so that its area
        centroid is at z = 0 (the microscope's frame); or ``shape`` ``(n_a, n_ca, n, d)`` — each steady
        mesh's nodes over ℓ ((x, y, z) of the 3D solver's surface, (z, r) of the axisymmetric one's
        meridian), shifted along z so that their mean z is 0 (the nodes are the same material points
        in every case, so they interpolate like the profile's points)."""
        if isinstance(name, tuple):
            return np.stack([self.values(n) for n in name], axis=-1)
        if name in self.observables:
            return self.observables[name]
        if name == PROFILE:
            profiles = np.array(self.data["profile"], dtype=float)
            return profiles - np.stack([area_centroid_z(profiles), np.zeros(profiles.shape[:2])], axis=-1)[:, :, None, :]
        if name == SHAPE and SHAPE in self.data:
            nodes = np.array(self.data[SHAPE], dtype=float)
            axis = 2 if nodes.shape[-1] == 3 else 0
            nodes[..., axis] -= nodes[..., axis].mean(axis=-1, keepdims=True)
            return nodes
        raise KeyError(f"unknown observable {name!r}; the chart has {sorted(self.observables)}, {PROFILE!r}"
                       + (f" and {SHAPE!r}" if SHAPE in self.data else ""))

    def _row_splines(self, name: str | tuple[str, ...]) -> list[CubicSpline | None]:
        if name not in self._splines:
            values = self.values(name)
            rows: list[CubicSpline | None] = []
            for i, (low, high) in enumerate(self.row_ranges):
                cols = (self.capillary_numbers >= low) & (self.capillary_numbers <= high)
                x, y = self.capillary_numbers[cols], values[i, cols]
                rows.append(None if math.isnan(low) or np.isnan(y).any() else row_spline(x, y))
            self._splines[name] = rows
        return self._splines[name]

    def interpolate(self, name: str, size_ratio: float, capillary_number: float) -> float:
        """Observable ``name`` (one of :data:`~capsulekit.charts.cases.OBSERVABLES`) at (a/ℓ, Ca).

        Raises
        ------
        OutsideChartError
            Outside the domain (module docstring).
        """
        self.check_inside(size_ratio, capillary_number)
        value = self.tabulate(name, [size_ratio], [capillary_number])[0, 0]
        if np.isnan(value).any():
            raise OutsideChartError(f"{name} is not known on both sides of a/ℓ {size_ratio:g} in chart {self.key}")
        return float(value)

    def profile(self, size_ratio: float, capillary_number: float) -> Array:
        """The steady mid-plane profile ``(K, 2)`` (z, y) over ℓ at (a/ℓ, Ca), area centroid at z = 0,
        from its front tip counter-clockwise: the stored profiles interpolated point by point (they are
        sampled equally in arc length, so point k of every profile is at the same fraction of the
        perimeter).

        Raises
        ------
        OutsideChartError
            Outside the domain (module docstring).
        """
        self.check_inside(size_ratio, capillary_number)
        return self.tabulate(PROFILE, [size_ratio], [capillary_number])[0, 0]

    def shape(self, size_ratio: float, capillary_number: float) -> Array:
        """The steady mesh's nodes ``(n, d)`` over ℓ at (a/ℓ, Ca), mean z at 0 (:meth:`values`), the
        stored nodes interpolated point by point like :meth:`profile`.

        Raises
        ------
        OutsideChartError
            Outside the domain, or where a row's steady cases lack their shapes.
        """
        self.check_inside(size_ratio, capillary_number)
        nodes = self.tabulate(SHAPE, [size_ratio], [capillary_number])[0, 0]
        if np.isnan(nodes).any():
            raise OutsideChartError(f"chart {self.key} has no steady shapes on both sides of a/ℓ {size_ratio:g}")
        return nodes

    def tabulate(self, name: str | tuple[str, ...], size_ratios: Array | list[float], capillary_numbers: Array | list[float]) -> Array:
        """Field ``name`` (an observable, several, or ``profile``: :meth:`values`) on the grid ``size_ratios`` ×
        ``capillary_numbers``, shape ``(n, m, *tail)``, NaN outside the
        domain: the same interpolant as :meth:`interpolate` (module docstring), evaluated at once.
        L_p, a depth that is 0 for a convex rear, is clipped at 0: the cubics ring below it next to the
        parachute's onset (down to −0.015ℓ on the shipped square charts, over 13–44 % of a chart's
        domain), and the truth is never there, so the clip only brings the value closer to it."""
        a_new = np.atleast_1d(np.asarray(size_ratios, dtype=float))
        ca = np.atleast_1d(np.asarray(capillary_numbers, dtype=float))
        splines = self._row_splines(name)
        tail = self.values(name).shape[2:]
        a = self.size_ratios
        have = [i for i, spline in enumerate(splines) if spline is not None]
        along = np.full((len(a), len(ca), *tail), np.nan)
        covers = np.zeros((len(a), len(ca)), dtype=bool)
        for i in have:
            low, high = self.row_ranges[i]
            along[i] = splines[i](ca)  # type: ignore[misc]
            covers[i] = (ca >= low * (1 - 1e-9)) & (ca <= high * (1 + 1e-9))
        out = np.full((len(a_new), len(ca), *tail), np.nan)
        for k, at in enumerate(a_new):
            try:
                low, high = self.ca_bounds(float(at))
            except OutsideChartError:
                continue
            inside = np.flatnonzero((ca >= low - DOMAIN_TOLERANCE * high) & (ca <= high * (1 + DOMAIN_TOLERANCE)))
            exact = [i for i in have if abs(a[i] - at) <= 1e-12 * max(1.0, abs(at))]
            if exact:
                out[k, inside] = along[exact[0], inside]
                continue
            below = [i for i in have if a[i] < at]
            above = [i for i in have if a[i] > at]
            if not below or not above or not inside.size:
                continue
            # the bracketing rows always (a short row's spline reaches past its last case by less than
            # the domain's linear bound allows), then the nearest other rows covering Ca, up to four: cubic
            pick = [below[-1], above[0]]
            others = np.array(sorted((i for i in have if i not in pick), key=lambda i: abs(a[i] - at)), dtype=int)
            chosen = np.zeros((len(others), len(inside)), dtype=bool)
            if len(others):
                cover = covers[others][:, inside]
                chosen = cover & (np.cumsum(cover, axis=0) <= LAGRANGE_ROWS - 2)
            patterns, which = np.unique(chosen, axis=1, return_inverse=True)
            for p in range(patterns.shape[1]):
                cols = inside[which.ravel() == p]
                rows = pick + [int(i) for i in others[patterns[:, p]]]
                weights = lagrange_weights(a[rows], float(at))
                out[k, cols] = np.tensordot(weights, along[rows][:, cols], axes=(0, 0))
        return clipped(name, out)

    def on_grid(self, size_ratios: Array, capillary_numbers: Array) -> Chart:
        """This chart's cases on the sub-grid ``size_ratios`` × ``capillary_numbers`` (points of its own
        grid, matched to 1e-9): every grid field restricted, the rest as it is.

        Raises
        ------
        OutsideChartError
            A value that is not on this chart's grid.
        """
        def index(grid: Array, wanted: Array, what: str) -> np.ndarray:
            found = [np.flatnonzero(np.abs(grid - w) <= 1e-9 * max(1.0, abs(w))) for w in np.asarray(wanted, float)]
            missing = [float(w) for w, f in zip(wanted, found) if not f.size]
            if missing:
                raise OutsideChartError(f"{what} {missing} are not on the grid of chart {self.key}")
            return np.array([f[0] for f in found], dtype=int)

        rows = index(self.size_ratios, size_ratios, "a/ℓ")
        cols = index(self.capillary_numbers, capillary_numbers, "Ca")
        grid = self.steady.shape

        def take(values):
            return np.asarray(values)[np.ix_(rows, cols)] if np.shape(values)[:2] == grid else values

        data = {name: take(values) for name, values in self.data.items()}
        data.update(size_ratio=self.size_ratios[rows], capillary_number=self.capillary_numbers[cols])
        return Chart(key=f"{self.key}[{len(rows)}×{len(cols)}]", attrs=dict(self.attrs),
                     size_ratios=self.size_ratios[rows], capillary_numbers=self.capillary_numbers[cols],
                     observables={k: take(v) for k, v in self.observables.items()}, steady=take(self.steady),
                     outcome=take(self.outcome), data=data, source=self.source)

    def masked(self, steady: np.ndarray) -> Chart:
        """This chart with its steady cases outside ``steady`` (``(n_a, n_ca)`` bool) dropped: the same
        interpolant as another chart's with that domain on this grid, for differences that cancel it."""
        keep = self.steady & steady
        return Chart(key=f"{self.key}[masked {int(keep.sum())}]", attrs=dict(self.attrs), size_ratios=self.size_ratios,
                     capillary_numbers=self.capillary_numbers,
                     observables={k: np.where(keep, v, np.nan) for k, v in self.observables.items()}, steady=keep,
                     outcome=np.where(keep, self.outcome, "masked"), data=self.data, source=self.source)

    def query(self, size_ratio: float, capillary_number: float) -> dict[str, float]:
        """Every observable at (a/ℓ, Ca), with the keys of ``summary.json``."""
        self.check_inside(size_ratio, capillary_number)
        return {name: self.interpolate(name, size_ratio, capillary_number) for name in OBSERVABLES
                if not np.isnan(self.observables[name][self.steady]).all()}


def clipped(name: str | tuple[str, ...], values: Array) -> Array:
    """``values`` of field ``name`` (several stacked on the last axis) as the chart reads them, in place:
    :data:`NONNEGATIVE` clipped at 0, NaN kept (:meth:`Chart.tabulate`)."""
    names = (name,) if isinstance(name, str) else name
    if NONNEGATIVE in names:
        depth = values if isinstance(name, str) else values[..., names.index(NONNEGATIVE)]
        np.maximum(depth, 0.0, out=depth)
    return values


def row_spline(capillary_numbers: Array, values: Array) -> CubicSpline:
    """The interpolant of one row in Ca: a not-a-knot cubic spline (natural with three cases or fewer:
    linear through two)."""
    return CubicSpline(capillary_numbers, values, bc_type="not-a-knot" if len(capillary_numbers) > 3 else "natural")


def lagrange_weights(nodes: Array, at: float) -> Array:
    """Weights w_k of the Lagrange polynomial through ``nodes`` evaluated at ``at``: p(at) = Σ w_k y_k."""
    x = np.asarray(nodes, dtype=float)
    return np.array([np.prod([(at - x[m]) / (x[k] - x[m]) for m in range(len(x)) if m != k]) for k in range(len(x))])


def area_centroid_z(profiles: Array) -> Array:
    """Axial coordinate of the area centroid of closed polygons (z, y), ``(..., K, 2)`` → ``(...)``."""
    z, y = profiles[..., 0], profiles[..., 1]
    z1, y1 = np.roll(z, -1, axis=-1), np.roll(y, -1, axis=-1)
    cross = z * y1 - z1 * y
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.sum((z + z1) * cross, axis=-1) / (3.0 * np.sum(cross, axis=-1))


def read_charts(path: str | Path) -> list[Chart]:
    """Every chart of a file."""
    path = Path(path)
    return [Chart.from_group(read_group(path, key), key, path) for key in chart_keys(path)]


UNSTORED_DEFAULTS = {"prestress": 0.0, "bending_reference": "flat", "depth_offset": 0.0}
"""Physics attributes a chart of the paper's model does not store (:attr:`ChartSpec.physics`), with
their values there."""


def find_chart(charts: list[Chart], *, law: str, geometry: str, **attrs) -> Chart:
    """The one chart of ``charts`` with this law, geometry and attributes (e.g. ``nodes=33``); the
    physics of :data:`UNSTORED_DEFAULTS` not named is the paper's (no prestress, a flat bending
    reference, a centred capsule), so that a family of prestressed charts beside the paper's does not make it ambiguous.

    Raises
    ------
    ChartFileError
        None matches, naming what there is; or several match.
    """
    wanted = {**UNSTORED_DEFAULTS, **attrs}
    found = [c for c in charts if c.law == law and c.geometry == geometry and
             all(c.attrs.get(k, UNSTORED_DEFAULTS.get(k)) == v for k, v in wanted.items())]
    if len(found) == 1:
        return found[0]
    have = "; ".join(c.describe() for c in charts) or "no chart"
    if not found:
        raise ChartFileError(f"no {law} chart in the {geometry} channel{f' with {attrs}' if attrs else ''}; "
                             f"there is: {have}")
    raise ChartFileError(f"{len(found)} {law} charts in the {geometry} channel match; pick one by its "
                         f"attributes: {have}")
