"""The surface rule shared by all pairs, and the selection and correction of the special pairs.

The bookkeeping of the single-layer operator (``capsulekit.bem.operators``, whose docstring states
the method): ``_SurfaceRule`` lays one triangle rule out on the mesh, its vertex and edge nodes
shared by the triangles around them (``_rule_layout``: which nodes are shared, cached by
connectivity), so that every (target, triangle) pair is first one term of a point sum;
``_special_pairs`` finds the pairs that need their own rule (the target is a vertex of the
triangle, or ``|x − c_e| < mid_radius h_e``), picks that rule by the distance to the triangle and
stores its accurate moments minus the surface rule's (``_Corrections``). The loops over points and
pairs are the backend's (``capsulekit.bem.backends``), passed in as ``be``.
"""

from __future__ import annotations

import hashlib
from collections.abc import Hashable
from dataclasses import dataclass
from functools import cache
from types import SimpleNamespace
from typing import Protocol

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike
from scipy.spatial import cKDTree

from capsulekit._typing import Array, IntArray
from capsulekit.bem.quadrature import duffy_rule, subdivided_rule, surface_rule
from capsulekit.geometry.mesh import SurfaceMesh

_NODE_TOLERANCE = 1e-10  # a target this close to a node (over the smallest edge) is that node


class _Quadrature(Hashable, Protocol):
    """What the pair selection reads of a :class:`~capsulekit.bem.operators.SingleLayerQuadrature`.

    The class is defined with the public API, which imports this module; naming here only what
    is read of it (hashable: ``_pair_rules`` caches on it) keeps the imports one-way.
    """

    @property
    def mid_degree(self) -> int: ...
    @property
    def mid_radius(self) -> float: ...
    @property
    def near_distance(self) -> float: ...
    @property
    def subdivisions(self) -> int: ...
    @property
    def singular_points(self) -> tuple[int, int]: ...
    def polar_points(self, ratio: ArrayLike) -> tuple[IntArray, IntArray]: ...


# ------------------------------------------------------------------------ surface rule
@dataclass(frozen=True, eq=False)
class _Layout:
    """Which surface-rule nodes the triangles share: depends on the connectivity only."""

    index: IntArray  # (m, Q): the point of node q of element e
    vertex: IntArray  # rule nodes on a vertex (the mesh nodes, points 0 … N − 1)
    edge: IntArray  # rule nodes on an edge (shared by the two triangles on it)
    inner: IntArray  # interior rule nodes (one point per triangle)
    first: IntArray  # for each shared edge point, the flat (e, edge node) that defines it


_LAYOUTS: dict[tuple[bytes, int, int], _Layout] = {}  # a cache: a time step reuses its mesh's


def _rule_layout(triangles: IntArray, n_points: int, degree: int) -> _Layout:
    key = (hashlib.blake2b(np.ascontiguousarray(triangles).data, digest_size=16).digest(), n_points, degree)
    if key not in _LAYOUTS:
        if len(_LAYOUTS) >= 8:
            _LAYOUTS.pop(next(iter(_LAYOUTS)))
        _LAYOUTS[key] = _make_layout(triangles, n_points, surface_rule(degree).hats())
    return _LAYOUTS[key]


def _make_layout(tri: IntArray, N: int, lam: Array) -> _Layout:
    m = len(tri)
    support = (lam > 0.0).sum(axis=1)  # 1: a vertex, 2: on an edge, 3: interior
    vertex, edge, inner = (np.flatnonzero(support == k) for k in (1, 2, 3))
    index = np.empty((m, len(lam)), dtype=np.int64)
    offset, first = 0, np.zeros(0, dtype=np.int64)
    if len(vertex):
        index[:, vertex] = tri[:, np.argmax(lam[vertex], axis=1)]
        offset = N
    if len(edge):  # key: the edge's nodes (low, high) and the coordinate on the low one
        ka, kb = np.sort(np.argsort(-lam[edge], axis=1)[:, :2], axis=1).T  # its two local vertices
        a, b = tri[:, ka], tri[:, kb]  # (m, Qe)
        lam_a = np.broadcast_to(lam[edge, ka], a.shape)
        lam_low = np.where(a < b, lam_a, 1.0 - lam_a)
        levels, level = np.unique(np.round(lam_low, 12), return_inverse=True)
        key = (np.minimum(a, b) * N + np.maximum(a, b)) * len(levels) + level.reshape(a.shape)
        _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
        index[:, edge] = offset + inverse.reshape(a.shape)
        offset += len(first)
    index[:, inner] = offset + np.arange(m * len(inner)).reshape(m, len(inner))
    for a in (index, vertex, edge, inner, first):
        a.setflags(write=False)
    return _Layout(index, vertex, edge, inner, first)


@dataclass(frozen=True, eq=False)
class _SurfaceRule:
    """A triangle rule laid out on a mesh, its vertex and edge nodes shared between triangles.

    ``points`` ``(S, 3)``: the distinct nodes (mesh nodes first when the rule has vertex nodes,
    then edge nodes, then interior ones); ``index`` ``(m, Q)``: the point of node ``q`` of
    element ``e``; ``weights`` ``(m, Q, 3)``: ``2A_e w_q φ_k(ξ_q)``. A shared node has one
    entry in ``points``, so every triangle sees it at the same (bitwise) place.
    """

    points: Array
    index: IntArray
    weights: Array
    triangles: IntArray

    @classmethod
    def on(cls, mesh: SurfaceMesh, degree: int) -> _SurfaceRule:
        rule = surface_rule(degree)
        lam = rule.hats()  # (Q, 3): barycentric coordinates of the nodes
        layout = _rule_layout(mesh.triangles, mesh.n_points, degree)
        x = mesh.points[mesh.triangles]  # (m, 3, 3)
        blocks = [mesh.points] if len(layout.vertex) else []
        if len(layout.edge):
            blocks.append(np.einsum("qk,mki->mqi", lam[layout.edge], x).reshape(-1, 3)[layout.first])
        blocks.append(np.einsum("qk,mki->mqi", lam[layout.inner], x).reshape(-1, 3))
        weights = 2.0 * mesh.triangle_areas[:, None, None] * rule.weights[None, :, None] * lam[None]
        return cls(np.ascontiguousarray(np.vstack(blocks)), layout.index, weights, mesh.triangles)

    def forces(self, density: Array, be: SimpleNamespace) -> Array:
        """Point forces ``F_s = Σ W_eqk f_t(e,k)`` over the (e, q) of point s, shape ``(S, 3)``."""
        return be.point_forces(self.index, self.weights, self.triangles, density, len(self.points))

    def csr(self, n_nodes: int) -> tuple[IntArray, IntArray, Array]:
        """The map ``B`` (S, N) from nodal densities to point forces, as CSR arrays."""
        rows = np.repeat(self.index.ravel(), 3)
        cols = np.repeat(self.triangles[:, None, :], self.index.shape[1], axis=1).ravel()
        B = sp.csr_array((self.weights.ravel(), (rows, cols)), shape=(len(self.points), n_nodes))
        B.sum_duplicates()
        return B.indptr.astype(np.int64), B.indices.astype(np.int64), B.data


# ----------------------------------------------------------------------- pair selection
@dataclass(frozen=True, eq=False)
class _Corrections:
    """Special pairs (target ``rows``, element ``elements``) and their corrections ``C[p, k]``
    (accurate moment minus the surface rule's, for the element's own vertex order)."""

    rows: IntArray  # (P,)
    elements: IntArray  # (P,)
    moments: Array  # (P, 3, 3, 3): pair, local node, component, component

    def apply(self, density: Array, triangles: IntArray, n_targets: int, be: SimpleNamespace) -> Array:
        return be.apply_corrections(self.rows, triangles[self.elements], self.moments, density, n_targets)

    def add_to(self, A: Array, triangles: IntArray) -> None:
        """Add the corrections to the dense ``(n, 3, N, 3)`` matrix ``A`` in place."""
        nodes, by_node = triangles[self.elements], A.transpose(0, 2, 1, 3)  # a (n, N, 3, 3) view
        for k in range(3):
            np.add.at(by_node, (self.rows, nodes[:, k]), self.moments[:, k])


def _geometry(mesh: SurfaceMesh) -> tuple[Array, float]:
    """Triangle diameters ``(m,)`` and the smallest edge length."""
    v = mesh.points[mesh.triangles]
    edges = np.linalg.norm(v - np.roll(v, 1, axis=1), axis=2)
    return edges.max(axis=1), float(edges.min())


@cache
def _pair_rules(quad: _Quadrature) -> dict:
    """The Duffy rule with its singular vertex at vertex 0, 1 and 2 in turn, and the mid rule at
    each subdivision level."""
    duffy = duffy_rule(*quad.singular_points)
    lam = duffy.hats()  # barycentric coordinates, the singular vertex first
    rotated = np.stack([np.roll(lam, k, axis=1)[:, 1:] for k in range(3)])  # (3, Q, 2)
    gauss = [subdivided_rule(quad.mid_degree, level) for level in range(quad.subdivisions + 1)]
    return {"duffy": (rotated, duffy.weights), "gauss": [(r.points, r.weights) for r in gauss]}


def _special_pairs(
    mesh: SurfaceMesh, x: Array, self_targets: bool, near_field: bool, quad: _Quadrature,
    rule: _SurfaceRule, be: SimpleNamespace, exclusion_radius: float,
) -> _Corrections:  # fmt: skip
    h, h_min = _geometry(mesh)
    if self_targets:
        node = np.arange(mesh.n_points)
    else:
        dist, j = cKDTree(mesh.points).query(x, distance_upper_bound=_NODE_TOLERANCE * h_min)
        node = np.where(np.isfinite(dist), j, -1)
    mid_radius = quad.mid_radius if near_field else 0.0
    centroids = mesh.triangle_centroids
    rows, elements = be.ball_pairs(x, centroids, max(mid_radius, 1.0) * h)  # incident pairs: η ≤ 2/3
    kind, ratio = be.classify(
        x, mesh.points, mesh.triangles, rows, elements, node, h, centroids, mid_radius, quad.near_distance,
        quad.subdivisions,
    )  # fmt: skip
    keep = kind >= 0
    rows, elements, kind, ratio = rows[keep], elements[keep], kind[keep], ratio[keep]
    moments = be.corrections(
        x, mesh.points, mesh.triangles, rows, elements, kind, quad.polar_points(ratio),
        _pair_rules(quad), (rule.points, rule.index, rule.weights),
        exclusion_radius,
    )  # fmt: skip
    return _Corrections(rows, elements, moments)
