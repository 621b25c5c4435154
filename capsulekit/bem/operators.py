"""The Stokes single-layer operator on flat P1 triangles: dense matrix and matrix-free apply.

For a density ``f`` (traction-like, [force/area]) given by its nodal values on a source mesh and
interpolated linearly on each flat triangle, the single-layer velocity at a target ``x`` is

    (S f)(x) = 1/(8πμ) ∫_S G(x, y)·f(y) dS_y = 1/(8πμ) Σ_e Σ_k [∫_e G(x − y) φ_k(y) dS_y]·f_{t(e,k)},

with ``G`` the Stokeslet (``capsulekit.bem.kernels``; Pozrikidis 1992, *Boundary Integral and
Singularity Methods for Linearized Viscous Flow*, ch. 2, eq. 2.2.8 and §2.3) and ``φ_k`` the hat
functions. The operator carries **no sign**: physics.md §3 writes the disturbance velocity as
``u_d = −S q + S_B φ`` (``q``: membrane load on the capsule ``C``, ``φ``: wall density on ``B``),
and the callers apply those signs.

Quadrature, chosen per (target, triangle) pair from ``η = |x − c_e| / h_e`` (centroid distance
over the triangle diameter), see :class:`SingleLayerQuadrature`:

- the target is a vertex of the triangle (self-interaction, ``targets=None``): Duffy rule, exact in
  the radial direction and geometric in the angular one (:func:`~.quadrature.duffy_rule`);
- ``η < near_radius``: polar rule with sinh transformations about the nearest point of the
  triangle (:func:`~.quadrature.polar_sinh_rule`): the capsule–wall lubrication films;
- ``near_radius ≤ η < mid_radius``: the degree-8 Gauss rule; otherwise the degree-5 rule.

The special pairs are found with k-d trees (a target within 1e−10 h_min of a source node counts as
that node, so ``targets=mesh.points`` and ``targets=None`` give the same operator), integrated by
their rule, and left out of the regular loops (vectorised over elements, loop over quadrature
points and local nodes): a target never meets a regular node of its own triangle. Accuracy per
pair, relative to its largest moment: about ``1e−6`` at the tier boundaries, below ``3e−6`` for
targets at any distance ``D/h ≥ 1e−10`` from a triangle (the polar rule gains one point per
direction per decade of ``D/h`` below 1e−3), ``1e−8`` for the Duffy rule. On a sphere the
operator's quadrature error is ``1e−8`` to ``1e−7`` while the P1 discretisation error is ``O(h²)``
(``1e−3`` of the velocity at 2562 nodes): the latter dominates.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from types import SimpleNamespace

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from capsulekit.bem import kernels
from capsulekit.bem.quadrature import distance_to_triangle, duffy_rule, polar_sinh_rule, triangle_rule
from capsulekit.errors import ParameterError
from capsulekit.geometry.mesh import SurfaceMesh

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

__all__ = ["SingleLayerQuadrature", "single_layer_apply", "single_layer_matrix"]

_BLOCK = 2**21  # entries per temporary block in the NumPy loops (16 MB of float64)


@dataclass(frozen=True)
class SingleLayerQuadrature:
    """How each (target, triangle) pair is integrated, by ``η = |x − c_e| / h_e``.

    Parameters
    ----------
    far_degree
        Degree of the symmetric Gauss rule for ``η ≥ mid_radius`` (7 points; ``2e−6`` relative
        error per pair at ``η = 3``).
    mid_degree
        Degree of the rule for ``near_radius ≤ η < mid_radius`` (16 points; ``6e−7`` at ``η = 1.5``).
    mid_radius, near_radius
        Tier boundaries in units of the triangle diameter ``h_e``.
    near_points
        Gauss–Legendre points per direction of the polar sinh rule (``η < near_radius``):
        ``6 near_points²`` nodes per pair.
    singular_points
        ``(n_radial, n_angular)`` of the Duffy rule; P1 densities are integrated exactly in the
        radial direction from ``n_radial = 1``.
    """

    far_degree: int = 5
    mid_degree: int = 8
    mid_radius: float = 3.0
    near_radius: float = 1.5
    near_points: int = 8
    singular_points: tuple[int, int] = (2, 8)

    def __post_init__(self) -> None:
        if not 0.0 <= self.near_radius <= self.mid_radius:
            raise ParameterError(
                f"need 0 <= near_radius <= mid_radius, got {self.near_radius}, {self.mid_radius}"
            )


# --------------------------------------------------------------- NumPy reference loops
def _excluded_mask(ptr: IntArray, idx: IntArray, lo: int, hi: int, m: int) -> NDArray[np.bool_]:
    """Dense ``(hi − lo, m)`` mask of the (target, element) pairs listed in the CSR ``ptr, idx``."""
    mask = np.zeros((hi - lo, m), dtype=bool)
    counts = np.diff(ptr[lo : hi + 1])
    mask[np.repeat(np.arange(hi - lo), counts), idx[ptr[lo] : ptr[hi]]] = True
    return mask


def _numpy_far_matrix(
    targets: Array,
    quad_points: Array,
    quad_weights: Array,
    triangles: IntArray,
    n_nodes: int,
    excluded: tuple[IntArray, IntArray],
) -> Array:
    """Σ_e Σ_q G(x_i − y_eq) W_eqk into column node t(e, k), shape ``(n, 3, N, 3)``, no prefactor.

    ``W = 2A w_q φ_k`` ``(m, q, 3)``; the pairs in ``excluded`` (CSR: per target, sorted element
    indices) are left out.
    """
    n, (m, nq) = len(targets), quad_points.shape[:2]
    ptr, idx = excluded
    out = np.zeros((n, 3, 3, n_nodes))
    rows = np.repeat(np.arange(m), 3)
    block = max(1, _BLOCK // (9 * m))
    for lo in range(0, n, block):
        hi = min(n, lo + block)
        keep = ~_excluded_mask(ptr, idx, lo, hi, m)
        for q in range(nq):  # the local-node scatter of this quadrature point: a sparse (m, N) matrix
            scatter = sp.csr_array(
                (quad_weights[:, q].ravel(), (rows, triangles.ravel())), shape=(m, n_nodes)
            )
            G = kernels.stokeslet(targets[lo:hi], quad_points[:, q]) * keep[..., None, None]  # (b, m, 3, 3)
            Gt = G.transpose(0, 2, 3, 1).reshape(-1, m)
            out[lo:hi] += (scatter.T @ Gt.T).T.reshape(-1, 3, 3, n_nodes)
    return out.transpose(0, 1, 3, 2)


def _numpy_far_apply(
    targets: Array, quad_points: Array, quad_forces: Array, excluded: tuple[IntArray, IntArray]
) -> Array:
    """``Σ_e Σ_q G(x_i − y_eq)·F_eq`` over the pairs not in ``excluded``, shape ``(n, 3)``."""
    n, (m, nq) = len(targets), quad_points.shape[:2]
    ptr, idx = excluded
    out = np.zeros((n, 3))
    block = max(1, _BLOCK // (9 * m))
    for lo in range(0, n, block):
        hi = min(n, lo + block)
        keep = ~_excluded_mask(ptr, idx, lo, hi, m)
        for q in range(nq):
            G = kernels.stokeslet(targets[lo:hi], quad_points[:, q])
            out[lo:hi] += np.einsum("bm,bmij,mj->bi", keep, G, quad_forces[:, q])
    return out


def _numpy_pair_moments(targets: Array, vertices: Array, rule_points: Array, rule_weights: Array) -> Array:
    """``M[p, k] = ∫_{T_p} G(x_p − y) φ_k(y) dS_y`` by the given rule(s), shape ``(P, 3, 3, 3)``."""
    P, Q = len(targets), rule_points.shape[1]
    e1, e2 = vertices[:, 1] - vertices[:, 0], vertices[:, 2] - vertices[:, 0]
    two_area = np.linalg.norm(np.cross(e1, e2), axis=1)
    out = np.empty((P, 3, 3, 3))
    block = max(1, _BLOCK // (9 * Q))
    for lo in range(0, P, block):
        sl = slice(lo, lo + block)
        rp = rule_points if len(rule_points) == 1 else rule_points[sl]
        rw = rule_weights if len(rule_weights) == 1 else rule_weights[sl]
        xi, eta = rp[..., 0], rp[..., 1]
        y = vertices[sl, None, 0] + xi[..., None] * e1[sl, None] + eta[..., None] * e2[sl, None]
        G = kernels.stokeslet_r(targets[sl, None, :] - y)  # (b, Q, 3, 3)
        hats = np.stack(np.broadcast_arrays(1.0 - xi - eta, xi, eta), axis=-1)  # (b or 1, Q, 3)
        w = two_area[sl, None] * rw
        out[sl] = np.einsum("pq,pqk,pqab->pkab", w, np.broadcast_to(hats, w.shape + (3,)), G)
    return out


def _numpy_polar_moments(targets: Array, vertices: Array, *, n_radial: int = 8, n_angular: int = 8) -> Array:
    """Pair moments by :func:`~.quadrature.polar_sinh_rule`, shape ``(P, 3, 3, 3)``."""
    out = np.empty((len(targets), 3, 3, 3))
    block = max(1, _BLOCK // (54 * n_radial * n_angular))
    for lo in range(0, len(targets), block):
        sl = slice(lo, lo + block)
        pts, w = polar_sinh_rule(targets[sl], vertices[sl], n_radial=n_radial, n_angular=n_angular)
        out[sl] = _numpy_pair_moments(targets[sl], vertices[sl], pts, w)
    return out


def _numpy_backend() -> SimpleNamespace:
    return SimpleNamespace(
        far_apply=_numpy_far_apply,
        far_matrix=_numpy_far_matrix,
        pair_moments=_numpy_pair_moments,
        polar_moments=_numpy_polar_moments,
    )


def _numba_backend() -> SimpleNamespace:
    from capsulekit.bem import _numba

    return SimpleNamespace(
        far_apply=_numba.far_apply,
        far_matrix=_numba.far_matrix,
        pair_moments=_numba.pair_moments,
        polar_moments=_numba.polar_moments,
    )


_BACKENDS: dict[str, Callable[[], SimpleNamespace]] = {"numpy": _numpy_backend, "numba": _numba_backend}


def _backend(name: str) -> SimpleNamespace:
    try:
        return _BACKENDS[name]()
    except KeyError:
        raise ParameterError(f"unknown backend {name!r}; available: {sorted(_BACKENDS)}") from None


# ----------------------------------------------------------------------- pair selection
def _element_rule(mesh: SurfaceMesh, degree: int) -> tuple[Array, Array]:
    """Regular-rule nodes ``(m, q, 3)`` and weights ``2A w_q φ_k`` ``(m, q, 3)`` of every element."""
    rule = triangle_rule(degree)
    x = mesh.points[mesh.triangles]  # (m, 3, 3)
    hats = rule.hats()  # (q, 3)
    y = np.einsum("qk,mki->mqi", hats, x)
    w = 2.0 * mesh.triangle_areas[:, None, None] * rule.weights[None, :, None] * hats[None]
    return y, w


def _extra_points(x: Array, vertices: Array, h: Array) -> IntArray:
    """One more polar point per direction for each decade of D/h below 1e−3 (0 on the triangle).

    The sinh maps lose accuracy like log(h/D); this keeps the polar rule's error per pair below
    ``3e−6`` (``near_points = 8``) for every ``D/h`` down to 1e−10 (measured in the tests).
    """
    D, _ = distance_to_triangle(x, vertices)
    ratio = np.where(D > 0.0, D / h, 1.0)
    return np.clip(np.ceil(np.log10(1e-3 / ratio)), 0, 12).astype(np.int64)


def _incident(mesh: SurfaceMesh, x: Array, self_targets: bool) -> tuple[IntArray, IntArray]:
    """(target, 3e + k) for every target that is node ``t(e, k)`` of the source mesh.

    A target within ``1e−10`` of the smallest edge from a node counts as that node, so that
    ``targets=mesh.points`` gives the same operator as ``targets=None``.
    """
    flat = mesh.triangles.ravel()
    if self_targets:
        node = np.arange(mesh.n_points)
    else:
        dist, j = cKDTree(mesh.points).query(x, distance_upper_bound=1e-10 * mesh.edge_lengths.min())
        node = np.where(np.isfinite(dist), j, -1)
    order = np.argsort(flat, kind="stable")
    ptr = np.concatenate([[0], np.cumsum(np.bincount(flat, minlength=mesh.n_points))])
    ti = np.flatnonzero(node >= 0)
    start, count = ptr[node[ti]], np.diff(ptr)[node[ti]]
    offset = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
    return np.repeat(ti, count), order[np.repeat(start, count) + offset]


@dataclass(frozen=True)
class _SpecialPairs:
    """Pairs integrated by a special rule: target ``rows``, element ``elements``, hat nodes ``cols``
    (in the order of the rule's vertices) and their moments ``∫_e G(x − y) φ_k dS``."""

    rows: IntArray  # (P,)
    elements: IntArray  # (P,)
    cols: IntArray  # (P, 3)
    moments: Array  # (P, 3, 3, 3): pair, local node, component, component

    def excluded(self, n_targets: int) -> tuple[IntArray, IntArray]:
        """The pairs as CSR ``(ptr (n + 1,), elements sorted per target)`` for the regular loops."""
        order = np.lexsort((self.elements, self.rows))
        ptr = np.zeros(n_targets + 1, dtype=np.int64)
        np.cumsum(np.bincount(self.rows, minlength=n_targets), out=ptr[1:])
        return ptr, np.ascontiguousarray(self.elements[order])

    def sparse(self, n_targets: int, n_nodes: int) -> sp.csr_array:
        """The moments as a ``(3n, 3N)`` sparse matrix (duplicates summed), flat node-major."""
        ab = np.arange(3)
        r = 3 * self.rows[:, None, None, None] + ab[None, None, :, None]
        c = 3 * self.cols[:, :, None, None] + ab[None, None, None, :]
        r, c = np.broadcast_arrays(r, c)
        shape = (3 * n_targets, 3 * n_nodes)
        return sp.csr_array((self.moments.ravel(), (r.ravel(), c.ravel())), shape=shape)


def _special_pairs(
    mesh: SurfaceMesh, x: Array, self_targets: bool, near_field: bool, quad: SingleLayerQuadrature, be
) -> _SpecialPairs:
    tri, m = mesh.triangles, mesh.n_triangles
    rows, elements, cols, moments = [], [], [], []

    def add(ti: IntArray, local: IntArray, rule: Callable[[Array, Array], Array]) -> None:
        if len(ti) == 0:
            return
        nodes = tri.ravel()[local]  # (P, 3): the pair's triangle, in the order the rule wants
        rows.append(ti)
        elements.append(local[:, 0] // 3)
        cols.append(nodes)
        moments.append(rule(x[ti], mesh.points[nodes]))

    # targets on a source node: Duffy rule on the triangles around it, vertices rotated so that
    # the node comes first
    ti, slot = _incident(mesh, x, self_targets)
    e = slot // 3
    incident = ti * m + e
    duffy = duffy_rule(*quad.singular_points)
    local = 3 * e[:, None] + (slot[:, None] % 3 + np.arange(3)) % 3
    add(ti, local, partial(be.pair_moments, rule_points=duffy.points[None], rule_weights=duffy.weights[None]))

    if near_field and quad.mid_radius > 0.0:
        vert = mesh.points[tri]
        h = np.max(np.linalg.norm(vert - np.roll(vert, 1, axis=1), axis=2), axis=1)  # diameters
        c = mesh.triangle_centroids
        hits = cKDTree(c).query_ball_point(x, r=quad.mid_radius * h.max())
        ti = np.repeat(np.arange(len(x)), [len(hh) for hh in hits])
        te = np.concatenate([np.asarray(hh, dtype=np.int64) for hh in hits]) if len(ti) else ti
        eta = np.linalg.norm(x[ti] - c[te], axis=1) / h[te]
        keep = (eta < quad.mid_radius) & ~np.isin(ti * m + te, incident)
        ti, te, eta = ti[keep], te[keep], eta[keep]
        local = 3 * te[:, None] + np.arange(3)
        mid = eta >= quad.near_radius
        rule = triangle_rule(quad.mid_degree)
        add(
            ti[mid],
            local[mid],
            partial(be.pair_moments, rule_points=rule.points[None], rule_weights=rule.weights[None]),
        )
        ti, te, local = ti[~mid], te[~mid], local[~mid]
        n_points = quad.near_points + _extra_points(x[ti], mesh.points[tri[te]], h[te])
        for n in np.unique(n_points):
            sel = n_points == n
            add(ti[sel], local[sel], partial(be.polar_moments, n_radial=int(n), n_angular=int(n)))

    if not rows:
        empty = np.zeros(0, np.int64)
        return _SpecialPairs(empty, empty, np.zeros((0, 3), np.int64), np.zeros((0, 3, 3, 3)))
    return _SpecialPairs(
        np.concatenate(rows), np.concatenate(elements), np.concatenate(cols), np.concatenate(moments)
    )


def _prepare(source: SurfaceMesh, targets: ArrayLike | None, viscosity: float, backend: str):
    if not viscosity > 0:
        raise ParameterError(f"viscosity must be positive, got {viscosity!r}")
    x = source.points if targets is None else np.atleast_2d(np.asarray(targets, dtype=float))
    if x.ndim != 2 or x.shape[1] != 3:
        raise ParameterError(f"targets must have shape (n, 3), got {x.shape}")
    return np.ascontiguousarray(x), _backend(backend)


# --------------------------------------------------------------------------- public API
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
        Use the refined rules for pairs closer than ``quadrature.mid_radius``; ``False`` keeps only
        the regular rule (and the Duffy rule of a self-interaction), to show what the near-field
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
    x, be = _prepare(source, targets, viscosity, backend)
    special = _special_pairs(source, x, targets is None, near_field, quadrature, be)
    yq, wq = _element_rule(source, quadrature.far_degree)
    A = be.far_matrix(x, yq, wq, source.triangles, source.n_points, special.excluded(len(x)))
    A = A.reshape(3 * len(x), 3 * source.n_points)
    S = special.sparse(len(x), source.n_points).tocoo()
    A[S.row, S.col] += S.data  # csr_array summed the duplicates: (row, col) are unique
    A *= 1.0 / (8.0 * np.pi * viscosity)
    return A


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
    ``O(n + N)`` plus the special pairs: the regular rule is summed over every (target, element)
    pair that is not special, as a point-force sum over the elements' quadrature nodes, and the
    special pairs add their moments.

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
    x, be = _prepare(source, targets, viscosity, backend)
    special = _special_pairs(source, x, targets is None, near_field, quadrature, be)
    yq, wq = _element_rule(source, quadrature.far_degree)
    forces = np.einsum("eqk,eki->eqi", wq, f[source.triangles])  # (m, q, 3): weight times density
    u = be.far_apply(x, yq, forces, special.excluded(len(x)))
    np.add.at(u, special.rows, np.einsum("pkab,pkb->pa", special.moments, f[special.cols]))
    return u / (8.0 * np.pi * viscosity)
