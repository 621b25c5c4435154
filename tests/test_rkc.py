"""Runge–Kutta–Chebyshev: coefficients, stability interval, accuracy on a stiff linear problem."""

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.linalg import expm

import capsulekit as ck
from capsulekit.dynamics import AdaptiveRK23, StopCriteria
from capsulekit.rkc import RKC2, rkc_coefficients, spectral_radius, stability_bound, stages_for


def stability_polynomial(s, z):
    """R(z) of the scheme applied to y' = λy, z = λΔt, from its own recursion."""
    c = rkc_coefficients(s)
    y0, y_prev = 1.0, 1.0
    y = y0 + c["mut"][1] * z * y0
    for j in range(2, s + 1):
        y_new = (1 - c["mu"][j] - c["nu"][j]) * y0 + c["mu"][j] * y + c["nu"][j] * y_prev \
            + c["mut"][j] * z * y + c["gt"][j] * z * y0
        y_prev, y = y, y_new
    return y


@pytest.mark.parametrize("s", [2, 5, 10, 30])
def test_stability_polynomial_is_second_order_and_bounded_on_the_interval(s):
    z = 1e-3
    assert stability_polynomial(s, z) == pytest.approx(np.exp(z), abs=1e-8)  # 1 + z + z²/2 + O(z³)
    zs = -np.linspace(0, stability_bound(s), 400)
    assert np.all(np.abs([stability_polynomial(s, zz) for zz in zs]) <= 1.0 + 1e-9)
    assert abs(stability_polynomial(s, -1.3 * stability_bound(s))) > 1.0  # and not beyond (the bound is sharp)
    assert stages_for(stability_bound(s) / 1.2 - 1e-9) <= s


def graph_laplacian(mesh):
    e = mesh.edges
    n = mesh.n_points
    A = sp.coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    A = A + A.T
    return (sp.diags(np.asarray(A.sum(axis=1)).ravel()) - A).tocsr()


def test_stiff_linear_relaxation_is_accurate_and_cheap():
    """u = −k L (x − x*) with a graph Laplacian: ρ = k λ_max; RKC takes far fewer evaluations
    than RK23 for the same accuracy and matches the exact solution exp(−k L t)."""
    mesh = ck.icosphere(2)
    L = graph_laplacian(mesh)
    k = 200.0
    target = mesh.points * [1.0, 1.0, 1.3]
    f = lambda x: -k * (L @ (x - target))
    rho, _, _ = spectral_radius(f, mesh.points, f(mesh.points), iterations=30)
    lam_max = float(np.linalg.eigvalsh(L.toarray()).max())
    assert rho == pytest.approx(k * lam_max, rel=0.05)
    criteria = StopCriteria(max_time=0.5, area_tolerance=1e-12, min_time=0.0)
    fast = RKC2(tolerance=1e-4).run(f, mesh, criteria)
    slow = AdaptiveRK23(tolerance=1e-4).run(f, mesh, criteria)
    exact = target + expm(-k * L.toarray() * fast.time) @ (mesh.points - target)
    assert np.abs(fast.points - exact).max() < 1e-3 * mesh.edge_lengths.mean()
    assert fast.velocity_evaluations < 0.5 * slow.velocity_evaluations
