"""NumPy reference backend of the single-layer assembly loops.

The loops that ``capsulekit.bem.operators`` runs, in plain NumPy and SciPy, vectorised over
targets or pairs (in blocks of ``_BLOCK`` entries where the temporaries would be large):
``_numpy_point_forces``, ``_numpy_far_matrix``, ``_numpy_pair_moments``, ``_numpy_polar_moments``,
``_numpy_ball_pairs``, ``_numpy_classify``, ``_numpy_corrections`` (with ``_numpy_rule_moments``,
the surface rule's share of a pair) and ``_numpy_apply_corrections``. Each is the reference of the
function of ``capsulekit.bem._numba`` named without the prefix and has its signature (the kernels'
reference is ``capsulekit.bem.kernels``); ``capsulekit.bem.backends`` bundles either set for the
operators, and the tests compare the two. Conventions as in ``kernels``: ``G = 0`` for coincident
points (within the exclusion radius), no ``1/8πμ`` factor.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from capsulekit._typing import Array, IntArray
from capsulekit.bem import kernels
from capsulekit.bem.quadrature import distance_to_triangle, polar_sinh_rule

_BLOCK = 2**21  # entries per temporary block in the NumPy loops (16 MB of float64)
_POLAR, _GAUSS = 3, 4  # pair kinds (0, 1, 2: Duffy with the target at that vertex), as in _numba


def _numpy_far_matrix(
    targets: Array, points: Array, weights: tuple[IntArray, IntArray, Array], n_nodes: int,
    exclusion_radius: float,
) -> Array:  # fmt: skip
    """``Σ_s G(x_i − y_s) B_sj`` into column node ``j``, shape ``(n, 3, N, 3)``, no prefactor.

    ``B`` ``(S, N)``: the surface rule's map from nodal densities to point forces, CSR
    ``(ptr, indices, data)``; points within ``exclusion_radius`` of a target are left out.
    """
    S, n = len(points), len(targets)
    B = sp.csr_array((weights[2], weights[1], weights[0]), shape=(S, n_nodes))
    out = np.empty((n, 3, 3, n_nodes))
    block = max(1, _BLOCK // (9 * S))
    for lo in range(0, n, block):
        G = kernels.stokeslet(targets[lo : lo + block], points, exclusion_radius)  # (b, S, 3, 3)
        Gt = G.transpose(0, 2, 3, 1).reshape(-1, S)
        out[lo : lo + block] = (B.T @ Gt.T).T.reshape(-1, 3, 3, n_nodes)
    return out.transpose(0, 1, 3, 2)


def _numpy_rule_moments(
    targets: Array, elements: IntArray, points: Array, index: IntArray, weights: Array,
    exclusion_radius: float,
) -> Array:  # fmt: skip
    """``R[p, k] = Σ_q W_eqk G(x_p − y_s(e,q))`` with ``e = elements[p]``, shape ``(P, 3, 3, 3)``."""
    G = kernels.stokeslet_r(targets[:, None, :] - points[index[elements]], exclusion_radius)  # (P, Q, 3, 3)
    return np.einsum("pqk,pqab->pkab", weights[elements], G)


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


def _numpy_ball_pairs(targets: Array, centres: Array, radii: Array) -> tuple[IntArray, IntArray]:
    """Every (target i, ball e) with ``|x_i − c_e| < r_e``; k-d trees, balls binned by radius."""
    if len(targets) == 0 or len(centres) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    tree = cKDTree(targets)
    size_class = np.floor(np.log(radii / radii.min()) / np.log(1.5)).astype(np.int64)
    rows, balls = [np.zeros(0, np.int64)], [np.zeros(0, np.int64)]
    for c in np.unique(size_class):
        sel = np.flatnonzero(size_class == c)
        hits = tree.sparse_distance_matrix(cKDTree(centres[sel]), radii[sel].max(), output_type="ndarray")
        keep = hits["v"] < radii[sel][hits["j"]]
        rows.append(hits["i"][keep].astype(np.int64))
        balls.append(sel[hits["j"][keep]].astype(np.int64))
    return np.concatenate(rows), np.concatenate(balls)


def _numpy_classify(
    targets: Array, points: Array, triangles: IntArray, rows: IntArray, elements: IntArray, node: IntArray,
    diameters: Array, centroids: Array, mid_radius: float, near_distance: float, levels: int,
) -> tuple[IntArray, Array]:  # fmt: skip
    """Rule of each candidate pair (0–2: the target is that vertex, Duffy; ``_POLAR``; ``_GAUSS +
    l``: the mid rule on 4^l sub-triangles; −1: not special) and its ``D/h`` (0 if not computed)."""
    slot = triangles[elements] == node[rows][:, None]
    incident = slot.any(axis=1)
    near = np.linalg.norm(targets[rows] - centroids[elements], axis=1) < mid_radius * diameters[elements]
    test = ~incident & near
    ratio = np.zeros(len(rows))
    D, _ = distance_to_triangle(targets[rows[test]], points[triangles[elements[test]]])
    ratio[test] = D / diameters[elements[test]]
    kind = np.where(incident, np.argmax(slot, axis=1), np.where(near, _POLAR, -1))
    for level in range(levels, -1, -1):  # the smallest level that is close enough wins
        kind[test & (ratio * 2.0**level >= near_distance)] = _GAUSS + level
    return kind.astype(np.int64), ratio


def _numpy_corrections(
    targets: Array, points: Array, triangles: IntArray, rows: IntArray, elements: IntArray, kind: IntArray,
    polar_points: tuple[IntArray, IntArray], rules: dict, surface: tuple[Array, IntArray, Array],
    exclusion_radius: float,
) -> Array:  # fmt: skip
    """Accurate moments minus the surface rule's, per special pair, shape ``(P, 3, 3, 3)``."""
    x, v = targets[rows], points[triangles[elements]]
    M = np.empty((len(rows), 3, 3, 3))
    for k in range(3):
        s = kind == k
        M[s] = _numpy_pair_moments(x[s], v[s], rules["duffy"][0][k][None], rules["duffy"][1][None])
    for level, (pts, w) in enumerate(rules["gauss"]):
        s = kind == _GAUSS + level
        M[s] = _numpy_pair_moments(x[s], v[s], pts[None], w[None])
    polar = np.flatnonzero(kind == _POLAR)
    sizes = np.stack([polar_points[0][polar], polar_points[1][polar]], axis=1)
    for nr, na in np.unique(sizes, axis=0) if len(polar) else []:
        s = polar[(sizes[:, 0] == nr) & (sizes[:, 1] == na)]
        M[s] = _numpy_polar_moments(x[s], v[s], n_radial=int(nr), n_angular=int(na))
    return M - _numpy_rule_moments(x, elements, *surface, exclusion_radius)


def _numpy_apply_corrections(
    rows: IntArray, nodes: IntArray, moments: Array, density: Array, n_targets: int
) -> Array:
    """``u_i = Σ_{p: rows[p] = i} Σ_k M[p, k]·f[nodes[p, k]]``, shape ``(n, 3)``."""
    u = np.einsum("pkab,pkb->pa", moments, density[nodes])
    return np.stack([np.bincount(rows, u[:, c], minlength=n_targets) for c in range(3)], axis=1)


def _numpy_point_forces(
    index: IntArray, weights: Array, triangles: IntArray, density: Array, n_points: int
) -> Array:
    """``F_s = Σ_{(e, q): index[e, q] = s} Σ_k W_eqk f_t(e,k)``, shape ``(S, 3)``."""
    F = np.einsum("eqk,eki->eqi", weights, density[triangles]).reshape(-1, 3)
    return np.stack([np.bincount(index.ravel(), F[:, c], minlength=n_points) for c in range(3)], axis=1)
