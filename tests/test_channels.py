"""Channels and their undisturbed flows (capsulekit/geometry/channels.py, duct_flow.py, channel_mesh.py)."""

from __future__ import annotations

import dataclasses
import doctest
import math
import time

import numpy as np
import pytest
from scipy.special import zeta

import capsulekit as ck
from capsulekit.geometry import channel_mesh, channels, duct_flow
from capsulekit.geometry.channel_mesh import MESH_DEFAULTS
from capsulekit.geometry.channels import INLET, OUTLET, WALL, UndisturbedFlow
from capsulekit.geometry.duct_flow import duct_error_bound, duct_flux, duct_velocity_reference

WALL_TOL = 1e-10  # |u∞| on wall nodes, units of V
SERIES_TOL = 1e-10  # default series vs brute force, units of V
MEAN_TOL = 1e-8  # quadrature mean vs V, relative
UMAX_SQUARE = 2.09626  # physics.md §3
UMAX_TOL = 5e-6
VOLUME_RTOL = 1e-10
DIV_TOL = 1e-6  # |div u| by central differences, step FD_STEP
FD_STEP = 1e-4
CHI_TOL = 1e-14  # Legendre χ₃, absolute
REF_TERMS = 2**17  # brute-force series: tail ≤ a²/(π³ N²) ≈ 2e-12 a² even on the walls

CHANNELS = [
    ck.SquareChannel(),
    ck.RectangularChannel(width=2.3, depth=1.6, mean_velocity=1.7),
    ck.CircularChannel(radius=1.3, mean_velocity=0.8),
]
IDS = ["square", "rectangular", "circular"]


def _interior_points(channel, n, rng, margin=0.05):
    """Random points of the cross-section at least ``margin`` ℓ from the wall, random z."""
    out = []
    while sum(len(o) for o in out) < n:
        p = rng.uniform(-1.0, 1.0, (4 * n, 3)) * np.array([2.0, 2.0, 3.0]) * channel.length_scale
        out.append(p[channel.wall_distance(p) > margin * channel.length_scale])
    return np.concatenate(out)[:n]


def _half_sides(channel):
    return channel.half_depth, channel.half_width


@pytest.fixture(scope="module")
def meshes():
    return {name: ch.boundary_mesh() for name, ch in zip(IDS, CHANNELS, strict=True)}


# ------------------------------------------------------------------------------- contract
@pytest.mark.parametrize("channel", CHANNELS, ids=IDS)
def test_channel_protocol(channel):
    assert isinstance(channel, ck.Channel) and isinstance(channel, UndisturbedFlow)
    assert channel.bounded is True
    with pytest.raises(dataclasses.FrozenInstanceError):
        channel.mean_velocity = 2.0
    assert hash(channel) == hash(dataclasses.replace(channel))


def test_length_scales():
    assert ck.SquareChannel(half_side=2.5).length_scale == 2.5
    assert ck.RectangularChannel(width=8.0, depth=2.0).length_scale == pytest.approx(2.0, rel=1e-15)
    assert ck.CircularChannel(radius=3.0).length_scale == 3.0
    assert ck.RectangularChannel(width=4.0, depth=2.0).cross_section_area == pytest.approx(8.0)
    assert ck.CircularChannel(radius=2.0).cross_section_area == pytest.approx(4 * math.pi)


# ------------------------------------------------------------------------------- velocity
@pytest.mark.parametrize("name, channel", list(zip(IDS, CHANNELS, strict=True)), ids=IDS)
def test_velocity_vanishes_on_wall_nodes(meshes, name, channel):
    mesh = meshes[name]
    wall = np.unique(mesh.triangles[mesh.labels == WALL])
    u = channel.undisturbed_velocity(mesh.points[wall])
    assert np.abs(u).max() <= WALL_TOL * channel.mean_velocity


@pytest.mark.parametrize("name, channel", list(zip(IDS, CHANNELS, strict=True)), ids=IDS)
def test_velocity_on_end_sections_is_the_analytic_field(meshes, name, channel):
    mesh = meshes[name]
    wall = np.unique(mesh.triangles[mesh.labels == WALL])
    ends = np.setdiff1d(np.unique(mesh.triangles[mesh.labels != WALL]), wall)  # inner section nodes
    p = mesh.points[ends]
    u = channel.undisturbed_velocity(p)
    if isinstance(channel, ck.CircularChannel):
        expected = 2 * channel.mean_velocity * (1 - (p[:, 0] ** 2 + p[:, 1] ** 2) / channel.radius**2)
    else:  # independent brute-force series, normalised by the exact flux
        a, b = _half_sides(channel)
        mean = duct_flux(a, b) / (4 * a * b)
        expected = channel.mean_velocity / mean * duct_velocity_reference(p[:, 0], p[:, 1], a, b, 4096)
    np.testing.assert_allclose(u[:, 2], expected, rtol=0, atol=SERIES_TOL * channel.mean_velocity)
    assert np.all(u[:, :2] == 0) and np.all(u[:, 2] > 0)


@pytest.mark.parametrize("channel", CHANNELS, ids=IDS)
def test_cross_section_mean_is_mean_velocity(channel):
    if isinstance(channel, ck.CircularChannel):  # polar Gauss: Gauss–Legendre in r (weight r), uniform θ
        t, w = np.polynomial.legendre.leggauss(16)
        r, wr = channel.radius * (t + 1) / 2, w * channel.radius / 2 * channel.radius * (t + 1) / 2
        th = 2 * np.pi * np.arange(16) / 16
        R, TH = np.meshgrid(r, th, indexing="ij")
        pts = np.stack([R * np.cos(TH), R * np.sin(TH), np.zeros_like(R)], -1)
        weights = np.outer(wr, np.full(16, 2 * np.pi / 16))
    else:  # tensor Gauss–Legendre (u has only weak r² log r corner singularities)
        a, b = _half_sides(channel)
        t, w = np.polynomial.legendre.leggauss(64)
        X, Y = np.meshgrid(a * t, b * t, indexing="ij")
        pts = np.stack([X, Y, np.zeros_like(X)], -1)
        weights = np.outer(w, w) * a * b
    mean = (weights * channel.undisturbed_velocity(pts)[..., 2]).sum() / weights.sum()
    assert weights.sum() == pytest.approx(channel.cross_section_area, rel=1e-13)
    assert mean == pytest.approx(channel.mean_velocity, rel=MEAN_TOL)


@pytest.mark.parametrize("half_side, V", [(1.0, 1.0), (2.5, 3.0), (0.01, 1e-3)])
def test_square_duct_max_velocity(half_side, V):
    duct = ck.SquareChannel(half_side=half_side, mean_velocity=V)
    assert abs(duct.max_velocity / V - UMAX_SQUARE) <= UMAX_TOL
    ref = duct_velocity_reference(np.zeros(1), np.zeros(1), 1.0, 1.0, 64)[0] / (duct_flux(1.0, 1.0) / 4)
    assert duct.max_velocity / V == pytest.approx(ref, abs=1e-12)  # 2.0962560146843...
    assert duct.undisturbed_velocity([0.0, 0.0, 7.0])[2] == pytest.approx(duct.max_velocity, rel=1e-15)


def _near_wall_points(a, b):
    """Points near walls and corners (fractions of the half-sides), plus exact wall and corner points."""
    f = np.array([
        [0, 0], [0.5, 0.5], [0.3, -0.7], [1 - 1e-3, 0], [0, 1 - 1e-3], [1 - 1e-3, 1 - 1e-3],
        [1 - 1e-6, 1 - 1e-2], [1 - 1e-2, 1 - 1e-6], [1 - 1e-5, 1 - 1e-5], [-(1 - 1e-4), 1 - 1e-3],
        [0.999, 0.5], [0.5, -0.999], [1, 0.3], [0.3, 1], [1, 1], [-1, -1], [1 - 1e-8, 0.2],
        [0.2, 1 - 1e-8], [1 - 1e-3, -(1 - 1e-7)],
    ])  # fmt: skip
    return f[:, 0] * a, f[:, 1] * b


@pytest.mark.parametrize("width, depth", [(2.0, 2.0), (2.3, 1.6), (1.0, 4.0)])
def test_series_converged_near_walls_and_corners(width, depth):
    duct = ck.RectangularChannel(width=width, depth=depth)
    a, b = depth / 2, width / 2
    x, y = _near_wall_points(a, b)
    u = duct.undisturbed_velocity(np.column_stack([x, y, np.zeros_like(x)]))[:, 2]
    thin_a = a <= b  # brute force with the Poiseuille profile in the thin direction
    ref = (duct_velocity_reference(x, y, a, b, REF_TERMS) if thin_a
           else duct_velocity_reference(y, x, b, a, REF_TERMS))  # fmt: skip
    ref *= duct.mean_velocity / (duct_flux(a, b) / (4 * a * b))
    np.testing.assert_allclose(u, ref, rtol=0, atol=SERIES_TOL)


def test_legendre_chi3():
    """χ₃ against identities on |q| = 1 and the brute-force power series inside, across the switch."""
    theta = np.linspace(0, np.pi / 2, 101)
    wall = duct_flow.legendre_chi3(1j * theta)  # Σ_odd sin(nθ)/n³ = (π/8) θ (π − θ)
    np.testing.assert_allclose(wall.imag, np.pi / 8 * theta * (np.pi - theta), rtol=0, atol=CHI_TOL)
    assert abs(duct_flow.legendre_chi3(0.0) - 7 / 8 * zeta(3.0)) <= CHI_TOL
    rng = np.random.default_rng(3)
    re = np.concatenate([-rng.uniform(0.01, 3, 300), np.full(20, -1 + 1e-13), np.full(20, -1 - 1e-13)])
    mu = re + 1j * np.concatenate([rng.uniform(0, np.pi / 2, 300), np.tile(theta[:20], 2)])
    q = np.exp(mu)
    n = 2 * np.arange(3000) + 1.0  # |q| ≤ e^{−0.01}: q^6001 ≈ 1e-26
    brute = (q[:, None] ** n / n**3).sum(axis=1)
    np.testing.assert_allclose(duct_flow.legendre_chi3(mu), brute, rtol=0, atol=CHI_TOL)


@pytest.mark.parametrize("a, b", [(1.0, 1.0), (0.8, 1.15), (1.0, 10.0), (2.0, 0.5), (1.0, 1e3)])
def test_a_priori_error_bound(a, b):
    assert duct_error_bound(a, b) <= 1e-14 * duct_flux(a, b) / (4 * a * b)  # measured ≈ 3e-15 ū


def test_speed_everywhere():
    """10⁴ points in well under 0.1 s, also when they all crowd into a corner (fixed cost per point)."""
    duct = ck.SquareChannel()
    rng = np.random.default_rng(0)
    spread = rng.uniform(-1, 1, (10_000, 3))
    corner = np.column_stack([1 - rng.uniform(0, 1e-4, (10_000, 2)), np.zeros(10_000)])
    for p in (spread, corner):
        assert min(_timed(duct.undisturbed_velocity, p) for _ in range(3)) < 0.1  # measured 5-15 ms


def _timed(f, *args):
    t = time.perf_counter()
    f(*args)
    return time.perf_counter() - t


def test_rectangular_reduces_to_square():
    rng = np.random.default_rng(1)
    p = rng.uniform(-1, 1, (500, 3))
    u_sq = ck.SquareChannel(half_side=1.0, mean_velocity=2.0).undisturbed_velocity(p)
    u_re = ck.RectangularChannel(width=2.0, depth=2.0, mean_velocity=2.0).undisturbed_velocity(p)
    np.testing.assert_allclose(u_re, u_sq, rtol=0, atol=1e-13)


def test_rectangular_swap_symmetry():
    rng = np.random.default_rng(2)
    W, h = 2.3, 1.6
    p = rng.uniform(-1, 1, (500, 3)) * [h / 2, W / 2, 3.0]
    u = ck.RectangularChannel(width=W, depth=h).undisturbed_velocity(p)
    u_swapped = ck.RectangularChannel(width=h, depth=W).undisturbed_velocity(p[:, [1, 0, 2]])
    np.testing.assert_allclose(u_swapped[:, 2], u[:, 2], rtol=0, atol=1e-12)


def test_large_aspect_ratio_tends_to_plane_poiseuille():
    """u(0)/V → 3/2 with error (3/2)·(1/(1 − c h/W) − 1), c = (192/π⁵)(31/32)ζ(5) ≈ 0.630: rate 1."""
    aspect = np.array([10.0, 100.0, 1000.0])
    err = np.array([ck.RectangularChannel(width=s, depth=1.0).max_velocity - 1.5 for s in aspect])
    assert np.all(err > 0) and err[-1] < 1e-3
    slope = np.polyfit(np.log(aspect), np.log(err), 1)[0]
    assert slope == pytest.approx(-1.0, abs=0.02)  # first order in h/W
    assert err[-1] * aspect[-1] == pytest.approx(1.5 * 0.6302, rel=2e-3)


FLOWS = [*CHANNELS, ck.SimpleShear(shear_rate=1.3)]


@pytest.mark.parametrize("flow", FLOWS, ids=[*IDS, "shear"])
def test_divergence_free_by_finite_differences(flow):
    rng = np.random.default_rng(4)
    p = _interior_points(flow, 50, rng) if flow.bounded else rng.normal(size=(50, 3))
    div = np.zeros(len(p))
    for i in range(3):
        e = np.zeros(3)
        e[i] = FD_STEP
        div += (flow.undisturbed_velocity(p + e)[:, i] - flow.undisturbed_velocity(p - e)[:, i]) / (
            2 * FD_STEP
        )
    assert np.abs(div).max() < DIV_TOL


@pytest.mark.parametrize("channel", CHANNELS, ids=IDS)
def test_laplacian_is_the_constant_pressure_gradient(channel):
    """μ∇²u_z = dp/dz is uniform (Stokes, pressure-driven): five-point Laplacian, step 1e-3."""
    rng = np.random.default_rng(5)
    p, h = _interior_points(channel, 40, rng, margin=0.05), 1e-3

    def u(q):
        return channel.undisturbed_velocity(q)[:, 2]

    lap = sum(u(p + e) + u(p - e) for e in (np.array([h, 0, 0]), np.array([0, h, 0]))) - 4 * u(p)
    lap /= h**2
    if isinstance(channel, ck.CircularChannel):
        expected = -8 * channel.mean_velocity / channel.radius**2
    else:
        a, b = _half_sides(channel)
        expected = -channel.mean_velocity / (duct_flux(a, b) / (4 * a * b))
    np.testing.assert_allclose(lap, expected, rtol=1e-5)


def test_velocity_outside_is_zero_and_shapes():
    for ch in CHANNELS:
        far = np.array([[3.0, 0.0, 0.0], [0.0, -3.0, 1.0], [2.0, 2.0, 0.0]]) * ch.length_scale
        assert np.all(ch.undisturbed_velocity(far) == 0)
        assert ch.undisturbed_velocity(np.zeros((2, 4, 3))).shape == (2, 4, 3)
        assert ch.undisturbed_velocity([0.0, 0.0, 0.0]).shape == (3,)


# ------------------------------------------------------------------------- boundary mesh
def _prism_polygon(channel, mesh):
    """Perimeter polygon of the mesh (its wall nodes at the outlet) and its area (shoelace)."""
    z_max = mesh.points[:, 2].max()
    wall = np.unique(mesh.triangles[mesh.labels == WALL])
    ring = mesh.points[wall][mesh.points[wall, 2] == z_max][:, :2]
    ring = ring[np.argsort(np.arctan2(ring[:, 1], ring[:, 0]))]
    x, y = ring[:, 0], ring[:, 1]
    area = 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
    perimeter = np.linalg.norm(ring - np.roll(ring, -1, axis=0), axis=1).sum()
    return ring, area, perimeter


@pytest.mark.parametrize("name, channel", list(zip(IDS, CHANNELS, strict=True)), ids=IDS)
def test_boundary_mesh_closed_outward_and_labelled(meshes, name, channel):
    mesh = meshes[name]
    L = MESH_DEFAULTS["half_length"] * channel.length_scale
    assert mesh.is_closed()
    assert len(np.unique(mesh.points, axis=0)) == mesh.n_points  # no duplicate nodes
    assert len(np.unique(mesh.triangles)) == mesh.n_points  # every node used
    assert set(np.unique(mesh.labels)) == {WALL, INLET, OUTLET}
    assert mesh.points[:, 2].min() == -L and mesh.points[:, 2].max() == L
    _, poly_area, poly_perimeter = _prism_polygon(channel, mesh)
    if not isinstance(channel, ck.CircularChannel):
        assert poly_area == pytest.approx(channel.cross_section_area, rel=1e-14)
    assert mesh.volume == pytest.approx(poly_area * 2 * L, rel=VOLUME_RTOL)
    assert mesh.area == pytest.approx(poly_perimeter * 2 * L + 2 * poly_area, rel=VOLUME_RTOL)
    n, c = mesh.triangle_normals, mesh.triangle_centroids
    for label, sign in ((INLET, -1.0), (OUTLET, 1.0)):
        sel = mesh.labels == label
        np.testing.assert_allclose(c[sel, 2], sign * L, rtol=0, atol=1e-14 * L)
        np.testing.assert_allclose(n[sel], np.tile([0, 0, sign], (sel.sum(), 1)), atol=1e-12)
        assert mesh.triangle_areas[sel].sum() == pytest.approx(poly_area, rel=1e-12)
    wall = mesh.labels == WALL
    assert np.abs(n[wall, 2]).max() < 1e-12
    assert np.all(np.einsum("ij,ij->i", n[wall, :2], c[wall, :2]) > 0)  # outward from the axis
    assert np.all(channel.contains(mesh.points))
    np.testing.assert_allclose(channel.wall_distance(mesh.points[np.unique(mesh.triangles[wall])]), 0,
                               atol=1e-12)  # fmt: skip


@pytest.mark.parametrize("name, channel", list(zip(IDS, CHANNELS, strict=True)), ids=IDS)
def test_boundary_mesh_element_sizes(meshes, name, channel):
    mesh, ell = meshes[name], channel.length_scale
    h = MESH_DEFAULTS["element_size"] * ell
    z = np.unique(mesh.points[:, 2])
    dz = np.diff(z)
    assert np.all(dz <= h * (1 + 1e-12)) and np.all(dz > 0.9 * h)  # uniform: no axial grading by default
    assert np.allclose(z, -z[::-1], atol=1e-14 * ell)  # symmetric about z = 0
    ring, _, _ = _prism_polygon(channel, mesh)
    side = np.linalg.norm(ring - np.roll(ring, -1, axis=0), axis=1)
    assert side.max() <= h * (1 + 1e-12) and side.min() > 0.5 * h
    e = mesh.edge_lengths
    assert e.max() <= math.hypot(h, h) * (1 + 1e-12)  # near-isotropic triangles everywhere
    assert mesh.triangle_areas.min() > 0.1 * h**2  # no degenerate triangle


def test_rectangular_corners_are_nodes_and_mesh_symmetric():
    duct = ck.RectangularChannel(width=2.3, depth=1.6)
    mesh = duct.boundary_mesh(element_size=0.25, half_length=3.0, refined_half_length=1.0, growth=1.3)
    key = {tuple(np.round(p, 12)): i for i, p in enumerate(mesh.points)}
    for z in np.unique(mesh.points[:, 2]):
        for sx in (-1, 1):
            for sy in (-1, 1):
                assert tuple(np.round([sx * 0.8, sy * 1.15, z], 12)) in key
    tris = {tuple(sorted(t)) for t in mesh.triangles.tolist()}
    for mirror in (np.array([-1, 1, 1]), np.array([1, -1, 1]), np.array([1, 1, -1])):
        image = [key[tuple(np.round(p, 12) + 0.0)] for p in mesh.points * mirror]
        assert {tuple(sorted(image[i] for i in t)) for t in mesh.triangles.tolist()} == tris


def test_boundary_mesh_options():
    duct = ck.SquareChannel(half_side=2.0)
    mesh = duct.boundary_mesh(element_size=0.3, half_length=5.0, refined_half_length=1.5, growth=1.5,
                              max_element_size=0.9)  # fmt: skip
    z = np.unique(mesh.points[:, 2])
    assert z[0] == -5.0 and z[-1] == 5.0
    dz = np.diff(z)
    assert np.all(dz[np.abs(z[1:] + z[:-1]) / 2 < 1.5] <= 0.3 * (1 + 1e-12))
    assert dz.max() <= 0.9 * (1 + 1e-12) and mesh.is_closed()
    uniform = duct.boundary_mesh(element_size=0.5, half_length=4.0, refined_half_length=4.0)
    assert np.allclose(np.diff(np.unique(uniform.points[:, 2])), 0.5)


def test_circular_mesh_volume_converges_under_refinement():
    """Volume of the inscribed-polygon prism → π R² · 2 L_t at the rate (2π/n_p)²/6: order 2."""
    tube = ck.CircularChannel(radius=1.0)
    sizes = [0.4, 0.2, 0.1]
    errs, ring_counts = [], []
    for h in sizes:
        mesh = tube.boundary_mesh(element_size=h, half_length=1.0, refined_half_length=1.0)
        errs.append(1 - mesh.volume / (math.pi * 2.0))
        wall = np.unique(mesh.triangles[mesh.labels == WALL])
        ring_counts.append(int(np.sum(mesh.points[wall, 2] == 1.0)))
    theta = 2 * np.pi / np.array(ring_counts)
    np.testing.assert_allclose(errs, 1 - np.sin(theta) / theta, rtol=1e-9)  # inscribed polygon
    slope = np.polyfit(np.log(sizes), np.log(errs), 1)[0]
    assert slope == pytest.approx(2.0, abs=0.15)  # second order in h


def test_axial_levels_grading():
    z = channel_mesh.axial_levels(6.0, 0.2, refined_half_length=2.0, growth=1.2, max_element_size=1.0)
    dz = np.diff(z[len(z) // 2 :])
    assert z[len(z) // 2] == 0 and z[-1] == 6.0
    graded = dz[10:]
    ratio = graded[1:] / graded[:-1]
    assert np.all((ratio > 1.2 - 1e-9) | np.isclose(graded[1:], graded.max()))  # geometric, then capped


def test_axial_levels_properties_over_random_options():
    rng = np.random.default_rng(7)
    for _ in range(300):
        L, h = rng.uniform(0.05, 10), rng.uniform(0.01, 2)
        zr = rng.choice([0.0, rng.uniform(0, 12), rng.uniform(0, h)])
        g, hmax = rng.choice([1.0, rng.uniform(1, 3)]), h * rng.uniform(1, 10)
        z = channel_mesh.axial_levels(L, h, refined_half_length=zr, growth=g, max_element_size=hmax)
        dz = np.diff(z)
        assert z[0] == -L and z[-1] == L and np.all(dz > 0)
        np.testing.assert_allclose(z, -z[::-1], atol=1e-14 * L)
        assert dz.max() <= hmax * (1 + 1e-12) and dz.min() >= 0.3 * min(h, L)
        inner = np.abs(z[1:] + z[:-1]) / 2 < zr - 0.5 * h
        assert np.all(dz[inner] <= h * (1 + 1e-12))


# ---------------------------------------------------------------- distances and validation
def test_wall_distance_and_contains():
    sq = ck.SquareChannel(half_side=1.0)
    p = np.array(
        [[0, 0, 0], [0.9, 0, 5], [0.5, -0.8, 0], [1, 1, 0], [1.5, 0, 0], [2, 2, 0], [1 + 1e-14, 0, 0]]
    )
    np.testing.assert_allclose(sq.wall_distance(p), [1, 0.1, 0.2, 0, -0.5, -math.sqrt(2), -1e-14], atol=1e-15)
    assert sq.contains(p).tolist() == [True, True, True, True, False, False, True]
    re = ck.RectangularChannel(width=4.0, depth=2.0)
    q = np.array([[0, 0, 0], [0.5, 1.9, 0], [0, 2.5, 0]])
    np.testing.assert_allclose(re.wall_distance(q), [1.0, 0.1, -0.5], atol=1e-15)
    assert re.contains(q).tolist() == [True, True, False]
    tube = ck.CircularChannel(radius=2.0)
    r = np.array([[0, 0, 0], [1.2, 1.6, 3], [0, 2.5, 0]])
    np.testing.assert_allclose(tube.wall_distance(r), [2.0, 0.0, -0.5], atol=1e-15)
    assert tube.contains(r).tolist() == [True, True, False]


@pytest.mark.parametrize(
    "make",
    [
        lambda v: ck.SquareChannel(half_side=v),
        lambda v: ck.SquareChannel(mean_velocity=v),
        lambda v: ck.RectangularChannel(width=v, depth=1.0),
        lambda v: ck.RectangularChannel(width=1.0, depth=v),
        lambda v: ck.CircularChannel(radius=v),
        lambda v: ck.CircularChannel(mean_velocity=v),
        lambda v: ck.SimpleShear(shear_rate=v),
    ],
)
@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf, "wide", None])
def test_parameter_validation(make, bad):
    with pytest.raises(ck.ParameterError):
        make(bad)


@pytest.mark.parametrize(
    "options",
    [{"element_size": 0.0}, {"element_size": -0.1}, {"element_size": math.nan}, {"half_length": 0.0},
     {"half_length": math.inf}, {"refined_half_length": -1.0}, {"growth": 0.9}, {"growth": math.nan},
     {"max_element_size": 0.05}, {"element_size": "fine"}],
)  # fmt: skip
@pytest.mark.parametrize("channel", CHANNELS, ids=IDS)
def test_mesh_option_validation(channel, options):
    with pytest.raises(ck.ParameterError):
        channel.boundary_mesh(**options)


@pytest.mark.parametrize("channel", [*CHANNELS, ck.SimpleShear()], ids=[*IDS, "shear"])
def test_points_shape_is_checked(channel):
    with pytest.raises(ck.ParameterError):
        channel.undisturbed_velocity(np.zeros((4, 2)))


# ----------------------------------------------------------------------------- shear, doc
def test_simple_shear():
    shear = ck.SimpleShear(shear_rate=2.5)
    rng = np.random.default_rng(6)
    p = rng.normal(size=(100, 3))
    u = shear.undisturbed_velocity(p)
    np.testing.assert_array_equal(u[:, 0], 2.5 * p[:, 1])
    assert np.all(u[:, 1:] == 0)
    assert shear.boundary_mesh() is None and shear.boundary_mesh(element_size=0.1) is None
    assert shear.bounded is False and shear.length_scale == 1.0
    assert isinstance(shear, UndisturbedFlow) and not isinstance(shear, ck.Channel)
    assert not hasattr(shear, "mean_velocity")
    assert np.all(np.isinf(shear.wall_distance(p))) and np.all(shear.contains(p))


@pytest.mark.parametrize("module", [channels, duct_flow, channel_mesh])
def test_doctests(module):
    failures, _ = doctest.testmod(module)
    assert failures == 0


@pytest.mark.parametrize("aspect", [1.33, 2.0])
def test_rectangular_duct_against_an_independent_finite_difference_solution(aspect):
    """∇²u = −1 on the W × h section by second-order finite differences on two grids, Richardson-
    extrapolated: u_max/V and the flux Q = ∫u of the series within 2e-5 (the extrapolated FD error)."""
    from scipy import sparse
    from scipy.sparse.linalg import spsolve

    from capsulekit.geometry.duct_flow import duct_flux, duct_velocity

    a, b = 1.0, aspect  # half-depth, half-width: W/h = aspect

    def solve(n):
        nx, ny = n, 2 * round(n * aspect / 2) + 1  # odd interior counts: the centre is a node
        hx, hy = 2 * a / (nx + 1), 2 * b / (ny + 1)
        lap = (sparse.kron(sparse.eye(ny), sparse.diags([1.0, -2.0, 1.0], [-1, 0, 1], (nx, nx)) / hx**2)
               + sparse.kron(sparse.diags([1.0, -2.0, 1.0], [-1, 0, 1], (ny, ny)) / hy**2, sparse.eye(nx)))
        u = spsolve(lap.tocsc(), -np.ones(nx * ny))
        flux = u.sum() * hx * hy  # the trapezoidal rule with u = 0 on the walls
        return u.max(), flux

    (m1, q1), (m2, q2) = solve(59), solve(119)
    u_max, flux = (4 * m2 - m1) / 3, (4 * q2 - q1) / 3  # both O(h²)
    assert flux == pytest.approx(duct_flux(a, b), rel=2e-5)
    series_max = duct_velocity(np.zeros(1), np.zeros(1), a, b)[0]
    assert u_max == pytest.approx(series_max, rel=2e-5)
    channel = ck.RectangularChannel(width=2 * b, depth=2 * a)
    assert channel.max_velocity / channel.mean_velocity == pytest.approx(u_max / (flux / (4 * a * b)), rel=3e-5)
