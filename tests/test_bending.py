"""Helfrich bending on P1 triangles (capsulekit.fem.bending): exact gradient, invariances, the sphere,
and convergence to the axisymmetric solver's continuous load on the same shape."""

import numpy as np
import pytest

import capsulekit as ck
from capsulekit.axisym.membrane import bending_load as axisymmetric_bending_load
from capsulekit.axisym.membrane import membrane_state
from capsulekit.axisym.meridian import Meridian, MeridianBasis, uniform_theta
from capsulekit.axisym.surface import on_icosphere
from capsulekit.bem.operators import single_layer_apply
from capsulekit.errors import MeshError, ParameterError
from capsulekit.fem import bending_energy, bending_forces, bending_load
from capsulekit.fem.bending import mean_curvature_normals
from capsulekit.flow import CapsuleFlow


def perturbed_sphere(level: int = 2, seed: int = 1) -> ck.SurfaceMesh:
    rng = np.random.default_rng(seed)
    m = ck.icosphere(level)
    p = m.points * (1 + 0.05 * rng.standard_normal((m.n_points, 1))) + 0.02 * rng.standard_normal(m.points.shape)
    return m.with_points(p)


def test_forces_are_the_exact_negative_gradient_of_the_energy():
    m = perturbed_sphere()
    F = bending_forces(m.points, m.triangles, 0.7)
    rng = np.random.default_rng(2)
    eps = 1e-6
    for _ in range(3):
        v = rng.standard_normal(m.points.shape)
        dE = (bending_energy(m.points + eps * v, m.triangles, 0.7)
              - bending_energy(m.points - eps * v, m.triangles, 0.7)) / (2 * eps)
        assert abs(-np.sum(F * v) / dE - 1) < 1e-6  # central differences: measured 3e-10


def test_with_a_spontaneous_curvature_the_forces_are_still_the_exact_gradient():
    m = perturbed_sphere()
    F = bending_forces(m.points, m.triangles, 0.7, 1.3)
    rng = np.random.default_rng(3)
    eps = 1e-6
    for _ in range(3):
        v = rng.standard_normal(m.points.shape)
        dE = (bending_energy(m.points + eps * v, m.triangles, 0.7, 1.3)
              - bending_energy(m.points - eps * v, m.triangles, 0.7, 1.3)) / (2 * eps)
        assert abs(-np.sum(F * v) / dE - 1) < 1e-6


def test_with_a_spontaneous_curvature_only_its_own_sphere_is_free_and_others_feel_a_pressure():
    """H₀ = 1/R₀: zero energy and load on the sphere of radius R₀; on radius R the uniform normal load
    −4 k_b H₀ (1/R − H₀)/R (from E = 8π k_b (1 − H₀R)², dE/dR = 4πR² q_n); H₀ = 0: every sphere free."""
    for radius, H0 in ((0.8, 1 / 0.8), (1.0, 1 / 0.8), (0.8, 0.0)):
        m = ck.icosphere(4, radius=radius)
        q = bending_load(m.points, m.triangles, 0.5, H0)
        qn = np.einsum("ij,ij->i", q, m.vertex_normals)
        expected = -4 * 0.5 * H0 * (1 / radius - H0) / radius
        # the median: the nodal load of an energy gradient carries mesh-scale noise (module docstring);
        # measured at 2562 nodes -3e-4 (own sphere), 0.6246 for 0.625, 2.6e-3 (H₀ = 0) against k_b/R² = 0.78
        assert np.median(qn) == pytest.approx(expected, abs=5e-3 * 0.5 / radius**2)
        assert bending_energy(m.points, m.triangles, 0.5, H0) == pytest.approx(
            8 * np.pi * 0.5 * (1 - H0 * radius) ** 2 if H0 else 8 * np.pi * 0.5, abs=0.02)


def test_the_energy_is_invariant_under_rigid_motions_and_scaling():
    m = perturbed_sphere()
    x, T = m.points, m.triangles
    F = bending_forces(x, T, 1.0)
    scale = np.abs(F).max()
    assert np.abs(F.sum(axis=0)).max() < 1e-12 * scale * len(x)  # translations
    assert np.abs(np.cross(x, F).sum(axis=0)).max() < 1e-12 * scale * len(x)  # rotations
    assert abs(np.sum(F * x)) < 1e-12 * scale * len(x)  # degree 0 in x: Euler, ∇E·x = 0
    assert bending_energy(2.5 * x, T, 1.0) == pytest.approx(bending_energy(x, T, 1.0), rel=1e-12)


def test_sphere_energy_is_8_pi_kb_at_second_order_and_voronoi_curvature_converges():
    levels = (2, 3, 4)
    errors, h_errors = [], []
    for level in levels:
        m = ck.icosphere(level, radius=0.8)
        errors.append(abs(bending_energy(m.points, m.triangles, 1.0) / (8 * np.pi) - 1))
        g, areas = mean_curvature_normals(m.points, m.triangles)
        h_errors.append(np.abs(0.8 * np.linalg.norm(g, axis=1) / (2 * areas) - 1).max())
    order = np.polyfit(np.log(2.0 ** -np.array(levels)), np.log(errors), 1)[0]
    assert 1.8 < order < 2.2  # measured 2.0 (1.9e-2, 4.7e-3, 1.2e-3)
    assert max(h_errors) < 2e-4 and h_errors[-1] < h_errors[0] / 10  # measured 1.4e-4 → 8.7e-6


def axisymmetric_shape(n: int = 129, H0: float = 0.0) -> tuple[Meridian, np.ndarray]:
    """An egg-shaped meridian and its continuous Helfrich load (q_z, q_r) for k_b = 1."""
    b = MeridianBasis(uniform_theta(n))
    m = Meridian(b, np.stack([1.2 * np.cos(b.theta), 0.8 * np.sin(b.theta) * (1 + 0.2 * np.cos(b.theta))], axis=1))
    s = membrane_state(ck.get_law("nh"), m, m)
    qn = axisymmetric_bending_load(m, (s.curvature_meridional, s.curvature_azimuthal), 1.0, H0)
    return m, qn[:, None] * m.normals


@pytest.mark.parametrize("H0", [0.0, 1.0])
def test_virtual_work_converges_to_the_axisymmetric_load_at_second_order(H0):
    """On the same smooth shape, Σ_i q_i·v_i A_i of the mesh against the continuous load's, for a
    normal and a tangential-and-normal test field, without and with a spontaneous curvature (the two
    solvers' formulas are independent: an energy gradient on the mesh, the shape equation on the
    meridian). Pointwise the nodal load of an energy gradient is noisy at the mesh scale (as any
    discrete Willmore force on a non-uniform mesh); its work converges."""
    meridian, load = axisymmetric_shape(H0=H0)
    levels, errors = (2, 3, 4), []
    for level in levels:
        mesh, reference = on_icosphere(meridian, level, load)
        q = bending_load(mesh.points, mesh.triangles, 1.0, H0)
        theta = np.arccos(np.clip(ck.icosphere(level).points[:, 2], -1, 1))
        p, A = mesh.points, mesh.vertex_areas[:, None]
        for v in ((np.cos(2 * theta) + 0.5)[:, None] * mesh.vertex_normals,
                  np.stack([p[:, 0] ** 2, p[:, 1] * p[:, 2], np.zeros(len(p))], axis=1)):
            errors.append(abs(np.sum(q * v * A) / np.sum(reference * v * A) - 1))
    errors = np.reshape(errors, (len(levels), 2))
    assert np.all(errors[-1] < 0.015)  # measured 1.2e-2 and 8.0e-3 at 2562 nodes
    orders = np.polyfit(np.log(2.0 ** -np.array(levels)), np.log(errors), 1)[0]
    assert np.all(orders > 1.8)  # measured 1.9–2.0


def test_a_node_with_a_negative_voronoi_area_is_refused():
    x = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.5, 0.05, 0.0]])  # obtuse at node 2 (169°)
    with pytest.raises(MeshError, match="Voronoi"):
        bending_energy(x, np.array([[0, 1, 2]]), 1.0)


def test_bending_dissipates_through_the_fluid():
    """With no imposed flow the membrane's energy can only decrease: dE/dt = Σ ∂E/∂x_i·u_i =
    −(1/μ) ∫ q·S[q] dA < 0 for the velocity the load induces (a wrong sign of q would give > 0)."""
    m = perturbed_sphere()
    q = bending_load(m.points, m.triangles, 1.0)
    u = -single_layer_apply(m, q)
    power = np.sum(-bending_forces(m.points, m.triangles, 1.0) * u)
    assert power < 0


def test_capsule_flow_adds_the_bending_load_and_simulation_checks_it():
    m = perturbed_sphere()
    ref = ck.fem.reference_configuration(ck.icosphere(2))
    common = {"law": ck.get_law("nh"), "reference": ref, "triangles": m.triangles,
              "undisturbed": ck.SimpleShear(), "capillary_number": 0.1}
    q0 = CapsuleFlow(**common).load(m.points)
    q1 = CapsuleFlow(**common, bending_modulus=0.3).load(m.points)
    assert np.allclose(q1 - q0, bending_load(m.points, m.triangles, 0.3), rtol=1e-12, atol=1e-12)
    with pytest.raises(ParameterError, match="bending modulus"):
        ck.Simulation(ck.get_law("nh"), ck.SquareChannel(), 0.9, 0.05, bending_modulus=-1.0)


def test_the_bending_reference_sphere_sets_the_spontaneous_curvature_of_the_stress_free_sphere_in_both_solvers():
    from capsulekit.axisym import AxisymmetricSolver

    sim = ck.Simulation(law=ck.get_law("nh"), flow=ck.SimpleShear(), size_ratio=1.0, capillary_number=0.05,
                        nodes=162, bending_modulus=0.01, bending_reference="sphere", prestress=0.05)
    flow = sim.capsule_flow()
    assert flow.spontaneous_curvature == pytest.approx(1.05)  # 1/a₀, a₀ = a/(1+α)
    assert sim.description()["bending_reference"] == "sphere"
    tube = ck.Simulation(law=ck.get_law("nh"), flow=ck.CircularChannel(), size_ratio=0.8, capillary_number=0.05,
                         nodes=17, bending_modulus=0.01, bending_reference="sphere", solver=AxisymmetricSolver(),
                         criteria=ck.StopCriteria(max_time=0.01))
    assert tube.run().flow.spontaneous_curvature == pytest.approx(1 / 0.8)
    with pytest.raises(ParameterError, match="bending reference"):
        ck.Simulation(law=ck.get_law("nh"), flow=ck.SquareChannel(), size_ratio=0.8, capillary_number=0.05,
                      bending_reference="curved")
