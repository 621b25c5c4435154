"""Recorded capsules in: the measurements table of the inverse analysis, checked row by row.

One row per capsule, units in the column names (the recordings pipeline writes the same table):

============================  =====================================================================
column                        meaning
============================  =====================================================================
``capsule``                   identifier (text)
``channel``                   ``square``, ``rectangular`` or ``circular`` (else ``geometry=``)
``ell_um``                    ℓ [µm]: half-side of a square channel, radius of a tube; or
``width_um``, ``depth_um``    W and h [µm]: then ℓ = √(W h)/2, as the paper did (§II C)
``L_um``                      total length L [µm]
``Lp_um`` or ``La_um``        parachute depth L_p, or axial length L_a (L_p = L − L_a) [µm]
``a_app_um`` or ``S_um2``     apparent radius, or profile area S (a_app = (3 ℓ S / 2π)^{1/3}, eq. 2)
``perimeter_um``              profile perimeter P [µm] (optional: gives Λ = P/(2π a), eq. 14)
``vo_mm_s``                   capsule (centroid) velocity v_o [mm/s]
``mu_Pa_s``                   carrier viscosity μ [Pa·s]
``flow_rate_ul_min``          optional flow rate Q [µL/min]: then V = Q / (W h) (π ℓ² in a tube)
``<column>_err``              optional one standard deviation of ``<column>``, same units
============================  =====================================================================

A recorded contour per capsule (``<capsule>.csv`` with columns ``z_um,y_um`` in a contours folder: z
along the flow, y across in the image plane, y = 0 on the channel axis) may come beside the table.

A problem of one row (a missing or non-numeric value, a negative length, L_p > L, a contour wider than
the channel) rejects that row only, with a :class:`RejectedRow` naming the row and the column; a
problem of the table (a required column missing, an unreadable file) raises :class:`MeasurementError`.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from capsulekit._typing import Array
from capsulekit.errors import CapsulekitError

CHANNELS = ("square", "rectangular", "circular")

DEFAULT_ERRORS = {"L_um": ("relative", 0.02), "Lp_um": ("absolute_ell", 0.02), "La_um": ("relative", 0.02),
                  "a_app_um": ("relative", 0.01), "S_um2": ("relative", 0.03),
                  "perimeter_um": ("relative", 0.02), "vo_mm_s": ("relative", 0.02),
                  "mu_Pa_s": ("relative", 0.02), "flow_rate_ul_min": ("relative", 0.03)}
"""One standard deviation assumed where the table has no ``*_err`` column: the paper's 2 % on L (§III
F), 0.02ℓ on L_p (less than half its 0.05ℓ "no parachute" threshold), 1 % on a_app (its ±2 %
perturbations as two standard deviations), 2 % on P, v_o and μ, 3 % on a syringe pump's Q."""


class MeasurementError(CapsulekitError, ValueError):
    """A measurements table that cannot be read at all (a missing column, an unreadable file)."""


@dataclass(frozen=True)
class RejectedRow:
    """A row left out of the analysis, and why (the rest of the batch goes on)."""

    row: int
    capsule: str
    column: str
    message: str

    def __str__(self) -> str:
        return f"row {self.row} (capsule {self.capsule}), column {self.column}: {self.message}"


@dataclass(frozen=True)
class Capsule:
    """One recorded capsule, its observables over ℓ (the charts' units).

    Attributes
    ----------
    capsule, row
        Its identifier and its row in the table (1 = first data row).
    channel
        ``square``, ``rectangular`` or ``circular``.
    ell_um
        ℓ [µm]; ``width_um``, ``depth_um`` the section [µm] (2ℓ each for a square channel, NaN for a tube).
    observed, error
        Dimensionless observables and their standard deviations: ``L``, ``Lp``, ``a_app``, and where
        measured ``perimeter``, ``vo_over_V`` (when the flow rate is known).
    vo_m_s, mu_Pa_s, mean_velocity_m_s
        v_o [m/s], μ [Pa·s], and V [m/s] from the flow rate (NaN without one); ``relative_error`` their
        relative standard deviations by name (``vo``, ``mu``, ``V``).
    contour
        The recorded contour over ℓ, ``(k, 2)`` (z, y), or None.
    notes
        What was assumed or derived (e.g. ℓ = √(W h)/2).
    walls_um
        The separation of the channel's side walls in the recording [µm, at its declared pixel size]: the
        channel's width measured on the capsule's own scale (NaN when no walls were in view).
    """

    capsule: str
    row: int
    channel: str
    ell_um: float
    width_um: float
    depth_um: float
    observed: dict[str, float]
    error: dict[str, float]
    vo_m_s: float
    mu_Pa_s: float
    mean_velocity_m_s: float
    relative_error: dict[str, float]
    contour: Array | None = None
    notes: tuple[str, ...] = ()
    walls_um: float = math.nan

    @property
    def has_flow_rate(self) -> bool:
        return not math.isnan(self.mean_velocity_m_s)


@dataclass(frozen=True)
class Measurements:
    """A batch: the capsules read, and the rows left out with their reasons."""

    capsules: list[Capsule]
    rejected: list[RejectedRow] = field(default_factory=list)
    source: str = ""

    def __len__(self) -> int:
        return len(self.capsules)


def read_measurements(source: str | Path | Mapping[str, Iterable] | Any, *, geometry: str | None = None,
                      contours: str | Path | None = None) -> Measurements:
    """Read a measurements table (module docstring).

    Parameters
    ----------
    source
        A CSV file; or the columns as a mapping (name → sequence), a numpy structured array, or a
        pandas DataFrame (read through its ``columns``; pandas is not needed otherwise).
    geometry
        The channel of every row without a ``channel`` column: ``square``, ``rectangular`` or
        ``circular``.
    contours
        A folder holding ``<capsule>.csv`` contours (``z_um,y_um``); capsules without one are fitted on
        their scalar observables.

    Raises
    ------
    MeasurementError
        The file cannot be read, or a required column is missing.
    """
    if geometry is not None and geometry not in CHANNELS:
        raise MeasurementError(f"unknown geometry {geometry!r}; use one of {', '.join(CHANNELS)}")
    columns, name = _columns(source)
    _require(columns, geometry)
    n = len(columns["capsule"])
    capsules, rejected = [], []
    folder = Path(contours) if contours is not None else None
    if folder is not None and not folder.is_dir():
        raise MeasurementError(f"contours folder {folder} does not exist")
    for r in range(n):
        row = {k: v[r] for k, v in columns.items()}
        try:
            capsules.append(_capsule(row, r + 1, geometry, folder))
        except _RowError as err:
            rejected.append(RejectedRow(r + 1, str(row.get("capsule", "?")).strip(), err.column, err.message))
    ids = [c.capsule for c in capsules]
    for c in list(capsules):
        if ids.count(c.capsule) > 1:
            capsules.remove(c)
            rejected.append(RejectedRow(c.row, c.capsule, "capsule", "this identifier appears more than once"))
    return Measurements(capsules, sorted(rejected, key=lambda x: x.row), name)


class _RowError(Exception):
    def __init__(self, column: str, message: str) -> None:
        super().__init__(message)
        self.column, self.message = column, message


def _columns(source) -> tuple[dict[str, list], str]:
    if isinstance(source, (str, Path)):
        path = Path(source)
        try:
            with open(path, newline="", encoding="utf-8-sig") as handle:
                reader = csv.DictReader(handle)
                rows = list(reader)
                fields = reader.fieldnames or []
        except (OSError, UnicodeDecodeError, csv.Error) as err:
            raise MeasurementError(f"cannot read the measurements file {path}: {err}") from None
        if not fields:
            raise MeasurementError(f"{path} is empty: a CSV with a header row is expected")
        return {f.strip(): [row[f] for row in rows] for f in fields}, str(path)
    if isinstance(source, np.ndarray) and source.dtype.names:
        return {n: list(source[n]) for n in source.dtype.names}, "structured array"
    if hasattr(source, "columns") and hasattr(source, "__getitem__"):  # a DataFrame, duck-typed
        return {str(c): list(source[c]) for c in source.columns}, "data frame"
    if isinstance(source, Mapping):
        cols = {str(k): list(v) for k, v in source.items()}
        lengths = {len(v) for v in cols.values()}
        if len(lengths) > 1:
            raise MeasurementError(f"the columns have different lengths: {sorted(lengths)}")
        return cols, "mapping"
    raise MeasurementError(f"cannot read measurements from a {type(source).__name__}: give a CSV path, a mapping "
                           "of columns, a structured array or a data frame")


def _require(columns: dict, geometry: str | None) -> None:
    need = [("capsule",), ("L_um",), ("Lp_um", "La_um"), ("a_app_um", "S_um2"), ("vo_mm_s",), ("mu_Pa_s",),
            ("ell_um", "width_um")]
    if "width_um" in columns and "ell_um" not in columns:
        need.append(("depth_um",))
    if geometry is None:
        need.append(("channel",))
    missing = [" or ".join(names) for names in need if not any(n in columns for n in names)]
    if missing:
        hint = " (or pass the geometry: --geometry square|rectangular|circular)" if "channel" in missing else ""
        raise MeasurementError(f"missing column{'s' if len(missing) > 1 else ''}: {', '.join(missing)}{hint}; "
                               f"the table has {', '.join(sorted(columns)) or 'no columns'}")


def _value(row: dict, column: str, *, required: bool = True, positive: bool = True) -> float:
    raw = row.get(column)
    if raw is None or (isinstance(raw, str) and not raw.strip()):
        if required:
            raise _RowError(column, "no value")
        return math.nan
    try:
        value = float(raw)
    except (TypeError, ValueError):
        raise _RowError(column, f"{raw!r} is not a number") from None
    if math.isnan(value):
        if required:
            raise _RowError(column, "NaN")
        return math.nan
    if not math.isfinite(value) or value < 0 or (positive and value == 0):
        raise _RowError(column, f"{value:g} must be {'positive' if positive else 'non-negative'} and finite")
    return value


def _sigma(row: dict, column: str, value: float, ell: float) -> float:
    """The standard deviation of ``column``: its ``_err`` column, else :data:`DEFAULT_ERRORS`."""
    given = _value(row, f"{column}_err", required=False, positive=False)
    if not math.isnan(given):
        return given
    kind, size = DEFAULT_ERRORS[column]
    return size * ell if kind == "absolute_ell" else size * value


def _capsule(row: dict, index: int, geometry: str | None, contours: Path | None) -> Capsule:
    name = str(row.get("capsule", "")).strip()
    if not name:
        raise _RowError("capsule", "no identifier")
    channel = str(row.get("channel") or "").strip().lower() or geometry
    if channel not in CHANNELS:
        raise _RowError("channel", f"{channel!r} is not one of {', '.join(CHANNELS)}")
    if geometry is not None and channel != geometry:
        raise _RowError("channel", f"{channel} contradicts the geometry given ({geometry})")
    notes = []
    ell = _value(row, "ell_um", required=False)
    width = _value(row, "width_um", required=math.isnan(ell))
    depth = _value(row, "depth_um", required=math.isnan(ell))
    if math.isnan(ell):
        ell = math.sqrt(width * depth) / 2.0
        if channel == "circular":
            raise _RowError("ell_um", "a circular channel needs its radius as ell_um, not width and depth")
        notes.append(f"ℓ = √(W h)/2 = {ell:.4g} µm from W {width:g} µm and h {depth:g} µm (as the paper did)")
    elif not math.isnan(width) and not math.isnan(depth) and abs(math.sqrt(width * depth) / 2 - ell) > 1e-3 * ell:
        raise _RowError("ell_um", f"{ell:g} µm contradicts √(W h)/2 = {math.sqrt(width * depth) / 2:.4g} µm")
    if channel == "square" and math.isnan(width):
        width = depth = 2.0 * ell
    L = _value(row, "L_um")
    if "Lp_um" in row and not _blank(row["Lp_um"]):
        Lp = _value(row, "Lp_um", positive=False)
        s_Lp = _sigma(row, "Lp_um", Lp, ell)
    else:
        La = _value(row, "La_um")
        Lp = max(L - La, 0.0)
        s_Lp = math.hypot(_sigma(row, "La_um", La, ell), _sigma(row, "L_um", L, ell))
        notes.append("L_p = L − L_a")
    if Lp > L:
        raise _RowError("Lp_um", f"the parachute depth {Lp:g} µm exceeds the length L {L:g} µm")
    if "a_app_um" in row and not _blank(row["a_app_um"]):
        a_app = _value(row, "a_app_um")
        s_a = _sigma(row, "a_app_um", a_app, ell)
    else:
        S = _value(row, "S_um2")
        a_app = (3.0 * ell * S / (2.0 * math.pi)) ** (1.0 / 3.0)
        s_a = a_app * _sigma(row, "S_um2", S, ell) / (3.0 * S)
        notes.append("a_app = (3 ℓ S / 2π)^(1/3) from S")
    observed = {"L": L / ell, "Lp": Lp / ell, "a_app": a_app / ell}
    error = {"L": _sigma(row, "L_um", L, ell) / ell, "Lp": s_Lp / ell, "a_app": s_a / ell}
    P = _value(row, "perimeter_um", required=False)
    if not math.isnan(P):
        observed["perimeter"], error["perimeter"] = P / ell, _sigma(row, "perimeter_um", P, ell) / ell
    vo = _value(row, "vo_mm_s") * 1e-3
    mu = _value(row, "mu_Pa_s")
    relative = {"vo": _sigma(row, "vo_mm_s", vo * 1e3, ell) / (vo * 1e3), "mu": _sigma(row, "mu_Pa_s", mu, ell) / mu}
    Q = _value(row, "flow_rate_ul_min", required=False)
    V = math.nan
    if not math.isnan(Q):
        section = math.pi * ell**2 if channel == "circular" else width * depth  # µm²
        V = Q * 1e-9 / 60.0 / (section * 1e-12)
        relative["V"] = _sigma(row, "flow_rate_ul_min", Q, ell) / Q
        observed["vo_over_V"] = vo / V
        error["vo_over_V"] = observed["vo_over_V"] * math.hypot(relative["vo"], relative["V"])
    contour = _contour(contours, name, ell, channel, width) if contours is not None else None
    return Capsule(name, index, channel, ell, width, depth, observed, error, vo, mu, V, relative, contour, tuple(notes))


def _blank(raw) -> bool:
    return raw is None or (isinstance(raw, str) and not raw.strip()) or (isinstance(raw, float) and math.isnan(raw))


def _contour(folder: Path, name: str, ell: float, channel: str, width: float) -> Array | None:
    path = folder / f"{name}.csv"
    if not path.exists():
        return None
    try:
        data = np.genfromtxt(path, delimiter=",", names=True)
        zy = np.column_stack([data["z_um"], data["y_um"]]).astype(float)
    except (ValueError, OSError, KeyError) as err:
        raise _RowError("contour", f"{path} is not a z_um,y_um CSV: {err}") from None
    if len(zy) < 8 or not np.isfinite(zy).all():
        raise _RowError("contour", f"{path} needs at least 8 finite points")
    half = ell if channel == "circular" else width / 2.0
    if np.abs(zy[:, 1]).max() > 1.02 * half:
        raise _RowError("contour", f"the contour reaches |y| = {np.abs(zy[:, 1]).max():.4g} µm, wider than the "
                                   f"channel's half-width {half:.4g} µm (is y measured from the channel axis?)")
    return zy / ell
