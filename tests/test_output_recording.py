"""RerunRecording: the .rrd file read back with rerun's own reader holds what was logged."""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
from rerun.chunk import RrdReader

import capsulekit as ck
from capsulekit.fem import reference_configuration
from capsulekit.flow import CapsuleFlow
from capsulekit.geometry.channels import WALL
from capsulekit.output import RerunRecording, Snapshot, take_snapshot
from capsulekit.output.recording import BUCKLED_COLOR, element_to_nodes, flags_to_nodes

POSITION_TOL = 1e-6  # rerun stores positions as float32
TIMES = (0.0, 0.1, 0.25)


@pytest.fixture(autouse=True)
def _rerun_env(tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch) -> None:
    """Keep rerun's per-user files out of the real home and make sure rerun is not disabled."""
    monkeypatch.setenv("HOME", str(tmp_path_factory.mktemp("home")))
    monkeypatch.delenv("RERUN", raising=False)


@pytest.fixture(scope="module")
def snapshots() -> list[Snapshot]:
    """Three shear snapshots of ever more stretched spheres (x stretched, z squeezed: buckling)."""
    sphere = ck.icosphere(2)
    flow = CapsuleFlow(law=ck.NeoHookean(), reference=reference_configuration(sphere),
                       triangles=sphere.triangles, undisturbed=ck.SimpleShear(), capillary_number=0.1,
                       comoving=False)
    out = []
    for k, t in enumerate(TIMES):
        mesh = sphere.with_points(sphere.points * np.array([1.05 + 0.05 * k, 1.05, 1.05 - 0.08 * k]))
        out.append(take_snapshot(flow, t, mesh, size_ratio=1.0, initial_volume=sphere.volume))
    return out


@pytest.fixture(scope="module")
def boundary() -> ck.SurfaceMesh:
    return ck.SquareChannel().boundary_mesh(element_size=0.5, half_length=2.0)


def read(path: Path) -> dict[str, list[pa.RecordBatch]]:
    """The record batches of every chunk in the file, by entity path (without the leading /)."""
    out: dict[str, list[pa.RecordBatch]] = defaultdict(list)
    for chunk in RrdReader(path).stream():
        out[chunk.entity_path.lstrip("/")].append(chunk.to_record_batch())
    return out


def values(batch: pa.RecordBatch, name: str) -> list:
    """One column of a batch as Python values (durations as integer nanoseconds)."""
    array = batch.column(name)
    if pa.types.is_duration(array.type) or pa.types.is_timestamp(array.type):
        array = array.cast(pa.int64())
    return array.to_pylist()


def column(batches: list[pa.RecordBatch], name: str) -> list:
    """One column of an entity's batches, row by row, sorted by the ``time`` timeline when there is one."""
    rows = [(values(b, "time") if "time" in b.schema.names else [0] * b.num_rows, values(b, name))
            for b in batches]
    pairs = sorted((t, v) for ts, vs in rows for t, v in zip(ts, vs, strict=True))
    return [v for _, v in pairs]


def record(path: Path, snapshots: list[Snapshot], boundary: ck.SurfaceMesh | None) -> RerunRecording:
    rec = RerunRecording(path)
    rec.start({"law": "NeoHookean", "capillary_number": 0.1}, boundary)
    for snap in snapshots:
        rec.write(snap)
    rec.close()
    return rec


def test_file_holds_what_was_logged(tmp_path: Path, snapshots: list[Snapshot],
                                    boundary: ck.SurfaceMesh) -> None:
    rec = record(tmp_path / "shear.rrd", snapshots, boundary)
    assert rec.path == tmp_path / "shear.rrd"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["shear.rrd"]  # the temporary file was renamed
    assert len(RrdReader(rec.path).store()) > 0  # the footer (manifest) was written
    data = read(rec.path)
    expected = {"description", "channel/wall", "capsule/tension", "capsule/buckling", "profile/mid_plane",
                *(f"observables/{k}" for k in ("L", "Lp", "vo_over_V", "area", "volume_drift", "D12",
                                                "angle_deg"))}
    assert expected <= set(data)

    times = {t for batches in data.values() for b in batches if "time" in b.schema.names
             for t in values(b, "time")}
    assert len(times) == len(snapshots)
    assert sorted(times) == [round(t * 1e9) for t in TIMES]  # durations in ns, seconds = ℓ/V
    steps = column(data["observables/L"], "step")
    assert steps == list(range(len(snapshots)))

    assert json.loads(column(data["description"], "TextDocument:text")[0][0])["capillary_number"] == 0.1
    assert all(b.num_columns and "time" not in b.schema.names for b in data["channel/wall"])  # static
    wall_triangles = column(data["channel/wall"], "Mesh3D:triangle_indices")[0]
    assert len(wall_triangles) == np.count_nonzero(boundary.labels == WALL)

    last = snapshots[-1]
    for entity in ("capsule/tension", "capsule/buckling"):
        positions = np.array(column(data[entity], "Mesh3D:vertex_positions")[-1])
        np.testing.assert_allclose(positions, last.mesh.points, atol=POSITION_TOL)
        np.testing.assert_array_equal(column(data[entity], "Mesh3D:triangle_indices")[-1], last.mesh.triangles)
    L = [v[0] for v in column(data["observables/L"], "Scalars:scalars")]
    np.testing.assert_allclose(L, [s.observables["L"] for s in snapshots], rtol=1e-12)

    # buckling colours: red exactly at nodes of compressed elements (packed RGBA, 0xRRGGBBAA)
    colors = np.array(column(data["capsule/buckling"], "Mesh3D:vertex_colors")[-1], dtype=np.uint32)
    red = int.from_bytes(bytes(BUCKLED_COLOR), "big")
    assert last.compressed.any() and not last.compressed.all()
    np.testing.assert_array_equal(colors == red, flags_to_nodes(last.mesh, last.compressed))
    assert len(set(column(data["capsule/tension"], "Mesh3D:vertex_colors")[-1])) > 1

    strip = np.array(column(data["profile/mid_plane"], "LineStrips3D:strips")[-1][0])
    profile = last.profile()
    assert profile is not None
    np.testing.assert_allclose(strip[:, 0], 0.0)
    np.testing.assert_allclose(strip[0], strip[-1])
    np.testing.assert_allclose(strip[:len(profile), [2, 1]], profile, atol=POSITION_TOL)
    assert len(strip) - len(profile) in (0, 1)  # the first point repeated unless the profile was


def test_unbounded_flow_has_no_wall(tmp_path: Path, snapshots: list[Snapshot]) -> None:
    data = read(record(tmp_path / "free.rrd", snapshots[:1], None).path)
    assert "channel/wall" not in data and "capsule/tension" in data


def test_simulation_end_to_end(tmp_path: Path) -> None:
    criteria = ck.StopCriteria(min_time=0.0, max_time=0.3, speed_tolerance=None, area_tolerance=1e-12)
    sim = ck.Simulation(law=ck.NeoHookean(), flow=ck.SimpleShear(), size_ratio=1.0, capillary_number=0.1,
                        nodes=162, criteria=criteria)
    sim.run(outputs=[RerunRecording(tmp_path / "run.rrd")], save_interval=0.1)
    data = read(tmp_path / "run.rrd")
    times = column(data["observables/L"], "time")
    assert len(times) >= 3 and times[0] == 0 and times == sorted(times)
    assert json.loads(column(data["description"], "TextDocument:text")[0][0])["nodes"] == 162
    assert len(column(data["capsule/tension"], "Mesh3D:vertex_positions")) == len(times)


def test_failed_run_keeps_the_snapshots_saved_so_far(tmp_path: Path) -> None:
    """A run that fails is closed by Simulation.run: the recording holds the saved snapshots (the
    start state here) and no temporary file is left."""
    path = tmp_path / "failed.rrd"

    def fail(t: float, mesh: ck.SurfaceMesh) -> None:
        raise RuntimeError("interrupted")

    sim = ck.Simulation(law=ck.NeoHookean(), flow=ck.SimpleShear(), size_ratio=1.0, capillary_number=0.1, nodes=162)
    with pytest.raises(RuntimeError, match="interrupted"):
        sim.run(fail, outputs=[RerunRecording(path)], save_interval=0.1)
    assert [p.name for p in tmp_path.iterdir()] == ["failed.rrd"]
    assert column(read(path)["observables/L"], "time") == [0]
    assert path.stat().st_mode & 0o777 == 0o644  # readable like the other outputs, not mkstemp's 0600


def test_context_manager_cleans_up_on_error(tmp_path: Path, snapshots: list[Snapshot]) -> None:
    path = tmp_path / "aborted.rrd"
    with pytest.raises(RuntimeError), RerunRecording(path) as rec:
        rec.start({}, None)
        rec.write(snapshots[0])
        raise RuntimeError
    assert list(tmp_path.iterdir()) == []
    with RerunRecording(path) as rec:  # close() on success; the recorder may have closed it already
        rec.start({}, None)
        rec.write(snapshots[0])
        rec.close()
    assert path.exists()


def test_disabled_rerun_writes_nothing(tmp_path: Path, snapshots: list[Snapshot],
                                       monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("RERUN", "off")
    record(tmp_path / "off.rrd", snapshots[:1], None)
    assert list(tmp_path.iterdir()) == []


def test_misuse_raises(tmp_path: Path, snapshots: list[Snapshot]) -> None:
    rec = RerunRecording(tmp_path / "x.rrd")
    with pytest.raises(ck.errors.CapsulekitError):
        rec.write(snapshots[0])
    rec.start({}, None)
    with pytest.raises(ck.errors.CapsulekitError):
        rec.start({}, None)
    rec.close()
    with pytest.raises(ck.errors.CapsulekitError):
        rec.write(snapshots[0])


def test_nodal_averages() -> None:
    mesh = ck.icosphere(1)
    np.testing.assert_allclose(element_to_nodes(mesh, np.full(mesh.n_triangles, 2.5)), 2.5)
    flags = np.zeros(mesh.n_triangles, dtype=bool)
    flags[0] = True
    nodes = flags_to_nodes(mesh, flags)
    assert set(np.flatnonzero(nodes)) == set(mesh.triangles[0])
