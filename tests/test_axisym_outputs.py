"""The axisymmetric solver behind Simulation, and its outputs (the revolved surface in VTK, rerun, figures).

References: the revolved sphere against 4πa² and 4πa³/3 (O(h²) for the polygonal surface), the mid-plane
section of the revolved surface against the meridian, and the same run through `run_axisymmetric`.
"""

import numpy as np
import pytest
import pyvista as pv

import capsulekit as ck
from capsulekit.axisym import AxisymmetricSolver, run_axisymmetric
from capsulekit.axisym.meridian import Meridian, MeridianBasis, sphere_nodes, uniform_theta
from capsulekit.axisym.surface import revolve, revolved_values
from capsulekit.observables import mid_plane_profile
from capsulekit.output import VTKSeries


def test_revolved_sphere_is_closed_outward_and_converges():
    errors = []
    for n, m in ((17, 24), (33, 48), (65, 96)):
        b = MeridianBasis(uniform_theta(n))
        s = revolve(Meridian(b, sphere_nodes(b.theta, 0.8)), m)
        assert s.n_points == 2 + (n - 2) * m and len(s.triangles) == 2 * m * (n - 2)
        errors.append((abs(s.volume / (4 * np.pi * 0.8**3 / 3) - 1), abs(s.area / (4 * np.pi * 0.64) - 1)))
    errors = np.array(errors)
    assert np.all(errors[:-1] / errors[1:] > 3.5)  # O(h²): the inscribed polyhedron
    profile = mid_plane_profile(s)  # the x = 0 section passes between vertices: a closed polygon
    assert np.abs(np.hypot(profile[:, 0], profile[:, 1]) - 0.8).max() < 2e-3


def test_revolved_values_follow_the_vertices():
    v = np.arange(5.0)
    out = revolved_values(v, 4)
    assert out.tolist() == [0, 1, 1, 1, 1, 2, 2, 2, 2, 3, 3, 3, 3, 4]


def test_simulation_runs_the_axisymmetric_solver():
    law = ck.get_law("nh")
    criteria = ck.StopCriteria(max_time=0.4)
    sim = ck.Simulation(law, ck.CircularChannel(), 0.9, 0.05, nodes=17, solver=AxisymmetricSolver(), criteria=criteria)
    assert sim.axisymmetric and sim.description()["method"] == "axisymmetric"
    s = sim.run().summary()
    direct = run_axisymmetric(law, 0.9, 0.05, nodes=17, criteria=criteria).summary()
    assert s["method"] == "axisymmetric" and s["nodes"] == 17
    for key in ("L", "Lp", "vo_over_V", "delta_p", "time"):
        assert s[key] == pytest.approx(direct[key], rel=1e-12), key
    assert ck.Simulation(law, ck.CircularChannel(), 0.9, 0.05, solver=AxisymmetricSolver()).nodes == 33


def test_axisymmetric_solver_rejects_what_it_cannot_do():
    law = ck.get_law("nh")
    with pytest.raises(ck.ParameterError, match="CircularChannel"):
        ck.Simulation(law, ck.SquareChannel(), 0.9, 0.05, solver=AxisymmetricSolver())
    with pytest.raises(ck.ParameterError, match="9 nodes"):
        ck.Simulation(law, ck.CircularChannel(), 0.9, 0.05, nodes=5, solver=AxisymmetricSolver())
    with pytest.raises(ck.ParameterError, match="TubeWall"):
        ck.Simulation(law, ck.CircularChannel(), 0.9, 0.05, wall_element_size=0.2, solver=AxisymmetricSolver())
    with pytest.raises(ck.ParameterError, match="meridian"):
        ck.Simulation(law, ck.CircularChannel(), 0.9, 0.05, solver=AxisymmetricSolver()).reference_mesh()


def test_axisymmetric_vtk_series_carries_the_revolved_fields(tmp_path):
    law = ck.get_law("sk", C=1.0)
    sim = ck.Simulation(law, ck.CircularChannel(), 0.8, 0.1, nodes=17, solver=AxisymmetricSolver(),
                        criteria=ck.StopCriteria(max_time=0.3))
    result = sim.run(outputs=[VTKSeries(tmp_path / "vtk")], save_interval=0.1)
    reader = pv.get_reader(str(tmp_path / "vtk" / "capsule.pvd"))
    assert len(reader.time_values) >= 3 and reader.time_values[0] == 0.0
    reader.set_active_time_value(reader.time_values[-1])
    last = reader.read()[0]
    for name in ("lambda1", "lambda2", "tension1", "tension2", "isotropic_tension", "compressed"):
        assert name in last.cell_data, name
    assert np.all(last.cell_data["lambda1"] >= last.cell_data["lambda2"])
    assert last.point_data["load"].shape == (last.n_points, 3)
    assert np.allclose(last.points, result.mesh.points)
    snap = result.snapshot()
    assert snap.observables["L"] == pytest.approx(result.summary()["L"], rel=1e-12)
    # the revolved front pole carries the meridian's axial load; the surface encloses the meridian's volume
    assert last.point_data["load"][0, 2] == pytest.approx(snap.load[0, 2])
    assert result.mesh.volume == pytest.approx(result.meridian.volume, rel=0.02)
    channel = pv.read(tmp_path / "vtk" / "channel.vtp")
    radius = np.hypot(channel.points[:, 0], channel.points[:, 1])  # the tube r = ℓ and its end disks
    assert radius.max() == pytest.approx(1.0) and np.ptp(channel.points[:, 2]) == pytest.approx(12.0)
