"""Axisymmetric membrane mechanics (capsulekit.axisym.membrane, wrinkling), for every registered law.

References: Laplace's law on an inflated sphere, the 3D finite-element load of the same deformation
(capsulekit.fem.membrane_load on a fine icosphere: an independent discretisation), the finite-difference
variation of the Helfrich energy, and the definition of the tension-field state.
"""

import numpy as np
import pytest

import capsulekit as ck
from capsulekit.axisym.membrane import bending_load, membrane_state
from capsulekit.axisym.meridian import Meridian, MeridianBasis, sphere_nodes, uniform_theta
from capsulekit.axisym.wrinkling import natural_width, relaxed_tensions
from capsulekit.fem import membrane_load as fem_load
from capsulekit.fem.kinematics import reference_configuration

LAWS = ck.available_laws()
FEM_RTOL = 0.03  # q·n against 2562-node P1 elements, binned over the polar angle (measured 0.5 %)
LAPLACE_RTOL = 2e-3  # 33 nonuniform nodes, interior (polar angle in [π/4, 3π/4]), O(h²): measured 8e-4


def nonuniform_theta(n: int) -> np.ndarray:
    t = uniform_theta(n)
    return t + 0.15 * np.sin(2 * t) * t[1]


def laplace_error(law, n: int, inflation: float = 1.2, interior: bool = True) -> float:
    """Largest |q − (2τ/a) n| / (2τ/a) over the nodes (``interior``: polar angle in [π/4, 3π/4])."""
    b = MeridianBasis(nonuniform_theta(n))
    ref, cur = Meridian(b, sphere_nodes(b.theta, 1.0)), Meridian(b, sphere_nodes(b.theta, inflation))
    s = membrane_state(law, ref, cur)
    exact = 2 * float(np.asarray(law.tensions(inflation, inflation)[0])) / inflation
    error = np.hypot(s.load_normal / exact - 1, s.load_tangential / exact)
    keep = (b.theta >= np.pi / 4) & (b.theta <= 3 * np.pi / 4) if interior else slice(None)
    return float(error[keep].max())


@pytest.mark.parametrize("name", LAWS)
def test_rest_state_is_load_free_for_every_law(name):
    law = ck.get_law(name)
    b = MeridianBasis(uniform_theta(17))
    ref = Meridian(b, sphere_nodes(b.theta, 0.8))
    s = membrane_state(law, ref, ref)
    assert np.allclose(s.stretch_meridional, 1.0, atol=1e-12) and np.allclose(s.stretch_azimuthal, 1.0, atol=1e-12)
    assert np.abs(s.load).max() < 1e-12


@pytest.mark.parametrize("name", LAWS)
def test_laplace_law_on_an_inflated_sphere_for_every_law(name):
    assert laplace_error(ck.get_law(name), 33) < LAPLACE_RTOL


def test_laplace_law_converges_at_second_order_for_two_laws():
    ns = (17, 33, 65, 129)
    h = [np.pi / (n - 1) for n in ns]
    for law in (ck.get_law("nh"), ck.get_law("sk", C=1)):
        errors = [laplace_error(law, n) for n in ns]
        rate = np.polyfit(np.log(h), np.log(errors), 1)[0]
        assert rate > 1.7  # O(h²) away from the axis: measured 1.78 over 17–129 nodes, 1.92 over the last pair
        # at the nodes next to the poles the tangential error is h/4 (the 1/r of the hoop balance):
        # first order there, as P1 elements at an axis; the normal component stays exact on a sphere
        everywhere = [laplace_error(law, n, interior=False) for n in ns]
        assert np.polyfit(np.log(h), np.log(everywhere), 1)[0] > 0.9
        assert everywhere[-1] < 0.3 * h[-1]


@pytest.mark.parametrize("name", ["nh", "sk"])
def test_prolate_spheroid_load_matches_3d_finite_elements(name):
    law = ck.get_law(name)
    axial, equatorial = 1.3, 0.85
    mesh = ck.icosphere(4)
    p = mesh.points
    q3 = fem_load(law, reference_configuration(mesh), p * [equatorial, equatorial, axial])
    theta0 = np.arccos(np.clip(p[:, 2], -1.0, 1.0))
    b = MeridianBasis(uniform_theta(65))
    ref = Meridian(b, sphere_nodes(b.theta, 1.0))
    cur = Meridian(b, sphere_nodes(b.theta, 1.0) * [axial, equatorial])
    s = membrane_state(law, ref, cur)
    # axisymmetric load and normal at each 3D node's material point
    qz, qr = b.even(theta0) @ s.load[:, 0], b.odd(theta0) @ s.load[:, 1]
    d1 = cur.evaluate(theta0, 1)
    normal = np.stack([d1[:, 1], -d1[:, 0]], axis=1) / np.hypot(d1[:, 0], d1[:, 1])[:, None]
    phi = np.arctan2(p[:, 1], p[:, 0])
    q3z, q3r = q3[:, 2], q3[:, 0] * np.cos(phi) + q3[:, 1] * np.sin(phi)
    qn_axi = qz * normal[:, 0] + qr * normal[:, 1]
    qn_fem = q3z * normal[:, 0] + q3r * normal[:, 1]
    bins = np.digitize(theta0, np.linspace(0.0, np.pi, 13))
    diff = [np.mean(qn_fem[bins == k] - qn_axi[bins == k]) for k in range(1, 13)]
    assert np.abs(diff).max() < FEM_RTOL * np.abs(qn_axi).max()


def test_bending_load_is_the_variation_of_the_helfrich_energy():
    b = MeridianBasis(uniform_theta(65))
    base = np.stack([1.2 * np.cos(b.theta), 0.8 * np.sin(b.theta) * (1 + 0.2 * np.cos(b.theta))], axis=1)
    m = Meridian(b, base)
    s = membrane_state(ck.get_law("nh"), m, m)
    qb = bending_load(m, (s.curvature_meridional, s.curvature_azimuthal), 1.0)

    def energy(shape: Meridian) -> float:  # 2 ∮ H² dA, spline curvatures on a fine rule
        t, w = (v.ravel() for v in b.level(2))
        x, d1, d2 = shape.evaluate(t), shape.evaluate(t, 1), shape.evaluate(t, 2)
        speed = np.hypot(d1[:, 0], d1[:, 1])
        H = 0.5 * ((d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / speed**3 - d1[:, 0] / (x[:, 1] * speed))
        return float(2.0 * np.sum(w * H**2 * 2 * np.pi * x[:, 1] * speed))

    zeta = np.cos(2 * b.theta) + 0.5
    eps = 1e-5
    dE = (energy(m.with_nodes(base + eps * zeta[:, None] * m.normals))
          - energy(m.with_nodes(base - eps * zeta[:, None] * m.normals))) / (2 * eps)
    x, w = m.panel_points(0)
    work = np.sum(w * (b.level_matrices(0)[0] @ (qb * zeta)) * 2 * np.pi * x[..., 1])
    assert abs(work / dE - 1) < 1e-3  # measured 3.2e-4 at 65 nodes, O(h²)
    sph = Meridian(b, sphere_nodes(b.theta, 0.7))  # every sphere is bending-free
    s = membrane_state(ck.get_law("nh"), sph, sph)
    assert np.abs(bending_load(sph, (s.curvature_meridional, s.curvature_azimuthal), 1.0)).max() < 1e-3


@pytest.mark.parametrize("name", LAWS)
def test_tension_field_state_for_every_law(name):
    law = ck.get_law(name)
    l1 = np.array([1.2, 1.1, 1.05, 0.9, 1.3])
    l2 = np.array([1.1, 0.6, 0.8, 0.85, 1.0])
    t1, t2 = relaxed_tensions(law, l1, l2)
    r1, r2 = law.tensions(l1, l2)
    taut = (np.asarray(r1) >= 0) & (np.asarray(r2) >= 0)
    assert np.allclose(t1[taut], np.asarray(r1)[taut]) and np.allclose(t2[taut], np.asarray(r2)[taut])
    assert np.all(t1 >= 0) and np.all(t2 >= 0)
    stretched = np.linspace(1.0, 2.0, 11)  # the bisection bracket [λ2, 1] holds: τ2(λ1 ≥ 1, 1) ≥ 0
    assert np.all(np.asarray(law.tensions(stretched, 1.0)[1]) >= -1e-12)
    assert np.all(np.asarray(law.tensions(1.0, stretched)[0]) >= -1e-12)
    w = natural_width(law, np.array([1.1, 1.3]), np.array([0.6, 0.7]))
    assert np.allclose(law.tensions(np.array([1.1, 1.3]), w)[1], 0.0, atol=1e-10)
    assert t2[1] == 0.0 and t1[1] > 0.0 and t1[3] == 0.0 and t2[3] == 0.0  # wrinkled; slack
