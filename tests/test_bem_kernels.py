"""Stokes kernels and triangle quadrature: pure array functions (capsulekit.bem.kernels, _numba,
quadrature).

References are independent of the code under test: closed-form polynomial moments of the reference
triangle, and a semi-analytic integral of the Stokeslet times the P1 hats over a flat triangle
(radial integrals in closed form, the angle by adaptive QUADPACK), which agrees with adaptive 2-D
QUADPACK to 1e−15 (checked once when the rule was written; too slow to repeat here).
"""

from math import factorial

import numpy as np
import pytest
from scipy.integrate import quad_vec

import capsulekit as ck
from capsulekit.bem import _numba, kernels
from capsulekit.bem.operators import SingleLayerQuadrature, single_layer_matrix
from capsulekit.bem.quadrature import (
    available_degrees,
    distance_to_triangle,
    duffy_rule,
    gauss_legendre,
    polar_sinh_rule,
    subdivided_rule,
    surface_rule,
    triangle_rule,
)
from capsulekit.errors import ParameterError

EXACT = 1e-13  # rounding on O(1) sums of a few hundred terms
BACKEND_RTOL = 1e-12  # numba vs numpy kernels
RNG = np.random.default_rng(20130608)

# a generic (non-equilateral, tilted) triangle with diameter h ≈ 1.06
TRIANGLE = np.array([[0.0, 0.0, 0.0], [1.0, 0.1, 0.0], [0.3, 0.9, 0.05]])


# ------------------------------------------------------------------------------ kernels
def test_stokeslet_is_symmetric_homogeneous_and_divergence_free():
    r = RNG.normal(size=(20, 3))
    G = kernels.stokeslet_r(r)
    assert np.allclose(G, G.transpose(0, 2, 1), rtol=0, atol=EXACT)
    assert np.allclose(kernels.stokeslet_r(2.5 * r), G / 2.5, rtol=EXACT)
    # G(r) = δ/r + r r/r³: along x, G_xx = 2/r and G_yy = 1/r
    assert np.allclose(kernels.stokeslet_r([[2.0, 0, 0]])[0], np.diag([1.0, 0.5, 0.5]), rtol=EXACT)
    # ∂_i G_ij = 0 (incompressibility of the point-force flow), central differences
    dx = 1e-5
    div = sum(
        (kernels.stokeslet_r(r + dx * np.eye(3)[i]) - kernels.stokeslet_r(r - dx * np.eye(3)[i]))[:, i, :]
        for i in range(3)
    ) / (2 * dx)
    assert np.abs(div).max() < 1e-7 * np.abs(G).max() / np.linalg.norm(r, axis=1).min()


def test_coincident_points_give_zero_and_are_skipped_in_sums():
    x = RNG.normal(size=(5, 3))
    y = np.vstack([x[:2], RNG.normal(size=(4, 3))])  # two sources coincide with targets
    G = kernels.stokeslet(x, y)
    assert G.shape == (5, 6, 3, 3)
    assert np.all(G[0, 0] == 0) and np.all(G[1, 1] == 0)
    assert np.all(np.isfinite(G))
    f = RNG.normal(size=(6, 3))
    assert np.allclose(kernels.stokeslet_sum(x, y, f), np.einsum("nmab,mb->na", G, f), rtol=EXACT)


@pytest.mark.parametrize("n, m", [(1, 1), (7, 13), (300, 50)])
@pytest.mark.parametrize("exclusion", [0.0, 0.3])
def test_numba_kernels_match_numpy(n, m, exclusion):
    x = RNG.normal(size=(n, 3))
    y = np.vstack([x[: min(n, m, 2)], RNG.normal(size=(m - min(n, m, 2), 3))])
    f = RNG.normal(size=(m, 3))
    G = kernels.stokeslet(x, y, exclusion)
    assert np.allclose(_numba.stokeslet(x, y, exclusion), G, rtol=BACKEND_RTOL, atol=0)
    ref = kernels.stokeslet_sum(x, y, f, exclusion)
    assert np.allclose(ref, np.einsum("nmab,mb->na", G, f), rtol=EXACT, atol=EXACT * np.abs(ref).max())
    assert np.allclose(
        _numba.stokeslet_sum(x, y, f, exclusion),
        ref,
        rtol=BACKEND_RTOL,
        atol=BACKEND_RTOL * np.abs(ref).max(),
    )


def test_exclusion_radius_leaves_out_close_pairs_only():
    x, y = np.zeros((1, 3)), np.array([[0.1, 0.0, 0.0], [0.0, 2.0, 0.0]])
    G = kernels.stokeslet(x, y, exclusion_radius=0.5)
    assert np.all(G[0, 0] == 0.0) and np.allclose(G[0, 1], kernels.stokeslet_r(-y[1]), rtol=EXACT)


# ------------------------------------------------------------------------- regular rules
@pytest.mark.parametrize("degree", available_degrees())
def test_gauss_rules_integrate_polynomials_of_their_degree_exactly(degree):
    rule = triangle_rule(degree)
    xi, eta = rule.points.T
    assert np.all(xi >= 0) and np.all(eta >= 0) and np.all(xi + eta <= 1)
    assert rule.weights.sum() == pytest.approx(0.5, rel=EXACT)
    for a in range(degree + 2):
        for b in range(degree + 2 - a):
            exact = factorial(a) * factorial(b) / factorial(a + b + 2)  # ∫_T̂ ξ^a η^b
            err = abs(rule.weights @ (xi**a * eta**b) - exact) / exact
            if a + b <= degree:
                assert err < EXACT, (a, b)
    # and not one degree more (the degree is the rule's true degree)
    errs = [abs(rule.weights @ (xi**a * eta ** (degree + 1 - a)) - factorial(a) * factorial(degree + 1 - a)
                / factorial(degree + 3)) for a in range(degree + 2)]  # fmt: skip
    assert max(errs) > 1e-10


@pytest.mark.parametrize("degree", [1, 2])
def test_shared_vertex_surface_rules_integrate_polynomials_of_their_degree(degree):
    rule = surface_rule(degree)
    xi, eta = rule.points.T
    assert rule.weights.sum() == pytest.approx(0.5, rel=EXACT)
    assert np.sum(np.isclose(rule.hats(), 1.0).any(axis=1)) == 3  # a node on each vertex
    errs = {}
    for a in range(degree + 2):
        for b in range(degree + 2 - a):
            exact = factorial(a) * factorial(b) / factorial(a + b + 2)
            errs[a + b] = max(errs.get(a + b, 0.0), abs(rule.weights @ (xi**a * eta**b) - exact) / exact)
    assert max(e for d, e in errs.items() if d <= degree) < EXACT
    assert errs[degree + 1] > 1e-3
    assert surface_rule(5) is triangle_rule(5)


def test_subdivided_rule_is_the_gauss_rule_on_similar_sub_triangles():
    for levels in (1, 2):
        rule = subdivided_rule(8, levels)
        assert rule.n_points == 16 * 4**levels and rule.weights.sum() == pytest.approx(0.5, rel=EXACT)
        xi, eta = rule.points.T
        assert np.all(xi > 0) and np.all(eta > 0) and np.all(xi + eta < 1)
        for a, b in [(8, 0), (3, 5), (0, 0)]:
            exact = factorial(a) * factorial(b) / factorial(a + b + 2)
            assert rule.weights @ (xi**a * eta**b) == pytest.approx(exact, rel=1e-12)


def test_rule_lookup_picks_the_cheapest_sufficient_rule():
    assert triangle_rule(3).degree == 4
    assert [triangle_rule(d).n_points for d in (1, 2, 4, 5, 6, 7, 8)] == [1, 3, 6, 7, 12, 13, 16]
    with pytest.raises(ParameterError, match="available"):
        triangle_rule(9)


def test_gauss_legendre_on_unit_interval():
    u, w = gauss_legendre(5)
    for k in range(10):
        assert w @ u**k == pytest.approx(1 / (k + 1), rel=EXACT)


# ------------------------------------------------------------------------ reference moments
def _radial(R, d):
    """∫_0^R ρ^a (ρ² + d²)^(−b/2) dρ for the (a, b) the Stokeslet times a linear density needs."""
    r = np.hypot(R, d)
    if d == 0.0:
        return {(1, 1): R, (2, 1): R * R / 2, (1, 3): 0.0, (2, 3): 0.0, (3, 3): R, (4, 3): R * R / 2}
    L = np.log((R + r) / d)
    return {(1, 1): r - d, (2, 1): R * r / 2 - d * d / 2 * L, (1, 3): 1 / d - 1 / r, (2, 3): L - R / r,
            (3, 3): r + d * d / r - 2 * d, (4, 3): R * r / 2 - 1.5 * d * d * L + d * d * R / r}  # fmt: skip


def semi_analytic_moments(x, v):
    """``∫_T G(x − y) φ_k(y) dS_y``, shape (3, 3, 3): polar coordinates about the projection p of x,
    signed sub-triangles (p, v_k, v_k+1), ρ-integrals in closed form, the angle by quad_vec."""
    e1, e2 = v[1] - v[0], v[2] - v[0]
    n = np.cross(e1, e2)
    n /= np.linalg.norm(n)
    d = float((x - v[0]) @ n)
    p = x - d * n
    t1 = e1 / np.linalg.norm(e1)
    basis = np.c_[t1, np.cross(n, t1)]  # in-plane (3, 2)
    coef = np.linalg.solve(np.array([[1.0, *((v[k] - p) @ basis)] for k in range(3)]), np.eye(3))
    total = np.zeros((3, 3, 3))
    for k in range(3):
        a, b = (v[k] - p) @ basis, (v[(k + 1) % 3] - p) @ basis
        ab = b - a
        nrm = np.array([ab[1], -ab[0]]) / np.linalg.norm(ab)
        hd = abs(nrm @ a)  # distance from p to the edge line
        if hd < 1e-15:
            continue
        nrm = nrm if nrm @ a > 0 else -nrm
        th_a = np.arctan2(a[1], a[0])
        sweep = (np.arctan2(b[1], b[0]) - th_a + np.pi) % (2 * np.pi) - np.pi

        def F(th, hd=hd, nrm=nrm):
            e = np.array([np.cos(th), np.sin(th)])
            I = _radial(hd / (e @ nrm), abs(d))
            e3 = basis @ e
            out = np.empty((3, 3, 3))
            for kk in range(3):  # φ = c0 + c1 ρ along the ray
                c0, c1 = coef[0, kk], coef[1:, kk] @ e
                out[kk] = ((c0 * I[1, 1] + c1 * I[2, 1]) * np.eye(3)
                           + (c0 * I[3, 3] + c1 * I[4, 3]) * np.outer(e3, e3)
                           + d * d * (c0 * I[1, 3] + c1 * I[2, 3]) * np.outer(n, n)
                           - d * (c0 * I[2, 3] + c1 * I[3, 3]) * (np.outer(n, e3) + np.outer(e3, n)))  # fmt: skip
            return out.ravel()

        total += quad_vec(F, th_a, th_a + sweep, epsabs=0, epsrel=1e-13, limit=400)[0].reshape(3, 3, 3)
    return total


def rule_moments(x, v, points, weights):
    """``Σ_q 2A w_q φ_k G(x − y_q)`` for one pair, shape (3, 3, 3)."""
    e1, e2 = v[1] - v[0], v[2] - v[0]
    y = v[0] + points[:, :1] * e1 + points[:, 1:] * e2
    hats = np.c_[1 - points.sum(axis=1), points]
    two_area = np.linalg.norm(np.cross(e1, e2))
    return np.einsum("q,qk,qab->kab", two_area * weights, hats, kernels.stokeslet_r(x - y))


def test_semi_analytic_reference_matches_a_regular_rule_far_away():
    x = TRIANGLE.mean(axis=0) + np.array([3.0, -2.0, 4.0])
    r = triangle_rule(8)
    ref = semi_analytic_moments(x, TRIANGLE)
    assert np.allclose(rule_moments(x, TRIANGLE, r.points, r.weights), ref, rtol=1e-9)


# ------------------------------------------------------------------- singular: Duffy rule
DUFFY_TOL = {(1, 4): 2e-4, (1, 8): 2e-8, (2, 8): 2e-8, (2, 12): 2e-12}  # measured 1.1e-4, 9e-9, 9e-9, 7e-13


@pytest.mark.parametrize("sizes", sorted(DUFFY_TOL))
def test_duffy_rule_for_a_target_at_a_vertex(sizes):
    rule = duffy_rule(*sizes)
    assert rule.weights.sum() == pytest.approx(0.5, rel=EXACT)
    for k in range(3):  # target at each vertex in turn, vertices rotated so that it comes first
        v = np.roll(TRIANGLE, -k, axis=0)
        ref = semi_analytic_moments(v[0], v)
        err = np.abs(rule_moments(v[0], v, rule.points, rule.weights) - ref).max() / np.abs(ref).max()
        assert err < DUFFY_TOL[sizes]


def test_duffy_rule_is_exact_in_the_radial_direction():
    # the moments do not change when radial points are added: s·G(s w) is constant in s and the
    # hats are linear, so one radial point is exact (the error left is the angular one)
    v = TRIANGLE
    m1, m3 = (rule_moments(v[0], v, r.points, r.weights) for r in (duffy_rule(1, 12), duffy_rule(3, 12)))
    assert np.allclose(m1, m3, rtol=1e-14, atol=1e-14 * np.abs(m3).max())


# ------------------------------------------------------------- near-singular: polar sinh rule
_E1, _E2 = TRIANGLE[1] - TRIANGLE[0], TRIANGLE[2] - TRIANGLE[0]
_NORMAL = np.cross(_E1, _E2) / np.linalg.norm(np.cross(_E1, _E2))
FOOTS = {  # where the target's projection lies
    "centroid": TRIANGLE.mean(axis=0),
    "1% of h from an edge": TRIANGLE[0] + 0.5 * _E1 + 0.01 * _E2,
    "1% of h from a vertex": TRIANGLE[0] + 0.01 * _E1 + 0.01 * _E2,
    "on an edge": TRIANGLE[0] + 0.5 * _E1,
    "on a vertex": TRIANGLE[1],
    "outside, 0.3% of h": TRIANGLE[0] + 0.6 * _E1 - 0.003 * _E2,
    "outside, 10% of h": TRIANGLE[0] + 0.6 * _E1 - 0.1 * _E2,
}
HEIGHTS = [1.0, 1e-1, 1e-2, 1e-3, 1e-4, 0.0, -1e-2]  # over h ≈ 1 (the sign: either side)
POLAR_TOL = {  # relative to the largest moment; worst measured over FOOTS × HEIGHTS
    8: 5e-5,  # measured 3.3e-5 (at D/h = 1e-4; 2.0e-6 for D/h ≥ 1e-3)
    12: 1e-8,  # measured 4.4e-9
}


@pytest.fixture(scope="module")
def near_references():
    return {(f, d): semi_analytic_moments(FOOTS[f] + d * _NORMAL, TRIANGLE) for f in FOOTS for d in HEIGHTS}


@pytest.mark.parametrize("n", sorted(POLAR_TOL))
def test_polar_sinh_rule_accuracy_down_to_1e_minus_4_of_the_element_size(n, near_references):
    errors = {}
    for (foot, d), ref in near_references.items():
        x = FOOTS[foot] + d * _NORMAL
        pts, w = polar_sinh_rule(x[None], TRIANGLE[None], n_radial=n, n_angular=n)
        assert pts.shape == (1, 6 * n * n, 2) and w.sum() == pytest.approx(0.5, rel=POLAR_TOL[n])
        errors[foot, d] = np.abs(rule_moments(x, TRIANGLE, pts[0], w[0]) - ref).max() / np.abs(ref).max()
    worst = max(errors, key=errors.get)
    assert errors[worst] < POLAR_TOL[n], (worst, errors[worst])


def test_polar_rule_is_what_near_pairs_need(near_references):
    # the regular 16-point rule is wrong by O(1) for a target 1e−3 h above the triangle, the polar
    # rule is not: the need for the near-singular treatment, per element
    x = FOOTS["centroid"] + 1e-3 * _NORMAL
    ref = near_references["centroid", 1e-3]
    r = triangle_rule(8)
    assert np.abs(rule_moments(x, TRIANGLE, r.points, r.weights) - ref).max() / np.abs(ref).max() > 0.1
    pts, w = polar_sinh_rule(x[None], TRIANGLE[None])
    assert np.abs(rule_moments(x, TRIANGLE, pts[0], w[0]) - ref).max() / np.abs(ref).max() < 1e-5


@pytest.mark.parametrize("height", [1e-6, 1e-8, 1e-10])
def test_one_more_point_per_decade_keeps_the_polar_rule_accurate_in_very_thin_films(height):
    n = 8 + int(np.ceil(np.log10(1e-3 / height)))  # what operators._extra_points does
    for foot in ("1% of h from an edge", "on a vertex"):
        x = FOOTS[foot] + height * _NORMAL
        ref = semi_analytic_moments(x, TRIANGLE)
        m = _numba.polar_moments(x[None], TRIANGLE[None], n_radial=n, n_angular=n)[0]
        assert np.abs(m - ref).max() / np.abs(ref).max() < 3e-6  # measured ≤ 1.4e-6


# the rule the operator picks for each pair, end to end: a mesh of one triangle, targets above the
# feet at heights D/h from 0.75 (the mid Gauss rule) through the subdivided rules (0.4, 0.2) and the
# polar rule (0.05 down to 1e-13) to the triangle itself (polar rule, or Duffy on a vertex)
OPERATOR_HEIGHTS = [0.75, -0.4, 0.2, -0.05, 1e-3, -1e-7, 1e-13, 0.0]
OPERATOR_TOL = 2e-5  # relative to the largest moment of the pair; measured 9.9e-6 (at D/h = 0.75)


@pytest.fixture(scope="module")
def operator_references():
    h = max(np.linalg.norm(TRIANGLE - np.roll(TRIANGLE, 1, axis=0), axis=1))
    x = np.array([FOOTS[f] + d * h * _NORMAL for f in FOOTS for d in OPERATOR_HEIGHTS])
    return x, np.array([semi_analytic_moments(p, TRIANGLE) for p in x])


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_operator_rules_are_accurate_at_every_distance(backend, operator_references):
    x, ref = operator_references
    mesh = ck.SurfaceMesh(TRIANGLE, [[0, 1, 2]])
    A = single_layer_matrix(mesh, x, backend=backend) * 8 * np.pi  # (3n, 9): the moments
    got = A.reshape(len(x), 3, 3, 3).transpose(0, 2, 1, 3)  # (target, node, a, b)
    err = np.abs(got - ref).max(axis=(1, 2, 3)) / np.abs(ref).max(axis=(1, 2, 3))
    assert err.max() < OPERATOR_TOL, (x[np.argmax(err)], err.max())
    # and the polar rule sizes behind it: one more radial point per decade below D/h = 0.3
    n_radial, n_angular = SingleLayerQuadrature().polar_points([0.5, 0.2, 0.05, 1e-3, 1e-13, 0.0])
    assert list(n_radial) == [5, 6, 6, 8, 17, 7] and list(n_angular) == [4, 4, 6, 8, 17, 7]


@pytest.mark.parametrize("sizes", [(8, 8), (6, 4)])
def test_numba_polar_moments_match_the_numpy_rule(sizes):
    P = 64
    v = TRIANGLE[None] + 0.2 * RNG.normal(size=(P, 3, 3))
    x = v.mean(axis=1) + RNG.normal(size=(P, 3)) * np.logspace(-6, 0, P)[:, None]
    x[:4] = v[:4, 0]  # targets on a vertex
    nr, na = sizes
    rules = [polar_sinh_rule(x[p : p + 1], v[p : p + 1], n_radial=nr, n_angular=na) for p in range(P)]
    ref = np.array([rule_moments(x[p], v[p], pts[0], w[0]) for p, (pts, w) in enumerate(rules)])
    got = _numba.polar_moments(x, v, n_radial=nr, n_angular=na)
    scale = np.abs(ref).max(axis=(1, 2, 3))[:, None, None, None]
    assert np.all(np.abs(got - ref) <= 1e-12 * scale)
    # the fixed-rule moments, one rule for all pairs and one rule per pair (targets at D ~ h: the
    # rounding of a regular rule's terms near a target would swamp the comparison)
    x = v.mean(axis=1) + 0.5 * RNG.normal(size=(P, 3))
    r = subdivided_rule(8, 1)
    ref = np.array([rule_moments(x[p], v[p], r.points, r.weights) for p in range(P)])
    scale = np.abs(ref).max()
    assert np.allclose(
        _numba.pair_moments(x, v, r.points[None], r.weights[None]), ref, rtol=0, atol=1e-12 * scale
    )
    pts, w = np.stack([a[0][0] for a in rules]), np.stack([a[1][0] for a in rules])
    ref = np.array([rule_moments(x[p], v[p], pts[p], w[p]) for p in range(P)])
    assert np.allclose(_numba.pair_moments(x, v, pts, w), ref, rtol=0, atol=1e-12 * np.abs(ref).max())


def test_distance_to_triangle():
    foot, D = distance_to_triangle(
        np.array([TRIANGLE.mean(0) + 0.3 * _NORMAL, TRIANGLE[1] + [1.0, 0, 0], TRIANGLE[0] - 0.2 * _NORMAL]),
        np.repeat(TRIANGLE[None], 3, axis=0),
    )[::-1]
    assert np.allclose(D[[0, 2]], [0.3, 0.2], rtol=EXACT)
    assert D[1] > 0.0 and D[1] <= 1.0
    assert np.allclose(foot.sum(axis=1), 1.0) and np.all(foot >= 0)
    assert np.allclose(foot[0], 1 / 3) and np.allclose(foot[2], [1, 0, 0])
