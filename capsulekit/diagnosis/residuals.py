"""Where a recorded contour leaves the simulated one: the signed normal offset along the profile, by region.

The reference is the chart's steady mid-plane profile at the capsule's fit (a/ℓ, Ca): a closed polygon
(z, y) over ℓ from its front tip, counter-clockwise, its area centroid at z = 0
(:meth:`capsulekit.charts.Chart.profile`). It is resampled to :data:`STATIONS` stations equally spaced in
arc length, so that station k sits at the same fraction of the perimeter on every capsule and a batch's
offsets can be averaged station by station. At each station the offset is the signed distance from the
station to the nearest point of the recorded contour (also centred on its area centroid), positive where
the recording lies outside the simulation, in units of ℓ.

Each station belongs to one region of the profile, named from the outward normal n of the reference,
mirrored onto the upper half (n_y taken along the station's side of the axis), and its angle φ from the
flow direction +z:

- ``front tip`` φ < 30°; ``shoulders`` 30°–70°; ``flanks`` 70°–110°; behind them the rear (φ > 110°);
- on each half the rear's rearmost station is the **rim**; when it lies off the axis (a parachute: its
  distance from the axis above :data:`DIMPLE_RIM_FRACTION` of the half-width), the rear stations between
  it and the axis form the ``rear dimple`` and the others the ``rear rim``; with a convex rear the whole
  rear is ``rear rim``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from capsulekit._typing import Array
from capsulekit.charts.cases import resample_closed
from capsulekit.charts.chart import area_centroid_z

STATIONS = 64
"""Stations along the reference profile (the whole loop), equally spaced in arc length."""

REGIONS = ("front tip", "shoulders", "flanks", "rear rim", "rear dimple")
"""The regions of a profile, front to rear (module docstring)."""

REGION_ANGLES_DEG = (30.0, 70.0, 110.0)
"""Normal angles from +z that end the front tip, the shoulders and the flanks [degrees]."""

DIMPLE_RIM_FRACTION = 0.05
"""A rear rim further from the axis than this fraction of the profile's half-width makes a dimple."""


def centred(profile: Array) -> Array:
    """``profile`` ``(k, 2)`` shifted along z so that its area centroid is at z = 0."""
    out = np.array(profile, dtype=float)
    out[:, 0] -= area_centroid_z(out)
    return out


def stations(profile: Array, count: int = STATIONS) -> Array:
    """``count`` stations of a closed profile, equally spaced in arc length from its front tip
    counter-clockwise, its area centroid at z = 0: ``(count, 2)``."""
    return centred(resample_closed(np.asarray(profile, dtype=float), count))


def outward_normals(polygon: Array) -> Array:
    """Unit outward normals ``(k, 2)`` at the vertices of a counter-clockwise closed polygon (z, y):
    the central-difference tangent turned clockwise."""
    tangent = np.roll(polygon, -1, axis=0) - np.roll(polygon, 1, axis=0)
    normal = np.column_stack([tangent[:, 1], -tangent[:, 0]])
    return normal / np.linalg.norm(normal, axis=1)[:, None]


def curvature(polygon: Array) -> Array:
    """Signed curvature ``(k,)`` at the vertices of a closed counter-clockwise polygon sampled equally in arc
    length (:func:`stations`): positive where convex, in the inverse units of the polygon's. Second
    differences: stations resampled from a polygon of n times as many vertices lie on its chords, which
    errs by about κ/(4n²) (0.4 % of κ for the 64 stations of a 256-point chart profile), and the
    differences themselves by (hκ)²/4 over the station spacing h (0.2 % on a sphere at 64 stations)."""
    step = np.linalg.norm(np.roll(polygon, -1, axis=0) - polygon, axis=1).mean()
    first = (np.roll(polygon, -1, axis=0) - np.roll(polygon, 1, axis=0)) / (2 * step)
    second = (np.roll(polygon, -1, axis=0) - 2 * polygon + np.roll(polygon, 1, axis=0)) / step**2
    cross = first[:, 0] * second[:, 1] - first[:, 1] * second[:, 0]
    return cross / np.linalg.norm(first, axis=1) ** 3


def normal_offsets(recorded: Array, reference: Array) -> Array:
    """Signed distance ``(k,)`` from each vertex of ``reference`` ``(k, 2)`` to the nearest point of the
    closed polygon ``recorded`` ``(m, 2)``: positive where ``recorded`` lies outside ``reference``
    (along its outward normal). Both in the same frame and units."""
    a = np.asarray(recorded, dtype=float)
    b = np.roll(a, -1, axis=0)
    edge = b - a
    length2 = np.maximum(np.einsum("md,md->m", edge, edge), 1e-300)
    p = np.asarray(reference, dtype=float)[:, None, :]
    t = np.clip(np.einsum("kmd,md->km", p - a[None], edge) / length2, 0.0, 1.0)
    nearest = a[None] + t[..., None] * edge[None]
    gap = nearest - p
    distance2 = np.einsum("kmd,kmd->km", gap, gap)
    best = np.argmin(distance2, axis=1)
    vector = gap[np.arange(len(p)), best]
    side = np.sign(np.einsum("kd,kd->k", vector, outward_normals(np.asarray(reference, dtype=float))))
    return side * np.sqrt(distance2[np.arange(len(p)), best])


def profile_regions(reference: Array) -> np.ndarray:
    """The region (index into :data:`REGIONS`) of each vertex of a counter-clockwise profile (z, y)
    ``(k, 2)`` (module docstring): ``(k,)`` int."""
    points = np.asarray(reference, dtype=float)
    normal = outward_normals(points)
    side = np.where(points[:, 1] >= 0.0, 1.0, -1.0)
    angle = np.degrees(np.arctan2(normal[:, 1] * side, normal[:, 0]))
    region = np.digitize(np.abs(angle), REGION_ANGLES_DEG)  # 0 tip, 1 shoulders, 2 flanks, 3 rear
    half_width = float(np.max(np.abs(points[:, 1])))
    for this_side in (1.0, -1.0):
        rear = np.flatnonzero((region == 3) & (side == this_side))
        if not rear.size:
            continue
        rim = rear[np.argmin(points[rear, 0])]
        rim_distance = abs(points[rim, 1])
        if rim_distance > DIMPLE_RIM_FRACTION * half_width:
            region[rear[np.abs(points[rear, 1]) < rim_distance]] = 4
    return region


@dataclass(frozen=True, eq=False)
class ContourResidual:
    """The offsets of one recorded contour from its fitted simulated profile.

    Attributes
    ----------
    capsule
        The capsule's identifier.
    reference
        The simulated profile's stations ``(STATIONS, 2)`` (z, y) over ℓ, area centroid at z = 0.
    offsets
        Signed normal offset of the recording at each station ``(STATIONS,)`` over ℓ, positive outside.
    regions
        Each station's region, an index into :data:`REGIONS`, ``(STATIONS,)``.
    """

    capsule: str
    reference: Array
    offsets: Array
    regions: Array

    def region_means(self) -> dict[str, float]:
        """The mean offset of each region present, over ℓ."""
        return {name: float(self.offsets[self.regions == k].mean())
                for k, name in enumerate(REGIONS) if np.any(self.regions == k)}

    @property
    def rms(self) -> float:
        """Root-mean-square offset over ℓ."""
        return float(math.sqrt(np.mean(self.offsets**2)))


def contour_residual(capsule: str, recorded: Array, simulated: Array) -> ContourResidual:
    """The :class:`ContourResidual` of a recorded contour ``(m, 2)`` from a simulated profile ``(k, 2)``,
    both (z, y) over ℓ; each is centred on its own area centroid first (the microscope's frame)."""
    reference = stations(simulated)
    return ContourResidual(capsule, reference, normal_offsets(centred(recorded), reference),
                           profile_regions(reference))
