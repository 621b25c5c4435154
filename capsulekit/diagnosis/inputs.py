"""What ``capsulekit diagnose`` reads: a measurements table, a ``capsulekit measure`` folder, or a
recording (measured first), and what the recording itself measured of the hypotheses' parameters.

- a CSV file: :func:`~capsulekit.inverse.read_measurements`, with its contours folder when given;
- a folder holding ``measurements.csv`` (``capsulekit measure``'s output): the table, its
  ``contours/`` and, from ``summary.json``, the pixel size's error measured by the channel walls in
  view (:func:`~capsulekit.diagnosis.analysis.pixel_size_from_walls`);
- anything else is a recording: measured into ``measure_out`` (:func:`capsulekit.recordings.measure_file`,
  its tables written there), then read as such a folder.

Parameters measured apart are written ``NAME=VALUE±SD`` (or ``NAME=VALUE,SD``) on the command line
(:func:`parse_known`).
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

from capsulekit.diagnosis.analysis import DiagnosisError, pixel_size_from_walls
from capsulekit.inverse.measurements import Measurements, read_measurements


def parse_known(items: list[str]) -> dict[str, tuple[float, float]]:
    """``["pixel-size=0±0.002", ...]`` → ``{"pixel-size": (0.0, 0.002)}``.

    Raises
    ------
    DiagnosisError
        An item not of the form NAME=VALUE±SD with SD > 0.
    """
    out = {}
    for item in items:
        name, sep, rest = item.partition("=")
        value, _, sd = rest.replace("+-", "±").replace(",", "±").partition("±")
        try:
            parsed = (float(value), float(sd))
        except ValueError:
            parsed = (0.0, -1.0)
        if not sep or not name.strip() or not parsed[1] > 0:
            raise DiagnosisError(f"expected NAME=VALUE±SD with SD > 0 (e.g. pixel-size=0±0.002), got {item!r}")
        out[name.strip()] = parsed
    return out


def read_batch(path: str | Path, *, geometry: str | None = None, contours: str | Path | None = None,
               meta: str | Path | None = None, measure_out: str | Path | None = None
               ) -> tuple[Measurements, dict[str, tuple[float, float]], list[str]]:
    """The batch at ``path`` (module docstring): its measurements, the parameters it measured apart, and
    notes on what was read."""
    path = Path(path)
    notes: list[str] = []
    if path.is_file() and path.suffix.lower() == ".csv":
        return read_measurements(path, geometry=geometry, contours=contours), {}, notes
    if not (path.is_dir() and (path / "measurements.csv").exists()):
        from capsulekit.recordings import measure_file, write_tables

        if measure_out is None:
            raise DiagnosisError(f"{path} is a recording: say where to write its measurement")
        _, measured = measure_file(path, meta)
        write_tables(measured, measure_out)
        notes.append(f"measured {path} into {measure_out}")
        path = Path(measure_out)
    table = read_measurements(path / "measurements.csv", geometry=geometry,
                              contours=contours if contours is not None else path / "contours")
    known: dict[str, tuple[float, float]] = {}
    summary = path / "summary.json"
    if summary.exists():
        measured = json.loads(summary.read_text())
        walls = pixel_size_from_walls(measured)
        if walls is not None:
            known["pixel-size"] = walls
            notes.append(f"the channel walls in view give the pixel size's error ε = {walls[0]:.2g} ± {walls[1]:.2g}")
            separation = float(measured["walls"]["separation_um"])
            table = replace(table, capsules=[replace(c, walls_um=separation) for c in table.capsules])
    return table, known, notes
