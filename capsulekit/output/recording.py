"""A run as a rerun recording (``.rrd``): the capsule, its tensions, buckling map and observables over time.

:class:`RerunRecording` is a :class:`~capsulekit.output.snapshot.SnapshotSink` writing one rerun
(https://rerun.io) recording file, to be opened with ``rerun run.rrd``. Entities:

``description``
    The run's parameters as JSON (static ``TextDocument``).
``channel/wall``
    The channel wall W (label-0 triangles of the boundary), static translucent grey ``Mesh3D``;
    absent in unbounded flow.
``capsule/tension``
    The capsule surface coloured by the isotropic tension (τ1 + τ2)/2 [G_s], averaged to the nodes.
``capsule/tension_range``
    The two ends (min, max) of that frame's colour scale, as two time series [G_s].
``capsule/buckling``
    The capsule surface, red where the membrane is compressed (smaller principal tension < 0).
``observables/<name>``
    Every entry of :attr:`Snapshot.observables` as a time series (``L``, ``Lp``, ``vo_over_V``,
    ``area``, ``volume_drift``, ``D12``, ``angle_deg``, ...).
``profile/mid_plane``
    The mid-plane (x = 0) section as a closed 3D line strip at x = 0.

Every snapshot is logged on two timelines: ``time``, the run time t [ℓ/V] (1/γ̇ in shear) stored as a
duration whose seconds are the run's time unit (nanosecond resolution), and ``step``, the index of
the snapshot (0, 1, 2, ... — not the solver's step count). Coordinates are those of the snapshot:
lengths over ℓ (over a in shear), capsule centroid frame in channels.
"""

from __future__ import annotations

import json
import logging
import os
import tempfile
from pathlib import Path
from types import TracebackType
from typing import Self

import numpy as np
import rerun as rr
from matplotlib import colormaps

from capsulekit._typing import Array, BoolArray, IntArray
from capsulekit.errors import CapsulekitError
from capsulekit.geometry.channels import WALL
from capsulekit.geometry.mesh import SurfaceMesh
from capsulekit.output.snapshot import Snapshot

log = logging.getLogger(__name__)

WALL_ALBEDO = (160, 160, 160, 60)
"""RGBA of the channel wall: translucent grey (where the viewer renders transparency)."""
BUCKLED_COLOR = np.array([220, 40, 40, 255], dtype=np.uint8)
"""RGBA of compressed (buckling) nodes on ``capsule/buckling``."""
TAUT_COLOR = np.array([175, 175, 175, 255], dtype=np.uint8)
"""RGBA of the other nodes on ``capsule/buckling``."""


def element_to_nodes(mesh: SurfaceMesh, values: Array) -> Array:
    """Area-weighted mean of per-element ``values`` ``(m,)`` over the elements around each node, ``(n,)``."""
    weights = np.repeat(mesh.triangle_areas, 3)
    total = np.zeros(mesh.n_points)
    area = np.zeros(mesh.n_points)
    np.add.at(total, mesh.triangles.ravel(), weights * np.repeat(values, 3))
    np.add.at(area, mesh.triangles.ravel(), weights)
    return total / np.where(area > 0, area, 1.0)


def flags_to_nodes(mesh: SurfaceMesh, flags: BoolArray) -> BoolArray:
    """True at every node of an element where ``flags`` ``(m,)`` is True, shape ``(n,)``."""
    out = np.zeros(mesh.n_points, dtype=bool)
    out[mesh.triangles[flags].ravel()] = True
    return out


def wall_mesh(boundary: SurfaceMesh) -> tuple[Array, IntArray]:
    """Points and triangles of the wall W alone (label :data:`WALL`; the whole mesh if unlabelled),
    renumbered over the nodes they use."""
    tri = boundary.triangles if boundary.labels is None else boundary.triangles[boundary.labels == WALL]
    used, local = np.unique(tri, return_inverse=True)
    return boundary.points[used], local.reshape(-1, 3)


class RerunRecording:
    """Writes a run's snapshots to a rerun recording file.

    The file is written under a hidden temporary name in the same folder and renamed to ``path``
    by :meth:`close`, so a run that fails leaves no truncated file under ``path`` (call
    :meth:`abort`, or use the object as a context manager, to remove the temporary file too).
    Logging goes through a dedicated ``rr.RecordingStream``, never rerun's global one. When rerun
    is disabled by the environment (``RERUN=off``) nothing is written and a warning is logged.

    The tension colours map the node-averaged isotropic tension with ``colormap`` over that
    frame's own min–max range (the tensions of a run grow from zero, so no range fixed in advance
    fits all frames): colours show the distribution within a frame, and the ends of the scale are
    logged as ``capsule/tension_range``. A uniform field takes the middle colour.

    Parameters
    ----------
    path
        The recording file (``.rrd``); its folder must exist. An existing file is replaced.
    application_id
        rerun application id (groups recordings in the viewer).
    colormap
        Name of a matplotlib colormap for the tensions.

    Examples
    --------
    >>> import capsulekit as ck
    >>> sim = ck.Simulation(law=ck.NeoHookean(), flow=ck.SimpleShear(), nodes=162)  # doctest: +SKIP
    >>> sim.run(outputs=[RerunRecording("shear.rrd")], save_interval=0.5)  # doctest: +SKIP
    """

    def __init__(self, path: Path | str, *, application_id: str = "capsulekit",
                 colormap: str = "viridis") -> None:
        self.path = Path(path)
        self.application_id = application_id
        self._colormap = colormaps[colormap]
        self._stream: rr.RecordingStream | None = None
        self._partial: Path | None = None
        self._steps = 0

    # ------------------------------------------------------------------ lifecycle
    def start(self, description: dict, boundary: SurfaceMesh | None) -> None:
        """Open the recording; log the run's description and the channel wall (static).

        Parameters
        ----------
        description
            The run's parameters, JSON-ready.
        boundary
            Channel boundary B (labels as in :class:`~capsulekit.geometry.channels.Channel`), or
            None in unbounded flow.
        """
        if self._stream is not None:
            raise CapsulekitError(f"recording {self.path} already started")
        fd, name = tempfile.mkstemp(prefix=f".{self.path.name}.", suffix=".part", dir=self.path.parent)
        os.close(fd)
        self._partial = Path(name)
        stream = rr.RecordingStream(self.application_id)
        self._stream, self._steps = stream, 0
        if not rr.is_enabled(stream):
            log.warning("rerun is disabled (RERUN environment variable): %s will not be written", self.path)
            return
        stream.save(self._partial)
        stream.send_recording_name(self.path.stem)
        stream.log("description", rr.TextDocument(json.dumps(description, indent=2, default=str),
                                                  media_type=rr.MediaType.TEXT), static=True)
        if boundary is not None:
            points, triangles = wall_mesh(boundary)
            stream.log("channel/wall", rr.Mesh3D(
                vertex_positions=points, triangle_indices=triangles.astype(np.uint32),
                albedo_factor=WALL_ALBEDO, face_rendering=rr.components.MeshFaceRendering.DoubleSided,
            ), static=True)

    def write(self, snapshot: Snapshot) -> None:
        """Log one snapshot at its time (timeline ``time``) and index (timeline ``step``)."""
        stream = self._stream
        if stream is None:
            raise CapsulekitError(f"recording {self.path} written before start() or after close()")
        mesh = snapshot.mesh
        stream.set_time("time", duration=float(snapshot.time))
        stream.set_time("step", sequence=self._steps)
        self._steps += 1

        positions = mesh.points.astype(np.float32)
        triangles = mesh.triangles.astype(np.uint32)
        normals = mesh.vertex_normals.astype(np.float32)
        tension = element_to_nodes(mesh, snapshot.isotropic_tension)
        lo, hi = float(tension.min()), float(tension.max())
        span = hi - lo
        fraction = (tension - lo) / span if span > 1e-12 * max(1.0, abs(lo), abs(hi)) \
            else np.full_like(tension, 0.5)
        colors = self._colormap(fraction, bytes=True)
        stream.log("capsule/tension", rr.Mesh3D(vertex_positions=positions, triangle_indices=triangles,
                                                vertex_normals=normals, vertex_colors=colors))
        stream.log("capsule/tension_range", rr.Scalars([lo, hi]))
        buckled = flags_to_nodes(mesh, snapshot.compressed)
        stream.log("capsule/buckling", rr.Mesh3D(
            vertex_positions=positions, triangle_indices=triangles, vertex_normals=normals,
            vertex_colors=np.where(buckled[:, None], BUCKLED_COLOR, TAUT_COLOR)))

        for name, value in snapshot.observables.items():
            stream.log(f"observables/{name}", rr.Scalars(float(value)))

        profile = snapshot.profile()
        if profile is None:  # the plane x = 0 misses the capsule: hide the previous profile
            stream.log("profile/mid_plane", rr.Clear(recursive=False))
            return
        if not np.array_equal(profile[0], profile[-1]):
            profile = np.vstack([profile, profile[:1]])
        strip = np.column_stack([np.zeros(len(profile)), profile[:, 1], profile[:, 0]])  # (0, y, z)
        stream.log("profile/mid_plane", rr.LineStrips3D([strip]))

    def close(self, outcome: str | None = None) -> None:
        """Log the run's ``outcome`` (entity ``outcome``, static text), finish the file and move it to
        :attr:`path` (a second call does nothing)."""
        stream, partial = self._stream, self._partial
        if stream is None or partial is None:
            return
        self._stream = self._partial = None
        if not rr.is_enabled(stream):
            partial.unlink(missing_ok=True)
            return
        if outcome is not None:
            stream.log("outcome", rr.TextDocument(outcome, media_type=rr.MediaType.TEXT), static=True)
        stream.flush()
        stream.disconnect()  # closes the file sink
        partial.chmod(0o644)  # mkstemp made it private; the recording is a result like the others
        partial.replace(self.path)
        log.info("wrote %d snapshots to %s", self._steps, self.path)

    def abort(self) -> None:
        """Stop recording and delete the temporary file, leaving nothing under :attr:`path`."""
        stream, partial = self._stream, self._partial
        self._stream = self._partial = None
        if stream is not None and rr.is_enabled(stream):
            stream.disconnect()
        if partial is not None:
            partial.unlink(missing_ok=True)

    def __enter__(self) -> Self:
        return self

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None,
                 traceback: TracebackType | None) -> None:
        if kind is None:
            self.close()
        else:
            self.abort()
