"""Steady-state extrapolation of a relaxing trajectory (reduced-rank extrapolation, residual form).

Near a steady state x* the node velocity is linear in the distance to it, u(x) ≈ J (x − x*), and once
the time integrator has damped the stiff membrane modes the remaining distance lies mostly in the few
slow modes of J (the capsule's shape relaxing over O(1) ℓ/V: the long tail of the approach to the
steady state, docs/benchmarks.md). Any affine combination of visited states x̂ = Σ γ_i x_i (Σ γ_i = 1)
then has the velocity u(x̂) ≈ Σ γ_i u_i, already known from the integration; the γ minimising
‖Σ γ_i u_i‖₂ cancel the slow modes the samples span and x̂ is a shortcut to the steady state. This is
Sidi's reduced-rank extrapolation (RRE) written on the residuals, equivalently one GMRES step on the
equation u(x) = 0 with the time stepper as its preconditioner (Sidi 2017, *Vector Extrapolation
Methods with Applications*, SIAM, ch. 1–2; Jbilou & Sadok 2000, J. Comput. Appl. Math. 122, 149).

A jump is only a shortcut: it is kept when the velocity at x̂, computed afresh, is smaller than at
the last accepted state by the ratio :attr:`SteadyExtrapolation.accept_ratio`, and the run then goes
on with the same integrator and the same stop criteria, so the state a run ends in is a steady state
by exactly the test a run without jumps passes (the stop criteria's window sees the jump as an
instantaneous change of area: a run stops no earlier than one window after its last jump unless the
jump changed nothing measurable). The time series of a run with jumps is therefore not a trajectory:
only its end is physical.
"""

from __future__ import annotations

import logging
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from capsulekit._typing import Array
from capsulekit.errors import ParameterError

log = logging.getLogger(__name__)


def residual_minimising_weights(residuals: Array) -> Array:
    """The affine weights γ (Σ γ_i = 1) minimising ‖Σ γ_i r_i‖₂ (reduced-rank extrapolation).

    Parameters
    ----------
    residuals
        ``(m, n)``: the velocities u(x_i) of ``m`` states, flattened.

    Returns
    -------
    (m,) weights; directions the samples do not resolve (singular values below 1e-10 of the
    largest) are left out (a least-squares minimum-norm solution in the differences r_i − r_m).
    """
    r = np.asarray(residuals, dtype=float)
    if r.ndim != 2 or r.shape[0] < 2:
        raise ParameterError(f"need at least two residual vectors as an (m, n) array, got shape {r.shape}")
    differences = (r[:-1] - r[-1]).T
    c, *_ = np.linalg.lstsq(differences, -r[-1], rcond=1e-10)
    return np.append(c, 1.0 - c.sum())


@dataclass(frozen=True)
class SteadyExtrapolation:
    """When and how a time integrator jumps ahead to the steady state (module docstring).

    Parameters
    ----------
    samples
        Number of the most recent accepted states combined (m; m − 1 slow modes eliminated).
    every
        A jump is tried when this many states were accepted since the last try.
    accept_ratio
        A jump is kept when the largest node speed at x̂ is below this fraction of the last accepted
        state's; otherwise it is discarded (one velocity evaluation lost) and the run goes on.
    below_speed
        Only states whose largest node speed is below this [V] are sampled (the early transient from
        rest is far from linear); None samples all.
    """

    samples: int = 6
    every: int = 3
    accept_ratio: float = 0.5
    below_speed: float | None = 0.2
    on: str = "velocities"
    steady_steps: bool = False

    def __post_init__(self) -> None:
        if self.samples < 2:
            raise ParameterError(f"samples must be at least 2, got {self.samples!r}")
        if self.every < 1:
            raise ParameterError(f"every must be at least 1, got {self.every!r}")
        if not 0.0 < self.accept_ratio < 1.0:
            raise ParameterError(f"accept_ratio must lie in (0, 1), got {self.accept_ratio!r}")
        if self.below_speed is not None and not self.below_speed > 0:
            raise ParameterError(f"below_speed must be positive or None, got {self.below_speed!r}")

    def tracker(self) -> ExtrapolationTracker:
        """A fresh per-run sample store."""
        return ExtrapolationTracker(self)


@dataclass
class ExtrapolationTracker:
    """The samples of one run and its count of jumps tried and kept."""

    policy: SteadyExtrapolation
    states: deque = field(init=False)
    velocities: deque = field(init=False)
    since_try: int = 0
    tried: int = 0
    kept: int = 0

    def __post_init__(self) -> None:
        self.states = deque(maxlen=self.policy.samples)
        self.velocities = deque(maxlen=self.policy.samples)

    def observe(self, x: Array, u: Array, dt: float = 0.0, max_step: float = 0.0) -> Array | None:
        """Record an accepted state and its velocity; return a proposed jump x̂ or None."""
        if self.policy.steady_steps and dt < max_step * (1 - 1e-9):
            self.states.clear(); self.velocities.clear()
            return None
        speed = float(np.linalg.norm(u.reshape(len(u), -1), axis=1).max())
        if self.policy.below_speed is not None and speed >= self.policy.below_speed:
            return None
        self.states.append(x.copy())
        self.velocities.append(u.copy())
        self.since_try += 1
        if len(self.states) < self.policy.samples or self.since_try < self.policy.every:
            return None
        self.since_try = 0
        self.tried += 1
        if self.policy.on == "states":
            states = np.stack([v.ravel() for v in self.states])
            gamma = residual_minimising_weights(np.diff(states, axis=0))
            return np.tensordot(gamma, np.stack(self.states)[1:], axes=1)
        gamma = residual_minimising_weights(np.stack([v.ravel() for v in self.velocities]))
        return np.tensordot(gamma, np.stack(self.states), axes=1)

    def verdict(self, u_last: Array, u_jump: Array) -> bool:
        """Whether the jump is kept (its speed below ``accept_ratio`` × the last state's); a kept jump
        starts a new set of samples."""
        def speed(u: Array) -> float:
            return float(np.linalg.norm(u.reshape(len(u), -1), axis=1).max())
        keep = bool(np.all(np.isfinite(u_jump))) and speed(u_jump) < self.policy.accept_ratio * speed(u_last)
        log.debug("extrapolation %d: largest node speed %.3e at the jump, %.3e before: %s", self.tried,
                  speed(u_jump), speed(u_last), "kept" if keep else "discarded")
        if keep:
            self.kept += 1
            self.states.clear()
            self.velocities.clear()
        return keep
