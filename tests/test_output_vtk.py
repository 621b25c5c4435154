"""VTK time series: step files, the .pvd collection, the channel file, run.json, atomic writes."""

import json
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import pyvista as pv

import capsulekit as ck
from capsulekit.fem import reference_configuration
from capsulekit.flow import CapsuleFlow
from capsulekit.output import VTKSeries, take_snapshot

DESCRIPTION = {"law": "NeoHookean", "law_parameters": {"shear_modulus": 1.0}, "capillary_number": 0.1,
               "nodes": 162, "size_ratio": np.float64(1.0)}


@pytest.fixture(scope="module")
def sphere():
    return ck.icosphere(2)


@pytest.fixture(scope="module")
def flow(sphere):
    return CapsuleFlow(law=ck.NeoHookean(), reference=reference_configuration(sphere),
                       triangles=sphere.triangles, undisturbed=ck.SimpleShear(), capillary_number=0.1,
                       comoving=False)


def _snapshot(flow, sphere, time, scale):
    return take_snapshot(flow, time, sphere.scaled(scale), size_ratio=1.0, initial_volume=sphere.volume)


@pytest.fixture(scope="module")
def inflated(flow, sphere):
    return _snapshot(flow, sphere, 0.0, 1.05)


@pytest.fixture(scope="module")
def shrunk(flow, sphere):
    return _snapshot(flow, sphere, 0.5, 0.95)


def _pvd_entries(path):
    root = ET.parse(path).getroot()
    assert root.tag == "VTKFile" and root.get("type") == "Collection"
    return [(float(d.get("timestep")), d.get("file"), d.get("part")) for d in root.iter("DataSet")]


def test_steps_carry_the_snapshot_fields(tmp_path, inflated, shrunk, sphere):
    series = VTKSeries(tmp_path / "out")
    series.start(DESCRIPTION, None)
    series.write(inflated)
    series.write(shrunk)
    series.close()
    out = tmp_path / "out"
    assert series.files == [out / "capsule_00000.vtp", out / "capsule_00001.vtp"]
    assert series.pvd_path == out / "capsule.pvd" and series.channel_path is None
    assert not (out / "channel.vtp").exists()
    assert not list(out.glob(".*"))  # no temporary files left

    first = pv.read(series.files[0])
    assert first.n_points == sphere.n_points and first.n_cells == sphere.n_triangles
    assert first.is_all_triangles
    assert np.allclose(first.points, inflated.mesh.points)
    assert np.array_equal(first.regular_faces, sphere.triangles)
    for key, values in inflated.cell_data().items():
        assert first.cell_data[key].shape == values.shape
        assert np.array_equal(first.cell_data[key], values), key
    assert np.allclose(first.cell_data["lambda1"], 1.05, atol=1e-12)
    assert not first.cell_data["compressed"].any()
    load = first.point_data["load"]
    assert load.shape == (sphere.n_points, 3) and np.array_equal(load, inflated.load)
    assert first.field_data["time"][0] == 0.0 and first.field_data["TimeValue"][0] == 0.0
    for key, value in inflated.observables.items():
        assert first.field_data[key].shape == (1,) and first.field_data[key][0] == value, key

    second = pv.read(series.files[1])
    assert second.cell_data["compressed"].dtype == np.uint8
    assert np.all(second.cell_data["compressed"] == 1)
    assert np.allclose(second.cell_data["lambda2"], 0.95, atol=1e-12)
    assert second.field_data["time"][0] == 0.5


def test_pvd_lists_the_steps_and_reads_back_as_a_time_series(tmp_path, inflated, shrunk):
    series = VTKSeries(tmp_path, name="run")
    series.start(DESCRIPTION, None)
    series.write(inflated)
    assert _pvd_entries(series.pvd_path) == [(0.0, "run_00000.vtp", "0")]
    series.write(shrunk)
    series.close()
    series.close()  # idempotent
    assert _pvd_entries(series.pvd_path) == [(0.0, "run_00000.vtp", "0"), (0.5, "run_00001.vtp", "0")]
    reader = pv.get_reader(series.pvd_path)
    assert isinstance(reader, pv.PVDReader)
    assert reader.number_time_points == 2 and reader.time_values == [0.0, 0.5]
    reader.set_active_time_value(0.5)
    block = reader.read()[0]
    assert np.all(block.cell_data["compressed"] == 1)
    assert series.times == [0.0, 0.5]


def test_channel_boundary_and_description(tmp_path):
    boundary = ck.SquareChannel().boundary_mesh(element_size=0.5, half_length=2.0)
    series = VTKSeries(tmp_path)
    series.start(DESCRIPTION, boundary)
    assert series.channel_path == tmp_path / "channel.vtp"
    channel = pv.read(series.channel_path)
    assert channel.n_cells == boundary.n_triangles and np.allclose(channel.points, boundary.points)
    assert np.array_equal(channel.cell_data["label"], boundary.labels)
    assert set(np.unique(channel.cell_data["label"])) == {0, 1, 2}
    assert json.loads((tmp_path / "run.json").read_text()) == {**DESCRIPTION, "size_ratio": 1.0}
    assert series.description is DESCRIPTION


def test_failed_write_leaves_no_partial_file_and_the_previous_pvd(tmp_path, inflated, shrunk, monkeypatch):
    series = VTKSeries(tmp_path)
    series.start(DESCRIPTION, None)
    series.write(inflated)
    before = series.pvd_path.read_text()
    save = pv.PolyData.save

    def broken_save(self, filename, *args, **kwargs):
        with open(filename, "w") as f:
            f.write("<VTKFile trunc")  # a partial file under the temporary name
        raise OSError("disk full")

    monkeypatch.setattr(pv.PolyData, "save", broken_save)
    with pytest.raises(OSError, match="disk full"):
        series.write(shrunk)
    assert not (tmp_path / "capsule_00001.vtp").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["capsule.pvd", "capsule_00000.vtp", "run.json"]
    assert series.pvd_path.read_text() == before
    assert pv.get_reader(series.pvd_path).number_time_points == 1
    assert series.files == [tmp_path / "capsule_00000.vtp"]

    monkeypatch.setattr(pv.PolyData, "save", save)
    series.write(shrunk)  # the next write reuses the index
    assert [p.name for p in series.files] == ["capsule_00000.vtp", "capsule_00001.vtp"]
    assert pv.get_reader(series.pvd_path).time_values == [0.0, 0.5]


def test_misuse_is_reported(tmp_path, inflated):
    with pytest.raises(ck.ParameterError):
        VTKSeries(tmp_path, name="sub/capsule")
    series = VTKSeries(tmp_path)
    with pytest.raises(RuntimeError):
        series.write(inflated)  # before start
    series.start(DESCRIPTION, None)
    series.close()
    with pytest.raises(RuntimeError):
        series.write(inflated)  # after close


def test_simulation_writes_a_series(tmp_path):
    series = VTKSeries(tmp_path)
    criteria = ck.StopCriteria(min_time=0.0, max_time=0.3, speed_tolerance=None, area_tolerance=1e-12)
    result = ck.Simulation(law=ck.NeoHookean(), flow=ck.SimpleShear(), size_ratio=1.0, capillary_number=0.1,
                           nodes=162, criteria=criteria).run(outputs=[series], save_interval=0.1)
    reader = pv.PVDReader(series.pvd_path)
    assert reader.number_time_points >= 3 and reader.number_time_points == len(series.files)
    assert reader.time_values[0] == 0.0
    assert reader.time_values[-1] == pytest.approx(result.run.time, abs=1e-12)
    last = pv.read(series.files[-1])
    assert np.allclose(last.points, result.mesh.points)
    assert json.loads((tmp_path / "run.json").read_text())["nodes"] == 162


def test_an_interrupt_while_writing_a_step_leaves_no_step_file_the_collection_does_not_list(tmp_path, monkeypatch,
                                                                                           inflated, shrunk):
    """A KeyboardInterrupt after the step file is saved but before the .pvd is rewritten (a Ctrl-C
    during a run: the clean ending then writes the last state) must not leave an unlisted step."""
    from capsulekit.output import vtk as vtk_module

    snaps = [inflated, shrunk]
    series = VTKSeries(tmp_path)
    series.start({}, None)
    series.write(snaps[0])
    real = vtk_module.atomic_write

    def interrupted(path, write):
        if str(path).endswith(".pvd"):
            raise KeyboardInterrupt
        return real(path, write)

    monkeypatch.setattr(vtk_module, "atomic_write", interrupted)
    with pytest.raises(KeyboardInterrupt):
        series.write(snaps[1])
    monkeypatch.setattr(vtk_module, "atomic_write", real)
    assert sorted(p.name for p in tmp_path.glob("capsule_*.vtp")) == ["capsule_00000.vtp"]
    series.write(snaps[1])  # the next write reuses the index
    reader = pv.get_reader(str(series.pvd_path))
    assert len(reader.time_values) == 2 == len(list(tmp_path.glob("capsule_*.vtp")))
