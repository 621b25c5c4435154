"""Axisymmetric membrane mechanics: stretches, tensions and the load on the fluid, for any law.

A material point with label θ sits at X0(θ) = (z0, r0) on the reference meridian and at X(θ) = (z, r)
on the current one. The principal directions are the meridian tangent t and the azimuth e_φ, with
stretches

    λ_s = |X'(θ)| / |X0'(θ)|,    λ_φ = r / r0    (λ_φ = λ_s at the poles),

and tensions (τ_s, τ_φ) = ``law.tensions(λ_s, λ_φ)`` (Cauchy, per unit current length, physics.md §2).
Force balance on the element (s, s + ds) × (φ, φ + dφ) of a membrane without bending stiffness gives
∇_s·T = (1/r) d(r τ_s t)/ds − (τ_φ/r) e_r; the load the fluid exerts on the membrane is q = −∇_s·T
(the sign of :func:`capsulekit.fem.membrane_load`, q·n = 2τ/a on an inflated sphere), with components

    q_n = τ_s κ_s + τ_φ κ_φ,    q_t = −dτ_s/ds + (τ_φ − τ_s) (dr/ds)/r,

on the outward normal n = (r', −z')/|X'| and the tangent t = X'/|X'| (from the front pole to the rear),
κ_s = (z' r'' − r' z'')/|X'|³ the meridional and κ_φ = −z'/(r|X'|) the azimuthal curvature (both 1/a on
a sphere; Lefebvre & Barthès-Biesel 2007, eqs. 2.6–2.8, in this notation). At the poles q_t = 0,
κ_φ = κ_s and τ_φ = τ_s by symmetry. The curvatures and the nodal stretches of the state come from the
periodic splines of the meridian (:class:`capsulekit.axisym.meridian.MeridianBasis`); the load itself is
the virtual work of straight conical elements (:func:`virtual_work_load`), the axisymmetric counterpart
of the 3D P1 elements: collocating −∇_s·T with spline derivatives instead leaves the node spacing free
at the grid scale (the nodal spline derivative of an alternating pattern is zero), and the weakly
stretched rear of a parachute bunched its nodes into a kink (NH, a/R = 1.1, Ca = 0.055 stopped at
t = 3.6 with 33 and with 65 nodes; with the element load it is steady). q converges as O(h²) away from
the axis and O(h) at the nodes next to the poles, which the tests measure. Nothing here depends on the
law beyond ``law.tensions``.

Compression: a membrane without bending stiffness cannot carry a compressive tension; in 3D it wrinkles
(paper §III C). With ``wrinkling=True`` (the solver's default) the tension-field (relaxed) tensions of
:mod:`capsulekit.axisym.wrinkling` replace compressive ones, law-agnostic: those of the wrinkled mean
surface, the limit of the 3D P1 elements, whose mesh-scale wrinkles relax part of the compression.
``wrinkling=False`` carries the compression in the axisymmetric shape (a stiffer model; with the
spline collocation of −∇_s·T a compressed rear blew up at the grid scale, the element load is stable
there). :attr:`AxisymmetricMembraneState.compressed` marks where the law's tensions are compressive.

Bending (optional, physics.md §7): a Helfrich energy E_b = 2 k_b ∮ H² dA with H = (κ_s + κ_φ)/2 and no
spontaneous curvature (every sphere is bending-free, so the reference stays stress-free) adds the normal
load q_n^b = δE_b/δζ = −2 k_b [Δ_s H + 2H (H² − K)], K = κ_s κ_φ, Δ_s H = (1/r) d(r dH/ds)/ds
(2 d²H/ds² at the poles), and no tangential load (Zhong-can & Helfrich 1989, in this sign convention:
q·δx = δE, as for the tensions); a small k_b rounds a weakly stretched parachute rim at the scale
√(k_b/τ).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from capsulekit._typing import Array, BoolArray
from capsulekit.axisym.meridian import Meridian
from capsulekit.axisym.wrinkling import relaxed_tensions
from capsulekit.errors import MeshError
from capsulekit.laws.base import MembraneLaw


@dataclass(frozen=True, eq=False)
class AxisymmetricMembraneState:
    """Nodal stretches, tensions, curvatures and load of an axisymmetric membrane, each ``(n,)`` except
    ``load`` ``(n, 2)`` as (q_z, q_r) [G_s/length]."""

    stretch_meridional: Array
    stretch_azimuthal: Array
    tension_meridional: Array
    tension_azimuthal: Array
    curvature_meridional: Array
    curvature_azimuthal: Array
    load_normal: Array
    load_tangential: Array
    load: Array

    @property
    def compressed(self) -> BoolArray:
        """Buckling map: min(τ_s, τ_φ) < 0 at the node (law tensions, before any wrinkling cut-off)."""
        return np.minimum(self.tension_meridional, self.tension_azimuthal) < 0.0


def stretches(reference: Meridian, current: Meridian) -> tuple[Array, Array]:
    """(λ_s, λ_φ) at the nodes, each ``(n,)``."""
    if reference.basis is not current.basis and not np.array_equal(reference.basis.theta, current.basis.theta):
        raise MeshError("reference and current meridians must share their material parameters")
    d0, d = reference.derivatives[0], current.derivatives[0]
    ls = np.hypot(d[:, 0], d[:, 1]) / np.hypot(d0[:, 0], d0[:, 1])
    r0, r = reference.nodes[:, 1], current.nodes[:, 1]
    lp = ls.copy()
    lp[1:-1] = r[1:-1] / r0[1:-1]
    return ls, lp


def _pole_values(theta: Array, f: Array) -> Array:
    """Values at the two poles of an even field known at the three nearest interior nodes of each,
    f ≈ a + b δ² + c δ⁴ in the distance δ to the pole (its limit −z''/(r'|X'|) would mix in the O(h²)
    error of the spline second derivative, which a surface Laplacian of the curvature amplifies)."""
    out = np.empty(2)
    for k, (pole, idx) in enumerate(((theta[0], [1, 2, 3]), (theta[-1], [-2, -3, -4]))):
        d2 = (theta[idx] - pole) ** 2
        out[k] = np.linalg.solve(np.stack([np.ones(3), d2, d2**2], axis=1), f[idx])[0]
    return out


def _laplacian(current: Meridian, f: Array, speed: Array) -> Array:
    """Surface Laplacian Δ_s f = (1/r) d(r df/ds)/ds of an even nodal field ``f`` (2 d²f/ds² at the poles)."""
    d = current.basis.at_nodes
    r = current.nodes[:, 1]
    g = r * (d["e1"] @ f) / speed  # r df/ds, even, zero at the poles
    out = np.empty_like(f)
    out[1:-1] = (d["e1"] @ g)[1:-1] / (speed[1:-1] * r[1:-1])
    out[[0, -1]] = 2.0 * (d["e2"] @ f)[[0, -1]] / speed[[0, -1]] ** 2
    return out


def bending_load(current: Meridian, curvatures: tuple[Array, Array], bending_modulus: float,
                 spontaneous_curvature: float = 0.0) -> Array:
    """Helfrich normal load q_n^b = −2 k_b [Δ_s H + 2(H − H₀)(H² + H H₀ − K)] at the nodes, ``(n,)``
    (module docstring; H₀ the spontaneous mean curvature, 0 by default)."""
    ks, kp = curvatures
    H, K, H0 = 0.5 * (ks + kp), ks * kp, spontaneous_curvature
    speed = np.hypot(*current.derivatives[0].T)
    return -2.0 * bending_modulus * (_laplacian(current, H, speed) + 2.0 * (H - H0) * (H**2 + H * H0 - K))


def virtual_work_load(law: MembraneLaw, reference: Meridian, current: Meridian, *,
                      wrinkling: bool = False) -> Array:
    """The load q ``(n, 2)`` as (q_z, q_r) [G_s/length] from the virtual work of straight elements.

    Element e joins nodes i and i + 1 (a conical band); its stretches are λ_s = |ΔX|/|ΔX0| and
    λ_φ = r̄/r̄0 at the mid-chord, its energy 2π r̄0 |ΔX0| W(λ_s, λ_φ). With ∂W/∂λ_s = τ_s λ_φ and
    ∂W/∂λ_φ = τ_φ λ_s (Cauchy tensions, physics.md §2) its variation is, on node i + 1 (i),

        ∂E_e/∂X = 2π (± r̄ τ_s t_e + ½ |ΔX| τ_φ e_r),

    t_e the unit chord: only current lengths and the law's tensions. The load is q_i = ∂E/∂X_i / A_i
    over the dual area A_i = Σ_e π |ΔX| (3 r_i + r_j)/4 (the bands from the node to the adjacent mid-
    chords), the sign of :func:`capsulekit.fem.membrane_load`. Unlike the spline collocation of
    −∇_s·T, every grid-scale change of the node spacing changes element lengths, so the discrete
    membrane resists it: the spline derivative at the nodes of an alternating node pattern vanishes,
    which left the spacing of a weakly stretched parachute rear free to bunch into a kink. Laplace's
    law holds to O(h²) on smooth meshes (tests).
    """
    x0, x = reference.nodes, current.nodes
    chord0, chord = np.diff(x0, axis=0), np.diff(x, axis=0)
    length0, length = np.hypot(*chord0.T), np.hypot(*chord.T)
    rbar0, rbar = 0.5 * (x0[1:, 1] + x0[:-1, 1]), 0.5 * (x[1:, 1] + x[:-1, 1])
    ls, lp = length / length0, rbar / rbar0
    ts, tp = relaxed_tensions(law, ls, lp) if wrinkling else \
        (np.broadcast_to(t, ls.shape).astype(float) for t in law.tensions(ls, lp))
    along = (2.0 * np.pi * rbar * ts / length)[:, None] * chord
    hoop = np.pi * length * tp
    grad = np.zeros_like(x)
    grad[1:] += along
    grad[:-1] -= along
    grad[1:, 1] += hoop
    grad[:-1, 1] += hoop
    area = np.zeros(len(x))
    area[:-1] += np.pi * length * (3.0 * x[:-1, 1] + x[1:, 1]) / 4.0
    area[1:] += np.pi * length * (3.0 * x[1:, 1] + x[:-1, 1]) / 4.0
    q = grad / area[:, None]
    q[[0, -1], 1] = 0.0
    return q


def membrane_state(law: MembraneLaw, reference: Meridian, current: Meridian, *,
                   wrinkling: bool = False, bending_modulus: float = 0.0,
                   spontaneous_curvature: float = 0.0) -> AxisymmetricMembraneState:
    """Stretches, tensions and the load q (module docstring) at the nodes of ``current``.

    Parameters
    ----------
    law
        Any membrane law (only ``law.tensions`` is used).
    reference
        Stress-free meridian (same material parameters θ).
    current
        Deformed meridian.
    wrinkling
        Use the tension-field tensions where the law's are compressive (module docstring).
    bending_modulus
        k_b [G_s · length²] of the Helfrich bending energy (module docstring); 0: none.
    spontaneous_curvature
        H₀ [1/length] of that energy (:func:`bending_load`); 0: every sphere is free of bending load.

    Examples
    --------
    >>> import capsulekit as ck
    >>> from capsulekit.axisym.meridian import MeridianBasis, sphere_nodes, uniform_theta
    >>> b = MeridianBasis(uniform_theta(33))
    >>> ref, cur = Meridian(b, sphere_nodes(b.theta, 1.0)), Meridian(b, sphere_nodes(b.theta, 1.1))
    >>> s = membrane_state(ck.get_law("nh"), ref, cur)
    >>> tau = float(ck.get_law("nh").tensions(1.1, 1.1)[0])
    >>> bool(np.allclose(s.load_normal, 2 * tau / 1.1, rtol=1e-3))  # O(h²)
    True
    """
    ls, lp = stretches(reference, current)
    ts, tp = (np.broadcast_to(t, ls.shape).astype(float) for t in law.tensions(ls, lp))
    d1, d2 = current.derivatives
    zp, rp, zpp, rpp = d1[:, 0], d1[:, 1], d2[:, 0], d2[:, 1]
    speed = np.hypot(zp, rp)
    ks = (zp * rpp - rp * zpp) / speed**3
    r = current.nodes[:, 1]
    kp = np.empty_like(ks)
    kp[1:-1] = -zp[1:-1] / (r[1:-1] * speed[1:-1])
    kp[[0, -1]] = _pole_values(current.basis.theta, kp)
    q = virtual_work_load(law, reference, current, wrinkling=wrinkling)
    t = d1 / speed[:, None]
    n = np.stack([t[:, 1], -t[:, 0]], axis=1)
    if bending_modulus:
        q = q + bending_load(current, (ks, kp), bending_modulus, spontaneous_curvature)[:, None] * n
        q[[0, -1], 1] = 0.0
    qn, qt = np.einsum("ij,ij->i", q, n), np.einsum("ij,ij->i", q, t)
    return AxisymmetricMembraneState(ls, lp, ts, tp, ks, kp, qn, qt, q)


def membrane_load(law: MembraneLaw, reference: Meridian, current: Meridian, *, wrinkling: bool = False,
                  bending_modulus: float = 0.0, spontaneous_curvature: float = 0.0) -> Array:
    """The load q ``(n, 2)`` as (q_z, q_r) the fluid exerts on the membrane [G_s/length] (see
    :func:`membrane_state`)."""
    if not bending_modulus:
        return virtual_work_load(law, reference, current, wrinkling=wrinkling)
    return membrane_state(law, reference, current, wrinkling=wrinkling, bending_modulus=bending_modulus,
                          spontaneous_curvature=spontaneous_curvature).load
