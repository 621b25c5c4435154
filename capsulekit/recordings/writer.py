"""Writing a measured recording into a folder: the tables ``capsulekit infer`` reads, the contours,
a summary, overlays and a rerun recording. Every file is written atomically.

``DIR/measurements.csv``, one row per measured capsule, columns in this order:

``capsule``
    Its id (a track number; the event index in an RT-DC file).
``channel``
    ``square``, ``rectangular`` or ``circular``.
``width_um``, ``depth_um``
    W and h [µm]; for a circular channel ``ell_um``, its radius, instead.
``mu_Pa_s``, ``flow_rate_ul_min``
    The carrier's viscosity [Pa s] and the flow rate [µl/min] (the column only when it is known).
``L_um``, ``La_um``, ``Lp_um``, ``S_um2``, ``a_app_um``, ``perimeter_um``, ``vo_mm_s``
    The means over the accepted frames, each followed by ``<column>_err``, its uncertainty (one
    standard deviation, same unit; :mod:`capsulekit.recordings.measure` says how it is made);
    ``nan`` where a value cannot be measured (L_a of a contour that misses the axis, v_o of a single
    RT-DC frame).
``frames_used``
    The number of accepted frames.

``DIR/frames.csv``: one row per detection of a capsule in a frame (``capsule``, ``frame``, ``time_s``,
``accepted``, ``reason`` of a rejection, the six contour quantities, their threshold sensitivities
``<column>_threshold``, and the area centroid ``zc_um``, ``yc_um``). ``DIR/contours/<capsule>.csv``:
header ``z_um,y_um``, the mean contour (z downstream, y across towards the image's top, y = 0 on the
channel axis, z = 0 at the area centroid). ``DIR/summary.json``: capsules found and measured, frames
used and rejected with their reasons, the walls, the metadata and the settings.
"""

from __future__ import annotations

import csv
import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from capsulekit.output._atomic import atomic_write
from capsulekit.recordings.measure import COLUMNS, Measurements

MEASURED = (*COLUMNS.values(), "vo_mm_s")
"""The measured columns of measurements.csv, each with its ``_err`` column."""

FRAME_COLUMNS = ("capsule", "frame", "time_s", "accepted", "reason", *COLUMNS.values(),
                 *(f"{c}_threshold" for c in COLUMNS.values()), "zc_um", "yc_um")
"""The columns of frames.csv."""

OVERLAY_FRAMES = 6
"""Frames drawn with their contours into DIR/overlays/."""

RERUN_FRAMES = 300
"""Most frames logged to the rerun recording (evenly spread)."""


def capsule_columns(measurements: Measurements) -> list[str]:
    """The header of measurements.csv for this recording (see the module docstring)."""
    md = measurements.metadata
    columns = ["capsule", "channel", *(("ell_um",) if md.channel == "circular" else ("width_um", "depth_um")),
               "mu_Pa_s", *(("flow_rate_ul_min",) if md.flow_rate_ul_min is not None else ())]
    for c in MEASURED:
        columns += [c, f"{c}_err"]
    return [*columns, "frames_used"]


def _cell(value: object) -> str:
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float):
        return "nan" if math.isnan(value) else format(value, ".7g")
    return str(value)


def _write_csv(path: Path, columns: list[str] | tuple[str, ...], rows: list[dict]) -> Path:
    def write(tmp: Path) -> None:
        with tmp.open("w", newline="") as f:
            out = csv.writer(f)
            out.writerow(columns)
            out.writerows([_cell(r.get(c, float("nan"))) for c in columns] for r in rows)
    return atomic_write(path, write)


def write_tables(measurements: Measurements, folder: str | Path) -> list[Path]:
    """measurements.csv, frames.csv, contours/ and summary.json into ``folder``; the paths written."""
    folder = Path(folder)
    paths = [_write_csv(folder / "measurements.csv", capsule_columns(measurements), measurements.capsules),
             _write_csv(folder / "frames.csv", FRAME_COLUMNS, measurements.frames)]
    for cid, zy in measurements.contours.items():
        paths.append(_write_csv(folder / "contours" / f"{cid}.csv", ("z_um", "y_um"),
                                [{"z_um": float(z), "y_um": float(y)} for z, y in zy]))
    text = json.dumps(measurements.summary, indent=2, sort_keys=True, default=str)

    def summary(tmp: Path) -> None:
        tmp.write_text(text)

    paths.append(atomic_write(folder / "summary.json", summary))
    return paths


def _sampled(frames: int, count: int, outlines: dict) -> list[int]:
    with_capsules = sorted(outlines) or list(range(frames))
    pick = np.unique(np.linspace(0, len(with_capsules) - 1, min(count, len(with_capsules))).round().astype(int))
    return [with_capsules[i] for i in pick]


def write_overlays(measurements: Measurements, frames: np.ndarray, folder: str | Path,
                   count: int = OVERLAY_FRAMES) -> list[Path]:
    """PNGs of ``count`` frames spread over those with capsules (the oriented frames ``(n, rows, cols)``,
    flow to the right), their contours drawn green when accepted and red when rejected."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    folder = Path(folder)
    paths = []
    for f in _sampled(len(frames), count, measurements.outlines):
        rows, cols = frames[f].shape
        fig, ax = plt.subplots(figsize=(min(12.0, 2 + cols / 80), min(12.0, 1 + rows / 80)))
        ax.imshow(_as_uint8(frames[f]), cmap="gray", interpolation="nearest", vmin=0, vmax=255)
        for cid, contour, accepted in measurements.outlines.get(f, []):
            closed = np.vstack([contour, contour[:1]])
            ax.plot(closed[:, 1], closed[:, 0], "-", color="lime" if accepted else "red", lw=0.8)
            ax.text(contour[:, 1].max() + 2, contour[:, 0].min(), str(cid), color="yellow", fontsize=8)
        ax.set_title(f"frame {f}", fontsize=9)
        ax.set_axis_off()
        path = folder / "overlays" / f"frame_{f:05d}.png"

        def save(tmp: Path, fig: Any = fig) -> None:
            fig.savefig(tmp, dpi=100, bbox_inches="tight")

        atomic_write(path, save)
        plt.close(fig)
        paths.append(path)
    return paths


def _as_uint8(frame: np.ndarray) -> np.ndarray:
    """A grey frame as 8 bits, others than uint8 stretched from their minimum to their maximum."""
    if frame.dtype == np.uint8:
        return np.ascontiguousarray(frame)
    lo, hi = float(frame.min()), float(frame.max())
    return np.round((frame - lo) * (255.0 / max(hi - lo, 1e-12))).astype(np.uint8)


def write_rerun(measurements: Measurements, frames: np.ndarray, path: str | Path,
                count: int = RERUN_FRAMES) -> Path:
    """A rerun recording of up to ``count`` frames (entity ``frame``, timeline ``frame``) with each
    capsule's contour (``contours/<capsule>``, green accepted, red rejected), to open with ``rerun FILE``."""
    import rerun as rr

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent)
    os.close(fd)
    partial = Path(name)
    stream = rr.RecordingStream("capsulekit-measure")
    try:
        stream.save(partial)
        for f in np.unique(np.linspace(0, len(frames) - 1, min(count, len(frames))).round().astype(int)):
            stream.set_time("frame", sequence=int(f))
            stream.log("frame", rr.Image(_as_uint8(frames[f])))
            stream.log("contours", rr.Clear(recursive=True))
            for cid, contour, accepted in measurements.outlines.get(int(f), []):
                stream.log(f"contours/{cid}", rr.LineStrips2D([np.vstack([contour, contour[:1]])[:, ::-1]],
                                                              colors=[(0, 255, 0) if accepted else (255, 0, 0)]))
        stream.flush()
        stream.disconnect()
        partial.chmod(0o644)
        partial.replace(path)
    finally:
        partial.unlink(missing_ok=True)
    return path
