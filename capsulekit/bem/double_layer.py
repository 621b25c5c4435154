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

A rigid motion ``u = U + Ω × x`` then gives ``−u/2`` on ``C`` and 0 outside exactly for the constant
part and to the quadrature error for the rotation: this is what keeps the steady shape of a capsule
in a channel, a rigid translation, independent of λ (paper §III D). The remaining integrand is bounded
(``|u(y) − u_i| = O(r)`` against ``T = O(1/r²)``, and on the flat triangles around ``x_i`` the product
``r·n`` vanishes), so each integral is one point sum over the surface rule of the single layer
(:func:`~.quadrature.surface_rule`, degree 3: vertices, edge midpoints, centroids), the point on the
target left out. Its error is measured in the tests (``K[n] = n/2`` on a sphere: ``O(h²)``, the
Hadamard–Rybczynski drop at λ = 0.2 and 5) and is of the order of the P1 discretisation error.
Near-singular targets (a wall in a lubrication film) get no special rule: the subtraction at the
nearest node is what keeps them bounded.

Cost: one compiled point sum of ``n`` targets over the ``N + E + m ≈ 3m`` surface points, about that
of a single-layer far field.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial import cKDTree

from capsulekit._typing import Array
from capsulekit.bem.backends import _backend
from capsulekit.bem.operators import _EXCLUSION
from capsulekit.bem.pairs import _geometry, _SurfaceRule
from capsulekit.bem.quadrature import surface_rule
from capsulekit.errors import ParameterError
from capsulekit.geometry.mesh import SurfaceMesh

__all__ = ["double_layer_apply", "rule_densities"]


def rule_densities(mesh: SurfaceMesh, rule: _SurfaceRule, degree: int, u: Array) -> tuple[Array, Array]:
    """The P1 density ``u`` (N, 3) at the surface-rule points and their weighted normals, ``(S, 3)`` each.

    ``N_s = Σ 2A_e w_q n_e`` over the triangles ``e`` that share point ``s`` (a vertex or edge point
    carries the weights of every triangle around it, each with its own normal)."""
    hats = surface_rule(degree).hats()  # (Q, 3)
    at_points = np.einsum("qk,mkc->mqc", hats, u[mesh.triangles])  # the same value from every triangle
    values = np.empty((len(rule.points), 3))
    values[rule.index.ravel()] = at_points.reshape(-1, 3)
    weights = 2.0 * mesh.triangle_areas[:, None] * surface_rule(degree).weights[None, :]
    normals = np.zeros((len(rule.points), 3))
    np.add.at(normals, rule.index.ravel(), (weights[:, :, None] * mesh.triangle_normals[:, None, :]).reshape(-1, 3))
    return values, normals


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
    u = np.asarray(density, dtype=float)
    if u.shape != (source.n_points, 3):
        raise ParameterError(f"density must have shape ({source.n_points}, 3), got {u.shape}")
    be = _backend(backend)
    rule = _SurfaceRule.on(source, degree)
    values, normals = rule_densities(source, rule, degree, u)
    exclusion = _EXCLUSION * _geometry(source)[1]
    if targets is None:
        x, subtract = source.points, u
    else:
        x = np.atleast_2d(np.asarray(targets, dtype=float))
        if x.ndim != 2 or x.shape[1] != 3:
            raise ParameterError(f"targets must have shape (n, 3), got {x.shape}")
        subtract = u[cKDTree(source.points).query(x)[1]]
    K = be.stresslet_sum(x, rule.points, values, normals, subtract, exclusion) / (8.0 * np.pi)
    if targets is None:
        K -= 0.5 * u
    return K
