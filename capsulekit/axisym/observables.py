"""Profile observables of an axisymmetric capsule (physics.md §5, paper Fig. 1b).

Every plane through the axis is a mid-plane, so the recorded profile is the meridian mirrored across
the axis (closed polygon in (z, y) with y = ±r). Then, in the units of the meridian:

- L = max z − min z over the meridian; L_a = z(front pole) − z(rear pole); L_p = L − L_a;
- S = 2 |∫ r dz| (the mirrored profile's area); a_app = (3 ℓ S / 2π)^{1/3} (paper eq. 2);
- P = 2 × meridian arc length; Λ = P / (2π a) (paper eq. 14).

The extrema of z are those of the spline (its derivative's roots), and the integrals use the spline's
Gauss rule, so the observables carry the meridian's O(h⁴) accuracy rather than a polygon's O(h²).
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline

from capsulekit._typing import Array
from capsulekit.axisym.meridian import Meridian
from capsulekit.observables import ProfileObservables


def _z_spline(meridian: Meridian) -> CubicSpline:
    b = meridian.basis
    loop = np.concatenate([b.theta, 2.0 * np.pi - b.theta[-2:0:-1], [2.0 * np.pi]])
    z = meridian.nodes[:, 0]
    values = np.concatenate([z, z[-2:0:-1], z[:1]])
    return CubicSpline(loop, values, bc_type="periodic")


def axial_extent(meridian: Meridian) -> tuple[float, float]:
    """(min z, max z) over the spline meridian."""
    spline = _z_spline(meridian)
    roots = spline.derivative().roots(extrapolate=False)
    t = np.concatenate([roots[(roots >= 0) & (roots <= np.pi)], [0.0, np.pi]])
    z = spline(t)
    return float(z.min()), float(z.max())


def profile(meridian: Meridian, per_segment: int = 8) -> Array:
    """The mirrored mid-plane profile as a closed polygon ``(k, 2)`` in (z, y), counter-clockwise."""
    upper = meridian.sample(per_segment)
    return np.vstack([upper, upper[-2:0:-1] * [1.0, -1.0]])


def profile_observables(meridian: Meridian, *, length_scale: float = 1.0, radius: float = 1.0) -> ProfileObservables:
    """L, L_a, L_p, S, a_app, P, Λ of the mirrored meridian (module docstring).

    Parameters
    ----------
    meridian
        Capsule meridian, axis z.
    length_scale
        ℓ in a_app = (3 ℓ S / 2π)^{1/3}.
    radius
        a in Λ = P / (2π a).

    Examples
    --------
    >>> from capsulekit.axisym.meridian import MeridianBasis, sphere_nodes, uniform_theta
    >>> b = MeridianBasis(uniform_theta(33))
    >>> obs = profile_observables(Meridian(b, sphere_nodes(b.theta, 1.0)))
    >>> round(obs.L, 6), round(obs.Lp, 6), round(obs.Lambda, 6), round(obs.a_app, 6)  # a_app: (3/2)^(1/3)
    (2.0, 0.0, 1.0, 1.144714)
    """
    zmin, zmax = axial_extent(meridian)
    La = float(meridian.nodes[0, 0] - meridian.nodes[-1, 0])
    L = zmax - zmin
    x, _ = meridian.panel_points(0)
    E1 = meridian.basis.level_matrices(0)[1]
    dz = E1 @ meridian.nodes[:, 0]
    area = float(2.0 * abs(np.sum(meridian.basis.level(0)[1] * x[..., 1] * dz)))
    perimeter = 2.0 * meridian.arc_length
    return ProfileObservables(
        L=L, La=La, Lp=L - La, area=area,
        a_app=float((3.0 * length_scale * area / (2.0 * np.pi)) ** (1.0 / 3.0)),
        perimeter=perimeter, Lambda=perimeter / (2.0 * np.pi * radius),
    )
