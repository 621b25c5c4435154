"""The 3D wall solve against the axisymmetric tube (independent discretisations of the same problem).

A force-free axial load P2(cos θ) e_z on a sphere of radius a on the tube axis: the velocity the wall
induces on the sphere, by the 3D P1 wall (capsulekit.bem.wall) and by the axisymmetric tube
(capsulekit.axisym.wall, converged to 1e-5 under refinement). This is the check that found the graded
far field of the former default wall mesh (MESH_DEFAULTS).
"""

import numpy as np
import pytest

import capsulekit as ck
from capsulekit.axisym import AxisymmetricFlow, Meridian, MeridianBasis, TubeWall, sphere_nodes, uniform_theta
from capsulekit.bem.operators import single_layer_apply
from capsulekit.bem.wall import wall_solver


def p2_load(theta):
    return 0.5 * (3 * np.cos(theta) ** 2 - 1)


def wall_part_axisymmetric(a: float, n: int = 33) -> np.ndarray:
    """(u_z at the front pole, at the equator) induced by the tube."""
    b = MeridianBasis(uniform_theta(n))
    ref = Meridian(b, sphere_nodes(b.theta, a))
    q = np.stack([p2_load(b.theta), np.zeros(n)], axis=1)
    bounded, free = (AxisymmetricFlow(law=ck.get_law("nh"), reference=ref, capillary_number=1.0, wall=w)
                     for w in (TubeWall(), None))
    u = bounded.disturbance(ref.nodes, q) - free.disturbance(ref.nodes, q)
    return np.array([u[0, 0], u[n // 2, 0]])


def wall_part_3d(a: float, boundary: ck.SurfaceMesh, level: int = 3) -> np.ndarray:
    mesh = ck.icosphere(level, radius=a)
    p = mesh.points
    q = np.zeros_like(p)
    q[:, 2] = p2_load(np.arccos(np.clip(p[:, 2] / a, -1, 1)))
    wall = wall_solver(boundary, cache_dir=None)
    u = single_layer_apply(boundary, wall.density(single_layer_apply(mesh, q, boundary.points)), p)[:, 2]
    return np.array([u[np.argmax(p[:, 2])], u[np.argmin(np.abs(p[:, 2]))]])


@pytest.mark.parametrize("a", [0.5, 0.9])
def test_uniform_3d_wall_induces_the_axisymmetric_tube_velocity(a):
    reference = wall_part_axisymmetric(a)
    uniform = wall_part_3d(a, ck.CircularChannel().boundary_mesh(element_size=0.2, half_length=3.0,
                                                                 refined_half_length=3.0))
    graded = wall_part_3d(a, ck.CircularChannel().boundary_mesh(element_size=0.2, half_length=3.0,
                                                                refined_half_length=1.0, max_element_size=1.0))
    scale = np.abs(reference).max()
    # element 0.2 ℓ, 642 capsule nodes: uniform 5.9 % and 4.8 % of the largest value at a = 0.5, 0.9
    # (0.1 ℓ over L_t = 3 ℓ with 2562 nodes: 1.7 %, 1.2 %); graded (1.2 per element up to ℓ) 17 %, 13 %
    assert np.abs(uniform - reference).max() < 0.08 * scale
    assert np.abs(graded - reference).max() > 2 * np.abs(uniform - reference).max()


def test_order_and_richardson_recover_a_power_law():
    from capsulekit.verification.crosscheck import observed_order, richardson

    h = (0.12, 0.1, 0.08)
    v = tuple(1.5 - 3.0 * x**2.5 for x in h)
    assert observed_order(h, v) == pytest.approx(2.5, rel=1e-8)
    assert richardson(h[1:], v[1:], 2.5) == pytest.approx(1.5, rel=1e-12)


def test_an_axisymmetric_shape_on_the_icosphere_keeps_its_volume_and_load():
    from capsulekit.axisym.surface import on_icosphere

    b = MeridianBasis(uniform_theta(33))
    m = Meridian(b, sphere_nodes(b.theta, 1.0) * [1.3, 0.8])  # a prolate spheroid, a 1.3, b 0.8
    load = np.stack([np.cos(b.theta), np.sin(b.theta)], axis=1)  # radial unit load of the sphere
    mesh, q = on_icosphere(m, 4, load)
    p = mesh.points
    assert np.allclose((p[:, 0] ** 2 + p[:, 1] ** 2) / 0.8**2 + p[:, 2] ** 2 / 1.3**2, 1.0, atol=1e-3)
    sphere = ck.icosphere(4)
    # the spheroid is the icosphere's affine image: the volumes match but for the spline's O(h⁴) error
    assert mesh.volume == pytest.approx(sphere.volume * 1.3 * 0.8**2, rel=1e-5)
    sphere = sphere.points
    assert np.allclose(q, sphere, atol=1e-3)  # the load follows the material point, not the shape


def test_the_3d_operator_converges_to_the_axisymmetric_one_at_a_fixed_shape_in_the_film(tmp_path, monkeypatch):
    """NH a/ℓ = 1.0, Ca = 0.02 (steady, 33 meridian nodes) on 642 nodes: the 3D wall's error in v_o/V
    falls as h² (0.2ℓ → 0.15ℓ: −2.35 % → −1.29 %, ratio 0.55 against 0.5625), and the Richardson value
    is within 7e-4 of the axisymmetric operator (0.12ℓ/0.15ℓ: 2e-5; docs/validation.md, fixed-shape)."""
    from capsulekit.verification.crosscheck import fixed_shape_velocities, richardson
    from capsulekit.verification.runs import Case, RunStore

    monkeypatch.setenv("CAPSULEKIT_CACHE", str(tmp_path))
    o = RunStore(None).get(Case("nh", 1.0, 0.02, "circular", 33, solver="axisymmetric"))
    m = Meridian(MeridianBasis(uniform_theta(33)), o.points)
    (coarse, reference), (fine, _) = (fixed_shape_velocities("nh", 1.0, 0.02, m, level=3, wall_element_size=h)
                                      for h in (0.2, 0.15))
    assert reference == pytest.approx(o.summary["vo_over_V"], rel=2e-3)  # the steady state translates
    ratio = (fine - reference) / (coarse - reference)
    assert 0.45 < ratio < 0.65
    assert richardson((0.2, 0.15), (coarse, fine), 2.0) == pytest.approx(reference, rel=2e-3)


def test_no_order_is_claimed_for_increments_that_no_power_law_fits():
    from capsulekit.verification.crosscheck import observed_order

    assert np.isnan(observed_order((0.12, 0.1, 0.08), (1.0768, 1.08108, 1.08617)))  # measured, a/ℓ 1.1


def test_azimuthal_asymmetry_finds_folds_and_wrinkles_and_not_an_axisymmetric_shape():
    from capsulekit.verification.crosscheck import azimuthal_asymmetry

    p = ck.icosphere(4).points * [0.85, 0.85, 1.4]
    assert max(azimuthal_asymmetry(p)[1:]) < 1e-3  # measured 7e-5, 8e-4
    phi, z = np.arctan2(p[:, 1], p[:, 0]), p[:, 2]
    envelope = np.cos(0.5 * np.pi * z / 1.4) ** 2
    folded = p.copy()
    folded[:, :2] *= (1 + 0.05 * np.cos(6 * phi) * envelope)[:, None]
    mode, amplitude, roughness = azimuthal_asymmetry(folded)
    assert mode == 6 and 0.03 < amplitude < 0.045 and roughness < 3e-3  # 0.05 × r ≈ 0.0425 at the equator
    wrinkled = p.copy()
    wrinkled[:, :2] *= (1 + 0.02 * np.cos(23 * phi) * envelope)[:, None]
    assert azimuthal_asymmetry(wrinkled)[2] > 0.008  # beyond the fitted modes: roughness (measured 0.0124)
