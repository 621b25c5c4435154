"""What a run hands its outputs: snapshots of the membrane at a save interval.

A :class:`Snapshot` is the state of the capsule at one time with everything the outputs show
(physics.md §2 and §5): per element the principal stretches λ1 ≥ λ2, tensions τ1, τ2, the isotropic
tension (τ1 + τ2)/2 and the buckling map (the smaller tension negative: without bending stiffness
the membrane wrinkles there, paper §III C); per node the membrane load q; and the profile
observables. Units are those of the run: lengths over ℓ (over a in simple shear), tensions over
G_s, the load over G_s/ℓ, velocities over V (over γ̇a), times over ℓ/V (over 1/γ̇).

An output is a :class:`SnapshotSink` (VTK series, rerun recording, figures): ``start`` once with
the run's description and the channel boundary, ``write`` each snapshot in time order, ``close`` at
the end. :class:`SnapshotRecorder` turns a run's progress callback into snapshots.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from capsulekit._typing import Array, BoolArray
from capsulekit.errors import MeshError, ParameterError
from capsulekit.fem.membrane import membrane_state
from capsulekit.flow import CapsuleFlow, centroid_velocity
from capsulekit.geometry.channels import Channel
from capsulekit.geometry.mesh import SurfaceMesh
from capsulekit.observables import mid_plane_profile, profile_observables, taylor_deformation

log = logging.getLogger(__name__)


@dataclass(frozen=True, eq=False)
class Snapshot:
    """The capsule at one time.

    Attributes
    ----------
    time
        t [ℓ/V] (1/γ̇ in shear).
    mesh
        Capsule surface in the integration frame (capsule centroid frame in channels).
    stretches, tensions
        Principal stretches (λ1, λ2) and tensions (τ1, τ2) per element, shape ``(m, 2)``.
    load
        Membrane load q per node [G_s/ℓ], shape ``(n, 3)``.
    observables
        ``L``, ``Lp``, ``La``, ``a_app``, ``perimeter``, ``Lambda`` of the mid-plane profile (absent
        when the plane misses the shape), ``vo_over_V``, ``area`` (over 4πa²), ``volume_drift``, and
        ``D12``, ``angle_deg`` in simple shear.
    """

    time: float
    mesh: SurfaceMesh
    stretches: Array
    tensions: Array
    load: Array
    observables: dict[str, float] = field(default_factory=dict)

    @property
    def isotropic_tension(self) -> Array:
        """(τ1 + τ2)/2 per element [G_s]."""
        return self.tensions.mean(axis=1)

    @property
    def compressed(self) -> BoolArray:
        """Buckling map: True where the smaller principal tension is negative, shape ``(m,)``."""
        return self.tensions.min(axis=1) < 0.0

    def cell_data(self) -> dict[str, Array]:
        """Per-element arrays under the names every output uses (``compressed`` as 0/1 uint8)."""
        return {
            "lambda1": self.stretches[:, 0], "lambda2": self.stretches[:, 1],
            "tension1": self.tensions[:, 0], "tension2": self.tensions[:, 1],
            "isotropic_tension": self.isotropic_tension,
            "compressed": self.compressed.astype(np.uint8),
        }

    def point_data(self) -> dict[str, Array]:
        """Per-node arrays: the membrane load ``load`` (n, 3)."""
        return {"load": self.load}

    def profile(self) -> Array | None:
        """Mid-plane (x = 0) profile as a closed (z, y) polygon ``(k, 2)``, None if the plane misses."""
        try:
            return mid_plane_profile(self.mesh)
        except MeshError:
            return None


def take_snapshot(flow: CapsuleFlow, time: float, mesh: SurfaceMesh, *, size_ratio: float,
                  initial_volume: float, off_axis: bool = False) -> Snapshot:
    """The :class:`Snapshot` of ``mesh`` at ``time`` (one velocity evaluation, for v_o).

    Parameters
    ----------
    flow
        The run's velocity callable (law, reference configuration, flow).
    time, mesh
        Current time and shape.
    size_ratio
        a/ℓ (1 in shear), for Λ and the area over 4πa².
    initial_volume
        Volume at the start of the run, for the volume drift.
    off_axis
        Measure L_a along the capsule's own axis (:func:`capsulekit.observables.profile_observables`).
    """
    state = membrane_state(flow.law, flow.reference, mesh.points)
    load = flow.load(mesh.points)
    obs: dict[str, float] = {}
    try:
        obs.update(profile_observables(mesh, length_scale=1.0, radius=size_ratio, off_axis=off_axis).as_dict())
        obs.pop("area")  # the profile's enclosed area; "area" below is the membrane's
    except MeshError:
        pass
    u = flow.lab_velocity(mesh.points)
    obs["vo_over_V"] = float(centroid_velocity(mesh, u)[2])
    obs["area"] = mesh.area / (4.0 * np.pi * size_ratio**2)
    obs["volume_drift"] = mesh.volume / initial_volume - 1.0
    if not isinstance(flow.undisturbed, Channel):  # simple shear
        obs.update({k: v for k, v in taylor_deformation(mesh).items() if k in ("D12", "angle_deg")})
    return Snapshot(time=time, mesh=mesh, stretches=state.stretches, tensions=state.tensions,
                    load=load, observables=obs)


class SnapshotSink(Protocol):
    """An output fed with snapshots: VTK series, rerun recording, figures."""

    def start(self, description: dict, boundary: SurfaceMesh | None) -> None:
        """Called once before the first snapshot with the run's parameters (JSON-ready) and the
        channel boundary mesh (None in unbounded flow)."""

    def write(self, snapshot: Snapshot) -> None:
        """Called for each saved snapshot, in time order."""

    def close(self, outcome: str | None = None) -> None:
        """Called once after the last snapshot (the final state); finish files here. ``outcome`` is
        how the run ended (:mod:`capsulekit.outcomes`; ``"error"`` for a bug), None when closed
        outside a run; a sink that shows the state says when it is not a steady one."""


@dataclass
class SnapshotRecorder:
    """Feeds sinks a snapshot every ``interval`` of run time, plus the first and the final state.

    Use :meth:`progress` as (part of) the run's progress callback and :meth:`finish` after it.

    Parameters
    ----------
    take
        ``take(t, shape) -> Snapshot`` for the run's shape type: e.g.
        ``functools.partial(take_snapshot, flow, size_ratio=a, initial_volume=v)`` for a
        :class:`SurfaceMesh`, :func:`capsulekit.axisym.surface.axisymmetric_snapshot` likewise for a
        meridian.
    sinks
        Outputs to feed.
    interval
        Save interval [ℓ/V] (1/γ̇ in shear), > 0.
    """

    take: Callable[[float, Any], Snapshot]
    sinks: Sequence[SnapshotSink]
    interval: float
    saved: int = 0
    _next: float = 0.0
    _last_time: float = -np.inf
    _last: Snapshot | None = None
    _fed: int = 0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.interval) and self.interval > 0):
            raise ParameterError(f"save interval must be positive, got {self.interval!r}")

    def _save(self, t: float, shape: Any) -> None:
        snap = self.take(t, shape)
        self._last, self._fed = snap, 0
        self._last_time, self._next = t, t + self.interval
        self.saved += 1
        self._feed()

    def _feed(self) -> None:
        """Write the last snapshot to the sinks that do not have it yet (all of them, but after an
        interrupt in the middle of a save)."""
        while self._last is not None and self._fed < len(self.sinks):
            self.sinks[self._fed].write(self._last)
            self._fed += 1

    def start(self, description: dict, boundary: SurfaceMesh | None, shape: Any) -> None:
        """Open every sink and save the start shape (t = 0)."""
        for sink in self.sinks:
            sink.start(description, boundary)
        self._save(0.0, shape)

    def progress(self, t: float, shape: Any) -> None:
        """Progress callback: saves when ``interval`` has passed since the last snapshot."""
        if t >= self._next - 1e-12:
            self._save(t, shape)

    def finish(self, t: float, shape: Any, outcome: str | None = None) -> None:
        """Save the final state (unless just saved: then only to the sinks an interrupt kept from it) and
        close every sink with the run's ``outcome``."""
        if t > self._last_time:
            self._save(t, shape)
        else:
            self._feed()
        self.close(outcome)

    def close(self, outcome: str | None = None) -> None:
        """Close every sink (also after a failed run: what was saved stays readable)."""
        for sink in self.sinks:
            sink.close(outcome)
        log.info("saved %d snapshots", self.saved)


def chain(*callbacks: Callable[[float, Any], None] | None) -> Callable[[float, Any], None]:
    """One progress callback calling each given one (None entries skipped)."""
    active = [c for c in callbacks if c is not None]

    def progress(t: float, shape: Any) -> None:
        for c in active:
            c(t, shape)

    return progress
