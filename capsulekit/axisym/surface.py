"""The revolved surface of a meridian and the output snapshots of an axisymmetric run.

The outputs of :mod:`capsulekit.output` (VTK series, rerun recording, figures) show a capsule as a
triangulated surface with per-element stretches and tensions and a nodal load
(:class:`capsulekit.output.Snapshot`). An axisymmetric capsule is the meridian's nodes revolved about
the z axis: ring i at the azimuths φ_j = (j + ½) 2π/m (half a step off, so that no vertex sits on the
planes x = 0 and y = 0 the mid-plane profile cuts), closed by one vertex at each pole. Nodal fields
become per-triangle values by averaging the triangle's vertices; (λ_s, λ_φ) are ordered into λ1 ≥ λ2
with the tensions following their stretches. The observables are those of the meridian itself
(:func:`capsulekit.axisym.observables.profile_observables`, spline-exact), not of the polygonal surface.
"""

from __future__ import annotations

import numpy as np

from capsulekit._typing import Array, IntArray
from capsulekit.axisym.flow import AxisymmetricFlow
from capsulekit.axisym.membrane import membrane_state
from capsulekit.axisym.meridian import Meridian
from capsulekit.axisym.observables import profile_observables
from capsulekit.geometry.mesh import SurfaceMesh
from capsulekit.geometry.shapes import icosphere
from capsulekit.output.snapshot import Snapshot

AZIMUTHS = 48
"""Azimuthal divisions of the revolved surface (display only: no observable comes from it)."""


def revolved_triangles(nodes: int, azimuths: int = AZIMUTHS) -> IntArray:
    """Connectivity of the revolved surface of a ``nodes``-node meridian, outward-oriented, ``(m, 3)``.

    Vertex 0 is the front pole, then ``azimuths`` vertices per interior ring, the rear pole last."""
    rings = nodes - 2
    ring = lambda i, j: 1 + i * azimuths + (j % azimuths)
    tri: list[tuple[int, int, int]] = []
    last = 1 + rings * azimuths
    for j in range(azimuths):
        tri.append((0, ring(0, j), ring(0, j + 1)))
        tri.append((last, ring(rings - 1, j + 1), ring(rings - 1, j)))
        for i in range(rings - 1):
            a, b, c, d = ring(i, j), ring(i, j + 1), ring(i + 1, j), ring(i + 1, j + 1)
            tri += [(a, c, d), (a, d, b)]
    return np.array(tri, dtype=np.int64)


def revolve(meridian: Meridian, azimuths: int = AZIMUTHS) -> SurfaceMesh:
    """The closed surface swept by the meridian's nodes about the z axis (module docstring)."""
    x = meridian.nodes
    phi = (np.arange(azimuths) + 0.5) * 2.0 * np.pi / azimuths
    z, r = x[1:-1, 0, None], x[1:-1, 1, None]
    ring = np.stack([r * np.cos(phi), r * np.sin(phi), np.broadcast_to(z, r.shape * np.array([1, azimuths]))],
                    axis=-1).reshape(-1, 3)
    points = np.vstack([[0.0, 0.0, x[0, 0]], ring, [0.0, 0.0, x[-1, 0]]])
    return SurfaceMesh(points, revolved_triangles(len(x), azimuths))


def revolved_values(values: Array, azimuths: int = AZIMUTHS) -> Array:
    """A nodal meridian field ``(n, ...)`` on the vertices of :func:`revolve`, ``(N, ...)``."""
    values = np.asarray(values)
    return np.concatenate([values[:1], np.repeat(values[1:-1], azimuths, axis=0), values[-1:]])


def revolved_vectors(qz_qr: Array, azimuths: int = AZIMUTHS) -> Array:
    """A nodal meridian vector field (q_z, q_r) ``(n, 2)`` as Cartesian vectors on the vertices, ``(N, 3)``."""
    phi = (np.arange(azimuths) + 0.5) * 2.0 * np.pi / azimuths
    qz, qr = qz_qr[1:-1, 0, None], qz_qr[1:-1, 1, None]
    ring = np.stack([qr * np.cos(phi), qr * np.sin(phi), qz * np.ones_like(phi)], axis=-1).reshape(-1, 3)
    return np.vstack([[0.0, 0.0, qz_qr[0, 0]], ring, [0.0, 0.0, qz_qr[-1, 0]]])


def on_icosphere(meridian: Meridian, level: int, load: Array) -> tuple[SurfaceMesh, Array]:
    """The axisymmetric shape and load on the 3D solver's mesh, for operator-level comparisons.

    The icosphere vertex of polar angle θ (from +z) and azimuth φ is the material point θ of the meridian
    (its parameter is the polar angle of the stress-free sphere) and goes to (r(θ) cos φ, r(θ) sin φ, z(θ));
    the nodal load (q_z, q_r) ``(n, 2)`` is interpolated by the meridian's splines (q_z even, q_r odd in
    θ, as the coordinates) and made Cartesian. Returns the mesh and its nodal load ``(N, 3)``.
    """
    sphere = icosphere(level)
    p = sphere.points
    theta = np.arccos(np.clip(p[:, 2], -1.0, 1.0))
    phi = np.arctan2(p[:, 1], p[:, 0])
    x = meridian.evaluate(theta)
    b = meridian.basis
    qz, qr = b.even(theta) @ load[:, 0], b.odd(theta) @ load[:, 1]
    c, s = np.cos(phi), np.sin(phi)
    mesh = sphere.with_points(np.stack([x[:, 1] * c, x[:, 1] * s, x[:, 0]], axis=1))
    return mesh, np.stack([qr * c, qr * s, qz], axis=1)


def axisymmetric_snapshot(flow: AxisymmetricFlow, time: float, meridian: Meridian, *, size_ratio: float,
                          initial_volume: float, azimuths: int = AZIMUTHS) -> Snapshot:
    """The :class:`~capsulekit.output.Snapshot` of an axisymmetric capsule (module docstring).

    Parameters
    ----------
    flow
        The run's velocity callable (law, reference meridian, tube).
    time, meridian
        Current time [ℓ/V] and shape (capsule frame).
    size_ratio
        a/ℓ, for Λ and the area over 4πa².
    initial_volume
        Volume at the start of the run, for the volume drift.
    azimuths
        Azimuthal divisions of the revolved surface.
    """
    state = membrane_state(flow.law, flow.reference, meridian, wrinkling=flow.wrinkling,
                           bending_modulus=flow.bending_modulus)
    mesh = revolve(meridian, azimuths)
    tri = mesh.triangles
    stretch = revolved_values(np.stack([state.stretch_meridional, state.stretch_azimuthal], axis=1), azimuths)
    tension = revolved_values(np.stack([state.tension_meridional, state.tension_azimuthal], axis=1), azimuths)
    stretch, tension = stretch[tri].mean(axis=1), tension[tri].mean(axis=1)
    order = np.argsort(-stretch, axis=1)
    obs = profile_observables(meridian, length_scale=1.0, radius=size_ratio).as_dict()
    obs.pop("area")  # the profile's enclosed area; "area" below is the membrane's
    obs["vo_over_V"] = meridian.centroid_velocity(flow.lab_velocity(meridian.nodes))
    obs["area"] = meridian.area / (4.0 * np.pi * size_ratio**2)
    obs["volume_drift"] = meridian.volume / initial_volume - 1.0
    return Snapshot(time=time, mesh=mesh, stretches=np.take_along_axis(stretch, order, axis=1),
                    tensions=np.take_along_axis(tension, order, axis=1),
                    load=revolved_vectors(state.load, azimuths), observables=obs)
