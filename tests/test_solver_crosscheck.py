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
