"""Runge–Kutta–Chebyshev time steps for the stiff membrane relaxation (physics.md §4).

In a channel the node velocity is u = u∞ + M F(x): M, the boundary-integral mobility, is symmetric
positive definite and the elastic stiffness −∂F/∂x is symmetric positive semi-definite where the
membrane is in tension, so the Jacobian M ∂F/∂x has (nearly) real, negative eigenvalues of size up
to ρ ≈ G_s/(μ h). Explicit RK schemes then need Δt ≲ 2.5/ρ ∝ Ca h. The second-order RKC scheme of
Sommeijer, Shampine & Verwer (1997, J. Comput. Appl. Math. 88, 315) stretches the real stability
interval to β(s) ≈ 0.65 s² with s stages (s evaluations per step), so a stable step costs O(√ρΔt)
evaluations instead of O(ρΔt): it is explicit, needs no linear solve, and is the right tool for the
long, parabolic approach to the steady state of a confined capsule. The step size is chosen for
accuracy by the scheme's embedded error estimate; the number of stages for stability from a power
estimate of ρ (nonlinear power iteration on the velocity itself, refreshed every ``refresh_rho``
steps). In unbounded shear the rotation adds only small imaginary parts to that spectrum: RKC2
gives RK23's D12 and angle there too, 3.8× faster (docs/benchmarks.md).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from capsulekit._typing import Array
from capsulekit.dynamics import (
    History,
    RunResult,
    StopCriteria,
    Verdict,
    accept_step,
    failure_verdict,
    finish_run,
)
from capsulekit.errors import ConvergenceError

DAMPING = 2.0 / 13.0  # ε of Verwer et al.: keeps the stability polynomial strictly inside (−1, 1)


def rkc_coefficients(s: int, eps: float = DAMPING) -> dict[str, np.ndarray]:
    """Coefficients μ̃_1 and μ_j, ν_j, μ̃_j, γ̃_j (j = 2..s) of the damped 2nd-order RKC scheme.

    With Chebyshev polynomials T_j, w0 = 1 + ε/s², w1 = T_s'(w0)/T_s''(w0),
    b_j = T_j''(w0)/T_j'(w0)² (b_0 = b_1 = b_2), a_j = 1 − b_j T_j(w0):
    μ̃_1 = b_1 w1, μ_j = 2 b_j w0/b_{j−1}, ν_j = −b_j/b_{j−2}, μ̃_j = 2 b_j w1/b_{j−1},
    γ̃_j = −a_{j−1} μ̃_j (Sommeijer et al. 1997, eqs. 2.4–2.6). Also the stage abscissae c_j.
    """
    if s < 2:
        raise ValueError("RKC needs at least 2 stages")
    w0 = 1.0 + eps / s**2
    T, dT, d2T = np.zeros(s + 1), np.zeros(s + 1), np.zeros(s + 1)
    T[0], T[1], dT[1] = 1.0, w0, 1.0
    for j in range(2, s + 1):
        T[j] = 2 * w0 * T[j - 1] - T[j - 2]
        dT[j] = 2 * T[j - 1] + 2 * w0 * dT[j - 1] - dT[j - 2]
        d2T[j] = 4 * dT[j - 1] + 2 * w0 * d2T[j - 1] - d2T[j - 2]
    w1 = dT[s] / d2T[s]
    b = np.zeros(s + 1)
    b[2:] = d2T[2:] / dT[2:] ** 2
    b[0] = b[1] = b[2]
    a = 1.0 - b * T
    mu, nu, mut, gt = (np.zeros(s + 1) for _ in range(4))
    mut[1] = b[1] * w1
    for j in range(2, s + 1):
        mu[j] = 2 * b[j] * w0 / b[j - 1]
        nu[j] = -b[j] / b[j - 2]
        mut[j] = 2 * b[j] * w1 / b[j - 1]
        gt[j] = -a[j - 1] * mut[j]
    return {"mu": mu, "nu": nu, "mut": mut, "gt": gt}


def stability_bound(s: int, eps: float = DAMPING) -> float:
    """Real stability interval β(s) ≈ (2/3)(s² − 1)(1 − 2ε/15) of the damped scheme."""
    return 2.0 / 3.0 * (s**2 - 1) * (1.0 - 2.0 * eps / 15.0)


def stages_for(rho_dt: float, eps: float = DAMPING, safety: float = 1.2) -> int:
    """Fewest stages s ≥ 2 whose stability interval covers ``safety · ρΔt``."""
    s = 2
    while stability_bound(s, eps) < safety * rho_dt:
        s += 1
    return s


def spectral_radius(f, y: np.ndarray, fy: np.ndarray, v: np.ndarray | None = None,
                    iterations: int = 10) -> tuple[float, np.ndarray, int]:
    """Nonlinear power estimate of the Jacobian's spectral radius at y: ‖f(y + δv) − f(y)‖/δ‖v‖.

    Returns (ρ, the last direction, evaluations used). The perturbation is 1e-6 of ‖y‖.
    """
    rng = np.random.default_rng(0)
    v = rng.standard_normal(y.shape) if v is None else v
    delta = 1e-6 * max(float(np.linalg.norm(y)), 1.0)
    rho = 0.0
    for _ in range(iterations):
        v = v / np.linalg.norm(v)
        w = (f(y + delta * v) - fy) / delta
        rho = float(np.linalg.norm(w))
        v = w
    return rho, v, iterations


@dataclass(frozen=True)
class RKC2:
    """Second-order Runge–Kutta–Chebyshev with error control and stage-count selection.

    Parameters
    ----------
    tolerance
        Local error per step relative to the mean edge length (the scheme's embedded estimate).
    first_step, max_step
        Initial and largest step [ℓ/V].
    max_stages
        Upper bound on s (the step is cut instead).
    refresh_rho
        Re-estimate the spectral radius every this many accepted steps.
    """

    tolerance: float = 1e-3
    first_step: float = 1e-3
    max_step: float = 0.2
    max_stages: int = 60
    refresh_rho: int = 25

    def run(self, velocity, mesh, criteria: StopCriteria, *, progress=None) -> RunResult:
        start = time.perf_counter()
        history = History()

        def accept(x: Array, f: Array, t: float, dt: float) -> Verdict | None:
            return accept_step(history, mesh, x, f, t, dt, criteria, progress)

        x, verdict, t, steps, evals = self.integrate(
            velocity, mesh.points.copy(), h=float(mesh.edge_lengths.mean()), max_time=criteria.max_time,
            accept=accept, first=lambda f: history.append(0.0, mesh, f, 0.0))
        return finish_run(x, verdict, t, steps, evals, history, start)

    def integrate(self, velocity: Callable[[Array], Array], x: Array, *, h: float, max_time: float,
                  accept: Callable[[Array, Array, float, float], Verdict | None],
                  first: Callable[[Array], None] | None = None) -> tuple[Array, Verdict, float, int, int]:
        """The RKC2 loop on any node array ``x`` (3D mesh nodes, axisymmetric meridian nodes).

        ``first(u0)`` sees the initial velocity; ``accept(x, u, t, dt)`` is called after every
        accepted step and returns the stop :class:`~capsulekit.dynamics.Verdict` or None to go on (a
        :class:`~capsulekit.errors.ConvergenceError` or an interrupt on the way ends the loop with its
        :func:`~capsulekit.dynamics.failure_verdict` at the last accepted ``x``); ``h`` is
        the length the error tolerance is relative to. Returns (x, verdict, t, steps, evaluations).
        """
        t, dt, steps, evals = 0.0, self.first_step, 0, 0
        try:
            f0 = velocity(x)
            if first is not None:
                first(f0)
            rho, vec, used = spectral_radius(velocity, x, f0)
            evals += used + 1
            while True:
                s = stages_for(rho * dt)
                if s > self.max_stages:
                    s = self.max_stages
                    dt = stability_bound(s) / (1.2 * rho)
                c = rkc_coefficients(s)
                y_prev, y = x, x + c["mut"][1] * dt * f0
                for j in range(2, s + 1):
                    y_new = ((1 - c["mu"][j] - c["nu"][j]) * x + c["mu"][j] * y + c["nu"][j] * y_prev
                             + c["mut"][j] * dt * velocity(y) + c["gt"][j] * dt * f0)
                    y_prev, y = y, y_new
                f1 = velocity(y)
                evals += s
                est = (12.0 * (x - y) + 6.0 * dt * (f0 + f1)) / 15.0
                err = float(np.abs(est).max() / (self.tolerance * h))
                if not math.isfinite(err):
                    raise ConvergenceError(f"non-finite velocity at t = {t:.4g}: the membrane blew up")
                if err <= 1.0:
                    x, f0, t = y, f1, t + dt
                    steps += 1
                    verdict = accept(x, f0, t, dt)
                    if verdict is not None:
                        return x, verdict, t, steps, evals
                    if steps % self.refresh_rho == 0:
                        rho, vec, used = spectral_radius(velocity, x, f0, vec, iterations=3)
                        evals += used
                factor = 0.8 * err ** (-1.0 / 3.0) if err > 0 else 10.0
                dt = float(min(dt * min(max(factor, 0.1), 10.0), self.max_step, max_time - t + 1e-12))
                if dt < 1e-10:
                    raise ConvergenceError(f"step size underflow at t = {t:.4g}")
        except (ConvergenceError, KeyboardInterrupt) as err:
            return x, failure_verdict(err), t, steps, evals
