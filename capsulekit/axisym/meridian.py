"""The capsule meridian: a periodic cubic spline in a material parameter θ ∈ [0, π].

The meridian runs from the front pole (θ = 0, r = 0, largest z) to the rear pole (θ = π, r = 0). Its
nodes are material points: node i keeps its label θ_i for the whole run (on the stress-free sphere of
radius a it sits at z = a cos θ_i, r = a sin θ_i). Node arrays are ``(n, 2)`` with columns (z, r).

Mirrored across the axis (r → −r for θ ∈ (π, 2π)), the meridian is a smooth closed curve, so z(θ) and
the in-plane x(θ) are represented by *periodic* cubic splines through the 2n − 2 nodes of the closed
loop. This imposes the pole conditions exactly: z and the axial density components are even about the
poles (z' = 0 there), r and the radial components odd (r = r'' = 0 there). Everything evaluated from
nodal values is linear in them, so :class:`MeridianBasis` stores the cardinal-spline matrices once:
``even(t, ν) @ values`` and ``odd(t, ν) @ values`` give an even or odd field (or its ν-th θ-derivative)
at the parameters ``t``. Interpolation is O(h⁴), first derivatives O(h³), second O(h²) (de Boor 1978).

Panel rules: every segment [θ_j, θ_{j+1}] carries Q Gauss–Legendre points (level 0); level ℓ splits it
into 4^ℓ equal sub-panels of Q points each, for near-singular pairs.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike
from scipy.interpolate import CubicSpline

from capsulekit._typing import Array
from capsulekit.axisym.quadrature import gauss_legendre
from capsulekit.errors import MeshError


def uniform_theta(nodes: int) -> Array:
    """θ_i = π i/(n − 1), i = 0 … n − 1: nodes equally spaced in arc length on the reference sphere."""
    if nodes < 5:
        raise MeshError(f"a meridian needs at least 5 nodes, got {nodes}")
    return np.linspace(0.0, np.pi, nodes)


def sphere_nodes(theta: ArrayLike, radius: float) -> Array:
    """Nodes (z, r) = a (cos θ, sin θ) of the sphere of radius a, shape ``(n, 2)``; exact zeros at the poles."""
    t = np.asarray(theta, dtype=float)
    out = radius * np.stack([np.cos(t), np.sin(t)], axis=1)
    out[[0, -1], 1] = 0.0
    return out


@dataclass(frozen=True, eq=False)
class MeridianBasis:
    """Cardinal periodic-spline matrices for the material parameters ``theta`` (0 = θ_0 < … < θ_{n−1} = π).

    Parameters
    ----------
    theta
        Nodal parameters, shape ``(n,)``.
    order
        Gauss–Legendre points per panel.
    """

    theta: Array
    order: int = 6

    def __post_init__(self) -> None:
        t = np.asarray(self.theta, dtype=float)
        if t.ndim != 1 or len(t) < 5 or t[0] != 0.0 or t[-1] != np.pi or np.any(np.diff(t) <= 0):
            raise MeshError("theta must increase strictly from 0 to π with at least 5 nodes")
        object.__setattr__(self, "theta", t)

    @property
    def n(self) -> int:
        return len(self.theta)

    @cached_property
    def _loop(self) -> CubicSpline:
        n = self.n
        loop = np.concatenate([self.theta, 2.0 * np.pi - self.theta[-2:0:-1], [2.0 * np.pi]])
        eye = np.eye(2 * n - 2)
        return CubicSpline(loop, np.vstack([eye, eye[:1]]), bc_type="periodic")

    def _fold(self, psi: Array, sign: float) -> Array:
        n = self.n
        out = psi[:, :n].copy()
        mirror = np.arange(2 * n - 3, n - 1, -1)  # loop index of the mirror image of nodes 1 … n−2
        out[:, 1 : n - 1] += sign * psi[:, mirror]
        if sign < 0:
            out[:, [0, n - 1]] = 0.0  # an odd field vanishes on the axis
        return out

    def even(self, t: ArrayLike, nu: int = 0) -> Array:
        """Matrix ``(len(t), n)``: ν-th θ-derivative at ``t`` of the even field with the given nodal values."""
        return self._fold(self._loop(np.ravel(t), nu), 1.0)

    def odd(self, t: ArrayLike, nu: int = 0) -> Array:
        """Matrix ``(len(t), n)`` for an odd field (r, radial components); nodal values at the poles are ignored."""
        return self._fold(self._loop(np.ravel(t), nu), -1.0)

    @cached_property
    def at_nodes(self) -> dict[str, Array]:
        """``{"e1", "e2", "o1", "o2"}``: first and second θ-derivative matrices at the nodes, ``(n, n)``."""
        t = self.theta
        return {"e1": self.even(t, 1), "e2": self.even(t, 2), "o1": self.odd(t, 1), "o2": self.odd(t, 2)}

    @property
    def steps(self) -> Array:
        """Parameter lengths of the n − 1 segments."""
        return np.diff(self.theta)

    def level(self, level: int) -> tuple[Array, Array]:
        """Parameters and weights (in θ) of the level-``level`` rule, each ``(n − 1, 4^level · Q)``."""
        return self._levels(level)

    def _levels(self, level: int) -> tuple[Array, Array]:
        cache = self.__dict__.setdefault("_level_cache", {})
        if level not in cache:
            tau, w = gauss_legendre(self.order)
            sub = 4**level
            offsets = np.arange(sub)[:, None]
            tau_l = ((offsets + tau[None]) / sub).ravel()
            w_l = np.tile(w / sub, sub)
            h = self.steps[:, None]
            cache[level] = (self.theta[:-1, None] + h * tau_l[None], h * w_l[None])
        return cache[level]

    def level_matrices(self, level: int) -> tuple[Array, Array, Array, Array]:
        """(E0, E1, O0, O1) at the level's points, each ``(n − 1, P, n)``."""
        cache = self.__dict__.setdefault("_matrix_cache", {})
        if level not in cache:
            t, _ = self.level(level)
            shape = t.shape + (self.n,)
            cache[level] = tuple(m.reshape(shape) for m in (self.even(t), self.even(t, 1), self.odd(t), self.odd(t, 1)))
        return cache[level]


@dataclass(frozen=True, eq=False)
class Meridian:
    """A meridian shape: nodes ``(n, 2)`` as (z, r) on a :class:`MeridianBasis`.

    Examples
    --------
    >>> b = MeridianBasis(uniform_theta(33))
    >>> m = Meridian(b, sphere_nodes(b.theta, 1.0))
    >>> round(m.volume / (4 * np.pi / 3), 6), round(m.area / (4 * np.pi), 6)  # O(h⁴)
    (1.0, 1.0)
    """

    basis: MeridianBasis
    nodes: Array

    def __post_init__(self) -> None:
        x = np.array(self.nodes, dtype=float)
        if x.shape != (self.basis.n, 2):
            raise MeshError(f"nodes must have shape ({self.basis.n}, 2), got {x.shape}")
        x[[0, -1], 1] = 0.0
        object.__setattr__(self, "nodes", x)

    def evaluate(self, t: ArrayLike, nu: int = 0) -> Array:
        """ν-th θ-derivative of (z, r) at the parameters ``t``, shape ``(len(t), 2)``."""
        b = self.basis
        return np.stack([b.even(t, nu) @ self.nodes[:, 0], b.odd(t, nu) @ self.nodes[:, 1]], axis=1)

    def panel_points(self, level: int = 0) -> tuple[Array, Array]:
        """Points ``(n − 1, P, 2)`` and arc-length weights ``(n − 1, P)`` of a level's rule."""
        E0, E1, O0, O1 = self.basis.level_matrices(level)
        z, r = self.nodes[:, 0], self.nodes[:, 1]
        x = np.stack([E0 @ z, O0 @ r], axis=-1)
        J = np.hypot(E1 @ z, O1 @ r)
        return x, self.basis.level(level)[1] * J

    @cached_property
    def derivatives(self) -> tuple[Array, Array]:
        """(X', X'') at the nodes, each ``(n, 2)`` (θ-derivatives)."""
        d = self.basis.at_nodes
        z, r = self.nodes[:, 0], self.nodes[:, 1]
        return np.stack([d["e1"] @ z, d["o1"] @ r], axis=1), np.stack([d["e2"] @ z, d["o2"] @ r], axis=1)

    @cached_property
    def normals(self) -> Array:
        """Outward unit normals n = (r', −z')/|X'| at the nodes, ``(n, 2)``."""
        d1 = self.derivatives[0]
        return np.stack([d1[:, 1], -d1[:, 0]], axis=1) / np.hypot(d1[:, 0], d1[:, 1])[:, None]

    @cached_property
    def _quad(self) -> tuple[Array, Array, Array]:
        x, _ = self.panel_points(0)
        E1, O1 = self.basis.level_matrices(0)[1], self.basis.level_matrices(0)[3]
        d1 = np.stack([E1 @ self.nodes[:, 0], O1 @ self.nodes[:, 1]], axis=-1)
        return x.reshape(-1, 2), self.basis.level(0)[1].ravel(), d1.reshape(-1, 2)

    @cached_property
    def volume(self) -> float:
        """V = π ∫ r² (−z') dθ (exact for the spline: the integrand is a polynomial of degree 8)."""
        x, w, d1 = self._quad
        return float(np.pi * np.sum(w * x[:, 1] ** 2 * -d1[:, 0]))

    @cached_property
    def area(self) -> float:
        """Surface area 2π ∫ r |X'| dθ."""
        x, w, d1 = self._quad
        return float(2.0 * np.pi * np.sum(w * x[:, 1] * np.hypot(d1[:, 0], d1[:, 1])))

    @cached_property
    def centroid(self) -> float:
        """z of the volume centroid, (π/V) ∫ z r² (−z') dθ."""
        x, w, d1 = self._quad
        return float(np.pi * np.sum(w * x[:, 0] * x[:, 1] ** 2 * -d1[:, 0]) / self.volume)

    @cached_property
    def arc_length(self) -> float:
        """Length of the meridian, pole to pole."""
        _, w, d1 = self._quad
        return float(np.sum(w * np.hypot(d1[:, 0], d1[:, 1])))

    def _velocity_at_points(self, u: ArrayLike) -> tuple[Array, Array]:
        E0, _, O0, _ = self.basis.level_matrices(0)
        u = np.asarray(u, dtype=float)
        return (E0 @ u[:, 0]).ravel(), (O0 @ u[:, 1]).ravel()

    def centroid_velocity(self, u: ArrayLike) -> float:
        """d/dt of the volume centroid, (1/V) ∮ z (u·n) dS = (2π/V) ∫ z r (u_z r' − u_r z') dθ, for nodal
        velocities ``u`` ``(n, 2)`` interpolated by the same splines (exact rate of the spline centroid)."""
        x, w, d1 = self._quad
        uz, ur = self._velocity_at_points(u)
        return float(2.0 * np.pi * np.sum(w * x[:, 0] * x[:, 1] * (uz * d1[:, 1] - ur * d1[:, 0])) / self.volume)

    def volume_flux(self, u: ArrayLike) -> float:
        """dV/dt = 2π ∫ r (u_z r' − u_r z') dθ for nodal velocities ``u`` ``(n, 2)`` (exact for the spline)."""
        return float(np.sum(self.volume_flux_weights * np.asarray(u, dtype=float)))

    @cached_property
    def volume_flux_weights(self) -> Array:
        """``(n, 2)`` weights of :meth:`volume_flux`, linear in the nodal velocities: Σ weights·u."""
        x, w, d1 = self._quad
        E0, _, O0, _ = self.basis.level_matrices(0)
        n = self.basis.n
        factor = 2.0 * np.pi * w * x[:, 1]
        return np.stack([(factor * d1[:, 1]) @ E0.reshape(-1, n), -(factor * d1[:, 0]) @ O0.reshape(-1, n)], axis=1)

    def with_nodes(self, nodes: ArrayLike) -> Meridian:
        return Meridian(self.basis, np.asarray(nodes, dtype=float))

    def sample(self, per_segment: int = 16) -> Array:
        """Points ``(k, 2)`` along the meridian, ``per_segment`` per segment, both poles included."""
        t0, h = self.basis.theta[:-1], self.basis.steps
        t = (t0[:, None] + h[:, None] * np.arange(per_segment)[None] / per_segment).ravel()
        return self.evaluate(np.append(t, np.pi))
