"""Axisymmetric runs: time integration, stop criteria, observables (capsulekit.axisym.solver, observables).

The physical cases are a/R = 0.9, Ca = 0.05 with the neo-Hookean law on 33 nodes: a short run (t = 1,
about 2 s) and one run to the steady state (about 4 s).
"""

import numpy as np
import pytest
from scipy.special import ellipe

import capsulekit as ck
from capsulekit.axisym import AxisymmetricSolver
from capsulekit.axisym.meridian import Meridian, MeridianBasis, sphere_nodes, uniform_theta
from capsulekit.axisym.observables import profile, profile_observables
from capsulekit.axisym.solver import AxisymmetricRKC, check_resolved, run_axisymmetric
from capsulekit.errors import ConvergenceError, ParameterError

VOLUME_TOLERANCE = 1e-3
OBSERVABLE_RTOL = 1e-6  # spline observables of a spheroid at 33 nodes (O(h⁴))
SUMMARY_KEYS = {"steady", "reason", "L", "Lp", "La", "a_app", "perimeter", "Lambda", "vo_over_V", "volume_drift",
                "area", "steps", "wall_time_s", "time", "delta_p", "max_node_speed_capsule_frame",
                "velocity_evaluations", "law", "law_parameters", "geometry", "size_ratio", "capillary_number",
                "nodes", "solver", "tip_stretch"}


def spheroid(axial: float, equatorial: float, n: int = 33) -> Meridian:
    b = MeridianBasis(uniform_theta(n))
    return Meridian(b, sphere_nodes(b.theta, 1.0) * [axial, equatorial])


def test_profile_observables_of_a_spheroid():
    c, b = 1.3, 0.8
    obs = profile_observables(spheroid(c, b), radius=1.0)
    assert abs(obs.L - 2 * c) < OBSERVABLE_RTOL and abs(obs.La - 2 * c) < OBSERVABLE_RTOL and abs(obs.Lp) < 1e-12
    assert abs(obs.area / (np.pi * b * c) - 1) < OBSERVABLE_RTOL
    assert abs(obs.perimeter / (4 * c * ellipe(1 - (b / c) ** 2)) - 1) < OBSERVABLE_RTOL
    assert abs(obs.a_app - (1.5 * b * c) ** (1 / 3)) < OBSERVABLE_RTOL
    poly = profile(spheroid(c, b))
    assert np.allclose(poly[0], [c, 0.0]) and poly[:, 1].min() < 0 < poly[:, 1].max()


def test_parachute_depth_of_a_dimpled_rear():
    b = MeridianBasis(uniform_theta(33))
    t = b.theta
    nodes = np.stack([np.cos(t) + 0.4 * np.exp(-((t - np.pi) / 0.5) ** 2), np.sin(t)], axis=1)
    obs = profile_observables(Meridian(b, nodes))
    assert obs.Lp > 0.1 and abs(obs.L - (obs.La + obs.Lp)) < 1e-14


def test_short_run_deforms_into_a_parachute_and_conserves_volume():
    r = run_axisymmetric(ck.get_law("nh"), 0.9, 0.05, criteria=ck.StopCriteria(max_time=1.0))
    s = r.summary()
    assert SUMMARY_KEYS <= set(s)
    assert not s["steady"] and "no steady state by t = 1" in s["reason"]
    assert 1.0 < s["vo_over_V"] < 2.0
    assert s["Lp"] > 0.05 and s["L"] > 1.8  # rear dimple, front pulled ahead
    assert abs(s["volume_drift"]) < VOLUME_TOLERANCE
    z = r.meridian.nodes[:, 0]
    assert abs(r.meridian.centroid) < 1e-3 * s["L"]  # capsule frame: the centroid stays put
    assert z[0] > 0 > z[-1]


def test_steady_state_and_its_observables():
    r = run_axisymmetric(ck.get_law("nh"), 0.9, 0.05, volume_correction=False)
    s = r.summary()
    assert s["steady"], s["reason"]
    # 129 nodes give L = 1.9017, v_o/V = 1.2284; 33 nodes are within 5e-4 (solver.DEFAULT_NODES)
    assert abs(s["L"] / 1.9017 - 1) < 0.002 and abs(s["vo_over_V"] / 1.2284 - 1) < 0.002
    assert abs(s["Lp"] - 0.1514) < 0.002 and s["a_app"] > 0.9 and s["Lambda"] > 1.0 and s["delta_p"] > 0
    assert abs(s["tip_stretch"] / 1.1524 - 1) < 0.003  # 129 nodes: 1.1524; 33: 1.1543 (measured)
    assert abs(s["volume_drift"]) < VOLUME_TOLERANCE  # without the volume correction: measured 2.5e-4
    assert s["max_node_speed_capsule_frame"] < 0.02
    assert s["wall_time_s"] < 30.0  # about 3–4 s on one core


def test_continuous_elongation_is_detected():
    """Uniaxial extension at a constant rate: the length grows without slowing down."""
    start = spheroid(1.0, 1.0)
    stretch = lambda x: np.stack([0.3 * x[:, 0], -0.15 * x[:, 1]], axis=1)
    result = AxisymmetricRKC().run(stretch, start, ck.StopCriteria(max_time=40.0))
    assert not result.steady and "continuous elongation" in result.reason
    relax = lambda x: -(x - start.nodes)  # relaxes to the start: steady
    result = AxisymmetricRKC().run(relax, spheroid(1.1, 0.95), ck.StopCriteria())
    assert result.steady and np.abs(result.points - start.nodes).max() < 0.05


def test_unresolved_meridian_and_bad_parameters_are_reported():
    m = spheroid(1.0, 1.0, 17)
    zigzag = m.nodes.copy()
    zigzag[8, 1] -= 0.9  # a spike: the meridian turns by ~160° there
    with pytest.raises(ConvergenceError, match="no longer resolved"):
        check_resolved(m.with_nodes(zigzag), None)
    with pytest.raises(ConvergenceError, match="wall"):
        check_resolved(m, 0.99)
    with pytest.raises(ParameterError):
        run_axisymmetric(ck.get_law("nh"), 0.5, -1.0)
    with pytest.raises(ParameterError):
        run_axisymmetric(ck.get_law("nh"), 2.0, 0.1)


def test_carried_compression_is_a_stiffer_model_option():
    relaxed = run_axisymmetric(ck.get_law("nh"), 0.9, 0.05).summary()  # tension field, the default
    carried = run_axisymmetric(ck.get_law("nh"), 0.9, 0.05, wrinkling=False).summary()
    assert carried["steady"] and relaxed["steady"] and carried["compressed_fraction"] > 0.1
    assert carried["wrinkling"] is False and relaxed["wrinkling"] is True
    assert relaxed["Lp"] < carried["Lp"] - 0.01  # measured 0.152 against 0.178: a different model


def test_bending_stiffness_set_on_the_simulation_rounds_the_rear():
    """k_b reaches the meridian solver through the Simulation (the membrane's parameter, both solvers),
    and a small one makes the carried-compression parachute shallower (33 nodes: L_p/ℓ 0.178 → 0.107)."""
    def run(kb: float) -> dict:
        return ck.Simulation(ck.get_law("nh"), ck.CircularChannel(), 0.9, 0.05, nodes=33, bending_modulus=kb,
                             solver=AxisymmetricSolver(wrinkling=False)).run().summary()
    flat, bent = run(0.0), run(0.005)
    assert flat["steady"] and bent["steady"] and bent["bending_modulus"] == 0.005
    assert bent["Lp"] < flat["Lp"] - 0.05
