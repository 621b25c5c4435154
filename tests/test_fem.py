"""Membrane finite elements (capsulekit.fem): property, analytic and convergence tests.

Every law test runs over the whole registry (``capsulekit.available_laws()``), so a plugin law is
checked as soon as it is registered.
"""

from __future__ import annotations

import numpy as np
import pytest

import capsulekit as ck
from capsulekit.fem.kinematics import (
    cauchy_green,
    deformation_gradient,
    principal_directions,
    principal_stretches,
    reference_configuration,
)
from capsulekit.fem.membrane import (
    lumped_areas,
    membrane_energy,
    membrane_load,
    membrane_state,
    nodal_forces,
    stiffness_matrix,
)

LAWS = ck.available_laws()

FD_STEP = 1e-6  # central-difference step on node coordinates (sphere of radius 1)
FD_RTOL = 1e-6  # forces vs −∇E by central differences; measured ~1e-9
ROUNDOFF = 1e-12  # relative round-off tolerance (sums over ~1e3 terms of O(1))
STIFFNESS_RTOL = 1e-6  # K·v vs finite differences of the forces; measured ~1e-9
INFLATION = 0.1  # α: current radius a0 (1 + α)


@pytest.fixture(scope="module")
def sphere2() -> ck.SurfaceMesh:
    return ck.icosphere(2)


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.standard_normal((3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def large_deformation(mesh: ck.SurfaceMesh, seed: int = 0) -> np.ndarray:
    """Random affine map R1 diag(s) R2, s in [0.6, 1.6], plus nodal noise; no inverted element."""
    rng = np.random.default_rng(seed)
    A = random_rotation(rng) @ np.diag(rng.uniform(0.6, 1.6, 3)) @ random_rotation(rng)
    x = mesh.points @ A.T + 0.05 * mesh.edge_lengths.mean() * rng.standard_normal(mesh.points.shape)
    mapped_normals = mesh.triangle_normals @ np.linalg.inv(A)  # rows of A⁻ᵀ N: affine image of N
    assert np.all(np.einsum("ij,ij->i", mesh.with_points(x).triangle_normals, mapped_normals) > 0)
    return x


def planar_patch(n: int = 4, seed: int = 1) -> ck.SurfaceMesh:
    """Jittered n × n grid of the unit square in the plane z = 0, two triangles per cell."""
    rng = np.random.default_rng(seed)
    u, v = np.meshgrid(np.linspace(0, 1, n + 1), np.linspace(0, 1, n + 1), indexing="ij")
    p = np.stack([u.ravel(), v.ravel(), np.zeros(u.size)], axis=1)
    p[:, :2] += 0.15 / n * rng.uniform(-1, 1, (len(p), 2))
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    return ck.SurfaceMesh(p, np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)]))


# ------------------------------------------------------------------------- exact derivatives
@pytest.mark.parametrize("name", LAWS)
def test_forces_are_minus_energy_gradient(name, sphere2):
    law, ref = ck.get_law(name), reference_configuration(sphere2)
    x = large_deformation(sphere2)
    forces = nodal_forces(law, ref, x)
    grad = np.empty_like(x)
    for i in range(len(x)):
        for a in range(3):
            xp, xm = x.copy(), x.copy()
            xp[i, a] += FD_STEP
            xm[i, a] -= FD_STEP
            grad[i, a] = (membrane_energy(law, ref, xp) - membrane_energy(law, ref, xm)) / (2 * FD_STEP)
    assert np.abs(forces + grad).max() < FD_RTOL * np.abs(forces).max()


@pytest.mark.parametrize("name", LAWS)
def test_stiffness_matches_force_differences(name, sphere2):
    law, ref = ck.get_law(name), reference_configuration(sphere2)
    x = large_deformation(sphere2, seed=3)
    K = stiffness_matrix(law, ref, x)
    assert K.shape == (3 * len(x),) * 2
    assert abs(K - K.T).max() < ROUNDOFF * abs(K).max()
    v = np.random.default_rng(4).standard_normal(x.shape)
    fd = -(nodal_forces(law, ref, x + FD_STEP * v) - nodal_forces(law, ref, x - FD_STEP * v)) / (2 * FD_STEP)
    assert np.abs(K @ v.ravel() - fd.ravel()).max() < STIFFNESS_RTOL * np.abs(fd).max()
    translation = np.tile([0.3, -1.0, 0.5], len(x))
    assert np.abs(K @ translation).max() < ROUNDOFF * abs(K).max() * len(x)


# ------------------------------------------------------------------------- invariance
@pytest.mark.parametrize("name", LAWS)
def test_zero_net_force_and_torque(name, sphere2):
    law, ref = ck.get_law(name), reference_configuration(sphere2)
    x = large_deformation(sphere2, seed=2) + np.array([3.0, -2.0, 5.0])  # torque about a far origin
    f = nodal_forces(law, ref, x)
    scale = np.abs(f).max() * np.abs(x).max() * len(x)
    assert np.abs(f.sum(axis=0)).max() < ROUNDOFF * scale
    assert np.abs(np.cross(x, f).sum(axis=0)).max() < ROUNDOFF * scale


@pytest.mark.parametrize("name", LAWS)
def test_rigid_motion_is_stress_free(name, sphere2):
    law, ref = ck.get_law(name), reference_configuration(sphere2)
    state = membrane_state(law, ref, sphere2.points)
    assert np.abs(state.tensions).max() < ROUNDOFF
    assert np.abs(state.stretches - 1).max() < ROUNDOFF
    R = random_rotation(np.random.default_rng(5))
    x = sphere2.points @ R.T + np.array([1.0, 2.0, -3.0])
    assert abs(membrane_energy(law, ref, x)) < ROUNDOFF * sphere2.area
    assert np.abs(nodal_forces(law, ref, x)).max() < ROUNDOFF
    assert np.abs(membrane_state(law, ref, x).tensions).max() < ROUNDOFF


def test_stretches_invariant_under_rotation(sphere2):
    ref = reference_configuration(sphere2)
    x = large_deformation(sphere2, seed=6)
    R = random_rotation(np.random.default_rng(7))
    s, r = (membrane_state(ck.NeoHookean(), ref, y) for y in (x, x @ R.T + 1.0))
    assert np.allclose(r.stretches, s.stretches, rtol=0, atol=ROUNDOFF)
    # directions rotate with the body (up to sign, where they are defined: λ1 > λ2)
    distinct = s.stretches[:, 0] - s.stretches[:, 1] > 1e-6
    dots = np.einsum("mkj,mkj->mk", r.directions, s.directions @ R.T)[distinct]
    assert np.allclose(np.abs(dots), 1.0, atol=1e-9)


def test_principal_directions_are_eigenvectors(sphere2):
    ref = reference_configuration(sphere2)
    x = large_deformation(sphere2, seed=8)
    F = deformation_gradient(x, ref.triangles, ref.inverse_edge_matrices)
    C = cauchy_green(F)
    l1, l2 = principal_stretches(C)
    assert np.all(l1 >= l2)
    assert np.allclose(
        np.sort(np.linalg.eigvalsh(C), axis=1)[:, ::-1], np.stack([l1, l2], 1) ** 2, rtol=1e-12, atol=0
    )
    d = principal_directions(F, C)
    normals = sphere2.with_points(x).triangle_normals
    assert np.allclose(np.linalg.norm(d, axis=2), 1.0)
    assert np.abs(np.einsum("mj,mj->m", d[:, 0], d[:, 1])).max() < 1e-9
    assert np.abs(np.einsum("mkj,mj->mk", d, normals)).max() < 1e-9
    # left stretch: F Fᵀ d_α = λ_α² d_α
    b = np.einsum("mab,mcb->mac", F, F)
    for k, lam in enumerate((l1, l2)):
        assert np.allclose(np.einsum("mab,mb->ma", b, d[:, k]), lam[:, None] ** 2 * d[:, k], atol=1e-9)


# ------------------------------------------------------------------------- analytic states
@pytest.mark.parametrize("stretch", [(1.4, 0.8), (0.7, 1.3), (1.2, 1.2)])
@pytest.mark.parametrize("name", LAWS)
def test_biaxial_patch_matches_law_tensions(name, stretch):
    mesh = planar_patch()
    law, ref = ck.get_law(name), reference_configuration(mesh)
    R = random_rotation(np.random.default_rng(9))
    x = (mesh.points * np.array([*stretch, 1.0])) @ R.T  # x = R diag(λx, λy, 1) X
    s = membrane_state(law, ref, x)
    l1, l2 = max(stretch), min(stretch)
    assert np.allclose(s.stretches, [l1, l2], rtol=0, atol=ROUNDOFF)
    t1, t2 = law.tensions(l1, l2)
    assert np.allclose(s.tensions, [t1, t2], rtol=ROUNDOFF, atol=ROUNDOFF)
    assert np.allclose(s.isotropic_tension, 0.5 * (t1 + t2), rtol=ROUNDOFF, atol=ROUNDOFF)
    assert np.allclose(s.energy_density, law.energy(l1**2 + l2**2 - 2, (l1 * l2) ** 2 - 1))
    if l1 > l2:  # direction of λ1: the rotated x (or y) axis
        axis = R[:, int(np.argmax(stretch))]
        assert np.allclose(np.abs(s.directions[:, 0] @ axis), 1.0, atol=1e-9)
    # uniform tension: interior nodes are in equilibrium
    f = nodal_forces(law, ref, x)
    interior = np.all((mesh.points[:, :2] > 0.2) & (mesh.points[:, :2] < 0.8), axis=1)
    assert interior.any()
    assert np.abs(f[interior]).max() < ROUNDOFF * max(np.abs(f).max(), 1.0)


@pytest.mark.parametrize("name", LAWS)
def test_simple_shear_stretches(name):
    mesh = planar_patch()
    law, ref = ck.get_law(name), reference_configuration(mesh)
    gamma = 0.6
    x = mesh.points.copy()
    x[:, 0] += gamma * mesh.points[:, 1]
    root = np.sqrt(1 + gamma**2 / 4)
    l1, l2 = root + gamma / 2, root - gamma / 2  # λ1 λ2 = 1
    s = membrane_state(law, ref, x)
    assert np.allclose(s.stretches, [l1, l2], rtol=0, atol=ROUNDOFF)
    assert np.allclose(s.tensions, law.tensions(l1, l2), rtol=ROUNDOFF, atol=ROUNDOFF)


def _closed_form_isotropic_tension(law: ck.MembraneLaw, lam: float) -> float:
    """Paper eqs. 11–12 at λ1 = λ2 = λ; any other law: its own ``tensions``."""
    Gs = law.shear_modulus
    if isinstance(law, ck.NeoHookean):
        return Gs / lam**2 * (lam**2 - 1 / lam**4)
    if isinstance(law, ck.Skalak):
        C = law.area_ratio
        return Gs / lam**2 * (lam**2 * (lam**2 - 1) + C * lam**4 * (lam**4 - 1))
    return float(law.tensions(lam, lam)[0])


@pytest.mark.parametrize("name", LAWS)
def test_uniform_inflation_stretches_and_tension(name):
    law = ck.get_law(name)
    a0, lam = 1.0, 1.0 + INFLATION
    mesh = ck.icosphere(3, radius=a0)
    s = membrane_state(law, reference_configuration(mesh), lam * mesh.points)
    # the inscribed icosphere scales uniformly: the P1 stretch is exactly 1 + α
    assert np.allclose(s.stretches, lam, rtol=0, atol=ROUNDOFF)
    tau = _closed_form_isotropic_tension(law, lam)
    assert tau > 0
    assert np.allclose(s.tensions, tau, rtol=ROUNDOFF, atol=0)
    assert np.allclose(s.isotropic_tension, tau, rtol=ROUNDOFF, atol=0)
    assert not s.compressed.any()


@pytest.mark.parametrize("name", LAWS)
def test_buckling_indicator(name):
    law, mesh = ck.get_law(name), ck.icosphere(2)
    ref = reference_configuration(mesh)
    shrunk = membrane_state(law, ref, 0.9 * mesh.points)
    assert shrunk.compressed.all() and np.all(shrunk.min_tension < 0)
    # prestress hook (physics.md §7): reference radius a/(1 + α), capsule at radius a
    prestressed = reference_configuration(mesh.scaled(1 / (1 + INFLATION)))
    assert not membrane_state(law, prestressed, mesh.points).compressed.any()
    # uniaxial compression of a patch: τ2 < 0 while λ1 = 1
    patch = planar_patch()
    s = membrane_state(law, reference_configuration(patch), patch.points * [1.0, 0.8, 1.0])
    assert s.compressed.all()
    assert np.allclose(s.min_tension, min(law.tensions(1.0, 0.8)))


@pytest.mark.parametrize("name", LAWS)
def test_laplace_law_convergence(name):
    """Normal load q·n = 2τ/r on an inflated sphere; tangential load → 0.

    Measured (every law alike: the tension is uniform, so the relative error is geometric), levels 2..5
    (h = mean edge 0.30, 0.15, 0.076, 0.038):
      mean |e|  1.8e-2, 4.8e-3, 1.3e-3, 3.6e-4   rate 1.88   (expected 2)
      RMS  e    3.8e-2, 2.0e-2, 1.0e-2, 5.0e-3   rate 0.97
      max  e    0.135, 0.143, 0.145, 0.146        no convergence
      max |q_t| 1.7e-2, 8.3e-3, 4.2e-3, 2.1e-3   rate 1.00  (over 2τ/r)
    The max error sits at the 12 valence-5 vertices: there the triangles keep their 72°–54°–54°
    shape under refinement, and the lumped (barycentric) area A_i differs from the circumcentric
    dual area by a fixed ratio (with the dual area q·n is exact on an inscribed polyhedron). Those
    12 nodes make the RMS first order. The area-weighted mean Σ q·n A_i / Σ A_i is exact.
    """
    law = ck.get_law(name)
    a0, lam = 1.0, 1.0 + INFLATION
    r = a0 * lam
    exact = 2 * _closed_form_isotropic_tension(law, lam) / r
    levels = [2, 3, 4, 5]
    h, mean_err, rms_err, max_err, tangential = [], [], [], [], []
    for level in levels:
        mesh = ck.icosphere(level, radius=a0)
        x = lam * mesh.points
        q = membrane_load(law, reference_configuration(mesh), x)
        n = x / np.linalg.norm(x, axis=1, keepdims=True)
        qn = np.einsum("ij,ij->i", q, n)
        e = np.abs(qn - exact) / exact
        A = lumped_areas(x, mesh.triangles)
        assert abs(np.dot(qn, A) / A.sum() - exact) < ROUNDOFF * exact
        h.append(mesh.edge_lengths.mean())
        mean_err.append(e.mean())
        rms_err.append(np.sqrt(np.mean(e**2)))
        max_err.append(e.max())
        tangential.append(np.linalg.norm(q - qn[:, None] * n, axis=1).max() / exact)

    def rate(err: list[float]) -> float:
        return float(np.polyfit(np.log(h), np.log(err), 1)[0])

    assert rate(mean_err) > 1.7  # expected 2; measured 1.88
    assert 0.8 < rate(rms_err) < 1.2  # first order, from the valence-5 vertices; measured 0.97
    assert rate(tangential) > 0.8  # measured 1.00
    assert max(max_err) < 0.16  # bounded but not convergent (valence-5 vertices); measured 0.146
    assert mean_err[-1] < 1e-3 and tangential[-1] < 5e-3


# ------------------------------------------------------------------------- bookkeeping
def test_lumped_areas_match_mesh(sphere2):
    x = large_deformation(sphere2, seed=10)
    assert np.allclose(lumped_areas(x, sphere2.triangles), sphere2.with_points(x).vertex_areas, rtol=ROUNDOFF)


def test_load_times_area_is_minus_force(sphere2):
    law, ref = ck.Skalak(area_ratio=2.0), reference_configuration(sphere2)
    x = large_deformation(sphere2, seed=11)
    q = membrane_load(law, ref, x)
    assert np.allclose(
        q * sphere2.with_points(x).vertex_areas[:, None],
        -nodal_forces(law, ref, x),
        rtol=ROUNDOFF,
        atol=ROUNDOFF,
    )


def test_state_energy_matches_membrane_energy(sphere2):
    law, ref = ck.NeoHookean(), reference_configuration(sphere2)
    x = large_deformation(sphere2, seed=12)
    assert np.isclose(membrane_state(law, ref, x).energy, membrane_energy(law, ref, x), rtol=ROUNDOFF)


def test_reference_areas(sphere2):
    ref = reference_configuration(sphere2)
    assert np.allclose(ref.areas, sphere2.triangle_areas)
    assert np.allclose(ref.shape_gradients.sum(axis=1), 0.0)


@pytest.mark.parametrize(
    "bad",
    [np.zeros((161, 3)), np.zeros((162, 2)), np.zeros(486), np.full((162, 3), np.nan)],
    ids=["count", "components", "flat", "nan"],
)
@pytest.mark.parametrize(
    "func", [nodal_forces, membrane_load, membrane_energy, membrane_state, stiffness_matrix]
)
def test_bad_points_raise(func, bad, sphere2):
    with pytest.raises(ck.MeshError, match="points"):
        func(ck.NeoHookean(), reference_configuration(sphere2), bad)


def test_degenerate_reference_raises():
    p = np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0]])
    with pytest.raises(ck.MeshError, match="degenerate"):
        reference_configuration(ck.SurfaceMesh(p, [[0, 1, 2], [0, 1, 3]]))
