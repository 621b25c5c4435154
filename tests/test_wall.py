"""The channel-wall solve: no-slip of a force-free point-force pair, deflation independence,
disk cache (hit, stale key, corruption), and convergence with the truncation length L_t."""

import logging

import numpy as np
import pytest

import capsulekit as ck
from capsulekit.bem.kernels import stokeslet_sum
from capsulekit.bem.operators import single_layer_apply
from capsulekit.bem.wall import wall_solver

EIGHT_PI = 8.0 * np.pi
PAIR = np.array([[0.0, 0.2, -0.25], [0.1, -0.1, 0.25]])  # force-free pair inside the section
FORCE = np.array([[0.3, -0.2, 1.0], [-0.3, 0.2, -1.0]])


def pair_velocity(x):
    return stokeslet_sum(x, PAIR, FORCE) / EIGHT_PI


def disturbance(solver, x):
    """Velocity of the pair plus the wall's correction, at points x."""
    phi = solver.density(pair_velocity(solver.mesh.points))
    return pair_velocity(x) - single_layer_apply(solver.mesh, phi, x)


@pytest.fixture(scope="module")
def square_wall(tmp_path_factory):
    mesh = ck.SquareChannel().boundary_mesh(element_size=0.3, half_length=3.0)
    return wall_solver(mesh, cache_dir=tmp_path_factory.mktemp("cache"))


def test_no_slip_on_the_wall_between_the_nodes(square_wall):
    """At the nodes the total velocity vanishes by construction; at the triangle centroids of the
    wall near the pair it vanishes to the discretisation accuracy."""
    mesh = square_wall.mesh
    centres = mesh.triangle_centroids[(mesh.labels == 0) & (np.abs(mesh.triangle_centroids[:, 2]) < 1.0)]
    residual = np.abs(disturbance(square_wall, centres)).max()
    scale = np.abs(pair_velocity(centres)).max()
    # measured 6.1e-2, 5.1e-2, 4.0e-2 of the scale for element sizes 0.4, 0.3, 0.2 (P1 density)
    assert residual < 0.08 * scale
    # at the nodes only the deflation term ν n (wᵀφ) remains: the discrete incompatibility of the
    # right-hand side, a discretisation error (measured 8.2e-4 of the pair's velocity scale)
    assert np.abs(disturbance(square_wall, mesh.points)).max() < 2e-3 * scale


def test_deflation_weight_does_not_change_the_velocity(square_wall, tmp_path):
    other = wall_solver(square_wall.mesh, deflation=25.0, cache_dir=tmp_path)
    probes = np.array([[0.0, 0.0, 0.0], [0.5, -0.3, 0.6], [-0.6, 0.6, -1.2]])
    a, b = disturbance(square_wall, probes), disturbance(other, probes)
    assert np.allclose(a, b, rtol=1e-6, atol=1e-9 * np.abs(a).max())


def test_no_capsule_no_disturbance(square_wall):
    assert np.all(square_wall.density(np.zeros((square_wall.mesh.n_points, 3))) == 0.0)


def test_cache_hit_stale_and_corrupt_files_are_handled(tmp_path, caplog):
    mesh = ck.CircularChannel().boundary_mesh(element_size=0.5, half_length=2.0)
    first = wall_solver(mesh, cache_dir=tmp_path)
    (path,) = tmp_path.glob("wall-*.npz")
    second = wall_solver(mesh, cache_dir=tmp_path)
    assert np.array_equal(first.lu, second.lu)
    # corrupt the bytes of the factorisation: detected by the checksum, rebuilt, never used
    data = dict(np.load(path))
    data["lu"] = data["lu"] * (1 + 1e-3)
    np.savez(path, **data)
    with caplog.at_level(logging.WARNING, logger="capsulekit.bem.wall"):
        third = wall_solver(mesh, cache_dir=tmp_path)
    assert "corrupt" in caplog.text and np.array_equal(third.lu, first.lu)
    # a truncated file
    path.write_bytes(path.read_bytes()[:1000])
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="capsulekit.bem.wall"):
        fourth = wall_solver(mesh, cache_dir=tmp_path)
    assert "unreadable" in caplog.text and np.array_equal(fourth.lu, first.lu)
    # a file with another key under this name (stale): rebuilt
    data = dict(np.load(path))
    data["key"] = np.array("0" * 64)
    np.savez(path, **data)
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="capsulekit.bem.wall"):
        wall_solver(mesh, cache_dir=tmp_path)
    assert "another mesh" in caplog.text


def test_result_is_independent_of_the_truncation_length():
    """The disturbance decays exponentially along the duct: the velocity at probes near the pair
    stops changing once L_t is a few ℓ (full study: capsulekit validate wall-length)."""
    probes = np.array([[0.0, 0.0, 0.0], [0.4, 0.3, 0.5]])
    values = []
    for half_length in (1.5, 3.0, 4.5):
        mesh = ck.SquareChannel().boundary_mesh(element_size=0.35, half_length=half_length)
        values.append(disturbance(wall_solver(mesh, use_cache=False), probes))
    change_short = np.abs(values[1] - values[0]).max()
    change_long = np.abs(values[2] - values[1]).max()
    assert change_long < 0.2 * change_short


def test_pressure_drop_by_reciprocity_matches_the_wall_density_extrapolated(tmp_path):
    """ΔP from the reciprocal theorem (capsule load only) against the end-section pressures of the
    wall density, p = −φ·n_out (φ is the traction of the force −q the membrane exerts): those carry
    an error linear in L_t from the discrete flux leak of the wall solve, so they are extrapolated
    to L_t = 0 (measured with a point-force pair: intercept −0.1288 vs reciprocal −0.1293; for this
    capsule load, reciprocal −5.20 and intercepts −4.44, −4.96 for graded wall elements 0.35ℓ, 0.25ℓ
    over L_t = 3..8ℓ: the leak shrinks as the wall is refined; −4.69 with the uniform 0.25ℓ walls that
    are the default since 2026-12-14)."""
    from capsulekit.flow import pressure_drop
    from capsulekit.simulation import Simulation

    lengths, drops = (3.0, 4.0, 6.0, 8.0), []
    for half_length in lengths:
        sim = Simulation(law=ck.get_law("nh"), flow=ck.SquareChannel(), size_ratio=0.8, capillary_number=0.1,
                         nodes=162, wall_element_size=0.25, wall_half_length=half_length, cache_dir=tmp_path)
        flow = sim.capsule_flow()
        x = sim.initial_mesh().points * [0.95, 0.95, 1.1]
        x[:, 2] -= 0.15 * (1 - (x[:, 0] ** 2 + x[:, 1] ** 2) / 0.64)  # a parachute-like rear
        phi = flow.wall_density(flow.mesh(x), flow.load(x))
        B = flow.wall.mesh
        p = []
        for label in (1, 2):
            tri = B.labels == label
            area = np.zeros(B.n_points)
            np.add.at(area, B.triangles[tri].ravel(), np.repeat(B.triangle_areas[tri] / 3, 3))
            p.append(-(phi @ B.triangle_normals[tri][0] * area).sum() / area.sum() / flow.capillary_number)
        drops.append(p[0] - p[1])
        reciprocal = pressure_drop(flow, x)
    slope, intercept = np.polyfit(lengths, drops, 1)
    # 12 %: the leak is only roughly linear in L_t at this wall resolution (9.8 % measured with the
    # uniform walls, 4.6 % with the former graded ones, 0.3 % for the point-force pair); the sign and
    # size of ΔP are what this test pins down
    assert intercept == pytest.approx(reciprocal, rel=0.12)
    assert abs(slope * lengths[-1]) > 0.1 * abs(reciprocal)  # the leak is real: extrapolation needed


# --- the mirror-reduced wall (capsulekit.bem.mirror) ----------------------------------------------

def symmetric_pairs():
    """The force pair of PAIR/FORCE with its three mirror images: a load with both mirror symmetries."""
    from capsulekit.bem.mirror import MIRRORS

    return np.vstack([PAIR * m for m in MIRRORS]), np.vstack([FORCE * m for m in MIRRORS])


def test_the_channel_and_capsule_meshes_have_both_mirrors_and_a_shifted_one_has_not():
    from capsulekit.bem.mirror import mirror_symmetry

    wall = ck.SquareChannel().boundary_mesh(element_size=0.3, half_length=3.0)
    sym = mirror_symmetry(wall)
    assert sym is not None and sym.size < 0.3 * 3 * wall.n_points  # about a quarter of the unknowns
    assert mirror_symmetry(ck.icosphere(3)) is not None
    assert mirror_symmetry(ck.icosphere(3).with_points(ck.icosphere(3).points + [0.01, 0.0, 0.0])) is None
    field = np.random.default_rng(1).normal(size=(wall.n_points, 3))
    symmetric = sym.symmetrise(field)
    assert np.allclose(sym.symmetrise(symmetric), symmetric, atol=1e-15)  # a projection
    assert np.allclose(sym.expand(sym.restrict(symmetric[sym.representatives])), symmetric, atol=1e-15)
    assert sym.asymmetry(wall.points) == 0.0


def test_the_mirror_reduced_wall_gives_the_full_walls_density_for_a_symmetric_load(square_wall, tmp_path):
    """Four mirror-image force pairs: the reduced solve (a quarter of the unknowns) gives the full
    solve's density and disturbance to rounding, on the wall and inside the channel."""
    reduced = wall_solver(square_wall.mesh, cache_dir=tmp_path, mirror=True)
    assert reduced.lu.shape[0] < 0.3 * square_wall.lu.shape[0]
    points, forces = symmetric_pairs()

    def velocity(x):
        return stokeslet_sum(x, points, forces) / EIGHT_PI

    full = square_wall.density(velocity(square_wall.targets))
    mirrored = reduced.density(velocity(reduced.targets))
    assert np.abs(mirrored - full).max() <= 1e-10 * np.abs(full).max()
    inside = np.array([[0.3, -0.4, 0.5], [0.0, 0.6, -0.2], [-0.5, 0.1, 1.1]])
    assert np.allclose(single_layer_apply(reduced.mesh, mirrored, inside),
                       single_layer_apply(square_wall.mesh, full, inside), rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="not symmetric"):
        wall_solver(square_wall.mesh.with_points(square_wall.mesh.points + [0.01, 0, 0]), use_cache=False, mirror=True)


def test_a_run_on_the_mirror_reduced_wall_lands_on_the_full_walls_steady_state(tmp_path):
    """Same coarse case, both walls: the first velocity agrees to rounding; the steady states agree
    within the steady-state tolerance (the two runs take different steps: RKC's power iteration and the
    rounding-seeded asymmetric modes differ). An asymmetric start gets the full wall."""
    runs = {}
    for mirror in (False, True):
        sim = ck.Simulation(law=ck.get_law("nh"), flow=ck.SquareChannel(), size_ratio=0.9, capillary_number=0.05,
                            nodes=162, wall_element_size=0.4, wall_half_length=3.0, mirror_wall=mirror, cache_dir=tmp_path)
        flow = sim.capsule_flow()
        assert flow.mirrored == mirror
        runs[mirror] = (flow(sim.initial_mesh().points), sim.run().summary())
    (u_full, full), (u_mirror, mirrored) = runs[False], runs[True]
    assert np.abs(u_mirror - u_full).max() <= 1e-11 * np.abs(u_full).max()
    assert full["outcome"] == mirrored["outcome"] == "steady"
    for key in ("L", "vo_over_V", "delta_p"):
        assert mirrored[key] == pytest.approx(full[key], rel=1e-4), key
    assert mirrored["Lp"] == pytest.approx(full["Lp"], abs=1e-4)
    skewed = sim.initial_mesh().with_points(sim.initial_mesh().points + [0.01, 0.0, 0.0])
    assert not sim.capsule_flow(start=skewed).mirrored
