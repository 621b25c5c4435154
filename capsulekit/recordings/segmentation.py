"""Finding capsules in frames: background, channel walls, each object's outer contour with sub-pixel
precision (kernels on plain arrays; :mod:`capsulekit.recordings.measure` runs them over a recording).

Frames are first turned so that the flow goes along increasing columns (:func:`oriented`). Pixel
coordinates are (row, column) with pixel centres on integers, as :func:`skimage.measure.find_contours`
gives them.

A capsule is found in the *contrast* image c = G_σ * (background − frame) (dark objects positive; the
polarity can be flipped or made absolute): the pixels where c, at half resolution, exceeds the
detection threshold, their holes filled, are one object each (:func:`detect_objects`); its outer contour
is the closed iso-line of c, at full resolution around the object, at a fraction (:data:`LEVEL_FRACTION`)
of the object's peak contrast (:func:`outer_contour`), which for a filled dark object is its edge. A capsule's membrane images as a dark band around a grey interior:
there the contour is moved inward onto the band's ridge, the membrane's mid-line
(:func:`membrane_ridge`), which no blur or threshold shifts.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from scipy.signal import find_peaks
from skimage.filters import apply_hysteresis_threshold
from skimage.measure import find_contours
from skimage.morphology import disk

from capsulekit._typing import Array

ORIENTATIONS = {
    "left-to-right": lambda a: a,
    "right-to-left": lambda a: a[..., ::-1],
    "top-to-bottom": lambda a: np.swapaxes(a, -1, -2),
    "bottom-to-top": lambda a: np.swapaxes(a, -1, -2)[..., ::-1],
}
"""flow_direction → the view of ``(..., rows, cols)`` frames in which the flow goes along +columns."""

POLARITIES = ("dark", "bright", "any")
"""Object polarities: darker than the background, brighter, or either (the absolute contrast)."""

LEVEL_FRACTION = 0.5
"""The contour's level as a fraction of the object's peak contrast: half of it, the edge of a blurred step."""

PEAK_PERCENTILE = 98.0
"""Percentile of the contrast inside an object taken as its peak (robust to single noisy pixels)."""

BAND_DROP = 0.6
"""Inward from the contour, a membrane band's contrast falls below this fraction of its ridge value."""

BAND_MAJORITY = 0.5
"""Fraction of contour points that must show a band for an object to be read as a membrane."""

WALL_PROMINENCE = 0.05
"""Least prominence of a wall (a dark line of the background's row profile), as a fraction of the
background's median grey level."""


def oriented(frames: np.ndarray, direction: str) -> np.ndarray:
    """A view of ``frames`` ``(..., rows, cols)`` with the flow along increasing columns."""
    return ORIENTATIONS[direction](frames)


def median_background(frames: np.ndarray, *, max_frames: int = 101) -> np.ndarray:
    """Per-pixel median over up to ``max_frames`` frames spread evenly over ``frames`` ``(n, rows, cols)``,
    shape ``(rows, cols)``, float32: the empty channel, where every pixel sees a moving capsule in fewer
    than half the frames."""
    pick = np.unique(np.linspace(0, len(frames) - 1, min(len(frames), max_frames)).round().astype(int))
    return np.asarray(np.median(frames[pick], axis=0), dtype=np.float32)


def find_walls(background: np.ndarray, width_px: float) -> tuple[float, float] | None:
    """Rows of the two channel walls: the pair of dark lines of the background's row profile whose
    separation is nearest ``width_px``, at sub-pixel rows (a parabola through each minimum); None when
    the profile has fewer than two dark lines."""
    profile = ndimage.gaussian_filter1d(background.astype(float).mean(axis=1), 1.0)
    minima, _ = find_peaks(-profile, prominence=max(WALL_PROMINENCE * float(np.median(np.abs(profile))), 1e-6))
    if len(minima) < 2:
        return None

    def refined(i: int) -> float:
        a, b, c = profile[i - 1], profile[i], profile[i + 1]
        den = a - 2 * b + c
        return float(i + (0.5 * (a - c) / den if den > 0 else 0.0))

    rows = [refined(int(i)) for i in minima]
    pairs = [(rows[i], rows[j]) for i in range(len(rows)) for j in range(i + 1, len(rows))]
    return min(pairs, key=lambda p: abs(p[1] - p[0] - width_px))


def difference(frame: np.ndarray, background: np.ndarray, polarity: str = "dark") -> np.ndarray:
    """background − frame as float32 ``(rows, cols)``, sign-flipped for bright objects (``polarity``
    ``bright``); unsmoothed."""
    diff = background.astype(np.float32) - frame.astype(np.float32)
    return -diff if polarity == "bright" else diff


def contrast_image(diff: np.ndarray, *, sigma: float = 1.0, polarity: str = "dark") -> np.ndarray:
    """c = G_σ * ``diff`` (:func:`difference`), its absolute value for ``polarity`` ``any``, float32;
    ``sigma`` [px] is the smoothing's standard deviation."""
    c = ndimage.gaussian_filter(diff, sigma, truncate=3.0)
    return np.abs(c) if polarity == "any" else c


def detection_image(diff: np.ndarray, polarity: str = "dark") -> np.ndarray:
    """The contrast at half resolution for finding objects: ``diff`` averaged over 2 × 2 pixel blocks (an
    odd last row or column dropped) and smoothed over 1 block, ``(rows // 2, cols // 2)``."""
    r, c = diff.shape[0] // 2 * 2, diff.shape[1] // 2 * 2
    coarse = 0.25 * (diff[0:r:2, 0:c:2] + diff[1:r:2, 0:c:2] + diff[0:r:2, 1:c:2] + diff[1:r:2, 1:c:2])
    return contrast_image(coarse, sigma=1.0, polarity=polarity)


def noise_level(contrast: Array) -> float:
    """Robust standard deviation (1.4826 × MAD) of contrast values ``(...)``, the objects a small part of
    them."""
    c = np.asarray(contrast, dtype=np.float32).ravel()
    return float(1.4826 * np.median(np.abs(c - np.median(c))))


@dataclass(frozen=True)
class Blob:
    """One connected object of a frame.

    Attributes
    ----------
    box
        Its bounding box ``(row0, row1, col0, col1)``, end-exclusive, in frame pixels.
    mask
        Its filled pixels within ``box``, bool.
    touches_edge
        Whether it reaches the first or last row or column of the frame.
    """

    box: tuple[int, int, int, int]
    mask: np.ndarray
    touches_edge: bool

    @property
    def area_px(self) -> int:
        return int(self.mask.sum())


def detect_objects(detection: Array, threshold: float, shape: tuple[int, int], *,
                   min_area: int = 20) -> list[Blob]:
    """Objects of the half-resolution ``detection`` image (:func:`detection_image`) of a frame of
    ``shape``: hysteresis thresholding (pixels above half the ``threshold`` connected to one above it),
    gaps up to 2 px closed, holes filled, objects under ``min_area`` frame px dropped. A faint membrane
    band broken by noise stays one object. Boxes and masks are returned in frame pixels."""
    mask = apply_hysteresis_threshold(detection, 0.5 * threshold, threshold)
    mask = ndimage.binary_closing(mask, structure=disk(1), border_value=0) | mask
    labels, _n = ndimage.label(mask)
    rows, cols = shape
    blobs: list[Blob] = []
    for k, box in enumerate(ndimage.find_objects(labels)):
        if box is None:
            continue
        inside = ndimage.binary_fill_holes(labels[box] == k + 1)
        if 4 * int(inside.sum()) < min_area:
            continue
        r0, r1, c0, c1 = 2 * box[0].start, 2 * box[0].stop, 2 * box[1].start, 2 * box[1].stop
        blobs.append(Blob(box=(r0, r1, c0, c1), mask=inside.repeat(2, axis=0).repeat(2, axis=1),
                          touches_edge=r0 == 0 or c0 == 0 or r1 >= rows - 1 or c1 >= cols - 1))
    return blobs


def _signed_area(contour: Array) -> float:
    x, y = contour[:, 1], contour[:, 0]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def outer_contour(contrast: Array, level: float) -> Array | None:
    """The closed iso-line of ``contrast`` at ``level`` enclosing the largest area, ``(k, 2)`` (row, col)
    without the repeated end point; None when no iso-line closes."""
    closed = [c[:-1] for c in find_contours(contrast, level) if len(c) > 3 and np.allclose(c[0], c[-1])]
    if not closed:
        return None
    return max(closed, key=lambda c: abs(_signed_area(c)))


def _outward_normals(contour: Array) -> Array:
    """Unit outward normals ``(k, 2)`` of the closed polygon (row, col) ``(k, 2)``."""
    tangent = np.roll(contour, -1, axis=0) - np.roll(contour, 1, axis=0)
    normal = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
    # ∮ (x − c)·n ds = 2A > 0 for the outward normal, whatever the polygon's orientation
    if np.einsum("ki,ki->", contour - contour.mean(axis=0), normal * np.linalg.norm(tangent, axis=1)[:, None]) < 0:
        normal = -normal
    return normal


def membrane_ridge(contrast: Array, contour: Array, *, reach: float = 12.0, smooth: int = 2) -> Array | None:
    """The contour moved inward onto the ridge of a membrane band, ``(k, 2)``; None when the object is
    filled (no band: the contrast does not fall back inward of its maximum at most contour points).

    Along each point's inward normal, up to ``reach`` px, the contrast's maximum is located to sub-pixel
    precision (a parabola through the samples around it). Where no band shows, or the shift is off the
    object's median shift by more than 3 robust deviations (at a sharp rim, where the bands of both
    sides merge), the median shift is taken instead. The inward shifts are averaged over
    ``2 smooth + 1`` neighbouring points, so that pixel noise does not roughen the contour.
    """
    normal = _outward_normals(contour)
    step = 0.5
    s = np.arange(-2.0, reach + step, step)
    where = contour[:, None, :] - s[None, :, None] * normal[:, None, :]
    values = ndimage.map_coordinates(contrast, where.reshape(-1, 2).T, order=1, mode="nearest")
    values = values.reshape(len(contour), len(s))
    top = np.argmax(values, axis=1)
    peak = values[np.arange(len(contour)), top]
    after = np.where(np.arange(len(s))[None, :] > top[:, None], values, np.inf).min(axis=1)
    band = after < BAND_DROP * peak
    if band.mean() < BAND_MAJORITY:
        return None
    i = np.clip(top, 1, len(s) - 2)
    a, b, c = (values[np.arange(len(contour)), i + d] for d in (-1, 0, 1))
    den = a - 2 * b + c
    shift = s[i] + step * np.where(den < 0, 0.5 * (a - c) / np.where(den < 0, den, -1.0), 0.0)
    typical = np.median(shift[band])
    spread = max(3.0 * 1.4826 * float(np.median(np.abs(shift[band] - typical))), 0.5)
    shift = np.where(band & (np.abs(shift - typical) <= spread), shift, typical)
    if smooth:
        kernel = np.ones(2 * smooth + 1) / (2 * smooth + 1)
        shift = np.convolve(np.concatenate([shift[-smooth:], shift, shift[:smooth]]), kernel, mode="valid")
    return contour - shift[:, None] * normal


CONTOUR_SPACING = 0.5
"""Arc-length spacing of a smoothed contour's points [px]."""


def smooth_contour(contour: Array, sigma: float = 2.0) -> Array:
    """The closed polygon ``(k, 2)`` resampled every :data:`CONTOUR_SPACING` px of arc length and its
    coordinates smoothed along it by a Gaussian of ``sigma`` px (periodic): pixel noise would otherwise
    roughen it and lengthen its perimeter. Shifts it by about σ² κ / 2 (κ the curvature), below 0.05 px
    where its radius of curvature exceeds 40 px."""
    closed = np.vstack([contour, contour[:1]])
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(closed, axis=0), axis=1))])
    t = np.arange(0.0, arc[-1], CONTOUR_SPACING)
    points = np.stack([np.interp(t, arc, closed[:, k]) for k in range(2)], axis=1)
    return ndimage.gaussian_filter1d(points, sigma / CONTOUR_SPACING, axis=0, mode="wrap")
