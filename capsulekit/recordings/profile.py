"""Observables of one measured contour and the mean contour of a capsule (kernels on plain arrays).

A contour is a closed polygon ``(k, 2)`` in (z, y) [µm]: z along the flow (downstream positive), y
across the channel in the image plane (y = 0 on the channel axis, positive towards the image's top).
The observables are physics.md §5's, as the paper measured them on the images (§II E, Fig. 1b).
"""

from __future__ import annotations

import numpy as np

from capsulekit._typing import Array
from capsulekit.observables import axis_crossings

QUANTITIES = ("L", "La", "Lp", "S", "a_app", "perimeter")
"""What :func:`contour_measures` returns besides the centroid, in that order."""


def contour_measures(zy: Array, ell: float) -> dict[str, float]:
    """L, L_a, L_p, S, a_app, P and the area centroid (z_c, y_c) of a closed contour ``(k, 2)`` (z, y).

    L is the extent along z; L_a the distance between the outermost crossings of the axis y = 0 and
    L_p = L − L_a (NaN both when the contour crosses the axis fewer than twice); S the enclosed area,
    a_app = (3 ℓ S / 2π)^(1/3) (paper eq. 2) with ``ell`` = ℓ; P the perimeter. Lengths in the
    contour's unit (µm), S in its square.
    """
    z, y = zy[:, 0], zy[:, 1]
    z2, y2 = np.roll(z, -1), np.roll(y, -1)
    cross = z * y2 - z2 * y
    signed = 0.5 * float(cross.sum())
    area = abs(signed)
    zc = float(((z + z2) * cross).sum() / (6.0 * signed))
    yc = float(((y + y2) * cross).sum() / (6.0 * signed))
    on_axis = axis_crossings(zy)
    L = float(z.max() - z.min())
    La = float(on_axis.max() - on_axis.min()) if len(on_axis) >= 2 else float("nan")
    return {"L": L, "La": La, "Lp": L - La, "S": area,
            "a_app": float((3.0 * ell * area / (2.0 * np.pi)) ** (1.0 / 3.0)),
            "perimeter": float(np.hypot(z2 - z, y2 - y).sum()), "zc": zc, "yc": yc}


def resampled(zy: Array, samples: int = 256) -> Array:
    """The contour ``(k, 2)`` as ``samples`` points equally spaced in arc length, counter-clockwise in
    (z, y), from its most downstream crossing of the axis y = 0 (its most downstream point if it never
    crosses), shape ``(samples, 2)``: points of different frames at the same index correspond."""
    if 0.5 * float(np.dot(zy[:, 0], np.roll(zy[:, 1], -1)) - np.dot(zy[:, 1], np.roll(zy[:, 0], -1))) < 0:
        zy = zy[::-1]
    z, y = zy[:, 0], zy[:, 1]
    y2 = np.roll(y, -1)
    cross = np.flatnonzero((y <= 0) & (y2 > 0))  # upward crossings: on the front for a CCW contour
    if len(cross):
        i = cross[np.argmax(z[cross])]
        s = -y[i] / (y2[i] - y[i])
        start = zy[i] + s * (np.roll(zy, -1, axis=0)[i] - zy[i])
        zy = np.vstack([start, np.roll(zy, -(i + 1), axis=0)])
    else:
        zy = np.roll(zy, -int(np.argmax(z)), axis=0)
    closed = np.vstack([zy, zy[:1]])
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(closed, axis=0), axis=1))])
    t = np.linspace(0.0, arc[-1], samples, endpoint=False)
    return np.stack([np.interp(t, arc, closed[:, k]) for k in range(2)], axis=1)


def mean_contour(contours: list[Array], samples: int = 256) -> Array:
    """The point-wise mean of contours ``(k_i, 2)`` each taken relative to its own area centroid in z
    (y stays axis-centred), then re-centred on the mean's area centroid in z, shape ``(samples, 2)``."""
    shifted = []
    for zy in contours:
        zc = contour_measures(zy, 1.0)["zc"]
        shifted.append(resampled(zy - np.array([zc, 0.0]), samples))
    mean = np.mean(shifted, axis=0)
    return mean - np.array([contour_measures(mean, 1.0)["zc"], 0.0])
