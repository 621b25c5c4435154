"""Snapshots handed to the outputs: fields, observables, save interval, start and final states."""

import itertools

import numpy as np
import pytest

import capsulekit as ck
from capsulekit.dynamics import StopCriteria
from capsulekit.fem import reference_configuration
from capsulekit.flow import CapsuleFlow
from capsulekit.output import SnapshotRecorder, take_snapshot


class ListSink:
    def __init__(self):
        self.events, self.snapshots = [], []

    def start(self, description, boundary):
        self.events.append("start")
        self.description, self.boundary = description, boundary

    def write(self, snapshot):
        self.snapshots.append(snapshot)

    def close(self, outcome=None):
        self.events.append("close")
        self.outcome = outcome


def _shear_flow(mesh):
    return CapsuleFlow(law=ck.NeoHookean(), reference=reference_configuration(mesh), triangles=mesh.triangles,
                       undisturbed=ck.SimpleShear(), capillary_number=0.1, comoving=False)


def test_snapshot_of_an_inflated_sphere_has_the_exact_isotropic_state():
    """Inflation by 1 + α: λ1 = λ2 = 1 + α and the law's isotropic tension on every element, no
    compression, and the load obeys Laplace's law q·n = 2τ/r (outward normal; 162 nodes: 1e-2)."""
    sphere = ck.icosphere(2)
    alpha = 0.05
    snap = take_snapshot(_shear_flow(sphere), 0.0, sphere.scaled(1 + alpha), size_ratio=1.0,
                         initial_volume=sphere.volume)
    lam = 1 + alpha
    assert np.allclose(snap.stretches, lam, atol=1e-12)
    tension = ck.NeoHookean().tensions(np.array(lam), np.array(lam))[0]
    assert np.allclose(snap.tensions, tension, atol=1e-12)
    assert np.allclose(snap.isotropic_tension, tension) and not snap.compressed.any()
    cells = snap.cell_data()
    assert set(cells) == {"lambda1", "lambda2", "tension1", "tension2", "isotropic_tension", "compressed"}
    assert all(len(v) == sphere.n_triangles for v in cells.values())
    assert snap.point_data()["load"].shape == (sphere.n_points, 3)
    normal_load = np.einsum("ij,ij->i", snap.load, snap.mesh.vertex_normals).mean()
    assert normal_load == pytest.approx(2 * tension / lam, rel=1e-2)
    assert snap.observables["area"] == pytest.approx(lam**2 * sphere.area / (4 * np.pi), rel=1e-12)
    assert snap.observables["volume_drift"] == pytest.approx(lam**3 - 1, rel=1e-12)
    assert snap.observables["L"] == pytest.approx(2 * lam, rel=1e-9)
    assert snap.observables["D12"] == pytest.approx(0.0, abs=1e-12)
    compressed = take_snapshot(_shear_flow(sphere), 0.0, sphere.scaled(0.95), size_ratio=1.0,
                               initial_volume=sphere.volume)
    assert compressed.compressed.all()  # a shrunk membrane is in compression everywhere
    assert snap.profile().shape[1] == 2


def test_recorder_saves_at_the_interval_plus_start_and_final_states():
    sim = ck.Simulation(law=ck.NeoHookean(), flow=ck.SimpleShear(), size_ratio=1.0, capillary_number=0.1,
                        nodes=162, criteria=StopCriteria(min_time=0.0, max_time=0.55, speed_tolerance=None,
                                                         area_tolerance=1e-12))
    sink = ListSink()
    result = sim.run(outputs=[sink], save_interval=0.2)
    assert sink.events == ["start", "close"]
    assert sink.boundary is None and sink.description["law"] == "NeoHookean"
    times = [s.time for s in sink.snapshots]
    assert times[0] == 0.0 and times[-1] == pytest.approx(result.run.time)
    assert np.all(np.diff(times) > 0)
    assert all(b - a >= 0.2 - 1e-9 for a, b in itertools.pairwise(times[:-1]))  # interior saves: interval apart
    assert np.array_equal(sink.snapshots[-1].mesh.points, result.mesh.points)
    assert sink.snapshots[-1].observables["D12"] == pytest.approx(result.summary()["D12"], rel=1e-12)
    with pytest.raises(ck.ParameterError, match="save interval"):
        SnapshotRecorder(take=lambda t, shape: None, sinks=[], interval=0.0)


def test_an_interrupt_between_sinks_is_made_good_at_finish_without_a_duplicate():
    """A KeyboardInterrupt while one sink writes a snapshot: finish at the same time gives that
    snapshot to the sinks that missed it, and no second copy to those that had it."""
    from capsulekit.output.snapshot import SnapshotRecorder

    class Sink:
        def __init__(self, fail_once=False):
            self.times, self.fail_once = [], fail_once

        def start(self, description, boundary):
            pass

        def write(self, snapshot):
            if self.fail_once and snapshot.time == 0.5:
                self.fail_once = False
                raise KeyboardInterrupt
            self.times.append(snapshot.time)

        def close(self, outcome=None):
            self.outcome = outcome

    first, second = Sink(), Sink(fail_once=True)
    recorder = SnapshotRecorder(lambda t, shape: type("Snap", (), {"time": t})(), [first, second], 0.5)
    recorder.start({}, None, None)
    with pytest.raises(KeyboardInterrupt):
        recorder.progress(0.5, None)
    recorder.finish(0.5, None, "interrupted")
    assert first.times == second.times == [0.0, 0.5] and second.outcome == "interrupted"
