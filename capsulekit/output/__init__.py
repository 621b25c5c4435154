"""Outputs of a run: snapshots fed to sinks (VTK series, rerun recordings, figures).

The sinks load matplotlib, rerun and VTK, so they are imported on first use (PEP 562): importing
capsulekit stays light for runs without outputs.
"""

from importlib import import_module

from capsulekit.output.snapshot import Snapshot, SnapshotRecorder, SnapshotSink, take_snapshot

_LAZY = {
    "FigureSet": "figures", "animate": "figures", "history_figure": "figures", "profile_figure": "figures",
    "save_figure": "figures",
    "RerunRecording": "recording", "render_tension": "rendering", "VTKSeries": "vtk",
}

__all__ = ["FigureSet", "RerunRecording", "Snapshot", "SnapshotRecorder", "SnapshotSink", "VTKSeries",
           "animate", "history_figure", "profile_figure", "render_tension", "save_figure", "take_snapshot"]


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(import_module(f"capsulekit.output.{_LAZY[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
