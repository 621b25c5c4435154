"""Channels (straight prisms along z) and their undisturbed flows u∞ (physics.md §1, §3).

Conventions (physics.md §1): the channel axis is z and the flow goes to +z; the cross-section lies in
the xy plane; a rectangular channel has its width W along y and its depth h along x. The length scale
ℓ is the half-side of a square channel, √(W h)/2 for a W × h rectangle (paper eq. 1) and the radius of
a circular one; the velocity scale V is the mean velocity of u∞. Points are ``(..., 3)`` arrays
(normally ``(n, 3)``), components on the last axis.

Every flow meets :class:`UndisturbedFlow`; the bounded ones (``bounded = True``) are also
:class:`Channel`: they have a cross-section, a mean velocity and a boundary mesh B (wall plus end
sections, :mod:`capsulekit.geometry.channel_mesh`) for the boundary-integral solver. The unbounded
:class:`SimpleShear` has neither wall nor mean velocity.

Examples
--------
>>> import capsulekit as ck
>>> duct = ck.SquareChannel()
>>> round(duct.max_velocity / duct.mean_velocity, 5)
2.09626
>>> mesh = duct.boundary_mesh()  # element size 0.1 ℓ, ends at z = ±3 ℓ
>>> mesh.is_closed(), round(mesh.volume / (duct.cross_section_area * 6.0), 12)
(True, 1.0)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import ClassVar, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from capsulekit._typing import Array, BoolArray
from capsulekit.errors import ParameterError
from capsulekit.geometry.channel_mesh import (
    INLET,
    OUTLET,
    WALL,
    channel_levels,
    disk_section,
    prism_boundary,
    rectangle_section,
)
from capsulekit.geometry.duct_flow import duct_flux, duct_velocity
from capsulekit.geometry.mesh import SurfaceMesh

__all__ = [
    "INLET",
    "OUTLET",
    "WALL",
    "Channel",
    "CircularChannel",
    "RectangularChannel",
    "SimpleShear",
    "SquareChannel",
    "UndisturbedFlow",
]

BOUNDARY_RTOL = 1e-12
"""Points within this many ℓ outside the wall still count as inside (floating-point wall nodes)."""


def _positive(name: str, value: object) -> float:
    """``value`` as a float, or a ParameterError unless it is a positive finite real number."""
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a positive finite number, got {value!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise ParameterError(f"{name} must be a positive finite number, got {value!r}")
    return v


def _as_points(points: ArrayLike) -> Array:
    p = np.asarray(points, dtype=float)
    if p.ndim == 0 or p.shape[-1] != 3:
        raise ParameterError(f"points must have shape (..., 3), got {p.shape}")
    return p


def _axial_velocity(points: Array, uz: Array) -> Array:
    u = np.zeros_like(points)
    u[..., 2] = uz
    return u


@runtime_checkable
class UndisturbedFlow(Protocol):
    """What the solver needs of any imposed flow: u∞, its length scale, and a wall if there is one."""

    @property
    def bounded(self) -> bool:
        """True when the flow is confined by a wall (then :meth:`boundary_mesh` is a mesh)."""

    @property
    def length_scale(self) -> float:
        """ℓ, the length unit of the problem (length units)."""

    def undisturbed_velocity(self, points: ArrayLike) -> Array:
        """u∞ at ``points`` ``(..., 3)``, same shape (velocity units)."""

    def boundary_mesh(
        self,
        *,
        element_size: float | None = None,
        half_length: float | None = None,
        refined_half_length: float | None = None,
        growth: float = 1.2,
        max_element_size: float | None = None,
    ) -> SurfaceMesh | None:
        """Closed boundary B of the truncated channel, or None for an unbounded flow."""

    def wall_distance(self, points: ArrayLike) -> Array:
        """Signed distance to the nearest wall, shape ``points.shape[:-1]`` (> 0 inside)."""

    def contains(self, points: ArrayLike) -> BoolArray:
        """True where the point lies in the (closed) cross-section, shape ``points.shape[:-1]``."""


@runtime_checkable
class Channel(UndisturbedFlow, Protocol):
    """A straight channel along z with pressure-driven flow u∞ = u(x, y) e_z of mean velocity V.

    :meth:`boundary_mesh` returns the closed triangulated boundary B of the channel truncated at
    z = ±L_t (physics.md §3): triangle labels :data:`WALL` (0, wall W), :data:`INLET` (1, section S1
    at z = −L_t) and :data:`OUTLET` (2, S2 at z = +L_t). Its normals point *out of the fluid*, away
    from the channel interior — the outward orientation of every closed
    :class:`~capsulekit.geometry.mesh.SurfaceMesh`, so that ``mesh.volume`` is the prism volume
    (on S1 the normal is −e_z, on S2 +e_z), and one convention serves every closed mesh. The
    single layer's null vector is n up to sign, so the BEM deflation does not care; the paper's n
    on B points into the suspending fluid, i.e. it is −(mesh normal), which matters wherever the
    sign does (fluxes through S1, S2; the pressure drop, paper eq. 7). Lengths are in the caller's units (the same as ℓ); the defaults are
    element size 0.1 ℓ, uniform over ``half_length`` L_t = 3 ℓ (``refined_half_length`` = L_t: no axial
    growth; a shorter refined part grows by ``growth`` per element up to ``max_element_size``, which
    costs accuracy, see :data:`~capsulekit.geometry.channel_mesh.MESH_DEFAULTS`).
    """

    @property
    def mean_velocity(self) -> float:
        """V, the cross-section mean of u∞ (velocity units)."""

    @property
    def cross_section_area(self) -> float:
        """Area of the exact cross-section (length units²)."""

    def boundary_mesh(
        self,
        *,
        element_size: float | None = None,
        half_length: float | None = None,
        refined_half_length: float | None = None,
        growth: float = 1.2,
        max_element_size: float | None = None,
    ) -> SurfaceMesh:
        """Closed, outward-oriented, labelled boundary B (see the class docstring)."""


class _RectangularSection:
    """Shared code of the rectangular ducts |x| ≤ a = h/2, |y| ≤ b = W/2 (series in duct_flow)."""

    bounded: ClassVar[bool] = True
    mean_velocity: float

    @property
    def half_depth(self) -> float:  # a, along x
        raise NotImplementedError

    @property
    def half_width(self) -> float:  # b, along y
        raise NotImplementedError

    @property
    def length_scale(self) -> float:
        """ℓ = √(W h)/2 (paper eq. 1)."""
        return math.sqrt(self.half_depth * self.half_width)

    @property
    def cross_section_area(self) -> float:
        """W h."""
        return 4.0 * self.half_depth * self.half_width

    @cached_property
    def _raw_mean(self) -> float:
        """Mean of the raw series solution (∇²u = −1), Q / (4ab) with the exact flux Q."""
        return duct_flux(self.half_depth, self.half_width) / (4.0 * self.half_depth * self.half_width)

    def _uz(self, x: ArrayLike, y: ArrayLike) -> Array:
        a, b = self.half_depth, self.half_width
        return self.mean_velocity / self._raw_mean * duct_velocity(x, y, a, b)

    @cached_property
    def max_velocity(self) -> float:
        """Centreline velocity u∞(0, 0) (velocity units); 2.09626 V for a square duct."""
        return float(self._uz(0.0, 0.0))

    def undisturbed_velocity(self, points: ArrayLike) -> Array:
        """u∞ = u(x, y) e_z, the duct series normalised to mean V; 0 outside the section.

        The series (:mod:`capsulekit.geometry.duct_flow`, Poiseuille profile in the thinner
        direction, the image of the nearest short wall summed in closed form) has an a-priori
        truncation error below 10⁻¹⁴ V everywhere in the section, walls and corners included.
        """
        p = _as_points(points)
        return _axial_velocity(p, self._uz(p[..., 0], p[..., 1]))

    def wall_distance(self, points: ArrayLike) -> Array:
        """min(a − |x|, b − |y|) inside; minus the distance to the rectangle outside."""
        p = _as_points(points)
        dx, dy = self.half_depth - np.abs(p[..., 0]), self.half_width - np.abs(p[..., 1])
        outside = -np.hypot(np.minimum(dx, 0.0), np.minimum(dy, 0.0))
        return np.where((dx >= 0) & (dy >= 0), np.minimum(dx, dy), outside)

    def contains(self, points: ArrayLike) -> BoolArray:
        """|x| ≤ a and |y| ≤ b (to :data:`BOUNDARY_RTOL` ℓ)."""
        return self.wall_distance(points) >= -BOUNDARY_RTOL * self.length_scale

    def boundary_mesh(
        self,
        *,
        element_size: float | None = None,
        half_length: float | None = None,
        refined_half_length: float | None = None,
        growth: float = 1.2,
        max_element_size: float | None = None,
    ) -> SurfaceMesh:
        """Closed boundary B (:class:`Channel`): each side in an even number of intervals ≤ h, the
        corners being nodes, end sections on the structured grid of the perimeter nodes."""
        h, z = channel_levels(self.length_scale, element_size=element_size, half_length=half_length,
                              refined_half_length=refined_half_length, growth=growth,
                              max_element_size=max_element_size)  # fmt: skip
        return prism_boundary(*rectangle_section(self.half_depth, self.half_width, h), z)


@dataclass(frozen=True)
class RectangularChannel(_RectangularSection):
    """Rectangular duct of width W (along y) and depth h (along x), pressure-driven flow.

    u∞ = u(x, y) e_z solves ∇²u = const in |x| < h/2, |y| < W/2 with u = 0 on the walls (series of
    physics.md §3, :mod:`capsulekit.geometry.duct_flow`), normalised by the exact flux to mean V.
    ℓ = √(W h)/2 (paper eq. 1).

    Parameters
    ----------
    width
        W, along y (length units).
    depth
        h, along x, the optical axis (length units).
    mean_velocity
        V (velocity units).

    Examples
    --------
    >>> duct = RectangularChannel(width=57.5, depth=52.0)  # the paper's channel, in µm
    >>> round(duct.length_scale, 2)
    27.34
    """

    width: float
    depth: float
    mean_velocity: float = 1.0

    def __post_init__(self) -> None:
        for name in ("width", "depth", "mean_velocity"):
            object.__setattr__(self, name, _positive(name, getattr(self, name)))

    @property
    def half_depth(self) -> float:
        return self.depth / 2.0

    @property
    def half_width(self) -> float:
        return self.width / 2.0


@dataclass(frozen=True)
class SquareChannel(_RectangularSection):
    """Square duct |x|, |y| ≤ ``half_side`` (paper Fig. 2), ℓ = half-side, u_max = 2.09626 V.

    Parameters
    ----------
    half_side
        ℓ (length units).
    mean_velocity
        V (velocity units).

    Examples
    --------
    >>> SquareChannel().undisturbed_velocity([[0.0, 1.0, 0.0]])  # on the wall
    array([[0., 0., 0.]])
    """

    half_side: float = 1.0
    mean_velocity: float = 1.0

    def __post_init__(self) -> None:
        for name in ("half_side", "mean_velocity"):
            object.__setattr__(self, name, _positive(name, getattr(self, name)))

    @property
    def half_depth(self) -> float:
        return self.half_side

    @property
    def half_width(self) -> float:
        return self.half_side


@dataclass(frozen=True)
class CircularChannel:
    """Circular tube r ≤ R with Poiseuille flow u∞ = 2V (1 − r²/R²) e_z; ℓ = R.

    Parameters
    ----------
    radius
        R (length units).
    mean_velocity
        V (velocity units).

    Examples
    --------
    >>> CircularChannel(radius=2.0).undisturbed_velocity([[1.0, 0.0, 5.0]])
    array([[0. , 0. , 1.5]])
    """

    radius: float = 1.0
    mean_velocity: float = 1.0
    bounded: ClassVar[bool] = True

    def __post_init__(self) -> None:
        for name in ("radius", "mean_velocity"):
            object.__setattr__(self, name, _positive(name, getattr(self, name)))

    @property
    def length_scale(self) -> float:
        """ℓ = R."""
        return self.radius

    @property
    def cross_section_area(self) -> float:
        """π R² (the boundary mesh encloses the inscribed polygon, slightly less)."""
        return math.pi * self.radius**2

    @property
    def max_velocity(self) -> float:
        """Centreline velocity 2V."""
        return 2.0 * self.mean_velocity

    def undisturbed_velocity(self, points: ArrayLike) -> Array:
        """u∞ = 2V (1 − r²/R²) e_z, 0 outside the tube."""
        p = _as_points(points)
        r2 = (p[..., 0] ** 2 + p[..., 1] ** 2) / self.radius**2
        return _axial_velocity(p, 2.0 * self.mean_velocity * np.maximum(1.0 - r2, 0.0))

    def wall_distance(self, points: ArrayLike) -> Array:
        """R − r (negative outside)."""
        p = _as_points(points)
        return self.radius - np.hypot(p[..., 0], p[..., 1])

    def contains(self, points: ArrayLike) -> BoolArray:
        """r ≤ R (to :data:`BOUNDARY_RTOL` ℓ)."""
        return self.wall_distance(points) >= -BOUNDARY_RTOL * self.radius

    def boundary_mesh(
        self,
        *,
        element_size: float | None = None,
        half_length: float | None = None,
        refined_half_length: float | None = None,
        growth: float = 1.2,
        max_element_size: float | None = None,
    ) -> SurfaceMesh:
        """Closed boundary B (:class:`Channel`): the wall is the prism on the inscribed regular
        polygon (a multiple of 4 nodes on r = R, chord ≤ h), end sections on concentric rings."""
        h, z = channel_levels(self.radius, element_size=element_size, half_length=half_length,
                              refined_half_length=refined_half_length, growth=growth,
                              max_element_size=max_element_size)  # fmt: skip
        return prism_boundary(*disk_section(self.radius, h), z)


@dataclass(frozen=True)
class SimpleShear:
    """Unbounded simple shear u∞ = γ̇ y e_x (no wall).

    Lengths are over the capsule radius a, hence ``length_scale = 1``; there is no mean velocity
    (the velocity scale is γ̇ a), so a SimpleShear is an :class:`UndisturbedFlow` but not a
    :class:`Channel`. :meth:`boundary_mesh` returns None: there is no boundary B.

    Parameters
    ----------
    shear_rate
        γ̇ (1/time units).

    Examples
    --------
    >>> SimpleShear(shear_rate=2.0).undisturbed_velocity([[0.0, 0.5, 0.0]])
    array([[1., 0., 0.]])
    """

    shear_rate: float = 1.0
    bounded: ClassVar[bool] = False
    length_scale: ClassVar[float] = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "shear_rate", _positive("shear_rate", self.shear_rate))

    def undisturbed_velocity(self, points: ArrayLike) -> Array:
        """u∞ = γ̇ y e_x."""
        p = _as_points(points)
        u = np.zeros_like(p)
        u[..., 0] = self.shear_rate * p[..., 1]
        return u

    def boundary_mesh(self, **options: object) -> None:
        """None: an unbounded flow has no boundary B (``options`` are accepted and ignored)."""

    def wall_distance(self, points: ArrayLike) -> Array:
        """+∞ everywhere (no wall)."""
        return np.full(_as_points(points).shape[:-1], np.inf)

    def contains(self, points: ArrayLike) -> BoolArray:
        """True everywhere."""
        return np.ones(_as_points(points).shape[:-1], dtype=bool)
