"""The coupled velocity: kinematic identities of the centroid velocity and volume flux, the
undisturbed limit, the volume correction, and a short end-to-end run in shear and in a channel."""

import dataclasses

import numpy as np
import pytest

import capsulekit as ck
from capsulekit.dynamics import StopCriteria
from capsulekit.errors import WallCrossedError
from capsulekit.flow import centroid_velocity, volume_flux
from capsulekit.simulation import Simulation

EXACT = 1e-12


@pytest.fixture(scope="module")
def blob():
    """A closed, lumpy, off-centre surface (P1 identities must hold on any mesh)."""
    mesh = ck.icosphere(3)
    p = mesh.points * (1 + 0.2 * mesh.points[:, [2]] ** 2) * [1.0, 0.8, 1.3] + [0.1, -0.2, 0.3]
    return mesh.with_points(p)


def test_centroid_velocity_of_linear_fields_is_exact(blob):
    U = np.array([0.3, -1.0, 2.0])
    assert np.allclose(centroid_velocity(blob, np.tile(U, (blob.n_points, 1))), U, atol=EXACT)
    omega = np.array([0.2, 1.0, -0.5])
    rot = np.cross(omega, blob.points - blob.centroid)
    assert np.allclose(centroid_velocity(blob, rot), 0.0, atol=EXACT)
    E = np.array([[0.1, 0.2, 0.0], [0.2, -0.3, 0.1], [0.0, 0.1, 0.2]])  # traceless strain
    assert np.allclose(centroid_velocity(blob, blob.points @ E.T), E @ blob.centroid, atol=EXACT)


def test_centroid_velocity_is_the_rate_of_change_of_the_p1_centroid_for_a_field_with_a_flux(blob):
    # a dilation about the origin moves the centroid at x_c (∮ x (x·n) dS / V alone gives 4 x_c), and any
    # field's centroid velocity is the centroid's finite-difference rate (the discrete volume flux included)
    assert np.allclose(centroid_velocity(blob, blob.points), blob.centroid, atol=EXACT)
    u = np.sin(blob.points) + blob.points[:, [1]] ** 2
    dt = 1e-6
    fd = (blob.with_points(blob.points + dt * u).centroid - blob.with_points(blob.points - dt * u).centroid) / (2 * dt)
    assert volume_flux(blob, u) != pytest.approx(0.0, abs=0.1)
    np.testing.assert_allclose(centroid_velocity(blob, u), fd, rtol=1e-7, atol=1e-9)


def test_volume_flux_is_the_exact_rate_of_change_of_the_p1_volume(blob):
    u = np.sin(blob.points) + blob.points[:, [1]] ** 2
    dt = 1e-6
    fd = (blob.with_points(blob.points + dt * u).volume - blob.with_points(blob.points - dt * u).volume) / (2 * dt)
    assert volume_flux(blob, u) == pytest.approx(fd, rel=1e-8)
    assert volume_flux(blob, blob.points) == pytest.approx(3 * blob.volume, rel=EXACT)


def test_stress_free_capsule_moves_with_the_undisturbed_flow():
    sim = Simulation(law=ck.get_law("nh"), flow=ck.CircularChannel(), size_ratio=0.5, capillary_number=0.1,
                     nodes=162, wall_element_size=0.5, wall_half_length=2.0)
    flow = sim.capsule_flow()
    x = sim.initial_mesh().points
    u_lab = flow.lab_velocity(x)
    assert np.allclose(u_lab, ck.CircularChannel().undisturbed_velocity(x), atol=1e-12)
    u = flow(x)  # comoving frame: the centroid does not move
    assert abs(centroid_velocity(sim.initial_mesh(), u)[2]) < 1e-12


def test_volume_correction_removes_the_discrete_volume_flux():
    sim = Simulation(law=ck.get_law("sk"), flow=ck.SimpleShear(), size_ratio=1.0, capillary_number=0.1, nodes=162)
    flow = sim.capsule_flow()
    x = sim.initial_mesh().points * [1.1, 0.95, 1.0]  # a deformed, loaded membrane
    mesh = sim.initial_mesh().with_points(x)
    raw = flow.lab_velocity(x)
    assert abs(volume_flux(mesh, raw)) > 1e-4  # the discretised single layer leaks a little
    assert abs(volume_flux(mesh, flow(x))) < 1e-13


def test_short_shear_run_deforms_towards_the_taylor_limit():
    """162 nodes, Ca = 0.05: D12 close to (25/12) Ca, inclination below 45° (full study at
    2562 nodes: capsulekit validate shear)."""
    sim = Simulation(law=ck.get_law("nh"), flow=ck.SimpleShear(), size_ratio=1.0, capillary_number=0.05,
                     nodes=162, criteria=StopCriteria(max_time=6.0, min_time=2.0, speed_tolerance=None))
    summary = sim.run().summary()
    assert summary["steady"], summary["reason"]
    assert summary["D12"] == pytest.approx(25 / 12 * 0.05, rel=0.1)
    assert 30.0 < summary["angle_deg"] < 45.0
    assert abs(summary["volume_drift"]) < 1e-3


def test_short_channel_run_gives_a_complete_summary(tmp_path):
    sim = Simulation(law=ck.get_law("sk"), flow=ck.SquareChannel(), size_ratio=0.8, capillary_number=0.1,
                     nodes=162, wall_element_size=0.4, wall_half_length=3.0, cache_dir=tmp_path,
                     criteria=StopCriteria(max_time=0.1))
    summary = sim.run().summary()
    for key in ("steady", "reason", "L", "Lp", "La", "a_app", "perimeter", "Lambda", "vo_over_V", "delta_p",
                "volume_drift", "area", "steps", "wall_time_s"):
        assert key in summary
    assert not summary["steady"] and "no steady state by" in summary["reason"]
    assert 1.0 < summary["vo_over_V"] < 2.0 and summary["delta_p"] > 0
    assert abs(summary["L"] - 1.6) > 1e-3  # it deforms
    assert abs(summary["volume_drift"]) < 1e-4


def test_simulation_validates_its_parameters():
    law = ck.get_law("nh")
    with pytest.raises(ck.ParameterError, match="capillary"):
        Simulation(law=law, flow=ck.SquareChannel(), size_ratio=1.0, capillary_number=0.0)
    with pytest.raises(ck.ParameterError, match="lubrication"):
        Simulation(law=law, flow=ck.SquareChannel(), size_ratio=2.0, capillary_number=0.1)
    with pytest.raises(ck.ParameterError, match="size_ratio must be 1"):
        Simulation(law=law, flow=ck.SimpleShear(), size_ratio=0.5, capillary_number=0.1)
    with pytest.raises(ck.ParameterError, match="642"):
        Simulation(law=law, flow=ck.SquareChannel(), size_ratio=1.0, capillary_number=0.1, nodes=1000)
    between = Simulation(law=law, flow=ck.SquareChannel(), size_ratio=1.0, capillary_number=0.1, nodes=4002)
    assert between.rest_mesh().n_points == 4002  # a geodesic sphere between the icosphere's levels
    sim = Simulation(law=law, flow=ck.SquareChannel(), size_ratio=0.8, capillary_number=0.1, nodes=162)
    with pytest.raises(ck.ParameterError, match="connectivity"):
        sim.run(start=ck.icosphere(3, 0.8))
    with pytest.raises(ck.ParameterError, match="crosses the channel wall"):
        sim.run(start=ck.icosphere(2, 1.2))


def test_a_capsule_larger_than_the_channel_starts_as_a_spheroid_inside_it():
    sim = Simulation(law=ck.get_law("nh"), flow=ck.SquareChannel(), size_ratio=1.1, capillary_number=0.05,
                     nodes=642)
    start, sphere = sim.initial_mesh(), sim.reference_mesh()
    assert np.abs(start.points[:, :2]).max() <= 0.9 + 1e-12  # 10 % of the half-side left as a film
    assert start.volume == pytest.approx(sphere.volume, rel=1e-12)
    small = Simulation(law=ck.get_law("nh"), flow=ck.SquareChannel(), size_ratio=0.85, capillary_number=0.05)
    assert np.array_equal(small.initial_mesh().points, small.reference_mesh().points)


def test_a_capsule_crossing_the_wall_stops_the_run_with_a_clear_error(monkeypatch):
    """A run whose capsule leaves the channel (an unresolved lubrication film) is never reported as
    steady: the solver's progress callback raises WallCrossedError at the first step outside (the
    solvers turn it into the outcome ``wall-crossed``, tests/test_outcomes.py)."""
    from capsulekit.dynamics import RunResult

    sim = Simulation(law=ck.get_law("nh"), flow=ck.CircularChannel(), size_ratio=0.5, capillary_number=0.1,
                     nodes=162, wall_element_size=0.5, wall_half_length=2.0)

    class Escaping:
        def run(self, velocity, mesh, criteria, *, progress=None):
            progress(0.1, mesh)  # inside: fine
            progress(0.2, mesh.scaled(2.5))  # radius 1.25 > R = 1
            return RunResult(mesh.points, True, "steady", 0.2, 2, 2, None, 0.0)

    sim = dataclasses.replace(sim, solver=Escaping())
    with pytest.raises(WallCrossedError, match="crossed the channel wall at t = 0.2"):
        sim.run()
