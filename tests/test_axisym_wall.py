"""The tube boundary B and the rigid-sphere limit (capsulekit.axisym.wall, rigid).

Test flow: a point force on the axis inside the tube; its wall density must cancel its velocity on B
(also between the collocation points), independently of the rank-one deflation.
"""

import numpy as np
import pytest
from scipy.linalg import lu_factor, lu_solve

from capsulekit.axisym.rigid import rigid_sphere_velocity
from capsulekit.axisym.wall import TubeWall, graded_wall
from capsulekit.verification.limits import haberman_sayre

HABERMAN_SAYRE_RTOL = 0.02  # the reflection formula is accurate to about 1 % at a/R = 0.5
RESOLUTION_RTOL = 1e-5  # v_o/V at 17 vs 33 nodes, and L_t = 4 vs 6


def point_force(x):
    """Velocity (u_z, u_r) of a unit axial point force at the origin, μ = 1 (Stokeslet/8π)."""
    z, r = x[:, 0], x[:, 1]
    rho = np.hypot(z, r)
    return np.stack([1 / rho + z**2 / rho**3, z * r / rho**3], axis=1) / (8 * np.pi)


def wall_residual(wall: TubeWall, nu=None):
    """Largest |u| of point force minus wall layer at quarter points of the wall elements with |z| < 1."""
    rhs = point_force(wall.collocation)
    if nu is None:
        phi = wall.density(rhs)
    else:
        phi = lu_solve(lu_factor(wall.matrix + wall.deflation(nu)), rhs.ravel()).reshape(-1, 2)
    ends = wall.elements[0]
    on_wall = (ends[:, 0, 1] == wall.radius) & (np.abs(ends.mean(axis=1)[:, 0]) < 1.0)
    probes = (0.75 * ends[on_wall, 0] + 0.25 * ends[on_wall, 1])
    u = point_force(probes) - wall.weights_at(probes).apply(phi)
    inside = np.array([[0.3, 0.5], [-0.6, 0.2], [1.0, 0.7]])
    return float(np.abs(u).max()), point_force(inside) - wall.weights_at(inside).apply(phi), phi


def test_graded_wall_is_symmetric_and_fine_near_the_capsule():
    z = graded_wall(6.0, 0.1, 2.0, 0.5, 1.3)
    assert z[0] == -6.0 and z[-1] == 6.0 and np.allclose(z, -z[::-1])
    h = np.diff(z)
    assert np.all(h[np.abs(z[:-1]) < 1.9] < 0.101) and h.max() <= 0.5 + 1e-9


def test_wall_density_cancels_the_point_force_between_collocation_points():
    sizes = (0.2, 0.1, 0.05)
    residuals = [wall_residual(TubeWall(element_size=h))[0] for h in sizes]
    rate = np.polyfit(np.log(sizes), np.log(residuals), 1)[0]
    assert rate > 1.5  # expected O(h²): constant elements, midpoint collocation
    assert residuals[-1] < 1e-3 * np.abs(point_force(np.array([[0.0, 1.0]]))).max()  # measured 5.7e-4


def test_deflation_does_not_change_the_velocity_inside():
    wall = TubeWall()
    _, u1, phi1 = wall_residual(wall)
    _, u2, _ = wall_residual(wall, nu=10.0 / (4 * np.pi * 6.0))
    assert np.abs(u1 - u2).max() < 1e-9
    assert abs(wall.flux(phi1)) < 1e-6


def test_rigid_sphere_on_the_axis_against_haberman_sayre():
    v = rigid_sphere_velocity(0.5, nodes=33)
    assert abs(v / haberman_sayre(0.5) - 1) < HABERMAN_SAYRE_RTOL
    assert abs(rigid_sphere_velocity(0.5, nodes=17) / v - 1) < RESOLUTION_RTOL
    assert abs(rigid_sphere_velocity(0.5, nodes=17, wall=TubeWall(half_length=4.0)) / v - 1) < RESOLUTION_RTOL


@pytest.mark.parametrize("size_ratio", [0.7, 0.9])
def test_rigid_sphere_slows_down_in_a_tight_tube(size_ratio):
    v = rigid_sphere_velocity(size_ratio, nodes=17)
    assert 1.0 < v < rigid_sphere_velocity(size_ratio - 0.2, nodes=17) < 2.0
