"""The Stokes double-layer operator of a closed capsule surface, with singularity subtraction.

For a velocity-like density ``u`` on the closed surface ``C`` (nodal values, P1 on flat triangles)
and the outward normal ``n``, the double layer is

    K[u](x) = (1/8π) ∫_C u(y)·T(y − x)·n(y) dS_y,    T_ikl(r) = −6 r_i r_k r_l / |r|⁵

(Pozrikidis 1992, *Boundary Integral and Singularity Methods*, eqs. 2.2.9 and 2.3.11; ``T`` is the
stress of the Stokeslet of ``capsulekit.bem.kernels``). It enters the boundary integral equation of a
capsule whose inner viscosity is λ times the outer one (Pozrikidis 1992, eq. 5.3.9; Ramanujan &
Pozrikidis 1998, eq. 2.5) with the factor (1 − λ): see :mod:`capsulekit.flow`.

**Singularity subtraction.** The identity (Pozrikidis 1992, eq. 2.3.19)

    (1/8π) ∫_C T(y − x)·n(y) dS_y = −I (x inside C),  −I/2 (x on C),  0 (x outside C)

makes every integral below one of ``u(y) − u(x⁰)``, which vanishes at the singular point:

- at a node ``x_i`` of ``C``: ``K[u](x_i) = (1/8π) ∫ (u(y) − u_i)·T·n dS − u_i/2``;
- at a point outside ``C`` (the channel wall): ``K[u](x) = (1/8π) ∫ (u(y) − u(x⁰))·T·n dS`` with
  ``x⁰`` the node of ``C`` nearest to ``x``.

A rigid motion ``u = U + Ω × x`` then gives ``−u/2`` on ``C`` exactly (for the rotation
``(u(y) − u_i)·r = (Ω × r)·r = 0`` term by term; tested to 1e-14), and a translation 0 outside: this is
what keeps the steady shape of a capsule in a channel, a rigid translation, independent of λ (paper
§III D). The remaining integrand is bounded
(``|u(y) − u_i| = O(r)`` against ``T = O(1/r²)``, and on the flat triangles around ``x_i`` the product
``r·n`` vanishes), so each integral is one point sum over the surface rule of the single layer
(:func:`~.quadrature.surface_rule`, degree 3: vertices, edge midpoints, centroids), the point on the
target left out. Its error is measured in the tests (``K[n] = n/2`` on a sphere: ``O(h²)``, the
Hadamard–Rybczynski drop at λ = 0.2 and 5) and is of the order of the P1 discretisation error.
Near-singular targets (a wall in a lubrication film) get no special rule: the subtraction at the
nearest node is what keeps them bounded.

Cost: one compiled point sum of ``n`` targets over the ``N + E + m ≈ 3m`` surface points: at 2562
nodes on one thread 0.17 s an apply against 0.15 s for the prepared single layer, 0.01 s to prepare
(measured 2026-12-17 in one process).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial import cKDTree

from capsulekit._typing import Array, IntArray
from capsulekit.bem.backends import _backend
from capsulekit.bem.operators import _EXCLUSION
from capsulekit.bem.pairs import _geometry, _SurfaceRule
from capsulekit.bem.quadrature import surface_rule
from capsulekit.errors import ParameterError
from capsulekit.geometry.mesh import SurfaceMesh

__all__ = ["DoubleLayerOperator", "double_layer_apply", "double_layer_operator", "rule_normals", "rule_values"]


def rule_values(mesh: SurfaceMesh, rule: _SurfaceRule, degree: int, u: Array) -> Array:
    """The P1 density ``u`` (N, 3) at the surface-rule points, ``(S, 3)`` (the same value from every
    triangle that shares a point)."""
    at_points = np.einsum("qk,mkc->mqc", surface_rule(degree).hats(), u[mesh.triangles])
    values = np.empty((len(rule.points), 3))
    values[rule.index.ravel()] = at_points.reshape(-1, 3)
    return values


def rule_normals(mesh: SurfaceMesh, rule: _SurfaceRule, degree: int) -> Array:
    """The weighted normals ``N_s = Σ 2A_e w_q n_e`` of the surface-rule points, ``(S, 3)``, over the
    triangles ``e`` that share point ``s`` (a vertex or edge point carries the weights of every triangle
    around it, each with its own normal)."""
    weights = 2.0 * mesh.triangle_areas[:, None] * surface_rule(degree).weights[None, :]
    normals = np.zeros((len(rule.points), 3))
    np.add.at(normals, rule.index.ravel(), (weights[:, :, None] * mesh.triangle_normals[:, None, :]).reshape(-1, 3))
    return normals


@dataclass(frozen=True, eq=False)
class DoubleLayerOperator:
    """The double layer of one capsule shape at fixed targets, prepared for many densities (the surface
    rule, the weighted normals and the nearest nodes); build it with :func:`double_layer_operator`."""

    source: SurfaceMesh = field(repr=False)
    targets: Array | None = field(repr=False)
    rule: _SurfaceRule = field(repr=False)
    normals: Array = field(repr=False)
    nearest: IntArray | None = field(repr=False)
    exclusion_radius: float
    degree: int
    backend: SimpleNamespace = field(repr=False)

    def __call__(self, density: ArrayLike) -> Array:
        """K[u] at the targets for the nodal density ``u`` ``(N, 3)``."""
        u = np.asarray(density, dtype=float)
        if u.shape != (self.source.n_points, 3):
            raise ParameterError(f"density must have shape ({self.source.n_points}, 3), got {u.shape}")
        values = rule_values(self.source, self.rule, self.degree, u)
        on_surface = self.targets is None
        x = self.source.points if on_surface else self.targets
        subtract = u if self.nearest is None else u[self.nearest]
        K = self.backend.stresslet_sum(x, self.rule.points, values, self.normals, subtract,
                                       self.exclusion_radius) / (8.0 * np.pi)
        if on_surface:
            K -= 0.5 * u
        return K


def double_layer_operator(source: SurfaceMesh, targets: ArrayLike | None = None, *, degree: int = 3,
                          backend: str = "numba") -> DoubleLayerOperator:
    """Prepare ``K[u]`` (:func:`double_layer_apply`) on ``source`` at ``targets`` for any density."""
    rule = _SurfaceRule.on(source, degree)
    x, nearest = None, None
    if targets is not None:
        x = np.atleast_2d(np.asarray(targets, dtype=float))
        if x.ndim != 2 or x.shape[1] != 3:
            raise ParameterError(f"targets must have shape (n, 3), got {x.shape}")
        nearest = cKDTree(source.points).query(x)[1]
    return DoubleLayerOperator(source, x, rule, rule_normals(source, rule, degree), nearest,
                               _EXCLUSION * _geometry(source)[1], degree, _backend(backend))


def double_layer_apply(source: SurfaceMesh, density: ArrayLike, targets: ArrayLike | None = None, *,
                       degree: int = 3, backend: str = "numba") -> Array:
    """``K[u](x) = (1/8π) ∫_C u(y)·T(y − x)·n(y) dS_y`` at the nodes of ``C`` or at points outside it.

    Parameters
    ----------
    source
        The closed capsule surface ``C``, outward-oriented (``N`` nodes).
    density
        ``u`` at the nodes, shape ``(N, 3)`` [velocity].
    targets
        ``None``: the nodes of ``C`` (the principal value, ``−u_i/2`` included); else points ``(n, 3)``
        **outside** ``C`` (e.g. the channel wall; the subtraction uses the identity's 0 there).
    degree
        Degree of the surface rule (:func:`~.quadrature.surface_rule`).
    backend
        ``"numba"`` or ``"numpy"`` (the reference).

    Returns
    -------
    Array
        Shape ``(N, 3)`` or ``(n, 3)`` [velocity].

    Examples
    --------
    A rigid translation on the surface gives −u/2:

    >>> import capsulekit as ck
    >>> sphere = ck.icosphere(2)
    >>> K = double_layer_apply(sphere, np.tile([0.0, 0.0, 1.0], (sphere.n_points, 1)))
    >>> round(float(K[:, 2].mean()), 12)
    -0.5
    """
    return double_layer_operator(source, targets, degree=degree, backend=backend)(density)
