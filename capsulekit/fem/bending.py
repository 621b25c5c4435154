"""Helfrich bending stiffness on P1 triangles: the discrete Willmore energy and its exact gradient.

The continuous energy is the one of the axisymmetric solver (:mod:`capsulekit.axisym.membrane`,
physics.md §7): E_b = 2 k_b ∮ H² dA with H the mean curvature and no spontaneous curvature (every
sphere is bending-free, so the stress-free sphere stays so). On the mesh the mean-curvature normal of
node i comes from the gradient of the surface area (the cotangent formula, Meyer et al. 2003):

    g_i = ∂A/∂x_i = Σ_t ½ n_t × (x_k − x_j) ≈ 2 H_i n_i A_i,    E_b = (k_b / 2) Σ_i |g_i|² / A_i,

with (i, j, k) the nodes of triangle t in their cyclic order and A_i the Voronoi (circumcentric) area
of node i, Σ_t (|x_i − x_j|² cot θ_k + |x_i − x_k|² cot θ_j) / 8. The Voronoi area, not the lumped
third: with the lumped third the nodal H of an icosphere is off by 14 % at every level, with the
Voronoi area it converges (measured in the tests). The nodal forces are the exact negative gradient
F_i = −∂E_b/∂x_i, computed per triangle by forward differentiation of (g, A) along the nine local
coordinates (:func:`_triangle_terms` carries the tangents), and the load on the fluid is
q_i = −F_i / A_i^lumped like the elastic load (:func:`capsulekit.fem.membrane_load`), so that
q·δx = δE_b in the same virtual work. On a smooth surface this is q = q_n^b n with
q_n^b = −2 k_b [Δ_s H + 2H (H² − K)] (Zhong-can & Helfrich 1989), the load the axisymmetric solver
applies; the tests compare the two on the same shape.

Units: k_b in G_s · length²; energy in G_s · length²; loads in G_s / length. A node whose Voronoi
area is not positive (a fan of strongly obtuse triangles) raises :class:`MeshError`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from capsulekit._typing import Array, IntArray
from capsulekit.errors import MeshError, ParameterError
from capsulekit.fem.membrane import lumped_areas
from capsulekit.geometry.mesh import SurfaceMesh

_CYCLE = ((0, 1, 2), (1, 2, 0), (2, 0, 1))


def _dot(u: Array, v: Array) -> Array:
    return np.einsum("ij,ij->i", u, v)


def _triangle_terms(p: tuple[Array, Array, Array],
                    d: tuple[Array, Array, Array] | None = None) -> tuple[Array, Array, Array | None, Array | None]:
    """Area gradients g ``(3, m, 3)`` and Voronoi areas a ``(3, m)`` of the three local nodes of each
    triangle of vertices ``p`` (three ``(m, 3)`` arrays), and their derivatives along the vertex
    tangents ``d`` (same shapes) when given."""
    e1, e2 = p[1] - p[0], p[2] - p[0]
    N = np.cross(e1, e2)
    nN = np.sqrt(_dot(N, N))
    n = N / nN[:, None]
    g = np.empty((3, len(nN), 3))
    a = np.empty((3, len(nN)))
    dg = da = None
    if d is not None:
        dN = np.cross(d[1] - d[0], e2) + np.cross(e1, d[2] - d[0])
        dnN = _dot(N, dN) / nN
        dn = dN / nN[:, None] - N * (dnN / nN**2)[:, None]
        dg, da = np.empty_like(g), np.empty_like(a)
    for i, j, k in _CYCLE:
        ekj, eij, eik = p[k] - p[j], p[i] - p[j], p[i] - p[k]
        g[i] = 0.5 * np.cross(n, ekj)
        cot_k, cot_j = -_dot(eik, ekj) / nN, _dot(eij, ekj) / nN  # at node k and at node j
        a[i] = (_dot(eij, eij) * cot_k + _dot(eik, eik) * cot_j) / 8.0
        if d is not None:
            assert dg is not None and da is not None
            dkj, dij, dik = d[k] - d[j], d[i] - d[j], d[i] - d[k]
            dg[i] = 0.5 * (np.cross(dn, ekj) + np.cross(n, dkj))
            dcot_k = -(_dot(dik, ekj) + _dot(eik, dkj) + cot_k * dnN) / nN
            dcot_j = (_dot(dij, ekj) + _dot(eij, dkj) - cot_j * dnN) / nN
            da[i] = (2.0 * _dot(eij, dij) * cot_k + _dot(eij, eij) * dcot_k
                     + 2.0 * _dot(eik, dik) * cot_j + _dot(eik, eik) * dcot_j) / 8.0
    return g, a, dg, da


def _triangle_vertices(points: Array, triangles: IntArray) -> tuple[Array, Array, Array]:
    return points[triangles[:, 0]], points[triangles[:, 1]], points[triangles[:, 2]]


def _nodal(values: Array, triangles: IntArray, n_points: int) -> Array:
    """Sum per-triangle local-node values ``(3, m, ...)`` into nodal values ``(n, ...)``."""
    idx = triangles.T.ravel()
    flat = values.reshape(3 * values.shape[1], -1)
    out = np.stack([np.bincount(idx, weights=flat[:, c], minlength=n_points) for c in range(flat.shape[1])], axis=1)
    return np.asarray(out.reshape((n_points,) + values.shape[2:]), dtype=np.float64)


def mean_curvature_normals(points: ArrayLike, triangles: IntArray) -> tuple[Array, Array]:
    """The area gradients g_i ≈ 2 H_i n_i A_i ``(n, 3)`` and the Voronoi areas A_i ``(n,)`` (module
    docstring); H_i = |g_i| / (2 A_i) is the nodal mean curvature [1/length]."""
    x = np.asarray(points, dtype=np.float64)
    g, a, _, _ = _triangle_terms(_triangle_vertices(x, triangles))
    areas = _nodal(a, triangles, len(x))
    if np.any(areas <= 0.0):
        raise MeshError(f"{int(np.sum(areas <= 0.0))} nodes have a non-positive Voronoi area "
                        "(fans of strongly obtuse triangles): the bending energy is undefined there")
    return _nodal(g, triangles, len(x)), areas


BENDING_REFERENCES = ("flat", "sphere")
"""The reference curvature of the bending energy: ``flat`` (H₀ = 0: every sphere is free of bending
load) or ``sphere`` (H₀ = 1/a₀, the stress-free sphere's: it alone is free)."""


def spontaneous_curvature(reference: str, stress_free_radius: float) -> float:
    """H₀ [1/length] of a bending ``reference`` (:data:`BENDING_REFERENCES`) for a capsule whose
    stress-free sphere has radius ``stress_free_radius``."""
    if reference not in BENDING_REFERENCES:
        raise ParameterError(f"unknown bending reference {reference!r}; choose from {list(BENDING_REFERENCES)}")
    return 0.0 if reference == "flat" else 1.0 / stress_free_radius


def _signs(points: Array, triangles: IntArray, g: Array) -> Array:
    """σ_i = sign(g_i · ν_i), ν_i the outward vertex normal: the sign of the nodal mean curvature
    H_i = σ_i |g_i| / (2 A_i) (positive on a sphere, negative in a dimple)."""
    normals = SurfaceMesh(points, triangles).vertex_normals
    return np.where(np.einsum("ij,ij->i", g, normals) < 0.0, -1.0, 1.0)


def bending_energy(points: ArrayLike, triangles: IntArray, bending_modulus: float,
                   spontaneous_curvature: float = 0.0) -> float:
    """E_b = 2 k_b Σ_i (H_i − H₀)² A_i ≈ 2 k_b ∮ (H − H₀)² dA [G_s · length²] with H_i = σ_i |g_i|/(2A_i)
    (module docstring; ``spontaneous_curvature`` H₀ [1/length], c₀ = 2H₀ in Helfrich's notation). With
    H₀ = 0 it is (k_b/2) Σ_i |g_i|² / A_i, 8π k_b on any sphere to O(h²); with H₀ it vanishes on the
    sphere of radius 1/H₀."""
    x = np.asarray(points, dtype=np.float64)
    g, areas = mean_curvature_normals(x, triangles)
    if not spontaneous_curvature:
        return float(0.5 * bending_modulus * np.sum(np.sum(g**2, axis=1) / areas))
    H = _signs(x, triangles, g) * np.linalg.norm(g, axis=1) / (2.0 * areas)
    return float(2.0 * bending_modulus * np.sum((H - spontaneous_curvature) ** 2 * areas))


def bending_forces(points: ArrayLike, triangles: IntArray, bending_modulus: float,
                   spontaneous_curvature: float = 0.0) -> Array:
    """Nodal bending forces F_i = −∂E_b/∂x_i ``(n, 3)`` [G_s · length], the exact gradient of
    :func:`bending_energy` (the signs σ_i held: they change only where H_i crosses 0).

    δE_b = Σ_i y_i · δg_i + s_i δA_i with y_i = k_b g_i / A_i − 2 k_b H₀ σ_i ĝ_i and
    s_i = −(k_b/2) |g_i|² / A_i² + 2 k_b H₀²; the variations of a triangle's (g, A) along each of its
    nine coordinates come from :func:`_triangle_terms`, so the gradient costs nine passes over the
    triangles.
    """
    x = np.asarray(points, dtype=np.float64)
    g, areas = mean_curvature_normals(x, triangles)
    y = bending_modulus * g / areas[:, None]
    s = -0.5 * bending_modulus * np.sum(g**2, axis=1) / areas**2
    if spontaneous_curvature:
        unit = g / np.linalg.norm(g, axis=1)[:, None]
        y = y - 2.0 * bending_modulus * spontaneous_curvature * _signs(x, triangles, g)[:, None] * unit
        s = s + 2.0 * bending_modulus * spontaneous_curvature**2
    p = _triangle_vertices(x, triangles)
    yt, st = y[triangles.T], s[triangles.T]  # (3, m, 3) and (3, m): the multipliers of each local node
    zero = np.zeros_like(p[0])
    grad = np.empty((3, len(triangles), 3))
    for node in range(3):
        for c in range(3):
            tangent = [zero, zero, zero]
            tangent[node] = np.zeros_like(zero)
            tangent[node][:, c] = 1.0
            _, _, dg, da = _triangle_terms(p, (tangent[0], tangent[1], tangent[2]))
            assert dg is not None and da is not None
            grad[node, :, c] = np.einsum("lmc,lmc->m", yt, dg) + np.einsum("lm,lm->m", st, da)
    return -_nodal(grad, triangles, len(x))


def bending_load(points: ArrayLike, triangles: IntArray, bending_modulus: float,
                 spontaneous_curvature: float = 0.0) -> Array:
    """Load of the bending stiffness on the fluid, q_i = −F_i / A_i^lumped ``(n, 3)`` [G_s / length],
    in the virtual work of :func:`capsulekit.fem.membrane_load`; ≈ q_n^b n with
    q_n^b = −2 k_b [Δ_s H + 2(H − H₀)(H² + H H₀ − K)] (module docstring; H₀ = 0: zero on every sphere
    to O(h²); H₀: zero on the sphere of radius 1/H₀, −4 k_b H₀ (1/R − H₀)/R on the sphere of radius R)."""
    x = np.asarray(points, dtype=np.float64)
    return -bending_forces(x, triangles, bending_modulus, spontaneous_curvature) / lumped_areas(x, triangles)[:, None]
