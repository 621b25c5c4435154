"""Profile observables against shapes whose sections are known in closed form."""

import numpy as np
import pytest
from scipy.special import ellipe

import capsulekit as ck
from capsulekit.geometry.sections import mirror_plane, plane_section, surface_section
from capsulekit.observables import (
    meridian_outline,
    mid_plane_profile,
    point_polygon_distance,
    profile_observables,
    projected_outline,
    tip_stretch,
    widest_cross_section,
)

P1_TOL = 2e-3  # second-order chord error of a 2562-node inscribed mesh (h ≈ 0.07 a)


def ellipsoid(level, axes):
    return ck.icosphere(level).with_points(ck.icosphere(level).points * np.asarray(axes))


def test_sphere_profile():
    obs = profile_observables(ck.icosphere(4, radius=0.9), length_scale=1.0, radius=0.9)
    assert obs.L == pytest.approx(1.8, rel=P1_TOL) and obs.La == pytest.approx(1.8, rel=P1_TOL)
    assert abs(obs.Lp) < 1e-12
    assert obs.area == pytest.approx(np.pi * 0.81, rel=P1_TOL)
    assert obs.a_app == pytest.approx((1.5 * 0.81) ** (1 / 3), rel=P1_TOL)  # paper eq. 2, ℓ = 1
    assert obs.Lambda == pytest.approx(1.0, rel=P1_TOL)


def test_ellipsoid_profile_and_second_order_convergence():
    axes = (0.8, 0.7, 1.4)  # the zy section is the ellipse with semi-axes 1.4 (z) and 0.7 (y)
    exact_P = 4 * 1.4 * ellipe(1 - (0.7 / 1.4) ** 2)
    errors, sizes = [], []
    for level in (2, 3, 4, 5):
        mesh = ellipsoid(level, axes)
        obs = profile_observables(mesh, radius=1.0)
        errors.append(abs(obs.perimeter - exact_P) / exact_P)
        sizes.append(mesh.edge_lengths.mean())
        assert obs.area == pytest.approx(np.pi * 1.4 * 0.7, rel=20 * P1_TOL)
    rate = np.polyfit(np.log(sizes), np.log(errors), 1)[0]
    # polygon vertices on the edges of an inscribed surface: O(h²) (measured 2.00, 7.4e-5 at level 5)
    assert rate == pytest.approx(2.0, abs=0.1)
    assert errors[-1] < 1e-4


def test_parachute_depth_of_a_dimpled_sphere():
    """z' = z + β (1 − x² − y²) on the unit sphere: on the axis the rear moves to −1 + β while the
    rim stays; for β = 1 the rear minimum is −1/(4β) at radius √(1 − 1/(4β²)), so L = 2 + 1/4,
    L_a = 2, L_p = 1/4."""
    base = ck.icosphere(5)
    p = base.points.copy()
    p[:, 2] += 1.0 * (1 - p[:, 0] ** 2 - p[:, 1] ** 2)
    obs = profile_observables(base.with_points(p))
    assert obs.La == pytest.approx(2.0, abs=1e-3)
    assert obs.L == pytest.approx(2.25, abs=2e-3)
    assert obs.Lp == pytest.approx(0.25, abs=3e-3)


def dimpled_sphere_outline(count=4000):
    """The side outline of the dimpled sphere above in closed form: with u = √(1 − ρ²) its meridian is
    z = u + u² (front) and z = u² − u (rear), so at each z the outline's radius is that of the smallest
    u (the rim hides the dimple): the rear from z = −1/4 to 0, the front from 0 to 2."""
    z = np.concatenate([np.linspace(-0.25, 0.0, count), np.linspace(0.0, 2.0, count)[1:]])
    u = np.where(z < 0, (1 - np.sqrt(1 + 4 * z)) / 2, (np.sqrt(1 + 4 * z) - 1) / 2)
    rho = np.sqrt(np.clip(1 - u**2, 0, None))
    return np.vstack([np.column_stack([z[::-1], rho[::-1]]), np.column_stack([z, -rho])[:-1]])


def test_the_outline_of_a_dimpled_sphere_hides_its_dimple_seen_through_the_depth_or_from_its_meridian():
    base = ck.icosphere(5)
    p = base.points.copy()
    p[:, 2] += 1.0 * (1 - p[:, 0] ** 2 - p[:, 1] ** 2)
    mesh = base.with_points(p)
    exact = dimpled_sphere_outline()
    for outline in (projected_outline(mesh, 512), meridian_outline(mid_plane_profile(mesh), 512)):
        assert point_polygon_distance(outline, exact).max() < 1e-3  # chord error, h ≈ 0.035 (measured 4.4e-4)
        assert outline[:, 0].min() == pytest.approx(-0.25, abs=1e-3)  # the rim's z, not the dimple's 0
        assert outline[:, 0].max() == pytest.approx(2.0, abs=1e-3)
    # an ellipsoid's outline through the depth is its zy ellipse, whatever its depth
    outline = projected_outline(ellipsoid(4, (1.3, 0.5, 0.9)))
    assert np.abs((outline[:, 0] / 0.9) ** 2 + (outline[:, 1] / 0.5) ** 2 - 1).max() < 2 * P1_TOL  # measured 2.3e-3 at 2562 nodes


def test_sections_of_a_sphere_are_circles():
    mesh = ck.icosphere(4)
    for axis, offset in [(0, 0.0), (1, 0.3), (2, -0.5)]:
        loops = plane_section(mesh, axis=axis, offset=offset)
        assert len(loops) == 1
        r = np.linalg.norm(np.delete(loops[0], axis, axis=1), axis=1)
        assert np.allclose(r, np.sqrt(1 - offset**2), rtol=5e-3)
    assert plane_section(mesh, axis=2, offset=2.0) == []


def test_an_off_centre_section_is_the_smooth_surfaces_not_the_facets():
    """A capsule off the mid-plane is cut between its rows of nodes: the faceted section shrinks linearly
    in the offset (the chords' sag), the butterfly surface's follows the exact ellipse (sections.py)."""
    mesh = ellipsoid(4, (0.8, 0.8, 1.2))
    assert mirror_plane(mesh) and not mirror_plane(mesh, 0, 0.01)
    assert np.array_equal(surface_section(mesh)[0], plane_section(mesh)[0])  # centred: unchanged
    faceted, smooth = [], []
    for d in (0.005, 0.01, 0.02, 0.05, 0.1, 0.2):
        exact = 2.4 * np.sqrt(1.0 - (d / 0.8) ** 2)  # length along z of the ellipse cut at x = d
        moved = mesh.with_points(mesh.points + [d, 0.0, 0.0])
        faceted.append(np.ptp(plane_section(moved)[0][:, 2]) / exact - 1.0)
        smooth.append(np.ptp(surface_section(moved)[0][:, 2]) / exact - 1.0)
    assert np.abs(smooth).max() < 2e-4
    assert np.abs(faceted).max() > 4 * np.abs(smooth).max()
    assert abs(np.ptp(mid_plane_profile(moved)[:, 0]) / exact - 1.0) < 2e-4  # the profile a held capsule shows


def test_widest_cross_section_of_an_ellipsoid():
    xy = widest_cross_section(ellipsoid(4, (0.8, 0.7, 1.4)))
    assert np.abs(xy[:, 0]).max() == pytest.approx(0.8, rel=5e-3)
    assert np.abs(xy[:, 1]).max() == pytest.approx(0.7, rel=5e-3)


def test_profile_missing_the_plane_is_an_error():
    with pytest.raises(ck.MeshError, match="does not cut"):
        profile_observables(ck.icosphere(2).translated([5.0, 0, 0]))


def test_taylor_deformation_of_a_rotated_ellipsoid():
    from capsulekit.observables import second_moment, taylor_deformation

    mesh = ellipsoid(5, (1.3, 0.8, 0.9))
    # second moment of an ellipsoid: V a_i² / 5 (the inscribed mesh is 0.05 % smaller)
    M = second_moment(mesh)
    assert np.allclose(np.diag(M), mesh.volume * np.array([1.3, 0.8, 0.9]) ** 2 / 5, rtol=2e-3)
    c, s = np.cos(np.radians(35.0)), np.sin(np.radians(35.0))
    rotated = mesh.with_points(mesh.points @ np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]]))
    d = taylor_deformation(rotated.translated([0.3, -0.2, 0.1]))
    assert d["angle_deg"] == pytest.approx(35.0, abs=1e-6)
    assert d["D12"] == pytest.approx(0.5 / 2.1, rel=2e-3)


def test_profile_distance_of_concentric_circles_is_the_radius_difference():
    from capsulekit.observables import profile_distance

    theta = np.linspace(0, 2 * np.pi, 300, endpoint=False)
    circle = lambda r: np.stack([r * np.cos(theta), r * np.sin(theta)], axis=1)
    assert profile_distance(circle(1.0), circle(1.1)) == pytest.approx(0.1, rel=1e-3)
    assert profile_distance(circle(1.0), circle(1.0)) < 1e-12
    shifted = circle(1.0) + [0.05, 0.0]  # RMS of |0.05 cos θ| to first order: 0.05/√2
    assert profile_distance(circle(1.0), shifted) == pytest.approx(0.05 / np.sqrt(2), rel=2e-2)


def test_corner_filling_is_one_for_a_circle_and_sqrt2_for_a_square():
    from capsulekit.observables import corner_filling

    theta = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    circle = np.stack([np.cos(theta), np.sin(theta)], axis=1)
    assert corner_filling(circle) == pytest.approx(1.0, abs=1e-4)
    s = np.linspace(-1, 1, 50, endpoint=False)
    square = np.concatenate([np.stack([s, -np.ones_like(s)], 1), np.stack([np.ones_like(s), s], 1),
                             np.stack([-s, np.ones_like(s)], 1), np.stack([-np.ones_like(s), -s], 1)])
    assert corner_filling(square) == pytest.approx(np.sqrt(2), rel=1e-3)


def test_tip_stretch_is_the_stretch_of_the_front_pole():
    """Exact for a uniform inflation; the pole's lateral stretch of an affine map, with an O(h²) error
    from the ring of triangles around the pole (levels 3 → 4: error ÷ 3.9)."""
    errors = []
    for level in (3, 4):
        sphere = ck.icosphere(level, 1.1)
        assert tip_stretch(sphere.with_points(1.3 * sphere.points), sphere) == pytest.approx(1.3, rel=1e-12)
        widened, pulled = (sphere.with_points(sphere.points * k) for k in ([1.2, 1.2, 1.0], [1.0, 1.0, 2.0]))
        assert tip_stretch(widened, sphere) == pytest.approx(1.2, rel=2e-3)
        errors.append(tip_stretch(pulled, sphere) - 1.0)  # stretching along z leaves the pole unstretched
    assert 0 < errors[1] < errors[0] / 3.5 and errors[1] < 2e-3
