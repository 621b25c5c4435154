"""Single layer of the capsule meridian: spline panels and the log-singular self-interaction.

The density on the capsule is the pair of periodic splines of its nodal values (even axial, odd radial
component, :class:`capsulekit.axisym.meridian.MeridianBasis`); the panels are the spline segments.
For a target at node i the two segments that end at θ_i carry the logarithmic singularity of the ring
kernel. With M = C K(m) + D (:func:`capsulekit.axisym.kernels.ring_log_coefficient`) and
K ≈ −ln|θ − θ_i| + smooth, singularity subtraction gives on a segment of parameter length h
(t = θ_i ± h τ, g = C f J, J = |dx/dθ|)

    ∫ M f J dθ = GL[(M + C ln|θ − θ_i|) f J] − ∫ C f J ln|θ − θ_i| dθ
               = GL[M f J] + h [Σ_g w_g ln(τ_g) g(τ_g) + Σ_l w_l g(τ_l)],

Gauss–Legendre (w_g, τ_g) on the smooth part and the Gauss–log rule (w_l, τ_l) on the log part
(:mod:`capsulekit.axisym.quadrature`). The remainder M + C ln|θ − θ_i| − (smooth) is O(d² ln d), so
the singular panels add an O(h³) local error; the tests measure the global order (4 on a sphere).
Poles need no correction: on the axis M is bounded (C = 0 there).
"""

from __future__ import annotations

import numpy as np

from capsulekit._typing import Array
from capsulekit.axisym.kernels import ring_log_coefficient
from capsulekit.axisym.meridian import Meridian, MeridianBasis
from capsulekit.axisym.operators import Correction, LayerWeights, PanelRule, Panels, layer_weights
from capsulekit.axisym.quadrature import gauss_legendre, gauss_log


def capsule_panels(meridian: Meridian) -> Panels:
    """Panels of a capsule meridian: the spline segments, density = the nodal-value splines."""

    def rule_at(level: int) -> PanelRule:
        x, w = meridian.panel_points(level)
        E0, _, O0, _ = meridian.basis.level_matrices(level)
        return PanelRule(x, w, E0, O0)

    ends = np.stack([meridian.nodes[:-1], meridian.nodes[1:]], axis=1)
    return Panels(rule_at, ends, meridian.basis.n)


def _singular_points(basis: MeridianBasis) -> dict[str, Array]:
    """Parameters, weights and spline matrices of the singular rules of the interior nodes (cached):
    ``t`` ``(n − 2, 2, 2Q)`` for the segments after (side 0) and before (side 1) each node."""
    cache = basis.__dict__
    if "_singular" not in cache:
        n, Q = basis.n, basis.order
        i = np.arange(1, n - 1)
        tg, wg = gauss_legendre(Q)
        tl, wl = gauss_log(Q)
        tau = np.concatenate([tg, tl])
        weight = np.concatenate([wg * np.log(tg), wl])
        h = np.stack([basis.steps[i], basis.steps[i - 1]], axis=1)  # (n − 2, 2)
        sign = np.array([1.0, -1.0])
        t = basis.theta[i, None, None] + (sign * h)[:, :, None] * tau[None, None]
        flat_t = t.ravel()
        shape = t.shape + (n,)
        cache["_singular"] = {
            "t": t, "w": h[:, :, None] * weight[None, None], "nodes": i,
            "e0": basis.even(flat_t).reshape(shape), "e1": basis.even(flat_t, 1).reshape(shape),
            "o0": basis.odd(flat_t).reshape(shape), "o1": basis.odd(flat_t, 1).reshape(shape),
        }
    return cache["_singular"]


def singular_correction(meridian: Meridian) -> Correction:
    """The log corrections of every interior node with its two adjacent segments."""
    sp = _singular_points(meridian.basis)
    z, r = meridian.nodes[:, 0], meridian.nodes[:, 1]
    x = np.stack([sp["e0"] @ z, sp["o0"] @ r], axis=-1)  # (n − 2, 2, 2Q, 2)
    J = np.hypot(sp["e1"] @ z, sp["o1"] @ r)
    i = sp["nodes"].astype(np.int64)
    C = ring_log_coefficient(meridian.nodes[i, None, None, :], x)
    W = C * (sp["w"] * J)[..., None, None]
    k = len(i)
    n = meridian.basis.n
    return Correction(targets=i, weights=W.reshape(k, -1, 2, 2),
                      basis_z=sp["e0"].reshape(k, -1, n), basis_r=sp["o0"].reshape(k, -1, n))


def capsule_self_weights(meridian: Meridian) -> LayerWeights:
    """Single-layer weights of the capsule at its own nodes (u_i = (1/8π) ∫ M(x_i, x)·f(x) dl)."""
    n = meridian.basis.n
    plain = np.zeros((n, n - 1), dtype=bool)
    idx = np.arange(n - 1)
    plain[idx, idx] = True  # node i, segment i (singular at its start)
    plain[idx + 1, idx] = True  # node i + 1, segment i (singular at its end)
    return layer_weights(meridian.nodes, capsule_panels(meridian), plain=plain,
                         corrections=(singular_correction(meridian),))


def capsule_target_weights(meridian: Meridian, targets: Array) -> LayerWeights:
    """Single-layer weights of the capsule at other points ``(T, 2)`` (off the meridian)."""
    return layer_weights(targets, capsule_panels(meridian))
