"""A capsule simulation: membrane law + flow geometry + solver, run to the steady state.

Everything inside runs in the nondimensional units of physics.md §1: the channel is rescaled to
ℓ = 1 and V = 1, tensions are over G_s, so the viscosity is Ca (for simple shear: lengths over a,
velocities over γ̇a, Ca = μγ̇a/G_s). The summary reports lengths over ℓ (over a for shear).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields
from functools import partial
from pathlib import Path
from typing import Any, cast

import numpy as np

from capsulekit._typing import Array
from capsulekit.axisym.solver import DEFAULT_NODES as AXISYMMETRIC_NODES
from capsulekit.axisym.solver import AxisymmetricResult, AxisymmetricSolver
from capsulekit.bem.mirror import SYMMETRIC_START_TOLERANCE, mirror_symmetry
from capsulekit.bem.wall import WallSolver, wall_solver
from capsulekit.dynamics import RunResult, Solver, StopCriteria, ending
from capsulekit.errors import MeshError, ParameterError, WallCrossedError
from capsulekit.fem import reference_configuration
from capsulekit.fem.bending import spontaneous_curvature
from capsulekit.flow import CapsuleFlow, centroid_velocity, pressure_drop
from capsulekit.geometry.channel_mesh import MESH_DEFAULTS
from capsulekit.geometry.channels import (
    CircularChannel,
    RectangularChannel,
    SimpleShear,
    SquareChannel,
)
from capsulekit.geometry.mesh import SurfaceMesh
from capsulekit.geometry.shapes import sphere_frequency, sphere_of_nodes
from capsulekit.laws.base import MembraneLaw
from capsulekit.laws.prestress import check_prestress
from capsulekit.observables import ProfileObservables, profile_observables, taylor_deformation, tip_stretch
from capsulekit.outcomes import unless_interrupted
from capsulekit.output.snapshot import Snapshot, SnapshotRecorder, SnapshotSink, chain, take_snapshot
from capsulekit.rkc import RKC2

log = logging.getLogger(__name__)

Flow = SquareChannel | RectangularChannel | CircularChannel | SimpleShear

_UNIT_FLOW: dict[type, Callable] = {
    SquareChannel: lambda c: SquareChannel(),
    RectangularChannel: lambda c: RectangularChannel(c.width / c.length_scale, c.depth / c.length_scale),
    CircularChannel: lambda c: CircularChannel(),
    SimpleShear: lambda c: SimpleShear(),
}

DEFAULT_NODES = 2562
"""The coarsest icosphere under 1 % error on L, L_p and v_o of the confined convergence case against
10242 nodes (0.09 %, 0.13 %, 0.02 %; 642 nodes: 0.5 %, 10.8 %, 1.1 %), docs/validation.md."""

SHEAR_CRITERIA = StopCriteria(speed_tolerance=None, deformation_tolerance=2e-4, angle_tolerance_deg=0.1,
                              min_time=3.0)
"""Simple shear: no node-speed condition (the membrane tank-treads), D12 and the inclination settled
over the window instead (the area criterion alone stopped a 642-node Ca = 0.075 run at γ̇t = 3.7 with
the angle 2.4° from its steady value)."""


@dataclass(frozen=True)
class Simulation:
    """One capsule in one flow, run by one solver.

    Parameters
    ----------
    law
        Membrane law (``capsulekit.get_law(name, **params)``).
    flow
        A channel (any size: it is rescaled to ℓ = 1, V = 1) or :class:`SimpleShear`.
    size_ratio
        a/ℓ, radius of the spherical capsule at rest over the channel length scale (ignored, must be
        1, for simple shear where lengths are over a); the stress-free radius unless ``prestress``.
    capillary_number
        Ca = μV/G_s (μγ̇a/G_s for shear).
    nodes
        Capsule nodes: for the 3D solver 162, 642, 2562 (default) or 10242 (icosahedral
        subdivision), or any geodesic sphere's 10 f² + 2 between them (4002: f 20,
        :func:`~capsulekit.geometry.shapes.geodesic_sphere`); for :class:`~capsulekit.axisym.AxisymmetricSolver` meridian nodes pole to pole
        (default 33).
    solver
        Time integrator of the 3D boundary-element solver; None picks :class:`capsulekit.rkc.RKC2`
        (the membrane stiffness gives a large negative-real spectrum; in shear the rotation adds only
        small imaginary parts: on the 642-node NH case at Ca = 0.075 it gives the D12 and angle of
        RK23 to 2e-4 and 0.04° with 2.8× fewer evaluations, 3.8× faster). Or
        :class:`~capsulekit.axisym.AxisymmetricSolver` in a :class:`CircularChannel`: the meridian
        solver, same observables and outputs (the revolved surface).
    criteria
        Steady-state and stop criteria; None gives the defaults in channels and
        :data:`SHEAR_CRITERIA` in shear.
    wall_element_size, wall_half_length
        Channel boundary mesh options over ℓ (None: the channel's defaults).
    cache_dir
        Where the wall factorisation is cached (None: ``$CAPSULEKIT_CACHE`` or ~/.cache/capsulekit).
    bending_modulus
        Helfrich bending stiffness k_b over G_s ℓ² (over G_s a² in shear), physics.md §7; 0 (default):
        the bending-free membrane of the paper. Both solvers take it (:mod:`capsulekit.fem.bending`,
        :mod:`capsulekit.axisym.membrane`).
    bending_reference
        The bending energy's reference curvature: ``flat`` (default: H₀ = 0, every sphere is free of
        bending load) or ``sphere`` (H₀ = 1/a₀, the stress-free sphere's curvature, as Pozrikidis 2001
        bends against; :mod:`capsulekit.fem.bending`). Matters only with a bending modulus.
    prestress
        Osmotic inflation α ≥ 0 (physics.md §7): the stress-free sphere has radius a₀ = a/(1+α) and the
        capsule at rest is the sphere of radius a, stretched isotropically by 1+α and held by the
        internal overpressure Δp = 2τ(1+α)/a (:func:`capsulekit.laws.prestress.rest_tension`); 0 (default):
        the stress-free capsule of the paper. Both solvers take it.
    offset
        (x, y) of the capsule's start off the channel axis [ℓ] (x along the depth h, the microscope's line
        of sight; y along the width W): no symmetry is assumed then (the full wall), the capsule
        migrates laterally as it likes, and the summary reports its final ``offset_x``, ``offset_y`` and
        ``migration_x``, ``migration_y`` (the lateral velocity over the last unit of time [V]); the
        profile stays the section by the channel's mid-plane x = 0, what a microscope focused there sees.
    settling
        (x, y) Stokes settling velocity U_s/V of the capsule across the channel (gravity along x or y):
        its excess weight per volume is Δρ g = (9/2) μ U_s/a² (a rigid sphere of radius a settles at
        U_s in unbounded fluid), added to the load (:func:`capsulekit.flow.sedimentation_load`).
        Channels only, with the full wall. An off-centre capsule tank-treads in the local shear, so its
        default criteria drop the node-speed condition (the shape's settling decides, as in shear).
    hold_offset
        Hold the capsule's centroid where it started across the channel (at ``offset``): its lateral
        velocity is subtracted from every node's, as the axial one is. The run then gives the shape of a
        capsule passing that position while it migrates — quasi-steady when the migration is slow next to
        the shape's relaxation (docs/physics-effects.md measures 0.02 V at 0.3ℓ off the axis) — and the
        summary's ``migration_x``, ``migration_y`` are the lateral velocity it has there [V] (with
        ``settling``, the weight's share included: zero at an equilibrium). Needs an offset or settling.
    viscosity_ratio
        λ ≥ 0, the inner fluid's viscosity over the carrier's (1, default: the paper's; 0: an inviscid
        interior). λ ≠ 1 adds the capsule's double layer (:mod:`capsulekit.flow`, "Viscosity ratio";
        :mod:`capsulekit.bem.double_layer`, :mod:`capsulekit.axisym.double_layer`): each velocity is then a
        second-kind solve, 6–14 times the cost of a λ = 1 evaluation (docs/validation.md). It changes the
        transients and the shapes in shear, not a steady state in a channel
        (a rigid translation, exactly).
    mirror_wall
        Solve the channel wall in the subspace of its two mirror symmetries (x → −x, y → −y) whenever
        the start shape has them (:meth:`capsule_flow`, :mod:`capsulekit.bem.mirror`): the same numbers
        to rounding, a sixteenth of the wall factorisation's storage and of each wall solve, a quarter of
        the capsule-to-wall evaluation. False: always the full wall.
    """

    law: MembraneLaw
    flow: Flow
    size_ratio: float
    capillary_number: float
    nodes: int | None = None
    solver: Solver | AxisymmetricSolver | None = None
    criteria: StopCriteria | None = None
    wall_element_size: float | None = None
    wall_half_length: float | None = None
    cache_dir: Path | None = None
    bending_modulus: float = 0.0
    prestress: float = 0.0
    bending_reference: str = "flat"
    offset: tuple[float, float] = (0.0, 0.0)
    settling: tuple[float, float] = (0.0, 0.0)
    hold_offset: bool = False
    viscosity_ratio: float = 1.0
    mirror_wall: bool = True

    def __post_init__(self) -> None:
        if type(self.flow) not in _UNIT_FLOW:
            raise ParameterError(f"unsupported flow {type(self.flow).__name__}; known: "
                                 f"{sorted(t.__name__ for t in _UNIT_FLOW)}")
        if not (math.isfinite(self.capillary_number) and self.capillary_number > 0):
            raise ParameterError(f"capillary number must be positive, got {self.capillary_number!r}")
        if not (math.isfinite(self.size_ratio) and self.size_ratio > 0):
            raise ParameterError(f"size ratio a/ℓ must be positive, got {self.size_ratio!r}")
        if not (math.isfinite(self.bending_modulus) and self.bending_modulus >= 0):
            raise ParameterError(f"bending modulus k_b/(G_s ℓ²) must be ≥ 0, got {self.bending_modulus!r}")
        check_prestress(self.prestress)
        if not (math.isfinite(self.viscosity_ratio) and self.viscosity_ratio >= 0):
            raise ParameterError(f"viscosity ratio λ must be ≥ 0 (0: an inviscid interior), got {self.viscosity_ratio!r}")
        spontaneous_curvature(self.bending_reference, 1.0)
        for name in ("offset", "settling"):
            pair = tuple(float(v) for v in getattr(self, name))
            if len(pair) != 2 or not all(math.isfinite(v) for v in pair):
                raise ParameterError(f"{name} must be two finite numbers (x, y), got {getattr(self, name)!r}")
            object.__setattr__(self, name, pair)
        if self.lateral and not self.bounded:
            raise ParameterError("offset and settling are for channels (a capsule off the axis, settling across it)")
        if self.hold_offset and not self.lateral:
            raise ParameterError("hold_offset holds a capsule off the axis: give an offset (or settling)")
        if isinstance(self.flow, SimpleShear) and self.size_ratio != 1.0:
            raise ParameterError("in simple shear lengths are over a: size_ratio must be 1")
        if not isinstance(self.flow, SimpleShear) and self.size_ratio >= 1.6:
            raise ParameterError(f"a/ℓ = {self.size_ratio} leaves no lubrication film; use a/ℓ < 1.6")
        if self.axisymmetric:
            if self.lateral:
                raise ParameterError("the axisymmetric solver keeps the capsule on the axis: offset and settling "
                                     "need the 3D solver")
            if type(self.flow) is not CircularChannel:
                raise ParameterError(f"the axisymmetric solver needs a CircularChannel, got {type(self.flow).__name__}")
            if self.nodes is None:
                object.__setattr__(self, "nodes", AXISYMMETRIC_NODES)
            if not (isinstance(self.nodes, int) and self.nodes >= 9):
                raise ParameterError(f"the meridian needs at least 9 nodes, got {self.nodes!r}")
            if self.wall_element_size is not None or self.wall_half_length is not None:
                raise ParameterError("wall_element_size and wall_half_length set the 3D wall mesh; the axisymmetric "
                                     "solver's tube is capsulekit.axisym.TubeWall (run_axisymmetric(wall=...))")
        else:
            if self.nodes is None:
                object.__setattr__(self, "nodes", DEFAULT_NODES)
            sphere_frequency(cast(int, self.nodes))
        if self.solver is None:
            object.__setattr__(self, "solver", RKC2())
        if self.criteria is None:
            object.__setattr__(self, "criteria", (StopCriteria(speed_tolerance=None) if self.lateral else StopCriteria())
                               if self.bounded else SHEAR_CRITERIA)

    @property
    def lateral(self) -> bool:
        """The capsule starts off the axis or settles across it: no mirror symmetry."""
        return any(self.offset) or any(self.settling)

    @property
    def body_force(self) -> tuple[float, float, float]:
        """Δρ g [G_s/ℓ²] of :attr:`settling`: (9/2) μ U_s/a² with μ = Ca G_s (V = ℓ = 1)."""
        scale = 4.5 * self.capillary_number * self.law.shear_modulus / self.size_ratio**2
        return (scale * self.settling[0], scale * self.settling[1], 0.0)

    @property
    def bounded(self) -> bool:
        return not isinstance(self.flow, SimpleShear)

    @property
    def axisymmetric(self) -> bool:
        """Run by the meridian solver (:class:`~capsulekit.axisym.AxisymmetricSolver`)."""
        return isinstance(self.solver, AxisymmetricSolver)

    def reference_mesh(self) -> SurfaceMesh:
        """The stress-free sphere of radius a₀/ℓ = (a/ℓ)/(1+α), centred at the origin (3D solver)."""
        rest = self.rest_mesh()
        return rest if not self.prestress else rest.with_points(rest.points / (1.0 + self.prestress))

    def rest_mesh(self) -> SurfaceMesh:
        """The capsule at rest: the sphere of radius a/ℓ, centred at the origin (3D solver); the
        stress-free sphere unless the membrane is prestressed."""
        if self.axisymmetric:
            raise ParameterError("the axisymmetric solver has a meridian, not a surface mesh")
        return sphere_of_nodes(cast(int, self.nodes), radius=self.size_ratio)

    def initial_mesh(self) -> SurfaceMesh:
        """The shape the run starts from: the sphere at rest (:meth:`rest_mesh`) when it fits in the
        channel with a gap of at least 10 % of the wall distance; otherwise the prolate spheroid of the
        same volume with equatorial radius 0.9 × the wall distance (a/ℓ ≳ 0.9 cannot start as a sphere:
        it would cross the wall), centred at :attr:`offset`. The membrane is then pre-deformed; its
        reference stays the sphere."""
        sphere = self.rest_mesh()
        if not self.bounded:
            return sphere
        unit = _UNIT_FLOW[type(self.flow)](self.flow)
        centre = np.array([self.offset[0], self.offset[1], 0.0])
        room = 0.9 * float(unit.wall_distance(centre[None])[0])
        a = self.size_ratio
        if self.lateral and not (room > 0.5 * a):
            raise ParameterError(f"a capsule of a/ℓ {a:g} at offset {self.offset} does not fit the channel (its "
                                 f"start would be squeezed to a width under half its radius)")
        shape = sphere if a <= room else sphere.with_points(sphere.points * [room / a, room / a, a**2 / room**2])
        shape = shape.with_points(shape.points + centre)
        return shape

    def _inside_the_channel(self, t: float, mesh: SurfaceMesh) -> None:
        """Stop a run whose capsule crossed the wall: the lubrication film was not resolved (the
        wall or capsule mesh is too coarse for this confinement), and nothing after it is valid."""
        gap = float(_UNIT_FLOW[type(self.flow)](self.flow).wall_distance(mesh.points).min())
        if gap < 0.0:
            raise WallCrossedError(
                f"the capsule crossed the channel wall at t = {t:.3g} (by {-gap:.3g}ℓ): the lubrication film "
                f"is not resolved; refine the wall (wall_element_size, now "
                f"{self.wall_element_size or MESH_DEFAULTS['element_size']:g}ℓ) or the capsule (nodes={self.nodes})")

    def _checked_start(self, start: SurfaceMesh) -> SurfaceMesh:
        reference = self.reference_mesh()
        if start.n_points != reference.n_points or not np.array_equal(start.triangles, reference.triangles):
            raise ParameterError(f"the start shape must have the {reference.n_points}-node sphere's connectivity "
                                 f"(got {start.n_points} nodes)")
        if self.bounded and np.any(_UNIT_FLOW[type(self.flow)](self.flow).wall_distance(start.points) <= 0):
            raise ParameterError("the start shape crosses the channel wall")
        return start

    def capsule_flow(self, wall: WallSolver | None = None, *, start: SurfaceMesh | None = None) -> CapsuleFlow:
        """The velocity callable (assembles or loads the wall factorisation for channels, unless
        ``wall``, one already factored for this channel and wall mesh, is given).

        With :attr:`mirror_wall`, the wall is solved in the channel's mirror-symmetric subspace when the
        capsule mesh and the ``start`` shape (default :meth:`initial_mesh`) have both mirror symmetries
        (:mod:`capsulekit.bem.mirror`; exact, a sixteenth of the wall's storage and solve); otherwise,
        e.g. for an asymmetric start, the full wall.
        """
        unit = _UNIT_FLOW[type(self.flow)](self.flow)
        mesh = self.reference_mesh()
        symmetry = mirror_symmetry(mesh) if self.bounded and self.mirror_wall and not self.lateral else None
        if symmetry is not None:
            shape = self.initial_mesh() if start is None else start
            if symmetry.asymmetry(shape.points) > SYMMETRIC_START_TOLERANCE:
                symmetry = None
        if self.bounded and wall is None:
            boundary = unit.boundary_mesh(element_size=self.wall_element_size, half_length=self.wall_half_length)
            mirror = symmetry is not None and mirror_symmetry(boundary) is not None
            wall = wall_solver(boundary, cache_dir=self.cache_dir, mirror=mirror)
        if wall is not None and wall.symmetry is None:
            symmetry = None
        return CapsuleFlow(law=self.law, reference=reference_configuration(mesh), triangles=mesh.triangles,
                           undisturbed=unit, capillary_number=self.capillary_number, wall=wall,
                           bending_modulus=self.bending_modulus, comoving=self.bounded, held=self.hold_offset,
                           symmetry=symmetry,
                           body_force=self.body_force, viscosity_ratio=self.viscosity_ratio,
                           spontaneous_curvature=spontaneous_curvature(self.bending_reference,
                                                                       self.size_ratio / (1.0 + self.prestress)))

    def run(self, progress: Callable[[float, Any], None] | None = None, *,
            start: SurfaceMesh | Array | None = None, outputs: Sequence[SnapshotSink] = (),
            save_interval: float = 0.25) -> SimulationResult | AxisymmetricResult:
        """Run to the steady state (or until the criteria say there is none).

        One rule: every run that starts returns its result, whose ``run.outcome``
        (:mod:`capsulekit.outcomes`) says why it ended — ``steady``, ``no-steady-state``, ``max-time``,
        ``wall-crossed`` or ``diverged`` — with the last accepted state, and the outputs closed with
        it; an interrupt (Ctrl-C, SIGTERM raising :class:`KeyboardInterrupt`) during the time steps
        ends the same way and then raises :class:`~capsulekit.errors.RunInterrupted` carrying that
        result. Invalid parameters raise :class:`~capsulekit.errors.ParameterError` before any
        computation; anything else raised is a bug.

        Parameters
        ----------
        progress
            Called as ``progress(t, mesh)`` after every accepted step.
        start
            Shape to start from instead of :meth:`initial_mesh`, with the reference mesh's
            connectivity, lengths over ℓ in the capsule frame: e.g. ``coarse.mesh.refined()`` to
            continue a 2562-node steady state on 10242 nodes; for the axisymmetric solver the
            meridian nodes ``(nodes, 2)`` as (z, r) (e.g. ``result.meridian.nodes``).
        outputs
            Sinks fed with snapshots (``capsulekit.output``: VTK series, rerun recording, figures).
            Whatever the outcome, they are closed with the last accepted state and the outcome
            (:meth:`~capsulekit.output.SnapshotSink.close`).
        save_interval
            Time between snapshots [ℓ/V] (1/γ̇ in shear); the start and final states are always saved.
        """
        if isinstance(self.solver, AxisymmetricSolver):
            return self.solver.simulate(self.law, self.size_ratio, self.capillary_number, nodes=cast(int, self.nodes),
                                        criteria=cast(StopCriteria, self.criteria),
                                        bending_modulus=self.bending_modulus, prestress=self.prestress,
                                        bending_reference=self.bending_reference,
                                        viscosity_ratio=self.viscosity_ratio, progress=progress,
                                        start=None if start is None else np.asarray(start), outputs=outputs,
                                        save_interval=save_interval)
        if start is not None and not isinstance(start, SurfaceMesh):
            raise ParameterError("the 3D solver starts from a SurfaceMesh")
        mesh = self.initial_mesh() if start is None else self._checked_start(start)
        flow = self.capsule_flow(start=mesh)
        solver, criteria = cast(Solver, self.solver), cast(StopCriteria, self.criteria)  # set in __post_init__
        recorder = None
        if outputs:
            recorder = SnapshotRecorder(partial(take_snapshot, flow, size_ratio=self.size_ratio, off_axis=self.lateral,
                                                initial_volume=mesh.volume), outputs, save_interval)
            recorder.start(self.description(), flow.wall.mesh if flow.wall is not None else None, mesh)
        guard = self._inside_the_channel if self.bounded else None
        try:
            result = solver.run(flow, mesh, criteria,
                                progress=chain(guard, progress, recorder.progress if recorder else None))
        except BaseException:
            if recorder is not None:  # a bug: keep what was saved, the outputs up to it are the diagnosis
                recorder.close("error")
            raise
        if recorder is not None:
            recorder.finish(result.time, mesh.with_points(result.points), result.outcome)
        return unless_interrupted(SimulationResult(self, flow, mesh, result), result.outcome)

    def description(self) -> dict:
        """The run's parameters, JSON-ready (law, geometry, a/ℓ, Ca, nodes, channel dimensions)."""
        out: dict = {"law": type(self.law).__name__, "law_parameters": self.law.parameters(),
                     "geometry": type(self.flow).__name__, "size_ratio": self.size_ratio,
                     "capillary_number": self.capillary_number, "nodes": self.nodes,
                     "solver": type(self.solver).__name__,
                     "method": "axisymmetric" if self.axisymmetric else "3d"}
        if self.bending_modulus:
            out["bending_modulus"] = self.bending_modulus
        if self.prestress:
            out["prestress"] = self.prestress
        if self.bending_reference != "flat":
            out["bending_reference"] = self.bending_reference
        if any(self.offset):
            out["start_offset"] = list(self.offset)
        if any(self.settling):
            out["settling"] = list(self.settling)
        if self.hold_offset:
            out["hold_offset"] = True
        if self.viscosity_ratio != 1.0:
            out["viscosity_ratio"] = self.viscosity_ratio
        if isinstance(self.flow, RectangularChannel):
            out["width_over_depth"] = self.flow.width / self.flow.depth
        return out


PROFILE_KEYS = tuple(f.name for f in fields(ProfileObservables))
"""The summary keys the mid-plane profile gives."""


def lateral_position(history, window: float = 1.0) -> dict[str, float]:
    """The capsule centroid's last (x, y) off the axis [ℓ] and its lateral velocity over the last
    ``window`` of time [V] (0 for a centred capsule, which stays centred), from the run's history."""
    t = np.asarray(history.time)
    start = max(float(t[-1]) - window, float(t[0]))
    span = float(t[-1]) - start
    out = {}
    for axis, series in (("x", np.asarray(history.centroid_x)), ("y", np.asarray(history.centroid_y))):
        out[f"offset_{axis}"] = float(series[-1])
        out[f"migration_{axis}"] = (float(series[-1]) - float(np.interp(start, t, series))) / span if span > 0 else 0.0
    return out


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """A finished run: the final shape, its history and the summary observables."""

    simulation: Simulation
    flow: CapsuleFlow
    initial: SurfaceMesh
    run: RunResult

    @property
    def mesh(self) -> SurfaceMesh:
        return self.initial.with_points(self.run.points)

    def summary(self) -> dict:
        """The observables of physics.md §5 and the run's bookkeeping, JSON-ready.

        ``outcome``, ``reason`` and ``state`` say how the run ended (:func:`capsulekit.dynamics.ending`);
        the observables are those of the steady state, or of the last accepted state when ``steady``
        is False.

        Lengths over ℓ (over a for shear), v_o over V, ΔP over μV/ℓ (additional pressure drop due
        to the capsule, by the reciprocal theorem: ΔP Q = ∫_C u∞·q dS); in a channel also
        ``tip_stretch``, the membrane's stretch at the front tip (:func:`~capsulekit.observables.tip_stretch`).
        """
        sim, mesh = self.simulation, self.mesh
        a = sim.size_ratio
        obs: dict[str, float | str]
        try:
            obs = dict(profile_observables(mesh, length_scale=1.0, radius=a, off_axis=sim.lateral).as_dict())
        except MeshError:
            if not sim.lateral:
                raise
            obs = {**dict.fromkeys(PROFILE_KEYS, math.nan),
                   "profile_note": "the channel's mid-plane x = 0 misses the capsule: a microscope focused there "
                                   "sees no section of it"}
        u = self.flow.lab_velocity(mesh.points)
        v_o = centroid_velocity(mesh, u)
        out: dict = {
            **ending(self.run), **sim.description(),
            **obs,
            "vo_over_V": float(v_o[2]),
            "max_node_speed_capsule_frame": float(np.linalg.norm(self.flow(mesh.points), axis=1).max()),
            "volume_drift": mesh.volume / self.initial.volume - 1.0,
            "area": mesh.area / sim.rest_mesh().area,
            "time": self.run.time, "steps": self.run.steps,
            "velocity_evaluations": self.run.velocity_evaluations,
            "wall_time_s": self.run.wall_time_s,
        }
        if sim.bounded:
            out["delta_p"] = self.pressure_drop()
            out["tip_stretch"] = tip_stretch(mesh, sim.reference_mesh())
            out.update(lateral_position(self.run.history))
            if sim.hold_offset:  # held in place: the lateral velocity it has there, not its (nil) drift
                out["migration_x"], out["migration_y"] = float(v_o[0]), float(v_o[1])
        else:
            out.update(taylor_deformation(mesh))
        return out

    def snapshot(self) -> Snapshot:
        """The final state as an output :class:`~capsulekit.output.Snapshot` (fields, load and
        observables), e.g. for ``capsulekit.output.profile_figure``."""
        return take_snapshot(self.flow, self.run.time, self.mesh, size_ratio=self.simulation.size_ratio,
                             off_axis=self.simulation.lateral,
                             initial_volume=self.initial.volume)

    def pressure_drop(self) -> float:
        """Additional pressure drop ΔP ℓ/(μV) due to the capsule (paper eq. 7), see
        :func:`capsulekit.flow.pressure_drop`."""
        return pressure_drop(self.flow, self.mesh.points)
