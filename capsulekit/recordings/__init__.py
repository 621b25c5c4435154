"""Recordings: from microscope frames to measured capsules, and synthetic frames from simulations.

- :func:`read_recording` reads a folder of frames, a TIFF stack, a video or an RT-DC file
  (:mod:`~capsulekit.recordings.readers`); :func:`read_sidecar` and :func:`resolve_metadata` say what
  its pixels mean (:mod:`~capsulekit.recordings.metadata` documents the sidecar's schema);
- :func:`measure_recording` (or :func:`measure_file`, reading both) finds, tracks and measures every
  capsule with its uncertainties (:mod:`~capsulekit.recordings.measure`);
- :func:`write_tables`, :func:`write_overlays` and :func:`write_rerun` write what ``capsulekit infer``
  reads and what a person looks at (:mod:`~capsulekit.recordings.writer` lists the columns);
- :class:`SteadyCapsule` and :func:`render` make a synthetic recording with its true values
  (:mod:`~capsulekit.recordings.synthetic`); :func:`compare_with_instrument` checks the contours
  against an RT-DC instrument's own masks (:mod:`~capsulekit.recordings.validation`).
"""

from __future__ import annotations

from capsulekit.recordings.measure import Measurements, MeasureOptions, measure_file, measure_recording
from capsulekit.recordings.metadata import MetadataError, RecordingMetadata, read_sidecar
from capsulekit.recordings.metadata import resolve as resolve_metadata
from capsulekit.recordings.readers import Recording, RecordingError, read_recording
from capsulekit.recordings.synthetic import Microscope, SourceError, SteadyCapsule, render, write_synthetic
from capsulekit.recordings.validation import compare_with_instrument
from capsulekit.recordings.writer import write_overlays, write_rerun, write_tables

__all__ = ["MeasureOptions", "Measurements", "MetadataError", "Microscope", "Recording", "RecordingError",
           "RecordingMetadata", "SourceError", "SteadyCapsule", "compare_with_instrument", "measure_file",
           "measure_recording", "read_recording", "read_sidecar", "render", "resolve_metadata",
           "write_overlays", "write_rerun", "write_synthetic", "write_tables"]
