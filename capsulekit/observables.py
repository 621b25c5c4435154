"""Profile observables of a capsule, as measured on a microscope image (paper Fig. 1b, physics.md §5).

The recorded profile is the section of the capsule by the mid-depth plane x = 0 (the zy plane):

- L: total length along z;
- L_a: axial length, front to rear along the axis y = 0; L_p = L − L_a the parachute depth (0 for
  a convex rear);
- S: area enclosed by the profile; a_app = (3 ℓ S / 2π)^(1/3) (paper eq. 2);
- P: profile perimeter; mean elongation Λ = P / (2π a) (paper eq. 14).

A microscope focused away from the mid-plane sees instead the capsule's **outline**, its projection
along the line of sight x (:func:`projected_outline`; :func:`meridian_outline` for an axisymmetric
capsule): the two differ where a parachute's rim hides its rear dimple.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from capsulekit.errors import MeshError
from capsulekit.geometry.mesh import Array, SurfaceMesh
from capsulekit.geometry.sections import plane_section, surface_section


@dataclass(frozen=True)
class ProfileObservables:
    """Observables of the mid-plane profile, lengths in the units of the mesh.

    Attributes
    ----------
    L, La, Lp
        Total length, axial length and parachute depth.
    area
        Area S enclosed by the profile.
    a_app
        Apparent radius (3 ℓ S / 2π)^(1/3) (paper eq. 2).
    perimeter
        Profile perimeter P.
    Lambda
        Mean elongation P / (2π a) (paper eq. 14).
    """

    L: float
    La: float
    Lp: float
    area: float
    a_app: float
    perimeter: float
    Lambda: float

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def axis_crossings(zy: Array, axis: float = 0.0) -> Array:
    """z where the closed polygon ``zy`` (k, 2) crosses the line y = ``axis`` (default the axis y = 0)."""
    z, y = zy[:, 0], zy[:, 1] - axis
    z2, y2 = np.roll(z, -1), np.roll(y, -1)
    cross = (y * y2 < 0) | ((y == 0) & (y2 != 0))
    s = y[cross] / (y[cross] - y2[cross])
    return z[cross] + s * (z2[cross] - z[cross])


def mid_plane_profile(mesh: SurfaceMesh) -> Array:
    """The section of the capsule by the plane x = 0 as a closed polygon in (z, y), shape ``(k, 2)``:
    of the mesh where the plane passes through its nodes (a centred capsule), else of the smooth
    surface through them (:func:`~capsulekit.geometry.sections.surface_section`).

    Raises
    ------
    MeshError
        When the plane misses the capsule.
    """
    loops = surface_section(mesh, axis=0, offset=0.0)
    if not loops:
        raise MeshError("the plane x = 0 does not cut the capsule")
    return loops[0][:, [2, 1]]


def segment_outline(start: Array, end: Array, samples: int = 256) -> Array:
    """The outline in (z, y) of the union of segments ``start[k] → end[k]`` (``(m, 2)`` each, (z, y)):
    at each of ``samples`` z from the smallest to the largest, the largest and the smallest y at which a
    segment crosses that z, as a closed counter-clockwise polygon ``(2 samples, 2)`` from the front
    (largest z) along the top.

    The outline of a projected surface of flat triangles is that of its projected edges: the largest y
    of a triangle's section at z lies on one of its edges.
    """
    p, q = np.asarray(start, dtype=float), np.asarray(end, dtype=float)
    z = np.linspace(min(p[:, 0].min(), q[:, 0].min()), max(p[:, 0].max(), q[:, 0].max()), samples)
    low, high = np.minimum(p[:, 0], q[:, 0]), np.maximum(p[:, 0], q[:, 0])
    dz = np.where(high > low, q[:, 0] - p[:, 0], 1.0)
    crosses = (z[:, None] >= low[None]) & (z[:, None] <= high[None]) & (high > low)[None]
    y = p[None, :, 1] + (z[:, None] - p[None, :, 0]) / dz[None] * (q[:, 1] - p[:, 1])[None]
    top = np.where(crosses, y, -np.inf).max(axis=1)
    bottom = np.where(crosses, y, np.inf).min(axis=1)
    return np.vstack([np.column_stack([z[::-1], top[::-1]]), np.column_stack([z, bottom])])


def meridian_outline(profile: Array, samples: int = 256) -> Array:
    """The outline seen from the side of the axisymmetric capsule whose meridian section (z, y) is the
    closed polygon ``profile`` ``(k, 2)`` (both halves): :func:`segment_outline` of its sides (a
    parachute's dimple is hidden behind its rim)."""
    p = np.asarray(profile, dtype=float)
    return segment_outline(p, np.roll(p, -1, axis=0), samples)


def projected_outline(mesh: SurfaceMesh, samples: int = 256) -> Array:
    """The capsule's outline seen along x (a microscope's line of sight through the depth), in (z, y):
    :func:`segment_outline` of its edges projected on the zy plane, ``(2 samples, 2)``."""
    edges = mesh.edges
    zy = mesh.points[:, [2, 1]]
    return segment_outline(zy[edges[:, 0]], zy[edges[:, 1]], samples)


def profile_observables(mesh: SurfaceMesh, *, length_scale: float = 1.0,
                        radius: float = 1.0, off_axis: bool = False) -> ProfileObservables:
    """Observables of the capsule's mid-plane (x = 0) profile (physics.md §5).

    L_a is measured along the channel's axis y = 0, the capsule's axis of symmetry when it is centred;
    with ``off_axis`` (a capsule off the axis or migrating) along its own axis, the line parallel to z
    through the profile's area centroid (an off-centre capsule's rear would otherwise be cut anywhere).

    Parameters
    ----------
    mesh
        Closed capsule surface, axis z, centred anywhere.
    length_scale
        ℓ, entering a_app = (3 ℓ S / 2π)^(1/3) [length].
    radius
        a, the capsule's radius at rest (the stress-free sphere's unless prestressed), entering Λ = P / (2π a) [length].

    Examples
    --------
    >>> import capsulekit as ck
    >>> obs = profile_observables(ck.icosphere(4), radius=1.0)
    >>> round(obs.L, 3), obs.Lp, round(obs.Lambda, 3)
    (2.0, 0.0, 0.999)
    """
    zy = mid_plane_profile(mesh)
    z, y = zy[:, 0], zy[:, 1]
    L = float(z.max() - z.min())
    cross = z * np.roll(y, -1) - np.roll(z, -1) * y
    area = float(0.5 * abs(cross.sum()))
    axis = float(((y + np.roll(y, -1)) * cross).sum() / (3.0 * cross.sum())) if off_axis else 0.0
    on_axis = axis_crossings(zy, axis)
    if len(on_axis) < 2:
        raise MeshError(f"the profile does not cross the line y = {axis:.3g} twice")
    La = float(on_axis.max() - on_axis.min())
    perimeter = float(np.linalg.norm(zy - np.roll(zy, -1, axis=0), axis=1).sum())
    return ProfileObservables(
        L=L, La=La, Lp=L - La, area=area,
        a_app=float((3.0 * length_scale * area / (2.0 * np.pi)) ** (1.0 / 3.0)),
        perimeter=perimeter, Lambda=perimeter / (2.0 * np.pi * radius),
    )


TIP_CHECK_STRETCH = 2.0
"""Front-tip stretch above which a steady state is checked for a check one resolution finer: the mesh-held NH
states measured had λ_tip ≥ 3.2 at 2562 nodes, and 642-node tips moved by 8–35 % from λ ≈ 2 on
(docs/validation.md, "The front-tip stretch")."""

TIP_TOLERANCE = 0.1
"""Largest relative change of the front-tip stretch under one refinement for a steady NH state to
count as resolved. Below Ca_max the tip stretch converges (tube, a/ℓ 1.1, Ca 0.0642: 2.819 → 2.807
from 65 to 129 meridian nodes); near and above it the mesh sets it (Ca 0.0671: 5.71 → 3.69; square,
Ca 0.1: 4.0 → 6.3 → 12.1 from 642 to 10242 nodes), because the NH isotropic tension cannot exceed
G_s (:func:`tip_stretch`)."""


def tip_stretch(mesh: SurfaceMesh, reference: SurfaceMesh) -> float:
    """Stretch λ of the membrane at the capsule's front tip: √(A/A⁰) over the triangles around the
    most downstream node (largest z), ``reference`` the stress-free mesh (same connectivity).

    The front pole is stretched isotropically (λ1 = λ2 = λ), where the NH isotropic tension
    τ = G_s (1 − λ⁻⁶) stays below G_s (physics.md §2): a flow that needs a larger tip tension
    stretches an NH tip without bound, and on a fixed Lagrangian mesh λ then grows with every
    refinement (docs/validation.md, Fig. 3b). Whether λ converges under refinement is how a
    steady NH state near Ca_max is told from one the mesh holds up.
    """
    tip = int(np.argmax(mesh.points[:, 2]))
    around = np.flatnonzero((mesh.triangles == tip).any(axis=1))
    return float(np.sqrt(mesh.triangle_areas[around].sum() / reference.triangle_areas[around].sum()))


def widest_cross_section(mesh: SurfaceMesh) -> Array:
    """The xy section at the z of the capsule's widest point (corner filling, paper Fig. 3a).

    Returns the longest loop of the section by the plane z = z_w, where z_w is the z of the node
    farthest from the axis, as an ``(k, 2)`` polygon in (x, y).
    """
    r = np.hypot(mesh.points[:, 0], mesh.points[:, 1])
    z_w = float(mesh.points[np.argmax(r), 2])
    loops = plane_section(mesh, axis=2, offset=z_w)
    return loops[0][:, :2]


def second_moment(mesh: SurfaceMesh) -> Array:
    """∫_V (x − c)(x − c)ᵀ dV over the enclosed volume, shape ``(3, 3)``.

    Exact for the polyhedron: sum over the tetrahedra (c, x0, x1, x2) of
    (V_t/20) [Σ_k v_k v_kᵀ + (Σ_k v_k)(Σ_k v_k)ᵀ], v_k = x_k − c.
    """
    v = mesh.points[mesh.triangles] - mesh.centroid  # (m, 3, 3)
    vol = np.einsum("ij,ij->i", v[:, 0], np.cross(v[:, 1], v[:, 2])) / 6.0
    s = v.sum(axis=1)
    M = np.einsum("mki,mkj->mij", v, v) + np.einsum("mi,mj->mij", s, s)
    return np.einsum("m,mij->ij", vol / 20.0, M)


def taylor_deformation(mesh: SurfaceMesh) -> dict[str, float]:
    """Taylor deformation D12 and inclination of a capsule in simple shear u = γ̇ y e_x.

    The shape is replaced by the ellipsoid with the same volume second moment (∫ x_i² dV = V a_i²/5
    along its principal axes); L1, L2 are the major and minor semi-axes in the shear plane xy,
    D12 = (L1 − L2)/(L1 + L2), and the angle is that of the major axis from the flow direction x
    (degrees, in (−90, 90]). Small-deformation theory: D12 = (25/12) Ca, 45° (NH, λ = 1).
    """
    M = second_moment(mesh)[:2, :2]  # the shear plane; z is a principal axis by symmetry
    eigval, eigvec = np.linalg.eigh(M)
    semi = np.sqrt(5.0 * eigval / mesh.volume)
    major = eigvec[:, 1]
    angle = float(np.degrees(np.arctan2(major[1], major[0])))
    angle = angle - 180.0 if angle > 90.0 else angle + 180.0 if angle <= -90.0 else angle
    return {"D12": float((semi[1] - semi[0]) / (semi[1] + semi[0])), "angle_deg": angle,
            "L1": float(semi[1]), "L2": float(semi[0])}


def point_polygon_distance(points: Array, polygon: Array) -> Array:
    """Distance from each point (k, 2) to the closed polygon (p, 2) (its nearest segment)."""
    a, b = polygon, np.roll(polygon, -1, axis=0)
    ab = b - a
    s = np.einsum("kpi,pi->kp", points[:, None, :] - a[None], ab) / np.einsum("pi,pi->p", ab, ab)
    nearest = a[None] + np.clip(s, 0.0, 1.0)[..., None] * ab[None]
    return np.linalg.norm(points[:, None, :] - nearest, axis=2).min(axis=1)


def profile_distance(first: Array, second: Array, *, samples: int = 400) -> float:
    """RMS normal distance between two closed profiles (k, 2), e.g. NH and SK mid-plane profiles.

    Both polygons are resampled at ``samples`` points equally spaced in arc length; the distance of
    each sample to the other polygon is taken, and the RMS runs over both sets (symmetric). The
    profiles are compared where they are (the capsule-centroid frame of the runs): no alignment.
    Same units as the profiles.
    """
    def resample(polygon: Array) -> Array:
        closed = np.vstack([polygon, polygon[:1]])
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(closed, axis=0), axis=1))])
        s = np.linspace(0.0, arc[-1], samples, endpoint=False)
        return np.stack([np.interp(s, arc, closed[:, k]) for k in range(2)], axis=1)

    d = np.concatenate([point_polygon_distance(resample(first), second),
                        point_polygon_distance(resample(second), first)])
    return float(np.sqrt(np.mean(d**2)))


def corner_filling(section: Array) -> float:
    """How far an xy cross-section reaches into the corners of a square channel.

    Ratio of the section's largest extent along the diagonals (|x| = |y|) to its largest extent
    along the axes: 1 for a circle, √2 for a section that fills the square. Interpolated on the
    polygon (k, 2) at the angles 45°, 135°, 225°, 315° and 0°, 90°, 180°, 270°.
    """
    angle = np.arctan2(section[:, 1], section[:, 0])
    radius = np.hypot(section[:, 0], section[:, 1])
    order = np.argsort(angle)
    angle, radius = angle[order], radius[order]
    at = lambda degrees: np.interp(np.radians(degrees), angle, radius, period=2 * np.pi)
    diagonal = max(at(d) for d in (45.0, 135.0, -45.0, -135.0))
    axes = max(at(d) for d in (0.0, 90.0, 180.0, -90.0))
    return float(diagonal / axes)
