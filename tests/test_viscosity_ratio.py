"""Viscosity ratio λ ≠ 1 (capsulekit.bem.double_layer, CapsuleFlow.second_kind_solve): the double layer
against its closed forms on a sphere, the whole second-kind equation against two exact drop solutions
(Hadamard–Rybczynski's settling drop, a stress-free drop in a straining flow), and the rigid motions
that keep a channel's steady state independent of λ."""

from __future__ import annotations

import json

import numpy as np
import pytest

import capsulekit as ck
from capsulekit.bem.double_layer import double_layer_apply
from capsulekit.errors import ParameterError
from capsulekit.fem import reference_configuration
from capsulekit.flow import CapsuleFlow, centroid_velocity


class Linear:
    """u∞ = E·x (E = 0: still fluid)."""

    def __init__(self, E):
        self.E = np.asarray(E, dtype=float)

    def undisturbed_velocity(self, points):
        return np.asarray(points, dtype=float) @ self.E.T


def drop(sphere, flow, lam, **kwargs):
    return CapsuleFlow(law=ck.get_law("nh"), reference=reference_configuration(sphere), triangles=sphere.triangles,
                       undisturbed=flow, capillary_number=0.1, comoving=False, viscosity_ratio=lam, **kwargs)


def test_the_double_layer_gives_its_eigenvalues_on_a_sphere_and_a_source_outside_it():
    """Rigid motions −u/2 on C (the identity, exact by the subtraction), the radial field n its +n/2 and,
    outside, the point source x/r³ (the jump of 1 across C), both to O(h²)."""
    errors, outside = [], []
    for level in (2, 3, 4):
        sphere = ck.icosphere(level)
        n = sphere.points / np.linalg.norm(sphere.points, axis=1, keepdims=True)
        rigid = np.array([0.1, -0.2, 0.3]) + np.cross([0.3, -0.2, 1.0], sphere.points)
        assert double_layer_apply(sphere, rigid) == pytest.approx(-0.5 * rigid, abs=1e-14)
        errors.append(np.abs(double_layer_apply(sphere, n) - 0.5 * n).max())
        x = np.array([[0.0, 0.0, 1.5], [2.0, 0.0, 0.0], [0.7, -0.9, 1.1]])
        source = x / np.linalg.norm(x, axis=1, keepdims=True) ** 3
        outside.append(np.abs(double_layer_apply(sphere, n, x) - source).max())
        if level == 2:
            assert double_layer_apply(sphere, n, backend="numpy") == pytest.approx(double_layer_apply(sphere, n),
                                                                                   abs=1e-13)
    # measured: 0.0194, 0.0046, 0.0011 on C; 0.015, 0.0038, 0.00096 outside (a quarter per level: O(h²))
    assert errors[-1] < 1.5e-3 and outside[-1] < 1.2e-3
    for e in (errors, outside):
        assert 3.5 < e[0] / e[1] < 4.5 and 3.5 < e[1] / e[2] < 4.5


@pytest.mark.parametrize("lam", [0.0, 0.2, 5.0])
def test_a_settling_drop_moves_at_hadamard_rybczynski_for_its_viscosity_ratio(lam):
    """U = (2/3)(1 + λ)/(2 + 3λ) Δρ g a²/μ (Hadamard 1911, Rybczynski 1911): the load is the weight alone,
    the surface velocity not rigid, so the double layer is tested on a non-trivial field."""
    sphere, g = ck.icosphere(3), np.array([0.0, 0.0, -2.0])
    flow = drop(sphere, Linear(np.zeros((3, 3))), lam, body_force=tuple(g))
    u = flow.lab_velocity(sphere.points)
    expected = (2 / 3) * (1 + lam) / (2 + 3 * lam) * np.linalg.norm(g) / flow.viscosity
    v = centroid_velocity(sphere, u)
    # measured at 642 nodes: −1.4 % (λ 0, a bubble: solvable thanks to the deflation), −1.2 % (λ 0.2),
    # −0.9 % (λ 5); λ = 1: −1.0 % (the P1 error, −0.3 % at 2562)
    assert v[2] == pytest.approx(-expected, rel=0.015) and np.abs(v[:2]).max() < 1e-3 * expected


@pytest.mark.parametrize("lam", [0.2, 5.0])
def test_a_stress_free_drop_in_a_straining_flow_moves_its_surface_at_5_over_2lambda_plus_3(lam):
    """With no load the interface moves with 5/(2λ + 3) E·x (Rallison 1984, Annu. Rev. Fluid Mech. 16, §3;
    Taylor 1932): normal and tangential parts alike, the rotation of u∞ unchanged."""
    E = np.array([[1.0, 0.3, 0.0], [0.3, -0.4, 0.2], [0.0, 0.2, -0.6]])
    W = np.array([[0.0, 0.5, 0.0], [-0.5, 0.0, 0.0], [0.0, 0.0, 0.0]])
    errors = []
    for level in (3, 4):
        sphere = ck.icosphere(level)
        flow = drop(sphere, Linear(E + W), lam)
        u = flow.second_kind_solve(sphere.points, flow.undisturbed.undisturbed_velocity(sphere.points))
        errors.append(np.abs(u - (5 / (2 * lam + 3) * sphere.points @ E.T + sphere.points @ W.T)).max())
    # measured, largest nodal error (|E| ≈ 1): 4.4e-3 → 1.1e-3 (λ 0.2), 1.3e-3 → 3.1e-4 (λ 5) from 642 to 2562
    assert errors[1] < 1.5e-3 and 3.5 < errors[0] / errors[1] < 4.5


def test_a_rigid_translation_in_a_channel_is_the_same_for_every_viscosity_ratio(tmp_path):
    """The steady state in a channel is a rigid translation: W[U] = −U/2 with the wall's answer included,
    so ((1+λ)/2) U − (1−λ) W[U] = U and the λ = 1 steady shape solves every λ (paper §III D)."""
    sim = ck.Simulation(law=ck.get_law("nh"), flow=ck.SquareChannel(), size_ratio=0.8, capillary_number=0.05,
                        nodes=162, wall_element_size=0.4, wall_half_length=1.5, cache_dir=tmp_path,
                        viscosity_ratio=5.0)
    flow = sim.capsule_flow()
    points = sim.initial_mesh().points
    U = np.tile([0.0, 0.0, 1.3], (len(points), 1))
    assert flow.double_layer_velocity(points)(U) == pytest.approx(-0.5 * U, abs=1e-12)
    assert flow.second_kind_solve(points, U) == pytest.approx(U, abs=1e-10)
    # and a non-rigid field is changed: the operator is not the identity
    stretch = np.column_stack([np.zeros(len(points)), np.zeros(len(points)), points[:, 2]])
    assert np.abs(flow.second_kind_solve(points, stretch) - stretch).max() > 0.1


def test_the_viscosity_ratio_is_checked_at_the_boundary():
    law = ck.get_law("nh")
    for bad in (-0.1, -1.0, float("nan")):
        with pytest.raises(ParameterError, match="viscosity ratio"):
            ck.Simulation(law=law, flow=ck.SquareChannel(), size_ratio=0.9, capillary_number=0.05, viscosity_ratio=bad)
    sim = ck.Simulation(law=law, flow=ck.SimpleShear(), size_ratio=1.0, capillary_number=0.1, viscosity_ratio=5.0)
    assert sim.description()["viscosity_ratio"] == 5.0


# ------------------------------------------------------------------ the axisymmetric solver's double layer
def meridian_sphere(n):
    from capsulekit.axisym.meridian import Meridian, MeridianBasis, sphere_nodes, uniform_theta

    basis = MeridianBasis(uniform_theta(n))
    return Meridian(basis, sphere_nodes(basis.theta, 1.0))


def axisymmetric_drop(m, lam, wall=None):
    from capsulekit.axisym.flow import AxisymmetricFlow

    return AxisymmetricFlow(law=ck.get_law("nh"), reference=m, capillary_number=0.1, wall=wall, comoving=False,
                            viscosity_ratio=lam)


def test_the_ring_double_layer_gives_the_sphere_eigenvalues_and_the_outside_source_to_fourth_order():
    from capsulekit.axisym.double_layer import double_layer_matrix

    errors = []
    for n in (17, 33, 65):
        m = meridian_sphere(n)
        normal = m.nodes / np.linalg.norm(m.nodes, axis=1, keepdims=True)
        U = np.tile([1.0, 0.0], (n, 1))
        assert np.einsum("iajb,jb->ia", double_layer_matrix(m), U) == pytest.approx(-0.5 * U, abs=1e-13)
        K = np.einsum("iajb,jb->ia", double_layer_matrix(m), normal)
        x = np.array([[1.5, 0.0], [0.3, 1.4], [-0.2, 2.0], [0.0, 1.02]])  # the last 0.02 off the equator
        outside = np.einsum("iajb,jb->ia", double_layer_matrix(m, x), normal)
        source = x / np.linalg.norm(x, axis=1, keepdims=True) ** 3
        errors.append(max(np.abs(K - 0.5 * normal)[:, 0].max(), np.abs(K - 0.5 * normal)[1:-1, 1].max(),
                          np.abs(outside - source).max()))
    # measured 2026-12-17: 3.1e-6, 2.0e-7, 1.2e-8 (the spline's O(h⁴))
    assert errors[-1] < 5e-8 and errors[0] / errors[1] > 10 and errors[1] / errors[2] > 10


@pytest.mark.parametrize("lam", [0.0, 0.2, 5.0])
def test_the_axisymmetric_drop_settles_at_hadamard_rybczynski_and_moves_at_5_over_2lambda_plus_3_in_strain(lam):
    m = meridian_sphere(33)
    flow = axisymmetric_drop(m, lam)
    g = 2.0  # Δρ g along −z: the load −(Δρ g·(x − x_c)) n of capsulekit.flow.sedimentation_load
    normal = m.nodes / np.linalg.norm(m.nodes, axis=1, keepdims=True)
    q = g * (m.nodes[:, :1] - m.centroid) * normal
    u = flow.second_kind_solve(m.nodes, flow.disturbance(m.nodes, q))
    expected = (2 / 3) * (1 + lam) / (2 + 3 * lam) * g / flow.viscosity
    assert m.centroid_velocity(u) == pytest.approx(-expected, rel=1e-5)  # measured: 1e-7 at 33 nodes
    strain = np.column_stack([m.nodes[:, 0], -0.5 * m.nodes[:, 1]])  # u∞ = z e_z − (r/2) e_r
    u = flow.second_kind_solve(m.nodes, strain)
    assert u == pytest.approx(5 / (2 * lam + 3) * strain, abs=1e-6)


def test_a_rigid_translation_in_the_tube_is_the_same_for_every_viscosity_ratio():
    from capsulekit.axisym.wall import TubeWall

    m = meridian_sphere(17).with_nodes(0.8 * meridian_sphere(17).nodes)
    flow = axisymmetric_drop(m, 5.0, wall=TubeWall())
    U = np.tile([1.3, 0.0], (17, 1))
    assert (flow.double_layer_operator(m.nodes) @ U.ravel()).reshape(-1, 2) == pytest.approx(-0.5 * U, abs=1e-12)
    assert flow.second_kind_solve(m.nodes, U) == pytest.approx(U, abs=1e-12)


def test_the_steady_shape_in_a_tube_is_steady_for_every_viscosity_ratio():
    """Started from the λ = 1 steady shape, λ = 0.2 and 5 are steady within a few time units and the same
    observables (paper §III D). Not to rounding: the discrete λ = 1 velocity of that shape carries the P1
    volume-flux error along n, an eigenvector of the double layer that λ scales by 1/λ, so the steady
    shapes differ by a discretisation error (17 nodes, tight criteria: L +0.14 % at λ 0.2, −0.03 % at 5;
    it shrinks with refinement, docs/validation.md "Viscosity ratio")."""
    from capsulekit.axisym import AxisymmetricSolver

    def sim(lam):
        return ck.Simulation(law=ck.get_law("nh"), flow=ck.CircularChannel(), size_ratio=0.9, capillary_number=0.05,
                             nodes=17, solver=AxisymmetricSolver(), viscosity_ratio=lam)

    base = sim(1.0).run()
    steady = base.summary()
    for lam in (0.2, 5.0):
        s = sim(lam).run(start=base.run.points).summary()
        assert s["steady"] and s["time"] < steady["time"]
        assert s["L"] == pytest.approx(steady["L"], rel=3e-3)
        assert s["vo_over_V"] == pytest.approx(steady["vo_over_V"], rel=2e-3)
        assert s["Lp"] == pytest.approx(steady["Lp"], abs=4e-3)


def test_simulate_runs_a_viscous_capsule_and_says_so_in_its_summary(tmp_path):
    from typer.testing import CliRunner

    from capsulekit.cli import app

    out = tmp_path / "run"
    result = CliRunner().invoke(app, ["simulate", "--geometry", "shear", "--nodes", "162", "--ca", "0.1",
                                      "--viscosity-ratio", "5", "--max-time", "0.2", "--no-vtk", "--no-rerun",
                                      "--no-figures", "--out", str(out)])
    summary = json.loads((out / "summary.json").read_text())
    assert result.exit_code == 3, result.output  # max-time: 0.2 is far from a steady state
    assert summary["viscosity_ratio"] == 5.0 and summary["time"] == pytest.approx(0.2)
