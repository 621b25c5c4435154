"""How strongly a batch's residuals point to a hypothesis: its shared parameter, the interval, a test.

Capsule i (fitted by the base model at (a_i, Ca_i)) has a residual vector r_i — its contour's normal
offsets at the stations (:mod:`capsulekit.diagnosis.residuals`) over the contour's edge error, and where
the flow rate is known the v_o/V residual over its error — and, for hypothesis h, a signature s_i, the
change of the prediction per unit of h's parameter θ (:mod:`capsulekit.diagnosis.hypotheses`). To first
order r_i = J_i δ_i + S_i θ + e_i, with J_i the two columns of the base model's response to a/ℓ and
ln Ca (what a refit absorbs, δ_i free per capsule), θ shared by the batch. With W_i the weights (inverse
variances per component, the contour's stations counting :data:`~capsulekit.inverse.likelihood.CONTOUR_SAMPLES`
over the station count each) and P_i the W_i-orthogonal projection that removes J_i's columns,

    θ̂ = A⁻¹ Σ_i (P_i S_i)ᵀ W_i P_i r_i,    A = Σ_i (P_i S_i)ᵀ W_i P_i S_i,

the weighted least-squares estimate with a/ℓ and Ca profiled out. Its covariance is the sandwich
A⁻¹ B A⁻¹, B = N/(N − H) Σ_i g_i g_iᵀ with g_i = (P_i S_i)ᵀ W_i (P_i r_i − P_i S_i θ̂): the capsules are
independent, the stations of one capsule are not (edge errors and chart errors are correlated along a
contour), so the scatter between capsules, not the nominal weights, sets the interval. Each component
of θ̂ over its standard error is tested against Student's t with N − H degrees of freedom. ``explained``
is the share of the batch's projected residual energy Σ r_iᵀ P_iᵀ W_i P_i r_i that the fitted θ̂
removes. A signature that a/ℓ and Ca absorb entirely (A = 0) has no estimate: not identifiable.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy import stats

from capsulekit._typing import Array

ABSORBED = 1e-6
"""A signature whose projected energy is below this share of its own energy is absorbed by a/ℓ and Ca."""


def absorbed(vectors: Array, nuisance: Array, weights: Array) -> Array:
    """The W-weighted least-squares coefficients ``(N, P, H)`` of ``vectors`` ``(N, K, H)`` on
    ``nuisance`` ``(N, K, P)``, capsule by capsule (weights ``(N, K)``): how far a/ℓ and Ca move to
    absorb each column."""
    w = weights[..., None]
    normal = np.einsum("nkp,nkq->npq", nuisance, w * nuisance)
    right = np.einsum("nkp,nkh->nph", nuisance, w * vectors)
    return np.linalg.solve(normal + 1e-300 * np.eye(normal.shape[-1]), right)


def project_out(vectors: Array, nuisance: Array, weights: Array) -> Array:
    """``vectors`` ``(N, K, H)`` with their :func:`absorbed` part removed: what a/ℓ and Ca leave."""
    return vectors - np.einsum("nkp,nph->nkh", nuisance, absorbed(vectors, nuisance, weights))


def population_slope(log_gs: Array, change: Array) -> tuple[float, float]:
    """The shared parameter from the population: the least-squares slope of the capsules' ln G_s
    ``(N,)`` on their predicted change of ln G_s per unit of it ``(N,)``, both about their batch means
    (the shared G_s), and its variance from the scatter about the line (N − 2 degrees of freedom); a
    change that is the same for every capsule is absorbed by the shared G_s: (nan, inf)."""
    if len(log_gs) < 3:
        return math.nan, math.inf
    y = log_gs - log_gs.mean()
    d = change - change.mean()
    spread = float(d @ d)
    if spread <= ABSORBED * max(float(change @ change), 1e-300):
        return math.nan, math.inf
    value = float(y @ d) / spread
    left = y - value * d
    return value, float(left @ left) / (len(y) - 2) / spread


@dataclass(frozen=True)
class SharedFit:
    """The batch's shared parameters fitted to its residuals (module docstring).

    Attributes
    ----------
    value, covariance
        θ̂ ``(H,)`` and its sandwich covariance ``(H, H)``, in the parameters' units.
    t, p_value
        θ̂ over its standard error and the two-sided p-value (Student's t, ``dof`` = N − H), ``(H,)``.
    explained
        The share of the projected residual energy removed by θ̂.
    information
        A ``(H, H)``: the signatures' projected Gram matrix (their overlap: :func:`overlap`).
    capsules
        N.
    identifiable
        ``(H,)`` bool: False where a/ℓ and Ca absorb the signature.
    """

    value: Array
    covariance: Array
    t: Array
    p_value: Array
    dof: int
    explained: float
    information: Array
    capsules: int
    identifiable: Array

    @property
    def std(self) -> Array:
        return np.sqrt(np.diag(self.covariance))

    def interval(self, level: float = 0.95) -> tuple[Array, Array]:
        """The two-sided ``level`` interval of θ: θ̂ ∓ t_{dof} quantile × standard error."""
        half = stats.t.ppf(0.5 + level / 2, max(self.dof, 1)) * self.std
        return self.value - half, self.value + half


def shared_fit(residuals: Array, signatures: Array, nuisance: Array, weights: Array) -> SharedFit:
    """Fit H shared parameters to N capsules (module docstring).

    Parameters
    ----------
    residuals
        r_i, ``(N, K)``, in the components' units.
    signatures
        S_i, ``(N, K, H)``: the change of each component per unit of each parameter.
    nuisance
        J_i, ``(N, K, P)``: the base model's response to its per-capsule parameters (a/ℓ, ln Ca).
    weights
        W_i, ``(N, K)``: inverse variances (0 for a component not measured).
    """
    n, _, h = signatures.shape
    r = project_out(residuals[..., None], nuisance, weights)[..., 0]
    s = project_out(signatures, nuisance, weights)
    w = weights
    own = np.einsum("nkh,nk,nkh->h", signatures, w, signatures)
    information = np.einsum("nkh,nk,nkg->hg", s, w, s)
    identifiable = np.diag(information) > ABSORBED * np.maximum(own, 1e-300)
    value = np.full(h, np.nan)
    covariance = np.full((h, h), np.nan)
    t = np.full(h, np.nan)
    p = np.full(h, np.nan)
    energy = float(np.einsum("nk,nk,nk->", r, w, r))
    explained = 0.0
    if identifiable.any() and n > h:
        keep = np.flatnonzero(identifiable)
        sk = s[..., keep]
        a = information[np.ix_(keep, keep)]
        rhs = np.einsum("nkh,nk,nk->h", sk, w, r)
        inverse = np.linalg.pinv(a)  # twins make A singular: their overlap is still read from it
        theta = inverse @ rhs
        left = r - np.einsum("nkh,h->nk", sk, theta)
        g = np.einsum("nkh,nk,nk->nh", sk, w, left)
        b = n / (n - len(keep)) * g.T @ g
        cov = inverse @ b @ inverse
        value[keep] = theta
        covariance[np.ix_(keep, keep)] = cov
        t[keep] = theta / np.sqrt(np.diag(cov))
        p[keep] = 2 * stats.t.sf(np.abs(t[keep]), n - len(keep))
        explained = float(theta @ rhs / energy) if energy > 0 else 0.0
    return SharedFit(value, covariance, t, p, n - h, explained, information, n, identifiable)


def overlap(fit: SharedFit, first: int, second: int) -> float:
    """|cos| of the angle between two projected signatures in the batch's weighted metric: 1 when the
    data cannot tell the two parameters apart."""
    g = fit.information
    return float(abs(g[first, second]) / np.sqrt(g[first, first] * g[second, second]))


def holm(p_values: ArrayLike, level: float) -> np.ndarray:
    """Holm's step-down test of several p-values at family-wise ``level``: which are significant (NaN never)."""
    p = np.asarray(p_values, dtype=float)
    significant = np.zeros(len(p), dtype=bool)
    order = [k for k in np.argsort(p) if np.isfinite(p[k])]
    for rank, k in enumerate(order):
        if p[k] > level / (len(order) - rank):
            break
        significant[k] = True
    return significant
