"""Prestress (osmotic inflation, capsulekit.laws.prestress) in both solvers: at rest the inflated
capsule carries its law's isotropic tension, is loaded by Laplace's overpressure and does not move."""

from __future__ import annotations

import numpy as np
import pytest

import capsulekit as ck
from capsulekit.axisym import AxisymmetricSolver
from capsulekit.axisym.membrane import membrane_state as meridian_state
from capsulekit.axisym.meridian import Meridian, MeridianBasis, sphere_nodes, uniform_theta
from capsulekit.errors import ParameterError
from capsulekit.fem import membrane_state
from capsulekit.laws.prestress import rest_pressure, rest_tension

CLOSED_FORMS = {  # isotropic tension at stretch λ (paper eqs. 11, 12 with λ1 = λ2)
    "nh": lambda lam: 1.0 - lam**-6,
    "sk": lambda lam: lam**2 - 1.0 + lam**2 * (lam**4 - 1.0),  # C = 1
}


@pytest.mark.parametrize("law", ["nh", "sk"])
@pytest.mark.parametrize("alpha", [0.02, 0.05])
def test_the_rest_tension_is_the_laws_closed_form(law, alpha):
    assert rest_tension(ck.get_law(law), alpha) == pytest.approx(CLOSED_FORMS[law](1 + alpha), rel=1e-12)


@pytest.mark.parametrize("law", ["nh", "sk"])
def test_a_prestressed_3d_capsule_at_rest_has_the_closed_form_tension_and_does_not_move(law):
    alpha, a, ca = 0.05, 0.8, 0.05
    sim = ck.Simulation(law=ck.get_law(law), flow=ck.SquareChannel(), size_ratio=a, capillary_number=ca,
                        nodes=642, prestress=alpha)
    rest, reference = sim.rest_mesh(), sim.reference_mesh()
    assert np.allclose(np.linalg.norm(reference.points, axis=1), a / (1 + alpha))
    assert np.array_equal(sim.initial_mesh().points, rest.points)  # the run starts inflated
    flow = sim.capsule_flow()
    state = membrane_state(flow.law, flow.reference, rest.points)
    assert np.allclose(state.stretches, 1 + alpha, rtol=1e-12)
    assert np.allclose(state.tensions, CLOSED_FORMS[law](1 + alpha), rtol=1e-10)
    q = flow.load(rest.points)
    normal_load = np.einsum("ij,ij->i", q, rest.vertex_normals)  # the membrane's load on the fluid: outward
    dp = rest_pressure(flow.law, alpha, a)
    assert np.median(normal_load) == pytest.approx(dp, rel=0.01)
    u = flow.disturbance(rest.points, q)  # the channel wall included, no imposed flow
    scale = dp * a / flow.viscosity  # the velocity such a load would drive were it not uniform
    assert np.abs(u).max() < 2e-3 * scale  # measured 1.7e-3 at 642 nodes, 8.7e-4 at 2562 (the P1 error, ~h)
    unloaded = ck.Simulation(law=ck.get_law(law), flow=ck.SquareChannel(), size_ratio=a, capillary_number=ca,
                             nodes=642).capsule_flow()
    assert np.abs(unloaded.load(rest.points)).max() < 1e-12


@pytest.mark.parametrize("law", ["nh", "sk"])
def test_a_prestressed_meridian_at_rest_has_the_closed_form_tension_and_does_not_move(law):
    from capsulekit.axisym.flow import AxisymmetricFlow
    from capsulekit.axisym.wall import TubeWall

    alpha, a, ca = 0.05, 0.8, 0.05
    basis = MeridianBasis(uniform_theta(33))
    rest = Meridian(basis, sphere_nodes(basis.theta, a))
    reference = Meridian(basis, sphere_nodes(basis.theta, a / (1 + alpha)))
    state = meridian_state(ck.get_law(law), reference, rest)
    closed = CLOSED_FORMS[law](1 + alpha)
    assert np.allclose(state.tension_meridional, closed, rtol=1e-6)
    assert np.allclose(state.tension_azimuthal, closed, rtol=1e-6)
    dp = rest_pressure(ck.get_law(law), alpha, a)
    assert np.allclose(np.abs(state.load_normal), dp, rtol=1e-4)
    errors = []
    for nodes in (33, 65):  # the velocity is the quadrature error of the single layer: it converges to 0
        basis = MeridianBasis(uniform_theta(nodes))
        rest = Meridian(basis, sphere_nodes(basis.theta, a))
        reference = Meridian(basis, sphere_nodes(basis.theta, a / (1 + alpha)))
        flow = AxisymmetricFlow(law=ck.get_law(law), reference=reference, capillary_number=ca, wall=TubeWall())
        u = flow.disturbance(rest.nodes, flow.load(rest.nodes))
        errors.append(np.abs(u).max() / (dp * a / flow.viscosity))
    assert errors[0] < 3e-4 and errors[1] < errors[0] / 3  # measured 2.5e-4 and 6.7e-5 (h²)


def test_the_axisymmetric_run_starts_inflated_from_the_stress_free_reference():
    result = ck.Simulation(law=ck.get_law("nh"), flow=ck.CircularChannel(), size_ratio=0.8, capillary_number=0.05,
                           nodes=17, prestress=0.05, solver=AxisymmetricSolver(),
                           criteria=ck.StopCriteria(max_time=0.05, min_time=1.0)).run()
    assert np.allclose(np.hypot(*result.flow.reference.nodes.T), 0.8 / 1.05)
    assert np.allclose(np.hypot(*result.initial.nodes.T), 0.8)
    assert result.summary()["prestress"] == 0.05


@pytest.mark.parametrize("alpha", [-0.01, 0.6, float("nan")])
def test_a_prestress_outside_its_range_is_refused(alpha):
    with pytest.raises(ParameterError, match="prestress"):
        ck.Simulation(law=ck.get_law("nh"), flow=ck.SquareChannel(), size_ratio=0.8, capillary_number=0.05,
                      prestress=alpha)
