"""The Stokes single-layer operator on flat P1 triangles: dense matrix and matrix-free apply.

For a density ``f`` (traction-like, [force/area]) given by its nodal values on a source mesh and
interpolated linearly on each flat triangle, the single-layer velocity at a target ``x`` is

    (S f)(x) = 1/(8πμ) ∫_S G(x, y)·f(y) dS_y = 1/(8πμ) Σ_e Σ_k [∫_e G(x − y) φ_k(y) dS_y]·f_{t(e,k)},

with ``G`` the Stokeslet (``capsulekit.bem.kernels``; Pozrikidis 1992, *Boundary Integral and
Singularity Methods for Linearized Viscous Flow*, ch. 2, eq. 2.2.8 and §2.3) and ``φ_k`` the hat
functions. The operator carries **no sign**: physics.md §3 writes the disturbance velocity as
``u_d = −S q + S_B φ`` (``q``: membrane load on the capsule ``C``, ``φ``: wall density on ``B``),
and the callers apply those signs.

**Surface rule plus corrections.** Every (target, triangle) pair is first integrated by one
*surface rule* (:func:`~.quadrature.surface_rule`; by default the degree-3 vertex–midpoint–centroid
rule, ``3A/60`` at each vertex, ``8A/60`` at each edge midpoint, ``27A/60`` at the centroid). Its
vertex and edge nodes are shared by the triangles around them, so the whole surface is
``N + E + m ≈ 3m`` point forces (``E`` edges) and the far field is one point sum,
``Σ_s G(x − y_s)·F_s``. Each *special* pair — the target is a vertex of the triangle, or
``η = |x − c_e| / h_e < mid_radius`` (centroid distance over the triangle diameter ``h_e``) — then
adds its accurate moments and subtracts what the surface rule gave it, so that its own rule
replaces the surface rule exactly. That rule, by the distance ``D`` from the target to the
triangle (see :class:`SingleLayerQuadrature`):

- the target is a vertex of the triangle (self-interaction, ``targets=None``): Duffy rule, exact in
  the radial direction and geometric in the angular one (:func:`~.quadrature.duffy_rule`);
- ``D/h_e ≥ near_distance``: the degree-8 Gauss rule;
- ``2^l D/h_e ≥ near_distance`` for ``l = 1`` or 2: the same rule on each of the ``4^l`` similar
  sub-triangles of ``l`` midpoint subdivisions (:func:`~.quadrature.subdivided_rule`);
- closer (the capsule–wall lubrication films): polar rule with sinh transformations about the
  nearest point of the triangle (:func:`~.quadrature.polar_sinh_rule`), one more radial point
  per decade of ``D/h`` below 0.3.

A target within ``1e−10`` of the smallest edge of a source node counts as that node (so
``targets=mesh.points`` and ``targets=None`` give the same operator). Surface-rule points within
``1e−8`` of the smallest edge of a target are left out of the point sum and of the subtracted share
alike (such pairs are always special), so that nothing is divided by a rounding error: a target
on a triangle centroid is as accurate as any other.

Accuracy, measured in the tests against independent references. Per special pair, relative to
its largest moment: ``≤ 1e−5`` at every distance from 0.75 h down to the triangle (semi-analytic
reference; Duffy ``1e−8``). The surface rule's error on a pair beyond ``mid_radius`` is
``O((h/r)³)`` of it for a P1 density. Summed, relative to the largest velocity: ``1e−5`` (162
nodes) to ``3e−6`` (2562) on a sphere for a smooth density, ``1e−5`` in the capsule–wall applies
with a ``0.02 ℓ`` film, and ``1e−4`` for a random density (nodal values with no smoothness at all,
the worst case; the velocity of a squeezed capsule in a channel, membrane load and wall solve
included, moved by ``4e−5`` to ``7e−5`` of its largest value). The P1 discretisation error is
``O(h²)`` (``1e−3`` of the velocity at 2562 nodes) and dominates.
``SingleLayerQuadrature(far_degree=5)`` (the 7-point Radon rule on every triangle, as in the
first version) brings the total to ``1e−7`` (``2e−6`` for a random density) for 1.5–1.9 times
the cost; ``far_degree=2`` (the vertex–centroid rule, ``N + m`` points) is 1.3–1.7 times cheaper
but ``5e−4`` for a random density.

Cost of an apply: one point sum over ``n (N + E + m)`` pairs (compiled, vectorised: 2562 targets
and 15362 sources in about 20 ms on two cores) plus ``O(n)`` special pairs (``docs/benchmarks.md``).
For several densities on the same geometry, :func:`single_layer_operator` prepares the special
pairs once.

Code: the public API is here; the surface rule and the special pairs are in ``capsulekit.bem.pairs``,
the loops in the backends (``capsulekit.bem.backends``: the NumPy reference ``_numpy`` and the
compiled ``_numba``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np
from numpy.typing import ArrayLike

from capsulekit._typing import Array, IntArray
from capsulekit.bem.backends import _backend
from capsulekit.bem.pairs import _Corrections, _geometry, _special_pairs, _SurfaceRule
from capsulekit.errors import ParameterError
from capsulekit.geometry.mesh import SurfaceMesh

__all__ = [
    "SingleLayerOperator",
    "SingleLayerQuadrature",
    "single_layer_apply",
    "single_layer_matrix",
    "single_layer_operator",
]

_EXCLUSION = 1e-8  # surface-rule points this close to a target (same unit) are left out
_POLAR_REFERENCE = 0.3  # D/h from which the polar rule uses near_points; one more per decade below
_ON_TRIANGLE = 3e-3  # the D/h whose polar points a target on the triangle (D = 0) gets
_ANGULAR_LIMITED = 0.1  # D/h from which the polar rule needs only near_angular_points


@dataclass(frozen=True)
class SingleLayerQuadrature:
    """How each (target, triangle) pair is integrated (module docstring: rule plus corrections).

    Parameters
    ----------
    far_degree
        Degree of the surface rule (:func:`~.quadrature.surface_rule`) used for every pair that
        is not special: 3 is the vertex–midpoint–centroid rule (``N + E + m ≈ 3m`` points on the
        surface), 2 the vertex–centroid rule (``N + m``), 5 the 7-point Radon rule of the first
        version (``7m``).
    mid_degree
        Degree of the Gauss rule of the special pairs at ``D/h ≥ near_distance`` (16 points;
        ``1e−5`` relative error per pair at ``D/h = 0.75``, ``1e−6`` at 1, where ``D`` is the
        distance from the target to the triangle and ``h`` its diameter).
    mid_radius
        Pairs with ``η = |x − c_e| / h_e < mid_radius`` (centroid distance over the triangle
        diameter) are special: integrated by their own rule instead of the surface rule.
    near_distance
        Special pairs with ``D/h ≥ near_distance`` use the mid rule.
    subdivisions
        Closer pairs with ``2^l D/h ≥ near_distance`` for some ``l ≤ subdivisions`` use the mid
        rule on the triangle split ``l`` times into four similar ones (:func:`~.quadrature.
        subdivided_rule`: 64 nodes at ``l = 1``, 256 at 2); the polar sinh rule below.
    near_points
        Radial Gauss–Legendre points of the polar rule at ``D/h ≥ 0.3``, one more per decade
        below (at most 12 more; a target on the triangle, ``D = 0``, counts as ``D/h = 3e−3``):
        5 keeps the error per pair ``≤ 1.6e−5`` at every ``D/h``.
    near_angular_points
        Angular points of the polar rule at ``D/h ≥ 0.1``, where the radial direction limits the
        accuracy; below, as many as radial ones. Each of the six sub-triangles gets
        ``n_radial n_angular`` nodes.
    singular_points
        ``(n_radial, n_angular)`` of the Duffy rule; P1 densities are integrated exactly in the
        radial direction from ``n_radial = 1``.

    Examples
    --------
    Accurate to ``1e−7`` of the velocity rather than ``1e−5``, for 1.5–1.9 times the cost:

    >>> accurate = SingleLayerQuadrature(far_degree=5)
    """

    far_degree: int = 3
    mid_degree: int = 8
    mid_radius: float = 2.0
    near_distance: float = 0.75
    subdivisions: int = 2
    near_points: int = 5
    near_angular_points: int = 4
    singular_points: tuple[int, int] = (1, 8)

    def __post_init__(self) -> None:
        if not self.mid_radius >= 0.0:
            raise ParameterError(f"need mid_radius >= 0, got {self.mid_radius}")
        if not self.near_distance >= 0.0:
            raise ParameterError(f"need near_distance >= 0, got {self.near_distance}")
        if self.subdivisions < 0:
            raise ParameterError(f"need subdivisions >= 0, got {self.subdivisions}")
        if self.near_points < 1 or self.near_angular_points < 1:
            raise ParameterError(f"need near_points, near_angular_points >= 1, got {self.near_points}, "
                                 f"{self.near_angular_points}")  # fmt: skip

    def polar_points(self, ratio: ArrayLike) -> tuple[IntArray, IntArray]:
        """Radial and angular polar points for targets at ``D/h = ratio``, each shaped as ratio."""
        ratio = np.asarray(ratio, dtype=float)
        ratio = np.where(ratio > 0.0, ratio, _ON_TRIANGLE)
        extra = np.clip(np.ceil(np.log10(_POLAR_REFERENCE / ratio)), 0, 12).astype(np.int64)
        n_radial = self.near_points + extra
        return n_radial, np.where(ratio >= _ANGULAR_LIMITED, self.near_angular_points, n_radial)


def _prepare(source: SurfaceMesh, targets: ArrayLike | None, viscosity: float, backend: str):
    if not viscosity > 0:
        raise ParameterError(f"viscosity must be positive, got {viscosity!r}")
    x = source.points if targets is None else np.atleast_2d(np.asarray(targets, dtype=float))
    if x.ndim != 2 or x.shape[1] != 3:
        raise ParameterError(f"targets must have shape (n, 3), got {x.shape}")
    return np.array(x, dtype=float, order="C"), _backend(backend)  # a writable copy: one numba type


# --------------------------------------------------------------------------- public API
@dataclass(frozen=True, eq=False)
class SingleLayerOperator:
    """The single layer of one source geometry at fixed targets, prepared for many densities.

    Build it with :func:`single_layer_operator`. Calling it with a nodal density ``(N, 3)`` costs
    one point sum and the special pairs' stored corrections; ``matrix()`` assembles the dense
    matrix. Both give what :func:`single_layer_apply` and :func:`single_layer_matrix` give.
    """

    source: SurfaceMesh = field(repr=False)
    targets: Array = field(repr=False)
    viscosity: float
    rule: _SurfaceRule = field(repr=False)
    corrections: _Corrections = field(repr=False)
    exclusion_radius: float
    backend: SimpleNamespace = field(repr=False)

    @property
    def shape(self) -> tuple[int, int]:
        """``(3n, 3N)``, the shape of :meth:`matrix`."""
        return 3 * len(self.targets), 3 * self.source.n_points

    def __call__(self, density: ArrayLike) -> Array:
        """Velocities ``(n, 3)`` of the nodal density ``(N, 3)`` [force/area]."""
        f = np.asarray(density, dtype=float)
        if f.shape != (self.source.n_points, 3):
            raise ParameterError(f"density must have shape ({self.source.n_points}, 3), got {f.shape}")
        forces = self.rule.forces(f, self.backend)
        u = self.backend.stokeslet_sum(self.targets, self.rule.points, forces, self.exclusion_radius)
        u += self.corrections.apply(f, self.source.triangles, len(self.targets), self.backend)
        return u / (8.0 * np.pi * self.viscosity)

    def matrix(self) -> Array:
        """Dense matrix ``A`` ``(3n, 3N)`` with ``u.ravel() = A @ f.ravel()`` (node-major)."""
        n, N = len(self.targets), self.source.n_points
        A = self.backend.far_matrix(
            self.targets, self.rule.points, self.rule.csr(N), N, self.exclusion_radius
        )
        self.corrections.add_to(A, self.source.triangles)
        A *= 1.0 / (8.0 * np.pi * self.viscosity)
        return A.reshape(3 * n, 3 * N)


def single_layer_operator(
    source: SurfaceMesh,
    targets: ArrayLike | None = None,
    *,
    viscosity: float = 1.0,
    near_field: bool = True,
    quadrature: SingleLayerQuadrature = SingleLayerQuadrature(),
    backend: str = "numba",
) -> SingleLayerOperator:
    """Prepare ``u(x) = 1/(8πμ) ∫_S G(x, y)·f(y) dS_y`` on ``source`` at ``targets`` for any ``f``.

    Finds and integrates the special pairs once (most of the cost of an apply on a fine mesh);
    each call of the result then costs the point sum. Arguments as in :func:`single_layer_matrix`.

    Examples
    --------
    >>> import capsulekit as ck
    >>> S = single_layer_operator(ck.icosphere(2))
    >>> u = S(np.tile([0.0, 0.0, 1.0], (162, 1)))  # a translating sphere: u ≈ 2/3 e_z
    >>> round(float(u[:, 2].mean()), 2)
    0.66
    """
    x, be = _prepare(source, targets, viscosity, backend)
    rule = _SurfaceRule.on(source, quadrature.far_degree)
    exclusion = _EXCLUSION * _geometry(source)[1]
    special = _special_pairs(source, x, targets is None, near_field, quadrature, rule, be, exclusion)
    return SingleLayerOperator(source, x, float(viscosity), rule, special, exclusion, be)


def single_layer_matrix(
    source: SurfaceMesh,
    targets: ArrayLike | None = None,
    *,
    viscosity: float = 1.0,
    near_field: bool = True,
    quadrature: SingleLayerQuadrature = SingleLayerQuadrature(),
    backend: str = "numba",
) -> Array:
    """Dense single-layer matrix ``A`` with ``u.ravel() = A @ f.ravel()``.

    ``u(x_i) = 1/(8πμ) ∫_S G(x_i, y)·f(y) dS_y`` for a P1 density ``f`` with nodal values
    ``(N, 3)`` on ``source``; node-major flat layout ``(x0, y0, z0, x1, ...)`` on both sides (the
    linear-solver boundary). No sign is applied (physics.md §3 puts ``−`` on the capsule term).

    Parameters
    ----------
    source
        Source surface, ``N`` nodes, ``m`` flat triangles.
    targets
        Collocation points ``(n, 3)``; ``None`` means the source nodes (self-interaction: Duffy
        rule on the triangles that contain the node, as for any target on a source node).
    viscosity
        μ [Pa·s] (or 1 in the units of physics.md §1).
    near_field
        Use the special rules for pairs closer than ``quadrature.mid_radius``; ``False`` keeps only
        the surface rule (and the Duffy rule of a target on a node), to show what the near-field
        treatment buys; a target on a source triangle then meets the rule's nodes and the result
        is meaningless.
    quadrature
        Rules and tier radii, see :class:`SingleLayerQuadrature`.
    backend
        ``"numba"`` (parallel, compiled on first use) or ``"numpy"`` (the reference).

    Returns
    -------
    Array
        Shape ``(3n, 3N)`` [length/viscosity: velocity per unit traction].

    Examples
    --------
    Uniform density on a sphere gives the rigid velocity ``2 a f0 / (3μ)`` (0.3 s):

    >>> import capsulekit as ck
    >>> mesh = ck.icosphere(2)
    >>> A = single_layer_matrix(mesh, backend="numpy")
    >>> f = np.tile([0.0, 0.0, 1.0], mesh.n_points)
    >>> round(float((A @ f)[2]), 2)  # 2/3, less the O(h²) error of the inscribed mesh
    0.66
    """
    return single_layer_operator(
        source, targets, viscosity=viscosity, near_field=near_field, quadrature=quadrature, backend=backend
    ).matrix()


def single_layer_apply(
    source: SurfaceMesh,
    density: ArrayLike,
    targets: ArrayLike | None = None,
    *,
    viscosity: float = 1.0,
    near_field: bool = True,
    quadrature: SingleLayerQuadrature = SingleLayerQuadrature(),
    backend: str = "numba",
) -> Array:
    """Matrix-free single-layer velocity ``u(x) = 1/(8πμ) ∫_S G(x, y)·f(y) dS_y``.

    Same quadrature as :func:`single_layer_matrix` (the same result to rounding), with memory
    ``O(n + N)`` plus the special pairs: one point sum over the surface rule's ``N + m`` nodes
    and the special pairs' corrections.

    Parameters
    ----------
    source
        Source surface with ``N`` nodes.
    density
        Nodal density ``f``, shape ``(N, 3)`` [force/area].
    targets
        ``(n, 3)``, or ``None`` for the source nodes.
    viscosity, near_field, quadrature, backend
        As in :func:`single_layer_matrix`.

    Returns
    -------
    Array
        Velocities, shape ``(n, 3)``.
    """
    f = np.asarray(density, dtype=float)
    if f.shape != (source.n_points, 3):
        raise ParameterError(f"density must have shape ({source.n_points}, 3), got {f.shape}")
    return single_layer_operator(
        source, targets, viscosity=viscosity, near_field=near_field, quadrature=quadrature, backend=backend
    )(f)
