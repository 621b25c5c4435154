"""Single-layer operators of the axisymmetric Stokes equations on panels of a generating curve.

For a density f on a surface of revolution with generating curve Γ, the single layer is

    S[f](x0) = (1/8π) ∫_Γ M(x0, x)·f(x) dl(x)        (M: :func:`capsulekit.axisym.kernels.ring_stokeslet`),

so that a disturbance velocity reads u_d = (1/μ)(−S_C[q] + S_B[φ]) (physics.md §3). Γ is cut into
panels; each panel carries points, arc-length weights and a linear map from the n unknowns (nodal values
of a spline, or one constant per panel) to the density at its points. :func:`layer_weights` evaluates
the kernel times the weights once for a set of targets; the result gives the matrix ``(T, 2, n, 2)``
(``S[f](x_t)_α = Σ_jβ A[t, α, j, β] f[j, β]``) or applies the operator to nodal values directly.

Quadrature (accuracy from the tests, not the names):
- far pairs: Q-point Gauss–Legendre per panel (level 0);
- near pairs, by the distance δ from the target to the panel over the panel length L: level ℓ splits
  the panel into 4^ℓ sub-panels, ℓ = 1 for δ/L < 1, 2 for δ/L < 1/4, 3 for δ/L < 1/16
  (:data:`NEAR_LEVELS`);
- the target's own panels (singular, :mod:`capsulekit.axisym.capsule_layer` and :mod:`~capsulekit.axisym.wall`):
  level-0 Gauss–Legendre plus
  a log correction from singularity subtraction.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from capsulekit._typing import Array, BoolArray, IntArray
from capsulekit.axisym import _numba, kernels

EIGHT_PI = 8.0 * np.pi
NEAR_LEVELS = (1.0, 0.25, 1.0 / 16.0)
"""Refine to level ℓ + 1 below the ℓ-th distance ratio δ/L."""

KERNELS: dict[str, tuple[Callable[..., Array], Callable[..., Array]]] = {
    "numpy": (kernels.ring_stokeslet, kernels.ring_stokeslet_outer),
    "numba": (_numba.ring_stokeslet, _numba.ring_stokeslet_outer),
}
"""Backends of the ring kernel: (broadcasting pairs, outer product); "numpy" is the reference."""


@dataclass(frozen=True, eq=False)
class PanelRule:
    """One quadrature level of a panel set.

    Attributes
    ----------
    points
        ``(S, P, 2)`` as (z, r).
    weights
        Arc-length weights ``(S, P)``.
    basis_z, basis_r
        ``(S, P, n)`` maps from the n unknowns to the axial and radial density at the points, or None
        for one constant density per panel (n = S).
    """

    points: Array
    weights: Array
    basis_z: Array | None = None
    basis_r: Array | None = None

    def density(self, f: Array) -> Array:
        """Density ``(S, P, 2)`` at the points from the unknowns ``f`` ``(n, 2)``."""
        if self.basis_z is None or self.basis_r is None:
            return np.broadcast_to(f[:, None, :], self.points.shape)
        return np.stack([self.basis_z @ f[:, 0], self.basis_r @ f[:, 1]], axis=-1)


@dataclass(eq=False)
class Panels:
    """A panel set: rules by level (built on demand by ``rule_at``), panel ends ``(S, 2, 2)``, unknowns."""

    rule_at: Callable[[int], PanelRule]
    ends: Array
    n_unknowns: int
    _rules: dict[int, PanelRule] = field(default_factory=dict)

    def rule(self, level: int) -> PanelRule:
        if level not in self._rules:
            self._rules[level] = self.rule_at(level)
        return self._rules[level]

    @property
    def n_panels(self) -> int:
        return len(self.ends)

    @property
    def lengths(self) -> Array:
        return self.rule(0).weights.sum(axis=1)


@dataclass(frozen=True, eq=False)
class Correction:
    """Extra weighted points of some targets: ``weights`` ``(k, P, 2, 2)`` (kernel × weight, 1/8π not
    included) for targets ``targets`` ``(k,)`` with their own basis rows ``(k, P, n)`` (None: constant
    panels ``panels`` ``(k,)``)."""

    targets: IntArray
    weights: Array
    basis_z: Array | None = None
    basis_r: Array | None = None
    panels: IntArray | None = None


@dataclass(frozen=True, eq=False)
class LayerWeights:
    """Kernel × quadrature weight for every (target, panel) pair: level 0 dense ``(T, 2, S·P, 2)``
    indexed [t, α, point, β] (zero where another rule is used), refined pairs by level
    ``(level, targets (k,), panels (k,), weights (k, P_ℓ, 2, 2))``, and corrections."""

    panels: Panels
    n_targets: int
    level0: Array
    refined: list[tuple[int, IntArray, IntArray, Array]]
    corrections: list[Correction]

    def matrix(self) -> Array:
        """The single-layer matrix ``(T, 2, n, 2)`` (1/8π included)."""
        T, n = self.n_targets, self.panels.n_unknowns
        rule = self.panels.rule(0)
        W = self.level0
        A = np.zeros((T, 2, n, 2))
        if rule.basis_z is None or rule.basis_r is None:
            S, P = rule.weights.shape
            A[:, :, :S, :] = W.reshape(T, 2, S, P, 2).sum(axis=3)
        else:
            K = W.shape[2]
            for beta, basis in ((0, rule.basis_z), (1, rule.basis_r)):
                A[..., beta] = (W[..., beta].reshape(2 * T, K) @ basis.reshape(K, n)).reshape(T, 2, n)
        for lev, t_idx, s_idx, Wl in self.refined:
            r = self.panels.rule(lev)
            _scatter(A, t_idx, _contract(Wl, r.basis_z, r.basis_r, s_idx, n))
        for c in self.corrections:
            _scatter(A, c.targets, _contract(c.weights, c.basis_z, c.basis_r, c.panels, n))
        return A / EIGHT_PI

    def apply(self, f: Array) -> Array:
        """S[f] at the targets, ``(T, 2)``, for the unknowns ``f`` ``(n, 2)``."""
        f = np.asarray(f, dtype=float)
        T = self.n_targets
        dens = self.panels.rule(0).density(f)
        u = (self.level0.reshape(2 * T, -1) @ np.ascontiguousarray(dens).reshape(-1)).reshape(T, 2)
        for lev, t_idx, s_idx, Wl in self.refined:
            d = self.panels.rule(lev).density(f)[s_idx]
            np.add.at(u, t_idx, np.einsum("kpab,kpb->ka", Wl, d))
        for c in self.corrections:
            if c.basis_z is None or c.basis_r is None:
                d = np.broadcast_to(f[c.panels][:, None, :], c.weights.shape[:2] + (2,))
            else:
                d = np.stack([c.basis_z @ f[:, 0], c.basis_r @ f[:, 1]], axis=-1)
            np.add.at(u, c.targets, np.einsum("kpab,kpb->ka", c.weights, d))
        return u / EIGHT_PI


def _scatter(A: Array, rows: IntArray, values: Array) -> None:
    """A[rows] += values with repeated rows summed (a sparse product, faster than ``np.add.at``)."""
    T = A.shape[0]
    k = len(rows)
    P = sp.csr_matrix((np.ones(k), (rows, np.arange(k))), shape=(T, k))
    A += (P @ values.reshape(k, -1)).reshape(A.shape)


def _contract(W: Array, bz: Array | None, br: Array | None, panels: IntArray | None, n: int) -> Array:
    """Σ_p W[k, p, α, β] basis_β[k, p, j] → ``(k, 2, n, 2)``."""
    out = np.zeros((W.shape[0], 2, n, 2))
    if bz is None or br is None:
        out[np.arange(W.shape[0]), :, panels, :] = W.sum(axis=1)
        return out
    if panels is not None:
        bz, br = bz[panels], br[panels]
    out[..., 0] = np.einsum("kpa,kpj->kaj", W[..., 0], bz)
    out[..., 1] = np.einsum("kpa,kpj->kaj", W[..., 1], br)
    return out


def segment_distance(targets: Array, polyline: Array) -> Array:
    """Distance from targets ``(T, 2)`` to polylines ``(S, k, 2)``, shape ``(T, S)``."""
    a, b = polyline[:, :-1], polyline[:, 1:]
    ab = b - a
    d = targets[:, None, None, :] - a[None]
    s = np.clip(np.einsum("tskc,skc->tsk", d, ab) / np.maximum(np.einsum("skc,skc->sk", ab, ab), 1e-300), 0, 1)
    return np.linalg.norm(d - s[..., None] * ab[None], axis=-1).min(axis=2)


DISTANCES: dict[str, Callable[[Array, Array], Array]] = {
    "numpy": segment_distance, "numba": _numba.polyline_distance}


def refinement_levels(targets: Array, panels: Panels, backend: str = "numba") -> IntArray:
    """Quadrature level of each (target, panel) pair, ``(T, S)`` int, from δ/L (:data:`NEAR_LEVELS`)."""
    x0 = panels.rule(0).points
    poly = np.ascontiguousarray(np.concatenate([panels.ends[:, :1], x0, panels.ends[:, 1:]], axis=1))
    distance = DISTANCES[backend](np.ascontiguousarray(targets), poly)
    ratio = distance / panels.lengths[None]
    level = np.zeros(ratio.shape, dtype=np.int64)
    for threshold in NEAR_LEVELS:
        level += ratio < threshold
    return level


def layer_weights(targets: Array, panels: Panels, *, plain: BoolArray | None = None,
                  skip: BoolArray | None = None, corrections: tuple[Correction, ...] = (),
                  backend: str = "numba") -> LayerWeights:
    """Kernel × weights of the single layer of ``panels`` at ``targets`` ``(T, 2)``.

    Parameters
    ----------
    targets
        Field points (z, r).
    panels
        Source panel set.
    plain
        ``(T, S)`` pairs integrated at level 0 whatever their distance (their singular correction is
        among ``corrections``).
    skip
        ``(T, S)`` pairs left out (integrated by a correction instead).
    corrections
        Extra contributions (singular rules).
    backend
        Ring-kernel backend, a key of :data:`KERNELS`.
    """
    targets = np.asarray(targets, dtype=float).reshape(-1, 2)
    level = refinement_levels(targets, panels, backend)
    if plain is not None:
        level[plain] = 0
    if skip is not None:
        level[skip] = -1
    pairs, outer = KERNELS[backend]
    rule = panels.rule(0)
    P = rule.weights.shape[1]
    W = outer(targets, rule.points.reshape(-1, 2))  # (T, 2, S·P, 2)
    W *= rule.weights.reshape(-1)[None, None, :, None]
    np.copyto(W, 0.0, where=np.repeat(level != 0, P, axis=1)[:, None, :, None])  # also clears inf at x = x0
    refined = []
    for lev in range(1, len(NEAR_LEVELS) + 1):
        t_idx, s_idx = np.nonzero(level == lev)
        if len(t_idx):
            r = panels.rule(lev)
            Wl = pairs(targets[t_idx, None, :], r.points[s_idx]) * r.weights[s_idx, :, None, None]
            refined.append((lev, t_idx, s_idx, Wl))
    return LayerWeights(panels, len(targets), W, refined, list(corrections))


def flat(A: Array) -> Array:
    """``(T, 2, n, 2)`` → ``(2T, 2n)``, rows ``2t + α``, columns ``2j + β`` (the linear-solver boundary)."""
    T, _, n, _ = A.shape
    return A.reshape(2 * T, 2 * n)
