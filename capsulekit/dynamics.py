"""Time integration of the membrane nodes, dx/dt = u(x) (paper eq. 9, physics.md §4).

The fluid–structure coupling is hidden behind one callable, ``velocity(points) -> (n, 3)``, the
velocity of every membrane node in the frame the solver integrates in (the capsule-centroid frame
for channels). A :class:`Solver` advances the node positions with it and decides when the steady
state is reached or that there is none:

- steady state (paper §III D): the capsule area varies by less than ``5e-4 · 4πa²`` over a
  nondimensional time window of 1 (``area_window``), after at least ``min_time``; in channels the
  largest node speed must also be small, in simple shear the Taylor deformation D12 and the
  inclination must also have settled over the window (the area alone stops small-Ca shear runs early);
- no steady state (continuous elongation of NH capsules above Ca_max, paper Fig. 4): the length
  exceeds ``max_length`` (in units of the length scale), or ``max_time`` passes while it still grows.

Two solvers share the bookkeeping: :class:`AdaptiveRK23` (Bogacki–Shampine 3(2) pair with
error-per-step control on node positions, the default) and :class:`FixedStepEuler` (forward Euler
at a fixed step, the paper's scheme of Δt V/ℓ = 5×10⁻⁵, kept for the benchmark). Other schemes
(implicit, Newton–Krylov steady state) implement the same :class:`Solver` protocol.

Every run ends with a :class:`RunResult` whose ``outcome`` (:mod:`capsulekit.outcomes`) says why: the
solvers turn a :class:`~capsulekit.errors.ConvergenceError` met on the way (a non-finite velocity, a step
underflow, a crossed wall reported by the progress callback) and a :class:`KeyboardInterrupt` into the
outcome of the last accepted state, so that what was computed up to there is kept.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple, Protocol

import numpy as np

from capsulekit._typing import BoolArray
from capsulekit.errors import ConvergenceError, ParameterError
from capsulekit.geometry.mesh import Array, SurfaceMesh
from capsulekit.observables import taylor_deformation

log = logging.getLogger(__name__)

Velocity = Callable[[Array], Array]


@dataclass(frozen=True)
class StopCriteria:
    """When a run stops (times in units of ℓ/V, lengths in units of ℓ, areas of ℓ²).

    Parameters
    ----------
    area_tolerance
        Steady when the area varies by less than ``area_tolerance · reference_area`` over
        ``area_window`` (paper: 5×10⁻⁴ of 4πa² over Vt/ℓ = 1).
    area_window
        Length of that window.
    min_time
        No steady state is declared before this time.
    max_time
        The run stops here; ``steady`` is False then.
    max_length
        Continuous elongation is declared when the capsule length exceeds this.
    speed_tolerance
        Also require the largest node speed (integration frame) below this [V]; None to skip (simple
        shear, where the membrane tank-treads at steady state). The area criterion alone is weak at
        small Ca, where the area hardly changes while the shape still settles.
    elongation_window, elongation_rate
        Continuous elongation is also declared, before ``max_length``, when over each of the last
        three ``elongation_window`` the length grew by more than ``elongation_rate`` × L per unit
        time, each time by at least 0.999 × as much as over the window before (growth that does
        not slow down). An exponential approach to a steady state decelerates by e^{−w/τ}: to pass,
        it would need τ > 1000 w (2000 at the default w = 2) and so, at the default rate, more than
        2.5e-3 × 2000 = 5 L still to grow: an elongation without bound for any practical purpose.
        Only a capsule longer than at the start is tested: a confined capsule started as the elongated
        spheroid first contracts, and its regrowth accelerates for a while before it settles (NH,
        a/ℓ = 1.1, Ca = 0.07875, square, 2562 nodes: increments 0.047, 0.058, 0.075 at L = 3.02 < 3.29,
        then steady at L = 3.22). Off by default (None): the S-shaped approach of a confined capsule
        can pass it even past its start length (NH a/ℓ = 1.0, Ca = 0.12187, square, 642 nodes: called
        elongating at L = 2.88 > 2.47, steady at L = 2.90 when continued), so only ``max_length`` and
        ``max_time`` decide by default; set a window to stop clear runaways early.
    deformation_tolerance, angle_tolerance_deg
        Also require the Taylor deformation D12 to vary by less than ``deformation_tolerance`` and
        its inclination by less than ``angle_tolerance_deg`` [degrees] over the window; None to skip
        (the default; simple shear sets them, the shear-plane D12 means nothing in a channel).
    """

    area_tolerance: float = 5e-4
    area_window: float = 1.0
    min_time: float = 1.0
    max_time: float = 40.0
    max_length: float = 8.0
    speed_tolerance: float | None = 0.02
    elongation_window: float | None = None
    elongation_rate: float = 2.5e-3
    deformation_tolerance: float | None = None
    angle_tolerance_deg: float | None = None

    def __post_init__(self) -> None:
        for name in ("area_tolerance", "area_window", "max_time", "max_length"):
            if not getattr(self, name) > 0:
                raise ParameterError(f"{name} must be positive, got {getattr(self, name)!r}")
        for name in ("speed_tolerance", "elongation_window", "deformation_tolerance", "angle_tolerance_deg"):
            value = getattr(self, name)
            if value is not None and not value > 0:
                raise ParameterError(f"{name} must be positive or None, got {value!r}")
        if not self.min_time >= 0:
            raise ParameterError(f"min_time must be non-negative, got {self.min_time!r}")


@dataclass
class History:
    """Time series recorded at every accepted step (plain lists, appended by the solver)."""

    time: list[float] = field(default_factory=list)
    area: list[float] = field(default_factory=list)
    volume: list[float] = field(default_factory=list)
    length: list[float] = field(default_factory=list)
    max_speed: list[float] = field(default_factory=list)
    step: list[float] = field(default_factory=list)
    deformation: list[float] = field(default_factory=list)
    angle_deg: list[float] = field(default_factory=list)
    centroid_x: list[float] = field(default_factory=list)
    centroid_y: list[float] = field(default_factory=list)

    def append(self, t: float, mesh: SurfaceMesh, u: Array, dt: float) -> None:
        centroid = mesh.centroid
        self.centroid_x.append(float(centroid[0]))
        self.centroid_y.append(float(centroid[1]))
        self.time.append(t)
        self.area.append(mesh.area)
        self.volume.append(mesh.volume)
        self.length.append(float(np.ptp(mesh.points[:, 2])))
        self.max_speed.append(float(np.linalg.norm(u, axis=1).max()))
        self.step.append(dt)
        shear_plane = taylor_deformation(mesh)
        self.deformation.append(shear_plane["D12"])
        self.angle_deg.append(shear_plane["angle_deg"])


class Verdict(NamedTuple):
    """Why a run stops: ``steady``, the human ``reason`` and the ``outcome`` name (:mod:`capsulekit.outcomes`)."""

    steady: bool
    reason: str
    outcome: str


@dataclass(frozen=True)
class RunResult:
    """End of a run: the last accepted node positions and why it stopped.

    ``outcome`` is one of :data:`capsulekit.outcomes.OUTCOMES` (default: ``steady`` or
    ``no-steady-state`` from ``steady``); ``points`` are the final steady shape only when ``steady``.
    """

    points: Array
    steady: bool
    reason: str
    time: float
    steps: int
    velocity_evaluations: int
    history: History
    wall_time_s: float
    outcome: str = ""

    def __post_init__(self) -> None:
        if not self.outcome:
            object.__setattr__(self, "outcome", "steady" if self.steady else "no-steady-state")


def failure_verdict(error: BaseException) -> Verdict:
    """The verdict of a run stopped by ``error``: a :class:`~capsulekit.errors.ConvergenceError` (its
    ``outcome``) or a :class:`KeyboardInterrupt` (``interrupted``)."""
    if isinstance(error, KeyboardInterrupt):
        return Verdict(False, "interrupted (Ctrl-C or SIGTERM)", "interrupted")
    return Verdict(False, str(error), getattr(error, "outcome", "diverged"))


def ending(run: RunResult) -> dict:
    """The summary keys that say how ``run`` ended: ``steady``, ``outcome``, ``reason`` and ``state``
    (``"steady state"``, or the last accepted state and its time), JSON-ready."""
    state = "steady state" if run.steady else f"last accepted state (t = {run.time:.4g})"
    return {"steady": bool(run.steady), "outcome": run.outcome, "reason": run.reason, "state": state}


def stop_reason(history: History, criteria: StopCriteria, reference_area: float) -> Verdict | None:
    """The :class:`Verdict` when the run should stop, None to go on."""
    t = history.time[-1]
    if history.length[-1] > criteria.max_length:
        return Verdict(False, f"no steady state: continuous elongation (L = {history.length[-1]:.3g} > "
                              f"{criteria.max_length})", "no-steady-state")
    if t >= max(criteria.min_time, criteria.area_window):
        times = np.asarray(history.time)
        recent = times >= t - criteria.area_window
        variation = _spread(history.area, recent)
        speed = history.max_speed[-1]
        slow = criteria.speed_tolerance is None or speed < criteria.speed_tolerance
        settled = (_settled(history.deformation, recent, criteria.deformation_tolerance)
                   and _settled(history.angle_deg, recent, criteria.angle_tolerance_deg))
        if variation < criteria.area_tolerance * reference_area and slow and settled:
            reason = (f"steady: area varied by {variation / reference_area:.2e} of the initial area "
                      f"over the last {criteria.area_window:g} time units; largest node speed {speed:.2e}")
            if criteria.deformation_tolerance is not None or criteria.angle_tolerance_deg is not None:
                reason += (f"; D12 varied by {_spread(history.deformation, recent):.1e}, "
                           f"the angle by {_spread(history.angle_deg, recent):.2f} deg")
            return Verdict(True, reason, "steady")
    elongating = _steady_elongation(history, criteria)
    if elongating is not None:
        return Verdict(False, elongating, "no-steady-state")
    if t >= criteria.max_time:
        growth = history.length[-1] - np.interp(t - criteria.area_window, history.time, history.length)
        kind = "length still growing" if growth > 0 else "area still varying"
        return Verdict(False, f"no steady state by t = {t:.3g} ({kind}: dL = {growth:.2e} over the last window)",
                       "max-time")
    return None


def _steady_elongation(history: History, criteria: StopCriteria) -> str | None:
    """The no-steady-state reason when the length grows without slowing down (see StopCriteria)."""
    w, t = criteria.elongation_window, history.time[-1]
    if w is None or t < max(criteria.min_time, 3 * w):
        return None
    L = np.interp([t - 3 * w, t - 2 * w, t - w, t], history.time, history.length)
    growth = np.diff(L)
    if L[-1] <= history.length[0]:  # regrowth after an initial contraction (an elongated start shape)
        return None
    if np.all(growth > criteria.elongation_rate * w * L[-1]) and np.all(growth[1:] >= 0.999 * growth[:-1]):
        return (f"no steady state: continuous elongation (L = {L[-1]:.3g} grew by "
                f"{', '.join(f'{g:.2e}' for g in growth)} over the last three windows of {w:g}, not slowing)")
    return None


def _spread(series: list[float], recent: BoolArray) -> float:
    window = np.asarray(series)[recent]
    return float(window.max() - window.min())


def _settled(series: list[float], recent: BoolArray, tolerance: float | None) -> bool:
    return tolerance is None or _spread(series, recent) < tolerance


class Solver(Protocol):
    """Advances node positions with a velocity callable until a stop criterion is met; returns a
    :class:`RunResult` for every ending, a failure (:func:`failure_verdict`) included."""

    def run(self, velocity: Velocity, mesh: SurfaceMesh, criteria: StopCriteria, *,
            progress: Callable[[float, SurfaceMesh], None] | None = None) -> RunResult: ...


def accept_step(history: History, mesh: SurfaceMesh, x: Array, u: Array, t: float, dt: float,
                criteria: StopCriteria, progress: Callable[[float, SurfaceMesh], None] | None):
    """Record an accepted step, report progress, and return the stop verdict (None: go on)."""
    current = mesh.with_points(x)
    history.append(t, current, u, dt)
    if progress is not None:
        progress(t, current)
    return stop_reason(history, criteria, mesh.area)


def finish_run(points, verdict: Verdict, t, steps, evals, history, start) -> RunResult:
    """The RunResult of a run that stops with ``verdict``."""
    return RunResult(points=points, steady=verdict.steady, reason=verdict.reason, time=t, steps=steps,
                     velocity_evaluations=evals, history=history, wall_time_s=time.perf_counter() - start,
                     outcome=verdict.outcome)


# Bogacki–Shampine 3(2) tableau (Bogacki & Shampine 1989), first same as last.
_BS_A = ((0.5,), (0.0, 0.75), (2 / 9, 1 / 3, 4 / 9))
_BS_E = (-5 / 72, 1 / 12, 1 / 9, -1 / 8)  # b − b̂: third- minus second-order weights


@dataclass(frozen=True)
class AdaptiveRK23:
    """Explicit Bogacki–Shampine 3(2) with step-size control.

    The local error estimate (third- minus second-order solution) is kept below ``tolerance`` times
    the mean element size, in the max norm over nodes; the step grows by at most ``max_growth``.
    Explicit schemes are limited by the membrane stiffness to Δt ≲ c Ca h (physics.md §4): the error
    control finds that limit by itself.

    Parameters
    ----------
    tolerance
        Local error per step relative to the mean edge length.
    first_step, max_step
        Initial and largest step [ℓ/V].
    """

    tolerance: float = 1e-3
    first_step: float = 1e-3
    max_step: float = 0.2
    max_growth: float = 2.0

    def run(self, velocity, mesh, criteria, *, progress=None):
        start = time.perf_counter()
        x, t, dt = mesh.points.copy(), 0.0, self.first_step
        h_ref = float(mesh.edge_lengths.mean())
        history = History()
        evals, steps, rejected = 0, 0, 0
        try:
            k1 = velocity(x)
            evals += 1
            history.append(t, mesh, k1, 0.0)
            while True:
                k2 = velocity(x + dt * _BS_A[0][0] * k1)
                k3 = velocity(x + dt * _BS_A[1][1] * k2)
                x_new = x + dt * (_BS_A[2][0] * k1 + _BS_A[2][1] * k2 + _BS_A[2][2] * k3)
                k4 = velocity(x_new)
                evals += 3
                err = dt * (_BS_E[0] * k1 + _BS_E[1] * k2 + _BS_E[2] * k3 + _BS_E[3] * k4)
                ratio = float(np.abs(err).max() / (self.tolerance * h_ref))
                if not np.isfinite(ratio):
                    raise ConvergenceError(f"non-finite velocity at t = {t:.4g}: the membrane blew up")
                if ratio <= 1.0:
                    x, k1, t = x_new, k4, t + dt
                    steps += 1
                    verdict = accept_step(history, mesh, x, k1, t, dt, criteria, progress)
                    if verdict is not None:
                        return finish_run(x, verdict, t, steps, evals, history, start)
                else:
                    rejected += 1
                factor = 0.9 * ratio ** (-1.0 / 3.0) if ratio > 0 else self.max_growth
                dt = float(np.clip(dt * factor, 0.2 * dt, self.max_growth * dt))
                dt = min(dt, self.max_step, criteria.max_time - t + 1e-12)
                if dt < 1e-10:
                    raise ConvergenceError(f"step size underflow at t = {t:.4g} after {rejected} rejections")
        except (ConvergenceError, KeyboardInterrupt) as err:
            return finish_run(x, failure_verdict(err), t, steps, evals, history, start)


@dataclass(frozen=True)
class FixedStepEuler:
    """Forward Euler at a fixed step: the paper's scheme (Δt V/ℓ = 5×10⁻⁵, Hu et al. 2013 §III C).

    Parameters
    ----------
    step
        Δt [ℓ/V].
    max_steps
        Stop after this many steps (for timing a fixed number of steps); None runs to the criteria.
    """

    step: float = 5e-5
    max_steps: int | None = None

    def run(self, velocity, mesh, criteria, *, progress=None):
        start = time.perf_counter()
        x, t, steps = mesh.points.copy(), 0.0, 0
        history = History()
        try:
            while True:
                u = velocity(x)
                if not np.all(np.isfinite(u)):
                    raise ConvergenceError(f"non-finite velocity at t = {t:.4g}")
                if steps == 0:
                    history.append(t, mesh, u, 0.0)
                x, t, steps = x + self.step * u, t + self.step, steps + 1
                verdict = accept_step(history, mesh, x, u, t, self.step, criteria, progress)
                if self.max_steps is not None and steps >= self.max_steps:
                    verdict = Verdict(False, f"stopped after {steps} fixed steps", "max-time")
                if verdict is not None:
                    return finish_run(x, verdict, t, steps, steps, history, start)
        except (ConvergenceError, KeyboardInterrupt) as err:
            return finish_run(x, failure_verdict(err), t, steps, steps, history, start)
