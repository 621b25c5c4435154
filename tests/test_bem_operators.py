"""Single-layer operator (capsulekit.bem.operators): analytic Stokes solutions on the icosphere,
convergence rates, the normal null vector, reciprocity, backends against the NumPy reference."""

import numpy as np
import pytest

import capsulekit as ck
from capsulekit.bem.operators import (
    SingleLayerQuadrature,
    single_layer_apply,
    single_layer_matrix,
    single_layer_operator,
)
from capsulekit.errors import ParameterError

BACKEND_RTOL = 1e-10  # numba vs numpy operators, relative to the largest entry
APPLY_RTOL = 1e-12  # matrix-free apply vs matrix product
RADIUS, VISCOSITY = 1.5, 0.7
F0 = np.array([0.3, -0.2, 1.0])  # uniform density [force/area]
U = 2 * RADIUS * F0 / (3 * VISCOSITY)  # velocity of the translating sphere with traction −F0


def translating_sphere(x, a=RADIUS, u=U):
    """Stokes flow of a sphere translating with velocity u, uniform inside (Pozrikidis 1992, §2.3)."""
    r = np.linalg.norm(x, axis=1)
    rr = np.einsum("ni,nj->nij", x, x) / r[:, None, None] ** 2
    eye = np.eye(3)
    T = (3 * a / (4 * r))[:, None, None] * (eye + rr) + (a**3 / (4 * r**3))[:, None, None] * (eye - 3 * rr)
    return np.where((r < a)[:, None], u, np.einsum("nij,j->ni", T, u))


def mesh_size(mesh):
    return mesh.edge_lengths.mean()


# ---------------------------------------------------------------- uniform density: rigid motion
def test_uniform_density_on_a_sphere_moves_it_rigidly_at_second_order():
    # ∫_S G dS = (16πa/3) I on the sphere, so S f0 = 2 a f0 / (3μ) at every surface point
    levels = [1, 2, 3, 4]
    h, err = [], []
    for level in levels:
        mesh = ck.icosphere(level, radius=RADIUS)
        u = single_layer_apply(mesh, np.tile(F0, (mesh.n_points, 1)), viscosity=VISCOSITY)
        h.append(mesh_size(mesh))
        err.append(np.abs(u - U).max() / np.linalg.norm(U))
    rate = np.polyfit(np.log(h), np.log(err), 1)[0]
    # inscribed P1 sphere: geometric error O(h²) (measured rate 2.04; errors 6.5e-2, 1.6e-2,
    # 4.1e-3, 1.0e-3 of |U| for levels 1 to 4)
    assert rate == pytest.approx(2.0, abs=0.15)
    assert err[-1] < 1.2e-3


def test_the_matrix_gives_the_same_rigid_motion_and_the_apply_agrees():
    mesh = ck.icosphere(2, radius=RADIUS)
    f = np.tile(F0, (mesh.n_points, 1))
    A = single_layer_matrix(mesh, viscosity=VISCOSITY)
    assert A.shape == (3 * mesh.n_points, 3 * mesh.n_points)
    u = (A @ f.ravel()).reshape(-1, 3)
    assert np.abs(u - U).max() / np.linalg.norm(U) < 2e-2  # level 2: 1.6e-2 measured
    g = np.random.default_rng(1).normal(size=f.shape)
    ref = (A @ g.ravel()).reshape(-1, 3)
    got = single_layer_apply(mesh, g, viscosity=VISCOSITY)
    assert np.allclose(got, ref, rtol=0, atol=APPLY_RTOL * np.abs(ref).max())


# ---------------------------------------------------------------- near-singular: targets off S
DISTANCES = [0.5, 0.1, 0.02, 0.005]  # d/a from the sphere, outside (+) and inside (−)
NEAR_TOL = 8e-3  # level 3 with the near-field rules: the P1 discretisation error (2e-3 ... 7e-3)
LEVEL = 3


@pytest.fixture(scope="module")
def sphere_targets():
    mesh = ck.icosphere(LEVEL, radius=RADIUS)
    c = mesh.triangle_centroids[::4]
    dirs = c / np.linalg.norm(c, axis=1, keepdims=True)  # above triangle centroids: a node of the
    return mesh, dirs  # degree-5 rule sits there, the worst case for the regular rule


@pytest.mark.parametrize("side", [+1, -1])
def test_velocity_near_the_sphere_needs_the_near_field_rules(side, sphere_targets):
    mesh, dirs = sphere_targets
    f = np.tile(F0, (mesh.n_points, 1))
    errors = {}
    for d in DISTANCES:
        x = dirs * RADIUS * (1 + side * d)
        exact = translating_sphere(x)
        for near in (True, False):
            u = single_layer_apply(mesh, f, x, viscosity=VISCOSITY, near_field=near)
            errors[d, near] = np.abs(u - exact).max() / np.linalg.norm(U)
    # with the near-field rules the error stays at the discretisation level at every distance
    # (measured outside 3.0e-3, 5.1e-3, 6.2e-3, 6.7e-3; inside 1.8e-3 at every distance)
    assert max(errors[d, True] for d in DISTANCES) < NEAR_TOL
    # without them it grows as the target nears the surface (measured at d/a = 0.005:
    # 1.9e-2 outside, 0.61 inside, where the target is 0.05 to 0.14 % of a from a flat triangle)
    assert errors[0.005, False] > 2.5 * errors[0.005, True]
    assert errors[0.5, False] == pytest.approx(errors[0.5, True], rel=1e-3)


def smooth_density(x):
    return np.c_[1 + x[:, 0] * x[:, 1], np.cos(x[:, 2]), x[:, 0] ** 2 - 0.5 * x[:, 2]]


# a much finer quadrature everywhere (a reference, 100x slower), and the degree-5 surface rule
# with the default special pairs (about 1e-7 of the velocity, twice as slow as the default)
FINE = SingleLayerQuadrature(
    far_degree=8, mid_radius=6.0, near_distance=1.5, subdivisions=3, near_points=12,
    near_angular_points=12, singular_points=(3, 16),
)  # fmt: skip
ACCURATE = SingleLayerQuadrature(far_degree=5)
# the default's quadrature error, relative to the largest velocity, is that of the degree-3 surface
# rule on the pairs beyond mid_radius: measured 1.3e-5 (level 2) and 4.3e-6 (level 3) for a smooth
# density, 1.1e-4 and 8.9e-5 for a random one (nodal values without any smoothness, the worst
# case); the O(h²) discretisation error is 1.6e-2 and 4.1e-3
SMOOTH_TOL = {2: 3e-5, 3: 1e-5}
ROUGH_TOL = 2e-4


def test_near_field_quadrature_error_is_far_below_the_discretisation_error():
    # same mesh, same density: the default and the accurate rules against much finer ones
    mesh = ck.icosphere(2)
    f = smooth_density(mesh.points)
    ref = single_layer_apply(mesh, f, quadrature=FINE)
    scale = np.abs(ref).max()
    assert np.abs(single_layer_apply(mesh, f, quadrature=ACCURATE) - ref).max() / scale < 1e-6  # 1.4e-7
    assert np.abs(single_layer_apply(mesh, f) - ref).max() / scale < SMOOTH_TOL[2]


@pytest.mark.parametrize("density", ["smooth", "random"])
def test_fast_self_interaction_against_the_accurate_one_on_a_finer_sphere(density):
    mesh = ck.icosphere(3)
    f = smooth_density(mesh.points) if density == "smooth" else np.random.default_rng(5).normal(size=(642, 3))
    ref = single_layer_apply(mesh, f, quadrature=ACCURATE)
    err = np.abs(single_layer_apply(mesh, f) - ref).max() / np.abs(ref).max()
    assert err < (SMOOTH_TOL[3] if density == "smooth" else ROUGH_TOL)


@pytest.fixture(scope="module")
def thin_film():
    """A level-3 capsule (volume of a sphere of radius 1.05) squeezed into the unit square channel
    with a lubrication film of 0.02 at the walls (a tenth of the wall element size), and the wall."""
    capsule = ck.icosphere(3)
    p = capsule.points.copy()
    p[:, :2] *= 0.98
    p[:, 2] *= 1.05**3 / 0.98**2
    wall = ck.SquareChannel().boundary_mesh(half_length=3.0)
    return capsule.with_points(p), wall


@pytest.mark.parametrize("direction", ["capsule->wall", "wall->capsule"])
def test_fast_capsule_wall_interaction_in_a_thin_film(direction, thin_film):
    capsule, wall = thin_film
    source, targets = (capsule, wall.points) if direction == "capsule->wall" else (wall, capsule.points)
    f = smooth_density(source.points) * np.exp(-(source.points[:, 2:3] ** 2))
    ref = single_layer_apply(source, f, targets, quadrature=FINE)
    scale = np.abs(ref).max()
    # measured 7.1e-8 and 9.9e-8 (accurate), 8.0e-6 and 7.5e-6 (default)
    assert np.abs(single_layer_apply(source, f, targets, quadrature=ACCURATE) - ref).max() / scale < 1e-6
    assert np.abs(single_layer_apply(source, f, targets) - ref).max() / scale < 2e-5


def test_prepared_operator_gives_the_functional_results():
    capsule, wall = ck.icosphere(2), ck.SquareChannel().boundary_mesh(element_size=0.4, half_length=2.0)
    rng = np.random.default_rng(3)
    S = single_layer_operator(wall, capsule.points * 0.95, viscosity=VISCOSITY)
    assert S.shape == (3 * capsule.n_points, 3 * wall.n_points)
    for _ in range(2):  # the same prepared pairs for several densities
        f = rng.normal(size=(wall.n_points, 3))
        assert np.array_equal(S(f), single_layer_apply(wall, f, capsule.points * 0.95, viscosity=VISCOSITY))
    A = single_layer_matrix(wall, capsule.points * 0.95, viscosity=VISCOSITY)
    assert np.allclose(S.matrix(), A, rtol=0, atol=1e-14 * np.abs(A).max())
    with pytest.raises(ParameterError, match="density"):
        S(np.zeros((3, 3)))


def test_targets_on_surface_rule_nodes_are_handled_exactly():
    # a target on (or within rounding of) a node of the surface rule — a triangle centroid — sees
    # that node left out of the point sum and out of the subtracted share alike: a finite, continuous
    # velocity, whatever the rounding of the target
    mesh = ck.icosphere(2)
    f = smooth_density(mesh.points)
    c = mesh.points[mesh.triangles].sum(axis=1) / 3.0  # rounds differently from the rule's centroid
    n = mesh.triangle_normals
    u = {d: single_layer_apply(mesh, f, c + d * n) for d in (0.0, 1e-15, -1e-13, 1e-9)}
    assert all(np.all(np.isfinite(v)) for v in u.values())
    scale = np.abs(u[0.0]).max()
    for d in (1e-15, -1e-13, 1e-9):
        assert np.abs(u[d] - u[0.0]).max() < 1e-7 * scale


# ------------------------------------------------------------------- the normal null vector
def test_normal_density_gives_no_velocity_on_and_inside_the_surface():
    # ∫_S G(x, y)·n(y) dS_y = 0 for x inside or on S (physics.md §3: the null vector of B)
    levels = [1, 2, 3, 4]
    inside_points = 0.6 * RADIUS * ck.icosphere(1).points
    h, on, inside = [], [], []
    for level in levels:
        mesh = ck.icosphere(level, radius=RADIUS)
        n = mesh.points / RADIUS  # exact normals at the nodes, interpolated linearly
        scale = 2 * RADIUS / (3 * VISCOSITY)  # velocity of a unit uniform density
        h.append(mesh_size(mesh))
        on.append(np.abs(single_layer_apply(mesh, n, viscosity=VISCOSITY)).max() / scale)
        inside.append(np.abs(single_layer_apply(mesh, n, inside_points, viscosity=VISCOSITY)).max() / scale)
    # O(h²) (measured rates 2.4 on the surface, 2.3 inside; 5.5e-5 and 1.9e-6 at level 4)
    assert np.polyfit(np.log(h), np.log(on), 1)[0] > 1.8
    assert np.polyfit(np.log(h), np.log(inside), 1)[0] > 1.8
    assert on[-1] < 1e-4 and inside[-1] < 3e-6


# ------------------------------------------------------------------------ reciprocity, frames
def test_single_layer_is_symmetric_in_the_l2_pairing():
    # ∫ g·(S f) dS = ∫ f·(S g) dS (reciprocal theorem); collocation + lumped areas: O(h²)
    asym, h = [], []
    for level in (1, 2, 3):
        mesh = ck.icosphere(level)
        x = mesh.points
        f = np.c_[1 + x[:, 0] * x[:, 1], np.cos(x[:, 2]), x[:, 0] ** 2]
        g = np.c_[np.sin(x[:, 1]), 1 + x[:, 2], x[:, 0] * x[:, 2]]
        w = mesh.vertex_areas[:, None]
        gSf = np.sum(w * g * single_layer_apply(mesh, f))
        fSg = np.sum(w * f * single_layer_apply(mesh, g))
        asym.append(abs(gSf - fSg) / abs(gSf))
        h.append(mesh_size(mesh))
    assert np.polyfit(np.log(h), np.log(asym), 1)[0] > 1.7  # measured 1.9 (1.4e-3 ... 1.0e-4)


def test_matrix_follows_rigid_motions_of_the_mesh():
    mesh = ck.icosphere(1)
    A = single_layer_matrix(mesh)
    moved = single_layer_matrix(mesh.translated([0.3, -1.0, 2.0]))
    assert np.allclose(moved, A, rtol=0, atol=1e-12 * np.abs(A).max())
    c, s = np.cos(0.7), np.sin(0.7)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    rotated = single_layer_matrix(mesh.with_points(mesh.points @ R.T)).reshape(
        mesh.n_points, 3, mesh.n_points, 3
    )
    expect = np.einsum("ia,manb,jb->minj", R, A.reshape(mesh.n_points, 3, mesh.n_points, 3), R)
    assert np.allclose(rotated, expect, rtol=0, atol=1e-12 * np.abs(A).max())


# -------------------------------------------------------------------- numba against numpy
@pytest.mark.parametrize("targets", ["self", "off-surface"])
def test_numba_matrix_matches_numpy(targets):
    mesh = ck.icosphere(2, radius=RADIUS)
    x = None
    if targets == "off-surface":  # every pair class: far, mid, polar (thin films), on-surface
        dirs = mesh.triangle_centroids / np.linalg.norm(mesh.triangle_centroids, axis=1, keepdims=True)
        x = np.vstack(
            [dirs[::7] * RADIUS * (1 + d) for d in (0.5, 0.05, 1e-4, -1e-6, -0.02)] + [mesh.points[:5]]
        )
    A = {b: single_layer_matrix(mesh, x, viscosity=VISCOSITY, backend=b) for b in ("numpy", "numba")}
    assert np.allclose(A["numba"], A["numpy"], rtol=0, atol=BACKEND_RTOL * np.abs(A["numpy"]).max())
    f = np.random.default_rng(2).normal(size=(mesh.n_points, 3))
    u = {b: single_layer_apply(mesh, f, x, viscosity=VISCOSITY, backend=b) for b in ("numpy", "numba")}
    assert np.allclose(u["numba"], u["numpy"], rtol=0, atol=BACKEND_RTOL * np.abs(u["numpy"]).max())
    ref = (A["numpy"] @ f.ravel()).reshape(-1, 3)
    assert np.allclose(u["numpy"], ref, rtol=0, atol=APPLY_RTOL * np.abs(ref).max())


def test_numba_pair_search_and_classification_match_numpy():
    from capsulekit.bem import _numba
    from capsulekit.bem._numpy import _numpy_ball_pairs, _numpy_classify
    from capsulekit.bem.operators import _geometry

    wall = ck.SquareChannel().boundary_mesh(element_size=0.3, half_length=2.0)  # graded sizes
    x = 0.97 * ck.icosphere(2).points
    h, _ = _geometry(wall)
    pairs = {}
    for name, search in (("numba", _numba.ball_pairs), ("numpy", _numpy_ball_pairs)):
        rows, balls = search(x, wall.triangle_centroids, 2.0 * h)
        order = np.lexsort((balls, rows))
        pairs[name] = rows[order], balls[order]
    assert all(np.array_equal(a, b) for a, b in zip(pairs["numba"], pairs["numpy"], strict=True))
    rows, elements = pairs["numpy"]
    node = np.full(len(x), -1)
    node[:3] = wall.triangles[elements[np.searchsorted(rows, [0, 1, 2])], 0]  # three targets on nodes
    x = x.copy()
    x[:3] = wall.points[node[:3]]
    args = (x, wall.points, wall.triangles, rows, elements, node, h, wall.triangle_centroids, 1.5, 0.75, 2)
    (k1, r1), (k2, r2) = _numba.classify(*args), _numpy_classify(*args)
    assert np.array_equal(k1, k2) and np.allclose(r1, r2, rtol=1e-12, atol=0)
    assert set(np.unique(k1)) >= {-1, 0, 3, 4, 5, 6}  # every kind: dropped, Duffy, polar, 3 Gauss levels


def test_bad_arguments_raise_parameter_errors():
    mesh = ck.icosphere(0)
    with pytest.raises(ParameterError, match="backend"):
        single_layer_matrix(mesh, backend="cuda")
    with pytest.raises(ParameterError, match="density"):
        single_layer_apply(mesh, np.zeros((3, 3)))
    with pytest.raises(ParameterError, match="viscosity"):
        single_layer_matrix(mesh, viscosity=0.0)
    with pytest.raises(ParameterError, match="subdivisions"):
        SingleLayerQuadrature(subdivisions=-1)
    with pytest.raises(ParameterError, match="near_points"):
        SingleLayerQuadrature(near_points=0)
