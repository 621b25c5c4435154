"""Outputs of a run: snapshots fed to sinks (VTK series, rerun recordings, figures)."""

from capsulekit.output.snapshot import Snapshot, SnapshotRecorder, SnapshotSink, take_snapshot

__all__ = ["Snapshot", "SnapshotRecorder", "SnapshotSink", "take_snapshot"]
