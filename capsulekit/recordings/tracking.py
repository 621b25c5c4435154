"""Following capsules from frame to frame and their velocity (kernels on plain arrays)."""

from __future__ import annotations

import numpy as np

from capsulekit._typing import Array

MAX_GAP = 2
"""Frames a track may miss (a rejected or undetected frame) and still continue."""


def link(positions: list[Array], sizes: list[Array], *, max_jump: float) -> list[list[tuple[int, int]]]:
    """Tracks through detections: ``positions[f]`` ``(n_f, 2)`` the (z, y) centres in frame f and
    ``sizes[f]`` ``(n_f,)`` their lengths, same unit.

    A track with two or more points predicts its next position at its last velocity and takes the nearest
    detection within half a capsule length (at least ``max_jump``/20) of it; a track with one point takes
    the nearest detection at most ``max_jump`` downstream and less than half a length upstream, at a
    y within a length. Tracks are served leading capsule first; a detection no track takes starts one,
    and a track ends after :data:`MAX_GAP` frames without a detection. Returns each track as its
    ``(frame, detection index)`` pairs.
    """
    tracks: list[list[tuple[int, int]]] = []
    active: list[int] = []
    for f, (pos, size) in enumerate(zip(positions, sizes, strict=True)):
        free = np.ones(len(pos), dtype=bool)
        active = [t for t in active if f - tracks[t][-1][0] <= MAX_GAP + 1]
        for t in sorted(active, key=lambda t: -positions[tracks[t][-1][0]][tracks[t][-1][1]][0]):
            f1, i1 = tracks[t][-1]
            last, length = positions[f1][i1], sizes[f1][i1]
            if not free.any():
                break
            cand = np.flatnonzero(free & (np.abs(pos[:, 1] - last[1]) < max(length, 1e-9)))
            if len(tracks[t]) >= 2:
                f0, i0 = tracks[t][-2]
                predicted = last[0] + (last[0] - positions[f0][i0][0]) * (f - f1) / (f1 - f0)
                gap = np.abs(pos[cand, 0] - predicted)
                cand, gap = cand[gap < max(0.5 * length, max_jump / 20)], gap[gap < max(0.5 * length, max_jump / 20)]
            else:
                dz = pos[cand, 0] - last[0]
                keep = (dz > -0.5 * length) & (dz < max_jump)
                cand, gap = cand[keep], np.abs(dz[keep])
            if len(cand):
                j = int(cand[int(np.argmin(gap))])
                tracks[t].append((f, j))
                free[j] = False
        for new in np.flatnonzero(free):
            tracks.append([(f, int(new))])
            active.append(len(tracks) - 1)
    return tracks


def velocity(times: Array, z: Array) -> tuple[float, float]:
    """Least-squares slope of z(t) and its standard error, from ``times`` and ``z`` ``(n,)``; NaN error
    for two points and (NaN, NaN) for fewer."""
    if len(times) < 2:
        return float("nan"), float("nan")
    A = np.stack([times - times.mean(), np.ones_like(times)], axis=1)
    (slope, _), *_ = np.linalg.lstsq(A, z, rcond=None)
    if len(times) < 3:
        return float(slope), float("nan")
    residual = z - A @ np.array([slope, z.mean()])
    se = np.sqrt(residual @ residual / (len(times) - 2) / np.sum((times - times.mean()) ** 2))
    return float(slope), float(se)
