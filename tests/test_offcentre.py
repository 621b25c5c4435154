"""Off-centre capsules and sedimentation (capsulekit.flow.sedimentation_load, Simulation offset and
settling): the load against Hadamard–Rybczynski, the lateral bookkeeping, the full wall."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import capsulekit as ck
from capsulekit.errors import ParameterError
from capsulekit.fem import reference_configuration
from capsulekit.flow import CapsuleFlow, centroid_velocity, sedimentation_load


class Still:
    """No imposed flow."""

    def undisturbed_velocity(self, points):
        return np.zeros_like(np.asarray(points, dtype=float))


def test_the_sedimentation_load_carries_the_excess_weight_and_moves_a_drop_at_hadamard_rybczynski():
    sphere = ck.icosphere(3)  # 642 nodes, radius 1
    g = np.array([0.0, 0.0, -2.0])  # Δρ g [G_s/a²]
    q = sedimentation_load(sphere, g)
    force_on_fluid = -(q * sphere.vertex_areas[:, None]).sum(axis=0)  # the load enters u as −S[q]/μ
    assert force_on_fluid == pytest.approx(g * sphere.volume, rel=1e-12, abs=1e-12)  # exact by construction
    flow = CapsuleFlow(law=ck.get_law("nh"), reference=reference_configuration(sphere), triangles=sphere.triangles,
                       undisturbed=Still(), capillary_number=0.1, comoving=False, body_force=tuple(g))
    u = flow.disturbance(sphere.points, flow.load(sphere.points))  # the stress-free sphere: weight only
    mu, a = flow.viscosity, 1.0
    hadamard = (2 / 3) * (2 / 5) * np.linalg.norm(g) * a**2 / mu  # λ = 1: (2/3)(1+λ)/(2+3λ) Δρ g a²/μ
    v = centroid_velocity(sphere, u)
    assert v[2] == pytest.approx(-hadamard, rel=0.01) and np.abs(v[:2]).max() < 1e-3 * hadamard
    assert 1.2 * (2 / 9) == pytest.approx(4 / 15)  # 1.2 × Stokes' rigid sphere: the membrane has not yet resisted


def test_an_off_centre_settling_capsule_uses_the_full_wall_and_reports_its_lateral_motion(tmp_path):
    sim = ck.Simulation(law=ck.get_law("nh"), flow=ck.SquareChannel(), size_ratio=0.5, capillary_number=0.05,
                        nodes=162, offset=(0.2, -0.1), settling=(0.05, 0.0), wall_element_size=0.4,
                        wall_half_length=1.5, cache_dir=tmp_path, criteria=ck.StopCriteria(max_time=0.3))
    start = sim.initial_mesh()
    assert start.centroid[:2] == pytest.approx([0.2, -0.1], abs=1e-12)
    assert sim.capsule_flow().symmetry is None
    assert sim.body_force == pytest.approx((4.5 * 0.05 * 0.05 / 0.25, 0.0, 0.0))
    s = sim.run().summary()
    assert s["outcome"] == "max-time" and s["start_offset"] == [0.2, -0.1] and s["settling"] == [0.05, 0.0]
    still = replace(sim, settling=(0.0, 0.0)).run().summary()  # the same capsule without gravity
    assert "settling" not in still and still["start_offset"] == [0.2, -0.1]
    # gravity along +x moves it along +x, slower than U_s = 0.05 V near the wall (measured 2026-12-17:
    # 0.009 V more than without it over the first 0.3 ℓ/V, at a gap of 0.3ℓ)
    assert 0.003 < s["migration_x"] - still["migration_x"] < 0.05
    assert s["offset_x"] > still["offset_x"] and abs(s["offset_y"] - still["offset_y"]) < 0.01
    # L_a along the capsule's own axis: a nearly spherical capsule off the axis has no parachute (measured
    # along the channel axis y = 0 instead, its chord near the profile's edge made L_p 0.2ℓ)
    assert s["Lp"] < 0.02 and abs(s["La"] / s["L"] - 1) < 0.02


def test_the_axial_length_of_an_off_axis_profile_is_taken_through_its_centroid():
    from capsulekit.observables import profile_observables

    sphere = ck.icosphere(4, radius=0.5)
    shifted = sphere.with_points(sphere.points + [0.0, 0.3, 0.0])
    centred, own, channel = (profile_observables(sphere), profile_observables(shifted, off_axis=True),
                             profile_observables(shifted))
    assert own.La == pytest.approx(centred.La, rel=1e-3) and own.Lp == pytest.approx(centred.Lp, abs=1e-3)
    assert channel.Lp > 0.1  # the chord at y = 0, 0.3 off the sphere's centre


def test_a_capsule_out_of_the_focal_plane_has_no_profile_and_an_off_centre_run_drops_the_speed_condition(tmp_path):
    sim = ck.Simulation(law=ck.get_law("nh"), flow=ck.SquareChannel(), size_ratio=0.2, capillary_number=0.05,
                        nodes=162, offset=(0.5, 0.0), wall_element_size=0.4, wall_half_length=1.5, cache_dir=tmp_path)
    assert sim.criteria.speed_tolerance is None  # it tank-treads in the local shear: the shape decides
    s = replace(sim, criteria=ck.StopCriteria(max_time=0.05, speed_tolerance=None)).run().summary()
    assert np.isnan(s["L"]) and np.isnan(s["a_app"]) and "misses the capsule" in s["profile_note"]
    assert s["offset_x"] == pytest.approx(0.5, abs=0.01) and np.isfinite(s["vo_over_V"])


@pytest.mark.parametrize("kwargs, words", [
    ({"offset": (0.8, 0.0)}, "does not fit"),
    ({"offset": (float("nan"), 0.0)}, "two finite numbers"),
    ({"settling": (0.1,)}, "two finite numbers"),
])
def test_bad_offsets_are_refused(kwargs, words):
    with pytest.raises(ParameterError, match=words):
        ck.Simulation(law=ck.get_law("nh"), flow=ck.SquareChannel(), size_ratio=0.5, capillary_number=0.05,
                      nodes=162, **kwargs).initial_mesh()


def test_offsets_need_a_channel_and_the_3d_solver():
    from capsulekit.axisym import AxisymmetricSolver

    with pytest.raises(ParameterError, match="for channels"):
        ck.Simulation(law=ck.get_law("nh"), flow=ck.SimpleShear(), size_ratio=1.0, capillary_number=0.05,
                      offset=(0.1, 0.0))
    with pytest.raises(ParameterError, match="3D solver"):
        ck.Simulation(law=ck.get_law("nh"), flow=ck.CircularChannel(), size_ratio=0.5, capillary_number=0.05,
                      offset=(0.1, 0.0), solver=AxisymmetricSolver())


def test_a_held_capsule_stays_at_its_offset_and_reports_the_lateral_velocity_it_has_there(tmp_path):
    """``hold_offset``: the centroid's lateral velocity is subtracted as its axial one is, so the capsule
    stays where it started; its summary's migration is then the lateral velocity it has there, which a free
    capsule (moving by a hundredth of ℓ over the same short run) shows as its drift."""
    free = ck.Simulation(law=ck.get_law("nh"), flow=ck.SquareChannel(), size_ratio=0.5, capillary_number=0.2,
                         nodes=162, offset=(0.0, 0.35), wall_element_size=0.4, wall_half_length=1.5,
                         cache_dir=tmp_path, criteria=ck.StopCriteria(max_time=0.5, speed_tolerance=None))
    held = replace(free, hold_offset=True)
    run = held.run()
    loose = free.run()
    s, f = run.summary(), loose.summary()
    path = np.column_stack([run.run.history.centroid_x, run.run.history.centroid_y])
    # held to the step's second-order error (the centroid is not linear in the nodes): 1.6e-6ℓ here
    assert np.abs(path - [0.0, 0.35]).max() < 1e-4 and s["hold_offset"] is True
    assert f["offset_y"] < 0.35 - 0.003  # the free one migrates toward the axis
    # held at 0.35ℓ and free at 0.342ℓ after the same 0.5 ℓ/V, the same deformation: the same lateral velocity
    # (measured 2026-12-22: −0.02862 and −0.02840 V; it grows as the start sphere deforms, so the free one's
    # mean drift over the run is about half of it)
    drift = centroid_velocity(loose.mesh, loose.flow.lab_velocity(loose.mesh.points))[1]
    assert s["migration_y"] < 0 and s["migration_y"] == pytest.approx(drift, rel=0.03)
    assert f["migration_y"] == pytest.approx(0.5 * drift, rel=0.3)
    assert abs(s["migration_x"]) < 0.1 * abs(s["migration_y"])  # no drift across the depth from y alone
    with pytest.raises(ParameterError, match="hold_offset"):
        ck.Simulation(law=ck.get_law("nh"), flow=ck.SquareChannel(), size_ratio=0.5, capillary_number=0.2,
                      hold_offset=True)
