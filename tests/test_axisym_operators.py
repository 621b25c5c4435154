"""Single layer on the spline meridian (capsulekit.axisym.meridian, operators, capsule_layer).

Analytic references: a uniform density f = 3μU/(2a) on a sphere moves it rigidly at U (Stokes' law,
∫_S G dS = (16πa/3) I), outside it gives Stokes' translating-sphere field, and the normal is a null
vector of the single layer of a closed surface.
"""

import numpy as np
import pytest

from capsulekit.axisym.capsule_layer import capsule_panels, capsule_self_weights, capsule_target_weights
from capsulekit.axisym.meridian import Meridian, MeridianBasis, sphere_nodes, uniform_theta
from capsulekit.axisym.operators import layer_weights

GEOMETRY_RTOL = 1e-6  # spline volume and area at 33 nodes (O(h⁴))
NEAR_FIELD_RTOL = 2e-6  # off-surface velocity at 33 nodes, down to a gap of 1e-3 a


def sphere(n: int, a: float = 1.0, *, theta=None) -> Meridian:
    b = MeridianBasis(uniform_theta(n) if theta is None else theta)
    return Meridian(b, sphere_nodes(b.theta, a))


def stokes_error(n: int) -> float:
    m = sphere(n)
    f = np.zeros((n, 2))
    f[:, 0] = 1.5  # 3μU/(2a) with μ = a = U = 1
    u = capsule_self_weights(m).apply(f)
    return float(np.abs(u - [1.0, 0.0]).max())


def test_spline_sphere_geometry():
    m = sphere(33, 0.7)
    assert abs(m.volume / (4 / 3 * np.pi * 0.7**3) - 1) < GEOMETRY_RTOL
    assert abs(m.area / (4 * np.pi * 0.49) - 1) < GEOMETRY_RTOL
    assert abs(m.arc_length / (np.pi * 0.7) - 1) < GEOMETRY_RTOL
    assert abs(m.centroid) < 1e-14
    assert np.allclose(m.normals, m.nodes / 0.7, atol=1e-5)


def test_stokes_law_converges_at_fourth_order():
    ns = (9, 17, 33)
    errors = [stokes_error(n) for n in ns]
    rate = np.polyfit(np.log([np.pi / (n - 1) for n in ns]), np.log(errors), 1)[0]
    assert rate > 3.7  # expected O(h⁴): spline density and geometry, singular panels O(h³) locally
    assert errors[-1] < 5e-7


def test_normal_density_is_a_null_vector_and_matrix_matches_apply():
    m = sphere(33)
    W = capsule_self_weights(m)
    assert np.abs(W.apply(m.normals)).max() < 1e-8
    rng = np.random.default_rng(3)
    f = rng.standard_normal((33, 2))
    assert np.allclose(np.einsum("tajb,jb->ta", W.matrix(), f), W.apply(f), rtol=0, atol=1e-13)


def test_nonuniform_nodes_keep_the_accuracy():
    theta = uniform_theta(33)
    theta = theta + 0.3 * np.sin(2 * theta) * theta[1]
    m = sphere(33, theta=theta)
    f = np.zeros((33, 2))
    f[:, 0] = 1.5
    assert np.abs(capsule_self_weights(m).apply(f) - [1.0, 0.0]).max() < 2e-6


@pytest.mark.parametrize("distance", [1.001, 1.01, 1.1, 2.0])
def test_off_surface_field_is_stokes_translating_sphere(distance):
    m = sphere(33)
    f = np.zeros((33, 2))
    f[:, 0] = 1.5
    angles = np.linspace(0.1, np.pi - 0.1, 7)
    x = distance * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    u = capsule_target_weights(m, x).apply(f)
    z, rho = x[:, 0], x[:, 1]
    r = np.hypot(z, rho)
    exact_z = 0.75 * (1 / r + z**2 / r**3) + 0.25 * (1 / r**3 - 3 * z**2 / r**5)
    exact_r = 0.75 * z * rho / r**3 - 0.75 * z * rho / r**5
    assert np.abs(u[:, 0] - exact_z).max() < NEAR_FIELD_RTOL
    assert np.abs(u[:, 1] - exact_r).max() < NEAR_FIELD_RTOL


def test_numpy_and_numba_backends_give_the_same_operator():
    m = sphere(17)
    panels = capsule_panels(m)
    x = np.array([[0.0, 0.0], [0.3, 1.02], [-1.5, 0.4]])
    A = layer_weights(x, panels, backend="numpy").matrix()
    B = layer_weights(x, panels, backend="numba").matrix()
    assert np.allclose(A, B, rtol=0, atol=1e-12 * np.abs(A).max())
