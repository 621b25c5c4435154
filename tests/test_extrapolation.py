"""Steady-state extrapolation: exact on linear relaxations, a shortcut RKC2 keeps only when it pays."""

import numpy as np
import pytest
import scipy.sparse as sp

import capsulekit as ck
from capsulekit.dynamics import StopCriteria
from capsulekit.errors import ParameterError
from capsulekit.extrapolation import SteadyExtrapolation, residual_minimising_weights
from capsulekit.rkc import RKC2


def test_weights_cancel_the_modes_the_samples_span():
    """x(t) = x* + Σₖ e^{λₖt} cₖ vₖ relaxing in 3 modes, u = J (x − x*): 4 samples give x* to rounding."""
    rng = np.random.default_rng(1)
    n = 40
    basis, _ = np.linalg.qr(rng.normal(size=(n, n)))
    rates = np.concatenate([[-0.3, -0.8, -2.0], -np.linspace(50, 500, n - 3)])
    J = basis @ np.diag(rates) @ basis.T
    target = rng.normal(size=n)
    amplitude = np.zeros(n)
    amplitude[:3] = rng.normal(size=3)  # only the slow modes are left (the stiff ones decayed)
    times = np.array([0.0, 0.4, 0.9, 1.5])
    states = np.array([target + basis @ (np.exp(rates * t) * amplitude) for t in times])
    velocities = (J @ (states - target).T).T
    gamma = residual_minimising_weights(velocities)
    assert gamma.sum() == pytest.approx(1.0, abs=1e-12)
    assert np.abs(gamma @ states - target).max() < 1e-9 * np.abs(states[0] - target).max()
    # with fewer samples than modes it is only a better guess: the error shrinks but does not vanish
    partial = residual_minimising_weights(velocities[-3:]) @ states[-3:]
    assert 1e-9 < np.abs(partial - target).max() < np.abs(states[-1] - target).max()


def test_weights_refuse_a_single_sample():
    with pytest.raises(ParameterError, match="at least two"):
        residual_minimising_weights(np.ones((1, 5)))


@pytest.mark.parametrize("kwargs", [{"samples": 1}, {"every": 0}, {"accept_ratio": 1.0}, {"below_speed": 0.0}])
def test_policy_is_validated(kwargs):
    with pytest.raises(ParameterError):
        SteadyExtrapolation(**kwargs)


def slow_and_stiff_relaxation():
    """u = −(k L + c I)(x − x*) on an icosphere: stiff graph-Laplacian modes (k λ_max ≈ 2e3) and a
    slow uniform mode of rate c = 0.5 (the long tail of a confined capsule's approach)."""
    mesh = ck.icosphere(2)
    e = mesh.edges
    n = mesh.n_points
    A = sp.coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    A = A + A.T
    L = (sp.diags(np.asarray(A.sum(axis=1)).ravel()) - A).tocsr()
    target = mesh.points * [1.0, 1.0, 1.3]
    return mesh, target, (lambda x: -(200.0 * (L @ (x - target)) + 0.5 * (x - target)))


def test_rkc2_with_extrapolation_reaches_the_same_steady_state_for_fewer_evaluations():
    mesh, target, f = slow_and_stiff_relaxation()
    criteria = StopCriteria(speed_tolerance=1e-4, area_tolerance=1e-6, max_time=60.0)
    plain = RKC2().run(f, mesh, criteria)
    jumping = RKC2(extrapolation=SteadyExtrapolation()).run(f, mesh, criteria)
    assert plain.steady and jumping.steady
    h = mesh.edge_lengths.mean()
    for run in (plain, jumping):  # both within the stop tolerance of x* (speed 1e-4 at rate 0.5: 2e-4)
        assert np.abs(run.points - target).max() < 2e-4
    jumps = sum(1 for dt in jumping.history.step[1:] if dt == 0.0)
    assert jumps >= 1
    # measured: 289 against 447 evaluations (0.65); the plain run stops at t = 2.34, the one that jumps
    # at t = 0.18 stops one window (1.0) later, at 1.22, and 6e3 times closer to x* (1e-11 against 7e-8)
    assert jumping.velocity_evaluations < 0.75 * plain.velocity_evaluations
    assert np.abs(jumping.points - target).max() < 0.1 * np.abs(plain.points - target).max()
    assert np.abs(jumping.points - target).max() < 1e-6 * h


def test_a_discarded_jump_leaves_the_trajectory_unchanged_and_costs_one_evaluation():
    """accept_ratio tiny: every proposal is evaluated and discarded; the run is the plain run."""
    mesh, _target, f = slow_and_stiff_relaxation()
    criteria = StopCriteria(speed_tolerance=1e-3, area_tolerance=1e-5, max_time=30.0)
    plain = RKC2().run(f, mesh, criteria)
    never = RKC2(extrapolation=SteadyExtrapolation(accept_ratio=1e-12)).run(f, mesh, criteria)
    np.testing.assert_array_equal(never.points, plain.points)
    assert never.steps == plain.steps and never.time == plain.time
    tried = never.velocity_evaluations - plain.velocity_evaluations
    assert tried >= 1
    assert not any(dt == 0.0 for dt in never.history.step[1:])
