"""Axisymmetric capsule on the tube axis: time integration to the steady state and the summary.

The meridian nodes are material points and move with the full fluid velocity, dx/dt = u(x) (paper
eq. 9), in the frame of the capsule centroid (v_o e_z subtracted, paper §III C). Moving them with the
normal velocity plus a tangential redistribution would need the material label θ of each node to be
advected as an extra unknown, because the membrane stresses depend on the material stretches; the
elastic membrane itself bounds how far the material points drift along the meridian, and at a steady
state the membrane is at rest in the capsule frame (u = v_o e_z), so the Lagrangian nodes stay where
the reference puts them.

Time steps: the second-order Runge–Kutta–Chebyshev scheme of :mod:`capsulekit.rkc` (its coefficients,
stage count and spectral-radius estimate, applied to the ``(n, 2)`` node array), with the same error
control relative to the mean node spacing. Stop criteria are those of the 3D solver
(:class:`capsulekit.dynamics.StopCriteria`, :func:`capsulekit.dynamics.stop_reason`): the steady
state when the capsule area varies by less than 5e-4 of the initial area over a window of 1 ℓ/V and the
largest node speed is below 0.02 V; no steady state when the length passes ``max_length``, grows without
slowing down, or ``max_time`` passes.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial

import numpy as np

from capsulekit._typing import Array
from capsulekit.axisym.flow import AxisymmetricFlow
from capsulekit.axisym.membrane import membrane_state, stretches
from capsulekit.axisym.meridian import Meridian, MeridianBasis, sphere_nodes, uniform_theta
from capsulekit.axisym.observables import axial_extent, profile_observables
from capsulekit.axisym.surface import axisymmetric_snapshot, revolve
from capsulekit.axisym.wall import TubeWall
from capsulekit.dynamics import History, RunResult, StopCriteria, Verdict, ending, finish_run, stop_reason
from capsulekit.errors import ConvergenceError, ParameterError, WallCrossedError
from capsulekit.fem.bending import spontaneous_curvature
from capsulekit.geometry.channels import CircularChannel
from capsulekit.geometry.mesh import SurfaceMesh
from capsulekit.laws.base import MembraneLaw
from capsulekit.laws.prestress import check_prestress
from capsulekit.outcomes import unless_interrupted
from capsulekit.output.snapshot import Snapshot, SnapshotRecorder, SnapshotSink, chain
from capsulekit.rkc import RKC2

Velocity = Callable[[Array], Array]
Progress = Callable[[float, Meridian], None]

DEFAULT_NODES = 33
"""Meridian nodes pole to pole (h = πa/32). NH at the steady state (relaxed compression, the default),
33 / 65 / 129 nodes: a/R = 0.9, Ca = 0.05: L 1.9025 / 1.9020 / 1.9017, L_p 0.1523 / 0.1515 / 0.1514,
v_o/V 1.2290 / 1.2286 / 1.2284, in 4 s / 19 s / 83 s; a deep parachute, a/R = 1.1, Ca = 0.06: L 3.180 /
3.155 / 3.151, L_p 0.268 / 0.258 / 0.257, v_o/V 1.2007 / 1.1994 / 1.1991 (33 nodes: 0.9 %, 4 %, 0.13 %
from 129; measured by hand, 2026-12-14, machine shared with a 3D run)."""

MAX_TURNING_DEG = 150.0
"""A meridian that turns by more than this between consecutive chords has folded (a cusp): the run
stops. Short of it a sharp parachute rim is carried (NH, a/R = 1.1, Ca = 0.06 turns by 96°, 67°, 37°
with 33, 65, 129 nodes, steady each time with L within 0.9 % and 0.13 % of 129 nodes); the summary
reports the largest turning angle (``max_turning_deg``) as the resolution diagnostic."""


def turning_angles(meridian: Meridian) -> Array:
    """Angle [degrees] between consecutive chords at each node, ``(n,)`` (poles: with the mirror image)."""
    x = meridian.nodes
    loop = np.vstack([x[1:2] * [1.0, -1.0], x, x[-2:-1] * [1.0, -1.0]])
    chord = np.diff(loop, axis=0)
    cross = chord[:-1, 0] * chord[1:, 1] - chord[:-1, 1] * chord[1:, 0]
    dot = np.einsum("ij,ij->i", chord[:-1], chord[1:])
    return np.degrees(np.abs(np.arctan2(cross, dot)))


def check_resolved(meridian: Meridian, radius: float | None) -> None:
    """Raise :class:`ConvergenceError` when the meridian folds (turning angle between consecutive
    chords above :data:`MAX_TURNING_DEG`: a grid-scale instability or a cusp) or crosses the wall
    r = ``radius``; either way the run cannot go on to a trustworthy shape."""
    turning = turning_angles(meridian)
    if turning.max() > MAX_TURNING_DEG:
        raise ConvergenceError(f"the meridian is no longer resolved: it turns by {turning.max():.0f}° at node "
                               f"{int(turning.argmax())} (a fold, or a grid-scale instability); more nodes or "
                               "bending_modulus > 0 may carry the run further")
    if radius is not None and meridian.nodes[:, 1].max() >= radius:
        raise WallCrossedError("the capsule reached the tube wall")


def record(history: History, t: float, meridian: Meridian, u: Array, dt: float) -> None:
    """Append one accepted step to a :class:`capsulekit.dynamics.History` (no shear-plane D12 here)."""
    zmin, zmax = axial_extent(meridian)
    history.time.append(t)
    history.area.append(meridian.area)
    history.volume.append(meridian.volume)
    history.length.append(zmax - zmin)
    history.max_speed.append(float(np.linalg.norm(u, axis=1).max()))
    history.step.append(dt)
    history.deformation.append(math.nan)
    history.angle_deg.append(math.nan)
    history.centroid_x.append(0.0)  # on the axis
    history.centroid_y.append(0.0)


@dataclass(frozen=True)
class AxisymmetricRKC(RKC2):
    """RKC2 (Sommeijer, Shampine & Verwer 1997) on the meridian nodes: the loop of
    :meth:`capsulekit.rkc.RKC2.integrate`, with the tolerance relative to the mean node spacing and
    the meridian checked for resolution (and for touching the tube) after every accepted step."""

    def run(self, velocity: Velocity, start: Meridian, criteria: StopCriteria, *,  # type: ignore[override]
            progress: Progress | None = None, radius: float | None = None) -> RunResult:
        """Integrate from ``start`` until ``criteria`` stop the run (``radius``: the tube's, checked)."""
        t0 = time.perf_counter()
        history = History()

        def accept(x: Array, f: Array, t: float, dt: float) -> Verdict | None:
            current = start.with_nodes(x)
            check_resolved(current, radius)
            record(history, t, current, f, dt)
            if progress is not None:
                progress(t, current)
            return stop_reason(history, criteria, start.area)

        x, verdict, t, steps, evals = self.integrate(
            velocity, start.nodes.copy(), h=start.arc_length / (start.basis.n - 1), max_time=criteria.max_time,
            accept=accept, first=lambda f: record(history, 0.0, start, f, 0.0))
        return finish_run(x, verdict, t, steps, evals, history, t0)


def initial_meridian(basis: MeridianBasis, size_ratio: float, bounded: bool) -> Meridian:
    """The sphere at rest (radius a/R), or, when it does not fit with a gap of 10 % of R, the prolate
    spheroid of the same volume with equatorial radius 0.9 R (as :meth:`capsulekit.Simulation.initial_mesh`)."""
    sphere = sphere_nodes(basis.theta, size_ratio)
    room = 0.9
    if not bounded or size_ratio <= room:
        return Meridian(basis, sphere)
    axial = size_ratio**3 / room**2
    return Meridian(basis, sphere * [axial / size_ratio, room / size_ratio])


def describe(flow: AxisymmetricFlow, size_ratio: float, solver: str, prestress: float = 0.0) -> dict:
    """The run's parameters, JSON-ready (the keys of :meth:`capsulekit.Simulation.description`)."""
    return {"law": type(flow.law).__name__, "law_parameters": flow.law.parameters(),
            "geometry": "CircularChannel" if flow.wall is not None else "UnboundedPoiseuille",
            "method": "axisymmetric", "size_ratio": size_ratio, "capillary_number": flow.capillary_number,
            "nodes": flow.reference.basis.n, "solver": solver, "wrinkling": flow.wrinkling,
            "bending_modulus": flow.bending_modulus, **({"prestress": prestress} if prestress else {}),
            **({"viscosity_ratio": flow.viscosity_ratio} if flow.viscosity_ratio != 1.0 else {})}


@dataclass(frozen=True, eq=False)
class AxisymmetricResult:
    """A finished axisymmetric run: final meridian, history and the summary observables."""

    flow: AxisymmetricFlow
    initial: Meridian
    run: RunResult
    size_ratio: float
    solver: str
    prestress: float = 0.0

    @property
    def meridian(self) -> Meridian:
        """Final meridian (capsule frame)."""
        return self.initial.with_nodes(self.run.points)

    @property
    def mesh(self) -> SurfaceMesh:
        """Final shape as the revolved surface (:func:`capsulekit.axisym.surface.revolve`)."""
        return revolve(self.meridian)

    def description(self) -> dict:
        return describe(self.flow, self.size_ratio, self.solver, self.prestress)

    def snapshot(self) -> Snapshot:
        """The final state as an output :class:`~capsulekit.output.Snapshot` (revolved surface)."""
        return axisymmetric_snapshot(self.flow, self.run.time, self.meridian, size_ratio=self.size_ratio,
                                     initial_volume=self.initial.volume)

    def summary(self) -> dict:
        """The keys of :meth:`capsulekit.SimulationResult.summary` (lengths over ℓ = R, v_o over V,
        ΔP over μV/ℓ), JSON-ready; ``area`` is the capsule area over 4πa²; ``compressed_fraction`` the
        fraction of nodes where the law's tensions are compressive (the tension field acts there);
        ``tip_stretch`` the stretch λ_s = λ_φ at the front pole (:func:`capsulekit.observables.tip_stretch`)."""
        m, f = self.meridian, self.flow
        obs = profile_observables(m, length_scale=1.0, radius=self.size_ratio)
        u = f.lab_velocity(m.nodes)
        out: dict = {
            **ending(self.run), **self.description(), **obs.as_dict(),
            "vo_over_V": m.centroid_velocity(u),
            "max_node_speed_capsule_frame": float(np.linalg.norm(f(m.nodes), axis=1).max()),
            "volume_drift": m.volume / self.initial.volume - 1.0,
            "area": m.area / (4.0 * np.pi * self.size_ratio**2),
            "time": self.run.time, "steps": self.run.steps,
            "velocity_evaluations": self.run.velocity_evaluations,
            "wall_time_s": self.run.wall_time_s,
            "compressed_fraction": float(np.mean(membrane_state(f.law, f.reference, m).compressed)),
            "max_turning_deg": float(turning_angles(m).max()),
            "tip_stretch": float(stretches(f.reference, m)[0][0 if m.nodes[0, 0] > m.nodes[-1, 0] else -1]),
        }
        if f.wall is not None:
            out["delta_p"] = f.pressure_drop(m.nodes)
        return out


def run_axisymmetric(law: MembraneLaw, size_ratio: float, capillary_number: float, *,
                     nodes: int = DEFAULT_NODES, wall: bool | TubeWall = True,
                     criteria: StopCriteria | None = None, solver: AxisymmetricRKC | None = None,
                     start: Array | None = None, volume_correction: bool = True, wrinkling: bool = True,
                     bending_modulus: float = 0.0, prestress: float = 0.0, bending_reference: str = "flat",
                     viscosity_ratio: float = 1.0, progress: Progress | None = None,
                     outputs: Sequence[SnapshotSink] = (), save_interval: float = 0.25) -> AxisymmetricResult:
    """Run an axisymmetric capsule on the axis of a circular tube (R = 1, V = 1) to its steady state.

    Parameters
    ----------
    law
        Any registered membrane law (``capsulekit.get_law``), G_s = 1.
    size_ratio
        a/R, radius of the spherical capsule at rest over the tube radius.
    capillary_number
        Ca = μV/G_s.
    nodes
        Meridian nodes from pole to pole.
    wall
        True for the default :class:`~capsulekit.axisym.wall.TubeWall`, a TubeWall, or False for the
        unbounded Poiseuille profile 2(1 − r²) without a wall.
    criteria
        Stop criteria (default: those of the 3D channel runs).
    solver
        Time integrator (default :class:`AxisymmetricRKC`).
    start
        Nodes ``(nodes, 2)`` to start from instead of :func:`initial_meridian` (capsule frame).
    volume_correction
        Cancel the discrete volume flux (:class:`~capsulekit.axisym.flow.AxisymmetricFlow`).
    wrinkling
        Replace compressive tensions by the tension-field (relaxed) ones
        (:mod:`capsulekit.axisym.wrinkling`), the default: a bending-free membrane wrinkles where it is
        compressed, and the relaxed tensions are those of its wrinkled mean surface, the limit the 3D
        elements tend to as they refine (their mesh-scale wrinkles relax part of the compression; NH,
        a/ℓ = 0.9, Ca = 0.02: 3D L_p/ℓ 0.093 between relaxed 0.086 and carried 0.129,
        docs/validation.md). False carries the compression in the axisymmetric shape (the element load
        is stable under it), a stiffer model.
    bending_modulus
        Helfrich bending modulus k_b over G_s R² (0: the bending-free model of the paper).
    prestress
        Osmotic inflation α: the stress-free sphere has radius a/(1+α) (:mod:`capsulekit.laws.prestress`).
    bending_reference
        ``flat`` (no spontaneous curvature) or ``sphere`` (that of the stress-free sphere, H₀ = (1+α)/a).
    viscosity_ratio
        λ, inner over outer viscosity (:mod:`capsulekit.axisym.flow`).
    progress
        Called as ``progress(t, meridian)`` after every accepted step.
    outputs, save_interval
        Sinks fed with snapshots of the revolved surface (:mod:`capsulekit.output`) every
        ``save_interval`` [ℓ/V], with the start and final states, closed with the outcome.

    Every run ends as :meth:`capsulekit.Simulation.run` says: a result whose ``run.outcome`` names the
    ending, or :class:`~capsulekit.errors.RunInterrupted` carrying it.

    Examples
    --------
    A neo-Hookean capsule with a shallow parachute (about 4 s):

    >>> import capsulekit as ck
    >>> r = run_axisymmetric(ck.get_law("nh"), 0.9, 0.05)  # doctest: +SKIP
    >>> s = r.summary()  # doctest: +SKIP
    >>> s["steady"], round(s["vo_over_V"], 3), round(s["L"], 3), round(s["Lp"], 3)  # doctest: +SKIP
    (True, 1.228, 1.902, 0.151)
    """
    if not (math.isfinite(capillary_number) and capillary_number > 0):
        raise ParameterError(f"capillary number must be positive, got {capillary_number!r}")
    if not (math.isfinite(size_ratio) and 0 < size_ratio < 1.6):
        raise ParameterError(f"size ratio a/R must be in (0, 1.6), got {size_ratio!r}")
    basis = MeridianBasis(uniform_theta(nodes))
    tube = TubeWall() if wall is True else (wall or None)
    reference = Meridian(basis, sphere_nodes(basis.theta, size_ratio / (1.0 + check_prestress(prestress))))
    flow = AxisymmetricFlow(law=law, reference=reference, capillary_number=capillary_number, wall=tube,
                            volume_correction=volume_correction, wrinkling=wrinkling,
                            bending_modulus=bending_modulus, viscosity_ratio=viscosity_ratio,
                            spontaneous_curvature=spontaneous_curvature(bending_reference, size_ratio / (1.0 + prestress)))
    first = initial_meridian(basis, size_ratio, tube is not None) if start is None else Meridian(basis, start)
    if tube is not None and np.any(first.sample(4)[:, 1] >= tube.radius):
        raise ParameterError("the start shape crosses the tube wall")
    integrator = solver or AxisymmetricRKC()
    recorder = None
    if outputs:
        recorder = SnapshotRecorder(partial(axisymmetric_snapshot, flow, size_ratio=size_ratio,
                                            initial_volume=first.volume), outputs, save_interval)
        boundary = None if tube is None else CircularChannel().boundary_mesh(half_length=tube.half_length)
        recorder.start(describe(flow, size_ratio, type(integrator).__name__, prestress), boundary, first)
    try:
        result = integrator.run(flow, first, criteria or StopCriteria(),
                                progress=chain(progress, recorder.progress if recorder else None),
                                radius=None if tube is None else tube.radius)
    except BaseException:
        if recorder is not None:  # a bug: what was saved up to it is the diagnosis
            recorder.close("error")
        raise
    if recorder is not None:
        recorder.finish(result.time, first.with_nodes(result.points), result.outcome)
    return unless_interrupted(AxisymmetricResult(flow, first, result, size_ratio, type(integrator).__name__,
                                                 prestress), result.outcome)


@dataclass(frozen=True)
class AxisymmetricSolver:
    """The meridian solver behind :class:`capsulekit.Simulation` (a capsule on the axis of a circular
    tube): ``Simulation(law, CircularChannel(), a, Ca, solver=AxisymmetricSolver())``; its ``nodes`` are
    meridian nodes pole to pole (default :data:`DEFAULT_NODES`).

    Parameters
    ----------
    integrator
        Time integrator (:class:`AxisymmetricRKC`).
    wrinkling
        Tension-field (relaxed) tensions where the law's are compressive (default), or False to carry
        the compression (see :func:`run_axisymmetric`).

    The bending stiffness is the membrane's, set on the :class:`~capsulekit.Simulation`.
    """

    integrator: AxisymmetricRKC = AxisymmetricRKC()
    wrinkling: bool = True

    def simulate(self, law: MembraneLaw, size_ratio: float, capillary_number: float, *, nodes: int,
                 criteria: StopCriteria, bending_modulus: float = 0.0, prestress: float = 0.0,
                 bending_reference: str = "flat", viscosity_ratio: float = 1.0, progress: Progress | None = None,
                 start: Array | None = None, outputs: Sequence[SnapshotSink] = (),
                 save_interval: float = 0.25) -> AxisymmetricResult:
        """One run (:func:`run_axisymmetric` with this solver's options; ``bending_modulus`` k_b over G_s ℓ²,
        ``prestress`` α, ``viscosity_ratio`` λ)."""
        return run_axisymmetric(law, size_ratio, capillary_number, nodes=nodes, criteria=criteria,
                                solver=self.integrator, start=start, wrinkling=self.wrinkling,
                                bending_modulus=bending_modulus, prestress=prestress,
                                bending_reference=bending_reference, viscosity_ratio=viscosity_ratio,
                                progress=progress, outputs=outputs,
                                save_interval=save_interval)
