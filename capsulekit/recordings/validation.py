"""Validation against a real instrument: an RT-DC file's events measured by capsulekit and compared, event
by event, with the instrument's own masks and features.

For each event, capsulekit's contour (:func:`~capsulekit.recordings.measure_recording`, each event one
capsule) against the instrument's binary mask ``events/mask``: the area (the mask's pixel count × pixel²;
the instrument's ``area_um`` feature beside it) and the length along the flow (the mask's extent in
columns + 1 pixel, its pixel edges; the instrument's ``size_x``). The file lacks the channel depth and the
viscosity, which these comparisons do not use: the depth is taken equal to the width (RT-DC chips are
square) and the viscosity is :data:`PLACEHOLDER_VISCOSITY`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from capsulekit.recordings.measure import MeasureOptions, measure_recording
from capsulekit.recordings.metadata import resolve
from capsulekit.recordings.readers import RecordingError, read_recording

PLACEHOLDER_VISCOSITY = 1e-3
"""Pa s; enters no compared quantity."""


def compare_with_instrument(path: str | Path, *, options: MeasureOptions | None = None) -> list[dict]:
    """One row per event of the RT-DC file ``path``: ``file``, ``event``, capsulekit's ``S_um2`` and
    ``L_um`` (NaN with ``reason`` when the event was rejected), the mask's ``mask_area_um2`` and
    ``mask_length_um``, the instrument's ``area_um`` and ``size_x_um``, and the differences
    ``area_diff_percent`` (capsulekit over the mask, −1, in %) and ``length_diff_um``.

    Raises
    ------
    RecordingError
        The file is not an RT-DC file with images and masks.
    """
    import h5py
    import hdf5plugin  # noqa: F401

    path = Path(path)
    recording = read_recording(path)
    if recording.masks is None:
        raise RecordingError(f"{path} holds no events/mask to compare with")
    width = recording.file_metadata.get("channel_width_um")
    if width is None:
        raise RecordingError(f"{path} lacks setup:channel width")
    metadata = resolve(recording.file_metadata, {"channel_depth_um": width, "viscosity_Pa_s": PLACEHOLDER_VISCOSITY},
                       source=str(path))
    measured = measure_recording(recording, metadata, options=options)
    with h5py.File(path, "r") as h5:
        features = {k: np.asarray(h5[f"events/{k}"], dtype=float) for k in ("area_um", "size_x") if f"events/{k}" in h5}
    by_event = {r["capsule"]: r for r in measured.capsules}
    reasons = {r["capsule"]: r["reason"] for r in measured.frames if r["reason"]}
    px = metadata.pixel_size_um
    rows = []
    for event, mask in enumerate(recording.masks):
        cols = np.flatnonzero(mask.any(axis=0))
        mask_area = float(mask.sum()) * px**2
        mask_length = float(cols.max() - cols.min() + 1) * px if len(cols) else float("nan")
        mine = by_event.get(event, {})
        S, L = mine.get("S_um2", float("nan")), mine.get("L_um", float("nan"))
        rows.append({"file": path.name, "event": event, "S_um2": S, "L_um": L,
                     "mask_area_um2": mask_area, "mask_length_um": mask_length,
                     "area_um": features.get("area_um", np.full(event + 1, np.nan))[event],
                     "size_x_um": features.get("size_x", np.full(event + 1, np.nan))[event],
                     "area_diff_percent": 100.0 * (S / mask_area - 1.0) if mask_area else float("nan"),
                     "length_diff_um": L - mask_length,
                     "reason": "" if mine else reasons.get(event, "no object found")})
    return rows
