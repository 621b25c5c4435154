"""The Newton–Krylov steady solve (capsulekit.newton): its pieces against finite differences and exact
identities, its steady state against a time-stepped one, its fallback."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import capsulekit as ck
from capsulekit.dynamics import StopCriteria
from capsulekit.flow import centroid_velocity, volume_flux
from capsulekit.newton import (
    NewtonKrylov,
    SteadyEquation,
    frame_weights,
    reduction_of,
    supported,
    volume_gradients,
)
from capsulekit.rkc import RKC2


@pytest.fixture(scope="module")
def square(tmp_path_factory):
    """NH, a/ℓ 0.9, Ca 0.05 in a square channel, 162 nodes, a coarse mirror-reduced wall, and a deformed
    symmetric shape (the start stretched along the axis and squeezed across)."""
    sim = ck.Simulation(law=ck.get_law("nh"), flow=ck.SquareChannel(), size_ratio=0.9, capillary_number=0.05,
                        nodes=162, wall_element_size=0.4, wall_half_length=3.0,
                        cache_dir=tmp_path_factory.mktemp("wall"))
    mesh = sim.initial_mesh()
    deformed = mesh.with_points(mesh.points * [0.95, 0.95, 1.1])
    return sim, sim.capsule_flow(start=deformed), deformed


def test_the_reduced_unknowns_expand_as_the_mirror_symmetry_does(square):
    _, flow, mesh = square
    reduction = reduction_of(flow)
    assert flow.mirrored and reduction.symmetry.size < mesh.points.size / 3  # about a quarter
    xi = np.random.default_rng(0).standard_normal(reduction.symmetry.size)
    np.testing.assert_array_equal(reduction.expand(xi), reduction.symmetry.expand(xi))
    np.testing.assert_array_equal(reduction.expand(reduction.restrict(mesh.points)), mesh.points)


def test_the_colouring_separates_supports(square):
    _, flow, _ = square
    reduction = reduction_of(flow)
    support, colours = reduction.support, reduction.colours
    for colour in range(colours.max() + 1):
        members = np.flatnonzero(colours == colour)
        assert support[:, members].sum(axis=1).max() <= 1  # no node in two supports of one colour
    assert colours.max() + 1 < 30  # a few dozen load evaluations, not one per unknown


def test_volume_and_axial_moment_gradients_match_finite_differences(square):
    _, _, mesh = square
    x = mesh.points + 0.02 * np.sin(3 * mesh.points[:, [1, 2, 0]])
    volume, dV, dZ = volume_gradients(x, mesh.triangles)
    assert volume == pytest.approx(mesh.with_points(x).volume, rel=1e-13)
    v = np.random.default_rng(1).standard_normal(x.shape)
    h = 1e-6

    def moments(points):
        m = mesh.with_points(points)
        return np.array([m.volume, m.volume * m.centroid[2]])

    fd = (moments(x + h * v) - moments(x - h * v)) / (2 * h)
    np.testing.assert_allclose([np.sum(dV * v), np.sum(dZ * v)], fd, rtol=1e-8)


def test_frame_weights_are_the_volume_correction_and_the_centroid_velocity(square):
    _, _, mesh = square
    a, b = frame_weights(mesh)
    u = np.random.default_rng(2).standard_normal(mesh.points.shape)
    assert np.sum(a * u) == pytest.approx(-volume_flux(mesh, u) / volume_flux(mesh, mesh.vertex_normals), rel=1e-12)
    assert np.sum(b * u) == pytest.approx(centroid_velocity(mesh, u)[2], rel=1e-12)


def test_load_stiffness_matches_a_plain_finite_difference(square):
    _, flow, mesh = square
    equation = SteadyEquation(flow, reduction_of(flow), mesh.volume, 0.0)
    K = equation.load_stiffness(mesh.points).toarray()
    reduction = equation.reduction
    for column in (0, 7, reduction.symmetry.size - 1):  # one unknown at a time, no colouring
        v = np.zeros(reduction.symmetry.size)
        v[column] = 1e-6
        fd = (flow.load(mesh.points + reduction.expand(v)) - flow.load(mesh.points)).ravel() / 1e-6
        np.testing.assert_allclose(K[:, column], fd, rtol=1e-9, atol=1e-9 * np.abs(fd).max())


def test_the_preconditioner_is_the_wall_free_jacobian_with_the_shape_frozen(square):
    """P v against the forward-difference J v of the same flow without its wall, in a random
    direction: what is left is the shape derivative of the boundary integral (measured 3.4 % here, 1.8 %
    at 642 nodes)."""
    _, flow, mesh = square
    reduction = reduction_of(flow)
    equation = SteadyEquation(replace(flow, wall=None), reduction, mesh.volume, 0.0)
    xi = reduction.restrict(mesh.points)
    P = equation.preconditioner(xi)
    v = np.random.default_rng(0).standard_normal(xi.size)
    h = 1e-7 * np.linalg.norm(xi) / np.linalg.norm(v)
    jv = (equation(xi + h * v) - equation(xi)) / h
    assert np.linalg.norm(P @ v - jv) < 0.06 * np.linalg.norm(jv)


@pytest.mark.parametrize("smooth", [False, True])
def test_with_the_wall_the_preconditioner_is_the_jacobian_but_for_the_shape_derivative(square, smooth):
    """With the wall's answer in P, what is left of J − P is the shape derivative of the boundary
    integrals (measured here 3.1 % random, 1.9 % smooth; at 2562 nodes and the 0.1ℓ wall 0.14 % and 0.21 %,
    against 4.1 % and 12 % without the wall's answer)."""
    _, flow, mesh = square
    equation = SteadyEquation(flow, reduction_of(flow), mesh.volume, 0.0)
    xi = equation.reduction.restrict(mesh.points)
    P = equation.preconditioner(xi)
    v = (equation.reduction.restrict(np.sin(2 * mesh.points[:, [1, 2, 0]])) if smooth
         else np.random.default_rng(0).standard_normal(xi.size))
    h = 1e-7 * np.linalg.norm(xi) / np.linalg.norm(v)
    jv = (equation(xi + h * v) - equation(xi)) / h
    assert np.linalg.norm(P @ v - jv) < 0.06 * np.linalg.norm(jv)


def test_without_the_mirrors_every_node_is_an_unknown_and_the_preconditioner_holds(square):
    """An unmirrored run (``mirror_wall=False``: the full wall, an asymmetric start's path) solves in
    every node component, the preconditioner built on the full matrices."""
    sim, _, mesh = square
    flow = replace(sim, mirror_wall=False).capsule_flow(start=mesh)
    reduction = reduction_of(flow)
    assert not flow.mirrored and reduction.symmetry.size == mesh.points.size
    equation = SteadyEquation(flow, reduction, mesh.volume, 0.0)
    xi = reduction.restrict(mesh.points)
    np.testing.assert_array_equal(xi, mesh.points.ravel())
    P = equation.preconditioner(xi)
    v = np.random.default_rng(0).standard_normal(xi.size)
    h = 1e-7 * np.linalg.norm(xi) / np.linalg.norm(v)
    jv = (equation(xi + h * v) - equation(xi)) / h
    assert np.linalg.norm(P @ v - jv) < 0.06 * np.linalg.norm(jv)


def test_newton_finds_the_time_stepped_steady_state_in_fewer_evaluations(square):
    """From the stretched sphere: time steps until the speed is below 0.2 V, then Newton (measured: 205
    evaluations, 6 Newton steps from t = 0.87, against 488 for RKC2 to speed 1e-4; nodes within 8e-6ℓ)."""
    sim, _, mesh = square
    tight = StopCriteria(area_tolerance=1e-6, speed_tolerance=1e-5, max_time=60.0)
    stepped = replace(sim, criteria=tight).run(start=mesh)
    newton = replace(sim, solver=NewtonKrylov()).run(start=mesh)
    assert stepped.run.steady and newton.run.steady
    assert "Newton–Krylov" in newton.run.reason and 0 < newton.run.time < 2.0
    # the time-stepped centroid drifts by 1e-5ℓ; Newton keeps it where the transient left it
    aligned = (stepped.run.points - stepped.mesh.centroid) - (newton.run.points - newton.mesh.centroid)
    assert np.abs(aligned).max() < 3e-5
    assert newton.summary()["L"] == pytest.approx(stepped.summary()["L"], abs=3e-5)
    assert newton.summary()["vo_over_V"] == pytest.approx(stepped.summary()["vo_over_V"], rel=3e-5)
    # both keep the start's volume to the time steps' drift (RKC2: 7.5e-6 over its t = 11)
    assert newton.mesh.volume == pytest.approx(mesh.volume, rel=2e-5)
    assert stepped.mesh.volume == pytest.approx(mesh.volume, rel=2e-5)
    assert newton.run.velocity_evaluations < stepped.run.velocity_evaluations / 2


def test_unsupported_flows_and_failures_fall_back_to_time_stepping(square):
    sim, flow, mesh = square
    lam = replace(sim, viscosity_ratio=2.0).capsule_flow(start=mesh)
    assert supported(flow) is None and "viscosity ratio" in supported(lam)
    # never slow enough for Newton within max_time: RKC2's run, one evaluation more (the first check)
    short = StopCriteria(max_time=0.3)
    run, plain = NewtonKrylov().run(flow, mesh, short), RKC2().run(flow, mesh, short)
    assert run.outcome == plain.outcome == "max-time" and run.reason == plain.reason
    np.testing.assert_array_equal(run.points, plain.points)
    assert run.velocity_evaluations == plain.velocity_evaluations + 1
    # Newton allowed no step: the run goes on by time steps from where the transient switched
    failing = NewtonKrylov(max_newton=0).run(flow, mesh, StopCriteria(max_time=2.0))
    assert failing.reason.startswith("Newton–Krylov did not converge at t = ")
    assert "time-stepped on from there" in failing.reason and failing.outcome == "max-time"
    assert failing.time == pytest.approx(2.0, abs=0.25)
