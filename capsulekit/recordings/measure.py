"""Measuring a recording: every capsule's contour in every frame, tracked, and its observables with
their uncertainties (paper §II E, physics.md §5).

:func:`measure_recording` runs the kernels of :mod:`~capsulekit.recordings.segmentation`,
:mod:`~capsulekit.recordings.tracking` and :mod:`~capsulekit.recordings.profile` over the frames:

1. the frames are turned so that the flow goes along +columns; the background is the file's own (RT-DC
   ``image_bg``) or the per-pixel median over the frames;
2. the channel walls are the background's two dark lines nearest W apart; their separation must
   agree with W within :data:`WALL_TOLERANCE`, and the axis y = 0 is midway. With no walls in view the
   axis is the median centroid row of the capsules (``summary["axis"]`` says which);
3. in each frame every object's contour is measured at the contour level, and in
   :data:`SENSITIVITY_FRAMES` frames of each capsule also at the level × (1 ± ``threshold_step``); a
   frame is rejected for a capsule, with its reason, when the capsule
   touches the field's edge, overlaps another object, has no closed contour, or its area is off the
   capsule's median by more than :data:`AREA_OUTLIER` (a merged or broken contour);
4. per capsule, over its accepted frames: the mean of each quantity, its spread (standard deviation),
   and its uncertainty √(σ²/n + δ² + ε²), σ/√n the frame-to-frame scatter of the mean, δ the threshold
   sensitivity (half the median change between the measurements at the two shifted levels) and ε the
   edge-localisation floor of :data:`EDGE_FLOOR_PX`; v_o is the
   least-squares slope of the area centroid's z against the frame times, its uncertainty the slope's
   standard error and a floor for a centroid bias drifting by :data:`CENTROID_FLOOR_PX` along the track.

In an RT-DC file every event is one capsule (its id the event index): the largest object (by area) of its frame,
measured once (no v_o, the uncertainty the threshold sensitivity alone).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from scipy import ndimage

from capsulekit._typing import Array
from capsulekit.errors import ParameterError
from capsulekit.recordings.metadata import MetadataError, RecordingMetadata, read_sidecar, resolve
from capsulekit.recordings.profile import QUANTITIES, contour_measures, mean_contour
from capsulekit.recordings.readers import Recording, read_recording
from capsulekit.recordings.segmentation import (
    LEVEL_FRACTION,
    PEAK_PERCENTILE,
    POLARITIES,
    contrast_image,
    detect_objects,
    detection_image,
    difference,
    find_walls,
    median_background,
    membrane_ridge,
    noise_level,
    oriented,
    outer_contour,
    smooth_contour,
)
from capsulekit.recordings.tracking import link, velocity

WALL_TOLERANCE = 0.15
"""Largest relative difference between the walls' measured separation and W (their optical edges)."""

AREA_OUTLIER = 0.25
"""Largest relative difference of a frame's area from the capsule's median area."""

MIN_FRAMES = 3
"""Accepted frames a capsule of a movie needs to be measured (one for an RT-DC event)."""

SENSITIVITY_FRAMES = 5
"""Frames of each capsule, spread over its track, measured again at the shifted levels."""

EDGE_FLOOR_PX = 0.5
"""Localisation uncertainty of an edge that no frame-to-frame scatter shows (the same bias in every
frame: a sharp rim rounded by the blur, a band's asymmetry) [px]: it enters each uncertainty as that of
two independent edges (L, L_a, L_p: √2 δ), a uniform shift of the contour (S: δ P, P: 2π δ) and
a_app through S."""

CENTROID_FLOOR_PX = 0.1
"""Bias of the area centroid that can vary along a track (pixel locking of the sub-pixel contour) [px]:
v_o's uncertainty adds 2 δ / (the centroid's travel) of v_o to the slope's standard error."""

EDGES = ("membrane", "outer")
"""The edges a contour can follow (:class:`MeasureOptions`)."""

COLUMNS = {"L": "L_um", "La": "La_um", "Lp": "Lp_um", "S": "S_um2", "a_app": "a_app_um",
           "perimeter": "perimeter_um"}
"""Contour quantity → its column in measurements.csv and frames.csv."""


@dataclass(frozen=True)
class MeasureOptions:
    """How the frames are segmented.

    Attributes
    ----------
    sigma_px
        Standard deviation of the Gaussian smoothing of the contrast image [px].
    polarity
        ``dark`` (objects darker than the background), ``bright`` or ``any``.
    edge
        ``membrane``: a membrane band's ridge where the object shows one, else the outer edge;
        ``outer``: always the outer edge (the iso-line at half the peak contrast).
    threshold_step
        Relative shift of the contour level for the threshold sensitivity.
    detect_sigmas
        Detection threshold in noise standard deviations of the contrast image.
    min_area_px
        Smallest object kept [px].
    contour_smoothing_px
        Gaussian smoothing of each contour along its arc length [px].
    contour_level
        The contour's level as a contrast [grey levels], as an instrument's fixed threshold; None: half
        each object's peak contrast (:data:`~capsulekit.recordings.segmentation.LEVEL_FRACTION`).
    """

    sigma_px: float = 1.5
    polarity: str = "dark"
    edge: str = "membrane"
    threshold_step: float = 0.2
    detect_sigmas: float = 6.0
    min_area_px: int = 20
    contour_smoothing_px: float = 1.0
    contour_level: float | None = None

    def __post_init__(self) -> None:
        if self.edge not in EDGES:
            raise ParameterError(f"edge must be one of {', '.join(EDGES)}, got {self.edge!r}")
        if self.polarity not in POLARITIES:
            raise ParameterError(f"polarity must be one of {', '.join(POLARITIES)}, got {self.polarity!r}")
        numbers = {"sigma_px": self.sigma_px, "contour_smoothing_px": self.contour_smoothing_px,
                   "detect_sigmas": self.detect_sigmas, "threshold_step": self.threshold_step,
                   "contour_level": 1.0 if self.contour_level is None else self.contour_level}
        for name, value in numbers.items():
            if not value > 0:
                raise ParameterError(f"{name} must be positive, got {value}")
        if self.threshold_step >= 1:
            raise ParameterError(f"threshold_step must be below 1, got {self.threshold_step}")


@dataclass(frozen=True, eq=False)
class Measurements:
    """What :func:`measure_recording` found.

    Attributes
    ----------
    metadata
        The recording's metadata.
    capsules
        One row per measured capsule: measurements.csv's columns (:mod:`capsulekit.recordings.writer`).
    frames
        One row per (frame, capsule) detection, accepted or not (``reason`` says why not).
    contours
        Each measured capsule's mean contour ``(256, 2)`` (z, y) [µm], axis-centred, z = 0 at its area
        centroid.
    outlines
        Frame index → [(capsule id, contour ``(k, 2)`` (row, col) in the oriented frame, accepted)].
    summary
        Capsules found, frames used and rejected with their reasons, walls, axis, thresholds.
    """

    metadata: RecordingMetadata
    capsules: list[dict]
    frames: list[dict]
    contours: dict[int, Array]
    outlines: dict[int, list[tuple[int, Array, bool]]] = field(repr=False)
    summary: dict


@dataclass
class _Detection:
    frame: int
    centre: Array  # (row, col)
    size: float  # length along the flow, px
    area: int  # px
    contours: list[Array | None]  # at the level [, level (1 - step), level (1 + step)]; (row, col)
    reason: str


def _segment(diff: Array, threshold: float, options: MeasureOptions, frame: int, *,
             shifted: bool = False) -> list[_Detection]:
    """The objects of one frame, each contour at the level and, when ``shifted``, at the two shifted levels."""
    blobs = detect_objects(detection_image(diff, options.polarity), threshold, diff.shape,
                           min_area=options.min_area_px)
    pad = math.ceil(3 * options.sigma_px) + 6
    rows, cols = diff.shape
    out = []
    for k, blob in enumerate(blobs):
        r0, r1, c0, c1 = blob.box
        near = [j for j, other in enumerate(blobs) if j != k and other.box[0] < r1 + 2 and r0 < other.box[1] + 2
                and other.box[2] < c1 + 2 and c0 < other.box[3] + 2]
        R0, C0, R1, C1 = max(r0 - pad, 0), max(c0 - pad, 0), min(r1 + pad, rows), min(c1 + pad, cols)
        inside = np.zeros((R1 - R0, C1 - C0), dtype=np.uint8)
        m = blob.mask[:R1 - r0, :C1 - c0]
        inside[r0 - R0:r0 - R0 + m.shape[0], c0 - C0:c0 - C0 + m.shape[1]] = m
        crop = contrast_image(diff[R0:R1, C0:C1], sigma=options.sigma_px, polarity=options.polarity)
        peak = float(np.percentile(crop[inside > 0], PEAK_PERCENTILE))
        crop = np.where(ndimage.maximum_filter(inside, size=2 * pad - 3) > 0, crop, 0.0)
        contours: list[Array | None] = []
        for factor in (1.0, 1.0 - options.threshold_step, 1.0 + options.threshold_step)[:3 if shifted else 1]:
            level = options.contour_level if options.contour_level is not None else LEVEL_FRACTION * peak
            contour = outer_contour(crop, level * factor)
            if contour is not None:
                contour = smooth_contour(contour, options.contour_smoothing_px)
                if options.edge == "membrane":
                    ridge = membrane_ridge(crop, contour)
                    contour = contour if ridge is None else ridge
            contours.append(None if contour is None else contour + np.array([R0, C0]))
        cut = contours[0] is None or bool(np.any(contours[0].min(axis=0) < 1.0)
                                          or np.any(contours[0].max(axis=0) > np.array([rows, cols]) - 2.0))
        reason = ("touches the field edge" if blob.touches_edge and cut else "overlaps another object" if near
                  else "no closed contour" if any(c is None for c in contours) else "")
        centre = np.array([(r0 + r1 - 1) / 2, (c0 + c1 - 1) / 2]) if contours[0] is None else contours[0].mean(axis=0)
        out.append(_Detection(frame=frame, centre=centre, size=float(c1 - c0), area=blob.area_px, contours=contours,
                              reason=reason))
    return out


def _to_zy(contour: Array, axis_row: float, pixel: float) -> Array:
    return np.stack([contour[:, 1] * pixel, (axis_row - contour[:, 0]) * pixel], axis=1)


def measure_recording(recording: Recording, metadata: RecordingMetadata, *,
                      options: MeasureOptions | None = None,
                      progress: Callable[[int, int], None] | None = None) -> Measurements:
    """Find, track and measure every capsule of ``recording`` (see the module docstring).

    Parameters
    ----------
    recording
        Frames as read (:func:`~capsulekit.recordings.read_recording`).
    metadata
        Their meaning (:func:`~capsulekit.recordings.metadata.resolve`).
    options
        Segmentation settings (defaults: :class:`MeasureOptions`).
    progress
        Called as ``progress(frames done, frames)`` after each frame.

    Raises
    ------
    MetadataError
        The walls in view are not W apart.
    """
    options = options or MeasureOptions()
    pixel = metadata.pixel_size_um
    frames = oriented(recording.frames, metadata.flow_direction)
    n = len(frames)
    given = None if recording.backgrounds is None else oriented(recording.backgrounds, metadata.flow_direction)
    background = median_background(frames) if given is None else np.median(given, axis=0).astype(np.float32)
    width_px = metadata.channel_width_um / pixel
    walls = find_walls(background, width_px)
    wall_info: dict = {"found": False}
    if walls is not None:
        separation = (walls[1] - walls[0]) * pixel
        wall_info = {"found": True, "rows": [round(w, 3) for w in walls], "separation_um": separation,
                     "channel_width_um": metadata.channel_width_um}
        if abs(separation - metadata.channel_width_um) > WALL_TOLERANCE * metadata.channel_width_um:
            raise MetadataError(f"the channel walls in view are {separation:.3g} µm apart but channel_width_um "
                                f"is {metadata.channel_width_um:g} (pixel_size_um {pixel:g}): check the metadata")
    sample = [detection_image(difference(frames[i], background if given is None else given[i], options.polarity),
                              options.polarity) for i in np.unique(np.linspace(0, n - 1, min(n, 5)).astype(int))]
    noise = noise_level(np.stack(sample))
    threshold = max(options.detect_sigmas * noise, 0.02 * float(np.ptp(background)), 1e-6)
    times = recording.times_s if recording.times_s is not None else np.arange(n) / metadata.frame_rate_hz

    detections: list[list[_Detection]] = []
    blank = []
    for i in range(n):
        if float(np.ptp(frames[i])) == 0.0:
            blank.append(i)
            detections.append([])
        else:
            diff = difference(frames[i], background if given is None else given[i], options.polarity)
            detections.append(_segment(diff, threshold, options, i))
        if progress is not None:
            progress(i + 1, n)

    if recording.events:
        tracks = [[(f, int(np.argmax([d.area for d in dets])))] for f, dets in enumerate(detections) if dets]
        ids = [f for f, dets in enumerate(detections) if dets]
    else:
        tracks = link([np.array([d.centre[::-1] for d in dets]).reshape(-1, 2) for dets in detections],
                      [np.array([d.size for d in dets]) for dets in detections],
                      max_jump=frames.shape[2] / 2)
        ids = list(range(len(tracks)))
    if walls is not None:
        axis_row, axis_source = 0.5 * (walls[0] + walls[1]), "walls"
    else:
        rows_seen = [detections[f][j].centre[0] for tr in tracks for f, j in tr]
        axis_row = float(np.median(rows_seen)) if rows_seen else (frames.shape[1] - 1) / 2
        axis_source = "capsules (no walls in view)"

    for track in tracks:  # the threshold sensitivity, on a few frames of each capsule
        usable = [(f, j) for f, j in track if not detections[f][j].reason]
        for k in np.unique(np.linspace(0, len(usable) - 1, min(len(usable), SENSITIVITY_FRAMES)).astype(int)):
            f, j = usable[k]
            diff = difference(frames[f], background if given is None else given[f], options.polarity)
            detections[f][j] = _segment(diff, threshold, options, f, shifted=True)[j]

    ell = metadata.ell_um
    frame_rows: list[dict] = []
    capsule_rows: list[dict] = []
    contours: dict[int, Array] = {}
    outlines: dict[int, list[tuple[int, Array, bool]]] = {}
    reasons: dict[str, int] = {}
    spreads: dict[int, dict[str, float]] = {}
    unmeasured: dict[int, str] = {}
    for cid, track in zip(ids, tracks, strict=True):
        rows = []
        for f, j in track:
            d = detections[f][j]
            row: dict = {"capsule": cid, "frame": f, "time_s": float(times[f]), "reason": d.reason}
            if not d.reason:
                m = [contour_measures(_to_zy(c, axis_row, pixel), ell) for c in d.contours if c is not None]
                row.update(m[0])
                if len(m) == 3:
                    row.update({f"{q}_thr": 0.5 * abs(m[2][q] - m[1][q]) for q in QUANTITIES})
            rows.append(row)
        good = [r for r in rows if not r["reason"]]
        if good:
            median_area = float(np.median([r["S"] for r in good]))
            for r in good:
                off = abs(r["S"] / median_area - 1.0)
                if off > AREA_OUTLIER:
                    r["reason"] = f"area {100 * off:.0f} % off the capsule's median (merged or broken contour)"
            good = [r for r in rows if not r["reason"]]
        for r, (f, j) in zip(rows, track, strict=True):
            contour = detections[f][j].contours[0]
            if contour is not None:
                outlines.setdefault(f, []).append((cid, contour, not r["reason"]))
            if r["reason"]:
                reasons[r["reason"].split(" (")[0]] = reasons.get(r["reason"].split(" (")[0], 0) + 1
        frame_rows.extend(rows)
        need = 1 if recording.events else MIN_FRAMES
        if len(good) < need:
            unmeasured[cid] = f"{len(good)} usable frame(s) of {len(rows)}, {need} needed"
            continue
        capsule_rows.append(_capsule_row(cid, good, metadata, events=recording.events))
        spreads[cid] = {COLUMNS[q]: float(np.std([r[q] for r in good], ddof=1)) if len(good) > 1 else 0.0
                        for q in QUANTITIES}
        contours[cid] = mean_contour([_to_zy(c, axis_row, pixel) for r, (f, j) in zip(rows, track, strict=True)
                                      if not r["reason"] and (c := detections[f][j].contours[0]) is not None])
    for r in frame_rows:
        for q in QUANTITIES:
            r[COLUMNS[q]] = r.pop(q, float("nan"))
            r[f"{COLUMNS[q]}_threshold"] = r.pop(f"{q}_thr", float("nan"))
        r["zc_um"], r["yc_um"] = r.pop("zc", float("nan")), r.pop("yc", float("nan"))
        r["accepted"] = not r["reason"]
    summary = {
        "recording": str(recording.source), "frames": n, "blank_frames": len(blank),
        "frames_with_capsules": len({r["frame"] for r in frame_rows}),
        "frames_used": len({r["frame"] for r in frame_rows if r["accepted"]}),
        "capsules_found": len(tracks), "capsules_measured": len(capsule_rows),
        "rejections": reasons, "unmeasured_capsules": unmeasured,
        "walls": wall_info, "axis": axis_source, "axis_row_px": axis_row,
        "noise": noise, "detection_threshold": threshold, "spread": spreads,
        "metadata": metadata.as_dict(), "options": asdict(options),
    }
    return Measurements(metadata=metadata, capsules=capsule_rows, frames=frame_rows, contours=contours,
                        outlines=outlines, summary=summary)


def _capsule_row(cid: int, good: list[dict], metadata: RecordingMetadata, *, events: bool) -> dict:
    """measurements.csv's row of one capsule from its accepted frames' measurements."""
    row: dict = {"capsule": cid, "channel": metadata.channel}
    if metadata.channel == "circular":
        row["ell_um"] = metadata.ell_um
    else:
        row["width_um"], row["depth_um"] = metadata.channel_width_um, metadata.channel_depth_um
    edge = EDGE_FLOOR_PX * metadata.pixel_size_um
    means = {q: float(np.mean([r[q] for r in good])) for q in QUANTITIES}
    floor = {"L": math.sqrt(2) * edge, "La": math.sqrt(2) * edge, "Lp": math.sqrt(2) * edge,
             "S": edge * means["perimeter"], "a_app": means["a_app"] * edge * means["perimeter"] / (3 * means["S"]),
             "perimeter": 2 * math.pi * edge}
    for q in QUANTITIES:
        values = np.array([r[q] for r in good])
        scatter = float(np.std(values, ddof=1) / np.sqrt(len(values))) if len(values) > 1 else 0.0
        sensitivity = float(np.median([r[f"{q}_thr"] for r in good if f"{q}_thr" in r]))
        row[COLUMNS[q]] = means[q]
        row[f"{COLUMNS[q]}_err"] = math.sqrt(scatter**2 + sensitivity**2 + floor[q] ** 2)
    if events:
        vo, err = float("nan"), float("nan")
    else:
        z = np.array([r["zc"] for r in good])
        vo, err = velocity(np.array([r["time_s"] for r in good]), z)
        travel = float(np.ptp(z))
        if travel > 0:
            err = math.hypot(err, 2 * CENTROID_FLOOR_PX * metadata.pixel_size_um / travel * abs(vo))
    row["vo_mm_s"], row["vo_mm_s_err"] = vo / 1000.0, err / 1000.0
    row["mu_Pa_s"] = metadata.viscosity_Pa_s
    if metadata.flow_rate_ul_min is not None:
        row["flow_rate_ul_min"] = metadata.flow_rate_ul_min
    row["frames_used"] = len(good)
    return row


def measure_file(path: str | Path, meta: str | Path | None = None, *, options: MeasureOptions | None = None,
                 progress: Callable[[int, int], None] | None = None) -> tuple[Recording, Measurements]:
    """Read the recording at ``path`` (:func:`~capsulekit.recordings.read_recording`), complete its
    metadata from the sidecar file ``meta`` and measure it (:func:`measure_recording`).

    Raises
    ------
    RecordingError, MetadataError
        The recording or its metadata is unusable (a clear message, never a wrong number).
    """
    recording = read_recording(path)
    sidecar = read_sidecar(meta) if meta is not None else None
    metadata = resolve(recording.file_metadata, sidecar, source=str(path))
    return recording, measure_recording(recording, metadata, options=options, progress=progress)
