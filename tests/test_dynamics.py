"""Time integrators and stop criteria on velocity fields with known solutions."""

import numpy as np
import pytest

import capsulekit as ck
from capsulekit.dynamics import AdaptiveRK23, FixedStepEuler, StopCriteria


def relaxation(target, rate):
    """u = −k (x − x*): x(t) = x* + (x0 − x*) e^{−kt}."""
    return lambda x: -rate * (x - target)


def test_rk23_follows_the_exact_relaxation_and_reaches_steady_state():
    sphere = ck.icosphere(2)
    target = sphere.points * [1.0, 1.0, 1.3]
    criteria = StopCriteria(min_time=1.0, max_time=30.0)
    result = AdaptiveRK23(tolerance=1e-5).run(relaxation(target, 2.0), sphere, criteria)
    assert result.steady and "steady" in result.reason
    exact = target + (sphere.points - target) * np.exp(-2.0 * result.time)
    assert np.abs(result.points - exact).max() < 1e-4
    # the criterion: area varies by less than 5e-4 of the initial area over the last unit of time
    t = np.asarray(result.history.time)
    a = np.asarray(result.history.area)[t >= result.time - 1.0]
    assert np.ptp(a) < 5e-4 * sphere.area
    assert result.velocity_evaluations >= 3 * result.steps + 1  # FSAL: 3 new stages per attempt


def test_rk23_error_shrinks_with_the_tolerance():
    """Error-per-step control: the global error at fixed t falls with the tolerance."""
    sphere = ck.icosphere(1)
    target = sphere.points * 1.5
    errors = []
    for tol in (1e-3, 1e-4, 1e-5):
        res = AdaptiveRK23(tolerance=tol, first_step=1e-2).run(
            relaxation(target, 3.0), sphere, StopCriteria(min_time=0.5, max_time=1.0, area_tolerance=1e-12))
        exact = target + (sphere.points - target) * np.exp(-3.0 * res.time)
        errors.append(np.abs(res.points - exact).max())
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 1e-5


def test_continuous_elongation_is_not_called_steady():
    sphere = ck.icosphere(1)
    stretch = lambda x: np.stack([0 * x[:, 0], 0 * x[:, 1], 0.5 * x[:, 2]], axis=1)
    result = AdaptiveRK23().run(stretch, sphere, StopCriteria(max_length=5.0))
    assert not result.steady and "continuous elongation" in result.reason
    # slow growth that never reaches the length limit: reported at max_time
    slow = lambda x: 0.02 * stretch(x)
    result = AdaptiveRK23().run(slow, sphere, StopCriteria(max_time=3.0, area_tolerance=1e-6))
    assert not result.steady and "length still growing" in result.reason


def test_elongation_that_does_not_slow_down_is_caught_before_max_length():
    """Uniform axial stretching at a constant rate: no steady state long before L reaches
    max_length; a slow exponential approach (time constant 20, increments shrinking by e^{-0.1}
    per window) is not mistaken for it and runs on to max_time."""
    sphere = ck.icosphere(1)
    stretch = lambda x: np.stack([0 * x[:, 0], 0 * x[:, 1], 0.05 * np.sign(x[:, 2]) + 0 * x[:, 2]], axis=1)
    result = AdaptiveRK23().run(stretch, sphere, StopCriteria(max_length=100.0, max_time=30.0, elongation_window=2.0))
    assert not result.steady and "not slowing" in result.reason and result.time < 7.0
    target = sphere.points * [1.0, 1.0, 2.0]
    slow = relaxation(target, 1 / 20)
    result = AdaptiveRK23().run(slow, sphere, StopCriteria(max_length=100.0, max_time=12.0, area_tolerance=1e-9,
                                                           elongation_window=2.0))
    assert not result.steady and "no steady state by t = 12" in result.reason
    assert StopCriteria(elongation_window=None).elongation_window is None
    with pytest.raises(ck.ParameterError):
        StopCriteria(elongation_window=0.0)


def test_shear_criteria_wait_for_the_inclination_and_the_deformation():
    """A rigid rotation about z keeps the area and D12 fixed: steady for the area criterion alone,
    never steady once the inclination must settle. A relaxation seen through D12 only (area
    tolerance made useless) stops once D12 has settled to the tolerance over the window."""
    ellipsoid = ck.icosphere(2).with_points(ck.icosphere(2).points * [1.3, 0.8, 1.0])
    rotation = lambda x: 0.2 * np.stack([-x[:, 1], x[:, 0], 0 * x[:, 2]], axis=1)
    area_only = StopCriteria(min_time=1.0, max_time=4.0, speed_tolerance=None)
    assert AdaptiveRK23().run(rotation, ellipsoid, area_only).steady
    with_angle = StopCriteria(min_time=1.0, max_time=4.0, speed_tolerance=None, angle_tolerance_deg=0.1)
    result = AdaptiveRK23().run(rotation, ellipsoid, with_angle)
    assert not result.steady and result.time >= 4.0
    assert np.ptp(result.history.angle_deg[-5:]) > 0  # the angle kept turning: 0.2 rad per unit time

    sphere = ck.icosphere(2)
    target = sphere.points * [1.3, 0.8, 1.0]
    d12 = StopCriteria(min_time=1.0, max_time=30.0, area_tolerance=1.0, speed_tolerance=None,
                       deformation_tolerance=1e-4)
    result = AdaptiveRK23(tolerance=1e-5).run(relaxation(target, 1.0), sphere, d12)
    assert result.steady and "D12 varied by" in result.reason
    t = np.asarray(result.history.time)
    recent = np.asarray(result.history.deformation)[t >= result.time - 1.0]
    assert np.ptp(recent) < 1e-4
    # the D12 variation over a unit window of x* + (x0 − x*)e^{−t} falls below 1e-4 only after t ≈ 7
    assert result.time > 6.0
    with pytest.raises(ck.ParameterError):
        StopCriteria(deformation_tolerance=0.0)


def test_fixed_step_euler_is_first_order_and_stops_after_max_steps():
    sphere = ck.icosphere(1)
    target = sphere.points * 1.2
    errs = []
    for dt in (1e-2, 5e-3):
        res = FixedStepEuler(step=dt, max_steps=round(0.5 / dt)).run(
            relaxation(target, 1.0), sphere, StopCriteria())
        assert res.steps == round(0.5 / dt) and not res.steady
        exact = target + (sphere.points - target) * np.exp(-res.time)
        errs.append(np.abs(res.points - exact).max())
    assert errs[0] / errs[1] == pytest.approx(2.0, rel=0.05)


def test_a_blow_up_ends_the_run_diverged_at_the_last_accepted_state_and_bad_criteria_are_refused():
    sphere = ck.icosphere(1)
    result = AdaptiveRK23().run(lambda x: np.full_like(x, np.nan), sphere, StopCriteria())
    assert (result.outcome, result.steady, result.steps) == ("diverged", False, 0)
    assert "non-finite velocity" in result.reason and np.array_equal(result.points, sphere.points)
    with pytest.raises(ck.ParameterError):
        StopCriteria(max_time=-1)


def test_the_regrowth_after_an_initial_contraction_is_not_called_elongation():
    """A confined capsule started as an elongated spheroid contracts first, then its length regrows
    faster and faster for a while before settling (measured: NH a/ℓ 1.1, Ca 0.07875, square); only
    growth past the start length is tested for continuous elongation."""
    from capsulekit.dynamics import History, _steady_elongation

    assert StopCriteria().elongation_window is None  # off by default: it can misfire (docstring)
    criteria = StopCriteria(elongation_window=2.0)
    t = np.linspace(0.0, 7.0, 71)
    regrowth = 2.9 + 0.004 * np.maximum(t - 1.0, 0.0) ** 2  # accelerating, still below the start
    history = History(time=list(t), length=[3.29, *regrowth[1:]])
    assert _steady_elongation(history, criteria) is None
    history.length[0] = 2.9  # the same growth from a start shorter than now: elongation
    assert "not slowing" in _steady_elongation(history, criteria)
