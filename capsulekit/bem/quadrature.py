"""Quadrature on flat triangles: regular Gauss rules, rules with shared vertex and edge nodes for
whole surfaces, subdivided Gauss rules and a polar rule with sinh transformations for near-singular
targets, and a Duffy rule for a vertex singularity.

Every rule is expressed on the reference triangle ``T̂ = {(ξ, η): ξ, η ≥ 0, ξ + η ≤ 1}`` with
weights that sum to ``|T̂| = 1/2``. A physical triangle with vertices ``x0, x1, x2`` is
``y(ξ, η) = x0 + ξ (x1 − x0) + η (x2 − x0)`` with ``dS = 2A dξ dη``, so that

    ∫_T f dS ≈ 2A Σ_q w_q f(y(ξ_q, η_q)).

The P1 hat functions are ``(1 − ξ − η, ξ, η)``. Rules are plain data (``TriangleRule``); the
pair-dependent near-singular rule is a function of plain arrays, vectorised over (target,
triangle) pairs. The schemes follow Pozrikidis (1992), *Boundary Integral and Singularity Methods
for Linearized Viscous Flow*, ch. 6 (numerical methods; the kernels themselves are ch. 2) and
physics.md §3 ("singular quadrature on the source element, adaptive or refined quadrature for near
pairs").
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np

from capsulekit._typing import Array
from capsulekit.errors import ParameterError

__all__ = [
    "TriangleRule",
    "available_degrees",
    "closest_point_barycentric",
    "distance_to_triangle",
    "duffy_rule",
    "gauss_legendre",
    "polar_sinh_rule",
    "subdivided_rule",
    "surface_rule",
    "triangle_rule",
]


@dataclass(frozen=True, eq=False)
class TriangleRule:
    """A quadrature rule on the reference triangle.

    Parameters
    ----------
    points
        Reference coordinates ``(ξ, η)`` of the nodes, shape ``(q, 2)``.
    weights
        Weights, shape ``(q,)``, summing to 1/2 (the area of the reference triangle).
    degree
        Total polynomial degree integrated exactly (for the Duffy rule: the radial degree, see
        :func:`duffy_rule`).
    name
        Where the rule comes from.
    """

    points: Array
    weights: Array
    degree: int
    name: str = ""

    @property
    def n_points(self) -> int:
        return len(self.weights)

    def hats(self) -> Array:
        """Values of the three P1 hat functions at the nodes, shape ``(q, 3)``."""
        xi, eta = self.points[:, 0], self.points[:, 1]
        return np.stack([1.0 - xi - eta, xi, eta], axis=1)


def _symmetric(orbits: list[tuple[tuple[float, ...], float]], degree: int, name: str) -> TriangleRule:
    """Expand symmetric orbits given in barycentric coordinates (weights summing to one)."""
    bary, weights = [], []
    for coords, w in orbits:
        if len(coords) == 0:  # centroid
            perms = [(1 / 3, 1 / 3, 1 / 3)]
        elif len(coords) == 1:  # (a, a, 1 − 2a)
            a = coords[0]
            perms = [(a, a, 1 - 2 * a), (a, 1 - 2 * a, a), (1 - 2 * a, a, a)]
        else:  # (a, b, 1 − a − b), all six permutations
            a, b = coords
            c = 1 - a - b
            perms = [(a, b, c), (a, c, b), (b, a, c), (b, c, a), (c, a, b), (c, b, a)]
        bary += perms
        weights += [w] * len(perms)
    lam = np.array(bary)
    return TriangleRule(
        points=np.ascontiguousarray(lam[:, 1:]), weights=0.5 * np.array(weights), degree=degree, name=name
    )


_S15 = 15.0**0.5

# Symmetric Gauss rules: Strang & Fix (1973) and Dunavant (1985), Int. J. Numer. Meth. Eng. 21,
# 1129, table I (15 digits). Degree -> rule.
_RULES: dict[int, TriangleRule] = {
    1: _symmetric([((), 1.0)], 1, "centroid"),
    2: _symmetric([((1 / 6,), 1 / 3)], 2, "Strang-Fix 3-point"),
    4: _symmetric(
        [((0.445948490915965,), 0.223381589678011), ((0.091576213509771,), 0.109951743655322)],
        4,
        "Dunavant 6-point",
    ),
    5: _symmetric(
        [
            ((), 0.225),
            (((6 - _S15) / 21,), (155 - _S15) / 1200),
            (((6 + _S15) / 21,), (155 + _S15) / 1200),
        ],
        5,
        "Radon 7-point",
    ),
    6: _symmetric(
        [
            ((0.249286745170910,), 0.116786275726379),
            ((0.063089014491502,), 0.050844906370207),
            ((0.053145049844817, 0.310352451033784), 0.082851075618374),
        ],
        6,
        "Dunavant 12-point",
    ),
    7: _symmetric(
        [
            ((), -0.149570044467682),
            ((0.260345966079040,), 0.175615257433208),
            ((0.065130102902216,), 0.053347235608838),
            ((0.048690315425316, 0.312865496004874), 0.077113760890257),
        ],
        7,
        "Dunavant 13-point (one negative weight)",
    ),
    8: _symmetric(
        [
            ((), 0.144315607677787),
            ((0.459292588292723,), 0.095091634267285),
            ((0.170569307751760,), 0.103217370534718),
            ((0.050547228317031,), 0.032458497623198),
            ((0.008394777409958, 0.263112829634638), 0.027230314174435),
        ],
        8,
        "Dunavant 16-point",
    ),
}


def available_degrees() -> list[int]:
    """Degrees of the registered symmetric Gauss rules."""
    return sorted(_RULES)


def triangle_rule(degree: int) -> TriangleRule:
    """The cheapest registered symmetric Gauss rule exact for polynomials of ``degree``.

    Parameters
    ----------
    degree
        Required total degree, 1 to 8.

    Examples
    --------
    >>> triangle_rule(5).n_points
    7
    """
    for d in available_degrees():
        if d >= degree:
            return _RULES[d]
    raise ParameterError(f"no triangle rule of degree {degree}; available: {available_degrees()}")


# Rules with nodes on the vertices and edges, which neighbouring triangles share: summed over a
# closed mesh (N ≈ m/2 nodes, 3m/2 edges) they cost fewer distinct points than Gauss rules.
_SHARED_RULES: dict[int, TriangleRule] = {
    # trapezoidal (vertex) rule, A/3 at each vertex: the lumped nodal areas; ½ point per triangle
    1: TriangleRule(np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]), np.full(3, 1 / 6), 1, "vertex"),
    # 3/4 of the centroid rule plus 1/4 of the vertex rule: their quadratic errors cancel (for
    # ξ², -1/36 and +1/12 of the exact 1/12), so A/12 at each vertex and 3A/4 at the centroid
    # integrate every quadratic exactly; 1½ points per triangle
    2: TriangleRule(
        np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1 / 3, 1 / 3]]),
        np.array([1 / 24, 1 / 24, 1 / 24, 3 / 8]),
        2,
        "vertex-centroid",
    ),
    # the classical 7-node rule, 3A/60 at the vertices, 8A/60 at the edge midpoints, 27A/60 at
    # the centroid: exact for cubics; 3 points per triangle
    3: TriangleRule(
        np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.5, 0.0], [0.5, 0.5], [0.0, 0.5], [1 / 3, 1 / 3]]),
        np.array([3, 3, 3, 8, 8, 8, 27]) / 120.0,
        3,
        "vertex-midpoint-centroid",
    ),
}


def surface_rule(degree: int) -> TriangleRule:
    """The rule of ``degree`` with the fewest distinct nodes per triangle when summed over a mesh.

    Nodes on a vertex are shared by the triangles around it, nodes on an edge by the two triangles
    on it, so on a closed triangulation (``N ≈ m/2`` nodes, ``3m/2`` edges) the vertex rule
    (degree 1) costs ½ node per triangle, the vertex–centroid rule (degree 2: ``A/12`` per vertex,
    ``3A/4`` at the centroid) 1½ and the vertex–midpoint–centroid rule (degree 3) 3, against 1, 3
    and 6 for the cheapest Gauss rules of those degrees. From degree 4 on, the symmetric Gauss
    rule of :func:`triangle_rule` (interior nodes only).

    Examples
    --------
    >>> surface_rule(3).name, surface_rule(5).n_points
    ('vertex-midpoint-centroid', 7)
    """
    return _SHARED_RULES[degree] if degree in _SHARED_RULES else triangle_rule(degree)


# midpoint subdivision of the reference triangle: the four children, as barycentric coordinates
# (rows) of their vertices; each is similar to the parent with half its diameter
_CHILDREN = np.array(
    [
        [[1.0, 0.0, 0.0], [0.5, 0.5, 0.0], [0.5, 0.0, 0.5]],
        [[0.5, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.5, 0.5]],
        [[0.5, 0.0, 0.5], [0.0, 0.5, 0.5], [0.0, 0.0, 1.0]],
        [[0.0, 0.5, 0.5], [0.5, 0.0, 0.5], [0.5, 0.5, 0.0]],
    ]
)


@cache
def subdivided_rule(degree: int, levels: int) -> TriangleRule:
    """The Gauss rule of ``degree`` on each triangle of ``levels`` midpoint subdivisions.

    ``4^levels`` copies of :func:`triangle_rule` ``(degree)``, one per similar sub-triangle of
    diameter ``h / 2^levels``. A target at distance ``D`` from the triangle is at least ``D`` from
    every sub-triangle, so the rule is at least as accurate as the plain one at ``2^levels D/h``
    (a composite rule for near-singular targets that needs no knowledge of the target).

    Examples
    --------
    >>> subdivided_rule(8, 1).n_points
    64
    """
    rule = triangle_rule(degree)
    lam = rule.hats()  # (q, 3)
    children = np.eye(3)[None]  # (c, 3, 3): the vertices of each sub-triangle, barycentric
    for _ in range(levels):
        children = np.einsum("kab,cbi->ckai", _CHILDREN, children).reshape(-1, 3, 3)
    bary = np.einsum("qa,cai->cqi", lam, children).reshape(-1, 3)
    weights = np.tile(rule.weights, len(children)) / len(children)
    return TriangleRule(
        np.ascontiguousarray(bary[:, 1:]), weights, rule.degree, f"{rule.name}, {levels}x subdivided"
    )


@cache
def gauss_legendre(n: int) -> tuple[Array, Array]:
    """Gauss–Legendre nodes and weights on [0, 1], ``n`` points, exact for degree ``2n − 1``."""
    if n < 1:
        raise ParameterError(f"need at least one Gauss-Legendre point, got {n}")
    u, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (u + 1.0), 0.5 * w


@cache
def duffy_rule(n_radial: int = 4, n_angular: int = 8) -> TriangleRule:
    """Duffy rule for an integrand weakly singular (∝ 1/ρ) at vertex 0 of the reference triangle.

    The triangle is collapsed onto vertex 0 by ``ξ = s (1 − t)``, ``η = s t``,
    ``dξ dη = s ds dt`` (Duffy 1982, SIAM J. Numer. Anal. 19, 1260; Pozrikidis 1992, §6.3), with
    Gauss–Legendre in ``s`` and ``t``. For a flat triangle and a target at vertex 0 the Stokeslet is
    homogeneous of degree −1 in ``y − x0 = s w(t)``, so ``s G(s w) = G(w)``: the Jacobian cancels
    the singularity and the integrand of ``G · p`` (``p`` a polynomial of degree k in ξ, η) is a
    polynomial of degree k in ``s``. The rule is therefore exact in ``s`` for ``k ≤ 2 n_radial − 1``
    (P1 densities need only ``n_radial ≥ 1``) and converges geometrically in ``t`` (the angular
    integrand ``G(w(t))`` is analytic; its nearest complex singularity lies at a distance ≈ the
    triangle height over the opposite edge length, ≈ 0.87 on an equilateral triangle, giving an
    error ≈ 3.7^(−2 n_angular); measured in the tests against a semi-analytic reference on a generic
    triangle: 9e−9 relative at ``n_angular = 8``, 7e−13 at 12).

    Parameters
    ----------
    n_radial, n_angular
        Gauss–Legendre points in ``s`` and ``t``.

    Returns
    -------
    TriangleRule
        ``n_radial · n_angular`` nodes, all inside the triangle (none at the singular vertex);
        ``degree`` is the radial degree ``2 n_radial − 1``.
    """
    s, ws = gauss_legendre(n_radial)
    t, wt = gauss_legendre(n_angular)
    S, T = np.meshgrid(s, t, indexing="ij")
    W = np.outer(ws, wt) * S
    points = np.stack([S * (1 - T), S * T], axis=-1).reshape(-1, 2)
    return TriangleRule(points, W.ravel(), 2 * n_radial - 1, f"Duffy {n_radial}x{n_angular}")


_BETA_MIN = 1e-12  # below this relative height the target is on the plane: plain Gauss in s


def closest_point_barycentric(points: Array, vertices: Array) -> Array:
    """Barycentric coordinates of the point of each triangle nearest to a point of its plane.

    Parameters
    ----------
    points
        Points in the plane of their triangle, shape ``(P, 3)``.
    vertices
        Triangle vertices, shape ``(P, 3, 3)``.

    Returns
    -------
    Array
        Shape ``(P, 3)``, non-negative, summing to one: the point itself when it lies inside the
        triangle, else its projection on the nearest edge (or vertex).
    """
    p, v = np.asarray(points, dtype=float), np.asarray(vertices, dtype=float)
    lam = _barycentric(p, v)
    best, best_dist = lam.copy(), np.where(np.all(lam >= 0.0, axis=1), -1.0, np.inf)
    eye = np.eye(3)
    for k in range(3):
        a, ab = v[:, k], v[:, (k + 1) % 3] - v[:, k]
        t = np.clip(np.einsum("pi,pi->p", p - a, ab) / np.einsum("pi,pi->p", ab, ab), 0.0, 1.0)
        dist = np.linalg.norm(p - a - t[:, None] * ab, axis=1)
        closer = dist < best_dist
        best[closer] = ((1.0 - t)[:, None] * eye[k] + t[:, None] * eye[(k + 1) % 3])[closer]
        best_dist = np.where(closer, dist, best_dist)
    return best


def distance_to_triangle(points: Array, vertices: Array) -> tuple[Array, Array]:
    """Distance from each point to its triangle, and the nearest point's barycentric coordinates.

    Parameters
    ----------
    points
        Points ``x``, shape ``(P, 3)``.
    vertices
        Triangle vertices, shape ``(P, 3, 3)``.

    Returns
    -------
    distance
        ``min_y∈T |x − y|``, shape ``(P,)``.
    barycentric
        Barycentric coordinates of the nearest point ``q``, shape ``(P, 3)``.
    """
    x, v = np.asarray(points, dtype=float), np.asarray(vertices, dtype=float)
    nvec = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    n = nvec / np.linalg.norm(nvec, axis=1)[:, None]
    p = x - np.einsum("pi,pi->p", x - v[:, 0], n)[:, None] * n
    lam_q = closest_point_barycentric(p, v)
    q = np.einsum("pk,pki->pi", lam_q, v)
    return np.linalg.norm(x - q, axis=1), lam_q


def _barycentric(p: Array, v: Array) -> Array:
    """Barycentric coordinates of points p (P, 3) in the planes of triangles v (P, 3, 3)."""
    e1, e2 = v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]
    nvec = np.cross(e1, e2)
    nn = np.einsum("pi,pi->p", nvec, nvec)
    rp = p - v[:, 0]
    lam1 = np.einsum("pi,pi->p", np.cross(rp, e2), nvec) / nn
    lam2 = np.einsum("pi,pi->p", np.cross(e1, rp), nvec) / nn
    return np.stack([1.0 - lam1 - lam2, lam1, lam2], axis=1)


def polar_sinh_rule(
    targets: Array, vertices: Array, *, n_radial: int = 8, n_angular: int = 8
) -> tuple[Array, Array]:
    """Near-singular rule for targets close to (or on) a flat source triangle.

    For each (target ``x``, triangle) pair, let ``q`` be the point of the triangle nearest to
    ``x`` and ``D = |x − q|``. The triangle is split into the sub-triangles ``(q, x_k, x_{k+1})``,
    and each of those again at the foot of the perpendicular from ``q`` to its edge (at the edge
    midpoint when the foot falls outside), giving six sub-triangles ``(q, a, b)`` with the
    near-singular point at a vertex. Each is parametrised in Duffy (polar-like) coordinates about
    ``q``: ``y = q + s w(t)``, ``w(t) = (1 − t)(a − q) + t (b − q)``, ``dS = 2A σ s ds dt``
    (σ: area of ``(q, a, b)`` over that of the triangle). Two sinh transformations (Johnston &
    Elliott 2005, Int. J. Numer. Meth. Eng. 62, 564; Johnston, Johnston & Elliott 2007, ibid. 69,
    1460) remove the near-singularity:

    - radial, about ``s = 0``: ``s = β sinh(ζ)``, ``β = D / |w(t)|``, ``ζ ∈ [0, asinh(1/β)]``, which
      makes ``s/|x − y|`` and ``s³/|x − y|³`` smooth for every ``β``; plain Gauss–Legendre in ``s``
      (the Duffy rule) when ``β < 1e−12``, i.e. for a target on the triangle;
    - angular, about the foot ``t0`` of the perpendicular from ``q`` to the edge line:
      ``t = t0 + ε sinh(ξ)``, ``ε = √(h_e² + D²) / L`` (``h_e``: distance from ``q`` to the edge
      line, ``L``: edge length), the distance of the nearest complex singularity of the angular
      integrand.

    Gauss–Legendre in ``ζ`` and ``ξ``. Accuracy for the Stokeslet times each P1 hat, relative to the
    largest moment of the pair, measured against a semi-analytic reference (radial integrals in
    closed form, angle by adaptive QUADPACK; it agrees with adaptive 2-D QUADPACK to 1e−15) in
    ``tests/test_bem_kernels.py``, with targets at heights ``D/h`` from 1 down to 1e−4 above the
    centroid, an edge, a vertex, near an edge or a vertex, and outside the triangle: worst ``3e−5``
    with ``n_radial = n_angular = 8`` (``2e−6`` for ``D/h ≥ 1e−3``), ``2e−7`` with 10, ``5e−9``
    with 12. The error decays geometrically with the number of points at a rate that degrades like
    ``log(h/D)``: one more point per direction per decade of ``D/h`` below 1e−3 keeps it below
    ``3e−6`` down to ``D/h = 1e−10`` (what ``capsulekit.bem.operators`` does). For a target on the
    triangle (``D = 0``) the radial direction is exact and the angular one leaves ``4e−7`` at 8
    points (target 1 % of h from an edge), rounding for a target at a vertex.

    Parameters
    ----------
    targets
        Target points ``x``, shape ``(P, 3)``.
    vertices
        Source triangle vertices of each pair, shape ``(P, 3, 3)`` (pair, vertex, component).
    n_radial, n_angular
        Gauss–Legendre points in each direction of each of the six sub-triangles.

    Returns
    -------
    points
        Reference coordinates of the nodes, shape ``(P, Q, 2)``, ``Q = 6 n_radial n_angular``.
    weights
        Reference weights, shape ``(P, Q)``, positive; degenerate sub-triangles get zero weight. They
        sum to 1/2 per pair only to the accuracy above: the maps are tuned to the kernel, not to
        polynomials.
    """
    x = np.asarray(targets, dtype=float)
    v = np.asarray(vertices, dtype=float)
    P = len(x)
    two_area = np.linalg.norm(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), axis=1)
    D, lam_q = distance_to_triangle(x, v)
    q = np.einsum("pk,pki->pi", lam_q, v)

    us, ws = np.polynomial.legendre.leggauss(n_radial)
    ut, wt = np.polynomial.legendre.leggauss(n_angular)
    eye = np.eye(3)
    pts, wts = [], []
    for k in range(3):
        a, ab = v[:, k], v[:, (k + 1) % 3] - v[:, k]
        sub = lam_q[:, (k + 2) % 3]  # area of (q, x_k, x_k+1) over the area of the triangle
        L = np.linalg.norm(ab, axis=1)
        h_e = sub * two_area / L
        t0 = np.einsum("pi,pi->p", q - a, ab) / L**2
        tau = np.where((t0 > 0.0) & (t0 < 1.0), t0, 0.5)
        for ta, tb in ((np.zeros(P), tau), (tau, np.ones(P))):
            span = tb - ta
            tf = (t0 - ta) / span  # foot, in the local parameter of this piece
            eps = np.maximum(np.sqrt(h_e**2 + D**2) / (span * L), 1e-15)  # 0: degenerate piece
            lo, hi = np.arcsinh(-tf / eps), np.arcsinh((1.0 - tf) / eps)
            xi = lo[:, None] + (hi - lo)[:, None] * (ut + 1.0) / 2.0  # (P, nt)
            t = ta[:, None] + span[:, None] * (tf[:, None] + eps[:, None] * np.sinh(xi))
            dt = span[:, None] * eps[:, None] * np.cosh(xi) * ((hi - lo) / 2.0)[:, None] * wt
            w_len = np.linalg.norm((a - q)[:, None, :] + t[..., None] * ab[:, None, :], axis=2)
            beta = D[:, None] / np.maximum(w_len, 1e-300)  # (P, nt)
            sinh_map = beta > _BETA_MIN
            beta = np.where(sinh_map, beta, 1.0)
            zmax = np.arcsinh(1.0 / beta)
            zeta = zmax[..., None] * (us + 1.0) / 2.0  # (P, nt, ns)
            s = np.where(sinh_map[..., None], beta[..., None] * np.sinh(zeta), (us + 1.0) / 2.0)
            ds = np.where(
                sinh_map[..., None], beta[..., None] * np.cosh(zeta) * zmax[..., None] / 2.0 * ws, ws / 2.0
            )
            # barycentric coordinates of y = (1 − s) q + s [(1 − t) x_k + t x_k+1]
            lam_edge = (1.0 - t)[..., None] * eye[k] + t[..., None] * eye[(k + 1) % 3]  # (P, nt, 3)
            lam_y = (1.0 - s)[..., None] * lam_q[:, None, None, :] + s[..., None] * lam_edge[:, :, None, :]
            pts.append(lam_y[..., 1:].reshape(P, -1, 2))
            wts.append((sub[:, None, None] * dt[..., None] * s * ds).reshape(P, -1))
    return np.concatenate(pts, axis=1), np.concatenate(wts, axis=1)
